//! What an airframe can do: hover trim, thrust margin, torque authority, and which single rotor
//! failures it survives.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::convex::{ConvexError, LinearProgram, Outcome, solve_lp};
use crate::effectiveness::{FZ, MX, MY, MZ, effectiveness, rank};
use crate::spec::Airframe;

/// Tolerance of the hover solution's residual, relative to the weight.
const HOVER_RESIDUAL_TOLERANCE: f64 = 1e-9;

/// An authority bound closer to zero than this fraction of the nominal range of its axis counts as
/// zero: the LP optimum is only known to about clarabel's gap tolerance (1e-8).
pub const CONTROLLABILITY_TOLERANCE: f64 = 1e-6;

/// Extreme torques about each body axis, N m, `[min, max]`, while thrust equals the weight, every
/// other wrench component the rotors can produce stays zero, and every rotor stays in its limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Authority {
    /// Roll moment range, N m.
    #[serde(rename = "Mx")]
    pub mx: [f64; 2],
    /// Pitch moment range, N m.
    #[serde(rename = "My")]
    pub my: [f64; 2],
    /// Yaw moment range, N m.
    #[serde(rename = "Mz")]
    pub mz: [f64; 2],
}

impl Authority {
    /// The three ranges in the order Mx, My, Mz.
    pub fn axes(&self) -> [[f64; 2]; 3] {
        [self.mx, self.my, self.mz]
    }
}

/// Hover trim from the minimum-norm `u` that gives thrust = weight and zero torque.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Hover {
    /// Rotor speeds, rad/s (`sqrt(u)`, 0 where the minimum-norm `u` is negative).
    pub omega: Vec<f64>,
    /// The minimum-norm `u = w^2`, rad^2/s^2.
    pub u: Vec<f64>,
    /// The minimum-norm `u` exactly produces the hover wrench and lies within every rotor's
    /// speed limits.
    pub feasible: bool,
    /// Some `u` within the speed limits produces the hover wrench (an LP; may hold when the
    /// minimum-norm `u` does not).
    pub feasible_within_limits: bool,
    /// The largest upward thrust with zero torque and zero lateral force
    /// ([`max_upward_thrust`]), divided by the weight.
    pub thrust_to_weight: f64,
    /// Per rotor, `u / omega_max^2`: the fraction of its maximum thrust used at hover.
    pub thrust_fraction: Vec<f64>,
    /// Per rotor, `omega / omega_max`.
    pub speed_fraction: Vec<f64>,
}

/// What a single-rotor failure leaves the vehicle able to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Hovers with two-sided roll, pitch and yaw control.
    Controllable,
    /// Hovers with two-sided roll and pitch control and thrust, but not yaw: the vehicle holds
    /// its position while it spins, a real and useful way to land.
    HoverWithoutYaw,
    /// Cannot hover: no zero-torque hover at all, roll or pitch control lost one way, or the
    /// case could not be decided.
    CannotHover,
}

impl Verdict {
    /// The spelling in `check --json` and in words.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Controllable => "controllable",
            Verdict::HoverWithoutYaw => "hover_without_yaw",
            Verdict::CannotHover => "cannot_hover",
        }
    }
}

/// The three-way verdict for `candidate` (the authority with a rotor stopped) against the
/// nominal authority: each axis is two-sided when `min < 0 < max` beyond the tolerance of
/// [`is_controllable`].
/// `yaw_free` is the roll and pitch authority with the yaw torque left free
/// ([`roll_pitch_authority_yaw_free`]): a vehicle that gives up yaw may spin, so its roll and
/// pitch need not balance a zero yaw torque.
pub fn verdict(
    candidate: Option<&Authority>,
    yaw_free: Option<&[[f64; 2]; 2]>,
    nominal: Option<&Authority>,
) -> Verdict {
    let Some(nominal) = nominal else {
        return Verdict::CannotHover;
    };
    let n = nominal.axes();
    if let Some(c) = candidate
        && c.axes().iter().zip(&n).all(|(c, n)| two_sided(c, n))
    {
        return Verdict::Controllable;
    }
    match yaw_free {
        Some(rp) if two_sided(&rp[0], &n[0]) && two_sided(&rp[1], &n[1]) => {
            Verdict::HoverWithoutYaw
        }
        _ => Verdict::CannotHover,
    }
}

