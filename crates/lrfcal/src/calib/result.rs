//! The result file: [`Calibration`] (camera, laser, metrics, uncertainty, views, warnings).

use super::*;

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
    /// Corner noise (px): the weight `1 / sigma` of eq. 33's corner term. `None`: not reported.
    pub corner_px: Option<NoiseLevel>,
    /// Spot noise (px): the weight of eq. 33's spot term (the paper's fixed `gamma` replaced by
    /// the maximum-likelihood one). `None`: no spot entered.
    pub spot_px: Option<NoiseLevel>,
    /// Range noise (mm): the weight of the range residual. `None`: no range entered.
    pub range_mm: Option<NoiseLevel>,
    /// False-alarm rate per datum of the outlier tests.
    pub outlier_alpha: f64,
    /// Per view (in view order; `None` for a view not in use): its own corner sigma (px), when
    /// the views' corner noise differs (Bartlett's test at `VIEW_NOISE_ALPHA`: the views
    /// then are variance components of their own); absent when one pooled corner sigma
    /// (`corner_px`) is used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corner_px_per_view: Option<Vec<Option<f64>>>,
    /// Bartlett's test of equal corner noise over the views: the p-value (a small one: the
    /// views differ).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corner_views_equal_p: Option<f64>,
}

/// Camera part of the result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CameraResult {
    /// Distortion model (`division` of paper eq. 2, or `brown`).
    pub model: ModelKind,
    /// Image width and height (px).
    pub image_size: [u32; 2],
    /// Focal length along x, `fu` of `K` (px).
    pub fx: f64,
    /// Focal length along y, `fv` of `K` (px).
    pub fy: f64,
    /// Skew `s` of `K` (px; 0 unless the model frees it).
    pub skew: f64,
    /// Principal point x, `u0` of `K` (px).
    pub cx: f64,
    /// Principal point y, `v0` of `K` (px).
    pub cy: f64,
    /// Division model: the distortion centre `e = (du, dv)` of eq. 2 (px), its own point, not
    /// the principal point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion_center: Option<[f64; 2]>,
    /// Division model: `[l1 (px^-2), l2 (px^-4)]` of eq. 2,
    /// `x_u - e = (x_d - e) / (1 + l1 r_d^2 + l2 r_d^4)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<[f64; 2]>,
    /// Brown model: OpenCV `[k1, k2, p1, p2, k3]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brown: Option<[f64; 5]>,
}

impl CameraResult {
    /// The camera model of this result.
    pub fn camera(&self) -> Camera {
        let intrinsics = Intrinsics::new(self.fx, self.fy, self.skew, self.cx, self.cy);
        let distortion = match self.model {
            ModelKind::Division => {
                let e = self.distortion_center.unwrap_or([self.cx, self.cy]);
                let l = self.lambda.unwrap_or([0.0, 0.0]);
                Distortion::Division(Division::new(e, l[0], l[1]))
            }
            ModelKind::Brown => {
                Distortion::Brown(Brown::from_coeffs(self.brown.unwrap_or([0.0; 5])))
            }
        };
        Camera {
            intrinsics,
            distortion,
        }
    }

    /// The result part of a camera.
    pub fn of_camera(camera: &Camera, image_size: [u32; 2]) -> Self {
        let k = &camera.intrinsics;
        let (model, distortion_center, lambda, brown) = match &camera.distortion {
            Distortion::Division(d) => (
                ModelKind::Division,
                Some(d.center),
                Some([d.l1, d.l2]),
                None,
            ),
            Distortion::Brown(b) => (ModelKind::Brown, None, None, Some(b.coeffs())),
        };
        Self {
            model,
            image_size,
            fx: k.fu,
            fy: k.fv,
            skew: k.skew,
            cx: k.u0,
            cy: k.v0,
            distortion_center,
            lambda,
            brown,
        }
    }
}

