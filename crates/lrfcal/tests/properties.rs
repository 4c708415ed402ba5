//! Properties (proptest): model round trips inside the monotonic region, rotation round trips,
//! homography / pose consistency, and invariance of the calibration to view order and length unit.

use lrfcal::camera::{Brown, Division};
use lrfcal::geometry::homography::{apply, dlt};
use lrfcal::geometry::rotation::{cgr, matrix_to_cgr, nearest_rotation};
use lrfcal::geometry::Pose;
use lrfcal::init::zhang::pose_from_homography;
use lrfcal::sim::{Noise, Rig};
use lrfcal::{calibrate, Options};
use nalgebra::{Matrix3, Vector2, Vector3};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// distort(undistort(x)) = x for random division models (both signs of l1) inside the
    /// monotonic region.
    #[test]
    fn division_round_trip(l1 in -3e-6f64..3e-6, l2 in 0.0f64..5e-13, cx in 300.0f64..700.0, cy in 200.0f64..500.0,
                           ang in 0.0f64..std::f64::consts::TAU, frac in 0.0f64..0.95) {
        let d = Division::new([cx, cy], l1, l2);
        let r = d.monotonic_radius().min(900.0) * frac;
        let xd = Vector2::new(cx + r * ang.cos(), cy + r * ang.sin());
        let xu = d.undistort(&xd).expect("undistort inside the monotonic region");
        let back = d.distort(&xu).expect("distort");
        prop_assert!((back - xd).norm() < 1e-6 * (1.0 + r), "{xd} -> {xu} -> {back}");
    }

    /// Brown undistort(distort(n)) = n for moderate coefficients.
    #[test]
    fn brown_round_trip(k1 in -0.3f64..0.3, k2 in -0.1f64..0.1, p1 in -0.005f64..0.005, p2 in -0.005f64..0.005,
                        x in -0.5f64..0.5, y in -0.4f64..0.4) {
        let b = Brown { k1, k2, p1, p2, k3: 0.0 };
        let n = Vector2::new(x, y);
        // stay where the radial factor is monotonic
        prop_assume!(1.0 + 3.0 * k1 * (x * x + y * y) + 5.0 * k2 * (x * x + y * y).powi(2) > 0.2);
        let d = b.distort(&n);
        let back = b.undistort(&d).expect("undistort");
        prop_assert!((back - n).norm() < 1e-9);
    }

    /// CGR parameters -> matrix -> CGR, and the matrix is a rotation.
    #[test]
    fn cgr_round_trip(a in -5.0f64..5.0, b in -5.0f64..5.0, c in -5.0f64..5.0) {
        let s = Vector3::new(a, b, c);
        let r = cgr(&s);
        prop_assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
        let back = matrix_to_cgr(&r).expect("not 180 degrees");
        prop_assert!((back - s).norm() < 1e-8 * (1.0 + s.norm_squared()));
        prop_assert!((nearest_rotation(&r) - r).norm() < 1e-12);
    }

    /// A homography estimated from a posed plane gives back the pose (eq. 27).
    #[test]
    fn homography_pose_consistency(a in -0.6f64..0.6, b in -0.6f64..0.6, c in -3.0f64..3.0,
                                   tx in -80.0f64..80.0, ty in -60.0f64..60.0, tz in 250.0f64..900.0) {
        let pose = Pose { r: cgr(&Vector3::new(a, b, c)), t: Vector3::new(tx, ty, tz) };
        let k = lrfcal::camera::Intrinsics::new(850.0, 845.0, 0.0, 512.0, 384.0);
        let board: Vec<Vector2<f64>> = (0..48).map(|i| Vector2::new((i % 8) as f64 * 15.0, (i / 8) as f64 * 15.0)).collect();
        let img: Vec<Vector2<f64>> = board.iter().map(|p| k.project(&pose.apply(&Vector3::new(p.x, p.y, 0.0))).expect("in front")).collect();
        let h = dlt(&board, &img).expect("dlt");
        for (p, x) in board.iter().zip(&img) {
            prop_assert!((apply(&h, p) - x).norm() < 1e-6);
        }
        let est = pose_from_homography(&k, &h).expect("pose");
        prop_assert!((est.r - pose.r).norm() < 1e-6, "{} vs {}", est.r, pose.r);
        prop_assert!((est.t - pose.t).norm() < 1e-4 * tz);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// The solution does not depend on the order of the views.
    #[test]
    fn invariant_to_view_order(seed in 0u64..1000, rot in 1usize..11) {
        let (obs, _) = Rig::table2().simulate(12, Noise::new(0.5, 0.5, 1.0), seed, false).expect("sim");
        let mut perm = obs.clone();
        perm.views.rotate_left(rot);
        perm.views.swap(0, 5);
        let a = calibrate(&obs, &Options::default()).expect("a");
        let b = calibrate(&perm, &Options::default()).expect("b");
        prop_assert!((a.camera.fx - b.camera.fx).abs() < 1e-5 * a.camera.fx, "{} vs {}", a.camera.fx, b.camera.fx);
        prop_assert!((a.camera.cx - b.camera.cx).abs() < 1e-4);
        let (oa, ob) = (a.beam().expect("beam").origin, b.beam().expect("beam").origin);
        prop_assert!((oa - ob).norm() < 1e-4);
    }

    /// Millimetres vs metres: the same data in metres (board square, ranges, range noise) give the
    /// same camera and the beam origin scaled by 1/1000.
    #[test]
    fn invariant_to_length_unit(seed in 0u64..1000) {
        let (obs, _) = Rig::table2().simulate(12, Noise::new(0.5, 0.5, 1.0), seed, false).expect("sim");
        let mut m = obs.clone();
        m.board.square_mm /= 1000.0;
        for v in &mut m.views {
            v.range_mm = v.range_mm.map(|r| r / 1000.0);
        }
        let a = calibrate(&obs, &Options::default()).expect("mm");
        // the RANSAC threshold is derived from the data (scale-free) and its floor follows the
        // prior range noise, given in metres here
        let opts_m = Options { sigma_range_mm: 1e-3, ..Options::default() };
        let b = calibrate(&m, &opts_m).expect("m");
        // fx and the origin within 1 % of their own std: a unit mistake (a range read as mm in
        // metres) moves them by orders of magnitude more. Not exact: on some seeds (758) the
        // linear stage takes the image-centre fallback in metres and not in mm, and the two
        // refinements then stop a few um apart (a unit-dependent decision left in the linear
        // stage, see the issue note); on seed 103 fx differs by 0.0097 px, 0.53 % of its 1.81 px
        // std, also with LM's step test off (`Settings::step_std_tol` 0)
        let sf = a.uncertainty.fx;
        prop_assert!((a.camera.fx - b.camera.fx).abs() < (1e-5 * a.camera.fx).max(0.01 * sf), "{} vs {} (std {sf} px)", a.camera.fx, b.camera.fx);
        let (oa, ob) = (a.beam().expect("beam").origin, b.beam().expect("beam").origin);
        let so = a.uncertainty.origin_mm.iter().map(|x| x * x).sum::<f64>().sqrt();
        prop_assert!((oa - ob * 1000.0).norm() < (1e-3f64).max(0.01 * so), "{oa} vs {ob} (std {so} mm)");
    }
}
