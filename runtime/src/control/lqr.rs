//! The LQR alternative to the cascade: one full-state feedback from the 12-state hover error to
//! the wrench, `v = v_ff - K e`, with the allocator still enforcing every rotor limit.
//!
//! The error state is the one `synth::linearize` linearises on, `[p - p_r (world NED), v - v_r,
//! e_R (body rotation vector from the reference attitude), w - w_r (body)]`. The reference
//! attitude and rate come from the reference's acceleration and jerk as in the position loop
//! (thrust vector, heading), and the reference thrust is fed forward, so tracking does not wait
//! for the error.

use super::rotation::{Mat3, Vec3, mul, mul_transpose_vec, mul_vec, skew_vee, sub, transpose};

/// Rows of `K`: the wrench axes.
pub const WRENCH: usize = 6;
/// The 12 rigid-body error states.
pub const RIGID: usize = 12;
/// Columns of `K`: the rigid-body error, then the wrench the motors are estimated to be making
/// (above the feedforward), then the wrench commanded last period (still in the computation
/// delay). The last two are the controller's own: a first-order lag model run on its commands.
pub const STATE: usize = RIGID + 2 * WRENCH;

// A row's non-zero columns are one `u32` bit each.
const _: () = assert!(STATE <= 32);

/// The gain, computed offline (discrete algebraic Riccati equation on the linearised model with
/// the motor lag and the computation delay).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrGains {
    /// `K`, wrench (N, N m) per unit state, row per wrench axis.
    pub k: [[f32; STATE]; WRENCH],
    /// `exp(-T / T_m)`: the motor lag's decay over one period.
    pub lag_decay: f32,
    /// Largest position error the feedback acts on, m: the horizontal error is scaled down to
    /// this norm and the vertical one clipped to it, so a large step asks for the force a
    /// position error of this size would, and the velocity feedback sets the speed it is
    /// flown at, instead of a force that saturates the rotors and overshoots. Not finite or
    /// not positive for no limit.
    pub max_position_error: f32,
    /// Per row of `k`, bit `j` set where `k[row][j]` is not zero ([`nonzero_columns`]): the
    /// product visits only those columns. A hover LQR is mostly zeros (hexa_x: 124 of 144
    /// entries, the decoupled axes and the lateral forces a planar frame cannot make), and the
    /// dense product was a fifth of the law's step on the Cortex-M4F.
    pub columns: [u32; WRENCH],
}

/// The [`LqrGains::columns`] mask of `k`: bit `j` of row `i` set where `k[i][j] != 0`, so a
/// NaN gain is kept (and reaches the wrench, where the allocator refuses it).
pub fn nonzero_columns(k: &[[f32; STATE]; WRENCH]) -> [u32; WRENCH] {
    let mut out = [0u32; WRENCH];
    for (mask, row) in out.iter_mut().zip(k) {
        for (j, g) in row.iter().enumerate() {
            if *g != 0.0 {
                *mask |= 1 << j;
            }
        }
    }
    out
}

/// The actuator states the law keeps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LqrState {
    /// Wrench deviation the motors are estimated to be producing.
    pub produced: [f32; WRENCH],
    /// Wrench deviation commanded last period.
    pub commanded: [f32; WRENCH],
}

impl LqrState {
    /// Advances the lag model by one period, `achieved` the deviation the allocator actually
    /// commanded this period (saturation included).
    pub fn advance(&mut self, gains: &LqrGains, achieved: &[f32; WRENCH]) {
        let a = gains.lag_decay;
        for ((p, c), new) in self
            .produced
            .iter_mut()
            .zip(self.commanded.iter_mut())
            .zip(achieved)
        {
            *p = a * *p + (1.0 - a) * *c;
            *c = if new.is_finite() { *new } else { 0.0 };
        }
    }
}

/// The reference the feedback is taken about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrReference {
    /// Position, m, world NED.
    pub position: Vec3,
    /// Velocity, m/s, world NED.
    pub velocity: Vec3,
    /// Attitude, body to world.
    pub attitude: Mat3,
    /// Angular velocity in the reference body frame, rad/s.
    pub angular_velocity: Vec3,
    /// Feedforward thrust along the reference body `-z`, N.
    pub thrust: f32,
}

