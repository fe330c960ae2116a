//! `rotorgen import px4` and `rotorgen export px4`.

use std::path::Path;
use std::process::ExitCode;

use crate::cli::{EXIT_INTERNAL, EXIT_USER_ERROR};
use crate::px4::{self, ImportOptions, params};

fn user_error(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(EXIT_USER_ERROR)
}

fn emit(text: &str, out: Option<&Path>) -> ExitCode {
    match out {
        Some(path) => match crate::generate::fsio::write_atomically(path, text) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => user_error(format!("--out: cannot write {}: {e}", path.display())),
        },
        None => {
            if crate::cli::print_stdout(text) {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(EXIT_INTERNAL)
            }
        }
    }
}

/// Loads a spec for export or as an import's base: its airframe, limits and sections, with no
/// controller designed (neither needs gains, and an airframe whose default tuning misses the
/// margins is still one `check` may pass).
fn load_spec(path: &Path) -> Result<synth::LoadedSpec, ExitCode> {
    synth::load(path).map_err(|e| {
        eprint!("{}", crate::diagnostics::render_spec_error(&e));
        ExitCode::from(EXIT_USER_ERROR)
    })
}

/// `rotorgen import px4 PARAMS ...`.
pub fn import(
    params_path: &Path,
    base: Option<&Path>,
    name: Option<&str>,
    omega_max: Option<f64>,
    out: Option<&Path>,
    verbose: bool,
) -> ExitCode {
    // Before the import's checks, which may run the acceptance search (`acceptable`).
    if let Some(path) = out
        && let Err(m) = crate::destination::file(path)
    {
        return user_error(format!("--out: {m}"));
    }
    let text = match read_params(params_path) {
        Ok(t) => t,
        Err(message) => return user_error(message),
    };
    let set = match params::parse(&text) {
        Ok(s) => s,
        Err(errors) => {
            for e in &errors {
                eprintln!("error: {}", at(params_path, &e.to_string()));
            }
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    for n in &set.notes {
        eprintln!("note: {}", at(params_path, n));
    }
    let base = match base.map(load_spec).transpose() {
        Ok(b) => b,
        Err(code) => return code,
    };
    let options = ImportOptions {
        base: base.as_ref(),
        name: name.map(str::to_string),
        omega_max,
    };
    let (spec_text, notes) = match px4::import(&set, params_path, &options) {
        Ok(r) => r,
        Err(errors) => {
            for e in &errors {
                eprintln!("error: {}", at(params_path, e));
            }
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    // PX4's defaults for PZ, the axis, CT and KM are the norm, not news: one line unless asked.
    let (defaults, other): (Vec<&String>, Vec<&String>) = notes
        .iter()
        .partition(|n| n.contains("not given: PX4's default"));
    for n in other {
        eprintln!("note: {}", at(params_path, n));
    }
    if verbose || defaults.len() <= 1 {
        for n in &defaults {
            eprintln!("note: {}: {n}", params_path.display());
        }
    } else {
        eprintln!(
            "note: {}: {} parameters not given took PX4's defaults (--verbose lists them)",
            params_path.display(),
            defaults.len()
        );
    }
    // The result must be a spec rotorgen accepts before anything is written. Its problems are
    // reported at the parameter-file lines they come from: the spec was never written, so a
    // position in it would point nowhere.
    let label = Path::new("<imported spec>");
    if let Err(e) = acceptable(label, &spec_text) {
        if let synth::SpecError::Invalid { diagnostics, .. } = &e {
            // A bad --omega-max is the flag's problem, said once, not every rotor's.
            let errors: Vec<_> = diagnostics.iter().filter(|d| d.is_error()).collect();
            let flag_wrong =
                omega_max.is_some() && errors.iter().any(|d| d.field.ends_with(".omega_max"));
            // ct = CT / omega_max^2, so a wrong --omega-max breaks every ct as well.
            let from_flag = |d: &&&synth::spec::Diagnostic| {
                flag_wrong && (d.field.ends_with(".omega_max") || d.field.ends_with(".ct"))
            };
            if let (true, Some(w), Some(d)) = (
                flag_wrong,
                omega_max,
                errors.iter().find(|d| d.field.ends_with(".omega_max")),
            ) {
                let what = d
                    .message
                    .split_once(": ")
                    .map_or(d.message.as_str(), |(_, m)| m);
                eprintln!(
                    "error: --omega-max {w}: {what} (the ct it gives each rotor, PX4's CT / omega_max^2, is then out of range too)"
                );
            }
            for d in errors.iter().filter(|d| !from_flag(d)) {
                let line = source_line(&set, &d.field);
                // The message names its field already (`rotor[2].position`: ...).
                eprintln!(
                    "error: {}:{line}:1: the imported airframe: {}",
                    params_path.display(),
                    d.message
                );
            }
        } else {
            eprintln!("error: {e}");
        }
        return user_error(format!(
            "{}: the imported airframe is not a valid spec (see above); nothing was written",
            params_path.display()
        ));
    }
    emit(&spec_text, out)
}

/// Whether `check` takes the imported spec: it loads and some tuning of its design keeps the
/// margins. The default tuning is tried first, which flies nothing; only when it misses the
/// margins does the acceptance search decide, as `check`'s does (another tuning may keep them:
/// the 25 kg coaxial X8 of `tests/acceptance/`, exported and imported back onto itself, was
/// refused here as "not a valid spec" until 2026-12-25). The error is the search's, located as
/// `check` locates it.
fn acceptable(label: &Path, spec_text: &str) -> Result<(), synth::SpecError> {
    let loaded = synth::load_str(label, spec_text.to_string())?;
    if synth::design(loaded.clone()).is_ok() {
        return Ok(());
    }
    synth::design_accepted(loaded, &synth::verify::Thresholds::DEFAULT).map(|_| ())
}

/// `FILE:LINE:1: message` for a message about one line (`line N: ...` from the reader and the
/// converter), the same shape as a spec's `FILE:LINE:COLUMN:`; `FILE: message` otherwise.
fn at(path: &Path, message: &str) -> String {
    let located = message.strip_prefix("line ").and_then(|rest| {
        let (n, text) = rest.split_once(": ")?;
        let n: usize = n.parse().ok()?;
        Some(format!("{}:{n}:1: {text}", path.display()))
    });
    located.unwrap_or_else(|| format!("{}: {message}", path.display()))
}

/// Largest parameter file read, bytes: a full PX4 parameter dump is about 60 KB.
const MAX_PARAMS_BYTES: u64 = 1024 * 1024;

/// The parameter file's text, read with its size limit applied while reading; errors name the
/// file, and a UTF-8 error its line and column.
fn read_params(path: &Path) -> Result<String, String> {
    let bytes = synth::spec::read::read_bounded(path, MAX_PARAMS_BYTES, "1 MiB")
        .map_err(|e| format!("{}: cannot read the PX4 parameters: {e}", path.display()))?;
    String::from_utf8(bytes).map_err(|err| {
        let offset = err.utf8_error().valid_up_to();
        let valid = String::from_utf8_lossy(&err.as_bytes()[..offset]).into_owned();
        let (line, column) = synth::spec::line_column(&valid, offset);
        format!(
            "{}:{line}:{column}: the PX4 parameters are not valid UTF-8 text (byte {offset}); expected a text file",
            path.display()
        )
    })
}

/// The parameter-file line behind a field of the imported spec: a rotor's own table comes from
/// its `CA_ROTORn_*` parameters, everything else from the rotor count (and the base spec).
fn source_line(set: &params::ParamSet, field: &str) -> usize {
    let rotor = field
        .strip_prefix("rotor[")
        .and_then(|rest| rest.split(']').next())
        .and_then(|k| k.parse::<usize>().ok());
    let line_of = |name: &str| set.params.get(name).map(|p| p.line);
    rotor
        .and_then(|k| {
            let prefix = format!("CA_ROTOR{}_", k.saturating_sub(1));
            set.params
                .iter()
                .filter(|(name, _)| name.starts_with(&prefix))
                .map(|(_, p)| p.line)
                .min()
        })
        .or_else(|| line_of("CA_ROTOR_COUNT"))
        .unwrap_or(1)
}

/// Export formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// QGroundControl parameter file (`vehicle component NAME VALUE TYPE`).
    Params,
    /// Airframe start-up script lines (`param set-default NAME VALUE`).
    Script,
}

/// `rotorgen export px4 SPEC ...`.
pub fn export(spec: &Path, format: ExportFormat, out: Option<&Path>) -> ExitCode {
    let spec = match load_spec(spec) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let entries = match px4::export(&spec) {
        Ok(e) => e,
        Err(m) => {
            return user_error(format!(
                "{}: cannot export to PX4: {m}",
                spec.path.display()
            ));
        }
    };
    let header = px4::export_header(&spec);
    let text = match format {
        ExportFormat::Params => params::ground_station(&header, &entries),
        ExportFormat::Script => params::script(&header, &entries),
    };
    emit(&text, out)
}
