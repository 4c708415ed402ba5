//! The renderer's own accuracy, labelling under a 180-degree turn, and detector failure modes.

use lrfcal::detect::{detect_image, ChessboardDetector, DetectError, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::obs::Board;
use lrfcal::sim::render::{corner_truth, render, render_dataset, DatasetOptions, RenderOptions};
use lrfcal::sim::{Noise, Rig};
use nalgebra::{Matrix3, Vector3};

fn view(rig: &Rig, seed: u64) -> Pose {
    let (_, truth) = rig.simulate(1, Noise::none(), seed, true).unwrap();
    (&truth.poses[0]).into()
}

#[test]
fn supersampling_converges() {
    // 8x8 supersampling with analytic edge ramps against 32x32: mean difference far below one
    // level
    let rig = Rig::table2();
    let pose = view(&rig, 2);
    let o = RenderOptions {
        spot: None,
        ..RenderOptions::clean()
    };
    let a = render(&rig, &pose, None, &o);
    let b = render(
        &rig,
        &pose,
        None,
        &RenderOptions {
            supersample: 32,
            ..o
        },
    );
    let (mut sum, mut mx, mut n) = (0.0, 0u8, 0usize);
    for (p, q) in a.as_raw().iter().zip(b.as_raw()) {
        let d = p.abs_diff(*q);
        if d > 0 {
            n += 1;
        }
        mx = mx.max(d);
        sum += d as f64;
    }
    let mean = sum / a.as_raw().len() as f64;
    eprintln!("8x8 vs 32x32: max {mx} levels, mean {mean:.5}, {n} values differ");
    // interior checker edges are integrated analytically; the board outline and the background
    // border are point-sampled, hence a few levels there
    assert!(mx <= 4 && mean < 0.01);
}

#[test]
fn edge_position_is_unbiased() {
    // fronto-parallel board, no distortion: the 50 % crossing of the rendered edge profile across
    // a vertical checker edge lies at the projected edge to < 0.005 px
    let mut rig = Rig::table2();
    rig.camera.distortion = lrfcal::camera::Distortion::Division(lrfcal::camera::Division::new(
        [512.0, 384.0],
        0.0,
        0.0,
    ));
    let pose = Pose {
        r: Matrix3::identity(),
        t: Vector3::new(-60.123, -40.0, 400.0),
    };
    let img = render(
        &rig,
        &pose,
        None,
        &RenderOptions {
            spot: None,
            ..RenderOptions::clean()
        },
    );
    // edge x = 2 squares = 30 mm -> u = 512 + 850 (30 - 60.123) / 400
    let u_edge: f64 = 512.0 + 850.0 * (30.0 - 60.123) / 400.0;
    // a row through the middle of square row 1 (y in 15..30 mm): v = 384 + 850 (22.5 - 40) / 400
    let v = (384.0f64 + 850.0 * (22.5 - 40.0) / 400.0).round() as u32;
    let g = |u: u32| img.get_pixel(u, v)[1] as f64;
    let u0 = u_edge.round() as u32;
    // find the crossing between the two pixels around the edge by the area argument: the
    // pixel straddling the edge has value black + (white - black) * fraction
    let (lo, hi) = (g(u0 - 3), g(u0 + 3));
    let (dark, bright) = (lo.min(hi), lo.max(hi));
    let f = (g(u0) - dark) / (bright - dark);
    let frac_bright_right = if hi > lo { f } else { 1.0 - f };
    // pixel u0 spans [u0 - 0.5, u0 + 0.5]; the bright part is right of the edge when hi > lo
    let est = u0 as f64 + 0.5 - frac_bright_right;
    eprintln!("edge at {u_edge:.4}, rendered {est:.4}");
    assert!(
        (est - u_edge).abs() < 0.01,
        "edge {u_edge} rendered at {est}"
    );
}

#[test]
fn labelling_survives_180_degree_turn() {
    // the same board turned by 180 degrees in its plane about its centre: the detector must label
    // the same physical corners (board origin = the corner next to the black corner square)
    let rig = Rig::table2();
    let pose = view(&rig, 4);
    let b = rig.board;
    let (w, h) = (
        (b.cols - 1) as f64 * b.square_mm,
        (b.rows - 1) as f64 * b.square_mm,
    );
    // rotating the board content by 180 deg = relabelling; render the physical board turned
    let turn = Pose {
        r: Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0),
        t: Vector3::new(w, h, 0.0),
    };
    let turned = Pose {
        r: pose.r * turn.r,
        t: pose.r * turn.t + pose.t,
    };
    let det = ChessboardDetector::default();
    for p in [pose, turned] {
        let img = render(
            &rig,
            &p,
            None,
            &RenderOptions {
                spot: None,
                ..Default::default()
            },
        );
        let d = detect_image(&img, &b, LaserMode::Invisible, true, &det).unwrap();
        assert!(d.oriented_by_colour);
        let truth = corner_truth(&rig, &p);
        for (c, t) in d.corners.iter().zip(&truth) {
            let (c, t) = (c.unwrap(), t.unwrap());
            assert!(
                (c[0] - t[0]).hypot(c[1] - t[1]) < 0.2,
                "corner mislabelled: {c:?} vs {t:?}"
            );
        }
    }
}

