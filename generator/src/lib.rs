//! rotorgen's code generator: from a designed spec to a tailored `no_std` controller crate.
//!
//! A library (the `rotorgen` CLI is one caller, a `build.rs` another; see
//! `examples/build-rs/` in the repository) that depends on synth, the runtime and the code
//! tools only: no terminal, no argument parsing, no reports.
//!
//! [`generate`] computes every file of the crate in memory ([`GeneratedCrate`]); [`output`]
//! writes it atomically, only where content changed, or compares it with what is on disk
//! (`--check`). Rust source goes `quote!` -> `syn` -> `prettyplease`; other text comes from the
//! askama templates in `templates/crate/`. Every file starts with an `@generated` line naming
//! the spec file and its SHA-256; nothing depends on the time, the machine or absolute paths.

pub mod ffi;
pub mod fsio;
pub mod library;
pub mod literal;
pub mod output;
mod tests_rs;
mod text;

use std::collections::BTreeMap;

use sha2::{Digest, Sha256};
use synth::LoadedSpec;
use synth::allocation::{AllocationProblem, AllocationSettings};

use literal::ConfigParts;

/// Where the generated crate finds the workspace crates it depends on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GenerateSettings {
    /// Path of the runtime crate relative to the generated crate's directory.
    pub runtime_path: String,
    /// Path of the `synth` crate (the simulator its tests fly) relative to the crate.
    pub synth_path: String,
    /// The crate declares its own `[workspace]` (with `ffi/` as member) because it is not a
    /// member of a rotorgen workspace (`generated/*` of a checkout).
    pub standalone: bool,
    /// What `scripts/m4-check.sh` last measured for this crate, if anything (the README
    /// prints it when it was measured for this very spec).
    pub m4: Option<M4Figures>,
}

/// One crate's figures from `scripts/m4-check.sh` (the `firmware/m4-figures.json` entry).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct M4Figures {
    /// SHA-256 of the spec the measured crate was generated from.
    pub spec_sha256: String,
    /// rotorgen version that generated it.
    pub rotorgen_version: String,
    /// Optimisation level of the image (`3`, `"s"`).
    pub opt: String,
    /// Executed instructions of `Controller::step` at hover, median.
    pub step_hover_median: u64,
    /// Worst step over the hover and saturated sequences.
    pub step_worst: u64,
    /// Worst `allocate` call.
    pub allocate_worst: u64,
    /// Controller code and constants, bytes.
    pub flash_bytes: u64,
    /// `size_of::<Controller>()` on the M4, bytes.
    pub ram_state_bytes: u64,
    /// Deepest stack of a step, bytes.
    pub ram_stack_bytes: u64,
    /// The estimator's figures, where the record has them.
    pub estimator: Option<M4EstimatorFigures>,
}

/// The generated `Estimator`'s figures from `scripts/m4-check.sh`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct M4EstimatorFigures {
    /// Worst `update_imu`, executed instructions.
    pub imu_update_worst: u64,
    /// Worst `update_position` (a GNSS-like fix), executed instructions.
    pub fix_update_worst: u64,
    /// The estimator's code and gains, bytes.
    pub flash_bytes: u64,
    /// `size_of::<Estimator>()` on the M4, bytes.
    pub ram_bytes: u64,
}

impl Default for GenerateSettings {
    /// The layout of this repository: crates in `generated/<name>/`.
    fn default() -> Self {
        Self {
            runtime_path: "../../runtime".into(),
            synth_path: "../../synth".into(),
            standalone: false,
            m4: None,
        }
    }
}

impl GenerateSettings {
    /// Sets [`GenerateSettings::runtime_path`].
    pub fn runtime_path(mut self, path: impl Into<String>) -> Self {
        self.runtime_path = path.into();
        self
    }

    /// Sets [`GenerateSettings::standalone`].
    pub fn standalone(mut self, standalone: bool) -> Self {
        self.standalone = standalone;
        self
    }

    /// Sets [`GenerateSettings::m4`].
    pub fn m4(mut self, m4: Option<M4Figures>) -> Self {
        self.m4 = m4;
        self
    }

