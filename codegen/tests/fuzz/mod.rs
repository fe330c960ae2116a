//! The in-process fuzzing campaign: structure-aware mutations of the example specs and every
//! fixture, driven through the whole pipeline (`check`, `generate` in memory, a short
//! `simulate`, `import px4`), each case under a time limit, every outcome counted.
//!
//! A case is a defect when the pipeline panics, takes longer than its time limit, fails
//! internally on an accepted spec (what the CLI reports with exit status 1), or prints `null`
//! where a number belongs. Rejections (exit status 2) are the expected answer to most mutants and
//! must come with a located message. Everything is seeded: case `k` of seed `s` is the same
//! mutant on every machine, and a failure prints the seed that replays it.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What one case ended as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Outcome {
    /// A spec error, located in the file (exit status 2).
    Rejected,
    /// Accepted: analysed, reported, generated and flown briefly.
    Accepted,
    /// PX4 parameters refused with a message by line (exit status 2).
    Px4Rejected,
    /// PX4 parameters imported to a valid spec.
    Px4Imported,
    /// Defect: a panic.
    Panic,
    /// Defect: the case took longer than its time limit.
    OverTime,
    /// Defect: an internal failure on accepted input (exit status 1).
    Internal,
    /// Defect: output with `null` where a number belongs, or an unlocated message.
    BadOutput,
}

impl Outcome {
    /// Whether the outcome is a defect.
    pub fn is_defect(self) -> bool {
        matches!(
            self,
            Outcome::Panic | Outcome::OverTime | Outcome::Internal | Outcome::BadOutput
        )
    }
}

/// A seed document the mutants start from.
#[derive(Debug, Clone)]
pub struct Seed {
    /// File it came from.
    pub path: PathBuf,
    /// Its text.
    pub text: String,
    /// PX4 parameters rather than a spec.
    pub px4: bool,
    /// An example airframe that rotorgen accepts as it stands.
    pub valid: bool,
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn files_in(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|e| e == ext))
                .collect()
        })
        .unwrap_or_default();
    out.sort();
    out
}

/// Every example spec and fixture: `specs/`, `tests/malformed/`, `tests/allocation/`,
/// `tests/hostile/`, and the PX4 parameter files and start-up scripts under `tests/px4/`.
pub fn seeds() -> Vec<Seed> {
    let r = repo();
    let mut out = Vec::new();
    for dir in [
        "specs",
        "tests/malformed",
        "tests/allocation",
        "tests/hostile",
    ] {
        for path in files_in(&r.join(dir), "toml") {
            let text = std::fs::read_to_string(&path).unwrap_or_default();
            out.push(Seed {
                path,
                text,
                px4: false,
                valid: dir == "specs",
            });
        }
    }
    for dir in [
        "tests/px4",
        "tests/px4/malformed",
        "tests/px4/airframes",
        "tests/hostile",
    ] {
        let mut paths = files_in(&r.join(dir), "params");
        paths.extend(files_in(&r.join(dir), "sh"));
        for path in paths {
            let text = std::fs::read_to_string(&path).unwrap_or_default();
            out.push(Seed {
                path,
                text,
                px4: true,
                valid: dir == "tests/px4" || dir == "tests/px4/airframes",
            });
        }
    }
    out
}

const EXTREMES: &[&str] = &[
    "0",
    "-0.0",
    "1",
    "-1",
    "1e-300",
    "1e300",
    "1e154",
    "-1e154",
    "1e39",
    "3.4e38",
    "1e-45",
    "5e-324",
    "1.7976931348623157e308",
    "nan",
    "inf",
    "-inf",
    "0.5",
    "2",
    "4.68",
    "1e4",
    "1e-6",
    "1e6",
    "1e10",
    "-1e10",
    "9223372036854775807",
    "-9223372036854775808",
    "0x7f",
    "1_000",
    "65536",
    "32",
    "33",
    "0.001",
    "100000",
    "1e100",
];

