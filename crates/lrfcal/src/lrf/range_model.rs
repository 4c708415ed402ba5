//! Range-model selection for 2-D / 3-D scanners (issue #8): which of `none | offset | scale |
//! offset+scale` (measured range = `s * true + b`) the scans support.
//!
//! The board points are segmented once, by a calibration with both terms free; each model is
//! then refined from that optimum on the same points with the same weights (corner and scan noise
//! of the full fit), so the costs are comparable (the table prints cost, AIC and BIC). Unlike the
//! 1-D beam, both terms are identifiable for a scanner.
//!
//! **The choice is a test with the view as the unit.** The scan points of one board are not
//! independent (they share the board's pose error, its flex and the beams' own range biases):
//! a likelihood-ratio test or BIC that counts ~10^4 points as independent finds a "significant"
//! offset or scale in any real data set, and which one wins changes from one half of the views to
//! the other (vlp16-odd: none / scale / offset+scale for different halves, moving tx by 20-40
//! mm; docs/lidar.md). Here the range terms' covariance is the delete-one-view jackknife of the
//! offset+scale fit (`n` refits, every view with board points left out once), and the terms are
//! kept only on evidence at the stated false-alarm rate [`ALPHA`]:
//! 1. joint Wald test of `(s - 1, b) = 0`: `T^2 = theta' C^-1 theta`,
//!    `F = T^2 (n - 2) / (2 (n - 1))` against `F(2, n - 2)` (Hotelling); not rejected -> `none`
//!    (so with no range error a term is chosen in at most `ALPHA` of the calibrations);
//! 2. otherwise each term given the other, `t^2 = theta_k^2 / C_kk` against `F(1, n - 1)`: both
//!    significant -> `offset+scale`, one -> that one; neither (the two trade against each other
//!    over a short span of ranges) -> the single term with the larger `t` when it alone is fitted
//!    (`theta_k - C_kj / C_jj theta_j`, variance `C_kk - C_kj^2 / C_jj`).

use super::problem::{Config, ScanProblem, State, I_RB, I_RS, NG};
use super::{calibrate_scans, cam_slots, clean_scans, scan_fixed, LrfCalibration};
use super::{LrfKind, LrfOptions};
use crate::calib::{
    model_name, CenterMode, RangeModel, RangeModelFit, RangeModelSelection, Warning,
};
use crate::error::{Error, Result, WarningKind};
use crate::geometry::Pose;
use crate::obs::Observations;
use crate::refine::lm::{covariance, minimize, Normal, Problem};
use crate::refine::robust::f_sf;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use rayon::prelude::*;

/// False-alarm rate of the range-model choice: the probability that a range term is chosen when
/// the scanner has none (the joint test's level).
pub const ALPHA: f64 = 0.01;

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

