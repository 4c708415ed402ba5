//! Options of a calibration run: camera model, cost, laser mode, range model, outlier policy.

use super::*;

/// Result file format version.
pub const FORMAT_VERSION: u32 = 1;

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
    /// Visible in the images: a spot pixel is expected in every view with a range (paper eq. 33's spot term).
    Visible,
    /// Not seen by the camera: the beam is found from the board planes and ranges alone (paper section 4.3).
    Invisible,
}

/// Range model `measured = scale * true + offset`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RangeModel {
    /// No range model: `measured = true` (scale 1, offset 0).
    #[default]
    None,
    /// A range offset: `measured = true + offset` (folds into the beam origin for a 1-D LRF).
    Offset,
    /// A range scale: `measured = scale * true`.
    Scale,
    /// Both: `measured = scale * true + offset`.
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
    /// Camera model: distortion kind, skew, distortion centre, coefficients.
    pub model: ModelOptions,
    /// Refinement cost (maximum likelihood or the paper's eq. 33).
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
    /// Give each view's corners their own noise level when Bartlett's test says the views'
    /// corner noise differs (at [`crate::calib::VIEW_NOISE_ALPHA`]; default); `false`: one
    /// corner sigma for every view.
    #[serde(default = "yes")]
    pub corner_noise_per_view: bool,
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
    /// How the laser is seen (spot visible, invisible, or decided from the data).
    pub laser: LaserMode,
    /// Range model fitted (with [`Options::range_model_auto`]: the starting choice).
    pub range_model: RangeModel,
    /// Iteration limit of the Levenberg-Marquardt refinement.
    pub max_iter: usize,
    /// RANSAC inlier threshold of the invisible-beam solve (mm); 0 (default): derived from the
    /// data (least median of squares scale, [`crate::init::laser::beam_from_planes_ransac`]).
    pub ransac_threshold_mm: f64,
    /// Skip the refinement: report the linear estimate.
    pub linear_only: bool,
    /// Invisible beam: start the range outlier tests from a least-trimmed-squares beam on the
    /// corners' board poses (`calib/range_start.rs`), against gross ranges that mask
    /// each other. On by default: it catches about twice as many planted gross ranges on the
    /// wide and altimeter rigs and keeps at most 1 % of the good ranges out on clean sets
    /// (docs/robust.md, "The robust range start is the default"). The bootstrap resamples with
    /// the full fit's outlier decisions fixed ([`crate::validate::BootstrapOptions`]), so the
    /// start runs once per bootstrap, not per resample.
    #[serde(default = "yes")]
    pub robust_range_start: bool,
    /// Pseudo-degrees of freedom of `sigma_range_mm` as a prior on the range noise (issue 13,
    /// item 4). `0` (default): no prior, the range noise comes from the data alone (or is
    /// `sigma_range_mm` when `estimate_range_noise` is false). `nu0 > 0` with
    /// `estimate_range_noise`: the variance-component estimate becomes
    /// `sigma^2 = (sum e^2 + nu0 sigma_range_mm^2) / (r + nu0)` (the prior counts as `nu0`
    /// residuals of variance `sigma_range_mm^2`; the conjugate scaled-inverse-chi-square
    /// prior), and the outlier tests take `r + nu0` degrees of freedom. The CLI flag that sets
    /// it belongs to the CLI (`--range-sigma MM` with a dof).
    #[serde(default)]
    pub range_sigma_prior_dof: f64,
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
            corner_noise_per_view: true,
            camera_only: false,
            allow_degenerate: false,
            huber: None,
            reject_outliers: true,
            laser: LaserMode::Auto,
            range_model: RangeModel::None,
            max_iter: 100,
            ransac_threshold_mm: 0.0,
            linear_only: false,
            robust_range_start: true,
            range_sigma_prior_dof: 0.0,
        }
    }
}

/// What a user sets for a run (the CLI's flags, the Python keywords): checked and mapped to
/// [`Options`] in one place ([`RunSettings::options`]), so that both front ends refuse the same
/// values with the same reason. The Python package fills it from JSON (the enums in their serde
/// spelling).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    /// Distortion model.
    pub model: crate::camera::ModelKind,
    /// Cost of the refinement.
    pub cost: CostKind,
    /// Spot weight of the paper's cost (eq. 33).
    pub gamma: f64,
    /// Distortion centre free or tied to the principal point.
    pub center: CenterMode,
    /// Estimate the skew.
    pub skew: bool,
    /// One distortion coefficient instead of two.
    pub one_coeff: bool,
    /// Imposed range noise (mm); `None`: estimated.
    pub range_sigma: Option<f64>,
    /// With `range_sigma`: not imposed but a prior worth this many residuals, pooled with the
    /// data's variance-component estimate ([`Options::range_sigma_prior_dof`]).
    pub range_sigma_dof: Option<f64>,
    /// False-alarm rate of the outlier test.
    pub outlier_alpha: f64,
    /// Calibrate the camera alone.
    pub camera_only: bool,
    /// Report a result whose parameters are not all determined.
    pub allow_degenerate: bool,
    /// Huber threshold (`None`: plain least squares).
    pub huber: Option<f64>,
    /// Keep the outliers (no rejection).
    pub keep_outliers: bool,
    /// How the laser is seen.
    pub laser: LaserMode,
    /// Range model.
    pub range_model: RangeModel,
    /// Choose the range model from the data ([`Options::range_model_auto`]).
    pub range_model_auto: bool,
    /// Report the linear estimate.
    pub linear_only: bool,
}

