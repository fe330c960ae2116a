//! The embedded allocator's tables, computed in f64 from an [`AllocationProblem`], and a host
//! handle that runs the very `no_std` solver the vehicle runs (`rotorgen-runtime`) for any rotor
//! count, for the CLI, the certification tests and the benchmarks.

use nalgebra::{DMatrix, DVector};
use rotorgen_runtime::allocation::{
    ActiveSet, Allocation, AllocationStatus, AllocatorData, BoundState, Bounds, WRENCH, allocate,
};
use rotorgen_runtime::real::Real;

use super::AllocationProblem;
use crate::spec::MAX_ROTORS;

/// Hard bound on active-set iterations for `n` rotors. See `docs/allocation.md` for the
/// argument: a warm or cold start reaches the optimum after at most one add per rotor that
/// saturates plus the drops that undo wrong guesses, and each subproblem is solved exactly.
pub fn iteration_bound(n: usize) -> u32 {
    (3 * n + 6).min(u32::MAX as usize) as u32
}

/// Bound multipliers below this fraction of `gamma` count as zero. Releasing a rotor whose
/// multiplier is `g` lowers the objective by at most `g^2 / s`, where `s >= gamma` is the
/// Schur complement of its column against the free ones (it can be as small as `gamma` when the
/// free rotors can reproduce its wrench), so the optimum moves by at most `1e-4 gamma`.
const MULTIPLIER_TOLERANCE: f64 = 1e-2;

/// The embedded allocator's constants, in f64 (rounded to f32 only when emitted or run).
#[derive(Debug, Clone, PartialEq)]
pub struct EmbeddedTables {
    /// Effectiveness matrix, 6 rows of n.
    pub effectiveness: Vec<[f64; WRENCH]>,
    /// Controlled wrench axes.
    pub row_index: Vec<usize>,
    /// `W_v` of each controlled axis.
    pub row_weight: Vec<f64>,
    /// Column i of `C = W_v B_rows diag(u_scale)` (one entry per controlled axis).
    pub columns: Vec<Vec<f64>>,
    /// `u_scale = u_max`.
    pub u_scale: Vec<f64>,
    /// gamma in normalised variables.
    pub gamma: f64,
    /// `u_pref / u_scale`.
    pub x_pref: Vec<f64>,
    /// Unconstrained solution gain, n rows of 6 (columns Fx ... Mz).
    pub wrench_gain: Vec<[f64; WRENCH]>,
    /// Unconstrained solution offset.
    pub u_offset: Vec<f64>,
    /// Multiplier tolerance, normalised units.
    pub multiplier_tolerance: f64,
    /// Iteration bound.
    pub max_iterations: u32,
    /// Condition number of `C C^T + gamma I` after symmetric diagonal equilibration (the
    /// number f32 accuracy depends on).
    pub condition: f64,
}

/// Why the embedded allocator's tables cannot be computed for a problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TablesError {
    /// No wrench axis is allocated (every controllable axis has priority 0).
    #[error("no wrench axis is allocated: every axis the rotors can make has priority 0")]
    NoAxes,
    /// `C C^T + gamma I` could not be inverted or its conditioning measured in f64.
    #[error(
        "the weighted allocation matrix C C^T + gamma I cannot be inverted in f64 (priorities or regularisation too far apart)"
    )]
    Singular,
    /// A table entry is not a finite number.
    #[error("an allocation table entry is not a finite number")]
    NotFinite,
}

