//! Honest uncertainty on simulated data (our model, Gaussian noise): formal std vs the spread over
//! noise seeds vs the bootstrap, and split-half differences vs the predicted uncertainty.
//! Tolerances are set so a covariance off by 2x (std off by 1.4x) fails.

mod validate_common;
use validate_common as common;

use lrfcal::calib::LaserMode;
use lrfcal::sim::Noise;
use lrfcal::validate::*;
use lrfcal::{calibrate, Options};
use rayon::prelude::*;

const NOISE: Noise = Noise {
    corner_px: 0.2,
    spot_px: 0.3,
    range_mm: 2.0,
};

/// The noise model is known here (these tests check the formal covariance and its validation
/// under it, and that a wrong one shows): the range noise is imposed, not estimated (issue 13's
/// default), and the range model is as given.
fn opts() -> Options {
    Options {
        sigma_range_mm: NOISE.range_mm,
        estimate_range_noise: false,
        range_model_auto: false,
        ..Options::default()
    }
}

#[test]
fn formal_std_matches_spread_over_noise_seeds_and_bootstrap() {
    let rig = common::small_table2();
    let (clean, _) = rig.simulate(24, Noise::none(), 31, false).unwrap();
    let o0 = common::noisy(&clean, NOISE, 1000);
    let opts = opts();
    let base = calibrate(&o0, &opts).unwrap();
    // same poses, new noise: what the formal covariance describes
    let vals: Vec<Vec<(String, f64)>> = (0..48u64)
        .into_par_iter()
        .map(|s| {
            let c = calibrate(&common::noisy(&clean, NOISE, s), &opts).unwrap();
            param_values(&c, &base, &opts).unwrap()
        })
        .collect();
    let b = bootstrap(
        &o0,
        &opts,
        &base,
        &BootstrapOptions {
            samples: 120,
            seed: 3,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(b.failed, 0, "{}", b.table());
    let mut seed_ratio = Vec::new();
    let mut boot_ratio = Vec::new();
    for (k, p) in b.params.iter().enumerate() {
        let x: Vec<f64> = vals.iter().map(|v| v[k].1).collect();
        let r = common::std_dev(&x) / p.formal_std;
        eprintln!(
            "{:<12} formal {:.3e} seeds {:.3e} ({r:.2}) boot {:.3e} ({:.2})",
            p.name,
            p.formal_std,
            common::std_dev(&x),
            p.bootstrap_std,
            p.ratio
        );
        // each parameter: 48 seeds give the std to ~10 %
        assert!(
            r > 0.7 && r < 1.4,
            "{}: spread over seeds / formal = {r:.2}",
            p.name
        );
        seed_ratio.push(r);
        boot_ratio.push(p.ratio);
    }
    let ms = common::median(seed_ratio);
    let mb = common::median(boot_ratio);
    assert!(ms > 0.85 && ms < 1.18, "median seeds/formal {ms:.2}");
    assert!(
        mb > 0.8 && mb < 1.25,
        "median bootstrap/formal {mb:.2}\n{}",
        b.table()
    );
}

#[test]
fn bootstrap_is_deterministic_whatever_the_thread_count() {
    let rig = common::small_table2();
    let (o, _) = rig.simulate(10, NOISE, 8, false).unwrap();
    let base = calibrate(&o, &opts()).unwrap();
    let bo = BootstrapOptions {
        samples: 8,
        seed: 5,
        ..Default::default()
    };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| bootstrap(&o, &opts(), &base, &bo).unwrap())
    };
    let (a, b) = (run(1), run(2));
    for (p, q) in a.params.iter().zip(&b.params) {
        assert_eq!(
            p.bootstrap_std.to_bits(),
            q.bootstrap_std.to_bits(),
            "{}",
            p.name
        );
    }
    let c = bootstrap(&o, &opts(), &base, &BootstrapOptions { seed: 6, ..bo }).unwrap();
    assert_ne!(a.params[0].bootstrap_std, c.params[0].bootstrap_std);
}

