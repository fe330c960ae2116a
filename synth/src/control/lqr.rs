//! Discrete LQR: the algebraic Riccati equation solved by the structure-preserving doubling
//! algorithm, its residual and closed-loop eigenvalues checked; the wrench-input hover design
//! the runtime's LQR law uses; and Bryson-rule weights for any linearisation.

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use super::chain::{Discrete, Margins};
use crate::allocation::embedded::EmbeddedTables;
use crate::allocation::{AllocationProblem, AllocationSettings};
use crate::linearize::{Linearization, RotorDynamics, discretize, hover, jacobians};
use crate::model::Model;
use crate::spec::Airframe;

/// Largest accepted relative Riccati residual `|P - Ric(P)| / |P|`.
pub const MAX_RESIDUAL: f64 = 1e-8;

/// Why LQR failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqrError {
    /// The iteration did not converge (the pair is not stabilisable or detectable).
    #[error(
        "the Riccati equation has no stabilising solution (doubling did not converge in {0} steps)"
    )]
    NoConvergence(usize),
    /// A matrix to invert was singular.
    #[error("a matrix in the Riccati iteration is singular")]
    Singular,
    /// The solution does not satisfy the equation to [`MAX_RESIDUAL`].
    #[error("the Riccati residual is {0:.2e}, expected below {MAX_RESIDUAL:.0e}")]
    Residual(f64),
    /// `A - B K` has an eigenvalue on or outside the unit circle.
    #[error("the closed loop A - B K has an eigenvalue of magnitude {0:.6}, expected below 1")]
    Unstable(f64),
    /// No hover trim to linearise about.
    #[error("no hover trim within the speed limits to linearise about")]
    NoTrim,
    /// The allocator's tables, which map the wrench to rotor speeds, cannot be computed.
    #[error("{0}")]
    Allocation(#[from] crate::allocation::embedded::TablesError),
}

/// A solved LQR problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Lqr {
    /// Riccati solution.
    pub p: DMatrix<f64>,
    /// Gain, `u = -K x`.
    pub k: DMatrix<f64>,
    /// Relative residual of the Riccati equation.
    pub residual: f64,
    /// Eigenvalues of `A - B K`, largest magnitude first.
    pub poles: Vec<Complex<f64>>,
}

fn riccati_map(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let s = r + b.transpose() * p * b;
    let k = s.lu().solve(&(b.transpose() * p * a))?;
    let next = q + a.transpose() * p * a - a.transpose() * p * b * &k;
    Some((next, k))
}

/// Solves `P = Q + A'PA - A'PB (R + B'PB)^-1 B'PA` and returns the stabilising LQR gain.
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Lqr, LqrError> {
    let n = a.nrows();
    let r_inv = r.clone().try_inverse().ok_or(LqrError::Singular)?;
    // Doubling: A_k, G_k -> B R^-1 B' summed over the horizon, H_k -> P.
    let mut ak = a.clone();
    let mut g = b * &r_inv * b.transpose();
    let mut h = q.clone();
    let identity = DMatrix::<f64>::identity(n, n);
    let steps = 60;
    let mut converged = false;
    for _ in 0..steps {
        let w = (&identity + &g * &h)
            .try_inverse()
            .ok_or(LqrError::Singular)?;
        let a_next = &ak * &w * &ak;
        let g_next = &g + &ak * &w * &g * ak.transpose();
        let h_next = &h + ak.transpose() * &h * &w * &ak;
        let change = (&h_next - &h).norm() / h_next.norm().max(f64::MIN_POSITIVE);
        ak = a_next;
        g = g_next;
        h = h_next;
        if change < 1e-14 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(LqrError::NoConvergence(steps));
    }
    let p = (&h + h.transpose()) * 0.5;
    let (next, k) = riccati_map(a, b, q, r, &p).ok_or(LqrError::Singular)?;
    let residual = (&next - &p).norm() / p.norm().max(f64::MIN_POSITIVE);
    // A NaN residual fails too.
    if residual.is_nan() || residual >= MAX_RESIDUAL {
        return Err(LqrError::Residual(residual));
    }
    let closed = a - b * &k;
    let poles = super::chain::eigenvalues(&closed).ok_or(LqrError::Unstable(f64::INFINITY))?;
    if let Some(worst) = poles.first().filter(|p| p.norm() >= 1.0) {
        return Err(LqrError::Unstable(worst.norm()));
    }
    Ok(Lqr {
        p,
        k,
        residual,
        poles,
    })
}

