//! The position filter the vehicle runs (`rotorgen_runtime::estimation::position`, f32) with
//! the gains `synth::estimation` computes, against the truth: its errors must be consistent
//! with the covariance the gains were designed for (normalised estimation error squared of
//! position, velocity and accelerometer bias within the 95 % chi-square bound on at least 90 %
//! of the samples), without an inflated covariance (the RMS error near the predicted one).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rotorgen_runtime::estimation::position::{FixOutcome, PositionFilter, PositionGains};
use synth::estimation::{axis_gains, runtime_axis_gains};
use synth::spec::sensors::PositionSourceKind;

const G: f64 = 9.80665;
const NO_VELOCITY: rotorgen_runtime::estimation::position::VelocityFixGains =
    rotorgen_runtime::estimation::position::VelocityFixGains {
        position: [0.0; 3],
        velocity: [0.0; 3],
        position_sigma: 1.0,
        velocity_sigma: 0.0,
    };
/// 95 % bound of a chi-square with three degrees of freedom.
const CHI2_3_95: f64 = 7.815;

#[test]
fn the_position_filters_errors_match_its_designed_covariance() {
    let (imu_dt, fix_period, latency): (f64, f64, f64) = (0.001, 0.1, 0.05);
    let accel_sigma: f64 = 0.05; // per IMU sample, m/s^2
    let density = accel_sigma * imu_dt.sqrt();
    let bias_walk = 0.002; // m/s^3/sqrt(Hz)
    let fix_sigma = 0.5;
    let steady = axis_gains(density, bias_walk, fix_sigma, fix_period).expect("gains");
    let axis = runtime_axis_gains(density, bias_walk, fix_sigma, fix_period).expect("gains");
    let gains = PositionGains {
        horizontal: axis,
        vertical: axis,
        baro: axis,
        horizontal_velocity: NO_VELOCITY,
        vertical_velocity: NO_VELOCITY,
        gate_sigma: 5.0,
        history_period_s: 0.01,
        output_smoothing_s: 0.25,
        gravity: G as f32,
    };
    // The covariance when the estimate is compared: the posterior at the fix's time, predicted
    // over the latency (the fix corrected the past and the present was predicted from it).
    let f = nalgebra::Matrix3::new(
        1.0,
        latency,
        -latency * latency / 2.0,
        0.0,
        1.0,
        -latency,
        0.0,
        0.0,
        1.0,
    );
    let post = nalgebra::Matrix3::from_fn(|i, j| steady.posterior[i][j]);
    let (l, q2) = (latency, density * density);
    let process = nalgebra::Matrix3::new(
        l * l * l / 3.0,
        l * l / 2.0,
        0.0,
        l * l / 2.0,
        l,
        0.0,
        0.0,
        0.0,
        0.0,
    ) * q2;
    let p = f * post * f.transpose() + process;
    let inverse = p.try_inverse().expect("positive definite");
    let (mut within, mut samples) = (0usize, 0usize);
    let mut squared_position_error = 0.0;
    for run in 0..20u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(run);
        let accel_noise = Normal::new(0.0, accel_sigma).expect("normal");
        let fix_noise = Normal::new(0.0, fix_sigma).expect("normal");
        let walk = Normal::new(0.0, bias_walk * imu_dt.sqrt()).expect("normal");
        let mut filter = PositionFilter::new();
        // Truth: at rest at a random place, with an accelerometer bias that wanders.
        let start: [f64; 3] = std::array::from_fn(|_| 10.0 * fix_noise.sample(&mut rng));
        let mut bias: [f64; 3] = std::array::from_fn(|_| 0.1 * fix_noise.sample(&mut rng));
        let steps = (60.0 / imu_dt) as usize;
        let every = (fix_period / imu_dt).round() as usize;
        let delay = (latency / imu_dt).round() as usize;
        for k in 1..=steps {
            for b in bias.iter_mut() {
                *b += walk.sample(&mut rng);
            }
            let force: [f32; 3] = std::array::from_fn(|i| {
                (bias[i] + accel_noise.sample(&mut rng) - if i == 2 { G } else { 0.0 }) as f32
            });
            assert!(filter.predict(&gains, &force, imu_dt as f32));
            if k % every == 0 && k > delay {
                let fix: [f32; 3] =
                    std::array::from_fn(|i| (start[i] + fix_noise.sample(&mut rng)) as f32);
                let outcome = filter.update_position(&gains, &fix, latency as f32);
                assert_eq!(outcome, FixOutcome::Accepted, "run {run}, step {k}");
                if k as f64 * imu_dt > 30.0 {
                    // The filter's own estimate, which its covariance describes (the output blends
                    // the corrections in later).
                    let (ep, ev, eb) = (
                        filter.filter_position(),
                        filter.filter_velocity(),
                        filter.accel_bias(),
                    );
                    for i in 0..3 {
                        let e = nalgebra::Vector3::new(
                            ep[i] as f64 - start[i],
                            ev[i] as f64,
                            eb[i] as f64 - bias[i],
                        );
                        let nees = (e.transpose() * inverse * e)[(0, 0)];
                        within += usize::from(nees <= CHI2_3_95);
                        samples += 1;
                        squared_position_error += e[0] * e[0];
                    }
                }
            }
        }
    }
    let fraction = within as f64 / samples as f64;
    let rms = (squared_position_error / samples as f64).sqrt();
    let predicted = p[(0, 0)].sqrt();
    eprintln!(
        "NEES within 95 %: {:.1} % of {samples}; position rms {rms:.4} m, predicted {predicted:.4} m; \
         gains kp {:.4}, kv {:.4} 1/s, kb {:.5} 1/s^2",
        100.0 * fraction,
        steady.kp,
        steady.kv,
        steady.kb
    );
    assert!(
        fraction >= 0.9,
        "NEES within the 95 % bound on {:.1} % of {samples} samples",
        100.0 * fraction
    );
    // And not absurdly pessimistic: the covariance is not inflated to pass.
    assert!(
        rms > 0.5 * predicted && rms < 2.0 * predicted,
        "rms {rms} m, predicted {predicted} m"
    );
}

