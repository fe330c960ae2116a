//! Planned stops: ArduPilot's square-root controller, shared by the attitude loop (error to
//! rate) and the position loop (error to speed).
//!
//! A proportional loop asks an error `e` to close at `kp e`; from a large error that is a rate
//! the next loop cannot shed by the target with the deceleration `a` it has. Beyond the knee
//! `|e| = a / kp^2` the setpoint is `sign(e) sqrt(2 a (|e| - a / (2 kp^2)))`, the rate from
//! which `a` stops exactly at the target; below it the plain `kp e`, bit for bit, and the two
//! meet in value and slope. `a` of 0 (or not finite) is the proportional law everywhere.
//!
//! ```
//! use rotorgen_runtime::control::planned_stop::{rate, rates};
//! // kp = 10 1/s, a = 20: the knee is at 0.2.
//! assert_eq!(rate(0.1, 10.0, 20.0), 1.0);
//! let w = rate(1.0, 10.0, 20.0); // sqrt(2 * 20 * 0.9) = 6, not 10
//! assert!((w - 6.0).abs() < 1e-5);
//! assert_eq!(rates(&[0.1, -1.0, 0.0], &[10.0; 3], &[20.0; 3])[1], -w);
//! ```

use super::rotation::Vec3;
use crate::math::sqrt;

/// Whether the proportional rate `linear = kp e` is past the knee, `|e| > a / kp^2`, tested
/// without the division: a NaN anywhere, a plan of 0 or infinity, or a gain of 0 fail the test
/// and keep the proportional law.
#[inline(always)]
fn beyond_knee(linear: f32, kp: f32, a: f32) -> bool {
    a > 0.0 && linear.abs() * kp > a
}

/// The setpoint for an error `e` (the sign of the setpoint) with gain `kp` and planned
/// deceleration `a`: `kp e` up to the knee, the square-root law beyond it.
pub fn rate(e: f32, kp: f32, a: f32) -> f32 {
    let linear = kp * e;
    if !beyond_knee(linear, kp, a) {
        return linear;
    }
    let knee = a / (kp * kp);
    let rate = sqrt(2.0 * a * (e.abs() - 0.5 * knee));
    if e < 0.0 { -rate } else { rate }
}

/// [`rate`] on three axes. The small-error path (every period in hover) is the three products
/// and three knee tests; the square-root law is kept out of line.
#[inline(always)]
pub fn rates(e: &Vec3, kp: &Vec3, a: &Vec3) -> Vec3 {
    let [ex, ey, ez] = *e;
    let [kx, ky, kz] = *kp;
    let [ax, ay, az] = *a;
    let linear = [kx * ex, ky * ey, kz * ez];
    let [lx, ly, lz] = linear;
    if beyond_knee(lx, kx, ax) || beyond_knee(ly, ky, ay) || beyond_knee(lz, kz, az) {
        beyond(e, kp, a)
    } else {
        linear
    }
}

#[inline(never)]
#[cold]
fn beyond(e: &Vec3, kp: &Vec3, a: &Vec3) -> Vec3 {
    let [ex, ey, ez] = *e;
    let [kx, ky, kz] = *kp;
    let [ax, ay, az] = *a;
    [rate(ex, kx, ax), rate(ey, ky, ay), rate(ez, kz, az)]
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn the_square_root_law_meets_the_proportional_one_and_can_always_stop() {
        let (kp, a) = (10.0f32, 20.0f32);
        let knee = a / (kp * kp);
        // Below the knee it is the proportional law, bit for bit.
        for e in [0.0f32, 1e-3, -0.1, knee, -knee] {
            assert_eq!(rate(e, kp, a), kp * e, "{e}");
        }
        // Continuous in value and slope at the knee (to f32 rounding over a 1e-4 step).
        let h = 1.0e-4;
        let above = rate(knee + h, kp, a);
        assert!((above - kp * (knee + h)).abs() < 1e-3, "{above}");
        let slope = (rate(knee + 2.0 * h, kp, a) - above) / h;
        assert!((slope - kp).abs() < 0.05 * kp, "{slope}");
        // Beyond it the rate is one the acceleration can stop within the error:
        // w^2 / (2 a) <= e; odd in the error.
        for e in [0.3f32, 1.0, 3.0] {
            let w = rate(e, kp, a);
            assert!(w > 0.0 && w < kp * e && w * w / (2.0 * a) <= e, "{e}: {w}");
            assert_eq!(rate(-e, kp, a), -w);
        }
        // Off (0 or not finite) is the proportional law everywhere.
        for off in [0.0, f32::NAN, f32::INFINITY, -1.0] {
            assert_eq!(rate(2.0, kp, off), 2.0 * kp);
        }
        assert!(rate(f32::NAN, kp, a).is_nan());
    }

    #[test]
    fn three_axes_are_each_axis_alone() {
        let (kp, a) = ([10.0f32, 4.0, 1.0], [20.0f32, 0.0, 0.5]);
        for e in [[0.01f32, 0.5, -2.0], [3.0, -0.01, 0.2], [0.0; 3]] {
            let three = rates(&e, &kp, &a);
            for k in 0..3 {
                assert_eq!(three[k], rate(e[k], kp[k], a[k]), "{e:?} axis {k}");
            }
        }
    }
}
