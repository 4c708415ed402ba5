//! Split-half comparison (the cross-validation idea of mrcal): calibrate two disjoint halves of the
//! views and compare what they predict (the projection over the image, the laser ray) with the
//! difference their covariances allow. Two independent estimates differ by `N(0, C1 + C2)` when the
//! model and the noise model are right, so `d^T (C1 + C2)^-1 d` is chi-square with as many degrees
//! of freedom as `d` has; a ratio to the dof well above 1 says the model or the data are wrong (or
//! the covariance too optimistic).

use super::resampling::split_pairs;
use super::stats::mahalanobis;
use super::{check_training, covariance_matrix, min_views, params_of};
use crate::error::{Error, Result};
use crate::geometry::lines::tangent_basis;
use crate::obs::Observations;
use crate::refine::model::{I_DIR, I_O, I_RB, I_RS, NG};
use crate::{calibrate, Calibration, Options};
use nalgebra::{DMatrix, DVector, Matrix2, SMatrix, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Split-half settings.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct SplitHalfOptions {
    /// Seed of the first split; split `k` uses `seed + k`.
    pub seed: u64,
    /// Number of random splits.
    pub repeats: usize,
    /// Image grid (columns, rows) where the projections are compared.
    pub grid: [usize; 2],
}

impl Default for SplitHalfOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            repeats: 5,
            grid: [16, 12],
        }
    }
}

/// Difference of the projections of the two halves at one image point.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GridPoint {
    /// Pixel (distorted) seen by half A.
    pub px: [f64; 2],
    /// Where half B projects half A's ray of that pixel, minus the pixel (px).
    pub diff_px: [f64; 2],
    /// Predicted RMS length of that difference, `sqrt(trace(C))` (px).
    pub predicted_px: f64,
    /// `d^T C^-1 d` (chi-square, 2 dof).
    pub chi2: f64,
}

/// Projection difference over the image grid.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ProjectionDiff {
    /// RMS of the projection difference over the grid (px).
    pub rms_px: f64,
    /// Largest projection difference (px).
    pub max_px: f64,
    /// What the covariances predict for `rms_px`.
    pub predicted_rms_px: f64,
    /// Mean of the per-point chi-square (expect 2).
    pub mean_chi2: f64,
    /// The grid points.
    pub points: Vec<GridPoint>,
}

/// The 3-D point of one range reading, half A vs half B.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PointDiff {
    /// Measured range of the reading (mm).
    pub range_mm: f64,
    pub diff_mm: [f64; 3],
    pub norm_mm: f64,
    /// Predicted RMS length of the difference (mm).
    pub predicted_mm: f64,
    /// Chi-square, 3 dof.
    pub chi2: f64,
}

/// Laser difference between the halves.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LaserDiff {
    /// Angle between the halves' beam directions (deg).
    pub direction_deg: f64,
    /// Predicted RMS angle (deg).
    pub direction_predicted_deg: f64,
    /// Points of the shortest and the longest range reading of the data.
    pub near: PointDiff,
    /// The point of the longest range reading.
    pub far: PointDiff,
    /// Origin difference (mm); with a range offset on a 1-D beam the origin is not identifiable
    /// (it slides along the beam with the offset) and this is `None`.
    pub origin_mm: Option<f64>,
    /// What the covariances predict for `origin_mm` (mm).
    pub origin_predicted_mm: Option<f64>,
    /// Range scale difference (`None` without a scale).
    pub range_scale_diff: Option<f64>,
    /// What the covariances predict for `range_scale_diff`.
    pub range_scale_predicted: Option<f64>,
    /// Chi-square of the identifiable laser parameters and its dof.
    pub chi2: f64,
    /// Degrees of freedom of `chi2`.
    pub dof: usize,
}

/// One split.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SplitResult {
    /// View names of half A and half B.
    pub halves: [Vec<String>; 2],
    /// Chi-square of the camera parameter difference and its dof (free camera parameters).
    pub camera_chi2: f64,
    /// Degrees of freedom of `camera_chi2`.
    pub camera_dof: usize,
    /// Projection difference of the halves' cameras over the image grid.
    pub projection: ProjectionDiff,
    /// Laser difference (`None`: camera only).
    pub laser: Option<LaserDiff>,
}

/// All splits and their means.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SplitHalfReport {
    /// Every split.
    pub splits: Vec<SplitResult>,
    /// Medians over the splits of `chi2 / dof` (expect about 1).
    pub camera_ratio: f64,
    /// The same of the projection, `mean_chi2 / 2`.
    pub projection_ratio: f64,
    /// The same of the laser (`None`: no split had a laser).
    pub laser_ratio: Option<f64>,
    /// Splits where a half failed to calibrate: `(split, error)`.
    pub failed: Vec<(usize, String)>,
    /// Plain-language verdicts (a ratio above 2 on average).
    pub warnings: Vec<String>,
}

