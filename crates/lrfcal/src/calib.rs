//! The calibration pipeline: validate observations -> linear estimate ([`crate::init`]) -> joint
//! refinement ([`crate::refine`]) with noise re-estimation and outlier rejection -> covariance ->
//! [`Calibration`] (the result file).

use crate::camera::{Brown, Camera, Distortion, Division, Intrinsics, ModelKind};
use crate::error::{Error, Result};
use crate::geometry::{Pose, PoseRecord};
use crate::init::{linear_estimate_with_noise, LinearEstimate};
use crate::laser::Beam;
use crate::obs::Observations;
use crate::refine::lm::{covariance, minimize_with, Normal, Problem, Settings};
use crate::refine::model::*;
use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Result file format version.
pub const FORMAT_VERSION: u32 = 1;

/// Where the distortion centre comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CenterMode {
    /// Estimated (default).
    #[default]
    Free,
    /// Tied to the principal point.
    Tied,
}

/// Camera model choices.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelOptions {
    pub kind: ModelKind,
    pub estimate_skew: bool,
    pub center: CenterMode,
    /// Two division coefficients (default) or one.
    pub two_coeffs: bool,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            kind: ModelKind::Division,
            estimate_skew: false,
            center: CenterMode::Free,
            two_coeffs: true,
        }
    }
}

/// The cost of the refinement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CostKind {
    /// Maximum likelihood: residuals weighted by the noise of each kind (default).
    #[default]
    Ml,
    /// Paper eq. 33: corners weight 1, spot weight gamma, ranges weight 1 per mm.
    Paper,
}

/// How the laser is seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LaserMode {
    /// Visible when at least 2 views have a spot pixel.
    #[default]
    Auto,
    Visible,
    Invisible,
}

/// Range model `measured = scale * true + offset`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RangeModel {
    #[default]
    None,
    Offset,
    Scale,
    OffsetScale,
}

impl RangeModel {
    /// `measured = scale * true + offset` with the estimated terms and their std; a term the
    /// model holds fixed is said to be fixed (never printed as "+- 0.000").
    pub fn describe(
        self,
        scale: f64,
        scale_std: f64,
        offset_mm: f64,
        offset_std_mm: f64,
    ) -> String {
        let sc = format!("scale {scale:.5} +- {scale_std:.5}");
        let of = format!("offset {offset_mm:.2} +- {offset_std_mm:.2} mm");
        match self {
            RangeModel::None => "none (scale 1 and offset 0, fixed)".into(),
            RangeModel::Offset => format!("offset: {of} (scale fixed at 1)"),
            RangeModel::Scale => format!("scale: {sc} (offset fixed at 0)"),
            RangeModel::OffsetScale => format!("offset+scale: {sc}, {of}"),
        }
    }
}

/// Calibration options.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Options {
    pub model: ModelOptions,
    pub cost: CostKind,
    /// Spot weight of the paper's cost (eq. 33).
    pub gamma: f64,
    /// Range noise (mm). With [`Options::estimate_range_noise`] (default) the prior, used only
    /// when the ranges have too little redundancy to estimate their noise (see
    /// [`crate::refine::robust`]); otherwise the fixed value the user imposes.
    pub sigma_range_mm: f64,
    /// Estimate the range noise from the data by variance components (default); `false`: the
    /// user imposes `sigma_range_mm` (`--range-sigma`).
    #[serde(default = "yes")]
    pub estimate_range_noise: bool,
    /// False-alarm rate per datum of the outlier test of spots and ranges (default 0.1 %).
    #[serde(default = "default_alpha")]
    pub outlier_alpha: f64,
    /// With `range_model` none: choose none or scale (a 1-D LRF's offset is its origin) from the
    /// data before any range is tested as an outlier (default; the scale is taken when its std
    /// is below 1 % and it differs from 1 by more than 2.576 std). `false`, or another
    /// `range_model`: the model as given.
    #[serde(default = "yes")]
    pub range_model_auto: bool,
    /// A camera calibration on purpose: the laser data are left out and the laser is not
    /// reported (without it, a 1-D run with no range is refused as undetermined).
    #[serde(default)]
    pub camera_only: bool,
    /// Return (and let the CLI write) a result whose parameters are not all determined, marked
    /// `"status": "degenerate"`, instead of [`Error::Undetermined`].
    #[serde(default)]
    pub allow_degenerate: bool,
    /// Huber threshold on normalised residuals (`None`: plain least squares).
    pub huber: Option<f64>,
    /// Reject views whose spot, range or corners are outliers (reported by name).
    pub reject_outliers: bool,
    pub laser: LaserMode,
    pub range_model: RangeModel,
    pub max_iter: usize,
    /// RANSAC inlier threshold of the invisible-beam solve (mm); 0 (default): derived from the
    /// data (least median of squares scale, [`crate::init::laser::beam_from_planes_ransac`]).
    pub ransac_threshold_mm: f64,
    /// Skip the refinement: report the linear estimate.
    pub linear_only: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            model: ModelOptions::default(),
            cost: CostKind::Ml,
            gamma: 5.0,
            sigma_range_mm: 1.0,
            estimate_range_noise: true,
            outlier_alpha: 1e-3,
            range_model_auto: true,
            camera_only: false,
            allow_degenerate: false,
            huber: None,
            reject_outliers: true,
            laser: LaserMode::Auto,
            range_model: RangeModel::None,
            max_iter: 100,
            ransac_threshold_mm: 0.0,
            linear_only: false,
        }
    }
}

fn yes() -> bool {
    true
}

fn default_alpha() -> f64 {
    1e-3
}

/// Noise level of one residual group.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseLevel {
    /// Standard deviation (px or mm).
    pub value: f64,
    /// Estimated from these data (variance components).
    pub estimated: bool,
    /// `estimated`, `given` (imposed by the user) or `prior` (too little redundancy to estimate:
    /// the stated prior is used).
    pub source: String,
    /// The group's redundancy `sum (1 - h_ii)` (its share of the degrees of freedom).
    pub redundancy: f64,
    /// Residuals in the group.
    pub n: usize,
}

/// Which noise levels were estimated and which were given.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NoiseReport {
    pub corner_px: Option<NoiseLevel>,
    pub spot_px: Option<NoiseLevel>,
    pub range_mm: Option<NoiseLevel>,
    /// False-alarm rate per datum of the outlier tests.
    pub outlier_alpha: f64,
}

/// A warning, optionally tied to a view.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub view: Option<String>,
    pub message: String,
}

impl Warning {
    pub fn view(name: &str, message: String) -> Self {
        Self {
            view: Some(name.to_string()),
            message,
        }
    }
    pub fn global(message: String) -> Self {
        Self {
            view: None,
            message,
        }
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.view {
            Some(v) => write!(f, "view '{v}': {}", self.message),
            None => write!(f, "{}", self.message),
        }
    }
}

/// Camera part of the result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CameraResult {
    pub model: ModelKind,
    pub image_size: [u32; 2],
    pub fx: f64,
    pub fy: f64,
    pub skew: f64,
    pub cx: f64,
    pub cy: f64,
    /// Division model: centre (px) and `[l1 (px^-2), l2 (px^-4)]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion_center: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<[f64; 2]>,
    /// Brown model: OpenCV `[k1, k2, p1, p2, k3]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brown: Option<[f64; 5]>,
}

/// Laser part of the result. `rotation`/`translation` map laser to camera: `X_c = R X_l + t`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LaserResult {
    pub kind: String,
    pub visible: bool,
    pub origin: [f64; 3],
    pub direction: [f64; 3],
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
    pub range_model: RangeModel,
    pub range_scale: f64,
    pub range_offset_mm: f64,
    /// Span of the ranges used (mm).
    pub range_span_mm: [f64; 2],
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Metrics {
    pub reprojection_rms_px: f64,
    /// Mean corner reprojection distance (eq. 37).
    #[serde(rename = "E_rp")]
    pub e_rp: f64,
    /// Eq. 35: mean over corners of (corner distance + gamma * spot distance per view).
    #[serde(rename = "E_dr")]
    pub e_dr: f64,
    pub spot_rms_px: Option<f64>,
    pub range_rms_mm: Option<f64>,
    /// Noise levels used as weights (estimated or given).
    pub sigma_corner_px: f64,
    pub sigma_spot_px: f64,
    pub sigma_range_mm: f64,
    pub iterations: usize,
    pub cost: CostKind,
    /// How the noise levels above were obtained.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseReport>,
}

/// Standard deviations (1 sigma) of the estimated parameters (0 when fixed).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Uncertainty {
    pub fx: f64,
    pub fy: f64,
    pub skew: f64,
    pub cx: f64,
    pub cy: f64,
    pub distortion_center: [f64; 2],
    pub lambda: [f64; 2],
    pub brown: [f64; 5],
    pub origin_mm: [f64; 3],
    /// Direction uncertainty as an angle (deg, 1 sigma, root of the two tangent variances).
    pub direction_deg: f64,
    pub range_scale: f64,
    pub range_offset_mm: f64,
    /// Correlation of du with u0 and of dv with v0 (near +-1: the data cannot separate them).
    pub corr_center_principal: [f64; 2],
    /// Residual variance factor the covariance was scaled by.
    pub variance_factor: f64,
}

/// Per-view outcome.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ViewResult {
    pub name: String,
    pub used: bool,
    pub laser_used: bool,
    /// The spot pixel entered the refinement.
    #[serde(default)]
    pub spot_used: bool,
    /// The range entered the refinement.
    #[serde(default)]
    pub range_used: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    pub n_corners: usize,
    pub corner_rms_px: Option<f64>,
    pub spot_residual_px: Option<f64>,
    pub range_residual_mm: Option<f64>,
    pub range_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseRecord>,
    /// The outlier test of the spot (standardized residual, statistic, critical value).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spot_test: Option<crate::refine::robust::DatumTest>,
    /// The outlier test of the range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range_test: Option<crate::refine::robust::DatumTest>,
    /// Per-corner residuals `[index, du, dv]` (for plots).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub residuals: Vec<[f64; 3]>,
}