fn quad_x() -> synth::DesignedSpec {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/quad_x.toml");
    synth::load_designed(&path).expect("example")
}

/// Flies `name` on quad_x with the controller on the estimator, its sensors the spec's
/// defaults with the position source `source`, as `rotorgen simulate --estimated` does (the
/// estimator's pre-roll, GNSS's position bound).
fn fly_on_estimates(
    name: &str,
    source: PositionSourceKind,
) -> (synth::sim::RunResult, synth::verify::EstimationMetrics) {
    let scenario = synth::sim::Scenario::standard(name, 4).expect("scenario");
    fly_scenario_on_estimates(&scenario, source, |_| {}, &mut |_, _| true)
}

/// [`fly_on_estimates`] of any scenario, with the sensors changed by `adjust`, and the fixes
/// and the status seen by `watch` at every IMU update (`t`, s of flight, negative in the
/// pre-roll; return `false` to drop the tick's fix).
fn fly_scenario_on_estimates(
    scenario: &synth::sim::Scenario,
    source: PositionSourceKind,
    adjust: impl FnOnce(&mut synth::spec::sensors::Sensors),
    watch: &mut dyn FnMut(f64, &rotorgen_runtime::estimation::EstimatorStatus) -> bool,
) -> (synth::sim::RunResult, synth::verify::EstimationMetrics) {
    let spec = quad_x();
    let a = &spec.airframe;
    let period = spec.design.period();
    let mut sensors = a.sensors.resolve(1.0 / period, Some(source));
    adjust(&mut sensors);
    let config = synth::estimation::config_for(&sensors, a.body.gravity).expect("gains");
    let covariance = synth::estimation::horizontal_covariance_after_fix(&sensors).expect("cov");
    let model = synth::model::Model::from_airframe(a);
    let mut controller =
        synth::control::FlightController::new(a, &spec.design).expect("controller");
    let mut estimator = Watched {
        inner: synth::verify::HostEstimator::new(config),
        t: -(synth::verify::ESTIMATOR_PREROLL_S.max(scenario.preroll_s)),
        period,
        watch,
        drop_fix: false,
    };
    synth::verify::fly_with(
        &model,
        scenario,
        &sensors,
        covariance,
        &mut controller,
        &mut estimator,
    )
}

