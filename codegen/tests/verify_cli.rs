//! `rotorgen verify`: a campaign that passes, one that does not (exit 1, seeds named, each
//! replayable alone), progress when stderr is not a terminal, and bad arguments.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn rotorgen(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(args)
        .output()
        .expect("rotorgen runs")
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

#[test]
fn a_small_campaign_passes_with_its_summary_and_progress_lines() {
    let spec = root().join("specs/quad_x.toml");
    let o = rotorgen(&[
        "verify",
        spec.to_str().expect("path"),
        "--runs",
        "8",
        "--jobs",
        "2",
        "--json",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j = json(&o);
    assert_eq!(j["airframe"], "quad_x");
    assert_eq!(j["runs"], 8);
    assert_eq!(j["passed"], 8);
    assert_eq!(j["jobs"], 2);
    assert_eq!(j["failing_seeds"].as_array().map(Vec::len), Some(0));
    assert_eq!(j["truth_aero"], "spread");
    let d = &j["max_position_error_m"];
    let (min, med, max) = (
        d["min"].as_f64().expect("min"),
        d["median"].as_f64().expect("median"),
        d["max"].as_f64().expect("max"),
    );
    assert!(0.0 < min && min <= med && med <= max && max < 1.0, "{d}");
    assert_eq!(j["worst"].as_array().map(Vec::len), Some(5));
    assert_eq!(j["worst"][0]["max_position_error_m"].as_f64(), Some(max));
    // stderr is a pipe here: plain progress lines, the last one complete.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.lines().any(|l| l == "verify: 8/8 runs"), "{err}");
}

#[test]
fn runs_that_leave_the_envelope_exit_3_with_their_seeds_and_replay_alone() {
    // A 4-degree tilt limit cannot hold the campaign's step in its wind (without the
    // aerodynamics' spreads, against which it holds none of them).
    let tmp = tempfile::tempdir().expect("tmp");
    let weak = tmp.path().join("weak.toml");
    let base = std::fs::read_to_string(root().join("specs/quad_x.toml")).expect("spec");
    std::fs::write(&weak, format!("{base}\n[control]\nmax_tilt_deg = 4\n")).expect("write");
    let w = weak.to_str().expect("path");
    let o = rotorgen(&[
        "verify",
        w,
        "--runs",
        "10",
        "--json",
        "--truth-aero",
        "none",
    ]);
    assert_eq!(o.status.code(), Some(3));
    let j = json(&o);
    assert_eq!(j["truth_aero"], "none");
    let failing: Vec<u64> = j["failing_seeds"]
        .as_array()
        .expect("seeds")
        .iter()
        .map(|s| s.as_u64().expect("seed"))
        .collect();
    assert!(!failing.is_empty() && failing.len() < 10, "{failing:?}");
    assert_eq!(j["passed"].as_u64(), Some(10 - failing.len() as u64));
    let err = String::from_utf8_lossy(&o.stderr);
    let first = failing[0];
    assert!(
        err.contains(&format!(
            "seed {first} (replay: rotorgen verify {w} --truth-aero none --seed {first} --runs 1)"
        )),
        "{err}"
    );
    // The replay is the same run.
    let seed = first.to_string();
    let o = rotorgen(&[
        "verify",
        w,
        "--truth-aero",
        "none",
        "--seed",
        &seed,
        "--runs",
        "1",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(3));
    assert_eq!(json(&o)["failing_seeds"], serde_json::json!([first]));
    // And a passing seed replays as passing.
    if let Some(ok) = (0..10u64).find(|s| !failing.contains(s)) {
        let seed = ok.to_string();
        let o = rotorgen(&[
            "verify",
            w,
            "--truth-aero",
            "none",
            "--seed",
            &seed,
            "--runs",
            "1",
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

#[test]
fn zero_runs_zero_jobs_and_a_bad_spec_exit_2() {
    let spec = root().join("specs/quad_x.toml");
    let s = spec.to_str().expect("path");
    for args in [
        vec!["verify", s, "--runs", "0"],
        vec!["verify", s, "--jobs", "0"],
        vec!["verify", s, "--runs", "-3"],
        vec!["verify", "/nonexistent.toml"],
    ] {
        let o = rotorgen(&args);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(o.stdout.is_empty(), "{args:?}");
    }
    let bad = root().join("tests/malformed/mass_negative.toml");
    let o = rotorgen(&["verify", bad.to_str().expect("path"), "--runs", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("mass"));
}

#[test]
fn a_campaign_on_estimates_reports_the_estimation_statistics() {
    let spec = root().join("specs/hexa_x.toml");
    let out = rotorgen(&[
        "verify",
        spec.to_str().expect("UTF-8 path"),
        "--runs",
        "3",
        "--estimated",
        "--position-source",
        "mocap",
        "--json",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let e = &doc["estimation"];
    assert_eq!(e["position_source"], "mocap");
    let nees = e["nees_within_95_fraction"].as_f64().expect("a fraction");
    assert!((0.9..=1.0).contains(&nees), "{e}");
    assert!(
        e["attitude_error_rms_deg"]["p95"]
            .as_f64()
            .is_some_and(|x| x < 0.5),
        "{e}"
    );
}

/// Flies `--shard k/n` for every k and merges the shard files.
fn sharded(spec: &str, extra: &[&str], parts: u64, dir: &Path) -> Output {
    let mut files = Vec::new();
    for k in 1..=parts {
        let shard = format!("{k}/{parts}");
        let mut args = vec!["verify", spec, "--shard", &shard, "--json"];
        args.extend_from_slice(extra);
        let o = rotorgen(&args);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let file = dir.join(format!("part{k}.json"));
        std::fs::write(&file, &o.stdout).expect("shard written");
        files.push(file.display().to_string());
    }
    let mut args = vec!["verify".to_string(), "--json".into(), "--merge".into()];
    args.extend(files);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    rotorgen(&args)
}

#[test]
fn shards_merged_give_the_statistics_of_one_run_bit_for_bit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let spec = root().join("specs/quad_x.toml");
    let spec = spec.to_str().expect("path");
    for extra in [
        &["--runs", "13", "--seed", "5"][..],
        &[
            "--runs",
            "6",
            "--seed",
            "2",
            "--estimated",
            "--position-source",
            "gnss",
        ][..],
    ] {
        let mut args = vec!["verify", spec, "--json"];
        args.extend_from_slice(extra);
        let whole = json(&rotorgen(&args));
        let merged = sharded(spec, extra, 3, dir.path());
        assert_eq!(
            merged.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&merged.stderr)
        );
        let merged = json(&merged);
        for key in [
            "airframe",
            "runs",
            "seed",
            "passed",
            "failing_seeds",
            "max_position_error_m",
            "worst",
            "estimation",
        ] {
            assert_eq!(whole[key], merged[key], "{key} after merging {extra:?}");
        }
    }
}

#[test]
fn merging_anything_but_one_whole_campaign_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let spec = root().join("specs/quad_x.toml");
    let spec = spec.to_str().expect("path");
    let part = |k: u64, runs: &str| {
        let shard = format!("{k}/2");
        let o = rotorgen(&["verify", spec, "--runs", runs, "--shard", &shard, "--json"]);
        let file = dir.path().join(format!("p{k}_{runs}.json"));
        std::fs::write(&file, &o.stdout).expect("written");
        file.display().to_string()
    };
    let (one, two, other) = (part(1, "4"), part(2, "4"), part(2, "6"));
    for (files, expected) in [
        (vec![one.clone()], "expected all 2 parts"),
        (vec![one.clone(), one.clone()], "both part 1 of 2"),
        (vec![one.clone(), other.clone()], "from another campaign"),
    ] {
        let mut args = vec!["verify", "--merge"];
        args.extend(files.iter().map(String::as_str));
        let o = rotorgen(&args);
        assert_eq!(o.status.code(), Some(2));
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(stderr.contains(expected), "{stderr}");
    }
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"airframe\": 3}").expect("written");
    let o = rotorgen(&["verify", "--merge", bad.to_str().expect("path"), &two]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("bad.json:1:"),
        "{:?}",
        o
    );
    let o = rotorgen(&["verify", spec, "--runs", "2", "--shard", "3/3"]);
    assert_eq!(o.status.code(), Some(2));
}
