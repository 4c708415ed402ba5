//! What a user sets for a run, checked and mapped to the library's options in one place for
//! every front end (the CLI's flags, the Python package's keywords): the calibration settings
//! ([`RunSettings`]), a scanner's ([`ScanSettings`]), the bootstrap's ([`BootSettings`]), a
//! simulated scanner ([`ScannerSpec`]), whether a run calibrates a scanner
//! ([`scans_present`]) and the 1-D bootstrap of a finished calibration ([`bootstrap_beam`]).
//!
//! A value out of its range is a [`SettingError`] naming the setting, so that each front end
//! words it in its own terms (`--scan-sigma -1 ...` in the CLI, `scan_sigma=-1 ...` in Python)
//! with the same reason.

pub use crate::calib::{RunSettings, SettingError};
use crate::lrf::sim::{LrfRig, Scanner};
use crate::lrf::{LrfKind, LrfOptions};
use crate::validate::{BootstrapOptions, BootstrapReport};
use crate::{Calibration, Observations, Options};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A setting the front ends refuse: out of its range ([`SettingError`], named by the front end)
/// or a hint the library could not read (its message names the flag already).
#[derive(Debug, thiserror::Error)]
pub enum Invalid {
    /// A number out of its range.
    #[error(transparent)]
    Setting(#[from] SettingError),
    /// A hint that does not parse ([`crate::lrf::hints`]).
    #[error(transparent)]
    Hint(crate::Error),
    /// A simulated scanner model of the other kind (a 2-D model for `--lrf 3d`).
    #[error("the scanner model is not a {0} scanner")]
    Mismatch(&'static str),
}

impl Invalid {
    /// The message with the CLI's flag names (`--scan-sigma -1 must be ...`).
    pub fn flag(&self) -> String {
        match self {
            Invalid::Setting(e) => e.flag(),
            Invalid::Hint(e) => e.to_string(),
            Invalid::Mismatch(_) => "--scanner does not match --lrf".into(),
        }
    }
}

fn out_of_range(setting: &'static str, value: f64, must: &'static str) -> SettingError {
    SettingError {
        setting,
        value,
        must,
    }
}

/// The settings of a 2-D / 3-D scanner beside the camera's (`--scan-sigma`, `--board-region`,
/// `--initial-extrinsic`, `--board-size`, `--fixed-camera`; Python's `scan=` keywords).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct ScanSettings {
    /// Scan noise imposed (mm, 1 sigma); `None`: estimated.
    pub scan_sigma: Option<f64>,
    /// A box (6 numbers) or a sphere (4) around the board, scanner frame, mm
    /// ([`crate::lrf::hints::BoardRegion::from_numbers`]).
    pub board_region: Option<Vec<f64>>,
    /// A rough extrinsic: `"rx,ry,rz,tx,ty,tz"` (degrees, mm) or a file
    /// ([`crate::lrf::hints::parse_extrinsic_arg`]).
    pub initial_extrinsic: Option<String>,
    /// Physical board outline `[long, short]` (mm) when the backing board is larger.
    pub board_size: Option<[f64; 2]>,
    /// Hold the camera at its camera-only calibration (no joint refinement).
    pub fixed_camera: bool,
}

impl ScanSettings {
    /// The scanner options of these settings over the camera's `camera` (a scanner of `kind`;
    /// `None`: 2-D when every scan point has `z = 0`, else 3-D).
    pub fn options(&self, camera: Options, kind: Option<LrfKind>) -> Result<LrfOptions, Invalid> {
        let mut o = LrfOptions {
            kind,
            allow_degenerate: camera.allow_degenerate,
            camera,
            ..Default::default()
        };
        if let Some(s) = self.scan_sigma {
            if !(s.is_finite() && s > 0.0) {
                Err(out_of_range(
                    "scan_sigma",
                    s,
                    "must be a positive number of mm",
                ))?;
            }
            o.sigma_scan_mm = Some(s);
        }
        o.hints.board_region = self
            .board_region
            .as_deref()
            .map(crate::lrf::hints::BoardRegion::from_numbers)
            .transpose()
            .map_err(Invalid::Hint)?;
        o.hints.initial_extrinsic = self
            .initial_extrinsic
            .as_deref()
            .map(crate::lrf::hints::parse_extrinsic_arg)
            .transpose()
            .map_err(Invalid::Hint)?
            .map(|p| (&p).into());
        o.board_size_mm = self.board_size;
        o.joint = !self.fixed_camera;
        Ok(o)
    }
}

/// `--bootstrap N` (0: off), its seed and oversampling (Python's `bootstrap=`,
/// `bootstrap_seed=`, `bootstrap_oversample=`).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BootSettings {
    /// Resamples (0: off; at least 2 when on).
    pub samples: usize,
    /// Seed of the resampling.
    pub seed: u64,
    /// Views drawn per resample as a multiple of the view count
    /// ([`BootstrapOptions::oversample`]; 0 counts as 1).
    pub oversample: usize,
}