/// Laser part of the result. `rotation`/`translation` map laser to camera: `X_c = R X_l + t`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LaserResult {
    /// Which sensor: `1d`, `2d` or `3d`.
    pub kind: crate::laser::LaserKind,
    /// 1-D: the spot is seen in the images (eq. 33's spot term entered); false for an invisible
    /// beam (found from board planes and ranges alone) and for a scanner.
    pub visible: bool,
    /// 1-D: beam origin `O` in the camera frame (mm), the point of range zero; a scanner: its
    /// optical centre (= `translation`).
    pub origin: [f64; 3],
    /// 1-D: unit beam direction `d` in the camera frame (the beam is `O + rho d`, eq. 28-32); a
    /// scanner: its z axis in the camera frame.
    pub direction: [f64; 3],
    /// Laser-to-camera rotation `R_l2c` (row-major). 1-D: derived from `d` by the stated
    /// convention (`R = I` for `d = Z_c`; the roll about the beam is not observable).
    pub rotation: [[f64; 3]; 3],
    /// Laser-to-camera translation `t_l2c` (mm; 1-D: `O`).
    pub translation: [f64; 3],
    /// Range model fitted: `measured = range_scale * true + range_offset_mm`.
    pub range_model: RangeModel,
    /// Range scale `s` of the range model (1 when not fitted).
    pub range_scale: f64,
    /// Range offset `b` of the range model (mm; 0 when not fitted).
    pub range_offset_mm: f64,
    /// Span of the ranges used (mm).
    pub range_span_mm: [f64; 2],
}

/// Residual metrics of a 1-D result (paper eq. 35, 37) and the noise levels used as weights.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// RMS corner reprojection error over the used views (px).
    pub reprojection_rms_px: f64,
    /// Mean corner reprojection distance (eq. 37).
    #[serde(rename = "E_rp")]
    pub e_rp: f64,
    /// Eq. 35: mean over corners of (corner distance + gamma * spot distance per view).
    #[serde(rename = "E_dr")]
    pub e_dr: f64,
    /// RMS distance of the predicted spot (the beam meeting board plane `i`, projected) to the
    /// detected spot pixel (px); `None` without spots.
    pub spot_rms_px: Option<f64>,
    /// RMS range residual, measured minus predicted range along the beam (mm); `None` without
    /// ranges.
    pub range_rms_mm: Option<f64>,
    /// Corner noise used as weight (px, estimated or given).
    pub sigma_corner_px: f64,
    /// Spot noise used as weight (px).
    pub sigma_spot_px: f64,
    /// Range noise used as weight (mm).
    pub sigma_range_mm: f64,
    /// Levenberg-Marquardt iterations of the refinement (0: the linear estimate reported).
    pub iterations: usize,
    /// The cost refined: maximum likelihood or the paper's eq. 33.
    pub cost: CostKind,
    /// How the noise levels above were obtained.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseReport>,
}

/// Standard deviations (1 sigma) of the estimated parameters (0 when fixed).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Uncertainty {
    /// Std of `fx` (px).
    pub fx: f64,
    /// Std of `fy` (px).
    pub fy: f64,
    /// Std of the skew (px).
    pub skew: f64,
    /// Std of `cx` (px).
    pub cx: f64,
    /// Std of `cy` (px).
    pub cy: f64,
    /// Std of the distortion centre `(du, dv)` (px).
    pub distortion_center: [f64; 2],
    /// Std of `[l1 (px^-2), l2 (px^-4)]`.
    pub lambda: [f64; 2],
    /// Std of the Brown coefficients `[k1, k2, p1, p2, k3]`.
    pub brown: [f64; 5],
    /// Std of the beam origin `O` along the camera axes (mm).
    pub origin_mm: [f64; 3],
    /// Direction uncertainty as an angle (deg, 1 sigma, root of the two tangent variances).
    pub direction_deg: f64,
    /// Std of the range scale.
    pub range_scale: f64,
    /// Std of the range offset (mm).
    pub range_offset_mm: f64,
    /// Correlation of du with u0 and of dv with v0 (near +-1: the data cannot separate them).
    pub corr_center_principal: [f64; 2],
    /// Residual variance factor the covariance was scaled by.
    pub variance_factor: f64,
}

