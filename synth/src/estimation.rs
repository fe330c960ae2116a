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
//! `sigma_tilt = accel noise density / g`), clamped to 0.05 to [`MAX_CROSSOVER`] rad/s; `k_I =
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

/// The steady state of one axis's filter for fixes of position and velocity, f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocitySteadyState {
    /// `(p, v, b)` gains on the position innovation.
    pub position: [f64; 3],
    /// `(p, v, b)` gains on the velocity innovation.
    pub velocity: [f64; 3],
    /// Standard deviations of the position (m) and velocity (m/s) innovations.
    pub innovation_sigma: [f64; 2],
    /// Covariance of `(p, v, b)` just after a fix.
    pub posterior: [[f64; 3]; 3],
}

/// The process of one axis over a fix period `t`: transition `F` and covariance `Q`.
fn axis_process(q: f64, qb: f64, t: f64) -> (nalgebra::Matrix3<f64>, nalgebra::Matrix3<f64>) {
    use nalgebra::Matrix3;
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
    (f, accel + bias)
}

/// A steady state: the prior covariance at a fix, the gain and the innovation covariance.
type Steady = (
    nalgebra::Matrix3<f64>,
    nalgebra::DMatrix<f64>,
    nalgebra::DMatrix<f64>,
);

/// The fixed point of the Riccati iteration for measurements `h` (rows of `(p, v, b)`) with
/// noise variances `r`: the prior covariance at a fix, its gain and innovation covariance.
fn steady_prior(
    f: &nalgebra::Matrix3<f64>,
    qm: &nalgebra::Matrix3<f64>,
    h: &nalgebra::DMatrix<f64>,
    r: &nalgebra::DMatrix<f64>,
) -> Result<Steady, GainError> {
    use nalgebra::{DMatrix, Matrix3};
    let to_d = |m: &Matrix3<f64>| DMatrix::from_fn(3, 3, |i, j| m[(i, j)]);
    let gain = |p: &Matrix3<f64>| -> Option<(DMatrix<f64>, DMatrix<f64>)> {
        let pd = to_d(p);
        let s = h * &pd * h.transpose() + r;
        let inv = s.clone().try_inverse()?;
        Some((&pd * h.transpose() * inv, s))
    };
    let mut p = *qm;
    for _ in 0..RICCATI_MAX_ITERATIONS {
        let (k, _) = gain(&p).ok_or(GainError::NoConvergence)?;
        let post = to_d(&p) - &k * h * to_d(&p);
        let post = Matrix3::from_fn(|i, j| post[(i, j)]);
        let next = f * post * f.transpose() + qm;
        let change = (next - p).abs().max() / next.abs().max().max(f64::MIN_POSITIVE);
        p = next;
        if !change.is_finite() {
            return Err(GainError::NoConvergence);
        }
        if change < RICCATI_TOLERANCE {
            let (k, s) = gain(&p).ok_or(GainError::NoConvergence)?;
            return Ok((p, k, s));
        }
    }
    Err(GainError::NoConvergence)
}

fn posterior(
    p: &nalgebra::Matrix3<f64>,
    k: &nalgebra::DMatrix<f64>,
    h: &nalgebra::DMatrix<f64>,
) -> [[f64; 3]; 3] {
    let pd = nalgebra::DMatrix::from_fn(3, 3, |i, j| p[(i, j)]);
    let post = &pd - k * h * &pd;
    std::array::from_fn(|i| std::array::from_fn(|j| post[(i, j)]))
}

fn all_positive(values: &[f64]) -> bool {
    values.iter().all(|x| x.is_finite() && *x > 0.0)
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
    let (q, qb, r, t) = (
        accel_noise_density,
        bias_walk_density,
        fix_sigma_m,
        fix_period_s,
    );
    if !all_positive(&[q, qb, r, t]) {
        return Err(GainError::NotPositive);
    }
    let (f, qm) = axis_process(q, qb, t);
    let h = nalgebra::DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    let rm = nalgebra::DMatrix::from_element(1, 1, r * r);
    let (p, k, s) = steady_prior(&f, &qm, &h, &rm)?;
    Ok(SteadyState {
        kp: k[(0, 0)],
        kv: k[(1, 0)],
        kb: k[(2, 0)],
        innovation_sigma: s[(0, 0)].sqrt(),
        posterior: posterior(&p, &k, &h),
    })
}

