//! Scalar helpers that `core` lacks in `no_std`, written so that they compile to f32 hardware
//! instructions on a Cortex-M4F: `libm::sqrtf` runs in software double precision there.

/// Square root of `x` for finite `x >= 0`; 0 for negative, zero or NaN input, and `x` for +inf.
///
/// A bit-level first guess (within 3.5 %) and two Newton steps (each squaring the relative
/// error: 3.5e-2, 6e-4, 1.8e-7) reach f32 precision using only multiply, add and divide, which
/// the M4F does in hardware.
#[inline]
pub fn sqrt(x: f32) -> f32 {
    // One comparison pair on the common path (normal, finite, positive); NaN fails both.
    if !(f32::MIN_POSITIVE..f32::INFINITY).contains(&x) {
        return sqrt_special(x);
    }
    let mut y = f32::from_bits((x.to_bits() >> 1) + 0x1fbd_1df5);
    y = 0.5 * (y + x / y);
    y = 0.5 * (y + x / y);
    y
}

#[cold]
fn sqrt_special(x: f32) -> f32 {
    if x.is_nan() || x <= 0.0 {
        0.0
    } else if x == f32::INFINITY {
        x
    } else {
        // Subnormal: the bit-level guess is poor there; scale by 2^46 (exact) and back by 2^23.
        sqrt(x * 70_368_744_177_664.0) / 8_388_608.0
    }
}

