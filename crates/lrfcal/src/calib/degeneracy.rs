//! Degeneracy checks: undetermined parameters, Cramer-Rao bounds, observability warnings.

use super::*;

/// The estimated parameters whose std is not finite or beyond a sane bound: focal length std
/// above 25 % of it, principal point std above the image's larger side, beam origin std above
/// 1 m, direction std above 20 degrees, range scale std above 0.5. `None` when all are
/// determined.
pub(super) fn undetermined_params(cal: &Calibration, sol: &Solution) -> Option<Error> {
    let fixed = &sol.cfg.fixed;
    let cov = &cal.covariance;
    // a NaN variance is "not computable", never a std of 0 (`NaN.max(0.0)` is 0)
    let sd = |k: usize| cov[k][k].sqrt();
    let finite = |k: usize| cov[k][k].is_finite() && cov[k][k] >= 0.0;
    let f = cal.camera.fx.abs().max(1.0);
    let side = cal.camera.image_size[0].max(cal.camera.image_size[1]) as f64;
    let singular = cov.iter().flatten().any(|x| !x.is_finite());
    let mut bad = Vec::new();
    let mut check = |k: usize, limit: f64, name: &str, unit: &str| {
        if fixed[k] {
            return;
        }
        if !finite(k) {
            bad.push(format!("{name} (std not computable)"));
        } else if sd(k) > limit {
            bad.push(format!(
                "{name} (std {:.3e} {unit}, limit {limit:.3e})",
                sd(k)
            ));
        }
    };
    check(I_FU, 0.25 * f, "fx", "px");
    check(I_FV, 0.25 * f, "fy", "px");
    check(I_U0, side, "cx", "px");
    check(I_V0, side, "cy", "px");
    if cal.laser.is_some() {
        for (k, n) in [
            (I_O, "origin x"),
            (I_O + 1, "origin y"),
            (I_O + 2, "origin z"),
        ] {
            check(k, 1000.0, n, "mm");
        }
        check(I_RS, 0.5, "range scale", "");
        let dv = cov[I_DIR][I_DIR] + cov[I_DIR + 1][I_DIR + 1];
        if !fixed[I_DIR] {
            if !dv.is_finite() {
                bad.push("beam direction (std not computable)".into());
            } else if dv.max(0.0).sqrt().to_degrees() > 20.0 {
                bad.push(format!(
                    "beam direction (std {:.3e} deg, limit 20)",
                    dv.max(0.0).sqrt().to_degrees()
                ));
            }
        }
    }
    if singular && bad.is_empty() {
        bad.push("some parameter (std not computable)".into());
    }
    if bad.is_empty() {
        return None;
    }
    // why: a singular normal matrix at the solution, and what the laser data in use can carry
    let n_range = (0..sol.usage.range.len())
        .filter(|&i| sol.usage.range[i] && sol.usage.corners[i])
        .count();
    let n_spot = (0..sol.usage.spot.len())
        .filter(|&i| sol.usage.spot[i] && sol.usage.corners[i])
        .count();
    let n_given = cal.views.iter().filter(|v| v.range_mm.is_some()).count();
    let beam_free = cal.laser.is_some() && !fixed[I_O];
    let cause = if singular {
        let mut c = "the normal equations at the solution are singular, so no covariance exists"
            .to_string();
        if beam_free && n_spot < 2 && n_range < 5 {
            c += &format!(
                ": only {n_range} of the {n_given} ranges are in use (the rest set aside as outliers) and no visible spots; an invisible beam's 5 parameters need at least 5"
            );
        } else {
            c += ": the views do not determine every parameter (identical or nearly parallel boards, or too few views)";
        }
        c
    } else {
        "the views do not determine them (identical or nearly parallel boards, or too few views)"
            .to_string()
    };
    Some(Error::Undetermined {
        params: bad.join(", "),
        cause,
        fix: "take views with the board tilted 20-45 degrees about different axes and at several distances".into(),
    })
}

