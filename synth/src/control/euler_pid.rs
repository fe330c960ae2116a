//! Gains for seed 001's controller (`synthesis = "euler_pid"`,
//! `rotorgen_runtime::control::euler_pid`), derived from the airframe's cascade design by the
//! loop analysis.
//!
//! - Attitude: a PID on the angle with its derivative on the gyro, `U = Kp e + Ki int(e) - Kd
//!   w`, is exactly the cascade's attitude P `ka` around a rate PI (`kp_r`, `ki_r`) with no
//!   rate derivative: `Kd = kp_r`, `Kp = kp_r ka + ki_r`, `Ki = ki_r ka`. The cascade's own
//!   rate derivative (which leads the motors' lag) has no place in the seed's law, so its gains
//!   are scaled down together (`kp_r` and `ka` by `s`, `ki_r` by `s^2`) until the rate and
//!   attitude loops without it keep the margins (`seed_fit`).
//! - Position: the cascade's position P `kp` around its velocity PI (`kv`, `ki`) is the PID
//!   `a = kv kp e + kv e' + ki int(e' + kp e)` (the runtime's form, without a setpoint kick);
//!   the horizontal loops are slowed by one factor until the tilt
//!   chains keep the margins over the slower attitude loop; the vertical keeps its design.
//! - No observers (the seed has none): the PIDs' integrals answer steady disturbances.

use serde::Serialize;

use super::chain::{Chain, Level};
use super::design::{ChainReport, Limits, PositionDesign, largest_fitting};
use super::seed_fit::{ATTITUDE_RESERVE_DEG, keeps_margins, outer_factor, slowed_outer};

/// The law's gains, in the runtime's units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EulerPidDesign {
    /// Position P per world axis (x, y, z), 1/s^2.
    pub position_kp: [f64; 3],
    /// Position I per world axis, on `int(e' + w e)`, 1/s^2.
    pub position_ki: [f64; 3],
    /// The integral's position weight `w`, 1/s.
    pub integral_weight: [f64; 3],
    /// Position D per world axis, 1/s.
    pub position_kd: [f64; 3],
    /// Bound on the position integral term, m/s^2.
    pub max_position_integral: f64,
    /// Attitude P per Euler angle, N m/rad.
    pub attitude_kp: [f64; 3],
    /// Attitude I per Euler angle, N m/(rad s).
    pub attitude_ki: [f64; 3],
    /// Attitude D per body axis, N m s/rad.
    pub attitude_kd: [f64; 3],
    /// Bound on each attitude integral term, N m.
    pub max_attitude_integral: [f64; 3],
    /// The smallest share, over the body axes, of the cascade's attitude and rate gains kept.
    pub attitude_scale: f64,
    /// The factor the horizontal position loops were slowed by against the cascade's.
    pub position_scale: f64,
    /// Worst phase margin over the chains, deg.
    pub phase_margin_deg: f64,
    /// Worst gain margin over the chains, dB.
    pub gain_margin_db: f64,
}

/// Whether the fitted law keeps the cascade's integrals (seed 001) or has none (seed 003's
/// fuzzy controllers, which are PD laws near zero).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrals {
    /// Rate and velocity integrals kept (scaled with their loops).
    Kept,
    /// No integral anywhere: the linearised loops are P around P.
    None,
}

/// `chain` without its rate and velocity integrals when `integrals` says so.
fn without_integrals(chain: &Chain, integrals: Integrals) -> Chain {
    let mut out = *chain;
    if integrals == Integrals::None {
        out.gains.rate_ki = 0.0;
        out.gains.velocity_ki = 0.0;
    }
    out
}

/// `chain` with its attitude and rate gains scaled by `s` (the rate integral by `s^2`), no rate
/// derivative and no rate observer, and its position loops slowed by `outer`; without the
/// integrals when `integrals` says so.
fn linearised(chain: &Chain, s: f64, outer: f64, integrals: Integrals) -> Chain {
    let mut out = slowed_outer(chain, outer);
    out = without_integrals(&out, integrals);
    out.gains.rate_kp *= s;
    out.gains.rate_ki *= s * s;
    out.gains.rate_kd = 0.0;
    out.gains.attitude_kp *= s;
    out.gains.rate_observer_rad_s = 0.0;
    out
}

