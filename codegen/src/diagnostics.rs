//! Renders spec problems for people (miette snippets) and machines (JSON), with file:line:column.

use std::fmt;
use std::io::IsTerminal;
use std::path::Path;

use miette::{GraphicalReportHandler, GraphicalTheme, LabeledSpan, NamedSource, SourceSpan};
use serde::Serialize;
use synth::spec::{Diagnostic, Severity, SpecError};

/// One spec problem located in its file, ready for display.
#[derive(Debug)]
struct Located {
    headline: String,
    severity: Severity,
    label: String,
    span: SourceSpan,
    source: NamedSource<String>,
}

impl fmt::Display for Located {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.headline)
    }
}

impl std::error::Error for Located {}

impl miette::Diagnostic for Located {
    fn severity(&self) -> Option<miette::Severity> {
        Some(match self.severity {
            Severity::Error => miette::Severity::Error,
            Severity::Warning => miette::Severity::Warning,
        })
    }

    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Some(&self.source)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        Some(Box::new(std::iter::once(LabeledSpan::new_with_span(
            Some(self.label.clone()),
            self.span,
        ))))
    }
}

/// A diagnostic as JSON: where, what, how bad.
#[derive(Debug, Clone, Serialize)]
pub struct DiagnosticJson {
    /// "error" or "warning".
    pub severity: &'static str,
    /// Spec file as given.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// Dotted field path.
    pub field: String,
    /// The message.
    pub message: String,
}

/// `path:line:column: message` for one diagnostic.
pub fn headline(path: &Path, text: &str, d: &Diagnostic) -> String {
    let (line, column) = d.line_column(text);
    format!("{}:{line}:{column}: {}", path.display(), d.message)
}

/// The JSON form of `d`.
pub fn to_json(path: &Path, text: &str, d: &Diagnostic) -> DiagnosticJson {
    let (line, column) = d.line_column(text);
    DiagnosticJson {
        severity: match d.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        },
        file: path.display().to_string(),
        line,
        column,
        field: d.field.clone(),
        message: d.message.clone(),
    }
}

fn handler() -> GraphicalReportHandler {
    let theme = if std::io::stderr().is_terminal() {
        GraphicalTheme::unicode()
    } else {
        GraphicalTheme::unicode_nocolor()
    };
    GraphicalReportHandler::new_themed(theme).with_context_lines(1)
}

/// Longest line, in bytes, shown in a snippet.
const MAX_SNIPPET_LINE: usize = 1000;

/// Whether every line a snippet of `start..end` shows (with one line of context on each side)
/// is short enough to render.
fn snippet_fits(text: &str, start: usize, end: usize) -> bool {
    if !(text.is_char_boundary(start) && text.is_char_boundary(end)) {
        return false;
    }
    let from = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let from = text[..from.saturating_sub(1)]
        .rfind('\n')
        .map_or(0, |i| i + 1);
    let to = text[end..].find('\n').map_or(text.len(), |i| end + i);
    let to = text[(to + 1).min(text.len())..]
        .find('\n')
        .map_or(text.len(), |i| to + 1 + i);
    text[from..to]
        .split('\n')
        .all(|line| line.len() <= MAX_SNIPPET_LINE)
}

/// Renders diagnostics with a source snippet each, in file order.
pub fn render(path: &Path, text: &str, diagnostics: &[Diagnostic]) -> String {
    let handler = handler();
    let mut out = String::new();
    for d in diagnostics {
        let start = d.span.start.min(text.len());
        let end = d.span.end.clamp(start, text.len());
        if !snippet_fits(text, start, end) {
            // miette's renderer cannot format columns past 65,535 (it panics), and a snippet of
            // a line that long would not help anyone: give the located headline alone.
            out.push_str(&format!(
                "  × {}\n    (the line is too long to show; the position above locates it)\n",
                headline(path, text, d)
            ));
            continue;
        }
        let located = Located {
            headline: headline(path, text, d),
            severity: d.severity,
            label: d.field.clone(),
            span: (start, end - start).into(),
            source: NamedSource::new(path.display().to_string(), text.to_string()),
        };
        if handler.render_report(&mut out, &located).is_err() {
            // Rendering into a String only fails on a formatter bug; keep the essential line.
            out.push_str(&located.headline);
            out.push('\n');
        }
    }
    out
}

/// Renders any spec error: located problems with snippets, file-level ones as one line.
pub fn render_spec_error(err: &SpecError) -> String {
    match err {
        SpecError::Invalid {
            path,
            text,
            diagnostics,
        } => {
            let errors = diagnostics.iter().filter(|d| d.is_error()).count();
            let mut out = render(path, text, diagnostics);
            out.push_str(&format!(
                "error: {}: {errors} problem{} found; nothing was written\n",
                path.display(),
                if errors == 1 { "" } else { "s" }
            ));
            out
        }
        other => format!("error: {other}\n"),
    }
}
