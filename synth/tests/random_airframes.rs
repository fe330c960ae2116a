//! Random airframes well beyond the examples, written as spec text and loaded through the real
//! parser: 3 to 16 rotors, 0.2 to 30 kg, arms 0.05 to 1.2 m, motors 8 to 150 ms,
//! thrust-to-weight 1.4 to 12, coaxial pairs, tilted rotors, centre-of-gravity offsets, rotors
//! above and below it, full inertia tensors, loop rates 250 Hz to 8 kHz with dividers. Each one
//! that loads either gets a design that passes every acceptance check with the margins held, or
//! a refusal whose cause names a criterion that really fails, with its figure (or, with no
//! design keeping the margins at all, a design error). The in-scope share (thrust-to-weight at
//! least 1.6, motors at most 0.1 s) that passes is printed; `--ignored` flies 2,000.

use rayon::prelude::*;
use synth::acceptance::{Verdict, design_accepted};
use synth::verify::Thresholds;

/// SplitMix64: a tiny, seeded, reproducible stream.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.unit()).exp()
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[(self.next() % xs.len() as u64) as usize]
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// What was drawn, for the statistics.
#[derive(Debug, Clone)]
struct Drawn {
    text: String,
    thrust_to_weight: f64,
    time_constant: f64,
}

/// One random airframe's spec text.
fn airframe(seed: u64) -> Drawn {
    let mut r = Rng(seed.wrapping_mul(0x2545_f491_4f6c_dd1d) ^ 0x5851_f42d);
    let coaxial = r.chance(0.2);
    let arms = if coaxial {
        r.pick(&[2usize, 3, 4, 5, 6, 8])
    } else {
        r.pick(&[3usize, 4, 4, 5, 6, 6, 7, 8, 8, 10, 12, 16])
    };
    let n = if coaxial { 2 * arms } else { arms };
    let mass = r.log_uniform(0.2, 30.0);
    let arm = (0.12 * mass.cbrt() * r.uniform(0.6, 1.6)).clamp(0.05, 1.2);
    let thrust_to_weight = r.uniform(1.4, 12.0);
    let time_constant = r.log_uniform(0.008, 0.15);
    let omega_max = r.log_uniform(300.0, 3000.0);
    let g = 9.80665;
    // Odd arm counts (alternate spins, one more ccw than cw) balance the odd rotor's drag
    // torque with unequal speeds and stay upright; even counts may lean alternately about
    // their arms by up to 30 degrees.
    let odd = arms % 2 == 1 && !coaxial;
    let tilt_deg = if !odd && r.chance(0.25) {
        r.uniform(5.0, 30.0)
    } else {
        0.0
    };
    let tilt = tilt_deg.to_radians();
    let lower_share = if coaxial { 0.8 } else { 1.0 };
    let per_unit = if coaxial {
        arms as f64 * (1.0 + lower_share)
    } else {
        n as f64
    };
    let ct = thrust_to_weight * mass * g / (per_unit * tilt.cos() * omega_max * omega_max);
    let cm = ct * arm * r.uniform(0.05, 0.12);
    let rotor_inertia = 1.0e-5 * mass.powf(1.3) * r.uniform(0.5, 2.0);
    let ixx = mass * arm * arm * r.uniform(0.2, 0.45);
    let iyy = ixx * r.uniform(0.85, 1.2);
    let izz = (ixx + iyy) * r.uniform(0.8, 1.0);
    let (ixy, ixz, iyz) = if r.chance(0.5) {
        (
            ixx * r.uniform(-0.05, 0.05),
            ixx * r.uniform(-0.05, 0.05),
            iyy * r.uniform(-0.05, 0.05),
        )
    } else {
        (0.0, 0.0, 0.0)
    };
    let cog = [
        arm * r.uniform(-0.04, 0.04),
        arm * r.uniform(-0.04, 0.04),
        arm * r.uniform(-0.25, 0.25),
    ];
    let rate_hz: f64 = r.pick(&[250.0, 500.0, 1000.0, 1000.0, 2000.0, 4000.0, 8000.0]);
    let attitude_hz: f64 = rate_hz / r.pick(&[1.0, 1.0, 2.0, 4.0]);
    let position_hz: f64 = (attitude_hz / r.pick::<f64>(&[1.0, 2.0, 4.0])).max(50.0);
    let mut text = format!(
        "name = \"random_{seed}\"\n\n[body]\nmass = {mass}\ninertia = [[{ixx}, {ixy}, {ixz}], [{ixy}, {iyy}, {iyz}], [{ixz}, {iyz}, {izz}]]\ndrag = [{}, {}, {}]\n\n[rotor_defaults]\nct = {ct}\ncm = {cm}\nomega_min = {}\nomega_max = {omega_max}\ntime_constant = {time_constant}\ninertia = {rotor_inertia}\n\n[control]\nrate_hz = {rate_hz}\nattitude_hz = {attitude_hz}\nposition_hz = {position_hz}\n",
        0.1 * mass,
        0.1 * mass,
        0.15 * mass,
        omega_max * r.uniform(0.05, 0.15),
    );
    let offset = r.uniform(0.0, std::f64::consts::TAU / arms as f64);
    for k in 0..arms {
        let angle = offset + std::f64::consts::TAU * k as f64 / arms as f64;
        let (s, c) = angle.sin_cos();
        // Tilted about the arm: the thrust axis leans tangentially, alternately (one way for
        // odd counts).
        let lean = if odd || k % 2 == 0 { tilt } else { -tilt };
        let axis = [-s * lean.sin(), c * lean.sin(), -lean.cos()];
        let levels: &[(f64, f64, bool)] = if coaxial {
            &[(-0.08, 1.0, false), (0.08, lower_share, true)]
        } else {
            &[(0.0, 1.0, false)]
        };
        for &(dz, share, lower) in levels {
            let ccw = (k % 2 == 0) != lower;
            let spin = if ccw { "ccw" } else { "cw" };
            text.push_str(&format!(
                "\n[[rotor]]\nposition = [{}, {}, {}]\naxis = [{}, {}, {}]\nspin = \"{spin}\"\nct = {}\ncm = {}\n",
                arm * c - cog[0],
                arm * s - cog[1],
                dz * arm - cog[2],
                axis[0],
                axis[1],
                axis[2],
                ct * share,
                cm * share,
            ));
        }
    }
    Drawn {
        text,
        thrust_to_weight,
        time_constant,
    }
}

