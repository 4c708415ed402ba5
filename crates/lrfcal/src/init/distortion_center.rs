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