/// Field names to insert: every one a spec may hold (from the parser itself), and a few it
/// may not.
fn keys() -> Vec<&'static str> {
    let mut k = synth::spec::field_names();
    k.extend(["omega_mx", "rotor_default", "Mass", "extra"]);
    k
}

const HEADERS: &[&str] = &[
    "[body]",
    "[rotor_defaults]",
    "[layout]",
    "[[rotor]]",
    "[allocation]",
    "[allocation.priority]",
    "[control]",
    "[rotor_defaults.esc]",
    "[misc]",
    "[[body]]",
];

const STRINGS: &[&str] = &[
    "\"ccw\"",
    "\"cw\"",
    "\"alternating\"",
    "\"cascade\"",
    "\"lqr\"",
    "\"euler\"",
    "\"geometric\"",
    "\"\"",
    "\"hexa_x\"",
    "\"Name With Spaces\"",
    "\"\u{1F681}\"",
];

const PX4_NAMES: &[&str] = &[
    "CA_ROTOR_COUNT",
    "CA_AIRFRAME",
    "CA_ROTOR0_PX",
    "CA_ROTOR1_PY",
    "CA_ROTOR2_PZ",
    "CA_ROTOR3_AX",
    "CA_ROTOR0_AZ",
    "CA_ROTOR1_CT",
    "CA_ROTOR2_KM",
    "CA_ROTOR7_PX",
    "CA_ROTOR31_PX",
    "CA_R_REV",
    "MPC_THR_HOVER",
];

fn value(rng: &mut ChaCha8Rng) -> String {
    match rng.random_range(0..6) {
        0 => EXTREMES[rng.random_range(0..EXTREMES.len())].to_string(),
        1 => STRINGS[rng.random_range(0..STRINGS.len())].to_string(),
        2 => {
            let n = rng.random_range(0..5);
            let items: Vec<String> = (0..n)
                .map(|_| EXTREMES[rng.random_range(0..EXTREMES.len())].to_string())
                .collect();
            format!("[{}]", items.join(", "))
        }
        3 => format!(
            "{:e}",
            rng.random::<f64>() * 10f64.powi(rng.random_range(-12..12))
        ),
        4 => {
            let keys = keys();
            let k = keys[rng.random_range(0..keys.len())];
            format!(
                "{{ {k} = {} }}",
                EXTREMES[rng.random_range(0..EXTREMES.len())]
            )
        }
        _ => [
            "true",
            "false",
            "1979-05-27T07:32:00Z",
            "[[1, 2, 3], [4, 5, 6], [7, 8, 9]]",
        ][rng.random_range(0..4)]
        .to_string(),
    }
}

