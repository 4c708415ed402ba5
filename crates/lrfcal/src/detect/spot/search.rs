//! The coarse search (steps 1 and 2 of the module docs).

use super::coords::Coords;
use super::Candidate;
use crate::detect::imgops::Plane;
use crate::obs::Board;
use std::cell::OnceCell;

pub(super) use crate::stats::median_mut as median;

/// Coarse search (steps 1 and 2 of the module docs) on 2x2 block means of the board's pixels:
/// a quarter of the homography mappings and pixels to sort, and averaging (unlike a stride-2
/// lattice, which lost spots sitting on a checker corner) keeps the whole spot signal while it
/// halves the noise.
pub fn search(chan: &Plane, board: &Board, corners: &[[f64; 2]], edge_w: f64) -> Option<Candidate> {
    Searcher::new(board, corners, edge_w, [chan.w, chan.h]).channel(chan)
}

/// A 2x2 block mean at or above this is clipped (all four pixels at 254-255).
const CLIPPED: f32 = 254.0;

/// SNR of a candidate in the searched channel above which the other channels are not searched.
const STRONG: f64 = 15.0;

/// [`search`] in `chan` (the laser's channel) and, on a colour image (`chans` = R, G, B) when
/// that finds no strong candidate, also in the mean of the three channels: a laser spot on a
/// white square near saturation clips its own channel, where it barely stands above the square,
/// while the light it bleeds into the others still shows. The candidate of the higher SNR is
/// kept ([`Candidate::summed`] says which), `cells` counting the positions of both searches.
pub fn search_with(
    chan: &Plane,
    chans: &[Plane],
    board: &Board,
    corners: &[[f64; 2]],
    edge_w: f64,
) -> Option<Candidate> {
    Searcher::new(board, corners, edge_w, [chan.w, chan.h]).with_summed(chan, chans)
}

/// The coarse search of one image and board, shared by the channels searched in it: the board
/// coordinates of the 2x2 blocks (one homography mapping per block, a fifth of a search) are
/// computed once, and the search of the mean of R, G and B (the same for a red and a green
/// laser) at most once. [`search`] and [`search_with`] are one channel's use of it.
pub struct Searcher<'a> {
    board: &'a Board,
    edge_w: f64,
    /// `None`: no board area to search (too small, or not a complete grid).
    lattice: Option<Lattice>,
    summed: OnceCell<Option<Candidate>>,
}

/// The blocks of the search: block (i, j) = pixels (xa + 2i .. +1, ya + 2j .. +1), centre
/// (xa + 2i + 0.5, ...), `bw x bh` whole blocks over the corners' bounding box.
struct Lattice {
    xa: usize,
    ya: usize,
    bw: usize,
    bh: usize,
    co: Coords,
}

impl<'a> Searcher<'a> {
    /// The search lattice over the bounding box of `corners` (row-major, complete) in an image
    /// of size `wh`; `edge_w` is the corners' edge width (px).
    pub fn new(board: &'a Board, corners: &[[f64; 2]], edge_w: f64, wh: [usize; 2]) -> Self {
        Self {
            board,
            edge_w,
            lattice: lattice(board, corners, wh),
            summed: OnceCell::new(),
        }
    }

    /// [`search`] in `chan`.
    pub fn channel(&self, chan: &Plane) -> Option<Candidate> {
        self.scan(|x, y| chan.at(x, y))
    }

    /// [`search_with`] in `chan` (the laser's channel) and the mean of `chans` (R, G, B), the
    /// latter searched once whatever the laser's channel.
    pub fn with_summed(&self, chan: &Plane, chans: &[Plane]) -> Option<Candidate> {
        let first = self.channel(chan);
        if chans.len() < 3 || first.is_some_and(|c| c.snr >= STRONG) {
            return first;
        }
        let second = *self.summed.get_or_init(|| {
            let sum = |x: usize, y: usize| {
                (chans[0].at(x, y) + chans[1].at(x, y) + chans[2].at(x, y)) * (1.0 / 3.0)
            };
            self.scan(sum).map(|c| Candidate { summed: true, ..c })
        });
        match (first, second) {
            (Some(a), Some(b)) => {
                let cells = a.cells + b.cells;
                Some(Candidate {
                    cells,
                    ..if b.snr > a.snr { b } else { a }
                })
            }
            (a, b) => a.or(b),
        }
    }

    fn scan(&self, get: impl Fn(usize, usize) -> f32) -> Option<Candidate> {
        let lat = self.lattice.as_ref()?;
        search_by(get, lat, self.board, self.edge_w)
    }
}

/// The [`Lattice`] of the board `corners` in an image of size `wh` (`None`: nothing to search).
fn lattice(board: &Board, corners: &[[f64; 2]], wh: [usize; 2]) -> Option<Lattice> {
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
    let xb = (x1.ceil().max(0.0) as usize).min(wh[0] - 1);
    let yb = (y1.ceil().max(0.0) as usize).min(wh[1] - 1);
    if xb <= xa + 6 || yb <= ya + 6 {
        return None;
    }
    // whole blocks in the xb - xa + 1 columns and yb - ya + 1 rows
    let (bw, bh) = ((xb - xa).div_ceil(2), (yb - ya).div_ceil(2));
    let co = Coords::new(corners, cols, rows, [xa, ya], [bw, bh], 2, 0.5);
    Some(Lattice { xa, ya, bw, bh, co })
}

/// [`search`] on the values `get(x, y)` of the image over the blocks of `lat`.
fn search_by(
    get: impl Fn(usize, usize) -> f32,
    lat: &Lattice,
    board: &Board,
    edge_w: f64,
) -> Option<Candidate> {
    let (cols, rows) = (board.cols, board.rows);
    let &Lattice {
        xa,
        ya,
        bw,
        bh,
        ref co,
    } = lat;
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
            let v = 0.25 * (get(x, y) + get(x + 1, y) + get(x, y + 1) + get(x + 1, y + 1));
            let id = (b[1] as usize).min(rows - 2) * nsq_x + (b[0] as usize).min(cols - 2);
            // a clipped block says nothing about the square's level: a spot clipped over a
            // plateau covering half a white square made its median the plateau, and the spot
            // vanished from the excess
            if v < CLIPPED {
                sq_hist[id * 512 + ((2.0 * v + 0.5) as usize).min(511)] += 1;
                sq_n[id] += 1;
            }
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
    // the peak block is the first of a clipped plateau, or (a spot on a corner or an edge, whose
    // core lies in the left-out edge band) on the rim of the spot: the centroid of the blocks
    // above half the peak excess within 8 blocks of it is nearer the spot's centre (the peak
    // 6-8 px off made the fine fit fail)
    let (px, py) = {
        let half = 0.5 * (best + med);
        let (bx, by) = ((bi % bw) as i64, (bi / bw) as i64);
        let (mut sw, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
        for y in (by - 8).max(0)..=(by + 8).min(bh as i64 - 1) {
            for x in (bx - 8).max(0)..=(bx + 8).min(bw as i64 - 1) {
                let v = sm[y as usize * bw + x as usize];
                if v > half {
                    let w = (v - half) as f64;
                    sw += w;
                    sx += w * x as f64;
                    sy += w * y as f64;
                }
            }
        }
        let (cx, cy) = if sw > 0.0 {
            (sx / sw, sy / sw)
        } else {
            (bx as f64, by as f64)
        };
        (xa as f64 + 2.0 * cx + 0.5, ya as f64 + 2.0 * cy + 0.5)
    };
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
        summed: false,
        levels: [median(&mut even)? as f64, median(&mut odd)? as f64],
    })
}
