//! The box each rotor's `u = w^2` must stay in for one call: speed limits, the rate limit over
//! one control period around the previous speed, and failed rotors, combined.

use super::Bounds;
use crate::real::Real;

/// Bounds for one period.
///
/// - `omega_min`, `omega_max`: speed limits, rad/s;
/// - `previous_speed`: the speeds commanded last period, rad/s (`None` for no rate limit);
/// - `max_step`: the largest speed change per period, rad/s (`max_acceleration * period`);
/// - `failed_mask`: bit `i` set = rotor `i + 1` stopped (`lo = hi = 0`).
///
/// A previous speed outside the speed limits is brought inside first, so the box is never empty.
/// Non-finite inputs pin the affected rotor at its lower speed limit.
pub fn bounds<const N: usize>(
    omega_min: &[f32; N],
    omega_max: &[f32; N],
    previous_speed: Option<&[f32; N]>,
    max_step: &[f32; N],
    failed_mask: u32,
) -> Bounds<N> {
    let mut out = Bounds {
        lo: [0.0; N],
        hi: [0.0; N],
    };
    for i in 0..crate::unroll::count::<N>() {
        let (Some(&w_min), Some(&w_max)) = (omega_min.get(i), omega_max.get(i)) else {
            continue;
        };
        let failed = i < 32 && failed_mask & (1u32 << i) != 0;
        if failed {
            continue;
        }
        let w_min = if w_min.is_finite() {
            w_min.max_number(0.0)
        } else {
            0.0
        };
        let w_max = if w_max.is_finite() {
            w_max.max_number(w_min)
        } else {
            w_min
        };
        let (mut a, mut b) = (w_min, w_max);
        if let Some(prev) = previous_speed {
            let p = prev.get(i).copied().unwrap_or(w_min);
            let step = max_step.get(i).copied().unwrap_or(0.0);
            if p.is_finite() && step.is_finite() && step >= 0.0 {
                let p = crate::math::clamp(p, w_min, w_max);
                // Every operand finite here: the NaN-free compare and select.
                a = (p - step).max_number(w_min);
                b = (p + step).min_number(w_max);
            } else {
                b = w_min;
            }
        }
        if let (Some(lo), Some(hi)) = (out.lo.get_mut(i), out.hi.get_mut(i)) {
            *lo = a * a;
            *hi = b * b;
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn rate_box_is_centred_on_the_previous_speed_and_clipped_by_the_limits() {
        let b = bounds(
            &[100.0, 100.0, 100.0],
            &[1000.0, 1000.0, 1000.0],
            Some(&[500.0, 110.0, 2000.0]),
            &[30.0, 30.0, 30.0],
            0b010,
        );
        assert_eq!(b.lo[0], 470.0 * 470.0);
        assert_eq!(b.hi[0], 530.0 * 530.0);
        // Rotor 2 failed.
        assert_eq!((b.lo[1], b.hi[1]), (0.0, 0.0));
        // Previous speed above the limit is brought inside first.
        assert_eq!(b.lo[2], 970.0 * 970.0);
        assert_eq!(b.hi[2], 1000.0 * 1000.0);
    }

    #[test]
    fn non_finite_inputs_pin_the_rotor_at_idle() {
        let b = bounds(&[100.0], &[1000.0], Some(&[f32::NAN]), &[30.0], 0);
        assert_eq!((b.lo[0], b.hi[0]), (1.0e4, 1.0e4));
        let b = bounds(&[100.0], &[f32::INFINITY], None, &[30.0], 0);
        assert_eq!((b.lo[0], b.hi[0]), (1.0e4, 1.0e4));
    }
}
