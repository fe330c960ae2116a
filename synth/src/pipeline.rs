//! The front end's steps, in order: load a spec (read it within its size limit, parse it,
//! check its fields and physics: [`load`]), then design its controller ([`design`] at a fixed
//! tuning, flying nothing; or [`design_accepted`], which flies the acceptance scenarios and
//! searches the tuning until they pass, for the commands that emit or fly a controller). Each step
//! reports located [`Diagnostic`]s in a [`SpecError`]; loading never designs, so a caller that
//! only needs the airframe (PX4 export, the effectiveness matrix) never pays for a design, and
//! `spec` depends on neither `validate` nor `control`.

use std::ops::Deref;
use std::path::Path;

use crate::control::{Design, DesignError};
use crate::spec::read;
use crate::spec::{Airframe, Diagnostic, LoadedSpec, MAX_SPEC_BYTES, SpecError, line_column};

/// Reads, parses and validates (fields and physics) the spec at `path`; no controller is
/// designed (see [`design`]).
pub fn load(path: &Path) -> Result<LoadedSpec, SpecError> {
    let read_error = |source| SpecError::Read {
        path: path.to_path_buf(),
        source,
    };
    let bytes = match read::read_bounded(path, MAX_SPEC_BYTES, "1 MiB") {
        Ok(bytes) => bytes,
        Err(read::ReadError::Io(source)) => return Err(read_error(source)),
        Err(read::ReadError::TooLarge { .. }) => {
            return Err(SpecError::TooLarge {
                path: path.to_path_buf(),
            });
        }
        Err(read::ReadError::NotAFile(kind)) => {
            return Err(SpecError::NotAFile {
                path: path.to_path_buf(),
                kind,
            });
        }
    };
    let text = match String::from_utf8(bytes) {
        Ok(text) => text,
        Err(err) => {
            let offset = err.utf8_error().valid_up_to();
            let valid = String::from_utf8_lossy(&err.as_bytes()[..offset]).into_owned();
            let (line, column) = line_column(&valid, offset);
            return Err(SpecError::NotUtf8 {
                path: path.to_path_buf(),
                offset,
                line,
                column,
            });
        }
    };
    load_str(path, text)
}

/// Parses and validates (fields and physics) spec `text` that came from `path` (used for
/// messages only).
pub fn load_str(path: &Path, text: String) -> Result<LoadedSpec, SpecError> {
    let invalid = |text: String, diagnostics| SpecError::Invalid {
        path: path.to_path_buf(),
        text,
        diagnostics,
    };
    let (airframe, mut warnings) = match crate::spec::parse(&text) {
        Ok(parsed) => parsed,
        Err(diagnostics) => return Err(invalid(text, diagnostics)),
    };
    let physics = crate::validate::check_physics(&airframe);
    let failed = physics.iter().any(Diagnostic::is_error);
    warnings.extend(physics);
    warnings.sort_by_key(|d| (d.span.start, d.severity));
    if failed {
        return Err(invalid(text, warnings));
    }
    Ok(LoadedSpec {
        path: path.to_path_buf(),
        text,
        airframe,
        warnings,
    })
}

/// A loaded spec and the controller designed for it.
#[derive(Debug, Clone)]
pub struct DesignedSpec {
    /// The spec as loaded.
    pub spec: LoadedSpec,
    /// Its controller: gains, limits and the margins they were checked to.
    pub design: Design,
    /// Its `[sensors]`, every default filled in (the IMU rate defaults to the control rate).
    pub sensors: crate::spec::sensors::Sensors,
    /// The estimator's gains for those sensors.
    pub estimator: rotorgen_runtime::estimation::EstimatorConfig,
    /// With [`design_accepted`]: what the acceptance search flew and found (the design above is
    /// the one it chose). `None` for the analytic design at a given tuning ([`design`],
    /// [`design_tuned`]), which flies nothing.
    pub acceptance: Option<crate::acceptance::Acceptance>,
}

impl Deref for DesignedSpec {
    type Target = LoadedSpec;

    fn deref(&self) -> &LoadedSpec {
        &self.spec
    }
}

/// Designs the controller of a loaded spec, or reports why no acceptable design exists as a
/// located error (the field whose value limits the design: the loop rate when the spec sets it,
/// else `[control]`, else the rotors' time constant).
pub fn design(spec: LoadedSpec) -> Result<DesignedSpec, SpecError> {
    design_tuned(spec, &crate::control::Tuning::DEFAULT)
}

