//! `lrfcal simulate`: point-level observations + ground truth for a scenario: a single beam
//! (`--lrf 1d`, the default; `--render` draws the images too) or a 2-D / 3-D scanner
//! (`--lrf 2d|3d`: observations.json, scans/*.csv|xyz, truth.json).

use crate::choice::{Choice, Lrf};
use crate::fsutil::write_atomic;
use anyhow::{Context, Result};
use lrfcal::lrf::LrfKind;
use lrfcal::settings::{ScannerModel, ScannerSpec};
use lrfcal::sim::{Noise, Rig, Scenario};
use std::path::PathBuf;

/// Arguments of `lrfcal simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// Kind of LRF: 1d (a single beam), 2d (line scanner), 3d (LiDAR).
    #[arg(long, value_enum, default_value = "1d")]
    pub lrf: Lrf,
    /// Rig of a single beam (--lrf 1d).
    #[arg(long, value_enum, default_value = "table2")]
    pub scenario: Choice<Scenario>,
    /// Number of views.
    #[arg(long, default_value_t = 12)]
    pub views: usize,
    /// Corner noise (px; default 0.5, 0.3 for --lrf 2d|3d).
    #[arg(allow_negative_numbers = true, long)]
    pub corner_noise: Option<f64>,
    /// Spot noise (px).
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.5)]
    pub spot_noise: f64,
    /// Range noise (mm).
    #[arg(allow_negative_numbers = true, long, default_value_t = 1.0)]
    pub range_noise: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Beam invisible to the camera (no spot pixels).
    #[arg(long)]
    pub invisible: bool,
    /// Output folder: observations.json and truth.json (with --render: a dataset folder).
    #[arg(short, long, alias = "out")]
    pub output: PathBuf,
    /// Render images: write a complete DATASET folder (images/, ranges.csv, board.toml, truth.json).
    #[arg(long)]
    pub render: bool,
    /// Rendered images: Gaussian blur sigma (px).
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.6)]
    pub blur: f64,
    /// Rendered images: sensor noise sigma (8-bit levels).
    #[arg(allow_negative_numbers = true, long, default_value_t = 2.0)]
    pub image_noise: f64,
    /// Rendered images: vignetting (relative darkening in the corners).
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.3)]
    pub vignetting: f64,
    /// Rendered images: laser spot sigma on the board (mm).
    #[arg(allow_negative_numbers = true, long, default_value_t = 1.5)]
    pub spot_sigma: f64,
    /// Rendered images: laser spot peak relative to the ambient light.
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.8)]
    pub spot_peak: f64,
    #[command(flatten)]
    pub scanner: ScannerSim,
}

/// The simulated scanner of `--lrf 2d|3d`.
#[derive(clap::Args, Clone)]
#[command(next_help_heading = "2-D / 3-D scanner (--lrf 2d|3d)")]
pub struct ScannerSim {
    /// Scan range noise (mm).
    #[arg(long, default_value_t = 10.0)]
    pub scan_noise: f64,
    /// Angular step of the scanner (deg).
    #[arg(long)]
    pub step_deg: Option<f64>,
    /// Scanner model (default: a 270-degree 2-D scanner for --lrf 2d, a 16-beam LiDAR for 3d).
    #[arg(long, value_enum)]
    pub scanner: Option<Choice<ScannerModel>>,
    /// A cluttered room (tables, boxes, a second board-sized panel, the board on a stand, any
    /// roll incl. diamonds) instead of an empty one.
    #[arg(long)]
    pub clutter: bool,
    /// Every board vertical (the degenerate set of a horizontal 2-D scanner).
    #[arg(long)]
    pub vertical_boards: bool,
}

pub fn run(a: Args) -> Result<()> {
    if let Some(kind) = a.lrf.scanner() {
        let corner_noise = a.corner_noise.unwrap_or(0.3);
        return simulate_scanner(kind, a.views, corner_noise, a.seed, &a.scanner, &a.output);
    }
    let corner_noise = a.corner_noise.unwrap_or(0.5);
    for (n, v) in [
        ("--corner-noise", corner_noise),
        ("--spot-noise", a.spot_noise),
        ("--range-noise", a.range_noise),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            anyhow::bail!("{n} {v} must be a non-negative number");
        }
    }
    if a.views < 1 || a.views > 10_000 {
        anyhow::bail!("--views {} must be between 1 and 10000", a.views);
    }
    if a.render {
        use crate::detect_cmd::{run_render, RenderArgs};
        return run_render(RenderArgs {
            out: a.output,
            scenario: a.scenario,
            views: a.views,
            seed: a.seed,
            blur: a.blur,
            noise: a.image_noise,
            vignetting: a.vignetting,
            range_noise: a.range_noise,
            spot_sigma: a.spot_sigma,
            spot_peak: a.spot_peak,
            invisible: a.invisible,
        });
    }
    let rig = Rig::scenario(a.scenario.0);
    let (obs, truth) = rig
        .simulate(
            a.views,
            Noise::new(corner_noise, a.spot_noise, a.range_noise),
            a.seed,
            a.invisible,
        )
        .context("could not place the boards for this scenario")?;
    write_atomic(
        &a.output.join("observations.json"),
        serde_json::to_string_pretty(&obs)?.as_bytes(),
    )?;
    write_atomic(
        &a.output.join("truth.json"),
        serde_json::to_string_pretty(&truth)?.as_bytes(),
    )?;
    println!(
        "wrote {} views to {}/observations.json (+ truth.json)",
        obs.views.len(),
        a.output.display()
    );
    Ok(())
}

impl ScannerSim {
    /// The simulated scanner of these flags (checked by [`ScannerSpec::rig`]).
    pub fn spec(&self, kind: LrfKind) -> ScannerSpec {
        ScannerSpec {
            model: self.scanner.map(|m| m.0),
            step_deg: self.step_deg,
            clutter: self.clutter,
            vertical_boards: self.vertical_boards,
            ..ScannerSpec::of_kind(kind, self.scan_noise)
        }
    }
}

/// `simulate --lrf 2d|3d`: observations.json (corners), scans/NAME.csv (2-D) or .xyz (3-D),
/// truth.json.
pub fn simulate_scanner(
    kind: LrfKind,
    views: usize,
    corner_noise: f64,
    seed: u64,
    scanner: &ScannerSim,
    out: &std::path::Path,
) -> Result<()> {
    let rig = scanner
        .spec(kind)
        .rig()
        .map_err(|e| anyhow::anyhow!(e.flag()))?;
    let (mut obs, truth) = rig
        .simulate(views, corner_noise, seed)
        .context("could not place the boards")?;
    std::fs::create_dir_all(out.join("scans"))?;
    for (path, bytes) in lrfcal::export::take_scan_files(&mut obs, kind) {
        write_atomic(&out.join(path), &bytes)?;
    }
    write_atomic(
        &out.join("observations.json"),
        serde_json::to_string_pretty(&obs)?.as_bytes(),
    )?;
    write_atomic(
        &out.join("truth.json"),
        serde_json::to_string_pretty(&truth)?.as_bytes(),
    )?;
    println!(
        "wrote {} views to {} (observations.json, scans/, truth.json)",
        obs.views.len(),
        out.display()
    );
    Ok(())
}