/// What the per-view record of every laser kind holds ([`ViewResult`], [`crate::lrf::LrfViewResult`],
/// flattened into each entry of the file's `views` and reached through `Deref`): the view, whether
/// its corners and its laser data entered the refinement, why not, its corners and its pose.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ViewBase {
    /// The view's name (its image file stem or the name in the observation file).
    pub name: String,
    /// The view's corners entered the refinement (its board pose is estimated); false: rejected
    /// or unusable, see `reason`.
    pub used: bool,
    /// Its laser data entered the refinement (1-D: the spot or the range; a scanner: board
    /// points).
    pub laser_used: bool,
    /// Why the view (or its laser data) was not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Corners detected in the view.
    pub n_corners: usize,
    /// RMS corner reprojection error of the view (px); `None` when not used.
    pub corner_rms_px: Option<f64>,
    /// Board-to-camera pose `(R_i, t_i)` of the view (eq. 27, refined); `None` when not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseRecord>,
}

/// `Deref` to the [`ViewBase`] at `$t.base` (invoked beside each view type, so that `calib`
/// names no laser kind's module).
macro_rules! view_base {
    ($($t:ty),+) => {$(
        impl std::ops::Deref for $t {
            type Target = $crate::calib::ViewBase;
            fn deref(&self) -> &$crate::calib::ViewBase {
                &self.base
            }
        }
        impl std::ops::DerefMut for $t {
            fn deref_mut(&mut self) -> &mut $crate::calib::ViewBase {
                &mut self.base
            }
        }
    )+};
}
pub(crate) use view_base;
view_base!(ViewResult);

/// Per-view outcome of a 1-D result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ViewResult {
    /// Name, use, corners and pose (the fields of every laser kind).
    #[serde(flatten)]
    pub base: ViewBase,
    /// The spot pixel entered the refinement.
    #[serde(default)]
    pub spot_used: bool,
    /// The range entered the refinement.
    #[serde(default)]
    pub range_used: bool,
    /// Distance of the predicted to the detected spot pixel (px).
    pub spot_residual_px: Option<f64>,
    /// Measured minus predicted range (mm).
    pub range_residual_mm: Option<f64>,
    /// The measured range (mm).
    pub range_mm: Option<f64>,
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

/// The user-facing label of global parameter `k` for camera model `kind`: the generic
/// distortion slots `c0..c4` by their meaning (division: `l1 l2 du dv`; Brown, OpenCV's order:
/// `k1 k2 p1 p2 k3`), `fx fy cx cy` for the pinhole, otherwise [`PARAM_NAMES`].
pub fn param_label(k: usize, kind: ModelKind) -> &'static str {
    const PINHOLE: [&str; 5] = ["fx", "fy", "skew", "cx", "cy"];
    const DIVISION: [&str; 5] = ["l1", "l2", "du", "dv", "c4"];
    const BROWN: [&str; 5] = ["k1", "k2", "p1", "p2", "k3"];
    match k {
        0..=4 => PINHOLE[k],
        5..=9 => match kind {
            ModelKind::Division => DIVISION[k - 5],
            ModelKind::Brown => BROWN[k - 5],
        },
        _ => PARAM_NAMES.get(k).copied().unwrap_or("?"),
    }
}

