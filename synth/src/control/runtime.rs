//! From a [`Design`] to the runtime crate's [`CascadeConfig`], and a host handle that flies the
//! runtime's own f32 cascade in the simulator for any rotor count (the very code a generated
//! crate runs: there is no host-only copy of the control laws).

use rotorgen_runtime::control::attitude::{AttitudeGains, AttitudeLaw};
use rotorgen_runtime::control::backstepping::{BacksteppingGains, DifferentiatorGains};
use rotorgen_runtime::control::cascade::{
    AttitudeSetpoint, Cascade, CascadeConfig, CascadeOutput, ControlLaw, VehicleState,
};
use rotorgen_runtime::control::drag::DragModel;
use rotorgen_runtime::control::euler_pid::EulerPidGains;
use rotorgen_runtime::control::fuzzy::{FuzzyGains, Tsk};
use rotorgen_runtime::control::lqr::LqrGains;
use rotorgen_runtime::control::motor::{MotorMap, SpeedGains};
use rotorgen_runtime::control::observer::ObserverGains;
use rotorgen_runtime::control::position::{PositionGains, PositionSetpoint, VehicleLimits};
use rotorgen_runtime::control::rate::RateGains;
use rotorgen_runtime::control::transition::TransitionGains;

use super::Design;
use crate::allocation::embedded::EmbeddedTables;
use crate::allocation::{AllocationProblem, AllocationSettings};
use crate::sim::{Measurement, ReferencePoint};
use crate::spec::{Airframe, AttitudeLawChoice};

fn f32s<const K: usize>(x: &[f64; K]) -> [f32; K] {
    x.map(|v| v as f32)
}

fn per_rotor<const N: usize>(
    airframe: &Airframe,
    f: impl Fn(&crate::spec::Rotor) -> f64,
) -> [f32; N] {
    let mut out = [0.0; N];
    for (o, r) in out.iter_mut().zip(&airframe.rotors) {
        *o = f(r) as f32;
    }
    out
}

/// The runtime's gains for an observer design (`OFF` for none).
fn observer_gains(design: Option<&super::design::ObserverDesign>) -> ObserverGains {
    design.map_or(ObserverGains::OFF, |o| ObserverGains {
        gamma: o.gamma as f32,
        chi: o.chi as f32,
        layer: o.layer as f32,
        max_estimate: o.max_estimate as f32,
        model_lag: o.model_lag as f32,
        lead: o.lead_s as f32,
    })
}

/// The law the design's synthesis chose, in the runtime's form.
fn control_law(design: &Design) -> ControlLaw {
    if let Some(l) = &design.lqr {
        let k = std::array::from_fn(|i| {
            // Each row is one wrench axis's sum over the state: its rounding noise (1e-11
            // beside gains of order one) is flushed against the row's largest gain.
            let mut row: Vec<f64> = l.k.get(i).cloned().unwrap_or_default();
            crate::numerics::flush_noise(row.iter_mut());
            std::array::from_fn(|j| row.get(j).map_or(0.0, |x| *x as f32))
        });
        return ControlLaw::Lqr(LqrGains {
            lag_decay: l.lag_decay as f32,
            max_position_error: l.max_position_error_m as f32,
            columns: rotorgen_runtime::control::lqr::nonzero_columns(&k),
            k,
        });
    }
    if let Some(b) = &design.backstepping {
        let [r11, r21, r12, r22] = b.r.map(|x| x as f32);
        return ControlLaw::Backstepping(BacksteppingGains {
            lambda: f32s(&b.lambda),
            kr: f32s(&b.kr),
            ki: f32s(&b.ki),
            max_integral: b.max_integral as f32,
            c_attitude: f32s(&b.c_attitude),
            c_rate: f32s(&b.c_rate),
            coupling: b.coupling as f32,
            differentiator: DifferentiatorGains {
                kappa: b.kappa_s as f32,
                r11,
                r21,
                r12,
                r22,
                max_derivative: b.max_derivative as f32,
            },
        });
    }
    if let Some(p) = &design.euler_pid {
        return ControlLaw::EulerPid(EulerPidGains {
            position_kp: f32s(&p.position_kp),
            position_ki: f32s(&p.position_ki),
            integral_weight: f32s(&p.integral_weight),
            position_kd: f32s(&p.position_kd),
            max_position_integral: p.max_position_integral as f32,
            attitude_kp: f32s(&p.attitude_kp),
            attitude_ki: f32s(&p.attitude_ki),
            attitude_kd: f32s(&p.attitude_kd),
            max_attitude_integral: f32s(&p.max_attitude_integral),
        });
    }
    if let Some(f) = &design.fuzzy {
        let tsk = |t: &super::fuzzy::TskDesign| Tsk {
            error_scale: t.error_scale as f32,
            rate_scale: t.rate_scale as f32,
            consequents: t.consequents.map(|c| c as f32),
        };
        return ControlLaw::Fuzzy(FuzzyGains {
            position: f.position.each_ref().map(tsk),
            attitude: f.attitude.each_ref().map(tsk),
        });
    }
    ControlLaw::Cascade
}

