//! Entry points: [`calibrate`] and its centre fallback; one attempt runs sanitize -> linear
//! estimate -> refinement loop -> write-up.

use super::*;

/// Calibrate from observations.
pub fn calibrate(obs_in: &Observations, opts: &Options) -> Result<Calibration> {
    with_centre_fallback(obs_in, opts).map(|r| r.0)
}

/// [`calibrate`], plus the per-view sandwich covariance of the refined solution
/// ([`crate::refine::influence`]; `None` when it cannot be formed). The view bootstrap uses its
/// leverage correction.
pub fn calibrate_with_sandwich(
    obs_in: &Observations,
    opts: &Options,
) -> Result<(Calibration, Option<crate::refine::influence::Sandwich>)> {
    let (cal, obs, sol) = with_centre_fallback(obs_in, opts)?;
    let p = JointProblem::new(&obs, sol.cfg.clone(), sol.usage.clone());
    let sw = crate::refine::influence::view_sandwich(&p, &sol.state);
    Ok((cal, sw))
}

/// A free distortion centre that the refined covariance cannot place (distortion too weak,
/// [`crate::checks::distortion_centre`]) is meaningless and drags the distortion field with it:
/// fall back to the centre tied to the principal point, and say so.
pub(super) fn with_centre_fallback(
    obs_in: &Observations,
    opts: &Options,
) -> Result<(Calibration, Observations, Solution)> {
    let (cal, obs, sol, und) = centre_fallback_inner(obs_in, opts)?;
    let Some(e) = und else {
        return Ok((cal, obs, sol));
    };
    if !opts.allow_degenerate {
        return Err(e);
    }
    let mut cal = cal;
    cal.status = "degenerate".into();
    cal.warnings.push(
        Warning::global(format!("--allow-degenerate: written although {e}"))
            .of_kind(WarningKind::Degenerate),
    );
    Ok((cal, obs, sol))
}

/// [`with_centre_fallback`] before the verdict on undetermined parameters (a free centre that
/// leaves the principal point undetermined also falls back to the tied centre).
pub(super) type Attempt = (Calibration, Observations, Solution, Option<Error>);

pub(super) fn centre_fallback_inner(obs_in: &Observations, opts: &Options) -> Result<Attempt> {
    let (cal, obs, sol, und) = calibrate_once(obs_in, opts)?;
    let free = opts.model.kind == ModelKind::Division && opts.model.center == CenterMode::Free;
    if !free || opts.linear_only {
        return Ok((cal, obs, sol, und));
    }
    let why = crate::checks::distortion_centre(&cal).or_else(|| {
        und.as_ref()
            .filter(|_| cal.laser.is_some() || opts.camera_only)
            .map(|e| format!("with the distortion centre free, {e}"))
    });
    let Some(why) = why else {
        return Ok((cal, obs, sol, und));
    };
    let tied = Options {
        model: ModelOptions {
            center: CenterMode::Tied,
            ..opts.model
        },
        ..opts.clone()
    };
    if let Ok((mut t, o, s, u)) = calibrate_once(obs_in, &tied) {
        t.warnings.push(
            Warning::global(format!(
                "{why}. Fell back: this result has the centre tied to the principal point"
            ))
            .of_kind(WarningKind::Fallback),
        );
        return Ok((t, o, s, u));
    }
    let mut cal = cal;
    cal.warnings
        .push(Warning::global(why).of_kind(WarningKind::Degenerate));
    Ok((cal, obs, sol, und))
}

/// Whether the refined fit contradicts the ranges: fewer than half of the readings used, or
/// their RMS residual above 5 times the range noise.
pub(super) fn ranges_misfit(cal: &Calibration) -> bool {
    let given = cal.views.iter().filter(|v| v.range_mm.is_some()).count();
    let used = cal.views.iter().filter(|v| v.range_used).count();
    let rms_bad = cal
        .metrics
        .range_rms_mm
        .is_some_and(|r| r > 5.0 * cal.metrics.sigma_range_mm);
    given >= 3 && (2 * used < given || rms_bad)
}

