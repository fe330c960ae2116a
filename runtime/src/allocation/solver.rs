//! The allocator: a precomputed unconstrained solution, then a primal active-set method for the
//! box-constrained weighted least-squares problem when that solution leaves the box.
//!
//! Each iteration minimises the objective with the rotors of the working set held at their
//! bounds. If that minimiser is outside the box, the iterate moves towards it until the first
//! rotor reaches a bound, which joins the working set; otherwise the iterate takes it, and the
//! rotor whose bound multiplier has the wrong sign (if any) leaves the working set. The
//! objective never increases, so stopping at the iteration bound still returns a feasible point
//! no worse than the start.

use super::ldl::{MAX_SYSTEM, factor_in_place, solve_factored};
use super::{ActiveSet, Allocation, AllocationStatus, AllocatorData, BoundState, Bounds, WRENCH};
use crate::real::{Real, two_product, two_sum};

/// Slack (in normalised units, where the box is about `[0, 1]`) within which a subproblem
/// solution counts as inside its box; it is then clamped, so the result never leaves the box.
const FEASIBILITY_TOLERANCE: f32 = 1.0e-6;

fn feasibility_tolerance<T: Real>() -> T {
    T::from_f32(FEASIBILITY_TOLERANCE)
}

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
    // Fast path: the precomputed unconstrained optimum, checked against the (sanitised) box.
    let m = data.rows.min(WRENCH);
    let mut u = data.u_offset;
    let mut lo = [T::ZERO; N];
    let mut hi = [T::ZERO; N];
    let mut inside = true;
    for ((((ui, gain), (l, h)), &bl), &bh) in u
        .iter_mut()
        .zip(data.wrench_gain.iter())
        .zip(lo.iter_mut().zip(hi.iter_mut()))
        .zip(bounds.lo.iter())
        .zip(bounds.hi.iter())
    {
        for (g, v) in gain.iter().zip(demand.iter()) {
            *ui += *g * *v;
        }
        (*l, *h) = sanitise(bl, bh);
        inside &= *ui >= *l && *ui <= *h;
    }
    if inside {
        *warm = ActiveSet::new();
        return finish(data, demand, u, *warm, AllocationStatus::Unconstrained, 0);
    }
    // A non-finite demand never passes the box check above: each u picks up gain * v for
    // every component, and a non-finite v makes that NaN (0 * inf) or infinite.
    if !demand.iter().all(|v| v.is_finite()) {
        let mut u = [T::ZERO; N];
        for (((ui, (&xp, &s)), &bl), &bh) in u
            .iter_mut()
            .zip(data.x_pref.iter().zip(data.u_scale.iter()))
            .zip(bounds.lo.iter())
            .zip(bounds.hi.iter())
        {
            let (l, h) = sanitise(bl, bh);
            *ui = (xp * s).clamp_to(l, h);
        }
        *warm = ActiveSet::new();
        let mut out = finish(
            data,
            &[T::ZERO; WRENCH],
            u,
            *warm,
            AllocationStatus::InvalidDemand,
            0,
        );
        out.unallocated = [T::ZERO; WRENCH];
        return out;
    }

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

    // Two feasible starting points: the cold one (rotors whose unconstrained command leaves
    // the box at the bound it crosses, the others free at that command) and the warm one (the
    // bounds remembered from the previous call kept, the rest as cold). The solve starts from
    // whichever has the lower objective: after a small change of demand the remembered set is
    // nearly right, after a large one the unconstrained solution is the better guess, and
    // either way a wrong guess costs one iteration per rotor to undo.
    let mut xl = [T::ZERO; N];
    let mut xh = [T::ZERO; N];
    let mut x = [T::ZERO; N];
    let mut state = [BoundState::Free; N];
    let mut x_warm = [T::ZERO; N];
    let mut state_warm = [BoundState::Free; N];
    let mut warm_differs = false;
    for i in 0..N {
        let inv = data.u_scale_inv.get(i).copied().unwrap_or(T::ZERO);
        let l = lo.get(i).copied().unwrap_or(T::ZERO) * inv;
        let h = hi.get(i).copied().unwrap_or(T::ZERO) * inv;
        let x_unc = u.get(i).copied().unwrap_or(T::ZERO) * inv;
        let (cold, cold_x) = if l >= h {
            (BoundState::Fixed, l)
        } else if x_unc < l {
            (BoundState::Lower, l)
        } else if x_unc > h {
            (BoundState::Upper, h)
        } else {
            (BoundState::Free, x_unc)
        };
        let (remembered, remembered_x) = match warm.state.get(i).copied().unwrap_or_default() {
            BoundState::Lower if cold != BoundState::Fixed => (BoundState::Lower, l),
            BoundState::Upper if cold != BoundState::Fixed => (BoundState::Upper, h),
            _ => (cold, cold_x),
        };
        warm_differs |= remembered != cold;
        set(&mut xl, i, l);
        set(&mut xh, i, h);
        set(&mut x, i, cold_x);
        set(&mut x_warm, i, remembered_x);
        if let (Some(c), Some(w)) = (state.get_mut(i), state_warm.get_mut(i)) {
            (*c, *w) = (cold, remembered);
        }
    }
    if warm_differs && objective(data, &t, &x_warm, m) < objective(data, &t, &x, m) {
        x = x_warm;
        state = state_warm;
    }

    let mut status = AllocationStatus::IterationLimit;
    let mut iterations = 0u32;
    let mut just_freed: Option<usize> = None;
    let mut verified = false;
    let mut pinned = [false; N];
    while iterations < data.max_iterations {
        iterations += 1;
        let target = subproblem(data, &t, &x, &state);

        // Longest step towards the subproblem minimiser that stays in the box.
        let mut alpha = T::ONE;
        let mut blocking: Option<(usize, BoundState)> = None;
        for i in 0..N {
            if state.get(i) != Some(&BoundState::Free) {
                continue;
            }
            let (xi, ti) = (get(&x, i), get(&target, i));
            let (l, h) = (get(&xl, i), get(&xh, i));
            let p = ti - xi;
            if ti < l - feasibility_tolerance::<T>() && p < T::ZERO {
                let a = ((l - xi) / p).max(T::ZERO);
                if a < alpha {
                    alpha = a;
                    blocking = Some((i, BoundState::Lower));
                }
            } else if ti > h + feasibility_tolerance::<T>() && p > T::ZERO {
                let a = ((h - xi) / p).max(T::ZERO);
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
                for i in 0..N {
                    if state.get(i) == Some(&BoundState::Free) {
                        let xi = get(&x, i);
                        set(&mut x, i, xi + alpha * (get(&target, i) - xi));
                    }
                }
                let bound = if side == BoundState::Lower {
                    get(&xl, j)
                } else {
                    get(&xh, j)
                };
                set(&mut x, j, bound);
                if let Some(slot) = state.get_mut(j) {
                    *slot = side;
                }
                just_freed = None;
                continue;
            }
            stepped = true;
        }

        if !stepped {
            for i in 0..N {
                if state.get(i) == Some(&BoundState::Free) {
                    set(
                        &mut x,
                        i,
                        get(&target, i).clamp_to(get(&xl, i), get(&xh, i)),
                    );
                }
            }
        }

        // Multipliers of the bounds in the working set (half the objective's gradient), first
        // from the plain residual; a claim of optimality is then checked once more with the
        // residual computed in compensated arithmetic, because in f32 the plain one carries
        // rounding of the large high-priority terms that can hide a small but real multiplier.
        let (mut worst, largest) =
            most_violated(data, &residual(data, &t, &x, m), &x, &state, &pinned);
        // Every multiplier clearly of the right sign: the verdict cannot be rounding.
        let clear = largest < -T::from_f32(CLEAR_MULTIPLIER);
        if worst.is_none() && !verified && !clear {
            verified = true;
            worst = most_violated(
                data,
                &accurate_residual(data, demand, &x, m),
                &x,
                &state,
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

    let mut u = [T::ZERO; N];
    for (i, ui) in u.iter_mut().enumerate() {
        let s = get(&data.u_scale, i);
        *ui = (get(&x, i) * s).clamp_to(get(&lo, i), get(&hi, i));
        if state.get(i) == Some(&BoundState::Fixed) {
            *ui = get(&lo, i);
        }
    }
    *warm = ActiveSet { state };
    finish(data, demand, u, *warm, status, iterations)
}

/// Weighted residual `C x - t` on the controlled axes.
fn residual<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    t: &[T; WRENCH],
    x: &[T; N],
    m: usize,
) -> [T; WRENCH] {
    let mut r = [T::ZERO; WRENCH];
    for (k, rk) in r.iter_mut().enumerate().take(m) {
        *rk = -t.get(k).copied().unwrap_or(T::ZERO);
    }
    for (column, &xi) in data.columns.iter().zip(x.iter()) {
        for (rk, c) in r.iter_mut().zip(column.iter()) {
            *rk += *c * xi;
        }
    }
    r
}

/// The objective in normalised units, `|C x - t|^2 + gamma |x - x_pref|^2`.
fn objective<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    t: &[T; WRENCH],
    x: &[T; N],
    m: usize,
) -> T {
    let mut j = T::ZERO;
    for r in residual(data, t, x, m) {
        j += r * r;
    }
    let mut p = T::ZERO;
    for (&xi, &xp) in x.iter().zip(data.x_pref.iter()) {
        p += (xi - xp) * (xi - xp);
    }
    j + data.gamma * p
}

