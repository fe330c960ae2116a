//! Gains for seed 004's controller (`synthesis = "backstepping"`,
//! `rotorgen_runtime::control::backstepping`), derived from the airframe's cascade design.
//!
//! - Position: the seed's PID on the sliding surface `r = e' + Lambda e` closes each axis as
//!   `(s + Lambda)(s^2 + k_r s + k_i)`. The gains factor the designed cascade's own
//!   characteristic polynomial `s^3 + k_v s^2 + (k_v k_p + k_i') s + k_i' k_p` (velocity PI
//!   `k_v`, `k_i'` around position P `k_p`): `Lambda` is its real root, so the surface law has
//!   the closed-loop poles, and the margins, the cascade was designed to.
//! - Attitude: the seed's `C_xi = 2 + 15` and `C_Omega = 5 + 45` (its `C + tau`, 1/s), scaled
//!   per axis by the airframe's authority: `C_Omega` becomes the axis's designed rate-loop
//!   crossover (which the motor lag and the loop rate bound) and `C_xi` keeps the seed's ratio
//!   `17 / 50`. The inertia enters through the law's `J`. Linearised about hover, the law is
//!   a rate loop `J (C_Omega + d C_xi)` around an attitude P `(C_Omega C_xi + 1) / (C_Omega +
//!   d C_xi)`, with `d = 1` when the differentiator's `Omega_d'` is exact and 0 when it is
//!   absent; both are checked on the chains (motor lag, delay, observer and the outer loops)
//!   for 45 deg and 6 dB, and both gains shrink together until they hold.
//! - The differentiator keeps the seed's `R` gains; `kappa` is the seed's 0.01 s or 30 base
//!   periods, whichever is longer (see `Differentiator::update`).

use serde::Serialize;

use super::chain::{Chain, ChainKind, Level};
use super::design::{ChainReport, Limits, PositionDesign, largest_fitting};
use super::seed_fit::{ATTITUDE_RESERVE_DEG, keeps_margins, outer_factor, slowed_outer};

/// Seed 004's `C_xi + tau_xi`, 1/s.
pub const SEED_C_ATTITUDE: f64 = 2.0 + 15.0;
/// Seed 004's `C_Omega + tau_Omega`, 1/s.
pub const SEED_C_RATE: f64 = 5.0 + 45.0;
/// Seed 004's RCND gains `R11, R21, R12, R22`.
pub const SEED_R: [f64; 4] = [4.0, 1.5, 0.5, 0.5];
/// Seed 004's `kappa` on roll, s.
pub const SEED_KAPPA_S: f64 = 0.01;
/// The differentiator's `kappa` in base periods, at least.
pub const KAPPA_PERIODS: f64 = 30.0;

/// The law's gains, in the runtime's units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BacksteppingDesign {
    /// Surface `Lambda` per world axis (x, y, z), 1/s.
    pub lambda: [f64; 3],
    /// `k_r = K_r / m` per world axis, 1/s.
    pub kr: [f64; 3],
    /// `k_i = K_i / m` per world axis, 1/s^2.
    pub ki: [f64; 3],
    /// Bound on the integral term, m/s^2.
    pub max_integral: f64,
    /// `C_xi` per Euler angle, 1/s.
    pub c_attitude: [f64; 3],
    /// `C_Omega` per body axis, 1/s.
    pub c_rate: [f64; 3],
    /// Gain of the `W^T Z_xi` cross-coupling, 1/s^2.
    pub coupling: f64,
    /// The smallest share, over the body axes, of the authority-scaled seed gains kept for the
    /// margins (1: none given up).
    pub attitude_scale: f64,
    /// The factor the horizontal position loops were slowed by against the cascade's (1: not
    /// slowed).
    pub position_scale: f64,
    /// RCND `kappa`, s.
    pub kappa_s: f64,
    /// RCND `R11, R21, R12, R22`.
    pub r: [f64; 4],
    /// Bound on the derivative estimate, rad/s^2.
    pub max_derivative: f64,
    /// Worst phase margin over the attitude chains and both differentiator cases, deg.
    pub phase_margin_deg: f64,
    /// Worst gain margin likewise, dB.
    pub gain_margin_db: f64,
}

