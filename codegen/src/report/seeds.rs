//! The report's comparison with the seeds' experiments: each paper's own test flown by this
//! spec's law and by rotorgen's cascade on the same airframe, with the paper's figure beside
//! them where it gives one (docs/control.md has the same table on the seeds' airframes).

use rayon::prelude::*;
use synth::control::{Design, FlightController};
use synth::model::Model;
use synth::sim::Scenario;
use synth::spec::{Airframe, Synthesis};

use super::figures::fmt;
use super::{Section, Table};

/// Seed 004's two and seed 003's one, flown as the standard scenarios of those names.
const TRACKING: [(&str, &str, &str); 3] = [
    (
        "helix",
        "seed 004: helix with D_Omega, max tracking error after 2 s, m",
        "below 0.2",
    ),
    (
        "rectangle",
        "seed 004: rectangle with D_Omega, max tracking error after 2 s, m",
        "below 0.2",
    ),
    (
        "octagonal_helix",
        "seed 003: octagonal helix in 0.5 sin(t) N wind, max tracking error, m",
        "none given",
    ),
];

/// The figures of one law: the three tracking errors, then the roll step's rise time (s) and
/// steady-state error (deg); NaN where it could not be flown.
fn figures(airframe: &Airframe, design: &Design) -> Vec<f64> {
    let model = Model::from_airframe(airframe);
    let mut out: Vec<f64> = TRACKING
        .par_iter()
        .map(|(name, _, _)| {
            Scenario::standard(name, airframe.rotor_count())
                .and_then(|s| {
                    let mut c = FlightController::new(airframe, design)?;
                    Some(synth::verify::fly_api(&model, &s, &mut c))
                })
                .map_or(f64::NAN, |r| r.metrics.max_position_error_m)
        })
        .collect();
    match synth::experiments::attitude_step(airframe, design, 0, 10.0, true) {
        Some(s) => out.extend([s.rise_time_s, s.steady_state_error_deg]),
        None => out.extend([f64::NAN; 2]),
    }
    out
}

/// The section: this law against the cascade (designed for the same airframe without the
/// acceptance search, as `design` gives it) when the law is not the cascade.
pub fn section(spec: &synth::DesignedSpec) -> Result<Section, String> {
    let a = &spec.airframe;
    let law = spec.design.synthesis;
    let ours = figures(a, &spec.design);
    let cascade = if law == Synthesis::Cascade {
        None
    } else {
        let mut c = a.clone();
        c.control.synthesis = Synthesis::Cascade;
        let d = synth::control::design(&c).map_err(|e| format!("the cascade's design: {e}"))?;
        Some(figures(&c, &d))
    };
    let mut rows_text: Vec<(String, String)> = TRACKING
        .iter()
        .map(|(_, what, paper)| (what.to_string(), paper.to_string()))
        .collect();
    rows_text.push((
        "seed 001: 10 deg roll step with sensor errors, rise 10 to 90 %, s".into(),
        "0.5".into(),
    ));
    rows_text.push((
        "seed 001: the same, mean error over the last of 4 s held, deg".into(),
        "below 1".into(),
    ));
    let rows = rows_text
        .into_iter()
        .enumerate()
        .map(|(k, (what, paper))| {
            let mut row = vec![
                what,
                paper,
                fmt(ours.get(k).copied().unwrap_or(f64::NAN), 4),
            ];
            if let Some(c) = &cascade {
                row.push(fmt(c.get(k).copied().unwrap_or(f64::NAN), 4));
            }
            row
        })
        .collect();
    let mut header = vec![
        "experiment".into(),
        "paper (its own law and airframe)".into(),
        format!("this spec's `{}` law", law.name()),
    ];
    if cascade.is_some() {
        header.push("rotorgen's cascade, same airframe".into());
    }
    Ok(Section {
        title: "The seeds' experiments".into(),
        text: "Each paper's own test flown on this airframe's nonlinear model: seed 004's helix \
               and rectangle with its torque disturbance, seed 003's octagonal helix in its \
               wind, seed 001's attitude step (through the attitude command). The papers fly \
               their own airframes without motor lag; docs/control.md compares the laws on \
               the seeds' airframes."
            .into(),
        tables: vec![Table {
            caption: "The seeds' experiments".into(),
            header,
            rows,
        }],
        figures: Vec::new(),
    })
}
