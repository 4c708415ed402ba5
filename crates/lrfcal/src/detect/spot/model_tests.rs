//! The albedo model alone (no spot) on spot-free renders of the independent renderer
//! (`sim::render::variation`): its residuals at the checker lines against the noise.

use super::*;
use crate::detect::spot::fit::grid_around;
use crate::detect::{detect_image_with, ChessboardDetector, LaserMode, SpotParams};
use crate::sim::render::variation::{project_board, render_variation, VarColour, VarOptions};
use crate::sim::Rig;
use rand::SeedableRng;

/// Per band of distance to the nearest line (px: < 1, 1-2, 2-3, >= 3; and within 3 px of both
/// lines, a corner): RMS residual of the no-spot fit over the noise, per place kind
/// (square centre, edge midpoint, corner). Returned as `[kind][band]`.
fn residual_bands(noise: f64, blur: f64, seed: u64, refined: bool) -> [[f64; 5]; 3] {
    let rig = Rig::table2();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let (pose, _) = rig.sample_pose(&mut rng).expect("pose");
    let o = VarOptions {
        noise,
        blur_px: blur,
        white: 230.0,
        black: 30.0,
        colour: VarColour::Red,
        seed,
        ..VarOptions::default()
    };
    let img = render_variation(&rig, &pose, None, &o);
    let b = &rig.board;
    let det = detect_image_with(
        &img,
        b,
        LaserMode::Invisible,
        true,
        &ChessboardDetector::default(),
        &SpotParams::default(),
    )
    .expect("board");
    let truth: Vec<[f64; 2]> = (0..b.rows)
        .flat_map(|r| (0..b.cols).map(move |c| (c, r)))
        .map(|(c, r)| {
            project_board(
                &rig,
                &pose,
                [c as f64 * b.square_mm, r as f64 * b.square_mm],
            )
            .expect("corner in view")
            .0
        })
        .collect();
    let corners: Vec<[f64; 2]> = if refined {
        det.corners.iter().map(|c| c.expect("complete")).collect()
    } else {
        truth
    };
    let chans =
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].map(|w| Plane::from_rgb(&img, w));
    let mut acc = [[[0.0f64; 2]; 5]; 3];
    for r in 1..b.rows - 1 {
        for c in 1..b.cols - 1 {
            // a square centre, an edge midpoint and a corner, in board mm
            let places = [
                [c as f64 + 0.5, r as f64 + 0.5],
                [c as f64 + 0.5, r as f64],
                [c as f64, r as f64],
            ];
            for (kind, bp) in places.iter().enumerate() {
                let Some((px, _)) = project_board(&rig, &pose, bp.map(|v| v * b.square_mm)) else {
                    continue;
                };
                let rw = 12.0;
                let Some(grid) = grid_around(b, &corners, px, rw + 1.0, [chans[0].w, chans[0].h])
                else {
                    continue;
                };
                let p6 = SVector::<f64, 6>::new(px[0], px[1], 0.0, 0.25, 0.0, 0.25);
                let Some((pts, mut p, lw)) = start(&chans, &grid, px, rw, &p6, det.edge_width_px)
                else {
                    continue;
                };
                let mut fixed = [false; NF];
                for (i, f) in fixed.iter_mut().enumerate() {
                    *f = i < IW || i == IK || ((IL..IK).contains(&i) && (i - IL) % 3 == 2);
                }
                for k in 0..NC {
                    p[IL + 3 * k + 2] = 0.0;
                }
                let model = Model {
                    pts: &pts,
                    nch: NC,
                    xc: px[0],
                    yc: px[1],
                    lw,
                    sigma: noise.max(0.5),
                    test: None,
                };
                model.solve(&mut p, &fixed);
                model.eval_with(&p, false, |q, o| {
                    let res = o.r;
                    let (a, b) = (q.t[0].abs(), q.t[1].abs());
                    let d = a.min(b);
                    let band = if a.max(b) < 3.0 {
                        4
                    } else {
                        (d.floor() as usize).min(3)
                    };
                    acc[kind][band][0] += q.wt * res * res;
                    acc[kind][band][1] += q.wt;
                });
            }
        }
    }
    let s2 = noise * noise + 1.0 / 12.0;
    acc.map(|k| k.map(|[ss, n]| (ss / n.max(1.0) / s2).sqrt()))
}

/// The no-spot albedo fit's residual near the lines in units of the noise (1 = as good as the
/// noise allows), printed per blur and with the true or the refined corners. Measured (noise 1,
/// seed 7): windows on an edge or a corner 1.0-2.2 x the noise in every band at every blur
/// (largest within 3 px of both lines of a corner, 2.0-2.3, and within 1 px of a line at blur
/// 0.5, 2.0: the renderer's 4 x 4 point samples), the refined corners as good as the true
/// ones; windows centred on a square 11-23 x at its lines (<= 2 px), 1.1-1.3 x inside.
#[test]
fn no_spot_albedo_residuals_at_the_lines() {
    for blur in [0.5, 0.8, 1.2, 1.5] {
        for refined in [false, true] {
            let r = residual_bands(1.0, blur, 7, refined);
            eprintln!(
                "blur {blur:.1} {}: (bands <1, 1-2, 2-3, >=3 px, corner) centre {:?} edge {:?} corner {:?}",
                if refined { "refined" } else { "true   " },
                r[0].map(|v| (v * 100.0).round() / 100.0),
                r[1].map(|v| (v * 100.0).round() / 100.0),
                r[2].map(|v| (v * 100.0).round() / 100.0),
            );
            // edge and corner windows: the albedo at the lines within 2.5 x the noise (a model
            // error of at most ~2 levels on a contrast of 200)
            for (kind, bands) in r.iter().enumerate().skip(1) {
                for (i, v) in bands.iter().enumerate() {
                    assert!(
                        *v < 2.5,
                        "blur {blur} kind {kind} band {i}: {v:.2} x the noise"
                    );
                }
            }
        }
    }
}
