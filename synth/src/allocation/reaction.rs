//! A preference that moves with the demand, so that tilted rotors make no spin-up reaction on
//! roll and pitch.
//!
//! Changing a rotor's speed takes a motor torque `J_r dw/dt` about its axis, and the body
//! takes the reaction. On a planar frame the axes are vertical and the reaction is on yaw
//! only, where it adds to the drag torque (a lead the rate loop uses). With rotors tilted
//! about their arms the axes have roll and pitch components, and the speed pattern that makes
//! a roll or pitch torque can make a reaction that opposes it: a right-half-plane zero that
//! holds the rate loop's crossover far below what the motors and the loop rate allow
//! (`synth::control::design::ReactionLimit`).
//!
//! With more rotors than allocated axes, the hovers of a demand form a family (the weighted
//! rows' null space), and the preference term picks one. This module makes the preference
//! move with the demand, `x_pref(v) = x_pref + N v` with `N`'s columns in the null space, so
//! that the unconstrained optimum `x0 + (G + N) v` changes speeds without roll or pitch
//! reaction at hover: `R (G + N) = 0`, `R` the reaction per unit `x` at the hover speeds.
//! Because `N` makes no wrench, `(C^T C + gamma I)^-1 gamma N = N` exactly, and the whole
//! problem (fast path, active set, reference) stays one quadratic program per demand.
//!
//! Where the null space cannot cancel both rows (fewer than two spare directions, or spare
//! directions that barely reach the reaction), or where there is no reaction to cancel, the
//! gain is zero and the problem is the plain one.

use nalgebra::DMatrix;

use super::AllocationProblem;
use crate::spec::Airframe;

/// A null-space direction counts only above this fraction of `C`'s largest singular value.
const NULL_SPACE_TOLERANCE: f64 = 1e-9;

/// The null space must reach both reaction rows with at least this fraction of its strongest
/// direction's reach (`R Z`'s smaller singular value over its larger): weaker, the shift
/// that cancels them would move the rotors far for little.
const REACH_CONDITIONING: f64 = 1e-2;

/// A reaction below this fraction of the drag-free speed changes' scale (relative to `R`'s
/// largest entry times `G`'s) is rounding: nothing to cancel.
const NEGLIGIBLE_REACTION: f64 = 1e-9;

/// The preference's gain `N` in `u` units (rad^2/s^2 per N or N m; one row per rotor, columns
/// Fx ... Mz), all zero where it does not apply (see the module).
pub fn preference_gain(airframe: &Airframe, problem: &AllocationProblem) -> Vec<[f64; 6]> {
    let n = problem.rotor_count();
    let zero = vec![[0.0; 6]; n];
    gain(airframe, problem).unwrap_or(zero)
}

fn gain(airframe: &Airframe, problem: &AllocationProblem) -> Option<Vec<[f64; 6]>> {
    let n = problem.rotor_count();
    let (c, axes) = problem.weighted_rows();
    let m = axes.len();
    if m == 0 || n <= m + 1 || airframe.rotors.len() != n {
        return None;
    }
    // Reaction on roll and pitch per unit x at the hover speeds (x = u / u_max,
    // dw = u_max dx / (2 w)).
    let mut reaction = DMatrix::zeros(2, n);
    for (i, r) in airframe.rotors.iter().enumerate() {
        let w = problem.u_pref[i].max(0.0).sqrt();
        if w.is_nan() || w <= 0.0 {
            return None;
        }
        for j in 0..2 {
            reaction[(j, i)] = r.inertia * r.spin.sign() * r.axis[j] * problem.u_max[i] / (2.0 * w);
        }
    }
    // The unconstrained optimum's gain, x per unit demand: K W on the weighted axes.
    let gamma = problem.settings.regularization;
    let inner = &c * c.transpose() + DMatrix::identity(m, m) * gamma;
    let inner_inv = inner.cholesky()?.inverse();
    let k = c.transpose() * inner_inv;
    let mut g = DMatrix::zeros(n, 6);
    for (r, &axis) in axes.iter().enumerate() {
        for i in 0..n {
            g[(i, axis)] = k[(i, r)] * problem.output_weights[axis];
        }
    }
    let made = &reaction * &g;
    let scale = reaction.amax() * g.amax();
    if scale.is_nan() || scale <= 0.0 || made.amax() <= NEGLIGIBLE_REACTION * scale {
        return None;
    }
    // The weighted rows' null space.
    let svd = crate::numerics::svd(&c)?;
    let v_t = svd.v_t.as_ref()?;
    let largest = svd.singular_values.max();
    let rank = svd
        .singular_values
        .iter()
        .filter(|s| **s > NULL_SPACE_TOLERANCE * largest)
        .count();
    if rank != m {
        return None;
    }
    // nalgebra's thin SVD gives min(m, n) = m right singular vectors; complete them.
    let spanned = v_t.rows(0, m).transpose();
    let null = complement(&spanned, n)?;
    let reach = &reaction * &null;
    let reach_svd = crate::numerics::svd(&reach)?;
    let (hi, lo) = (
        reach_svd.singular_values.max(),
        reach_svd.singular_values.min(),
    );
    if reach_svd.singular_values.len() < 2 || lo.is_nan() || lo <= REACH_CONDITIONING * hi {
        return None;
    }
    let y = -crate::numerics::pseudo_inverse(&reach, 0.0)? * &made;
    let shift = &null * y;
    if !shift.iter().all(|x| x.is_finite()) {
        return None;
    }
    Some(
        (0..n)
            .map(|i| std::array::from_fn(|col| shift[(i, col)] * problem.u_max[i]))
            .collect(),
    )
}

