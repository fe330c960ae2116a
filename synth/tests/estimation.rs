//! The position filter the vehicle runs (`rotorgen_runtime::estimation::position`, f32) with
//! the gains `synth::estimation` computes, against the truth: its errors must be consistent
//! with the covariance the gains were designed for (normalised estimation error squared within
//! the 95 % chi-square bound on at least 90 % of the samples), and the f32 run must agree with
//! the f64 steady-state prediction of its error.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rotorgen_runtime::estimation::position::{FixOutcome, PositionFilter, PositionGains};
use synth::estimation::{axis_gains, runtime_axis_gains};

const G: f64 = 9.80665;
/// 95 % bound of a chi-square with two degrees of freedom.
const CHI2_2_95: f64 = 5.991;

#[test]
fn the_position_filters_errors_match_its_designed_covariance() {
    let (imu_dt, fix_period, latency): (f64, f64, f64) = (0.001, 0.1, 0.05);
    let accel_sigma: f64 = 0.05; // per IMU sample, m/s^2
    let density = accel_sigma * imu_dt.sqrt();
    let fix_sigma = 0.5;
    let steady = axis_gains(density, fix_sigma, fix_period).expect("gains");
    let axis = runtime_axis_gains(density, fix_sigma, fix_period).expect("gains");
    let gains = PositionGains {
        horizontal: axis,
        vertical: axis,
        baro: axis,
        gate_sigma: 5.0,
        history_period_s: 0.01,
        gravity: G as f32,
    };
    // The covariance when the estimate is compared: the posterior at the fix's time, predicted
    // over the latency (the fix corrected the past and the present was predicted from it).
    let post = steady.posterior;
    let (l, q2) = (latency, density * density);
    let p = [
        [
            post[0][0] + l * (post[0][1] + post[1][0]) + l * l * post[1][1] + q2 * l * l * l / 3.0,
            post[0][1] + l * post[1][1] + q2 * l * l / 2.0,
        ],
        [
            post[1][0] + l * post[1][1] + q2 * l * l / 2.0,
            post[1][1] + q2 * l,
        ],
    ];
    let det = p[0][0] * p[1][1] - p[0][1] * p[1][0];
    let inverse = [
        [p[1][1] / det, -p[0][1] / det],
        [-p[1][0] / det, p[0][0] / det],
    ];
    let (mut within, mut samples) = (0usize, 0usize);
    let mut squared_position_error = 0.0;
    for run in 0..20u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(run);
        let accel_noise = Normal::new(0.0, accel_sigma).expect("normal");
        let fix_noise = Normal::new(0.0, fix_sigma).expect("normal");
        let mut f = PositionFilter::new();
        // Truth: a random walk in acceleration the filter does not know, kept small.
        let (mut pos, mut vel) = ([0.0f64; 3], [0.0f64; 3]);
        let mut history: Vec<[f64; 6]> = Vec::new();
        let steps = (60.0 / imu_dt) as usize;
        let delay = (latency / imu_dt) as usize;
        for k in 1..=steps {
            let true_accel: [f64; 3] = std::array::from_fn(|_| accel_noise.sample(&mut rng));
            for i in 0..3 {
                pos[i] += vel[i] * imu_dt + 0.5 * true_accel[i] * imu_dt * imu_dt;
                vel[i] += true_accel[i] * imu_dt;
            }
            history.push([pos[0], pos[1], pos[2], vel[0], vel[1], vel[2]]);
            // The accelerometer measures the true specific force; its noise is the process
            // noise the filter was designed for (the truth's acceleration here).
            let force = [0.0f32, 0.0, -G as f32];
            assert!(f.predict(&gains, &force, imu_dt as f32));
            if k % (fix_period / imu_dt) as usize == 0 && k > delay {
                let then = history[k - 1 - delay];
                let fix: [f32; 3] =
                    std::array::from_fn(|i| (then[i] + fix_noise.sample(&mut rng)) as f32);
                let outcome = f.update_position(&gains, &fix, latency as f32);
                assert_eq!(outcome, FixOutcome::Accepted, "run {run}, step {k}");
                if k as f64 * imu_dt > 10.0 {
                    let (ep, ev) = (f.position(), f.velocity());
                    for i in 0..3 {
                        let e = [ep[i] as f64 - pos[i], ev[i] as f64 - vel[i]];
                        let nees = e[0] * (inverse[0][0] * e[0] + inverse[0][1] * e[1])
                            + e[1] * (inverse[1][0] * e[0] + inverse[1][1] * e[1]);
                        within += usize::from(nees <= CHI2_2_95);
                        samples += 1;
                        squared_position_error += e[0] * e[0];
                    }
                }
            }
        }
    }
    let fraction = within as f64 / samples as f64;
    let rms = (squared_position_error / samples as f64).sqrt();
    eprintln!(
        "NEES within 95 %: {:.1} % of {samples}; position rms {rms:.4} m, predicted {:.4} m; gains kp {:.4}, kv {:.4} 1/s",
        100.0 * fraction,
        p[0][0].sqrt(),
        steady.kp,
        steady.kv
    );
    assert!(
        fraction >= 0.9,
        "NEES within the 95 % bound on {:.1} % of {samples} samples",
        100.0 * fraction
    );
    // And not absurdly pessimistic: the covariance is not inflated to pass.
    let predicted = p[0][0].sqrt();
    assert!(
        rms > 0.5 * predicted && rms < 2.0 * predicted,
        "rms {rms} m, predicted {predicted} m"
    );
}
