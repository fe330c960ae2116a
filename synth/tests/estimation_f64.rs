//! The vehicle's f32 estimator against an f64 host run of the same equations, written here
//! independently (nalgebra, the equations as the runtime's module docs state them, latency by
//! literal replay instead of the runtime's propagated corrections): over a minute of a rotating
//! IMU and of late fixes they must agree to what f32 rounding explains, so a wrong sign, a
//! dropped term or a latency shortcut in the runtime shows as a gap orders of magnitude larger.

use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rotorgen_runtime::estimation::attitude::{AttitudeFilter, AttitudeGains};
use rotorgen_runtime::estimation::position::{FixOutcome, PositionFilter, PositionGains};

const G: f64 = 9.80665;

fn config() -> rotorgen_runtime::estimation::EstimatorConfig {
    let mut sensors = synth::sim::sensors::mocap();
    // No velocity or attitude in the fixes: the position-only gains, on every axis.
    if let Some(p) = &mut sensors.position {
        p.attitude_noise_rad = None;
        p.velocity_noise_m_s = None;
    }
    synth::estimation::config_for(&sensors, G).expect("gains")
}

/// Seed 002's explicit complementary filter in f64: the accelerometer's up direction against
/// the estimate's, weighted down off g; `b' = -k_I w`, `R' = R [gyro - b + k_P w]x`.
struct ReferenceAttitude {
    q: UnitQuaternion<f64>,
    bias: Vector3<f64>,
    aligned: bool,
}

impl ReferenceAttitude {
    fn update(&mut self, g: &AttitudeGains, gyro: &Vector3<f64>, accel: &Vector3<f64>, dt: f64) {
        let norm = accel.norm();
        if !self.aligned {
            // Level, zero yaw: the shortest arc taking the measured down onto world down.
            self.q = UnitQuaternion::rotation_between(&(-accel / norm), &Vector3::z())
                .expect("not upside down");
            self.aligned = true;
            return;
        }
        let deviation = (norm / f64::from(g.gravity) - 1.0).abs();
        let weight = (1.0 - deviation / f64::from(g.accel_tolerance)).max(0.0);
        let measured = accel / norm;
        let estimated = self.q.inverse() * Vector3::new(0.0, 0.0, -1.0);
        let w = measured.cross(&estimated) * weight;
        let max = f64::from(g.max_bias);
        self.bias = (self.bias - w * f64::from(g.ki) * dt).map(|b| b.clamp(-max, max));
        let omega = gyro - self.bias + w * f64::from(g.kp);
        self.q *= UnitQuaternion::from_scaled_axis(omega * dt);
    }
}

#[test]
fn the_attitude_filter_in_f32_matches_its_equations_in_f64() {
    let config = config();
    let g = config.attitude;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let noise = Normal::new(0.0, 1.0).expect("normal");
    let dt = 0.001;
    let true_bias = Vector3::new(0.01, -0.015, 0.005);
    let mut truth = UnitQuaternion::from_euler_angles(0.05, -0.03, 0.4);
    let mut f32_filter = AttitudeFilter::new();
    let mut f64_filter = ReferenceAttitude {
        q: UnitQuaternion::identity(),
        bias: Vector3::zeros(),
        aligned: false,
    };
    let (mut worst_angle, mut worst_bias) = (0.0f64, 0.0f64);
    for k in 0..60_000 {
        let t = k as f64 * dt;
        // A rotating vehicle: a slow coning of roll and pitch rates and a steady yaw rate.
        let rate = Vector3::new(0.3 * (0.7 * t).sin(), 0.2 * (0.5 * t).cos(), 0.25);
        let gyro = rate + true_bias + Vector3::from_fn(|_, _| 0.003 * noise.sample(&mut rng));
        let accel = truth.inverse() * Vector3::new(0.0, 0.0, -G)
            + Vector3::from_fn(|_, _| 0.03 * noise.sample(&mut rng));
        let as32 = |v: &Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        assert!(f32_filter.update_imu(&g, &as32(&gyro), &as32(&accel), dt as f32));
        // The reference takes exactly the f32 samples, so only the arithmetic differs.
        let back = |v: [f32; 3]| Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]));
        f64_filter.update(&g, &back(as32(&gyro)), &back(as32(&accel)), dt);
        truth *= UnitQuaternion::from_scaled_axis(rate * dt);
        let q = f32_filter.attitude();
        let q32 = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            f64::from(q[0]),
            f64::from(q[1]),
            f64::from(q[2]),
            f64::from(q[3]),
        ));
        worst_angle = worst_angle.max(q32.angle_to(&f64_filter.q));
        worst_bias = worst_bias.max((back(f32_filter.bias()) - f64_filter.bias).norm());
    }
    // The filter itself is good to a few tenths of a degree here; f32 and f64 agree to far
    // less (measured: printed below).
    eprintln!("f32 against f64: attitude {worst_angle:.2e} rad, bias {worst_bias:.2e} rad/s");
    assert!(worst_angle < 2e-4, "attitude {worst_angle} rad apart");
    assert!(worst_bias < 2e-5, "bias {worst_bias} rad/s apart");
    // And both are near the truth (the check is of an estimator that works).
    assert!(
        (f64_filter.bias - true_bias).norm() < 2e-3,
        "{:?}",
        f64_filter.bias
    );
}

