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
        sweep(&data, problem, airframe);
        return;
    }
    if case == "comparison" {
        comparison(&data, problem, airframe);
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

/// The demand set and warm/cold pattern of `synth/tests/allocation_certification.rs`.
fn sweep<const N: usize>(
    data: &AllocatorData<N>,
    problem: &AllocationProblem,
    airframe: &synth::Airframe,
) {
    let demands = demand_set(airframe, problem, 10_000, 0x5eed_0001);
    solve_each(data, &demands, |k| (k / 50) % 2 == 1);
}

/// The allocation-cost issue's comparison set (2,000 demands, seed 17), solved in order from a
/// cold start every call, as the C ABI's `<name>_allocate` (the function the issue measured)
/// solves them.
fn comparison<const N: usize>(
    data: &AllocatorData<N>,
    problem: &AllocationProblem,
    airframe: &synth::Airframe,
) {
    let demands = comparison_set(airframe, problem, 2_000, 17);
    solve_each(data, &demands, |_| true);
}

/// Every output word of the sweep's and the comparison set's calls (in their orders and
/// warm/cold patterns) folded into one FNV-1a hash, with the total iterations: a change to the
/// solver that should not change any result (a restructuring, another loop form) must leave
/// this line as it was.
fn fingerprint<const N: usize>(
    data: &AllocatorData<N>,
    problem: &AllocationProblem,
    airframe: &synth::Airframe,
) {
    let sets = [
        (demand_set(airframe, problem, 10_000, 0x5eed_0001), true),
        (comparison_set(airframe, problem, 2_000, 17), false),
    ];
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let mut fold = |word: u32| {
        for byte in word.to_le_bytes() {
            hash = (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    let mut iterations = 0u64;
    for (demands, pattern) in &sets {
        let mut warm = ActiveSet::new();
        for (k, d) in demands.iter().enumerate() {
            if *pattern && (k / 50) % 2 == 1 {
                warm = ActiveSet::new();
            }
            let bounds = Bounds::<N> {
                lo: std::array::from_fn(|i| d.lo[i] as f32),
                hi: std::array::from_fn(|i| d.hi[i] as f32),
            };
            let a = allocate(data, &d.wrench.map(|x| x as f32), &bounds, &mut warm);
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
        }
    }
    println!("fingerprint {hash:016x}, {iterations} iterations");
}

/// One `measured_allocate` call per demand, in order, printing `index iterations status`;
/// the active set is carried from call to call except before calls for which `cold` holds.
fn solve_each<const N: usize>(
    data: &AllocatorData<N>,
    demands: &[Demand],
    cold: impl Fn(usize) -> bool,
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
        println!("{k} {} {:?}", a.iterations, a.status);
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
