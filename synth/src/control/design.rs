//! Cascade gain synthesis by successive loop closure, from bandwidth targets or from defaults
//! derived from the airframe, every result checked on the discrete linear model of
//! [`super::chain`].
//!
//! Per loop (crossover `w`, rad/s):
//! - rate PID: `kp = J w` (crossover at `w` on `1 / (J s)`), `kd = kp T_m` (the derivative's zero
//!   cancels the motor lag `T_m`), `ki = kp w / 6` (integral corner well below crossover), the
//!   derivative filtered at `4 / T_m` so it amplifies noise by at most 5 over `kp`;
//! - attitude P: `kp = w`; velocity PI: `kp = w`, `ki = w^2 / 4` (`w^2 / 10` vertically); position
//!   P: `kp = w`.
//!
//! Defaults: the rate crossover is 60 % of the largest one at which the rate loop alone keeps
//! 45 degrees of phase margin and 6 dB of gain margin (the motor lag, the derivative filter and
//! the loop rate set that figure), and each outer loop is slower than the loop inside it by
//! [`SEPARATION`] (attitude / rate), 3 (velocity / attitude) and 2 (position / velocity). Yaw
//! runs at half the roll/pitch rate bandwidth: its torque comes from drag and is scarce. The
//! vertical velocity loop runs at twice the horizontal one (thrust has no attitude loop to wait
//! for).

use serde::Serialize;

use super::chain::{Break, Chain, ChainGains, ChainKind, Level, Margins};
use crate::spec::{Airframe, AttitudeLawChoice, DisturbanceObserverChoice, Located, Synthesis};

/// Required on every loop, opened at the actuator: phase margin, degrees.
pub const MIN_PHASE_MARGIN_DEG: f64 = 45.0;
/// Required on every loop, opened at the actuator: gain margin, dB.
pub const MIN_GAIN_MARGIN_DB: f64 = 6.0;
/// Rate crossover over attitude crossover, by default.
pub const SEPARATION: f64 = 4.0;
/// Smallest ratio between a loop's crossover and that of the loop around it that is accepted
/// from a spec.
pub const MIN_SEPARATION: f64 = 2.0;
/// Default rate-loop frequency, Hz.
pub const DEFAULT_RATE_HZ: f64 = 1000.0;

/// The tilt limit when the spec gives none and the thrust allows it, degrees: PX4's
/// `MPC_TILTMAX_AIR` and ArduPilot's `ANGLE_MAX` default. At 35 degrees the Monte Carlo's
/// strongest draws (6 m/s of wind and gust on rotor drag of 15 % of hover thrust per m/s) need
/// more horizontal force than the tilt gives, and the vehicle is blown off its point.
pub const DEFAULT_MAX_TILT_DEG: f64 = 45.0;

/// `control.disturbance_observer` when the spec leaves it out (see docs/control.md for the
/// measurements that chose it).
pub const DEFAULT_DISTURBANCE_OBSERVER: DisturbanceObserverChoice = DisturbanceObserverChoice::Full;
/// Rate observer bandwidth over the roll/pitch rate crossover target.
pub const RATE_OBSERVER_RATIO: f64 = 0.5;
/// Velocity observer bandwidth over the horizontal velocity crossover target.
pub const VELOCITY_OBSERVER_RATIO: f64 = 4.0;
/// Rate observer boundary layer, rad/s: a few gyro noise samples wide.
pub const RATE_OBSERVER_LAYER: f64 = 0.05;
/// Velocity observer boundary layer, m/s.
pub const VELOCITY_OBSERVER_LAYER: f64 = 0.05;
/// Velocity observer's prediction horizon (`ObserverGains::lead`) over the observer's own
/// low-frequency lag `2 / w_o` (1 cancels that lag to first order). Chosen by measurement
/// (docs/control.md): the prediction divides the circle's error by two to three with typical
/// unmodelled aerodynamics, but it also answers the disturbance the thrust's own error makes
/// in a manoeuvre, and the Monte Carlo's tail grows with it: at 1.0 seed004_hexa leaves the
/// envelope on 2 of 1,000 runs, at 1.25 on 10; 0.75 keeps every example at 1,000 of 1,000.
pub const VELOCITY_OBSERVER_LEAD: f64 = 0.75;

/// The feedforward's prediction horizon, s, for an observer of bandwidth `w_o` (rad/s, 0 off)
/// and lead `ratio` over its lag `2 / w_o`.
pub fn observer_lead_s(w_o: f64, ratio: f64) -> f64 {
    if w_o > 0.0 { ratio * 2.0 / w_o } else { 0.0 }
}

/// The free choices of the analytic design that the spec leaves open: how far below what the
/// motors allow the rate loop sits, how far apart the loops around it are, and where the
/// velocity integral's corner is. [`Tuning::DEFAULT`] is the first design tried; the acceptance
/// search (`synth::acceptance`) tries others in a fixed order when a scenario fails. A target
/// the spec sets (`control.*_bandwidth_hz`) always wins over the tuning's ratio for that loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tuning {
    /// Rate crossover over the largest that keeps the margins (rate loop alone), in (0, 1].
    pub rate_fraction: f64,
    /// Rate crossover over attitude crossover.
    pub attitude_separation: f64,
    /// Attitude crossover over horizontal velocity crossover.
    pub velocity_separation: f64,
    /// Velocity crossover over position crossover.
    pub position_separation: f64,
    /// Horizontal velocity crossover over its integral's corner (`ki = kv^2 / ratio`); the
    /// vertical corner sits 2.5 times lower still.
    pub integral_ratio: f64,
    /// Whether the rate fraction is taken of the smaller of the margins' largest rate
    /// crossover and the torque authority's ([`RateLimit::authority_rad_s`]), or of the
    /// margins' alone. The two differ only on frames whose authority is small for how fast
    /// their motors and loop rate let the rate loop be.
    pub authority_capped: bool,
    /// The LQR law's position and velocity excursions in Bryson's rule, as a share of
    /// [`super::lqr::STATE_SCALE`]'s (smaller is tighter), when this tuning designs the LQR
    /// law: a spec with `synthesis = "lqr"`, or one that leaves `synthesis` out and whose
    /// cascade tunings all fail their acceptance (`synth::acceptance`), which then gets the
    /// LQR law. `None`: the spec's law, an LQR one at
    /// [`super::lqr::DEFAULT_TRACKING_SHARE`].
    pub lqr_tracking_share: Option<f64>,
}

impl Tuning {
    /// The first design tried: the ratios of the textbook successive loop closure.
    pub const DEFAULT: Tuning = Tuning {
        rate_fraction: 0.6,
        attitude_separation: SEPARATION,
        velocity_separation: 3.0,
        position_separation: 2.0,
        integral_ratio: 4.0,
        authority_capped: true,
        lqr_tracking_share: None,
    };
}

impl Default for Tuning {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Limits the cascade enforces.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Limits {
    /// Largest commanded tilt, rad.
    pub max_tilt_rad: f64,
    /// Largest body-rate setpoint per axis, rad/s.
    pub max_rate_rad_s: [f64; 3],
    /// Largest speed setpoint, m/s.
    pub max_speed_m_s: f64,
    /// Largest commanded acceleration, m/s^2.
    pub max_accel_m_s2: f64,
    /// Smallest collective thrust commanded, N.
    pub min_thrust_n: f64,
    /// Largest collective thrust commanded, N.
    pub max_thrust_n: f64,
    /// Torque the rate loop may ask for per axis, N m.
    pub max_torque_nm: [f64; 3],
    /// Angular acceleration the attitude loop plans its stops with per axis, rad/s^2:
    /// [`ATTITUDE_ACCEL_SHARE`] of the smaller side of the axis's torque authority at hover
    /// over its inertia (0: a proportional attitude loop).
    pub attitude_accel_rad_s2: [f64; 3],
    /// Deceleration the position loop plans its stops with, m/s^2: [`POSITION_BRAKE_SHARE`]
    /// of the acceleration limit (0: a proportional position loop).
    pub position_brake_m_s2: f64,
}

/// Share of each axis's torque authority over its inertia the attitude loop plans its stops
/// with (`rotorgen_runtime::control::planned_stop`): the rest is left to the rate
/// loop's disturbance rejection and to the other axes.
pub const ATTITUDE_ACCEL_SHARE: f64 = 0.5;

/// Share of the acceleration limit the position loop plans its stops with: the velocity loop
/// must follow a velocity setpoint that falls at this rate, with the rest of the acceleration
/// limit for its own error and the disturbances.
pub const POSITION_BRAKE_SHARE: f64 = 0.3;

/// Shortest transition a position-setpoint jump is shaped into, per second of the position
/// loop's time constant (`1 / kp`, the slowest axis): the loops follow a quintic's
/// feedforward to the step's 2 % when it lasts about this many of their time constants
/// (measured on the examples, `tests/acceptance/` and the random airframes: a 1.4 m step
/// shaped so settles in 1.1 to 2.7 s where the bare step took 1.7 to 4.0, docs/control.md).
pub const TRANSITION_TIME_CONSTANTS: f64 = 2.75;

/// Bounds on the shortest transition, s: below, the loops' own speed keeps the step short
/// anyway (and the quintic's acceleration limit takes over); above, the quintic alone (it
/// reaches 2 % of the jump at 87 % of its duration) would leave too little of the 3 s the
/// step is judged at.
pub const TRANSITION_RANGE_S: (f64, f64) = (1.0, 2.5);

/// Share of the speed and acceleration limits a transition may plan its peaks with: the rest is
/// the loops' own, for their errors and the disturbances.
pub const TRANSITION_LIMIT_SHARE: f64 = 0.5;

/// Jumps no longer than this reach the loops unshaped, m: a centimetre is linear to every loop,
/// and a trajectory's own rounding stays far below it.
pub const TRANSITION_MIN_JUMP_M: f64 = 0.01;

/// How jumps in the position setpoint are shaped into a minimum-jerk path
/// (`rotorgen_runtime::control::transition`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TransitionDesign {
    /// Shortest transition, s.
    pub min_duration_s: f64,
    /// Jumps up to this length pass unshaped, m.
    pub min_jump_m: f64,
    /// Peak speed a transition plans at most, m/s.
    pub max_speed_m_s: f64,
    /// Peak acceleration a transition plans at most, m/s^2.
    pub max_accel_m_s2: f64,
}

