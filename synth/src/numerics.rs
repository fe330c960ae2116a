//! Capped wrappers around nalgebra's iterative and scaling routines.
//!
//! nalgebra's convenience methods (`exp`, `symmetric_eigenvalues`, `pseudo_inverse`) have no
//! iteration cap and panic or loop on input they cannot handle: `exp` squares `log2(norm)` times
//! (2^64 times for an infinite norm), `symmetric_eigenvalues` iterates until convergence and
//! panics on an empty matrix. Every host routine calls these instead; each refuses non-finite
//! input, bounds its work and returns `None` rather than looping or panicking. The SVD's wrapper
//! is [`svd`] here too: nalgebra's `svd` iterates without a cap.

use nalgebra::{DMatrix, DVector};

/// Largest 1-norm [`expm`] accepts. Scaling and squaring then needs at most
/// `log2(1e6 / 4.25)`, about 18, squarings. rotorgen exponentiates `A dt` for one control period,
/// whose norm is far below 1 for any airframe within the spec's plausibility bounds.
pub const EXPM_MAX_ONE_NORM: f64 = 1e6;

/// Iteration cap of the symmetric eigenvalue iteration (it converges in a few sweeps per
/// eigenvalue; the cap only stops pathological input).
pub const EIGEN_MAX_ITERATIONS: usize = 10_000;

/// The matrix exponential `e^m`, or `None` when `m` is not finite, not square, its 1-norm exceeds
/// [`EXPM_MAX_ONE_NORM`], or the result is not finite.
pub fn expm(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if !m.is_square() || !m.iter().all(|x| x.is_finite()) || m.one_norm() > EXPM_MAX_ONE_NORM {
        return None;
    }
    if m.nrows() == 0 {
        return Some(m.clone());
    }
    let e = m.exp();
    e.iter().all(|x| x.is_finite()).then_some(e)
}

/// Eigenvalues of the symmetric matrix `m` (unsorted), or `None` when `m` is empty, not square,
/// not finite, or the iteration does not converge within [`EIGEN_MAX_ITERATIONS`].
pub fn symmetric_eigenvalues(m: &DMatrix<f64>) -> Option<DVector<f64>> {
    if m.nrows() == 0 || !m.is_square() || !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    nalgebra::linalg::SymmetricEigen::try_new(m.clone(), f64::EPSILON, EIGEN_MAX_ITERATIONS)
        .map(|e| e.eigenvalues)
}

/// The Moore-Penrose pseudo-inverse of `m`, singular values at or below `tolerance` times the
/// largest treated as zero; `None` when `m` is not finite or its SVD does not converge.
pub fn pseudo_inverse(m: &DMatrix<f64>, tolerance: f64) -> Option<DMatrix<f64>> {
    if m.nrows() == 0 || m.ncols() == 0 {
        return Some(DMatrix::zeros(m.ncols(), m.nrows()));
    }
    let svd = svd(m)?;
    let (u, v_t) = (svd.u.as_ref()?, svd.v_t.as_ref()?);
    let largest = svd.singular_values.max();
    let mut out = DMatrix::zeros(m.ncols(), m.nrows());
    for (i, &s) in svd.singular_values.iter().enumerate() {
        if s > tolerance * largest && s > 0.0 {
            out += v_t.row(i).transpose() * u.column(i).transpose() / s;
        }
    }
    out.iter().all(|x| x.is_finite()).then_some(out)
}

/// Iteration cap for every SVD in rotorgen: nalgebra's default is unbounded, and non-finite or
/// pathological input would otherwise loop forever.
pub const SVD_MAX_ITERATIONS: usize = 10_000;

/// Singular values of `m`, or `None` if `m` is not finite or the SVD does not converge.
pub fn singular_values(m: &DMatrix<f64>) -> Option<nalgebra::DVector<f64>> {
    if !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    m.clone()
        .try_svd(false, false, f64::EPSILON * 5.0, SVD_MAX_ITERATIONS)
        .map(|svd| svd.singular_values)
}

/// Full SVD of `m` with the iteration cap, or `None` if `m` is not finite or it does not converge.
pub fn svd(m: &DMatrix<f64>) -> Option<nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> {
    if !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    m.clone()
        .try_svd(true, true, f64::EPSILON * 5.0, SVD_MAX_ITERATIONS)
}

/// Eigenvalues of a square matrix, largest magnitude first; `None` when the matrix is not finite
/// or the Schur iteration does not converge (nalgebra's unbounded version can loop forever).
///
/// The matrix is balanced first (a diagonal similarity by powers of two that evens out row and
/// column norms, which leaves the eigenvalues exactly unchanged): closed loops mixing rotor
/// speeds in rad/s with positions in m otherwise stall the QR iteration.
pub fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<nalgebra::Complex<f64>>> {
    if !m.iter().all(|x| x.is_finite()) || !m.is_square() {
        return None;
    }
    let balanced = balance(m);
    let schur = nalgebra::linalg::Schur::try_new(balanced.clone(), f64::EPSILON, 10_000)
        .or_else(|| nalgebra::linalg::Schur::try_new(balanced, 1e-12, 100_000))?;
    let mut out: Vec<nalgebra::Complex<f64>> =
        schur.complex_eigenvalues().iter().copied().collect();
    out.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    Some(out)
}