/// Byte ranges of the numbers in `text` (a digit-led token, or a sign followed by one).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let starts = bytes[i].is_ascii_digit()
            || ((bytes[i] == b'-' || bytes[i] == b'+')
                && bytes.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_');
        if starts && !after_word {
            let mut j = i + 1;
            while j < bytes.len()
                && (bytes[j].is_ascii_alphanumeric()
                    || matches!(bytes[j], b'.' | b'-' | b'+' | b'_'))
            {
                j += 1;
            }
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn boundary(text: &str, at: usize) -> usize {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// One structure-aware mutation of `text`.
fn mutate(text: &str, px4: bool, rng: &mut ChaCha8Rng) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let pick_line = |rng: &mut ChaCha8Rng| {
        if lines.is_empty() {
            0
        } else {
            rng.random_range(0..lines.len())
        }
    };
    let join = |v: Vec<String>| v.join("\n") + "\n";
    let owned = || lines.iter().map(|l| l.to_string()).collect::<Vec<_>>();
    match rng.random_range(0..13) {
        // A number replaced by an extreme, or scaled by a power of ten.
        0..=3 => {
            let spots = numbers(text);
            if spots.is_empty() {
                return text.to_string();
            }
            let (a, b) = spots[rng.random_range(0..spots.len())];
            let x: f64 = text[a..b].replace('_', "").parse().unwrap_or(1.0);
            let with = match rng.random_range(0..3) {
                0 => EXTREMES[rng.random_range(0..EXTREMES.len())].to_string(),
                1 => format!("{:e}", x * 10f64.powi(rng.random_range(-15..16))),
                // A plausible airframe nobody wrote: the design, generator and simulator see it.
                _ => format!("{:e}", x * rng.random_range(0.5..2.0)),
            };
            format!("{}{with}{}", &text[..a], &text[b..])
        }
        4 => {
            let mut v = owned();
            if !v.is_empty() {
                v.remove(pick_line(rng));
            }
            join(v)
        }
        5 => {
            let mut v = owned();
            if !v.is_empty() {
                let i = pick_line(rng);
                let l = v[i].clone();
                v.insert(i, l);
            }
            join(v)
        }
        6 => {
            let mut v = owned();
            if v.len() > 1 {
                let (i, j) = (pick_line(rng), pick_line(rng));
                v.swap(i, j);
            }
            join(v)
        }
        7 | 8 => {
            let mut v = owned();
            let line = if px4 {
                let name = PX4_NAMES[rng.random_range(0..PX4_NAMES.len())];
                let val = EXTREMES[rng.random_range(0..EXTREMES.len())];
                match rng.random_range(0..4) {
                    0 => format!("1\t1\t{name}\t{val}\t9"),
                    1 => format!("param set-default {name} {val}"),
                    2 => format!("param set {name} {val}"),
                    _ => [
                        ". ${R}etc/init.d/rc.mc_defaults",
                        "set MIXER hexa_x",
                        "if [ 1 ]",
                        "fi",
                    ][rng.random_range(0..4)]
                    .to_string(),
                }
            } else if rng.random_bool(0.25) {
                HEADERS[rng.random_range(0..HEADERS.len())].to_string()
            } else {
                let keys = keys();
                format!("{} = {}", keys[rng.random_range(0..keys.len())], value(rng))
            };
            let at = if v.is_empty() { 0 } else { pick_line(rng) + 1 };
            v.insert(at.min(v.len()), line);
            join(v)
        }
        9 => {
            // A quoted string replaced.
            let quotes: Vec<usize> = text.match_indices('"').map(|(i, _)| i).collect();
            if quotes.len() < 2 {
                return text.to_string();
            }
            let k = rng.random_range(0..quotes.len() / 2) * 2;
            let (a, b) = (quotes[k], quotes[k + 1] + 1);
            format!(
                "{}{}{}",
                &text[..a],
                STRINGS[rng.random_range(0..STRINGS.len())],
                &text[b..]
            )
        }
        10 => {
            // Byte noise: a few characters inserted or deleted.
            let at = boundary(text, rng.random_range(0..=text.len()));
            if rng.random_bool(0.5) {
                let noise: String = (0..rng.random_range(1..4))
                    .map(|_| {
                        [
                            '[', ']', '{', '}', '=', ',', '"', '\'', '#', '\n', '\t', '\u{0}', 'é',
                            '\u{FEFF}', '1', '.',
                        ][rng.random_range(0..16)]
                    })
                    .collect();
                format!("{}{noise}{}", &text[..at], &text[at..])
            } else {
                let end = boundary(text, at + rng.random_range(1..24));
                format!("{}{}", &text[..at], &text[end.max(at)..])
            }
        }
        11 => {
            // Truncated.
            let at = boundary(text, rng.random_range(0..=text.len()));
            text[..at].to_string()
        }
        _ => {
            // A very long line (miette cannot render columns past 65,535).
            let mut v = owned();
            let pad = " ".repeat(rng.random_range(60_000..80_000));
            let at = if v.is_empty() { 0 } else { pick_line(rng) };
            let keys = keys();
            let line = format!(
                "{pad}{} = {}",
                keys[rng.random_range(0..keys.len())],
                value(rng)
            );
            v.insert(at.min(v.len()), line);
            join(v)
        }
    }
}

/// The mutant of case `case` in the campaign seeded `seed`.
pub fn mutant(seeds: &[Seed], seed: u64, case: u64) -> (usize, String) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ case.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    // Most mutants start from a valid example, so that many get past the parser and reach
    // the design, the generator and the simulator; the rest from any fixture.
    let pick = |rng: &mut ChaCha8Rng, px4: bool| {
        let valid: Vec<usize> = (0..seeds.len())
            .filter(|&i| seeds[i].valid && seeds[i].px4 == px4)
            .collect();
        (!valid.is_empty()).then(|| valid[rng.random_range(0..valid.len())])
    };
    // Half from a valid example spec, a sixth from a PX4 file that imports, the rest from any
    // seed (fixtures that are refused included).
    let which = match rng.random_range(0..6) {
        0..=2 => pick(&mut rng, false),
        3 => pick(&mut rng, true),
        _ => None,
    }
    .unwrap_or_else(|| rng.random_range(0..seeds.len()));
    let s = &seeds[which];
    let mut text = s.text.clone();
    let edits = match rng.random_range(0..8) {
        0..=3 => 1,
        4 | 5 => 2,
        6 => 3,
        _ => 4,
    };
    for _ in 0..edits {
        text = mutate(&text, s.px4, &mut rng);
    }
    (which, text)
}

/// Keys whose `null` is an absent part, not a missing number.
const MAY_BE_NULL: &[&str] = &[
    "authority",
    "speed_loop",
    "lqr",
    "crossover_rad_s",
    "bandwidth_hz",
    "description",
    "cause",
    // Where tilted rotors' spin-up reaction does not hold the rate loop (most airframes).
    "reaction_limit",
    // Absent when the spec was designed at a fixed tuning without flying (as here).
    "acceptance",
    // The tuning's LQR share: null where the design is not the LQR law at a share the
    // acceptance search chose.
    "lqr_tracking_share",
];

/// The first `null` where a number belongs in a JSON document, as a path.
pub fn null_number(v: &serde_json::Value, path: &str) -> Option<String> {
    match v {
        serde_json::Value::Null => Some(path.to_string()),
        serde_json::Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, x)| null_number(x, &format!("{path}[{i}]"))),
        serde_json::Value::Object(map) => map.iter().find_map(|(k, x)| {
            if x.is_null() && MAY_BE_NULL.contains(&k.as_str()) {
                None
            } else {
                null_number(x, &format!("{path}.{k}"))
            }
        }),
        _ => None,
    }
}

