//! Prints the cascade design of each spec given on the command line.
fn main() {
    for path in std::env::args().skip(1) {
        let spec = match synth::load(std::path::Path::new(&path)) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                continue;
            }
        };
        match synth::control::design(&spec.airframe) {
            Ok(d) => {
                println!(
                    "{path}: achievable rate {:.2} Hz",
                    d.achievable_rate_bandwidth_hz
                );
                for c in &d.chains {
                    for l in &c.loops {
                        println!(
                            "  {:8} {:9} bw {:>6.2} Hz  PM {:6.1}  GM {:6.1}  |p|max {:.5}",
                            c.name,
                            l.level.name(),
                            l.bandwidth_hz.unwrap_or(f64::NAN),
                            l.margins.phase_margin_deg,
                            l.margins.gain_margin_db,
                            c.spectral_radius
                        );
                    }
                }
            }
            Err(e) => println!("{path}: {e}"),
        }
    }
}