impl TransitionDesign {
    /// The transitions for a position loop of gains `kp` (1/s, per axis) within `limits`.
    pub fn for_loops(kp: &[f64; 3], limits: &Limits) -> Self {
        let slowest = kp.iter().copied().fold(f64::INFINITY, f64::min);
        let (lo, hi) = TRANSITION_RANGE_S;
        let min_duration_s = if slowest.is_finite() && slowest > 0.0 {
            (TRANSITION_TIME_CONSTANTS / slowest).clamp(lo, hi)
        } else {
            hi
        };
        Self {
            min_duration_s,
            min_jump_m: TRANSITION_MIN_JUMP_M,
            max_speed_m_s: TRANSITION_LIMIT_SHARE * limits.max_speed_m_s,
            max_accel_m_s2: TRANSITION_LIMIT_SHARE * limits.max_accel_m_s2,
        }
    }
}

/// Roll/pitch rate error, rad/s, at which a rate loop at the authority's cap
/// ([`RateLimit::authority_rad_s`]) asks for the whole torque authority: the cap is the
/// smaller roll/pitch angular authority over this. A rate loop much faster than its torque
/// lets it be saturates on the rate errors of every manoeuvre and gust, and the attitude and
/// velocity loops closed around a saturating rate loop fall into a limit cycle that no margin
/// of the linear analysis shows (a random 9.8 kg twelve-rotor frame with 8 ms motors at 4 kHz,
/// 59 rad/s^2 of roll authority: at a 37.6 Hz rate crossover the 1 m step never settled and
/// the helix swung 0.5 m at the body-rate limit; at 20 Hz turbulence still tilted it 44 deg;
/// at 12 Hz, where 0.78 rad/s of rate error asks for the whole authority, every check
/// passed). Every example airframe keeps at least 1 rad/s, so none is capped.
pub const SATURATING_RATE_ERROR_RAD_S: f64 = 0.5;

/// Rate-loop gains per body axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RateDesign {
    /// P, N m/(rad/s).
    pub kp: [f64; 3],
    /// I, N m/rad.
    pub ki: [f64; 3],
    /// D on the measurement, N m/(rad/s^2).
    pub kd: [f64; 3],
    /// Derivative filter cutoff, rad/s.
    pub derivative_cutoff: f64,
    /// Integral bound, N m.
    pub integral_limit: [f64; 3],
}

/// Position and velocity gains per world axis (x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PositionDesign {
    /// Position P, 1/s.
    pub kp: [f64; 3],
    /// Velocity P, 1/s.
    pub kv: [f64; 3],
    /// Velocity I, 1/s^2.
    pub ki: [f64; 3],
    /// Bound on the velocity integral, m/s^2.
    pub max_integral: f64,
}

/// One loop's figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopReport {
    /// Which loop.
    pub level: Level,
    /// Crossover of the loop opened at its own output, Hz.
    pub bandwidth_hz: Option<f64>,
    /// Margins with this loop and those inside it closed, opened at the actuator.
    pub margins: Margins,
}

/// One axis chain's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChainReport {
    /// `roll`, `pitch`, `yaw` or `vertical`.
    pub name: &'static str,
    /// The chain as analysed.
    #[serde(skip)]
    pub chain: Chain,
    /// Loops, innermost first.
    pub loops: Vec<LoopReport>,
    /// Closed-loop poles with every loop closed, `[re, im]` in the z-plane, largest first.
    pub poles: Vec<[f64; 2]>,
    /// Largest pole magnitude (< 1: stable).
    pub spectral_radius: f64,
}

/// Gains of the closed-loop rotor speed controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedLoopDesign {
    /// Throttle per rad/s.
    pub kp: f64,
    /// Throttle per rad.
    pub ki: f64,
    /// Bound on the integral share of the throttle.
    pub max_integral: f64,
}

/// [`ReactionLimit`] as a design reports it, Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReactionLimitHz {
    /// The right-half-plane zero of the rotors' spin-up reaction on roll or pitch, Hz.
    pub zero_hz: f64,
    /// The largest rate crossover keeping the margins without the reaction, Hz.
    pub without_hz: f64,
}

/// Everything the controller of an airframe needs, with the analysis that justifies it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Design {
    /// Rate-loop frequency, Hz.
    pub rate_hz: f64,
    /// Attitude loop runs every this many rate periods.
    pub attitude_divider: u32,
    /// Position loop runs every this many rate periods.
    pub position_divider: u32,
    /// Attitude law.
    #[serde(serialize_with = "law_name")]
    pub attitude_law: AttitudeLawChoice,
    /// How the gains were made.
    #[serde(serialize_with = "synthesis_name")]
    pub synthesis: Synthesis,
    /// Limits.
    pub limits: Limits,
    /// Rate loop.
    pub rate: RateDesign,
    /// Attitude P per body axis, 1/s.
    pub attitude_kp: [f64; 3],
    /// Position and velocity loops.
    pub position: PositionDesign,
    /// Closed-loop speed control, when the firmware measures rotor speed.
    pub speed_loop: Option<SpeedLoopDesign>,
    /// Worst motor time constant, s.
    pub motor_time_constant_s: f64,
    /// Largest rate crossover that keeps the required margins, Hz.
    pub achievable_rate_bandwidth_hz: f64,
    /// Largest rate crossover the roll/pitch torque authority carries, Hz
    /// ([`RateLimit::authority_rad_s`]; infinite when unbounded). A tuning's rate fraction is
    /// taken of the smaller of the two; a spec's `rate_bandwidth_hz` is not held to it.
    pub authority_rate_bandwidth_hz: f64,
    /// Where the roll/pitch rotors' spin-up reaction holds the rate loop's largest crossover
    /// well below what the motors and the loop rate allow ([`ReactionLimit::binds`]): the
    /// right-half-plane zero and the crossover without it, Hz; `None` elsewhere.
    pub reaction_limit: Option<ReactionLimitHz>,
    /// Per-chain analysis: roll, pitch, yaw, vertical.
    pub chains: Vec<ChainReport>,
    /// The free choices this design was made with.
    pub tuning: Tuning,
    /// With `synthesis = "lqr"`: the wrench LQR that replaces the loops (the cascade gains above
    /// then serve only the non-finite-input fallback).
    pub lqr: Option<super::lqr::WrenchLqr>,
    /// With `synthesis = "backstepping"`: seed 004's law that replaces the loops (absent from
    /// JSON otherwise; the cascade gains above then serve the fallback and its derivation).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backstepping: Option<super::backstepping::BacksteppingDesign>,
    /// With `synthesis = "euler_pid"`: seed 001's per-axis PIDs that replace the loops (absent
    /// from JSON otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub euler_pid: Option<super::euler_pid::EulerPidDesign>,
    /// With `synthesis = "fuzzy"`: seed 003's fuzzy controllers that replace the loops (absent
    /// from JSON otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fuzzy: Option<super::fuzzy::FuzzyDesign>,
    /// Which disturbance observers run.
    #[serde(serialize_with = "observer_choice_name")]
    pub disturbance_observer: DisturbanceObserverChoice,
    /// The rate loop's observer (angular acceleration, rad/s^2), when on (absent from JSON
    /// when off).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_observer: Option<ObserverDesign>,
    /// The velocity loop's observer (acceleration, m/s^2), when on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_observer: Option<ObserverDesign>,
    /// The drag the spec models (`body.drag`, `[aero]`), linearised at hover: the position
    /// loop cancels the drag of its reference velocity and the velocity observer's model
    /// explains the measured velocity's. Absent with no drag, and under LQR (whose law has no
    /// position loop to feed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drag_feedforward: Option<DragDesign>,
    /// How jumps in the position setpoint are shaped; absent under the seeds' laws
    /// (backstepping, per-axis PID, fuzzy), which fly their papers' position laws on the
    /// setpoint as given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transition: Option<TransitionDesign>,
}

/// The modelled drag per unit mass, body FRD (`rotorgen_runtime::control::drag::DragModel`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DragDesign {
    /// Linear drag per unit mass, 1/s: the body acceleration is `-linear v_body`.
    pub linear_per_s: [[f64; 3]; 3],
    /// Quadratic drag per unit mass along body x, y, z, 1/m.
    pub quadratic_per_m: [f64; 3],
}

