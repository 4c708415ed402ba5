//! `lrfcal lrf calibrate|simulate|study`: the spellings of the separate 2-D / 3-D subcommand,
//! kept for one release as a hidden alias. Each prints a one-line deprecation note naming the
//! new spelling and runs it: `calibrate --lrf 2d|3d`, `simulate --lrf 2d|3d`,
//! `study --lrf 2d|3d`.

use crate::choice::Lrf;
use crate::simulate_cmd::ScannerSim;
use crate::study_cmd::ScanStudyArgs;
use anyhow::Result;
use clap::Subcommand;
use std::path::PathBuf;

/// Arguments of the deprecated `lrfcal lrf`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Deprecated: `lrfcal calibrate --lrf 2d|3d`.
    Calibrate(Box<crate::calibrate_cmd::Args>),
    /// Deprecated: `lrfcal simulate --lrf 2d|3d`.
    Simulate(SimArgs),
    /// Deprecated: `lrfcal study --lrf 2d|3d`.
    Study(StudyArgs),
}

/// The old `lrf simulate` flags (its defaults: `--lrf 3d`, corner noise 0.3 px, `--out`).
#[derive(clap::Args)]
struct SimArgs {
    #[arg(long, value_enum, default_value = "3d")]
    lrf: Lrf,
    #[arg(long, default_value_t = 12)]
    views: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Corner noise (px).
    #[arg(long, default_value_t = 0.3)]
    corner_noise: f64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    scanner: ScannerSim,
}

/// The old `lrf study` flags (`-o` names the JSON file).
#[derive(clap::Args)]
struct StudyArgs {
    #[arg(long, value_enum, default_value = "3d")]
    lrf: Lrf,
    #[arg(long, default_value_t = 12)]
    views: usize,
    #[arg(long, default_value_t = 100)]
    trials: usize,
    /// JSON with the per-trial numbers.
    #[arg(short, long)]
    output: Option<PathBuf>,
    #[command(flatten)]
    scan: ScanStudyArgs,
}

/// The one-line note of an old spelling.
pub fn note(old: &str, new: &str) -> String {
    format!(
        "note: `lrfcal lrf {old}` is deprecated and goes after this release; use `lrfcal {new}`"
    )
}

pub fn run(a: Args) -> Result<()> {
    match a.cmd {
        Cmd::Calibrate(c) => {
            eprintln!("{}", note("calibrate", "calibrate --lrf 2d|3d"));
            crate::calibrate_cmd::run_scanner(&c)
        }
        Cmd::Simulate(s) => {
            eprintln!("{}", note("simulate", "simulate --lrf 2d|3d"));
            let Some(kind) = s.lrf.scanner() else {
                anyhow::bail!("--lrf 1d: use `lrfcal simulate`");
            };
            crate::simulate_cmd::simulate_scanner(
                kind,
                s.views,
                s.corner_noise,
                s.seed,
                &s.scanner,
                &s.out,
            )
        }
        Cmd::Study(s) => {
            eprintln!("{}", note("study", "study --lrf 2d|3d"));
            let Some(kind) = s.lrf.scanner() else {
                anyhow::bail!("--lrf 1d: use `lrfcal study noise|views|range-noise`");
            };
            crate::study_cmd::run_scanner(kind, s.views, s.trials, &s.scan, s.output.as_deref())
        }
    }
}