/// The law for an airframe whose cascade design has `chains` (roll, pitch, yaw, vertical),
/// `position` loops and `limits`. `Err` names what cannot be met.
pub fn design(
    chains: &[ChainReport],
    position: &PositionDesign,
    limits: &Limits,
) -> Result<EulerPidDesign, String> {
    fitted(chains, position, limits, Integrals::Kept, "PID")
}

/// The per-axis laws fitted to the cascade's chains as [`design`] describes, with or without
/// the `integrals` (`law` names the loops in errors: "PID", "PD").
pub fn fitted(
    chains: &[ChainReport],
    position: &PositionDesign,
    limits: &Limits,
    integrals: Integrals,
    law: &str,
) -> Result<EulerPidDesign, String> {
    let [roll, pitch, yaw, vertical] = match chains {
        [r, p, y, v, ..] => [r, p, y, v],
        _ => return Err("the design has no roll, pitch, yaw and vertical chains".into()),
    };
    let mut scale = [0.0; 3];
    for (k, c) in [roll, pitch, yaw].into_iter().enumerate() {
        let fits = |s: f64| {
            keeps_margins(
                &[linearised(&c.chain, s, 1.0, integrals)],
                Level::Attitude,
                ATTITUDE_RESERVE_DEG,
            )
            .0
        };
        scale[k] = largest_fitting(1.0, 0.02, fits).ok_or_else(|| {
            format!(
                "no scaling of the {} {law} keeps 45 deg of phase margin and 6 dB of gain margin",
                c.name
            )
        })?;
    }
    let outer = outer_factor(
        |q| {
            vec![
                linearised(&roll.chain, scale[0], q, integrals),
                linearised(&pitch.chain, scale[1], q, integrals),
            ]
        },
        &without_integrals(&vertical.chain, integrals),
    )?;
    let (mut phase_margin_deg, mut gain_margin_db) = (f64::INFINITY, f64::INFINITY);
    let mut attitude_kp = [0.0; 3];
    let mut attitude_ki = [0.0; 3];
    let mut attitude_kd = [0.0; 3];
    for (k, c) in [roll, pitch, yaw].into_iter().enumerate() {
        let l = linearised(&c.chain, scale[k], outer, integrals);
        let (_, pm, gm) = keeps_margins(std::slice::from_ref(&l), l.outermost(), 0.0);
        phase_margin_deg = phase_margin_deg.min(pm);
        gain_margin_db = gain_margin_db.min(gm);
        let g = l.gains;
        attitude_kd[k] = g.rate_kp;
        attitude_kp[k] = g.rate_kp * g.attitude_kp + g.rate_ki;
        attitude_ki[k] = g.rate_ki * g.attitude_kp;
    }
    let mut position_kp = [0.0; 3];
    let mut position_ki = [0.0; 3];
    let mut position_kd = [0.0; 3];
    let mut integral_weight = [0.0; 3];
    for axis in 0..3 {
        let q = if axis < 2 { outer } else { 1.0 };
        let (kp, kv, ki) = (
            q * position.kp[axis],
            q * position.kv[axis],
            match integrals {
                Integrals::Kept => q * q * position.ki[axis],
                Integrals::None => 0.0,
            },
        );
        position_kp[axis] = kv * kp;
        position_kd[axis] = kv;
        position_ki[axis] = ki;
        integral_weight[axis] = kp;
    }
    Ok(EulerPidDesign {
        position_kp,
        position_ki,
        integral_weight,
        position_kd,
        max_position_integral: position.max_integral,
        attitude_kp,
        attitude_ki,
        attitude_kd,
        max_attitude_integral: limits.max_torque_nm.map(|t| (0.3 * t).min(1.0e6)),
        attitude_scale: scale.iter().copied().fold(f64::INFINITY, f64::min),
        position_scale: outer,
        phase_margin_deg,
        gain_margin_db,
    })
}
