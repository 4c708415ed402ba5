//! `lrfcal`: command-line front-end. Each subcommand lives in its own module; the math is in the
//! `lrfcal` library.

mod calibrate_cmd;
mod choice;
mod demo_cmd;
mod detect_cmd;
mod export_cmd;
mod flags;
mod fsutil;
mod import_cmd;
mod input;
mod lrf_cmd;
mod project_cmd;
mod report_cmd;
mod simulate_cmd;
mod study_cmd;
mod ui;
mod undistort_cmd;
mod validate_cmd;

use clap::{Parser, Subcommand};

/// Camera + laser range finder calibration from checkerboard views.
#[derive(Parser)]
#[command(name = "lrfcal", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// No progress and no routine notes on stderr (warnings that change the result stay).
    #[arg(short, long, global = true)]
    quiet: bool,
    /// Routine notes one by one (saturated spot pixels, unrefined corners) instead of one line per kind.
    #[arg(short, long, global = true, conflicts_with = "quiet")]
    verbose: bool,
    /// Progress as plain lines on stderr even when it is not a terminal (for logs).
    #[arg(long, global = true)]
    progress: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a Table-2 rig, calibrate it and print estimate vs truth (no input needed).
    Demo(demo_cmd::Args),
    /// Calibrate from a dataset folder (images + ranges.csv or scans/) or an observation file;
    /// --lrf 1d|2d|3d.
    Calibrate(calibrate_cmd::Args),
    /// Detect board corners and laser spots in a dataset folder -> observation file.
    Detect(detect_cmd::DetectArgs),
    /// Write simulated observations (and ground truth) for a scenario.
    Simulate(simulate_cmd::Args),
    /// Monte Carlo studies of the paper's section 5.1 against the Cramer-Rao bound.
    Study(study_cmd::Args),
    /// Self-contained HTML report of a result file.
    Report(report_cmd::Args),
    /// Export a result to OpenCV / ROS / Kalibr formats.
    Export(export_cmd::Args),
    /// Undistort images with a calibration.
    Undistort(undistort_cmd::Args),
    /// Spot pixel and 3-D point of a range reading, or the ray of a pixel.
    Project(project_cmd::Args),
    /// Hold-out validation of a calibration.
    Validate(validate_cmd::Args),
    /// Deprecated spellings `lrf calibrate|simulate|study` (now `--lrf 2d|3d` of each command).
    #[command(hide = true)]
    Lrf(lrf_cmd::Args),
    /// Import a ROS 1 / ROS 2 bag into a dataset folder (one view per still segment).
    Import(import_cmd::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    ui::init(cli.quiet, cli.verbose, cli.progress);
    let r = match cli.command {
        Command::Demo(a) => demo_cmd::run(a),
        Command::Calibrate(a) => calibrate_cmd::run(a),
        Command::Detect(a) => detect_cmd::run(a),
        Command::Simulate(a) => simulate_cmd::run(a),
        Command::Study(a) => study_cmd::run(a),
        Command::Report(a) => report_cmd::run(a),
        Command::Export(a) => export_cmd::run(a),
        Command::Undistort(a) => undistort_cmd::run(a),
        Command::Project(a) => project_cmd::run(a),
        Command::Validate(a) => validate_cmd::run(a),
        Command::Lrf(a) => lrf_cmd::run(a),
        Command::Import(a) => import_cmd::run(a),
    };
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", fsutil::error_chain(&e));
            std::process::ExitCode::from(fsutil::exit_code(&e))
        }
    }
}
