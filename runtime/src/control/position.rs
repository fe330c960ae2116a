//! Position loop: position error -> velocity setpoint (P, plus the reference velocity), velocity
//! error -> acceleration (PI, plus the reference acceleration), acceleration -> the force the
//! rotors must make -> desired attitude and collective thrust (seed 004's thrust vector, exact
//! at any tilt), and the reference jerk -> the desired angular velocity fed to the attitude loop.
//!
//! Limits keep thrust first: the vertical force is settled before the horizontal one, which is
//! then scaled into the tilt limit and what is left of the maximum thrust. The velocity integral
//! holds on any axis whose acceleration was limited in the direction it would grow.
//!
//! ```
//! use rotorgen_runtime::control::position::*;
//! let gains = PositionGains {
//!     kp: [1.5; 3], kv: [3.0; 3], ki: [0.8; 3], max_speed: 3.0, max_accel: 5.0,
//!     max_integral: 2.0, tan_max_tilt: 0.7, max_brake: 0.0,
//! };
//! let vehicle = VehicleLimits { mass: 1.5, gravity: 9.81, min_thrust: 1.5, max_thrust: 35.0 };
//! let mut loop_ = PositionController::new();
//! let hold = PositionSetpoint { position: [0.0, 0.0, -1.0], ..PositionSetpoint::default() };
//! let out = loop_.step(&gains, &vehicle, &[0.0, 0.0, -1.0], &[0.0; 3], &hold, 0.001);
//! assert!((out.thrust - 1.5 * 9.81).abs() < 1e-3); // hover
//! ```

use super::attitude::{attitude_from_thrust, desired_angular_velocity};
use super::planned_stop::rates;
use super::rotation::{Mat3, Vec3, add, dot, norm, scale, sub};
use crate::math::{sin_cos, sqrt};

/// Gains and limits of the position and velocity loops (world NED axes x, y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionGains {
    /// Velocity setpoint per metre of position error, 1/s.
    pub kp: [f32; 3],
    /// Acceleration per m/s of velocity error, 1/s.
    pub kv: [f32; 3],
    /// Acceleration per metre of integrated velocity error, 1/s^2.
    pub ki: [f32; 3],
    /// Largest speed setpoint, horizontal (norm) and vertical, m/s.
    pub max_speed: f32,
    /// Largest commanded acceleration, horizontal (norm) and vertical, m/s^2.
    pub max_accel: f32,
    /// Bound on each axis's integral term, m/s^2.
    pub max_integral: f32,
    /// Tangent of the largest tilt the loop asks for.
    pub tan_max_tilt: f32,
    /// Deceleration the position loop plans its stops with, m/s^2 (a share of
    /// [`PositionGains::max_accel`]): beyond the error `max_brake / kp^2` on an axis the
    /// velocity setpoint grows as the square root of the error
    /// ([`super::planned_stop`]), so that a large step asks for no more speed than
    /// the vehicle can shed by the setpoint; a proportional loop asks for `kp` times the
    /// error, reaches speeds it cannot stop from in time, and overshoots. Proportional near
    /// zero, where the linear analysis looks. 0 (or not finite) for the proportional loop.
    pub max_brake: f32,
}

/// The vehicle figures the thrust computation needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleLimits {
    /// Mass, kg.
    pub mass: f32,
    /// Gravity, m/s^2.
    pub gravity: f32,
    /// Smallest collective thrust asked for (keeps attitude authority), N.
    pub min_thrust: f32,
    /// Largest collective thrust asked for, N.
    pub max_thrust: f32,
}

/// The reference at one instant (world NED).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionSetpoint {
    /// Position, m.
    pub position: Vec3,
    /// Velocity, m/s.
    pub velocity: Vec3,
    /// Acceleration, m/s^2.
    pub acceleration: Vec3,
    /// Jerk, m/s^3.
    pub jerk: Vec3,
    /// Heading, rad.
    pub yaw: f32,
    /// Heading rate, rad/s.
    pub yaw_rate: f32,
}

/// What the position loop asks of the attitude loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrustSetpoint {
    /// Desired attitude, body to world.
    pub attitude: Mat3,
    /// Desired angular velocity, desired body frame, rad/s.
    pub angular_velocity: Vec3,
    /// Collective thrust along the desired thrust axis, N.
    pub thrust: f32,
    /// Some speed, acceleration, tilt or thrust limit was active.
    pub limited: bool,
}