/// The host estimator, with a test looking on (and dropping fixes, for outages).
struct Watched<'a> {
    inner: synth::verify::HostEstimator,
    /// Flight time of the next IMU sample, s.
    t: f64,
    period: f64,
    watch: &'a mut dyn FnMut(f64, &rotorgen_runtime::estimation::EstimatorStatus) -> bool,
    drop_fix: bool,
}

impl synth::verify::ApiEstimator for Watched<'_> {
    fn update_imu(&mut self, gyro: &[f32; 3], accel: &[f32; 3], dt: f32) {
        self.inner.update_imu(gyro, accel, dt);
        let status = self.inner.status();
        self.drop_fix = !(self.watch)(self.t, &status);
        self.t += self.period;
    }
    fn update_mag(&mut self, field: &[f32; 3]) {
        self.inner.update_mag(field);
    }
    fn update_position(&mut self, fix: &rotorgen_runtime::estimation::PositionFix) {
        if !self.drop_fix {
            self.inner.update_position(fix);
        }
    }
    fn update_baro(&mut self, height_m: f32) {
        self.inner.update_baro(height_m);
    }
    fn state(&self) -> rotorgen_runtime::control::cascade::VehicleState {
        self.inner.state()
    }
    fn gyro_bias(&self) -> [f32; 3] {
        self.inner.gyro_bias()
    }
    fn status(&self) -> rotorgen_runtime::estimation::EstimatorStatus {
        self.inner.status()
    }
}

#[test]
fn hover_on_motion_capture_estimates_holds_like_the_true_state() {
    let (run, e) = fly_on_estimates("hover", PositionSourceKind::Mocap);
    eprintln!(
        "mocap hover: {:?}; max error {:.4} m",
        e, run.metrics.max_position_error_m
    );
    assert!(run.metrics.envelope_ok);
    assert!(
        run.metrics.max_position_error_m < 0.05,
        "{}",
        run.metrics.max_position_error_m
    );
    // Motion capture's attitude replaces the accelerometer's and the magnetometer's
    // corrections: measured 0.07 deg RMS against the 0.5 deg.
    assert!(e.attitude_error_rms_deg < 0.5, "{e:?}");
    assert!(e.nees_within_95_fraction >= 0.9, "{e:?}");
    // The gyro bias (typical: 0.002 rad/s per axis) is learnt to the 0.002 rad/s.
    assert!(e.gyro_bias_error_rad_s < 0.002, "{e:?}");
    assert!(e.position_error_rms_m < 0.01, "{e:?}");
}

#[test]
fn hover_on_gnss_estimates_stays_within_a_metre_and_a_half() {
    let (run, e) = fly_on_estimates("hover", PositionSourceKind::Gnss);
    eprintln!(
        "gnss hover: {:?}; max error {:.4} m",
        e, run.metrics.max_position_error_m
    );
    assert!(run.metrics.envelope_ok);
    assert!(
        run.metrics.max_position_error_m < 1.5,
        "{}",
        run.metrics.max_position_error_m
    );
    // The 0.5 deg; measured 0.41 deg on hexa_x (0.25 deg of tilt, the rest yaw: the
    // field's 63 deg inclination turns a tilt error into twice the heading error).
    assert!(e.attitude_error_rms_deg <= 0.5, "{e:?}");
    assert!(e.nees_within_95_fraction >= 0.9, "{e:?}");
    assert!(e.rejected_samples == 0, "{e:?}");
    // The GNSS velocity is fused: with position alone the RMS velocity error was 0.64 m/s.
    assert!(e.velocity_error_rms_m_s < 0.2, "{e:?}");
}

#[test]
fn the_helix_on_motion_capture_estimates_tracks_within_its_acceptance_limit() {
    let (run, e) = fly_on_estimates("helix", PositionSourceKind::Mocap);
    eprintln!(
        "mocap helix: {:?}; max error {:.4} m",
        e, run.metrics.max_position_error_m
    );
    assert!(run.metrics.envelope_ok);
    // Measured 0.04 deg RMS against the 1.5 deg.
    assert!(e.attitude_error_rms_deg < 0.5, "{e:?}");
    assert!(
        run.metrics.max_position_error_m < synth::verify::HELIX_ERROR_M,
        "{}",
        run.metrics.max_position_error_m
    );
}

