//! The report's sections, from a loaded spec: the data of each figure is computed here (and
//! unit-tested); `plot` draws it.

use nalgebra::Vector3;
use rayon::prelude::*;
use synth::LoadedSpec;
use synth::control::FlightController;
use synth::control::chain::Break;
use synth::model::Model;
use synth::sim::{RunResult, Scenario};

use super::plot::{self, LineChart, Marker, Outline, PlaneChart, Series};
use super::{Figure, Section, Table};

pub(super) const WIDE: (u32, u32) = (640, 360);
const SQUARE: u32 = 420;

pub(super) fn figure(
    id: &str,
    caption: String,
    svg: Result<String, String>,
) -> Result<Figure, String> {
    Ok(Figure {
        id: id.to_string(),
        caption,
        svg: svg?,
    })
}

/// The airframe seen from above (body y to the right, x up) and from the side (x to the
/// right, up = -z): rotor markers labelled with number and spin, thrust axes, the CoG.
pub fn airframe_views(spec: &LoadedSpec) -> (PlaneChart, PlaneChart) {
    let rotors = &spec.airframe.rotors;
    let span = rotors
        .iter()
        .map(|r| r.position.norm())
        .fold(0.05, f64::max);
    let len = 0.3 * span;
    let marker = |i: usize, at: (f64, f64), towards: Option<(f64, f64)>, ccw: bool| Marker {
        at,
        radius: 6,
        label: format!("{} {}", i + 1, if ccw { "ccw" } else { "cw" }),
        colour: if ccw { 0 } else { 1 },
        towards,
    };
    let cog = |at| Marker {
        at,
        radius: 4,
        label: "CoG".into(),
        colour: 2,
        towards: None,
    };
    let ccw = |r: &synth::spec::Rotor| r.spin.sign() > 0.0;
    let mut top = vec![cog((0.0, 0.0))];
    let mut side = vec![cog((0.0, 0.0))];
    for (i, r) in rotors.iter().enumerate() {
        let (p, a) = (r.position, r.axis);
        let horizontal = (a.x * a.x + a.y * a.y).sqrt();
        let top_axis = (horizontal > 1e-6).then(|| (p.y + len * a.y, p.x + len * a.x));
        top.push(marker(i, (p.y, p.x), top_axis, ccw(r)));
        side.push(marker(
            i,
            (p.x, -p.z),
            Some((p.x + len * a.x, -p.z - len * a.z)),
            ccw(r),
        ));
    }
    (
        PlaneChart {
            title: "From above (body y right, x forward)".into(),
            x_label: "y, m".into(),
            y_label: "x, m".into(),
            outlines: Vec::new(),
            markers: top,
        },
        PlaneChart {
            title: "From the side (thrust axes drawn)".into(),
            x_label: "x, m".into(),
            y_label: "up (-z), m".into(),
            outlines: Vec::new(),
            markers: side,
        },
    )
}

/// Bode data of the loop opened at the actuator with loops up to `level` closed:
/// `(frequency Hz, magnitude dB, phase deg)` over the sweep the margins are found on
/// (`synth::control::lti`), `points` intervals up to Nyquist.
pub fn bode(
    chain: &synth::control::chain::Chain,
    level: synth::control::chain::Level,
    period: f64,
    points: usize,
) -> Vec<(f64, f64, f64)> {
    chain
        .system(level, Some(Break::Actuator))
        .bode(period, points)
}

/// Intervals of `run` during which some working rotor's command sat at a speed limit.
pub fn saturated_spans(run: &RunResult, omega_min: &[f64], omega_max: &[f64]) -> Vec<(f64, f64)> {
    let mut spans: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<f64> = None;
    for s in &run.samples {
        let at_limit = s
            .command
            .iter()
            .zip(omega_min.iter().zip(omega_max))
            .any(|(c, (lo, hi))| *c > 1.0 && (*c >= hi * 0.999 || *c <= lo * 1.001));
        match (at_limit, open) {
            (true, None) => open = Some(s.t),
            (false, Some(a)) => {
                spans.push((a, s.t));
                open = None;
            }
            _ => {}
        }
    }
    if let (Some(a), Some(last)) = (open, run.samples.last()) {
        spans.push((a, last.t));
    }
    spans
}

