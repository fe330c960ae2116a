//! The invariants ARCHITECTURE.md states for generated crates, checked on every example crate
//! in `generated/` (and shown to fail on a deliberate violation of each):
//! - every published constant is a part of `CONFIG`, derived from it through
//!   `rotorgen_runtime::tables` (or a field of `CONFIG`), or const-asserted against it;
//! - no emitted value is non-finite;
//! - no allocation gain or LQR gain is rounding noise (below `synth::numerics::NOISE_FLOOR` of
//!   its group) other than an exact zero.

use std::path::{Path, PathBuf};

use quote::ToTokens;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Published facts that are not airframe tables: the const-generic rotor count (every array's
/// type), and the build metadata (the version the runtime is checked against is asserted).
const METADATA: [&str; 3] = ["ROTOR_COUNT", "SPEC_SHA256", "ROTORGEN_VERSION"];

fn consts(file: &syn::File) -> Vec<(String, syn::Expr)> {
    file.items
        .iter()
        .filter_map(|item| match item {
            syn::Item::Const(c) => Some((c.ident.to_string(), (*c.expr).clone())),
            _ => None,
        })
        .collect()
}

fn mentions(tokens: &proc_macro2::TokenStream, ident: &str) -> bool {
    tokens.clone().into_iter().any(|t| match t {
        proc_macro2::TokenTree::Ident(i) => i == ident,
        proc_macro2::TokenTree::Group(g) => mentions(&g.stream(), ident),
        _ => false,
    })
}

fn floats(expr: &syn::Expr, out: &mut Vec<f64>) {
    match expr {
        syn::Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Float(f),
            ..
        }) => out.push(f.base10_parse().unwrap_or(f64::NAN)),
        syn::Expr::Unary(syn::ExprUnary {
            op: syn::UnOp::Neg(_),
            expr,
            ..
        }) => {
            let mut inner = Vec::new();
            floats(expr, &mut inner);
            out.extend(inner.into_iter().map(|x| -x));
        }
        syn::Expr::Array(a) => a.elems.iter().for_each(|e| floats(e, out)),
        _ => {}
    }
}

/// The rows of an array-of-arrays literal (a field of a struct literal, found by name).
fn matrix(expr: &syn::Expr, field: &str) -> Vec<Vec<f64>> {
    let mut found = None;
    fn walk<'a>(e: &'a syn::Expr, field: &str, found: &mut Option<&'a syn::Expr>) {
        match e {
            syn::Expr::Struct(s) => {
                for f in &s.fields {
                    if f.member.to_token_stream().to_string() == field {
                        *found = Some(&f.expr);
                    }
                    walk(&f.expr, field, found);
                }
            }
            syn::Expr::Call(c) => c.args.iter().for_each(|a| walk(a, field, found)),
            _ => {}
        }
    }
    walk(expr, field, &mut found);
    match found {
        Some(syn::Expr::Array(rows)) => rows
            .elems
            .iter()
            .map(|r| {
                let mut v = Vec::new();
                floats(r, &mut v);
                v
            })
            .collect(),
        _ => Vec::new(),
    }
}

fn noise_in(group: &[f64], what: &str, out: &mut Vec<String>) {
    let largest = group.iter().map(|x| x.abs()).fold(0.0, f64::max);
    for x in group {
        if *x != 0.0 && x.abs() < synth::numerics::NOISE_FLOOR * largest {
            out.push(format!(
                "{what}: {x:e} is rounding noise beside {largest:e}"
            ));
        }
    }
}