/// `(Lambda, k_r, k_i)` with `(s + Lambda)(s^2 + k_r s + k_i) = s^3 + kv s^2 + (kv kp + ki) s
/// + ki kp`, or `None` when no positive factorisation exists (an unstable or integral-free
/// loop). Bisection for the real root on `(0, kv)`, 200 halvings at most.
pub fn factor_position(kp: f64, kv: f64, ki: f64) -> Option<(f64, f64, f64)> {
    if !(kp > 0.0 && kv > 0.0 && ki > 0.0) {
        return None;
    }
    let f = |l: f64| ((l - kv) * l + kv * kp + ki) * l - ki * kp;
    let (mut lo, mut hi) = (0.0, kv);
    if f(hi) <= 0.0 {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
        if hi - lo <= 1e-14 * kv {
            break;
        }
    }
    let lambda = 0.5 * (lo + hi);
    let kr = kv - lambda;
    let k_i = ki * kp / lambda;
    (kr > 0.0 && k_i > 0.0).then_some((lambda, kr, k_i))
}

/// A chain with the linearised backstepping law in place of the cascade's attitude P and rate
/// PID, `d` the differentiator case (1 exact, 0 absent), its position loops slowed by `outer`
/// ([`slowed_outer`]).
fn linearised(chain: &Chain, gains: &AxisGains, outer: f64, d: f64) -> Chain {
    let inertia = match chain.kind {
        ChainKind::Tilt { inertia, .. } | ChainKind::Yaw { inertia, .. } => inertia,
        ChainKind::Vertical { .. } => 0.0,
    };
    let rate = gains.c_rate + d * gains.c_attitude;
    let mut out = slowed_outer(chain, outer);
    out.gains.rate_kp = inertia * rate;
    out.gains.rate_ki = 0.0;
    out.gains.rate_kd = 0.0;
    out.gains.attitude_kp = (gains.c_rate * gains.c_attitude + gains.coupling) / rate;
    out
}

/// One body axis's attitude gains.
#[derive(Debug, Clone, Copy)]
struct AxisGains {
    c_attitude: f64,
    c_rate: f64,
    coupling: f64,
}

/// The linearised law in both differentiator cases.
fn cases(chain: &Chain, gains: &AxisGains, outer: f64) -> Vec<Chain> {
    vec![
        linearised(chain, gains, outer, 0.0),
        linearised(chain, gains, outer, 1.0),
    ]
}

/// Rate-to-attitude ratios `C_Omega / C_xi` tried: the seed's first, then wider ones, which
/// leave the attitude loop more phase where the motor lag (which the seed's law does not
/// compensate) eats into the rate loop's.
const RATIOS: [f64; 4] = [SEED_C_RATE / SEED_C_ATTITUDE, 4.0, 6.0, 8.0];

