//! Range model of 2-D / 3-D scanners (issue #8): measured = s * true + b recovered from simulated
//! scans with a known bias, and the selection (view-jackknife Wald tests at
//! `range_model::ALPHA`) picking the true model.

use lrfcal::calib::RangeModel;
use lrfcal::geometry::Pose;
use lrfcal::lrf::range_model::select_range_model_scans;
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, extrinsic_errors, LrfOptions};

fn scans(mut sc: Scanner, scale: f64, offset: f64, seed: u64) -> (lrfcal::obs::Observations, Pose) {
    sc.range_scale = scale;
    sc.range_offset_mm = offset;
    let (obs, truth) = LrfRig::new(sc).simulate(12, 0.3, seed).expect("simulation");
    (obs, Pose::from(&truth.extrinsic))
}

fn with(m: RangeModel) -> LrfOptions {
    let mut o = LrfOptions::default();
    o.camera.range_model = m;
    o
}

/// A 3-D LiDAR reading 30 mm long (the field case): with `offset+scale` both terms come
/// back within 4 sigma of the truth and the extrinsic is as good as without a bias; without the
/// range model the translation absorbs the offset (42 mm error on this seed, 5 mm with it).
#[test]
fn lidar_offset_and_scale_are_recovered() {
    let (obs, truth) = scans(Scanner::lidar16(), 1.0, -30.0, 3);
    let cal = calibrate_scans(&obs, &with(RangeModel::OffsetScale)).unwrap();
    let l = &cal.laser.base;
    let u = &cal.uncertainty;
    eprintln!(
        "offset {:.2} +- {:.2} mm, scale {:.5} +- {:.5}, point-plane rms {:.2} mm",
        l.range_offset_mm,
        u.range_offset_mm,
        l.range_scale,
        u.range_scale,
        cal.metrics.point_plane_rms_mm
    );
    assert_eq!(l.range_model, RangeModel::OffsetScale);
    assert!(
        u.range_offset_mm > 0.0 && u.range_offset_mm < 10.0,
        "{}",
        u.range_offset_mm
    );
    assert!((l.range_offset_mm + 30.0).abs() < 4.0 * u.range_offset_mm);
    assert!(u.range_scale > 0.0 && (l.range_scale - 1.0).abs() < 4.0 * u.range_scale);
    let (er, et) = extrinsic_errors(&cal.extrinsic(), &truth);
    let none = calibrate_scans(&obs, &with(RangeModel::None)).unwrap();
    let (er0, et0) = extrinsic_errors(&none.extrinsic(), &truth);
    eprintln!(
        "extrinsic error with the model {er:.3} deg {et:.2} mm; without {er0:.3} deg {et0:.2} mm"
    );
    assert!(
        et < 0.5 * et0,
        "the range model must remove the offset's translation bias"
    );
}

#[test]
fn selection_finds_the_offset_and_nothing_on_clean_scans() {
    let (obs, _) = scans(Scanner::lidar16(), 1.0, -30.0, 4);
    let sel = select_range_model_scans(&obs, &LrfOptions::default()).unwrap();
    eprint!("{}", sel.table());
    assert_eq!(sel.chosen, RangeModel::Offset);
    // 30 mm against the views' scatter: far beyond the 1 % level
    let t = sel
        .notes
        .iter()
        .find(|t| t.starts_with("view test offset alone"))
        .unwrap();
    assert!(t.ends_with("p 0.000"), "{t}");
    let (obs, _) = scans(Scanner::lidar16(), 1.0, 0.0, 5);
    let sel = select_range_model_scans(&obs, &LrfOptions::default()).unwrap();
    eprint!("{}", sel.table());
    assert_eq!(sel.chosen, RangeModel::None);
}

#[test]
fn line_scanner_scale_is_selected_and_recovered() {
    // 3 % against a +-0.4 % std (759 points, 12 views): about 8 sigma
    let (obs, _) = scans(Scanner::line_scanner(), 1.03, 0.0, 6);
    let sel = select_range_model_scans(&obs, &LrfOptions::default()).unwrap();
    eprint!("{}", sel.table());
    assert_eq!(sel.chosen, RangeModel::Scale);
    let f = sel.fit(RangeModel::Scale).unwrap();
    assert!(
        (f.range_scale - 1.03).abs() < 4.0 * f.range_scale_std,
        "{f:?}"
    );
}