/// Parameter labels of [`Calibration::covariance`].
pub const PARAM_NAMES: [&str; NG] = [
    "fu",
    "fv",
    "skew",
    "u0",
    "v0",
    "c0",
    "c1",
    "c2",
    "c3",
    "c4",
    "Ox",
    "Oy",
    "Oz",
    "dir_a",
    "dir_b",
    "range_scale",
    "range_offset",
];

/// The calibration result (the result JSON).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Calibration {
    pub format_version: u32,
    /// `ok`, or `degenerate` (some estimated parameter not determined; written only with
    /// `--allow-degenerate`).
    #[serde(default = "status_ok")]
    pub status: String,
    pub camera: CameraResult,
    pub laser: Option<LaserResult>,
    pub metrics: Metrics,
    pub uncertainty: Uncertainty,
    pub views: Vec<ViewResult>,
    pub warnings: Vec<Warning>,
    pub board: crate::obs::Board,
    /// Covariance of the global parameters in the layout of [`PARAM_NAMES`] (division `c0, c1`
    /// are `l1 S^2, l2 S^4` with `S = covariance_scale`).
    pub covariance: Vec<Vec<f64>>,
    pub covariance_scale: f64,
}

fn status_ok() -> String {
    "ok".into()
}

impl Calibration {
    /// The camera model.
    pub fn camera(&self) -> Camera {
        let c = &self.camera;
        let intrinsics = Intrinsics::new(c.fx, c.fy, c.skew, c.cx, c.cy);
        let distortion = match c.model {
            ModelKind::Division => {
                let e = c.distortion_center.unwrap_or([c.cx, c.cy]);
                let l = c.lambda.unwrap_or([0.0, 0.0]);
                Distortion::Division(Division::new(e, l[0], l[1]))
            }
            ModelKind::Brown => Distortion::Brown(Brown::from_coeffs(c.brown.unwrap_or([0.0; 5]))),
        };
        Camera {
            intrinsics,
            distortion,
        }
    }

    /// The beam, if calibrated.
    pub fn beam(&self) -> Option<Beam> {
        self.laser
            .as_ref()
            .map(|l| Beam::new(Vector3::from(l.origin), Vector3::from(l.direction)))
    }

    /// 3-D point (camera frame, mm) of a range reading, through the range model.
    pub fn laser_point(&self, range_mm: f64) -> Option<Vector3<f64>> {
        let l = self.laser.as_ref()?;
        let true_range = (range_mm - l.range_offset_mm) / l.range_scale;
        Some(self.beam()?.point(true_range))
    }

    /// Where the spot of a range reading appears in the (distorted) image.
    pub fn spot_pixel(&self, range_mm: f64) -> Option<Vector2<f64>> {
        self.camera().project(&self.laser_point(range_mm)?)
    }

    /// Ideal (undistorted) pixel of a distorted pixel.
    pub fn undistort(&self, px: &Vector2<f64>) -> Option<Vector2<f64>> {
        self.camera().undistort(px)
    }

    /// Viewing ray (unit, camera frame) of a distorted pixel.
    pub fn ray(&self, px: &Vector2<f64>) -> Option<Vector3<f64>> {
        self.camera().ray(px).map(|r| r.normalize())
    }
}

/// Validate and clean observations: bad values become "not seen" with a warning naming the view.
pub fn sanitize(obs: &Observations) -> Result<(Observations, Vec<Warning>)> {
    let [w, h] = obs.image_size;
    if w == 0 || h == 0 {
        return Err(Error::Invalid(format!(
            "image_size {w}x{h}: both must be positive"
        )));
    }
    let b = &obs.board;
    if b.cols < 2 || b.rows < 2 || !(b.square_mm.is_finite() && b.square_mm > 0.0) {
        return Err(Error::Invalid(format!(
            "board {}x{} inner corners, square {} mm: need at least 2x2 corners and a positive square size",
            b.cols, b.rows, b.square_mm
        )));
    }
    if obs.views.is_empty() {
        return Err(Error::TooFewViews {
            usable: 0,
            needed: 3,
            hint: "the observation file has no views".into(),
        });
    }
    let mut out = obs.clone();
    let mut warns = Vec::new();
    let mut names = std::collections::HashSet::new();
    let inside = |p: &[f64; 2]| {
        p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= w as f64 - 0.5 && p[1] <= h as f64 - 0.5
    };
    for v in &mut out.views {
        if !names.insert(v.name.clone()) {
            warns.push(Warning::view(
                &v.name,
                "duplicate view name: names in reports will be ambiguous".into(),
            ));
        }
        if v.corners.len() != b.len() {
            return Err(Error::BadView {
                view: v.name.clone(),
                reason: format!(
                    "{} corner entries but the board has {}x{} = {} inner corners; fix the board size or the file",
                    v.corners.len(),
                    b.cols,
                    b.rows,
                    b.len()
                ),
            });
        }
        let mut bad = 0;
        for c in &mut v.corners {
            if let Some(p) = c {
                if !(p[0].is_finite() && p[1].is_finite() && inside(p)) {
                    *c = None;
                    bad += 1;
                }
            }
        }
        if bad > 0 {
            warns.push(Warning::view(
                &v.name,
                format!("{bad} corners NaN or outside the image: ignored"),
            ));
        }
        if let Some(p) = v.laser_px {
            if !(p[0].is_finite() && p[1].is_finite() && inside(&p)) {
                warns.push(Warning::view(
                    &v.name,
                    format!(
                        "laser spot ({}, {}) NaN or outside the image: ignored",
                        p[0], p[1]
                    ),
                ));
                v.laser_px = None;
            }
        }
        if let Some(r) = v.range_mm {
            if !(r.is_finite() && r > 0.0) {
                warns.push(Warning::view(
                    &v.name,
                    format!("range {r} mm is not a positive number: ignored"),
                ));
                v.range_mm = None;
            }
        }
    }
    Ok((out, warns))
}

/// Global parameter vector (layout of [`PARAM_NAMES`]) of a camera and a beam; the direction
/// slots are tangent increments (0) and the range model starts at identity.
fn globals_of(camera: &Camera, beam: &Beam, scale: f64) -> [f64; NG] {
    let k = &camera.intrinsics;
    let mut g = [0.0; NG];
    g[I_FU] = k.fu;
    g[I_FV] = k.fv;
    g[I_SKEW] = k.skew;
    g[I_U0] = k.u0;
    g[I_V0] = k.v0;
    match &camera.distortion {
        Distortion::Division(d) => {
            g[I_C] = d.l1 * scale * scale;
            g[I_C + 1] = d.l2 * scale.powi(4);
            g[I_C + 2] = d.center[0];
            g[I_C + 3] = d.center[1];
        }
        Distortion::Brown(b) => g[I_C..I_C + 5].copy_from_slice(&b.coeffs()),
    }
    g[I_O..I_O + 3].copy_from_slice(beam.origin.as_slice());
    g
}

/// Camera parameters held fixed by the model options (skew, unused / tied distortion slots).
fn model_fixed(model: &ModelOptions) -> [bool; NG] {
    let mut fixed = [false; NG];
    fixed[I_SKEW] = !model.estimate_skew;
    if model.kind == ModelKind::Division {
        let tied = model.center == CenterMode::Tied;
        fixed[I_C + 4] = true;
        fixed[I_C + 1] = !model.two_coeffs;
        fixed[I_C + 2] = tied;
        fixed[I_C + 3] = tied;
    }
    fixed
}

fn state_from_linear(lin: &LinearEstimate, scale: f64, n: usize) -> State {
    let beam = lin
        .beam
        .unwrap_or(Beam::new(Vector3::zeros(), Vector3::z()));
    let g = globals_of(&lin.camera, &beam, scale);
    let mut rot = vec![Matrix3::identity(); n];
    let mut trans = vec![Vector3::new(0.0, 0.0, 1000.0); n];
    for (i, p) in lin.poses.iter().enumerate() {
        if let Some(p) = p {
            rot[i] = p.r;
            trans[i] = p.t;
        }
    }
    State {
        g,
        dir: beam.direction,
        rot,
        trans,
    }
}

/// Camera from a state.
pub fn camera_of(s: &State, kind: ModelKind, tied: bool, scale: f64) -> Camera {
    let g = &s.g;
    let intr = Intrinsics::new(g[I_FU], g[I_FV], g[I_SKEW], g[I_U0], g[I_V0]);
    let distortion = match kind {
        ModelKind::Division => {
            let c = if tied {
                [g[I_U0], g[I_V0]]
            } else {
                [g[I_C + 2], g[I_C + 3]]
            };
            Distortion::Division(Division::new(
                c,
                g[I_C] / (scale * scale),
                g[I_C + 1] / scale.powi(4),
            ))
        }
        ModelKind::Brown => Distortion::Brown(Brown::from_coeffs([
            g[I_C],
            g[I_C + 1],
            g[I_C + 2],
            g[I_C + 3],
            g[I_C + 4],
        ])),
    };
    Camera {
        intrinsics: intr,
        distortion,
    }
}

