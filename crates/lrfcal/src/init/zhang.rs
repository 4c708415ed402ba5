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

/// Zhang's system `V` (eq. 23, rows `v12` and `v11 - v22` per view, then the zero-skew row) on
/// the homographies mapped to normalised image coordinates `N` (image centre, unit scale) and
/// scaled to unit norm; returns `V` and `N`.
fn system(
    hs: &[Matrix3<f64>],
    image_size: [u32; 2],
    zero_skew: bool,
) -> (DMatrix<f64>, Matrix3<f64>) {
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
    (v, n)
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
    let (v, n) = system(hs, image_size, zero_skew);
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

/// `log sqrt(fu fv)` of Zhang's solution `b` (eqs. 24-26, normalised coordinates): invariant to
/// the scale of `b`.
fn log_focal(b: &[f64]) -> Option<f64> {
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    // fu fv = lambda / sqrt(den)
    let x = lambda / den.sqrt();
    (x > 0.0 && x.is_finite()).then(|| 0.5 * x.ln())
}

/// A-priori variance of the focal scale of Zhang's closed form ([`intrinsics`]): the relative
/// error of `sqrt(fu fv)`, to first order in the homographies' noise `cov` (from
/// [`crate::init::decouple::polish`]).
///
/// Why not the scatter of [`focal_scale_from_views`]: that re-solve holds the principal point,
/// so its residuals miss the principal point's own uncertainty, which is most of the focal
/// length's with few views (3 views: its variance was ~10x too small and the fusion with the
/// range-based scale trusted Zhang's focal length where it was 10-40 % off). Here the whole
/// closed form is propagated: each view's two constraints `g = (h1^T B h2, h1^T B h1 -
/// h2^T B h2)` (eq. 23) have gradients `B h2, B h1` and `2 B h1, -2 B h2` in the columns, so
/// `Cov(g)` follows from `cov`; the null vector `b` of `V` moves by `-(V^T V)^+ V^T dg`
/// (first-order perturbation of the smallest singular vector), and the focal scale by the
/// gradient of `log sqrt(fu fv)` in `b`.
pub fn focal_scale_variance(
    hs: &[Matrix3<f64>],
    image_size: [u32; 2],
    zero_skew: bool,
    cov: &crate::init::decouple::HomographyCovariance,
) -> Option<f64> {
    use nalgebra::{DVector, Matrix6, SMatrix, Vector6};
    let nv = hs.len();
    if nv < 2 || cov.views.len() != nv {
        return None;
    }
    let (v, n) = system(hs, image_size, zero_skew);
    let m: Matrix6<f64> = {
        let vt = v.transpose() * &v;
        Matrix6::from_fn(|i, j| vt[(i, j)])
    };
    let eig = m.symmetric_eigen();
    let imin = eig.eigenvalues.imin();
    let mut b: Vector6<f64> = eig.eigenvectors.column(imin).into();
    if b[0] < 0.0 {
        b = -b;
    }
    // pseudo-inverse of V^T V on the complement of b
    let mut mp = Matrix6::<f64>::zeros();
    for i in 0..6 {
        if i != imin {
            let e: Vector6<f64> = eig.eigenvectors.column(i).into();
            let l = eig.eigenvalues[i];
            if l <= 0.0 {
                return None;
            }
            mp += e * e.transpose() / l;
        }
    }
    let bm = Matrix3::new(b[0], b[1], b[3], b[1], b[2], b[4], b[3], b[4], b[5]);
    // per view: G_k (2x9), the constraints' gradient in the pixel homography's entries
    // (row-major); the norm of N H only rescales g, which is ~0 at the solution
    let mut gq = DMatrix::<f64>::zeros(2 * nv, 4);
    let mut cg = DMatrix::<f64>::zeros(2 * nv, 2 * nv);
    for (k, hp) in hs.iter().enumerate() {
        let hn = n * hp;
        let nrm = hn.norm();
        let hz = hn / nrm;
        let (h1, h2): (Vector3<f64>, Vector3<f64>) = (hz.column(0).into(), hz.column(1).into());
        let u1 = n.transpose() * bm * h1 / nrm;
        let u2 = n.transpose() * bm * h2 / nrm;
        let mut g = SMatrix::<f64, 2, 9>::zeros();
        for r in 0..3 {
            // column 0 of H: entries 3r; column 1: entries 3r + 1
            g[(0, 3 * r)] = u2[r];
            g[(0, 3 * r + 1)] = u1[r];
            g[(1, 3 * r)] = 2.0 * u1[r];
            g[(1, 3 * r + 1)] = -2.0 * u2[r];
        }
        let (l, q) = &cov.views[k];
        let c = g * l * g.transpose();
        let gqk = g * q;
        for i in 0..2 {
            for j in 0..2 {
                cg[(2 * k + i, 2 * k + j)] = c[(i, j)];
            }
            for j in 0..4 {
                gq[(2 * k + i, j)] = gqk[(i, j)];
            }
        }
    }
    let sh = DMatrix::from_fn(4, 4, |i, j| cov.shared[(i, j)]);
    cg += &gq * sh * gq.transpose();
    // the data rows of V (the zero-skew row carries no noise)
    let vd = v.rows(0, 2 * nv);
    let mpd = DMatrix::from_fn(6, 6, |i, j| mp[(i, j)]);
    let jb = &mpd * vd.transpose(); // d b / d g (up to sign)
    let cb = &jb * cg * jb.transpose();
    // gradient of log sqrt(fu fv) in b, by central differences (scale-invariant function)
    let mut grad = DVector::<f64>::zeros(6);
    let h = 1e-6;
    for i in 0..6 {
        let mut bp: Vec<f64> = b.iter().copied().collect();
        let mut bmn = bp.clone();
        bp[i] += h;
        bmn[i] -= h;
        grad[i] = (log_focal(&bp)? - log_focal(&bmn)?) / (2.0 * h);
    }
    let var = (grad.transpose() * cb * &grad)[(0, 0)];
    (var.is_finite() && var > 0.0).then_some(var)
}
