//! Closed-form extrinsic estimates from board planes.
//!
//! The camera gives each board plane `n_i . X = d_i` (camera frame); a laser point `p` on board
//! `i` satisfies `n_i . (R p + t) = d_i` (`X_c = R X_l + t`).
//!
//! * 2-D (Zhang & Pless 2004): with `p = (x, y, 0)`, `R p + t = H (x, y, 1)` for
//!   `H = [r1 r2 t]`, so every point gives one equation linear in the 9 entries of `H`. Each
//!   board contributes two independent equations (a line), so the linear solve needs >= 5 boards;
//!   `[r1 r2]` is then projected onto the nearest orthonormal pair. For 3-4 boards (the minimum
//!   is 3 non-parallel planes) rotations are sampled, `t` is solved linearly for each, and the
//!   best ones are polished by Gauss-Newton.
//! * 3-D (plane to plane): the board plane fitted in the scan, `m_i . p = e_i`, must map to the
//!   camera's plane: `R m_i = n_i` (Wahba / Kabsch over the normals) and `n_i . t = d_i - e_i`
//!   (linear in `t`, >= 3 non-parallel normals).
//!
//! [`polish`] minimises the point-to-plane distances over the 6 extrinsic parameters with the
//! planes held fixed (used for RANSAC scoring and as the start of the joint refinement).

use crate::geometry::rotation::{cgr, nearest_rotation};
use crate::geometry::Pose;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// One board: its camera-frame plane and the laser points on it.
#[derive(Clone, Debug)]
pub struct PlanePoints {
    /// Unit normal, oriented so that `d > 0`.
    pub n: Vector3<f64>,
    /// Distance of the plane from the camera centre (mm): the plane is `n . x = d`.
    pub d: f64,
    /// The board points of the scan on this board (laser frame, mm).
    pub points: Vec<Vector3<f64>>,
}

/// Signed point-to-plane distances (mm) of every point under `pose`.
pub fn residuals(obs: &[PlanePoints], pose: &Pose) -> Vec<f64> {
    obs.iter()
        .flat_map(|o| {
            o.points
                .iter()
                .map(move |p| o.n.dot(&(pose.r * p + pose.t)) - o.d)
        })
        .collect()
}

/// RMS point-to-plane distance (mm).
pub fn rms(obs: &[PlanePoints], pose: &Pose) -> f64 {
    let r = residuals(obs, pose);
    (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt()
}

/// Least-squares `t` from `n_i . t = d_i - n_i . R p` for a given `R`.
fn solve_t(obs: &[PlanePoints], r: &Matrix3<f64>) -> Option<Vector3<f64>> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for o in obs {
        // weight each board equally (not by its number of points)
        let w = 1.0 / o.points.len().max(1) as f64;
        for p in &o.points {
            a += o.n * o.n.transpose() * w;
            b += o.n * (o.d - o.n.dot(&(r * p))) * w;
        }
    }
    a.try_inverse().map(|ai| ai * b)
}

/// Zhang-Pless linear solution (2-D scans, `z = 0`); needs >= 5 boards in general position.
pub fn linear_2d(obs: &[PlanePoints]) -> Option<Pose> {
    if obs.len() < 5 {
        return None;
    }
    // normalise: scale points so that the system is well conditioned
    let s = {
        let m: f64 = obs
            .iter()
            .flat_map(|o| o.points.iter().map(|p| p.norm()))
            .sum::<f64>()
            / obs.iter().map(|o| o.points.len()).sum::<usize>().max(1) as f64;
        if m > 0.0 {
            m
        } else {
            1.0
        }
    };
    let mut ata = DMatrix::<f64>::zeros(9, 9);
    let mut atb = DVector::<f64>::zeros(9);
    for o in obs {
        let w = 1.0 / o.points.len().max(1) as f64;
        for p in &o.points {
            let (x, y) = (p.x / s, p.y / s);
            let mut row = DVector::<f64>::zeros(9);
            for k in 0..3 {
                row[k] = x * o.n[k];
                row[3 + k] = y * o.n[k];
                row[6 + k] = o.n[k];
            }
            ata += &row * row.transpose() * w;
            atb += &row * (o.d / s) * w;
        }
    }
    let svd = ata.clone().svd(true, true);
    let sv = &svd.singular_values;
    if sv.min() <= 1e-12 * sv.max() {
        return None;
    }
    let h = svd.solve(&atb, 0.0).ok()?;
    let m = nalgebra::Matrix3x2::new(h[0], h[3], h[1], h[4], h[2], h[5]);
    let svd2 = m.svd(true, true);
    let q = svd2.u? * svd2.v_t?;
    let (r1, r2) = (q.column(0).into_owned(), q.column(1).into_owned());
    let r = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let r = nearest_rotation(&r);
    let t = solve_t(obs, &r)?;
    Some(Pose { r, t })
}