#[derive(Debug, Default)]
struct Tally {
    invalid: usize,
    passed: usize,
    refused: usize,
    no_design: usize,
    in_scope: usize,
    in_scope_passed: usize,
    /// In scope and refused only by the checks in unmodelled aerodynamics (the robustness
    /// issue's): the step, helix, octagonal helix, turbulence and failure checks all pass.
    in_scope_refused_on_aero_only: usize,
    /// In scope with a rate loop held by the rotors' spin-up reaction (tilted rotors:
    /// `Design::reaction_limit`), and how many of those pass.
    in_scope_reaction_held: usize,
    in_scope_reaction_held_passed: usize,
    causes: std::collections::BTreeMap<String, usize>,
    defects: Vec<String>,
}

/// One airframe's outcome: refused on load (`Ok(None)`), the acceptance and whether the
/// design's rate loop is held by the rotors' spin-up reaction, or a defect (`Err`).
type Outcome = Result<Option<(synth::acceptance::Acceptance, bool)>, String>;

/// Flies `count` random airframes from `first_seed` and checks each outcome is consistent.
fn campaign(first_seed: u64, count: u64) -> Tally {
    let outcomes: Vec<(u64, Drawn, Outcome)> = (first_seed..first_seed + count)
        .into_par_iter()
        .map(|seed| {
            let drawn = airframe(seed);
            let path = std::path::PathBuf::from(format!("random_{seed}.toml"));
            // ROTORGEN_RANDOM_VERBOSE=1 prints every airframe's outcome.
            let verbose = std::env::var_os("ROTORGEN_RANDOM_VERBOSE").is_some();
            // ROTORGEN_RANDOM_DUMP=DIR writes every drawn spec there, to replay with the CLI.
            // With ROTORGEN_RANDOM_DUMP_ONLY as well, nothing is flown (the tally is then
            // meaningless): for gathering a set of specs to study.
            if let Some(dir) = std::env::var_os("ROTORGEN_RANDOM_DUMP") {
                let _ = std::fs::write(
                    std::path::Path::new(&dir).join(format!("random_{seed}.toml")),
                    &drawn.text,
                );
                if std::env::var_os("ROTORGEN_RANDOM_DUMP_ONLY").is_some() {
                    return (seed, drawn, Ok(None));
                }
            }
            let outcome = match synth::load_str(&path, drawn.text.clone()) {
                Err(e) => {
                    if verbose {
                        println!("seed {seed}: invalid: {e}");
                    }
                    Ok(None)
                }
                Ok(spec) => match design_accepted(&spec.airframe, &Thresholds::DEFAULT) {
                    Ok((design, acceptance)) => {
                        if verbose {
                            println!(
                                "seed {seed}: T/W {:.2}, tau {:.3} s, {} rotors, mass {:.2} kg, rate {} Hz: {:?} {:?}",
                                drawn.thrust_to_weight,
                                drawn.time_constant,
                                spec.airframe.rotor_count(),
                                spec.airframe.body.mass,
                                design.rate_hz,
                                acceptance.verdict,
                                acceptance.cause
                            );
                        }
                        let (pm, gm) = design.worst_margins();
                        if pm < 45.0 || gm < 6.0 {
                            Err(format!("margins {pm:.1} deg {gm:.1} dB"))
                        } else {
                            Ok(Some((acceptance, design.reaction_limit.is_some())))
                        }
                    }
                    Err(e) => {
                        if verbose {
                            println!(
                                "seed {seed}: T/W {:.2}, tau {:.3} s: no design: {e}",
                                drawn.thrust_to_weight, drawn.time_constant
                            );
                        }
                        Err(format!("no design: {e}"))
                    }
                },
            };
            (seed, drawn, outcome)
        })
        .collect();
    let mut t = Tally::default();
    for (seed, drawn, outcome) in outcomes {
        let in_scope = drawn.thrust_to_weight >= 1.6 && drawn.time_constant <= 0.1;
        match outcome {
            Ok(None) => t.invalid += 1,
            Err(e) if e.starts_with("no design") => {
                t.no_design += 1;
                t.in_scope += usize::from(in_scope);
                *t.causes
                    .entry("no design keeps the margins".into())
                    .or_default() += 1;
            }
            Err(e) => t.defects.push(format!("seed {seed}: {e}")),
            Ok(Some((a, reaction_held))) => {
                t.in_scope += usize::from(in_scope);
                let held_in_scope = usize::from(in_scope && reaction_held);
                t.in_scope_reaction_held += held_in_scope;
                let failing: Vec<&synth::verify::Criterion> =
                    a.criteria.iter().filter(|c| !c.passed).collect();
                match a.verdict {
                    Verdict::Pass => {
                        t.passed += 1;
                        t.in_scope_passed += usize::from(in_scope);
                        t.in_scope_reaction_held_passed += held_in_scope;
                        if !failing.is_empty() {
                            t.defects
                                .push(format!("seed {seed}: pass with {failing:?}"));
                        }
                    }
                    Verdict::Refused => {
                        t.refused += 1;
                        let aero = |c: &&synth::verify::Criterion| {
                            c.name.starts_with("aero_") || c.name.ends_with("_aero_envelope")
                        };
                        if in_scope && !failing.is_empty() && failing.iter().all(aero) {
                            t.in_scope_refused_on_aero_only += 1;
                        }
                        let cause = a.cause.clone().unwrap_or_default();
                        // The stated cause holds: it names a criterion that fails, with the
                        // figure the flight reached.
                        let holds = failing.iter().any(|c| {
                            cause.contains(&format!("`{}`", c.name))
                                && (c.threshold == "envelope"
                                    || cause.contains(&format!("{:.4}", c.figure)))
                        });
                        if !holds {
                            t.defects
                                .push(format!("seed {seed}: cause {cause:?} vs {failing:?}"));
                        }
                        // A cause that blames the rate loop's largest crossover names what
                        // holds it: the rotors' reaction where it binds, never the motors then.
                        if cause.contains("largest rate crossover")
                            && reaction_held != cause.contains("spin-up reactions")
                        {
                            t.defects.push(format!(
                                "seed {seed}: rate loop held by the reaction: {reaction_held}, cause {cause:?}"
                            ));
                        }
                        let worst = failing
                            .iter()
                            .max_by(|x, y| x.shortfall().total_cmp(&y.shortfall()))
                            .map_or("?".to_string(), |c| {
                                // The crate's own tests are a pass-or-fail criterion, tagged
                                // as the envelope is: counted under their own name.
                                if c.name == synth::acceptance::CRATE_TESTS {
                                    c.name.clone()
                                } else {
                                    c.threshold.to_string()
                                }
                            });
                        *t.causes.entry(worst).or_default() += 1;
                    }
                }
                let cap = synth::acceptance::MAX_DESIGNS;
                if a.designs_tried > cap || a.steps_flown > cap {
                    t.defects.push(format!("seed {seed}: past the caps: {a:?}"));
                }
            }
        }
    }
    t
}

