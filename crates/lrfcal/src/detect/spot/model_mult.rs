//! The single-channel spot model that scales with the albedo (the model of main before the
//! joint one of `model`): kept because on light that scales with the printed albedo (the
//! renderer of `sim::render`) it locates the spot better than the joint fit does (`fit` keeps
//! the one of the lower residual in the laser's channel).

use super::coords::Coords;
use super::decide::misfit_inflation;
use crate::detect::imgops::Plane;
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// Area of a unit pixel with unit edge normal `n` on the positive side of a line at signed
/// distance `-d` from its centre, and its derivative in `d`: the CDF of the pixel's projection
/// on the normal, a trapezoid of widths `|n_x|` and `|n_y|`.
#[inline]
fn coverage(d: f64, n: [f64; 2]) -> (f64, f64) {
    let (a, b) = if n[0].abs() >= n[1].abs() {
        (n[0].abs(), n[1].abs())
    } else {
        (n[1].abs(), n[0].abs())
    };
    let a = a.max(1e-9);
    if b < 1e-6 {
        let u = d / a + 0.5;
        return if (0.0..=1.0).contains(&u) {
            (u, 1.0 / a)
        } else {
            (u.clamp(0.0, 1.0), 0.0)
        };
    }
    let (h, k) = (0.5 * (a + b), 0.5 * (a - b));
    if d <= -h {
        (0.0, 0.0)
    } else if d >= h {
        (1.0, 0.0)
    } else if d < -k {
        ((d + h).powi(2) / (2.0 * a * b), (d + h) / (a * b))
    } else if d <= k {
        (b / (2.0 * a) + (d + k) / a, 1.0 / a)
    } else {
        (1.0 - (h - d).powi(2) / (2.0 * a * b), (h - d) / (a * b))
    }
}

/// Edge profile in [-1, 1] at signed distance `d` (px) from an ideal step with unit normal `n`:
/// pixel area coverage (exact for any edge angle) blurred by the separable 3-tap kernel
/// `(w1, 1 - 2 w1, w1)` per axis (a Gaussian blur of sigma^2 = 2 w1 for sigma <~ 0.7 px, and
/// what the renderer applies); returns the value and its derivatives in `d` and `w1`. An erf
/// profile left residuals of 3-5 levels in the edge band, a bias of up to 0.1 px on the spot.
#[inline]
fn edge_profile(d: f64, n: [f64; 2], w1: f64) -> (f64, f64, f64) {
    // beyond the reach of the taps (|n_x| + |n_y|) and of the pixel (half of it) the profile
    // is flat: most of the window
    let reach = 1.5 * (n[0].abs() + n[1].abs()) + 1e-9;
    if d.abs() > reach {
        return (d.signum(), 0.0, 0.0);
    }
    let wt = [w1, 1.0 - 2.0 * w1, w1];
    let dw = [1.0, -2.0, 1.0];
    let (mut v, mut vd, mut vw) = (0.0, 0.0, 0.0);
    for i in 0..3 {
        for j in 0..3 {
            let (c, cd) = coverage(d + (i as f64 - 1.0) * n[0] + (j as f64 - 1.0) * n[1], n);
            let w = wt[i] * wt[j];
            v += w * (2.0 * c - 1.0);
            vd += w * 2.0 * cd;
            vw += (dw[i] * wt[j] + wt[i] * dw[j]) * (2.0 * c - 1.0);
        }
    }
    (v, vd, vw)
}

/// Parameters of the full model: spot (x0, y0, a, q11, q12, q22), levels of the even and odd
/// squares, edge blur sigma, shading gradient (2), offsets of up to 4 lines per board axis, then
/// their sagittas.
const NF: usize = NK + 1;

/// The normal matrix with the line offsets and blurs the window barely sees (information < 1
/// level^2 per px^2) held: their rows and columns cleared and the diagonal set to 1, so they
/// stay where they are instead of taking a huge, meaningless step. Returns which were held.
fn hold_unseen(jtj: &SMatrix<f64, NF, NF>) -> (SMatrix<f64, NF, NF>, [bool; NF]) {
    let mut a = *jtj;
    let mut held = [false; NF];
    for i in 8..NF {
        if jtj[(i, i)] < 1.0 {
            held[i] = true;
            for j in 0..NF {
                a[(i, j)] = 0.0;
                a[(j, i)] = 0.0;
            }
            a[(i, i)] = 1.0;
        }
    }
    (a, held)
}
/// Index of the spot's albedo mix `kappa` (1: the spot scales with the albedo, 0: it adds to
/// it whatever the square).
const NK: usize = 11 + 4 * NLINES;
/// Lines per board axis whose offset is free.
const NLINES: usize = 4;

