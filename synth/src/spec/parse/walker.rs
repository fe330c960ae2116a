//! The walker's primitives: reading one value of the span-annotated TOML tree as a table,
//! string, number (within its plausibility bound), array or vector, each problem recorded as a
//! located [`Diagnostic`] and the walk going on. The section parsers (`super`) are built on
//! these.

use std::ops::Range;

use nalgebra::Vector3;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::super::Diagnostic;
use super::super::bounds::Bound;

/// A value of the tree with its span.
pub(super) type Value<'i> = Spanned<DeValue<'i>>;

/// A value with the bytes it came from.
#[derive(Debug, Clone, Copy)]
pub(super) struct At<T> {
    pub(super) value: T,
    pub(super) span: (usize, usize),
}

impl<T> At<T> {
    pub(super) fn new(value: T, span: Range<usize>) -> Self {
        Self {
            value,
            span: (span.start, span.end),
        }
    }
    pub(super) fn range(&self) -> Range<usize> {
        self.span.0..self.span.1
    }
}

/// One per-rotor parameter as written in one table.
#[derive(Debug, Default, Clone, Copy)]
pub(super) enum Given {
    /// Not written here.
    #[default]
    Absent,
    /// Written but rejected (already reported); must not also be reported as missing.
    Invalid,
    /// Written and valid.
    Valid(At<f64>),
}

impl Given {
    pub(super) fn or(self, fallback: Given) -> Given {
        match self {
            Given::Absent => fallback,
            other => other,
        }
    }
    pub(super) fn valid(self) -> Option<At<f64>> {
        match self {
            Given::Valid(at) => Some(at),
            _ => None,
        }
    }
    pub(super) fn is_written(self) -> bool {
        !matches!(self, Given::Absent)
    }
}

#[derive(Default)]
pub(super) struct Walker {
    pub(super) diagnostics: Vec<Diagnostic>,
    /// Unknown fields with a close known name: `(the misspelt field, the one it likely meant)`.
    pub(super) typos: Vec<(String, String)>,
}

pub(super) fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