/// `C x - W_v v` with every product and sum carried as an unevaluated pair, so the result is
/// accurate to a few ulp of itself rather than of its largest term.
fn accurate_residual<const N: usize, T: Real>(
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
        let mut sum = -t;
        let mut carry = -t_err;
        for (column, &xi) in data.columns.iter().zip(x.iter()) {
            let (p, p_err) = two_product(column.get(k).copied().unwrap_or(T::ZERO), xi);
            let (s, s_err) = two_sum(sum, p);
            sum = s;
            carry += p_err + s_err;
        }
        *rk = sum + carry;
    }
    r
}

/// The bound in the working set whose multiplier most exceeds the tolerance, if any.
/// Also returns the largest violation seen (the tolerance when none exceeds it), so the caller
/// can tell a clear verdict from one near the rounding level.
fn most_violated<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    residual: &[T; WRENCH],
    x: &[T; N],
    state: &[BoundState; N],
    pinned: &[bool; N],
) -> (Option<usize>, T) {
    let mut worst: Option<usize> = None;
    let mut worst_violation = data.multiplier_tolerance;
    let mut largest = -T::INFINITY;
    for (i, column) in data.columns.iter().enumerate() {
        let s = state.get(i).copied().unwrap_or_default();
        if !matches!(s, BoundState::Lower | BoundState::Upper) || pinned.get(i) == Some(&true) {
            continue;
        }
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
fn swap<E, const L: usize>(a: &mut [E; L], i: usize, j: usize) {
    if i < L && j < L {
        a.swap(i, j);
    }
}

#[inline]
fn sanitise<T: Real>(lo: T, hi: T) -> (T, T) {
    let l = if lo.is_finite() {
        lo.max(T::ZERO)
    } else {
        T::ZERO
    };
    let h = if hi.is_finite() { hi.max(l) } else { l };
    (l, h)
}

fn get<const N: usize, T: Real>(a: &[T; N], i: usize) -> T {
    a.get(i).copied().unwrap_or(T::ZERO)
}

fn set<const N: usize, T: Real>(a: &mut [T; N], i: usize, value: T) {
    if let Some(slot) = a.get_mut(i) {
        *slot = value;
    }
}

/// Smallest pivot-to-diagonal ratio for which the wrench-space factorisation is trusted: pivots
/// carry an absolute error of a few ulp of their diagonal (about 3e-7 relative in f32), so above
/// this ratio every pivot is known to about 0.03 %.
const PIVOT_RESOLUTION: f32 = 1.0e-3;

/// Smallest pivot-to-diagonal ratio above which the wrench-space solution skips its correction
/// step. The cancellation the correction repairs grows like the inverse of that ratio: above
/// 0.1 it costs at most about one decimal digit of `x`, which is below what the multiplier
/// tests and the objective tolerance resolve (the certification is unchanged, demand for
/// demand, with or without the step there).
const CORRECTION_RESOLUTION: f32 = 0.1;

/// Multipliers (normalised units) at least this far on the right side of zero cannot have
/// their sign decided by rounding: the plain f32 gradient is good to about 1e-4 at the default
/// priorities, so the compensated re-check is skipped.
const CLEAR_MULTIPLIER: f32 = 1.0e-3;

/// Rank threshold of the orthogonalisation, relative to the largest wrench-row norm: about 17
/// f32 ulps, just above the rounding of a reorthogonalised Gram-Schmidt residual, so only rows
/// dependent to rounding level are treated as dependent. Dropping a row that is merely weak is
/// not harmless: with `gamma` = 1e-4 a direction of relative norm 8e-6 still moved a random
/// hexacopter's optimum by 7.5e-5 of its objective (at 1e-5 it was dropped, in f64 as well).
const RANK_TOLERANCE: f32 = 2.0e-6;

/// Minimiser of the objective over the free rotors with the others held where they are.
/// Entries of rotors not free are returned unchanged.
fn subproblem<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    t: &[T; WRENCH],
    x: &[T; N],
    state: &[BoundState; N],
) -> [T; N] {
    let m = data.rows.min(WRENCH);
    let mut out = *x;
    // What the free rotors must make: the weighted demand minus the held rotors' share.
    let mut r = *t;
    let mut free = 0usize;
    for ((column, &xi), s) in data.columns.iter().zip(x.iter()).zip(state.iter()) {
        if *s == BoundState::Free {
            free += 1;
        } else {
            for (rk, c) in r.iter_mut().zip(column.iter()) {
                *rk -= *c * xi;
            }
        }
    }
    if free == 0 {
        return out;
    }
    if free >= m && wrench_space(data, &r, state, &mut out) {
        return out;
    }
    if free < m && rotor_space(data, &r, state, &mut out) {
        return out;
    }
    orthogonal(data, &r, state, &mut out);
    out
}

/// Rotor-space form, fewer free rotors than controlled axes:
/// `(C_F^T C_F + gamma I) x_F = C_F^T r + gamma x_pref`. Returns `false` (leaving `out` alone)
/// when a pivot is too small for f32 to resolve (free rotors whose wrenches are nearly
/// parallel).
fn rotor_space<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    r: &[T; WRENCH],
    state: &[BoundState; N],
    out: &mut [T; N],
) -> bool {
    let gamma = data.gamma;
    let mut a = [[T::ZERO; MAX_SYSTEM]; MAX_SYSTEM];
    let mut b = [T::ZERO; MAX_SYSTEM];
    // Row p of the system belongs to the p-th free rotor; its entries are gathered from the
    // precomputed Gram matrix, lower triangle only.
    let mut k = 0usize;
    for (i, (((st, column), gram_row), &xp)) in state
        .iter()
        .zip(data.columns.iter())
        .zip(data.gram.iter())
        .zip(data.x_pref.iter())
        .enumerate()
    {
        if *st != BoundState::Free {
            continue;
        }
        let (Some(row), Some(bk)) = (a.get_mut(k), b.get_mut(k)) else {
            return false;
        };
        let mut rhs = gamma * xp;
        for (c, rr) in column.iter().zip(r.iter()) {
            rhs += *c * *rr;
        }
        *bk = rhs;
        let mut q = 0usize;
        for (j, (sj, &g)) in state.iter().zip(gram_row.iter()).enumerate().take(i + 1) {
            if *sj != BoundState::Free {
                continue;
            }
            if let Some(slot) = row.get_mut(q) {
                *slot = if j == i { g + gamma } else { g };
            }
            q += 1;
        }
        k += 1;
    }
    if factor_in_place(&mut a, k, T::HALF * gamma) < T::from_f32(PIVOT_RESOLUTION) {
        return false;
    }
    solve_factored(&a, &mut b, k);
    let mut p = 0usize;
    for (o, st) in out.iter_mut().zip(state.iter()) {
        if *st == BoundState::Free {
            *o = b.get(p).copied().unwrap_or(*o);
            p += 1;
        }
    }
    true
}

