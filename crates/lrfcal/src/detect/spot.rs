//! Laser spot detection inside the detected board.
//!
//! 1. The homography of each cell's four corners maps its pixels to board coordinates; only
//!    pixels inside the inner-corner area are searched (reflections and
//!    saturated blobs elsewhere are ignored). Pixels near checker edges are left out of the
//!    search; the level of every square is its median (robust to the spot).
//! 2. The excess over the square level, smoothed 3x3, peaks at the spot; its height over the
//!    robust noise of the excess map is the detection SNR.
//! 3. Fine fit: around the peak, the board albedo is predicted per pixel from the homography of
//!    its cell's four corners (levels from the nearby white and black squares; the band along the
//!    edges, where the blurred profile is only approximately known, is left out) and the model `v = L(p) (1 + a exp(-d^T Q d / 2))` (elliptical
//!    Gaussian: the board-plane spot seen under perspective) is fitted by Levenberg-Marquardt,
//!    leaving out saturated pixels (>= 253), so a clipped core is recovered from its rim. Dividing
//!    by the albedo keeps the centre from being pulled onto white squares.

use super::imgops::Plane;
use crate::obs::Board;
use nalgebra::{Matrix3, SMatrix, SVector};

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

/// Board coordinates (in squares) and local cell size (px) on the pixel lattice
/// `(x0 + i s, y0 + j s)` covering `region = [x0, y0, x1, y1]` (inclusive); NaN outside the
/// inner-corner area. Only the cells whose bounding box meets the region are mapped.
struct Coords {
    bc: Vec<[f32; 3]>,
    x0: usize,
    y0: usize,
    s: usize,
    bw: usize,
    bh: usize,
}

