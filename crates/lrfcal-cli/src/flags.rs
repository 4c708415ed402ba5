//! Flags shared by the commands that calibrate (`calibrate`, `validate`, the deprecated `lrf`
//! alias): the calibration options, the scanner options and `--bootstrap`. Every command module
//! imports from here and none from another command, so there is no import circle.

use crate::choice::{Choice, Lrf};
use anyhow::Result;
use clap::ValueEnum;
use lrfcal::calib::{CenterMode, CostKind, LaserMode, RangeModel};
use lrfcal::camera::ModelKind;
use lrfcal::detect::SpotColor;
use lrfcal::lrf::io::Unit;
use lrfcal::lrf::{LrfOptions, Region};
use lrfcal::validate::BootstrapOptions;
use lrfcal::Options;
use std::path::PathBuf;

/// `--range-model`: a fixed model, or chosen from the data (not a library type: `auto` and the
/// hidden `default` select, the others fix [`RangeModel`]).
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

impl RangeM {
    /// The fixed model (`none` while selecting).
    fn model(self) -> RangeModel {
        match self {
            RangeM::None | RangeM::Auto | RangeM::Default => RangeModel::None,
            RangeM::Offset => RangeModel::Offset,
            RangeM::Scale => RangeModel::Scale,
            RangeM::OffsetScale => RangeModel::OffsetScale,
        }
    }
}

/// Options shared by every command that calibrates.
#[derive(clap::Args, Clone)]
pub struct CalibFlags {
    /// Distortion model.
    #[arg(long, value_enum, default_value = "division")]
    pub model: Choice<ModelKind>,
    /// Refinement cost: maximum likelihood or the paper's eq. 33 (gamma-weighted spot).
    #[arg(long, value_enum, default_value = "ml")]
    pub cost: Choice<CostKind>,
    /// Spot weight of the paper's cost.
    #[arg(allow_negative_numbers = true, long, default_value_t = 5.0)]
    pub gamma: f64,
    /// Distortion centre free or tied to the principal point.
    #[arg(long, value_enum, default_value = "free")]
    pub center: Choice<CenterMode>,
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
    /// Make `--range-sigma` a prior worth N residuals instead of a fixed value: the range noise
    /// is then estimated from the data pooled with it, `(sum e^2 + N s0^2) / (r + N)`; the result
    /// file says "estimated with prior".
    #[arg(allow_negative_numbers = true, long, value_name = "N")]
    pub range_sigma_dof: Option<f64>,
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
    /// Keep every view and every scan point (no automatic outlier rejection).
    #[arg(long)]
    pub keep_outliers: bool,
    /// Is the laser spot visible in the images?
    #[arg(long, value_enum, default_value = "auto")]
    pub laser: Choice<LaserMode>,
    /// Laser colour for the spot search (red, green, ir, auto); see `lrfcal detect`.
    #[arg(long, value_enum, default_value = "auto")]
    pub spot_color: Choice<SpotColor>,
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
    /// The library's options of these flags (values checked, each error naming its flag).
    pub fn options(&self) -> Result<Options> {
        lrfcal::calib::RunSettings {
            model: self.model.0,
            cost: self.cost.0,
            gamma: self.gamma,
            center: self.center.0,
            skew: self.skew,
            one_coeff: self.one_coeff,
            range_sigma: self.range_sigma,
            range_sigma_dof: self.range_sigma_dof,
            outlier_alpha: self.outlier_alpha,
            camera_only: self.camera_only,
            allow_degenerate: self.allow_degenerate,
            huber: self.huber,
            keep_outliers: self.keep_outliers,
            laser: self.laser.0,
            range_model: self.range_model.model(),
            range_model_auto: matches!(self.range_model, RangeM::Auto | RangeM::Default),
            linear_only: self.linear_only,
        }
        .options()
        .map_err(|e| anyhow::anyhow!(e.flag()))
    }

    /// `--range-model auto` given for a scanner (a selection that re-runs the fit).
    pub fn select_range_model(&self) -> bool {
        matches!(self.range_model, RangeM::Auto)
    }
}

/// Flags of a 2-D / 3-D scanner (`--lrf 2d|3d`, or a dataset with `scans/`).
#[derive(clap::Args, Clone, Default)]
#[command(next_help_heading = "2-D / 3-D scanner (--lrf 2d|3d)")]
pub struct ScanFlags {
    /// Folder holding scans/ for --observations (default: the observation file's folder).
    #[arg(long)]
    pub scans: Option<PathBuf>,
    /// Unit of the scan files (default: board.toml `scan_unit`, else guessed per file).
    #[arg(long, value_enum)]
    pub scan_unit: Option<Choice<Unit>>,
    /// Scan noise in mm (default: estimated).
    #[arg(long)]
    pub scan_sigma: Option<f64>,
    /// Where the board is (optional hint; scanner frame, mm): a box XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX
    /// or a sphere X,Y,Z,RADIUS. Only board-sized pieces whose centre is inside may be the board.
    #[arg(long, value_delimiter = ',', num_args = 4..=6, allow_negative_numbers = true)]
    pub board_region: Option<Vec<f64>>,
    /// A rough laser-to-camera extrinsic (optional hint): RX,RY,RZ,TX,TY,TZ (rotation vector in
    /// degrees, translation in mm) or a file (an lrfcal result, or 6 / 12 / 16 numbers).
    #[arg(long, allow_hyphen_values = true)]
    pub initial_extrinsic: Option<String>,
    /// Deprecated (use --board-region): only points with bearing in FROM,TO degrees.
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 2,
        allow_negative_numbers = true
    )]
    pub region_angle: Option<Vec<f64>>,
    /// Deprecated (use --board-region): only points inside XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX (mm).
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 6,
        allow_negative_numbers = true
    )]
    pub region_box: Option<Vec<f64>>,
    /// Physical board size LONG,SHORT in mm (size gate of the board search).
    #[arg(long, value_delimiter = ',', num_args = 2)]
    pub board_size: Option<Vec<f64>>,
    /// Hold the camera at its camera-only calibration (no joint refinement).
    #[arg(long)]
    pub fixed_camera: bool,
}

