//! The flat, firmware-facing tables a generated crate publishes next to its `CascadeConfig`
//! (`EFFECTIVENESS`, `U_MIN`, `U_MAX`, `ALLOCATION_OUTPUT_WEIGHTS`, `U_PREFERRED`), derived at
//! compile time from the very tables the controller runs, so the two can never disagree; and
//! the compile-time checks (`same_text`, `within`) the generated crate asserts its other
//! published facts with.
//!
//! Every function here is a `const fn` meant for `const` items: evaluated by the compiler,
//! where an out-of-range index is a compile error, never a run-time panic.
#![allow(clippy::indexing_slicing)]

use crate::allocation::{AllocatorData, WRENCH};

/// The effectiveness matrix by rows (Fx, Fy, Fz in N, Mx, My, Mz in N m, per unit `w^2`), the
/// transpose of the allocator's [`AllocatorData::rotor_wrench`].
pub const fn effectiveness<const N: usize>(data: &AllocatorData<N>) -> [[f32; N]; WRENCH] {
    let mut out = [[0.0; N]; WRENCH];
    let mut i = 0;
    while i < N {
        let mut k = 0;
        while k < WRENCH {
            out[k][i] = data.rotor_wrench[i][k];
            k += 1;
        }
        i += 1;
    }
    out
}

/// The diagonal of `W_v` by wrench component (1/N, 1/(N m)), 0 for the axes the allocator
/// does not control: [`AllocatorData::row_weight`] scattered by [`AllocatorData::row_index`].
pub const fn output_weights<const N: usize>(data: &AllocatorData<N>) -> [f32; WRENCH] {
    let mut out = [0.0; WRENCH];
    let mut r = 0;
    while r < data.rows && r < WRENCH {
        let axis = data.row_index[r];
        if axis < WRENCH {
            out[axis] = data.row_weight[r];
        }
        r += 1;
    }
    out
}

/// `w_i^2` per rotor, in f32 exactly as the allocation bounds square the speed limits
/// ([`crate::allocation::bounds`]).
pub const fn squared<const N: usize>(speed: &[f32; N]) -> [f32; N] {
    let mut out = [0.0; N];
    let mut i = 0;
    while i < N {
        out[i] = speed[i] * speed[i];
        i += 1;
    }
    out
}

/// The preferred command `u_pref = x_pref * u_scale` per rotor, rad^2/s^2.
pub const fn preferred<const N: usize>(data: &AllocatorData<N>) -> [f32; N] {
    let mut out = [0.0; N];
    let mut i = 0;
    while i < N {
        out[i] = data.x_pref[i] * data.u_scale[i];
        i += 1;
    }
    out
}

/// Whether two strings are equal (`==` on `str` is not `const`).
pub const fn same_text(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// Whether `a` is within `relative * max(|a|, |b|)` of `b` (both finite).
pub const fn within(a: f32, b: f32, relative: f32) -> bool {
    if !a.is_finite() || !b.is_finite() {
        return false;
    }
    let scale = if a.abs() > b.abs() { a.abs() } else { b.abs() };
    (a - b).abs() <= relative * scale
}

/// Whether `input_weights` is `W_u = sqrt(gamma) / u_scale` for `data`, each entry within
/// `relative` (compared squared, since `sqrt` is not `const`).
pub const fn input_weights_match<const N: usize>(
    input_weights: &[f32; N],
    data: &AllocatorData<N>,
    relative: f32,
) -> bool {
    let mut i = 0;
    while i < N {
        let scaled = input_weights[i] * data.u_scale[i];
        if !within(scaled * scaled, data.gamma, relative) {
            return false;
        }
        i += 1;
    }
    true
}

/// Whether the hover speeds, squared, are the preferred command `u_pref` within `relative`
/// wherever `u_pref` lies strictly inside `u_min..u_max` (where it is clamped to a bound the
/// two differ by design).
pub const fn hover_matches<const N: usize>(
    hover_speed: &[f32; N],
    u_pref: &[f32; N],
    u_min: &[f32; N],
    u_max: &[f32; N],
    relative: f32,
) -> bool {
    let mut i = 0;
    while i < N {
        let (w, u) = (hover_speed[i], u_pref[i]);
        let clamped = u <= u_min[i] * (1.0 + relative) || u >= u_max[i] * (1.0 - relative);
        if !clamped && !within(w * w, u, relative) {
            return false;
        }
        i += 1;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn effectiveness_is_the_transpose_of_the_rotor_wrenches() {
        let mut d = AllocatorData::<2>::zeroed();
        d.rotor_wrench = [
            [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            [7.0, 8.0, 9.0, 10.0, 11.0, 12.0],
        ];
        let b = effectiveness(&d);
        assert_eq!(b[0], [1.0, 7.0]);
        assert_eq!(b[5], [6.0, 12.0]);
    }

    #[test]
    fn output_weights_scatter_the_controlled_rows_and_ignore_bad_indices() {
        let mut d = AllocatorData::<2>::zeroed();
        d.rows = 3;
        d.row_index = [2, 5, 9, 0, 0, 0];
        d.row_weight = [0.5, 2.0, 7.0, 0.0, 0.0, 0.0];
        assert_eq!(output_weights(&d), [0.0, 0.0, 0.5, 0.0, 0.0, 2.0]);
    }

    #[test]
    fn texts_and_tolerances_compare_as_stated() {
        assert!(same_text("0.1.0", "0.1.0"));
        assert!(!same_text("0.1.0", "0.1.1"));
        assert!(!same_text("0.1", "0.1.0"));
        assert!(within(1.0, 1.0 + 1e-7, 1e-6));
        assert!(!within(1.0, 1.001, 1e-6));
        assert!(!within(f32::NAN, f32::NAN, 1.0));
        assert_eq!(squared(&[3.0, 0.5]), [9.0, 0.25]);
    }

    #[test]
    fn published_weights_and_hover_are_checked_against_the_tables() {
        let mut d = AllocatorData::<2>::zeroed();
        d.gamma = 1e-4;
        d.u_scale = [1e6, 4e6];
        assert!(input_weights_match(&[1e-8, 2.5e-9], &d, 1e-5));
        assert!(!input_weights_match(&[1e-8, 1e-8], &d, 1e-5));
        let (lo, hi) = ([1e4, 1e4], [1e6, 1e6]);
        assert!(hover_matches(
            &[500.0, 500.0],
            &[2.5e5, 2.5e5],
            &lo,
            &hi,
            1e-5
        ));
        assert!(!hover_matches(
            &[500.0, 510.0],
            &[2.5e5, 2.5e5],
            &lo,
            &hi,
            1e-5
        ));
        // Clamped to the upper bound: the trim may ask for more than the box allows.
        assert!(hover_matches(
            &[1200.0, 500.0],
            &[1e6, 2.5e5],
            &lo,
            &hi,
            1e-5
        ));
    }
}
