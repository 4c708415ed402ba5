//! `lrfcal export`: OpenCV / ROS / Kalibr / JSON files with the nearest Brown-family model.

use crate::fsutil::write_atomic;
use anyhow::Result;
use lrfcal::export::{export, Format, NearestModel};
use std::path::PathBuf;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum FormatArg {
    /// OpenCV FileStorage YAML (camera_matrix, distortion_coefficients).
    OpencvYaml,
    /// ROS camera_info YAML.
    Ros,
    /// Plain JSON (native model + nearest fit + extrinsic both ways).
    Json,
    /// Kalibr camchain (pinhole-radtan).
    Kalibr,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ModelArg {
    /// k1 k2 p1 p2 (Kalibr radtan).
    Radtan4,
    /// k1 k2 p1 p2 k3.
    Brown5,
    /// k1 k2 p1 p2 k3 k4 k5 k6 (OpenCV rational, ROS rational_polynomial).
    Rational,
}

/// Arguments of `lrfcal export`.
#[derive(clap::Args)]
pub struct Args {
    /// Result file of `lrfcal calibrate`.
    pub result: PathBuf,
    #[arg(long, value_enum)]
    pub format: FormatArg,
    /// Brown-family model to fit (default: brown5; radtan4 for kalibr).
    #[arg(long, value_enum)]
    pub model: Option<ModelArg>,
    /// Output file (stdout without it).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let cal = crate::project_cmd::load_result(&a.result)?;
    let format = match a.format {
        FormatArg::OpencvYaml => Format::OpencvYaml,
        FormatArg::Ros => Format::Ros,
        FormatArg::Json => Format::Json,
        FormatArg::Kalibr => Format::Kalibr,
    };
    let model = a.model.map(|m| match m {
        ModelArg::Radtan4 => NearestModel::Radtan4,
        ModelArg::Brown5 => NearestModel::Brown5,
        ModelArg::Rational => NearestModel::Rational8,
    });
    let (text, fit) = export(&cal, format, model)?;
    match &a.output {
        Some(p) => {
            write_atomic(p, text.as_bytes())?;
            println!("{}", fit.quality_line());
            println!("written to {}", p.display());
        }
        None => {
            print!("{text}");
            eprintln!("{}", fit.quality_line());
        }
    }
    if cal.laser.is_some() {
        eprintln!("laser extrinsic written as laser-to-camera: X_camera = R * X_laser + t");
    }
    if fit.max_error_px > 1.0 && model != Some(NearestModel::Rational8) && format != Format::Kalibr
    {
        eprintln!("note: max fit error above 1 px; --model rational may fit better");
    }
    Ok(())
}
