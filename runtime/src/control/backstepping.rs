//! Seed 004's controller (`synthesis = "backstepping"`): a PID on a sliding surface for
//! position, and a backstepping attitude law on Z-Y-X Euler angles whose virtual rate command is
//! differentiated by the rapid-convergent nonlinear differentiator (RCND, the seed's eq. 41)
//! and whose lumped angular-acceleration disturbance comes from the second-order sliding-mode
//! observer the cascade already runs ([`super::observer`]: one observer in the codebase).
//!
//! Position (eqs. 21-31), per world axis, with `e = p - p_c`: the surface `r = e' + Lambda e`
//! and the acceleration demand `a = p_c'' - Lambda e' - k_r r - k_i int(r)`, so that
//! `r' = -k_r r - k_i int(r)`: the closed loop factors as `(s + Lambda)(s^2 + k_r s + k_i)`.
//! The surface's velocity term `Lambda e` is limited to the speed limit, which keeps a large
//! step from asking for any speed. The demand becomes a thrust vector and attitude exactly as
//! the cascade's does (the limits, thrust first, and the integral held on a limited axis).
//!
//! Attitude (eqs. 42-49), with `xi` the Euler angles, `W` the matrix with `xi' = W Omega`:
//!
//! ```text
//! Z_xi    = xi - xi_c
//! Omega_d = W^-1 (-C_xi Z_xi + xi_c')
//! Z_Omega = Omega - Omega_d
//! tau     = J (-C_Omega Z_Omega - c W^T Z_xi + Omega_d'_hat - D_hat) + Omega x J Omega
//! ```
//!
//! `C_xi` and `C_Omega` are the seed's `C + tau` (its robustness terms `r = -tau Z` are the
//! same proportional feedback), `c` the cross-coupling term's gain (1 in the seed), `D_hat` the
//! observer's estimate and `Omega_d'_hat` the RCND's. The seed's kinematic disturbance `D_xi`
//! is zero on a rigid body whose rates are measured: `xi' = W Omega` holds exactly, so no
//! observer runs on it. As in the cascade's laws, only a share `cos(tilt error)^2` of the yaw
//! error is corrected, and the rate command is clipped to the rate limits. The law is singular
//! at 90 degrees of pitch, as the seed's is; `cos(pitch)` is held above 0.05 there.

use super::attitude::{euler, limit, wrap_pi, yaw_share};
use super::position::{
    PositionGains, PositionSetpoint, ThrustSetpoint, VehicleLimits, integrate_held, shape_force,
    thrust_setpoint,
};
use super::rotation::{Mat3, Vec3, add, column, cross, mul_vec, sub};
use crate::math::{cbrt, clamp, sqrt};

/// The RCND's gains (seed 004, eq. 41), the same on the three body axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DifferentiatorGains {
    /// The perturbation parameter `kappa`, s: the linear part's natural frequency is
    /// `sqrt(r11) / kappa`.
    pub kappa: f32,
    /// `R11`: proportional pull of `z1` onto the input.
    pub r11: f32,
    /// `R21`: the fractional-power pull, on `sig(z1 - nu)^(1/3)` (the seed's `eps = 1/2`).
    pub r21: f32,
    /// `R12`: linear damping on `kappa z2`.
    pub r12: f32,
    /// `R22`: fractional-power damping, on `sig(kappa z2)^(1/2)`.
    pub r22: f32,
    /// Bound on each component of the derivative estimate, rad/s^2.
    pub max_derivative: f32,
}

/// The RCND's state: `z1` follows the input, `z2` estimates its derivative.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Differentiator {
    z1: Vec3,
    z2: Vec3,
    started: bool,
}

/// `|x|^(1/3) sign(x)`.
fn sig_third(x: f32) -> f32 {
    cbrt(x)
}

/// `|x|^(1/2) sign(x)`.
fn sig_half(x: f32) -> f32 {
    let r = sqrt(x.abs());
    if x < 0.0 { -r } else { r }
}

impl Differentiator {
    /// Not started: the first input is taken as it is, with zero derivative.
    pub const fn new() -> Self {
        Self {
            z1: [0.0; 3],
            z2: [0.0; 3],
            started: false,
        }
    }

