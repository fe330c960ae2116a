//! Cost of simulation: one simulated second of the hexacopter at 1 kHz (RK4, one step per
//! controller period, open-loop hold), calm and in Dryden turbulence with sensor noise; and a
//! 16-run Monte Carlo batch on all cores. Run: `cargo bench -p synth --bench simulate`.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use synth::model::Model;
use synth::sim::{Scenario, ScriptedCommands, run_many, simulate};

fn hexa() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/hexa_x.toml");
    Model::from_airframe(&synth::load_designed(&path).expect("spec").airframe)
}

fn bench(c: &mut Criterion) {
    let model = hexa();
    let hold = ScriptedCommands {
        period: 0.001,
        script: vec![(0.0, model.hover_trim().expect("hover").rotor_speed)],
    };
    let mut group = c.benchmark_group("simulate_1s_hexa_1khz");
    for name in ["hover", "turbulence"] {
        let scenario = Scenario {
            duration: 1.0,
            ..Scenario::standard(name, 6).expect("scenario")
        };
        group.bench_function(name, |b| {
            b.iter(|| simulate(&model, &scenario, &mut hold.clone()))
        });
    }
    group.finish();
    let batch: Vec<Scenario> = (0..16)
        .map(|seed| Scenario {
            seed,
            duration: 1.0,
            ..Scenario::standard("turbulence", 6).expect("scenario")
        })
        .collect();
    c.bench_function("monte_carlo_16x1s_hexa", |b| {
        b.iter(|| run_many(&model, &batch, |_| hold.clone()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
