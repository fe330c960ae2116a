//! The airframe spec: the TOML file a user writes, and the resolved [`Airframe`] the maths works on.
//!
//! Parsing walks the span-annotated TOML tree by hand rather than through `serde` derive so that
//! every problem in a file is reported at once, each with its own position, instead of stopping at
//! the first. Everything downstream sees only the resolved, validated [`Airframe`] in SI units.

pub mod acceptance;
pub mod aero;
pub mod bounds;
mod diagnostic;
mod parse;
pub mod read;
pub mod sensors;

use std::ops::Range;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

pub use diagnostic::{Diagnostic, Severity, line_column};

/// Largest spec file accepted, in bytes. A hand-written airframe is a few kilobytes; anything
/// larger is almost certainly the wrong file.
pub const MAX_SPEC_BYTES: u64 = 1024 * 1024;

/// Most rotors an airframe may have: failure masks are `u32` bit sets.
pub const MAX_ROTORS: usize = 32;

/// Standard gravity, m/s^2, used when `body.gravity` is absent.
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Direction a rotor turns, seen from the side its thrust points to (from above when upright).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spin {
    /// Counter-clockwise: reaction torque yaws the body clockwise (positive FRD yaw).
    Ccw,
    /// Clockwise: reaction torque yaws the body counter-clockwise.
    Cw,
}

impl Spin {
    /// `s_i` of `../shared/conventions.md`: +1 for ccw, -1 for cw.
    pub fn sign(self) -> f64 {
        match self {
            Spin::Ccw => 1.0,
            Spin::Cw => -1.0,
        }
    }

    /// The spelling used in spec files.
    pub fn as_str(self) -> &'static str {
        match self {
            Spin::Ccw => "ccw",
            Spin::Cw => "cw",
        }
    }
}

/// Rigid-body properties of the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Mass, kg.
    pub mass: f64,
    /// Inertia tensor about the centre of gravity in body FRD, kg m^2 (symmetric positive definite).
    pub inertia: Matrix3<f64>,
    /// Gravitational acceleration, m/s^2.
    pub gravity: f64,
    /// Linear drag along body x, y, z, N/(m/s).
    pub drag: Vector3<f64>,
}

impl Body {
    /// Weight, N.
    pub fn weight(&self) -> f64 {
        self.mass * self.gravity
    }
}

/// Where a rotor was declared in the spec.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotorOrigin {
    /// The `index`-th (0-based) rotor of the `[layout]` section.
    Layout {
        /// 0-based position within the layout.
        index: usize,
    },
    /// The `index`-th (0-based) `[[rotor]]` table.
    Explicit {
        /// 0-based position among the `[[rotor]]` tables.
        index: usize,
    },
}

/// One rotor, with every inherited default filled in.
#[derive(Debug, Clone, PartialEq)]
pub struct Rotor {
    /// Hub position relative to the centre of gravity, body FRD, m.
    pub position: Vector3<f64>,
    /// Unit thrust direction, body FRD (`[0, 0, -1]` is straight up).
    pub axis: Vector3<f64>,
    /// Spin direction.
    pub spin: Spin,
    /// Thrust coefficient, N/(rad/s)^2.
    pub ct: f64,
    /// Reaction-torque coefficient, N m/(rad/s)^2.
    pub cm: f64,
    /// Idle speed, rad/s.
    pub omega_min: f64,
    /// Maximum speed, rad/s.
    pub omega_max: f64,
    /// First-order motor time constant, s.
    pub time_constant: f64,
    /// Rotor and propeller inertia about the spin axis, kg m^2 (0 when not given).
    pub inertia: f64,
    /// Largest rate of change of speed, rad/s^2: the spec's `max_acceleration`, or
    /// `(omega_max - omega_min) / time_constant` (the initial slope of a first-order motor's
    /// full-range step) when not given.
    pub max_acceleration: f64,
    /// ESC throttle map (seed 000's open-loop motor model).
    pub esc: Esc,
    /// This rotor's own `rotor_drag` from its `[[rotor]]` table, N/(rad/s)/(m/s), overriding
    /// `aero.rotor_drag` (`None`: the `[aero]` value; see [`Airframe::rotor_drag`]).
    pub rotor_drag: Option<f64>,
    /// Where the rotor came from in the file.
    pub origin: RotorOrigin,
    /// Bytes of the spec that declared this rotor, for diagnostics.
    pub span: Range<usize>,
}

/// Open-loop ESC model: throttle `sigma = a w + b` makes speed `w` in steady state (seed 000's
/// `w = C_R sigma + w_b`, so `a = 1 / C_R`, `b = -w_b / C_R`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esc {
    /// Throttle per rad/s.
    pub a: f64,
    /// Throttle at zero speed.
    pub b: f64,
}

