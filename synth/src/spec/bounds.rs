//! Plausibility bounds: the range of every number a spec may hold.
//!
//! Each bound lies orders of magnitude beyond any real multirotor (a 1 g insect-scale vehicle to a
//! 10 t lifter, seed 000's normalised units with `ct = cm = 1` included), so a value outside one is a
//! typo, a unit mix-up or a hostile file, never an airframe. They exist so that the numerics
//! downstream (SVDs, eigenvalues, matrix exponentials, linear programmes, the simulator) only ever
//! see conditioned inputs: without them `omega_max = 1e154` overflows the effectiveness matrix and
//! `priority = { mx = 1e300 }` stalls an SVD. The README's table of bounds is checked against
//! [`BOUNDS`] by `synth/tests/plausibility.rs`.

/// The closed range `[min, max]` a spec field must lie in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The field as a spec writes it (per-rotor parameters without their table, e.g. `ct`).
    pub field: &'static str,
    /// What the number is, for messages ("a mass in kg").
    pub quantity: &'static str,
    /// Smallest accepted value.
    pub min: f64,
    /// Largest accepted value.
    pub max: f64,
}

impl Bound {
    /// Whether `x` lies within the bound.
    pub fn contains(&self, x: f64) -> bool {
        x.is_finite() && (self.min..=self.max).contains(&x)
    }

    /// What a message says is expected: `a mass in kg from 0.001 to 10000`.
    pub fn expected(&self) -> String {
        format!(
            "{} from {} to {} (rotorgen's plausibility bound, far beyond any real airframe)",
            self.quantity,
            number(self.min),
            number(self.max)
        )
    }
}

