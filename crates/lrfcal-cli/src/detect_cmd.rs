//! `lrfcal detect` and `lrfcal simulate --render`: argument structs and runners (the lead wires
//! them into main.rs).

use crate::choice::{Choice, Lrf};
use anyhow::{Context, Result};
use clap::Args;
use lrfcal::calib::LaserMode;
use lrfcal::detect::{detect_dataset, DetectOptions, SpotColor, SpotParams};
use lrfcal::io::{write_observations, Dataset};
use lrfcal::sim::render::{render_dataset, DatasetOptions, RenderOptions, SpotStyle};
use lrfcal::sim::{Rig, Scenario};
use std::path::PathBuf;

/// `lrfcal detect DATASET`: corners and laser spots of every image -> observations.json.
#[derive(Args, Debug, Clone)]
pub struct DetectArgs {
    /// Dataset folder (board.toml, ranges.csv, images/).
    pub dataset: PathBuf,
    /// Output observation file.
    #[arg(short, long, default_value = "observations.json")]
    pub out: PathBuf,
    /// Laser spot: visible (expected in every view), invisible (not searched) or auto.
    #[arg(long, value_enum, default_value = "auto")]
    pub laser: Choice<LaserMode>,
    /// Laser colour: red / green (searched in that channel), ir (near-infrared: the luminance;
    /// mono cameras are always searched in gray) or auto (red and green).
    #[arg(long, value_enum, default_value = "auto")]
    pub spot_color: Choice<SpotColor>,
    /// False-alarm rate per image of `--laser auto`: a spot is reported when its test against
    /// "no spot" passes at this rate.
    #[arg(long, default_value_t = 1e-4)]
    pub false_alarm: f64,
    /// Write overlay images (corners red +, corner 0 circled, spot green x) into this folder.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// Do not retry on upscaled / contrast-enhanced copies.
    #[arg(long)]
    pub no_retry: bool,
    /// Worker threads (default: all cores).
    #[arg(short = 'j', long)]
    pub threads: Option<usize>,
    /// Kind of LRF: 1d (spot + ranges.csv), or 2d / 3d: no spot searched, and the scans of
    /// DATASET/scans/ written into the observation file with the corners (default: 2d/3d when
    /// the folder has scans/).
    #[arg(long, value_enum)]
    pub lrf: Option<Lrf>,
    /// Unit of the scan files (default: board.toml `scan_unit`, else guessed per file).
    #[arg(long, value_enum)]
    pub scan_unit: Option<Choice<lrfcal::lrf::io::Unit>>,
}

/// `lrfcal simulate --render OUT`: a rendered dataset folder with truth.json.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// Output dataset folder.
    pub out: PathBuf,
    /// Rig.
    #[arg(long, value_enum, default_value = "table2")]
    pub scenario: Choice<Scenario>,
    /// Number of views.
    #[arg(short = 'n', long, default_value_t = 12)]
    pub views: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Gaussian blur sigma, px.
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.6)]
    pub blur: f64,
    /// Sensor noise sigma, 8-bit levels.
    #[arg(allow_negative_numbers = true, long, default_value_t = 2.0)]
    pub noise: f64,
    /// Vignetting: relative darkening in the image corners.
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.3)]
    pub vignetting: f64,
    /// Range noise sigma, mm.
    #[arg(allow_negative_numbers = true, long, default_value_t = 1.0)]
    pub range_noise: f64,
    /// Laser spot sigma on the board, mm.
    #[arg(allow_negative_numbers = true, long, default_value_t = 1.5)]
    pub spot_sigma: f64,
    /// Laser spot peak relative to the ambient light (> ~0.3 saturates on white squares).
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.8)]
    pub spot_peak: f64,
    /// Invisible beam (no spot drawn).
    #[arg(long)]
    pub invisible: bool,
}

