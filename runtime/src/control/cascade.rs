//! The whole controller, by successive loop closure: position -> attitude -> angular rate ->
//! allocation -> motor map, each loop run every `divider` base periods.
//!
//! One call to [`Cascade::step`] is one base (rate-loop) period. Its cost is bounded: each loop
//! is straight-line code and the allocator has a hard iteration bound.
//!
//! Inputs that are not finite never reach a motor: with a usable attitude and body rate the
//! vehicle is held level at its current heading on hover thrust; without them it gets hover
//! thrust and zero torque. Either way [`ControlStatus::input_fault`] is set.

use super::attitude::{AttitudeGains, AttitudeLaw, attitude_from_thrust, rate_setpoint};
use super::backstepping::{BacksteppingGains, BacksteppingState};
use super::drag::DragModel;
use super::euler_pid::{EulerPidGains, EulerPidState};
use super::fuzzy::{FuzzyGains, FuzzyState};
use super::lqr::{LqrGains, LqrReference, LqrState};
use super::motor::{MotorMap, SpeedGains, SpeedLoop};
use super::observer::{DisturbanceObserver, ObserverGains};
use super::position::{
    PositionController, PositionGains, PositionSetpoint, ThrustSetpoint, VehicleLimits,
};
use super::rate::{RateController, RateGains};
use super::rotation::{IDENTITY, Mat3, Vec3, add, all_finite, column, cross, dot, mul_vec, sub};
use super::transition::{SetpointTransition, TransitionGains};
use crate::allocation::{
    ActiveSet, AllocationStatus, AllocatorData, BoundState, WRENCH, allocate, bounds,
};
use crate::math::sqrt;

/// The measured vehicle state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Position, world NED, m.
    pub position: Vec3,
    /// Velocity, world NED, m/s.
    pub velocity: Vec3,
    /// Attitude quaternion `[w, x, y, z]`, body FRD to world NED.
    pub attitude: [f32; 4],
    /// Body angular velocity, rad/s.
    pub angular_velocity: Vec3,
}

impl VehicleState {
    /// At rest at the origin, level, facing north.
    pub const LEVEL: Self = Self {
        position: [0.0; 3],
        velocity: [0.0; 3],
        attitude: [1.0, 0.0, 0.0, 0.0],
        angular_velocity: [0.0; 3],
    };
}

/// Everything airframe-specific the cascade needs; generated crates hold one as a constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CascadeConfig<const N: usize> {
    /// Base period: the rate loop, allocation and motor map run every call, s.
    pub period: f32,
    /// The attitude loop runs every this many calls (0 is treated as 1).
    pub attitude_divider: u32,
    /// The position loop runs every this many calls (0 is treated as 1).
    pub position_divider: u32,
    /// Mass, gravity and the thrust range the position loop may ask for.
    pub vehicle: VehicleLimits,
    /// Inertia about the centre of gravity, body FRD, kg m^2 (for the gyroscopic feedforward).
    pub inertia: Mat3,
    /// Its inverse, kg^-1 m^-2 (for the rate observer's model).
    pub inertia_inverse: Mat3,
    /// Position and velocity loop gains and limits.
    pub position: PositionGains,
    /// Which attitude law runs.
    pub attitude_law: AttitudeLaw,
    /// Attitude loop gains and limits.
    pub attitude: AttitudeGains,
    /// Rate loop gains and limits.
    pub rate: RateGains<f32>,
    /// Allocation tables (precomputed in f64 by the generator).
    pub allocator: AllocatorData<N>,
    /// Lower speed limit per rotor, rad/s.
    pub omega_min: [f32; N],
    /// Upper speed limit per rotor, rad/s.
    pub omega_max: [f32; N],
    /// Largest speed change per base period per rotor, rad/s.
    pub max_step: [f32; N],
    /// Speed -> throttle.
    pub motor: MotorMap<N>,
    /// Which law turns the error into a wrench; every law falls back to the cascade's attitude
    /// and rate loops on non-finite input.
    pub law: ControlLaw,
    /// When set, [`Cascade::step_with_rotor_speeds`] closes a speed PI around the ESC map.
    pub speed_loop: Option<SpeedGains>,
    /// Disturbance observer on the body rates (angular acceleration, rad/s^2), its estimate
    /// fed forward into the torque demand; [`ObserverGains::OFF`] for none.
    pub rate_observer: ObserverGains,
    /// Disturbance observer on the velocity (acceleration, m/s^2, world), its estimate fed
    /// forward into the acceleration demand; [`ObserverGains::OFF`] for none.
    pub velocity_observer: ObserverGains,
    /// The drag the spec models: the position loop cancels the reference velocity's, the
    /// velocity observer's model explains the measured velocity's; [`DragModel::NONE`] for
    /// none.
    pub drag: DragModel,
    /// How jumps in the position setpoint are shaped into a path the loops can follow
    /// ([`super::transition`]); [`TransitionGains::OFF`] to hand them to the loops as they are.
    pub transition: TransitionGains,
}