/// A bound as people write it: `1e-12` rather than `0.000000000001`, `10000` as is.
pub fn number(x: f64) -> String {
    if x != 0.0 && !(1e-3..1e5).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// `body.mass`, kg.
pub const MASS: Bound = Bound {
    field: "body.mass",
    quantity: "a mass in kg",
    min: 1e-3,
    max: 1e4,
};
/// Each principal moment of `body.inertia`, kg m^2.
pub const INERTIA: Bound = Bound {
    field: "body.inertia",
    quantity: "principal moments of inertia in kg m^2",
    min: 1e-9,
    max: 1e5,
};
/// Largest over smallest principal moment of `body.inertia`: even a rod-like frame stays far
/// inside it, and beyond it the attitude dynamics are too stiff to discretise honestly.
pub const INERTIA_RATIO_MAX: f64 = 1e4;
/// `body.gravity`, m/s^2 (the Moon's 1.6 and Mars's 3.7 are well inside).
pub const GRAVITY: Bound = Bound {
    field: "body.gravity",
    quantity: "an acceleration in m/s^2",
    min: 0.1,
    max: 100.0,
};
/// `body.drag` per unit mass, 1/s: drag over mass is the rate at which airspeed decays.
/// Real frames have 0.05 to 1; 100 would stop the vehicle within 10 ms.
pub const DRAG_PER_MASS: Bound = Bound {
    field: "body.drag",
    quantity: "drag coefficients in N/(m/s) per kg of mass (1/s)",
    min: 0.0,
    max: 100.0,
};
/// `ct`, N/(rad/s)^2.
pub const CT: Bound = Bound {
    field: "ct",
    quantity: "a thrust coefficient in N/(rad/s)^2",
    min: 1e-12,
    max: 100.0,
};
/// `cm / ct`, m: the reaction torque's lever arm (real propellers: 0.005 to 0.1 m).
pub const CM_PER_CT: Bound = Bound {
    field: "cm",
    quantity: "a reaction-torque coefficient cm, as a multiple of ct in m,",
    min: 0.0,
    max: 10.0,
};
/// `omega_max`, rad/s.
pub const OMEGA_MAX: Bound = Bound {
    field: "omega_max",
    quantity: "a maximum speed in rad/s",
    min: 0.1,
    max: 1e5,
};
/// `omega_min`, rad/s (and below `omega_max`).
pub const OMEGA_MIN: Bound = Bound {
    field: "omega_min",
    quantity: "an idle speed in rad/s",
    min: 0.0,
    max: 1e5,
};
/// `time_constant`, s.
pub const TIME_CONSTANT: Bound = Bound {
    field: "time_constant",
    quantity: "a motor time constant in s",
    min: 1e-4,
    max: 10.0,
};
/// Rotor `inertia`, kg m^2 (and at most the body's largest principal moment, which includes it).
pub const ROTOR_INERTIA: Bound = Bound {
    field: "inertia",
    quantity: "a rotor inertia in kg m^2",
    min: 0.0,
    max: 1e3,
};
/// `max_acceleration`, rad/s^2.
pub const MAX_ACCELERATION: Bound = Bound {
    field: "max_acceleration",
    quantity: "a rotor acceleration limit in rad/s^2",
    min: 0.1,
    max: 1e8,
};
/// `esc.a`, throttle per rad/s.
pub const ESC_A: Bound = Bound {
    field: "esc.a",
    quantity: "a throttle slope in 1/(rad/s)",
    min: 1e-9,
    max: 100.0,
};
/// `layout.radius`, m.
pub const RADIUS: Bound = Bound {
    field: "layout.radius",
    quantity: "an arm length in m",
    min: 1e-3,
    max: 100.0,
};
/// Every coordinate of a rotor position (`layout.z`, `rotor[i].position`), m.
pub const COORDINATE: Bound = Bound {
    field: "position",
    quantity: "a hub coordinate in m",
    min: -100.0,
    max: 100.0,
};
/// `layout.first_angle_deg`, degrees.
pub const FIRST_ANGLE: Bound = Bound {
    field: "layout.first_angle_deg",
    quantity: "an angle in degrees",
    min: -3600.0,
    max: 3600.0,
};
/// Each `allocation.priority` weight that is not 0.
pub const PRIORITY: Bound = Bound {
    field: "allocation.priority",
    quantity: "a priority weight, 0 or",
    min: 1e-6,
    max: 1e6,
};
/// `allocation.regularization`.
pub const REGULARIZATION: Bound = Bound {
    field: "allocation.regularization",
    quantity: "a regularisation weight gamma",
    min: 1e-9,
    max: 1.0,
};
/// Every `control.*_bandwidth_hz`, Hz.
pub const BANDWIDTH: Bound = Bound {
    field: "control.*_bandwidth_hz",
    quantity: "a crossover frequency in Hz",
    min: 0.01,
    max: 1000.0,
};
/// `control.max_tilt_deg`, degrees.
pub const MAX_TILT: Bound = Bound {
    field: "control.max_tilt_deg",
    quantity: "a tilt limit in degrees",
    min: 0.1,
    max: 85.0,
};
/// `control.max_rate_dps`, deg/s.
pub const MAX_RATE: Bound = Bound {
    field: "control.max_rate_dps",
    quantity: "a body-rate limit in deg/s",
    min: 1.0,
    max: 3600.0,
};
/// `control.max_speed`, m/s.
pub const MAX_SPEED: Bound = Bound {
    field: "control.max_speed",
    quantity: "a speed limit in m/s",
    min: 0.01,
    max: 100.0,
};
/// `control.max_accel`, m/s^2.
pub const MAX_ACCEL: Bound = Bound {
    field: "control.max_accel",
    quantity: "an acceleration limit in m/s^2",
    min: 0.01,
    max: 100.0,
};
/// `sensors.imu_rate_hz`.
pub const IMU_RATE: Bound = Bound {
    field: "sensors.imu_rate_hz",
    quantity: "an IMU update rate in Hz",
    min: 20.0,
    max: 1e5,
};
/// `sensors.gyro_noise_density`.
pub const GYRO_NOISE_DENSITY: Bound = Bound {
    field: "sensors.gyro_noise_density",
    quantity: "a gyro noise density in rad/s/sqrt(Hz)",
    min: 0.0,
    max: 1.0,
};
/// `sensors.gyro_bias`.
pub const GYRO_BIAS: Bound = Bound {
    field: "sensors.gyro_bias",
    quantity: "a gyro bias in rad/s",
    min: 0.0,
    max: 1.0,
};
/// `sensors.gyro_bias_walk`.
pub const GYRO_BIAS_WALK: Bound = Bound {
    field: "sensors.gyro_bias_walk",
    quantity: "a gyro bias random walk in rad/s/sqrt(s)",
    min: 0.0,
    max: 0.1,
};
/// `sensors.accel_noise_density`.
pub const ACCEL_NOISE_DENSITY: Bound = Bound {
    field: "sensors.accel_noise_density",
    quantity: "an accelerometer noise density in m/s^2/sqrt(Hz)",
    min: 0.0,
    max: 10.0,
};
/// `sensors.accel_bias`.
pub const ACCEL_BIAS: Bound = Bound {
    field: "sensors.accel_bias",
    quantity: "an accelerometer bias in m/s^2",
    min: 0.0,
    max: 5.0,
};
/// `sensors.mag_noise`.
pub const MAG_NOISE: Bound = Bound {
    field: "sensors.mag_noise",
    quantity: "a magnetometer noise as a fraction of the field",
    min: 0.0,
    max: 1.0,
};
/// `sensors.mag_declination`.
pub const MAG_DECLINATION: Bound = Bound {
    field: "sensors.mag_declination",
    quantity: "a declination in rad",
    min: -std::f64::consts::PI,
    max: std::f64::consts::PI,
};
/// `sensors.mag_inclination`.
pub const MAG_INCLINATION: Bound = Bound {
    field: "sensors.mag_inclination",
    quantity: "an inclination in rad (the field must have a horizontal part)",
    min: -1.5,
    max: 1.5,
};
/// `sensors.mag_hard_iron`.
pub const MAG_HARD_IRON: Bound = Bound {
    field: "sensors.mag_hard_iron",
    quantity: "hard-iron offsets as fractions of the field",
    min: -10.0,
    max: 10.0,
};
/// `sensors.position_rate_hz`.
pub const POSITION_RATE: Bound = Bound {
    field: "sensors.position_rate_hz",
    quantity: "a fix rate in Hz",
    min: 0.1,
    max: 1000.0,
};
/// `sensors.position_latency_s`.
pub const POSITION_LATENCY: Bound = Bound {
    field: "sensors.position_latency_s",
    quantity: "a fix latency in s",
    min: 0.0,
    max: 2.0,
};
/// `sensors.position_noise_m`.
pub const POSITION_NOISE: Bound = Bound {
    field: "sensors.position_noise_m",
    quantity: "a position noise in m",
    min: 1e-5,
    max: 100.0,
};
/// `sensors.position_vertical_noise_m`.
pub const POSITION_VERTICAL_NOISE: Bound = Bound {
    field: "sensors.position_vertical_noise_m",
    quantity: "a position noise in m",
    min: 1e-5,
    max: 100.0,
};
/// `sensors.velocity_noise_m_s`.
pub const VELOCITY_NOISE: Bound = Bound {
    field: "sensors.velocity_noise_m_s",
    quantity: "a velocity noise in m/s (0: no velocity)",
    min: 0.0,
    max: 10.0,
};
/// `sensors.attitude_noise_rad`.
pub const ATTITUDE_NOISE: Bound = Bound {
    field: "sensors.attitude_noise_rad",
    quantity: "an attitude noise in rad (0: no attitude)",
    min: 0.0,
    max: 0.5,
};
/// `sensors.baro_rate_hz`.
pub const BARO_RATE: Bound = Bound {
    field: "sensors.baro_rate_hz",
    quantity: "a barometer rate in Hz",
    min: 0.1,
    max: 1000.0,
};
/// `sensors.baro_noise_m`.
pub const BARO_NOISE: Bound = Bound {
    field: "sensors.baro_noise_m",
    quantity: "a barometer noise in m",
    min: 1e-4,
    max: 100.0,
};
/// `sensors.baro_drift_m_s`.
pub const BARO_DRIFT: Bound = Bound {
    field: "sensors.baro_drift_m_s",
    quantity: "a barometer drift in m/s",
    min: 0.0,
    max: 1.0,
};
/// Largest upward thrust over weight (racing quadrotors reach about 20).
pub const THRUST_TO_WEIGHT_MAX: f64 = 1000.0;

/// Every bound, in the order the README lists them.
pub const BOUNDS: &[Bound] = &[
    MASS,
    INERTIA,
    GRAVITY,
    DRAG_PER_MASS,
    CT,
    CM_PER_CT,
    OMEGA_MIN,
    OMEGA_MAX,
    TIME_CONSTANT,
    ROTOR_INERTIA,
    MAX_ACCELERATION,
    ESC_A,
    RADIUS,
    COORDINATE,
    FIRST_ANGLE,
    PRIORITY,
    REGULARIZATION,
    BANDWIDTH,
    MAX_TILT,
    MAX_RATE,
    MAX_SPEED,
    MAX_ACCEL,
    IMU_RATE,
    GYRO_NOISE_DENSITY,
    GYRO_BIAS,
    GYRO_BIAS_WALK,
    ACCEL_NOISE_DENSITY,
    ACCEL_BIAS,
    MAG_NOISE,
    MAG_DECLINATION,
    MAG_INCLINATION,
    MAG_HARD_IRON,
    POSITION_RATE,
    POSITION_LATENCY,
    POSITION_NOISE,
    POSITION_VERTICAL_NOISE,
    VELOCITY_NOISE,
    ATTITUDE_NOISE,
    BARO_RATE,
    BARO_NOISE,
    BARO_DRIFT,
    ROTOR_DRAG,
    INDUCED_INFLOW,
    TRANSLATIONAL_LIFT,
    PARASITIC_DRAG_PER_MASS,
    BLADE_FLAPPING,
];

/// `aero.rotor_drag` and `[[rotor]] rotor_drag`, N/(rad/s)/(m/s): a small quadrotor has about
/// 5e-4, seed 000's normalised units about 0.1, a 10 t lifter about 10.
pub const ROTOR_DRAG: Bound = Bound {
    field: "aero.rotor_drag",
    quantity: "a rotor drag in N per rad/s per m/s",
    min: 0.0,
    max: 1e3,
};
/// `aero.induced_inflow`, N/(rad/s)/(m/s).
pub const INDUCED_INFLOW: Bound = Bound {
    field: "aero.induced_inflow",
    quantity: "an induced-inflow thrust loss in N per rad/s per m/s",
    min: 0.0,
    max: 1e3,
};
/// `aero.translational_lift`, N/(m/s)^2 per rotor.
pub const TRANSLATIONAL_LIFT: Bound = Bound {
    field: "aero.translational_lift",
    quantity: "a translational lift in N/(m/s)^2",
    min: 0.0,
    max: 1e3,
};
/// `aero.parasitic_drag` per unit mass, 1/m: a small quadrotor has about 0.02; 10 would halve
/// 10 m/s of airspeed in 10 ms.
pub const PARASITIC_DRAG_PER_MASS: Bound = Bound {
    field: "aero.parasitic_drag",
    quantity: "quadratic drag coefficients in N/(m/s)^2 per kg of mass (1/m)",
    min: 0.0,
    max: 10.0,
};
/// `aero.blade_flapping`, N m/(rad/s)/(m/s).
pub const BLADE_FLAPPING: Bound = Bound {
    field: "aero.blade_flapping",
    quantity: "a blade-flapping moment in N m per rad/s per m/s",
    min: 0.0,
    max: 1e3,
};