/// Bryson's rule: weight `1 / max^2` for a variable allowed to reach `max`.
pub fn bryson(max: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_iterator(
        max.len(),
        max.iter().map(|m| 1.0 / (m * m).max(f64::MIN_POSITIVE)),
    ))
}

/// Largest acceptable excursion of each of the 12 rigid-body error states: position 0.1 m,
/// velocity 0.5 m/s, roll and pitch 0.1 rad, yaw 0.2 rad, roll and pitch rate 1 rad/s, yaw
/// rate 2 rad/s.
pub const STATE_SCALE: [f64; 12] = [0.1, 0.1, 0.1, 0.5, 0.5, 0.5, 0.1, 0.1, 0.2, 1.0, 1.0, 2.0];

/// Q, R and K (`u = -K x`) for a printed linearisation: [`STATE_SCALE`] on the rigid-body
/// states, 20 % of each rotor's speed range on rotor speed states and 30 % on inputs.
pub fn for_linearization(
    lin: &Linearization,
    airframe: &Airframe,
) -> (DMatrix<f64>, DMatrix<f64>, Result<Lqr, LqrError>) {
    let range: Vec<f64> = airframe
        .rotors
        .iter()
        .map(|r| r.omega_max - r.omega_min)
        .collect();
    let mut state = STATE_SCALE.to_vec();
    if lin.states.len() > 12 {
        state.extend(range.iter().map(|w| 0.2 * w));
    }
    let q = bryson(&state);
    let r = bryson(&range.iter().map(|w| 0.3 * w).collect::<Vec<_>>());
    let result = lqr(&lin.a, &lin.b, &q, &r);
    (q, r, result)
}

/// The runtime's LQR law for an airframe: feedback from the 12-state hover error and the
/// controller's own actuator states (estimated produced wrench, last command) to the wrench.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WrenchLqr {
    /// Diagonal of Q on the error states `x y z vx vy vz roll pitch yaw p q r` (the actuator
    /// states carry no weight).
    pub q: Vec<f64>,
    /// Diagonal of R (wrench `Fx Fy Fz Mx My Mz`; axes the rotors cannot make are left out).
    pub r: Vec<f64>,
    /// `K`, 6 rows (wrench) of 24: the 12 error states, the produced wrench (6), the wrench
    /// commanded last period (6).
    pub k: Vec<Vec<f64>>,
    /// Motor time constant of the design model, s.
    pub motor_time_constant_s: f64,
    /// `exp(-T / T_m)`.
    pub lag_decay: f64,
    /// Relative Riccati residual.
    pub residual: f64,
    /// Eigenvalues of the design model's closed loop, `[re, im]`, largest first.
    pub design_poles: Vec<[f64; 2]>,
    /// Largest closed-loop eigenvalue on the rotor-level model (each rotor's own lag, one period
    /// of delay); < 1 is stable.
    pub spectral_radius: f64,
    /// Loop-at-a-time margins on each wrench axis the rotors can make, opened at the actuator
    /// on that model, with [`WrenchLqr::velocity_observer`] in the loop.
    pub margins: Vec<(String, Margins)>,
    /// The velocity disturbance observer kept: the strongest of the tried bandwidths with which
    /// every margin above holds 45 deg / 6 dB and the loop is stable; `None` if none does or
    /// none was asked for.
    #[serde(skip)]
    pub velocity_observer: Option<VelocityObserverModel>,
    /// Largest position error the law acts on, m: `2 brake / lambda^2`, where the position feedback
    /// with the velocity feedback flies at the speed from which the braking acceleration stops
    /// within the error (`lambda` the steepest axis's position-to-velocity gain ratio, 1/s).
    pub max_position_error_m: f64,
}

