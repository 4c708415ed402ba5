//! Laser spot detection inside the detected board.
//!
//! 1. Coarse search on 2x2 block means (a quarter of the work of a per-pixel map, and the
//!    averaging halves the noise): the homography of each cell's four corners maps the block
//!    centres to board coordinates; only blocks inside the inner-corner area are searched
//!    (reflections and saturated blobs elsewhere are ignored), those near checker edges are left
//!    out. The level of every square is a plane (vignetting makes a large square a ramp of
//!    several levels) fitted by least squares to its blocks within 8, then 3 levels of its
//!    median (robust to the spot).
//! 2. The excess over the square level, binomial-smoothed 3x3 blocks, peaks at the spot; its
//!    height over the robust noise (MAD) of the excess map is the detection SNR.
//! 3. Fine fit, first on the pixels away from the edges with the albedo predicted from the
//!    nearby square levels (`v = L(p) (1 + a exp(-d^T Q d / 2))`, saturated pixels left out),
//!    which gives the spot's size, then with the full model of [`fit_full`] on the whole window:
//!    the spot a Gaussian on the board plane, the checker albedo with the edges rendered as area
//!    coverage blurred by a 3-tap kernel, free levels, shading, line offsets and bends, the blur
//!    acting on albedo x spot, and the clipped pixels censored. Dividing by the albedo keeps
//!    the centre from being pulled onto white squares, and the edge band (where a spot
//!    straddling an edge has its most informative pixels) is used instead of left out.
//!
//! 4. The decision (issue 15): the full fit's amplitude at the centre over its standard
//!    deviation (residual noise plus a model-error floor of `MISFIT` of the contrast), see
//!    [`Spot::score`] and [`threshold`]; the fit's centre covariance is [`Spot::cov`]
//!    (censored pixels carry no information, so a clipped spot gets a larger one).
//!
//! Accuracy on the renderer's images (`--example spot_study 30`, 8 views x 30 noise draws):
//! RMS 0.128 px at 1024x768 and 0.115 px at 1280x1024, against a Cramer-Rao bound of 0.099 and
//! 0.082 px (the bound with the albedo known; a pixel-space Gaussian with the edge band left out
//! gave 0.150 and 0.195 px).

use super::imgops::Plane;
use crate::obs::Board;
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2};

/// A detected spot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spot {
    /// Sub-pixel centre (distorted pixel).
    pub px: [f64; 2],
    /// Peak excess over the robust noise of the excess map.
    pub snr: f64,
    /// Geometric-mean sigma of the fitted Gaussian, px.
    pub sigma_px: f64,
    /// Saturated pixels left out of the fit.
    pub saturated: usize,
    /// In [0, 1].
    pub confidence: f64,
    /// Fitted shape `exp(-d^T Q d / 2)`, `Q = [[q0, q1], [q1, q2]]` (px^-2).
    pub q: [f64; 3],
    /// Fitted relative amplitude over the albedo.
    pub amplitude: f64,
    /// Covariance (px^2) of the centre from the full fit (`None`: only the edge-free fit
    /// converged).
    pub cov: Option<[[f64; 2]; 2]>,
    /// Test statistic against "no spot": the fitted amplitude over its standard deviation
    /// (noise from the window's residuals), 0 without the full fit; see [`threshold`].
    pub score: f64,
    /// Noise sigma (levels) estimated from the full fit's residuals (NaN without it).
    pub noise: f64,
    /// Positions the coarse search tried (2x2 blocks): the Bonferroni count of [`threshold`].
    pub cells: usize,
}

