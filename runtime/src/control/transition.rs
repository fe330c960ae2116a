//! Setpoint transitions: a position setpoint that jumps is approached along a minimum-jerk path.
//!
//! A step in the position setpoint hands the loops the whole jump as an error at once: the
//! velocity integral winds up while the tilt and acceleration limits hold the response back,
//! and a frame whose motors are slow settles late or overshoots. PX4 shapes its setpoints
//! with a jerk-limited trajectory for the same reason. Here a jump (the setpoint moving
//! further in one period than its own velocity feedforward explains, by more than
//! [`TransitionGains::min_jump`]) becomes an offset that starts at minus the jump and returns
//! to zero along a quintic (rest to rest from a standing start, position, velocity and
//! acceleration continuous), whose position, velocity, acceleration and jerk are added to the
//! setpoint. The loops then follow a path they can fly, with its feedforward.
//!
//! A setpoint that moves with its own feedforward (a trajectory) is never shaped: the period's
//! motion is predicted from the previous and the present velocity setpoint (trapezoidal), and
//! what is left is far below `min_jump`. A trajectory streamed slower than the loop holds each
//! point until the next; a held position is no jump, and its motion over the hold (up to
//! a quarter of a second) is predicted from its velocity when it changes. A setpoint that
//! moves without its velocity feedforward is shaped at every step of it, and so follows about
//! half a transition's duration behind (the offsets of the steps within one duration add up
//! to half the distance covered in it). A jump during a transition plans a new quintic from
//! the offset's present position, velocity and acceleration, so the path stays continuous.
//! The first setpoint after [`SetpointTransition::new`] (or [`SetpointTransition::forget`])
//! is taken as it is: there is nothing to have jumped from.
//!
//! ```
//! use rotorgen_runtime::control::position::PositionSetpoint;
//! use rotorgen_runtime::control::transition::*;
//! let gains = TransitionGains { min_duration: 2.0, min_jump: 0.01, max_speed: 5.0, max_accel: 4.0 };
//! let mut t = SetpointTransition::new();
//! let hold = PositionSetpoint::default();
//! assert_eq!(t.shape(&gains, &hold, 0.01), hold);
//! let step = PositionSetpoint { position: [1.0, 0.0, 0.0], ..hold };
//! let first = t.shape(&gains, &step, 0.01);
//! assert!(first.position[0].abs() < 1e-6); // the path starts where the setpoint was
//! for _ in 0..250 {
//!     t.shape(&gains, &step, 0.01);
//! }
//! assert_eq!(t.shape(&gains, &step, 0.01), step); // and ends on the setpoint
//! ```

use super::position::PositionSetpoint;
use super::rotation::{Vec3, add, dot, norm};
use crate::math::sqrt;

/// How jumps in the position setpoint are shaped ([`TransitionGains::OFF`] for not at all).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransitionGains {
    /// Shortest transition, s: the time the loops need to follow a quintic to the 2 % their
    /// step is judged at. 0 (or not finite) turns transitions off.
    pub min_duration: f32,
    /// Jumps no longer than this pass straight to the loops, m.
    pub min_jump: f32,
    /// Peak speed a transition may plan, m/s: longer jumps take longer.
    pub max_speed: f32,
    /// Peak acceleration a transition may plan, m/s^2: longer jumps take longer.
    pub max_accel: f32,
}

impl TransitionGains {
    /// No transitions: every setpoint goes to the loops as it is.
    pub const OFF: Self = Self {
        min_duration: 0.0,
        min_jump: 0.0,
        max_speed: 0.0,
        max_accel: 0.0,
    };

    fn enabled(&self) -> bool {
        self.min_duration.is_finite() && self.min_duration > 0.0
    }

