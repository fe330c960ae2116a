//! Problems found in a spec file, located by byte span so a front end can show file, line and column.

use std::ops::Range;

/// How bad a problem is: errors stop the toolchain, warnings are reported and ignored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// The spec is unusable; nothing is generated.
    Error,
    /// Legal but suspicious; the user should look.
    Warning,
}

/// One problem in a spec, tied to the field and the bytes of the file it concerns.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// Dotted path of the field, e.g. `body.mass`, `rotor[2].axis`, or `layout` for a whole section.
    pub field: String,
    /// Byte range in the spec text the problem points at (empty at 0 for the whole file).
    pub span: Range<usize>,
    /// What was found and what was expected, in one sentence.
    pub message: String,
}

impl Diagnostic {
    /// An error at `span` about `field`.
    pub fn error(field: impl Into<String>, span: Range<usize>, message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Error,
            field: field.into(),
            span,
            message: message.into(),
        }
    }

    /// A warning at `span` about `field`.
    pub fn warning(
        field: impl Into<String>,
        span: Range<usize>,
        message: impl Into<String>,
    ) -> Self {
        Self {
            severity: Severity::Warning,
            ..Self::error(field, span, message)
        }
    }

    /// Whether this diagnostic stops the toolchain.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// 1-based line and column (in characters) of the start of the span within `text`.
    pub fn line_column(&self, text: &str) -> (usize, usize) {
        line_column(text, self.span.start)
    }
}

/// 1-based line and column (in characters) of byte `offset` in `text`; offsets past the end or inside
/// a multi-byte character are clamped to the nearest preceding character boundary.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_column_counts_from_one_and_in_characters() {
        let text = "a = 1\nbé = 2\n";
        assert_eq!(line_column(text, 0), (1, 1));
        assert_eq!(line_column(text, 4), (1, 5));
        assert_eq!(line_column(text, 6), (2, 1));
        // 'é' is two bytes; the '=' after it is the 4th character of line 2.
        let eq = text.rfind('=').unwrap_or(0);
        assert_eq!(line_column(text, eq), (2, 4));
        assert_eq!(line_column(text, 10_000), (3, 1));
    }
}
