//! The subproblem of one active-set iteration: minimise the objective over the free rotors
//! with the others held, in held-set form while few rotors are held (one unknown per held
//! rotor, from the precomputed inverse Hessian), in rotor space while at most [`MAX_SYSTEM`]
//! rotors are free, and otherwise (or when f32 cannot factor either) through an orthonormal
//! basis of what the free rotors can make.

use super::super::ldl::{MAX_SYSTEM, factor_in_place, solve_factored};
use super::super::{AllocatorData, BoundState, WRENCH};
use super::kernels::{get, set, swap};
use crate::real::Real;
use crate::unroll::{count, opaque};

/// Smallest pivot-to-diagonal ratio for which the held-set factorisation is trusted: pivots
/// carry an absolute error of a few ulp of their diagonal (about 3e-7 relative in f32), so above
/// this ratio every pivot is known to about 0.03 %.
const PIVOT_RESOLUTION: f32 = 1.0e-3;

/// Largest rounding (normalised units, where the box is about `[0, 1]`) a held-set result may
/// carry before a claim of optimality made on it is re-solved in another form. Estimated as the
/// largest sum of the terms' magnitudes behind a free rotor (`P` has entries of order
/// `1 / gamma`, so `x* + P_{:A} lambda` can be many times its result) times `lambda`'s relative
/// error, about `eps` over the smallest pivot ratio. Rounding that small is harmless to each
/// step but not to the final multiplier test when the free rotors nearly lose a direction: there
/// the objective's curvature is only `gamma`, so a multiplier of 2e-5 is worth 5e-3 of the
/// objective, and an error of 1e-5 in the free rotors (times `|C|^2`) flips its sign. Found on
/// a random coaxial ten-rotor frame (singular values of the free rotors 7.9 to 6.7e-4, pivot
/// ratio 4.1e-3, terms 19 times the result, estimate 5.6e-4): a held rotor's multiplier was
/// +2.2e-5 at the exact subproblem minimiser and -2.2e-5 at f32's, and the solver stopped 5e-3
/// relative above the optimum; re-solved through the orthonormal basis it is within 1e-6.
const HELD_RESOLUTION: f32 = 1.0e-4;

/// The same for the rotor-space system `C_F^T C_F + gamma I`, lower: its small pivots belong
/// to directions the free rotors (nearly) cannot turn into wrench, such as a coaxial pair's
/// difference, where the objective is only the `gamma` term. The factorisation is backward
/// stable, so its error lies along those directions and changes the objective by about
/// `gamma |dx|^2` (some 1e-8 absolute at this ratio): below the certification's tolerance.
/// Measured: at 1e-5 instead of 1e-3 the certification, its 1.6-million-demand sweep and
/// 200 random airframes pass with no miss, and the orthogonalisation, about 2,500 x86
/// instructions a call, is no longer reached on hexa_x's or coax_hexa12's sweeps.
const ROTOR_SPACE_RESOLUTION: f32 = 1.0e-5;

/// Floor of the held-set form's pivots: anything below it (a zero table included) fails the
/// pivot check. `P`'s entries are at least `1 / (|C|^2 + gamma)`, far above it.
const HELD_MIN_PIVOT: f32 = 1.0e-30;

/// Rank threshold of the orthogonalisation, relative to the largest wrench-row norm: about 17
/// f32 ulps, just above the rounding of a reorthogonalised Gram-Schmidt residual, so only rows
/// dependent to rounding level are treated as dependent. Dropping a row that is merely weak is
/// not harmless: with `gamma` = 1e-4 a direction of relative norm 8e-6 still moved a random
/// hexacopter's optimum by 7.5e-5 of its objective (at 1e-5 it was dropped, in f64 as well).
const RANK_TOLERANCE: f32 = 2.0e-6;

