//! Which scan points are the board: candidate selection (RANSAC over views of the closed
//! form) and the guided re-take of every view's board points.

use super::*;

/// Infer the sensor kind from the points: 2-D when every point has `z = 0`.
pub fn infer_kind(obs: &Observations) -> Option<LrfKind> {
    let mut any = false;
    for v in &obs.views {
        for p in &v.scan_points {
            any = true;
            if p[2] != 0.0 {
                return Some(LrfKind::ThreeD);
            }
        }
    }
    any.then_some(LrfKind::TwoD)
}

/// Size gate from the board and options.
pub fn gate_of(board: &crate::obs::Board, opts: &LrfOptions) -> Gate {
    let w = (board.cols + 1) as f64 * board.square_mm;
    let h = (board.rows + 1) as f64 * board.square_mm;
    let pattern = [w.max(h), w.min(h)];
    let max = match opts.board_size_mm {
        Some([a, b]) => [a.max(b).max(pattern[0]), a.min(b).max(pattern[1])],
        None => [2.0 * pattern[0] + 100.0, 2.0 * pattern[1] + 100.0],
    };
    Gate { pattern, max }
}

/// Camera-frame board plane of a pose, oriented so that `d > 0`.
pub(super) fn plane_of(p: &Pose) -> (Vector3<f64>, f64) {
    let n = p.r.column(2).into_owned();
    let d = n.dot(&p.t);
    if d < 0.0 {
        (-n, -d)
    } else {
        (n, d)
    }
}