/// One disturbance observer's gains (`rotorgen_runtime::control::observer`), the same on
/// its three axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ObserverDesign {
    /// Bandwidth `w_o` of the linear observer inside the boundary layer, rad/s.
    pub bandwidth_rad_s: f64,
    /// `gamma = 2 w_o`, 1/s.
    pub gamma: f64,
    /// `chi = w_o^2 layer`: the slew rate outside the layer, per second.
    pub chi: f64,
    /// Boundary-layer width, in the measurement's units.
    pub layer: f64,
    /// Bound on each component of the estimate.
    pub max_estimate: f64,
    /// Per period, the fraction of the way the modelled rotor wrench moves to the allocated
    /// one: `1 - exp(-T / tau)` for the slowest motor.
    pub model_lag: f64,
    /// Prediction horizon of the feedforward `d + lead d'`, s (0: the estimate as it is).
    pub lead_s: f64,
}

impl ObserverDesign {
    fn new(
        bandwidth_rad_s: f64,
        layer: f64,
        max_estimate: f64,
        model_lag: f64,
        lead_s: f64,
    ) -> Self {
        Self {
            model_lag,
            lead_s,
            bandwidth_rad_s,
            gamma: 2.0 * bandwidth_rad_s,
            chi: bandwidth_rad_s * bandwidth_rad_s * layer,
            layer,
            max_estimate,
        }
    }
}

fn observer_choice_name<S: serde::Serializer>(
    x: &DisturbanceObserverChoice,
    s: S,
) -> Result<S::Ok, S::Error> {
    s.serialize_str(x.name())
}

fn law_name<S: serde::Serializer>(law: &AttitudeLawChoice, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(match law {
        AttitudeLawChoice::Geometric => "geometric",
        AttitudeLawChoice::Euler => "euler",
    })
}

fn synthesis_name<S: serde::Serializer>(x: &Synthesis, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(x.name())
}

impl Design {
    /// Whether the torque authority's cap is below the margins' limit for this airframe
    /// ([`RateLimit::authority_binds`], from the figures the design records); whether this
    /// design was held to it is [`Tuning::authority_capped`].
    pub fn authority_binds(&self) -> bool {
        self.authority_rate_bandwidth_hz < self.achievable_rate_bandwidth_hz
    }

    /// The first figure of the design that is not a finite number, by name (e.g.
    /// `chains[roll].spectral_radius`), or `None` when every one is. Margins may be infinite (a
    /// loop without a crossover) but not NaN; a crossover may be absent but not non-finite.
    pub fn first_non_finite(&self) -> Option<String> {
        let mut figures: Vec<(String, f64)> = Vec::new();
        let mut add = |name: &str, values: &[f64]| {
            for (i, x) in values.iter().enumerate() {
                figures.push((format!("{name}[{i}]"), *x));
            }
        };
        let l = &self.limits;
        add("limits.max_tilt_rad", &[l.max_tilt_rad]);
        add("limits.max_rate_rad_s", &l.max_rate_rad_s);
        add(
            "limits.speed_accel_thrust",
            &[
                l.max_speed_m_s,
                l.max_accel_m_s2,
                l.min_thrust_n,
                l.max_thrust_n,
            ],
        );
        add("limits.max_torque_nm", &l.max_torque_nm);
        let r = &self.rate;
        add("rate.kp", &r.kp);
        add("rate.ki", &r.ki);
        add("rate.kd", &r.kd);
        add("rate.derivative_cutoff", &[r.derivative_cutoff]);
        add("rate.integral_limit", &r.integral_limit);
        add("attitude_kp", &self.attitude_kp);
        let p = &self.position;
        add("position.kp", &p.kp);
        add("position.kv", &p.kv);
        add("position.ki", &p.ki);
        add("position.max_integral", &[p.max_integral]);
        if let Some(s) = &self.speed_loop {
            add("speed_loop", &[s.kp, s.ki, s.max_integral]);
        }
        add("motor_time_constant_s", &[self.motor_time_constant_s]);
        add(
            "achievable_rate_bandwidth_hz",
            &[self.achievable_rate_bandwidth_hz],
        );
        let mut margins: Vec<(String, &Margins)> = Vec::new();
        for c in &self.chains {
            add(
                &format!("chains[{}].spectral_radius", c.name),
                &[c.spectral_radius],
            );
            for pole in &c.poles {
                add(&format!("chains[{}].poles", c.name), pole);
            }
            for lr in &c.loops {
                if let Some(b) = lr.bandwidth_hz {
                    add(&format!("chains[{}].bandwidth_hz", c.name), &[b]);
                }
                margins.push((format!("chains[{}].margins", c.name), &lr.margins));
            }
        }
        if let Some(q) = &self.lqr {
            add("lqr.q", &q.q);
            add("lqr.r", &q.r);
            for row in &q.k {
                add("lqr.k", row);
            }
            add(
                "lqr.figures",
                &[
                    q.motor_time_constant_s,
                    q.lag_decay,
                    q.residual,
                    q.spectral_radius,
                ],
            );
            for pole in &q.design_poles {
                add("lqr.design_poles", pole);
            }
            for (name, m) in &q.margins {
                margins.push((format!("lqr.margins[{name}]"), m));
            }
        }
        if let Some((name, _)) = figures.iter().find(|(_, x)| !x.is_finite()) {
            return Some(name.clone());
        }
        margins.into_iter().find_map(|(name, m)| {
            let bad = m.phase_margin_deg.is_nan()
                || m.gain_margin_db.is_nan()
                || m.crossover_rad_s.is_some_and(|w| !w.is_finite());
            bad.then_some(name)
        })
    }
}

impl Design {
    /// Base period, s.
    pub fn period(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Worst phase margin over every loop, degrees, and worst gain margin, dB.
    pub fn worst_margins(&self) -> (f64, f64) {
        let all = self.chains.iter().flat_map(|c| c.loops.iter());
        let pm = all
            .clone()
            .map(|l| l.margins.phase_margin_deg)
            .fold(f64::INFINITY, f64::min);
        let gm = all
            .map(|l| l.margins.gain_margin_db)
            .fold(f64::INFINITY, f64::min);
        (pm, gm)
    }
}

/// Why no acceptable gains exist for a spec.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// A bandwidth target beyond what the motors and loop rate allow.
    #[error(
        "`control.{field}`: the {loop_name} loop cannot reach {requested_hz:.2} Hz with the required margins ({MIN_PHASE_MARGIN_DEG} deg, {MIN_GAIN_MARGIN_DB} dB) on it and the loops around it, given the motors' {time_constant_ms:.0} ms time constant and the {rate_hz} Hz loop; expected at most {achievable_hz:.2} Hz"
    )]
    Bandwidth {
        /// Spec field.
        field: &'static str,
        /// Where it was written.
        span: std::ops::Range<usize>,
        /// Loop name, e.g. `roll rate`.
        loop_name: String,
        /// What was asked, Hz.
        requested_hz: f64,
        /// The most the loop reaches with the margins, Hz.
        achievable_hz: f64,
        /// Worst motor time constant, ms.
        time_constant_ms: f64,
        /// Rate loop frequency, Hz.
        rate_hz: f64,
    },
    /// Two loops too close in bandwidth.
    #[error(
        "`control.{field}`: {requested_hz:.2} Hz is within a factor {MIN_SEPARATION} of the {inner} loop's {inner_hz:.2} Hz; successive loop closure needs each loop slower than the one inside it, expected at most {limit_hz:.2} Hz"
    )]
    Separation {
        /// Spec field.
        field: &'static str,
        /// Where it was written.
        span: std::ops::Range<usize>,
        /// What was asked, Hz.
        requested_hz: f64,
        /// The loop inside.
        inner: &'static str,
        /// Its bandwidth, Hz.
        inner_hz: f64,
        /// Largest accepted, Hz.
        limit_hz: f64,
    },
    /// LQR synthesis failed or its closed loop is not stable with motor lag and delay.
    #[error("LQR synthesis at {rate_hz} Hz failed: {reason}")]
    Lqr {
        /// What went wrong.
        reason: String,
        /// Rate loop frequency, Hz.
        rate_hz: f64,
    },
    /// Seed 004's law cannot be derived for the airframe or keeps no margins.
    #[error("backstepping synthesis at {rate_hz} Hz failed: {reason}")]
    Backstepping {
        /// What went wrong.
        reason: String,
        /// Rate loop frequency, Hz.
        rate_hz: f64,
    },
    /// Seed 001's law keeps no margins on the airframe.
    #[error("euler_pid synthesis at {rate_hz} Hz failed: {reason}")]
    EulerPid {
        /// What went wrong.
        reason: String,
        /// Rate loop frequency, Hz.
        rate_hz: f64,
    },
    /// Seed 003's law keeps no margins on the airframe.
    #[error("fuzzy synthesis at {rate_hz} Hz failed: {reason}")]
    Fuzzy {
        /// What went wrong.
        reason: String,
        /// Rate loop frequency, Hz.
        rate_hz: f64,
    },
    /// The spec's bandwidth targets together leave a loop short of its margins, and lowering
    /// any one of them alone does not help.
    #[error(
        "`control.{field}`: with the [control] bandwidth targets the {loop_name} loop keeps only {phase_margin_deg:.1} deg and {gain_margin_db:.1} dB (required {MIN_PHASE_MARGIN_DEG} deg, {MIN_GAIN_MARGIN_DB} dB); expected lower targets, further apart (leave them out for the defaults)"
    )]
    Targets {
        /// The first target the spec set.
        field: &'static str,
        /// Where it was written.
        span: std::ops::Range<usize>,
        /// Loop short of its margins.
        loop_name: String,
        /// Its phase margin, degrees.
        phase_margin_deg: f64,
        /// Its gain margin, dB.
        gain_margin_db: f64,
    },
    /// No gains with the required margins exist for this airframe and loop rate.
    #[error(
        "no cascade gains keep {MIN_PHASE_MARGIN_DEG} deg of phase margin and {MIN_GAIN_MARGIN_DB} dB of gain margin on this airframe at {rate_hz} Hz (worst: {loop_name} loop, {phase_margin_deg:.1} deg, {gain_margin_db:.1} dB); expected a faster loop rate or faster motors"
    )]
    NoMargin {
        /// Worst loop.
        loop_name: String,
        /// Its phase margin, degrees.
        phase_margin_deg: f64,
        /// Its gain margin, dB.
        gain_margin_db: f64,
        /// Rate loop frequency, Hz.
        rate_hz: f64,
    },
}

