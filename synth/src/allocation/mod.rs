//! The allocation problem as rotorgen poses it, defined once for every allocator:
//!
//! ```text
//! minimise   || W_v (B u - v) ||^2  +  gamma || W_u (u - u_pref) ||^2
//! subject to lo_i <= u_i <= hi_i
//! ```
//!
//! `W_v = priority_k / scale_k` per wrench axis `k`, where `scale_k = sum_i |B_ki| u_max_i` is the
//! most that axis can see with every rotor at full speed, so priorities compare like with like;
//! `W_u = 1 / u_max_i`. This module builds the problem from a spec ([`AllocationProblem`]),
//! evaluates its objective, and hands it to the clarabel reference ([`mod@reference`]), the embedded
//! solver's tables ([`embedded`]) and the baselines ([`baselines`]).

pub mod baselines;
pub mod demands;
pub mod embedded;
pub mod reference;

use nalgebra::{DMatrix, DVector};

use crate::analysis::{hover_wrench, minimum_norm_solution};
use crate::effectiveness::{WRENCH_AXES, effectiveness};
use crate::spec::Airframe;

/// Default priority per wrench axis (Fx, Fy, Fz, Mx, My, Mz) after row normalisation: roll and
/// pitch first, then thrust (and lateral force on frames that make it), then yaw.
///
/// The spread is 30 : 5 : 1, i.e. 900 : 25 : 1 in the squared objective. The vehicle solves in
/// f32, which resolves a bound multiplier only to about `eps * max |c_i|^2` (the largest squared
/// weighted column, which grows with the square of the top priority), while on degenerate free
/// sets the multipliers that decide the optimum are of order `gamma`. Measured: at 100 : 10 : 1
/// the f32 solver missed the optimum on up to 12 demands in 10,000; at 30 : 5 : 1 on none of
/// 1.6 million (`cargo test --release -p synth --test allocation_certification -- --ignored`).
pub const DEFAULT_PRIORITY: [f64; 6] = [5.0, 5.0, 5.0, 30.0, 30.0, 1.0];

/// Default `gamma`: small enough that the preference term only chooses among equally good
/// solutions (moving one rotor across its whole range costs as much as a yaw error of 0.3 % of
/// the yaw scale), large enough to keep every subproblem well posed in f32.
pub const DEFAULT_REGULARIZATION: f64 = 1e-4;

/// An axis whose normalised row is within this fraction of the span of higher-priority rows is
/// treated as not independently producible and dropped, never inverted.
pub const INDEPENDENCE_THRESHOLD: f64 = 1e-3;

/// Allocation settings; every field has a documented default (see [`Default`]).
#[derive(Debug, Clone, PartialEq)]
pub struct AllocationSettings {
    /// Priority per wrench axis, `>= 0`; default [`DEFAULT_PRIORITY`].
    pub priority: [f64; 6],
    /// `gamma`, default [`DEFAULT_REGULARIZATION`].
    pub regularization: f64,
}

impl Default for AllocationSettings {
    fn default() -> Self {
        Self {
            priority: DEFAULT_PRIORITY,
            regularization: DEFAULT_REGULARIZATION,
        }
    }
}

impl AllocationSettings {
    /// Defaults overridden by the spec's `[allocation]` section.
    pub fn from_spec(airframe: &Airframe) -> Self {
        let mut s = Self::default();
        for (p, o) in s.priority.iter_mut().zip(airframe.allocation.priority) {
            if let Some(o) = o {
                *p = o;
            }
        }
        if let Some(g) = airframe.allocation.regularization {
            s.regularization = g;
        }
        s
    }

    /// Sets the priority of one wrench axis (0 = Fx ... 5 = Mz).
    pub fn with_priority(mut self, axis: usize, priority: f64) -> Self {
        if let Some(p) = self.priority.get_mut(axis) {
            *p = priority;
        }
        self
    }

    /// Sets `gamma`.
    pub fn with_regularization(mut self, gamma: f64) -> Self {
        self.regularization = gamma;
        self
    }
}

/// Why an axis is not allocated.
#[derive(Debug, Clone, PartialEq)]
pub struct DroppedAxis {
    /// Wrench row (0 = Fx ... 5 = Mz).
    pub axis: usize,
    /// Norm of the part of its normalised row independent of the higher-priority rows, relative
    /// to the row's norm (0 for a row the rotors cannot produce at all).
    pub independent_fraction: f64,
    /// Whether the priority was 0 (the user's choice) rather than a geometric limitation.
    pub by_priority: bool,
}

impl DroppedAxis {
    /// One-line explanation.
    pub fn describe(&self) -> String {
        let name = WRENCH_AXES.get(self.axis).copied().unwrap_or("?");
        if self.by_priority {
            format!("{name}: priority 0, not allocated")
        } else if self.independent_fraction == 0.0 {
            format!("{name}: the rotors cannot produce it")
        } else {
            format!(
                "{name}: nearly a combination of higher-priority axes (independent part {:.1e} of its size), dropped rather than inverted",
                self.independent_fraction
            )
        }
    }
}

