//! Seed 003's controller (`synthesis = "fuzzy"`): Takagi-Sugeno-Kang fuzzy controllers on the
//! error and the error rate of each axis, inputs `U1` (collective thrust) and `U2..U4` (roll,
//! pitch and yaw torques), which the allocator turns into rotor speeds for any airframe (the
//! seed maps them to its quadrotor's four rotor speeds by its movement rules).
//!
//! The seed's arrangement: one controller each for x and y, whose outputs set the desired pitch
//! and roll, and a MIMO controller for roll, pitch, yaw and altitude, which here is four
//! two-input controllers, one per output (the seed's rules give each output its own error and
//! error rate). Every controller ([`Tsk`]) has five membership functions per input, `MF-2 ..
//! MF+2` (triangles inside, trapezoidal shoulders outside), nine consequents `O-4 .. O+4` and
//! the seed's rule table: *if the error is `MF_i` and its rate is `MF_j` then the output is
//! `O_(i+j)`*; the output is the rules' weighted average.
//!
//! - Position, per world axis (NED), `e = p_c - p`, `e' = v_c - v`: `a = p_c'' + F(e, e')`,
//!   limited to `max_accel` (horizontal norm, vertical magnitude), then, as seed 001's
//!   inversion, desired pitch and roll at the measured heading (`euler_pid::angle_target`) and
//!   the collective thrust `m (g - a_z) / (cos(roll) cos(pitch))`.
//! - Attitude, per Z-Y-X Euler angle: `U_k = F_k(e_k, -w_k)`, the error rate taken on the gyro
//!   (the setpoint's rate is not known to the law), the yaw error wrapped to `[-pi, pi]`.
//!
//! No integrals and no disturbance observer: the seed has neither, so a steady disturbance
//! leaves a steady error (the generated README says how large on the airframe).

use super::attitude::{euler, wrap_pi};
use super::euler_pid::{AngleTarget, angle_target, inverted_thrust};
use super::position::{PositionGains, PositionSetpoint, VehicleLimits, bounded};
use super::rotation::{Mat3, Vec3, sub};
use crate::math::clamp;

/// Membership functions per input, `MF-2 .. MF+2`.
pub const MEMBERSHIP_FUNCTIONS: usize = 5;

/// Consequents per controller, `O-4 .. O+4`: one per sum `i + j` of the rule table.
pub const CONSEQUENTS: usize = 2 * MEMBERSHIP_FUNCTIONS - 1;

/// One two-input Takagi-Sugeno-Kang controller: inputs the error and its rate, output in the
/// units of its consequents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tsk {
    /// Error between neighbouring membership peaks (`MF_k` peaks at `k` times it), input units.
    pub error_scale: f32,
    /// Error rate between neighbouring membership peaks, input units per second.
    pub rate_scale: f32,
    /// `O-4 .. O+4`, output units.
    pub consequents: [f32; CONSEQUENTS],
}

/// Grades of `x` (already divided by its scale) in `MF-2 .. MF+2`: triangles of half-width 1
/// peaking at `-1, 0, 1`, and shoulders that are 1 beyond `-2` and `2` and fall to 0 at `-1`
/// and `1`. They sum to 1 for every `x`, and at most two neighbours are not zero; a non-finite
/// `x` belongs to `MF0`. Returned as the index `k` of the first of the two (`MF_(k-2)`, 0 to 3)
/// and the grades of `MF_(k-2)` and `MF_(k-1)`.
fn firing(x: f32) -> (usize, [f32; 2]) {
    let x = if x.is_finite() {
        clamp(x, -2.0, 2.0)
    } else {
        0.0
    };
    let shifted = x + 2.0;
    // `shifted` is in [0, 4]: the cast floors it; 4 itself belongs to the last pair.
    let k = (shifted as usize).min(MEMBERSHIP_FUNCTIONS - 2);
    let upper = shifted - k as f32;
    (k, [1.0 - upper, upper])
}