/// The control law a configuration runs (`[control] synthesis`).
///
/// As large as its largest gains (LQR's), as `Option<LqrGains>` was: it lives once in flash
/// inside the configuration constant, and there is no heap to box into.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum ControlLaw {
    /// Successive loop closure: position, attitude and rate loops.
    Cascade,
    /// LQR full-state feedback in place of the position, attitude and rate loops.
    Lqr(LqrGains),
    /// Seed 004's sliding-surface PID and backstepping attitude law in place of the position,
    /// attitude and rate loops (the observers still run).
    Backstepping(BacksteppingGains),
    /// Seed 001's per-axis PIDs on position and Euler angles with its thrust inversion in
    /// place of the position, attitude and rate loops.
    EulerPid(EulerPidGains),
    /// Seed 003's Takagi-Sugeno-Kang fuzzy controllers on position and Euler angles, with seed
    /// 001's thrust inversion, in place of the position, attitude and rate loops.
    Fuzzy(FuzzyGains),
}

/// An attitude command, for stabilised (manual) flight and attitude experiments: the attitude
/// the vehicle should hold and the collective thrust, with no position loop (position and
/// velocity are not read, so it flies without a position source).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeSetpoint {
    /// Z-Y-X Euler angles body FRD to world NED: roll, pitch, yaw, rad.
    pub angles: [f32; 3],
    /// Collective thrust along the body's thrust axis, N (held within the thrust limits).
    pub thrust: f32,
}

/// What a step follows.
#[derive(Clone, Copy)]
enum Command<'a> {
    Position(&'a PositionSetpoint),
    Attitude(&'a AttitudeSetpoint),
}

/// The state of the law a configuration runs, beside the loops' own. A configuration runs one
/// law, so the laws' states share one place: the controller state is as large as the largest
/// of them, not their sum.
#[derive(Debug, Clone, Copy, PartialEq)]
enum LawState {
    /// The cascade keeps nothing beyond the loops' states.
    Cascade,
    /// The LQR's actuator lag model.
    Lqr(LqrState),
    /// Seed 004's position integral and differentiator.
    Backstepping(BacksteppingState),
    /// Seed 001's integrals and position-loop output.
    EulerPid(EulerPidState),
    /// Seed 003's position-controller output.
    Fuzzy(FuzzyState),
}

/// The LQR's lag model before its first step.
const NO_LQR_STATE: LqrState = LqrState {
    produced: [0.0; WRENCH],
    commanded: [0.0; WRENCH],
};

impl LawState {
    /// The empty state of `law`.
    const fn empty(law: &ControlLaw) -> Self {
        match law {
            ControlLaw::Cascade => Self::Cascade,
            ControlLaw::Lqr(_) => Self::Lqr(NO_LQR_STATE),
            ControlLaw::Backstepping(_) => Self::Backstepping(BacksteppingState::new()),
            ControlLaw::EulerPid(_) => Self::EulerPid(EulerPidState::new()),
            ControlLaw::Fuzzy(_) => Self::Fuzzy(FuzzyState::new()),
        }
    }

    /// Whether this is `law`'s state.
    fn serves(&self, law: &ControlLaw) -> bool {
        matches!(
            (self, law),
            (Self::Cascade, ControlLaw::Cascade)
                | (Self::Lqr(_), ControlLaw::Lqr(_))
                | (Self::Backstepping(_), ControlLaw::Backstepping(_))
                | (Self::EulerPid(_), ControlLaw::EulerPid(_))
                | (Self::Fuzzy(_), ControlLaw::Fuzzy(_))
        )
    }
}

/// How a step went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStatus {
    /// How the allocation ended.
    pub allocation: AllocationStatus,
    /// Allocation subproblem solves.
    pub iterations: u32,
    /// Some working rotor is at a speed or rate bound.
    pub saturated: bool,
    /// Wrench asked for but not produced (Fx, Fy, Fz in N, Mx, My, Mz in N m, body).
    pub unallocated: [f32; WRENCH],
    /// A speed, acceleration, tilt or thrust limit of the position loop was active.
    pub limited: bool,
    /// Some input was not finite; the output is the safe fallback.
    pub input_fault: bool,
}

