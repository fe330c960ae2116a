//! Architecture invariants of ARCHITECTURE.md that a text search can enforce: nalgebra's
//! uncapped routines are called only from their capped wrappers, and user files are read only
//! through the bounded reader.

use std::path::{Path, PathBuf};

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("source dir").flatten() {
        let p = entry.path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// `(file, line)` of every line in `crates` that contains one of `patterns`, outside `allowed`
/// files and outside comments.
fn offenders(crates: &[&str], patterns: &[&str], allowed: &[&str]) -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = Vec::new();
    for c in crates {
        sources(&root.join(c), &mut files);
    }
    let mut out = Vec::new();
    for f in files {
        let rel = f
            .strip_prefix(&root)
            .unwrap_or(&f)
            .to_string_lossy()
            .replace('\\', "/");
        if allowed.iter().any(|a| rel.ends_with(a)) {
            continue;
        }
        let text = std::fs::read_to_string(&f).expect("source");
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if patterns.iter().any(|p| code.contains(p)) {
                out.push(format!("{rel}:{}: {}", i + 1, line.trim()));
            }
        }
    }
    out
}

#[test]
fn uncapped_linear_algebra_is_called_only_from_its_wrappers() {
    let found = offenders(
        &["synth/src", "codegen/src"],
        &[
            ".pseudo_inverse(",
            ".symmetric_eigenvalues()",
            ".symmetric_eigen()",
            "SymmetricEigen::new",
            ".try_svd(",
            ".svd(",
            "Schur::new",
            ".schur()",
            ".eigenvalues()",
        ],
        &["synth/src/numerics.rs", "synth/src/effectiveness.rs"],
    );
    assert!(
        found.is_empty(),
        "call the capped wrappers in synth::numerics or effectiveness::svd instead:\n{}",
        found.join("\n")
    );
}

#[test]
fn matrix_exponentials_go_through_numerics() {
    // `m.exp()` on a matrix: the operands rotorgen exponentiates are named `m` or `*_mat`.
    let found = offenders(
        &["synth/src", "codegen/src"],
        &[" m.exp()", "(m.exp()", "mat.exp()"],
        &["synth/src/numerics.rs"],
    );
    assert!(
        found.is_empty(),
        "use synth::numerics::expm:\n{}",
        found.join("\n")
    );
}

#[test]
fn user_files_are_read_through_the_bounded_reader() {
    let found = offenders(
        &["synth/src", "codegen/src"],
        &["fs::read(", "fs::read_to_string(", "File::open("],
        &["synth/src/spec/read.rs"],
    );
    assert!(
        found.is_empty(),
        "read user files with synth::spec::read::read_bounded:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_checks_find_what_they_look_for() {
    // A check that cannot fail is no check: each pattern matches the code it polices.
    assert!(!offenders(&["synth/src"], &["try_svd("], &[]).is_empty());
    assert!(!offenders(&["synth/src"], &["m.exp()"], &[]).is_empty());
    assert!(!offenders(&["synth/src"], &["File::open("], &[]).is_empty());
}
