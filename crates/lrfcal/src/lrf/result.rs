//! The scanner result file: [`LrfCalibration`], its options and parts.

use super::*;
use crate::calib::ResultKind;

/// Result format version of [`LrfCalibration`] (the one of [`crate::Calibration`]).
pub const FORMAT_VERSION: u32 = crate::calib::FORMAT_VERSION;

/// Kind of range sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum LrfKind {
    /// A 2-D scanner: every scan point in its `z = 0` scan plane.
    #[serde(rename = "2d")]
    TwoD,
    /// A 3-D scanner (multi-beam LiDAR, depth sensor).
    #[serde(rename = "3d")]
    ThreeD,
}

impl LrfKind {
    /// `2d` or `3d` (the spelling of [`LaserKind`]).
    pub fn as_str(self) -> &'static str {
        LaserKind::from(self).as_str()
    }
}

impl From<LrfKind> for LaserKind {
    fn from(k: LrfKind) -> Self {
        match k {
            LrfKind::TwoD => LaserKind::TwoD,
            LrfKind::ThreeD => LaserKind::ThreeD,
        }
    }
}

impl TryFrom<LaserKind> for LrfKind {
    type Error = Error;
    /// The scanner kind of a result's laser; a 1-D beam is not a scanner.
    fn try_from(k: LaserKind) -> Result<Self> {
        match k {
            LaserKind::TwoD => Ok(LrfKind::TwoD),
            LaserKind::ThreeD => Ok(LrfKind::ThreeD),
            LaserKind::OneD => Err(Error::Invalid(
                "a 1-D (single-beam) result is not a 2-D / 3-D scanner result".into(),
            )),
        }
    }
}

/// Options of [`calibrate_scans`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrfOptions {
    /// `None`: 2-D if every scan point has `z = 0`, else 3-D.
    pub kind: Option<LrfKind>,
    /// Camera model, camera-only calibration options and the options both stages share: outlier
    /// rejection ([`Options::reject_outliers`]: outlier scan points (> 4 robust sigma) and
    /// inconsistent views too) and the iteration limit ([`Options::max_iter`]).
    pub camera: Options,
    /// Scan noise (mm, 1 sigma). `None`: estimated from the residuals.
    pub sigma_scan_mm: Option<f64>,
    /// Prior scan noise used by the segmentation thresholds (mm).
    pub sigma_prior_mm: f64,
    /// How scan noise enters the residual (along the ray by default).
    pub noise: NoiseModel,
    /// Only points inside this region are considered.
    pub region: Region,
    /// Physical board size `[long, short]` (mm) for the size gate; default: up to twice the
    /// printed pattern plus 100 mm.
    pub board_size_mm: Option<[f64; 2]>,
    /// 3-D region growing neighbour distance (mm); default `0.3 x` the pattern's short side,
    /// within 40..150 mm.
    pub cluster_mm: Option<f64>,
    /// Board points are taken this far inside the printed pattern's outer edge (mm).
    pub edge_guard_mm: f64,
    /// Board points per view entering the refinement (evenly subsampled above this).
    pub max_points_per_view: usize,
    /// Refine the camera jointly with the laser (else the camera-only result is held fixed).
    pub joint: bool,
    /// Largest distance between the camera and the laser (mm): a board candidate must be about
    /// as far from the laser as the board is from the camera, within this plus the board's size.
    pub max_sensor_offset_mm: f64,
    /// Write a result even when a direction of the extrinsic is not determined (its `status` is
    /// then `"degenerate"`); by default that is [`Error::Undetermined`].
    #[serde(default)]
    pub allow_degenerate: bool,
    /// Optional hints restricting the board choice (`--board-region`, `--initial-extrinsic`;
    /// [`super::hints`]).
    #[serde(default)]
    pub hints: super::hints::Hints,
}

impl Default for LrfOptions {
    fn default() -> Self {
        Self {
            kind: None,
            camera: Options::default(),
            sigma_scan_mm: None,
            sigma_prior_mm: 10.0,
            noise: NoiseModel::Range,
            region: Region::default(),
            board_size_mm: None,
            cluster_mm: None,
            edge_guard_mm: 15.0,
            max_points_per_view: 3000,
            joint: true,
            max_sensor_offset_mm: 500.0,
            allow_degenerate: false,
            hints: super::hints::Hints::default(),
        }
    }
}

