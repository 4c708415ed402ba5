//! The board finder of [`super::detect_image`]: where in the image the board's grid is, labelled
//! in board order (steps 1-2 of the module docs of [`super`]).
//!
//! One pass over an image pyramid with our [`SaddleGrid`], cheapest level first, stopping at the
//! first level whose grid resolves to the board ([`resolve`]): 0.5x (made straight from the RGB
//! bytes, no full-resolution copy; ~0.4 ms on 640x480), 1x (~1.7 ms), a x2 bilinear copy (~18 ms,
//! small far boards). Only when no level gives the board does the given [`Detector`]
//! (calib-targets) run its retries (1x, stretched, gamma, 2x: ~180 ms in all on a 640x480 view
//! without a findable board). The 0.5x level is skipped below 600 px width. Measured per level and
//! per real image: `cargo run --release -p lrfcal --example detect_real -- -v` (docs/detection.md,
//! "Board finder on real photos").
//!
//! Boards cut by the image edge: a grid is used only when its labelling is unambiguous:
//! - it resolves to all `cols x rows` corners ([`label`]'s `Full`): holes are filled by grid
//!   growing, up to 10 % border corners by agreeing predictions, else the board is refused; its
//!   labels are never guessed from a partial grid (which of the board's lines a partial grid
//!   holds is not known);
//! - grid growing (`complete`) only fills holes: a grid a whole line short of the board is not
//!   completed on a guessed side (the line could belong at either end, or lie beyond the image
//!   edge), it is refused;
//! - a border corner placed by [`fill_predicted`] outside the image is left out (not refined);
//! - the 180-degree turn of an even x odd board is read from the squares outside corner 0 and
//!   the opposite corner, or, when one of them is outside the image, from the other diagonal
//!   pair ([`label`]); else by the image direction, with the dataset's warning.
//!
//! Tested in `tests/detect_cut_board.rs` and `complete`'s unit test.

use super::grid::{label, Detector, GridCorner, GridMatch};
use super::imgops::{self, Plane};
use super::{complete, DetectError, SaddleGrid};
use crate::obs::Board;

