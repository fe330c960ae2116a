//! Generates the `quad_x` controller from `specs/quad_x.toml` into `OUT_DIR` at build time,
//! with `rotorgen-generate` as a library: no `rotorgen` binary, no checked-in output.

use std::path::{Path, PathBuf};

fn main() {
    let spec_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../specs/quad_x.toml");
    println!("cargo::rerun-if-changed={}", spec_path.display());
    // A spec error is the user's: print it located and stop the build.
    // The design `rotorgen generate` emits: searched to its acceptance criteria.
    let spec = match synth::load_accepted(&spec_path, &synth::verify::Thresholds::DEFAULT) {
        Ok(spec) => spec,
        Err(e) => panic!("{e}"),
    };
    let source = rotorgen_generate::module_source(&spec).unwrap_or_else(|e| panic!("{e}"));
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    rotorgen_generate::fsio::write_atomically(&out.join("quad_x.rs"), &source)
        .unwrap_or_else(|e| panic!("{}: {e}", out.display()));
}
