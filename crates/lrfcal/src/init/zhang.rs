//! Intrinsics in closed form from homographies (Zhang; paper eqs. 22-26) and board poses (eq. 27).
//!
//! Each view gives two rows of `V b = 0` (eq. 23) with `b` the six entries of
//! `B = K^-T K^-1` (eqs. 24-25); with zero skew a row `B12 = 0` is added, so 2 views suffice,
//! else 3. The homographies are first mapped to normalised image coordinates (image centre, unit
//! scale) for conditioning, and `K` is mapped back. Eq. 26 has a typo: `u0 = s v0 / fv - B13 fu^2 /
//! lambda` (paper-notes).

use crate::camera::Intrinsics;
use crate::geometry::rotation::nearest_rotation;
use crate::geometry::Pose;
use nalgebra::{DMatrix, Matrix3, Vector3};

fn v_ij(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (hi, hj) = (h.column(i), h.column(j));
    [
        hi[0] * hj[0],
        hi[0] * hj[1] + hi[1] * hj[0],
        hi[1] * hj[1],
        hi[2] * hj[0] + hi[0] * hj[2],
        hi[2] * hj[1] + hi[1] * hj[2],
        hi[2] * hj[2],
    ]
}

/// Closed-form intrinsics. Returns the intrinsics and the ratio of the two smallest singular values
/// of `V` (near 1 means `b` is not determined: boards (nearly) parallel).
pub fn intrinsics(
    hs: &[Matrix3<f64>],
    image_size: [u32; 2],
    zero_skew: bool,
) -> Option<(Intrinsics, f64)> {
    let need = if zero_skew { 2 } else { 3 };
    if hs.len() < need {
        return None;
    }
    let (w, h) = (image_size[0] as f64, image_size[1] as f64);
    let s = 2.0 / (w + h);
    let n = Matrix3::new(
        s,
        0.0,
        -s * (w - 1.0) / 2.0,
        0.0,
        s,
        -s * (h - 1.0) / 2.0,
        0.0,
        0.0,
        1.0,
    );
    let rows = 2 * hs.len() + usize::from(zero_skew);
    let mut v = DMatrix::zeros(rows, 6);
    for (k, hp) in hs.iter().enumerate() {
        let hn = n * hp;
        let hn = hn / hn.norm();
        let v12 = v_ij(&hn, 0, 1);
        let v11 = v_ij(&hn, 0, 0);
        let v22 = v_ij(&hn, 1, 1);
        for j in 0..6 {
            v[(2 * k, j)] = v12[j];
            v[(2 * k + 1, j)] = v11[j] - v22[j];
        }
    }
    if zero_skew {
        v[(rows - 1, 1)] = 10.0; // B12 = 0 <=> skew = 0 (weighted well above the data rows)
    }
    let (b, s0, s1) = crate::geometry::homography::null_vector(&v);
    let mut b = b;
    if b[0] < 0.0 {
        b.iter_mut().for_each(|x| *x = -*x);
    }
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    if den.abs() < 1e-300 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    if lambda / b11 <= 0.0 || lambda * b11 / den <= 0.0 {
        return None;
    }
    let fu = (lambda / b11).sqrt();
    let fv = (lambda * b11 / den).sqrt();
    let skew = -b12 * fu * fu * fv / lambda;
    let u0 = skew * v0 / fv - b13 * fu * fu / lambda;
    let kn = Matrix3::new(fu, skew, u0, 0.0, fv, v0, 0.0, 0.0, 1.0);
    let k = n.try_inverse()? * kn;
    let k = k / k[(2, 2)];
    let intr = Intrinsics::new(
        k[(0, 0)],
        k[(1, 1)],
        if zero_skew { 0.0 } else { k[(0, 1)] },
        k[(0, 2)],
        k[(1, 2)],
    );
    let ratio = if s1 > 0.0 { s0 / s1 } else { 1.0 };
    (intr.fu.is_finite() && intr.fv.is_finite()).then_some((intr, ratio))
}

/// Board pose from a homography and `K` (eq. 27, with the typos fixed): `lambda = 1/|K^-1 h1|`,
/// `r1 = lambda K^-1 h1`, `r2 = lambda K^-1 h2`, `r3 = r1 x r2`, `t = lambda K^-1 h3`, then the
/// nearest rotation. The sign is chosen so the board is in front of the camera.
pub fn pose_from_homography(k: &Intrinsics, h: &Matrix3<f64>) -> Option<Pose> {
    let ki = k.matrix().try_inverse()?;
    let a = ki * h;
    let (a1, a2, a3): (Vector3<f64>, Vector3<f64>, Vector3<f64>) =
        (a.column(0).into(), a.column(1).into(), a.column(2).into());
    let mut lambda = 2.0 / (a1.norm() + a2.norm());
    if a3.z * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1 = a1 * lambda;
    let r2 = a2 * lambda;
    let r3 = r1.cross(&r2);
    let r = nearest_rotation(&Matrix3::from_columns(&[r1, r2, r3]));
    let t = a3 * lambda;
    (t.z > 0.0).then_some(Pose { r, t })
}

/// Camera-only re-estimate of the focal scale with the principal point, aspect and skew of `k`
/// held: returns `(eps, var)` with the focal lengths to be multiplied by `1 + eps`, and the
/// variance of `eps` from the equations' own scatter.
///
/// With zero skew, scaling both focal lengths by `1 + eps` maps `K^-1 h` to
/// `diag(q', q', 1) K^-1 h` with `q' = 1 / (1 + eps)`, so Zhang's two constraints per view
/// (eq. 23: `r1 . r2 = 0`, `|r1| = |r2|`) become linear in `q = q'^2`:
/// `q (r1x r2x + r1y r2y) = -r1z r2z` and `q (r1x^2 + r1y^2 - r2x^2 - r2y^2) = r2z^2 - r1z^2`,
/// one unknown over `2 x views` rows. Its variance lets the focal length be fused with the
/// range-based estimate ([`crate::init::laser::focal_scale_from_ranges`]).
pub fn focal_scale_from_views(k: &Intrinsics, hs: &[Matrix3<f64>]) -> Option<(f64, f64)> {
    let ki = k.matrix().try_inverse()?;
    let mut rows = Vec::with_capacity(2 * hs.len());
    for h in hs {
        let a = ki * h;
        let (a1, a2): (Vector3<f64>, Vector3<f64>) = (a.column(0).into(), a.column(1).into());
        let s = 2.0 / (a1.norm() + a2.norm());
        let (r1, r2) = (a1 * s, a2 * s);
        rows.push((r1.x * r2.x + r1.y * r2.y, -r1.z * r2.z));
        rows.push((
            r1.x * r1.x + r1.y * r1.y - r2.x * r2.x - r2.y * r2.y,
            r2.z * r2.z - r1.z * r1.z,
        ));
    }
    if rows.len() < 3 {
        return None;
    }
    let saa: f64 = rows.iter().map(|(a, _)| a * a).sum();
    let sac: f64 = rows.iter().map(|(a, c)| a * c).sum();
    if saa <= 1e-300 {
        return None;
    }
    let q = sac / saa;
    if q <= 0.0 {
        return None;
    }
    let rss: f64 = rows.iter().map(|(a, c)| (c - a * q).powi(2)).sum();
    let var_q = rss / (rows.len() - 1) as f64 / saa;
    // eps = q^-1/2 - 1, d eps / d q = -q^-3/2 / 2
    let eps = 1.0 / q.sqrt() - 1.0;
    let var = var_q * 0.25 / (q * q * q);
    (eps.is_finite() && var.is_finite()).then_some((eps, var))
}
