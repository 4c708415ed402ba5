//! K-fold and leave-one-out cross-validation over views.

use super::holdout::{predict_view, HeldOutView};
use super::min_views;
use super::resampling::{check_folds, held_out};
use super::stats::robust_scale;
use crate::error::Result;
use crate::obs::Observations;
use crate::{calibrate, Options};
use serde::{Deserialize, Serialize};

/// K-fold settings.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct KFoldOptions {
    /// Number of folds (`n` views: leave-one-out).
    pub folds: usize,
    /// Seed of the assignment of views to folds.
    pub seed: u64,
    /// Robust z-score above which a held-out error is flagged.
    pub flag_z: f64,
}

impl Default for KFoldOptions {
    fn default() -> Self {
        Self {
            folds: 10,
            seed: 1,
            flag_z: 4.0,
        }
    }
}

/// Held-out prediction errors, per view and overall.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct KFoldReport {
    /// Folds run.
    pub folds: usize,
    /// Every view, in the input order.
    pub views: Vec<HeldOutView>,
    /// RMS over all held-out corners (px).
    pub corner_rms_px: Option<f64>,
    /// RMS of the held-out range residuals (mm), all views and without the flagged ones.
    pub range_rms_mm: Option<f64>,
    /// RMS of the held-out range residuals without the flagged views (mm).
    pub range_rms_unflagged_mm: Option<f64>,
    /// RMS of the held-out spot residuals (px).
    pub spot_rms_px: Option<f64>,
    /// 2-D/3-D: RMS point-to-plane distance over the held-out views (mm).
    pub plane_rms_mm: Option<f64>,
    /// Names of the flagged views.
    pub flagged: Vec<String>,
    /// Folds whose training calibration failed: `(fold, error)`.
    pub failed_folds: Vec<(usize, String)>,
}

/// Flag the views whose held-out error is an outlier by a robust z-score (median and MAD over the
/// views, with a floor on the scale so quantised data do not flag everything).
pub(crate) fn flag(views: &mut [HeldOutView], z: f64) {
    type Get = fn(&HeldOutView) -> Option<f64>;
    let metrics: [(&str, Get, f64, bool); 4] = [
        ("corner RMS", |v| v.corner_rms_px, 0.02, true),
        ("range residual", |v| v.range_residual_mm, 0.5, false),
        ("spot residual", |v| v.spot_residual_px, 0.05, true),
        ("point-to-plane RMS", |v| v.plane_rms_mm, 0.5, true),
    ];
    for (name, get, floor, one_sided) in metrics {
        let vals: Vec<f64> = views.iter().filter_map(get).collect();
        if vals.len() < 5 {
            continue;
        }
        let (med, s) = robust_scale(&vals);
        let s = s.max(floor);
        for v in views.iter_mut() {
            let Some(x) = get(v) else { continue };
            let score = if one_sided {
                (x - med) / s
            } else {
                (x - med).abs() / s
            };
            if score > z && (!one_sided || x > 1.5 * med) {
                v.flags.push(format!(
                    "held-out {name} {x:.3} is {score:.1} robust sigmas from the median {med:.3}"
                ));
            }
        }
    }
}

/// K-fold cross-validation: the views are shuffled (seeded) into `folds` groups; each group is
/// predicted by a calibration of the others with the same options. Folds run in parallel.
///
/// Errors: fewer than 2 folds, more folds than views, or training sets smaller than a calibration
/// needs (3 views; 6 with ranges for an invisible beam).
pub fn kfold(obs: &Observations, opts: &Options, k: &KFoldOptions) -> Result<KFoldReport> {
    check_folds(obs.views.len(), k.folds, min_views(obs, opts))?;
    let (views, failed) = held_out(
        obs,
        k.folds,
        k.seed,
        |train| calibrate(train, opts),
        |cal, i, f| predict_view(cal, &obs.board, &obs.views[i], f),
    );
    Ok(KFoldReport::gather(k.folds, views, failed, k.flag_z))
}

/// Leave-one-out: [`kfold`] with one fold per view.
pub fn leave_one_out(obs: &Observations, opts: &Options) -> Result<KFoldReport> {
    kfold(
        obs,
        opts,
        &KFoldOptions {
            folds: obs.views.len(),
            ..Default::default()
        },
    )
}