/// The analysis with rotor `rotor` stopped (`u = 0`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failure {
    /// 1-based rotor number.
    pub rotor: usize,
    /// Authority with that rotor stopped; `None` when the remaining rotors cannot hover with zero
    /// torque at all.
    pub authority: Option<Authority>,
    /// Every `min < 0 < max`: the vehicle still hovers with two-sided roll, pitch and yaw control.
    pub controllable: bool,
    /// Controllable, hovers without yaw control, or cannot hover.
    pub verdict: Verdict,
    /// Why the case could not be decided, when the reference solver could not solve one of its
    /// LPs even after rescaling and retrying (it then counts as not controllable, the safe side,
    /// and `authority` is `None`). Absent from JSON when the case was decided.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub undetermined: Option<String>,
}

/// Everything `rotorgen check` reports about an airframe.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    /// Airframe name.
    pub name: String,
    /// Number of rotors.
    pub rotor_count: usize,
    /// Effectiveness matrix as 6 rows (Fx, Fy, Fz, Mx, My, Mz) of `rotor_count` numbers, per unit
    /// `w^2`.
    pub effectiveness: Vec<Vec<f64>>,
    /// Numerical rank of the effectiveness matrix (rows normalised).
    pub rank: usize,
    /// Weight, N.
    pub weight_n: f64,
    /// The largest upward thrust with zero torque and zero lateral force, N
    /// ([`max_upward_thrust`]).
    pub max_thrust_n: f64,
    /// Hover trim.
    pub hover: Hover,
    /// Nominal authority; `None` when the airframe cannot hover within its limits.
    pub authority: Option<Authority>,
    /// One entry per rotor.
    pub failures: Vec<Failure>,
}

/// The analysis could not be completed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// The spec's numbers overflow when combined (for example `ct * omega_max^2`).
    #[error("the rotor coefficients and speed limits overflow f64 when combined")]
    NotComputable,
    /// The reference LP solver failed on one of the authority problems.
    #[error("authority about {axis} with {case}: {source}")]
    Solver {
        /// Wrench axis being optimised.
        axis: &'static str,
        /// "all rotors" or "rotor i stopped".
        case: String,
        /// What clarabel reported.
        source: ConvexError,
    },
}

/// The hover wrench: thrust equal to the weight, nothing else.
pub fn hover_wrench(airframe: &Airframe) -> DVector<f64> {
    let mut v = DVector::zeros(6);
    v[FZ] = -airframe.body.weight();
    v
}

/// Minimum-norm `u` with `B u = v` (least squares where `v` is out of range), and whether it is
/// exact. Rows are normalised first; that does not change an exact solution.
pub fn minimum_norm_solution(b: &DMatrix<f64>, v: &DVector<f64>) -> (DVector<f64>, bool) {
    let mut scaled = b.clone();
    let mut rhs = v.clone();
    for r in 0..b.nrows() {
        let norm = b.row(r).norm();
        if norm > 0.0 {
            scaled.row_mut(r).scale_mut(1.0 / norm);
            rhs[r] /= norm;
        }
    }
    let Some(svd) = crate::numerics::svd(&scaled) else {
        return (DVector::zeros(b.ncols()), false);
    };
    let largest = svd.singular_values.max();
    let u = svd
        .solve(&rhs, largest * crate::effectiveness::RANK_TOLERANCE)
        .unwrap_or_else(|_| DVector::zeros(b.ncols()));
    let residual = (b * &u - v).norm();
    let exact = residual <= HOVER_RESIDUAL_TOLERANCE * (1.0 + v.norm());
    (u, exact)
}

/// Whether every `u_i` lies within `[omega_min_i^2, omega_max_i^2]` (to 1e-12 relative, the
/// rounding of the minimum-norm solve), for `(omega_min, omega_max)` pairs in rotor order.
pub fn within_speed_limits(u: &DVector<f64>, limits: impl Iterator<Item = (f64, f64)>) -> bool {
    u.iter()
        .zip(limits)
        .all(|(&u, (lo, hi))| u >= lo * lo * (1.0 - 1e-12) && u <= hi * hi * (1.0 + 1e-12))
}

/// Rotor speeds (rad/s) of the minimum-norm `u` that makes `wrench` exactly, or `None` when it
/// cannot be made exactly or needs a rotor outside its speed limits: the trim of hover and of
/// steady flight.
pub fn trim_speeds(
    b: &DMatrix<f64>,
    wrench: &DVector<f64>,
    limits: impl Iterator<Item = (f64, f64)>,
) -> Option<Vec<f64>> {
    let (u, exact) = minimum_norm_solution(b, wrench);
    (exact && within_speed_limits(&u, limits))
        .then(|| u.iter().map(|u| u.max(0.0).sqrt()).collect())
}