/// Share of the hover torque authority each torque axis may use in the LQR's R (Bryson).
const TORQUE_SHARE: f64 = 0.2;

/// The flown law's position and velocity excursions as a share of [`STATE_SCALE`]'s (0.025 m,
/// 0.125 m/s). Measured on hexa_x_lqr with the velocity observer, `--truth-aero typical`: at
/// 1 the circle's largest error was 0.114 m, at 0.5 0.063 m, at 0.25 0.036 m (helix 0.012 ->
/// 0.003 m); the step's overshoot that the tighter weights bring is what
/// [`WrenchLqr::max_position_error_m`] takes away. The default: the acceptance search tries
/// tighter shares where this one fails (`synth::acceptance::LQR_TRACKING_SHARES`, through
/// `Tuning::lqr_tracking_share`).
pub const DEFAULT_TRACKING_SHARE: f64 = 0.25;

/// [`STATE_SCALE`] with position and velocity scaled by `share`.
fn tracking_scale(share: f64) -> [f64; 12] {
    let mut scale = STATE_SCALE;
    for s in scale.iter_mut().take(6) {
        *s *= share;
    }
    scale
}

/// The velocity disturbance observer as the LQR's analysis models it (the runtime's
/// `observer` module, linear inside its boundary layer, on the world velocity, its model
/// the produced force through the motor lag, the tilt's share of the thrust and, when the
/// spec's drag is fed forward, the drag).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityObserverModel {
    /// Bandwidth, rad/s.
    pub bandwidth_rad_s: f64,
    /// Prediction horizon of its feedforward, s.
    pub lead_s: f64,
    /// Per period, the share of the way the modelled force moves to the produced one.
    pub model_lag: f64,
    /// Whether the modelled drag is in its model (the drag feedforward is on).
    pub drag_in_model: bool,
}

