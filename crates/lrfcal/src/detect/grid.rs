//! Corner-grid detection behind the [`Detector`] trait, and the board labelling convention.
//!
//! Labelling (ours, not the detector's): corner `(c, r)` is index `r * cols + c`; the image of
//! the board's x axis (c) crossed with that of its y axis (r) is positive in image coordinates
//! (x right, y down), i.e. the board is seen from its front with its z axis pointing away from the
//! camera. That leaves the 180-degree turn (and 90-degree turns for square grids): with an even x
//! odd number of squares the square diagonally outside corner 0 is black and the opposite one
//! white, which decides; when one of those two squares is outside the image (a board cut by the
//! image edge at a corner), the other diagonal pair decides the same way (of the squares outside
//! corners `(cols - 1, 0)` and `(0, rows - 1)`, the one along the even count of squares is
//! black). Otherwise the orientation whose c axis is closest to the image x axis is chosen, and a
//! warning says so.

use super::imgops::Plane;
use crate::obs::Board;

/// One labelled corner of a detected grid: integer labels `(u, v)` and pixel position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridCorner {
    /// Column label (relative to the grid found, any origin).
    pub u: i32,
    /// Row label.
    pub v: i32,
    /// Pixel column (px, (0, 0) the centre of the top-left pixel).
    pub x: f64,
    /// Pixel row (px).
    pub y: f64,
}

/// A corner-grid detector: labelled corners on an 8-bit gray image (labels relative, any origin
/// and orientation; the caller applies the board convention).
pub trait Detector: Send + Sync {
    /// Short name of the detector, for messages and timings.
    fn name(&self) -> &'static str;
    /// The largest labelled grid found in `gray` (`w x h`, row-major), possibly empty.
    fn grid(&self, gray: &[u8], w: usize, h: usize) -> Vec<GridCorner>;
}

/// `calib-targets-chessboard` 0.16.1 on ChESS corners (its default configuration).
pub struct ChessboardDetector {
    inner: calib_targets_chessboard::ChessboardDetector,
    cfg: calib_targets_chessboard::DetectorConfig,
}

impl Default for ChessboardDetector {
    fn default() -> Self {
        let params = calib_targets_chessboard::ChessboardParams::default();
        // validate() accepts every parameter set in 0.16; the field is public.
        let inner = calib_targets_chessboard::ChessboardDetector { params };
        Self {
            inner,
            cfg: calib_targets_chessboard::default_chess_config(),
        }
    }
}

impl ChessboardDetector {
    /// With a ChESS response threshold other than the default (15; higher is faster on noisy,
    /// textured images but loses weak corners).
    pub fn with_threshold(threshold: f32) -> Self {
        let mut d = Self::default();
        d.cfg.threshold = threshold;
        d
    }
}

impl Detector for ChessboardDetector {
    fn name(&self) -> &'static str {
        "calib-targets-chessboard 0.16.1"
    }
    fn grid(&self, gray: &[u8], w: usize, h: usize) -> Vec<GridCorner> {
        let view = calib_targets_chessboard::GrayImageView {
            width: w,
            height: h,
            data: gray,
        };
        let corners = calib_targets_chessboard::detect_corners(&view, &self.cfg);
        match self.inner.detect(&corners) {
            Some(d) => d
                .corners
                .iter()
                .map(|c| GridCorner {
                    u: c.grid.u,
                    v: c.grid.v,
                    x: c.position.x as f64,
                    y: c.position.y as f64,
                })
                .collect(),
            None => vec![],
        }
    }
}

/// Result of matching a detected grid to the board.
#[derive(Clone, Debug, PartialEq)]
pub enum GridMatch {
    /// Row-major board-order pixels, and whether the 180-degree ambiguity was decided by the
    /// corner-square colour (`true`) or by the image direction (`false`).
    Full {
        /// Pixel positions in board order (row-major, `cols x rows`).
        corners: Vec<[f64; 2]>,
        /// Whether the corner-square colour decided the 180-degree ambiguity.
        by_colour: bool,
    },
    /// A grid of `(nu, nv)` corners was seen, not matching the board (or incomplete).
    Mismatch {
        /// Grid size seen: `(columns, rows)` of inner corners.
        seen: (usize, usize),
        /// Corners in the grid seen.
        count: usize,
    },
    /// No grid at all.
    None,
}