/// One step's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CascadeOutput<const N: usize> {
    /// Rotor speed commands, rad/s (0 for stopped rotors).
    pub rotor_speed: [f32; N],
    /// Throttle per rotor, 0 to 1.
    pub throttle: [f32; N],
    /// `u = w^2` per rotor, rad^2/s^2.
    pub u: [f32; N],
    /// The wrench demanded of the allocator (body FRD, N and N m).
    pub wrench: [f32; WRENCH],
    /// Status flags.
    pub status: ControlStatus,
}

/// The controller's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cascade<const N: usize> {
    position: PositionController,
    rate: RateController<f32>,
    warm: ActiveSet<N>,
    previous_speed: [f32; N],
    has_previous: bool,
    failed_mask: u32,
    tick: u32,
    thrust_setpoint: ThrustSetpoint,
    rate_setpoint: Vec3,
    unallocated_torque: Vec3,
    law: LawState,
    speed: SpeedLoop<N>,
    rate_observer: DisturbanceObserver,
    velocity_observer: DisturbanceObserver,
    transition: SetpointTransition,
    /// The wrench the allocator produced last period (body FRD, N and N m).
    produced: [f32; WRENCH],
    /// [`Cascade::produced`] through each observer's motor lag: what the observers' model
    /// says the rotors make.
    lagged: [f32; WRENCH],
    lag_started: bool,
}

impl<const N: usize> Default for Cascade<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Cascade<N> {
    /// Integrators empty, no rotor failed, no previous command (no rate limit on the first
    /// step).
    pub const fn new() -> Self {
        Self {
            position: PositionController::new(),
            rate: RateController::new(),
            warm: ActiveSet::new(),
            previous_speed: [0.0; N],
            has_previous: false,
            failed_mask: 0,
            tick: 0,
            thrust_setpoint: ThrustSetpoint {
                attitude: IDENTITY,
                angular_velocity: [0.0; 3],
                thrust: 0.0,
                limited: false,
            },
            rate_setpoint: [0.0; 3],
            unallocated_torque: [0.0; 3],
            law: LawState::Cascade,
            speed: SpeedLoop::new(),
            rate_observer: DisturbanceObserver::new(),
            velocity_observer: DisturbanceObserver::new(),
            transition: SetpointTransition::new(),
            produced: [0.0; WRENCH],
            lagged: [0.0; WRENCH],
            lag_started: false,
        }
    }

    /// Back to [`Cascade::new`], keeping the failed-rotor mask.
    pub fn reset(&mut self) {
        let mask = self.failed_mask;
        *self = Self::new();
        self.failed_mask = mask;
    }

    /// Rotors to treat as stopped from the next step: bit `i` = rotor `i + 1`.
    pub fn set_failed_rotors(&mut self, mask: u32) {
        let valid = if N >= 32 { u32::MAX } else { (1u32 << N) - 1 };
        self.failed_mask = mask & valid;
    }