impl DesignError {
    /// The spec field and bytes the error is about, when it is about one.
    pub fn location(&self) -> Option<(&'static str, std::ops::Range<usize>)> {
        match self {
            DesignError::Bandwidth { field, span, .. }
            | DesignError::Separation { field, span, .. }
            | DesignError::Targets { field, span, .. } => Some((field, span.clone())),
            DesignError::NoMargin { .. }
            | DesignError::Lqr { .. }
            | DesignError::Backstepping { .. }
            | DesignError::EulerPid { .. }
            | DesignError::Fuzzy { .. } => None,
        }
    }
}

/// Crossover targets, rad/s.
#[derive(Debug, Clone, Copy)]
struct Targets {
    rate: f64,
    attitude: f64,
    velocity: f64,
    position: f64,
    /// Horizontal velocity crossover over its integral corner.
    integral_ratio: f64,
    /// Rate observer bandwidth, rad/s (0: off), the same on every axis as the runtime runs it.
    rate_observer: f64,
    /// Velocity observer bandwidth, rad/s (0: off), likewise.
    velocity_observer: f64,
    /// Velocity observer's prediction horizon over its own lag `2 / w_o` (0: none).
    velocity_observer_lead: f64,
    /// Whether the velocity observer's model explains the modelled drag (drag feedforward).
    drag_in_observer: bool,
}

/// Rate PD for crossover `w` on `(1 + k s) / ((1 + tau s) J s)`: the derivative supplies the
/// lead the spin-up reaction `k` does not, `td = max(tau - k, 0)`, and `kp` puts `|L| = 1` at `w`.
fn rate_pd(inertia: f64, reaction: f64, tau: f64, w: f64) -> (f64, f64) {
    let td = (tau - reaction).max(0.0);
    let mag = |x: f64| (1.0 + (w * x).powi(2)).sqrt();
    let kp = inertia * w * mag(tau) / (mag(td) * mag(reaction));
    (kp, kp * td)
}

fn inertia_and_reaction(kind: ChainKind) -> (f64, f64) {
    match kind {
        ChainKind::Tilt {
            inertia,
            reaction_lead,
            ..
        }
        | ChainKind::Yaw {
            inertia,
            reaction_lead,
        } => (inertia, reaction_lead),
        ChainKind::Vertical { .. } => (0.0, 0.0),
    }
}

fn chain_gains(kind: ChainKind, tau: f64, period: f64, t: &Targets) -> ChainGains {
    let integral_ratio = t.integral_ratio;
    let (inertia, reaction) = inertia_and_reaction(kind);
    let (rate, attitude) = match kind {
        ChainKind::Yaw { .. } => (0.5 * t.rate, 0.5 * t.attitude),
        _ => (t.rate, t.attitude),
    };
    // Vertical velocity acts on thrust through the motor lag alone, with no attitude loop in
    // between: it can run twice as fast as the horizontal one, which leaves the position loop
    // around it more phase.
    let velocity = match kind {
        ChainKind::Vertical { .. } => 2.0 * t.velocity,
        _ => t.velocity,
    };
    // The vertical integral corner stays well below that faster crossover (a decade at the
    // default tuning).
    let integral_ratio = match kind {
        ChainKind::Vertical { .. } => 2.5 * integral_ratio,
        _ => integral_ratio,
    };
    let (kp, kd) = rate_pd(inertia, reaction, tau, rate);
    ChainGains {
        rate_kp: kp,
        rate_ki: kp * rate / 6.0,
        rate_kd: kd,
        derivative_cutoff: derivative_cutoff(tau, period),
        attitude_kp: attitude,
        velocity_kp: velocity,
        velocity_ki: velocity * velocity / integral_ratio,
        position_kp: t.position,
        rate_observer_rad_s: t.rate_observer,
        velocity_observer_rad_s: t.velocity_observer,
        velocity_observer_lead_s: observer_lead_s(t.velocity_observer, t.velocity_observer_lead),
        velocity_observer_drag: match kind {
            ChainKind::Tilt { drag, .. } | ChainKind::Vertical { drag, .. }
                if t.drag_in_observer && t.velocity_observer > 0.0 =>
            {
                drag
            }
            _ => 0.0,
        },
    }
}

/// `4 / T_m`, and at most a quarter of the Nyquist frequency.
fn derivative_cutoff(tau: f64, period: f64) -> f64 {
    (4.0 / tau).min(0.25 * std::f64::consts::PI / period)
}

fn chain(kind: ChainKind, tau: f64, period: f64, t: &Targets) -> Chain {
    Chain {
        kind,
        motor_time_constant: tau,
        period,
        gains: chain_gains(kind, tau, period, t),
    }
}

