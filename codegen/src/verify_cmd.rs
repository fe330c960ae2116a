//! `rotorgen verify`: the Monte Carlo campaign of the control laws at any size, in parallel,
//! with progress, a summary and the seeds of any run that left the envelope.
//!
//! Run `k` flies `Scenario::monte_carlo(seed + k)` (model error up to 20 %, wind, gust, sensor
//! errors) with the airframe's synthesised controller, the runtime crate's code that the
//! generated crate holds. A failing run is replayed alone with `--seed S --runs 1`.

use std::io::IsTerminal as _;
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use serde::Serialize;

use crate::cli::{EXIT_INTERNAL, EXIT_USER_ERROR};

/// The most runs one campaign may ask for.
pub const MAX_RUNS: u64 = 10_000_000;

/// One run's outcome.
pub type RunSummary = synth::campaign::CampaignRun;

/// The campaign's summary (`--json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Spec `name`.
    pub airframe: String,
    /// Runs flown.
    pub runs: u64,
    /// First seed.
    pub seed: u64,
    /// Worker threads.
    pub jobs: usize,
    /// Runs that stayed in the envelope.
    pub passed: u64,
    /// Seeds of the runs that left it, ascending.
    pub failing_seeds: Vec<u64>,
    /// Distribution of the largest position error over runs, m.
    pub max_position_error_m: Distribution,
    /// The five runs with the largest position error, worst first.
    pub worst: Vec<RunSummary>,
    /// Wall-clock time, s.
    pub elapsed_s: f64,
    /// With `--estimated`: the estimator's figures over the runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimation: Option<EstimationSummary>,
    /// The truth model's aerodynamics: `--truth-aero`'s choice, or `"spread"` (each run's
    /// drawn around the spec's `[aero]`, or `typical` without one). Absent from a merge,
    /// whose shard files do not record it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth_aero: Option<&'static str>,
    /// Every run, in seed order (kept for shard files; not printed).
    #[serde(skip)]
    pub all_runs: Vec<RunSummary>,
}

/// The `"estimation"` statistics of a campaign flown on estimates.
#[derive(Debug, Clone, Serialize)]
pub struct EstimationSummary {
    /// The position source flown.
    pub position_source: &'static str,
    /// RMS attitude error per run, degrees.
    pub attitude_error_rms_deg: Distribution,
    /// Largest attitude error per run, degrees.
    pub attitude_error_max_deg: Distribution,
    /// RMS position error per run, m.
    pub position_error_rms_m: Distribution,
    /// RMS velocity error per run, m/s.
    pub velocity_error_rms_m_s: Distribution,
    /// Gyro-bias error at the end of each run, rad/s.
    pub gyro_bias_error_rad_s: Distribution,
    /// Samples rejected over all runs.
    pub rejected_samples: u64,
    /// Fraction of all accepted fixes (over every run) at which the horizontal NEES lay within
    /// its 95 % bound; NaN without a position source.
    pub nees_within_95_fraction: f64,
}

fn estimation_summary(source: &'static str, runs: &[RunSummary]) -> EstimationSummary {
    let metrics: Vec<synth::verify::EstimationMetrics> =
        runs.iter().filter_map(|r| r.estimation).collect();
    let of = |f: fn(&synth::verify::EstimationMetrics) -> f64| {
        Distribution::of(metrics.iter().map(f).collect())
    };
    let nees: Vec<f64> = metrics
        .iter()
        .map(|m| m.nees_within_95_fraction)
        .filter(|x| x.is_finite())
        .collect();
    EstimationSummary {
        position_source: source,
        attitude_error_rms_deg: of(|m| m.attitude_error_rms_deg),
        attitude_error_max_deg: of(|m| m.attitude_error_max_deg),
        position_error_rms_m: of(|m| m.position_error_rms_m),
        velocity_error_rms_m_s: of(|m| m.velocity_error_rms_m_s),
        gyro_bias_error_rad_s: of(|m| m.gyro_bias_error_rad_s),
        rejected_samples: metrics.iter().map(|m| m.rejected_samples).sum(),
        nees_within_95_fraction: if nees.is_empty() {
            f64::NAN
        } else {
            nees.iter().sum::<f64>() / nees.len() as f64
        },
    }
}

/// Order statistics of one figure.
pub type Distribution = synth::campaign::Distribution;

/// Progress on stderr: a bar on a terminal, a plain line every tenth otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    done: AtomicUsize,
    total: u64,
}