/// One pixel of the full-model window.
struct Px {
    x: f64,
    y: f64,
    v: f64,
    /// Clipped at the top of the range: only "at least 254.5" is known.
    clipped: bool,
    /// Signed px distance to the nearest line along each board axis, before the line offsets.
    t: [f64; 2],
    /// +1 right of an even line.
    sgn: [f64; 2],
    /// Line slot of the offset parameter (`NLINES`: none).
    slot: [usize; 2],
    /// Unit normal (px) of the nearest line along each board axis (gradient of `t`).
    n: [[f64; 2]; 2],
    /// Board coordinates (squares) and their gradients (rows: d bx / d(x, y), d by / d(x, y)).
    b: [f64; 2],
    jb: [[f64; 2]; 2],
    /// `4 f (1 - f)`, `f` the fractional position along the nearest line of each axis between
    /// its two corners: the shape of the gap between the bent edge and its chord.
    bend: [f64; 2],
}

/// Full spot model, maximum likelihood under constant Gaussian sensor noise with the clipped
/// pixels censored (a pixel at 255 only says "at least 254.5": it costs nothing while the model
/// is above that, so a clipped core is recovered from its rim without the truncation bias of
/// leaving pixels >= 253 out), over the whole window including the edge bands:
/// `v = V(p) [L(p) (1 + a g(p)) + a s^2 grad L . grad g]`, where
/// - `g = exp(-db^T Qb db / 2)`, `db = b(p) - b0` in board coordinates (squares): the spot is a
///   Gaussian on the board plane; fitted in pixels, the perspective and lens skew of its tails
///   (which land on white squares, ten times brighter than the black square under its centre)
///   biased the centre by up to 0.1 px. The pixel centre is `b0` mapped back through the local
///   Jacobian of the cell homographies;
/// - `L = (le + lo) / 2 + (le - lo) / 2 S_u S_v`, the checker with each edge rendered as the
///   pixel's area coverage blurred by a 3-tap kernel (`edge_profile`, `w1` free), at the
///   homography's line position plus a free offset and bend (`4 f (1 - f)` between the two
///   corners: lens distortion bends an edge away from its chord) per line, with priors of
///   0.05 px and 0.2 px. An erf profile left residuals of 3-5 levels in the band;
/// - the last term is the first-order effect of the blur acting on albedo x spot rather than
///   on each (`K * (A G) = (K * A)(K * G) + s^2 grad(K * A) . grad(K * G)`, `s^2` the kernel's
///   variance); without it, spots near an edge were biased by up to 0.15 px;
/// - `V = 1 + gx (x - xc) + gy (y - yc)`: shading (vignetting).
///
/// Levenberg-Marquardt from the edge-free fit's spot; parameters the window does not see (a
/// line with too few pixels near it) are held.
pub(super) fn fit_full(
    chan: &Plane,
    grid: &Coords,
    c: [f64; 2],
    r: f64,
    p6: &SVector<f64, 6>,
    levels: [f64; 2],
    edge_w: f64,
) -> Option<FullFit> {
    let x0 = (c[0] - r).ceil().max(0.0) as i64;
    let x1 = (c[0] + r).floor().min(chan.w as f64 - 1.0) as i64;
    let y0 = (c[1] - r).ceil().max(0.0) as i64;
    let y1 = (c[1] + r).floor().min(chan.h as f64 - 1.0) as i64;
    let mut raw = Vec::new();
    let (mut kmin, mut kmax) = ([i64::MAX; 2], [i64::MIN; 2]);
    for y in y0..=y1 {
        for x in x0..=x1 {
            if (x as f64 - c[0]).powi(2) + (y as f64 - c[1]).powi(2) > r * r {
                continue;
            }
            let Some(b) = grid.get(x, y) else { continue };
            // local scale of the board coordinates (squares per px) by central differences
            let mut g = [0.0f64; 2];
            let mut nrm = [[0.0f64; 2]; 2];
            let mut jb = [[0.0f64; 2]; 2];
            for (a, gk) in g.iter_mut().enumerate() {
                let d = |dx: i64, dy: i64| -> Option<f64> {
                    let (p, m) = (grid.get(x + dx, y + dy)?, grid.get(x - dx, y - dy)?);
                    Some(0.5 * (p[a] - m[a]) as f64)
                };
                let (gx, gy) = (
                    d(1, 0)
                        .or_else(|| {
                            Some((grid.get(x + 1, y).or(grid.get(x - 1, y))?[a] - b[a]) as f64)
                        })
                        .unwrap_or(0.0),
                    d(0, 1)
                        .or_else(|| {
                            Some((grid.get(x, y + 1).or(grid.get(x, y - 1))?[a] - b[a]) as f64)
                        })
                        .unwrap_or(0.0),
                );
                *gk = gx.hypot(gy);
                jb[a] = [gx, gy];
                if *gk > 0.0 {
                    nrm[a] = [gx / *gk, gy / *gk];
                }
            }
            if g[0] <= 0.0 || g[1] <= 0.0 {
                continue;
            }
            let v = chan.at(x as usize, y as usize) as f64;
            let mut t = [0.0; 2];
            let mut sgn = [0.0; 2];
            let mut k = [0i64; 2];
            for a in 0..2 {
                let bk = b[a] as f64;
                let kk = bk.round();
                k[a] = kk as i64;
                t[a] = (bk - kk) / g[a];
                sgn[a] = if k[a].rem_euclid(2) == 0 { 1.0 } else { -1.0 };
                kmin[a] = kmin[a].min(k[a]);
                kmax[a] = kmax[a].max(k[a]);
            }
            raw.push((
                x as f64,
                y as f64,
                v,
                t,
                sgn,
                k,
                nrm,
                [b[0] as f64, b[1] as f64],
                jb,
            ));
        }
    }
    if raw.len() < 30 {
        return None;
    }
    let pts: Vec<Px> = raw
        .into_iter()
        .map(|(x, y, v, t, sgn, k, n, b, jb)| Px {
            x,
            y,
            v,
            clipped: v >= 254.5,
            t,
            sgn,
            slot: [0, 1].map(|a| ((k[a] - kmin[a]) as usize).min(NLINES)),
            n,
            b,
            jb,
            bend: [1, 0].map(|o| {
                let f = b[o] - b[o].floor();
                4.0 * f * (1.0 - f)
            }),
        })
        .collect();
    // (the clipped pixels are counted by the joint fit)
    // the spot is a Gaussian on the board plane: fitted in board coordinates (in the image
    // perspective and distortion skew it, which a pixel-space Gaussian turned into a bias of up
    // to 0.1 px from the white squares in its tails); its pixel centre is the board point mapped
    // back through the local Jacobian of the cell homography
    let near = |bp: [f64; 2], by_board: bool| -> Option<&Px> {
        pts.iter().min_by(|u, w| {
            let du = if by_board {
                (u.b[0] - bp[0]).hypot(u.b[1] - bp[1])
            } else {
                (u.x - bp[0]).hypot(u.y - bp[1])
            };
            let dw = if by_board {
                (w.b[0] - bp[0]).hypot(w.b[1] - bp[1])
            } else {
                (w.x - bp[0]).hypot(w.y - bp[1])
            };
            du.total_cmp(&dw)
        })
    };
    let jac = |q: &Px| Matrix2::new(q.jb[0][0], q.jb[0][1], q.jb[1][0], q.jb[1][1]);
    let q0 = near([p6[0], p6[1]], false)?;
    let j0 = jac(q0);
    let j0i = j0.try_inverse()?;
    let b0 = Vector2::new(q0.b[0], q0.b[1]) + j0 * Vector2::new(p6[0] - q0.x, p6[1] - q0.y);
    let qpx = Matrix2::new(p6[3], p6[4], p6[4], p6[5]);
    let qb = j0i.transpose() * qpx * j0i;
    let mut p = SVector::<f64, NF>::zeros();
    p[0] = b0[0];
    p[1] = b0[1];
    p[2] = p6[2];
    p[3] = qb[(0, 0)];
    p[4] = 0.5 * (qb[(0, 1)] + qb[(1, 0)]);
    p[5] = qb[(1, 1)];
    p[6] = levels[0];
    p[7] = levels[1];
    // tanh(d / w) and erf(d / (sqrt 2 s)) have the same slope at s = w sqrt(2 / pi); the box
    // takes 1/12 px^2 of s^2, the 3-tap blur 2 w1
    p[8] = (0.5 * ((0.8 * edge_w).powi(2) - 1.0 / 12.0)).clamp(0.02, 0.3);
    // the albedo mix is pinned at 1 (the spot scales with the reflectance, as a laser on a
    // printed board does) by a tight prior: left free (prior 0.5 +- 0.5, or even 1 +- 0.05) it
    // raised the RMS error on the renderer's spots from 0.138 to 0.153-0.156 px
    // (tests/detect_accuracy.rs `spot_rms_over_noise_draws`) and did not fix the errors at
    // edges and corners of the additive spots of `sim::render::variation`
    let (k0, ktau) = (1.0, 1e-4);
    p[NK] = k0;
    let (xc, yc) = (c[0], c[1]);
    // cost, normal equations
    let data_fit = std::cell::Cell::new((0.0f64, 0usize));
    let centre_level = std::cell::Cell::new(0.0f64);
    // white level: the additive part of the spot's light is in units of it
    let lw = levels[0].max(levels[1]).max(1.0);
    let accumulate =
        |p: &SVector<f64, NF>, normal: bool| -> (f64, SMatrix<f64, NF, NF>, SVector<f64, NF>) {
            let mut jtj = SMatrix::<f64, NF, NF>::zeros();
            let mut jtr = SVector::<f64, NF>::zeros();
            let mut cost = 0.0;
            let mut used = 0usize;
            let (mut gbest, mut lbest) = (-1.0f64, 0.0f64);
            let w1 = p[8];
            // variance of blur + pixel box (the blur cross term below)
            let s2 = 2.0 * w1 + 1.0 / 12.0;
            for q in &pts {
                let mut s = [0.0; 2];
                let mut ds_dd = [0.0; 2];
                let mut ds_dw = [0.0; 2];
                let mut d = [0.0; 2];
                for a in 0..2 {
                    let off = if q.slot[a] < NLINES {
                        p[11 + a * NLINES + q.slot[a]]
                            + q.bend[a] * p[11 + (2 + a) * NLINES + q.slot[a]]
                    } else {
                        0.0
                    };
                    d[a] = q.t[a] - off;
                    let (pr, pd, pw) = edge_profile(d[a], q.n[a], w1);
                    s[a] = q.sgn[a] * pr;
                    ds_dd[a] = q.sgn[a] * pd;
                    ds_dw[a] = q.sgn[a] * pw;
                }
                let par = s[0] * s[1];
                let l0 = 0.5 * (p[6] + p[7]) + 0.5 * (p[6] - p[7]) * par;
                let (ux, uy) = (q.x - xc, q.y - yc);
                let vsh = 1.0 + p[9] * ux + p[10] * uy;
                let (dx, dy) = (q.b[0] - p[0], q.b[1] - p[1]);
                let e = 0.5 * (p[3] * dx * dx + 2.0 * p[4] * dx * dy + p[5] * dy * dy);
                let g = (-e.min(50.0)).exp();
                // the spot's light on this pixel: `a g m`, `m = kappa L + (1 - kappa) Lw`
                let kap = p[NK];
                let m = kap * l0 + (1.0 - kap) * lw;
                // the blur acts on albedo x spot, not on each: to first order
                // K * (A G) = (K * A)(K * G) + s^2 grad(K * A) . grad(K * G), s^2 = 2 w1 + 1 / 12
                let hl = 0.5 * (p[6] - p[7]);
                let gl = [0, 1]
                    .map(|k| hl * (ds_dd[0] * s[1] * q.n[0][k] + s[0] * ds_dd[1] * q.n[1][k]));
                let qd = [p[3] * dx + p[4] * dy, p[4] * dx + p[5] * dy];
                let gg = [0, 1].map(|k| -g * (q.jb[0][k] * qd[0] + q.jb[1][k] * qd[1]));
                let corr0 = p[2] * s2 * (gl[0] * gg[0] + gl[1] * gg[1]);
                let corr = kap * corr0;
                let mu = vsh * (l0 + p[2] * g * m + corr);
                if g > gbest {
                    gbest = g;
                    lbest = l0;
                }
                let mut res = mu - q.v;
                if q.clipped {
                    if mu >= 254.5 {
                        continue;
                    }
                    res = mu - 254.5;
                }
                cost += res * res;
                used += 1;
                if !normal {
                    continue;
                }
                let lag = m * vsh * p[2] * g;
                let k = vsh * (1.0 + kap * p[2] * g);
                let pp = k * 0.5 * (p[6] - p[7]);
                let mut jv = [0.0; 16];
                let mut ji = [0usize; 16];
                jv[0] = lag * (p[3] * dx + p[4] * dy);
                jv[1] = lag * (p[4] * dx + p[5] * dy);
                jv[2] = m * vsh * g;
                jv[3] = -0.5 * lag * dx * dx;
                jv[4] = -lag * dx * dy;
                jv[5] = -0.5 * lag * dy * dy;
                jv[6] = k * 0.5 * (1.0 + par);
                jv[7] = k * 0.5 * (1.0 - par);
                // dS/dse = -(d / se) dS/dd
                jv[8] = pp * (ds_dw[0] * s[1] + s[0] * ds_dw[1]);
                let unshaded = l0 + p[2] * g * m + corr;
                jv[9] = unshaded * ux;
                jv[10] = unshaded * uy;
                for (i, ii) in ji.iter_mut().enumerate().take(11) {
                    *ii = i;
                }
                let mut n = 11;
                for a in 0..2 {
                    if q.slot[a] < NLINES {
                        ji[n] = 11 + a * NLINES + q.slot[a];
                        jv[n] = -pp * ds_dd[a] * s[1 - a];
                        n += 1;
                    }
                }
                // sagittas after all offsets: the indices stay increasing
                for a in 0..2 {
                    if q.slot[a] < NLINES {
                        ji[n] = 11 + (2 + a) * NLINES + q.slot[a];
                        jv[n] = -pp * ds_dd[a] * s[1 - a] * q.bend[a];
                        n += 1;
                    }
                }
                ji[n] = NK;
                jv[n] = vsh * (p[2] * g * (l0 - lw) + corr0);
                n += 1;
                for i in 0..n {
                    jtr[ji[i]] += jv[i] * res;
                    for j in i..n {
                        jtj[(ji[i], ji[j])] += jv[i] * jv[j];
                    }
                }
            }
            data_fit.set((cost, used));
            centre_level.set(lbest);
            // priors on the line offsets (refined corners: ~0.05 px) and sagittas (lens bending of
            // a square's edge: ~0.2 px), in units of the sensor noise (2 levels): without them the
            // edge parameters of a spot on a black square trade with its faint white-square tails
            // and a few draws went 0.5 px astray
            for i in 11..NK {
                let tau = if i < 11 + 2 * NLINES { 0.05 } else { 0.2 };
                let w = (2.0 / tau) * (2.0 / tau);
                cost += w * p[i] * p[i];
                if normal && jtj[(i, i)] >= 1.0 {
                    jtj[(i, i)] += w;
                    jtr[i] += w * p[i];
                }
            }
            // the albedo mix's prior (see `k0` above)
            {
                let w = (2.0f64 / ktau).powi(2);
                let d = p[NK] - k0;
                cost += w * d * d;
                if normal {
                    jtj[(NK, NK)] += w;
                    jtr[NK] += w * d;
                }
            }
            if normal {
                for i in 0..NF {
                    for j in 0..i {
                        jtj[(i, j)] = jtj[(j, i)];
                    }
                }
            }
            (cost, jtj, jtr)
        };
    let (mut c0, mut jtj, mut jtr) = accumulate(&p, true);
    let mut lambda = 1e-3;
    for _ in 0..15 {
        let mut done = false;
        let mut improved = false;
        for _ in 0..8 {
            let (mut a, held) = hold_unseen(&jtj);
            for i in (0..NF).filter(|&i| !held[i]) {
                a[(i, i)] += lambda * jtj[(i, i)];
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let mut rhs = jtr;
            for i in (0..NF).filter(|&i| held[i]) {
                rhs[i] = 0.0;
            }
            let step = ch.solve(&rhs);
            let np = p - step;
            if np[3] <= 0.0
                || np[5] <= 0.0
                || !(0.0..=0.33).contains(&np[8])
                || !(-0.25..=1.25).contains(&np[NK])
            {
                lambda *= 10.0;
                continue;
            }
            let (c1, j1, r1) = accumulate(&np, true);
            if c1.is_finite() && c1 <= c0 {
                // board units: 3e-4 squares is < 0.02 px on 50 px squares
                done = step[0].abs() < 3e-4 && step[1].abs() < 3e-4;
                p = np;
                c0 = c1;
                jtj = j1;
                jtr = r1;
                lambda = (lambda * 0.3).max(1e-9);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if done || !improved {
            break;
        }
    }
    if !p.iter().all(|v| v.is_finite()) {
        return None;
    }
    let qn = near([p[0], p[1]], true)?;
    let jn = jac(qn);
    let jni = jn.try_inverse()?;
    let c = Vector2::new(qn.x, qn.y) + jni * Vector2::new(p[0] - qn.b[0], p[1] - qn.b[1]);
    let qpx = jn.transpose() * Matrix2::new(p[3], p[4], p[4], p[5]) * jn;
    // covariance of the fit at the solution: sigma^2 (J^T J)^-1 with the noise sigma estimated
    // from the window's own residuals (model misfit inflates it, so a corner or an edge the
    // checker model does not quite reproduce cannot pass for a spot), the parameters the
    // window does not see held; a censored pixel above the model adds no information
    let (_, jtj, _) = accumulate(&p, true);
    let (rss, used) = data_fit.get();
    let (a, held) = hold_unseen(&jtj);
    let nfree = held.iter().filter(|h| !**h).count();
    if used <= nfree + 5 {
        return None;
    }
    let s2 = (rss / (used - nfree) as f64).max(0.25);
    let ai = a.try_inverse()?;
    let cov_b = Matrix2::new(ai[(0, 0)], ai[(0, 1)], ai[(1, 0)], ai[(1, 1)]) * s2;
    let cov_px = jni * cov_b * jni.transpose();
    // amplitude at the centre in levels, `A = a m_c`, and its sd by the delta method
    let lc = centre_level.get();
    let mc = p[NK] * lc + (1.0 - p[NK]) * lw;
    let ga = [mc, p[2] * (lc - lw)];
    let var_a = s2
        * (ga[0] * ga[0] * ai[(2, 2)]
            + 2.0 * ga[0] * ga[1] * ai[(2, NK)]
            + ga[1] * ga[1] * ai[(NK, NK)]);
    let amp_c = p[2] * mc;
    Some(FullFit {
        p: SVector::<f64, 6>::from_column_slice(&[
            c[0],
            c[1],
            amp_c / lc.max(1.0),
            qpx[(0, 0)],
            0.5 * (qpx[(0, 1)] + qpx[(1, 0)]),
            qpx[(1, 1)],
        ]),
        cov: [
            [cov_px[(0, 0)], 0.5 * (cov_px[(0, 1)] + cov_px[(1, 0)])],
            [0.5 * (cov_px[(0, 1)] + cov_px[(1, 0)]), cov_px[(1, 1)]],
        ],
        t: amp_c
            / (var_a * misfit_inflation(s2, p[6] - p[7]))
                .max(1e-300)
                .sqrt(),
        rss,
        noise: s2.sqrt(),
    })
}

/// Result of [`fit_full`]: the spot in pixels (x0, y0, a, q11, q12, q22), the centre's
/// covariance (px^2) and the residual sum.
pub(super) struct FullFit {
    pub(super) p: SVector<f64, 6>,
    pub(super) cov: [[f64; 2]; 2],
    /// The amplitude's t statistic `a / sd(a)` (main's test against "no spot").
    pub(super) t: f64,
    /// Sum of squared residuals of the unclipped pixels (levels^2).
    pub(super) rss: f64,
    /// Noise sigma (levels) estimated from the residuals.
    pub(super) noise: f64,
}
