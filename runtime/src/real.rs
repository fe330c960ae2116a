//! The scalar type the control laws are written over. Vehicles run `f32`; the host also runs
//! the identical algorithms in `f64` to tell algorithmic error from rounding error.

use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A floating-point scalar: `f32` on the vehicle, `f64` in host-side checks.
pub trait Real:
    Copy
    + PartialOrd
    + Default
    + core::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// 0.5.
    const HALF: Self;
    /// Positive infinity.
    const INFINITY: Self;
    /// The machine epsilon: the gap between 1 and the next larger value.
    const EPSILON: Self;
    /// Dekker's splitting constant `2^ceil(p/2) + 1` for a `p`-bit significand.
    const SPLITTER: Self;
    /// Converts an `f32` constant.
    fn from_f32(x: f32) -> Self;
    /// Converts an `f64` value (rounding to nearest for `f32`); host-side table building only.
    fn from_f64(x: f64) -> Self;
    /// The value as `f64` (exact).
    fn to_f64(self) -> f64;
    /// Whether the value is neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// Whether the value is NaN.
    fn is_nan(self) -> bool;
    /// Absolute value.
    fn abs(self) -> Self;
    /// The larger of two values (the other one if either is NaN).
    fn max(self, other: Self) -> Self;
    /// The smaller of two values (the other one if either is NaN).
    fn min(self, other: Self) -> Self;
    /// The larger of two values neither of which is NaN (with a NaN operand, either may be
    /// returned): one compare and select (`maxss` on x86-64), where [`Real::max`] also has to
    /// test for NaN.
    fn max_number(self, other: Self) -> Self {
        if self > other { self } else { other }
    }
    /// The smaller of two values neither of which is NaN; see [`Real::max_number`].
    fn min_number(self, other: Self) -> Self {
        if self < other { self } else { other }
    }
    /// Restricts to `[lo, hi]` (`lo <= hi` required, neither NaN; NaN becomes `lo`).
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        if self.is_nan() {
            lo
        } else {
            self.max_number(lo).min_number(hi)
        }
    }
    /// Square root (0 for negative or NaN input), without `libm`.
    fn sqrt(self) -> Self;
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const INFINITY: Self = f32::INFINITY;
    const EPSILON: Self = f32::EPSILON;
    const SPLITTER: Self = 4097.0;
    fn from_f32(x: f32) -> Self {
        x
    }
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
    fn abs(self) -> Self {
        f32::abs(self)
    }
    fn max(self, other: Self) -> Self {
        f32::max(self, other)
    }
    fn min(self, other: Self) -> Self {
        f32::min(self, other)
    }
    #[inline]
    fn sqrt(self) -> Self {
        crate::math::sqrt(self)
    }
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const INFINITY: Self = f64::INFINITY;
    const EPSILON: Self = f64::EPSILON;
    const SPLITTER: Self = 134_217_729.0;
    fn from_f32(x: f32) -> Self {
        x as f64
    }
    fn from_f64(x: f64) -> Self {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    fn min(self, other: Self) -> Self {
        f64::min(self, other)
    }
    fn sqrt(self) -> Self {
        if self.is_nan() || self <= 0.0 {
            return 0.0;
        }
        if self == f64::INFINITY {
            return self;
        }
        // f32 first guess where it is representable, then Newton steps in f64.
        let mut y = if self > 1e-30 && self < 1e30 {
            crate::math::sqrt(self as f32) as f64
        } else {
            self.max(1.0)
        };
        for _ in 0..60 {
            let next = 0.5 * (y + self / y);
            if next == y {
                break;
            }
            y = next;
        }
        y
    }
}

/// `a + b` as an unevaluated sum `(s, e)` with `s = fl(a + b)` and `s + e = a + b` exactly
/// (Knuth's TwoSum; no branches, no fused multiply-add needed).
pub fn two_sum<T: Real>(a: T, b: T) -> (T, T) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// `a * b` as an unevaluated sum `(p, e)` with `p = fl(a * b)` and `p + e = a * b` exactly
/// barring overflow (Dekker's TwoProduct by splitting; the M4F has no exposed fused
/// multiply-add in `core`).
pub fn two_product<T: Real>(a: T, b: T) -> (T, T) {
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    (p, ((ah * bh - p) + ah * bl + al * bh) + al * bl)
}

fn split<T: Real>(a: T) -> (T, T) {
    let c = T::SPLITTER * a;
    let hi = c - (c - a);
    (hi, a - hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_free_transformations_are_exact() {
        let (s, e) = two_sum(1.0f32, 1.0e-8);
        assert_eq!(s, 1.0);
        assert_eq!(e, 1.0e-8);
        let a = 1.0f32 + f32::EPSILON;
        let (p, e) = two_product(a, a);
        // (1 + eps)^2 = 1 + 2 eps + eps^2; eps^2 is lost in p and recovered in e.
        assert_eq!(p, 1.0 + 2.0 * f32::EPSILON);
        assert_eq!(e, f32::EPSILON * f32::EPSILON);
    }

    /// The compare-and-select forms agree with `f32::max`/`min` on numbers, and the clamp built
    /// on them still keeps every input, NaN and infinities included, inside the box.
    #[test]
    fn compare_and_select_agree_with_max_and_min_on_numbers() {
        let values = [
            -3.5f32,
            -1.0,
            -0.0,
            0.0,
            1.0e-30,
            0.25,
            1.0,
            7.0,
            f32::INFINITY,
        ];
        for &a in &values {
            for &b in &values {
                // Equal operands (0.0 and -0.0 included) may return either: compare values.
                assert_eq!(a.max_number(b), f32::max(a, b), "{a} {b}");
                assert_eq!(a.min_number(b), f32::min(a, b), "{a} {b}");
            }
        }
        for x in [f32::NAN, f32::NEG_INFINITY, -2.0, 0.5, 3.0, f32::INFINITY] {
            let c = x.clamp_to(0.0, 1.0);
            assert!((0.0..=1.0).contains(&c), "{x} -> {c}");
        }
        assert_eq!(f32::NAN.clamp_to(0.25, 1.0), 0.25);
        assert_eq!(2.0f32.clamp_to(0.25, 1.0), 1.0);
        assert_eq!(0.5f32.clamp_to(0.25, 1.0), 0.5);
    }
}