/// [`design`] with the free choices of `tuning` (the one a generated crate records, so its
/// tests rebuild exactly its design without searching again).
pub fn design_tuned(
    spec: LoadedSpec,
    tuning: &crate::control::Tuning,
) -> Result<DesignedSpec, SpecError> {
    designed_by(spec, |a| {
        crate::control::design_tuned(a, tuning).map(|d| (d, None))
    })
}

/// Designs the controller of a loaded spec to its acceptance criteria at `thresholds`
/// ([`crate::acceptance::design_accepted`]): the design is the one the search chose, and
/// [`DesignedSpec::acceptance`] says whether it passes, every figure, and why not. A refusal is
/// not an error here (`check` shows it, `generate` refuses on it); no design with the margins
/// at all is, located as [`design`]'s.
pub fn design_accepted(
    spec: LoadedSpec,
    thresholds: &crate::verify::Thresholds,
) -> Result<DesignedSpec, SpecError> {
    designed_by(spec, |a| {
        crate::acceptance::design_accepted(a, thresholds).map(|(d, acc)| (d, Some(acc)))
    })
}

/// [`load`] then [`design_accepted`].
pub fn load_accepted(
    path: &Path,
    thresholds: &crate::verify::Thresholds,
) -> Result<DesignedSpec, SpecError> {
    design_accepted(load(path)?, thresholds)
}

/// A refused acceptance as a located error, at the field that limits the design (the inertia of
/// the rotor whose momentum changes most when the rotors' angular momentum explains a failure's
/// yaw rate; else the first of the
/// fields the cause names that the spec writes: the allocation priorities when they drop an
/// axis, the `[control]` table when the velocity observer is off, `[aero]`, the rotors' time
/// constant, the loop rate, ...; else where [`design`] locates its errors), with the cause:
/// for `check` and `generate` to report like any other spec error. `None` when the design
/// passes or was not searched.
pub fn refusal(spec: &DesignedSpec) -> Option<Diagnostic> {
    let a = spec.acceptance.as_ref()?;
    if a.verdict != crate::acceptance::Verdict::Refused {
        return None;
    }
    let airframe = &spec.airframe;
    let momentum = a
        .momentum_limited_rotor
        .and_then(|k| airframe.rotors.get(k));
    let (field, span) = match momentum {
        // The rotors' momentum: the inertia of the rotor whose momentum changes most.
        Some(rotor) => rotor_value(airframe, rotor, "inertia")
            .unwrap_or_else(|| (rotor_field(rotor, "inertia"), rotor.span.clone())),
        None => a
            .limiting_fields
            .iter()
            .find_map(|f| written_field(airframe, f))
            .unwrap_or_else(|| design_location(airframe, &airframe.rotors_span())),
    };
    Some(Diagnostic::error(
        field.clone(),
        span,
        format!(
            "`{field}`: acceptance refused: {}",
            a.cause.as_deref().unwrap_or("a criterion fails")
        ),
    ))
}

type DesignOutcome = Result<(Design, Option<crate::acceptance::Acceptance>), DesignError>;

fn designed_by(
    spec: LoadedSpec,
    design: impl FnOnce(&Airframe) -> DesignOutcome,
) -> Result<DesignedSpec, SpecError> {
    let outcome = design(&spec.airframe);
    let designed = located_design(&spec.airframe, outcome).and_then(|(design, acceptance)| {
        let sensors = spec.airframe.sensors.resolve(1.0 / design.period(), None);
        match crate::estimation::config_for(&sensors, spec.airframe.body.gravity) {
            Ok(estimator) => Ok((design, acceptance, sensors, estimator)),
            Err(e) => Err(Diagnostic::error(
                "sensors",
                spec.airframe.spans.sensors.clone().unwrap_or(0..0),
                format!("`sensors`: no estimator gains for these sensors: {e}"),
            )),
        }
    });
    match designed {
        Ok((design, acceptance, sensors, estimator)) => Ok(DesignedSpec {
            spec,
            design,
            sensors,
            estimator,
            acceptance,
        }),
        Err(error) => {
            let mut diagnostics = spec.warnings;
            diagnostics.push(error);
            diagnostics.sort_by_key(|d| (d.span.start, d.severity));
            Err(SpecError::Invalid {
                path: spec.path,
                text: spec.text,
                diagnostics,
            })
        }
    }
}

