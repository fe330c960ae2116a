//! Discrete single-input single-output linear systems: read off a linear one-period map, their
//! frequency response on the unit circle, stability margins and Bode data over one shared
//! frequency sweep. `chain` builds these for each loop of the cascade, `lqr` for the LQR law,
//! and the report plots them.

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

/// Lowest frequency of the sweep, rad/s.
pub const SWEEP_LOW_RAD_S: f64 = 1e-2;

/// Intervals of the log-spaced sweep the margins search.
pub const SWEEP_POINTS: usize = 600;

/// Frequency `k` of a log-spaced sweep of `points` intervals from [`SWEEP_LOW_RAD_S`] to just
/// below Nyquist (`0.999 pi / period`), rad/s.
pub fn sweep_frequency(k: usize, points: usize, period: f64) -> f64 {
    let nyquist = std::f64::consts::PI / period;
    let ratio = (nyquist * 0.999 / SWEEP_LOW_RAD_S).ln();
    SWEEP_LOW_RAD_S * (ratio * k as f64 / points.max(1) as f64).exp()
}

/// A discrete linear system `x' = A x + B u`, `y = C x + D u` (single input, single output).
#[derive(Debug, Clone, PartialEq)]
pub struct Discrete {
    /// State matrix.
    pub a: DMatrix<f64>,
    /// Input column.
    pub b: DVector<f64>,
    /// Output row.
    pub c: DVector<f64>,
    /// Feedthrough.
    pub d: f64,
}

impl Discrete {
    /// The system whose one-period map is `step(x, u) -> (x', y)`, which must be linear: its
    /// matrices are read off by applying it to the zero state with a unit input (`B`, `D`) and
    /// to each unit state with no input (the columns of `A`, the entries of `C`).
    pub fn from_step(n: usize, step: impl Fn(&DVector<f64>, f64) -> (DVector<f64>, f64)) -> Self {
        let (b, d) = step(&DVector::zeros(n), 1.0);
        let mut a = DMatrix::zeros(n, n);
        let mut c = DVector::zeros(n);
        for j in 0..n {
            let mut e = DVector::zeros(n);
            e[j] = 1.0;
            let (col, out) = step(&e, 0.0);
            a.set_column(j, &col);
            c[j] = out;
        }
        Self { a, b, c, d }
    }

    /// `C (z I - A)^-1 B + D`, or `None` where `z I - A` is singular.
    pub fn response(&self, z: Complex<f64>) -> Option<Complex<f64>> {
        let n = self.a.nrows();
        let m = DMatrix::from_fn(n, n, |i, j| {
            let diag = if i == j { z } else { Complex::new(0.0, 0.0) };
            diag - Complex::new(self.a[(i, j)], 0.0)
        });
        let rhs = DVector::from_iterator(n, self.b.iter().map(|b| Complex::new(*b, 0.0)));
        let x = m.lu().solve(&rhs)?;
        let y = self
            .c
            .iter()
            .zip(x.iter())
            .fold(Complex::new(self.d, 0.0), |acc, (c, x)| acc + x * *c);
        Some(y)
    }