/// Every violation of the invariants in one generated `src/lib.rs`.
fn violations(source: &str) -> Vec<String> {
    let file: syn::File = match syn::parse_str(source) {
        Ok(f) => f,
        Err(e) => return vec![format!("does not parse: {e}")],
    };
    let items = consts(&file);
    let mut out = Vec::new();
    let Some((_, config)) = items.iter().find(|(n, _)| n == "CONFIG") else {
        return vec!["no CONFIG".into()];
    };
    let config_tokens = config.to_token_stream();
    let asserts: Vec<proc_macro2::TokenStream> = items
        .iter()
        .filter(|(n, _)| n == "_")
        .map(|(_, e)| e.to_token_stream())
        .collect();
    for (name, expr) in &items {
        let tokens = expr.to_token_stream();
        if name == "_" || name == "CONFIG" || METADATA.contains(&name.as_str()) {
            continue;
        }
        let text = tokens.to_string();
        let part = mentions(&config_tokens, name);
        // The estimator's configurations are roots of their own, like CONFIG: whole
        // `EstimatorConfig` values the crate's tests assert equal to the host design.
        let estimator_root = name.ends_with("ESTIMATOR_CONFIG")
            && text.starts_with("rotorgen_runtime :: estimation :: EstimatorConfig {");
        let derived = text.starts_with("rotorgen_runtime :: tables ::")
            || text.starts_with("CONFIG .")
            || text.starts_with("ESTIMATOR_CONFIG .")
            || estimator_root;
        // Asserted: the subject of a `tables` check (its first argument, or the version
        // compared with the runtime's), not merely one of the tables it is checked against.
        let asserted = asserts.iter().any(|a| {
            let t = a.to_string();
            t.contains("tables ::")
                && (t.contains(&format!("(& {name} ,"))
                    || t.contains(&format!("VERSION , {name})")))
        });
        if !(part || derived || asserted) {
            out.push(format!(
                "{name} is neither part of CONFIG, derived from it, nor asserted against it"
            ));
        }
        if mentions(&tokens, "NAN")
            || mentions(&tokens, "INFINITY")
            || mentions(&tokens, "NEG_INFINITY")
        {
            out.push(format!("{name} holds a non-finite value"));
        }
    }
    for (name, expr) in &items {
        if name == "ALLOCATOR" {
            let gain = matrix(expr, "wrench_gain");
            for k in 0..gain.first().map_or(0, Vec::len) {
                let column: Vec<f64> = gain.iter().filter_map(|r| r.get(k).copied()).collect();
                noise_in(
                    &column,
                    &format!("ALLOCATOR.wrench_gain column {k}"),
                    &mut out,
                );
            }
        }
        if name == "CONTROL_LAW" {
            for (i, row) in matrix(expr, "k").iter().enumerate() {
                noise_in(row, &format!("CONTROL_LAW.k row {i}"), &mut out);
            }
        }
    }
    out
}

fn example_sources() -> Vec<(String, String)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(root().join("generated")).expect("generated/") {
        let dir = entry.expect("entry").path();
        let lib = dir.join("src/lib.rs");
        if lib.is_file() {
            let name = dir
                .file_name()
                .expect("name")
                .to_string_lossy()
                .into_owned();
            out.push((name, std::fs::read_to_string(&lib).expect("lib.rs")));
        }
    }
    out.sort();
    assert!(out.len() >= 9, "{} generated crates", out.len());
    out
}

#[test]
fn every_example_crate_keeps_the_generated_crate_invariants() {
    for (name, source) in example_sources() {
        let v = violations(&source);
        assert!(v.is_empty(), "generated/{name}: {v:#?}");
    }
}

fn hexa_x_lqr() -> String {
    std::fs::read_to_string(root().join("generated/hexa_x_lqr/src/lib.rs")).expect("lib.rs")
}

#[test]
fn a_table_emitted_as_a_literal_is_a_violation() {
    let source = hexa_x_lqr().replace(
        "rotorgen_runtime::tables::squared(&OMEGA_MAX)",
        "[1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0]",
    );
    let v = violations(&source);
    assert!(v.iter().any(|m| m.starts_with("U_MAX is neither")), "{v:?}");
}

#[test]
fn a_non_finite_constant_is_a_violation() {
    let source = hexa_x_lqr().replacen("derivative_cutoff: ", "derivative_cutoff: f32::NAN + ", 1);
    let v = violations(&source);
    assert!(
        v.iter().any(|m| m == "RATE_GAINS holds a non-finite value"),
        "{v:?}"
    );
}

