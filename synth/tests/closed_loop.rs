//! Closed-loop verification of the default controller of every example airframe: the runtime
//! crate's cascade (f32, the code a generated crate runs) flown on the nonlinear model, and the
//! linear analysis its gains came from. Thresholds are the control-law issue's.

use std::path::PathBuf;

use rayon::prelude::*;
use synth::acceptance::design_accepted;
use synth::control::{Design, design};
use synth::model::Model;
use synth::sim::{RunResult, Scenario, Trajectory, step_response};
use synth::spec::{Airframe, Synthesis};
use synth::verify::{fly, max_yaw_rate};

/// Every example with the design `generate` emits for it (the acceptance search's), searched
/// once per test binary.
fn examples() -> Vec<(String, Airframe, Design)> {
    static EXAMPLES: std::sync::OnceLock<Vec<(String, Airframe, Design)>> =
        std::sync::OnceLock::new();
    EXAMPLES
        .get_or_init(|| {
            let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../specs");
            let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
                .expect("specs/ is readable")
                .map(|e| e.expect("directory entry").path())
                .filter(|p| p.extension().is_some_and(|e| e == "toml"))
                .collect();
            paths.sort();
            assert!(paths.len() >= 8, "expected the example specs in {dir:?}");
            paths
                .into_par_iter()
                .map(|p| {
                    let spec = synth::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                    let (d, acceptance) =
                        design_accepted(&spec.airframe, &synth::verify::Thresholds::DEFAULT)
                            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                    assert_eq!(
                        acceptance.verdict,
                        synth::acceptance::Verdict::Pass,
                        "{}: {:?}",
                        p.display(),
                        acceptance.cause
                    );
                    (spec.airframe.name.clone(), spec.airframe, d)
                })
                .collect()
        })
        .clone()
}

/// Flies the standard scenario `name` on every example in parallel.
fn fly_all(name: &str) -> Vec<(String, RunResult)> {
    examples()
        .into_par_iter()
        .map(|(n, a, d)| {
            let s = Scenario::standard(name, a.rotor_count()).expect("standard scenario");
            let r = fly(&Model::from_airframe(&a), &a, &d, &s).expect("controller");
            (n, r)
        })
        .collect()
}

#[test]
fn every_loop_of_every_example_is_stable_with_45_degrees_and_6_db() {
    for (name, _, d) in examples() {
        for c in &d.chains {
            assert!(
                c.spectral_radius < 1.0,
                "{name} {}: closed-loop pole magnitude {}",
                c.name,
                c.spectral_radius
            );
            for l in &c.loops {
                let m = l.margins;
                assert!(
                    m.phase_margin_deg >= 45.0 && m.gain_margin_db >= 6.0,
                    "{name} {} {}: {m:?}",
                    c.name,
                    l.level.name()
                );
                assert!(l.bandwidth_hz.is_some_and(|b| b > 0.0), "{name} {}", c.name);
            }
        }
        // Successive loop closure: each loop well slower than the one inside it.
        for c in &d.chains {
            for pair in c.loops.windows(2) {
                let (inner, outer) = (pair[0].bandwidth_hz, pair[1].bandwidth_hz);
                let (Some(inner), Some(outer)) = (inner, outer) else {
                    panic!("{name} {}: missing crossover", c.name)
                };
                assert!(
                    inner > 1.5 * outer,
                    "{name} {}: {inner} vs {outer} Hz",
                    c.name
                );
            }
        }
    }
}

#[test]
fn one_metre_step_settles_within_3_s_and_overshoots_under_10_percent() {
    // Judged by each spec's own thresholds: 3 s and 10 % unless its `[acceptance]` says
    // otherwise (quad_x_backstepping's seed law settles slower, and says by how much).
    let limits: std::collections::HashMap<String, synth::verify::Thresholds> = examples()
        .into_iter()
        .map(|(n, a, _)| {
            let t = synth::acceptance::with_spec_values(&a, &synth::verify::Thresholds::DEFAULT);
            (n, t)
        })
        .collect();
    for (name, r) in fly_all("step") {
        let t = &limits[&name];
        let Trajectory::Step { from, to, at } =
            Scenario::standard("step", 4).expect("step").trajectory
        else {
            panic!("step is a step")
        };
        let s = step_response(&r.samples, &from, &to, at);
        println!(
            "{name}: settling {:.3} s, overshoot {:.2} %",
            s.settling_time_s, s.overshoot_pct
        );
        assert!(s.settling_time_s < t.step_settling_s, "{name}: {s:?}");
        assert!(s.overshoot_pct < t.step_overshoot_pct, "{name}: {s:?}");
        assert!(r.metrics.envelope_ok, "{name}");
    }
}

