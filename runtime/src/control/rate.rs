//! Angular-rate loop: PID on the body-rate error, with the derivative on the measurement through
//! a first-order filter, symmetric saturation of the error and of the output (the `satgd` of
//! seed 000), and an integrator that stops winding up when the output saturates or the
//! allocator reports the torque it asked for as unallocated.
//!
//! ```
//! use rotorgen_runtime::control::rate::{RateController, RateGains};
//! let gains = RateGains::<f32>::uniform(0.05, 0.02, 0.001, 30.0, 1000.0, 4.0, 0.5);
//! let mut rate = RateController::new();
//! let out = rate.step(&gains, &[0.0, 0.0, 0.0], &[0.2, 0.0, 0.0], &[0.0; 3], 0.001);
//! assert!(out.torque[0] < 0.0); // rolling right too fast: torque to the left
//! ```

use crate::real::Real;

/// Per-axis gains and limits (roll, pitch, yaw); torques in N m, rates in rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateGains<T = f32> {
    /// Proportional gain, N m/(rad/s).
    pub kp: [T; 3],
    /// Integral gain, N m/rad.
    pub ki: [T; 3],
    /// Derivative gain, N m/(rad/s^2).
    pub kd: [T; 3],
    /// Derivative filter coefficient per second: the filter is `d/dt` followed by
    /// `wc / (s + wc)` with this `wc`, rad/s.
    pub derivative_cutoff: T,
    /// Rate errors are clipped to `[-e, e]`, rad/s (seed 000's `a10`).
    pub error_limit: [T; 3],
    /// Torque demands are clipped to `[-t, t]`, N m (seed 000's `a11` / `tau_max`).
    pub output_limit: [T; 3],
    /// The integral term is kept within `[-i, i]`, N m.
    pub integral_limit: [T; 3],
}

impl<T: Real> RateGains<T> {
    /// The same gains on all three axes.
    pub fn uniform(
        kp: T,
        ki: T,
        kd: T,
        derivative_cutoff: T,
        error_limit: T,
        output_limit: T,
        integral_limit: T,
    ) -> Self {
        Self {
            kp: [kp; 3],
            ki: [ki; 3],
            kd: [kd; 3],
            derivative_cutoff,
            error_limit: [error_limit; 3],
            output_limit: [output_limit; 3],
            integral_limit: [integral_limit; 3],
        }
    }
}

/// What one step produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateOutput<T = f32> {
    /// Body torque demand, N m.
    pub torque: [T; 3],
    /// Axes whose output was clipped.
    pub saturated: [bool; 3],
    /// Some input was not finite: the torque is zero and no state was updated.
    pub input_fault: bool,
}

/// The loop's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateController<T = f32> {
    /// Integral term (already multiplied by `ki`), N m.
    pub integral: [T; 3],
    derivative: [T; 3],
    previous_rate: [T; 3],
    started: bool,
}

impl<T: Real> Default for RateController<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// Largest body rate the loop takes as a measurement, rad/s (about 5,700 deg/s).
const MAX_RATE: f32 = 100.0;

fn clip<T: Real>(x: T, limit: T) -> T {
    let l = limit.abs();
    x.clamp_to(-l, l)
}

impl<T: Real> RateController<T> {
    /// Zero integral, no derivative history.
    pub const fn new() -> Self {
        Self {
            integral: [T::ZERO; 3],
            derivative: [T::ZERO; 3],
            previous_rate: [T::ZERO; 3],
            started: false,
        }
    }