fn cam_indices(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Vec<usize> {
    (0..I_O)
        .filter(|&k| {
            a[(k, k)] > 0.0 && b[(k, k)] > 0.0 && a[(k, k)].is_finite() && b[(k, k)].is_finite()
        })
        .collect()
}

fn sub(m: &DMatrix<f64>, idx: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(idx.len(), idx.len(), |i, j| m[(idx[i], idx[j])])
}

/// `project_B(ray_A(q)) - q` for camera parameter vectors of A and B.
fn proj_diff(
    ga: &[f64; NG],
    gb: &[f64; NG],
    q: &Vector2<f64>,
    ca: &Calibration,
    opts: &Options,
) -> Option<Vector2<f64>> {
    let cam_a = super::camera_from_params(ga, ca, opts);
    let cam_b = super::camera_from_params(gb, ca, opts);
    let ray = cam_a.ray(q)?;
    Some(cam_b.project(&ray)? - q)
}

fn projection_diff(
    ca: &Calibration,
    cb: &Calibration,
    cov_a: &DMatrix<f64>,
    cov_b: &DMatrix<f64>,
    opts: &Options,
    grid: [usize; 2],
) -> ProjectionDiff {
    let (ga, gb) = (params_of(ca), params_of(cb));
    let idx = cam_indices(cov_a, cov_b);
    let [w, h] = ca.camera.image_size;
    let mut points = Vec::new();
    for r in 0..grid[1].max(1) {
        for c in 0..grid[0].max(1) {
            let q = Vector2::new(
                (c as f64 + 0.5) / grid[0].max(1) as f64 * w as f64 - 0.5,
                (r as f64 + 0.5) / grid[1].max(1) as f64 * h as f64 - 0.5,
            );
            let Some(d) = proj_diff(&ga, &gb, &q, ca, opts) else {
                continue;
            };
            // numerical Jacobians w.r.t. the free camera parameters of each half
            let mut ok = true;
            let mut var = Matrix2::zeros();
            for (which, g0, cov) in [(0, &ga, cov_a), (1, &gb, cov_b)] {
                let mut j = DMatrix::zeros(2, idx.len());
                for (col, &k) in idx.iter().enumerate() {
                    let hk = 1e-6 * g0[k].abs().max(1.0);
                    let (mut gp, mut gm) = (*g0, *g0);
                    gp[k] += hk;
                    gm[k] -= hk;
                    let (dp, dm) = if which == 0 {
                        (
                            proj_diff(&gp, &gb, &q, ca, opts),
                            proj_diff(&gm, &gb, &q, ca, opts),
                        )
                    } else {
                        (
                            proj_diff(&ga, &gp, &q, ca, opts),
                            proj_diff(&ga, &gm, &q, ca, opts),
                        )
                    };
                    let (Some(dp), Some(dm)) = (dp, dm) else {
                        ok = false;
                        break;
                    };
                    let dd = (dp - dm) / (2.0 * hk);
                    j[(0, col)] = dd.x;
                    j[(1, col)] = dd.y;
                }
                if !ok {
                    break;
                }
                let v = &j * sub(cov, &idx) * j.transpose();
                var += Matrix2::new(v[(0, 0)], v[(0, 1)], v[(1, 0)], v[(1, 1)]);
            }
            if !ok {
                continue;
            }
            let chi2 = mahalanobis(
                &DVector::from_column_slice(d.as_slice()),
                &DMatrix::from_column_slice(2, 2, var.as_slice()),
            )
            .map(|x| x.0)
            .unwrap_or(f64::NAN);
            points.push(GridPoint {
                px: [q.x, q.y],
                diff_px: [d.x, d.y],
                predicted_px: var.trace().max(0.0).sqrt(),
                chi2,
            });
        }
    }
    let m = points.len().max(1) as f64;
    ProjectionDiff {
        rms_px: (points
            .iter()
            .map(|p| p.diff_px[0].powi(2) + p.diff_px[1].powi(2))
            .sum::<f64>()
            / m)
            .sqrt(),
        max_px: points
            .iter()
            .map(|p| (p.diff_px[0].powi(2) + p.diff_px[1].powi(2)).sqrt())
            .fold(0.0, f64::max),
        predicted_rms_px: (points.iter().map(|p| p.predicted_px.powi(2)).sum::<f64>() / m).sqrt(),
        mean_chi2: points
            .iter()
            .map(|p| p.chi2)
            .filter(|x| x.is_finite())
            .sum::<f64>()
            / points.iter().filter(|p| p.chi2.is_finite()).count().max(1) as f64,
        points,
    }
}

/// Laser parameters in a common basis: `[Ox, Oy, Oz, a, b, ds, db]` with `(a, b)` the direction in
/// the tangent basis of `d_ref`.
fn laser_vec(cal: &Calibration, d_ref: &Vector3<f64>) -> Option<[f64; 7]> {
    let l = cal.laser.as_ref()?;
    let d = Vector3::from(l.direction).normalize();
    let (b1, b2) = tangent_basis(d_ref);
    let dd = d - d_ref;
    Some([
        l.origin[0],
        l.origin[1],
        l.origin[2],
        b1.dot(&dd),
        b2.dot(&dd),
        l.range_scale - 1.0,
        l.range_offset_mm,
    ])
}

/// 3-D point of measured range `rho` and its Jacobian w.r.t. `[O, a, b, ds, db]` (tangent basis of
/// the result's own direction, as in its covariance).
fn point_and_jac(cal: &Calibration, rho: f64) -> Option<(Vector3<f64>, SMatrix<f64, 3, 7>)> {
    let l = cal.laser.as_ref()?;
    let o = Vector3::from(l.origin);
    let d = Vector3::from(l.direction).normalize();
    let (b1, b2) = tangent_basis(&d);
    let s = l.range_scale;
    let tau = (rho - l.range_offset_mm) / s;
    let mut j = SMatrix::<f64, 3, 7>::zeros();
    j.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&nalgebra::Matrix3::identity());
    j.set_column(3, &(b1 * tau));
    j.set_column(4, &(b2 * tau));
    j.set_column(5, &(-d * tau / s));
    j.set_column(6, &(-d / s));
    Some((o + d * tau, j))
}