/// Threshold on [`Spot::score`] for a false-alarm rate `alpha` per image when the search
/// tried `cells` positions in each of `channels` channels: the one-sided normal quantile at
/// `alpha / (cells channels)` (Bonferroni; the amplitude's t statistic of the fit is ~N(0, 1)
/// under "no spot" at a given position, and the search picks the largest of `cells` of them).
/// `cells` counts every 2x2 block searched, so neighbouring (correlated) positions are counted
/// as independent: conservative.
pub fn threshold(alpha: f64, cells: usize, channels: usize) -> f64 {
    let a = (alpha / (cells.max(1) * channels.max(1)) as f64).clamp(1e-300, 0.5);
    // upper tail of N(0, 1): erfc from Numerical Recipes' erfcc (relative error < 1.2e-7
    // everywhere, also in the far tail), solved by bisection
    let tail = |z: f64| {
        let x = z / std::f64::consts::SQRT_2;
        let t = 1.0 / (1.0 + 0.5 * x);
        let e = t
            * (-x * x - 1.26551223
                + t * (1.00002368
                    + t * (0.37409196
                        + t * (0.09678418
                            + t * (-0.18628806
                                + t * (0.27886807
                                    + t * (-1.13520398
                                        + t * (1.48851587
                                            + t * (-0.82215223 + t * 0.17087277)))))))))
                .exp();
        0.5 * e
    };
    let (mut lo, mut hi) = (0.0f64, 40.0f64);
    for _ in 0..80 {
        let m = 0.5 * (lo + hi);
        if tail(m) > a {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}

fn median(v: &mut [f32]) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    let m = v.len() / 2;
    let (_, x, _) = v.select_nth_unstable_by(m, |a, b| a.total_cmp(b));
    Some(*x)
}

/// The projective map of the unit square onto the quad `q` (`q[0]` = (0, 0), `q[1]` = (1, 0),
/// `q[2]` = (0, 1), `q[3]` = (1, 1)) in closed form (Heckbert 1989); a DLT per cell cost more than
/// the whole search.
fn square_to_quad(q: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    let ([x0, y0], [x1, y1], [x2, y2], [x3, y3]) = (q[0], q[1], q[3], q[2]);
    let (sx, sy) = (x0 - x1 + x2 - x3, y0 - y1 + y2 - y3);
    let (dx1, dx2, dy1, dy2) = (x1 - x2, x3 - x2, y1 - y2, y3 - y2);
    let den = dx1 * dy2 - dx2 * dy1;
    if den.abs() < 1e-12 {
        return None;
    }
    let g = (sx * dy2 - dx2 * sy) / den;
    let h = (dx1 * sy - sx * dy1) / den;
    Some(Matrix3::new(
        x1 - x0 + g * x1,
        x3 - x0 + h * x3,
        x0,
        y1 - y0 + g * y1,
        y3 - y0 + h * y3,
        y0,
        g,
        h,
        1.0,
    ))
}

/// Board coordinates (in squares) and local cell size (px) on the lattice
/// `(x0 + off + i s, y0 + off + j s)`, `i < bw`, `j < bh`; NaN outside the inner-corner area.
/// Only the cells whose bounding box meets the lattice are mapped.
struct Coords {
    bc: Vec<[f32; 3]>,
    x0: usize,
    y0: usize,
    bw: usize,
    bh: usize,
}

impl Coords {
    #[allow(clippy::too_many_arguments)]
    fn new(
        corners: &[[f64; 2]],
        cols: usize,
        rows: usize,
        origin: [usize; 2],
        size: [usize; 2],
        s: usize,
        off: f64,
    ) -> Self {
        let [x0, y0] = origin;
        let [bw, bh] = size;
        let mut bc = vec![[f32::NAN; 3]; bw * bh];
        let sf = s as f64;
        for r in 0..rows - 1 {
            for c in 0..cols - 1 {
                let q = [
                    corners[r * cols + c],
                    corners[r * cols + c + 1],
                    corners[(r + 1) * cols + c],
                    corners[(r + 1) * cols + c + 1],
                ];
                let lo = |k: usize| q.iter().map(|p| p[k]).fold(f64::MAX, f64::min);
                let hi = |k: usize| q.iter().map(|p| p[k]).fold(f64::MIN, f64::max);
                // lattice index range of the cell's bounding box
                let i0 = ((lo(0) - x0 as f64 - off) / sf).ceil().max(0.0);
                let j0 = ((lo(1) - y0 as f64 - off) / sf).ceil().max(0.0);
                let i1 = ((hi(0) - x0 as f64 - off) / sf)
                    .floor()
                    .min(bw as f64 - 1.0);
                let j1 = ((hi(1) - y0 as f64 - off) / sf)
                    .floor()
                    .min(bh as f64 - 1.0);
                if i0 > i1 || j0 > j1 {
                    continue;
                }
                let Some(hinv) = square_to_quad(&q).and_then(|h| h.try_inverse()) else {
                    continue;
                };
                let size = 0.25
                    * ((q[1][0] - q[0][0]).hypot(q[1][1] - q[0][1])
                        + (q[3][0] - q[2][0]).hypot(q[3][1] - q[2][1])
                        + (q[2][0] - q[0][0]).hypot(q[2][1] - q[0][1])
                        + (q[3][0] - q[1][0]).hypot(q[3][1] - q[1][1]));
                for j in j0 as usize..=j1 as usize {
                    let y = (y0 + j * s) as f64 + off;
                    // the row's homogeneous terms are affine in x
                    let (ax, ay, aw) = (
                        hinv[(0, 1)] * y + hinv[(0, 2)],
                        hinv[(1, 1)] * y + hinv[(1, 2)],
                        hinv[(2, 1)] * y + hinv[(2, 2)],
                    );
                    for i in i0 as usize..=i1 as usize {
                        let x = (x0 + i * s) as f64 + off;
                        let iw = 1.0 / (hinv[(2, 0)] * x + aw);
                        let bx = (hinv[(0, 0)] * x + ax) * iw;
                        let by = (hinv[(1, 0)] * x + ay) * iw;
                        if (0.0..=1.0).contains(&bx) && (0.0..=1.0).contains(&by) {
                            bc[j * bw + i] =
                                [(c as f64 + bx) as f32, (r as f64 + by) as f32, size as f32];
                        }
                    }
                }
            }
        }
        Self { bc, x0, y0, bw, bh }
    }

    /// At pixel `(x, y)` (stride 1, offset 0 only), `None` outside the lattice or the board.
    fn get(&self, x: i64, y: i64) -> Option<[f32; 3]> {
        let (u, v) = (x - self.x0 as i64, y - self.y0 as i64);
        if u < 0 || v < 0 || u >= self.bw as i64 || v >= self.bh as i64 {
            return None;
        }
        let b = self.bc[v as usize * self.bw + u as usize];
        (!b[0].is_nan()).then_some(b)
    }
}

/// Result of the coarse search: where the spot peaks and the local white / black levels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Pixel of the peak of the smoothed excess.
    pub peak: [f64; 2],
    /// Peak excess over the robust noise of the excess map.
    pub snr: f64,
    /// Median levels of the even and the odd squares around the peak.
    pub levels: [f64; 2],
    /// Positions (2x2 blocks) searched.
    pub cells: usize,
}

