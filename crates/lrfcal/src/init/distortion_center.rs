//! Distortion centre from the "fundamental matrix of distortion" (paper eqs. 7-11).
//!
//! Every corner satisfies `x_d^T F_H X = 0` with `F_H = [e]x H` (eq. 8), 9 unknowns up to scale
//! (eqs. 9-10), solved per view after Hartley normalisation. The centre `e` is the left null vector
//! of every `F_H`; it is shared by all views, so the views' `F_H` are stacked side by side and the
//! common left null vector taken (paper-notes step 1: far more stable than one view).
//!
//! With weak distortion `F_H` is not unique (any `[e]x H` fits), the views disagree on `e`, and
//! the stack has no clear null vector: that is detected from its singular values and the image
//! centre is returned instead, flagged.

use crate::geometry::homography::{apply, normalizing_transform, null_vector};
use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};

/// Result of the distortion-centre stage.
#[derive(Clone, Debug)]
pub struct CenterEstimate {
    /// Estimated centre `(du, dv)`, pixels.
    pub center: Vector2<f64>,
    /// `s3 / s2` of the stacked `F_H`: near 0 when the views agree on one centre.
    pub ratio: f64,
    /// `true` when the estimate was ill-determined and the image centre was used.
    pub fallback: bool,
    /// Per-view `F_H` in pixel / board coordinates (unit Frobenius norm).
    pub f: Vec<Matrix3<f64>>,
}

/// Ratio above which the stacked `F_H` is considered to have no common left null vector.
pub const CENTER_RATIO_MAX: f64 = 0.15;

/// Per-view `F_H` (eq. 9) from `(board xy, distorted pixel)` pairs; `None` with fewer than 9
/// points. `ti` is the image normalisation shared by all views.
pub fn fundamental_of_distortion(
    board: &[Vector2<f64>],
    img: &[Vector2<f64>],
    ti: &Matrix3<f64>,
) -> Option<Matrix3<f64>> {
    if board.len() < 9 {
        return None;
    }
    let tb = normalizing_transform(board);
    let mut a = DMatrix::zeros(board.len(), 9);
    for (k, (b, x)) in board.iter().zip(img).enumerate() {
        let b = apply(&tb, b);
        let x = apply(ti, x);
        let row = [
            x.x * b.x,
            x.x * b.y,
            x.x,
            x.y * b.x,
            x.y * b.y,
            x.y,
            b.x,
            b.y,
            1.0,
        ];
        for (j, v) in row.iter().enumerate() {
            a[(k, j)] = *v;
        }
    }
    let (f, _, _) = null_vector(&a);
    // back to pixel / board coordinates: x^T F X = x_n^T Fn X_n  =>  F = Ti^T Fn Tb
    let fp = ti.transpose() * Matrix3::from_row_slice(&f) * tb;
    Some(fp / fp.norm())
}

/// Estimate the common distortion centre from all views (`image_size` for the fallback).
pub fn estimate_center(views: &[crate::init::ViewPair], image_size: [u32; 2]) -> CenterEstimate {
    let (w, h) = (image_size[0] as f64, image_size[1] as f64);
    let c0 = Vector2::new((w - 1.0) / 2.0, (h - 1.0) / 2.0);
    // shared image normalisation: centre and scale of the image
    let s = 2.0 / (w + h);
    let ti = Matrix3::new(s, 0.0, -s * c0.x, 0.0, s, -s * c0.y, 0.0, 0.0, 1.0);
    let fs: Vec<Matrix3<f64>> = views
        .iter()
        .filter_map(|(b, x)| fundamental_of_distortion(b, x, &ti))
        .collect();
    if fs.len() < 2 {
        return CenterEstimate {
            center: c0,
            ratio: f64::INFINITY,
            fallback: true,
            f: fs,
        };
    }
    // stack Fn = Ti^-T F (so that e_n^T Fn = 0 with e_n = Ti e), each with unit norm
    let tit = ti
        .try_inverse()
        .unwrap_or_else(Matrix3::identity)
        .transpose();
    let mut m = nalgebra::Matrix3::zeros();
    for f in &fs {
        let fnm = tit * f;
        let fnm = fnm / fnm.norm();
        m += fnm * fnm.transpose();
    }
    let eig = m.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let s3 = eig.eigenvalues[idx[0]].max(0.0).sqrt();
    let s2 = eig.eigenvalues[idx[1]].max(0.0).sqrt();
    let ratio = if s2 > 0.0 { s3 / s2 } else { f64::INFINITY };
    let en: Vector3<f64> = eig.eigenvectors.column(idx[0]).into_owned();
    let ep = ti.try_inverse().unwrap_or_else(Matrix3::identity) * en;
    let inside = ep.z.abs() > 1e-12 && {
        let e = Vector2::new(ep.x / ep.z, ep.y / ep.z);
        e.x > -0.25 * w && e.x < 1.25 * w && e.y > -0.25 * h && e.y < 1.25 * h
    };
    if ratio > CENTER_RATIO_MAX || !inside {
        return CenterEstimate {
            center: c0,
            ratio,
            fallback: true,
            f: fs,
        };
    }
    CenterEstimate {
        center: Vector2::new(ep.x / ep.z, ep.y / ep.z),
        ratio,
        fallback: false,
        f: fs,
    }
}

