//! Which range model do the data support? `measured = s * true + b` is fitted with each of
//! `none`, `offset`, `scale`, `offset+scale` in the joint refinement (eq. 33 with the range term
//! through the model), all with the same measurements and the same noise weights, and compared by
//! the likelihood ratio `2 (cost_restricted - cost_full)` (chi-square with one dof per added term
//! under the restricted model), AIC and BIC.
//!
//! Two facts of the geometry decide what can be tested:
//! - On a 1-D beam an offset `b` is not identifiable: moving the origin `O` by `delta` along the
//!   beam changes every range by `-delta`, exactly like `b`. The offset is absorbed into the origin
//!   (whose position along the beam is then the range zero point); only 2-D/3-D scanners, whose
//!   rays in many directions share one origin, can separate it.
//! - The range scale is measured against the board's square size: scaling the square size scales
//!   every board pose, the beam origin and the true ranges alike, and the images (spot pixels
//!   included) do not change. A board printed 1 % small looks exactly like a range reading 1 %
//!   long.

use super::params_of;
use super::stats::chi2_sf;
use crate::calib::{CenterMode, LrTest, RangeModel, RangeModelFit, RangeModelSelection, Warning};
use crate::error::{Error, Result};
use crate::geometry::Pose;
use crate::obs::Observations;
use crate::refine::lm::{covariance, minimize, Normal, Problem};
use crate::refine::model::{
    Config, JointProblem, State, Usage, I_C, I_DIR, I_O, I_RB, I_RS, I_SKEW, NG,
};
use crate::{calibrate, Calibration, Options};
use nalgebra::{Matrix3, Vector3};

fn terms(m: RangeModel) -> (bool, bool) {
    // (offset, scale)
    match m {
        RangeModel::None => (false, false),
        RangeModel::Offset => (true, false),
        RangeModel::Scale => (false, true),
        RangeModel::OffsetScale => (true, true),
    }
}

/// The views, spots and ranges a calibration actually used (outliers it rejected removed), so
/// every model is compared on the same data.
fn used_data(obs: &Observations, cal: &Calibration) -> Observations {
    // The result does not say per view whether the spot / range was used, only through the
    // rejection warnings; match their wording.
    let rejected = |name: &str, what: &str| {
        cal.warnings
            .iter()
            .any(|w| w.view.as_deref() == Some(name) && w.message.contains(what))
    };
    let mut out = obs.clone();
    out.views = obs
        .views
        .iter()
        .zip(&cal.views)
        .filter(|(_, r)| r.used)
        .map(|(v, _)| {
            let mut v = v.clone();
            if rejected(&v.name, "range not used") {
                v.range_mm = None;
            }
            if rejected(&v.name, "spot not used") {
                v.laser_px = None;
            }
            v
        })
        .collect();
    out
}

/// The refinement problem of eq. 33 with common weights, for one range model.
struct Fitter<'a> {
    data: &'a Observations,
    opts: &'a Options,
    kind: crate::camera::ModelKind,
    scale: f64,
    w: [f64; 3],
    usage: Usage,
}

