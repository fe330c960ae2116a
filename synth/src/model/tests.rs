use super::*;
use nalgebra::DMatrix;

fn example(name: &str) -> Model {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../specs/{name}.toml"));
    let spec = crate::load(&path).expect("example spec");
    Model::from_airframe(&spec.airframe)
}

fn examples() -> Vec<Model> {
    [
        "quad_x",
        "quad_plus",
        "seed000_hexa",
        "hexa_x",
        "hexa_x_ppnnpn",
        "seed004_hexa",
        "coax_x8",
        "tilted_hexa",
    ]
    .iter()
    .map(|n| example(n))
    .collect()
}

fn nominal(n: usize) -> Vec<RotorHealth> {
    vec![RotorHealth::Nominal; n]
}

/// A body with no rotor forces at all and one spinning rotor of inertia `jr` (for the
/// gyroscopic test), or none.
fn bare_body(inertia: Matrix3<f64>, rotor: Option<(Vector3<f64>, f64, f64)>) -> Model {
    let rotors: Vec<RotorModel> = rotor
        .into_iter()
        .map(|(axis, spin_sign, jr)| RotorModel {
            position: Vector3::zeros(),
            ct: 0.0,
            cm: 0.0,
            axis,
            spin_sign,
            inertia: jr,
            time_constant: 0.03,
            omega_min: 0.0,
            omega_max: 2000.0,
            aero: RotorAero::default(),
        })
        .collect();
    Model {
        mass: 1.0,
        inertia,
        inertia_inv: inertia.try_inverse().expect("invertible"),
        gravity: 9.81,
        drag: Vector3::zeros(),
        parasitic_drag: Vector3::zeros(),
        effectiveness: DMatrix::zeros(6, rotors.len()),
        rotors,
    }
}

fn still(n: usize) -> State {
    State {
        position: Vector3::zeros(),
        velocity: Vector3::zeros(),
        attitude: UnitQuaternion::identity(),
        angular_velocity: Vector3::zeros(),
        rotor_speed: vec![0.0; n],
    }
}

#[test]
fn free_fall_with_rotors_stopped() {
    let mut model = example("hexa_x");
    model.drag = Vector3::zeros();
    let n = model.rotor_count();
    let health = vec![RotorHealth::Stopped; n];
    let mut s = still(n);
    let h = 1e-3;
    for _ in 0..2000 {
        s = rk4_step(
            &model,
            &s,
            &vec![500.0; n],
            &health,
            &Environment::default(),
            h,
        );
    }
    let t = 2.0;
    let g = model.gravity;
    assert!(
        (s.velocity - Vector3::new(0.0, 0.0, g * t)).norm() < 1e-9,
        "{}",
        s.velocity
    );
    assert!(
        (s.position - Vector3::new(0.0, 0.0, 0.5 * g * t * t)).norm() < 1e-9,
        "{}",
        s.position
    );
    assert!(s.attitude.angle() < 1e-12 && s.angular_velocity.norm() < 1e-12);
}

#[test]
fn hover_trim_has_zero_derivative_for_every_example() {
    for model in examples() {
        let trim = model.hover_trim().expect("examples hover");
        let n = model.rotor_count();
        let d = model.derivative(
            &trim,
            &trim.rotor_speed,
            &nominal(n),
            &Environment::default(),
        );
        assert!(
            d.velocity.norm() < 1e-9 * model.gravity,
            "dv = {}",
            d.velocity
        );
        assert!(
            d.angular_velocity.norm() < 1e-9,
            "dw = {}",
            d.angular_velocity
        );
        assert!(d.position.norm() == 0.0 && d.attitude.norm() == 0.0);
        assert!(d.rotor_speed.iter().all(|r| *r == 0.0));
    }
}