    /// The mask in force.
    pub fn failed_rotors(&self) -> u32 {
        self.failed_mask
    }

    /// Velocity integral of the position loop (m/s^2, world) and integral of the rate loop
    /// (N m, body), for monitoring.
    pub fn integrals(&self) -> (Vec3, Vec3) {
        (self.position.integral, self.rate.integral)
    }

    /// The disturbance observers' estimates: angular acceleration (rad/s^2, body) and
    /// acceleration (m/s^2, world), for monitoring (zero when off).
    pub fn disturbance_estimates(&self) -> (Vec3, Vec3) {
        (
            self.rate_observer.estimate(),
            self.velocity_observer.estimate(),
        )
    }

    /// Both observers one period on: what last period's produced wrench explains of the
    /// measured rates and velocity, the rest estimated as disturbance.
    /// `gyroscopic` is `w x J w` at the measured rates (N m), `drag` the modelled drag's
    /// acceleration at the measured velocity (m/s^2, world); without it (an attitude command)
    /// the velocity observer is reset rather than run.
    fn observe(
        &mut self,
        config: &CascadeConfig<N>,
        r: &Mat3,
        state: &VehicleState,
        gyroscopic: &Vec3,
        drag: Option<&Vec3>,
    ) {
        // Before the first allocation nothing was produced; after it the lag starts from what
        // was (a vehicle switched on at idle must not read its weight as a disturbance).
        if !self.has_previous {
            return;
        }
        if !self.lag_started {
            self.lagged = self.produced;
            self.lag_started = true;
        }
        for (k, (l, p)) in self.lagged.iter_mut().zip(&self.produced).enumerate() {
            let lag = if k < 3 {
                config.velocity_observer.model_lag
            } else {
                config.rate_observer.model_lag
            };
            *l += crate::math::clamp(lag, 0.0, 1.0) * (p - *l);
            if !l.is_finite() {
                *l = *p;
            }
        }
        let [fx, fy, fz, tx, ty, tz] = self.lagged;
        let w = state.angular_velocity;
        let net = sub(&[tx, ty, tz], gyroscopic);
        let angular = mul_vec(&config.inertia_inverse, &net);
        self.rate_observer
            .update(&config.rate_observer, &w, &angular, config.period);
        // Without the position loop (an attitude command) the velocity is not read.
        let Some(drag) = drag else {
            self.velocity_observer = DisturbanceObserver::new();
            return;
        };
        let m = config.vehicle.mass.max(1.0e-6);
        let force = mul_vec(r, &[fx, fy, fz]);
        let linear = add(
            &add(
                &super::rotation::scale(&force, 1.0 / m),
                &[0.0, 0.0, config.vehicle.gravity],
            ),
            drag,
        );
        self.velocity_observer.update(
            &config.velocity_observer,
            &state.velocity,
            &linear,
            config.period,
        );
    }

    /// One base period.
    pub fn step(
        &mut self,
        config: &CascadeConfig<N>,
        state: &VehicleState,
        setpoint: &PositionSetpoint,
    ) -> CascadeOutput<N> {
        self.run(config, state, Command::Position(setpoint))
    }

    /// One base period holding an attitude and a collective thrust: the law's attitude loops
    /// (the cascade's attitude and rate loops for the cascade and for LQR, whose full-state
    /// feedback has no attitude-only form; seed 004's backstepping attitude law; seed 001's and
    /// seed 003's Euler-angle controllers) without the position loop, which keeps its state
    /// for a switch back to [`Cascade::step`]. The velocity observer does not run.
    pub fn step_attitude(
        &mut self,
        config: &CascadeConfig<N>,
        state: &VehicleState,
        setpoint: &AttitudeSetpoint,
    ) -> CascadeOutput<N> {
        self.run(config, state, Command::Attitude(setpoint))
    }

