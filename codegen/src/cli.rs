//! The `rotorgen` command line. Exit status: 0 success, 1 internal failure (a bug or a solver
//! breakdown), 2 a problem the user can fix (bad spec, bad arguments).

use std::ffi::OsString;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use synth::spec::SpecError;

use crate::check_report;
use crate::diagnostics::{self, DiagnosticJson};

/// Exit status for problems the user can fix.
pub const EXIT_USER_ERROR: u8 = 2;
/// Exit status for internal failures.
pub const EXIT_INTERNAL: u8 = 1;
/// Exit status for a check that ran to the end and found a problem: a stale generated file
/// (`generate --check`) or a verification run that left its envelope (`verify`).
pub const EXIT_CHECK_FAILED: u8 = 3;

/// Smallest `linearize --dt`, s: below it the discrete model is the identity to f64 precision.
pub const MIN_LINEARIZE_DT: f64 = 1e-5;

/// What every verb's help ends with.
const EXIT_CODES: &str = "Exit status: 0 success; 1 an internal failure (a bug or a numerical \
breakdown, please report it); 2 a problem you can fix (a bad spec, argument or file: the \
message names the file, position and field); 3 a check that ran and failed (`generate --check` \
found a stale file, `verify` a run that left the envelope).";

/// rotorgen turns a multirotor airframe spec into an analysis of what the airframe can do and
/// a verified, firmware-ready `no_std` controller crate.
#[derive(Debug, Parser)]
#[command(
    name = "rotorgen",
    version,
    about = "rotorgen: from a multirotor airframe spec (TOML) to an analysis of what the airframe can do and a verified, firmware-ready no_std controller crate",
    long_about = None,
    after_help = EXIT_CODES,
    subcommand_help_heading = "Commands"
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// rotorgen's verbs.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate a spec and report what the airframe can do: effectiveness matrix, hover,
    /// thrust margin, torque authority and single-rotor failures.
    #[command(after_help = EXIT_CODES)]
    Check {
        /// The airframe spec (TOML).
        spec: PathBuf,
        /// Print the analysis as JSON on stdout instead of the readable report.
        #[arg(long)]
        json: bool,
        /// Relax a named acceptance criterion (e.g. `step_settling_s=4`; without a value, to
        /// what the closest design reaches plus a quarter). Repeatable.
        #[arg(long, value_name = "CRITERION[=VALUE]")]
        accept: Vec<String>,
    },
    /// Linearise the flight dynamics about hover (or trimmed flight at `--velocity`) and print
    /// the continuous and zero-order-hold discrete error-state models.
    #[command(after_help = EXIT_CODES)]
    Linearize {
        /// The airframe spec (TOML).
        spec: PathBuf,
        /// Discretisation period, s.
        #[arg(long, default_value_t = 0.001)]
        dt: f64,
        /// Treat rotor speeds as inputs (no motor lag states).
        #[arg(long)]
        reduced: bool,
        /// Trim at this world NED velocity `vn,ve,vd` (m/s) instead of hover.
        #[arg(long, allow_hyphen_values = true)]
        velocity: Option<String>,
        /// Heading for `--velocity`, degrees.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        yaw_deg: f64,
        /// Print `{"dt", "states", "inputs", "A_continuous", "B_continuous", "A", "B", "Q", "R",
        /// "K"}` (K the discrete LQR gain, `u = -K x`, for Q and R from Bryson's rule).
        #[arg(long)]
        json: bool,
    },
    /// Allocate one wrench with the embedded solver (the code the vehicle runs) and show the
    /// clarabel optimum of the same problem beside it.
    #[command(after_help = EXIT_CODES)]
    Allocate {
        /// The airframe spec (TOML).
        spec: PathBuf,
        /// Desired wrench `fx,fy,fz,mx,my,mz` in N and N m, body FRD (hover: fz = -weight).
        #[arg(long, allow_hyphen_values = true)]
        wrench: String,
        /// Failed rotors, 1-based, comma separated (e.g. `2,5`).
        #[arg(long)]
        failed: Option<String>,
        /// Print JSON, including the problem solved (B, weights, bounds), on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Fly one standard scenario with the synthesised controller (the runtime crate's code) on
    /// the nonlinear model and print its metrics.
    #[command(after_help = EXIT_CODES)]
    Simulate {
        /// The airframe spec (TOML).
        spec: PathBuf,
        /// Scenario: hover, step, helix, rectangle, octagonal_helix, turbulence, circle or
        /// rotor_failure_N (rotor N stopped).
        #[arg(long)]
        scenario: String,
        /// The truth model's aerodynamics (default `spec`: what `[aero]` says; `typical`: a
        /// small quadrotor's scaled to this airframe). The controller is designed from the
        /// spec as written.
        #[arg(long, value_enum)]
        truth_aero: Option<TruthAeroArg>,
        /// Print the metrics as JSON on stdout.
        #[arg(long)]
        json: bool,
        /// Write the time series (one row per controller tick) to this CSV file.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Draw position against reference (rotor limits shaded) to this SVG file.
        #[arg(long, value_name = "FILE.svg")]
        plot: Option<PathBuf>,
        /// Fly on the generated estimator fed by the sensor models of `[sensors]`, not on
        /// the true state (the JSON gains "estimation"; tracking stays of the true position).
        #[arg(long)]
        estimated: bool,
        /// With --estimated: the position source (default: `[sensors] position_source`).
        #[arg(long, value_enum, requires = "estimated")]
        position_source: Option<PositionSourceArg>,
    },
    /// Generate the airframe's `no_std` controller crate (default `generated/<name>/`), or
    /// every spec's with `--all DIR`; `--check` regenerates in memory and fails, naming each
    /// stale file, when anything on disk differs.
    #[command(after_help = EXIT_CODES)]
    Generate {
        /// The airframe spec (TOML).
        #[arg(required_unless_present = "all")]
        spec: Option<PathBuf>,
        /// Generate a crate for every `.toml` spec in this directory.
        #[arg(long, value_name = "DIR", conflicts_with = "spec")]
        all: Option<PathBuf>,
        /// The crate's directory (one spec only). Under a checkout's `generated/` it is a
        /// workspace member; anywhere else it is its own workspace and builds there, outside a
        /// checkout with absolute paths to the runtime (it still builds when moved).
        #[arg(long, value_name = "DIR", conflicts_with = "all")]
        out: Option<PathBuf>,
        /// Write nothing; exit 3 when a generated file differs from what the spec gives.
        #[arg(long)]
        check: bool,
        /// Relax a named acceptance criterion the design cannot meet (e.g.
        /// `step_settling_s=4`; without a value, to what the closest design reaches plus a
        /// quarter); the crate's README states it and its tests assert it. Repeatable.
        #[arg(long, value_name = "CRITERION[=VALUE]")]
        accept: Vec<String>,
    },
    /// Fly the Monte Carlo campaign (model error up to 20 %, wind, gust, sensor errors) with
    /// the airframe's controller; exit 1 naming the seeds of any run that leaves the envelope.
    #[command(after_help = EXIT_CODES)]
    Verify {
        /// The airframe spec (TOML); not with --merge.
        #[arg(required_unless_present = "merge")]
        spec: Option<PathBuf>,
        /// Number of runs.
        #[arg(long, default_value_t = 1000)]
        runs: u64,
        /// Worker threads (default: one per core).
        #[arg(long)]
        jobs: Option<usize>,
        /// First seed; run k uses seed + k (replay one run with --seed S --runs 1).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print the summary as JSON on stdout.
        #[arg(long)]
        json: bool,
        /// Fly every run on the generated estimator fed by the sensor models of `[sensors]`
        /// (the JSON gains "estimation" statistics over the runs).
        #[arg(long)]
        estimated: bool,
        /// With --estimated: the position source (default: `[sensors] position_source`).
        #[arg(long, value_enum, requires = "estimated")]
        position_source: Option<PositionSourceArg>,
        /// Fly only the K-th of N disjoint, contiguous parts of the campaign's seeds (`K/N`);
        /// with --json, print a shard file for --merge.
        #[arg(long, value_name = "K/N", conflicts_with = "merge")]
        shard: Option<String>,
        /// The truth model's aerodynamics (default: what `[aero]` says, spread by the
        /// campaign, around `typical` when the spec has none; `none` flies without).
        #[arg(long, value_enum)]
        truth_aero: Option<TruthAeroArg>,
        /// Combine the shard files of one campaign into the summary one run gives.
        #[arg(long, value_name = "FILE", num_args = 1.., conflicts_with_all = ["spec", "estimated"])]
        merge: Vec<PathBuf>,
    },
    /// Write the verification report: a self-contained HTML page with the airframe, its
    /// torque authority per failure, the loops' margins and Bode plots, every standard
    /// scenario flown, and a Monte Carlo summary (default directory `reports/<name>/`).
    #[command(after_help = EXIT_CODES)]
    Report {
        /// The airframe spec (TOML).
        spec: PathBuf,
        /// The report's directory (replaced whole; never a directory that is not a report).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Monte Carlo runs in the summary (0 for none).
        #[arg(long, default_value_t = 200)]
        runs: u64,
        /// The truth model's aerodynamics in every simulation and the Monte Carlo (default
        /// `spec`).
        #[arg(long, value_enum)]
        truth_aero: Option<TruthAeroArg>,
    },
    /// Write a rotorgen spec from another tool's airframe description.
    #[command(after_help = EXIT_CODES)]
    Import {
        /// The source format.
        #[command(subcommand)]
        from: ImportFrom,
    },
    /// Write a spec's airframe in another tool's format.
    #[command(after_help = EXIT_CODES)]
    Export {
        /// The target format.
        #[command(subcommand)]
        to: ExportTo,
    },
}