/// Find the spot in channel `chan` given the refined corners (row-major, complete) of `board`
/// and the corners' edge width `edge_w` (px). `None` when no spot stands out.
pub fn find_spot(chan: &Plane, board: &Board, corners: &[[f64; 2]], edge_w: f64) -> Option<Spot> {
    let c = search(chan, board, corners, edge_w)?;
    fit(chan, board, corners, edge_w, &c)
}

/// Coarse search (steps 1 and 2 of the module docs) on 2x2 block means of the board's pixels:
/// a quarter of the homography mappings and pixels to sort, and averaging (unlike a stride-2
/// lattice, which lost spots sitting on a checker corner) keeps the whole spot signal while it
/// halves the noise.
pub fn search(chan: &Plane, board: &Board, corners: &[[f64; 2]], edge_w: f64) -> Option<Candidate> {
    let (cols, rows) = (board.cols, board.rows);
    if corners.len() != cols * rows || cols < 2 || rows < 2 || (cols - 1) * (rows - 1) >= 65535 {
        return None;
    }
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for c in corners {
        x0 = x0.min(c[0]);
        y0 = y0.min(c[1]);
        x1 = x1.max(c[0]);
        y1 = y1.max(c[1]);
    }
    let xa = x0.floor().max(0.0) as usize;
    let ya = y0.floor().max(0.0) as usize;
    let xb = (x1.ceil().max(0.0) as usize).min(chan.w - 1);
    let yb = (y1.ceil().max(0.0) as usize).min(chan.h - 1);
    if xb <= xa + 6 || yb <= ya + 6 {
        return None;
    }
    // block (i, j) = pixels (xa + 2i .. +1, ya + 2j .. +1), centre (xa + 2i + 0.5, ...)
    // whole blocks in the xb - xa + 1 columns and yb - ya + 1 rows
    let (bw, bh) = ((xb - xa).div_ceil(2), (yb - ya).div_ceil(2));
    let co = Coords::new(corners, cols, rows, [xa, ya], [bw, bh], 2, 0.5);
    let bc = &co.bc;
    let nsq_x = cols - 1;
    let nsq = (cols - 1) * (rows - 1);
    // per-square histograms of 2 v (block means are quarter levels: rounded to half levels)
    let mut sq_hist = vec![0u32; nsq * 512];
    let mut sq_n = vec![0u32; nsq];
    // a block reaches 0.71 px from its centre
    let edge_margin = (1.5 + 2.0 * edge_w) as f32;
    // board coordinates are >= 0 here, so `as` truncation is floor (f32::floor / round are libm
    // calls on baseline x86-64)
    let frac_dist = |t: f32| (t - (t + 0.5) as u32 as f32).abs();
    // excess value (NaN: edge band / off the board) before the square levels are known
    let mut exc = vec![f32::NAN; bw * bh];
    let mut ids = vec![u16::MAX; bw * bh];
    for j in 0..bh {
        let y = ya + 2 * j;
        for i in 0..bw {
            let b = bc[j * bw + i];
            if b[0].is_nan() {
                continue;
            }
            let dl = frac_dist(b[0]).min(frac_dist(b[1])) * b[2];
            if dl < edge_margin {
                continue;
            }
            let x = xa + 2 * i;
            let v = 0.25
                * (chan.at(x, y) + chan.at(x + 1, y) + chan.at(x, y + 1) + chan.at(x + 1, y + 1));
            let id = (b[1] as usize).min(rows - 2) * nsq_x + (b[0] as usize).min(cols - 2);
            sq_hist[id * 512 + ((2.0 * v + 0.5) as usize).min(511)] += 1;
            sq_n[id] += 1;
            exc[j * bw + i] = v;
            ids[j * bw + i] = id as u16;
        }
    }
    let levels: Vec<Option<f32>> = (0..nsq)
        .map(|id| {
            let n = sq_n[id];
            if n == 0 {
                return None;
            }
            let mut acc = 0;
            let h = &sq_hist[id * 512..(id + 1) * 512];
            h.iter()
                .position(|&c| {
                    acc += c;
                    2 * acc > n
                })
                .map(|k| 0.5 * k as f32)
        })
        .collect();
    // vignetting makes a large square's level a ramp (several levels across a 50 px white
    // square), which a constant level turned into false peaks: fit a plane per square by least
    // squares over its blocks, twice: within `clip` of its median, then of the first plane (the
    // spot's core and rim left out)
    let fit_planes = |refp: &[Option<[f32; 6]>], clip: f32| -> Vec<Option<[f32; 6]>> {
        let mut sums = vec![[0f64; 9]; nsq];
        for (k, (&e, &id)) in exc.iter().zip(&ids).enumerate() {
            if id == u16::MAX {
                continue;
            }
            let Some(p) = refp[id as usize] else {
                continue;
            };
            let (u, w) = ((k % bw) as f32, (k / bw) as f32);
            if (e - (p[0] + p[1] + p[2] * (u - p[4]) + p[3] * (w - p[5]))).abs() > clip {
                continue;
            }
            let l = p[0];
            let (u, w, z) = (u as f64, w as f64, (e - l) as f64);
            let a = &mut sums[id as usize];
            a[0] += 1.0;
            a[1] += u;
            a[2] += w;
            a[3] += u * u;
            a[4] += u * w;
            a[5] += w * w;
            a[6] += z;
            a[7] += u * z;
            a[8] += w * z;
        }
        // level of square `id` at block (u, w): l + c0 + c1 (u - mu) + c2 (w - mw)
        (0..nsq)
            .map(|id| {
                let l = levels[id]?;
                let a = sums[id];
                let n = a[0];
                if n < 12.0 {
                    return Some([l, 0.0, 0.0, 0.0, 0.0, 0.0]);
                }
                let (mu, mw, mz) = (a[1] / n, a[2] / n, a[6] / n);
                let (suu, suw, sww) = (a[3] - n * mu * mu, a[4] - n * mu * mw, a[5] - n * mw * mw);
                let (suz, swz) = (a[7] - n * mu * mz, a[8] - n * mw * mz);
                let det = suu * sww - suw * suw;
                if det <= 1e-6 * (suu * sww).max(1e-30) {
                    return Some([l + mz as f32, 0.0, 0.0, 0.0, 0.0, 0.0]);
                }
                let c1 = (sww * suz - suw * swz) / det;
                let c2 = (suu * swz - suw * suz) / det;
                Some([l, mz as f32, c1 as f32, c2 as f32, mu as f32, mw as f32])
            })
            .collect()
    };
    let plane_at = |p: [f32; 6], k: usize| {
        let (u, w) = ((k % bw) as f32, (k / bw) as f32);
        p[0] + p[1] + p[2] * (u - p[4]) + p[3] * (w - p[5])
    };
    let flat: Vec<Option<[f32; 6]>> = levels
        .iter()
        .map(|l| l.map(|l| [l, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .collect();
    let first = fit_planes(&flat, 8.0);
    let planes = fit_planes(&first, 3.0);
    for (k, (e, &id)) in exc.iter_mut().zip(&ids).enumerate() {
        if id != u16::MAX {
            match planes[id as usize] {
                Some(p) => *e -= plane_at(p, k),
                None => *e = f32::NAN,
            }
        }
    }
    // binomial 3x3 block smoothing (1 2 1 x 1 2 1, a Gaussian of ~1.4 px: the scale of the
    // spot; a 3x3 mean lost spots on a checker corner, whose valid blocks all sit on its rim)
    // over the valid samples (weight >= 6 of 16), separably and branch-free (invalid samples
    // as value 0, weight 0)
    let (ev, wv): (Vec<f32>, Vec<f32>) = exc
        .iter()
        .map(|&e| if e.is_nan() { (0.0, 0.0) } else { (e, 1.0) })
        .unzip();
    let mut hv = vec![0f32; bw * bh];
    let mut hw = vec![0f32; bw * bh];
    for (((hvr, hwr), evr), wvr) in hv
        .chunks_exact_mut(bw)
        .zip(hw.chunks_exact_mut(bw))
        .zip(ev.chunks_exact(bw))
        .zip(wv.chunks_exact(bw))
    {
        for x in 1..bw - 1 {
            hvr[x] = evr[x - 1] + 2.0 * evr[x] + evr[x + 1];
            hwr[x] = wvr[x - 1] + 2.0 * wvr[x] + wvr[x + 1];
        }
    }
    let mut sm = vec![f32::NAN; bw * bh];
    for y in 1..bh - 1 {
        for x in 1..bw - 1 {
            let k = y * bw + x;
            let n = hw[k - bw] + 2.0 * hw[k] + hw[k + bw];
            if wv[k] > 0.0 && n >= 6.0 {
                sm[k] = (hv[k - bw] + 2.0 * hv[k] + hv[k + bw]) / n;
            }
        }
    }
    // noise level of the excess map (median and MAD) from about 4000 of its valid samples
    let n_valid = sm.iter().filter(|v| !v.is_nan()).count();
    if n_valid < 30 {
        return None;
    }
    let mut valid: Vec<f32> = sm
        .iter()
        .copied()
        .filter(|v| !v.is_nan())
        .step_by((n_valid / 4000).max(1))
        .collect();
    let med = median(&mut valid)?;
    let mut dev: Vec<f32> = valid.iter().map(|v| (v - med).abs()).collect();
    let mad = (1.4826 * median(&mut dev)?).max(0.15);
    let (mut best, mut bi) = (f32::MIN, 0);
    for (i, &v) in sm.iter().enumerate() {
        if !v.is_nan() && v > best {
            best = v;
            bi = i;
        }
    }
    let snr = ((best - med) / mad) as f64;
    if snr < 5.0 {
        return None;
    }
    let (px, py) = (
        (xa + 2 * (bi % bw)) as f64 + 0.5,
        (ya + 2 * (bi / bw)) as f64 + 0.5,
    );
    // local white / black levels from the square medians around the peak, by parity
    let pb = bc[bi];
    let (pc, pr) = (pb[0] as i64, pb[1] as i64);
    let (mut even, mut odd) = (Vec::new(), Vec::new());
    for r in (pr - 2).max(0)..=(pr + 2).min(rows as i64 - 2) {
        for c in (pc - 2).max(0)..=(pc + 2).min(cols as i64 - 2) {
            if let Some(l) = levels[r as usize * nsq_x + c as usize] {
                if (r + c).rem_euclid(2) == 0 {
                    even.push(l)
                } else {
                    odd.push(l)
                }
            }
        }
    }
    Some(Candidate {
        peak: [px, py],
        snr,
        cells: n_valid,
        levels: [median(&mut even)? as f64, median(&mut odd)? as f64],
    })
}

/// Fine fit (step 3 of the module docs) around a [`Candidate`], with the given corners (the
/// albedo prediction uses them, so corners refined again near the spot improve it).
pub fn fit(
    chan: &Plane,
    board: &Board,
    corners: &[[f64; 2]],
    edge_w: f64,
    cand: &Candidate,
) -> Option<Spot> {
    let (cols, rows) = (board.cols, board.rows);
    if corners.len() != cols * rows || cols < 2 || rows < 2 {
        return None;
    }
    let peak = cand.peak;
    let [le, lo] = cand.levels;
    let mut sigma0 = 2.5;
    let mut p = SVector::<f64, 6>::new(
        peak[0],
        peak[1],
        1.0,
        1.0 / (sigma0 * sigma0),
        0.0,
        1.0 / (sigma0 * sigma0),
    );
    let mut saturated = 0;
    let mut full = None;
    let mut edge_free = None;
    // one pass away from the edges for the size (a second one changed nothing measurable once
    // the full model follows)
    let ok = {
        let rw = (4.0 * sigma0).clamp(6.0, 40.0);
        let c = [p[0], p[1]];
        let region = [
            (c[0] - rw).ceil().max(0.0) as usize,
            (c[1] - rw).ceil().max(0.0) as usize,
            ((c[0] + rw).floor().max(0.0) as usize).min(chan.w - 1),
            ((c[1] + rw).floor().max(0.0) as usize).min(chan.h - 1),
        ];
        if region[0] >= region[2] || region[1] >= region[3] {
            return None;
        }
        let size = [region[2] - region[0] + 1, region[3] - region[1] + 1];
        let grid = Coords::new(corners, cols, rows, [region[0], region[1]], size, 1, 0.0);
        let pts = spot_window(chan, c, rw, &grid, edge_w, le, lo, &mut saturated);
        if pts.len() < 10 {
            return None;
        }
        let ok = fit_gauss(&pts, &mut p);
        if ok {
            let det = p[3] * p[5] - p[4] * p[4];
            if det <= 0.0 || p[3] <= 0.0 {
                return None;
            }
            sigma0 = det.powf(-0.25);
            edge_free = gauss_score(&pts, &p, le - lo);
        }
        ok
    };
    if ok && p[2] > 0.0 && (0.3..60.0).contains(&sigma0) {
        // full model on the whole window, edge bands included (see `fit_full`)
        let rw = (4.0 * sigma0).clamp(6.0, 40.0);
        let c = [p[0], p[1]];
        let region = [
            (c[0] - rw - 1.0).ceil().max(0.0) as usize,
            (c[1] - rw - 1.0).ceil().max(0.0) as usize,
            ((c[0] + rw + 1.0).floor().max(0.0) as usize).min(chan.w - 1),
            ((c[1] + rw + 1.0).floor().max(0.0) as usize).min(chan.h - 1),
        ];
        if region[0] < region[2] && region[1] < region[3] {
            let size = [region[2] - region[0] + 1, region[3] - region[1] + 1];
            let grid = Coords::new(corners, cols, rows, [region[0], region[1]], size, 1, 0.0);
            if let Some(ff) = fit_full(chan, &grid, c, rw, &p, [le, lo], edge_w) {
                let pf = ff.p;
                let det = pf[3] * pf[5] - pf[4] * pf[4];
                if det > 0.0
                    && pf[3] > 0.0
                    && pf[2] > 0.0
                    && (pf[0] - p[0]).hypot(pf[1] - p[1]) < 0.5 * sigma0 + 1.0
                {
                    p = pf;
                    sigma0 = det.powf(-0.25);
                    saturated = ff.saturated;
                    full = Some((ff.cov, ff.t, ff.noise));
                }
            }
        }
    }
    if !ok
        || !p[0].is_finite()
        || (p[0] - peak[0]).hypot(p[1] - peak[1]) > 3.0 * sigma0 + 3.0
        || !(0.3..60.0).contains(&sigma0)
        || p[2] <= 0.0
    {
        return None;
    }
    let snr = cand.snr;
    let confidence = (1.0 - (-(snr / 10.0).powi(2)).exp()).clamp(0.0, 1.0);
    Some(Spot {
        px: [p[0], p[1]],
        snr,
        sigma_px: sigma0,
        saturated,
        confidence,
        q: [p[3], p[4], p[5]],
        amplitude: p[2],
        cov: full.or(edge_free).map(|f| f.0),
        score: full.or(edge_free).map_or(0.0, |f| f.1),
        noise: full.or(edge_free).map_or(f64::NAN, |f| f.2),
        cells: cand.cells,
    })
}

/// Pixels (x, y, value, predicted albedo level) of the fit window.
#[allow(clippy::too_many_arguments)]
fn spot_window(
    chan: &Plane,
    c: [f64; 2],
    r: f64,
    grid: &Coords,
    edge_w: f64,
    le: f64,
    lo: f64,
    saturated: &mut usize,
) -> Vec<[f64; 4]> {
    *saturated = 0;
    let x0 = (c[0] - r).ceil().max(0.0) as i64;
    let x1 = (c[0] + r).floor().min(chan.w as f64 - 1.0) as i64;
    let y0 = (c[1] - r).ceil().max(0.0) as i64;
    let y1 = (c[1] + r).floor().min(chan.h as f64 - 1.0) as i64;
    let w = edge_w.max(0.3);
    let mut out = Vec::new();
    for y in y0..=y1 {
        for x in x0..=x1 {
            if (x as f64 - c[0]).powi(2) + (y as f64 - c[1]).powi(2) > r * r {
                continue;
            }
            let v = chan.at(x as usize, y as usize) as f64;
            if v >= 253.0 {
                *saturated += 1;
                continue;
            }
            let Some(b) = grid.get(x, y) else { continue };
            let (bx, by, cell) = (b[0] as f64, b[1] as f64, b[2] as f64);
            // smooth parity: +1 on "even" squares (floor(bx) + floor(by) even)
            let sp = |t: f64| {
                let k = t.round();
                let right = if (k as i64).rem_euclid(2) == 0 {
                    1.0
                } else {
                    -1.0
                };
                right * super::imgops::tanh_fast((t - k) * cell / w)
            };
            // the edge profile is only approximately predicted: leave the edge band out
            // (least squares on a subset stays unbiased where the model holds)
            let dl = (bx - bx.round()).abs().min((by - by.round()).abs()) * cell;
            if dl < 1.0 + 1.5 * w {
                continue;
            }
            let par = sp(bx) * sp(by);
            let level = 0.5 * (le + lo) + 0.5 * (le - lo) * par;
            if level < 1.0 {
                continue;
            }
            out.push([x as f64, y as f64, v, level]);
        }
    }
    out
}

/// LM fit of v = L (1 + a exp(-0.5 d^T Q d)); p = (x0, y0, a, q11, q12, q22).
fn fit_gauss(pts: &[[f64; 4]], p: &mut SVector<f64, 6>) -> bool {
    let eval = |p: &SVector<f64, 6>, q: &[f64; 4], g: Option<&mut [f64; 6]>| -> f64 {
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        let e = 0.5 * (p[3] * dx * dx + 2.0 * p[4] * dx * dy + p[5] * dy * dy);
        let ex = (-e.min(50.0)).exp();
        let l = q[3];
        if let Some(g) = g {
            let ae = l * p[2] * ex;
            g[0] = ae * (p[3] * dx + p[4] * dy);
            g[1] = ae * (p[4] * dx + p[5] * dy);
            g[2] = l * ex;
            g[3] = -ae * 0.5 * dx * dx;
            g[4] = -ae * dx * dy;
            g[5] = -ae * 0.5 * dy * dy;
        }
        l * (1.0 + p[2] * ex) - q[2]
    };
    // linear init of amplitude a
    {
        let (mut num, mut den) = (0.0, 0.0);
        let mut g = [0.0; 6];
        for q in pts {
            eval(p, q, Some(&mut g));
            num += g[2] * (q[2] - q[3]);
            den += g[2] * g[2];
        }
        if den > 0.0 {
            p[2] = (num / den).max(0.05);
        }
    }
    let cost = |p: &SVector<f64, 6>| pts.iter().map(|q| eval(p, q, None).powi(2)).sum::<f64>();
    let mut c0 = cost(p);
    let mut lambda = 1e-3;
    let mut g = [0.0; 6];
    for _ in 0..30 {
        let mut jtj = SMatrix::<f64, 6, 6>::zeros();
        let mut jtr = SVector::<f64, 6>::zeros();
        for q in pts {
            let r = eval(p, q, Some(&mut g));
            let gv = SVector::<f64, 6>::from_column_slice(&g);
            jtj += gv * gv.transpose();
            jtr += gv * r;
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj;
            for i in 0..6 {
                a[(i, i)] += lambda * (jtj[(i, i)] + 1e-12);
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = ch.solve(&jtr);
            let np = *p - step;
            let c1 = cost(&np);
            if c1.is_finite() && c1 <= c0 && np[3] > 0.0 && np[5] > 0.0 {
                let small = step[0].abs() < 1e-6 && step[1].abs() < 1e-6;
                *p = np;
                c0 = c1;
                lambda = (lambda * 0.3).max(1e-10);
                improved = true;
                if small {
                    return true;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    p.iter().all(|v| v.is_finite())
}

/// Covariance of the centre, amplitude t statistic and residual noise sigma of the edge-free
/// fit [`fit_gauss`] at its solution `p` (the fallback of [`fit_full`]).
fn gauss_score(
    pts: &[[f64; 4]],
    p: &SVector<f64, 6>,
    contrast: f64,
) -> Option<([[f64; 2]; 2], f64, f64)> {
    let mut jtj = SMatrix::<f64, 6, 6>::zeros();
    let mut rss = 0.0;
    for q in pts {
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        let e = 0.5 * (p[3] * dx * dx + 2.0 * p[4] * dx * dy + p[5] * dy * dy);
        let ex = (-e.min(50.0)).exp();
        let l = q[3];
        let ae = l * p[2] * ex;
        let g = SVector::<f64, 6>::from_column_slice(&[
            ae * (p[3] * dx + p[4] * dy),
            ae * (p[4] * dx + p[5] * dy),
            l * ex,
            -ae * 0.5 * dx * dx,
            -ae * dx * dy,
            -ae * 0.5 * dy * dy,
        ]);
        jtj += g * g.transpose();
        rss += (l * (1.0 + p[2] * ex) - q[2]).powi(2);
    }
    if pts.len() <= 12 {
        return None;
    }
    let s2 = (rss / (pts.len() - 6) as f64).max(0.25);
    let ci = jtj.try_inverse()?;
    let t = p[2]
        / (s2 * ci[(2, 2)] * misfit_inflation(s2, contrast))
            .max(1e-300)
            .sqrt();
    Some((
        [
            [s2 * ci[(0, 0)], s2 * ci[(0, 1)]],
            [s2 * ci[(1, 0)], s2 * ci[(1, 1)]],
        ],
        t,
        s2.sqrt(),
    ))
}

/// Share of the checker contrast taken as the model error of the albedo prediction in the
/// test against "no spot" (sharpening halos, JPEG ringing, print texture: on the real
/// `opencv-left` photos, which have no laser, blobs at edges and corners scored 7-12 against
/// a threshold of 5.6 with the residual noise alone).
const MISFIT: f64 = 0.03;

/// Factor on the amplitude's variance for the test: `(s2 + (MISFIT contrast)^2) / s2`.
fn misfit_inflation(s2: f64, contrast: f64) -> f64 {
    (s2 + (MISFIT * contrast).powi(2)) / s2
}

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
fn fit_full(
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
    let saturated = pts.iter().filter(|q| q.clipped).count();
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
        saturated,
        cov: [
            [cov_px[(0, 0)], 0.5 * (cov_px[(0, 1)] + cov_px[(1, 0)])],
            [0.5 * (cov_px[(0, 1)] + cov_px[(1, 0)]), cov_px[(1, 1)]],
        ],
        t: amp_c
            / (var_a * misfit_inflation(s2, p[6] - p[7]))
                .max(1e-300)
                .sqrt(),
        noise: s2.sqrt(),
    })
}

/// Result of [`fit_full`]: the spot in pixels (x0, y0, a, q11, q12, q22), the clipped pixels,
/// the centre's covariance (px^2), the amplitude's t statistic `a / sd(a)` and the noise sigma
/// estimated from the residuals.
struct FullFit {
    p: SVector<f64, 6>,
    saturated: usize,
    cov: [[f64; 2]; 2],
    t: f64,
    noise: f64,
}