/// Largest rate crossover (rad/s) at which the rate loop alone is stable and keeps the required
/// margins: bisection in log frequency between 0.5 rad/s and Nyquist (margins fall as the
/// crossover rises toward the lag, delay and filter corners, so the boundary is single).
fn achievable_rate(kind: ChainKind, tau: f64, period: f64) -> f64 {
    let ok = |w: f64| {
        let t = Targets {
            rate: w,
            attitude: 0.0,
            velocity: 0.0,
            position: 0.0,
            integral_ratio: Tuning::DEFAULT.integral_ratio,
            rate_observer: 0.0,
            velocity_observer: 0.0,
            velocity_observer_lead: 0.0,
            drag_in_observer: false,
        };
        let c = chain(kind, tau, period, &t);
        c.poles(Level::Rate).iter().all(|p| p.norm() < 1.0)
            && c.margins(Level::Rate, Break::Actuator)
                .meet(MIN_PHASE_MARGIN_DEG, MIN_GAIN_MARGIN_DB)
    };
    let (mut lo, mut hi) = (0.5f64, std::f64::consts::PI / period);
    if !ok(lo) {
        return 0.0;
    }
    if ok(hi) {
        return hi;
    }
    while hi / lo > 1.002 {
        let mid = (lo * hi).sqrt();
        if ok(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The largest `w` in `(floor, start]` for which `fits` holds, to 0.5 %: down from `start` in
/// steps of a quarter until one fits (the first from above, as a finer scan would find unless
/// a narrow fitting band hides between two steps), then bisected (geometrically) between it and
/// the step above. `None` when nothing above `floor` fits. Calls `fits` (each a design of the
/// whole cascade) once, then once per quarter between `start` and `floor` (at most 46, from an
/// 8 kHz loop's Nyquist frequency to 0.05 rad/s), then at most 7 times: a 1 % scan took
/// hundreds and, through the acceptance search's forty designs, a minute to refuse one field.
pub(super) fn largest_fitting(start: f64, floor: f64, fits: impl Fn(f64) -> bool) -> Option<f64> {
    const STEP: f64 = 0.75;
    const RESOLUTION: f64 = 1.005;
    if !(start > floor && start.is_finite()) {
        return None;
    }
    if fits(start) {
        return Some(start);
    }
    let mut hi = start;
    let mut lo = start * STEP;
    while !fits(lo) {
        hi = lo;
        lo *= STEP;
        if lo <= floor {
            return None;
        }
    }
    // fits(lo), !fits(hi): halve the ratio between them; 0.75 to 1.005 is 6 halvings.
    for _ in 0..16 {
        if hi / lo <= RESOLUTION {
            break;
        }
        let mid = (lo * hi).sqrt();
        if fits(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}

/// Every loop of the chain keeps the required margins (opened at the actuator, with it and the
/// loops inside closed) and the whole chain is stable.
pub(super) fn acceptable(c: &Chain) -> bool {
    acceptable_within(c, &MarginMemo::default())
}

/// [`acceptable`], its margins kept in `memo`.
fn acceptable_within(c: &Chain, memo: &MarginMemo) -> bool {
    c.spectral_radius() < 1.0
        && c.levels().all(|l| {
            memo.margins(c, l, Break::Actuator)
                .meet(MIN_PHASE_MARGIN_DEG, MIN_GAIN_MARGIN_DB)
        })
}

/// The margins one design has analysed, by chain, loop and break. A design checks its final
/// targets' chains (`acceptable`) and then reports the same loops (`report`): a margin
/// analysis is a 600-point frequency sweep, and a third of a design's were these repeats.
/// Kept for one design only (a chain is compared by value, so the same gains give the same
/// margins bit for bit).
#[derive(Default)]
struct MarginMemo(std::cell::RefCell<Vec<(Chain, Level, Break, Margins)>>);

impl MarginMemo {
    /// `c`'s margins at `level` opened at `at`, analysed once.
    fn margins(&self, c: &Chain, level: Level, at: Break) -> Margins {
        let found = self
            .0
            .borrow()
            .iter()
            .find(|(k, l, b, _)| k == c && *l == level && *b == at)
            .map(|e| e.3);
        found.unwrap_or_else(|| {
            let m = c.margins(level, at);
            self.0.borrow_mut().push((*c, level, at, m));
            m
        })
    }
}

/// The `[control]` field holding `level`'s bandwidth target, and its value.
fn target_field(
    spec: &crate::spec::ControlSpec,
    level: Level,
) -> (&'static str, &Option<Located<f64>>) {
    match level {
        Level::Rate => ("rate_bandwidth_hz", &spec.rate_bandwidth_hz),
        Level::Attitude => ("attitude_bandwidth_hz", &spec.attitude_bandwidth_hz),
        Level::Velocity => ("velocity_bandwidth_hz", &spec.velocity_bandwidth_hz),
        Level::Position => ("position_bandwidth_hz", &spec.position_bandwidth_hz),
    }
}

fn report(name: &'static str, c: Chain, memo: &MarginMemo) -> ChainReport {
    let levels: Vec<Level> = c.levels().collect();
    let loops = levels
        .iter()
        .map(|&level| {
            let margins = memo.margins(&c, level, Break::Actuator);
            // The innermost loop's own break is the actuator: the same analysis, not redone.
            let own = if level == c.innermost() {
                margins
            } else {
                memo.margins(&c, level, Break::Output(level))
            };
            LoopReport {
                level,
                bandwidth_hz: own.crossover_rad_s.map(|w| w / std::f64::consts::TAU),
                margins,
            }
        })
        .collect();
    let poles = c.poles(c.outermost());
    ChainReport {
        name,
        chain: c,
        loops,
        spectral_radius: poles.first().map_or(0.0, |p| p.norm()),
        poles: poles.iter().map(|p| [p.re, p.im]).collect(),
    }
}

fn located(x: &Option<Located<f64>>) -> Option<(f64, std::ops::Range<usize>)> {
    x.as_ref().map(|l| (l.value, l.span.clone()))
}

/// Designs the controller for `airframe` at the default [`Tuning`].
pub fn design(airframe: &Airframe) -> Result<Design, DesignError> {
    design_tuned(airframe, &Tuning::DEFAULT)
}

/// Designs the controller for `airframe` with the free choices of `tuning`.
pub fn design_tuned(airframe: &Airframe, tuning: &Tuning) -> Result<Design, DesignError> {
    design_tuned_within(airframe, tuning, &RateLimit::of(airframe))
}

/// What bounds every design of an airframe whatever its tuning: the largest roll/pitch rate
/// crossover at which the rate loop alone keeps the margins, set by the slowest motor and the
/// loop rate. Finding it is a bisection of rate-loop margin analyses, two thirds of a design's
/// time, so a search over tunings finds it once ([`design_tuned_within`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimit {
    /// The largest rate crossover, rad/s (0 when no rate loop keeps the margins).
    pub achievable_rad_s: f64,
    /// The roll/pitch rotors' spin-up reaction where it opposes the torque it makes, and what
    /// it costs the rate loop ([`ReactionLimit`]); `None` where it does not oppose it.
    pub reaction: Option<ReactionLimit>,
    /// The largest rate crossover the torque authority carries, rad/s: the smaller roll/pitch
    /// angular authority at hover over [`SATURATING_RATE_ERROR_RAD_S`] (infinite when the
    /// authority is unknown or unbounded).
    pub authority_rad_s: f64,
    /// The smaller side of each axis's torque authority at hover, N m (other torques and
    /// lateral forces held at zero; infinite when it cannot be found): what the cap and every
    /// design's planned stops ([`Limits::attitude_accel_rad_s2`]) are made of, found once
    /// with the rest (six linear programs).
    pub torque_authority_nm: [f64; 3],
}

impl RateLimit {
    /// The rate limit of `airframe`.
    pub fn of(airframe: &Airframe) -> Self {
        let (period, tau) = (loop_period(airframe), slowest_motor(airframe));
        let b = crate::effectiveness::effectiveness(&airframe.rotors);
        let torque = torque_authority(airframe, &b);
        let j = airframe.body.inertia;
        let authority: [f64; 3] = std::array::from_fn(|k| torque[k] / j[(k, k)]);
        let tilt_authority = authority[0].min(authority[1]);
        let kinds = chain_kinds(airframe, &hover_drag(airframe));
        let achievable = |kinds: &[(&'static str, ChainKind)]| {
            kinds
                .iter()
                .take(2)
                .map(|(_, k)| achievable_rate(*k, tau, period))
                .fold(f64::INFINITY, f64::min)
        };
        let achievable_rad_s = achievable(&kinds);
        Self {
            achievable_rad_s,
            reaction: ReactionLimit::of(&kinds, achievable),
            authority_rad_s: if tilt_authority > 0.0 {
                tilt_authority / SATURATING_RATE_ERROR_RAD_S
            } else {
                f64::INFINITY
            },
            torque_authority_nm: torque,
        }
    }

    /// The largest rate crossover `tuning`'s fraction is taken of, rad/s: the smaller of the
    /// margins' and the authority's when the tuning is [`Tuning::authority_capped`], else the
    /// margins'.
    pub fn usable_rad_s(&self, tuning: &Tuning) -> f64 {
        if tuning.authority_capped {
            self.achievable_rad_s.min(self.authority_rad_s)
        } else {
            self.achievable_rad_s
        }
    }

    /// Whether the authority's cap is below the margins' limit, so that a capped tuning and an
    /// uncapped one design differently.
    pub fn authority_binds(&self) -> bool {
        self.authority_rad_s < self.achievable_rad_s
    }
}

/// The rotors' spin-up reaction on roll and pitch where it opposes the torque it makes.
///
/// Changing rotor speeds to make a roll or pitch torque `f` also makes the motors' reaction
/// torque `k f'` on the body (`ChainKind::Tilt::reaction_lead`). On planar frames it is
/// nearly zero; with rotors tilted about their arms it is the spin-up reaction along the tilted
/// axes, and where it has the opposite sign (`k < 0`) the body first turns the wrong way: a
/// right-half-plane zero at `-1 / k` that no gain can cancel, which holds the rate loop's
/// crossover to a fraction of it whatever the motors and the loop rate allow.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReactionLimit {
    /// The smaller roll/pitch right-half-plane zero `-1 / k`, rad/s.
    pub zero_rad_s: f64,
    /// The largest rate crossover keeping the margins with the reaction taken away, rad/s:
    /// what the motors and the loop rate alone allow.
    pub without_rad_s: f64,
}

/// The reaction holds the rate loop when taking it away raises the largest crossover by more
/// than this factor (a quarter: beyond the bisection's 0.2 % and the motors' own corner).
pub const REACTION_BINDS_FACTOR: f64 = 1.25;

impl ReactionLimit {
    /// The limit for the chains `kinds` (roll and pitch first), `achievable_of` finding the
    /// largest rate crossover of a set of chains (rad/s); `None` when neither roll's nor
    /// pitch's reaction opposes its torque.
    fn of(
        kinds: &[(&'static str, ChainKind)],
        achievable_of: impl Fn(&[(&'static str, ChainKind)]) -> f64,
    ) -> Option<Self> {
        let opposing = |k: &ChainKind| match *k {
            ChainKind::Tilt { reaction_lead, .. } if reaction_lead < 0.0 => Some(reaction_lead),
            _ => None,
        };
        let zero_rad_s = kinds
            .iter()
            .take(2)
            .filter_map(|(_, k)| opposing(k))
            .map(|k| -1.0 / k)
            .fold(f64::INFINITY, f64::min);
        if !zero_rad_s.is_finite() {
            return None;
        }
        let mut without = kinds.to_vec();
        for (_, k) in &mut without {
            if let ChainKind::Tilt { reaction_lead, .. } = k {
                *reaction_lead = 0.0;
            }
        }
        Some(Self {
            zero_rad_s,
            without_rad_s: achievable_of(&without),
        })
    }

    /// Whether the reaction holds a rate loop whose largest crossover is `achievable` (rad/s)
    /// well below what the motors and the loop rate allow ([`REACTION_BINDS_FACTOR`]).
    pub fn binds(&self, achievable: f64) -> bool {
        self.without_rad_s > REACTION_BINDS_FACTOR * achievable
    }
}

/// The rate loop's period, s.
fn loop_period(airframe: &Airframe) -> f64 {
    1.0 / loop_rate_hz(airframe)
}

/// The rate loop's frequency, Hz.
fn loop_rate_hz(airframe: &Airframe) -> f64 {
    airframe
        .control
        .rate_hz
        .as_ref()
        .map_or(DEFAULT_RATE_HZ, |r| r.value)
}

/// The slowest motor's time constant, s.
fn slowest_motor(airframe: &Airframe) -> f64 {
    airframe
        .rotors
        .iter()
        .map(|r| r.time_constant)
        .fold(0.0, f64::max)
}

/// The drag the airframe's model feels about hover.
fn hover_drag(airframe: &Airframe) -> crate::model::HoverDrag {
    crate::model::Model::from_airframe(airframe).hover_drag()
}

/// The four chains of the cascade, named: roll, pitch, yaw, vertical.
/// The chains' plant has the drag the model has at hover (`drag`, [`hover_drag`]); their
/// observer model explains it only when the runtime's does (`drag_feedforward`).
fn chain_kinds(
    airframe: &Airframe,
    drag: &crate::model::HoverDrag,
) -> [(&'static str, ChainKind); 4] {
    let j = airframe.body.inertia;
    let (m, g) = (airframe.body.mass, airframe.body.gravity);
    let k = reaction_leads(airframe);
    [
        (
            "roll",
            ChainKind::Tilt {
                inertia: j[(0, 0)],
                gravity: g,
                reaction_lead: k[0],
                // Roll tilts the thrust towards body y, pitch towards body x.
                drag: drag.linear[(1, 1)],
            },
        ),
        (
            "pitch",
            ChainKind::Tilt {
                inertia: j[(1, 1)],
                gravity: g,
                reaction_lead: k[1],
                drag: drag.linear[(0, 0)],
            },
        ),
        (
            "yaw",
            ChainKind::Yaw {
                inertia: j[(2, 2)],
                reaction_lead: k[2],
            },
        ),
        (
            "vertical",
            ChainKind::Vertical {
                mass: m,
                drag: drag.linear[(2, 2)],
            },
        ),
    ]
}

/// [`design_tuned`] with the airframe's [`RateLimit`] already found (`limit` must be
/// `RateLimit::of(airframe)`): the acceptance search designs forty tunings of one airframe.
pub fn design_tuned_within(
    airframe: &Airframe,
    tuning: &Tuning,
    limit: &RateLimit,
) -> Result<Design, DesignError> {
    // A tuning with an LQR share designs the LQR law on a spec that left the method to the
    // search (the spec's cascade default): the acceptance search's last resort. A spec that
    // names its method keeps it.
    let switched;
    let airframe = if tuning.lqr_tracking_share.is_some()
        && airframe.control.synthesis == Synthesis::Cascade
        && !airframe.control.synthesis_given
    {
        let mut a = airframe.clone();
        a.control.synthesis = Synthesis::Lqr;
        switched = a;
        &switched
    } else {
        airframe
    };
    let spec = &airframe.control;
    let rate_hz = loop_rate_hz(airframe);
    let period = loop_period(airframe);
    let divider = |f: &Option<Located<f64>>| {
        f.as_ref()
            .map_or(1, |f| (rate_hz / f.value).round().max(1.0) as u32)
    };
    let tau = slowest_motor(airframe);
    let (j, g) = (airframe.body.inertia, airframe.body.gravity);
    let drag = hover_drag(airframe);
    let kinds = chain_kinds(airframe, &drag);
    let achievable = limit.achievable_rad_s;
    let tau_ms = tau * 1e3;
    let hz = |w: f64| w / std::f64::consts::TAU;

    // Targets: the spec's, checked, or the defaults.
    let memo = MarginMemo::default();
    let meets = |t: &Targets| {
        kinds
            .iter()
            .all(|(_, kind)| acceptable_within(&chain(*kind, tau, period, t), &memo))
    };
    let rate = match located(&spec.rate_bandwidth_hz) {
        Some((f, span)) => {
            let w = f * std::f64::consts::TAU;
            let fits = |w: f64| {
                targets_for(spec, w, tuning).is_ok_and(|t| meets(&fit_observers(t, &meets)))
            };
            if w > achievable || !fits(w) {
                // The most the whole cascade allows with this rate target's outer loops as the
                // spec sets them (or at their default ratios).
                if let Some(best) = largest_fitting(w.min(achievable), 0.05, fits) {
                    return Err(DesignError::Bandwidth {
                        field: "rate_bandwidth_hz",
                        span,
                        loop_name: "roll/pitch rate".into(),
                        requested_hz: f,
                        achievable_hz: hz(best),
                        time_constant_ms: tau_ms,
                        rate_hz,
                    });
                }
            }
            w
        }
        None => tuning.rate_fraction.clamp(0.05, 1.0) * limit.usable_rad_s(tuning),
    };
    let targets = fit_observers(targets_for(spec, rate, tuning)?, &meets);

    let chains: Vec<ChainReport> = kinds
        .iter()
        .map(|(name, kind)| report(name, chain(*kind, tau, period, &targets), &memo))
        .collect();
    // Every loop of every chain must keep the margins, and every chain must be stable.
    for c in &chains {
        // The innermost loop short of its margins is the one to blame; a chain whose loops all
        // keep their margins yet is unstable overall blames its outermost loop.
        let failing = c
            .loops
            .iter()
            .find(|l| !l.margins.meet(MIN_PHASE_MARGIN_DEG, MIN_GAIN_MARGIN_DB))
            .or_else(|| c.loops.last().filter(|_| c.spectral_radius >= 1.0));
        if let Some(l) = failing {
            // Blame the failing loop if lowering its own target helps, else the first loop
            // around it whose target the spec set and whose lowering does.
            for level in c.chain.levels().filter(|level| *level >= l.level) {
                let (field, given) = target_field(spec, level);
                let Some((f, span)) = located(given) else {
                    continue;
                };
                let achievable = achievable_outer(c.chain.kind, tau, period, &targets, level);
                if achievable > 0.0 {
                    return Err(DesignError::Bandwidth {
                        field,
                        span,
                        achievable_hz: hz(achievable),
                        loop_name: format!("{} {}", c.name, level.name()),
                        requested_hz: f,
                        time_constant_ms: tau_ms,
                        rate_hz,
                    });
                }
            }
            // No single target can be lowered alone: point at the targets the spec set.
            let first_set = [
                Level::Rate,
                Level::Attitude,
                Level::Velocity,
                Level::Position,
            ]
            .into_iter()
            .map(|level| target_field(spec, level))
            .find(|(_, g)| g.is_some());
            if let Some((field, Some(given))) = first_set {
                return Err(DesignError::Targets {
                    field,
                    span: given.span.clone(),
                    loop_name: format!("{} {}", c.name, l.level.name()),
                    phase_margin_deg: l.margins.phase_margin_deg,
                    gain_margin_db: l.margins.gain_margin_db,
                });
            }
            return Err(DesignError::NoMargin {
                loop_name: format!("{} {}", c.name, l.level.name()),
                phase_margin_deg: l.margins.phase_margin_deg,
                gain_margin_db: l.margins.gain_margin_db,
                rate_hz,
            });
        }
    }

    let limits = limits(airframe, &limit.torque_authority_nm);
    let per_axis = |c: &ChainReport| c.chain.gains;
    let [roll, pitch, yaw, vertical] = [
        per_axis(&chains[0]),
        per_axis(&chains[1]),
        per_axis(&chains[2]),
        per_axis(&chains[3]),
    ];
    let rate_design = RateDesign {
        kp: [roll.rate_kp, pitch.rate_kp, yaw.rate_kp],
        ki: [roll.rate_ki, pitch.rate_ki, yaw.rate_ki],
        kd: [roll.rate_kd, pitch.rate_kd, yaw.rate_kd],
        derivative_cutoff: derivative_cutoff(tau, period),
        integral_limit: limits.max_torque_nm.map(|t| 0.3 * t),
    };
    let speed_loop = spec.rotor_speed_feedback.then(|| {
        let a = airframe.rotors.iter().map(|r| r.esc.a).fold(0.0, f64::max);
        SpeedLoopDesign {
            kp: 0.5 * a,
            ki: 0.5 * a / tau,
            max_integral: 0.2,
        }
    });
    let lqr = match spec.synthesis {
        Synthesis::Cascade | Synthesis::Backstepping | Synthesis::EulerPid | Synthesis::Fuzzy => {
            None
        }
        Synthesis::Lqr => {
            // The velocity observer serves the LQR law as it does the cascade's velocity
            // loop, at the cascade's ratio to the velocity target, weakened by
            // `wrench_lqr` until the LQR's margins hold.
            let choice = spec
                .disturbance_observer
                .unwrap_or(DEFAULT_DISTURBANCE_OBSERVER);
            let bandwidth = VELOCITY_OBSERVER_RATIO * targets.velocity;
            let observer = choice
                .velocity()
                .then(|| super::lqr::VelocityObserverModel {
                    bandwidth_rad_s: bandwidth,
                    lead_s: observer_lead_s(bandwidth, targets.velocity_observer_lead),
                    model_lag: super::chain::motor_lag_per_period(tau, period),
                    drag_in_model: spec.drag_feedforward && !drag.is_none(),
                });
            let share = tuning
                .lqr_tracking_share
                .unwrap_or(super::lqr::DEFAULT_TRACKING_SHARE);
            let l = super::lqr::wrench_lqr(
                airframe,
                period,
                observer,
                limits.position_brake_m_s2,
                share,
            )
            .map_err(|e| DesignError::Lqr {
                reason: e.to_string(),
                rate_hz,
            })?;
            if l.spectral_radius >= 1.0 {
                return Err(DesignError::Lqr {
                    reason: format!(
                        "with the motors' lag and one period of delay the closed loop has a pole of magnitude {:.6}",
                        l.spectral_radius
                    ),
                    rate_hz,
                });
            }
            Some(l)
        }
    };
    let observers = spec
        .disturbance_observer
        .unwrap_or(DEFAULT_DISTURBANCE_OBSERVER);
    // The LQR law has no rate loop for the rate observer; the velocity observer is the one
    // its analysis kept, if any.
    let observers = match &lqr {
        Some(l) if l.velocity_observer.is_some() => DisturbanceObserverChoice::Full,
        Some(_) => DisturbanceObserverChoice::Off,
        None => observers,
    };
    let model_lag = super::chain::motor_lag_per_period(tau, period);
    let rate_observer = (targets.rate_observer > 0.0 && lqr.is_none()).then(|| {
        let j = airframe.body.inertia;
        let largest = (0..3)
            .map(|k| limits.max_torque_nm[k] / j[(k, k)])
            .fold(0.0, f64::max);
        ObserverDesign::new(
            targets.rate_observer,
            RATE_OBSERVER_LAYER,
            largest,
            model_lag,
            0.0,
        )
    });
    let velocity_observer = match &lqr {
        Some(l) => l.velocity_observer.map(|o| {
            velocity_observer_design(airframe, &limits, o.bandwidth_rad_s, model_lag, o.lead_s)
        }),
        None => (targets.velocity_observer > 0.0).then(|| {
            velocity_observer_design(
                airframe,
                &limits,
                targets.velocity_observer,
                model_lag,
                observer_lead_s(targets.velocity_observer, targets.velocity_observer_lead),
            )
        }),
    };
    let drag_feedforward = (spec.drag_feedforward && !drag.is_none()).then(|| DragDesign {
        linear_per_s: std::array::from_fn(|a| std::array::from_fn(|b| drag.linear[(a, b)])),
        quadratic_per_m: std::array::from_fn(|a| drag.quadratic[a]),
    });
    let position = PositionDesign {
        kp: [roll.position_kp, pitch.position_kp, vertical.position_kp],
        kv: [roll.velocity_kp, pitch.velocity_kp, vertical.velocity_kp],
        ki: [roll.velocity_ki, pitch.velocity_ki, vertical.velocity_ki],
        max_integral: 0.3 * g,
    };
    let backstepping = match spec.synthesis {
        Synthesis::Backstepping => Some(
            super::backstepping::design(
                &chains,
                &position,
                &limits,
                [j[(0, 0)], j[(1, 1)], j[(2, 2)]],
                period,
            )
            .map_err(|reason| DesignError::Backstepping { reason, rate_hz })?,
        ),
        _ => None,
    };
    let euler_pid = match spec.synthesis {
        Synthesis::EulerPid => Some(
            super::euler_pid::design(&chains, &position, &limits)
                .map_err(|reason| DesignError::EulerPid { reason, rate_hz })?,
        ),
        _ => None,
    };
    let fuzzy = match spec.synthesis {
        Synthesis::Fuzzy => Some(
            super::fuzzy::design(&chains, &position, &limits)
                .map_err(|reason| DesignError::Fuzzy { reason, rate_hz })?,
        ),
        _ => None,
    };
    let (rate_observer, velocity_observer, observers) =
        observers_for_law(spec.synthesis, rate_observer, velocity_observer, observers);
    let transition = matches!(spec.synthesis, Synthesis::Cascade | Synthesis::Lqr)
        .then(|| TransitionDesign::for_loops(&position.kp, &limits));
    Ok(Design {
        transition,
        backstepping,
        euler_pid,
        fuzzy,
        drag_feedforward,
        disturbance_observer: observers,
        rate_observer,
        velocity_observer,
        lqr,
        rate_hz,
        attitude_divider: divider(&spec.attitude_hz),
        position_divider: divider(&spec.position_hz),
        attitude_law: spec.attitude,
        synthesis: spec.synthesis,
        limits,
        rate: rate_design,
        attitude_kp: [roll.attitude_kp, pitch.attitude_kp, yaw.attitude_kp],
        position,
        speed_loop,
        motor_time_constant_s: tau,
        achievable_rate_bandwidth_hz: hz(achievable),
        authority_rate_bandwidth_hz: hz(limit.authority_rad_s),
        reaction_limit: limit
            .reaction
            .filter(|r| r.binds(achievable))
            .map(|r| ReactionLimitHz {
                zero_hz: hz(r.zero_rad_s),
                without_hz: hz(r.without_rad_s),
            }),
        chains,
        tuning: *tuning,
    })
}

/// The observers a law runs, from those the cascade's design made for it, with the choice that
/// names them; one place for every law's rule (LQR's are off before design, in `targets_for`).
/// - Seed 004 observes the attitude and the rates only: no velocity observer. Its law has no
///   rate integral, so the rate observer is its only answer to a steady torque (a rotor's thrust
///   off by a fifth is a step of tens of rad/s^2): it runs linear up to its bound (the layer as
///   wide as the bound over the bandwidth) rather than slewing at `chi` outside a thin layer as
///   beside the cascade's integral.
/// - Seed 001 has no observers: its integrals answer steady disturbances.
/// - Seed 003 has none either, nor integrals: a steady disturbance leaves a steady error.
fn observers_for_law(
    synthesis: Synthesis,
    rate: Option<ObserverDesign>,
    velocity: Option<ObserverDesign>,
    choice: DisturbanceObserverChoice,
) -> (
    Option<ObserverDesign>,
    Option<ObserverDesign>,
    DisturbanceObserverChoice,
) {
    match synthesis {
        Synthesis::Backstepping => {
            let rate = rate.map(|o| {
                ObserverDesign::new(
                    o.bandwidth_rad_s,
                    (o.max_estimate / o.bandwidth_rad_s).max(o.layer),
                    o.max_estimate,
                    o.model_lag,
                    o.lead_s,
                )
            });
            let choice = if rate.is_some() {
                DisturbanceObserverChoice::Rate
            } else {
                DisturbanceObserverChoice::Off
            };
            (rate, None, choice)
        }
        Synthesis::EulerPid | Synthesis::Fuzzy => (None, None, DisturbanceObserverChoice::Off),
        Synthesis::Cascade | Synthesis::Lqr => (rate, velocity, choice),
    }
}

/// `targets` with the observers weakened until every chain keeps its margins: the first of
/// [`OBSERVER_FALLBACKS`] (factors on the rate and velocity observers' bandwidths) that does,
/// the rate observer given up before the velocity one (which does most of the work; see
/// docs/control.md). An observer never costs a design the loops alone would pass.
fn fit_observers(targets: Targets, meets: &dyn Fn(&Targets) -> bool) -> Targets {
    if targets.rate_observer == 0.0 && targets.velocity_observer == 0.0 {
        return targets;
    }
    let scaled = |(r, v): (f64, f64), lead: f64| Targets {
        rate_observer: targets.rate_observer * r,
        velocity_observer: targets.velocity_observer * v,
        velocity_observer_lead: targets.velocity_observer_lead * lead,
        ..targets
    };
    // Each strength with its prediction first, then without: the lead is given up before
    // the bandwidth it serves.
    OBSERVER_FALLBACKS
        .iter()
        .flat_map(|f| [scaled(*f, 1.0), scaled(*f, 0.0)])
        .find(|t| meets(t))
        .unwrap_or_else(|| scaled((0.0, 0.0), 0.0))
}

/// The velocity observer at `bandwidth` (rad/s): its bound is all the horizontal force the
/// tilt limit gives, which may go to cancelling a disturbance.
fn velocity_observer_design(
    airframe: &Airframe,
    limits: &Limits,
    bandwidth: f64,
    model_lag: f64,
    lead_s: f64,
) -> ObserverDesign {
    ObserverDesign::new(
        bandwidth,
        VELOCITY_OBSERVER_LAYER,
        airframe.body.gravity * limits.max_tilt_rad.tan(),
        model_lag,
        lead_s,
    )
}

/// The observer strengths `fit_observers` tries, in order: (rate, velocity) factors.
pub const OBSERVER_FALLBACKS: [(f64, f64); 6] = [
    (1.0, 1.0),
    (0.0, 1.0),
    (0.0, 0.7),
    (0.0, 0.5),
    (0.0, 0.25),
    (0.0, 0.0),
];

/// Crossover targets for a rate-loop target `rate` (rad/s): each outer loop's from the spec,
/// checked to be at most half the loop inside it, or the tuning's ratio.
fn targets_for(
    spec: &crate::spec::ControlSpec,
    rate: f64,
    tuning: &Tuning,
) -> Result<Targets, DesignError> {
    let hz = |w: f64| w / std::f64::consts::TAU;
    let outer = |field: &'static str,
                 given: &Option<Located<f64>>,
                 inner: f64,
                 inner_name: &'static str,
                 ratio: f64|
     -> Result<f64, DesignError> {
        match located(given) {
            Some((f, span)) => {
                let w = f * std::f64::consts::TAU;
                if w * MIN_SEPARATION > inner * (1.0 + 1e-9) {
                    return Err(DesignError::Separation {
                        field,
                        span,
                        requested_hz: f,
                        inner: inner_name,
                        inner_hz: hz(inner),
                        limit_hz: hz(inner / MIN_SEPARATION),
                    });
                }
                Ok(w)
            }
            None => Ok(inner / ratio),
        }
    };
    let attitude = outer(
        "attitude_bandwidth_hz",
        &spec.attitude_bandwidth_hz,
        rate,
        "rate",
        tuning.attitude_separation,
    )?;
    let velocity = outer(
        "velocity_bandwidth_hz",
        &spec.velocity_bandwidth_hz,
        attitude,
        "attitude",
        tuning.velocity_separation,
    )?;
    let position = outer(
        "position_bandwidth_hz",
        &spec.position_bandwidth_hz,
        velocity,
        "velocity",
        tuning.position_separation,
    )?;
    let observers = spec
        .disturbance_observer
        .unwrap_or(DEFAULT_DISTURBANCE_OBSERVER);
    let lqr = spec.synthesis == Synthesis::Lqr;
    Ok(Targets {
        rate,
        attitude,
        velocity,
        position,
        integral_ratio: tuning.integral_ratio,
        rate_observer: if observers.rate() && !lqr {
            RATE_OBSERVER_RATIO * rate
        } else {
            0.0
        },
        velocity_observer: if observers.velocity() && !lqr {
            VELOCITY_OBSERVER_RATIO * velocity
        } else {
            0.0
        },
        velocity_observer_lead: VELOCITY_OBSERVER_LEAD,
        drag_in_observer: spec.drag_feedforward && !lqr,
    })
}

/// Largest target (rad/s, in the spec's terms) for `level` at which `kind`'s chain, every other
/// target as given, keeps the margins on every loop and is stable; searched downward from the
/// given target in 3 % steps.
fn achievable_outer(
    kind: ChainKind,
    tau: f64,
    period: f64,
    targets: &Targets,
    level: Level,
) -> f64 {
    let mut scale = 1.0;
    for _ in 0..200 {
        scale *= 0.97;
        let mut t = *targets;
        let value = {
            let slot = match level {
                Level::Rate => &mut t.rate,
                Level::Attitude => &mut t.attitude,
                Level::Velocity => &mut t.velocity,
                Level::Position => &mut t.position,
            };
            *slot *= scale;
            *slot
        };
        // Lower than twice the loop around it would break the separation the spec must keep.
        let outer = match level {
            Level::Rate => Some(t.attitude),
            Level::Attitude if !matches!(kind, ChainKind::Yaw { .. }) => Some(t.velocity),
            Level::Velocity => Some(t.position),
            _ => None,
        };
        if outer.is_some_and(|o| value < MIN_SEPARATION * o) {
            return 0.0;
        }
        if acceptable(&chain(kind, tau, period, &t)) {
            return value;
        }
    }
    0.0
}

/// Spin-up reaction lead per body axis, s: the allocator turns a torque demand into speed changes
/// `dw_i = du_i / (2 w_i)` at hover, whose motor reaction torques `-J_r s_i dw_i' a_i` add a
/// multiple of the demand's rate of change to the torque the body sees. The diagonal of that
/// map, through the allocator's unconstrained gain, is the lead each axis's rate loop sees.
fn reaction_leads(airframe: &Airframe) -> [f64; 3] {
    use crate::allocation::embedded::EmbeddedTables;
    use crate::allocation::{AllocationProblem, AllocationSettings};
    let Some(trim) = crate::model::Model::from_airframe(airframe).hover_trim() else {
        return [0.0; 3];
    };
    let problem = AllocationProblem::new(airframe, AllocationSettings::from_spec(airframe));
    // Validation refuses a spec whose tables cannot be computed before the design runs.
    let Ok(tables) = EmbeddedTables::new(&problem) else {
        return [0.0; 3];
    };
    let mut lead = [0.0; 3];
    for (axis, slot) in lead.iter_mut().enumerate() {
        *slot = airframe
            .rotors
            .iter()
            .zip(&trim.rotor_speed)
            .zip(&tables.wrench_gain)
            .filter(|((_, w), _)| **w > 1e-9)
            .map(|((r, w), gain)| {
                -r.inertia * r.spin.sign() * r.axis[axis] / (2.0 * w) * gain[3 + axis]
            })
            .sum();
    }
    lead
}

/// The smaller side of each axis's torque authority at hover, N m (other torques and lateral
/// forces held at zero; infinite when it cannot be found).
fn torque_authority(airframe: &Airframe, b: &nalgebra::DMatrix<f64>) -> [f64; 3] {
    match crate::analysis::authority(airframe, b, &[]) {
        Ok(Some(a)) => a.axes().map(|[lo, hi]| lo.abs().min(hi.abs())),
        _ => [f64::INFINITY; 3],
    }
}

/// Limits from the spec or from the airframe: thrust range, tilt the thrust margin allows,
/// and the planned stops from the torque authority at hover (`torque`, N m per axis,
/// [`RateLimit::torque_authority_nm`]).
fn limits(airframe: &Airframe, torque: &[f64; 3]) -> Limits {
    let spec = &airframe.control;
    let b = crate::effectiveness::effectiveness(&airframe.rotors);
    let weight = airframe.body.weight();
    let max_up = crate::analysis::max_upward_thrust(airframe, &b);
    let idle: f64 = airframe
        .rotors
        .iter()
        .enumerate()
        .map(|(i, r)| -b[(crate::effectiveness::FZ, i)] * r.u_min())
        .sum();
    let max_thrust = 0.9 * max_up;
    // Tilt at which the vertical part of the thrust limit still carries the weight, less 10 %.
    let thrust_tilt = (weight / max_thrust).clamp(0.0, 1.0).acos() * 0.9;
    let max_tilt = spec
        .max_tilt
        .as_ref()
        .map_or(thrust_tilt.min(DEFAULT_MAX_TILT_DEG.to_radians()), |t| {
            t.value
        });
    let max_rate = spec
        .max_rate
        .as_ref()
        .map_or(200f64.to_radians(), |r| r.value);
    let j = airframe.body.inertia;
    // A frame without authority on an axis (or an infinite one) plans nothing there.
    let attitude_accel_rad_s2 = std::array::from_fn(|k| {
        let a = ATTITUDE_ACCEL_SHARE * torque[k] / j[(k, k)];
        if a.is_finite() && a > 0.0 { a } else { 0.0 }
    });
    let max_accel_m_s2 = spec
        .max_accel
        .as_ref()
        .map_or((airframe.body.gravity * max_tilt.tan()).min(8.0), |a| {
            a.value
        });
    Limits {
        attitude_accel_rad_s2,
        position_brake_m_s2: POSITION_BRAKE_SHARE * max_accel_m_s2,
        max_tilt_rad: max_tilt,
        max_rate_rad_s: [max_rate, max_rate, 0.5 * max_rate],
        max_speed_m_s: spec.max_speed.as_ref().map_or(5.0, |s| s.value),
        max_accel_m_s2,
        min_thrust_n: (0.1 * weight).max(idle),
        max_thrust_n: max_thrust,
        max_torque_nm: *torque,
    }
}

#[cfg(test)]
mod tests {
    use super::{RateLimit, largest_fitting};

    fn spec(path: &str) -> crate::spec::Airframe {
        let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path);
        crate::load(&p).expect("the spec loads").airframe
    }

    #[test]
    fn a_tilted_rotors_opposing_spin_up_reaction_holds_the_rate_loop_below_its_motors_limit() {
        // tilted30_hexa's rotors lean 30 deg about their arms: speeding one up for roll or
        // pitch torque first twists the body the other way. hexa_x is planar, with the same
        // motors (30 ms) and loop rate (1 kHz), and no such reaction.
        let tilted = RateLimit::of(&spec("../tests/acceptance/tilted30_hexa.toml"));
        let planar = RateLimit::of(&spec("../specs/hexa_x.toml"));
        assert_eq!(planar.reaction, None);
        let r = tilted
            .reaction
            .expect("the tilted rotors' reaction opposes their torque");
        assert!(r.binds(tilted.achievable_rad_s), "{r:?} at {tilted:?}");
        // Taken away, what is left is the motors' and the loop's limit: the planar frame's
        // (the rate loop alone scales with the inertia, so the frames compare), to the
        // bisection's 0.2 % on each side.
        let ratio = r.without_rad_s / planar.achievable_rad_s;
        assert!((ratio - 1.0).abs() < 0.005, "{ratio}");
        // The zero is beyond the crossover it holds, as a right-half-plane zero's limit is.
        assert!(r.zero_rad_s > tilted.achievable_rad_s, "{r:?}");
        let d = super::design(&spec("../tests/acceptance/tilted30_hexa.toml")).expect("design");
        let reported = d.reaction_limit.expect("the design reports it");
        assert!((reported.without_hz * std::f64::consts::TAU - r.without_rad_s).abs() < 1e-9);
        let planar_design = super::design(&spec("../specs/hexa_x.toml")).expect("design");
        assert_eq!(planar_design.reaction_limit, None);
    }

    #[test]
    fn the_largest_fitting_target_is_found_to_half_a_percent_in_few_designs() {
        let calls = &std::cell::Cell::new(0);
        let below = |limit: f64| {
            move |w: f64| {
                calls.set(calls.get() + 1);
                w <= limit
            }
        };
        // From 8 kHz's Nyquist frequency down to a limit near the floor: the most steps.
        let start = std::f64::consts::PI * 8000.0;
        let found = largest_fitting(start, 0.05, below(0.07)).expect("0.07 fits");
        assert!(found <= 0.07 && found > 0.07 / 1.005, "{found}");
        assert!(calls.get() <= 54, "{} calls", calls.get());
        // A limit in the middle, and one at the start.
        let found = largest_fitting(75.0, 0.05, below(12.18)).expect("12.18 fits");
        assert!(found <= 12.18 && found > 12.18 / 1.005, "{found}");
        assert_eq!(largest_fitting(75.0, 0.05, below(80.0)), Some(75.0));
        // Nothing above the floor fits, or nothing to search.
        assert_eq!(largest_fitting(75.0, 0.05, below(0.01)), None);
        assert_eq!(largest_fitting(0.01, 0.05, below(1.0)), None);
        assert_eq!(largest_fitting(f64::NAN, 0.05, below(1.0)), None);
    }
}
