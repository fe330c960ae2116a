//! Cost of one controller step (the runtime cascade, f32, allocation and motor map included) on
//! the hexacopter: in steady hover (the allocator's unconstrained fast path), while tracking a
//! step that saturates rotors, and with the LQR law; and of the gain synthesis itself.
//! Run: `cargo bench -p synth --bench control`.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use rotorgen_runtime::control::cascade::{Cascade, CascadeConfig, VehicleState};
use rotorgen_runtime::control::position::PositionSetpoint;
use synth::control::{cascade_config, design};

fn config(control: &str) -> (synth::spec::Airframe, CascadeConfig<6>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/hexa_x_ppnnpn.toml");
    let text = std::fs::read_to_string(&path).expect("spec") + "\n[control]\n" + control;
    let spec = synth::load_str(&path, text).expect("spec");
    let d = design(&spec.airframe).expect("design");
    let c = cascade_config::<6>(&spec.airframe, &d).expect("six rotors");
    (spec.airframe, c)
}

fn bench(c: &mut Criterion) {
    let hover = VehicleState {
        position: [0.0, 0.0, -1.0],
        ..VehicleState::LEVEL
    };
    let at_hover = PositionSetpoint {
        position: [0.0, 0.0, -1.0],
        ..PositionSetpoint::default()
    };
    let far = PositionSetpoint {
        position: [5.0, 3.0, -4.0],
        ..PositionSetpoint::default()
    };
    let mut group = c.benchmark_group("controller_step_hexa");
    for (name, control) in [("cascade", ""), ("lqr", "synthesis = \"lqr\"\n")] {
        let (_, cfg) = config(control);
        let mut cascade = Cascade::<6>::new();
        group.bench_function(format!("{name}_hover"), |b| {
            b.iter(|| cascade.step(&cfg, black_box(&hover), black_box(&at_hover)))
        });
        let mut cascade = Cascade::<6>::new();
        group.bench_function(format!("{name}_saturating"), |b| {
            b.iter(|| {
                // A fresh controller each time: the first steps toward a far setpoint saturate.
                cascade.reset();
                cascade.step(&cfg, black_box(&hover), black_box(&far))
            })
        });
    }
    group.finish();
    let (airframe, _) = config("");
    c.bench_function("design_cascade_hexa", |b| {
        b.iter(|| design(black_box(&airframe)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
