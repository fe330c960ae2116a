//! The allocator: a precomputed unconstrained solution, then a primal active-set method for the
//! box-constrained weighted least-squares problem when that solution leaves the box.
//!
//! Each iteration minimises the objective with the rotors of the working set held at their
//! bounds. If that minimiser is outside the box, the iterate moves towards it until the first
//! rotor reaches a bound, which joins the working set; otherwise the iterate takes it, and the
//! rotor whose bound multiplier has the wrong sign (if any) leaves the working set. The
//! objective never increases, so stopping at the iteration bound still returns a feasible point
//! no worse than the start.

//!
//! The phases, one module each: `fast_path` (the unconstrained optimum, the invalid-demand
//! fallback), `start` (cold or warm start), `iteration` (the active-set loop and its bound),
//! `subproblem` (the free-set minimiser in its three forms) and `kernels`.

mod fast_path;
mod iteration;
mod kernels;
mod start;
mod subproblem;

use super::{ActiveSet, Allocation, AllocationStatus, AllocatorData, BoundState, Bounds, WRENCH};
use crate::real::Real;
use crate::unroll::count;
use fast_path::{FastPath, fast_path};
use kernels::{get, set};

/// Solves the allocation problem for `demand` (Fx, Fy, Fz, Mx, My, Mz) within `bounds`.
///
/// `warm` carries the active set from the previous call in and this call's out; any value is a
/// valid start. The returned `u` is always within the (sanitised) bounds: lower bounds below 0
/// or non-finite become 0, upper bounds below the lower bound or non-finite become the lower
/// bound.
// Never inlined: the controller and the standalone allocator call it from two places, and two
// inlined copies of the active-set loop would double its (already dominant) flash.
#[inline(never)]
pub fn allocate<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    demand: &[T; WRENCH],
    bounds: &Bounds<N, T>,
    warm: &mut ActiveSet<N>,
) -> Allocation<N, T> {
    let (u, lo, hi) = match fast_path(data, demand, bounds, warm) {
        FastPath::Done(result) => return result,
        FastPath::Iterate { u, lo, hi } => (u, lo, hi),
    };
    let m = data.rows.min(WRENCH);
    // Weighted demand on the controlled axes.
    let mut t = [T::ZERO; WRENCH];
    for ((tk, &row), &w) in t
        .iter_mut()
        .zip(data.row_index.iter())
        .zip(data.row_weight.iter())
        .take(m)
    {
        *tk = w * demand.get(row).copied().unwrap_or(T::ZERO);
    }

    let mut start = start::start(data, &t, &u, &lo, &hi, warm, m);
    let (status, iterations) = iteration::iterate(data, demand, &t, &mut start, m);
    let (x, state) = (start.x, start.state);

    let mut u = [T::ZERO; N];
    for i in 0..count::<N>() {
        let s = get(&data.u_scale, i);
        let ui = if state.get(i) == Some(&BoundState::Fixed) {
            get(&lo, i)
        } else {
            (get(&x, i) * s).clamp_to(get(&lo, i), get(&hi, i))
        };
        set(&mut u, i, ui);
    }
    *warm = ActiveSet {
        state,
        unconstrained: start.x_unconstrained.map(|x| x.to_f64() as f32),
    };
    finish(data, demand, u, *warm, status, iterations)
}