/// Radial-alignment cost of a candidate centre `e` (paper-notes step 2, Hartley & Kang): with
/// the centre right, every distorted point lies on the ray from `e` through its undistorted image,
/// so `y^ (h1 . X) - x^ (h2 . X) = 0` has an exact solution per view (6 unknowns up to scale). The
/// cost is the sum over views of the smallest eigenvalue of that system's normal matrix, in
/// normalised coordinates.
pub fn radial_cost(views: &[crate::init::ViewPair], e: &Vector2<f64>, scale: f64) -> f64 {
    RadialCost::new(views, *e, scale).eval(e)
}

/// Smallest eigenvalue of a symmetric positive semi-definite 6x6 matrix by inverse iteration
/// from `v` (updated to the eigenvector). The radial system has one near-zero eigenvalue far
/// below the next (their ratio is ~(noise / image size)^2), so from the previous evaluation's
/// vector three iterations reach round-off; a full eigen-decomposition is the fallback and
/// gives the first vector.
fn min_eigenvalue(m: &nalgebra::Matrix6<f64>, v: &mut Option<nalgebra::Vector6<f64>>) -> f64 {
    if let Some(v0) = v.as_mut() {
        // a tiny shift keeps Cholesky defined when the smallest eigenvalue is ~0 (noise-free)
        let shift = 1e-13 * m.trace().abs().max(1e-300);
        let mut ms = *m;
        for k in 0..6 {
            ms[(k, k)] += shift;
        }
        if let Some(ch) = ms.cholesky() {
            for _ in 0..3 {
                let w = ch.solve(v0);
                let n = w.norm();
                if !(n.is_finite() && n > 0.0) {
                    break;
                }
                *v0 = w / n;
            }
            let lam = v0.dot(&(m * *v0));
            if lam.is_finite() {
                return lam;
            }
        }
    }
    let eig = m.symmetric_eigen();
    let i = eig.eigenvalues.imin();
    *v = Some(eig.eigenvectors.column(i).into_owned());
    eig.eigenvalues[i]
}

/// [`radial_cost`] with each view's normal matrix precomputed as a polynomial in the centre:
/// the rows are `[(v - e_y) b, -(u - e_x) b] / scale` with `b` the normalised board point, so
/// the 6x6 normal matrix is built from six 3x3 moment matrices of `b b^T` weighted by `1, u, v,
/// u^2, uv, v^2`. One evaluation then costs O(views) instead of O(corners) (the centre search
/// evaluates it ~100 times).
pub struct RadialCost {
    /// Per view: moments `[S0, Su, Sv, Suu, Suv, Svv]` (pixel offsets from `origin`) / `n`.
    views: Vec<[Matrix3<f64>; 6]>,
    /// Per view: the last eigenvector of the smallest eigenvalue (warm start).
    vecs: Vec<Option<nalgebra::Vector6<f64>>>,
    origin: Vector2<f64>,
    scale: f64,
}

impl RadialCost {
    /// Precompute the moments; `origin` (any point near the centre) keeps them well scaled.
    pub fn new(views: &[crate::init::ViewPair], origin: Vector2<f64>, scale: f64) -> Self {
        let views: Vec<[Matrix3<f64>; 6]> = views
            .iter()
            .map(|(b, x)| {
                let tb = normalizing_transform(b);
                let mut m = [Matrix3::zeros(); 6];
                for (bp, xp) in b.iter().zip(x) {
                    let bn = apply(&tb, bp);
                    let bv = Vector3::new(bn.x, bn.y, 1.0);
                    let bb = bv * bv.transpose();
                    let u = (xp.x - origin.x) / scale;
                    let v = (xp.y - origin.y) / scale;
                    for (k, w) in [1.0, u, v, u * u, u * v, v * v].into_iter().enumerate() {
                        m[k] += bb * w;
                    }
                }
                let n = b.len().max(1) as f64;
                m.map(|x| x / n)
            })
            .collect();
        let vecs: Vec<_> = vec![None; views.len()];
        Self {
            views,
            vecs,
            origin,
            scale,
        }
    }

