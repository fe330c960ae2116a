//! The generated crate's `tests/closed_loop.rs`: the control-law issue's acceptance scenarios,
//! flown on the nonlinear model of the crate's own spec through the crate's public API only.
//! Thresholds live once, in `synth::verify`.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::Facts;

/// Monte Carlo runs per generated crate (seeds 0 to this); `rotorgen verify` and synth's tests
/// run the large campaigns. The acceptance search flies the same runs of an LQR design it
/// chooses (`synth::acceptance::crate_tests_fail`), so they are one number.
pub const MONTE_CARLO_RUNS: u64 = synth::acceptance::CRATE_MONTE_CARLO_RUNS;

/// `Tuning { .. }` with the exact values of `t`.
fn tuning_tokens(t: &synth::control::Tuning) -> TokenStream {
    let (r, a, v, p, i, c) = (
        t.rate_fraction,
        t.attitude_separation,
        t.velocity_separation,
        t.position_separation,
        t.integral_ratio,
        t.authority_capped,
    );
    let share = match t.lqr_tracking_share {
        Some(x) => quote! { Some(#x) },
        None => quote! { None },
    };
    quote! {
        synth::control::Tuning {
            rate_fraction: #r,
            attitude_separation: #a,
            velocity_separation: #v,
            position_separation: #p,
            integral_ratio: #i,
            authority_capped: #c,
            lqr_tracking_share: #share,
        }
    }
}

/// `Thresholds::DEFAULT`, or it with the relaxed fields of `t` set.
fn thresholds_tokens(t: &synth::verify::Thresholds) -> TokenStream {
    let defaults = synth::verify::Thresholds::DEFAULT.named();
    let relaxed: Vec<TokenStream> = t
        .named()
        .into_iter()
        .zip(defaults)
        .filter(|((_, v), (_, d))| v != d)
        .map(|((name, v), _)| {
            let field = format_ident!("{}", name);
            quote! { #field: #v, }
        })
        .collect();
    if relaxed.is_empty() {
        quote! { Thresholds::DEFAULT }
    } else {
        quote! { Thresholds { #(#relaxed)* ..Thresholds::DEFAULT } }
    }
}

/// The tokens of `tests/closed_loop.rs`.
pub fn closed_loop(f: &Facts) -> TokenStream {
    let krate = format_ident!("{}", f.name);
    let failures = f.controllable_failures.iter().map(|k| {
        let test = format_ident!("rotor_{}_failure_keeps_hovering_with_bounded_yaw_rate", k);
        quote! {
            #[test]
            fn #test() {
                run(Check::RotorFailure(#k));
            }
        }
    });
    let estimated_failures = f.controllable_failures.iter().map(|k| {
        let mocap = format_ident!(
            "rotor_{}_failure_on_motion_capture_estimates_flies_like_the_true_state",
            k
        );
        let gnss = format_ident!("rotor_{}_failure_on_gnss_estimates_is_survived", k);
        quote! {
            #[test]
            fn #mocap() {
                run_estimated(PositionSourceKind::Mocap, Check::RotorFailure(#k));
            }
            #[test]
            fn #gnss() {
                run_estimated(PositionSourceKind::Gnss, Check::RotorFailure(#k));
            }
        }
    });
    let runs = MONTE_CARLO_RUNS;
    let tuning = tuning_tokens(&f.design.tuning);
    let thresholds = thresholds_tokens(&f.thresholds);
    let failure_count = f.controllable_failures.len();
    quote! {
        //! Closed-loop acceptance of this crate's `Controller`, through its public API, on the
        //! nonlinear model of `spec.toml`. Thresholds: `synth::verify`.

        use rotorgen_runtime::control::cascade::{AttitudeSetpoint, VehicleState};
        use rotorgen_runtime::control::position::PositionSetpoint;
        use synth::spec::sensors::PositionSourceKind;
        use synth::verify::{
            ApiController, ApiEstimator, Check, Thresholds, check_estimated_with, check_with,
        };
        use #krate::{
            CONFIG, CONTROL_PERIOD_S, Controller, ESTIMATOR_CONFIG, Estimator, EstimatorFor,
            EstimatorStatus, GNSS_ESTIMATOR_CONFIG, GnssSuite, MOCAP_ESTIMATOR_CONFIG,
            MocapSuite, PositionFix, ROTOR_COUNT, Setpoint, State,
        };

        /// The crate's controller behind the simulator's step interface.
        struct Api(Controller);

        impl ApiController for Api {
            fn period(&self) -> f64 {
                f64::from(CONTROL_PERIOD_S)
            }
            fn set_failed_rotors(&mut self, mask: u32) {
                self.0.set_failed_rotors(mask);
            }
            fn step(&mut self, state: &VehicleState, setpoint: &PositionSetpoint) -> Vec<f64> {
                let state: State = *state;
                let setpoint = Setpoint {
                    position: setpoint.position,
                    velocity: setpoint.velocity,
                    acceleration: setpoint.acceleration,
                    yaw: setpoint.yaw,
                    yaw_rate: setpoint.yaw_rate,
                };
                let out = self.0.step(&state, &setpoint);
                out.rotor_speed.iter().map(|w| f64::from(*w)).collect()
            }
            fn step_attitude(&mut self, state: &VehicleState, setpoint: &AttitudeSetpoint) -> Option<Vec<f64>> {
                let out = self.0.step_attitude(state, &#krate::AttitudeSetpoint { ..*setpoint });
                Some(out.rotor_speed.iter().map(|w| f64::from(*w)).collect())
            }
        }

        /// The crate's estimator (for suite `S`) behind the simulator's sample interface.
        struct Est<S>(EstimatorFor<S>);

        impl<S: rotorgen_runtime::estimation::Sensors> ApiEstimator for Est<S> {
            fn update_imu(&mut self, gyro: &[f32; 3], accel: &[f32; 3], dt: f32) {
                self.0.update_imu(gyro, accel, dt);
            }
            fn update_mag(&mut self, field: &[f32; 3]) {
                self.0.update_mag(field);
            }
            fn update_position(&mut self, fix: &PositionFix) {
                self.0.update_position(fix);
            }
            fn update_baro(&mut self, height_m: f32) {
                self.0.update_baro(height_m);
            }
            fn state(&self) -> VehicleState {
                self.0.state()
            }
            fn gyro_bias(&self) -> [f32; 3] {
                self.0.gyro_bias()
            }
            fn status(&self) -> EstimatorStatus {
                self.0.status()
            }
        }

        /// The free choices the acceptance search chose for this crate's design.
        const TUNING: synth::control::Tuning = #tuning;

        /// The acceptance thresholds this crate was generated to meet.
        const THRESHOLDS: Thresholds = #thresholds;

        const SPEC_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/spec.toml");

        /// The spec designed at the crate's tuning, as `generate` designed it (without searching
        /// again: one test below checks that the search still chooses it).
        fn spec() -> synth::DesignedSpec {
            let loaded = synth::load(std::path::Path::new(SPEC_PATH)).expect("spec.toml loads");
            synth::design_tuned(loaded, &TUNING).expect("spec.toml designs at the crate's tuning")
        }

        fn check<C: ApiController>(
            a: &synth::spec::Airframe,
            c: Check,
            controller: &mut C,
        ) -> Result<synth::verify::Verdict, String> {
            check_with(a, c, controller, &THRESHOLDS)
        }

        #[test]
        fn the_acceptance_search_chooses_this_design_and_it_passes() {
            let spec = synth::load_accepted(std::path::Path::new(SPEC_PATH), &THRESHOLDS)
                .expect("spec.toml loads");
            let acceptance = spec.acceptance.as_ref().expect("the search ran");
            assert_eq!(
                acceptance.verdict,
                synth::acceptance::Verdict::Pass,
                "{:?}",
                acceptance.cause
            );
            assert_eq!(spec.design.tuning, TUNING);
        }

        fn run(c: Check) {
            let spec = spec();
            match check(&spec.airframe, c, &mut Api(Controller::new())) {
                Ok(v) => println!("{}", v.summary),
                Err(e) => panic!("{e}"),
            }
        }

        /// Flies `c` on the estimator of `source`'s suite; with motion capture, against the same
        /// check on the true state.
        fn run_estimated(source: PositionSourceKind, c: Check) {
            let spec = spec();
            let a = &spec.airframe;
            let sensors = a.sensors.resolve(1.0 / f64::from(CONTROL_PERIOD_S), Some(source));
            let verdict = match source {
                PositionSourceKind::Mocap => {
                    let truth = check(a, c, &mut Api(Controller::new()))
                        .unwrap_or_else(|e| panic!("on the true state: {e}"));
                    let mut estimator = Est(EstimatorFor::<MocapSuite>::new());
                    check_estimated_with(a, &sensors, c, &mut Api(Controller::new()), &mut estimator, Some(&truth.run), &THRESHOLDS)
                }
                _ => {
                    let mut estimator = Est(EstimatorFor::<GnssSuite>::new());
                    check_estimated_with(a, &sensors, c, &mut Api(Controller::new()), &mut estimator, None, &THRESHOLDS)
                }
            };
            match verdict {
                Ok(v) => println!("{} ({})", v.summary, source.as_str()),
                Err(e) => panic!("{}: {e}", source.as_str()),
            }
        }

        #[test]
        fn estimator_constants_are_exactly_the_host_design_of_the_spec() {
            let spec = spec();
            assert_eq!(ESTIMATOR_CONFIG, spec.estimator);
            let period = f64::from(CONTROL_PERIOD_S);
            for (source, config) in [
                (PositionSourceKind::Gnss, GNSS_ESTIMATOR_CONFIG),
                (PositionSourceKind::Mocap, MOCAP_ESTIMATOR_CONFIG),
            ] {
                let sensors = spec.airframe.sensors.resolve(1.0 / period, Some(source));
                let host = synth::estimation::config_for(&sensors, spec.airframe.body.gravity)
                    .expect("host estimator gains");
                assert_eq!(config, host, "{}", source.as_str());
            }
        }

        #[test]
        fn the_estimator_contract_is_there() {
            const ESTIMATOR: Estimator = Estimator::new();
            let mut e = ESTIMATOR;
            e.reset();
            let _: bool = e.update_imu(&[0.0; 3], &[0.0, 0.0, -9.8], #krate::IMU_PERIOD_S);
            let _: bool = e.update_mag(&[1.0, 0.0, 0.5]);
            let fix = PositionFix { position: [0.0; 3], velocity: Some([0.0; 3]), attitude: None, age_s: 0.1 };
            let _: #krate::FixOutcome = e.update_position(&fix);
            let _: bool = e.update_baro(0.0);
            let _: State = e.state();
            let s: EstimatorStatus = e.status();
            let _: (bool, bool, bool, bool, f32, u32) =
                (s.aligned, s.bias_converged, s.heading_aided, s.position_aided, s.dead_reckoning_s, s.flags());
        }

        #[test]
        fn hover_on_gnss_estimates_holds_within_a_metre_and_a_half() {
            run_estimated(PositionSourceKind::Gnss, Check::Hover);
        }

        #[test]
        fn hover_on_motion_capture_estimates_flies_like_the_true_state() {
            run_estimated(PositionSourceKind::Mocap, Check::Hover);
        }

        #[test]
        fn the_step_on_motion_capture_estimates_flies_like_the_true_state() {
            run_estimated(PositionSourceKind::Mocap, Check::Step);
        }

        #[test]
        fn seed_004_helix_on_motion_capture_estimates_flies_like_the_true_state() {
            run_estimated(PositionSourceKind::Mocap, Check::Helix);
        }

        #(#estimated_failures)*

        #[test]
        fn constants_are_exactly_the_host_design_of_the_spec() {
            let spec = spec();
            let host = synth::control::cascade_config::<ROTOR_COUNT>(&spec.airframe, &spec.design)
                .expect("host configuration");
            assert_eq!(CONFIG, host);
            assert_eq!(
                synth::verify::controllable_failures(&spec.airframe).len(),
                #failure_count,
                "the failure tests below are the analysis's controllable failures"
            );
        }

        /// Every item of the crate's public contract, with its type: this fails to compile if
        /// one goes missing or changes shape.
        #[test]
        fn the_public_contract_is_there() {
            let _: usize = #krate::ROTOR_COUNT;
            let _: f32 = #krate::CONTROL_PERIOD_S;
            let _: [[f32; ROTOR_COUNT]; 6] = #krate::EFFECTIVENESS;
            let _: [f32; ROTOR_COUNT] = #krate::U_MIN;
            let _: [f32; ROTOR_COUNT] = #krate::U_MAX;
            let _: [f32; 6] = #krate::ALLOCATION_OUTPUT_WEIGHTS;
            let _: [f32; ROTOR_COUNT] = #krate::ALLOCATION_INPUT_WEIGHTS;
            let _: [f32; ROTOR_COUNT] = #krate::U_PREFERRED;
            const CONTROLLER: Controller = Controller::new();
            let mut c = CONTROLLER;
            c.reset();
            c.set_failed_rotors(0);
            let state = State {
                position: [0.0; 3],
                velocity: [0.0; 3],
                attitude: [1.0, 0.0, 0.0, 0.0],
                angular_velocity: [0.0; 3],
            };
            let setpoint = Setpoint {
                position: [0.0; 3],
                velocity: [0.0; 3],
                acceleration: [0.0; 3],
                yaw: 0.0,
                yaw_rate: 0.0,
            };
            let out: #krate::Output = c.step(&state, &setpoint);
            let _: [f32; ROTOR_COUNT] = out.rotor_speed;
            let _: [f32; ROTOR_COUNT] = out.throttle;
            let _: bool = out.status.saturated;
            let _: [f32; 6] = out.status.unallocated;
            let _: bool = out.status.input_fault;
            let a: #krate::Allocation = #krate::allocate(&[0.0; 6], 0);
            let _: ([f32; ROTOR_COUNT], [f32; ROTOR_COUNT], [f32; 6], u32) =
                (a.u, a.rotor_speed, a.achieved, a.iterations);
            let _ = a.status;
        }

        /// Seed 001's experiment through `Controller::step_attitude`: a 10 deg roll step from
        /// level hover, with sensor errors, is reached and held without steady error while
        /// pitch and yaw stay level (the paper's rise time, 0.5 s on its quadrotor, is not
        /// asserted for every airframe; docs/control.md compares the laws on it).
        #[test]
        fn an_attitude_command_is_reached_and_held_without_steady_error() {
            let spec = spec();
            let s = synth::experiments::attitude_step_api(&spec.airframe, &mut Api(Controller::new()), 0, 10.0, true)
                .expect("the controller takes attitude commands");
            println!("{s:?}");
            assert!(
                s.rise_time_s < 1.0 && s.steady_state_error_deg < 1.0 && s.cross_coupling_deg < 2.0,
                "{s:?}"
            );
        }

        #[test]
        fn the_one_metre_step_settles_and_overshoots_within_the_acceptance_limits() {
            run(Check::Step);
        }

        #[test]
        fn seed_004_helix_with_its_disturbance_tracks_within_the_acceptance_limit() {
            run(Check::Helix);
        }

        #[test]
        fn seed_003_octagonal_helix_in_wind_tracks_within_the_acceptance_limit() {
            run(Check::OctagonalHelix);
        }

        #[test]
        fn hover_in_turbulence_with_sensor_errors_stays_within_bounds() {
            run(Check::Turbulence);
        }

        #[test]
        fn seed_004_helix_in_unmodelled_aerodynamics_tracks_within_the_acceptance_limit() {
            run(Check::AeroHelix);
        }

        #[test]
        fn the_circle_in_wind_and_unmodelled_aerodynamics_tracks_within_the_acceptance_limit() {
            run(Check::AeroCircle);
        }

        #[test]
        fn seed_003_octagonal_helix_in_unmodelled_aerodynamics_tracks_within_the_acceptance_limit() {
            run(Check::AeroOctagonalHelix);
        }

        #(#failures)*

        #[test]
        fn monte_carlo_runs_stay_in_the_envelope() {
            let spec = spec();
            let failed: Vec<String> = (0..#runs)
                .filter_map(|seed| check(&spec.airframe, Check::MonteCarlo(seed), &mut Api(Controller::new())).err())
                .collect();
            assert!(failed.is_empty(), "{}", failed.join("\n"));
        }
    }
}
