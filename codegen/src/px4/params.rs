//! Reading PX4 parameters from a ground-station parameter file (QGroundControl's
//! `vehicle component NAME VALUE TYPE` lines, tab separated, `#` comments) or from an airframe
//! start-up script (`param set-default NAME VALUE` / `param set NAME VALUE`; other shell lines
//! are ignored), and writing both.

use std::collections::BTreeMap;

/// Where the parameters came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// QGroundControl parameter file.
    GroundStation,
    /// Airframe start-up script.
    Script,
}

/// One parameter and the line that set it.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Value.
    pub value: f64,
    /// 1-based line number.
    pub line: usize,
}

/// A parsed parameter file.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    /// The format it was in.
    pub format: Format,
    /// Parameters by name.
    pub params: BTreeMap<String, Param>,
    /// Scripts a start-up script includes (`. ${R}etc/init.d/rc.mc_defaults`), by line: not
    /// followed (rotorgen reads one file).
    pub includes: Vec<(usize, String)>,
    /// Legacy mixers a start-up script names (`set MIXER quad_x`, PX4 before 1.13), by line;
    /// `skip` and `none` are left out.
    pub mixers: Vec<(usize, String)>,
    /// What the reader did not apply and says so: each line once.
    pub notes: Vec<String>,
}

/// A problem at one line of a parameter file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct LineError {
    /// 1-based line number.
    pub line: usize,
    /// What was wrong and what was expected.
    pub message: String,
}

fn is_param_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 16
        && s.chars()
            .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
        && s.starts_with(|c: char| c.is_ascii_uppercase())
}

fn number(text: &str, name: &str, line: usize) -> Result<f64, LineError> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(LineError {
            line,
            message: format!("{name}: found {text:?}, expected a finite number"),
        }),
    }
}

/// `vehicle component NAME VALUE TYPE` with numeric vehicle, component and type.
fn is_ground_station_line(c: &str) -> bool {
    let fields: Vec<&str> = c.split_whitespace().collect();
    matches!(fields.as_slice(), [vehicle, component, _, _, kind]
        if vehicle.parse::<u32>().is_ok()
            && component.parse::<u32>().is_ok()
            && kind.parse::<u32>().is_ok())
}

fn content(line: &str) -> &str {
    line.split('#').next().unwrap_or("").trim()
}

