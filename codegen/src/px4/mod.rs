//! PX4 control-allocation parameters in and out.
//!
//! PX4 describes rotor `n` (0-based) by `CA_ROTORn_PX/PY/PZ` (position, body FRD, m),
//! `CA_ROTORn_AX/AY/AZ` (thrust axis, FRD; default `[0, 0, -1]`), `CA_ROTORn_CT` (thrust per
//! squared normalised command, N) and `CA_ROTORn_KM` (reaction torque per thrust, m; positive
//! for a counter-clockwise rotor). With the linear thrust model and `sigma = w / omega_max`:
//! `ct = CT / omega_max^2`, `cm = |KM| ct`, and the spin is the sign of `KM`. Both use FRD,
//! so positions and axes carry over unchanged. What PX4 does not hold (mass, inertia, motor
//! time constant, speed limits) comes from a base spec and flags.

pub mod params;

use std::path::Path;

use params::{Entry, Param, ParamSet};
use synth::LoadedSpec;

/// PX4's rotor limit (`CA_ROTOR0` to `CA_ROTOR11`).
pub const PX4_MAX_ROTORS: usize = 12;
/// PX4's default `CA_ROTORn_CT`.
pub const PX4_DEFAULT_CT: f64 = 6.5;
/// PX4's default `CA_ROTORn_KM`.
pub const PX4_DEFAULT_KM: f64 = 0.05;

/// The common `omega_max` of every rotor, or why there is none.
fn common_omega_max(spec: &LoadedSpec) -> Result<f64, String> {
    let rotors = &spec.airframe.rotors;
    let first = rotors.first().map(|r| r.omega_max).unwrap_or(0.0);
    for (i, r) in rotors.iter().enumerate() {
        if (r.omega_max - first).abs() > 1e-12 * first.abs() {
            return Err(format!(
                "rotor {} has omega_max {} rad/s but rotor 1 has {first}: PX4's CT is per \
                 squared normalised command, so every rotor needs the same omega_max",
                i + 1,
                r.omega_max
            ));
        }
    }
    Ok(first)
}

/// The PX4 parameters of `spec` (`CA_AIRFRAME`, `CA_ROTOR_COUNT`, and per rotor
/// `PX PY PZ AX AY AZ CT KM`).
pub fn export(spec: &LoadedSpec) -> Result<Vec<Entry>, String> {
    let a = &spec.airframe;
    if a.rotor_count() > PX4_MAX_ROTORS {
        return Err(format!(
            "{} rotors: PX4 holds at most {PX4_MAX_ROTORS} (CA_ROTOR0 to CA_ROTOR11)",
            a.rotor_count()
        ));
    }
    let omega_max = common_omega_max(spec)?;
    let int = |name: &str, value: f64| Entry {
        name: name.into(),
        value,
        integer: true,
    };
    let float = |name: String, value: f64| Entry {
        name,
        value,
        integer: false,
    };
    let mut out = vec![
        int("CA_AIRFRAME", 0.0),
        int("CA_ROTOR_COUNT", a.rotor_count() as f64),
    ];
    for (n, r) in a.rotors.iter().enumerate() {
        let p = format!("CA_ROTOR{n}_");
        out.push(float(format!("{p}PX"), r.position.x));
        out.push(float(format!("{p}PY"), r.position.y));
        out.push(float(format!("{p}PZ"), r.position.z));
        out.push(float(format!("{p}AX"), r.axis.x));
        out.push(float(format!("{p}AY"), r.axis.y));
        out.push(float(format!("{p}AZ"), r.axis.z));
        out.push(float(format!("{p}CT"), r.ct * omega_max * omega_max));
        out.push(float(format!("{p}KM"), r.spin.sign() * r.cm / r.ct));
    }
    Ok(out)
}

/// The header written above exported parameters.
pub fn export_header(spec: &LoadedSpec) -> String {
    let omega_max = common_omega_max(spec).unwrap_or(f64::NAN);
    format!(
        "PX4 control-allocation parameters for the {} airframe, exported by rotorgen from {}.\n\
         CT = ct omega_max^2 with omega_max = {omega_max} rad/s (thrust per squared normalised\n\
         command); KM = cm / ct, positive for a counter-clockwise rotor. Body FRD, metres.",
        spec.airframe.name,
        spec.path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default()
    )
}

