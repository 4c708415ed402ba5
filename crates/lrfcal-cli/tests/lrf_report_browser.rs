//! The 2-D / 3-D report made by the CLI: `simulate --lrf 2d|3d` -> `calibrate --lrf 2d|3d --report` and
//! `report RESULT --obs OBS` / `--dataset DIR` give the same page with every section; opened in headless Chromium it
//! renders (every plot SVG parsed and laid out, no JavaScript error). The browser part skips (with
//! a message) when Chromium is not installed; `.ci/run` installs Debian's.

mod browser;
use browser::*;
use std::path::Path;
fn html_cal(d: &Path) -> String {
    std::fs::read_to_string(d.join("report.html")).unwrap()
}

fn lrf_report(kind: &str) {
    let d = tmpdir(&format!("lrf-report-{kind}"));
    let ds = |p: &str| d.join(p).to_string_lossy().into_owned();
    run_ok(&[
        "simulate",
        "--lrf",
        kind,
        "--views",
        "8",
        "--seed",
        "2",
        "--out",
        &ds("sim"),
    ]);
    // the top-level calibrate dispatches to the scanner calibration and writes the report
    run_ok(&[
        "calibrate",
        "--observations",
        &ds("sim/observations.json"),
        "--lrf",
        kind,
        "-o",
        &ds("result.json"),
        "--report",
        &ds("report.html"),
    ]);
    run_ok(&[
        "report",
        &ds("result.json"),
        "-o",
        &ds("report2.html"),
        "--obs",
        &ds("sim/observations.json"),
    ]);
    run_ok(&["report", &ds("result.json"), "-o", &ds("report3.html")]);
    // a dataset folder: its scans/ beside the result's view names, no image detection
    run_ok(&[
        "report",
        &ds("result.json"),
        "-o",
        &ds("report4.html"),
        "--dataset",
        &ds("sim"),
    ]);
    let html4 = std::fs::read_to_string(d.join("report4.html")).unwrap();
    assert_eq!(html4, html_cal(&d), "report --dataset gives the same page");
    let html = std::fs::read_to_string(d.join("report.html")).unwrap();
    let html2 = std::fs::read_to_string(d.join("report2.html")).unwrap();
    let html3 = std::fs::read_to_string(d.join("report3.html")).unwrap();
    assert_eq!(
        html, html2,
        "calibrate --report and report --obs give the same page"
    );
    let cal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("result.json")).unwrap()).unwrap();
    assert_eq!(cal["laser"]["kind"], kind);
    let n_views = cal["views"].as_array().unwrap().len();
    let n_fig = html.matches("<figure class=\"plot\"").count();
    assert_eq!(
        n_fig,
        2 + n_views,
        "bars, scatter and one scan plot per view"
    );
    assert!(html.contains(&format!("laser.kind = {kind}")));
    assert!(!html.contains("class=\"plot-error\""));
    assert!(html3.contains("id=\"no-scans\""));
    let n_svg = html.matches("<svg").count();

    let Some(chrome) = chromium() else {
        eprintln!("skipping the browser part: chromium not found (install Debian's chromium, as .ci/run does)");
        let _ = std::fs::remove_dir_all(&d);
        return;
    };
    let (_, visible) = render_checked(&chrome, &d.join("profile"), &d.join("report.html"), n_svg);
    assert_eq!(visible, n_svg, "every plot laid out");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn lrf_2d_report_from_the_cli_renders() {
    lrf_report("2d");
}

#[test]
fn lrf_3d_report_from_the_cli_renders() {
    lrf_report("3d");
}