pub(super) fn type_name(value: &DeValue<'_>) -> &'static str {
    match value {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a datetime",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

/// The byte offset of the last `[` opening an array value (after `=` on its line, outside
/// strings and comments) that is still open at `at`, when the array starts on an earlier line.
pub(super) fn unclosed_bracket_before(text: &str, at: usize) -> Option<usize> {
    let at = at.min(text.len());
    let before = text.get(..at)?;
    let mut open: Vec<usize> = Vec::new();
    let mut offset = 0;
    for line in before.split_inclusive('\n') {
        let (mut in_string, mut after_equals) = (None::<char>, false);
        for (i, c) in line.char_indices() {
            match (in_string, c) {
                (Some(q), c) if c == q => in_string = None,
                (Some(_), _) => {}
                (None, '"' | '\'') => in_string = Some(c),
                (None, '#') => break,
                (None, '=') => after_equals = true,
                (None, '[') if after_equals || !open.is_empty() => open.push(offset + i),
                (None, ']') => {
                    open.pop();
                }
                _ => {}
            }
        }
        offset += line.len();
    }
    let last = *open.last()?;
    // Only a bracket from an earlier line: on the error's own line the message says enough.
    before[last..].contains('\n').then_some(last)
}

/// A number quoted as written: 1.6e-7 rather than 0.00000016.
pub(super) fn written(value: &Value<'_>, x: f64) -> String {
    match value.get_ref() {
        DeValue::Float(f) => f.as_str().to_string(),
        DeValue::Integer(i) => i.to_string(),
        _ => x.to_string(),
    }
}

pub(super) fn get<'a, 'i>(table: &'a DeTable<'i>, key: &str) -> Option<&'a Value<'i>> {
    table
        .iter()
        .find(|(k, _)| k.get_ref().as_ref() == key)
        .map(|(_, v)| v)
}

/// Every value `doc` writes, keyed by its dotted path as a diagnostic names it (`body.mass`,
/// `control.rate_hz`, `allocation.priority.roll`, `rotor[2].ct` with 1-based table numbers),
/// with the bytes of the value. Tables are walked into, not recorded themselves.
pub(super) fn written_values(
    doc: &DeTable<'_>,
) -> std::collections::BTreeMap<String, Range<usize>> {
    let mut out = std::collections::BTreeMap::new();
    for (key, value) in doc.iter() {
        record(key.get_ref().as_ref(), value, &mut out);
    }
    out
}

fn record(
    path: &str,
    value: &Value<'_>,
    out: &mut std::collections::BTreeMap<String, Range<usize>>,
) {
    match value.get_ref() {
        DeValue::Table(t) => {
            for (key, v) in t.iter() {
                record(&format!("{path}.{}", key.get_ref().as_ref()), v, out);
            }
        }
        DeValue::Array(items)
            if !items.is_empty()
                && items
                    .iter()
                    .all(|i| matches!(i.get_ref(), DeValue::Table(_))) =>
        {
            for (k, item) in items.iter().enumerate() {
                record(&format!("{path}[{}]", k + 1), item, out);
            }
        }
        _ => {
            out.insert(path.to_string(), value.span());
        }
    }
}

pub(super) fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (1, 11) | (2, 12) | (3, 13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

impl Walker {
    pub(super) fn error(&mut self, field: &str, span: Range<usize>, message: String) {
        self.diagnostics.push(Diagnostic::error(
            field,
            span,
            format!("`{field}`: {message}"),
        ));
    }

    pub(super) fn warning(&mut self, field: &str, span: Range<usize>, message: String) {
        self.diagnostics.push(Diagnostic::warning(
            field,
            span,
            format!("`{field}`: {message}"),
        ));
    }

    /// Reports keys of `table` not in `allowed`, suggesting the closest allowed one.
    pub(super) fn known_keys(&mut self, table: &DeTable<'_>, path: &str, allowed: &[&str]) {
        for (key, _) in table.iter() {
            let name = key.get_ref().as_ref();
            if allowed.contains(&name) {
                continue;
            }
            let closest = allowed
                .iter()
                .map(|a| (strsim::damerau_levenshtein(name, a), *a))
                .filter(|(d, a)| *d <= 2.max(a.len() / 3))
                .min();
            let list = allowed
                .iter()
                .map(|a| format!("`{a}`"))
                .collect::<Vec<_>>()
                .join(", ");
            let hint = match closest {
                Some((_, a)) => format!("did you mean `{a}`? "),
                None => String::new(),
            };
            let field = join(path, name);
            if let Some((_, meant)) = closest {
                self.typos.push((field.clone(), join(path, meant)));
            }
            self.error(
                &field,
                key.span(),
                format!("unknown field; {hint}expected one of {list}"),
            );
        }
    }

    pub(super) fn table<'a, 'i>(
        &mut self,
        field: &str,
        value: &'a Value<'i>,
    ) -> Option<&'a DeTable<'i>> {
        match value.get_ref() {
            DeValue::Table(t) => Some(t),
            other => {
                self.error(
                    field,
                    value.span(),
                    format!("found {}, expected a table", type_name(other)),
                );
                None
            }
        }
    }

    pub(super) fn string<'a>(&mut self, field: &str, value: &'a Value<'_>) -> Option<&'a str> {
        match value.get_ref() {
            DeValue::String(s) => Some(s.as_ref()),
            other => {
                self.error(
                    field,
                    value.span(),
                    format!("found {}, expected a string", type_name(other)),
                );
                None
            }
        }
    }

    /// A finite number (TOML integer or float).
    pub(super) fn number(&mut self, field: &str, value: &Value<'_>) -> Option<f64> {
        match value.get_ref() {
            DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
                Ok(n) => Some(n as f64),
                Err(_) => {
                    self.error(
                        field,
                        value.span(),
                        format!("found the integer {i}, which does not fit in 64 bits"),
                    );
                    None
                }
            },
            DeValue::Float(f) => match f.as_str().parse::<f64>() {
                Ok(x) if x.is_finite() => Some(x),
                _ => {
                    self.error(
                        field,
                        value.span(),
                        format!("found {}, expected a finite number", f.as_str()),
                    );
                    None
                }
            },
            other => {
                self.error(
                    field,
                    value.span(),
                    format!("found {}, expected a number", type_name(other)),
                );
                None
            }
        }
    }

    /// A finite number satisfying `ok`, described by `expected` in the error.
    pub(super) fn number_where(
        &mut self,
        field: &str,
        value: &Value<'_>,
        ok: fn(f64) -> bool,
        expected: &str,
    ) -> Option<f64> {
        let x = self.number(field, value)?;
        if ok(x) {
            Some(x)
        } else {
            self.error(
                field,
                value.span(),
                format!("found {}, expected {expected}", written(value, x)),
            );
            None
        }
    }

    /// A finite number within a plausibility bound.
    pub(super) fn bounded(&mut self, field: &str, value: &Value<'_>, bound: &Bound) -> Option<f64> {
        let x = self.number(field, value)?;
        if bound.contains(x) {
            return Some(x);
        }
        self.error(
            field,
            value.span(),
            format!("found {}, expected {}", written(value, x), bound.expected()),
        );
        None
    }

    pub(super) fn array<'a, 'i>(
        &mut self,
        field: &str,
        value: &'a Value<'i>,
        expected: &str,
    ) -> Option<&'a [Value<'i>]> {
        match value.get_ref() {
            DeValue::Array(items) => Some(items),
            other => {
                self.error(
                    field,
                    value.span(),
                    format!("found {}, expected {expected}", type_name(other)),
                );
                None
            }
        }
    }

    /// Three finite numbers.
    pub(super) fn vector3(
        &mut self,
        field: &str,
        value: &Value<'_>,
        what: &str,
    ) -> Option<Vector3<f64>> {
        let expected = format!("{what}: an array of 3 numbers");
        let items = self.array(field, value, &expected)?;
        if items.len() != 3 {
            self.error(
                field,
                value.span(),
                format!(
                    "found an array of {} items, expected {expected}",
                    items.len()
                ),
            );
            return None;
        }
        let mut out = Vector3::zeros();
        let mut ok = true;
        for (i, item) in items.iter().enumerate() {
            match self.number(&format!("{field}[{i}]"), item) {
                Some(x) => out[i] = x,
                None => ok = false,
            }
        }
        ok.then_some(out)
    }
}
