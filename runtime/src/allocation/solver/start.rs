//! The starting point of the active-set iteration: the cold start or the warm one, whichever
//! has the lower objective.

use super::super::{ActiveSet, AllocatorData, BoundState, WARM_REACH, WRENCH};
use super::kernels::{get, objective_change, set};
use crate::real::Real;
use crate::unroll::count;

/// A feasible starting point in normalised variables `x = u / u_scale`.
pub(super) struct Start<const N: usize, T> {
    /// Lower bounds, normalised.
    pub xl: [T; N],
    /// Upper bounds, normalised.
    pub xh: [T; N],
    /// The iterate.
    pub x: [T; N],
    /// Each rotor's place in the working set.
    pub state: [BoundState; N],
    /// The unconstrained optimum, normalised (outside the box).
    pub x_unconstrained: [T; N],
}

#[inline(always)]
pub(super) fn start<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    t: &[T; WRENCH],
    u: &[T; N],
    lo: &[T; N],
    hi: &[T; N],
    warm: &ActiveSet<N>,
    m: usize,
) -> Start<N, T> {
    // Two feasible starting points: the cold one (rotors whose unconstrained command leaves
    // the box at the bound it crosses, the others free at that command) and the warm one (the
    // bounds remembered from the previous call kept, the rest as cold). The solve starts from
    // whichever has the lower objective: after a small change of demand the remembered set is
    // nearly right, after a large one the unconstrained solution is the better guess, and
    // either way a wrong guess costs one iteration per rotor to undo. The remembered set is
    // considered only near the demand it was found for (`WARM_REACH`; NaN, unknown, is not
    // near): the objective does not tell a stale set from a good one, which on unrelated
    // demands cost up to three times the cold start's iterations (coax_x8: 16 against 5).
    let mut xl = [T::ZERO; N];
    let mut xh = [T::ZERO; N];
    let mut x = [T::ZERO; N];
    let mut state = [BoundState::Free; N];
    let mut x_unconstrained = [T::ZERO; N];
    let mut near = true;
    // The stopped rotor, while there is exactly one (`Some(None)`: none yet; `None`: several).
    let mut stopped: Option<Option<usize>> = Some(None);
    for i in 0..count::<N>() {
        let inv = data.u_scale_inv.get(i).copied().unwrap_or(T::ZERO);
        let l = lo.get(i).copied().unwrap_or(T::ZERO) * inv;
        let h = hi.get(i).copied().unwrap_or(T::ZERO) * inv;
        let x_unc = u.get(i).copied().unwrap_or(T::ZERO) * inv;
        let before = T::from_f32(warm.unconstrained.get(i).copied().unwrap_or(f32::NAN));
        near &= (x_unc - before).abs() <= T::from_f32(WARM_REACH);
        let (cold, cold_x) = if l >= h {
            stopped = match stopped {
                Some(None) => Some(Some(i)),
                _ => None,
            };
            (BoundState::Fixed, l)
        } else {
            place(x_unc, l, h)
        };
        set(&mut xl, i, l);
        set(&mut xh, i, h);
        set(&mut x, i, cold_x);
        set(&mut x_unconstrained, i, x_unc);
        if let Some(c) = state.get_mut(i) {
            *c = cold;
        }
    }
    if let Some(Some(f)) = stopped {
        failure_aware(data, f, &xl, &xh, &mut x, &mut state, &x_unconstrained);
    }
    if near {
        let mut x_warm = x;
        let mut state_warm = state;
        let mut warm_differs = false;
        for i in 0..count::<N>() {
            let cold = state.get(i).copied().unwrap_or_default();
            let remembered = match warm.state.get(i).copied().unwrap_or_default() {
                BoundState::Lower if cold != BoundState::Fixed => BoundState::Lower,
                BoundState::Upper if cold != BoundState::Fixed => BoundState::Upper,
                _ => cold,
            };
            if remembered != cold {
                warm_differs = true;
                let bound = if remembered == BoundState::Lower {
                    get(&xl, i)
                } else {
                    get(&xh, i)
                };
                set(&mut x_warm, i, bound);
                if let Some(w) = state_warm.get_mut(i) {
                    *w = remembered;
                }
            }
        }
        if warm_differs && objective_change(data, t, &x, &x_warm, m) < T::ZERO {
            x = x_warm;
            state = state_warm;
        }
    }

    Start {
        xl,
        xh,
        x,
        state,
        x_unconstrained,
    }
}

/// Where a rotor whose reference command is `value` starts in the box `[l, h]` (`l < h`): held
/// at the bound the command crosses, else free at the command.
#[inline(always)]
fn place<T: Real>(value: T, l: T, h: T) -> (BoundState, T) {
    if value < l {
        (BoundState::Lower, l)
    } else if value > h {
        (BoundState::Upper, h)
    } else {
        (BoundState::Free, value)
    }
}

/// The cold start's holds judged against the optimum with the stopped rotor `f` (the only
/// one) held, instead of the unconstrained one: the precomputed unconstrained optimum still
/// counts on the stopped rotor, so after a failure it leaves the box on most of the others,
/// and a cold start holding all of those released them again one solve each (a twelve-rotor
/// frame's design flights took 21 solves on a fifth of their allocations after each failure).
/// With `f` held at `x_f` the optimum is `x* + P_{:f} (x_f - x*_f) / P_ff` (`P` the inverse
/// Hessian, as in the held-set form), a few operations a rotor. With more than one rotor
/// stopped the caller does not come here; the start is also left as it was when `P_ff` is not
/// a usable pivot.
// Out of line: only calls with a stopped rotor come here.
#[inline(never)]
fn failure_aware<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    f: usize,
    xl: &[T; N],
    xh: &[T; N],
    x: &mut [T; N],
    state: &mut [BoundState; N],
    x_unconstrained: &[T; N],
) {
    let Some(p_row) = data.inverse_hessian.get(f) else {
        return;
    };
    let pivot = p_row.get(f).copied().unwrap_or(T::ZERO);
    // `P` is positive definite, its diagonal at least `1 / (|C|^2 + gamma)`: anything else
    // (a zeroed table, NaN) is not used.
    if !pivot.is_finite() || pivot <= T::ZERO {
        return;
    }
    let lambda = (get(x, f) - get(x_unconstrained, f)) / pivot;
    for i in 0..count::<N>() {
        let Some(slot) = state.get_mut(i) else {
            continue;
        };
        if *slot == BoundState::Fixed {
            continue;
        }
        let reference = get(x_unconstrained, i) + p_row.get(i).copied().unwrap_or(T::ZERO) * lambda;
        // An extreme demand can overflow the reference: that rotor keeps its cold place.
        if !reference.is_finite() {
            continue;
        }
        let (s, v) = place(reference, get(xl, i), get(xh, i));
        *slot = s;
        set(x, i, v);
    }
}