/// Parlett-Reinsch balancing.
fn balance(m: &DMatrix<f64>) -> DMatrix<f64> {
    let mut a = m.clone();
    let n = a.nrows();
    for _ in 0..100 {
        let mut done = true;
        for i in 0..n {
            let c: f64 = (0..n).filter(|&j| j != i).map(|j| a[(j, i)].abs()).sum();
            let r: f64 = (0..n).filter(|&j| j != i).map(|j| a[(i, j)].abs()).sum();
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let mut f = 1.0;
            let (mut cc, mut rr) = (c, r);
            while cc < rr / 2.0 {
                f *= 2.0;
                cc *= 2.0;
                rr /= 2.0;
            }
            while cc > rr * 2.0 {
                f /= 2.0;
                cc /= 2.0;
                rr *= 2.0;
            }
            if (cc + rr) < 0.95 * (c + r) {
                done = false;
                for j in 0..n {
                    a[(i, j)] /= f;
                    a[(j, i)] *= f;
                }
            }
        }
        if done {
            break;
        }
    }
    a
}

/// Relative size below which a computed table entry is rounding noise and is flushed to exact
/// zero before it is emitted: `1e-9` of the largest magnitude in its group (the entries it is
/// combined with, e.g. one wrench component across the rotors). Far above the f64 rounding of a
/// well-conditioned computation (about `1e-16` times its condition) and far below the f32
/// resolution the vehicle computes at (`6e-8`), so flushing changes no flown result: an entry
/// that small contributes less than one f32 unit to any sum it enters.
pub const NOISE_FLOOR: f64 = 1e-9;

/// Sets every entry of `values` smaller than [`NOISE_FLOOR`] times the group's largest
/// magnitude to exact zero (non-finite entries are left for the caller's finiteness check).
pub fn flush_noise<'a>(values: impl IntoIterator<Item = &'a mut f64>) {
    let mut values: Vec<&mut f64> = values.into_iter().collect();
    let largest = values
        .iter()
        .map(|v| v.abs())
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    for v in values.iter_mut() {
        if v.abs() < NOISE_FLOOR * largest {
            **v = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_matches_the_scalar_exponential_and_refuses_huge_or_non_finite_input() {
        let m = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, -1.0]);
        let e = expm(&m).expect("finite");
        assert!((e[(0, 0)] - 0.5f64.exp()).abs() < 1e-14);
        assert!((e[(1, 1)] - (-1.0f64).exp()).abs() < 1e-14);
        let huge = DMatrix::from_row_slice(2, 2, &[1e300, 0.0, 0.0, 1.0]);
        assert!(expm(&huge).is_none());
        let nan = DMatrix::from_row_slice(2, 2, &[f64::NAN, 0.0, 0.0, 1.0]);
        assert!(expm(&nan).is_none());
    }

    #[test]
    fn symmetric_eigenvalues_refuse_empty_and_non_finite_matrices() {
        assert!(symmetric_eigenvalues(&DMatrix::zeros(0, 0)).is_none());
        let inf = DMatrix::from_row_slice(2, 2, &[f64::INFINITY, 0.0, 0.0, 1.0]);
        assert!(symmetric_eigenvalues(&inf).is_none());
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let mut e: Vec<f64> = symmetric_eigenvalues(&m)
            .expect("converges")
            .iter()
            .copied()
            .collect();
        e.sort_by(f64::total_cmp);
        assert!((e[0] - 1.0).abs() < 1e-12 && (e[1] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn pseudo_inverse_inverts_full_rank_and_drops_null_directions() {
        let m = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 2.0, 0.0]);
        let p = pseudo_inverse(&m, 1e-12).expect("converges");
        let id = &m * &p;
        assert!((id - DMatrix::identity(2, 2)).amax() < 1e-12);
        let scaled = DMatrix::from_row_slice(1, 2, &[1e300, 1e-300]);
        assert!(pseudo_inverse(&scaled, 1e-12).is_some());
        let nan = DMatrix::from_row_slice(1, 1, &[f64::NAN]);
        assert!(pseudo_inverse(&nan, 1e-12).is_none());
    }

    #[test]
    fn noise_below_the_floor_of_its_group_is_flushed_and_the_rest_kept() {
        let mut g = [104_972.73, 1.0012152e-11, -5.0397633e-12, 1e-3, f64::NAN];
        flush_noise(g.iter_mut());
        assert_eq!(g[..4], [104_972.73, 0.0, 0.0, 1e-3]);
        assert!(g[4].is_nan());
        let mut tiny = [1e-30, 2e-30];
        flush_noise(tiny.iter_mut());
        assert_eq!(tiny, [1e-30, 2e-30], "the floor is relative, not absolute");
    }
}