    fn run(
        &mut self,
        config: &CascadeConfig<N>,
        state: &VehicleState,
        command: Command<'_>,
    ) -> CascadeOutput<N> {
        if !self.law.serves(&config.law) {
            // A new controller (or one given another configuration) starts the law's state.
            self.law = LawState::empty(&config.law);
        }
        let attitude = super::rotation::from_quaternion(&state.attitude);
        let rates_ok = all_finite(&state.angular_velocity);
        let inputs_ok = match command {
            Command::Position(setpoint) => {
                all_finite(&state.position)
                    && all_finite(&state.velocity)
                    && all_finite(&setpoint.position)
                    && all_finite(&setpoint.velocity)
                    && all_finite(&setpoint.acceleration)
                    && all_finite(&setpoint.jerk)
                    && setpoint.yaw.is_finite()
                    && setpoint.yaw_rate.is_finite()
                    // Finite values whose difference overflows (f32::MAX against -f32::MAX)
                    // are no measurement either.
                    && all_finite(&sub(&setpoint.position, &state.position))
                    && all_finite(&sub(&setpoint.velocity, &state.velocity))
            }
            Command::Attitude(setpoint) => {
                all_finite(&setpoint.angles) && setpoint.thrust.is_finite()
            }
        };
        // A jump in the position setpoint becomes a path with its feedforward; anything else
        // (an attitude command, input the loops will not take) drops the history, so the
        // setpoint the loops come back to is taken as it is.
        let shaped;
        let command = match command {
            Command::Position(setpoint) if inputs_ok => {
                match self
                    .transition
                    .shaped(&config.transition, setpoint, config.period)
                {
                    Some(s) => {
                        shaped = s;
                        Command::Position(&shaped)
                    }
                    None => command,
                }
            }
            _ => {
                self.transition.forget();
                command
            }
        };
        let hover = config.vehicle.mass * config.vehicle.gravity;
        let tick = self.tick;
        self.tick = self.tick.wrapping_add(1);

        let lqr_wrench = match (attitude, &config.law, command) {
            (Some(r), ControlLaw::Lqr(gains), Command::Position(setpoint))
                if rates_ok && inputs_ok =>
            {
                // The velocity observer runs as under the cascade; what it estimates, and the
                // modelled drag of the reference velocity, go into the reference, so that the
                // feedback regulates about a thrust vector that already cancels them.
                let (drag, reference_drag) =
                    config
                        .drag
                        .accelerations(&r, &state.velocity, &setpoint.velocity);
                self.observe(config, &r, state, &gyroscopic(config, state), Some(&drag));
                let known = add(
                    &self
                        .velocity_observer
                        .feedforward(&config.velocity_observer),
                    &reference_drag,
                );
                // The position loop, fed the reference as the measurement, leaves only its
                // feedforward: the reference attitude, rate and thrust of the thrust vector.
                let reference = self.position.step_compensated(
                    &config.position,
                    &config.vehicle,
                    &setpoint.position,
                    &setpoint.velocity,
                    setpoint,
                    &known,
                    config.period,
                );
                let reference = LqrReference {
                    position: setpoint.position,
                    velocity: setpoint.velocity,
                    attitude: reference.attitude,
                    angular_velocity: reference.angular_velocity,
                    thrust: reference.thrust,
                };
                let lag = match &self.law {
                    LawState::Lqr(s) => s,
                    _ => &NO_LQR_STATE,
                };
                Some(super::lqr::wrench(
                    gains,
                    lag,
                    &reference,
                    &state.position,
                    &state.velocity,
                    &r,
                    &state.angular_velocity,
                ))
            }
            _ => None,
        };
        let (thrust, torque, limited, fault) = match attitude {
            Some(_) if lqr_wrench.is_some() => (0.0, [0.0; 3], false, false),
            Some(r) if rates_ok && inputs_ok => {
                let gyroscopic = gyroscopic(config, state);
                let commanded_thrust = match command {
                    Command::Position(setpoint) => {
                        let (drag, reference_drag) =
                            config
                                .drag
                                .accelerations(&r, &state.velocity, &setpoint.velocity);
                        self.observe(config, &r, state, &gyroscopic, Some(&drag));
                        if tick.is_multiple_of(config.position_divider.max(1)) {
                            self.position_loop(config, &r, state, setpoint, &reference_drag);
                        }
                        None
                    }
                    Command::Attitude(setpoint) => {
                        self.observe(config, &r, state, &gyroscopic, None);
                        Some(self.hold_attitude(config, setpoint))
                    }
                };
                // Chosen by the (constant) configuration first, so that a crate's build keeps
                // only its own law's code; a state that is not the law's (never: `run` starts
                // it) flies the fallback's hover thrust and no torque.
                match (&config.law, &mut self.law) {
                    (ControlLaw::Fuzzy(gains), LawState::Fuzzy(fuzzy)) => {
                        let torque = fuzzy.torque(gains, &r, &state.angular_velocity);
                        let thrust =
                            commanded_thrust.unwrap_or_else(|| fuzzy.thrust(&config.vehicle, &r));
                        (
                            thrust,
                            within_output_limits(config, &torque),
                            commanded_thrust
                                .map_or(fuzzy.target.limited, |_| self.thrust_setpoint.limited),
                            false,
                        )
                    }
                    (ControlLaw::EulerPid(gains), LawState::EulerPid(pid)) => {
                        let torque = pid.torque(
                            gains,
                            &r,
                            &state.angular_velocity,
                            &self.unallocated_torque,
                            config.period,
                        );
                        let thrust =
                            commanded_thrust.unwrap_or_else(|| pid.thrust(&config.vehicle, &r));
                        (
                            thrust,
                            within_output_limits(config, &torque),
                            commanded_thrust
                                .map_or(pid.target.limited, |_| self.thrust_setpoint.limited),
                            false,
                        )
                    }
                    (ControlLaw::Fuzzy(_) | ControlLaw::EulerPid(_), _) => {
                        (hover, [0.0; 3], false, true)
                    }
                    (law, _) => {
                        // Thrust along the axis the body actually has (no more than asked for).
                        let along = dot(&column(&self.thrust_setpoint.attitude, 2), &column(&r, 2));
                        let thrust =
                            (self.thrust_setpoint.thrust * along).max(config.vehicle.min_thrust);
                        let torque = if let ControlLaw::Backstepping(gains) = law {
                            self.backstepping_torque(config, gains, &r, state)
                        } else {
                            if tick.is_multiple_of(config.attitude_divider.max(1)) {
                                self.rate_setpoint = rate_setpoint(
                                    config.attitude_law,
                                    &config.attitude,
                                    &r,
                                    &self.thrust_setpoint.attitude,
                                    &self.thrust_setpoint.angular_velocity,
                                );
                            }
                            self.rate_torque(
                                config,
                                &self.rate_setpoint.clone(),
                                state,
                                &gyroscopic,
                            )
                        };
                        (thrust, torque, self.thrust_setpoint.limited, false)
                    }
                }
            }
            Some(r) if rates_ok => {
                self.rate_observer = DisturbanceObserver::new();
                self.velocity_observer = DisturbanceObserver::new();
                // Hold level at the current heading on hover thrust.
                let [x, y, _] = column(&r, 0);
                let n = sqrt(x * x + y * y);
                let (c, s) = if n > 1.0e-3 {
                    (x / n, y / n)
                } else {
                    (1.0, 0.0)
                };
                let level = attitude_from_thrust(&[0.0, 0.0, -1.0], c, s);
                let setpoint =
                    rate_setpoint(config.attitude_law, &config.attitude, &r, &level, &[0.0; 3]);
                let torque = self.rate_torque(config, &setpoint, state, &gyroscopic(config, state));
                (hover, torque, false, true)
            }
            _ => (hover, [0.0; 3], false, true),
        };

        let [tx, ty, tz] = torque;
        let wrench = lqr_wrench.map_or([0.0, 0.0, -thrust, tx, ty, tz], |(w, _)| w);
        let previous = if self.has_previous {
            Some(&self.previous_speed)
        } else {
            None
        };
        let b = bounds(
            &config.omega_min,
            &config.omega_max,
            previous,
            &config.max_step,
            self.failed_mask,
        );
        let allocation = allocate(&config.allocator, &wrench, &b, &mut self.warm);
        let mut rotor_speed = allocation.rotor_speed;
        for (w, lo) in rotor_speed.iter_mut().zip(&b.lo) {
            if !w.is_finite() {
                *w = sqrt(*lo);
            }
        }
        self.previous_speed = rotor_speed;
        self.has_previous = true;
        if let (ControlLaw::Lqr(gains), Some((_, feedforward)), LawState::Lqr(lag)) =
            (&config.law, lqr_wrench, &mut self.law)
        {
            // The lag model runs on what the allocator actually asked of the rotors.
            let mut achieved = allocation.achieved;
            for (a, f) in achieved.iter_mut().zip(&feedforward) {
                *a -= f;
            }
            lag.advance(gains, &achieved);
        }
        self.produced = if all_finite(&allocation.achieved) {
            allocation.achieved
        } else {
            [0.0; WRENCH]
        };
        let [_, _, _, ux, uy, uz] = allocation.unallocated;
        self.unallocated_torque = [ux, uy, uz];
        let saturated = allocation
            .active
            .state
            .iter()
            .any(|s| matches!(s, BoundState::Lower | BoundState::Upper));
        CascadeOutput {
            throttle: config.motor.throttle(&rotor_speed, self.failed_mask),
            rotor_speed,
            u: allocation.u,
            wrench,
            status: ControlStatus {
                allocation: allocation.status,
                iterations: allocation.iterations,
                saturated,
                unallocated: allocation.unallocated,
                limited,
                input_fault: fault,
            },
        }
    }