/// Formats `rotorgen import` reads.
#[derive(Debug, Subcommand)]
pub enum ImportFrom {
    /// PX4 control-allocation parameters (CA_ROTOR_COUNT, CA_ROTORn_PX/PY/PZ/AX/AY/AZ/CT/KM)
    /// from a ground-station parameter file or an airframe start-up script.
    Px4 {
        /// The parameter file or start-up script.
        params: PathBuf,
        /// The rotorgen spec whose body (mass, inertia, drag), rotor limits, `[allocation]` and
        /// `[control]` the imported airframe takes (PX4 does not hold them). Required.
        #[arg(long, value_name = "SPEC")]
        base: PathBuf,
        /// The imported spec's `name` (default: from the parameter file's name, e.g.
        /// `10019_omnicopter.params` gives `px4_10019_omnicopter`; never the base's).
        #[arg(long)]
        name: Option<String>,
        /// Rotor top speed, rad/s, turning PX4's CT into ct (default: the base's).
        #[arg(long, value_name = "W")]
        omega_max: Option<f64>,
        /// Write the spec here (atomically) instead of stdout.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Print every PX4 default the import used, one note each (else one summary line).
        #[arg(long)]
        verbose: bool,
    },
}

/// Formats `rotorgen export` writes.
#[derive(Debug, Subcommand)]
pub enum ExportTo {
    /// PX4 control-allocation parameters.
    Px4 {
        /// The airframe spec (TOML).
        spec: PathBuf,
        /// `params` (QGroundControl parameter file) or `script` (start-up script lines).
        #[arg(long, value_enum, default_value = "params")]
        format: crate::px4_cmd::ExportFormat,
        /// Write here (atomically) instead of stdout.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
}

/// Parses `args` (including the program name) and runs the command.
pub fn run<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(err) => {
            // clap prints help/version to stdout with status 0 and usage errors to stderr with 2.
            let _ = err.print();
            return ExitCode::from(err.exit_code().clamp(0, 255) as u8);
        }
    };
    match cli.command {
        Command::Check { spec, json, accept } => check(&spec, json, &accept),
        Command::Linearize {
            spec,
            dt,
            reduced,
            velocity,
            yaw_deg,
            json,
        } => linearize(&spec, dt, reduced, velocity.as_deref(), yaw_deg, json),
        Command::Allocate {
            spec,
            wrench,
            failed,
            json,
        } => allocate(&spec, &wrench, failed.as_deref(), json),
        Command::Simulate {
            spec,
            scenario,
            json,
            csv,
            plot,
            estimated,
            position_source,
            truth_aero,
        } => simulate(
            &spec,
            &scenario,
            truth_aero.map(TruthAeroArg::truth),
            json,
            csv.as_deref(),
            plot.as_deref(),
            estimated.then(|| position_source.map(PositionSourceArg::kind)),
        ),
        Command::Generate {
            spec,
            all,
            out,
            check,
            accept,
        } => crate::generate_cmd::run(
            spec.as_deref(),
            all.as_deref(),
            out.as_deref(),
            check,
            &accept,
        ),
        Command::Report {
            spec,
            out,
            runs,
            truth_aero,
        } => crate::report::run(
            &spec,
            out.as_deref(),
            runs,
            truth_aero.map(TruthAeroArg::truth),
        ),
        Command::Verify {
            spec,
            runs,
            jobs,
            seed,
            json,
            estimated,
            position_source,
            shard,
            truth_aero,
            merge,
        } => match spec {
            _ if !merge.is_empty() => crate::verify_cmd::merge(&merge, json),
            Some(spec) => crate::verify_cmd::run(
                &spec,
                crate::verify_cmd::Campaign {
                    runs,
                    jobs,
                    seed,
                    estimated: estimated.then(|| position_source.map(PositionSourceArg::kind)),
                    shard: shard.as_deref(),
                    truth: truth_aero.map(TruthAeroArg::truth),
                },
                json,
            ),
            None => {
                eprintln!("error: expected a SPEC or --merge FILE...");
                ExitCode::from(EXIT_USER_ERROR)
            }
        },
        Command::Import {
            from:
                ImportFrom::Px4 {
                    params,
                    base,
                    name,
                    omega_max,
                    out,
                    verbose,
                },
        } => crate::px4_cmd::import(
            &params,
            Some(base.as_path()),
            name.as_deref(),
            omega_max,
            out.as_deref(),
            verbose,
        ),
        Command::Export {
            to: ExportTo::Px4 { spec, format, out },
        } => crate::px4_cmd::export(&spec, format, out.as_deref()),
    }
}