/// Fit the four range models to the scans and choose by the view tests of `view_tests`. Errors: no laser calibrated.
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
    let s_full = State::of_parts(
        &cam_slots(&full.camera, scale),
        &ext,
        [
            full.laser.base.range_scale - 1.0,
            full.laser.base.range_offset_mm,
        ],
        (0..n)
            .map(|i| pose(i).map_or_else(Matrix3::identity, |p| p.r))
            .collect(),
        (0..n)
            .map(|i| pose(i).map_or_else(Vector3::zeros, |p| p.t))
            .collect(),
    );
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
            s0.g[I_RS] = 0.0;
        }
        if fixed[I_RB] {
            s0.g[I_RB] = 0.0;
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
            range_scale: 1.0 + s.g[I_RS],
            range_scale_std: if scl { sd(I_RS) } else { 0.0 },
            range_offset_mm: s.g[I_RB],
            range_offset_std_mm: if off { sd(I_RB) } else { 0.0 },
            origin_mm: s.et().into(),
            range_rms_mm: Some(rms),
            note: None,
        });
    }
    // the view jackknife of the offset+scale fit: every view with board points left out once
    let laser_views: Vec<usize> = (0..n).filter(|&i| !pts[i].is_empty()).collect();
    let full_fixed = {
        let mut f = scan_fixed(&with(RangeModel::OffsetScale).camera);
        if !opts.joint {
            f[..10].iter_mut().for_each(|x| *x = true);
        }
        f
    };
    let theta_full = fits
        .iter()
        .find(|f| f.model == RangeModel::OffsetScale)
        .map(|f| Vector2::new(f.range_scale - 1.0, f.range_offset_mm))
        .unwrap_or_else(Vector2::zeros);
    let jack: Vec<Vector2<f64>> = laser_views
        .par_iter()
        .filter_map(|&v| {
            let keep: Vec<usize> = (0..n).filter(|&j| j != v).collect();
            let sub = crate::obs::subset(&obs, &keep);
            let cfg = Config {
                kind: full.camera.model,
                tied: opts.camera.model.center == CenterMode::Tied,
                scale,
                fixed: full_fixed,
                w_corner: 1.0 / sc.max(1e-6),
                w_scan: 1.0 / ss.max(1e-6),
                noise: opts.noise,
            };
            let p = ScanProblem::new(
                &sub,
                cfg,
                keep.iter().map(|&j| use_corners[j]).collect(),
                keep.iter().map(|&j| pts[j].clone()).collect(),
            );
            let s0 = State {
                rot: keep.iter().map(|&j| s_full.rot[j]).collect(),
                trans: keep.iter().map(|&j| s_full.trans[j]).collect(),
                ..s_full.clone()
            };
            let (s, _) = minimize(&p, s0, opts.camera.max_iter.max(50));
            let th = Vector2::new(s.g[I_RS], s.g[I_RB]);
            th.iter().all(|x| x.is_finite()).then_some(th)
        })
        .collect();
    let (view_lines, chosen, note) = view_tests(theta_full, &jack);
    let sel = RangeModelSelection {
        chosen,
        criterion: format!("view-jackknife Wald tests at false-alarm rate {ALPHA}"),
        fits,
        // the point-level likelihood-ratio tests are not valid here (the points of a board are
        // not independent): the view tests are in the notes
        tests: vec![],
        sigma_range_mm: ss,
        sigma_corner_px: sc,
        sigma_spot_px: f64::NAN,
        n_residuals: n_res,
        n_ranges: n_pts,
        notes: [note]
            .into_iter()
            .chain(view_lines)
            .chain([
            "the tests treat the view as the unit (delete-one-view jackknife of the offset+scale fit); cost, AIC and BIC count every scan point as independent and are printed for reference only".into(),
            "scanner: the range columns are the board points' point-to-plane residuals; the 'ranges' counted are the scan points (BIC's n)".into(),
            "the range scale is relative to the board's stated square size (a board printed 1 % small looks like ranges 1 % long)".into(),
            "scan points of one board are not independent on real data (board flex, beam-dependent biases): large statistics can come from small effects; read the fitted terms and their std".into(),
        ])
        .collect(),
    };
    Ok((sel, full))
}

/// The choice from the full fit's range terms `theta = (s - 1, b)` and their leave-one-view-out
/// values (module doc): the tests (one line each), the model, and a note with the terms and
/// their view-level std.
fn view_tests(theta: Vector2<f64>, jack: &[Vector2<f64>]) -> (Vec<String>, RangeModel, String) {
    let n = jack.len();
    if n < 4 {
        return (
            vec![],
            RangeModel::None,
            format!("range terms not tested: {n} views with board points (need 4 for the view jackknife); none chosen"),
        );
    }
    let nf = n as f64;
    let mean = jack.iter().sum::<Vector2<f64>>() / nf;
    let c: Matrix2<f64> = jack
        .iter()
        .map(|j| (j - mean) * (j - mean).transpose())
        .sum::<Matrix2<f64>>()
        * ((nf - 1.0) / nf);
    let t2_joint = c
        .try_inverse()
        .map_or(f64::INFINITY, |ci| (theta.transpose() * ci * theta)[(0, 0)]);
    let f_joint = t2_joint * (nf - 2.0) / (2.0 * (nf - 1.0));
    let p_joint = f_sf(f_joint, 2.0, nf - 2.0);
    let t2 = |k: usize| theta[k] * theta[k] / c[(k, k)].max(1e-300);
    let (t2s, t2b) = (t2(0), t2(1));
    let (ps, pb) = (f_sf(t2s, 1.0, nf - 1.0), f_sf(t2b, 1.0, nf - 1.0));
    // one term alone: the other fixed at 0 (linearised through the jackknife covariance)
    let alone = |k: usize, j: usize| {
        let est = theta[k] - c[(k, j)] / c[(j, j)].max(1e-300) * theta[j];
        let var = (c[(k, k)] - c[(k, j)].powi(2) / c[(j, j)].max(1e-300)).max(1e-300);
        est * est / var
    };
    let (t2s1, t2b1) = (alone(0, 1), alone(1, 0));
    let d = nf - 1.0;
    let tests = vec![
        format!(
            "view test offset and scale: F {f_joint:.2} on (2, {:.0}) dof, p {p_joint:.3}",
            nf - 2.0
        ),
        format!("view test scale given offset: t^2 {t2s:.2} on (1, {d:.0}) dof, p {ps:.3}"),
        format!("view test offset given scale: t^2 {t2b:.2} on (1, {d:.0}) dof, p {pb:.3}"),
        format!(
            "view test scale alone: t^2 {t2s1:.2}, p {:.3}",
            f_sf(t2s1, 1.0, d)
        ),
        format!(
            "view test offset alone: t^2 {t2b1:.2}, p {:.3}",
            f_sf(t2b1, 1.0, d)
        ),
    ];
    let chosen = if p_joint >= ALPHA {
        RangeModel::None
    } else if ps < ALPHA && pb < ALPHA {
        RangeModel::OffsetScale
    } else if ps < ALPHA {
        RangeModel::Scale
    } else if pb < ALPHA {
        RangeModel::Offset
    } else if t2s1 >= t2b1 {
        RangeModel::Scale
    } else {
        RangeModel::Offset
    };
    let sd = |k: usize| c[(k, k)].max(0.0).sqrt();
    let note = format!(
        "range terms over {n} views (jackknife): scale {:.5} +- {:.5}, offset {:.1} +- {:.1} mm (correlation {:+.2}); joint p {:.3}: {}",
        1.0 + theta[0],
        sd(0),
        theta[1],
        sd(1),
        c[(0, 1)] / (sd(0) * sd(1)).max(1e-300),
        p_joint,
        if p_joint >= ALPHA {
            format!("no evidence at {ALPHA} for a range error, none chosen")
        } else {
            format!("evidence at {ALPHA}; chosen {}", model_name(chosen))
        }
    );
    (tests, chosen, note)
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
    cal.warnings
        .push(Warning::new(WarningKind::RangeModel, None, verdict(&sel)));
    Ok((cal, sel))
}