/// The allocation problem for one airframe (everything except the demand and the bounds).
#[derive(Debug, Clone)]
pub struct AllocationProblem {
    /// Effectiveness matrix, 6 x n.
    pub b: DMatrix<f64>,
    /// Diagonal of `W_v` as applied (priority / scale; 0 for dropped axes), per wrench axis.
    pub output_weights: [f64; 6],
    /// Diagonal of `sqrt(gamma) W_u`, per rotor.
    pub input_weights: Vec<f64>,
    /// Preferred `u` (the hover solution, clamped into the speed limits).
    pub u_pref: Vec<f64>,
    /// Speed-limit bounds `omega_min^2`, `omega_max^2`.
    pub u_min: Vec<f64>,
    /// See [`AllocationProblem::u_min`].
    pub u_max: Vec<f64>,
    /// Per-axis normalisation `scale_k`.
    pub row_scale: [f64; 6],
    /// Axes given weight 0, and why.
    pub dropped: Vec<DroppedAxis>,
    /// Settings the problem was built with.
    pub settings: AllocationSettings,
}

impl AllocationProblem {
    /// Builds the problem for `airframe`.
    pub fn new(airframe: &Airframe, settings: AllocationSettings) -> Self {
        let b = effectiveness(&airframe.rotors);
        let n = airframe.rotor_count();
        let u_min: Vec<f64> = airframe.rotors.iter().map(|r| r.u_min()).collect();
        let u_max: Vec<f64> = airframe.rotors.iter().map(|r| r.u_max()).collect();
        let mut row_scale = [0.0; 6];
        for (k, s) in row_scale.iter_mut().enumerate() {
            *s = (0..n).map(|i| b[(k, i)].abs() * u_max[i]).sum();
        }

        // Accept rows in priority order while each adds an independent direction.
        let mut order: Vec<usize> = (0..6).collect();
        order.sort_by(|&a, &c| settings.priority[c].total_cmp(&settings.priority[a]));
        let mut basis: Vec<DVector<f64>> = Vec::new();
        let mut output_weights = [0.0; 6];
        let mut dropped = Vec::new();
        for &k in &order {
            if settings.priority[k] <= 0.0 {
                dropped.push(DroppedAxis {
                    axis: k,
                    independent_fraction: 0.0,
                    by_priority: true,
                });
                continue;
            }
            if row_scale[k] <= 0.0 {
                dropped.push(DroppedAxis {
                    axis: k,
                    independent_fraction: 0.0,
                    by_priority: false,
                });
                continue;
            }
            let row = DVector::from_fn(n, |i, _| b[(k, i)] * u_max[i] / row_scale[k]);
            let mut residual = row.clone();
            for q in &basis {
                residual -= q * q.dot(&row);
            }
            let fraction = residual.norm() / row.norm();
            if fraction < INDEPENDENCE_THRESHOLD {
                dropped.push(DroppedAxis {
                    axis: k,
                    independent_fraction: fraction,
                    by_priority: false,
                });
                continue;
            }
            basis.push(residual / (fraction * row.norm()));
            output_weights[k] = settings.priority[k] / row_scale[k];
        }
        dropped.sort_by_key(|d| d.axis);

        let (hover, _) = minimum_norm_solution(&b, &hover_wrench(airframe));
        let u_pref: Vec<f64> = (0..n).map(|i| hover[i].clamp(u_min[i], u_max[i])).collect();
        let sqrt_gamma = settings.regularization.sqrt();
        let input_weights = u_max.iter().map(|m| sqrt_gamma / m).collect();
        Self {
            b,
            output_weights,
            input_weights,
            u_pref,
            u_min,
            u_max,
            row_scale,
            dropped,
            settings,
        }
    }

    /// Number of rotors.
    pub fn rotor_count(&self) -> usize {
        self.u_max.len()
    }

    /// The objective at `u` for demand `v`.
    pub fn objective(&self, u: &[f64], v: &[f64; 6]) -> f64 {
        let mut j = 0.0;
        for (k, (&w, &vk)) in self.output_weights.iter().zip(v.iter()).enumerate() {
            let produced: f64 = u
                .iter()
                .enumerate()
                .map(|(i, ui)| self.b[(k, i)] * ui)
                .sum();
            j += (w * (produced - vk)).powi(2);
        }
        for ((&w, &ui), &pi) in self.input_weights.iter().zip(u).zip(&self.u_pref) {
            j += (w * (ui - pi)).powi(2);
        }
        j
    }