/// What the finder returns: the raw (detector-precision) corners in board order, whether the
/// 180-degree ambiguity was decided by the corner-square colour, and the attempt that found it.
pub type Found = (Vec<[f64; 2]>, bool, &'static str);

/// Called after every attempt with its name and what labelling its grid gave (for the per-attempt
/// timing of `examples/detect_real.rs`).
pub type Trace<'t> = &'t mut dyn FnMut(&'static str, &GridMatch);

/// Find the board's full grid on the corner gray `cg` (module docs of [`super`]).
pub fn find_board(
    cg: &Plane,
    board: &Board,
    retry: bool,
    det: &dyn Detector,
    mut trace: Option<Trace>,
) -> Result<Found, DetectError> {
    let (w, h) = (cg.w, cg.h);
    // the full-resolution 8-bit gray is only needed when the half-resolution attempt fails
    let g8_cell = std::cell::OnceCell::new();
    let g8 = || -> &Vec<u8> { g8_cell.get_or_init(|| cg.to_u8()) };
    let half_cell = std::cell::OnceCell::new();
    let half = || -> &Vec<u8> { half_cell.get_or_init(|| cg.to_u8_half().0) };
    let fast = SaddleGrid::default();
    let mut last_mismatch = None;
    let mut found = None;
    // Fast saddle-grid tries first (at the scales where they pay), then the full detector at 1x
    // and 2x, plain, stretched and gamma-lifted.
    const FULL: [&str; 6] = [
        "1x",
        "1x-stretched",
        "1x-gamma",
        "2x",
        "2x-stretched",
        "2x-gamma",
    ];
    let fast_tries: &[&'static str] = if w >= 1000 {
        &["0.5x-fast", "0.5x"]
    } else {
        &["0.5x-fast", "1x-fast", "2x-fast"]
    };
    let attempts: Vec<&'static str> = if retry {
        fast_tries.iter().chain(FULL.iter()).copied().collect()
    } else {
        vec!["1x"]
    };
    for &a in &attempts {
        use std::borrow::Cow;
        let (buf, f): (Cow<[u8]>, f64) = match a {
            "1x" | "1x-fast" => (Cow::Borrowed(g8().as_slice()), 1.0),
            "0.5x" | "0.5x-fast" => (Cow::Borrowed(half().as_slice()), 0.5),
            "1x-stretched" => (Cow::Owned(imgops::stretch(g8())), 1.0),
            "1x-gamma" => (Cow::Owned(imgops::gamma(&imgops::stretch(g8()), 2.2)), 1.0),
            "2x" | "2x-fast" => (Cow::Owned(imgops::upscale2(g8(), w, h)), 2.0),
            "2x-stretched" => (
                Cow::Owned(imgops::upscale2(&imgops::stretch(g8()), w, h)),
                2.0,
            ),
            _ => (
                Cow::Owned(imgops::upscale2(
                    &imgops::gamma(&imgops::stretch(g8()), 2.2),
                    w,
                    h,
                )),
                2.0,
            ),
        };
        let (bw, bh) = ((w as f64 * f) as usize, (h as f64 * f) as usize);
        let mut g = if a.ends_with("-fast") {
            fast.grid(&buf, bw, bh)
        } else {
            det.grid(&buf, bw, bh)
        };
        let m = if f > 1.0 {
            // resolved on the upscaled copy: grid growing on boards of 3-4 px squares needs it
            // (giubilato-odd 0057: its last column is only predicted there)
            let up = Plane::from_gray_raw(&buf, bw, bh);
            match resolve(&g, board, &up) {
                GridMatch::Full {
                    mut corners,
                    by_colour,
                } => {
                    for c in &mut corners {
                        c[0] = (c[0] + 0.5) / f - 0.5;
                        c[1] = (c[1] + 0.5) / f - 0.5;
                    }
                    GridMatch::Full { corners, by_colour }
                }
                other => other,
            }
        } else {
            if f != 1.0 {
                for c in &mut g {
                    c.x = (c.x + 0.5) / f - 0.5;
                    c.y = (c.y + 0.5) / f - 0.5;
                }
            }
            resolve(&g, board, cg)
        };
        if let Some(t) = trace.as_mut() {
            t(a, &m);
        }
        match m {
            GridMatch::Full { corners, by_colour } => {
                found = Some((corners, by_colour, a));
                break;
            }
            GridMatch::Mismatch { seen, count } => {
                if last_mismatch.is_none_or(|(_, c): ((usize, usize), usize)| count > c) {
                    last_mismatch = Some((seen, count));
                }
            }
            GridMatch::None => {}
        }
    }
    let Some(found) = found else {
        return Err(match last_mismatch {
            Some(((su, sv), count)) if count >= 6 => {
                let (cols, rows) = (board.cols, board.rows);
                let (sc, sr) = if (su >= sv) == (cols >= rows) {
                    (su, sv)
                } else {
                    (sv, su)
                };
                if su * sv != count {
                    return Err(DetectError::Incomplete {
                        seen_cols: sc,
                        seen_rows: sr,
                        count,
                        cols,
                        rows,
                    });
                }
                let hint = if sc > cols || sr > rows {
                    format!("if the board really has {}x{} squares, set cols = {sc}, rows = {sr} in board.toml", sc + 1, sr + 1)
                } else {
                    format!("either part of the board is hidden/out of the image, or the board has {}x{} squares (cols = {sc}, rows = {sr})", sc + 1, sr + 1)
                };
                DetectError::WrongSize {
                    seen_cols: sc,
                    seen_rows: sr,
                    count,
                    cols,
                    rows,
                    hint,
                }
            }
            _ => DetectError::NotFound,
        });
    };
    Ok(found)
}

/// Label a detected grid; when it is not the board's full grid, first complete it by grid
/// growing ([`complete`]), then drop sparse boundary lines ([`trim`]) and label / complete that.
fn resolve(g: &[GridCorner], board: &Board, cg: &Plane) -> GridMatch {
    let m = label(g, board, cg);
    let GridMatch::Mismatch { count, .. } = m else {
        return m;
    };
    if count < 12 {
        return m;
    }
    if let Some(full) = complete(g, board, cg) {
        if let f @ GridMatch::Full { .. } = label(&full, board, cg) {
            return f;
        }
    }
    if let Some(f) = fill_predicted(g, board) {
        if let f @ GridMatch::Full { .. } = label(&f, board, cg) {
            return f;
        }
    }
    if let Some(t) = trim(g, board) {
        match label(&t, board, cg) {
            f @ GridMatch::Full { .. } => return f,
            _ => {
                if let Some(full) = complete(&t, board, cg) {
                    if let f @ GridMatch::Full { .. } = label(&full, board, cg) {
                        return f;
                    }
                }
            }
        }
    }
    m
}

/// A grid larger than the board: the saddle finder picks up an odd X-like junction just outside
/// the board (the board's outline against a background edge, a pattern behind it) and grows a
/// line or two of a few corners there. While the grid's extent exceeds the board's, drop the
/// boundary line (first or last row or column) with fewer corners, as long as it holds at most
/// half of its length; the board's orientation (cols along u or along v) is the one that keeps
/// more corners. `None` when no orientation fits that way (a real line of the board is never
/// dropped for a spurious one: a line the board fills is fuller than the spurious one).
pub fn trim(g: &[GridCorner], board: &Board) -> Option<Vec<GridCorner>> {
    let mut best: Option<Vec<GridCorner>> = None;
    for (tu, tv) in [(board.cols, board.rows), (board.rows, board.cols)] {
        let mut cur: Vec<GridCorner> = g.to_vec();
        let ok = loop {
            if cur.is_empty() {
                break false;
            }
            let (u0, u1, v0, v1) = cur
                .iter()
                .fold((i32::MAX, i32::MIN, i32::MAX, i32::MIN), |b, c| {
                    (b.0.min(c.u), b.1.max(c.u), b.2.min(c.v), b.3.max(c.v))
                });
            let (nu, nv) = ((u1 - u0 + 1) as usize, (v1 - v0 + 1) as usize);
            let (along_u, len) = if nu > tu {
                (true, nv.min(tv))
            } else if nv > tv {
                (false, nu.min(tu))
            } else {
                break true;
            };
            let count = |k: i32| {
                cur.iter()
                    .filter(|c| if along_u { c.u == k } else { c.v == k })
                    .count()
            };
            let (lo, hi) = if along_u { (u0, u1) } else { (v0, v1) };
            let (clo, chi) = (count(lo), count(hi));
            let (k, ck) = if clo <= chi { (lo, clo) } else { (hi, chi) };
            if 2 * ck > len {
                break false;
            }
            cur.retain(|c| if along_u { c.u != k } else { c.v != k });
        };
        if ok && cur.len() < g.len() && best.as_ref().is_none_or(|b| cur.len() > b.len()) {
            best = Some(cur);
        }
    }
    best
}

/// Last resort for a grid that already spans the board's size with a few corners missing at its
/// border (tiny far squares whose X-junction fit fails in [`complete`]): each missing corner is
/// placed where two independent linear predictions agree (from the two corners before it along
/// its row, along its column, and the parallelogram of a diagonal neighbour; at least two, all within 30 % of the smallest local step of their mean). At most 10 % of the board's
/// corners may be placed so; the labelling is then as unambiguous as for a full grid (the
/// extent is the board's, every line holds detected corners), and the placed corners are fitted
/// again by the sub-pixel refinement like any other.
pub fn fill_predicted(g: &[GridCorner], board: &Board) -> Option<Vec<GridCorner>> {
    use std::collections::HashMap;
    let (u0, u1, v0, v1) = g
        .iter()
        .fold((i32::MAX, i32::MIN, i32::MAX, i32::MIN), |b, c| {
            (b.0.min(c.u), b.1.max(c.u), b.2.min(c.v), b.3.max(c.v))
        });
    let (nu, nv) = ((u1 - u0 + 1) as usize, (v1 - v0 + 1) as usize);
    let n = board.cols * board.rows;
    if !((nu, nv) == (board.cols, board.rows) || (nu, nv) == (board.rows, board.cols))
        || g.len() >= n
        || 10 * (n - g.len()) > n
    {
        return None;
    }
    let mut at: HashMap<(i32, i32), [f64; 2]> =
        g.iter().map(|c| ((c.u, c.v), [c.x, c.y])).collect();
    if at.len() != g.len() {
        return None;
    }
    for _ in 0..4 {
        let mut added = false;
        for v in v0..=v1 {
            for u in u0..=u1 {
                if at.contains_key(&(u, v)) {
                    continue;
                }
                let mut preds = Vec::new();
                for (du, dv) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                    if let (Some(p), Some(q)) =
                        (at.get(&(u + du, v + dv)), at.get(&(u + 2 * du, v + 2 * dv)))
                    {
                        let step = (p[0] - q[0]).hypot(p[1] - q[1]);
                        preds.push(([2.0 * p[0] - q[0], 2.0 * p[1] - q[1]], step, du != 0));
                    }
                }
                // the parallelogram of the diagonal neighbours, where there is one
                for (du, dv) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
                    if let (Some(a), Some(b), Some(c)) = (
                        at.get(&(u + du, v)),
                        at.get(&(u, v + dv)),
                        at.get(&(u + du, v + dv)),
                    ) {
                        let step = (a[0] - c[0]).hypot(a[1] - c[1]);
                        preds.push(([a[0] + b[0] - c[0], a[1] + b[1] - c[1]], step, true));
                    }
                }
                if preds.len() < 2 {
                    continue;
                }
                let k = preds.len() as f64;
                let m = [
                    preds.iter().map(|p| p.0[0]).sum::<f64>() / k,
                    preds.iter().map(|p| p.0[1]).sum::<f64>() / k,
                ];
                let step = preds.iter().map(|p| p.1).fold(f64::MAX, f64::min);
                let spread = preds
                    .iter()
                    .map(|p| (p.0[0] - m[0]).hypot(p.0[1] - m[1]))
                    .fold(0.0, f64::max);
                if spread < 0.3 * step {
                    at.insert((u, v), m);
                    added = true;
                }
            }
        }
        if !added {
            break;
        }
    }
    (at.len() == n).then(|| {
        at.into_iter()
            .map(|((u, v), p)| GridCorner {
                u,
                v,
                x: p[0],
                y: p[1],
            })
            .collect()
    })
}
