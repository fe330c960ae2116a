//! The vehicle's estimator, written once for every airframe: the attitude filter and the
//! position filter behind one sample interface (PX4 EKF2's shape: IMU, magnetometer, position
//! source and barometer samples in, the controller's [`VehicleState`] and a status out). A
//! generated crate supplies its gains through [`Sensors`] and aliases [`Estimator`].
//!
//! Whatever arrives, [`Estimator::state`] is finite: a non-finite sample is rejected and
//! counted by the filter it is for, and a filter whose state stops being finite (finite
//! samples so large that the arithmetic overflows) is started again and counted.

use core::marker::PhantomData;

use super::attitude::{AttitudeFilter, AttitudeGains};
use super::position::{FixOutcome, GATE_RESET_S, PositionFilter, PositionGains};
use crate::control::cascade::VehicleState;
use crate::control::rotation::{Vec3, all_finite, from_quaternion, mul_vec};

/// Everything an airframe's estimator needs, computed offline from its `[sensors]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// The attitude filter's gains.
    pub attitude: AttitudeGains,
    /// The position filter's gains.
    pub position: PositionGains,
    /// Nominal period of [`Estimator::update_imu`], s (the IMU rate the gains were designed
    /// for; each call integrates the `dt` it is given).
    pub imu_period_s: f32,
    /// Time after alignment after which the gyro-bias estimate counts as converged, s: five
    /// time constants of the bias loop.
    pub bias_settle_s: f32,
}

/// A sensor suite's gains, provided by its generated crate.
pub trait Sensors {
    /// The estimator's configuration, as a `'static` constant (in flash).
    const CONFIG: &'static EstimatorConfig;
}

/// A position fix as it arrives from the position source.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionFix {
    /// Position, world NED, m.
    pub position: [f32; 3],
    /// Velocity, world NED, m/s, if the source gives one (GNSS).
    pub velocity: Option<[f32; 3]>,
    /// Attitude, quaternion `[w, x, y, z]` body FRD to world NED, if the source gives one
    /// (motion capture).
    pub attitude: Option<[f32; 4]>,
    /// How long ago the fix was taken, s (the source's latency).
    pub age_s: f32,
}

/// What the estimate rests on.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatorStatus {
    /// Roll and pitch were set from gravity: nothing is valid before.
    pub aligned: bool,
    /// The gyro-bias estimate has had [`EstimatorConfig::bias_settle_s`] since alignment.
    pub bias_converged: bool,
    /// Yaw is referenced to north (a magnetometer or an external attitude corrected it);
    /// else it is relative to the heading at alignment.
    pub heading_aided: bool,
    /// External attitudes (motion capture) correct the attitude now.
    pub attitude_aided: bool,
    /// A fix has been accepted within [`GATE_RESET_S`]: position and velocity are aided.
    pub position_aided: bool,
    /// Time since the last accepted fix, s: dead reckoning (with the barometer for height,
    /// if fitted) for that long.
    pub dead_reckoning_s: f32,
    /// Fixes accepted.
    pub accepted_fixes: u32,
    /// Fixes rejected by the innovation gate or for their age.
    pub gated_fixes: u32,
    /// Samples of any sensor rejected because a value was not finite (or unusable: a zero
    /// quaternion, a field with no horizontal part, a non-positive `dt`).
    pub rejected_samples: u32,
    /// Times a filter was started again: a fix placing the position after an outage longer
    /// than [`GATE_RESET_S`], or a filter whose state stopped being finite.
    pub resets: u32,
}

impl EstimatorStatus {
    /// The flags as one word: bit 0 aligned, 1 bias converged, 2 heading aided, 3 attitude
    /// aided, 4 position aided, 5 dead reckoning (aligned and not position aided).
    pub fn flags(&self) -> u32 {
        u32::from(self.aligned)
            | u32::from(self.bias_converged) << 1
            | u32::from(self.heading_aided) << 2
            | u32::from(self.attitude_aided) << 3
            | u32::from(self.position_aided) << 4
            | u32::from(self.aligned && !self.position_aided) << 5
    }
}

