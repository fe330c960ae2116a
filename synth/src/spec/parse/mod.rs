//! Walks the span-annotated TOML tree, checking every field and collecting every problem: the
//! section parsers (document, body, rotors, layout, allocation, control), on the primitives of
//! `walker`.

use std::ops::Range;

use nalgebra::{Matrix3, Vector3};
use toml::de::{DeTable, DeValue};

use super::bounds::{self, Bound};
use super::{
    Airframe, AllocationSpec, AttitudeLawChoice, Body, ControlSpec, Diagnostic,
    DisturbanceObserverChoice, Esc, Located, MAX_ROTORS, Rotor, RotorOrigin, STANDARD_GRAVITY,
    SectionSpans, Spin, Synthesis,
};

mod acceptance;
mod aero;
mod sensors;
mod walker;

use walker::{
    At, Given, Value, Walker, get, join, ordinal, type_name, unclosed_bracket_before, written,
};

const TOP_FIELDS: &[&str] = &[
    "name",
    "description",
    "body",
    "rotor_defaults",
    "layout",
    "rotor",
    "allocation",
    "control",
    "sensors",
    "aero",
    "acceptance",
];
const BODY_FIELDS: &[&str] = &["mass", "inertia", "gravity", "drag"];
const PARAM_FIELDS: &[&str] = &[
    "ct",
    "cm",
    "omega_min",
    "omega_max",
    "time_constant",
    "inertia",
    "max_acceleration",
    "esc",
];
const ESC_FIELDS: &[&str] = &["a", "b"];
const ALLOCATION_FIELDS: &[&str] = &["priority", "regularization"];
const CONTROL_FIELDS: &[&str] = &[
    "rate_hz",
    "attitude_hz",
    "position_hz",
    "max_tilt_deg",
    "max_rate_dps",
    "max_speed",
    "max_accel",
    "rate_bandwidth_hz",
    "attitude_bandwidth_hz",
    "velocity_bandwidth_hz",
    "position_bandwidth_hz",
    "attitude",
    "synthesis",
    "rotor_speed_feedback",
    "disturbance_observer",
    "drag_feedforward",
];
const PRIORITY_FIELDS: &[&str] = &["fx", "fy", "fz", "mx", "my", "mz"];
const LAYOUT_FIELDS: &[&str] = &["count", "radius", "first_angle_deg", "spin", "z"];
const ROTOR_GEOMETRY_FIELDS: &[&str] = &["position", "axis", "spin"];

/// Every field name a spec may hold, in any table (for tools that write or mutate specs).
pub(super) fn field_names() -> Vec<&'static str> {
    let mut all: Vec<&'static str> = [
        TOP_FIELDS,
        BODY_FIELDS,
        PARAM_FIELDS,
        ESC_FIELDS,
        ALLOCATION_FIELDS,
        CONTROL_FIELDS,
        PRIORITY_FIELDS,
        LAYOUT_FIELDS,
        ROTOR_GEOMETRY_FIELDS,
        sensors::SENSORS_FIELDS,
        aero::AERO_FIELDS,
        super::acceptance::CRITERIA,
    ]
    .concat();
    all.sort_unstable();
    all.dedup();
    all
}

/// Whether `path` names a field as diagnostics spell it: a top-level field or table (`aero`),
/// or `table.key` with `key` one of that table's fields (`control.max_tilt_deg`).
pub(super) fn is_field(path: &str) -> bool {
    let Some((table, key)) = path.split_once('.') else {
        return TOP_FIELDS.contains(&path);
    };
    let keys: &[&str] = match table {
        "body" => BODY_FIELDS,
        "rotor_defaults" => PARAM_FIELDS,
        "rotor" => return PARAM_FIELDS.contains(&key) || ROTOR_GEOMETRY_FIELDS.contains(&key),
        "layout" => LAYOUT_FIELDS,
        "control" => CONTROL_FIELDS,
        "allocation" => ALLOCATION_FIELDS,
        "sensors" => sensors::SENSORS_FIELDS,
        "aero" => aero::AERO_FIELDS,
        _ => return false,
    };
    keys.contains(&key)
}

/// Longest accepted `name`, in characters.
const MAX_NAME_LEN: usize = 48;

/// Two rotors closer than this (m) with parallel axes are the same rotor declared twice.
const SAME_POINT_M: f64 = 1e-6;

/// Rust keywords (strict, reserved and 2018+), which cannot name a crate.
/// Names a generated crate cannot take: built-in crates and the crates it depends on.
const RESERVED_CRATE_NAMES: &[&str] = &[
    "alloc",
    "codegen",
    "core",
    "libm",
    "proc_macro",
    "rotorgen",
    "rotorgen_runtime",
    "std",
    "synth",
    "test",
];

const RUST_KEYWORDS: &[&str] = &[
    "abstract", "as", "async", "await", "become", "box", "break", "const", "continue", "crate",
    "do", "dyn", "else", "enum", "extern", "false", "final", "fn", "for", "gen", "if", "impl",
    "in", "let", "loop", "macro", "match", "mod", "move", "mut", "override", "priv", "pub", "ref",
    "return", "self", "static", "struct", "super", "trait", "true", "try", "type", "typeof",
    "unsafe", "unsized", "use", "virtual", "where", "while", "yield",
];

