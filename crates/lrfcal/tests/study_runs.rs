//! Monte Carlo studies: efficiency against the Cramer-Rao bound on small trial counts,
//! determinism for a seed, independence of the thread count, and the outputs' shape.

use lrfcal::calib::CenterMode;
use lrfcal::study::{
    self, report, Estimator, StudyConfig, StudyKind, StudyResult, TrialRecord, COLUMNS,
};

fn small(kind: StudyKind, levels: Vec<f64>, trials: usize) -> StudyConfig {
    let mut c = StudyConfig::new(kind);
    c.levels = levels;
    c.trials = trials;
    c.seed = 42;
    c
}

fn run_with_threads(cfg: &StudyConfig, threads: usize) -> StudyResult {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| study::run_study(cfg, &|| {}))
        .expect("study runs")
}

#[test]
fn ml_is_near_the_bound_and_linear_is_finite() {
    let cfg = small(StudyKind::Noise, vec![0.3, 1.0], 16);
    let r = run_with_threads(&cfg, 2);
    assert_eq!(r.points.len(), 2);
    assert_eq!(r.trials.len(), 32);
    for p in &r.points {
        let ml = &p.estimators[0];
        assert_eq!(ml.estimator, Estimator::Ml);
        assert!(ml.n_ok >= 15, "ML failed on {} trials", ml.n_failed);
        for (k, c) in ml.cols.iter().enumerate() {
            // 16 trials: a ratio spread of ~+-35 %; an inefficient or biased estimator fails
            assert!(
                c.ratio > 0.5 && c.ratio < 1.5,
                "ML {} ratio {} at {} px",
                COLUMNS[k],
                c.ratio,
                p.point.x
            );
            assert!(c.ci[0] < c.ratio && c.ratio < c.ci[1]);
            assert!(c.bound_rms > 0.0 && c.bound_mean > 0.0 && c.bound_mean < c.bound_rms);
        }
        // the paper's cost is not better than ML on average over the columns
        let mean_ratio = |i: usize| p.estimators[i].cols.iter().map(|c| c.ratio).sum::<f64>() / 6.0;
        assert!(mean_ratio(1) > 0.9 * mean_ratio(0));
        // the linear stages: within the 3x target of issue 4 per column (they were 3-15x before
        // the geometric polish and the range-based focal length), and worse than the
        // refinement on average over the columns
        let lin = &p.estimators[2];
        assert_eq!(lin.estimator, Estimator::Linear);
        for (k, c) in lin.cols.iter().enumerate() {
            assert!(
                c.ratio.is_finite() && c.ratio > 0.5 && c.ratio < 3.0,
                "linear {} ratio {} at {} px",
                COLUMNS[k],
                c.ratio,
                p.point.x
            );
        }
        assert!(mean_ratio(2) > mean_ratio(0));
    }
    // the bound scales linearly with the pixel noise for the camera columns (ranges fixed at
    // 1 mm dominate less at high pixel noise, so only a loose check): 0.3 -> 1.0 px
    let b0 = r.points[0].bound[2].bound_rms;
    let b1 = r.points[1].bound[2].bound_rms;
    assert!(b1 / b0 > 2.5 && b1 / b0 < 4.0, "u0 bound {b0} -> {b1}");
}

/// Mean-error ratios (the paper's statistic, issue 4's "linear stages within 3x") of the linear
/// stages at one views point.
fn linear_mean_ratios(levels: Vec<f64>, trials: usize, seed: u64) -> Vec<(f64, [f64; 6])> {
    let mut cfg = small(StudyKind::Views, levels, trials);
    cfg.seed = seed;
    cfg.estimators = vec![Estimator::Linear];
    let r = run_with_threads(&cfg, 2);
    r.points
        .iter()
        .map(|p| {
            let lin = &p.estimators[0];
            assert_eq!(
                lin.n_failed, 0,
                "linear stages failed at {} views",
                p.point.x
            );
            (p.point.x, lin.cols.map(|c| c.mean_ratio))
        })
        .collect()
}

#[test]
fn linear_stages_within_3x_at_3_views() {
    // The hardest point of Figure 5: 3 views, where the closed form's focal length is
    // sometimes 10-150 % off (nearly parallel boards) and the ranges must place it. These 30
    // trials (seed 42) gave E_fu 9.10, E_fv 9.06, E_t 8.20 before the focal-scale fusion used
    // a-priori variances and an iterated correction, and 1.72 / 1.75 / 1.42 after. The mean
    // ratio's sampling error over 30 trials is ~0.3 (sd of a trial's ratio ~1.5), so 3 is
    // ~4 standard errors above the measured value and a regression to the old behaviour (a
    // single 30-150 % trial adds 1-5 to the mean) fails it.
    for (x, m) in linear_mean_ratios(vec![3.0], 30, 42) {
        for (k, r) in m.iter().enumerate() {
            assert!(
                r.is_finite() && *r > 0.3 && *r < 3.0,
                "linear {} mean ratio {r:.2} at {x} views",
                COLUMNS[k]
            );
        }
    }
}