#[test]
fn wrong_board_size_suggests_the_size_seen() {
    let rig = Rig::table2();
    let img = render(
        &rig,
        &view(&rig, 6),
        None,
        &RenderOptions {
            spot: None,
            ..Default::default()
        },
    );
    let det = ChessboardDetector::default();
    let wrong = Board {
        cols: 9,
        rows: 7,
        square_mm: 15.0,
    };
    match detect_image(&img, &wrong, LaserMode::Invisible, true, &det) {
        Err(e @ DetectError::WrongSize { .. }) => {
            let m = e.to_string();
            eprintln!("{m}");
            assert!(m.contains("10x7"), "{m}");
        }
        other => panic!("expected WrongSize, got {other:?}"),
    }
}

#[test]
fn blank_and_tiny_images_are_errors_not_panics() {
    let det = ChessboardDetector::default();
    let b = Board {
        cols: 10,
        rows: 7,
        square_mm: 15.0,
    };
    let blank = image::RgbImage::from_pixel(320, 240, image::Rgb([90, 90, 90]));
    assert!(matches!(
        detect_image(&blank, &b, LaserMode::Auto, true, &det),
        Err(DetectError::NotFound)
    ));
    let tiny = image::RgbImage::new(4, 4);
    assert!(matches!(
        detect_image(&tiny, &b, LaserMode::Auto, true, &det),
        Err(DetectError::TooSmall { .. })
    ));
}

#[test]
fn rendered_dataset_round_trip() {
    let t = tempfile::tempdir().unwrap();
    let rig = Rig::table2();
    let truth = render_dataset(
        &rig,
        3,
        &DatasetOptions {
            range_noise_mm: 1.0,
            ..Default::default()
        },
        9,
        t.path(),
    )
    .unwrap();
    let ds = lrfcal::io::Dataset::open(t.path()).unwrap();
    assert_eq!(ds.images.len(), 3);
    assert_eq!(ds.image_size, [1024, 768]);
    let tj: lrfcal::sim::Truth =
        serde_json::from_slice(&std::fs::read(t.path().join("truth.json")).unwrap()).unwrap();
    for (a, b) in tj.spots_px.iter().zip(&truth.spots_px) {
        assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
    }
    let (obs, _) = lrfcal::detect::detect_dataset(&ds, &Default::default(), |_| {});
    for (k, v) in obs.views.iter().enumerate() {
        assert_eq!(v.n_corners(), 70);
        let s = v.laser_px.expect("spot");
        let e = (s[0] - truth.spots_px[k][0]).hypot(s[1] - truth.spots_px[k][1]);
        assert!(e < 0.5, "view {k}: spot error {e}");
        assert!((v.range_mm.unwrap() - truth.ranges_mm[k]).abs() < 6.0);
    }
}
