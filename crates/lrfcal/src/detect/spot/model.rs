//! The full spot model: the spot added to the checker albedo predicted from the fitted board,
//! every colour channel jointly, clipped pixels censored ([`fit_full`]).

use super::coords::Coords;
use super::decide::{censored_term, misfit_inflation, misfit_var};
use super::window::{
    add_row, board_sigma, hold, line_priors, spot6, sym2, symmetrize, to_board, to_pixels, window,
    Px, CLIP, NC, NLINES,
};
use crate::detect::imgops::Plane;
use nalgebra::{Matrix2, SMatrix, SVector};

/// Parameter layout: the spot centre on the board (squares, 0 and 1), its shape on the board
/// (`IQ`..: q11, q12, q22 in squares^-2), the edge blur `w1` (`IW`), the shading gradient
/// (`IS`, 2), per channel `k` the even and odd square levels and the spot amplitude (levels,
/// `IL + 3 k`..), the albedo mix `kappa` (`IK`), the line offsets (`IO`.., `2 NLINES`) and then
/// their sagittas (`2 NLINES`).
const IQ: usize = 2;
const IW: usize = 5;
const IS: usize = 6;
const IL: usize = 8;
const IK: usize = IL + 3 * NC;
const IO: usize = IK + 1;
const NF: usize = IO + 4 * NLINES;
/// Exponent of the spot's Gaussian beyond which it is taken as exactly 0 (`exp(-20.7)` = 1e-9).
const G_CUT: f64 = 20.7;
type Mat = SMatrix<f64, NF, NF>;
type Par = SVector<f64, NF>;

/// The normal matrix with the parameters that are `fixed` or that the window barely sees
/// (information < 1 level^2 per unit: a line with few pixels near it, a channel absent, a parity
/// not in the window) held: their rows and columns cleared and the diagonal set to 1, so they
/// stay where they are instead of taking a huge, meaningless step. Returns which were held.
fn hold_unseen(jtj: &Mat, fixed: &[bool; NF]) -> (Mat, [bool; NF]) {
    hold(jtj, |i, d| fixed[i] || d < if i < IW { 1e-12 } else { 1.0 })
}

/// Cost and normal equations of the model at one parameter vector.
struct Eval {
    /// Total cost (data terms of every channel plus the priors), level^2.
    cost: f64,
    /// Data cost per channel.
    per_ch: [f64; NC],
    /// Data cost per channel in units of the noise plus the local model error
    /// ([`Model::test`]; 0 without it), times the noise variance.
    test_ch: [f64; NC],
    jtj: Mat,
    jtr: Par,
    /// Sum of squared residuals and count of the unclipped observations, and that sum per
    /// channel.
    rss: f64,
    rss_ch: [f64; NC],
    used: usize,
    /// Albedo level per channel at the pixel nearest the spot centre.
    lc: [f64; NC],
    /// Clipped observations (pixel x channel) whose albedo alone (shading x checker level, the
    /// spot's light left out) lies more than [`CLIP_Z`] sd (noise plus the local model error
    /// of [`Model::test`]; 0 without it) below the clip level.
    clip_excess: usize,
}

/// Light of the spot (in sd of the noise) above which an unclipped pixel with the spot's
/// Gaussian below 0.1 is on its rim, which [`FullFit::near_misfit`] counts as near when fewer
/// than 5 pixels are.
const NEAR_SD: f64 = 3.0;

/// One unclipped observation of [`Model::eval_with`]: its residual (levels), the spot's
/// Gaussian `g` at the pixel and the spot's light there (levels, `a_k g m_k`).
#[derive(Clone, Copy)]
struct Resid {
    r: f64,
    g: f64,
    light: f64,
}

/// Sums of squared residuals and counts of the unclipped observations near the spot (its
/// Gaussian above 0.1), far from it (below 0.01) and from the lines (> 2 px, weighted as in
/// the fit), and on its rim (below 0.1, its light above [`NEAR_SD`] sd of noise), for
/// [`FullFit::near_misfit`].
#[derive(Default)]
struct NearFar {
    near: [f64; 2],
    far: [f64; 2],
    rim: [f64; 2],
}

