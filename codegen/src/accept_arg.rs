//! `--accept NAME[=VALUE]`: relaxing a named acceptance criterion, never silently. With a value
//! the criterion is judged at it; without one, at the figure the search reached on the
//! default thresholds plus a quarter, rounded up to two significant digits (so the crate's
//! tests have room for the figure they will fly, and the README states the value).

use std::path::Path;

use synth::acceptance::Verdict;
use synth::verify::Thresholds;

/// Why the search could not be run as asked.
#[derive(Debug)]
pub enum AcceptError {
    /// A bad `--accept` (exit 2).
    Usage(String),
    /// The spec did not load or design (exit 2, rendered as a spec error).
    Spec(synth::SpecError),
}

/// One parsed `--accept`.
#[derive(Debug, Clone, PartialEq)]
pub struct Relaxation {
    /// The [`Thresholds`] field.
    pub name: String,
    /// The value to judge it at; `None` to take it from the figure reached.
    pub value: Option<f64>,
}

/// Parses every `--accept` argument.
pub fn parse(args: &[String]) -> Result<Vec<Relaxation>, String> {
    let names: Vec<&str> = Thresholds::DEFAULT
        .named()
        .iter()
        .map(|(n, _)| *n)
        .collect();
    args.iter()
        .map(|arg| {
            let (name, value) = match arg.split_once('=') {
                Some((n, v)) => (n.trim(), Some(v.trim())),
                None => (arg.trim(), None),
            };
            if !names.contains(&name) {
                return Err(format!(
                    "--accept: found {name:?}, expected one of {} (optionally `=VALUE`)",
                    names.join(", ")
                ));
            }
            let value = match value {
                None => None,
                Some(v) => match v.parse::<f64>() {
                    Ok(x) if x.is_finite() && x > 0.0 => Some(x),
                    _ => {
                        return Err(format!(
                            "--accept {name}: found {v:?}, expected a finite positive number in the criterion's unit"
                        ));
                    }
                },
            };
            Ok(Relaxation {
                name: name.to_string(),
                value,
            })
        })
        .collect()
}

/// Rounds `x` up to two significant digits.
fn round_up_2(x: f64) -> f64 {
    if x <= 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(x.log10().floor() as i32 - 1);
    (x / scale).ceil() * scale
}

/// Loads `path` and designs it to its acceptance criteria with `relaxations` applied.
pub fn load(path: &Path, relaxations: &[Relaxation]) -> Result<synth::DesignedSpec, AcceptError> {
    let mut thresholds = Thresholds::DEFAULT;
    for r in relaxations {
        if let (Some(v), Some(slot)) = (r.value, thresholds.slot(&r.name)) {
            *slot = v;
        }
    }
    let loaded = synth::load(path).map_err(AcceptError::Spec)?;
    same_as_default_over_spec(&loaded.airframe, relaxations)?;
    let spec = synth::design_accepted(loaded.clone(), &thresholds).map_err(AcceptError::Spec)?;
    let auto: Vec<&Relaxation> = relaxations.iter().filter(|r| r.value.is_none()).collect();
    let refused = spec
        .acceptance
        .as_ref()
        .is_some_and(|a| a.verdict == Verdict::Refused);
    if auto.is_empty() || !refused {
        return Ok(spec);
    }
    // Relax each named criterion to what the closest design reached, then search again.
    let criteria = spec
        .acceptance
        .as_ref()
        .map(|a| a.criteria.clone())
        .unwrap_or_default();
    for r in auto {
        let reached = criteria
            .iter()
            .filter(|c| c.threshold == r.name && !c.passed)
            .map(|c| c.figure)
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))));
        let Some(reached) = reached else { continue };
        if !reached.is_finite() {
            return Err(AcceptError::Usage(format!(
                "--accept {}: the closest design never reaches a finite figure (it reached {reached}); give a value with `--accept {}=VALUE` or change the airframe",
                r.name, r.name
            )));
        }
        if let Some(slot) = thresholds.slot(&r.name) {
            *slot = round_up_2(reached * 1.25).max(*slot);
        }
    }
    synth::design_accepted(loaded, &thresholds).map_err(AcceptError::Spec)
}

/// A criterion given on the command line at exactly its default while the spec's
/// `[acceptance]` sets it: the search takes a field at its default from the spec (that is how
/// the spec's values reach every caller), so such an `--accept` would silently lose. Refused,
/// saying what to do instead.
fn same_as_default_over_spec(
    airframe: &synth::spec::Airframe,
    relaxations: &[Relaxation],
) -> Result<(), AcceptError> {
    for r in relaxations {
        let Some(value) = r.value else { continue };
        let default = Thresholds::DEFAULT.get(&r.name);
        let in_spec = airframe
            .acceptance
            .criteria
            .iter()
            .find(|(n, _)| *n == r.name);
        if let (Some(d), Some((_, spec_value))) = (default, in_spec)
            && value == d
        {
            return Err(AcceptError::Usage(format!(
                "--accept {}={value}: that is the default, and the spec's `[acceptance]` sets {spec_value}; to judge it at the default, remove `{}` from the spec's `[acceptance]`",
                r.name, r.name
            )));
        }
    }
    Ok(())
}

/// Loads `path` designed to its acceptance at the default thresholds, for the commands that
/// fly the controller (`simulate`, `verify`, `report`): the design they fly is the one
/// `generate` would emit. A refusal is said on stderr; the closest design is flown.
pub fn load_for_flight(path: &Path) -> Result<synth::DesignedSpec, synth::SpecError> {
    design_for_flight(synth::load(path)?)
}

/// [`load_for_flight`]'s design step on a spec already loaded (`report` checks its destination
/// between the two, so that a bad `--out` is refused before the search's seconds).
pub fn design_for_flight(
    loaded: synth::LoadedSpec,
) -> Result<synth::DesignedSpec, synth::SpecError> {
    let path = loaded.path.clone();
    let spec = synth::design_accepted(loaded, &Thresholds::DEFAULT)?;
    if let Some(a) = &spec.acceptance
        && a.verdict == Verdict::Refused
    {
        eprintln!(
            "warning: {}: acceptance refused ({}); flying the closest design, which `generate` would not emit",
            path.display(),
            a.cause.as_deref().unwrap_or("a criterion fails")
        );
    }
    Ok(spec)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_values_parse_and_bad_ones_say_what_was_expected() {
        let ok = parse(&["step_settling_s=4".into(), "helix_error_m".into()]).expect("valid");
        assert_eq!(ok[0].value, Some(4.0));
        assert_eq!(ok[1].value, None);
        let e = parse(&["settling".into()]).expect_err("unknown name");
        assert!(e.contains("step_settling_s"), "{e}");
        let e = parse(&["step_settling_s=-1".into()]).expect_err("negative");
        assert!(e.contains("finite positive"), "{e}");
        assert!(parse(&["step_settling_s=inf".into()]).is_err());
    }

    #[test]
    fn automatic_values_round_up_to_two_digits() {
        assert!((round_up_2(3.47) - 3.5).abs() < 1e-12);
        assert!((round_up_2(0.2157) - 0.22).abs() < 1e-12);
        assert!((round_up_2(11.1) - 12.0).abs() < 1e-12);
    }
}
