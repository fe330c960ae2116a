//! `rotorgen linearize --json`: the documented fields, shapes, and a discrete pair consistent
//! with the continuous one.

use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .expect("run rotorgen")
}

fn matrix(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect()
        })
        .collect()
}

#[test]
fn json_has_the_documented_shape() {
    for (spec, n, reduced) in [
        ("specs/hexa_x.toml", 6, false),
        ("specs/coax_x8.toml", 8, true),
    ] {
        let mut args = vec!["linearize", spec, "--dt", "0.002", "--json"];
        if reduced {
            args.push("--reduced");
        }
        let out = run(&args);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let nx = if reduced { 12 } else { 12 + n };
        assert_eq!(doc["dt"].as_f64(), Some(0.002));
        assert_eq!(doc["states"].as_array().map(Vec::len), Some(nx));
        assert_eq!(doc["inputs"].as_array().map(Vec::len), Some(n));
        let (ac, bc) = (matrix(&doc["A_continuous"]), matrix(&doc["B_continuous"]));
        let (a, b) = (matrix(&doc["A"]), matrix(&doc["B"]));
        assert_eq!(
            (ac.len(), ac[0].len(), bc[0].len(), a.len(), b[0].len()),
            (nx, nx, n, nx, n)
        );
        // exp(A dt) = I + A dt + A^2 dt^2 / 2 + O((|A| dt)^3), |A| the max row sum.
        let norm = ac
            .iter()
            .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        for r in 0..nx {
            for c in 0..nx {
                let a2: f64 = (0..nx).map(|k| ac[r][k] * ac[k][c]).sum();
                let taylor =
                    if r == c { 1.0 } else { 0.0 } + ac[r][c] * 0.002 + a2 * 0.002f64.powi(2) / 2.0;
                assert!(
                    (a[r][c] - taylor).abs() <= (norm * 0.002).powi(3),
                    "A[{r}][{c}]: {} vs {taylor}",
                    a[r][c]
                );
            }
        }
    }
}

#[test]
fn bad_arguments_exit_2() {
    for args in [
        vec!["linearize", "specs/hexa_x.toml", "--dt", "0"],
        vec!["linearize", "specs/hexa_x.toml", "--dt", "nan"],
        vec!["linearize", "specs/hexa_x.toml", "--velocity", "1,2"],
        vec!["linearize", "specs/hexa_x.toml", "--velocity", "5000,0,0"],
    ] {
        let out = run(&args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
    }
}

fn mul(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    (0..a.len())
        .map(|i| {
            (0..b[0].len())
                .map(|j| (0..b.len()).map(|k| a[i][k] * b[k][j]).sum())
                .collect()
        })
        .collect()
}

/// Largest eigenvalue magnitude by the growth of `|M^k x|`: `M` is stable when repeated
/// application shrinks every vector.
fn shrinks(m: &[Vec<f64>]) -> bool {
    let n = m.len();
    let mut x: Vec<Vec<f64>> = (0..n).map(|i| vec![1.0 + i as f64 * 0.1]).collect();
    let start: f64 = x.iter().map(|r| r[0].abs()).sum();
    for _ in 0..20_000 {
        x = mul(m, &x);
    }
    x.iter().map(|r| r[0].abs()).sum::<f64>() < 1e-3 * start
}

#[test]
fn json_has_q_r_and_a_stabilising_lqr_gain_for_the_printed_model() {
    for reduced in [false, true] {
        let mut args = vec!["linearize", "specs/quad_x.toml", "--json"];
        if reduced {
            args.push("--reduced");
        }
        let out = run(&args);
        assert_eq!(out.status.code(), Some(0));
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let (a, b) = (matrix(&doc["A"]), matrix(&doc["B"]));
        let (q, r, k) = (matrix(&doc["Q"]), matrix(&doc["R"]), matrix(&doc["K"]));
        let (nx, nu) = (a.len(), b[0].len());
        assert_eq!(
            (q.len(), q[0].len(), r.len(), k.len(), k[0].len()),
            (nx, nx, nu, nu, nx)
        );
        // Q and R diagonal and positive.
        for (m, size) in [(&q, nx), (&r, nu)] {
            assert_eq!(m.len(), size);
            for (i, row) in m.iter().enumerate() {
                for (j, x) in row.iter().enumerate() {
                    assert!(if i == j { *x > 0.0 } else { *x == 0.0 });
                }
            }
        }
        // u = -K x stabilises the discrete model.
        let bk = mul(&b, &k);
        let closed: Vec<Vec<f64>> = (0..nx)
            .map(|i| (0..nx).map(|j| a[i][j] - bk[i][j]).collect())
            .collect();
        assert!(
            shrinks(&closed),
            "A - B K is not stable (reduced = {reduced})"
        );
        assert!(doc["lqr_residual"].as_f64().is_some_and(|x| x < 1e-8));
    }
}