#[test]
#[ignore = "100 trials x 3 points (~2 s CPU plus the bound); run with --ignored"]
fn linear_stages_within_3x_at_3_to_5_views_long() {
    // the documented run (docs/studies.md): 100 trials, seed 1 (the CLI's default); 3 views:
    // E_fu 1.85, E_t 1.86, the sampling error ~0.5 (heavy tails)
    for (x, m) in linear_mean_ratios(vec![3.0, 4.0, 5.0], 100, 1) {
        for (k, r) in m.iter().enumerate() {
            assert!(
                r.is_finite() && *r < 3.0,
                "linear {} mean ratio {r:.2} at {x} views",
                COLUMNS[k]
            );
        }
    }
}

#[test]
fn same_seed_same_csv_and_thread_count_does_not_matter() {
    let cfg = small(StudyKind::RangeNoise, vec![2.0, 10.0], 8);
    let a = run_with_threads(&cfg, 1);
    let b = run_with_threads(&cfg, 2);
    let c = run_with_threads(&cfg, 2);
    assert_eq!(a.trials, b.trials, "1 vs 2 threads");
    assert_eq!(report::summary_csv(&a), report::summary_csv(&b));
    assert_eq!(report::trials_csv(&a), report::trials_csv(&b));
    assert_eq!(report::summary_csv(&b), report::summary_csv(&c));
    assert_eq!(report::markdown(&a), report::markdown(&c));
    // another seed: other numbers
    let mut cfg2 = cfg.clone();
    cfg2.seed = 43;
    let d = run_with_threads(&cfg2, 2);
    assert_ne!(report::trials_csv(&a), report::trials_csv(&d));
}

#[test]
fn trial_seeds_are_distinct_and_index_derived() {
    let mut seen = std::collections::HashSet::new();
    for p in 0..20 {
        for t in 0..200 {
            assert!(seen.insert(study::trial_seed(1, p, t)));
        }
    }
    assert_ne!(study::trial_seed(1, 0, 0), study::trial_seed(2, 0, 0));
    // a trial alone reproduces its record inside a study
    let cfg = small(StudyKind::Views, vec![6.0], 3);
    let r = run_with_threads(&cfg, 2);
    let p = cfg.points()[0];
    let alone: TrialRecord = study::run_trial(&cfg, &cfg.rig(), &p, 2);
    assert_eq!(alone, r.trials[2]);
}

#[test]
fn range_noise_moves_the_translation_bound() {
    // paper Figure 6: range noise moves E_t (and the focal length, which the ranges pin)
    let cfg = small(StudyKind::RangeNoise, vec![1.0, 15.0], 4);
    let r = run_with_threads(&cfg, 2);
    let t0 = r.points[0].bound[4].bound_rms;
    let t1 = r.points[1].bound[4].bound_rms;
    assert!(t1 > 3.0 * t0, "E_t bound {t0} -> {t1}");
}

#[test]
fn tied_center_and_brown_model_run() {
    let mut cfg = small(StudyKind::Noise, vec![0.5], 6);
    cfg.center = CenterMode::Tied;
    cfg.estimators = vec![Estimator::Ml, Estimator::Brown];
    let r = run_with_threads(&cfg, 2);
    let p = &r.points[0];
    let ml = &p.estimators[0];
    let brown = &p.estimators[1];
    assert!(ml.n_ok >= 5 && brown.n_ok >= 5);
    for c in &ml.cols {
        assert!(c.ratio < 2.0, "{c:?}");
    }
    // no bound for the mis-specified Brown model, but errors and E_rp
    assert!(brown
        .cols
        .iter()
        .all(|c| c.ratio.is_nan() && c.mean.is_finite()));
    assert!(brown.e_rp[0] > 0.0 && brown.e_rp[0] < 2.0);
    let md = report::markdown(&r);
    assert!(md.contains("Table 4 comparison"));
}

#[test]
fn outputs_have_the_expected_shape() {
    let cfg = small(StudyKind::Noise, vec![0.5, 1.0], 4);
    let r = run_with_threads(&cfg, 2);
    let csv = report::summary_csv(&r);
    let lines: Vec<&str> = csv.lines().collect();
    let ncol = lines[0].split(',').count();
    // per point: 3 estimators x (6 + 2) rows + 6 bound rows
    assert_eq!(lines.len(), 1 + 2 * (3 * 8 + 6));
    assert!(lines.iter().all(|l| l.split(',').count() == ncol));
    let tcsv = report::trials_csv(&r);
    let tl: Vec<&str> = tcsv.lines().collect();
    assert_eq!(tl.len(), 1 + 8 * 4);
    let tn = tl[0].split(',').count();
    assert!(tl.iter().all(|l| l.split(',').count() == tn), "{tcsv}");
    let svg = study::plot::figure_svg(&r).expect("svg");
    assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
    for t in [
        "(a) E_dr",
        "(c) beam origin",
        "(d) beam direction",
        "Cramer-Rao",
    ] {
        assert!(svg.contains(t), "missing {t}");
    }
}

#[test]
fn invalid_configurations_are_errors() {
    let mut c = small(StudyKind::Views, vec![2.0], 2);
    assert!(study::run_study(&c, &|| {}).is_err());
    c.levels = vec![];
    assert!(study::run_study(&c, &|| {}).is_err());
    let mut c = small(StudyKind::Noise, vec![-1.0], 2);
    assert!(study::run_study(&c, &|| {}).is_err());
    c.levels = vec![0.5];
    c.trials = 0;
    assert!(study::run_study(&c, &|| {}).is_err());
}