/// Designs the wrench LQR at `period` on the hover model with the motor lag (as a first-order
/// lag on the wrench) and the computation delay, and verifies it on the rotor-level model.
/// `tracking_share` scales the position and velocity excursions of Bryson's rule
/// ([`DEFAULT_TRACKING_SHARE`]: 0.025 m and 0.125 m/s); smaller is tighter.
pub fn wrench_lqr(
    airframe: &Airframe,
    period: f64,
    observer: Option<VelocityObserverModel>,
    brake_m_s2: f64,
    tracking_share: f64,
) -> Result<WrenchLqr, LqrError> {
    let model = Model::from_airframe(airframe);
    let op = hover(&model).map_err(|_| LqrError::NoTrim)?;
    let n = model.rotor_count();
    let tables = EmbeddedTables::new(&AllocationProblem::new(
        airframe,
        AllocationSettings::from_spec(airframe),
    ))?;
    // Wrench -> rotor speed deviation through the allocator's unconstrained gain at hover.
    let s = DMatrix::from_fn(n, 6, |i, j| {
        tables.wrench_gain[i][j] / (2.0 * op.state.rotor_speed[i].max(1e-9))
    });
    let ctl: Vec<usize> = (0..6)
        .filter(|&j| (0..n).any(|i| s[(i, j)] != 0.0))
        .collect();
    let m = ctl.len();
    let tau = airframe
        .rotors
        .iter()
        .map(|r| r.time_constant)
        .fold(1e-6, f64::max);

    // Design model: [x (12), f (m) produced wrench] with f' = (d - f) / tau, then the delay
    // d' = command.
    let (a_c, b_c) = jacobians(&model, &op, RotorDynamics::Reduced);
    let b_v = (&b_c * &s).select_columns(ctl.iter());
    let mut a_aug = DMatrix::zeros(12 + m, 12 + m);
    a_aug.view_mut((0, 0), (12, 12)).copy_from(&a_c);
    a_aug.view_mut((0, 12), (12, m)).copy_from(&b_v);
    let mut b_aug = DMatrix::zeros(12 + m, m);
    for i in 0..m {
        a_aug[(12 + i, 12 + i)] = -1.0 / tau;
        b_aug[(12 + i, i)] = 1.0 / tau;
    }
    let (ad, bd) = discretize(&a_aug, &b_aug, period);
    let nz = 12 + 2 * m;
    let mut az = DMatrix::zeros(nz, nz);
    az.view_mut((0, 0), (12 + m, 12 + m)).copy_from(&ad);
    az.view_mut((0, 12 + m), (12 + m, m)).copy_from(&bd);
    let mut bz = DMatrix::zeros(nz, m);
    for i in 0..m {
        bz[(12 + m + i, i)] = 1.0;
    }

    let weight = airframe.body.weight();
    let authority =
        crate::analysis::authority(airframe, &crate::effectiveness(&airframe.rotors), &[])
            .ok()
            .flatten()
            .map_or([weight * 0.05; 3], |a| {
                a.axes().map(|[lo, hi]| lo.abs().min(hi.abs()))
            });
    let wrench_scale = [
        0.2 * weight,
        0.2 * weight,
        0.3 * weight,
        TORQUE_SHARE * authority[0],
        TORQUE_SHARE * authority[1],
        TORQUE_SHARE * authority[2],
    ];
    let mut q = DMatrix::zeros(nz, nz);
    q.view_mut((0, 0), (12, 12))
        .copy_from(&bryson(&tracking_scale(tracking_share)));
    let r = bryson(&ctl.iter().map(|&j| wrench_scale[j]).collect::<Vec<_>>());
    let solved = lqr(&az, &bz, &q, &r)?;
    // Into the runtime's layout: rows and actuator columns per wrench axis.
    let mut k = DMatrix::zeros(6, 24);
    for (row, &j) in ctl.iter().enumerate() {
        for c in 0..12 {
            k[(j, c)] = solved.k[(row, c)];
        }
        for (col, &jj) in ctl.iter().enumerate() {
            k[(j, 12 + jj)] = solved.k[(row, 12 + col)];
            k[(j, 18 + jj)] = solved.k[(row, 12 + m + col)];
        }
    }
    let decay = (-period / tau).exp();

    // The rotor-level model the design is verified on, with the tilt's and the drag's share
    // of the translational acceleration the velocity observer's model explains.
    let (a_l, b_l) = jacobians(&model, &op, RotorDynamics::Lagged);
    let (al, bl) = discretize(&a_l, &b_l, period);
    let verification = Verification {
        al,
        bl,
        s,
        k,
        n,
        decay,
        period,
        mass: airframe.body.mass,
        tilt: a_c.view((3, 6), (3, 3)).into_owned(),
        drag: a_c.view((3, 3), (3, 3)).into_owned(),
    };
    // The observer at each strength in turn, then none: the first whose loops all keep the
    // margins and whose closed loop is stable.
    let candidates = observer.into_iter().flat_map(|o| {
        OBSERVER_STRENGTHS
            .iter()
            .map(move |f| VelocityObserverModel {
                bandwidth_rad_s: f * o.bandwidth_rad_s,
                ..o
            })
    });
    let mut chosen = None;
    let mut analysis = None;
    for o in candidates {
        let (radius, margins) = verification.analyse(&ctl, Some(&o));
        let keeps = radius < 1.0
            && margins.iter().all(|(_, m)| {
                m.meet(
                    super::design::MIN_PHASE_MARGIN_DEG,
                    super::design::MIN_GAIN_MARGIN_DB,
                )
            });
        if keeps {
            chosen = Some(o);
            analysis = Some((radius, margins));
            break;
        }
    }
    let (spectral_radius, margins) = analysis.unwrap_or_else(|| verification.analyse(&ctl, None));
    let max_position_error_m = position_error_limit(&verification.k, brake_m_s2);
    let k = verification.k;
    Ok(WrenchLqr {
        q: tracking_scale(tracking_share)
            .iter()
            .map(|m| 1.0 / (m * m))
            .collect(),
        r: ctl.iter().map(|&j| 1.0 / wrench_scale[j].powi(2)).collect(),
        k: (0..6).map(|i| k.row(i).iter().copied().collect()).collect(),
        motor_time_constant_s: tau,
        lag_decay: decay,
        residual: solved.residual,
        design_poles: solved.poles.iter().map(|p| [p.re, p.im]).collect(),
        spectral_radius,
        margins,
        velocity_observer: chosen,
        max_position_error_m,
    })
}

