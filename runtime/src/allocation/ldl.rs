//! Dense `L D L^T` solves of the small symmetric positive definite systems the allocator forms
//! (at most [`MAX_SYSTEM`] unknowns). No square roots, so no `libm` on the hot path.

use crate::real::Real;
use crate::unroll::by_small_size;

/// Largest system the allocator ever factors: the rotor-space form has one unknown per free
/// rotor and is used only while they are no more than the controlled wrench axes (at most 6),
/// the orthonormal-basis form one per independent axis, and the held-set form one per held
/// rotor, which it declines beyond this many.
pub const MAX_SYSTEM: usize = 6;

/// Overwrites the leading `k x k` block of `a` (lower triangle read) with `L` below the diagonal
/// and `D` on it.
///
/// Every pivot is kept at least `min_pivot`: the matrices here are `G + gamma I` with `G`
/// positive semidefinite, so in exact arithmetic every pivot is at least `gamma`, and rounding
/// below that can only come from cancellation.
///
/// Returns the smallest ratio of a pivot to its original diagonal entry (1 for an empty block):
/// pivots are computed with an absolute error of a few ulp of the diagonal, so this ratio says
/// how many digits of the smallest pivot are known.
pub fn factor_in_place<T: Real>(
    a: &mut [[T; MAX_SYSTEM]; MAX_SYSTEM],
    k: usize,
    min_pivot: T,
) -> T {
    // One straight-line copy per size up to 3 in the default build.
    by_small_size!(k => factor_sized(a, k, min_pivot))
}

#[inline(always)]
fn factor_sized<T: Real>(a: &mut [[T; MAX_SYSTEM]; MAX_SYSTEM], k: usize, min_pivot: T) -> T {
    let k = k.min(MAX_SYSTEM);
    let mut smallest = T::ONE;
    // Row by row (the system is at most 6 x 6): after row i, a[i][p] holds l_ip (p < i) and
    // a[i][i] holds d_i. w[p] = l_ip d_p is kept for the pivot.
    for i in 0..k {
        let mut row = a.get(i).copied().unwrap_or([T::ZERO; MAX_SYSTEM]);
        let mut w = [T::ZERO; MAX_SYSTEM];
        for p in 0..i {
            let (Some(row_p), Some(&d_p)) = (a.get(p), a.get(p).and_then(|r| r.get(p))) else {
                break;
            };
            // s = a_ip - sum_{q < p} w_q l_pq, with w_q = l_iq d_q already final.
            let mut s = entry(&row, p);
            for (wq, l) in w.iter().zip(row_p.iter()).take(p) {
                s -= *wq * *l;
            }
            if let Some(slot) = w.get_mut(p) {
                *slot = s;
            }
            if let Some(slot) = row.get_mut(p) {
                *slot = s / d_p;
            }
        }
        let diagonal = entry(&row, i);
        let mut d = diagonal;
        for (wp, l) in w.iter().zip(row.iter()).take(i) {
            d -= *wp * *l;
        }
        if diagonal > T::ZERO {
            // A NaN ratio (a NaN pivot) is overridden just below.
            smallest = smallest.min_number(d / diagonal);
        }
        if d.is_nan() || d < min_pivot {
            d = min_pivot;
            smallest = T::ZERO;
        }
        if let Some(slot) = row.get_mut(i) {
            *slot = d;
        }
        if let Some(slot) = a.get_mut(i) {
            *slot = row;
        }
    }
    smallest
}

/// Solves `L D L^T x = b` with factors from [`factor_in_place`]; `b` is overwritten with `x`.
pub fn solve_factored<T: Real>(
    a: &[[T; MAX_SYSTEM]; MAX_SYSTEM],
    b: &mut [T; MAX_SYSTEM],
    k: usize,
) {
    // Per size, as in `factor_in_place`.
    by_small_size!(k => solve_sized(a, b, k));
}

#[inline(always)]
fn solve_sized<T: Real>(a: &[[T; MAX_SYSTEM]; MAX_SYSTEM], b: &mut [T; MAX_SYSTEM], k: usize) {
    let k = k.min(MAX_SYSTEM);
    // Forward, L z = b.
    for (i, row) in a.iter().enumerate().take(k) {
        let mut s = entry(b, i);
        for (l, bp) in row.iter().zip(b.iter()).take(i) {
            s -= *l * *bp;
        }
        if let Some(slot) = b.get_mut(i) {
            *slot = s;
        }
    }
    // y = D^-1 z.
    for (i, (bi, row)) in b.iter_mut().zip(a.iter()).enumerate().take(k) {
        *bi /= entry(row, i);
    }
    // Backward, L^T x = y: once x_i is known it leaves every earlier unknown.
    for i in (0..k).rev() {
        let row = a.get(i).copied().unwrap_or([T::ZERO; MAX_SYSTEM]);
        let xi = entry(b, i);
        for (bp, l) in b.iter_mut().zip(row.iter()).take(i) {
            *bp -= *l * xi;
        }
    }
}

/// `row[i]`, 0 out of range (never, for the indices here).
#[inline(always)]
fn entry<T: Real>(row: &[T; MAX_SYSTEM], i: usize) -> T {
    row.get(i).copied().unwrap_or(T::ZERO)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    fn solve_in_place(
        a: &mut [[f32; MAX_SYSTEM]; MAX_SYSTEM],
        b: &mut [f32; MAX_SYSTEM],
        k: usize,
        min_pivot: f32,
    ) {
        let _ = factor_in_place(a, k, min_pivot);
        solve_factored(a, b, k);
    }

    #[test]
    fn solves_a_known_system() {
        // a = [[4, 2, 0], [2, 5, 1], [0, 1, 3]], x = [1, -1, 2] => b = a x = [2, -1, 5].
        let mut a = [[0.0; MAX_SYSTEM]; MAX_SYSTEM];
        let rows = [[4.0, 2.0, 0.0], [2.0, 5.0, 1.0], [0.0, 1.0, 3.0]];
        for (i, r) in rows.iter().enumerate() {
            a[i][..3].copy_from_slice(r);
        }
        let mut b = [2.0, -1.0, 5.0, 0.0, 0.0, 0.0];
        solve_in_place(&mut a, &mut b, 3, 1e-12);
        for (got, want) in b.iter().zip([1.0, -1.0, 2.0]) {
            assert!((got - want).abs() < 1e-6, "{b:?}");
        }
    }

    #[test]
    fn diagonal_scaling_does_not_hurt_accuracy() {
        // Rows weighted 1e3 : 1 (the allocator's priority spread) on a well-conditioned core.
        let w = [1.0e3f32, 1.0e2, 1.0];
        let core = [[2.0f32, 0.5, 0.2], [0.5, 1.5, 0.3], [0.2, 0.3, 1.0]];
        let x = [0.3f32, -0.7, 1.1];
        let mut a = [[0.0; MAX_SYSTEM]; MAX_SYSTEM];
        let mut b = [0.0; MAX_SYSTEM];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] = w[i] * core[i][j] * w[j];
                b[i] += a[i][j] * x[j];
            }
        }
        solve_in_place(&mut a, &mut b, 3, 1e-20);
        for i in 0..3 {
            assert!(
                (b[i] - x[i]).abs() < 1e-5 * x[i].abs(),
                "{i}: {} vs {}",
                b[i],
                x[i]
            );
        }
    }
}
