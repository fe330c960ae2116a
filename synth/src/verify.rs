//! The closed-loop acceptance checks of a controller, with the control-law issue's thresholds,
//! for any controller reachable through a plain step function: the synthesised cascade, or a
//! generated crate's public `Controller` (its generated tests call these through a small
//! adapter, so they exercise exactly the API firmware uses).
//!
//! Each check flies one standard scenario on the nonlinear model of the airframe and returns
//! the figures it judged, or why it failed.

use rotorgen_runtime::control::cascade::{AttitudeSetpoint, VehicleState};
use rotorgen_runtime::control::position::PositionSetpoint;

use crate::control::runtime::{FAILURE_DETECTION_S, runtime_inputs};
use crate::model::{Model, TruthAero};
use crate::sim::{self, Measurement, ReferencePoint, RunResult, Scenario, Trajectory};
use crate::spec::Airframe;

/// A controller seen through a firmware-style API: fixed period, a failed-rotor mask and one
/// step from the measured state and the setpoint to rotor speed commands.
pub trait ApiController {
    /// Period between steps, s.
    fn period(&self) -> f64;
    /// Rotors to treat as stopped: bit `i` = rotor `i + 1`.
    fn set_failed_rotors(&mut self, mask: u32);
    /// Rotor speed commands, rad/s.
    fn step(&mut self, state: &VehicleState, setpoint: &PositionSetpoint) -> Vec<f64>;
    /// Rotor speed commands holding an attitude command instead of a position, rad/s; `None`
    /// for a controller without that entry (the default).
    fn step_attitude(
        &mut self,
        _state: &VehicleState,
        _setpoint: &AttitudeSetpoint,
    ) -> Option<Vec<f64>> {
        None
    }
}

/// Largest settling time (to 2 %) of the 1 m step, s.
pub const STEP_SETTLING_S: f64 = 3.0;
/// Largest overshoot of the 1 m step, percent.
pub const STEP_OVERSHOOT_PCT: f64 = 10.0;
/// Largest position error on seed 004's helix with its disturbance, m.
pub const HELIX_ERROR_M: f64 = 0.05;
/// Largest position error on seed 003's octagonal helix in wind, m.
pub const OCTAGONAL_HELIX_ERROR_M: f64 = 0.1;
/// Largest RMS position error hovering in turbulence with sensor errors, m.
pub const TURBULENCE_RMS_M: f64 = 0.05;
/// Largest position error hovering in turbulence, m.
pub const TURBULENCE_MAX_M: f64 = 0.2;
/// Largest tilt hovering in turbulence, degrees.
pub const TURBULENCE_TILT_DEG: f64 = 15.0;
/// Largest position error on seed 004's helix with its disturbance, flown in unmodelled
/// aerodynamics ([`Check::AeroHelix`]), m.
pub const AERO_HELIX_ERROR_M: f64 = 0.02;
/// Largest position error on the `circle` in its sinusoidal wind, flown in unmodelled
/// aerodynamics ([`Check::AeroCircle`]), m.
pub const AERO_CIRCLE_ERROR_M: f64 = 0.04;
/// Largest position error on seed 003's octagonal helix in wind, flown in unmodelled
/// aerodynamics ([`Check::AeroOctagonalHelix`]), m.
pub const AERO_OCTAGONAL_HELIX_ERROR_M: f64 = 0.05;
/// Largest position error after a controllable rotor failure, m.
pub const FAILURE_ERROR_M: f64 = 0.5;
/// Largest yaw rate after a controllable rotor failure, rad/s.
pub const FAILURE_YAW_RATE: f64 = 1.0;

/// One acceptance check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Check {
    /// Hover at the reference: stay within [`HOVER_ERROR_M`].
    Hover,
    /// 1 m step: settling and overshoot.
    Step,
    /// Seed 004's helix with its force and torque disturbance.
    Helix,
    /// Seed 003's octagonal helix in wind.
    OctagonalHelix,
    /// Hover in turbulence with sensor errors.
    Turbulence,
    /// Seed 004's helix with its disturbance, the truth model carrying aerodynamics the
    /// controller was not designed with ([`TruthAero::Typical`]).
    AeroHelix,
    /// The `circle` (2 m radius at 2 m/s in a sinusoidal wind) in unmodelled aerodynamics
    /// ([`TruthAero::Typical`]).
    AeroCircle,
    /// Seed 003's octagonal helix in wind, in unmodelled aerodynamics ([`TruthAero::Typical`]).
    AeroOctagonalHelix,
    /// Hover while rotor `k` (1-based) stops at t = 5 s, reported to the controller
    /// [`FAILURE_DETECTION_S`] later.
    RotorFailure(usize),
    /// One Monte Carlo run (model error, wind, gust, sensor errors): stay in the envelope.
    MonteCarlo(u64),
}

/// What a passing check measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// The run.
    pub run: RunResult,
    /// One line naming the figures judged.
    pub summary: String,
}

struct Adapter<'a, C: ApiController + ?Sized> {
    inner: &'a mut C,
    failures: Vec<(f64, u32)>,
    mask: u32,
}

/// When each stopped rotor reaches the controller's failure mask: the scenario's stops,
/// [`FAILURE_DETECTION_S`] after they happen.
fn detected_failures(scenario: &Scenario) -> Vec<(f64, u32)> {
    scenario
        .faults
        .iter()
        .filter(|f| matches!(f.kind, sim::FaultKind::Stop) && f.rotor < 32)
        .map(|f| (f.time + FAILURE_DETECTION_S, 1u32 << f.rotor))
        .collect()
}

impl<C: ApiController + ?Sized> Adapter<'_, C> {
    /// Tells the controller of every failure detected by time `t`, once.
    fn report_failures(&mut self, t: f64) {
        let due = self
            .failures
            .iter()
            .filter(|(at, _)| *at <= t + 1e-12)
            .fold(0, |m, (_, bit)| m | bit);
        if due != self.mask {
            self.mask = due;
            self.inner.set_failed_rotors(due);
        }
    }
}

