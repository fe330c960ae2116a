//! `rotorgen generate`: one spec or a directory of them, written or checked.

use std::path::{Component, Path, PathBuf};
use std::process::ExitCode;

use crate::cli::{EXIT_INTERNAL, EXIT_USER_ERROR};
use crate::generate::output::{self, Change, Difference};
use crate::generate::{GenerateSettings, GeneratedCrate, generate};

/// The specs a `generate` call covers, in order.
fn specs(spec: Option<&Path>, all: Option<&Path>) -> Result<Vec<PathBuf>, String> {
    match (spec, all) {
        (Some(s), None) => Ok(vec![s.to_path_buf()]),
        (None, Some(dir)) => {
            let entries = std::fs::read_dir(dir).map_err(|e| {
                format!(
                    "--all: cannot read {}: {e}; expected a directory of specs",
                    dir.display()
                )
            })?;
            let mut list: Vec<PathBuf> = entries
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
                .collect();
            list.sort();
            if list.is_empty() {
                return Err(format!("--all: {} holds no .toml specs", dir.display()));
            }
            Ok(list)
        }
        (Some(_), Some(_)) => Err("give either a SPEC or --all DIR, not both".into()),
        (None, None) => Err("expected a SPEC file or --all DIR".into()),
    }
}

/// `path` made absolute without requiring it to exist (`..` and `.` resolved lexically after
/// the longest existing ancestor is canonicalised).
fn absolute(path: &Path) -> std::io::Result<PathBuf> {
    let joined = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()?.join(path)
    };
    let mut existing = joined.clone();
    let mut rest = Vec::new();
    while !existing.exists() {
        match (existing.file_name(), existing.parent()) {
            (Some(name), Some(parent)) => {
                rest.push(name.to_os_string());
                existing = parent.to_path_buf();
            }
            _ => break,
        }
    }
    let mut out = existing.canonicalize()?;
    for part in rest.iter().rev() {
        match Path::new(part).components().next() {
            Some(Component::ParentDir) => {
                out.pop();
            }
            Some(Component::CurDir) => {}
            _ => out.push(part),
        }
    }
    Ok(out)
}