impl Fitter<'_> {
    fn config(&self, m: RangeModel) -> Config {
        let tied = self.opts.model.center == CenterMode::Tied;
        let mut fixed = [false; NG];
        fixed[I_SKEW] = !self.opts.model.estimate_skew;
        if self.kind == crate::camera::ModelKind::Division {
            fixed[I_C + 4] = true;
            fixed[I_C + 1] = !self.opts.model.two_coeffs;
            fixed[I_C + 2] = tied;
            fixed[I_C + 3] = tied;
        }
        let (off, sc) = terms(m);
        fixed[I_RS] = !sc;
        fixed[I_RB] = !off;
        Config {
            kind: self.kind,
            tied,
            scale: self.scale,
            fixed,
            w_corner: self.w[0],
            w_spot: self.w[1],
            w_range: self.w[2],
            view_corner_w: Vec::new(),
            huber: self.opts.huber,
        }
    }

    /// Minimise from `s0` (its range terms not in `m` reset); returns the state and its cost.
    fn fit(&self, m: RangeModel, mut s0: State) -> (State, f64) {
        let (off, sc) = terms(m);
        if !sc {
            s0.g[I_RS] = 0.0;
        }
        if !off {
            s0.g[I_RB] = 0.0;
        }
        let p = JointProblem::new(self.data, self.config(m), self.usage.clone());
        let (s, _) = minimize(&p, s0, self.opts.max_iter.max(200));
        let c = p.cost(&s);
        (s, c)
    }

    /// Range-term std (scale, offset) with the covariance scaled by the variance factor.
    fn stds(&self, m: RangeModel, s: &State, cost: f64) -> (f64, f64, f64) {
        let cfg = self.config(m);
        let p = JointProblem::new(self.data, cfg.clone(), self.usage.clone());
        let mut ne = Normal::zeros(NG, self.data.views.len());
        p.linearize(s, &mut ne);
        ne.fix(&cfg.fixed);
        let n_free = cfg.fixed.iter().filter(|f| !**f).count()
            + 6 * self.usage.corners.iter().filter(|u| **u).count();
        let n_res = self.n_residuals();
        let vf = 2.0 * cost / (n_res as f64 - n_free as f64).max(1.0);
        let rr: Vec<f64> = (0..self.data.views.len())
            .filter(|&i| self.usage.range[i])
            .filter_map(|i| p.raw_residuals(s, i).range)
            .collect();
        let rms = (rr.iter().map(|x| x * x).sum::<f64>() / rr.len().max(1) as f64).sqrt();
        match covariance(&ne, &cfg.fixed) {
            Some((c, _)) => (
                (c[(I_RS, I_RS)] * vf).max(0.0).sqrt(),
                (c[(I_RB, I_RB)] * vf).max(0.0).sqrt(),
                rms,
            ),
            None => (f64::NAN, f64::NAN, rms),
        }
    }

    fn n_residuals(&self) -> usize {
        let mut n = 0;
        for (i, v) in self.data.views.iter().enumerate() {
            if self.usage.corners[i] {
                n += 2 * v.n_corners();
            }
            if self.usage.spot[i] {
                n += 2;
            }
            if self.usage.range[i] {
                n += 1;
            }
        }
        n
    }
}

/// The refinement state of a result (board poses from its views).
fn state_of(cal: &Calibration) -> Option<State> {
    let l = cal.laser.as_ref()?;
    let mut g = params_of(cal);
    g[I_DIR] = 0.0;
    g[I_DIR + 1] = 0.0;
    let mut rot = Vec::new();
    let mut trans = Vec::new();
    for v in &cal.views {
        let p = v.pose.as_ref().map(Pose::from).unwrap_or(Pose {
            r: Matrix3::identity(),
            t: Vector3::new(0.0, 0.0, 1000.0),
        });
        rot.push(p.r);
        trans.push(p.t);
    }
    Some(State {
        g,
        orient: Vector3::from(l.direction).normalize(),
        rot,
        trans,
    })
}