impl Esc {
    /// The throttle command (0 to 1) for `omega` rad/s: [`Esc::throttle`] clamped, as the
    /// runtime's `MotorMap::throttle` computes it in f32 from the same coefficients.
    pub fn clamped_throttle(&self, omega: f64) -> f64 {
        self.throttle(omega).clamp(0.0, 1.0)
    }

    /// The default when a spec gives no `esc`: throttle proportional to speed, full throttle at
    /// `omega_max` (`a = 1 / omega_max`, `b = 0`).
    pub fn linear_to(omega_max: f64) -> Self {
        Self {
            a: 1.0 / omega_max,
            b: 0.0,
        }
    }

    /// Throttle for speed `w` (rad/s), unclipped.
    pub fn throttle(&self, w: f64) -> f64 {
        self.a * w + self.b
    }
}

impl Rotor {
    /// Lower bound of the allocation variable `u = w^2`, rad^2/s^2.
    pub fn u_min(&self) -> f64 {
        self.omega_min * self.omega_min
    }

    /// Upper bound of the allocation variable `u = w^2`, rad^2/s^2.
    pub fn u_max(&self) -> f64 {
        self.omega_max * self.omega_max
    }
}

/// Byte spans of the parts of a spec that whole-airframe checks point at.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SectionSpans {
    /// The `[body]` table.
    pub body: Range<usize>,
    /// The `body.mass` value.
    pub mass: Range<usize>,
    /// The `[layout]` table, when present.
    pub layout: Option<Range<usize>>,
    /// The `[allocation]` table, when present.
    pub allocation: Option<Range<usize>>,
    /// The `[sensors]` table, when present.
    pub sensors: Option<Range<usize>>,
    /// The `[aero]` table, when present.
    pub aero: Option<Range<usize>>,
    /// Every value the spec writes, by its dotted path (`body.inertia`, `control.rate_hz`,
    /// `rotor_defaults.time_constant`, `rotor[2].ct` with 1-based table numbers): where a
    /// whole-airframe refusal that names a field points.
    pub values: std::collections::BTreeMap<String, Range<usize>>,
}

/// A parsed and field-validated airframe, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Airframe {
    /// Identifier `[a-z][a-z0-9_]{0,47}`; names the generated crate.
    pub name: String,
    /// Free text.
    pub description: Option<String>,
    /// Rigid body.
    pub body: Body,
    /// Rotors, numbered from 1 in this order: layout rotors, then `[[rotor]]` tables in file order.
    pub rotors: Vec<Rotor>,
    /// The `[allocation]` section (all optional).
    pub allocation: AllocationSpec,
    /// The `[control]` section (all optional).
    pub control: ControlSpec,
    /// The `[sensors]` section (all optional).
    pub sensors: sensors::SensorsSpec,
    /// The `[aero]` section (all optional, all 0 when absent).
    pub aero: aero::AeroSpec,
    /// The acceptance criteria judged at the spec's own value (`[acceptance]`).
    pub acceptance: acceptance::AcceptanceSpec,
    /// Where the sections are, for diagnostics.
    pub spans: SectionSpans,
}

/// The optional `[allocation]` section: overrides of the allocator's defaults.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AllocationSpec {
    /// Priority per wrench axis (Fx, Fy, Fz, Mx, My, Mz) after normalisation, `>= 0`.
    pub priority: [Option<f64>; 6],
    /// Weight `gamma` of the preference term, `> 0`.
    pub regularization: Option<f64>,
}

/// A value from the spec with the bytes it was written at, for diagnostics raised later.
#[derive(Debug, Clone, PartialEq)]
pub struct Located<T> {
    /// The value, in SI units.
    pub value: T,
    /// Bytes of the spec it came from.
    pub span: Range<usize>,
}

/// Which attitude law the controller runs (`control.attitude`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AttitudeLawChoice {
    /// Seed 000's rotation-matrix law (`"geometric"`, the default).
    #[default]
    Geometric,
    /// Z-Y-X Euler-angle cascade (`"euler"`).
    Euler,
}

/// How gains are computed (`control.synthesis`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Synthesis {
    /// Successive loop closure from bandwidth targets (`"cascade"`, the default).
    #[default]
    Cascade,
    /// Discrete LQR on the linearised hover model (`"lqr"`).
    Lqr,
    /// Seed 004's sliding-surface PID and backstepping attitude law (`"backstepping"`).
    Backstepping,
    /// Seed 001's per-axis PIDs on position and Euler angles (`"euler_pid"`).
    EulerPid,
    /// Seed 003's Takagi-Sugeno-Kang fuzzy controllers on position and Euler angles
    /// (`"fuzzy"`).
    Fuzzy,
}