    /// How long a transition over `distance` (m) takes, s: the shortest duration, or longer
    /// when the quintic's peak speed (`15/8 d / T`) or acceleration (`10/sqrt(3) d / T^2`)
    /// would pass the planned limits.
    pub fn duration(&self, distance: f32) -> f32 {
        let mut t = self.min_duration;
        if self.max_speed.is_finite() && self.max_speed > 0.0 {
            t = t.max(PEAK_SPEED * distance / self.max_speed);
        }
        if self.max_accel.is_finite() && self.max_accel > 0.0 {
            t = t.max(sqrt(PEAK_ACCEL * distance / self.max_accel));
        }
        t
    }
}

/// Peak speed of a rest-to-rest quintic over distance `d` in time `T`, over `d / T`.
const PEAK_SPEED: f32 = 1.875;

/// Peak acceleration of a rest-to-rest quintic over distance `d` in time `T`, over `d / T^2`.
const PEAK_ACCEL: f32 = 5.773_503;

/// Longest hold of the position setpoint whose motion is predicted from its velocity, s: a
/// stream of four points a second or more is followed through its holds; a point held longer
/// is a point held (its velocity beyond this is not taken for motion).
const HOLD_HORIZON_S: f32 = 0.25;

/// Largest offset a transition takes on, m: a jump beyond it (or one that is not finite) is
/// passed to the loops as it is, whose own limits bound what it does.
const MAX_OFFSET: f32 = 1.0e4;

/// The offset's position (m), velocity (m/s), acceleration (m/s^2) and jerk (m/s^3), world NED.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Offset {
    position: Vec3,
    velocity: Vec3,
    acceleration: Vec3,
    jerk: Vec3,
}

/// A transition's state: the previous setpoint and the quintic in flight.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SetpointTransition {
    previous_position: Vec3,
    previous_velocity: Vec3,
    has_previous: bool,
    /// How long the position setpoint has been held at `previous_position`, s, at most
    /// [`HOLD_HORIZON_S`].
    held: f32,
    /// The offset per axis, `sum c_i tau^i` (m) with `tau` the elapsed share of the duration.
    coefficients: [[f32; 6]; 3],
    /// Time since the quintic started, s.
    elapsed: f32,
    /// The quintic's duration, s; 0 when none is in flight.
    duration: f32,
}

impl SetpointTransition {
    /// No history and no transition in flight.
    pub const fn new() -> Self {
        Self {
            previous_position: [0.0; 3],
            previous_velocity: [0.0; 3],
            has_previous: false,
            held: 0.0,
            coefficients: [[0.0; 6]; 3],
            elapsed: 0.0,
            duration: 0.0,
        }
    }

    /// Drops the history and any transition in flight: the next setpoint is taken as it is.
    pub fn forget(&mut self) {
        // Only when there is something to drop: an attitude command calls this every period.
        if self.has_previous || self.active() {
            *self = Self::new();
        }
    }

    /// Whether a transition is in flight.
    pub fn active(&self) -> bool {
        self.duration > 0.0
    }

    /// The setpoint the loops are to follow this period (`period` s since the last call), for
    /// the caller's finite `setpoint`: the same, plus the offset of the transition in flight.
    pub fn shape(
        &mut self,
        gains: &TransitionGains,
        setpoint: &PositionSetpoint,
        period: f32,
    ) -> PositionSetpoint {
        self.shaped(gains, setpoint, period).unwrap_or(*setpoint)
    }

    /// [`SetpointTransition::shape`], `None` when the setpoint goes to the loops as it is
    /// (nearly every period: no jump and no transition in flight), so that the cascade copies
    /// nothing then.
    pub(crate) fn shaped(
        &mut self,
        gains: &TransitionGains,
        setpoint: &PositionSetpoint,
        period: f32,
    ) -> Option<PositionSetpoint> {
        if !(gains.enabled() && period.is_finite() && period > 0.0) {
            self.forget();
            return None;
        }
        // A position held from the last period is no jump, whatever its velocity says: a
        // trajectory streamed slower than this loop (PX4's at 50 to 100 Hz) holds each point,
        // with its feedforward, until the next. Its motion over the hold is predicted when the
        // position changes.
        let jump = if self.has_previous && setpoint.position == self.previous_position {
            self.held = (self.held + period).min(HOLD_HORIZON_S);
            None
        } else {
            let jump = self.jump(gains, setpoint, period);
            self.previous_position = setpoint.position;
            self.previous_velocity = setpoint.velocity;
            self.has_previous = true;
            self.held = 0.0;
            jump
        };
        if jump.is_none() && !self.active() {
            return None;
        }
        self.elapsed += period;
        Some(self.with_jump(gains, setpoint, jump))
    }