/// Parses `text`, reporting every problem with its line.
pub fn parse(text: &str) -> Result<ParamSet, Vec<LineError>> {
    let script = text.starts_with("#!")
        || text.lines().any(|l| {
            let c = content(l);
            c.starts_with("param set ")
                || c.starts_with("param set-default ")
                || c.starts_with(". ")
                || c.starts_with("set MIXER")
        });
    let format = if script {
        Format::Script
    } else {
        Format::GroundStation
    };
    if script
        && let Some((i, l)) = text
            .lines()
            .enumerate()
            .find(|(_, l)| is_ground_station_line(content(l)))
    {
        // A script line among ground-station lines would otherwise make every tab-separated
        // line look like shell and be skipped ("CA_ROTOR_COUNT is missing").
        let script_line = text
            .lines()
            .position(|l| {
                let c = content(l);
                c.starts_with("param set ") || c.starts_with("param set-default ")
            })
            .map_or(0, |p| p + 1);
        return Err(vec![LineError {
            line: i + 1,
            message: format!(
                "found the parameter-file line {:?} in a file that also has start-up script lines (`param set`, first at line {script_line}); expected one format: `vehicle component NAME VALUE TYPE` lines or `param set-default NAME VALUE` lines",
                content(l)
            ),
        }]);
    }
    let mut params: BTreeMap<String, Param> = BTreeMap::new();
    let mut errors = Vec::new();
    let (mut includes, mut mixers, mut notes) = (Vec::new(), Vec::new(), Vec::new());
    // Open `if` blocks: the line each opened at and its condition.
    let mut conditions: Vec<(usize, String)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let c = content(raw);
        if c.is_empty() {
            continue;
        }
        let fields: Vec<&str> = c.split_whitespace().collect();
        if format == Format::Script
            && let Some(handled) = shell_line(
                &fields,
                c,
                line,
                &mut includes,
                &mut mixers,
                &mut conditions,
            )
        {
            if let Some(note) = handled {
                notes.push(note);
            }
            continue;
        }
        let (name, value) = match format {
            Format::Script => match fields.as_slice() {
                ["param", "set" | "set-default", name, value] => (*name, *value),
                ["param", "set" | "set-default", ..] => {
                    errors.push(LineError {
                        line,
                        message: format!(
                            "found {c:?}, expected `param set NAME VALUE` or `param \
                             set-default NAME VALUE`"
                        ),
                    });
                    continue;
                }
                // Shell around the parameters (`. ${R}etc/init.d/...`, `set MIXER ...`, `if`).
                _ => continue,
            },
            Format::GroundStation => match fields.as_slice() {
                [vehicle, component, name, value, kind]
                    if vehicle.parse::<u32>().is_ok()
                        && component.parse::<u32>().is_ok()
                        && kind.parse::<u32>().is_ok() =>
                {
                    (*name, *value)
                }
                _ => {
                    errors.push(LineError {
                        line,
                        message: format!(
                            "found {c:?}: not a parameter-file line (`vehicle component NAME \
                             VALUE TYPE`, tab separated) nor a start-up script line (`param \
                             set-default NAME VALUE`); expected one of those formats"
                        ),
                    });
                    continue;
                }
            },
        };
        if !is_param_name(name) {
            errors.push(LineError {
                line,
                message: format!(
                    "found parameter name {name:?}, expected upper-case letters, digits and _ \
                     (at most 16)"
                ),
            });
            continue;
        }
        let value = match number(value, name, line) {
            Ok(v) => v,
            Err(e) => {
                errors.push(e);
                continue;
            }
        };
        // PX4 evaluates a condition rotorgen cannot (the board, an autoconfig flag): a
        // geometry parameter inside one would be applied or not by chance, so it is refused.
        if let Some((opened, condition)) = conditions.last()
            && name.starts_with("CA_")
        {
            // One error per block, at its first geometry parameter.
            if !errors
                .iter()
                .any(|e: &LineError| e.message.contains(&format!("opened at line {opened}:")))
            {
                errors.push(LineError {
                    line,
                    message: format!(
                        "{name} is set inside the conditional block `{condition}` opened at line {opened}: rotorgen does not evaluate start-up script conditions, so it cannot tell whether PX4 applies it or the CA_ parameters after it in the block; expected the CA_ parameters outside `if` blocks (or export them from QGroundControl as a parameter file)"
                    ),
                });
            }
            continue;
        }
        if let Some(first) = params.get(name) {
            errors.push(LineError {
                line,
                message: format!(
                    "{name} is set again (first at line {}); expected each parameter once",
                    first.line
                ),
            });
            continue;
        }
        params.insert(name.to_string(), Param { value, line });
    }
    if let Some((opened, condition)) = conditions.last() {
        errors.push(LineError {
            line: *opened,
            message: format!("the conditional block `{condition}` is never closed; expected `fi`"),
        });
    }
    if errors.is_empty() {
        Ok(ParamSet {
            format,
            params,
            includes,
            mixers,
            notes,
        })
    } else {
        Err(errors)
    }
}

/// A start-up script's shell line other than `param set`: `Some(note)` when it is handled
/// (an include or a mixer recorded, a conditional block opened or closed, other shell
/// skipped), `None` for a `param` line, which the caller reads.
fn shell_line(
    fields: &[&str],
    c: &str,
    line: usize,
    includes: &mut Vec<(usize, String)>,
    mixers: &mut Vec<(usize, String)>,
    conditions: &mut Vec<(usize, String)>,
) -> Option<Option<String>> {
    match fields {
        ["param", ..] => None,
        ["." | "source" | "sh", target, ..] => {
            includes.push((line, (*target).to_string()));
            Some(Some(format!(
                "line {line}: `{c}` includes another script, which is not followed: rotorgen reads this file only"
            )))
        }
        ["set", "MIXER" | "MIXER_AUX", name, ..] => {
            if !matches!(*name, "skip" | "none") {
                mixers.push((line, (*name).to_string()));
            }
            Some(None)
        }
        ["if", ..] => {
            conditions.push((line, c.trim_end_matches("; then").to_string()));
            Some(None)
        }
        ["fi", ..] => {
            conditions.pop();
            Some(None)
        }
        // `then`, `else`, variable assignments, `echo`, ...: shell that sets no parameter.
        _ => Some(None),
    }
}