/// Match a labelled grid to `board` and apply the labelling convention (module docs).
pub fn label(grid: &[GridCorner], board: &Board, gray: &Plane) -> GridMatch {
    if grid.len() < 4 {
        return GridMatch::None;
    }
    let (umin, umax) = grid
        .iter()
        .fold((i32::MAX, i32::MIN), |a, g| (a.0.min(g.u), a.1.max(g.u)));
    let (vmin, vmax) = grid
        .iter()
        .fold((i32::MAX, i32::MIN), |a, g| (a.0.min(g.v), a.1.max(g.v)));
    let (nu, nv) = ((umax - umin + 1) as usize, (vmax - vmin + 1) as usize);
    let mut at = vec![None; nu * nv];
    for g in grid {
        at[(g.v - vmin) as usize * nu + (g.u - umin) as usize] = Some([g.x, g.y]);
    }
    let complete = at.iter().all(|p| p.is_some());
    let (cols, rows) = (board.cols, board.rows);
    let fits = (nu, nv) == (cols, rows) || (nu, nv) == (rows, cols);
    if !complete || !fits {
        return GridMatch::Mismatch {
            seen: (nu, nv),
            count: grid.len(),
        };
    }
    let get = |u: usize, v: usize| at[v * nu + u].unwrap_or([0.0, 0.0]);
    // candidate maps (c, r) -> (u, v)
    type Map = Box<dyn Fn(usize, usize) -> (usize, usize)>;
    let mut cands: Vec<Map> = Vec::new();
    let (cm, rm) = (cols - 1, rows - 1);
    if (nu, nv) == (cols, rows) {
        cands.push(Box::new(|c, r| (c, r)));
        cands.push(Box::new(move |c, r| (cm - c, rm - r)));
        cands.push(Box::new(move |c, r| (cm - c, r)));
        cands.push(Box::new(move |c, r| (c, rm - r)));
    }
    if (nu, nv) == (rows, cols) {
        cands.push(Box::new(|c, r| (r, c)));
        cands.push(Box::new(move |c, r| (rm - r, cm - c)));
        cands.push(Box::new(move |c, r| (rm - r, c)));
        cands.push(Box::new(move |c, r| (r, cm - c)));
    }
    let pos = |m: &Map, c: usize, r: usize| {
        let (u, v) = m(c, r);
        get(u, v)
    };
    // handedness: mean cross product of the c and r steps
    let handed: Vec<&Map> = cands
        .iter()
        .filter(|m| {
            let mut s = 0.0;
            for r in 0..rows - 1 {
                for c in 0..cols - 1 {
                    let p = pos(m, c, r);
                    let a = pos(m, c + 1, r);
                    let b = pos(m, c, r + 1);
                    s += (a[0] - p[0]) * (b[1] - p[1]) - (a[1] - p[1]) * (b[0] - p[0]);
                }
            }
            s > 0.0
        })
        .collect();
    if handed.is_empty() {
        return GridMatch::None;
    }
    // corner-square colour: mean gray of the square diagonally outside corner (c, r) of the
    // board (outside the image: `None`)
    let outer = |m: &Map, c: usize, r: usize| -> Option<f64> {
        let p0 = pos(m, c, r);
        let pc = pos(m, if c == 0 { 1 } else { c - 1 }, r);
        let pr = pos(m, c, if r == 0 { 1 } else { r - 1 });
        let x = p0[0] - 0.5 * (pc[0] - p0[0]) - 0.5 * (pr[0] - p0[0]);
        let y = p0[1] - 0.5 * (pc[1] - p0[1]) - 0.5 * (pr[1] - p0[1]);
        let s = ((pc[0] - p0[0]).hypot(pc[1] - p0[1])).min((pr[0] - p0[0]).hypot(pr[1] - p0[1]));
        if x < 0.0 || y < 0.0 || x > gray.w as f64 - 1.0 || y > gray.h as f64 - 1.0 {
            return None;
        }
        gray.disc_mean(x, y, (0.2 * s).max(1.0))
    };
    // With an even x odd number of squares the square outside corner 0 is black and the one
    // outside the opposite corner white; of the other two corners, the one along the even side
    // count is black. A diagonal pair whose squares are both in the image decides the 180-degree
    // turn: corner 0 / opposite first, else the other diagonal (a board cut by the image edge at
    // one corner is still labelled by its colours). `dark` / `light`: the corners of the pair.
    let (ce, cr) = (cols - 1, rows - 1);
    let other_pair = if cols.is_multiple_of(2) {
        // square (cols, 0) is black: corner (cols - 1, 0) dark, (0, rows - 1) light
        ((ce, 0), (0, cr))
    } else {
        ((0, cr), (ce, 0))
    };
    let mut chosen: Vec<&Map> = handed.clone();
    let mut by_colour = false;
    if !(cols + rows).is_multiple_of(2) && handed.len() >= 2 {
        for (dark, light) in [((0, 0), (ce, cr)), other_pair] {
            // per candidate: the level where it expects black, and where it expects white
            let lv: Vec<Option<(f64, f64)>> = handed
                .iter()
                .map(|m| Some((outer(m, dark.0, dark.1)?, outer(m, light.0, light.1)?)))
                .collect();
            if !lv.iter().all(|l| l.is_some()) {
                continue;
            }
            let lv: Vec<(f64, f64)> = lv.into_iter().flatten().collect();
            let (lo, hi) = lv
                .iter()
                .fold((f64::MAX, f64::MIN), |a, l| (a.0.min(l.0), a.1.max(l.0)));
            if hi - lo > 20.0 {
                let mid = 0.5 * (lo + hi);
                let pick: Vec<&Map> = handed
                    .iter()
                    .zip(&lv)
                    .filter(|(_, l)| l.0 < mid && l.1 > mid)
                    .map(|(m, _)| *m)
                    .collect();
                if !pick.is_empty() {
                    chosen = pick;
                    by_colour = true;
                }
            }
            break;
        }
    }
    // among the rest: c axis closest to image +x, r axis closest to image +y
    let score = |m: &Map| {
        let a = pos(m, 0, 0);
        let b = pos(m, cols - 1, 0);
        let c = pos(m, 0, rows - 1);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let (ex, ey) = (c[0] - a[0], c[1] - a[1]);
        dx / dx.hypot(dy).max(1e-9) + ey / ex.hypot(ey).max(1e-9)
    };
    let best = chosen.iter().max_by(|a, b| score(a).total_cmp(&score(b)));
    match best {
        Some(m) => {
            let corners = (0..rows)
                .flat_map(|r| (0..cols).map(move |c| (c, r)))
                .map(|(c, r)| pos(m, c, r))
                .collect();
            GridMatch::Full { corners, by_colour }
        }
        None => GridMatch::None,
    }
}
