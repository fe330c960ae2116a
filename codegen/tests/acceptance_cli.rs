//! `check` and `generate` tell the truth about acceptance before anything is generated: the
//! `"acceptance"` object, a refusal with its cause (exit 2, nothing written), and `--accept`
//! relaxing a named criterion, which the crate's README and tests then state.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rotorgen(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run rotorgen")
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

fn refused_fixture() -> String {
    repo()
        .join("tests/acceptance/heavy_inertia_hexa.toml")
        .display()
        .to_string()
}

/// `rotorgen check SPEC --json` of an accepted spec (exit 0), parsed.
fn accepted_check_json(spec: &Path) -> serde_json::Value {
    let out = rotorgen(&["check", &spec.display().to_string(), "--json"], &repo());
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

#[test]
fn check_json_carries_the_acceptance_with_every_criterion() {
    let doc = accepted_check_json(&repo().join("specs/quad_x.toml"));
    let a = &doc["acceptance"];
    assert_eq!(a["verdict"], "pass");
    assert!(a["cause"].is_null());
    let criteria = a["criteria"].as_array().expect("criteria");
    for name in [
        "step_settling_s",
        "step_overshoot_pct",
        "helix_error_m",
        "octagonal_helix_error_m",
        "turbulence_rms_m",
    ] {
        let c = criteria
            .iter()
            .find(|c| c["name"] == name)
            .unwrap_or_else(|| panic!("{name} missing: {criteria:?}"));
        let (figure, limit) = (c["figure"].as_f64(), c["limit"].as_f64());
        assert!(figure.is_some() && limit.is_some(), "{c}");
        assert_eq!(c["passed"], true, "{c}");
        assert!(figure < limit, "{c}");
    }
    // The same criteria under the Monte Carlo campaign's model spreads.
    let spreads = &a["under_spreads"];
    assert_eq!(spreads["draws"], 3);
    assert_eq!(spreads["spread"], 0.2);
    let step = spreads["criteria"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["name"] == "step_settling_s"))
        .expect("step under spreads");
    assert!(step["figure"].as_f64().is_some_and(|x| x > 0.0), "{step}");
}

