//! Issue #14: the optional hints `--board-region` and `--initial-extrinsic` restrict the board
//! choice. A decoy panel that moves with the board (same size, 900 mm to the camera's right in
//! every view) is explained by a second extrinsic exactly as well as the board by the true one:
//! the automatic choice can take either; each hint picks the board. On an ordinary cluttered set
//! the hints agree with the automatic choice.

use lrfcal::geometry::Pose;
use lrfcal::lrf::hints::{BoardRegion, Hints};
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, extrinsic_errors, LrfKind, LrfOptions};
use nalgebra::Vector3;

fn opts(hints: Hints) -> LrfOptions {
    LrfOptions {
        kind: Some(LrfKind::ThreeD),
        sigma_prior_mm: 20.0,
        hints,
        ..Default::default()
    }
}

/// The decoy rig: boards near the image centre (so that one box holds every board and no decoy).
fn decoy_rig() -> LrfRig {
    let mut rig = LrfRig::cluttered(Scanner::vlp16());
    rig.distance_mm = [1200.0, 1800.0];
    rig.centre_span = [0.4, 0.6];
    rig.decoy_offset_mm = Some([900.0, 0.0, 0.0]);
    rig
}

/// A box (laser frame) around every true board centre, 250 mm beyond them.
fn box_around(centres: &[Vector3<f64>]) -> BoardRegion {
    let mut b = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for c in centres {
        for a in 0..3 {
            b[2 * a] = b[2 * a].min(c[a] - 250.0);
            b[2 * a + 1] = b[2 * a + 1].max(c[a] + 250.0);
        }
    }
    BoardRegion::Box(b)
}

#[test]
fn hints_pick_the_board_over_a_decoy_that_moves_with_it() {
    let rig = decoy_rig();
    let (obs, truth) = rig.simulate(8, 0.3, 21).expect("simulate");
    let te = Pose::from(&truth.extrinsic);
    let inv = te.inverse();
    let b = &rig.board;
    let mid = Vector3::new(
        (b.cols - 1) as f64 * b.square_mm / 2.0,
        (b.rows - 1) as f64 * b.square_mm / 2.0,
        0.0,
    );
    let board_c: Vec<Vector3<f64>> = truth
        .poses
        .iter()
        .map(|p| inv.apply(&Pose::from(p).apply(&mid)))
        .collect();
    let decoy_c: Vec<Vector3<f64>> = truth
        .poses
        .iter()
        .map(|p| inv.apply(&(Pose::from(p).apply(&mid) + Vector3::new(900.0, 0.0, 0.0))))
        .collect();
    let region = box_around(&board_c);
    assert!(
        decoy_c.iter().all(|c| !region.contains(c)),
        "the test's box must exclude every decoy"
    );
    // the decoy's extrinsic: t - offset
    let decoy_e = Pose {
        r: te.r,
        t: te.t - Vector3::new(900.0, 0.0, 0.0),
    };
    let auto = calibrate_scans(&obs, &opts(Hints::default())).expect("automatic");
    let (_, et_true) = extrinsic_errors(&auto.extrinsic(), &te);
    let (_, et_decoy) = extrinsic_errors(&auto.extrinsic(), &decoy_e);
    eprintln!(
        "automatic: {et_true:.1} mm from the truth, {et_decoy:.1} mm from the decoy's extrinsic"
    );
    // either explanation, nothing in between
    assert!(et_true.min(et_decoy) < 30.0, "{et_true} / {et_decoy}");
    // this set (seed 21) is one the automatic choice gets wrong: the decoy's extrinsic
    assert!(
        et_decoy < 30.0,
        "automatic took the board here (was the decoy): {et_true}"
    );
    let with_region = calibrate_scans(
        &obs,
        &opts(Hints {
            board_region: Some(region),
            initial_extrinsic: None,
        }),
    )
    .expect("with --board-region");
    let (er, et) = extrinsic_errors(&with_region.extrinsic(), &te);
    assert!(et < 30.0 && er < 1.0, "--board-region: {et} mm, {er} deg");
    // a rough guess: 5 deg and 150 mm off
    let guess = Pose {
        r: lrfcal::geometry::rotation::cgr(&Vector3::new(0.03, -0.02, 0.01)) * te.r,
        t: te.t + Vector3::new(-100.0, 80.0, 80.0),
    };
    let with_guess = calibrate_scans(
        &obs,
        &opts(Hints {
            board_region: None,
            initial_extrinsic: Some((&guess).into()),
        }),
    )
    .expect("with --initial-extrinsic");
    let (er, et) = extrinsic_errors(&with_guess.extrinsic(), &te);
    assert!(
        et < 30.0 && er < 1.0,
        "--initial-extrinsic: {et} mm, {er} deg"
    );
}

#[test]
fn hints_agree_with_the_automatic_choice_when_it_is_right() {
    let rig = LrfRig::cluttered(Scanner::vlp16());
    let (obs, truth) = rig.simulate(6, 0.3, 5).expect("simulate");
    let te = Pose::from(&truth.extrinsic);
    let auto = calibrate_scans(&obs, &opts(Hints::default())).expect("automatic");
    let guess = Pose {
        r: lrfcal::geometry::rotation::cgr(&Vector3::new(-0.04, 0.03, 0.02)) * te.r,
        t: te.t + Vector3::new(120.0, -100.0, 60.0),
    };
    let hinted = calibrate_scans(
        &obs,
        &opts(Hints {
            // a generous ball in front of the scanner
            board_region: Some(BoardRegion::Sphere {
                centre: [2000.0, 0.0, 0.0],
                radius: 2500.0,
            }),
            initial_extrinsic: Some((&guess).into()),
        }),
    )
    .expect("hinted");
    let (er, et) = extrinsic_errors(&auto.extrinsic(), &hinted.extrinsic());
    assert!(
        er < 1e-6 && et < 1e-6,
        "hints changed a right choice: {er} deg {et} mm"
    );
    let used = |c: &lrfcal::lrf::LrfCalibration| c.views.iter().filter(|v| v.laser_used).count();
    assert_eq!(used(&auto), used(&hinted));
    // a wrong guess (the laser 1 m off) leaves no board: an error naming the hint, not a result
    let wrong = Pose {
        r: te.r,
        t: te.t + Vector3::new(0.0, 0.0, 1000.0),
    };
    let e = calibrate_scans(
        &obs,
        &opts(Hints {
            board_region: None,
            initial_extrinsic: Some((&wrong).into()),
        }),
    )
    .expect_err("a guess 1 m off");
    assert!(e.to_string().contains("--initial-extrinsic"), "{e}");
}
