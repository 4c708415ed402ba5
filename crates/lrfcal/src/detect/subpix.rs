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
//! more than 1 px. The start (position and edge width) is closed-form ([`saddle_start`]: the
//! gradient-orthogonality point of a small window), ~0.08 px from the fit's result on the real
//! sets against ~0.4 px for the coarse grid's corner: 2.4-2.5 normal-equation passes per fit
//! instead of 3.3.

use super::imgops::{avx2_dispatch, tanh_poly, Plane};
use nalgebra::{SMatrix, SVector};

const NP: usize = 12;

/// A known spot shape in the window: `g(p) = exp(-d^T Q d / 2)`, `d = p - center`; the model is
/// multiplied by `1 + b g(p)` with `b` free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotShape {
    /// Spot centre (px).
    pub center: [f64; 2],
    /// Inverse shape matrix `Q` as `[q_xx, q_xy, q_yy]` (px^-2).
    pub q: [f64; 3],
}

/// A refined corner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refined {
    /// Refined corner position (px).
    pub pos: [f64; 2],
    /// RMS of the fit residual (gray levels).
    pub rms: f64,
    /// |A|: half the dark/bright difference (gray levels).
    pub contrast: f64,
    /// Edge width `w` (px).
    pub width: f64,
}

avx2_dispatch! {
    /// Refine a corner near `init` with edge directions `dirs` (any length, sign irrelevant) and disc
    /// radius `radius` px. With `spot`, the model carries the spot term (amplitude free). `None` when
    /// the fit fails or moves too far.
    ///
    /// On x86-64 CPUs with AVX2 the same code runs compiled for AVX2 (8 single-precision lanes in
    /// the column loops instead of SSE2's 4; the same operations in the same order, so the same
    /// result to the bit).
    pub fn refine(
        img: &Plane,
        init: [f64; 2],
        dirs: [[f64; 2]; 2],
        radius: f64,
        spot: Option<SpotShape>,
    ) -> Option<Refined> = refine_impl;
}