pub(super) fn v3(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

/// Median absolute point-to-plane distance of `pts` to `(n, d)` under `e`.
pub(super) fn med_err(pts: &[Vector3<f64>], n: &Vector3<f64>, d: f64, e: &Pose) -> f64 {
    median(
        pts.iter()
            .map(|p| (n.dot(&(e.r * p + e.t)) - d).abs())
            .collect(),
    )
}

/// The views' candidates and planes, for the selection.
pub(super) struct ViewData {
    pub(super) plane: Option<(Vector3<f64>, f64)>,
    pub(super) pose: Option<Pose>,
    pub(super) cands: Vec<Candidate>,
}

pub(super) fn cand_points(points: &[[f64; 3]], c: &Candidate, max: usize) -> Vec<Vector3<f64>> {
    let step = (c.indices.len() / max.max(1)).max(1);
    c.indices
        .iter()
        .step_by(step)
        .map(|&i| v3(&points[i]))
        .collect()
}

/// Pick one candidate per view consistent with a common extrinsic (RANSAC over views).
/// Returns the extrinsic and the chosen candidate index per view.
pub(super) fn select(
    kind: LrfKind,
    obs: &Observations,
    vd: &[ViewData],
    thr: f64,
    outline: Option<f64>,
) -> Option<(Pose, Vec<Option<usize>>)> {
    let sq = obs.board.square_mm;
    let rect = [
        -sq,
        obs.board.cols as f64 * sq,
        -sq,
        obs.board.rows as f64 * sq,
    ];
    // the piece's centroid inside the camera board's outline extended by `margin`
    let inside = |i: usize, cand: &Candidate, e: &Pose| -> bool {
        let (Some(m), Some(p)) = (outline, vd[i].pose.as_ref()) else {
            return true;
        };
        let b = p.inverse().apply(&(e.r * cand.centroid + e.t));
        b.x >= rect[0] - m && b.x <= rect[1] + m && b.y >= rect[2] - m && b.y <= rect[3] + m
    };
    let usable: Vec<usize> = (0..vd.len())
        .filter(|&i| vd[i].plane.is_some() && !vd[i].cands.is_empty())
        .collect();
    if usable.len() < 3 {
        return None;
    }
    let pts: Vec<Vec<Vec<Vector3<f64>>>> = vd
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v.cands
                .iter()
                .map(|c| cand_points(&obs.views[i].scan_points, c, 200))
                .collect()
        })
        .collect();
    // the camera's board plane of each chosen view with its piece's points
    let plane_points = |choice: &[(usize, usize)]| -> Vec<PlanePoints> {
        choice
            .iter()
            .map(|&(i, c)| {
                let (n, d) = vd[i].plane.unwrap_or_default();
                PlanePoints {
                    n,
                    d,
                    points: pts[i][c].clone(),
                }
            })
            .collect()
    };
    let hyp = |choice: &[(usize, usize)]| -> Option<Pose> {
        match kind {
            LrfKind::ThreeD => {
                let cam: Vec<_> = choice
                    .iter()
                    .map(|&(i, _)| vd[i].plane.unwrap_or_default())
                    .collect();
                let las: Vec<_> = choice
                    .iter()
                    .map(|&(i, c)| (vd[i].cands[c].normal, vd[i].cands[c].offset))
                    .collect();
                let e = closed_form::plane_to_plane(&cam, &las)?;
                Some(closed_form::polish(&plane_points(choice), &e, 10).0)
            }
            LrfKind::TwoD => {
                let pp = plane_points(choice);
                match closed_form::linear_2d(&pp) {
                    Some(e) => Some(closed_form::polish(&pp, &e, 20).0),
                    None => closed_form::search(&pp, 1000, 3).map(|x| x.0),
                }
            }
        }
    };
    let score = |e: &Pose| -> (usize, f64, Vec<Option<usize>>) {
        super::select3d::tally(vd.len(), usable.iter().copied(), |i| {
            let (n, d) = vd[i].plane.unwrap_or_default();
            super::select3d::least(vd[i].cands.iter().enumerate().filter_map(|(c, cand)| {
                if kind == LrfKind::ThreeD && (e.r * cand.normal).dot(&n) < 0.94 {
                    return None;
                }
                let err = med_err(&pts[i][c], &n, d, e);
                // prefer the larger of near-equal fits
                let key = err / (cand.indices.len() as f64).powf(0.1);
                (err < thr && inside(i, cand, e)).then_some((key, c))
            }))
        })
    };
    let m = if kind == LrfKind::ThreeD {
        3
    } else {
        5.min(usable.len())
    };
    let single = usable.iter().all(|&i| vd[i].cands.len() == 1);
    let mut best: Option<(usize, f64, Pose, Vec<Option<usize>>)> = None;
    let consider = |e: Pose, best: &mut Option<(usize, f64, Pose, Vec<Option<usize>>)>| {
        let (n_ok, sum, pick) = score(&e);
        if best
            .as_ref()
            .is_none_or(|b| n_ok > b.0 || (n_ok == b.0 && sum < b.1))
        {
            *best = Some((n_ok, sum, e, pick));
        }
    };
    if single {
        let choice: Vec<(usize, usize)> = usable.iter().map(|&i| (i, 0)).collect();
        if let Some(e) = hyp(&choice) {
            consider(e, &mut best);
        }
    }
    let enough = |b: &Option<(usize, f64, Pose, Vec<Option<usize>>)>| {
        b.as_ref().is_some_and(|b| b.0 == usable.len())
    };
    if !enough(&best) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let iters = if kind == LrfKind::ThreeD { 400 } else { 600 };
        for _ in 0..iters {
            let mut idx = usable.clone();
            for k in 0..m {
                let j = rng.random_range(k..idx.len());
                idx.swap(k, j);
            }
            // candidates drawn in proportion to their number of points (the board is near)
            let choice: Vec<(usize, usize)> = idx[..m]
                .iter()
                .map(|&i| {
                    let tot: usize = vd[i].cands.iter().map(|c| c.indices.len()).sum();
                    let mut x = rng.random_range(0..tot.max(1));
                    let mut pick = 0;
                    for (k, c) in vd[i].cands.iter().enumerate() {
                        if x < c.indices.len() {
                            pick = k;
                            break;
                        }
                        x -= c.indices.len();
                    }
                    (i, pick)
                })
                .collect();
            if kind == LrfKind::ThreeD {
                // normals of the chosen views must span 3-D
                let nm = Matrix3::from_columns(
                    &[0, 1, 2].map(|k| vd[choice[k].0].plane.unwrap_or_default().0),
                );
                if nm.determinant().abs() < 0.05 {
                    continue;
                }
            }
            if let Some(e) = hyp(&choice) {
                consider(e, &mut best);
            }
            if enough(&best) {
                break;
            }
        }
    }
    let (n_ok, _, mut e, mut pick) = best?;
    if n_ok < 3 {
        return None;
    }
    // refit on all consistent views, re-score once
    for _ in 0..2 {
        let pp: Vec<PlanePoints> = (0..vd.len())
            .filter_map(|i| {
                let c = pick[i]?;
                let (n, d) = vd[i].plane?;
                Some(PlanePoints {
                    n,
                    d,
                    points: pts[i][c].clone(),
                })
            })
            .collect();
        let e2 = closed_form::polish(&pp, &e, 50).0;
        let (n2, _, p2) = score(&e2);
        if n2 < 3 {
            break;
        }
        e = e2;
        pick = p2;
    }
    Some((e, pick))
}

