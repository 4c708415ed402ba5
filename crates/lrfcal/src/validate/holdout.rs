//! Prediction of a view the calibration did not see: with the camera and the laser fixed, only the
//! view's board pose is estimated from its corners (DLT on undistorted corners, Zhang's pose of eq.
//! 27, then Levenberg-Marquardt on the 6 pose parameters); its range is then predicted where the
//! beam meets that board plane (eqs. 29-31), through the range model.

use crate::camera::Camera;
use crate::geometry::homography::dlt;
use crate::geometry::rotation::cgr;
use crate::geometry::Pose;
use crate::init::zhang::pose_from_homography;
use crate::obs::{Board, View};
use crate::Calibration;
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Outcome of predicting one held-out view.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct HeldOutView {
    /// View name.
    pub name: String,
    /// Fold that held it out.
    pub fold: usize,
    /// Corners of the view.
    pub n_corners: usize,
    /// Corner reprojection RMS (px) after re-estimating only this view's board pose.
    pub corner_rms_px: Option<f64>,
    /// Measured range (mm).
    pub range_mm: Option<f64>,
    /// Range predicted from the board pose and the beam, through the range model (mm).
    pub predicted_range_mm: Option<f64>,
    /// `measured - predicted` (mm).
    pub range_residual_mm: Option<f64>,
    /// Spot pixel residual (px), when a spot was seen.
    pub spot_residual_px: Option<f64>,
    /// 2-D/3-D lasers: RMS point-to-board-plane distance of the scan points (mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plane_rms_mm: Option<f64>,
    /// Why this view stands out (empty: it does not).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub flags: Vec<String>,
    /// Why it could not be predicted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

fn residuals(cam: &Camera, pose: &Pose, pts: &[(Vector3<f64>, Vector2<f64>)]) -> Option<Vec<f64>> {
    let mut r = Vec::with_capacity(2 * pts.len());
    for (p, x) in pts {
        let q = cam.project(&pose.apply(p))?;
        r.push(q.x - x.x);
        r.push(q.y - x.y);
    }
    Some(r)
}

fn perturb(pose: &Pose, d: &SVector<f64, 6>) -> Pose {
    Pose {
        r: cgr(&Vector3::new(d[0], d[1], d[2])) * pose.r,
        t: pose.t + Vector3::new(d[3], d[4], d[5]),
    }
}

/// The board pose of one view with the camera fixed, and its corner RMS (px). `None` when fewer
/// than 4 corners are seen or the corners cannot be explained by a board in front of the camera.
pub fn fit_pose(cam: &Camera, board: &Board, view: &View) -> Option<(Pose, f64)> {
    let pts = view.correspondences(board);
    if pts.len() < 4 {
        return None;
    }
    let mut bxy = Vec::with_capacity(pts.len());
    let mut ideal = Vec::with_capacity(pts.len());
    for (p, x) in &pts {
        bxy.push(Vector2::new(p.x, p.y));
        ideal.push(cam.undistort(x)?);
    }
    let h = dlt(&bxy, &ideal)?;
    let mut pose = pose_from_homography(&cam.intrinsics, &h)?;
    let cost = |p: &Pose| residuals(cam, p, &pts).map(|r| r.iter().map(|x| x * x).sum::<f64>());
    let mut c = cost(&pose)?;
    let mut mu = 1e-3;
    for _ in 0..50 {
        let r0 = residuals(cam, &pose, &pts)?;
        // central-difference Jacobian: CGR increment (rad-like), translation (mm)
        let mut jt = vec![[0.0; 6]; r0.len()];
        for k in 0..6 {
            let h = if k < 3 {
                1e-6
            } else {
                1e-4 * pose.t.norm().max(1.0)
            };
            let mut d = SVector::<f64, 6>::zeros();
            d[k] = h;
            let rp = residuals(cam, &perturb(&pose, &d), &pts)?;
            d[k] = -h;
            let rm = residuals(cam, &perturb(&pose, &d), &pts)?;
            for (i, row) in jt.iter_mut().enumerate() {
                row[k] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        let mut a = SMatrix::<f64, 6, 6>::zeros();
        let mut g = SVector::<f64, 6>::zeros();
        for (row, r) in jt.iter().zip(&r0) {
            let j = SVector::<f64, 6>::from_column_slice(row);
            a += j * j.transpose();
            g += j * *r;
        }
        let mut improved = false;
        while mu < 1e10 {
            let mut m = a;
            for k in 0..6 {
                m[(k, k)] += mu * a[(k, k)].max(1e-12);
            }
            let Some(ch) = m.cholesky() else {
                mu *= 10.0;
                continue;
            };
            let step = ch.solve(&(-g));
            let trial = perturb(&pose, &step);
            match cost(&trial) {
                Some(ct) if ct <= c => {
                    let rel = (c - ct) / c.max(1e-300);
                    pose = trial;
                    c = ct;
                    mu = (mu / 3.0).max(1e-12);
                    improved = rel > 1e-14;
                    break;
                }
                _ => mu *= 4.0,
            }
        }
        if !improved {
            break;
        }
    }
    Some((pose, (c / pts.len() as f64).sqrt()))
}

fn laser_rotation(l: &crate::calib::LaserResult) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| l.rotation[i][j])
}

/// Signed distances (mm) of laser points to the board plane of `board_pose` (camera frame): each
/// point's range `rho` is corrected through the range model (`(rho - offset) / scale`, the inverse
/// of the measured-range model) and carried into the camera frame by the extrinsic `ext`.
pub(crate) fn plane_distances<'a>(
    ext: &Pose,
    range_scale: f64,
    range_offset_mm: f64,
    board_pose: &Pose,
    points: impl IntoIterator<Item = &'a [f64; 3]>,
) -> Vec<f64> {
    let (n, p) = board_pose.plane();
    points
        .into_iter()
        .map(|x| {
            let x = Vector3::from(*x);
            let rho = x.norm();
            let x = if rho > 0.0 {
                x * (((rho - range_offset_mm) / range_scale) / rho)
            } else {
                x
            };
            n.dot(&(ext.r * x + ext.t - p))
        })
        .collect()
}