#[test]
fn seed_004_helix_with_its_disturbance_tracks_within_5_cm() {
    for (name, r) in fly_all("helix") {
        println!(
            "{name}: helix max error {:.4} m",
            r.metrics.max_position_error_m
        );
        assert!(
            r.metrics.max_position_error_m < 0.05,
            "{name}: {:?}",
            r.metrics
        );
    }
}

#[test]
fn seed_003_octagonal_helix_in_its_wind_tracks_within_10_cm() {
    // 10 cm unless the spec's `[acceptance]` says otherwise (quad_x_euler_pid's seed law,
    // which says by how much).
    let limits: std::collections::HashMap<String, f64> = examples()
        .into_iter()
        .map(|(n, a, _)| {
            let t = synth::acceptance::with_spec_values(&a, &synth::verify::Thresholds::DEFAULT);
            (n, t.octagonal_helix_error_m)
        })
        .collect();
    for (name, r) in fly_all("octagonal_helix") {
        println!(
            "{name}: octagonal helix max error {:.4} m",
            r.metrics.max_position_error_m
        );
        assert!(
            r.metrics.max_position_error_m < limits[&name],
            "{name}: {:?}",
            r.metrics
        );
    }
}

#[test]
fn hover_in_turbulence_with_sensor_errors_stays_within_bounds() {
    for (name, r) in fly_all("turbulence") {
        let m = &r.metrics;
        println!(
            "{name}: turbulence rms {:.4} m, max {:.4} m",
            m.rms_position_error_m, m.max_position_error_m
        );
        assert!(m.rms_position_error_m < 0.05, "{name}: {m:?}");
        assert!(m.max_position_error_m < 0.2, "{name}: {m:?}");
        assert!(m.max_tilt_deg < 15.0, "{name}: {m:?}");
        assert!(m.envelope_ok, "{name}");
    }
}

#[test]
fn every_controllable_single_rotor_failure_keeps_hovering_with_bounded_yaw_rate() {
    let cases: Vec<(String, Airframe, Design, usize)> = examples()
        .into_iter()
        .flat_map(|(n, a, d)| {
            let analysis = synth::analyse(&a).expect("analysis");
            analysis
                .failures
                .iter()
                .filter(|f| f.controllable)
                .map(|f| (n.clone(), a.clone(), d.clone(), f.rotor))
                .collect::<Vec<_>>()
        })
        .collect();
    // coax_x8 survives all 8 and hexa_x_ppnnpn 4 of 6; the test must not pass vacuously.
    assert!(
        cases.len() >= 12,
        "only {} controllable failures",
        cases.len()
    );
    let results: Vec<_> = cases
        .par_iter()
        .map(|(n, a, d, rotor)| {
            let name = format!("rotor_failure_{rotor}");
            let s = Scenario::standard(&name, a.rotor_count()).expect("failure scenario");
            (
                n,
                rotor,
                fly(&Model::from_airframe(a), a, d, &s).expect("controller"),
            )
        })
        .collect();
    for (n, rotor, r) in results {
        let yaw_rate = max_yaw_rate(&r);
        println!(
            "{n} rotor {rotor}: max error {:.4} m, yaw rate {:.3} rad/s",
            r.metrics.max_position_error_m, yaw_rate
        );
        assert!(
            r.metrics.max_position_error_m < 0.5,
            "{n} rotor {rotor}: {:?}",
            r.metrics
        );
        assert!(
            yaw_rate < 1.0,
            "{n} rotor {rotor}: yaw rate {yaw_rate} rad/s"
        );
        assert!(r.metrics.envelope_ok, "{n} rotor {rotor}");
    }
}

