//! Decoupling the division coefficients from the homographies (paper eqs. 12-21).
//!
//! In coordinates centred on the distortion centre, `e^ = (0,0,1)` and `F^ = [e^]x H^`, so the
//! first two rows of `H^` follow from `F^` (eq. 17: `H^_1 = F^_2`, `H^_2 = -F^_1`). We re-solve
//! those two rows per view with the *common* centre imposed (the radial constraint
//! `y^ (H^_1 X) - x^ (H^_2 X) = 0`, 6 unknowns up to scale), then get every view's third row and
//! the shared `(l1, l2)` from one joint linear system (eqs. 18-19, all views together):
//! `x^ (H^_3 X) - (H^_1 X)(l1 r^2 + l2 r^4) = H^_1 X`, and the same for `y^` with `H^_2`.
//! Finally `H = T^-1 H^` (eq. 21). Coordinates are scaled by a common length so the system is
//! well conditioned; the coefficients are scaled back.

use crate::geometry::homography::{apply, normalizing_transform, null_vector};
use nalgebra::{DMatrix, DVector, Matrix3, Vector2, Vector3};

/// Result: undistorted homographies (pixel <- board xy, mm) and the division coefficients.
#[derive(Clone, Debug)]
pub struct Decoupled {
    pub homographies: Vec<Matrix3<f64>>,
    pub l1: f64,
    pub l2: f64,
}

/// `views`: `(board xy, distorted pixel)` per view; `center`: distortion centre (px);
/// `scale`: length used to normalise pixel radii (e.g. half the image diagonal);
/// `two_coeffs`: estimate `l2` too (else `l2 = 0`).
pub fn decouple(
    views: &[crate::init::ViewPair],
    center: Vector2<f64>,
    scale: f64,
    two_coeffs: bool,
) -> Option<Decoupled> {
    let nv = views.len();
    let nl = if two_coeffs { 2 } else { 1 };
    // per view: board normalisation and first two rows of H^ (normalised coordinates)
    let mut rows12 = Vec::with_capacity(nv);
    let mut tbs = Vec::with_capacity(nv);
    for (b, x) in views {
        if b.len() < 6 {
            return None;
        }
        let tb = normalizing_transform(b);
        let mut a = DMatrix::zeros(b.len(), 6);
        for (k, (bp, xp)) in b.iter().zip(x).enumerate() {
            let bn = apply(&tb, bp);
            let xh = (xp - center) / scale;
            // y^ (h1 . X) - x^ (h2 . X) = 0
            let xv = [bn.x, bn.y, 1.0];
            for j in 0..3 {
                a[(k, j)] = xh.y * xv[j];
                a[(k, 3 + j)] = -xh.x * xv[j];
            }
        }
        let (v, _, _) = null_vector(&a);
        rows12.push((
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        ));
        tbs.push(tb);
    }
    // joint system: unknowns [h3 (3 per view) ..., l1, (l2)], solved by normal equations with a
    // Schur complement on the shared coefficients (cost linear in the number of views).
    let mut a_ll = DMatrix::<f64>::zeros(nl, nl);
    let mut b_l = DVector::<f64>::zeros(nl);
    let mut blocks = Vec::with_capacity(nv);
    for (vi, (b, x)) in views.iter().enumerate() {
        let (h1, h2) = rows12[vi];
        let tb = &tbs[vi];
        let mut c = Matrix3::<f64>::zeros();
        let mut e = DMatrix::<f64>::zeros(3, nl);
        let mut rc = Vector3::<f64>::zeros();
        let mut rl = DVector::<f64>::zeros(nl);
        let mut all = DMatrix::<f64>::zeros(nl, nl);
        for (bp, xp) in b.iter().zip(x) {
            let bn = apply(tb, bp);
            let xv = Vector3::new(bn.x, bn.y, 1.0);
            let xh = (xp - center) / scale;
            let r2 = xh.norm_squared();
            for (coord, hrow) in [(xh.x, h1), (xh.y, h2)] {
                let hx = hrow.dot(&xv);
                let jh = xv * coord; // d/d h3
                let jl: Vec<f64> = if two_coeffs {
                    vec![-hx * r2, -hx * r2 * r2]
                } else {
                    vec![-hx * r2]
                };
                let rhs = hx;
                c += jh * jh.transpose();
                rc += jh * rhs;
                for p in 0..nl {
                    for q in 0..3 {
                        e[(q, p)] += jh[q] * jl[p];
                    }
                    rl[p] += jl[p] * rhs;
                    for q in 0..nl {
                        all[(p, q)] += jl[p] * jl[q];
                    }
                }
            }
        }
        let ci = c.try_inverse()?;
        // Schur: A_ll - E^T C^-1 E, b_l - E^T C^-1 rc
        let et = e.transpose();
        let cie = DMatrix::from_fn(3, 3, |i, j| ci[(i, j)]) * &e;
        a_ll += all - &et * &cie;
        let circ = ci * rc;
        b_l += rl - &et * DVector::from_column_slice(circ.as_slice());
        blocks.push((ci, e, rc));
    }
    let lam = a_ll
        .clone()
        .cholesky()
        .map(|c| c.solve(&b_l))
        .or_else(|| a_ll.lu().solve(&b_l))?;
    let mut hs = Vec::with_capacity(nv);
    for (vi, (ci, e, rc)) in blocks.into_iter().enumerate() {
        let el = &e * &lam;
        let h3 = ci * (rc - Vector3::new(el[0], el[1], el[2]));
        let (h1, h2) = rows12[vi];
        let hn = Matrix3::from_rows(&[h1.transpose(), h2.transpose(), h3.transpose()]);
        // undo scaling: x_u = e + scale * (Hn Xn), Xn = Tb X
        let t = Matrix3::new(scale, 0.0, center.x, 0.0, scale, center.y, 0.0, 0.0, 1.0);
        let h = t * hn * tbs[vi];
        let s = h[(2, 2)];
        hs.push(if s.abs() > 1e-15 { h / s } else { h });
    }
    let l1 = lam[0] / (scale * scale);
    let l2 = if two_coeffs {
        lam[1] / scale.powi(4)
    } else {
        0.0
    };
    Some(Decoupled {
        homographies: hs,
        l1,
        l2,
    })
}
