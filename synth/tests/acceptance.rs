//! The acceptance search on airframes beyond the examples (`tests/acceptance/`): each gets a
//! design that passes every acceptance check with the margins held, or a refusal that names the
//! criterion, the figure reached and the spec fields that limit it.

use std::path::PathBuf;

use rayon::prelude::*;
use synth::acceptance::{Verdict, design_accepted};
use synth::verify::Thresholds;

fn fixture(name: &str) -> synth::spec::Airframe {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/acceptance")
        .join(name);
    synth::load(&p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .airframe
}

/// The names of the criteria `acceptance` fails.
fn failing(acceptance: &synth::acceptance::Acceptance) -> Vec<&str> {
    acceptance
        .criteria
        .iter()
        .filter(|c| !c.passed)
        .map(|c| c.name.as_str())
        .collect()
}

#[test]
fn airframes_the_analytic_design_failed_get_a_design_that_passes_every_check() {
    // Each of these failed its own acceptance (or was refused) with the fixed-ratio design.
    // The two heavy lifters and the 30-degree tilted hexacopter judge the flights in
    // unmodelled aerodynamics at their own `[acceptance]` values (slow motors, tilted rotors).
    let names = [
        "heavy_fast_motors_12.toml",
        "heavy_lifter_12.toml",
        "heavy_x8_25kg.toml",
        "racer_5in.toml",
        "racer_5in_4khz.toml",
        "tilted30_hexa.toml",
    ];
    let screened = std::sync::atomic::AtomicUsize::new(0);
    let failures: Vec<String> = names
        .par_iter()
        .filter_map(|name| {
            let a = fixture(name);
            let (design, acceptance) = match design_accepted(&a, &Thresholds::DEFAULT) {
                Ok(r) => r,
                Err(e) => return Some(format!("{name}: no design: {e}")),
            };
            let (pm, gm) = design.worst_margins();
            let failed = failing(&acceptance);
            let ok = acceptance.verdict == Verdict::Pass
                && failed.is_empty()
                && pm >= 45.0
                && gm >= 6.0
                && acceptance
                    .criteria
                    .iter()
                    .any(|c| c.name == "step_overshoot_pct")
                && acceptance
                    .criteria
                    .iter()
                    .any(|c| c.name == "octagonal_helix_error_m");
            // A search that stopped some acceptances at their screen still reports the whole
            // acceptance of the design it chose, in check order: what flying every check gives.
            // The last criterion is the crate's own tests', flown once the rest passed.
            let (gate, judged) = acceptance.criteria.split_last().expect("criteria");
            let ok = ok && gate.name == synth::acceptance::CRATE_TESTS && gate.passed;
            let whole = acceptance.screened_out == 0
                || judged
                    == synth::acceptance::evaluate(
                        &a,
                        &design,
                        &synth::acceptance::checks(&a),
                        &synth::acceptance::with_spec_values(&a, &Thresholds::DEFAULT),
                    );
            screened.fetch_add(acceptance.screened_out, std::sync::atomic::Ordering::Relaxed);
            (!ok || !whole).then(|| {
                format!(
                    "{name}: {:?}, failing {failed:?}, margins {pm:.1} deg {gm:.1} dB, whole {whole}, cause {:?}",
                    acceptance.verdict, acceptance.cause
                )
            })
        })
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The heavy lifter and the tilted hexacopter fail the screen on their first structures
    // (measured: 2 and 5 acceptances stopped there), so the screened path is exercised.
    assert!(screened.into_inner() >= 2, "no acceptance was screened out");
}

#[test]
fn a_refusal_names_the_criterion_the_figure_and_the_limiting_fields() {
    let a = fixture("heavy_inertia_hexa.toml");
    let (_, acceptance) = design_accepted(&a, &Thresholds::DEFAULT).expect("a closest design");
    assert_eq!(acceptance.verdict, Verdict::Refused);
    let cause = acceptance.cause.as_deref().expect("a cause");
    let worst = acceptance
        .criteria
        .iter()
        .filter(|c| !c.passed)
        .max_by(|x, y| x.shortfall().total_cmp(&y.shortfall()))
        .expect("a failing criterion");
    assert!(cause.contains(&format!("`{}`", worst.name)), "{cause}");
    assert!(cause.contains(&format!("{:.4}", worst.figure)), "{cause}");
    assert!(
        cause.contains(&format!("limit of {}", worst.limit)),
        "{cause}"
    );
    assert!(
        cause.contains("fields: control.disturbance_observer, "),
        "the fixture flies without the observers, and the cause says so first: {cause}"
    );
    // Within the caps, whatever the airframe.
    assert!(acceptance.designs_tried <= synth::acceptance::MAX_DESIGNS);
    assert!(
        acceptance.full_evaluations + acceptance.screened_out
            <= synth::acceptance::MAX_FULL_EVALUATIONS + 1
    );
    // Every cascade acceptance here fails the octagonal helix, which is not in the fixed
    // screen: after the first whole acceptance failed it, it screens the later ones, so those
    // stop there. The whole acceptances beyond that first are the LQR designs' the search
    // tries last (the spec leaves `synthesis` out), each of which passed and then failed its
    // crate's own tests (`crate_checks`), so none is the design or the closest one.
    assert_eq!(
        acceptance.full_evaluations,
        1 + acceptance.crate_checks,
        "the octagonal helix, once failed, screens every later acceptance: {acceptance:?}"
    );
    assert!(!acceptance.law_from_search);
    assert_eq!(acceptance.tuning.lqr_tracking_share, None);
    assert!(acceptance.screened_out >= 1, "{acceptance:?}");
}

#[test]
fn a_rate_loop_faster_than_the_torque_authority_carries_is_held_to_it() {
    // 59 rad/s^2 of roll authority and 8 ms motors at 4 kHz: the margins allow a 61 Hz rate
    // crossover, which the torque saturates on ordinary rate errors.
    let a = fixture("heavy_fast_motors_12.toml");
    let limit = synth::control::design::RateLimit::of(&a);
    assert!(limit.authority_binds(), "{limit:?}");
    let (design, acceptance) = design_accepted(&a, &Thresholds::DEFAULT).expect("a design");
    assert_eq!(acceptance.verdict, Verdict::Pass, "{:?}", acceptance.cause);
    assert!(design.tuning.authority_capped, "{:?}", design.tuning);
    let cap_hz = limit.authority_rad_s / std::f64::consts::TAU;
    assert!(
        (design.authority_rate_bandwidth_hz - cap_hz).abs() <= 1e-9 * cap_hz,
        "{} against {cap_hz}",
        design.authority_rate_bandwidth_hz
    );
    // Every roll and pitch rate crossover is at or below the cap (1e-6 relative, the
    // bandwidth the margin analysis reports).
    let rate_crossovers: Vec<f64> = design
        .chains
        .iter()
        .take(2)
        .filter_map(|c| {
            c.loops
                .iter()
                .find(|l| l.level == synth::control::chain::Level::Rate)
                .and_then(|l| l.bandwidth_hz)
        })
        .collect();
    assert_eq!(rate_crossovers.len(), 2, "{:?}", design.chains);
    for hz in &rate_crossovers {
        assert!(
            *hz <= cap_hz * (1.0 + 1e-6),
            "{hz} Hz above the {cap_hz} Hz cap"
        );
    }
    // The same tuning not held to the cap flies the step into the limit cycle.
    let uncapped = synth::control::design::Tuning {
        authority_capped: false,
        ..design.tuning
    };
    let fast = synth::control::design::design_tuned(&a, &uncapped).expect("an uncapped design");
    let thresholds = synth::acceptance::with_spec_values(&a, &Thresholds::DEFAULT);
    let step = synth::acceptance::evaluate(&a, &fast, &[synth::verify::Check::Step], &thresholds);
    assert!(
        step.iter().any(|c| !c.passed),
        "the uncapped design passed the step: {step:?}"
    );
}

#[test]
fn a_light_frame_refused_on_a_rotor_failure_is_told_its_rotors_angular_momentum() {
    // 0.25 kg, rotors of 2e-6 kg m^2 against a yaw inertia of 5.5e-4 kg m^2: re-allocating a
    // stopped rotor's thrust moves the others' momentum by more than the body can take.
    let a = fixture("light_hexa_rotor_momentum.toml");
    let (_, acceptance) = design_accepted(&a, &Thresholds::DEFAULT).expect("a closest design");
    assert_eq!(acceptance.verdict, Verdict::Refused);
    let cause = acceptance.cause.as_deref().expect("a cause");
    assert!(
        cause.contains("`rotor_failure_") && cause.contains("_yaw_rate_rad_s`"),
        "{cause}"
    );
    assert!(
        cause.contains("exchanges angular momentum between the rotors and the body"),
        "{cause}"
    );
    assert!(
        cause.contains("fields: rotor_defaults.inertia, body.inertia"),
        "{cause}"
    );
    // The figures it names agree with one another: the momentum over the yaw inertia is the
    // rate (within 3 %: the products of inertia), at least half the 1 rad/s limit (else the
    // cause would not be the momentum).
    let number_before = |unit: &str| -> f64 {
        cause
            .split(unit)
            .next()
            .and_then(|s| s.rsplit(' ').next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("a figure before `{unit}` in {cause}"))
    };
    let momentum = number_before(" kg m^2/s");
    let rate = number_before(" rad/s against a yaw inertia");
    let yaw_inertia = 5.517937923560053e-4;
    assert!(
        (rate - momentum / yaw_inertia).abs() <= 0.03 * rate,
        "{rate} vs {momentum} / {yaw_inertia}: {cause}"
    );
    assert!(rate >= 0.5, "{cause}");
}

#[test]
fn a_relaxed_threshold_is_what_the_criteria_are_judged_at() {
    let a = fixture("heavy_inertia_hexa.toml");
    let mut relaxed = Thresholds::DEFAULT;
    relaxed.octagonal_helix_error_m = 0.3;
    // Its heavy inertia slows the outer loops: the flights in unmodelled aerodynamics miss by
    // far more (0.033, 0.41 and 0.17 m measured), and are relaxed too.
    relaxed.aero_helix_error_m = 0.1;
    relaxed.aero_circle_error_m = 1.0;
    relaxed.aero_octagonal_helix_error_m = 0.5;
    let (_, acceptance) = design_accepted(&a, &relaxed).expect("a design");
    // Relaxed, every criterion passes; but a crate made from the design would fail its own
    // hover on estimates (on motion capture it strays 0.019 m against the 0.01 m of the true
    // state's hover check), so the search refuses it on that alone (measured 2026-12-25).
    let failed = failing(&acceptance);
    assert_eq!(failed, vec![synth::acceptance::CRATE_TESTS]);
    assert_eq!(
        acceptance.verdict,
        Verdict::Refused,
        "{:?}",
        acceptance.cause
    );
    let cause = acceptance.cause.as_deref().unwrap_or_default();
    assert!(
        cause.contains("a generated crate's own tests would fail (Hover on "),
        "{cause}"
    );
    assert_eq!(
        acceptance.relaxed,
        vec![
            ("octagonal_helix_error_m".to_string(), 0.3),
            ("aero_helix_error_m".to_string(), 0.1),
            ("aero_circle_error_m".to_string(), 1.0),
            ("aero_octagonal_helix_error_m".to_string(), 0.5),
        ]
    );
    let c = acceptance
        .criteria
        .iter()
        .find(|c| c.name == "octagonal_helix_error_m")
        .expect("judged");
    assert_eq!(c.limit, 0.3);
    assert!(c.figure > synth::verify::OCTAGONAL_HELIX_ERROR_M, "{c:?}");
}

#[test]
fn the_search_is_deterministic() {
    let a = fixture("tilted30_hexa.toml");
    let one = design_accepted(&a, &Thresholds::DEFAULT).expect("design");
    let two = design_accepted(&a, &Thresholds::DEFAULT).expect("design");
    assert_eq!(one.0, two.0);
    assert_eq!(one.1, two.1);
}

#[test]
fn a_spec_that_leaves_the_law_out_gets_the_lqr_law_where_no_cascade_tuning_passes() {
    let a = fixture("lqr_fallback_quad.toml");
    assert!(!a.control.synthesis_given);
    let (design, acceptance) = design_accepted(&a, &Thresholds::DEFAULT).expect("a design");
    let failed = failing(&acceptance);
    assert_eq!(acceptance.verdict, Verdict::Pass, "failing {failed:?}");
    assert!(failed.is_empty());
    assert_eq!(design.synthesis, synth::spec::Synthesis::Lqr);
    assert!(design.lqr.is_some());
    assert!(acceptance.law_from_search);
    // Every cascade structure was walked first; the default LQR share failed before the
    // tighter one passed (measured: 0.125).
    let share = acceptance.tuning.lqr_tracking_share.expect("an LQR tuning");
    assert!(
        share < synth::control::lqr::DEFAULT_TRACKING_SHARE,
        "{share}"
    );
    assert!(acceptance.designs_tried > synth::acceptance::STRUCTURES.len());
    let (pm, gm) = design.worst_margins();
    assert!(pm >= 45.0 && gm >= 6.0, "{pm} deg, {gm} dB");
    // What a generated crate's tests rebuild from the spec and the recorded tuning, without
    // searching, is the same design.
    let rebuilt = synth::control::design_tuned(&a, &acceptance.tuning).expect("rebuilt");
    assert_eq!(rebuilt.synthesis, synth::spec::Synthesis::Lqr);
    assert_eq!(rebuilt.lqr, design.lqr);

    // Naming the cascade keeps it: the same airframe is refused, on the circle.
    let mut named = a.clone();
    named.control.synthesis_given = true;
    let (design, acceptance) = design_accepted(&named, &Thresholds::DEFAULT).expect("a design");
    assert_eq!(acceptance.verdict, Verdict::Refused);
    assert_eq!(design.synthesis, synth::spec::Synthesis::Cascade);
    assert!(!acceptance.law_from_search);
    assert_eq!(acceptance.tuning.lqr_tracking_share, None);
    let cause = acceptance.cause.as_deref().expect("a cause");
    assert!(cause.contains("`aero_circle_error_m`"), "{cause}");
}