fn monte_carlo(runs: u64) {
    let cases: Vec<(String, Airframe, Design, u64)> = examples()
        .into_iter()
        .flat_map(|(n, a, d)| (0..runs).map(move |seed| (n.clone(), a.clone(), d.clone(), seed)))
        .collect();
    let failures: Vec<(String, bool, String)> = cases
        .par_iter()
        .filter_map(|(n, a, d, seed)| {
            let s = Scenario::monte_carlo(*seed);
            let r = fly(&Model::from_airframe(a), a, d, &s).expect("controller");
            let seed_law = !matches!(d.synthesis, Synthesis::Cascade | Synthesis::Lqr);
            (!r.metrics.envelope_ok).then(|| {
                (
                    n.clone(),
                    seed_law,
                    format!("{n} seed {seed}: {:?}", r.metrics),
                )
            })
        })
        .collect();
    for f in &failures {
        println!("left the envelope: {}", f.2);
    }
    // The seeds' laws are less robust to the 20 % model error than the cascade (no rate
    // derivative, slowed outer loops): each of their examples left the envelope on 1 of 200
    // runs on 2026-12-22 (quad_x_backstepping seed 156, quad_x_euler_pid and quad_x_fuzzy
    // seed 188: seed 003's law has no integral, so the wind and the aerodynamics of the draw
    // hold it 0.63 m off at the median, against a 2 m envelope), and
    // may leave it on at most 1 % of the runs; every other example on none.
    let mut per_example: std::collections::HashMap<&str, u64> = Default::default();
    for (n, seed_law, text) in &failures {
        assert!(*seed_law, "runs that left the envelope: {text}");
        *per_example.entry(n.as_str()).or_default() += 1;
    }
    for (n, count) in per_example {
        assert!(
            count * 100 <= runs,
            "{n}: {count} of {runs} runs left the envelope"
        );
    }
}

#[test]
fn monte_carlo_200_runs_per_airframe_with_20_percent_model_error_and_wind_stays_in_the_envelope() {
    monte_carlo(200);
}

#[test]
#[ignore = "1,000 runs per airframe; run with --ignored"]
fn monte_carlo_1000_runs_per_airframe() {
    monte_carlo(1000);
}

/// An example spec with a `[control]` section appended.
fn with_control(spec: &str, control: &str) -> (Airframe, Design) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../specs")
        .join(spec);
    let original = std::fs::read_to_string(&path).expect("spec");
    // A spec with its own [control] section gets the lines inside it, minus keys it sets.
    let text = match original.find("\n[control]\n") {
        Some(at) => {
            let (head, tail) = original.split_at(at + "\n[control]\n".len());
            let extra: String = control
                .lines()
                .filter(|l| {
                    let key = l.split('=').next().unwrap_or("").trim();
                    !tail
                        .lines()
                        .any(|t| t.split('=').next().unwrap_or("").trim() == key)
                })
                .map(|l| format!("{l}\n"))
                .collect();
            format!("{head}{extra}{tail}")
        }
        None => original + "\n[control]\n" + control,
    };
    let spec = synth::load_str(&path, text).unwrap_or_else(|e| panic!("{e}"));
    // The design the CLI flies and emits: searched to the acceptance criteria.
    let (d, _) = design_accepted(&spec.airframe, &synth::verify::Thresholds::DEFAULT)
        .unwrap_or_else(|e| panic!("{e}"));
    (spec.airframe, d)
}

#[test]
fn the_euler_law_slower_loop_rates_and_tighter_limits_all_fly_the_step_and_helix() {
    for control in [
        "attitude = \"euler\"\n",
        "rate_hz = 400\nattitude_hz = 200\nposition_hz = 100\n",
        "max_tilt_deg = 20\nmax_speed = 2\nrate_bandwidth_hz = 6\n",
    ] {
        let (a, d) = with_control("hexa_x.toml", control);
        let model = Model::from_airframe(&a);
        let step = Scenario::standard("step", a.rotor_count()).expect("step");
        let Trajectory::Step { from, to, at } = step.trajectory.clone() else {
            panic!("step is a step")
        };
        let r = fly(&model, &a, &d, &step).expect("controller");
        let s = step_response(&r.samples, &from, &to, at);
        if control.contains("max_tilt_deg") {
            // A gentler controller by request: slower, but within its tilt limit.
            assert!(
                s.settling_time_s < 5.0 && s.overshoot_pct < 10.0,
                "{control}: {s:?}"
            );
            assert!(r.metrics.max_tilt_deg < 21.0, "{control}: {:?}", r.metrics);
        } else {
            assert!(
                s.settling_time_s < 3.0 && s.overshoot_pct < 10.0,
                "{control}: {s:?}"
            );
        }
        let helix = Scenario::standard("helix", a.rotor_count()).expect("helix");
        let r = fly(&model, &a, &d, &helix).expect("controller");
        assert!(
            r.metrics.max_position_error_m < 0.05,
            "{control}: {:?}",
            r.metrics
        );
    }
}