/// The body of [`refine`] (inlined into each compiled variant).
#[inline(always)]
fn refine_impl(
    img: &Plane,
    init: [f64; 2],
    dirs: [[f64; 2]; 2],
    radius: f64,
    spot: Option<SpotShape>,
) -> Option<Refined> {
    let th = [dirs[0][1].atan2(dirs[0][0]), dirs[1][1].atan2(dirs[1][0])];
    let (start, w0) = saddle_start(img, init, radius).unwrap_or((init, 0.8));
    let mut p = SVector::<f64, NP>::zeros();
    p[0] = start[0];
    p[1] = start[1];
    p[2] = th[0];
    p[3] = th[1];
    p[6] = w0;
    let mut center = start;
    let mut last = None;
    for pass in 0..2 {
        let mut w = Cols::window(img, center, radius, spot);
        if w.len < 12 {
            return None;
        }
        if pass == 0 {
            w.init_linear(&mut p)?;
        }
        let iters = if pass == 0 { 12 } else { 8 };
        let r = if w.spot {
            lm_n::<NP>(&mut w, &mut p, iters)
        } else {
            lm_n::<NQ>(&mut w, &mut p, iters)
        };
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

/// Closed-form start for the fit: the point `q` to which every image gradient `g(p)` of a
/// square window is orthogonal (`sum g g^T (p - q) = 0`, Forstner; one 2x2 solve on the pixel
/// grid, central differences, window half-width `0.6 x radius` clamped to 2..5 px), taken
/// when it stays within 1.5 px of `init`. The coarse corner of the 0.5x saddle grid is ~0.4 px
/// off on average; this one a few hundredths, so the fit starts near its minimum. `None` when
/// the window leaves the image or the tensor is singular.
#[inline(always)]
fn saddle_start(img: &Plane, init: [f64; 2], radius: f64) -> Option<([f64; 2], f64)> {
    let h = (0.6 * radius).round().clamp(2.0, 5.0) as i64;
    let (cx, cy) = (init[0].round() as i64, init[1].round() as i64);
    if cx - h - 1 < 0 || cy - h - 1 < 0 || cx + h + 1 >= img.w as i64 || cy + h + 1 >= img.h as i64
    {
        return None;
    }
    let mut t = super::gradient::StructureTensor::default();
    let (mut g1, mut lo, mut hi) = (0.0f64, f32::MAX, f32::MIN);
    for dy in -h..=h {
        let y = (cy + dy) as usize;
        for dx in -h..=h {
            let x = (cx + dx) as usize;
            let gx = 0.5 * (img.at(x + 1, y) - img.at(x - 1, y)) as f64;
            let gy = 0.5 * (img.at(x, y + 1) - img.at(x, y - 1)) as f64;
            let (gxx, gxy, gyy) = (gx * gx, gx * gy, gy * gy);
            let v = img.at(x, y);
            lo = lo.min(v);
            hi = hi.max(v);
            g1 += (gxx + gyy).sqrt();
            t.add(gxx, gxy, gyy, dx as f64, dy as f64);
        }
    }
    let [sx, sy] = t.solve(1e-6)?;
    let q = [cx as f64 + sx, cy as f64 + sy];
    // edge width: per unit edge length a tanh edge of amplitude A has sum |g| = 2 A and
    // sum |g|^2 = 4 A^2 / (3 w)
    let amp = 0.5 * (hi - lo) as f64;
    let w = (0.8 * 2.0 * amp / 3.0 * g1 / t.trace()).clamp(0.3, 0.8 * radius);
    ((q[0] - init[0]).hypot(q[1] - init[1]) < 1.5).then_some((q, w))
}

#[inline(always)]
fn trig(p: &SVector<f64, NP>) -> [(f64, f64); 2] {
    [p[2].sin_cos(), p[3].sin_cos()]
}

/// Levenberg-Marquardt on the first `N` parameters; returns the residual RMS. Every trial point
/// gets its normal equations and cost in one pass over the window ([`Cols::normal_eq`]): with a good start
/// nearly every step is accepted, so a separate cost pass per step would cost a third more.
#[inline(always)]
fn lm_n<const N: usize>(w: &mut Cols, p: &mut SVector<f64, NP>, iters: usize) -> f64 {
    let npts = w.len;
    let mut lambda = 1e-3;
    let (mut jtj, mut jtr, mut c0) = w.normal_eq::<N>(p);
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
        let (j1, r1, c1) = w.normal_eq::<N>(&np);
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
    (c0 / npts as f64).sqrt()
}

/// Number of model parameters without the spot term.
const NQ: usize = NP - 1;

/// The window's pixels in columns (structure of arrays), and the Jacobian as columns: the model
/// is evaluated in simple per-pixel loops the compiler vectorises (two pixels per instruction),
/// and `J^T J` is a set of column dot products (the per-pixel rank-1 update of a 66-entry
/// triangle held in memory was a third of the fit). Columns are padded to a multiple of 8 with
/// zeros (zero Jacobian and residual: no effect on the sums).
struct Cols {
    /// Number of pixels, and the padded column length.
    len: usize,
    m: usize,
    /// Any pixel with a spot weight (the spot parameter is fitted).
    spot: bool,
    xs: Vec<f64>,
    ys: Vec<f64>,
    vs: Vec<f64>,
    /// Spot shape `g(p)` per pixel (empty without a spot).
    gs: Vec<f64>,
    /// Per edge: `t.d`, `n.d`, `s` and `tanh(s / w)` (4 x 2 columns).
    e: Vec<f64>,
    /// The geometry (`p[0..7]`) `e` was computed for: the linear start and the first normal
    /// equations share it (one tanh pass per corner saved).
    e_for: Option<[f64; 7]>,
    /// `N` Jacobian columns, then the residual, in single precision: the normal equations are
    /// column dot products, twice as many per instruction in `f32` (the rounding moves the
    /// solution by ~1e-9 px: `J^T r` to ~1e-4 against a `J^T J` of ~1e5 on the position).
    j: Vec<f32>,
    /// The residual in double precision (for the cost).
    r: Vec<f64>,
}

impl Cols {
    /// The pixels within `r` of `c`.
    #[inline(always)]
    fn window(img: &Plane, c: [f64; 2], r: f64, spot: Option<SpotShape>) -> Self {
        let x0 = (c[0] - r).ceil().max(0.0) as i64;
        let x1 = (c[0] + r).floor().min(img.w as f64 - 1.0) as i64;
        let y0 = (c[1] - r).ceil().max(0.0) as i64;
        let y1 = (c[1] + r).floor().min(img.h as f64 - 1.0) as i64;
        let cap = ((2.0 * r + 1.0) * (2.0 * r + 1.0)) as usize + 4;
        let (mut xs, mut ys, mut vs) = (
            Vec::with_capacity(cap),
            Vec::with_capacity(cap),
            Vec::with_capacity(cap),
        );
        for y in y0..=y1 {
            let dy = y as f64 - c[1];
            for x in x0..=x1 {
                let dx = x as f64 - c[0];
                if dx * dx + dy * dy > r * r {
                    continue;
                }
                xs.push(x as f64);
                ys.push(y as f64);
                vs.push(img.at(x as usize, y as usize) as f64);
            }
        }
        let len = xs.len();
        let gs: Vec<f64> = match spot {
            Some(s) => xs
                .iter()
                .zip(&ys)
                .map(|(&x, &y)| {
                    let (ex, ey) = (x - s.center[0], y - s.center[1]);
                    (-0.5 * (s.q[0] * ex * ex + 2.0 * s.q[1] * ex * ey + s.q[2] * ey * ey)).exp()
                })
                .collect(),
            None => Vec::new(),
        };
        let spot = gs.iter().any(|&g| g > 1e-6);
        let m = len.div_ceil(8) * 8;
        // padding: the pixel values are zero there, and so (below) are the Jacobian and residual
        xs.resize(m, 0.0);
        ys.resize(m, 0.0);
        vs.resize(m, 0.0);
        Self {
            len,
            m,
            spot,
            xs,
            ys,
            vs,
            gs,
            e: vec![0.0; 8 * m],
            e_for: None,
            j: vec![0.0; (NP + 1) * m],
            r: vec![0.0; m],
        }
    }

    /// Edge terms at `p`: per edge `t.d`, `n.d`, `s` and `tanh(s / w)`, one edge at a time
    /// (a short loop body).
    #[inline(always)]
    fn edges(&mut self, p: &SVector<f64, NP>) {
        let key = [p[0], p[1], p[2], p[3], p[4], p[5], p[6]];
        if self.e_for == Some(key) {
            return;
        }
        self.e_for = Some(key);
        let (m, n) = (self.m, self.len);
        let pre = trig(p);
        let iw = 1.0 / p[6];
        let (xs, ys) = (&self.xs[..n], &self.ys[..n]);
        for (i, e) in self.e.chunks_exact_mut(4 * m).enumerate() {
            let (sn, cs) = pre[i];
            let k = p[4 + i];
            let (et, rest) = e.split_at_mut(m);
            let (en, rest) = rest.split_at_mut(m);
            let (es, ef) = rest.split_at_mut(m);
            for (((((&x, &y), t), nv), sv), f) in xs
                .iter()
                .zip(ys)
                .zip(et.iter_mut())
                .zip(en.iter_mut())
                .zip(es.iter_mut())
                .zip(ef.iter_mut())
            {
                let (dx, dy) = (x - p[0], y - p[1]);
                let tt = cs * dx + sn * dy;
                let nn = -sn * dx + cs * dy;
                let s = nn + k * tt * tt;
                *t = tt;
                *nv = nn;
                *sv = s;
                *f = tanh_poly(s * iw);
            }
        }
    }

    /// Linear least squares for (m, mx, my, A) with the geometry of `p` fixed.
    #[inline(always)]
    fn init_linear(&mut self, p: &mut SVector<f64, NP>) -> Option<()> {
        self.edges(p);
        let m = self.m;
        let mut ata = SMatrix::<f64, 4, 4>::zeros();
        let mut atb = SVector::<f64, 4>::zeros();
        let (f0, f1) = (&self.e[3 * m..4 * m], &self.e[7 * m..8 * m]);
        for q in 0..self.len {
            let row =
                SVector::<f64, 4>::new(1.0, self.xs[q] - p[0], self.ys[q] - p[1], f0[q] * f1[q]);
            ata += row * row.transpose();
            atb += row * self.vs[q];
        }
        let sol = ata.cholesky()?.solve(&atb);
        p[7] = sol[0];
        p[8] = sol[1];
        p[9] = sol[2];
        p[10] = sol[3];
        Some(())
    }

    /// Normal equations `J^T J`, `J^T r` and the cost `r^T r` at `p` over the first `N`
    /// parameters (`N = NP` with the spot term, `NQ` without).
    ///
    /// Model, `d = p - c`: `I = (m + m_x d_x + m_y d_y + A f_1 f_2) (1 + b g)` with
    /// `f_i = tanh(s_i / w)`, `s_i = n_i . d + k_i (t_i . d)^2` (module docs).
    #[inline(always)]
    fn normal_eq<const N: usize>(
        &mut self,
        p: &SVector<f64, NP>,
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>, f64) {
        self.edges(p);
        let (m, n) = (self.m, self.len);
        let pre = trig(p);
        let iw = 1.0 / p[6];
        {
            let e = &self.e;
            let a = p[10];
            let (k0, k1) = (p[4], p[5]);
            let (sn0, cs0) = pre[0];
            let (sn1, cs1) = pre[1];
            // eight pixels at a time into local lane arrays, then copied into the columns: the
            // arrays do not alias, so the per-pixel arithmetic vectorises (written straight
            // into the twelve columns of one buffer it ran scalar: the compiler could not tell
            // them apart). The same operations in the same order per pixel: the same bits.
            const L: usize = 8;
            let lanes = |v: &[f64], o: usize| -> [f64; L] {
                v.get(o..o + L)
                    .and_then(|s| s.try_into().ok())
                    .unwrap_or([0.0; L])
            };
            for o in (0..m).step_by(L) {
                let (x, y, v) = (lanes(&self.xs, o), lanes(&self.ys, o), lanes(&self.vs, o));
                let [t0, n0, s0, f0, t1, n1, s1, f1]: [[f64; L]; 8] =
                    std::array::from_fn(|k| lanes(e, k * m + o));
                let mut jl = [[0.0f32; L]; NP + 1];
                let mut res = [0.0f64; L];
                for l in 0..L {
                    let (dx, dy) = (x[l] - p[0], y[l] - p[1]);
                    let (fa, fb) = (f0[l], f1[l]);
                    let dis0 = a * fb * (1.0 - fa * fa) * iw;
                    let dis1 = a * fa * (1.0 - fb * fb) * iw;
                    let k20 = 2.0 * k0 * t0[l];
                    let k21 = 2.0 * k1 * t1[l];
                    // ds/dc = -n - 2 k (t.d) t with n = (-sin, cos), t = (cos, sin)
                    jl[0][l] = (-p[8] + dis0 * (sn0 - k20 * cs0) + dis1 * (sn1 - k21 * cs1)) as f32;
                    jl[1][l] =
                        (-p[9] + dis0 * (-cs0 - k20 * sn0) + dis1 * (-cs1 - k21 * sn1)) as f32;
                    // ds/dth = -t.d + 2 k (t.d)(n.d)
                    jl[2][l] = (dis0 * (-t0[l] + k20 * n0[l])) as f32;
                    jl[3][l] = (dis1 * (-t1[l] + k21 * n1[l])) as f32;
                    jl[4][l] = (dis0 * t0[l] * t0[l]) as f32;
                    jl[5][l] = (dis1 * t1[l] * t1[l]) as f32;
                    jl[6][l] = (-(dis0 * s0[l] + dis1 * s1[l]) * iw) as f32;
                    jl[7][l] = 1.0;
                    jl[8][l] = dx as f32;
                    jl[9][l] = dy as f32;
                    jl[10][l] = (fa * fb) as f32;
                    let val = p[7] + p[8] * dx + p[9] * dy + a * fa * fb;
                    res[l] = if N == NP {
                        let g = self.gs.get(o + l).copied().unwrap_or(0.0);
                        let k = 1.0 + p[11] * g;
                        for c in jl.iter_mut().take(NQ) {
                            c[l] *= k as f32;
                        }
                        jl[NQ][l] = (val * g) as f32;
                        val * k - v[l]
                    } else {
                        val - v[l]
                    };
                    // the residual is column N: after the spot column when there is one
                    jl[N][l] = res[l] as f32;
                }
                // the padding pixels: zero Jacobian and residual (no effect on the sums)
                for l in n.saturating_sub(o).min(L)..L {
                    jl.iter_mut().for_each(|c| c[l] = 0.0);
                    res[l] = 0.0;
                }
                for (k, c) in jl.iter().enumerate().take(N + 1) {
                    self.j[k * m + o..k * m + o + L].copy_from_slice(c);
                }
                self.r[o..o + L].copy_from_slice(&res);
            }
        }
        let j = &self.j;
        let col = |k: usize| &j[k * m..(k + 1) * m];
        let mut jtj = SMatrix::<f64, N, N>::zeros();
        let mut jtr = SVector::<f64, N>::zeros();
        for a in 0..N {
            for b in a..N {
                let d = dot(col(a), col(b));
                jtj[(a, b)] = d;
                jtj[(b, a)] = d;
            }
            jtr[a] = dot(col(a), col(N));
        }
        // the cost in double precision (the acceptance of a step compares two of them)
        let c = dot64(&self.r, &self.r);
        (jtj, jtr, c)
    }
}

/// Dot product of two single-precision columns (lengths multiples of 8) with sixteen partial
/// sums, returned in double precision. Two independent chains of eight lanes (one AVX2 register
/// each) and a pairwise sum at the end: with one chain of eight, each of the 77 products of a
/// normal-equation pass waited on its own additions' latency and on a serial 8-term sum (on
/// lcct-3d these were a fifth of the fit). The order of the f32 sums differs from one chain's:
/// `J^T J` moves by f32 rounding (~1e-7 relative), the corners by far less than their noise.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f64 {
    let mut s = [0.0f32; 16];
    let (a16, b16) = (a.chunks_exact(16), b.chunks_exact(16));
    let (ra, rb) = (a16.remainder(), b16.remainder());
    for (x, y) in a16.zip(b16) {
        for k in 0..16 {
            s[k] += x[k] * y[k];
        }
    }
    for (k, (x, y)) in ra.iter().zip(rb).enumerate() {
        s[k] += x * y;
    }
    let t: [f64; 4] = std::array::from_fn(|k| {
        (s[k] as f64 + s[k + 4] as f64) + (s[k + 8] as f64 + s[k + 12] as f64)
    });
    (t[0] + t[1]) + (t[2] + t[3])
}

/// Dot product with four partial sums (vectorises; lengths are multiples of 4).
#[inline(always)]
fn dot64(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0; 4];
    for (x, y) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    (s[0] + s[1]) + (s[2] + s[3])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A blurred ideal X-junction (edges at 0.3 and 1.9 rad, width 0.9 px) at a sub-pixel
    /// position, 8-bit.
    fn junction(cx: f64, cy: f64) -> image::RgbImage {
        let (t0, t1, w) = (0.3f64, 1.9f64, 0.9);
        image::RgbImage::from_fn(48, 48, |x, y| {
            let (dx, dy) = (x as f64 - cx, y as f64 - cy);
            let s0 = -t0.sin() * dx + t0.cos() * dy;
            let s1 = -t1.sin() * dx + t1.cos() * dy;
            let g = (120.0 + 90.0 * (s0 / w).tanh() * (s1 / w).tanh()).round() as u8;
            image::Rgb([g, g, g])
        })
    }

    /// The closed-form start lands within a tenth of a pixel of the junction from a start 0.9 px
    /// off, with an edge width within 35 % of the true 0.9 px; the fit from there finds the
    /// centre to 0.02 px.
    #[test]
    fn saddle_start_and_fit_find_a_junction() {
        let (cx, cy) = (23.41, 24.77);
        let rgb = junction(cx, cy);
        let img = Plane::from_rgb(&rgb, [1.0, 0.0, 0.0]);
        let init = [cx + 0.7, cy - 0.55];
        let (q, w) = saddle_start(&img, init, 8.0).expect("start");
        assert!((q[0] - cx).hypot(q[1] - cy) < 0.1, "{q:?}");
        assert!((w / 0.9 - 1.0).abs() < 0.35, "w {w}");
        let dirs = [[0.3f64.cos(), 0.3f64.sin()], [1.9f64.cos(), 1.9f64.sin()]];
        let r = refine(&img, init, dirs, 8.0, None).expect("fit");
        assert!((r.pos[0] - cx).hypot(r.pos[1] - cy) < 0.02, "{:?}", r.pos);
        assert!((r.width - 0.9).abs() < 0.1, "width {}", r.width);
    }
}