impl Progress {
    fn new(total: u64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} runs ({eta} left)",
            ) {
                b.set_style(style);
            }
            b
        });
        Self {
            bar,
            done: AtomicUsize::new(0),
            total,
        }
    }

    fn tick(&self) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) as u64 + 1;
        match &self.bar {
            Some(b) => b.inc(1),
            None => {
                let step = (self.total / 10).max(1);
                if done.is_multiple_of(step) || done == self.total {
                    eprintln!("verify: {done}/{} runs", self.total);
                }
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// What `rotorgen verify` flies, as its flags say.
#[derive(Debug, Clone, Copy)]
pub struct Campaign<'a> {
    /// `--runs`.
    pub runs: u64,
    /// `--jobs`.
    pub jobs: Option<usize>,
    /// `--seed`.
    pub seed: u64,
    /// `--estimated` with `--position-source`.
    pub estimated: crate::cli::Estimated,
    /// `--shard K/N`.
    pub shard: Option<&'a str>,
    /// `--truth-aero`.
    pub truth: Option<synth::model::TruthAero>,
}

/// Runs `rotorgen verify`: the whole campaign, or with `shard` its K-th of N parts (with
/// `--json`, a shard file for `--merge`).
pub fn run(spec_path: &Path, campaign: Campaign<'_>, json: bool) -> ExitCode {
    let Campaign {
        runs,
        jobs,
        seed,
        estimated,
        shard,
        truth,
    } = campaign;
    if runs == 0 || runs > MAX_RUNS {
        eprintln!("error: --runs: found {runs}, expected 1 to {MAX_RUNS}");
        return ExitCode::from(EXIT_USER_ERROR);
    }
    if seed.checked_add(runs - 1).is_none() {
        eprintln!("error: --seed: {seed} + {runs} runs overflows the seed range");
        return ExitCode::from(EXIT_USER_ERROR);
    }
    let shard = match shard.map(crate::verify_shard::Shard::parse).transpose() {
        Ok(s) => s,
        Err(m) => {
            eprintln!("error: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    if let Some(s) = shard
        && s.count > runs
    {
        eprintln!(
            "error: --shard: {} parts of {runs} runs would leave parts empty; expected at most {runs} parts",
            s.count
        );
        return ExitCode::from(EXIT_USER_ERROR);
    }
    let jobs = match jobs {
        Some(0) => {
            eprintln!("error: --jobs: found 0, expected at least 1 worker");
            return ExitCode::from(EXIT_USER_ERROR);
        }
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let spec = match crate::accept_arg::load_for_flight(spec_path) {
        Ok(s) => s,
        Err(e) => {
            eprint!("{}", crate::diagnostics::render_spec_error(&e));
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(jobs).build() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: cannot start {jobs} worker threads: {e}");
            return ExitCode::from(EXIT_INTERNAL);
        }
    };
    let airframe = &spec.airframe;
    let design = &spec.design;
    let (first, last) = match shard {
        Some(s) => {
            let (start, end) = s.range(runs);
            (seed + start, seed + end - 1)
        }
        None => (seed, seed + (runs - 1)),
    };
    let progress = Progress::new(last - first + 1);
    let start = Instant::now();
    let tick = || progress.tick();
    let on_sensors = match estimated {
        Some(source) => {
            let sensors = airframe.sensors.resolve(1.0 / design.period(), source);
            match synth::estimation::config_for(&sensors, airframe.body.gravity) {
                Ok(config) => Some((sensors, config)),
                Err(e) => {
                    eprintln!("error: {}: estimator gains: {e}", spec_path.display());
                    return ExitCode::from(EXIT_INTERNAL);
                }
            }
        }
        None => None,
    };
    let results = pool.install(|| {
        synth::campaign::run_on(
            airframe,
            design,
            on_sensors.as_ref().map(|(s, c)| (s, c)),
            truth,
            first..=last,
            &tick,
        )
    });
    progress.finish();
    let Some(results) = results else {
        eprintln!(
            "error: {}: no controller for {} rotors",
            spec_path.display(),
            airframe.rotor_count()
        );
        return ExitCode::from(EXIT_INTERNAL);
    };
    let source = on_sensors
        .as_ref()
        .map(|(s, _)| s.position.map_or("none", |p| p.kind.as_str()));
    let summary = Summary {
        truth_aero: Some(truth.map_or("spread", |t| t.name())),
        ..summarise(
            &airframe.name,
            first,
            jobs,
            results,
            start.elapsed().as_secs_f64(),
            source,
        )
    };
    let text = match (json, shard) {
        (true, Some(part)) => {
            let file = crate::verify_shard::ShardFile {
                airframe: summary.airframe.clone(),
                shard: crate::verify_shard::ShardInfo {
                    shard: part,
                    campaign_runs: runs,
                    campaign_seed: seed,
                    spec_sha256: crate::generate::sha256_hex(&spec.text),
                    position_source: source.map(str::to_string),
                },
                jobs,
                elapsed_s: summary.elapsed_s,
                results: summary.all_runs.iter().map(Into::into).collect(),
            };
            serde_json::to_string(&file)
                .unwrap_or_else(|e| format!("{{\"error\": \"serialisation failed: {e}\"}}"))
        }
        (true, None) => serde_json::to_string_pretty(&summary)
            .unwrap_or_else(|e| format!("{{\"error\": \"serialisation failed: {e}\"}}")),
        (false, _) => text(&summary, &spec_path.display().to_string()),
    };
    // The replay hint repeats the flags that change what a run flies.
    let mut replay = spec_path.display().to_string();
    if let Some(source) = estimated {
        replay.push_str(" --estimated");
        if let Some(kind) = source {
            replay.push_str(&format!(" --position-source {}", kind.as_str()));
        }
    }
    if let Some(t) = truth {
        replay.push_str(&format!(" --truth-aero {}", t.name()));
    }
    finish(&summary, &text, &replay)
}

/// Runs `rotorgen verify --merge FILES`: the summary of the whole campaign the shards form.
pub fn merge(files: &[std::path::PathBuf], json: bool) -> ExitCode {
    let merged = match crate::verify_shard::merge(files) {
        Ok(m) => m,
        Err(m) => {
            eprintln!("error: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    let source: Option<&'static str> = match merged.position_source.as_deref() {
        None => None,
        Some("gnss") => Some("gnss"),
        Some("mocap") => Some("mocap"),
        Some(_) => Some("none"),
    };
    let summary = summarise(
        &merged.airframe,
        merged.seed,
        merged.jobs,
        merged.results,
        merged.elapsed_s,
        source,
    );
    let name = format!("{} (merged from {} shards)", merged.airframe, files.len());
    let text = if json {
        serde_json::to_string_pretty(&summary)
            .unwrap_or_else(|e| format!("{{\"error\": \"serialisation failed: {e}\"}}"))
    } else {
        text(&summary, &name)
    };
    finish(&summary, &text, "SPEC")
}

/// The campaign's summary from its runs, in seed order (one function for a whole run and for
/// merged shards, so both give the same statistics).
fn summarise(
    airframe: &str,
    seed: u64,
    jobs: usize,
    results: Vec<RunSummary>,
    elapsed_s: f64,
    position_source: Option<&'static str>,
) -> Summary {
    let failing_seeds: Vec<u64> = results
        .iter()
        .filter(|r| !r.envelope_ok)
        .map(|r| r.seed)
        .collect();
    let mut worst = results.clone();
    worst.sort_by(|a, b| b.max_position_error_m.total_cmp(&a.max_position_error_m));
    worst.truncate(5);
    let runs = results.len() as u64;
    Summary {
        airframe: airframe.to_string(),
        runs,
        seed,
        jobs,
        passed: runs - failing_seeds.len() as u64,
        failing_seeds,
        max_position_error_m: Distribution::of(
            results.iter().map(|r| r.max_position_error_m).collect(),
        ),
        worst,
        elapsed_s,
        estimation: position_source.map(|s| estimation_summary(s, &results)),
        truth_aero: None,
        all_runs: results,
    }
}

/// Prints `text`, names every failing seed, and gives the exit status.
fn finish(summary: &Summary, text: &str, spec: &str) -> ExitCode {
    let printed = crate::cli::print_stdout(text);
    if !summary.failing_seeds.is_empty() {
        for s in &summary.failing_seeds {
            eprintln!(
                "left the envelope: seed {s} (replay: rotorgen verify {spec} --seed {s} --runs 1)"
            );
        }
        return ExitCode::from(crate::cli::EXIT_CHECK_FAILED);
    }
    if printed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_INTERNAL)
    }
}

fn text(s: &Summary, path: &str) -> String {
    let d = &s.max_position_error_m;
    let mut out = format!(
        "{}: {} Monte Carlo runs (seeds {} to {}, {} workers, {:.1} s)\n\
         stayed in the envelope: {} of {}\n\
         max position error, m: min {:.4}, median {:.4}, 95 % {:.4}, max {:.4}\n\
         worst runs:\n",
        path,
        s.runs,
        s.seed,
        s.seed + (s.runs - 1),
        s.jobs,
        s.elapsed_s,
        s.passed,
        s.runs,
        d.min,
        d.median,
        d.p95,
        d.max
    );
    if let Some(e) = &s.estimation {
        out.push_str(&format!(
            "on estimates ({}): attitude error rms, deg: median {:.3}, 95 % {:.3}; position rms, m: \
             median {:.4}, 95 % {:.4}; gyro bias error 95 % {:.5} rad/s; NEES within 95 %: {:.1} %; \
             {} samples rejected\n",
            e.position_source,
            e.attitude_error_rms_deg.median,
            e.attitude_error_rms_deg.p95,
            e.position_error_rms_m.median,
            e.position_error_rms_m.p95,
            e.gyro_bias_error_rad_s.p95,
            100.0 * e.nees_within_95_fraction,
            e.rejected_samples
        ));
    }
    for w in &s.worst {
        out.push_str(&format!(
            "  seed {}: {:.4} m, tilt {:.1} deg{}\n",
            w.seed,
            w.max_position_error_m,
            w.max_tilt_deg,
            if w.envelope_ok {
                ""
            } else {
                ", LEFT THE ENVELOPE"
            }
        ));
    }
    out
}