/// The observer's bandwidth factors tried in turn (as the cascade's fallbacks).
const OBSERVER_STRENGTHS: [f64; 4] = [1.0, 0.7, 0.5, 0.25];

/// The position error (m) beyond which the law stops asking for more: where the position
/// feedback alone, with the velocity feedback, would fly at the speed from which `brake`
/// (m/s^2) stops within the error, `2 brake / lambda^2` for the steepest of the three axes'
/// ratio `lambda` of position to velocity gain (1/s, read on the wrench row that weighs each
/// axis's position most). Infinite when no row weighs a position or `brake` is not positive.
fn position_error_limit(k: &DMatrix<f64>, brake: f64) -> f64 {
    let mut limit = f64::INFINITY;
    for axis in 0..3 {
        let row = (0..6).max_by(|&a, &b| k[(a, axis)].abs().total_cmp(&k[(b, axis)].abs()));
        let Some(row) = row else { continue };
        let (kp, kv) = (k[(row, axis)].abs(), k[(row, axis + 3)].abs());
        if kp > 0.0 && kv > 0.0 && brake > 0.0 {
            let lambda = kp / kv;
            limit = limit.min(2.0 * brake / (lambda * lambda));
        }
    }
    limit
}

/// The closed loop on the rotor-level model, for the margins and the spectral radius.
struct Verification {
    al: DMatrix<f64>,
    bl: DMatrix<f64>,
    /// Wrench to rotor-speed deviation.
    s: DMatrix<f64>,
    /// The runtime's K, 6 x 24.
    k: DMatrix<f64>,
    n: usize,
    decay: f64,
    period: f64,
    mass: f64,
    /// Translational acceleration per attitude error (the thrust's tilt), world, 3 x 3.
    tilt: DMatrix<f64>,
    /// Translational acceleration per velocity (the modelled drag), 3 x 3.
    drag: DMatrix<f64>,
}