impl Tsk {
    /// The controller's output for `error` and `rate`: every rule of the table fired with the
    /// product of its two grades, the consequents averaged by those weights. Of the 25 rules
    /// at most four have a weight that is not zero (two grades per input), and only those are
    /// evaluated: a fixed amount of work.
    pub fn output(&self, error: f32, rate: f32) -> f32 {
        let (ke, ge) = firing(error / self.error_scale);
        let (kd, gd) = firing(rate / self.rate_scale);
        let (mut weighted, mut total) = (0.0f32, 0.0f32);
        for (i, e) in ge.iter().enumerate() {
            for (j, d) in gd.iter().enumerate() {
                let w = e * d;
                let rule = ke + i + kd + j;
                weighted += w * self.consequents.get(rule).copied().unwrap_or(0.0);
                total += w;
            }
        }
        if total > 0.0 && weighted.is_finite() {
            weighted / total
        } else {
            0.0
        }
    }
}

/// The fuzzy controllers of one airframe, computed offline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuzzyGains {
    /// The x, y (the seed's two position controllers) and altitude controllers: error in m,
    /// output in m/s^2, world NED.
    pub position: [Tsk; 3],
    /// The roll, pitch and yaw controllers: error in rad, output in N m, body FRD.
    pub attitude: [Tsk; 3],
}

/// The position controllers' latest output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FuzzyState {
    /// The position controllers' latest output: desired angles, the acceleration they ask
    /// for and whether a limit was active.
    pub target: AngleTarget,
}

impl FuzzyState {
    /// Level, no acceleration asked for.
    pub const fn new() -> Self {
        Self {
            target: AngleTarget::LEVEL,
        }
    }

    /// The position controllers at measured `position` and `velocity` (m, m/s, world NED): the
    /// acceleration and the desired angles at the measured attitude `r`'s heading. `limits`
    /// carries the acceleration and tilt limits (the cascade's).
    #[allow(clippy::too_many_arguments)]
    pub fn position(
        &mut self,
        gains: &FuzzyGains,
        limits: &PositionGains,
        vehicle: &VehicleLimits,
        r: &Mat3,
        position: &Vec3,
        velocity: &Vec3,
        setpoint: &PositionSetpoint,
    ) {
        let e = bounded(&sub(&setpoint.position, position), 1.0e4);
        let e_dot = bounded(&sub(&setpoint.velocity, velocity), 1.0e3);
        let mut wanted = bounded(&setpoint.acceleration, 1.0e3);
        for (k, (a, flc)) in wanted.iter_mut().zip(&gains.position).enumerate() {
            let at = |v: &Vec3| v.get(k).copied().unwrap_or(0.0);
            *a += flc.output(at(&e), at(&e_dot));
        }
        self.target = angle_target(limits, vehicle, r, &wanted, setpoint.yaw);
    }

    /// `U1` at attitude `r`: the collective thrust (N) that makes the vertical acceleration
    /// asked for, within the thrust limits.
    pub fn thrust(&self, vehicle: &VehicleLimits, r: &Mat3) -> f32 {
        inverted_thrust(vehicle, r, self.target.accel[2])
    }

