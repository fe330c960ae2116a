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
    /// The acceptance search: verdict, every criterion with its figure and limit, the cause
    /// of a refusal.
    pub acceptance: Option<AcceptanceJson<'a>>,
    /// Warnings about the spec (the check passed despite them).
    pub warnings: Vec<DiagnosticJson>,
    /// Errors found after the design (a refused acceptance, located at the field that limits
    /// it); empty when the check passed.
    pub errors: Vec<DiagnosticJson>,
}

/// The `"acceptance"` object.
#[derive(Debug, Serialize)]
pub struct AcceptanceJson<'a> {
    /// `pass` or `refused`.
    pub verdict: synth::acceptance::Verdict,
    /// Every criterion of the chosen design, nominal model.
    pub criteria: Vec<CriterionJson<'a>>,
    /// With a refusal: the criterion, the figure reached and the spec fields that limit it.
    pub cause: Option<&'a str>,
    /// The design's free choices the search chose.
    pub tuning: &'a synth::control::Tuning,
    /// Whether the design's law is the search's choice, not the spec's: the LQR law for a spec
    /// that leaves `control.synthesis` out and that no cascade tuning passed.
    pub law_from_search: bool,
    /// LQR designs the search chose that passed their acceptance and then flew their crate's
    /// further tests (flights on estimates, Monte Carlo runs).
    pub crate_checks: usize,
    /// Criteria relaxed with `--accept`, with the value they were judged at.
    pub relaxed: &'a [(String, f64)],
    /// Designs made, steps and whole acceptances flown.
    pub designs_tried: usize,
    /// Steps flown by the search.
    pub steps_flown: usize,
    /// Whole acceptances flown by the search.
    pub full_evaluations: usize,
    /// Acceptances the search stopped after their screen (the circle and helix in unmodelled
    /// aerodynamics, flown first) failed.
    pub screened_out: usize,
    /// The criteria under the Monte Carlo campaign's model spreads (mass, inertia, `ct`, `cm`
    /// each off by up to 20 %): per criterion the worst figure over the draws.
    pub under_spreads: SpreadsJson<'a>,
}

/// The `"under_spreads"` object.
#[derive(Debug, Serialize)]
pub struct SpreadsJson<'a> {
    /// Draws flown per check.
    pub draws: u64,
    /// Spread of mass, inertia, `ct` and `cm`, each (fraction).
    pub spread: f64,
    /// Hover, step, helices and turbulence: the worst figure over the draws.
    pub criteria: Vec<CriterionJson<'a>>,
}

/// One criterion.
#[derive(Debug, Serialize)]
pub struct CriterionJson<'a> {
    /// What was judged, e.g. `step_overshoot_pct`.
    pub name: &'a str,
    /// The threshold that sets the limit (`envelope` for the flight envelope).
    pub threshold: &'a str,
    /// What the flight reached (the text `"inf"` for a step that never settles).
    #[serde(serialize_with = "finite_or_text")]
    pub figure: f64,
    /// The limit.
    pub limit: f64,
    /// Within the limit.
    pub passed: bool,
}

fn finite_or_text<S: serde::Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    if x.is_finite() {
        s.serialize_f64(*x)
    } else if x.is_nan() {
        s.serialize_str("nan")
    } else if *x > 0.0 {
        s.serialize_str("inf")
    } else {
        s.serialize_str("-inf")
    }
}

fn criteria_json(criteria: &[synth::verify::Criterion]) -> Vec<CriterionJson<'_>> {
    criteria
        .iter()
        .map(|c| CriterionJson {
            name: &c.name,
            threshold: c.threshold,
            figure: c.figure,
            limit: c.limit,
            passed: c.passed,
        })
        .collect()
}

fn acceptance_json(a: &synth::acceptance::Acceptance) -> AcceptanceJson<'_> {
    AcceptanceJson {
        verdict: a.verdict,
        criteria: criteria_json(&a.criteria),
        under_spreads: SpreadsJson {
            draws: synth::acceptance::SPREAD_DRAWS,
            spread: synth::acceptance::SPREADS.mass,
            criteria: criteria_json(&a.under_spreads),
        },
        cause: a.cause.as_deref(),
        tuning: &a.tuning,
        law_from_search: a.law_from_search,
        crate_checks: a.crate_checks,
        relaxed: &a.relaxed,
        designs_tried: a.designs_tried,
        steps_flown: a.steps_flown,
        full_evaluations: a.full_evaluations,
        screened_out: a.screened_out,
    }
}

