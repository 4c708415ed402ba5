//! Bad input to the calibration core: each case gives a named error or warning, never a panic and
//! never a silent result.

use lrfcal::sim::{Noise, Rig};
use lrfcal::{calibrate, Error, Options};

fn sim(n: usize, seed: u64) -> lrfcal::Observations {
    Rig::table2()
        .simulate(n, Noise::new(0.3, 0.3, 1.0), seed, false)
        .expect("sim")
        .0
}

fn warned(cal: &lrfcal::Calibration, view: Option<&str>, needle: &str) -> bool {
    cal.warnings
        .iter()
        .any(|w| w.view.as_deref() == view && w.message.contains(needle))
}

#[test]
fn too_few_views() {
    let obs = sim(2, 1);
    match calibrate(&obs, &Options::default()) {
        Err(Error::TooFewViews {
            usable: 2,
            needed: 3,
            ..
        }) => {}
        other => panic!("expected TooFewViews, got {other:?}"),
    }
    let mut obs = sim(12, 1);
    obs.views.clear();
    assert!(matches!(
        calibrate(&obs, &Options::default()),
        Err(Error::TooFewViews { .. })
    ));
}

#[test]
fn nan_and_out_of_image_corners_are_dropped_with_a_warning() {
    let mut obs = sim(12, 2);
    obs.views[3].corners[5] = Some([f64::NAN, 10.0]);
    obs.views[4].corners[0] = Some([5000.0, 10.0]);
    let cal = calibrate(&obs, &Options::default()).expect("calibrate");
    assert!(warned(&cal, Some("0004"), "NaN or outside"));
    assert!(warned(&cal, Some("0005"), "NaN or outside"));
    assert_eq!(cal.views[3].n_corners, 69);
    assert!(cal.metrics.reprojection_rms_px < 0.6);
}

#[test]
fn bad_ranges_and_spots_are_ignored_with_a_warning() {
    let mut obs = sim(12, 3);
    obs.views[0].range_mm = Some(-5.0);
    obs.views[1].range_mm = Some(f64::NAN);
    obs.views[2].laser_px = Some([f64::INFINITY, 3.0]);
    let cal = calibrate(&obs, &Options::default()).expect("calibrate");
    assert!(warned(&cal, Some("0001"), "not a positive number"));
    assert!(warned(&cal, Some("0002"), "not a positive number"));
    assert!(warned(&cal, Some("0003"), "laser spot"));
    assert!(cal.laser.is_some());
}

#[test]
fn wrong_corner_count_names_the_view() {
    let mut obs = sim(12, 4);
    obs.views[6].corners.pop();
    match calibrate(&obs, &Options::default()) {
        Err(Error::BadView { view, reason }) => {
            assert_eq!(view, "0007");
            assert!(reason.contains("10x7"), "{reason}");
        }
        other => panic!("expected BadView, got {other:?}"),
    }
}

#[test]
fn invalid_board_and_image_size() {
    let mut obs = sim(5, 5);
    obs.board.square_mm = 0.0;
    assert!(matches!(
        calibrate(&obs, &Options::default()),
        Err(Error::Invalid(_))
    ));
    let mut obs = sim(5, 5);
    obs.image_size = [0, 768];
    assert!(matches!(
        calibrate(&obs, &Options::default()),
        Err(Error::Invalid(_))
    ));
}

/// All boards parallel: camera-only, the focal length is unobserved (Zhang's degeneracy). With
/// the laser the ranges fix the board depths, so the focal length stays observed; the principal
/// point is what the parallel boards leave poorly determined, and the covariance says so.
#[test]
fn parallel_boards_are_reported_as_degenerate() {
    let mut rig = Rig::table2();
    rig.max_tilt_deg = 0.5;
    let (obs, truth) = rig
        .simulate(12, Noise::new(0.3, 0.3, 1.0), 6, false)
        .expect("sim");
    let mut cam_only = obs.clone();
    for v in &mut cam_only.views {
        v.laser_px = None;
        v.range_mm = None;
    }
    match calibrate(&cam_only, &Options::default()) {
        Err(Error::Degenerate { unobserved, .. }) => assert!(unobserved.contains("focal")),
        Ok(cal) => assert!(
            cal.warnings
                .iter()
                .any(|w| w.message.contains("degenerate") && w.message.contains("focal")),
            "no degeneracy warning: {:?}",
            cal.warnings
        ),
        Err(e) => panic!("unexpected error {e}"),
    }
    let cal = calibrate(&obs, &Options::default()).expect("joint");
    assert!(
        cal.warnings
            .iter()
            .any(|w| w.message.contains("principal point poorly observed")),
        "{:?}",
        cal.warnings
    );
    assert!(
        (cal.camera.fx - truth.camera.intrinsics.fu).abs() < 4.0 * cal.uncertainty.fx
            && cal.uncertainty.fx < 10.0
    );
}

#[test]
fn boards_at_one_distance_leave_the_beam_unobserved() {
    let mut rig = Rig::table2();
    rig.range_span = [400.0, 400.5];
    let (obs, _) = rig
        .simulate(12, Noise::new(0.3, 0.3, 1.0), 7, false)
        .expect("sim");
    let cal = calibrate(&obs, &Options::default()).expect("calibrate");
    assert!(
        cal.warnings
            .iter()
            .any(|w| w.message.contains("degenerate: beam")),
        "no beam degeneracy warning: {:?}",
        cal.warnings
    );
}