/// What `import` needs besides the parameters.
#[derive(Debug, Clone, Default)]
pub struct ImportOptions<'a> {
    /// Body, motor limits, `[allocation]` and `[control]` come from here.
    pub base: Option<&'a LoadedSpec>,
    /// The spec's `name` (else the base's).
    pub name: Option<String>,
    /// `omega_max`, rad/s (else the base's).
    pub omega_max: Option<f64>,
}

/// One imported rotor.
#[derive(Debug, Clone, PartialEq)]
pub struct Px4Rotor {
    /// Position, body FRD, m.
    pub position: [f64; 3],
    /// Thrust axis, body FRD.
    pub axis: [f64; 3],
    /// CT, N per squared normalised command.
    pub ct: f64,
    /// KM, m (sign = spin).
    pub km: f64,
}

/// The rotors the parameters describe, plus a note of every PX4 default that was used.
pub fn rotors(set: &ParamSet) -> Result<(Vec<Px4Rotor>, Vec<String>), Vec<String>> {
    let mut errors = Vec::new();
    let mut notes = Vec::new();
    let (count, count_line) = match set.params.get("CA_ROTOR_COUNT") {
        Some(Param { value, line }) => {
            if value.fract() != 0.0 || *value < 1.0 || *value > synth::spec::MAX_ROTORS as f64 {
                errors.push(format!(
                    "line {line}: CA_ROTOR_COUNT: found {value}, expected a whole number from 1 \
                     to {}",
                    synth::spec::MAX_ROTORS
                ));
                return Err(errors);
            }
            (*value as usize, *line)
        }
        None => return Err(vec![missing_geometry(set)]),
    };
    if let Some((line, mixer)) = set.mixers.first() {
        notes.push(format!(
            "line {line}: `set MIXER {mixer}` ignored: the CA_ROTOR parameters give the geometry"
        ));
    }
    // PX4 lets a motor reverse (CA_R_REV, a bit per rotor) to push both ways; rotorgen's
    // rotors make thrust along their axis only (0 <= omega_min), so such an airframe would
    // be analysed, designed and flown as something it is not.
    if let Some(Param { value, line }) = set.params.get("CA_R_REV")
        && *value != 0.0
    {
        let mask = *value as u64;
        let reversible: Vec<String> = (0..count)
            .filter(|i| mask & (1 << i) != 0)
            .map(|i| i.to_string())
            .collect();
        errors.push(format!(
            "line {line}: CA_R_REV = {value}: reversible rotors (PX4 rotors {}) are not supported: rotorgen's rotors push along their axis only (omega from omega_min >= 0 to omega_max); expected CA_R_REV = 0 or absent",
            if reversible.is_empty() { "none of 0 to count - 1, yet the mask is set".to_string() } else { reversible.join(", ") }
        ));
        return Err(errors);
    }
    let mut out = Vec::new();
    for n in 0..count {
        let mut get = |field: &str, default: Option<f64>| -> f64 {
            let name = format!("CA_ROTOR{n}_{field}");
            match (set.params.get(&name), default) {
                (Some(p), _) => p.value,
                (None, Some(d)) => {
                    notes.push(format!("{name} not given: PX4's default {d}"));
                    d
                }
                (None, None) => {
                    errors.push(format!(
                        "line {count_line}: {name} is missing: CA_ROTOR_COUNT = {count} needs \
                         CA_ROTOR0 to CA_ROTOR{} with at least PX and PY each",
                        count - 1
                    ));
                    f64::NAN
                }
            }
        };
        let position = [get("PX", None), get("PY", None), get("PZ", Some(0.0))];
        let axis = [
            get("AX", Some(0.0)),
            get("AY", Some(0.0)),
            get("AZ", Some(-1.0)),
        ];
        let ct = get("CT", Some(PX4_DEFAULT_CT));
        let km = get("KM", Some(PX4_DEFAULT_KM));
        out.push(Px4Rotor {
            position,
            axis,
            ct,
            km,
        });
    }
    for (name, p) in &set.params {
        if let Some(rest) = name.strip_prefix("CA_ROTOR")
            && let Some((index, _)) = rest.split_once('_')
            && let Ok(i) = index.parse::<usize>()
            && i >= count
        {
            errors.push(format!(
                "line {}: {name} describes rotor {i} but CA_ROTOR_COUNT = {count} (rotors 0 to \
                 {}); expected a consistent count",
                p.line,
                count - 1
            ));
        }
    }
    if errors.is_empty() {
        Ok((out, notes))
    } else {
        Err(errors)
    }
}

