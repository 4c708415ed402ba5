//! Linear beam estimates (paper eqs. 28-32 and paper-notes steps 5-7).
//!
//! *Visible beam*: each spot pixel is undistorted, back-projected as `K^-1 x_u` (eq. 31 drops the
//! principal point and skew; we do not) and intersected with its board plane (eqs. 28-30); a 3-D
//! line is fitted to the spots (eq. 32, SVD of the centred points), oriented along increasing
//! range, and its origin placed with the ranges: `O = mean(P_i - rho_i d)`.
//!
//! *Invisible beam* (not in the paper; real altimeters): each view gives
//! `n_i . (O + rho_i d) = n_i . p_i` for its board plane, linear in `(O, d)`; >= 6 views in general
//! position, with RANSAC over views.
#![warn(missing_docs)] // issue 20: every public item documented

use crate::camera::Camera;
use crate::geometry::lines::{fit_line, ray_plane};
use crate::geometry::Pose;
use crate::laser::Beam;
use nalgebra::{DMatrix, DVector, Vector2, Vector3};
use rand::seq::index::sample;
use rand::SeedableRng;

/// 3-D spot on the board plane of `pose` seen at distorted pixel `px` (eqs. 28-31).
pub fn spot_point(camera: &Camera, pose: &Pose, px: &Vector2<f64>) -> Option<Vector3<f64>> {
    let ray = camera.ray(px)?;
    let (n, p) = pose.plane();
    let s = ray_plane(&Vector3::zeros(), &ray, &n, &p)?;
    (s > 0.0).then(|| ray * s)
}

/// Beam from 3-D spots and their ranges (`None` range: spot used for the line only).
pub fn beam_from_spots(spots: &[Vector3<f64>], ranges: &[Option<f64>]) -> Option<Beam> {
    let (c, mut d) = fit_line(spots)?;
    // orient along increasing range (or away from the camera when ranges are missing)
    let mut corr = 0.0;
    let with: Vec<(Vector3<f64>, f64)> = spots
        .iter()
        .zip(ranges)
        .filter_map(|(p, r)| r.map(|r| (*p, r)))
        .collect();
    if with.len() >= 2 {
        let rm = with.iter().map(|w| w.1).sum::<f64>() / with.len() as f64;
        for (p, r) in &with {
            corr += (p - c).dot(&d) * (r - rm);
        }
    } else {
        corr = d.dot(&c);
    }
    if corr < 0.0 {
        d = -d;
    }
    if with.is_empty() {
        return None;
    }
    let o = with
        .iter()
        .fold(Vector3::zeros(), |a, (p, r)| a + (p - d * *r))
        / with.len() as f64;
    Some(Beam::new(o, d))
}

use crate::stats::median_owned as median;

