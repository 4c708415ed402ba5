//! Entry points: [`calibrate_scans`] (automatic board finding) and [`calibrate_segmented`].

use super::*;

/// Calibrate a camera and a 2-D or 3-D range sensor from checkerboard views whose
/// `scan_points` hold each view's scan (laser frame, mm; the whole scene or only the board).
/// Views without a scan, or whose scan holds no board, still calibrate the camera.
pub fn calibrate_scans(obs_in: &Observations, opts: &LrfOptions) -> Result<LrfCalibration> {
    let mut warnings = Vec::new();
    let kind = match opts.kind {
        Some(k) => k,
        None => infer_kind(obs_in).ok_or(Error::NoScans)?,
    };
    let obs = clean_scans(obs_in, kind, &mut warnings);
    // 1. camera only
    let cal0 = camera_only(&obs, opts)?;
    warnings.extend(
        cal0.warnings
            .iter()
            // the camera stage leaves the laser out on purpose: its "laser not calibrated" and
            // "--camera-only" notes are not the user's
            .filter(|w| {
                !w.message.starts_with("laser not calibrated")
                    && !w.message.starts_with("--camera-only")
            })
            .cloned(),
    );
    let n = obs.views.len();
    let poses0: Vec<Option<Pose>> = cal0
        .views
        .iter()
        .map(|v| {
            if v.used {
                v.pose.as_ref().map(Pose::from)
            } else {
                None
            }
        })
        .collect();
    // 2. candidates
    let gate = gate_of(&obs.board, opts);
    let sig = opts.sigma_prior_mm.max(0.1);
    let cluster = opts
        .cluster_mm
        .unwrap_or((0.3 * gate.pattern[1]).clamp(40.0, 150.0));
    let inlier = (3.0 * sig).max(15.0);
    let keeps: Vec<Vec<bool>> = obs
        .views
        .iter()
        .map(|v| {
            v.scan_points
                .iter()
                .map(|p| opts.region.contains(p))
                .collect()
        })
        .collect();
    let vd: Vec<ViewData> = {
        use rayon::prelude::*;
        (0..n)
            .into_par_iter()
            .map(|i| {
                let v = &obs.views[i];
                let cands = if v.scan_points.is_empty() || poses0[i].is_none() {
                    vec![]
                } else {
                    match kind {
                        LrfKind::TwoD => {
                            segment::candidates_2d(&v.scan_points, &keeps[i], &gate, sig)
                        }
                        LrfKind::ThreeD => segment::candidates_3d(
                            &v.scan_points,
                            &keeps[i],
                            &gate,
                            cluster,
                            inlier,
                        ),
                    }
                };
                // rigidly mounted sensors are close: the board is about as far from the laser as
                // from the camera
                let cands = match &poses0[i] {
                    Some(p) => {
                        let bc = p
                            .apply(&Vector3::new(
                                (obs.board.cols - 1) as f64 * obs.board.square_mm / 2.0,
                                (obs.board.rows - 1) as f64 * obs.board.square_mm / 2.0,
                                0.0,
                            ))
                            .norm();
                        let tol = opts.max_sensor_offset_mm + 0.5 * gate.diag_max();
                        cands
                            .into_iter()
                            .filter(|c| (c.centroid.norm() - bc).abs() <= tol)
                            .collect()
                    }
                    None => cands,
                };
                // the optional hints restrict which pieces may be the board
                let cands = hints::restrict(
                    cands,
                    &v.scan_points,
                    poses0[i].as_ref(),
                    &opts.hints,
                    &obs.board,
                    &gate,
                    kind == LrfKind::ThreeD,
                );
                ViewData {
                    plane: poses0[i].as_ref().map(plane_of),
                    pose: poses0[i],
                    cands,
                }
            })
            .collect()
    };
    for (i, v) in obs.views.iter().enumerate() {
        if v.scan_points.is_empty() {
            warnings.push(Warning::new(
                WarningKind::ViewSkipped,
                Some(&v.name),
                "no scan for this view: camera only".into(),
            ));
        } else if poses0[i].is_none() {
            warnings.push(Warning::new(
                WarningKind::ViewSkipped,
                Some(&v.name),
                "scan not used: the board was not found in the image".into(),
            ));
        } else if vd[i].cands.is_empty() {
            warnings.push(Warning::new(WarningKind::ViewSkipped, Some(&v.name), format!("no board-sized {} found in the scan ({} points{}): {}", if kind == LrfKind::TwoD { "straight segment" } else { "plane" }, v.scan_points.len(), if opts.region.is_empty() { "" } else { ", inside the region" }, if opts.hints.is_empty() { "give --board-region (a box or a sphere around the board, scanner frame) if the board is there" } else { "none that the hints (--board-region / --initial-extrinsic) allow" })));
        }
    }
    // 3. selection
    let thr_sel = (5.0 * sig).max(40.0);
    let selected = match kind {
        LrfKind::ThreeD => {
            let sv: Vec<select3d::SelView> = (0..n)
                .map(|i| select3d::SelView {
                    pose: poses0[i],
                    cands: &vd[i].cands,
                })
                .collect();
            select3d::select(&sv, &obs.board, &gate, &sel_tol(&gate, opts))
        }
        // with the outline test first; without it when no extrinsic passes it (a direction the
        // views do not observe moves the outline: the observability test then names it)
        LrfKind::TwoD => {
            let m = sel_tol(&gate, opts).margin_mm;
            select(kind, &obs, &vd, thr_sel, Some(m))
                .or_else(|| select(kind, &obs, &vd, thr_sel, None))
        }
    };
    let (mut ext, pick) = selected.ok_or_else(|| Error::BoardNotInScans {
        candidates: vd
            .iter()
            .filter(|v| v.plane.is_some() && !v.cands.is_empty())
            .count(),
        hints: hints::describe(&opts.hints),
    })?;
    // closed form on the selected candidates (all of them), for the record
    let sel_pp: Vec<PlanePoints> = (0..n)
        .filter_map(|i| {
            let c = pick[i]?;
            let (nn, d) = vd[i].plane?;
            Some(PlanePoints {
                n: nn,
                d,
                points: cand_points(&obs.views[i].scan_points, &vd[i].cands[c], 400),
            })
        })
        .collect();
    let cf = match kind {
        LrfKind::ThreeD => {
            let cam: Vec<_> = (0..n)
                .filter(|&i| pick[i].is_some())
                .filter_map(|i| vd[i].plane)
                .collect();
            let las: Vec<_> = (0..n)
                .filter_map(|i| pick[i].map(|c| (vd[i].cands[c].normal, vd[i].cands[c].offset)))
                .collect();
            closed_form::plane_to_plane(&cam, &las).map(|e| closed_form::polish(&sel_pp, &e, 50))
        }
        LrfKind::TwoD => closed_form::extrinsic_2d(&sel_pp),
    };
    if let Some((e, c)) = cf {
        if c <= closed_form::rms(&sel_pp, &ext) {
            ext = e;
        }
    }
    // guided board points (twice: the second with the polished extrinsic)
    let mut board_idx: Vec<Vec<usize>> = vec![vec![]; n];
    let mut cf_rms = closed_form::rms(&sel_pp, &ext);
    for _ in 0..2 {
        let gz = (3.0 * sig).max(4.0 * cf_rms).max(15.0);
        for i in 0..n {
            if let Some(p) = &poses0[i] {
                board_idx[i] = guided(
                    &obs.views[i].scan_points,
                    &keeps[i],
                    p,
                    &ext,
                    &obs.board,
                    opts.edge_guard_mm,
                    gz,
                );
            }
        }
        // the outline test needs the whole extrinsic; when a direction of it is not observed
        // (e.g. the height of a 2-D scanner over vertical boards) it fails in (nearly) every
        // view: then the selected pieces, which agreed with the camera's planes, are the board
        // (and the refinement's observability test names the direction)
        if (0..n)
            .filter(|&i| board_idx[i].len() >= min_points(kind))
            .count()
            < 3
        {
            for i in 0..n {
                if let Some(c) = pick[i] {
                    board_idx[i] = vd[i].cands[c].indices.clone();
                }
            }
        }
        let pp: Vec<PlanePoints> = (0..n)
            .filter(|&i| board_idx[i].len() >= min_points(kind))
            .filter_map(|i| {
                let (nn, d) = vd[i].plane?;
                Some(PlanePoints {
                    n: nn,
                    d,
                    points: board_idx[i]
                        .iter()
                        .map(|&k| v3(&obs.views[i].scan_points[k]))
                        .collect(),
                })
            })
            .collect();
        if pp.len() < 3 {
            break;
        }
        let (e, c) = closed_form::polish(&pp, &ext, 50);
        ext = e;
        cf_rms = c;
    }
    for i in 0..n {
        if poses0[i].is_some()
            && !obs.views[i].scan_points.is_empty()
            && board_idx[i].len() < min_points(kind)
        {
            if !board_idx[i].is_empty() || !vd[i].cands.is_empty() {
                warnings.push(Warning::new(WarningKind::ViewSkipped, Some(&obs.views[i].name), format!("only {} scan points on the board (need {}; {} board-sized pieces in the scan, {} agreeing with the other views): laser data of this view not used", board_idx[i].len(), min_points(kind), vd[i].cands.len(), if pick[i].is_some() { "one" } else { "none" })));
            }
            board_idx[i].clear();
        }
    }
    refine_retaken(
        &obs,
        kind,
        opts,
        &cal0,
        &poses0,
        &keeps,
        ext,
        board_idx,
        vd.iter().map(|v| v.cands.len()).collect(),
        cf_rms,
        warnings,
    )
}

