//! The one module that talks to clarabel: reference solutions of the convex problems rotorgen poses.
//!
//! Interior-point solvers are sensitive to scaling, and rotorgen's raw problems are badly scaled
//! (`u = w^2` is ~1e5..1e6 while `B` is ~1e-5), so every problem is conditioned here before it
//! reaches the solver: fixed variables are substituted, the others scaled to their box, and
//! equality constraints reduced to an orthonormal, independent set (redundant rows such as a zero
//! `Fx` row of an upright frame would otherwise make the KKT system singular). The solver status
//! is always inspected; nothing here assumes success.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};
use nalgebra::{DMatrix, DVector};

/// Relative tolerance for deciding that equality constraints are consistent.
const CONSISTENCY_TOLERANCE: f64 = 1e-9;

/// A linear programme `minimise c^T x  s.t.  E x = e,  lo <= x <= hi`.
#[derive(Debug, Clone)]
pub struct LinearProgram {
    /// Objective `c` (n).
    pub objective: DVector<f64>,
    /// Equality matrix `E` (m x n); may be rank deficient.
    pub equality: DMatrix<f64>,
    /// Equality right-hand side `e` (m).
    pub equality_rhs: DVector<f64>,
    /// Lower bounds (n).
    pub lower: DVector<f64>,
    /// Upper bounds (n), each `>= lower`.
    pub upper: DVector<f64>,
}

/// What a solve established.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// An optimum `x` with objective value `objective`.
    Optimal {
        /// Minimiser.
        x: DVector<f64>,
        /// `c^T x`.
        objective: f64,
        /// The solver reported `AlmostSolved`: reduced accuracy, still usable.
        reduced_accuracy: bool,
    },
    /// No `x` satisfies the constraints.
    Infeasible,
}

/// The problem could not be solved either way.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvexError {
    /// The data are malformed (dimension mismatch, non-finite values, crossed bounds).
    #[error("malformed problem: {0}")]
    Malformed(String),
    /// clarabel stopped without an answer (iteration limit, numerical trouble, ...).
    #[error("clarabel stopped with status {0}")]
    Solver(String),
}

/// Orthonormal equality rows equivalent to `E x = e`, or `None` when the equalities contradict.
/// Rows are unit-normalised first, then an SVD keeps the independent directions.
fn independent_equalities(
    e_mat: &DMatrix<f64>,
    e_rhs: &DVector<f64>,
) -> Option<(DMatrix<f64>, DVector<f64>)> {
    let n = e_mat.ncols();
    let mut rows = Vec::new();
    let mut rhs = Vec::new();
    let rhs_scale = 1.0 + e_rhs.amax();
    for r in 0..e_mat.nrows() {
        let row = e_mat.row(r).into_owned();
        let norm = row.norm();
        if norm > 0.0 {
            rows.push(row / norm);
            rhs.push(e_rhs[r] / norm);
        } else if e_rhs[r].abs() > CONSISTENCY_TOLERANCE * rhs_scale {
            return None;
        }
    }
    if rows.is_empty() {
        return Some((DMatrix::zeros(0, n), DVector::zeros(0)));
    }
    let a = DMatrix::from_rows(&rows);
    let d = DVector::from_vec(rhs);
    // Inputs are checked finite by the caller, so a failed SVD cannot be blamed on the problem
    // being infeasible; report it as such only after a real consistency test below.
    let svd = crate::numerics::svd(&a)?;
    let (Some(u), Some(v_t)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
        return None;
    };
    let largest = svd.singular_values.max();
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&i| svd.singular_values[i] > largest * crate::effectiveness::RANK_TOLERANCE)
        .collect();
    let mut out_rows = Vec::with_capacity(keep.len());
    let mut out_rhs = Vec::with_capacity(keep.len());
    let mut projected = DVector::zeros(d.len());
    for &i in &keep {
        let ui = u.column(i);
        let coeff = ui.dot(&d);
        projected += ui * coeff;
        out_rows.push(v_t.row(i).into_owned());
        out_rhs.push(coeff / svd.singular_values[i]);
    }
    if (&d - projected).norm() > CONSISTENCY_TOLERANCE * (1.0 + d.norm()) {
        return None;
    }
    if out_rows.is_empty() {
        // Every singular value negligible (only for data at extreme scales).
        return Some((DMatrix::zeros(0, n), DVector::zeros(0)));
    }
    Some((DMatrix::from_rows(&out_rows), DVector::from_vec(out_rhs)))
}