/// At most this many points per plotted time series (every k-th sample): the figures stay
/// small and the page light, at a resolution far below what the eye can tell apart.
pub const MAX_POINTS: usize = 1000;

pub(super) fn stride(samples: usize) -> usize {
    samples.div_ceil(MAX_POINTS).max(1)
}

fn axis_series(
    label: &str,
    run: &RunResult,
    f: impl Fn(&synth::sim::Sample) -> Vector3<f64>,
    dashed: bool,
) -> Vec<Series> {
    ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(k, a)| Series {
            label: format!("{label} {a}"),
            points: run
                .samples
                .iter()
                .step_by(stride(run.samples.len()))
                .map(|s| (s.t, f(s)[k]))
                .collect(),
            dashed,
        })
        .collect()
}

/// Position against its reference (dashed), shaded where a rotor command is at a limit.
pub fn position_chart(
    name: &str,
    run: &RunResult,
    omega_min: &[f64],
    omega_max: &[f64],
) -> LineChart {
    let mut series = axis_series("position", run, |s| s.position, false);
    series.extend(axis_series(
        "reference",
        run,
        |s| s.reference.position,
        true,
    ));
    LineChart {
        title: format!("{name}: position"),
        x_label: "t, s".into(),
        y_label: "m".into(),
        series,
        shaded: saturated_spans(run, omega_min, omega_max),
        log_x: false,
    }
}

pub(super) fn fmt(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "none".into()
    }
}

/// Every section of the report. `runs` Monte Carlo runs (0 for none).
/// `truth` sets the truth model's aerodynamics of every flight (`None`: the spec's).
pub fn sections(
    spec: &synth::DesignedSpec,
    runs: u64,
    truth: Option<synth::model::TruthAero>,
) -> Result<Vec<Section>, String> {
    let a = &spec.airframe;
    let analysis = synth::analyse(a).map_err(|e| format!("analysis failed: {e}"))?;
    let b = synth::effectiveness(&a.rotors);
    let mut sections = vec![
        airframe_section(spec, &analysis, &b)?,
        authority_section(a, &analysis, &b)?,
        controller_section(&spec.design)?,
        simulations_section(a, &analysis, &spec.design, truth)?,
        super::estimation::section(spec)?,
        super::seeds::section(spec)?,
    ];
    if runs > 0 {
        sections.push(monte_carlo_section(a, &spec.design, runs, truth)?);
    }
    Ok(sections)
}

/// The airframe: its geometry, effectiveness matrix and hover trim.
fn airframe_section(
    spec: &synth::DesignedSpec,
    analysis: &synth::Analysis,
    b: &nalgebra::DMatrix<f64>,
) -> Result<Section, String> {
    let a = &spec.airframe;
    let n = a.rotor_count();
    let (top, side) = airframe_views(spec);
    let axes = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"];
    Ok(Section {
        title: "Airframe".into(),
        text: format!(
            "{n} rotors, {} kg, thrust-to-weight {:.2}. The effectiveness matrix gives the wrench \
             (N, N m, body FRD) per unit w^2 of each rotor.",
            a.body.mass, analysis.hover.thrust_to_weight
        ),
        tables: vec![
            Table {
                caption: "Effectiveness matrix B (per rad^2/s^2)".into(),
                header: std::iter::once("row".to_string())
                    .chain((1..=n).map(|i| format!("rotor {i}")))
                    .collect(),
                rows: (0..6)
                    .map(|k| {
                        std::iter::once(axes[k].to_string())
                            .chain((0..n).map(|i| format!("{:.4e}", b[(k, i)])))
                            .collect()
                    })
                    .collect(),
            },
            Table {
                caption: "Hover".into(),
                header: vec![
                    "rotor".into(),
                    "speed, rad/s".into(),
                    "throttle".into(),
                    "fraction of max thrust".into(),
                ],
                rows: (0..n)
                    .map(|i| {
                        let w = analysis.hover.omega.get(i).copied().unwrap_or(f64::NAN);
                        let r = &a.rotors[i];
                        vec![
                            (i + 1).to_string(),
                            fmt(w, 1),
                            fmt(r.esc.clamped_throttle(w), 3),
                            fmt(
                                analysis
                                    .hover
                                    .thrust_fraction
                                    .get(i)
                                    .copied()
                                    .unwrap_or(f64::NAN),
                                3,
                            ),
                        ]
                    })
                    .collect(),
            },
        ],
        figures: vec![
            figure(
                "airframe-top",
                "The airframe from above.".into(),
                plot::plane_chart(&top, SQUARE),
            )?,
            figure(
                "airframe-side",
                "The airframe from the side.".into(),
                plot::plane_chart(&side, SQUARE),
            )?,
        ],
    })
}