    /// One period `dt` (s) on with input `nu`; returns the derivative estimate (input units
    /// per second). Semi-implicit Euler (`z2` first, then `z1` with the new `z2`); the design
    /// keeps `kappa` at least 30 periods: the fractional-power terms' gain grows without bound
    /// near zero error, and in discrete time they chatter unless the linear part is slow
    /// against the period (a sine's derivative within 4 % at 30 periods, 75 % at 10). A non-finite
    /// input or state restarts the differentiator at the input.
    pub fn update(&mut self, gains: &DifferentiatorGains, nu: &Vec3, dt: f32) -> Vec3 {
        if !self.started || !super::rotation::all_finite(nu) {
            self.z1 = if super::rotation::all_finite(nu) {
                *nu
            } else {
                [0.0; 3]
            };
            self.z2 = [0.0; 3];
            self.started = super::rotation::all_finite(nu);
            return [0.0; 3];
        }
        let kappa = gains.kappa.max(1.0e-6);
        let bound = gains.max_derivative.abs();
        for ((z1, z2), x) in self.z1.iter_mut().zip(self.z2.iter_mut()).zip(nu) {
            let e = *z1 - x;
            let kz = kappa * *z2;
            let rate = -(gains.r11 * e
                + gains.r21 * sig_third(e)
                + gains.r12 * kz
                + gains.r22 * sig_half(kz))
                / (kappa * kappa);
            *z2 = clamp(*z2 + dt * rate, -bound, bound);
            *z1 += dt * *z2;
            if !(z1.is_finite() && z2.is_finite()) {
                *z1 = *x;
                *z2 = 0.0;
            }
        }
        self.z2
    }
}

/// Gains of the whole law, computed offline from the airframe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BacksteppingGains {
    /// The surface's `Lambda` per world axis (x, y, z), 1/s.
    pub lambda: [f32; 3],
    /// `k_r` (the seed's `K_r / m`) per world axis, 1/s.
    pub kr: [f32; 3],
    /// `k_i` (the seed's `K_i / m`) per world axis, 1/s^2.
    pub ki: [f32; 3],
    /// Bound on each axis's integral term `k_i int(r)`, m/s^2.
    pub max_integral: f32,
    /// `C_xi` per Euler angle (roll, pitch, yaw), 1/s.
    pub c_attitude: [f32; 3],
    /// `C_Omega` per body axis, 1/s.
    pub c_rate: [f32; 3],
    /// Gain of the cross-coupling term `W^T Z_xi`, 1/s^2 (1 in the seed).
    pub coupling: f32,
    /// The RCND on the virtual rate command.
    pub differentiator: DifferentiatorGains,
}

/// The law's state: the position integral and the differentiator.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BacksteppingState {
    /// Integral term `k_i int(r)` per world axis, m/s^2.
    pub integral: Vec3,
    /// The RCND on `Omega_d`.
    pub differentiator: Differentiator,
}

impl BacksteppingState {
    /// Empty integral, differentiator not started.
    pub const fn new() -> Self {
        Self {
            integral: [0.0; 3],
            differentiator: Differentiator::new(),
        }
    }

