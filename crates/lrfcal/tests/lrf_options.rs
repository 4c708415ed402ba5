//! Options and kinds shared by every laser: one outlier switch for camera and scan points, and
//! `laser.kind` read as a typed kind (a 1-D result is never taken for a scanner's).

use lrfcal::laser::LaserKind;
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, calibrate_segmented, LrfKind, LrfOptions};
use lrfcal::validate::{bootstrap_scans, segmented_observations, BootstrapOptions};

/// A 2-D line-scanner set whose board points are known, with one gross outlier per view
/// (a point pushed 400 mm along its ray).
fn segmented_with_outliers() -> (lrfcal::obs::Observations, lrfcal::lrf::LrfCalibration) {
    let rig = LrfRig::new(Scanner::line_scanner());
    let (obs, _) = rig.simulate(10, 0.3, 3).expect("simulation");
    let base = calibrate_scans(&obs, &LrfOptions::default()).expect("calibration");
    let mut seg = segmented_observations(&obs, &base);
    for v in &mut seg.views {
        if let Some(p) = v.scan_points.get_mut(0) {
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            let f = (r + 400.0) / r;
            *p = [p[0] * f, p[1] * f, p[2] * f];
        }
    }
    (seg, base)
}

#[test]
fn keeping_outliers_keeps_the_scan_points_too() {
    let (seg, _) = segmented_with_outliers();
    let n_views = seg
        .views
        .iter()
        .filter(|v| !v.scan_points.is_empty())
        .count();
    let rejecting = calibrate_segmented(&seg, LrfKind::TwoD, &LrfOptions::default()).expect("cal");
    assert!(
        rejecting.metrics.n_outlier_points >= n_views,
        "the default rejects the pushed points: {} rejected over {n_views} views",
        rejecting.metrics.n_outlier_points
    );
    let mut keep = LrfOptions::default();
    keep.camera.reject_outliers = false;
    let kept = calibrate_segmented(&seg, LrfKind::TwoD, &keep).expect("cal");
    assert_eq!(
        kept.metrics.n_outlier_points, 0,
        "outlier rejection off: no scan point may be rejected"
    );
    assert!(kept.views.iter().all(|v| v.n_outliers == 0));
}

#[test]
fn a_1d_result_is_not_bootstrapped_as_a_3d_scanner() {
    let (seg, mut base) = segmented_with_outliers();
    assert_eq!(base.laser.base.kind, LaserKind::TwoD);
    assert_eq!(base.laser.base.kind.to_string(), "2d");
    let json = serde_json::to_string(&base.laser.base.kind).expect("json");
    assert_eq!(json, "\"2d\"");
    assert_eq!("1d".parse::<LaserKind>().expect("parse"), LaserKind::OneD);
    assert!("line".parse::<LaserKind>().is_err());
    base.laser.base.kind = LaserKind::OneD;
    let b = BootstrapOptions {
        samples: 2,
        ..Default::default()
    };
    let r = bootstrap_scans(&seg, &LrfOptions::default(), &base, &b);
    assert!(r.is_err(), "a 1-D result must be refused, not read as 3-D");
}