/// One line for the calibration's warnings: the model chosen, by which test, and the range terms
/// with their view-level std (the first note of `view_tests`).
pub fn verdict(sel: &RangeModelSelection) -> String {
    format!(
        "range model auto: {} chosen by {}; {}",
        model_name(sel.chosen),
        sel.criterion,
        sel.notes.first().map_or("", String::as_str)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Leave-one-out values of a mean of `n` per-view values `x_v`: `(sum - x_v) / (n - 1)`.
    fn loo(x: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
        let n = x.len() as f64;
        let s: Vector2<f64> = x.iter().sum();
        x.iter().map(|v| (s - v) / (n - 1.0)).collect()
    }

    fn views(n: usize, mean: Vector2<f64>, sd: Vector2<f64>, seed: u64) -> Vec<Vector2<f64>> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let g = Normal::new(0.0, 1.0).expect("unit normal");
        (0..n)
            .map(|_| mean + Vector2::new(sd.x * g.sample(&mut rng), sd.y * g.sample(&mut rng)))
            .collect()
    }

    /// With no range error a term is chosen in about ALPHA of the data sets (the jackknife of a
    /// mean is exact: (n-1)/n sum (loo - mean)^2 = s^2 / n), and a real offset is found.
    #[test]
    fn false_alarm_rate_is_alpha_and_an_offset_is_found() {
        let n = 10;
        let sd = Vector2::new(0.004, 8.0);
        let trials = 2000;
        let mut chosen = 0;
        for t in 0..trials {
            let x = views(n, Vector2::zeros(), sd, t);
            let theta = x.iter().sum::<Vector2<f64>>() / n as f64;
            let (tests, m, _) = view_tests(theta, &loo(&x));
            assert_eq!(tests.len(), 5);
            if m != RangeModel::None {
                chosen += 1;
            }
        }
        let rate = chosen as f64 / trials as f64;
        // binomial std at 1 %: 0.22 %
        assert!(rate > 0.002 && rate < 0.02, "false-alarm rate {rate}");
        // an offset of 3 view std (10 views: 9.5 std of the mean), no scale
        let x = views(n, Vector2::new(0.0, 24.0), sd, 7);
        let theta = x.iter().sum::<Vector2<f64>>() / n as f64;
        let (_, m, note) = view_tests(theta, &loo(&x));
        assert_eq!(m, RangeModel::Offset, "{note}");
        // both
        let x = views(n, Vector2::new(0.03, 24.0), sd, 8);
        let theta = x.iter().sum::<Vector2<f64>>() / n as f64;
        assert_eq!(view_tests(theta, &loo(&x)).1, RangeModel::OffsetScale);
        // too few views: none, said so
        let (t, m, note) = view_tests(Vector2::new(0.1, 100.0), &loo(&x[..3]));
        assert!(t.is_empty() && m == RangeModel::None && note.contains("not tested"));
    }
}
