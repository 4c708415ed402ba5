//! Our own fast board finder ([`SaddleGrid`]): a ChESS-like saddle response on a 16-sample ring,
//! non-maximum suppression, and grid assembly by growing from a seed corner along its two grid
//! directions.
//!
//! Why: `calib-targets-chessboard` takes ~4.1 ms on a 512x384 image (its fast path needs nightly),
//! more than the whole detection budget of issue #3 allows (3x faster than OpenCV's 12-16 ms).
//! This finder takes a fraction of that on the same images; `detect_image` tries it first and
//! falls back to the given [`Detector`] (calib-targets) when it does not return the board's full
//! grid (small far boards, the upscale retries, real wide-angle views it misses).
//!
//! - Response (Bennett & Lasenby's ChESS, ring radius 4 px): with `I_k` the 16 ring samples,
//!   `R = sum_{k<4} |I_k + I_{k+8} - I_{k+4} - I_{k+12}| - sum_{k<8} |I_k - I_{k+8}|`
//!   `- 16 |mean(ring) - mean(centre cross)|`: high at X-junctions, low on edges (opposite samples
//!   differ) and on blobs / T-junctions (mean term).
//! - Polarity: the ring's second harmonic `z = sum I_k e^{2 i th_k}` points along the dark
//!   squares' diagonal; the four edge neighbours of a checker corner have it turned by 90
//!   degrees (`Re(z z'^*) < 0`), the diagonal ones not. So the four nearest corners of opposite
//!   polarity are the grid neighbours, whatever the perspective.
//! - Growth: a corner's neighbour along a grid direction is predicted by linear extrapolation
//!   from the one behind it (perspective and distortion change the step slowly), or from the
//!   parallel step of an adjacent row, and accepted when a candidate of opposite polarity lies
//!   within 30 % of the step.

use super::grid::{Detector, GridCorner};
use std::collections::{HashMap, VecDeque};

/// Ring radius (px) of the saddle response.
const RING_R: i64 = 4;

/// The 16 ring offsets (radius 4, angles k * 22.5 degrees, rounded to pixels).
const RING: [(i64, i64); 16] = [
    (4, 0),
    (4, 2),
    (3, 3),
    (2, 4),
    (0, 4),
    (-2, 4),
    (-3, 3),
    (-4, 2),
    (-4, 0),
    (-4, -2),
    (-3, -3),
    (-2, -4),
    (0, -4),
    (2, -4),
    (3, -3),
    (4, -2),
];

/// A saddle-response candidate.
#[derive(Clone, Copy, Debug)]
struct Cand {
    x: f64,
    y: f64,
    resp: i16,
    /// Second harmonic of the ring (polarity / orientation).
    z: [f64; 2],
}

/// Our saddle-point grid finder (module docs).
#[derive(Clone, Copy, Debug)]
pub struct SaddleGrid {
    /// Candidates need a response of at least this fraction of the strongest one.
    pub rel_threshold: f32,
}

impl Default for SaddleGrid {
    fn default() -> Self {
        Self { rel_threshold: 0.1 }
    }
}

impl Detector for SaddleGrid {
    fn name(&self) -> &'static str {
        "lrfcal saddle grid"
    }
    fn grid(&self, gray: &[u8], w: usize, h: usize) -> Vec<GridCorner> {
        let cands = candidates(gray, w, h, self.rel_threshold);
        assemble(&cands)
    }
}

/// Saddle response of every pixel at least `RING_R + 1` from the border (others 0), times 5, in
/// 16-bit integers (the range is -30600..10200). With `a_k = I_k + I_{k+8}` the sum term is
/// `sum_{k<4} |a_k - a_{k+4}|`, the ring sum `sum a_k`. On x86-64 CPUs with AVX2, sixteen pixels
/// per step in AVX2 registers ([`response_avx2`]); else [`response_impl`]. Integer arithmetic
/// without overflow either way: the same response to the bit (unit tests compare both).
fn response(gray: &[u8], w: usize, h: usize) -> Vec<i16> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above), all `response_avx2` requires.
        return unsafe { response_avx2(gray, w, h) };
    }
    response_impl(gray, w, h)
}

