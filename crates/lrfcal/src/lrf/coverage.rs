//! Which rings of a spinning multi-beam LiDAR should have crossed a view's board, by the
//! calibrated geometry, and how many board points each of them gave (issue #14, "what the user
//! sees": the rings that missed are named per view, in the result and in the report).
//!
//! Ring `k` of elevation `e_k` sweeps the cone `d(phi) = (cos e_k cos phi, cos e_k sin phi,
//! sin e_k)` (laser frame). It meets the board plane `n_l . X = d_l` (the camera's board plane
//! of the view, eq. (3) of the paper, mapped into the laser frame by the extrinsic
//! `X_c = R X_l + t`) at `X = d_l / (n_l . d(phi)) d(phi)`. Where that point lies inside the
//! printed pattern (the same rectangle, less the edge guard, as the guided board points of
//! [`super::calibrate_scans`]), the ring should have returned board points: about the crossed
//! azimuth span over the ring's azimuth step of them.

use super::*;

/// Fewest board points of a ring for it to count as having crossed the board (the same 3 as
/// [`LrfViewResult::n_rings`]).
pub const MIN_RING_POINTS: usize = 3;

/// One ring's crossing of a view's printed pattern, by the calibrated geometry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RingCrossing {
    /// Ring index in the scan (0: lowest elevation), as [`segment::rings`] numbers them.
    pub ring: u16,
    /// The ring's elevation (deg, median of its points).
    pub elevation_deg: f64,
    /// Board points the crossing should give: crossed azimuth span / the ring's azimuth step.
    pub expected_points: usize,
    /// Board points of this ring among the view's board points.
    pub board_points: usize,
    /// The ring's path across the pattern (laser frame, mm), at most 24 points, for drawing.
    #[serde(skip)]
    pub path: Vec<[f64; 3]>,
}

impl RingCrossing {
    /// The ring should have given board points (>= [`MIN_RING_POINTS`] expected) but gave
    /// fewer than [`MIN_RING_POINTS`].
    pub fn missed(&self) -> bool {
        self.expected_points >= MIN_RING_POINTS && self.board_points < MIN_RING_POINTS
    }
}

/// Ring crossings of one view: `points` the view's (cleaned) scan, `board_idx` its board points,
/// `pose` the board-to-camera pose, `ext` the laser-to-camera extrinsic, `guard_mm` the edge
/// guard. Rings that should give >= [`MIN_RING_POINTS`] points or gave any board point, lowest
/// first; empty when the scan has no ring structure ([`segment::rings`]).
pub fn ring_crossings(
    points: &[[f64; 3]],
    board_idx: &[usize],
    pose: &Pose,
    ext: &Pose,
    board: &crate::obs::Board,
    guard_mm: f64,
) -> Vec<RingCrossing> {
    let Some(ring) = segment::rings(points) else {
        return vec![];
    };
    let nr = ring.iter().map(|&r| r as usize + 1).max().unwrap_or(0);
    let mut el: Vec<Vec<f64>> = vec![vec![]; nr];
    let mut az: Vec<Vec<f64>> = vec![vec![]; nr];
    for (p, &r) in points.iter().zip(&ring) {
        el[r as usize].push(p[2].atan2(p[0].hypot(p[1])));
        az[r as usize].push(p[1].atan2(p[0]));
    }
    let mut on_board = vec![0usize; nr];
    for &k in board_idx {
        if let Some(&r) = ring.get(k) {
            on_board[r as usize] += 1;
        }
    }
    // the board plane and the pattern in the laser frame
    let inv = pose.inverse();
    let sq = board.square_mm;
    let (x0, x1) = (-sq + guard_mm, board.cols as f64 * sq - guard_mm);
    let (y0, y1) = (-sq + guard_mm, board.rows as f64 * sq - guard_mm);
    let to_laser = |b: Vector3<f64>| ext.r.transpose() * (pose.apply(&b) - ext.t);
    let n_l = ext.r.transpose() * pose.r.column(2);
    let centre = to_laser(Vector3::new((x0 + x1) / 2.0, (y0 + y1) / 2.0, 0.0));
    let d_l = n_l.dot(&centre);
    let az0 = centre.y.atan2(centre.x);
    let wrap = |a: f64| {
        let mut a = a - az0;
        while a > std::f64::consts::PI {
            a -= std::f64::consts::TAU;
        }
        while a < -std::f64::consts::PI {
            a += std::f64::consts::TAU;
        }
        a
    };
    let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)].map(|(x, y)| {
        wrap(
            to_laser(Vector3::new(x, y, 0.0))
                .y
                .atan2(to_laser(Vector3::new(x, y, 0.0)).x),
        )
    });
    let (lo, hi) = corners
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &c| {
            (a.min(c), b.max(c))
        });
    if !(hi - lo).is_finite() || hi - lo > std::f64::consts::PI {
        return vec![];
    }
    let mut out = vec![];
    for r in 0..nr {
        if el[r].is_empty() {
            continue;
        }
        let e = median(el[r].clone());
        let step = azimuth_step(&mut az[r]);
        if !(step > 0.0) {
            continue;
        }
        let (ce, se) = (e.cos(), e.sin());
        let ds = (step / 4.0).min((hi - lo) / 200.0).max(1e-5);
        let mut inside: Vec<[f64; 3]> = vec![];
        let mut n_in = 0usize;
        let mut a = lo;
        while a <= hi {
            let phi = a + az0;
            let d = Vector3::new(ce * phi.cos(), ce * phi.sin(), se);
            let den = n_l.dot(&d);
            if den.abs() > 1e-9 {
                let s = d_l / den;
                if s > 0.0 {
                    let x = d * s;
                    let b = inv.apply(&(ext.r * x + ext.t));
                    if b.x >= x0 && b.x <= x1 && b.y >= y0 && b.y <= y1 {
                        n_in += 1;
                        inside.push([x.x, x.y, x.z]);
                    }
                }
            }
            a += ds;
        }
        let expected = (n_in as f64 * ds / step).floor() as usize;
        if expected < MIN_RING_POINTS && on_board[r] == 0 {
            continue;
        }
        let path = if inside.len() <= 24 {
            inside
        } else {
            (0..24)
                .map(|j| inside[j * (inside.len() - 1) / 23])
                .collect()
        };
        out.push(RingCrossing {
            ring: r as u16,
            elevation_deg: e.to_degrees(),
            expected_points: expected,
            board_points: on_board[r],
            path,
        });
    }
    out
}

/// Median azimuth step of a ring (rad): the median gap between its sorted azimuths (gaps of
/// dropped returns are rare next to the ring's ~1000-2000 steps); NaN for fewer than 20 points.
fn azimuth_step(az: &mut [f64]) -> f64 {
    if az.len() < 20 {
        return f64::NAN;
    }
    az.sort_by(f64::total_cmp);
    let gaps: Vec<f64> = az
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|&g| g > 1e-7)
        .collect();
    if gaps.is_empty() {
        return f64::NAN;
    }
    median(gaps)
}
