//! The fuzzing campaign (see `tests/fuzz/mod.rs`): a CI-sized run on every `cargo test`, and a
//! million cases with `--ignored` (`cargo test --release -p codegen --test fuzz_campaign --
//! --ignored --nocapture`; the figures are in docs/benchmarks.md).

mod fuzz;

use std::time::Duration;

fn campaign(cases: u64, seed: u64, time_limit_s: u64, simulate_every: u64) {
    // ROTORGEN_FUZZ_CASES and ROTORGEN_FUZZ_SEED override the size and seed (to explore, or to
    // replay a reported case's campaign).
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    let cases = env("ROTORGEN_FUZZ_CASES").unwrap_or(cases);
    let seed = env("ROTORGEN_FUZZ_SEED").unwrap_or(seed);
    let seeds = fuzz::seeds();
    assert!(seeds.len() >= 60, "only {} seed files found", seeds.len());
    assert!(seeds.iter().any(|s| s.px4), "no PX4 seed files");
    let c = fuzz::Campaign {
        cases,
        seed,
        time_limit: Duration::from_secs(time_limit_s),
        hang_limit: Duration::from_secs(120),
        workers: std::thread::available_parallelism().map_or(2, usize::from),
        simulate_every,
    };
    let report = fuzz::run(&c, &seeds);
    println!(
        "fuzz campaign, seed {seed}, {cases} cases: {}",
        report.summary()
    );
    let total: u64 = report.counts.values().sum();
    assert_eq!(total, cases, "every case is counted once");
    // A campaign that only ever rejects would test nothing past the parser.
    let accepted = report
        .counts
        .get(&fuzz::Outcome::Accepted)
        .copied()
        .unwrap_or(0);
    assert!(
        accepted * 20 >= cases,
        "only {accepted} of {cases} mutants were accepted: the mutations no longer reach the design, generator and simulator"
    );
    assert_eq!(
        report.defect_count(),
        0,
        "defects (case, outcome, what) — replay with fuzz::mutant(&seeds, {seed}, case):\n{:#?}",
        report.defects
    );
}

#[test]
fn twenty_thousand_mutants_through_the_whole_pipeline() {
    campaign(20_000, 20261218, 20, 4);
}

#[test]
#[ignore = "a million cases: about half an hour in release on two cores"]
fn a_million_mutants_through_the_whole_pipeline() {
    campaign(1_000_000, 1, 20, 8);
}
