//! Prints the allocator comparison table of `docs/allocation.md`:
//! `cargo run --release -p synth --example allocation_table`.
//!
//! For every example airframe, 2,000 demands from the certification generator (seed 7); each
//! allocator's objective divided by clarabel's optimum of the same problem, over the demands
//! whose optimum is not ~0 (above 1e-6), where a ratio means something.

use synth::allocation::baselines::{pseudo_inverse_clip, sequential_desaturation};
use synth::allocation::demands::demand_set;
use synth::allocation::embedded::{EmbeddedAllocator, EmbeddedTables, WarmStart};
use synth::allocation::{AllocationProblem, AllocationSettings, reference};

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let median = v.get(v.len() / 2).copied().unwrap_or(f64::NAN);
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    (median, mean, v.last().copied().unwrap_or(f64::NAN))
}

fn main() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs");
    let mut specs: Vec<_> = std::fs::read_dir(&dir)
        .expect("specs/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    specs.sort();
    println!(
        "| airframe | demands | saturated | rotorgen median / mean / worst | pinv + clip median / mean / worst | sequential desaturation median / mean / worst | rotorgen max iterations (bound) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for path in specs {
        let spec = synth::load_designed(&path).expect("spec");
        let problem = AllocationProblem::new(
            &spec.airframe,
            AllocationSettings::from_spec(&spec.airframe),
        );
        let tables = EmbeddedTables::new(&problem).expect("tables");
        let solver = EmbeddedAllocator::new(&tables).expect("solver");
        let demands = demand_set(&spec.airframe, &problem, 2000, 7);
        let (mut ours, mut pinv, mut seq) = (Vec::new(), Vec::new(), Vec::new());
        let (mut saturated, mut max_it) = (0, 0);
        let mut warm = WarmStart::default();
        for d in &demands {
            let r = reference::solve(&problem, &d.wrench, &d.lo, &d.hi).expect("clarabel");
            let e = solver.solve(&d.wrench, &d.lo, &d.hi, &mut warm);
            max_it = max_it.max(e.iterations);
            if e.iterations > 0 {
                saturated += 1;
            }
            if r.objective <= 1e-6 {
                continue;
            }
            ours.push(problem.objective(&e.u, &d.wrench) / r.objective);
            pinv.push(
                problem.objective(
                    &pseudo_inverse_clip(&problem, &d.wrench, &d.lo, &d.hi),
                    &d.wrench,
                ) / r.objective,
            );
            seq.push(
                problem.objective(
                    &sequential_desaturation(&problem, &d.wrench, &d.lo, &d.hi),
                    &d.wrench,
                ) / r.objective,
            );
        }
        let f = |(a, b, c): (f64, f64, f64)| format!("{a:.4} / {b:.4} / {c:.4}");
        println!(
            "| {} | {} | {} | {} | {} | {} | {} ({}) |",
            spec.airframe.name,
            demands.len(),
            saturated,
            f(stats(ours)),
            f(stats(pinv)),
            f(stats(seq)),
            max_it,
            tables.max_iterations
        );
    }
}
