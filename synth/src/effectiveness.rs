//! The effectiveness matrix: what each rotor does to the vehicle, per unit `u = w^2`.
//!
//! This module describes the airframe only; how a wrench is shared among rotors (allocation) lives
//! elsewhere, so that both the analysis and every allocator agree on one `B`.

use nalgebra::{DMatrix, Vector6};

use crate::spec::Rotor;

/// Names of the wrench rows, in order: forces (N) then moments (N m), body FRD.
pub const WRENCH_AXES: [&str; 6] = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"];

/// Row index of the vertical force in a wrench.
pub const FZ: usize = 2;
/// Row index of the roll moment in a wrench.
pub const MX: usize = 3;
/// Row index of the pitch moment in a wrench.
pub const MY: usize = 4;
/// Row index of the yaw moment in a wrench.
pub const MZ: usize = 5;

/// Wrench `[F; M]` (N, N m, body FRD) that `rotor` produces per unit `w^2` (rad^2/s^2):
/// `F = ct a`, `M = r x F - s cm a` (see `../shared/conventions.md`).
pub fn rotor_wrench(rotor: &Rotor) -> Vector6<f64> {
    wrench_per_unit(
        &rotor.position,
        &rotor.axis,
        rotor.spin.sign(),
        rotor.ct,
        rotor.cm,
    )
}

/// The wrench per unit `w^2` of a rotor at `position` with unit thrust `axis`, spin sign
/// `s` (+1 ccw), and coefficients `ct`, `cm`: the one place the formula is written.
pub fn wrench_per_unit(
    position: &nalgebra::Vector3<f64>,
    axis: &nalgebra::Vector3<f64>,
    spin_sign: f64,
    ct: f64,
    cm: f64,
) -> Vector6<f64> {
    let force = axis * ct;
    let moment = position.cross(&force) - axis * (spin_sign * cm);
    Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
}

/// The 6 x n effectiveness matrix `B` (rows Fx, Fy, Fz, Mx, My, Mz; column i = rotor i's wrench
/// per unit `w_i^2`), so that the body wrench is `B u` with `u_i = w_i^2`.
pub fn effectiveness(rotors: &[Rotor]) -> DMatrix<f64> {
    let mut b = DMatrix::zeros(6, rotors.len());
    for (i, rotor) in rotors.iter().enumerate() {
        b.set_column(i, &rotor_wrench(rotor));
    }
    b
}

/// Relative singular-value threshold below which a direction counts as not producible.
pub const RANK_TOLERANCE: f64 = 1e-9;

/// Numerical rank of the rows `rows` of `b`, each row first scaled to unit norm so that forces
/// (N) and moments (N m) are compared fairly. Rows that are exactly zero do not count.
pub fn rank_of_rows(b: &DMatrix<f64>, rows: &[usize]) -> usize {
    let selected: Vec<_> = rows
        .iter()
        .filter_map(|&r| {
            let row = b.row(r).into_owned();
            let norm = row.norm();
            (norm > 0.0).then(|| row / norm)
        })
        .collect();
    if selected.is_empty() {
        return 0;
    }
    let m = DMatrix::from_rows(&selected);
    let Some(sv) = crate::numerics::singular_values(&m) else {
        return 0;
    };
    let largest = sv.max();
    sv.iter().filter(|s| **s > largest * RANK_TOLERANCE).count()
}

/// Whether `b` and every rotor's full-speed wrench are finite numbers. Spec values can be finite
/// yet overflow when multiplied (e.g. `ct = 1e300` at `omega_max = 1000`).
pub fn is_computable(b: &DMatrix<f64>, rotors: &[Rotor]) -> bool {
    rotors.iter().enumerate().all(|(i, r)| {
        r.u_max().is_finite() && b.column(i).iter().all(|x| (x * r.u_max()).is_finite())
    })
}

/// Numerical rank of the whole of `b` (see [`rank_of_rows`]).
pub fn rank(b: &DMatrix<f64>) -> usize {
    rank_of_rows(b, &[0, 1, 2, 3, 4, 5])
}
