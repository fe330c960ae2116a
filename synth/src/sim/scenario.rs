//! A scenario is data: initial state, reference, disturbances, sensor errors, faults, model
//! uncertainty, duration and seed. The named standard scenarios live here so tests, benchmarks
//! and the CLI fly the same ones.

use nalgebra::{UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;

use super::disturbance::{Disturbance, SensorErrors, spread_factor};
use super::trajectory::{ReferencePoint, Trajectory};
use crate::model::{Model, State, TruthAero};

/// How a rotor fails.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// The rotor stops.
    Stop,
    /// The rotor loses this fraction (0 to 1) of its thrust and reaction torque.
    ThrustLoss(f64),
}

/// A rotor fault from `time` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// 0-based rotor index.
    pub rotor: usize,
    /// Onset, s.
    pub time: f64,
    /// What happens.
    pub kind: FaultKind,
}

/// Where a run starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Initial {
    /// At rest on the reference's first point, level at its heading, rotors at hover speed.
    HoverAtReference,
    /// A given state, with rotor commands equal to its rotor speeds.
    State(State),
}

impl Initial {
    /// The initial state and the commands assumed already applied.
    pub fn resolve(&self, model: &Model, start: &ReferencePoint) -> (State, Vec<f64>) {
        match self {
            Initial::HoverAtReference => {
                let mut s = model.hover_trim().unwrap_or_else(|| State {
                    position: Vector3::zeros(),
                    velocity: Vector3::zeros(),
                    attitude: UnitQuaternion::identity(),
                    angular_velocity: Vector3::zeros(),
                    rotor_speed: model.rotors.iter().map(|r| r.omega_min).collect(),
                });
                s.position = start.position;
                s.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, start.yaw);
                let command = s.rotor_speed.clone();
                (s, command)
            }
            Initial::State(s) => (s.clone(), s.rotor_speed.clone()),
        }
    }
}

/// Limits a run must stay within.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Largest position error after the start-up, m.
    pub max_position_error_m: f64,
    /// Largest tilt at any time, deg.
    pub max_tilt_deg: f64,
    /// Largest attitude error after the start-up (the angle to level flight at the reference
    /// heading, so yaw counts), deg; with `yaw_free` only the tilt counts.
    pub max_attitude_error_deg: f64,
    /// Largest roll/pitch body rate `sqrt(p^2 + q^2)` and yaw rate `|r|` after the start-up,
    /// rad/s; with `yaw_free` the yaw rate is not bounded.
    pub max_body_rate_rad_s: f64,
    /// The vehicle has given up yaw (a failure that leaves it hovering without yaw control):
    /// yaw error and yaw rate are not part of the envelope.
    pub yaw_free: bool,
}

impl Default for Envelope {
    /// 2 m, 60 degrees of tilt and of attitude error, 2 turns per second: far outside normal
    /// tracking, well inside a crash or a spin.
    fn default() -> Self {
        Self {
            max_position_error_m: 2.0,
            max_tilt_deg: 60.0,
            max_attitude_error_deg: 60.0,
            max_body_rate_rad_s: 4.0 * std::f64::consts::PI,
            yaw_free: false,
        }
    }
}

/// Model uncertainty for Monte Carlo: each factor drawn uniformly in `[1 - x, 1 + x]` per run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Uncertainty {
    /// Mass spread.
    pub mass: f64,
    /// Inertia spread (one factor for the whole tensor).
    pub inertia: f64,
    /// Thrust coefficient spread (per rotor).
    pub ct: f64,
    /// Reaction-torque coefficient spread (per rotor).
    pub cm: f64,
    /// Aerodynamics spread: each of rotor drag, induced inflow, translational lift and
    /// parasitic drag scaled by its own factor (one per run, the same for every rotor). When
    /// the truth model carries no aerodynamics the factors scale [`TruthAero::Typical`]'s
    /// coefficients instead, so a spread of 0.5 draws rotor drag making 5 to 15 % of hover
    /// thrust per m/s; a truth of [`TruthAero::None`] is never given any.
    pub aero: f64,
}

impl Uncertainty {
    /// The model with this run's factors applied (the model itself when all spreads are 0).
    /// `truth` is the aerodynamics `model` was given (see [`Uncertainty::aero`]).
    pub fn apply(&self, model: &Model, truth: TruthAero, rng: &mut ChaCha8Rng) -> Model {
        let mut m = model.clone();
        if *self == Uncertainty::default() {
            return m;
        }
        m.mass *= spread_factor(rng, self.mass);
        let fi = spread_factor(rng, self.inertia);
        m.inertia *= fi;
        m.inertia_inv /= fi;
        for r in &mut m.rotors {
            r.ct *= spread_factor(rng, self.ct);
            r.cm *= spread_factor(rng, self.cm);
        }
        m.rebuild_effectiveness();
        if self.aero > 0.0 && truth != TruthAero::None {
            let has_aero =
                m.parasitic_drag != Vector3::zeros() || m.rotors.iter().any(|r| !r.aero.is_none());
            if !has_aero {
                m = TruthAero::Typical.apply(&m);
            }
            let factors: [f64; 4] = std::array::from_fn(|_| spread_factor(rng, self.aero));
            m.parasitic_drag *= factors[3];
            for r in &mut m.rotors {
                r.aero.drag *= factors[0];
                r.aero.induced_inflow *= factors[1];
                r.aero.translational_lift *= factors[2];
            }
        }
        m
    }
}