/// The runtime configuration for `airframe` with `N` rotors (`None` when `N` is not its rotor
/// count). Constants are computed in f64 and rounded once.
pub fn cascade_config<const N: usize>(
    airframe: &Airframe,
    design: &Design,
) -> Option<CascadeConfig<N>> {
    if airframe.rotor_count() != N {
        return None;
    }
    let problem = AllocationProblem::new(airframe, AllocationSettings::from_spec(airframe));
    let allocator = EmbeddedTables::new(&problem).ok()?.to_runtime::<N, f32>()?;
    let period = design.period();
    let l = &design.limits;
    let r = &design.rate;
    let j = airframe.body.inertia;
    Some(CascadeConfig {
        period: period as f32,
        attitude_divider: design.attitude_divider,
        position_divider: design.position_divider,
        vehicle: VehicleLimits {
            mass: airframe.body.mass as f32,
            gravity: airframe.body.gravity as f32,
            min_thrust: l.min_thrust_n as f32,
            max_thrust: l.max_thrust_n as f32,
        },
        inertia: std::array::from_fn(|a| std::array::from_fn(|b| j[(a, b)] as f32)),
        // Validation guarantees a positive definite tensor.
        inertia_inverse: {
            let inverse = j.try_inverse().unwrap_or_else(nalgebra::Matrix3::identity);
            std::array::from_fn(|a| std::array::from_fn(|b| inverse[(a, b)] as f32))
        },
        rate_observer: observer_gains(design.rate_observer.as_ref()),
        velocity_observer: observer_gains(design.velocity_observer.as_ref()),
        transition: design
            .transition
            .map_or(TransitionGains::OFF, |t| TransitionGains {
                min_duration: t.min_duration_s as f32,
                min_jump: t.min_jump_m as f32,
                max_speed: t.max_speed_m_s as f32,
                max_accel: t.max_accel_m_s2 as f32,
            }),
        drag: design
            .drag_feedforward
            .map_or(DragModel::NONE, |d| DragModel {
                linear: d.linear_per_s.map(|row| row.map(|x| x as f32)),
                quadratic: d.quadratic_per_m.map(|x| x as f32),
            }),
        position: PositionGains {
            kp: f32s(&design.position.kp),
            kv: f32s(&design.position.kv),
            // Under LQR the position loop only turns the reference into attitude and thrust
            // feedforward (it is fed the reference as its measurement); with no integral a
            // reference faster than max_speed cannot wind one up.
            ki: if design.lqr.is_some() {
                [0.0; 3]
            } else {
                f32s(&design.position.ki)
            },
            max_speed: l.max_speed_m_s as f32,
            max_accel: l.max_accel_m_s2 as f32,
            max_integral: design.position.max_integral as f32,
            tan_max_tilt: l.max_tilt_rad.tan() as f32,
            max_brake: l.position_brake_m_s2 as f32,
        },
        attitude_law: match design.attitude_law {
            AttitudeLawChoice::Geometric => AttitudeLaw::Geometric,
            AttitudeLawChoice::Euler => AttitudeLaw::Euler,
        },
        attitude: AttitudeGains {
            kp: f32s(&design.attitude_kp),
            max_rate: f32s(&l.max_rate_rad_s),
            max_accel: f32s(&l.attitude_accel_rad_s2),
        },
        rate: RateGains {
            kp: f32s(&r.kp),
            ki: f32s(&r.ki),
            kd: f32s(&r.kd),
            derivative_cutoff: r.derivative_cutoff as f32,
            error_limit: f32s(&l.max_rate_rad_s.map(|w| 2.0 * w)),
            output_limit: f32s(&l.max_torque_nm.map(|t| t.min(f32::MAX as f64))),
            integral_limit: f32s(&r.integral_limit.map(|t| t.min(f32::MAX as f64))),
        },
        allocator,
        omega_min: per_rotor(airframe, |r| r.omega_min),
        omega_max: per_rotor(airframe, |r| r.omega_max),
        max_step: per_rotor(airframe, |r| r.max_acceleration * period),
        motor: MotorMap {
            slope: per_rotor(airframe, |r| r.esc.a),
            offset: per_rotor(airframe, |r| r.esc.b),
        },
        speed_loop: design.speed_loop.map(|s| SpeedGains {
            kp: s.kp as f32,
            ki: s.ki as f32,
            max_integral: s.max_integral as f32,
        }),
        law: control_law(design),
    })
}

