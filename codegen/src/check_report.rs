//! The human-readable and JSON reports of `rotorgen check`.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;
use synth::analysis::{Analysis, Authority, CONTROLLABILITY_TOLERANCE, Failure};
use synth::effectiveness::WRENCH_AXES;
use synth::spec::LoadedSpec;

use crate::diagnostics::{DiagnosticJson, to_json};

/// The `--json` document: the analysis plus the spec's warnings.
#[derive(Debug, Serialize)]
pub struct CheckJson<'a> {
    /// Everything the analysis computed.
    #[serde(flatten)]
    pub analysis: &'a Analysis,
    /// The synthesised controller: gains, limits, per-loop bandwidths and margins, poles.
    pub control: &'a synth::control::Design,
    /// Warnings about the spec (the check passed despite them).
    pub warnings: Vec<DiagnosticJson>,
}

/// Builds the `--json` document.
pub fn json(spec: &LoadedSpec, analysis: &Analysis, control: &synth::control::Design) -> String {
    let doc = CheckJson {
        analysis,
        control,
        warnings: spec
            .warnings
            .iter()
            .map(|d| to_json(&spec.path, &spec.text, d))
            .collect(),
    };
    // Serialising plain numbers and strings cannot fail; an empty object is never printed silently
    // because the fallback names the failure.
    serde_json::to_string_pretty(&doc)
        .unwrap_or_else(|e| format!("{{\"error\": \"serialisation failed: {e}\"}}"))
}

/// Why a failure case is or is not controllable, in words.
pub fn verdict(failure: &Failure, nominal: Option<&Authority>) -> String {
    if let Some(why) = &failure.undetermined {
        return format!("UNDETERMINED (counted as not controllable): {why}");
    }
    if failure.controllable {
        return "controllable: hovers with two-sided roll, pitch and yaw control".into();
    }
    if failure.verdict == synth::analysis::Verdict::HoverWithoutYaw {
        return "hovers without yaw control: roll, pitch and thrust kept, yaw given up (the vehicle spins)".into();
    }
    let Some(a) = failure.authority.as_ref() else {
        return "cannot hover: no zero-torque hover on the remaining rotors".into();
    };
    let mut lost = Vec::new();
    for (k, (range, nominal)) in a
        .axes()
        .iter()
        .zip(nominal.map(Authority::axes).unwrap_or([[0.0; 2]; 3]))
        .enumerate()
    {
        let tolerance = CONTROLLABILITY_TOLERANCE * (nominal[1] - nominal[0]).abs();
        let axis = WRENCH_AXES[3 + k];
        if range[0] >= -tolerance {
            lost.push(format!("no negative {axis}"));
        }
        if range[1] <= tolerance {
            lost.push(format!("no positive {axis}"));
        }
    }
    format!(
        "cannot hover: the remaining rotors balance, but {}",
        lost.join(", ")
    )
}

fn range(r: [f64; 2]) -> String {
    format!("{:+.4} .. {:+.4}", r[0], r[1])
}