/// `to` relative to `from` (both absolute), with `/` separators.
fn relative(from: &Path, to: &Path) -> String {
    let f: Vec<_> = from.components().collect();
    let t: Vec<_> = to.components().collect();
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".into(); f.len() - common];
    parts.extend(
        t[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    if parts.is_empty() {
        ".".into()
    } else {
        parts.join("/")
    }
}

fn is_rotorgen_root(dir: &Path) -> bool {
    // Any ancestor of --out is probed; a FIFO named like a manifest must not block.
    synth::spec::read::read_bounded(&dir.join("runtime/Cargo.toml"), 1024 * 1024, "1 MiB")
        .is_ok_and(|t| String::from_utf8_lossy(&t).contains("name = \"rotorgen-runtime\""))
        && dir.join("synth/Cargo.toml").is_file()
}

/// The rotorgen workspace the crate at `out` should depend on: the nearest enclosing one,
/// else the one this binary was built from.
fn workspace_root(out: &Path) -> Option<PathBuf> {
    let mut dir = out.parent();
    while let Some(d) = dir {
        if is_rotorgen_root(d) {
            return Some(d.to_path_buf());
        }
        dir = d.parent();
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    built.canonicalize().ok().filter(|d| is_rotorgen_root(d))
}

/// Where `scripts/m4-check.sh` records the figures the generated READMEs quote.
pub const M4_FIGURES: &str = "firmware/m4-figures.json";

/// The recorded M4 figures of crate `name` in the checkout at `root`, if there are any (a
/// missing or unreadable record only means the README says how to measure).
fn m4_figures(root: &Path, name: &str) -> Option<crate::generate::M4Figures> {
    let bytes =
        synth::spec::read::read_bounded(&root.join(M4_FIGURES), 1 << 20, "M4 figures").ok()?;
    let json: serde_json::Value = serde_json::from_slice(&bytes).ok()?;
    let entry = json.get("crates")?.get(name)?;
    let text_of = |key: &str| entry.get(key)?.as_str().map(str::to_string);
    let number = |key: &str| entry.get(key)?.as_u64();
    Some(crate::generate::M4Figures {
        spec_sha256: text_of("spec_sha256")?,
        rotorgen_version: text_of("rotorgen_version")?,
        opt: json.get("opt")?.as_str()?.to_string(),
        step_hover_median: number("step_hover_median")?,
        step_worst: number("step_worst")?,
        allocate_worst: number("allocate_worst")?,
        flash_bytes: number("flash_bytes")?,
        ram_state_bytes: number("ram_state_bytes")?,
        ram_stack_bytes: number("ram_stack_bytes")?,
        estimator: (|| {
            Some(crate::generate::M4EstimatorFigures {
                imu_update_worst: number("imu_update_worst")?,
                fix_update_worst: number("fix_update_worst")?,
                flash_bytes: number("estimator_flash_bytes")?,
                ram_bytes: number("ram_estimator_bytes")?,
            })
        })(),
    })
}

struct Planned {
    spec: PathBuf,
    out: PathBuf,
    krate: GeneratedCrate,
}

fn plan(
    spec: &Path,
    out: Option<&Path>,
    relaxations: &[crate::accept_arg::Relaxation],
) -> Result<Planned, (u8, String)> {
    let loaded = crate::accept_arg::load(spec, relaxations).map_err(|e| match e {
        crate::accept_arg::AcceptError::Spec(e) => (
            EXIT_USER_ERROR,
            crate::diagnostics::render_spec_error(&e)
                .trim_end()
                .to_string(),
        ),
        crate::accept_arg::AcceptError::Usage(m) => (EXIT_USER_ERROR, format!("error: {m}")),
    })?;
    if let Some(d) = synth::pipeline::refusal(&loaded) {
        return Err((
            EXIT_USER_ERROR,
            format!(
                "{}error: {}: no crate for an airframe whose acceptance is refused; nothing was written (relax a criterion with --accept NAME[=VALUE], which the crate's README and tests then state)",
                crate::diagnostics::render(&loaded.path, &loaded.text, std::slice::from_ref(&d)),
                spec.display()
            ),
        ));
    }
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| Path::new("generated").join(&loaded.airframe.name));
    let abs = absolute(&out).map_err(|e| {
        (
            EXIT_USER_ERROR,
            format!("--out: cannot resolve {}: {e}", out.display()),
        )
    })?;
    let root = workspace_root(&abs).ok_or_else(|| {
        (
            EXIT_USER_ERROR,
            format!(
                "{}: cannot find the rotorgen workspace (the runtime and synth crates the \
                 generated crate depends on); generate inside a rotorgen checkout",
                out.display()
            ),
        )
    })?;
    // Inside the checkout that holds it, a crate under generated/ is a workspace member and
    // refers to the runtime by a relative path (reproducible, checked in). Anywhere else it is
    // its own workspace; outside a checkout the paths are absolute, so the crate still builds
    // when moved (it then depends on where the rotorgen checkout is).
    let enclosing = abs.ancestors().skip(1).any(|d| d == root);
    let member = enclosing
        && abs
            .strip_prefix(&root)
            .is_ok_and(|rel| rel.parent() == Some(Path::new("generated")));
    let (runtime, synth_crate) = if enclosing {
        (
            relative(&abs, &root.join("runtime")),
            relative(&abs, &root.join("synth")),
        )
    } else {
        (
            root.join("runtime").to_string_lossy().replace('\\', "/"),
            root.join("synth").to_string_lossy().replace('\\', "/"),
        )
    };
    let settings = GenerateSettings::default()
        .runtime_path(runtime)
        .synth_path(synth_crate)
        .standalone(!member)
        .m4(m4_figures(&root, &loaded.airframe.name));
    let krate = generate(&loaded, &settings).map_err(|e| (EXIT_INTERNAL, format!("error: {e}")))?;
    Ok(Planned {
        spec: spec.to_path_buf(),
        out,
        krate,
    })
}

/// Runs `rotorgen generate`.
pub fn run(
    spec: Option<&Path>,
    all: Option<&Path>,
    out: Option<&Path>,
    check: bool,
    accept: &[String],
) -> ExitCode {
    let relaxations = match crate::accept_arg::parse(accept) {
        Ok(r) => r,
        Err(m) => {
            eprintln!("error: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    let list = match specs(spec, all) {
        Ok(l) => l,
        Err(m) => {
            eprintln!("error: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    if out.is_some() && list.len() > 1 {
        eprintln!("error: --out names one crate's directory; it cannot be used with --all");
        return ExitCode::from(EXIT_USER_ERROR);
    }
    // A destination that cannot be a directory is refused before the acceptance search's
    // seconds, as `report` refuses it (it was an OS error after the search: "File exists").
    if let (Some(dir), false) = (out, check)
        && let Err(e) = crate::destination::directory(dir)
    {
        eprintln!("error: --out: {e}");
        return ExitCode::from(EXIT_USER_ERROR);
    }
    // Everything is generated in memory before anything is written: one bad spec in --all
    // leaves every crate as it was.
    let mut planned = Vec::new();
    let mut worst = 0u8;
    // Each spec's acceptance search flies its scenarios; specs are planned side by side.
    use rayon::prelude::*;
    let plans: Vec<Result<Planned, (u8, String)>> = list
        .par_iter()
        .map(|s| plan(s, out, &relaxations))
        .collect();
    for p in plans {
        match p {
            Ok(p) => planned.push(p),
            Err((code, m)) => {
                eprintln!("{m}");
                worst = worst.max(code);
            }
        }
    }
    let mut names = std::collections::BTreeMap::new();
    for p in &planned {
        if let Some(first) = names.insert(p.out.clone(), p.spec.clone()) {
            eprintln!(
                "error: {} and {} would both generate {}; give them different `name`s",
                first.display(),
                p.spec.display(),
                p.out.display()
            );
            worst = worst.max(EXIT_USER_ERROR);
        }
    }
    if worst != 0 {
        return ExitCode::from(worst);
    }
    if check {
        return run_check(&planned);
    }
    // Lines are printed after every crate is written: a closed stdout must not stop the work.
    let mut report = String::new();
    for p in &planned {
        match output::write(&p.krate, &p.out) {
            Ok(changes) => {
                let changed = changes
                    .iter()
                    .filter(|(_, c)| *c != Change::Unchanged)
                    .count();
                report.push_str(&format!(
                    "{}: {} ({} of {} files changed)\n",
                    p.spec.display(),
                    p.out.display(),
                    changed,
                    p.krate.files.len()
                ));
            }
            Err(e) => {
                eprintln!("error: {e}");
                let code = match e {
                    output::OutputError::NotGenerated(_)
                    | output::OutputError::OtherSpec { .. } => EXIT_USER_ERROR,
                    output::OutputError::Io { .. } => EXIT_USER_ERROR,
                };
                crate::cli::print_stdout(&report);
                return ExitCode::from(code);
            }
        }
    }
    if crate::cli::print_stdout(&report) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_INTERNAL)
    }
}

fn run_check(planned: &[Planned]) -> ExitCode {
    let mut stale = 0;
    for p in planned {
        for (rel, d) in output::differences(&p.krate, &p.out) {
            stale += 1;
            let what = match d {
                Difference::Missing => "missing",
                Difference::Stale => "differs from what the spec generates",
                Difference::Extra => "generated earlier but no longer produced",
            };
            eprintln!(
                "stale: {}: {what}; fix with `rotorgen generate {}{}`",
                p.out.join(&rel).display(),
                p.spec.display(),
                if p.out == Path::new("generated").join(&p.krate.name) {
                    String::new()
                } else {
                    format!(" --out {}", p.out.display())
                }
            );
        }
    }
    if stale == 0 {
        crate::cli::print_stdout(&format!(
            "generated crates are up to date ({} checked)",
            planned.len()
        ));
        ExitCode::SUCCESS
    } else {
        eprintln!("error: {stale} generated file(s) are stale");
        ExitCode::from(crate::cli::EXIT_CHECK_FAILED)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_walk_up_then_down() {
        assert_eq!(
            relative(Path::new("/a/b/generated/x"), Path::new("/a/b/runtime")),
            "../../runtime"
        );
        assert_eq!(
            relative(Path::new("/tmp/x"), Path::new("/a/runtime")),
            "../../a/runtime"
        );
    }
}