#[test]
fn one_spot_and_few_ranges_give_camera_only_result() {
    let mut obs = sim(8, 8);
    for (i, v) in obs.views.iter_mut().enumerate() {
        if i > 0 {
            v.laser_px = None;
        }
        if i > 3 {
            v.range_mm = None;
        }
    }
    // issue 13: a 1-D laser whose beam cannot be placed is an error (exit 3), not a
    // camera-only success; --camera-only asks for the camera alone
    match calibrate(&obs, &Options::default()) {
        Err(lrfcal::Error::Undetermined { params, cause, .. }) => {
            assert!(params.contains("laser"), "{params}");
            assert!(cause.contains("at least 6"), "{cause}");
        }
        other => panic!("expected Undetermined, got {:?}", other.map(|c| c.status)),
    }
    let opts = Options {
        camera_only: true,
        ..Options::default()
    };
    let cal = calibrate(&obs, &opts).expect("camera only");
    assert!(cal.laser.is_none());
}

#[test]
fn forced_visible_without_spots_is_an_error() {
    let (obs, _) = Rig::table2()
        .simulate(8, Noise::none(), 9, true)
        .expect("sim");
    let opts = Options {
        laser: lrfcal::calib::LaserMode::Visible,
        ..Options::default()
    };
    match calibrate(&obs, &opts) {
        Err(e @ Error::TooFewSpots { spots: 0 }) => {
            assert!(e.to_string().contains("calibrate it as invisible"))
        }
        other => panic!("expected Laser error, got {other:?}"),
    }
}

/// A beam through the camera centre puts every spot on one image point. For this method that is
/// not degenerate (the board planes place the spots, the ranges the origin): the result is as
/// good as with an offset beam, and no degeneracy is claimed.
#[test]
fn beam_through_camera_centre_is_not_degenerate() {
    let mut rig = Rig::table2();
    rig.beam = lrfcal::laser::Beam::new(nalgebra::Vector3::zeros(), nalgebra::Vector3::z());
    let (obs, truth) = rig
        .simulate(12, Noise::new(0.5, 0.5, 1.0), 1, false)
        .expect("sim");
    let cal = calibrate(&obs, &Options::default()).expect("calibrate");
    assert!(
        !cal.warnings
            .iter()
            .any(|w| w.message.contains("degenerate")),
        "{:?}",
        cal.warnings
    );
    let b = cal.beam().expect("beam");
    let u = &cal.uncertainty;
    let o_sd = (u.origin_mm.iter().map(|x| x * x).sum::<f64>()).sqrt();
    assert!((b.origin - truth.beam.origin).norm() < 4.0 * o_sd && o_sd < 3.0);
    assert!(u.direction_deg < 1.0);
}

/// Huber loss without rejection: a 100 mm range outlier pulls the plain least-squares origin by
/// millimetres; the robust loss keeps it near the clean solution.
#[test]
fn huber_loss_limits_an_outlier() {
    let (obs, truth) = Rig::table2()
        .simulate(12, Noise::new(0.5, 0.5, 1.0), 21, false)
        .expect("sim");
    let mut bad = obs.clone();
    *bad.views[3].range_mm.as_mut().expect("range") += 100.0;
    // the range weight imposed (1 mm): Huber's threshold is on normalised residuals, and a noise
    // estimated from the contaminated ranges would absorb the outlier into the normalisation;
    // one corner noise for all views (their noise is equal here), so only the loss differs
    let base = Options {
        reject_outliers: false,
        estimate_range_noise: false,
        corner_noise_per_view: false,
        ..Options::default()
    };
    let plain = calibrate(&bad, &base).expect("plain");
    let huber = calibrate(
        &bad,
        &Options {
            huber: Some(2.0),
            ..base.clone()
        },
    )
    .expect("huber");
    let err = |c: &lrfcal::Calibration| (c.beam().expect("beam").origin - truth.beam.origin).norm();
    let clean = calibrate(&obs, &base).expect("clean");
    assert!(
        err(&huber) < 0.5 * err(&plain),
        "huber {} vs plain {}",
        err(&huber),
        err(&plain)
    );
    assert!(
        err(&huber) < err(&clean) + 1.5,
        "huber {} vs clean {}",
        err(&huber),
        err(&clean)
    );
}

/// `--laser auto` on an invisible-beam set where 2 of 16 images show a "spot" (a reflection): the
/// beam is taken as invisible, the spots are ignored and said so, and the result equals the
/// `--laser invisible` one.
#[test]
fn auto_laser_ignores_a_few_spurious_spots() {
    let rig = Rig::scenario(lrfcal::sim::Scenario::WideAngle);
    let (mut o, _) = rig
        .simulate(16, Noise::new(0.3, 0.3, 2.0), 9, true)
        .unwrap();
    assert!(o.views.iter().all(|v| v.laser_px.is_none()));
    o.views[2].laser_px = Some([300.0, 200.0]);
    o.views[7].laser_px = Some([410.0, 260.0]);
    let opts = Options {
        sigma_range_mm: 2.0,
        ..Options::default()
    };
    let auto = calibrate(&o, &opts).unwrap();
    assert!(
        warned(&auto, None, "taken as invisible"),
        "{:#?}",
        auto.warnings
    );
    let inv = calibrate(
        &o,
        &Options {
            laser: lrfcal::calib::LaserMode::Invisible,
            ..opts
        },
    )
    .unwrap();
    let (a, b) = (auto.laser.unwrap(), inv.laser.unwrap());
    for k in 0..3 {
        assert!((a.origin[k] - b.origin[k]).abs() < 1e-6, "{a:?} vs {b:?}");
    }
    assert!(!a.visible);
}
