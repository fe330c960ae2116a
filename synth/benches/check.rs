//! What `rotorgen check` costs per example airframe: parse + validate + full analysis
//! (hover, authority LPs, every single-rotor failure). Run: `cargo bench -p synth --bench check`.

use std::path::{Path, PathBuf};

use criterion::{Criterion, criterion_group, criterion_main};

fn specs() -> Vec<(String, PathBuf, String)> {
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
            let text = std::fs::read_to_string(&p).expect("read spec");
            (name, p, text)
        })
        .collect();
    out.sort();
    out
}

fn check(c: &mut Criterion) {
    let mut group = c.benchmark_group("check");
    for (name, path, text) in specs() {
        group.bench_function(&name, |b| {
            b.iter(|| {
                let spec = synth::load_str_designed(&path, text.clone()).expect("valid example");
                synth::analyse(&spec.airframe).expect("analysis")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, check);
criterion_main!(benches);
