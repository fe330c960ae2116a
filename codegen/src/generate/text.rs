//! The generated crate's non-Rust files, from the askama templates in `templates/crate/`.
//! Values reach the templates already escaped for their format (TOML strings, Markdown text),
//! so templates render with escaping off.

use askama::Template;

use super::{Facts, GenerateError, plain_text};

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
    rate_hz: String,
    attitude_divider: u32,
    position_divider: u32,
    loops: Vec<LoopRow>,
    failure_tests: String,
    monte_carlo_runs: u64,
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
            synthesis: if d.lqr.is_some() {
                "LQR full-state feedback on the wrench, then constrained allocation"
            } else {
                "Cascade: position P, velocity PI, attitude P, rate PID, then constrained allocation"
            },
            rate_hz: figure(1.0 / f.period_s, 0),
            attitude_divider: f.attitude_divider,
            position_divider: f.position_divider,
            loops,
            failure_tests,
            monte_carlo_runs: super::tests_rs::MONTE_CARLO_RUNS,
        },
    )
}