pub(super) fn parse(text: &str) -> Result<(Airframe, Vec<Diagnostic>), Vec<Diagnostic>> {
    let (document, syntax_errors) = DeTable::parse_recoverable(text);
    // Error recovery after a syntax error mostly produces echoes of the first one (an unclosed
    // array turns every later line into "missing comma"), so only the first is reported in full.
    if let Some(first) = syntax_errors.first() {
        let more = syntax_errors.len() - 1;
        let tail = if more > 0 {
            format!(" ({more} more syntax error(s) follow, most likely caused by this one)")
        } else {
            String::new()
        };
        let span = first.span().unwrap_or(0..0);
        let mut out = vec![Diagnostic::error(
            "(syntax)",
            span.clone(),
            format!(
                "TOML syntax error: {}{tail}",
                first.message().trim_end().replace('\n', "; ")
            ),
        )];
        // A `]` left out is found only where the next line starts ("missing comma"): point at
        // the bracket that was never closed as well.
        if let Some(open) = unclosed_bracket_before(text, span.start) {
            out.push(Diagnostic::error(
                "(syntax)",
                open..open + 1,
                "TOML syntax error: this `[` is never closed, expected `]` before the line the error above points at".to_string(),
            ));
        }
        return Err(out);
    }
    let mut walker = Walker::default();
    let airframe = walker.document(document.get_ref());
    let diagnostics = sorted(without_echoes(walker.diagnostics, &walker.typos));
    match airframe {
        Some(airframe) if !diagnostics.iter().any(Diagnostic::is_error) => {
            Ok((airframe, diagnostics))
        }
        _ => Err(diagnostics),
    }
}

/// Drops the errors a misspelt field causes (the field it meant is then "missing", and so is
/// every rotor parameter a misspelt `[rotor_defaults]` held) and says how many on the typo.
fn without_echoes(diagnostics: Vec<Diagnostic>, typos: &[(String, String)]) -> Vec<Diagnostic> {
    let caused_by = |d: &Diagnostic, meant: &str| -> bool {
        if !d.is_error() {
            return false;
        }
        let missing = d.message.starts_with("missing") || d.message.contains(": missing");
        let under = d.field == meant || d.field.starts_with(&format!("{meant}."));
        // A rotor table's parameter that it could have taken from [rotor_defaults].
        let from_defaults = meant.starts_with("rotor_defaults")
            && d.field.starts_with("rotor[")
            && d.message.contains("[rotor_defaults]")
            && (meant == "rotor_defaults"
                || d.field.rsplit('.').next() == meant.rsplit('.').next());
        let no_rotors = (meant == "layout" || meant == "rotor") && d.field == "rotor";
        (missing && (under || from_defaults)) || (no_rotors && d.message.contains("no rotors:"))
    };
    let mut echoes = vec![0usize; typos.len()];
    let mut kept: Vec<Diagnostic> = Vec::with_capacity(diagnostics.len());
    for d in diagnostics {
        match typos.iter().position(|(_, meant)| caused_by(&d, meant)) {
            Some(t) => echoes[t] += 1,
            None => kept.push(d),
        }
    }
    for ((typo, _), n) in typos.iter().zip(echoes) {
        if n == 0 {
            continue;
        }
        if let Some(d) = kept
            .iter_mut()
            .find(|d| &d.field == typo && d.message.contains("unknown field"))
        {
            let what = if n == 1 {
                "1 error that follows".to_string()
            } else {
                format!("{n} errors that follow")
            };
            d.message
                .push_str(&format!(" (and {what} from it, not shown)"));
        }
    }
    kept
}

fn sorted(mut diagnostics: Vec<Diagnostic>) -> Vec<Diagnostic> {
    diagnostics.sort_by(|a, b| {
        (a.span.start, a.severity, &a.field).cmp(&(b.span.start, b.severity, &b.field))
    });
    diagnostics.dedup();
    diagnostics
}

/// Per-rotor parameters as written in one table (`[rotor_defaults]` or one `[[rotor]]`).
#[derive(Debug, Default, Clone, Copy)]
struct Params {
    ct: Given,
    cm: Given,
    omega_min: Given,
    omega_max: Given,
    time_constant: Given,
    inertia: Given,
    max_acceleration: Given,
    esc_a: Given,
    esc_b: Given,
}

impl Params {
    fn or(self, defaults: Params) -> Params {
        Params {
            ct: self.ct.or(defaults.ct),
            cm: self.cm.or(defaults.cm),
            omega_min: self.omega_min.or(defaults.omega_min),
            omega_max: self.omega_max.or(defaults.omega_max),
            time_constant: self.time_constant.or(defaults.time_constant),
            inertia: self.inertia.or(defaults.inertia),
            max_acceleration: self.max_acceleration.or(defaults.max_acceleration),
            esc_a: self.esc_a.or(defaults.esc_a),
            esc_b: self.esc_b.or(defaults.esc_b),
        }
    }

