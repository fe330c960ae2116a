//! One embedded allocation per run, inside `measured_allocate`, for instruction counting:
//! `scripts/allocation-instructions.sh` runs this under
//! `valgrind --tool=callgrind --toggle-collect=*measured_allocate*`.
//!
//! Usage: `allocation_instructions SPEC CASE` with CASE `unsaturated`, `worst`, `sweep` or
//! `comparison` (the allocation-cost issue's 2,000-demand set, same output as `sweep`).
//! `sweep` solves the certification test's 10,000 demands in its order (failures, rate boxes,
//! runs of 50 warm-started then 50 cold-started calls), one `measured_allocate` call each, and
//! prints one line per call (index, iterations, status); run under callgrind with
//! `--dump-after=*measured_allocate*` it gives every call's own count.

use std::hint::black_box;

use rotorgen_runtime::allocation::{ActiveSet, Allocation, AllocatorData, Bounds, allocate};
use synth::allocation::demands::{Demand, comparison_set, demand_set, worst_saturated};
use synth::allocation::embedded::{EmbeddedAllocator, EmbeddedTables};
use synth::allocation::{AllocationProblem, AllocationSettings};

#[inline(never)]
fn measured_allocate<const N: usize>(
    data: &AllocatorData<N>,
    v: &[f32; 6],
    bounds: &Bounds<N>,
    warm: &mut ActiveSet<N>,
) -> Allocation<N> {
    allocate(data, v, bounds, warm)
}

fn run<const N: usize>(problem: &AllocationProblem, airframe: &synth::Airframe, case: &str) {
    let tables = EmbeddedTables::new(problem).expect("tables");
    let data: AllocatorData<N> = tables.to_runtime::<N, f32>().expect("rotor count");
    let (lo, hi) = problem.failed_bounds(0);
    let bounds = Bounds::<N> {
        lo: std::array::from_fn(|i| lo[i] as f32),
        hi: std::array::from_fn(|i| hi[i] as f32),
    };
    let v: [f32; 6] = if case == "worst" {
        let solver = EmbeddedAllocator::new(&tables).expect("solver");
        worst_saturated(airframe, problem, &solver, 2000, 11)
            .expect("demands")
            .wrench
            .map(|x| x as f32)
    } else {
        [0.0, 0.0, -airframe.body.weight() as f32, 0.01, -0.01, 0.001]
    };
    if case == "sweep" {
        print_each(&data, sweep_calls(problem, airframe));
        return;
    }
    if case == "comparison" {
        print_each(&data, comparison_calls(problem, airframe));
        return;
    }
    if case == "fingerprint" {
        fingerprint(&data, problem, airframe);
        return;
    }
    let mut warm = ActiveSet::new();
    let a = measured_allocate(
        black_box(&data),
        black_box(&v),
        black_box(&bounds),
        &mut warm,
    );
    println!(
        "{} rotors, {case}: status {:?}, {} iterations",
        N, a.status, a.iterations
    );
}

/// Demands and the calls before which the active set is forgotten (a cold start).
type Calls = (Vec<Demand>, fn(usize) -> bool);

/// The demand set and warm/cold pattern of `synth/tests/allocation_certification.rs`: runs of
/// 50 warm-started then 50 cold-started calls.
fn sweep_calls(problem: &AllocationProblem, airframe: &synth::Airframe) -> Calls {
    (demand_set(airframe, problem, 10_000, 0x5eed_0001), |k| {
        (k / 50) % 2 == 1
    })
}

/// The allocation-cost issue's comparison set (2,000 demands, seed 17), in order, each from a
/// cold start, as the C ABI's `<name>_allocate` (the function the issue measured) solves it.
fn comparison_calls(problem: &AllocationProblem, airframe: &synth::Airframe) -> Calls {
    (comparison_set(airframe, problem, 2_000, 17), |_| true)
}

/// Every output word of the sweep's and the comparison set's calls (each in its order and
/// warm/cold pattern) folded into one FNV-1a hash, with the total iterations: a change to the
/// solver that should not change any result (a restructuring, another loop form) must leave
/// this line as it was.
fn fingerprint<const N: usize>(
    data: &AllocatorData<N>,
    problem: &AllocationProblem,
    airframe: &synth::Airframe,
) {
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let mut fold = |word: u32| {
        for byte in word.to_le_bytes() {
            hash = (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    let mut iterations = 0u64;
    for (demands, cold) in [
        sweep_calls(problem, airframe),
        comparison_calls(problem, airframe),
    ] {
        solve_in_order(data, &demands, cold, |_, a| {
            iterations += u64::from(a.iterations);
            for v in
                a.u.iter()
                    .chain(&a.rotor_speed)
                    .chain(&a.achieved)
                    .chain(&a.unallocated)
            {
                fold(v.to_bits());
            }
            for s in &a.active.state {
                fold(*s as u32);
            }
            fold(a.status as u32);
            fold(a.iterations);
        });
    }
    println!("fingerprint {hash:016x}, {iterations} iterations");
}

/// One `measured_allocate` call per demand, in order, printing `index iterations status`
/// (what `scripts/allocation-instructions.sh` joins with each call's count).
fn print_each<const N: usize>(data: &AllocatorData<N>, (demands, cold): Calls) {
    solve_in_order(data, &demands, cold, |k, a| {
        println!("{k} {} {:?}", a.iterations, a.status);
    });
}

/// One `measured_allocate` call per demand, in order, each result handed to `visit`; the
/// active set is carried from call to call except before calls for which `cold` holds.
fn solve_in_order<const N: usize>(
    data: &AllocatorData<N>,
    demands: &[Demand],
    cold: fn(usize) -> bool,
    mut visit: impl FnMut(usize, &Allocation<N>),
) {
    let mut warm = ActiveSet::new();
    for (k, d) in demands.iter().enumerate() {
        if cold(k) {
            warm = ActiveSet::new();
        }
        let bounds = Bounds::<N> {
            lo: std::array::from_fn(|i| d.lo[i] as f32),
            hi: std::array::from_fn(|i| d.hi[i] as f32),
        };
        let v = d.wrench.map(|x| x as f32);
        let a = measured_allocate(
            black_box(data),
            black_box(&v),
            black_box(&bounds),
            &mut warm,
        );
        visit(k, &a);
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(path), Some(case)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: allocation_instructions SPEC unsaturated|worst");
        std::process::exit(2);
    };
    let spec = synth::load_designed(std::path::Path::new(path)).expect("spec");
    let problem = AllocationProblem::new(
        &spec.airframe,
        AllocationSettings::from_spec(&spec.airframe),
    );
    match spec.airframe.rotor_count() {
        4 => run::<4>(&problem, &spec.airframe, case),
        6 => run::<6>(&problem, &spec.airframe, case),
        8 => run::<8>(&problem, &spec.airframe, case),
        12 => run::<12>(&problem, &spec.airframe, case),
        n => eprintln!("{n} rotors: add an arm to the match"),
    }
}