/// Plane-to-plane solution (3-D scans): `laser_planes[i] = (m_i, e_i)` fitted in the scan with
/// `e_i > 0`. Needs >= 3 boards with non-parallel normals.
pub fn plane_to_plane(
    cam: &[(Vector3<f64>, f64)],
    laser_planes: &[(Vector3<f64>, f64)],
) -> Option<Pose> {
    if cam.len() < 3 || cam.len() != laser_planes.len() {
        return None;
    }
    let mut h = Matrix3::zeros();
    for ((n, _), (m, _)) in cam.iter().zip(laser_planes) {
        h += n * m.transpose();
    }
    let r = nearest_rotation(&h);
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for ((n, d), (_, e)) in cam.iter().zip(laser_planes) {
        a += n * n.transpose();
        b += n * (d - e);
    }
    let t = a.try_inverse()? * b;
    Some(Pose { r, t })
}

/// Gauss-Newton / LM on the point-to-plane distances over `(CGR increment, t)` with the planes
/// fixed. Returns the polished pose and its RMS (mm).
pub fn polish(obs: &[PlanePoints], init: &Pose, iters: usize) -> (Pose, f64) {
    let mut pose = *init;
    let mut cost = rms(obs, &pose);
    let mut mu = 1e-6;
    for _ in 0..iters {
        let mut a = Matrix6::zeros();
        let mut g = Vector6::zeros();
        for o in obs {
            let w = 1.0 / o.points.len().max(1) as f64;
            for p in &o.points {
                let q = pose.r * p;
                let f = o.n.dot(&(q + pose.t)) - o.d;
                // d(cgr(s) q)/ds = -2 [q]x  =>  df/ds = -2 (n x q)... sign: n.(s x q)*2 = 2 s.(q x n)
                let js = q.cross(&o.n) * 2.0;
                let j = Vector6::new(js.x, js.y, js.z, o.n.x, o.n.y, o.n.z);
                a += j * j.transpose() * w;
                g += j * f * w;
            }
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut ad = a;
            for k in 0..6 {
                ad[(k, k)] += mu * a[(k, k)].max(1e-12);
            }
            let Some(dx) = ad.cholesky().map(|c| c.solve(&(-g))) else {
                mu *= 10.0;
                continue;
            };
            let trial = Pose {
                r: cgr(&Vector3::new(dx[0], dx[1], dx[2])) * pose.r,
                t: pose.t + Vector3::new(dx[3], dx[4], dx[5]),
            };
            let c = rms(obs, &trial);
            if c <= cost {
                let rel = (cost - c) / cost.max(1e-300);
                pose = trial;
                cost = c;
                mu = (mu * 0.3).max(1e-12);
                improved = rel > 1e-12;
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (pose, cost)
}

/// Rotation sampling + linear `t` + polish: works from 3 non-parallel boards (2-D or 3-D points).
/// Deterministic.
pub fn search(obs: &[PlanePoints], samples: usize, seed: u64) -> Option<(Pose, f64)> {
    if obs.len() < 3 {
        return None;
    }
    // subsample points for the scoring of samples
    let thin: Vec<PlanePoints> = obs
        .iter()
        .map(|o| {
            let step = (o.points.len() / 20).max(1);
            PlanePoints {
                n: o.n,
                d: o.d,
                points: o.points.iter().step_by(step).copied().collect(),
            }
        })
        .collect();
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut scored: Vec<(f64, Pose)> = Vec::with_capacity(samples);
    for _ in 0..samples {
        // uniform random rotation (unit quaternion)
        let q = loop {
            let v = nalgebra::Vector4::new(
                rng.random_range(-1.0..1.0f64),
                rng.random_range(-1.0..1.0f64),
                rng.random_range(-1.0..1.0f64),
                rng.random_range(-1.0..1.0f64),
            );
            let n = v.norm();
            if n > 1e-3 && n <= 1.0 {
                break v / n;
            }
        };
        let uq = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        ));
        let r = uq.to_rotation_matrix().into_inner();
        let Some(t) = solve_t(&thin, &r) else {
            continue;
        };
        let p = Pose { r, t };
        scored.push((rms(&thin, &p), p));
    }
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(Pose, f64)> = None;
    for (_, p) in scored.iter().take(8) {
        let (p1, _) = polish(&thin, p, 30);
        let (p2, c) = polish(obs, &p1, 30);
        if best.as_ref().is_none_or(|b| c < b.1) {
            best = Some((p2, c));
        }
    }
    best
}

/// Best closed-form estimate for 2-D scans: the Zhang-Pless linear solution (>= 5 boards) and the
/// rotation search, each polished; the lower RMS wins.
pub fn extrinsic_2d(obs: &[PlanePoints]) -> Option<(Pose, f64)> {
    let lin = linear_2d(obs).map(|p| polish(obs, &p, 50));
    let good = lin.as_ref().is_some_and(|(_, c)| c.is_finite());
    let srch = if good && obs.len() >= 6 {
        None
    } else {
        search(obs, 3000, 7)
    };
    match (lin, srch) {
        (Some(a), Some(b)) => Some(if a.1 <= b.1 { a } else { b }),
        (a, b) => a.or(b),
    }
}
