//! Gains for seed 003's controllers (`synthesis = "fuzzy"`, `rotorgen_runtime::control::fuzzy`):
//! each Takagi-Sugeno-Kang controller's input scalings and nine consequents, derived from a PD
//! designed on the airframe.
//!
//! How the rule table matches the PD: the five membership functions of an input peak at `k s`
//! (`k = -2 .. 2`, `s` the input's scale) and sum to 1 everywhere, so the rules' weighted
//! average is the bilinear interpolation of the consequents `O_(i+j)` over the grid of peaks.
//! With `O_k = U sat(k / 2)` (`U` the output limit: `O_0 = 0`, `O_+-1 = +-U/2`, `O_+-2 .. O_+-4
//! = +-U`) and scales `s_e = U / (2 K_p)`, `s_d = U / (2 K_d)`, every cell whose corners have
//! `|i + j| <= 2` interpolates `U (i + j) / 2 = K_p e + K_d e'` exactly: the controller *is*
//! the PD within one scale of zero on both inputs (and along each input's axis out to two),
//! and beyond it the surface bends over to `+-U` and never past it. `U` is the largest
//! acceleration for x, y and altitude, the torque the rate loop may ask for about each axis
//! for roll, pitch and yaw.
//!
//! The PDs come from the cascade's design by the loop analysis, as seed 001's PIDs do
//! ([`super::euler_pid::fitted`]) but with no integral: attitude `U = K_p e - K_d w` is the
//! cascade's attitude P `ka` around a rate P `kp_r` (`K_d = kp_r`, `K_p = kp_r ka`), position
//! `a = kv kp e + kv e'` its position P around a velocity P; scaled until the linearised loops
//! keep 45 deg of phase margin and 6 dB of gain margin, which therefore hold for the fuzzy law
//! at small errors.

use serde::Serialize;

use super::design::{ChainReport, Limits, PositionDesign};
use super::euler_pid::{Integrals, fitted};

/// Consequents per controller, `O-4 .. O+4`.
pub const CONSEQUENTS: usize = 9;

/// One controller: the PD it matches and the tables that realise it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TskDesign {
    /// The matched PD's proportional gain, output units per input unit.
    pub kp: f64,
    /// The matched PD's derivative gain, output units per input unit per second.
    pub kd: f64,
    /// Output limit `U` (the consequent `O+4`), output units.
    pub limit: f64,
    /// Error between neighbouring membership peaks, input units.
    pub error_scale: f64,
    /// Error rate between neighbouring membership peaks, input units per second.
    pub rate_scale: f64,
    /// `O-4 .. O+4`, output units.
    pub consequents: [f64; CONSEQUENTS],
}

impl TskDesign {
    /// The controller that is the PD `kp e + kd e'` near zero and saturates at `limit` (the
    /// module's table); `Err` when a gain or the limit is not positive and finite.
    pub fn matching_pd(kp: f64, kd: f64, limit: f64) -> Result<Self, String> {
        for (name, v) in [("P", kp), ("D", kd), ("output limit", limit)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "the {name} of a fuzzy controller is {v}, expected > 0"
                ));
            }
        }
        Ok(Self {
            kp,
            kd,
            limit,
            error_scale: limit / (2.0 * kp),
            rate_scale: limit / (2.0 * kd),
            consequents: std::array::from_fn(|k| limit * ((k as f64 - 4.0) / 2.0).clamp(-1.0, 1.0)),
        })
    }
}

/// The law's controllers, in the runtime's units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FuzzyDesign {
    /// x, y and altitude (world NED): error in m, output in m/s^2.
    pub position: [TskDesign; 3],
    /// Roll, pitch and yaw: error in rad, output in N m.
    pub attitude: [TskDesign; 3],
    /// The smallest share, over the body axes, of the cascade's attitude and rate gains kept.
    pub attitude_scale: f64,
    /// The factor the horizontal position loops were slowed by against the cascade's.
    pub position_scale: f64,
    /// Worst phase margin over the linearised chains, deg.
    pub phase_margin_deg: f64,
    /// Worst gain margin over the linearised chains, dB.
    pub gain_margin_db: f64,
}

/// The law for an airframe whose cascade design has `chains` (roll, pitch, yaw, vertical),
/// `position` loops and `limits`. `Err` names what cannot be met.
pub fn design(
    chains: &[ChainReport],
    position: &PositionDesign,
    limits: &Limits,
) -> Result<FuzzyDesign, String> {
    let pd = fitted(chains, position, limits, Integrals::None, "PD")?;
    let mut controllers = Vec::with_capacity(6);
    for axis in 0..3 {
        controllers.push(TskDesign::matching_pd(
            pd.position_kp[axis],
            pd.position_kd[axis],
            limits.max_accel_m_s2,
        )?);
    }
    for axis in 0..3 {
        controllers.push(TskDesign::matching_pd(
            pd.attitude_kp[axis],
            pd.attitude_kd[axis],
            limits.max_torque_nm[axis],
        )?);
    }
    let [x, y, z, roll, pitch, yaw] = controllers[..] else {
        return Err("six controllers expected".into());
    };
    Ok(FuzzyDesign {
        position: [x, y, z],
        attitude: [roll, pitch, yaw],
        attitude_scale: pd.attitude_scale,
        position_scale: pd.position_scale,
        phase_margin_deg: pd.phase_margin_deg,
        gain_margin_db: pd.gain_margin_db,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tables_realise_the_pd_and_saturate_at_the_limit() {
        let t = TskDesign::matching_pd(4.0, 2.5, 6.0).unwrap();
        assert_eq!(t.consequents[4], 0.0);
        assert_eq!(t.consequents[6..], [6.0; 3]);
        assert_eq!(t.consequents[..3], [-6.0; 3]);
        // One scale of error alone fires MF+1 fully: O+1 = kp s_e, and likewise for the rate.
        assert!((t.kp * t.error_scale - t.consequents[5]).abs() < 1e-12);
        assert!((t.kd * t.rate_scale - t.consequents[5]).abs() < 1e-12);
    }

    #[test]
    fn the_runtimes_rule_table_on_these_tables_is_the_pd_near_zero() {
        let t = TskDesign::matching_pd(4.7, 3.2, 8.0).unwrap();
        let flc = rotorgen_runtime::control::fuzzy::Tsk {
            error_scale: t.error_scale as f32,
            rate_scale: t.rate_scale as f32,
            consequents: t.consequents.map(|c| c as f32),
        };
        for (e, d) in [(0.1, -0.2), (-0.8, 0.5), (0.0, 1.1), (1.5, 0.0)] {
            let pd = t.kp * e + t.kd * d;
            let u = f64::from(flc.output(e as f32, d as f32));
            assert!(
                (u - pd).abs() < 1e-5 * (1.0 + pd.abs()),
                "{e} {d}: {u} against {pd}"
            );
        }
        assert!((f64::from(flc.output(50.0, 50.0)) - t.limit).abs() < 1e-6);
    }

    #[test]
    fn a_gain_that_is_not_positive_is_refused() {
        assert!(TskDesign::matching_pd(0.0, 1.0, 1.0).is_err());
        assert!(TskDesign::matching_pd(1.0, f64::NAN, 1.0).is_err());
        assert!(TskDesign::matching_pd(1.0, 1.0, -2.0).is_err());
    }
}