/// Everything a refinement run produced, before it is written up.
#[derive(Clone, Debug)]
pub struct Solution {
    pub state: State,
    pub cfg: Config,
    pub usage: Usage,
    pub iterations: usize,
    pub cost: f64,
    /// Unscaled `(J^T J)^-1` of the global parameters (weighted residuals).
    pub cov: DMatrix<f64>,
    pub n_residuals: usize,
    pub n_free: usize,
    /// Outlier tests of each view's spot and range (ML cost).
    pub tests: Vec<[Option<crate::refine::robust::DatumTest>; 2]>,
    /// The noise levels and how they were obtained (ML cost).
    pub noise: Option<NoiseReport>,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Calibrate from observations.
pub fn calibrate(obs_in: &Observations, opts: &Options) -> Result<Calibration> {
    with_centre_fallback(obs_in, opts).map(|r| r.0)
}

/// [`calibrate`], plus the per-view sandwich covariance of the refined solution
/// ([`crate::refine::influence`]; `None` when it cannot be formed). The view bootstrap uses its
/// leverage correction.
pub fn calibrate_with_sandwich(
    obs_in: &Observations,
    opts: &Options,
) -> Result<(Calibration, Option<crate::refine::influence::Sandwich>)> {
    let (cal, obs, sol) = with_centre_fallback(obs_in, opts)?;
    let p = JointProblem::new(&obs, sol.cfg.clone(), sol.usage.clone());
    let sw = crate::refine::influence::view_sandwich(&p, &sol.state);
    Ok((cal, sw))
}

/// A free distortion centre that the refined covariance cannot place (distortion too weak,
/// [`crate::checks::distortion_centre`]) is meaningless and drags the distortion field with it:
/// fall back to the centre tied to the principal point, and say so.
fn with_centre_fallback(
    obs_in: &Observations,
    opts: &Options,
) -> Result<(Calibration, Observations, Solution)> {
    let (cal, obs, sol, und) = centre_fallback_inner(obs_in, opts)?;
    let Some(e) = und else {
        return Ok((cal, obs, sol));
    };
    if !opts.allow_degenerate {
        return Err(e);
    }
    let mut cal = cal;
    cal.status = "degenerate".into();
    cal.warnings.push(Warning::global(format!(
        "--allow-degenerate: written although {e}"
    )));
    Ok((cal, obs, sol))
}

/// [`with_centre_fallback`] before the verdict on undetermined parameters (a free centre that
/// leaves the principal point undetermined also falls back to the tied centre).
type Attempt = (Calibration, Observations, Solution, Option<Error>);

fn centre_fallback_inner(obs_in: &Observations, opts: &Options) -> Result<Attempt> {
    let (cal, obs, sol, und) = calibrate_once(obs_in, opts)?;
    let free = opts.model.kind == ModelKind::Division && opts.model.center == CenterMode::Free;
    if !free || opts.linear_only {
        return Ok((cal, obs, sol, und));
    }
    let why = crate::checks::distortion_centre(&cal).or_else(|| {
        und.as_ref()
            .filter(|_| cal.laser.is_some() || opts.camera_only)
            .map(|e| format!("with the distortion centre free, {e}"))
    });
    let Some(why) = why else {
        return Ok((cal, obs, sol, und));
    };
    let tied = Options {
        model: ModelOptions {
            center: CenterMode::Tied,
            ..opts.model
        },
        ..opts.clone()
    };
    if let Ok((mut t, o, s, u)) = calibrate_once(obs_in, &tied) {
        t.warnings.push(Warning::global(format!(
            "{why}. Fell back: this result has the centre tied to the principal point"
        )));
        return Ok((t, o, s, u));
    }
    let mut cal = cal;
    cal.warnings.push(Warning::global(why));
    Ok((cal, obs, sol, und))
}

/// Whether the refined fit contradicts the ranges: fewer than half of the readings used, or
/// their RMS residual above 5 times the range noise.
fn ranges_misfit(cal: &Calibration) -> bool {
    let given = cal.views.iter().filter(|v| v.range_mm.is_some()).count();
    let used = cal.views.iter().filter(|v| v.range_used).count();
    let rms_bad = cal
        .metrics
        .range_rms_mm
        .is_some_and(|r| r > 5.0 * cal.metrics.sigma_range_mm);
    given >= 3 && (2 * used < given || rms_bad)
}

/// The `--laser auto` decision: `(visible, boards, spots)`. Visible with spots on at least 2
/// boards and at least half of them, or, failing half, when fewer than 6 views have a range (the
/// invisible-beam solve needs 6). Boards: views with at least 4 corners.
pub fn auto_laser_visible(obs: &Observations) -> (bool, usize, usize) {
    let board = |v: &crate::obs::View| v.n_corners() >= 4;
    let boards = obs.views.iter().filter(|v| board(v)).count();
    let spots = obs
        .views
        .iter()
        .filter(|v| board(v) && v.laser_px.is_some())
        .count();
    let ranges = obs
        .views
        .iter()
        .filter(|v| board(v) && v.range_mm.is_some())
        .count();
    let visible = spots >= 2 && (2 * spots >= boards || ranges < 6);
    (visible, boards, spots)
}

/// `--laser auto`: a beam is taken as visible when at least half of the boards show a spot. A
/// few "spots" in a set with an invisible beam are reflections or glints (the real altimeter set
/// has 3-5 in 35 views); with ranges on at least 6 views the invisible-beam solve is then the sound
/// one, so those spots are dropped, and said so.
fn auto_invisible(obs: &mut Observations, warnings: &mut Vec<Warning>) {
    let (visible, boards, spots) = auto_laser_visible(obs);
    if spots > 0 && !visible {
        for v in &mut obs.views {
            v.laser_px = None;
        }
        warnings.push(Warning::global(format!(
            "--laser auto: only {spots} of {boards} boards show a laser spot, so the beam is taken as invisible and those spots are ignored (reflections?); use --laser visible to use them"
        )));
    }
}

/// [`calibrate`] with the options as given (no fallback); also the sanitised observations and
/// the refined solution the result was written from.
fn calibrate_once(obs_in: &Observations, opts: &Options) -> Result<Attempt> {
    let (mut obs, mut warnings) = sanitize(obs_in)?;
    if opts.camera_only {
        for v in &mut obs.views {
            v.laser_px = None;
            v.laser_px_cov = None;
            v.range_mm = None;
        }
    }
    match opts.laser {
        LaserMode::Auto => auto_invisible(&mut obs, &mut warnings),
        // spot pixels must not reach the linear stage either (it would fit the beam to them)
        LaserMode::Invisible => obs.views.iter_mut().for_each(|v| v.laser_px = None),
        LaserMode::Visible => {}
    }
    // RANSAC threshold: fixed when given, else derived from the data with a floor of 3.29x the
    // prior range noise (negative = derived, see init::laser::beam_from_planes_ransac)
    let ransac = if opts.ransac_threshold_mm > 0.0 {
        opts.ransac_threshold_mm
    } else {
        -3.29 * opts.sigma_range_mm
    };
    let lin = linear_estimate_with_noise(&obs, &opts.model, ransac, opts.sigma_range_mm)?;
    warnings.extend(lin.warnings.iter().cloned());
    // Ranges in a wrong unit (metres written as mm) bend the joint fit into a confident wrong
    // answer. The linear stage's laser points do not depend on the range values, so their
    // spacing against the readings' spacing names the unit before the ranges are used; only a
    // recognised unit is reported here (a degenerate linear stage can give any other ratio).
    let unit = crate::checks::range_ratio(&obs, &lin.camera, &lin.poses, lin.beam.as_ref())
        .and_then(crate::checks::unit_message)
        .filter(|(_, known)| *known);
    if let Some((w, _)) = &unit {
        warnings.push(Warning::global(w.clone()));
    }
    let n = obs.views.len();
    let [w, h] = obs.image_size;
    let scale = 0.5 * ((w as f64).powi(2) + (h as f64).powi(2)).sqrt();
    let n_spots = (0..n)
        .filter(|&i| lin.poses[i].is_some() && obs.views[i].laser_px.is_some())
        .count();
    let visible = match opts.laser {
        LaserMode::Auto => n_spots >= 2,
        LaserMode::Visible => {
            if n_spots < 2 {
                return Err(Error::Laser(format!(
                    "--laser visible but only {n_spots} views have a spot pixel; use --laser invisible (needs >= 6 views with ranges)"
                )));
            }
            true
        }
        LaserMode::Invisible => false,
    };
    let has_beam = lin.beam.is_some();
    let tied = opts.model.center == CenterMode::Tied;
    let mut fixed = model_fixed(&opts.model);
    let mut undetermined: Option<Error> = None;
    if !has_beam {
        for f in fixed.iter_mut().skip(I_O) {
            *f = true;
        }
        if opts.camera_only {
            warnings.push(Warning::global(
                "--camera-only: laser data left out, camera calibration only".into(),
            ));
        } else {
            let ranges = obs.views.iter().filter(|v| v.range_mm.is_some()).count();
            let cause = if ranges == 0 {
                "no view has a range reading, so the beam cannot be placed".to_string()
            } else {
                lin.warnings
                    .iter()
                    .rev()
                    .find(|w| {
                        w.view.is_none()
                            && (w.message.contains("beam") || w.message.contains("range"))
                    })
                    .map(|w| w.message.clone())
                    .unwrap_or_else(|| {
                        format!("no beam could be estimated from the {ranges} range readings")
                    })
            };
            undetermined = Some(Error::Undetermined {
                params: "laser beam origin and direction".into(),
                cause,
                fix: "give a range for every view (ranges.csv / range_mm), or pass --camera-only to calibrate the camera alone".into(),
            });
            warnings.push(Warning::global(
                "laser not calibrated: no beam could be estimated from the data".into(),
            ));
        }
    }
    // For a 1-D LRF the origin O is the range-zero point: moving it along the beam changes every
    // range exactly like a zero-point offset, so an offset term is not identifiable. It is folded
    // into the origin (the LRF's zero point is O), and said so.
    // --range-model auto: start without range terms, the refinement decides (before outliers)
    let range_model = match opts.range_model {
        RangeModel::None if opts.range_model_auto && !opts.linear_only => RangeModel::None,
        RangeModel::Offset | RangeModel::OffsetScale if has_beam => {
            warnings.push(Warning::global(
                "range offset not identifiable for a 1-D LRF: it is the beam origin's position along the beam (the origin is the LRF's zero point); fitting without a separate offset".into(),
            ));
            effective_range_model(opts.range_model, true)
        }
        m => m,
    };
    let (fix_s, fix_b) = match range_model {
        RangeModel::None => (true, true),
        RangeModel::Offset => (true, false),
        RangeModel::Scale => (false, true),
        RangeModel::OffsetScale => (false, false),
    };
    fixed[I_RS] |= fix_s;
    fixed[I_RB] |= fix_b;
    if has_beam && !fix_s {
        warnings.push(Warning::global(
            "a range scale and the board's square size are not separable (scaling the scene changes no image): the scale is relative to the board's stated square size".into(),
        ));
    }
    let usage = Usage {
        corners: lin.poses.iter().map(|p| p.is_some()).collect(),
        spot: (0..n)
            // --keep-outliers: the linear stage's suspects go back in (it still used a robust fit)
            .map(|i| {
                has_beam
                    && visible
                    && (lin.spot_inlier[i]
                        || (!opts.reject_outliers
                            && obs.views[i].laser_px.is_some()
                            && lin.poses[i].is_some()))
            })
            .collect(),
        range: (0..n)
            .map(|i| {
                has_beam
                    && (lin.range_inlier[i] || !opts.reject_outliers)
                    && lin.poses[i].is_some()
                    && obs.views[i].range_mm.is_some()
            })
            .collect(),
    };
    if !opts.reject_outliers {
        warnings.retain(|w| {
            !(w.message.contains("spot not used") || w.message.contains("range not used"))
        });
    }
    let s0 = state_from_linear(&lin, scale, n);
    let sigma_r0 = opts.sigma_range_mm;
    let (w_c, w_s, w_r) = match opts.cost {
        CostKind::Ml => (1.0, 1.0, 1.0 / sigma_r0),
        CostKind::Paper => (1.0, opts.gamma, 1.0),
    };
    let cfg = Config {
        kind: opts.model.kind,
        tied,
        scale,
        fixed,
        w_corner: w_c,
        w_spot: w_s,
        w_range: w_r,
        huber: opts.huber,
    };
    let sol = if opts.linear_only {
        let p = JointProblem::new(&obs, cfg.clone(), usage.clone());
        finish(&p, s0, 0)
    } else {
        refine_loop(&obs, cfg, usage, s0, opts, &mut warnings)
    };
    let mut cal = write_up(&obs, &sol, &lin, opts, visible, warnings);
    // the camera's undetermined parameters first, then the beam's
    let undetermined = match (undetermined_params(&cal, &sol), undetermined) {
        (
            Some(Error::Undetermined { params, cause, fix }),
            Some(Error::Undetermined {
                params: p2,
                cause: c2,
                ..
            }),
        ) => Some(Error::Undetermined {
            params: format!("{params}, {p2}"),
            cause: format!("{cause}; {c2}"),
            fix,
        }),
        (a, b) => a.or(b),
    };
    // Ranges the fit cannot match (most set aside, or residuals far above their noise) and no
    // unit named above: say how the readings scale with the distances between the laser points
    if unit.is_none() && ranges_misfit(&cal) {
        if let Some(w) = crate::checks::range_unit_in(&obs, &cal) {
            cal.warnings.push(Warning::global(w));
        }
    }
    Ok((cal, obs, sol, undetermined))
}

fn finish(p: &JointProblem, s: State, iterations: usize) -> Solution {
    let mut ne = Normal::zeros(NG, p.n_blocks());
    let cost = p.linearize(&s, &mut ne);
    let fixed = p.fixed();
    ne.fix(&fixed);
    let cov = covariance(&ne, &fixed)
        .map(|c| c.0)
        .unwrap_or_else(|| DMatrix::from_element(NG, NG, f64::NAN));
    let mut n_res = 0;
    let mut n_views = 0;
    for (i, v) in p.obs.views.iter().enumerate() {
        if p.usage.corners[i] {
            n_res += 2 * v.n_corners();
            n_views += 1;
        }
        if p.usage.spot[i] && v.laser_px.is_some() {
            n_res += 2;
        }
        if p.usage.range[i] && v.range_mm.is_some() {
            n_res += 1;
        }
    }
    let n_free = fixed.iter().filter(|f| !**f).count() + 6 * n_views;
    Solution {
        state: s,
        cfg: p.cfg.clone(),
        usage: p.usage.clone(),
        iterations,
        cost,
        cov,
        n_residuals: n_res,
        n_free,
        tests: vec![[None, None]; p.obs.views.len()],
        noise: None,
    }
}

/// Minimum redundancy of a spot or range group for its noise to be estimated (below it the
/// stated prior is used: the spot group takes the corner sigma, the ranges `sigma_range_mm`).
const MIN_REDUNDANCY: f64 = 3.0;

/// Significance of the range-scale Wald test of `--range-model auto` (two-sided 1 %), and the
/// largest scale std at which the ranges are taken to span enough to tell (1 %).
const SCALE_Z: f64 = 2.576;
const SCALE_STD_MAX: f64 = 0.01;

/// Outcome of one variance-component fit.
struct VceFit {
    hat: Option<crate::refine::robust::LaserHat>,
    noise: NoiseReport,
}

/// Fit with the noise of every group from the data: re-weight by the variance-component
/// estimate `sigma_g^2 = sum e^2 / r_g` and re-fit until the sigmas move by less than 0.5 %
/// ([`crate::refine::robust`]). `cand_*`: the laser data whose hat blocks are wanted (in use or
/// set aside).
#[allow(clippy::too_many_arguments)]
fn fit_vce(
    obs: &Observations,
    cfg: &mut Config,
    usage: &Usage,
    mut s: State,
    opts: &Options,
    iters: &mut usize,
    mut mu0: f64,
    cands: (&[bool], &[bool]),
) -> (State, VceFit) {
    let n = obs.views.len();
    let mut last = None;
    let mut bumps = 0;
    let (mut range_once, mut spot_once, mut range_held) = (false, false, false);
    for _round in 0..15 {
        let p = JointProblem::new(obs, cfg.clone(), usage.clone());
        let set = Settings {
            rel_tol: 1e-9,
            abs_tol: 0.0,
            mu0,
            ..Settings::new(opts.max_iter)
        };
        mu0 = 1e-8;
        let (s1, rep) = minimize_with(&p, s.clone(), set);
        *iters += rep.iterations;
        s = s1;
        let hat = crate::refine::robust::laser_hat(&p, &s, cands.0, cands.1);
        // corner residual sums (whitened with the current weight)
        let (mut sc, mut nc, mut nv) = (0.0, 0usize, 0usize);
        for i in 0..n {
            if usage.corners[i] {
                nv += 1;
                for (_, c) in &p.raw_residuals(&s, i).corners {
                    sc += (c[0] * c[0] + c[1] * c[1]) * cfg.w_corner * cfg.w_corner;
                    nc += 2;
                }
            }
        }
        let n_free = cfg.fixed.iter().filter(|f| !**f).count() + 6 * nv;
        let (mut ss, mut ns, mut ts, mut sr, mut nr, mut tr) = (0.0, 0usize, 0.0, 0.0, 0usize, 0.0);
        if let Some(h) = &hat {
            for i in 0..n {
                if usage.spot[i] {
                    if let Some((e, hh)) = h.spot[i] {
                        ss += e[0] * e[0] + e[1] * e[1];
                        ns += 2;
                        ts += hh[0][0] + hh[1][1];
                    }
                }
                if usage.range[i] {
                    if let Some((e, hh)) = h.range[i] {
                        sr += e * e;
                        nr += 1;
                        tr += hh;
                    }
                }
            }
        }
        let r_s = ns as f64 - ts;
        let r_r = nr as f64 - tr;
        let r_c = nc as f64 - (n_free as f64 - ts - tr).max(0.0);
        let sig_c_old = 1.0 / cfg.w_corner;
        let sig_c = if r_c >= 1.0 {
            (sig_c_old * (sc / r_c).sqrt()).max(1e-6)
        } else {
            sig_c_old
        };
        let level = |value: f64, est: bool, source: &str, r: f64, n: usize| NoiseLevel {
            value,
            estimated: est,
            source: source.into(),
            redundancy: r,
            n,
        };
        let corner = level(sig_c, true, "estimated", r_c, nc);
        let spot = if hat.is_some() && (r_s >= MIN_REDUNDANCY || (spot_once && r_s >= 1.0)) {
            spot_once = true;
            level(
                ((ss / r_s).sqrt() / cfg.w_spot).max(1e-3),
                true,
                "estimated",
                r_s,
                ns,
            )
        } else {
            level(sig_c, false, "prior", r_s, ns)
        };
        let range = if !opts.estimate_range_noise {
            level(opts.sigma_range_mm, false, "given", r_r, nr)
        } else if hat.is_some() && (r_r >= MIN_REDUNDANCY || (range_once && r_r >= 1.0)) {
            // once estimated, the estimate is kept while any redundancy is left (the redundancy
            // moves with the weight: falling back to the prior there would oscillate)
            range_once = true;
            level(
                ((sr / r_r).sqrt() / cfg.w_range).max(1e-6 * opts.sigma_range_mm),
                true,
                "estimated",
                r_r,
                nr,
            )
        } else if hat.is_some() && range_once {
            // The estimate ran down to where the board poses absorb the ranges (with this little
            // redundancy the iteration's fixed point is zero): not estimable, the prior is used.
            range_once = false;
            range_held = true;
            level(opts.sigma_range_mm, false, "prior", r_r, nr)
        } else if hat.is_some() && nr >= 6 && bumps < 3 && !range_held {
            // Too little redundancy at this weight: each board's pose absorbs its range (an
            // invisible beam, far boards). A larger sigma frees the ranges; the estimate then
            // comes back down to what the residuals say.
            bumps += 1;
            level(10.0 / cfg.w_range, false, "prior", r_r, nr)
        } else {
            level(opts.sigma_range_mm, false, "prior", r_r, nr)
        };
        let moved = |new: f64, w: f64| ((new * w) - 1.0).abs() > 5e-3;
        let changed = moved(corner.value, cfg.w_corner)
            || (ns > 0 && moved(spot.value, cfg.w_spot))
            || (nr > 0 && moved(range.value, cfg.w_range));
        cfg.w_corner = 1.0 / corner.value;
        cfg.w_spot = 1.0 / spot.value;
        cfg.w_range = 1.0 / range.value;
        let noise = NoiseReport {
            corner_px: Some(corner),
            spot_px: (ns > 0).then_some(spot),
            range_mm: (nr > 0).then_some(range),
            outlier_alpha: opts.outlier_alpha,
        };
        let fit = VceFit {
            hat,
            noise,
        };
        if !changed {
            // the hat blocks were formed with these weights (to 0.5 %)
            return (s, fit);
        }
        last = Some(fit);
    }
    // not converged in 15 rounds: the last weights, hat blocks re-formed with them
    let p = JointProblem::new(obs, cfg.clone(), usage.clone());
    let mut fit = last.unwrap_or(VceFit {
        hat: None,
        noise: NoiseReport::default(),
    });
    fit.hat = crate::refine::robust::laser_hat(&p, &s, cands.0, cands.1);
    (s, fit)
}

/// The outlier tests of every spot and range with a hat block (in use or set aside).
type Tests = Vec<[Option<crate::refine::robust::DatumTest>; 2]>;

/// The outlier tests of the spot group and the range group
/// ([`crate::refine::robust::group_tests`]: each datum in use against its group's variance
/// re-estimated without it, each datum set aside by its prediction; untestable data marked).
fn datum_tests(fit: &VceFit, usage: &Usage, alpha: f64) -> Tests {
    use crate::refine::robust::{group_tests, Reference};
    let Some(h) = &fit.hat else {
        return vec![[None, None]; usage.corners.len()];
    };
    let reference = |l: Option<&NoiseLevel>| match l.map(|l| l.source.as_str()) {
        Some("estimated") => Reference::Estimated,
        Some("given") => Reference::Given,
        Some("prior") => Reference::Prior,
        _ => Reference::Unknown,
    };
    let spot = group_tests(
        h,
        &[0, 1],
        &usage.spot,
        reference(fit.noise.spot_px.as_ref()),
        alpha,
    );
    let mut range = group_tests(
        h,
        &[2],
        &usage.range,
        reference(fit.noise.range_mm.as_ref()),
        alpha,
    );
    // the solver's range row is predicted - measured; report measured - predicted
    for t in range.iter_mut().flatten() {
        t.standardized = -t.standardized;
    }
    spot.into_iter().zip(range).map(|(a, b)| [a, b]).collect()
}

fn drop_datum_warnings(warnings: &mut Vec<Warning>, name: &str, needle: &str) {
    warnings.retain(|w| !(w.view.as_deref() == Some(name) && w.message.contains(needle)));
}

/// Refinement with the noise of every group estimated from the data (variance components) and
/// outliers found by data snooping on standardized residuals, one at a time, worst first, at the
/// stated false-alarm rate; what is set aside is re-tested after every model change and
/// re-admitted when it fits. With `--range-model auto` the range model is chosen before any
/// range is tested ([`crate::refine::robust`]).
fn refine_loop(
    obs: &Observations,
    mut cfg: Config,
    mut usage: Usage,
    s0: State,
    opts: &Options,
    warnings: &mut Vec<Warning>,
) -> Solution {
    let mut s = s0;
    let mut iters = 0;
    let mut warm = false;
    // A free distortion centre and the principal point form a flat, curved valley (they are
    // nearly degenerate when close); from a poor linear start LM can crawl along it. Solve with
    // the centre tied to the principal point first (well conditioned), then free it from there.
    if cfg.kind == ModelKind::Division && !cfg.tied && !cfg.fixed[I_C + 2] {
        let mut tied = cfg.clone();
        tied.tied = true;
        tied.fixed[I_C + 2] = true;
        tied.fixed[I_C + 3] = true;
        let p = JointProblem::new(obs, tied, usage.clone());
        // a rough pass is enough to leave the valley floor; the free solve polishes
        let rough = Settings {
            rel_tol: 1e-5,
            ..Settings::new(opts.max_iter.min(8))
        };
        let (s1, rep) = minimize_with(&p, s.clone(), rough);
        iters += rep.iterations;
        if rep.final_cost.is_finite() {
            let free = JointProblem::new(obs, cfg.clone(), usage.clone());
            let mut cand = s1;
            cand.g[I_C + 2] = cand.g[I_U0];
            cand.g[I_C + 3] = cand.g[I_V0];
            // keep whichever start is better for the free model
            if free.cost(&cand) < free.cost(&s) {
                s = cand;
                warm = true;
            }
        }
    }
    if opts.cost != CostKind::Ml {
        return refine_loop_paper(obs, cfg, usage, s, opts, warnings, iters, warm);
    }
    let n = obs.views.len();
    let has_laser = usage.spot.iter().chain(&usage.range).any(|u| *u);
    // laser data that can enter the fit: every spot / range of a view with a board in use
    // (the linear stage's suspects are tested like the rest)
    let cand_spot: Vec<bool> = (0..n)
        .map(|i| has_laser && cfg_visible(&usage) && obs.views[i].laser_px.is_some())
        .collect();
    let cand_range: Vec<bool> = (0..n)
        .map(|i| has_laser && obs.views[i].range_mm.is_some())
        .collect();
    let alpha = opts.outlier_alpha;
    let mut model_open = opts.range_model_auto && has_laser && cfg.fixed[I_RS];
    let mut seen = std::collections::HashSet::new();
    let key = |u: &Usage| (u.corners.clone(), u.spot.clone(), u.range.clone());
    seen.insert(key(&usage));
    let mut view_rounds = 0;
    let mut mu0 = if warm { 1e-8 } else { 1e-4 };
    let (mut s_fit, mut fit) = fit_vce(
        obs,
        &mut cfg,
        &usage,
        s.clone(),
        opts,
        &mut iters,
        mu0,
        (&cand_spot, &cand_range),
    );
    mu0 = 1e-8;
    for _step in 0..(3 * n + 10) {
        s = s_fit.clone();
        let cands = |u: &Usage| -> (Vec<bool>, Vec<bool>) {
            (
                (0..n).map(|i| cand_spot[i] && u.corners[i]).collect(),
                (0..n).map(|i| cand_range[i] && u.corners[i]).collect(),
            )
        };
        let mut next = usage.clone();
        let mut what = String::new();
        if opts.reject_outliers && view_rounds < 3 {
            let res: Vec<_> = {
                let p = JointProblem::new(obs, cfg.clone(), usage.clone());
                (0..n).map(|i| p.raw_residuals(&s, i)).collect()
            };
            if let Some((i, why)) = worst_view(&res, &usage) {
                view_rounds += 1;
                next.corners[i] = false;
                next.spot[i] = false;
                next.range[i] = false;
                warnings.push(Warning::view(&obs.views[i].name, why));
                what = "view".into();
            }
        }
        let tests = datum_tests(&fit, &usage, alpha);
        if what.is_empty() {
            // 1. re-admit the datum set aside that fits the current model best (one at a time:
            // each re-admission re-estimates the noise, which the next one is tested against;
            // an untestable datum goes back last)
            let mut back = Vec::new();
            let mut best: Option<(f64, usize, usize)> = None;
            for (i, t) in tests.iter().enumerate() {
                if !usage.corners[i] {
                    continue;
                }
                for (k, tk) in t.iter().enumerate() {
                    let (cand, used) = if k == 0 {
                        (cand_spot[i], usage.spot[i])
                    } else {
                        (cand_range[i], usage.range[i])
                    };
                    if let Some(tk) = tk.as_ref().filter(|t| cand && !used && t.passes()) {
                        let r = if tk.testable {
                            tk.statistic / tk.critical
                        } else {
                            f64::INFINITY
                        };
                        if best.is_none_or(|b| r < b.0) {
                            best = Some((r, i, k));
                        }
                    }
                }
            }
            if let Some((_, i, k)) = best {
                if k == 0 {
                    next.spot[i] = true;
                    back.push((i, "spot not used"));
                } else {
                    next.range[i] = true;
                    back.push((i, "range not used"));
                }
            }
            if !back.is_empty() && !seen.contains(&key(&next)) {
                for (i, needle) in back {
                    drop_datum_warnings(warnings, &obs.views[i].name, needle);
                }
                what = "readmit".into();
            } else {
                next = usage.clone();
            }
        }
        if what.is_empty() && model_open {
            // 2. the range model, before any range is called an outlier
            model_open = false;
            let mut c2 = cfg.clone();
            c2.fixed[I_RS] = false;
            let (cs, cu) = cands(&usage);
            let (s2, f2) = fit_vce(
                obs,
                &mut c2,
                &usage,
                s.clone(),
                opts,
                &mut iters,
                mu0,
                (&cs, &cu),
            );
            let (ds, sd) = (
                s2.g[I_RS],
                f2.hat
                    .as_ref()
                    .map_or(f64::NAN, |h| h.cov[(I_RS, I_RS)].max(0.0).sqrt()),
            );
            let z = ds.abs() / sd;
            if sd.is_finite() && sd < SCALE_STD_MAX && z > SCALE_Z {
                warnings.push(Warning::global(format!(
                    "--range-model auto: range scale {:.5} +- {sd:.5} differs from 1 by {z:.1} std (> {SCALE_Z}, 1 % two-sided): fitting measured = scale * true (the scale is relative to the board's stated square size)",
                    1.0 + ds
                )));
                cfg = c2;
                s_fit = s2;
                fit = f2;
                continue;
            }
            // scale not chosen: no warning (the result says range_model none; the rule is in
            // docs/robust.md)
        }
        if what.is_empty() && opts.reject_outliers {
            // 3. the worst datum in use that fails its test, one at a time
            let mut worst: Option<(f64, usize, usize)> = None;
            for (i, t) in tests.iter().enumerate() {
                for (k, tk) in t.iter().enumerate() {
                    let in_use = if k == 0 {
                        usage.spot[i]
                    } else {
                        usage.range[i]
                    };
                    if let Some(tk) = tk.as_ref().filter(|t| in_use && !t.passes()) {
                        let r = tk.statistic / tk.critical;
                        if worst.is_none_or(|w| r > w.0) {
                            worst = Some((r, i, k));
                        }
                    }
                }
            }
            if let Some((_, i, k)) = worst {
                let Some(t) = tests[i][k].as_ref() else { break };
                let v = &obs.views[i];
                let msg = if k == 0 {
                    next.spot[i] = false;
                    format!(
                        "laser spot fails the outlier test: standardized residual {:.1} (F {:.1} > {:.1} at {} % false alarms): reflection or wrong blob? spot not used",
                        t.standardized, t.statistic, t.critical, 100.0 * alpha
                    )
                } else {
                    next.range[i] = false;
                    format!(
                        "range {:.1} mm fails the outlier test: standardized residual {:.1} (F {:.1} > {:.1} at {} % false alarms): range not used",
                        v.range_mm.unwrap_or(f64::NAN),
                        t.standardized, t.statistic, t.critical, 100.0 * alpha
                    )
                };
                let needle = if k == 0 {
                    "spot not used"
                } else {
                    "range not used"
                };
                drop_datum_warnings(warnings, &v.name, needle);
                warnings.push(Warning::view(&v.name, msg));
                what = "reject".into();
            }
        }
        if what.is_empty() || seen.contains(&key(&next)) && what != "view" {
            break;
        }
        seen.insert(key(&next));
        usage = next;
        let (cs, cu) = cands(&usage);
        (s_fit, fit) = fit_vce(
            obs,
            &mut cfg,
            &usage,
            s.clone(),
            opts,
            &mut iters,
            mu0,
            (&cs, &cu),
        );
    }
    // what stays set aside says so with its test
    let tests = datum_tests(&fit, &usage, alpha);
    for (i, v) in obs.views.iter().enumerate() {
        if !usage.corners[i] {
            continue;
        }
        for (k, needle) in [(0, "spot not used"), (1, "range not used")] {
            let in_use = if k == 0 {
                usage.spot[i]
            } else {
                usage.range[i]
            };
            let cand = if k == 0 { cand_spot[i] } else { cand_range[i] };
            if in_use || !cand {
                continue;
            }
            if let Some(t) = &tests[i][k] {
                let has = warnings.iter().any(|w| {
                    w.view.as_deref() == Some(v.name.as_str())
                        && w.message.contains("fails the outlier test")
                        && w.message.contains(needle)
                });
                if !has {
                    drop_datum_warnings(warnings, &v.name, needle);
                    warnings.push(Warning::view(
                        &v.name,
                        format!(
                            "{} set aside: its prediction's standardized residual {:.1} (F {:.1}, critical {:.1} at {} %): {needle}",
                            if k == 0 { "laser spot" } else { "range" },
                            t.standardized, t.statistic, t.critical, 100.0 * alpha
                        ),
                    ));
                }
            }
        }
    }
    let p = JointProblem::new(obs, cfg.clone(), usage.clone());
    let mut sol = finish(&p, s_fit, iters);
    sol.tests = tests;
    sol.noise = Some(fit.noise);
    sol
}

/// Whether the spot term is in use at all (the beam is treated as visible).
fn cfg_visible(usage: &Usage) -> bool {
    usage.spot.iter().any(|u| *u)
}

/// Corner RMS of each view whose corners are in use (`None` otherwise).
fn view_corner_rms(res: &[ViewResiduals<f64>], usage: &Usage) -> Vec<Option<f64>> {
    res.iter()
        .enumerate()
        .map(|(i, r)| {
            (usage.corners[i] && !r.corners.is_empty()).then(|| {
                (r.corners
                    .iter()
                    .map(|(_, c)| c[0] * c[0] + c[1] * c[1])
                    .sum::<f64>()
                    / r.corners.len() as f64)
                    .sqrt()
            })
        })
        .collect()
}

/// The worst view by corner RMS when it is beyond 4x the median view (a mis-detected board).
fn worst_view(res: &[ViewResiduals<f64>], usage: &Usage) -> Option<(usize, String)> {
    let rms = view_corner_rms(res, usage);
    let med = median(rms.iter().flatten().copied().collect());
    if rms.iter().flatten().count() <= 4 {
        return None;
    }
    let (i, r) = rms
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.map(|r| (i, r)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    (r > 4.0 * med && r > 0.5).then(|| {
        (i, format!(
            "corner RMS {r:.2} px is {:.0}x the median view ({med:.2} px): board mis-detected? view rejected",
            r / med
        ))
    })
}

/// The paper's cost (eq. 33, fixed weights): the earlier median-based outlier rules.
#[allow(clippy::too_many_arguments)]
fn refine_loop_paper(
    obs: &Observations,
    cfg: Config,
    mut usage: Usage,
    mut s: State,
    opts: &Options,
    warnings: &mut Vec<Warning>,
    mut iters: usize,
    warm: bool,
) -> Solution {
    let n = obs.views.len();
    let mut rejected_rounds = 0;
    let mut pass = 0;
    loop {
        let p = JointProblem::new(obs, cfg.clone(), usage.clone());
        let set = Settings {
            rel_tol: 1e-9,
            abs_tol: 0.0,
            mu0: if pass == 0 && !warm { 1e-4 } else { 1e-8 },
            ..Settings::new(opts.max_iter)
        };
        let (s1, rep) = minimize_with(&p, s.clone(), set);
        iters += rep.iterations;
        s = s1;
        pass += 1;
        let res: Vec<_> = (0..n).map(|i| p.raw_residuals(&s, i)).collect();
        let mut changed = false;
        if pass == 1
            && readmit(
                obs,
                &p,
                &s,
                &linear_usage_candidates(obs, &usage),
                &mut usage,
                warnings,
            )
        {
            changed = true;
        }
        if opts.reject_outliers && rejected_rounds < 3 {
            let rej = find_outliers(obs, &res, &usage, &cfg);
            if !rej.is_empty() {
                rejected_rounds += 1;
                for (i, what, why) in rej {
                    match what {
                        Outlier::View => usage.corners[i] = false,
                        Outlier::Spot => usage.spot[i] = false,
                        Outlier::Range => usage.range[i] = false,
                    }
                    if what == Outlier::View {
                        usage.spot[i] = false;
                        usage.range[i] = false;
                    }
                    warnings.push(Warning::view(&obs.views[i].name, why));
                }
                changed = true;
            }
        }
        if !changed || pass >= 4 {
            let p = JointProblem::new(obs, cfg.clone(), usage.clone());
            return finish(&p, s, iters);
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Outlier {
    View,
    Spot,
    Range,
}

/// Laser measurements present in the data but not in use (linear-stage suspects).
fn linear_usage_candidates(obs: &Observations, usage: &Usage) -> Vec<(usize, Outlier)> {
    let mut out = Vec::new();
    for (i, v) in obs.views.iter().enumerate() {
        if !usage.corners[i] {
            continue;
        }
        if v.laser_px.is_some() && !usage.spot[i] && usage.spot.iter().any(|u| *u) {
            out.push((i, Outlier::Spot));
        }
        if v.range_mm.is_some() && !usage.range[i] && usage.range.iter().any(|u| *u) {
            out.push((i, Outlier::Range));
        }
    }
    out
}

/// Re-admit laser measurements that the (noisier) linear stage set aside but that fit the refined
/// model: within 4 robust standard deviations of the measurements in use. Their warnings go.
fn readmit(
    obs: &Observations,
    p: &JointProblem,
    s: &State,
    cands: &[(usize, Outlier)],
    usage: &mut Usage,
    warnings: &mut Vec<Warning>,
) -> bool {
    if cands.is_empty() {
        return false;
    }
    let res: Vec<_> = (0..obs.views.len())
        .map(|i| p.raw_residuals(s, i))
        .collect();
    let spot_abs: Vec<f64> = res
        .iter()
        .enumerate()
        .filter(|(i, _)| usage.spot[*i])
        .filter_map(|(_, r)| r.spot.map(|x| x[0].hypot(x[1])))
        .collect();
    let range_abs: Vec<f64> = res
        .iter()
        .enumerate()
        .filter(|(i, _)| usage.range[*i])
        .filter_map(|(_, r)| r.range.map(f64::abs))
        .collect();
    // robust sigmas: the median of |2-D Gaussian| is 1.1774 sigma, of |1-D Gaussian| 0.6745 sigma
    let sig_s = (median(spot_abs) / 1.1774).max(0.05);
    let sig_r = (median(range_abs) / 0.6745).max(0.1);
    let mut any = false;
    for &(i, what) in cands {
        let ok = match what {
            Outlier::Spot => res[i].spot.is_some_and(|x| x[0].hypot(x[1]) < 4.0 * sig_s),
            Outlier::Range => res[i].range.is_some_and(|x| x.abs() < 4.0 * sig_r),
            Outlier::View => false,
        };
        if ok {
            any = true;
            let needle = if what == Outlier::Spot {
                "spot not used"
            } else {
                "range not used"
            };
            warnings.retain(|w| {
                !(w.view.as_deref() == Some(obs.views[i].name.as_str())
                    && w.message.contains(needle))
            });
            match what {
                Outlier::Spot => usage.spot[i] = true,
                _ => usage.range[i] = true,
            }
        }
    }
    any
}

/// Outliers by robust scale (median absolute residual): corners of a view, one spot, one range.
fn find_outliers(
    obs: &Observations,
    res: &[ViewResiduals<f64>],
    usage: &Usage,
    _cfg: &Config,
) -> Vec<(usize, Outlier, String)> {
    let mut out = Vec::new();
    let rms = view_corner_rms(res, usage);
    let med = median(rms.iter().flatten().copied().collect());
    let active = rms.iter().flatten().count();
    if active > 4 {
        // the worst view only, one per round: one bad board inflates its neighbours' residuals
        if let Some((i, r)) = rms
            .iter()
            .enumerate()
            .filter_map(|(i, r)| r.map(|r| (i, r)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
        {
            if r > 4.0 * med && r > 0.5 {
                out.push((i, Outlier::View, format!(
                    "corner RMS {r:.2} px is {:.0}x the median view ({med:.2} px): board mis-detected? view rejected",
                    r / med
                )));
            }
        }
    }
    let spots: Vec<(usize, f64)> = res
        .iter()
        .enumerate()
        .filter(|(i, _)| usage.spot[*i])
        .filter_map(|(i, r)| r.spot.map(|s| (i, (s[0] * s[0] + s[1] * s[1]).sqrt())))
        .collect();
    if spots.len() >= 5 {
        let m = median(spots.iter().map(|s| s.1).collect()).max(0.05);
        if let Some(&(i, r)) = spots.iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
            // |2-D Gaussian| has median 1.18 sigma
            if r > 6.0 * m {
                out.push((i, Outlier::Spot, format!(
                    "laser spot residual {r:.2} px is {:.0}x the median ({m:.2} px): reflection or wrong blob? spot not used",
                    r / m
                )));
            }
        }
    }
    let ranges: Vec<(usize, f64)> = res
        .iter()
        .enumerate()
        .filter(|(i, _)| usage.range[*i])
        .filter_map(|(i, r)| r.range.map(|x| (i, x.abs())))
        .collect();
    if ranges.len() >= 6 {
        let m = median(ranges.iter().map(|s| s.1).collect()).max(0.1);
        if let Some(&(i, r)) = ranges.iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
            // |1-D Gaussian| has median 0.67 sigma: 8x median ~ 5.4 sigma
            if r > 8.0 * m && r > 3.0 {
                let v = &obs.views[i];
                out.push((i, Outlier::Range, format!(
                    "range {:.1} mm is {r:.1} mm off the beam-plane intersection ({:.0}x the median residual): range not used",
                    v.range_mm.unwrap_or(f64::NAN),
                    r / m
                )));
            }
        }
    }
    out
}

fn write_up(
    obs: &Observations,
    sol: &Solution,
    lin: &LinearEstimate,
    opts: &Options,
    visible: bool,
    mut warnings: Vec<Warning>,
) -> Calibration {
    let p = JointProblem::new(obs, sol.cfg.clone(), sol.usage.clone());
    let s = &sol.state;
    let cfg = &sol.cfg;
    let camera = camera_of(s, cfg.kind, cfg.tied, cfg.scale);
    let dof = (sol.n_residuals as f64 - sol.n_free as f64).max(1.0);
    let vf = 2.0 * sol.cost / dof;
    let cov = &sol.cov * vf;
    let mut views = Vec::with_capacity(obs.views.len());
    let (mut sum_d, mut sum_d2, mut n_c) = (0.0, 0.0, 0usize);
    let (mut e_dr_sum, mut sp2, mut nsp, mut rr2, mut nrr) = (0.0, 0.0, 0usize, 0.0, 0usize);
    for (i, v) in obs.views.iter().enumerate() {
        let r = p.raw_residuals(s, i);
        let used = sol.usage.corners[i];
        let mut vr = ViewResult {
            name: v.name.clone(),
            used,
            laser_used: sol.usage.spot[i] || sol.usage.range[i],
            spot_used: sol.usage.spot[i],
            range_used: sol.usage.range[i],
            reason: None,
            n_corners: v.n_corners(),
            corner_rms_px: None,
            spot_residual_px: None,
            range_residual_mm: None,
            range_mm: v.range_mm,
            pose: None,
            spot_test: sol.tests.get(i).and_then(|t| t[0].clone()),
            range_test: sol.tests.get(i).and_then(|t| t[1].clone()),
            residuals: vec![],
        };
        if used {
            let d2: Vec<f64> = r
                .corners
                .iter()
                .map(|(_, c)| c[0] * c[0] + c[1] * c[1])
                .collect();
            vr.corner_rms_px = Some((d2.iter().sum::<f64>() / d2.len().max(1) as f64).sqrt());
            for d in &d2 {
                sum_d += d.sqrt();
                sum_d2 += d;
                e_dr_sum += d.sqrt();
            }
            n_c += d2.len();
            vr.residuals = r
                .corners
                .iter()
                .map(|(j, c)| [*j as f64, c[0], c[1]])
                .collect();
            vr.pose = Some(
                (&Pose {
                    r: s.rot[i],
                    t: s.trans[i],
                })
                    .into(),
            );
            if let Some(sp) = r.spot.filter(|_| visible) {
                let d = (sp[0] * sp[0] + sp[1] * sp[1]).sqrt();
                vr.spot_residual_px = Some(d);
                if sol.usage.spot[i] {
                    e_dr_sum += opts.gamma * d;
                    sp2 += d * d;
                    nsp += 1;
                }
            }
            if lin.beam.is_some() {
                vr.range_residual_mm = r.range;
                if let (true, Some(x)) = (sol.usage.range[i], r.range) {
                    rr2 += x * x;
                    nrr += 1;
                }
            }
        }
        vr.reason = warnings
            .iter()
            .rev()
            .find(|w| w.view.as_deref() == Some(&v.name))
            .map(|w| w.message.clone());
        views.push(vr);
    }
    let metrics = Metrics {
        reprojection_rms_px: (sum_d2 / n_c.max(1) as f64).sqrt(),
        e_rp: sum_d / n_c.max(1) as f64,
        e_dr: e_dr_sum / n_c.max(1) as f64,
        spot_rms_px: (nsp > 0).then(|| (sp2 / nsp as f64).sqrt()),
        range_rms_mm: (nrr > 0).then(|| (rr2 / nrr as f64).sqrt()),
        sigma_corner_px: 1.0 / cfg.w_corner,
        sigma_spot_px: 1.0 / cfg.w_spot,
        sigma_range_mm: 1.0 / cfg.w_range,
        iterations: sol.iterations,
        cost: opts.cost,
        noise: sol.noise.clone(),
    };
    let unc = uncertainty_of(&cov, cfg, vf);
    let cam_res = match camera.distortion {
        Distortion::Division(d) => {
            if !cfg.tied {
                let worst = unc.corr_center_principal[0]
                    .abs()
                    .max(unc.corr_center_principal[1].abs());
                if worst > 0.95 {
                    warnings.push(Warning::global(format!(
                        "distortion centre and principal point are {:.0}% correlated: the data barely separate them (std u0 {:.1} px, du {:.1} px); add views with the board near the image corners, or use --center tied",
                        worst * 100.0, unc.cx, unc.distortion_center[0]
                    )));
                }
            }
            CameraResult {
                model: ModelKind::Division,
                image_size: obs.image_size,
                fx: camera.intrinsics.fu,
                fy: camera.intrinsics.fv,
                skew: camera.intrinsics.skew,
                cx: camera.intrinsics.u0,
                cy: camera.intrinsics.v0,
                distortion_center: Some(d.center),
                lambda: Some([d.l1, d.l2]),
                brown: None,
            }
        }
        Distortion::Brown(b) => CameraResult {
            model: ModelKind::Brown,
            image_size: obs.image_size,
            fx: camera.intrinsics.fu,
            fy: camera.intrinsics.fv,
            skew: camera.intrinsics.skew,
            cx: camera.intrinsics.u0,
            cy: camera.intrinsics.v0,
            distortion_center: None,
            lambda: None,
            brown: Some(b.coeffs()),
        },
    };
    let laser = lin.beam.map(|_| {
        let beam = Beam::new(Vector3::new(s.g[I_O], s.g[I_O + 1], s.g[I_O + 2]), s.dir);
        let r = beam.rotation();
        let used: Vec<f64> = obs
            .views
            .iter()
            .enumerate()
            .filter(|(i, _)| sol.usage.range[*i])
            .filter_map(|(_, v)| v.range_mm)
            .collect();
        let span = [
            used.iter().copied().fold(f64::INFINITY, f64::min),
            used.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ];
        LaserResult {
            kind: "1d".into(),
            visible,
            origin: [beam.origin.x, beam.origin.y, beam.origin.z],
            direction: [beam.direction.x, beam.direction.y, beam.direction.z],
            rotation: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
            translation: [beam.origin.x, beam.origin.y, beam.origin.z],
            range_model: match (cfg.fixed[I_RS], cfg.fixed[I_RB]) {
                (true, true) => RangeModel::None,
                (true, false) => RangeModel::Offset,
                (false, true) => RangeModel::Scale,
                (false, false) => RangeModel::OffsetScale,
            },
            range_scale: 1.0 + s.g[I_RS],
            range_offset_mm: s.g[I_RB],
            range_span_mm: span,
        }
    });
    degeneracy_warnings(&cov, &camera, obs.image_size, laser.as_ref(), &mut warnings);
    let used_views = sol.usage.corners.iter().filter(|u| **u).count();
    if used_views < 3 {
        warnings.push(Warning::global(format!(
            "only {used_views} views survived: the result is not trustworthy"
        )));
    }
    Calibration {
        format_version: FORMAT_VERSION,
        status: status_ok(),
        camera: cam_res,
        laser,
        metrics,
        uncertainty: unc,
        views,
        warnings,
        board: obs.board,
        covariance: (0..NG)
            .map(|i| (0..NG).map(|j| cov[(i, j)]).collect())
            .collect(),
        covariance_scale: cfg.scale,
    }
}

/// Standard deviations and correlations from a covariance of the global parameters.
pub fn uncertainty_of(cov: &DMatrix<f64>, cfg: &Config, variance_factor: f64) -> Uncertainty {
    let sd = |k: usize| cov[(k, k)].max(0.0).sqrt();
    let corr = |a: usize, b: usize| {
        let d = (cov[(a, a)] * cov[(b, b)]).sqrt();
        if d > 0.0 {
            cov[(a, b)] / d
        } else {
            0.0
        }
    };
    let sc2 = cfg.scale * cfg.scale;
    let mut unc = Uncertainty {
        fx: sd(I_FU),
        fy: sd(I_FV),
        skew: sd(I_SKEW),
        cx: sd(I_U0),
        cy: sd(I_V0),
        origin_mm: [sd(I_O), sd(I_O + 1), sd(I_O + 2)],
        direction_deg: (cov[(I_DIR, I_DIR)].max(0.0) + cov[(I_DIR + 1, I_DIR + 1)].max(0.0))
            .sqrt()
            .to_degrees(),
        range_scale: sd(I_RS),
        range_offset_mm: sd(I_RB),
        variance_factor,
        ..Default::default()
    };
    match cfg.kind {
        ModelKind::Division => {
            unc.lambda = [sd(I_C) / sc2, sd(I_C + 1) / (sc2 * sc2)];
            if cfg.tied {
                unc.distortion_center = [unc.cx, unc.cy];
                unc.corr_center_principal = [1.0, 1.0];
            } else {
                unc.distortion_center = [sd(I_C + 2), sd(I_C + 3)];
                unc.corr_center_principal = [corr(I_C + 2, I_U0), corr(I_C + 3, I_V0)];
            }
        }
        ModelKind::Brown => {
            unc.brown = [sd(I_C), sd(I_C + 1), sd(I_C + 2), sd(I_C + 3), sd(I_C + 4)]
        }
    }
    unc
}

/// The estimated parameters whose std is not finite or beyond a sane bound: focal length std
/// above 25 % of it, principal point std above the image's larger side, beam origin std above
/// 1 m, direction std above 20 degrees, range scale std above 0.5. `None` when all are
/// determined.
fn undetermined_params(cal: &Calibration, sol: &Solution) -> Option<Error> {
    let fixed = &sol.cfg.fixed;
    let cov = &cal.covariance;
    let sd = |k: usize| cov[k][k].max(0.0).sqrt();
    let finite = |k: usize| cov[k][k].is_finite();
    let f = cal.camera.fx.abs().max(1.0);
    let side = cal.camera.image_size[0].max(cal.camera.image_size[1]) as f64;
    let mut bad = Vec::new();
    let mut check = |k: usize, limit: f64, name: &str, unit: &str| {
        if !fixed[k] && (!finite(k) || sd(k) > limit) {
            bad.push(format!(
                "{name} (std {:.3e} {unit}, limit {limit:.3e})",
                sd(k)
            ));
        }
    };
    check(I_FU, 0.25 * f, "fx", "px");
    check(I_FV, 0.25 * f, "fy", "px");
    check(I_U0, side, "cx", "px");
    check(I_V0, side, "cy", "px");
    if cal.laser.is_some() {
        for (k, n) in [
            (I_O, "origin x"),
            (I_O + 1, "origin y"),
            (I_O + 2, "origin z"),
        ] {
            check(k, 1000.0, n, "mm");
        }
        check(I_RS, 0.5, "range scale", "");
        let dir = (cov[I_DIR][I_DIR].max(0.0) + cov[I_DIR + 1][I_DIR + 1].max(0.0)).sqrt();
        if !fixed[I_DIR] && (!dir.is_finite() || dir.to_degrees() > 20.0) {
            bad.push(format!(
                "beam direction (std {:.3e} deg, limit 20)",
                dir.to_degrees()
            ));
        }
    }
    if cov.iter().flatten().any(|x| !x.is_finite()) && bad.is_empty() {
        bad.push("the normal equations are singular".into());
    }
    (!bad.is_empty()).then(|| Error::Undetermined {
        params: bad.join(", "),
        cause: "the views do not determine them (identical or nearly parallel boards, or too few views)".into(),
        fix: "take views with the board tilted 20-45 degrees about different axes and at several distances".into(),
    })
}

/// The Cramer-Rao bound of this model for simulated data: the covariance of the ML estimate at the
/// true parameters with the true noise levels (same Jacobian code as the refinement), as standard
/// deviations. Every view with a spot (and a range) contributes, as in the simulation.
pub fn cramer_rao(
    obs: &Observations,
    truth: &crate::sim::Truth,
    noise: &crate::sim::Noise,
    opts: &Options,
) -> Option<(Uncertainty, DMatrix<f64>)> {
    let n = obs.views.len();
    let [w, h] = obs.image_size;
    let scale = 0.5 * ((w as f64).powi(2) + (h as f64).powi(2)).sqrt();
    let tied = opts.model.center == CenterMode::Tied;
    let g = globals_of(&truth.camera, &truth.beam, scale);
    let poses: Vec<Pose> = truth.poses.iter().map(Pose::from).collect();
    let state = State {
        g,
        dir: truth.beam.direction,
        rot: poses.iter().map(|p| p.r).collect(),
        trans: poses.iter().map(|p| p.t).collect(),
    };
    let mut fixed = model_fixed(&opts.model);
    fixed[I_RS] = matches!(opts.range_model, RangeModel::None | RangeModel::Offset);
    fixed[I_RB] = matches!(opts.range_model, RangeModel::None | RangeModel::Scale);
    let cfg = Config {
        kind: opts.model.kind,
        tied,
        scale,
        fixed,
        w_corner: 1.0 / noise.corner_px.max(1e-9),
        w_spot: 1.0 / noise.spot_px.max(1e-9),
        w_range: 1.0 / noise.range_mm.max(1e-9),
        huber: None,
    };
    let usage = Usage {
        corners: vec![true; n],
        spot: obs.views.iter().map(|v| v.laser_px.is_some()).collect(),
        range: obs.views.iter().map(|v| v.range_mm.is_some()).collect(),
    };
    let p = JointProblem::new(obs, cfg.clone(), usage);
    let mut ne = Normal::zeros(NG, n);
    p.linearize(&state, &mut ne);
    ne.fix(&fixed);
    let (cov, _) = covariance(&ne, &fixed)?;
    Some((uncertainty_of(&cov, &cfg, 1.0), cov))
}

/// Degeneracy read off the refined covariance (not thresholds on the inputs): a parameter whose
/// standard deviation is a large fraction of its range is unobserved by these views.
fn degeneracy_warnings(
    cov: &DMatrix<f64>,
    camera: &Camera,
    image_size: [u32; 2],
    laser: Option<&LaserResult>,
    warnings: &mut Vec<Warning>,
) {
    if cov.iter().any(|x| !x.is_finite()) {
        warnings.push(Warning::global(
            "degenerate: the normal equations are singular, some parameter is not determined by these views; vary the board tilt and distance".into(),
        ));
        return;
    }
    let sd = |k: usize| cov[(k, k)].max(0.0).sqrt();
    let f = camera.intrinsics.fu;
    if sd(I_FU) / f > 0.05 || sd(I_FV) / f > 0.05 {
        warnings.push(Warning::global(format!(
            "degenerate: focal length unobserved (std {:.1} px = {:.1}%): boards nearly parallel to each other; tilt the board 20-45 degrees about different axes",
            sd(I_FU),
            100.0 * sd(I_FU) / f
        )));
    }
    let w = image_size[0].max(image_size[1]) as f64;
    if sd(I_U0) > 0.02 * w || sd(I_V0) > 0.02 * w {
        warnings.push(Warning::global(format!(
            "degenerate: principal point poorly observed (std {:.1}, {:.1} px): boards nearly parallel to each other; tilt the board about both image axes",
            sd(I_U0),
            sd(I_V0)
        )));
    }
    if let Some(l) = laser {
        let d = Vector3::from(l.direction);
        let so = cov.fixed_view::<3, 3>(I_O, I_O).into_owned();
        let along = (d.transpose() * so * d)[(0, 0)].max(0.0).sqrt();
        let dir = (cov[(I_DIR, I_DIR)].max(0.0) + cov[(I_DIR + 1, I_DIR + 1)].max(0.0))
            .sqrt()
            .to_degrees();
        if dir > 5.0 {
            warnings.push(Warning::global(format!(
                "degenerate: beam direction unobserved (std {dir:.1} deg): the spots are too close together; place the board at several distances along the beam"
            )));
        }
        if along > 50.0 {
            warnings.push(Warning::global(format!(
                "degenerate: beam origin along the beam unobserved (std {along:.0} mm): vary the board distance between views"
            )));
        }
    }
}

/// The range model actually fitted for a 1-D LRF (an offset folds into the beam origin).
pub fn effective_range_model(m: RangeModel, one_d: bool) -> RangeModel {
    match (m, one_d) {
        (RangeModel::Offset, true) => RangeModel::None,
        (RangeModel::OffsetScale, true) => RangeModel::Scale,
        (m, _) => m,
    }
}

#[cfg(test)]
mod range_model_text {
    use super::RangeModel;

    #[test]
    fn a_fixed_term_is_said_to_be_fixed_not_given_a_zero_std() {
        let s = RangeModel::Scale.describe(1.02485, 0.00382, 0.0, 0.0);
        assert_eq!(s, "scale: scale 1.02485 +- 0.00382 (offset fixed at 0)");
        assert!(!RangeModel::Offset
            .describe(1.0, 0.0, 3.1, 0.4)
            .contains("+- 0.0000"));
        assert!(RangeModel::OffsetScale
            .describe(1.01, 0.002, 3.1, 0.4)
            .contains("offset 3.10 +- 0.40 mm"));
    }
}
