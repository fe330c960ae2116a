//! The generated crate's non-Rust files, from the askama templates in `templates/crate/`.
//! Values reach the templates already escaped for their format (TOML strings, Markdown text),
//! so templates render with escaping off.

use askama::Template;

use super::{Facts, GenerateError, plain_text};
use synth::spec::Synthesis;

#[derive(Template)]
#[template(path = "crate/Cargo.toml", escape = "none")]
struct CargoToml<'a> {
    header: String,
    name: &'a str,
    /// A TOML string literal.
    description: String,
    runtime_path: String,
    synth_path: String,
    /// The crate is its own workspace (with its ffi/ sibling as member): it is not a member of
    /// the rotorgen workspace it was generated in, or there is none around it.
    standalone: bool,
    runtime_version: &'static str,
}

#[derive(Template)]
#[template(path = "crate/ffi.Cargo.toml", escape = "none")]
struct FfiCargoToml<'a> {
    header: String,
    name: &'a str,
    description: String,
}

#[derive(Template)]
#[template(path = "crate/ffi.h", escape = "none")]
struct FfiHeader<'a> {
    header: String,
    name: &'a str,
    upper: String,
    rotor_count: usize,
    period: String,
    size: usize,
    align: usize,
    estimator_size: usize,
    estimator_align: usize,
    imu_period: String,
    codes: Vec<(&'static str, i32, &'static str)>,
    allocation_statuses: Vec<(&'static str, u32)>,
    bound_states: Vec<(String, u8)>,
    spec_sha256: &'a str,
    rotorgen_version: &'static str,
    runtime_version: &'static str,
}

#[derive(Template)]
#[template(path = "crate/ffi_test.c", escape = "none")]
struct FfiTest<'a> {
    header: String,
    name: &'a str,
    upper: String,
    steps: usize,
}

/// `ffi/Cargo.toml`.
pub fn ffi_cargo_toml(f: &Facts) -> Result<String, GenerateError> {
    render(
        "ffi/Cargo.toml",
        &FfiCargoToml {
            header: f.header(),
            name: &f.name,
            description: toml_string(&format!(
                "C ABI of the rotorgen-generated {} flight controller",
                f.name
            )),
        },
    )
}

/// `ffi/include/<name>.h`.
pub fn ffi_header(f: &Facts) -> Result<String, GenerateError> {
    render(
        "ffi/include header",
        &FfiHeader {
            header: f.header(),
            name: &f.name,
            upper: f.name.to_ascii_uppercase(),
            rotor_count: f.rotor_count,
            period: super::literal::float_text(f.period_s as f32),
            size: f.controller_size,
            align: super::ffi::storage_align(f),
            estimator_size: f.estimator_size,
            estimator_align: f.estimator_align.max(8),
            imu_period: super::literal::float_text(1.0 / f.sensors.imu_rate_hz as f32),
            codes: super::ffi::STATUS_CODES.to_vec(),
            allocation_statuses: rotorgen_runtime::allocation::AllocationStatus::ALL
                .iter()
                .map(|s| (s.name(), s.code()))
                .collect(),
            bound_states: rotorgen_runtime::allocation::BoundState::ALL
                .iter()
                .map(|s| (s.name().to_ascii_uppercase(), s.code()))
                .collect(),
            spec_sha256: &f.hash,
            rotorgen_version: super::ROTORGEN_VERSION,
            runtime_version: rotorgen_runtime::VERSION,
        },
    )
}

/// `ffi/tests/c_abi.c`.
pub fn ffi_test_c(f: &Facts) -> Result<String, GenerateError> {
    render(
        "ffi/tests/c_abi.c",
        &FfiTest {
            header: f.header(),
            name: &f.name,
            upper: f.name.to_ascii_uppercase(),
            steps: super::ffi::C_TEST_STEPS,
        },
    )
}

struct RotorRow {
    number: usize,
    speed: String,
    throttle: String,
    thrust_fraction: String,
    failure: String,
}

struct MotorOutputRow {
    index: usize,
    rotor: usize,
    position: String,
    spin: &'static str,
    axis: String,
}

struct LoopRow {
    axis: &'static str,
    level: &'static str,
    crossover: String,
    phase: String,
    gain: String,
}