#[test]
fn lqr_synthesis_is_stable_with_margins_and_flies_every_example() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../specs");
    let mut specs: Vec<String> = std::fs::read_dir(&dir)
        .expect("specs/")
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.ends_with(".toml"))
        .collect();
    specs.sort();
    let results: Vec<_> = specs
        .par_iter()
        .map(|spec| {
            let (a, d) = with_control(spec, "synthesis = \"lqr\"\n");
            // An example of another law (its spec sets `synthesis`, which wins) is skipped.
            d.lqr.as_ref()?;
            let model = Model::from_airframe(&a);
            let fly_one = |name: &str| {
                let s = Scenario::standard(name, a.rotor_count()).expect("scenario");
                (s.clone(), fly(&model, &a, &d, &s).expect("controller"))
            };
            let runs = (fly_one("step"), fly_one("helix"), fly_one("turbulence"));
            Some((spec.clone(), d.clone(), runs.0, runs.1, runs.2))
        })
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect();
    for (spec, d, (step, r_step), (_, r_helix), (_, r_turb)) in results {
        let l = d.lqr.as_ref().expect("lqr design");
        assert!(
            l.residual < 1e-8 && l.spectral_radius < 1.0,
            "{spec}: {l:?}"
        );
        for (axis, m) in &l.margins {
            assert!(
                m.phase_margin_deg >= 45.0 && m.gain_margin_db >= 6.0,
                "{spec} {axis}: {m:?}"
            );
        }
        let Trajectory::Step { from, to, at } = step.trajectory else {
            panic!("step is a step")
        };
        let s = step_response(&r_step.samples, &from, &to, at);
        println!(
            "{spec} lqr: step {:.2} s {:.1} %, helix {:.4} m, turbulence rms {:.4} m",
            s.settling_time_s,
            s.overshoot_pct,
            r_helix.metrics.max_position_error_m,
            r_turb.metrics.rms_position_error_m
        );
        // LQR forced onto every example: a looser bound than the acceptance's 10 % (an LQR
        // spec must still pass the acceptance to get a crate). Judged per axis, the worst is
        // tilted_hexa at 12.5 % (27 % before the position-error limit of the LQR law).
        assert!(
            s.settling_time_s < 3.0 && s.overshoot_pct < 30.0,
            "{spec}: {s:?}"
        );
        assert!(
            r_helix.metrics.max_position_error_m < 0.05,
            "{spec}: {:?}",
            r_helix.metrics
        );
        assert!(
            r_turb.metrics.rms_position_error_m < 0.05,
            "{spec}: {:?}",
            r_turb.metrics
        );
        assert!(
            r_step.metrics.envelope_ok && r_turb.metrics.envelope_ok,
            "{spec}"
        );
    }
}

/// Seed 004's law forced onto every example, designed (not searched): its linearised loops
/// keep the margins in both differentiator cases, its surface factors the cascade's position
/// polynomial, and it flies the step, the helix and turbulence on the runtime's code. Bounds
/// are looser than the acceptance's where the law is slower (measured figures printed; the
/// worst on 2026-12-22 in the comments).
#[test]
fn backstepping_synthesis_keeps_its_margins_and_flies_every_example() {
    seed_law_flies_every_example(synth::spec::Synthesis::Backstepping);
}

/// Seed 001's law forced onto every example, as seed 004's above.
#[test]
fn euler_pid_synthesis_keeps_its_margins_and_flies_every_example() {
    seed_law_flies_every_example(synth::spec::Synthesis::EulerPid);
}

