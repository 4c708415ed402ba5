//! Hold-out prediction: pose-only fit, held-out ranges, k-fold flags.

mod validate_common;
use validate_common as common;

use lrfcal::calib::LaserMode;
use lrfcal::geometry::Pose;
use lrfcal::sim::Noise;
use lrfcal::validate::{fit_pose, kfold, leave_one_out, predict_view, KFoldOptions};
use lrfcal::{calibrate, Options};

#[test]
fn held_out_view_predicted_exactly_without_noise() {
    let rig = common::small_table2();
    let (obs, truth) = rig.simulate(13, Noise::none(), 11, false).unwrap();
    let train = lrfcal::validate::subset(&obs, &(0..12).collect::<Vec<_>>());
    let cal = calibrate(&train, &Options::default()).unwrap();
    let v = &obs.views[12];
    let (pose, rms) = fit_pose(&cal.camera(), &obs.board, v).unwrap();
    let tp = Pose::from(&truth.poses[12]);
    assert!(rms < 1e-6, "corner rms {rms}");
    assert!((pose.t - tp.t).norm() < 1e-4, "t {} vs {}", pose.t, tp.t);
    assert!((pose.r - tp.r).norm() < 1e-7);
    let h = predict_view(&cal, &obs.board, v, 0);
    assert!(h.range_residual_mm.unwrap().abs() < 1e-4, "{h:?}");
    assert!(h.spot_residual_px.unwrap() < 1e-5, "{h:?}");
    assert!((h.predicted_range_mm.unwrap() - truth.ranges_mm[12]).abs() < 1e-4);
}

#[test]
fn kfold_flags_injected_bad_range_and_matches_noise() {
    let rig = common::small_wide();
    let noise = Noise::new(0.2, 0.3, 3.0);
    let (mut obs, _) = rig.simulate(24, noise, 21, true).unwrap();
    let opts = Options {
        laser: LaserMode::Invisible,
        sigma_range_mm: 3.0,
        ..Options::default()
    };
    // clean: held-out range RMS is the noise plus the prediction error (a little above 3 mm)
    let six = KFoldOptions {
        folds: 6,
        ..Default::default()
    };
    let k = kfold(&obs, &opts, &six).unwrap();
    assert!(k.failed_folds.is_empty(), "{:?}", k.failed_folds);
    let r = k.range_rms_mm.unwrap();
    assert!(r > 2.0 && r < 6.0, "held-out range rms {r}");
    let c = k.corner_rms_px.unwrap();
    assert!(c > 0.2 && c < 0.5, "held-out corner rms {c}");
    assert!(k.flagged.len() <= 1, "clean data flagged {:?}", k.flagged);
    // a range 60 mm off (20 sigma) must be flagged when held out
    obs.views[7].range_mm = obs.views[7].range_mm.map(|r| r + 60.0);
    let k = kfold(&obs, &opts, &six).unwrap();
    assert!(
        k.flagged.contains(&obs.views[7].name),
        "flagged {:?}",
        k.flagged
    );
    let v = &k.views[7];
    assert!(v.range_residual_mm.unwrap() > 40.0, "{v:?}");
}

#[test]
fn leave_one_out_covers_every_view_once() {
    let rig = common::small_table2();
    let (obs, _) = rig
        .simulate(8, Noise::new(0.2, 0.3, 1.0), 4, false)
        .unwrap();
    let k = leave_one_out(&obs, &Options::default()).unwrap();
    assert_eq!(k.folds, 8);
    assert_eq!(k.views.len(), 8);
    let mut folds: Vec<usize> = k.views.iter().map(|v| v.fold).collect();
    folds.sort_unstable();
    assert_eq!(folds, (0..8).collect::<Vec<_>>());
    for (v, o) in k.views.iter().zip(&obs.views) {
        assert_eq!(v.name, o.name);
        assert!(v.error.is_none(), "{v:?}");
    }
}
