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

fn undistorted_rig() -> Rig {
    let mut rig = Rig::table2();
    if let Distortion::Division(d) = &mut rig.camera.distortion {
        d.l1 = 0.0;
        d.l2 = 0.0;
    }
    rig
}

/// The calibration of a distortion-free camera is still right: focal lengths and principal point
/// within 4 of their reported standard deviations of the truth (the covariance is honest, the
/// free centre only widens it), the beam origin and direction likewise, and the fitted distortion
/// small over the image (below `corner_px` at the image corner).
fn assert_still_right(
    cal: &lrfcal::Calibration,
    truth: &lrfcal::sim::Truth,
    what: &str,
    corner_px: f64,
) {
    let k = &truth.camera.intrinsics;
    let (c, u) = (&cal.camera, &cal.uncertainty);
    for (name, est, tru, sd) in [
        ("fx", c.fx, k.fu, u.fx),
        ("fy", c.fy, k.fv, u.fy),
        ("cx", c.cx, k.u0, u.cx),
        ("cy", c.cy, k.v0, u.cy),
    ] {
        assert!(
            (est - tru).abs() < 4.0 * sd.max(1e-9),
            "{what}: {name} {est} vs {tru} (std {sd})"
        );
    }
    let e = truth_errors(
        &cal.camera(),
        &cal.beam().expect("beam"),
        &truth.camera,
        &truth.beam,
    );
    let so = u.origin_mm.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(
        e.e_t < 4.0 * so && e.e_r < 4.0 * u.direction_deg,
        "{what}: {e:?} vs std origin {so} mm, direction {} deg",
        u.direction_deg
    );
    let cam = cal.camera();
    let corner = nalgebra::Vector2::new(0.0, 0.0);
    let u = cam.undistort(&corner).expect("undistort");
    assert!(
        (u - corner).norm() < corner_px,
        "{what}: corner moves to {u:?}"
    );
}

#[test]
fn zero_distortion_linear_stage_falls_back_to_the_image_centre_and_says_so() {
    // noise-free corners: the F_H stack is exactly rank-deficient, the linear stage falls back
    let (obs, truth) = undistorted_rig()
        .simulate(12, Noise::new(0.0, 0.0, 0.0), 1, false)
        .expect("simulate");
    let cal = calibrate(&obs, &Options::default()).expect("calibrate");
    assert!(
        cal.warnings.iter().any(|w| w
            .message
            .contains("distortion too weak to place its centre")),
        "no fallback warning: {:?}",
        cal.warnings
    );
    assert_still_right(&cal, &truth, "noise-free", 0.01);
}

#[test]
fn zero_distortion_with_noise_is_caught_by_the_refined_covariance_and_falls_back() {
    // with 0.3 px noise the F_H stack looks determined (ratio ~0.11 < 0.15) and the linear stage
    // does not fall back; the refined covariance shows the centre is not placed
    for seed in [1, 2, 3] {
        let (obs, truth) = undistorted_rig()
            .simulate(12, Noise::new(0.3, 0.3, 1.0), seed, false)
            .expect("simulate");
        let cal = calibrate(&obs, &Options::default()).expect("calibrate");
        // Free, the centre wanders off the image and a tiny lambda bends the image corner by up
        // to ~25 px (seed 2) to fit noise. `calibrate` sees it in the refined covariance and
        // falls back to the centre tied to the principal point, saying so.
        let w = cal
            .warnings
            .iter()
            .find(|w| {
                w.message
                    .contains("distortion too weak to place its centre")
            })
            .unwrap_or_else(|| panic!("seed {seed}: no warning; {:?}", cal.warnings));
        assert!(w.message.contains("Fell back"), "{}", w.message);
        let c = &cal.camera;
        assert_eq!(c.distortion_center, Some([c.cx, c.cy]), "seed {seed}");
        assert_still_right(&cal, &truth, &format!("seed {seed}, fallback"), 2.0);
        assert_eq!(lrfcal::checks::distortion_centre(&cal), None);
        // the same as asking for the tied centre
        let tied = Options {
            model: lrfcal::calib::ModelOptions {
                center: lrfcal::calib::CenterMode::Tied,
                ..Options::default().model
            },
            ..Options::default()
        };
        let t = calibrate(&obs, &tied).expect("calibrate tied");
        assert!((t.camera.fx - c.fx).abs() < 1e-9 * c.fx, "seed {seed}");
    }
    // controls: the paper's distortion, and a ten times weaker one (centre std ~30 px), pass
    for l in [1.0, 0.1] {
        let mut rig = Rig::table2();
        if let Distortion::Division(d) = &mut rig.camera.distortion {
            d.l1 *= l;
            d.l2 *= l;
        }
        let (obs, _) = rig
            .simulate(12, Noise::new(0.3, 0.3, 1.0), 1, false)
            .expect("simulate");
        let cal = calibrate(&obs, &Options::default()).expect("calibrate");
        assert_eq!(lrfcal::checks::distortion_centre(&cal), None, "scale {l}");
        assert!(!cal
            .warnings
            .iter()
            .any(|w| w.message.contains("distortion too weak")));
    }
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
                laser_px_cov: None,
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
    // the axis it names is the camera's y axis, up to the noise of the estimated board normals
    let axis: Vec<f64> = axis_warning
        .split_once("axis, (")
        .and_then(|(_, r)| r.split_once(')'))
        .map(|(inside, _)| {
            inside
                .split(',')
                .filter_map(|x| x.trim().parse().ok())
                .collect()
        })
        .unwrap_or_default();
    assert!(
        axis.len() == 3 && axis[1].abs() > 0.999 && axis[0].abs() < 0.02 && axis[2].abs() < 0.02,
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
        !cal.warnings
            .iter()
            .any(|w| w.message.contains("rotated about one axis")
                || w.message.contains("translation weakly determined")),
        "{:#?}",
        cal.warnings
    );
}