    /// The required parameters, by name.
    fn required(&self) -> [(&'static str, Given); 5] {
        [
            ("ct", self.ct),
            ("cm", self.cm),
            ("omega_min", self.omega_min),
            ("omega_max", self.omega_max),
            ("time_constant", self.time_constant),
        ]
    }
}

/// A rotor's geometry before its parameters are merged with the defaults.
struct Placed {
    position: Vector3<f64>,
    axis: Vector3<f64>,
    spin: Spin,
    /// The `[[rotor]]` table's own `rotor_drag`, N/(rad/s)/(m/s).
    rotor_drag: Option<f64>,
    origin: RotorOrigin,
    span: Range<usize>,
    own: Params,
}

/// The principal moments of a finite symmetric tensor, ascending (capped iteration).
fn principal_moments(m: &Matrix3<f64>) -> Option<[f64; 3]> {
    let d = nalgebra::DMatrix::from_fn(3, 3, |r, c| m[(r, c)]);
    let e = crate::numerics::symmetric_eigenvalues(&d)?;
    let mut out = [e[0], e[1], e[2]];
    out.sort_by(f64::total_cmp);
    Some(out)
}

impl Walker {
    fn document(&mut self, doc: &DeTable<'_>) -> Option<Airframe> {
        self.known_keys(doc, "", TOP_FIELDS);
        let whole = 0..0;

        let name = match get(doc, "name") {
            Some(v) => self.string("name", v).and_then(|n| self.name(n, v.span())),
            None => {
                self.error(
                    "name",
                    whole.clone(),
                    "missing required field: expected `name = \"my_frame\"` at the top of the file"
                        .into(),
                );
                None
            }
        };
        let description = get(doc, "description")
            .and_then(|v| self.string("description", v))
            .map(str::to_string);

        let body = match get(doc, "body") {
            Some(v) => self
                .table("body", v)
                .and_then(|t| self.body(t, v.span()))
                .map(|b| (b, v.span())),
            None => {
                self.error(
                    "body",
                    whole.clone(),
                    "missing required section: expected a [body] table with `mass` and `inertia`"
                        .into(),
                );
                None
            }
        };

        let defaults = match get(doc, "rotor_defaults") {
            Some(v) => self
                .table("rotor_defaults", v)
                .map(|t| {
                    self.known_keys(t, "rotor_defaults", PARAM_FIELDS);
                    self.params(t, "rotor_defaults")
                })
                .unwrap_or_default(),
            None => Params::default(),
        };
        self.check_speed_range(&defaults, "rotor_defaults");

        let mut placed = Vec::new();
        let layout_span = match get(doc, "layout") {
            Some(v) => {
                if let Some(t) = self.table("layout", v) {
                    placed.extend(self.layout(t, v.span()));
                }
                Some(v.span())
            }
            None => None,
        };
        if let Some(v) = get(doc, "rotor") {
            self.explicit_rotors(v, &mut placed);
        }

        // Without this guard a broken [layout] would also be reported as "no rotors".
        let rotor_sections_broken = self
            .diagnostics
            .iter()
            .any(|d| d.field.starts_with("layout") || d.field.starts_with("rotor["));
        if placed.is_empty() && !rotor_sections_broken {
            self.error(
                "rotor",
                0..0,
                "no rotors: expected a [layout] section or at least one [[rotor]] table".into(),
            );
        }
        if placed.len() > MAX_ROTORS {
            let span = placed.get(MAX_ROTORS).map_or(0..0, |p| p.span.clone());
            self.error(
                "rotor",
                span,
                format!(
                    "found {} rotors, expected at most {MAX_ROTORS} (failure masks are 32-bit)",
                    placed.len()
                ),
            );
        }

        let largest_moment = body
            .as_ref()
            .and_then(|((b, _), _)| principal_moments(&b.inertia))
            .map(|m| m[2]);
        let rotors = self.resolve(placed, defaults, layout_span.clone(), largest_moment);
        self.geometry(&rotors);
        let allocation = match get(doc, "allocation") {
            Some(v) => self
                .table("allocation", v)
                .map(|t| self.allocation(t))
                .unwrap_or_default(),
            None => AllocationSpec::default(),
        };

        let control = match get(doc, "control") {
            Some(v) => self
                .table("control", v)
                .map(|t| self.control(t, v.span()))
                .unwrap_or_default(),
            None => ControlSpec::default(),
        };
        let sensors = match get(doc, "sensors") {
            Some(v) => self
                .table("sensors", v)
                .map(|t| self.sensors(t))
                .unwrap_or_default(),
            None => super::sensors::SensorsSpec::default(),
        };
        let mass = body.as_ref().map(|((b, _), _)| b.mass);
        let aero = match get(doc, "aero") {
            Some(v) => self
                .table("aero", v)
                .map(|t| self.aero(t, mass))
                .unwrap_or_default(),
            None => super::aero::AeroSpec::NONE,
        };
        let acceptance = match get(doc, "acceptance") {
            Some(v) => self
                .table("acceptance", v)
                .map(|t| self.acceptance(t))
                .unwrap_or_default(),
            None => super::acceptance::AcceptanceSpec::default(),
        };

        let (body, body_span) = body?;
        let name = name?;
        let rotors = rotors?;
        Some(Airframe {
            name,
            description,
            spans: SectionSpans {
                body: body_span,
                mass: body.1.clone(),
                layout: layout_span,
                allocation: get(doc, "allocation").map(|v| v.span()),
                sensors: get(doc, "sensors").map(|v| v.span()),
                aero: get(doc, "aero").map(|v| v.span()),
                values: walker::written_values(doc),
            },
            body: body.0,
            rotors,
            allocation,
            control,
            sensors,
            aero,
            acceptance,
        })
    }

    fn allocation(&mut self, t: &DeTable<'_>) -> AllocationSpec {
        self.known_keys(t, "allocation", ALLOCATION_FIELDS);
        let mut spec = AllocationSpec::default();
        if let Some(v) = get(t, "priority")
            && let Some(p) = self.table("allocation.priority", v)
        {
            self.known_keys(p, "allocation.priority", PRIORITY_FIELDS);
            for (slot, key) in spec.priority.iter_mut().zip(PRIORITY_FIELDS) {
                if let Some(v) = get(p, key) {
                    let field = format!("allocation.priority.{key}");
                    *slot = self.number(&field, v).and_then(|x| {
                        if x == 0.0 || bounds::PRIORITY.contains(x) {
                            Some(x)
                        } else {
                            self.error(
                                &field,
                                v.span(),
                                format!(
                                    "found {}, expected {}",
                                    written(v, x),
                                    bounds::PRIORITY.expected()
                                ),
                            );
                            None
                        }
                    });
                }
            }
        }
        if let Some(v) = get(t, "priority")
            && spec.priority.iter().all(|p| *p == Some(0.0))
        {
            self.error(
                "allocation.priority",
                v.span(),
                "found every axis at priority 0, expected at least one wrench axis with a priority > 0 (the allocator would have nothing to allocate)".into(),
            );
        }
        if let Some(v) = get(t, "regularization") {
            spec.regularization =
                self.bounded("allocation.regularization", v, &bounds::REGULARIZATION);
        }
        spec
    }

