//! Sub-pixel corner refinement: least-squares fit of a local X-junction model to the pixels of a
//! disc whose radius adapts to the local square size.
//!
//! Model, for pixel `p` and `d = p - c`:
//! `I(p) = m + m_x d_x + m_y d_y + A tanh(s1 / w) tanh(s2 / w)`,
//! `s_i = n_i . d + k_i (t_i . d)^2` with `t_i = (cos th_i, sin th_i)`, `n_i = (-sin th_i, cos th_i)`.
//! Two edges through the corner `c` at any angles (perspective), each with a curvature `k_i`
//! (lens distortion bends lines), a common blur width `w`, and a linear shading (vignetting).
//! An ideal blurred X-junction is point-symmetric about its centre, so the fit is unbiased
//! whatever the blur or the edge profile; the curvature terms remove the bias a bent edge would
//! otherwise cause (`k R^2 / 3`). Levenberg-Marquardt on the 11 parameters (12 with a spot term),
//! on a disc centred on the start, and once more on a re-centred disc when the fit moved by
//! more than 1 px.

use super::imgops::{tanh_poly, Plane};
use nalgebra::{SMatrix, SVector};

const NP: usize = 12;

/// A known spot shape in the window: `g(p) = exp(-d^T Q d / 2)`, `d = p - center`; the model is
/// multiplied by `1 + b g(p)` with `b` free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotShape {
    pub center: [f64; 2],
    pub q: [f64; 3],
}

/// A refined corner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refined {
    pub pos: [f64; 2],
    /// RMS of the fit residual (gray levels).
    pub rms: f64,
    /// |A|: half the dark/bright difference (gray levels).
    pub contrast: f64,
    /// Edge width `w` (px).
    pub width: f64,
}

/// Refine a corner near `init` with edge directions `dirs` (any length, sign irrelevant) and disc
/// radius `radius` px. Pixels within `exclude.1` of `exclude.0` are left out (e.g. the laser
/// spot). `None` when the fit fails or moves too far.
pub fn refine(
    img: &Plane,
    init: [f64; 2],
    dirs: [[f64; 2]; 2],
    radius: f64,
    spot: Option<SpotShape>,
) -> Option<Refined> {
    let th = [dirs[0][1].atan2(dirs[0][0]), dirs[1][1].atan2(dirs[1][0])];
    let mut p = SVector::<f64, NP>::zeros();
    p[0] = init[0];
    p[1] = init[1];
    p[2] = th[0];
    p[3] = th[1];
    p[6] = 0.8;
    let mut center = init;
    let mut last = None;
    for pass in 0..2 {
        let pts = window(img, center, radius, spot);
        if pts.len() < 12 {
            return None;
        }
        if pass == 0 {
            init_linear(&pts, &mut p)?;
        }
        let r = lm(&pts, &mut p, if pass == 0 { 12 } else { 8 })?;
        let moved = (p[0] - init[0]).hypot(p[1] - init[1]);
        if !p.iter().all(|v| v.is_finite())
            || moved > (0.5 * radius).max(1.5)
            || p[6].abs() > radius
            || p[6].abs() < 0.05
        {
            return None;
        }
        let shift = (p[0] - center[0]).hypot(p[1] - center[1]);
        center = [p[0], p[1]];
        last = Some(Refined {
            pos: center,
            rms: r,
            contrast: p[10].abs(),
            width: p[6].abs(),
        });
        // the window was centred on the start; re-centre it only when the fit moved far
        // (measured: no accuracy change below 1 px, half the time)
        if shift < 1.0 {
            break;
        }
    }
    last
}

/// Pixels (x, y, value) within `r` of `c`.
fn window(img: &Plane, c: [f64; 2], r: f64, spot: Option<SpotShape>) -> Vec<[f64; 4]> {
    let x0 = (c[0] - r).ceil().max(0.0) as i64;
    let x1 = (c[0] + r).floor().min(img.w as f64 - 1.0) as i64;
    let y0 = (c[1] - r).ceil().max(0.0) as i64;
    let y1 = (c[1] + r).floor().min(img.h as f64 - 1.0) as i64;
    let mut v = Vec::with_capacity(((2.0 * r + 1.0) * (2.0 * r + 1.0)) as usize);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x as f64 - c[0], y as f64 - c[1]);
            if dx * dx + dy * dy > r * r {
                continue;
            }
            let g = match spot {
                Some(s) => {
                    let (ex, ey) = (x as f64 - s.center[0], y as f64 - s.center[1]);
                    (-0.5 * (s.q[0] * ex * ex + 2.0 * s.q[1] * ex * ey + s.q[2] * ey * ey)).exp()
                }
                None => 0.0,
            };
            v.push([x as f64, y as f64, img.at(x as usize, y as usize) as f64, g]);
        }
    }
    v
}

