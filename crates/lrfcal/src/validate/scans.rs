//! The same validation for 2-D/3-D scanners ([`crate::lrf::calibrate_scans`]): held-out
//! point-to-plane distances, split-half extrinsic differences against the predicted uncertainty,
//! and the bootstrap of the extrinsic.
//!
//! Which scan points of a held-out view lie on the board is taken from the calibration of all views
//! (the segmentation only gates points near the board; the extrinsic used to predict them is the one
//! calibrated without the view).

use super::holdout::{fit_pose, HeldOutView};
use super::kfold::{flag, KFoldOptions, KFoldReport};
use super::stats::{mahalanobis, median, rms, robust_scale, std_dev};
use super::{check_training, permutation, subset};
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
    let ext = cal.extrinsic();
    let l = &cal.laser.base;
    let (n, p) = pose.plane();
    let d: Vec<f64> = board_points
        .iter()
        .filter_map(|&i| view.scan_points.get(i))
        .map(|x| {
            let x = Vector3::from(*x);
            let rho = x.norm();
            let x = if rho > 0.0 {
                x * (((rho - l.range_offset_mm) / l.range_scale) / rho)
            } else {
                x
            };
            n.dot(&(ext.r * x + ext.t - p))
        })
        .collect();
    out.plane_rms_mm = rms(&d);
    out
}

/// K-fold for 2-D/3-D scanners.
pub fn kfold_scans(obs: &Observations, opts: &LrfOptions, k: &KFoldOptions) -> Result<KFoldReport> {
    let n = obs.views.len();
    if k.folds < 2 || k.folds > n {
        return Err(Error::Invalid(format!(
            "--folds {}: need 2..={n} folds for {n} views",
            k.folds
        )));
    }
    let held = n.div_ceil(k.folds);
    check_training(
        n - held,
        3,
        &format!(
            "{} folds leave {} views to calibrate; need 3",
            k.folds,
            n - held
        ),
    )?;
    let full = calibrate_scans(obs, opts)?;
    let perm = permutation(n, k.seed);
    let mut fold_of = vec![0; n];
    for (j, &i) in perm.iter().enumerate() {
        fold_of[i] = j % k.folds;
    }
    type FoldOut = (Vec<(usize, HeldOutView)>, Option<(usize, String)>);
    let per_fold: Vec<FoldOut> = (0..k.folds)
        .into_par_iter()
        .map(|f| {
            let train: Vec<usize> = (0..n).filter(|&i| fold_of[i] != f).collect();
            let test: Vec<usize> = (0..n).filter(|&i| fold_of[i] == f).collect();
            match calibrate_scans(&subset(obs, &train), opts) {
                Ok(cal) => (
                    test.iter()
                        .map(|&i| {
                            let idx = &full.views[i].board_point_indices;
                            (
                                i,
                                predict_scan_view(&cal, &obs.board, &obs.views[i], idx, f),
                            )
                        })
                        .collect(),
                    None,
                ),
                Err(e) => (
                    test.iter()
                        .map(|&i| {
                            (
                                i,
                                HeldOutView {
                                    name: obs.views[i].name.clone(),
                                    fold: f,
                                    error: Some(format!(
                                        "calibration without this fold failed: {e}"
                                    )),
                                    ..Default::default()
                                },
                            )
                        })
                        .collect(),
                    Some((f, e.to_string())),
                ),
            }
        })
        .collect();
    let mut views: Vec<Option<HeldOutView>> = vec![None; n];
    let mut failed_folds = Vec::new();
    for (hv, err) in per_fold {
        for (i, v) in hv {
            views[i] = Some(v);
        }
        failed_folds.extend(err);
    }
    let mut views: Vec<HeldOutView> = views.into_iter().flatten().collect();
    flag(&mut views, k.flag_z);
    let (mut c2, mut nc) = (0.0, 0usize);
    for v in &views {
        if let Some(r) = v.corner_rms_px {
            c2 += r * r * v.n_corners as f64;
            nc += v.n_corners;
        }
    }
    Ok(KFoldReport {
        folds: k.folds,
        corner_rms_px: (nc > 0).then(|| (c2 / nc as f64).sqrt()),
        range_rms_mm: None,
        range_rms_unflagged_mm: None,
        spot_rms_px: None,
        plane_rms_mm: rms(&views
            .iter()
            .filter_map(|v| v.plane_rms_mm)
            .collect::<Vec<_>>()),
        flagged: views
            .iter()
            .filter(|v| !v.flags.is_empty())
            .map(|v| v.name.clone())
            .collect(),
        views,
        failed_folds,
    })
}

