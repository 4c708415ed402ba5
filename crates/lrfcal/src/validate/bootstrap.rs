//! Bootstrap over views: resample the views with replacement, re-run the pipeline (linear
//! estimate, joint refinement of eq. 33 with the noise re-estimated), and take the spread of each
//! parameter. Unlike the formal covariance it does not assume the model and the noise model are
//! right: board flex, corner bias or a wrong range model show up as a bootstrap std above the
//! formal one.
//!
//! By default the bootstrap is **conditional on the full fit's inlier set** (the data the
//! full-data calibration used): each view enters a resample with the laser data the full fit
//! used, a view the full fit rejected does not enter, and the resamples do not test for outliers
//! again ([`BootstrapOptions::refit_outliers`] = false). The formal covariance is the one of that
//! inlier set too. Re-deciding the outliers per resample mixes the decision's own variability
//! into the spread, and a resample that draws a view twice is not a sample the tests were made
//! for: a duplicated view's range is two identical data, whose residuals the trimmed start and
//! the data snooping read as one consistent pair or as two suspects (docs/robust.md, "The
//! bootstrap with the robust range start").

use super::resampling::{resample_runs, trimmed_std};
use super::{covariance_matrix, params_of};
use crate::calib::{CenterMode, RangeModel};
use crate::camera::ModelKind;
use crate::error::{Error, Result};
use crate::geometry::lines::tangent_basis;
use crate::obs::{Observations, View};
use crate::refine::model::{I_C, I_DIR, I_FU, I_FV, I_O, I_RB, I_RS, I_SKEW, I_U0, I_V0};
use crate::{calibrate, Calibration, Options};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Bootstrap settings.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct BootstrapOptions {
    /// Number of resamples.
    pub samples: usize,
    /// Seed of the resampling (results do not depend on the thread count).
    pub seed: u64,
    /// Warn when bootstrap and formal std differ by more than this factor.
    pub warn_ratio: f64,
    /// Views drawn per resample, as a multiple `K` of the view count (the m-out-of-n bootstrap
    /// with `m = K n`); deviations from the full-data estimate are scaled by `sqrt(K)`. `K = 1` is
    /// the classical bootstrap. With `K = 2` each view's count has variance 1/2 instead of 1,
    /// which halves the inflation of weakly determined parameters by resamples that lack the few
    /// views informing them (docs/validation.md: with K = 1 the mean bootstrap std is up to 1.5x
    /// the formal std and the spread over seeds on an invisible-beam rig, with K = 2 within 15 %).
    #[serde(default = "default_oversample")]
    pub oversample: usize,
    /// Re-decide the outliers in every resample (the whole robust pipeline, the unconditional
    /// bootstrap). Default false: resamples keep the full fit's decisions (module docs).
    #[serde(default)]
    pub refit_outliers: bool,
}

fn nan() -> f64 {
    f64::NAN
}

fn default_oversample() -> usize {
    2
}

impl Default for BootstrapOptions {
    fn default() -> Self {
        Self {
            samples: 200,
            seed: 1,
            warn_ratio: 2.0,
            oversample: default_oversample(),
            refit_outliers: false,
        }
    }
}

/// One parameter: estimate, formal std, bootstrap std.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ParamSpread {
    /// Parameter name (as in the result file).
    pub name: String,
    /// Unit of the numbers.
    pub unit: String,
    /// Estimate on all views.
    pub estimate: f64,
    /// Formal std of the full-data calibration.
    pub formal_std: f64,
    /// Standard deviation of the resamples within 5 robust sigmas of their median: a few
    /// resamples that miss the views near the image corners can blow up weakly determined terms
    /// (`l2`) without saying anything about the full data set.
    pub bootstrap_std: f64,
    /// Plain standard deviation of all resamples.
    pub bootstrap_raw_std: f64,
    /// `1.4826 * MAD` of the resamples.
    pub bootstrap_robust_std: f64,
    /// `bootstrap_std / formal_std`.
    pub ratio: f64,
    /// Leverage-corrected sandwich std (HC2, [`crate::refine::influence`]): the case-resampling
    /// variance to first order, from each view's score at the full-data fit, without resampling
    /// noise or the resamples' non-linearity; `NaN` when it cannot be formed.
    #[serde(default = "nan")]
    pub sandwich_std: f64,
    /// Ratio beyond the warning factor either way.
    pub disagrees: bool,
}

