//! Every plausibility bound (`synth::spec::bounds`) tried from both sides on a real spec: a value
//! at the bound raises no error at its field, a value just beyond it raises one that quotes the
//! bound; and the README's table of bounds says what the code does.

use synth::spec::bounds::{self, Bound};

const BASE: &str = include_str!("../../specs/hexa_x.toml");

/// `BASE` with one field set to `x`, and the diagnostic field that names it.
fn with(bound: &Bound, x: f64) -> (String, &'static str) {
    let replace = |from: &str, to: String| {
        assert!(BASE.contains(from), "{from}");
        BASE.replacen(from, &to, 1)
    };
    let append = |section: &str| format!("{BASE}\n{section}\n");
    match bound.field {
        "body.mass" => (replace("mass = 1.5", format!("mass = {x:e}")), "body.mass"),
        "body.inertia" => (
            replace(
                "inertia = [0.03, 0.03, 0.05]",
                format!("inertia = [{x:e}, {x:e}, {x:e}]"),
            ),
            "body.inertia",
        ),
        "body.gravity" => (
            replace("gravity = 9.80665", format!("gravity = {x:e}")),
            "body.gravity",
        ),
        "body.drag" => (
            replace(
                "drag = [0.1, 0.1, 0.2]",
                format!("drag = [{:e}, 0.1, 0.2]", x * 1.5),
            ),
            "body.drag",
        ),
        "ct" => (
            replace("ct = 1.0e-5", format!("ct = {x:e}")),
            "rotor_defaults.ct",
        ),
        "cm" => (
            replace("cm = 1.6e-7", format!("cm = {:e}", x * 1e-5)),
            "rotor_defaults.cm",
        ),
        "omega_min" => (
            replace("omega_min = 100.0", format!("omega_min = {x:e}")),
            "rotor_defaults.omega_min",
        ),
        "omega_max" => (
            replace("omega_max = 1000.0", format!("omega_max = {x:e}")),
            "rotor_defaults.omega_max",
        ),
        "time_constant" => (
            replace("time_constant = 0.03", format!("time_constant = {x:e}")),
            "rotor_defaults.time_constant",
        ),
        "inertia" => (
            replace("inertia = 3.0e-5", format!("inertia = {x:e}")),
            "rotor_defaults.inertia",
        ),
        "max_acceleration" => (
            replace(
                "inertia = 3.0e-5",
                format!("inertia = 3.0e-5\nmax_acceleration = {x:e}"),
            ),
            "rotor_defaults.max_acceleration",
        ),
        "esc.a" => (
            replace(
                "inertia = 3.0e-5",
                format!("inertia = 3.0e-5\nesc = {{ a = {x:e}, b = 0 }}"),
            ),
            "rotor_defaults.esc.a",
        ),
        "layout.radius" => (
            replace("radius = 0.275", format!("radius = {x:e}")),
            "layout.radius",
        ),
        "position" => (
            replace("radius = 0.275", format!("radius = 0.275\nz = {x:e}")),
            "layout.z",
        ),
        "layout.first_angle_deg" => (
            replace("first_angle_deg = 30.0", format!("first_angle_deg = {x:e}")),
            "layout.first_angle_deg",
        ),
        "allocation.priority" => (
            append(&format!("[allocation]\npriority = {{ mx = {x:e} }}")),
            "allocation.priority.mx",
        ),
        "allocation.regularization" => (
            append(&format!("[allocation]\nregularization = {x:e}")),
            "allocation.regularization",
        ),
        "control.*_bandwidth_hz" => (
            append(&format!("[control]\nposition_bandwidth_hz = {x:e}")),
            "control.position_bandwidth_hz",
        ),
        "control.max_tilt_deg" => (
            append(&format!("[control]\nmax_tilt_deg = {x:e}")),
            "control.max_tilt_deg",
        ),
        "control.max_rate_dps" => (
            append(&format!("[control]\nmax_rate_dps = {x:e}")),
            "control.max_rate_dps",
        ),
        "control.max_speed" => (
            append(&format!("[control]\nmax_speed = {x:e}")),
            "control.max_speed",
        ),
        "control.max_accel" => (
            append(&format!("[control]\nmax_accel = {x:e}")),
            "control.max_accel",
        ),
        "sensors.mag_hard_iron" => (
            append(&format!("[sensors]\nmag_hard_iron = [{x:e}, 0, 0]")),
            "sensors.mag_hard_iron",
        ),
        "sensors.attitude_noise_rad" => (
            append(&format!(
                "[sensors]\nposition_source = \"mocap\"\nattitude_noise_rad = {x:e}"
            )),
            "sensors.attitude_noise_rad",
        ),
        "aero.parasitic_drag" => (
            append(&format!("[aero]\nparasitic_drag = [{:e}, 0, 0]", x * 1.5)),
            "aero.parasitic_drag",
        ),
        field if field.starts_with("aero.") => {
            let key = field.trim_start_matches("aero.");
            (append(&format!("[aero]\n{key} = {x:e}")), bound.field)
        }
        field if field.starts_with("sensors.") => {
            let key = field.trim_start_matches("sensors.");
            (append(&format!("[sensors]\n{key} = {x:e}")), bound.field)
        }
        other => panic!("no way to set {other}; add it to this test"),
    }
}