/// Fit the four range models and choose by BIC among the identifiable ones.
///
/// Each model is refined (eq. 33) with the same measurements and the same weights, from several
/// starts (its own calibration and the optimum of every other model), keeping the lowest cost:
/// with an invisible beam the problem can have several minima, and a likelihood ratio needs the
/// global one of each model.
///
/// Errors: no laser could be calibrated; a fit failing.
pub fn select_range_model(obs: &Observations, opts: &Options) -> Result<RangeModelSelection> {
    let full0 = calibrate(
        obs,
        &Options {
            range_model: RangeModel::OffsetScale,
            ..opts.clone()
        },
    )?;
    let Some(l0) = full0.laser.clone() else {
        return Err(Error::NoBeam);
    };
    let one_d = l0.kind == crate::laser::LaserKind::OneD;
    let offset_ok = !one_d
        && full0.uncertainty.range_offset_mm.is_finite()
        && full0.uncertainty.range_offset_mm < 1e4;
    let data = used_data(obs, &full0);
    let visible = l0.visible;
    let n_terms_big = if offset_ok { 2 } else { 1 };
    // range sigma from the largest model's range residuals (dof: beam and range terms)
    let res: Vec<f64> = full0
        .views
        .iter()
        .filter(|v| v.used)
        .zip(data.views.iter())
        .filter(|(_, d)| d.range_mm.is_some())
        .filter_map(|(v, _)| v.range_residual_mm)
        .collect();
    let p = if visible { 1 } else { 5 } + n_terms_big;
    let sigma_r = if res.len() > p {
        (res.iter().map(|x| x * x).sum::<f64>() / (res.len() - p) as f64)
            .sqrt()
            .max(1e-3)
    } else {
        opts.sigma_range_mm
    };
    let models = [
        RangeModel::None,
        RangeModel::Offset,
        RangeModel::Scale,
        RangeModel::OffsetScale,
    ];
    let ident = |m: RangeModel| !terms(m).0 || offset_ok;
    // starting points: each identifiable model calibrated on the same data
    let starts: Vec<Calibration> = models
        .iter()
        .filter(|m| ident(**m))
        .map(|&m| {
            calibrate(
                &data,
                &Options {
                    range_model: m,
                    sigma_range_mm: sigma_r,
                    reject_outliers: false,
                    ..opts.clone()
                },
            )
        })
        .collect::<Result<_>>()?;
    let first = starts.first().ok_or(Error::NoRangeModel)?;
    let n = data.views.len();
    let usage = Usage {
        corners: first
            .views
            .iter()
            .map(|v| v.used && v.pose.is_some())
            .collect(),
        spot: (0..n)
            .map(|i| visible && data.views[i].laser_px.is_some() && first.views[i].used)
            .collect(),
        range: (0..n)
            .map(|i| data.views[i].range_mm.is_some() && first.views[i].used)
            .collect(),
    };
    let (sc, ss) = (first.metrics.sigma_corner_px, first.metrics.sigma_spot_px);
    let big = models
        .iter()
        .position(|m| {
            *m == if offset_ok {
                RangeModel::OffsetScale
            } else {
                RangeModel::Scale
            }
        })
        .unwrap_or(2);
    let mut sigma_r = sigma_r;
    let mut states: Vec<State> = starts.iter().filter_map(state_of).collect();
    let mut best: Vec<Option<(State, f64)>> = vec![None; models.len()];
    let mut fitter;
    let mut iter = 0;
    loop {
        iter += 1;
        fitter = Fitter {
            data: &data,
            opts,
            kind: first.camera.model,
            scale: first.covariance_scale,
            w: [1.0 / sc, 1.0 / ss, 1.0 / sigma_r],
            usage: usage.clone(),
        };
        // optimum of each identifiable model from every start, twice (so each model also starts
        // from the other models' optima)
        best = vec![None; models.len()];
        for _round in 0..2 {
            for (k, &m) in models.iter().enumerate() {
                if !ident(m) {
                    continue;
                }
                for s0 in &states {
                    let (s, c) = fitter.fit(m, s0.clone());
                    if c.is_finite() && best[k].as_ref().is_none_or(|b| c < b.1 - 1e-9) {
                        best[k] = Some((s, c));
                    }
                }
            }
            states = best.iter().flatten().map(|b| b.0.clone()).collect();
        }
        // re-estimate the range sigma from the largest model's optimum
        let Some((sb, _)) = &best[big] else { break };
        let pb = JointProblem::new(&data, fitter.config(models[big]), fitter.usage.clone());
        let rr: Vec<f64> = (0..n)
            .filter(|&i| fitter.usage.range[i])
            .filter_map(|i| pb.raw_residuals(sb, i).range)
            .collect();
        if rr.len() <= p {
            break;
        }
        let new_sigma = (rr.iter().map(|x| x * x).sum::<f64>() / (rr.len() - p) as f64)
            .sqrt()
            .max(1e-3);
        let change = (new_sigma / sigma_r - 1.0).abs();
        sigma_r = new_sigma;
        if change < 0.05 || iter >= 4 {
            // final weights: refit once more if the sigma moved
            if change >= 1e-9 {
                fitter.w[2] = 1.0 / sigma_r;
                for (k, &m) in models.iter().enumerate() {
                    if let Some((s0, _)) = best[k].clone() {
                        let (s, c) = fitter.fit(m, s0);
                        best[k] = Some((s, c));
                    }
                }
            }
            break;
        }
    }
    let n_res = fitter.n_residuals();
    let n_ranges = fitter.usage.range.iter().filter(|u| **u).count();
    let mut fits: Vec<RangeModelFit> = Vec::new();
    for (k, &m) in models.iter().enumerate() {
        let (off, scale) = terms(m);
        let id = ident(m);
        let src = if id {
            k
        } else {
            models
                .iter()
                .position(|x| {
                    *x == if scale {
                        RangeModel::Scale
                    } else {
                        RangeModel::None
                    }
                })
                .unwrap_or(0)
        };
        let Some((s, cost)) = &best[src] else {
            continue;
        };
        let fm = models[src];
        let (sd_s, sd_b, rms) = fitter.stds(fm, s, *cost);
        let nterms = usize::from(scale) + usize::from(off && id);
        fits.push(RangeModelFit {
            model: m,
            terms: usize::from(scale) + usize::from(off),
            identifiable: id,
            cost: *cost,
            aic: 2.0 * cost + 2.0 * nterms as f64,
            bic: 2.0 * cost + nterms as f64 * (n_ranges.max(1) as f64).ln(),
            range_scale: 1.0 + s.g[I_RS],
            range_scale_std: if scale { sd_s } else { 0.0 },
            range_offset_mm: if id { s.g[I_RB] } else { f64::NAN },
            range_offset_std_mm: if !id {
                f64::NAN
            } else if off {
                sd_b
            } else {
                0.0
            },
            origin_mm: [s.g[I_O], s.g[I_O + 1], s.g[I_O + 2]],
            range_rms_mm: Some(rms),
            note: (!id).then(|| {
                "not identifiable on a 1-D beam: an offset is a slide of the origin along the beam (absorbed into the origin)".to_string()
            }),
        });
    }
    let (tests, chosen) = tests_and_choice(&fits);
    let mut notes = vec![
        "the range scale is relative to the board's stated square size (a board printed 1 % small looks like ranges 1 % long, spot pixels or not)".to_string(),
    ];
    if one_d {
        notes.push("1-D beam: a range offset is not identifiable (it slides the origin along the beam); the origin's position along the beam is the range zero point".into());
    }
    if !visible {
        notes.push("beam invisible: the beam and the range model rest on the ranges alone".into());
    }
    Ok(RangeModelSelection {
        chosen,
        criterion: "BIC".into(),
        fits,
        tests,
        sigma_range_mm: sigma_r,
        sigma_corner_px: sc,
        sigma_spot_px: ss,
        n_residuals: n_res,
        n_ranges,
        notes,
    })
}