    /// Speed-limit bounds with the rotors in `failed_mask` stopped (bit i = rotor i + 1).
    pub fn failed_bounds(&self, failed_mask: u32) -> (Vec<f64>, Vec<f64>) {
        let mut lo = self.u_min.clone();
        let mut hi = self.u_max.clone();
        for i in 0..self.rotor_count().min(32) {
            if failed_mask & (1 << i) != 0 {
                lo[i] = 0.0;
                hi[i] = 0.0;
            }
        }
        (lo, hi)
    }

    /// Bounds with a rate limit around `previous_speed` (rad/s): each speed may change by at
    /// most `max_step[i]` rad/s, and stay within its limits; failed rotors stopped.
    pub fn rate_bounds(
        &self,
        previous_speed: &[f64],
        max_step: &[f64],
        failed_mask: u32,
    ) -> (Vec<f64>, Vec<f64>) {
        let (mut lo, mut hi) = self.failed_bounds(failed_mask);
        for i in 0..self.rotor_count() {
            if hi[i] == 0.0 && lo[i] == 0.0 && failed_mask & (1 << i.min(31)) != 0 {
                continue;
            }
            let (w_min, w_max) = (self.u_min[i].sqrt(), self.u_max[i].sqrt());
            let p = previous_speed[i].clamp(w_min, w_max);
            lo[i] = (p - max_step[i]).max(w_min).powi(2);
            hi[i] = (p + max_step[i]).min(w_max).powi(2);
        }
        (lo, hi)
    }

    /// The weighted, normalised form used by the solvers: `x = u / u_max`,
    /// objective `|| C x - t ||^2 + gamma || x - x_pref ||^2` with `C = W_v B diag(u_max)` on the
    /// weighted axes. Returns `(C rows, axis of each row)`.
    pub fn weighted_rows(&self) -> (DMatrix<f64>, Vec<usize>) {
        let axes: Vec<usize> = (0..6).filter(|&k| self.output_weights[k] > 0.0).collect();
        let n = self.rotor_count();
        let c = DMatrix::from_fn(axes.len(), n, |r, i| {
            self.output_weights[axes[r]] * self.b[(axes[r], i)] * self.u_max[i]
        });
        (c, axes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = r#"
        name = "alloc_test"
        [body]
        mass = 1.5
        inertia = [0.03, 0.03, 0.05]
        [rotor_defaults]
        ct = 1.0e-5
        cm = 1.6e-7
        omega_min = 100.0
        omega_max = 1000.0
        time_constant = 0.03
        [layout]
        count = 6
        radius = 0.275
        spin = "alternating"
    "#;

    #[test]
    fn spec_overrides_priorities_and_gamma_and_defaults_stand_otherwise() {
        let text = format!(
            "{SPEC}\n[allocation]\npriority = {{ mz = 4.0, fz = 0 }}\nregularization = 1e-3\n"
        );
        let (airframe, _) = crate::spec::parse(&text).expect("valid");
        let s = AllocationSettings::from_spec(&airframe);
        assert_eq!(s.priority, [5.0, 5.0, 0.0, 30.0, 30.0, 4.0]);
        assert_eq!(s.regularization, 1e-3);
        let problem = AllocationProblem::new(&airframe, s);
        // Fz at priority 0 is dropped by choice; Fx, Fy because an upright frame cannot make them.
        let dropped: Vec<(usize, bool)> = problem
            .dropped
            .iter()
            .map(|d| (d.axis, d.by_priority))
            .collect();
        assert_eq!(dropped, vec![(0, false), (1, false), (2, true)]);
        assert_eq!(problem.output_weights[2], 0.0);
        assert!((problem.output_weights[5] - 4.0 / problem.row_scale[5]).abs() < 1e-15);

        let (plain, _) = crate::spec::parse(SPEC).expect("valid");
        assert_eq!(
            AllocationSettings::from_spec(&plain),
            AllocationSettings::default()
        );
    }

    #[test]
    fn max_acceleration_defaults_to_the_motor_lag_slope() {
        let (airframe, _) = crate::spec::parse(SPEC).expect("valid");
        assert!((airframe.rotors[0].max_acceleration - 900.0 / 0.03).abs() < 1e-9);
        let text = SPEC.replace(
            "time_constant = 0.03",
            "time_constant = 0.03\nmax_acceleration = 5000.0",
        );
        let (airframe, _) = crate::spec::parse(&text).expect("valid");
        assert_eq!(airframe.rotors[3].max_acceleration, 5000.0);
    }

    #[test]
    fn objective_is_zero_exactly_at_a_reachable_preferred_command() {
        let (airframe, _) = crate::spec::parse(SPEC).expect("valid");
        let problem = AllocationProblem::new(&airframe, AllocationSettings::default());
        let u = problem.u_pref.clone();
        let mut v = [0.0; 6];
        for (k, vk) in v.iter_mut().enumerate() {
            *vk = (0..6).map(|i| problem.b[(k, i)] * u[i]).sum();
        }
        assert!(problem.objective(&u, &v) < 1e-20);
    }
}
