//! Every `[control] synthesis` through every command (`check`, `simulate`, `verify`, `report`,
//! `generate`), on the example that uses it: the contract of the seeds' controllers issue.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

fn rotorgen(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run rotorgen")
}

/// The example spec whose `[control] synthesis` is `name` (`quad_x.toml` for the default).
fn example_for(name: &str) -> PathBuf {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(root().join("specs")).expect("specs/") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("spec");
        let declared = text
            .lines()
            .filter_map(|l| l.trim().strip_prefix("synthesis"))
            .filter_map(|rest| rest.trim_start().strip_prefix('='))
            .map(|v| {
                v.split('#')
                    .next()
                    .unwrap_or("")
                    .trim()
                    .trim_matches('"')
                    .to_string()
            })
            .next()
            .unwrap_or_else(|| "cascade".to_string());
        if declared == name {
            found.push(path);
        }
    }
    found.sort();
    found
        .into_iter()
        .next()
        .unwrap_or_else(|| panic!("no example spec uses synthesis = \"{name}\""))
}

fn ok(out: &Output, what: &str) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{what}: exit {:?}\n{stdout}\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

#[test]
fn every_synthesis_runs_through_every_command() {
    let tmp = tempfile::tempdir().expect("temp dir");
    for name in synth::spec::Synthesis::NAMES {
        let spec = example_for(name);
        let s = spec.to_str().expect("utf-8 path");
        let check = ok(&rotorgen(&["check", s]), &format!("check {s}"));
        let shown = if name == "lqr" { "LQR" } else { name };
        assert!(
            check.contains(&format!("Controller ({shown} synthesis"))
                && check.contains("closed loop stable")
                && check.contains(
                    "Acceptance (the scenarios a generated crate's tests fly, nominal model): pass"
                ),
            "{s}: check does not report the {name} law accepted:\n{check}"
        );
        let sim = ok(
            &rotorgen(&["simulate", s, "--scenario", "step", "--json"]),
            &format!("simulate {s}"),
        );
        let sim: serde_json::Value = serde_json::from_str(&sim).expect("simulate JSON");
        assert_eq!(sim["envelope_ok"], true, "{s}: {sim}");
        let verify = ok(
            &rotorgen(&["verify", s, "--runs", "4", "--json"]),
            &format!("verify {s}"),
        );
        let verify: serde_json::Value = serde_json::from_str(&verify).expect("verify JSON");
        assert_eq!(verify["passed"], 4, "{s}: {verify}");
        let report_dir = tmp.path().join(format!("report_{name}"));
        let r = report_dir.to_str().expect("utf-8");
        ok(
            &rotorgen(&["report", s, "--out", r, "--runs", "2"]),
            &format!("report {s}"),
        );
        let html = std::fs::read_to_string(report_dir.join("report.html")).expect("report page");
        assert!(
            html.contains(&format!("Control law: the `{name}` synthesis")),
            "{s}: the report does not name the law"
        );
        assert!(
            html.contains("The seeds&#39; experiments")
                && html.contains("seed 001: 10 deg roll step"),
            "{s}: the report does not compare the seeds' experiments"
        );
        if name != "cascade" {
            assert!(
                html.contains(&format!("The {name} law (the design")),
                "{s}: the report does not show the law's gains"
            );
        }
        let crate_dir = tmp.path().join(format!("crate_{name}"));
        let c = crate_dir.to_str().expect("utf-8");
        ok(
            &rotorgen(&["generate", s, "--out", c]),
            &format!("generate {s}"),
        );
        let config = std::fs::read_to_string(crate_dir.join("src/lib.rs")).expect("lib.rs");
        let variant = match name {
            "cascade" => "ControlLaw::Cascade",
            "lqr" => "ControlLaw::Lqr(",
            "backstepping" => "ControlLaw::Backstepping(",
            "fuzzy" => "ControlLaw::Fuzzy(",
            "euler_pid" => "ControlLaw::EulerPid(",
            other => panic!("a synthesis this test does not know: {other}"),
        };
        assert!(
            config.contains(variant),
            "{s}: the generated crate does not run the {name} law"
        );
    }
}