/// One axis of the position filter in f64, with latency handled by replay: at a fix `age`
/// seconds old the state then is restored, corrected by `K e`, and predicted forward again
/// through the logged inputs.
struct ReferenceAxis {
    /// (p, v, b) after each IMU step, and the specific force of that step.
    log: Vec<([f64; 3], f64)>,
    placed_fixes: u32,
}

impl ReferenceAxis {
    fn state(&self) -> [f64; 3] {
        self.log.last().map_or([0.0; 3], |(x, _)| *x)
    }

    fn predict(x: [f64; 3], force: f64, dt: f64) -> [f64; 3] {
        let a = force - x[2];
        [x[0] + x[1] * dt + 0.5 * a * dt * dt, x[1] + a * dt, x[2]]
    }

    fn step(&mut self, force: f64, dt: f64) {
        let x = Self::predict(self.state(), force, dt);
        self.log.push((x, force));
    }

    fn fix(
        &mut self,
        gains: &rotorgen_runtime::estimation::position::AxisGains,
        z: f64,
        steps_ago: usize,
        dt: f64,
    ) {
        let at = self.log.len() - 1 - steps_ago;
        let mut x = self.log[at].0;
        let e = z - x[0];
        if self.placed_fixes == 0 {
            x[0] += e;
        } else {
            let kp = f64::from(gains.kp);
            let mean = 1.0 / (f64::from(self.placed_fixes) + 1.0);
            x[0] += kp.max(mean) * e;
            x[1] += f64::from(gains.kv) * e;
            x[2] += f64::from(gains.kb) * e;
        }
        self.placed_fixes += 1;
        self.log[at].0 = x;
        for i in at + 1..self.log.len() {
            let force = self.log[i].1;
            self.log[i].0 = Self::predict(self.log[i - 1].0, force, dt);
        }
    }
}

#[test]
fn the_position_filter_in_f32_matches_a_replaying_kalman_filter_in_f64() {
    let config = config();
    let gains: PositionGains = config.position;
    let dt = f64::from(config.imu_period_s);
    let latency_steps = 10; // 10 ms: the history keeps every IMU step, so times match exactly
    assert!((f64::from(gains.history_period_s) - dt).abs() < 1e-9);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let noise = Normal::new(0.0, 1.0).expect("normal");
    let mut runtime = PositionFilter::new();
    let mut reference = ReferenceAxis {
        log: vec![([0.0; 3], 0.0)],
        placed_fixes: 0,
    };
    // From rest (the first fix places the position, not the velocity).
    let truth = |t: f64| 2.0 * (1.0 - (0.4 * t).cos());
    let accel = |t: f64| 0.32 * (0.4 * t).cos();
    let (mut worst_p, mut worst_v) = (0.0f64, 0.0f64);
    for k in 1..=60_000usize {
        let t = k as f64 * dt;
        // North only: a 0.05 m/s^2 accelerometer bias and noise on the true acceleration.
        let force = accel(t) + 0.05 + 0.02 * noise.sample(&mut rng);
        let f32_force = force as f32;
        assert!(runtime.predict(&gains, &[f32_force, 0.0, -G as f32], dt as f32));
        reference.step(f64::from(f32_force), dt);
        if k % 10 == 0 && k > latency_steps {
            let then = (k - latency_steps) as f64 * dt;
            let z = (truth(then) + 0.001 * noise.sample(&mut rng)) as f32;
            let outcome =
                runtime.update_position(&gains, &[z, 0.0, 0.0], (latency_steps as f64 * dt) as f32);
            assert_eq!(outcome, FixOutcome::Accepted, "fix at step {k}");
            reference.fix(&gains.horizontal, f64::from(z), latency_steps, dt);
        }
        let x = reference.state();
        // The filter's own estimate (the output it hands a controller blends the corrections in
        // later, `PositionGains::output_smoothing_s`).
        worst_p = worst_p.max((f64::from(runtime.filter_position()[0]) - x[0]).abs());
        worst_v = worst_v.max((f64::from(runtime.filter_velocity()[0]) - x[1]).abs());
    }
    eprintln!("f32 against f64: position {worst_p:.2e} m, velocity {worst_v:.2e} m/s");
    // Position stays within 4 m (f32 resolves 5e-7 m there).
    assert!(worst_p < 1e-4, "position {worst_p} m apart");
    assert!(worst_v < 1e-3, "velocity {worst_v} m/s apart");
}
