//! `rotorgen allocate`: the JSON states the problem, and the answer checks out against it.

use std::path::Path;
use std::process::{Command, Output};

fn rotorgen(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .expect("run rotorgen")
}

fn vector(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// The objective, written from the problem statement in the JSON alone.
fn objective(doc: &serde_json::Value, u: &[f64]) -> f64 {
    let b: Vec<Vec<f64>> = doc["B"].as_array().expect("B").iter().map(vector).collect();
    let wv = vector(&doc["output_weights"]);
    let wu = vector(&doc["input_weights"]);
    let pref = vector(&doc["u_pref"]);
    let v = vector(&doc["wrench"]);
    let mut j = 0.0;
    for k in 0..6 {
        let produced: f64 = b[k].iter().zip(u).map(|(b, u)| b * u).sum();
        j += (wv[k] * (produced - v[k])).powi(2);
    }
    for i in 0..u.len() {
        j += (wu[i] * (u[i] - pref[i])).powi(2);
    }
    j
}

#[test]
fn json_answer_is_feasible_and_optimal_for_the_stated_problem() {
    for (spec, wrench, failed) in [
        ("specs/hexa_x.toml", "0,0,-20,1,-2,0.5", Some("2")),
        ("specs/coax_x8.toml", "0,0,-60,9,-9,0.3", None),
        ("specs/tilted_hexa.toml", "3,-2,-25,0.5,0.5,0.2", None),
        ("specs/quad_x.toml", "0,0,-11.77,0,0,0", None),
    ] {
        let mut args = vec!["allocate", spec, "--wrench", wrench, "--json"];
        if let Some(f) = failed {
            args.extend(["--failed", f]);
        }
        let out = rotorgen(&args);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{spec}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let u = vector(&doc["u"]);
        let (lo, hi) = (vector(&doc["lo"]), vector(&doc["hi"]));
        for i in 0..u.len() {
            assert!(
                u[i] >= lo[i] && u[i] <= hi[i],
                "{spec}: u[{i}] outside its bounds"
            );
        }
        if let Some(f) = failed {
            let i: usize = f.parse::<usize>().expect("rotor") - 1;
            assert_eq!(
                (u[i], lo[i], hi[i]),
                (0.0, 0.0, 0.0),
                "{spec}: failed rotor"
            );
        }
        let speeds = vector(&doc["rotor_speed"]);
        for (w, u) in speeds.iter().zip(&u) {
            assert!(
                (w * w - u).abs() <= 1e-5 * u.max(1.0),
                "{spec}: rotor_speed^2 != u"
            );
        }
        let j = objective(&doc, &u);
        let j_ref = objective(&doc, &vector(&doc["reference_u"]));
        assert!(
            j <= j_ref * (1.0 + 1e-4) + 1e-6,
            "{spec}: objective {j} vs clarabel {j_ref}"
        );
        assert!((doc["objective"].as_f64().expect("objective") - j).abs() <= 1e-9 * (1.0 + j));
        assert!(["Unconstrained", "Optimal"].contains(&doc["status"].as_str().expect("status")));
        assert!(doc["iterations"].as_u64() <= doc["iteration_bound"].as_u64());
    }
}

#[test]
fn bad_arguments_exit_2_with_a_message() {
    for (args, needle) in [
        (
            vec!["allocate", "specs/quad_x.toml", "--wrench", "1,2,3"],
            "expected 6",
        ),
        (
            vec![
                "allocate",
                "specs/quad_x.toml",
                "--wrench",
                "0,0,-10,inf,0,0",
            ],
            "not a finite number",
        ),
        (
            vec![
                "allocate",
                "specs/quad_x.toml",
                "--wrench",
                "0,0,-10,0,0,0",
                "--failed",
                "5",
            ],
            "does not exist",
        ),
        (
            vec![
                "allocate",
                "specs/quad_x.toml",
                "--wrench",
                "0,0,-10,0,0,0",
                "--failed",
                "x",
            ],
            "not a rotor number",
        ),
        (
            vec![
                "allocate",
                "specs/quad_x.toml",
                "--wrench",
                "0,0,-10,0,0,0",
                "--failed",
                "1,2,3,4",
            ],
            "every rotor",
        ),
        (
            vec!["allocate", "specs/nope.toml", "--wrench", "0,0,-10,0,0,0"],
            "nope.toml",
        ),
    ] {
        let out = rotorgen(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains(needle) && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    }
}
