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
    /// Choose by an information criterion (BIC) and report the likelihood-ratio tests: among
    /// none / scale for a 1-D LRF (its offset is the origin), among all four for a scanner.
    Auto,
    None,
    Offset,
    Scale,
    #[value(name = "offset+scale")]
    OffsetScale,
    /// `auto` for a 1-D LRF, `none` for a 2-D/3-D scanner (whose selection re-runs the fit).
    #[value(name = "default", hide = true)]
    Default,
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
    #[arg(allow_negative_numbers = true, long, default_value_t = 5.0)]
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
    /// Impose the range noise (mm) instead of estimating it from the data (default: estimated by
    /// variance components; 1 mm is the prior when the ranges are too few to estimate it).
    #[arg(allow_negative_numbers = true, long)]
    pub range_sigma: Option<f64>,
    /// False-alarm rate per datum of the spot / range outlier test.
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.001)]
    pub outlier_alpha: f64,
    /// Calibrate the camera alone on purpose (laser data left out).
    #[arg(long)]
    pub camera_only: bool,
    /// Write the result even when some parameter is not determined (marked "status": "degenerate").
    #[arg(long)]
    pub allow_degenerate: bool,
    /// Huber threshold on normalised residuals (robust loss).
    #[arg(allow_negative_numbers = true, long)]
    pub huber: Option<f64>,
    /// Keep every view (no automatic outlier rejection).
    #[arg(long)]
    pub keep_outliers: bool,
    /// Is the laser spot visible in the images?
    #[arg(long, value_enum, default_value = "auto")]
    pub laser: Laser,
    /// Laser colour for the spot search (red, green, ir, auto); see `lrfcal detect`.
    #[arg(long, value_enum, default_value = "auto")]
    pub spot_color: crate::detect_cmd::SpotColorArg,
    /// Range model: measured = scale * true + offset. `auto` (the default for a 1-D LRF): a scale
    /// when the ranges determine it to 1 % and it differs from 1 by more than 2.576 std, chosen
    /// before any range is tested as an outlier; for a 2-D/3-D scanner (default none), by BIC.
    #[arg(long, value_enum, default_value = "default")]
    pub range_model: RangeM,
    /// Report the linear (closed-form) estimate without refinement.
    #[arg(long)]
    pub linear_only: bool,
}

