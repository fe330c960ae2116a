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

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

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
}