    fn control(&mut self, t: &DeTable<'_>, span: Range<usize>) -> ControlSpec {
        self.known_keys(t, "control", CONTROL_FIELDS);
        let mut number = |key: &str, ok: &dyn Fn(f64) -> bool, expected: &str, scale: f64| {
            let v = get(t, key)?;
            let field = format!("control.{key}");
            let x = self.number(&field, v)?;
            if !ok(x) {
                self.error(
                    &field,
                    v.span(),
                    format!("found {}, expected {expected}", written(v, x)),
                );
                return None;
            }
            Some(Located {
                value: x * scale,
                span: v.span(),
            })
        };
        let deg = std::f64::consts::PI / 180.0;
        let frequency = "a loop frequency in Hz between 20 and 20000";
        // A control field within its plausibility bound.
        fn bounded(
            number: &mut impl FnMut(&str, &dyn Fn(f64) -> bool, &str, f64) -> Option<Located<f64>>,
            key: &str,
            bound: &Bound,
            scale: f64,
        ) -> Option<Located<f64>> {
            number(key, &|x| bound.contains(x), &bound.expected(), scale)
        }
        let mut spec = ControlSpec {
            rate_hz: number(
                "rate_hz",
                &|x| (20.0..=20_000.0).contains(&x),
                frequency,
                1.0,
            ),
            attitude_hz: number(
                "attitude_hz",
                &|x| (20.0..=20_000.0).contains(&x),
                frequency,
                1.0,
            ),
            position_hz: number(
                "position_hz",
                &|x| (1.0..=20_000.0).contains(&x),
                "a loop frequency in Hz between 1 and 20000",
                1.0,
            ),
            max_tilt: bounded(&mut number, "max_tilt_deg", &bounds::MAX_TILT, deg),
            max_rate: bounded(&mut number, "max_rate_dps", &bounds::MAX_RATE, deg),
            max_speed: bounded(&mut number, "max_speed", &bounds::MAX_SPEED, 1.0),
            max_accel: bounded(&mut number, "max_accel", &bounds::MAX_ACCEL, 1.0),
            rate_bandwidth_hz: bounded(&mut number, "rate_bandwidth_hz", &bounds::BANDWIDTH, 1.0),
            attitude_bandwidth_hz: bounded(
                &mut number,
                "attitude_bandwidth_hz",
                &bounds::BANDWIDTH,
                1.0,
            ),
            velocity_bandwidth_hz: bounded(
                &mut number,
                "velocity_bandwidth_hz",
                &bounds::BANDWIDTH,
                1.0,
            ),
            position_bandwidth_hz: bounded(
                &mut number,
                "position_bandwidth_hz",
                &bounds::BANDWIDTH,
                1.0,
            ),
            span: Some(span),
            ..ControlSpec::default()
        };
        let rate = spec.rate_hz.as_ref().map_or(1000.0, |r| r.value);
        for (key, slot) in [
            ("attitude_hz", &spec.attitude_hz),
            ("position_hz", &spec.position_hz),
        ] {
            if let Some(f) = slot {
                let ratio = rate / f.value;
                if f.value > rate || (ratio - ratio.round()).abs() > 1e-9 * ratio {
                    self.error(
                        &format!("control.{key}"),
                        f.span.clone(),
                        format!(
                            "found {} Hz, expected rate_hz ({rate} Hz) divided by a whole number, e.g. {} or {} Hz",
                            f.value,
                            rate / (ratio.floor().max(1.0)),
                            rate / (ratio.ceil().max(1.0)),
                        ),
                    );
                }
            }
        }
        let mut choice = |key: &str, options: &[&str]| -> Option<usize> {
            let v = get(t, key)?;
            let field = format!("control.{key}");
            let s = self.string(&field, v)?;
            let found = options.iter().position(|o| *o == s);
            if found.is_none() {
                let list = options
                    .iter()
                    .map(|o| format!("\"{o}\""))
                    .collect::<Vec<_>>()
                    .join(" or ");
                self.error(&field, v.span(), format!("found \"{s}\", expected {list}"));
            }
            found
        };
        if let Some(i) = choice("attitude", &["geometric", "euler"]) {
            spec.attitude = if i == 0 {
                AttitudeLawChoice::Geometric
            } else {
                AttitudeLawChoice::Euler
            };
        }
        if let Some(i) = choice("synthesis", &Synthesis::NAMES) {
            spec.synthesis = Synthesis::ALL[i];
            spec.synthesis_given = true;
        }
        if let Some(i) = choice("disturbance_observer", &DisturbanceObserverChoice::NAMES) {
            spec.disturbance_observer = Some(DisturbanceObserverChoice::ALL[i]);
        }
        for (key, slot) in [
            ("rotor_speed_feedback", &mut spec.rotor_speed_feedback),
            ("drag_feedforward", &mut spec.drag_feedforward),
        ] {
            if let Some(v) = get(t, key) {
                match v.get_ref() {
                    DeValue::Boolean(b) => *slot = *b,
                    other => self.error(
                        &format!("control.{key}"),
                        v.span(),
                        format!("found {}, expected true or false", type_name(other)),
                    ),
                }
            }
        }
        spec
    }

    fn name(&mut self, name: &str, span: Range<usize>) -> Option<String> {
        let expected = "an identifier matching [a-z][a-z0-9_]{0,47} (it names the generated crate)";
        let mut chars = name.chars();
        let first_ok = chars.next().is_some_and(|c| c.is_ascii_lowercase());
        let rest_ok = chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
        if !first_ok || !rest_ok || name.chars().count() > MAX_NAME_LEN {
            self.error("name", span, format!("found {name:?}, expected {expected}"));
            return None;
        }
        if RUST_KEYWORDS.contains(&name) {
            self.error(
                "name",
                span,
                format!(
                    "found {name:?}, a Rust keyword, which cannot name a crate; expected {expected}"
                ),
            );
            return None;
        }
        if RESERVED_CRATE_NAMES.contains(&name) {
            self.error(
                "name",
                span,
                format!(
                    "found {name:?}, which the generated crate cannot take: it is the name of a \
                     crate it depends on or of a built-in crate; expected {expected}, other than \
                     {}",
                    RESERVED_CRATE_NAMES.join(", ")
                ),
            );
            return None;
        }
        Some(name.to_string())
    }