/// [`calibrate`] with the options as given (no fallback); also the sanitised observations and
/// the refined solution the result was written from.
pub(super) fn calibrate_once(obs_in: &Observations, opts: &Options) -> Result<Attempt> {
    let (mut obs, mut warnings) = sanitize(obs_in)?;
    if opts.camera_only {
        for v in &mut obs.views {
            v.laser_px = None;
            v.laser_px_cov = None;
            v.range_mm = None;
        }
    }
    match opts.laser {
        LaserMode::Auto => auto_invisible(&mut obs, &mut warnings),
        // spot pixels must not reach the linear stage either (it would fit the beam to them)
        LaserMode::Invisible => obs.views.iter_mut().for_each(|v| v.laser_px = None),
        LaserMode::Visible => {}
    }
    // RANSAC threshold: fixed when given, else derived from the data with a floor of 3.29x the
    // prior range noise (negative = derived, see init::laser::beam_from_planes_ransac)
    let ransac = if opts.ransac_threshold_mm > 0.0 {
        opts.ransac_threshold_mm
    } else {
        -3.29 * opts.sigma_range_mm
    };
    let lin = linear_estimate_with_noise(&obs, &opts.model, ransac, opts.sigma_range_mm)?;
    warnings.extend(lin.warnings.iter().cloned());
    // Ranges in a wrong unit (metres written as mm) bend the joint fit into a confident wrong
    // answer. The linear stage's laser points do not depend on the range values, so their
    // spacing against the readings' spacing names the unit before the ranges are used; only a
    // recognised unit is reported here (a degenerate linear stage can give any other ratio).
    let unit = crate::checks::range_ratio(&obs, &lin.camera, &lin.poses, lin.beam.as_ref())
        .and_then(crate::checks::unit_message)
        .filter(|(_, known)| *known);
    if let Some((w, _)) = &unit {
        warnings.push(Warning::global(w.clone()).of_kind(WarningKind::RangeModel));
    }
    let n = obs.views.len();
    let [w, h] = obs.image_size;
    let scale = crate::refine::camera_block::half_diagonal([w, h]);
    let n_spots = (0..n)
        .filter(|&i| lin.poses[i].is_some() && obs.views[i].laser_px.is_some())
        .count();
    let visible = match opts.laser {
        LaserMode::Auto => n_spots >= 2,
        LaserMode::Visible => {
            if n_spots < 2 {
                return Err(Error::TooFewSpots { spots: n_spots });
            }
            true
        }
        LaserMode::Invisible => false,
    };
    let has_beam = lin.beam.is_some();
    let tied = opts.model.center == CenterMode::Tied;
    let mut fixed = model_fixed(&opts.model);
    let mut undetermined: Option<Error> = None;
    if !has_beam {
        for f in fixed.iter_mut().skip(I_O) {
            *f = true;
        }
        if opts.camera_only {
            warnings.push(
                Warning::global(
                    "--camera-only: laser data left out, camera calibration only".into(),
                )
                .of_kind(WarningKind::Outlier),
            );
        } else {
            let ranges = obs.views.iter().filter(|v| v.range_mm.is_some()).count();
            let cause = if ranges == 0 {
                "no view has a range reading, so the beam cannot be placed".to_string()
            } else {
                lin.warnings
                    .iter()
                    .rev()
                    .find(|w| {
                        w.view.is_none()
                            && (w.message.contains("beam") || w.message.contains("range"))
                    })
                    .map(|w| w.message.clone())
                    .unwrap_or_else(|| {
                        format!("no beam could be estimated from the {ranges} range readings")
                    })
            };
            undetermined = Some(Error::Undetermined {
                params: "laser beam origin and direction".into(),
                cause,
                fix: "give a range for every view (ranges.csv / range_mm), or pass --camera-only to calibrate the camera alone".into(),
            });
            warnings.push(
                Warning::global(
                    "laser not calibrated: no beam could be estimated from the data".into(),
                )
                .of_kind(WarningKind::Fallback),
            );
        }
    }
    // For a 1-D LRF the origin O is the range-zero point: moving it along the beam changes every
    // range exactly like a zero-point offset, so an offset term is not identifiable. It is folded
    // into the origin (the LRF's zero point is O), and said so.
    // --range-model auto: start without range terms, the refinement decides (before outliers)
    let range_model = match opts.range_model {
        RangeModel::None if opts.range_model_auto && !opts.linear_only => RangeModel::None,
        RangeModel::Offset | RangeModel::OffsetScale if has_beam => {
            warnings.push(Warning::global(
                "range offset not identifiable for a 1-D LRF: it is the beam origin's position along the beam (the origin is the LRF's zero point); fitting without a separate offset".into(),
            ).of_kind(WarningKind::RangeModel));
            effective_range_model(opts.range_model, true)
        }
        m => m,
    };
    let (fix_s, fix_b) = match range_model {
        RangeModel::None => (true, true),
        RangeModel::Offset => (true, false),
        RangeModel::Scale => (false, true),
        RangeModel::OffsetScale => (false, false),
    };
    fixed[I_RS] |= fix_s;
    fixed[I_RB] |= fix_b;
    if has_beam && !fix_s {
        warnings.push(Warning::global(
            "a range scale and the board's square size are not separable (scaling the scene changes no image): the scale is relative to the board's stated square size".into(),
        ).of_kind(WarningKind::RangeModel));
    }
    let usage = Usage {
        corners: lin.poses.iter().map(|p| p.is_some()).collect(),
        spot: (0..n)
            // --keep-outliers: the linear stage's suspects go back in (it still used a robust fit)
            .map(|i| {
                has_beam
                    && visible
                    && (lin.spot_inlier[i]
                        || (!opts.reject_outliers
                            && obs.views[i].laser_px.is_some()
                            && lin.poses[i].is_some()))
            })
            .collect(),
        range: (0..n)
            .map(|i| {
                has_beam
                    && (lin.range_inlier[i] || !opts.reject_outliers)
                    && lin.poses[i].is_some()
                    && obs.views[i].range_mm.is_some()
            })
            .collect(),
    };
    if !opts.reject_outliers {
        warnings.retain(|w| {
            !(w.message.contains("spot not used") || w.message.contains("range not used"))
        });
    }
    let s0 = state_from_linear(&lin, scale, n);
    let sigma_r0 = opts.sigma_range_mm;
    let (w_c, w_s, w_r) = match opts.cost {
        CostKind::Ml => (1.0, 1.0, 1.0 / sigma_r0),
        CostKind::Paper => (1.0, opts.gamma, 1.0),
    };
    let cfg = Config {
        kind: opts.model.kind,
        tied,
        scale,
        fixed,
        w_corner: w_c,
        w_spot: w_s,
        w_range: w_r,
        view_corner_w: Vec::new(),
        huber: opts.huber,
    };
    let sol = if opts.linear_only {
        let p = JointProblem::new(&obs, cfg.clone(), usage.clone());
        finish(&p, s0, 0)
    } else {
        refine_loop(&obs, cfg, usage, s0, opts, &mut warnings)
    };
    let mut cal = write_up(&obs, &sol, &lin, opts, visible, warnings);
    if !opts.linear_only && opts.cost == CostKind::Ml {
        inflate_to_sandwich(&obs, &sol, &mut cal);
    }
    // the camera's undetermined parameters first, then the beam's
    let undetermined = match (undetermined_params(&cal, &sol), undetermined) {
        (
            Some(Error::Undetermined { params, cause, fix }),
            Some(Error::Undetermined {
                params: p2,
                cause: c2,
                ..
            }),
        ) => Some(Error::Undetermined {
            params: format!("{params}, {p2}"),
            cause: format!("{cause}; {c2}"),
            fix,
        }),
        (a, b) => a.or(b),
    };
    // Ranges the fit cannot match (most set aside, or residuals far above their noise) and no
    // unit named above: say how the readings scale with the distances between the laser points
    if unit.is_none() && ranges_misfit(&cal) {
        if let Some(w) = crate::checks::range_unit_in(&obs, &cal) {
            cal.warnings
                .push(Warning::global(w).of_kind(WarningKind::RangeModel));
        }
    }
    Ok((cal, obs, sol, undetermined))
}