#[test]
fn rotor_forces_and_torques_follow_the_effectiveness_matrix() {
    // One rotor at a time, body level and at rest, no rotor inertia: m a - m g e3 = B_F u and
    // J dw/dt = B_M u, with B built from the spec by crate::effectiveness.
    for name in ["hexa_x", "tilted_hexa", "coax_x8"] {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../specs/{name}.toml"));
        let spec = crate::load(&path).expect("spec");
        let b = crate::effectiveness::effectiveness(&spec.airframe.rotors);
        let mut model = Model::from_airframe(&spec.airframe);
        for r in &mut model.rotors {
            r.inertia = 0.0;
        }
        let n = model.rotor_count();
        for i in 0..n {
            let mut s = still(n);
            s.rotor_speed[i] = 400.0;
            let d = model.derivative(
                &s,
                &s.rotor_speed.clone(),
                &nominal(n),
                &Environment::default(),
            );
            let u = 400.0f64 * 400.0;
            let force = (d.velocity - Vector3::new(0.0, 0.0, model.gravity)) * model.mass;
            let torque = model.inertia * d.angular_velocity;
            for k in 0..3 {
                assert!(
                    (force[k] - b[(k, i)] * u).abs() < 1e-9,
                    "{name} rotor {i} F{k}"
                );
                assert!(
                    (torque[k] - b[(3 + k, i)] * u).abs() < 1e-9,
                    "{name} rotor {i} M{k}"
                );
            }
        }
    }
}

#[test]
fn tumbling_conserves_angular_momentum_and_energy() {
    // Full, asymmetric inertia; no rotor effects; 10 s at 1 kHz. RK4 drift stated: below 1e-9
    // relative for both quantities.
    let inertia = Matrix3::new(
        0.03, 0.002, -0.001, 0.002, 0.045, 0.003, -0.001, 0.003, 0.06,
    );
    let model = bare_body(inertia, None);
    let mut s = still(0);
    s.angular_velocity = Vector3::new(2.0, -3.0, 1.5);
    let momentum = |s: &State| s.attitude * (model.inertia * s.angular_velocity);
    let energy = |s: &State| {
        0.5 * s
            .angular_velocity
            .dot(&(model.inertia * s.angular_velocity))
    };
    let (l0, e0) = (momentum(&s), energy(&s));
    let env = Environment::default();
    for _ in 0..10_000 {
        s = rk4_step(&model, &s, &[], &[], &env, 1e-3);
    }
    let dl = (momentum(&s) - l0).norm() / l0.norm();
    let de = (energy(&s) - e0).abs() / e0;
    assert!(
        dl < 1e-9 && de < 1e-9,
        "momentum drift {dl:e}, energy drift {de:e}"
    );
    assert!((s.attitude.quaternion().norm() - 1.0).abs() < 1e-12);
}

#[test]
fn gyroscopic_torque_has_the_hand_derived_sign() {
    // A ccw rotor with upward thrust axis a = [0, 0, -1] spins at w, so its angular momentum in
    // the body is h = J_r w a = [0, 0, -J_r w]. Rolling at p turns h: dh/dt = [p, 0, 0] x h =
    // [0, p J_r w, 0]. The body supplies that torque to the rotor and feels the opposite, so it
    // pitches nose down: dq/dt = -p J_r w / Iyy.
    let (jr, w, p) = (3e-5, 800.0, 2.0);
    let inertia = Matrix3::from_diagonal(&Vector3::new(0.02, 0.03, 0.04));
    let model = bare_body(inertia, Some((Vector3::new(0.0, 0.0, -1.0), 1.0, jr)));
    let mut s = still(1);
    s.rotor_speed[0] = w;
    s.angular_velocity = Vector3::new(p, 0.0, 0.0);
    let d = model.derivative(&s, &[w], &nominal(1), &Environment::default());
    let expected = -p * jr * w / 0.03;
    assert!(
        (d.angular_velocity.y - expected).abs() < 1e-12,
        "{} vs {expected}",
        d.angular_velocity.y
    );
    assert!(d.angular_velocity.x.abs() < 1e-15 && d.angular_velocity.z.abs() < 1e-15);
}

#[test]
fn spinning_up_a_rotor_yaws_the_body_the_other_way() {
    // Accelerating a ccw rotor (angular momentum along its axis, up = -z) needs a motor torque
    // along -z on the rotor; the body gets +z: positive (nose-right) yaw acceleration.
    let jr = 3e-5;
    let model = bare_body(
        Matrix3::identity() * 0.02,
        Some((Vector3::new(0.0, 0.0, -1.0), 1.0, jr)),
    );
    let s = still(1);
    let d = model.derivative(&s, &[600.0], &nominal(1), &Environment::default());
    let dw = 600.0 / 0.03;
    assert!((d.rotor_speed[0] - dw).abs() < 1e-9);
    assert!(
        (d.angular_velocity.z - jr * dw / 0.02).abs() < 1e-9,
        "{}",
        d.angular_velocity.z
    );
}

