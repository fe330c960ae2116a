//! What `rotorgen generate` costs per example airframe, from the spec file to every file of the
//! crate in memory: load (parse, validate, analyse, design) plus emission (constants, Rust
//! formatting, templates). Writing is excluded (it only renames changed files).
//! Run: `cargo bench -p codegen --bench generate`.

use std::path::{Path, PathBuf};

use codegen::generate::{GenerateSettings, generate};
use criterion::{Criterion, criterion_group, criterion_main};

fn specs() -> Vec<(String, PathBuf)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs");
    let mut out: Vec<_> = std::fs::read_dir(&dir)
        .expect("specs/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            (name, p)
        })
        .collect();
    out.sort();
    out
}

fn generation(c: &mut Criterion) {
    let mut group = c.benchmark_group("generate");
    group.sample_size(10);
    let settings = GenerateSettings::default();
    for (name, path) in specs() {
        group.bench_function(&name, |b| {
            b.iter(|| {
                let spec = synth::load_designed(&path).expect("example spec loads");
                generate(&spec, &settings).expect("generates")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, generation);
criterion_main!(benches);
