//! What the seeds' laws (`backstepping`, `euler_pid`) share in their derivation: the check of a
//! linearised law on the cascade's chains, and slowing the position loops around an attitude
//! loop that is slower than the cascade's.
//!
//! Neither seed law has the cascade's rate derivative, which leads the motors' lag, so at the
//! cascade's crossovers their attitude loops lack phase: both shrink their attitude gains until
//! the rate and attitude loops keep the margins with [`ATTITUDE_RESERVE_DEG`] to spare, then
//! slow the horizontal position loops by one factor until the whole tilt chains keep them.

use super::chain::{Break, Chain, Level};
use super::design::{MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, largest_fitting};

/// Phase margin the attitude loops keep beyond the required 45 deg, for the position loops
/// around them to spend (with none, a loop at exactly 45 deg has nothing left for them).
pub const ATTITUDE_RESERVE_DEG: f64 = 5.0;

/// Whether every loop up to `top` of every chain in `cases` keeps the required margins (plus
/// `reserve_deg` of phase), and each chain, closed to `top`, is stable; with the worst phase
/// (deg) and gain (dB) margins over them.
pub fn keeps_margins(cases: &[Chain], top: Level, reserve_deg: f64) -> (bool, f64, f64) {
    let mut ok = true;
    let (mut pm, mut gm) = (f64::INFINITY, f64::INFINITY);
    for c in cases {
        ok &= c.poles(top).first().is_none_or(|p| p.norm() < 1.0);
        for level in c.levels().filter(|l| *l <= top) {
            let m = c.margins(level, Break::Actuator);
            ok &= m.meet(MIN_PHASE_MARGIN_DEG + reserve_deg, MIN_GAIN_MARGIN_DB);
            pm = pm.min(m.phase_margin_deg);
            gm = gm.min(m.gain_margin_db);
        }
    }
    (ok, pm, gm)
}

/// `chain` with its velocity and position loops slowed by `factor` (velocity P and position P
/// by `factor`, the velocity integral by `factor^2`, so the loops keep their shape) and no
/// velocity observer (neither seed observes velocity).
pub fn slowed_outer(chain: &Chain, factor: f64) -> Chain {
    let mut out = *chain;
    out.gains.velocity_kp *= factor;
    out.gains.velocity_ki *= factor * factor;
    out.gains.position_kp *= factor;
    out.gains.velocity_observer_rad_s = 0.0;
    out.gains.velocity_observer_lead_s = 0.0;
    out.gains.velocity_observer_drag = 0.0;
    out
}

/// The largest factor in `(0.01, 1]` that slowing the position loops by keeps the margins on
/// every tilt chain, `cases(q)` giving the linearised chains at factor `q`, with the vertical
/// chain (which does not ride on the attitude loop) checked without its velocity observer.
pub fn outer_factor(cases: impl Fn(f64) -> Vec<Chain>, vertical: &Chain) -> Result<f64, String> {
    let vertical = slowed_outer(vertical, 1.0);
    if !super::design::acceptable(&vertical) {
        return Err("the vertical loops keep no margins without the velocity observer".into());
    }
    largest_fitting(1.0, 0.01, |q| keeps_margins(&cases(q), Level::Position, 0.0).0).ok_or_else(
        || {
            "no slowing of the horizontal position loops keeps their margins over the seed's attitude loop"
                .to_string()
        },
    )
}