impl Coords {
    fn new(corners: &[[f64; 2]], cols: usize, rows: usize, region: [usize; 4], s: usize) -> Self {
        let [x0, y0, x1, y1] = region;
        let (bw, bh) = ((x1 - x0) / s + 1, (y1 - y0) / s + 1);
        let mut bc = vec![[f32::NAN; 3]; bw * bh];
        for r in 0..rows - 1 {
            for c in 0..cols - 1 {
                let q = [
                    corners[r * cols + c],
                    corners[r * cols + c + 1],
                    corners[(r + 1) * cols + c],
                    corners[(r + 1) * cols + c + 1],
                ];
                let lo = |k: usize| q.iter().map(|p| p[k]).fold(f64::MAX, f64::min).floor();
                let hi = |k: usize| q.iter().map(|p| p[k]).fold(f64::MIN, f64::max).ceil();
                let (fx0, fy0) = (lo(0).max(x0 as f64) as usize, lo(1).max(y0 as f64) as usize);
                let (fx1, fy1) = (hi(0).max(0.0) as usize, hi(1).max(0.0) as usize);
                let (fx1, fy1) = (fx1.min(x1), fy1.min(y1));
                if fx0 > fx1 || fy0 > fy1 {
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
                // first lattice index at or after the cell's bounding box
                let (i0, j0) = ((fx0 - x0).div_ceil(s), (fy0 - y0).div_ceil(s));
                let (i1, j1) = ((fx1 - x0) / s, (fy1 - y0) / s);
                for j in j0..=j1.min(bh - 1) {
                    let y = (y0 + j * s) as f64;
                    for i in i0..=i1.min(bw - 1) {
                        let x = (x0 + i * s) as f64;
                        let iw = 1.0 / (hinv[(2, 0)] * x + hinv[(2, 1)] * y + hinv[(2, 2)]);
                        let bx = (hinv[(0, 0)] * x + hinv[(0, 1)] * y + hinv[(0, 2)]) * iw;
                        let by = (hinv[(1, 0)] * x + hinv[(1, 1)] * y + hinv[(1, 2)]) * iw;
                        if (0.0..=1.0).contains(&bx) && (0.0..=1.0).contains(&by) {
                            bc[j * bw + i] =
                                [(c as f64 + bx) as f32, (r as f64 + by) as f32, size as f32];
                        }
                    }
                }
            }
        }
        Self {
            bc,
            x0,
            y0,
            s,
            bw,
            bh,
        }
    }

    #[inline]
    fn pixel(&self, i: usize) -> (usize, usize) {
        (
            self.x0 + (i % self.bw) * self.s,
            self.y0 + (i / self.bw) * self.s,
        )
    }

    /// At pixel `(x, y)` (stride 1 only), `None` outside the region or the board.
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
}

/// Find the spot in channel `chan` given the refined corners (row-major, complete) of `board`
/// and the corners' edge width `edge_w` (px). `None` when no spot stands out.
pub fn find_spot(chan: &Plane, board: &Board, corners: &[[f64; 2]], edge_w: f64) -> Option<Spot> {
    let c = search(chan, board, corners, edge_w)?;
    fit(chan, board, corners, edge_w, &c)
}

/// Coarse search (steps 1 and 2 of the module docs), on every pixel of the board (a stride-2
/// lattice lost spots sitting on a checker corner, whose few pixels outside the edge bands are
/// then too sparse).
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
    if xb <= xa + 2 || yb <= ya + 2 {
        return None;
    }
    let co = Coords::new(corners, cols, rows, [xa, ya, xb, yb], 1);
    let (bw, bh) = (co.bw, co.bh);
    let bc = &co.bc;
    let nsq_x = cols - 1;
    let nsq = (cols - 1) * (rows - 1);
    // per-square histograms of 2 v (the channels are integers or half-integers): an O(n) median
    let mut sq_hist = vec![0u32; nsq * 512];
    let mut sq_n = vec![0u32; nsq];
    let edge_margin = 1.5 + 2.0 * edge_w;
    // board coordinates are >= 0 here, so `as` truncation is floor (f32::floor / round are libm
    // calls on baseline x86-64 and dominated this loop)
    let sq_of = |b: [f32; 3]| -> Option<usize> {
        if b[0].is_nan() {
            return None;
        }
        let fx = (b[0] as usize).min(cols - 2);
        let fy = (b[1] as usize).min(rows - 2);
        Some(fy * nsq_x + fx)
    };
    let frac_dist = |t: f32| (t - (t + 0.5) as u32 as f32).abs();
    // excess value (NaN: edge band / off the board) before the square levels are known
    let mut exc = vec![f32::NAN; bw * bh];
    let mut ids = vec![u16::MAX; bw * bh];
    for (i, b) in bc.iter().enumerate() {
        let Some(id) = sq_of(*b) else { continue };
        let dl = frac_dist(b[0]).min(frac_dist(b[1])) * b[2];
        if dl as f64 >= edge_margin {
            let (x, y) = co.pixel(i);
            let v = chan.at(x, y);
            if (x + y) % 2 == 0 {
                // every other pixel is plenty for a square's median
                sq_hist[id * 512 + ((2.0 * v + 0.5) as usize).min(511)] += 1;
                sq_n[id] += 1;
            }
            exc[i] = v;
            ids[i] = id as u16;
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
    for (e, &id) in exc.iter_mut().zip(&ids) {
        if id != u16::MAX {
            match levels[id as usize] {
                Some(l) => *e -= l,
                None => *e = f32::NAN,
            }
        }
    }
    // 3x3 mean over the valid samples (at least 5 of 9), separably: sums and counts along rows,
    // then along columns
    let mut hs = vec![(0f32, 0u8); bw * bh];
    for (hrow, erow) in hs.chunks_exact_mut(bw).zip(exc.chunks_exact(bw)) {
        for x in 1..bw - 1 {
            let mut acc = (0f32, 0u8);
            for e in &erow[x - 1..x + 2] {
                if !e.is_nan() {
                    acc.0 += e;
                    acc.1 += 1;
                }
            }
            hrow[x] = acc;
        }
    }
    let mut sm = vec![f32::NAN; bw * bh];
    for y in 1..bh - 1 {
        for x in 1..bw - 1 {
            if exc[y * bw + x].is_nan() {
                continue;
            }
            let (a, b, c) = (hs[(y - 1) * bw + x], hs[y * bw + x], hs[(y + 1) * bw + x]);
            let n = a.1 + b.1 + c.1;
            if n >= 5 {
                sm[y * bw + x] = (a.0 + b.0 + c.0) / n as f32;
            }
        }
    }
    // noise level of the excess map (median and MAD) from about 4000 of its valid samples
    let n_valid = sm.iter().filter(|v| !v.is_nan()).count();
    if n_valid < 50 {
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
    let mad = (1.4826 * median(&mut dev)?).max(0.3);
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
    let (px, py) = co.pixel(bi);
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
        peak: [px as f64, py as f64],
        snr,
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
    let mut ok = false;
    for _pass in 0..2 {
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
        let grid = Coords::new(corners, cols, rows, region, 1);
        let pts = spot_window(chan, c, rw, &grid, edge_w, le, lo, &mut saturated);
        if pts.len() < 10 {
            return None;
        }
        if !fit_gauss(&pts, &mut p) {
            break;
        }
        ok = true;
        let det = p[3] * p[5] - p[4] * p[4];
        if det <= 0.0 || p[3] <= 0.0 {
            return None;
        }
        sigma0 = det.powf(-0.25);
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