/// Minimiser of the objective over the free rotors with the others held where they are, and
/// whether it came from the held-set form with more rounding than [`HELD_RESOLUTION`] (the
/// caller re-solves before trusting a claim of optimality on it), written into `out` for the
/// free rotors (the other entries are left as they are). `exact` skips the held-set form.
pub(super) fn subproblem<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    t: &[T; WRENCH],
    x: &[T; N],
    state: &[BoundState; N],
    x_unconstrained: &[T; N],
    exact: bool,
    out: &mut [T; N],
) -> bool {
    let m = data.rows.min(WRENCH);
    if !exact && let Some(rough) = held_space(data, x, state, x_unconstrained, m, out) {
        return rough;
    }
    // What the free rotors must make: the weighted demand minus the held rotors' share.
    let mut r = *t;
    let mut free = 0usize;
    for i in 0..count::<N>() {
        if state.get(i) == Some(&BoundState::Free) {
            free += 1;
        } else if let Some(column) = data.columns.get(i) {
            let xi = get(x, i);
            for (rk, c) in r.iter_mut().zip(column.iter()) {
                *rk -= *c * xi;
            }
        }
    }
    if free > 0 && !rotor_space(data, &r, state, out) {
        orthogonal(data, &r, state, out);
    }
    false
}

/// Held-set form, at most as many rotors held as the free ones have directions to spare
/// (`N - m`): from the unconstrained optimum `x*`, `x = x* + P_{:A} lambda` with
/// `P_AA lambda = x_A - x*_A` (`P` the inverse Hessian, `A` the held rotors), one unknown per
/// held rotor. `P_AA` is a principal block of a positive definite matrix; with more rotors held
/// than there are spare directions it is singular to within `gamma`, and so it is used only
/// below that, for at most [`MAX_SYSTEM`] held rotors, and only when f32 resolves every pivot
/// (else `None`, leaving `out` alone). `Some(rough)` says whether the result's estimated
/// rounding exceeds [`HELD_RESOLUTION`].
fn held_space<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    x: &[T; N],
    state: &[BoundState; N],
    x_unconstrained: &[T; N],
    m: usize,
    out: &mut [T; N],
) -> Option<bool> {
    let mut held = [0usize; MAX_SYSTEM];
    let mut h = 0usize;
    for i in 0..count::<N>() {
        if state.get(i) != Some(&BoundState::Free) {
            let slot = held.get_mut(h)?;
            *slot = i;
            h += 1;
        }
    }
    if h == 0 || h + m > N {
        return None;
    }
    let mut a = [[T::ZERO; MAX_SYSTEM]; MAX_SYSTEM];
    let mut lambda = [T::ZERO; MAX_SYSTEM];
    for (p, (row, lp)) in a.iter_mut().zip(lambda.iter_mut()).enumerate().take(h) {
        let i = held.get(p).copied().unwrap_or(0);
        let p_row = data.inverse_hessian.get(i)?;
        *lp = x.get(i).copied().unwrap_or(T::ZERO)
            - x_unconstrained.get(i).copied().unwrap_or(T::ZERO);
        for (slot, &j) in row.iter_mut().zip(held.iter()).take(p + 1) {
            *slot = p_row.get(j).copied().unwrap_or(T::ZERO);
        }
    }
    // A zero (or negative) pivot, as an all-zero table gives, counts as unresolved.
    let pivot_ratio = factor_in_place(&mut a, h, T::from_f32(HELD_MIN_PIVOT));
    if pivot_ratio < T::from_f32(PIVOT_RESOLUTION) {
        return None;
    }
    solve_factored(&a, &mut lambda, h);
    // The largest sum of the terms' magnitudes that makes a free rotor: times `lambda`'s
    // relative error (about `eps / pivot_ratio`), what the result may be off by.
    let mut spread = T::ZERO;
    for i in 0..count::<N>() {
        if state.get(i) != Some(&BoundState::Free) {
            continue;
        }
        if let Some(p_row) = data.inverse_hessian.get(i) {
            let mut v = get(x_unconstrained, i);
            let mut magnitude = T::ZERO;
            for (&j, l) in held.iter().zip(lambda.iter()).take(h) {
                let term = p_row.get(j).copied().unwrap_or(T::ZERO) * *l;
                v += term;
                magnitude += term.abs();
            }
            spread = spread.max(magnitude);
            set(out, i, v);
        }
    }
    Some(spread * T::EPSILON > T::from_f32(HELD_RESOLUTION) * pivot_ratio)
}