impl ScanFlags {
    /// The scan files' unit, when given.
    pub fn unit(&self) -> Option<Unit> {
        self.scan_unit.map(|u| u.0)
    }

    /// The scanner options of these flags and the calibration flags.
    pub fn options(&self, flags: &CalibFlags, lrf: Option<Lrf>) -> Result<LrfOptions> {
        let kind = match lrf {
            Some(Lrf::OneD) => {
                anyhow::bail!("--lrf 1d: use `lrfcal calibrate` (single-beam LRF with ranges.csv)")
            }
            Some(k) => k.scanner(),
            None => None,
        };
        let settings = lrfcal::settings::ScanSettings {
            scan_sigma: self.scan_sigma,
            board_region: self.board_region.clone(),
            initial_extrinsic: self.initial_extrinsic.clone(),
            board_size: self.board_size.as_ref().map(|v| [v[0], v[1]]),
            fixed_camera: self.fixed_camera,
        };
        let mut o = settings
            .options(flags.options()?, kind)
            .map_err(|e| anyhow::anyhow!(e.flag()))?;
        o.region = Region {
            angle_deg: self.region_angle.as_ref().map(|v| [v[0], v[1]]),
            box_mm: self
                .region_box
                .as_ref()
                .map(|v| [v[0], v[1], v[2], v[3], v[4], v[5]]),
        };
        if self.region_angle.is_some() || self.region_box.is_some() {
            eprintln!("note: --region-angle / --region-box are deprecated (they crop the points): use --board-region (a box or a sphere, only to choose the board)");
        }
        Ok(o)
    }
}

/// `--bootstrap N` and its seed, for any command that calibrates.
#[derive(clap::Args, Clone, Debug)]
pub struct BootstrapArgs {
    /// Bootstrap over views: resample N times, re-run the whole pipeline, report the bootstrap
    /// std of every parameter beside the formal one (0: off; 200 is a good number).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub bootstrap: usize,
    /// Seed of the bootstrap resampling (results do not depend on the thread count).
    #[arg(long, default_value_t = 1)]
    pub bootstrap_seed: u64,
    /// Views drawn per resample as a multiple K of the view count, deviations scaled by
    /// sqrt(K) (1: the classical bootstrap; 2 halves the inflation of weakly determined
    /// parameters by resamples that miss the views informing them, docs/validation.md).
    #[arg(long, value_name = "K", default_value_t = 2)]
    pub bootstrap_oversample: usize,
}

impl BootstrapArgs {
    /// `None` when off ([`lrfcal::settings::BootSettings::options`]).
    pub fn options(&self) -> Result<Option<BootstrapOptions>> {
        lrfcal::settings::BootSettings {
            samples: self.bootstrap,
            seed: self.bootstrap_seed,
            oversample: self.bootstrap_oversample,
        }
        .options()
        .map_err(|e| anyhow::anyhow!(e.flag()))
    }
}

/// Where a command's observations come from (read by [`crate::input`]).
#[derive(Clone, Copy)]
pub struct Source<'a> {
    /// Dataset folder (board.toml, images/, ranges.csv and/or scans/).
    pub dataset: Option<&'a std::path::Path>,
    /// Observation file (instead of a dataset folder).
    pub observations: Option<&'a std::path::Path>,
}

/// What every calibrating command (`calibrate`, `validate`) takes: the input, the output JSON,
/// the calibration and scanner flags and `--bootstrap`.
#[derive(clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// JSON to write: the result (`calibrate`) or the validation report (`validate`).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub flags: CalibFlags,
    #[command(flatten)]
    pub scan: ScanFlags,
    #[command(flatten)]
    pub boot: BootstrapArgs,
}

/// Where a calibrating command reads its views, and which laser they hold (`calibrate`,
/// `validate`).
#[derive(clap::Args)]
pub struct InputArgs {
    /// Dataset folder (board.toml, images/, ranges.csv and/or scans/), detected first;
    /// `calibrate` also takes a ROS bag (see `lrfcal import`).
    pub dataset: Option<PathBuf>,
    /// Observation file (instead of a dataset folder).
    #[arg(long)]
    pub observations: Option<PathBuf>,
    /// Kind of LRF: 1d (a single beam), 2d (line scanner), 3d (LiDAR). Default: a scanner (2d
    /// when every scan point has z = 0, else 3d) when there are scans (DATASET/scans/, --scans,
    /// or scans/ beside the observation file), else 1d.
    #[arg(long, value_enum)]
    pub lrf: Option<Lrf>,
}

impl InputArgs {
    /// The source of the observations.
    pub fn source(&self) -> Source<'_> {
        Source {
            dataset: self.dataset.as_deref(),
            observations: self.observations.as_deref(),
        }
    }

    /// Does this run calibrate a scanner ([`scanning`])?
    pub fn scanning(&self, scan: &ScanFlags) -> bool {
        scanning(self.lrf, self.source(), scan.scans.as_deref())
    }
}

/// Does this run calibrate a scanner? `--lrf` when given, else whether there are scans: a
/// `scans/` folder in the dataset folder, `--scans`, or a `scans/` folder beside the
/// observation file.
pub fn scanning(lrf: Option<Lrf>, src: Source, scans: Option<&std::path::Path>) -> bool {
    match lrf {
        Some(k) => k != Lrf::OneD,
        None => lrfcal::settings::scans_present(src.dataset, src.observations, scans),
    }
}