#[test]
fn split_half_differences_match_predicted_uncertainty() {
    let rig = common::small_table2();
    let (o, _) = rig.simulate(28, NOISE, 41, false).unwrap();
    let s = split_half(
        &o,
        &opts(),
        &SplitHalfOptions {
            repeats: 8,
            grid: [8, 6],
            ..Default::default()
        },
    )
    .unwrap();
    assert!(s.failed.is_empty(), "{:?}", s.failed);
    // mean chi2/dof over 8 splits: dof 8 (camera) and 5 (laser) -> about 1 +- 0.2
    assert!(
        s.camera_ratio > 0.55 && s.camera_ratio < 1.6,
        "camera {}",
        s.camera_ratio
    );
    let l = s.laser_ratio.unwrap();
    assert!(l > 0.5 && l < 1.7, "laser {l}");
    assert!(
        s.projection_ratio > 0.3 && s.projection_ratio < 2.0,
        "projection {}",
        s.projection_ratio
    );
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    for sp in &s.splits {
        let p = &sp.projection;
        assert!(
            p.rms_px < 4.0 * p.predicted_rms_px,
            "{} vs {}",
            p.rms_px,
            p.predicted_rms_px
        );
    }
    // a wrong noise model (ranges weighted as if 10x more precise) must show up in the laser
    let bad = Options {
        sigma_range_mm: NOISE.range_mm / 10.0,
        ..opts()
    };
    let s = split_half(
        &o,
        &bad,
        &SplitHalfOptions {
            repeats: 4,
            grid: [4, 3],
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        s.laser_ratio.unwrap() > 3.0,
        "laser ratio with a wrong range sigma {:?}",
        s.laser_ratio
    );
    assert!(!s.warnings.is_empty());
}

#[test]
fn invisible_beam_split_half_runs() {
    let rig = common::small_wide();
    let (o, _) = rig.simulate(24, NOISE, 12, true).unwrap();
    let opts = Options {
        laser: LaserMode::Invisible,
        ..opts()
    };
    let s = split_half(
        &o,
        &opts,
        &SplitHalfOptions {
            repeats: 2,
            grid: [4, 3],
            ..Default::default()
        },
    )
    .unwrap();
    let l = s.splits[0].laser.as_ref().unwrap();
    assert!(l.near.predicted_mm > 0.0 && l.far.predicted_mm > 0.0);
    assert!(l.origin_mm.is_some());
}

/// Issue #8's target: formal std, bootstrap std and spread over seeds agree within 20 %.
/// The bootstrap std of one data set is itself an estimate, from that data set's own per-view
/// scatter: for a parameter informed by a few views (distortion, beam origin) it is off by 15-40 %
/// (1 sigma) on a single data set, either way, and so is the formal std a little (it is evaluated
/// at the estimate). The target is therefore checked on their expectations: over `sets` data sets
/// (same poses, new noise) the root-mean-square formal, bootstrap (default options: `2n` views
/// per resample) and sandwich std, against the spread over 200 noise seeds (docs/validation.md).
/// RMS, not the mean of the std's: the spread over seeds is a root-mean-square too, and the mean
/// of a noisy std is biased low (by 2-4 % here for the beam origin). 48 sets put the sampling
/// error of these expectations at 3-5 %; with 16 sets Ox drew 0.80 where 64 sets give 0.94.
fn agreement(rig: lrfcal::sim::Rig, invisible: bool, sets: u64, resamples: usize, tol: f64) {
    let (clean, _) = rig.simulate(24, Noise::none(), 31, invisible).unwrap();
    let opts = if invisible {
        Options {
            laser: LaserMode::Invisible,
            range_model: lrfcal::calib::RangeModel::Scale,
            ..opts()
        }
    } else {
        opts()
    };
    let o0 = common::noisy(&clean, NOISE, 1000);
    let base = calibrate(&o0, &opts).unwrap();
    let seeds: Vec<Vec<(String, f64)>> = (0..200u64)
        .into_par_iter()
        .map(|s| {
            let c = calibrate(&common::noisy(&clean, NOISE, s), &opts).unwrap();
            param_values(&c, &base, &opts).unwrap()
        })
        .collect();
    let np = seeds[0].len();
    let reports: Vec<BootstrapReport> = (0..sets)
        .map(|s| {
            let o = common::noisy(&clean, NOISE, 500 + s);
            let cal = calibrate(&o, &opts).unwrap();
            let b = bootstrap(
                &o,
                &opts,
                &cal,
                &BootstrapOptions {
                    samples: resamples,
                    seed: 20 + s,
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(b.failed, 0, "{}", b.table());
            b
        })
        .collect();
    let rms = |k: usize, f: &dyn Fn(&ParamSpread) -> f64| {
        (reports.iter().map(|r| f(&r.params[k]).powi(2)).sum::<f64>() / sets as f64).sqrt()
    };
    let mut worst: f64 = 1.0;
    let mut failures = vec![];
    for k in 0..np {
        let name = &seeds[0][k].0;
        let sd = common::std_dev(&seeds.iter().map(|v| v[k].1).collect::<Vec<_>>());
        let f = rms(k, &|p| p.formal_std);
        let b = rms(k, &|p| p.bootstrap_std);
        let w = rms(k, &|p| p.sandwich_std);
        let one: Vec<f64> = reports.iter().map(|r| r.params[k].ratio).collect();
        eprintln!(
            "{name:<12} formal {f:.3e} seeds {sd:.3e} ({:.2}) bootstrap {b:.3e} ({:.2}) sandwich {w:.3e} ({:.2}), one data set's bootstrap {:.2}..{:.2}",
            sd / f,
            b / f,
            w / f,
            one.iter().copied().fold(f64::INFINITY, f64::min),
            one.iter().copied().fold(0.0, f64::max)
        );
        for (what, r) in [
            ("seeds/formal", sd / f),
            ("bootstrap/formal", b / f),
            ("bootstrap/seeds", b / sd),
            ("sandwich/seeds", w / sd),
        ] {
            if r.is_nan() || r.max(1.0 / r) > tol {
                failures.push(format!("{name}: {what} = {r:.2}"));
            }
            worst = worst.max(r.max(1.0 / r));
        }
    }
    eprintln!("worst disagreement {worst:.2}x");
    assert!(failures.is_empty(), "{failures:?}");
}

#[test]
fn formal_bootstrap_and_seed_spread_agree_within_20_percent() {
    agreement(common::small_table2(), false, 48, 30, 1.2);
}

/// The invisible beam rests on one range per view: with the classical bootstrap (`n` views per
/// resample) the bootstrap std of the beam and distortion terms is 1.3-1.5x the formal std
/// and the spread over seeds; the default `2n` brings it within 20 %.
#[test]
fn invisible_beam_formal_bootstrap_and_seed_spread_agree_within_20_percent() {
    agreement(common::small_wide(), true, 48, 30, 1.2);
}