/// The Monte Carlo campaign's aerodynamics spread (see [`Uncertainty::aero`]): rotor drag
/// making 5 to 15 % of hover thrust per m/s when the spec gives none.
pub const MONTE_CARLO_AERO_SPREAD: f64 = 0.5;

/// The `circle` scenario's wind.
pub const CIRCLE_WIND: Disturbance = Disturbance::SinusoidalWind {
    amplitude: Vector3::new(1.0, 1.0, 0.3),
    period: Vector3::new(3.3, 5.9, 2.0),
};

/// One simulation case.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name (the CLI's `--scenario`).
    pub name: String,
    /// Duration, s.
    pub duration: f64,
    /// Initial condition.
    pub initial: Initial,
    /// Reference.
    pub trajectory: Trajectory,
    /// Disturbances (summed).
    pub disturbances: Vec<Disturbance>,
    /// Sensor errors of the IMU and of the state estimate the controller is given.
    pub sensors: SensorErrors,
    /// The sensors beyond the IMU (magnetometer, position source, barometer) that an estimator
    /// flown in the loop reads.
    pub sensor_suite: super::sensors::SensorSuite,
    /// Rotor faults.
    pub faults: Vec<Fault>,
    /// Model uncertainty.
    pub uncertainty: Uncertainty,
    /// The truth model's aerodynamics (`--truth-aero`; the controller is designed from the spec
    /// as written).
    pub truth_aero: TruthAero,
    /// Computation delay between measurement and command, s (`None`: one controller period).
    pub computation_delay: Option<f64>,
    /// Integration steps per controller period.
    pub substeps: usize,
    /// Seconds before `t = 0` during which the vehicle's sensors already run and
    /// [`Controller::preroll`](super::Controller::preroll) is fed, the vehicle moving with its
    /// initial state (at rest, for most scenarios): the estimator's power-on before take-off.
    /// 0 for none.
    pub preroll_s: f64,
    /// Limits.
    pub envelope: Envelope,
    /// Seed of every random draw in the run.
    pub seed: u64,
    /// Whether the run keeps its time series ([`RunResult::samples`](super::RunResult));
    /// without it only the metrics are computed. A flight judged on its metrics alone (the
    /// Monte Carlo checks: the envelope) spent a tenth of its time on the samples' vectors.
    pub record_samples: bool,
}

impl Scenario {
    /// This scenario flown on `sensors` by a controller of period `period` s: the IMU's
    /// noise and biases and the suite beyond it (for flights on estimates).
    pub fn on_sensors(mut self, sensors: &super::sensors::Sensors, period: f64) -> Self {
        self.sensors = super::SensorErrors::from_sensors(sensors, period);
        self.sensor_suite = *sensors;
        self
    }

    /// This scenario with its truth model's aerodynamics set to `truth` (`None`: its own).
    pub fn with_truth_aero(mut self, truth: Option<TruthAero>) -> Self {
        if let Some(t) = truth {
            self.truth_aero = t;
        }
        self
    }

    /// A scenario with no disturbance, no sensor error and no fault.
    pub fn new(name: &str, duration: f64, trajectory: Trajectory) -> Self {
        Self {
            name: name.to_string(),
            duration,
            initial: Initial::HoverAtReference,
            trajectory,
            disturbances: Vec::new(),
            sensors: SensorErrors::default(),
            sensor_suite: super::sensors::typical(),
            faults: Vec::new(),
            uncertainty: Uncertainty::default(),
            truth_aero: TruthAero::Spec,
            computation_delay: None,
            substeps: 1,
            preroll_s: 0.0,
            envelope: Envelope::default(),
            seed: 0,
            record_samples: true,
        }
    }

