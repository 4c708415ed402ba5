//! The same validation for 2-D/3-D scanners ([`crate::lrf::calibrate_scans`]): held-out
//! point-to-plane distances, split-half extrinsic differences against the predicted uncertainty,
//! and the bootstrap of the extrinsic.
//!
//! Which scan points of a held-out view lie on the board is taken from the calibration of all views
//! (the segmentation only gates points near the board; the extrinsic used to predict them is the one
//! calibrated without the view).

use super::holdout::{fit_pose, plane_distances, HeldOutView};
use super::kfold::{KFoldOptions, KFoldReport};
use super::resampling::{check_folds, held_out, resample_runs, split_pairs};
use super::stats::{mahalanobis, median, rms};
use super::{check_training, subset};
use crate::calib::CameraResult;
use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::geometry::rotation::matrix_to_cgr;
use crate::lrf::{calibrate_scans, calibrate_segmented, LrfCalibration, LrfKind, LrfOptions};
use crate::obs::{Observations, View};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Camera of a result's camera part.
pub fn camera_of_result(c: &CameraResult) -> Camera {
    c.camera()
}

/// Rotation vector (rad) of `R`.
fn log_rot(r: &Matrix3<f64>) -> Vector3<f64> {
    // CGR s = axis tan(angle/2) -> axis * angle
    match matrix_to_cgr(r) {
        Some(s) => {
            let t = s.norm();
            if t < 1e-15 {
                Vector3::zeros()
            } else {
                s * (2.0 * t.atan() / t)
            }
        }
        None => Vector3::new(std::f64::consts::PI, 0.0, 0.0),
    }
}

/// Predict the board points of a held-out view with a calibration that did not see it.
pub fn predict_scan_view(
    cal: &LrfCalibration,
    board: &crate::obs::Board,
    view: &View,
    board_points: &[usize],
    fold: usize,
) -> HeldOutView {
    let mut out = HeldOutView {
        name: view.name.clone(),
        fold,
        n_corners: view.n_corners(),
        ..Default::default()
    };
    let cam = camera_of_result(&cal.camera);
    let Some((pose, rms_px)) = fit_pose(&cam, board, view) else {
        out.error = Some("board pose not found with the calibrated camera".into());
        return out;
    };
    out.corner_rms_px = Some(rms_px);
    let l = &cal.laser.base;
    let pts = board_points.iter().filter_map(|&i| view.scan_points.get(i));
    let d = plane_distances(
        &cal.extrinsic(),
        l.range_scale,
        l.range_offset_mm,
        &pose,
        pts,
    );
    out.plane_rms_mm = rms(&d);
    out
}

/// K-fold for 2-D/3-D scanners.
pub fn kfold_scans(obs: &Observations, opts: &LrfOptions, k: &KFoldOptions) -> Result<KFoldReport> {
    check_folds(obs.views.len(), k.folds, 3)?;
    let full = calibrate_scans(obs, opts)?;
    let (views, failed) = held_out(
        obs,
        k.folds,
        k.seed,
        |train| calibrate_scans(train, opts),
        |cal, i, f| {
            let idx = &full.views[i].board_point_indices;
            predict_scan_view(cal, &obs.board, &obs.views[i], idx, f)
        },
    );
    Ok(KFoldReport::gather(k.folds, views, failed, k.flag_z))
}

/// Extrinsic difference of two scanner calibrations against their covariances.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ExtrinsicDiff {
    /// Rotation difference of the two halves (deg).
    pub rotation_deg: f64,
    /// Predicted RMS rotation difference from their covariances (deg).
    pub rotation_predicted_deg: f64,
    /// Translation difference (mm).
    pub translation_mm: f64,
    /// Predicted RMS translation difference (mm).
    pub translation_predicted_mm: f64,
    /// Chi-square of the 6-vector (rotation vector, translation) and its dof.
    pub chi2: f64,
    /// Degrees of freedom of `chi2`.
    pub dof: usize,
}

impl std::fmt::Display for ExtrinsicDiff {
    /// `rotation R deg (pred P), translation T mm (pred P), chi2 X/dof`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "rotation {:.3} deg (pred {:.3}), translation {:.2} mm (pred {:.2}), chi2 {:.1}/{}",
            self.rotation_deg,
            self.rotation_predicted_deg,
            self.translation_mm,
            self.translation_predicted_mm,
            self.chi2,
            self.dof
        )
    }
}