/// A setting out of its range: its name (snake_case, as the Python keyword; the CLI flag is
/// [`SettingError::flag`]), the value given and what it must be.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{setting}={value} {must}")]
pub struct SettingError {
    /// The setting's name.
    pub setting: &'static str,
    /// The value given.
    pub value: f64,
    /// What it must be ("must be positive").
    pub must: &'static str,
}

impl SettingError {
    /// The message with the CLI's flag: `--range-sigma -1 must be a positive number of mm`.
    pub fn flag(&self) -> String {
        format!(
            "--{} {} {}",
            self.setting.replace('_', "-"),
            self.value,
            self.must
        )
    }
}

impl RunSettings {
    /// The [`Options`] of these settings, after the range checks (in this order: range sigma,
    /// outlier alpha, gamma, Huber).
    pub fn options(&self) -> std::result::Result<Options, SettingError> {
        let err = |setting, value, must| {
            Err(SettingError {
                setting,
                value,
                must,
            })
        };
        if let Some(rs) = self.range_sigma {
            if !(rs.is_finite() && rs > 0.0) {
                return err("range_sigma", rs, "must be a positive number of mm");
            }
        }
        if let Some(nu) = self.range_sigma_dof {
            if self.range_sigma.is_none() {
                return err(
                    "range_sigma_dof",
                    nu,
                    "needs the range sigma it is a prior on",
                );
            }
            if !(nu.is_finite() && nu > 0.0) {
                return err(
                    "range_sigma_dof",
                    nu,
                    "must be a positive number of residuals",
                );
            }
        }
        if !(self.outlier_alpha > 0.0 && self.outlier_alpha < 0.5) {
            return err("outlier_alpha", self.outlier_alpha, "must be in (0, 0.5)");
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            return err("gamma", self.gamma, "must be positive");
        }
        if let Some(h) = self.huber {
            if !(h.is_finite() && h > 0.0) {
                return err("huber", h, "must be positive");
            }
        }
        Ok(Options {
            model: ModelOptions {
                kind: self.model,
                estimate_skew: self.skew,
                center: self.center,
                two_coeffs: !self.one_coeff,
            },
            cost: self.cost,
            gamma: self.gamma,
            sigma_range_mm: self.range_sigma.unwrap_or(1.0),
            estimate_range_noise: self.range_sigma.is_none() || self.range_sigma_dof.is_some(),
            range_sigma_prior_dof: self.range_sigma_dof.unwrap_or(0.0),
            outlier_alpha: self.outlier_alpha,
            range_model_auto: self.range_model_auto,
            camera_only: self.camera_only,
            allow_degenerate: self.allow_degenerate,
            huber: self.huber,
            reject_outliers: !self.keep_outliers,
            laser: self.laser,
            range_model: self.range_model,
            linear_only: self.linear_only,
            ..Options::default()
        })
    }
}

pub(super) fn yes() -> bool {
    true
}

pub(super) fn default_alpha() -> f64 {
    1e-3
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
mod settings_checks {
    use super::*;

    #[test]
    fn out_of_range_settings_are_named_for_both_front_ends() {
        let ok = RunSettings {
            model: crate::camera::ModelKind::Division,
            cost: CostKind::Ml,
            gamma: 5.0,
            center: CenterMode::Free,
            skew: false,
            one_coeff: false,
            range_sigma: None,
            range_sigma_dof: None,
            outlier_alpha: 1e-3,
            camera_only: false,
            allow_degenerate: false,
            huber: None,
            keep_outliers: true,
            laser: LaserMode::Auto,
            range_model: RangeModel::None,
            range_model_auto: true,
            linear_only: false,
        };
        let o = ok.options().expect("default settings");
        assert!(!o.reject_outliers && o.estimate_range_noise && o.model.two_coeffs);
        let e = RunSettings {
            range_sigma: Some(-1.0),
            ..ok
        }
        .options()
        .expect_err("negative range sigma");
        assert_eq!(
            e.to_string(),
            "range_sigma=-1 must be a positive number of mm"
        );
        assert_eq!(e.flag(), "--range-sigma -1 must be a positive number of mm");
        let e = RunSettings {
            huber: Some(0.0),
            ..ok
        }
        .options()
        .expect_err("zero huber");
        assert_eq!(e.setting, "huber");
        // a prior needs its value, and then the noise is estimated, pooled with it
        let e = RunSettings {
            range_sigma_dof: Some(10.0),
            ..ok
        }
        .options()
        .expect_err("dof without a value");
        assert_eq!(e.setting, "range_sigma_dof");
        let o = RunSettings {
            range_sigma: Some(15.0),
            range_sigma_dof: Some(10.0),
            ..ok
        }
        .options()
        .expect("a range noise prior");
        assert!(o.estimate_range_noise);
        assert_eq!((o.sigma_range_mm, o.range_sigma_prior_dof), (15.0, 10.0));
        let o = RunSettings {
            range_sigma: Some(15.0),
            ..ok
        }
        .options()
        .expect("an imposed range noise");
        assert!(!o.estimate_range_noise && o.range_sigma_prior_dof == 0.0);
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
