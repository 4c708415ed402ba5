//! Degenerate inputs the calibration must name rather than answer confidently (issue #7):
//! distortion too weak to place its centre (fallback, result still right) and 3-D scans of boards
//! all rotated about one axis (the translation along it is unobserved).

use lrfcal::camera::{Camera, Distortion};
use lrfcal::geometry::rotation::cgr;
use lrfcal::geometry::Pose;
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, LrfOptions};
use lrfcal::metrics::truth_errors;
use lrfcal::sim::{Noise, Rig};
use lrfcal::{calibrate, Observations, Options, View};
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

#[test]
fn zero_distortion_falls_back_to_the_image_centre_and_says_so() {
    let mut rig = Rig::table2();
    if let Distortion::Division(d) = &mut rig.camera.distortion {
        d.l1 = 0.0;
        d.l2 = 0.0;
    }
    for seed in [1, 2, 3] {
        let (obs, truth) = rig
            .simulate(12, Noise::new(0.3, 0.3, 1.0), seed, false)
            .expect("simulate");
        let cal = calibrate(&obs, &Options::default()).expect("calibrate");
        assert!(
            cal.warnings
                .iter()
                .any(|w| w.message.contains("distortion too weak to place its centre")),
            "seed {seed}: no fallback warning: {:?}",
            cal.warnings
        );
        let e = truth_errors(
            &cal.camera(),
            &cal.beam().expect("beam"),
            &truth.camera,
            &truth.beam,
        );
        // the calibration is still right: focal length and principal point within a fraction
        // of a percent, the beam within a millimetre and a tenth of a degree
        assert!(e.e_fu < 0.5 && e.e_fv < 0.5, "seed {seed}: {e:?}");
        assert!(e.e_u0 < 1.0 && e.e_v0 < 1.0, "seed {seed}: {e:?}");
        assert!(e.e_t < 2.0 && e.e_r < 0.1, "seed {seed}: {e:?}");
        // and the fitted distortion stays negligible over the image (< 0.5 px at the corner)
        let cam = cal.camera();
        let corner = nalgebra::Vector2::new(0.0, 0.0);
        let u = cam.undistort(&corner).expect("undistort");
        assert!((u - corner).norm() < 0.5, "seed {seed}: {u:?}");
    }
    // a normally distorted camera gets no such warning
    let (obs, _) = Rig::table2()
        .simulate(12, Noise::new(0.3, 0.3, 1.0), 1, false)
        .expect("simulate");
    let cal = calibrate(&obs, &Options::default()).expect("calibrate");
    assert!(!cal
        .warnings
        .iter()
        .any(|w| w.message.contains("distortion too weak")));
}

fn rot_y(deg: f64) -> Matrix3<f64> {
    cgr(&(Vector3::y() * (deg.to_radians() / 2.0).tan()))
}

fn rot_x(deg: f64) -> Matrix3<f64> {
    cgr(&(Vector3::x() * (deg.to_radians() / 2.0).tan()))
}