/// [`response`] with AVX2 intrinsics: per row, steps of 16 pixels (the last step overlaps the
/// one before it; rows shorter than 16 go to [`response_impl`]), each loading the 16 ring
/// samples and the 5-pixel centre cross as 16-bit lanes and computing the formula in
/// registers. The portable version's passes over whole rows stored every term to memory and
/// loaded it again (lcct-3d: the response was ~0.17 ms of the finder's 0.27 ms per image).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn response_avx2(gray: &[u8], w: usize, h: usize) -> Vec<i16> {
    use std::arch::x86_64::*;
    const LANES: usize = 16;
    let r = RING_R as usize;
    let n = w.saturating_sub(2 * r + 2);
    if h < 2 * r + 3 || n < LANES || gray.len() < w * h {
        return response_impl(gray, w, h);
    }
    let mut out = vec![0i16; w * h];
    let offs: [isize; 16] = RING.map(|(dx, dy)| (dy * w as i64 + dx) as isize);
    let (src, dst) = (gray.as_ptr(), out.as_mut_ptr());
    // 16 pixels from index `p + o` widened to i16
    macro_rules! ld {
        ($p:expr, $o:expr) => {
            _mm256_cvtepu8_epi16(_mm_loadu_si128(
                src.offset($p as isize + $o) as *const __m128i
            ))
        };
    }
    let wi = w as isize;
    for y in r + 1..h - r - 1 {
        let base = y * w + r + 1;
        for x0 in (0..n).step_by(LANES) {
            // SAFETY (all loads and the store): `p = y w + r + 1 + x`, `x <= n - 16`, reads
            // `p + dy w + dx .. + 16` with |dx|, |dy| <= r and r + 1 <= y < h - r - 1, so
            // between index (y - r) w + 1 >= 0 and (y + r) w + w - 2 < h w <= gray.len();
            // the store writes `p .. p + 16` of `out` (w h long).
            let p = base + x0.min(n - LANES);
            let cross = _mm256_add_epi16(
                _mm256_add_epi16(ld!(p, -wi), ld!(p, -1)),
                _mm256_add_epi16(_mm256_add_epi16(ld!(p, 0), ld!(p, 1)), ld!(p, wi)),
            );
            let mut ring_sum = _mm256_setzero_si256();
            let mut diff = _mm256_setzero_si256();
            let mut a = [_mm256_setzero_si256(); 8];
            for k in 0..8 {
                let (u, v) = (ld!(p, offs[k]), ld!(p, offs[k + 8]));
                a[k] = _mm256_add_epi16(u, v);
                ring_sum = _mm256_add_epi16(ring_sum, a[k]);
                diff = _mm256_add_epi16(diff, _mm256_abs_epi16(_mm256_sub_epi16(u, v)));
            }
            let mut sum = _mm256_setzero_si256();
            for k in 0..4 {
                sum = _mm256_add_epi16(sum, _mm256_abs_epi16(_mm256_sub_epi16(a[k], a[k + 4])));
            }
            // 5 (sum - diff) - |5 ring_sum - 16 cross|
            let t = _mm256_sub_epi16(sum, diff);
            let t5 = _mm256_add_epi16(_mm256_slli_epi16::<2>(t), t);
            let s5 = _mm256_add_epi16(_mm256_slli_epi16::<2>(ring_sum), ring_sum);
            let m = _mm256_abs_epi16(_mm256_sub_epi16(s5, _mm256_slli_epi16::<4>(cross)));
            _mm256_storeu_si256(dst.add(p) as *mut __m256i, _mm256_sub_epi16(t5, m));
        }
    }
    out
}

