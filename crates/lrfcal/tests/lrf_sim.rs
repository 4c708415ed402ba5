//! 2-D and 3-D LRF calibration on simulated data against the ground truth.

use lrfcal::geometry::Pose;
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, cramer_rao, extrinsic_errors, LrfKind, LrfOptions};

fn run(
    scanner: Scanner,
    views: usize,
    seed: u64,
) -> (f64, f64, [f64; 3], [f64; 3], lrfcal::lrf::LrfCalibration) {
    let rig = LrfRig::new(scanner);
    let (obs, truth) = rig.simulate(views, 0.3, seed).expect("simulation");
    let opts = LrfOptions::default();
    let cal = calibrate_scans(&obs, &opts).expect("calibration");
    let (er, et) = extrinsic_errors(&cal.extrinsic(), &Pose::from(&truth.extrinsic));
    let idx: Vec<Vec<usize>> = cal
        .views
        .iter()
        .map(|v| v.board_point_indices.clone())
        .collect();
    let (rs, ts, _) = cramer_rao(&obs, &truth, &idx, &opts).expect("crb");
    (er, et, rs, ts, cal)
}

#[test]
fn lidar_3d_recovers_extrinsic() {
    let (er, et, rs, ts, cal) = run(Scanner::lidar16(), 12, 1);
    eprintln!("3d: rot err {er:.4} deg, t err {et:.3} mm; crb rot {rs:?} t {ts:?}");
    eprintln!("warnings: {:#?}", cal.warnings);
    assert_eq!(cal.laser.base.kind, "3d");
    assert!(
        cal.views.iter().all(|v| v.laser_used),
        "board found in every scan"
    );
    let crb_r = (rs.iter().map(|x| x * x).sum::<f64>()).sqrt();
    let crb_t = (ts.iter().map(|x| x * x).sum::<f64>()).sqrt();
    assert!(er < 5.0 * crb_r, "rotation error {er} vs bound {crb_r}");
    assert!(et < 5.0 * crb_t, "translation error {et} vs bound {crb_t}");
}

#[test]
fn line_scanner_2d_recovers_extrinsic() {
    let (er, et, rs, ts, cal) = run(Scanner::line_scanner(), 12, 2);
    eprintln!("2d: rot err {er:.4} deg, t err {et:.3} mm; crb rot {rs:?} t {ts:?}");
    eprintln!("warnings: {:#?}", cal.warnings);
    assert_eq!(cal.laser.base.kind, "2d");
    let crb_r = (rs.iter().map(|x| x * x).sum::<f64>()).sqrt();
    let crb_t = (ts.iter().map(|x| x * x).sum::<f64>()).sqrt();
    assert!(er < 5.0 * crb_r, "rotation error {er} vs bound {crb_r}");
    assert!(et < 5.0 * crb_t, "translation error {et} vs bound {crb_t}");
    let _ = LrfKind::TwoD;
}
