//! Issue #14: the board found in cluttered multi-beam scans with no hand-set box, views without
//! the board rejected, a degenerate 2-D set refused with the unobservable direction named, and
//! the real VLP-16 recording (skips when /work/shared/data is absent).

use lrfcal::geometry::Pose;
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, extrinsic_errors, LrfKind, LrfOptions};
use lrfcal::Error;
use rand::SeedableRng;
use std::path::PathBuf;

fn opts(kind: LrfKind, sigma: f64) -> LrfOptions {
    LrfOptions {
        kind: Some(kind),
        sigma_prior_mm: sigma,
        ..Default::default()
    }
}

/// A cluttered VLP-16 set with one extra view whose scan holds no board.
#[test]
fn cluttered_vlp16_board_found_and_extrinsic_within_sigma() {
    let rig = LrfRig::cluttered(Scanner::vlp16());
    let nv = 8;
    let (mut obs, truth) = rig.simulate(nv + 1, 0.3, 5).expect("simulate");
    let gr = rand_distr::Normal::new(0.0, rig.scanner.noise_mm).expect("noise");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
    let (pts, hits, _) = rig.scan(None, &rig.scanner.rays(), &gr, &mut rng);
    assert_eq!(hits, 0);
    obs.views[nv].scan_points = pts;
    let cal = calibrate_scans(&obs, &opts(LrfKind::ThreeD, 20.0)).expect("calibration");
    assert_eq!(cal.status, "ok");
    let mut eligible = 0;
    for (i, v) in cal.views.iter().take(nv).enumerate() {
        if truth.board_rings[i] >= 3 {
            eligible += 1;
            assert!(
                v.laser_used,
                "view {} ({} rings) not found: {:?}",
                v.name, truth.board_rings[i], v.reason
            );
            assert!(v.point_plane_median_mm.unwrap_or(1e9) < 30.0);
        }
    }
    assert!(eligible >= 6, "only {eligible} views with >= 3 rings");
    assert!(
        !cal.views[nv].laser_used,
        "a board found in the board-less scan"
    );
    // the report draws every used view's board points into the image
    let html = lrfcal::report::render_lrf_html(&cal, Some(&obs));
    let used = cal.views.iter().filter(|v| v.laser_used).count();
    assert_eq!(
        html.matches("class=\"view-photo\"").count(),
        cal.views.len()
    );
    assert_eq!(
        html.matches("<g class=\"board-points\" fill=\"#ff8c00\"><circle")
            .count(),
        used
    );
    // the extrinsic within 4 sigma of the truth, per axis
    let e = cal.extrinsic();
    let tp = Pose::from(&truth.extrinsic);
    let (er, _) = extrinsic_errors(&e, &tp);
    let rs = cal.laser.rotation_std_deg;
    let rnorm = rs.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(
        er < 4.0 * rnorm + 0.02,
        "rotation error {er} deg, std {rs:?}"
    );
    for k in 0..3 {
        let d = (e.t[k] - tp.t[k]).abs();
        let s = cal.laser.translation_std_mm[k];
        assert!(s > 0.0 && s.is_finite());
        assert!(d < 4.0 * s + 1.0, "t[{k}] error {d} mm, std {s}");
    }
}

/// Every board vertical and a horizontal 2-D scan plane: the scanner height is not observable.
#[test]
fn degenerate_2d_vertical_boards_is_undetermined() {
    let mut rig = LrfRig::cluttered(Scanner::line_scanner_360());
    rig.vertical_boards = true;
    rig.diamond = false;
    rig.max_roll_deg = 10.0;
    let (obs, _) = rig.simulate(8, 0.3, 3).expect("simulate");
    let o = opts(LrfKind::TwoD, 20.0);
    match calibrate_scans(&obs, &o) {
        Err(Error::Undetermined { params, cause, fix }) => {
            eprintln!("{params}\n{cause}\n{fix}");
            assert!(params.contains("translation along camera Y"), "{params}");
            assert!(fix.contains("tilt the board forward or back"), "{fix}");
        }
        Err(e) => panic!("expected Undetermined, got {e}"),
        Ok(c) => panic!(
            "expected Undetermined, got a result: t {:?} +- {:?}",
            c.laser.base.translation, c.laser.translation_std_mm
        ),
    }
    // with allow_degenerate: a result marked degenerate
    let c = calibrate_scans(
        &obs,
        &LrfOptions {
            allow_degenerate: true,
            ..o
        },
    )
    .expect("degenerate result");
    assert_eq!(c.status, "degenerate");
    assert!(c.undetermined.iter().any(|u| u.contains("camera Y")));
    // the same rig with tilted boards is determined
    let mut rig2 = LrfRig::cluttered(Scanner::line_scanner_360());
    rig2.max_tilt_deg = 40.0;
    let (obs2, _) = rig2.simulate(10, 0.3, 3).expect("simulate");
    let c2 = calibrate_scans(&obs2, &opts(LrfKind::TwoD, 20.0)).expect("tilted 2-D set");
    assert_eq!(c2.status, "ok");
}

