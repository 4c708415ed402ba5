//! Opens a report made by the CLI (simulate -> calibrate -> report) in headless Chromium and checks
//! that it renders: no plot error markers, no JavaScript errors, every plot SVG parsed and laid
//! out. Skips (with a message) when Chromium is not installed; `.ci/run` installs Debian's.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_lrfcal");

fn chromium() -> Option<String> {
    let cands = [
        std::env::var("CHROMIUM").ok(),
        Some("chromium".into()),
        Some("chromium-browser".into()),
    ];
    cands.into_iter().flatten().find(|c| {
        Command::new(c)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })
}

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lrfcal-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run_ok(args: &[&str]) {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "lrfcal {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Run chromium headless with a watchdog; returns (stdout, stderr).
fn headless(chrome: &str, profile: &Path, extra: &[String], url: &str) -> (String, String) {
    let mut cmd = Command::new(chrome);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        "--enable-logging=stderr",
        "--v=0",
    ])
    .arg(format!("--user-data-dir={}", profile.display()))
    .args(extra)
    .arg(url)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("spawn chromium");
    let out = child.stdout.take().unwrap();
    let err = child.stderr.take().unwrap();
    let to = std::thread::spawn(move || std::io::read_to_string(out).unwrap_or_default());
    let te = std::thread::spawn(move || std::io::read_to_string(err).unwrap_or_default());
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("chromium did not finish within 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    (to.join().unwrap(), te.join().unwrap())
}

fn attr(dom: &str, name: &str) -> Option<usize> {
    let i = dom.find(&format!("{name}=\""))? + name.len() + 2;
    dom[i..].split('"').next()?.parse().ok()
}

#[test]
fn report_renders_in_headless_chromium() {
    let Some(chrome) = chromium() else {
        eprintln!("skipping: chromium not found (install Debian's chromium, as .ci/run does)");
        return;
    };
    let d = tmpdir("browser");
    let ds = |p: &str| d.join(p).to_string_lossy().into_owned();
    run_ok(&["simulate", "-o", &ds("sim"), "--seed", "3"]);
    run_ok(&[
        "calibrate",
        "--observations",
        &ds("sim/observations.json"),
        "-o",
        &ds("result.json"),
    ]);
    run_ok(&[
        "report",
        &ds("result.json"),
        "-o",
        &ds("report.html"),
        "--obs",
        &ds("sim/observations.json"),
    ]);
    let html = std::fs::read_to_string(d.join("report.html")).unwrap();
    let n_fig = html.matches("<figure class=\"plot\"").count();
    let n_svg = html.matches("<svg").count();
    assert_eq!(n_fig, 8);
    assert!(!html.contains("class=\"plot-error\""));

    let url = format!("file://{}", d.join("report.html").display());
    let (dom, log) = headless(&chrome, &d.join("profile"), &["--dump-dom".into()], &url);
    assert!(dom.contains("<svg"), "DOM has no SVG; chromium log:\n{log}");
    assert!(
        !dom.contains("class=\"plot-error\""),
        "a plot failed to render"
    );
    for bad in ["Uncaught", "SyntaxError", "ReferenceError", "TypeError"] {
        assert!(!log.contains(bad), "JavaScript error in the report: {log}");
    }
    // the page's own self-check ran (so its scripts ran) and saw every SVG as an element
    let count = attr(&dom, "data-svg-count")
        .unwrap_or_else(|| panic!("self-check did not run; log:\n{log}"));
    assert_eq!(count, n_svg, "browser parsed {count} SVG of {n_svg}");
    let visible = attr(&dom, "data-svg-visible").unwrap();
    assert_eq!(visible, 8, "7 plots + one angle of the 3-D view laid out");

    let png = d.join("report.png");
    let _ = headless(
        &chrome,
        &d.join("profile2"),
        &[
            format!("--screenshot={}", png.display()),
            "--window-size=1280,2000".into(),
            "--hide-scrollbars".into(),
        ],
        &url,
    );
    let bytes = std::fs::read(&png).expect("screenshot written");
    assert!(
        bytes.starts_with(b"\x89PNG") && bytes.len() > 20_000,
        "screenshot {} bytes",
        bytes.len()
    );
    if let Ok(dst) = std::env::var("LRFCAL_SCREENSHOT") {
        std::fs::copy(&png, dst).unwrap();
    }
    let _ = std::fs::remove_dir_all(&d);
}
