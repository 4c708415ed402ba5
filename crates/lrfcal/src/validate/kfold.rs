//! K-fold and leave-one-out cross-validation over views.

use super::holdout::{predict_view, HeldOutView};
use super::stats::{rms, robust_scale};
use super::{check_training, min_views, permutation, subset};
use crate::error::{Error, Result};
use crate::obs::Observations;
use crate::{calibrate, Options};
use rayon::prelude::*;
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
    pub folds: usize,
    /// Every view, in the input order.
    pub views: Vec<HeldOutView>,
    /// RMS over all held-out corners (px).
    pub corner_rms_px: Option<f64>,
    /// RMS of the held-out range residuals (mm), all views and without the flagged ones.
    pub range_rms_mm: Option<f64>,
    pub range_rms_unflagged_mm: Option<f64>,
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
    let n = obs.views.len();
    if k.folds < 2 {
        return Err(Error::Invalid(format!(
            "--folds {}: need at least 2 folds (or --folds {n} for leave-one-out)",
            k.folds
        )));
    }
    if k.folds > n {
        return Err(Error::Invalid(format!(
            "--folds {} is larger than the {n} views; use at most {n} (leave-one-out)",
            k.folds
        )));
    }
    let need = min_views(obs, opts);
    let held = n.div_ceil(k.folds);
    check_training(
        n - held,
        need,
        &format!(
            "{} folds hold out up to {held} of {n} views, leaving {} to calibrate; a calibration needs {need}, so hold-out needs at least {} views (add views or use more folds)",
            k.folds,
            n - held,
            need + 1
        ),
    )?;
    let perm = permutation(n, k.seed);
    let mut fold_of = vec![0; n];
    for (j, &i) in perm.iter().enumerate() {
        fold_of[i] = j % k.folds;
    }
    type FoldOut = (Vec<HeldOutView>, Option<(usize, String)>);
    let per_fold: Vec<FoldOut> = (0..k.folds)
        .into_par_iter()
        .map(|f| {
            let train: Vec<usize> = (0..n).filter(|&i| fold_of[i] != f).collect();
            let test: Vec<usize> = (0..n).filter(|&i| fold_of[i] == f).collect();
            match calibrate(&subset(obs, &train), opts) {
                Ok(cal) => (
                    test.iter()
                        .map(|&i| predict_view(&cal, &obs.board, &obs.views[i], f))
                        .collect(),
                    None,
                ),
                Err(e) => (
                    test.iter()
                        .map(|&i| HeldOutView {
                            name: obs.views[i].name.clone(),
                            fold: f,
                            n_corners: obs.views[i].n_corners(),
                            range_mm: obs.views[i].range_mm,
                            error: Some(format!("calibration without this fold failed: {e}")),
                            ..Default::default()
                        })
                        .collect(),
                    Some((f, e.to_string())),
                ),
            }
        })
        .collect();
    let mut views: Vec<Option<HeldOutView>> = vec![None; n];
    let mut failed_folds = Vec::new();
    for (f, (hv, err)) in per_fold.into_iter().enumerate() {
        let test: Vec<usize> = (0..n).filter(|&i| fold_of[i] == f).collect();
        for (i, v) in test.into_iter().zip(hv) {
            views[i] = Some(v);
        }
        failed_folds.extend(err);
    }
    let mut views: Vec<HeldOutView> = views.into_iter().flatten().collect();
    flag(&mut views, k.flag_z);
    let (mut c2, mut nc) = (0.0, 0usize);
    for v in &views {
        if let Some(r) = v.corner_rms_px {
            c2 += r * r * v.n_corners as f64;
            nc += v.n_corners;
        }
    }
    let col = |f: fn(&HeldOutView) -> Option<f64>, skip_flagged: bool| {
        rms(&views
            .iter()
            .filter(|v| !skip_flagged || v.flags.is_empty())
            .filter_map(f)
            .collect::<Vec<_>>())
    };
    Ok(KFoldReport {
        folds: k.folds,
        corner_rms_px: (nc > 0).then(|| (c2 / nc as f64).sqrt()),
        range_rms_mm: col(|v| v.range_residual_mm, false),
        range_rms_unflagged_mm: col(|v| v.range_residual_mm, true),
        spot_rms_px: col(|v| v.spot_residual_px, false),
        plane_rms_mm: col(|v| v.plane_rms_mm, false),
        flagged: views
            .iter()
            .filter(|v| !v.flags.is_empty())
            .map(|v| v.name.clone())
            .collect(),
        views,
        failed_folds,
    })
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