/// What a laser kind puts into the one [`Calibration`]: its `laser` part, its `metrics`, its
/// per-view record and its own top-level fields (flattened into the file, reached through
/// `Deref`). The 1-D beam is [`BeamParts`], a 2-D / 3-D scanner [`crate::lrf::ScanParts`].
pub trait ResultKind: Clone + std::fmt::Debug {
    /// The `laser` part (its `kind` names the sensor: `1d`, `2d`, `3d`).
    type Laser: Clone + std::fmt::Debug + Serialize + serde::de::DeserializeOwned;
    /// The `metrics` part.
    type Metrics: Clone + std::fmt::Debug + Serialize + serde::de::DeserializeOwned;
    /// One entry of `views` (its [`ViewBase`] through `Deref`).
    type View: Clone
        + std::fmt::Debug
        + Serialize
        + serde::de::DeserializeOwned
        + std::ops::Deref<Target = ViewBase>;
    /// The kind's own top-level fields.
    type Extra: Clone + std::fmt::Debug + Serialize + serde::de::DeserializeOwned;
}

/// The parts of a 1-D (single-beam) result.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BeamParts;

impl ResultKind for BeamParts {
    type Laser = Option<LaserResult>;
    type Metrics = Metrics;
    type View = ViewResult;
    type Extra = BeamExtra;
}

/// Top-level fields of a 1-D result.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BeamExtra {
    /// `S` of the division coefficients `c0 = l1 S^2, c1 = l2 S^4` in [`Calibration::covariance`].
    pub covariance_scale: f64,
}

/// The calibration result (the result JSON) of every laser kind: `Calibration` (the default,
/// [`BeamParts`]) for the 1-D beam, [`crate::lrf::LrfCalibration`] (`Calibration<ScanParts>`) for
/// 2-D / 3-D scanners. The kind's own top-level fields ([`ResultKind::Extra`]) are flattened into
/// the file and reached through `Deref` (`cal.covariance_scale`, `cal.camera_only`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Calibration<K: ResultKind = BeamParts> {
    /// Result format version ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// `ok`, or `degenerate` (some estimated parameter not determined; written only with
    /// `--allow-degenerate`).
    #[serde(default = "status_ok")]
    pub status: String,
    /// The camera.
    pub camera: CameraResult,
    /// The laser (1-D: `None` when not calibrated).
    pub laser: K::Laser,
    /// Residual metrics and noise levels.
    pub metrics: K::Metrics,
    /// Camera (and, for the 1-D beam, laser) standard deviations of the joint solve.
    pub uncertainty: Uncertainty,
    /// Per-view outcome, in view order.
    pub views: Vec<K::View>,
    /// What changes the result or its trust, one by one.
    pub warnings: Vec<Warning>,
    /// Routine warnings (saturated spot pixels fitted as censored, unrefined corners left out,
    /// the orientation convention), counted in one entry per kind with the views they name.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub routine: Vec<crate::error::RoutineNote>,
    /// The board.
    pub board: crate::obs::Board,
    /// Covariance of the global parameters in the joint problem's layout
    /// ([`crate::refine::joint`]: camera | laser block | range model; 1-D: [`PARAM_NAMES`],
    /// division `c0, c1` are `l1 S^2, l2 S^4` with `S = covariance_scale`).
    pub covariance: Vec<Vec<f64>>,
    /// The kind's own fields.
    #[serde(flatten)]
    pub extra: K::Extra,
}

impl<K: ResultKind> std::ops::Deref for Calibration<K> {
    type Target = K::Extra;
    fn deref(&self) -> &K::Extra {
        &self.extra
    }
}

impl<K: ResultKind> std::ops::DerefMut for Calibration<K> {
    fn deref_mut(&mut self) -> &mut K::Extra {
        &mut self.extra
    }
}

