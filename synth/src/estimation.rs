//! The estimator's gains, computed offline in f64 from the sensors' noise figures and rates (as
//! the controller's are from the airframe), for the runtime's `estimation` filters.
//!
//! Position: per axis the steady-state Kalman filter of the constant-velocity model driven by
//! the accelerometer's white noise, `x = (p, v)`, sampled at the fix period `T`:
//!
//! ```text
//! F = [1 T; 0 1],  Q = q^2 [T^3/3 T^2/2; T^2/2 T],  H = [1 0],  R = sigma^2
//! P = F (P - P H^T (H P H^T + R)^-1 H P) F^T + Q        (iterated to its fixed point)
//! K = P H^T / (H P H^T + R),  S = H P H^T + R
//! ```
//!
//! with `q` the accelerometer's noise density (m/s^2/sqrt(Hz)) and `sigma` the fix's standard
//! deviation (m). `K` is the runtime's `(kp, kv)`, `sqrt(S)` its gate unit.
//!
//! Attitude: the complementary filter's crossover `k_P` is where the gyro's integrated noise
//! and the accelerometer's direction noise have equal density (`sigma_gyro / sigma_tilt`, with
//! `sigma_tilt = accel noise density / g`), clamped to a practical 0.05 to 5 rad/s; `k_I =
//! k_P^2 / 4` makes the bias loop `s^2 + k_P s + k_I` critically damped.

use rotorgen_runtime::estimation::attitude::AttitudeGains;
use rotorgen_runtime::estimation::position::AxisGains;

/// Riccati iterations before the gain is declared not to converge.
pub const RICCATI_MAX_ITERATIONS: usize = 100_000;

/// Relative change of `P` below which the iteration has converged.
pub const RICCATI_TOLERANCE: f64 = 1e-12;

/// Why no gain could be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GainError {
    /// A noise figure or period is not a finite positive number.
    #[error("noise figures and periods must be finite and positive")]
    NotPositive,
    /// The Riccati iteration did not reach its fixed point within its cap.
    #[error("the steady-state Kalman gain did not converge in {RICCATI_MAX_ITERATIONS} iterations")]
    NoConvergence,
}

/// The steady state of one axis's filter, f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyState {
    /// Position gain.
    pub kp: f64,
    /// Velocity gain, 1/s.
    pub kv: f64,
    /// Standard deviation of the innovation, m.
    pub innovation_sigma: f64,
    /// Covariance of `(p, v)` just after a fix, m^2, m^2/s, m^2/s^2.
    pub posterior: [[f64; 2]; 2],
}

/// The steady-state filter of one axis.
pub fn axis_gains(
    accel_noise_density: f64,
    fix_sigma_m: f64,
    fix_period_s: f64,
) -> Result<SteadyState, GainError> {
    let (q, r, t) = (accel_noise_density, fix_sigma_m, fix_period_s);
    if ![q, r, t].iter().all(|x| x.is_finite() && *x > 0.0) {
        return Err(GainError::NotPositive);
    }
    let q2 = q * q;
    let qm = [
        [q2 * t * t * t / 3.0, q2 * t * t / 2.0],
        [q2 * t * t / 2.0, q2 * t],
    ];
    let rr = r * r;
    // P is the prior covariance at a fix.
    let mut p = qm;
    for _ in 0..RICCATI_MAX_ITERATIONS {
        let s = p[0][0] + rr;
        let k = [p[0][0] / s, p[1][0] / s];
        // Posterior: (I - K H) P.
        let post = [
            [p[0][0] - k[0] * p[0][0], p[0][1] - k[0] * p[0][1]],
            [p[1][0] - k[1] * p[0][0], p[1][1] - k[1] * p[0][1]],
        ];
        // F post F^T + Q.
        let a = post[0][0] + t * (post[1][0] + post[0][1]) + t * t * post[1][1];
        let b = post[0][1] + t * post[1][1];
        let c = post[1][0] + t * post[1][1];
        let d = post[1][1];
        let next = [[a + qm[0][0], b + qm[0][1]], [c + qm[1][0], d + qm[1][1]]];
        let change = (0..2)
            .flat_map(|i| (0..2).map(move |j| (i, j)))
            .map(|(i, j)| (next[i][j] - p[i][j]).abs() / next[i][j].abs().max(f64::MIN_POSITIVE))
            .fold(0.0, f64::max);
        p = next;
        if !change.is_finite() {
            return Err(GainError::NoConvergence);
        }
        if change < RICCATI_TOLERANCE {
            let s = p[0][0] + rr;
            let (kp, kv) = (p[0][0] / s, p[1][0] / s);
            let posterior = [
                [p[0][0] - kp * p[0][0], p[0][1] - kp * p[0][1]],
                [p[1][0] - kv * p[0][0], p[1][1] - kv * p[0][1]],
            ];
            return Ok(SteadyState {
                kp,
                kv,
                innovation_sigma: s.sqrt(),
                posterior,
            });
        }
    }
    Err(GainError::NoConvergence)
}