    /// Back to [`RateController::new`].
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// One step: `setpoint` and measured `rate` (rad/s, body), `unallocated` the torque the
    /// allocator could not produce last step (N m, body; zeros if unknown), `dt` in s.
    ///
    /// The integral on an axis holds still while integrating would push further into a clipped
    /// output, or into torque the allocator already reported it could not make (more than 1 % of
    /// the output limit, in the direction the integral pushes).
    pub fn step(
        &mut self,
        gains: &RateGains<T>,
        setpoint: &[T; 3],
        rate: &[T; 3],
        unallocated: &[T; 3],
        dt: T,
    ) -> RateOutput<T> {
        let finite = setpoint
            .iter()
            .chain(rate.iter())
            .chain(unallocated.iter())
            .all(|v| v.is_finite())
            && dt.is_finite()
            && dt > T::ZERO;
        if !finite {
            return RateOutput {
                torque: [T::ZERO; 3],
                saturated: [false; 3],
                input_fault: true,
            };
        }
        // Filtered derivative of the measurement: exact discretisation would need exp(); the
        // bilinear-free form alpha = wc dt / (1 + wc dt) is stable for any dt.
        let wcdt = gains.derivative_cutoff.max(T::ZERO) * dt;
        let alpha = wcdt / (T::ONE + wcdt);
        let mut out = RateOutput {
            torque: [T::ZERO; 3],
            saturated: [false; 3],
            input_fault: false,
        };
        for k in 0..3 {
            let get = |a: &[T; 3]| a.get(k).copied().unwrap_or(T::ZERO);
            // Rates beyond any gyro's range are clipped so that the derivative below cannot
            // overflow and stay infinite in the filter state.
            let w = clip(get(rate), T::from_f32(MAX_RATE));
            let error = clip(get(setpoint) - w, get(&gains.error_limit));
            let raw_derivative = if self.started {
                (w - get(&self.previous_rate)) / dt
            } else {
                T::ZERO
            };
            let d = get(&self.derivative) + alpha * (raw_derivative - get(&self.derivative));
            let integral = get(&self.integral);
            let unclipped = get(&gains.kp) * error + integral - get(&gains.kd) * d;
            let limit = get(&gains.output_limit).abs();
            let torque = clip(unclipped, limit);
            let saturated = unclipped != torque;
            // Integrate only when it does not push further into a limit.
            let increment = get(&gains.ki) * error * dt;
            let into_clip = saturated && (increment > T::ZERO) == (unclipped > T::ZERO);
            let lost = get(unallocated);
            let into_unallocated =
                lost.abs() > T::from_f32(0.01) * limit && (increment > T::ZERO) == (lost > T::ZERO);
            let next_integral = if into_clip || into_unallocated {
                integral
            } else {
                clip(integral + increment, get(&gains.integral_limit))
            };
            if let Some(s) = self.integral.get_mut(k) {
                *s = next_integral;
            }
            if let Some(s) = self.derivative.get_mut(k) {
                *s = d;
            }
            if let Some(s) = self.previous_rate.get_mut(k) {
                *s = w;
            }
            if let Some(s) = out.torque.get_mut(k) {
                *s = torque;
            }
            if let Some(s) = out.saturated.get_mut(k) {
                *s = saturated;
            }
        }
        self.started = true;
        out
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    fn gains() -> RateGains<f64> {
        RateGains::uniform(0.05, 0.2, 0.001, 50.0, 10.0, 0.5, 0.3)
    }

    /// Closes the loop on `J dw/dt = tau + disturbance` (one axis, J = 0.01).
    fn fly(
        g: &RateGains<f64>,
        disturbance: f64,
        setpoint: f64,
        seconds: f64,
    ) -> (f64, RateController<f64>) {
        let mut c = RateController::new();
        let (mut w, dt) = (0.0, 0.001);
        for _ in 0..(seconds / dt) as usize {
            let out = c.step(g, &[setpoint, 0.0, 0.0], &[w, 0.0, 0.0], &[0.0; 3], dt);
            w += (out.torque[0] + disturbance) / 0.01 * dt;
        }
        (w, c)
    }

    #[test]
    fn integral_action_removes_a_constant_disturbance() {
        let (w, c) = fly(&gains(), 0.05, 1.0, 5.0);
        assert!((w - 1.0).abs() < 1e-3, "rate {w}");
        // The integral ends up cancelling the disturbance.
        assert!((c.integral[0] + 0.05).abs() < 1e-3, "{}", c.integral[0]);
    }

    #[test]
    fn proportional_only_leaves_the_textbook_offset() {
        let mut g = gains();
        g.ki = [0.0; 3];
        let (w, _) = fly(&g, 0.05, 1.0, 5.0);
        // kp (1 - w) + d = 0 at steady state: w = 1 + d / kp = 2.
        assert!((w - 2.0).abs() < 1e-3, "rate {w}");
    }

    #[test]
    fn outputs_and_integral_stay_within_their_limits() {
        let g = gains();
        let mut c = RateController::new();
        for k in 0..5000 {
            let out = c.step(
                &g,
                &[100.0, -100.0, 0.0],
                &[0.0, 0.0, (k as f64).sin() * 50.0],
                &[0.0; 3],
                0.001,
            );
            for a in 0..3 {
                assert!(out.torque[a].abs() <= 0.5 + 1e-12);
                assert!(c.integral[a].abs() <= 0.3 + 1e-12);
            }
        }
    }

    #[test]
    fn no_windup_while_saturated_or_unallocated() {
        let mut g = gains();
        g.error_limit = [100.0; 3];
        let mut c = RateController::new();
        // Huge error: the output clips at once, so the integral must not grow.
        let out = c.step(&g, &[100.0, 0.0, 0.0], &[0.0; 3], &[0.0; 3], 0.001);
        assert!(out.saturated[0]);
        c.step(&g, &[100.0, 0.0, 0.0], &[0.0; 3], &[0.0; 3], 0.001);
        assert_eq!(c.integral[0], 0.0);
        // Small error, but the allocator could not make the torque asked for: hold too.
        let mut c = RateController::new();
        c.step(&g, &[0.1, 0.0, 0.0], &[0.0; 3], &[0.2, 0.0, 0.0], 0.001);
        assert_eq!(c.integral[0], 0.0);
        // Unallocated torque in the other direction does not stop it.
        c.step(&g, &[0.1, 0.0, 0.0], &[0.0; 3], &[-0.2, 0.0, 0.0], 0.001);
        assert!(c.integral[0] > 0.0);
    }

    #[test]
    fn derivative_acts_on_the_measurement_not_the_setpoint() {
        let g = gains();
        let mut c = RateController::new();
        c.step(&g, &[0.0; 3], &[0.0; 3], &[0.0; 3], 0.001);
        // A setpoint jump gives a proportional kick only.
        let jump = c.step(&g, &[1.0, 0.0, 0.0], &[0.0; 3], &[0.0; 3], 0.001);
        assert!((jump.torque[0] - 0.05).abs() < 1e-12, "{}", jump.torque[0]);
        // A measured rate increase is damped (negative contribution).
        let mut c = RateController::new();
        c.step(&g, &[0.0; 3], &[0.0; 3], &[0.0; 3], 0.001);
        let out = c.step(&g, &[0.0; 3], &[0.01, 0.0, 0.0], &[0.0; 3], 0.001);
        assert!(out.torque[0] < -0.05 * 0.01, "{}", out.torque[0]);
    }

    #[test]
    fn non_finite_input_gives_zero_torque_and_keeps_the_state() {
        let g = gains();
        let mut c = RateController::new();
        c.step(&g, &[0.1, 0.0, 0.0], &[0.0; 3], &[0.0; 3], 0.001);
        let before = c;
        for bad in [f64::NAN, f64::INFINITY] {
            let out = c.step(&g, &[bad, 0.0, 0.0], &[0.0; 3], &[0.0; 3], 0.001);
            assert!(out.input_fault && out.torque == [0.0; 3]);
            let out = c.step(&g, &[0.0; 3], &[0.0; 3], &[0.0; 3], bad);
            assert!(out.input_fault);
            assert_eq!(c, before);
        }
    }
}
