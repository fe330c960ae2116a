//! The firmware-facing controller every generated crate exposes, written once: the crate
//! supplies its constants through [`Airframe`] and aliases [`Controller`] for itself.

use core::marker::PhantomData;

use super::cascade::{AttitudeSetpoint, Cascade, CascadeConfig, CascadeOutput, VehicleState};
use super::position::{JerkEstimate, PositionSetpoint};
use crate::allocation::{ActiveSet, Allocation, allocate, bounds};

/// An airframe's constants, provided by its generated crate.
pub trait Airframe<const N: usize> {
    /// Everything the cascade needs, as a `'static` constant (in flash).
    const CONFIG: &'static CascadeConfig<N>;
}

/// What the vehicle should do, world NED.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoint {
    /// Position, m.
    pub position: [f32; 3],
    /// Velocity feedforward, m/s.
    pub velocity: [f32; 3],
    /// Acceleration feedforward, m/s^2.
    pub acceleration: [f32; 3],
    /// Heading, rad (0 = north, positive clockwise seen from above).
    pub yaw: f32,
    /// Heading rate feedforward, rad/s.
    pub yaw_rate: f32,
}

impl Setpoint {
    fn with_jerk(&self, jerk: &[f32; 3]) -> PositionSetpoint {
        PositionSetpoint {
            position: self.position,
            velocity: self.velocity,
            acceleration: self.acceleration,
            jerk: *jerk,
            yaw: self.yaw,
            yaw_rate: self.yaw_rate,
        }
    }
}

/// The whole flight controller of airframe `A`: position, attitude and rate loops,
/// constrained allocation and the motor map. Fixed size, no heap; every call is bounded.
pub struct Controller<A, const N: usize> {
    cascade: Cascade<N>,
    jerk: JerkEstimate,
    airframe: PhantomData<A>,
}

// By hand: derives would ask the same of the marker type `A`.
impl<A, const N: usize> Clone for Controller<A, N> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<A, const N: usize> Copy for Controller<A, N> {}

impl<A, const N: usize> core::fmt::Debug for Controller<A, N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Controller")
            .field("cascade", &self.cascade)
            .field("jerk", &self.jerk)
            .finish()
    }
}

impl<A, const N: usize> PartialEq for Controller<A, N> {
    fn eq(&self, other: &Self) -> bool {
        self.cascade == other.cascade && self.jerk == other.jerk
    }
}

impl<A: Airframe<N>, const N: usize> Default for Controller<A, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<A: Airframe<N>, const N: usize> Controller<A, N> {
    /// Integrators empty, no rotor failed, no previous command.
    pub const fn new() -> Self {
        Self {
            cascade: Cascade::new(),
            jerk: JerkEstimate::new(),
            airframe: PhantomData,
        }
    }

    /// Empties the integrators and forgets the previous command (keeps the failure mask).
    pub fn reset(&mut self) {
        self.cascade.reset();
        self.jerk = JerkEstimate::new();
    }

    /// Rotors to treat as stopped from the next step: bit `i` = rotor `i + 1`. Any set is
    /// handled by the same code; bits beyond the rotor count are ignored.
    pub fn set_failed_rotors(&mut self, mask: u32) {
        self.cascade.set_failed_rotors(mask);
    }

    /// The failure mask in force.
    pub fn failed_rotors(&self) -> u32 {
        self.cascade.failed_rotors()
    }

    fn estimate_jerk(&mut self, setpoint: &Setpoint) -> [f32; 3] {
        let config = A::CONFIG;
        self.jerk.update(
            &setpoint.acceleration,
            config.period,
            config.position.max_accel,
        )
    }

    /// One control period: call every base period (`CONTROL_PERIOD_S`). The jerk feedforward
    /// is estimated from successive acceleration setpoints ([`JerkEstimate`]).
    pub fn step(&mut self, state: &VehicleState, setpoint: &Setpoint) -> CascadeOutput<N> {
        let jerk = self.estimate_jerk(setpoint);
        self.cascade
            .step(A::CONFIG, state, &setpoint.with_jerk(&jerk))
    }

    /// [`Controller::step`] with the jerk feedforward given (m/s^3, world NED), for firmware
    /// whose trajectory generator provides it.
    pub fn step_with_jerk(
        &mut self,
        state: &VehicleState,
        setpoint: &Setpoint,
        jerk: &[f32; 3],
    ) -> CascadeOutput<N> {
        // Kept current so that switching back to `step` estimates from the right history.
        let _ = self.estimate_jerk(setpoint);
        self.cascade
            .step(A::CONFIG, state, &setpoint.with_jerk(jerk))
    }

    /// One control period holding an attitude and a collective thrust instead of a position
    /// (stabilised flight, or an attitude experiment): the law's attitude loops without the
    /// position loop, reading only the state's attitude and body rates (position and velocity
    /// may be unknown). Switching back to [`Controller::step`] resumes the position loop from
    /// the state it had.
    pub fn step_attitude(
        &mut self,
        state: &VehicleState,
        setpoint: &AttitudeSetpoint,
    ) -> CascadeOutput<N> {
        self.cascade.step_attitude(A::CONFIG, state, setpoint)
    }

    /// [`Controller::step`] for firmware that measures rotor speeds (rad/s): when the spec
    /// asks for `rotor_speed_feedback`, the throttles come from a speed PI around the motor
    /// map.
    pub fn step_with_rotor_speeds(
        &mut self,
        state: &VehicleState,
        setpoint: &Setpoint,
        rotor_speed: &[f32; N],
    ) -> CascadeOutput<N> {
        let jerk = self.estimate_jerk(setpoint);
        self.cascade.step_with_rotor_speeds(
            A::CONFIG,
            state,
            &setpoint.with_jerk(&jerk),
            rotor_speed,
        )
    }
}

/// The allocator alone: `wrench` (Fx, Fy, Fz in N, Mx, My, Mz in N m, body FRD) within the
/// speed limits of `config` with the rotors in `failed_mask` stopped, warm-started from (and
/// updating) `warm`, with no rate limit. The bounds are formed by the same code as the
/// cascade's ([`bounds`]), so the two allocate the same demand identically.
pub fn allocate_within<const N: usize>(
    config: &CascadeConfig<N>,
    wrench: &[f32; 6],
    failed_mask: u32,
    warm: &mut ActiveSet<N>,
) -> Allocation<N> {
    let b = bounds(
        &config.omega_min,
        &config.omega_max,
        None,
        &config.max_step,
        failed_mask,
    );
    allocate(&config.allocator, wrench, &b, warm)
}
