//! `rotorgen export px4` and `rotorgen import px4`: round trips on every example, PX4's own
//! effectiveness formula (written here independently) against rotorgen's, a hand-written
//! PX4 quad X, and malformed parameter files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nalgebra::{DMatrix, Vector3};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn rotorgen(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(args)
        .output()
        .expect("rotorgen runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn examples() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("specs"))
        .expect("specs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    assert!(v.len() >= 8);
    v
}

fn relative_difference(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).abs().max() / a.abs().max().max(b.abs().max())
}

/// PX4's parameters read with nothing but string splitting.
fn px4_params(text: &str) -> std::collections::BTreeMap<String, f64> {
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            (f[2].to_string(), f[3].parse::<f64>().expect("number"))
        })
        .collect()
}

/// PX4's effectiveness per squared normalised command: thrust `CT a`, moment
/// `CT (p x a) - CT KM a`, with `a` normalised, as PX4's ActuatorEffectivenessRotors writes it.
fn px4_effectiveness(p: &std::collections::BTreeMap<String, f64>) -> DMatrix<f64> {
    let n = p["CA_ROTOR_COUNT"] as usize;
    let mut b = DMatrix::zeros(6, n);
    for i in 0..n {
        let g = |f: &str| p[&format!("CA_ROTOR{i}_{f}")];
        let pos = Vector3::new(g("PX"), g("PY"), g("PZ"));
        let axis = Vector3::new(g("AX"), g("AY"), g("AZ")).normalize();
        let (ct, km) = (g("CT"), g("KM"));
        let thrust = ct * axis;
        let moment = ct * pos.cross(&axis) - ct * km * axis;
        for k in 0..3 {
            b[(k, i)] = thrust[k];
            b[(k + 3, i)] = moment[k];
        }
    }
    b
}

/// Every example, and the 25 kg coaxial X8 of `tests/acceptance/`, whose default tuning misses
/// the margins (its acceptance search finds one that keeps them): exported and imported back
/// onto itself it must be accepted as `check` accepts it (until 2026-12-25 the import designed
/// the default tuning only and refused it as "not a valid spec").
#[test]
fn export_then_import_gives_back_the_effectiveness_of_every_example() {
    let tmp = tempfile::tempdir().expect("tmp");
    let mut specs = examples();
    specs.push(root().join("tests/acceptance/heavy_x8_25kg.toml"));
    for spec in specs {
        let s = spec.to_str().expect("path");
        let original = synth::load(&spec).expect("example loads");
        let b0 = synth::effectiveness(&original.airframe.rotors);
        for format in ["params", "script"] {
            let exported = tmp.path().join(format!("exported.{format}"));
            let o = rotorgen(&[
                "export",
                "px4",
                s,
                "--format",
                format,
                "--out",
                exported.to_str().expect("path"),
            ]);
            assert!(o.status.success(), "{s}: {}", text(&o.stderr));
            let imported = tmp.path().join("imported.toml");
            let o = rotorgen(&[
                "import",
                "px4",
                exported.to_str().expect("path"),
                "--base",
                s,
                "--out",
                imported.to_str().expect("path"),
            ]);
            assert!(o.status.success(), "{s} ({format}): {}", text(&o.stderr));
            let back = synth::load(&imported).expect("imported spec loads");
            let b1 = synth::effectiveness(&back.airframe.rotors);
            let d = relative_difference(&b0, &b1);
            assert!(d <= 1e-9, "{s} ({format}): effectiveness differs by {d:e}");
            assert_eq!(back.airframe.body.mass, original.airframe.body.mass);
        }
    }
}

#[test]
fn px4s_formula_on_the_exported_parameters_is_rotorgens_matrix_times_omega_max_squared() {
    for spec in examples() {
        let s = spec.to_str().expect("path");
        let o = rotorgen(&["export", "px4", s]);
        assert!(o.status.success(), "{s}: {}", text(&o.stderr));
        let params = px4_params(&text(&o.stdout));
        let b_px4 = px4_effectiveness(&params);
        let loaded = synth::load_designed(&spec).expect("loads");
        let w = loaded.airframe.rotors[0].omega_max;
        let b = synth::effectiveness(&loaded.airframe.rotors) * (w * w);
        let d = relative_difference(&b_px4, &b);
        assert!(d <= 1e-12, "{s}: PX4 formula differs by {d:e}");
    }
}