    /// Returns the body and the span of its mass value.
    fn body(&mut self, t: &DeTable<'_>, span: Range<usize>) -> Option<(Body, Range<usize>)> {
        self.known_keys(t, "body", BODY_FIELDS);
        let mass = match get(t, "mass") {
            Some(v) => self
                .bounded("body.mass", v, &bounds::MASS)
                .map(|m| (m, v.span())),
            None => {
                self.error(
                    "body.mass",
                    span.clone(),
                    "missing required field: expected the vehicle mass in kg".into(),
                );
                None
            }
        };
        let inertia = match get(t, "inertia") {
            Some(v) => self.inertia(v),
            None => {
                self.error(
                    "body.inertia",
                    span.clone(),
                    "missing required field: expected [Ixx, Iyy, Izz] or a 3x3 tensor in kg m^2"
                        .into(),
                );
                None
            }
        };
        let gravity = match get(t, "gravity") {
            Some(v) => self.bounded("body.gravity", v, &bounds::GRAVITY),
            None => Some(STANDARD_GRAVITY),
        };
        let drag = match get(t, "drag") {
            Some(v) => self.vector3("body.drag", v, "drag in N/(m/s) along body x, y, z").and_then(
                |d| {
                    if d.iter().all(|x| *x >= 0.0) {
                        Some(d)
                    } else {
                        self.error(
                            "body.drag",
                            v.span(),
                            format!(
                                "found [{}, {}, {}], expected coefficients >= 0 (drag opposes motion)",
                                d.x, d.y, d.z
                            ),
                        );
                        None
                    }
                },
            ),
            None => Some(Vector3::zeros()),
        };
        let (mass, mass_span) = mass?;
        if let (Some(d), Some(v)) = (drag, get(t, "drag")) {
            let per_mass = d.max() / mass;
            if !bounds::DRAG_PER_MASS.contains(per_mass) {
                self.error(
                    "body.drag",
                    v.span(),
                    format!(
                        "found [{}, {}, {}] for a mass of {mass} kg ({per_mass:e} per kg), expected {}: at most {} N/(m/s) on each axis",
                        d.x,
                        d.y,
                        d.z,
                        bounds::DRAG_PER_MASS.expected(),
                        bounds::DRAG_PER_MASS.max * mass
                    ),
                );
                return None;
            }
        }
        Some((
            Body {
                mass,
                inertia: inertia?,
                gravity: gravity?,
                drag: drag?,
            },
            mass_span,
        ))
    }

    fn inertia(&mut self, v: &Value<'_>) -> Option<Matrix3<f64>> {
        let field = "body.inertia";
        let expected = "[Ixx, Iyy, Izz] or a symmetric 3x3 array [[..], [..], [..]] in kg m^2";
        let items = self.array(field, v, expected)?;
        let all_arrays = items
            .iter()
            .all(|i| matches!(i.get_ref(), DeValue::Array(_)));
        let matrix = if items.len() == 3 && !all_arrays {
            let d = self.vector3(field, v, "the diagonal [Ixx, Iyy, Izz]")?;
            Matrix3::from_diagonal(&d)
        } else if items.len() == 3 {
            let mut m = Matrix3::zeros();
            let mut ok = true;
            for (r, row) in items.iter().enumerate() {
                match self.vector3(&format!("{field}[{r}]"), row, "a row of the inertia tensor") {
                    Some(row) => m.set_row(r, &row.transpose()),
                    None => ok = false,
                }
            }
            if !ok {
                return None;
            }
            let scale = m.abs().max();
            let asymmetry = (m - m.transpose()).abs().max();
            if asymmetry > 1e-9 * scale {
                self.error(
                    field,
                    v.span(),
                    format!(
                        "the tensor is not symmetric (largest |I_ij - I_ji| = {asymmetry:e}), expected a symmetric 3x3 tensor"
                    ),
                );
                return None;
            }
            (m + m.transpose()) * 0.5
        } else {
            self.error(
                field,
                v.span(),
                format!(
                    "found an array of {} items, expected {expected}",
                    items.len()
                ),
            );
            return None;
        };
        if matrix.cholesky().is_none() || matrix.diagonal().iter().any(|d| *d <= 0.0) {
            let eig = principal_moments(&matrix).unwrap_or([f64::NAN; 3]);
            self.error(
                field,
                v.span(),
                format!(
                    "the tensor is not positive definite (eigenvalues {:e}, {:e}, {:e}), expected every principal moment > 0",
                    eig[0], eig[1], eig[2]
                ),
            );
            return None;
        }
        // A real rigid body's principal moments obey the triangle inequality; breaking it usually
        // means a typo or a value from the wrong axis.
        let Some(eig) = principal_moments(&matrix) else {
            self.error(
                field,
                v.span(),
                "the principal moments of the tensor cannot be computed, expected a symmetric positive definite tensor in kg m^2".into(),
            );
            return None;
        };
        if !(bounds::INERTIA.contains(eig[0]) && bounds::INERTIA.contains(eig[2])) {
            self.error(
                field,
                v.span(),
                format!(
                    "principal moments {:e}, {:e}, {:e}, expected {}",
                    eig[0],
                    eig[1],
                    eig[2],
                    bounds::INERTIA.expected()
                ),
            );
            return None;
        }
        if eig[2] > bounds::INERTIA_RATIO_MAX * eig[0] {
            self.error(
                field,
                v.span(),
                format!(
                    "principal moments {:e}, {:e}, {:e} differ by a factor {:.3e}, expected at most {:e} between the largest and the smallest (rotorgen's plausibility bound)",
                    eig[0],
                    eig[1],
                    eig[2],
                    eig[2] / eig[0],
                    bounds::INERTIA_RATIO_MAX
                ),
            );
            return None;
        }
        if eig[0] + eig[1] < eig[2] * (1.0 - 1e-9) {
            self.warning(
                field,
                v.span(),
                format!(
                    "principal moments {:e}, {:e}, {:e} break the triangle inequality (the two smaller must sum to at least the largest); no rigid body has this inertia, check the values",
                    eig[0], eig[1], eig[2]
                ),
            );
        }
        Some(matrix)
    }