#[test]
fn motor_lag_step_response_is_first_order() {
    let model = bare_body(
        Matrix3::identity() * 0.02,
        Some((Vector3::new(0.0, 0.0, -1.0), 1.0, 0.0)),
    );
    let mut s = still(1);
    s.rotor_speed[0] = 200.0;
    let h = 1e-3;
    for k in 1..=100 {
        s = rk4_step(
            &model,
            &s,
            &[700.0],
            &nominal(1),
            &Environment::default(),
            h,
        );
        let t = k as f64 * h;
        let exact = 700.0 + (200.0 - 700.0) * (-t / 0.03).exp();
        // RK4 truncation at h/T = 1/30 is about 2e-9 of the step size per unit time.
        assert!(
            (s.rotor_speed[0] - exact).abs() < 1e-8 * 500.0,
            "t = {t}: {} vs {exact}",
            s.rotor_speed[0]
        );
    }
    // Commands beyond the limit are clamped: the speed approaches omega_max, never more.
    let mut s = still(1);
    for _ in 0..1000 {
        s = rk4_step(&model, &s, &[1e6], &nominal(1), &Environment::default(), h);
    }
    assert!(s.rotor_speed[0] <= 2000.0 && s.rotor_speed[0] > 1999.0);
}

#[test]
fn a_stopped_rotor_spins_down_and_stops_pushing() {
    let model = example("hexa_x");
    let mut s = model.hover_trim().expect("hover");
    let n = model.rotor_count();
    let mut health = nominal(n);
    health[0] = RotorHealth::Stopped;
    let command = s.rotor_speed.clone();
    let d = model.derivative(&s, &command, &health, &Environment::default());
    assert!(d.rotor_speed[0] < 0.0, "spins down");
    // Immediately after the stop its thrust is gone: the vehicle sinks and tips.
    assert!(d.velocity.z > 0.0 && d.angular_velocity.norm() > 0.0);
    for _ in 0..1000 {
        s = rk4_step(&model, &s, &command, &health, &Environment::default(), 1e-3);
    }
    assert!(s.rotor_speed[0] < 1e-6 * command[0]);
}

#[test]
fn a_lost_rotor_takes_its_angular_momentum_with_it() {
    // Stopped at hover, spinning down: the body feels neither the rotor's spin (gyroscopic
    // torque while it rolls) nor its spin-down, so the body's angular acceleration is that of the
    // same airframe whose rotor has no inertia at all.
    let model = example("hexa_x");
    let mut inertialess = model.clone();
    inertialess.rotors[0].inertia = 0.0;
    let mut s = model.hover_trim().expect("hover");
    s.angular_velocity = Vector3::new(0.5, -0.3, 0.2);
    let n = model.rotor_count();
    let mut health = nominal(n);
    health[0] = RotorHealth::Stopped;
    let command = s.rotor_speed.clone();
    let env = Environment::default();
    let d = model.derivative(&s, &command, &health, &env);
    let d0 = inertialess.derivative(&s, &command, &health, &env);
    assert!(d.rotor_speed[0] < 0.0, "spins down");
    assert!(
        (d.angular_velocity - d0.angular_velocity).norm() <= 1e-12 * d0.angular_velocity.norm(),
        "{} vs {}",
        d.angular_velocity,
        d0.angular_velocity
    );
    // Working, the same rotor's spin does act on the body.
    let nominal_health = nominal(n);
    let w = model.derivative(&s, &command, &nominal_health, &env);
    let w0 = inertialess.derivative(&s, &command, &nominal_health, &env);
    assert!((w.angular_velocity - w0.angular_velocity).norm() > 1e-3);
}

/// The hover trim of `model` moving at `velocity` (world NED, m/s) through still air.
fn moving(model: &Model, velocity: Vector3<f64>) -> State {
    State {
        velocity,
        ..model.hover_trim().expect("trim")
    }
}