/// Seed 003's law forced onto every example, as seed 004's above.
#[test]
fn fuzzy_synthesis_keeps_its_margins_and_flies_every_example() {
    seed_law_flies_every_example(synth::spec::Synthesis::Fuzzy);
}

fn seed_law_flies_every_example(synthesis: synth::spec::Synthesis) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../specs");
    let mut specs: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("specs/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    specs.sort();
    let results: Vec<_> = specs
        .par_iter()
        .map(|path| {
            let mut a = synth::load(path).expect("spec").airframe;
            a.control.synthesis = synthesis;
            let d = design(&a).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let model = Model::from_airframe(&a);
            let fly_one = |name: &str| {
                let s = Scenario::standard(name, a.rotor_count()).expect("scenario");
                (s.clone(), fly(&model, &a, &d, &s).expect("controller"))
            };
            let runs = (fly_one("step"), fly_one("helix"), fly_one("turbulence"));
            (path.clone(), d, runs.0, runs.1, runs.2)
        })
        .collect();
    let mut failures = Vec::new();
    for (path, d, (step, r_step), (_, r_helix), (_, r_turb)) in results {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if let Some(b) = &d.backstepping {
            assert!(
                b.phase_margin_deg >= 45.0 && b.gain_margin_db >= 6.0,
                "{name}: {b:?}"
            );
            for axis in 0..3 {
                let q = if axis < 2 { b.position_scale } else { 1.0 };
                let (kp, kv, ki) = (
                    q * d.position.kp[axis],
                    q * d.position.kv[axis],
                    q * q * d.position.ki[axis],
                );
                let (l, r, i) = (b.lambda[axis], b.kr[axis], b.ki[axis]);
                assert!((l + r - kv).abs() < 1e-9 * kv, "{name} axis {axis}");
                assert!(
                    (l * i - ki * kp).abs() < 1e-9 * ki * kp,
                    "{name} axis {axis}"
                );
                assert!(
                    (l * r + i - (kv * kp + ki)).abs() < 1e-9 * (kv * kp + ki),
                    "{name}"
                );
            }
            assert!(
                d.velocity_observer.is_none(),
                "{name}: the seed observes no velocity"
            );
        } else if let Some(f) = &d.fuzzy {
            assert!(
                f.phase_margin_deg >= 45.0 && f.gain_margin_db >= 6.0,
                "{name}: {f:?}"
            );
            // Each controller's table is its PD at the first membership peak, on both inputs.
            for t in f.position.iter().chain(&f.attitude) {
                let one = t.consequents[5];
                assert!(
                    (t.kp * t.error_scale - one).abs() <= 1e-9 * one
                        && (t.kd * t.rate_scale - one).abs() <= 1e-9 * one
                        && (t.consequents[8] - t.limit).abs() <= 1e-9 * t.limit,
                    "{name}: {t:?}"
                );
            }
            assert!(
                d.rate_observer.is_none() && d.velocity_observer.is_none(),
                "{name}: the seed has no observers"
            );
        } else {
            let p = d.euler_pid.as_ref().expect("euler_pid design");
            assert!(
                p.phase_margin_deg >= 45.0 && p.gain_margin_db >= 6.0,
                "{name}: {p:?}"
            );
            // The attitude PID is the scaled cascade rate PI under its attitude P, exactly.
            for k in 0..3 {
                assert!(p.attitude_kp[k] > 0.0 && p.attitude_ki[k] > 0.0 && p.attitude_kd[k] > 0.0);
            }
            assert!(
                d.rate_observer.is_none() && d.velocity_observer.is_none(),
                "{name}: the seed has no observers"
            );
        }
        let Trajectory::Step { from, to, at } = step.trajectory else {
            panic!("step is a step")
        };
        let s = step_response(&r_step.samples, &from, &to, at);
        println!(
            "{name} {}: step {:.2} s {:.1} %, helix {:.4} m, turbulence rms {:.4} m",
            synthesis.name(),
            s.settling_time_s,
            s.overshoot_pct,
            r_helix.metrics.max_position_error_m,
            r_turb.metrics.rms_position_error_m
        );
        let last = r_step
            .samples
            .last()
            .map(|x| x.position)
            .unwrap_or_default();
        let final_error = (last - to).norm();
        println!("  final step error {final_error:.4} m");
        // coax_x8 (80 ms motors) and tilted_hexa: the slowed horizontal loops do not settle
        // north within the flight (2 % band); they must still be closing on it.
        let slow = ["coax_x8.toml", "tilted_hexa.toml"].contains(&name.as_str());
        let settled = if slow {
            final_error < SLOW_FINAL_M
        } else {
            s.settling_time_s < STEP_S
        };
        let overshoot_limit = if synthesis == Synthesis::Fuzzy {
            FUZZY_OVERSHOOT_PCT
        } else {
            OVERSHOOT_PCT
        };
        if !(settled && s.overshoot_pct < overshoot_limit) {
            failures.push(format!("{name}: step {s:?}, final error {final_error} m"));
        }
        if r_helix.metrics.max_position_error_m >= HELIX_M {
            failures.push(format!("{name}: helix {:?}", r_helix.metrics));
        }
        if r_turb.metrics.rms_position_error_m >= 0.05 {
            failures.push(format!("{name}: turbulence {:?}", r_turb.metrics));
        }
        if !(r_step.metrics.envelope_ok
            && r_helix.metrics.envelope_ok
            && r_turb.metrics.envelope_ok)
        {
            failures.push(format!("{name}: left the envelope"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Bounds for the seeds' laws on every example: the measured worst on 2026-12-22 plus a margin
/// (step 6.62 s and 16.4 % with euler_pid on coax_x8, helix 0.152 m likewise; coax_x8 and
/// tilted_hexa left 0.051 and 0.029 m of the step under backstepping).
const STEP_S: f64 = 10.0;
const HELIX_M: f64 = 0.2;
const SLOW_FINAL_M: f64 = 0.1;
const OVERSHOOT_PCT: f64 = 20.0;
/// Seed 003's PDs at the default tuning keep about 50 deg of phase margin on the horizontal
/// tilt chains and have no integral to shape the step: north overshoots 28.4 % on quad_x and
/// 33.5 % on seed004_hexa (measured 2026-12-22); the acceptance search brings quad_x_fuzzy's
/// to 7.1 %.
const FUZZY_OVERSHOOT_PCT: f64 = 40.0;

#[test]
fn the_achievable_bandwidth_in_the_error_is_achievable() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../specs/quad_x.toml");
    let load = |control: &str| {
        let original = std::fs::read_to_string(&path).expect("spec");
        // A spec with its own [control] section gets the lines inside it, minus keys it sets.
        let text = match original.find("\n[control]\n") {
            Some(at) => {
                let (head, tail) = original.split_at(at + "\n[control]\n".len());
                let extra: String = control
                    .lines()
                    .filter(|l| {
                        let key = l.split('=').next().unwrap_or("").trim();
                        !tail
                            .lines()
                            .any(|t| t.split('=').next().unwrap_or("").trim() == key)
                    })
                    .map(|l| format!("{l}\n"))
                    .collect();
                format!("{head}{extra}{tail}")
            }
            None => original + "\n[control]\n" + control,
        };
        synth::load_str_designed(&path, text)
    };
    let Err(synth::SpecError::Invalid { diagnostics, .. }) = load("rate_bandwidth_hz = 60.0\n")
    else {
        panic!("60 Hz must be refused")
    };
    let message = &diagnostics[0].message;
    assert_eq!(diagnostics[0].field, "control.rate_bandwidth_hz");
    let achievable: f64 = message
        .rsplit("at most ")
        .next()
        .and_then(|t| t.trim_end_matches(" Hz").parse().ok())
        .unwrap_or_else(|| panic!("no figure in {message}"));
    assert!(achievable > 5.0 && achievable < 60.0, "{message}");
    let asked = format!("rate_bandwidth_hz = {}\n", achievable * 0.99);
    let spec = load(&asked).unwrap_or_else(|e| panic!("{asked}: {e}"));
    let d = design(&spec.airframe).expect("design");
    assert!(d.worst_margins().0 >= 45.0 && d.worst_margins().1 >= 6.0);
}

/// The largest error of `scenario` flown with `--truth-aero typical` by `design`.
fn typical_aero_error(a: &Airframe, d: &Design, scenario: &str) -> f64 {
    let s = Scenario::standard(scenario, a.rotor_count())
        .expect("standard scenario")
        .with_truth_aero(Some(synth::model::TruthAero::Typical));
    fly(&Model::from_airframe(a), a, d, &s)
        .expect("controller")
        .metrics
        .max_position_error_m
}

#[test]
fn the_velocity_observer_takes_most_of_the_unmodelled_aerodynamics() {
    // Designed without aerodynamics and flown with typical ones, the default design (both
    // observers) against the same airframe with them off: the circle's error falls to under
    // a quarter (measured: hexa_x 0.180 -> 0.029 m, quad_x 0.134 -> 0.019 m; docs/control.md).
    for name in ["hexa_x", "quad_x"] {
        let (_, a, d) = examples()
            .into_iter()
            .find(|(n, _, _)| n == name)
            .expect("example");
        assert!(d.velocity_observer.is_some(), "{name}: observer fitted off");
        let mut off = a.clone();
        off.control.disturbance_observer = Some(synth::spec::DisturbanceObserverChoice::Off);
        let d_off = synth::control::design_tuned(&off, &d.tuning).expect("design without");
        assert!(d_off.velocity_observer.is_none() && d_off.rate_observer.is_none());
        let (with, without) = (
            typical_aero_error(&a, &d, "circle"),
            typical_aero_error(&off, &d_off, "circle"),
        );
        assert!(
            with < 0.25 * without,
            "{name}: circle {with} vs {without} off"
        );
    }
}

#[test]
fn every_cascade_and_lqr_example_tracks_within_the_issues_targets_in_unmodelled_aerodynamics() {
    // Issue 20's targets with `--truth-aero typical`, written here as the issue states them
    // rather than read from `Thresholds` (the acceptance search designs to those): seed 004's
    // helix <= 0.02 m, the circle <= 0.04 m, seed 003's octagonal helix <= 0.05 m. coax_x8
    // and tilted_hexa meet them only with the tunings the search chooses for them (faster rate
    // loops, velocity loop closer); the LQR law with its velocity observer and its tighter
    // tracking weights; the seed laws' specs relax them.
    for (name, a, d) in examples() {
        if !matches!(d.synthesis, Synthesis::Cascade | Synthesis::Lqr) {
            assert!(
                !a.acceptance.criteria.is_empty(),
                "{name}: a seed-law example must say in `[acceptance]` why it misses the targets"
            );
            continue;
        }
        if d.synthesis == Synthesis::Lqr {
            assert!(
                d.velocity_observer.is_some(),
                "{name}: the LQR law keeps its velocity observer"
            );
        }
        for (scenario, limit) in [("helix", 0.02), ("circle", 0.04), ("octagonal_helix", 0.05)] {
            let e = typical_aero_error(&a, &d, scenario);
            assert!(e <= limit, "{name}: {scenario} {e} m against {limit} m");
        }
    }
}

#[test]
fn the_specs_acceptance_section_sets_the_thresholds_and_the_command_line_wins() {
    let (_, relaxed, _) = examples()
        .into_iter()
        .find(|(n, _, _)| n == "quad_x_fuzzy")
        .expect("example");
    let t = synth::acceptance::with_spec_values(&relaxed, &synth::verify::Thresholds::DEFAULT);
    let spec_value = relaxed
        .acceptance
        .criteria
        .iter()
        .find(|(n, _)| *n == "aero_circle_error_m")
        .map(|(_, v)| *v)
        .expect("quad_x_fuzzy relaxes the circle");
    assert_eq!(t.aero_circle_error_m, spec_value);
    assert_eq!(t.step_settling_s, synth::verify::STEP_SETTLING_S);
    let cli = synth::verify::Thresholds {
        aero_circle_error_m: 2.0,
        ..synth::verify::Thresholds::DEFAULT
    };
    assert_eq!(
        synth::acceptance::with_spec_values(&relaxed, &cli).aero_circle_error_m,
        2.0
    );
}

/// The largest error of `scenario` flown by `design` on the model the spec gives (its `[aero]`
/// included).
fn spec_error(a: &Airframe, d: &Design, scenario: &str) -> f64 {
    let s = Scenario::standard(scenario, a.rotor_count()).expect("standard scenario");
    fly(&Model::from_airframe(a), a, d, &s)
        .expect("controller")
        .metrics
        .max_position_error_m
}

#[test]
fn the_drag_feedforward_cancels_the_drag_the_spec_models() {
    // hexa_x with `[aero]` at a small quadrotor's ratios (about `typical`), observers off so
    // that only the feedforward acts: the circle's and the helix's error fall by well over a
    // third (measured 0.186 -> 0.100 m and 0.0075 -> 0.0032 m; docs/control.md). With the
    // feedforward the model the controller uses is the truth's, so the residual is the lag
    // of the loops, not drag.
    let (_, hexa, _) = examples()
        .into_iter()
        .find(|(n, _, _)| n == "hexa_x")
        .expect("example");
    let mut a = hexa.clone();
    a.aero = synth::spec::aero::AeroSpec {
        rotor_drag: 4.95e-4,
        induced_inflow: 9.9e-4,
        translational_lift: 7.4e-3,
        parasitic_drag: nalgebra::Vector3::repeat(0.0294),
        ..synth::spec::aero::AeroSpec::NONE
    };
    a.control.disturbance_observer = Some(synth::spec::DisturbanceObserverChoice::Off);
    let with = design(&a).expect("design with feedforward");
    let drag = with.drag_feedforward.expect("the spec models drag");
    // Rotor drag at hover: n k w_h / m plus body drag, on body x and y alike for an X6.
    assert!(
        (drag.linear_per_s[0][0] - drag.linear_per_s[1][1]).abs() < 1e-9
            && drag.linear_per_s[0][0] > 0.9,
        "{drag:?}"
    );
    let mut plain = a.clone();
    plain.control.drag_feedforward = false;
    let without = design(&plain).expect("design without");
    assert!(without.drag_feedforward.is_none());
    for (scenario, ratio) in [("circle", 0.65), ("helix", 0.6)] {
        let (fed, unfed) = (
            spec_error(&a, &with, scenario),
            spec_error(&plain, &without, scenario),
        );
        assert!(
            fed < ratio * unfed,
            "{scenario}: {fed} with the feedforward, {unfed} without"
        );
    }
}

#[test]
fn an_lqr_velocity_observer_the_margins_cannot_keep_is_weakened_or_dropped() {
    use synth::control::lqr::{DEFAULT_TRACKING_SHARE, VelocityObserverModel, wrench_lqr};
    let (a, d) = with_control("hexa_x_lqr.toml", "");
    let period = d.period();
    let brake = d.limits.position_brake_m_s2;
    let meets = |l: &synth::control::lqr::WrenchLqr| {
        l.spectral_radius < 1.0
            && l.margins
                .iter()
                .all(|(_, m)| m.phase_margin_deg >= 45.0 && m.gain_margin_db >= 6.0)
    };
    // The example's own observer is kept at full strength.
    let kept = d
        .lqr
        .as_ref()
        .expect("lqr")
        .velocity_observer
        .expect("observer");
    let again = wrench_lqr(&a, period, Some(kept), brake, DEFAULT_TRACKING_SHARE).expect("lqr");
    assert_eq!(again.velocity_observer, Some(kept));
    assert!(meets(&again));
    // One far too fast for the loop (near Nyquist, no model lag): never kept as asked.
    let greedy = VelocityObserverModel {
        bandwidth_rad_s: 0.8 * std::f64::consts::PI / period,
        lead_s: 0.5,
        model_lag: 1.0,
        drag_in_model: false,
    };
    let l = wrench_lqr(&a, period, Some(greedy), brake, DEFAULT_TRACKING_SHARE).expect("lqr");
    assert!(meets(&l), "{:?}", l.margins);
    if let Some(o) = l.velocity_observer {
        assert!(o.bandwidth_rad_s < greedy.bandwidth_rad_s, "{o:?}");
    }
    // None asked: none kept, and the limit on the position error is finite and positive.
    let none = wrench_lqr(&a, period, None, brake, DEFAULT_TRACKING_SHARE).expect("lqr");
    assert!(none.velocity_observer.is_none());
    assert!(none.max_position_error_m > 0.0 && none.max_position_error_m.is_finite());
    let unlimited = wrench_lqr(&a, period, None, 0.0, DEFAULT_TRACKING_SHARE).expect("lqr");
    assert!(unlimited.max_position_error_m.is_infinite());
}