/// Builds the `--json` document.
pub fn json(
    spec: &LoadedSpec,
    analysis: &Analysis,
    control: &synth::control::Design,
    acceptance: Option<&synth::acceptance::Acceptance>,
    errors: &[synth::spec::Diagnostic],
) -> String {
    let doc = CheckJson {
        analysis,
        control,
        acceptance: acceptance.map(acceptance_json),
        errors: errors
            .iter()
            .map(|d| to_json(&spec.path, &spec.text, d))
            .collect(),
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
pub fn text(
    spec: &LoadedSpec,
    analysis: &Analysis,
    control: &synth::control::Design,
    acceptance: Option<&synth::acceptance::Acceptance>,
) -> String {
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
    if let Some(a) = acceptance {
        out.push_str(&acceptance_text(a));
    }
    out
}

fn display(path: &Path) -> String {
    path.display().to_string()
}

/// The acceptance section of the readable report.
fn acceptance_text(a: &synth::acceptance::Acceptance) -> String {
    let mut out = String::new();
    let w = &mut out;
    let verdict = match a.verdict {
        synth::acceptance::Verdict::Pass => "pass",
        synth::acceptance::Verdict::Refused => "REFUSED",
    };
    let t = &a.tuning;
    let _ = writeln!(
        w,
        "\nAcceptance (the scenarios a generated crate's tests fly, nominal model): {verdict}"
    );
    if let Some(share) = t.lqr_tracking_share {
        let why = if a.law_from_search {
            " (the spec leaves `control.synthesis` out and no cascade tuning passed)"
        } else {
            ""
        };
        let _ = writeln!(
            w,
            "  law: LQR{why}, position and velocity weighted at {share} of Bryson's default excursions ({:.4} m, {:.4} m/s)",
            share * synth::control::lqr::STATE_SCALE[0],
            share * synth::control::lqr::STATE_SCALE[3],
        );
    }
    let _ = writeln!(
        w,
        "  tuning: rate crossover {:.2} of the largest, separations {:.2} / {:.2} / {:.2}, velocity integral corner {:.2} below; {} designs, {} steps, {} acceptances stopped at their screen, {} whole acceptances flown",
        t.rate_fraction,
        t.attitude_separation,
        t.velocity_separation,
        t.position_separation,
        t.integral_ratio,
        a.designs_tried,
        a.steps_flown,
        a.screened_out,
        a.full_evaluations
    );
    for (name, value) in &a.relaxed {
        let _ = writeln!(
            w,
            "  relaxed (`--accept` or `[acceptance]`): {name} judged at {value}"
        );
    }
    let _ = writeln!(
        w,
        "  {:<36} {:>12} {:>10}  {:<7} {:>16}",
        "criterion",
        "figure",
        "limit",
        "verdict",
        format!("+-{:.0} % model", 100.0 * synth::acceptance::SPREADS.mass)
    );
    let shown = |c: &synth::verify::Criterion| {
        if c.name == synth::acceptance::CRATE_TESTS {
            if c.passed { "all pass" } else { "one fails" }.to_string()
        } else if c.threshold == "envelope" {
            if c.passed { "kept" } else { "left" }.to_string()
        } else {
            format!("{:.4}", c.figure)
        }
    };
    for c in &a.criteria {
        let limit = if c.threshold == "envelope" {
            "-".to_string()
        } else {
            // Four decimals at most: a limit that adds the drag's hold tilt is not a round number.
            format!("{}", (c.limit * 1e4).round() / 1e4)
        };
        let spread = a
            .under_spreads
            .iter()
            .find(|s| s.name == c.name)
            .map_or("-".to_string(), |s| {
                format!("{}{}", shown(s), if s.passed { "" } else { " FAIL" })
            });
        let _ = writeln!(
            w,
            "  {:<36} {:>12} {:>10}  {:<7} {:>16}",
            c.name,
            shown(c),
            limit,
            if c.passed { "pass" } else { "FAIL" },
            spread
        );
    }
    if !a.under_spreads.is_empty() {
        let _ = writeln!(
            w,
            "  (last column: the worst of {} draws of the model with mass, inertia, ct and cm each off by up to {:.0} %, as the Monte Carlo campaign draws them; not judged)",
            synth::acceptance::SPREAD_DRAWS,
            100.0 * synth::acceptance::SPREADS.mass
        );
    }
    if let Some(cause) = &a.cause {
        let _ = writeln!(w, "  refused: {cause}");
    }
    out
}