/// [`axis_gains`] for fixes that also measure velocity with standard deviation
/// `velocity_sigma_m_s`.
pub fn axis_gains_with_velocity(
    accel_noise_density: f64,
    bias_walk_density: f64,
    fix_sigma_m: f64,
    velocity_sigma_m_s: f64,
    fix_period_s: f64,
) -> Result<VelocitySteadyState, GainError> {
    let (q, qb, r, rv, t) = (
        accel_noise_density,
        bias_walk_density,
        fix_sigma_m,
        velocity_sigma_m_s,
        fix_period_s,
    );
    if !all_positive(&[q, qb, r, rv, t]) {
        return Err(GainError::NotPositive);
    }
    let (f, qm) = axis_process(q, qb, t);
    let h = nalgebra::DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let rm = nalgebra::DMatrix::from_row_slice(2, 2, &[r * r, 0.0, 0.0, rv * rv]);
    let (p, k, s) = steady_prior(&f, &qm, &h, &rm)?;
    Ok(VelocitySteadyState {
        position: std::array::from_fn(|i| k[(i, 0)]),
        velocity: std::array::from_fn(|i| k[(i, 1)]),
        innovation_sigma: [s[(0, 0)].sqrt(), s[(1, 1)].sqrt()],
        posterior: posterior(&p, &k, &h),
    })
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
    let kp = crossover(gyro_noise, tilt_noise);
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
        attitude_kp: 0.0,
        attitude_ki: 0.0,
        history_period_s: 0.001,
        aided_accel_weight: AIDED_ACCEL_WEIGHT as f32,
        aided_bias_rate: AIDED_BIAS_RATE as f32,
    })
}

/// The accelerometer's weight in the attitude filter while position fixes correct the tilt
/// (GNSS): enough to keep its quiet, high-rate gravity reference in hover, small enough that
/// a manoeuvre's acceleration (its gravity direction wrong by `a / g`) moves the estimate
/// little before the fixes' tilt corrections take it back.
pub const AIDED_ACCEL_WEIGHT: f64 = 0.02;

/// Rate at which the fixes' tilt corrections estimate the gyro bias, 1/s: a bias error decays
/// with a 5 s time constant, slower than the position filter's bias estimate settles (0.05
/// and 0.5 both flew worse).
pub const AIDED_BIAS_RATE: f64 = 0.2;

/// Random walk of the accelerometer bias state of the position filter, m/s^3/sqrt(Hz). The
/// state carries more than the part's own in-run instability (some 0.002): its horizontal
/// part is the attitude's tilt error seen through gravity (handed to the attitude filter at
/// every fix), which drifts with the gyro's bias residual. The figure is chosen by flight
/// (hexa_x on the default sensors, hover, step and helix, 4 seeds each): 0.01 tracked the
/// tilt too slowly (0.58 deg RMS of attitude error in hover against 0.43), 0.06 and more let
/// the fixes' noise into it.
pub const ACCEL_BIAS_WALK: f64 = 0.03;

/// Smallest noise density the gains are computed for (a noise-free simulation would otherwise
/// ask for infinite trust), per sqrt(Hz).
pub const NOISE_FLOOR_DENSITY: f64 = 1e-5;

/// Acceleration noise density the position filter is designed for at least, m/s^2/sqrt(Hz):
/// in flight the specific force it integrates is rotated by an estimated attitude, whose error
/// (tenths of a degree, slow) acts as acceleration noise far above the accelerometer's own.
pub const POSITION_ACCEL_DENSITY: f64 = 0.02;

/// Innovations beyond this many standard deviations are rejected: a 5-sigma gate passes
/// all but one honest fix in 1.7 million and stops a GNSS jump of metres.
pub const GATE_SIGMA: f64 = 5.0;

/// Largest crossover of the attitude filter's corrections, rad/s.
pub const MAX_CROSSOVER: f64 = 20.0;

/// The crossover between integrating a gyro of noise density `gyro` (rad/s/sqrt(Hz)) and a
/// direction measured with angle noise density `angle` (rad/sqrt(Hz)): where their densities
/// meet, clamped to 0.05 rad/s and [`MAX_CROSSOVER`].
fn crossover(gyro: f64, angle: f64) -> f64 {
    (gyro / angle).clamp(0.05, MAX_CROSSOVER)
}

