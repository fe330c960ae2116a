//! Dense `L D L^T` solves of the small symmetric positive definite systems the allocator forms
//! (at most [`MAX_SYSTEM`] unknowns). No square roots, so no `libm` on the hot path.

use crate::real::Real;

/// Largest system the allocator ever factors: the wrench-space form has one unknown per
/// controlled wrench axis (at most 6), and the rotor-space form is used only below that.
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
    let k = k.min(MAX_SYSTEM);
    let mut smallest = T::ONE;
    // Factor: after this, a[j][j] holds d_j and a[i][j] (i > j) holds l_ij.
    for j in 0..k {
        let (upper, lower) = a.split_at_mut(j);
        let Some(row_j) = lower.first_mut() else {
            return smallest;
        };
        let mut d = row_j.get(j).copied().unwrap_or(T::ZERO);
        for (p, row_p) in upper.iter().enumerate() {
            let l_jp = row_j.get(p).copied().unwrap_or(T::ZERO);
            let d_p = row_p.get(p).copied().unwrap_or(T::ZERO);
            d -= l_jp * l_jp * d_p;
        }
        let diagonal = row_j.get(j).copied().unwrap_or(T::ZERO);
        if diagonal > T::ZERO {
            smallest = smallest.min(d / diagonal);
        }
        if d.is_nan() || d < min_pivot {
            d = min_pivot;
            smallest = T::ZERO;
        }
        if let Some(slot) = row_j.get_mut(j) {
            *slot = d;
        }
        // Column j below the diagonal.
        let (head, tail) = lower.split_at_mut(1);
        let Some(row_j) = head.first() else {
            return smallest;
        };
        for row_i in tail.iter_mut().take(k.saturating_sub(j + 1)) {
            let mut s = row_i.get(j).copied().unwrap_or(T::ZERO);
            for (p, row_p) in upper.iter().enumerate() {
                let l_ip = row_i.get(p).copied().unwrap_or(T::ZERO);
                let l_jp = row_j.get(p).copied().unwrap_or(T::ZERO);
                let d_p = row_p.get(p).copied().unwrap_or(T::ZERO);
                s -= l_ip * l_jp * d_p;
            }
            if let Some(slot) = row_i.get_mut(j) {
                *slot = s / d;
            }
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
    let k = k.min(MAX_SYSTEM);
    // Forward: L z = b.
    for i in 0..k {
        let row = a.get(i).copied().unwrap_or([T::ZERO; MAX_SYSTEM]);
        let mut s = b.get(i).copied().unwrap_or(T::ZERO);
        for (p, l) in row.iter().enumerate().take(i) {
            s -= *l * b.get(p).copied().unwrap_or(T::ZERO);
        }
        if let Some(slot) = b.get_mut(i) {
            *slot = s;
        }
    }
    // Diagonal: y = D^-1 z.
    for (i, bi) in b.iter_mut().enumerate().take(k) {
        let d = a.get(i).and_then(|r| r.get(i)).copied().unwrap_or(T::ONE);
        *bi /= d;
    }
    // Backward: L^T x = y.
    for i in (0..k).rev() {
        let mut s = b.get(i).copied().unwrap_or(T::ZERO);
        for (p, row_p) in a.iter().enumerate().take(k).skip(i + 1) {
            s -= row_p.get(i).copied().unwrap_or(T::ZERO) * b.get(p).copied().unwrap_or(T::ZERO);
        }
        if let Some(slot) = b.get_mut(i) {
            *slot = s;
        }
    }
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