/// Board points of a view guided by an extrinsic: inside the printed pattern (shrunk by the edge
/// guard) and within `gz` of the board plane.
pub(super) fn guided(
    points: &[[f64; 3]],
    keep: &[bool],
    pose: &Pose,
    e: &Pose,
    board: &crate::obs::Board,
    guard: f64,
    gz: f64,
) -> Vec<usize> {
    let sq = board.square_mm;
    let (x0, x1) = (-sq + guard, board.cols as f64 * sq - guard);
    let (y0, y1) = (-sq + guard, board.rows as f64 * sq - guard);
    let inv = pose.inverse();
    // the laser origin in the board frame: the in-board position is taken where the point's ray
    // meets the board plane, which does not depend on the point's range noise (testing the noisy
    // point itself keeps, near the edges, points by the sign of their noise: a biased selection)
    let o_b = inv.apply(&e.t);
    (0..points.len())
        .filter(|&k| keep[k])
        .filter(|&k| {
            let p = v3(&points[k]);
            let b = inv.apply(&(e.r * p + e.t));
            if b.z.abs() >= gz {
                return false;
            }
            let v_b = inv.r * (e.r * p);
            if v_b.z.abs() < 1e-12 {
                return false;
            }
            let x = o_b + v_b * (-o_b.z / v_b.z);
            x.x >= x0 && x.x <= x1 && x.y >= y0 && x.y <= y1
        })
        .collect()
}

/// Agreement tolerances of the 3-D selection ([`select3d`]).
pub(super) fn sel_tol(gate: &Gate, opts: &LrfOptions) -> select3d::Tol {
    select3d::Tol {
        angle_deg: 6.0,
        offset_mm: (6.0 * opts.sigma_prior_mm).max(60.0),
        margin_mm: (0.5 * (gate.max[0] - gate.pattern[1])).max(50.0),
        max_t_mm: opts.max_sensor_offset_mm.max(100.0) * 4.0,
    }
}

/// Fewest board points (inside the printed pattern) for a view's laser data to enter the solve.
/// 3-D: 10, not more: a board 6-8 m from a VLP-16 crossed by 3-4 rings near the pattern's edge
/// leaves 10-19 points inside the pattern (the rest on the backing border), each a valid
/// point-to-plane datum (`LrfRig::far`: 4 of its 21 missed views in 100 trials at 20).
pub(super) fn min_points(kind: LrfKind) -> usize {
    match kind {
        LrfKind::TwoD => 5,
        LrfKind::ThreeD => 10,
    }
}

pub(super) fn subsample(idx: &[usize], max: usize) -> Vec<usize> {
    if idx.len() <= max || max == 0 {
        return idx.to_vec();
    }
    (0..max).map(|k| idx[k * idx.len() / max]).collect()
}

/// Passes of [`refine_retaken`] after the first refinement.
pub(super) const RETAKE_PASSES: usize = 3;