impl EmbeddedTables {
    /// Computes the tables, or says why they cannot be (every step is bounded: Cholesky, then
    /// the capped pseudo-inverse and eigenvalue routines of [`crate::numerics`]).
    pub fn new(problem: &AllocationProblem) -> Result<Self, TablesError> {
        let n = problem.rotor_count();
        let (c, axes) = problem.weighted_rows();
        let m = axes.len();
        if m == 0 {
            return Err(TablesError::NoAxes);
        }
        let gamma = problem.settings.regularization;
        let x_pref = DVector::from_fn(n, |i, _| problem.u_pref[i] / problem.u_max[i]);
        let mm = &c * c.transpose() + DMatrix::identity(m, m) * gamma;
        // M is symmetric positive definite (gamma > 0), so Cholesky cannot fail in exact
        // arithmetic; the pseudo-inverse is the fallback for rounding at extreme scales.
        let m_inv = match mm.clone().cholesky() {
            Some(ch) => ch.inverse(),
            None => crate::numerics::pseudo_inverse(&mm, 1e-300).ok_or(TablesError::Singular)?,
        };
        let k = c.transpose() * m_inv; // n x m
        let x0 = &x_pref - &k * (&c * &x_pref);
        let mut wrench_gain = vec![[0.0; WRENCH]; n];
        for i in 0..n {
            for (r, &axis) in axes.iter().enumerate() {
                wrench_gain[i][axis] = problem.u_max[i] * k[(i, r)] * problem.output_weights[axis];
            }
        }
        let u_offset: Vec<f64> = (0..n).map(|i| problem.u_max[i] * x0[i]).collect();
        let columns: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..m).map(|r| c[(r, i)]).collect())
            .collect();
        let d = DVector::from_fn(m, |r, _| 1.0 / mm[(r, r)].sqrt());
        let equilibrated = DMatrix::from_fn(m, m, |a, b| d[a] * mm[(a, b)] * d[b]);
        let eig =
            crate::numerics::symmetric_eigenvalues(&equilibrated).ok_or(TablesError::Singular)?;
        let condition = eig.max() / eig.min();
        if !(condition.is_finite() && condition > 0.0) {
            return Err(TablesError::Singular);
        }
        let mut effectiveness: Vec<[f64; WRENCH]> = (0..n)
            .map(|i| std::array::from_fn(|k| problem.b[(k, i)]))
            .collect();
        let mut columns = columns;
        let mut u_offset: Vec<f64> = u_offset;
        // Rounding noise (e.g. 1e-11 beside 1e5 in a gain column) would be emitted as a
        // coefficient; each group is flushed against the entries it is summed with.
        for k in 0..WRENCH {
            crate::numerics::flush_noise(wrench_gain.iter_mut().map(|g| &mut g[k]));
            crate::numerics::flush_noise(effectiveness.iter_mut().map(|e| &mut e[k]));
        }
        for r in 0..m {
            crate::numerics::flush_noise(columns.iter_mut().map(|c| &mut c[r]));
        }
        crate::numerics::flush_noise(u_offset.iter_mut());
        let tables = Self {
            effectiveness,
            row_index: axes.clone(),
            row_weight: axes.iter().map(|&a| problem.output_weights[a]).collect(),
            columns,
            u_scale: problem.u_max.clone(),
            gamma,
            x_pref: x_pref.iter().copied().collect(),
            wrench_gain,
            u_offset,
            multiplier_tolerance: MULTIPLIER_TOLERANCE * gamma,
            max_iterations: iteration_bound(n),
            condition,
        };
        if tables.is_finite() {
            Ok(tables)
        } else {
            Err(TablesError::NotFinite)
        }
    }

    fn is_finite(&self) -> bool {
        let all = |v: &[f64]| v.iter().all(|x| x.is_finite());
        all(&self.row_weight)
            && all(&self.u_scale)
            && all(&self.x_pref)
            && all(&self.u_offset)
            && self.gamma.is_finite()
            && self.wrench_gain.iter().all(|r| all(r))
            && self.effectiveness.iter().all(|r| all(r))
            && self.columns.iter().all(|c| all(c))
    }

    /// Number of rotors.
    pub fn rotor_count(&self) -> usize {
        self.u_scale.len()
    }

    /// The runtime crate's table type for `N` rotors, every value rounded to `T` (f32 for the
    /// vehicle). Returns `None` when `N` is not the rotor count.
    pub fn to_runtime<const N: usize, T: Real>(&self) -> Option<AllocatorData<N, T>> {
        if self.rotor_count() != N {
            return None;
        }
        let mut d = AllocatorData::<N, T>::zeroed();
        let mut gram: Vec<f64> = (0..N * N)
            .map(|ij| {
                let (i, j) = (ij / N, ij % N);
                self.columns[i]
                    .iter()
                    .zip(&self.columns[j])
                    .map(|(a, b)| a * b)
                    .sum()
            })
            .collect();
        crate::numerics::flush_noise(gram.iter_mut());
        let inverse_hessian = inverse_hessian(&gram, N, self.gamma);
        for i in 0..N {
            for k in 0..WRENCH {
                d.rotor_wrench[i][k] = T::from_f64(self.effectiveness[i][k]);
                d.wrench_gain[i][k] = T::from_f64(self.wrench_gain[i][k]);
            }
            for (r, c) in self.columns[i].iter().enumerate() {
                d.columns[i][r] = T::from_f64(*c);
            }
            for j in 0..N {
                d.gram[i][j] = T::from_f64(gram[i * N + j]);
                d.inverse_hessian[i][j] = T::from_f64(inverse_hessian[i * N + j]);
            }
            d.u_scale[i] = T::from_f64(self.u_scale[i]);
            d.u_scale_inv[i] = T::from_f64(1.0 / self.u_scale[i]);
            d.x_pref[i] = T::from_f64(self.x_pref[i]);
            d.u_offset[i] = T::from_f64(self.u_offset[i]);
        }
        d.rows = self.row_index.len();
        for (r, (&axis, &w)) in self.row_index.iter().zip(&self.row_weight).enumerate() {
            d.row_index[r] = axis;
            d.row_weight[r] = T::from_f64(w);
        }
        d.gamma = T::from_f64(self.gamma);
        d.multiplier_tolerance = T::from_f64(self.multiplier_tolerance);
        d.max_iterations = self.max_iterations;
        Some(d)
    }
}

