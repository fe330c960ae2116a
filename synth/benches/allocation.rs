//! Cost of one embedded allocation (the f32 `no_std` solver the vehicle runs), for 4, 6, 8 and
//! 12 rotors: an unsaturated demand (hover plus a small torque: the precomputed fast path) and
//! the worst saturated demand (most iterations, cold start) of 2,000 certification demands.
//! Run: `cargo bench -p synth --bench allocation`.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use rotorgen_runtime::allocation::{ActiveSet, AllocatorData, Bounds, allocate};
use synth::allocation::demands::worst_saturated;
use synth::allocation::embedded::{EmbeddedAllocator, EmbeddedTables};
use synth::allocation::{AllocationProblem, AllocationSettings};

fn bench_case<const N: usize>(c: &mut Criterion, label: &str, text: String) {
    let spec = synth::load_str_designed(Path::new(label), text).expect("spec");
    let problem = AllocationProblem::new(
        &spec.airframe,
        AllocationSettings::from_spec(&spec.airframe),
    );
    let tables = EmbeddedTables::new(&problem).expect("tables");
    let data: AllocatorData<N> = tables.to_runtime::<N, f32>().expect("rotor count");
    let (lo, hi) = problem.failed_bounds(0);
    let bounds = Bounds::<N> {
        lo: std::array::from_fn(|i| lo[i] as f32),
        hi: std::array::from_fn(|i| hi[i] as f32),
    };
    let weight = spec.airframe.body.weight() as f32;
    let hover = [0.0, 0.0, -weight, 0.01, -0.01, 0.001];

    // The worst saturated demand: most iterations from a cold start.
    let solver = EmbeddedAllocator::new(&tables).expect("solver");
    let worst = worst_saturated(&spec.airframe, &problem, &solver, 2000, 11).expect("demands");
    let worst_wrench = worst.wrench.map(|x| x as f32);

    let mut group = c.benchmark_group(format!("allocate/{N}_rotors"));
    group.bench_function("unsaturated", |b| {
        b.iter(|| {
            let mut warm = ActiveSet::new();
            allocate(
                black_box(&data),
                black_box(&hover),
                black_box(&bounds),
                &mut warm,
            )
        })
    });
    group.bench_function("worst_saturated_cold", |b| {
        b.iter(|| {
            let mut warm = ActiveSet::new();
            allocate(
                black_box(&data),
                black_box(&worst_wrench),
                black_box(&bounds),
                &mut warm,
            )
        })
    });
    group.finish();
}

/// A spec file, by path relative to `synth/`.
fn read(path: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).expect("spec")
}

fn allocation(c: &mut Criterion) {
    bench_case::<4>(c, "quad_x.toml", read("../specs/quad_x.toml"));
    bench_case::<6>(c, "hexa_x.toml", read("../specs/hexa_x.toml"));
    bench_case::<8>(c, "coax_x8.toml", read("../specs/coax_x8.toml"));
    bench_case::<12>(
        c,
        "coax_hexa12.toml",
        read("benches/specs/coax_hexa12.toml"),
    );
}

criterion_group!(benches, allocation);
criterion_main!(benches);