/// The joint refinement ([`writeup::refine_and_write`]), then (3-D) every view's board points
/// re-taken by [`guided`] with the refinement's *own* board poses and extrinsic and the
/// refinement repeated, until the points stop changing (at most [`RETAKE_PASSES`] more).
///
/// The guided points before the refinement come from the camera-only poses and the closed-form
/// extrinsic. For boards 4-8 m away (`LrfRig::far`) a camera-only pose is off by tens of mm and
/// the extrinsic from few views by more, so the printed pattern's window (and the `gz` band
/// about the plane) falls partly beside the board: it takes floor points along the line where
/// the plane meets the floor, truncates the range noise on one side (a bias of a few cm in a
/// view) and misses boards whose pieces did not agree. The refinement then converges to that
/// contaminated set. Measured (`cargo run --release -p lrfcal --example lrf_far_trial -- 14`):
/// VLP16-far trial 14 was 377 mm (3.9x its bound) off with 6 of 9 boards; the board points
/// re-taken at the refined geometry give all 9 boards and 17-47 mm (0.4-1.1x).
#[allow(clippy::too_many_arguments)]
pub(super) fn refine_retaken(
    obs: &Observations,
    kind: LrfKind,
    opts: &LrfOptions,
    cal0: &crate::Calibration,
    poses0: &[Option<Pose>],
    keeps: &[Vec<bool>],
    ext0: Pose,
    board_idx: Vec<Vec<usize>>,
    n_cands: Vec<usize>,
    cf_rms: f64,
    warnings: Vec<Warning>,
) -> Result<LrfCalibration> {
    let base = warnings.clone();
    let mut prev = board_idx.clone();
    let mut cal = writeup::refine_and_write(
        obs,
        kind,
        opts,
        cal0,
        poses0,
        ext0,
        board_idx,
        n_cands.clone(),
        cf_rms,
        warnings,
    )?;
    if kind != LrfKind::ThreeD {
        return Ok(cal);
    }
    let n = obs.views.len();
    for _ in 0..RETAKE_PASSES {
        let e = cal.extrinsic();
        let gz = (3.0 * cal.metrics.sigma_scan_mm).max(15.0);
        // the points as the refinement sees them: the fitted range model applied (measured =
        // s * true + b), so that a range offset does not move them out of the gate
        let (s, b) = (cal.laser.base.range_scale, cal.laser.base.range_offset_mm);
        let idx: Vec<Vec<usize>> = (0..n)
            .map(|i| {
                let pose = cal.views[i].pose.as_ref().filter(|_| poses0[i].is_some());
                let pts: Vec<[f64; 3]> = obs.views[i]
                    .scan_points
                    .iter()
                    .map(|q| {
                        if s > 0.0 {
                            super::problem::range_corrected(&v3(q), [s - 1.0, b]).into()
                        } else {
                            *q
                        }
                    })
                    .collect();
                let g = pose.map(|p| {
                    guided(
                        &pts,
                        &keeps[i],
                        &Pose::from(p),
                        &e,
                        &obs.board,
                        opts.edge_guard_mm,
                        gz,
                    )
                });
                g.filter(|g| g.len() >= min_points(kind))
                    .unwrap_or_default()
            })
            .collect();
        if idx == prev || idx.iter().filter(|b| !b.is_empty()).count() < 3 {
            break;
        }
        // the pipeline's warnings, less "not used" of the views that now have board points,
        // plus it for views that lost theirs
        let mut w: Vec<Warning> = base
            .iter()
            .filter(|x| {
                x.kind != WarningKind::ViewSkipped
                    || !(0..n).any(|i| {
                        !idx[i].is_empty() && x.view.as_deref() == Some(&obs.views[i].name)
                    })
            })
            .cloned()
            .collect();
        for i in 0..n {
            if idx[i].is_empty() && !prev[i].is_empty() {
                w.push(Warning::new(
                    WarningKind::ViewSkipped,
                    Some(&obs.views[i].name),
                    format!(
                        "fewer than {} scan points on the board at the refined geometry: laser data of this view not used",
                        min_points(kind)
                    ),
                ));
            }
        }
        match writeup::refine_and_write(
            obs,
            kind,
            opts,
            cal0,
            poses0,
            e,
            idx.clone(),
            n_cands.clone(),
            cal.metrics.sigma_scan_mm,
            w,
        ) {
            Ok(c) => cal = c,
            Err(_) => break,
        }
        prev = idx;
    }
    Ok(cal)
}
