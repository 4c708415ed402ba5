//! Boards cut by the image edge (issue #16): used only when their labelling is unambiguous.
//!
//! The rule (docs/detection.md, "Board finder on real photos"): every inner corner must be found
//! inside the image (a grid short of the board is never labelled by guessing which lines are
//! missing); the 180-degree turn of an even x odd board is read from the colour of the squares
//! outside two diagonally opposite corners, from whichever diagonal pair lies inside the image;
//! a grid completed by adding lines is refused when the pattern goes on beyond it.

use lrfcal::detect::{detect_image, ChessboardDetector, DetectError, LaserMode};
use lrfcal::obs::Board;

/// A `cols x rows` inner-corner board of `sq` px squares (even x odd squares: the square outside
/// corner 0 black), corner 0 at `c0`, its c axis at angle `th` (radians, image coordinates), on
/// a one-square white margin over a mid-gray background; 4x4 supersampled. Returns the image
/// and the true corners in board order.
fn board_image(
    w: u32,
    h: u32,
    cols: usize,
    rows: usize,
    sq: f64,
    c0: [f64; 2],
    th: f64,
) -> (image::RgbImage, Vec<[f64; 2]>) {
    let (c, s) = (th.cos(), th.sin());
    // board coordinates (squares) of an image point: corner 0 at (1, 1)
    let to_board = |x: f64, y: f64| {
        let (dx, dy) = (x - c0[0], y - c0[1]);
        ((c * dx + s * dy) / sq + 1.0, (-s * dx + c * dy) / sq + 1.0)
    };
    let (nc, nr) = ((cols + 1) as f64, (rows + 1) as f64);
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        let mut acc = 0.0f64;
        for sy in 0..4 {
            for sx in 0..4 {
                let px = x as f64 + (sx as f64 + 0.5) / 4.0 - 0.5;
                let py = y as f64 + (sy as f64 + 0.5) / 4.0 - 0.5;
                let (bu, bv) = to_board(px, py);
                acc += if bu >= 0.0 && bv >= 0.0 && bu < nc && bv < nr {
                    if (bu.floor() as i64 + bv.floor() as i64) % 2 == 0 {
                        25.0
                    } else {
                        215.0
                    }
                } else if bu >= -1.0 && bv >= -1.0 && bu < nc + 1.0 && bv < nr + 1.0 {
                    225.0
                } else {
                    120.0
                };
            }
        }
        let g = (acc / 16.0).round() as u8;
        image::Rgb([g, g, g])
    });
    let truth = (0..rows)
        .flat_map(|r| (0..cols).map(move |k| (k, r)))
        .map(|(k, r)| {
            let (bu, bv) = (k as f64 * sq, r as f64 * sq);
            [c0[0] + c * bu - s * bv, c0[1] + s * bu + c * bv]
        })
        .collect();
    (img, truth)
}

fn board(cols: usize, rows: usize) -> Board {
    Board {
        cols,
        rows,
        square_mm: 30.0,
    }
}

fn worst(a: &[Option<[f64; 2]>], t: &[[f64; 2]]) -> f64 {
    a.iter()
        .zip(t)
        .map(|(p, q)| p.map_or(f64::INFINITY, |p| (p[0] - q[0]).hypot(p[1] - q[1])))
        .fold(0.0, f64::max)
}

#[test]
fn corner_square_cut_by_the_image_edge_still_orients_by_colour() {
    // 9 x 6 inner corners, turned by 190 degrees: corner 0 near the bottom-right image corner,
    // the square outside it below the image. The image direction alone would put corner 0 at
    // the top-left (the board's c axis points to -x); the other diagonal pair of corner squares
    // is inside the image and decides.
    let b = board(9, 6);
    let (img, truth) = board_image(320, 240, 9, 6, 24.0, [280.0, 228.0], 190f64.to_radians());
    let det = ChessboardDetector::default();
    let d = detect_image(&img, &b, LaserMode::Invisible, true, &det).expect("board found");
    assert!(
        d.oriented_by_colour,
        "orientation not read from the colours"
    );
    let e = worst(&d.corners, &truth);
    assert!(e < 0.5, "corners {e:.2} px from the truth (mislabelled?)");
}

#[test]
fn corner_square_inside_orients_by_colour() {
    // the same board with its corner 0 square inside the image (control for the test above)
    let b = board(9, 6);
    let (img, truth) = board_image(320, 240, 9, 6, 24.0, [270.0, 200.0], 190f64.to_radians());
    let det = ChessboardDetector::default();
    let d = detect_image(&img, &b, LaserMode::Invisible, true, &det).expect("board found");
    assert!(d.oriented_by_colour);
    assert!(worst(&d.corners, &truth) < 0.5);
}

#[test]
fn board_with_inner_corners_outside_the_image_is_refused() {
    // two of the nine columns of inner corners beyond the right image edge: a 7 x 6 grid is
    // visible, and which 7 of the 9 columns they are is not guessed
    let b = board(9, 6);
    let (img, _) = board_image(320, 240, 9, 6, 24.0, [160.0, 60.0], 0.0);
    let det = ChessboardDetector::default();
    match detect_image(&img, &b, LaserMode::Invisible, true, &det) {
        Err(
            DetectError::Incomplete { .. } | DetectError::WrongSize { .. } | DetectError::NotFound,
        ) => {}
        Err(e) => panic!("unexpected error {e}"),
        Ok(d) => panic!(
            "a cut board was labelled ({} corners, by {})",
            d.corners.len(),
            d.attempt
        ),
    }
}

#[test]
fn pattern_larger_than_the_board_is_refused() {
    // a 12 x 6 inner-corner pattern in the image while board.toml says 9 x 6: nine of its twelve
    // columns could be any nine; never labelled
    let b = board(9, 6);
    let (img, _) = board_image(420, 260, 12, 6, 24.0, [60.0, 60.0], 0.05);
    let det = ChessboardDetector::default();
    assert!(detect_image(&img, &b, LaserMode::Invisible, true, &det).is_err());
}