    /// The setpoint's jump since it last changed beyond what its velocity feedforward explains
    /// (m, world NED: the previous velocity over the hold, then the two velocities' mean over
    /// this period), when it is longer than `min_jump`; forgets the history on a jump that is
    /// not finite or longer than [`MAX_OFFSET`].
    fn jump(
        &mut self,
        gains: &TransitionGains,
        setpoint: &PositionSetpoint,
        period: f32,
    ) -> Option<Vec3> {
        if !self.has_previous {
            return None;
        }
        let mut jump = [0.0; 3];
        for ((((j, p), v), p0), v0) in jump
            .iter_mut()
            .zip(&setpoint.position)
            .zip(&setpoint.velocity)
            .zip(&self.previous_position)
            .zip(&self.previous_velocity)
        {
            *j = p - (p0 + v0 * self.held + 0.5 * period * (v0 + v));
        }
        // Squared, so that the period without a jump (nearly every one) takes no root.
        let size2 = dot(&jump, &jump);
        let threshold = gains.min_jump.max(0.0);
        if !size2.is_finite() || size2 > MAX_OFFSET * MAX_OFFSET {
            // A NaN or an overflow is no jump to shape.
            self.forget();
            None
        } else {
            (size2 > threshold * threshold).then_some(jump)
        }
    }

    /// The shaped setpoint with the transition in flight (already advanced by this period),
    /// after planning a new one for `jump` if there is one.
    #[inline(never)]
    fn with_jump(
        &mut self,
        gains: &TransitionGains,
        setpoint: &PositionSetpoint,
        jump: Option<Vec3>,
    ) -> PositionSetpoint {
        let mut offset = self.offset();
        if let Some(jump) = jump {
            for (o, j) in offset.position.iter_mut().zip(&jump) {
                *o -= j;
            }
            if norm(&offset.position) <= MAX_OFFSET {
                self.plan(gains, &offset);
                offset = self.offset();
            } else {
                self.duration = 0.0;
                offset = Offset::default();
            }
        }
        let mut shaped = *setpoint;
        shaped.position = add(&shaped.position, &offset.position);
        shaped.velocity = add(&shaped.velocity, &offset.velocity);
        shaped.acceleration = add(&shaped.acceleration, &offset.acceleration);
        shaped.jerk = add(&shaped.jerk, &offset.jerk);
        shaped
    }

    /// A quintic from `from`'s position, velocity and acceleration to rest at zero.
    fn plan(&mut self, gains: &TransitionGains, from: &Offset) {
        let t = gains.duration(norm(&from.position));
        for (((c, x), v), a) in self
            .coefficients
            .iter_mut()
            .zip(&from.position)
            .zip(&from.velocity)
            .zip(&from.acceleration)
        {
            *c = to_rest(*x, v * t, 0.5 * a * t * t);
        }
        self.elapsed = 0.0;
        self.duration = t;
    }

    /// The offset now; zero once the quintic has run its course (which ends it).
    fn offset(&mut self) -> Offset {
        if !self.active() {
            return Offset::default();
        }
        if self.elapsed >= self.duration || !self.elapsed.is_finite() {
            self.duration = 0.0;
            self.elapsed = 0.0;
            return Offset::default();
        }
        let inv = 1.0 / self.duration;
        let tau = self.elapsed * inv;
        let mut out = Offset::default();
        for ((((c, p), v), a), j) in self
            .coefficients
            .iter()
            .zip(&mut out.position)
            .zip(&mut out.velocity)
            .zip(&mut out.acceleration)
            .zip(&mut out.jerk)
        {
            let [c0, c1, c2, c3, c4, c5] = *c;
            *p = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))));
            let dp = c1 + tau * (2.0 * c2 + tau * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5)));
            let ddp = 2.0 * c2 + tau * (6.0 * c3 + tau * (12.0 * c4 + tau * 20.0 * c5));
            let dddp = 6.0 * c3 + tau * (24.0 * c4 + tau * 60.0 * c5);
            *v = dp * inv;
            *a = ddp * inv * inv;
            *j = dddp * inv * inv * inv;
        }
        out
    }
}

