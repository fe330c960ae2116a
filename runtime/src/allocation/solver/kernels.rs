//! The small kernels the solver phases share: residuals, the objective, the multiplier test and
//! bounds-safe array access.

use super::super::{AllocatorData, BoundState, WRENCH};
use crate::real::{Real, two_product, two_sum};
use crate::unroll::count;

/// Slack (in normalised units, where the box is about `[0, 1]`) within which a subproblem
/// solution counts as inside its box; it is then clamped, so the result never leaves the box.
pub(super) const FEASIBILITY_TOLERANCE: f32 = 1.0e-6;

pub(super) fn feasibility_tolerance<T: Real>() -> T {
    T::from_f32(FEASIBILITY_TOLERANCE)
}

/// Weighted residual `C x - t` on the controlled axes.
pub(super) fn residual<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    t: &[T; WRENCH],
    x: &[T; N],
    m: usize,
) -> [T; WRENCH] {
    let mut r = [T::ZERO; WRENCH];
    for (k, rk) in r.iter_mut().enumerate().take(m) {
        *rk = -t.get(k).copied().unwrap_or(T::ZERO);
    }
    for i in 0..count::<N>() {
        let xi = get(x, i);
        if let Some(column) = data.columns.get(i) {
            for (rk, c) in r.iter_mut().zip(column.iter()) {
                *rk += *c * xi;
            }
        }
    }
    r
}

/// The objective in normalised units, `|C x - t|^2 + gamma |x - x_pref|^2`, at `to` minus at
/// `from`: from the residual at `from` and the rotors that differ, so two starting points that
/// share most of their rotors are compared for little more than one residual.
pub(super) fn objective_change<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    t: &[T; WRENCH],
    from: &[T; N],
    to: &[T; N],
    m: usize,
) -> T {
    let r = residual(data, t, from, m);
    let mut dr = [T::ZERO; WRENCH];
    let mut penalty = T::ZERO;
    for i in 0..count::<N>() {
        let (a, b, xp) = (get(from, i), get(to, i), get(&data.x_pref, i));
        let d = b - a;
        if d == T::ZERO {
            continue;
        }
        // (b - xp)^2 - (a - xp)^2 = d (a + b - 2 xp).
        penalty += d * (a + b - xp - xp);
        if let Some(column) = data.columns.get(i) {
            for (dk, c) in dr.iter_mut().zip(column.iter()) {
                *dk += *c * d;
            }
        }
    }
    // |r + dr|^2 - |r|^2 = dr . (2 r + dr).
    let mut change = data.gamma * penalty;
    for (rk, dk) in r.iter().zip(dr.iter()) {
        change += *dk * (*rk + *rk + *dk);
    }
    change
}

/// `C x - W_v v` with every product and sum carried as an unevaluated pair, so the result is
/// accurate to a few ulp of itself rather than of its largest term.
pub(super) fn accurate_residual<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    demand: &[T; WRENCH],
    x: &[T; N],
    m: usize,
) -> [T; WRENCH] {
    let mut r = [T::ZERO; WRENCH];
    for (k, rk) in r.iter_mut().enumerate().take(m) {
        let row = data.row_index.get(k).copied().unwrap_or(0);
        let w = data.row_weight.get(k).copied().unwrap_or(T::ZERO);
        let (t, t_err) = two_product(w, demand.get(row).copied().unwrap_or(T::ZERO));
        *rk = compensated_row(&data.columns, k, x, -t, -t_err);
    }
    r
}

/// `sum + carry + sum_i columns[i][k] x_i`, accumulated as an unevaluated pair. Out of line and
/// over slices: its body is one loop, not one unrolled copy per wrench row (about 3 KB of M4
/// flash when it was inlined into the residual's row loop).
#[inline(never)]
fn compensated_row<T: Real>(
    columns: &[[T; WRENCH]],
    k: usize,
    x: &[T],
    mut sum: T,
    mut carry: T,
) -> T {
    for (column, &xi) in columns.iter().zip(x.iter()) {
        let (p, p_err) = two_product(column.get(k).copied().unwrap_or(T::ZERO), xi);
        let (s, s_err) = two_sum(sum, p);
        sum = s;
        carry += p_err + s_err;
    }
    sum + carry
}

/// The bound in the working set whose multiplier most exceeds the tolerance, if any.
/// Also returns the largest violation seen (the tolerance when none exceeds it), so the caller
/// can tell a clear verdict from one near the rounding level.
pub(super) fn most_violated<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    residual: &[T; WRENCH],
    x: &[T; N],
    state: &[BoundState; N],
    pinned: &[bool; N],
) -> (Option<usize>, T) {
    let mut worst: Option<usize> = None;
    let mut worst_violation = data.multiplier_tolerance;
    let mut largest = -T::INFINITY;
    for i in 0..count::<N>() {
        let s = state.get(i).copied().unwrap_or_default();
        if !matches!(s, BoundState::Lower | BoundState::Upper) || pinned.get(i) == Some(&true) {
            continue;
        }
        let Some(column) = data.columns.get(i) else {
            continue;
        };
        let mut g = data.gamma * (get(x, i) - get(&data.x_pref, i));
        for (c, r) in column.iter().zip(residual.iter()) {
            g += *c * *r;
        }
        // At a lower bound the objective must not decrease upwards (g >= 0), at an upper
        // bound not downwards (g <= 0).
        let violation = if s == BoundState::Lower { -g } else { g };
        largest = largest.max(violation);
        if violation > worst_violation {
            worst_violation = violation;
            worst = Some(i);
        }
    }
    (worst, largest)
}

/// Lower bounds below 0 or non-finite become 0; upper bounds below the lower bound or
/// non-finite become the lower bound.
/// `a.swap(i, j)` with the bounds tested first: `slice::swap` panics out of bounds, and the
/// optimiser cannot always prove the pivot indices are in range, which would leave a
/// panicking path in the firmware (the M4 link check finds those).
#[inline]
pub(super) fn swap<E, const L: usize>(a: &mut [E; L], i: usize, j: usize) {
    if i < L && j < L {
        a.swap(i, j);
    }
}

#[inline]
pub(super) fn sanitise<T: Real>(lo: T, hi: T) -> (T, T) {
    let l = if lo.is_finite() {
        lo.max_number(T::ZERO)
    } else {
        T::ZERO
    };
    let h = if hi.is_finite() { hi.max_number(l) } else { l };
    (l, h)
}

pub(super) fn get<const N: usize, T: Real>(a: &[T; N], i: usize) -> T {
    a.get(i).copied().unwrap_or(T::ZERO)
}

pub(super) fn set<const N: usize, T: Real>(a: &mut [T; N], i: usize, value: T) {
    if let Some(slot) = a.get_mut(i) {
        *slot = value;
    }
}
