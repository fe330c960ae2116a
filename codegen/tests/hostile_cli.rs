//! Issue 14's defects, each as a fixture (`tests/hostile/`) or an argument list, through the real
//! binary under a time limit: user errors exit 2 with a located message, valid input exits 0,
//! nothing panics, hangs or exits 1.

use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    elapsed: Duration,
}

/// Runs rotorgen with a deadline; a run past it is killed and fails the test (a hang).
fn rotorgen_within(args: &[&str], dir: &Path, limit: Duration) -> Run {
    let started = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run rotorgen");
    let mut out = child.stdout.take().expect("stdout");
    let mut err = child.stderr.take().expect("stderr");
    let reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = out.read_to_end(&mut s);
        s
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err.read_to_end(&mut s);
        s
    });
    let code = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status.code();
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("rotorgen {args:?} ran past {limit:?}: a hang");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let stdout = String::from_utf8_lossy(&reader.join().expect("stdout")).into_owned();
    let stderr = String::from_utf8_lossy(&err_reader.join().expect("stderr")).into_owned();
    assert!(
        !stderr.contains("panicked") && code != Some(101),
        "rotorgen {args:?} panicked:\n{stderr}"
    );
    Run {
        code,
        stdout,
        stderr,
        elapsed: started.elapsed(),
    }
}

fn rotorgen(args: &[&str]) -> Run {
    rotorgen_within(args, &root(), Duration::from_secs(60))
}

fn fixtures(ext: &str) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(root().join("tests/hostile"))
        .expect("tests/hostile")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    out.sort();
    out
}

fn header<'a>(text: &'a str, key: &str) -> Vec<&'a str> {
    text.lines()
        .take_while(|l| l.starts_with('#'))
        .filter_map(|l| l.strip_prefix(key))
        .collect()
}

/// Each spec fixture: `# expect-exit: N` and, for 2, `# expect: FIELD @ LINE:COL` lines, for
/// `check` (text and JSON); accepted fixtures must also generate and simulate.
#[test]
fn every_hostile_spec_gets_its_expected_exit_status_and_location() {
    let specs = fixtures("toml");
    assert!(specs.len() >= 15, "only {} fixtures", specs.len());
    for f in specs {
        let text = std::fs::read_to_string(&f).expect("fixture");
        let name = f.display().to_string();
        let exit: i32 = header(&text, "# expect-exit: ")
            .first()
            .and_then(|e| e.trim().parse().ok())
            .unwrap_or_else(|| panic!("{name}: no # expect-exit"));
        let expectations = header(&text, "# expect: ");
        let plain = rotorgen(&["check", &name]);
        assert_eq!(
            plain.code,
            Some(exit),
            "{name}: exit status\n{}",
            plain.stderr
        );
        let json = rotorgen(&["check", &name, "--json"]);
        assert_eq!(json.code, Some(exit), "{name}: --json exit status");
        let doc: serde_json::Value =
            serde_json::from_str(&json.stdout).unwrap_or_else(|e| panic!("{name}: JSON: {e}"));
        for e in &expectations {
            let (field, at) = e.split_once(" @ ").expect("FIELD @ LINE:COL");
            let headline = format!("{name}:{at}: `{field}`");
            assert!(
                plain.stderr.contains(&headline),
                "{name}: expected `{headline}` in:\n{}",
                plain.stderr
            );
            let (line, column) = at.split_once(':').expect("LINE:COL");
            let found = doc["errors"].as_array().is_some_and(|errors| {
                errors.iter().any(|d| {
                    d["field"] == field
                        && d["line"].as_u64() == line.parse().ok()
                        && d["column"].as_u64() == column.parse().ok()
                })
            });
            assert!(found, "{name}: {field} @ {at} not in the JSON errors");
        }
        if exit == 0 {
            let tmp = tempfile::tempdir().expect("tmp");
            let out = tmp.path().join("crate");
            let g = rotorgen(&["generate", &name, "--out", out.to_str().expect("path")]);
            assert_eq!(g.code, Some(0), "{name}: generate\n{}", g.stderr);
            let s = rotorgen(&["simulate", &name, "--scenario", "hover", "--json"]);
            assert_eq!(s.code, Some(0), "{name}: simulate\n{}", s.stderr);
            assert!(
                !s.stdout.contains("null"),
                "{name}: simulate printed null:\n{}",
                s.stdout
            );
            assert!(!json.stdout.contains("\"gain_margin_db\": null"), "{name}");
        }
    }
}