#[inline]
fn trig(p: &SVector<f64, NP>) -> [(f64, f64); 2] {
    [p[2].sin_cos(), p[3].sin_cos()]
}

/// Model value and gradient wrt the parameters.
#[inline(always)]
fn model(
    p: &SVector<f64, NP>,
    pre: &[(f64, f64); 2],
    x: f64,
    y: f64,
    gs: f64,
    grad: &mut [f64; NP],
) -> f64 {
    let (dx, dy) = (x - p[0], y - p[1]);
    // 1 / w once: the divisions per pixel were a measurable part of the fit
    let iw = 1.0 / p[6];
    let mut s = [0.0; 2];
    let mut f = [0.0; 2];
    let mut tt = [0.0; 2];
    let mut nn = [0.0; 2];
    let mut t = [[0.0; 2]; 2];
    let mut n = [[0.0; 2]; 2];
    for i in 0..2 {
        let (sn, cs) = pre[i];
        t[i] = [cs, sn];
        n[i] = [-sn, cs];
        tt[i] = cs * dx + sn * dy;
        nn[i] = -sn * dx + cs * dy;
        s[i] = nn[i] + p[4 + i] * tt[i] * tt[i];
        f[i] = tanh_poly(s[i] * iw);
    }
    let a = p[10];
    let val = p[7] + p[8] * dx + p[9] * dy + a * f[0] * f[1];
    // dI/ds_i
    let dfs = [(1.0 - f[0] * f[0]) * iw, (1.0 - f[1] * f[1]) * iw];
    let dis = [a * f[1] * dfs[0], a * f[0] * dfs[1]];
    let mut gcx = -p[8];
    let mut gcy = -p[9];
    for i in 0..2 {
        // ds/dc = -n - 2 k (t.d) t
        let k2 = 2.0 * p[4 + i] * tt[i];
        gcx += dis[i] * (-n[i][0] - k2 * t[i][0]);
        gcy += dis[i] * (-n[i][1] - k2 * t[i][1]);
        // ds/dth = -t.d + 2 k (t.d)(n.d)
        grad[2 + i] = dis[i] * (-tt[i] + k2 * nn[i]);
        grad[4 + i] = dis[i] * tt[i] * tt[i];
    }
    grad[0] = gcx;
    grad[1] = gcy;
    grad[6] = -(dis[0] * s[0] + dis[1] * s[1]) * iw;
    grad[7] = 1.0;
    grad[8] = dx;
    grad[9] = dy;
    grad[10] = f[0] * f[1];
    if gs > 1e-6 {
        let k = 1.0 + p[11] * gs;
        for g in grad.iter_mut().take(11) {
            *g *= k;
        }
        grad[11] = val * gs;
        val * k
    } else {
        grad[11] = 0.0;
        val
    }
}

/// Linear least squares for (m, mx, my, A) with the geometry fixed.
fn init_linear(pts: &[[f64; 4]], p: &mut SVector<f64, NP>) -> Option<()> {
    let mut ata = SMatrix::<f64, 4, 4>::zeros();
    let mut atb = SVector::<f64, 4>::zeros();
    let mut g = [0.0; NP];
    p[10] = 0.0;
    for q in pts {
        model(p, &trig(p), q[0], q[1], 0.0, &mut g);
        let row = SVector::<f64, 4>::new(1.0, g[8], g[9], g[10]);
        ata += row * row.transpose();
        atb += row * q[2];
    }
    let sol = ata.cholesky()?.solve(&atb);
    p[7] = sol[0];
    p[8] = sol[1];
    p[9] = sol[2];
    p[10] = sol[3];
    Some(())
}