/// Extreme torques about Mx, My and Mz at the hover wrench with the rotors in `stopped` held at
/// `u = 0`; `Ok(None)` when no `u` within the limits produces the hover wrench.
pub fn authority(
    airframe: &Airframe,
    b: &DMatrix<f64>,
    stopped: &[usize],
) -> Result<Option<Authority>, AnalysisError> {
    let ranges = axis_ranges(airframe, b, stopped, &[MX, MY, MZ], &[])?;
    Ok(ranges.map(|r| Authority {
        mx: r[0],
        my: r[1],
        mz: r[2],
    }))
}

/// Extreme roll and pitch torques, `[[Mx min, max], [My min, max]]` (N m), at the hover thrust
/// with the rotors in `stopped` held at `u = 0` and the yaw torque left free (the vehicle may
/// spin); `Ok(None)` when no `u` within the limits hovers even so.
pub fn roll_pitch_authority_yaw_free(
    airframe: &Airframe,
    b: &DMatrix<f64>,
    stopped: &[usize],
) -> Result<Option<[[f64; 2]; 2]>, AnalysisError> {
    let ranges = axis_ranges(airframe, b, stopped, &[MX, MY], &[MZ])?;
    Ok(ranges.map(|r| [r[0], r[1]]))
}

/// `[min, max]` of each axis in `axes` with every other wrench row held at its hover value,
/// except the rows in `free`.
fn axis_ranges(
    airframe: &Airframe,
    b: &DMatrix<f64>,
    stopped: &[usize],
    axes: &[usize],
    free: &[usize],
) -> Result<Option<Vec<[f64; 2]>>, AnalysisError> {
    let (lower, upper) = speed_box(airframe, stopped);
    let target = hover_wrench(airframe);
    let case = if stopped.is_empty() {
        "all rotors".to_string()
    } else {
        let list: Vec<String> = stopped.iter().map(|i| (i + 1).to_string()).collect();
        format!("rotor {} stopped", list.join(", "))
    };
    let mut ranges = vec![[0.0; 2]; axes.len()];
    for (slot, &axis) in axes.iter().enumerate() {
        let others: Vec<usize> = (0..6)
            .filter(|&r| r != axis && !free.contains(&r))
            .collect();
        let equality = b.select_rows(others.iter());
        let equality_rhs = target.select_rows(others.iter());
        for (side, sign) in [(0, 1.0), (1, -1.0)] {
            let lp = LinearProgram {
                objective: b.row(axis).transpose() * sign,
                equality: equality.clone(),
                equality_rhs: equality_rhs.clone(),
                lower: lower.clone(),
                upper: upper.clone(),
            };
            match solve_lp(&lp) {
                Ok(Outcome::Optimal { objective, .. }) => ranges[slot][side] = objective * sign,
                Ok(Outcome::Infeasible) => return Ok(None),
                Err(source) => {
                    return Err(AnalysisError::Solver {
                        axis: crate::effectiveness::WRENCH_AXES[axis],
                        case,
                        source,
                    });
                }
            }
        }
    }
    Ok(Some(ranges))
}

/// Bounds on `u` from the speed limits, with the rotors in `stopped` (0-based) at 0.
fn speed_box(airframe: &Airframe, stopped: &[usize]) -> (DVector<f64>, DVector<f64>) {
    let n = airframe.rotor_count();
    let mut lower = DVector::from_iterator(n, airframe.rotors.iter().map(|r| r.u_min()));
    let mut upper = DVector::from_iterator(n, airframe.rotors.iter().map(|r| r.u_max()));
    for &i in stopped {
        if i < n {
            lower[i] = 0.0;
            upper[i] = 0.0;
        }
    }
    (lower, upper)
}