impl<C: ApiController + ?Sized> sim::Controller for Adapter<'_, C> {
    fn period(&self) -> f64 {
        self.inner.period()
    }

    /// The controller is fed the true state ([`runtime_inputs`]), never the accelerometer.
    fn reads_specific_force(&self) -> bool {
        false
    }

    fn step(&mut self, t: f64, measurement: &Measurement, reference: &ReferencePoint) -> Vec<f64> {
        self.report_failures(t);
        let (state, setpoint) = runtime_inputs(measurement, reference);
        self.inner.step(&state, &setpoint)
    }
}

/// Flies `scenario` on `model` with `controller`; rotor stops in the scenario reach its
/// failure mask [`FAILURE_DETECTION_S`] after they happen (the firmware's failure detector,
/// which the simulator does not model, is assumed to flag them then).
pub fn fly_api<C: ApiController + ?Sized>(
    model: &Model,
    scenario: &Scenario,
    controller: &mut C,
) -> RunResult {
    let failures = detected_failures(scenario);
    let mut adapter = Adapter {
        inner: controller,
        failures,
        mask: 0,
    };
    sim::simulate(model, scenario, &mut adapter)
}

fn scenario(name: &str, airframe: &Airframe) -> Result<Scenario, String> {
    Scenario::standard(name, airframe.rotor_count())
        .ok_or_else(|| format!("no standard scenario {name:?}"))
}

/// The standard scenario `name`, named for the unmodelled aerodynamics it is flown in.
fn aero_scenario(name: &str, airframe: &Airframe) -> Result<Scenario, String> {
    let mut s = scenario(name, airframe)?;
    s.name = format!("{name}_{}_aero", TruthAero::Typical.name());
    Ok(s)
}

/// The truth model `check` is flown on: the airframe's own model, or for the checks in
/// unmodelled aerodynamics ([`Check::AeroHelix`], [`Check::AeroCircle`],
/// [`Check::AeroOctagonalHelix`]) that model with [`TruthAero::Typical`]'s in place of the
/// spec's. The controller is always the one designed from the spec as written.
pub fn check_model(airframe: &Airframe, check: Check) -> Model {
    truth_for(&Model::from_airframe(airframe), check)
}

/// `model` as `check`'s truth model (see [`check_model`]).
pub fn truth_for(model: &Model, check: Check) -> Model {
    match check {
        Check::AeroHelix | Check::AeroCircle | Check::AeroOctagonalHelix => {
            TruthAero::Typical.apply(model)
        }
        _ => model.clone(),
    }
}

fn judge(ok: bool, summary: String, run: RunResult) -> Result<Verdict, String> {
    if ok {
        Ok(Verdict { run, summary })
    } else {
        Err(format!("{summary}; metrics {:?}", run.metrics))
    }
}

/// The acceptance thresholds: [`Thresholds::DEFAULT`] holds the control-law issue's, one field
/// per criterion a user may relax by name (`rotorgen generate --accept NAME=VALUE`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Thresholds {
    /// Calm hover: largest position error, m.
    pub hover_error_m: f64,
    /// 1 m step: largest settling time to 2 % on the worst axis, s.
    pub step_settling_s: f64,
    /// 1 m step: largest overshoot on the worst axis, %.
    pub step_overshoot_pct: f64,
    /// Seed 004's helix: largest position error, m.
    pub helix_error_m: f64,
    /// Seed 003's octagonal helix: largest position error, m.
    pub octagonal_helix_error_m: f64,
    /// Turbulence: largest RMS position error, m.
    pub turbulence_rms_m: f64,
    /// Turbulence: largest position error, m.
    pub turbulence_max_m: f64,
    /// Turbulence: largest tilt, degrees, beyond the tilt the modelled drag needs against the
    /// turbulence's 3-sigma wind ([`hold_tilt_deg`]; 0 for a spec without drag).
    pub turbulence_tilt_deg: f64,
    /// Seed 004's helix in unmodelled aerodynamics: largest position error, m.
    pub aero_helix_error_m: f64,
    /// The circle in wind and unmodelled aerodynamics: largest position error, m.
    pub aero_circle_error_m: f64,
    /// Seed 003's octagonal helix in unmodelled aerodynamics: largest position error, m.
    pub aero_octagonal_helix_error_m: f64,
    /// Controllable rotor failure: largest position error, m.
    pub failure_error_m: f64,
    /// Controllable rotor failure: largest yaw rate, rad/s.
    pub failure_yaw_rate_rad_s: f64,
}

impl Thresholds {
    /// The control-law issue's thresholds.
    pub const DEFAULT: Thresholds = Thresholds {
        hover_error_m: HOVER_ERROR_M,
        step_settling_s: STEP_SETTLING_S,
        step_overshoot_pct: STEP_OVERSHOOT_PCT,
        helix_error_m: HELIX_ERROR_M,
        octagonal_helix_error_m: OCTAGONAL_HELIX_ERROR_M,
        turbulence_rms_m: TURBULENCE_RMS_M,
        turbulence_max_m: TURBULENCE_MAX_M,
        turbulence_tilt_deg: TURBULENCE_TILT_DEG,
        aero_helix_error_m: AERO_HELIX_ERROR_M,
        aero_circle_error_m: AERO_CIRCLE_ERROR_M,
        aero_octagonal_helix_error_m: AERO_OCTAGONAL_HELIX_ERROR_M,
        failure_error_m: FAILURE_ERROR_M,
        failure_yaw_rate_rad_s: FAILURE_YAW_RATE,
    };