/// [`load`] then [`design`].
pub fn load_designed(path: &Path) -> Result<DesignedSpec, SpecError> {
    design(load(path)?)
}

/// [`load_str`] then [`design`].
pub fn load_str_designed(path: &Path, text: String) -> Result<DesignedSpec, SpecError> {
    design(load_str(path, text)?)
}

fn located_design(
    airframe: &Airframe,
    outcome: DesignOutcome,
) -> Result<(Design, Option<crate::acceptance::Acceptance>), Diagnostic> {
    let rotor_span = airframe.rotors_span();
    match outcome {
        Ok((design, acceptance)) => match design.first_non_finite() {
            None => Ok((design, acceptance)),
            Some(figure) => {
                let (field, span) = design_location(airframe, &rotor_span);
                Err(Diagnostic::error(
                    field.clone(),
                    span,
                    format!(
                        "`{field}`: the controller design's figure `{figure}` is not a finite number; expected an airframe and [control] targets whose design is computable (check the loop rates, bandwidths and the motors' time constant)"
                    ),
                ))
            }
        },
        Err(e) => {
            let (field, span, message) = match e.location() {
                // These messages name their own field.
                Some((field, span)) => (format!("control.{field}"), span, e.to_string()),
                None => {
                    let (field, span) = design_location(airframe, &rotor_span);
                    let message = format!("`{field}`: {e}");
                    (field, span, message)
                }
            };
            Err(Diagnostic::error(field, span, message))
        }
    }
}

/// Where the spec writes `field` (as a refusal's cause names it: `table.key`, or a table), and
/// the field as this spec spells it; `None` when the spec leaves it out (a refusal is then
/// located at the next field its cause names). A value the spec writes is located at that
/// value; a field left at its default, at the table that would hold it. A rotor parameter is
/// the first rotor's ([`rotor_value`]), else located at the layout or the first rotor's table.
fn written_field(airframe: &Airframe, field: &str) -> Option<(String, std::ops::Range<usize>)> {
    let spans = &airframe.spans;
    let (table, key) = field.split_once('.').unwrap_or((field, ""));
    // A per-rotor field (`rotor.axis`): the first rotor's, where the spec writes it.
    if table == "rotor_defaults" || table == "rotor" {
        let first = airframe.rotors.first()?;
        return Some(
            rotor_value(airframe, first, key)
                .unwrap_or_else(|| (rotor_field(first, key), airframe.rotors_span())),
        );
    }
    if let Some(span) = spans.values.get(field) {
        return Some((field.to_string(), span.clone()));
    }
    // Not written: the table that would hold it. The default loop rate is left to the next
    // field the cause names (the motors' time constant comes before it).
    let span = match (table, key) {
        ("allocation", _) => spans.allocation.clone()?,
        ("aero", _) => spans.aero.clone()?,
        ("layout", _) => spans.layout.clone()?,
        ("body", _) => spans.body.clone(),
        ("control", "rate_hz") => return None,
        ("control", _) => airframe.control.span.clone()?,
        _ => return None,
    };
    Some((field.to_string(), span))
}

/// Where a design problem without a field of its own is reported: the rate loop's frequency
/// when the spec sets it, else the `[control]` table, else the first rotor's time constant
/// where the spec writes it, else the rotors (the time constant and the default loop rate
/// are what limit the design).
fn design_location(
    airframe: &Airframe,
    rotor_span: &std::ops::Range<usize>,
) -> (String, std::ops::Range<usize>) {
    let c = &airframe.control;
    if let Some(rate) = &c.rate_hz {
        return ("control.rate_hz".to_string(), rate.span.clone());
    }
    if let Some(span) = &c.span {
        return ("control".to_string(), span.clone());
    }
    match airframe.rotors.first() {
        Some(r) => rotor_value(airframe, r, "time_constant")
            .unwrap_or_else(|| (rotor_field(r, "time_constant"), rotor_span.clone())),
        None => (
            "rotor_defaults.time_constant".to_string(),
            rotor_span.clone(),
        ),
    }
}

/// The value that sets `rotor`'s parameter `key`, as the spec spells and places it: the
/// rotor's own `[[rotor]]` table's, else `rotor_defaults`'s; `None` when neither writes it.
fn rotor_value(
    airframe: &Airframe,
    rotor: &crate::spec::Rotor,
    key: &str,
) -> Option<(String, std::ops::Range<usize>)> {
    let values = &airframe.spans.values;
    [rotor_field(rotor, key), format!("rotor_defaults.{key}")]
        .into_iter()
        .find_map(|f| values.get(&f).map(|span| (f.clone(), span.clone())))
}