impl Synthesis {
    /// Every method, in the order of [`Synthesis::NAMES`].
    pub const ALL: [Synthesis; 5] = [
        Self::Cascade,
        Self::Lqr,
        Self::Backstepping,
        Self::Fuzzy,
        Self::EulerPid,
    ];
    /// The spellings of [`Synthesis::ALL`].
    pub const NAMES: [&'static str; 5] = ["cascade", "lqr", "backstepping", "fuzzy", "euler_pid"];

    /// The spec's spelling.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cascade => "cascade",
            Self::Lqr => "lqr",
            Self::Backstepping => "backstepping",
            Self::EulerPid => "euler_pid",
            Self::Fuzzy => "fuzzy",
        }
    }
}

/// Which disturbance observers the controller runs (`control.disturbance_observer`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DisturbanceObserverChoice {
    /// None (`"off"`).
    Off,
    /// On the body rates only (`"rate"`).
    Rate,
    /// On the body rates and on the velocity (`"full"`).
    Full,
}

impl DisturbanceObserverChoice {
    /// Every choice, in the order of [`DisturbanceObserverChoice::NAMES`].
    pub const ALL: [DisturbanceObserverChoice; 3] = [Self::Off, Self::Rate, Self::Full];
    /// The spellings of [`DisturbanceObserverChoice::ALL`].
    pub const NAMES: [&'static str; 3] = ["off", "rate", "full"];

    /// The spec's spelling.
    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Rate => "rate",
            Self::Full => "full",
        }
    }

    /// Whether the rate-loop observer runs.
    pub fn rate(self) -> bool {
        matches!(self, Self::Rate | Self::Full)
    }

    /// Whether the velocity-loop observer runs.
    pub fn velocity(self) -> bool {
        matches!(self, Self::Full)
    }
}

/// The optional `[control]` section. Absent fields get defaults derived from the airframe
/// (see `synth::control`).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSpec {
    /// Rate-loop (base) frequency, Hz (`rate_hz`).
    pub rate_hz: Option<Located<f64>>,
    /// Attitude-loop frequency, Hz, dividing `rate_hz` (`attitude_hz`).
    pub attitude_hz: Option<Located<f64>>,
    /// Position-loop frequency, Hz, dividing `rate_hz` (`position_hz`).
    pub position_hz: Option<Located<f64>>,
    /// Largest commanded tilt, rad (`max_tilt_deg`).
    pub max_tilt: Option<Located<f64>>,
    /// Largest commanded roll/pitch rate, rad/s (`max_rate_dps`).
    pub max_rate: Option<Located<f64>>,
    /// Largest commanded speed, m/s (`max_speed`).
    pub max_speed: Option<Located<f64>>,
    /// Largest commanded acceleration, m/s^2 (`max_accel`).
    pub max_accel: Option<Located<f64>>,
    /// Rate-loop crossover target, Hz (`rate_bandwidth_hz`).
    pub rate_bandwidth_hz: Option<Located<f64>>,
    /// Attitude-loop crossover target, Hz (`attitude_bandwidth_hz`).
    pub attitude_bandwidth_hz: Option<Located<f64>>,
    /// Velocity-loop crossover target, Hz (`velocity_bandwidth_hz`).
    pub velocity_bandwidth_hz: Option<Located<f64>>,
    /// Position-loop crossover target, Hz (`position_bandwidth_hz`).
    pub position_bandwidth_hz: Option<Located<f64>>,
    /// Attitude law.
    pub attitude: AttitudeLawChoice,
    /// Gain synthesis method.
    pub synthesis: Synthesis,
    /// Whether the spec names the method (`synthesis = ...`). Left out, the acceptance search
    /// may design the LQR law where no cascade tuning passes (`synth::acceptance`); named, the
    /// method is kept.
    pub synthesis_given: bool,
    /// The firmware measures rotor speed: close a speed PI around the ESC map
    /// (`rotor_speed_feedback`).
    pub rotor_speed_feedback: bool,
    /// Disturbance observers (`disturbance_observer`; `None`: the default,
    /// `synth::control::DEFAULT_DISTURBANCE_OBSERVER`).
    pub disturbance_observer: Option<DisturbanceObserverChoice>,
    /// Cancel the drag the spec models on the reference velocity and explain it in the
    /// velocity observer's model (`drag_feedforward`, default true).
    pub drag_feedforward: bool,
    /// The `[control]` table, when present.
    pub span: Option<Range<usize>>,
}