/// Bootstrap outcome.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BootstrapReport {
    /// Resamples drawn.
    pub samples: usize,
    /// Resamples whose calibration succeeded.
    pub succeeded: usize,
    /// Resamples whose calibration failed.
    pub failed: usize,
    /// Failure reasons and how often each occurred.
    pub failures: Vec<(String, usize)>,
    /// Seed of the resampling.
    pub seed: u64,
    /// Views drawn per resample / view count (see [`BootstrapOptions::oversample`]).
    #[serde(default = "default_oversample")]
    pub oversample: usize,
    /// Spread of every parameter: formal against bootstrap std.
    pub params: Vec<ParamSpread>,
    /// Where bootstrap and formal std differ by more than [`BootstrapOptions::warn_ratio`].
    pub warnings: Vec<String>,
}

#[derive(Clone, Copy)]
struct Spec {
    name: &'static str,
    unit: &'static str,
    idx: usize,
    factor: f64,
}

fn specs(base: &Calibration, opts: &Options) -> Vec<Spec> {
    let sp = |name, unit, idx, factor| Spec {
        name,
        unit,
        idx,
        factor,
    };
    let mut v = vec![sp("fx", "px", I_FU, 1.0), sp("fy", "px", I_FV, 1.0)];
    if opts.model.estimate_skew {
        v.push(sp("skew", "px", I_SKEW, 1.0));
    }
    v.extend([sp("cx", "px", I_U0, 1.0), sp("cy", "px", I_V0, 1.0)]);
    let s = base.covariance_scale;
    match base.camera.model {
        ModelKind::Division => {
            if opts.model.center == CenterMode::Free {
                v.push(sp("du", "px", I_C + 2, 1.0));
                v.push(sp("dv", "px", I_C + 3, 1.0));
            }
            v.push(sp("l1", "px^-2", I_C, 1.0 / (s * s)));
            if opts.model.two_coeffs {
                v.push(sp("l2", "px^-4", I_C + 1, 1.0 / s.powi(4)));
            }
        }
        ModelKind::Brown => {
            for (k, n) in ["k1", "k2", "p1", "p2", "k3"].into_iter().enumerate() {
                v.push(sp(n, "", I_C + k, 1.0));
            }
        }
    }
    if base.laser.is_some() {
        let deg = 180.0 / std::f64::consts::PI;
        v.extend([
            sp("Ox", "mm", I_O, 1.0),
            sp("Oy", "mm", I_O + 1, 1.0),
            sp("Oz", "mm", I_O + 2, 1.0),
            sp("dir_a", "deg", I_DIR, deg),
            sp("dir_b", "deg", I_DIR + 1, deg),
        ]);
        if matches!(
            opts.range_model,
            RangeModel::Scale | RangeModel::OffsetScale
        ) {
            v.push(sp("range_scale", "", I_RS, 1.0));
        }
        if matches!(
            opts.range_model,
            RangeModel::Offset | RangeModel::OffsetScale
        ) {
            v.push(sp("range_offset_mm", "mm", I_RB, 1.0));
        }
    }
    v
}

/// Values of the reported parameters of `cal` (the direction as tangent angles about `d_ref`, in
/// degrees); `None` when the laser is missing but wanted.
pub fn param_values(
    cal: &Calibration,
    base: &Calibration,
    opts: &Options,
) -> Option<Vec<(String, f64)>> {
    let g = params_of(cal);
    let d_ref = base
        .laser
        .as_ref()
        .map(|l| Vector3::from(l.direction).normalize());
    let mut out = Vec::new();
    for s in specs(base, opts) {
        let v = if s.idx == I_DIR || s.idx == I_DIR + 1 {
            let d = Vector3::from(cal.laser.as_ref()?.direction).normalize();
            let dr = d_ref?;
            let (b1, b2) = tangent_basis(&dr);
            let b = if s.idx == I_DIR { b1 } else { b2 };
            b.dot(&(d - dr)) * s.factor
        } else if s.idx >= I_O && cal.laser.is_none() {
            return None;
        } else if s.idx == I_RS {
            g[s.idx] + 1.0
        } else {
            g[s.idx] * s.factor
        };
        out.push((s.name.to_string(), v));
    }
    Some(out)
}

/// `{:.4}`, or `{:.3e}` for values too small for it (distortion coefficients in px^-2, px^-4).
fn num(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-2 {
        format!("{x:.3e}")
    } else {
        format!("{x:.4}")
    }
}