    fn params(&mut self, t: &DeTable<'_>, path: &str) -> Params {
        let (esc_a, esc_b) = self.esc(t, path);
        let mut field = |key: &str, bound: &Bound| match get(t, key) {
            None => Given::Absent,
            Some(v) => match self.bounded(&join(path, key), v, bound) {
                Some(x) => Given::Valid(At::new(x, v.span())),
                None => Given::Invalid,
            },
        };
        // cm is bounded relative to ct once both are known (in `resolve`); alone it must be >= 0.
        let cm_alone = Bound {
            max: f64::MAX,
            quantity: "a reaction-torque coefficient in N m/(rad/s)^2",
            ..bounds::CM_PER_CT
        };
        Params {
            esc_a,
            esc_b,
            ct: field("ct", &bounds::CT),
            cm: field("cm", &cm_alone),
            omega_min: field("omega_min", &bounds::OMEGA_MIN),
            omega_max: field("omega_max", &bounds::OMEGA_MAX),
            time_constant: field("time_constant", &bounds::TIME_CONSTANT),
            inertia: field("inertia", &bounds::ROTOR_INERTIA),
            max_acceleration: field("max_acceleration", &bounds::MAX_ACCELERATION),
        }
    }

    /// The optional `esc = { a = .., b = .. }` throttle map `sigma = a w + b`; both or neither.
    fn esc(&mut self, t: &DeTable<'_>, path: &str) -> (Given, Given) {
        let field = join(path, "esc");
        let Some(v) = get(t, "esc") else {
            return (Given::Absent, Given::Absent);
        };
        let Some(table) = self.table(&field, v) else {
            return (Given::Invalid, Given::Invalid);
        };
        self.known_keys(table, &field, ESC_FIELDS);
        let mut one = |key: &str, ok: fn(f64) -> bool, expected: &str| match get(table, key) {
            None => {
                self.error(
                    &join(&field, key),
                    v.span(),
                    format!("missing: the throttle map sigma = a w + b needs both `a` and `b`, expected `{key}`"),
                );
                Given::Invalid
            }
            Some(x) => match self.number_where(&join(&field, key), x, ok, expected) {
                Some(n) => Given::Valid(At::new(n, x.span())),
                None => Given::Invalid,
            },
        };
        let a = one(
            "a",
            |x| bounds::ESC_A.contains(x),
            "a throttle slope in 1/(rad/s) from 1e-9 to 100 (rotorgen's plausibility bound)",
        );
        let b = one(
            "b",
            |x| x.abs() <= 10.0,
            "a throttle offset between -10 and 10",
        );
        (a, b)
    }

    /// The ESC map must reach `omega_max` within full throttle, or the allocator would command
    /// speeds the motor cannot make.
    fn check_esc(&mut self, rotor: &Rotor, esc_a: Given, field: &str) {
        let top = rotor.esc.a * rotor.omega_max + rotor.esc.b;
        let bottom = rotor.esc.a * rotor.omega_min + rotor.esc.b;
        let span = esc_a.valid().map_or(rotor.span.clone(), |a| a.range());
        if top > 1.0 + 1e-9 {
            self.error(
                field,
                span,
                format!(
                    "the throttle map gives {top:.4} at omega_max = {}, expected at most 1 (full throttle must reach omega_max)",
                    rotor.omega_max
                ),
            );
        } else if bottom < -1e-9 {
            self.warning(
                field,
                span,
                format!(
                    "the throttle map gives {bottom:.4} at omega_min = {}: the motor idles faster than omega_min at zero throttle",
                    rotor.omega_min
                ),
            );
        }
    }

    /// Bounds between a rotor's parameters (cm against ct) and against the body (the rotor's
    /// inertia is part of the body's); false when one is broken (and reported).
    fn relative_bounds(
        &mut self,
        p: &Placed,
        merged: &Params,
        largest_moment: Option<f64>,
    ) -> bool {
        let table = |own: Given| match p.origin {
            RotorOrigin::Explicit { index } if own.is_written() => format!("rotor[{}]", index + 1),
            _ => "rotor_defaults".to_string(),
        };
        let mut ok = true;
        if let (Some(ct), Some(cm)) = (merged.ct.valid(), merged.cm.valid())
            && !bounds::CM_PER_CT.contains(cm.value / ct.value)
        {
            ok = false;
            self.error(
                &join(&table(p.own.cm), "cm"),
                cm.range(),
                format!(
                    "found cm = {:e} with ct = {:e} ({:.3e} m), expected cm at most {} times ct (the reaction torque's lever arm; real propellers have 0.005 to 0.1 m; rotorgen's plausibility bound)",
                    cm.value,
                    ct.value,
                    cm.value / ct.value,
                    bounds::CM_PER_CT.max
                ),
            );
        }
        if let (Some(j), Some(largest)) = (merged.inertia.valid(), largest_moment)
            && j.value > largest
        {
            ok = false;
            self.error(
                &join(&table(p.own.inertia), "inertia"),
                j.range(),
                format!(
                    "found a rotor inertia of {:e} kg m^2, expected at most the body's largest principal moment {largest:e} kg m^2 (the body's inertia includes its rotors)",
                    j.value
                ),
            );
        }
        ok
    }

    /// `omega_min < omega_max` where both are known from the same place.
    fn check_speed_range(&mut self, p: &Params, path: &str) {
        if let (Some(lo), Some(hi)) = (p.omega_min.valid(), p.omega_max.valid())
            && lo.value >= hi.value
        {
            self.error(
                &join(path, "omega_max"),
                hi.range(),
                format!(
                    "found omega_max = {} with omega_min = {}, expected omega_max > omega_min",
                    hi.value, lo.value
                ),
            );
        }
    }

    fn spin(&mut self, field: &str, v: &Value<'_>) -> Option<Spin> {
        match self.string(field, v)? {
            "ccw" => Some(Spin::Ccw),
            "cw" => Some(Spin::Cw),
            other => {
                self.error(
                    field,
                    v.span(),
                    format!("found {other:?}, expected \"ccw\" or \"cw\""),
                );
                None
            }
        }
    }

