//! The allocation problem solved by clarabel in f64: the reference every allocator is measured
//! against. Host only, never on the vehicle.

use nalgebra::DVector;

use super::AllocationProblem;
use crate::convex::{BoxQp, ConvexError, Outcome, solve_box_qp};

/// Where a rotor's command sits relative to its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ActiveBound {
    /// Strictly inside.
    Free,
    /// At its lower bound.
    Lower,
    /// At its upper bound.
    Upper,
    /// Lower and upper bound coincide.
    Fixed,
}

/// A reference solution.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSolution {
    /// Optimal `u = w^2`, rad^2/s^2.
    pub u: Vec<f64>,
    /// `B u`.
    pub achieved: [f64; 6],
    /// Bound state per rotor (within 1e-7 of the box width counts as at the bound).
    pub active: Vec<ActiveBound>,
    /// Objective value.
    pub objective: f64,
    /// clarabel reported reduced accuracy (`AlmostSolved`).
    pub reduced_accuracy: bool,
}

/// Solves the problem for demand `v` within `[lo, hi]`.
pub fn solve(
    problem: &AllocationProblem,
    v: &[f64; 6],
    lo: &[f64],
    hi: &[f64],
) -> Result<ReferenceSolution, ConvexError> {
    let n = problem.rotor_count();
    if lo.len() != n || hi.len() != n {
        return Err(ConvexError::Malformed("bounds length".into()));
    }
    let (c, axes) = problem.weighted_rows();
    let t = DVector::from_fn(axes.len(), |r, _| {
        problem.output_weights[axes[r]] * v[axes[r]]
    });
    let gamma = problem.settings.regularization;
    let x_pref = DVector::from_fn(n, |i, _| problem.u_pref[i] / problem.u_max[i]);
    let hessian = c.transpose() * &c + nalgebra::DMatrix::identity(n, n) * gamma;
    let linear = c.transpose() * &t + &x_pref * gamma;
    let qp = BoxQp {
        hessian,
        linear,
        lower: DVector::from_fn(n, |i, _| lo[i] / problem.u_max[i]),
        upper: DVector::from_fn(n, |i, _| hi[i] / problem.u_max[i]),
    };
    match solve_box_qp(&qp)? {
        Outcome::Optimal {
            x,
            reduced_accuracy,
            ..
        } => {
            let u: Vec<f64> = (0..n)
                .map(|i| (x[i] * problem.u_max[i]).clamp(lo[i], hi[i]))
                .collect();
            let mut achieved = [0.0; 6];
            for (k, a) in achieved.iter_mut().enumerate() {
                *a = (0..n).map(|i| problem.b[(k, i)] * u[i]).sum();
            }
            let active = (0..n)
                .map(|i| {
                    let width = hi[i] - lo[i];
                    let tol = 1e-7 * problem.u_max[i];
                    if width <= 0.0 {
                        ActiveBound::Fixed
                    } else if u[i] - lo[i] <= tol {
                        ActiveBound::Lower
                    } else if hi[i] - u[i] <= tol {
                        ActiveBound::Upper
                    } else {
                        ActiveBound::Free
                    }
                })
                .collect();
            let objective = problem.objective(&u, v);
            Ok(ReferenceSolution {
                u,
                achieved,
                active,
                objective,
                reduced_accuracy,
            })
        }
        // A box with lo <= hi is never empty; clarabel saying otherwise is a solver failure.
        Outcome::Infeasible => Err(ConvexError::Solver(
            "PrimalInfeasible on a non-empty box".into(),
        )),
    }
}