/// Every number finite and every box non-empty; the solver is never handed anything else.
fn check_data(
    data: &[&[f64]],
    lower: &DVector<f64>,
    upper: &DVector<f64>,
) -> Result<(), ConvexError> {
    let finite = data
        .iter()
        .chain([lower.as_slice(), upper.as_slice()].iter())
        .all(|d| d.iter().all(|x| x.is_finite()));
    if !finite {
        return Err(ConvexError::Malformed("non-finite data".into()));
    }
    if let Some(i) = (0..lower.len()).find(|&i| lower[i] > upper[i]) {
        return Err(ConvexError::Malformed(format!(
            "bounds of variable {i} cross: {} > {}",
            lower[i], upper[i]
        )));
    }
    Ok(())
}

/// How [`solve_lp`] maps each free variable to the solver's: `u = offset + scale y`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scaling {
    /// `u = max(|lo|, |hi|) y`: the box becomes `[lo/s, hi/s]` within `[-1, 1]`.
    Magnitude,
    /// `u = lo + (hi - lo) y`: the box becomes `[0, 1]`. A box with a lower bound near 0 but
    /// not at it (a rotor idling at a few rad/s) leaves a sliver `[1e-5, 1]` under
    /// [`Scaling::Magnitude`], on which clarabel can stall; here it is the unit interval.
    Affine,
}

/// How far outside its scaled box (about unit size) a variable fixed by the equalities may lie
/// and still count as feasible: the rounding of the equality reduction, not a physical margin.
const POINT_TOLERANCE: f64 = 1e-9;

/// Iteration cap of the first attempt and of the retry.
const LP_MAX_ITERATIONS: [u32; 2] = [200, 1000];

/// Solves a linear programme, conditioning it first (see the module docs). When clarabel stops
/// without an answer (iteration limit, numerical trouble), the problem is solved once more with
/// the box mapped to `[0, 1]` and a larger iteration cap; only if that also fails is the
/// solver's status returned as an error.
pub fn solve_lp(lp: &LinearProgram) -> Result<Outcome, ConvexError> {
    let first = match solve_lp_with(lp, Scaling::Magnitude, LP_MAX_ITERATIONS[0]) {
        Err(ConvexError::Solver(status)) => status,
        other => return other,
    };
    let second = match solve_lp_with(lp, Scaling::Affine, LP_MAX_ITERATIONS[1]) {
        Err(ConvexError::Solver(status)) => status,
        other => return other,
    };
    let third = match solve_on_thin_set(lp) {
        Err(ConvexError::Solver(status)) => status,
        other => return other,
    };
    Err(ConvexError::Solver(format!(
        "{first}; {second} with the box scaled to [0, 1]; {third} with the variables pinned at their bounds"
    )))
}

/// How close to 0 the widest interior margin must be for the feasible set to count as thin
/// (only on the boundary of the box), in box-scaled units.
const THIN_MARGIN: f64 = 1e-7;