/// The portable body of [`response`], in passes over whole rows, each a short loop over a few
/// equal-length slices that the compiler vectorises (8 pixels per SSE2 instruction).
fn response_impl(gray: &[u8], w: usize, h: usize) -> Vec<i16> {
    let mut out = vec![0i16; w * h];
    let r = RING_R as usize;
    if w < 2 * r + 3 || h < 2 * r + 3 {
        return out;
    }
    let n = w - 2 * r - 2;
    let mut rows = vec![vec![0i16; n]; 16];
    let mut pair = vec![vec![0i16; n]; 8];
    let mut local = vec![0i16; n];
    for y in r + 1..h - r - 1 {
        let base = y * w + r + 1;
        for (k, row) in rows.iter_mut().enumerate() {
            let (dx, dy) = RING[k];
            let o = (base as i64 + dy * w as i64 + dx) as usize;
            row.iter_mut()
                .zip(&gray[o..o + n])
                .for_each(|(a, &b)| *a = b as i16);
        }
        local.iter_mut().for_each(|v| *v = 0);
        for o in [base - w, base - 1, base, base + 1, base + w] {
            local
                .iter_mut()
                .zip(&gray[o..o + n])
                .for_each(|(a, &b)| *a += b as i16);
        }
        let o = &mut out[base..base + n];
        // -16 x |mean(ring) - mean(cross)| (x 5), then the pair sums
        o.iter_mut().zip(&local).for_each(|(a, &l)| *a = -16 * l);
        for (k, pk) in pair.iter_mut().enumerate() {
            let (p, q) = (&rows[k], &rows[k + 8]);
            for (((s, a), &p), &q) in pk.iter_mut().zip(o.iter_mut()).zip(p).zip(q) {
                *s = p + q;
                *a += 5 * (p + q);
            }
        }
        o.iter_mut().for_each(|a| *a = -a.abs());
        for k in 0..8 {
            let (p, q) = (&rows[k], &rows[k + 8]);
            for ((a, &p), &q) in o.iter_mut().zip(p).zip(q) {
                *a -= 5 * (p - q).abs();
            }
        }
        for k in 0..4 {
            let (p, q) = (&pair[k], &pair[k + 4]);
            for ((a, &p), &q) in o.iter_mut().zip(p).zip(q) {
                *a += 5 * (p - q).abs();
            }
        }
    }
    out
}

/// Local maxima (5x5) of the response above the threshold, with a parabolic sub-pixel offset.
fn candidates(gray: &[u8], w: usize, h: usize, rel: f32) -> Vec<Cand> {
    let resp = response(gray, w, h);
    let rmax = resp.iter().copied().max().unwrap_or(0);
    // absolute floor: 5 x (a 20-level X-junction's sum term, ~8 x 20)
    let thr = ((rmax as f32 * rel) as i16).max(5 * 80);
    let mut out = Vec::new();
    let m = RING_R as usize + 3;
    if w < 2 * m + 1 || h < 2 * m + 1 {
        return out;
    }
    let ring_xy: [(f64, f64); 16] = std::array::from_fn(|k| {
        let a = k as f64 * std::f64::consts::TAU / 16.0;
        ((2.0 * a).cos(), (2.0 * a).sin())
    });
    for y in m..h - m {
        let row = &resp[y * w..(y + 1) * w];
        for x in m..w - m {
            let v = row[x];
            if v < thr {
                continue;
            }
            // strict maximum over earlier pixels, >= over later ones (plateaus give one)
            let mut is_max = true;
            'nb: for dy in -2i64..=2 {
                for dx in -2i64..=2 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let q = resp[((y as i64 + dy) as usize) * w + (x as i64 + dx) as usize];
                    let before = dy < 0 || (dy == 0 && dx < 0);
                    if q > v || (before && q == v) {
                        is_max = false;
                        break 'nb;
                    }
                }
            }
            if !is_max {
                continue;
            }
            // centroid of the response above half the peak over 5x5 (the peak of a sharp
            // corner is a plateau; a parabola through 3 samples picks an end of it)
            let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
            for dy in -2i64..=2 {
                for dx in -2i64..=2 {
                    let q = resp[((y as i64 + dy) as usize) * w + (x as i64 + dx) as usize];
                    let wt = (q as i32 - v as i32 / 2).max(0) as f64;
                    sw += wt;
                    sx += wt * dx as f64;
                    sy += wt * dy as f64;
                }
            }
            let (ox, oy) = (-sx / sw, -sy / sw);
            let mut z = [0.0, 0.0];
            for (k, &(dx, dy)) in RING.iter().enumerate() {
                let g = gray[((y as i64 + dy) as usize) * w + (x as i64 + dx) as usize] as f64;
                z[0] += g * ring_xy[k].0;
                z[1] += g * ring_xy[k].1;
            }
            out.push(Cand {
                x: x as f64 - ox,
                y: y as f64 - oy,
                resp: v,
                z,
            });
        }
    }
    out
}

/// Opposite polarity (edge neighbours in a checkerboard).
#[inline]
fn opposite(a: &Cand, b: &Cand) -> bool {
    a.z[0] * b.z[0] + a.z[1] * b.z[1] < 0.0
}

/// Spatial hash of the candidates for nearest-candidate queries.
struct Buckets {
    cell: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<usize>>,
}