/// Laser part of the result: the same keys as the 1-D [`LaserResult`] (`kind` is `"2d"` /
/// `"3d"`, `origin = translation`, `direction` = the laser's z axis in the camera frame, i.e. the
/// scan-plane normal of a 2-D scanner) plus the extrinsic's uncertainty.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrfLaser {
    /// The keys every laser result has (flattened into `laser`).
    #[serde(flatten)]
    pub base: LaserResult,
    /// 1 sigma of the rotation about the camera's x, y, z axes (deg).
    pub rotation_std_deg: [f64; 3],
    /// 1 sigma of the translation (mm).
    pub translation_std_mm: [f64; 3],
    /// 6x6 covariance of `(rotation vector (rad, camera axes), translation (mm))`.
    pub covariance: Vec<Vec<f64>>,
}

/// Residual metrics of a scanner result and the noise levels used as weights.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct LrfMetrics {
    /// RMS corner reprojection error over the used views (px).
    pub reprojection_rms_px: f64,
    /// Median point-to-plane distance of the board points to the camera's board planes (mm).
    pub point_plane_median_mm: f64,
    /// RMS of the same distances (mm).
    pub point_plane_rms_mm: f64,
    /// Corner noise used as weight (px).
    pub sigma_corner_px: f64,
    /// Scan noise used as weight (mm; estimated unless [`LrfOptions::sigma_scan_mm`] is given).
    pub sigma_scan_mm: f64,
    /// Levenberg-Marquardt iterations of the joint refinement.
    pub iterations: usize,
    /// Board points in the final refinement over all views (after the subsampling and the
    /// outlier rejection; the per-view [`LrfViewResult::n_board_points`] count before both).
    pub n_board_points: usize,
    /// Board points rejected as outliers, over all views.
    pub n_outlier_points: usize,
    /// RMS point-to-plane distance of the closed-form estimate (mm).
    pub closed_form_rms_mm: f64,
}

/// Per-view outcome of a scanner result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrfViewResult {
    /// Name, use, corners and pose (the fields of every laser kind).
    #[serde(flatten)]
    pub base: ViewBase,
    /// Scan points of the view (after the region filter).
    pub n_scan_points: usize,
    /// Board-sized pieces (candidates) the segmentation found in the scan.
    pub n_candidates: usize,
    /// Board points of the chosen piece inside the printed pattern, before the subsampling to
    /// [`LrfOptions::max_points_per_view`] and the outlier rejection.
    pub n_board_points: usize,
    /// 3-D ring-structured scans: rings (beams) with >= 3 board points used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_rings: Option<usize>,
    /// 3-D ring-structured scans: rings that should give >= 3 points inside the printed pattern
    /// at the calibrated geometry ([`super::coverage`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rings_expected: Option<usize>,
    /// Those of them that gave fewer than 3 board points (a ring the board's black squares
    /// absorbed, cut by the stand or the edge guard, or taken as outliers).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rings_missed: Vec<super::coverage::RingCrossing>,
    /// Board points rejected as outliers (> 4 robust sigma).
    pub n_outliers: usize,
    /// Median point-to-plane distance of the view's board points (mm).
    pub point_plane_median_mm: Option<f64>,
    /// RMS of the same distances (mm).
    pub point_plane_rms_mm: Option<f64>,
    /// Indices (into the view's `scan_points`) of the board points used.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub board_point_indices: Vec<usize>,
}

crate::calib::view_base!(LrfViewResult);

/// The parts of a 2-D / 3-D scanner result in the one [`crate::Calibration`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScanParts;

impl ResultKind for ScanParts {
    type Laser = LrfLaser;
    type Metrics = LrfMetrics;
    type View = LrfViewResult;
    type Extra = ScanExtra;
}

/// Top-level fields of a scanner result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScanExtra {
    /// With `status` `"degenerate"` (only with [`LrfOptions::allow_degenerate`]): the directions
    /// of the extrinsic the views do not determine (their std is meaningless).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub undetermined: Vec<String>,
    /// The camera-only calibration the joint solve started from, for comparison.
    pub camera_only: CameraResult,
    /// Its uncertainty.
    pub camera_only_uncertainty: Uncertainty,
}

/// The result file of a 2-D / 3-D calibration: the one [`crate::Calibration`] with the scanner's
/// parts; `covariance` holds the 18 globals of [`super::problem`] (camera 10 as
/// `calib::PARAM_NAMES[..10]`, extrinsic CGR increment 3, translation 3, range model 2).
pub type LrfCalibration = crate::Calibration<ScanParts>;

pub(super) use crate::calib::status_ok;

impl LrfCalibration {
    /// Laser-to-camera pose.
    pub fn extrinsic(&self) -> Pose {
        Pose {
            r: Matrix3::from_fn(|i, j| self.laser.base.rotation[i][j]),
            t: Vector3::from(self.laser.base.translation),
        }
    }
}

pub(super) use crate::stats::median_owned as median;