/// Rotor parameter `key` as the spec spells it for `rotor`: its own table's
/// (`rotor[3].inertia`), or `rotor_defaults`'s for a layout rotor.
fn rotor_field(rotor: &crate::spec::Rotor, key: &str) -> String {
    match rotor.origin {
        crate::spec::RotorOrigin::Explicit { index } => format!("rotor[{}].{key}", index + 1),
        crate::spec::RotorOrigin::Layout { .. } => format!("rotor_defaults.{key}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = r#"name = "located"

[body]
mass = 1.5
inertia = [0.02, 0.02, 0.04]

[rotor_defaults]
ct = 1e-5
cm = 2e-7
omega_min = 50.0
omega_max = 900.0
time_constant = 0.03

[layout]
count = 4
radius = 0.25
spin = "alternating"

[control]
max_tilt_deg = 30.0
"#;

    fn airframe(text: &str) -> Airframe {
        load_str(Path::new("located.toml"), text.to_string())
            .expect("the spec loads")
            .airframe
    }

    fn located<'t>(text: &'t str, a: &Airframe, field: &str) -> (String, &'t str) {
        let (spelled, span) =
            written_field(a, field).unwrap_or_else(|| panic!("{field} not located"));
        (spelled, &text[span])
    }

    #[test]
    fn a_refusal_is_located_at_the_value_the_spec_writes() {
        let a = airframe(SPEC);
        for (field, value) in [
            ("rotor_defaults.time_constant", "0.03"),
            ("rotor_defaults.omega_max", "900.0"),
            ("body.inertia", "[0.02, 0.02, 0.04]"),
            ("body.mass", "1.5"),
            ("control.max_tilt_deg", "30.0"),
        ] {
            assert_eq!(
                located(SPEC, &a, field),
                (field.to_string(), value),
                "{field}"
            );
        }
        // Not written: the table that would hold it, or nothing when there is none (and
        // nothing for the loop rate, whose default the cause names after the motors).
        let (spelled, text) = located(SPEC, &a, "control.disturbance_observer");
        assert_eq!(spelled, "control.disturbance_observer");
        assert_eq!(text, "[control]");
        assert_eq!(written_field(&a, "aero.drag"), None);
        assert_eq!(written_field(&a, "control.rate_hz"), None);
        // A rotor parameter the defaults leave out is located at the layout that places
        // the rotors.
        let (spelled, text) = located(SPEC, &a, "rotor_defaults.inertia");
        assert_eq!(spelled, "rotor_defaults.inertia");
        assert_eq!(text, "[layout]");
    }

    #[test]
    fn a_rotor_parameter_is_located_where_that_rotor_gets_it() {
        // Explicit rotors: the first rotor's own value wins over the defaults'.
        let text = SPEC.replace(
            "[layout]\ncount = 4\nradius = 0.25\nspin = \"alternating\"\n",
            r#"[[rotor]]
position = [0.2, 0.2, 0.0]
axis = [0.0, 0.0, -1.0]
spin = "ccw"
time_constant = 0.025

[[rotor]]
position = [-0.2, 0.2, 0.0]
spin = "cw"

[[rotor]]
position = [-0.2, -0.2, 0.0]
spin = "ccw"

[[rotor]]
position = [0.2, -0.2, 0.0]
spin = "cw"
"#,
        );
        let a = airframe(&text);
        assert_eq!(
            located(&text, &a, "rotor_defaults.time_constant"),
            ("rotor[1].time_constant".to_string(), "0.025")
        );
        assert_eq!(
            located(&text, &a, "rotor_defaults.omega_max"),
            ("rotor_defaults.omega_max".to_string(), "900.0")
        );
        // A rotor's geometry (a tilt the rotors' reaction names): the first rotor's.
        assert_eq!(
            located(&text, &a, "rotor.axis"),
            ("rotor[1].axis".to_string(), "[0.0, 0.0, -1.0]")
        );
        let second = a.rotors.get(1).expect("a second rotor");
        assert_eq!(
            rotor_value(&a, second, "time_constant"),
            Some((
                "rotor_defaults.time_constant".to_string(),
                a.spans.values["rotor_defaults.time_constant"].clone()
            ))
        );
    }
}