/// The formal covariance checked against the data: where the per-view sandwich covariance
/// (HC2, [`crate::refine::influence`]: what the views' own residuals say, the first-order
/// case-resampling variance) exceeds the model's `sigma^2 (J^T J)^-1` by more than its own
/// sampling spread allows (`HC2_kk / Cov_kk` above the 1 % point of chi-square(nu_k) / nu_k,
/// `nu_k` the views carrying parameter k), the noise model is wrong for that parameter (noise
/// that differs between views, errors correlated within a view: board flex, corner bias, a lens
/// the model does not quite fit). Those rows and columns are scaled up to the sandwich
/// (`Cov_ij f_i f_j`, `f_k = sqrt(HC2_kk / Cov_kk)`, correlations kept) and a warning names them
/// with their factors. Needs at least 10 views in use (fewer cannot estimate a sandwich).
pub(super) fn inflate_to_sandwich(obs: &Observations, sol: &Solution, cal: &mut Calibration) {
    use crate::refine::robust::f_crit;
    let n_views = sol.usage.corners.iter().filter(|u| **u).count();
    if n_views < 10 {
        return;
    }
    let p = JointProblem::new(obs, sol.cfg.clone(), sol.usage.clone());
    let Some(sw) = crate::refine::influence::view_sandwich(&p, &sol.state) else {
        return;
    };
    let cov = &cal.covariance;
    if cov.iter().flatten().any(|x| !x.is_finite()) {
        return;
    }
    let mut f = [1.0; NG];
    let mut named = Vec::new();
    for k in 0..NG {
        let (c, h, nu) = (cov[k][k], sw.hc2[(k, k)], sw.dof[k]);
        if sol.cfg.fixed[k] || c <= 0.0 || !h.is_finite() || nu.is_nan() || nu < 1.0 {
            continue;
        }
        let ratio = h / c;
        if ratio > f_crit(1e-2, nu, f64::INFINITY) {
            f[k] = ratio.sqrt();
            named.push(format!("{} x{:.1}", param_label(k, sol.cfg.kind), f[k]));
        }
    }
    if named.is_empty() {
        return;
    }
    let new = DMatrix::from_fn(NG, NG, |i, j| cov[i][j] * f[i] * f[j]);
    cal.covariance = (0..NG)
        .map(|i| (0..NG).map(|j| new[(i, j)]).collect())
        .collect();
    let vf = cal.uncertainty.variance_factor;
    cal.uncertainty = uncertainty_of(&new, &sol.cfg, vf);
    cal.warnings.push(Warning::global(format!(
        "the views' residuals spread more than the noise model says (per-view sandwich covariance beyond the model's at 1 %): the std of {} is scaled up to it (noise that differs between views, or errors correlated within a view: board flex, corner bias, lens model misfit)",
        named.join(", ")
    )).of_kind(WarningKind::Degenerate));
}

/// The Cramer-Rao bound of this model for simulated data: the covariance of the ML estimate at the
/// true parameters with the true noise levels (same Jacobian code as the refinement), as standard
/// deviations. Every view with a spot (and a range) contributes, as in the simulation.
pub fn cramer_rao(
    obs: &Observations,
    truth: &crate::sim::Truth,
    noise: &crate::sim::Noise,
    opts: &Options,
) -> Option<(Uncertainty, DMatrix<f64>)> {
    cramer_rao_with(obs, truth, noise, opts, None)
}

/// [`cramer_rao`], also writing each range's leverage `h_ii` into `leverage_out`.
fn cramer_rao_with(
    obs: &Observations,
    truth: &crate::sim::Truth,
    noise: &crate::sim::Noise,
    opts: &Options,
    leverage_out: Option<&mut Vec<Option<f64>>>,
) -> Option<(Uncertainty, DMatrix<f64>)> {
    let n = obs.views.len();
    let [w, h] = obs.image_size;
    let scale = crate::refine::camera_block::half_diagonal([w, h]);
    let tied = opts.model.center == CenterMode::Tied;
    let g = globals_of(&truth.camera, &truth.beam, scale);
    let poses: Vec<Pose> = truth.poses.iter().map(Pose::from).collect();
    let state = State {
        g,
        orient: truth.beam.direction,
        rot: poses.iter().map(|p| p.r).collect(),
        trans: poses.iter().map(|p| p.t).collect(),
    };
    let mut fixed = model_fixed(&opts.model);
    fixed[I_RS] = matches!(opts.range_model, RangeModel::None | RangeModel::Offset);
    fixed[I_RB] = matches!(opts.range_model, RangeModel::None | RangeModel::Scale);
    let cfg = Config {
        kind: opts.model.kind,
        tied,
        scale,
        fixed,
        w_corner: 1.0 / noise.corner_px.max(1e-9),
        w_spot: 1.0 / noise.spot_px.max(1e-9),
        w_range: 1.0 / noise.range_mm.max(1e-9),
        view_corner_w: Vec::new(),
        huber: None,
    };
    let usage = Usage {
        corners: vec![true; n],
        spot: obs.views.iter().map(|v| v.laser_px.is_some()).collect(),
        range: obs.views.iter().map(|v| v.range_mm.is_some()).collect(),
    };
    let p = JointProblem::new(obs, cfg.clone(), usage);
    let mut ne = Normal::zeros(NG, n);
    p.linearize(&state, &mut ne);
    ne.fix(&fixed);
    let (cov, _) = covariance(&ne, &fixed)?;
    if let Some(out) = leverage_out {
        let spot_all: Vec<bool> = p.usage.spot.clone();
        let range_all: Vec<bool> = p.usage.range.clone();
        if let Some(hat) = crate::refine::robust::laser_hat(&p, &state, &spot_all, &range_all) {
            *out = hat.range.iter().map(|r| r.map(|x| x.1)).collect();
        }
    }
    Some((uncertainty_of(&cov, &cfg, 1.0), cov))
}