fn array(values: &[f64]) -> toml::Value {
    toml::Value::Array(values.iter().map(|v| toml::Value::Float(*v)).collect())
}

/// The spec text for `set`, read from `source` (named in the description).
pub fn import(
    set: &ParamSet,
    source: &Path,
    options: &ImportOptions<'_>,
) -> Result<(String, Vec<String>), Vec<String>> {
    let (px4, notes) = rotors(set)?;
    let base = options.base;
    let omega_max = match (options.omega_max, base) {
        (Some(w), _) => w,
        (None, Some(b)) => common_omega_max(b)
            .map_err(|e| vec![format!("--base: {e}; give --omega-max W (rad/s) instead")])?,
        (None, None) => {
            return Err(vec![
                "omega_max is missing: PX4's CT is per squared normalised command, so the \
                 rotors' top speed is needed to turn it into ct; give --omega-max W (rad/s) or \
                 --base SPEC"
                    .into(),
            ]);
        }
    };
    if !(omega_max.is_finite() && omega_max > 0.0) {
        return Err(vec![format!(
            "--omega-max: found {omega_max}, expected a speed in rad/s, > 0"
        )]);
    }
    let Some(base) = base else {
        return Err(vec![
            "mass, inertia, omega_min and the motor time constant are not PX4 parameters: give \
             --base SPEC, a rotorgen spec whose [body], rotor limits, [allocation] and \
             [control] the imported airframe takes"
                .into(),
        ]);
    };
    let b = &base.airframe;
    // Never the base's name: a spec that shares it would make `generate` replace the base's
    // crate (issue 15). Without --name, one is derived from the parameter file's name.
    let name = options
        .name
        .clone()
        .unwrap_or_else(|| name_from_file(source, &b.name));
    let stem = source
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut doc = toml::Table::new();
    doc.insert("name".into(), toml::Value::String(name));
    doc.insert(
        "description".into(),
        toml::Value::String(format!(
            "Imported by rotorgen from the PX4 parameters {stem}, with the body, motor limits \
             and control settings of {}.",
            base.path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default()
        )),
    );
    let mut body = toml::Table::new();
    body.insert("mass".into(), toml::Value::Float(b.body.mass));
    let j = &b.body.inertia;
    body.insert(
        "inertia".into(),
        toml::Value::Array(
            (0..3)
                .map(|r| array(&[j[(r, 0)], j[(r, 1)], j[(r, 2)]]))
                .collect(),
        ),
    );
    body.insert("gravity".into(), toml::Value::Float(b.body.gravity));
    body.insert(
        "drag".into(),
        array(&[b.body.drag.x, b.body.drag.y, b.body.drag.z]),
    );
    doc.insert("body".into(), toml::Value::Table(body));
    let mut rotor_tables = Vec::new();
    for (i, r) in px4.iter().enumerate() {
        let template = b
            .rotors
            .get(i)
            .or_else(|| b.rotors.first())
            .ok_or_else(|| vec!["--base: the base spec has no rotors".to_string()])?;
        let ct = r.ct / (omega_max * omega_max);
        let mut t = toml::Table::new();
        t.insert("position".into(), array(&r.position));
        t.insert("axis".into(), array(&r.axis));
        t.insert(
            "spin".into(),
            toml::Value::String(if r.km >= 0.0 { "ccw" } else { "cw" }.into()),
        );
        t.insert("ct".into(), toml::Value::Float(ct));
        t.insert("cm".into(), toml::Value::Float(r.km.abs() * ct));
        t.insert("omega_min".into(), toml::Value::Float(template.omega_min));
        t.insert("omega_max".into(), toml::Value::Float(omega_max));
        t.insert(
            "time_constant".into(),
            toml::Value::Float(template.time_constant),
        );
        t.insert("inertia".into(), toml::Value::Float(template.inertia));
        // Carried over only where the base set them: their defaults follow omega_max.
        let default_acc = synth::spec::default_max_acceleration(
            template.omega_min,
            template.omega_max,
            template.time_constant,
        );
        if (template.max_acceleration - default_acc).abs() > 1e-9 * default_acc.abs() {
            t.insert(
                "max_acceleration".into(),
                toml::Value::Float(template.max_acceleration),
            );
        }
        let default_esc = synth::spec::Esc::linear_to(template.omega_max);
        if (template.esc.a - default_esc.a).abs() > 1e-12 * default_esc.a
            || template.esc.b != default_esc.b
        {
            let mut esc = toml::Table::new();
            esc.insert("a".into(), toml::Value::Float(template.esc.a));
            esc.insert("b".into(), toml::Value::Float(template.esc.b));
            t.insert("esc".into(), toml::Value::Table(esc));
        }
        rotor_tables.push(t);
    }
    doc.insert(
        "rotor".into(),
        toml::Value::Array(rotor_tables.into_iter().map(toml::Value::Table).collect()),
    );
    if let Ok(raw) = base.text.parse::<toml::Table>() {
        for section in ["allocation", "control"] {
            if let Some(v) = raw.get(section) {
                doc.insert(section.into(), v.clone());
            }
        }
    }
    let text = toml::to_string(&doc).map_err(|e| vec![format!("cannot write the spec: {e}")])?;
    let header = format!(
        "# Imported by `rotorgen import px4` from {stem}: ct = CT / omega_max^2 (omega_max = \
         {omega_max} rad/s), cm = |KM| ct, spin from the sign of KM (positive = ccw).\n"
    );
    Ok((format!("{header}{text}"), notes))
}

