//! The sensors an estimator needs beyond the IMU (whose noise and bias are [`SensorErrors`]):
//! a magnetometer, a slow and late position source (GNSS or motion capture) and a barometer,
//! each computed from the true state, sampled at its own rate with its own delay, seeded.
//!
//! They draw from a random stream of their own (seeded from the scenario's seed), so adding
//! them changed no existing run: the flights on the true state draw exactly what they drew
//! before.
//!
//! [`SensorErrors`]: super::SensorErrors

use nalgebra::{UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// A magnetometer: the Earth's field (unit length) in the body frame, with a constant
/// hard-iron offset and white noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Magnetometer {
    /// Declination, rad (east of true north positive).
    pub declination_rad: f64,
    /// Inclination, rad (below the horizon positive).
    pub inclination_rad: f64,
    /// White noise per axis, in units of the field's magnitude.
    pub noise: f64,
    /// Constant offset, body frame, in units of the field's magnitude.
    pub hard_iron: Vector3<f64>,
}

impl Magnetometer {
    /// The Earth's field direction in world NED.
    pub fn field_ned(&self) -> Vector3<f64> {
        let (si, ci) = self.inclination_rad.sin_cos();
        let (sd, cd) = self.declination_rad.sin_cos();
        Vector3::new(ci * cd, ci * sd, si)
    }
}

/// Where the position fixes come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PositionSource {
    /// No position source: dead reckoning (and the barometer for height).
    None,
    /// Satellite navigation: position with separate horizontal and vertical noise.
    Gnss {
        /// Fixes per second.
        rate_hz: f64,
        /// Age of a fix when it arrives, s.
        latency_s: f64,
        /// Standard deviation, north and east, m.
        horizontal_sigma_m: f64,
        /// Standard deviation, down, m.
        vertical_sigma_m: f64,
    },
    /// Motion capture: position (and the attitude, not used here), precise and fast.
    Mocap {
        /// Fixes per second.
        rate_hz: f64,
        /// Age of a fix when it arrives, s.
        latency_s: f64,
        /// Standard deviation per axis, m.
        sigma_m: f64,
    },
}

impl PositionSource {
    /// `(rate, latency, horizontal sigma, vertical sigma)`, or `None` without a source.
    pub fn figures(&self) -> Option<(f64, f64, f64, f64)> {
        match *self {
            Self::None => None,
            Self::Gnss {
                rate_hz,
                latency_s,
                horizontal_sigma_m,
                vertical_sigma_m,
            } => Some((rate_hz, latency_s, horizontal_sigma_m, vertical_sigma_m)),
            Self::Mocap {
                rate_hz,
                latency_s,
                sigma_m,
            } => Some((rate_hz, latency_s, sigma_m, sigma_m)),
        }
    }
}

/// A barometer: height above the start with white noise and a slow drift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Barometer {
    /// Samples per second.
    pub rate_hz: f64,
    /// White noise, m.
    pub noise_m: f64,
    /// Drift, m/s.
    pub drift_m_s: f64,
}

/// The sensors beyond the IMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSuite {
    /// The magnetometer, if fitted.
    pub magnetometer: Option<Magnetometer>,
    /// The position source.
    pub position: PositionSource,
    /// The barometer, if fitted.
    pub barometer: Option<Barometer>,
}

impl Default for SensorSuite {
    fn default() -> Self {
        Self::typical()
    }
}

impl SensorSuite {
    /// A typical consumer flight controller: a magnetometer (1 % noise, declination 0.05 rad,
    /// inclination 1.1 rad), GNSS at 10 Hz, 0.1 s late, 0.5 m horizontal and 0.8 m vertical,
    /// and a barometer at 50 Hz with 0.3 m noise and 1 mm/s drift.
    pub fn typical() -> Self {
        Self {
            magnetometer: Some(Magnetometer {
                declination_rad: 0.05,
                inclination_rad: 1.1,
                noise: 0.01,
                hard_iron: Vector3::zeros(),
            }),
            position: PositionSource::Gnss {
                rate_hz: 10.0,
                latency_s: 0.1,
                horizontal_sigma_m: 0.5,
                vertical_sigma_m: 0.8,
            },
            barometer: Some(Barometer {
                rate_hz: 50.0,
                noise_m: 0.3,
                drift_m_s: 0.001,
            }),
        }
    }