#[derive(Template)]
#[template(path = "crate/README.md", escape = "none")]
struct Readme<'a> {
    header: String,
    name: &'a str,
    description: String,
    file_name: &'a str,
    rotor_count: usize,
    mass: String,
    thrust_to_weight: String,
    authority: String,
    rotors: Vec<RotorRow>,
    synthesis: &'static str,
    observers: String,
    transition: String,
    rate_hz: String,
    attitude_every: String,
    position_every: String,
    motor_outputs: Vec<MotorOutputRow>,
    m4: String,
    spec_sha256: &'a str,
    rotorgen_version: &'static str,
    runtime_version: &'static str,
    controller_size: usize,
    controller_align: usize,
    loops: Vec<LoopRow>,
    failure_tests: String,
    monte_carlo_runs: u64,
    acceptance: String,
    criteria: Vec<CriterionRow>,
}

struct CriterionRow {
    name: String,
    figure: String,
    limit: String,
}

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

fn render(file: &str, t: &impl Template) -> Result<String, GenerateError> {
    t.render().map_err(|e| GenerateError::Template {
        file: file.into(),
        reason: e.to_string(),
    })
}

/// `Cargo.toml`.
pub fn cargo_toml(f: &Facts) -> Result<String, GenerateError> {
    let description = format!(
        "rotorgen-generated flight controller for the {} airframe",
        f.name
    );
    render(
        "Cargo.toml",
        &CargoToml {
            header: f.header(),
            name: &f.name,
            description: toml_string(&description),
            runtime_path: toml_string(&f.settings.runtime_path),
            synth_path: toml_string(&f.settings.synth_path),
            standalone: f.settings.standalone,
            runtime_version: rotorgen_runtime::VERSION,
        },
    )
}

fn figure(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "none".into()
    }
}

/// "on every call" or "every N calls": how often a loop runs.
pub(super) fn every(divider: u32) -> String {
    if divider <= 1 {
        "on every call".to_string()
    } else {
        format!("every {divider} calls")
    }
}

/// The README's M4 section: the figures `scripts/m4-check.sh` measured for exactly this spec
/// (looked up by the front end in `firmware/m4-figures.json`), or how to measure them.
fn m4_text(f: &Facts) -> String {
    match &f.settings.m4 {
        Some(m) if m.spec_sha256 == f.hash => format!(
            "Measured by `scripts/m4-check.sh` (QEMU `mps2-an386`, executed instructions, \
             `opt-level = {opt}`, fat LTO) for this spec with rotorgen {version}:\n\n\
             | | |\n|---|---|\n\
             | `Controller::step`, hover (median) | {hover} instructions |\n\
             | `Controller::step`, worst of hover and saturated | {worst} instructions |\n\
             | `allocate`, worst | {alloc} instructions |\n\
             | Flash: controller code and constants | {flash} B |\n\
             | RAM: controller state + deepest step stack | {state} + {stack} B |\n\
             {estimator}\n\
             CI fails when a figure exceeds this airframe's budget in `firmware/m4-budgets.json`.",
            estimator = m.estimator.as_ref().map_or(String::new(), |e| format!(
                "| `Estimator::update_imu`, worst | {} instructions |\n\
                 | `Estimator::update_position` (GNSS fix), worst | {} instructions |\n\
                 | Flash: estimator code and gains | {} B |\n\
                 | RAM: estimator state | {} B |\n",
                e.imu_update_worst, e.fix_update_worst, e.flash_bytes, e.ram_bytes
            )),
            opt = m.opt,
            version = m.rotorgen_version,
            hover = m.step_hover_median,
            worst = m.step_worst,
            alloc = m.allocate_worst,
            flash = m.flash_bytes,
            state = m.ram_state_bytes,
            stack = m.ram_stack_bytes,
        ),
        _ => format!(
            "Not measured for this spec yet: in a rotorgen checkout, `scripts/m4-check.sh {}` \
             builds it for `thumbv7em-none-eabihf`, proves it has no panicking path, runs it \
             under QEMU and reports its instructions per step, flash and RAM. The controller's \
             state is {} bytes on the host.",
            f.name, f.controller_state_bytes
        ),
    }
}