/// [`axis_gains`] rounded for the runtime.
pub fn runtime_axis_gains(
    accel_noise_density: f64,
    fix_sigma_m: f64,
    fix_period_s: f64,
) -> Result<AxisGains, GainError> {
    let s = axis_gains(accel_noise_density, fix_sigma_m, fix_period_s)?;
    Ok(AxisGains {
        kp: s.kp as f32,
        kv: s.kv as f32,
        innovation_sigma: s.innovation_sigma as f32,
    })
}

/// The attitude filter's gains for a gyro of noise density `gyro_noise` (rad/s/sqrt(Hz)) and
/// an accelerometer of `accel_noise` (m/s^2/sqrt(Hz)), with the Earth field's declination
/// `declination_rad` and gravity `gravity`.
pub fn attitude_gains(
    gyro_noise: f64,
    accel_noise: f64,
    declination_rad: f64,
    gravity: f64,
) -> Result<AttitudeGains, GainError> {
    if ![gyro_noise, accel_noise, gravity]
        .iter()
        .all(|x| x.is_finite() && *x > 0.0)
        || !declination_rad.is_finite()
    {
        return Err(GainError::NotPositive);
    }
    let tilt_noise = accel_noise / gravity;
    let kp = (gyro_noise / tilt_noise).clamp(0.05, 5.0);
    Ok(AttitudeGains {
        kp: kp as f32,
        ki: (kp * kp / 4.0) as f32,
        mag_weight: 1.0,
        gravity: gravity as f32,
        accel_tolerance: 0.15,
        mag_reference: [
            declination_rad.cos() as f32,
            declination_rad.sin() as f32,
            0.0,
        ],
        max_bias: 0.2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gain_is_the_fixed_point_of_the_riccati_equation() {
        let SteadyState {
            kp,
            kv,
            innovation_sigma: s,
            ..
        } = axis_gains(0.05, 0.5, 0.1).expect("converges");
        assert!(kp > 0.0 && kp < 1.0 && kv > 0.0, "{kp} {kv}");
        // A more precise fix is trusted more.
        let precise = axis_gains(0.05, 0.05, 0.1).expect("converges");
        let (kp2, s2) = (precise.kp, precise.innovation_sigma);
        assert!(kp2 > kp && s2 < s);
        // The innovation is at least the fix noise.
        assert!(s >= 0.5);
        // The closed loop (I - K H) F is stable.
        let t = 0.1;
        let (a, b, c, d) = ((1.0 - kp), (1.0 - kp) * t, -kv, 1.0 - kv * t);
        let (tr, det): (f64, f64) = (a + d, a * d - b * c);
        let disc = tr * tr / 4.0 - det;
        let radius = if disc < 0.0 {
            det.sqrt()
        } else {
            tr.abs() / 2.0 + disc.sqrt()
        };
        assert!(radius < 1.0, "spectral radius {radius}");
    }

    #[test]
    fn bad_noise_figures_are_refused() {
        assert_eq!(
            axis_gains(0.0, 0.5, 0.1).err(),
            Some(GainError::NotPositive)
        );
        assert_eq!(
            axis_gains(0.05, f64::NAN, 0.1).err(),
            Some(GainError::NotPositive)
        );
        assert!(attitude_gains(-1.0, 0.1, 0.0, 9.8).is_err());
    }

    #[test]
    fn the_attitude_crossover_balances_gyro_and_accelerometer_noise() {
        // A typical MEMS IMU: 0.005 rad/s/sqrt(Hz) gyro, 0.004 m/s^2/sqrt(Hz) accelerometer.
        let g = attitude_gains(0.005, 0.004, 0.1, 9.80665).expect("gains");
        assert!((g.kp - 5.0).abs() < 1e-6, "clamped to 5 rad/s: {}", g.kp);
        let g = attitude_gains(0.002, 0.04, 0.0, 9.80665).expect("gains");
        assert!(
            (g.kp as f64 - 0.002 / (0.04 / 9.80665)).abs() < 1e-6,
            "{}",
            g.kp
        );
        assert!((g.ki - g.kp * g.kp / 4.0).abs() < 1e-6);
    }
}