/// Wrench-space form, `m` unknowns: `(C_F C_F^T + gamma I) y = r - C_F x_pref`,
/// `x_F = x_pref + C_F^T y`, then one correction step. Returns `false` (leaving `out` alone)
/// when a pivot is too small for f32 to resolve, i.e. the free rotors can (almost) not make
/// some combination of the wrench axes.
fn wrench_space<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    r: &[T; WRENCH],
    state: &[BoundState; N],
    out: &mut [T; N],
) -> bool {
    let m = data.rows.min(WRENCH);
    let gamma = data.gamma;
    let mut a = [[T::ZERO; MAX_SYSTEM]; MAX_SYSTEM];
    let mut b = *r;
    for (i, d) in a.iter_mut().enumerate().take(m) {
        if let Some(slot) = d.get_mut(i) {
            *slot = gamma;
        }
    }
    for ((column, s), &xp) in data
        .columns
        .iter()
        .zip(state.iter())
        .zip(data.x_pref.iter())
    {
        if *s != BoundState::Free {
            continue;
        }
        for (p, (row, bp)) in a.iter_mut().zip(b.iter_mut()).enumerate().take(m) {
            let cp = column.get(p).copied().unwrap_or(T::ZERO);
            *bp -= cp * xp;
            for (q, slot) in row.iter_mut().enumerate().take(p + 1) {
                *slot += cp * column.get(q).copied().unwrap_or(T::ZERO);
            }
        }
    }
    let resolution = factor_in_place(&mut a, m, T::HALF * gamma);
    if resolution < T::from_f32(PIVOT_RESOLUTION) {
        return false;
    }
    solve_factored(&a, &mut b, m);
    let y = b;
    for (((o, column), st), &xp) in out
        .iter_mut()
        .zip(data.columns.iter())
        .zip(state.iter())
        .zip(data.x_pref.iter())
    {
        if *st == BoundState::Free {
            let mut v = xp;
            for (c, y) in column.iter().zip(y.iter()) {
                v += *c * *y;
            }
            *o = v;
        }
    }
    if resolution >= T::from_f32(CORRECTION_RESOLUTION) {
        return true;
    }
    // Correction. Where a pivot is small, `y` is large and forming `x_pref + C_F^T y` cancels.
    // The exact solution has weighted residual `C_F x - r = -gamma y`, so
    // `delta = C_F x - r + gamma y`, computed from the O(1) `x`, measures that error
    // accurately; removing `C_F^T M^-1 delta` leaves only error the free rotors cannot turn
    // into wrench.
    let mut delta = [T::ZERO; MAX_SYSTEM];
    for (k, d) in delta.iter_mut().enumerate().take(m) {
        *d = gamma * y.get(k).copied().unwrap_or(T::ZERO) - r.get(k).copied().unwrap_or(T::ZERO);
    }
    for ((column, &xi), st) in data.columns.iter().zip(out.iter()).zip(state.iter()) {
        if *st == BoundState::Free {
            for (d, c) in delta.iter_mut().zip(column.iter()) {
                *d += *c * xi;
            }
        }
    }
    solve_factored(&a, &mut delta, m);
    for ((o, column), st) in out.iter_mut().zip(data.columns.iter()).zip(state.iter()) {
        if *st == BoundState::Free {
            let mut v = *o;
            for (c, d) in column.iter().zip(delta.iter()) {
                v -= *c * *d;
            }
            *o = v;
        }
    }
    true
}