/// Everything `check`, `generate` and a short `simulate` do with an accepted spec.
fn accepted(spec: &synth::DesignedSpec, simulate: bool) -> Result<(), (Outcome, String)> {
    let analysis = synth::analyse(&spec.airframe)
        .map_err(|e| (Outcome::Internal, format!("analysis: {e}")))?;
    let _ = codegen::check_report::text(spec, &analysis, &spec.design, spec.acceptance.as_ref());
    let json =
        codegen::check_report::json(spec, &analysis, &spec.design, spec.acceptance.as_ref(), &[]);
    let doc: serde_json::Value = serde_json::from_str(&json)
        .map_err(|e| (Outcome::BadOutput, format!("check --json is not JSON: {e}")))?;
    if let Some(path) = null_number(&doc, "") {
        return Err((Outcome::BadOutput, format!("check --json: null at {path}")));
    }
    codegen::generate::generate(spec, &codegen::generate::GenerateSettings::default())
        .map_err(|e| (Outcome::Internal, format!("generate: {e}")))?;
    if simulate {
        let mut scenario = synth::sim::Scenario::standard("hover", spec.airframe.rotor_count())
            .ok_or((Outcome::Internal, "no hover scenario".to_string()))?;
        scenario.duration = 0.2;
        let (doc, _) = codegen::simulate_report::run(spec, &scenario, None)
            .map_err(|_| (Outcome::Internal, "simulate failed".to_string()))?;
        let v = serde_json::to_value(&doc)
            .map_err(|e| (Outcome::BadOutput, format!("simulate JSON: {e}")))?;
        if let Some(path) = null_number(&v, "") {
            return Err((
                Outcome::BadOutput,
                format!("simulate --json: null at {path}"),
            ));
        }
    }
    Ok(())
}