impl Verification {
    /// Spectral radius of the closed loop and the margins opened at each wrench axis in
    /// `ctl`, with `observer` (or none) in the loop.
    ///
    /// State: rigid 12, rotor speeds n, delayed rotor commands n, the law's produced-wrench
    /// estimate 6 and last command 6, then with the observer its modelled force 3 and its
    /// state, estimate and filtered slew per axis (9).
    fn analyse(
        &self,
        ctl: &[usize],
        observer: Option<&VelocityObserverModel>,
    ) -> (f64, Vec<(String, Margins)>) {
        let n = self.n;
        let base = 12 + 2 * n + 12;
        let nx = base + if observer.is_some() { 12 } else { 0 };
        let step = |x: &DVector<f64>, open: Option<usize>, input: f64| {
            let mut next = DVector::zeros(nx);
            // The observer first, as the runtime runs it before the law: its force model
            // moves towards the wrench produced last period, then it reads the velocity.
            let mut disturbance = [0.0; 3];
            if let Some(o) = observer {
                let last = x.rows(12 + 2 * n + 6, 3);
                let modelled = base;
                let lag = o.model_lag.clamp(0.0, 1.0);
                for i in 0..3 {
                    next[modelled + i] = x[modelled + i] + lag * (last[i] - x[modelled + i]);
                }
                for i in 0..3 {
                    let mut rate = next[modelled + i] / self.mass;
                    for j in 0..3 {
                        rate += self.tilt[(i, j)] * x[6 + j];
                        if o.drag_in_model {
                            rate += self.drag[(i, j)] * x[3 + j];
                        }
                    }
                    let at = base + 3 + 3 * i;
                    disturbance[i] = super::chain::observe(
                        &mut next,
                        x,
                        (at, at + 1, at + 2),
                        x[3 + i],
                        rate,
                        o.bandwidth_rad_s,
                        o.lead_s,
                        self.period,
                    );
                }
            }
            // The reference cancels the estimate: the thrust vector tilted by the
            // acceleration it must add (through the plant's own tilt coupling) and its
            // thrust changed by it.
            let mut reference_tilt = [0.0; 3];
            for (i, j) in [(0usize, 1usize), (1, 0)] {
                let coupling = self.tilt[(i, j)];
                if coupling.abs() > 1e-9 {
                    reference_tilt[j] = -disturbance[i] / coupling;
                }
            }
            let mut z = DVector::zeros(24);
            z.rows_mut(0, 12).copy_from(&x.rows(0, 12));
            for j in 0..3 {
                z[6 + j] -= reference_tilt[j];
            }
            z.rows_mut(12, 12).copy_from(&x.rows(12 + 2 * n, 12));
            let mut wrench = -(&self.k * &z);
            wrench[2] -= self.mass * disturbance[2];
            let mut opened = 0.0;
            if let Some(j) = open {
                opened = wrench[j];
                wrench[j] = input;
            }
            let command = &self.s * &wrench;
            let plant = x.rows(0, 12 + n).into_owned();
            let delayed = x.rows(12 + n, n).into_owned();
            let produced = x.rows(12 + 2 * n, 6).into_owned();
            let last = x.rows(12 + 2 * n + 6, 6).into_owned();
            next.rows_mut(0, 12 + n)
                .copy_from(&(&self.al * plant + &self.bl * delayed));
            next.rows_mut(12 + n, n).copy_from(&command);
            next.rows_mut(12 + 2 * n, 6)
                .copy_from(&(produced * self.decay + last * (1.0 - self.decay)));
            next.rows_mut(12 + 2 * n + 6, 6).copy_from(&wrench);
            (next, opened)
        };
        let system = |open: Option<usize>| Discrete::from_step(nx, |x, input| step(x, open, input));
        let spectral_radius = super::chain::eigenvalues(&system(None).a)
            .and_then(|p| p.first().map(|p| p.norm()))
            .unwrap_or(f64::INFINITY);
        let names = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"];
        let margins = ctl
            .iter()
            .map(|&j| (names[j].to_string(), system(Some(j)).margins(self.period)))
            .collect();
        (spectral_radius, margins)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integrator_lqr_matches_the_scalar_riccati_solution() {
        // x' = x + u (scalar, A = 1, B = 1, Q = 1, R = 1): P = (1 + sqrt 5) / 2, K = P / (1 + P).
        let one = DMatrix::from_element(1, 1, 1.0);
        let l = lqr(&one, &one, &one, &one).expect("solvable");
        let p = (1.0 + 5f64.sqrt()) / 2.0;
        assert!((l.p[(0, 0)] - p).abs() < 1e-12, "{}", l.p);
        assert!((l.k[(0, 0)] - p / (1.0 + p)).abs() < 1e-12);
        assert!(l.residual < 1e-12);
        assert!(l.poles[0].norm() < 1.0);
    }

    #[test]
    fn an_uncontrollable_unstable_mode_is_refused() {
        let a = DMatrix::from_row_slice(2, 2, &[1.1, 0.0, 0.0, 0.5]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::identity(1, 1);
        assert!(lqr(&a, &b, &q, &r).is_err());
    }
}
