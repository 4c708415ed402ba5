//! Decoupling the division coefficients from the homographies (paper eqs. 12-21).
//!
//! In coordinates centred on the distortion centre, `e^ = (0,0,1)` and `F^ = [e^]x H^`, so the
//! first two rows of `H^` follow from `F^` (eq. 17: `H^_1 = F^_2`, `H^_2 = -F^_1`). We re-solve
//! those two rows per view with the *common* centre imposed (the radial constraint
//! `y^ (H^_1 X) - x^ (H^_2 X) = 0`, 6 unknowns up to scale), then get every view's third row and
//! the shared `(l1, l2)` from one joint linear system (eqs. 18-19, all views together):
//! `x^ (H^_3 X) - (H^_1 X)(l1 r^2 + l2 r^4) = H^_1 X`, and the same for `y^` with `H^_2`.
//! Finally `H = T^-1 H^` (eq. 21). Coordinates are scaled by a common length so the system is
//! well conditioned; the coefficients are scaled back. [`polish`] then refines the centre, the
//! coefficients and the homographies on the corner residuals (the algebraic solution is biased
//! by the noise on both sides of its equations).

use crate::geometry::homography::{apply, normalizing_transform, null_vector};
use nalgebra::{DMatrix, DVector, Matrix3, Vector2, Vector3};

/// Result: undistorted homographies (pixel <- board xy, mm) and the division coefficients.
#[derive(Clone, Debug)]
pub struct Decoupled {
    /// Per view: the homography `H = T^-1 H^` (eq. 21) from board xy (mm) to the undistorted
    /// pixel, the third row solved jointly with the distortion (eqs. 12-19).
    pub homographies: Vec<Matrix3<f64>>,
    /// Division coefficient `l1` of eq. 2 (px^-2).
    pub l1: f64,
    /// Division coefficient `l2` of eq. 2 (px^-4).
    pub l2: f64,
    /// First-order covariance of the homographies ([`polish`] only; `None` from the algebraic
    /// solution).
    pub covariance: Option<HomographyCovariance>,
}

/// First-order covariance of the polished homographies (pixel <- board xy, entries in row-major
/// order with `h33 = 1`), from the Gauss-Newton normal equations of [`polish`] and the pixel
/// noise estimated from its residuals. The views share the distortion centre and coefficients,
/// so their homographies are correlated: `Cov(h_k, h_l) = delta_kl L_k + Q_k S Q_l^T`.
#[derive(Clone, Debug)]
pub struct HomographyCovariance {
    /// Per view: `L_k` (9x9, the view's own part) and `Q_k` (9x4, its coupling to the shared
    /// distortion unknowns).
    pub views: Vec<(nalgebra::SMatrix<f64, 9, 9>, nalgebra::SMatrix<f64, 9, 4>)>,
    /// `S`: the shared unknowns' marginal covariance (per unit noise), zero for fixed ones.
    pub shared: nalgebra::Matrix4<f64>,
    /// Pixel noise variance (px^2) estimated from the residuals of the polish.
    pub sigma2: f64,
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
        covariance: None,
    })
}

