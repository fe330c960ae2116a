//! Constrained control allocation: the rotor commands `u = w^2` that best produce a desired
//! wrench within the rotors' limits.
//!
//! The problem, solved exactly (to f32 precision) on every call:
//!
//! ```text
//! minimise   || W_v (B u - v) ||^2  +  || W_u (u - u_pref) ||^2
//! subject to lo_i <= u_i <= hi_i
//! ```
//!
//! `lo`/`hi` combine the speed limits, the rate limit over one period and failed rotors (see
//! [`bounds`]). Everything that does not depend on the demand is computed offline in f64 and
//! arrives as an [`AllocatorData`]; the solver ([`allocate`]) first tries the precomputed
//! unconstrained solution and otherwise runs a primal active-set method with a hard iteration
//! bound, started from whichever has the lower objective: the cold point (the unconstrained
//! solution with the bounds it crosses) or the warm one (the previous call's active set kept).

mod bounds;
mod ldl;
mod solver;

pub use bounds::bounds;
pub use ldl::MAX_SYSTEM;
pub use solver::allocate;

use crate::real::Real;

/// Number of wrench components: Fx, Fy, Fz (N), Mx, My, Mz (N m), body FRD.
pub const WRENCH: usize = 6;

/// The airframe-specific tables the allocator needs, all precomputed offline in f64.
///
/// Internally the solver works on `x_i = u_i / u_scale_i` so that every variable lies in about
/// `[0, 1]` and the weighted matrix `C` has entries of order one; that keeps f32 accurate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllocatorData<const N: usize, T = f32> {
    /// Effectiveness matrix `B` by columns: entry `i` is rotor `i`'s wrench (Fx, Fy, Fz, Mx,
    /// My, Mz) per unit `w^2`. Column-major so the achieved wrench is a short fixed-length
    /// loop per rotor.
    pub rotor_wrench: [[T; WRENCH]; N],
    /// Number of wrench axes the allocator controls (the rest have zero weight), at most 6.
    pub rows: usize,
    /// Which wrench component each controlled axis is (first `rows` entries used).
    pub row_index: [usize; WRENCH],
    /// `W_v` for each controlled axis (first `rows` entries used), 1/N or 1/(N m).
    pub row_weight: [T; WRENCH],
    /// Column `i` of `C = W_v B_rows diag(u_scale)`: rotor `i`'s weighted, normalised wrench
    /// on the controlled axes. Entries from `rows` on must be 0: the solver's dot products run
    /// over all 6 (fixed-length loops are cheaper than counting to `rows`).
    pub columns: [[T; WRENCH]; N],
    /// Gram matrix `C^T C` (entry `[i][j]` is the dot product of columns `i` and `j`), computed
    /// in f64 offline: the rotor-space subproblem gathers its matrix from here instead of
    /// forming dot products on every iteration. Must match [`AllocatorData::columns`].
    pub gram: [[T; N]; N],
    /// `P = (C^T C + gamma I)^-1`, the inverse of the objective's Hessian in normalised
    /// variables, computed in f64 offline: with few rotors held, the subproblem is solved
    /// through it from the unconstrained optimum (`x = x* + P_FA lambda`,
    /// `P_AA lambda = x_A - x*_A`, `lambda` the held rotors' multipliers), a system with one
    /// unknown per held rotor. Must match [`AllocatorData::gram`] and
    /// [`AllocatorData::gamma`]; all zero disables that form.
    pub inverse_hessian: [[T; N]; N],
    /// `u_scale_i` (rad^2/s^2): `u_i = u_scale_i x_i`.
    pub u_scale: [T; N],
    /// `1 / u_scale_i`.
    pub u_scale_inv: [T; N],
    /// Weight of the preference term in normalised variables: `W_u = sqrt(gamma) / u_scale`.
    pub gamma: T,
    /// `u_pref / u_scale`.
    pub x_pref: [T; N],
    /// Unconstrained solution `u = u_offset + wrench_gain v` (all rotors free; columns Fx ... Mz,
    /// zero for axes not controlled), rad^2/s^2.
    pub wrench_gain: [[T; WRENCH]; N],
    /// See [`AllocatorData::wrench_gain`].
    pub u_offset: [T; N],
    /// Gradient magnitude below which a bound's multiplier counts as zero (normalised units).
    pub multiplier_tolerance: T,
    /// Hard bound on active-set iterations (subproblem solves) per call.
    pub max_iterations: u32,
}

impl<const N: usize, T: Real> AllocatorData<N, T> {
    /// All-zero tables (allocates nothing); useful only as a placeholder in examples and tests.
    pub const fn zeroed() -> Self {
        Self {
            rotor_wrench: [[T::ZERO; WRENCH]; N],
            rows: 0,
            row_index: [0; WRENCH],
            row_weight: [T::ZERO; WRENCH],
            columns: [[T::ZERO; WRENCH]; N],
            gram: [[T::ZERO; N]; N],
            inverse_hessian: [[T::ZERO; N]; N],
            u_scale: [T::ONE; N],
            u_scale_inv: [T::ONE; N],
            gamma: T::ONE,
            x_pref: [T::ZERO; N],
            wrench_gain: [[T::ZERO; WRENCH]; N],
            u_offset: [T::ZERO; N],
            multiplier_tolerance: T::ZERO,
            max_iterations: 0,
        }
    }
}