/// Predict a view with a calibration it did not contribute to (`fold` is only recorded).
pub fn predict_view(cal: &Calibration, board: &Board, view: &View, fold: usize) -> HeldOutView {
    let mut out = HeldOutView {
        name: view.name.clone(),
        fold,
        n_corners: view.n_corners(),
        range_mm: view.range_mm,
        ..Default::default()
    };
    let cam = cal.camera();
    if out.n_corners < 4 {
        out.error = Some(format!(
            "{} corners seen: a board pose needs at least 4",
            out.n_corners
        ));
        return out;
    }
    let Some((pose, rms)) = fit_pose(&cam, board, view) else {
        out.error = Some(format!(
            "board pose not found from {} corners with the calibrated camera",
            out.n_corners
        ));
        return out;
    };
    out.corner_rms_px = Some(rms);
    let (Some(l), Some(beam)) = (&cal.laser, cal.beam()) else {
        return out;
    };
    let (n, p) = pose.plane();
    if l.kind == crate::laser::LaserKind::OneD {
        if let Some(tau) = beam.hit(&n, &p) {
            let pred = l.range_scale * tau + l.range_offset_mm;
            out.predicted_range_mm = Some(pred);
            out.range_residual_mm = view.range_mm.map(|m| m - pred);
            if let (Some(px), Some(q)) = (view.laser_px, cam.project(&beam.point(tau))) {
                out.spot_residual_px = Some((q - Vector2::new(px[0], px[1])).norm());
            }
        } else {
            out.error = Some("beam parallel to the re-estimated board plane".into());
        }
    } else if !view.scan_points.is_empty() {
        // 2-D/3-D: laser points through the range model, into the camera frame, onto the plane
        let ext = Pose {
            r: laser_rotation(l),
            t: Vector3::from(l.translation),
        };
        let d = plane_distances(
            &ext,
            l.range_scale,
            l.range_offset_mm,
            &pose,
            &view.scan_points,
        );
        out.plane_rms_mm = crate::stats::rms(&d);
    }
    out
}