    /// Margins of the negative-feedback loop `L = -G` this opened map `G` closes, sampled at
    /// `period` s.
    ///
    /// The log-spaced sweep of [`sweep_frequency`] ([`SWEEP_POINTS`] intervals from
    /// [`SWEEP_LOW_RAD_S`] to Nyquist) finds every crossing; each is then refined by bisection
    /// to 1e-9 relative in frequency.
    pub fn margins(&self, period: f64) -> Margins {
        use std::f64::consts::PI;
        let points = SWEEP_POINTS;
        let loop_gain = |w: f64| {
            self.response(Complex::from_polar(1.0, w * period))
                .map(|g| -g)
        };
        // Bisection on a sign change of `f` between `a` and `b`.
        let refine = |mut a: f64, mut b: f64, f: &dyn Fn(Complex<f64>) -> f64| {
            let fa = loop_gain(a).map_or(0.0, f);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                let fm = loop_gain(m).map_or(0.0, f);
                if (fm > 0.0) == (fa > 0.0) {
                    a = m;
                } else {
                    b = m;
                }
                if b - a <= 1e-9 * b {
                    break;
                }
            }
            0.5 * (a + b)
        };
        let magnitude = |l: Complex<f64>| l.norm() - 1.0;
        let imaginary = |l: Complex<f64>| l.im;
        let mut phase_margin = f64::INFINITY;
        let mut gain_margin = f64::INFINITY;
        let mut crossover = None;
        let mut previous: Option<(f64, Complex<f64>)> = None;
        for k in 0..=points {
            let w = sweep_frequency(k, points, period);
            let Some(l) = loop_gain(w) else { continue };
            if let Some((w0, l0)) = previous {
                if magnitude(l0) * magnitude(l) <= 0.0 && magnitude(l0) != magnitude(l) {
                    let wc = refine(w0, w, &magnitude);
                    if let Some(lc) = loop_gain(wc) {
                        let pm = (lc.arg() + PI).rem_euclid(2.0 * PI);
                        let pm = if pm > PI { pm - 2.0 * PI } else { pm }.to_degrees();
                        if pm < phase_margin {
                            phase_margin = pm;
                            crossover = Some(wc);
                        }
                    }
                }
                if l0.im * l.im <= 0.0 && (l0.re < 0.0 || l.re < 0.0) && l0.im != l.im {
                    let wp = refine(w0, w, &imaginary);
                    if let Some(lp) = loop_gain(wp).filter(|lp| lp.re < 0.0) {
                        // Both directions count: a crossing where |L| > 1 is how much the
                        // gain may drop (integrators in an outer loop make those).
                        gain_margin = gain_margin.min((20.0 * lp.norm().log10()).abs());
                    }
                }
            }
            previous = Some((w, l));
        }
        Margins {
            crossover_rad_s: crossover,
            phase_margin_deg: phase_margin,
            gain_margin_db: gain_margin,
        }
    }
}

/// Stability margins of a loop, from its loop gain `L` on the unit circle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Margins {
    /// Gain crossover (`|L| = 1`), rad/s; `None` when `|L|` never crosses 1.
    pub crossover_rad_s: Option<f64>,
    /// Phase margin at the worst gain crossover, degrees (`inf` without one; JSON `"inf"`).
    #[serde(serialize_with = "infinity_as_text")]
    pub phase_margin_deg: f64,
    /// Gain margin at the worst phase crossover, dB (`inf` without one): the smallest factor,
    /// up or down, by which the loop gain may change before the closed loop goes unstable.
    /// JSON `"inf"` when infinite.
    #[serde(serialize_with = "infinity_as_text")]
    pub gain_margin_db: f64,
}

/// Serialises an infinite margin as the text `"inf"` (JSON has no infinity; `null` would read as
/// a missing number). NaN stays a JSON `null`, which validation refuses before any output.
fn infinity_as_text<S: serde::Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    if *x == f64::INFINITY {
        s.serialize_str("inf")
    } else {
        s.serialize_f64(*x)
    }
}

impl Discrete {
    /// Bode data of the negative-feedback loop `L = -G`: `(frequency Hz, |L| dB, phase of L
    /// deg, unwrapped)` at `points + 1` frequencies of the same sweep [`Discrete::margins`]
    /// searches, so a plot and the margins it illustrates agree.
    pub fn bode(&self, period: f64, points: usize) -> Vec<(f64, f64, f64)> {
        let mut out = Vec::new();
        let mut unwrap = 0.0;
        let mut last: Option<f64> = None;
        for k in 0..=points {
            let w = sweep_frequency(k, points, period);
            let Some(g) = self.response(Complex::from_polar(1.0, w * period)) else {
                continue;
            };
            let l = -g;
            let mut phase = l.arg().to_degrees() + unwrap;
            if let Some(prev) = last {
                while phase - prev > 180.0 {
                    phase -= 360.0;
                    unwrap -= 360.0;
                }
                while phase - prev < -180.0 {
                    phase += 360.0;
                    unwrap += 360.0;
                }
            }
            last = Some(phase);
            out.push((w / std::f64::consts::TAU, 20.0 * l.norm().log10(), phase));
        }
        out
    }
}

impl Margins {
    /// Meets `phase_deg` and `gain_db`.
    pub fn meet(&self, phase_deg: f64, gain_db: f64) -> bool {
        self.phase_margin_deg >= phase_deg && self.gain_margin_db >= gain_db
    }
}