    /// The names a criterion may be relaxed by, with their values.
    pub fn named(&self) -> [(&'static str, f64); 13] {
        [
            ("hover_error_m", self.hover_error_m),
            ("step_settling_s", self.step_settling_s),
            ("step_overshoot_pct", self.step_overshoot_pct),
            ("helix_error_m", self.helix_error_m),
            ("octagonal_helix_error_m", self.octagonal_helix_error_m),
            ("turbulence_rms_m", self.turbulence_rms_m),
            ("turbulence_max_m", self.turbulence_max_m),
            ("turbulence_tilt_deg", self.turbulence_tilt_deg),
            ("aero_helix_error_m", self.aero_helix_error_m),
            ("aero_circle_error_m", self.aero_circle_error_m),
            (
                "aero_octagonal_helix_error_m",
                self.aero_octagonal_helix_error_m,
            ),
            ("failure_error_m", self.failure_error_m),
            ("failure_yaw_rate_rad_s", self.failure_yaw_rate_rad_s),
        ]
    }

    /// The value of the threshold called `name`, if there is one.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.named()
            .into_iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| v)
    }

    /// The threshold called `name`, for relaxing it.
    pub fn slot(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "hover_error_m" => &mut self.hover_error_m,
            "step_settling_s" => &mut self.step_settling_s,
            "step_overshoot_pct" => &mut self.step_overshoot_pct,
            "helix_error_m" => &mut self.helix_error_m,
            "octagonal_helix_error_m" => &mut self.octagonal_helix_error_m,
            "turbulence_rms_m" => &mut self.turbulence_rms_m,
            "turbulence_max_m" => &mut self.turbulence_max_m,
            "turbulence_tilt_deg" => &mut self.turbulence_tilt_deg,
            "aero_helix_error_m" => &mut self.aero_helix_error_m,
            "aero_circle_error_m" => &mut self.aero_circle_error_m,
            "aero_octagonal_helix_error_m" => &mut self.aero_octagonal_helix_error_m,
            "failure_error_m" => &mut self.failure_error_m,
            "failure_yaw_rate_rad_s" => &mut self.failure_yaw_rate_rad_s,
            _ => return None,
        })
    }
}

impl Default for Thresholds {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One figure an acceptance check judged against its limit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Criterion {
    /// What was judged, e.g. `step_overshoot_pct` or `rotor_failure_2_error_m`.
    pub name: String,
    /// The [`Thresholds`] field that sets the limit (`envelope` for the flight envelope, which
    /// cannot be relaxed).
    pub threshold: &'static str,
    /// What the flight reached, in the criterion's unit (the name's suffix; an envelope's figure
    /// is 1 when the flight left it, else 0).
    pub figure: f64,
    /// The largest figure that passes (strictly below, for everything but the envelope).
    pub limit: f64,
    /// The figure is within the limit.
    pub passed: bool,
}

/// How a rotor failure's criteria are named: `rotor_failure_<k>_...`, `k` 1-based.
const FAILURE_PREFIX: &str = "rotor_failure_";

impl Criterion {
    /// The failed rotor (1-based) a rotor failure's criterion is about; `None` for the others.
    pub fn failed_rotor(&self) -> Option<usize> {
        let rest = self.name.strip_prefix(FAILURE_PREFIX)?;
        rest.split('_').next()?.parse().ok()
    }

    fn below(name: impl Into<String>, threshold: &'static str, figure: f64, limit: f64) -> Self {
        Criterion {
            name: name.into(),
            threshold,
            figure,
            limit,
            passed: figure < limit,
        }
    }

    fn envelope(scenario: &str, run: &RunResult) -> Self {
        let left = if run.metrics.envelope_ok { 0.0 } else { 1.0 };
        Criterion {
            name: format!("{scenario}_envelope"),
            threshold: "envelope",
            figure: left,
            limit: 0.0,
            passed: left == 0.0,
        }
    }

