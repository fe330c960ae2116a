//! The primal active-set iteration from a feasible start, with its hard iteration bound.

use super::super::{AllocationStatus, AllocatorData, BoundState, WRENCH};
use super::kernels::{accurate_residual, feasibility_tolerance, get, most_violated, residual, set};
use super::start::Start;
use super::subproblem::subproblem;
use crate::real::Real;
use crate::unroll::count;

/// Multipliers (normalised units) at least this far on the right side of zero cannot have
/// their sign decided by rounding: the plain f32 gradient is good to about 1e-4 at the default
/// priorities, so the compensated re-check is skipped.
const CLEAR_MULTIPLIER: f32 = 1.0e-3;

/// Runs the iteration from `start` (updated in place) and says how it ended and after how
/// many subproblem solves.
#[inline(always)]
pub(super) fn iterate<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    demand: &[T; WRENCH],
    t: &[T; WRENCH],
    start: &mut Start<N, T>,
    m: usize,
) -> (AllocationStatus, u32) {
    let Start {
        xl,
        xh,
        x,
        state,
        x_unconstrained,
    } = start;
    let (xl, xh) = (&*xl, &*xh);
    let mut status = AllocationStatus::IterationLimit;
    let mut iterations = 0u32;
    let mut just_freed: Option<usize> = None;
    let mut verified = false;
    let mut pinned = [false; N];
    // Whether the next subproblem is to be solved without the held-set form (once per call,
    // when a close verdict rests on a rough held-set solution).
    let (mut exact, mut resolved_exactly) = (false, false);
    // The subproblem minimiser, written for the free rotors only (the others are not read).
    let mut target = [T::ZERO; N];
    while iterations < data.max_iterations {
        iterations += 1;
        // `rough`: this solution may be too rough for a close multiplier verdict.
        let rough = subproblem(data, t, x, state, x_unconstrained, exact, &mut target);
        exact = false;

        // Longest step towards the subproblem minimiser that stays in the box.
        let mut alpha = T::ONE;
        let mut blocking: Option<(usize, BoundState)> = None;
        for i in 0..count::<N>() {
            if state.get(i) != Some(&BoundState::Free) {
                continue;
            }
            let (xi, ti) = (get(x, i), get(&target, i));
            let (l, h) = (get(xl, i), get(xh, i));
            let p = ti - xi;
            if ti < l - feasibility_tolerance::<T>() && p < T::ZERO {
                // Never NaN: finite over finite and non-zero.
                let a = ((l - xi) / p).max_number(T::ZERO);
                if a < alpha {
                    alpha = a;
                    blocking = Some((i, BoundState::Lower));
                }
            } else if ti > h + feasibility_tolerance::<T>() && p > T::ZERO {
                let a = ((h - xi) / p).max_number(T::ZERO);
                if a < alpha {
                    alpha = a;
                    blocking = Some((i, BoundState::Upper));
                }
            }
        }

        let mut stepped = false;
        if let Some((j, side)) = blocking {
            if just_freed == Some(j) && alpha <= feasibility_tolerance::<T>() {
                // The rotor just released wants straight back out: its multiplier was a
                // rounding-level tie. Put it back, keep it there for the rest of this call,
                // and look for another multiplier from the unchanged iterate.
                if let Some(slot) = state.get_mut(j) {
                    *slot = side;
                }
                if let Some(p) = pinned.get_mut(j) {
                    *p = true;
                }
            } else {
                for i in 0..count::<N>() {
                    if state.get(i) == Some(&BoundState::Free) {
                        let xi = get(x, i);
                        set(x, i, xi + alpha * (get(&target, i) - xi));
                    }
                }
                let bound = if side == BoundState::Lower {
                    get(xl, j)
                } else {
                    get(xh, j)
                };
                set(x, j, bound);
                if let Some(slot) = state.get_mut(j) {
                    *slot = side;
                }
                just_freed = None;
                continue;
            }
            stepped = true;
        }

        if !stepped {
            for i in 0..count::<N>() {
                if state.get(i) == Some(&BoundState::Free) {
                    set(x, i, get(&target, i).clamp_to(get(xl, i), get(xh, i)));
                }
            }
        }

        // Multipliers of the bounds in the working set (half the objective's gradient), first
        // from the plain residual; a claim of optimality is then checked once more with the
        // residual computed in compensated arithmetic, because in f32 the plain one carries
        // rounding of the large high-priority terms that can hide a small but real multiplier.
        let (mut worst, largest) = most_violated(data, &residual(data, t, x, m), x, state, &pinned);
        // Every multiplier clearly of the right sign: the verdict cannot be rounding.
        let clear = largest < -T::from_f32(CLEAR_MULTIPLIER);
        if worst.is_none() && !clear && rough && !resolved_exactly {
            // A close verdict on a rough held-set solution: solve the same subproblem again in
            // another form and judge that (subproblem's HELD_RESOLUTION).
            resolved_exactly = true;
            exact = true;
            continue;
        }
        if worst.is_none() && !verified && !clear {
            verified = true;
            worst = most_violated(
                data,
                &accurate_residual(data, demand, x, m),
                x,
                state,
                &pinned,
            )
            .0;
        }
        match worst {
            None => {
                status = AllocationStatus::Optimal;
                break;
            }
            Some(i) => {
                if let Some(slot) = state.get_mut(i) {
                    *slot = BoundState::Free;
                }
                just_freed = Some(i);
            }
        }
    }

    (status, iterations)
}
