//! Seed 001's own experiment, the attitude step (the paper: rise time 0.5 s, steady-state error
//! below 1 deg, measured on its quadrotor at 50 ms samples), flown through the runtime's
//! attitude command on the nonlinear model with the Monte Carlo's sensor errors, by the seed's
//! law (`quad_x_euler_pid`) and by every other law on the same airframe. The figures are
//! docs/control.md's comparison table (`-- --nocapture` prints them).

use std::path::PathBuf;

use synth::experiments::{AttitudeStep, attitude_step};

fn load(name: &str) -> (synth::spec::Airframe, synth::control::Design) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../specs/{name}.toml"));
    let loaded = synth::load(&path).expect("spec");
    let (design, _) =
        synth::acceptance::design_accepted(&loaded.airframe, &synth::verify::Thresholds::DEFAULT)
            .expect("accepted design");
    (loaded.airframe, design)
}

/// Roll and pitch by 10 deg, yaw by 30 deg.
const STEPS: [(usize, f64); 3] = [(0, 10.0), (1, 10.0), (2, 30.0)];

fn fly(name: &str) -> Vec<AttitudeStep> {
    let (airframe, design) = load(name);
    STEPS
        .iter()
        .map(|&(axis, deg)| {
            let s = attitude_step(&airframe, &design, axis, deg, true).expect("flies");
            println!(
                "{name} axis {axis} step {deg} deg: rise {:.3} s, overshoot {:.1} %, steady-state {:.3} deg, cross-coupling {:.2} deg",
                s.rise_time_s, s.overshoot_pct, s.steady_state_error_deg, s.cross_coupling_deg
            );
            s
        })
        .collect()
}

/// The paper's figures, which every law on quad_x (and LQR on hexa_x) meets: rise within 0.5 s,
/// steady-state error below 1 deg; and the other angles held within 1 deg. Measured on
/// 2026-12-22 (rise roll/pitch, yaw; overshoot roll/pitch): cascade 0.066 s, 0.275 s, 12.2 %;
/// euler_pid 0.226 s, 0.191 s, 22.3 %; fuzzy 0.403 s, 0.488 s, 0.0 %; backstepping 0.426 s,
/// 0.294 s, 0.0 %; hexa_x_lqr 0.078 s, 0.326 s, 13.1 %; every steady-state error under 0.03
/// deg.
fn meets_the_papers_figures(name: &str) {
    for s in fly(name) {
        assert!(
            s.rise_time_s <= 0.5 && s.steady_state_error_deg < 1.0 && s.cross_coupling_deg < 1.0,
            "{name}: {s:?}"
        );
        // Each law's own shape: the cascade's and LQR's fast steps overshoot by a tenth, seed
        // 001's PID by a fifth, the others barely.
        assert!(s.overshoot_pct < 30.0, "{name}: {s:?}");
    }
}

#[test]
fn seed_001s_attitude_step_by_its_own_law() {
    meets_the_papers_figures("quad_x_euler_pid");
}

#[test]
fn seed_001s_attitude_step_by_the_cascade() {
    meets_the_papers_figures("quad_x");
}

#[test]
fn seed_001s_attitude_step_by_seed_003s_and_seed_004s_laws() {
    meets_the_papers_figures("quad_x_fuzzy");
    meets_the_papers_figures("quad_x_backstepping");
}

#[test]
fn seed_001s_attitude_step_by_lqr_on_the_cascades_attitude_loops() {
    meets_the_papers_figures("hexa_x_lqr");
}

/// Holds a 2 deg roll by attitude command for 1.5 s, then position setpoints at the start point.
struct Switching {
    controller: synth::control::FlightController,
    hover_n: f32,
}

impl synth::sim::Controller for Switching {
    fn period(&self) -> f64 {
        self.controller.period()
    }

    fn step(
        &mut self,
        t: f64,
        m: &synth::sim::Measurement,
        r: &synth::sim::ReferencePoint,
    ) -> Vec<f64> {
        let (state, setpoint) = synth::control::runtime::runtime_inputs(m, r);
        if t < SWITCH_S {
            let hold = rotorgen_runtime::control::cascade::AttitudeSetpoint {
                angles: [2f32.to_radians(), 0.0, 0.0],
                thrust: self.hover_n / 2f32.to_radians().cos(),
            };
            self.controller.step_attitude(&state, &hold).rotor_speed
        } else {
            self.controller.step_state(&state, &setpoint).rotor_speed
        }
    }
}

const SWITCH_S: f64 = 1.5;

/// Every law takes the position loop back after flying attitude commands (stabilised flight
/// to position hold): the drift the roll caused is flown back, within 5 cm 8.5 s after the
/// switch, within the design's tilt limit. The LQR's lag model starts again from trim on the
/// switch.
#[test]
fn every_law_returns_from_attitude_commands_to_position_hold() {
    for name in [
        "quad_x",
        "quad_x_euler_pid",
        "quad_x_fuzzy",
        "quad_x_backstepping",
        "hexa_x_lqr",
    ] {
        let (airframe, design) = load(name);
        let mut c = Switching {
            controller: synth::control::FlightController::new(&airframe, &design).expect("flies"),
            hover_n: (airframe.body.mass * airframe.body.gravity) as f32,
        };
        let mut s = synth::sim::Scenario::new(
            "attitude_then_position",
            10.0,
            synth::sim::Trajectory::Hover {
                position: nalgebra::Vector3::new(0.0, 0.0, -1.0),
                yaw: 0.0,
            },
        );
        s.envelope.max_position_error_m = f64::INFINITY;
        let run = synth::sim::simulate(&synth::model::Model::from_airframe(&airframe), &s, &mut c);
        let drift = run
            .samples
            .iter()
            .find(|x| x.t >= SWITCH_S)
            .map(|x| (x.position - x.reference.position).norm())
            .unwrap_or(f64::NAN);
        let last = run.samples.last().expect("samples");
        let error = (last.position - last.reference.position).norm();
        println!(
            "{name}: drift at the switch {drift:.3} m, error at 10 s {error:.4} m, max tilt {:.1} deg",
            run.metrics.max_tilt_deg
        );
        assert!(
            drift > 0.05,
            "{name}: the roll did not move the vehicle ({drift} m)"
        );
        let tilt_limit = design.limits.max_tilt_rad.to_degrees() + 1.0;
        assert!(
            error < 0.05 && run.metrics.max_tilt_deg < tilt_limit,
            "{name}: {error} m, {:?}",
            run.metrics
        );
    }
}