#[test]
fn rounding_noise_in_a_gain_is_a_violation() {
    // Rotor 1's Mx gain, beside 121212 for the other rotors.
    let source = hexa_x_lqr().replacen("-16666.268, -60606.023", "-16666.268, 1.5e-12", 1);
    let v = violations(&source);
    assert!(
        v.iter()
            .any(|m| m.contains("ALLOCATOR.wrench_gain column 3")),
        "{v:?}"
    );
}

#[test]
fn the_lqr_gains_are_checked_for_noise_too() {
    // The vertical-force row (row 2) has gains of order one; its first entry becomes noise.
    let source = hexa_x_lqr();
    let start = source.find("pub const CONTROL_LAW").expect("CONTROL_LAW");
    let mut at = start;
    for _ in 0..3 {
        at += source[at..].find("        [\n").expect("row") + "        [\n".len();
    }
    let entry_end = at + source[at..].find(',').expect("entry");
    let mut noisy = source.clone();
    noisy.replace_range(at..entry_end, "            3.0e-14");
    let v = violations(&noisy);
    assert!(
        v.iter().any(|m| m.starts_with("CONTROL_LAW.k row 2")),
        "{v:?}"
    );
}

#[test]
fn generated_test_names_do_not_restate_the_thresholds() {
    // The thresholds live once, in synth::verify; a name that says "within 5 cm" goes stale
    // the day the limit changes.
    for entry in std::fs::read_dir(root().join("generated")).expect("generated/") {
        let tests = entry.expect("entry").path().join("tests/closed_loop.rs");
        let Ok(source) = std::fs::read_to_string(&tests) else {
            continue;
        };
        for line in source.lines().filter(|l| l.trim_start().starts_with("fn ")) {
            let name = line
                .trim_start()
                .trim_start_matches("fn ")
                .split('(')
                .next()
                .unwrap_or("");
            let words: Vec<&str> = name.split('_').collect();
            for pair in words.windows(2) {
                let is_number = pair[0].chars().all(|c| c.is_ascii_digit());
                let unit = matches!(pair[1], "s" | "cm" | "m" | "percent" | "deg");
                assert!(
                    !(is_number && unit),
                    "{}: {name} states a threshold",
                    tests.display()
                );
            }
        }
    }
}

#[test]
fn every_generated_readme_carries_the_motor_outputs_the_m4_figures_and_the_build_information() {
    for (name, source) in example_sources() {
        let readme =
            std::fs::read_to_string(root().join("generated").join(&name).join("README.md"))
                .expect("README");
        let hash = source
            .lines()
            .find(|l| l.starts_with("pub const SPEC_SHA256"))
            .and_then(|l| l.split('"').nth(1))
            .expect("SPEC_SHA256");
        let rotors = source
            .lines()
            .find(|l| l.starts_with("pub const ROTOR_COUNT"))
            .and_then(|l| l.trim_end_matches(';').rsplit(' ').next())
            .and_then(|n| n.parse::<usize>().ok())
            .expect("ROTOR_COUNT");
        assert!(readme.contains("## Motor outputs"), "{name}");
        let table_rows = readme
            .lines()
            .skip_while(|l| !l.starts_with("| Output index"))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .count();
        assert_eq!(table_rows, rotors, "{name}: one motor-output row per rotor");
        let m4 = readme.split("## On the Cortex-M4F").nth(1).unwrap_or("");
        assert!(
            m4.contains("instructions") && m4.contains("Flash"),
            "{name}: no M4 figures"
        );
        assert!(
            readme.contains(&format!("SHA-256 `{hash}`")),
            "{name}: no spec hash"
        );
        assert!(readme.contains("(`ROTORGEN_VERSION`)") && readme.contains("(`RUNTIME_VERSION`"));
        assert!(!readme.contains("every 1 calls"), "{name}: grammar");
    }
}