/// The attainable roll/pitch moment set at hover (Fx, Fy, Fz at their hover values, Mz = 0),
/// with the rotors in `stopped` (0-based) stopped: its boundary points `[Mx, My]` (N m), one
/// per support direction, in counter-clockwise order (`directions` of them, evenly spaced).
/// Empty when hover itself is infeasible.
pub fn attainable_roll_pitch(
    airframe: &Airframe,
    b: &DMatrix<f64>,
    stopped: &[usize],
    directions: usize,
) -> Result<Vec<[f64; 2]>, AnalysisError> {
    let (lower, upper) = speed_box(airframe, stopped);
    let target = hover_wrench(airframe);
    let others = [0, 1, 2, MZ];
    let equality = b.select_rows(others.iter());
    let equality_rhs = target.select_rows(others.iter());
    let mut out = Vec::with_capacity(directions);
    for k in 0..directions {
        let theta = std::f64::consts::TAU * k as f64 / directions as f64;
        let (c, s) = (theta.cos(), theta.sin());
        // Maximise c Mx + s My (minimise its negative).
        let objective = -(b.row(MX).transpose() * c + b.row(MY).transpose() * s);
        let lp = LinearProgram {
            objective,
            equality: equality.clone(),
            equality_rhs: equality_rhs.clone(),
            lower: lower.clone(),
            upper: upper.clone(),
        };
        match solve_lp(&lp) {
            Ok(Outcome::Optimal { x, .. }) => {
                out.push([(b.row(MX) * &x)[0], (b.row(MY) * &x)[0]]);
            }
            Ok(Outcome::Infeasible) => return Ok(Vec::new()),
            Err(source) => {
                return Err(AnalysisError::Solver {
                    axis: crate::effectiveness::WRENCH_AXES[MX],
                    case: format!("roll/pitch set, direction {k}"),
                    source,
                });
            }
        }
    }
    Ok(out)
}

/// Whether some `u` within the speed limits produces the hover wrench (an LP feasibility problem).
pub fn hover_feasible_within_limits(
    airframe: &Airframe,
    b: &DMatrix<f64>,
) -> Result<bool, ConvexError> {
    let n = airframe.rotor_count();
    let lp = LinearProgram {
        objective: DVector::zeros(n),
        equality: b.clone(),
        equality_rhs: hover_wrench(airframe),
        lower: DVector::from_iterator(n, airframe.rotors.iter().map(|r| r.u_min())),
        upper: DVector::from_iterator(n, airframe.rotors.iter().map(|r| r.u_max())),
    };
    Ok(matches!(solve_lp(&lp)?, Outcome::Optimal { .. }))
}

/// A frame counts as balanced at full speed when each held wrench row there is within this
/// fraction of its scale (`sum |B_ki| u_max_i`): axes written to six decimals leave about 1e-9.
const FULL_SPEED_BALANCE: f64 = 1e-6;

/// The largest upward thrust (`-Fz`, N) the rotors can make with zero torque and zero lateral
/// force, every rotor within its speed limits: a linear programme, like the authority. With every
/// rotor at `omega_max` a balanced frame makes the same, but rotors on opposing axes (an
/// omnicopter) cancel out there, and an unbalanced frame cannot use them all at once. Zero when
/// no such thrust is upward. Should clarabel fail even after its retries, the sum of every
/// rotor's upward thrust at `omega_max` (an upper bound) is returned instead.
pub fn max_upward_thrust(airframe: &Airframe, b: &DMatrix<f64>) -> f64 {
    let n = airframe.rotor_count();
    let held = [0usize, 1, MX, MY, MZ];
    // Every rotor at full speed maximises the upward thrust over the box when no rotor pushes
    // down; if that point also makes no torque and no lateral force it is the optimum, exactly
    // (a balanced frame: no solver rounding in the figures a design is built on).
    let u_max = DVector::from_iterator(n, airframe.rotors.iter().map(|r| r.u_max()));
    let balanced_at_full_speed = (0..n).all(|i| b[(FZ, i)] <= 0.0)
        && held.iter().all(|&k| {
            let scale: f64 = (0..n).map(|i| (b[(k, i)] * u_max[i]).abs()).sum();
            (b.row(k) * &u_max)[0].abs() <= FULL_SPEED_BALANCE * scale.max(f64::MIN_POSITIVE)
        });
    if balanced_at_full_speed {
        return all_rotors_upward_thrust(airframe, b);
    }
    let lp = LinearProgram {
        // Minimise Fz = B_z u, i.e. maximise the upward thrust -Fz.
        objective: b.row(FZ).transpose(),
        equality: b.select_rows(held.iter()),
        equality_rhs: DVector::zeros(held.len()),
        lower: DVector::from_iterator(n, airframe.rotors.iter().map(|r| r.u_min())),
        upper: DVector::from_iterator(n, airframe.rotors.iter().map(|r| r.u_max())),
    };
    match solve_lp(&lp) {
        Ok(Outcome::Optimal { objective, .. }) => (-objective).max(0.0),
        Ok(Outcome::Infeasible) => 0.0,
        Err(_) => all_rotors_upward_thrust(airframe, b),
    }
}

