//! The `[sensors]` section: every field within its plausibility bound, the source and
//! on/off switches as their own types, and fields that describe a sensor the section turns off
//! (or another position source) refused rather than silently ignored.

use toml::de::{DeTable, DeValue};

use super::super::bounds::{self, Bound};
use super::super::sensors::{PositionSourceKind, SensorsSpec};
use super::walker::{Walker, get, type_name};

pub(super) const SENSORS_FIELDS: &[&str] = &[
    "imu_rate_hz",
    "gyro_noise_density",
    "gyro_bias",
    "gyro_bias_walk",
    "accel_noise_density",
    "accel_bias",
    "magnetometer",
    "mag_noise",
    "mag_declination",
    "mag_inclination",
    "mag_hard_iron",
    "position_source",
    "position_rate_hz",
    "position_latency_s",
    "position_noise_m",
    "position_vertical_noise_m",
    "velocity_noise_m_s",
    "attitude_noise_rad",
    "barometer",
    "baro_rate_hz",
    "baro_noise_m",
    "baro_drift_m_s",
];

const MAG_FIELDS: &[&str] = &[
    "mag_noise",
    "mag_declination",
    "mag_inclination",
    "mag_hard_iron",
];
const SOURCE_FIELDS: &[&str] = &[
    "position_rate_hz",
    "position_latency_s",
    "position_noise_m",
    "position_vertical_noise_m",
    "velocity_noise_m_s",
    "attitude_noise_rad",
];
const BARO_FIELDS: &[&str] = &["baro_rate_hz", "baro_noise_m", "baro_drift_m_s"];

impl Walker {
    pub(super) fn sensors(&mut self, t: &DeTable<'_>) -> SensorsSpec {
        self.known_keys(t, "sensors", SENSORS_FIELDS);
        let mut number = |key: &str, bound: &Bound| {
            let v = get(t, key)?;
            self.bounded(&format!("sensors.{key}"), v, bound)
        };
        let mut spec = SensorsSpec {
            imu_rate_hz: number("imu_rate_hz", &bounds::IMU_RATE),
            gyro_noise_density: number("gyro_noise_density", &bounds::GYRO_NOISE_DENSITY),
            gyro_bias: number("gyro_bias", &bounds::GYRO_BIAS),
            gyro_bias_walk: number("gyro_bias_walk", &bounds::GYRO_BIAS_WALK),
            accel_noise_density: number("accel_noise_density", &bounds::ACCEL_NOISE_DENSITY),
            accel_bias: number("accel_bias", &bounds::ACCEL_BIAS),
            mag_noise: number("mag_noise", &bounds::MAG_NOISE),
            mag_declination: number("mag_declination", &bounds::MAG_DECLINATION),
            mag_inclination: number("mag_inclination", &bounds::MAG_INCLINATION),
            position_rate_hz: number("position_rate_hz", &bounds::POSITION_RATE),
            position_latency_s: number("position_latency_s", &bounds::POSITION_LATENCY),
            position_noise_m: number("position_noise_m", &bounds::POSITION_NOISE),
            position_vertical_noise_m: number(
                "position_vertical_noise_m",
                &bounds::POSITION_VERTICAL_NOISE,
            ),
            velocity_noise_m_s: number("velocity_noise_m_s", &bounds::VELOCITY_NOISE),
            attitude_noise_rad: number("attitude_noise_rad", &bounds::ATTITUDE_NOISE),
            baro_rate_hz: number("baro_rate_hz", &bounds::BARO_RATE),
            baro_noise_m: number("baro_noise_m", &bounds::BARO_NOISE),
            baro_drift_m_s: number("baro_drift_m_s", &bounds::BARO_DRIFT),
            ..SensorsSpec::default()
        };
        if let Some(v) = get(t, "mag_hard_iron")
            && let Some(h) = self.vector3("sensors.mag_hard_iron", v, "a hard-iron offset")
        {
            if h.iter().all(|x| bounds::MAG_HARD_IRON.contains(*x)) {
                spec.mag_hard_iron = Some([h.x, h.y, h.z]);
            } else {
                self.error(
                    "sensors.mag_hard_iron",
                    v.span(),
                    format!(
                        "found [{}, {}, {}], expected {}",
                        h.x,
                        h.y,
                        h.z,
                        bounds::MAG_HARD_IRON.expected()
                    ),
                );
            }
        }
        spec.magnetometer = self.switch(t, "magnetometer");
        spec.barometer = self.switch(t, "barometer");
        if let Some(v) = get(t, "position_source")
            && let Some(s) = self.string("sensors.position_source", v)
        {
            spec.position_source = PositionSourceKind::from_name(s);
            if spec.position_source.is_none() {
                self.error(
                    "sensors.position_source",
                    v.span(),
                    format!("found \"{s}\", expected \"gnss\", \"mocap\" or \"none\""),
                );
            }
        }
        self.unused(
            t,
            spec.magnetometer == Some(false),
            MAG_FIELDS,
            "magnetometer = false",
        );
        self.unused(
            t,
            spec.barometer == Some(false),
            BARO_FIELDS,
            "barometer = false",
        );
        let source = spec.position_source.unwrap_or_default();
        self.unused(
            t,
            source == PositionSourceKind::None,
            SOURCE_FIELDS,
            "position_source = \"none\"",
        );
        self.unused(
            t,
            source == PositionSourceKind::Mocap,
            &["velocity_noise_m_s"],
            "position_source = \"mocap\" (motion capture gives attitude, not velocity)",
        );
        self.unused(
            t,
            source == PositionSourceKind::Gnss,
            &["attitude_noise_rad"],
            "position_source = \"gnss\" (GNSS gives velocity, not attitude)",
        );
        spec
    }

    fn switch(&mut self, t: &DeTable<'_>, key: &str) -> Option<bool> {
        let v = get(t, key)?;
        match v.get_ref() {
            DeValue::Boolean(b) => Some(*b),
            other => {
                self.error(
                    &format!("sensors.{key}"),
                    v.span(),
                    format!("found {}, expected true or false", type_name(other)),
                );
                None
            }
        }
    }

    /// Refuses each of `fields` present in `t` when `off` (a sensor or source turned off by
    /// `why`): a figure nobody will use is a misunderstanding, not a default.
    fn unused(&mut self, t: &DeTable<'_>, off: bool, fields: &[&str], why: &str) {
        if !off {
            return;
        }
        for key in fields {
            if let Some(v) = get(t, key) {
                self.error(
                    &format!("sensors.{key}"),
                    v.span(),
                    format!(
                        "found a value, expected none with {why}: remove it or turn the sensor on"
                    ),
                );
            }
        }
    }
}
