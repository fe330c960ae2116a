//! Seed 004's second-order sliding-mode disturbance observer (SOSMDO, its eq. 15), one per
//! loop it serves: on the body rates it estimates the lumped angular-acceleration disturbance
//! (seed 004's `D_Omega`: rad/s^2 the rigid-body model does not explain), on the velocity the
//! lumped acceleration (m/s^2: drag, wind, mass and thrust error). The loop subtracts the
//! estimate from its demand.
//!
//! For a measured signal `x` whose model rate is `phi` (what the commanded, allocated wrench
//! makes it do):
//!
//! ```text
//! s      = x - z
//! z'     = gamma s + phi + d
//! d'     = chi sat(s / layer)
//! ```
//!
//! so `s' = -gamma s + (D - d)`: the estimate `d` slews at `chi` towards the true `D` while the
//! error is outside the boundary layer (seed 004's `chi sign(s)`, which needs `chi` above the
//! disturbance's rate of change) and inside it is the linear observer `d' = (chi / layer) s`,
//! whose poles (roots of `q^2 + gamma q + chi / layer`) and loop margins the synthesis checks.
//! The layer replaces the sign's chattering by a continuous estimate.
//!
//! The model rate uses the wrench the allocator actually produced, not the one demanded, so
//! rotor saturation is never read as a disturbance (no windup), and the estimate is bounded
//! by [`ObserverGains::max_estimate`]. Non-finite input restarts the observer at the
//! measurement with no estimate.
//!
//! ```
//! use rotorgen_runtime::control::observer::{DisturbanceObserver, ObserverGains};
//! let gains = ObserverGains {
//!     gamma: 40.0, chi: 40.0, layer: 0.1, max_estimate: 10.0, model_lag: 1.0, lead: 0.0,
//! };
//! let mut observer = DisturbanceObserver::new();
//! // A body pushed at 2 m/s^2 that the model says is unforced.
//! let (mut v, dt) = ([0.0f32; 3], 0.001);
//! for _ in 0..2000 {
//!     observer.update(&gains, &v, &[0.0; 3], dt);
//!     v[0] += 2.0 * dt;
//! }
//! assert!((observer.estimate()[0] - 2.0).abs() < 0.02);
//! ```

use super::rotation::{Vec3, all_finite};
use crate::math::clamp;

/// Gains of one observer (the same on each of its three axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverGains {
    /// `gamma`, 1/s: how fast the state estimate follows the measurement.
    pub gamma: f32,
    /// `chi`, the slew rate of the estimate outside the boundary layer, in the estimate's
    /// units per second (rad/s^3 on the rates, m/s^3 on the velocity).
    pub chi: f32,
    /// Boundary-layer width, in the measurement's units (rad/s or m/s); `chi / layer` is the
    /// linear observer's gain inside it, 1/s^2.
    pub layer: f32,
    /// Bound on each component of the estimate (rad/s^2 or m/s^2).
    pub max_estimate: f32,
    /// The rotors' lag as the model sees it: per period, the produced wrench moves this
    /// fraction (`1 - exp(-T / tau_motor)`) of the way to the allocated one. 1 for no lag.
    pub model_lag: f32,
    /// Prediction horizon of the feedforward, s: the loop is fed `d + lead d'_f`, the
    /// estimate where it will be when the correction has acted, which makes up the observer's
    /// own lag (`2 / w_o`) and the loop's on a disturbance that changes (a drag turning with a
    /// circle). `d'_f` is the observer's slew (bounded by `chi`) low-passed at `gamma / 2`
    /// (the observer's bandwidth), so that the prediction does not pass gusts faster than the
    /// observer itself follows. 0 feeds the estimate as it is.
    pub lead: f32,
}

impl ObserverGains {
    /// An observer that never estimates anything (`disturbance_observer = "off"`).
    pub const OFF: ObserverGains = ObserverGains {
        gamma: 0.0,
        chi: 0.0,
        layer: 1.0,
        max_estimate: 0.0,
        model_lag: 1.0,
        lead: 0.0,
    };

    /// Whether these gains estimate anything.
    pub fn is_on(&self) -> bool {
        self.max_estimate > 0.0 && self.chi > 0.0 && self.layer > 0.0
    }
}

/// One observer's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DisturbanceObserver {
    state: Vec3,
    estimate: Vec3,
    slew: Vec3,
    started: bool,
}

impl DisturbanceObserver {
    /// Not started: the first update starts the state at the measurement.
    pub const fn new() -> Self {
        Self {
            state: [0.0; 3],
            estimate: [0.0; 3],
            slew: [0.0; 3],
            started: false,
        }
    }