/// A spec `name` (`[a-z][a-z0-9_]{0,47}`) made from a parameter file's name: lower case, other
/// characters as `_`, `px4_` in front when it does not start with a letter (PX4's airframe
/// files are numbered, `10019_omnicopter`), and `_px4` after when it would equal `avoid` (the
/// base spec's name) or a name a crate cannot take.
pub fn name_from_file(source: &Path, avoid: &str) -> String {
    let stem = source
        .file_stem()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut name: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if !name.starts_with(|c: char| c.is_ascii_lowercase()) {
        name = format!("px4_{name}");
    }
    name.truncate(44);
    let taken = synth::spec::parse(&format!("name = \"{name}\""))
        .err()
        .is_some_and(|d| d.iter().any(|d| d.field == "name"));
    if name == avoid || taken {
        name.push_str("_px4");
    }
    name
}

/// Why a file without `CA_ROTOR_COUNT` has no geometry rotorgen can read: a legacy mixer
/// (PX4 before 1.13 named a mixer file instead of listing the rotors), a defaults script that
/// is not followed, or simply nothing.
fn missing_geometry(set: &ParamSet) -> String {
    if let Some((line, mixer)) = set.mixers.first() {
        return format!(
            "line {line}: legacy mixer airframe: `set MIXER {mixer}` names one of PX4's mixer geometry files (PX4 before 1.13), and rotorgen reads the rotors from the CA_ROTOR parameters of PX4 1.13 and later; expected CA_ROTOR_COUNT and CA_ROTORn_PX/PY/... (set the airframe up in a current PX4 and export its parameters)"
        );
    }
    if let Some((line, target)) = set.includes.first() {
        return format!(
            "line {line}: CA_ROTOR_COUNT is missing: this airframe takes everything from `{target}`, which is not followed (rotorgen reads one file); expected the CA_ROTOR parameters in this file (export them from QGroundControl)"
        );
    }
    "CA_ROTOR_COUNT is missing: expected the number of rotors (PX4's control allocation parameters)"
        .into()
}
