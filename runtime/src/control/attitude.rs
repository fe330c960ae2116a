//! Attitude loop: the attitude error becomes a body-rate setpoint for the rate loop, plus the
//! desired angular velocity fed forward.
//!
//! Two laws, selectable per airframe:
//! - [`AttitudeLaw::Geometric`], seed 000's rotation-matrix law: the error
//!   `e_R = vee(R_d^T R - R^T R_d) / 2` is defined on SO(3), so it has no singularity and no
//!   wrap-around, and the feedforward `R^T R_d w_d` carries the reference's angular velocity into
//!   the body frame. The torque-level terms of seed 000's law (`-K_w e_w` and the gyroscopic
//!   compensation) live in the rate loop and the cascade, which close the loop on `e_w`.
//! - [`AttitudeLaw::Euler`], the Z-Y-X Euler-angle cascade of seeds 000 and 001: per-angle
//!   proportional control, converted from Euler rates to body rates; it is singular at 90 degrees
//!   of pitch, as those seeds' controllers are.
//!
//! Both put yaw behind tilt: the tilt error is computed on its own (the shortest rotation of the
//! thrust axis onto the desired one), and only a share `max(0, cos(tilt error))^2` of the
//! remaining yaw error is corrected, so a large tilt error is not fought over with yaw.
//!
//! ```
//! use rotorgen_runtime::control::attitude::{AttitudeGains, AttitudeLaw, rate_setpoint};
//! use rotorgen_runtime::control::rotation::IDENTITY;
//! let gains = AttitudeGains { kp: [6.0, 6.0, 3.0], max_rate: [3.5, 3.5, 2.0], max_accel: [0.0; 3] };
//! // Desired: rolled right by 0.1 rad; the body is level, so roll right.
//! let (s, c) = (0.1f32.sin(), 0.1f32.cos());
//! let desired = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]];
//! let w = rate_setpoint(AttitudeLaw::Geometric, &gains, &IDENTITY, &desired, &[0.0; 3]);
//! assert!(w[0] > 0.5 && w[1].abs() < 1e-6);
//! ```

use super::planned_stop::rates;
use super::rotation::{
    Mat3, Vec3, add, column, cross, dot, mul, mul_transpose_vec, mul_vec, scale, shortest_arc,
    skew_vee, sub, transpose,
};
use crate::math::{atan2, sqrt};

/// Which attitude law the cascade runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AttitudeLaw {
    /// Seed 000's rotation-matrix law (the default).
    Geometric,
    /// Z-Y-X Euler-angle proportional control (seeds 000, 001).
    Euler,
}

/// Gains and limits of the attitude loop, per body axis (roll, pitch, yaw).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeGains {
    /// Rate setpoint per radian of error, 1/s.
    pub kp: [f32; 3],
    /// Largest body-rate setpoint, rad/s.
    pub max_rate: [f32; 3],
    /// Angular acceleration the loop plans its stops with, rad/s^2 (a share of the torque
    /// authority over the inertia). Beyond the error `max_accel / kp^2` the rate setpoint
    /// grows as `sqrt(2 max_accel (|e| - max_accel / (2 kp^2)))` instead of `kp |e|`
    /// ([`super::planned_stop`], ArduPilot's square-root controller): a proportional loop asks a large error to close
    /// faster than the torque can stop it, overshoots, and with a rate loop near its torque
    /// limit cycles. The two agree in value and slope where they meet, so the loop is the
    /// plain proportional one for small errors (all the linear analysis sees). 0 (or not
    /// finite) for the proportional loop everywhere.
    pub max_accel: [f32; 3],
}

/// Share of the yaw error corrected at a given tilt error: 1 when the thrust axis is where it
/// should be, falling to 0 at 90 degrees of tilt error.
pub(crate) fn yaw_share(b3: &Vec3, b3_desired: &Vec3) -> f32 {
    let c = dot(b3, b3_desired).max(0.0);
    c * c
}

