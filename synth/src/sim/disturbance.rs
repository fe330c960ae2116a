//! What the world does to the vehicle besides gravity, and what its sensors get wrong: all
//! random parts drawn from a seeded ChaCha8 generator so a run is reproducible from its seed.

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::{Environment, State};

/// One disturbance. Several add up.
#[derive(Debug, Clone, PartialEq)]
pub enum Disturbance {
    /// Constant wind (air velocity), world NED, m/s.
    ConstantWind(Vector3<f64>),
    /// Force `amplitude * sin(omega t)` on each world axis, N: seed 003's wind is
    /// `amplitude = [0.5, 0.5, 0.5]`, `omega = 1`.
    SinusoidalForce {
        /// Per-axis amplitude, N.
        amplitude: Vector3<f64>,
        /// Angular frequency, rad/s.
        omega: f64,
    },
    /// Wind (air velocity) `amplitude_k sin(2 pi t / period_k)` on each world axis k, m/s.
    SinusoidalWind {
        /// Per-axis amplitude, m/s.
        amplitude: Vector3<f64>,
        /// Per-axis period, s.
        period: Vector3<f64>,
    },
    /// Seed 004's rate-loop disturbance, an angular acceleration (rad/s^2) on the body rates:
    /// `[0.5 cos(r), 0.5 sin(0.4 t), 0.5 cos(p) + 0.3]` with `p`, `r` the body roll and yaw rates.
    Seed004RateDisturbance,
    /// A `(1 - cos)` gust of wind: `peak (1 - cos(2 pi (t - start) / duration)) / 2` during
    /// `[start, start + duration]`, world NED, m/s.
    Gust {
        /// Start time, s.
        start: f64,
        /// Duration, s.
        duration: f64,
        /// Peak air velocity, m/s.
        peak: Vector3<f64>,
    },
    /// Dryden-type turbulence: each world axis of the wind is white noise through the first-order
    /// Dryden shaping filter `sigma sqrt(2 L / (pi V)) / (1 + (L / V) s)` (the low-altitude
    /// translational approximation), sampled at the simulation step.
    Dryden {
        /// Turbulence intensity, m/s (RMS wind).
        sigma: f64,
        /// Scale length, m.
        length: f64,
        /// Airspeed the turbulence is convected at, m/s.
        airspeed: f64,
    },
}

/// Sensor errors (seed 002): white noise and constant biases, standard deviations per axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorErrors {
    /// Gyro white noise, rad/s.
    pub gyro_noise: f64,
    /// Gyro bias, rad/s (drawn once per run with this standard deviation).
    pub gyro_bias: f64,
    /// Accelerometer white noise, m/s^2.
    pub accel_noise: f64,
    /// Accelerometer bias, m/s^2.
    pub accel_bias: f64,
    /// Position estimate error, m (standard deviation).
    pub position_noise: f64,
    /// Velocity estimate error, m/s (standard deviation).
    pub velocity_noise: f64,
    /// Correlation time of the position and velocity errors, s: they come from a state
    /// estimator, which smooths, so they are first-order Gauss-Markov processes rather than
    /// white noise (0 makes them white).
    pub estimate_correlation_s: f64,
}

impl SensorErrors {
    /// Typical consumer-grade errors: gyro 0.005 rad/s noise and 0.002 rad/s bias, accelerometer
    /// 0.05 m/s^2 noise and 0.05 m/s^2 bias, position 0.01 m and velocity 0.02 m/s estimate
    /// errors correlated over 0.1 s.
    pub fn typical() -> Self {
        Self {
            gyro_noise: 0.005,
            gyro_bias: 0.002,
            accel_noise: 0.05,
            accel_bias: 0.05,
            position_noise: 0.01,
            velocity_noise: 0.02,
            estimate_correlation_s: 0.1,
        }
    }
}

impl SensorErrors {
    /// The IMU of `sensors` sampled every `period` s (white noise of a density `D` has
    /// standard deviation `D / sqrt(period)` per sample), with the state-estimate errors of
    /// [`SensorErrors::typical`] (used only by flights on the true state).
    pub fn from_sensors(sensors: &crate::spec::sensors::Sensors, period: f64) -> Self {
        let per_sample = 1.0 / period.max(1e-9).sqrt();
        Self {
            gyro_noise: sensors.gyro_noise_density * per_sample,
            gyro_bias: sensors.gyro_bias,
            accel_noise: sensors.accel_noise_density * per_sample,
            accel_bias: sensors.accel_bias,
            ..Self::typical()
        }
    }
}

fn gaussian3(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    if sigma <= 0.0 {
        return Vector3::zeros();
    }
    let mut draw = || {
        let z: f64 = StandardNormal.sample(rng);
        z * sigma
    };
    Vector3::new(draw(), draw(), draw())
}

/// The evolving part of the disturbances (turbulence filter states).
#[derive(Debug, Clone)]
pub struct DisturbanceState {
    turbulence: Vec<Vector3<f64>>,
}

impl DisturbanceState {
    /// Zero initial turbulence.
    pub fn new(disturbances: &[Disturbance]) -> Self {
        Self {
            turbulence: vec![Vector3::zeros(); disturbances.len()],
        }
    }

