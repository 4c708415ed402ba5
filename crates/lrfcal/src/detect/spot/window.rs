//! What the two full spot models (`model`: every channel, light added to or scaled by the
//! albedo; `model_mult`: one channel, light scaled by the albedo) share: the checker edge
//! profile, the fit window's pixels with their board geometry, the board <-> pixel conversion
//! of the spot and the normal-equation helpers.

use super::coords::Coords;
use crate::detect::imgops::Plane;
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// Channels of a window pixel (R, G, B; a gray image uses one).
pub(super) const NC: usize = 3;
/// Lines per board axis whose offset is free.
pub(super) const NLINES: usize = 4;
/// A pixel at or above this value is clipped: only "at least this" is known.
pub(super) const CLIP: f64 = 254.5;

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

/// Largest `w1` of the 3-tap edge blur.
const W_TAPS: f64 = 0.25;

/// Edge profile in [-1, 1] at signed distance `d` (px) from an ideal step with unit normal `n`:
/// pixel area coverage (exact for any edge angle) blurred by the separable 3-tap kernel
/// `(w1, 1 - 2 w1, w1)` per axis (a Gaussian blur of sigma^2 = 2 w1 for sigma <~ 0.7 px, and
/// what the renderer applies); returns the value and its derivatives in `d` and `w1`. An erf
/// profile left residuals of 3-5 levels in the edge band, a bias of up to 0.1 px on the spot.
///
/// A 3-tap kernel cannot blur further than `w1` = 0.25 (sigma 0.7 px; real lenses and the
/// study's renders reach 1.5 px): with `wide`, beyond it the profile is the unit pixel box
/// convolved with a Gaussian of sigma^2 = 2 w1 (exact for an axis-aligned edge, and the box's
/// shape matters less the larger the blur).
#[inline]
pub(super) fn edge_profile(d: f64, n: [f64; 2], w1: f64, wide: bool) -> (f64, f64, f64) {
    if wide && w1 > W_TAPS {
        return box_gauss_profile(d, (2.0 * w1).sqrt());
    }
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

/// Standard normal pdf and cdf.
#[inline]
fn normal(z: f64) -> (f64, f64) {
    let pdf = (-0.5 * z * z).exp() * 0.398_942_280_401_432_7;
    let q = super::decide::ln_upper_tail(z.abs()).exp();
    (pdf, if z >= 0.0 { 1.0 - q } else { q })
}

/// `2 F - 1`, `F(d) = int_{-1/2}^{1/2} Phi((d + u) / s) du`, with its derivatives in `d` and in
/// `w1 = s^2 / 2`.
#[inline]
fn box_gauss_profile(d: f64, s: f64) -> (f64, f64, f64) {
    let (a, b) = ((d + 0.5) / s, (d - 0.5) / s);
    // beyond 6 sigma the profile is flat to 1e-9
    if b > 6.0 {
        return (1.0, 0.0, 0.0);
    }
    if a < -6.0 {
        return (-1.0, 0.0, 0.0);
    }
    let ((pa, ca), (pb, cb)) = (normal(a), normal(b));
    // G(x) = x Phi(x / s) + s phi(x / s)
    let f = (d + 0.5) * ca + s * pa - (d - 0.5) * cb - s * pb;
    (2.0 * f - 1.0, 2.0 * (ca - cb), 2.0 * (pa - pb) / s)
}

/// One pixel of a full-model window.
pub(super) struct Px {
    pub(super) x: f64,
    pub(super) y: f64,
    /// Values per channel (the first `nch` used).
    pub(super) v: [f64; NC],
    /// Clipped at the top of the range: only "at least [`CLIP`]" is known.
    pub(super) clipped: [bool; NC],
    /// Signed px distance to the nearest line along each board axis, before the line offsets.
    pub(super) t: [f64; 2],
    /// +1 right of an even line.
    pub(super) sgn: [f64; 2],
    /// Line slot of the offset parameter (`NLINES`: none).
    pub(super) slot: [usize; 2],
    /// Unit normal (px) of the nearest line along each board axis (gradient of `t`).
    pub(super) n: [[f64; 2]; 2],
    /// Board coordinates (squares) and their gradients (rows: d bx / d(x, y), d by / d(x, y)).
    pub(super) b: [f64; 2],
    pub(super) jb: [[f64; 2]; 2],
    /// `4 f (1 - f)`, `f` the fractional position along the nearest line of each axis between
    /// its two corners: the shape of the gap between the bent edge and its chord.
    pub(super) bend: [f64; 2],
    /// Weight of the pixel's terms: 2 where the window keeps every other pixel, else 1.
    pub(super) wt: f64,
}

impl Px {
    /// The parity factors `S_a` of the checker along both board axes at this pixel with their
    /// derivatives in the distance and in `w1`: the line of axis `a` at its homography position
    /// plus `off(i0) + bend_a off(i1)` (`i0`, `i1` the indices of its offset and sagitta:
    /// `first + a NLINES + slot`, `first + (2 + a) NLINES + slot`).
    #[inline]
    pub(super) fn profiles(
        &self,
        p: &[f64],
        first: usize,
        w1: f64,
        wide: bool,
    ) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let mut s = [0.0; 2];
        let mut ds_dd = [0.0; 2];
        let mut ds_dw = [0.0; 2];
        for a in 0..2 {
            let off = if self.slot[a] < NLINES {
                p[first + a * NLINES + self.slot[a]]
                    + self.bend[a] * p[first + (2 + a) * NLINES + self.slot[a]]
            } else {
                0.0
            };
            let (pr, pd, pw) = edge_profile(self.t[a] - off, self.n[a], w1, wide);
            s[a] = self.sgn[a] * pr;
            ds_dd[a] = self.sgn[a] * pd;
            ds_dw[a] = self.sgn[a] * pw;
        }
        (s, ds_dd, ds_dw)
    }

    /// Local Jacobian of the board coordinates (squares per px).
    pub(super) fn jac(&self) -> Matrix2<f64> {
        Matrix2::new(self.jb[0][0], self.jb[0][1], self.jb[1][0], self.jb[1][1])
    }
}