/// The law for an airframe whose cascade design has `chains` (roll, pitch, yaw, vertical),
/// `position` loops and `limits`, `inertia` the principal moments (kg m^2) and `period` the
/// base period (s). `Err` names what cannot be met.
///
/// Per body axis, `C_Omega` starts at the axis's designed rate-loop crossover (the seed's 50
/// 1/s scaled to the airframe's authority) with `C_xi = C_Omega / ratio`; over the ratios tried (the seed's, 4, 6, 8) the
/// largest `C_xi` whose rate and attitude loops keep the margins (with
/// [`ATTITUDE_RESERVE_DEG`] to spare) wins (both gains shrunk
/// together until they do). The horizontal position loops are then slowed, by one factor, until
/// the whole tilt chains keep them too: the seed's attitude loop is slower than the cascade's.
pub fn design(
    chains: &[ChainReport],
    position: &PositionDesign,
    limits: &Limits,
    inertia: [f64; 3],
    period: f64,
) -> Result<BacksteppingDesign, String> {
    let [roll, pitch, yaw] = match chains {
        [r, p, y, ..] => [r, p, y],
        _ => return Err("the design has no roll, pitch and yaw chains".into()),
    };
    let coupling = 1.0;
    let mut axes = [AxisGains {
        c_attitude: 0.0,
        c_rate: 0.0,
        coupling,
    }; 3];
    let mut kept = [0.0; 3];
    for (k, c) in [roll, pitch, yaw].into_iter().enumerate() {
        let crossover = c
            .loops
            .first()
            .and_then(|l| l.bandwidth_hz)
            .map_or(0.0, |f| f * std::f64::consts::TAU);
        if !(crossover > 0.0 && crossover.is_finite()) {
            return Err(format!(
                "the {} rate loop of the cascade design has no crossover to scale from",
                c.name
            ));
        }
        let at = |ratio: f64, s: f64| AxisGains {
            c_attitude: s * crossover / ratio,
            c_rate: s * crossover,
            coupling,
        };
        let best = RATIOS
            .iter()
            .filter_map(|&ratio| {
                let fits = |s: f64| {
                    keeps_margins(
                        &cases(&c.chain, &at(ratio, s), 1.0),
                        Level::Attitude,
                        ATTITUDE_RESERVE_DEG,
                    )
                    .0
                };
                largest_fitting(1.0, 0.02, fits).map(|s| (at(ratio, s), s))
            })
            .max_by(|a, b| a.0.c_attitude.total_cmp(&b.0.c_attitude))
            .ok_or_else(|| {
                format!(
                    "no scaling of the seed's {} gains keeps 45 deg of phase margin and 6 dB of gain margin",
                    c.name
                )
            })?;
        axes[k] = best.0;
        kept[k] = best.1;
    }
    let vertical = chains
        .get(3)
        .ok_or_else(|| "the design has no vertical chain".to_string())?;
    let outer = outer_factor(
        |q| {
            [roll, pitch]
                .iter()
                .zip(&axes)
                .flat_map(|(c, g)| cases(&c.chain, g, q))
                .collect()
        },
        &vertical.chain,
    )?;
    let (mut phase_margin_deg, mut gain_margin_db) = (f64::INFINITY, f64::INFINITY);
    for (c, g) in [roll, pitch, yaw].iter().zip(&axes) {
        let (_, pm, gm) = keeps_margins(&cases(&c.chain, g, outer), c.chain.outermost(), 0.0);
        phase_margin_deg = phase_margin_deg.min(pm);
        gain_margin_db = gain_margin_db.min(gm);
    }
    let mut lambda = [0.0; 3];
    let mut kr = [0.0; 3];
    let mut ki = [0.0; 3];
    for axis in 0..3 {
        // The vertical loop does not ride on the attitude loop: it keeps its design.
        let q = if axis < 2 { outer } else { 1.0 };
        let (kp, kv, k_i) = (
            q * position.kp[axis],
            q * position.kv[axis],
            q * q * position.ki[axis],
        );
        let (l, r, i) = factor_position(kp, kv, k_i).ok_or_else(|| {
            format!(
                "the position loop on axis {} (kp {kp:.4}, kv {kv:.4}, ki {k_i:.4}) has no sliding-surface form",
                ["x", "y", "z"][axis]
            )
        })?;
        lambda[axis] = l;
        kr[axis] = r;
        ki[axis] = i;
    }
    let max_derivative = (0..3)
        .map(|k| limits.max_torque_nm[k] / inertia[k])
        .fold(0.0, f64::max)
        .min(1.0e6);
    Ok(BacksteppingDesign {
        lambda,
        kr,
        ki,
        max_integral: position.max_integral,
        c_attitude: axes.map(|a| a.c_attitude),
        c_rate: axes.map(|a| a.c_rate),
        coupling,
        attitude_scale: kept.iter().copied().fold(f64::INFINITY, f64::min),
        position_scale: outer,
        kappa_s: SEED_KAPPA_S.max(KAPPA_PERIODS * period),
        r: SEED_R,
        max_derivative,
        phase_margin_deg,
        gain_margin_db,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_surface_factors_the_cascade_polynomial() {
        let (kp, kv, ki) = (1.2, 4.0, 2.5);
        let (l, r, i) = factor_position(kp, kv, ki).expect("stable loop factors");
        // (s + l)(s^2 + r s + i) expanded against the cascade's coefficients.
        assert!((l + r - kv).abs() < 1e-9);
        assert!((l * r + i - (kv * kp + ki)).abs() < 1e-9);
        assert!((l * i - ki * kp).abs() < 1e-9);
        assert!(factor_position(kp, kv, 0.0).is_none());
        assert!(factor_position(kp, -1.0, ki).is_none());
    }
}