/// The estimator's state for any configuration: the two filters and the latest body rate.
/// Fixed size, no heap, bounded work per call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorCore {
    attitude: AttitudeFilter,
    position: PositionFilter,
    /// The latest gyro sample, rad/s, body FRD.
    gyro: Vec3,
    /// Time since alignment, s.
    aligned_for_s: f32,
    /// External attitudes accepted (an external attitude references yaw too).
    attitude_fixes: u32,
    /// Non-finite states the filters were started again from.
    restarts: u32,
}

impl Default for EstimatorCore {
    fn default() -> Self {
        Self::new()
    }
}

impl EstimatorCore {
    /// Not aligned, at the origin, at rest.
    pub const fn new() -> Self {
        Self {
            attitude: AttitudeFilter::new(),
            position: PositionFilter::new(),
            gyro: [0.0; 3],
            aligned_for_s: 0.0,
            attitude_fixes: 0,
            restarts: 0,
        }
    }

    /// Back to [`new`](Self::new), in place (a copy of a new estimator would cost a kilobyte
    /// of flash in stores).
    pub fn reset(&mut self) {
        let Self {
            attitude,
            position,
            gyro,
            aligned_for_s,
            attitude_fixes,
            restarts,
        } = self;
        attitude.reset();
        position.reset();
        *gyro = [0.0; 3];
        *aligned_for_s = 0.0;
        *attitude_fixes = 0;
        *restarts = 0;
    }

    /// One IMU sample: `gyro` (rad/s, body FRD), `accel` (specific force, m/s^2, body FRD:
    /// `(0, 0, -g)` level at rest) over `dt` seconds. Returns `false` for a rejected sample.
    pub fn update_imu(
        &mut self,
        config: &EstimatorConfig,
        gyro: &Vec3,
        accel: &Vec3,
        dt: f32,
    ) -> bool {
        if !self.attitude.update_imu(&config.attitude, gyro, accel, dt) {
            return false;
        }
        self.gyro = *gyro;
        if !self.attitude.status().aligned {
            return true;
        }
        self.aligned_for_s += dt;
        let predicted = match from_quaternion(&self.attitude.attitude()) {
            Some(r) => self
                .position
                .predict(&config.position, &mul_vec(&r, accel), dt),
            None => false,
        };
        self.keep_finite();
        predicted
    }

    /// One magnetometer sample (any unit, body FRD). Returns `false` for a rejected one.
    pub fn update_mag(&mut self, config: &EstimatorConfig, field: &Vec3) -> bool {
        if config.attitude.mag_weight.is_nan() || config.attitude.mag_weight <= 0.0 {
            return false;
        }
        self.attitude.update_mag(&config.attitude, field)
    }

    /// A fix from the position source: its position (and velocity, and attitude, where the
    /// source gives them), `age_s` seconds old.
    pub fn update_position(&mut self, config: &EstimatorConfig, fix: &PositionFix) -> FixOutcome {
        if let Some(q) = &fix.attitude
            && self
                .attitude
                .update_attitude(&config.attitude, q, fix.age_s)
        {
            self.attitude_fixes = self.attitude_fixes.saturating_add(1);
        }
        let outcome = self.position.update_fix(
            &config.position,
            &fix.position,
            fix.velocity.as_ref(),
            fix.age_s,
        );
        if outcome == FixOutcome::Accepted && !self.attitude.status().attitude_aided {
            // Velocity-aided tilt: the horizontal accelerometer bias the fixes find is, above
            // all, the attitude's tilt error seen through gravity (0.1 deg is 0.017 m/s^2),
            // and unlike the accelerometer's gravity direction it holds while the vehicle
            // accelerates.
            let [north, east] = self.position.take_horizontal_bias();
            let g = config.attitude.gravity;
            if g > 0.0 {
                self.attitude
                    .correct_tilt(&config.attitude, &[east / g, -north / g, 0.0]);
            }
        }
        self.keep_finite();
        outcome
    }