    /// The position loop: PID on the sliding surface, then the thrust vector. `position` and
    /// `velocity` are measured (m, m/s, world NED), `disturbance` the acceleration the velocity
    /// observer sees (m/s^2, cancelled on top of the demand), `dt` the loop's period (s).
    /// The speed, acceleration, tilt and thrust limits are `limits`' (the cascade's).
    #[allow(clippy::too_many_arguments)]
    pub fn position(
        &mut self,
        gains: &BacksteppingGains,
        limits: &PositionGains,
        vehicle: &VehicleLimits,
        position: &Vec3,
        velocity: &Vec3,
        setpoint: &PositionSetpoint,
        disturbance: &Vec3,
        dt: f32,
    ) -> ThrustSetpoint {
        let bounded = |v: &Vec3, b: f32| v.map(|x| clamp(x, -b, b));
        let e = bounded(&sub(position, &setpoint.position), 1.0e4);
        let e_dot = bounded(&sub(velocity, &setpoint.velocity), 1.0e3);
        // The surface's velocity term, within the speed limit (horizontal norm, vertical).
        let mut surface: Vec3 = [0.0; 3];
        for ((s, l), e) in surface.iter_mut().zip(&gains.lambda).zip(&e) {
            *s = l * e;
        }
        let max_speed = limits.max_speed.max(0.0);
        let horizontal = sqrt(surface[0] * surface[0] + surface[1] * surface[1]);
        let mut speed_limited = false;
        if horizontal > max_speed {
            let k = max_speed / horizontal;
            surface[0] *= k;
            surface[1] *= k;
            speed_limited = true;
        }
        if surface[2].abs() > max_speed {
            surface[2] = clamp(surface[2], -max_speed, max_speed);
            speed_limited = true;
        }
        let r = add(&e_dot, &surface);
        // a = p_c'' - Lambda e' - k_r r - k_i int(r); on a limited surface its velocity term
        // is constant, so the derivative term drops.
        let mut accel = bounded(&setpoint.acceleration, 1.0e3);
        for (k, a) in accel.iter_mut().enumerate() {
            let lambda = gains.lambda.get(k).copied().unwrap_or(0.0);
            let kr = gains.kr.get(k).copied().unwrap_or(0.0);
            let (r, e_dot) = (r.get(k).copied().unwrap_or(0.0), e_dot.get(k).copied());
            let surface_rate = if speed_limited {
                0.0
            } else {
                lambda * e_dot.unwrap_or(0.0)
            };
            *a -= surface_rate + kr * r + self.integral.get(k).copied().unwrap_or(0.0);
        }
        let shaped = shape_force(limits, vehicle, &accel, &bounded(disturbance, 1.0e3));
        // `integrate_held` adds `ki e dt` and the term is subtracted: integrate `-r`.
        let mut negative = self.integral.map(|i| -i);
        integrate_held(
            &mut negative,
            &gains.ki,
            &r.map(|x| -x),
            &shaped,
            gains.max_integral,
            dt,
        );
        self.integral = negative.map(|i| -i);
        thrust_setpoint(
            vehicle,
            &shaped.force,
            setpoint,
            shaped.limited || speed_limited,
        )
    }

    /// The attitude law: the torque (N m, body FRD) that turns attitude `r` (body to world)
    /// with body rates `w` (rad/s) toward `desired`, whose angular velocity is `desired_rate`
    /// (rad/s, desired body frame). `disturbance` is the observer's angular-acceleration
    /// estimate (rad/s^2, body), `inertia` the body's (kg m^2), `max_rate` the rate command's
    /// limit per body axis (rad/s), `dt` the period (s). Inputs are expected finite.
    #[allow(clippy::too_many_arguments)]
    pub fn torque(
        &mut self,
        gains: &BacksteppingGains,
        max_rate: &Vec3,
        inertia: &Mat3,
        r: &Mat3,
        w: &Vec3,
        desired: &Mat3,
        desired_rate: &Vec3,
        disturbance: &Vec3,
        dt: f32,
    ) -> Vec3 {
        let ([roll, pitch, yaw], [sin_roll, cos_roll, cos_pitch]) = euler(r);
        let ([roll_c, pitch_c, yaw_c], [sin_roll_c, cos_roll_c, cos_pitch_c]) = euler(desired);
        let share = yaw_share(&column(r, 2), &column(desired, 2));
        let z_xi = [roll - roll_c, pitch - pitch_c, share * wrap_pi(yaw - yaw_c)];
        let sin_pitch = -column(r, 0)[2];
        let sin_pitch_c = -column(desired, 0)[2];
        let w_now = euler_rate_matrix(sin_roll, cos_roll, sin_pitch, cos_pitch);
        let w_c = euler_rate_matrix(sin_roll_c, cos_roll_c, sin_pitch_c, cos_pitch_c);
        let xi_c_rate = mul_vec(&w_c, desired_rate);
        let mut xi_rate = [0.0f32; 3];
        for (((x, c), z), f) in xi_rate
            .iter_mut()
            .zip(&gains.c_attitude)
            .zip(&z_xi)
            .zip(&xi_c_rate)
        {
            *x = -c * z + f;
        }
        // Euler rates to body rates (Z-Y-X): the inverse of `W`.
        let [roll_rate, pitch_rate, yaw_rate] = xi_rate;
        let omega_d = limit(
            &[
                roll_rate - sin_pitch * yaw_rate,
                cos_roll * pitch_rate + sin_roll * cos_pitch * yaw_rate,
                -sin_roll * pitch_rate + cos_roll * cos_pitch * yaw_rate,
            ],
            max_rate,
        );
        let omega_d_rate = self
            .differentiator
            .update(&gains.differentiator, &omega_d, dt);
        let z_omega = sub(w, &omega_d);
        // W^T Z_xi.
        let coupling = [
            w_now[0][0] * z_xi[0] + w_now[1][0] * z_xi[1] + w_now[2][0] * z_xi[2],
            w_now[0][1] * z_xi[0] + w_now[1][1] * z_xi[1] + w_now[2][1] * z_xi[2],
            w_now[0][2] * z_xi[0] + w_now[1][2] * z_xi[1] + w_now[2][2] * z_xi[2],
        ];
        let mut alpha = [0.0f32; 3];
        for (k, a) in alpha.iter_mut().enumerate() {
            let at = |v: &Vec3| v.get(k).copied().unwrap_or(0.0);
            *a = -at(&gains.c_rate) * at(&z_omega) - gains.coupling * at(&coupling)
                + at(&omega_d_rate)
                - at(disturbance);
        }
        add(&mul_vec(inertia, &alpha), &cross(w, &mul_vec(inertia, w)))
    }
}