#[inline(always)]
fn finish<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    demand: &[T; WRENCH],
    u: [T; N],
    active: ActiveSet<N>,
    status: AllocationStatus,
    iterations: u32,
) -> Allocation<N, T> {
    let mut rotor_speed = [T::ZERO; N];
    let mut achieved = [T::ZERO; WRENCH];
    for i in 0..count::<N>() {
        let ui = get(&u, i);
        set(&mut rotor_speed, i, ui.sqrt());
        if let Some(column) = data.rotor_wrench.get(i) {
            for (a, b) in achieved.iter_mut().zip(column.iter()) {
                *a += *b * ui;
            }
        }
    }
    let mut unallocated = [T::ZERO; WRENCH];
    for ((r, d), a) in unallocated
        .iter_mut()
        .zip(demand.iter())
        .zip(achieved.iter())
    {
        *r = *d - *a;
    }
    Allocation {
        u,
        rotor_speed,
        achieved,
        unallocated,
        active,
        status,
        iterations,
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    const GAMMA: f32 = 1.0e-4;

    /// Two rotors that both push +Fz with unit effectiveness, Fz the only controlled axis:
    /// `minimise (u1 + u2 - v)^2 + gamma |u - 0.5|^2` on the box.
    fn pair() -> AllocatorData<2> {
        let mut d = AllocatorData::<2>::zeroed();
        d.rotor_wrench = [[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]; 2];
        d.rows = 1;
        d.row_index[0] = 2;
        d.row_weight[0] = 1.0;
        d.columns = [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]; 2];
        d.gram = [[1.0; 2]; 2];
        d.x_pref = [0.5, 0.5];
        d.gamma = GAMMA;
        let g = 1.0 / (2.0 + GAMMA);
        d.wrench_gain = [[0.0, 0.0, g, 0.0, 0.0, 0.0]; 2];
        d.u_offset = [0.5 - g, 0.5 - g];
        d.multiplier_tolerance = 1.0e-2 * GAMMA;
        d.max_iterations = 12;
        d
    }

    fn box_of(lo: [f32; 2], hi: [f32; 2]) -> Bounds<2> {
        Bounds { lo, hi }
    }

    fn wrench(fz: f32) -> [f32; 6] {
        [0.0, 0.0, fz, 0.0, 0.0, 0.0]
    }

    #[test]
    fn reachable_demand_takes_the_fast_path() {
        let a = allocate(
            &pair(),
            &wrench(1.0),
            &box_of([0.0; 2], [1.0; 2]),
            &mut ActiveSet::new(),
        );
        assert_eq!(a.status, AllocationStatus::Unconstrained);
        assert_eq!(a.iterations, 0);
        assert!(
            (a.u[0] - 0.5).abs() < 1e-6 && (a.u[1] - 0.5).abs() < 1e-6,
            "{:?}",
            a.u
        );
        assert!(a.unallocated[2].abs() < 1e-6);
    }

    #[test]
    fn unreachable_demand_saturates_both_and_reports_the_remainder() {
        let a = allocate(
            &pair(),
            &wrench(3.0),
            &box_of([0.0; 2], [1.0; 2]),
            &mut ActiveSet::new(),
        );
        assert_eq!(a.status, AllocationStatus::Optimal);
        assert_eq!(a.u, [1.0, 1.0]);
        assert_eq!(a.active.state, [BoundState::Upper, BoundState::Upper]);
        assert!((a.unallocated[2] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn a_stopped_rotor_is_fixed_and_the_other_takes_the_load() {
        let a = allocate(
            &pair(),
            &wrench(0.8),
            &box_of([0.0, 0.0], [1.0, 0.0]),
            &mut ActiveSet::new(),
        );
        assert_eq!(a.status, AllocationStatus::Optimal);
        assert_eq!(a.u[1], 0.0);
        assert_eq!(a.active.state[1], BoundState::Fixed);
        // (u1 - 0.8)^2 + gamma (u1 - 0.5)^2 is least at (0.8 + 0.5 gamma) / (1 + gamma).
        let want = (0.8 + 0.5 * GAMMA) / (1.0 + GAMMA);
        assert!((a.u[0] - want).abs() < 1e-6, "{} vs {want}", a.u[0]);
    }

    /// `pair()` with its inverse Hessian, which the failure-aware start reads.
    fn pair_with_inverse_hessian() -> AllocatorData<2> {
        let mut d = pair();
        // (C^T C + gamma I)^-1 with C^T C = [[1, 1], [1, 1]].
        let det = (1.0 + GAMMA) * (1.0 + GAMMA) - 1.0;
        d.inverse_hessian = [
            [(1.0 + GAMMA) / det, -1.0 / det],
            [-1.0 / det, (1.0 + GAMMA) / det],
        ];
        d
    }

    #[test]
    fn a_stopped_rotor_leaves_the_other_to_carry_the_demand_in_one_solve() {
        // The unconstrained optimum gives each rotor about 0.45 of 0.9, below rotor 1's
        // lower bound of 0.6, where a start judged by it would hold rotor 1 and spend a solve
        // releasing it; with rotor 2 stopped rotor 1 must carry all of it, which the
        // failure-aware start sees at once.
        let a = allocate(
            &pair_with_inverse_hessian(),
            &wrench(0.9),
            &box_of([0.6, 0.0], [1.0, 0.0]),
            &mut ActiveSet::new(),
        );
        assert_eq!(a.status, AllocationStatus::Optimal);
        assert_eq!(a.iterations, 1);
        let want = (0.9 + 0.5 * GAMMA) / (1.0 + GAMMA);
        assert!((a.u[0] - want).abs() < 1e-5, "{} vs {want}", a.u[0]);
        assert_eq!(a.u[1], 0.0);
    }

    #[test]
    fn a_stopped_rotor_and_an_extreme_demand_stay_in_the_box() {
        for fz in [1.0e30f32, -1.0e30, 3.0e38, -3.0e38] {
            let a = allocate(
                &pair_with_inverse_hessian(),
                &wrench(fz),
                &box_of([0.0, 0.0], [1.0, 0.0]),
                &mut ActiveSet::new(),
            );
            assert!((0.0..=1.0).contains(&a.u[0]), "{fz}: {:?}", a.u);
            assert_eq!(a.u[1], 0.0, "{fz}");
            assert!(a.rotor_speed.iter().all(|w| w.is_finite()), "{fz}");
        }
    }

    #[test]
    fn non_finite_demand_gives_the_preferred_command_within_bounds() {
        let a = allocate(
            &pair(),
            &wrench(f32::NAN),
            &box_of([0.0; 2], [0.4; 2]),
            &mut ActiveSet::new(),
        );
        assert_eq!(a.status, AllocationStatus::InvalidDemand);
        assert_eq!(a.u, [0.4, 0.4]);
        assert!(a.unallocated.iter().all(|r| r.is_finite()));
    }

    #[test]
    fn broken_bounds_are_sanitised_not_trusted() {
        let a = allocate(
            &pair(),
            &wrench(1.0),
            &box_of([f32::NAN, 0.2], [-1.0, f32::INFINITY]),
            &mut ActiveSet::new(),
        );
        assert_eq!(a.u[0], 0.0); // [NaN, -1] becomes [0, 0]
        assert_eq!(a.u[1], 0.2); // [0.2, inf] becomes [0.2, 0.2]
    }

    #[test]
    fn iteration_limit_still_returns_a_feasible_point() {
        let mut d = pair();
        d.max_iterations = 0;
        let a = allocate(
            &d,
            &wrench(3.0),
            &box_of([0.0; 2], [1.0; 2]),
            &mut ActiveSet::new(),
        );
        assert_eq!(a.status, AllocationStatus::IterationLimit);
        assert!(a.u.iter().all(|u| (0.0..=1.0).contains(u)));
    }

    #[test]
    fn a_wrong_warm_start_is_corrected() {
        // Warm start claims both rotors at their lower bound; the demand needs them free. The
        // remembered optimum is this demand's own, so the set is trusted and must be undone.
        let g = 1.0 / (2.0 + GAMMA);
        let x_star = 0.5 - g + g * 1.2;
        let mut warm = ActiveSet {
            state: [BoundState::Lower, BoundState::Lower],
            unconstrained: [x_star; 2],
        };
        let a = allocate(
            &pair(),
            &wrench(1.2),
            &box_of([0.0; 2], [0.7; 2]),
            &mut warm,
        );
        assert!(matches!(
            a.status,
            AllocationStatus::Optimal | AllocationStatus::Unconstrained
        ));
        assert!((a.u[0] + a.u[1] - 1.2).abs() < 1e-3, "{:?}", a.u);
        assert_eq!(warm.state, a.active.state);
    }

    /// A remembered set is used only near the demand it was found for. Two rotors of unequal
    /// effectiveness (1 and 0.5 on Fz), demand 1.6 within `[0, 1]`: the unconstrained optimum
    /// has only the first rotor above its bound, the optimum both at their upper bounds, so a
    /// cold start needs an add that the right remembered set saves, if it is trusted.
    #[test]
    fn a_remembered_set_is_used_only_near_its_demand() {
        let mut d = pair();
        d.rotor_wrench[1][2] = 0.5;
        d.columns[1][0] = 0.5;
        d.gram = [[1.0, 0.5], [0.5, 0.25]];
        // x = (C^T C + gamma I)^-1 (C^T v + gamma x_pref), by Cramer's rule.
        let (a, b, c) = (1.0 + GAMMA, 0.5, 0.25 + GAMMA);
        let det = a * c - b * b;
        let inv = [[c / det, -b / det], [-b / det, a / det]];
        for (i, row) in inv.iter().enumerate() {
            d.wrench_gain[i][2] = row[0] + 0.5 * row[1];
            d.u_offset[i] = GAMMA * 0.5 * (row[0] + row[1]);
        }
        let solve =
            |warm: &mut ActiveSet<2>| allocate(&d, &wrench(1.6), &box_of([0.0; 2], [1.0; 2]), warm);
        let mut cold = ActiveSet::new();
        let reference = solve(&mut cold);
        assert_eq!(reference.status, AllocationStatus::Optimal);
        assert_eq!(reference.active.state, [BoundState::Upper; 2]);
        assert!(reference.iterations >= 2, "{}", reference.iterations);
        // The right set, remembered for this very demand: trusted, one solve.
        let mut near = ActiveSet {
            state: [BoundState::Upper; 2],
            unconstrained: cold.unconstrained,
        };
        let from_near = solve(&mut near);
        assert_eq!(from_near.iterations, 1);
        // The same set remembered for a demand far away: not trusted, a cold start.
        let mut far = ActiveSet {
            state: [BoundState::Upper; 2],
            unconstrained: cold
                .unconstrained
                .map(|x| x + 2.0 * crate::allocation::WARM_REACH),
        };
        let from_far = solve(&mut far);
        assert_eq!(from_far.iterations, reference.iterations);
        for a in [&from_near, &from_far] {
            assert_eq!(a.status, AllocationStatus::Optimal);
            assert_eq!(a.u, reference.u);
        }
    }
}
