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
        Some(path) => match crate::cli::write_atomically(path, text) {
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
) -> ExitCode {
    let text = match std::fs::read_to_string(params_path) {
        Ok(t) => t,
        Err(e) => {
            return user_error(format!(
                "{}: cannot read the PX4 parameters: {e}",
                params_path.display()
            ));
        }
    };
    let set = match params::parse(&text) {
        Ok(s) => s,
        Err(errors) => {
            for e in &errors {
                eprintln!("error: {}:{e}", params_path.display());
            }
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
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
                eprintln!("error: {}: {e}", params_path.display());
            }
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    for n in &notes {
        eprintln!("note: {}: {n}", params_path.display());
    }
    // The result must be a spec rotorgen accepts before anything is written.
    let label = out.map_or_else(
        || Path::new("<imported spec>").to_path_buf(),
        Path::to_path_buf,
    );
    if let Err(e) = synth::spec::load_str(&label, spec_text.clone()) {
        eprint!("{}", crate::diagnostics::render_spec_error(&e));
        return user_error(format!(
            "{}: the imported airframe is not a valid spec (see above); nothing was written",
            params_path.display()
        ));
    }
    emit(&spec_text, out)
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