/// Every board parallel (one normal: vertical, untilted, centred on the image's middle column)
/// in front of a 3-D LiDAR: the rotation about the common normal and the translation across it
/// are not determined (nor is the camera's focal length). The run is an error, never a result
/// with a std of 0.000 (issue #14).
#[test]
fn parallel_boards_3d_is_an_error_not_a_zero_std() {
    let mut rig = LrfRig::cluttered(Scanner::vlp16());
    rig.vertical_boards = true;
    rig.max_tilt_deg = 0.0;
    rig.centre_span = [0.5, 0.5];
    rig.diamond = false;
    let (obs, _) = rig.simulate(8, 0.3, 5).expect("simulate");
    match calibrate_scans(&obs, &opts(LrfKind::ThreeD, 20.0)) {
        // with one normal the camera's focal length is not determined either (fx, fy are
        // named, std ~1200 px): any named parameter, but a named one
        Err(Error::Undetermined { params, .. }) => {
            eprintln!("{params}");
            assert!(!params.trim().is_empty());
        }
        Err(e) => eprintln!("error (not Undetermined): {e}"),
        Ok(c) => panic!(
            "expected Undetermined, got a result: t std {:?}, rot std {:?}",
            c.laser.translation_std_mm, c.laser.rotation_std_deg
        ),
    }
}