impl<K: ResultKind> Calibration<K> {
    /// The camera model.
    pub fn camera(&self) -> Camera {
        self.camera.camera()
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

/// The default `status` of a result file.
pub(crate) fn status_ok() -> String {
    "ok".into()
}

/// A matrix as the rows the result files store (`covariance`).
pub fn matrix_rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

impl Calibration {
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
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The warning labels name what the user sees in the camera table: the division slots are
    /// l1 l2 du dv, Brown's OpenCV's k1 k2 p1 p2 k3, the rest as in the covariance layout.
    #[test]
    fn parameter_labels_follow_the_camera_model() {
        let div: Vec<&str> = (0..9)
            .map(|k| param_label(k, ModelKind::Division))
            .collect();
        assert_eq!(
            div,
            ["fx", "fy", "skew", "cx", "cy", "l1", "l2", "du", "dv"]
        );
        let brown: Vec<&str> = (5..10).map(|k| param_label(k, ModelKind::Brown)).collect();
        assert_eq!(brown, ["k1", "k2", "p1", "p2", "k3"]);
        for (k, name) in PARAM_NAMES.iter().enumerate().skip(10) {
            assert_eq!(param_label(k, ModelKind::Division), *name);
        }
        assert_eq!(param_label(NG, ModelKind::Brown), "?");
    }

    fn keys(v: &serde_json::Value) -> Vec<String> {
        let mut k: Vec<String> = v
            .as_object()
            .map(|o| o.keys().cloned().collect())
            .unwrap_or_default();
        k.sort();
        k
    }

    /// A 1-D result file written before the one generic [`Calibration`] reads back, with its
    /// kind's own field (`covariance_scale`) reached through `Deref`, and writes the same keys.
    #[test]
    fn a_one_d_result_of_the_old_layout_reads_back_with_the_same_keys() {
        let text = include_str!("../../../../fuzz/corpus/result/result0.json");
        let old: serde_json::Value = serde_json::from_str(text).expect("json");
        let cal: Calibration = serde_json::from_str(text).expect("a 1-D result");
        assert_eq!(cal.covariance_scale, 640.0);
        assert_eq!(
            cal.laser.as_ref().map(|l| l.kind),
            Some(crate::laser::LaserKind::OneD)
        );
        let back = serde_json::to_value(&cal).expect("write");
        // `status` is written now (absent in the old file: default `ok`)
        let mut want = keys(&old);
        want.push("status".into());
        want.sort();
        assert_eq!(keys(&back), want);
        assert_eq!(back["covariance_scale"], old["covariance_scale"]);
        assert_eq!(back["covariance"], old["covariance"]);
        // a scanner's fields are not a 1-D result's
        assert!(back.get("camera_only").is_none());
    }
}

// --- Range-model selection (paper eq. 33's range term through `measured = s * true + b`) ---
// The result of [`crate::validate::select_range_model`] (1-D beam) and of
// [`crate::lrf::select_range_model_scans`] (2-D / 3-D scanners): here, below both.

/// One fitted range model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RangeModelFit {
    /// The range model fitted.
    pub model: RangeModel,
    /// Range terms estimated (0-2).
    pub terms: usize,
    /// False for an offset on a 1-D beam (see the module doc): reported, never chosen.
    pub identifiable: bool,
    /// `1/2 sum (r / sigma)^2` with the common weights.
    pub cost: f64,
    /// Akaike information criterion, `2 cost + 2 k`.
    pub aic: f64,
    /// Bayesian information criterion, `2 cost + k ln n` (`n`: the range readings).
    pub bic: f64,
    /// Estimated range scale.
    pub range_scale: f64,
    /// Its formal std.
    pub range_scale_std: f64,
    /// Estimated range offset (mm).
    pub range_offset_mm: f64,
    /// Its formal std (mm).
    pub range_offset_std_mm: f64,
    /// Beam origin (mm, camera frame).
    pub origin_mm: [f64; 3],
    /// RMS of the range residuals (mm).
    pub range_rms_mm: Option<f64>,
    /// Why the fit is special (not identifiable, failed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A likelihood-ratio test of one term.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrTest {
    /// The term tested (`offset`, `scale`).
    pub term: String,
    /// The model without the term.
    pub restricted: RangeModel,
    /// The model with it.
    pub full: RangeModel,
    /// `2 (cost_restricted - cost_full)`.
    pub statistic: f64,
    /// Degrees of freedom of the test (terms added).
    pub dof: usize,
    /// `P(chi2(dof) > statistic)`.
    pub p_value: f64,
}

/// Result of the selection.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RangeModelSelection {
    /// The model chosen.
    pub chosen: RangeModel,
    /// The criterion it was chosen by (`BIC`).
    pub criterion: String,
    /// Every model fitted.
    pub fits: Vec<RangeModelFit>,
    /// Likelihood-ratio tests of each term.
    pub tests: Vec<LrTest>,
    /// Noise levels of the common weights: range sigma estimated from the largest model's range
    /// residuals, corner and spot sigma as that fit estimated them.
    pub sigma_range_mm: f64,
    /// Corner noise of the common weights (px).
    pub sigma_corner_px: f64,
    /// Spot noise of the common weights (px).
    pub sigma_spot_px: f64,
    /// Residuals counted.
    pub n_residuals: usize,
    /// Range readings used: the `n` of BIC's `k ln n` penalty (only the ranges inform the range
    /// terms).
    pub n_ranges: usize,
    /// What the selection noticed (a model not fitted, a term not identifiable).
    pub notes: Vec<String>,
}

