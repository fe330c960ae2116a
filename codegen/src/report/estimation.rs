//! The report's estimation section: the standard scenarios flown on the generated estimator
//! fed by the simulated sensors of the spec's `[sensors]`, its errors over time beside the
//! true tracking error.

use rayon::prelude::*;
use synth::control::FlightController;
use synth::model::Model;
use synth::sim::{RunResult, Scenario};
use synth::verify::{EstimationMetrics, EstimationSample, HostEstimator};

use super::figures::{WIDE, figure, fmt, stride};
use super::plot::{self, LineChart, Series};
use super::{Section, Table};

/// The scenarios flown on estimates.
const SCENARIOS: [&str; 3] = ["hover", "step", "helix"];

type Flight = (RunResult, EstimationMetrics, Vec<EstimationSample>);

fn fly(spec: &synth::DesignedSpec, name: &str) -> Result<Option<Flight>, String> {
    let a = &spec.airframe;
    let Some(scenario) = Scenario::standard(name, a.rotor_count()) else {
        return Ok(None);
    };
    let covariance = synth::estimation::horizontal_covariance_after_fix(&spec.sensors)
        .map_err(|e| format!("estimator covariance: {e}"))?;
    let Some(mut controller) = FlightController::new(a, &spec.design) else {
        return Ok(None);
    };
    let mut estimator = HostEstimator::new(spec.estimator);
    Ok(Some(synth::verify::fly_with_traced(
        &Model::from_airframe(a),
        &scenario,
        &spec.sensors,
        covariance,
        &mut controller,
        &mut estimator,
    )))
}

fn series(label: &str, trace: &[EstimationSample], f: impl Fn(&EstimationSample) -> f64) -> Series {
    Series {
        label: label.into(),
        points: trace
            .iter()
            .step_by(stride(trace.len()))
            .map(|s| (s.t, f(s)))
            .collect(),
        dashed: false,
    }
}

fn chart(title: String, y_label: &str, series: Vec<Series>) -> LineChart {
    LineChart {
        title,
        x_label: "t, s".into(),
        y_label: y_label.into(),
        series,
        shaded: Vec::new(),
        log_x: false,
    }
}

/// The estimation section.
pub fn section(spec: &synth::DesignedSpec) -> Result<Section, String> {
    let flights: Vec<(&str, Option<Flight>)> = SCENARIOS
        .par_iter()
        .map(|name| fly(spec, name).map(|f| (*name, f)))
        .collect::<Result<_, _>>()?;
    let source = spec.sensors.position.map_or("none", |p| p.kind.as_str());
    let mut rows = Vec::new();
    let mut figures = Vec::new();
    for (name, flight) in &flights {
        let Some((run, m, trace)) = flight else {
            continue;
        };
        rows.push(vec![
            name.to_string(),
            fmt(m.attitude_error_rms_deg, 2),
            fmt(m.tilt_error_rms_deg, 2),
            fmt(m.position_error_rms_m, 3),
            fmt(m.velocity_error_rms_m_s, 3),
            fmt(m.nees_within_95_fraction, 3),
            fmt(m.gyro_bias_error_rad_s, 4),
            fmt(run.metrics.max_position_error_m, 3),
            if run.metrics.envelope_ok {
                "yes".into()
            } else {
                "NO".into()
            },
        ]);
        let attitude = vec![
            series("attitude error", trace, |s| s.attitude_error_deg),
            series("tilt error", trace, |s| s.tilt_error_deg),
        ];
        figures.push(figure(
            &format!("est-{name}-attitude"),
            format!(
                "{name} on estimates ({source}): the estimated attitude's error against the \
                 truth, and the part of it that tilts the thrust, degrees."
            ),
            plot::line_chart(
                &chart(format!("{name}: attitude estimate error"), "deg", attitude),
                WIDE.0,
                WIDE.1,
            ),
        )?);
        let mut position = vec![
            series("position estimate error, m", trace, |s| s.position_error_m),
            series("velocity estimate error, m/s", trace, |s| {
                s.velocity_error_m_s
            }),
        ];
        position.push(Series {
            label: "tracking error (true), m".into(),
            points: run
                .samples
                .iter()
                .step_by(stride(run.samples.len()))
                .map(|s| (s.t, (s.position - s.reference.position).norm()))
                .collect(),
            dashed: true,
        });
        figures.push(figure(
            &format!("est-{name}-position"),
            format!(
                "{name} on estimates ({source}): the position and velocity estimates' errors \
                 against the truth, and the true position's distance from the reference \
                 (dashed)."
            ),
            plot::line_chart(
                &chart(
                    format!("{name}: position estimate error"),
                    "m, m/s",
                    position,
                ),
                WIDE.0,
                WIDE.1,
            ),
        )?);
    }
    Ok(Section {
        title: "Flight on estimates".into(),
        text: format!(
            "The controller flying on the generated estimator, fed by the simulated sensors of \
             [sensors] (position source: {source}) after the estimator's {preroll} s pre-roll; \
             the errors are of the estimate against the simulator's truth, and the tracking \
             figures of the true position.",
            preroll = synth::verify::ESTIMATOR_PREROLL_S
        ),
        tables: vec![Table {
            caption: "Estimation and tracking (after the 2 s start-up)".into(),
            header: [
                "scenario",
                "attitude error RMS, deg",
                "tilt error RMS, deg",
                "position error RMS, m",
                "velocity error RMS, m/s",
                "NEES within 95 %",
                "gyro bias error, rad/s",
                "max tracking error, m",
                "in envelope",
            ]
            .iter()
            .map(|h| h.to_string())
            .collect(),
            rows,
        }],
        figures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_section_flies_every_scenario_on_estimates_and_plots_its_errors() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/quad_x.toml");
        let spec = synth::load_designed(&p).expect("example loads");
        let s = section(&spec).expect("section");
        let rows = &s.tables[0].rows;
        assert_eq!(rows.len(), SCENARIOS.len(), "{rows:?}");
        assert_eq!(s.figures.len(), 2 * SCENARIOS.len());
        assert!(s.figures.iter().all(|f| f.svg.contains("<svg")));
        // The hover row: the default sensors (GNSS) estimate attitude to within a degree,
        // and the vehicle stays in its envelope.
        let hover = &rows[0];
        assert_eq!(hover[0], "hover");
        let attitude: f64 = hover[1].parse().expect("a number");
        assert!(attitude > 0.0 && attitude < 1.0, "{hover:?}");
        assert_eq!(hover.last().map(String::as_str), Some("yes"), "{hover:?}");
    }
}
