//! The seeds' own experiments that the standard scenarios (position setpoints) do not cover:
//! seed 001's attitude step, flown through the runtime's attitude command
//! (`Cascade::step_attitude`) on the nonlinear model.

use nalgebra::Vector3;

use crate::control::runtime::runtime_inputs;
use crate::control::{Design, FlightController};
use crate::model::Model;
use crate::sim::{self, Measurement, ReferencePoint, Scenario, Trajectory};
use crate::spec::Airframe;
use crate::verify::ApiController;
use rotorgen_runtime::control::cascade::AttitudeSetpoint;

/// When the attitude command steps, s after the start.
pub const STEP_AT_S: f64 = 1.0;
/// How long the step is held, s; the steady-state error is read over its last second.
pub const HOLD_S: f64 = 4.0;

/// How an attitude step went on one Euler angle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AttitudeStep {
    /// The angle stepped: 0 roll, 1 pitch, 2 yaw.
    pub axis: usize,
    /// Size of the step, deg.
    pub step_deg: f64,
    /// From 10 % to 90 % of the step, s (infinite if it never gets there).
    pub rise_time_s: f64,
    /// Largest excursion past the commanded angle, % of the step.
    pub overshoot_pct: f64,
    /// Mean absolute error over the hold's last second, deg.
    pub steady_state_error_deg: f64,
    /// Largest error of the other two angles over the flight, deg.
    pub cross_coupling_deg: f64,
}

/// Holds level until [`STEP_AT_S`], then `angles` (rad), with the thrust that holds the
/// height at that tilt.
struct Stepper<'a, C: ApiController + ?Sized> {
    controller: &'a mut C,
    angles: [f32; 3],
    hover_n: f64,
    rotors: usize,
    /// The controller had no attitude entry.
    unsupported: bool,
}

impl<C: ApiController + ?Sized> sim::Controller for Stepper<'_, C> {
    fn period(&self) -> f64 {
        self.controller.period()
    }

    /// The controller is fed the true state ([`runtime_inputs`]), never the accelerometer.
    fn reads_specific_force(&self) -> bool {
        false
    }

    fn step(&mut self, t: f64, measurement: &Measurement, reference: &ReferencePoint) -> Vec<f64> {
        let (state, _) = runtime_inputs(measurement, reference);
        let angles = if t >= STEP_AT_S {
            self.angles
        } else {
            [0.0; 3]
        };
        let tilt = (angles[0] as f64).cos() * (angles[1] as f64).cos();
        let setpoint = AttitudeSetpoint {
            angles,
            thrust: (self.hover_n / tilt.max(0.5)) as f32,
        };
        self.controller
            .step_attitude(&state, &setpoint)
            .unwrap_or_else(|| {
                self.unsupported = true;
                vec![0.0; self.rotors]
            })
    }
}

/// Seed 001's experiment on `airframe` with `design`: a `step_deg` step of Euler angle `axis`
/// (0 roll, 1 pitch, 2 yaw) from level hover, with the scenario's sensor errors (`typical`:
/// the Monte Carlo's) or none. `None` when the airframe has more rotors than the runtime
/// supports or `axis` is not an Euler angle.
pub fn attitude_step(
    airframe: &Airframe,
    design: &Design,
    axis: usize,
    step_deg: f64,
    typical_sensor_errors: bool,
) -> Option<AttitudeStep> {
    let mut controller = FlightController::new(airframe, design)?;
    attitude_step_api(
        airframe,
        &mut controller,
        axis,
        step_deg,
        typical_sensor_errors,
    )
}

/// [`attitude_step`] flown by any controller with an attitude entry (a generated crate's
/// `Controller` through its tests' adapter); `None` when `axis` is not an Euler angle or the
/// controller has no attitude entry.
pub fn attitude_step_api<C: ApiController + ?Sized>(
    airframe: &Airframe,
    controller: &mut C,
    axis: usize,
    step_deg: f64,
    typical_sensor_errors: bool,
) -> Option<AttitudeStep> {
    if axis > 2 {
        return None;
    }
    let mut angles = [0.0f32; 3];
    angles[axis] = step_deg.to_radians() as f32;
    let mut stepper = Stepper {
        controller,
        angles,
        hover_n: airframe.body.mass * airframe.body.gravity,
        rotors: airframe.rotor_count(),
        unsupported: false,
    };
    let mut scenario = Scenario::new(
        "attitude_step",
        STEP_AT_S + HOLD_S,
        Trajectory::Hover {
            position: Vector3::new(0.0, 0.0, -1.0),
            yaw: 0.0,
        },
    );
    if typical_sensor_errors {
        scenario.sensors = sim::SensorErrors::typical();
    }
    // The vehicle accelerates sideways at the tilt: only the attitude is judged here.
    scenario.envelope.max_position_error_m = f64::INFINITY;
    let run = sim::simulate(&Model::from_airframe(airframe), &scenario, &mut stepper);
    (!stepper.unsupported).then(|| measure(&run.samples, axis, step_deg))
}

fn measure(samples: &[sim::Sample], axis: usize, step_deg: f64) -> AttitudeStep {
    let target = step_deg.to_radians();
    let after: Vec<(f64, f64)> = samples
        .iter()
        .filter(|s| s.t >= STEP_AT_S)
        .map(|s| (s.t, s.euler[axis]))
        .collect();
    let crossing = |share: f64| {
        after
            .iter()
            .find(|(_, a)| a / target >= share)
            .map_or(f64::INFINITY, |(t, _)| *t)
    };
    let rise_time_s = crossing(0.9) - crossing(0.1);
    let peak = after.iter().map(|(_, a)| a / target).fold(0.0, f64::max);
    let end = STEP_AT_S + HOLD_S;
    let tail: Vec<f64> = after
        .iter()
        .filter(|(t, _)| *t >= end - 1.0)
        .map(|(_, a)| (a - target).abs().to_degrees())
        .collect();
    let steady_state_error_deg = if tail.is_empty() {
        f64::INFINITY
    } else {
        tail.iter().sum::<f64>() / tail.len() as f64
    };
    let cross_coupling_deg = samples
        .iter()
        .flat_map(|s| {
            (0..3)
                .filter(move |k| *k != axis)
                .map(move |k| s.euler[k].abs().to_degrees())
        })
        .fold(0.0, f64::max);
    AttitudeStep {
        axis,
        step_deg,
        rise_time_s: if rise_time_s.is_nan() {
            f64::INFINITY
        } else {
            rise_time_s
        },
        overshoot_pct: (100.0 * (peak - 1.0)).max(0.0),
        steady_state_error_deg,
        cross_coupling_deg,
    }
}