/// Normal equations `J^T J` (upper triangle), `J^T r` and the cost `r^T r` at `p`, over the
/// first `N` parameters (11 without a spot term: its column is zero).
#[inline]
fn normal_eq<const N: usize>(
    pts: &[[f64; 4]],
    p: &SVector<f64, NP>,
) -> (SMatrix<f64, N, N>, SVector<f64, N>, f64) {
    let mut jtj = [[0.0; N]; N];
    let mut jtr = [0.0; N];
    let mut c = 0.0;
    let mut g = [0.0; NP];
    let pre = trig(p);
    for q in pts {
        let r = model(p, &pre, q[0], q[1], q[3], &mut g) - q[2];
        c += r * r;
        for i in 0..N {
            let gi = g[i];
            jtr[i] += gi * r;
            for j in i..N {
                jtj[i][j] += gi * g[j];
            }
        }
    }
    let m = SMatrix::<f64, N, N>::from_fn(|i, j| if i <= j { jtj[i][j] } else { jtj[j][i] });
    (m, SVector::<f64, N>::from(jtr), c)
}

/// Levenberg-Marquardt; returns the residual RMS. Every trial point gets its normal equations
/// and cost in one pass over the window: with a good start nearly every step is accepted, so a
/// separate cost pass per step would cost a third more.
fn lm(pts: &[[f64; 4]], p: &mut SVector<f64, NP>, iters: usize) -> Option<f64> {
    if pts.iter().any(|q| q[3] > 1e-6) {
        lm_n::<NP>(pts.len(), p, iters, |p| normal_eq::<NP>(pts, p))
    } else {
        let mut cols = Cols::new(pts);
        lm_n::<{ NP - 1 }>(pts.len(), p, iters, |p| cols.normal_eq(p))
    }
}

fn lm_n<const N: usize>(
    npts: usize,
    p: &mut SVector<f64, NP>,
    iters: usize,
    mut neq: impl FnMut(&SVector<f64, NP>) -> (SMatrix<f64, N, N>, SVector<f64, N>, f64),
) -> Option<f64> {
    let mut lambda = 1e-3;
    let (mut jtj, mut jtr, mut c0) = neq(p);
    // a step below 1e-2 px leaves an error far below the noise (measured: the same corner RMS
    // as 1e-3 and 5e-5 on the accuracy test images, a fifth fewer passes than 1e-3)
    let tol = 1e-2;
    let mut rejected = 0;
    for _ in 0..iters {
        let mut a = jtj;
        for i in 0..N {
            a[(i, i)] += lambda * (jtj[(i, i)] + 1e-9);
        }
        let Some(ch) = a.cholesky() else {
            lambda *= 10.0;
            continue;
        };
        let step = ch.solve(&jtr);
        let mut np = *p;
        for i in 0..N {
            np[i] -= step[i];
        }
        // a step this small is taken without evaluating it (Gauss-Newton near the minimum;
        // the cost only confirms what the step size already says): one pass over the window
        // less per corner. `rms` is then that of the point before it.
        if step[0].abs() < tol && step[1].abs() < tol && step[6].abs() < 0.05 * p[6].abs() {
            *p = np;
            break;
        }
        let (j1, r1, c1) = neq(&np);
        if c1 <= c0 {
            *p = np;
            (jtj, jtr, c0) = (j1, r1, c1);
            lambda = (lambda * 0.3).max(1e-9);
            rejected = 0;
        } else {
            lambda *= 10.0;
            rejected += 1;
            if rejected >= 4 {
                break;
            }
        }
    }
    Some((c0 / npts as f64).sqrt())
}

/// Number of model parameters without the spot term.
const NQ: usize = NP - 1;

/// The window in columns (structure of arrays), and the Jacobian as columns, for the normal
/// equations without a spot term: the model is evaluated in simple per-pixel loops the compiler
/// vectorises (two pixels per instruction), and `J^T J` is 78 column dot products (the per-pixel
/// rank-1 update of a 66-entry triangle in memory was a third of the fit). Columns are padded to
/// a multiple of 4 with zeros (zero Jacobian and residual: no effect on the sums).
struct Cols {
    /// Padded column length and number of pixels.
    n: usize,
    len: usize,
    xs: Vec<f64>,
    ys: Vec<f64>,
    vs: Vec<f64>,
    /// Per edge: `t.d`, `n.d`, `s`, `tanh(s / w)` (4 x 2 columns).
    e: Vec<f64>,
    /// `NQ` Jacobian columns, then the residual.
    j: Vec<f64>,
}

impl Cols {
    fn new(pts: &[[f64; 4]]) -> Self {
        let n = pts.len();
        let m = n.div_ceil(4) * 4;
        let col = |k: usize| {
            let mut v = vec![0.0; m];
            v.iter_mut().zip(pts).for_each(|(a, q)| *a = q[k]);
            v
        };
        Self {
            n: m,
            len: n,
            xs: col(0),
            ys: col(1),
            vs: col(2),
            e: vec![0.0; 8 * m],
            j: vec![0.0; (NQ + 1) * m],
        }
    }