/// The standard deviation (mm) of each range's prediction from all the other data at the
/// truth with the true noise: `sigma_r / sqrt(1 - h_ii)`, `h_ii` the range's leverage in the
/// Cramer-Rao fit ([`cramer_rao`]). A gross error is detectable at the rate alpha = 0.1 %
/// (two-sided) with 80 % power when it exceeds Baarda's minimal detectable bias
/// `(3.29 + 0.84) = 4.13` times this (Baarda 1968; `None`: the view has no range, or the
/// normal equations are singular).
pub fn range_prediction_std(
    obs: &Observations,
    truth: &crate::sim::Truth,
    noise: &crate::sim::Noise,
    opts: &Options,
) -> Vec<Option<f64>> {
    let mut lev = vec![None; obs.views.len()];
    if cramer_rao_with(obs, truth, noise, opts, Some(&mut lev)).is_none() {
        return vec![None; obs.views.len()];
    }
    lev.iter()
        .map(|h| {
            h.filter(|h| *h < 1.0)
                .map(|h| noise.range_mm / (1.0 - h).sqrt())
        })
        .collect()
}

/// Degeneracy read off the refined covariance (not thresholds on the inputs): a parameter whose
/// standard deviation is a large fraction of its range is unobserved by these views.
pub(super) fn degeneracy_warnings(
    cov: &DMatrix<f64>,
    camera: &Camera,
    image_size: [u32; 2],
    laser: Option<&LaserResult>,
    warnings: &mut Vec<Warning>,
) {
    if cov.iter().any(|x| !x.is_finite()) {
        warnings.push(Warning::global(
            "degenerate: the normal equations are singular, some parameter is not determined by these views; vary the board tilt and distance".into(),
        ).of_kind(WarningKind::Degenerate));
        return;
    }
    let sd = |k: usize| cov[(k, k)].max(0.0).sqrt();
    let f = camera.intrinsics.fu;
    if sd(I_FU) / f > 0.05 || sd(I_FV) / f > 0.05 {
        warnings.push(Warning::global(format!(
            "degenerate: focal length unobserved (std {:.1} px = {:.1}%): boards nearly parallel to each other; tilt the board 20-45 degrees about different axes",
            sd(I_FU),
            100.0 * sd(I_FU) / f
        )).of_kind(WarningKind::Degenerate));
    }
    let w = image_size[0].max(image_size[1]) as f64;
    if sd(I_U0) > 0.02 * w || sd(I_V0) > 0.02 * w {
        warnings.push(Warning::global(format!(
            "degenerate: principal point poorly observed (std {:.1}, {:.1} px): boards nearly parallel to each other; tilt the board about both image axes",
            sd(I_U0),
            sd(I_V0)
        )).of_kind(WarningKind::Degenerate));
    }
    if let Some(l) = laser {
        let d = Vector3::from(l.direction);
        let so = cov.fixed_view::<3, 3>(I_O, I_O).into_owned();
        let along = (d.transpose() * so * d)[(0, 0)].max(0.0).sqrt();
        let dir = (cov[(I_DIR, I_DIR)].max(0.0) + cov[(I_DIR + 1, I_DIR + 1)].max(0.0))
            .sqrt()
            .to_degrees();
        if dir > 5.0 {
            warnings.push(Warning::global(format!(
                "degenerate: beam direction unobserved (std {dir:.1} deg): the spots are too close together; place the board at several distances along the beam"
            )).of_kind(WarningKind::Degenerate));
        }
        if along > 50.0 {
            warnings.push(Warning::global(format!(
                "degenerate: beam origin along the beam unobserved (std {along:.0} mm): vary the board distance between views"
            )).of_kind(WarningKind::Degenerate));
        }
    }
}
