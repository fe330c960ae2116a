//! The optional `[sensors]` section: the vehicle's IMU, magnetometer, position source and
//! barometer, in SI units. Every field has a default describing a typical consumer flight
//! controller (README, "State estimation"); the position source's defaults depend on which
//! source it is.

/// Where position fixes come from (`position_source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PositionSourceKind {
    /// Satellite navigation: position and velocity, slow and late.
    #[default]
    Gnss,
    /// Motion capture: position and attitude, precise, fast, a little late.
    Mocap,
    /// None: dead reckoning, with the barometer for height.
    None,
}

impl PositionSourceKind {
    /// Every source, as spec files spell them.
    pub const ALL: [(Self, &'static str); 3] = [
        (Self::Gnss, "gnss"),
        (Self::Mocap, "mocap"),
        (Self::None, "none"),
    ];

    /// The spelling used in spec files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Gnss => "gnss",
            Self::Mocap => "mocap",
            Self::None => "none",
        }
    }

    /// The source spelled `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(_, n)| *n == name).map(|(k, _)| *k)
    }
}

/// The `[sensors]` section as written: `None` where a field was left to its default.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SensorsSpec {
    /// `imu_rate_hz`: how often the firmware calls the estimator's IMU update, Hz.
    pub imu_rate_hz: Option<f64>,
    /// `gyro_noise_density`, rad/s/sqrt(Hz).
    pub gyro_noise_density: Option<f64>,
    /// `gyro_bias`: standard deviation per axis of the bias at start-up, rad/s.
    pub gyro_bias: Option<f64>,
    /// `gyro_bias_walk`: the bias's random walk, rad/s/sqrt(s).
    pub gyro_bias_walk: Option<f64>,
    /// `accel_noise_density`, m/s^2/sqrt(Hz).
    pub accel_noise_density: Option<f64>,
    /// `accel_bias`: standard deviation per axis of the residual bias, m/s^2.
    pub accel_bias: Option<f64>,
    /// `magnetometer`: fitted or not.
    pub magnetometer: Option<bool>,
    /// `mag_noise`: white noise per axis, in units of the field's magnitude.
    pub mag_noise: Option<f64>,
    /// `mag_declination`, rad (east of true north positive).
    pub mag_declination: Option<f64>,
    /// `mag_inclination`, rad (below the horizon positive).
    pub mag_inclination: Option<f64>,
    /// `mag_hard_iron`: residual constant offset, body FRD, in units of the field.
    pub mag_hard_iron: Option<[f64; 3]>,
    /// `position_source`.
    pub position_source: Option<PositionSourceKind>,
    /// `position_rate_hz`: fixes per second.
    pub position_rate_hz: Option<f64>,
    /// `position_latency_s`: a fix's age when it arrives, s.
    pub position_latency_s: Option<f64>,
    /// `position_noise_m`: standard deviation north and east (motion capture: every axis), m.
    pub position_noise_m: Option<f64>,
    /// `position_vertical_noise_m`: standard deviation down, m.
    pub position_vertical_noise_m: Option<f64>,
    /// `velocity_noise_m_s`: GNSS velocity's standard deviation per axis, m/s (0: the fixes
    /// carry no velocity).
    pub velocity_noise_m_s: Option<f64>,
    /// `attitude_noise_rad`: motion capture attitude's standard deviation per axis, rad (0:
    /// the fixes carry no attitude).
    pub attitude_noise_rad: Option<f64>,
    /// `barometer`: fitted or not.
    pub barometer: Option<bool>,
    /// `baro_rate_hz`: samples per second.
    pub baro_rate_hz: Option<f64>,
    /// `baro_noise_m`: white noise, m.
    pub baro_noise_m: Option<f64>,
    /// `baro_drift_m_s`: drift, m/s.
    pub baro_drift_m_s: Option<f64>,
}

/// A magnetometer, resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagnetometerSpec {
    /// White noise per axis, units of the field.
    pub noise: f64,
    /// Declination, rad.
    pub declination_rad: f64,
    /// Inclination, rad.
    pub inclination_rad: f64,
    /// Residual hard-iron offset, body FRD, units of the field.
    pub hard_iron: [f64; 3],
}

/// A position source, resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionSourceSpec {
    /// Which source.
    pub kind: PositionSourceKind,
    /// Fixes per second.
    pub rate_hz: f64,
    /// Age of a fix when it arrives, s.
    pub latency_s: f64,
    /// Standard deviation north and east, m.
    pub horizontal_noise_m: f64,
    /// Standard deviation down, m.
    pub vertical_noise_m: f64,
    /// Velocity's standard deviation per axis, m/s, if the fixes carry one.
    pub velocity_noise_m_s: Option<f64>,
    /// Attitude's standard deviation per axis, rad, if the fixes carry one.
    pub attitude_noise_rad: Option<f64>,
}

/// A barometer, resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarometerSpec {
    /// Samples per second.
    pub rate_hz: f64,
    /// White noise, m.
    pub noise_m: f64,
    /// Drift, m/s.
    pub drift_m_s: f64,
}

/// The sensors with every default filled in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors {
    /// IMU update rate, Hz.
    pub imu_rate_hz: f64,
    /// Gyro noise density, rad/s/sqrt(Hz).
    pub gyro_noise_density: f64,
    /// Gyro bias at start-up, standard deviation per axis, rad/s.
    pub gyro_bias: f64,
    /// Gyro bias random walk, rad/s/sqrt(s).
    pub gyro_bias_walk: f64,
    /// Accelerometer noise density, m/s^2/sqrt(Hz).
    pub accel_noise_density: f64,
    /// Accelerometer residual bias, standard deviation per axis, m/s^2.
    pub accel_bias: f64,
    /// The magnetometer, if fitted.
    pub magnetometer: Option<MagnetometerSpec>,
    /// The position source (`None` for `position_source = "none"`).
    pub position: Option<PositionSourceSpec>,
    /// The barometer, if fitted.
    pub barometer: Option<BarometerSpec>,
}