fn report(t: &Tally, count: u64) {
    println!(
        "{count} random airframes: {} invalid (refused on load), {} pass, {} refused, {} with no design keeping the margins; in scope (T/W >= 1.6, tau <= 0.1 s): {} of {} pass, {} more refused only in unmodelled aerodynamics, {} with a rate loop held by the rotors' spin-up reaction ({} of them pass); refusal causes {:?}",
        t.invalid,
        t.passed,
        t.refused,
        t.no_design,
        t.in_scope_passed,
        t.in_scope,
        t.in_scope_refused_on_aero_only,
        t.in_scope_reaction_held,
        t.in_scope_reaction_held_passed,
        t.causes
    );
}

#[test]
fn every_random_airframe_passes_or_is_refused_with_a_cause_that_holds() {
    // Seeds 1 to 60: 50 valid airframes (the other 10 are refused on load), the CI
    // sample of at least 50.
    let count = 60;
    let t = campaign(1, count);
    report(&t, count);
    assert!(t.defects.is_empty(), "{:#?}", t.defects);
    // The sample must reach the design and the search, not stop at the parser: every valid
    // airframe is designed and either passes or is refused with its cause.
    assert!(t.passed + t.refused + t.no_design >= 50, "{t:?}");
}

#[test]
#[ignore = "2,000 airframes: about 4 hours in release on two cores beside other work (14,042 s in eight parts of 250 on 2026-12-25); fly it in parts with ROTORGEN_RANDOM_FIRST and ROTORGEN_RANDOM_COUNT"]
fn two_thousand_random_airframes() {
    // ROTORGEN_RANDOM_COUNT overrides the size (a quicker look); ROTORGEN_RANDOM_FIRST the
    // first seed, so the campaign can be flown in disjoint parts (seeds 1,000,000 to
    // 1,001,999 in all) whose tallies add up.
    let setting = |name: &str, default: u64| {
        std::env::var(name)
            .ok()
            .and_then(|c| c.parse().ok())
            .unwrap_or(default)
    };
    let count = setting("ROTORGEN_RANDOM_COUNT", 2000);
    let first = setting("ROTORGEN_RANDOM_FIRST", 1_000_000);
    let t = campaign(first, count);
    report(&t, count);
    assert!(t.defects.is_empty(), "{:#?}", t.defects);
}