/// The wrench for attitude `r`, body rate `w`, position and velocity, about `reference`, and
/// the feedforward it is a deviation from.
pub fn wrench(
    gains: &LqrGains,
    actuator: &LqrState,
    reference: &LqrReference,
    position: &Vec3,
    velocity: &Vec3,
    r: &Mat3,
    w: &Vec3,
) -> ([f32; WRENCH], [f32; WRENCH]) {
    let mut e_p = sub(position, &reference.position);
    let limit = gains.max_position_error;
    if limit > 0.0 && limit.is_finite() {
        super::position::clamp_norm_xy(&mut e_p, limit);
        e_p[2] = crate::math::clamp(e_p[2], -limit, limit);
    }
    let e_v = sub(velocity, &reference.velocity);
    // R = R_r exp([e]): e = vee(R_r^T R - R^T R_r) / 2 to first order.
    let e_r = skew_vee(&mul(&transpose(&reference.attitude), r));
    // Reference rate seen in the current body frame.
    let w_r = mul_transpose_vec(
        r,
        &mul_vec(&reference.attitude, &reference.angular_velocity),
    );
    let e_w = sub(w, &w_r);
    let mut e = [0.0f32; STATE];
    for (slot, x) in e.iter_mut().zip(
        e_p.iter()
            .chain(&e_v)
            .chain(&e_r)
            .chain(&e_w)
            .chain(&actuator.produced)
            .chain(&actuator.commanded),
    ) {
        *slot = *x;
    }
    let feedforward = [0.0, 0.0, -reference.thrust, 0.0, 0.0, 0.0];
    let mut out = feedforward;
    for ((o, row), mask) in out.iter_mut().zip(&gains.k).zip(&gains.columns) {
        // At most STATE passes: each clears the lowest set bit.
        let mut rest = *mask;
        let mut sum = -0.0f32;
        while rest != 0 {
            let j = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if let (Some(k), Some(x)) = (row.get(j), e.get(j)) {
                sum += k * x;
            }
        }
        *o -= sum;
    }
    (out, feedforward)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::super::rotation::IDENTITY;
    use super::*;

    #[test]
    fn each_error_reaches_the_wrench_through_its_column() {
        let mut k = [[0.0; STATE]; WRENCH];
        k[2][2] = 10.0; // z error -> Fz
        k[3][6] = 2.0; // roll error -> Mx
        let gains = LqrGains {
            k,
            lag_decay: 0.9,
            max_position_error: f32::INFINITY,
            columns: nonzero_columns(&k),
        };
        let actuator = LqrState::default();
        let reference = LqrReference {
            position: [0.0, 0.0, -1.0],
            velocity: [0.0; 3],
            attitude: IDENTITY,
            angular_velocity: [0.0; 3],
            thrust: 14.7,
        };
        // 0.1 m low (z larger in NED): more upward force, i.e. more negative Fz.
        let (v, _) = wrench(
            &gains,
            &actuator,
            &reference,
            &[0.0, 0.0, -0.9],
            &[0.0; 3],
            &IDENTITY,
            &[0.0; 3],
        );
        assert!((v[2] - (-14.7 - 1.0)).abs() < 1e-5, "{v:?}");
        let (s, c) = (0.05f32.sin(), 0.05f32.cos());
        let rolled = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]];
        let (v, _) = wrench(
            &gains,
            &actuator,
            &reference,
            &[0.0, 0.0, -1.0],
            &[0.0; 3],
            &rolled,
            &[0.0; 3],
        );
        assert!((v[3] + 2.0 * s).abs() < 1e-5, "{v:?}");
    }

    #[test]
    fn the_position_error_is_limited_before_the_feedback() {
        let mut k = [[0.0; STATE]; WRENCH];
        k[2][2] = 10.0; // z error -> Fz
        k[3][1] = 2.0; // y error -> Mx
        k[4][0] = -2.0; // x error -> My
        let reference = LqrReference {
            position: [0.0; 3],
            velocity: [0.0; 3],
            attitude: IDENTITY,
            angular_velocity: [0.0; 3],
            thrust: 0.0,
        };
        let at = |limit: f32, p: Vec3| {
            let gains = LqrGains {
                k,
                lag_decay: 0.9,
                max_position_error: limit,
                columns: nonzero_columns(&k),
            };
            let state = LqrState::default();
            wrench(
                &gains, &state, &reference, &p, &[0.0; 3], &IDENTITY, &[0.0; 3],
            )
            .0
        };
        // Within the limit the feedback is linear, bit for bit the unlimited law.
        assert_eq!(at(0.3, [0.1, 0.1, 0.2]), at(f32::INFINITY, [0.1, 0.1, 0.2]));
        // Beyond it: the vertical error is clipped, the horizontal one scaled to its norm.
        let far = at(0.3, [3.0, 4.0, 1.0]);
        assert!((far[2] + 3.0).abs() < 1e-5, "{far:?}");
        assert!((far[3] + 2.0 * 0.24).abs() < 1e-5, "{far:?}");
        assert!((far[4] - 2.0 * 0.18).abs() < 1e-5, "{far:?}");
        // Not positive or not finite: no limit.
        for off in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert_eq!(at(off, [3.0, 4.0, 1.0]), at(f32::INFINITY, [3.0, 4.0, 1.0]));
        }
    }

    #[test]
    fn the_product_over_the_nonzero_columns_is_the_dense_product() {
        // A gain with zeros in every row, a whole zero row and a full row, about an error
        // with every state non-zero and of mixed signs.
        let mut k = [[0.0f32; STATE]; WRENCH];
        for (i, row) in k.iter_mut().enumerate() {
            for (j, g) in row.iter_mut().enumerate() {
                if i == 5 || (i + j) % 3 == 0 && i != 1 {
                    *g = (i as f32 + 1.0) * 0.37 - j as f32 * 0.11;
                }
            }
        }
        let columns = nonzero_columns(&k);
        assert_eq!(columns[1], 0);
        assert_eq!(columns[5], (1u32 << STATE) - 1);
        let gains = LqrGains {
            k,
            lag_decay: 0.9,
            max_position_error: f32::INFINITY,
            columns,
        };
        let actuator = LqrState {
            produced: [0.3, -0.2, 1.1, -0.05, 0.07, 0.01],
            commanded: [-0.4, 0.25, 0.9, 0.02, -0.03, 0.015],
        };
        let reference = LqrReference {
            position: [0.5, -0.25, -1.0],
            velocity: [0.1, 0.2, -0.3],
            attitude: IDENTITY,
            angular_velocity: [0.05, -0.02, 0.1],
            thrust: 14.7,
        };
        let (s, c) = (0.1f32.sin(), 0.1f32.cos());
        let r = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let (position, velocity, w) = ([0.2, 0.4, -0.7], [-0.3, 0.6, 0.2], [0.3, -0.1, 0.2]);
        let (v, _) = wrench(&gains, &actuator, &reference, &position, &velocity, &r, &w);
        // The dense product written out, in f64 over the same f32 error.
        let e_p = sub(&position, &reference.position);
        let e_v = sub(&velocity, &reference.velocity);
        let e_r = skew_vee(&mul(&transpose(&reference.attitude), &r));
        let w_r = mul_transpose_vec(
            &r,
            &mul_vec(&reference.attitude, &reference.angular_velocity),
        );
        let e_w = sub(&w, &w_r);
        let mut e = [0.0f32; STATE];
        for (slot, x) in e.iter_mut().zip(
            [e_p, e_v, e_r, e_w]
                .iter()
                .flatten()
                .chain(&actuator.produced)
                .chain(&actuator.commanded),
        ) {
            *slot = *x;
        }
        for i in 0..WRENCH {
            let dense: f64 = (0..STATE)
                .map(|j| f64::from(k[i][j]) * f64::from(e[j]))
                .sum();
            let ff = if i == 2 { -14.7 } else { 0.0 };
            // f32 sums of at most 24 terms of order one: 1e-5 absolute.
            assert!(
                (f64::from(v[i]) - (ff - dense)).abs() < 1e-5,
                "row {i}: {v:?}"
            );
        }
        // A cleared bit drops exactly that column's term.
        let mut partial = gains;
        partial.columns[5] &= !1;
        let (u, _) = wrench(
            &partial, &actuator, &reference, &position, &velocity, &r, &w,
        );
        let dropped = f64::from(k[5][0]) * f64::from(e[0]);
        assert!((f64::from(u[5]) - (f64::from(v[5]) + dropped)).abs() < 1e-5);
        assert_eq!(u[..5], v[..5]);
    }
}
