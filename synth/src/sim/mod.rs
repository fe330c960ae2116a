//! The simulator every controller is flown in: fixed-step RK4 on [`crate::model`], the
//! controller called at its own period with zero-order hold on its outputs and a computation
//! delay, disturbances, sensor errors and rotor faults from a [`Scenario`] (data shared by tests,
//! benchmarks and the CLI), a time series and summary metrics per run, and a Monte Carlo runner
//! that is deterministic per seed whatever the thread count.

pub mod disturbance;
pub mod scenario;
pub mod sensors;
pub mod trajectory;

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::model::{
    Derivative, Model, Rk4Workspace, RotorHealth, StageEnvironment, State, rk4_step_into,
};
pub use disturbance::{Disturbance, SensorErrors};
pub use scenario::{Envelope, Fault, FaultKind, Initial, Scenario, Uncertainty};
pub use trajectory::{ReferencePoint, Trajectory};

/// What a controller sees at a tick: the state as measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Position, world NED, m.
    pub position: Vector3<f64>,
    /// Velocity, world NED, m/s.
    pub velocity: Vector3<f64>,
    /// Attitude, body to world (exact: attitude estimation is the firmware's business).
    pub attitude: UnitQuaternion<f64>,
    /// Gyro: body rates plus bias and noise, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Accelerometer: specific force in the body frame plus bias and noise, m/s^2 (NaN in a
    /// flight whose controller does not read it, [`Controller::reads_specific_force`]).
    pub specific_force: Vector3<f64>,
    /// The magnetometer, the position source and the barometer at this tick
    /// ([`Scenario::sensor_suite`]).
    pub sensors: sensors::SensorSample,
}

/// A controller the simulator can fly: anything that turns measurements and references into
/// rotor speed commands at a fixed period.
pub trait Controller {
    /// Period between calls to [`Controller::step`], s.
    fn period(&self) -> f64;
    /// Rotor speed commands (rad/s) for the measurement and reference at time `t`.
    fn step(&mut self, t: f64, measurement: &Measurement, reference: &ReferencePoint) -> Vec<f64>;
    /// Whether [`Controller::step`] reads [`Measurement::specific_force`]. When it does not
    /// the simulator skips the state derivative that gives it (a fifth of the model's
    /// evaluations in a flight) and passes NaN there. Yes by default.
    fn reads_specific_force(&self) -> bool {
        true
    }
    /// A measurement of the pre-roll (`t < 0`, [`Scenario::preroll_s`]): the sensors run,
    /// the vehicle does not fly yet. Nothing by default.
    fn preroll(&mut self, _t: f64, _measurement: &Measurement) {}
}

/// An open-loop controller replaying rotor commands: `script` lists `(time, commands)`, each
/// held until the next.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedCommands {
    /// Call period, s.
    pub period: f64,
    /// `(from time, commands)`, in time order.
    pub script: Vec<(f64, Vec<f64>)>,
}

impl Controller for ScriptedCommands {
    fn period(&self) -> f64 {
        self.period
    }
    fn reads_specific_force(&self) -> bool {
        false
    }
    fn step(&mut self, t: f64, _: &Measurement, _: &ReferencePoint) -> Vec<f64> {
        self.script
            .iter()
            .rev()
            .find(|(from, _)| *from <= t + 1e-12)
            .or(self.script.first())
            .map(|(_, c)| c.clone())
            .unwrap_or_default()
    }
}

/// One recorded instant (at each controller tick).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Position, m.
    pub position: Vector3<f64>,
    /// Velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Attitude as Z-Y-X Euler angles (roll, pitch, yaw), rad.
    pub euler: [f64; 3],
    /// Body rates, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Rotor speeds, rad/s.
    pub rotor_speed: Vec<f64>,
    /// Commands being applied (after hold and delay), rad/s.
    pub command: Vec<f64>,
    /// The reference.
    pub reference: ReferencePoint,
    /// Wind, m/s, and external force, N, acting now.
    pub wind: Vector3<f64>,
    /// See [`Sample::wind`].
    pub force: Vector3<f64>,
    /// Angular acceleration disturbance on the body rates, rad/s^2.
    pub angular_disturbance: Vector3<f64>,
}

