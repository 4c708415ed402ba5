//! Bad input of the validation tools: clear errors, counted failures, no panics.

mod validate_common;
use validate_common as common;

use lrfcal::calib::LaserMode;
use lrfcal::sim::Noise;
use lrfcal::validate::*;
use lrfcal::{calibrate, Error, Options};

fn obs(n: usize, invisible: bool) -> lrfcal::Observations {
    common::small_table2()
        .simulate(n, Noise::new(0.2, 0.3, 1.0), 2, invisible)
        .unwrap()
        .0
}

#[test]
fn folds_larger_than_views_or_below_two() {
    let o = obs(8, false);
    let e = kfold(
        &o,
        &Options::default(),
        &KFoldOptions {
            folds: 9,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::Invalid(_)) && e.to_string().contains("larger than the 8 views"),
        "{e}"
    );
    let e = kfold(
        &o,
        &Options::default(),
        &KFoldOptions {
            folds: 1,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("at least 2 folds"), "{e}");
}

#[test]
fn too_few_views_to_hold_out_says_how_many() {
    // invisible beam: a calibration needs 6 views with ranges; 6 views, 2 folds leave 3
    let o = obs(6, true);
    let opts = Options {
        laser: LaserMode::Invisible,
        ..Options::default()
    };
    let e = kfold(
        &o,
        &opts,
        &KFoldOptions {
            folds: 2,
            ..Default::default()
        },
    )
    .unwrap_err();
    match &e {
        Error::TooFewViews {
            usable,
            needed,
            hint,
        } => {
            assert_eq!((*usable, *needed), (3, 6));
            assert!(hint.contains("at least 7 views"), "{hint}");
        }
        _ => panic!("{e}"),
    }
    let e = split_half(&o, &opts, &SplitHalfOptions::default()).unwrap_err();
    assert!(e.to_string().contains("at least 12 views"), "{e}");
    let o = obs(3, false);
    let e = leave_one_out(&o, &Options::default()).unwrap_err();
    assert!(matches!(e, Error::TooFewViews { needed: 3, .. }), "{e}");
}

#[test]
fn unsolvable_bootstrap_samples_are_counted() {
    let mut o = obs(5, false);
    // two views without a board: many resamples keep fewer than 3 usable views
    for v in o.views.iter_mut().take(2) {
        v.corners.iter_mut().for_each(|c| *c = None);
    }
    let base = calibrate(&o, &Options::default()).unwrap();
    // the default bootstrap is conditional on the full fit: the two views it could not use are
    // left out of the pool, so no resample is short of views
    let cond = bootstrap(
        &o,
        &Options::default(),
        &base,
        &BootstrapOptions {
            samples: 40,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!((cond.succeeded, cond.failed), (40, 0), "{}", cond.table());
    // the unconditional one re-decides every view per resample, so many resamples keep fewer
    // than 3 usable views: they are counted and named, not fatal
    let r = bootstrap(
        &o,
        &Options::default(),
        &base,
        &BootstrapOptions {
            samples: 40,
            refit_outliers: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(r.succeeded + r.failed, 40);
    assert!(r.failed > 0, "{}", r.table());
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("could not be calibrated")),
        "{}",
        r.table()
    );
    let e = bootstrap(
        &o,
        &Options::default(),
        &base,
        &BootstrapOptions {
            samples: 1,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("at least 2"), "{e}");
}

#[test]
fn bootstrap_renames_duplicates() {
    let o = obs(6, false);
    for i in 0..5 {
        let r = lrfcal::validate::resample(&o, 9, i);
        let mut names: Vec<&str> = r.views.iter().map(|v| v.name.as_str()).collect();
        names.sort_unstable();
        let before = names.len();
        names.dedup();
        assert_eq!(names.len(), before);
    }
}