/// Re-solve from board points segmented beforehand (validation resamples, issue #8): every scan
/// point of a view is taken to lie on that view's board, e.g. the `board_point_indices` of a
/// [`calibrate_scans`] of all views. Runs steps 1 and 4 of [`calibrate_scans`] (camera-only
/// calibration, closed-form extrinsic on these points, joint refinement with outlier rejection)
/// and skips the segmentation and candidate selection, the expensive part on whole-scene scans.
pub fn calibrate_segmented(
    obs: &Observations,
    kind: LrfKind,
    opts: &LrfOptions,
) -> Result<LrfCalibration> {
    let mut warnings = Vec::new();
    let cal0 = camera_only(obs, opts)?;
    let n = obs.views.len();
    let poses0: Vec<Option<Pose>> = cal0
        .views
        .iter()
        .map(|v| v.pose.as_ref().filter(|_| v.used).map(Pose::from))
        .collect();
    let with_laser: Vec<usize> = (0..n)
        .filter(|&i| poses0[i].is_some() && obs.views[i].scan_points.len() >= min_points(kind))
        .collect();
    let pp: Vec<PlanePoints> = with_laser
        .iter()
        .filter_map(|&i| {
            let (nn, d) = plane_of(poses0[i].as_ref()?);
            Some(PlanePoints {
                n: nn,
                d,
                points: obs.views[i].scan_points.iter().map(v3).collect(),
            })
        })
        .collect();
    let cf = match kind {
        LrfKind::ThreeD => {
            let cam: Vec<_> = pp.iter().map(|p| (p.n, p.d)).collect();
            let las: Vec<_> = with_laser
                .iter()
                .filter_map(|&i| {
                    let pts = &obs.views[i].scan_points;
                    segment::make_candidate(pts, (0..pts.len()).collect(), false)
                        .map(|c| (c.normal, c.offset))
                })
                .collect();
            closed_form::plane_to_plane(&cam, &las).map(|e| closed_form::polish(&pp, &e, 50))
        }
        LrfKind::TwoD => closed_form::extrinsic_2d(&pp),
    };
    let (ext, cf_rms) = cf.ok_or(Error::ClosedFormFailed { views: pp.len() })?;
    let board_idx: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            if with_laser.contains(&i) {
                (0..obs.views[i].scan_points.len()).collect()
            } else {
                vec![]
            }
        })
        .collect();
    warnings.extend(cal0.warnings.iter().cloned());
    refine_and_write(
        obs,
        kind,
        opts,
        &cal0,
        &poses0,
        ext,
        board_idx,
        vec![1; n],
        cf_rms,
        warnings,
    )
}

/// Stage 1 of both entry points: the camera calibrated on the corners alone (laser data left out).
fn camera_only(obs: &Observations, opts: &LrfOptions) -> Result<crate::Calibration> {
    let mut cam_obs = obs.clone();
    for v in &mut cam_obs.views {
        v.laser_px = None;
        v.range_mm = None;
        v.scan_points.clear();
    }
    let cam_opts = Options {
        camera_only: true,
        ..opts.camera.clone()
    };
    crate::calibrate(&cam_obs, &cam_opts)
}
