//! Joint refinement, point rejection, covariance and the write-up of the [`LrfCalibration`].

use super::*;

/// Stage 4 of [`calibrate_scans`]: the joint refinement on [`crate::refine::joint`] (corner and
/// point-to-plane blocks), point rejection, covariance and the write-up.
#[allow(clippy::too_many_arguments)]
pub(super) fn refine_and_write(
    obs: &Observations,
    kind: LrfKind,
    opts: &LrfOptions,
    cal0: &crate::Calibration,
    poses0: &[Option<Pose>],
    ext0: Pose,
    board_idx: Vec<Vec<usize>>,
    n_cands: Vec<usize>,
    cf_rms: f64,
    mut warnings: Vec<Warning>,
) -> Result<LrfCalibration> {
    let n = obs.views.len();
    let [w, h] = obs.image_size;
    let scale = crate::refine::camera_block::half_diagonal([w, h]);
    let tied = opts.camera.model.center == CenterMode::Tied;
    let mut fixed = scan_fixed(&opts.camera);
    if !opts.joint {
        for f in fixed.iter_mut().take(10) {
            *f = true;
        }
    }
    let use_corners: Vec<bool> = poses0.iter().map(|p| p.is_some()).collect();
    if board_idx.iter().all(|b| b.is_empty()) {
        return Err(Error::NoBoardPoints {
            what: "the board was found in no scan that agrees with the camera",
        });
    }
    let mut idx: Vec<Vec<usize>> = board_idx
        .iter()
        .map(|b| subsample(b, opts.max_points_per_view))
        .collect();
    let sig_c0 = cal0.metrics.sigma_corner_px.max(1e-3);
    let sig_s0 = opts.sigma_scan_mm.unwrap_or((cf_rms).max(0.5));
    let mut cfg = Config {
        kind: opts.camera.model.kind,
        tied,
        scale,
        fixed,
        w_corner: 1.0 / sig_c0,
        w_scan: 1.0 / sig_s0,
        noise: opts.noise,
    };
    let mut s = State::of_parts(
        &cam_slots(&cal0.camera, scale),
        &ext0,
        [0.0, 0.0],
        poses0
            .iter()
            .map(|p| p.map(|p| p.r).unwrap_or_else(Matrix3::identity))
            .collect(),
        poses0
            .iter()
            .map(|p| p.map(|p| p.t).unwrap_or(Vector3::new(0.0, 0.0, 1000.0)))
            .collect(),
    );
    let pts_of = |idx: &[Vec<usize>]| -> Vec<Vec<Vector3<f64>>> {
        (0..n)
            .map(|i| {
                idx[i]
                    .iter()
                    .map(|&k| v3(&obs.views[i].scan_points[k]))
                    .collect()
            })
            .collect()
    };
    let mut n_out = vec![0usize; n];
    let mut iters = 0;
    let mut views_dropped = vec![false; n];
    for pass in 0..6 {
        let p = ScanProblem::new(obs, cfg.clone(), use_corners.clone(), pts_of(&idx));
        let (s1, rep) = minimize(&p, s.clone(), opts.camera.max_iter);
        iters += rep.iterations;
        s = s1;
        // noise re-estimation
        let (mut sc, mut nc, mut nv) = (0.0, 0usize, 0usize);
        let mut all_m = vec![];
        for i in 0..n {
            if use_corners[i] {
                nv += 1;
                for (_, c) in p.corner_residuals(&s, i) {
                    sc += c[0] * c[0] + c[1] * c[1];
                    nc += 2;
                }
            }
            all_m.extend(p.scan_residuals(&s, i).into_iter().map(|x| x.1));
        }
        let n_cam = cfg.fixed[..10].iter().filter(|f| !**f).count();
        let sig_c = (sc / (nc as f64 - 6.0 * nv as f64 - n_cam as f64).max(1.0))
            .sqrt()
            .max(1e-6);
        let n_pts = all_m.len();
        let n_lviews = idx.iter().filter(|x| !x.is_empty()).count();
        let dof_s = (n_pts as f64 - 3.0 * n_lviews as f64 - 6.0).max(1.0);
        let sig_s = opts.sigma_scan_mm.unwrap_or_else(|| {
            (all_m.iter().map(|x| x * x).sum::<f64>() / dof_s)
                .sqrt()
                .max(1e-3)
        });
        let mut changed = ((sig_c * cfg.w_corner) - 1.0).abs() > 0.02
            || ((sig_s * cfg.w_scan) - 1.0).abs() > 0.02;
        cfg.w_corner = 1.0 / sig_c;
        cfg.w_scan = 1.0 / sig_s;
        if opts.camera.reject_outliers && pass < 5 {
            let robust = 1.4826 * median(all_m.iter().map(|x| x.abs()).collect());
            let lim = 4.0 * robust.max(1e-6);
            // view-level: median residual far above the others'
            let meds: Vec<Option<f64>> = (0..n)
                .map(|i| {
                    (!idx[i].is_empty()).then(|| {
                        median(p.scan_residuals(&s, i).iter().map(|x| x.0.abs()).collect())
                    })
                })
                .collect();
            let gm = median(meds.iter().flatten().copied().collect());
            if meds.iter().flatten().count() > 4 {
                if let Some((wi, wm)) = meds
                    .iter()
                    .enumerate()
                    .filter_map(|(i, m)| m.map(|m| (i, m)))
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                {
                    if wm > 6.0 * gm && wm > 3.0 * sig_s {
                        warnings.push(Warning::new(WarningKind::Outlier, Some(&obs.views[wi].name), format!("scan board points lie a median {wm:.1} mm from the board plane ({:.0}x the other views): laser data of this view not used", wm / gm)));
                        idx[wi].clear();
                        views_dropped[wi] = true;
                        changed = true;
                    }
                }
            }
            for i in 0..n {
                if idx[i].is_empty() {
                    continue;
                }
                let r = p.scan_residuals(&s, i);
                let keep: Vec<usize> = idx[i]
                    .iter()
                    .zip(&r)
                    .filter(|(_, x)| x.1.abs() <= lim)
                    .map(|(k, _)| *k)
                    .collect();
                if keep.len() < idx[i].len() {
                    n_out[i] += idx[i].len() - keep.len();
                    idx[i] = keep;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    let p = ScanProblem::new(obs, cfg.clone(), use_corners.clone(), pts_of(&idx));
    let (cov, _, ne, cost) = crate::refine::joint::covariance_at(&p, &s);
    let fixedv = p.fixed();
    let n_res: usize = (0..n).map(|i| if use_corners[i] { 2 * obs.views[i].n_corners() } else { 0 } + idx[i].len()).sum();
    let n_free =
        fixedv.iter().filter(|f| !**f).count() + 6 * use_corners.iter().filter(|u| **u).count();
    let vf = 2.0 * cost / (n_res as f64 - n_free as f64).max(1.0);
    let cov = cov * vf;
    // write-up
    let (rs, ts, c6) = extrinsic_cov(&cov);
    // observability: the directions of the extrinsic the views do not determine
    let lever = median(
        (0..n)
            .flat_map(|i| idx[i].iter().map(move |&k| (i, k)))
            .map(|(i, k)| v3(&obs.views[i].scan_points[k]).norm())
            .collect(),
    );
    let info = observe::extrinsic_information(&ne, &fixedv, I_ER, vf);
    let max_std = observe::max_std_mm(&obs.board);
    let weak = observe::undetermined(
        &info,
        if lever.is_finite() { lever } else { 1000.0 },
        max_std,
    );
    let bad_std = rs.iter().chain(&ts).any(|x| !x.is_finite() || *x <= 0.0);
    let mut undetermined = vec![];
    if !weak.is_empty() || bad_std {
        let mut names = observe::names(&weak);
        if names.is_empty() {
            names.push("the extrinsic's std (its covariance could not be computed)".into());
        }
        let normals: Vec<Vector3<f64>> = (0..n)
            .filter(|&i| !idx[i].is_empty())
            .map(|i| s.rot[i].column(2).into_owned())
            .collect();
        let n_lv = normals.len();
        let params = format!("extrinsic: {}", names.join("; "));
        let cause = format!(
            "the point-to-plane distances of the {n_lv} views with board points do not change along {} (std > {:.0} mm, half the pattern's diagonal, at the {:.0} mm board distance){}",
            if names.len() > 1 { "these directions" } else { "this direction" },
            max_std,
            lever,
            if kind == LrfKind::TwoD { "; a 2-D scan line on a plane constrains only the in-plane position" } else { "" }
        );
        let fix = observe::fix_hint(&normals);
        if !opts.allow_degenerate {
            return Err(Error::Undetermined { params, cause, fix });
        }
        warnings.push(Warning::new(
            WarningKind::Degenerate,
            None,
            format!(
                "degenerate (--allow-degenerate): not determined: {params}; {cause}. Fix: {fix}"
            ),
        ));
        undetermined = names;
    }
    observability(obs, &s, &idx, &c6, kind, &mut warnings);
    // the rings that should have crossed each board at the calibrated geometry (3-D)
    let ext_final = s.extrinsic();
    let crossings: Vec<Option<Vec<coverage::RingCrossing>>> = (0..n)
        .map(|i| {
            if kind != LrfKind::ThreeD || !use_corners[i] || obs.views[i].scan_points.is_empty() {
                return None;
            }
            let pose = Pose {
                r: s.rot[i],
                t: s.trans[i],
            };
            let c = coverage::ring_crossings(
                &obs.views[i].scan_points,
                &idx[i],
                &pose,
                &ext_final,
                &obs.board,
                opts.edge_guard_mm,
            );
            (!c.is_empty()).then_some(c)
        })
        .collect();
    let mut views = Vec::with_capacity(n);
    let (mut all_f, mut c2, mut nc) = (vec![], 0.0, 0usize);
    let mut ranges = vec![];
    for i in 0..n {
        let v = &obs.views[i];
        let cr = if use_corners[i] {
            p.corner_residuals(&s, i)
        } else {
            vec![]
        };
        let d2: Vec<f64> = cr.iter().map(|(_, c)| c[0] * c[0] + c[1] * c[1]).collect();
        c2 += d2.iter().sum::<f64>();
        nc += d2.len();
        let f: Vec<f64> = p.scan_residuals(&s, i).iter().map(|x| x.0).collect();
        all_f.extend(f.iter().copied());
        ranges.extend(idx[i].iter().map(|&k| v3(&v.scan_points[k]).norm()));
        views.push(LrfViewResult {
            base: ViewBase {
                name: v.name.clone(),
                used: use_corners[i],
                laser_used: !idx[i].is_empty(),
                reason: warnings
                    .iter()
                    .rev()
                    .find(|w| w.view.as_deref() == Some(&v.name))
                    .map(|w| w.message.clone()),
                n_corners: v.n_corners(),
                corner_rms_px: (!d2.is_empty())
                    .then(|| (d2.iter().sum::<f64>() / d2.len() as f64).sqrt()),
                pose: use_corners[i].then(|| {
                    (&Pose {
                        r: s.rot[i],
                        t: s.trans[i],
                    })
                        .into()
                }),
            },
            n_scan_points: v.scan_points.len(),
            n_candidates: n_cands[i],
            n_board_points: board_idx[i].len(),
            n_rings: if kind == LrfKind::ThreeD && !idx[i].is_empty() {
                segment::rings(&v.scan_points).map(|r| {
                    let mut c = std::collections::HashMap::new();
                    for &k in &idx[i] {
                        *c.entry(r[k]).or_insert(0usize) += 1;
                    }
                    c.values().filter(|&&x| x >= 3).count()
                })
            } else {
                None
            },
            rings_expected: crossings[i].as_ref().map(|c| {
                c.iter()
                    .filter(|r| r.expected_points >= coverage::MIN_RING_POINTS)
                    .count()
            }),
            rings_missed: crossings[i]
                .as_ref()
                .map(|c| c.iter().filter(|r| r.missed()).cloned().collect())
                .unwrap_or_default(),
            n_outliers: n_out[i],
            point_plane_median_mm: (!f.is_empty())
                .then(|| median(f.iter().map(|x| x.abs()).collect())),
            point_plane_rms_mm: (!f.is_empty())
                .then(|| (f.iter().map(|x| x * x).sum::<f64>() / f.len() as f64).sqrt()),
            board_point_indices: idx[i].clone(),
        });
    }
    let _ = views_dropped;
    let camera = camera_result(&s.cam(), cfg.kind, tied, scale, obs.image_size);
    let mcfg = model_cfg(&opts.camera, scale);
    let unc = uncertainty_of(&cov17(&cov), &mcfg, vf);
    let (r, et) = (s.orient, s.et());
    let dir = r.column(2).into_owned();
    let base = LaserResult {
        kind: kind.into(),
        visible: false,
        origin: [et.x, et.y, et.z],
        direction: [dir.x, dir.y, dir.z],
        rotation: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
        translation: [et.x, et.y, et.z],
        range_model: opts.camera.range_model,
        range_scale: 1.0 + s.range()[0],
        range_offset_mm: s.range()[1],
        range_span_mm: crate::metrics::span(ranges.iter().copied()),
    };
    let metrics = LrfMetrics {
        reprojection_rms_px: (c2 / nc.max(1) as f64).sqrt(),
        point_plane_median_mm: median(all_f.iter().map(|x| x.abs()).collect()),
        point_plane_rms_mm: (all_f.iter().map(|x| x * x).sum::<f64>() / all_f.len().max(1) as f64)
            .sqrt(),
        sigma_corner_px: 1.0 / cfg.w_corner,
        sigma_scan_mm: 1.0 / cfg.w_scan,
        iterations: iters,
        n_board_points: all_f.len(),
        n_outlier_points: n_out.iter().sum(),
        closed_form_rms_mm: cf_rms,
    };
    // routine notes (the camera-only stage's and any of the scanner path's) counted per kind,
    // as in the 1-D result; the warnings keep what changes the result
    let mut routine = cal0.routine.clone();
    crate::error::merge_routine(&mut routine, crate::error::routine_notes(&warnings));
    warnings.retain(|w| !w.is_routine());
    Ok(LrfCalibration {
        format_version: FORMAT_VERSION,
        status: if undetermined.is_empty() {
            status_ok()
        } else {
            "degenerate".into()
        },
        camera,
        laser: LrfLaser {
            base,
            rotation_std_deg: rs,
            translation_std_mm: ts,
            covariance: c6,
        },
        metrics,
        uncertainty: unc,
        views,
        warnings,
        routine,
        board: obs.board,
        covariance: crate::calib::matrix_rows(&cov),
        extra: ScanExtra {
            undetermined,
            camera_only: cal0.camera.clone(),
            camera_only_uncertainty: cal0.uncertainty.clone(),
        },
    })
}
