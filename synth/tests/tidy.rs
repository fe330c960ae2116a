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
        &["synth/src/numerics.rs"],
    );
    assert!(
        found.is_empty(),
        "call the capped wrappers in synth::numerics instead:\n{}",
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
fn only_the_loop_bounds_of_the_two_builds_hide_values_from_the_optimiser() {
    // The compact build differs from the default in loop structure only (ARCHITECTURE.md,
    // runtime), because the one place that hides a bound is `unroll`; a `black_box` or a
    // `cfg(feature = "compact")` anywhere else in the runtime could change what it computes.
    let found = offenders(
        &["runtime/src"],
        &["black_box", "feature = \"compact\""],
        &["runtime/src/unroll.rs"],
    );
    assert!(
        found.is_empty(),
        "hide loop bounds through runtime/src/unroll.rs only:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_checks_find_what_they_look_for() {
    // A check that cannot fail is no check: each pattern matches the code it polices.
    assert!(!offenders(&["synth/src"], &["try_svd("], &[]).is_empty());
    assert!(!offenders(&["synth/src"], &["m.exp()"], &[]).is_empty());
    assert!(!offenders(&["synth/src"], &["File::open("], &[]).is_empty());
    assert!(!offenders(&["runtime/src"], &["black_box"], &[]).is_empty());
}

/// The `crate::<module>` references of every top-level module of `synth/src` (test code
/// excluded: `tests.rs` files and everything after a `#[cfg(test)]`).
fn module_graph() -> std::collections::BTreeMap<String, std::collections::BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let modules: Vec<String> = std::fs::read_dir(&src)
        .expect("src")
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let name = name.strip_suffix(".rs").map(str::to_string).unwrap_or(name);
            (name != "lib").then_some(name)
        })
        .collect();
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut graph = std::collections::BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(&src).expect("under src");
        let first = rel.iter().next().expect("component").to_string_lossy();
        let top = first.strip_suffix(".rs").unwrap_or(&first).to_string();
        if top == "lib" || rel.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let text = std::fs::read_to_string(&f).expect("source");
        let code: String = text
            .split("#[cfg(test)]")
            .next()
            .unwrap_or("")
            .lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n");
        let code = code.as_str();
        let deps = graph
            .entry(top.clone())
            .or_insert_with(std::collections::BTreeSet::new);
        for m in &modules {
            let direct =
                code.contains(&format!("crate::{m}::")) || code.contains(&format!("crate::{m};"));
            let grouped = code.split("use crate::{").skip(1).any(|g| {
                let group = g.split('}').next().unwrap_or("");
                group
                    .split([',', ' ', '\n'])
                    .any(|p| p.starts_with(&format!("{m}::")) || p == m)
            });
            if m != &top && (direct || grouped) {
                deps.insert(m.clone());
            }
        }
    }
    graph
}

/// A cycle in `graph`, if any, as the path that closes it.
fn find_cycle(
    graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut std::collections::BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == node) {
            let mut cycle = path[i..].to_vec();
            cycle.push(node.to_string());
            return Some(cycle);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(c) = visit(next, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = std::collections::BTreeSet::new();
    graph
        .keys()
        .find_map(|k| visit(k, graph, &mut Vec::new(), &mut done))
}

#[test]
fn synth_modules_depend_on_each_other_without_cycles() {
    let graph = module_graph();
    assert!(
        graph.contains_key("spec") && graph.contains_key("control"),
        "{graph:?}"
    );
    if let Some(cycle) = find_cycle(&graph) {
        panic!("synth's modules form a cycle: {}", cycle.join(" -> "));
    }
    // The layering ARCHITECTURE.md states: loading a spec neither validates physics by itself
    // nor designs; control never flies the acceptance checks, and neither it nor verify
    // searches a design to them (acceptance sits above both), nor flies the seeds'
    // experiments (experiments sits above them too); numerics is the bottom.
    let forbidden = [
        ("control", "acceptance"),
        ("verify", "acceptance"),
        ("sim", "acceptance"),
        ("control", "experiments"),
        ("verify", "experiments"),
        ("sim", "experiments"),
        ("spec", "validate"),
        ("spec", "control"),
        ("spec", "pipeline"),
        ("control", "verify"),
        ("control", "pipeline"),
        ("numerics", "effectiveness"),
        ("numerics", "spec"),
    ];
    for (from, to) in forbidden {
        assert!(
            !graph.get(from).is_some_and(|d| d.contains(to)),
            "synth::{from} must not depend on synth::{to}"
        );
    }
}

#[test]
fn the_cycle_check_finds_a_cycle() {
    let mut graph = std::collections::BTreeMap::new();
    let edge =
        |to: &str| std::iter::once(to.to_string()).collect::<std::collections::BTreeSet<_>>();
    graph.insert("spec".to_string(), edge("control"));
    graph.insert("control".to_string(), edge("verify"));
    graph.insert("verify".to_string(), edge("spec"));
    let cycle = find_cycle(&graph).expect("a cycle");
    assert_eq!(cycle.first(), cycle.last());
    assert_eq!(cycle.len(), 4, "{cycle:?}");
    graph.insert("verify".to_string(), std::collections::BTreeSet::new());
    assert_eq!(find_cycle(&graph), None);
}

#[test]
fn only_convex_talks_to_clarabel_and_the_runtime_has_no_serde() {
    let found = offenders(
        &["synth/src", "codegen/src"],
        &["clarabel::"],
        &["synth/src/convex.rs"],
    );
    assert!(
        found.is_empty(),
        "clarabel outside synth::convex:\n{}",
        found.join("\n")
    );
    let found = offenders(
        &["runtime/src"],
        &["serde", "extern crate std", "alloc::"],
        &[],
    );
    assert!(
        found.is_empty(),
        "the runtime is no_std and has no serde:\n{}",
        found.join("\n")
    );
    let manifest = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../runtime/Cargo.toml"),
    )
    .expect("runtime manifest");
    let deps = manifest.split("[dependencies]").nth(1).unwrap_or("");
    let deps = deps.split("\n[").next().unwrap_or("");
    assert!(
        deps.lines()
            .all(|l| l.trim().is_empty() || l.trim_start().starts_with('#')),
        "the runtime depends on nothing:\n{deps}"
    );
    // And the checks can fail: they see what they police where it is allowed.
    assert!(!offenders(&["synth/src"], &["clarabel::"], &[]).is_empty());
    assert!(!offenders(&["synth/src"], &["serde"], &[]).is_empty());
}

