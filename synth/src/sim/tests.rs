use super::*;

fn hexa() -> Model {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/hexa_x.toml");
    Model::from_airframe(&crate::load(&path).expect("spec").airframe)
}

fn trim_commands(model: &Model) -> Vec<f64> {
    model.hover_trim().expect("hover").rotor_speed
}

fn hold(model: &Model) -> ScriptedCommands {
    ScriptedCommands {
        period: 0.001,
        script: vec![(0.0, trim_commands(model))],
    }
}

#[test]
fn trim_commands_hold_hover_open_loop() {
    let model = hexa();
    let scenario = Scenario::standard("hover", 6).expect("hover");
    let run = simulate(&model, &scenario, &mut hold(&model));
    assert_eq!(run.samples.len(), 10_000);
    assert!(run.metrics.max_position_error_m < 1e-6, "{:?}", run.metrics);
    assert!(run.metrics.envelope_ok);
    assert_eq!(run.metrics.saturated_fraction, 0.0);
}

#[test]
fn computation_delay_postpones_the_response() {
    let model = hexa();
    let w0 = trim_commands(&model);
    let up: Vec<f64> = w0.iter().map(|w| w * 1.05).collect();
    let vz_after = |delay: f64| {
        let mut scenario = Scenario::new(
            "climb",
            1.02,
            Trajectory::Hover {
                position: Vector3::zeros(),
                yaw: 0.0,
            },
        );
        scenario.computation_delay = Some(delay);
        let mut c = ScriptedCommands {
            period: 0.001,
            script: vec![(0.0, w0.clone()), (1.0, up.clone())],
        };
        let run = simulate(&model, &scenario, &mut c);
        run.samples
            .iter()
            .find(|s| (s.t - 1.006).abs() < 1e-9)
            .map(|s| s.velocity.z)
            .expect("sample")
    };
    let fast = vz_after(0.001);
    let slow = vz_after(0.010);
    assert!(
        fast < -1e-4,
        "with one period of delay the climb has begun: {fast}"
    );
    assert!(
        slow.abs() < 1e-12,
        "with 10 ms of delay nothing has happened yet: {slow}"
    );
}

#[test]
fn seed003_wind_accelerates_the_hovering_body_by_f_over_m() {
    let model = hexa();
    let mut scenario = Scenario::standard("octagonal_helix", 6).expect("scenario");
    scenario.trajectory = Trajectory::Hover {
        position: Vector3::zeros(),
        yaw: 0.0,
    };
    scenario.duration = 3.0;
    let mut drag_free = model.clone();
    drag_free.drag = Vector3::zeros();
    let run = simulate(&drag_free, &scenario, &mut hold(&drag_free));
    for s in run.samples.iter().step_by(250) {
        let expected = 0.5 / model.mass * (1.0 - s.t.cos());
        for k in 0..3 {
            assert!(
                (s.velocity[k] - expected).abs() < 1e-8,
                "t = {}: v{k} = {} vs {expected}",
                s.t,
                s.velocity[k]
            );
        }
    }
}

#[test]
fn an_uncontrolled_rotor_failure_leaves_the_envelope() {
    let model = hexa();
    let scenario = Scenario::standard("rotor_failure_1", 6).expect("scenario");
    let run = simulate(&model, &scenario, &mut hold(&model));
    assert!(!run.metrics.envelope_ok, "{:?}", run.metrics);
    let before = run.samples.iter().find(|s| s.t >= 4.9).expect("sample");
    assert!(before.euler[0].abs() < 1e-9 && before.euler[1].abs() < 1e-9);
}

#[test]
fn monte_carlo_is_identical_on_one_and_two_threads() {
    let model = hexa();
    let scenarios: Vec<Scenario> = (0..6)
        .map(|seed| Scenario {
            seed,
            duration: 2.0,
            uncertainty: Uncertainty {
                mass: 0.2,
                inertia: 0.2,
                ct: 0.2,
                cm: 0.2,
                aero: 0.5,
            },
            ..Scenario::standard("turbulence", 6).expect("scenario")
        })
        .collect();
    let run_with = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| run_many(&model, &scenarios, |_| hold(&model)))
    };
    let (one, two) = (run_with(1), run_with(2));
    assert_eq!(one, two);
    // Different seeds really differ (turbulence, sensor noise and model draws are seeded).
    assert_ne!(one[0].final_state, one[1].final_state);
}

#[test]
fn standard_scenarios_resolve_and_unknown_names_do_not() {
    for name in Scenario::standard_names(6) {
        let s = Scenario::standard(&name, 6).expect("known name");
        assert_eq!(s.name, name);
        assert!(s.duration > 0.0);
    }
    assert!(Scenario::standard("rotor_failure_7", 6).is_none());
    assert!(Scenario::standard("rotor_failure_0", 6).is_none());
    assert!(Scenario::standard("hover2", 6).is_none());
}