/// Defaults: a typical consumer flight controller's IMU on a running frame (vibration
/// included in the noise), after its accelerometer calibration.
pub mod defaults {
    /// rad/s/sqrt(Hz): 0.009 deg/s/sqrt(Hz).
    pub const GYRO_NOISE_DENSITY: f64 = 1.6e-4;
    /// rad/s: 0.11 deg/s left after the start-up calibration.
    pub const GYRO_BIAS: f64 = 0.002;
    /// rad/s/sqrt(s).
    pub const GYRO_BIAS_WALK: f64 = 1e-5;
    /// m/s^2/sqrt(Hz): 160 ug/sqrt(Hz).
    pub const ACCEL_NOISE_DENSITY: f64 = 1.6e-3;
    /// m/s^2: 2 mg left after a six-orientation calibration.
    pub const ACCEL_BIAS: f64 = 0.02;
    /// Fraction of the field's magnitude.
    pub const MAG_NOISE: f64 = 0.01;
    /// rad.
    pub const MAG_DECLINATION: f64 = 0.0;
    /// rad: 63 degrees, a mid-latitude field.
    pub const MAG_INCLINATION: f64 = 1.1;
    /// GNSS: Hz, s, m, m, m/s.
    pub const GNSS: (f64, f64, f64, f64, f64) = (10.0, 0.1, 0.5, 0.8, 0.1);
    /// Motion capture: Hz, s, m, rad.
    pub const MOCAP: (f64, f64, f64, f64) = (100.0, 0.01, 0.001, 0.002);
    /// Barometer: Hz, m, m/s.
    pub const BARO: (f64, f64, f64) = (50.0, 0.3, 0.001);
}

impl SensorsSpec {
    /// The sensors with every default filled in, for a controller at `control_rate_hz` and
    /// with the position source `source` (the spec's own when `None`; fields written for
    /// another source than the one flown are not applied to it).
    pub fn resolve(&self, control_rate_hz: f64, source: Option<PositionSourceKind>) -> Sensors {
        let spec_kind = self.position_source.unwrap_or_default();
        let kind = source.unwrap_or(spec_kind);
        let own = |x: Option<f64>| if kind == spec_kind { x } else { None };
        let position = match kind {
            PositionSourceKind::None => None,
            PositionSourceKind::Gnss => {
                let (rate, latency, h, v, vel) = defaults::GNSS;
                Some(PositionSourceSpec {
                    kind,
                    rate_hz: own(self.position_rate_hz).unwrap_or(rate),
                    latency_s: own(self.position_latency_s).unwrap_or(latency),
                    horizontal_noise_m: own(self.position_noise_m).unwrap_or(h),
                    vertical_noise_m: own(self.position_vertical_noise_m).unwrap_or(v),
                    velocity_noise_m_s: Some(own(self.velocity_noise_m_s).unwrap_or(vel))
                        .filter(|s| *s > 0.0),
                    attitude_noise_rad: None,
                })
            }
            PositionSourceKind::Mocap => {
                let (rate, latency, noise, attitude) = defaults::MOCAP;
                let h = own(self.position_noise_m).unwrap_or(noise);
                Some(PositionSourceSpec {
                    kind,
                    rate_hz: own(self.position_rate_hz).unwrap_or(rate),
                    latency_s: own(self.position_latency_s).unwrap_or(latency),
                    horizontal_noise_m: h,
                    vertical_noise_m: own(self.position_vertical_noise_m).unwrap_or(h),
                    velocity_noise_m_s: None,
                    attitude_noise_rad: Some(own(self.attitude_noise_rad).unwrap_or(attitude))
                        .filter(|s| *s > 0.0),
                })
            }
        };
        // Motion capture labs seldom fly a barometer, and one designed alone would pull a
        // millimetre estimate towards its decimetres.
        let baro_default = kind != PositionSourceKind::Mocap;
        let (baro_rate, baro_noise, baro_drift) = defaults::BARO;
        Sensors {
            imu_rate_hz: self.imu_rate_hz.unwrap_or(control_rate_hz),
            gyro_noise_density: self
                .gyro_noise_density
                .unwrap_or(defaults::GYRO_NOISE_DENSITY),
            gyro_bias: self.gyro_bias.unwrap_or(defaults::GYRO_BIAS),
            gyro_bias_walk: self.gyro_bias_walk.unwrap_or(defaults::GYRO_BIAS_WALK),
            accel_noise_density: self
                .accel_noise_density
                .unwrap_or(defaults::ACCEL_NOISE_DENSITY),
            accel_bias: self.accel_bias.unwrap_or(defaults::ACCEL_BIAS),
            magnetometer: self.magnetometer.unwrap_or(true).then(|| MagnetometerSpec {
                noise: self.mag_noise.unwrap_or(defaults::MAG_NOISE),
                declination_rad: self.mag_declination.unwrap_or(defaults::MAG_DECLINATION),
                inclination_rad: self.mag_inclination.unwrap_or(defaults::MAG_INCLINATION),
                hard_iron: self.mag_hard_iron.unwrap_or([0.0; 3]),
            }),
            position,
            barometer: self
                .barometer
                .unwrap_or(baro_default)
                .then(|| BarometerSpec {
                    rate_hz: self.baro_rate_hz.unwrap_or(baro_rate),
                    noise_m: self.baro_noise_m.unwrap_or(baro_noise),
                    drift_m_s: self.baro_drift_m_s.unwrap_or(baro_drift),
                }),
        }
    }
}
