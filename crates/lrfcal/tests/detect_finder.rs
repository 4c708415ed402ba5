//! The board finder (detect/finder.rs): the same labelled corners as the reference detector on
//! renders, its grid repairs (trim, predicted border corners) on synthetic grids, and its recall
//! on the real sets under `../shared/data` (skipped with a message where a set is absent).

use lrfcal::detect::grid::GridCorner;
use lrfcal::detect::{detect_image, finder, imgops, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::obs::Board;
use lrfcal::sim::render::{render, RenderOptions};
use lrfcal::sim::{Noise, Rig};
use std::path::PathBuf;

fn board(cols: usize, rows: usize) -> Board {
    Board {
        cols,
        rows,
        square_mm: 30.0,
    }
}

/// A perspective-free grid `cols x rows` at 10 px steps, labels from (-2, -1).
fn grid(cols: usize, rows: usize) -> Vec<GridCorner> {
    let mut g = Vec::new();
    for v in 0..rows as i32 {
        for u in 0..cols as i32 {
            g.push(GridCorner {
                u: u - 2,
                v: v - 1,
                x: 50.0 + 10.0 * u as f64 + 0.3 * v as f64,
                y: 40.0 + 10.0 * v as f64,
            });
        }
    }
    g
}

#[test]
fn finder_labels_renders_like_the_reference_detector() {
    // the cascade (saddle grid at 0.5x first) against calib-targets at full resolution alone
    // (`retry = false`, the reference before the pyramid): same board order, same orientation
    let rig = Rig::table2();
    let (_, truth) = rig.simulate(6, Noise::none(), 21, false).expect("poses");
    let det = ChessboardDetector::default();
    let mut by_fast = 0;
    for k in 0..6 {
        let pose: Pose = (&truth.poses[k]).into();
        let img = render(
            &rig,
            &pose,
            None,
            &RenderOptions {
                seed: 400 + k as u64,
                ..Default::default()
            },
        );
        let cg = imgops::Plane::from_rgb(&img, [0.0, 0.5, 0.5]);
        let (a, ca, att) = finder::find_board(&cg, &rig.board, true, &det, None).expect("finder");
        let (b, cb, _) = finder::find_board(&cg, &rig.board, false, &det, None).expect("reference");
        by_fast += usize::from(att.ends_with("-fast"));
        assert_eq!(ca, cb, "view {k}: orientation decided differently");
        let worst = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
            .fold(0.0, f64::max);
        // a relabelling moves a corner by a whole square (>= 20 px here)
        assert!(worst < 1.5, "view {k}: corners differ by {worst:.2} px");
    }
    assert!(
        by_fast >= 5,
        "only {by_fast} of 6 renders found by the saddle grid"
    );
}

#[test]
fn trim_drops_a_sparse_spurious_line_only() {
    let b = board(8, 6);
    let mut g = grid(8, 6);
    g.push(GridCorner {
        u: 1,
        v: 5,
        x: 80.0,
        y: 100.0,
    });
    let t = finder::trim(&g, &b).expect("trimmed");
    assert_eq!(t.len(), 48);
    assert!(t.iter().all(|c| c.v < 5));
    // a full extra line is a board line as much as any other: ambiguous, nothing dropped
    assert!(finder::trim(&grid(8, 7), &b).is_none());
    // the board turned by 90 degrees in the image (rows along u)
    let mut g = grid(6, 8);
    g.push(GridCorner {
        u: 4,
        v: 0,
        x: 110.0,
        y: 40.0,
    });
    assert_eq!(finder::trim(&g, &b).map(|t| t.len()), Some(48));
}

#[test]
fn border_corners_placed_where_predictions_agree() {
    let b = board(8, 6);
    let full = grid(8, 6);
    let mut g = full.clone();
    // three of 48 (the last column's bottom), as in giubilato-odd 0057
    g.retain(|c| !(c.u == 5 && c.v >= 2));
    let f = finder::fill_predicted(&g, &b).expect("filled");
    assert_eq!(f.len(), 48);
    for c in &f {
        let t = full
            .iter()
            .find(|t| (t.u, t.v) == (c.u, c.v))
            .expect("label");
        assert!((c.x - t.x).hypot(c.y - t.y) < 0.05, "{c:?} vs {t:?}");
    }
    // more than 10 % missing: not guessed
    let mut g = full.clone();
    g.retain(|c| c.u != 5);
    assert!(finder::fill_predicted(&g, &b).is_none());
    // an extent short of the board's: not this repair's business
    let mut g = grid(7, 6);
    g.pop();
    assert!(finder::fill_predicted(&g, &b).is_none());
}

fn data_root() -> PathBuf {
    std::env::var_os("LRFCAL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

#[test]
fn real_sets_recall() {
    // boards found >= OpenCV classic's on each set (2026-12-17, benches/opencv_ref.py: 14, 24,
    // 15, 20) and >= 36 of 37 on giubilato-odd (issue #16; SB finds 33 there)
    let det = ChessboardDetector::default();
    for (set, need) in [
        ("opencv-left", 14),
        ("giubilato-odd", 36),
        ("lcct-3d", 15),
        ("vlp16-odd", 20),
    ] {
        let dir = data_root().join(set);
        let Ok(text) = std::fs::read_to_string(dir.join("board.toml")) else {
            eprintln!("skipping {set}: not found under {}", data_root().display());
            continue;
        };
        let b = lrfcal::io::parse_board_toml(&text, &dir.join("board.toml")).expect("board");
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("images"))
            .expect("images")
            .flatten()
            .map(|e| e.path())
            .collect();
        files.sort();
        let found = files
            .iter()
            .filter(|f| {
                lrfcal::io::load_image(f)
                    .ok()
                    .and_then(|im| detect_image(&im, &b, LaserMode::Invisible, true, &det).ok())
                    .is_some()
            })
            .count();
        eprintln!("{set}: {found} of {} boards", files.len());
        assert!(found >= need, "{set}: {found} boards, need {need}");
    }
}

#[test]
fn gray_png_decodes_to_equal_channels() {
    // load_image's fast gray path (no colour-space cast) gives the bytes image's own conversion gives
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("g.png");
    let g = image::GrayImage::from_fn(37, 11, |x, y| image::Luma([(x * 7 + y * 13) as u8]));
    g.save(&p).expect("save");
    let im = lrfcal::io::load_image(&p).expect("load");
    let want = image::DynamicImage::ImageLuma8(g).into_rgb8();
    assert_eq!(im.dimensions(), (37, 11));
    assert_eq!(im.as_raw(), want.as_raw());
}