/// Each PX4 fixture: `import px4` exits as stated and names the parameter line.
#[test]
fn every_hostile_parameter_file_is_refused_at_its_line() {
    let files = fixtures("params");
    assert!(files.len() >= 3);
    let base = root().join("specs/hexa_x.toml");
    for f in files {
        let bytes = std::fs::read(&f).expect("fixture");
        let text = String::from_utf8_lossy(&bytes);
        let name = f.display().to_string();
        let exit: i32 = header(&text, "# expect-exit: ")
            .first()
            .and_then(|e| e.trim().parse().ok())
            .unwrap_or_else(|| panic!("{name}: no # expect-exit"));
        let r = rotorgen(&[
            "import",
            "px4",
            &name,
            "--base",
            base.to_str().expect("path"),
            "--name",
            "imported",
        ]);
        assert_eq!(r.code, Some(exit), "{name}:\n{}", r.stderr);
        for e in header(&text, "# expect: ") {
            let located = format!("{name}:{e}");
            assert!(
                r.stderr.contains(&located),
                "{name}: expected `{located}` in:\n{}",
                r.stderr
            );
        }
        assert!(
            !r.stderr.contains("<imported spec>:"),
            "{name}: points into an unwritten spec"
        );
    }
}

/// Item 4: every file read stops at its limit while reading; a device exits 2 at once.
#[cfg(unix)]
#[test]
fn dev_zero_as_any_input_exits_2_within_a_second() {
    let base = root().join("specs/hexa_x.toml");
    let base = base.to_str().expect("path");
    let params = root().join("tests/px4/quad_x_px4_defaults.params");
    let params = params.to_str().expect("path");
    for args in [
        vec!["check", "/dev/zero"],
        vec!["generate", "/dev/zero"],
        vec!["simulate", "/dev/zero", "--scenario", "hover"],
        vec!["import", "px4", "/dev/zero", "--base", base],
        vec!["import", "px4", params, "--base", "/dev/zero"],
        vec!["export", "px4", "/dev/zero"],
        vec!["verify", "/dev/zero", "--runs", "1"],
        vec!["report", "/dev/zero", "--runs", "0"],
        vec!["linearize", "/dev/zero"],
        vec!["allocate", "/dev/zero", "--wrench", "0,0,-14.7,0,0,0"],
    ] {
        let r = rotorgen_within(&args, &root(), Duration::from_secs(10));
        assert_eq!(r.code, Some(2), "{args:?}:\n{}", r.stderr);
        assert!(
            r.stderr.contains("/dev/zero") && r.stderr.contains("a device"),
            "{args:?}: {}",
            r.stderr
        );
        assert!(
            r.elapsed < Duration::from_secs(1),
            "{args:?} took {:?}",
            r.elapsed
        );
    }
}

/// Item 4: a FIFO is refused without blocking on it.
#[cfg(unix)]
#[test]
fn a_fifo_is_refused_without_waiting_for_a_writer() {
    let tmp = tempfile::tempdir().expect("tmp");
    let fifo = tmp.path().join("spec.toml");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("mkfifo unavailable; skipping");
        return;
    }
    let f = fifo.to_str().expect("path");
    let r = rotorgen_within(&["check", f], &root(), Duration::from_secs(10));
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("FIFO"), "{}", r.stderr);
    // Nor is an output put in its place (a rename would replace the FIFO, or as root a device).
    for args in [
        vec![
            "simulate",
            "specs/hexa_x.toml",
            "--scenario",
            "hover",
            "--csv",
            f,
        ],
        vec!["export", "px4", "specs/hexa_x.toml", "--out", f],
    ] {
        let r = rotorgen_within(&args, &root(), Duration::from_secs(60));
        assert_eq!(r.code, Some(2), "{args:?}: {}", r.stderr);
        assert!(
            r.stderr.contains("not a regular file"),
            "{args:?}: {}",
            r.stderr
        );
        let kind = std::fs::metadata(&fifo).expect("still there").file_type();
        use std::os::unix::fs::FileTypeExt as _;
        assert!(kind.is_fifo(), "{args:?} replaced the FIFO");
    }
}