/// `(G + gamma I)^-1` for the `n x n` Gram matrix `gram` (row-major), row-major; all zero
/// (which the runtime takes as "not available") if the Cholesky factorisation fails, which
/// for `gamma > 0` only non-finite input can cause.
fn inverse_hessian(gram: &[f64], n: usize, gamma: f64) -> Vec<f64> {
    let hessian = DMatrix::from_fn(n, n, |i, j| {
        gram[i * n + j] + if i == j { gamma } else { 0.0 }
    });
    let inverse = hessian
        .cholesky()
        .map(|c| c.inverse())
        .filter(|p| p.iter().all(|x| x.is_finite()));
    match inverse {
        Some(p) => (0..n * n).map(|ij| p[(ij / n, ij % n)]).collect(),
        None => vec![0.0; n * n],
    }
}

#[cfg(test)]
mod tests {
    use super::inverse_hessian;

    #[test]
    fn the_inverse_hessian_inverts_gram_plus_gamma() {
        // A rank-one Gram matrix (two rotors making the same wrench) plus gamma: the
        // held-set form's worst case, with a 1/gamma eigenvalue along their difference.
        let (gamma, n) = (1e-4, 2);
        let gram = [4.0, 4.0, 4.0, 4.0];
        let p = inverse_hessian(&gram, n, gamma);
        for i in 0..n {
            for j in 0..n {
                let hp: f64 = (0..n)
                    .map(|k| (gram[i * n + k] + if i == k { gamma } else { 0.0 }) * p[k * n + j])
                    .sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((hp - want).abs() < 1e-9, "(H P)[{i}][{j}] = {hp}");
            }
        }
    }

    #[test]
    fn a_non_finite_gram_matrix_gives_the_all_zero_table_that_disables_the_form() {
        assert_eq!(
            inverse_hessian(&[f64::NAN, 0.0, 0.0, 1.0], 2, 1e-4),
            vec![0.0; 4]
        );
    }
}

/// One embedded solve, copied out of the runtime's fixed-size result.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbeddedSolution {
    /// `u = w^2`, rad^2/s^2 (the solver's precision, widened).
    pub u: Vec<f64>,
    /// Rotor speeds, rad/s.
    pub rotor_speed: Vec<f64>,
    /// `B u`.
    pub achieved: [f64; WRENCH],
    /// Demand minus achieved.
    pub unallocated: [f64; WRENCH],
    /// Bound state per rotor.
    pub active: Vec<BoundState>,
    /// How the solve ended.
    pub status: AllocationStatus,
    /// Iterations used.
    pub iterations: u32,
}

/// The runtime's [`ActiveSet`] for a rotor count chosen at run time: what one call of
/// [`EmbeddedAllocator::solve`] leaves for the next (each rotor's bound state and the
/// normalised unconstrained optimum it was found for). The default (empty) is a cold start.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WarmStart {
    /// Each rotor's bound state.
    pub state: Vec<BoundState>,
    /// The unconstrained optimum the state was found for (see [`ActiveSet::unconstrained`]).
    pub unconstrained: Vec<f32>,
}