/// Jerk feedforward for setpoints that carry none: the difference of successive acceleration
/// setpoints over the period, each component clipped to `10 max_accel` per second so that a
/// jump in the acceleration setpoint only nudges the attitude for one period. Non-finite input
/// gives zero and forgets the history.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JerkEstimate {
    previous: Vec3,
    valid: bool,
}

impl JerkEstimate {
    /// No history: the first estimate is zero.
    pub const fn new() -> Self {
        Self {
            previous: [0.0; 3],
            valid: false,
        }
    }

    /// The jerk estimate (m/s^3) for this period's acceleration setpoint (m/s^2).
    pub fn update(&mut self, acceleration: &Vec3, period: f32, max_accel: f32) -> Vec3 {
        let finite = acceleration.iter().all(|a| a.is_finite());
        let usable = finite && period.is_finite() && period > 0.0 && max_accel.is_finite();
        let jerk = if usable && self.valid {
            let limit = 10.0 * max_accel.abs();
            let mut j = [0.0; 3];
            for ((jk, a), p) in j.iter_mut().zip(acceleration).zip(&self.previous) {
                *jk = crate::math::clamp((a - p) / period, -limit, limit);
            }
            j
        } else {
            [0.0; 3]
        };
        self.valid = finite;
        self.previous = if finite { *acceleration } else { [0.0; 3] };
        jerk
    }
}

/// The loop's state: the velocity integral.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionController {
    /// Integral term (already multiplied by `ki`), m/s^2, world.
    pub integral: Vec3,
}

/// `v` with each component clipped to `[-limit, limit]` (a NaN component becomes `-limit`, as
/// [`crate::math::clamp`] has it; the cascade rejects non-finite inputs before this).
///
/// Every input passes here each period and is almost never out of range, so the in-range test
/// comes first: one absolute value and one comparison per component, where the clamp is two
/// compare-and-selects (about 10 instead of 4 M4 instructions a component). The result is the
/// clamp's, bit for bit, either way.
#[inline]
pub(crate) fn bounded(v: &Vec3, limit: f32) -> Vec3 {
    let [x, y, z] = *v;
    if x.abs() <= limit && y.abs() <= limit && z.abs() <= limit {
        *v
    } else {
        v.map(|x| crate::math::clamp(x, -limit, limit))
    }
}

/// Scales the horizontal part of `v` down to norm `max` if it is longer; says whether it was.
pub(crate) fn clamp_norm_xy(v: &mut Vec3, max: f32) -> bool {
    let [x, y, _] = *v;
    let n2 = x * x + y * y;
    let max = max.max(0.0);
    if n2 > max * max {
        let s = max / sqrt(n2);
        v[0] = x * s;
        v[1] = y * s;
        true
    } else {
        false
    }
}

impl PositionController {
    /// Zero integral.
    pub const fn new() -> Self {
        Self { integral: [0.0; 3] }
    }

    /// One step at measured `position` (m) and `velocity` (m/s), world NED; `dt` in s.
    /// Inputs are expected finite (the cascade checks them).
    pub fn step(
        &mut self,
        gains: &PositionGains,
        vehicle: &VehicleLimits,
        position: &Vec3,
        velocity: &Vec3,
        setpoint: &PositionSetpoint,
        dt: f32,
    ) -> ThrustSetpoint {
        self.step_compensated(gains, vehicle, position, velocity, setpoint, &[0.0; 3], dt)
    }