#[test]
fn gust_is_one_minus_cosine() {
    let d = [Disturbance::Gust {
        start: 1.0,
        duration: 2.0,
        peak: Vector3::new(4.0, 0.0, 0.0),
    }];
    let state = hexa().hover_trim().expect("hover");
    let ds = disturbance::DisturbanceState::new(&d);
    assert_eq!(ds.environment(&d, 0.5, &state).wind.x, 0.0);
    assert!((ds.environment(&d, 2.0, &state).wind.x - 4.0).abs() < 1e-12);
    assert!((ds.environment(&d, 1.5, &state).wind.x - 2.0).abs() < 1e-12);
    assert_eq!(ds.environment(&d, 3.5, &state).wind.x, 0.0);
}

#[test]
fn dryden_turbulence_has_the_requested_intensity() {
    use rand::SeedableRng;
    let d = [Disturbance::Dryden {
        sigma: 1.5,
        length: 50.0,
        airspeed: 5.0,
    }];
    let state = hexa().hover_trim().expect("hover");
    let mut ds = disturbance::DisturbanceState::new(&d);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (mut sum_sq, mut n) = (0.0, 0);
    for k in 0..400_000 {
        ds.advance(&d, 0.01, &mut rng);
        if k > 10_000 {
            sum_sq += ds.environment(&d, 0.0, &state).wind.norm_squared() / 3.0;
            n += 1;
        }
    }
    let rms = (sum_sq / n as f64).sqrt();
    // 3,900 s of a 10 s correlation time: the estimate is good to a few percent.
    assert!((rms - 1.5).abs() < 0.1, "rms {rms}");
}

#[test]
fn a_run_that_stops_early_reports_what_it_flew_not_a_perfect_flight() {
    // Rotor commands that turn non-finite at 0.5 s, before the 2 s start-up ends: the run stops
    // there. Before, every error was taken over the empty after-start-up window and read 0.
    let model = hexa();
    let w0 = trim_commands(&model);
    let fast: Vec<f64> = w0.iter().map(|w| w * 1.3).collect();
    let broken = vec![f64::NAN; w0.len()];
    let mut c = ScriptedCommands {
        period: 0.001,
        script: vec![(0.0, fast), (0.5, broken)],
    };
    let scenario = Scenario::standard("hover", 6).expect("hover");
    let run = simulate(&model, &scenario, &mut c);
    let m = &run.metrics;
    assert!(!m.envelope_ok);
    assert!(m.flown_s < 0.6 && m.flown_s > 0.4, "{m:?}");
    assert!(
        m.max_position_error_m > 0.05,
        "the climb before the stop counts: {m:?}"
    );
    assert!(
        m.rms_position_error_m > 0.0 && m.rms_position_error_m.is_finite(),
        "{m:?}"
    );
}

#[test]
fn the_envelope_bounds_attitude_error_and_body_rates_unless_yaw_is_given_up() {
    // The same spinning flight (yaw rate 3 rad/s, level, in place) judged twice.
    let model = hexa();
    let scenario = Scenario::standard("hover", 6).expect("hover");
    let spin = |yaw_free: bool| {
        let mut s = scenario.clone();
        s.envelope.yaw_free = yaw_free;
        let mut st = model.hover_trim().expect("hover");
        st.position = Vector3::new(0.0, 0.0, -1.0);
        st.angular_velocity = Vector3::new(0.0, 0.0, 3.0);
        s.initial = Initial::State(st);
        simulate(&model, &s, &mut hold(&model))
    };
    let judged = spin(false);
    assert!(
        judged.metrics.max_attitude_error_deg > 60.0,
        "{:?}",
        judged.metrics
    );
    assert!(
        !judged.metrics.envelope_ok,
        "a 180 deg yaw error is not a flight in the envelope"
    );
    let free = spin(true);
    assert!(free.metrics.envelope_ok, "{:?}", free.metrics);
}

/// Samples every 10 ms whose position follows `path(t)`, from a real run's first sample.
fn samples_along(path: impl Fn(f64) -> Vector3<f64>, duration: f64) -> Vec<Sample> {
    let model = hexa();
    let scenario = Scenario::standard("hover", 6).expect("hover");
    let run = simulate(&model, &scenario, &mut hold(&model));
    let first = run.samples.first().expect("a sample").clone();
    (0..=(duration / 0.01).round() as usize)
        .map(|k| {
            let t = k as f64 * 0.01;
            Sample {
                t,
                position: path(t),
                ..first.clone()
            }
        })
        .collect()
}