/// The last resort for an LP clarabel stalls on: its feasible set is empty or has no interior
/// (some variable can only sit at a bound, e.g. the rotor opposite a stopped one that must idle
/// exactly at `omega_min`). A phase-one LP, which always has an interior, finds the point with
/// the widest margin `t` to the box; `t < 0` means infeasible, `t ~ 0` marks the variables whose
/// margin is `t` as pinned. They are fixed at their nearer bound and the smaller LP solved.
fn solve_on_thin_set(lp: &LinearProgram) -> Result<Outcome, ConvexError> {
    let n = lp.objective.len();
    let m = lp.equality.nrows();
    let free: Vec<usize> = (0..n).filter(|&i| lp.upper[i] > lp.lower[i]).collect();
    let nf = free.len();
    if nf == 0 {
        return Err(ConvexError::Solver("no free variable".into()));
    }
    // Variables: y (nf, box [-1, 2]), t ([-1, 0.5]), s, r (nf each, [0, 3]), u = lo + (hi-lo) y,
    // with y - t - s = 0 and y + t + r = 1.
    let nv = 3 * nf + 1;
    let (ti, si, ri) = (nf, nf + 1, 2 * nf + 1);
    let mut eq = DMatrix::zeros(m + 2 * nf, nv);
    let mut rhs = DVector::zeros(m + 2 * nf);
    let mut base = lp.equality_rhs.clone();
    for i in 0..n {
        base -= lp.equality.column(i) * lp.lower[i];
    }
    for (k, &i) in free.iter().enumerate() {
        for row in 0..m {
            eq[(row, k)] = lp.equality[(row, i)] * (lp.upper[i] - lp.lower[i]);
        }
        eq[(m + k, k)] = 1.0;
        eq[(m + k, ti)] = -1.0;
        eq[(m + k, si + k)] = -1.0;
        eq[(m + nf + k, k)] = 1.0;
        eq[(m + nf + k, ti)] = 1.0;
        eq[(m + nf + k, ri + k)] = 1.0;
        rhs[m + nf + k] = 1.0;
    }
    rhs.rows_mut(0, m).copy_from(&base);
    let mut lower = DVector::zeros(nv);
    let mut upper = DVector::from_element(nv, 3.0);
    lower.rows_mut(0, nf).fill(-1.0);
    upper.rows_mut(0, nf).fill(2.0);
    lower[ti] = -1.0;
    upper[ti] = 0.5;
    let mut objective = DVector::zeros(nv);
    objective[ti] = -1.0;
    let phase_one = LinearProgram {
        objective,
        equality: eq,
        equality_rhs: rhs,
        lower,
        upper,
    };
    let (y, t) = match solve_lp_with(&phase_one, Scaling::Affine, LP_MAX_ITERATIONS[1])? {
        Outcome::Optimal { x, .. } => (x.rows(0, nf).into_owned(), x[ti]),
        Outcome::Infeasible => return Ok(Outcome::Infeasible),
    };
    if t < -THIN_MARGIN {
        return Ok(Outcome::Infeasible);
    }
    if t > THIN_MARGIN {
        return Err(ConvexError::Solver(format!(
            "the feasible set has an interior (margin {t:.1e}) yet the solver stalled"
        )));
    }
    let mut pinned = lp.clone();
    for (k, &i) in free.iter().enumerate() {
        if y[k] <= t + THIN_MARGIN {
            pinned.upper[i] = lp.lower[i];
        } else if 1.0 - y[k] <= t + THIN_MARGIN {
            pinned.lower[i] = lp.upper[i];
        }
    }
    solve_lp_with(&pinned, Scaling::Affine, LP_MAX_ITERATIONS[1])
}

