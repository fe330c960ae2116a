//! `rotorgen report`: the page and its figures, checked in a real headless browser (Debian's
//! `chromium`) when one is installed (`.ci/run` installs it and sets ROTORGEN_BROWSER_TEST=1,
//! which makes a missing browser a failure), and bad destinations.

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

fn browser() -> Option<PathBuf> {
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .find_map(|b| {
            Command::new("which")
                .arg(b)
                .output()
                .ok()
                .filter(|o| o.status.success())
                .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()))
        })
}

#[test]
fn the_report_is_self_contained_and_every_figure_renders_in_a_browser() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("coax");
    let spec = root().join("specs/coax_x8.toml");
    let o = rotorgen(&[
        "report",
        spec.to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
        "--runs",
        "10",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(out.join("report.html")).expect("page");
    let figures: Vec<PathBuf> = std::fs::read_dir(out.join("figures"))
        .expect("figures/")
        .map(|e| e.expect("entry").path())
        .collect();
    // Airframe 2, authority 2, Bode 8 and poles 1, 7 scenarios and 8 controllable failures x 3,
    // 3 scenarios on estimates x 2, Monte Carlo.
    assert_eq!(figures.len(), 2 + 2 + 8 + 1 + 3 * (7 + 8) + 3 * 2 + 1);
    for f in &figures {
        let svg = std::fs::read_to_string(f).expect("svg");
        assert!(
            svg.starts_with("<svg") && svg.len() > 1000,
            "{}",
            f.display()
        );
        let id = f.file_stem().expect("stem").to_string_lossy().into_owned();
        assert!(
            html.contains(&format!("<figure id=\"{id}\"")),
            "{id} not in the page"
        );
    }
    // No network resources: nothing is loaded from anywhere.
    for needle in ["src=\"http", "href=\"http", "url(http", "@import"] {
        assert!(!html.contains(needle), "{needle}");
    }

    let Some(chromium) = browser() else {
        assert!(
            std::env::var_os("ROTORGEN_BROWSER_TEST").is_none(),
            "ROTORGEN_BROWSER_TEST is set but no chromium is installed"
        );
        eprintln!("no chromium: the browser half of this test did not run");
        return;
    };
    let url = format!("file://{}", out.join("report.html").display());
    let flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--allow-file-access-from-files",
    ];
    let dom = Command::new(&chromium)
        .args(flags)
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .expect("chromium runs");
    assert!(
        dom.status.success(),
        "{}",
        String::from_utf8_lossy(&dom.stderr)
    );
    let dom = String::from_utf8_lossy(&dom.stdout);
    // The page's own script counts the figures whose SVG has a laid-out, non-empty box.
    let expected = format!("<title>report-ok {} </title>", figures.len());
    assert!(
        dom.contains(&expected),
        "browser check: {}",
        dom.lines()
            .find(|l| l.contains("<title>"))
            .unwrap_or("no title")
    );
    let shot = tmp.path().join("report.png");
    let o = Command::new(&chromium)
        .args(flags)
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--window-size=1280,4000")
        .arg(&url)
        .output()
        .expect("chromium runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = std::fs::read(&shot).expect("screenshot");
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 50_000,
        "{} bytes",
        png.len()
    );
    if let Some(keep) = std::env::var_os("ROTORGEN_SCREENSHOT") {
        std::fs::copy(&shot, keep).expect("keep the screenshot");
    }
}

#[test]
fn bad_destinations_and_specs_exit_2_and_leave_nothing_behind() {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = root().join("specs/quad_x.toml");
    let s = spec.to_str().expect("path");
    // A directory that is not a report is never replaced.
    let mine = tmp.path().join("mine");
    std::fs::create_dir_all(&mine).expect("dir");
    std::fs::write(mine.join("notes.txt"), "keep me").expect("write");
    let o = rotorgen(&[
        "report",
        s,
        "--out",
        mine.to_str().expect("path"),
        "--runs",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a rotorgen report"));
    assert_eq!(
        std::fs::read_to_string(mine.join("notes.txt")).expect("kept"),
        "keep me"
    );
    // Under a file: cannot be created.
    let file = tmp.path().join("file");
    std::fs::write(&file, "x").expect("write");
    let under = file.join("report");
    let o = rotorgen(&[
        "report",
        s,
        "--out",
        under.to_str().expect("path"),
        "--runs",
        "0",
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // Nothing staged was left beside it.
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
        .expect("tmp")
        .map(|e| e.expect("entry").file_name())
        .filter(|n| n.to_string_lossy().starts_with(".rotorgen"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // A bad spec.
    let bad = root().join("tests/malformed/mass_negative.toml");
    let o = rotorgen(&[
        "report",
        bad.to_str().expect("path"),
        "--out",
        tmp.path().join("r").to_str().expect("path"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!tmp.path().join("r").exists());
    // A second report replaces the first whole.
    let out = tmp.path().join("again");
    for _ in 0..2 {
        let o = rotorgen(&[
            "report",
            s,
            "--out",
            out.to_str().expect("path"),
            "--runs",
            "0",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert!(out.join("report.html").is_file());
}

#[test]
fn simulate_plots_one_scenario_to_svg_and_refuses_other_formats() {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = root().join("specs/quad_x.toml");
    let s = spec.to_str().expect("path");
    let svg = tmp.path().join("step.svg");
    let o = rotorgen(&[
        "simulate",
        s,
        "--scenario",
        "step",
        "--plot",
        svg.to_str().expect("path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&svg).expect("svg");
    assert!(text.starts_with("<svg") && text.contains("step: position"));
    // Three position axes and three references.
    assert!(
        text.matches("<polyline").count() >= 6,
        "{}",
        text.matches("<polyline").count()
    );
    let png = tmp.path().join("step.png");
    let o = rotorgen(&[
        "simulate",
        s,
        "--scenario",
        "step",
        "--plot",
        png.to_str().expect("path"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!png.exists());
}
