//! Grid growing of a detected grid (step 1 of [`super::detect_image`]): holes filled and whole
//! lines added until the grid has the board's size.

use super::imgops::Plane;
use super::{subpix, GridCorner};
use crate::obs::Board;

/// Grid growing: fill the holes of a detected grid and extend it by whole lines until it has the
/// board's size. A predicted corner is accepted when the X-junction fit converges with a residual
/// below 30 % of its contrast and a contrast of at least 25 % of the detected corners' median
/// (the checker outline, a T-junction, fails that). `None` when that does not complete the grid.
pub(super) fn complete(grid: &[GridCorner], board: &Board, cg: &Plane) -> Option<Vec<GridCorner>> {
    use std::collections::HashMap;
    let mut at: HashMap<(i32, i32), [f64; 2]> =
        grid.iter().map(|g| ((g.u, g.v), [g.x, g.y])).collect();
    let bounds = |at: &HashMap<(i32, i32), [f64; 2]>| {
        at.keys()
            .fold((i32::MAX, i32::MIN, i32::MAX, i32::MIN), |b, &(u, v)| {
                (b.0.min(u), b.1.max(u), b.2.min(v), b.3.max(v))
            })
    };
    let (u0, u1, v0, v1) = bounds(&at);
    let (nu, nv) = ((u1 - u0 + 1) as usize, (v1 - v0 + 1) as usize);
    let (tu, tv) = if nu <= board.cols
        && nv <= board.rows
        && !(nu <= board.rows && nv <= board.cols && nu > nv && board.rows > board.cols)
    {
        (board.cols, board.rows)
    } else if nu <= board.rows && nv <= board.cols {
        (board.rows, board.cols)
    } else {
        return None;
    };
    if (tu * tv) as f64 > 2.0 * grid.len() as f64 {
        return None;
    }
    // contrast reference
    let mut contrasts: Vec<f64> = grid
        .iter()
        .filter_map(|g| {
            let p = [g.x, g.y];
            let du = at.get(&(g.u + 1, g.v)).or(at.get(&(g.u - 1, g.v)))?;
            let dv = at.get(&(g.u, g.v + 1)).or(at.get(&(g.u, g.v - 1)))?;
            let d = (du[0] - p[0])
                .hypot(du[1] - p[1])
                .min((dv[0] - p[0]).hypot(dv[1] - p[1]));
            subpix::refine(
                cg,
                p,
                [[du[0] - p[0], du[1] - p[1]], [dv[0] - p[0], dv[1] - p[1]]],
                (0.45 * d).clamp(2.5, 8.0),
                None,
            )
            .map(|r| r.contrast)
        })
        .collect();
    if contrasts.len() < 4 {
        return None;
    }
    let cref = crate::stats::median_mut(&mut contrasts)?;
    let predict = |at: &HashMap<(i32, i32), [f64; 2]>, u: i32, v: i32| -> Option<[f64; 2]> {
        let g = |du: i32, dv: i32| at.get(&(u + du, v + dv)).copied();
        let mut acc = [0.0, 0.0];
        let mut n = 0.0;
        let mut add = |p: [f64; 2]| {
            acc[0] += p[0];
            acc[1] += p[1];
            n += 1.0;
        };
        for (a, b) in [((1, 0), (-1, 0)), ((0, 1), (0, -1))] {
            if let (Some(p), Some(q)) = (g(a.0, a.1), g(b.0, b.1)) {
                add([0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])]);
            }
        }
        for d in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            if let (Some(p), Some(q)) = (g(d.0, d.1), g(2 * d.0, 2 * d.1)) {
                add([2.0 * p[0] - q[0], 2.0 * p[1] - q[1]]);
            }
        }
        (n > 0.0).then(|| [acc[0] / n, acc[1] / n])
    };
    let try_at =
        |at: &HashMap<(i32, i32), [f64; 2]>, u: i32, v: i32, relaxed: bool| -> Option<[f64; 2]> {
            let p = predict(at, u, v)?;
            if p[0] < 2.0 || p[1] < 2.0 || p[0] > cg.w as f64 - 3.0 || p[1] > cg.h as f64 - 3.0 {
                return None;
            }
            let nb = |d: (i32, i32)| {
                at.get(&(u + d.0, v + d.1))
                    .or(at.get(&(u - d.0, v - d.1)))
                    .copied()
            };
            let du = nb((1, 0))?;
            let dv = nb((0, 1))?;
            let s = (du[0] - p[0])
                .hypot(du[1] - p[1])
                .min((dv[0] - p[0]).hypot(dv[1] - p[1]));
            let r = subpix::refine(
                cg,
                p,
                [[du[0] - p[0], du[1] - p[1]], [dv[0] - p[0], dv[1] - p[1]]],
                (0.45 * s).clamp(2.5, 8.0),
                None,
            )?;
            let (fr, fc) = if relaxed { (0.45, 0.15) } else { (0.3, 0.25) };
            (r.rms < fr * r.contrast
                && r.contrast > fc * cref
                && (r.pos[0] - p[0]).hypot(r.pos[1] - p[1]) < 0.3 * s)
                .then_some(r.pos)
        };
    // holes, repeatedly (a hole next to a hole needs its neighbour first)
    let fill =
        |at: &mut HashMap<(i32, i32), [f64; 2]>, u0: i32, u1: i32, v0: i32, v1: i32| -> bool {
            for _ in 0..8 {
                let mut missing = Vec::new();
                for v in v0..=v1 {
                    for u in u0..=u1 {
                        if !at.contains_key(&(u, v)) {
                            missing.push((u, v));
                        }
                    }
                }
                if missing.is_empty() {
                    return true;
                }
                let mut any = false;
                for &(u, v) in &missing {
                    if let Some(p) = try_at(at, u, v, false) {
                        at.insert((u, v), p);
                        any = true;
                    }
                }
                if !any {
                    // glare or a weak border corner: a looser residual / contrast test
                    for &(u, v) in &missing {
                        if let Some(p) = try_at(at, u, v, true) {
                            at.insert((u, v), p);
                            any = true;
                        }
                    }
                }
                if !any {
                    // tiny squares: the fit is too fragile; interpolate holes framed on both sides
                    // (they are refined again later, or kept at the interpolated position)
                    for &(u, v) in &missing {
                        let g = |du: i32, dv: i32| at.get(&(u + du, v + dv)).copied();
                        let mid = match (g(1, 0), g(-1, 0), g(0, 1), g(0, -1)) {
                            (Some(a), Some(b), Some(c), Some(d)) => Some([
                                0.25 * (a[0] + b[0] + c[0] + d[0]),
                                0.25 * (a[1] + b[1] + c[1] + d[1]),
                            ]),
                            (Some(a), Some(b), _, _) | (_, _, Some(a), Some(b)) => {
                                Some([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])])
                            }
                            _ => None,
                        };
                        if let Some(p) = mid {
                            at.insert((u, v), p);
                            any = true;
                        }
                    }
                    if !any {
                        return false;
                    }
                }
            }
            (v0..=v1).all(|v| (u0..=u1).all(|u| at.contains_key(&(u, v))))
        };
    let (mut u0, mut u1, mut v0, mut v1) = (u0, u1, v0, v1);
    if !fill(&mut at, u0, u1, v0, v1) {
        return None;
    }
    // extend by whole lines
    // (On the real sets no line is ever added here: the first corner of a new line has no
    // neighbour along that line, so `try_at` has no second direction and refuses it. A grid a
    // whole line short of the board is therefore refused, never completed on a guessed side:
    // the cut-board rule of docs/detection.md; unit test below.)
    while ((u1 - u0 + 1) as usize) < tu || ((v1 - v0 + 1) as usize) < tv {
        type Cand = (usize, HashMap<(i32, i32), [f64; 2]>, (i32, i32, i32, i32));
        let mut best: Option<Cand> = None;
        let mut sides = Vec::new();
        if ((u1 - u0 + 1) as usize) < tu {
            sides.push((u0 - 1, u1, v0, v1, true, u0 - 1));
            sides.push((u0, u1 + 1, v0, v1, true, u1 + 1));
        }
        if ((v1 - v0 + 1) as usize) < tv {
            sides.push((u0, u1, v0 - 1, v1, false, v0 - 1));
            sides.push((u0, u1, v0, v1 + 1, false, v1 + 1));
        }
        for (a0, a1, b0, b1, is_u, line) in sides {
            let mut m = at.clone();
            let cells: Vec<(i32, i32)> = if is_u {
                (b0..=b1).map(|v| (line, v)).collect()
            } else {
                (a0..=a1).map(|u| (u, line)).collect()
            };
            let ok = cells
                .iter()
                .filter(|&&(u, v)| {
                    try_at(&m, u, v, false)
                        .map(|p| m.insert((u, v), p))
                        .is_some()
                })
                .count();
            if ok == cells.len() && best.as_ref().is_none_or(|b| ok > b.0) {
                best = Some((ok, m, (a0, a1, b0, b1)));
            }
        }
        let (_, m, b) = best?;
        at = m;
        (u0, u1, v0, v1) = b;
    }
    Some(
        at.into_iter()
            .map(|((u, v), p)| GridCorner {
                u,
                v,
                x: p[0],
                y: p[1],
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checker pattern of `n x 6` inner corners at 20 px steps from (40, 40) (tilted a little,
    /// white margin), and the grid of its columns `u_lo..=u_hi`.
    fn pattern(n: usize, u_lo: i32, u_hi: i32) -> (image::RgbImage, Vec<GridCorner>) {
        let (sq, th) = (20.0f64, 0.03f64);
        let (c, s) = (th.cos(), th.sin());
        let o = [40.0, 40.0];
        let img = image::RgbImage::from_fn(360, 200, |x, y| {
            let mut acc = 0.0f64;
            for k in 0..16 {
                let px = x as f64 + ((k % 4) as f64 + 0.5) / 4.0 - 0.5 - o[0];
                let py = y as f64 + ((k / 4) as f64 + 0.5) / 4.0 - 0.5 - o[1];
                let (bu, bv) = ((c * px + s * py) / sq + 1.0, (-s * px + c * py) / sq + 1.0);
                let inside = bu >= 0.0 && bv >= 0.0 && bu < (n + 1) as f64 && bv < 7.0;
                let dark = inside && (bu.floor() as i64 + bv.floor() as i64) % 2 == 0;
                acc += if dark { 30.0 } else { 210.0 };
            }
            let g = (acc / 16.0).round() as u8;
            image::Rgb([g, g, g])
        });
        let mut g = Vec::new();
        for v in 0..6 {
            for u in u_lo..=u_hi {
                let (bu, bv) = (u as f64 * sq, v as f64 * sq);
                g.push(GridCorner {
                    u,
                    v,
                    x: o[0] + c * bu - s * bv,
                    y: o[1] + s * bu + c * bv,
                });
            }
        }
        (img, g)
    }

    #[test]
    fn a_grid_a_whole_line_short_is_refused() {
        let b = Board {
            cols: 10,
            rows: 6,
            square_mm: 30.0,
        };
        // a 10-column pattern with its columns 1..=9 detected, and an 11-column one: in neither
        // is a tenth column guessed (in the second it could be either end's)
        for n in [10, 11] {
            let (img, g) = pattern(n, 1, 9);
            let plane = Plane::from_rgb(&img, [1.0, 0.0, 0.0]);
            assert!(complete(&g, &b, &plane).is_none(), "{n}-column pattern");
        }
        // holes are filled: the same 10-column pattern with all ten columns, two corners missing
        let (img, mut g) = pattern(10, 0, 9);
        g.retain(|c| (c.u, c.v) != (4, 2) && (c.u, c.v) != (7, 3));
        let plane = Plane::from_rgb(&img, [1.0, 0.0, 0.0]);
        let full = complete(&g, &b, &plane).expect("holes filled");
        assert_eq!(full.len(), 60);
        let (sq, th) = (20.0f64, 0.03f64);
        for c in full
            .iter()
            .filter(|c| (c.u, c.v) == (4, 2) || (c.u, c.v) == (7, 3))
        {
            let (bu, bv) = (c.u as f64 * sq, c.v as f64 * sq);
            let t = [
                40.0 + th.cos() * bu - th.sin() * bv,
                40.0 + th.sin() * bu + th.cos() * bv,
            ];
            // the right corner (a neighbour is 20 px away); its final position is the later fit's
            assert!((c.x - t[0]).hypot(c.y - t[1]) < 0.5, "{c:?} vs {t:?}");
        }
    }
}