fn spec_case(text: &str, simulate: bool) -> Result<Outcome, (Outcome, String)> {
    let path = Path::new("fuzz.toml");
    match synth::load_str_designed(path, text.to_string()) {
        Ok(spec) => {
            let _ = codegen::diagnostics::render(&spec.path, &spec.text, &spec.warnings);
            accepted(&spec, simulate)?;
            Ok(Outcome::Accepted)
        }
        Err(err) => {
            let rendered = codegen::diagnostics::render_spec_error(&err);
            if !rendered.contains("fuzz.toml:") {
                return Err((Outcome::BadOutput, format!("unlocated: {rendered}")));
            }
            if let synth::SpecError::Invalid { diagnostics, .. } = &err
                && !diagnostics.iter().any(synth::spec::Diagnostic::is_error)
            {
                return Err((Outcome::BadOutput, "rejected without an error".into()));
            }
            Ok(Outcome::Rejected)
        }
    }
}

fn px4_case(text: &str, base: &synth::LoadedSpec) -> Result<Outcome, (Outcome, String)> {
    let Ok(set) = codegen::px4::params::parse(text) else {
        return Ok(Outcome::Px4Rejected);
    };
    let options = codegen::px4::ImportOptions {
        base: Some(base),
        name: Some("fuzzed".into()),
        omega_max: None,
    };
    let Ok((spec_text, _)) = codegen::px4::import(&set, Path::new("fuzz.params"), &options) else {
        return Ok(Outcome::Px4Rejected);
    };
    match synth::load_str_designed(Path::new("<imported spec>"), spec_text) {
        Ok(spec) => {
            synth::analyse(&spec.airframe)
                .map_err(|e| (Outcome::Internal, format!("import analysis: {e}")))?;
            Ok(Outcome::Px4Imported)
        }
        Err(_) => Ok(Outcome::Px4Rejected),
    }
}

/// A campaign's settings.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// Number of cases.
    pub cases: u64,
    /// Campaign seed.
    pub seed: u64,
    /// A case slower than this is a defect.
    pub time_limit: Duration,
    /// A case slower than this stops the campaign (a hang cannot be interrupted in process).
    pub hang_limit: Duration,
    /// Worker threads.
    pub workers: usize,
    /// Fly accepted specs briefly every this many accepted cases (1 = always).
    pub simulate_every: u64,
}

/// What a campaign found.
#[derive(Debug, Default)]
pub struct Report {
    /// Cases by outcome.
    pub counts: BTreeMap<Outcome, u64>,
    /// The first defects found: case number, outcome, what happened.
    pub defects: Vec<(u64, Outcome, String)>,
    /// Slowest case, s.
    pub slowest_s: f64,
}

impl Report {
    /// Defects in all.
    pub fn defect_count(&self) -> u64 {
        self.counts
            .iter()
            .filter(|(o, _)| o.is_defect())
            .map(|(_, n)| n)
            .sum()
    }

    /// One line of counts.
    pub fn summary(&self) -> String {
        let parts: Vec<String> = self
            .counts
            .iter()
            .map(|(o, n)| format!("{o:?} {n}"))
            .collect();
        format!(
            "{} (slowest case {:.3} s)",
            parts.join(", "),
            self.slowest_s
        )
    }
}

