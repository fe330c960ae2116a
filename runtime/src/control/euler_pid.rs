//! Seed 001's controller (`synthesis = "euler_pid"`): one PID per axis on the Euler-Lagrange
//! model, inputs `U1` (collective thrust) and `U2..U4` (roll, pitch and yaw torques), which the
//! allocator turns into rotor speeds for any airframe (the seed inverts them for its quadrotor).
//!
//! - Position, per world axis (NED), `e = p_c - p`: `a = p_c'' + K_p e + K_d e' + K_i int(e' +
//!   w e)`, the horizontal part limited to `max_accel` (norm) and the integral held while it is.
//!   The integral of `e'` is the displacement since the start, which keeps the PID's full
//!   proportional action `K_p + K_i` on a disturbance but gives a reference step none of the
//!   `K_i` share at once (a plain `K_i' int(e)` with `K_p + K_i` on `e` is the same loop with a
//!   setpoint kick: 48 % overshoot on quad_x's 1 m step against 1.5 %).
//! - Altitude through the seed's inversion: `U1 = m (g - a_z) / (cos(roll) cos(pitch))` at the
//!   measured angles (NED: `a_z` positive down), within the thrust limits.
//! - Horizontal acceleration to desired angles at the measured heading `psi`: with `a_f = cos(psi)
//!   a_N + sin(psi) a_E` and `a_r = -sin(psi) a_N + cos(psi) a_E`, `pitch_d = atan(-a_f / g)` and
//!   `roll_d = atan(a_r cos(pitch_d) / g)` (the seed's small-angle `-a_f / g`, `a_r / g` made
//!   exact for the thrust that holds the height), each within the tilt limit.
//! - Attitude, per Z-Y-X Euler angle: `U_k = K_p e_k + K_i int(e_k) - K_d w_k`, the derivative
//!   on the gyro's body rate (the seed's sensor loop), the yaw error wrapped to `[-pi, pi]`, each
//!   integral bounded and held while the allocator could not produce that axis's torque in the
//!   direction it would grow.
//!
//! No gyroscopic feedforward and no disturbance observer: the seed has neither, and its
//! integrals answer a steady disturbance.

use super::attitude::{euler, wrap_pi};
use super::position::{PositionGains, PositionSetpoint, VehicleLimits, bounded, clamp_norm_xy};
use super::rotation::{Mat3, Vec3, sub};
use crate::math::{atan2, clamp, sin_cos};

/// Gains of the per-axis PIDs, computed offline from the airframe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerPidGains {
    /// Position P per world axis (x, y, z), 1/s^2.
    pub position_kp: [f32; 3],
    /// Position I per world axis, on `int(e' + w e)`, 1/s^2.
    pub position_ki: [f32; 3],
    /// The integral's position weight `w` per world axis, 1/s.
    pub integral_weight: [f32; 3],
    /// Position D per world axis, 1/s.
    pub position_kd: [f32; 3],
    /// Bound on each axis's position integral term, m/s^2.
    pub max_position_integral: f32,
    /// Attitude P per Euler angle (roll, pitch, yaw), N m/rad.
    pub attitude_kp: [f32; 3],
    /// Attitude I per Euler angle, N m/(rad s).
    pub attitude_ki: [f32; 3],
    /// Attitude D per body axis (on the gyro), N m s/rad.
    pub attitude_kd: [f32; 3],
    /// Bound on each axis's attitude integral term, N m.
    pub max_attitude_integral: [f32; 3],
}

/// The PIDs' integrals and the position loop's latest output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EulerPidState {
    /// Position integral terms (already times `K_i`), m/s^2, world NED.
    pub position_integral: Vec3,
    /// Attitude integral terms (already times `K_i`), N m.
    pub attitude_integral: Vec3,
    /// The position loop's latest output: desired angles, the acceleration it asks for and
    /// whether a limit was active.
    pub target: AngleTarget,
}

impl AngleTarget {
    /// Level, no acceleration asked for.
    pub const LEVEL: Self = Self {
        angles: [0.0; 3],
        accel: [0.0; 3],
        limited: false,
    };
}

impl EulerPidState {
    /// Integrals empty, level, no acceleration asked for.
    pub const fn new() -> Self {
        Self {
            position_integral: [0.0; 3],
            attitude_integral: [0.0; 3],
            target: AngleTarget::LEVEL,
        }
    }

