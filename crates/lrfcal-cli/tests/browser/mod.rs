//! Shared by the headless-Chromium report tests: find Chromium, run the CLI, load a page.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

pub const BIN: &str = env!("CARGO_BIN_EXE_lrfcal");

pub fn chromium() -> Option<String> {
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

pub fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lrfcal-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn run_ok(args: &[&str]) {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "lrfcal {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Run chromium headless with a watchdog; returns (stdout, stderr).
pub fn headless(chrome: &str, profile: &Path, extra: &[String], url: &str) -> (String, String) {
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

pub fn attr(dom: &str, name: &str) -> Option<usize> {
    let i = dom.find(&format!("{name}=\""))? + name.len() + 2;
    dom[i..].split('"').next()?.parse().ok()
}

/// Open `page` in headless Chromium and check that it renders: an SVG in the DOM, no plot error
/// marker, no JavaScript error, and the page's own self-check saw all `n_svg` SVG of the file
/// as elements. Returns the DOM and how many SVG the self-check saw laid out.
pub fn render_checked(chrome: &str, profile: &Path, page: &Path, n_svg: usize) -> (String, usize) {
    let url = format!("file://{}", page.display());
    let (dom, log) = headless(chrome, profile, &["--dump-dom".into()], &url);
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
    let visible = attr(&dom, "data-svg-visible").unwrap_or_else(|| panic!("no visible count"));
    (dom, visible)
}