/// `(sin x, cos x)` for finite `x` of moderate size (|x| < 1e4 rad keeps the error under 1e-6);
/// `(0, 1)` for non-finite `x`.
///
/// Quadrant reduction and Taylor polynomials on `[-pi/4, pi/4]` (truncation below 2e-9): only
/// multiply and add, where `libm::sinf` would run in software double precision on the M4F.
pub fn sin_cos(x: f32) -> (f32, f32) {
    if !x.is_finite() || x.abs() > 1.0e6 {
        return (0.0, 1.0);
    }
    // Nearest quarter turn, rounded by hand: `f32::round` is not in `core`.
    let quarters = x * core::f32::consts::FRAC_2_PI;
    let k = if quarters >= 0.0 {
        (quarters + 0.5) as i32
    } else {
        (quarters - 0.5) as i32
    };
    // Two-part pi/2 so the reduction keeps f32 precision for a few turns.
    let r = (x - k as f32 * 1.570_796_4) + k as f32 * 4.371_139e-8;
    let r2 = r * r;
    let s =
        r * (1.0 + r2 * (-1.0 / 6.0 + r2 * (1.0 / 120.0 + r2 * (-1.0 / 5040.0 + r2 / 362_880.0))));
    let c = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0 + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40_320.0 - r2 / 3_628_800.0))));
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `atan2(y, x)` in `(-pi, pi]`, within 2e-7 rad; 0 when both are zero or either is not finite.
///
/// Octant reduction, then `atan(t) = pi/4 + atan((t - 1)/(t + 1))` above `tan(pi/8)` and an odd
/// Taylor polynomial below it: multiply, add and one divide.
pub fn atan2(y: f32, x: f32) -> f32 {
    use core::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    if !(x.is_finite() && y.is_finite()) || (x == 0.0 && y == 0.0) {
        return 0.0;
    }
    let (ax, ay) = (x.abs(), y.abs());
    // t in [0, 1]: the angle of the smaller over the larger component.
    let (t, swapped) = if ay > ax {
        (ax / ay, true)
    } else {
        (ay / ax, false)
    };
    let (t, base) = if t > 0.414_213_57 {
        ((t - 1.0) / (t + 1.0), FRAC_PI_4)
    } else {
        (t, 0.0)
    };
    let t2 = t * t;
    let poly = t
        * (1.0
            + t2 * (-1.0 / 3.0
                + t2 * (1.0 / 5.0
                    + t2 * (-1.0 / 7.0
                        + t2 * (1.0 / 9.0 + t2 * (-1.0 / 11.0 + t2 * (1.0 / 13.0 - t2 / 15.0)))))));
    let mut a = base + poly;
    if swapped {
        a = FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    if y < 0.0 { -a } else { a }
}

/// Cube root of `x` (sign kept) for finite `x`; 0 for NaN, `x` for infinities.
///
/// A bit-level first guess (within 6 %) and three Newton steps on `y^3 = x` (each roughly
/// squaring the relative error) reach f32 precision with multiply, add and divide only.
pub fn cbrt(x: f32) -> f32 {
    let a = x.abs();
    if !(f32::MIN_POSITIVE..f32::INFINITY).contains(&a) {
        return if x.is_nan() || a < f32::MIN_POSITIVE {
            0.0
        } else {
            x
        };
    }
    let mut y = f32::from_bits(a.to_bits() / 3 + 0x2a51_19f2);
    for _ in 0..3 {
        y = (2.0 * y + a / (y * y)) / 3.0;
    }
    if x < 0.0 { -y } else { y }
}

/// `x` limited to `[lo, hi]` without `f32::clamp`'s panic (it asserts `lo <= hi` and panics on
/// NaN bounds, a panicking path the firmware link check rejects). `hi` wins when the bounds
/// cross; a NaN `x` gives `lo` (or `hi` if `lo` is NaN too).
#[inline]
pub fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    x.max(lo).min(hi)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn cbrt_is_accurate_over_the_range_and_keeps_the_sign() {
        let mut x = 1.0e-30_f32;
        while x < 1.0e30 {
            for v in [x, -x] {
                let got = cbrt(v) as f64;
                let want = (v as f64).cbrt();
                assert!(
                    (got - want).abs() / want.abs() < 1.0e-6,
                    "cbrt({v}) = {got}"
                );
            }
            x *= 1.37;
        }
        assert_eq!(cbrt(0.0), 0.0);
        assert_eq!(cbrt(f32::NAN), 0.0);
        assert_eq!(cbrt(f32::NEG_INFINITY), f32::NEG_INFINITY);
    }

    #[test]
    fn sqrt_is_accurate_to_a_few_ulp_over_the_range() {
        let mut x = 1.0e-30_f32;
        while x < 1.0e30 {
            let got = sqrt(x);
            let want = (x as f64).sqrt();
            let rel = ((got as f64) - want).abs() / want;
            assert!(rel < 5.0e-7, "sqrt({x}) = {got}, want {want}, rel {rel}");
            x *= 1.37;
        }
        // Subnormals, the smallest normal, and the largest finite value.
        for x in [f32::MIN_POSITIVE, 1.0e-40, f32::MAX] {
            let want = (x as f64).sqrt();
            assert!(((sqrt(x) as f64) - want).abs() / want < 1e-6, "{x}");
        }
    }

    #[test]
    fn sqrt_edge_cases_are_defined() {
        assert_eq!(sqrt(0.0), 0.0);
        assert_eq!(sqrt(-1.0), 0.0);
        assert_eq!(sqrt(f32::NAN), 0.0);
        assert_eq!(sqrt(f32::INFINITY), f32::INFINITY);
        assert_eq!(sqrt(4.0), 2.0);
    }
    #[test]
    fn sin_cos_match_std_over_several_turns() {
        let mut x = -20.0_f32;
        while x < 20.0 {
            let (s, c) = sin_cos(x);
            let (ws, wc) = (x as f64).sin_cos();
            assert!((s as f64 - ws).abs() < 1.0e-6, "sin({x}) = {s}, want {ws}");
            assert!((c as f64 - wc).abs() < 1.0e-6, "cos({x}) = {c}, want {wc}");
            x += 0.0137;
        }
        assert_eq!(sin_cos(f32::NAN), (0.0, 1.0));
        assert_eq!(sin_cos(f32::INFINITY), (0.0, 1.0));
    }

    #[test]
    fn atan2_matches_std_in_every_quadrant() {
        for i in 0..720 {
            let angle = (i as f64 - 360.0) * 0.5_f64.to_radians() + 1e-3;
            for radius in [1.0e-3_f64, 1.0, 5.0e3] {
                let (y, x) = ((radius * angle.sin()) as f32, (radius * angle.cos()) as f32);
                let want = (y as f64).atan2(x as f64);
                let got = atan2(y, x) as f64;
                assert!(
                    (got - want).abs() < 3.0e-7,
                    "atan2({y}, {x}) = {got}, want {want}"
                );
            }
        }
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert_eq!(atan2(f32::NAN, 1.0), 0.0);
        assert!((atan2(0.0, -1.0) - core::f32::consts::PI).abs() < 1e-7);
    }

    #[test]
    fn clamp_never_panics_and_limits_finite_values() {
        assert_eq!(clamp(5.0, -1.0, 1.0), 1.0);
        assert_eq!(clamp(-5.0, -1.0, 1.0), -1.0);
        assert_eq!(clamp(f32::NAN, -1.0, 1.0), -1.0);
        assert_eq!(clamp(0.5, 1.0, -1.0), -1.0);
        assert_eq!(clamp(0.5, f32::NAN, f32::NAN), 0.5);
    }
}
