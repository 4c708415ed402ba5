//! `lrfcal report`: self-contained HTML report of a result file ([`lrfcal::report::render_html`]
//! for a 1-D result, [`lrfcal::report::render_lrf_html`] for a 2-D / 3-D scanner result, told
//! apart by `laser.kind`).

use crate::fsutil::{read_json, write_atomic};
use anyhow::{bail, Context, Result};
use std::path::PathBuf;

/// Arguments of `lrfcal report`.
#[derive(clap::Args)]
pub struct Args {
    /// Result file of `lrfcal calibrate` (1-D, 2-D or 3-D).
    pub result: PathBuf,
    /// Output HTML file.
    #[arg(short, long, default_value = "report.html")]
    pub output: PathBuf,
    /// The observation file the result came from (adds rejected views' corners to the coverage;
    /// for a 2-D/3-D result, with the scans of --scans or its own folder, the board points).
    #[arg(long)]
    pub obs: Option<PathBuf>,
    /// 2-D/3-D result: the dataset folder it came from (images/, scans/): the report shows the
    /// scan points taken as board points in every view and their residuals.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// 2-D/3-D result with --obs: folder holding scans/ (default: the observation file's folder).
    #[arg(long)]
    pub scans: Option<PathBuf>,
    /// Unit of the scan files (default: board.toml `scan_unit`, else guessed per file).
    #[arg(long, value_enum)]
    pub scan_unit: Option<crate::choice::Choice<lrfcal::lrf::io::Unit>>,
    /// Kind of LRF the result must be of (default: read from its `laser.kind`).
    #[arg(long, value_enum)]
    pub lrf: Option<crate::choice::Lrf>,
}

/// `laser.kind` of a result file: `"2d"` / `"3d"` for a scanner result.
fn scanner_kind(v: &serde_json::Value) -> Option<&str> {
    v.get("laser")?
        .get("kind")?
        .as_str()
        .filter(|k| *k == "2d" || *k == "3d")
}

pub fn run(a: Args) -> Result<()> {
    let text = std::fs::read_to_string(&a.result)
        .with_context(|| format!("cannot read result file {}", a.result.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not JSON (expected an lrfcal result file)",
            a.result.display()
        )
    })?;
    let kind = scanner_kind(&v);
    if let Some(want) = a.lrf {
        let got = kind.unwrap_or("1d");
        let want = want.name();
        anyhow::ensure!(
            got == want,
            "{} is a {got} result, not --lrf {want}",
            a.result.display()
        );
    }
    if kind.is_some() {
        return run_scanner(&a, v);
    }
    let cal = crate::project_cmd::load_result(&a.result)?;
    let obs: Option<lrfcal::Observations> = match &a.obs {
        Some(p) => Some(read_json(p, "observation")?),
        None => None,
    };
    if let Some(o) = &obs {
        check_size(o.image_size, cal.camera.image_size)?;
    }
    let html = lrfcal::report::render_html(&cal, obs.as_ref());
    write_atomic(&a.output, html.as_bytes())?;
    eprintln!("report written to {}", a.output.display());
    Ok(())
}

fn check_size(o: [u32; 2], c: [u32; 2]) -> Result<()> {
    if o != c {
        bail!(
            "observations are {}x{} but the result is for {}x{}: not the same data",
            o[0],
            o[1],
            c[0],
            c[1]
        );
    }
    Ok(())
}

fn run_scanner(a: &Args, v: serde_json::Value) -> Result<()> {
    let fv = lrfcal::lrf::FORMAT_VERSION as u64;
    match v.get("format_version").and_then(|x| x.as_u64()) {
        Some(n) if n == fv => {}
        n => bail!(
            "{} is a 2-D/3-D result of format {}; this lrfcal {} reads format {fv}: re-run `lrfcal calibrate --lrf 2d|3d` with this version",
            a.result.display(),
            n.map(|n| n.to_string()).unwrap_or_else(|| "(none)".into()),
            env!("CARGO_PKG_VERSION")
        ),
    }
    let cal: lrfcal::lrf::LrfCalibration = serde_json::from_value(v).with_context(|| {
        format!(
            "{} is not a complete 2-D/3-D lrfcal result file (format {fv})",
            a.result.display()
        )
    })?;
    let obs = match (&a.obs, &a.dataset) {
        // a dataset folder: only its scans are needed (named after the result's views), the
        // images are not detected again
        (None, Some(d)) => {
            let mut obs = lrfcal::Observations {
                image_size: cal.camera.image_size,
                board: cal.board,
                views: cal
                    .views
                    .iter()
                    .map(|v| lrfcal::obs::View {
                        name: v.name.clone(),
                        corners: vec![],
                        laser_px: None,
                        range_mm: None,
                        laser_px_cov: None,
                        scan_points: vec![],
                    })
                    .collect(),
            };
            let unit = a.scan_unit.map(|u| u.0);
            for w in lrfcal::lrf::dataset::attach_scans(&mut obs, d, unit).warnings {
                eprintln!("warning: {w}");
            }
            Some(obs)
        }
        (Some(o), _) => Some(crate::input::with_scans(
            crate::input::Source {
                dataset: None,
                observations: Some(o),
            },
            a.scans.as_deref(),
            a.scan_unit.map(|u| u.0),
        )?),
        (None, None) => None,
    };
    if let Some(o) = &obs {
        check_size(o.image_size, cal.camera.image_size)?;
        let missing: Vec<&str> = cal
            .views
            .iter()
            .filter(|r| !o.views.iter().any(|v| v.name == r.name))
            .map(|r| r.name.as_str())
            .collect();
        if !missing.is_empty() {
            eprintln!(
                "warning: {} of the result's views are not in the observations ({}): their scans are not shown",
                missing.len(),
                missing.join(", ")
            );
        }
    }
    let html = crate::input::scanner_html(&cal, obs.as_ref(), a.dataset.as_deref());
    write_atomic(&a.output, html.as_bytes())?;
    eprintln!("report written to {}", a.output.display());
    Ok(())
}