/// The pixels of the first `nch` channels of `chans` within `r` of `c` on the board, with
/// their board geometry from `grid` (`None`: fewer than 30). Beyond `dense` from `c` and more
/// than [`SPARSE_LINE`] px from every checker line (where a pixel only informs the square's
/// level and the shading) only every other pixel is kept, with weight 2.
pub(super) fn window(
    chans: &[Plane],
    nch: usize,
    grid: &Coords,
    c: [f64; 2],
    r: f64,
    dense: f64,
) -> Option<Vec<Px>> {
    let chan = chans.first()?;
    let nch = nch.min(NC).min(chans.len());
    let x0 = (c[0] - r).ceil().max(0.0) as i64;
    let x1 = (c[0] + r).floor().min(chan.w as f64 - 1.0) as i64;
    let y0 = (c[1] - r).ceil().max(0.0) as i64;
    let y1 = (c[1] + r).floor().min(chan.h as f64 - 1.0) as i64;
    let mut raw = Vec::new();
    let mut kmin = [i64::MAX; 2];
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
                let one_sided = |dx: i64, dy: i64| -> Option<f64> {
                    Some((grid.get(x + dx, y + dy).or(grid.get(x - dx, y - dy))?[a] - b[a]) as f64)
                };
                let gx = d(1, 0).or_else(|| one_sided(1, 0)).unwrap_or(0.0);
                let gy = d(0, 1).or_else(|| one_sided(0, 1)).unwrap_or(0.0);
                *gk = gx.hypot(gy);
                jb[a] = [gx, gy];
                if *gk > 0.0 {
                    nrm[a] = [gx / *gk, gy / *gk];
                }
            }
            if g[0] <= 0.0 || g[1] <= 0.0 {
                continue;
            }
            let mut v = [0.0; NC];
            for (k, vk) in v.iter_mut().enumerate().take(nch) {
                *vk = chans[k].at(x as usize, y as usize) as f64;
            }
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
            }
            let far = (x as f64 - c[0]).powi(2) + (y as f64 - c[1]).powi(2) > dense * dense
                && t[0].abs().min(t[1].abs()) > SPARSE_LINE;
            if far && (x + y) & 1 == 1 {
                continue;
            }
            let wt = if far { 2.0 } else { 1.0 };
            raw.push((x as f64, y as f64, v, t, sgn, k, nrm, b, jb, wt));
        }
    }
    if raw.len() < 30 {
        return None;
    }
    Some(
        raw.into_iter()
            .map(|(x, y, v, t, sgn, k, n, b, jb, wt)| {
                let b = [b[0] as f64, b[1] as f64];
                Px {
                    x,
                    y,
                    v,
                    clipped: [0, 1, 2].map(|i| i < nch && v[i] >= CLIP),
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
                    wt,
                }
            })
            .collect(),
    )
}

