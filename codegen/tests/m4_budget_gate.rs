//! The Cortex-M4F budget gate of `scripts/m4-check.sh` (`scripts/m4-figures.py gate`), on
//! figures written here: it passes within the budgets, fails naming the figure when one is
//! exceeded, and fails for a crate that has no budget. (The measurement itself needs the M4
//! toolchain and runs in CI's `scripts/m4-check.sh`.)

use std::path::Path;
use std::process::Command;

fn gate(figures: &str, budgets: &str) -> (bool, String) {
    let dir = tempfile::tempdir().expect("tmp");
    let (f, b) = (
        dir.path().join("figures.json"),
        dir.path().join("budgets.json"),
    );
    std::fs::write(&f, figures).expect("figures");
    std::fs::write(&b, budgets).expect("budgets");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/m4-figures.py");
    let o = Command::new("python3")
        .arg(script)
        .arg("gate")
        .args([&f, &b])
        .output()
        .expect("python3 runs");
    let text =
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    (o.status.success(), text)
}

const FIGURES: &str = r#"{"opt": "3", "crates": {"hexa_x": {"rotors": 6,
  "step_hover_median": 2973, "step_worst": 16730, "allocate_worst": 12654,
  "flash_bytes": 40314, "ram_state_bytes": 260, "ram_stack_bytes": 1796}}}"#;

#[test]
fn figures_within_their_budgets_pass() {
    let (ok, text) = gate(
        FIGURES,
        r#"{"3": {"hexa_x": {"step_hover_median": 3100, "step_worst": 17300,
            "allocate_worst": 13100, "flash_bytes": 41216, "ram_state_bytes": 272,
            "ram_stack_bytes": 1920}}}"#,
    );
    assert!(ok, "{text}");
}

#[test]
fn a_figure_over_its_budget_fails_and_is_named() {
    let (ok, text) = gate(FIGURES, r#"{"3": {"hexa_x": {"step_worst": 16000}}}"#);
    assert!(!ok);
    assert!(
        text.contains("hexa_x: step_worst = 16730 exceeds its budget of 16000"),
        "{text}"
    );
}

#[test]
fn a_crate_without_a_budget_fails() {
    let (ok, text) = gate(FIGURES, r#"{"3": {"quad_x": {"step_worst": 9000}}}"#);
    assert!(!ok);
    assert!(text.contains("hexa_x: no budget"), "{text}");
}

#[test]
fn the_checked_in_budgets_cover_every_example() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let budgets: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("firmware/m4-budgets.json")).expect("budgets"),
    )
    .expect("budgets JSON");
    for entry in std::fs::read_dir(root.join("specs")).expect("specs") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|e| e == "toml") {
            let name = p.file_stem().expect("stem").to_string_lossy().into_owned();
            let b = &budgets["3"][&name];
            for key in [
                "step_hover_median",
                "step_worst",
                "allocate_worst",
                "flash_bytes",
                "ram_state_bytes",
                "ram_stack_bytes",
            ] {
                assert!(
                    b[key].as_u64().is_some_and(|v| v > 0),
                    "{name}: no {key} budget"
                );
            }
        }
    }
}