fn mix(seed: u64, i: u64) -> u64 {
    // splitmix64 of (seed, i): independent streams per resample, whatever the thread count
    let mut z = seed
        ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0x632B_E59B_D9B4_E019);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Resample `n` views with replacement (duplicates renamed `name#2`, `name#3`, ...).
pub fn resample(obs: &Observations, seed: u64, i: u64) -> Observations {
    resample_m(obs, seed, i, obs.views.len())
}

/// Draw `m` views with replacement from the `n` of `obs` (duplicates renamed as in [`resample`]).
pub fn resample_m(obs: &Observations, seed: u64, i: u64, m: usize) -> Observations {
    let n = obs.views.len();
    let mut rng = Pcg64::seed_from_u64(mix(seed, i));
    let mut count = vec![0usize; n];
    let mut views: Vec<View> = Vec::with_capacity(m);
    for _ in 0..m {
        let k = rng.random_range(0..n);
        count[k] += 1;
        let mut v = obs.views[k].clone();
        if count[k] > 1 {
            v.name = format!("{}#{}", v.name, count[k]);
        }
        views.push(v);
    }
    Observations {
        image_size: obs.image_size,
        board: obs.board,
        views,
    }
}

/// Bootstrap over views. `base` is the calibration of all views with the same options (its formal
/// std is the one compared). Resamples that cannot be calibrated are counted by reason, not fatal.
pub fn bootstrap(
    obs: &Observations,
    opts: &Options,
    base: &Calibration,
    b: &BootstrapOptions,
) -> Result<BootstrapReport> {
    bootstrap_with_progress(obs, opts, base, b, &|| {})
}

/// [`bootstrap`], calling `done()` once per resample as it finishes (from the worker threads: a
/// progress bar's `inc`). The result does not depend on it.
pub fn bootstrap_with_progress(
    obs: &Observations,
    opts: &Options,
    base: &Calibration,
    b: &BootstrapOptions,
    done: &(dyn Fn() + Sync),
) -> Result<BootstrapReport> {
    if b.samples < 2 {
        return Err(Error::Invalid(format!(
            "--bootstrap {}: need at least 2 resamples (100-200 for a std good to 5-7 %)",
            b.samples
        )));
    }
    if obs.views.len() < 3 {
        return Err(Error::TooFewViews {
            usable: obs.views.len(),
            needed: 3,
            hint: "the bootstrap resamples the views of a calibration".into(),
        });
    }
    // the sandwich needs the refined solution, which `base` does not carry: one more calibration
    let sandwich = crate::calib::calibrate_with_sandwich(obs, opts)
        .ok()
        .and_then(|(_, s)| s);
    let cov = covariance_matrix(base).ok_or_else(|| {
        Error::Invalid("the base calibration has no covariance in the expected layout".into())
    })?;
    let specs = specs(base, opts);
    let base_vals = param_values(base, base, opts)
        .ok_or_else(|| Error::Invalid("base calibration lacks its laser".into()))?;
    let k_over = b.oversample.max(1);
    let (pool, ropts) = if b.refit_outliers {
        (obs.clone(), opts.clone())
    } else {
        conditioned(obs, base, opts)
    };
    let m = k_over * pool.views.len();
    let scale = (k_over as f64).sqrt();
    let (ok, failures) = resample_runs(&pool, b.samples, b.seed, m, done, |o| {
        let cal = calibrate(o, &ropts).map_err(|e| match e {
            Error::TooFewViews { .. } => "too few usable views".to_string(),
            Error::Degenerate { what, .. } => format!("degenerate: {what}"),
            e => e.to_string(),
        })?;
        let mut v = param_values(&cal, base, opts)
            .ok_or_else(|| "laser not calibrated in the resample".to_string())?;
        if v.iter().any(|x| !x.1.is_finite()) {
            return Err("non-finite parameter".into());
        }
        // m = K n views estimate with 1/K of the variance: scale the deviation back to n
        for (x, b0) in v.iter_mut().zip(&base_vals) {
            x.1 = b0.1 + scale * (x.1 - b0.1);
        }
        Ok(v)
    });
    let rows = specs
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let vals: Vec<f64> = ok.iter().map(|v| v[k].1).collect();
            let formal = cov[(s.idx, s.idx)].max(0.0).sqrt() * s.factor.abs();
            let sandwich = sandwich.as_ref().map_or(f64::NAN, |w| {
                w.hc2[(s.idx, s.idx)].max(0.0).sqrt() * s.factor.abs()
            });
            ParamSpread::of(
                s.name,
                s.unit,
                base_vals[k].1,
                formal,
                sandwich,
                &vals,
                b.warn_ratio,
            )
        })
        .collect();
    Ok(BootstrapReport::gather(b, k_over, ok.len(), rows, failures))
}