/// One step's output, rotor count erased.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutput {
    /// Rotor speed commands, rad/s.
    pub rotor_speed: Vec<f64>,
    /// Throttles, 0 to 1.
    pub throttle: Vec<f64>,
    /// Some working rotor at a bound.
    pub saturated: bool,
    /// Some input was not finite.
    pub input_fault: bool,
    /// Allocation subproblem solves.
    pub iterations: u32,
}

trait Fly: Send {
    fn step(&mut self, state: &VehicleState, setpoint: &PositionSetpoint) -> StepOutput;
    fn step_attitude(&mut self, state: &VehicleState, setpoint: &AttitudeSetpoint) -> StepOutput;
    fn set_failed_rotors(&mut self, mask: u32);
}

struct Sized<const N: usize> {
    config: CascadeConfig<N>,
    cascade: Cascade<N>,
}

fn step_output<const N: usize>(out: &CascadeOutput<N>) -> StepOutput {
    StepOutput {
        rotor_speed: out.rotor_speed.iter().map(|w| *w as f64).collect(),
        throttle: out.throttle.iter().map(|t| *t as f64).collect(),
        saturated: out.status.saturated,
        input_fault: out.status.input_fault,
        iterations: out.status.iterations,
    }
}

impl<const N: usize> Fly for Sized<N> {
    fn step(&mut self, state: &VehicleState, setpoint: &PositionSetpoint) -> StepOutput {
        step_output(&self.cascade.step(&self.config, state, setpoint))
    }
    fn step_attitude(&mut self, state: &VehicleState, setpoint: &AttitudeSetpoint) -> StepOutput {
        step_output(&self.cascade.step_attitude(&self.config, state, setpoint))
    }
    fn set_failed_rotors(&mut self, mask: u32) {
        self.cascade.set_failed_rotors(mask);
    }
}

/// The runtime cascade for an airframe, flyable by the simulator through
/// `synth::verify::fly_api` (verify depends on control, never the reverse).
pub struct FlightController {
    inner: Box<dyn Fly>,
    period: f64,
}

/// Time between a rotor failing and the firmware flagging it to the controller, s.
pub const FAILURE_DETECTION_S: f64 = 0.05;

impl FlightController {
    /// The cascade for `airframe` with `design`'s gains (`None` for more than 32 rotors).
    pub fn new(airframe: &Airframe, design: &Design) -> Option<Self> {
        let inner = crate::with_rotor_count!(airframe.rotor_count(), N => {
            cascade_config::<N>(airframe, design).map(|config| {
                Box::new(Sized::<N> { config, cascade: Cascade::new() }) as Box<dyn Fly>
            })
        })??;
        Some(Self {
            inner,
            period: design.period(),
        })
    }

    /// Base period, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// One step on runtime types.
    pub fn step_state(&mut self, state: &VehicleState, setpoint: &PositionSetpoint) -> StepOutput {
        self.inner.step(state, setpoint)
    }

    /// One step holding an attitude command (`Cascade::step_attitude`).
    pub fn step_attitude(
        &mut self,
        state: &VehicleState,
        setpoint: &AttitudeSetpoint,
    ) -> StepOutput {
        self.inner.step_attitude(state, setpoint)
    }

    /// Sets the failed-rotor mask now.
    pub fn set_failed_rotors(&mut self, mask: u32) {
        self.inner.set_failed_rotors(mask);
    }
}

fn v32(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// The runtime's inputs for a simulator measurement and reference.
pub fn runtime_inputs(m: &Measurement, r: &ReferencePoint) -> (VehicleState, PositionSetpoint) {
    let q = m.attitude.quaternion();
    (
        VehicleState {
            position: v32(&m.position),
            velocity: v32(&m.velocity),
            attitude: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
            angular_velocity: v32(&m.angular_velocity),
        },
        PositionSetpoint {
            position: v32(&r.position),
            velocity: v32(&r.velocity),
            acceleration: v32(&r.acceleration),
            jerk: v32(&r.jerk),
            yaw: r.yaw as f32,
            yaw_rate: r.yaw_rate as f32,
        },
    )
}