impl Default for BootSettings {
    fn default() -> Self {
        BootSettings {
            samples: 0,
            seed: 1,
            oversample: 2,
        }
    }
}

impl BootSettings {
    /// The bootstrap's options, `None` when off; one resample is refused.
    pub fn options(&self) -> Result<Option<BootstrapOptions>, SettingError> {
        if self.samples == 1 {
            return Err(out_of_range(
                "bootstrap",
                1.0,
                "is too few: need at least 2 resamples (or 0: off)",
            ));
        }
        Ok((self.samples > 0).then(|| BootstrapOptions {
            samples: self.samples,
            seed: self.seed,
            oversample: self.oversample.max(1),
            ..Default::default()
        }))
    }
}

/// The 1-D bootstrap of a finished calibration `cal` (`calibrate --bootstrap N`): the range
/// model the calibration chose is held fixed for the resamples (no re-selection per resample),
/// and the bootstrap's warnings join the result's.
pub fn bootstrap_beam(
    obs: &Observations,
    opts: &Options,
    cal: &mut Calibration,
    b: &BootstrapOptions,
    done: &(dyn Fn() + Sync),
) -> crate::Result<BootstrapReport> {
    let opts = Options {
        range_model: cal
            .laser
            .as_ref()
            .map_or(opts.range_model, |l| l.range_model),
        range_model_auto: false,
        ..opts.clone()
    };
    let r = crate::validate::bootstrap_with_progress(obs, &opts, cal, b, done)?;
    cal.warnings.extend(
        r.warnings
            .iter()
            .cloned()
            .map(crate::calib::Warning::global),
    );
    Ok(r)
}

/// Does a run without `--lrf` calibrate a scanner? When there are scans: a folder `scans` given,
/// a `scans/` folder in the dataset folder, or a `scans/` folder beside the observation file.
pub fn scans_present(
    dataset: Option<&Path>,
    observations: Option<&Path>,
    scans: Option<&Path>,
) -> bool {
    let has_scans = |d: Option<&Path>| d.is_some_and(|d| d.join("scans").is_dir());
    scans.is_some() || has_scans(dataset) || has_scans(observations.and_then(Path::parent))
}

/// A simulated scanner model ([`Scanner`]'s constructors).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScannerModel {
    /// Velodyne VLP-16 ([`Scanner::vlp16`]).
    Vlp16,
    /// Ouster OS1-64 ([`Scanner::os1_64`]).
    #[serde(rename = "os1-64")]
    Os164,
    /// A 360-degree 2-D scanner ([`Scanner::line_scanner_360`]).
    Line360,
}

impl ScannerModel {
    /// Every model with its spelling (`vlp16`, `os1-64`, `line360`).
    pub const ALL: [(&'static str, ScannerModel); 3] = [
        ("vlp16", ScannerModel::Vlp16),
        ("os1-64", ScannerModel::Os164),
        ("line360", ScannerModel::Line360),
    ];

    /// The scanner of this model.
    pub fn scanner(self) -> Scanner {
        match self {
            ScannerModel::Vlp16 => Scanner::vlp16(),
            ScannerModel::Os164 => Scanner::os1_64(),
            ScannerModel::Line360 => Scanner::line_scanner_360(),
        }
    }
}

/// A simulated 2-D / 3-D scanner rig (`simulate --lrf 2d|3d`, the scanner study, Python's
/// `simulate(lrf=...)`).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct ScannerSpec {
    /// Kind of scanner.
    pub kind: LrfKind,
    /// Model; `None`: [`Scanner::line_scanner`] (2-D) or [`Scanner::lidar16`] (3-D).
    pub model: Option<ScannerModel>,
    /// Range noise (mm, 1 sigma; `>= 0`).
    pub noise_mm: f64,
    /// Angular step (deg, in (0, 10)); `None`: the model's own.
    pub step_deg: Option<f64>,
    /// A cluttered room ([`LrfRig::cluttered`]) instead of an empty one.
    pub clutter: bool,
    /// Every board vertical (the degenerate set of a horizontal 2-D scanner).
    pub vertical_boards: bool,
}