/// Authority and failures: the attainable roll and pitch torques and the failure table.
fn authority_section(
    a: &synth::Airframe,
    analysis: &synth::Analysis,
    b: &nalgebra::DMatrix<f64>,
) -> Result<Section, String> {
    let mut outlines = Vec::new();
    let nominal = synth::analysis::attainable_roll_pitch(a, b, &[], 72)
        .map_err(|e| format!("attainable set: {e}"))?;
    outlines.push(Outline {
        label: "all rotors".into(),
        points: nominal.iter().map(|p| (p[0], p[1])).collect(),
    });
    for f in &analysis.failures {
        let pts = synth::analysis::attainable_roll_pitch(a, b, &[f.rotor - 1], 72)
            .map_err(|e| format!("attainable set: {e}"))?;
        if !pts.is_empty() {
            outlines.push(Outline {
                label: format!("rotor {} stopped", f.rotor),
                points: pts.iter().map(|p| (p[0], p[1])).collect(),
            });
        }
    }
    let mut yaw = Vec::new();
    let cases: Vec<(String, Option<synth::analysis::Authority>)> =
        std::iter::once(("all rotors".to_string(), analysis.authority))
            .chain(
                analysis
                    .failures
                    .iter()
                    .map(|f| (format!("rotor {} stopped", f.rotor), f.authority)),
            )
            .collect();
    for (k, (label, auth)) in cases.iter().enumerate() {
        if let Some(au) = auth {
            yaw.push(Series {
                label: label.clone(),
                points: vec![(au.mz[0], k as f64), (au.mz[1], k as f64)],
                dashed: false,
            });
        }
    }
    let yaw_chart = LineChart {
        title: "Yaw moment range at hover, per case".into(),
        x_label: "Mz, N m".into(),
        y_label: "case (0 = all rotors)".into(),
        series: yaw,
        shaded: Vec::new(),
        log_x: false,
    };
    Ok(Section {
        title: "Torque authority and rotor failures".into(),
        text: "Attainable moments holding hover thrust with zero yaw moment (roll/pitch plane), \
               and the yaw range with zero roll and pitch moment, with all rotors and with each \
               single rotor stopped. A failure is controllable when hover stays feasible with \
               some authority on every axis."
            .into(),
        tables: vec![Table {
            caption: "Per case: moment ranges at hover (N m) and verdict".into(),
            header: vec![
                "case".into(),
                "Mx".into(),
                "My".into(),
                "Mz".into(),
                "verdict".into(),
            ],
            rows: cases
                .iter()
                .enumerate()
                .map(|(k, (label, auth))| {
                    let r = |x: Option<[f64; 2]>| {
                        x.map_or("infeasible".into(), |[lo, hi]| {
                            format!("{lo:.3} to {hi:.3}")
                        })
                    };
                    let verdict = if k == 0 {
                        "nominal".to_string()
                    } else if analysis.failures[k - 1].controllable {
                        "controllable".into()
                    } else {
                        "not controllable".into()
                    };
                    vec![
                        label.clone(),
                        r(auth.map(|x| x.mx)),
                        r(auth.map(|x| x.my)),
                        r(auth.map(|x| x.mz)),
                        verdict,
                    ]
                })
                .collect(),
        }],
        figures: vec![
            figure(
                "attainable-roll-pitch",
                "Attainable roll/pitch moments at hover thrust (outlines), per case.".into(),
                plot::plane_chart(
                    &PlaneChart {
                        title: "Roll/pitch moments at hover".into(),
                        x_label: "Mx, N m".into(),
                        y_label: "My, N m".into(),
                        outlines,
                        markers: Vec::new(),
                    },
                    SQUARE + 80,
                ),
            )?,
            figure(
                "attainable-yaw",
                "Yaw moment range at hover, per case.".into(),
                plot::line_chart(&yaw_chart, WIDE.0, WIDE.1),
            )?,
        ],
    })
}

