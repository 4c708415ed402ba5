//! From the refined state to the [`Calibration`]: metrics, covariance, uncertainty.

use super::*;

pub(super) fn write_up(
    obs: &Observations,
    sol: &Solution,
    lin: &LinearEstimate,
    opts: &Options,
    visible: bool,
    mut warnings: Vec<Warning>,
) -> Calibration {
    let p = JointProblem::new(obs, sol.cfg.clone(), sol.usage.clone());
    let s = &sol.state;
    let cfg = &sol.cfg;
    let camera = camera_of(s, cfg.kind, cfg.tied, cfg.scale);
    let dof = (sol.n_residuals as f64 - sol.n_free as f64).max(1.0);
    let vf = 2.0 * sol.cost / dof;
    let cov = &sol.cov * vf;
    let mut views = Vec::with_capacity(obs.views.len());
    let (mut sum_d, mut sum_d2, mut n_c) = (0.0, 0.0, 0usize);
    let (mut e_dr_sum, mut sp2, mut nsp, mut rr2, mut nrr) = (0.0, 0.0, 0usize, 0.0, 0usize);
    for (i, v) in obs.views.iter().enumerate() {
        let r = p.raw_residuals(s, i);
        let used = sol.usage.corners[i];
        let mut vr = ViewResult {
            base: ViewBase {
                name: v.name.clone(),
                used,
                laser_used: sol.usage.spot[i] || sol.usage.range[i],
                reason: None,
                n_corners: v.n_corners(),
                corner_rms_px: None,
                pose: None,
            },
            spot_used: sol.usage.spot[i],
            range_used: sol.usage.range[i],
            spot_residual_px: None,
            range_residual_mm: None,
            range_mm: v.range_mm,
            spot_test: sol.tests.get(i).and_then(|t| t[0].clone()),
            range_test: sol.tests.get(i).and_then(|t| t[1].clone()),
            residuals: vec![],
        };
        if used {
            let d2: Vec<f64> = r
                .corners
                .iter()
                .map(|(_, c)| c[0] * c[0] + c[1] * c[1])
                .collect();
            vr.corner_rms_px = Some((d2.iter().sum::<f64>() / d2.len().max(1) as f64).sqrt());
            for d in &d2 {
                sum_d += d.sqrt();
                sum_d2 += d;
                e_dr_sum += d.sqrt();
            }
            n_c += d2.len();
            vr.residuals = r
                .corners
                .iter()
                .map(|(j, c)| [*j as f64, c[0], c[1]])
                .collect();
            vr.pose = Some(
                (&Pose {
                    r: s.rot[i],
                    t: s.trans[i],
                })
                    .into(),
            );
            if let Some(sp) = r.spot.filter(|_| visible) {
                let d = (sp[0] * sp[0] + sp[1] * sp[1]).sqrt();
                vr.spot_residual_px = Some(d);
                if sol.usage.spot[i] {
                    e_dr_sum += opts.gamma * d;
                    sp2 += d * d;
                    nsp += 1;
                }
            }
            if lin.beam.is_some() {
                vr.range_residual_mm = r.range;
                if let (true, Some(x)) = (sol.usage.range[i], r.range) {
                    rr2 += x * x;
                    nrr += 1;
                }
            }
        }
        vr.reason = warnings
            .iter()
            .rev()
            .find(|w| w.view.as_deref() == Some(&v.name))
            .map(|w| w.message.clone());
        views.push(vr);
    }
    let metrics = Metrics {
        reprojection_rms_px: (sum_d2 / n_c.max(1) as f64).sqrt(),
        e_rp: sum_d / n_c.max(1) as f64,
        e_dr: e_dr_sum / n_c.max(1) as f64,
        spot_rms_px: (nsp > 0).then(|| (sp2 / nsp as f64).sqrt()),
        range_rms_mm: (nrr > 0).then(|| (rr2 / nrr as f64).sqrt()),
        sigma_corner_px: 1.0 / cfg.w_corner,
        sigma_spot_px: 1.0 / cfg.w_spot,
        sigma_range_mm: 1.0 / cfg.w_range,
        iterations: sol.iterations,
        cost: opts.cost,
        noise: sol.noise.clone(),
    };
    let unc = uncertainty_of(&cov, cfg, vf);
    if matches!(camera.distortion, Distortion::Division(_)) && !cfg.tied {
        let worst = unc.corr_center_principal[0]
            .abs()
            .max(unc.corr_center_principal[1].abs());
        if worst > 0.95 {
            warnings.push(Warning::global(format!(
                "distortion centre and principal point are {:.0}% correlated: the data barely separate them (std u0 {:.1} px, du {:.1} px); add views with the board near the image corners, or tie the distortion centre to the principal point",
                worst * 100.0, unc.cx, unc.distortion_center[0]
            )).of_kind(WarningKind::Degenerate));
        }
    }
    let cam_res = CameraResult::of_camera(&camera, obs.image_size);
    let laser = lin.beam.map(|_| {
        let beam = Beam::new(Vector3::new(s.g[I_O], s.g[I_O + 1], s.g[I_O + 2]), s.orient);
        let r = beam.rotation();
        let used: Vec<f64> = obs
            .views
            .iter()
            .enumerate()
            .filter(|(i, _)| sol.usage.range[*i])
            .filter_map(|(_, v)| v.range_mm)
            .collect();
        let span = crate::metrics::span(used.iter().copied());
        LaserResult {
            kind: crate::laser::LaserKind::OneD,
            visible,
            origin: [beam.origin.x, beam.origin.y, beam.origin.z],
            direction: [beam.direction.x, beam.direction.y, beam.direction.z],
            rotation: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
            translation: [beam.origin.x, beam.origin.y, beam.origin.z],
            range_model: match (cfg.fixed[I_RS], cfg.fixed[I_RB]) {
                (true, true) => RangeModel::None,
                (true, false) => RangeModel::Offset,
                (false, true) => RangeModel::Scale,
                (false, false) => RangeModel::OffsetScale,
            },
            range_scale: 1.0 + s.g[I_RS],
            range_offset_mm: s.g[I_RB],
            range_span_mm: span,
        }
    });
    degeneracy_warnings(&cov, &camera, obs.image_size, laser.as_ref(), &mut warnings);
    let used_views = sol.usage.corners.iter().filter(|u| **u).count();
    if used_views < 3 {
        warnings.push(
            Warning::global(format!(
                "only {used_views} views survived: the result is not trustworthy"
            ))
            .of_kind(WarningKind::Degenerate),
        );
    }
    let routine = crate::error::routine_notes(&warnings);
    warnings.retain(|w| !w.is_routine());
    Calibration {
        format_version: FORMAT_VERSION,
        status: status_ok(),
        camera: cam_res,
        laser,
        metrics,
        uncertainty: unc,
        views,
        warnings,
        routine,
        board: obs.board,
        covariance: matrix_rows(&cov),
        extra: BeamExtra {
            covariance_scale: cfg.scale,
        },
    }
}

