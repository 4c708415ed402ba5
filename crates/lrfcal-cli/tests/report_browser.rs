//! Opens a report made by the CLI (simulate -> calibrate -> report) in headless Chromium and checks
//! that it renders: no plot error markers, no JavaScript errors, every plot SVG parsed and laid
//! out. Skips (with a message) when Chromium is not installed; `.ci/run` installs Debian's.

mod browser;
use browser::*;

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
    // 8 plots before issue 13 + the standardized residuals of the laser data with their thresholds
    assert_eq!(n_fig, 9);
    assert!(!html.contains("class=\"plot-error\""));

    let url = format!("file://{}", d.join("report.html").display());
    let (_, visible) = render_checked(&chrome, &d.join("profile"), &d.join("report.html"), n_svg);
    assert_eq!(visible, 9, "8 plots + one angle of the 3-D view laid out");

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