    /// `U2..U4` (N m, body FRD) at attitude `r` and body rates `w` (rad/s).
    pub fn torque(&self, gains: &FuzzyGains, r: &Mat3, w: &Vec3) -> Vec3 {
        let (angles, _) = euler(r);
        let mut out = [0.0f32; 3];
        for (k, (o, flc)) in out.iter_mut().zip(&gains.attitude).enumerate() {
            let at = |v: &Vec3| v.get(k).copied().unwrap_or(0.0);
            let mut e = at(&self.target.angles) - at(&angles);
            if k == 2 {
                e = wrap_pi(e);
            }
            *o = flc.output(e, -at(w));
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::super::euler_pid::tests::{LIMITS, VEHICLE};
    use super::super::rotation::IDENTITY;
    use super::*;

    /// The seed's membership functions written out: `max(0, 1 - |x - peak|)` on the input
    /// clamped to the shoulders.
    fn memberships(x: f32) -> [f32; MEMBERSHIP_FUNCTIONS] {
        let x = if x.is_finite() {
            x.clamp(-2.0, 2.0)
        } else {
            0.0
        };
        core::array::from_fn(|k| (1.0 - (x - (k as f32 - 2.0)).abs()).max(0.0))
    }

    /// The whole rule table evaluated, all 25 rules.
    fn full_table(flc: &Tsk, error: f32, rate: f32) -> f32 {
        let e = memberships(error / flc.error_scale);
        let d = memberships(rate / flc.rate_scale);
        let (mut weighted, mut total) = (0.0f32, 0.0f32);
        for (i, ge) in e.iter().enumerate() {
            for (j, gd) in d.iter().enumerate() {
                weighted += ge * gd * flc.consequents[i + j];
                total += ge * gd;
            }
        }
        weighted / total
    }

    #[test]
    fn the_four_firing_rules_are_the_whole_table() {
        let mut consequents = [0.0; CONSEQUENTS];
        for (k, c) in consequents.iter_mut().enumerate() {
            *c = (k as f32 - 3.0).powi(3) - 2.0 * k as f32;
        }
        let flc = Tsk {
            error_scale: 0.7,
            rate_scale: 1.3,
            consequents,
        };
        for a in -60..=60 {
            for b in -60..=60 {
                let (e, d) = (a as f32 * 0.031, b as f32 * 0.047);
                let (fast, full) = (flc.output(e, d), full_table(&flc, e, d));
                assert!(
                    (fast - full).abs() <= 1e-5 * (1.0 + full.abs()),
                    "{e} {d}: {fast} {full}"
                );
            }
        }
        for (x, k) in [
            (-9.0, 0),
            (-2.0, 0),
            (-1.5, 0),
            (-1.0, 1),
            (0.2, 2),
            (1.99, 3),
            (2.0, 3),
            (7.0, 3),
        ] {
            let (first, g) = firing(x);
            assert_eq!(first, k, "{x}");
            assert!((g[0] + g[1] - 1.0).abs() < 1e-6 && g.iter().all(|v| (0.0..=1.0).contains(v)));
            assert!((g[0] - memberships(x)[k]).abs() < 1e-6, "{x}");
        }
    }

    /// The synthesis's shape: `O_k = U sat(k / 2)`, scales `U / (2 K)`.
    fn matching(kp: f32, kd: f32, limit: f32) -> Tsk {
        let mut consequents = [0.0; CONSEQUENTS];
        for (k, c) in consequents.iter_mut().enumerate() {
            *c = limit * clamp((k as f32 - 4.0) / 2.0, -1.0, 1.0);
        }
        Tsk {
            error_scale: limit / (2.0 * kp),
            rate_scale: limit / (2.0 * kd),
            consequents,
        }
    }

    #[test]
    fn grades_form_a_partition_of_unity_with_shoulders() {
        for k in -300..=300 {
            let x = k as f32 * 0.01;
            let (first, g) = firing(x);
            assert!((g[0] + g[1] - 1.0).abs() < 1e-6, "{x}: {g:?}");
            let full = memberships(x);
            for (m, grade) in full.iter().enumerate() {
                let fast = if m == first {
                    g[0]
                } else if m == first + 1 {
                    g[1]
                } else {
                    0.0
                };
                assert!(
                    (fast - grade).abs() < 1e-6,
                    "{x}: MF{} {fast} {grade}",
                    m as i32 - 2
                );
            }
        }
        assert_eq!(memberships(-7.0), [1.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(memberships(2.5), [0.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(firing(f32::NAN), (2, [1.0, 0.0]));
        assert_eq!(firing(0.5), (2, [0.5, 0.5]));
    }

    #[test]
    fn the_synthesised_table_is_the_pd_near_zero_and_saturates_at_the_limit() {
        let (kp, kd, limit) = (3.0, 0.8, 2.0);
        let flc = matching(kp, kd, limit);
        // Wherever the rules that fire have `|i + j| <= 2` the table interpolates the PD
        // exactly: within one scale on each input, and along each input's axis.
        let (se, sd) = (limit / (2.0 * kp), limit / (2.0 * kd));
        for (e, d) in [
            (0.01, -0.02),
            (0.9 * se, 0.9 * sd),
            (-0.5 * se, sd),
            (1.7 * se, 0.0),
            (0.0, -1.9 * sd),
            (1.5 * se, -0.5 * sd),
        ] {
            let pd = kp * e + kd * d;
            assert!((flc.output(e, d) - pd).abs() < 1e-5, "{e} {d}");
        }
        // Beyond, the output saturates at the limit, never past it.
        assert!((flc.output(100.0, 0.0) - limit).abs() < 1e-6);
        assert!((flc.output(1.5 * se, 1.5 * sd) - limit).abs() < 1e-6);
        assert!((flc.output(-100.0, -100.0) + limit).abs() < 1e-6);
        for k in -40..=40 {
            for m in -40..=40 {
                let u = flc.output(k as f32 * 0.1 * se, m as f32 * 0.1 * sd);
                assert!(u.abs() <= limit + 1e-6, "{k} {m}: {u}");
                let pd = kp * k as f32 * 0.1 * se + kd * m as f32 * 0.1 * sd;
                // The surface lies between zero and the PD: it only saturates.
                assert!(
                    u * pd >= -1e-6 && u.abs() <= pd.abs() + 1e-5,
                    "{k} {m}: {u} {pd}"
                );
            }
        }
        assert_eq!(flc.output(f32::NAN, f32::INFINITY), 0.0);
    }

    #[test]
    fn the_rule_table_sums_the_memberships_indices() {
        // Consequents that are not linear show which rule fired: O_(i+j) at the peaks.
        let mut consequents = [0.0; CONSEQUENTS];
        for (k, c) in consequents.iter_mut().enumerate() {
            *c = (k * k) as f32;
        }
        let flc = Tsk {
            error_scale: 1.0,
            rate_scale: 1.0,
            consequents,
        };
        for i in -2i32..=2 {
            for j in -2i32..=2 {
                let expected = ((i + j + 4) * (i + j + 4)) as f32;
                assert_eq!(flc.output(i as f32, j as f32), expected, "MF{i} MF{j}");
            }
        }
    }

    fn gains() -> FuzzyGains {
        FuzzyGains {
            position: [matching(4.0, 3.0, 5.0); 3],
            attitude: [
                matching(1.0, 0.2, 1.0),
                matching(1.0, 0.2, 1.0),
                matching(0.5, 0.1, 0.2),
            ],
        }
    }

    #[test]
    fn a_north_error_pitches_the_nose_down_and_hover_needs_the_weight() {
        let mut s = FuzzyState::new();
        let sp = PositionSetpoint {
            position: [0.1, 0.0, 0.0],
            ..PositionSetpoint::default()
        };
        s.position(
            &gains(),
            &LIMITS,
            &VEHICLE,
            &IDENTITY,
            &[0.0; 3],
            &[0.0; 3],
            &sp,
        );
        // 0.4 m/s^2 north: nose down by atan(0.4 / g), no roll.
        assert!(
            (s.target.angles[1] + (0.4f32 / 9.81).atan()).abs() < 1e-4,
            "{:?}",
            s.target.angles
        );
        assert!(s.target.angles[0].abs() < 1e-6, "{:?}", s.target.angles);
        assert!((s.thrust(&VEHICLE, &IDENTITY) - 1.2 * 9.81).abs() < 1e-3);
        assert!(!s.target.limited);
    }

    #[test]
    fn a_far_setpoint_is_held_to_the_tilt_limit() {
        let mut s = FuzzyState::new();
        let sp = PositionSetpoint {
            position: [0.0, 100.0, 0.0],
            ..PositionSetpoint::default()
        };
        s.position(
            &gains(),
            &LIMITS,
            &VEHICLE,
            &IDENTITY,
            &[0.0; 3],
            &[0.0; 3],
            &sp,
        );
        // The error alone reaches the 5 m/s^2 limit; the tilt limit (atan 0.5) then holds.
        assert!(
            (s.target.accel[1] - 5.0).abs() < 1e-5,
            "{:?}",
            s.target.accel
        );
        assert!(
            (s.target.angles[0] - 0.5f32.atan()).abs() < 1e-5,
            "{:?}",
            s.target.angles
        );
        assert!(s.target.limited);
    }

    #[test]
    fn a_roll_error_gives_a_restoring_torque_and_the_gyro_damps_it() {
        let s = FuzzyState::new();
        let (sn, c) = (0.1f32.sin(), 0.1f32.cos());
        let rolled = [[1.0, 0.0, 0.0], [0.0, c, -sn], [0.0, sn, c]];
        let t = s.torque(&gains(), &rolled, &[0.0; 3]);
        assert!((t[0] + 0.1).abs() < 1e-3, "{t:?}");
        let t = s.torque(&gains(), &IDENTITY, &[1.0, 0.0, 0.0]);
        assert!((t[0] + 0.2).abs() < 1e-3, "{t:?}");
        let t = s.torque(&gains(), &IDENTITY, &[f32::NAN, 0.0, 0.0]);
        assert!(t.iter().all(|v| v.is_finite()), "{t:?}");
    }
}
