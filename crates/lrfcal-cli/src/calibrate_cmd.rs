//! `lrfcal calibrate`: observations (or a dataset folder) -> result JSON + summary.

use crate::fsutil::{read_json, write_atomic};
use anyhow::{Context, Result};
use clap::ValueEnum;
use lrfcal::calib::{CenterMode, CostKind, LaserMode, ModelOptions, RangeModel};
use lrfcal::camera::ModelKind;
use lrfcal::{Observations, Options};
use std::path::PathBuf;

#[derive(Clone, Copy, ValueEnum)]
pub enum Model {
    Division,
    Brown,
}
#[derive(Clone, Copy, ValueEnum)]
pub enum Cost {
    Ml,
    Paper,
}
#[derive(Clone, Copy, ValueEnum)]
pub enum Center {
    Free,
    Tied,
}
#[derive(Clone, Copy, ValueEnum)]
pub enum Laser {
    Auto,
    Visible,
    Invisible,
}
#[derive(Clone, Copy, ValueEnum)]
pub enum RangeM {
    None,
    Offset,
    Scale,
    #[value(name = "offset+scale")]
    OffsetScale,
}

/// Options shared by every command that calibrates.
#[derive(clap::Args, Clone)]
pub struct CalibFlags {
    /// Distortion model.
    #[arg(long, value_enum, default_value = "division")]
    pub model: Model,
    /// Refinement cost: maximum likelihood or the paper's eq. 33 (gamma-weighted spot).
    #[arg(long, value_enum, default_value = "ml")]
    pub cost: Cost,
    /// Spot weight of the paper's cost.
    #[arg(long, default_value_t = 5.0)]
    pub gamma: f64,
    /// Distortion centre free or tied to the principal point.
    #[arg(long, value_enum, default_value = "free")]
    pub center: Center,
    /// Estimate the skew (fixed to 0 by default).
    #[arg(long)]
    pub skew: bool,
    /// One division coefficient instead of two.
    #[arg(long)]
    pub one_coeff: bool,
    /// Range noise in mm (weight of the range residuals).
    #[arg(long, default_value_t = 1.0)]
    pub range_sigma: f64,
    /// Huber threshold on normalised residuals (robust loss).
    #[arg(long)]
    pub huber: Option<f64>,
    /// Keep every view (no automatic outlier rejection).
    #[arg(long)]
    pub keep_outliers: bool,
    /// Is the laser spot visible in the images?
    #[arg(long, value_enum, default_value = "auto")]
    pub laser: Laser,
    /// Range model: measured = scale * true + offset.
    #[arg(long, value_enum, default_value = "none")]
    pub range_model: RangeM,
    /// Report the linear (closed-form) estimate without refinement.
    #[arg(long)]
    pub linear_only: bool,
}

impl CalibFlags {
    pub fn options(&self) -> Result<Options> {
        if !(self.range_sigma.is_finite() && self.range_sigma > 0.0) {
            anyhow::bail!("--range-sigma {} must be a positive number of mm", self.range_sigma);
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            anyhow::bail!("--gamma {} must be positive", self.gamma);
        }
        if let Some(h) = self.huber {
            if !(h.is_finite() && h > 0.0) {
                anyhow::bail!("--huber {h} must be positive");
            }
        }
        Ok(Options {
            model: ModelOptions {
                kind: match self.model {
                    Model::Division => ModelKind::Division,
                    Model::Brown => ModelKind::Brown,
                },
                estimate_skew: self.skew,
                center: match self.center {
                    Center::Free => CenterMode::Free,
                    Center::Tied => CenterMode::Tied,
                },
                two_coeffs: !self.one_coeff,
            },
            cost: match self.cost {
                Cost::Ml => CostKind::Ml,
                Cost::Paper => CostKind::Paper,
            },
            gamma: self.gamma,
            sigma_range_mm: self.range_sigma,
            huber: self.huber,
            reject_outliers: !self.keep_outliers,
            laser: match self.laser {
                Laser::Auto => LaserMode::Auto,
                Laser::Visible => LaserMode::Visible,
                Laser::Invisible => LaserMode::Invisible,
            },
            range_model: match self.range_model {
                RangeM::None => RangeModel::None,
                RangeM::Offset => RangeModel::Offset,
                RangeM::Scale => RangeModel::Scale,
                RangeM::OffsetScale => RangeModel::OffsetScale,
            },
            linear_only: self.linear_only,
            ..Options::default()
        })
    }
}

/// Arguments of `lrfcal calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder (board.toml, ranges.csv, images/).
    pub dataset: Option<PathBuf>,
    /// Observation file (instead of a dataset folder).
    #[arg(long)]
    pub observations: Option<PathBuf>,
    /// Result JSON to write.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub flags: CalibFlags,
}

pub fn load_observations(a: &Args) -> Result<Observations> {
    match (&a.observations, &a.dataset) {
        (Some(p), _) => read_json(p, "observation"),
        (None, Some(d)) => anyhow::bail!(
            "dataset folders need the image front-end ({}); pass --observations OBS.json",
            d.display()
        ),
        (None, None) => anyhow::bail!("give a DATASET folder or --observations OBS.json"),
    }
}

pub fn run(a: Args) -> Result<()> {
    let opts = a.flags.options()?;
    let obs = load_observations(&a)?;
    let cal = lrfcal::calibrate(&obs, &opts).context("calibration failed")?;
    print!("{}", cal.summary());
    if let Some(o) = &a.output {
        write_atomic(o, serde_json::to_string_pretty(&cal)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    Ok(())
}
