//! `rotorgen check` on malformed input: every rule names the field and position, exits 2,
//! writes nothing and never panics.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rotorgen(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run rotorgen")
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").path())
        .collect();
    entries.sort();
    entries
}

fn assert_no_panic(out: &Output) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("panicked") && out.status.code() != Some(101),
        "rotorgen panicked:\n{stderr}"
    );
}

/// Each fixture starts with `# expect: FIELD @ LINE:COLUMN` lines (one per expected problem).
#[test]
fn every_malformed_fixture_is_reported_at_its_field_and_position() {
    let dir = repo_root().join("tests/malformed");
    let fixtures: Vec<PathBuf> = listing(&dir)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    assert!(fixtures.len() >= 25, "only {} fixtures", fixtures.len());
    for fixture in fixtures {
        let text = std::fs::read_to_string(&fixture).expect("read fixture");
        let expectations: Vec<(String, String)> = text
            .lines()
            .filter_map(|l| l.strip_prefix("# expect: "))
            .map(|e| {
                let (field, at) = e.split_once(" @ ").expect("FIELD @ LINE:COL");
                (field.to_string(), at.to_string())
            })
            .collect();
        assert!(
            !expectations.is_empty(),
            "{} has no expectation",
            fixture.display()
        );

        // Work on a private copy so "nothing written" can be checked on a directory we own.
        let work = tempfile::tempdir().expect("tempdir");
        let name = fixture
            .file_name()
            .expect("name")
            .to_string_lossy()
            .to_string();
        std::fs::write(work.path().join(&name), &text).expect("copy fixture");
        let before = listing(work.path());

        for json in [false, true] {
            let mut args = vec!["check", name.as_str()];
            if json {
                args.push("--json");
            }
            let out = rotorgen(&args, work.path());
            assert_no_panic(&out);
            assert_eq!(out.status.code(), Some(2), "{name}: exit status");
            let stderr = String::from_utf8_lossy(&out.stderr);
            for (field, at) in &expectations {
                let what = if field == "TOML syntax" {
                    "TOML syntax error".to_string()
                } else {
                    format!("`{field}`")
                };
                let headline = format!("{name}:{at}: {what}");
                assert!(
                    stderr.contains(&headline),
                    "{name}: expected `{headline}` in:\n{stderr}"
                );
            }
            assert!(stderr.contains("nothing was written"), "{name}:\n{stderr}");
            if json {
                let doc: serde_json::Value =
                    serde_json::from_slice(&out.stdout).expect("JSON errors on stdout");
                let errors = doc["errors"].as_array().expect("errors array");
                for (field, at) in &expectations {
                    let (line, column) = at.split_once(':').expect("LINE:COL");
                    let line: u64 = line.parse().expect("line");
                    let column: u64 = column.parse().expect("column");
                    let found = errors.iter().any(|e| {
                        e["line"].as_u64() == Some(line)
                            && e["column"].as_u64() == Some(column)
                            && (field == "TOML syntax" || e["field"] == field.as_str())
                    });
                    assert!(found, "{name}: {field} @ {at} not in JSON {doc}");
                }
            } else {
                assert!(out.stdout.is_empty(), "{name}: stdout should be empty");
            }
        }
        assert_eq!(listing(work.path()), before, "{name}: files were written");
    }
}

#[test]
fn oversized_file_is_refused() {
    let work = tempfile::tempdir().expect("tempdir");
    let mut text = String::from("name = \"big\"\n");
    while text.len() <= 1024 * 1024 {
        text.push_str("# padding padding padding padding padding padding padding padding\n");
    }
    std::fs::write(work.path().join("big.toml"), text).expect("write");
    let out = rotorgen(&["check", "big.toml"], work.path());
    assert_no_panic(&out);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("big.toml") && stderr.contains("at most 1048576"),
        "{stderr}"
    );
}

#[test]
fn non_utf8_file_is_refused_with_its_position() {
    let work = tempfile::tempdir().expect("tempdir");
    std::fs::write(
        work.path().join("bin.toml"),
        b"name = \"x\"\nmass = \xff\xfe\n",
    )
    .expect("write");
    let out = rotorgen(&["check", "bin.toml"], work.path());
    assert_no_panic(&out);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bin.toml:2:8") && stderr.contains("UTF-8"),
        "{stderr}"
    );
}

#[test]
fn missing_file_and_bad_arguments_exit_2() {
    let work = tempfile::tempdir().expect("tempdir");
    let out = rotorgen(&["check", "nope.toml"], work.path());
    assert_no_panic(&out);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.toml"));

    for args in [
        &["chek", "x.toml"][..],
        &["check"][..],
        &["check", "a", "--jsn"][..],
        &[][..],
    ] {
        let out = rotorgen(args, work.path());
        assert_no_panic(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}

#[test]
fn warnings_do_not_fail_the_check() {
    let work = tempfile::tempdir().expect("tempdir");
    let spec = std::fs::read_to_string(repo_root().join("specs/hexa_x.toml")).expect("spec");
    let spec = format!("{spec}\n[[rotor]]\nposition = [0.0, 0.0, 0.0]\nspin = \"ccw\"\ncm = 0.0\n");
    std::fs::write(work.path().join("cog.toml"), spec).expect("write");
    let out = rotorgen(&["check", "cog.toml", "--json"], work.path());
    assert_no_panic(&out);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("cog.toml:") && stderr.contains("centre of gravity"),
        "{stderr}"
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(doc["rotor_count"], 7);
    let warnings = doc["warnings"].as_array().expect("warnings");
    assert!(
        warnings.iter().any(|w| w["field"] == "rotor[1]"),
        "{warnings:?}"
    );
}