/// An orthonormal basis (columns) of the complement of the orthonormal columns `spanned` in
/// `R^n`: Gram-Schmidt of the unit vectors against them, twice, keeping what stays.
fn complement(spanned: &DMatrix<f64>, n: usize) -> Option<DMatrix<f64>> {
    let mut basis: Vec<nalgebra::DVector<f64>> = (0..spanned.ncols())
        .map(|j| spanned.column(j).into_owned())
        .collect();
    let taken = basis.len();
    for e in 0..n {
        let mut v = nalgebra::DVector::zeros(n);
        v[e] = 1.0;
        for _ in 0..2 {
            for q in &basis {
                let d = q.dot(&v);
                v -= q * d;
            }
        }
        let norm = v.norm();
        if norm > 1e-6 {
            basis.push(v / norm);
        }
        if basis.len() == n {
            break;
        }
    }
    if basis.len() != n {
        return None;
    }
    let cols: Vec<nalgebra::DVector<f64>> = basis.into_iter().skip(taken).collect();
    Some(DMatrix::from_columns(&cols))
}

#[cfg(test)]
mod tests {
    use super::super::embedded::EmbeddedTables;
    use super::super::{AllocationProblem, AllocationSettings};
    use nalgebra::DMatrix;

    fn problem(path: &str) -> (crate::spec::Airframe, AllocationProblem) {
        let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path);
        let a = crate::load(&p).expect("the spec loads").airframe;
        let problem = AllocationProblem::new(&a, AllocationSettings::from_spec(&a));
        (a, problem)
    }

    #[test]
    fn spare_rotors_cancel_the_tilted_rotors_reaction_and_make_no_wrench() {
        let (a, p) = problem("../tests/acceptance/tilted_octo_heavy_props.toml");
        let n = p.rotor_count();
        let gain = DMatrix::from_fn(n, 6, |i, k| p.preference_gain[i][k]);
        assert!(gain.amax() > 0.0, "the preference moves with the demand");
        // No wrench: B N = 0 on every axis, relative to what B makes of the rotors' range.
        let made = &p.b * &gain;
        let scale = (0..6)
            .map(|k| {
                (0..n)
                    .map(|i| (p.b[(k, i)] * p.u_max[i]).abs())
                    .sum::<f64>()
            })
            .fold(0.0, f64::max);
        assert!(
            made.amax() < 1e-9 * scale * gain.amax() / p.u_max[0],
            "{made}"
        );
        // The unconstrained optimum's speed changes make no roll or pitch reaction at hover:
        // sum_i J_i s_i a_i (du_i / (2 w_i)) over the embedded tables' gain.
        let tables = EmbeddedTables::new(&p).expect("tables");
        let reaction = |gain: &dyn Fn(usize, usize) -> f64, j: usize, k: usize| -> f64 {
            a.rotors
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    r.inertia * r.spin.sign() * r.axis[j] * gain(i, k) / (2.0 * p.u_pref[i].sqrt())
                })
                .sum()
        };
        let with = |i: usize, k: usize| tables.wrench_gain[i][k];
        let without = |i: usize, k: usize| tables.wrench_gain[i][k] - p.preference_gain[i][k];
        // Roll's on roll demands and pitch's on pitch: what held the rate loop.
        let own = [reaction(&without, 0, 3), reaction(&without, 1, 4)];
        assert!(
            own.iter().all(|r| r.abs() > 1e-3),
            "a reaction to cancel: {own:?}"
        );
        for (j, own) in own.iter().enumerate() {
            for k in 0..6 {
                let r = reaction(&with, j, k);
                assert!(r.abs() < 1e-9 * own.abs(), "axis {j}, demand {k}: {r}");
            }
        }
        // The reference and the objective see the same preference.
        let v = [0.0, 0.0, -a.body.weight(), 2.0, -1.0, 0.5];
        let pref = p.preference(&v);
        for i in 0..n {
            let want = p.u_pref[i] + (0..6).map(|k| gain[(i, k)] * v[k]).sum::<f64>();
            assert!((pref[i] - want).abs() <= 1e-12 * want.abs().max(1.0));
        }
    }

    #[test]
    fn planar_frames_and_frames_without_spare_rotors_keep_the_plain_preference() {
        for path in [
            "../specs/hexa_x.toml",
            "../specs/coax_x8.toml",
            "../specs/tilted_hexa.toml",
        ] {
            let (_, p) = problem(path);
            assert!(
                p.preference_gain
                    .iter()
                    .all(|r| r.iter().all(|g| *g == 0.0)),
                "{path}"
            );
            let d = EmbeddedTables::new(&p)
                .expect("tables")
                .to_runtime::<6, f32>();
            if let Some(d) = d {
                assert!(!d.preference_varies, "{path}");
            }
        }
    }
}