/// Per-rotor bounds on `u = w^2` for one call, rad^2/s^2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds<const N: usize, T = f32> {
    /// Lower bounds.
    pub lo: [T; N],
    /// Upper bounds (`>= lo`; equal for a stopped rotor).
    pub hi: [T; N],
}

/// Where a rotor ended up relative to its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BoundState {
    /// Strictly between its bounds.
    #[default]
    Free,
    /// At its lower bound.
    Lower,
    /// At its upper bound.
    Upper,
    /// Its bounds coincide (a stopped rotor, or a rate box of zero width).
    Fixed,
}

impl BoundState {
    /// Every state, in code order.
    pub const ALL: [Self; 4] = [Self::Free, Self::Lower, Self::Upper, Self::Fixed];

    /// The state's number in the C ABI and reports (0 free, 1 lower, 2 upper, 3 fixed).
    pub const fn code(self) -> u8 {
        match self {
            Self::Free => 0,
            Self::Lower => 1,
            Self::Upper => 2,
            Self::Fixed => 3,
        }
    }

    /// The state with `code`; any other value is [`BoundState::Free`] (a cold start).
    pub const fn from_code(code: u8) -> Self {
        match code {
            1 => Self::Lower,
            2 => Self::Upper,
            3 => Self::Fixed,
            _ => Self::Free,
        }
    }

    /// Lower-case name, as reports print it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Lower => "lower",
            Self::Upper => "upper",
            Self::Fixed => "fixed",
        }
    }
}

/// The active set, kept between calls to warm-start the next one.
///
/// A remembered set is a good guess only near the demand it was found for, so it carries that
/// call's unconstrained optimum too: the next call starts from it only while every rotor's
/// unconstrained command has moved by at most [`WARM_REACH`] of its range (a vehicle's
/// consecutive demands), and from the cold point otherwise (a step, a failure, unrelated
/// demands), where a stale set costs one iteration for every rotor it holds wrongly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveSet<const N: usize> {
    /// State of each rotor at the last solution.
    pub state: [BoundState; N],
    /// The unconstrained optimum of the call that left `state`, normalised (`u / u_scale`,
    /// each rotor's range about `[0, 1]`); NaN (as [`ActiveSet::new`] leaves it) when unknown,
    /// and then `state` is not trusted.
    pub unconstrained: [f32; N],
}

/// How far (normalised, a fraction of a rotor's range) every rotor's unconstrained command may
/// have moved since the call that left an [`ActiveSet`] for the next call to start from that
/// set. The certification's demand walks (2 % of each axis's scale a call) stay within half of it;
/// independent demands do not.
pub const WARM_REACH: f32 = 0.2;

impl<const N: usize> ActiveSet<N> {
    /// Every rotor free: a cold start.
    pub const fn new() -> Self {
        Self {
            state: [BoundState::Free; N],
            unconstrained: [f32::NAN; N],
        }
    }
}

impl<const N: usize> Default for ActiveSet<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// How [`allocate`] finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AllocationStatus {
    /// The unconstrained optimum was within bounds (no iteration needed).
    Unconstrained,
    /// The constrained optimum (all multipliers of the active bounds have the right sign).
    Optimal,
    /// The iteration bound was reached: `u` is feasible and no worse than the starting point,
    /// but not proven optimal.
    IterationLimit,
    /// The demand was not finite: `u` is the preferred command clamped to the bounds.
    InvalidDemand,
}

impl AllocationStatus {
    /// Every status, in code order.
    pub const ALL: [Self; 4] = [
        Self::Unconstrained,
        Self::Optimal,
        Self::IterationLimit,
        Self::InvalidDemand,
    ];

    /// The status's number in the C ABI (`<NAME>_ALLOCATION_*`).
    pub const fn code(self) -> u32 {
        match self {
            Self::Unconstrained => 0,
            Self::Optimal => 1,
            Self::IterationLimit => 2,
            Self::InvalidDemand => 3,
        }
    }

    /// Upper-case name, as the C header's macros spell it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Unconstrained => "UNCONSTRAINED",
            Self::Optimal => "OPTIMAL",
            Self::IterationLimit => "ITERATION_LIMIT",
            Self::InvalidDemand => "INVALID_DEMAND",
        }
    }
}

/// Result of one allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation<const N: usize, T = f32> {
    /// Rotor commands `u = w^2`, rad^2/s^2, always within the bounds.
    pub u: [T; N],
    /// Rotor speeds `sqrt(u)`, rad/s.
    pub rotor_speed: [T; N],
    /// Wrench `B u` the commands produce.
    pub achieved: [T; WRENCH],
    /// Demand minus achieved wrench: what could not be allocated (for anti-windup).
    pub unallocated: [T; WRENCH],
    /// Where each rotor ended up.
    pub active: ActiveSet<N>,
    /// How the solve ended.
    pub status: AllocationStatus,
    /// Subproblem solves used (0 on the unconstrained fast path).
    pub iterations: u32,
}