#[test]
fn the_step_overshoot_is_the_worst_axis_not_the_step_direction() {
    // North rings (about 20 % past the target), down arrives monotonically: along the combined
    // north+up direction the travel peaks at about half that, which the old figure reported.
    let from = Vector3::zeros();
    let to = Vector3::new(1.0, 0.0, -1.0);
    let samples = samples_along(
        |t| {
            let north = 1.0 - (-1.5 * t).exp() * (3.0 * t).cos();
            Vector3::new(north, 0.0, -(1.0 - (-3.0 * t).exp()))
        },
        8.0,
    );
    let r = step_response(&samples, &from, &to, 0.0);
    let north = r
        .axes
        .iter()
        .find(|a| a.axis == "north")
        .expect("north judged");
    let down = r
        .axes
        .iter()
        .find(|a| a.axis == "down")
        .expect("down judged");
    assert!(
        r.axes.iter().all(|a| a.axis != "east"),
        "east does not step: {r:?}"
    );
    assert!(north.overshoot_pct > 15.0, "{north:?}");
    assert_eq!(down.overshoot_pct, 0.0, "{down:?}");
    assert_eq!(r.overshoot_pct, north.overshoot_pct);
    assert_eq!(
        r.settling_time_s,
        north.settling_time_s.max(down.settling_time_s)
    );
    // Along the combined direction the same flight overshoots far less.
    let combined = samples
        .iter()
        .map(|s| s.position.dot(&to) / to.norm_squared())
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((combined - 1.0) * 100.0 < north.overshoot_pct, "{combined}");
}

#[test]
fn an_axis_that_never_settles_makes_the_step_never_settle() {
    let to = Vector3::new(1.0, 0.0, 0.0);
    // Oscillates by 10 % about the target forever.
    let samples = samples_along(|t| Vector3::new(1.0 + 0.1 * (3.0 * t).sin(), 0.0, 0.0), 8.0);
    let r = step_response(&samples, &Vector3::zeros(), &to, 0.0);
    assert_eq!(r.axes.len(), 1);
    assert!(r.settling_time_s.is_infinite(), "{r:?}");
}

/// A run that keeps no time series flies the same flight: the same metrics and final state,
/// on a flight that stays finite and on one that stops early on a non-finite state.
#[test]
fn a_run_without_its_time_series_has_the_same_metrics() {
    let model = hexa();
    let w0 = trim_commands(&model);
    let both = |scenario: Scenario, controller: &dyn Fn() -> ScriptedCommands| {
        let recorded = simulate(&model, &scenario, &mut controller());
        let bare = simulate(
            &model,
            &Scenario {
                record_samples: false,
                ..scenario
            },
            &mut controller(),
        );
        assert!(bare.samples.is_empty());
        assert!(!recorded.samples.is_empty());
        // Compared as printed, so that a NaN state compares equal to itself.
        assert_eq!(
            format!("{:?}", bare.metrics),
            format!("{:?}", recorded.metrics)
        );
        assert_eq!(
            format!("{:?}", bare.final_state),
            format!("{:?}", recorded.final_state)
        );
        recorded
    };
    // A Monte Carlo run: model error, wind, a gust and sensor noise, held at the trim.
    let flown = both(Scenario::monte_carlo(3), &|| hold(&model));
    assert_eq!(flown.metrics.flown_s, 8.0);
    // NaN commands (clamping keeps NaN) drive the state non-finite: the run stops early
    // either way.
    let runaway: Vec<f64> = w0.iter().map(|_| f64::NAN).collect();
    let stopped = both(Scenario::standard("hover", 6).expect("hover"), &|| {
        ScriptedCommands {
            period: 0.001,
            script: vec![(0.0, runaway.clone())],
        }
    });
    assert!(stopped.metrics.flown_s > 0.0 && stopped.metrics.flown_s < 10.0);
}

/// Only seed 004's rate disturbance reads the state, and an RK4 step told what it already
/// knows of a state-free environment lands on the same state as one that evaluates it at
/// every stage.
#[test]
fn a_known_environment_gives_the_same_step() {
    use crate::model::{StageEnvironment, rk4_step_into};
    let helix = Scenario::standard("helix", 6).expect("helix");
    let circle = Scenario::standard("circle", 6).expect("circle");
    assert!(disturbance::DisturbanceState::reads_state(
        &helix.disturbances
    ));
    assert!(!disturbance::DisturbanceState::reads_state(
        &circle.disturbances
    ));
    let model = hexa();
    let mut start = model.hover_trim().expect("hover");
    start.velocity = Vector3::new(1.5, -0.5, 0.2);
    start.angular_velocity = Vector3::new(0.3, -0.2, 0.1);
    let command: Vec<f64> = trim_commands(&model).iter().map(|w| w * 1.1).collect();
    let health = vec![RotorHealth::Nominal; 6];
    let turbulence = disturbance::DisturbanceState::new(&circle.disturbances);
    let at = |t: f64, s: &State| turbulence.environment(&circle.disturbances, t, s);
    let step = |stages: StageEnvironment<'_>| {
        let mut state = start.clone();
        let mut workspace = Rk4Workspace::new(6);
        rk4_step_into(
            &model,
            &mut state,
            0.7,
            &command,
            &health,
            stages,
            1e-3,
            &mut workspace,
        );
        state
    };
    let evaluated = step(StageEnvironment::evaluated(&at));
    let known = step(StageEnvironment {
        at: &at,
        start: Some(at(0.7, &start)),
        state_free: true,
    });
    assert_eq!(evaluated, known);
    assert_ne!(evaluated, start);
}