    /// The position loop at measured `position` and `velocity` (m, m/s, world NED), every `dt`
    /// seconds: the acceleration and the desired angles at the measured attitude `r`'s heading.
    /// `limits` carries the acceleration and tilt limits (the cascade's).
    #[allow(clippy::too_many_arguments)]
    pub fn position(
        &mut self,
        gains: &EulerPidGains,
        limits: &PositionGains,
        vehicle: &VehicleLimits,
        r: &Mat3,
        position: &Vec3,
        velocity: &Vec3,
        setpoint: &PositionSetpoint,
        dt: f32,
    ) {
        let e = bounded(&sub(&setpoint.position, position), 1.0e4);
        let e_dot = bounded(&sub(&setpoint.velocity, velocity), 1.0e3);
        let mut accel = bounded(&setpoint.acceleration, 1.0e3);
        for (k, a) in accel.iter_mut().enumerate() {
            let at = |v: &Vec3| v.get(k).copied().unwrap_or(0.0);
            *a += at(&gains.position_kp) * at(&e)
                + at(&gains.position_kd) * at(&e_dot)
                + at(&self.position_integral);
        }
        let wanted = accel;
        let target = angle_target(limits, vehicle, r, &wanted, setpoint.yaw);
        let (accel, limited) = (target.accel, target.limited);
        self.target = target;
        // Integral, held on an axis whose demand a limit cut in the direction it would grow.
        let bound = gains.max_position_integral.abs();
        for (k, i) in self.position_integral.iter_mut().enumerate() {
            let at = |v: &Vec3| v.get(k).copied().unwrap_or(0.0);
            let increment =
                at(&gains.position_ki) * (at(&e_dot) + at(&gains.integral_weight) * at(&e)) * dt;
            let cut = at(&wanted) - at(&accel);
            let held = limited && cut.abs() > 1.0e-6 && (increment > 0.0) == (cut > 0.0);
            if !held {
                *i = clamp(*i + increment, -bound, bound);
            }
        }
    }

    /// The seed's `U1` at attitude `r`: the collective thrust (N) that makes the vertical
    /// acceleration asked for, within the thrust limits.
    pub fn thrust(&self, vehicle: &VehicleLimits, r: &Mat3) -> f32 {
        inverted_thrust(vehicle, r, self.target.accel[2])
    }

    /// The seed's `U2..U4` (N m, body FRD) at attitude `r` and body rates `w` (rad/s), every
    /// `dt` seconds. `unallocated` is the torque the allocator could not produce last period
    /// (N m): an integral does not grow towards it.
    pub fn torque(
        &mut self,
        gains: &EulerPidGains,
        r: &Mat3,
        w: &Vec3,
        unallocated: &Vec3,
        dt: f32,
    ) -> Vec3 {
        let (angles, _) = euler(r);
        let mut out = [0.0f32; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let at = |v: &Vec3| v.get(k).copied().unwrap_or(0.0);
            let mut e = at(&self.target.angles) - at(&angles);
            if k == 2 {
                e = wrap_pi(e);
            }
            let increment = at(&gains.attitude_ki) * e * dt;
            let missing = at(unallocated);
            let held = missing.abs() > 1.0e-6 && (increment > 0.0) == (missing > 0.0);
            if let Some(i) = self.attitude_integral.get_mut(k) {
                if !held {
                    let bound = at(&gains.max_attitude_integral).abs();
                    *i = clamp(*i + increment, -bound, bound);
                }
                *o = at(&gains.attitude_kp) * e + *i - at(&gains.attitude_kd) * at(w);
            }
        }
        out
    }
}

/// What the position loops of the Euler-angle laws (`euler_pid`, `fuzzy`) ask of the attitude
/// loop: the acceleration (m/s^2, world NED) within the limits, the desired Z-Y-X angles (rad)
/// and whether a limit was active.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AngleTarget {
    /// Desired roll, pitch and yaw, rad.
    pub angles: Vec3,
    /// The acceleration kept, m/s^2, world NED.
    pub accel: Vec3,
    /// An acceleration or tilt limit cut the demand.
    pub limited: bool,
}

/// `wanted` acceleration (m/s^2, world NED) limited to `max_accel` (horizontal norm, vertical
/// magnitude), turned into desired angles at the measured attitude `r`'s heading by the
/// seed's inversion made exact: with `a_f = cos(psi) a_N + sin(psi) a_E` and `a_r = -sin(psi)
/// a_N + cos(psi) a_E`, `pitch = atan(-a_f / g)` and `roll = atan(a_r cos(pitch) / g)`, each
/// within the tilt limit; the yaw is `yaw` (rad).
pub(crate) fn angle_target(
    limits: &PositionGains,
    vehicle: &VehicleLimits,
    r: &Mat3,
    wanted: &Vec3,
    yaw: f32,
) -> AngleTarget {
    let mut accel = *wanted;
    let a_max = limits.max_accel.max(0.0);
    clamp_norm_xy(&mut accel, a_max);
    accel[2] = clamp(accel[2], -a_max, a_max);
    let mut limited = accel != *wanted;
    let ([_, _, heading], _) = euler(r);
    let (s, c) = sin_cos(heading);
    let g = vehicle.gravity.max(1.0e-3);
    let forward = c * accel[0] + s * accel[1];
    let right = -s * accel[0] + c * accel[1];
    // The thrust that holds the height tilted by `pitch` accelerates `g tan(pitch)` forward,
    // so the angles are the arctangents (the seed's small angles, made exact).
    let tilt = atan2(limits.tan_max_tilt.max(0.0), 1.0);
    let pitch_wanted = atan2(-forward, g);
    let pitch = clamp(pitch_wanted, -tilt, tilt);
    let roll_wanted = atan2(right * sin_cos(pitch).1, g);
    let roll = clamp(roll_wanted, -tilt, tilt);
    limited |= pitch != pitch_wanted || roll != roll_wanted;
    AngleTarget {
        angles: [roll, pitch, yaw],
        accel,
        limited,
    }
}