/// Distance (px) to the nearest checker line beyond which [`window`] may thin the pixels out.
pub(super) const SPARSE_LINE: f64 = 3.0;

/// The window pixel nearest the board point (`by_board`) or the pixel position `bp`.
pub(super) fn nearest(pts: &[Px], bp: [f64; 2], by_board: bool) -> Option<&Px> {
    let d = |u: &Px| {
        if by_board {
            (u.b[0] - bp[0]).hypot(u.b[1] - bp[1])
        } else {
            (u.x - bp[0]).hypot(u.y - bp[1])
        }
    };
    pts.iter().min_by(|u, w| d(u).total_cmp(&d(w)))
}

/// The pixel-space spot `p6` (x0, y0, a, q11, q12, q22) on the board: its centre (squares) and
/// shape (squares^-2) through the local Jacobian of the window pixel nearest it.
pub(super) fn to_board(pts: &[Px], p6: &SVector<f64, 6>) -> Option<(Vector2<f64>, Matrix2<f64>)> {
    let q0 = nearest(pts, [p6[0], p6[1]], false)?;
    let j0 = q0.jac();
    let j0i = j0.try_inverse()?;
    let b0 = Vector2::new(q0.b[0], q0.b[1]) + j0 * Vector2::new(p6[0] - q0.x, p6[1] - q0.y);
    let qpx = Matrix2::new(p6[3], p6[4], p6[4], p6[5]);
    Some((b0, j0i.transpose() * qpx * j0i))
}

/// The board-space spot (centre `b` in squares, shape `qb`) back in pixels: centre, shape
/// (px^-2) and the inverse local Jacobian (px per square) that carries covariances.
pub(super) fn to_pixels(
    pts: &[Px],
    b: [f64; 2],
    qb: Matrix2<f64>,
) -> Option<(Vector2<f64>, Matrix2<f64>, Matrix2<f64>)> {
    let qn = nearest(pts, b, true)?;
    let jn = qn.jac();
    let jni = jn.try_inverse()?;
    let cpx = Vector2::new(qn.x, qn.y) + jni * Vector2::new(b[0] - qn.b[0], b[1] - qn.b[1]);
    Some((cpx, jn.transpose() * qb * jn, jni))
}

/// Geometric-mean sigma (squares) on the board of a spot of pixel shape `qpx` (px^-2) with
/// the blur (`blur2` px^2, that of the edges) taken out: issue 15's laser spot is a Gaussian of
/// its own size on the board, blurred. `jni` maps squares to px at the spot. NaN when singular.
pub(super) fn board_sigma(qpx: &Matrix2<f64>, jni: &Matrix2<f64>, blur2: f64) -> f64 {
    let (Some(c), Some(jn)) = (qpx.try_inverse(), jni.try_inverse()) else {
        return f64::NAN;
    };
    let cb = jn * (c - Matrix2::identity() * blur2) * jn.transpose();
    let (h, det) = (0.5 * (cb[(0, 0)] + cb[(1, 1)]), cb.determinant());
    let d = (h * h - det).max(0.0).sqrt();
    ((h + d).max(0.0) * (h - d).max(0.0)).powf(0.25)
}

/// A 2x2 matrix as a symmetric array (the mean of the off-diagonal pair).
pub(super) fn sym2(m: &Matrix2<f64>) -> [[f64; 2]; 2] {
    let o = 0.5 * (m[(0, 1)] + m[(1, 0)]);
    [[m[(0, 0)], o], [o, m[(1, 1)]]]
}

