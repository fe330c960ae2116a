//! The estimator's gains, computed offline in f64 from the sensors' noise figures and rates (as
//! the controller's are from the airframe), for the runtime's `estimation` filters.
//!
//! Position: per axis the steady-state Kalman filter on `x = (p, v, b)` (`b` the accelerometer's
//! bias, which the prediction subtracts), sampled at the fix period `T`:
//!
//! ```text
//! F = [1 T -T^2/2; 0 1 -T; 0 0 1],  H = [1 0 0],  R = sigma^2
//! Q = q^2 [T^3/3 T^2/2 0; T^2/2 T 0; 0 0 0]
//!   + qb^2 [T^5/20 T^4/8 -T^3/6; T^4/8 T^3/3 -T^2/2; -T^3/6 -T^2/2 T]
//! P = F (P - P H^T (H P H^T + R)^-1 H P) F^T + Q        (iterated to its fixed point)
//! K = P H^T / (H P H^T + R),  S = H P H^T + R
//! ```
//!
//! with `q` the accelerometer's noise density (m/s^2/sqrt(Hz)), `qb` its bias random walk
//! (m/s^3/sqrt(Hz)) and `sigma` the fix's standard deviation (m). `K` is the runtime's
//! `(kp, kv, kb)`, `sqrt(S)` its gate unit.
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
    /// Accelerometer-bias gain, 1/s^2.
    pub kb: f64,
    /// Standard deviation of the innovation, m.
    pub innovation_sigma: f64,
    /// Covariance of `(p, v, b)` just after a fix.
    pub posterior: [[f64; 3]; 3],
}

/// The steady-state filter of one axis on `(p, v, b)`: `accel_noise_density` (m/s^2/sqrt(Hz))
/// drives the velocity, `bias_walk_density` (m/s^3/sqrt(Hz), > 0) the accelerometer bias,
/// `fix_sigma_m` is the measurement's standard deviation and `fix_period_s` its period.
pub fn axis_gains(
    accel_noise_density: f64,
    bias_walk_density: f64,
    fix_sigma_m: f64,
    fix_period_s: f64,
) -> Result<SteadyState, GainError> {
    use nalgebra::{Matrix3, RowVector3, Vector3};
    let (q, qb, r, t) = (
        accel_noise_density,
        bias_walk_density,
        fix_sigma_m,
        fix_period_s,
    );
    if ![q, qb, r, t].iter().all(|x| x.is_finite() && *x > 0.0) {
        return Err(GainError::NotPositive);
    }
    let f = Matrix3::new(1.0, t, -t * t / 2.0, 0.0, 1.0, -t, 0.0, 0.0, 1.0);
    let (t2, t3, t4, t5) = (t * t, t * t * t, t.powi(4), t.powi(5));
    let accel = Matrix3::new(t3 / 3.0, t2 / 2.0, 0.0, t2 / 2.0, t, 0.0, 0.0, 0.0, 0.0) * (q * q);
    let bias = Matrix3::new(
        t5 / 20.0,
        t4 / 8.0,
        -t3 / 6.0,
        t4 / 8.0,
        t3 / 3.0,
        -t2 / 2.0,
        -t3 / 6.0,
        -t2 / 2.0,
        t,
    ) * (qb * qb);
    let qm = accel + bias;
    let h = RowVector3::new(1.0, 0.0, 0.0);
    let rr = r * r;
    // P is the prior covariance at a fix.
    let mut p = qm;
    for _ in 0..RICCATI_MAX_ITERATIONS {
        let s = p[(0, 0)] + rr;
        let k: Vector3<f64> = p.column(0) / s;
        let post = p - k * (h * p);
        let next = f * post * f.transpose() + qm;
        let change = (next - p).abs().max() / next.abs().max().max(f64::MIN_POSITIVE);
        p = next;
        if !change.is_finite() {
            return Err(GainError::NoConvergence);
        }
        if change < RICCATI_TOLERANCE {
            let s = p[(0, 0)] + rr;
            let k: Vector3<f64> = p.column(0) / s;
            let post = p - k * (h * p);
            return Ok(SteadyState {
                kp: k[0],
                kv: k[1],
                kb: k[2],
                innovation_sigma: s.sqrt(),
                posterior: std::array::from_fn(|i| std::array::from_fn(|j| post[(i, j)])),
            });
        }
    }
    Err(GainError::NoConvergence)
}