    fn layout(&mut self, t: &DeTable<'_>, span: Range<usize>) -> Vec<Placed> {
        self.known_keys(t, "layout", LAYOUT_FIELDS);
        let required = |w: &mut Walker, key: &str, what: &str| {
            if get(t, key).is_none() {
                w.error(
                    &join("layout", key),
                    span.clone(),
                    format!("missing required field: expected {what}"),
                );
            }
        };
        required(
            self,
            "count",
            "the number of rotors, an integer from 1 to 32",
        );
        required(self, "radius", "the arm length in m");
        required(self, "spin", "\"alternating\" or a list of \"ccw\"/\"cw\"");

        let count = get(t, "count").and_then(|v| match v.get_ref() {
            DeValue::Integer(_) => self
                .number_where(
                    "layout.count",
                    v,
                    |x| (1.0..=MAX_ROTORS as f64).contains(&x),
                    "a rotor count from 1 to 32",
                )
                .map(|x| (x as usize, v.span())),
            other => {
                self.error(
                    "layout.count",
                    v.span(),
                    format!(
                        "found {}, expected an integer from 1 to 32",
                        type_name(other)
                    ),
                );
                None
            }
        });
        let radius =
            get(t, "radius").and_then(|v| self.bounded("layout.radius", v, &bounds::RADIUS));
        let first_angle = match get(t, "first_angle_deg") {
            Some(v) => self.bounded("layout.first_angle_deg", v, &bounds::FIRST_ANGLE),
            None => Some(0.0),
        };
        let z = match get(t, "z") {
            Some(v) => self.bounded("layout.z", v, &bounds::COORDINATE),
            None => Some(0.0),
        };
        let spins = get(t, "spin").and_then(|v| self.layout_spins(v, count.as_ref().map(|c| c.0)));

        let (Some((count, _)), Some(radius), Some(first_angle), Some(z), Some(spins)) =
            (count, radius, first_angle, z, spins)
        else {
            return Vec::new();
        };
        (0..count)
            .map(|i| {
                let angle = (first_angle + i as f64 * 360.0 / count as f64).to_radians();
                // cos(90 deg) is 6e-17, not 0: snap such residue so symmetric frames have exact
                // zeros in B (readable reports, exact symmetry in the analysis).
                let snap = |x: f64| if x.abs() < 1e-12 { 0.0 } else { x };
                Placed {
                    position: Vector3::new(
                        radius * snap(angle.cos()),
                        radius * snap(angle.sin()),
                        z,
                    ),
                    axis: Vector3::new(0.0, 0.0, -1.0),
                    spin: spins.get(i).copied().unwrap_or(Spin::Ccw),
                    rotor_drag: None,
                    origin: RotorOrigin::Layout { index: i },
                    span: span.clone(),
                    own: Params::default(),
                }
            })
            .collect()
    }

    fn layout_spins(&mut self, v: &Value<'_>, count: Option<usize>) -> Option<Vec<Spin>> {
        let field = "layout.spin";
        match v.get_ref() {
            DeValue::String(s) if s.as_ref() == "alternating" => {
                let n = count?;
                Some(
                    (0..n)
                        .map(|i| if i % 2 == 0 { Spin::Ccw } else { Spin::Cw })
                        .collect(),
                )
            }
            DeValue::String(s) => {
                self.error(
                    field,
                    v.span(),
                    format!(
                        "found {:?}, expected \"alternating\" or a list of \"ccw\"/\"cw\"",
                        s.as_ref()
                    ),
                );
                None
            }
            DeValue::Array(items) => {
                let spins: Vec<Option<Spin>> = items
                    .iter()
                    .enumerate()
                    .map(|(i, item)| self.spin(&format!("{field}[{i}]"), item))
                    .collect();
                let n = count?;
                if items.len() != n {
                    self.error(
                        field,
                        v.span(),
                        format!(
                            "found {} spins, expected {n} (one per rotor, as layout.count says)",
                            items.len()
                        ),
                    );
                    return None;
                }
                spins.into_iter().collect()
            }
            other => {
                self.error(
                    field,
                    v.span(),
                    format!(
                        "found {}, expected \"alternating\" or a list of \"ccw\"/\"cw\"",
                        type_name(other)
                    ),
                );
                None
            }
        }
    }

    fn explicit_rotors(&mut self, v: &Value<'_>, placed: &mut Vec<Placed>) {
        let Some(items) = self.array("rotor", v, "one or more [[rotor]] tables") else {
            return;
        };
        let mut allowed: Vec<&str> = ROTOR_GEOMETRY_FIELDS.to_vec();
        allowed.extend_from_slice(PARAM_FIELDS);
        allowed.push("rotor_drag");
        for (index, item) in items.iter().enumerate() {
            let path = format!("rotor[{}]", index + 1);
            let Some(t) = self.table(&path, item) else {
                continue;
            };
            self.known_keys(t, &path, &allowed);
            let span = item.span();
            let which = format!("the {} [[rotor]] table", ordinal(index + 1));
            let position = match get(t, "position") {
                Some(p) => self
                    .vector3(
                        &join(&path, "position"),
                        p,
                        "the hub position in m, body FRD",
                    )
                    .and_then(|x| {
                        if x.iter().all(|c| bounds::COORDINATE.contains(*c)) {
                            Some(x)
                        } else {
                            self.error(
                                &join(&path, "position"),
                                p.span(),
                                format!(
                                    "found [{}, {}, {}], expected {}",
                                    x.x,
                                    x.y,
                                    x.z,
                                    bounds::COORDINATE.expected()
                                ),
                            );
                            None
                        }
                    }),
                None => {
                    self.error(
                        &join(&path, "position"),
                        span.clone(),
                        format!(
                            "missing required field in {which}: expected [x, y, z] in m, body FRD"
                        ),
                    );
                    None
                }
            };
            let axis = match get(t, "axis") {
                Some(a) => self
                    .vector3(&join(&path, "axis"), a, "the thrust direction, body FRD")
                    .and_then(|axis| {
                        let norm = axis.norm();
                        if norm > 1e-9 {
                            Some(axis / norm)
                        } else {
                            self.error(
                                &join(&path, "axis"),
                                a.span(),
                                "found a zero-length axis, expected a non-zero thrust direction (e.g. [0, 0, -1] for straight up)".into(),
                            );
                            None
                        }
                    }),
                None => Some(Vector3::new(0.0, 0.0, -1.0)),
            };
            let spin = match get(t, "spin") {
                Some(s) => self.spin(&join(&path, "spin"), s),
                None => {
                    self.error(
                        &join(&path, "spin"),
                        span.clone(),
                        format!("missing required field in {which}: expected \"ccw\" or \"cw\""),
                    );
                    None
                }
            };
            let own = self.params(t, &path);
            let rotor_drag = self.own_rotor_drag(t, &path);
            if let (Some(position), Some(axis), Some(spin)) = (position, axis, spin) {
                placed.push(Placed {
                    position,
                    axis,
                    spin,
                    rotor_drag,
                    origin: RotorOrigin::Explicit { index },
                    span,
                    own,
                });
            }
        }
    }