/// A parameter to write: name, value, and whether PX4 stores it as an integer.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Name.
    pub name: String,
    /// Value.
    pub value: f64,
    /// INT32 (else FLOAT).
    pub integer: bool,
}

fn value_text(e: &Entry) -> String {
    if e.integer {
        format!("{}", e.value.round() as i64)
    } else {
        // Shortest text that reads back to the same f64.
        format!("{}", e.value)
    }
}

/// The entries as a QGroundControl parameter file (vehicle 1, component 1; MAVLink types 6
/// for INT32 and 9 for FLOAT).
pub fn ground_station(header: &str, entries: &[Entry]) -> String {
    let mut out = String::new();
    for l in header.lines() {
        out.push_str(&format!("# {l}\n"));
    }
    out.push_str("#\n# Vehicle-Id\tComponent-Id\tName\tValue\tType\n");
    for e in entries {
        out.push_str(&format!(
            "1\t1\t{}\t{}\t{}\n",
            e.name,
            value_text(e),
            if e.integer { 6 } else { 9 }
        ));
    }
    out
}

/// The entries as airframe start-up script lines.
pub fn script(header: &str, entries: &[Entry]) -> String {
    let mut out = String::new();
    for l in header.lines() {
        out.push_str(&format!("# {l}\n"));
    }
    for e in entries {
        out.push_str(&format!("param set-default {} {}\n", e.name, value_text(e)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_formats_parse_and_shell_lines_are_ignored() {
        let gs = parse("# comment\n1\t1\tCA_ROTOR_COUNT\t4\t6\n1\t1\tCA_ROTOR0_PX\t0.15\t9\n")
            .expect("parses");
        assert_eq!(gs.format, Format::GroundStation);
        assert_eq!(gs.params["CA_ROTOR0_PX"].value, 0.15);
        let sc = parse(". ${R}etc/init.d/rc.mc_defaults\nset MIXER skip\nparam set-default CA_ROTOR_COUNT 4\n\tparam set CA_ROTOR0_KM -0.05\n")
            .expect("parses");
        assert_eq!(sc.format, Format::Script);
        assert_eq!(
            sc.params["CA_ROTOR0_KM"],
            Param {
                value: -0.05,
                line: 4
            }
        );
    }

    #[test]
    fn every_bad_line_is_reported_with_its_number() {
        let errors = parse("1\t1\tCA_ROTOR_COUNT\tfour\t6\nhello world\n1\t1\tCA_ROTOR_COUNT\t4\t6\n1\t1\tCA_ROTOR_COUNT\t4\t6\n")
            .expect_err("bad");
        let lines: Vec<usize> = errors.iter().map(|e| e.line).collect();
        assert_eq!(lines, vec![1, 2, 4]);
        assert!(errors[0].message.contains("expected a finite number"));
        assert!(errors[1].message.contains("expected one of those formats"));
        assert!(errors[2].message.contains("first at line 3"));
    }

    #[test]
    fn written_files_read_back() {
        let entries = vec![
            Entry {
                name: "CA_ROTOR_COUNT".into(),
                value: 4.0,
                integer: true,
            },
            Entry {
                name: "CA_ROTOR0_CT".into(),
                value: 0.1 + 0.2,
                integer: false,
            },
        ];
        for text in [ground_station("x", &entries), script("x", &entries)] {
            let p = parse(&text).expect("reads back");
            assert_eq!(p.params["CA_ROTOR0_CT"].value, 0.1 + 0.2);
            assert_eq!(p.params["CA_ROTOR_COUNT"].value, 4.0);
        }
    }
}
