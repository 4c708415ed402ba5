//! The resampling core of every validation, for every laser kind: which views a fold holds out,
//! which views a split-half puts in each half, which views a bootstrap resample draws, and how the
//! outcomes are gathered (held-out views in input order, failures by reason, the trimmed spread).
//! [`super::kfold`], [`super::split_half`] and [`super::bootstrap`] (1-D beam) and
//! [`super::kfold_scans`], [`super::split_half_scans`] and [`super::bootstrap_scans`] (2-D / 3-D)
//! differ only in the calibration they run and in what they compare.

use super::holdout::HeldOutView;
use super::kfold::{flag, KFoldReport};
use super::stats::{rms, robust_scale, std_dev};
use super::{check_training, permutation, resample_m, subset};
use crate::error::{Error, Result};
use crate::obs::Observations;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Check a K-fold request on `n` views whose calibration needs `need` views.
pub(crate) fn check_folds(n: usize, folds: usize, need: usize) -> Result<()> {
    if folds < 2 {
        return Err(Error::Invalid(format!(
            "--folds {folds}: need at least 2 folds (or --folds {n} for leave-one-out)"
        )));
    }
    if folds > n {
        return Err(Error::Invalid(format!(
            "--folds {folds} is larger than the {n} views; use at most {n} (leave-one-out)"
        )));
    }
    let held = n.div_ceil(folds);
    check_training(
        n - held,
        need,
        &format!(
            "{folds} folds hold out up to {held} of {n} views, leaving {} to calibrate; a calibration needs {need}, so hold-out needs at least {} views (add views or use more folds)",
            n - held,
            need + 1
        ),
    )
}

/// Each view's fold: the views shuffled by `seed`, then dealt round-robin into `folds` groups.
pub(crate) fn fold_of(n: usize, folds: usize, seed: u64) -> Vec<usize> {
    let mut fold_of = vec![0; n];
    for (j, &i) in permutation(n, seed).iter().enumerate() {
        fold_of[i] = j % folds;
    }
    fold_of
}

/// Run the folds in parallel: fold `f` calibrates the other folds' views with `calibrate` and
/// predicts each of its own views `i` with `predict(&cal, i, f)`. Returns every view in input
/// order (a view of a fold whose calibration failed carries the error) and the failed folds.
pub(crate) fn held_out<C>(
    obs: &Observations,
    folds: usize,
    seed: u64,
    calibrate: impl Fn(&Observations) -> Result<C> + Sync,
    predict: impl Fn(&C, usize, usize) -> HeldOutView + Sync,
) -> (Vec<HeldOutView>, Vec<(usize, String)>) {
    let n = obs.views.len();
    let fold_of = fold_of(n, folds, seed);
    type FoldOut = (Vec<(usize, HeldOutView)>, Option<(usize, String)>);
    let per_fold: Vec<FoldOut> = (0..folds)
        .into_par_iter()
        .map(|f| {
            let train: Vec<usize> = (0..n).filter(|&i| fold_of[i] != f).collect();
            let test = (0..n).filter(|&i| fold_of[i] == f);
            match calibrate(&subset(obs, &train)) {
                Ok(cal) => (test.map(|i| (i, predict(&cal, i, f))).collect(), None),
                Err(e) => {
                    let failed = |i: usize| HeldOutView {
                        name: obs.views[i].name.clone(),
                        fold: f,
                        n_corners: obs.views[i].n_corners(),
                        range_mm: obs.views[i].range_mm,
                        error: Some(format!("calibration without this fold failed: {e}")),
                        ..Default::default()
                    };
                    (
                        test.map(|i| (i, failed(i))).collect(),
                        Some((f, e.to_string())),
                    )
                }
            }
        })
        .collect();
    let mut views: Vec<Option<HeldOutView>> = vec![None; n];
    let mut failed_folds = Vec::new();
    for (hv, err) in per_fold {
        for (i, v) in hv {
            views[i] = Some(v);
        }
        failed_folds.extend(err);
    }
    (views.into_iter().flatten().collect(), failed_folds)
}

impl KFoldReport {
    /// The report of held-out views: outlying views flagged (robust z-score above `flag_z`), the
    /// RMS of every error the views have (a column no view has is `None`).
    pub(crate) fn gather(
        folds: usize,
        mut views: Vec<HeldOutView>,
        failed_folds: Vec<(usize, String)>,
        flag_z: f64,
    ) -> Self {
        flag(&mut views, flag_z);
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
        KFoldReport {
            folds,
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
        }
    }
}

/// Split `r` of a split-half: the views shuffled by `seed + r`, the first `n / 2` and the rest,
/// each in input order.
pub(crate) fn halves(n: usize, seed: u64, r: usize) -> [Vec<usize>; 2] {
    let p = permutation(n, seed.wrapping_add(r as u64));
    let mut a = p[..n / 2].to_vec();
    let mut b = p[n / 2..].to_vec();
    a.sort_unstable();
    b.sort_unstable();
    [a, b]
}