    /// The law's position loop on `setpoint`, every `position_divider` base periods, at
    /// measured attitude `r`; `reference_drag` is the modelled drag of the reference velocity
    /// (m/s^2, world).
    fn position_loop(
        &mut self,
        config: &CascadeConfig<N>,
        r: &Mat3,
        state: &VehicleState,
        setpoint: &PositionSetpoint,
        reference_drag: &Vec3,
    ) {
        // What the thrust must make up beyond the motion asked for: the observed
        // disturbance, and the modelled drag of the reference velocity.
        let known = add(
            &self
                .velocity_observer
                .feedforward(&config.velocity_observer),
            reference_drag,
        );
        let dt = config.period * config.position_divider.max(1) as f32;
        match (&config.law, &mut self.law) {
            (ControlLaw::Backstepping(gains), LawState::Backstepping(law)) => {
                self.thrust_setpoint = law.position(
                    gains,
                    &config.position,
                    &config.vehicle,
                    &state.position,
                    &state.velocity,
                    setpoint,
                    &known,
                    dt,
                );
            }
            (ControlLaw::EulerPid(gains), LawState::EulerPid(law)) => law.position(
                gains,
                &config.position,
                &config.vehicle,
                r,
                &state.position,
                &state.velocity,
                setpoint,
                dt,
            ),
            (ControlLaw::Fuzzy(gains), LawState::Fuzzy(law)) => law.position(
                gains,
                &config.position,
                &config.vehicle,
                r,
                &state.position,
                &state.velocity,
                setpoint,
            ),
            // Not the law's state: never (`run` starts it); the law's loop waits a period.
            (ControlLaw::Backstepping(_) | ControlLaw::EulerPid(_) | ControlLaw::Fuzzy(_), _) => {}
            (ControlLaw::Cascade | ControlLaw::Lqr(_), _) => {
                self.thrust_setpoint = self.position.step_compensated(
                    &config.position,
                    &config.vehicle,
                    &state.position,
                    &state.velocity,
                    setpoint,
                    &known,
                    dt,
                );
            }
        }
    }