/// The views and options of a bootstrap conditional on the inlier set of `base` (the
/// full-data calibration of `obs` with `opts`): the views `base` rejected are left out, each
/// other view keeps only the spot and range `base` used, and the resamples' options keep every
/// datum (`reject_outliers` off: no start, no screen, no data snooping per resample). A view of
/// `obs` that `base` does not name is kept as it is.
pub(crate) fn conditioned(
    obs: &Observations,
    base: &Calibration,
    opts: &Options,
) -> (Observations, Options) {
    // `calibrate` writes one view entry per input view, in order: pair by index, so that two
    // views of the same name keep their own decisions. A `base` of other observations (another
    // view count) falls back to the names.
    let by_name: BTreeMap<&str, &crate::calib::ViewResult> =
        base.views.iter().map(|v| (v.name.as_str(), v)).collect();
    let same_views = base.views.len() == obs.views.len()
        && base
            .views
            .iter()
            .zip(&obs.views)
            .all(|(r, v)| r.name == v.name);
    let views = obs
        .views
        .iter()
        .enumerate()
        .filter_map(|(i, v)| {
            let r = if same_views {
                base.views.get(i)
            } else {
                by_name.get(v.name.as_str()).copied()
            };
            let Some(r) = r else {
                return Some(v.clone());
            };
            if !r.used {
                return None;
            }
            let mut v = v.clone();
            if !r.spot_used {
                v.laser_px = None;
                v.laser_px_cov = None;
            }
            if !r.range_used {
                v.range_mm = None;
            }
            Some(v)
        })
        .collect();
    let pool = Observations {
        image_size: obs.image_size,
        board: obs.board,
        views,
    };
    let ropts = Options {
        reject_outliers: false,
        ..opts.clone()
    };
    (pool, ropts)
}

impl ParamSpread {
    /// The row of one parameter from its resampled values ([`trimmed_std`]), its estimate and
    /// its formal std; `disagrees` when the ratio is beyond `warn_ratio` either way.
    pub(crate) fn of(
        name: &str,
        unit: &str,
        estimate: f64,
        formal_std: f64,
        sandwich_std: f64,
        vals: &[f64],
        warn_ratio: f64,
    ) -> Self {
        let (bs, raw, rb) = trimmed_std(vals);
        let ratio = bs / formal_std;
        ParamSpread {
            name: name.to_string(),
            unit: unit.to_string(),
            estimate,
            formal_std,
            bootstrap_std: bs,
            bootstrap_raw_std: raw,
            bootstrap_robust_std: rb,
            ratio,
            sandwich_std,
            disagrees: ratio.is_finite() && (ratio > warn_ratio || ratio < 1.0 / warn_ratio),
        }
    }

    /// The warning of a row that disagrees.
    fn warning(&self) -> Option<String> {
        self.disagrees.then(|| {
            format!(
                "{}: bootstrap std {} {} is {:.1}x the formal std {}: {}",
                self.name,
                num(self.bootstrap_std),
                self.unit,
                self.ratio,
                num(self.formal_std),
                if self.ratio > 1.0 {
                    "the formal uncertainty is too optimistic (board flex, corner bias, a model error or outliers); quote the bootstrap"
                } else {
                    "the formal uncertainty is pessimistic here (few views or a noise level over-estimated)"
                }
            )
        })
    }
}

impl BootstrapReport {
    /// The report of the rows, with a warning per disagreeing row and one for the resamples
    /// that failed (counted by reason, most frequent first).
    pub(crate) fn gather(
        b: &BootstrapOptions,
        oversample: usize,
        succeeded: usize,
        params: Vec<ParamSpread>,
        failures: BTreeMap<String, usize>,
    ) -> Self {
        let mut warnings: Vec<String> = params.iter().filter_map(ParamSpread::warning).collect();
        let failed: usize = failures.values().sum();
        if failed > 0 {
            warnings.push(format!(
                "{failed} of {} resamples could not be calibrated (excluded): {}",
                b.samples,
                failures
                    .iter()
                    .map(|(k, v)| format!("{v} x {k}"))
                    .collect::<Vec<_>>()
                    .join("; ")
            ));
        }
        let mut failures: Vec<(String, usize)> = failures.into_iter().collect();
        failures.sort_by_key(|f| std::cmp::Reverse(f.1));
        BootstrapReport {
            samples: b.samples,
            succeeded,
            failed,
            failures,
            seed: b.seed,
            oversample,
            params,
            warnings,
        }
    }
}