/// `W` with `xi' = W Omega` for Z-Y-X Euler angles, `cos(pitch)` held above 0.05.
fn euler_rate_matrix(sin_roll: f32, cos_roll: f32, sin_pitch: f32, cos_pitch: f32) -> Mat3 {
    let c = cos_pitch.max(0.05);
    let t = sin_pitch / c;
    [
        [1.0, sin_roll * t, cos_roll * t],
        [0.0, cos_roll, -sin_roll],
        [0.0, sin_roll / c, cos_roll / c],
    ]
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::super::rotation::IDENTITY;
    use super::*;

    /// `kappa = 30 T` at 1 kHz, as the design sets it.
    const DIFFERENTIATOR: DifferentiatorGains = DifferentiatorGains {
        kappa: 0.03,
        r11: 4.0,
        r21: 1.5,
        r12: 0.5,
        r22: 0.5,
        max_derivative: 1.0e3,
    };

    #[test]
    fn the_differentiator_tracks_the_derivative_of_a_sine() {
        let mut d = Differentiator::new();
        let dt = 0.001f32;
        let mut worst = 0.0f32;
        for i in 0..4000 {
            let t = i as f32 * dt;
            let nu = [(2.0 * t).sin(), 0.0, -(3.0 * t).cos()];
            let est = d.update(&DIFFERENTIATOR, &nu, dt);
            if t > 1.0 {
                worst = worst
                    .max((est[0] - 2.0 * (2.0 * t).cos()).abs())
                    .max((est[2] - 3.0 * (3.0 * t).sin()).abs());
                assert_eq!(est[1], 0.0);
            }
        }
        // Within 5 % of the smaller derivative's amplitude (2) once settled.
        assert!(worst < 0.1, "{worst}");
    }

    #[test]
    fn the_differentiator_restarts_on_a_nan_input() {
        let mut d = Differentiator::new();
        d.update(&DIFFERENTIATOR, &[1.0; 3], 0.001);
        assert_eq!(
            d.update(&DIFFERENTIATOR, &[f32::NAN, 0.0, 0.0], 0.001),
            [0.0; 3]
        );
        assert!(
            d.update(&DIFFERENTIATOR, &[1.0; 3], 0.001)
                .iter()
                .all(|x| x.is_finite())
        );
    }

    fn gains() -> BacksteppingGains {
        BacksteppingGains {
            lambda: [1.0; 3],
            kr: [2.0; 3],
            ki: [0.5; 3],
            max_integral: 2.0,
            c_attitude: [6.0, 6.0, 3.0],
            c_rate: [20.0, 20.0, 10.0],
            coupling: 1.0,
            differentiator: DIFFERENTIATOR,
        }
    }

    #[test]
    fn a_roll_error_gives_a_restoring_torque_and_rest_gives_none() {
        let mut s = BacksteppingState::new();
        let j = [[0.02, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.04]];
        let level = s.torque(
            &gains(),
            &[5.0; 3],
            &j,
            &IDENTITY,
            &[0.0; 3],
            &IDENTITY,
            &[0.0; 3],
            &[0.0; 3],
            0.001,
        );
        assert!(level.iter().all(|t| t.abs() < 1e-7), "{level:?}");
        let (sn, c) = (0.1f32.sin(), 0.1f32.cos());
        let rolled = [[1.0, 0.0, 0.0], [0.0, c, -sn], [0.0, sn, c]];
        let mut s = BacksteppingState::new();
        let t = s.torque(
            &gains(),
            &[5.0; 3],
            &j,
            &rolled,
            &[0.0; 3],
            &IDENTITY,
            &[0.0; 3],
            &[0.0; 3],
            0.001,
        );
        // Rolled right by 0.1 rad: roll back left, J (C_Omega C_xi + c) 0.1 to first order.
        let want = -0.02 * (20.0 * 6.0 + 1.0) * 0.1;
        assert!((t[0] - want).abs() < 0.02 * want.abs(), "{t:?} want {want}");
        assert!(t[1].abs() < 1e-6 && t[2].abs() < 1e-6, "{t:?}");
    }

    #[test]
    fn the_observed_disturbance_is_cancelled_through_the_inertia() {
        let mut s = BacksteppingState::new();
        let j = [[0.02, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, 0.0, 0.04]];
        let t = s.torque(
            &gains(),
            &[5.0; 3],
            &j,
            &IDENTITY,
            &[0.0; 3],
            &IDENTITY,
            &[0.0; 3],
            &[1.0, -2.0, 0.5],
            0.001,
        );
        assert!(
            (t[0] + 0.02).abs() < 1e-6 && (t[1] - 0.06).abs() < 1e-6,
            "{t:?}"
        );
        assert!((t[2] + 0.02).abs() < 1e-6, "{t:?}");
    }

    /// A point mass flown by the surface PID settles on a 1 m step with no steady error under a
    /// constant push, and the closed loop is the factored one: `Lambda = 1`, `k_r = 2`,
    /// `k_i = 0.5` give poles at -1 and -1 +- 0.71 j (no overshoot beyond a few percent).
    #[test]
    fn the_surface_pid_settles_a_step_under_a_constant_push() {
        let limits = PositionGains {
            kp: [0.0; 3],
            kv: [0.0; 3],
            ki: [0.0; 3],
            max_speed: 5.0,
            max_accel: 20.0,
            max_integral: 2.0,
            tan_max_tilt: 1.0,
            max_brake: 0.0,
        };
        let vehicle = VehicleLimits {
            mass: 1.5,
            gravity: 9.81,
            min_thrust: 1.0,
            max_thrust: 40.0,
        };
        let mut s = BacksteppingState::new();
        let sp = PositionSetpoint {
            position: [1.0, 0.0, 0.0],
            ..PositionSetpoint::default()
        };
        let (mut p, mut v) = ([0.0f32; 3], [0.0f32; 3]);
        let dt = 0.002;
        let mut peak = 0.0f32;
        for _ in 0..15_000 {
            let out = s.position(&gains(), &limits, &vehicle, &p, &v, &sp, &[0.0; 3], dt);
            let f = super::super::rotation::scale(&column(&out.attitude, 2), -out.thrust);
            let a = [f[0] / 1.5, (f[1] + 0.6) / 1.5, f[2] / 1.5 + 9.81];
            for k in 0..3 {
                v[k] += a[k] * dt;
                p[k] += v[k] * dt;
            }
            peak = peak.max(p[0]);
        }
        assert!((p[0] - 1.0).abs() < 1e-3 && p[1].abs() < 1e-3, "{p:?}");
        assert!(peak < 1.1, "{peak}");
        assert!((s.integral[1] - 0.4).abs() < 1e-2, "{:?}", s.integral);
    }
}