    /// Takes an attitude command in place of the position loop's output, for every law: the
    /// desired attitude at rest and the thrust within the limits (N, returned).
    fn hold_attitude(&mut self, config: &CascadeConfig<N>, setpoint: &AttitudeSetpoint) -> f32 {
        let v = &config.vehicle;
        let thrust = crate::math::clamp(
            setpoint.thrust,
            v.min_thrust,
            v.max_thrust.max(v.min_thrust),
        );
        self.thrust_setpoint = ThrustSetpoint {
            attitude: super::rotation::from_euler(&setpoint.angles),
            angular_velocity: [0.0; 3],
            thrust,
            limited: thrust != setpoint.thrust,
        };
        match &mut self.law {
            LawState::EulerPid(law) => law.target.angles = setpoint.angles,
            LawState::Fuzzy(law) => law.target.angles = setpoint.angles,
            // The cascade's loops fly the attitude command, not the LQR: its lag model would
            // be stale on the way back to `step`, so it starts again from trim.
            LawState::Lqr(lag) => *lag = NO_LQR_STATE,
            LawState::Cascade | LawState::Backstepping(_) => {}
        }
        thrust
    }

    /// [`Cascade::step`] for firmware that measures rotor speed (rad/s): when the configuration
    /// has a speed loop, the throttles come from it (PI on the speed error around the ESC map)
    /// instead of the open-loop map.
    pub fn step_with_rotor_speeds(
        &mut self,
        config: &CascadeConfig<N>,
        state: &VehicleState,
        setpoint: &PositionSetpoint,
        rotor_speed: &[f32; N],
    ) -> CascadeOutput<N> {
        let mut out = self.step(config, state, setpoint);
        if let Some(gains) = &config.speed_loop {
            out.throttle = self.speed.step(
                &config.motor,
                gains,
                &out.rotor_speed,
                rotor_speed,
                self.failed_mask,
                config.period,
            );
        }
        out
    }