/// The quintic in `tau` (0 to 1) that starts at `c0`, with derivatives `c1` and `2 c2` (per
/// unit `tau`), and ends at rest at zero: its six coefficients, constant term first.
fn to_rest(c0: f32, c1: f32, c2: f32) -> [f32; 6] {
    // Zero position, velocity and acceleration at tau = 1.
    let a = c0 + c1 + c2;
    let b = c1 + 2.0 * c2;
    let c = 2.0 * c2;
    [
        c0,
        c1,
        c2,
        -(10.0 * a - 4.0 * b + 0.5 * c),
        15.0 * a - 7.0 * b + c,
        -(6.0 * a - 3.0 * b + 0.5 * c),
    ]
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    const GAINS: TransitionGains = TransitionGains {
        min_duration: 2.0,
        min_jump: 0.01,
        max_speed: 5.0,
        max_accel: 4.0,
    };

    fn at(position: Vec3) -> PositionSetpoint {
        PositionSetpoint {
            position,
            ..PositionSetpoint::default()
        }
    }

    /// Flies `M` periods of `dt` on `setpoint`, returning every shaped setpoint.
    fn run<const M: usize>(
        t: &mut SetpointTransition,
        setpoint: &PositionSetpoint,
        dt: f32,
    ) -> [PositionSetpoint; M] {
        core::array::from_fn(|_| t.shape(&GAINS, setpoint, dt))
    }

    #[test]
    fn a_step_becomes_a_quintic_that_is_continuous_and_ends_on_the_setpoint() {
        let dt = 0.004;
        let mut t = SetpointTransition::new();
        t.shape(&GAINS, &at([0.0; 3]), dt);
        let target = [1.0, 0.0, -1.0];
        let path: [_; 600] = run(&mut t, &at(target), dt);
        // The path starts where the setpoint was, at rest.
        assert!(norm(&path[0].position) < 1e-6);
        assert!(norm(&path[0].velocity) < 1e-6);
        // Position and velocity change by no more than their derivatives allow each period.
        for w in path.windows(2) {
            for k in 0..3 {
                let dp = w[1].position[k] - w[0].position[k];
                assert!((dp - dt * w[0].velocity[k]).abs() < 1e-4, "{dp}");
                let dv = w[1].velocity[k] - w[0].velocity[k];
                assert!((dv - dt * w[0].acceleration[k]).abs() < 1e-4, "{dv}");
            }
        }
        // Half way, the quintic is half way (its symmetry point), at its peak speed.
        let mid = &path[250];
        assert!((mid.position[0] - 0.5).abs() < 2e-3, "{}", mid.position[0]);
        let peak = 1.875 / 2.0;
        assert!((mid.velocity[0] - peak).abs() < 2e-3, "{}", mid.velocity[0]);
        // After its 2 s it is the setpoint itself, and the transition is over.
        let end = &path[502];
        assert_eq!(*end, at(target));
        assert!(!t.active());
    }

    #[test]
    fn a_trajectory_with_its_feedforward_is_never_shaped() {
        let dt = 0.001;
        let mut t = SetpointTransition::new();
        for i in 0..20_000 {
            let s = i as f32 * dt;
            let (sin, cos) = (0.5 * s).sin_cos();
            let sp = PositionSetpoint {
                position: [0.5 * cos, 0.5 * sin, -(1.0 + 0.1 * s)],
                velocity: [-0.25 * sin, 0.25 * cos, -0.1],
                acceleration: [-0.125 * cos, -0.125 * sin, 0.0],
                ..PositionSetpoint::default()
            };
            assert_eq!(t.shape(&GAINS, &sp, dt), sp, "at {s} s");
        }
    }

    #[test]
    fn a_trajectory_streamed_slower_than_the_loop_is_never_shaped() {
        // 5 m/s north with its feedforward, a new point every 20 ms (50 Hz), the loop at
        // 1 kHz: each point is held for 20 periods, then moves 10 cm at once.
        let dt = 0.001;
        let mut t = SetpointTransition::new();
        for i in 0..5_000 {
            let k = i / 20;
            let s = k as f32 * 0.02;
            let sp = PositionSetpoint {
                position: [5.0 * s + 0.5 * s * s, 0.0, -1.0],
                velocity: [5.0 + s, 0.0, 0.0],
                acceleration: [1.0, 0.0, 0.0],
                ..PositionSetpoint::default()
            };
            assert_eq!(t.shape(&GAINS, &sp, dt), sp, "at call {i}");
        }
        // A long hover, then the same vehicle starting off with its feedforward.
        let mut t = SetpointTransition::new();
        let hold = at([0.0, 0.0, -1.0]);
        for _ in 0..10_000 {
            t.shape(&GAINS, &hold, dt);
        }
        let start = PositionSetpoint {
            position: [0.002, 0.0, -1.0],
            velocity: [2.0, 0.0, 0.0],
            ..hold
        };
        assert_eq!(t.shape(&GAINS, &start, dt), start);
    }

    #[test]
    fn small_jumps_pass_and_longer_ones_take_longer() {
        let mut t = SetpointTransition::new();
        t.shape(&GAINS, &at([0.0; 3]), 0.01);
        let small = at([0.005, 0.0, 0.0]);
        assert_eq!(t.shape(&GAINS, &small, 0.01), small);
        assert!(!t.active());
        // 20 m at 4 m/s^2 peak: sqrt(5.77 * 20 / 4) = 5.4 s, past the 2 s minimum; at 5 m/s
        // peak, 7.5 s.
        assert!((GAINS.duration(20.0) - 7.5).abs() < 1e-5);
        assert!((GAINS.duration(5.0) - (5.773_503_f32 * 5.0 / 4.0).sqrt()).abs() < 1e-5);
        assert_eq!(GAINS.duration(1.0), 2.0);
    }

    #[test]
    fn a_jump_in_flight_continues_from_where_the_path_is() {
        let dt = 0.004;
        let mut t = SetpointTransition::new();
        t.shape(&GAINS, &at([0.0; 3]), dt);
        let first: [_; 200] = run(&mut t, &at([1.0, 0.0, 0.0]), dt);
        let second: [_; 1200] = run(&mut t, &at([-1.0, 0.0, 0.0]), dt);
        let path = || first.iter().chain(second.iter());
        for (a, b) in path().zip(path().skip(1)) {
            let w = [*a, *b];
            let dp = w[1].position[0] - w[0].position[0];
            assert!((dp - dt * w[0].velocity[0]).abs() < 1e-4, "{dp}");
            let dv = w[1].velocity[0] - w[0].velocity[0];
            assert!((dv - dt * w[0].acceleration[0]).abs() < 1e-3, "{dv}");
        }
        assert_eq!(second[1199], at([-1.0, 0.0, 0.0]));
    }

    #[test]
    fn off_or_absurd_input_passes_the_setpoint_through() {
        let mut t = SetpointTransition::new();
        let far = at([3.0e38, 0.0, 0.0]);
        for gains in [TransitionGains::OFF, GAINS] {
            t.shape(&gains, &at([-3.0e38, 0.0, 0.0]), 0.01);
            assert_eq!(t.shape(&gains, &far, 0.01), far);
            assert!(!t.active());
        }
        t.shape(&GAINS, &at([0.0; 3]), 0.01);
        assert_eq!(t.shape(&GAINS, &at([1.0; 3]), f32::NAN), at([1.0; 3]));
    }
}