    /// Sets [`GenerateSettings::synth_path`].
    pub fn synth_path(mut self, path: impl Into<String>) -> Self {
        self.synth_path = path.into();
        self
    }
}

/// Version of rotorgen written into every generated crate (`ROTORGEN_VERSION`, the C ABI's
/// build information).
pub const ROTORGEN_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Why a crate could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// The airframe has more rotors than the runtime supports or its tables could not be
    /// built.
    #[error("{spec}: cannot build the controller constants: {reason}")]
    Constants {
        /// Spec file name.
        spec: String,
        /// What went wrong.
        reason: String,
    },
    /// A constant the crate would carry is not finite (a design or table the checks let
    /// through: never emitted, since a NaN gain would fly as a silent input fault).
    #[error("{spec}: constant {constant} is not finite; no crate is written")]
    NonFinite {
        /// Spec file name.
        spec: String,
        /// The constant's name in the generated crate.
        constant: String,
    },
    /// The analysis failed (a bug or a solver breakdown).
    #[error("{spec}: analysis failed: {reason}")]
    Analysis {
        /// Spec file name.
        spec: String,
        /// What went wrong.
        reason: String,
    },
    /// Emitted Rust did not parse (a generator bug).
    #[error("{file}: emitted Rust does not parse: {reason}")]
    Syntax {
        /// File being emitted.
        file: String,
        /// Parser message.
        reason: String,
    },
    /// A template failed to render (a generator bug).
    #[error("{file}: template failed: {reason}")]
    Template {
        /// File being emitted.
        file: String,
        /// Renderer message.
        reason: String,
    },
}

/// A generated crate: file contents by path relative to the crate directory (sorted).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GeneratedCrate {
    /// The spec's `name`, which is also the crate's.
    pub name: String,
    /// Path -> content.
    pub files: BTreeMap<String, String>,
}

/// Everything the emitted files say, computed once in f64 from the spec.
pub struct Facts {
    /// Spec name (crate name).
    pub name: String,
    /// Spec file name (no directory: output must not depend on where the spec lives).
    pub file_name: String,
    /// SHA-256 of the spec text, hex.
    pub hash: String,
    /// The spec's description.
    pub description: Option<String>,
    /// Rotors.
    pub rotor_count: usize,
    /// Vehicle mass, kg.
    pub mass_kg: f64,
    /// Base period, s.
    pub period_s: f64,
    /// Attitude loop divider.
    pub attitude_divider: u32,
    /// Position loop divider.
    pub position_divider: u32,
    /// `W_u` diagonal.
    pub input_weights: Vec<f64>,
    /// Hover rotor speeds, rad/s.
    pub hover_speed: Vec<f64>,
    /// The runtime configuration, split into constants.
    pub config: ConfigParts,
    /// Storage for the generated `Controller`, bytes (the C header's size; at least
    /// `size_of::<Controller>()`, which the ffi crate asserts).
    pub controller_size: usize,
    /// `align_of` the C ABI's storage slot on the host.
    pub controller_align: usize,
    /// `size_of::<Controller>()` on the host, bytes.
    pub controller_state_bytes: usize,
    /// The spec's rotors, in output order.
    pub rotors: Vec<synth::spec::Rotor>,
    /// Rotors (1-based) whose failure the analysis calls controllable.
    pub controllable_failures: Vec<usize>,
    /// The analysis, for the README.
    pub analysis: synth::Analysis,
    /// The design, for the README.
    pub design: synth::control::Design,
    /// The acceptance thresholds the crate's tests assert: the defaults, or those the user
    /// relaxed by name (`generate --accept`), which the README states.
    pub thresholds: synth::verify::Thresholds,
    /// What the acceptance search flew, for the README (`None` when the spec was designed at
    /// a fixed tuning without flying).
    pub acceptance: Option<synth::acceptance::Acceptance>,
    /// Hover throttle per rotor from the motor map.
    pub hover_throttle: Vec<f64>,
    /// The estimator's configuration, as an expression.
    pub estimator: proc_macro2::TokenStream,
    /// Storage for the generated `Estimator` in the C ABI, bytes (a multiple of 8, at least
    /// the estimator and its initialisation word, which the ffi crate asserts).
    pub estimator_size: usize,
    /// `align_of` the C ABI's estimator slot on the host.
    pub estimator_align: usize,
    /// The estimator's configuration for GNSS and for motion capture (the spec's figures for
    /// its own source, the defaults for the other), as expressions.
    pub estimator_by_source: [(
        synth::spec::sensors::PositionSourceKind,
        proc_macro2::TokenStream,
    ); 2],
    /// The sensors it was designed for, every default filled in.
    pub sensors: synth::spec::sensors::Sensors,
    /// Where the workspace crates are.
    pub settings: GenerateSettings,
}