    /// Seed 004's attitude law at attitude `r`: every base period (the differentiator needs a
    /// steady step), the observed angular-acceleration disturbance cancelled inside it, the
    /// torque held within the rate loop's output limits.
    fn backstepping_torque(
        &mut self,
        config: &CascadeConfig<N>,
        gains: &BacksteppingGains,
        r: &Mat3,
        state: &VehicleState,
    ) -> Vec3 {
        let disturbance = self.rate_observer.feedforward(&config.rate_observer);
        let LawState::Backstepping(law) = &mut self.law else {
            return [0.0; 3];
        };
        let torque = law.torque(
            gains,
            &config.attitude.max_rate,
            &config.inertia,
            r,
            &state.angular_velocity,
            &self.thrust_setpoint.attitude,
            &self.thrust_setpoint.angular_velocity,
            &disturbance,
            config.period,
        );
        within_output_limits(config, &torque)
    }

    /// Rate loop plus the gyroscopic feedforward `gyroscopic` (`w x J w`, N m).
    fn rate_torque(
        &mut self,
        config: &CascadeConfig<N>,
        setpoint: &Vec3,
        state: &VehicleState,
        gyroscopic: &Vec3,
    ) -> Vec3 {
        let w = state.angular_velocity;
        let out = self.rate.step(
            &config.rate,
            setpoint,
            &w,
            &self.unallocated_torque,
            config.period,
        );
        if out.input_fault {
            return [0.0; 3];
        }
        // The observed angular-acceleration disturbance, cancelled by the torque J d.
        let cancel = mul_vec(
            &config.inertia,
            &self.rate_observer.feedforward(&config.rate_observer),
        );
        let torque = sub(&out.torque, &cancel);
        add(&torque, gyroscopic)
    }
}

/// `torque` (N m) within the rate loop's output limits per axis; zero if not finite.
fn within_output_limits<const N: usize>(config: &CascadeConfig<N>, torque: &Vec3) -> Vec3 {
    let out = super::attitude::limit(torque, &config.rate.output_limit);
    if all_finite(&out) { out } else { [0.0; 3] }
}

/// `w x J w` at the measured rates, N m: once per period, for the rate observer's model and the
/// rate loop's feedforward alike.
fn gyroscopic<const N: usize>(config: &CascadeConfig<N>, state: &VehicleState) -> Vec3 {
    let w = state.angular_velocity;
    cross(&w, &mul_vec(&config.inertia, &w))
}