/// Errors at `field` that are about a plausibility bound (other checks, such as hover
/// feasibility at an extreme mass, may also fire at the same field).
fn bound_errors_at(text: &str, field: &str) -> Vec<String> {
    errors_at(text, field)
        .into_iter()
        .filter(|m| m.contains("plausibility bound"))
        .collect()
}

fn errors_at(text: &str, field: &str) -> Vec<String> {
    let diagnostics =
        match synth::load_str_designed(std::path::Path::new("t.toml"), text.to_string()) {
            Ok(spec) => spec.spec.warnings,
            Err(synth::SpecError::Invalid { diagnostics, .. }) => diagnostics,
            Err(other) => panic!("{other}"),
        };
    diagnostics
        .into_iter()
        .filter(|d| d.is_error() && d.field == field)
        .map(|d| d.message)
        .collect()
}

/// Just beyond `x` on the side away from the range.
fn beyond(x: f64, up: bool) -> f64 {
    let step = if x == 0.0 { 1e-3 } else { 1e-3 * x.abs() };
    if up { x + step } else { x - step }
}

#[test]
fn every_bound_accepts_its_ends_and_refuses_just_beyond_them() {
    for bound in bounds::BOUNDS {
        for (x, up) in [(bound.min, false), (bound.max, true)] {
            let (inside, field) = with(bound, x);
            let found = bound_errors_at(&inside, field);
            assert!(
                found.is_empty(),
                "{} = {x:e} is at its bound, yet: {found:?}",
                bound.field
            );
            // A bound of 0 below is "not negative"; a minimum priority of 1e-6 is beyond 0,
            // which itself is allowed (the axis is not allocated).
            let outside_value = if bound.field == "allocation.priority" && !up {
                5e-7
            } else {
                beyond(x, up)
            };
            let (outside, field) = with(bound, outside_value);
            // Below a bound of 0 the physical rule ("drag opposes motion", "a rotor speed is
            // not negative") speaks; everywhere else the message quotes the bound crossed.
            let physical = !up && bound.min == 0.0;
            let found = if physical {
                errors_at(&outside, field)
            } else {
                bound_errors_at(&outside, field)
            };
            assert!(
                !found.is_empty(),
                "{} = {outside_value:e} is beyond its bound [{}, {}] but was not reported",
                bound.field,
                bound.min,
                bound.max
            );
            let crossed = bounds::number(if up { bound.max } else { bound.min });
            assert!(
                physical || found.iter().any(|m| m.contains(&crossed)),
                "{}: the message does not quote {crossed}: {found:?}",
                bound.field
            );
        }
    }
}

#[test]
fn the_relative_bounds_hold_too() {
    // Principal moments 1e4 apart are the limit; more is refused.
    let ok = BASE.replace("inertia = [0.03, 0.03, 0.05]", "inertia = [0.5, 0.5, 0.99]");
    assert!(errors_at(&ok, "body.inertia").is_empty());
    let rod = BASE.replace(
        "inertia = [0.03, 0.03, 0.05]",
        "inertia = [0.03, 0.03, 2e-6]",
    );
    assert!(
        errors_at(&rod, "body.inertia")
            .iter()
            .any(|m| m.contains("factor"))
    );
    // A rotor's inertia is part of the body's.
    let big = BASE.replace("inertia = 3.0e-5", "inertia = 0.051");
    assert!(!errors_at(&big, "rotor_defaults.inertia").is_empty());
    let fits = BASE.replace("inertia = 3.0e-5", "inertia = 0.05");
    assert!(errors_at(&fits, "rotor_defaults.inertia").is_empty());
    // Thrust-to-weight at most 1000: 6 rotors of 10 N at a mass of 1 g is 6,000.
    let light = BASE
        .replace("mass = 1.5", "mass = 0.001")
        .replace("drag = [0.1, 0.1, 0.2]", "");
    assert!(
        errors_at(&light, "body.mass")
            .iter()
            .any(|m| m.contains("thrust-to-weight"))
    );
    // Every priority 0 allocates nothing.
    let none = format!(
        "{BASE}\n[allocation]\npriority = {{ fx = 0, fy = 0, fz = 0, mx = 0, my = 0, mz = 0 }}\n"
    );
    assert!(!errors_at(&none, "allocation.priority").is_empty());
}

#[test]
fn the_readme_table_is_the_bounds_table() {
    let readme = include_str!("../../README.md");
    let table: Vec<Vec<String>> = readme
        .split("### Plausibility bounds")
        .nth(1)
        .expect("README has a Plausibility bounds section")
        .lines()
        .skip_while(|l| !l.starts_with("| field"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            l.split('|')
                .map(|c| c.trim().to_string())
                .filter(|c| !c.is_empty())
                .collect()
        })
        .collect();
    assert_eq!(
        table.len(),
        bounds::BOUNDS.len(),
        "one README row per bound"
    );
    for (row, bound) in table.iter().zip(bounds::BOUNDS) {
        let field = row[0].split('`').nth(1).unwrap_or("");
        assert_eq!(field, bound.field, "README row order follows BOUNDS");
        let parse = |s: &str| s.parse::<f64>().unwrap_or_else(|_| panic!("{s}"));
        assert_eq!(parse(&row[1]), bound.min, "{}: from", bound.field);
        assert_eq!(parse(&row[2]), bound.max, "{}: to", bound.field);
    }
}