/// Upward thrust (`-Fz`) with every rotor at `omega_max`, N: an upper bound on
/// [`max_upward_thrust`].
pub fn all_rotors_upward_thrust(airframe: &Airframe, b: &DMatrix<f64>) -> f64 {
    airframe
        .rotors
        .iter()
        .enumerate()
        .map(|(i, r)| -b[(FZ, i)] * r.u_max())
        .sum()
}

/// `min < 0 < max` on every axis, with bounds near zero (relative to the nominal range of the axis)
/// counted as zero.
pub fn is_controllable(candidate: Option<&Authority>, nominal: Option<&Authority>) -> bool {
    let (Some(candidate), Some(nominal)) = (candidate, nominal) else {
        return false;
    };
    candidate
        .axes()
        .iter()
        .zip(nominal.axes())
        .all(|(c, n)| two_sided(c, &n))
}

/// `min < 0 < max` for the range `c`, bounds within [`CONTROLLABILITY_TOLERANCE`] of the
/// nominal range `n` counted as zero: the one test both the controllable and the yaw-free
/// verdicts use.
fn two_sided(c: &[f64; 2], n: &[f64; 2]) -> bool {
    let tolerance = CONTROLLABILITY_TOLERANCE * (n[1] - n[0]).abs().max(f64::MIN_POSITIVE);
    c[0] < -tolerance && c[1] > tolerance
}

/// Runs the whole analysis.
pub fn analyse(airframe: &Airframe) -> Result<Analysis, AnalysisError> {
    let b = effectiveness(&airframe.rotors);
    if !crate::effectiveness::is_computable(&b, &airframe.rotors)
        || !airframe.body.weight().is_finite()
    {
        return Err(AnalysisError::NotComputable);
    }
    let weight = airframe.body.weight();
    let (u, exact) = minimum_norm_solution(&b, &hover_wrench(airframe));
    let within = within_speed_limits(
        &u,
        airframe.rotors.iter().map(|r| (r.omega_min, r.omega_max)),
    );
    let omega: Vec<f64> = u.iter().map(|&u| u.max(0.0).sqrt()).collect();
    let max_thrust = max_upward_thrust(airframe, &b);
    let nominal = authority(airframe, &b, &[])?;
    let failures = (0..airframe.rotor_count())
        .map(|i| {
            let decided = authority(airframe, &b, &[i]).and_then(|a| {
                let controllable = is_controllable(a.as_ref(), nominal.as_ref());
                // Only a failure that loses yaw needs the yaw-free roll and pitch LPs.
                let yaw_free = if controllable {
                    None
                } else {
                    roll_pitch_authority_yaw_free(airframe, &b, &[i])?
                };
                Ok((a, controllable, yaw_free))
            });
            (i, decided)
        })
        .map(|(i, decided)| match decided {
            Ok((a, controllable, yaw_free)) => Failure {
                rotor: i + 1,
                controllable,
                verdict: verdict(a.as_ref(), yaw_free.as_ref(), nominal.as_ref()),
                authority: a,
                undetermined: None,
            },
            // A failure case the solver cannot decide is reported as such, never as a crash of
            // the whole analysis of a valid airframe.
            Err(e) => Failure {
                rotor: i + 1,
                controllable: false,
                verdict: Verdict::CannotHover,
                authority: None,
                undetermined: Some(e.to_string()),
            },
        })
        .collect::<Vec<_>>();
    let hover = Hover {
        thrust_fraction: airframe
            .rotors
            .iter()
            .zip(u.iter())
            .map(|(r, &u)| u / r.u_max())
            .collect(),
        speed_fraction: airframe
            .rotors
            .iter()
            .zip(omega.iter())
            .map(|(r, &w)| w / r.omega_max)
            .collect(),
        omega,
        u: u.iter().copied().collect(),
        feasible: exact && within,
        feasible_within_limits: nominal.is_some(),
        thrust_to_weight: max_thrust / weight,
    };
    Ok(Analysis {
        name: airframe.name.clone(),
        rotor_count: airframe.rotor_count(),
        effectiveness: (0..6).map(|r| b.row(r).iter().copied().collect()).collect(),
        rank: rank(&b),
        weight_n: weight,
        max_thrust_n: max_thrust,
        hover,
        authority: nominal,
        failures,
    })
}