    /// How far past its limit the figure is, as a fraction of the limit (0 when it passes).
    pub fn shortfall(&self) -> f64 {
        if self.passed {
            0.0
        } else if self.limit > 0.0 {
            (self.figure / self.limit - 1.0).max(0.0)
        } else {
            1.0
        }
    }
}

/// The steady tilt, degrees, that holds `model` against its modelled drag (linear at hover
/// and quadratic, the worse horizontal body axis) in the strongest wind of `scenario`'s Dryden
/// turbulence, taken as 3 sigma: a drag the spec declares is physics the tilt must answer, not
/// a fault of the controller's. 0 for a scenario without turbulence or a model without drag.
pub fn hold_tilt_deg(model: &crate::model::Model, scenario: &Scenario) -> f64 {
    let sigma = scenario
        .disturbances
        .iter()
        .map(|d| match d {
            crate::sim::Disturbance::Dryden { sigma, .. } => sigma.abs(),
            _ => 0.0,
        })
        .fold(0.0, f64::max);
    let wind = 3.0 * sigma;
    let drag = model.hover_drag();
    let accel = (0..2)
        .map(|k| drag.linear[(k, k)].abs() * wind + drag.quadratic[k].abs() * wind * wind)
        .fold(0.0, f64::max);
    let g = model.gravity.abs().max(f64::MIN_POSITIVE);
    let tilt = (accel / g).atan().to_degrees();
    if tilt.is_finite() { tilt } else { 0.0 }
}

/// The criteria of `check` judged on `run`, which flew `scenario` on `model`.
pub fn criteria(
    check: Check,
    scenario: &Scenario,
    model: &crate::model::Model,
    run: &RunResult,
    t: &Thresholds,
) -> Vec<Criterion> {
    let m = &run.metrics;
    let e = m.max_position_error_m;
    let mut out = match check {
        Check::Hover => vec![Criterion::below(
            "hover_error_m",
            "hover_error_m",
            e,
            t.hover_error_m,
        )],
        Check::Step => {
            let r = match scenario.trajectory {
                Trajectory::Step { from, to, at } => {
                    sim::step_response(&run.samples, &from, &to, at)
                }
                _ => sim::StepResponse {
                    settling_time_s: f64::INFINITY,
                    overshoot_pct: f64::INFINITY,
                    axes: Vec::new(),
                },
            };
            vec![
                Criterion::below(
                    "step_settling_s",
                    "step_settling_s",
                    r.settling_time_s,
                    t.step_settling_s,
                ),
                Criterion::below(
                    "step_overshoot_pct",
                    "step_overshoot_pct",
                    r.overshoot_pct,
                    t.step_overshoot_pct,
                ),
            ]
        }
        Check::Helix => vec![Criterion::below(
            "helix_error_m",
            "helix_error_m",
            e,
            t.helix_error_m,
        )],
        Check::OctagonalHelix => vec![Criterion::below(
            "octagonal_helix_error_m",
            "octagonal_helix_error_m",
            e,
            t.octagonal_helix_error_m,
        )],
        Check::Turbulence => vec![
            Criterion::below(
                "turbulence_rms_m",
                "turbulence_rms_m",
                m.rms_position_error_m,
                t.turbulence_rms_m,
            ),
            Criterion::below(
                "turbulence_max_m",
                "turbulence_max_m",
                e,
                t.turbulence_max_m,
            ),
            Criterion::below(
                "turbulence_tilt_deg",
                "turbulence_tilt_deg",
                m.max_tilt_deg,
                t.turbulence_tilt_deg + hold_tilt_deg(model, scenario),
            ),
        ],
        Check::AeroHelix => vec![Criterion::below(
            "aero_helix_error_m",
            "aero_helix_error_m",
            e,
            t.aero_helix_error_m,
        )],
        Check::AeroCircle => vec![Criterion::below(
            "aero_circle_error_m",
            "aero_circle_error_m",
            e,
            t.aero_circle_error_m,
        )],
        Check::AeroOctagonalHelix => vec![Criterion::below(
            "aero_octagonal_helix_error_m",
            "aero_octagonal_helix_error_m",
            e,
            t.aero_octagonal_helix_error_m,
        )],
        Check::RotorFailure(k) => vec![
            Criterion::below(
                format!("{FAILURE_PREFIX}{k}_error_m"),
                "failure_error_m",
                e,
                t.failure_error_m,
            ),
            Criterion::below(
                format!("{FAILURE_PREFIX}{k}_yaw_rate_rad_s"),
                "failure_yaw_rate_rad_s",
                max_yaw_rate(run),
                t.failure_yaw_rate_rad_s,
            ),
        ],
        Check::MonteCarlo(_) => Vec::new(),
    };
    out.push(Criterion::envelope(&scenario.name, run));
    out
}

/// One line naming every criterion, its figure and its limit.
pub fn criteria_summary(criteria: &[Criterion]) -> String {
    criteria
        .iter()
        .map(|c| {
            if c.threshold == "envelope" {
                format!("{} {}", c.name, if c.passed { "kept" } else { "left" })
            } else {
                format!(
                    "{} {:.4} (limit {}){}",
                    c.name,
                    c.figure,
                    c.limit,
                    if c.passed { "" } else { " FAILED" }
                )
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs one check.
pub fn check<C: ApiController>(
    airframe: &Airframe,
    check: Check,
    controller: &mut C,
) -> Result<Verdict, String> {
    check_with(airframe, check, controller, &Thresholds::DEFAULT)
}

/// Runs one check against `thresholds` (the defaults, or those a user relaxed by name).
pub fn check_with<C: ApiController>(
    airframe: &Airframe,
    check: Check,
    controller: &mut C,
    thresholds: &Thresholds,
) -> Result<Verdict, String> {
    let model = check_model(airframe, check);
    judge_check(airframe, check, thresholds, &mut |s| {
        fly_api(&model, s, controller)
    })
}

/// The scenario of `check`.
pub fn check_scenario(airframe: &Airframe, check: Check) -> Result<Scenario, String> {
    match check {
        Check::Hover => scenario("hover", airframe),
        Check::Step => scenario("step", airframe),
        Check::Helix => scenario("helix", airframe),
        Check::OctagonalHelix => scenario("octagonal_helix", airframe),
        Check::Turbulence => scenario("turbulence", airframe),
        Check::AeroHelix => aero_scenario("helix", airframe),
        Check::AeroCircle => aero_scenario("circle", airframe),
        Check::AeroOctagonalHelix => aero_scenario("octagonal_helix", airframe),
        Check::RotorFailure(k) => scenario(&format!("rotor_failure_{k}"), airframe),
        // Judged on the envelope alone, from the run's metrics: no time series to keep.
        Check::MonteCarlo(seed) => Ok(Scenario {
            record_samples: false,
            ..Scenario::monte_carlo(seed)
        }),
    }
}

/// Flies `check`'s scenario with `fly` and judges it by `thresholds`.
fn judge_check(
    airframe: &Airframe,
    check: Check,
    thresholds: &Thresholds,
    fly: &mut dyn FnMut(&Scenario) -> RunResult,
) -> Result<Verdict, String> {
    let s = check_scenario(airframe, check)?;
    let run = fly(&s);
    let model = crate::model::Model::from_airframe(airframe);
    let judged = criteria(check, &s, &model, &run, thresholds);
    let mut summary = format!("{}: {}", s.name, criteria_summary(&judged));
    if let Check::Step = check
        && let Trajectory::Step { from, to, at } = s.trajectory
    {
        let r = sim::step_response(&run.samples, &from, &to, at);
        let axes: Vec<String> = r
            .axes
            .iter()
            .map(|a| {
                format!(
                    "{} {:.3} s {:.2} %",
                    a.axis, a.settling_time_s, a.overshoot_pct
                )
            })
            .collect();
        summary.push_str(&format!("; per axis: {}", axes.join(", ")));
    }
    judge(judged.iter().all(|c| c.passed), summary, run)
}

/// How far a calm hover may stray, m: on the true state it holds to micrometres, on motion
/// capture (1 mm) to a few millimetres.
pub const HOVER_ERROR_M: f64 = 0.01;

/// How far hover may stray on GNSS estimates, m (the 95th-percentile bound for 0.5 m
/// horizontal and 0.8 m vertical GNSS).
pub const GNSS_HOLD_M: f64 = 1.5;

/// How much larger than on the true state a flight on motion-capture estimates may err: its
/// RMS position error at most this many times the true state's, plus [`ESTIMATE_FLOOR_M`].
pub const ESTIMATE_ERROR_RATIO: f64 = 2.0;

/// The absolute allowance beside [`ESTIMATE_ERROR_RATIO`], m, at least: a flight on the true
/// state can err by a fraction of a millimetre, below motion capture's own noise. The
/// allowance is the larger of this and [`ESTIMATE_FLOOR_SIGMAS`] times the source's
/// horizontal noise.
pub const ESTIMATE_FLOOR_M: f64 = 0.002;

/// The allowance in standard deviations of the position source's horizontal noise: no
/// controller holds a vehicle closer than its fixes say, and a stiff one (an LQR design)
/// answers their noise with a few of their standard deviations of motion.
pub const ESTIMATE_FLOOR_SIGMAS: f64 = 5.0;

/// How long the estimator runs before a flight on estimates starts, s
/// ([`Scenario::preroll_s`]): a vehicle is powered on and armed once its estimator has
/// aligned, placed itself on some 30 GNSS fixes and begun on the gyro bias; a flight that
/// started with a cold estimator in the air would measure a take-off nobody flies.
pub const ESTIMATOR_PREROLL_S: f64 = 3.0;

/// Whether `sensors` fix position precisely enough for the acceptance thresholds (motion
/// capture).
pub fn precise_source(sensors: &crate::spec::sensors::Sensors) -> bool {
    sensors
        .position
        .is_some_and(|p| p.kind == crate::spec::sensors::PositionSourceKind::Mocap)
}

/// Flies `scenario` on `sensors` with the controller on `estimator`: the scenario's IMU and
/// suite become the sensors', and with an imprecise position source (GNSS or none) its
/// position bound widens to [`GNSS_HOLD_M`].
pub fn fly_on_sensors<C: ApiController + ?Sized, E: ApiEstimator + ?Sized>(
    model: &Model,
    scenario: &Scenario,
    sensors: &crate::spec::sensors::Sensors,
    controller: &mut C,
    estimator: &mut E,
) -> Result<(RunResult, EstimationMetrics), String> {
    let covariance =
        crate::estimation::horizontal_covariance_after_fix(sensors).map_err(|e| e.to_string())?;
    Ok(fly_with(
        model, scenario, sensors, covariance, controller, estimator,
    ))
}

/// [`fly_on_sensors`] with the designed covariance already computed.
pub fn fly_with<C: ApiController + ?Sized, E: ApiEstimator + ?Sized>(
    model: &Model,
    scenario: &Scenario,
    sensors: &crate::spec::sensors::Sensors,
    covariance: Option<[[f64; 2]; 2]>,
    controller: &mut C,
    estimator: &mut E,
) -> (RunResult, EstimationMetrics) {
    let (run, metrics, _) =
        fly_with_traced(model, scenario, sensors, covariance, controller, estimator);
    (run, metrics)
}

/// [`fly_with`] with the estimation errors at every tick ([`fly_api_estimated_traced`]).
pub fn fly_with_traced<C: ApiController + ?Sized, E: ApiEstimator + ?Sized>(
    model: &Model,
    scenario: &Scenario,
    sensors: &crate::spec::sensors::Sensors,
    covariance: Option<[[f64; 2]; 2]>,
    controller: &mut C,
    estimator: &mut E,
) -> (RunResult, EstimationMetrics, Vec<EstimationSample>) {
    let mut s = scenario.clone().on_sensors(sensors, controller.period());
    s.preroll_s = s.preroll_s.max(ESTIMATOR_PREROLL_S);
    if !precise_source(sensors) {
        s.envelope.max_position_error_m = s.envelope.max_position_error_m.max(GNSS_HOLD_M);
    }
    fly_api_estimated_traced(model, &s, covariance, controller, estimator)
}

/// What a passing check on estimates measured.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatedVerdict {
    /// The run (its metrics are of the true position).
    pub run: RunResult,
    /// How well the estimator did.
    pub estimation: EstimationMetrics,
    /// One line naming the figures judged.
    pub summary: String,
}

/// Runs one check with the controller flying on `estimator`, fed by `sensors`. With a precise
/// position source (motion capture) the check's own thresholds apply, and when `truth` (the
/// same check on the true state) is given its RMS position error may grow at most
/// [`ESTIMATE_ERROR_RATIO`] times (plus [`ESTIMATE_FLOOR_M`], or [`ESTIMATE_FLOOR_SIGMAS`] of
/// the source's noise if more). With GNSS or none, the vehicle
/// must survive in the scenario's envelope with its position bound widened to
/// [`GNSS_HOLD_M`] (hover and rotor failures are what GNSS flights are judged on), and a
/// failure's yaw rate stays within its limit.
pub fn check_estimated<C: ApiController, E: ApiEstimator>(
    airframe: &Airframe,
    sensors: &crate::spec::sensors::Sensors,
    check: Check,
    controller: &mut C,
    estimator: &mut E,
    truth: Option<&RunResult>,
) -> Result<EstimatedVerdict, String> {
    check_estimated_with(
        airframe,
        sensors,
        check,
        controller,
        estimator,
        truth,
        &Thresholds::DEFAULT,
    )
}

/// [`check_estimated`] against `thresholds` (the defaults, or those a user relaxed by name).
pub fn check_estimated_with<C: ApiController, E: ApiEstimator>(
    airframe: &Airframe,
    sensors: &crate::spec::sensors::Sensors,
    check: Check,
    controller: &mut C,
    estimator: &mut E,
    truth: Option<&RunResult>,
    thresholds: &Thresholds,
) -> Result<EstimatedVerdict, String> {
    check_estimated_yaw(
        airframe, sensors, check, controller, estimator, truth, thresholds, &mut None,
    )
}

/// [`check_estimated_with`], also writing the largest yaw rate of the flight on estimates
/// into `yaw_rate` ([`max_yaw_rate`], rad/s; left as it is when nothing flew), whether or not
/// it passed: the figure the acceptance reports for a rotor failure flown on estimates
/// (`synth::acceptance`).
#[allow(clippy::too_many_arguments)]
pub fn check_estimated_yaw<C: ApiController, E: ApiEstimator>(
    airframe: &Airframe,
    sensors: &crate::spec::sensors::Sensors,
    check: Check,
    controller: &mut C,
    estimator: &mut E,
    truth: Option<&RunResult>,
    thresholds: &Thresholds,
    yaw_rate: &mut Option<f64>,
) -> Result<EstimatedVerdict, String> {
    let model = check_model(airframe, check);
    let precise = precise_source(sensors);
    let covariance =
        crate::estimation::horizontal_covariance_after_fix(sensors).map_err(|e| e.to_string())?;
    let mut estimation = None;
    let mut fly = |s: &Scenario| {
        let (run, metrics) = fly_with(&model, s, sensors, covariance, controller, estimator);
        estimation = Some(metrics);
        *yaw_rate = Some(max_yaw_rate(&run));
        run
    };
    let judged = if precise {
        judge_check(airframe, check, thresholds, &mut fly)
    } else {
        let run = fly(&check_scenario(airframe, check)?);
        let e = run.metrics.max_position_error_m;
        let yaw = max_yaw_rate(&run);
        let yaw_ok =
            !matches!(check, Check::RotorFailure(_)) || yaw < thresholds.failure_yaw_rate_rad_s;
        judge(
            run.metrics.envelope_ok && e < GNSS_HOLD_M && yaw_ok,
            format!(
                "on estimates: max error {e:.3} m (limit {GNSS_HOLD_M} m), yaw rate {yaw:.3} rad/s, envelope {}",
                if run.metrics.envelope_ok {
                    "kept"
                } else {
                    "left"
                }
            ),
            run,
        )
    };
    let estimation = estimation.ok_or("the check flew nothing")?;
    let verdict = judged.map_err(|e| format!("{e}; estimation {estimation:?}"))?;
    if let (true, Some(t)) = (precise, truth) {
        let (on_estimates, on_truth) = (
            verdict.run.metrics.rms_position_error_m,
            t.metrics.rms_position_error_m,
        );
        let sigma = sensors.position.map_or(0.0, |p| p.horizontal_noise_m);
        let limit =
            ESTIMATE_ERROR_RATIO * on_truth + ESTIMATE_FLOOR_M.max(ESTIMATE_FLOOR_SIGMAS * sigma);
        if on_estimates.is_nan() || on_estimates > limit {
            return Err(format!(
                "{}: RMS error {on_estimates:.4} m on estimates against {on_truth:.4} m on the \
                 true state (limit {limit:.4} m); estimation {estimation:?}",
                verdict.summary
            ));
        }
    }
    Ok(EstimatedVerdict {
        summary: format!(
            "{}; attitude error {:.3} deg RMS",
            verdict.summary, estimation.attitude_error_rms_deg
        ),
        run: verdict.run,
        estimation,
    })
}

/// Rotors (1-based) whose failure the analysis calls controllable: the failure checks a
/// controller must pass.
pub fn controllable_failures(airframe: &Airframe) -> Vec<usize> {
    match crate::analyse(airframe) {
        Ok(a) => a
            .failures
            .iter()
            .filter(|f| f.controllable)
            .map(|f| f.rotor)
            .collect(),
        Err(_) => Vec::new(),
    }
}

impl ApiController for crate::control::FlightController {
    fn period(&self) -> f64 {
        self.period()
    }
    fn set_failed_rotors(&mut self, mask: u32) {
        crate::control::FlightController::set_failed_rotors(self, mask);
    }
    fn step(&mut self, state: &VehicleState, setpoint: &PositionSetpoint) -> Vec<f64> {
        self.step_state(state, setpoint).rotor_speed
    }
    fn step_attitude(
        &mut self,
        state: &VehicleState,
        setpoint: &AttitudeSetpoint,
    ) -> Option<Vec<f64>> {
        Some(crate::control::FlightController::step_attitude(self, state, setpoint).rotor_speed)
    }
}

/// Flies `scenario` on `model` with the runtime cascade built from `airframe` and `design`. Rotor
/// stops in the scenario reach the controller's failure mask [`FAILURE_DETECTION_S`] after
/// they happen. `None` for more than 32 rotors.
pub fn fly(
    model: &crate::model::Model,
    airframe: &crate::spec::Airframe,
    design: &crate::control::Design,
    scenario: &crate::sim::Scenario,
) -> Option<crate::sim::RunResult> {
    let mut controller = crate::control::FlightController::new(airframe, design)?;
    Some(fly_api(model, scenario, &mut controller))
}

/// Largest yaw rate magnitude over a run, rad/s (body z rate).
pub fn max_yaw_rate(result: &crate::sim::RunResult) -> f64 {
    result
        .samples
        .iter()
        .map(|s| s.angular_velocity.z.abs())
        .fold(0.0, f64::max)
}

/// How well the estimators did over a flight on estimates.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EstimationMetrics {
    /// RMS angle between the estimated and the true attitude after the start-up, degrees.
    pub attitude_error_rms_deg: f64,
    /// Largest such angle, degrees.
    pub attitude_error_max_deg: f64,
    /// RMS angle between the estimated and the true thrust axis (body z): the part of the
    /// attitude error that tilts the thrust, degrees.
    pub tilt_error_rms_deg: f64,
    /// RMS distance between the estimated and the true position, m.
    pub position_error_rms_m: f64,
    /// RMS difference of the velocities, m/s.
    pub velocity_error_rms_m_s: f64,
    /// Distance between the estimator's gyro-bias estimate and the run's gyro bias at the
    /// end, rad/s.
    pub gyro_bias_error_rad_s: f64,
    /// Samples the estimator rejected (non-finite or unusable, gated, too old).
    pub rejected_samples: u64,
    /// Fraction of the accepted fixes after the start-up at which the horizontal `(position,
    /// velocity)` error's normalised estimation error squared, per axis against the designed
    /// covariance, lay within its 95 % chi-square bound (5.991 for two degrees of freedom);
    /// NaN without a position source.
    pub nees_within_95_fraction: f64,
    /// Longest time without an accepted fix after the first, s.
    pub longest_dead_reckoning_s: f64,
    /// The status word at the end ([`rotorgen_runtime::estimation::EstimatorStatus::flags`]).
    pub final_status_flags: u32,
}

/// The 95 % bound of a chi-square with two degrees of freedom.
pub const CHI2_2_95: f64 = 5.991;

/// An estimator the simulator can feed: a generated crate's `Estimator` through its public
/// API, or [`HostEstimator`].
pub trait ApiEstimator {
    /// One IMU sample (rad/s and m/s^2, body FRD) over `dt` s.
    fn update_imu(&mut self, gyro: &[f32; 3], accel: &[f32; 3], dt: f32);
    /// One magnetometer sample, body FRD.
    fn update_mag(&mut self, field: &[f32; 3]);
    /// One fix from the position source.
    fn update_position(&mut self, fix: &rotorgen_runtime::estimation::PositionFix);
    /// One barometric height, m, up positive.
    fn update_baro(&mut self, height_m: f32);
    /// The state the controller takes.
    fn state(&self) -> VehicleState;
    /// The gyro-bias estimate, rad/s, body FRD.
    fn gyro_bias(&self) -> [f32; 3];
    /// What the estimate rests on.
    fn status(&self) -> rotorgen_runtime::estimation::EstimatorStatus;
}

/// The runtime's estimator with a configuration computed here, for flights of a spec whose
/// crate is not built (`rotorgen simulate --estimated`).
#[derive(Debug, Clone, Copy)]
pub struct HostEstimator {
    config: rotorgen_runtime::estimation::EstimatorConfig,
    core: rotorgen_runtime::estimation::EstimatorCore,
}

impl HostEstimator {
    /// A fresh estimator with `config`.
    pub fn new(config: rotorgen_runtime::estimation::EstimatorConfig) -> Self {
        Self {
            config,
            core: rotorgen_runtime::estimation::EstimatorCore::new(),
        }
    }
}

impl ApiEstimator for HostEstimator {
    fn update_imu(&mut self, gyro: &[f32; 3], accel: &[f32; 3], dt: f32) {
        self.core.update_imu(&self.config, gyro, accel, dt);
    }
    fn update_mag(&mut self, field: &[f32; 3]) {
        self.core.update_mag(&self.config, field);
    }
    fn update_position(&mut self, fix: &rotorgen_runtime::estimation::PositionFix) {
        self.core.update_position(&self.config, fix);
    }
    fn update_baro(&mut self, height_m: f32) {
        self.core.update_baro(&self.config, height_m);
    }
    fn state(&self) -> VehicleState {
        self.core.state()
    }
    fn gyro_bias(&self) -> [f32; 3] {
        self.core.gyro_bias()
    }
    fn status(&self) -> rotorgen_runtime::estimation::EstimatorStatus {
        self.core.status(&self.config)
    }
}

fn f32x3(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// The runtime's form of a simulated fix.
fn runtime_fix(fix: &sim::sensors::PositionFix) -> rotorgen_runtime::estimation::PositionFix {
    rotorgen_runtime::estimation::PositionFix {
        position: f32x3(&fix.position),
        velocity: fix.velocity.as_ref().map(f32x3),
        attitude: fix.attitude.map(|q| {
            let q = q.into_inner();
            [q.w as f32, q.i as f32, q.j as f32, q.k as f32]
        }),
        age_s: fix.age_s as f32,
    }
}

struct Estimated<'a, C: ApiController + ?Sized, E: ApiEstimator + ?Sized> {
    adapter: Adapter<'a, C>,
    estimator: &'a mut E,
    magnetometer: bool,
    /// What the controller was given at each tick, and the fixes accepted by then.
    given: Vec<(VehicleState, u32)>,
}

impl<C: ApiController + ?Sized, E: ApiEstimator + ?Sized> Estimated<'_, C, E> {
    /// One tick's samples, in the order a flight controller's loop takes them.
    fn feed(&mut self, m: &Measurement) {
        let dt = self.adapter.inner.period() as f32;
        let e = &mut *self.estimator;
        e.update_imu(&f32x3(&m.angular_velocity), &f32x3(&m.specific_force), dt);
        if self.magnetometer {
            e.update_mag(&f32x3(&m.sensors.magnetic_field));
        }
        if let Some(fix) = &m.sensors.position_fix {
            e.update_position(&runtime_fix(fix));
        }
        if let Some(h) = m.sensors.barometric_height {
            e.update_baro(h as f32);
        }
    }
}

impl<C: ApiController + ?Sized, E: ApiEstimator + ?Sized> sim::Controller for Estimated<'_, C, E> {
    fn preroll(&mut self, _t: f64, m: &Measurement) {
        self.feed(m);
    }

    fn period(&self) -> f64 {
        self.adapter.inner.period()
    }

    fn step(&mut self, t: f64, m: &Measurement, reference: &ReferencePoint) -> Vec<f64> {
        self.feed(m);
        let e = &*self.estimator;
        let state = e.state();
        self.given.push((state, e.status().accepted_fixes));
        self.adapter.report_failures(t);
        let (_, setpoint) = runtime_inputs(m, reference);
        self.adapter.inner.step(&state, &setpoint)
    }
}

/// [`fly_api`] with the controller flying on `estimator`, fed by the scenario's IMU (its
/// `sensors` errors) and its `sensor_suite` (magnetometer, position source, barometer);
/// `covariance` is the designed horizontal `(position, velocity)` covariance after a fix
/// ([`crate::estimation::horizontal_covariance_after_fix`]) for the NEES.
pub fn fly_api_estimated<C: ApiController + ?Sized, E: ApiEstimator + ?Sized>(
    model: &Model,
    scenario: &Scenario,
    covariance: Option<[[f64; 2]; 2]>,
    controller: &mut C,
    estimator: &mut E,
) -> (RunResult, EstimationMetrics) {
    let (run, metrics, _) =
        fly_api_estimated_traced(model, scenario, covariance, controller, estimator);
    (run, metrics)
}

/// The estimation errors at one controller tick of a flight on estimates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimationSample {
    /// Time, s.
    pub t: f64,
    /// Angle between the estimated and the true attitude, degrees.
    pub attitude_error_deg: f64,
    /// Angle between the estimated and the true thrust axis, degrees.
    pub tilt_error_deg: f64,
    /// Distance between the estimated and the true position, m.
    pub position_error_m: f64,
    /// Difference of the velocities, m/s.
    pub velocity_error_m_s: f64,
}

