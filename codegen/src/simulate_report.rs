//! `rotorgen simulate`: one standard scenario flown by the airframe's synthesised cascade (the
//! runtime crate's code) on the full nonlinear model; metrics as text or JSON, the time series as
//! CSV.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;
use synth::model::Model;
use synth::sim::{Metrics, RunResult, STARTUP_S, Scenario, Trajectory, step_response};
use synth::verify::{fly, max_yaw_rate};

/// The `--json` document.
#[derive(Debug, Serialize)]
pub struct SimulateJson {
    /// Airframe name.
    pub airframe: String,
    /// Scenario name.
    pub scenario: String,
    /// Seed of the run's random draws.
    pub seed: u64,
    /// The truth model's aerodynamics: `spec`, `none` or `typical` (`--truth-aero`).
    pub truth_aero: &'static str,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Metrics are taken after this start-up, s.
    pub startup_s: f64,
    /// Summary metrics.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Largest body yaw rate, rad/s.
    pub max_yaw_rate_rad_s: f64,
    /// The scenario stops a rotor whose failure leaves the vehicle hovering without yaw control
    /// (check's verdict `hover_without_yaw`): yaw error and yaw rate are left out of the
    /// envelope, and the vehicle is expected to spin.
    pub yaw_given_up: bool,
    /// Step scenarios only: settling time to 2 % of its own step, worst axis, s (the text
    /// `"inf"` when it never settles).
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "infinity_as_text"
    )]
    pub settling_time_s: Option<f64>,
    /// Step scenarios only: overshoot, % of the step, worst axis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overshoot_pct: Option<f64>,
    /// Step scenarios only: settling and overshoot of every world axis the step moves.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_axes: Option<Vec<StepAxisJson>>,
    /// With `--estimated`: how the estimator did (the tracking figures above stay of the
    /// true position).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimation: Option<EstimationJson>,
}

/// The `"estimation"` object.
#[derive(Debug, Serialize)]
pub struct EstimationJson {
    /// The position source flown.
    pub position_source: &'static str,
    /// The figures.
    #[serde(flatten)]
    pub metrics: synth::verify::EstimationMetrics,
}

/// JSON has no infinity and `null` would read as a missing number: a step that never settles
/// says `"inf"`.
/// One world axis of a step response.
#[derive(Debug, Clone, Serialize)]
pub struct StepAxisJson {
    /// `north`, `east` or `down`.
    pub axis: &'static str,
    /// The step along this axis, m (NED).
    pub step_m: f64,
    /// Settling to 2 % of this axis's step, s (`"inf"` when it never settles).
    #[serde(serialize_with = "infinity_as_text")]
    pub settling_time_s: Option<f64>,
    /// Largest travel past the target along this axis, % of this axis's step.
    pub overshoot_pct: f64,
}

fn infinity_as_text<S: serde::Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match x {
        Some(v) if v.is_infinite() => s.serialize_str("inf"),
        Some(v) => s.serialize_f64(*v),
        None => s.serialize_none(),
    }
}

/// Why `simulate` could not run.
#[derive(Debug)]
pub enum SimulateError {
    /// The user asked for something that does not exist (exit 2).
    Usage(String),
    /// A bug or a numerical breakdown (exit 1).
    Internal(String),
}

/// The scenario named `name`, or a usage error listing the known ones.
pub fn scenario(name: &str, rotor_count: usize) -> Result<Scenario, SimulateError> {
    Scenario::standard(name, rotor_count).ok_or_else(|| {
        SimulateError::Usage(format!(
            "--scenario: unknown scenario {name:?}; expected one of {}",
            Scenario::standard_names(rotor_count).join(", ")
        ))
    })
}

/// Flies `scenario` with the controller designed for the spec.
pub fn run(
    spec: &synth::DesignedSpec,
    scenario: &Scenario,
    estimated: crate::cli::Estimated,
) -> Result<(SimulateJson, RunResult), SimulateError> {
    let (a, design) = (&spec.airframe, &spec.design);
    let model = Model::from_airframe(a);
    // check and simulate agree on what a failure leaves: a rotor whose loss gives up yaw
    // flies a yaw-free envelope.
    let mut scenario = scenario.clone();
    let yaw_given_up = match scenario
        .name
        .strip_prefix("rotor_failure_")
        .and_then(|i| i.parse::<usize>().ok())
    {
        Some(i) => {
            let analysis =
                synth::analyse(a).map_err(|e| SimulateError::Internal(format!("analysis: {e}")))?;
            analysis
                .failures
                .get(i.wrapping_sub(1))
                .is_some_and(|f| f.verdict == synth::analysis::Verdict::HoverWithoutYaw)
        }
        None => false,
    };
    scenario.envelope.yaw_free = yaw_given_up;
    let scenario = &scenario;
    let no_controller =
        || SimulateError::Internal("no runtime controller for this rotor count".into());
    let (result, estimation) = match estimated {
        None => (
            fly(&model, a, design, scenario).ok_or_else(no_controller)?,
            None,
        ),
        Some(source) => {
            let sensors = a.sensors.resolve(1.0 / design.period(), source);
            let config = synth::estimation::config_for(&sensors, a.body.gravity)
                .map_err(|e| SimulateError::Internal(format!("estimator gains: {e}")))?;
            let mut controller =
                synth::control::FlightController::new(a, design).ok_or_else(no_controller)?;
            let mut estimator = synth::verify::HostEstimator::new(config);
            let (run, metrics) = synth::verify::fly_on_sensors(
                &model,
                scenario,
                &sensors,
                &mut controller,
                &mut estimator,
            )
            .map_err(SimulateError::Internal)?;
            let position_source = sensors.position.map_or("none", |p| p.kind.as_str());
            (
                run,
                Some(EstimationJson {
                    position_source,
                    metrics,
                }),
            )
        }
    };
    let step = match &scenario.trajectory {
        Trajectory::Step { from, to, at } => Some(step_response(&result.samples, from, to, *at)),
        _ => None,
    };
    let doc = SimulateJson {
        airframe: a.name.clone(),
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        truth_aero: scenario.truth_aero.name(),
        duration_s: scenario.duration,
        startup_s: STARTUP_S,
        metrics: result.metrics.clone(),
        max_yaw_rate_rad_s: max_yaw_rate(&result),
        yaw_given_up,
        settling_time_s: step.as_ref().map(|s| s.settling_time_s),
        overshoot_pct: step.as_ref().map(|s| s.overshoot_pct),
        step_axes: step.as_ref().map(|s| {
            s.axes
                .iter()
                .map(|a| StepAxisJson {
                    axis: a.axis,
                    step_m: a.step_m,
                    settling_time_s: Some(a.settling_time_s),
                    overshoot_pct: a.overshoot_pct,
                })
                .collect()
        }),
        estimation,
    };
    Ok((doc, result))
}