/// The controller: loops, margins, Bode plots, gains and closed-loop poles.
fn controller_section(d: &synth::control::Design) -> Result<Section, String> {
    let mut loop_rows = Vec::new();
    let mut bode_figures = Vec::new();
    for c in &d.chains {
        for l in &c.loops {
            loop_rows.push(vec![
                c.name.to_string(),
                l.level.name().to_string(),
                l.bandwidth_hz.map_or("none".into(), |x| fmt(x, 2)),
                fmt(l.margins.phase_margin_deg, 1),
                fmt(l.margins.gain_margin_db, 1),
            ]);
        }
        let mut magnitude = Vec::new();
        let mut phase = Vec::new();
        for l in &c.loops {
            let data = bode(&c.chain, l.level, d.period(), 200);
            magnitude.push(Series {
                label: l.level.name().into(),
                points: data.iter().map(|p| (p.0, p.1)).collect(),
                dashed: false,
            });
            phase.push(Series {
                label: l.level.name().into(),
                points: data.iter().map(|p| (p.0, p.2)).collect(),
                dashed: false,
            });
        }
        let id = c.name.replace(' ', "-");
        bode_figures.push(figure(
            &format!("bode-{id}-magnitude"),
            format!("{}: loop gain opened at the actuator, magnitude.", c.name),
            plot::line_chart(
                &LineChart {
                    title: format!("{} loop gain", c.name),
                    x_label: "Hz".into(),
                    y_label: "dB".into(),
                    series: magnitude,
                    shaded: Vec::new(),
                    log_x: true,
                },
                WIDE.0,
                WIDE.1,
            ),
        )?);
        bode_figures.push(figure(
            &format!("bode-{id}-phase"),
            format!("{}: loop gain opened at the actuator, phase.", c.name),
            plot::line_chart(
                &LineChart {
                    title: format!("{} loop phase", c.name),
                    x_label: "Hz".into(),
                    y_label: "deg".into(),
                    series: phase,
                    shaded: Vec::new(),
                    log_x: true,
                },
                WIDE.0,
                WIDE.1,
            ),
        )?);
    }
    let gain_rows = gain_rows(d);
    let pole_outlines = vec![Outline {
        label: "unit circle".into(),
        points: (0..120)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 120.0;
                (t.cos(), t.sin())
            })
            .collect(),
    }];
    let pole_markers: Vec<Marker> = d
        .chains
        .iter()
        .enumerate()
        .flat_map(|(i, c)| {
            c.poles.iter().map(move |p| Marker {
                at: (p[0], p[1]),
                radius: 3,
                label: String::new(),
                colour: i + 1,
                towards: None,
            })
        })
        .collect();
    bode_figures.push(figure(
        "closed-loop-poles",
        format!(
            "Closed-loop poles of every axis in the z-plane (colours: {}), inside the unit circle.",
            d.chains
                .iter()
                .map(|c| c.name)
                .collect::<Vec<_>>()
                .join(", ")
        ),
        plot::plane_chart(
            &PlaneChart {
                title: "Closed-loop poles (z-plane)".into(),
                x_label: "Re z".into(),
                y_label: "Im z".into(),
                outlines: pole_outlines,
                markers: pole_markers,
            },
            SQUARE,
        ),
    )?);
    let pole_rows = d
        .chains
        .iter()
        .map(|c| {
            vec![
                c.name.to_string(),
                fmt(c.spectral_radius, 4),
                c.poles.len().to_string(),
            ]
        })
        .collect();
    let law = d.synthesis.name();
    let law_note = if d.synthesis == synth::spec::Synthesis::Cascade {
        String::new()
    } else {
        format!(
            " It replaces the loops below, which serve its derivation and the non-finite-input \
             fallback; its own gains are in the table \"The {law} law\"."
        )
    };
    let mut tables = Vec::new();
    if let Some(rows) = law_rows(d) {
        tables.push(Table {
            caption: format!("The {law} law (the design's values, runtime units)"),
            header: vec!["parameter".into(), "value".into()],
            rows,
        });
    }
    Ok(Section {
        title: "Controller: gains, margins, poles".into(),
        text: format!(
            "Control law: the `{law}` synthesis.{law_note} Base rate {:.0} Hz; attitude loop \
             every {} calls, position loop every {}. Margins are opened at the actuator on the \
             discrete model (motor lag, zero-order hold, one period of delay).",
            1.0 / d.period(),
            d.attitude_divider,
            d.position_divider
        ),
        tables: tables
            .into_iter()
            .chain([
                Table {
                    caption: "Loops".into(),
                    header: vec![
                        "axis".into(),
                        "loop".into(),
                        "crossover, Hz".into(),
                        "phase margin, deg".into(),
                        "gain margin, dB".into(),
                    ],
                    rows: loop_rows,
                },
                Table {
                    caption: "Gains (runtime units: rate N m per rad/s, per rad, per rad/s^2; \
                          attitude, velocity and position P 1/s; velocity I 1/s^2)"
                        .into(),
                    header: vec![
                        "axis".into(),
                        "rate P".into(),
                        "rate I".into(),
                        "rate D".into(),
                        "attitude P".into(),
                        "velocity P".into(),
                        "velocity I".into(),
                        "position P".into(),
                    ],
                    rows: gain_rows,
                },
                Table {
                    caption: "Closed-loop poles".into(),
                    header: vec!["axis".into(), "largest |z|".into(), "poles".into()],
                    rows: pole_rows,
                },
            ])
            .collect(),
        figures: bode_figures,
    })
}