/// [`fly_api_estimated`] with the estimation errors at every tick (start-up included).
pub fn fly_api_estimated_traced<C: ApiController + ?Sized, E: ApiEstimator + ?Sized>(
    model: &Model,
    scenario: &Scenario,
    covariance: Option<[[f64; 2]; 2]>,
    controller: &mut C,
    estimator: &mut E,
) -> (RunResult, EstimationMetrics, Vec<EstimationSample>) {
    let failures = detected_failures(scenario);
    let mut estimated = Estimated {
        adapter: Adapter {
            inner: controller,
            failures,
            mask: 0,
        },
        estimator,
        magnetometer: scenario.sensor_suite.magnetometer.is_some(),
        given: Vec::new(),
    };
    // The estimation figures are read from the time series, so this flight always keeps it.
    let recording;
    let scenario = if scenario.record_samples {
        scenario
    } else {
        recording = Scenario {
            record_samples: true,
            ..scenario.clone()
        };
        &recording
    };
    let run = sim::simulate(model, scenario, &mut estimated);
    let inverse = covariance
        .and_then(|c| nalgebra::Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1]).try_inverse());
    let (mut att_sq, mut att_max, mut pos_sq, mut vel_sq, mut n) = (0.0, 0.0f64, 0.0, 0.0, 0usize);
    let (mut tilt_sq, mut nees_in, mut nees_n) = (0.0, 0usize, 0usize);
    let (mut last_fixes, mut last_fix_t, mut longest_gap) = (0u32, None::<f64>, 0.0f64);
    let mut trace = Vec::with_capacity(run.samples.len());
    for (sample, (state, fixes)) in run.samples.iter().zip(&estimated.given) {
        let new_fix = *fixes > last_fixes;
        last_fixes = *fixes;
        if new_fix {
            if let Some(t0) = last_fix_t {
                longest_gap = longest_gap.max(sample.t - t0);
            }
            last_fix_t = Some(sample.t);
        }
        let [roll, pitch, yaw] = sample.euler;
        let truth = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw);
        let q = state.attitude;
        let est = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            f64::from(q[0]),
            f64::from(q[1]),
            f64::from(q[2]),
            f64::from(q[3]),
        ));
        let angle = truth.angle_to(&est).to_degrees();
        let tilt = (truth * nalgebra::Vector3::z())
            .angle(&(est * nalgebra::Vector3::z()))
            .to_degrees();
        let v64 = |v: &[f32; 3]| {
            nalgebra::Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
        };
        let dp = v64(&state.position) - sample.position;
        let dv = v64(&state.velocity) - sample.velocity;
        trace.push(EstimationSample {
            t: sample.t,
            attitude_error_deg: angle,
            tilt_error_deg: tilt,
            position_error_m: dp.norm(),
            velocity_error_m_s: dv.norm(),
        });
        if sample.t < sim::STARTUP_S {
            continue;
        }
        if new_fix && let Some(inv) = &inverse {
            for axis in 0..2 {
                let e = nalgebra::Vector2::new(dp[axis], dv[axis]);
                nees_in += usize::from((e.transpose() * inv * e)[(0, 0)] <= CHI2_2_95);
                nees_n += 1;
            }
        }
        tilt_sq += tilt * tilt;
        att_sq += angle * angle;
        att_max = att_max.max(angle);
        pos_sq += dp.norm_squared();
        vel_sq += dv.norm_squared();
        n += 1;
    }
    if let (Some(t0), Some(last)) = (last_fix_t, run.samples.last()) {
        longest_gap = longest_gap.max(last.t - t0);
    }
    let rms = |sum: f64| {
        if n > 0 {
            (sum / n as f64).sqrt()
        } else {
            f64::NAN
        }
    };
    let status = estimated.estimator.status();
    let b = estimated.estimator.gyro_bias();
    let metrics = EstimationMetrics {
        attitude_error_rms_deg: rms(att_sq),
        attitude_error_max_deg: att_max,
        tilt_error_rms_deg: rms(tilt_sq),
        position_error_rms_m: rms(pos_sq),
        velocity_error_rms_m_s: rms(vel_sq),
        gyro_bias_error_rad_s: (nalgebra::Vector3::new(
            f64::from(b[0]),
            f64::from(b[1]),
            f64::from(b[2]),
        ) - run.gyro_bias)
            .norm(),
        rejected_samples: u64::from(status.rejected_samples) + u64::from(status.gated_fixes),
        nees_within_95_fraction: if nees_n > 0 {
            nees_in as f64 / nees_n as f64
        } else {
            f64::NAN
        },
        longest_dead_reckoning_s: longest_gap,
        final_status_flags: status.flags(),
    };
    (run, metrics, trace)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A controller that never changes the rotor speeds cannot pass: the checks can fail.
    struct Idle(usize);
    impl ApiController for Idle {
        fn period(&self) -> f64 {
            0.002
        }
        fn set_failed_rotors(&mut self, _: u32) {}
        fn step(&mut self, _: &VehicleState, _: &PositionSetpoint) -> Vec<f64> {
            vec![0.0; self.0]
        }
    }

    fn quad() -> Airframe {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/quad_x.toml");
        crate::load(std::path::Path::new(path))
            .expect("example spec loads")
            .airframe
    }

    #[test]
    fn a_controller_that_does_nothing_fails_the_step_and_the_helix() {
        let a = quad();
        assert!(check(&a, Check::Step, &mut Idle(4)).is_err());
        assert!(check(&a, Check::Helix, &mut Idle(4)).is_err());
    }

    #[test]
    fn the_synthesised_cascade_passes_the_step_through_the_api_adapter() {
        let spec = crate::load_accepted(
            std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/quad_x.toml")),
            &Thresholds::DEFAULT,
        )
        .expect("example spec loads");
        let mut c = crate::control::FlightController::new(&spec.airframe, &spec.design)
            .expect("controller");
        let v = check(&spec.airframe, Check::Step, &mut c).expect("step passes");
        assert!(v.summary.contains("settling"));
    }
}