/// Calibrate both halves of `repeats` random splits (all halves in parallel): per split, both
/// results or the first error.
pub(crate) fn split_pairs<C: Send>(
    obs: &Observations,
    seed: u64,
    repeats: usize,
    calibrate: impl Fn(&Observations) -> Result<C> + Sync,
) -> Vec<Result<(C, C)>> {
    let n = obs.views.len();
    let jobs: Vec<(usize, usize)> = (0..repeats).flat_map(|r| [(r, 0), (r, 1)]).collect();
    let cals: Vec<Result<C>> = jobs
        .par_iter()
        .map(|&(r, h)| calibrate(&subset(obs, &halves(n, seed, r)[h])))
        .collect();
    let mut it = cals.into_iter();
    (0..repeats)
        .map(|_| match (it.next(), it.next()) {
            (Some(Ok(a)), Some(Ok(b))) => Ok((a, b)),
            (Some(Err(e)), _) | (_, Some(Err(e))) => Err(e),
            _ => Err(Error::Invalid("missing result".into())),
        })
        .collect()
}

/// Run `samples` bootstrap resamples in parallel: resample `i` draws `m` views with replacement
/// ([`resample_m`] with `seed`, so the same for any thread count) and gives them to `run`, then
/// `done()` is called. Returns the outcomes that succeeded (in resample order) and how often
/// each failure reason occurred.
pub(crate) fn resample_runs<T: Send>(
    obs: &Observations,
    samples: usize,
    seed: u64,
    m: usize,
    done: &(dyn Fn() + Sync),
    run: impl Fn(&Observations) -> std::result::Result<T, String> + Sync,
) -> (Vec<T>, BTreeMap<String, usize>) {
    let runs: Vec<std::result::Result<T, String>> = (0..samples as u64)
        .into_par_iter()
        .map(|i| {
            let r = run(&resample_m(obs, seed, i, m));
            done();
            r
        })
        .collect();
    let mut failures: BTreeMap<String, usize> = BTreeMap::new();
    let mut ok = Vec::new();
    for r in runs {
        match r {
            Ok(v) => ok.push(v),
            Err(e) => *failures.entry(e).or_default() += 1,
        }
    }
    (ok, failures)
}

/// The spread of resampled values: `(trimmed, raw, robust)`, where `trimmed` is the standard
/// deviation of the values within 5 robust sigmas of their median (a few resamples that miss the
/// views informing a weak direction can blow it up without saying anything about the full data),
/// `raw` the plain standard deviation and `robust` `1.4826 * MAD`.
pub(crate) fn trimmed_std(vals: &[f64]) -> (f64, f64, f64) {
    let raw = std_dev(vals);
    let (med, rb) = robust_scale(vals);
    if rb > 0.0 {
        let kept: Vec<f64> = vals
            .iter()
            .copied()
            .filter(|x| (x - med).abs() <= 5.0 * rb)
            .collect();
        (std_dev(&kept), raw, rb)
    } else {
        (raw, raw, rb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folds_cover_every_view_once_and_are_balanced() {
        let f = fold_of(23, 5, 7);
        let mut count = [0usize; 5];
        for &k in &f {
            count[k] += 1;
        }
        assert_eq!(count.iter().sum::<usize>(), 23);
        assert!(count.iter().all(|&c| c == 4 || c == 5), "{count:?}");
        assert_ne!(fold_of(23, 5, 8), f, "the seed shuffles the folds");
    }

    #[test]
    fn halves_are_disjoint_sorted_and_complete() {
        let [a, b] = halves(11, 3, 2);
        assert_eq!((a.len(), b.len()), (5, 6));
        let mut all: Vec<usize> = a.iter().chain(&b).copied().collect();
        assert!(a.windows(2).all(|w| w[0] < w[1]) && b.windows(2).all(|w| w[0] < w[1]));
        all.sort_unstable();
        assert_eq!(all, (0..11).collect::<Vec<_>>());
    }

    #[test]
    fn trimmed_std_leaves_out_a_blown_up_resample() {
        let mut v: Vec<f64> = (0..40).map(|i| (i % 5) as f64).collect();
        let (t0, r0, _) = trimmed_std(&v);
        assert!((t0 - r0).abs() < 1e-12, "nothing to trim: {t0} vs {r0}");
        v.push(1e3);
        let (t, raw, rb) = trimmed_std(&v);
        assert!(raw > 100.0, "{raw}");
        assert!((t - t0).abs() < 0.05, "{t} vs {t0}");
        assert!(rb > 0.0);
    }

    #[test]
    fn check_folds_rejects_too_few_and_too_many() {
        assert!(check_folds(10, 1, 3).is_err());
        assert!(check_folds(10, 11, 3).is_err());
        assert!(matches!(
            check_folds(4, 2, 3),
            Err(Error::TooFewViews { .. })
        ));
        assert!(check_folds(10, 10, 3).is_ok());
    }
}