    /// [`PositionController::step`] with `disturbance` (m/s^2, world NED: the acceleration
    /// something other than the rotors and gravity gives the vehicle, as a disturbance
    /// observer estimates it) subtracted from the acceleration demand before the limits.
    #[allow(clippy::too_many_arguments)]
    pub fn step_compensated(
        &mut self,
        gains: &PositionGains,
        vehicle: &VehicleLimits,
        position: &Vec3,
        velocity: &Vec3,
        setpoint: &PositionSetpoint,
        disturbance: &Vec3,
        dt: f32,
    ) -> ThrustSetpoint {
        let mut limited = false;
        // Inputs far beyond anything physical are clipped first, so no product below can
        // overflow to infinity and poison the integral.
        let e_p = bounded(&sub(&setpoint.position, position), 1.0e4);
        let velocity = &bounded(velocity, 1.0e3);
        // Velocity setpoint.
        let mut v_sp = bounded(&setpoint.velocity, 1.0e3);
        let asked = rates(&e_p, &gains.kp, &[gains.max_brake; 3]);
        for (v, a) in v_sp.iter_mut().zip(asked) {
            *v += a;
        }
        limited |= clamp_norm_xy(&mut v_sp, gains.max_speed);
        let vz_max = gains.max_speed.max(0.0);
        if v_sp[2].abs() > vz_max {
            v_sp[2] = crate::math::clamp(v_sp[2], -vz_max, vz_max);
            limited = true;
        }
        // Acceleration.
        let e_v = sub(&v_sp, velocity);
        let mut accel = bounded(&setpoint.acceleration, 1.0e3);
        for (((a, k), i), e) in accel.iter_mut().zip(&gains.kv).zip(&self.integral).zip(e_v) {
            *a += k * e + i;
        }
        let shaped = shape_force(gains, vehicle, &accel, disturbance);
        limited |= shaped.limited;
        integrate_held(
            &mut self.integral,
            &gains.ki,
            &e_v,
            &shaped,
            gains.max_integral,
            dt,
        );
        thrust_setpoint(vehicle, &shaped.force, setpoint, limited)
    }
}

/// The rotor force an acceleration demand asks for, after the limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ShapedForce {
    /// Force the rotors must make, N, world NED, within the acceleration, thrust and tilt
    /// limits.
    pub force: Vec3,
    /// Acceleration the demand asked for before any limit, m/s^2.
    pub unlimited: Vec3,
    /// Acceleration `force` gives with gravity, m/s^2.
    pub effective: Vec3,
    /// Some limit was active.
    pub limited: bool,
}

/// `accel` (m/s^2, world NED: the motion asked for) limited to `max_accel`, the observed
/// `disturbance` cancelled on top, then made a rotor force: vertical first, the horizontal
/// part scaled into the tilt limit and what is left of the maximum thrust.
pub(crate) fn shape_force(
    gains: &PositionGains,
    vehicle: &VehicleLimits,
    accel: &Vec3,
    disturbance: &Vec3,
) -> ShapedForce {
    let mut accel = *accel;
    // `max_accel` limits the motion asked for; cancelling the observed disturbance comes on
    // top, bounded by the tilt and thrust limits below.
    let motion = accel;
    let horizontal_limited = clamp_norm_xy(&mut accel, gains.max_accel);
    let a_max = gains.max_accel.max(0.0);
    accel[2] = crate::math::clamp(accel[2], -a_max, a_max);
    let motion_limited = motion != accel;
    let disturbance = bounded(disturbance, 1.0e3);
    let unlimited = sub(&motion, &disturbance);
    let accel = sub(&accel, &disturbance);

    // Force the rotors must make: m (a - g e_z), NED. Vertical first.
    let m = vehicle.mass;
    let mut force = scale(&sub(&accel, &[0.0, 0.0, vehicle.gravity]), m);
    let up_max = vehicle.max_thrust.max(vehicle.min_thrust);
    let up = crate::math::clamp(-force[2], vehicle.min_thrust, up_max);
    let vertical_limited = up != -force[2];
    force[2] = -up;
    let xy_max = (up * gains.tan_max_tilt.max(0.0)).min(sqrt(up_max * up_max - up * up));
    let tilt_limited = clamp_norm_xy(&mut force, xy_max);

    let effective = scale(&add(&force, &[0.0, 0.0, m * vehicle.gravity]), 1.0 / m);
    ShapedForce {
        force,
        unlimited,
        effective,
        limited: horizontal_limited || vertical_limited || tilt_limited || motion_limited,
    }
}