/// The gains of a law other than the cascade, one row per number of its design (`position[0].kp`,
/// ...); `None` for the cascade, whose gains are the loops' table.
fn law_rows(d: &synth::control::Design) -> Option<Vec<Vec<String>>> {
    use synth::spec::Synthesis;
    let value = match d.synthesis {
        Synthesis::Cascade => return None,
        Synthesis::Lqr => serde_json::to_value(&d.lqr),
        Synthesis::Backstepping => serde_json::to_value(&d.backstepping),
        Synthesis::Fuzzy => serde_json::to_value(&d.fuzzy),
        Synthesis::EulerPid => serde_json::to_value(&d.euler_pid),
    }
    .ok()?;
    let mut rows = Vec::new();
    flatten(&value, String::new(), &mut rows);
    Some(rows)
}

fn flatten(value: &serde_json::Value, path: String, rows: &mut Vec<Vec<String>>) {
    match value {
        serde_json::Value::Object(fields) => {
            for (k, v) in fields {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                flatten(v, p, rows);
            }
        }
        serde_json::Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                flatten(v, format!("{path}[{i}]"), rows);
            }
        }
        serde_json::Value::Number(n) => rows.push(vec![
            path,
            n.as_f64()
                .map_or_else(|| n.to_string(), |x| format!("{x:.6e}")),
        ]),
        other => rows.push(vec![path, other.to_string()]),
    }
}