/// [`beam_from_spots`] with outlier trimming: spots far off the line through the others (a
/// reflection, a wrong blob) and ranges that disagree with the others' origin (a bad reading) are
/// dropped. Returns the beam and the masks of spots and ranges kept.
pub fn robust_beam_from_spots(
    spots: &[Vector3<f64>],
    ranges: &[Option<f64>],
) -> (Option<Beam>, Vec<bool>, Vec<bool>) {
    let n = spots.len();
    // Least median of squares over lines through pairs of spots: robust to a high-leverage
    // outlier (the nearest or farthest spot), which plain trimming of a least-squares fit is not.
    let dist_to = |c: &Vector3<f64>, d: &Vector3<f64>| -> Vec<f64> {
        spots
            .iter()
            .map(|p| ((p - c) - d * (p - c).dot(d)).norm())
            .collect()
    };
    let mut keep = vec![true; n];
    // With 4 spots a pair line leaves 2 others: too few to tell an outlier from the noise (a
    // good far spot was being rejected), so trimming starts at 5.
    if n >= 5 {
        let mut best: Option<(f64, Vec<f64>)> = None;
        // all pairs up to ~30 spots; beyond, a deterministic spread of ~450 pairs
        let stride = if n <= 30 {
            1
        } else {
            (n * (n - 1) / 2) / 450 + 1
        };
        let mut pair = 0usize;
        for i in 0..n {
            for j in i + 1..n {
                pair += 1;
                if !pair.is_multiple_of(stride) {
                    continue;
                }
                let dv = spots[j] - spots[i];
                if dv.norm() < 1e-9 {
                    continue;
                }
                let dist = dist_to(&spots[i], &dv.normalize());
                // the scatter of the others: the pair's own two distances are zero by
                // construction and would shrink the median (and the threshold below)
                let med = median(
                    dist.iter()
                        .enumerate()
                        .filter(|(k, _)| *k != i && *k != j)
                        .map(|(_, x)| *x)
                        .collect(),
                );
                if best.as_ref().is_none_or(|b| med < b.0) {
                    best = Some((med, dist));
                }
            }
        }
        if let Some((med, dist)) = best {
            // 1 mm floor: good spots scatter by a fraction of a mm at these ranges
            let thr = (6.0 * 1.4826 * med).max(1.0);
            keep = dist.iter().map(|d| *d <= thr).collect();
            // refit on the consensus and re-test (the pair line is noisier than the fit)
            let pts: Vec<Vector3<f64>> = spots
                .iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(p, _)| *p)
                .collect();
            if let Some((c, d)) = fit_line(&pts) {
                let dist = dist_to(&c, &d);
                let med = median(
                    dist.iter()
                        .zip(&keep)
                        .filter(|(_, k)| **k)
                        .map(|(x, _)| *x)
                        .collect(),
                );
                let thr = (6.0 * 1.4826 * med).max(1.0);
                keep = dist.iter().map(|x| *x <= thr).collect();
            }
        }
    }
    let sp: Vec<Vector3<f64>> = spots
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| *p)
        .collect();
    let rg: Vec<Option<f64>> = ranges
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(r, _)| *r)
        .collect();
    let Some(beam) = beam_from_spots(&sp, &rg) else {
        return (None, keep, vec![false; n]);
    };
    // ranges: each view's own origin estimate along the beam, robustly
    let along: Vec<Option<f64>> = spots
        .iter()
        .zip(ranges)
        .map(|(p, r)| r.map(|r| (p - beam.origin).dot(&beam.direction) - r))
        .collect();
    let vals: Vec<f64> = along
        .iter()
        .zip(&keep)
        .filter_map(|(a, k)| if *k { *a } else { None })
        .collect();
    let m = median(vals.clone());
    let mad = 1.4826 * median(vals.iter().map(|x| (x - m).abs()).collect());
    // as for the spots: with fewer than 5 ranges the median and MAD cannot tell a bad reading
    // from a focal-length error of the linear stage (which spreads the per-view origins
    // linearly with the range), so all are kept and the refinement weighs them
    let few = vals.len() < 5;
    let mut range_ok: Vec<bool> = along
        .iter()
        .map(|a| a.is_some_and(|a| few || (a - m).abs() <= (6.0 * mad).max(10.0)))
        .collect();
    for (r, k) in range_ok.iter_mut().zip(&keep) {
        *r &= *k;
    }
    let rg: Vec<Option<f64>> = ranges
        .iter()
        .zip(&range_ok)
        .map(|(r, k)| if *k { *r } else { None })
        .collect();
    let beam = beam_from_spots(
        &sp,
        &rg.iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| *r)
            .collect::<Vec<_>>(),
    );
    (beam, keep, range_ok)
}

/// Point-on-plane solve for `(O, d)` from planes `(n_i, p_i)` and ranges (paper-notes step 7).
pub fn beam_from_planes(planes: &[(Vector3<f64>, Vector3<f64>)], ranges: &[f64]) -> Option<Beam> {
    let m = planes.len();
    if m < 6 {
        return None;
    }
    let mut a = DMatrix::zeros(m, 6);
    let mut b = DVector::zeros(m);
    for (k, ((n, p), r)) in planes.iter().zip(ranges).enumerate() {
        for j in 0..3 {
            a[(k, j)] = n[j];
            a[(k, 3 + j)] = r * n[j];
        }
        b[k] = n.dot(p);
    }
    let x = a.svd(true, true).solve(&b, 1e-12).ok()?;
    let mut d = Vector3::new(x[3], x[4], x[5]);
    if d.norm() < 1e-9 {
        return None;
    }
    d = d.normalize();
    // with d fixed (unit), re-solve O: n_i . O = n_i . p_i - rho_i n_i . d
    let mut a3 = DMatrix::zeros(m, 3);
    let mut b3 = DVector::zeros(m);
    for (k, ((n, p), r)) in planes.iter().zip(ranges).enumerate() {
        for j in 0..3 {
            a3[(k, j)] = n[j];
        }
        b3[k] = n.dot(p) - r * n.dot(&d);
    }
    let o = a3.svd(true, true).solve(&b3, 1e-12).ok()?;
    Some(Beam::new(Vector3::new(o[0], o[1], o[2]), d))
}

/// Signed point-to-plane distance of the predicted spot of view `k` (mm).
pub fn plane_residual(beam: &Beam, plane: &(Vector3<f64>, Vector3<f64>), range: f64) -> f64 {
    plane.0.dot(&(beam.point(range) - plane.1))
}

