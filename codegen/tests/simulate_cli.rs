//! `rotorgen simulate` through the binary: the JSON contract, the CSV, and user errors.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rotorgen(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("run rotorgen")
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

#[test]
fn step_json_has_the_contract_fields_and_meets_the_step_targets() {
    let out = rotorgen(&[
        "simulate",
        "specs/quad_x.toml",
        "--scenario",
        "step",
        "--json",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(doc["scenario"], "step");
    for field in [
        "max_position_error_m",
        "rms_position_error_m",
        "max_attitude_error_deg",
        "saturated_fraction",
        "settling_time_s",
        "overshoot_pct",
    ] {
        assert!(doc[field].is_f64(), "{field} missing: {doc}");
    }
    assert_eq!(doc["envelope_ok"], true);
    assert!(
        doc["settling_time_s"]
            .as_f64()
            .is_some_and(|t| t > 0.5 && t < 3.0),
        "{doc}"
    );
    assert!(
        doc["overshoot_pct"].as_f64().is_some_and(|o| o < 10.0),
        "{doc}"
    );
}

#[test]
fn hover_json_has_no_step_fields_and_csv_has_one_row_per_tick() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("hover.csv");
    let csv_arg = csv.to_str().expect("utf-8 path");
    let out = rotorgen(&[
        "simulate",
        "specs/hexa_x.toml",
        "--scenario",
        "hover",
        "--json",
        "--csv",
        csv_arg,
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert!(doc.get("settling_time_s").is_none(), "{doc}");
    assert!(
        doc["max_position_error_m"]
            .as_f64()
            .is_some_and(|e| e < 1e-3),
        "{doc}"
    );
    let text = std::fs::read_to_string(&csv).expect("csv written");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(header[..4], ["t", "x", "y", "z"]);
    assert!(header.contains(&"w6") && header.contains(&"cmd6") && !header.contains(&"w7"));
    let rows: Vec<&str> = lines.collect();
    // 10 s at the default 1 kHz rate loop.
    assert_eq!(rows.len(), 10_000);
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
}

#[test]
fn an_unknown_scenario_lists_the_known_ones_and_exits_2() {
    let out = rotorgen(&[
        "simulate",
        "specs/quad_x.toml",
        "--scenario",
        "loop_the_loop",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    for name in [
        "hover",
        "step",
        "helix",
        "rectangle",
        "octagonal_helix",
        "turbulence",
        "rotor_failure_4",
    ] {
        assert!(stderr.contains(name), "{name} not listed: {stderr}");
    }
    assert!(!stderr.contains("rotor_failure_5"), "{stderr}");
    let out = rotorgen(&[
        "simulate",
        "specs/quad_x.toml",
        "--scenario",
        "rotor_failure_0",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn an_unwritable_csv_is_a_user_error_and_leaves_nothing_behind() {
    let dir = tempfile::tempdir().expect("tempdir");
    let target = dir.path().join("missing_dir").join("out.csv");
    let out = rotorgen(&[
        "simulate",
        "specs/quad_x.toml",
        "--scenario",
        "hover",
        "--csv",
        target.to_str().expect("utf-8 path"),
    ]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("--csv"));
    assert!(!target.exists());
    let out = rotorgen(&[
        "simulate",
        "specs/quad_x.toml",
        "--scenario",
        "hover",
        "--csv",
        dir.path().to_str().expect("utf-8 path"),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 0);
}

#[test]
fn check_reports_the_controller_in_text_and_json() {
    let out = rotorgen(&["check", "specs/hexa_x.toml", "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let control = &doc["control"];
    assert_eq!(control["attitude_law"], "geometric");
    assert_eq!(control["chains"].as_array().map(Vec::len), Some(4));
    for chain in control["chains"].as_array().expect("chains") {
        assert!(
            chain["spectral_radius"].as_f64().is_some_and(|r| r < 1.0),
            "{chain}"
        );
        for l in chain["loops"].as_array().expect("loops") {
            assert!(
                l["margins"]["phase_margin_deg"]
                    .as_f64()
                    .is_some_and(|p| p >= 45.0)
            );
        }
    }
    let out = rotorgen(&["check", "specs/hexa_x.toml"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("Controller (cascade synthesis") && text.contains("closed loop stable"),
        "{text}"
    );
}

#[test]
fn flying_on_estimates_reports_the_estimation_contract_fields() {
    let out = rotorgen(&[
        "simulate",
        "specs/hexa_x.toml",
        "--scenario",
        "helix",
        "--estimated",
        "--position-source",
        "mocap",
        "--json",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let e = &doc["estimation"];
    assert_eq!(e["position_source"], "mocap");
    for key in [
        "attitude_error_rms_deg",
        "attitude_error_max_deg",
        "position_error_rms_m",
        "velocity_error_rms_m_s",
        "gyro_bias_error_rad_s",
        "rejected_samples",
    ] {
        assert!(e[key].is_number(), "{key}: {e}");
    }
    // Motion capture: the helix on estimates within the 1.5 deg and its tracking limit.
    assert!(
        e["attitude_error_rms_deg"]
            .as_f64()
            .is_some_and(|x| x < 1.5),
        "{e}"
    );
    assert!(
        doc["max_position_error_m"]
            .as_f64()
            .is_some_and(|x| x < synth::verify::HELIX_ERROR_M),
        "{doc}"
    );
    // Without --estimated there is no "estimation" object.
    let out = rotorgen(&[
        "simulate",
        "specs/hexa_x.toml",
        "--scenario",
        "hover",
        "--json",
    ]);
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert!(doc.get("estimation").is_none(), "{doc}");
}

#[test]
fn a_position_source_without_estimated_or_unknown_is_a_usage_error() {
    for args in [
        &[
            "simulate",
            "specs/quad_x.toml",
            "--scenario",
            "hover",
            "--position-source",
            "mocap",
        ][..],
        &[
            "simulate",
            "specs/quad_x.toml",
            "--scenario",
            "hover",
            "--estimated",
            "--position-source",
            "rtk",
        ][..],
    ] {
        let out = rotorgen(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}