const LASER_IDX: [usize; 7] = [I_O, I_O + 1, I_O + 2, I_DIR, I_DIR + 1, I_RS, I_RB];

fn laser_cov(cov: &DMatrix<f64>) -> SMatrix<f64, 7, 7> {
    SMatrix::from_fn(|i, j| {
        let x = cov[(LASER_IDX[i], LASER_IDX[j])];
        if x.is_finite() {
            x
        } else {
            0.0
        }
    })
}

fn laser_diff(
    ca: &Calibration,
    cb: &Calibration,
    cov_a: &DMatrix<f64>,
    cov_b: &DMatrix<f64>,
    span: [f64; 2],
) -> Option<LaserDiff> {
    let la = ca.laser.as_ref()?;
    let da = Vector3::from(la.direction).normalize();
    let va = laser_vec(ca, &da)?;
    let vb = laser_vec(cb, &da)?;
    let (ka, kb) = (laser_cov(cov_a), laser_cov(cov_b));
    let point = |rho: f64| -> Option<PointDiff> {
        let (pa, ja) = point_and_jac(ca, rho)?;
        let (pb, jb) = point_and_jac(cb, rho)?;
        let c = ja * ka * ja.transpose() + jb * kb * jb.transpose();
        let d = pb - pa;
        let chi2 = mahalanobis(
            &DVector::from_column_slice(d.as_slice()),
            &DMatrix::from_column_slice(3, 3, c.as_slice()),
        )
        .map(|x| x.0)
        .unwrap_or(f64::NAN);
        Some(PointDiff {
            range_mm: rho,
            diff_mm: [d.x, d.y, d.z],
            norm_mm: d.norm(),
            predicted_mm: c.trace().max(0.0).sqrt(),
            chi2,
        })
    };
    let near = point(span[0])?;
    let far = point(span[1])?;
    let ksum = ka + kb;
    let dir_var = ksum[(3, 3)] + ksum[(4, 4)];
    // identifiable parameters: an offset on a 1-D beam is a slide of the origin along it
    let offset_free = ka[(6, 6)] > 0.0 || kb[(6, 6)] > 0.0;
    let one_d = la.kind == crate::laser::LaserKind::OneD;
    let mut idx: Vec<usize> = vec![3, 4];
    if !(one_d && offset_free) {
        idx.extend([0, 1, 2]);
        if offset_free {
            idx.push(6);
        }
    }
    if ka[(5, 5)] > 0.0 && kb[(5, 5)] > 0.0 {
        idx.push(5);
    }
    idx.sort_unstable();
    let d = DVector::from_iterator(idx.len(), idx.iter().map(|&i| vb[i] - va[i]));
    let c = DMatrix::from_fn(idx.len(), idx.len(), |i, j| ksum[(idx[i], idx[j])]);
    let (chi2, dof) = mahalanobis(&d, &c).unwrap_or((f64::NAN, 0));
    let origin_ok = !(one_d && offset_free);
    let do_ = Vector3::new(vb[0] - va[0], vb[1] - va[1], vb[2] - va[2]);
    let scale_ok = ka[(5, 5)] > 0.0 && kb[(5, 5)] > 0.0;
    Some(LaserDiff {
        direction_deg: (vb[3].hypot(vb[4])).to_degrees(),
        direction_predicted_deg: dir_var.max(0.0).sqrt().to_degrees(),
        near,
        far,
        origin_mm: origin_ok.then(|| do_.norm()),
        origin_predicted_mm: origin_ok
            .then(|| (ksum[(0, 0)] + ksum[(1, 1)] + ksum[(2, 2)]).max(0.0).sqrt()),
        range_scale_diff: scale_ok.then(|| vb[5] - va[5]),
        range_scale_predicted: scale_ok.then(|| ksum[(5, 5)].sqrt()),
        chi2,
        dof,
    })
}