impl Buckets {
    fn new(c: &[Cand], cell: f64) -> Self {
        let (mx, my) = c
            .iter()
            .fold((0.0f64, 0.0f64), |a, p| (a.0.max(p.x), a.1.max(p.y)));
        let nx = (mx / cell) as usize + 1;
        let ny = (my / cell) as usize + 1;
        let mut cells = vec![Vec::new(); nx * ny];
        for (i, p) in c.iter().enumerate() {
            cells[(p.y / cell) as usize * nx + (p.x / cell) as usize].push(i);
        }
        Self {
            cell,
            nx,
            ny,
            cells,
        }
    }

    /// Nearest candidate to `(x, y)` within `tol` satisfying `ok`.
    fn nearest(
        &self,
        c: &[Cand],
        x: f64,
        y: f64,
        tol: f64,
        ok: impl Fn(usize) -> bool,
    ) -> Option<usize> {
        let cx0 = ((x - tol) / self.cell).floor().max(0.0) as usize;
        let cy0 = ((y - tol) / self.cell).floor().max(0.0) as usize;
        let cx1 = (((x + tol) / self.cell).floor().max(0.0) as usize).min(self.nx - 1);
        let cy1 = (((y + tol) / self.cell).floor().max(0.0) as usize).min(self.ny - 1);
        let mut best = None;
        let mut bd = tol * tol;
        for cy in cy0..=cy1 {
            for cx in cx0..=cx1 {
                for &i in &self.cells[cy * self.nx + cx] {
                    let d = (c[i].x - x).powi(2) + (c[i].y - y).powi(2);
                    if d <= bd && ok(i) {
                        bd = d;
                        best = Some(i);
                    }
                }
            }
        }
        best
    }
}

/// The two grid step vectors at seed `i`: its four nearest opposite-polarity candidates must form
/// two nearly opposite pairs.
fn seed_steps(c: &[Cand], i: usize) -> Option<[[f64; 2]; 2]> {
    let p = &c[i];
    let mut near: Vec<(f64, usize)> = c
        .iter()
        .enumerate()
        .filter(|(j, q)| *j != i && opposite(p, q))
        .map(|(j, q)| ((q.x - p.x).powi(2) + (q.y - p.y).powi(2), j))
        .collect();
    if near.len() < 4 {
        return None;
    }
    near.select_nth_unstable_by(3, |a, b| a.0.total_cmp(&b.0));
    let v: Vec<[f64; 2]> = near[..4]
        .iter()
        .map(|&(_, j)| [c[j].x - p.x, c[j].y - p.y])
        .collect();
    // pair v[0] with the most opposite of the others
    let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
    let k = (1..4).min_by(|&a, &b| dot(v[0], v[a]).total_cmp(&dot(v[0], v[b])))?;
    let others: Vec<usize> = (1..4).filter(|&j| j != k).collect();
    let (a1, a2, b1, b2) = (v[0], v[k], v[others[0]], v[others[1]]);
    let sym = |a: [f64; 2], b: [f64; 2]| {
        let s = (a[0] + b[0]).hypot(a[1] + b[1]);
        let l = a[0].hypot(a[1]).min(b[0].hypot(b[1]));
        s < 0.35 * l
    };
    if !sym(a1, a2) || !sym(b1, b2) {
        return None;
    }
    // the two directions must not be parallel
    let cross = a1[0] * b1[1] - a1[1] * b1[0];
    if cross.abs() < 0.3 * a1[0].hypot(a1[1]) * b1[0].hypot(b1[1]) {
        return None;
    }
    Some([a1, b1])
}

/// Grow a grid from seed `i` (labels relative to the seed).
fn grow(c: &[Cand], b: &Buckets, i: usize, steps: [[f64; 2]; 2]) -> HashMap<(i32, i32), usize> {
    let mut at: HashMap<(i32, i32), usize> = HashMap::new();
    let mut used = vec![false; c.len()];
    at.insert((0, 0), i);
    used[i] = true;
    let mut queue = VecDeque::from([(0i32, 0i32)]);
    let dirs = [(1i32, 0i32), (-1, 0), (0, 1), (0, -1)];
    while let Some((u, v)) = queue.pop_front() {
        let pi = at[&(u, v)];
        let p = [c[pi].x, c[pi].y];
        for (du, dv) in dirs {
            let key = (u + du, v + dv);
            if at.contains_key(&key) {
                continue;
            }
            let pos = |k: (i32, i32)| at.get(&k).map(|&j| [c[j].x, c[j].y]);
            // step estimate: from behind, else a parallel step in an adjacent line, else seed
            let step = if let Some(q) = pos((u - du, v - dv)) {
                [p[0] - q[0], p[1] - q[1]]
            } else if let Some(s) = [(dv, du), (-dv, -du)].iter().find_map(|&(ou, ov)| {
                let a = pos((u + ou, v + ov))?;
                let bb = pos((u + ou + du, v + ov + dv))?;
                Some([bb[0] - a[0], bb[1] - a[1]])
            }) {
                s
            } else {
                let s = if du != 0 { steps[0] } else { steps[1] };
                let sg = (du + dv) as f64;
                [sg * s[0], sg * s[1]]
            };
            let q = [p[0] + step[0], p[1] + step[1]];
            let tol = 0.3 * step[0].hypot(step[1]);
            let found = b.nearest(c, q[0], q[1], tol, |j| !used[j] && opposite(&c[pi], &c[j]));
            if let Some(j) = found {
                used[j] = true;
                at.insert(key, j);
                queue.push_back(key);
            }
        }
    }
    at
}

