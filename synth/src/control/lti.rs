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

    /// `C (z I - A)^-1 B + D`, or `None` where `z I - A` is singular. One evaluation costs
    /// the system's Hessenberg reduction; a sweep builds its `Resolvent` once.
    pub fn response(&self, z: Complex<f64>) -> Option<Complex<f64>> {
        Resolvent::new(self).response(z)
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
        let resolvent = Resolvent::new(self);
        let loop_gain = |w: f64| {
            resolvent
                .response(Complex::from_polar(1.0, w * period))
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

/// A system's transfer function `C (z I - A)^-1 B + D` prepared for many evaluations: with
/// `A = Q H Q^T` (Householder reduction to upper Hessenberg `H`, `Q` orthogonal, finite work),
/// it is `(Q^T C)^T (z I - H)^-1 (Q^T B) + D`, and a Hessenberg system solves in `O(n^2)` by
/// eliminating one subdiagonal entry per column. A margin search evaluates a chain's loop a
/// few thousand times; a dense LU per frequency made it most of a design's time.
struct Resolvent {
    /// States.
    n: usize,
    /// `H`, row-major.
    h: Vec<f64>,
    /// `Q^T B`.
    b: Vec<f64>,
    /// `Q^T C`.
    c: Vec<f64>,
    d: f64,
}

impl Resolvent {
    fn new(system: &Discrete) -> Self {
        let n = system.a.nrows();
        if n == 0 || n != system.a.ncols() || system.b.len() != n || system.c.len() != n {
            return Self {
                n: 0,
                h: Vec::new(),
                b: Vec::new(),
                c: Vec::new(),
                d: system.d,
            };
        }
        let (q, h) = system.a.clone().hessenberg().unpack();
        Self {
            n,
            h: h.transpose().as_slice().to_vec(),
            b: q.tr_mul(&system.b).as_slice().to_vec(),
            c: q.tr_mul(&system.c).as_slice().to_vec(),
            d: system.d,
        }
    }

    /// `G(z)`, or `None` where `z I - H` is singular (an exactly zero pivot, as nalgebra's LU
    /// reports it) or the result is not finite.
    ///
    /// Gaussian elimination with partial pivoting on `z I - H`: column `k` has nonzeros only
    /// in rows `k` and `k + 1`, so each step chooses between the row carried down from the
    /// previous step and the next row of `z I - H`, writes the larger-pivot one as row `k` of
    /// the triangle and carries the other, less its multiple, to step `k + 1`; then back
    /// substitution.
    fn response(&self, z: Complex<f64>) -> Option<Complex<f64>> {
        let n = self.n;
        let d = Complex::new(self.d, 0.0);
        if n == 0 {
            return Some(d);
        }
        let zero = Complex::new(0.0, 0.0);
        // Entry `j` of row `i` of z I - H.
        let entry = |i: usize, j: usize| {
            let diag = if i == j { z } else { zero };
            diag - Complex::new(self.h[i * n + j], 0.0)
        };
        // Row `k` of the triangle from its diagonal on, rows one after another (`n - k`
        // entries each): written once in order, never zero-filled; a margin search calls
        // this a few thousand times a design and an `n x n` fill was a tenth of its cost.
        let mut upper: Vec<Complex<f64>> = Vec::with_capacity(n * (n + 1) / 2);
        let mut rhs = vec![zero; n];
        let mut carry: Vec<Complex<f64>> = (0..n).map(|j| entry(0, j)).collect();
        let mut carry_rhs = Complex::new(self.b[0], 0.0);
        for k in 0..n - 1 {
            let below = entry(k + 1, k);
            let below_rhs = Complex::new(self.b[k + 1], 0.0);
            if below.norm_sqr() > carry[k].norm_sqr() {
                // Row k + 1 is the pivot row; the carried row, less its multiple, goes on.
                let l = carry[k] / below;
                for (j, c) in carry.iter_mut().enumerate().skip(k) {
                    let e = entry(k + 1, j);
                    upper.push(e);
                    *c -= l * e;
                }
                rhs[k] = below_rhs;
                carry_rhs -= l * below_rhs;
            } else {
                let pivot = carry[k];
                if pivot == zero {
                    return None;
                }
                let l = below / pivot;
                for (j, slot) in carry.iter_mut().enumerate().skip(k) {
                    let c = *slot;
                    upper.push(c);
                    *slot = entry(k + 1, j) - l * c;
                }
                rhs[k] = carry_rhs;
                carry_rhs = below_rhs - l * carry_rhs;
            }
        }
        upper.push(carry[n - 1]);
        rhs[n - 1] = carry_rhs;
        // Row `i` starts after the rows above it: `sum_{k<i} (n - k)` entries.
        let mut start = upper.len();
        for i in (0..n).rev() {
            start -= n - i;
            let row = &upper[start..start + (n - i)];
            let mut sum = rhs[i];
            for j in i + 1..n {
                sum -= row[j - i] * rhs[j];
            }
            if row[0] == zero {
                return None;
            }
            rhs[i] = sum / row[0];
        }
        let y = self.c.iter().zip(&rhs).fold(d, |acc, (c, x)| acc + x * *c);
        (y.re.is_finite() && y.im.is_finite()).then_some(y)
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
        let resolvent = Resolvent::new(self);
        for k in 0..=points {
            let w = sweep_frequency(k, points, period);
            let Some(g) = resolvent.response(Complex::from_polar(1.0, w * period)) else {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The dense solve the Hessenberg form replaced: the reference it is checked against.
    fn dense(system: &Discrete, z: Complex<f64>) -> Option<Complex<f64>> {
        let n = system.a.nrows();
        let m = DMatrix::from_fn(n, n, |i, j| {
            let diag = if i == j { z } else { Complex::new(0.0, 0.0) };
            diag - Complex::new(system.a[(i, j)], 0.0)
        });
        let rhs = DVector::from_iterator(n, system.b.iter().map(|b| Complex::new(*b, 0.0)));
        let x = m.lu().solve(&rhs)?;
        Some(
            system
                .c
                .iter()
                .zip(x.iter())
                .fold(Complex::new(system.d, 0.0), |acc, (c, x)| acc + x * *c),
        )
    }

    #[test]
    fn the_hessenberg_response_matches_a_dense_solve_to_1e_10() {
        // Deterministic dense systems of 1 to 24 states, eigenvalues mostly inside the circle.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in 1..=24 {
            let a = DMatrix::from_fn(n, n, |_, _| next() * 1.6 / (n as f64).sqrt());
            let b = DVector::from_fn(n, |_, _| next());
            let c = DVector::from_fn(n, |_, _| next());
            let system = Discrete { a, b, c, d: next() };
            let resolvent = Resolvent::new(&system);
            for k in 0..=40 {
                let z = Complex::from_polar(1.0, std::f64::consts::PI * k as f64 / 40.0);
                let want = dense(&system, z).expect("regular");
                let got = resolvent.response(z).expect("regular");
                let scale = want.norm().max(1.0);
                assert!(
                    (got - want).norm() <= 1e-10 * scale,
                    "n {n}, k {k}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn a_pole_on_the_circle_is_singular_and_no_states_is_the_feedthrough() {
        // An integrator: z I - A is singular at z = 1.
        let integrator = Discrete {
            a: DMatrix::from_element(1, 1, 1.0),
            b: DVector::from_element(1, 1.0),
            c: DVector::from_element(1, 1.0),
            d: 0.0,
        };
        assert_eq!(integrator.response(Complex::new(1.0, 0.0)), None);
        let g = integrator
            .response(Complex::new(-1.0, 0.0))
            .expect("regular");
        assert!((g - Complex::new(-0.5, 0.0)).norm() < 1e-15, "{g}");
        let gain = Discrete {
            a: DMatrix::zeros(0, 0),
            b: DVector::zeros(0),
            c: DVector::zeros(0),
            d: 2.0,
        };
        assert_eq!(
            gain.response(Complex::new(0.3, 0.1)),
            Some(Complex::new(2.0, 0.0))
        );
    }
}