/// The readable summary.
pub fn text(doc: &SimulateJson, path: &Path) -> String {
    let mut out = String::new();
    let w = &mut out;
    let m = &doc.metrics;
    let _ = writeln!(
        w,
        "rotorgen simulate: {} ({}), scenario {}, {} s, seed {}",
        doc.airframe,
        path.display(),
        doc.scenario,
        doc.duration_s,
        doc.seed
    );
    if let Some(e) = &doc.estimation {
        let x = &e.metrics;
        let _ = writeln!(
            w,
            "  on estimates ({}): attitude error rms {:.3} deg (max {:.3}), position rms {:.4} m, \
             velocity rms {:.4} m/s, gyro bias error {:.5} rad/s, {} samples rejected",
            e.position_source,
            x.attitude_error_rms_deg,
            x.attitude_error_max_deg,
            x.position_error_rms_m,
            x.velocity_error_rms_m_s,
            x.gyro_bias_error_rad_s,
            x.rejected_samples
        );
    }
    let _ = writeln!(
        w,
        "  position error after {} s: max {:.4} m, rms {:.4} m",
        doc.startup_s, m.max_position_error_m, m.rms_position_error_m
    );
    let _ = writeln!(
        w,
        "  attitude error max {:.2} deg, tilt max {:.2} deg, yaw rate max {:.3} rad/s",
        m.max_attitude_error_deg, m.max_tilt_deg, doc.max_yaw_rate_rad_s
    );
    let _ = writeln!(
        w,
        "  rotors at a speed limit {:.1} % of the time",
        m.saturated_fraction * 100.0
    );
    if m.flown_s < doc.duration_s - 1e-9 {
        let _ = writeln!(
            w,
            "  the flight stopped at {:.3} s of {} s: the state became non-finite (the errors above cover every tick flown)",
            m.flown_s, doc.duration_s
        );
    }
    if let (Some(t), Some(o)) = (doc.settling_time_s, doc.overshoot_pct) {
        let _ = writeln!(
            w,
            "  step (worst axis): settles to 2 % in {t:.3} s, overshoot {o:.2} %"
        );
        for a in doc.step_axes.iter().flatten() {
            let _ = writeln!(
                w,
                "    {:<5} {:+.2} m: settles in {:.3} s, overshoot {:.2} %",
                a.axis,
                a.step_m,
                a.settling_time_s.unwrap_or(f64::NAN),
                a.overshoot_pct
            );
        }
    }
    if doc.yaw_given_up {
        let _ = writeln!(
            w,
            "  yaw given up: this failure leaves the vehicle hovering without yaw control (check's verdict), so it spins; yaw error and yaw rate are outside the envelope"
        );
    }
    let _ = writeln!(
        w,
        "  envelope: {} (position error, tilt, attitude error and body rates{})",
        if m.envelope_ok { "ok" } else { "LEFT" },
        if doc.yaw_given_up {
            ", yaw excepted"
        } else {
            ""
        }
    );
    out
}

/// The time series as CSV, one row per controller tick.
pub fn csv(result: &RunResult) -> String {
    let n = result.samples.first().map_or(0, |s| s.rotor_speed.len());
    let mut out = String::from(
        "t,x,y,z,vx,vy,vz,roll,pitch,yaw,p,q,r,ref_x,ref_y,ref_z,ref_yaw,wind_x,wind_y,wind_z",
    );
    for i in 1..=n {
        let _ = write!(out, ",w{i}");
    }
    for i in 1..=n {
        let _ = write!(out, ",cmd{i}");
    }
    out.push('\n');
    for s in &result.samples {
        let mut row = vec![s.t];
        row.extend(s.position.iter());
        row.extend(s.velocity.iter());
        row.extend(s.euler.iter());
        row.extend(s.angular_velocity.iter());
        row.extend(s.reference.position.iter());
        row.push(s.reference.yaw);
        row.extend(s.wind.iter());
        row.extend(s.rotor_speed.iter());
        row.extend(s.command.iter());
        let cells: Vec<String> = row.iter().map(|x| format!("{x}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}
