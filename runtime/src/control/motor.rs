//! Motor map: rotor speed command -> ESC throttle.
//!
//! Open loop by seed 000's affine ESC model: a motor at throttle `sigma` settles at
//! `w = C_R sigma + w_b`, so the throttle for speed `w` is `sigma = a w + b` with `a = 1 / C_R`
//! and `b = -w_b / C_R`. When the firmware measures rotor speed, [`SpeedLoop`] adds a PI
//! correction on the speed error around that feedforward (seed 000's closed-loop motor control).
//!
//! ```
//! use rotorgen_runtime::control::motor::MotorMap;
//! let map = MotorMap { slope: [1.0e-3; 4], offset: [0.0; 4] };
//! let throttle = map.throttle(&[500.0, 0.0, 2000.0, f32::NAN], 0b0010);
//! assert_eq!(throttle, [0.5, 0.0, 1.0, 0.0]);
//! ```

/// Per-rotor affine throttle map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorMap<const N: usize> {
    /// `a`: throttle per rad/s.
    pub slope: [f32; N],
    /// `b`: throttle at zero speed.
    pub offset: [f32; N],
}

impl<const N: usize> MotorMap<N> {
    /// Throttle in `[0, 1]` for each speed (rad/s); 0 for rotors in `failed_mask` (bit `i` =
    /// rotor `i + 1`) and for non-finite speeds.
    pub fn throttle(&self, speed: &[f32; N], failed_mask: u32) -> [f32; N] {
        let mut out = [0.0; N];
        for i in 0..crate::unroll::count::<N>() {
            let (Some(t), Some(w), Some(a), Some(b)) = (
                out.get_mut(i),
                speed.get(i),
                self.slope.get(i),
                self.offset.get(i),
            ) else {
                continue;
            };
            let failed = i < 32 && failed_mask & (1 << i) != 0;
            let sigma = a * w + b;
            *t = if failed || !sigma.is_finite() {
                0.0
            } else {
                crate::math::clamp(sigma, 0.0, 1.0)
            };
        }
        out
    }
}

/// Gains of the closed-loop speed controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedGains {
    /// Throttle per rad/s of speed error.
    pub kp: f32,
    /// Throttle per rad of integrated speed error.
    pub ki: f32,
    /// Bound on the integral's share of the throttle.
    pub max_integral: f32,
}

/// Closed-loop rotor speed control: the open-loop throttle plus PI on the measured speed error,
/// with the integral held while the throttle is clipped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLoop<const N: usize> {
    /// Integral share of each throttle.
    pub integral: [f32; N],
}

impl<const N: usize> Default for SpeedLoop<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> SpeedLoop<N> {
    /// Zero integral.
    pub const fn new() -> Self {
        Self { integral: [0.0; N] }
    }

    /// Throttles for `command` given `measured` speeds (rad/s), `dt` in s. A non-finite
    /// measurement falls back to the open-loop throttle for that rotor.
    pub fn step(
        &mut self,
        map: &MotorMap<N>,
        gains: &SpeedGains,
        command: &[f32; N],
        measured: &[f32; N],
        failed_mask: u32,
        dt: f32,
    ) -> [f32; N] {
        let mut out = map.throttle(command, failed_mask);
        for (((t, i), c), w) in out
            .iter_mut()
            .zip(self.integral.iter_mut())
            .zip(command)
            .zip(measured)
        {
            let error = c - w;
            if *t == 0.0 && *c <= 0.0 || !error.is_finite() || !dt.is_finite() {
                continue;
            }
            let raw = *t + gains.kp * error + *i;
            let clipped = crate::math::clamp(raw, 0.0, 1.0);
            let increment = gains.ki * error * dt;
            if raw == clipped || (increment > 0.0) != (raw > clipped) {
                let bound = gains.max_integral.abs();
                *i = crate::math::clamp(*i + increment, -bound, bound);
            }
            *t = clipped;
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn speed_loop_removes_an_esc_gain_error() {
        // The real motor makes only 80 % of the modelled speed per throttle.
        let map = MotorMap {
            slope: [1.0e-3],
            offset: [0.0],
        };
        let gains = SpeedGains {
            kp: 2.0e-4,
            ki: 2.0e-2,
            max_integral: 0.5,
        };
        let mut speed_loop = SpeedLoop::new();
        let mut w = 0.0f32;
        for _ in 0..5000 {
            let t = speed_loop.step(&map, &gains, &[600.0], &[w], 0, 0.001);
            // First-order motor, 30 ms.
            w += (800.0 * t[0] - w) * (0.001 / 0.03);
        }
        assert!((w - 600.0).abs() < 1.0, "{w}");
        assert!(speed_loop.integral[0] > 0.1);
    }
}