#[test]
fn a_hand_written_px4_quad_x_imports_to_the_hand_derived_matrix() {
    let params = root().join("tests/px4/quad_x_px4_defaults.params");
    let base = root().join("specs/quad_x.toml");
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("px4_quad.toml");
    let o = rotorgen(&[
        "import",
        "px4",
        params.to_str().expect("path"),
        "--base",
        base.to_str().expect("path"),
        "--name",
        "px4_quad",
        "--omega-max",
        "1000",
        "--out",
        out.to_str().expect("path"),
        "--verbose",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // The defaults used are said, not silent: each one with --verbose, else one summary line.
    assert!(text(&o.stderr).contains("CA_ROTOR0_AZ not given: PX4's default -1"));
    let quiet = rotorgen(&[
        "import",
        "px4",
        params.to_str().expect("path"),
        "--base",
        base.to_str().expect("path"),
        "--name",
        "px4_quad",
    ]);
    let notes = text(&quiet.stderr);
    assert_eq!(notes.lines().count(), 1, "{notes}");
    assert!(notes.contains("parameters not given took PX4's defaults (--verbose lists them)"));
    let o = rotorgen(&["check", out.to_str().expect("path"), "--json"]);
    // PX4's default parameters make a frame of thrust-to-weight 2.2 whose design passes every
    // criterion but whose crate's Monte Carlo run 34 leaves the envelope: refused on
    // `crate_tests` (2026-12-25), the analysis printed all the same.
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert!(
        report["acceptance"]["cause"]
            .as_str()
            .is_some_and(|c| c.contains("`crate_tests`")),
        "{}",
        report["acceptance"]
    );
    // By hand: ct = 6.5 / 1000^2, cm = 0.05 ct; rotor i at (x, y, 0) with axis (0, 0, -1)
    // gives Fz = -ct, Mx = -ct y, My = ct x, Mz = s cm (s = +1 ccw: KM > 0).
    let ct = 6.5e-6;
    let cm = 0.05 * ct;
    let rotors = [
        (0.177, 0.177, 1.0),
        (-0.177, -0.177, 1.0),
        (0.177, -0.177, -1.0),
        (-0.177, 0.177, -1.0),
    ];
    let b = &report["effectiveness"];
    for (i, (x, y, s)) in rotors.iter().enumerate() {
        let expected = [0.0, 0.0, -ct, -ct * y, ct * x, s * cm];
        for (k, e) in expected.iter().enumerate() {
            let got = b[k][i].as_f64().expect("number");
            assert!(
                (got - e).abs() <= 1e-12 * ct,
                "row {k} rotor {}: {got} vs {e}",
                i + 1
            );
        }
    }
}

#[test]
fn malformed_parameter_files_are_errors_with_line_numbers() {
    let dir = root().join("tests/px4/malformed");
    let base = root().join("specs/quad_x.toml");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("fixtures")
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    assert!(files.len() >= 6);
    for f in files {
        let content = std::fs::read_to_string(&f).expect("read");
        let expect = content
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .expect("fixture starts with # expect:");
        let o = rotorgen(&[
            "import",
            "px4",
            f.to_str().expect("path"),
            "--base",
            base.to_str().expect("path"),
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", f.display());
        let err = text(&o.stderr);
        assert!(err.contains(expect), "{}: {err}", f.display());
        // Located as a spec's errors are: FILE:LINE:COLUMN:.
        let name = f.display().to_string();
        let located = err.lines().any(|l| {
            l.strip_prefix(&format!("error: {name}:"))
                .and_then(|rest| rest.split(':').next())
                .is_some_and(|n| n.parse::<usize>().is_ok())
        });
        assert!(located, "{}: no FILE:LINE: position: {err}", f.display());
        assert!(o.stdout.is_empty(), "{}: wrote a spec", f.display());
    }
}

#[test]
fn what_px4_cannot_hold_and_what_it_does_not_say_are_clear_errors() {
    let params = root().join("tests/px4/quad_x_px4_defaults.params");
    let p = params.to_str().expect("path");
    // No base: mass, inertia and motor limits are not PX4 parameters.
    let o = rotorgen(&["import", "px4", p, "--omega-max", "1000"]);
    assert_eq!(o.status.code(), Some(2));
    // clap says a required flag is missing, and names it.
    assert!(text(&o.stderr).contains("--base"), "{}", text(&o.stderr));
    // The help says --base is required.
    let o = rotorgen(&["import", "px4", "--help"]);
    assert!(text(&o.stdout).contains("--base <SPEC>") && text(&o.stdout).contains("Required"));
    assert!(!text(&o.stdout).contains("[--base"), "{}", text(&o.stdout));
    // An unreadable file.
    let base = root().join("specs/quad_x.toml");
    let o = rotorgen(&[
        "import",
        "px4",
        "/nonexistent.params",
        "--base",
        base.to_str().expect("path"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    // More rotors than PX4 holds.
    let tmp = tempfile::tempdir().expect("tmp");
    let many = tmp.path().join("many.toml");
    let original = std::fs::read_to_string(root().join("specs/hexa_x.toml")).expect("spec");
    std::fs::write(&many, original.replace("count = 6", "count = 14")).expect("write");
    let o = rotorgen(&["export", "px4", many.to_str().expect("path")]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("at most 12"),
        "{}",
        text(&o.stderr)
    );
}