/// Item 5: huge finite wrenches are user errors naming the axis and the bound.
#[test]
fn huge_finite_wrenches_are_refused_with_the_bound() {
    for (wrench, axis) in [
        ("0,0,-14.7,0,0,1e39", "Mz"),
        ("0,0,-3.4e38,0,0,0", "Fz"),
        ("1e39,0,-14.7,0,0,0", "Fx"),
    ] {
        let r = rotorgen(&[
            "allocate",
            "specs/hexa_x.toml",
            "--wrench",
            wrench,
            "--json",
        ]);
        assert_eq!(r.code, Some(2), "{wrench}:\n{}", r.stderr);
        assert!(
            r.stderr.contains(&format!("{axis} = ")) && r.stderr.contains("expected |"),
            "{}",
            r.stderr
        );
    }
    // A large but plausible demand saturates, and what is left is reported.
    let r = rotorgen(&[
        "allocate",
        "specs/hexa_x.toml",
        "--wrench",
        "100,0,-14.7,0,0,50",
        "--json",
    ]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let doc: serde_json::Value = serde_json::from_str(&r.stdout).expect("JSON");
    let left = doc["unallocated"].as_array().expect("unallocated");
    assert!(
        left[0].as_f64().is_some_and(|x| (x - 100.0).abs() < 1e-6),
        "{doc}"
    );
    assert!(left[5].as_f64().is_some_and(|x| x > 1.0), "{doc}");
}

/// Item 8: malformed `--failed` lists.
#[test]
fn failed_rotor_lists_must_name_each_rotor_once() {
    for failed in ["2,2", "", ",", "1,,2", " "] {
        let r = rotorgen(&[
            "allocate",
            "specs/hexa_x.toml",
            "--wrench",
            "0,0,-14.7,0,0,0",
            &format!("--failed={failed}"),
        ]);
        assert_eq!(r.code, Some(2), "--failed {failed:?}:\n{}", r.stderr);
        assert!(r.stderr.contains("--failed"), "{}", r.stderr);
    }
    let r = rotorgen(&[
        "allocate",
        "specs/hexa_x.toml",
        "--wrench",
        "0,0,-14.7,0,0,0",
        "--failed",
        "2,5",
    ]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
}

/// Item 8: `linearize --dt` within its bound, and no `null` gain.
#[test]
fn linearize_refuses_a_period_beyond_its_bound() {
    for dt in ["1e-300", "0", "-1", "2", "nan"] {
        let r = rotorgen(&[
            "linearize",
            "specs/hexa_x.toml",
            &format!("--dt={dt}"),
            "--json",
        ]);
        assert_eq!(r.code, Some(2), "--dt {dt}:\n{}", r.stderr);
        assert!(r.stderr.contains("--dt"), "{}", r.stderr);
    }
    let r = rotorgen(&["linearize", "specs/hexa_x.toml", "--dt", "1e-5", "--json"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        !r.stdout.contains("null") && !r.stdout.contains("lqr_error"),
        "{}",
        &r.stdout[..200.min(r.stdout.len())]
    );
}

/// Item 8: report destinations that cannot be directories, named as the user wrote them.
#[test]
fn report_destinations_are_refused_before_any_work_with_the_users_path() {
    let tmp = tempfile::tempdir().expect("tmp");
    let afile = tmp.path().join("afile");
    std::fs::write(&afile, "x").expect("write");
    let sub = afile.join("sub");
    let r = rotorgen(&[
        "report",
        "specs/hexa_x.toml",
        "--out",
        sub.to_str().expect("path"),
        "--runs",
        "0",
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("is a file, so") && !r.stderr.contains("File exists"),
        "{}",
        r.stderr
    );
    assert!(
        r.elapsed < Duration::from_secs(5),
        "refused only after the work: {:?}",
        r.elapsed
    );
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let locked = tmp.path().join("locked");
        std::fs::create_dir(&locked).expect("dir");
        std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o555)).expect("chmod");
        // root ignores permissions; only test where the directory is really read-only.
        if tempfile::tempdir_in(&locked).is_err() {
            let out = locked.join("report");
            let r = rotorgen(&[
                "report",
                "specs/hexa_x.toml",
                "--out",
                out.to_str().expect("path"),
                "--runs",
                "0",
            ]);
            assert_eq!(r.code, Some(2), "{}", r.stderr);
            assert!(
                r.stderr.contains(out.to_str().expect("path")) && !r.stderr.contains(".rotorgen-"),
                "{}",
                r.stderr
            );
        }
    }
}

/// A destination that cannot be written is refused before the design: `report`, `generate`
/// and `simulate` on a spec whose design the search refuses (`design_error_without_control.toml`,
/// 2 s motors) name the path's problem, not the refusal (which a design would print first).
/// Until 2026-12-25 `report` and `simulate` searched and flew first, and `generate` answered
/// after the search with the OS error "File exists".
#[test]
fn a_destination_that_cannot_be_written_is_refused_before_the_design() {
    let tmp = tempfile::tempdir().expect("tmp");
    let afile = tmp.path().join("afile");
    std::fs::write(&afile, "x").expect("write");
    let under = |name: &str| afile.join(name).to_str().expect("path").to_string();
    let (sub, csv, svg) = (under("sub"), under("x.csv"), under("x.svg"));
    let spec = "tests/hostile/design_error_without_control.toml";
    for (args, flag, says) in [
        (
            vec!["report", spec, "--out", &sub, "--runs", "0"],
            "--out: ",
            "is a file, so",
        ),
        (
            vec!["generate", spec, "--out", &sub],
            "--out: ",
            "is a file, so",
        ),
        (
            vec!["simulate", spec, "--scenario", "hover", "--csv", &csv],
            "--csv: ",
            "is not a directory",
        ),
        (
            vec!["simulate", spec, "--scenario", "hover", "--plot", &svg],
            "--plot: ",
            "is not a directory",
        ),
    ] {
        let r = rotorgen(&args);
        assert_eq!(r.code, Some(2), "{args:?}: {}", r.stderr);
        assert!(
            r.stderr.contains(flag)
                && r.stderr.contains(says)
                && !r.stderr.contains("acceptance refused")
                && !r.stderr.contains("File exists"),
            "{args:?}: {}",
            r.stderr
        );
    }
    assert_eq!(std::fs::read(&afile).expect("read"), b"x");
}

/// Item 6: a flight that stops early says so and never reports a perfect flight.
#[test]
fn simulate_on_the_hostile_drag_is_refused_and_a_normal_flight_reports_what_it_flew() {
    let r = rotorgen(&[
        "simulate",
        "tests/hostile/drag_1e4.toml",
        "--scenario",
        "hover",
        "--json",
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    let r = rotorgen(&[
        "simulate",
        "specs/hexa_x.toml",
        "--scenario",
        "hover",
        "--json",
    ]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let doc: serde_json::Value = serde_json::from_str(&r.stdout).expect("JSON");
    assert_eq!(doc["flown_s"].as_f64(), doc["duration_s"].as_f64(), "{doc}");
}

/// Item 3: an error past column 65,535 is rendered (no panic) and JSON still reaches stdout.
#[test]
fn an_error_past_column_65535_still_prints_its_json() {
    let r = rotorgen(&[
        "check",
        "tests/hostile/error_past_column_65535.toml",
        "--json",
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stdout.contains("\"errors\""), "{}", r.stdout);
    assert!(r.stderr.contains("too long to show"), "{}", r.stderr);
}

/// Issue 15 item 1: thrust-to-weight is the largest upward thrust with zero torque (an LP), not
/// every rotor at omega_max, which for PX4's omnicopter geometry cancels to 0 N.
#[test]
fn thrust_to_weight_of_opposing_axes_is_the_zero_torque_optimum() {
    let r = rotorgen(&[
        "check",
        "tests/hostile/omnicopter_unidirectional.toml",
        "--json",
    ]);
    // Refused on its crate's own Monte Carlo runs (the fixture says why); the analysis is
    // printed all the same.
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("`crate_tests`"), "{}", r.stderr);
    let doc: serde_json::Value = serde_json::from_str(&r.stdout).expect("JSON");
    let t2w = doc["hover"]["thrust_to_weight"].as_f64().expect("t/w");
    let max = doc["max_thrust_n"].as_f64().expect("max thrust");
    // Four rotors tilted 54.7 deg from vertical pair up against four pointing down: at most the
    // four upward ones' vertical share, 4 x 10 N x cos(54.7 deg) = 23.1 N, and at least what
    // hover needs.
    assert!(
        max > doc["weight_n"].as_f64().expect("weight") && max < 23.1,
        "{max}"
    );
    assert!(t2w > 1.0 && t2w < 2.36, "{t2w}");
}

/// Issue 15 item 4: an import without --name no longer takes the base's name, and generate
/// refuses to replace a crate generated from another spec file.
#[test]
fn an_import_never_overwrites_the_base_examples_crate() {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = tmp.path().join("imported.toml");
    let r = rotorgen(&[
        "import",
        "px4",
        "tests/px4/quad_x_px4_defaults.params",
        "--base",
        "specs/quad_x.toml",
        "--out",
        spec.to_str().expect("path"),
    ]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let text = std::fs::read_to_string(&spec).expect("spec");
    assert!(text.contains("name = \"quad_x_px4_defaults\""), "{text}");
    // The same spec under the example's name, aimed at the example's crate (in a copy).
    let work = tmp.path().join("generated/quad_x");
    std::fs::create_dir_all(work.parent().expect("parent")).expect("dir");
    let g = rotorgen(&[
        "generate",
        "specs/quad_x.toml",
        "--out",
        work.to_str().expect("path"),
    ]);
    assert_eq!(g.code, Some(0), "{}", g.stderr);
    // The example's own text under another file name: the import's airframe (PX4's default
    // gains' frame, thrust-to-weight 2.2) is refused on its crate's Monte Carlo runs before
    // generate would look at the crate it aims at.
    let renamed = tmp.path().join("my_quad.toml");
    std::fs::copy(root().join("specs/quad_x.toml"), &renamed).expect("copy");
    let before = std::fs::read_to_string(work.join("src/lib.rs")).expect("lib");
    let r = rotorgen(&[
        "generate",
        renamed.to_str().expect("path"),
        "--out",
        work.to_str().expect("path"),
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("quad_x.toml") && r.stderr.contains("my_quad.toml"),
        "{}",
        r.stderr
    );
    assert_eq!(
        std::fs::read_to_string(work.join("src/lib.rs")).expect("lib"),
        before,
        "replaced"
    );
}

/// Issue 15 item 3: a failure check calls "hover without yaw" flies a yaw-free envelope and says
/// so; the same flight judged with yaw in the envelope (180 deg of attitude error) is not ok; a
/// failure check calls "cannot hover" leaves the envelope.
#[test]
fn check_and_simulate_agree_on_a_failure_that_gives_up_yaw() {
    let c = rotorgen(&["check", "specs/hexa_x.toml", "--json"]);
    let doc: serde_json::Value = serde_json::from_str(&c.stdout).expect("JSON");
    assert_eq!(
        doc["failures"][0]["verdict"], "hover_without_yaw",
        "{}",
        doc["failures"][0]
    );
    assert_eq!(doc["failures"][0]["controllable"], false);
    let s = rotorgen(&[
        "simulate",
        "specs/hexa_x.toml",
        "--scenario",
        "rotor_failure_1",
        "--json",
    ]);
    assert_eq!(s.code, Some(0), "{}", s.stderr);
    let run: serde_json::Value = serde_json::from_str(&s.stdout).expect("JSON");
    assert_eq!(run["yaw_given_up"], true, "{run}");
    assert_eq!(run["envelope_ok"], true, "{run}");
    assert!(
        run["max_attitude_error_deg"].as_f64().expect("att") > 90.0,
        "it spins: {run}"
    );
    let text = rotorgen(&[
        "simulate",
        "specs/hexa_x.toml",
        "--scenario",
        "rotor_failure_1",
    ]);
    assert!(text.stdout.contains("yaw given up"), "{}", text.stdout);

    let c = rotorgen(&["check", "specs/quad_x.toml", "--json"]);
    let doc: serde_json::Value = serde_json::from_str(&c.stdout).expect("JSON");
    assert_eq!(doc["failures"][0]["verdict"], "cannot_hover");
    let s = rotorgen(&[
        "simulate",
        "specs/quad_x.toml",
        "--scenario",
        "rotor_failure_1",
        "--json",
    ]);
    let run: serde_json::Value = serde_json::from_str(&s.stdout).expect("JSON");
    assert_eq!(run["yaw_given_up"], false);
    assert_eq!(run["envelope_ok"], false, "{run}");
    // A hover keeps yaw in the envelope.
    let s = rotorgen(&[
        "simulate",
        "specs/coax_x8.toml",
        "--scenario",
        "rotor_failure_1",
        "--json",
    ]);
    let run: serde_json::Value = serde_json::from_str(&s.stdout).expect("JSON");
    assert_eq!(run["yaw_given_up"], false);
    assert_eq!(run["envelope_ok"], true, "{run}");
}

fn cargo_build(dir: &Path, target: &Path) -> std::process::Output {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["build", "--offline", "--quiet"])
        .current_dir(dir)
        .env("CARGO_TARGET_DIR", target)
        .output()
        .expect("run cargo")
}

/// Issue 15 item 6: a crate generated anywhere builds: inside the checkout but outside
/// generated/ it is its own workspace; outside the checkout it refers to the runtime by an
/// absolute path, so it still builds after it is moved.
#[test]
fn a_crate_generated_anywhere_builds_and_still_builds_when_moved() {
    let tmp = tempfile::tempdir().expect("tmp");
    let target = tmp.path().join("target");
    // Outside the checkout, then moved.
    let out = tmp.path().join("made_here");
    let r = rotorgen(&[
        "generate",
        "specs/quad_x.toml",
        "--out",
        out.to_str().expect("path"),
    ]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let manifest = std::fs::read_to_string(out.join("Cargo.toml")).expect("manifest");
    assert!(manifest.contains("[workspace]"), "{manifest}");
    let moved = tmp.path().join("elsewhere/quad");
    std::fs::create_dir_all(moved.parent().expect("parent")).expect("dir");
    std::fs::rename(&out, &moved).expect("move");
    let b = cargo_build(&moved, &target);
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    // Inside the checkout, outside generated/ (target/ is ignored by git).
    let inside = root().join(format!("target/rotorgen-test-{}/quad", std::process::id()));
    let r = rotorgen(&[
        "generate",
        "specs/quad_x.toml",
        "--out",
        inside.to_str().expect("path"),
    ]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let manifest = std::fs::read_to_string(inside.join("Cargo.toml")).expect("manifest");
    assert!(
        manifest.contains("[workspace]") && manifest.contains("\"../../../runtime\""),
        "{manifest}"
    );
    let b = cargo_build(&inside, &target);
    let _ = std::fs::remove_dir_all(inside.parent().expect("parent"));
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    // The checked-in crates are members and have no [workspace] of their own.
    let member =
        std::fs::read_to_string(root().join("generated/quad_x/Cargo.toml")).expect("manifest");
    assert!(!member.contains("[workspace]"));
}

/// Bad argument lists (as the mutation campaign's 72 did): each exits 2 with a message on
/// stderr, never a panic, a hang or exit 1.
#[test]
fn bad_argument_lists_exit_2() {
    let h = "specs/hexa_x.toml";
    let lists: Vec<Vec<&str>> = vec![
        vec![],
        vec!["frobnicate"],
        vec!["check"],
        vec!["check", h, "--jsn"],
        vec!["check", "/nonexistent.toml"],
        vec!["check", "specs"],
        vec!["check", ""],
        vec!["linearize", h, "--dt", "abc"],
        vec!["linearize", h, "--dt", "inf"],
        vec!["linearize", h, "--velocity", "1,2"],
        vec!["linearize", h, "--velocity", "nan,0,0"],
        vec!["linearize", h, "--velocity", "1e300,0,0"],
        vec!["linearize", h, "--yaw-deg", "inf"],
        vec!["allocate", h],
        vec!["allocate", h, "--wrench", ""],
        vec!["allocate", h, "--wrench", "1,2,3"],
        vec!["allocate", h, "--wrench", "0,0,-14.7,0,0,nan"],
        vec![
            "allocate",
            h,
            "--wrench",
            "0,0,-14.7,0,0,0",
            "--failed",
            "0",
        ],
        vec![
            "allocate",
            h,
            "--wrench",
            "0,0,-14.7,0,0,0",
            "--failed",
            "7",
        ],
        vec![
            "allocate",
            h,
            "--wrench",
            "0,0,-14.7,0,0,0",
            "--failed",
            "1,2,3,4,5,6",
        ],
        vec![
            "allocate",
            h,
            "--wrench",
            "0,0,-14.7,0,0,0",
            "--failed",
            "-1",
        ],
        vec!["simulate", h],
        vec!["simulate", h, "--scenario", "loop_the_loop"],
        vec!["simulate", h, "--scenario", "rotor_failure_0"],
        vec!["simulate", h, "--scenario", "rotor_failure_7"],
        vec!["simulate", h, "--scenario", "hover", "--plot", "x.png"],
        vec!["simulate", h, "--scenario", "hover", "--csv", "specs"],
        vec!["generate"],
        vec!["generate", h, "--all", "specs"],
        vec!["generate", "--all", "/nonexistent"],
        vec!["generate", "--all", "codegen/src"],
        vec!["verify", h, "--runs", "abc"],
        vec!["verify", h, "--runs", "-1"],
        vec!["verify", h, "--jobs", "0", "--runs", "1"],
        vec!["report", h, "--runs", "1000000"],
        vec!["report", h, "--out", "specs", "--runs", "0"],
        vec!["import", "px4"],
        vec!["import", "px4", "tests/px4/quad_x_px4_defaults.params"],
        vec![
            "import",
            "px4",
            "tests/px4/quad_x_px4_defaults.params",
            "--base",
            h,
            "--omega-max",
            "-5",
        ],
        vec![
            "import",
            "px4",
            "tests/px4/quad_x_px4_defaults.params",
            "--base",
            h,
            "--omega-max",
            "nan",
        ],
        vec![
            "import",
            "px4",
            "tests/px4/quad_x_px4_defaults.params",
            "--base",
            h,
            "--name",
            "Bad Name",
        ],
        vec![
            "import",
            "px4",
            "tests/px4/quad_x_px4_defaults.params",
            "--base",
            h,
            "--name",
            "fn",
        ],
        vec!["import", "px4", h, "--base", h],
        vec!["import", "ardupilot", "x"],
        vec!["export", "px4", h, "--format", "yaml"],
        vec!["export", "px4", "/nonexistent.toml"],
    ];
    for args in lists {
        let r = rotorgen(&args);
        assert_eq!(r.code, Some(2), "{args:?}: exit {:?}\n{}", r.code, r.stderr);
        assert!(!r.stderr.trim().is_empty(), "{args:?}: no message");
    }
}

/// Item 8: a destination nothing can be written in is named as the user wrote it, never as the
/// hidden staging file or directory beside it (/proc refuses new files even to root).
#[cfg(target_os = "linux")]
#[test]
fn unwritable_destinations_name_the_users_path_not_the_staging_one() {
    for (args, named) in [
        (
            vec![
                "report",
                "specs/hexa_x.toml",
                "--out",
                "/proc/rotorgen/report",
                "--runs",
                "0",
            ],
            "/proc/rotorgen/report",
        ),
        (
            vec![
                "generate",
                "specs/quad_x.toml",
                "--out",
                "/proc/rotorgen_crate",
            ],
            "/proc/rotorgen_crate",
        ),
        (
            vec![
                "export",
                "px4",
                "specs/quad_x.toml",
                "--out",
                "/proc/rotorgen.params",
            ],
            "/proc/rotorgen.params",
        ),
        (
            vec![
                "simulate",
                "specs/quad_x.toml",
                "--scenario",
                "hover",
                "--csv",
                "/proc/rotorgen.csv",
            ],
            "/proc/rotorgen.csv",
        ),
    ] {
        let r = rotorgen(&args);
        assert_eq!(r.code, Some(2), "{args:?}: {}", r.stderr);
        assert!(r.stderr.contains(named), "{args:?}: {}", r.stderr);
        assert!(
            !r.stderr.contains(".rotorgen-")
                && !r.stderr.contains(".tmp")
                && !r.stderr.contains("at path"),
            "{args:?}: {}",
            r.stderr
        );
    }
}