    /// The cost at centre `e` (pixels).
    pub fn eval(&mut self, e: &Vector2<f64>) -> f64 {
        let ex = (e.x - self.origin.x) / self.scale;
        let ey = (e.y - self.origin.y) / self.scale;
        let mut total = 0.0;
        for ([s0, su, sv, suu, suv, svv], vec) in self.views.iter().zip(&mut self.vecs) {
            // sum (v-ey)^2 bb^T, -sum (v-ey)(u-ex) bb^T, sum (u-ex)^2 bb^T
            let yy = svv - sv * (2.0 * ey) + s0 * (ey * ey);
            let xy = -(suv - sv * ex - su * ey + s0 * (ex * ey));
            let xx = suu - su * (2.0 * ex) + s0 * (ex * ex);
            let mut m = nalgebra::Matrix6::<f64>::zeros();
            m.fixed_view_mut::<3, 3>(0, 0).copy_from(&yy);
            m.fixed_view_mut::<3, 3>(0, 3).copy_from(&xy);
            m.fixed_view_mut::<3, 3>(3, 0).copy_from(&xy.transpose());
            m.fixed_view_mut::<3, 3>(3, 3).copy_from(&xx);
            total += min_eigenvalue(&m, vec).max(0.0);
        }
        total
    }
}

/// Refine a centre estimate by minimising [`radial_cost`] (a 2-parameter Newton search with
/// numerical derivatives and backtracking). The stacked-`F_H` estimate of eq. 11 is algebraic in
/// all 9 entries of each `F_H` and biased by the corner noise (errors in variables: tens of pixels
/// at 0.5 px noise); the radial constraint has 6 unknowns per view and the centre enters it
/// exactly, which removes most of that bias.
pub fn refine_center(
    views: &[crate::init::ViewPair],
    e0: Vector2<f64>,
    scale: f64,
) -> Vector2<f64> {
    let mut rc = RadialCost::new(views, e0, scale);
    let mut f = |e: &Vector2<f64>| rc.eval(e);
    let mut e = e0;
    let mut fe = f(&e);
    let mut h = 0.5;
    for _ in 0..12 {
        // gradient and Hessian by central differences (step h px)
        let dx = Vector2::new(h, 0.0);
        let dy = Vector2::new(0.0, h);
        let (fxp, fxm, fyp, fym) = (f(&(e + dx)), f(&(e - dx)), f(&(e + dy)), f(&(e - dy)));
        let fxy = (f(&(e + dx + dy)) - f(&(e + dx - dy)) - f(&(e - dx + dy)) + f(&(e - dx - dy)))
            / (4.0 * h * h);
        let g = Vector2::new((fxp - fxm) / (2.0 * h), (fyp - fym) / (2.0 * h));
        let hm = nalgebra::Matrix2::new(
            (fxp - 2.0 * fe + fxm) / (h * h),
            fxy,
            fxy,
            (fyp - 2.0 * fe + fym) / (h * h),
        );
        let step = match hm.cholesky() {
            Some(c) => -c.solve(&g),
            None => -g * (10.0 / g.norm().max(1e-300)).min(1e3),
        };
        let mut t = 1.0;
        let mut moved = false;
        for _ in 0..20 {
            let cand = e + step * t;
            let fc = f(&cand);
            if fc < fe {
                e = cand;
                fe = fc;
                moved = true;
                break;
            }
            t *= 0.5;
        }
        let len = (step * t).norm();
        if !moved || len < 1e-2 {
            if h > 0.05 && !moved {
                h *= 0.2;
                continue;
            }
            break;
        }
        h = (len * 0.5).clamp(0.05, 2.0);
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The corner-by-corner normal matrix the moments replace.
    fn brute(views: &[crate::init::ViewPair], e: &Vector2<f64>, scale: f64) -> f64 {
        let mut total = 0.0;
        for (b, x) in views {
            let tb = normalizing_transform(b);
            let mut m = nalgebra::Matrix6::<f64>::zeros();
            for (bp, xp) in b.iter().zip(x) {
                let bn = apply(&tb, bp);
                let xh = (xp - e) / scale;
                let row = nalgebra::Vector6::new(
                    xh.y * bn.x,
                    xh.y * bn.y,
                    xh.y,
                    -xh.x * bn.x,
                    -xh.x * bn.y,
                    -xh.x,
                );
                m += row * row.transpose();
            }
            let ev = m.symmetric_eigenvalues();
            total += ev.iter().copied().fold(f64::INFINITY, f64::min).max(0.0) / b.len() as f64;
        }
        total
    }

    #[test]
    fn moments_match_corner_sum() {
        let (obs, _) = crate::sim::Rig::table2()
            .simulate(6, crate::sim::Noise::new(0.5, 0.5, 1.0), 3, false)
            .unwrap();
        let views: Vec<crate::init::ViewPair> = crate::init::view_pairs(&obs)
            .into_iter()
            .flatten()
            .collect();
        let mut rc = RadialCost::new(&views, Vector2::new(500.0, 390.0), 640.0);
        for e in [
            Vector2::new(509.0, 380.0),
            Vector2::new(420.0, 300.0),
            Vector2::new(700.0, 500.0),
        ] {
            let (a, b) = (rc.eval(&e), brute(&views, &e, 640.0));
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1e-12),
                "{e}: {a} vs {b}"
            );
        }
    }
}
