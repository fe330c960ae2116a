//! PX4 airframe files of several releases and formats (`tests/px4/airframes/`), each carrying
//! the facts of a named real airframe: each imports to the geometry and spins its header states,
//! or is refused at the line and for the reason it states.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn numbers(text: &str) -> Vec<f64> {
    text.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter(|t| !t.is_empty() && t != &"-")
        .filter_map(|t| t.parse().ok())
        .collect()
}

#[test]
fn every_px4_airframe_fixture_imports_as_stated_or_is_refused_with_its_reason() {
    let dir = root().join("tests/px4/airframes");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("fixtures")
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    assert!(files.len() >= 8, "only {} airframe fixtures", files.len());
    let (mut imported, mut refused) = (0, 0);
    for f in files {
        let text = std::fs::read_to_string(&f).expect("fixture");
        let expect = text
            .lines()
            .find_map(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{}: no # expect line", f.display()));
        let name = f.display().to_string();
        let out = Command::new(env!("CARGO_BIN_EXE_rotorgen"))
            .args(["import", "px4", &name, "--base", "specs/hexa_x.toml"])
            .current_dir(root())
            .output()
            .expect("run rotorgen");
        let stderr = String::from_utf8_lossy(&out.stderr);
        if let Some(reason) = expect.strip_prefix("refused: ") {
            refused += 1;
            assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
            let (line, why) = reason.split_once(": ").expect("line N: reason");
            let located = format!("{name}:{line}: {why}");
            assert!(
                stderr.contains(&located),
                "{name}: expected `{located}` in\n{stderr}"
            );
            assert!(out.stdout.is_empty(), "{name}: wrote a spec");
            continue;
        }
        let facts = expect
            .strip_prefix("imports: ")
            .expect("imports: or refused:");
        imported += 1;
        assert_eq!(out.status.code(), Some(0), "{name}: {stderr}");
        let spec: toml::Table = String::from_utf8_lossy(&out.stdout).parse().expect("TOML");
        let rotors = spec["rotor"].as_array().expect("[[rotor]]");
        let parts: Vec<&str> = facts.split("; ").collect();
        let count: usize = parts[0]
            .split(' ')
            .next()
            .and_then(|n| n.parse().ok())
            .expect("count");
        assert_eq!(rotors.len(), count, "{name}: rotor count");
        let expected_xy = numbers(parts[1].strip_prefix("positions ").expect("positions"));
        let spins: Vec<&str> = parts[2]
            .strip_prefix("spins ")
            .expect("spins")
            .split(", ")
            .collect();
        for (i, r) in rotors.iter().enumerate() {
            let p = r["position"].as_array().expect("position");
            let (x, y) = (p[0].as_float().expect("x"), p[1].as_float().expect("y"));
            assert!(
                (x - expected_xy[2 * i]).abs() < 1e-9,
                "{name}: rotor {} x {x}",
                i + 1
            );
            assert!(
                (y - expected_xy[2 * i + 1]).abs() < 1e-9,
                "{name}: rotor {} y {y}",
                i + 1
            );
            assert_eq!(
                r["spin"].as_str(),
                Some(spins[i]),
                "{name}: rotor {} spin",
                i + 1
            );
        }
        // What the reader skipped it says: every include not followed.
        if text
            .lines()
            .any(|l| l.starts_with(". ") || l.starts_with("sh "))
        {
            assert!(stderr.contains("not followed"), "{name}: {stderr}");
        }
        // And the result is a spec rotorgen accepts (or refuses with a located reason).
        let tmp = tempfile::tempdir().expect("tmp");
        let path = tmp.path().join("imported.toml");
        std::fs::write(&path, &out.stdout).expect("write");
        let check = Command::new(env!("CARGO_BIN_EXE_rotorgen"))
            .args(["check", path.to_str().expect("path")])
            .output()
            .expect("run rotorgen");
        assert!(matches!(check.status.code(), Some(0 | 2)), "{name}: check");
    }
    assert!(
        imported >= 3 && refused >= 4,
        "{imported} imported, {refused} refused"
    );
}