/// Rotor-space form through an orthonormal basis of what the free rotors can make: pivoted
/// Gram-Schmidt on the wrench rows of `C_F` (restricted to the free rotors) finds the rank and a
/// basis `Q` with `C_F = P R^T Q^T`; then `x_F = x_pref + Q w` with
/// `(R R^T + gamma I) w = R P^T (r - C_F x_pref)`, a small system whose conditioning is that of
/// the independent rows only. Rows dependent to rounding level contribute through `R` (their
/// demand still counts) but add no direction.
fn orthogonal<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    r: &[T; WRENCH],
    state: &[BoundState; N],
    out: &mut [T; N],
) {
    let m = data.rows.min(WRENCH);
    let gamma = data.gamma;
    // Wrench rows over the free rotors, and the demand left after the preference.
    let mut rows = [[T::ZERO; N]; WRENCH];
    let mut s = *r;
    let mut k = 0usize;
    for ((column, st), &xp) in data
        .columns
        .iter()
        .zip(state.iter())
        .zip(data.x_pref.iter())
    {
        if *st != BoundState::Free {
            continue;
        }
        for (p, (row, sp)) in rows.iter_mut().zip(s.iter_mut()).enumerate().take(m) {
            let c = column.get(p).copied().unwrap_or(T::ZERO);
            if let Some(slot) = row.get_mut(k) {
                *slot = c;
            }
            *sp -= c * xp;
        }
        k += 1;
    }
    let mut order = [0usize, 1, 2, 3, 4, 5];
    let mut q = [[T::ZERO; N]; WRENCH];
    let mut rr = [[T::ZERO; WRENCH]; WRENCH];
    let mut rank = 0usize;
    let mut largest = T::ZERO;
    for j in 0..m.min(k) {
        // Pivot: the remaining row with the largest residual norm.
        let mut best = j;
        let mut best_norm2 = -T::ONE;
        for (c, &p) in order.iter().enumerate().take(m).skip(j) {
            let n2 = rows.get(p).map_or(T::ZERO, |row| dot_prefix(row, row, k));
            if n2 > best_norm2 {
                best_norm2 = n2;
                best = c;
            }
        }
        swap(&mut order, j, best);
        // R's columns follow the pivot order, including the entries of earlier rows.
        for row in rr.iter_mut().take(j) {
            swap(row, j, best);
        }
        // Orthogonalise the pivot row once more against the basis so far ("twice is enough"):
        // what is left of a nearly dependent row is small, and the rounding of the large
        // components removed from it would otherwise tilt q_j towards the strong directions
        // by eps * largest / norm, which the weights amplify (a perturbed hexacopter missed
        // the optimum by 5e-4 relative without this).
        let pj = order.get(j).copied().unwrap_or(0);
        if j > 0
            && let Some(row) = rows.get_mut(pj)
        {
            for (l, ql) in q.iter().enumerate().take(j) {
                let d = remove_component(row, ql, k);
                if let Some(slot) = rr.get_mut(l).and_then(|r| r.get_mut(j)) {
                    *slot += d;
                }
            }
            best_norm2 = dot_prefix(row, row, k);
        }
        let norm = best_norm2.max(T::ZERO).sqrt();
        if j == 0 {
            largest = norm;
        }
        if norm.is_nan() || norm <= T::from_f32(RANK_TOLERANCE) * largest || norm <= T::ZERO {
            break;
        }
        let mut qj = [T::ZERO; N];
        let inv = T::ONE / norm;
        if let Some(row) = rows.get(pj) {
            for (qv, v) in qj.iter_mut().zip(row.iter()).take(k) {
                *qv = *v * inv;
            }
        }
        if let Some(slot) = rr.get_mut(j).and_then(|row| row.get_mut(j)) {
            *slot = norm;
        }
        for c in (j + 1)..m {
            let pc = order.get(c).copied().unwrap_or(0);
            if let Some(row) = rows.get_mut(pc) {
                let dot = remove_component(row, &qj, k);
                if let Some(slot) = rr.get_mut(j).and_then(|row| row.get_mut(c)) {
                    *slot = dot;
                }
            }
        }
        if let Some(slot) = q.get_mut(j) {
            *slot = qj;
        }
        rank = j + 1;
    }
    // (R R^T + gamma I) w = R s~, with s~ the demand in pivot order.
    let mut a = [[T::ZERO; MAX_SYSTEM]; MAX_SYSTEM];
    let mut w = [T::ZERO; MAX_SYSTEM];
    let zero_row = [T::ZERO; WRENCH];
    for j in 0..rank {
        let rj = rr.get(j).unwrap_or(&zero_row);
        let mut rhs = T::ZERO;
        for (c, &p) in order.iter().enumerate().take(m).skip(j) {
            rhs += rj.get(c).copied().unwrap_or(T::ZERO) * s.get(p).copied().unwrap_or(T::ZERO);
        }
        if let Some(slot) = w.get_mut(j) {
            *slot = rhs;
        }
        for l in 0..=j {
            let rl = rr.get(l).unwrap_or(&zero_row);
            let mut dot = if l == j { gamma } else { T::ZERO };
            for (c, (x1, x2)) in rj.iter().zip(rl.iter()).enumerate().take(m) {
                if c >= j {
                    dot += *x1 * *x2;
                }
            }
            if let Some(slot) = a.get_mut(j).and_then(|row| row.get_mut(l)) {
                *slot = dot;
            }
        }
    }
    let _ = factor_in_place(&mut a, rank, T::HALF * gamma);
    solve_factored(&a, &mut w, rank);
    let mut f = 0usize;
    for ((o, st), &xp) in out.iter_mut().zip(state.iter()).zip(data.x_pref.iter()) {
        if *st != BoundState::Free {
            continue;
        }
        let mut v = xp;
        for (qj, wj) in q.iter().zip(w.iter()).take(rank) {
            v += qj.get(f).copied().unwrap_or(T::ZERO) * *wj;
        }
        *o = v;
        f += 1;
    }
}