fn cov6(c: &LrfCalibration) -> Option<DMatrix<f64>> {
    let m = &c.laser.covariance;
    (m.len() == 6 && m.iter().all(|r| r.len() == 6)).then(|| DMatrix::from_fn(6, 6, |i, j| m[i][j]))
}

/// Compare two scanner calibrations.
pub fn compare_extrinsics(a: &LrfCalibration, b: &LrfCalibration) -> Option<ExtrinsicDiff> {
    let (ea, eb) = (a.extrinsic(), b.extrinsic());
    let dr = log_rot(&(eb.r * ea.r.transpose()));
    let dt = eb.t - ea.t;
    let c = cov6(a)? + cov6(b)?;
    let d = DVector::from_iterator(6, dr.iter().chain(dt.iter()).copied());
    let (chi2, dof) = mahalanobis(&d, &c).unwrap_or((f64::NAN, 0));
    Some(ExtrinsicDiff {
        rotation_deg: dr.norm().to_degrees(),
        rotation_predicted_deg: (c[(0, 0)] + c[(1, 1)] + c[(2, 2)])
            .max(0.0)
            .sqrt()
            .to_degrees(),
        translation_mm: dt.norm(),
        translation_predicted_mm: (c[(3, 3)] + c[(4, 4)] + c[(5, 5)]).max(0.0).sqrt(),
        chi2,
        dof,
    })
}

/// Split-half for scanners: `repeats` random splits; returns each split's difference and the
/// median `chi2 / dof`.
pub fn split_half_scans(
    obs: &Observations,
    opts: &LrfOptions,
    seed: u64,
    repeats: usize,
) -> Result<(Vec<ExtrinsicDiff>, f64, Vec<String>)> {
    let n = obs.views.len();
    check_training(
        n / 2,
        3,
        &format!("split-half of {n} views: each half needs 3, so at least 6 views"),
    )?;
    let mut out = Vec::new();
    let mut failed = Vec::new();
    for (r, pair) in split_pairs(obs, seed, repeats, |h| calibrate_scans(h, opts))
        .into_iter()
        .enumerate()
    {
        match pair.map(|(a, b)| compare_extrinsics(&a, &b)) {
            Ok(Some(d)) => out.push(d),
            Ok(None) => failed.push(format!("split {r}: no covariance")),
            Err(e) => failed.push(format!("split {r}: {e}")),
        }
    }
    let ratios: Vec<f64> = out
        .iter()
        .filter(|d| d.dof > 0)
        .map(|d| d.chi2 / d.dof as f64)
        .collect();
    Ok((out, median(&ratios), failed))
}

/// The observations reduced to the board points a calibration of all views found: each view's
/// `scan_points` become the points of its `board_point_indices` (indices into the scan cleaned of
/// NaN / zero points, as [`calibrate_scans`] cleans it); a view whose laser data were not used
/// keeps no scan points. Input of [`crate::lrf::calibrate_segmented`].
pub fn segmented_observations(obs: &Observations, base: &LrfCalibration) -> Observations {
    let mut o = obs.clone();
    for v in &mut o.views {
        let (pts, _, _) = crate::lrf::io::clean_points(&v.scan_points);
        let sel = base
            .views
            .iter()
            .find(|b| b.name == v.name)
            .filter(|b| b.laser_used)
            .map(|b| {
                b.board_point_indices
                    .iter()
                    .filter_map(|&k| pts.get(k).copied())
                    .collect()
            })
            .unwrap_or_default();
        v.scan_points = sel;
    }
    o
}

/// A resampling std that is 0 or not finite is not a std (issue #14: never print 0.000): the
/// resamples did not vary the parameter (identical resamples, or too few that calibrated).
fn no_zero_std(names: &[&str], sd: &[f64], what: &str, ok: usize) -> Result<()> {
    let bad: Vec<&str> = names
        .iter()
        .zip(sd)
        .filter(|(_, s)| !(s.is_finite() && **s > 0.0))
        .map(|(n, _)| *n)
        .collect();
    if bad.is_empty() {
        return Ok(());
    }
    Err(Error::Undetermined {
        params: format!("the {what} std of {}", bad.join(", ")),
        cause: format!("{ok} {what} calibrations succeeded and do not vary these components"),
        fix: "add views that differ in the board's orientation and position".into(),
    })
}