fn solve_lp_with(
    lp: &LinearProgram,
    scaling: Scaling,
    max_iter: u32,
) -> Result<Outcome, ConvexError> {
    let n = lp.objective.len();
    let m = lp.equality.nrows();
    if lp.equality.ncols() != n
        || lp.equality_rhs.len() != m
        || lp.lower.len() != n
        || lp.upper.len() != n
    {
        return Err(ConvexError::Malformed("dimension mismatch".into()));
    }
    check_data(
        &[
            lp.objective.as_slice(),
            lp.equality.as_slice(),
            lp.equality_rhs.as_slice(),
        ],
        &lp.lower,
        &lp.upper,
    )?;

    // Substitute fixed variables, scale the free ones to their box.
    let free: Vec<usize> = (0..n).filter(|&i| lp.upper[i] > lp.lower[i]).collect();
    let mut x = lp.lower.clone();
    let mut rhs = lp.equality_rhs.clone();
    for i in (0..n).filter(|i| !free.contains(i)) {
        rhs -= lp.equality.column(i) * lp.lower[i];
    }
    let (scale, offset): (Vec<f64>, Vec<f64>) = free
        .iter()
        .map(|&i| match scaling {
            Scaling::Magnitude => (lp.lower[i].abs().max(lp.upper[i].abs()), 0.0),
            Scaling::Affine => (lp.upper[i] - lp.lower[i], lp.lower[i]),
        })
        .unzip();
    let nf = free.len();
    let mut e_free = DMatrix::zeros(m, nf);
    let mut c_free = DVector::zeros(nf);
    for (k, &i) in free.iter().enumerate() {
        e_free.set_column(k, &(lp.equality.column(i) * scale[k]));
        c_free[k] = lp.objective[i] * scale[k];
        rhs -= lp.equality.column(i) * offset[k];
    }
    let Some((eq, eq_rhs)) = independent_equalities(&e_free, &rhs) else {
        return Ok(Outcome::Infeasible);
    };
    if nf == 0 {
        let objective = lp.objective.dot(&x);
        return Ok(Outcome::Optimal {
            x,
            objective,
            reduced_accuracy: false,
        });
    }

    let r = eq.nrows();
    if r == nf {
        // The equalities fix every free variable (an airframe with as many rotors left as
        // wrench axes held): the feasible set is one point or empty, which an interior-point
        // method cannot approach from inside. `eq` has orthonormal rows, so it is inverted by
        // its transpose.
        let y = eq.transpose() * &eq_rhs;
        for (k, &i) in free.iter().enumerate() {
            let lo = (lp.lower[i] - offset[k]) / scale[k];
            let hi = (lp.upper[i] - offset[k]) / scale[k];
            if y[k] < lo - POINT_TOLERANCE || y[k] > hi + POINT_TOLERANCE {
                return Ok(Outcome::Infeasible);
            }
            x[i] = (offset[k] + y[k] * scale[k]).clamp(lp.lower[i], lp.upper[i]);
        }
        let objective = lp.objective.dot(&x);
        return Ok(Outcome::Optimal {
            x,
            objective,
            reduced_accuracy: false,
        });
    }
    let c_norm = c_free.amax();
    let q: Vec<f64> = if c_norm > 0.0 {
        c_free.iter().map(|c| c / c_norm).collect()
    } else {
        vec![0.0; nf]
    };
    let mut a = DMatrix::zeros(r + 2 * nf, nf);
    let mut b = vec![0.0; r + 2 * nf];
    a.view_mut((0, 0), (r, nf)).copy_from(&eq);
    b[..r].copy_from_slice(eq_rhs.as_slice());
    for (k, &i) in free.iter().enumerate() {
        a[(r + k, k)] = 1.0;
        b[r + k] = (lp.upper[i] - offset[k]) / scale[k];
        a[(r + nf + k, k)] = -1.0;
        b[r + nf + k] = -(lp.lower[i] - offset[k]) / scale[k];
    }
    let a_rows: Vec<Vec<f64>> = (0..a.nrows())
        .map(|i| a.row(i).iter().copied().collect())
        .collect();
    let a_csc = CscMatrix::from(a_rows.iter().map(|row| row.iter()));
    let p = CscMatrix::<f64>::zeros((nf, nf));
    let mut cones: Vec<SupportedConeT<f64>> = Vec::with_capacity(2);
    if r > 0 {
        cones.push(ZeroConeT(r));
    }
    cones.push(NonnegativeConeT(2 * nf));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(max_iter)
        .build()
        .map_err(|e| ConvexError::Malformed(format!("settings: {e}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a_csc, &b, &cones, settings)
        .map_err(|e| ConvexError::Malformed(format!("{e}")))?;
    solver.solve();
    let status = solver.solution.status;
    let reduced_accuracy = match status {
        SolverStatus::Solved => false,
        SolverStatus::AlmostSolved => true,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return Ok(Outcome::Infeasible);
        }
        other => return Err(ConvexError::Solver(format!("{other:?}"))),
    };
    for (k, &i) in free.iter().enumerate() {
        // The interior point may sit a hair outside the box; the box is the contract.
        x[i] = (offset[k] + solver.solution.x[k] * scale[k]).clamp(lp.lower[i], lp.upper[i]);
    }
    let objective = lp.objective.dot(&x);
    Ok(Outcome::Optimal {
        x,
        objective,
        reduced_accuracy,
    })
}

/// A box-constrained convex quadratic programme `minimise x^T H x - 2 f^T x  s.t. lo <= x <= hi`
/// (`H` symmetric positive semidefinite), the shape of every allocation problem.
#[derive(Debug, Clone)]
pub struct BoxQp {
    /// `H` (n x n), symmetric.
    pub hessian: DMatrix<f64>,
    /// `f` (n).
    pub linear: DVector<f64>,
    /// Lower bounds (n).
    pub lower: DVector<f64>,
    /// Upper bounds (n), each `>= lower`.
    pub upper: DVector<f64>,
}

/// Stopping tolerances for reference QP solves: tighter than clarabel's defaults (1e-8) because
/// these optima certify the embedded solver to 1e-4 relative.
const QP_TOLERANCE: f64 = 1e-11;

/// Solves a box QP. Variables with `lo = hi` are substituted; the caller is expected to have
/// scaled the others to about unit range (the allocation problems work in `u / u_max`).
pub fn solve_box_qp(qp: &BoxQp) -> Result<Outcome, ConvexError> {
    let n = qp.linear.len();
    if qp.hessian.nrows() != n
        || qp.hessian.ncols() != n
        || qp.lower.len() != n
        || qp.upper.len() != n
    {
        return Err(ConvexError::Malformed("dimension mismatch".into()));
    }
    check_data(
        &[qp.hessian.as_slice(), qp.linear.as_slice()],
        &qp.lower,
        &qp.upper,
    )?;
    let free: Vec<usize> = (0..n).filter(|&i| qp.upper[i] > qp.lower[i]).collect();
    let mut x = qp.lower.clone();
    let nf = free.len();
    if nf > 0 {
        // Gradient contribution of the fixed variables folds into the linear term.
        let mut f_free = DVector::zeros(nf);
        for (k, &i) in free.iter().enumerate() {
            let mut fi = qp.linear[i];
            for j in (0..n).filter(|j| !free.contains(j)) {
                fi -= qp.hessian[(i, j)] * qp.lower[j];
            }
            f_free[k] = fi;
        }
        let mut p_rows = vec![vec![0.0; nf]; nf];
        for (a, &i) in free.iter().enumerate() {
            for (b, &j) in free.iter().enumerate().skip(a) {
                p_rows[a][b] = qp.hessian[(i, j)] + qp.hessian[(j, i)];
            }
        }
        let p = CscMatrix::from(p_rows.iter().map(|r| r.iter()));
        let q: Vec<f64> = f_free.iter().map(|f| -2.0 * f).collect();
        let mut a_rows = vec![vec![0.0; nf]; 2 * nf];
        let mut b = vec![0.0; 2 * nf];
        for (k, &i) in free.iter().enumerate() {
            a_rows[k][k] = 1.0;
            b[k] = qp.upper[i];
            a_rows[nf + k][k] = -1.0;
            b[nf + k] = -qp.lower[i];
        }
        let a = CscMatrix::from(a_rows.iter().map(|r| r.iter()));
        let cones = [NonnegativeConeT(2 * nf)];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(200)
            .tol_gap_abs(QP_TOLERANCE)
            .tol_gap_rel(QP_TOLERANCE)
            .tol_feas(QP_TOLERANCE)
            .build()
            .map_err(|e| ConvexError::Malformed(format!("settings: {e}")))?;
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
            .map_err(|e| ConvexError::Malformed(format!("{e}")))?;
        solver.solve();
        let reduced_accuracy = match solver.solution.status {
            SolverStatus::Solved => false,
            SolverStatus::AlmostSolved => true,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return Ok(Outcome::Infeasible);
            }
            other => return Err(ConvexError::Solver(format!("{other:?}"))),
        };
        for (k, &i) in free.iter().enumerate() {
            x[i] = solver.solution.x[k].clamp(qp.lower[i], qp.upper[i]);
        }
        let objective = (x.transpose() * &qp.hessian * &x)[(0, 0)] - 2.0 * qp.linear.dot(&x);
        return Ok(Outcome::Optimal {
            x,
            objective,
            reduced_accuracy,
        });
    }
    let objective = (x.transpose() * &qp.hessian * &x)[(0, 0)] - 2.0 * qp.linear.dot(&x);
    Ok(Outcome::Optimal {
        x,
        objective,
        reduced_accuracy: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lp(c: &[f64], e: &[&[f64]], rhs: &[f64], lo: &[f64], hi: &[f64]) -> LinearProgram {
        let n = c.len();
        let rows: Vec<_> = e
            .iter()
            .map(|r| nalgebra::RowDVector::from_row_slice(r))
            .collect();
        LinearProgram {
            objective: DVector::from_row_slice(c),
            equality: if rows.is_empty() {
                DMatrix::zeros(0, n)
            } else {
                DMatrix::from_rows(&rows)
            },
            equality_rhs: DVector::from_row_slice(rhs),
            lower: DVector::from_row_slice(lo),
            upper: DVector::from_row_slice(hi),
        }
    }

    fn optimum(outcome: Outcome) -> (DVector<f64>, f64) {
        match outcome {
            Outcome::Optimal { x, objective, .. } => (x, objective),
            Outcome::Infeasible => panic!("expected an optimum"),
        }
    }

    #[test]
    fn box_only_lp_reaches_a_vertex() {
        let (x, f) =
            optimum(solve_lp(&lp(&[1.0, -2.0], &[], &[], &[0.0, 0.0], &[3.0, 4.0])).unwrap());
        assert!((f - -8.0).abs() < 1e-7, "{f}");
        assert!((x[1] - 4.0).abs() < 1e-7 && x[0].abs() < 1e-7);
    }

    #[test]
    fn redundant_and_zero_equalities_are_accepted() {
        // x0 + x1 = 1 stated twice (once scaled), plus a zero row with zero rhs.
        let problem = lp(
            &[-1.0, 0.0],
            &[&[1.0, 1.0], &[2.0, 2.0], &[0.0, 0.0]],
            &[1.0, 2.0, 0.0],
            &[0.0, 0.0],
            &[1.0, 1.0],
        );
        let (x, f) = optimum(solve_lp(&problem).unwrap());
        assert!((f + 1.0).abs() < 1e-7 && (x[0] - 1.0).abs() < 1e-7);
    }

    #[test]
    fn contradictory_equalities_are_infeasible() {
        let problem = lp(
            &[0.0, 0.0],
            &[&[1.0, 1.0], &[1.0, 1.0]],
            &[1.0, 2.0],
            &[0.0, 0.0],
            &[5.0, 5.0],
        );
        assert_eq!(solve_lp(&problem).unwrap(), Outcome::Infeasible);
    }

    #[test]
    fn box_that_excludes_the_equality_is_infeasible() {
        let problem = lp(
            &[1.0, 1.0],
            &[&[1.0, 1.0]],
            &[3.0],
            &[0.0, 0.0],
            &[1.0, 1.0],
        );
        assert_eq!(solve_lp(&problem).unwrap(), Outcome::Infeasible);
    }

    #[test]
    fn fixed_variables_are_substituted() {
        // x1 fixed at 2; x0 + x1 = 5 forces x0 = 3.
        let problem = lp(
            &[1.0, 0.0],
            &[&[1.0, 1.0]],
            &[5.0],
            &[0.0, 2.0],
            &[10.0, 2.0],
        );
        let (x, f) = optimum(solve_lp(&problem).unwrap());
        assert!((x[0] - 3.0).abs() < 1e-7 && (x[1] - 2.0).abs() == 0.0 && (f - 3.0).abs() < 1e-7);
    }

    #[test]
    fn badly_scaled_problem_is_solved_accurately() {
        // The shape of an authority LP: u ~ 1e6, coefficients ~ 1e-5.
        let problem = lp(
            &[-1e-5, 1e-5],
            &[&[1e-5, 1e-5]],
            &[10.0],
            &[1e4, 1e4],
            &[1e6, 1e6],
        );
        let (x, f) = optimum(solve_lp(&problem).unwrap());
        assert!((x[0] - 990_000.0).abs() < 1e-2, "{x}");
        assert!((f - -9.8).abs() < 1e-8, "{f}");
    }

    #[test]
    fn box_qp_matches_a_hand_solution() {
        // minimise (x0 - 2)^2 + (x1 + 1)^2 = x^T I x - 2 [2, -1] x + 5 on [0, 1]^2 -> (1, 0).
        let qp = BoxQp {
            hessian: DMatrix::identity(2, 2),
            linear: DVector::from_row_slice(&[2.0, -1.0]),
            lower: DVector::zeros(2),
            upper: DVector::from_element(2, 1.0),
        };
        let (x, f) = optimum(solve_box_qp(&qp).unwrap());
        assert!((x[0] - 1.0).abs() < 1e-9 && x[1].abs() < 1e-9, "{x}");
        assert!((f - (1.0 - 4.0)).abs() < 1e-9, "{f}");
    }

    #[test]
    fn box_qp_interior_optimum_and_fixed_variable() {
        // H = [[2, 1], [1, 2]], f = [1, 1]: unconstrained optimum x = H^-1 f = [1/3, 1/3].
        let mut qp = BoxQp {
            hessian: DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]),
            linear: DVector::from_row_slice(&[1.0, 1.0]),
            lower: DVector::from_element(2, -5.0),
            upper: DVector::from_element(2, 5.0),
        };
        let (x, _) = optimum(solve_box_qp(&qp).unwrap());
        assert!(
            (x[0] - 1.0 / 3.0).abs() < 1e-9 && (x[1] - 1.0 / 3.0).abs() < 1e-9,
            "{x}"
        );
        // Fix x1 = 1: minimise 2 x0^2 + 2 x0 - 2 x0 (+ const) -> x0 = 0.
        qp.lower[1] = 1.0;
        qp.upper[1] = 1.0;
        let (x, _) = optimum(solve_box_qp(&qp).unwrap());
        assert!(x[0].abs() < 1e-9 && x[1] == 1.0, "{x}");
    }

    #[test]
    fn crossed_bounds_and_nan_are_malformed() {
        assert!(matches!(
            solve_lp(&lp(&[1.0], &[], &[], &[2.0], &[1.0])),
            Err(ConvexError::Malformed(_))
        ));
        assert!(matches!(
            solve_lp(&lp(&[f64::NAN], &[], &[], &[0.0], &[1.0])),
            Err(ConvexError::Malformed(_))
        ));
    }
}