    /// Advances the turbulence filters by `h` seconds.
    pub fn advance(&mut self, disturbances: &[Disturbance], h: f64, rng: &mut ChaCha8Rng) {
        for (d, w) in disturbances.iter().zip(self.turbulence.iter_mut()) {
            if let Disturbance::Dryden {
                sigma,
                length,
                airspeed,
            } = d
            {
                // Exact discretisation of dw = (-w + sigma sqrt(2 tau) xi) / tau with
                // tau = L / V, whose stationary standard deviation is sigma.
                let tau = (length / airspeed.max(1e-3)).max(1e-6);
                let phi = (-h / tau).exp();
                let noise = gaussian3(rng, sigma * (1.0 - phi * phi).sqrt());
                *w = *w * phi + noise;
            }
        }
    }

    /// Whether [`DisturbanceState::environment`] reads its state argument for `disturbances`
    /// (only seed 004's rate disturbance does: it acts on the body rates); otherwise it is a
    /// function of time and of this held state alone.
    pub fn reads_state(disturbances: &[Disturbance]) -> bool {
        disturbances
            .iter()
            .any(|d| matches!(d, Disturbance::Seed004RateDisturbance))
    }

    /// The environment at time `t` and state `state`.
    pub fn environment(&self, disturbances: &[Disturbance], t: f64, state: &State) -> Environment {
        let mut env = Environment::default();
        for (d, turbulence) in disturbances.iter().zip(&self.turbulence) {
            match d {
                Disturbance::ConstantWind(w) => env.wind += w,
                Disturbance::SinusoidalForce { amplitude, omega } => {
                    env.force += amplitude * (omega * t).sin()
                }
                Disturbance::SinusoidalWind { amplitude, period } => {
                    for k in 0..3 {
                        if period[k] > 0.0 {
                            env.wind[k] +=
                                amplitude[k] * (std::f64::consts::TAU * t / period[k]).sin();
                        }
                    }
                }
                Disturbance::Seed004RateDisturbance => {
                    let (p, r) = (state.angular_velocity.x, state.angular_velocity.z);
                    env.angular_acceleration +=
                        Vector3::new(0.5 * r.cos(), 0.5 * (0.4 * t).sin(), 0.5 * p.cos() + 0.3);
                }
                Disturbance::Gust {
                    start,
                    duration,
                    peak,
                } => {
                    if t >= *start && t <= start + duration && *duration > 0.0 {
                        let phase = 2.0 * std::f64::consts::PI * (t - start) / duration;
                        env.wind += peak * (0.5 * (1.0 - phase.cos()));
                    }
                }
                Disturbance::Dryden { .. } => env.wind += turbulence,
            }
        }
        env
    }
}

/// Per-run sensor biases, drawn once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorBiases {
    /// Gyro bias, rad/s.
    pub gyro: Vector3<f64>,
    /// Accelerometer bias, m/s^2.
    pub accel: Vector3<f64>,
}

impl SensorBiases {
    /// Draws the biases.
    pub fn draw(errors: &SensorErrors, rng: &mut ChaCha8Rng) -> Self {
        Self {
            gyro: gaussian3(rng, errors.gyro_bias),
            accel: gaussian3(rng, errors.accel_bias),
        }
    }
}

/// The per-step decay of the estimate errors' Gauss-Markov processes for one flight's sensor
/// errors and step: constant over a flight, so computed once rather than an exponential a
/// tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseDecay {
    /// `exp(-dt / correlation)` (0 without correlation).
    phi: f64,
    /// The innovation's scale `sqrt(1 - phi^2)`, which keeps the stationary standard
    /// deviation at sigma whatever `phi`.
    keep: f64,
}

impl NoiseDecay {
    /// The decay of `errors`' processes over steps of `dt` s.
    pub fn new(errors: &SensorErrors, dt: f64) -> Self {
        let phi = if errors.estimate_correlation_s > 0.0 {
            (-dt / errors.estimate_correlation_s).exp()
        } else {
            0.0
        };
        Self {
            phi,
            keep: (1.0 - phi * phi).max(0.0).sqrt(),
        }
    }
}

/// Draws white noise for one measurement, one step of `decay` after the previous one:
/// (position, velocity, gyro, accelerometer).
pub fn measurement_noise(
    errors: &SensorErrors,
    rng: &mut ChaCha8Rng,
    estimate: &mut EstimateError,
    decay: &NoiseDecay,
) -> [Vector3<f64>; 4] {
    let NoiseDecay { phi, keep } = *decay;
    estimate.position = estimate.position * phi + gaussian3(rng, errors.position_noise * keep);
    estimate.velocity = estimate.velocity * phi + gaussian3(rng, errors.velocity_noise * keep);
    [
        estimate.position,
        estimate.velocity,
        gaussian3(rng, errors.gyro_noise),
        gaussian3(rng, errors.accel_noise),
    ]
}

/// The current position and velocity estimate errors (state of their Gauss-Markov processes).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimateError {
    /// Position error, m.
    pub position: Vector3<f64>,
    /// Velocity error, m/s.
    pub velocity: Vector3<f64>,
}

/// A uniformly distributed factor in `[1 - spread, 1 + spread]`.
pub fn spread_factor(rng: &mut ChaCha8Rng, spread: f64) -> f64 {
    if spread <= 0.0 {
        1.0
    } else {
        1.0 + rng.random_range(-spread..=spread)
    }
}
