//! Range-model selection for 2-D / 3-D scanners (issue #8): which of `none | offset | scale |
//! offset+scale` (measured range = `s * true + b`) the scans support.
//!
//! The board points are segmented once, by a calibration with both terms free; each model is
//! then refined from that optimum on the same points with the same weights (corner and scan noise
//! of the full fit), so the costs are comparable: likelihood-ratio tests per term and BIC (the
//! `n` of its `k ln n` penalty is the number of scan points, the only measurements that inform
//! the range terms). Unlike the 1-D beam, both terms are identifiable for a scanner.
//! Scan points of one board are not independent in practice (board flex, beam-dependent biases),
//! so on real data the statistics are large for small effects: read the fitted terms and their
//! std beside them.

use super::problem::{Config, ScanProblem, State, I_RB, I_RS, NG};
use super::{calibrate_scans, cam_slots, clean_scans, scan_fixed, LrfCalibration};
use super::{LrfKind, LrfOptions};
use crate::calib::{CenterMode, RangeModel, Warning};
use crate::error::{Error, Result};
use crate::geometry::Pose;
use crate::obs::Observations;
use crate::refine::lm::{covariance, minimize, Normal, Problem};
use crate::validate::range_model::{tests_and_choice, RangeModelFit, RangeModelSelection};
use nalgebra::{Matrix3, Vector3};

const MODELS: [RangeModel; 4] = [
    RangeModel::None,
    RangeModel::Offset,
    RangeModel::Scale,
    RangeModel::OffsetScale,
];

/// `opts` with the range model `m`.
fn with_model(opts: &LrfOptions, m: RangeModel) -> LrfOptions {
    LrfOptions {
        camera: crate::Options {
            range_model: m,
            ..opts.camera.clone()
        },
        ..opts.clone()
    }
}

/// Fit the four range models to the scans and choose by BIC. Errors: no laser calibrated.
pub fn select_range_model_scans(
    obs_in: &Observations,
    opts: &LrfOptions,
) -> Result<RangeModelSelection> {
    select_with_full(obs_in, opts).map(|(sel, _)| sel)
}

