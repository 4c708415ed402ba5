//! 2-D and 3-D LRF calibration on simulated data against the ground truth.

use lrfcal::geometry::Pose;
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, cramer_rao, extrinsic_errors, LrfKind, LrfOptions};

fn run(scanner: Scanner, views: usize, seed: u64) -> (f64, f64, [f64; 3], [f64; 3], lrfcal::lrf::LrfCalibration) {
    let rig = LrfRig::new(scanner);
    let (obs, truth) = rig.simulate(views, 0.3, seed).expect("simulation");
    let opts = LrfOptions::default();
    let cal = calibrate_scans(&obs, &opts).expect("calibration");
    let (er, et) = extrinsic_errors(&cal.extrinsic(), &Pose::from(&truth.extrinsic));
    let idx: Vec<Vec<usize>> = cal.views.iter().map(|v| v.board_point_indices.clone()).collect();
    let (rs, ts, _) = cramer_rao(&obs, &truth, &idx, &opts).expect("crb");
    (er, et, rs, ts, cal)
}

#[test]
fn lidar_3d_recovers_extrinsic() {
    let (er, et, rs, ts, cal) = run(Scanner::lidar16(), 12, 1);
    eprintln!("3d: rot err {er:.4} deg, t err {et:.3} mm; crb rot {rs:?} t {ts:?}");
    eprintln!("warnings: {:#?}", cal.warnings);
    assert_eq!(cal.laser.base.kind, "3d");
    assert!(cal.views.iter().all(|v| v.laser_used), "board found in every scan");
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

#[test]
fn debug_2d() {
    use lrfcal::lrf::closed_form::*;
    let rig = LrfRig::new(Scanner::line_scanner());
    let (obs, truth) = rig.simulate(12, 0.3, 2).unwrap();
    let e = Pose::from(&truth.extrinsic);
    let gate = lrfcal::lrf::gate_of(&obs.board, &LrfOptions::default());
    let mut pp = vec![];
    for (i, v) in obs.views.iter().enumerate() {
        let keep = vec![true; v.scan_points.len()];
        let c = lrfcal::lrf::segment::candidates_2d(&v.scan_points, &keep, &gate, 10.0);
        let pose = Pose::from(&truth.poses[i]);
        let n = pose.r.column(2).into_owned();
        let d = n.dot(&pose.t);
        let errs: Vec<(usize, f64)> = c.iter().map(|c| (c.indices.len(), c.indices.iter().map(|&k| { let p = nalgebra::Vector3::from(v.scan_points[k]); (n.dot(&(e.r * p + e.t)) - d).abs() }).sum::<f64>() / c.indices.len() as f64)).collect();
        eprintln!("view {i}: hits {} cands {:?}", truth.board_hits[i], errs);
        if let Some(best) = c.iter().min_by(|a, b| a.rms.total_cmp(&b.rms)) { let _ = best; }
        if let Some((k, _)) = errs.iter().enumerate().min_by(|a, b| a.1 .1.total_cmp(&b.1 .1)) {
            pp.push(PlanePoints { n: if d < 0.0 { -n } else { n }, d: d.abs(), points: c[k].indices.iter().map(|&j| nalgebra::Vector3::from(v.scan_points[j])).collect() });
        }
    }
    let lin = linear_2d(&pp);
    eprintln!("linear: {:?}", lin.map(|p| extrinsic_errors(&p, &e)));
    let s = search(&pp, 2000, 3);
    eprintln!("search: {:?}", s.map(|p| (extrinsic_errors(&p.0, &e), p.1)));
}