impl ScannerSpec {
    /// The default scanner of `kind` with this noise, in an empty room.
    pub fn of_kind(kind: LrfKind, noise_mm: f64) -> Self {
        ScannerSpec {
            kind,
            model: None,
            noise_mm,
            step_deg: None,
            clutter: false,
            vertical_boards: false,
        }
    }

    /// The rig; the noise (`scan_noise`) and the step (`step_deg`) are checked, and the model
    /// must be of the kind.
    pub fn rig(&self) -> Result<LrfRig, Invalid> {
        if !(self.noise_mm.is_finite() && self.noise_mm >= 0.0) {
            Err(out_of_range("scan_noise", self.noise_mm, "must be >= 0 mm"))?;
        }
        let mut sc = match (self.model, self.kind) {
            (None, LrfKind::TwoD) => Scanner::line_scanner(),
            (None, LrfKind::ThreeD) => Scanner::lidar16(),
            (Some(m), _) => m.scanner(),
        };
        if sc.kind != self.kind {
            return Err(Invalid::Mismatch(match self.kind {
                LrfKind::TwoD => "2-D",
                LrfKind::ThreeD => "3-D",
            }));
        }
        sc.noise_mm = self.noise_mm;
        if let Some(s) = self.step_deg {
            if !(s > 0.0 && s < 10.0) {
                Err(out_of_range("step_deg", s, "must be in (0, 10) deg"))?;
            }
            sc.step_deg = s;
        }
        let mut rig = if self.clutter {
            LrfRig {
                scanner: sc.clone(),
                ..LrfRig::cluttered(sc)
            }
        } else {
            LrfRig::new(sc)
        };
        if self.vertical_boards {
            rig.vertical_boards = true;
            rig.diamond = false;
            rig.max_roll_deg = rig.max_roll_deg.min(10.0);
        }
        Ok(rig)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scanner_settings_are_checked_and_named_for_both_front_ends() {
        let s = ScanSettings {
            scan_sigma: Some(-1.0),
            ..Default::default()
        };
        let e = s
            .options(Options::default(), None)
            .expect_err("negative sigma");
        assert_eq!(
            e.to_string(),
            "scan_sigma=-1 must be a positive number of mm"
        );
        assert_eq!(e.flag(), "--scan-sigma -1 must be a positive number of mm");
        let o = ScanSettings {
            fixed_camera: true,
            board_size: Some([800.0, 600.0]),
            ..Default::default()
        }
        .options(
            Options {
                allow_degenerate: true,
                ..Options::default()
            },
            Some(LrfKind::ThreeD),
        )
        .expect("valid settings");
        assert!(!o.joint && o.allow_degenerate && o.kind == Some(LrfKind::ThreeD));
        assert_eq!(o.board_size_mm, Some([800.0, 600.0]));
        let e = BootSettings {
            samples: 1,
            ..Default::default()
        }
        .options()
        .expect_err("one resample");
        assert!(
            e.flag().starts_with("--bootstrap 1 is too few"),
            "{}",
            e.flag()
        );
        assert!(BootSettings::default().options().expect("off").is_none());
    }

    #[test]
    fn a_simulated_scanner_of_the_wrong_kind_or_noise_is_refused() {
        let mut s = ScannerSpec::of_kind(LrfKind::TwoD, 5.0);
        s.model = Some(ScannerModel::Vlp16);
        assert_eq!(
            s.rig().expect_err("3-D model").flag(),
            "--scanner does not match --lrf"
        );
        s.model = Some(ScannerModel::Line360);
        s.step_deg = Some(0.5);
        let rig = s.rig().expect("2-D model");
        assert_eq!(rig.scanner.step_deg, 0.5);
        assert_eq!(rig.scanner.noise_mm, 5.0);
        let e = ScannerSpec::of_kind(LrfKind::ThreeD, f64::NAN)
            .rig()
            .expect_err("NaN noise");
        assert!(e.to_string().starts_with("scan_noise=NaN"), "{e}");
    }
}