/// 12 views of the 3-D rig with board orientations `rot(k)`: corners from the camera, scan
/// points where the scanner's rays hit the board (laser frame, with the scanner's noise).
fn scans_with(rig: &LrfRig, rot: impl Fn(usize) -> Matrix3<f64>, seed: u64) -> Observations {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let corner_noise = Normal::new(0.0, 0.3).expect("normal");
    let range_noise = Normal::new(0.0, rig.scanner.noise_mm).expect("normal");
    let e = Pose::from(&rig.extrinsic);
    let b = rig.board;
    let c = Vector3::new(
        (b.cols - 1) as f64 * b.square_mm / 2.0,
        (b.rows - 1) as f64 * b.square_mm / 2.0,
        0.0,
    );
    let [x0, x1, y0, y1] = rig.board_rect();
    let rays = rig.scanner.rays();
    let cam: &Camera = &rig.camera;
    let views = (0..12)
        .map(|k| {
            let kf = k as f64;
            let centre = Vector3::new(
                150.0 * (1.7 * kf).sin(),
                80.0 * (1.3 * kf).cos(),
                1300.0 + 70.0 * kf,
            );
            let r = rot(k);
            let pose = Pose {
                r,
                t: centre - r * c,
            };
            let corners = (0..b.len())
                .map(|i| {
                    let x = cam.project(&pose.apply(&b.point(i)))?;
                    Some([
                        x.x + corner_noise.sample(&mut rng),
                        x.y + corner_noise.sample(&mut rng),
                    ])
                })
                .collect();
            let inv = pose.inverse();
            let scan_points = rays
                .iter()
                .filter_map(|u| {
                    let o = inv.apply(&e.t);
                    let v = inv.r * (e.r * u);
                    if v.z.abs() < 1e-9 {
                        return None;
                    }
                    let s = -o.z / v.z;
                    let p = o + v * s;
                    (s > 0.0 && p.x >= x0 && p.x <= x1 && p.y >= y0 && p.y <= y1).then(|| {
                        let m = s + range_noise.sample(&mut rng);
                        [u.x * m, u.y * m, u.z * m]
                    })
                })
                .collect();
            View {
                name: format!("{:04}", k + 1),
                corners,
                laser_px: None,
                range_mm: None,
                scan_points,
            }
        })
        .collect();
    Observations {
        image_size: rig.image_size,
        board: b,
        views,
    }
}

#[test]
fn boards_rotated_about_one_axis_leave_the_translation_along_it_unobserved() {
    let rig = LrfRig::new(Scanner::lidar16());
    // every board turned about the camera's y axis only (-40..40 deg): all normals lie in the
    // x-z plane; the plane constraints do not fix the laser's translation along y
    let one_axis = scans_with(&rig, |k| rot_y(-40.0 + 80.0 * k as f64 / 11.0), 5);
    let cal = calibrate_scans(&one_axis, &LrfOptions::default()).expect("calibrate");
    let msgs: Vec<&str> = cal.warnings.iter().map(|w| w.message.as_str()).collect();
    let axis_warning = msgs
        .iter()
        .find(|m| m.contains("rotated about one axis"))
        .unwrap_or_else(|| panic!("no one-axis warning: {msgs:#?}"));
    // the axis it names is the camera's y axis
    assert!(
        axis_warning.contains("(0.00, 1.00, 0.00)")
            || axis_warning.contains("(0.00, -1.00, 0.00)")
            || axis_warning.contains("(-0.00, 1.00, 0.00)")
            || axis_warning.contains("(-0.00, -1.00, 0.00)"),
        "{axis_warning}"
    );
    // and the refined covariance agrees: the translation is weakly determined along that axis
    // (or not at all)
    let cov_warning = msgs.iter().find(|m| {
        m.contains("translation weakly determined") || m.contains("could not be computed")
    });
    assert!(
        cov_warning.is_some(),
        "no covariance warning on the translation: {msgs:#?}"
    );
    if let Some(m) = cov_warning.filter(|m| m.contains("translation weakly determined")) {
        let along = m.split("along (").nth(1).unwrap_or("");
        let y: f64 = along
            .split(',')
            .nth(1)
            .and_then(|s| s.trim().parse().ok())
            .unwrap_or(0.0);
        assert!(y.abs() > 0.9, "weak direction is not y: {m}");
    }

    // control: the same rig with boards turned about two axes gets neither warning
    let two_axes = scans_with(
        &rig,
        |k| {
            let a = -40.0 + 80.0 * k as f64 / 11.0;
            if k % 2 == 0 {
                rot_y(a)
            } else {
                rot_x(a * 0.8)
            }
        },
        5,
    );
    let cal = calibrate_scans(&two_axes, &LrfOptions::default()).expect("calibrate");
    assert!(
        !cal.warnings.iter().any(|w| w.message.contains("rotated about one axis")
            || w.message.contains("translation weakly determined")),
        "{:#?}",
        cal.warnings
    );
}