/// RANSAC over views for the invisible beam: minimal samples of 6 views, refit on the largest
/// consensus. Returns the beam and the inlier mask.
///
/// `threshold_mm > 0`: inliers within that distance of their plane (a fixed threshold).
/// `threshold_mm <= 0`: the threshold comes from the data (least median of squares, Rousseeuw &
/// Leroy 1987): the sample whose fit leaves the smallest median |residual| over the other views
/// wins, its robust scale `s0 = 1.4826 (1 + 5 / (m - 6)) med|r|` (the plane residuals of the
/// linear stage: range noise plus the linear camera's and poses' own errors, which grow with the
/// range) gives the threshold `3.29 s0` (0.1 % two-sided for a Gaussian), and `|threshold_mm|` is
/// its floor (3.29 times the prior range noise). What this sets aside is re-tested by the
/// refinement's data snooping ([`crate::refine::robust`]) and re-admitted when it fits.
pub fn beam_from_planes_ransac(
    planes: &[(Vector3<f64>, Vector3<f64>)],
    ranges: &[f64],
    threshold_mm: f64,
    seed: u64,
) -> Option<(Beam, Vec<bool>)> {
    let m = planes.len();
    if m < 6 {
        return None;
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let resid = |b: &Beam| -> Vec<f64> {
        planes
            .iter()
            .zip(ranges)
            .map(|(pl, r)| plane_residual(b, pl, *r).abs())
            .collect()
    };
    let adaptive = threshold_mm <= 0.0;
    let floor = threshold_mm.abs();
    let iters = if m <= 8 { 1 } else { 300 };
    let mut thr = threshold_mm;
    if adaptive {
        // least median of squares over minimal samples (and the all-view fit)
        // the median over the views outside the sample: the 6 sample views fit their 5
        // parameters almost exactly, and with few views they would make the median (and the
        // threshold) near zero, leaving a handful of "inliers" that do not determine the beam
        let mut best_med = f64::INFINITY;
        let mut consider = |b: &Beam, skip: &[usize]| {
            let r: Vec<f64> = resid(b)
                .into_iter()
                .enumerate()
                .filter(|(i, _)| !skip.contains(i))
                .map(|(_, r)| r)
                .collect();
            let med = median(r);
            if med < best_med {
                best_med = med;
            }
        };
        if let Some(b) = beam_from_planes(planes, ranges) {
            consider(&b, &[]);
        }
        if m > 8 {
            for _ in 0..iters {
                let idx = sample(&mut rng, m, 6).into_vec();
                let pl: Vec<_> = idx.iter().map(|&i| planes[i]).collect();
                let rg: Vec<_> = idx.iter().map(|&i| ranges[i]).collect();
                if let Some(b) = beam_from_planes(&pl, &rg) {
                    consider(&b, &idx);
                }
            }
        }
        if !best_med.is_finite() {
            return None;
        }
        let s0 = 1.4826 * (1.0 + 5.0 / (m as f64 - 6.0).max(1.0)) * best_med;
        thr = (3.29 * s0).max(floor);
    }
    let score = |b: &Beam| -> Vec<bool> { resid(b).iter().map(|r| *r <= thr).collect() };
    let mut best: Option<(Beam, Vec<bool>)> = beam_from_planes(planes, ranges).map(|b| {
        let s = score(&b);
        (b, s)
    });
    for _ in 0..iters {
        let idx = sample(&mut rng, m, 6).into_vec();
        let pl: Vec<_> = idx.iter().map(|&i| planes[i]).collect();
        let rg: Vec<_> = idx.iter().map(|&i| ranges[i]).collect();
        if let Some(b) = beam_from_planes(&pl, &rg) {
            let s = score(&b);
            let n = s.iter().filter(|x| **x).count();
            if best
                .as_ref()
                .is_none_or(|(_, bs)| n > bs.iter().filter(|x| **x).count())
            {
                best = Some((b, s));
            }
        }
    }
    let (_, mask) = best?;
    let pl: Vec<_> = planes
        .iter()
        .zip(&mask)
        .filter(|(_, k)| **k)
        .map(|(p, _)| *p)
        .collect();
    let rg: Vec<_> = ranges
        .iter()
        .zip(&mask)
        .filter(|(_, k)| **k)
        .map(|(r, _)| *r)
        .collect();
    let b = beam_from_planes(&pl, &rg)?;
    let mask = score(&b);
    Some((b, mask))
}

/// Prior degrees of freedom of the a-priori noise model in [`focal_scale_from_ranges`].
const PRIOR_DOF: f64 = 10.0;

/// Range-based re-estimate of the focal scale (not in the paper): the ranges are in mm, the
/// homographies fix the boards only up to the focal length (a focal error scales every board's
/// depth, and the spots with it), so `P_i(eps) = O + rho_i d` with `|d| = 1` determines the
/// scale `1 + eps` of both focal lengths. `views`: `(homography, spot pixel, range)` of the
/// views whose spot and range are inliers; `d0`: the current beam direction.
///
/// Linearised about `eps = 0` (`P_i(eps) ~ P_i + eps Q_i`, `Q_i` by a finite difference through
/// eq. 27 and eqs. 28-31) and about `d0` (`d = d0 + B delta`, `B` spanning the plane normal to
/// `d0`): one linear least-squares problem in `(O, delta, eps)`, 3 rows per view. Returns
/// `(eps, var)`, the variance from the fit's own residuals. With 1 mm ranges this carries
/// several times the information of the corners on the focal length (the Cramer-Rao bound on it
/// with and without the ranges: paper-notes), which is why the linear stages use it.
pub fn focal_scale_from_ranges(
    camera: &Camera,
    views: &[(nalgebra::Matrix3<f64>, Vector2<f64>, f64)],
    d0: &Vector3<f64>,
    noise: Option<(f64, f64)>,
    h_cov: Option<&[nalgebra::SMatrix<f64, 9, 9>]>,
) -> Option<(f64, f64)> {
    use crate::init::zhang::pose_from_homography;
    use nalgebra::{Matrix6, Vector6};
    let m = views.len();
    if m < 3 {
        return None;
    }
    let step = 1e-4;
    let mut cs = *camera;
    cs.intrinsics.fu *= 1.0 + step;
    cs.intrinsics.fv *= 1.0 + step;
    cs.intrinsics.skew *= 1.0 + step;
    let a0 = if d0.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let b1 = d0.cross(&a0).normalize();
    let b2 = d0.cross(&b1);
    let mut rows = Vec::with_capacity(3 * m);
    let mut ata = Matrix6::<f64>::zeros();
    let mut atb = Vector6::<f64>::zeros();
    for (k, (h, px, rho)) in views.iter().enumerate() {
        let pose = pose_from_homography(&camera.intrinsics, h)?;
        let p0 = spot_point(camera, &pose, px)?;
        let p1 = spot_point(&cs, &pose_from_homography(&cs.intrinsics, h)?, px)?;
        let q = (p1 - p0) / step;
        let b = p0 - d0 * *rho;
        let mut a = nalgebra::SMatrix::<f64, 3, 6>::zeros();
        for r in 0..3 {
            a[(r, r)] = 1.0;
            a[(r, 3)] = rho * b1[r];
            a[(r, 4)] = rho * b2[r];
            a[(r, 5)] = -q[r];
        }
        let w = match noise {
            Some((s_px, s_r)) => {
                let dpx = 0.1;
                let pu = spot_point(camera, &pose, &(px + Vector2::new(dpx, 0.0)))?;
                let pv = spot_point(camera, &pose, &(px + Vector2::new(0.0, dpx)))?;
                let (ju, jv) = ((pu - p0) / dpx, (pv - p0) / dpx);
                let mut c = d0 * d0.transpose() * (s_r * s_r)
                    + (ju * ju.transpose() + jv * jv.transpose()) * (s_px * s_px)
                    + nalgebra::Matrix3::identity() * 1e-9;
                if let Some(lc) = h_cov.and_then(|l| l.get(k)) {
                    // the board plane's own error, from its homography's covariance: the spot
                    // point's derivative in the 8 free entries by finite differences (a tenth
                    // of each entry's standard deviation)
                    let mut jh = nalgebra::SMatrix::<f64, 3, 9>::zeros();
                    for e in 0..8 {
                        let sd = lc[(e, e)].sqrt();
                        if sd.is_nan() || sd <= 0.0 {
                            continue;
                        }
                        let step = 0.1 * sd;
                        let mut hp = *h;
                        hp[(e / 3, e % 3)] += step;
                        let pp = spot_point(
                            camera,
                            &pose_from_homography(&camera.intrinsics, &hp)?,
                            px,
                        )?;
                        jh.set_column(e, &((pp - p0) / step));
                    }
                    c += jh * lc * jh.transpose();
                }
                c.try_inverse()?
            }
            None => nalgebra::Matrix3::identity(),
        };
        ata += a.transpose() * w * a;
        atb += a.transpose() * w * b;
        rows.push((a, b, w));
    }
    let inv = ata.try_inverse()?;
    let x = inv * atb;
    let rss: f64 = rows
        .iter()
        .map(|(a, b, w)| {
            let e = a * x - b;
            (e.transpose() * w * e)[(0, 0)]
        })
        .sum();
    let dof = (3 * m - 6).max(1) as f64;
    let var = if noise.is_some() {
        // the a-priori variance, scaled up when the residuals say the noise model misses
        // something, pooled with PRIOR_DOF prior degrees of freedom (see the doc above)
        inv[(5, 5)] * ((rss + PRIOR_DOF) / (dof + PRIOR_DOF)).max(1.0)
    } else {
        rss / dof * inv[(5, 5)]
    };
    (x[5].is_finite() && var.is_finite() && var > 0.0).then_some((x[5], var))
}
