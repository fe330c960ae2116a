//! The sensors an estimator needs beyond the IMU's noise and bias (which are
//! [`SensorErrors`]): the gyro bias's random walk, a magnetometer, a slow and late position
//! source (GNSS with velocity, or motion capture with attitude) and a barometer, each computed
//! from the true state, sampled at its own rate with its own delay, seeded. What they are is
//! the spec's `[sensors]` ([`SensorSuite`], resolved).
//!
//! They draw from a random stream of their own (seeded from the scenario's seed), so adding
//! them changed no existing run: the flights on the true state draw exactly what they drew
//! before.
//!
//! [`SensorErrors`]: super::SensorErrors

use nalgebra::{UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub use crate::spec::sensors::{
    BarometerSpec, MagnetometerSpec, PositionSourceKind, PositionSourceSpec, Sensors,
};

/// The sensors a simulation carries: the spec's `[sensors]`, every default filled in.
pub type SensorSuite = Sensors;

/// The Earth's field direction in world NED for a magnetometer's declination and
/// inclination.
pub fn field_ned(m: &MagnetometerSpec) -> Vector3<f64> {
    let (si, ci) = m.inclination_rad.sin_cos();
    let (sd, cd) = m.declination_rad.sin_cos();
    Vector3::new(ci * cd, ci * sd, si)
}

/// The spec defaults' suite (GNSS, magnetometer, barometer) for a 1 kHz controller.
pub fn typical() -> SensorSuite {
    crate::spec::sensors::SensorsSpec::default().resolve(1000.0, None)
}

/// The spec defaults' motion-capture suite (1 mm, 100 Hz, 10 ms late, with attitude; the
/// magnetometer; no barometer) for a 1 kHz controller.
pub fn mocap() -> SensorSuite {
    crate::spec::sensors::SensorsSpec::default().resolve(1000.0, Some(PositionSourceKind::Mocap))
}

/// A position fix as it arrives: what the vehicle was doing, and how long ago.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionFix {
    /// Position, world NED, m.
    pub position: Vector3<f64>,
    /// Velocity, world NED, m/s (GNSS).
    pub velocity: Option<Vector3<f64>>,
    /// Attitude, body FRD to world NED (motion capture).
    pub attitude: Option<UnitQuaternion<f64>>,
    /// Age at arrival, s.
    pub age_s: f64,
}

/// The evolving state of one flight's sensors: the suite they are, their clocks, the fixes in
/// flight, the gyro bias's walk and the random stream.
#[derive(Debug, Clone)]
pub struct SensorState {
    suite: SensorSuite,
    /// The magnetometer's field, world NED ([`field_ned`]), found once for the flight rather
    /// than two sines and cosines a tick.
    field: Vector3<f64>,
    rng: ChaCha8Rng,
    next_fix: f64,
    in_flight: std::collections::VecDeque<(f64, PositionFix)>,
    next_baro: f64,
    gyro_walk: Vector3<f64>,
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

fn gaussian3(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * sigma
}

/// The true state the sensors read at one tick.
#[derive(Debug, Clone, Copy)]
pub struct Truth<'a> {
    /// Position, world NED, m.
    pub position: &'a Vector3<f64>,
    /// Velocity, world NED, m/s.
    pub velocity: &'a Vector3<f64>,
    /// Attitude, body to world.
    pub attitude: &'a UnitQuaternion<f64>,
    /// NED down of the start, m (the barometer's datum).
    pub start_down: f64,
}

impl SensorState {
    /// The sensors `suite` of a run with `seed` (a stream apart from the scenario's own).
    pub fn new(seed: u64, suite: &SensorSuite) -> Self {
        use rand::SeedableRng;
        Self {
            suite: *suite,
            field: suite
                .magnetometer
                .as_ref()
                .map_or(Vector3::zeros(), field_ned),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5e45_0125_e450_0125),
            next_fix: 0.0,
            in_flight: std::collections::VecDeque::new(),
            next_baro: 0.0,
            gyro_walk: Vector3::zeros(),
        }
    }

    /// Starts the sensors' clocks at `t` (s, negative for a pre-roll): the first fix and
    /// barometer sample are taken then.
    pub fn start_at(&mut self, t: f64) {
        self.next_fix = t;
        self.next_baro = t;
    }

    /// How far the gyro bias has walked from its start-up value, rad/s.
    pub fn gyro_walk(&self) -> Vector3<f64> {
        self.gyro_walk
    }

    /// The sample at time `t`, `dt` after the previous one.
    pub fn sample(&mut self, t: f64, dt: f64, truth: &Truth<'_>) -> SensorSample {
        let suite = &self.suite;
        let mut out = SensorSample::default();
        if suite.gyro_bias_walk > 0.0 {
            let step = gaussian3(&mut self.rng, suite.gyro_bias_walk * dt.max(0.0).sqrt());
            self.gyro_walk += step;
        }
        if let Some(m) = &suite.magnetometer {
            let hard_iron = Vector3::from(m.hard_iron);
            out.magnetic_field = truth.attitude.inverse() * self.field
                + hard_iron
                + gaussian3(&mut self.rng, m.noise);
        }
        if let Some(p) = &suite.position
            && p.rate_hz > 0.0
        {
            if t + 1e-12 >= self.next_fix {
                let (h, v) = (p.horizontal_noise_m, p.vertical_noise_m);
                let noise = Vector3::new(
                    h * gaussian(&mut self.rng),
                    h * gaussian(&mut self.rng),
                    v * gaussian(&mut self.rng),
                );
                let velocity = p
                    .velocity_noise_m_s
                    .map(|s| truth.velocity + gaussian3(&mut self.rng, s));
                let attitude = p.attitude_noise_rad.map(|s| {
                    truth.attitude * UnitQuaternion::from_scaled_axis(gaussian3(&mut self.rng, s))
                });
                let latency = p.latency_s.max(0.0);
                self.in_flight.push_back((
                    t + latency,
                    PositionFix {
                        position: truth.position + noise,
                        velocity,
                        attitude,
                        age_s: latency,
                    },
                ));
                self.next_fix += 1.0 / p.rate_hz;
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
            let height = truth.start_down - truth.position.z
                + b.drift_m_s * t
                + b.noise_m * gaussian(&mut self.rng);
            out.barometric_height = Some(height);
            self.next_baro += 1.0 / b.rate_hz;
        }
        out
    }
}
