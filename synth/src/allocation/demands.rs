//! Demand sets for certifying allocators: mostly saturating wrenches around hover, random
//! previous speeds for the rate box, and random single and double rotor failures that leave the
//! airframe controllable. Shared by the certification tests, the baseline table and the
//! benchmarks so they all measure the same thing.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::AllocationProblem;
use crate::analysis::{authority, is_controllable};
use crate::spec::Airframe;

/// One allocation problem instance.
#[derive(Debug, Clone, PartialEq)]
pub struct Demand {
    /// Desired wrench, body FRD.
    pub wrench: [f64; 6],
    /// Lower bounds on `u`.
    pub lo: Vec<f64>,
    /// Upper bounds on `u`.
    pub hi: Vec<f64>,
    /// Failed rotors (bit i = rotor i + 1).
    pub failed_mask: u32,
}

/// Failure masks (single and double) under which the airframe stays controllable at hover.
pub fn controllable_failures(airframe: &Airframe) -> Vec<u32> {
    let b = crate::effectiveness::effectiveness(&airframe.rotors);
    let Ok(nominal) = authority(airframe, &b, &[]) else {
        return Vec::new();
    };
    let n = airframe.rotor_count();
    let mut masks = Vec::new();
    for i in 0..n {
        for j in i..n {
            let stopped: Vec<usize> = if i == j { vec![i] } else { vec![i, j] };
            if let Ok(a) = authority(airframe, &b, &stopped)
                && is_controllable(a.as_ref(), nominal.as_ref())
            {
                masks.push(stopped.iter().fold(0u32, |m, &k| m | (1 << k)));
            }
        }
    }
    masks
}

/// `count` demands for `airframe`, deterministic in `seed`.
///
/// Torques are drawn uniformly up to twice the nominal authority of each axis (so most
/// saturate), thrust from 0.2 to 2 times the weight, lateral force (where the rotors make it)
/// up to the largest the rotors can make; half the demands carry a rate box of one 1 ms period
/// around random previous speeds; 40 % fail one or two rotors chosen among the controllable
/// cases (none when there are none).
pub fn demand_set(
    airframe: &Airframe,
    problem: &AllocationProblem,
    count: usize,
    seed: u64,
) -> Vec<Demand> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let b = &problem.b;
    let nominal = authority(airframe, b, &[]).ok().flatten();
    let torque_scale: [f64; 3] = match nominal {
        Some(a) => a.axes().map(|r| r[1].abs().max(r[0].abs())),
        None => [
            problem.row_scale[3],
            problem.row_scale[4],
            problem.row_scale[5],
        ],
    };
    let weight = airframe.body.weight();
    let failures = controllable_failures(airframe);
    let n = problem.rotor_count();
    let period = 1e-3;
    let max_step: Vec<f64> = airframe
        .rotors
        .iter()
        .map(|r| r.max_acceleration * period)
        .collect();
    (0..count)
        .map(|_| {
            let mut wrench = [0.0; 6];
            for (w, &scale) in wrench.iter_mut().zip(&problem.row_scale).take(2) {
                if scale > 0.0 {
                    *w = rng.random_range(-1.0..1.0) * 0.5 * scale;
                }
            }
            wrench[2] = -weight * rng.random_range(0.2..2.0);
            for (k, s) in torque_scale.iter().enumerate() {
                wrench[3 + k] = rng.random_range(-2.0..2.0) * s;
            }
            let failed_mask = if !failures.is_empty() && rng.random_bool(0.4) {
                failures[rng.random_range(0..failures.len())]
            } else {
                0
            };
            let (lo, hi) = if rng.random_bool(0.5) {
                let previous: Vec<f64> = (0..n)
                    .map(|i| rng.random_range(problem.u_min[i].sqrt()..=problem.u_max[i].sqrt()))
                    .collect();
                problem.rate_bounds(&previous, &max_step, failed_mask)
            } else {
                problem.failed_bounds(failed_mask)
            };
            Demand {
                wrench,
                lo,
                hi,
                failed_mask,
            }
        })
        .collect()
}

/// The demand (no failure, no rate box) that takes `solver` the most iterations from a cold
/// start among `count` demands of [`demand_set`]: the worst case the benchmarks measure.
pub fn worst_saturated(
    airframe: &Airframe,
    problem: &AllocationProblem,
    solver: &super::embedded::EmbeddedAllocator,
    count: usize,
    seed: u64,
) -> Option<Demand> {
    let (lo, _) = problem.failed_bounds(0);
    demand_set(airframe, problem, count, seed)
        .into_iter()
        .filter(|d| d.failed_mask == 0 && d.lo == lo)
        .max_by_key(|d| {
            solver
                .solve(&d.wrench, &d.lo, &d.hi, &mut Default::default())
                .iterations
        })
}

/// A run of `steps` consecutive allocation calls as a vehicle makes them: the demand drifts
/// (each component by up to 2 % of its row scale per call, a random walk that wanders deep
/// into saturation), and each call's rate box is one 1 ms period around the rotor speeds the
/// previous call chose (`solve` maps a demand and bounds to those speeds). Starts from a
/// [`demand_set`] demand (keeping its failure mask) at hover speeds. Returns the demands with
/// the bounds each call saw.
pub fn demand_walk(
    airframe: &Airframe,
    problem: &AllocationProblem,
    start: &Demand,
    steps: usize,
    seed: u64,
    mut solve: impl FnMut(&[f64; 6], &[f64], &[f64]) -> Vec<f64>,
) -> Vec<Demand> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let max_step: Vec<f64> = airframe
        .rotors
        .iter()
        .map(|r| r.max_acceleration * 1e-3)
        .collect();
    let mut speed: Vec<f64> = problem.u_pref.iter().map(|u| u.sqrt()).collect();
    let mut wrench = start.wrench;
    (0..steps)
        .map(|_| {
            for (w, &scale) in wrench.iter_mut().zip(&problem.row_scale) {
                *w += rng.random_range(-1.0..1.0) * 0.02 * scale;
            }
            let (lo, hi) = problem.rate_bounds(&speed, &max_step, start.failed_mask);
            speed = solve(&wrench, &lo, &hi);
            Demand {
                wrench,
                lo,
                hi,
                failed_mask: start.failed_mask,
            }
        })
        .collect()
}

/// The allocator comparison set of the allocation-cost issue: `count` demands with
/// `fz = -weight * U(0.6, 1.4)`, each torque uniform in +-1.5 times the smaller side of that
/// axis's nominal authority (`min(|min|, |max|)`), no lateral force, every rotor healthy and no
/// rate box (the speed limits only). Deterministic in `seed`; empty when the airframe cannot
/// hover (no authority to scale by).
pub fn comparison_set(
    airframe: &Airframe,
    problem: &AllocationProblem,
    count: usize,
    seed: u64,
) -> Vec<Demand> {
    let Some(nominal) = authority(airframe, &problem.b, &[]).ok().flatten() else {
        return Vec::new();
    };
    let torque_scale = nominal.axes().map(|r| r[0].abs().min(r[1].abs()));
    let weight = airframe.body.weight();
    let (lo, hi) = problem.failed_bounds(0);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let mut wrench = [0.0; 6];
            wrench[2] = -weight * rng.random_range(0.6..1.4);
            for (k, s) in torque_scale.iter().enumerate() {
                wrench[3 + k] = rng.random_range(-1.5..1.5) * s;
            }
            Demand {
                wrench,
                lo: lo.clone(),
                hi: hi.clone(),
                failed_mask: 0,
            }
        })
        .collect()
}