/// Summary of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Largest position error after the start-up, m.
    pub max_position_error_m: f64,
    /// RMS position error after the start-up, m.
    pub rms_position_error_m: f64,
    /// Largest angle between the attitude and level flight at the reference heading, deg.
    pub max_attitude_error_deg: f64,
    /// Largest tilt from level, deg.
    pub max_tilt_deg: f64,
    /// Largest roll/pitch body rate `sqrt(p^2 + q^2)` after the start-up, rad/s.
    pub max_roll_pitch_rate_rad_s: f64,
    /// Fraction of ticks at which some working rotor's command was at or beyond a speed limit.
    pub saturated_fraction: f64,
    /// Time spent so, s.
    pub saturated_time_s: f64,
    /// Every sample finite; position error, tilt, attitude error and body rates within the
    /// envelope (yaw error and yaw rate excepted when it is yaw-free).
    pub envelope_ok: bool,
    /// Simulated time actually flown, s: the scenario's duration, or less when the state
    /// became non-finite and the run stopped (the errors above then cover every finite tick,
    /// start-up included, so an early stop never reads as a perfect flight).
    pub flown_s: f64,
}

/// A run: its time series and metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: String,
    /// Seed the run used.
    pub seed: u64,
    /// One sample per controller tick (none when the scenario does not record them,
    /// [`Scenario::record_samples`]).
    pub samples: Vec<Sample>,
    /// The gyro bias this run drew, rad/s, body (what an estimator's bias estimate is judged
    /// against).
    pub gyro_bias: Vector3<f64>,
    /// Summary.
    pub metrics: Metrics,
    /// State at the end.
    pub final_state: State,
}

/// Metrics ignore the first seconds while the vehicle settles onto the reference.
pub const STARTUP_S: f64 = 2.0;

/// Each rotor's health at time `t` under `faults`, written into `health` (one entry per rotor).
fn health_at(faults: &[Fault], t: f64, health: &mut [RotorHealth]) {
    health.fill(RotorHealth::Nominal);
    for f in faults.iter().filter(|f| f.time <= t) {
        if let Some(h) = health.get_mut(f.rotor) {
            *h = match f.kind {
                FaultKind::Stop => RotorHealth::Stopped,
                FaultKind::ThrustLoss(lost) => RotorHealth::Degraded((1.0 - lost).clamp(0.0, 1.0)),
            };
        }
    }
}

/// Feeds [`Controller::preroll`] the measurements of the [`Scenario::preroll_s`] before
/// `t = 0`: the vehicle moving unaccelerated with its initial velocity and attitude, so that
/// it arrives at its initial state at `t = 0`. Its IMU noise comes from a stream of its own,
/// so a pre-roll changes no draw of the flight itself.
fn preroll(
    scenario: &Scenario,
    model: &Model,
    initial: &State,
    biases: &disturbance::SensorBiases,
    sensor_state: &mut sensors::SensorState,
    controller: &mut dyn Controller,
) {
    let period = controller.period().max(1e-6);
    let ticks = (scenario.preroll_s.max(0.0) / period).round();
    if !(1.0..1e9).contains(&ticks) {
        return;
    }
    let ticks = ticks as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed ^ 0x0070_7265_726f_6c6c);
    let mut estimate = disturbance::EstimateError::default();
    let decay = disturbance::NoiseDecay::new(&scenario.sensors, period);
    let g = Vector3::new(0.0, 0.0, model.gravity);
    let start = -(ticks as f64) * period;
    sensor_state.start_at(start);
    for k in 0..ticks {
        let t = start + k as f64 * period;
        let position = initial.position + initial.velocity * t;
        let [dp, dv, dg, da] =
            disturbance::measurement_noise(&scenario.sensors, &mut rng, &mut estimate, &decay);
        let measurement = Measurement {
            position: position + dp,
            velocity: initial.velocity + dv,
            attitude: initial.attitude,
            angular_velocity: biases.gyro + sensor_state.gyro_walk() + dg,
            specific_force: initial.attitude.inverse() * (-g) + biases.accel + da,
            sensors: sensor_state.sample(
                t,
                period,
                &sensors::Truth {
                    position: &position,
                    velocity: &initial.velocity,
                    attitude: &initial.attitude,
                    start_down: initial.position.z,
                },
            ),
        };
        controller.preroll(t, &measurement);
    }
}

