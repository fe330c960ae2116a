//! `rotorgen report`: a self-contained HTML page (askama, inline SVG, no network) with the
//! figures an engineer adopting a generated controller wants to see, and the SVG files it
//! embeds. Every number comes from `synth`; the simulations fly the runtime cascade with the
//! constants the generated crate holds (its tests assert they are equal).

pub mod estimation;
pub mod figures;
pub mod plot;
pub mod seeds;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use askama::Template;

/// Marker in every report page, so a later report may replace the directory.
pub const MARKER: &str = "rotorgen-report";

/// One figure of the page.
pub struct Figure {
    /// Element id and file stem.
    pub id: String,
    /// Caption.
    pub caption: String,
    /// The SVG text.
    pub svg: String,
}

/// A section of the page.
pub struct Section {
    /// Heading.
    pub title: String,
    /// Paragraph above the figures.
    pub text: String,
    /// Tables (header row, then rows).
    pub tables: Vec<Table>,
    /// Figures.
    pub figures: Vec<Figure>,
}

/// A table of text cells.
pub struct Table {
    /// Caption.
    pub caption: String,
    /// Header cells.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
}

#[derive(Template)]
#[template(path = "report/report.html")]
struct Page<'a> {
    marker: &'a str,
    name: &'a str,
    description: &'a str,
    source: &'a str,
    sections: &'a [Section],
    figure_count: usize,
}

/// The report's files: `report.html` and `figures/<id>.svg`, by relative path.
pub fn render(
    name: &str,
    description: &str,
    source: &str,
    sections: &[Section],
) -> Result<BTreeMap<String, String>, String> {
    let figure_count = sections.iter().map(|s| s.figures.len()).sum();
    let page = Page {
        marker: MARKER,
        name,
        description,
        source,
        sections,
        figure_count,
    }
    .render()
    .map_err(|e| format!("report template failed: {e}"))?;
    let mut files = BTreeMap::new();
    files.insert("report.html".to_string(), page);
    for s in sections {
        for f in &s.figures {
            files.insert(format!("figures/{}.svg", f.id), f.svg.clone());
        }
    }
    Ok(files)
}

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The directory holds something that is not a rotorgen report.
    #[error("{}: exists and is not a rotorgen report; refusing to replace it, choose another --out", .0.display())]
    NotAReport(PathBuf),
    /// The file system refused.
    #[error("{}: {}", path.display(), crate::generate::fsio::io_message(source))]
    Io {
        /// Where.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> WriteError + '_ {
    move |source| WriteError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `files` as the directory `dir`, whole or not at all: assembled beside it, then
/// swapped in. A previous report there is replaced; anything else is left alone. Errors name
/// `dir`, never the hidden staging directory beside it.
pub fn write(files: &BTreeMap<String, String>, dir: &Path) -> Result<(), WriteError> {
    write_staged(files, dir).map_err(|e| match e {
        WriteError::Io { source, .. } => WriteError::Io {
            path: dir.to_path_buf(),
            source,
        },
        other => other,
    })
}

fn write_staged(files: &BTreeMap<String, String>, dir: &Path) -> Result<(), WriteError> {
    if dir.exists() {
        let is_report =
            synth::spec::read::read_bounded(&dir.join("report.html"), 256 * 1024 * 1024, "256 MiB")
                .is_ok_and(|t| String::from_utf8_lossy(&t).contains(MARKER));
        let empty = std::fs::read_dir(dir).map_err(io(dir))?.next().is_none();
        if !is_report && !empty {
            return Err(WriteError::NotAReport(dir.to_path_buf()));
        }
    }
    let as_write = |(path, source)| WriteError::Io { path, source };
    let staged = crate::generate::fsio::stage_dir(dir, files).map_err(as_write)?;
    crate::generate::fsio::replace_dir(staged, dir).map_err(as_write)?;
    Ok(())
}

/// Runs `rotorgen report`.
pub fn run(
    spec_path: &Path,
    out: Option<&Path>,
    runs: u64,
    truth: Option<synth::model::TruthAero>,
) -> std::process::ExitCode {
    use crate::cli::{EXIT_INTERNAL, EXIT_USER_ERROR};
    use std::process::ExitCode;
    if runs > 100_000 {
        eprintln!("error: --runs: found {runs}, expected 0 to 100000");
        return ExitCode::from(EXIT_USER_ERROR);
    }
    let spec_error = |e: &synth::SpecError| {
        eprint!("{}", crate::diagnostics::render_spec_error(e));
        ExitCode::from(EXIT_USER_ERROR)
    };
    // Loaded first (the default destination is named after the airframe) and designed only
    // once the destination is known to be usable: a bad `--out` is refused before the
    // acceptance search's seconds and the simulation's minutes.
    let loaded = match synth::load(spec_path) {
        Ok(s) => s,
        Err(e) => return spec_error(&e),
    };
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| Path::new("reports").join(&loaded.airframe.name));
    if let Err(e) = crate::destination::directory(&dir) {
        eprintln!("error: --out: {e}");
        return ExitCode::from(EXIT_USER_ERROR);
    }
    let spec = match crate::accept_arg::design_for_flight(loaded) {
        Ok(s) => s,
        Err(e) => return spec_error(&e),
    };
    let sections = match figures::sections(&spec, runs, truth) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {}: {e}", spec_path.display());
            return ExitCode::from(EXIT_INTERNAL);
        }
    };
    let source = spec_path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let description = spec.airframe.description.clone().unwrap_or_default();
    let files = match render(&spec.airframe.name, &description, &source, &sections) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_INTERNAL);
        }
    };
    match write(&files, &dir) {
        Ok(()) => {
            crate::cli::print_stdout(&format!(
                "{}: {} ({} figures)",
                spec_path.display(),
                dir.join("report.html").display(),
                files.len() - 1
            ));
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: --out: {e}");
            ExitCode::from(EXIT_USER_ERROR)
        }
    }
}