/// The estimator's configuration for `sensors` under `gravity` (m/s^2): the gains the
/// generated crate emits and the simulator's flights on estimates use.
pub fn config_for(
    sensors: &crate::spec::sensors::Sensors,
    gravity: f64,
) -> Result<rotorgen_runtime::estimation::EstimatorConfig, GainError> {
    use rotorgen_runtime::estimation::attitude::ATTITUDE_HISTORY;
    use rotorgen_runtime::estimation::position::{HISTORY, PositionGains, VelocityFixGains};
    if !all_positive(&[sensors.imu_rate_hz, gravity]) {
        return Err(GainError::NotPositive);
    }
    let imu_period = 1.0 / sensors.imu_rate_hz;
    let gyro = sensors.gyro_noise_density.max(NOISE_FLOOR_DENSITY);
    let accel = sensors.accel_noise_density.max(NOISE_FLOOR_DENSITY);
    let declination = sensors.magnetometer.map_or(0.0, |m| m.declination_rad);
    let mut attitude = attitude_gains(gyro, accel, declination, gravity)?;
    if sensors.magnetometer.is_none() {
        attitude.mag_weight = 0.0;
    }
    let off = AxisGains {
        kp: 0.0,
        kv: 0.0,
        kb: 0.0,
        innovation_sigma: 1.0,
    };
    let no_velocity = VelocityFixGains {
        position: [0.0; 3],
        velocity: [0.0; 3],
        position_sigma: 1.0,
        velocity_sigma: 0.0,
    };
    let flown = accel.max(POSITION_ACCEL_DENSITY);
    let mut position = PositionGains {
        horizontal: off,
        vertical: off,
        horizontal_velocity: no_velocity,
        vertical_velocity: no_velocity,
        baro: off,
        gate_sigma: GATE_SIGMA as f32,
        history_period_s: imu_period as f32,
        // At most an IMU period: no smoothing, until a source sets it below.
        output_smoothing_s: imu_period as f32,
        gravity: gravity as f32,
    };
    if let Some(p) = &sensors.position {
        let period = 1.0 / p.rate_hz;
        let (h, v) = (p.horizontal_noise_m, p.vertical_noise_m);
        position.horizontal = runtime_axis_gains(flown, ACCEL_BIAS_WALK, h, period)?;
        position.vertical = runtime_axis_gains(flown, ACCEL_BIAS_WALK, v, period)?;
        if let Some(sv) = p.velocity_noise_m_s {
            let with = |sigma: f64| -> Result<VelocityFixGains, GainError> {
                let st = axis_gains_with_velocity(flown, ACCEL_BIAS_WALK, sigma, sv, period)?;
                Ok(VelocityFixGains {
                    position: st.position.map(|x| x as f32),
                    velocity: st.velocity.map(|x| x as f32),
                    position_sigma: st.innovation_sigma[0] as f32,
                    velocity_sigma: st.innovation_sigma[1] as f32,
                })
            };
            position.horizontal_velocity = with(h)?;
            position.vertical_velocity = with(v)?;
        }
        if let Some(sa) = p.attitude_noise_rad {
            let kp = crossover(gyro, sa * period.sqrt());
            attitude.attitude_kp = kp as f32;
            attitude.attitude_ki = (kp * kp / 4.0) as f32;
        }
        // The histories must reach back past the latency with room to spare.
        position.history_period_s = (2.0 * p.latency_s / HISTORY as f64).max(imu_period) as f32;
        attitude.history_period_s =
            (2.0 * p.latency_s / ATTITUDE_HISTORY as f64).max(imu_period) as f32;
    }
    if let Some(b) = &sensors.barometer {
        position.baro = runtime_axis_gains(flown, ACCEL_BIAS_WALK, b.noise_m, 1.0 / b.rate_hz)?;
    }
    // Where fixes or a barometer correct the position, the corrections reach the controller
    // over the output's time constant (never faster than the IMU predicts).
    if sensors.position.is_some() || sensors.barometer.is_some() {
        let smoothing = f64::from(rotorgen_runtime::estimation::position::OUTPUT_SMOOTHING_S);
        position.output_smoothing_s = smoothing.max(imu_period) as f32;
    }
    // Five time constants of the bias loop s^2 + k_P s + k_P^2 / 4 (a double pole at k_P / 2).
    let kp = f64::from(attitude.kp);
    Ok(rotorgen_runtime::estimation::EstimatorConfig {
        attitude,
        position,
        imu_period_s: imu_period as f32,
        bias_settle_s: (10.0 / kp) as f32,
    })
}

/// The covariance of a horizontal axis's `(position, velocity)` estimate the position filter
/// is designed for, just after a fix was applied (the posterior at the fix's time brought
/// forward over its latency): what the normalised estimation error squared is measured
/// against. `None` without a position source.
pub fn horizontal_covariance_after_fix(
    sensors: &crate::spec::sensors::Sensors,
) -> Result<Option<[[f64; 2]; 2]>, GainError> {
    let Some(p) = &sensors.position else {
        return Ok(None);
    };
    let flown = sensors
        .accel_noise_density
        .max(NOISE_FLOOR_DENSITY)
        .max(POSITION_ACCEL_DENSITY);
    let period = 1.0 / p.rate_hz;
    let post = match p.velocity_noise_m_s {
        Some(sv) => {
            axis_gains_with_velocity(flown, ACCEL_BIAS_WALK, p.horizontal_noise_m, sv, period)?
                .posterior
        }
        None => axis_gains(flown, ACCEL_BIAS_WALK, p.horizontal_noise_m, period)?.posterior,
    };
    let (f, q) = axis_process(flown, ACCEL_BIAS_WALK, p.latency_s);
    let post = nalgebra::Matrix3::from_fn(|i, j| post[i][j]);
    let c = f * post * f.transpose() + q;
    Ok(Some([[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]]))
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
        // A very noisy gyro next to a quiet accelerometer: clamped.
        let g = attitude_gains(0.05, 0.004, 0.1, 9.80665).expect("gains");
        assert!(
            (f64::from(g.kp) - MAX_CROSSOVER).abs() < 1e-6,
            "clamped to {MAX_CROSSOVER} rad/s: {}",
            g.kp
        );
        let g = attitude_gains(0.002, 0.04, 0.0, 9.80665).expect("gains");
        assert!(
            (g.kp as f64 - 0.002 / (0.04 / 9.80665)).abs() < 1e-6,
            "{}",
            g.kp
        );
        assert!((g.ki - g.kp * g.kp / 4.0).abs() < 1e-6);
    }
}