/// Seed 001's `U1` at attitude `r`: the collective thrust (N) that makes the downward
/// acceleration `accel_down` (m/s^2) at the measured tilt, `m (g - a_z) / (cos(roll)
/// cos(pitch))`, within the thrust limits.
pub(crate) fn inverted_thrust(vehicle: &VehicleLimits, r: &Mat3, accel_down: f32) -> f32 {
    // cos(roll) cos(pitch) is the world-down component of the body z axis.
    let tilt_cosine = r[2][2].max(0.5);
    let up = vehicle.mass * (vehicle.gravity - accel_down) / tilt_cosine;
    clamp(
        up,
        vehicle.min_thrust,
        vehicle.max_thrust.max(vehicle.min_thrust),
    )
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
pub(crate) mod tests {
    use super::super::rotation::IDENTITY;
    use super::*;

    const GAINS: EulerPidGains = EulerPidGains {
        position_kp: [4.0; 3],
        position_ki: [1.0; 3],
        integral_weight: [0.5; 3],
        position_kd: [3.0; 3],
        max_position_integral: 3.0,
        attitude_kp: [1.0, 1.0, 0.5],
        attitude_ki: [0.5, 0.5, 0.2],
        attitude_kd: [0.2, 0.2, 0.1],
        max_attitude_integral: [0.3; 3],
    };
    /// Position-loop limits of the seed laws' tests (only the limits are read), shared with
    /// the fuzzy law's tests.
    pub(crate) const LIMITS: PositionGains = PositionGains {
        kp: [0.0; 3],
        kv: [0.0; 3],
        ki: [0.0; 3],
        max_speed: 5.0,
        max_accel: 5.0,
        max_integral: 2.0,
        tan_max_tilt: 0.5,
        max_brake: 0.0,
    };
    /// The vehicle of the seed laws' tests.
    pub(crate) const VEHICLE: VehicleLimits = VehicleLimits {
        mass: 1.2,
        gravity: 9.81,
        min_thrust: 1.0,
        max_thrust: 30.0,
    };

    #[test]
    fn a_north_error_pitches_the_nose_down_and_hover_needs_the_weight() {
        let mut s = EulerPidState::new();
        let sp = PositionSetpoint {
            position: [0.1, 0.0, 0.0],
            ..PositionSetpoint::default()
        };
        s.position(
            &GAINS, &LIMITS, &VEHICLE, &IDENTITY, &[0.0; 3], &[0.0; 3], &sp, 0.001,
        );
        // Accelerate north: nose down (negative pitch in FRD), no roll.
        assert!(
            s.target.angles[1] < -0.03 && s.target.angles[0].abs() < 1e-6,
            "{:?}",
            s.target.angles
        );
        assert!((s.thrust(&VEHICLE, &IDENTITY) - 1.2 * 9.81).abs() < 1e-3);
    }

    #[test]
    fn the_tilt_limit_holds_and_the_integral_does_not_wind_up() {
        let mut s = EulerPidState::new();
        let sp = PositionSetpoint {
            position: [0.0, 100.0, 0.0],
            ..PositionSetpoint::default()
        };
        for _ in 0..1000 {
            s.position(
                &GAINS, &LIMITS, &VEHICLE, &IDENTITY, &[0.0; 3], &[0.0; 3], &sp, 0.01,
            );
        }
        // The tilt limit is a tangent: 0.5 is atan(0.5) of roll.
        assert!(
            (s.target.angles[0] - 0.5f32.atan()).abs() < 1e-5,
            "{:?}",
            s.target.angles
        );
        assert!(
            s.position_integral[1].abs() < 1e-6,
            "{:?}",
            s.position_integral
        );
        assert!(s.target.limited);
    }

    #[test]
    fn a_roll_error_gives_a_restoring_torque_and_the_gyro_damps_it() {
        let mut s = EulerPidState::new();
        let (sn, c) = (0.1f32.sin(), 0.1f32.cos());
        let rolled = [[1.0, 0.0, 0.0], [0.0, c, -sn], [0.0, sn, c]];
        let t = s.torque(&GAINS, &rolled, &[0.0; 3], &[0.0; 3], 0.001);
        assert!((t[0] + 0.1).abs() < 1e-3, "{t:?}");
        let t = s.torque(&GAINS, &IDENTITY, &[1.0, 0.0, 0.0], &[0.0; 3], 0.001);
        assert!((t[0] + 0.2).abs() < 1e-3, "{t:?}");
        // Torque the allocator cannot make holds the integral growing towards it.
        let before = s.attitude_integral;
        s.torque(&GAINS, &rolled, &[0.0; 3], &[-0.05, 0.0, 0.0], 0.001);
        assert_eq!(s.attitude_integral[0], before[0]);
    }
}