    /// The disturbance estimate, in the units of `model_rate` (rad/s^2 or m/s^2).
    pub fn estimate(&self) -> Vec3 {
        self.estimate
    }

    /// What the loop subtracts from its demand: the estimate predicted
    /// [`ObserverGains::lead`] ahead with `gains` (those of the last update), within the same
    /// bound (the estimate itself with no lead).
    pub fn feedforward(&self, gains: &ObserverGains) -> Vec3 {
        if gains.lead == 0.0 || !gains.lead.is_finite() {
            return self.estimate;
        }
        // `clamp` maps NaN to the lower bound and infinities to the bounds: finite out.
        let bound = clamp(gains.max_estimate, 0.0, f32::MAX);
        let lead = gains.lead;
        let [e0, e1, e2] = self.estimate;
        let [s0, s1, s2] = self.slew;
        [
            within(e0 + lead * s0, bound),
            within(e1 + lead * s1, bound),
            within(e2 + lead * s2, bound),
        ]
    }

    /// One period `dt` (s): `measured` is the signal now, `model_rate` its rate of change over
    /// the period just ended as the model explains it from the wrench produced. Returns the
    /// estimate (zero with gains that are off, or on non-finite input, which restarts the
    /// observer); [`DisturbanceObserver::feedforward`] is what the loop subtracts.
    pub fn update(
        &mut self,
        gains: &ObserverGains,
        measured: &Vec3,
        model_rate: &Vec3,
        dt: f32,
    ) -> Vec3 {
        let usable = gains.is_on()
            && all_finite(measured)
            && all_finite(model_rate)
            && dt.is_finite()
            && dt > 0.0
            && gains.gamma.is_finite()
            && gains.chi.is_finite()
            && gains.lead.is_finite()
            && gains.max_estimate.is_finite();
        if !usable {
            *self = Self::new();
            return [0.0; 3];
        }
        if !self.started {
            self.state = *measured;
            self.started = true;
        }
        let bound = gains.max_estimate;
        let predicts = gains.lead != 0.0;
        let wf = 0.5 * gains.gamma * dt;
        let smoothing = wf / (1.0 + wf);
        for k in 0..3 {
            let (x, phi) = (at(measured, k), at(model_rate, k));
            let (z, d) = (at(&self.state, k), at(&self.estimate, k));
            let s = x - z;
            let z_next = z + dt * (gains.gamma * s + phi + d);
            let slew = gains.chi * within(s / gains.layer, 1.0);
            let d_next = d + dt * slew;
            // A measurement jump far beyond the model (a reset, a glitch) must not leave the
            // state behind: it restarts at the measurement.
            set(
                &mut self.state,
                k,
                if z_next.is_finite() { z_next } else { x },
            );
            let d_next = within(d_next, bound);
            set(&mut self.estimate, k, d_next);
            // The slew low-passed at the observer's bandwidth (backward Euler, stable for
            // any period); only a prediction uses it.
            if predicts {
                let sf = at(&self.slew, k) + smoothing * (slew - at(&self.slew, k));
                set(&mut self.slew, k, sf);
            }
        }
        if !all_finite(&self.estimate) || !all_finite(&self.slew) {
            *self = Self::new();
            return [0.0; 3];
        }
        self.estimate
    }
}

/// `x` within `[-bound, bound]`: [`clamp`]'s result bit for bit, with the in-range case (every
/// period in steady flight) decided by one comparison instead of two compare-and-selects.
#[inline(always)]
fn within(x: f32, bound: f32) -> f32 {
    if x.abs() <= bound {
        x
    } else {
        clamp(x, -bound, bound)
    }
}

fn at(v: &Vec3, k: usize) -> f32 {
    v.get(k).copied().unwrap_or(0.0)
}