    /// A barometric height, m above any fixed datum (up positive). Returns `false` for a
    /// rejected sample.
    pub fn update_baro(&mut self, config: &EstimatorConfig, height_m: f32) -> bool {
        let accepted = self.position.update_baro(&config.position, height_m);
        self.keep_finite();
        accepted
    }

    /// The state the controller takes: position and velocity (world NED), attitude, and the
    /// latest gyro sample less the bias estimate. Always finite.
    pub fn state(&self) -> VehicleState {
        VehicleState {
            position: self.position.position(),
            velocity: self.position.velocity(),
            attitude: self.attitude.attitude(),
            angular_velocity: self.attitude.angular_velocity(&self.gyro),
        }
    }

    /// The attitude filter's gyro-bias estimate, rad/s, body FRD.
    pub fn gyro_bias(&self) -> Vec3 {
        self.attitude.bias()
    }

    /// The position filter's accelerometer-bias estimate, m/s^2, world NED.
    pub fn accel_bias(&self) -> Vec3 {
        self.position.accel_bias()
    }

    /// What the estimate rests on.
    pub fn status(&self, config: &EstimatorConfig) -> EstimatorStatus {
        let a = self.attitude.status();
        let p = self.position.status();
        EstimatorStatus {
            aligned: a.aligned,
            bias_converged: a.aligned && self.aligned_for_s >= config.bias_settle_s,
            heading_aided: a.heading_aided || self.attitude_fixes > 0,
            attitude_aided: a.attitude_aided,
            position_aided: p.aided && p.since_fix_s <= GATE_RESET_S,
            dead_reckoning_s: p.since_fix_s,
            accepted_fixes: p.accepted,
            gated_fixes: p.gated,
            rejected_samples: a.rejected.saturating_add(p.invalid),
            resets: p.resets.saturating_add(self.restarts),
        }
    }

    /// Starts a filter whose state overflowed again (its counters kept as restarts), so that
    /// [`state`](Self::state) never returns a non-finite value.
    fn keep_finite(&mut self) {
        if !(all_finite(&self.attitude.attitude())
            && all_finite(&self.attitude.angular_velocity(&self.gyro)))
        {
            self.restart_attitude();
        }
        if !(all_finite(&self.position.position())
            && all_finite(&self.position.velocity())
            && all_finite(&self.position.accel_bias()))
        {
            self.restart_position();
        }
    }

    // Apart and cold: a restart is never on the path that matters, and one copy of each
    // filter's initialisation is all the flash it should take.
    #[cold]
    #[inline(never)]
    fn restart_attitude(&mut self) {
        self.attitude.reset();
        self.gyro = [0.0; 3];
        self.aligned_for_s = 0.0;
        self.restarts = self.restarts.saturating_add(1);
    }

    #[cold]
    #[inline(never)]
    fn restart_position(&mut self) {
        self.position.reset();
        self.restarts = self.restarts.saturating_add(1);
    }
}

/// The estimator of sensor suite `S`: [`EstimatorCore`] with `S`'s gains.
pub struct Estimator<S> {
    core: EstimatorCore,
    sensors: PhantomData<S>,
}

// By hand: derives would ask the same of the marker type `S`.
impl<S> Clone for Estimator<S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S> Copy for Estimator<S> {}

impl<S> core::fmt::Debug for Estimator<S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Estimator")
            .field("core", &self.core)
            .finish()
    }
}

impl<S: Sensors> Default for Estimator<S> {
    fn default() -> Self {
        Self::new()
    }
}

impl<S: Sensors> Estimator<S> {
    /// Not aligned, at the origin, at rest: the first IMU sample aligns roll and pitch, the
    /// first fix places the position.
    pub const fn new() -> Self {
        Self {
            core: EstimatorCore::new(),
            sensors: PhantomData,
        }
    }

    /// Back to [`new`](Self::new).
    pub fn reset(&mut self) {
        self.core.reset();
    }