/// The largest grid grown from the strongest seeds.
fn assemble(c: &[Cand]) -> Vec<GridCorner> {
    if c.len() < 9 {
        return vec![];
    }
    let b = Buckets::new(c, 16.0);
    let mut order: Vec<usize> = (0..c.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(c[i].resp));
    let mut best: HashMap<(i32, i32), usize> = HashMap::new();
    let mut in_best = vec![false; c.len()];
    let mut tries = 0;
    for &i in &order {
        if in_best[i] {
            continue;
        }
        let Some(steps) = seed_steps(c, i) else {
            continue;
        };
        let g = grow(c, &b, i, steps);
        if g.len() > best.len() {
            in_best.iter_mut().for_each(|x| *x = false);
            g.values().for_each(|&j| in_best[j] = true);
            best = g;
        }
        tries += 1;
        // a grid holding most candidates is the board; otherwise try a few more seeds
        if tries >= 6 || 2 * best.len() > c.len() {
            break;
        }
    }
    best.into_iter()
        .map(|((u, v), j)| GridCorner {
            u,
            v,
            x: c[j].x,
            y: c[j].y,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dispatched response (AVX2 intrinsics where the CPU has it) is the portable one to the
    /// bit, on a board and on noise (large sums and differences: the i16 range), also on rows
    /// whose length is no multiple of 16 (the overlapping last step) and on an image whose
    /// inner rows are shorter than 16 pixels (the portable fallback).
    #[test]
    fn dispatched_response_matches_portable() {
        let (w, h) = (97, 61);
        let (img, _) = board(w, h, 9.0, 0.3, (6, 4));
        let noise: Vec<u8> = (0..w * h)
            .map(|k| ((k * 7919 + k / 13) % 256) as u8)
            .collect();
        for g in [&img, &noise] {
            let (a, b) = (response(g, w, h), response_impl(g, w, h));
            assert_eq!(a, b);
            assert!(a.iter().any(|&v| v != 0));
        }
        for (w, h) in [(26, 12), (25, 11), (33, 40)] {
            let noise: Vec<u8> = (0..w * h)
                .map(|k| ((k * 7919 + k / 7) % 256) as u8)
                .collect();
            assert_eq!(
                response(&noise, w, h),
                response_impl(&noise, w, h),
                "{w}x{h}"
            );
        }
    }

    /// The lane-wise response is the module docs' formula (x 5) pixel by pixel, also on rows
    /// whose length is no multiple of the 16 lanes, and on images narrower than 16 lanes.
    #[test]
    fn response_is_the_chess_formula() {
        for (w, h) in [(97, 61), (20, 15)] {
            let g: Vec<u8> = (0..w * h)
                .map(|k| ((k * 7919 + k / 13) % 256) as u8)
                .collect();
            let resp = response_impl(&g, w, h);
            let r = RING_R as usize;
            for y in 0..h {
                for x in 0..w {
                    let want = if x > r && y > r && x + r + 1 < w && y + r + 1 < h {
                        let i = |dx: i64, dy: i64| {
                            g[(y as i64 + dy) as usize * w + (x as i64 + dx) as usize] as i32
                        };
                        let ring: Vec<i32> = RING.iter().map(|&(dx, dy)| i(dx, dy)).collect();
                        let a: Vec<i32> = (0..8).map(|k| ring[k] + ring[k + 8]).collect();
                        let sum: i32 = (0..4).map(|k| (a[k] - a[k + 4]).abs()).sum();
                        let diff: i32 = (0..8).map(|k| (ring[k] - ring[k + 8]).abs()).sum();
                        let cross = i(0, 0) + i(1, 0) + i(-1, 0) + i(0, 1) + i(0, -1);
                        let ring_sum: i32 = ring.iter().sum();
                        5 * sum - 5 * diff - (5 * ring_sum - 16 * cross).abs()
                    } else {
                        0
                    };
                    assert_eq!(resp[y * w + x] as i32, want, "({x}, {y}) of {w}x{h}");
                }
            }
        }
    }

    /// A synthetic rotated checkerboard (box-filtered by 4x4 supersampling).
    fn board(w: usize, h: usize, sq: f64, ang: f64, n: (i32, i32)) -> (Vec<u8>, Vec<[f64; 2]>) {
        let (c, s) = (ang.cos(), ang.sin());
        let o = [w as f64 / 2.0, h as f64 / 2.0];
        let mut img = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0f64;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let px = x as f64 + (sx as f64 + 0.5) / 4.0 - 0.5 - o[0];
                        let py = y as f64 + (sy as f64 + 0.5) / 4.0 - 0.5 - o[1];
                        let (bu, bv) = ((c * px + s * py) / sq, (-s * px + c * py) / sq);
                        let inside =
                            bu.abs() < (n.0 + 1) as f64 / 2.0 && bv.abs() < (n.1 + 1) as f64 / 2.0;
                        let fu = bu + (n.0 + 1) as f64 / 2.0;
                        let fv = bv + (n.1 + 1) as f64 / 2.0;
                        let dark = inside && (fu.floor() as i64 + fv.floor() as i64) % 2 == 0;
                        acc += if dark { 30.0 } else { 200.0 };
                    }
                }
                img[y * w + x] = (acc / 16.0).round() as u8;
            }
        }
        let mut truth = Vec::new();
        for j in 0..n.1 {
            for i in 0..n.0 {
                let bu = (i as f64 - (n.0 - 1) as f64 / 2.0) * sq;
                let bv = (j as f64 - (n.1 - 1) as f64 / 2.0) * sq;
                truth.push([o[0] + c * bu - s * bv, o[1] + s * bu + c * bv]);
            }
        }
        (img, truth)
    }

    #[test]
    fn finds_rotated_grid() {
        for (sq, ang) in [(12.0, 0.3), (20.0, -0.7), (9.0, 1.2)] {
            let (img, truth) = board(320, 240, sq, ang, (10, 7));
            let g = SaddleGrid::default().grid(&img, 320, 240);
            assert_eq!(g.len(), 70, "square {sq} angle {ang}");
            let (umin, vmin) = g
                .iter()
                .fold((i32::MAX, i32::MAX), |a, p| (a.0.min(p.u), a.1.min(p.v)));
            let (umax, vmax) = g
                .iter()
                .fold((i32::MIN, i32::MIN), |a, p| (a.0.max(p.u), a.1.max(p.v)));
            let dims = ((umax - umin + 1) as usize, (vmax - vmin + 1) as usize);
            assert!(dims == (10, 7) || dims == (7, 10), "{dims:?}");
            let mut emax = 0f64;
            for p in &g {
                let e = truth
                    .iter()
                    .map(|t| (t[0] - p.x).hypot(t[1] - p.y))
                    .fold(f64::MAX, f64::min);
                emax = emax.max(e);
            }
            eprintln!("square {sq} angle {ang}: max start error {emax:.3} px");
            assert!(
                emax < 1.0,
                "square {sq} angle {ang}: {emax} px from the truth"
            );
        }
    }

    #[test]
    fn no_grid_in_texture() {
        // blocks of random gray (a harsh textured background: X-, T- and L-junctions of random
        // contrast and polarity everywhere): saddles exist, a board-sized grid does not
        let (w, h) = (320usize, 240usize);
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 56) as u8
        };
        let cells: Vec<u8> = (0..40 * 30).map(|_| rnd()).collect();
        let img: Vec<u8> = (0..w * h)
            .map(|i| cells[(i / w / 9).min(29) * 40 + (i % w / 9).min(39)])
            .collect();
        let n = candidates(&img, w, h, 0.1).len();
        let g = SaddleGrid::default().grid(&img, w, h);
        eprintln!("texture: {n} candidates, largest grid {}", g.len());
        assert!(n > 50, "the texture should have saddles ({n})");
        assert!(g.len() < 35, "{} corners in a grid of texture", g.len());
    }
}