/// Geometric polish of the decoupled model: the distortion centre `e`, `(l1, l2)` and every
/// view's homography by Gauss-Newton (Levenberg-Marquardt damped) on the corner residuals,
/// starting from the algebraic solution above.
///
/// Why: eqs. 7-19 are algebraic, with noisy pixels on both sides (errors in variables). The
/// centre is the worst-determined quantity (nearly degenerate with the shift of every
/// homography), and its algebraic estimate is off by several times its uncertainty, which the
/// principal point then inherits through eq. 21. Zhang's own paper refines each homography by
/// its geometric error before the closed form; here the views share the distortion, so the
/// polish is joint: per corner the residual is `undistort(x_d) - H X` (eq. 2, then eq. 21),
/// mapped back to the distorted image by the inverse Jacobian of the undistortion so that every
/// residual has the pixel noise's units and isotropy (a distorted-pixel residual, as in the
/// refinement of eq. 33, without the 1-D root solve of the projection). Normal equations with a
/// Schur complement on the 4 shared unknowns: O(corners) per iteration.
///
/// `free_center`: estimate the centre (else it stays at `center`, e.g. the image-centre fallback
/// of weak distortion, where the centre is not determined); `iters`: at most that many accepted
/// steps. Returns the polished centre and model, or `None` when the start is not usable (the
/// caller then keeps the algebraic solution).
pub fn polish(
    views: &[crate::init::ViewPair],
    center: Vector2<f64>,
    start: &Decoupled,
    scale: f64,
    two_coeffs: bool,
    free_center: bool,
    iters: usize,
) -> Option<(Vector2<f64>, Decoupled)> {
    use nalgebra::{Matrix2, SMatrix, SVector};
    type M8 = SMatrix<f64, 8, 8>;
    type M84 = SMatrix<f64, 8, 4>;
    let nv = views.len();
    if nv != start.homographies.len() || nv == 0 {
        return None;
    }
    let c0 = center;
    let to_px = Matrix3::new(scale, 0.0, c0.x, 0.0, scale, c0.y, 0.0, 0.0, 1.0);
    let from_px = Matrix3::new(
        1.0 / scale,
        0.0,
        -c0.x / scale,
        0.0,
        1.0 / scale,
        -c0.y / scale,
        0.0,
        0.0,
        1.0,
    );
    // per view: normalised board points, normalised image points, board transform
    let mut data = Vec::with_capacity(nv);
    let mut hn = Vec::with_capacity(nv);
    for ((b, x), h) in views.iter().zip(&start.homographies) {
        let tb = normalizing_transform(b);
        let tbi = tb.try_inverse()?;
        let bn: Vec<Vector2<f64>> = b.iter().map(|p| apply(&tb, p)).collect();
        let xn: Vec<Vector2<f64>> = x.iter().map(|p| (p - c0) / scale).collect();
        let m = from_px * h * tbi;
        if m[(2, 2)].abs() < 1e-12 {
            return None;
        }
        hn.push(m / m[(2, 2)]);
        data.push((bn, xn, tb));
    }
    // globals: centre offset (normalised), k1 = l1 s^2, k2 = l2 s^4
    let mut g =
        SVector::<f64, 4>::new(0.0, 0.0, start.l1 * scale * scale, start.l2 * scale.powi(4));
    // cost and (optionally) normal equations at (g, hn)
    struct Ne {
        a: Vec<M8>,
        bvec: Vec<M84>,
        r: Vec<SVector<f64, 8>>,
        gg: SMatrix<f64, 4, 4>,
        rg: SVector<f64, 4>,
    }
    struct Undist {
        d: Vector2<f64>,
        rho2: f64,
        f: f64,
        fp: f64,
        u: Vector2<f64>,
        w: Matrix2<f64>,
    }
    let eval = |g: &SVector<f64, 4>, hn: &[Matrix3<f64>], ne: Option<&mut Ne>| -> Option<f64> {
        let mut cost = 0.0;
        let mut ne = ne;
        let e = Vector2::new(g[0], g[1]);
        // undistortion at x (eq. 2) and its inverse Jacobian W = (d u / d x)^-1:
        // d u / d x = (I - a d d^T) / f with a = 2 f' / f (Sherman-Morrison)
        let undist = |x: &Vector2<f64>| -> Option<Undist> {
            let d = x - e;
            let rho2 = d.norm_squared();
            let f = 1.0 + g[2] * rho2 + g[3] * rho2 * rho2;
            let fp = g[2] + 2.0 * g[3] * rho2;
            let aa = 2.0 * fp / f;
            let den = 1.0 - aa * rho2;
            if f <= 1e-6 || den.abs() < 1e-6 {
                return None;
            }
            Some(Undist {
                d,
                rho2,
                f,
                fp,
                u: e + d / f,
                w: (Matrix2::identity() + d * d.transpose() * (aa / den)) * f,
            })
        };
        if let Some(n) = ne.as_deref_mut() {
            n.gg = SMatrix::zeros();
            n.rg = SVector::zeros();
        }
        for (vi, (bn, xn, _)) in data.iter().enumerate() {
            let h = &hn[vi];
            let mut a = M8::zeros();
            let mut bm = M84::zeros();
            let mut rv = SVector::<f64, 8>::zeros();
            for (bp, xp) in bn.iter().zip(xn) {
                let q = h * Vector3::new(bp.x, bp.y, 1.0);
                if q.z.abs() < 1e-12 {
                    return None;
                }
                let p = Vector2::new(q.x / q.z, q.y / q.z);
                // predicted distorted point: solve undistort(x) = H X by Newton from the
                // observation (2 steps: the observation is within the noise of it)
                let mut xk = *xp;
                let mut at = undist(&xk)?;
                for _ in 0..2 {
                    xk -= at.w * (at.u - p);
                    at = undist(&xk)?;
                }
                let Undist {
                    d, rho2, f, fp, w, ..
                } = at;
                let rd = xp - xk;
                cost += rd.norm_squared();
                let Some(n) = ne.as_deref_mut() else {
                    continue;
                };
                // d u / d g
                let mut jg = SMatrix::<f64, 2, 4>::zeros();
                let du_de = Matrix2::identity() * (1.0 - 1.0 / f)
                    + d * d.transpose() * (2.0 * fp / (f * f));
                jg.fixed_view_mut::<2, 2>(0, 0).copy_from(&du_de);
                let f2 = f * f;
                jg.set_column(2, &(-d * (rho2 / f2)));
                if two_coeffs {
                    jg.set_column(3, &(-d * (rho2 * rho2 / f2)));
                }
                // d r / d h = -d p / d h (h33 fixed)
                let mut jh = SMatrix::<f64, 2, 8>::zeros();
                let xv = [bp.x, bp.y, 1.0];
                for j in 0..3 {
                    jh[(0, j)] = -xv[j] / q.z;
                    jh[(1, 3 + j)] = -xv[j] / q.z;
                }
                for j in 0..2 {
                    jh[(0, 6 + j)] = p.x * xv[j] / q.z;
                    jh[(1, 6 + j)] = p.y * xv[j] / q.z;
                }
                let jg = w * jg;
                let jh = w * jh;
                a += jh.transpose() * jh;
                bm += jh.transpose() * jg;
                rv += jh.transpose() * rd;
                n.gg += jg.transpose() * jg;
                n.rg += jg.transpose() * rd;
            }
            if let Some(n) = ne.as_deref_mut() {
                n.a[vi] = a;
                n.bvec[vi] = bm;
                n.r[vi] = rv;
            }
        }
        Some(cost)
    };
    let zero_ne = || Ne {
        a: vec![M8::zeros(); nv],
        bvec: vec![M84::zeros(); nv],
        r: vec![SVector::zeros(); nv],
        gg: SMatrix::zeros(),
        rg: SVector::zeros(),
    };
    let mut ne = zero_ne();
    let mut cost = eval(&g, &hn, Some(&mut ne))?;
    let mut ne_trial = zero_ne();
    let mut lambda = 1e-4;
    let mut accepted = 0;
    for _ in 0..3 * iters {
        if accepted >= iters {
            break;
        }
        // damped Schur complement on the globals
        let mut s = ne.gg;
        let mut rs = ne.rg;
        for k in 0..4 {
            s[(k, k)] *= 1.0 + lambda;
        }
        let mut inv = Vec::with_capacity(nv);
        let mut ok = true;
        for vi in 0..nv {
            let mut a = ne.a[vi];
            for k in 0..8 {
                a[(k, k)] *= 1.0 + lambda;
            }
            let Some(ai) = a.cholesky().map(|c| c.inverse()) else {
                ok = false;
                break;
            };
            let aib = ai * ne.bvec[vi];
            s -= ne.bvec[vi].transpose() * aib;
            rs -= aib.transpose() * ne.r[vi];
            inv.push(ai);
        }
        if !ok {
            return None;
        }
        // fixed globals: zero row and column, unit diagonal (their step is then 0)
        let fixed = [!free_center, !free_center, false, !two_coeffs];
        pin_fixed(&mut s, &fixed, 1.0);
        for (k, &fx) in fixed.iter().enumerate() {
            if fx {
                rs[k] = 0.0;
            }
        }
        let dg = s.lu().solve(&rs)?;
        let gn = g - dg;
        let hnew: Vec<Matrix3<f64>> = (0..nv)
            .map(|vi| {
                let dh = inv[vi] * (ne.r[vi] - ne.bvec[vi] * dg);
                let mut h = hn[vi];
                for p in 0..8 {
                    h[(p / 3, p % 3)] -= dh[p];
                }
                h
            })
            .collect();
        // the trial's normal equations with its cost (one pass; kept when the step is taken
        // and the polish goes on, so an accepted point is not evaluated twice)
        match eval(&gn, &hnew, Some(&mut ne_trial)) {
            Some(c) if c < cost => {
                let rel = (cost - c) / cost.max(1e-300);
                g = gn;
                hn = hnew;
                accepted += 1;
                lambda = (lambda * 0.1).max(1e-8);
                cost = c;
                if rel < 1e-6 || accepted >= iters {
                    break;
                }
                std::mem::swap(&mut ne, &mut ne_trial);
            }
            _ => {
                lambda *= 10.0;
                if lambda > 1e4 {
                    break;
                }
            }
        }
    }
    let fixed = [!free_center, !free_center, false, !two_coeffs];
    // (the normal equations are those of the last linearisation point: at most one step
    // before the end, well within the noise for a covariance)
    let tbs: Vec<Matrix3<f64>> = data.iter().map(|d| d.2).collect();
    let n_corners = data.iter().map(|d| d.0.len()).sum();
    let covariance = polish_covariance(
        PolishNormal {
            a: &ne.a,
            b: &ne.bvec,
            gg: &ne.gg,
        },
        &hn,
        &tbs,
        n_corners,
        &to_px,
        &fixed,
        cost,
        scale,
    );
    let e = c0 + Vector2::new(g[0], g[1]) * scale;
    let hs = hn
        .iter()
        .zip(&data)
        .map(|(h, (_, _, tb))| {
            let m = to_px * h * tb;
            let s = m[(2, 2)];
            if s.abs() > 1e-15 {
                m / s
            } else {
                m
            }
        })
        .collect();
    Some((
        e,
        Decoupled {
            homographies: hs,
            l1: g[2] / (scale * scale),
            l2: if two_coeffs {
                g[3] / scale.powi(4)
            } else {
                0.0
            },
            covariance,
        },
    ))
}