fn data() -> Option<PathBuf> {
    let root = std::env::var("LRFCAL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        });
    let p = root.join("vlp16-odd");
    p.join("scans").is_dir().then_some(p)
}

#[test]
fn vlp16_odd_board_found_in_18_of_20() {
    let Some(dir) = data() else {
        eprintln!("skipping: vlp16-odd not found");
        return;
    };
    let (obs, _) = lrfcal::lrf::dataset::load(&dir, None).expect("dataset");
    // the VLP-16's 16 rings recovered from the elevation angles
    let r = lrfcal::lrf::segment::rings(&obs.views[0].scan_points).expect("ring structure");
    assert_eq!(r.iter().max().map(|m| m + 1), Some(16));
    let cal = calibrate_scans(&obs, &LrfOptions::default()).expect("calibration");
    let found = cal
        .views
        .iter()
        .filter(|v| {
            v.laser_used && v.n_board_points >= 50 && v.point_plane_median_mm.unwrap_or(1e9) < 20.0
        })
        .count();
    for v in &cal.views {
        eprintln!(
            "{} board {} med {:?} {:?}",
            v.name, v.n_board_points, v.point_plane_median_mm, v.reason
        );
    }
    assert!(found >= 18, "board found in {found} of {}", cal.views.len());
    // LiDAR x (forward) is the camera's z (forward)
    let r = cal.laser.base.rotation;
    assert!(
        r[2][0] > 0.95,
        "laser x in camera: {:?}",
        [r[0][0], r[1][0], r[2][0]]
    );
}

/// A Livox-like non-repetitive scanner (rosette, no rings): no ring structure is claimed, the
/// neighbour distance comes from the measured angular step, every board is found and none in the
/// board-less view.
#[test]
fn livox_rosette_board_found() {
    let rig = LrfRig::cluttered(Scanner::livox());
    let nv = 6;
    let (mut obs, truth) = rig.simulate(nv + 1, 0.3, 7).expect("simulate");
    let gr = rand_distr::Normal::new(0.0, rig.scanner.noise_mm).expect("noise");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
    let (pts, hits, _) = rig.scan(None, &rig.scanner.rays(), &gr, &mut rng);
    assert_eq!(hits, 0);
    obs.views[nv].scan_points = pts;
    let s0 = &obs.views[0].scan_points;
    assert!(
        lrfcal::lrf::segment::rings(s0).is_none(),
        "a rosette has no rings"
    );
    let step = lrfcal::lrf::segment::angular_step(s0, &vec![true; s0.len()]).expect("step");
    // 10 000 rays over a 38.4 deg disc: about 0.34 deg between neighbours
    assert!(
        (0.15..0.8).contains(&step.across.to_degrees()),
        "rosette step {:.3} deg",
        step.across.to_degrees()
    );
    let cal = calibrate_scans(&obs, &opts(LrfKind::ThreeD, 20.0)).expect("calibration");
    for (i, v) in cal.views.iter().take(nv).enumerate() {
        assert!(
            v.laser_used,
            "view {} ({} board hits) not found: {:?}",
            v.name, truth.board_hits[i], v.reason
        );
    }
    assert!(!cal.views[nv].laser_used, "a board in the board-less scan");
    let (er, et) = extrinsic_errors(&cal.extrinsic(), &Pose::from(&truth.extrinsic));
    let rn = cal
        .laser
        .rotation_std_deg
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt();
    let tn = cal
        .laser
        .translation_std_mm
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt();
    eprintln!("livox: rotation {er:.3} deg (std {rn:.3}), translation {et:.1} mm (std {tn:.1})");
    assert!(er < 4.0 * rn + 0.05, "rotation {er} deg, std {rn}");
    assert!(et < 4.0 * tn + 2.0, "translation {et} mm, std {tn}");
}

/// Boards 2-8 m from a VLP-16 (rings up to 280 mm apart on the board): the ring gap measured
/// from the scan is the VLP-16's 2 degrees, and every board beyond 5 m crossed by only 3 rings
/// is one planar piece of the segmentation (the old fixed 150 mm neighbour distance split it ring
/// by ring into lines), with the true plane (within 3 deg and 60 mm).
#[test]
fn far_boards_crossed_by_three_rings_are_one_piece() {
    let rig = LrfRig::far(Scanner::vlp16());
    let nv = 10;
    let (obs, truth) = rig.simulate(nv, 0.3, 11).expect("simulate");
    let s0 = &obs.views[0].scan_points;
    let step = lrfcal::lrf::segment::angular_step(s0, &vec![true; s0.len()]).expect("step");
    assert!((step.across.to_degrees() - 2.0).abs() < 0.05, "{step:?}");
    assert!((step.along.to_degrees() - 0.2).abs() < 0.02, "{step:?}");
    let o = opts(LrfKind::ThreeD, 20.0);
    let gate = lrfcal::lrf::gate_of(&obs.board, &o);
    let e = Pose::from(&truth.extrinsic);
    let inv = e.inverse();
    let mut far3 = 0;
    for (i, v) in obs.views.iter().enumerate() {
        let p = Pose::from(&truth.poses[i]);
        let centre = inv.apply(&p.t);
        if truth.board_rings[i] != 3 || centre.norm() < 5000.0 {
            continue;
        }
        far3 += 1;
        // the true board plane in the laser frame
        let n = inv.r * p.r.column(2).into_owned();
        let d = n.dot(&centre);
        let keep = vec![true; v.scan_points.len()];
        let cands = lrfcal::lrf::segment::candidates_3d(&v.scan_points, &keep, &gate, 150.0, 60.0);
        let ok = cands.iter().any(|c| {
            let s = c.normal.dot(&n);
            s.abs() > 3f64.to_radians().cos() && (c.offset - d * s.signum()).abs() < 60.0
        });
        assert!(
            ok,
            "view {i} ({:.1} m, 3 rings): no piece on the board plane",
            centre.norm() / 1000.0
        );
    }
    assert!(
        far3 >= 1,
        "no board beyond 5 m crossed by 3 rings: {:?}",
        truth.board_rings
    );
}

/// `VLP16-far` trial 14 of the clutter study (10 views 2.4-6 m away + a board-less one): the
/// board points guided by the camera-only poses fell partly beside the boards (floor points
/// along the plane's line on the floor, three boards missed) and the extrinsic was 377 mm off,
/// 3.9x its Cramer-Rao bound. Re-taken at the joint refinement's own geometry
/// (`select::refine_retaken`) every board with >= 3 rings is found, no board point is off the
/// board, and the translation error is within 2x the bound (measured 49 mm, 1.15x).
#[test]
fn far_trial_14_board_points_retaken_at_the_refined_geometry() {
    let rig = LrfRig::far(Scanner::vlp16());
    let (nv, trial) = (10, 14u64);
    let (mut obs, mut truth) = rig.simulate(nv + 1, 0.3, 1000 + trial).expect("simulate");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(77 + trial);
    let gr = rand_distr::Normal::new(0.0, rig.scanner.noise_mm).expect("noise");
    let (pts, _, _) = rig.scan(None, &rig.scanner.rays(), &gr, &mut rng);
    obs.views[nv].scan_points = pts;
    truth.board_hits[nv] = 0;
    truth.board_rings[nv] = 0;
    let o = opts(LrfKind::ThreeD, rig.scanner.noise_mm);
    let cal = calibrate_scans(&obs, &o).expect("calibration");
    let e = Pose::from(&truth.extrinsic);
    for (i, v) in cal.views.iter().enumerate() {
        assert_eq!(
            v.laser_used,
            truth.board_rings[i] >= 3,
            "view {i}: {} rings, used {}: {:?}",
            truth.board_rings[i],
            v.laser_used,
            v.reason
        );
        // every board point's ray meets the true board (backing border included)
        let inv = Pose::from(&truth.poses[i]).inverse();
        let [x0, x1, y0, y1] = rig.board_rect();
        for &k in &v.board_point_indices {
            let u = nalgebra::Vector3::from(obs.views[i].scan_points[k]).normalize();
            let (o_b, v_b) = (inv.apply(&e.t), inv.r * (e.r * u));
            let h = o_b + v_b * (-o_b.z / v_b.z);
            assert!(
                h.x >= x0 && h.x <= x1 && h.y >= y0 && h.y <= y1,
                "view {i}: board point {k} off the board at ({:.0}, {:.0})",
                h.x,
                h.y
            );
        }
    }
    let (_, et) = extrinsic_errors(&cal.extrinsic(), &e);
    let (_, ts, _) = lrfcal::lrf::cramer_rao_of(&obs, &truth, &cal, &o).expect("bound");
    let b = ts.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(
        et < 2.0 * b,
        "translation error {et:.1} mm, bound {b:.1} mm"
    );
}
