//! Property tests of the runtime cascade with real airframe tables: whatever the state and
//! setpoint (finite, huge, infinite or NaN) and whatever rotors are failed, every output is
//! finite and within the actuator limits, and every integrator stays within its bound.

use std::path::PathBuf;
use std::sync::LazyLock;

use proptest::prelude::*;
use rotorgen_runtime::control::cascade::{AttitudeSetpoint, Cascade, CascadeConfig, VehicleState};
use rotorgen_runtime::control::position::PositionSetpoint;
use synth::control::{cascade_config, design};

fn config<const N: usize>(spec: &str) -> CascadeConfig<N> {
    config_with::<N>(spec, "")
}

/// The configuration of an example spec with `control` appended as its `[control]` section.
fn config_with<const N: usize>(spec: &str, control: &str) -> CascadeConfig<N> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../specs")
        .join(spec);
    let text = std::fs::read_to_string(&path).expect("spec") + "\n[control]\n" + control;
    let spec = synth::load_str_designed(&path, text).unwrap_or_else(|e| panic!("{e}"));
    let d = design(&spec.airframe).unwrap_or_else(|e| panic!("{e}"));
    cascade_config::<N>(&spec.airframe, &d).expect("rotor count matches")
}

/// Mostly plausible values, sometimes absurd or non-finite ones.
fn value(scale: f32) -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => -scale..scale,
        1 => prop::sample::select(vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MAX,
            -f32::MAX,
            1.0e30,
            0.0,
        ]),
    ]
}

fn vec3(scale: f32) -> impl Strategy<Value = [f32; 3]> {
    [value(scale), value(scale), value(scale)]
}

fn state() -> impl Strategy<Value = VehicleState> {
    (
        vec3(20.0),
        vec3(10.0),
        [value(1.0), value(1.0), value(1.0), value(1.0)],
        vec3(20.0),
    )
        .prop_map(
            |(position, velocity, attitude, angular_velocity)| VehicleState {
                position,
                velocity,
                attitude,
                angular_velocity,
            },
        )
}

fn setpoint() -> impl Strategy<Value = PositionSetpoint> {
    (
        vec3(20.0),
        vec3(10.0),
        vec3(10.0),
        vec3(50.0),
        value(10.0),
        value(5.0),
    )
        .prop_map(
            |(position, velocity, acceleration, jerk, yaw, yaw_rate)| PositionSetpoint {
                position,
                velocity,
                acceleration,
                jerk,
                yaw,
                yaw_rate,
            },
        )
}

fn attitude_setpoint() -> impl Strategy<Value = AttitudeSetpoint> {
    (vec3(4.0), value(60.0)).prop_map(|(angles, thrust)| AttitudeSetpoint { angles, thrust })
}

/// A step's command: a position setpoint, or now and then an attitude command.
#[derive(Debug, Clone)]
enum Command {
    Position(PositionSetpoint),
    Attitude(AttitudeSetpoint),
}

fn command() -> impl Strategy<Value = Command> {
    prop_oneof![
        4 => setpoint().prop_map(Command::Position),
        1 => attitude_setpoint().prop_map(Command::Attitude),
    ]
}

fn check<const N: usize>(
    c: &CascadeConfig<N>,
    steps: &[(VehicleState, Command)],
    mask: u32,
) -> Result<(), TestCaseError> {
    let mut cascade = Cascade::<N>::new();
    cascade.set_failed_rotors(mask);
    for (state, command) in steps {
        let out = match command {
            Command::Position(setpoint) => cascade.step(c, state, setpoint),
            Command::Attitude(setpoint) => cascade.step_attitude(c, state, setpoint),
        };
        for i in 0..N {
            let w = out.rotor_speed[i];
            let failed = mask & (1 << i) != 0;
            prop_assert!(w.is_finite(), "rotor {i}: {w}");
            if failed {
                prop_assert_eq!(w, 0.0, "failed rotor {} commanded", i);
            } else {
                prop_assert!(
                    w >= c.omega_min[i] * (1.0 - 1e-6) && w <= c.omega_max[i] * (1.0 + 1e-6),
                    "rotor {i}: {w} outside [{}, {}]",
                    c.omega_min[i],
                    c.omega_max[i]
                );
            }
            let t = out.throttle[i];
            prop_assert!((0.0..=1.0).contains(&t), "throttle {i}: {t}");
        }
        let (position, rate) = cascade.integrals();
        for k in 0..3 {
            prop_assert!(position[k].abs() <= c.position.max_integral * (1.0 + 1e-6));
            prop_assert!(rate[k].abs() <= c.rate.integral_limit[k].abs() * (1.0 + 1e-6));
        }
        let all_finite = match command {
            Command::Position(setpoint) => {
                state
                    .position
                    .iter()
                    .chain(&state.velocity)
                    .chain(&state.attitude)
                    .chain(&state.angular_velocity)
                    .all(|x| x.is_finite())
                    && setpoint
                        .position
                        .iter()
                        .chain(&setpoint.velocity)
                        .chain(&setpoint.acceleration)
                        .chain(&setpoint.jerk)
                        .all(|x| x.is_finite())
                    && setpoint.yaw.is_finite()
                    && setpoint.yaw_rate.is_finite()
            }
            // An attitude command reads neither position nor velocity.
            Command::Attitude(setpoint) => {
                state
                    .attitude
                    .iter()
                    .chain(&state.angular_velocity)
                    .chain(&setpoint.angles)
                    .all(|x| x.is_finite())
                    && setpoint.thrust.is_finite()
            }
        };
        let usable_attitude = state.attitude.iter().map(|x| x * x).sum::<f32>() > 1.0e-6;
        if !all_finite || !usable_attitude {
            prop_assert!(out.status.input_fault, "non-finite input not reported");
        }
    }
    Ok(())
}