fn set(v: &mut Vec3, k: usize, x: f32) {
    if let Some(slot) = v.get_mut(k) {
        *slot = x;
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    const GAINS: ObserverGains = ObserverGains {
        gamma: 40.0,
        chi: 40.0,
        layer: 0.1,
        max_estimate: 10.0,
        model_lag: 1.0,
        lead: 0.0,
    };

    /// A point mass `x'' = u + D(t)` under `x' = v`, observed on v with `phi = u`.
    fn fly(d: impl Fn(f32) -> Vec3, u: impl Fn(f32) -> Vec3, seconds: f32) -> (Vec3, Vec3) {
        fly_with(&GAINS, d, u, seconds)
    }

    /// The same with `gains`, returning the feedforward.
    fn fly_with(
        gains: &ObserverGains,
        d: impl Fn(f32) -> Vec3,
        u: impl Fn(f32) -> Vec3,
        seconds: f32,
    ) -> (Vec3, Vec3) {
        let mut o = DisturbanceObserver::new();
        let dt = 0.001;
        let mut v = [0.0f32; 3];
        let steps = (seconds / dt) as usize;
        let mut last_u = [0.0f32; 3];
        for k in 0..steps {
            let t = k as f32 * dt;
            o.update(gains, &v, &last_u, dt);
            let (uk, dk) = (u(t), d(t));
            for i in 0..3 {
                v[i] += dt * (uk[i] + dk[i]);
            }
            last_u = uk;
        }
        (o.feedforward(gains), d(seconds))
    }

    #[test]
    fn the_lead_makes_up_the_observers_lag_on_a_turning_disturbance() {
        // 1 rad/s against a 20 rad/s double pole: the estimate lags `2 / w_o` = 0.1 s (10 %
        // error); a prediction of that lag cancels it to first order in `w / w_o` (the filter
        // on the slew only acts at second order), leaving under 2 %.
        let led = ObserverGains {
            lead: 2.0 / 20.0,
            ..GAINS
        };
        let worst = |gains: &ObserverGains| {
            (0..20)
                .map(|k| 8.0 + 0.1 * k as f32)
                .map(|t| {
                    let (ff, truth) = fly_with(gains, |t| [t.sin(), 0.0, 0.0], |_| [0.0; 3], t);
                    (ff[0] - truth[0]).abs()
                })
                .fold(0.0f32, f32::max)
        };
        let (plain, predicted) = (worst(&GAINS), worst(&led));
        assert!(plain > 0.08, "{plain}");
        assert!(predicted < 0.02, "{predicted} against {plain}");
        // A constant disturbance is fed forward as it is: the prediction adds nothing.
        let (ff, truth) = fly_with(&led, |_| [1.5, -0.7, 3.0], |_| [0.0; 3], 3.0);
        for k in 0..3 {
            assert!((ff[k] - truth[k]).abs() < 1e-2, "{ff:?}");
        }
    }

    #[test]
    fn a_constant_disturbance_is_estimated_on_each_axis_whatever_the_input() {
        let (estimate, truth) = fly(
            |_| [1.5, -0.7, 3.0],
            |t| [2.0 * (3.0 * t).sin(), -1.0, 0.0],
            3.0,
        );
        for k in 0..3 {
            assert!((estimate[k] - truth[k]).abs() < 1e-2, "{estimate:?}");
        }
    }

    #[test]
    fn a_slow_sinusoid_is_tracked_with_a_small_lag() {
        // 1 rad/s against the linear observer's 20 rad/s double pole: about 10 % lag.
        let (estimate, truth) = fly(|t| [t.sin(), 0.0, 0.0], |_| [0.0; 3], 10.0);
        assert!(
            (estimate[0] - truth[0]).abs() < 0.12,
            "{estimate:?} {truth:?}"
        );
    }

    #[test]
    fn the_estimate_is_bounded_and_off_gains_estimate_nothing() {
        let (estimate, _) = fly(|_| [100.0, -100.0, 0.0], |_| [0.0; 3], 2.0);
        assert_eq!(estimate[0], 10.0);
        assert_eq!(estimate[1], -10.0);
        let mut o = DisturbanceObserver::new();
        for _ in 0..100 {
            assert_eq!(
                o.update(&ObserverGains::OFF, &[1.0; 3], &[5.0; 3], 0.001),
                [0.0; 3]
            );
        }
    }

    #[test]
    fn non_finite_input_restarts_without_an_estimate() {
        let mut o = DisturbanceObserver::new();
        for _ in 0..500 {
            o.update(&GAINS, &[0.0; 3], &[-1.0, 0.0, 0.0], 0.001);
        }
        assert!(o.estimate()[0] > 0.5, "{:?}", o.estimate());
        for bad in [f32::NAN, f32::INFINITY, f32::MAX] {
            let e = o.update(&GAINS, &[bad, 0.0, 0.0], &[0.0; 3], 0.001);
            assert!(e.iter().all(|x| x.is_finite()), "{e:?}");
        }
        assert_eq!(o.update(&GAINS, &[0.0; 3], &[f32::NAN; 3], 0.001), [0.0; 3]);
        assert_eq!(o.update(&GAINS, &[0.0; 3], &[0.0; 3], f32::NAN), [0.0; 3]);
    }
}