    /// One IMU sample: `gyro` (rad/s, body FRD), `accel` (specific force, m/s^2, body FRD;
    /// `(0, 0, -g)` level at rest) over `dt` seconds (nominally
    /// [`EstimatorConfig::imu_period_s`]). Returns `false` for a rejected sample (not
    /// finite, `dt` not positive).
    pub fn update_imu(&mut self, gyro: &[f32; 3], accel: &[f32; 3], dt: f32) -> bool {
        self.core.update_imu(S::CONFIG, gyro, accel, dt)
    }

    /// One magnetometer sample, body FRD (any unit: only its direction is used). Returns
    /// `false` for a rejected sample, or always without a magnetometer in the spec.
    pub fn update_mag(&mut self, field: &[f32; 3]) -> bool {
        self.core.update_mag(S::CONFIG, field)
    }

    /// A fix from the position source (position, optional velocity and attitude, age).
    pub fn update_position(&mut self, fix: &PositionFix) -> FixOutcome {
        self.core.update_position(S::CONFIG, fix)
    }

    /// A barometric height, m above any fixed datum (up positive). Returns `false` for a
    /// rejected sample.
    pub fn update_baro(&mut self, height_m: f32) -> bool {
        self.core.update_baro(S::CONFIG, height_m)
    }

    /// The state the controller takes. Always finite.
    pub fn state(&self) -> VehicleState {
        self.core.state()
    }

    /// What the estimate rests on.
    pub fn status(&self) -> EstimatorStatus {
        self.core.status(S::CONFIG)
    }