/// Accelerates north at 1 m/s^2 for `seconds` with the thrust tilted to do it (pitch
/// `-atan(1 / g)`, 5.8 deg), the accelerometer reading the true specific force (along body z,
/// `|f| = sqrt(g^2 + 1)`: its gravity direction is wrong by the whole tilt), with exact GNSS
/// fixes (10 Hz, 0.1 s late) when `fixes`; returns the tilt error at the end, degrees.
fn tilt_error_accelerating(fixes: bool, seconds: f64) -> f64 {
    use rotorgen_runtime::estimation::{EstimatorCore, PositionFix};
    let config = synth::estimation::config_for(&synth::sim::sensors::typical(), G).expect("gains");
    let a = 1.0;
    let pitch = -(a / G).atan();
    let truth = nalgebra::UnitQuaternion::from_euler_angles(0.0, pitch, 0.0);
    let mut e = EstimatorCore::new();
    let dt = 0.001;
    // Aligned and placed at rest first, as before a take-off.
    let level = [0.0f32, 0.0, -G as f32];
    for k in 0..2_000 {
        e.update_imu(&config, &[0.0; 3], &level, dt as f32);
        if fixes && k % 100 == 0 {
            let fix = PositionFix {
                position: [0.0; 3],
                velocity: Some([0.0; 3]),
                attitude: None,
                age_s: 0.1,
            };
            e.update_position(&config, &fix);
        }
    }
    let force = (truth.inverse() * nalgebra::Vector3::new(a, 0.0, -G)).map(|x| x as f32);
    let steps = (seconds / dt) as usize;
    for k in 0..steps {
        // The pitch-over itself is instantaneous: the gyro sees it as one large sample.
        let gyro = if k == 0 {
            [0.0, (pitch / dt) as f32, 0.0]
        } else {
            [0.0; 3]
        };
        e.update_imu(&config, &gyro, &[force.x, force.y, force.z], dt as f32);
        let t = k as f64 * dt;
        if fixes && k % 100 == 0 && t >= 0.1 {
            let then = t - 0.1;
            let fix = PositionFix {
                position: [(0.5 * a * then * then) as f32, 0.0, 0.0],
                velocity: Some([(a * then) as f32, 0.0, 0.0]),
                attitude: None,
                age_s: 0.1,
            };
            e.update_position(&config, &fix);
        }
    }
    let q = e.state().attitude;
    let est = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
        f64::from(q[3]),
    ));
    (truth * nalgebra::Vector3::z())
        .angle(&(est * nalgebra::Vector3::z()))
        .to_degrees()
}

#[test]
fn gnss_velocity_holds_the_tilt_while_the_vehicle_accelerates() {
    // Unaided, the accelerometer's gravity direction (body z) drags the estimate towards
    // level within a few of the filter's time constants; aided, the fixes' velocity keeps
    // it within a fraction of a degree.
    let unaided = tilt_error_accelerating(false, 5.0);
    let aided = tilt_error_accelerating(true, 5.0);
    assert!(unaided > 4.0, "unaided tilt error {unaided} deg");
    assert!(
        aided < 1.0,
        "aided tilt error {aided} deg, unaided {unaided} deg"
    );
}

#[test]
fn the_helix_on_gnss_estimates_keeps_the_attitude_within_a_degree_and_a_half() {
    let (run, e) = fly_on_estimates("helix", PositionSourceKind::Gnss);
    eprintln!(
        "gnss helix: {e:?}; max error {:.4} m",
        run.metrics.max_position_error_m
    );
    assert!(run.metrics.envelope_ok);
    assert!(e.attitude_error_rms_deg <= 1.5, "{e:?}");
    assert!(e.nees_within_95_fraction >= 0.9, "{e:?}");
}