/// Flies `controller` through `scenario` on `model` (perturbed by the scenario's uncertainty).
pub fn simulate(model: &Model, scenario: &Scenario, controller: &mut dyn Controller) -> RunResult {
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
    let truth = scenario.truth_aero.apply(model);
    let model = scenario
        .uncertainty
        .apply(&truth, scenario.truth_aero, &mut rng);
    let n = model.rotor_count();
    let period = controller.period().max(1e-6);
    let substeps = scenario.substeps.max(1);
    let h = period / substeps as f64;
    let delay = scenario.computation_delay.unwrap_or(period).max(0.0);
    let biases = disturbance::SensorBiases::draw(&scenario.sensors, &mut rng);
    let mut turbulence = disturbance::DisturbanceState::new(&scenario.disturbances);
    let mut estimate = disturbance::EstimateError::default();
    let decay = disturbance::NoiseDecay::new(&scenario.sensors, period);
    let mut sensor_state = sensors::SensorState::new(scenario.seed, &scenario.sensor_suite);

    let start = scenario.trajectory.sample(0.0);
    let (mut state, mut applied) = scenario.initial.resolve(&model, &start);
    let start_down = state.position.z;
    preroll(
        scenario,
        &model,
        &state,
        &biases,
        &mut sensor_state,
        controller,
    );
    let mut pending: VecDeque<(f64, Vec<f64>)> = VecDeque::new();
    let ticks = (scenario.duration / period).round().max(0.0) as usize;
    let mut samples = Vec::with_capacity(if scenario.record_samples { ticks } else { 0 });
    // Ticks flown, recorded or not.
    let mut flown = 0usize;
    let (mut max_err, mut sum_sq, mut counted) = (0.0f64, 0.0f64, 0usize);
    // Over every finite tick, start-up included: what an early stop reports.
    let (mut max_err_all, mut sum_sq_all, mut counted_all) = (0.0f64, 0.0f64, 0usize);
    let mut max_att_all = 0.0f64;
    // After the start-up: tilt (the attitude error of a yaw-free envelope) and body rates.
    let (mut max_tilt_after, mut max_rp_rate, mut max_yaw_rate) = (0.0f64, 0.0f64, 0.0f64);
    let (mut max_att, mut max_tilt, mut saturated) = (0.0f64, 0.0f64, 0usize);
    let mut finite = true;
    let g = Vector3::new(0.0, 0.0, model.gravity);
    let mut health = vec![RotorHealth::Nominal; n];
    let mut workspace = Rk4Workspace::new(n);
    let mut measured = Derivative::zeros(n);
    let reads_specific_force = controller.reads_specific_force();
    let state_free = !disturbance::DisturbanceState::reads_state(&scenario.disturbances);
    let mut heading = (0.0f64, UnitQuaternion::identity());

    for k in 0..ticks {
        let t = k as f64 * period;
        let reference = scenario.trajectory.sample(t);
        health_at(&scenario.faults, t, &mut health);
        let env = turbulence.environment(&scenario.disturbances, t, &state);
        let specific_force = if reads_specific_force {
            model.derivative_into(&state, &applied, &health, &env, &mut measured);
            state.attitude.inverse() * (measured.velocity - g)
        } else {
            Vector3::repeat(f64::NAN)
        };
        let [dp, dv, dg, da] =
            disturbance::measurement_noise(&scenario.sensors, &mut rng, &mut estimate, &decay);
        let measurement = Measurement {
            position: state.position + dp,
            velocity: state.velocity + dv,
            attitude: state.attitude,
            angular_velocity: state.angular_velocity + biases.gyro + sensor_state.gyro_walk() + dg,
            specific_force: specific_force + biases.accel + da,
            sensors: sensor_state.sample(
                t,
                period,
                &sensors::Truth {
                    position: &state.position,
                    velocity: &state.velocity,
                    attitude: &state.attitude,
                    start_down,
                },
            ),
        };
        let command = controller.step(t, &measurement, &reference);
        pending.push_back((t + delay, command));

        // Metrics and the sample describe the state at this tick.
        let error = (state.position - reference.position).norm();
        // The reference heading changes on few ticks; its level attitude is three sines and
        // cosines, so it is kept while the heading is the same number.
        if heading.0.to_bits() != reference.yaw.to_bits() {
            heading = (
                reference.yaw,
                UnitQuaternion::from_euler_angles(0.0, 0.0, reference.yaw),
            );
        }
        let level_at_heading = heading.1;
        let attitude_error = state.attitude.angle_to(&level_at_heading).to_degrees();
        let tilt = (state.attitude * Vector3::z())
            .angle(&Vector3::z())
            .to_degrees();
        if error.is_finite() {
            max_err_all = max_err_all.max(error);
            sum_sq_all += error * error;
            counted_all += 1;
            max_att_all = max_att_all.max(attitude_error);
        }
        if t >= STARTUP_S - 1e-12 {
            max_tilt_after = max_tilt_after.max(tilt);
            let w = &state.angular_velocity;
            max_rp_rate = max_rp_rate.max(w.x.hypot(w.y));
            max_yaw_rate = max_yaw_rate.max(w.z.abs());
            max_err = max_err.max(error);
            sum_sq += error * error;
            counted += 1;
            max_att = max_att.max(attitude_error);
        }
        max_tilt = max_tilt.max(tilt);
        // A stopped rotor sits at zero by definition; saturation is about the working ones.
        if applied
            .iter()
            .zip(&model.rotors)
            .zip(&health)
            .filter(|(_, h)| !matches!(h, RotorHealth::Stopped))
            .any(|((c, r), _)| *c <= r.omega_min + 1e-9 || *c >= r.omega_max - 1e-9)
        {
            saturated += 1;
        }
        finite &= error.is_finite() && state.rotor_speed.iter().all(|w| w.is_finite());
        flown += 1;
        if scenario.record_samples {
            let (roll, pitch, yaw) = state.attitude.euler_angles();
            samples.push(Sample {
                t,
                position: state.position,
                velocity: state.velocity,
                euler: [roll, pitch, yaw],
                angular_velocity: state.angular_velocity,
                rotor_speed: state.rotor_speed.clone(),
                command: applied.clone(),
                reference,
                wind: env.wind,
                force: env.force,
                angular_disturbance: env.angular_acceleration,
            });
        }
        if !finite {
            break;
        }

        for s in 0..substeps {
            let now = t + s as f64 * h;
            while pending.front().is_some_and(|(at, _)| *at <= now + 1e-9) {
                if let Some((_, c)) = pending.pop_front() {
                    applied = c;
                }
            }
            health_at(&scenario.faults, now, &mut health);
            // Turbulence is a sampled random process: its filter state is held over the step.
            let at = |at: f64, s: &State| turbulence.environment(&scenario.disturbances, at, s);
            let stages = StageEnvironment {
                at: &at,
                // The first substep starts from the tick's state at the tick's time, with the
                // turbulence not yet advanced: the environment measured above.
                start: (s == 0).then_some(env),
                state_free,
            };
            rk4_step_into(
                &model,
                &mut state,
                now,
                &applied,
                &health,
                stages,
                h,
                &mut workspace,
            );
            turbulence.advance(&scenario.disturbances, h, &mut rng);
        }
    }
    let flown_s = flown as f64 * period;
    if !finite || flown < ticks {
        // The run stopped early: report what was flown, not the empty after-start-up window.
        max_err = max_err_all;
        max_att = max_att_all;
        sum_sq = sum_sq_all;
        counted = counted_all;
    }
    let rms = if counted > 0 {
        (sum_sq / counted as f64).sqrt()
    } else {
        0.0
    };
    let e = &scenario.envelope;
    let attitude_in = if e.yaw_free {
        max_tilt_after <= e.max_attitude_error_deg
    } else {
        max_att <= e.max_attitude_error_deg && max_yaw_rate <= e.max_body_rate_rad_s
    };
    let envelope_ok = finite
        && flown == ticks
        && max_err <= e.max_position_error_m
        && max_tilt <= e.max_tilt_deg
        && max_rp_rate <= e.max_body_rate_rad_s
        && attitude_in;
    RunResult {
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        gyro_bias: biases.gyro + sensor_state.gyro_walk(),
        metrics: Metrics {
            max_position_error_m: max_err,
            rms_position_error_m: rms,
            max_attitude_error_deg: max_att,
            max_tilt_deg: max_tilt,
            max_roll_pitch_rate_rad_s: max_rp_rate,
            saturated_fraction: if ticks > 0 {
                saturated as f64 / ticks as f64
            } else {
                0.0
            },
            saturated_time_s: saturated as f64 * period,
            envelope_ok,
            flown_s,
        },
        samples,
        final_state: state,
    }
}