/// Spelling of a range model in tables (`none`, `offset`, `scale`, `offset+scale`).
pub fn model_name(m: RangeModel) -> &'static str {
    match m {
        RangeModel::None => "none",
        RangeModel::Offset => "offset",
        RangeModel::Scale => "scale",
        RangeModel::OffsetScale => "offset+scale",
    }
}

impl RangeModelSelection {
    /// The fit of `model`, when it was fitted.
    pub fn fit(&self, model: RangeModel) -> Option<&RangeModelFit> {
        self.fits.iter().find(|f| f.model == model)
    }

    /// One line for the calibration's warnings / summary.
    pub fn verdict(&self) -> String {
        let tests = self
            .tests
            .iter()
            .map(|t| format!("{} LR {:.1} (p {:.2e})", t.term, t.statistic, t.p_value))
            .collect::<Vec<_>>()
            .join(", ");
        format!(
            "range model auto: {} chosen by {} (range sigma {:.2} mm); {tests}",
            model_name(self.chosen),
            self.criterion,
            self.sigma_range_mm
        )
    }

    /// Plain-text table of the fits and tests.
    pub fn table(&self) -> String {
        let mut s = format!(
            "range model selection (common weights: corner {:.3} px, spot {:.3} px, range {:.2} mm; {} residuals, {} ranges)\n{:<13} {:>5} {:>12} {:>10} {:>10} {:>18} {:>18} {:>10}\n",
            self.sigma_corner_px, self.sigma_spot_px, self.sigma_range_mm, self.n_residuals, self.n_ranges,
            "model", "terms", "cost", "AIC", "BIC", "scale", "offset mm", "range rms"
        );
        for f in &self.fits {
            s.push_str(&format!(
                "{:<13} {:>5} {:>12.2} {:>10.2} {:>10.2} {:>9.5}+-{:<7.5} {:>9.2}+-{:<7.2} {:>10.2}{}{}\n",
                model_name(f.model),
                f.terms,
                f.cost,
                f.aic,
                f.bic,
                f.range_scale,
                f.range_scale_std,
                f.range_offset_mm,
                f.range_offset_std_mm,
                f.range_rms_mm.unwrap_or(f64::NAN),
                if f.model == self.chosen { "  <- chosen" } else { "" },
                if f.identifiable { "" } else { "  (not identifiable)" }
            ));
        }
        for t in &self.tests {
            s.push_str(&format!(
                "LR test {:<20} ({} vs {}): 2 dcost = {:.2}, dof {}, p = {:.3e}\n",
                t.term,
                model_name(t.restricted),
                model_name(t.full),
                t.statistic,
                t.dof,
                t.p_value
            ));
        }
        for n in &self.notes {
            s.push_str(&format!("note: {n}\n"));
        }
        s
    }
}
