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

use super::stats::chi2_sf;
use crate::calib::{RangeModel, Warning};
use crate::error::{Error, Result};
use crate::obs::Observations;
use crate::{calibrate, Calibration, Options};
use serde::{Deserialize, Serialize};

/// One fitted range model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RangeModelFit {
    pub model: RangeModel,
    /// Range terms estimated (0-2).
    pub terms: usize,
    /// False for an offset on a 1-D beam (see the module doc): reported, never chosen.
    pub identifiable: bool,
    /// `1/2 sum (r / sigma)^2` with the common weights.
    pub cost: f64,
    pub aic: f64,
    pub bic: f64,
    pub range_scale: f64,
    pub range_scale_std: f64,
    pub range_offset_mm: f64,
    pub range_offset_std_mm: f64,
    pub origin_mm: [f64; 3],
    pub range_rms_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A likelihood-ratio test of one term.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrTest {
    pub term: String,
    pub restricted: RangeModel,
    pub full: RangeModel,
    /// `2 (cost_restricted - cost_full)`.
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
}

/// Result of the selection.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RangeModelSelection {
    pub chosen: RangeModel,
    pub criterion: String,
    pub fits: Vec<RangeModelFit>,
    pub tests: Vec<LrTest>,
    /// Noise levels of the common weights: range sigma estimated from the largest model's range
    /// residuals, corner and spot sigma as that fit estimated them.
    pub sigma_range_mm: f64,
    pub sigma_corner_px: f64,
    pub sigma_spot_px: f64,
    /// Residuals counted (the `n` of BIC).
    pub n_residuals: usize,
    pub notes: Vec<String>,
}

fn terms(m: RangeModel) -> (bool, bool) {
    // (offset, scale)
    match m {
        RangeModel::None => (false, false),
        RangeModel::Offset => (true, false),
        RangeModel::Scale => (false, true),
        RangeModel::OffsetScale => (true, true),
    }
}

pub fn model_name(m: RangeModel) -> &'static str {
    match m {
        RangeModel::None => "none",
        RangeModel::Offset => "offset",
        RangeModel::Scale => "scale",
        RangeModel::OffsetScale => "offset+scale",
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

struct Sums {
    corner2: f64,
    spot2: f64,
    range2: f64,
    n: usize,
}

fn sums(cal: &Calibration) -> Sums {
    let mut s = Sums {
        corner2: 0.0,
        spot2: 0.0,
        range2: 0.0,
        n: 0,
    };
    let visible = cal.laser.as_ref().is_some_and(|l| l.visible);
    for v in cal.views.iter().filter(|v| v.used) {
        for r in &v.residuals {
            s.corner2 += r[1] * r[1] + r[2] * r[2];
            s.n += 2;
        }
        if visible {
            if let Some(x) = v.spot_residual_px {
                s.spot2 += x * x;
                s.n += 2;
            }
        }
        if let Some(x) = v.range_residual_mm {
            s.range2 += x * x;
            s.n += 1;
        }
    }
    s
}

/// Fit the four range models and choose by BIC among the identifiable ones.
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
        return Err(Error::Laser(
            "no beam calibrated: a range model needs ranges on at least 6 views (invisible beam) or spots and ranges".into(),
        ));
    };
    let one_d = l0.kind == "1d";
    let offset_ok = !one_d
        && full0.uncertainty.range_offset_mm.is_finite()
        && full0.uncertainty.range_offset_mm < 1e4;
    let data = used_data(obs, &full0);
    let visible = l0.visible;
    // range sigma from the largest identifiable model's residuals
    let biggest = if offset_ok {
        RangeModel::OffsetScale
    } else {
        RangeModel::Scale
    };
    let n_terms_big = if offset_ok { 2 } else { 1 };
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
    let fit_opts = |m: RangeModel| Options {
        range_model: m,
        sigma_range_mm: sigma_r,
        reject_outliers: false,
        ..opts.clone()
    };
    let models = [
        RangeModel::None,
        RangeModel::Offset,
        RangeModel::Scale,
        RangeModel::OffsetScale,
    ];
    let cals: Vec<Option<Calibration>> = models
        .iter()
        .map(|&m| {
            let (off, _) = terms(m);
            if off && !offset_ok {
                Ok(None)
            } else {
                calibrate(&data, &fit_opts(m)).map(Some)
            }
        })
        .collect::<Result<_>>()?;
    let big = cals[models.iter().position(|m| *m == biggest).unwrap_or(2)]
        .as_ref()
        .ok_or_else(|| Error::Laser("the largest range model could not be fitted".into()))?;
    let (sc, ss) = (big.metrics.sigma_corner_px, big.metrics.sigma_spot_px);
    let cost_of = |c: &Calibration| {
        let s = sums(c);
        (
            0.5 * (s.corner2 / (sc * sc) + s.spot2 / (ss * ss) + s.range2 / (sigma_r * sigma_r)),
            s.n,
        )
    };
    let n_res = cost_of(big).1;
    let mut fits: Vec<RangeModelFit> = Vec::new();
    for (k, &m) in models.iter().enumerate() {
        let (off, scale) = terms(m);
        // a non-identifiable offset: the fit equals the model without it
        let (cal, ident) = match &cals[k] {
            Some(c) => (c, true),
            None => {
                let base = if scale {
                    RangeModel::Scale
                } else {
                    RangeModel::None
                };
                let j = models.iter().position(|x| *x == base).unwrap_or(0);
                match &cals[j] {
                    Some(c) => (c, false),
                    None => continue,
                }
            }
        };
        let nterms = usize::from(scale) + usize::from(off && ident);
        let (cost, _) = cost_of(cal);
        let Some(l) = &cal.laser else { continue };
        fits.push(RangeModelFit {
            model: m,
            terms: usize::from(scale) + usize::from(off),
            identifiable: ident,
            cost,
            aic: 2.0 * cost + 2.0 * nterms as f64,
            bic: 2.0 * cost + nterms as f64 * (n_res.max(1) as f64).ln(),
            range_scale: l.range_scale,
            range_scale_std: cal.uncertainty.range_scale,
            range_offset_mm: if ident { l.range_offset_mm } else { f64::NAN },
            range_offset_std_mm: if ident {
                cal.uncertainty.range_offset_mm
            } else {
                f64::NAN
            },
            origin_mm: l.origin,
            range_rms_mm: cal.metrics.range_rms_mm,
            note: (!ident).then(|| {
                "not identifiable on a 1-D beam: an offset is a slide of the origin along the beam (absorbed into the origin)".to_string()
            }),
        });
    }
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
        notes,
    })
}