    /// Names [`Scenario::standard`] knows, for `rotor_count` rotors.
    pub fn standard_names(rotor_count: usize) -> Vec<String> {
        let mut names: Vec<String> = [
            "hover",
            "step",
            "helix",
            "rectangle",
            "octagonal_helix",
            "turbulence",
            "circle",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        names.extend((1..=rotor_count).map(|i| format!("rotor_failure_{i}")));
        names
    }

    /// The standard scenario `name`, or `None` when there is no such scenario.
    ///
    /// - `hover`: 10 s at 1 m altitude;
    /// - `step`: from hover, 1 m north and 1 m up at t = 1 s, 8 s;
    /// - `helix`, `rectangle`: seed 004's, 30 s, with its rate-loop disturbance;
    /// - `octagonal_helix`: seed 003's, 50 s, with its `0.5 sin(t)` N wind;
    /// - `turbulence`: 20 s hover in Dryden turbulence (1 m/s RMS, 50 m scale, 5 m/s) with typical
    ///   sensor errors;
    /// - `circle`: 20 s on a 2 m radius circle at 2 m/s, 1 m up, heading 0 (up to speed in 3 s)
    ///   in a sinusoidal wind of 1 m/s on north and east and 0.3 m/s on down (periods 3.3 s,
    ///   5.9 s and 2 s);
    /// - `rotor_failure_<i>`: rotor i stops at t = 5 s during a 15 s hover.
    pub fn standard(name: &str, rotor_count: usize) -> Option<Self> {
        let hover_at = Vector3::new(0.0, 0.0, -1.0);
        let hover = Trajectory::Hover {
            position: hover_at,
            yaw: 0.0,
        };
        let s = match name {
            "hover" => Scenario::new(name, 10.0, hover),
            "step" => Scenario::new(
                name,
                8.0,
                Trajectory::Step {
                    from: hover_at,
                    to: hover_at + Vector3::new(1.0, 0.0, -1.0),
                    at: 1.0,
                },
            ),
            "helix" => Scenario {
                disturbances: vec![Disturbance::Seed004RateDisturbance],
                ..Scenario::new(name, 30.0, Trajectory::Seed004Helix)
            },
            "rectangle" => Scenario {
                disturbances: vec![Disturbance::Seed004RateDisturbance],
                ..Scenario::new(name, 30.0, Trajectory::Seed004Rectangle { altitude: -1.0 })
            },
            "octagonal_helix" => Scenario {
                disturbances: vec![Disturbance::SinusoidalForce {
                    amplitude: Vector3::new(0.5, 0.5, 0.5),
                    omega: 1.0,
                }],
                ..Scenario::new(name, 50.0, Trajectory::octagonal_helix())
            },
            "circle" => Scenario {
                disturbances: vec![CIRCLE_WIND],
                ..Scenario::new(name, 20.0, Trajectory::standard_circle())
            },
            "turbulence" => Scenario {
                disturbances: vec![Disturbance::Dryden {
                    sigma: 1.0,
                    length: 50.0,
                    airspeed: 5.0,
                }],
                sensors: SensorErrors::typical(),
                ..Scenario::new(name, 20.0, hover)
            },
            other => {
                let i: usize = other.strip_prefix("rotor_failure_")?.parse().ok()?;
                if i == 0 || i > rotor_count {
                    return None;
                }
                Scenario {
                    faults: vec![Fault {
                        rotor: i - 1,
                        time: 5.0,
                        kind: FaultKind::Stop,
                    }],
                    ..Scenario::new(other, 15.0, hover)
                }
            }
        };
        Some(s)
    }

    /// Monte Carlo run `seed`: from hover, the 1 m north and 1 m up step of `step` at t = 1 s,
    /// 8 s, with mass, inertia, ct and cm each off by up to 20 %, a constant horizontal wind of
    /// up to 3 m/s from a random direction plus a random `(1 - cos)` gust of up to 3 m/s,
    /// aerodynamics spread by [`MONTE_CARLO_AERO_SPREAD`] (around `typical` when the spec gives
    /// none), and typical sensor errors, all drawn from `seed`.
    pub fn monte_carlo(seed: u64) -> Self {
        use rand::{Rng, SeedableRng};
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d6f_6e74_6563_6172);
        let mut horizontal = |max: f64| {
            let heading = rng.random_range(0.0..std::f64::consts::TAU);
            let speed = rng.random_range(0.0..=max);
            Vector3::new(speed * heading.cos(), speed * heading.sin(), 0.0)
        };
        let wind = horizontal(3.0);
        let gust = horizontal(3.0);
        let start = rng.random_range(1.0..6.0);
        let hover_at = Vector3::new(0.0, 0.0, -1.0);
        Scenario {
            disturbances: vec![
                Disturbance::ConstantWind(wind),
                Disturbance::Gust {
                    start,
                    duration: 1.5,
                    peak: gust,
                },
            ],
            sensors: SensorErrors::typical(),
            uncertainty: Uncertainty {
                mass: 0.2,
                inertia: 0.2,
                ct: 0.2,
                cm: 0.2,
                aero: MONTE_CARLO_AERO_SPREAD,
            },
            seed,
            ..Scenario::new(
                &format!("monte_carlo_{seed}"),
                8.0,
                Trajectory::Step {
                    from: hover_at,
                    to: hover_at + Vector3::new(1.0, 0.0, -1.0),
                    at: 1.0,
                },
            )
        }
    }
}
