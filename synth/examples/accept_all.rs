//! Runs the acceptance search on each spec given and prints what it found and how long it took.
//!
//! `cargo run --release -p synth --example accept_all -- specs/*.toml tests/acceptance/*.toml`
fn main() {
    for p in std::env::args().skip(1) {
        let started = std::time::Instant::now();
        let spec = match synth::load(std::path::Path::new(&p)) {
            Ok(s) => s,
            Err(e) => {
                println!("{p}: {e}");
                continue;
            }
        };
        let r =
            synth::acceptance::design_accepted(&spec.airframe, &synth::verify::Thresholds::DEFAULT);
        let ms = started.elapsed().as_secs_f64() * 1e3;
        match r {
            Ok((_, a)) if std::env::var("VERBOSE").is_ok() => println!(
                "{p}: {:?} in {ms:.0} ms {}",
                a.verdict,
                synth::verify::criteria_summary(&a.criteria)
            ),
            Ok((_, a)) => println!(
                "{p}: {:?} in {ms:.0} ms ({} designs, {} steps, {} screened out, {} full) tuning {:?}{}",
                a.verdict,
                a.designs_tried,
                a.steps_flown,
                a.screened_out,
                a.full_evaluations,
                a.tuning,
                a.cause.map(|c| format!("\n  {c}")).unwrap_or_default()
            ),
            Err(e) => println!("{p}: design error in {ms:.0} ms: {e}"),
        }
    }
}