/// Likelihood-ratio tests of each term (restricted vs full model, 1 dof each) among the
/// identifiable fits, and the model of least BIC.
pub(crate) fn tests_and_choice(fits: &[RangeModelFit]) -> (Vec<LrTest>, RangeModel) {
    let fit = |m: RangeModel| fits.iter().find(|f| f.model == m && f.identifiable);
    let mut tests = Vec::new();
    for (term, r, f) in [
        ("scale", RangeModel::None, RangeModel::Scale),
        ("offset", RangeModel::None, RangeModel::Offset),
        (
            "scale given offset",
            RangeModel::Offset,
            RangeModel::OffsetScale,
        ),
        (
            "offset given scale",
            RangeModel::Scale,
            RangeModel::OffsetScale,
        ),
    ] {
        if let (Some(a), Some(b)) = (fit(r), fit(f)) {
            let stat = (2.0 * (a.cost - b.cost)).max(0.0);
            tests.push(LrTest {
                term: term.into(),
                restricted: r,
                full: f,
                statistic: stat,
                dof: 1,
                p_value: chi2_sf(stat, 1),
            });
        }
    }
    let chosen = fits
        .iter()
        .filter(|f| f.identifiable)
        .min_by(|a, b| a.bic.total_cmp(&b.bic))
        .map(|f| f.model)
        .unwrap_or(RangeModel::None);
    (tests, chosen)
}

/// `--range-model auto`: select the model, then calibrate with it (the user's options otherwise,
/// outlier rejection included). The verdict is added to the result's warnings.
pub fn calibrate_with_range_selection(
    obs: &Observations,
    opts: &Options,
) -> Result<(Calibration, RangeModelSelection)> {
    let sel = select_range_model(obs, opts)?;
    let mut cal = calibrate(
        obs,
        &Options {
            range_model: sel.chosen,
            ..opts.clone()
        },
    )?;
    cal.warnings.push(Warning::global(sel.verdict()));
    Ok((cal, sel))
}