/// The six extrinsic components' names and formal std of `base`.
fn names_and_formal(base: &LrfCalibration) -> (Vec<&'static str>, Vec<f64>) {
    let names = vec![
        "rot_x deg",
        "rot_y deg",
        "rot_z deg",
        "tx mm",
        "ty mm",
        "tz mm",
    ];
    let l = &base.laser;
    let formal = vec![
        l.rotation_std_deg[0],
        l.rotation_std_deg[1],
        l.rotation_std_deg[2],
        l.translation_std_mm[0],
        l.translation_std_mm[1],
        l.translation_std_mm[2],
    ];
    (names, formal)
}

/// Delete-one-view jackknife of a scanner extrinsic: the std of the rotation (deg, camera axes,
/// about the base) and translation (mm), `sqrt((n-1)/n sum_i (theta_(i) - mean)^2)` over the `n`
/// calibrations that each leave one view out. Returns `(names, formal, jackknife, failed)`.
///
/// Like [`bootstrap_scans`], the board points are segmented once by `base` and each
/// calibration re-runs the camera ([`crate::lrf::calibrate_segmented`]). The view is the unit:
/// the scan points of one board share its pose error and the board's flex, so they are not
/// independent. With the few views of a calibration set (10-20) the jackknife does not need
/// resamples that lack the few views informing a weak direction (the bootstrap's inflation,
/// or with `oversample > 1` its asymptotic scaling); it costs `n` calibrations.
#[allow(clippy::type_complexity)]
pub fn jackknife_scans(
    obs: &Observations,
    opts: &LrfOptions,
    base: &LrfCalibration,
) -> Result<(Vec<&'static str>, Vec<f64>, Vec<f64>, usize)> {
    let kind = LrfKind::try_from(base.laser.base.kind)?;
    let seg = segmented_observations(obs, base);
    let n = seg.views.len();
    check_training(
        n.saturating_sub(1),
        3,
        &format!(
            "a jackknife of {n} views leaves {} per calibration; need 3",
            n.saturating_sub(1)
        ),
    )?;
    let eb = base.extrinsic();
    let runs: Vec<Option<[f64; 6]>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let keep: Vec<usize> = (0..n).filter(|&j| j != i).collect();
            let c = calibrate_segmented(&subset(&seg, &keep), kind, opts).ok()?;
            let e = c.extrinsic();
            let dr = log_rot(&(e.r * eb.r.transpose())).map(f64::to_degrees);
            let v = [dr.x, dr.y, dr.z, e.t.x, e.t.y, e.t.z];
            v.iter().all(|x| x.is_finite()).then_some(v)
        })
        .collect();
    let ok: Vec<[f64; 6]> = runs.iter().flatten().copied().collect();
    let failed = n - ok.len();
    if ok.len() < 3 {
        return Err(Error::Undetermined {
            params: "extrinsic (jackknife std)".into(),
            cause: format!("{failed} of {n} leave-one-view-out calibrations failed"),
            fix: "add views".into(),
        });
    }
    let m = ok.len() as f64;
    let jack: Vec<f64> = (0..6)
        .map(|k| {
            let mean = ok.iter().map(|v| v[k]).sum::<f64>() / m;
            ((m - 1.0) / m * ok.iter().map(|v| (v[k] - mean).powi(2)).sum::<f64>()).sqrt()
        })
        .collect();
    let (names, formal) = names_and_formal(base);
    no_zero_std(&names, &jack, "jackknife", n - failed)?;
    Ok((names, formal, jack, failed))
}