/// How a step response went along one world axis that the step moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AxisStep {
    /// `north`, `east` or `down`.
    pub axis: &'static str,
    /// The step along this axis, m (signed, NED).
    pub step_m: f64,
    /// Time from the step until this coordinate stays within 2 % of its own step of the
    /// target, s (`inf` if it never does).
    pub settling_time_s: f64,
    /// Largest travel past the target along this axis, % of this axis's step.
    pub overshoot_pct: f64,
}

/// How a step response went: per world axis that the step moves, and the worst of them (the
/// figures the acceptance judges, so a 10 % north overshoot is never averaged away by a
/// well-damped vertical response).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResponse {
    /// Worst axis: the longest settling time, s (`inf` if an axis never settles).
    pub settling_time_s: f64,
    /// Worst axis: the largest overshoot, % of that axis's step.
    pub overshoot_pct: f64,
    /// Every axis the step moves by more than 1 % of its length, north, east, down order.
    pub axes: Vec<AxisStep>,
}

/// World axes' names, NED.
const AXIS_NAMES: [&str; 3] = ["north", "east", "down"];

/// Settling time and overshoot of `samples` responding to a step from `from` to `to` at `at`,
/// per world axis the step moves (by more than 1 % of its length), and the worst of them.
/// An axis settles when its own coordinate stays within 2 % of its own step of the target;
/// an axis the step does not move is not judged (cross-coupling shows in the position error).
pub fn step_response(
    samples: &[Sample],
    from: &Vector3<f64>,
    to: &Vector3<f64>,
    at: f64,
) -> StepResponse {
    let step = to - from;
    let size = step.norm();
    let after: Vec<&Sample> = samples.iter().filter(|s| s.t >= at - 1e-12).collect();
    let axes: Vec<AxisStep> = (0..3)
        .filter(|&k| size > 0.0 && step[k].abs() > 0.01 * size)
        .map(|k| axis_step(&after, k, from[k], to[k], at))
        .collect();
    StepResponse {
        settling_time_s: axes.iter().map(|a| a.settling_time_s).fold(0.0, f64::max),
        overshoot_pct: axes.iter().map(|a| a.overshoot_pct).fold(0.0, f64::max),
        axes,
    }
}