#[test]
fn a_ten_second_gnss_outage_in_hover_is_dead_reckoning_in_the_status_and_stays_upright() {
    let mut scenario = synth::sim::Scenario::standard("hover", 4).expect("scenario");
    scenario.duration = 20.0;
    // Dead reckoning drifts metres: the envelope's position bound is not what is tested.
    scenario.envelope.max_position_error_m = 50.0;
    let outage = 4.0..14.0;
    let (mut longest, mut flagged, mut aided_after) = (0.0f32, true, false);
    let (run, e) = fly_scenario_on_estimates(
        &scenario,
        PositionSourceKind::Gnss,
        |_| {},
        &mut |t, status| {
            let out = outage.contains(&t);
            // Half a second after the last fix the status says so, bit 5 with it.
            if t > outage.start + 0.6 && out {
                flagged &= !status.position_aided && status.flags() & (1 << 5) != 0;
                longest = longest.max(status.dead_reckoning_s);
            }
            if t > outage.end + 1.0 {
                aided_after = status.position_aided;
            }
            !out
        },
    );
    eprintln!(
        "gnss outage: {e:?}; max error {:.3} m",
        run.metrics.max_position_error_m
    );
    assert!(
        flagged,
        "the status did not report dead reckoning throughout"
    );
    assert!((longest - 10.0).abs() < 0.2, "dead reckoning {longest} s");
    assert!(aided_after, "no longer aided after the outage");
    assert!(e.longest_dead_reckoning_s > 9.9, "{e:?}");
    // Upright: through the outage the tilt stays what hovering in place asks for (the attitude
    // does not need the fixes); when they return the filter is placed again and the vehicle
    // flies back the metres it drifted, within its limits.
    let tilt = |s: &&synth::sim::Sample| s.euler[0].hypot(s.euler[1]).to_degrees();
    let in_outage = run
        .samples
        .iter()
        .filter(|s| outage.contains(&s.t))
        .map(|s| tilt(&s))
        .fold(0.0, f64::max);
    let overall = run.samples.iter().map(|s| tilt(&s)).fold(0.0, f64::max);
    eprintln!("tilt: {in_outage:.1} deg in the outage, {overall:.1} deg overall");
    assert!(in_outage < 10.0, "tilt {in_outage} deg in the outage");
    assert!(overall < 60.0, "tilt {overall} deg");
    assert!(
        run.metrics.flown_s >= scenario.duration - 0.01,
        "{:?}",
        run.metrics
    );
}

#[test]
fn a_large_gyro_bias_is_learnt_within_ten_seconds_of_hover() {
    // The 0.02 rad/s initial bias (here the standard deviation of each axis's draw),
    // started cold in the air: no pre-roll, 10 s of hover on GNSS, over several draws.
    let spec = quad_x();
    let a = &spec.airframe;
    let period = spec.design.period();
    let mut sensors = a
        .sensors
        .resolve(1.0 / period, Some(PositionSourceKind::Gnss));
    sensors.gyro_bias = 0.02;
    let config = synth::estimation::config_for(&sensors, a.body.gravity).expect("gains");
    let model = synth::model::Model::from_airframe(a);
    let mut judged = 0;
    for seed in 0..=8 {
        let mut scenario = synth::sim::Scenario::standard("hover", 4)
            .expect("scenario")
            .on_sensors(&sensors, period);
        scenario.duration = 10.0;
        scenario.seed = seed;
        scenario.envelope.max_position_error_m = synth::verify::GNSS_HOLD_M;
        let mut controller =
            synth::control::FlightController::new(a, &spec.design).expect("controller");
        let mut estimator = synth::verify::HostEstimator::new(config);
        let (run, e) = synth::verify::fly_api_estimated(
            &model,
            &scenario,
            None,
            &mut controller,
            &mut estimator,
        );
        let estimated = synth::verify::ApiEstimator::gyro_bias(&estimator);
        eprintln!(
            "seed {seed}: gyro bias 0.02: {e:?}; drawn {:?}, estimated {estimated:?}",
            run.gyro_bias
        );
        // A small draw tests little: only those of at least 0.015 rad/s are judged.
        if run.gyro_bias.norm() < 0.015 {
            continue;
        }
        judged += 1;
        // Every axis to the 0.002 rad/s for 0.02 rad/s, scaled with the draw's largest
        // axis above that (the filter's learning is linear in the bias; draw 8's yaw is
        // 0.034). Yaw holds it because a tilt correction also takes back the heading error
        // the magnetometer made of that tilt (the field's 63 deg inclination doubles it),
        // which the yaw bias would otherwise learn (0.004 rad/s on seed 0's draw before).
        let largest = run.gyro_bias.amax();
        let limit = 0.002 * (largest / 0.02).max(1.0);
        for axis in 0..3 {
            let error = (f64::from(estimated[axis]) - run.gyro_bias[axis]).abs();
            assert!(
                error < limit,
                "seed {seed} axis {axis}: {estimated:?} against {:?} (limit {limit})",
                run.gyro_bias
            );
        }
    }
    assert!(judged >= 3, "only {judged} draws of at least 0.015 rad/s");
}