/// The body-rate setpoint (rad/s) that turns attitude `r` toward `desired`, with `desired_rate`
/// the reference's angular velocity expressed in the desired body frame (rad/s).
///
/// Both matrices map body to world. The result is clipped per axis to `gains.max_rate`.
pub fn rate_setpoint(
    law: AttitudeLaw,
    gains: &AttitudeGains,
    r: &Mat3,
    desired: &Mat3,
    desired_rate: &Vec3,
) -> Vec3 {
    let b3 = column(r, 2);
    let b3_desired = column(desired, 2);
    // Tilt-only target: the current attitude with its thrust axis swung onto the desired one.
    let tilt = shortest_arc(&b3, &b3_desired, &column(r, 0));
    let tilt_target = mul(&tilt, r);
    let share = yaw_share(&b3, &b3_desired);
    let error = match law {
        AttitudeLaw::Geometric => {
            let mut e_tilt = so3_error(r, &tilt_target);
            // Beyond 90 degrees of tilt error |e_R| = sin(angle) shrinks again, to nothing when
            // upside down; hold it at its full size there so the vehicle always rights itself.
            if dot(&b3, &b3_desired) < 0.0 {
                let n = super::rotation::norm(&e_tilt);
                e_tilt = if n > 1.0e-6 {
                    scale(&e_tilt, 1.0 / n)
                } else {
                    [1.0, 0.0, 0.0]
                };
            }
            let e_full = so3_error(r, desired);
            add(&e_tilt, &scale(&sub(&e_full, &e_tilt), share))
        }
        AttitudeLaw::Euler => return euler_rates(gains, r, desired, desired_rate, share),
    };
    let feedforward = mul_transpose_vec(r, &mul_vec(desired, desired_rate));
    // Odd in the error: the rate turns the error away.
    let [wx, wy, wz] = rates(&error, &gains.kp, &gains.max_accel);
    let rate = [-wx, -wy, -wz];
    limit(&add(&rate, &feedforward), &gains.max_rate)
}

/// `e_R = vee(R_d^T R - R^T R_d) / 2`, body frame.
fn so3_error(r: &Mat3, desired: &Mat3) -> Vec3 {
    skew_vee(&mul(&transpose(desired), r))
}

/// `v` clipped per axis to `[-|max|, |max|]`; in range (every period in hover) it is returned
/// after one comparison per axis, as in [`super::position::bounded`].
pub(crate) fn limit(v: &Vec3, max: &Vec3) -> Vec3 {
    if v.iter().zip(max).all(|(x, m)| x.abs() <= m.abs()) {
        return *v;
    }
    let mut out = *v;
    for (x, m) in out.iter_mut().zip(max) {
        let m = m.abs();
        *x = crate::math::clamp(*x, -m, m);
    }
    out
}

/// Z-Y-X Euler angles (roll, pitch, yaw) of a body-to-world matrix, and
/// `(sin roll, cos roll, cos pitch)` read off the matrix for the rate transformation.
pub(crate) fn euler(r: &Mat3) -> (Vec3, [f32; 3]) {
    let [[r11, _, _], [r21, _, _], [r31, r32, r33]] = *r;
    let cos_pitch = sqrt(r32 * r32 + r33 * r33);
    let roll = atan2(r32, r33);
    let pitch = atan2(-r31, cos_pitch);
    let yaw = atan2(r21, r11);
    let (sin_roll, cos_roll) = if cos_pitch > 1.0e-6 {
        (r32 / cos_pitch, r33 / cos_pitch)
    } else {
        (0.0, 1.0)
    };
    ([roll, pitch, yaw], [sin_roll, cos_roll, cos_pitch])
}

pub(crate) fn wrap_pi(a: f32) -> f32 {
    use core::f32::consts::{PI, TAU};
    if a > PI {
        a - TAU
    } else if a < -PI {
        a + TAU
    } else {
        a
    }
}

fn euler_rates(
    gains: &AttitudeGains,
    r: &Mat3,
    desired: &Mat3,
    desired_rate: &Vec3,
    yaw_share: f32,
) -> Vec3 {
    let ([roll, pitch, yaw], [sin_roll, cos_roll, cos_pitch]) = euler(r);
    let ([roll_d, pitch_d, yaw_d], _) = euler(desired);
    let [roll_rate, pitch_rate, yaw_rate] = rates(
        &[roll_d - roll, pitch_d - pitch, wrap_pi(yaw_d - yaw)],
        &gains.kp,
        &gains.max_accel,
    );
    let yaw_rate = yaw_share * yaw_rate;
    // Euler rates to body rates (Z-Y-X): p = roll' - sin(pitch) yaw', ...
    let sin_pitch = -column(r, 0)[2];
    let body = [
        roll_rate - sin_pitch * yaw_rate,
        cos_roll * pitch_rate + sin_roll * cos_pitch * yaw_rate,
        -sin_roll * pitch_rate + cos_roll * cos_pitch * yaw_rate,
    ];
    let feedforward = mul_transpose_vec(r, &mul_vec(desired, desired_rate));
    limit(&add(&body, &feedforward), &gains.max_rate)
}