/// One axis's settling and overshoot; `after` holds the samples from the step on.
fn axis_step(after: &[&Sample], k: usize, from: f64, to: f64, at: f64) -> AxisStep {
    let step = to - from;
    let last_outside = after
        .iter()
        .rev()
        .find(|s| (s.position[k] - to).abs() > 0.02 * step.abs())
        .map(|s| s.t);
    let settling_time_s = match (last_outside, after.last()) {
        (None, _) => 0.0,
        (Some(t), Some(end)) if t < end.t => t - at,
        _ => f64::INFINITY,
    };
    // Travel as a fraction of the step, signed so that past the target is above 1.
    let travel = after
        .iter()
        .map(|s| (s.position[k] - from) / step)
        .fold(f64::NEG_INFINITY, f64::max);
    AxisStep {
        axis: AXIS_NAMES[k],
        step_m: step,
        settling_time_s,
        overshoot_pct: ((travel - 1.0) * 100.0).max(0.0),
    }
}

/// Runs every scenario in parallel (rayon), each with a fresh controller from `controller`.
/// Results are in scenario order and each depends only on its scenario (seed included), so the
/// output is identical whatever the number of threads.
pub fn run_many<C, F>(model: &Model, scenarios: &[Scenario], controller: F) -> Vec<RunResult>
where
    C: Controller,
    F: Fn(&Scenario) -> C + Sync,
{
    scenarios
        .par_iter()
        .map(|s| {
            let mut c = controller(s);
            simulate(model, s, &mut c)
        })
        .collect()
}

#[cfg(test)]
mod tests;