/// Bootstrap of a scanner extrinsic: std of the rotation vector (deg, camera axes, about the base)
/// and translation (mm), beside the formal std. Returns `(names, formal, bootstrap, failed)`.
///
/// The classical bootstrap: each resample draws as many views as there are (`b.oversample` is
/// not used for scanners). The `m = K n` bootstrap of [`super::bootstrap`], scaled back by
/// `sqrt(K)`, gives the spread of an estimate from `K n` views, which is the `n`-view spread only
/// once the estimate is linear in the data; with the 10-20 views of a scanner set it is not:
/// on vlp16-odd, 10 random splits into halves of 10 views differ by an RMS of 1.39x the halves'
/// combined `K = 2` bootstrap std (per component 1.29, 2.10, 0.75, 1.05, 1.03, 1.67), 1.04x the
/// classical (`K = 1`) one and 1.00x the view jackknife's ([`jackknife_scans`]); docs/lidar.md.
///
/// The board points are segmented once, by `base` (the calibration of all views with `opts`):
/// each resample of the views re-runs the camera calibration, the closed-form extrinsic and the
/// joint refinement with outlier rejection ([`crate::lrf::calibrate_segmented`]) but not the
/// segmentation of the whole-scene scans, which dominates the cost of [`calibrate_scans`] and
/// does not depend on which other views are in the sample except through the candidate selection.
#[allow(clippy::type_complexity)]
pub fn bootstrap_scans(
    obs: &Observations,
    opts: &LrfOptions,
    base: &LrfCalibration,
    b: &super::BootstrapOptions,
) -> Result<(Vec<&'static str>, Vec<f64>, Vec<f64>, usize)> {
    let r = bootstrap_scans_report(obs, opts, base, b, &|| {})?;
    let (names, formal) = names_and_formal(base);
    let boot = r.params.iter().map(|p| p.bootstrap_std).collect();
    Ok((names, formal, boot, r.failed))
}

/// [`bootstrap_scans`] as the report of every laser kind ([`super::BootstrapReport`], the 1-D
/// beam's): rows `drot_x`, `drot_y`, `drot_z` (deg, the rotation vector of `R R_base^T` in camera
/// axes, so their estimate is 0) and `tx`, `ty`, `tz` (mm), the bootstrap std beside the formal
/// one, a warning per row beyond `b.warn_ratio` either way; `done()` once per resample.
pub fn bootstrap_scans_report(
    obs: &Observations,
    opts: &LrfOptions,
    base: &LrfCalibration,
    b: &super::BootstrapOptions,
    done: &(dyn Fn() + Sync),
) -> Result<super::BootstrapReport> {
    if b.samples < 2 {
        return Err(Error::Invalid("need at least 2 resamples".into()));
    }
    let kind = LrfKind::try_from(base.laser.base.kind)?;
    let seg = segmented_observations(obs, base);
    let eb = base.extrinsic();
    let m = seg.views.len();
    let (ok, failures) = resample_runs(&seg, b.samples, b.seed, m, done, |o| {
        let c = calibrate_segmented(o, kind, opts).map_err(|e| e.to_string())?;
        let e = c.extrinsic();
        let deg = log_rot(&(e.r * eb.r.transpose())).map(f64::to_degrees);
        let v = [deg.x, deg.y, deg.z, e.t.x, e.t.y, e.t.z];
        if v.iter().all(|x| x.is_finite()) {
            Ok(v)
        } else {
            Err("non-finite extrinsic".to_string())
        }
    });
    let (names, formal) = names_and_formal(base);
    let estimate = [0.0, 0.0, 0.0, eb.t.x, eb.t.y, eb.t.z];
    let rows: Vec<super::ParamSpread> = (0..6)
        .map(|k| {
            let vals: Vec<f64> = ok.iter().map(|v| v[k]).collect();
            let (name, unit) = names[k].split_once(' ').unwrap_or((names[k], ""));
            let name = if k < 3 {
                format!("d{name}")
            } else {
                name.to_string()
            };
            super::ParamSpread::of(
                &name,
                unit,
                estimate[k],
                formal[k],
                f64::NAN,
                &vals,
                b.warn_ratio,
            )
        })
        .collect();
    let boot: Vec<f64> = rows.iter().map(|p| p.bootstrap_std).collect();
    no_zero_std(&names, &boot, "bootstrap", ok.len())?;
    Ok(super::BootstrapReport::gather(
        b,
        1,
        ok.len(),
        rows,
        failures,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A resampling std of 0 or NaN is an error naming the component, never a printed 0.000.
    #[test]
    fn zero_or_nan_resampling_std_is_undetermined() {
        let names = ["rot_x deg", "rot_y deg", "tx mm"];
        assert!(no_zero_std(&names, &[0.1, 0.2, 3.0], "bootstrap", 10).is_ok());
        match no_zero_std(&names, &[0.1, 0.0, f64::NAN], "jackknife", 10) {
            Err(Error::Undetermined { params, .. }) => {
                assert!(
                    params.contains("rot_y deg") && params.contains("tx mm"),
                    "{params}"
                );
                assert!(!params.contains("rot_x"), "{params}");
            }
            other => panic!("expected Undetermined, got {other:?}"),
        }
    }
}