/// d velocity / dt of `model` at `state` with its trim speeds commanded.
fn acceleration(model: &Model, state: &State) -> Vector3<f64> {
    let n = model.rotor_count();
    model
        .derivative(
            state,
            &state.rotor_speed,
            &nominal(n),
            &Environment::default(),
        )
        .velocity
}

#[test]
fn typical_aerodynamics_make_the_stated_fractions_of_hover_thrust() {
    // Each ratio of `TruthAero::Typical` read back from the model's acceleration: without
    // `[aero]` only body.drag acts; with `typical` forward flight at 1 m/s adds 10 % (rotor
    // drag) + 0.2 % (parasitic) of the weight against the motion and 0.3 % of it upward
    // (translational lift), and a 1 m/s climb loses 20 % of the thrust (induced inflow).
    // Only where every axis is vertical do the rotors' hover thrusts sum to the weight and
    // their in-plane airspeed equal the vehicle's (tilted_hexa's sum is W / cos 20 deg).
    let upright = |m: &Model| m.rotors.iter().all(|r| (r.axis.z + 1.0).abs() < 1e-12);
    for plain in examples().into_iter().filter(upright) {
        let g = plain.gravity;
        let typical = TruthAero::Typical.apply(&plain);
        let tol = 1e-9 * g;
        let forward = Vector3::new(1.0, 0.0, 0.0);
        let without = acceleration(&plain, &moving(&plain, forward));
        assert!(
            (without.x + plain.drag.x / plain.mass).abs() < tol,
            "{without}"
        );
        let with = acceleration(&typical, &moving(&typical, forward));
        let expected_x = -(aero::TYPICAL_ROTOR_DRAG + aero::TYPICAL_PARASITIC_DRAG) * g
            - plain.drag.x / plain.mass;
        assert!(
            (with.x - expected_x).abs() < 1e-6 * g,
            "{with} vs {expected_x} ({} rotors)",
            plain.rotor_count()
        );
        let lift = aero::TYPICAL_TRANSLATIONAL_LIFT * g;
        assert!(
            (with.z - (without.z - lift)).abs() < 1e-6 * g,
            "{with} {without}"
        );

        let climb = Vector3::new(0.0, 0.0, -1.0);
        let without = acceleration(&plain, &moving(&plain, climb));
        let with = acceleration(&typical, &moving(&typical, climb));
        // Thrust loss pushes down (+z); parasitic drag opposes the climb (+z) too.
        let expected =
            without.z + (aero::TYPICAL_INDUCED_INFLOW + aero::TYPICAL_PARASITIC_DRAG) * g;
        assert!((with.z - expected).abs() < 1e-6 * g, "{with} vs {expected}");
    }
}

#[test]
fn without_aero_or_with_none_the_model_is_unchanged() {
    for plain in examples() {
        let none = TruthAero::None.apply(&TruthAero::Typical.apply(&plain));
        let state = moving(&plain, Vector3::new(2.0, -1.0, 0.5));
        assert_eq!(acceleration(&plain, &state), acceleration(&none, &state));
        assert_eq!(TruthAero::Spec.apply(&plain), plain);
    }
}

#[test]
fn rotor_drag_damps_yaw_rate_through_the_hub_velocities() {
    // Yawing at r moves each hub at r x position through still air; the H-forces oppose those
    // motions, so their moment opposes the yaw rate.
    let model = TruthAero::Typical.apply(&example("hexa_x"));
    let mut state = model.hover_trim().expect("trim");
    state.angular_velocity = Vector3::new(0.0, 0.0, 1.0);
    let n = model.rotor_count();
    let spinning = model.derivative(
        &state,
        &state.rotor_speed,
        &nominal(n),
        &Environment::default(),
    );
    let plain = example("hexa_x");
    let reference = plain.derivative(
        &state,
        &state.rotor_speed,
        &nominal(n),
        &Environment::default(),
    );
    let damping = spinning.angular_velocity.z - reference.angular_velocity.z;
    assert!(damping < 0.0, "yaw acceleration change {damping}");
}