    /// Merges every rotor with `[rotor_defaults]`, reporting what neither gives.
    fn resolve(
        &mut self,
        placed: Vec<Placed>,
        defaults: Params,
        layout_span: Option<Range<usize>>,
        largest_moment: Option<f64>,
    ) -> Option<Vec<Rotor>> {
        let mut rotors = Vec::with_capacity(placed.len());
        let mut ok = true;
        let mut layout_reported = false;
        for p in placed {
            let merged = p.own.or(defaults);
            let missing: Vec<&str> = merged
                .required()
                .into_iter()
                .filter_map(|(k, g)| (!g.is_written()).then_some(k))
                .collect();
            let usable = merged.required().iter().all(|(_, g)| g.valid().is_some())
                && !matches!(merged.inertia, Given::Invalid)
                && !matches!(merged.max_acceleration, Given::Invalid)
                && !matches!(merged.esc_a, Given::Invalid)
                && !matches!(merged.esc_b, Given::Invalid);
            match p.origin {
                RotorOrigin::Layout { .. } => {
                    if !missing.is_empty() && !layout_reported {
                        layout_reported = true;
                        for key in &missing {
                            self.error(
                                &join("rotor_defaults", key),
                                layout_span.clone().unwrap_or(0..0),
                                format!(
                                    "missing: the [layout] rotors take `{key}` from [rotor_defaults], expected it there"
                                ),
                            );
                        }
                    }
                }
                RotorOrigin::Explicit { index } => {
                    let path = format!("rotor[{}]", index + 1);
                    for key in &missing {
                        self.error(
                            &join(&path, key),
                            p.span.clone(),
                            format!(
                                "missing: expected `{key}` in the {} [[rotor]] table or in [rotor_defaults]",
                                ordinal(index + 1)
                            ),
                        );
                    }
                    // The defaults' own pair was checked already; check only mixed pairs here.
                    if p.own.omega_min.is_written() || p.own.omega_max.is_written() {
                        self.check_speed_range(&merged, &path);
                    }
                }
            }
            if !usable || !self.relative_bounds(&p, &merged, largest_moment) {
                ok = false;
                continue;
            }
            let get = |a: Given| a.valid().map_or(0.0, |a| a.value);
            rotors.push(Rotor {
                position: p.position,
                axis: p.axis,
                spin: p.spin,
                rotor_drag: p.rotor_drag,
                ct: get(merged.ct),
                cm: get(merged.cm),
                omega_min: get(merged.omega_min),
                omega_max: get(merged.omega_max),
                time_constant: get(merged.time_constant),
                inertia: get(merged.inertia),
                // A first-order motor asked for a full-range step starts at this rate.
                max_acceleration: merged.max_acceleration.valid().map_or_else(
                    || {
                        super::default_max_acceleration(
                            get(merged.omega_min),
                            get(merged.omega_max),
                            get(merged.time_constant),
                        )
                    },
                    |a| a.value,
                ),
                esc: match (merged.esc_a.valid(), merged.esc_b.valid()) {
                    (Some(a), Some(b)) => Esc {
                        a: a.value,
                        b: b.value,
                    },
                    _ => Esc::linear_to(get(merged.omega_max)),
                },
                origin: p.origin,
                span: p.span,
            });
            if let Some(rotor) = rotors.last() {
                let field = match p.origin {
                    RotorOrigin::Layout { .. } => "rotor_defaults.esc".to_string(),
                    RotorOrigin::Explicit { index } => format!("rotor[{}].esc", index + 1),
                };
                self.check_esc(rotor, merged.esc_a, &field);
            }
        }
        ok.then_some(rotors)
    }

    /// Checks between rotors: duplicates, and rotors that can only push through the CoG.
    fn geometry(&mut self, rotors: &Option<Vec<Rotor>>) {
        let Some(rotors) = rotors else { return };
        for (j, b) in rotors.iter().enumerate() {
            let field_b = rotor_field(b);
            if let Some((i, _)) = rotors.iter().enumerate().take(j).find(|(_, a)| {
                (a.position - b.position).norm() < SAME_POINT_M && a.axis.dot(&b.axis) > 1.0 - 1e-9
            }) {
                self.error(
                    &field_b,
                    b.span.clone(),
                    format!(
                        "rotor {} is at the same point with the same axis as rotor {}, expected distinct rotors (offset coaxial rotors along their axis)",
                        j + 1,
                        i + 1
                    ),
                );
            }
            if b.position.norm() < SAME_POINT_M && b.axis.x.abs() < 1e-9 && b.axis.y.abs() < 1e-9 {
                self.warning(
                    &field_b,
                    b.span.clone(),
                    format!(
                        "rotor {} sits at the centre of gravity with a vertical axis: it adds thrust and yaw torque but no roll or pitch torque",
                        j + 1
                    ),
                );
            }
        }
    }
}

/// The field a diagnostic about a whole rotor names.
fn rotor_field(rotor: &Rotor) -> String {
    match rotor.origin {
        RotorOrigin::Layout { .. } => "layout".to_string(),
        RotorOrigin::Explicit { index } => format!("rotor[{}]", index + 1),
    }
}