impl NearFar {
    /// Count observation `o` of pixel `q` (`sigma`: the noise sd).
    fn add(&mut self, q: &Px, o: Resid, sigma: f64) {
        // the rim: the unclipped pixels of a spot clipped beyond g = 0.1 (with the near
        // pixels alone such a spot had none, its `near_misfit` NaN, and its clipped core did
        // not count)
        let rr = o.r * o.r;
        if o.g > 0.1 {
            self.near[0] += rr;
            self.near[1] += 1.0;
        } else if o.light > NEAR_SD * sigma {
            self.rim[0] += rr;
            self.rim[1] += 1.0;
        } else if o.g < 0.01 && q.t[0].abs().min(q.t[1].abs()) > 2.0 {
            self.far[0] += q.wt * o.r * o.r;
            self.far[1] += q.wt;
        }
    }

    /// Mean squared residual near the spot over that far from it (NaN: too few of either).
    fn misfit(&self) -> f64 {
        let [mut rn, mut nn] = self.near;
        let [rf, nf] = self.far;
        // the rim only where the near pixels are too few (on it the Gaussian fits a heavily
        // clipped spot worse: with it always, 1 more mono NIR corner spot of 30 missed)
        if nn < 5.0 {
            rn += self.rim[0];
            nn += self.rim[1];
        }
        if nn >= 5.0 && nf >= 10.0 {
            (rn / nn) / (rf / nf).max(0.25)
        } else {
            f64::NAN
        }
    }
}

/// A clipped pixel the no-spot model predicts this many sd below the clip level is evidence of
/// light the checker cannot give (P < 3e-7 each under "no spot").
const CLIP_Z: f64 = 5.0;

/// The model over a window (see [`fit_full`]).
struct Model<'a> {
    pts: &'a [Px],
    nch: usize,
    /// Window centre of the shading gradient.
    xc: f64,
    yc: f64,
    /// White level per channel: `kappa`'s unit.
    lw: [f64; NC],
    /// Noise sd of the censored terms.
    sigma: f64,
    /// For the test against "no spot": the noise variance and, per channel, the variance of
    /// the albedo model's error on an edge ([`local_misfit`]).
    test: Option<(f64, [f64; NC])>,
}

/// Share of the model error's variance at a pixel: 1 on a checker line, falling off as a
/// Gaussian of 2 px plus the blur with the distance (px) to the nearest line, to `FLAT`
/// inside a square. The albedo prediction errs at the edges and corners (misplaced or bent
/// lines, sharpening halos, JPEG ringing), much less in a square's flat interior.
#[inline]
fn local_misfit(q: &Px, blur2: f64) -> f64 {
    const FLAT: f64 = 0.05;
    let d = q.t[0].abs().min(q.t[1].abs());
    FLAT + (1.0 - FLAT) * (-0.5 * d * d / (4.0 + blur2)).exp()
}

