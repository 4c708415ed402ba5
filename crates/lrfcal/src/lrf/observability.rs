//! Observability warnings and Cramer-Rao bounds of the scanner extrinsic.

use super::*;

/// Observability warnings: board normals spread (plane constraints leave the translation along a
/// common rotation axis free) and the weakest direction of the extrinsic covariance.
pub(super) fn observability(
    obs: &Observations,
    s: &State,
    idx: &[Vec<usize>],
    c6: &[Vec<f64>],
    kind: LrfKind,
    warnings: &mut Vec<Warning>,
) {
    let mut m = Matrix3::zeros();
    let mut k = 0;
    for i in 0..obs.views.len() {
        if !idx[i].is_empty() {
            let nn = s.rot[i].column(2).into_owned();
            m += nn * nn.transpose();
            k += 1;
        }
    }
    if k >= 3 {
        let e = (m / k as f64).symmetric_eigen();
        let i0 = e.eigenvalues.imin();
        let ratio = (e.eigenvalues[i0].max(0.0) / e.eigenvalues.max()).sqrt();
        if ratio < 0.15 {
            let a = e.eigenvectors.column(i0);
            warnings.push(Warning::new(WarningKind::Degenerate, None, format!(
                "the board normals nearly all lie in one plane (spread ratio {ratio:.3}): the boards are all rotated about one axis, ({:.2}, {:.2}, {:.2}) in the camera frame, which leaves the translation along it {}; tilt the board about a second axis",
                a[0], a[1], a[2], if kind == LrfKind::ThreeD { "unconstrained by the planes" } else { "and the rotation weakly constrained" }
            )));
        }
    }
    let cm = nalgebra::Matrix3::from_fn(|i, j| c6[i][j]);
    let ct = nalgebra::Matrix3::from_fn(|i, j| c6[3 + i][3 + j]);
    let er = cm.symmetric_eigen();
    let et = ct.symmetric_eigen();
    let (ir, it) = (er.eigenvalues.imax(), et.eigenvalues.imax());
    let rstd = er.eigenvalues[ir].max(0.0).sqrt().to_degrees();
    let tstd = et.eigenvalues[it].max(0.0).sqrt();
    if !(rstd.is_finite() && tstd.is_finite()) {
        warnings.push(Warning::new(
            WarningKind::Degenerate,
            None,
            "the extrinsic's covariance could not be computed: the data do not determine it".into(),
        ));
        return;
    }
    if rstd > 1.0 {
        let a = er.eigenvectors.column(ir);
        warnings.push(Warning::new(WarningKind::Degenerate, None, format!("extrinsic rotation weakly determined: {rstd:.2} deg (1 sigma) about ({:.2}, {:.2}, {:.2}); add views with other board tilts", a[0], a[1], a[2])));
    }
    if tstd > 20.0 {
        let a = et.eigenvectors.column(it);
        warnings.push(Warning::new(WarningKind::Degenerate, None, format!("extrinsic translation weakly determined: {tstd:.1} mm (1 sigma) along ({:.2}, {:.2}, {:.2}); add views with other board tilts", a[0], a[1], a[2])));
    }
}

/// Cramer-Rao bound of the extrinsic (and camera) for simulated data: the covariance of the ML
/// estimate at the true parameters with the true noise levels, from the same residual code, over
/// the same board points the estimate used (`board_idx` per view; their true positions are where
/// each point's ray meets the true board plane). Returns (rotation std deg, translation std mm,
/// 16x16 covariance).
///
/// The noise model is the simulator's and the estimator's ([`NoiseModel::Range`] by default:
/// Gaussian range noise along exact rays, so a point-to-plane distance has the std
/// `sigma |n . R u|`, the information the residual `f / g` of [`problem`] carries); the board
/// poses are nuisance parameters eliminated jointly with the camera (Schur complement of
/// [`covariance`]), exactly as in the estimator's covariance. Every view's corners enter: use
/// [`cramer_rao_of`] to count only the views the estimate used.
pub fn cramer_rao(
    obs: &Observations,
    truth: &sim::LrfTruth,
    board_idx: &[Vec<usize>],
    opts: &LrfOptions,
) -> Option<([f64; 3], [f64; 3], DMatrix<f64>)> {
    cramer_rao_with(obs, truth, board_idx, &vec![true; obs.views.len()], opts)
}