/// Normal equations of [`polish`] (per view `A_k`, `B_k`; shared block), for the covariance.
struct PolishNormal<'a> {
    a: &'a [nalgebra::SMatrix<f64, 8, 8>],
    b: &'a [nalgebra::SMatrix<f64, 8, 4>],
    gg: &'a nalgebra::Matrix4<f64>,
}

/// Zero the rows and columns of the fixed shared unknowns (centre u, v, l1, l2) and put `diag`
/// on their diagonal: 1 in a normal matrix (the solve then gives them a zero step), 0 in its
/// inverse (zero variance).
fn pin_fixed(m: &mut nalgebra::Matrix4<f64>, fixed: &[bool; 4], diag: f64) {
    for (k, &fx) in fixed.iter().enumerate() {
        if fx {
            for j in 0..4 {
                m[(k, j)] = 0.0;
                m[(j, k)] = 0.0;
            }
            m[(k, k)] = diag;
        }
    }
}

/// [`HomographyCovariance`] from the (undamped) normal equations of [`polish`]: the inverse of
/// the Gauss-Newton matrix by its Schur complement on the shared unknowns, mapped from the
/// normalised homography parameters to the pixel homographies. The noise variance is the
/// residual cost over its degrees of freedom (thousands of corners: a steady estimate, unlike
/// the residuals of the few-equation focal-scale fits that used it).
#[allow(clippy::too_many_arguments)]
fn polish_covariance(
    ne: PolishNormal,
    hn: &[Matrix3<f64>],
    tbs: &[Matrix3<f64>],
    n_corners: usize,
    to_px: &Matrix3<f64>,
    fixed: &[bool; 4],
    cost: f64,
    scale: f64,
) -> Option<HomographyCovariance> {
    use nalgebra::{Matrix4, SMatrix};
    let nv = hn.len();
    let mut s = *ne.gg;
    let mut ais = Vec::with_capacity(nv);
    for k in 0..nv {
        let ai = ne.a[k].cholesky()?.inverse();
        s -= ne.b[k].transpose() * ai * ne.b[k];
        ais.push(ai);
    }
    pin_fixed(&mut s, fixed, 1.0);
    let mut si: Matrix4<f64> = s.try_inverse()?;
    pin_fixed(&mut si, fixed, 0.0);
    let n_free = fixed.iter().filter(|f| !**f).count();
    let dof = (2 * n_corners).checked_sub(8 * nv + n_free)?;
    if dof == 0 {
        return None;
    }
    // normalised-residual variance; the pixel noise is `scale` times it
    let sigma2_n = cost / dof as f64;
    let mut views = Vec::with_capacity(nv);
    for k in 0..nv {
        // H_px = M / M33 with M = to_px Hn Tb; d M / d Hn_pq = to_px[:, p] Tb[q, :]
        let m = to_px * hn[k] * tbs[k];
        let m33 = m[(2, 2)];
        if m33.abs() < 1e-300 {
            return None;
        }
        let mut j = SMatrix::<f64, 9, 8>::zeros();
        for prm in 0..8 {
            let (p, q) = (prm / 3, prm % 3);
            let dm = to_px.column(p) * tbs[k].row(q);
            let dh = dm / m33 - m * (dm[(2, 2)] / (m33 * m33));
            for r in 0..3 {
                for c in 0..3 {
                    j[(3 * r + c, prm)] = dh[(r, c)];
                }
            }
        }
        let l = j * ais[k] * j.transpose() * sigma2_n;
        let q = j * ais[k] * ne.b[k] * sigma2_n.sqrt();
        views.push((l, q));
    }
    Some(HomographyCovariance {
        views,
        shared: si,
        sigma2: sigma2_n * scale * scale,
    })
}