/// Runs `campaign` over `seeds`.
pub fn run(campaign: &Campaign, seeds: &[Seed]) -> Report {
    // Panics are expected to be caught and counted; keep their messages off the terminal.
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let base =
        synth::load_designed(&repo().join("specs/hexa_x.toml")).expect("specs/hexa_x.toml loads");
    let next = AtomicU64::new(0);
    let accepted = AtomicU64::new(0);
    let report = Mutex::new(Report::default());
    let epoch = Instant::now();
    let busy: Vec<Arc<(AtomicU64, AtomicU64)>> = (0..campaign.workers)
        .map(|_| Arc::new((AtomicU64::new(u64::MAX), AtomicU64::new(0))))
        .collect();
    let done = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        // The watchdog: a case past the hang limit cannot be stopped, so it ends the process
        // with the case's seed rather than letting the campaign hang.
        scope.spawn(|| {
            while done.load(Ordering::Relaxed) < campaign.workers {
                std::thread::sleep(Duration::from_millis(200));
                let now = epoch.elapsed().as_millis() as u64;
                for b in &busy {
                    let started = b.0.load(Ordering::Relaxed);
                    if started != u64::MAX
                        && now.saturating_sub(started) > campaign.hang_limit.as_millis() as u64
                    {
                        eprintln!(
                            "fuzz: case {} (seed {}) has run for more than {:?}: a hang; replay it with the seed and case number",
                            b.1.load(Ordering::Relaxed),
                            campaign.seed,
                            campaign.hang_limit
                        );
                        std::process::abort();
                    }
                }
            }
        });
        for w in 0..campaign.workers {
            let (next, accepted, report, busy, done, base) =
                (&next, &accepted, &report, busy[w].clone(), &done, &base);
            scope.spawn(move || {
                loop {
                    let case = next.fetch_add(1, Ordering::Relaxed);
                    if case >= campaign.cases {
                        break;
                    }
                    let (which, text) = mutant(seeds, campaign.seed, case);
                    let px4 = seeds[which].px4;
                    let simulate = !px4
                        && accepted.load(Ordering::Relaxed) % campaign.simulate_every.max(1) == 0;
                    busy.1.store(case, Ordering::Relaxed);
                    busy.0
                        .store(epoch.elapsed().as_millis() as u64, Ordering::Relaxed);
                    let started = Instant::now();
                    let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
                        if px4 {
                            px4_case(&text, base)
                        } else {
                            spec_case(&text, simulate)
                        }
                    }));
                    let elapsed = started.elapsed();
                    busy.0.store(u64::MAX, Ordering::Relaxed);
                    let (outcome, detail) = match result {
                        Ok(Ok(o)) if elapsed > campaign.time_limit => (
                            Outcome::OverTime,
                            format!("{o:?} after {:.2} s", elapsed.as_secs_f64()),
                        ),
                        Ok(Ok(o)) => (o, String::new()),
                        Ok(Err((o, detail))) => (o, detail),
                        Err(p) => (
                            Outcome::Panic,
                            p.downcast_ref::<String>()
                                .cloned()
                                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                                .unwrap_or_default(),
                        ),
                    };
                    if outcome == Outcome::Accepted {
                        accepted.fetch_add(1, Ordering::Relaxed);
                    }
                    let mut r = report.lock().unwrap_or_else(|e| e.into_inner());
                    *r.counts.entry(outcome).or_insert(0) += 1;
                    r.slowest_s = r.slowest_s.max(elapsed.as_secs_f64());
                    if outcome.is_defect() && r.defects.len() < 20 {
                        let from = seeds[which].path.display().to_string();
                        r.defects
                            .push((case, outcome, format!("from {from}: {detail}")));
                    }
                }
                done.fetch_add(1, Ordering::Relaxed);
            });
        }
    });
    std::panic::set_hook(previous);
    report.into_inner().unwrap_or_else(|e| e.into_inner())
}