/// Standard deviations and correlations from a covariance of the global parameters.
pub fn uncertainty_of(cov: &DMatrix<f64>, cfg: &Config, variance_factor: f64) -> Uncertainty {
    let sd = |k: usize| cov[(k, k)].max(0.0).sqrt();
    let corr = |a: usize, b: usize| {
        let d = (cov[(a, a)] * cov[(b, b)]).sqrt();
        if d > 0.0 {
            cov[(a, b)] / d
        } else {
            0.0
        }
    };
    let sc2 = cfg.scale * cfg.scale;
    let mut unc = Uncertainty {
        fx: sd(I_FU),
        fy: sd(I_FV),
        skew: sd(I_SKEW),
        cx: sd(I_U0),
        cy: sd(I_V0),
        origin_mm: [sd(I_O), sd(I_O + 1), sd(I_O + 2)],
        direction_deg: (cov[(I_DIR, I_DIR)].max(0.0) + cov[(I_DIR + 1, I_DIR + 1)].max(0.0))
            .sqrt()
            .to_degrees(),
        range_scale: sd(I_RS),
        range_offset_mm: sd(I_RB),
        variance_factor,
        ..Default::default()
    };
    match cfg.kind {
        ModelKind::Division => {
            unc.lambda = [sd(I_C) / sc2, sd(I_C + 1) / (sc2 * sc2)];
            if cfg.tied {
                unc.distortion_center = [unc.cx, unc.cy];
                unc.corr_center_principal = [1.0, 1.0];
            } else {
                unc.distortion_center = [sd(I_C + 2), sd(I_C + 3)];
                unc.corr_center_principal = [corr(I_C + 2, I_U0), corr(I_C + 3, I_V0)];
            }
        }
        ModelKind::Brown => {
            unc.brown = [sd(I_C), sd(I_C + 1), sd(I_C + 2), sd(I_C + 3), sd(I_C + 4)]
        }
    }
    unc
}