impl CalibFlags {
    pub fn options(&self) -> Result<Options> {
        if let Some(rs) = self.range_sigma {
            if !(rs.is_finite() && rs > 0.0) {
                anyhow::bail!("--range-sigma {rs} must be a positive number of mm");
            }
        }
        if !(self.outlier_alpha > 0.0 && self.outlier_alpha < 0.5) {
            anyhow::bail!("--outlier-alpha {} must be in (0, 0.5)", self.outlier_alpha);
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
            sigma_range_mm: self.range_sigma.unwrap_or(1.0),
            estimate_range_noise: self.range_sigma.is_none(),
            outlier_alpha: self.outlier_alpha,
            range_model_auto: matches!(self.range_model, RangeM::Auto | RangeM::Default),
            camera_only: self.camera_only,
            allow_degenerate: self.allow_degenerate,
            huber: self.huber,
            reject_outliers: !self.keep_outliers,
            laser: match self.laser {
                Laser::Auto => LaserMode::Auto,
                Laser::Visible => LaserMode::Visible,
                Laser::Invisible => LaserMode::Invisible,
            },
            range_model: match self.range_model {
                RangeM::None | RangeM::Auto | RangeM::Default => RangeModel::None,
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
    /// Also write the self-contained HTML report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Also write the detected observations here (dataset input only).
    #[arg(long)]
    pub save_observations: Option<PathBuf>,
    /// Kind of LRF: 1d (a single beam, default), 2d (line scanner), 3d (LiDAR). Default: 2d/3d when
    /// the dataset folder has a scans/ folder, else 1d.
    #[arg(long, value_enum)]
    pub lrf: Option<crate::lrf_cmd::Kind>,
    #[command(flatten)]
    pub flags: CalibFlags,
    #[command(flatten)]
    pub boot: crate::validate_cmd::BootstrapArgs,
}

/// Observations from `--observations` or by detection in the dataset folder.
pub fn load_observations(a: &Args) -> Result<Observations> {
    match (&a.observations, &a.dataset) {
        (Some(p), _) => read_json(p, "observation"),
        (None, Some(d)) => detect_folder(d, a.flags.laser, a.flags.spot_color),
        (None, None) => anyhow::bail!("give a DATASET folder or --observations OBS.json"),
    }
}

/// Run the image front-end on a dataset folder, printing its warnings and what it decided about
/// the laser.
pub fn detect_folder(
    dir: &std::path::Path,
    laser: Laser,
    spot_color: crate::detect_cmd::SpotColorArg,
) -> Result<Observations> {
    use lrfcal::detect::{detect_dataset, DetectOptions, LaserMode as DetLaser};
    let ds = lrfcal::io::Dataset::open(dir)
        .with_context(|| format!("cannot open dataset {}", dir.display()))?;
    let mode = match laser {
        Laser::Auto => DetLaser::Auto,
        Laser::Visible => DetLaser::Visible,
        Laser::Invisible => DetLaser::Invisible,
    };
    let opts = DetectOptions {
        laser: mode,
        spot: lrfcal::detect::SpotParams {
            color: spot_color.into(),
            ..Default::default()
        },
        retry: true,
        overlay_dir: None,
    };
    let n = ds.images.len();
    let bar = crate::ui::progress(n, "detecting");
    let (obs, warnings) = detect_dataset(&ds, &opts, |k| bar.set_position(k));
    bar.finish();
    crate::ui::print_warnings(warnings.into_iter().map(|w| (w.view, w.message)));
    let boards = obs.views.iter().filter(|v| v.n_corners() > 0).count();
    let spots = obs.views.iter().filter(|v| v.laser_px.is_some()).count();
    eprintln!(
        "{}: board found in {boards} of {n} images, laser spot in {spots}",
        dir.display()
    );
    if matches!(laser, Laser::Auto) {
        let (visible, b, s) = lrfcal::calib::auto_laser_visible(&obs);
        eprintln!(
            "laser: {}",
            if visible {
                format!("visible (spots on {s} of {b} boards), calibrating with spot and range residuals")
            } else if s > 0 {
                format!("invisible (spots on only {s} of {b} boards: taken as reflections and ignored), calibrating from board planes and ranges")
            } else {
                "invisible (no spots found), calibrating from board planes and ranges".to_string()
            }
        );
    }
    if boards == 0 {
        anyhow::bail!(
            "no board found in any image of {}; check board.toml (cols/rows count INNER corners)",
            dir.display()
        );
    }
    // views without a board carry no information for the calibration
    let mut obs = obs;
    obs.views.retain(|v| v.n_corners() > 0);
    Ok(obs)
}

pub fn run(a: Args) -> Result<()> {
    use crate::lrf_cmd::Kind;
    let has_scans = a.dataset.as_ref().is_some_and(|d| d.join("scans").is_dir());
    let scanning = match a.lrf {
        Some(Kind::Two) | Some(Kind::Three) => true,
        Some(Kind::One) => false,
        None => has_scans,
    };
    if scanning {
        if a.save_observations.is_some() {
            eprintln!("warning: --save-observations is not available for 2-D/3-D LRFs yet");
        }
        let boot = a.boot.options();
        let ca = crate::lrf_cmd::CalArgs {
            dataset: a.dataset.clone(),
            observations: a.observations.clone(),
            scans: None,
            lrf: a.lrf,
            scan_unit: None,
            scan_sigma: None,
            region_angle: None,
            region_box: None,
            board_size: None,
            fixed_camera: false,
            output: a.output.clone(),
            report: a.report.clone(),
            flags: a.flags,
        };
        let lopts = crate::lrf_cmd::calibrate(ca)?;
        if let Some(b) = boot {
            scan_bootstrap(&a.dataset, &a.observations, &a.output, &lopts, &b)?;
        }
        return Ok(());
    }
    let opts = a.flags.options()?;
    let obs = load_observations(&a)?;
    // --range-model auto: the library chooses none / scale before testing ranges for outliers
    let mut cal = lrfcal::calibrate(&obs, &opts).context("calibration failed")?;
    let opts = Options {
        range_model: cal
            .laser
            .as_ref()
            .map_or(opts.range_model, |l| l.range_model),
        range_model_auto: false,
        ..opts
    };
    let boot = match a.boot.options() {
        Some(b) => {
            let r =
                lrfcal::validate::bootstrap(&obs, &opts, &cal, &b).context("bootstrap failed")?;
            cal.warnings.extend(
                r.warnings
                    .iter()
                    .cloned()
                    .map(lrfcal::calib::Warning::global),
            );
            Some(r)
        }
        None => None,
    };
    print!("{}", cal.summary());
    if let Some(r) = &boot {
        print!("{}", r.table());
        if let Some(o) = &a.output {
            let p = o.with_extension("bootstrap.json");
            write_atomic(&p, serde_json::to_string_pretty(r)?.as_bytes())?;
            println!("wrote {}", p.display());
        }
    }
    if let Some(o) = &a.output {
        write_atomic(o, serde_json::to_string_pretty(&cal)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    if let Some(o) = &a.save_observations {
        write_atomic(o, serde_json::to_string_pretty(&obs)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    if let Some(r) = &a.report {
        write_atomic(r, lrfcal::report::render_html(&cal, Some(&obs)).as_bytes())?;
        println!("wrote {}", r.display());
    }
    Ok(())
}

/// `--bootstrap N` for a 2-D/3-D scanner: the scans are segmented once (by a calibration of all
/// views), then each resample of the views re-runs the camera calibration, the closed-form
/// extrinsic and the joint refinement ([`lrfcal::validate::bootstrap_scans`]).
fn scan_bootstrap(
    dataset: &Option<std::path::PathBuf>,
    observations: &Option<std::path::PathBuf>,
    output: &Option<std::path::PathBuf>,
    opts: &lrfcal::lrf::LrfOptions,
    b: &lrfcal::validate::BootstrapOptions,
) -> Result<()> {
    let obs = match (observations, dataset) {
        (Some(p), _) => {
            let mut obs: Observations = crate::fsutil::read_json(p, "observation")?;
            let dir = p.parent().map(|d| d.to_path_buf()).unwrap_or_default();
            lrfcal::lrf::dataset::attach_scans(&mut obs, &dir, None);
            obs
        }
        (None, Some(d)) => {
            lrfcal::lrf::dataset::load(d, None)
                .with_context(|| format!("cannot load dataset {}", d.display()))?
                .0
        }
        (None, None) => anyhow::bail!("give a DATASET folder or --observations OBS.json"),
    };
    let base = lrfcal::lrf::calibrate_scans(&obs, opts).context("calibration failed")?;
    let (names, formal, boot, failed) =
        lrfcal::validate::bootstrap_scans(&obs, opts, &base, b).context("bootstrap failed")?;
    println!(
        "bootstrap of the extrinsic: {} resamples ({failed} failed), seed {}; board points segmented once",
        b.samples, b.seed
    );
    println!(
        "{:<12} {:>12} {:>12} {:>7}",
        "parameter", "formal std", "boot std", "ratio"
    );
    let rows = crate::validate_cmd::scan_boot_rows(&names, &formal, &boot, b.warn_ratio);
    for (k, (r, flagged, _)) in rows.iter().enumerate() {
        println!(
            "{:<12} {:>12.4} {:>12.4} {:>6.2}{}",
            names[k],
            formal[k],
            boot[k],
            r,
            if *flagged { " !" } else { "" }
        );
    }
    let any_flagged = rows.iter().any(|(_, f, _)| *f);
    let rows: Vec<_> = rows.into_iter().map(|(_, _, j)| j).collect();
    if any_flagged {
        println!(
            "warning: bootstrap and formal std of the extrinsic differ by more than {}x: quote the bootstrap",
            b.warn_ratio
        );
    }
    if let Some(o) = output {
        let p = o.with_extension("bootstrap.json");
        let j = serde_json::json!({
            "samples": b.samples, "failed": failed, "seed": b.seed, "params": rows
        });
        crate::fsutil::write_atomic(&p, serde_json::to_string_pretty(&j)?.as_bytes())?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