/// [`cramer_rao`] over exactly the data a calibration used: its board points per view and the
/// views whose corners entered (a view the camera-only calibration dropped is not in the bound).
pub fn cramer_rao_of(
    obs: &Observations,
    truth: &sim::LrfTruth,
    cal: &LrfCalibration,
    opts: &LrfOptions,
) -> Option<([f64; 3], [f64; 3], DMatrix<f64>)> {
    let idx: Vec<Vec<usize>> = cal
        .views
        .iter()
        .map(|v| v.board_point_indices.clone())
        .collect();
    let used: Vec<bool> = cal.views.iter().map(|v| v.used).collect();
    cramer_rao_with(obs, truth, &idx, &used, opts)
}

pub(super) fn cramer_rao_with(
    obs: &Observations,
    truth: &sim::LrfTruth,
    board_idx: &[Vec<usize>],
    used: &[bool],
    opts: &LrfOptions,
) -> Option<([f64; 3], [f64; 3], DMatrix<f64>)> {
    let n = obs.views.len();
    if used.len() != n {
        return None;
    }
    let [w, h] = obs.image_size;
    let scale = crate::refine::camera_block::half_diagonal([w, h]);
    let tied = opts.camera.model.center == CenterMode::Tied;
    let e = Pose::from(&truth.extrinsic);
    let poses: Vec<Pose> = truth.poses.iter().map(Pose::from).collect();
    let s = truth_state(truth, scale);
    // true points along the measured rays
    let pts: Vec<Vec<Vector3<f64>>> = (0..n)
        .map(|i| {
            let (nn, d) = plane_of(&poses[i]);
            board_idx
                .get(i)
                .map(|b| b.as_slice())
                .unwrap_or(&[])
                .iter()
                .filter_map(|&kk| {
                    let u = v3(&obs.views[i].scan_points[kk]).normalize();
                    // n . (R u rho + t) = d
                    let den = nn.dot(&(e.r * u));
                    (den.abs() > 1e-9).then(|| u * ((d - nn.dot(&e.t)) / den))
                })
                .collect()
        })
        .collect();
    let mut fixed = scan_fixed(&opts.camera);
    if !opts.joint {
        for f in fixed.iter_mut().take(10) {
            *f = true;
        }
    }
    let cfg = Config {
        kind: opts.camera.model.kind,
        tied,
        scale,
        fixed,
        w_corner: 1.0 / truth.noise_corner_px.max(1e-9),
        w_scan: 1.0 / truth.noise_scan_mm.max(1e-9),
        noise: opts.noise,
    };
    // laser points of a view whose pose is not estimated carry no information
    let pts = pts
        .into_iter()
        .zip(used)
        .map(|(p, &u)| if u { p } else { vec![] })
        .collect();
    let p = ScanProblem::new(obs, cfg, used.to_vec(), pts);
    let mut ne = Normal::zeros(NG, n);
    p.linearize(&s, &mut ne);
    ne.fix(&fixed);
    let (cov, _) = covariance(&ne, &fixed)?;
    let (rs, ts, _) = extrinsic_cov(&cov);
    Some((rs, ts, cov))
}

/// Errors of an estimated extrinsic against the truth: (rotation angle deg, translation mm).
pub fn extrinsic_errors(est: &Pose, truth: &Pose) -> (f64, f64) {
    (
        crate::geometry::rotation::angle_between_deg(&est.r, &truth.r),
        (est.t - truth.t).norm(),
    )
}