/// The angular velocity (rad/s, desired body frame) of a desired attitude whose thrust axis
/// moves at `b3_rate` (1/s, world) and whose heading turns at `yaw_rate` (rad/s).
///
/// With `R_d = [b1 b2 b3]` and `b3' = R_d (w x e3)`: `w_x = -b2 . b3'`, `w_y = b1 . b3'`; the yaw
/// component is the heading rate seen along the thrust axis.
pub fn desired_angular_velocity(desired: &Mat3, b3_rate: &Vec3, yaw_rate: f32) -> Vec3 {
    let (b1, b2, b3) = (column(desired, 0), column(desired, 1), column(desired, 2));
    [-dot(&b2, b3_rate), dot(&b1, b3_rate), yaw_rate * b3[2]]
}

/// The desired attitude that points the thrust axis (body `-z`) along `thrust_direction` (unit,
/// world) with the body x axis as close to heading `(cos yaw, sin yaw)` as the tilt allows.
///
/// A thrust direction pointing straight along the heading (a 90-degree tilt) keeps the previous
/// construction's choice by falling back to the axis perpendicular in the horizontal plane.
pub fn attitude_from_thrust(thrust_direction: &Vec3, cos_yaw: f32, sin_yaw: f32) -> Mat3 {
    let b3 = scale(thrust_direction, -1.0);
    let heading = [cos_yaw, sin_yaw, 0.0];
    let mut b2 = cross(&b3, &heading);
    let mut n = dot(&b2, &b2);
    if n < 1.0e-8 {
        b2 = cross(&b3, &[-sin_yaw, cos_yaw, 0.0]);
        b2 = cross(&b2, &b3);
        n = dot(&b2, &b2);
    }
    let b2 = scale(&b2, 1.0 / sqrt(n.max(1.0e-30)));
    let b1 = cross(&b2, &b3);
    super::rotation::from_columns(&b1, &b2, &b3)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::super::rotation::{IDENTITY, from_quaternion};
    use super::*;

    const GAINS: AttitudeGains = AttitudeGains {
        kp: [6.0, 6.0, 3.0],
        max_rate: [10.0, 10.0, 10.0],
        max_accel: [0.0; 3],
    };

    fn axis_angle(axis: [f32; 3], angle: f32) -> Mat3 {
        let (s, c) = ((0.5 * angle).sin(), (0.5 * angle).cos());
        from_quaternion(&[c, s * axis[0], s * axis[1], s * axis[2]]).unwrap_or(IDENTITY)
    }

    #[test]
    fn small_errors_give_proportional_rates_in_both_laws() {
        for law in [AttitudeLaw::Geometric, AttitudeLaw::Euler] {
            for (axis, k) in [(0, 6.0), (1, 6.0), (2, 3.0)] {
                let mut a = [0.0; 3];
                a[axis] = 1.0;
                let desired = axis_angle(a, 0.01);
                let w = rate_setpoint(law, &GAINS, &IDENTITY, &desired, &[0.0; 3]);
                assert!(
                    (w[axis] - k * 0.01).abs() < 1e-4,
                    "{law:?} axis {axis}: {w:?}"
                );
                for other in (0..3).filter(|o| *o != axis) {
                    assert!(w[other].abs() < 1e-5, "{law:?} axis {axis}: {w:?}");
                }
            }
        }
    }

    #[test]
    fn a_large_attitude_error_asks_for_a_rate_the_torque_can_stop() {
        let gains = AttitudeGains {
            max_accel: [20.0, 20.0, 5.0],
            ..GAINS
        };
        let desired = axis_angle([1.0, 0.0, 0.0], 0.8);
        let shaped = rate_setpoint(
            AttitudeLaw::Geometric,
            &gains,
            &IDENTITY,
            &desired,
            &[0.0; 3],
        );
        let plain = rate_setpoint(
            AttitudeLaw::Geometric,
            &GAINS,
            &IDENTITY,
            &desired,
            &[0.0; 3],
        );
        // e_R = sin(0.8) along roll: proportional 6 sin(0.8) = 4.3 rad/s, shaped
        // sqrt(2 * 20 * (sin(0.8) - 20 / 72)) = 3.87 rad/s.
        let e = 0.8f32.sin();
        assert!((plain[0] - 6.0 * e).abs() < 1e-4, "{plain:?}");
        assert!(
            (shaped[0] - (40.0 * (e - 10.0 / 36.0)).sqrt()).abs() < 1e-3,
            "{shaped:?}"
        );
        let euler = rate_setpoint(AttitudeLaw::Euler, &gains, &IDENTITY, &desired, &[0.0; 3]);
        assert!(
            (euler[0] - (40.0f32 * (0.8 - 10.0 / 36.0)).sqrt()).abs() < 1e-3,
            "{euler:?}"
        );
    }

    #[test]
    fn yaw_gives_way_to_a_large_tilt_error() {
        // Yaw 90 degrees, then roll 80: seen from the level body that is 80 degrees of pitch
        // plus the yaw, whose share is cos(80 deg)^2 = 0.03.
        let desired = mul(
            &axis_angle([0.0, 0.0, 1.0], core::f32::consts::FRAC_PI_2),
            &axis_angle([1.0, 0.0, 0.0], 1.396),
        );
        let w = rate_setpoint(
            AttitudeLaw::Geometric,
            &GAINS,
            &IDENTITY,
            &desired,
            &[0.0; 3],
        );
        assert!(w[1] > 4.0, "{w:?}");
        assert!(w[2].abs() < 0.02 * w[1], "{w:?}");
        // Level with only a yaw error: yaw is corrected in full.
        let desired = axis_angle([0.0, 0.0, 1.0], 0.2);
        let w = rate_setpoint(
            AttitudeLaw::Geometric,
            &GAINS,
            &IDENTITY,
            &desired,
            &[0.0; 3],
        );
        assert!((w[2] - 3.0 * 0.2f32.sin()).abs() < 1e-3, "{w:?}");
    }

    #[test]
    fn feedforward_passes_the_reference_rate_into_the_body_frame() {
        let w = rate_setpoint(
            AttitudeLaw::Geometric,
            &GAINS,
            &IDENTITY,
            &IDENTITY,
            &[0.1, -0.2, 0.3],
        );
        assert!((w[0] - 0.1).abs() < 1e-6 && (w[1] + 0.2).abs() < 1e-6);
        assert!((w[2] - 0.3).abs() < 1e-6);
    }

    #[test]
    fn rates_are_limited_and_upside_down_is_handled() {
        let flipped = axis_angle([1.0, 0.0, 0.0], core::f32::consts::PI);
        let w = rate_setpoint(
            AttitudeLaw::Geometric,
            &GAINS,
            &flipped,
            &IDENTITY,
            &[0.0; 3],
        );
        assert!(w.iter().all(|x| x.is_finite() && x.abs() <= 10.0));
        assert!(w[0].abs() + w[1].abs() > 1.0, "{w:?}");
    }

    #[test]
    fn thrust_direction_and_yaw_give_the_expected_axes() {
        let level = attitude_from_thrust(&[0.0, 0.0, -1.0], 1.0, 0.0);
        assert!(
            level
                .iter()
                .flatten()
                .zip(IDENTITY.iter().flatten())
                .all(|(a, b)| (a - b).abs() < 1e-6)
        );
        // Thrust tilted toward east: the body rolls right (positive roll).
        let n = 0.1f32.sin();
        let r = attitude_from_thrust(&[0.0, n, -(1.0 - n * n).sqrt()], 1.0, 0.0);
        let (angles, _) = euler(&r);
        assert!((angles[0] - 0.1).abs() < 1e-5, "{angles:?}");
        // Thrust along the heading itself stays well defined.
        let side = attitude_from_thrust(&[1.0, 0.0, 0.0], 1.0, 0.0);
        assert!(side.iter().flatten().all(|v| v.is_finite()));
    }

    #[test]
    fn desired_rate_of_a_tilting_thrust_axis() {
        // b3 (body down) swinging toward -y (west) at 1/s from level: a positive roll rate.
        let w = desired_angular_velocity(&IDENTITY, &[0.0, -1.0, 0.0], 0.5);
        assert!((w[0] - 1.0).abs() < 1e-6 && w[1].abs() < 1e-6 && (w[2] - 0.5).abs() < 1e-6);
    }
}