fn steps() -> impl Strategy<Value = Vec<(VehicleState, Command)>> {
    prop::collection::vec((state(), command()), 1..40)
}

// Designing the gains (LQR especially) costs far more than a case: do it once per airframe.
static QUAD: LazyLock<CascadeConfig<4>> = LazyLock::new(|| config::<4>("quad_x.toml"));
static HEXA: LazyLock<CascadeConfig<6>> = LazyLock::new(|| config::<6>("hexa_x_ppnnpn.toml"));
static HEXA_LQR: LazyLock<CascadeConfig<6>> =
    LazyLock::new(|| config_with::<6>("hexa_x_ppnnpn.toml", "synthesis = \"lqr\"\n"));
static OCTO: LazyLock<CascadeConfig<8>> = LazyLock::new(|| config::<8>("coax_x8.toml"));
static BACKSTEPPING: LazyLock<CascadeConfig<4>> =
    LazyLock::new(|| config_with::<4>("quad_x.toml", "synthesis = \"backstepping\"\n"));
static EULER_PID: LazyLock<CascadeConfig<4>> =
    LazyLock::new(|| config_with::<4>("quad_x.toml", "synthesis = \"euler_pid\"\n"));
static FUZZY: LazyLock<CascadeConfig<4>> =
    LazyLock::new(|| config_with::<4>("quad_x.toml", "synthesis = \"fuzzy\"\n"));

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn quad_outputs_stay_finite_and_in_limits(s in steps(), mask in 0u32..16) {
        check::<4>(&QUAD, &s, mask)?;
    }

    #[test]
    fn hexa_outputs_stay_finite_and_in_limits(s in steps(), mask in 0u32..64) {
        check::<6>(&HEXA, &s, mask)?;
    }

    #[test]
    fn lqr_outputs_stay_finite_and_in_limits(s in steps(), mask in 0u32..64) {
        check::<6>(&HEXA_LQR, &s, mask)?;
    }

    #[test]
    fn octo_outputs_stay_finite_and_in_limits(s in steps(), mask in 0u32..256) {
        check::<8>(&OCTO, &s, mask)?;
    }

    #[test]
    fn seed_law_outputs_stay_finite_and_in_limits(s in steps(), mask in 0u32..16) {
        check::<4>(&BACKSTEPPING, &s, mask)?;
        check::<4>(&EULER_PID, &s, mask)?;
        check::<4>(&FUZZY, &s, mask)?;
    }
}

#[test]
fn a_nan_state_gives_hover_thrust_and_a_fault_flag() {
    let c = config::<6>("hexa_x.toml");
    let mut cascade = Cascade::<6>::new();
    let mut state = VehicleState::LEVEL;
    state.position = [f32::NAN, 0.0, 0.0];
    let out = cascade.step(&c, &state, &PositionSetpoint::default());
    assert!(out.status.input_fault);
    // Level, no rates: hover thrust and (almost) no torque.
    let thrust = -out.wrench[2];
    assert!(
        (thrust - c.vehicle.mass * c.vehicle.gravity).abs() < 1e-3,
        "{thrust}"
    );
    assert!(
        out.wrench[3..].iter().all(|t| t.abs() < 1e-6),
        "{:?}",
        out.wrench
    );
    let hover = out.rotor_speed;
    assert!(
        hover.iter().all(|w| (w - hover[0]).abs() < 1.0),
        "{hover:?}"
    );
}

#[test]
fn measured_rotor_speeds_close_the_speed_loop_when_the_spec_asks_for_it() {
    let c = config_with::<6>("hexa_x.toml", "rotor_speed_feedback = true\n");
    assert!(c.speed_loop.is_some());
    let open = config::<6>("hexa_x.toml");
    assert!(open.speed_loop.is_none());
    let hover = VehicleState {
        position: [0.0, 0.0, -1.0],
        ..VehicleState::LEVEL
    };
    let sp = PositionSetpoint {
        position: [0.0, 0.0, -1.0],
        ..PositionSetpoint::default()
    };
    let mut cascade = Cascade::<6>::new();
    // Rotor 1 measured 50 rad/s slow: its throttle rises above the open-loop map's, and keeps
    // rising while the error persists (the integral).
    let mut previous = 0.0;
    for k in 0..50 {
        let probe = cascade.step(&c, &hover, &sp);
        let mut measured = probe.rotor_speed;
        measured[0] -= 50.0;
        cascade.reset();
        for _ in 0..k {
            cascade.step_with_rotor_speeds(&c, &hover, &sp, &measured);
        }
        let out = cascade.step_with_rotor_speeds(&c, &hover, &sp, &measured);
        let open_loop = c.motor.throttle(&out.rotor_speed, 0);
        assert!(out.throttle[0] > open_loop[0], "step {k}");
        assert!((out.throttle[1] - open_loop[1]).abs() < 1e-6, "step {k}");
        assert!(out.throttle[0] >= previous - 1e-7, "step {k}");
        previous = out.throttle[0];
        cascade.reset();
    }
}