/// The readable report.
pub fn text(spec: &LoadedSpec, analysis: &Analysis, control: &synth::control::Design) -> String {
    let a = &spec.airframe;
    let h = &analysis.hover;
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(w, "rotorgen check: {} ({})", a.name, display(&spec.path));
    if let Some(d) = &a.description {
        let _ = writeln!(w, "  {}", d.lines().next().unwrap_or(""));
    }
    let _ = writeln!(
        w,
        "  {} rotors, mass {:.3} kg, weight {:.3} N, max upward thrust {:.3} N",
        analysis.rotor_count, a.body.mass, analysis.weight_n, analysis.max_thrust_n
    );
    let _ = writeln!(
        w,
        "  thrust-to-weight {:.2} (thrust margin {:+.0} % over hover)",
        h.thrust_to_weight,
        (h.thrust_to_weight - 1.0) * 100.0
    );

    let _ = writeln!(w, "\nRotors (body FRD, m; speeds rad/s)");
    let _ = writeln!(
        w,
        "  {:>2}  {:>24}  {:>21}  {:>4}  {:>9}  {:>9}  {:>13}  {:>8}  {:>6}  {:>6}",
        "#",
        "position x y z",
        "axis x y z",
        "spin",
        "ct",
        "cm",
        "speed range",
        "hover w",
        "speed",
        "thrust"
    );
    for (i, r) in a.rotors.iter().enumerate() {
        let _ = writeln!(
            w,
            "  {:>2}  {:>+7.4} {:>+7.4} {:>+7.4}  {:>+6.3} {:>+6.3} {:>+6.3}  {:>4}  {:>9.3e}  {:>9.3e}  {:>6.0}..{:<5.0}  {:>8.1}  {:>5.1}%  {:>5.1}%",
            i + 1,
            r.position.x,
            r.position.y,
            r.position.z,
            r.axis.x,
            r.axis.y,
            r.axis.z,
            r.spin.as_str(),
            r.ct,
            r.cm,
            r.omega_min,
            r.omega_max,
            h.omega[i],
            h.speed_fraction[i] * 100.0,
            h.thrust_fraction[i] * 100.0,
        );
    }
    let _ = writeln!(
        w,
        "  hover throttle: `speed` = omega/omega_max, `thrust` = u/omega_max^2 (share of the rotor's maximum thrust)"
    );

    let _ = writeln!(
        w,
        "\nEffectiveness matrix B (wrench per unit w^2; N and N m per rad^2/s^2), rank {} of 6",
        analysis.rank
    );
    for (row, name) in analysis.effectiveness.iter().zip(WRENCH_AXES) {
        let cells: Vec<String> = row.iter().map(|x| format!("{x:>+11.4e}")).collect();
        let _ = writeln!(w, "  {name}  {}", cells.join(" "));
    }

    let _ = writeln!(
        w,
        "\nHover (minimum-norm u for thrust = weight, zero torque)"
    );
    let _ = writeln!(
        w,
        "  {}",
        if h.feasible {
            "feasible: every rotor within its speed limits".to_string()
        } else if h.feasible_within_limits {
            "minimum-norm solution leaves the speed limits, but another split of thrust hovers within them".to_string()
        } else {
            "INFEASIBLE within the speed limits".to_string()
        }
    );

    let _ = writeln!(
        w,
        "\nTorque authority at hover thrust (N m; other torques and lateral forces held at zero)"
    );
    match &analysis.authority {
        Some(au) => {
            for (name, r) in ["Mx (roll) ", "My (pitch)", "Mz (yaw)  "]
                .iter()
                .zip(au.axes())
            {
                let _ = writeln!(w, "  {name}  {}", range(r));
            }
        }
        None => {
            let _ = writeln!(w, "  none: the airframe cannot hover within its limits");
        }
    }

    let _ = writeln!(w, "\nSingle-rotor failures (rotor stopped, u = 0)");
    let _ = writeln!(
        w,
        "  {:>5}  {:>20}  {:>20}  {:>20}  verdict",
        "rotor", "Mx", "My", "Mz"
    );
    for f in &analysis.failures {
        let cells = match &f.authority {
            Some(au) => au.axes().map(range),
            None => ["-".to_string(), "-".to_string(), "-".to_string()],
        };
        let _ = writeln!(
            w,
            "  {:>5}  {:>20}  {:>20}  {:>20}  {}",
            f.rotor,
            cells[0],
            cells[1],
            cells[2],
            verdict(f, analysis.authority.as_ref())
        );
    }
    let survivable = analysis.failures.iter().filter(|f| f.controllable).count();
    let without_yaw = analysis
        .failures
        .iter()
        .filter(|f| f.verdict == synth::analysis::Verdict::HoverWithoutYaw)
        .count();
    let _ = writeln!(
        w,
        "  {survivable} of {} single-rotor failures leave the vehicle controllable{}",
        analysis.failures.len(),
        if without_yaw > 0 {
            format!("; {without_yaw} more leave it hovering without yaw control")
        } else {
            String::new()
        }
    );
    let lateral = analysis.effectiveness[..2]
        .iter()
        .any(|row| row.iter().any(|x| *x != 0.0));
    if lateral {
        let _ = writeln!(
            w,
            "  note: these rotors make lateral force, and the analysis holds Fx = Fy = 0 (level hover);\n        a failure that only allows hover with the body tilted shows as `cannot hover`"
        );
    }
    out.push_str(&crate::control_report::text(control));
    out
}

fn display(path: &Path) -> String {
    path.display().to_string()
}