/// [`select_range_model_scans`], also returning the calibration with both terms free (it
/// segmented the board points).
fn select_with_full(
    obs_in: &Observations,
    opts: &LrfOptions,
) -> Result<(RangeModelSelection, LrfCalibration)> {
    let with = |m: RangeModel| with_model(opts, m);
    let full = calibrate_scans(obs_in, &with(RangeModel::OffsetScale))?;
    // the kind the calibration settled on (given or inferred from the scans)
    let kind = LrfKind::try_from(full.laser.base.kind)?;
    // the points the full fit used, indexed in the cleaned scans as the result records them
    let obs = clean_scans(obs_in, kind, &mut Vec::new());
    let n = obs.views.len();
    let pts: Vec<Vec<Vector3<f64>>> = (0..n)
        .map(|i| {
            full.views[i]
                .board_point_indices
                .iter()
                .filter_map(|&k| obs.views[i].scan_points.get(k))
                .map(|p| Vector3::new(p[0], p[1], p[2]))
                .collect()
        })
        .collect();
    let n_pts: usize = pts.iter().map(|p| p.len()).sum();
    if n_pts == 0 {
        return Err(Error::NoBoardPoints {
            what: "a range model needs the laser calibrated",
        });
    }
    let use_corners: Vec<bool> = full
        .views
        .iter()
        .map(|v| v.used && v.pose.is_some())
        .collect();
    let [w, h] = obs.image_size;
    let scale = crate::refine::camera_block::half_diagonal([w, h]);
    let ext = full.extrinsic();
    let pose = |i: usize| full.views[i].pose.as_ref().map(Pose::from);
    let s_full = State {
        cam: cam_slots(&full.camera, scale),
        er: ext.r,
        et: ext.t,
        rot: (0..n)
            .map(|i| pose(i).map_or_else(Matrix3::identity, |p| p.r))
            .collect(),
        trans: (0..n)
            .map(|i| pose(i).map_or_else(Vector3::zeros, |p| p.t))
            .collect(),
        range: [
            full.laser.base.range_scale - 1.0,
            full.laser.base.range_offset_mm,
        ],
    };
    let (sc, ss) = (full.metrics.sigma_corner_px, full.metrics.sigma_scan_mm);
    let n_res: usize = (0..n)
        .map(|i| {
            pts[i].len()
                + if use_corners[i] {
                    2 * obs.views[i].n_corners()
                } else {
                    0
                }
        })
        .sum();
    let mut fits = Vec::new();
    for m in MODELS {
        let mut fixed = scan_fixed(&with(m).camera);
        if !opts.joint {
            fixed[..10].iter_mut().for_each(|f| *f = true);
        }
        let cfg = Config {
            kind: full.camera.model,
            tied: opts.camera.model.center == CenterMode::Tied,
            scale,
            fixed,
            w_corner: 1.0 / sc.max(1e-6),
            w_scan: 1.0 / ss.max(1e-6),
            noise: opts.noise,
        };
        let p = ScanProblem::new(&obs, cfg, use_corners.clone(), pts.clone());
        let mut s0 = s_full.clone();
        if fixed[I_RS] {
            s0.range[0] = 0.0;
        }
        if fixed[I_RB] {
            s0.range[1] = 0.0;
        }
        let (s, _) = minimize(&p, s0, opts.camera.max_iter.max(50));
        let mut ne = Normal::zeros(NG, n);
        let cost = p.linearize(&s, &mut ne);
        let fx = p.fixed();
        ne.fix(&fx);
        let n_free =
            fx.iter().filter(|f| !**f).count() + 6 * use_corners.iter().filter(|u| **u).count();
        let vf = 2.0 * cost / (n_res as f64 - n_free as f64).max(1.0);
        let sd = |k: usize| {
            covariance(&ne, &fx).map_or(f64::NAN, |(c, _)| (c[(k, k)] * vf).max(0.0).sqrt())
        };
        let resid: Vec<f64> = (0..n)
            .flat_map(|i| p.scan_residuals(&s, i).into_iter().map(|x| x.0))
            .collect();
        let rms = (resid.iter().map(|x| x * x).sum::<f64>() / resid.len().max(1) as f64).sqrt();
        let (off, scl) = (!fixed[I_RB], !fixed[I_RS]);
        let k = usize::from(off) + usize::from(scl);
        fits.push(RangeModelFit {
            model: m,
            terms: k,
            identifiable: true,
            cost,
            aic: 2.0 * cost + 2.0 * k as f64,
            bic: 2.0 * cost + k as f64 * (n_pts as f64).ln(),
            range_scale: 1.0 + s.range[0],
            range_scale_std: if scl { sd(I_RS) } else { 0.0 },
            range_offset_mm: s.range[1],
            range_offset_std_mm: if off { sd(I_RB) } else { 0.0 },
            origin_mm: [s.et.x, s.et.y, s.et.z],
            range_rms_mm: Some(rms),
            note: None,
        });
    }
    let (tests, chosen) = tests_and_choice(&fits);
    let sel = RangeModelSelection {
        chosen,
        criterion: "BIC".into(),
        fits,
        tests,
        sigma_range_mm: ss,
        sigma_corner_px: sc,
        sigma_spot_px: f64::NAN,
        n_residuals: n_res,
        n_ranges: n_pts,
        notes: vec![
            "scanner: the range columns are the board points' point-to-plane residuals; the 'ranges' counted are the scan points (BIC's n)".into(),
            "the range scale is relative to the board's stated square size (a board printed 1 % small looks like ranges 1 % long)".into(),
            "scan points of one board are not independent on real data (board flex, beam-dependent biases): large statistics can come from small effects; read the fitted terms and their std".into(),
        ],
    };
    Ok((sel, full))
}

/// `--range-model auto` for a scanner: select, then calibrate with the chosen model; the verdict
/// joins the result's warnings.
pub fn calibrate_scans_with_range_selection(
    obs: &Observations,
    opts: &LrfOptions,
) -> Result<(LrfCalibration, RangeModelSelection)> {
    let (sel, full) = select_with_full(obs, opts)?;
    // the selection already calibrated with both terms free: no second run when they are chosen
    let mut cal = if sel.chosen == RangeModel::OffsetScale {
        full
    } else {
        calibrate_scans(obs, &with_model(opts, sel.chosen))?
    };
    cal.warnings.push(Warning::global(sel.verdict()));
    Ok((cal, sel))
}