impl WarmStart {
    /// Forgets the remembered set: the next call starts cold.
    pub fn clear(&mut self) {
        self.state.clear();
        self.unconstrained.clear();
    }
}

trait Solve: Send + Sync {
    fn solve(
        &self,
        v: &[f64; WRENCH],
        lo: &[f64],
        hi: &[f64],
        warm: &mut WarmStart,
    ) -> EmbeddedSolution;
}

struct Sized<const N: usize, T>(AllocatorData<N, T>);

impl<const N: usize, T: Real + Send + Sync> Solve for Sized<N, T> {
    fn solve(
        &self,
        v: &[f64; WRENCH],
        lo: &[f64],
        hi: &[f64],
        warm: &mut WarmStart,
    ) -> EmbeddedSolution {
        let bounds = Bounds {
            lo: std::array::from_fn(|i| T::from_f64(lo.get(i).copied().unwrap_or(0.0))),
            hi: std::array::from_fn(|i| T::from_f64(hi.get(i).copied().unwrap_or(0.0))),
        };
        let demand = *v;
        let v = v.map(T::from_f64);
        let mut active = ActiveSet::<N>::new();
        for (s, w) in active.state.iter_mut().zip(&warm.state) {
            *s = *w;
        }
        for (s, w) in active.unconstrained.iter_mut().zip(&warm.unconstrained) {
            *s = *w;
        }
        let a: Allocation<N, T> = allocate(&self.0, &v, &bounds, &mut active);
        *warm = WarmStart {
            state: active.state.to_vec(),
            unconstrained: active.unconstrained.to_vec(),
        };
        EmbeddedSolution {
            u: a.u.iter().map(|x| x.to_f64()).collect(),
            rotor_speed: a.rotor_speed.iter().map(|x| x.to_f64()).collect(),
            achieved: a.achieved.map(Real::to_f64),
            // The runtime reports nothing unallocated for a demand it cannot represent (beyond
            // T's range); the host knows the demand in f64, so it says what was left.
            unallocated: if a.status == AllocationStatus::InvalidDemand {
                std::array::from_fn(|k| demand[k] - a.achieved[k].to_f64())
            } else {
                a.unallocated.map(Real::to_f64)
            },
            active: a.active.state.to_vec(),
            status: a.status,
            iterations: a.iterations,
        }
    }
}

/// The runtime solver instantiated for a rotor count chosen at run time.
pub struct EmbeddedAllocator {
    solver: Box<dyn Solve>,
    n: usize,
}

impl EmbeddedAllocator {
    /// Builds the solver, in f32 as on the vehicle, for the tables' rotor count (1 to
    /// [`MAX_ROTORS`]).
    pub fn new(tables: &EmbeddedTables) -> Option<Self> {
        Self::build(tables, false)
    }

    /// The same algorithm in f64: separates algorithmic error from f32 rounding in tests.
    pub fn new_f64(tables: &EmbeddedTables) -> Option<Self> {
        Self::build(tables, true)
    }

    fn build(tables: &EmbeddedTables, double: bool) -> Option<Self> {
        let n = tables.rotor_count();
        if n == 0 || n > MAX_ROTORS {
            return None;
        }
        let solver = if double {
            crate::with_rotor_count!(tables.rotor_count(), N => tables
                .to_runtime::<N, f64>()
                .map(|d| Box::new(Sized::<N, f64>(d)) as Box<dyn Solve>))??
        } else {
            crate::with_rotor_count!(tables.rotor_count(), N => tables
                .to_runtime::<N, f32>()
                .map(|d| Box::new(Sized::<N, f32>(d)) as Box<dyn Solve>))??
        };
        Some(Self { solver, n })
    }

    /// Number of rotors.
    pub fn rotor_count(&self) -> usize {
        self.n
    }

    /// Runs the embedded solver for demand `v` within `[lo, hi]` (inputs rounded to the
    /// solver's precision, as the vehicle would see them). `warm` is the active set carried
    /// between calls.
    pub fn solve(
        &self,
        v: &[f64; 6],
        lo: &[f64],
        hi: &[f64],
        warm: &mut WarmStart,
    ) -> EmbeddedSolution {
        self.solver.solve(v, lo, hi, warm)
    }
}