/// The host estimator with its position reported `offset_m` north of the estimate: a
/// mis-mounted antenna or a wrong datum, which the checks must catch.
struct Offset {
    inner: synth::verify::HostEstimator,
    offset_m: f32,
}

impl synth::verify::ApiEstimator for Offset {
    fn update_imu(&mut self, gyro: &[f32; 3], accel: &[f32; 3], dt: f32) {
        self.inner.update_imu(gyro, accel, dt);
    }
    fn update_mag(&mut self, field: &[f32; 3]) {
        self.inner.update_mag(field);
    }
    fn update_position(&mut self, fix: &rotorgen_runtime::estimation::PositionFix) {
        self.inner.update_position(fix);
    }
    fn update_baro(&mut self, height_m: f32) {
        self.inner.update_baro(height_m);
    }
    fn state(&self) -> rotorgen_runtime::control::cascade::VehicleState {
        let mut s = self.inner.state();
        s.position[0] += self.offset_m;
        s
    }
    fn gyro_bias(&self) -> [f32; 3] {
        self.inner.gyro_bias()
    }
    fn status(&self) -> rotorgen_runtime::estimation::EstimatorStatus {
        self.inner.status()
    }
}

#[test]
fn the_checks_on_estimates_fail_an_estimator_that_is_five_centimetres_off() {
    let spec = quad_x();
    let a = &spec.airframe;
    let period = spec.design.period();
    let sensors = a
        .sensors
        .resolve(1.0 / period, Some(PositionSourceKind::Mocap));
    let config = synth::estimation::config_for(&sensors, a.body.gravity).expect("gains");
    let check = |offset_m: f32| {
        let mut controller =
            synth::control::FlightController::new(a, &spec.design).expect("controller");
        let mut estimator = Offset {
            inner: synth::verify::HostEstimator::new(config),
            offset_m,
        };
        synth::verify::check_estimated(
            a,
            &sensors,
            synth::verify::Check::Hover,
            &mut controller,
            &mut estimator,
            None,
        )
    };
    assert!(check(0.0).is_ok(), "{:?}", check(0.0));
    let off = check(0.05);
    assert!(off.is_err(), "a 5 cm offset passed: {off:?}");
}

#[test]
fn a_two_hundred_run_gnss_campaign_holds_within_a_metre_and_a_half_with_a_consistent_filter() {
    // The Monte Carlo on the default sensors (GNSS 0.5 m / 0.8 m, 10 Hz, 0.1 s late):
    // the campaign's 1 m step with wind, gusts and model spreads, every run on estimates.
    let spec = quad_x();
    let runs = synth::campaign::run_on(
        &spec.airframe,
        &spec.design,
        Some((&spec.sensors, &spec.estimator)),
        None,
        0..=199,
        &|| {},
    )
    .expect("a runtime controller");
    let passed = runs.iter().filter(|r| r.envelope_ok).count();
    let hold =
        synth::campaign::Distribution::of(runs.iter().map(|r| r.max_position_error_m).collect());
    let estimation: Vec<_> = runs.iter().filter_map(|r| r.estimation).collect();
    let nees = estimation
        .iter()
        .map(|e| e.nees_within_95_fraction)
        .sum::<f64>()
        / estimation.len() as f64;
    let attitude = synth::campaign::Distribution::of(
        estimation
            .iter()
            .map(|e| e.attitude_error_rms_deg)
            .collect(),
    );
    eprintln!(
        "gnss campaign: {passed}/200 in the envelope, hold {hold:?}, NEES {nees:.3}, attitude RMS {attitude:?}"
    );
    assert_eq!(passed, 200);
    assert!(hold.p95 < 1.5, "{hold:?}");
    // Measured 0.962 pooled over the runs' fixes after the start-up.
    assert!(nees >= 0.9, "NEES within 95 % on {nees:.3} of the fixes");
    assert!(attitude.median < 0.5, "{attitude:?}");
}