impl Default for ControlSpec {
    /// Every field absent: the defaults `synth::control` derives, drag feedforward on.
    fn default() -> Self {
        Self {
            rate_hz: None,
            attitude_hz: None,
            position_hz: None,
            max_tilt: None,
            max_rate: None,
            max_speed: None,
            max_accel: None,
            rate_bandwidth_hz: None,
            attitude_bandwidth_hz: None,
            velocity_bandwidth_hz: None,
            position_bandwidth_hz: None,
            attitude: AttitudeLawChoice::default(),
            synthesis: Synthesis::default(),
            synthesis_given: false,
            rotor_speed_feedback: false,
            disturbance_observer: None,
            drag_feedforward: true,
            span: None,
        }
    }
}

impl Airframe {
    /// The bytes that declare the rotors (the `[layout]` table, else the first rotor), where a
    /// problem of the rotors as a whole is reported.
    pub fn rotors_span(&self) -> Range<usize> {
        self.spans
            .layout
            .clone()
            .or_else(|| self.rotors.first().map(|r| r.span.clone()))
            .unwrap_or(0..0)
    }

    /// Number of rotors.
    pub fn rotor_count(&self) -> usize {
        self.rotors.len()
    }

    /// Rotor `i`'s drag coefficient, N/(rad/s)/(m/s): its own `rotor_drag`, else `[aero]`'s.
    pub fn rotor_drag(&self, i: usize) -> f64 {
        self.rotors
            .get(i)
            .and_then(|r| r.rotor_drag)
            .unwrap_or(self.aero.rotor_drag)
    }
}

/// A spec read from a file, with the text kept for rendering diagnostics.
#[derive(Debug, Clone)]
pub struct LoadedSpec {
    /// Path as given by the caller.
    pub path: PathBuf,
    /// The file's text.
    pub text: String,
    /// The resolved airframe.
    pub airframe: Airframe,
    /// Warnings found while parsing and checking.
    pub warnings: Vec<Diagnostic>,
}

/// The `max_acceleration` a rotor gets when its spec gives none, rad/s^2: the initial slope
/// of a first-order motor's full-range step, `(omega_max - omega_min) / time_constant`.
pub fn default_max_acceleration(omega_min: f64, omega_max: f64, time_constant: f64) -> f64 {
    (omega_max - omega_min) / time_constant
}

/// Why a spec could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// The file could not be read.
    #[error("{}: cannot read the spec: {source}", path.display())]
    Read {
        /// File the user named.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file is larger than [`MAX_SPEC_BYTES`] (found while reading, which stops there).
    #[error("{}: the spec is larger than 1 MiB, expected at most {MAX_SPEC_BYTES} bytes", path.display())]
    TooLarge {
        /// File the user named.
        path: PathBuf,
    },
    /// The path is a directory, device, FIFO or socket.
    #[error("{}: cannot read the spec: it is {kind}, expected a regular file", path.display())]
    NotAFile {
        /// File the user named.
        path: PathBuf,
        /// What it is instead.
        kind: &'static str,
    },
    /// The file is not UTF-8 text.
    #[error("{}:{line}:{column}: the spec is not valid UTF-8 text (byte {offset})", path.display())]
    NotUtf8 {
        /// File the user named.
        path: PathBuf,
        /// Byte offset of the first invalid sequence.
        offset: usize,
        /// 1-based line of that byte.
        line: usize,
        /// 1-based column (in characters) of that byte.
        column: usize,
    },
    /// The file parsed but has problems; every one found is listed, errors and warnings.
    #[error("{}: {} problem(s) in the spec", path.display(), diagnostics.iter().filter(|d| d.is_error()).count())]
    Invalid {
        /// File the user named.
        path: PathBuf,
        /// The file's text, for rendering.
        text: String,
        /// Problems, sorted by position, errors and warnings together.
        diagnostics: Vec<Diagnostic>,
    },
}

impl SpecError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            SpecError::Read { path, .. }
            | SpecError::TooLarge { path, .. }
            | SpecError::NotAFile { path, .. }
            | SpecError::NotUtf8 { path, .. }
            | SpecError::Invalid { path, .. } => path,
        }
    }
}

/// Parses and field-validates spec text. On success returns the airframe and any warnings; on
/// failure every diagnostic found (errors and warnings), sorted by position.
///
/// This checks fields and geometry only; [`crate::validate::check_physics`] adds the checks that
/// need the effectiveness matrix, and `synth::load` runs both.
pub fn parse(text: &str) -> Result<(Airframe, Vec<Diagnostic>), Vec<Diagnostic>> {
    parse::parse(text)
}

/// Whether `path` names a spec field as diagnostics spell it: a top-level field or table
/// (`aero`), or `table.key` (`control.max_tilt_deg`, `rotor_defaults.time_constant`).
pub fn is_field(path: &str) -> bool {
    parse::is_field(path)
}

/// Every field name a spec may hold, in any of its tables, sorted.
pub fn field_names() -> Vec<&'static str> {
    parse::field_names()
}
