//! Prints the markdown table of `docs/control.md`: for each example airframe (or each spec given
//! on the command line), the default controller's crossovers and margins from the linear
//! analysis, and what it achieves in the standard scenarios on the nonlinear model.
//!
//! `cargo run --release -p synth --example control_table > /tmp/table.md`

use std::path::PathBuf;

use rayon::prelude::*;
use synth::model::Model;
use synth::sim::{Scenario, Trajectory, step_response};
use synth::verify::{fly, max_yaw_rate};

fn main() {
    let mut paths: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if paths.is_empty() {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../specs");
        paths = std::fs::read_dir(&dir)
            .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        paths.retain(|p| p.extension().is_some_and(|e| e == "toml"));
        paths.sort();
    }
    println!(
        "| airframe | rate / attitude / velocity / position crossover, Hz (roll) | worst PM, deg | worst GM, dB | step settling, s | step overshoot, % | helix max, m | octagonal helix max, m | turbulence RMS, m | controllable failures: worst error m, yaw rate rad/s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let rows: Vec<String> = paths
        .par_iter()
        .map(|path| {
            let spec = match synth::load_accepted(path, &synth::verify::Thresholds::DEFAULT) {
                Ok(s) => s,
                Err(e) => return format!("| {} | {e} |", path.display()),
            };
            let a = &spec.airframe;
            let d = spec.design.clone();
            let model = Model::from_airframe(a);
            let run = |name: &str| {
                Scenario::standard(name, a.rotor_count()).and_then(|s| fly(&model, a, &d, &s))
            };
            let crossovers: Vec<String> = d.chains[0]
                .loops
                .iter()
                .map(|l| l.bandwidth_hz.map_or("-".into(), |b| format!("{b:.2}")))
                .collect();
            let (pm, gm) = d.worst_margins();
            let step = Scenario::standard("step", a.rotor_count()).and_then(|s| {
                let Trajectory::Step { from, to, at } = s.trajectory else {
                    return None;
                };
                let r = fly(&model, a, &d, &s)?;
                Some(step_response(&r.samples, &from, &to, at))
            });
            let max = |name: &str| {
                run(name).map_or("-".into(), |r| {
                    format!("{:.4}", r.metrics.max_position_error_m)
                })
            };
            let failures: Vec<(f64, f64)> = synth::analyse(a)
                .map(|an| {
                    an.failures
                        .iter()
                        .filter(|f| f.controllable)
                        .filter_map(|f| run(&format!("rotor_failure_{}", f.rotor)))
                        .map(|r| (r.metrics.max_position_error_m, max_yaw_rate(&r)))
                        .collect()
                })
                .unwrap_or_default();
            let failure_cell = if failures.is_empty() {
                "none controllable".to_string()
            } else {
                let e = failures.iter().map(|f| f.0).fold(0.0, f64::max);
                let y = failures.iter().map(|f| f.1).fold(0.0, f64::max);
                format!("{} of them: {e:.3}, {y:.3}", failures.len())
            };
            format!(
                "| {} | {} | {pm:.1} | {gm:.1} | {} | {} | {} | {} | {} | {failure_cell} |",
                a.name,
                crossovers.join(" / "),
                step.as_ref()
                    .map_or("-".into(), |s| format!("{:.2}", s.settling_time_s)),
                step.as_ref()
                    .map_or("-".into(), |s| format!("{:.1}", s.overshoot_pct)),
                max("helix"),
                max("octagonal_helix"),
                run("turbulence").map_or("-".into(), |r| format!(
                    "{:.4}",
                    r.metrics.rms_position_error_m
                )),
            )
        })
        .collect();
    for row in rows {
        println!("{row}");
    }
}