/// Advances an integral term (already multiplied by its gain `ki`, m/s^2) by `ki e dt`, held on
/// any axis whose acceleration was limited in the direction the increment would grow it, and
/// bounded to `max_integral`.
pub(crate) fn integrate_held(
    integral: &mut Vec3,
    ki: &Vec3,
    e: &Vec3,
    shaped: &ShapedForce,
    max_integral: f32,
    dt: f32,
) {
    for ((((i, k), e), want), got) in integral
        .iter_mut()
        .zip(ki)
        .zip(e)
        .zip(&shaped.unlimited)
        .zip(&shaped.effective)
    {
        let increment = k * e * dt;
        let clipped = (want - got).abs() > 1.0e-4 * (1.0 + want.abs());
        if !(clipped && (increment > 0.0) == (want > got)) {
            let bound = max_integral.abs();
            *i = crate::math::clamp(*i + increment, -bound, bound);
        }
    }
}

/// The attitude, thrust and angular velocity that make `force` (N, world NED) at the
/// setpoint's heading, the thrust axis turning with the reference jerk unless a limit was
/// active (feedback terms are not differentiated).
pub(crate) fn thrust_setpoint(
    vehicle: &VehicleLimits,
    force: &Vec3,
    setpoint: &PositionSetpoint,
    limited: bool,
) -> ThrustSetpoint {
    let m = vehicle.mass;
    let thrust = norm(force);
    let direction = scale(force, 1.0 / thrust.max(1.0e-6));
    let (sin_yaw, cos_yaw) = sin_cos(setpoint.yaw);
    let attitude = attitude_from_thrust(&direction, cos_yaw, sin_yaw);
    // Thrust axis rate from the reference jerk (feedback terms are not differentiated).
    let b3_rate = if limited {
        [0.0; 3]
    } else {
        let f_rate = scale(&bounded(&setpoint.jerk, 1.0e4), m);
        let along = dot(&f_rate, &direction);
        scale(
            &sub(&f_rate, &scale(&direction, along)),
            -1.0 / thrust.max(1.0e-6),
        )
    };
    ThrustSetpoint {
        angular_velocity: desired_angular_velocity(&attitude, &b3_rate, setpoint.yaw_rate),
        attitude,
        thrust,
        limited,
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::super::rotation::column;
    use super::*;

    const GAINS: PositionGains = PositionGains {
        kp: [1.5; 3],
        kv: [3.0; 3],
        ki: [0.8; 3],
        max_speed: 3.0,
        max_accel: 5.0,
        max_integral: 2.0,
        tan_max_tilt: 0.7,
        max_brake: 0.0,
    };
    const VEHICLE: VehicleLimits = VehicleLimits {
        mass: 1.5,
        gravity: 9.81,
        min_thrust: 1.5,
        max_thrust: 35.0,
    };

    #[test]
    fn north_error_tilts_the_thrust_north_and_keeps_the_height() {
        let mut c = PositionController::new();
        let sp = PositionSetpoint {
            position: [0.1, 0.0, 0.0],
            ..PositionSetpoint::default()
        };
        let out = c.step(&GAINS, &VEHICLE, &[0.0; 3], &[0.0; 3], &sp, 0.001);
        // Accelerate north: thrust axis (-b3) leans north, so the nose pitches down.
        let b3 = column(&out.attitude, 2);
        assert!(b3[0] < 0.0, "{b3:?}");
        let vertical = out.thrust * b3[2];
        assert!((vertical - 1.5 * 9.81).abs() < 1e-3, "{vertical}");
        assert!(!out.limited);
    }

    #[test]
    fn large_errors_respect_the_tilt_limit_and_freeze_the_integral() {
        let mut c = PositionController::new();
        let sp = PositionSetpoint {
            position: [100.0, -50.0, 0.0],
            ..PositionSetpoint::default()
        };
        for _ in 0..100 {
            let out = c.step(&GAINS, &VEHICLE, &[0.0; 3], &[0.0; 3], &sp, 0.01);
            let b3 = column(&out.attitude, 2);
            let tan_tilt = (b3[0] * b3[0] + b3[1] * b3[1]).sqrt() / b3[2];
            assert!(tan_tilt <= 0.7 + 1e-4, "{tan_tilt}");
            assert!(out.limited);
        }
        assert!(
            c.integral.iter().all(|i| i.abs() < 1e-6),
            "{:?}",
            c.integral
        );
    }

    /// The largest north position of a point mass that takes the loop's force at once
    /// (perfect attitude), flown from rest at the origin to a setpoint `distance` north.
    fn peak_of_a_step(gains: &PositionGains, distance: f32) -> f32 {
        let mut c = PositionController::new();
        let sp = PositionSetpoint {
            position: [distance, 0.0, 0.0],
            ..PositionSetpoint::default()
        };
        let (mut p, mut v, dt) = ([0.0f32; 3], [0.0f32; 3], 0.002);
        let mut peak = 0.0f32;
        for _ in 0..5000 {
            let out = c.step(gains, &VEHICLE, &p, &v, &sp, dt);
            let b3 = column(&out.attitude, 2);
            for k in 0..3 {
                let a =
                    -out.thrust * b3[k] / VEHICLE.mass + if k == 2 { VEHICLE.gravity } else { 0.0 };
                v[k] += a * dt;
                p[k] += v[k] * dt;
            }
            peak = peak.max(p[0]);
        }
        peak
    }

    #[test]
    fn a_planned_brake_stops_a_large_step_where_a_proportional_loop_overshoots() {
        // A stiff loop: 4 m/s per metre, so a 2 m step asks for the 3 m/s limit at once, and
        // 5 m/s^2 cannot shed it by the setpoint.
        let stiff = PositionGains {
            kp: [4.0; 3],
            kv: [8.0; 3],
            ki: [0.0; 3],
            ..GAINS
        };
        let planned = PositionGains {
            max_brake: 0.3 * stiff.max_accel,
            ..stiff
        };
        let (plain, braked) = (peak_of_a_step(&stiff, 2.0), peak_of_a_step(&planned, 2.0));
        assert!(plain > 2.0 * 1.02, "proportional peak {plain}");
        assert!(braked < 2.0 * 1.01, "planned peak {braked}");
        // Small errors are inside the knee (1.5 / 16 = 0.09 m): the same loop.
        assert_eq!(peak_of_a_step(&stiff, 0.05), peak_of_a_step(&planned, 0.05));
    }

    #[test]
    fn the_integral_removes_a_constant_force_bias() {
        // Point mass under a constant 2 N east push, flown by the loop.
        let mut c = PositionController::new();
        let sp = PositionSetpoint::default();
        let (mut p, mut v) = ([0.0f32; 3], [0.0f32; 3]);
        for _ in 0..40_000 {
            let out = c.step(&GAINS, &VEHICLE, &p, &v, &sp, 0.001);
            let f = scale(&column(&out.attitude, 2), -out.thrust);
            let a = [f[0] / 1.5, (f[1] + 2.0) / 1.5, f[2] / 1.5 + 9.81];
            for k in 0..3 {
                v[k] += a[k] * 0.001;
                p[k] += v[k] * 0.001;
            }
        }
        assert!(norm(&p) < 1e-3, "{p:?}");
        assert!((c.integral[1] + 2.0 / 1.5).abs() < 1e-2, "{:?}", c.integral);
    }

    #[test]
    fn reference_jerk_becomes_a_desired_roll_rate() {
        let mut c = PositionController::new();
        let sp = PositionSetpoint {
            jerk: [0.0, 1.0, 0.0],
            ..PositionSetpoint::default()
        };
        let out = c.step(&GAINS, &VEHICLE, &[0.0; 3], &[0.0; 3], &sp, 0.001);
        // Accelerating east ever harder: rolling right at jerk / g.
        assert!(
            (out.angular_velocity[0] - 1.0 / 9.81).abs() < 1e-4,
            "{:?}",
            out.angular_velocity
        );
    }

    #[test]
    fn jerk_estimate_differences_the_acceleration_clips_jumps_and_survives_nan() {
        let mut j = JerkEstimate::new();
        assert_eq!(j.update(&[1.0, 0.0, 0.0], 0.01, 8.0), [0.0; 3]);
        let e = j.update(&[1.02, -0.01, 0.0], 0.01, 8.0);
        assert!(
            (e[0] - 2.0).abs() < 1e-3 && (e[1] + 1.0).abs() < 1e-3,
            "{e:?}"
        );
        // A jump of 5 m/s^2 in one period is clipped to 10 max_accel per second.
        assert_eq!(j.update(&[6.02, -0.01, 0.0], 0.01, 8.0)[0], 80.0);
        assert_eq!(j.update(&[f32::NAN, 0.0, 0.0], 0.01, 8.0), [0.0; 3]);
        assert_eq!(j.update(&[1.0, 0.0, 0.0], 0.01, 8.0), [0.0; 3]);
    }
}