/// The pixel-space spot vector (x0, y0, a, q11, q12, q22).
pub(super) fn spot6(c: &Vector2<f64>, a: f64, q: &Matrix2<f64>) -> SVector<f64, 6> {
    let s = sym2(q);
    SVector::<f64, 6>::from_column_slice(&[c[0], c[1], a, s[0][0], s[0][1], s[1][1]])
}

/// The normal matrix with the parameters for which `held(i, jtj_ii)` holds cleared (row and
/// column 0, diagonal 1), so they stay where they are instead of taking a huge, meaningless
/// step. Returns which were held.
pub(super) fn hold<const N: usize>(
    jtj: &SMatrix<f64, N, N>,
    held: impl Fn(usize, f64) -> bool,
) -> (SMatrix<f64, N, N>, [bool; N]) {
    let mut a = *jtj;
    let mut out = [false; N];
    for i in 0..N {
        if held(i, jtj[(i, i)]) {
            out[i] = true;
            for j in 0..N {
                a[(i, j)] = 0.0;
                a[(j, i)] = 0.0;
            }
            a[(i, i)] = 1.0;
        }
    }
    (a, out)
}

/// Adds the sparse Jacobian row (`ji[..n]`, `jv[..n]`, increasing indices) of one residual
/// `res` with Gauss-Newton weight `wt` to the upper triangle of the normal equations.
#[inline]
pub(super) fn add_row<const N: usize>(
    jtj: &mut SMatrix<f64, N, N>,
    jtr: &mut SVector<f64, N>,
    ji: &[usize],
    jv: &[f64],
    res: f64,
    wt: f64,
) {
    // on the column-major storage (entry (r, c) at r + N c), one bounds check per entry: the
    // inner loop of every full fit
    let a = jtj.as_mut_slice();
    for (i, (&ii, &vi)) in ji.iter().zip(jv).enumerate() {
        jtr[ii] += vi * res;
        let wi = wt * vi;
        for (&jj, &vj) in ji[i..].iter().zip(&jv[i..]) {
            a[ii + N * jj] += wi * vj;
        }
    }
}

/// The line priors (offsets `tau` 0.05 px, sagittas 0.2 px, in units of a 2-level sensor
/// noise) on the parameters `first..first + 4 NLINES`: their cost added to `cost`, and to the
/// normal equations (diagonal only) where the data see the parameter.
pub(super) fn line_priors<const N: usize>(
    p: &SVector<f64, N>,
    first: usize,
    cost: &mut f64,
    normal: Option<(&mut SMatrix<f64, N, N>, &mut SVector<f64, N>)>,
) {
    let mut normal = normal;
    for i in first..first + 4 * NLINES {
        let tau = if i < first + 2 * NLINES { 0.05 } else { 0.2 };
        let w = (2.0 / tau) * (2.0 / tau);
        *cost += w * p[i] * p[i];
        if let Some((jtj, jtr)) = normal.as_mut() {
            if jtj[(i, i)] >= 1.0 {
                jtj[(i, i)] += w;
                jtr[i] += w * p[i];
            }
        }
    }
}

/// Mirrors the upper triangle of `jtj` into the lower.
pub(super) fn symmetrize<const N: usize>(jtj: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in 0..i {
            jtj[(i, j)] = jtj[(j, i)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_sigma_takes_the_blur_out() {
        // a spot of 3 px sigma blurred by 1.5 px, 20 px per square, foreshortened 2:1 along y
        let (s, b) = (3.0f64, 1.5f64);
        let jni = Matrix2::new(20.0, 0.0, 0.0, 10.0);
        // on the board: sigma 3/20 squares in x, 3/10 in y before blur; in px: 3 and 3
        let c = Matrix2::new(s * s + b * b, 0.0, 0.0, s * s + b * b);
        let q = c.try_inverse().expect("invertible");
        let got = board_sigma(&q, &jni, b * b);
        let want = ((s / 20.0) * (s / 10.0)).sqrt();
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        // all blur: no spot size left
        assert!(board_sigma(&q, &jni, s * s + b * b).abs() < 1e-9);
        // blurred less than the fit says: the spot is larger than the blur-free one
        assert!(board_sigma(&q, &jni, 0.0) > want);
    }
}