    /// The gyro-bias estimate, rad/s, body FRD.
    pub fn gyro_bias(&self) -> [f32; 3] {
        self.core.gyro_bias()
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::control::rotation::mul_transpose_vec;
    use crate::estimation::position::{AxisGains, VelocityFixGains};
    use crate::estimation::test_noise::Noise;

    const G: f32 = 9.80665;

    struct Lab;
    impl Sensors for Lab {
        const CONFIG: &'static EstimatorConfig = &CONFIG;
    }

    const AXIS: AxisGains = AxisGains {
        kp: 0.3,
        kv: 2.0,
        kb: -0.5,
        innovation_sigma: 0.01,
    };
    const NO_VELOCITY: VelocityFixGains = VelocityFixGains {
        position: [0.0; 3],
        velocity: [0.0; 3],
        position_sigma: 1.0,
        velocity_sigma: 0.0,
    };
    const CONFIG: EstimatorConfig = EstimatorConfig {
        attitude: AttitudeGains {
            kp: 1.0,
            ki: 0.25,
            mag_weight: 1.0,
            gravity: G,
            accel_tolerance: 0.15,
            mag_reference: [1.0, 0.0, 0.0],
            max_bias: 0.2,
            attitude_kp: 2.0,
            attitude_ki: 1.0,
            history_period_s: 0.005,
            aided_accel_weight: 0.1,
            aided_bias_rate: 0.2,
        },
        position: PositionGains {
            horizontal: AXIS,
            vertical: AXIS,
            horizontal_velocity: NO_VELOCITY,
            vertical_velocity: NO_VELOCITY,
            baro: AXIS,
            gate_sigma: 5.0,
            history_period_s: 0.005,
            output_smoothing_s: 0.25,
            gravity: G,
        },
        imu_period_s: 0.001,
        bias_settle_s: 10.0,
    };

    fn angle_between(a: &[f32; 4], b: &[f32; 4]) -> f32 {
        let d = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])
            .abs()
            .min(1.0);
        2.0 * crate::math::atan2(crate::math::sqrt((1.0 - d * d).max(0.0)), d)
    }

    /// Hovers at `truth` with a gyro bias and an accelerometer bias the accelerometer alone
    /// cannot tell from tilt, with motion-capture fixes (exact, 100 Hz, 10 ms late).
    fn hover_on_motion_capture(seconds: f32) -> (Estimator<Lab>, [f32; 4]) {
        let truth = [0.9659258f32, 0.0, 0.0, 0.258819]; // 30 degrees of yaw
        let r = from_quaternion(&truth).unwrap_or(crate::control::rotation::IDENTITY);
        let gyro_bias = [0.02, -0.02, 0.01];
        let accel = mul_transpose_vec(&r, &[0.0, 0.0, -G]);
        let accel = [accel[0] + 0.2, accel[1] - 0.2, accel[2]]; // 1.7 degrees of false tilt
        let mut e = Estimator::<Lab>::new();
        let mut noise = Noise(5);
        let steps = (seconds * 1000.0) as usize;
        for k in 0..steps {
            let gyro = [
                gyro_bias[0] + 0.005 * noise.gauss(),
                gyro_bias[1] + 0.005 * noise.gauss(),
                gyro_bias[2] + 0.005 * noise.gauss(),
            ];
            assert!(e.update_imu(&gyro, &accel, 0.001));
            if k % 10 == 0 && k >= 10 {
                let fix = PositionFix {
                    position: [1.0, 2.0, -3.0],
                    velocity: None,
                    attitude: Some(truth),
                    age_s: 0.01,
                };
                assert_eq!(e.update_position(&fix), FixOutcome::Accepted, "step {k}");
            }
        }
        (e, truth)
    }

    #[test]
    fn motion_capture_attitude_removes_the_tilt_the_accelerometer_bias_would_cause() {
        let (e, truth) = hover_on_motion_capture(10.0);
        let s = e.state();
        let err = angle_between(&s.attitude, &truth);
        assert!(err < 0.05f32.to_radians(), "{} deg", err.to_degrees());
        let b = e.gyro_bias();
        for (est, real) in b.iter().zip(&[0.02, -0.02, 0.01]) {
            assert!((est - real).abs() < 0.002, "bias {b:?}");
        }
        for (p, want) in s.position.iter().zip(&[1.0, 2.0, -3.0]) {
            assert!((p - want).abs() < 0.01, "{:?}", s.position);
        }
        let st = e.status();
        assert!(
            st.aligned
                && st.bias_converged
                && st.heading_aided
                && st.attitude_aided
                && st.position_aided,
            "{st:?}"
        );
        assert_eq!(st.flags() & 0b11_1111, 0b01_1111);
        assert_eq!(st.rejected_samples, 0);
    }

    #[test]
    fn a_reset_is_a_new_estimator() {
        let (mut e, _) = hover_on_motion_capture(1.0);
        assert_ne!(e.core, EstimatorCore::new());
        e.reset();
        assert_eq!(e.core, EstimatorCore::new());
    }

    #[test]
    fn an_outage_is_dead_reckoning_in_the_status() {
        let (mut e, _) = hover_on_motion_capture(2.0);
        let accel = [0.0, 0.0, -G];
        for _ in 0..3_000 {
            e.update_imu(&[0.0; 3], &accel, 0.001);
        }
        let st = e.status();
        assert!(!st.position_aided && !st.attitude_aided, "{st:?}");
        assert!((st.dead_reckoning_s - 3.0).abs() < 0.01, "{st:?}");
        assert_ne!(st.flags() & (1 << 5), 0);
    }

    #[test]
    fn no_sample_makes_the_state_non_finite() {
        let (mut e, _) = hover_on_motion_capture(1.0);
        let bad = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MAX,
            1.0e30,
            -1.0e38,
        ];
        for (i, x) in bad.iter().enumerate() {
            e.update_imu(&[*x, 0.0, 0.0], &[0.0, *x, -G], 0.001);
            e.update_imu(&[0.0; 3], &[0.0, 0.0, -G], *x);
            e.update_mag(&[*x, 1.0, 0.0]);
            e.update_baro(*x);
            let fix = PositionFix {
                position: [*x, 0.0, 0.0],
                velocity: Some([0.0, *x, 0.0]),
                attitude: Some([*x, 0.0, 0.0, 0.0]),
                age_s: if i % 2 == 0 { *x } else { 0.0 },
            };
            e.update_position(&fix);
            let s = e.state();
            assert!(
                all_finite(&s.position)
                    && all_finite(&s.velocity)
                    && all_finite(&s.attitude)
                    && all_finite(&s.angular_velocity),
                "after {x}: {s:?}"
            );
        }
        assert!(e.status().rejected_samples > 0);
    }
}