/// [`axis_gains`] rounded for the runtime.
pub fn runtime_axis_gains(
    accel_noise_density: f64,
    bias_walk_density: f64,
    fix_sigma_m: f64,
    fix_period_s: f64,
) -> Result<AxisGains, GainError> {
    let s = axis_gains(
        accel_noise_density,
        bias_walk_density,
        fix_sigma_m,
        fix_period_s,
    )?;
    Ok(AxisGains {
        kp: s.kp as f32,
        kv: s.kv as f32,
        kb: s.kb as f32,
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

/// Everything the vehicle's estimators need, computed for one sensor suite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorGains {
    /// The attitude filter's.
    pub attitude: AttitudeGains,
    /// The position filter's.
    pub position: rotorgen_runtime::estimation::position::PositionGains,
}

/// Random walk of the accelerometer's bias assumed by the position filter, m/s^3/sqrt(Hz): a
/// consumer MEMS part's in-run bias instability, slow next to the fixes.
pub const ACCEL_BIAS_WALK: f64 = 0.002;

/// Smallest noise density the gains are computed for (a noise-free simulation would otherwise
/// ask for infinite trust), per sqrt(Hz).
pub const NOISE_FLOOR_DENSITY: f64 = 1e-5;

/// Acceleration noise density the position filter is designed for at least, m/s^2/sqrt(Hz):
/// in flight the specific force it integrates is rotated by an estimated attitude, whose error
/// (tenths of a degree, slow) acts as acceleration noise far above the accelerometer's own.
pub const POSITION_ACCEL_DENSITY: f64 = 0.01;

/// The gains for an IMU with `imu` errors sampled every `period` s and the sensors of `suite`,
/// under `gravity`.
pub fn gains_for(
    imu: &crate::sim::SensorErrors,
    suite: &crate::sim::sensors::SensorSuite,
    period: f64,
    gravity: f64,
) -> Result<EstimatorGains, GainError> {
    if !(period.is_finite() && period > 0.0) {
        return Err(GainError::NotPositive);
    }
    let density = |sigma: f64| (sigma * period.sqrt()).max(NOISE_FLOOR_DENSITY);
    let (gyro, accel) = (density(imu.gyro_noise), density(imu.accel_noise));
    let declination = suite.magnetometer.map_or(0.0, |m| m.declination_rad);
    let mut attitude = attitude_gains(gyro, accel, declination, gravity)?;
    if suite.magnetometer.is_none() {
        attitude.mag_weight = 0.0;
    }
    let off = AxisGains {
        kp: 0.0,
        kv: 0.0,
        kb: 0.0,
        innovation_sigma: 1.0,
    };
    let flown = accel.max(POSITION_ACCEL_DENSITY);
    let (horizontal, vertical, latency) = match suite.position.figures() {
        Some((rate, latency, h, v)) if rate > 0.0 => (
            runtime_axis_gains(flown, ACCEL_BIAS_WALK, h.max(1e-4), 1.0 / rate)?,
            runtime_axis_gains(flown, ACCEL_BIAS_WALK, v.max(1e-4), 1.0 / rate)?,
            latency,
        ),
        _ => (off, off, 0.0),
    };
    let baro = match &suite.barometer {
        Some(b) if b.rate_hz > 0.0 => {
            runtime_axis_gains(flown, ACCEL_BIAS_WALK, b.noise_m.max(1e-3), 1.0 / b.rate_hz)?
        }
        _ => off,
    };
    // The history must reach back past the latency with room to spare.
    let history_period_s =
        (2.0 * latency / rotorgen_runtime::estimation::position::HISTORY as f64).max(period);
    Ok(EstimatorGains {
        attitude,
        position: rotorgen_runtime::estimation::position::PositionGains {
            horizontal,
            vertical,
            baro,
            gate_sigma: 5.0,
            history_period_s: history_period_s as f32,
            gravity: gravity as f32,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gain_is_the_fixed_point_of_the_riccati_equation() {
        let st = axis_gains(0.05, 0.001, 0.5, 0.1).expect("converges");
        assert!(st.kp > 0.0 && st.kp < 1.0 && st.kv > 0.0, "{st:?}");
        // The bias state pulls the opposite way to the velocity (it is subtracted).
        assert!(st.kb < 0.0, "{st:?}");
        // A more precise fix is trusted more.
        let precise = axis_gains(0.05, 0.001, 0.05, 0.1).expect("converges");
        assert!(precise.kp > st.kp && precise.innovation_sigma < st.innovation_sigma);
        assert!(st.innovation_sigma >= 0.5);
        // The closed loop (I - K H) F is stable.
        let t = 0.1;
        let f = nalgebra::Matrix3::new(1.0, t, -t * t / 2.0, 0.0, 1.0, -t, 0.0, 0.0, 1.0);
        let k = nalgebra::Vector3::new(st.kp, st.kv, st.kb);
        let h = nalgebra::RowVector3::new(1.0, 0.0, 0.0);
        let a = (nalgebra::Matrix3::identity() - k * h) * f;
        let radius =
            crate::numerics::eigenvalues(&nalgebra::DMatrix::from_fn(3, 3, |i, j| a[(i, j)]))
                .expect("eigenvalues")[0]
                .norm();
        assert!(radius < 1.0, "spectral radius {radius}");
    }

    #[test]
    fn bad_noise_figures_are_refused() {
        for (q, qb, r, t) in [
            (0.0, 1e-3, 0.5, 0.1),
            (0.05, 1e-3, f64::NAN, 0.1),
            (0.05, 0.0, 0.5, 0.1),
        ] {
            assert_eq!(axis_gains(q, qb, r, t).err(), Some(GainError::NotPositive));
        }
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