/// `README.md`.
pub fn readme(f: &Facts) -> Result<String, GenerateError> {
    let a = &f.analysis;
    let authority = match &a.authority {
        Some(auth) => auth
            .axes()
            .iter()
            .map(|[lo, hi]| format!("{lo:.3} to {hi:.3} N m"))
            .collect::<Vec<_>>()
            .join("; "),
        None => "none: hover is not feasible".into(),
    };
    let rotors = (0..f.rotor_count)
        .map(|i| RotorRow {
            number: i + 1,
            speed: figure(f.hover_speed.get(i).copied().unwrap_or(f64::NAN), 1),
            throttle: figure(f.hover_throttle.get(i).copied().unwrap_or(f64::NAN), 3),
            thrust_fraction: figure(
                a.hover.thrust_fraction.get(i).copied().unwrap_or(f64::NAN),
                3,
            ),
            failure: match a.failures.iter().find(|x| x.rotor == i + 1) {
                Some(x) if x.controllable => "still controllable".into(),
                Some(_) => "not controllable".into(),
                None => "not analysed".into(),
            },
        })
        .collect();
    let triple = |v: [f64; 3]| {
        // `+ 0.0` turns -0.0 into 0.0, so a zero prints without a sign.
        let c = |x: f64| format!("{:.3}", x + 0.0);
        format!("{}, {}, {}", c(v[0]), c(v[1]), c(v[2]))
    };
    let motor_outputs = f
        .rotors
        .iter()
        .enumerate()
        .map(|(i, r)| MotorOutputRow {
            index: i,
            rotor: i + 1,
            position: triple(r.position.into()),
            spin: match r.spin {
                synth::spec::Spin::Ccw => "ccw",
                synth::spec::Spin::Cw => "cw",
            },
            axis: triple(r.axis.into()),
        })
        .collect();
    let d = &f.design;
    let loops = d
        .chains
        .iter()
        .flat_map(|c| {
            c.loops.iter().map(move |l| LoopRow {
                axis: c.name,
                level: l.level.name(),
                crossover: l.bandwidth_hz.map_or("none".into(), |b| figure(b, 2)),
                phase: figure(l.margins.phase_margin_deg, 1),
                gain: figure(l.margins.gain_margin_db, 1),
            })
        })
        .collect();
    let failure_tests = match f.controllable_failures.as_slice() {
        [] => "no rotor failure (the analysis finds none controllable)".to_string(),
        list => format!(
            "the failure of rotor{} {} (the ones the analysis calls controllable)",
            if list.len() > 1 { "s" } else { "" },
            list.iter()
                .map(|k| k.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let t = &d.tuning;
    let mut tuning = format!(
        "rate crossover at {} of the largest the motors allow, loops {} / {} / {} apart \
         (rate to attitude, attitude to velocity, velocity to position), velocity integral \
         corner {} below its crossover",
        figure(t.rate_fraction, 2),
        figure(t.attitude_separation, 2),
        figure(t.velocity_separation, 2),
        figure(t.position_separation, 2),
        figure(t.integral_ratio, 2)
    );
    if let Some(share) = t.lqr_tracking_share {
        let why = if f.acceptance.as_ref().is_some_and(|a| a.law_from_search) {
            " (the spec leaves `control.synthesis` out and no cascade tuning passed its \
             acceptance, so the search designed the LQR law)"
        } else {
            ""
        };
        tuning = format!(
            "the LQR law{why}, its position and velocity weighted at {} of Bryson's default \
             excursions (the cascade gains it falls back on at the default structure: \
             {tuning})",
            figure(share, 4)
        );
    }
    let relaxed: Vec<String> = f
        .thresholds
        .named()
        .into_iter()
        .zip(synth::verify::Thresholds::DEFAULT.named())
        .filter(|((_, v), (_, d))| v != d)
        .map(|((n, v), (_, d))| {
            format!(
                "`{n}` is judged at {} (default {})",
                figure(v, 3),
                figure(d, 3)
            )
        })
        .collect();
    let mut acceptance = match &f.acceptance {
        Some(acc) if acc.screened_out > 0 => format!(
            "`rotorgen generate` flew these scenarios on the nonlinear model and chose the \
             design's free choices so that every one passes (docs/control.md): {tuning}. \
             {} designs made, {} steps flown, {} acceptances stopped when the circle or helix \
             in unmodelled aerodynamics (flown first) failed, and {} whole acceptances flown.",
            acc.designs_tried, acc.steps_flown, acc.screened_out, acc.full_evaluations
        ),
        Some(acc) => format!(
            "`rotorgen generate` flew these scenarios on the nonlinear model and chose the \
             design's free choices so that every one passes (docs/control.md): {tuning}. \
             {} designs made, {} steps and {} whole acceptances flown.",
            acc.designs_tried, acc.steps_flown, acc.full_evaluations
        ),
        None => format!("Designed at a fixed tuning, without flying: {tuning}."),
    };
    if relaxed.is_empty() {
        acceptance.push_str(" Every threshold is the default.");
    } else {
        acceptance.push_str(&format!(
            " **Relaxed at generation (`--accept`, or the spec's `[acceptance]`, which says \
             why)**: {}; the tests assert these values.",
            relaxed.join(", ")
        ));
    }
    let criteria = f
        .acceptance
        .iter()
        .flat_map(|acc| acc.criteria.iter())
        .filter(|c| c.threshold != "envelope")
        .map(|c| CriterionRow {
            name: c.name.clone(),
            figure: if c.figure.is_finite() {
                figure(c.figure, 4)
            } else {
                "never".into()
            },
            limit: figure(c.limit, 3),
        })
        .collect();
    render(
        "README.md",
        &Readme {
            header: f.header(),
            name: &f.name,
            description: f.description.as_deref().map(plain_text).unwrap_or_default(),
            file_name: &f.file_name,
            rotor_count: f.rotor_count,
            mass: figure(f.mass_kg, 3),
            thrust_to_weight: figure(a.hover.thrust_to_weight, 2),
            authority,
            rotors,
            synthesis: match d.synthesis {
                Synthesis::Lqr => {
                    "LQR full-state feedback on the wrench, then constrained allocation"
                }
                Synthesis::EulerPid => {
                    "Seed 001's per-axis PIDs: position PID, the seed's thrust inversion, roll, pitch and yaw PIDs on the Euler angles, then constrained allocation"
                }
                Synthesis::Backstepping => {
                    "Seed 004's backstepping: position PID on a sliding surface, backstepping attitude law with the sliding-mode disturbance observer and the nonlinear differentiator, then constrained allocation"
                }
                Synthesis::Fuzzy => {
                    "Seed 003's Takagi-Sugeno-Kang fuzzy controllers (five membership functions per input, nine consequents, the rule table O(i+j)) on x, y and altitude, seed 001's thrust inversion, fuzzy roll, pitch and yaw controllers on the Euler angles, then constrained allocation"
                }
                Synthesis::Cascade => {
                    "Cascade: position P, velocity PI, attitude P, rate PID, then constrained allocation"
                }
            },
            observers: observers_text(d),
            transition: transition_text(d),
            rate_hz: figure(1.0 / f.period_s, 0),
            attitude_every: every(f.attitude_divider),
            position_every: every(f.position_divider),
            motor_outputs,
            m4: m4_text(f),
            spec_sha256: &f.hash,
            rotorgen_version: super::ROTORGEN_VERSION,
            runtime_version: rotorgen_runtime::VERSION,
            controller_size: f.controller_size,
            controller_align: super::ffi::storage_align(f),
            loops,
            failure_tests,
            monte_carlo_runs: super::tests_rs::MONTE_CARLO_RUNS,
            acceptance,
            criteria,
        },
    )
}

/// The generated README's line on setpoint transitions: the shortest, and the planned peaks.
fn transition_text(d: &synth::control::Design) -> String {
    match &d.transition {
        Some(t) => format!(
            "a jump of the position setpoint by more than {} m that its velocity feedforward \
             does not explain is flown as a minimum-jerk path of at least {} s, its position, \
             velocity, acceleration and jerk fed forward (peaks of at most {} m/s and {} m/s^2: \
             longer jumps take longer)",
            figure(t.min_jump_m, 3),
            figure(t.min_duration_s, 2),
            figure(t.max_speed_m_s, 2),
            figure(t.max_accel_m_s2, 2),
        ),
        None => "none: the seed's law flies the setpoint as given".into(),
    }
}

/// The generated README's line on the disturbance observers: which run, at what bandwidth.
fn observers_text(d: &synth::control::Design) -> String {
    let one = |name: &str, o: &Option<synth::control::design::ObserverDesign>| {
        o.as_ref()
            .map(|o| format!("{name} at {} rad/s", figure(o.bandwidth_rad_s, 1)))
    };
    let on: Vec<String> = [
        one("on the body rates", &d.rate_observer),
        one("on the velocity", &d.velocity_observer),
    ]
    .into_iter()
    .flatten()
    .collect();
    if on.is_empty() {
        format!("none (`\"{}\"`)", d.disturbance_observer.name())
    } else {
        format!(
            "`\"{}\"`, {}",
            d.disturbance_observer.name(),
            on.join(" and ")
        )
    }
}