impl Model<'_> {
    /// Whether every window pixel within 3 sigma of the spot `p` lies on one square, more than
    /// the blur's reach (1 px + 3 sigma of blur and pixel box) from its lines: there the edge
    /// profile is flat and the albedo under the spot one level.
    fn on_one_square(&self, p: &Par) -> bool {
        let reach = 1.0 + 3.0 * (2.0 * p[IW] + 1.0 / 12.0).sqrt();
        let mut parity = None;
        for q in self.pts {
            let (dx, dy) = (q.b[0] - p[0], q.b[1] - p[1]);
            let e = 0.5 * (p[IQ] * dx * dx + 2.0 * p[IQ + 1] * dx * dy + p[IQ + 2] * dy * dy);
            if e > 4.5 {
                continue;
            }
            if q.t[0].abs().min(q.t[1].abs()) <= reach {
                return false;
            }
            let par = q.sgn[0] * q.t[0].signum() * q.sgn[1] * q.t[1].signum() > 0.0;
            if *parity.get_or_insert(par) != par {
                return false;
            }
        }
        parity.is_some()
    }

    fn eval(&self, p: &Par, normal: bool) -> Eval {
        self.eval_with(p, normal, |_, _| {})
    }

    /// [`Model::eval`], calling `each(pixel, residual)` for every unclipped observation (the
    /// near / far statistics of [`NearFar`] once at the solution, not in every LM step; the
    /// residual study of the no-spot model in the tests).
    fn eval_with(&self, p: &Par, normal: bool, mut each: impl FnMut(&Px, Resid)) -> Eval {
        let mut jtj = Mat::zeros();
        let mut jtr = Par::zeros();
        let mut per_ch = [0.0; NC];
        let mut test_ch = [0.0; NC];
        let (mut rss, mut used) = (0.0, 0usize);
        let mut rss_ch = [0.0; NC];
        let mut clip_excess = 0;
        let (mut gbest, mut lc) = (-1.0f64, [0.0; NC]);
        let w1 = p[IW];
        // variance of blur + pixel box (the blur cross term below)
        let s2 = 2.0 * w1 + 1.0 / 12.0;
        let kap = p[IK];
        let mut jv = [0.0; 24];
        let mut ji = [0usize; 24];
        for q in self.pts {
            let (s, ds_dd, ds_dw) = q.profiles(p.as_slice(), IO, w1, true);
            let par = s[0] * s[1];
            let (ux, uy) = (q.x - self.xc, q.y - self.yc);
            let vsh = 1.0 + p[IS] * ux + p[IS + 1] * uy;
            let (dx, dy) = (q.b[0] - p[0], q.b[1] - p[1]);
            let e = 0.5 * (p[IQ] * dx * dx + 2.0 * p[IQ + 1] * dx * dy + p[IQ + 2] * dy * dy);
            // beyond 6.4 sigma the spot is exactly 0 (< 1e-9 of its peak before): its
            // derivatives vanish and are not accumulated (most of the window)
            let g = if e > G_CUT { 0.0 } else { (-e).exp() };
            let qd = [p[IQ] * dx + p[IQ + 1] * dy, p[IQ + 1] * dx + p[IQ + 2] * dy];
            // gradient (px) of the spot on the image
            let gg = [0, 1].map(|k| -g * (q.jb[0][k] * qd[0] + q.jb[1][k] * qd[1]));
            // gradient (px) of the parity product, per unit contrast
            let gpar = [0, 1].map(|k| ds_dd[0] * s[1] * q.n[0][k] + s[0] * ds_dd[1] * q.n[1][k]);
            let best = g > gbest;
            if best {
                gbest = g;
            }
            for k in 0..self.nch {
                let (le, lo, ak) = (p[IL + 3 * k], p[IL + 3 * k + 1], p[IL + 3 * k + 2]);
                let hl = 0.5 * (le - lo);
                let l0 = 0.5 * (le + lo) + hl * par;
                if best {
                    lc[k] = l0;
                }
                let lwk = self.lw[k];
                // the spot's light: `a (g m + kappa cross)`, `m = kappa L / Lw + 1 - kappa`;
                // with kappa > 0 the blur acts on albedo x spot, to first order
                // K * (A G) = (K * A)(K * G) + s^2 grad(K * A) . grad(K * G)
                let m = kap * l0 / lwk + (1.0 - kap);
                let cross = s2 * hl * (gpar[0] * gg[0] + gpar[1] * gg[1]) / lwk;
                let mu = vsh * l0 + ak * (g * m + kap * cross);
                let (c, res, wt) = if q.clipped[k] {
                    censored_term(mu, CLIP, self.sigma)
                } else {
                    let r = mu - q.v[k];
                    each(
                        q,
                        Resid {
                            r,
                            g,
                            light: ak * g * m,
                        },
                    );
                    rss += q.wt * r * r;
                    rss_ch[k] += q.wt * r * r;
                    used += q.wt as usize;
                    (r * r, r, 1.0)
                };
                let c = c * q.wt;
                per_ch[k] += c;
                if let Some((s2t, mv)) = self.test {
                    let v = s2t + mv[k] * local_misfit(q, s2);
                    test_ch[k] += c * s2t / v;
                    if q.clipped[k] && CLIP - vsh * l0 > CLIP_Z * v.sqrt() {
                        clip_excess += 1;
                    }
                }
                if !normal || wt <= 0.0 {
                    continue;
                }
                let lag = ak * m * g;
                // d mu / d L (the albedo through the shading and the spot's mix)
                let dl = vsh + ak * g * kap / lwk;
                let mut n = 0;
                // exact zeros (the spot's terms far from it, the edge terms away from the
                // edges, the level of the other parity) add nothing to the normal equations:
                // left out, the rank-one update shrinks from ~16 to ~3 entries on most pixels
                let mut push = |i: usize, v: f64| {
                    if v != 0.0 {
                        ji[n] = i;
                        jv[n] = v;
                        n += 1;
                    }
                };
                push(0, lag * qd[0]);
                push(1, lag * qd[1]);
                push(IQ, -0.5 * lag * dx * dx);
                push(IQ + 1, -lag * dx * dy);
                push(IQ + 2, -0.5 * lag * dy * dy);
                push(IW, dl * hl * (ds_dw[0] * s[1] + s[0] * ds_dw[1]));
                push(IS, l0 * ux);
                push(IS + 1, l0 * uy);
                push(IL + 3 * k, dl * 0.5 * (1.0 + par));
                push(IL + 3 * k + 1, dl * 0.5 * (1.0 - par));
                push(IL + 3 * k + 2, g * m + kap * cross);
                push(IK, ak * (g * (l0 / lwk - 1.0) + cross));
                for a in 0..2 {
                    if q.slot[a] < NLINES {
                        push(IO + a * NLINES + q.slot[a], -dl * hl * ds_dd[a] * s[1 - a]);
                    }
                }
                // sagittas after all offsets: the indices stay increasing
                for a in 0..2 {
                    if q.slot[a] < NLINES {
                        push(
                            IO + (2 + a) * NLINES + q.slot[a],
                            -dl * hl * ds_dd[a] * s[1 - a] * q.bend[a],
                        );
                    }
                }
                add_row(
                    &mut jtj,
                    &mut jtr,
                    &ji[..n],
                    &jv[..n],
                    res * q.wt,
                    wt * q.wt,
                );
            }
        }
        // priors on the line offsets (refined corners: ~0.05 px) and sagittas (lens bending of
        // a square's edge: ~0.2 px): without them the edge parameters of a spot on a black
        // square trade with its faint white-square tails
        let mut cost: f64 = per_ch.iter().sum();
        line_priors(p, IO, &mut cost, normal.then_some((&mut jtj, &mut jtr)));
        if normal {
            symmetrize(&mut jtj);
        }
        Eval {
            cost,
            per_ch,
            test_ch,
            jtj,
            jtr,
            rss,
            rss_ch,
            used,
            lc,
            clip_excess,
        }
    }

    /// Levenberg-Marquardt from `p` with the `fixed` parameters held; the final evaluation.
    fn solve(&self, p: &mut Par, fixed: &[bool; NF]) -> Eval {
        let mut ev = self.eval(p, true);
        let mut lambda = 1e-3;
        for _ in 0..20 {
            let mut done = false;
            let mut improved = false;
            for _ in 0..8 {
                let (mut a, held) = hold_unseen(&ev.jtj, fixed);
                for i in (0..NF).filter(|&i| !held[i]) {
                    a[(i, i)] += lambda * ev.jtj[(i, i)];
                }
                let Some(ch) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let mut rhs = ev.jtr;
                for i in (0..NF).filter(|&i| held[i]) {
                    rhs[i] = 0.0;
                }
                let step = ch.solve(&rhs);
                let np = *p - step;
                if np[IQ] <= 0.0
                    || np[IQ + 2] <= 0.0
                    || np[IQ] * np[IQ + 2] <= np[IQ + 1] * np[IQ + 1]
                    || !(0.0..=2.5).contains(&np[IW])
                    || !(-0.25..=1.25).contains(&np[IK])
                {
                    lambda *= 10.0;
                    continue;
                }
                let e1 = self.eval(&np, true);
                if e1.cost.is_finite() && e1.cost <= ev.cost {
                    // board units: 3e-4 squares is < 0.02 px on 50 px squares; with the spot
                    // held (the no-spot model: only its cost enters the likelihood ratio) a
                    // relative decrease of 1e-4 (~0.3 noise variances over the window) ends it
                    done = (step[0].abs() < 3e-4 && step[1].abs() < 3e-4 && !fixed[0])
                        || ev.cost - e1.cost < if fixed[0] { 1e-4 } else { 1e-6 } * ev.cost;
                    *p = np;
                    ev = e1;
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
        ev
    }
}

/// The start of [`fit_full`]: the window's pixels, the parameters from the edge-free spot
/// `p6` (levels per channel from the medians away from the spot and the lines, amplitudes by
/// linear least squares as the light at the centre, kappa 1) and the white level per channel.
fn start(
    chans: &[Plane],
    grid: &Coords,
    c: [f64; 2],
    r: f64,
    p6: &SVector<f64, 6>,
    edge_w: f64,
) -> Option<(Vec<Px>, Par, [f64; NC])> {
    let nch = chans.len().min(NC);
    // every pixel within 2.5 sigma of the spot (its centre's information); beyond, away from
    // the lines, every other one (the levels and the shading only): a third fewer terms
    let dense = 2.5 * (p6[3] * p6[5] - p6[4] * p6[4]).max(1e-12).powf(-0.25);
    let pts = window(chans, nch, grid, c, r, dense)?;
    let (b0, qb) = to_board(&pts, p6)?;
    let q0 = super::window::nearest(&pts, [p6[0], p6[1]], false)?;
    let mut p = Par::zeros();
    p[0] = b0[0];
    p[1] = b0[1];
    p[IQ] = qb[(0, 0)];
    p[IQ + 1] = 0.5 * (qb[(0, 1)] + qb[(1, 0)]);
    p[IQ + 2] = qb[(1, 1)];
    // tanh(d / w) and erf(d / (sqrt 2 s)) have the same slope at s = w sqrt(2 / pi); the box
    // takes 1/12 px^2 of s^2, the 3-tap blur 2 w1
    p[IW] = (0.5 * ((0.8 * edge_w).powi(2) - 1.0 / 12.0)).clamp(0.02, 2.0);
    p[IK] = 1.0;
    // levels per channel: medians of the pixels away from the spot and the edges, by parity;
    // amplitudes by linear least squares on the spot's shape (a clipped core: at least what
    // its clipped pixels need)
    let gpx = |q: &Px| {
        let (dx, dy) = (q.x - p6[0], q.y - p6[1]);
        (-0.5 * (p6[3] * dx * dx + 2.0 * p6[4] * dx * dy + p6[5] * dy * dy)).exp()
    };
    // +1 on even squares, -1 on odd ones (away from the edges)
    let parity = |q: &Px| q.sgn[0] * q.t[0].signum() * q.sgn[1] * q.t[1].signum();
    let mut lw = [1.0; NC];
    for k in 0..nch {
        let (mut ev, mut od) = (Vec::new(), Vec::new());
        for q in &pts {
            if gpx(q) < 0.02 && q.t[0].abs().min(q.t[1].abs()) > 1.5 && !q.clipped[k] {
                if parity(q) > 0.0 {
                    ev.push(q.v[k] as f32);
                } else {
                    od.push(q.v[k] as f32);
                }
            }
        }
        let me = super::search::median(&mut ev).map(f64::from);
        let mo = super::search::median(&mut od).map(f64::from);
        let (le, lo) = match (me, mo) {
            (Some(a), Some(b)) => (a, b),
            (Some(a), None) => (a, a),
            (None, Some(b)) => (b, b),
            (None, None) => (128.0, 128.0),
        };
        p[IL + 3 * k] = le;
        p[IL + 3 * k + 1] = lo;
        lw[k] = le.max(lo).max(1.0);
        let (mut num, mut den, mut need) = (0.0, 0.0, 0.0f64);
        for q in &pts {
            let g = gpx(q);
            let l0 = 0.5 * (le + lo) + 0.5 * (le - lo) * parity(q);
            if q.clipped[k] {
                if g > 0.3 {
                    need = need.max((CLIP - l0) / g);
                }
            } else {
                num += g * (q.v[k] - l0);
                den += g * g;
            }
        }
        p[IL + 3 * k + 2] = if den > 0.0 { num / den } else { 0.0 }.max(need);
    }
    // the initial amplitudes are the light at the centre: a m with m = L / Lw there
    for k in 0..nch {
        let (le, lo) = (p[IL + 3 * k], p[IL + 3 * k + 1]);
        let lc0 = 0.5 * (le + lo) + 0.5 * (le - lo) * parity(q0);
        p[IL + 3 * k + 2] *= lw[k] / lc0.max(1.0);
    }
    Some((pts, p, lw))
}

/// Full spot model, maximum likelihood under constant Gaussian sensor noise with the clipped
/// pixels censored (a pixel at 255 only says "at least 254.5": its term is `-2 sigma^2 ln
/// P(v >= 254.5)`, so a spot on a white square near saturation is located from where it
/// clips and from the channels it clips later), every colour channel at once, over the whole
/// window including the edge bands. Channel `k` of a pixel is
/// `v_k = V(p) L_k(p) + a_k [g(p) m_k(p) + kappa s^2 grad L_k . grad g / Lw_k]`, where
/// - `g = exp(-db^T Qb db / 2)`, `db = b(p) - b0` in board coordinates (squares): the spot is a
///   Gaussian on the board plane (fitted in pixels, the perspective and lens skew of its tails
///   biased the centre by up to 0.1 px); the pixel centre is `b0` mapped back through the local
///   Jacobian of the cell homographies. Its centre and shape are shared by the channels, its
///   amplitude `a_k` (levels) is per channel (the colour ratios are free parameters);
/// - `L_k = (le_k + lo_k) / 2 + (le_k - lo_k) / 2 S_u S_v`, the checker albedo predicted from the
///   fitted board (the cell homographies of the refined corners), each edge rendered as the
///   pixel's area coverage blurred by a 3-tap kernel (`edge_profile`, `w1` free), at the
///   homography's line position plus a free offset and bend (`4 f (1 - f)` between the two
///   corners) per line, with priors of 0.05 px and 0.2 px; black and white levels per channel;
/// - `m_k = kappa L_k / Lw_k + 1 - kappa`: the spot's light *added* to the albedo's (`kappa` =
///   0) or scaled by it (`kappa` = 1, a laser on black ink), with the
///   first-order term of the blur acting on albedo x spot when `kappa` > 0;
/// - `V = 1 + gx (x - xc) + gy (y - yc)`: shading (vignetting) of the albedo.
///
/// Levenberg-Marquardt from the edge-free fit's spot; parameters the window does not see are
/// held. Then the same model with no spot (amplitudes 0, the albedo refitted): the likelihood
/// ratio of the two is the decision statistic [`FullFit::t`].
#[allow(clippy::too_many_arguments)]
pub(super) fn fit_full(
    chans: &[Plane],
    grid: &Coords,
    c: [f64; 2],
    r: f64,
    p6: &SVector<f64, 6>,
    sigma: f64,
    edge_w: f64,
) -> Option<FullFit> {
    let nch = chans.len().min(NC);
    let (pts, mut p, lw) = start(chans, grid, c, r, p6, edge_w)?;
    let saturated = pts.iter().filter(|q| q.clipped.iter().any(|&c| c)).count();
    let model = Model {
        pts: &pts,
        nch,
        xc: c[0],
        yc: c[1],
        lw,
        sigma: sigma.clamp(0.5, 20.0),
        test: None,
    };
    // the albedo mix: "scales" (kappa 1, started on) and "adds" (kappa 0, from the first
    // solution), each fitted with kappa held, the one of the lower cost kept (left free, kappa
    // trades with the amplitudes wherever the spot lies on one square and the fit stalled: RMS
    // 0.46 px on `spot_variation`, 0.25 px on `spot_rms_over_noise_draws`)
    let mut kfix = [false; NF];
    kfix[IK] = true;
    let mut ev = model.solve(&mut p, &kfix);
    // where the spot's light (to 3 sigma) falls on one square, away from the lines, the albedo
    // is constant under it and "adds" is "scales" with another amplitude: not refitted
    if p.iter().all(|v| v.is_finite()) && !model.on_one_square(&p) {
        let mut pa = p;
        pa[IK] = 0.0;
        for k in 0..nch {
            pa[IL + 3 * k + 2] *= ev.lc[k].max(1.0) / lw[k];
        }
        let eva = model.solve(&mut pa, &kfix);
        if pa.iter().all(|v| v.is_finite()) && eva.cost < ev.cost {
            p = pa;
            ev = eva;
        }
    }
    if !p.iter().all(|v| v.is_finite()) {
        return None;
    }
    let qb = Matrix2::new(p[IQ], p[IQ + 1], p[IQ + 1], p[IQ + 2]);
    let (cpx, qpx, jni) = to_pixels(&pts, [p[0], p[1]], qb)?;
    let sigma_sq = board_sigma(&qpx, &jni, 2.0 * p[IW] + 1.0 / 12.0);
    // covariance of the fit at the solution: sigma^2 (J^T W J)^-1 with the noise sigma estimated
    // from the window's own unclipped residuals, the censored pixels weighted by their
    // information `lambda (lambda - z)` (a clipped core carries little), the parameters the
    // window does not see held
    let (a, held) = hold_unseen(&ev.jtj, &kfix);
    let nfree = held.iter().filter(|h| !**h).count();
    if ev.used <= nfree + 5 {
        return None;
    }
    let s2 = (ev.rss / (ev.used - nfree) as f64).max(0.25);
    let ai = a.try_inverse()?;
    let cov_b = Matrix2::new(ai[(0, 0)], ai[(0, 1)], ai[(1, 0)], ai[(1, 1)]) * s2;
    let cov_px = jni * cov_b * jni.transpose();
    // "no spot": the amplitudes 0, the spot's centre, shape and mix held, the albedo refitted
    let mut p0 = p;
    let mut fixed = [false; NF];
    for (i, f) in fixed.iter_mut().enumerate() {
        *f = i < IW || i == IK || ((IL..IK).contains(&i) && (i - IL) % 3 == 2);
    }
    for k in 0..NC {
        p0[IL + 3 * k + 2] = 0.0;
    }
    let ev0 = model.solve(&mut p0, &fixed);
    // likelihood ratio, per channel in units of its noise plus the albedo's model error
    let mut lr = 0.0;
    for k in 0..nch {
        let contrast = (p[IL + 3 * k] - p[IL + 3 * k + 1]).abs();
        lr += (ev0.per_ch[k] - ev.per_ch[k]) / (s2 * misfit_inflation(s2, contrast));
    }
    let prior =
        (ev0.cost - ev0.per_ch.iter().sum::<f64>()) - (ev.cost - ev.per_ch.iter().sum::<f64>());
    lr += prior / s2;
    // the same ratio with the model error where the albedo model errs (edges, corners) and
    // the noise alone in the squares' flat interiors
    let mut mv = [0.0; NC];
    for (k, m) in mv.iter_mut().enumerate().take(nch) {
        *m = misfit_var((p[IL + 3 * k] - p[IL + 3 * k + 1]).abs());
    }
    let tm = Model {
        test: Some((s2, mv)),
        ..model
    };
    let mut near_far = NearFar::default();
    let e1 = tm.eval_with(&p, false, |q, o| near_far.add(q, o, tm.sigma));
    let e0 = tm.eval(&p0, false);
    let lr_local = (e0.test_ch.iter().sum::<f64>() - e1.test_ch.iter().sum::<f64>() + prior) / s2;
    // the strongest channel's amplitude at the centre, relative to its albedo there
    let mut rel = f64::MIN;
    let mut sum_amp = 0.0;
    let mut colour = [f64::NAN; NC];
    let mut colour_sd = [f64::NAN; NC];
    for k in 0..nch {
        let lck = ev.lc[k];
        let m = p[IK] * lck / lw[k] + 1.0 - p[IK];
        let amp = p[IL + 3 * k + 2] * m;
        sum_amp += amp;
        rel = rel.max(amp / lck.max(1.0));
        colour[k] = amp;
        let ia = IL + 3 * k + 2;
        colour_sd[k] = if held[ia] {
            f64::NAN
        } else {
            m.abs() * (s2 * ai[(ia, ia)]).max(0.0).sqrt()
        };
    }
    let (t, t_local) = if sum_amp > 0.0 {
        (lr.max(0.0).sqrt(), lr_local.max(0.0).sqrt())
    } else {
        (0.0, 0.0)
    };
    Some(FullFit {
        p: spot6(&cpx, rel, &qpx),
        saturated,
        cov: sym2(&cov_px),
        t,
        t_local,
        noise: s2.sqrt(),
        colour,
        colour_sd,
        rss_ch: ev.rss_ch,
        sigma_sq,
        clip_excess: e1.clip_excess,
        near_misfit: near_far.misfit(),
    })
}

/// Result of [`fit_full`]: the spot in pixels (x0, y0, a, q11, q12, q22; `a` the strongest
/// channel's amplitude over its albedo), the clipped pixels, the centre's covariance (px^2),
/// the signed root of the likelihood-ratio statistic against "no spot" and the noise sigma
/// estimated from the residuals.
pub(super) struct FullFit {
    pub(super) p: SVector<f64, 6>,
    pub(super) saturated: usize,
    pub(super) cov: [[f64; 2]; 2],
    pub(super) t: f64,
    /// [`FullFit::t`] with the albedo model's error only where it errs (`local_misfit`).
    pub(super) t_local: f64,
    pub(super) noise: f64,
    /// The spot's light at its centre per channel (levels, NaN for a channel not fitted) and its
    /// standard deviation from the fit.
    pub(super) colour: [f64; NC],
    pub(super) colour_sd: [f64; NC],
    /// Sum of squared residuals of the unclipped pixels per channel (levels^2).
    pub(super) rss_ch: [f64; NC],
    /// Geometric-mean sigma of the spot on the board without the blur (squares; NaN unknown).
    pub(super) sigma_sq: f64,
    /// Clipped observations the fitted albedo (the levels from the pixels the spot leaves
    /// alone; the no-spot refit raises them to the clipped core) cannot reach: more than
    /// `CLIP_Z` sd of the noise and the local model error below the clip level.
    pub(super) clip_excess: usize,
    /// Mean squared residual of the unclipped observations near the spot (its Gaussian above
    /// 0.1) over that far from it and from the lines (NaN: too few of either): about 1 where
    /// the spot is the model's Gaussian, several times that for a flat-topped saturated disc
    /// or other light the model does not fit.
    pub(super) near_misfit: f64,
}

#[cfg(test)]
#[path = "model_tests.rs"]
mod tests;