#[test]
fn a_refusal_from_the_rotors_momentum_is_located_at_the_inertia_of_the_rotor_it_names() {
    // A 0.25 kg hexacopter whose rotors' angular momentum, moved when a stopped rotor's thrust
    // is re-allocated, turns it past the failure yaw-rate limit: the error points at the value
    // that gives the rotor whose momentum changes most (the cause names it) its inertia:
    // `rotor_defaults.inertia` (line 17), as its own table does not write one; with that
    // rotor's table writing it, there.
    let path = repo().join("tests/acceptance/light_hexa_rotor_momentum.toml");
    let text = std::fs::read_to_string(&path).expect("fixture");
    let located = |spec: &str| {
        let out = rotorgen(&["check", spec, "--json"], &repo());
        assert_eq!(out.status.code(), Some(2));
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        let cause = doc["acceptance"]["cause"].as_str().expect("a cause");
        let rotor: usize = cause
            .split("(rotor ")
            .nth(1)
            .and_then(|s| s.split('\'').next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("the rotor whose momentum changes most in {cause}"));
        let error = doc["errors"]
            .as_array()
            .and_then(|e| e.first())
            .expect("the refusal as an error")
            .clone();
        assert!(
            error["message"]
                .as_str()
                .is_some_and(|m| m.contains("angular momentum")),
            "{error}"
        );
        (rotor, error["field"].clone(), error["line"].as_u64())
    };
    let (rotor, field, line) = located(&path.display().to_string());
    assert_eq!((field, line), ("rotor_defaults.inertia".into(), Some(17)));
    assert!(
        text.lines()
            .nth(16)
            .is_some_and(|l| l.starts_with("inertia = "))
    );

    let dir = std::env::temp_dir().join(format!("rotorgen-momentum-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut lines: Vec<&str> = text.lines().collect();
    let header = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| **l == "[[rotor]]")
        .nth(rotor - 1)
        .map(|(i, _)| i)
        .expect("the named rotor's table");
    let own = "inertia = 0.0000019995732238436794";
    lines.insert(header + 1, own);
    let spec = dir.join("own_inertia.toml");
    std::fs::write(&spec, lines.join("\n") + "\n").expect("write spec");
    assert_eq!(
        located(&spec.display().to_string()),
        (
            rotor,
            format!("rotor[{rotor}].inertia").into(),
            Some(header as u64 + 2)
        )
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_refusal_is_located_at_the_first_field_its_cause_names_that_the_spec_writes() {
    // The refused fixture with its loop rate written out (at its default, so the same
    // search): the cause blames the observer being off first, and the error points there,
    // not at the loop rate just because the spec sets it.
    let dir = std::env::temp_dir().join(format!("rotorgen-located-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let text = std::fs::read_to_string(refused_fixture()).expect("fixture");
    assert!(
        text.contains("[control]\n"),
        "the fixture has a [control] table"
    );
    let spec = dir.join("heavy_inertia_rate_written.toml");
    std::fs::write(
        &spec,
        text.replacen("[control]\n", "[control]\nrate_hz = 1000\n", 1),
    )
    .expect("write spec");
    let out = rotorgen(&["check", &spec.display().to_string(), "--json"], &repo());
    assert_eq!(out.status.code(), Some(2));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let cause = doc["acceptance"]["cause"].as_str().expect("a cause");
    assert!(
        cause.contains("(fields: control.disturbance_observer, "),
        "{cause}"
    );
    let error = doc["errors"]
        .as_array()
        .and_then(|e| e.first())
        .expect("the refusal as an error");
    assert_eq!(error["field"], "control.disturbance_observer", "{error}");
    // At the value the spec writes, one line further down for the inserted loop rate.
    let observer_line = text
        .lines()
        .position(|l| l.starts_with("disturbance_observer = "))
        .map(|i| i as u64 + 2);
    assert_eq!(error["line"].as_u64(), observer_line, "{error}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_refused_airframe_is_said_by_check_and_gets_no_crate() {
    let dir = std::env::temp_dir().join(format!("rotorgen-refused-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let spec = refused_fixture();
    let out = rotorgen(&["check", &spec, "--json"], &repo());
    assert_eq!(out.status.code(), Some(2));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(doc["acceptance"]["verdict"], "refused");
    let cause = doc["acceptance"]["cause"].as_str().expect("a cause");
    assert!(cause.contains("octagonal_helix_error_m"), "{cause}");
    assert!(cause.contains("fields:"), "{cause}");
    // Its torque authority caps the rate crossover below the margins' limit, no design held
    // to the cap passed, and the closest design, from the uncapped walk, says so.
    let control = &doc["control"];
    let cap = control["authority_rate_bandwidth_hz"]
        .as_f64()
        .expect("a cap");
    let achievable = control["achievable_rate_bandwidth_hz"]
        .as_f64()
        .expect("a limit");
    assert!(cap < achievable, "{cap} Hz against {achievable} Hz");
    assert_eq!(control["tuning"]["authority_capped"], false, "{control}");
    // The spec leaves `synthesis` out: the LQR law was tried last, passed its acceptance
    // and failed its crate's further tests, so the refusal's design is still the cascade's.
    let acceptance = &doc["acceptance"];
    assert_eq!(acceptance["law_from_search"], false, "{acceptance}");
    assert!(
        acceptance["tuning"]["lqr_tracking_share"].is_null(),
        "{acceptance}"
    );
    assert!(
        acceptance["crate_checks"].as_u64().is_some_and(|n| n >= 1),
        "{acceptance}"
    );
    let text = rotorgen(&["check", &spec], &repo());
    let stdout = String::from_utf8_lossy(&text.stdout);
    assert!(
        stdout.contains("torque authority caps the rate crossover at")
            && stdout.contains("this design is not held to it"),
        "{stdout}"
    );
    let out = rotorgen(
        &["generate", &spec, "--out", &dir.display().to_string()],
        &repo(),
    );
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("acceptance refused") && stderr.contains("nothing was written"),
        "{stderr}"
    );
    assert!(!dir.exists(), "a refused airframe must not get a crate");
}

#[test]
fn accept_relaxes_a_named_criterion_and_the_crate_states_it() {
    let dir = std::env::temp_dir().join(format!("rotorgen-relaxed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // Refused on its failures' yaw rates (the rotors' own momentum); relaxed, every criterion
    // passes, `crate_tests` too. (The heavy-inertia refusal relaxed on its octagonal helix no
    // longer serves: a crate of it would fail its hover on GNSS estimates, which no `--accept`
    // relaxes.)
    let spec = repo()
        .join("tests/acceptance/light_hexa_rotor_momentum.toml")
        .display()
        .to_string();
    let out = rotorgen(
        &[
            "generate",
            &spec,
            "--out",
            &dir.display().to_string(),
            "--accept",
            "failure_yaw_rate_rad_s",
        ],
        &repo(),
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let readme = std::fs::read_to_string(dir.join("README.md")).expect("README");
    assert!(readme.contains("Relaxed at generation"), "{readme}");
    // `--accept NAME` judges at the figure reached plus a quarter: the README and the tests
    // state the same relaxed value, above the default.
    let value_after = |text: &str, key: &str, end: char| -> f64 {
        text.split(key)
            .nth(1)
            .and_then(|rest| rest.split(end).next())
            .and_then(|v| v.trim_end_matches("f64").parse().ok())
            .unwrap_or_else(|| panic!("`{key}` in {text}"))
    };
    let stated = value_after(&readme, "`failure_yaw_rate_rad_s` is judged at ", ' ');
    assert!(
        readme.contains(&format!(
            "`failure_yaw_rate_rad_s` is judged at {stated:.3} (default 1.000)"
        )),
        "{readme}"
    );
    assert!(stated > 1.0, "{stated}");
    let tests = std::fs::read_to_string(dir.join("tests/closed_loop.rs")).expect("tests");
    let asserted = value_after(&tests, "failure_yaw_rate_rad_s: ", ',');
    assert!((asserted - stated).abs() < 5e-4, "{asserted} vs {stated}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unknown_criterion_is_a_usage_error_that_lists_the_names() {
    let spec = repo().join("specs/quad_x.toml").display().to_string();
    let out = rotorgen(&["check", &spec, "--accept", "settling=4"], &repo());
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("step_settling_s"), "{stderr}");
    let out = rotorgen(
        &["check", &spec, "--accept", "step_settling_s=nan"],
        &repo(),
    );
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn an_accept_at_the_default_over_the_specs_own_value_is_refused_not_lost() {
    // heavy_x8_25kg's `[acceptance]` judges the circle at 0.27 m; `--accept` at the default
    // (0.04) could not win over it (a field at its default takes the spec's value), so it is
    // a usage error that says what to do.
    let spec = repo()
        .join("tests/acceptance/heavy_x8_25kg.toml")
        .display()
        .to_string();
    let out = rotorgen(
        &["check", &spec, "--accept", "aero_circle_error_m=0.04"],
        &repo(),
    );
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("that is the default")
            && stderr.contains("sets 0.27")
            && stderr.contains("remove `aero_circle_error_m`"),
        "{stderr}"
    );
}

#[test]
fn check_says_when_the_law_is_the_searchs_choice() {
    let spec = repo().join("tests/acceptance/lqr_fallback_quad.toml");
    let doc = accepted_check_json(&spec);
    let acceptance = &doc["acceptance"];
    assert_eq!(acceptance["verdict"], "pass", "{acceptance}");
    assert_eq!(acceptance["law_from_search"], true, "{acceptance}");
    assert!(
        acceptance["tuning"]["lqr_tracking_share"]
            .as_f64()
            .is_some_and(|s| s > 0.0 && s < 0.25),
        "{acceptance}"
    );
    assert!(acceptance["crate_checks"].as_u64().is_some_and(|n| n >= 1));
    let text = rotorgen(&["check", &spec.display().to_string()], &repo());
    let stdout = String::from_utf8_lossy(&text.stdout);
    assert!(
        stdout.contains(
            "law: LQR (the spec leaves `control.synthesis` out and no cascade tuning passed)"
        ),
        "{stdout}"
    );
}

/// The commands that need only the airframe (`allocate`, `linearize`, `export px4`) never
/// design a controller, so they take every airframe `check` can pass. The 25 kg coaxial X8's
/// default tuning misses the margins (its acceptance search finds one that keeps them);
/// until 2026-12-25 these three commands designed that default and refused the airframe with
/// "no cascade gains keep 45 deg of phase margin", exit 2, while `check` passed it.
#[test]
fn commands_that_need_only_the_airframe_take_a_frame_whose_default_tuning_misses_the_margins() {
    let spec = repo().join("tests/acceptance/heavy_x8_25kg.toml");
    let loaded = synth::load(&spec).expect("the fixture loads");
    let weight = loaded.airframe.body.weight();
    assert!(
        synth::design(loaded).is_err(),
        "the fixture's default tuning now keeps the margins: pick another"
    );
    let path = spec.display().to_string();
    let hover = format!("0,0,{},0,0,0", -weight);
    for args in [
        vec!["allocate", path.as_str(), "--wrench", hover.as_str()],
        vec!["linearize", path.as_str()],
        vec!["export", "px4", path.as_str()],
    ] {
        let out = rotorgen(&args, &repo());
        assert_eq!(
            out.status.code(),
            Some(0),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!out.stdout.is_empty(), "{args:?} printed nothing");
    }
}