impl BootstrapReport {
    /// Plain-text table: parameter, estimate, formal std, bootstrap std, ratio.
    pub fn table(&self) -> String {
        let mut s = format!(
            "bootstrap: {} resamples of {}x the views ({} failed), seed {}\n{:<16} {:>14} {:>12} {:>12} {:>7} {:>12}\n",
            self.samples,
            self.oversample,
            self.failed,
            self.seed,
            "parameter",
            "estimate",
            "formal std",
            "boot std",
            "ratio",
            "sandwich std"
        );
        for p in &self.params {
            s.push_str(&format!(
                "{:<16} {:>14.6e} {:>12.4e} {:>12.4e} {:>6.2}{} {:>12.4e}\n",
                format!("{} {}", p.name, p.unit).trim(),
                p.estimate,
                p.formal_std,
                p.bootstrap_std,
                p.ratio,
                if p.disagrees { " !" } else { "  " },
                p.sandwich_std
            ));
        }
        for w in &self.warnings {
            s.push_str(&format!("warning: {w}\n"));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows of every laser kind flag a ratio beyond the warning ratio either way, warn once
    /// per flagged row, and count the failed resamples by reason.
    #[test]
    fn rows_flag_ratios_beyond_the_warning_ratio_both_ways() {
        let b = BootstrapOptions {
            samples: 10,
            seed: 3,
            ..Default::default()
        };
        let w = b.warn_ratio;
        let spread = |s: f64| -> Vec<f64> { (0..8).map(|i| s * [-1.0, 1.0][i % 2]).collect() };
        let rows: Vec<ParamSpread> = [1.0, 1.1 * w, 0.9 / w]
            .iter()
            .enumerate()
            .map(|(k, &s)| {
                ParamSpread::of(&format!("r{k}"), "deg", 0.0, 1.0, f64::NAN, &spread(s), w)
            })
            .collect();
        let flags: Vec<bool> = rows.iter().map(|p| p.disagrees).collect();
        assert_eq!(flags, [false, true, true]);
        let mut failures = BTreeMap::new();
        failures.insert("degenerate: plane".to_string(), 2);
        let r = BootstrapReport::gather(&b, 1, 8, rows, failures);
        assert_eq!((r.failed, r.succeeded), (2, 8));
        assert_eq!(r.warnings.len(), 3, "{:?}", r.warnings);
        assert!(r.warnings[0].starts_with("r1: ") && r.warnings[0].contains("quote the bootstrap"));
        assert!(r.warnings[1].starts_with("r2: ") && r.warnings[1].contains("pessimistic"));
        assert!(
            r.warnings[2].contains("2 x degenerate: plane"),
            "{}",
            r.warnings[2]
        );
        let t = r.table();
        assert!(
            t.contains("10 resamples of 1x the views (2 failed), seed 3"),
            "{t}"
        );
    }

    /// Two views of one name keep their own decisions: the full fit sets aside the gross range
    /// planted on the second, and only that range leaves the conditional pool (pairing by name
    /// gave the first view the second's decision and dropped its good range too).
    #[test]
    fn the_conditional_pool_pairs_views_by_index_under_duplicate_names() {
        let rig = crate::sim::Rig::table2();
        let Some((mut obs, _)) = rig.simulate(12, crate::sim::Noise::new(0.3, 0.3, 1.0), 5, false)
        else {
            panic!("simulated set");
        };
        obs.views[1].name = obs.views[0].name.clone();
        if let Some(r) = obs.views[1].range_mm.as_mut() {
            *r += 400.0;
        }
        let opts = Options::default();
        let base = match crate::calibrate(&obs, &opts) {
            Ok(c) => c,
            Err(e) => panic!("calibrate: {e}"),
        };
        assert!(base.views[0].range_used && !base.views[1].range_used);
        let (pool, _) = conditioned(&obs, &base, &opts);
        assert_eq!(pool.views.len(), obs.views.len());
        assert!(pool.views[0].range_mm.is_some());
        assert!(pool.views[1].range_mm.is_none());
        let kept = pool.views.iter().filter(|v| v.range_mm.is_some()).count();
        assert_eq!(kept, 11);
    }
}
