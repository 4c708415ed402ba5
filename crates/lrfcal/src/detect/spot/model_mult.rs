//! The single-channel spot model that scales with the albedo (the model of main before the
//! joint one of `model`): kept because on light that scales with the printed albedo (the
//! renderer of `sim::render`) it locates the spot better than the joint fit does (`fit` keeps
//! the one of the lower residual in the laser's channel).

use super::coords::Coords;
use super::decide::misfit_inflation;
use super::window::{
    add_row, board_sigma, hold, line_priors, spot6, sym2, symmetrize, to_board, to_pixels, window,
    NLINES,
};
use crate::detect::imgops::Plane;
use nalgebra::{Matrix2, SMatrix, SVector};

/// Parameters of the full model: spot (x0, y0, a, q11, q12, q22), levels of the even and odd
/// squares, edge blur sigma, shading gradient (2), offsets of up to 4 lines per board axis, then
/// their sagittas.
const NF: usize = NK + 1;

/// The normal matrix with the line offsets and blurs the window barely sees (information < 1
/// level^2 per px^2) held: their rows and columns cleared and the diagonal set to 1, so they
/// stay where they are instead of taking a huge, meaningless step. Returns which were held.
fn hold_unseen(jtj: &SMatrix<f64, NF, NF>) -> (SMatrix<f64, NF, NF>, [bool; NF]) {
    hold(jtj, |i, d| i >= 8 && d < 1.0)
}
/// Index of the spot's albedo mix `kappa` (1: the spot scales with the albedo, 0: it adds to
/// it whatever the square).
const NK: usize = 11 + 4 * NLINES;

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
    let pts = window(std::slice::from_ref(chan), 1, grid, c, r, f64::INFINITY)?;
    // (the clipped pixels are counted by the joint fit)
    // the spot is a Gaussian on the board plane: fitted in board coordinates (in the image
    // perspective and distortion skew it, which a pixel-space Gaussian turned into a bias of up
    // to 0.1 px from the white squares in its tails); its pixel centre is the board point mapped
    // back through the local Jacobian of the cell homography
    let (b0, qb) = to_board(&pts, p6)?;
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
                let (s, ds_dd, ds_dw) = q.profiles(p.as_slice(), 11, w1, false);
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
                let mut res = mu - q.v[0];
                if q.clipped[0] {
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
                add_row(&mut jtj, &mut jtr, &ji[..n], &jv[..n], res, 1.0);
            }
            data_fit.set((cost, used));
            centre_level.set(lbest);
            // priors on the line offsets (refined corners: ~0.05 px) and sagittas (lens bending of
            // a square's edge: ~0.2 px), in units of the sensor noise (2 levels): without them the
            // edge parameters of a spot on a black square trade with its faint white-square tails
            // and a few draws went 0.5 px astray
            line_priors(p, 11, &mut cost, normal.then_some((&mut jtj, &mut jtr)));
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
                symmetrize(&mut jtj);
            }
            (cost, jtj, jtr)
        };
    let (mut c0, mut jtj, mut jtr) = accumulate(&p, true);
    // the residual sum and count at `p` (the last trial may have been rejected)
    let mut fit_at_p = (data_fit.get(), centre_level.get());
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
                fit_at_p = (data_fit.get(), centre_level.get());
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
    let (c, qpx, jni) = to_pixels(&pts, [p[0], p[1]], Matrix2::new(p[3], p[4], p[4], p[5]))?;
    // covariance of the fit at the solution: sigma^2 (J^T J)^-1 with the noise sigma estimated
    // from the window's own residuals (model misfit inflates it, so a corner or an edge the
    // checker model does not quite reproduce cannot pass for a spot), the parameters the
    // window does not see held; a censored pixel above the model adds no information
    // (`jtj` is that of the accepted `p`)
    let ((rss, used), lc) = fit_at_p;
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
    let mc = p[NK] * lc + (1.0 - p[NK]) * lw;
    let ga = [mc, p[2] * (lc - lw)];
    let var_a = s2
        * (ga[0] * ga[0] * ai[(2, 2)]
            + 2.0 * ga[0] * ga[1] * ai[(2, NK)]
            + ga[1] * ga[1] * ai[(NK, NK)]);
    let amp_c = p[2] * mc;
    Some(FullFit {
        p: spot6(&c, amp_c / lc.max(1.0), &qpx),
        cov: sym2(&cov_px),
        sigma_sq: board_sigma(&qpx, &jni, 2.0 * p[8] + 1.0 / 12.0),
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
    /// Geometric-mean sigma of the spot on the board without the blur (squares; NaN unknown).
    pub(super) sigma_sq: f64,
}
