//! The effectiveness matrix against the seed-000 hexacopter `M6(cT, cM, d)` and hand derivations.

use nalgebra::{DMatrix, Vector3};
use synth::effectiveness::{effectiveness, rank, rotor_wrench};
use synth::spec::{self, Rotor, RotorOrigin, Spin};

const S3: f64 = 1.732_050_807_568_877_2;

fn seed000_unit_hexa() -> DMatrix<f64> {
    let text = r#"
        name = "seed000_unit"
        [body]
        mass = 1.0
        inertia = [1.0, 1.0, 1.0]
        [rotor_defaults]
        ct = 1.0
        cm = 1.0
        omega_min = 0.0
        omega_max = 10.0
        time_constant = 0.03
        [layout]
        count = 6
        radius = 1.0
        first_angle_deg = 0.0
        spin = "alternating"
    "#;
    let (airframe, warnings) = spec::parse(text).expect("valid spec");
    assert!(warnings.is_empty(), "{warnings:?}");
    effectiveness(&airframe.rotors)
}

/// Rows (thrust up, roll, pitch, yaw) of `B`: `M6` of seed 000 uses thrust up, i.e. `-Fz`.
fn m6_rows(b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(4, b.ncols());
    for c in 0..b.ncols() {
        m[(0, c)] = -b[(2, c)];
        m[(1, c)] = b[(3, c)];
        m[(2, c)] = b[(4, c)];
        m[(3, c)] = b[(5, c)];
    }
    m
}

#[test]
fn seed000_hexacopter_matrix_is_m6() {
    let b = seed000_unit_hexa();
    #[rustfmt::skip]
    let m6 = DMatrix::from_row_slice(4, 6, &[
        1.0,     1.0,      1.0,     1.0,     1.0,      1.0,
        0.0, -S3 / 2.0, -S3 / 2.0,  0.0,  S3 / 2.0,  S3 / 2.0,
        1.0,     0.5,     -0.5,    -1.0,    -0.5,      0.5,
        1.0,    -1.0,      1.0,    -1.0,     1.0,     -1.0,
    ]);
    let got = m6_rows(&b);
    assert!((&got - &m6).amax() < 1e-15, "B rows:\n{got}\nM6:\n{m6}");
    // An upright planar frame makes no lateral force.
    assert!(b.row(0).amax() == 0.0 && b.row(1).amax() == 0.0);
    assert_eq!(rank(&b), 4);
}

#[test]
fn seed000_pseudo_inverse_matches_the_lecture() {
    let m = m6_rows(&seed000_unit_hexa());
    let pinv = m.clone().pseudo_inverse(1e-12).expect("full row rank");
    #[rustfmt::skip]
    let expected = DMatrix::from_row_slice(6, 4, &[
        1.0,  0.0,  2.0,  1.0,
        1.0,  -S3,  1.0, -1.0,
        1.0,  -S3, -1.0,  1.0,
        1.0,  0.0, -2.0, -1.0,
        1.0,   S3, -1.0,  1.0,
        1.0,   S3,  1.0, -1.0,
    ]) / 6.0;
    assert!(
        (&pinv - &expected).amax() < 1e-14,
        "pinv:\n{pinv}\nexpected:\n{expected}"
    );
    assert!((&m * &pinv - DMatrix::identity(4, 4)).amax() < 1e-14);
}

fn rotor(position: [f64; 3], axis: [f64; 3], spin: Spin, ct: f64, cm: f64) -> Rotor {
    let axis = Vector3::from(axis).normalize();
    Rotor {
        position: Vector3::from(position),
        axis,
        spin,
        ct,
        cm,
        omega_min: 0.0,
        omega_max: 1000.0,
        time_constant: 0.03,
        inertia: 0.0,
        max_acceleration: 3.0e4,
        esc: synth::spec::Esc::linear_to(1000.0),
        rotor_drag: None,
        origin: RotorOrigin::Explicit { index: 0 },
        span: 0..0,
    }
}

#[test]
fn upright_rotor_on_the_right_arm_rolls_left_and_ccw_yaws_right() {
    // Rotor on the right (+y), thrust up: lifts the right side, i.e. negative roll.
    let w = rotor_wrench(&rotor(
        [0.0, 0.5, 0.0],
        [0.0, 0.0, -1.0],
        Spin::Ccw,
        2.0,
        0.1,
    ));
    assert_eq!(w[2], -2.0); // Fz: up is negative z
    assert!((w[3] - -1.0).abs() < 1e-15, "Mx = {}", w[3]); // r x F = (0.5 * -2)
    assert_eq!(w[4], 0.0);
    assert!((w[5] - 0.1).abs() < 1e-15); // ccw rotor: reaction yaws the body clockwise (+)
}

#[test]
fn nose_rotor_pitches_up_and_cw_yaws_left() {
    let w = rotor_wrench(&rotor(
        [0.3, 0.0, 0.0],
        [0.0, 0.0, -1.0],
        Spin::Cw,
        1.0,
        0.02,
    ));
    assert!((w[4] - 0.3).abs() < 1e-15, "My = {}", w[4]);
    assert!((w[5] - -0.02).abs() < 1e-15);
}

#[test]
fn tilted_rotor_by_hand() {
    // Axis tilted 30 deg toward +y from straight up, rotor at (0.2, 0, -0.1).
    let (s, c) = 30f64.to_radians().sin_cos();
    let ct = 3.0;
    let cm = 0.05;
    let w = rotor_wrench(&rotor([0.2, 0.0, -0.1], [0.0, s, -c], Spin::Ccw, ct, cm));
    let f = [0.0, ct * s, -ct * c];
    // r x F written out component by component.
    let (rx, ry, rz) = (0.2, 0.0, -0.1);
    let m = [
        ry * f[2] - rz * f[1] - cm * 0.0,
        rz * f[0] - rx * f[2] - cm * s,
        rx * f[1] - ry * f[0] + cm * c,
    ];
    for (k, expected) in f.iter().chain(m.iter()).enumerate() {
        assert!(
            (w[k] - expected).abs() < 1e-14,
            "row {k}: {} vs {expected}",
            w[k]
        );
    }
}