impl RangeModelSelection {
    /// One line for the calibration's warnings / summary.
    pub fn verdict(&self) -> String {
        let tests = self
            .tests
            .iter()
            .map(|t| format!("{} LR {:.1} (p {:.2e})", t.term, t.statistic, t.p_value))
            .collect::<Vec<_>>()
            .join(", ");
        format!(
            "range model auto: {} chosen by {} (range sigma {:.2} mm); {tests}",
            model_name(self.chosen),
            self.criterion,
            self.sigma_range_mm
        )
    }

    /// Plain-text table of the fits and tests.
    pub fn table(&self) -> String {
        let mut s = format!(
            "range model selection (common weights: corner {:.3} px, spot {:.3} px, range {:.2} mm; n = {})\n{:<13} {:>5} {:>12} {:>10} {:>10} {:>18} {:>18} {:>10}\n",
            self.sigma_corner_px, self.sigma_spot_px, self.sigma_range_mm, self.n_residuals,
            "model", "terms", "cost", "AIC", "BIC", "scale", "offset mm", "range rms"
        );
        for f in &self.fits {
            s.push_str(&format!(
                "{:<13} {:>5} {:>12.2} {:>10.2} {:>10.2} {:>9.5}+-{:<7.5} {:>9.2}+-{:<7.2} {:>10.2}{}{}\n",
                model_name(f.model),
                f.terms,
                f.cost,
                f.aic,
                f.bic,
                f.range_scale,
                f.range_scale_std,
                f.range_offset_mm,
                f.range_offset_std_mm,
                f.range_rms_mm.unwrap_or(f64::NAN),
                if f.model == self.chosen { "  <- chosen" } else { "" },
                if f.identifiable { "" } else { "  (not identifiable)" }
            ));
        }
        for t in &self.tests {
            s.push_str(&format!(
                "LR test {:<20} ({} vs {}): 2 dcost = {:.2}, dof {}, p = {:.3e}\n",
                t.term,
                model_name(t.restricted),
                model_name(t.full),
                t.statistic,
                t.dof,
                t.p_value
            ));
        }
        for n in &self.notes {
            s.push_str(&format!("note: {n}\n"));
        }
        s
    }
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