#[test]
fn blade_flapping_pitches_the_nose_up_in_forward_flight() {
    // FRD: moving forward (+x) with the thrust up (-z), the discs flap back and the moment
    // k w (v x a) = k w (x cross -z) = +y is nose-up.
    let mut model = example("quad_x");
    for r in &mut model.rotors {
        r.aero.blade_flapping = 1e-5;
    }
    let mut state = moving(&model, Vector3::new(3.0, 0.0, 0.0));
    state.angular_velocity = Vector3::zeros();
    let n = model.rotor_count();
    let d = model.derivative(
        &state,
        &state.rotor_speed,
        &nominal(n),
        &Environment::default(),
    );
    assert!(d.angular_velocity.y > 0.0, "{}", d.angular_velocity);
    assert!(d.angular_velocity.x.abs() < 1e-9 * d.angular_velocity.y.abs().max(1.0));
}

#[test]
fn induced_inflow_never_reverses_a_rotors_thrust() {
    let model = TruthAero::Typical.apply(&example("quad_x"));
    // Climbing at 100 m/s would lose 20 times the hover thrust; the rotor loses only all of it.
    let state = moving(&model, Vector3::new(0.0, 0.0, -100.0));
    let a = acceleration(&model, &state);
    let drag_only = (model.drag.z * 100.0 + model.parasitic_drag.z * 1e4) / model.mass;
    assert!((a.z - (model.gravity + drag_only)).abs() < 1e-6, "{a}");
}

#[test]
fn hover_drag_is_the_derivative_of_the_models_drag_at_hover() {
    // Each example with typical aerodynamics, at its hover trim, moving slowly along each body
    // axis: the velocity derivative is the hover drag's `-(L v + q |v| v)` to first order (the
    // translational lift, quadratic and along the thrust, is left out of `L`).
    for model in examples() {
        let model = super::TruthAero::Typical.apply(&model);
        let drag = model.hover_drag();
        let trim = model.hover_trim().expect("examples hover");
        let n = model.rotor_count();
        for axis in 0..3 {
            let mut moving = trim.clone();
            let v = 0.05;
            moving.velocity[axis] = v;
            let d = model.derivative(
                &moving,
                &trim.rotor_speed,
                &nominal(n),
                &Environment::default(),
            );
            let mut body = nalgebra::Vector3::zeros();
            body[axis] = v;
            let expected = -(drag.linear * body + drag.quadratic.component_mul(&body) * v);
            // Translational lift at 0.05 m/s is 0.3 % of hover thrust times 0.0025: 1e-5 g.
            assert!(
                (d.velocity - expected).norm() < 2e-4 * model.gravity,
                "axis {axis}: {} vs {expected}",
                d.velocity
            );
        }
        assert!(drag.linear[(0, 0)] > 0.0 && !drag.is_none());
    }
    // Without aerodynamics or body drag there is nothing to cancel.
    let bare = super::TruthAero::None.apply(&examples()[0]);
    let mut bare = bare;
    bare.drag = nalgebra::Vector3::zeros();
    assert!(bare.hover_drag().is_none());
}

/// Lists shorter than the rotor count read as the missing rotors at rest, commanded to 0 and
/// nominal: the same derivative as the lists written out so.
#[test]
fn short_lists_read_as_rotors_at_rest_commanded_to_zero_and_nominal() {
    let model = TruthAero::Typical.apply(&example("hexa_x"));
    let mut state = model.hover_trim().expect("hover");
    state.velocity = Vector3::new(1.0, -0.4, 0.3);
    state.angular_velocity = Vector3::new(0.2, -0.1, 0.3);
    let environment = Environment {
        wind: Vector3::new(0.5, 0.2, -0.1),
        ..Environment::default()
    };
    let command: Vec<f64> = state.rotor_speed.iter().map(|w| w * 1.1).collect();
    let mut short_state = state.clone();
    short_state.rotor_speed.truncate(4);
    let mut full_state = short_state.clone();
    full_state.rotor_speed.extend([0.0, 0.0]);
    let short = model.derivative(&short_state, &command[..5], &nominal(3), &environment);
    let mut padded_command = command[..5].to_vec();
    padded_command.push(0.0);
    let full = model.derivative(&full_state, &padded_command, &nominal(6), &environment);
    assert_eq!(short, full);
    assert!(full.rotor_speed.iter().all(|r| r.is_finite()) && full.velocity.norm() > 0.0);
}