/// The first line of every generated file, without comment syntax.
pub fn header(file_name: &str, hash: &str) -> String {
    format!(
        "@generated by rotorgen from {file_name} (sha256 {hash}). Do not edit: regenerate with \
         `rotorgen generate`."
    )
}

/// Description text made safe for Markdown docs: no code blocks (rustdoc would compile and
/// run them), no raw HTML, no control characters. Line breaks are kept.
pub fn plain_text(text: &str) -> String {
    text.lines()
        .map(|line| {
            let mut out = String::new();
            for c in line.trim_start().chars() {
                match c {
                    '`' | '~' | '<' | '>' | '&' | '\\' | '*' | '_' | '[' | ']' | '#' | '|' => {
                        out.push('\\');
                        out.push(c);
                    }
                    c if c.is_control() => out.push(' '),
                    c => out.push(c),
                }
            }
            out.trim_end().to_string()
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// `text` with each line broken at spaces to at most `width` characters where possible.
pub fn wrap(text: &str, width: usize) -> String {
    let mut out = Vec::new();
    for line in text.lines() {
        let mut current = String::new();
        for word in line.split(' ').filter(|w| !w.is_empty()) {
            if !current.is_empty() && current.chars().count() + 1 + word.chars().count() > width {
                out.push(std::mem::take(&mut current));
            }
            if !current.is_empty() {
                current.push(' ');
            }
            current.push_str(word);
        }
        out.push(current);
    }
    out.join("\n")
}

impl Facts {
    /// The header line.
    pub fn header(&self) -> String {
        header(&self.file_name, &self.hash)
    }

    /// The crate-level documentation, including a doc-tested 1 kHz loop example.
    pub fn crate_doc(&self) -> String {
        let mut doc = format!(
            "Flight controller for the `{}` airframe ({} rotors), generated by rotorgen from\n\
             `{}`.\n",
            self.name, self.rotor_count, self.file_name
        );
        if let Some(d) = &self.description {
            doc.push('\n');
            doc.push_str(&wrap(&plain_text(d), 96));
            doc.push('\n');
        }
        doc.push_str(&format!(
            "\nEverything airframe-specific is a constant here, computed by rotorgen in f64 and\n\
             rounded once to f32; the control laws and the allocator are the `rotorgen-runtime`\n\
             crate's. No heap, no panicking paths, bounded work per call.\n\n\
             # Example: the control loop\n\n\
             ```\n\
             use {name}::{{CONTROL_PERIOD_S, Controller, Setpoint, State}};\n\n\
             let mut controller = Controller::new();\n\
             let hold = Setpoint {{ position: [0.0, 0.0, -1.0], ..Setpoint::default() }};\n\
             // Every CONTROL_PERIOD_S ({hz:.0} Hz): read the estimator, step, write the ESCs.\n\
             for _ in 0..3 {{\n\
             \x20   let state = State::LEVEL; // from your estimator\n\
             \x20   let out = controller.step(&state, &hold);\n\
             \x20   assert!(out.throttle.iter().all(|t| (0.0..=1.0).contains(t)));\n\
             \x20   // write out.throttle (or out.rotor_speed) to the ESCs\n\
             }}\n\
             // A rotor stops: tell the controller, the same code flies on.\n\
             controller.set_failed_rotors(1 << 0);\n\
             # let _ = CONTROL_PERIOD_S;\n\
             ```\n",
            name = self.name,
            hz = 1.0 / self.period_s
        ));
        doc
    }
}

/// The documentation of each configuration constant: where its numbers came from.
pub fn part_doc(name: &str) -> &'static str {
    match name {
        "VEHICLE_LIMITS" => {
            "Mass (kg), gravity (m/s^2) and the total thrust range (N) the position loop may ask\n\
             for: from `[body]` and the rotors' speed limits."
        }
        "INERTIA" => "Inertia about the centre of gravity, body FRD, kg m^2, from `[body]`.",
        "POSITION_GAINS" => {
            "Position (P, 1/s) and velocity (PI, 1/s and 1/s^2) gains with the speed,\n\
             acceleration and tilt limits: designed by rotorgen for `[control]`'s velocity and\n\
             position bandwidths (defaults from the airframe), see `rotorgen check`."
        }
        "ATTITUDE_LAW" => "The attitude law chosen by `[control] attitude`.",
        "ATTITUDE_GAINS" => {
            "Attitude gains (rad/s per rad) and body-rate limits (rad/s): designed for the\n\
             attitude bandwidth; the limits come from `[control] max_rate` or the airframe."
        }
        "RATE_GAINS" => {
            "Rate-loop PID (N m per rad/s, per rad, per rad/s^2), derivative filter (rad/s) and\n\
             limits: designed on the discrete model with motor lag and one period of delay."
        }
        "ALLOCATOR" => {
            "Allocation tables, precomputed in f64: normalised weighted effectiveness, the\n\
             unconstrained solution and the active-set iteration bound (3 n + 6)."
        }
        "OMEGA_MIN" => "Lower speed limit per rotor, rad/s (`omega_min`).",
        "OMEGA_MAX" => "Upper speed limit per rotor, rad/s (`omega_max`).",
        "MAX_SPEED_STEP" => {
            "Largest speed change per base period per rotor, rad/s: `max_acceleration` (or\n\
             `omega_max / time_constant`) times the period."
        }
        "MOTOR_MAP" => {
            "ESC map per rotor: `throttle = slope * w + offset`, from each rotor's `esc`."
        }
        "CONTROL_LAW" => {
            "The law `[control] synthesis` chose: the cascade, full-state LQR gains (`\"lqr\"`) or\n\
             seed 004's sliding-surface PID and backstepping attitude law (`\"backstepping\"`) or\n\
             seed 001's per-axis PIDs (`\"euler_pid\"`)."
        }
        "SPEED_LOOP" => {
            "Rotor speed PI around the motor map when `[control] rotor_speed_feedback`, else\n\
             `None`."
        }
        "INERTIA_INVERSE" => "The inverse of `INERTIA`, 1/(kg m^2), for the rate observer's model.",
        "RATE_OBSERVER" => {
            "Seed 004's sliding-mode disturbance observer on the body rates (gamma 1/s, chi\n\
             rad/s^3, boundary layer rad/s, bound rad/s^2), from `[control] disturbance_observer`;\n\
             `ObserverGains::OFF` when off."
        }
        "VELOCITY_OBSERVER" => {
            "The same observer on the velocity (gamma 1/s, chi m/s^3, boundary layer m/s, bound\n\
             m/s^2), when `[control] disturbance_observer = \"full\"`; else `ObserverGains::OFF`."
        }
        "TRANSITION" => {
            "How a jump in the position setpoint is shaped into a minimum-jerk path the loops\n\
             follow with its feedforward (shortest duration s, smallest jump shaped m, planned peak\n\
             speed m/s and acceleration m/s^2); `TransitionGains::OFF` under the seeds' laws."
        }
        "DRAG" => {
            "The drag the spec models (`body.drag`, `[aero]`) per unit mass at hover (linear 1/s,\n\
             quadratic 1/m, body FRD): the position loop cancels its reference velocity's, the\n\
             velocity observer's model explains the measured velocity's; `DragModel::NONE` without."
        }
        _ => "A configuration constant.",
    }
}

/// What a sensor suite is, in a line: the position source, magnetometer, barometer and IMU.
pub fn sensors_summary(s: &synth::spec::sensors::Sensors) -> String {
    let mut parts = Vec::new();
    match &s.position {
        Some(p) => {
            let mut source = format!(
                "{} at {} Hz, {} s late, {} m horizontal and {} m vertical",
                p.kind.as_str(),
                p.rate_hz,
                p.latency_s,
                p.horizontal_noise_m,
                p.vertical_noise_m
            );
            if let Some(v) = p.velocity_noise_m_s {
                source.push_str(&format!(", velocity {v} m/s"));
            }
            if let Some(a) = p.attitude_noise_rad {
                source.push_str(&format!(", attitude {a} rad"));
            }
            parts.push(source);
        }
        None => parts.push("no position source".to_string()),
    }
    parts.push(match &s.magnetometer {
        Some(m) => format!("magnetometer {} noise", m.noise),
        None => "no magnetometer".to_string(),
    });
    parts.push(match &s.barometer {
        Some(b) => format!("barometer at {} Hz, {} m", b.rate_hz, b.noise_m),
        None => "no barometer".to_string(),
    });
    parts.push(format!(
        "IMU at {} Hz, gyro {} rad/s/sqrt(Hz), accelerometer {} m/s^2/sqrt(Hz)",
        s.imu_rate_hz, s.gyro_noise_density, s.accel_noise_density
    ));
    parts.join("; ")
}

/// SHA-256 of `text`, lower-case hex (the `@generated` header's spec hash).
pub fn sha256_hex(text: &str) -> String {
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// File name of a spec path, as it appears in headers and docs: letters, digits and `.-_+`
/// only (anything else becomes `_`), so a hostile file name cannot end a comment or a line.
fn file_name(spec: &LoadedSpec) -> String {
    let raw = spec
        .path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| format!("{}.toml", spec.airframe.name));
    raw.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_' | '+') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The C ABI's estimator storage: the estimator and the word `_estimator_init` writes after it
/// (the ffi crate's own slot, which asserts this size on every target).
#[repr(C)]
struct EstimatorSlot {
    _estimator: rotorgen_runtime::estimation::Estimator<()>,
    _magic: u32,
}

/// Computes the facts for `spec`.
pub fn facts(
    spec: &synth::DesignedSpec,
    settings: &GenerateSettings,
) -> Result<Facts, GenerateError> {
    let a = &spec.airframe;
    let d = &spec.design;
    let name = file_name(spec);
    // The C ABI's storage holds the controller and the word `_init` writes after it (the ffi
    // crate's `Slot`, which asserts this size on every target); the marker type does not change
    // the layout.
    let (config, controller_size, controller_align, controller_state_bytes) =
        synth::with_rotor_count!(a.rotor_count(), N => {
            #[repr(C)]
            struct Slot {
                _controller: rotorgen_runtime::control::api::Controller<(), N>,
                _magic: u32,
            }
            synth::control::cascade_config::<N>(a, d).map(|c| {
                (
                    literal::config_parts(&c),
                    std::mem::size_of::<Slot>().div_ceil(8) * 8,
                    std::mem::align_of::<Slot>(),
                    std::mem::size_of::<rotorgen_runtime::control::api::Controller<(), N>>(),
                )
            })
        })
        .flatten()
        .ok_or_else(|| GenerateError::Constants {
            spec: name.clone(),
            reason: format!(
                "{} rotors: the runtime supports 1 to {}",
                a.rotor_count(),
                synth::spec::MAX_ROTORS
            ),
        })?;
    let analysis = synth::analyse(a).map_err(|e| GenerateError::Analysis {
        spec: name.clone(),
        reason: e.to_string(),
    })?;
    let problem = AllocationProblem::new(a, AllocationSettings::from_spec(a));
    let hover_speed = analysis.hover.omega.clone();
    let non_finite = |constant: &str| GenerateError::NonFinite {
        spec: name.clone(),
        constant: constant.to_string(),
    };
    if let Some((part, _, _)) = config
        .parts
        .iter()
        .find(|(_, _, value)| literal::has_non_finite(value))
    {
        return Err(non_finite(part));
    }
    if literal::has_non_finite(&config.config) {
        return Err(non_finite("CONFIG"));
    }
    if !hover_speed.iter().all(|w| (*w as f32).is_finite()) {
        return Err(non_finite("HOVER_ROTOR_SPEED"));
    }
    if !problem
        .input_weights
        .iter()
        .all(|w| (*w as f32).is_finite())
    {
        return Err(non_finite("ALLOCATION_INPUT_WEIGHTS"));
    }
    let estimator = literal::Emit::emit(&spec.estimator);
    if literal::has_non_finite(&estimator) {
        return Err(non_finite("ESTIMATOR_CONFIG"));
    }
    let by_source = |kind: synth::spec::sensors::PositionSourceKind| {
        let sensors = a.sensors.resolve(1.0 / d.period(), Some(kind));
        let config = synth::estimation::config_for(&sensors, a.body.gravity).map_err(|e| {
            GenerateError::Constants {
                spec: name.clone(),
                reason: format!("estimator gains for {}: {e}", kind.as_str()),
            }
        })?;
        let tokens = literal::Emit::emit(&config);
        if literal::has_non_finite(&tokens) {
            return Err(non_finite(&format!("{}_ESTIMATOR_CONFIG", kind.as_str())));
        }
        Ok((kind, tokens))
    };
    let estimator_by_source = [
        by_source(synth::spec::sensors::PositionSourceKind::Gnss)?,
        by_source(synth::spec::sensors::PositionSourceKind::Mocap)?,
    ];
    let hover_throttle = a
        .rotors
        .iter()
        .zip(&hover_speed)
        .map(|(r, w)| r.esc.clamped_throttle(*w))
        .collect();
    let controllable_failures = analysis
        .failures
        .iter()
        .filter(|f| f.controllable)
        .map(|f| f.rotor)
        .collect();
    Ok(Facts {
        name: a.name.clone(),
        file_name: name,
        hash: sha256_hex(&spec.text),
        description: a.description.clone(),
        rotor_count: a.rotor_count(),
        mass_kg: a.body.mass,
        period_s: d.period(),
        attitude_divider: d.attitude_divider,
        position_divider: d.position_divider,
        input_weights: problem.input_weights.clone(),
        hover_speed,
        config,
        controller_size,
        controller_align,
        controller_state_bytes,
        rotors: a.rotors.clone(),
        controllable_failures,
        analysis,
        design: d.clone(),
        thresholds: spec
            .acceptance
            .as_ref()
            .map_or(synth::verify::Thresholds::DEFAULT, |acc| acc.thresholds),
        acceptance: spec.acceptance.clone(),
        hover_throttle,
        estimator,
        estimator_size: std::mem::size_of::<EstimatorSlot>().div_ceil(8) * 8,
        estimator_align: std::mem::align_of::<EstimatorSlot>(),
        estimator_by_source,
        sensors: spec.sensors,
        settings: settings.clone(),
    })
}

/// Formats emitted Rust: `syn` parses it (so a generator bug cannot emit invalid code) and
/// `prettyplease` prints it; the `@generated` line goes first.
pub fn rust_file(
    file: &str,
    header: &str,
    tokens: proc_macro2::TokenStream,
) -> Result<String, GenerateError> {
    let mut parsed = parse_rust(file, tokens)?;
    // `cargo fmt --all` reaches the generated crates (they are workspace members); skipping
    // every item keeps prettyplease's layout, so `generate --check` stays true after it.
    let skip: syn::Attribute = syn::parse_quote!(#[rustfmt::skip]);
    for item in &mut parsed.items {
        if let Some(attrs) = item_attrs(item) {
            attrs.push(skip.clone());
        }
    }
    Ok(format!("// {header}\n{}", prettyplease::unparse(&parsed)))
}

/// Emitted tokens as a Rust file; a generator bug that emits invalid Rust is an error here.
fn parse_rust(file: &str, tokens: proc_macro2::TokenStream) -> Result<syn::File, GenerateError> {
    syn::parse2(tokens).map_err(|e| GenerateError::Syntax {
        file: file.into(),
        reason: e.to_string(),
    })
}

fn item_attrs(item: &mut syn::Item) -> Option<&mut Vec<syn::Attribute>> {
    use syn::Item;
    Some(match item {
        Item::Const(i) => &mut i.attrs,
        Item::Enum(i) => &mut i.attrs,
        Item::Fn(i) => &mut i.attrs,
        Item::Impl(i) => &mut i.attrs,
        Item::Mod(i) => &mut i.attrs,
        Item::Static(i) => &mut i.attrs,
        Item::Struct(i) => &mut i.attrs,
        Item::Trait(i) => &mut i.attrs,
        Item::Type(i) => &mut i.attrs,
        Item::Use(i) => &mut i.attrs,
        _ => return None,
    })
}

/// Generates the crate for `spec` in memory.
pub fn generate(
    spec: &synth::DesignedSpec,
    settings: &GenerateSettings,
) -> Result<GeneratedCrate, GenerateError> {
    let f = facts(spec, settings)?;
    let header = f.header();
    let mut files = BTreeMap::new();
    files.insert(
        "src/lib.rs".to_string(),
        rust_file("src/lib.rs", &header, library::lib_rs(&f))?,
    );
    files.insert(
        "tests/closed_loop.rs".to_string(),
        rust_file("tests/closed_loop.rs", &header, tests_rs::closed_loop(&f))?,
    );
    files.insert("Cargo.toml".to_string(), text::cargo_toml(&f)?);
    files.insert("README.md".to_string(), text::readme(&f)?);
    files.insert(
        "ffi/src/lib.rs".to_string(),
        rust_file("ffi/src/lib.rs", &header, ffi::lib_rs(&f))?,
    );
    files.insert(
        "ffi/tests/c_abi.rs".to_string(),
        rust_file("ffi/tests/c_abi.rs", &header, ffi::c_abi_test(&f))?,
    );
    files.insert("ffi/Cargo.toml".to_string(), text::ffi_cargo_toml(&f)?);
    files.insert(format!("ffi/include/{}.h", f.name), text::ffi_header(&f)?);
    files.insert("ffi/tests/c_abi.c".to_string(), text::ffi_test_c(&f)?);
    // The tests fly the model of exactly this spec; a copy keeps the crate self-contained.
    files.insert(
        "spec.toml".to_string(),
        format!("# {header}\n{}", spec.text),
    );
    Ok(GeneratedCrate {
        name: f.name.clone(),
        files,
    })
}

/// The controller of `spec` as the body of a module: the items of the crate's `src/lib.rs`
/// without its crate-level attributes (`#![no_std]`, lints, crate docs), for a `build.rs` to
/// write into `OUT_DIR` and a crate to `include!` (prost-build's shape). The including crate
/// depends on `rotorgen-runtime` of [`rotorgen_runtime::VERSION`] (the module asserts it).
///
/// ```no_run
/// // build.rs
/// let path = std::path::Path::new("quad_x.toml");
/// // The design `rotorgen generate` emits (searched to its acceptance criteria).
/// let spec = synth::load_accepted(path, &synth::verify::Thresholds::DEFAULT).expect("spec");
/// let source = rotorgen_generate::module_source(&spec).expect("generates");
/// let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
/// std::fs::write(out.join("quad_x.rs"), source).expect("written");
/// // src/lib.rs: pub mod quad_x { include!(concat!(env!("OUT_DIR"), "/quad_x.rs")); }
/// ```
pub fn module_source(spec: &synth::DesignedSpec) -> Result<String, GenerateError> {
    let f = facts(spec, &GenerateSettings::default())?;
    let mut parsed = parse_rust("module", library::lib_rs(&f))?;
    parsed.attrs.clear();
    Ok(format!(
        "// {}
{}",
        f.header(),
        prettyplease::unparse(&parsed)
    ))
}