/// Run `lrfcal detect`.
pub fn run(args: DetectArgs) -> Result<()> {
    if crate::flags::scanning(
        args.lrf,
        crate::input::Source {
            dataset: Some(&args.dataset),
            observations: None,
        },
        None,
    ) {
        return run_scanner(&args);
    }
    let ds = Dataset::open(&args.dataset)
        .with_context(|| format!("opening dataset {}", args.dataset.display()))?;
    if let Some(dir) = &args.overlay {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    if !(args.false_alarm.is_finite() && args.false_alarm > 0.0 && args.false_alarm < 1.0) {
        anyhow::bail!(
            "--false-alarm {} must be a rate in (0, 1)",
            args.false_alarm
        );
    }
    let opts = DetectOptions {
        laser: args.laser.0.into(),
        spot: SpotParams {
            color: args.spot_color.0,
            false_alarm: args.false_alarm,
            ..SpotParams::default()
        },
        retry: !args.no_retry,
        overlay_dir: args.overlay.clone(),
        keep_unrefined: false,
    };
    let n = ds.images.len();
    let quiet = crate::ui::quiet();
    let bar = crate::ui::progress(n, "detect");
    let progress = |k: usize| bar.set_position(k);
    let work = || detect_dataset(&ds, &opts, progress);
    let (obs, warnings) = match args.threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t.max(1))
            .build()
            .context("thread pool")?
            .install(work),
        None => work(),
    };
    bar.finish();
    crate::ui::print_warnings(&warnings);
    if !quiet && obs.views.iter().any(|v| v.laser_px.is_some()) {
        eprintln!("view                  spot x     spot y   sd major px");
        for v in &obs.views {
            if let Some(p) = v.laser_px {
                // the larger axis of the centre's covariance
                let sd = v.laser_px_cov.map_or("-".to_string(), |c| {
                    let (a, b, d) = (c[0][0], c[0][1], c[1][1]);
                    let l = 0.5 * (a + d) + (0.25 * (a - d).powi(2) + b * b).sqrt();
                    format!("{:.3}", l.max(0.0).sqrt())
                });
                eprintln!("{:<20} {:>9.2} {:>10.2} {:>13}", v.name, p[0], p[1], sd);
            }
        }
    }
    let boards = obs.views.iter().filter(|v| v.n_corners() > 0).count();
    let spots = obs.views.iter().filter(|v| v.laser_px.is_some()).count();
    let ranges = obs.views.iter().filter(|v| v.range_mm.is_some()).count();
    write_observations(&args.out, &obs)
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "{}: {boards} of {n} boards, {spots} laser spots, {ranges} ranges -> {}",
        args.dataset.display(),
        args.out.display()
    );
    if boards == 0 {
        anyhow::bail!(
            "no board found in any image; check board.toml (cols/rows count INNER corners)"
        );
    }
    Ok(())
}

/// `detect --lrf 2d|3d`: the corners of every image (no spot) and the scans, in one observation
/// file that `calibrate --lrf 2d|3d --observations` reads without the dataset folder.
fn run_scanner(args: &DetectArgs) -> Result<()> {
    anyhow::ensure!(
        args.lrf != Some(Lrf::OneD),
        "--lrf 1d with a scans/ folder: internal error"
    );
    let src = crate::input::Source {
        dataset: Some(&args.dataset),
        observations: None,
    };
    let obs = crate::input::with_scans(src, None, args.scan_unit.map(|u| u.0))?;
    let boards = obs.views.iter().filter(|v| v.n_corners() > 0).count();
    let scans = obs
        .views
        .iter()
        .filter(|v| !v.scan_points.is_empty())
        .count();
    write_observations(&args.out, &obs)
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "{}: {boards} of {} boards, {scans} scans -> {}",
        args.dataset.display(),
        obs.views.len(),
        args.out.display()
    );
    if boards == 0 {
        anyhow::bail!(
            "no board found in any image; check board.toml (cols/rows count INNER corners)"
        );
    }
    Ok(())
}

/// Run `lrfcal simulate --render`.
pub fn run_render(args: RenderArgs) -> Result<()> {
    for (n, v) in [
        ("--blur", args.blur),
        ("--image-noise", args.noise),
        ("--vignetting", args.vignetting),
        ("--spot-sigma", args.spot_sigma),
        ("--spot-peak", args.spot_peak),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            anyhow::bail!("{n} {v} must be a non-negative number");
        }
    }
    let rig = Rig::scenario(args.scenario.0);
    let render = RenderOptions {
        blur_px: args.blur,
        noise_sigma: args.noise,
        vignetting: args.vignetting,
        spot: (!args.invisible).then_some(SpotStyle {
            sigma_mm: args.spot_sigma,
            peak: args.spot_peak,
            ..SpotStyle::default()
        }),
        ..RenderOptions::default()
    };
    let opts = DatasetOptions {
        render,
        range_noise_mm: args.range_noise,
    };
    render_dataset(&rig, args.views, &opts, args.seed, &args.out)
        .with_context(|| format!("rendering into {}", args.out.display()))?;
    eprintln!(
        "rendered {} views into {} (truth.json beside)",
        args.views,
        args.out.display()
    );
    Ok(())
}
