//! Debug: the board pieces of far views (LrfRig::far) against the true board plane.
use lrfcal::geometry::Pose;
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{self, segment, LrfOptions};

fn main() {
    let rig = LrfRig::far(Scanner::vlp16());
    let seed: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(11);
    let (obs, truth) = rig.simulate(8, 0.3, seed).expect("simulate");
    let opts = LrfOptions::default();
    let gate = lrf::gate_of(&obs.board, &opts);
    let e = Pose::from(&truth.extrinsic);
    let inv = e.inverse();
    for (i, v) in obs.views.iter().enumerate() {
        let p = Pose::from(&truth.poses[i]);
        let n = inv.r * p.r.column(2).into_owned();
        let c = inv.apply(&p.t);
        println!("view {i}: rings {} hits {} true n ({:.2},{:.2},{:.2}) centre ({:.0},{:.0},{:.0}) |c| {:.0}", truth.board_rings[i], truth.board_hits[i], n.x, n.y, n.z, c.x, c.y, c.z, c.norm());
        let keep = vec![true; v.scan_points.len()];
        let cl = (0.3 * gate.pattern[1]).clamp(40.0, 150.0);
        for c in segment::candidates_3d(&v.scan_points, &keep, &gate, cl, 60.0) {
            if (c.centroid.norm() - 6000.0).abs() > 3000.0 {
                continue;
            }
            let nc = p.r.column(2).into_owned();
            let dcam = nc.dot(&p.t);
            let (nc, dcam) = if dcam < 0.0 { (-nc, -dcam) } else { (nc, dcam) };
            let ang = (e.r * c.normal)
                .dot(&nc)
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees();
            let de = c.offset + nc.dot(&e.t) - dcam;
            let b = p.inverse().apply(&(e.r * c.centroid + e.t));
            println!("   truth-agree: angle {ang:.1} deg, offset {de:.0} mm, board-frame centroid ({:.0},{:.0})", b.x, b.y);
            println!(
                "   n ({:.2},{:.2},{:.2}) c ({:.0},{:.0},{:.0}) ext ({:.0},{:.0}) np {} rms {:.1}",
                c.normal.x,
                c.normal.y,
                c.normal.z,
                c.centroid.x,
                c.centroid.y,
                c.centroid.z,
                c.extent[0],
                c.extent[1],
                c.indices.len(),
                c.rms
            );
        }
    }
    // the selection's score of the true extrinsic, with the camera-only poses
    let mut cam = obs.clone();
    for v in &mut cam.views {
        v.scan_points.clear();
    }
    let co = lrfcal::Options {
        camera_only: true,
        ..opts.camera.clone()
    };
    if let Ok(c0) = lrfcal::calibrate(&cam, &co) {
        let cl = (0.3 * gate.pattern[1]).clamp(40.0, 150.0);
        let cands: Vec<Vec<segment::Candidate>> = obs
            .views
            .iter()
            .map(|v| {
                segment::candidates_3d(
                    &v.scan_points,
                    &vec![true; v.scan_points.len()],
                    &gate,
                    cl,
                    60.0,
                )
            })
            .collect();
        let sv: Vec<lrf::select3d::SelView> = (0..obs.views.len())
            .map(|i| lrf::select3d::SelView {
                pose: c0.views[i].pose.as_ref().map(Pose::from),
                cands: &cands[i],
            })
            .collect();
        let tol = lrf::select3d::Tol {
            angle_deg: 6.0,
            offset_mm: 120.0,
            margin_mm: 525.0,
            max_t_mm: 2000.0,
        };
        let (n, s, pick) = lrf::select3d::score(&sv, &e, &obs.board, &tol);
        println!("truth scores {n} views (sum {s:.2}): {pick:?}");
        for (i, v) in c0.views.iter().enumerate() {
            if let Some(p0) = v.pose.as_ref().map(Pose::from) {
                let a = (p0.r.column(2).into_owned())
                    .dot(&Pose::from(&truth.poses[i]).r.column(2).into_owned())
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees();
                println!(
                    "  camera-only pose {i}: normal {a:.2} deg from the truth, t error {:.0} mm",
                    (p0.t - Pose::from(&truth.poses[i]).t).norm()
                );
            }
        }
    }
    let o = LrfOptions {
        kind: Some(lrf::LrfKind::ThreeD),
        sigma_prior_mm: 20.0,
        ..Default::default()
    };
    match lrf::calibrate_scans(&obs, &o) {
        Ok(cal) => {
            let (er, et) = lrf::extrinsic_errors(&cal.extrinsic(), &e);
            println!("calibrated: rotation error {er:.3} deg, translation {et:.1} mm; closed form rms {:.1}", cal.metrics.closed_form_rms_mm);
            for v in &cal.views {
                println!(
                    "  {} used {} board pts {} cands {} {:?}",
                    v.name, v.laser_used, v.n_board_points, v.n_candidates, v.reason
                );
            }
        }
        Err(err) => println!("calibration failed: {err}"),
    }
}
