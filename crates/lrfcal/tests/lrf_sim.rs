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
    assert_eq!(cal.laser.base.kind, lrfcal::laser::LaserKind::ThreeD);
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
    assert_eq!(cal.laser.base.kind, lrfcal::laser::LaserKind::TwoD);
    let crb_r = (rs.iter().map(|x| x * x).sum::<f64>()).sqrt();
    let crb_t = (ts.iter().map(|x| x * x).sum::<f64>()).sqrt();
    assert!(er < 5.0 * crb_r, "rotation error {er} vs bound {crb_r}");
    assert!(et < 5.0 * crb_t, "translation error {et} vs bound {crb_t}");
    let _ = LrfKind::TwoD;
}

/// The estimator is the maximum-likelihood one of the simulator's noise: the simulator adds
/// Gaussian noise to the range along exact rays, and the default scan residual
/// ([`lrfcal::lrf::problem::NoiseModel::Range`], point-to-plane / cos(incidence)) evaluated at
/// the truth is exactly that range error, with the simulated sigma; the plain point-to-plane
/// distance is the range error times cos(incidence), so equal weights would not be ML.
#[test]
fn range_residual_is_the_simulated_range_error() {
    use lrfcal::lrf::problem::{Config, NoiseModel, ScanProblem, State};
    use nalgebra::Vector3;
    for scanner in [Scanner::line_scanner(), Scanner::lidar16()] {
        let rig = LrfRig::new(scanner);
        let (obs, truth) = rig.simulate(6, 0.3, 7).expect("simulation");
        let n = obs.views.len();
        let e = Pose::from(&truth.extrinsic);
        let poses: Vec<Pose> = truth.poses.iter().map(Pose::from).collect();
        let [x0, x1, y0, y1] = rig.board_rect();
        // the board points (rays meeting the true board) and their true ranges
        let mut pts = vec![vec![]; n];
        let mut rho = vec![vec![]; n];
        for i in 0..n {
            let nn = poses[i].r.column(2).into_owned();
            let d = nn.dot(&poses[i].t);
            let inv = poses[i].inverse();
            for q in &obs.views[i].scan_points {
                let p = Vector3::from(*q);
                let u = p.normalize();
                let r = (d - nn.dot(&e.t)) / nn.dot(&(e.r * u));
                let b = inv.apply(&(e.r * (u * r) + e.t));
                let on = r > 0.0 && b.x > x0 && b.x < x1 && b.y > y0 && b.y < y1;
                if on && (p.norm() - r).abs() < 6.0 * truth.noise_scan_mm {
                    pts[i].push(p);
                    rho[i].push(r);
                }
            }
        }
        let s = State::of_parts(
            &[0.0; 10],
            &e,
            [0.0, 0.0],
            poses.iter().map(|p| p.r).collect(),
            poses.iter().map(|p| p.t).collect(),
        );
        let cfg = Config {
            kind: lrfcal::camera::ModelKind::Division,
            tied: false,
            scale: 1.0,
            fixed: {
                let mut f = [false; lrfcal::lrf::problem::NG];
                f[lrfcal::lrf::problem::I_RS] = true;
                f[lrfcal::lrf::problem::I_RB] = true;
                f
            },
            w_corner: 1.0,
            w_scan: 1.0,
            noise: NoiseModel::Range,
        };
        let p = ScanProblem::new(&obs, cfg, vec![false; n], pts.clone());
        let (mut sm, mut sf, mut k) = (0.0, 0.0, 0usize);
        for i in 0..n {
            for (j, (f, m)) in p.scan_residuals(&s, i).into_iter().enumerate() {
                let err = pts[i][j].norm() - rho[i][j];
                assert!(
                    (m - err).abs() < 1e-6,
                    "range residual {m} vs range error {err}"
                );
                sm += m * m;
                sf += f * f;
                k += 1;
            }
        }
        assert!(k > 200, "{k} board points");
        let (sd_m, sd_f) = ((sm / k as f64).sqrt(), (sf / k as f64).sqrt());
        let sig = truth.noise_scan_mm;
        eprintln!("{k} points: range residual sd {sd_m:.2} mm, point-to-plane sd {sd_f:.2} mm, sigma {sig}");
        assert!(
            (sd_m / sig - 1.0).abs() < 0.1,
            "range residual sd {sd_m} vs {sig}"
        );
        assert!(
            sd_f < 0.95 * sd_m,
            "point-to-plane sd {sd_f} should be below {sd_m}"
        );
    }
}