/// Rotor-space form, at most [`MAX_SYSTEM`] free rotors:
/// `(C_F^T C_F + gamma I) x_F = C_F^T r + gamma x_pref`. Returns `false` (leaving `out` alone)
/// with more free rotors, or when a pivot is too small for f32 to resolve (free rotors whose
/// wrenches are nearly parallel).
///
/// With more free rotors than controlled axes `C_F^T C_F` is singular: `free - m` pivots come
/// from `gamma` alone, along directions that change no wrench, where the objective is the
/// `gamma` term and the factorisation's error costs `gamma |dx|^2`, as below; they are used
/// when f32 resolves them to [`ROTOR_SPACE_RESOLUTION`]. Solving these sets here rather than
/// through the orthonormal basis took the twelve-rotor `coax_hexa12`'s cold-start comparison
/// set from 12,761 / 23,952 to 9,580 / 19,919 x86 instructions (mean / max), with no
/// certification miss (docs/benchmarks.md).
// Out of line, like the orthogonal form below: one copy each, called from one place, and
// the held-set form (the common case) stays small around them.
#[inline(never)]
fn rotor_space<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    r: &[T; WRENCH],
    state: &[BoundState; N],
    out: &mut [T; N],
) -> bool {
    let gamma = data.gamma;
    // The free rotors, in order: row p of the system belongs to rotor free[p].
    let mut free = [0usize; MAX_SYSTEM];
    let mut k = 0usize;
    for i in 0..count::<N>() {
        if state.get(i) == Some(&BoundState::Free) {
            let Some(slot) = free.get_mut(k) else {
                return false;
            };
            *slot = i;
            k += 1;
        }
    }
    let mut a = [[T::ZERO; MAX_SYSTEM]; MAX_SYSTEM];
    let mut b = [T::ZERO; MAX_SYSTEM];
    // Entries gathered from the precomputed Gram matrix, lower triangle only.
    for (p, (row, bp)) in a.iter_mut().zip(b.iter_mut()).enumerate().take(k) {
        let i = free.get(p).copied().unwrap_or(0);
        let (Some(column), Some(gram_row)) = (data.columns.get(i), data.gram.get(i)) else {
            return false;
        };
        let mut rhs = gamma * data.x_pref.get(i).copied().unwrap_or(T::ZERO);
        for (c, rr) in column.iter().zip(r.iter()) {
            rhs += *c * *rr;
        }
        *bp = rhs;
        for (slot, &j) in row.iter_mut().zip(free.iter()).take(p + 1) {
            *slot = gram_row.get(j).copied().unwrap_or(T::ZERO);
        }
        if let Some(d) = row.get_mut(p) {
            *d += gamma;
        }
    }
    if factor_in_place(&mut a, k, T::HALF * gamma) < T::from_f32(ROTOR_SPACE_RESOLUTION) {
        return false;
    }
    solve_factored(&a, &mut b, k);
    for (&i, &bp) in free.iter().zip(b.iter()).take(k) {
        if let Some(o) = out.get_mut(i) {
            *o = bp;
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
#[inline(never)]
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
    for i in 0..count::<N>() {
        if state.get(i) != Some(&BoundState::Free) {
            continue;
        }
        let Some(column) = data.columns.get(i) else {
            continue;
        };
        let xp = get(&data.x_pref, i);
        for (p, (row, sp)) in rows.iter_mut().zip(s.iter_mut()).enumerate().take(m) {
            let c = column.get(p).copied().unwrap_or(T::ZERO);
            if let Some(slot) = row.get_mut(k) {
                *slot = c;
            }
            *sp -= c * xp;
        }
        k += 1;
    }
    let (m, k) = (opaque(m), opaque(k));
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
    for i in 0..count::<N>() {
        if state.get(i) != Some(&BoundState::Free) {
            continue;
        }
        let mut v = get(&data.x_pref, i);
        for (qj, wj) in q.iter().zip(w.iter()).take(rank) {
            v += qj.get(f).copied().unwrap_or(T::ZERO) * *wj;
        }
        set(out, i, v);
        f += 1;
    }
}

/// Dot product of the first `k` entries of `a` and `b`.
#[inline(always)]
fn dot_prefix<const L: usize, T: Real>(a: &[T; L], b: &[T; L], k: usize) -> T {
    let mut sum = T::ZERO;
    for i in 0..k {
        sum += get(a, i) * get(b, i);
    }
    sum
}

/// Removes from the first `k` entries of `row` its component along the unit vector `q`, and
/// returns that component.
#[inline(always)]
fn remove_component<const L: usize, T: Real>(row: &mut [T; L], q: &[T; L], k: usize) -> T {
    let d = dot_prefix(q, row, k);
    for i in 0..k {
        set(row, i, get(row, i) - d * get(q, i));
    }
    d
}