    fn normal_eq(&mut self, p: &SVector<f64, NP>) -> (SMatrix<f64, NQ, NQ>, SVector<f64, NQ>, f64) {
        let m = self.n;
        let real = self.len;
        let pre = trig(p);
        let iw = 1.0 / p[6];
        let (e, j) = (&mut self.e, &mut self.j);
        let (xs, ys, vs) = (&self.xs[..real], &self.ys[..real], &self.vs[..real]);
        // edges: t.d, n.d, s and tanh(s / w), one edge at a time (a short loop body)
        for i in 0..2 {
            let (sn, cs) = pre[i];
            let k = p[4 + i];
            let (et, rest) = e[8 * i * m / 2..].split_at_mut(m);
            let (en, rest) = rest.split_at_mut(m);
            let (es, ef) = rest.split_at_mut(m);
            for q in 0..real {
                let (dx, dy) = (xs[q] - p[0], ys[q] - p[1]);
                let tt = cs * dx + sn * dy;
                let nn = -sn * dx + cs * dy;
                let sv = nn + k * tt * tt;
                et[q] = tt;
                en[q] = nn;
                es[q] = sv;
                ef[q] = tanh_poly(sv * iw);
            }
        }
        // Jacobian columns and residual (zero padding beyond `real` stays zero)
        {
            let (e0, e1) = e.split_at(4 * m);
            let (t0, n0, s0, f0) = (&e0[..m], &e0[m..2 * m], &e0[2 * m..3 * m], &e0[3 * m..]);
            let (t1, n1, s1, f1) = (
                &e1[..m],
                &e1[m..2 * m],
                &e1[2 * m..3 * m],
                &e1[3 * m..4 * m],
            );
            let mut it = j.chunks_exact_mut(m);
            let [j0, j1, j2, j3, j4, j5, j6, j7, j8, j9, j10, jr]: [&mut [f64]; NQ + 1] =
                std::array::from_fn(|_| it.next().unwrap_or_default());
            let a = p[10];
            let (k0, k1) = (p[4], p[5]);
            let (sn0, cs0) = pre[0];
            let (sn1, cs1) = pre[1];
            for q in 0..real {
                let (dx, dy) = (xs[q] - p[0], ys[q] - p[1]);
                let (fa, fb) = (f0[q], f1[q]);
                let dis0 = a * fb * (1.0 - fa * fa) * iw;
                let dis1 = a * fa * (1.0 - fb * fb) * iw;
                let k20 = 2.0 * k0 * t0[q];
                let k21 = 2.0 * k1 * t1[q];
                // ds/dc = -n - 2 k (t.d) t with n = (-sin, cos), t = (cos, sin)
                j0[q] = -p[8] + dis0 * (sn0 - k20 * cs0) + dis1 * (sn1 - k21 * cs1);
                j1[q] = -p[9] + dis0 * (-cs0 - k20 * sn0) + dis1 * (-cs1 - k21 * sn1);
                // ds/dth = -t.d + 2 k (t.d)(n.d)
                j2[q] = dis0 * (-t0[q] + k20 * n0[q]);
                j3[q] = dis1 * (-t1[q] + k21 * n1[q]);
                j4[q] = dis0 * t0[q] * t0[q];
                j5[q] = dis1 * t1[q] * t1[q];
                j6[q] = -(dis0 * s0[q] + dis1 * s1[q]) * iw;
                j7[q] = 1.0;
                j8[q] = dx;
                j9[q] = dy;
                j10[q] = fa * fb;
                jr[q] = p[7] + p[8] * dx + p[9] * dy + a * fa * fb - vs[q];
            }
        }
        let col = |k: usize| &j[k * m..(k + 1) * m];
        let mut jtj = SMatrix::<f64, NQ, NQ>::zeros();
        let mut jtr = SVector::<f64, NQ>::zeros();
        for a in 0..NQ {
            for b in a..NQ {
                let d = dot(col(a), col(b));
                jtj[(a, b)] = d;
                jtj[(b, a)] = d;
            }
            jtr[a] = dot(col(a), col(NQ));
        }
        let c = dot(col(NQ), col(NQ));
        (jtj, jtr, c)
    }
}

/// Dot product with four partial sums (vectorises; lengths are multiples of 4).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0; 4];
    for (x, y) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    (s[0] + s[1]) + (s[2] + s[3])
}
