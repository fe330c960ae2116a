//! Linearisation against the analytic hover model written out here, and the ZOH pair against
//! direct integration of the continuous linear system.

use std::path::Path;

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use synth::linearize::{RotorDynamics, constant_velocity, discretize, hover, jacobians};
use synth::model::{Environment, Model, RotorHealth};

fn model(name: &str) -> Model {
    let spec = synth::load_designed(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../specs/{name}.toml")),
    )
    .expect("spec");
    Model::from_airframe(&spec.airframe)
}

fn skew(v: Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The hover linearisation derived by hand (see the module docs of `synth::linearize` for the
/// error state): thrust tilts with the attitude error, drag damps velocity, rotor momentum
/// couples the rates, each rotor's thrust and torque grow as `2 w0 B`, and the lag is first order
/// with the spin-up reaction on the body.
fn analytic_hover(m: &Model) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = m.rotor_count();
    let w0: Vec<f64> = m.hover_trim().expect("hover").rotor_speed;
    let b = &m.effectiveness;
    let mut f_body = Vector3::zeros();
    let mut h0 = Vector3::zeros();
    for i in 0..n {
        f_body += Vector3::new(b[(0, i)], b[(1, i)], b[(2, i)]) * w0[i] * w0[i];
        h0 += m.rotors[i].axis * (m.rotors[i].inertia * m.rotors[i].spin_sign * w0[i]);
    }
    let nx = 12 + n;
    let mut a = DMatrix::zeros(nx, nx);
    let mut bb = DMatrix::zeros(nx, n);
    let jinv = m.inertia_inv;
    for k in 0..3 {
        a[(k, 3 + k)] = 1.0; // dp = v
        a[(6 + k, 9 + k)] = 1.0; // dtheta = omega at rest
        a[(3 + k, 3 + k)] = -m.drag[k] / m.mass;
    }
    let tilt = -skew(f_body) / m.mass; // d(R F)/d theta = -[F]x
    let gyro = jinv * skew(h0); // -(dw x h0) = h0 x dw
    for r in 0..3 {
        for c in 0..3 {
            a[(3 + r, 6 + c)] = tilt[(r, c)];
            a[(9 + r, 9 + c)] = gyro[(r, c)];
        }
    }
    for i in 0..n {
        let rotor = &m.rotors[i];
        let t = rotor.time_constant;
        let force = Vector3::new(b[(0, i)], b[(1, i)], b[(2, i)]) * (2.0 * w0[i]);
        let torque = Vector3::new(b[(3, i)], b[(4, i)], b[(5, i)]) * (2.0 * w0[i]);
        let spin_up = rotor.axis * (rotor.inertia * rotor.spin_sign / t);
        let dw_dw = jinv * (torque + spin_up); // reaction -J_r s a dw/dt, dw/dt = (c - w)/T
        let dw_dc = jinv * (-spin_up);
        for k in 0..3 {
            a[(3 + k, 12 + i)] = force[k] / m.mass;
            a[(9 + k, 12 + i)] = dw_dw[k];
            bb[(9 + k, i)] = dw_dc[k];
        }
        a[(12 + i, 12 + i)] = -1.0 / t;
        bb[(12 + i, i)] = 1.0 / t;
    }
    (a, bb)
}

#[test]
fn hover_jacobians_match_the_analytic_model() {
    for name in ["quad_x", "hexa_x", "seed004_hexa", "coax_x8", "tilted_hexa"] {
        let m = model(name);
        let op = hover(&m).expect("hover");
        let (a, b) = jacobians(&m, &op, RotorDynamics::Lagged);
        let (a0, b0) = analytic_hover(&m);
        for (got, want, what) in [(&a, &a0, "A"), (&b, &b0, "B")] {
            for r in 0..want.nrows() {
                for c in 0..want.ncols() {
                    let scale = want.row(r).amax().max(1e-12);
                    assert!(
                        (got[(r, c)] - want[(r, c)]).abs() <= 1e-6 * scale,
                        "{name} {what}[{r}][{c}]: {} vs {}",
                        got[(r, c)],
                        want[(r, c)]
                    );
                }
            }
        }
    }
}

#[test]
fn reduced_model_drops_the_lag() {
    let m = model("hexa_x");
    let op = hover(&m).expect("hover");
    let (a, b) = jacobians(&m, &op, RotorDynamics::Reduced);
    let (a_full, _) = jacobians(&m, &op, RotorDynamics::Lagged);
    assert_eq!((a.nrows(), a.ncols(), b.ncols()), (12, 12, 6));
    // Without lag the speeds act directly: B equals the full A's rotor columns, less the spin-up
    // reaction (which needs dw/dt).
    for i in 0..6 {
        for k in 0..9 {
            assert!((b[(k, i)] - a_full[(k, 12 + i)]).abs() < 1e-9);
        }
    }
}

#[test]
fn zero_order_hold_matches_integrating_the_linear_system() {
    let m = model("hexa_x");
    let op = hover(&m).expect("hover");
    let (a, b) = jacobians(&m, &op, RotorDynamics::Lagged);
    let dt = 0.01;
    let (ad, bd) = discretize(&a, &b, dt);
    let (nx, nu) = (a.nrows(), b.ncols());
    // RK4 with 1000 substeps of dx/dt = A x + B u, u held.
    let simulate = |x0: DVector<f64>, u: DVector<f64>| {
        let h = dt / 1000.0;
        let f = |x: &DVector<f64>| &a * x + &b * &u;
        let mut x = x0;
        for _ in 0..1000 {
            let k1 = f(&x);
            let k2 = f(&(&x + &k1 * (h / 2.0)));
            let k3 = f(&(&x + &k2 * (h / 2.0)));
            let k4 = f(&(&x + &k3 * h));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        x
    };
    for j in 0..nx {
        let mut x0 = DVector::zeros(nx);
        x0[j] = 1.0;
        let x = simulate(x0, DVector::zeros(nu));
        assert!(
            (x - ad.column(j)).amax() < 1e-9 * (1.0 + ad.column(j).amax()),
            "A_d column {j}"
        );
    }
    for j in 0..nu {
        let mut u = DVector::zeros(nu);
        u[j] = 1.0;
        let x = simulate(DVector::zeros(nx), u);
        assert!(
            (x - bd.column(j)).amax() < 1e-9 * (1.0 + bd.column(j).amax()),
            "B_d column {j}"
        );
    }
}

#[test]
fn constant_velocity_trim_holds_the_velocity() {
    for name in ["quad_x", "hexa_x", "coax_x8"] {
        let m = model(name);
        let op = constant_velocity(&m, Vector3::new(5.0, -2.0, 0.5), 0.7).expect("trim");
        let n = m.rotor_count();
        let d = m.derivative(
            &op.state,
            &op.command,
            &vec![RotorHealth::Nominal; n],
            &Environment::default(),
        );
        assert!(d.velocity.norm() < 1e-9, "{name}: dv = {}", d.velocity);
        assert!(
            d.angular_velocity.norm() < 1e-9,
            "{name}: dw = {}",
            d.angular_velocity
        );
        // Flying forward into drag needs the nose down: body x points below the horizon.
        let nose = op.state.attitude * Vector3::x();
        assert!(nose.z > 0.0, "{name}: nose {nose}");
        let (a, _) = jacobians(&m, &op, RotorDynamics::Lagged);
        assert!(a.iter().all(|x| x.is_finite()));
    }
}