/// Dot product of the first `k` entries of `a` and `b`.
#[inline(always)]
fn dot_prefix<const L: usize, T: Real>(a: &[T; L], b: &[T; L], k: usize) -> T {
    let mut sum = T::ZERO;
    for (x, y) in a.iter().zip(b.iter()).take(k) {
        sum += *x * *y;
    }
    sum
}

/// Removes from the first `k` entries of `row` its component along the unit vector `q`, and
/// returns that component.
#[inline(always)]
fn remove_component<const L: usize, T: Real>(row: &mut [T; L], q: &[T; L], k: usize) -> T {
    let d = dot_prefix(q, row, k);
    for (a, b) in row.iter_mut().zip(q.iter()).take(k) {
        *a -= d * *b;
    }
    d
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
    for (w, &ui) in rotor_speed.iter_mut().zip(u.iter()) {
        *w = ui.sqrt();
    }
    let mut achieved = [T::ZERO; WRENCH];
    for (column, &ui) in data.rotor_wrench.iter().zip(u.iter()) {
        for (a, b) in achieved.iter_mut().zip(column.iter()) {
            *a += *b * ui;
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
        // Warm start claims both rotors at their lower bound; the demand needs them free.
        let mut warm = ActiveSet {
            state: [BoundState::Lower, BoundState::Lower],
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
}
