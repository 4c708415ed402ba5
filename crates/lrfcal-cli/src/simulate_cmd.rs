//! `lrfcal simulate`: point-level observations + ground truth for a scenario.

use crate::fsutil::write_atomic;
use anyhow::{Context, Result};
use lrfcal::sim::{Noise, Rig};
use std::path::PathBuf;

use crate::detect_cmd::ScenarioArg;

/// Arguments of `lrfcal simulate`.
#[derive(clap::Args)]
pub struct Args {
    #[arg(long, value_enum, default_value = "table2")]
    pub scenario: ScenarioArg,
    /// Number of views.
    #[arg(long, default_value_t = 12)]
    pub views: usize,
    /// Corner noise (px).
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.5)]
    pub corner_noise: f64,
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
    #[arg(short, long)]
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
}

pub fn run(a: Args) -> Result<()> {
    for (n, v) in [
        ("--corner-noise", a.corner_noise),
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
    let rig = Rig::scenario(a.scenario.into());
    let (obs, truth) = rig
        .simulate(
            a.views,
            Noise::new(a.corner_noise, a.spot_noise, a.range_noise),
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
