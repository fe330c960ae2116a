//! The allocators rotorgen is compared with, on the same problems: the pseudo-inverse followed by
//! clipping, and a sequential desaturation in the style of PX4's multicopter mixer (roll and
//! pitch first, thrust shifted to make room, yaw last). Host only, f64, written from the
//! published descriptions of those methods.

use nalgebra::{DMatrix, DVector};

use super::AllocationProblem;

/// `u = B^+ v` (minimum-norm pseudo-inverse of the weighted rows), then each `u_i` clipped.
pub fn pseudo_inverse_clip(
    problem: &AllocationProblem,
    v: &[f64; 6],
    lo: &[f64],
    hi: &[f64],
) -> Vec<f64> {
    let n = problem.rotor_count();
    let (axes, pinv) = weighted_pinv(problem);
    let t = DVector::from_fn(axes.len(), |r, _| {
        v[axes[r]] * problem.output_weights[axes[r]]
    });
    let x = pinv * t;
    (0..n)
        .map(|i| (x[i] * problem.u_max[i]).clamp(lo[i], hi[i]))
        .collect()
}

/// Pseudo-inverse of the weighted normalised rows, and which axes they are.
fn weighted_pinv(problem: &AllocationProblem) -> (Vec<usize>, DMatrix<f64>) {
    let (c, axes) = problem.weighted_rows();
    let pinv = crate::numerics::pseudo_inverse(&c, 1e-12)
        .unwrap_or_else(|| DMatrix::zeros(c.ncols(), c.nrows()));
    (axes, pinv)
}

/// The gain `k` that moves `x + k d` back inside `[lo, hi]` as far as shifting along `d` can:
/// the most negative and most positive gains each violated bound asks for, summed, so that a
/// vector violating on one side only is shifted just enough, and one violating on both sides
/// is balanced between them.
fn desaturation_gain(x: &DVector<f64>, d: &DVector<f64>, lo: &[f64], hi: &[f64]) -> f64 {
    let (mut k_min, mut k_max) = (0.0f64, 0.0f64);
    for i in 0..x.len() {
        if d[i].abs() < 1e-12 {
            continue;
        }
        let mut consider = |k: f64| {
            k_min = k_min.min(k);
            k_max = k_max.max(k);
        };
        if x[i] < lo[i] {
            consider((lo[i] - x[i]) / d[i]);
        }
        if x[i] > hi[i] {
            consider((hi[i] - x[i]) / d[i]);
        }
    }
    k_min + k_max
}

/// Shifts `x` along `d` to reduce saturation: one full step, then a half step of what remains
/// (the same two-stage shift the PX4 mixer uses).
fn desaturate(x: &mut DVector<f64>, d: &DVector<f64>, lo: &[f64], hi: &[f64], increase_only: bool) {
    let k = desaturation_gain(x, d, lo, hi);
    if increase_only && k < 0.0 {
        return;
    }
    *x += d * k;
    let k = 0.5 * desaturation_gain(x, d, lo, hi);
    *x += d * k;
}

/// Sequential desaturation: mix thrust, roll and pitch; shift along the thrust direction, then
/// reduce roll and pitch if still saturated; add yaw and reduce it (and shift thrust) to fit;
/// finally clip. Works in normalised `x = u / u_max` like the mixer's normalised outputs.
/// Frames that make lateral force mix it with thrust.
pub fn sequential_desaturation(
    problem: &AllocationProblem,
    v: &[f64; 6],
    lo: &[f64],
    hi: &[f64],
) -> Vec<f64> {
    let n = problem.rotor_count();
    let (axes, pinv) = weighted_pinv(problem);
    let lo_n: Vec<f64> = (0..n).map(|i| lo[i] / problem.u_max[i]).collect();
    let hi_n: Vec<f64> = (0..n).map(|i| hi[i] / problem.u_max[i]).collect();
    // Column of the mixer for each axis, per unit of that axis' (unweighted) demand.
    let column = |axis: usize| -> DVector<f64> {
        match axes.iter().position(|&a| a == axis) {
            Some(r) => pinv.column(r) * problem.output_weights[axis],
            None => DVector::zeros(n),
        }
    };
    let contribution = |axis: usize| column(axis) * v[axis];
    let thrust_dir = column(2);
    let mut x =
        contribution(0) + contribution(1) + contribution(2) + contribution(3) + contribution(4);
    desaturate(&mut x, &thrust_dir, &lo_n, &hi_n, false);
    for axis in [3, 4] {
        let d = contribution(axis);
        desaturate(&mut x, &d, &lo_n, &hi_n, false);
    }
    let yaw = contribution(5);
    x += &yaw;
    desaturate(&mut x, &yaw, &lo_n, &hi_n, false);
    desaturate(&mut x, &thrust_dir, &lo_n, &hi_n, true);
    (0..n)
        .map(|i| (x[i] * problem.u_max[i]).clamp(lo[i], hi[i]))
        .collect()
}