/// Extrinsic difference of two scanner calibrations against their covariances.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ExtrinsicDiff {
    pub rotation_deg: f64,
    pub rotation_predicted_deg: f64,
    pub translation_mm: f64,
    pub translation_predicted_mm: f64,
    /// Chi-square of the 6-vector (rotation vector, translation) and its dof.
    pub chi2: f64,
    pub dof: usize,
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
    let jobs: Vec<(usize, usize)> = (0..repeats).flat_map(|r| [(r, 0), (r, 1)]).collect();
    let cals: Vec<Result<LrfCalibration>> = jobs
        .par_iter()
        .map(|&(r, h)| {
            let p = permutation(n, seed.wrapping_add(r as u64));
            let mut idx = if h == 0 {
                p[..n / 2].to_vec()
            } else {
                p[n / 2..].to_vec()
            };
            idx.sort_unstable();
            calibrate_scans(&subset(obs, &idx), opts)
        })
        .collect();
    let mut out = Vec::new();
    let mut failed = Vec::new();
    let mut it = cals.into_iter();
    for r in 0..repeats {
        match (it.next(), it.next()) {
            (Some(Ok(a)), Some(Ok(b))) => match compare_extrinsics(&a, &b) {
                Some(d) => out.push(d),
                None => failed.push(format!("split {r}: no covariance")),
            },
            (Some(Err(e)), _) | (_, Some(Err(e))) => failed.push(format!("split {r}: {e}")),
            _ => {}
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
    let (samples, seed) = (b.samples, b.seed);
    if samples < 2 {
        return Err(Error::Invalid("need at least 2 resamples".into()));
    }
    let kind = LrfKind::try_from(base.laser.base.kind)?;
    let seg = segmented_observations(obs, base);
    let eb = base.extrinsic();
    let m = seg.views.len();
    let runs: Vec<Option<[f64; 6]>> = (0..samples as u64)
        .into_par_iter()
        .map(|i| {
            let o = super::resample_m(&seg, seed, i, m);
            let c = calibrate_segmented(&o, kind, opts).ok()?;
            let e = c.extrinsic();
            let dr = log_rot(&(e.r * eb.r.transpose()));
            let dt = e.t;
            let deg = dr.map(f64::to_degrees);
            let v = [deg.x, deg.y, deg.z, dt.x, dt.y, dt.z];
            v.iter().all(|x| x.is_finite()).then_some(v)
        })
        .collect();
    let ok: Vec<[f64; 6]> = runs.iter().flatten().copied().collect();
    let failed = samples - ok.len();
    let (names, formal) = names_and_formal(base);
    // as the 1-D bootstrap: the std of the resamples within 5 robust sigmas of their median
    let boot = (0..6)
        .map(|k| {
            let vals: Vec<f64> = ok.iter().map(|v| v[k]).collect();
            let (med, rb) = robust_scale(&vals);
            if rb > 0.0 {
                let kept: Vec<f64> = vals
                    .into_iter()
                    .filter(|x| (x - med).abs() <= 5.0 * rb)
                    .collect();
                std_dev(&kept)
            } else {
                std_dev(&vals)
            }
        })
        .collect::<Vec<f64>>();
    no_zero_std(&names, &boot, "bootstrap", ok.len())?;
    Ok((names, formal, boot, failed))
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