/// The standard closed-loop simulations.
fn simulations_section(
    a: &synth::Airframe,
    analysis: &synth::Analysis,
    d: &synth::control::Design,
    truth: Option<synth::model::TruthAero>,
) -> Result<Section, String> {
    let n = a.rotor_count();
    let model = Model::from_airframe(a);
    let omega_min: Vec<f64> = a.rotors.iter().map(|r| r.omega_min).collect();
    let omega_max: Vec<f64> = a.rotors.iter().map(|r| r.omega_max).collect();
    let mut names: Vec<String> = [
        "hover",
        "step",
        "helix",
        "rectangle",
        "octagonal_helix",
        "turbulence",
        "circle",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    names.extend(
        analysis
            .failures
            .iter()
            .filter(|f| f.controllable)
            .map(|f| format!("rotor_failure_{}", f.rotor)),
    );
    let runs_flown: Vec<(String, Option<RunResult>)> = names
        .par_iter()
        .map(|name| {
            let run = Scenario::standard(name, n).and_then(|s| {
                let s = s.with_truth_aero(truth);
                let mut c = FlightController::new(a, d)?;
                Some(synth::verify::fly_api(&model, &s, &mut c))
            });
            (name.clone(), run)
        })
        .collect();
    let mut sim_figures = Vec::new();
    let mut sim_rows = Vec::new();
    for (name, run) in &runs_flown {
        let Some(run) = run else { continue };
        let m = &run.metrics;
        sim_rows.push(vec![
            name.clone(),
            fmt(m.max_position_error_m, 4),
            fmt(m.rms_position_error_m, 4),
            fmt(m.max_tilt_deg, 1),
            fmt(m.saturated_fraction * 100.0, 1),
            if m.envelope_ok {
                "yes".into()
            } else {
                "NO".into()
            },
        ]);
        let id = name.replace('_', "-");
        let spans = saturated_spans(run, &omega_min, &omega_max);
        sim_figures.push(figure(
            &format!("sim-{id}-position"),
            format!("{name}: position against its reference (dashed), world NED."),
            plot::line_chart(
                &position_chart(name, run, &omega_min, &omega_max),
                WIDE.0,
                WIDE.1,
            ),
        )?);
        let mut speeds: Vec<Series> = (0..n)
            .map(|i| Series {
                label: format!("rotor {}", i + 1),
                points: run
                    .samples
                    .iter()
                    .step_by(stride(run.samples.len()))
                    .map(|s| (s.t, s.rotor_speed.get(i).copied().unwrap_or(f64::NAN)))
                    .collect(),
                dashed: false,
            })
            .collect();
        let (t0, t1) = (
            run.samples.first().map_or(0.0, |s| s.t),
            run.samples.last().map_or(1.0, |s| s.t),
        );
        let hi = omega_max.iter().copied().fold(0.0, f64::max);
        let lo = omega_min.iter().copied().fold(f64::INFINITY, f64::min);
        speeds.push(Series {
            label: "omega_max".into(),
            points: vec![(t0, hi), (t1, hi)],
            dashed: true,
        });
        speeds.push(Series {
            label: "omega_min".into(),
            points: vec![(t0, lo), (t1, lo)],
            dashed: true,
        });
        sim_figures.push(figure(&format!("sim-{id}-rotors"), format!("{name}: rotor speeds with their limits; shaded where a rotor command is at a limit."), plot::line_chart(&LineChart { title: format!("{name}: rotor speeds"), x_label: "t, s".into(), y_label: "rad/s".into(), series: speeds, shaded: spans, log_x: false }, WIDE.0, WIDE.1))?);
        let mut disturbance = axis_series("wind", run, |s| s.wind, false);
        disturbance.extend(axis_series("force", run, |s| s.force, true));
        sim_figures.push(figure(
            &format!("sim-{id}-disturbance"),
            format!("{name}: wind (m/s) and disturbance force (N, dashed), world NED."),
            plot::line_chart(
                &LineChart {
                    title: format!("{name}: disturbance"),
                    x_label: "t, s".into(),
                    y_label: "m/s, N".into(),
                    series: disturbance,
                    shaded: Vec::new(),
                    log_x: false,
                },
                WIDE.0,
                WIDE.1,
            ),
        )?);
    }
    Ok(Section {
        title: "Closed-loop simulation".into(),
        text: "The standard scenarios and every controllable rotor failure, flown on the \
               nonlinear model by the runtime cascade with the generated crate's constants."
            .into(),
        tables: vec![Table {
            caption: "Scenario metrics (after the 2 s start-up)".into(),
            header: vec![
                "scenario".into(),
                "max error, m".into(),
                "rms error, m".into(),
                "max tilt, deg".into(),
                "saturated, %".into(),
                "in envelope".into(),
            ],
            rows: sim_rows,
        }],
        figures: sim_figures,
    })
}

/// The Monte Carlo campaign: the distribution of the largest position error and the worst runs.
fn monte_carlo_section(
    a: &synth::Airframe,
    d: &synth::control::Design,
    runs: u64,
    truth: Option<synth::model::TruthAero>,
) -> Result<Section, String> {
    let results: Vec<(u64, f64, bool)> = synth::campaign::run(a, d, truth, 0..=runs - 1, &|| {})
        .ok_or_else(|| format!("no controller for {} rotors", a.rotor_count()))?
        .iter()
        .map(|r| (r.seed, r.max_position_error_m, r.envelope_ok))
        .collect();
    let errors: Vec<f64> = results.iter().map(|r| r.1).collect();
    let bins = plot::histogram(&errors, 20);
    let mut worst = results.clone();
    worst.sort_by(|x, y| y.1.total_cmp(&x.1));
    worst.truncate(10);
    let failed = results.iter().filter(|r| !r.2).count();
    Ok(Section {
        title: "Monte Carlo".into(),
        text: format!(
            "{runs} runs of the step with mass, inertia, ct and cm each off by up to 20 %, \
             wind and a gust up to 3 m/s and sensor errors; {} stayed in the envelope. \
             Replay one with `rotorgen verify SPEC --seed S --runs 1`.",
            runs as usize - failed
        ),
        tables: vec![Table {
            caption: "Worst runs".into(),
            header: vec!["seed".into(), "max error, m".into(), "in envelope".into()],
            rows: worst
                .iter()
                .map(|(s, e, ok)| {
                    vec![
                        s.to_string(),
                        fmt(*e, 4),
                        if *ok { "yes".into() } else { "NO".into() },
                    ]
                })
                .collect(),
        }],
        figures: vec![figure(
            "monte-carlo-errors",
            format!("Distribution of the largest position error over {runs} runs."),
            plot::histogram_chart("Max position error per run", "m", &bins, WIDE.0, WIDE.1),
        )?],
    })
}

/// The gains table: one row per axis, `-` for a loop the axis does not have.
fn gain_rows(d: &synth::control::Design) -> Vec<Vec<String>> {
    d.chains
        .iter()
        .map(|c| {
            let g = &c.chain.gains;
            // Only the loops this axis has: yaw has no velocity or position loop, the
            // vertical axis no rate or attitude loop (their fields hold unused values).
            let levels: Vec<synth::control::chain::Level> = c.chain.levels().collect();
            let e = |x: f64, level: synth::control::chain::Level| {
                if x == 0.0 || !levels.contains(&level) {
                    "-".to_string()
                } else {
                    format!("{x:.4e}")
                }
            };
            use synth::control::chain::Level::{Attitude, Position, Rate, Velocity};
            vec![
                c.name.to_string(),
                e(g.rate_kp, Rate),
                e(g.rate_ki, Rate),
                e(g.rate_kd, Rate),
                e(g.attitude_kp, Attitude),
                e(g.velocity_kp, Velocity),
                e(g.velocity_ki, Velocity),
                e(g.position_kp, Position),
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(name: &str) -> synth::DesignedSpec {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../specs")
            .join(name);
        synth::load_designed(&p).expect("example loads")
    }

    #[test]
    fn the_gains_table_shows_only_the_loops_each_axis_has() {
        let spec = load("hexa_x.toml");
        let rows = gain_rows(&spec.design);
        let row = |name: &str| rows.iter().find(|r| r[0] == name).expect("row").clone();
        let yaw = row("yaw");
        assert!(
            yaw[1] != "-" && yaw[4] != "-",
            "yaw has rate and attitude gains: {yaw:?}"
        );
        assert_eq!(
            &yaw[5..],
            &["-", "-", "-"],
            "yaw has no velocity or position loop"
        );
        let vertical = row("vertical");
        assert_eq!(&vertical[1..5], &["-", "-", "-", "-"], "{vertical:?}");
        assert!(vertical[5] != "-" && vertical[7] != "-", "{vertical:?}");
    }

    #[test]
    fn top_view_puts_each_rotor_at_its_body_y_x_with_its_spin() {
        let spec = load("quad_x.toml");
        let (top, side) = airframe_views(&spec);
        assert_eq!(top.markers.len(), 5);
        for (m, r) in top.markers.iter().skip(1).zip(&spec.airframe.rotors) {
            assert_eq!(m.at, (r.position.y, r.position.x));
            assert!(
                m.label
                    .ends_with(if r.spin.sign() > 0.0 { "ccw" } else { "cw" })
            );
            // Upright rotors have no axis to draw from above; from the side it points up.
            assert!(m.towards.is_none());
        }
        let s = &side.markers[1];
        assert!(s.towards.is_some_and(|t| t.1 > s.at.1));
    }

    #[test]
    fn bode_crosses_0_db_at_the_reported_crossover() {
        let spec = load("hexa_x.toml");
        let c = &spec.design.chains[0];
        let l = &c.loops[0];
        let data = bode(&c.chain, l.level, spec.design.period(), 400);
        let crossing = data
            .windows(2)
            .find(|w| w[0].1 > 0.0 && w[1].1 <= 0.0)
            .expect("crosses 0 dB");
        let f = l.bandwidth_hz.expect("crossover");
        assert!(
            crossing[0].0 <= f * 1.05 && crossing[1].0 >= f * 0.95,
            "{crossing:?} vs {f}"
        );
    }

    #[test]
    fn the_attainable_sets_surround_hover_and_support_the_authority() {
        let spec = load("coax_x8.toml");
        let a = &spec.airframe;
        let b = synth::effectiveness(&a.rotors);
        let nominal = synth::analysis::attainable_roll_pitch(a, &b, &[], 36).expect("lp");
        // A stopped rotor may go below idle, so its set need not lie inside the nominal one;
        // it must still be a closed outline around hover.
        let failed = synth::analysis::attainable_roll_pitch(a, &b, &[0], 36).expect("lp");
        assert_eq!(nominal.len(), 36);
        assert_eq!(failed.len(), 36);
        for (k, (p, q)) in nominal.iter().zip(&failed).enumerate() {
            let th = std::f64::consts::TAU * k as f64 / 36.0;
            let support = |p: &[f64; 2]| p[0] * th.cos() + p[1] * th.sin();
            assert!(support(p) > 0.0 && support(q) > 0.0, "direction {k}");
        }
        // Maximising Mx with My free reaches at least the authority's Mx (My held at 0).
        let authority = synth::analyse(a)
            .expect("analysis")
            .authority
            .expect("hover");
        assert!(support_x(&nominal) >= authority.mx[1] * (1.0 - 1e-6));
    }

    fn support_x(points: &[[f64; 2]]) -> f64 {
        points
            .iter()
            .map(|p| p[0])
            .fold(f64::NEG_INFINITY, f64::max)
    }
}
