//! Issue #14, end to end: the simulator renders the camera image of the same scene as the LiDAR
//! scan (the board on its stand in the cluttered room; [`LrfRig::render`]), the corners are
//! *detected* in the rendered images (not projected), and detection -> camera calibration ->
//! board choice in the whole-scene clouds -> joint refinement is checked against the ground truth.
//! Cheap: 6 views of 640 x 480.

use lrfcal::camera::{Camera, Distortion, Division, Intrinsics};
use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, extrinsic_errors, LrfKind, LrfOptions};
use lrfcal::sim::render::RenderOptions;

#[test]
fn rendered_images_and_clouds_calibrate_end_to_end() {
    let mut rig = LrfRig::cluttered(Scanner::vlp16());
    // a 640 x 480 camera: the 1024 x 768 one scaled by 0.625 (the division coefficients by
    // 1 / 0.625^2 and 1 / 0.625^4)
    rig.image_size = [640, 480];
    rig.camera = Camera {
        intrinsics: Intrinsics::new(531.25, 531.25, 0.0, 320.0, 240.0),
        distortion: Distortion::Division(Division::new([318.0, 237.5], 1.5744e-6, 1.049e-12)),
    };
    rig.distance_mm = [1000.0, 2000.0];
    let nv = 6;
    let (mut obs, truth) = rig.simulate(nv, 0.0, 3).expect("simulate");
    let det = ChessboardDetector::default();
    let mut worst_px = 0.0f64;
    for (k, v) in obs.views.iter_mut().enumerate() {
        let pose = Pose::from(&truth.poses[k]);
        let ro = RenderOptions {
            spot: None,
            seed: 100 + k as u64,
            ..RenderOptions::default()
        };
        let img = rig.render(&pose, &ro);
        let d = detect_image(&img, &rig.board, LaserMode::Invisible, true, &det)
            .unwrap_or_else(|e| panic!("view {k}: board not detected in the rendered image: {e}"));
        // the detected corners against the projected truth
        for (c, t) in d.corners.iter().zip(&v.corners) {
            let (Some(c), Some(t)) = (c, t) else {
                panic!("view {k}: a corner missing");
            };
            worst_px = worst_px.max((c[0] - t[0]).hypot(c[1] - t[1]));
        }
        v.corners = d.corners;
    }
    assert!(
        worst_px < 0.5,
        "detected corners up to {worst_px:.2} px from the truth"
    );
    let opts = LrfOptions {
        kind: Some(LrfKind::ThreeD),
        sigma_prior_mm: rig.scanner.noise_mm,
        ..Default::default()
    };
    let cal = calibrate_scans(&obs, &opts).expect("calibration");
    assert_eq!(cal.status, "ok");
    for (i, v) in cal.views.iter().enumerate() {
        if truth.board_rings[i] >= 3 {
            assert!(v.laser_used, "view {} not used: {:?}", v.name, v.reason);
        }
    }
    let te = Pose::from(&truth.extrinsic);
    let (er, et) = extrinsic_errors(&cal.extrinsic(), &te);
    let rs = cal.laser.rotation_std_deg;
    let ts = cal.laser.translation_std_mm;
    let rn = rs.iter().map(|x| x * x).sum::<f64>().sqrt();
    let tn = ts.iter().map(|x| x * x).sum::<f64>().sqrt();
    eprintln!(
        "end to end: rotation {er:.3} deg (std {rn:.3}), translation {et:.1} mm (std {tn:.1})"
    );
    assert!(rn > 0.0 && tn > 0.0);
    assert!(er < 4.0 * rn + 0.05, "rotation error {er} deg vs std {rn}");
    assert!(et < 4.0 * tn + 2.0, "translation error {et} mm vs std {tn}");
    // the camera from the detected corners
    let fx = cal.camera.fx;
    assert!((fx - 531.25).abs() < 0.02 * 531.25, "fx {fx}");
}