    /// A motion-capture lab: 1 mm at 100 Hz, 10 ms late, with the typical magnetometer and no
    /// barometer.
    pub fn mocap() -> Self {
        Self {
            position: PositionSource::Mocap {
                rate_hz: 100.0,
                latency_s: 0.01,
                sigma_m: 0.001,
            },
            barometer: None,
            ..Self::typical()
        }
    }
}

/// A position fix as it arrives: where the vehicle was, and how long ago.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionFix {
    /// Position, world NED, m.
    pub position: Vector3<f64>,
    /// Age at arrival, s.
    pub age_s: f64,
}

/// The evolving state of the sensors: their clocks, the fixes in flight and the random stream.
#[derive(Debug, Clone)]
pub struct SensorState {
    rng: ChaCha8Rng,
    next_fix: f64,
    in_flight: std::collections::VecDeque<(f64, PositionFix)>,
    next_baro: f64,
}

/// What the sensors give at one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSample {
    /// Magnetometer, body frame, units of the field (zero without one).
    pub magnetic_field: Vector3<f64>,
    /// A fix arriving now.
    pub position_fix: Option<PositionFix>,
    /// A barometric height (m above the start, up positive) taken now.
    pub barometric_height: Option<f64>,
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

impl SensorState {
    /// The sensors of a run with `seed` (a stream apart from the scenario's own).
    pub fn new(seed: u64) -> Self {
        use rand::SeedableRng;
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5e45_0125_e450_0125),
            next_fix: 0.0,
            in_flight: std::collections::VecDeque::new(),
            next_baro: 0.0,
        }
    }

    /// The sample at time `t` of a vehicle at `position` with `attitude`, having started at
    /// height `start_down` (NED down of the start, m).
    pub fn sample(
        &mut self,
        suite: &SensorSuite,
        t: f64,
        position: &Vector3<f64>,
        attitude: &UnitQuaternion<f64>,
        start_down: f64,
    ) -> SensorSample {
        let mut out = SensorSample::default();
        if let Some(m) = &suite.magnetometer {
            let noise = Vector3::new(
                gaussian(&mut self.rng),
                gaussian(&mut self.rng),
                gaussian(&mut self.rng),
            );
            out.magnetic_field = attitude.inverse() * m.field_ned() + m.hard_iron + noise * m.noise;
        }
        if let Some((rate, latency, h, v)) = suite.position.figures()
            && rate > 0.0
        {
            if t + 1e-12 >= self.next_fix {
                let noise = Vector3::new(
                    h * gaussian(&mut self.rng),
                    h * gaussian(&mut self.rng),
                    v * gaussian(&mut self.rng),
                );
                self.in_flight.push_back((
                    t + latency.max(0.0),
                    PositionFix {
                        position: position + noise,
                        age_s: latency.max(0.0),
                    },
                ));
                self.next_fix += 1.0 / rate;
            }
            if self
                .in_flight
                .front()
                .is_some_and(|(at, _)| *at <= t + 1e-12)
            {
                out.position_fix = self.in_flight.pop_front().map(|(_, f)| f);
            }
        }
        if let Some(b) = &suite.barometer
            && b.rate_hz > 0.0
            && t + 1e-12 >= self.next_baro
        {
            let height =
                start_down - position.z + b.drift_m_s * t + b.noise_m * gaussian(&mut self.rng);
            out.barometric_height = Some(height);
            self.next_baro += 1.0 / b.rate_hz;
        }
        out
    }
}
