//! The grid study behind `synth::acceptance::STRUCTURES`: the step (and, where it passes, the
//! whole acceptance) of one spec over a grid of tunings, or with `PATHS=1` along the search's
//! own damping paths.
//!
//! `cargo run --release -p synth --example tuning_grid -- specs/quad_x.toml`; the grid's axes
//! can be set as comma lists in `RF` (rate fraction), `AS`, `VS`, `PS` (separations) and
//! `IR` (integral ratio), e.g. `PS=1.5,2 IR=4`.
use rayon::prelude::*;
use synth::control::{Tuning, design_tuned};
use synth::model::Model;
use synth::sim::{Scenario, Trajectory, step_response};
use synth::verify::fly;

/// The grid values of one axis: the comma list in environment variable `var`, else `default`.
fn axis(var: &str, default: &[f64]) -> Vec<f64> {
    match std::env::var(var) {
        Ok(list) => list
            .split(',')
            .map(|v| {
                v.trim()
                    .parse()
                    .unwrap_or_else(|_| panic!("{var}: `{v}` is not a number"))
            })
            .collect(),
        Err(_) => default.to_vec(),
    }
}

fn main() {
    let path = std::env::args().nth(1).expect("usage: tuning_grid SPEC");
    let spec = synth::load(std::path::Path::new(&path)).expect("the spec loads");
    let a = &spec.airframe;
    let model = Model::from_airframe(a);
    let s = Scenario::standard("step", a.rotor_count()).expect("a step");
    let Trajectory::Step { from, to, at } = s.trajectory else {
        panic!()
    };
    let mut grid = Vec::new();
    if std::env::var("PATHS").is_ok() {
        for st in synth::acceptance::STRUCTURES {
            for d in [0.0, 0.1, 0.2, 0.25, 0.3, 0.4, 0.5, 0.75, 1.0] {
                grid.push(synth::acceptance::tuning_at(st, d, true));
            }
        }
    } else {
        for &rf in &axis("RF", &[0.45, 0.6, 0.75]) {
            for &asep in &axis("AS", &[3.0, 4.0, 5.0]) {
                for &vsep in &axis("VS", &[2.5, 3.0, 4.0]) {
                    for &psep in &axis("PS", &[2.0, 2.5, 3.0]) {
                        for &ir in &axis("IR", &[4.0, 8.0, 16.0]) {
                            grid.push(Tuning {
                                rate_fraction: rf,
                                attitude_separation: asep,
                                velocity_separation: vsep,
                                position_separation: psep,
                                integral_ratio: ir,
                                authority_capped: true,
                                lqr_tracking_share: None,
                            });
                        }
                    }
                }
            }
        }
    }
    let rows: Vec<String> = grid.par_iter().map(|t| {
        match design_tuned(a, t) {
            Err(_) => format!("{:.2} {:.1} {:.1} {:.1} {:4.0} design-error", t.rate_fraction, t.attitude_separation, t.velocity_separation, t.position_separation, t.integral_ratio),
            Ok(d) => {
                let r = fly(&model, a, &d, &s).expect("a controller for this rotor count");
                let st = step_response(&r.samples, &from, &to, at);
                let (pm, gm) = d.worst_margins();
                format!("{:.2} {:.1} {:.1} {:.1} {:4.0} settle {:.3} over {:6.2} pm {:.1} gm {:.1} env {} {}", t.rate_fraction, t.attitude_separation, t.velocity_separation, t.position_separation, t.integral_ratio, st.settling_time_s, st.overshoot_pct, pm, gm, r.metrics.envelope_ok,
                 if st.settling_time_s < 3.0 && st.overshoot_pct < 10.0 && r.metrics.envelope_ok {
                    let checks = synth::acceptance::checks(a);
                    let c = synth::acceptance::evaluate(a, &d, &checks, &synth::verify::Thresholds::DEFAULT);
                    let failed: Vec<String> = c.iter().filter(|c| !c.passed).map(|c| format!("{}={:.3}", c.name, c.figure)).collect();
                    let circle = c.iter().find(|c| c.name == "aero_circle_error_m").map_or(f64::NAN, |c| c.figure);
                    if failed.is_empty() { format!("PASS ALL (aero circle {circle:.4})") } else { format!("PASS step; fails {} (aero circle {circle:.4})", failed.join(" ")) }
                 } else {String::new()})
            }
        }
    }).collect();
    for r in rows {
        println!("{r}");
    }
}