#[test]
fn the_generator_is_a_library_without_the_cli() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let manifest = std::fs::read_to_string(root.join("generator/Cargo.toml")).expect("manifest");
    let deps = manifest.split("[dependencies]").nth(1).unwrap_or("");
    let deps = deps.split("\n[").next().unwrap_or("");
    for cli_crate in [
        "clap",
        "miette",
        "indicatif",
        "plotters",
        "codegen",
        "serde_json",
        "rayon",
    ] {
        assert!(
            !deps.lines().any(|l| l.trim_start().starts_with(cli_crate)),
            "generator/Cargo.toml depends on {cli_crate}: the generator is a library the CLI calls"
        );
    }
    let mut found = offenders(
        &["generator/src"],
        &[
            "codegen::",
            "clap::",
            "miette::",
            "indicatif::",
            "plotters::",
        ],
        &[],
    );
    // Printing is the front end's, except in the generated tests' own code.
    found.extend(offenders(
        &["generator/src"],
        &["println!", "eprintln!"],
        &["generator/src/tests_rs.rs"],
    ));
    assert!(
        found.is_empty(),
        "CLI concerns in the generator:\n{}",
        found.join("\n")
    );
    // The same search finds them where they belong.
    assert!(!offenders(&["codegen/src"], &["clap::", "eprintln!"], &[]).is_empty());
}

#[test]
fn rotor_counts_are_dispatched_in_one_place() {
    let found = offenders(
        &["synth/src", "codegen/src", "generator/src"],
        &["29 30 31 32"],
        &["synth/src/lib.rs"],
    );
    assert!(
        found.is_empty(),
        "use synth::with_rotor_count!:\n{}",
        found.join("\n")
    );
    assert!(!offenders(&["synth/src"], &["29 30 31 32"], &[]).is_empty());
}

#[test]
fn the_spec_names_every_acceptance_criterion_the_thresholds_have() {
    // `[acceptance]` is parsed in `spec`, which may not depend on `verify`: the two lists are
    // kept one by this test.
    let thresholds: Vec<&str> = synth::verify::Thresholds::DEFAULT
        .named()
        .iter()
        .map(|(n, _)| *n)
        .collect();
    assert_eq!(thresholds, synth::spec::acceptance::CRITERIA);
}

/// The flights on estimates a checked-in generated crate's tests make, in file order, as
/// `(source, check)` spelled as in `Debug` (`("Mocap", "RotorFailure(3)")`).
fn estimated_flights_in(closed_loop: &str) -> Vec<(String, String)> {
    closed_loop
        .lines()
        .filter_map(|line| {
            let call = line
                .trim()
                .strip_prefix("run_estimated(PositionSourceKind::")?;
            let (source, rest) = call.split_once(", Check::")?;
            let check = rest.strip_suffix(");")?.replace("usize", "");
            Some((source.to_string(), check))
        })
        .collect()
}

/// `synth::acceptance::crate_estimated_checks` names the flights on estimates a generated
/// crate's tests make, for the search's gate (`crate_tests_fail`); the generator writes them
/// itself. Every checked-in crate's tests make exactly those, in that order.
#[test]
fn the_flights_on_estimates_the_search_knows_are_the_ones_each_crate_makes() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut compared = 0;
    for entry in std::fs::read_dir(root.join("specs")).expect("specs/") {
        let spec = entry.expect("an entry").path();
        let name = spec
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default();
        let tests = root
            .join("generated")
            .join(name)
            .join("tests/closed_loop.rs");
        let Ok(text) = std::fs::read_to_string(&tests) else {
            continue;
        };
        let airframe = synth::load(&spec).expect("an example spec loads").airframe;
        let known: Vec<(String, String)> = synth::acceptance::crate_estimated_checks(&airframe)
            .into_iter()
            .map(|(source, check)| (format!("{source:?}"), format!("{check:?}")))
            .collect();
        assert_eq!(estimated_flights_in(&text), known, "{}", tests.display());
        compared += 1;
    }
    assert!(compared >= 10, "only {compared} generated crates compared");
}