/// Compare two independent calibrations (the halves) of the same rig.
pub fn compare(
    ca: &Calibration,
    cb: &Calibration,
    opts: &Options,
    grid: [usize; 2],
    span: [f64; 2],
) -> Option<SplitResult> {
    let (cov_a, cov_b) = (covariance_matrix(ca)?, covariance_matrix(cb)?);
    let (ga, gb) = (params_of(ca), params_of(cb));
    let idx = cam_indices(&cov_a, &cov_b);
    let d = DVector::from_iterator(idx.len(), idx.iter().map(|&k| gb[k] - ga[k]));
    let (camera_chi2, camera_dof) =
        mahalanobis(&d, &(sub(&cov_a, &idx) + sub(&cov_b, &idx))).unwrap_or((f64::NAN, 0));
    Some(SplitResult {
        halves: [
            ca.views.iter().map(|v| v.name.clone()).collect(),
            cb.views.iter().map(|v| v.name.clone()).collect(),
        ],
        camera_chi2,
        camera_dof,
        projection: projection_diff(ca, cb, &cov_a, &cov_b, opts, grid),
        laser: laser_diff(ca, cb, &cov_a, &cov_b, span),
    })
}

/// Split-half comparison over `repeats` random splits (halves calibrated in parallel).
///
/// Errors: fewer than twice the views a calibration needs.
pub fn split_half(
    obs: &Observations,
    opts: &Options,
    s: &SplitHalfOptions,
) -> Result<SplitHalfReport> {
    let n = obs.views.len();
    let need = min_views(obs, opts);
    check_training(
        n / 2,
        need,
        &format!("split-half calibrates two halves of {n} views; each needs {need}, so at least {} views", 2 * need),
    )?;
    if s.repeats == 0 {
        return Err(Error::Invalid("split-half needs at least 1 repeat".into()));
    }
    let ranges: Vec<f64> = obs.views.iter().filter_map(|v| v.range_mm).collect();
    let span = crate::metrics::span(ranges.iter().copied());
    let span = if span[0].is_finite() {
        span
    } else {
        [500.0, 1000.0]
    };
    let mut splits = Vec::new();
    let mut failed = Vec::new();
    for (r, pair) in split_pairs(obs, s.seed, s.repeats, |h| calibrate(h, opts))
        .into_iter()
        .enumerate()
    {
        match pair.map(|(a, b)| compare(&a, &b, opts, s.grid, span)) {
            Ok(Some(sr)) => splits.push(sr),
            Ok(None) => failed.push((r, "no covariance in a half's result".to_string())),
            Err(e) => failed.push((r, e.to_string())),
        }
    }
    let mean = |f: &dyn Fn(&SplitResult) -> Option<f64>| {
        let v: Vec<f64> = splits
            .iter()
            .filter_map(f)
            .filter(|x| x.is_finite())
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let camera_ratio = mean(&|s| (s.camera_dof > 0).then(|| s.camera_chi2 / s.camera_dof as f64))
        .unwrap_or(f64::NAN);
    let projection_ratio = mean(&|s| Some(s.projection.mean_chi2 / 2.0)).unwrap_or(f64::NAN);
    let laser_ratio = mean(&|s| {
        s.laser
            .as_ref()
            .and_then(|l| (l.dof > 0).then(|| l.chi2 / l.dof as f64))
    });
    let mut warnings = Vec::new();
    for (what, r) in [
        ("camera parameters", Some(camera_ratio)),
        ("projection", Some(projection_ratio)),
        ("laser", laser_ratio),
    ] {
        if let Some(r) = r.filter(|r| *r > 2.0) {
            warnings.push(format!(
                "split-half {what}: the halves differ {:.1}x more (in variance) than their uncertainty predicts: the model or the data are wrong, or the formal covariance is too optimistic (std about {:.1}x too small)",
                r,
                r.sqrt()
            ));
        }
    }
    Ok(SplitHalfReport {
        splits,
        camera_ratio,
        projection_ratio,
        laser_ratio,
        failed,
        warnings,
    })
}