/// `--position-source`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PositionSourceArg {
    /// Satellite navigation.
    Gnss,
    /// Motion capture.
    Mocap,
    /// None: dead reckoning.
    None,
}

impl PositionSourceArg {
    fn kind(self) -> synth::spec::sensors::PositionSourceKind {
        use synth::spec::sensors::PositionSourceKind as K;
        match self {
            Self::Gnss => K::Gnss,
            Self::Mocap => K::Mocap,
            Self::None => K::None,
        }
    }
}

/// `--truth-aero`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TruthAeroArg {
    /// No aerodynamics beyond `body.drag`.
    None,
    /// What the spec's `[aero]` says.
    Spec,
    /// A small research quadrotor's coefficients scaled to the airframe.
    Typical,
}

impl TruthAeroArg {
    /// The simulator's choice.
    pub fn truth(self) -> synth::model::TruthAero {
        use synth::model::TruthAero as T;
        match self {
            Self::None => T::None,
            Self::Spec => T::Spec,
            Self::Typical => T::Typical,
        }
    }
}

/// `Some(source)` flies on estimates (`Some(None)`: the spec's position source).
pub type Estimated = Option<Option<synth::spec::sensors::PositionSourceKind>>;

fn simulate(
    path: &std::path::Path,
    scenario: &str,
    truth: Option<synth::model::TruthAero>,
    json: bool,
    csv: Option<&std::path::Path>,
    plot: Option<&std::path::Path>,
    estimated: Estimated,
) -> ExitCode {
    use crate::simulate_report::{SimulateError, run};
    // Loaded first and designed only once the scenario and the output paths are known to be
    // usable: a typo there is refused before the acceptance search's seconds.
    let loaded = match synth::load(path) {
        Ok(spec) => spec,
        Err(err) => return spec_error(&err, json),
    };
    let chosen = match crate::simulate_report::scenario(scenario, loaded.airframe.rotor_count()) {
        Ok(s) => s.with_truth_aero(truth),
        Err(SimulateError::Usage(m) | SimulateError::Internal(m)) => {
            eprintln!("error: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    if let Some(p) = plot
        && p.extension().is_none_or(|e| e != "svg")
    {
        eprintln!(
            "error: --plot: found {}, expected a file path ending in .svg",
            p.display()
        );
        return ExitCode::from(EXIT_USER_ERROR);
    }
    for (flag, file) in [("--csv", csv), ("--plot", plot)] {
        if let Some(file) = file
            && let Err(m) = crate::destination::file(file)
        {
            eprintln!("error: {flag}: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
    }
    let spec = match crate::accept_arg::design_for_flight(loaded) {
        Ok(spec) => spec,
        Err(err) => return spec_error(&err, json),
    };
    let (doc, result) = match run(&spec, &chosen, estimated) {
        Ok(r) => r,
        Err(SimulateError::Usage(m)) => {
            eprintln!("error: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
        Err(SimulateError::Internal(m)) => {
            eprintln!("error: {}: {m}", path.display());
            return ExitCode::from(EXIT_INTERNAL);
        }
    };
    if let Some(csv) = csv
        && let Err(e) =
            crate::generate::fsio::write_atomically(csv, &crate::simulate_report::csv(&result))
    {
        eprintln!("error: --csv: cannot write {}: {e}", csv.display());
        return ExitCode::from(EXIT_USER_ERROR);
    }
    if let Some(p) = plot {
        let a = &spec.airframe;
        let lo: Vec<f64> = a.rotors.iter().map(|r| r.omega_min).collect();
        let hi: Vec<f64> = a.rotors.iter().map(|r| r.omega_max).collect();
        let chart = crate::report::figures::position_chart(scenario, &result, &lo, &hi);
        let svg = match crate::report::plot::line_chart(&chart, 800, 450) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: --plot: {e}");
                return ExitCode::from(EXIT_INTERNAL);
            }
        };
        if let Err(e) = crate::generate::fsio::write_atomically(p, &svg) {
            eprintln!("error: --plot: cannot write {}: {e}", p.display());
            return ExitCode::from(EXIT_USER_ERROR);
        }
    }
    let text = if json {
        serde_json::to_string_pretty(&doc)
            .unwrap_or_else(|e| format!("{{\"error\": \"serialisation failed: {e}\"}}"))
    } else {
        crate::simulate_report::text(&doc, path)
    };
    if print_stdout(&text) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_INTERNAL)
    }
}

pub(crate) fn print_stdout(text: &str) -> bool {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| {
            if text.ends_with('\n') {
                Ok(())
            } else {
                out.write_all(b"\n")
            }
        })
        .and_then(|()| out.flush())
        .is_ok()
}

fn spec_error(err: &SpecError, json: bool) -> ExitCode {
    eprint!("{}", diagnostics::render_spec_error(err));
    if json {
        let errors: Vec<DiagnosticJson> = match err {
            SpecError::Invalid {
                path,
                text,
                diagnostics,
            } => diagnostics
                .iter()
                .map(|d| diagnostics::to_json(path, text, d))
                .collect(),
            other => vec![DiagnosticJson {
                severity: "error",
                file: other.path().display().to_string(),
                line: match other {
                    SpecError::NotUtf8 { line, .. } => *line,
                    _ => 1,
                },
                column: match other {
                    SpecError::NotUtf8 { column, .. } => *column,
                    _ => 1,
                },
                field: String::new(),
                message: other.to_string(),
            }],
        };
        let doc = serde_json::json!({ "errors": errors });
        print_stdout(&doc.to_string());
    }
    ExitCode::from(EXIT_USER_ERROR)
}

fn check(path: &std::path::Path, json: bool, accept: &[String]) -> ExitCode {
    let relaxations = match crate::accept_arg::parse(accept) {
        Ok(r) => r,
        Err(m) => {
            eprintln!("error: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    let spec = match crate::accept_arg::load(path, &relaxations) {
        Ok(spec) => spec,
        Err(crate::accept_arg::AcceptError::Spec(err)) => return spec_error(&err, json),
        Err(crate::accept_arg::AcceptError::Usage(m)) => {
            eprintln!("error: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    if !spec.warnings.is_empty() {
        eprint!(
            "{}",
            diagnostics::render(&spec.path, &spec.text, &spec.warnings)
        );
    }
    let analysis = match synth::analyse(&spec.airframe) {
        Ok(a) => a,
        Err(err) => {
            eprintln!("error: {}: analysis failed: {err}", path.display());
            return ExitCode::from(EXIT_INTERNAL);
        }
    };
    // The prediction under the Monte Carlo campaign's model spreads, for the design chosen.
    let mut spec = spec;
    if let Some(mut a) = spec.acceptance.take() {
        a.under_spreads =
            synth::acceptance::under_spreads(&spec.airframe, &spec.design, &a.thresholds);
        spec.acceptance = Some(a);
    }
    let control = &spec.design;
    let acceptance = spec.acceptance.as_ref();
    let refusal = synth::pipeline::refusal(&spec);
    let report = if json {
        check_report::json(&spec, &analysis, control, acceptance, refusal.as_slice())
    } else {
        check_report::text(&spec, &analysis, control, acceptance)
    };
    if !print_stdout(&report) {
        return ExitCode::from(EXIT_INTERNAL);
    }
    // A design that cannot meet its acceptance is the airframe's problem, said with its cause:
    // exit 2, as `generate` would refuse it.
    match refusal {
        Some(d) => {
            eprint!(
                "{}",
                diagnostics::render(&spec.path, &spec.text, std::slice::from_ref(&d))
            );
            ExitCode::from(EXIT_USER_ERROR)
        }
        None => ExitCode::SUCCESS,
    }
}

fn allocate(path: &std::path::Path, wrench: &str, failed: Option<&str>, json: bool) -> ExitCode {
    use crate::allocate_report::{AllocateError, parse_failed, parse_wrench, run};
    let wrench = match parse_wrench(wrench) {
        Ok(w) => w,
        Err(AllocateError::Usage(m) | AllocateError::Internal(m)) => {
            eprintln!("error: {m}");
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    // The allocation problem is the airframe's alone: no controller is designed, so an
    // airframe whose default tuning misses the margins (the acceptance search may still find
    // one that keeps them) is allocated as `check` and `generate` see it.
    let spec = match synth::load(path) {
        Ok(spec) => spec,
        Err(err) => return spec_error(&err, json),
    };
    let result = parse_failed(failed, spec.airframe.rotor_count())
        .and_then(|mask| run(&spec, wrench, mask, json));
    match result {
        Ok(text) => {
            if print_stdout(&text) {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(EXIT_INTERNAL)
            }
        }
        Err(AllocateError::Usage(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(EXIT_USER_ERROR)
        }
        Err(AllocateError::Internal(m)) => {
            eprintln!("error: {}: {m}", path.display());
            ExitCode::from(EXIT_INTERNAL)
        }
    }
}

fn linearize(
    path: &std::path::Path,
    dt: f64,
    reduced: bool,
    velocity: Option<&str>,
    yaw_deg: f64,
    json: bool,
) -> ExitCode {
    use synth::linearize::{RotorDynamics, constant_velocity, hover, linearize};
    if !(dt.is_finite() && (MIN_LINEARIZE_DT..=1.0).contains(&dt)) {
        eprintln!(
            "error: --dt: found {dt}, expected a period in s from {MIN_LINEARIZE_DT} (a 100 kHz loop) to 1"
        );
        return ExitCode::from(EXIT_USER_ERROR);
    }
    if !yaw_deg.is_finite() {
        eprintln!("error: --yaw-deg: found {yaw_deg}, expected a finite angle in degrees");
        return ExitCode::from(EXIT_USER_ERROR);
    }
    let velocity = match velocity {
        None => None,
        Some(text) => {
            let parts: Vec<Option<f64>> = text
                .split(',')
                .map(|p| p.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
                .collect();
            match parts.as_slice() {
                [Some(n), Some(e), Some(d)] => Some(nalgebra::Vector3::new(*n, *e, *d)),
                _ => {
                    eprintln!(
                        "error: --velocity: found {text:?}, expected three finite numbers vn,ve,vd in m/s (NED)"
                    );
                    return ExitCode::from(EXIT_USER_ERROR);
                }
            }
        }
    };
    // The model is the airframe's alone (no controller is designed, as for `allocate`).
    let spec = match synth::load(path) {
        Ok(spec) => spec,
        Err(err) => return spec_error(&err, json),
    };
    let model = synth::model::Model::from_airframe(&spec.airframe);
    let op = match velocity {
        None => hover(&model),
        Some(v) => constant_velocity(&model, v, yaw_deg.to_radians()),
    };
    let op = match op {
        Ok(op) => op,
        Err(err) => {
            eprintln!("error: {}: {err}", path.display());
            return ExitCode::from(EXIT_USER_ERROR);
        }
    };
    let rotors = if reduced {
        RotorDynamics::Reduced
    } else {
        RotorDynamics::Lagged
    };
    let lin = linearize(&model, &op, rotors, dt);
    let finite = |m: &nalgebra::DMatrix<f64>| m.iter().all(|x| x.is_finite());
    if ![&lin.a_continuous, &lin.b_continuous, &lin.a, &lin.b]
        .into_iter()
        .all(finite)
    {
        eprintln!(
            "error: {}: the linear model at dt = {dt} s is not finite (the matrix exponential of A dt cannot be computed); expected a smaller --dt",
            path.display()
        );
        return ExitCode::from(EXIT_USER_ERROR);
    }
    let text = if json {
        // Q, R and the LQR gain of this very model (u = -K x on its states and inputs).
        let (q, r, lqr) = synth::control::lqr::for_linearization(&lin, &spec.airframe);
        let mut doc = match serde_json::to_value(&lin) {
            Ok(doc) => doc,
            Err(e) => {
                eprintln!("error: {}: serialisation failed: {e}", path.display());
                return ExitCode::from(EXIT_INTERNAL);
            }
        };
        let rows = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
            m.row_iter().map(|r| r.iter().copied().collect()).collect()
        };
        if let Some(obj) = doc.as_object_mut() {
            obj.insert("Q".into(), serde_json::json!(rows(&q)));
            obj.insert("R".into(), serde_json::json!(rows(&r)));
            match &lqr {
                Ok(l) => {
                    obj.insert("K".into(), serde_json::json!(rows(&l.k)));
                    obj.insert("lqr_residual".into(), serde_json::json!(l.residual));
                    obj.insert(
                        "lqr_poles".into(),
                        serde_json::json!(l.poles.iter().map(|p| [p.re, p.im]).collect::<Vec<_>>()),
                    );
                }
                Err(e) => {
                    // No gain to print: the model is the user's spec at the user's dt.
                    eprintln!(
                        "error: {}: no LQR gain for this model at dt = {dt} s: {e}; expected a spec and --dt whose discrete model is stabilisable",
                        path.display()
                    );
                    return ExitCode::from(EXIT_USER_ERROR);
                }
            }
        }
        serde_json::to_string_pretty(&doc).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    } else {
        let largest = synth::control::chain::eigenvalues(&lin.a)
            .and_then(|e| e.first().map(|z| z.norm()))
            .unwrap_or(f64::NAN);
        format!(
            "rotorgen linearize: {} ({})\n  {} states: {}\n  {} inputs: {}\n  dt = {} s; largest discrete eigenvalue magnitude {:.6} (open loop)\n  use --json for the matrices\n",
            spec.airframe.name,
            path.display(),
            lin.states.len(),
            lin.states.join(", "),
            lin.inputs.len(),
            lin.inputs.join(", "),
            lin.dt,
            largest
        )
    };
    if print_stdout(&text) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_INTERNAL)
    }
}
