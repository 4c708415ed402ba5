//! The spot detector on the independent renderer of `sim::render::variation` (issue 15): a few
//! fixed-seed renders located, spot-free renders (corners, edges, glare, a bright object) and
//! the real opencv-left photos (no laser) give no spot, and the per-spot covariance.

use lrfcal::detect::{
    detect_image_with, ChessboardDetector, LaserMode, Spot, SpotColor, SpotParams,
};
use lrfcal::sim::render::variation::{
    project_board, render_variation, spot_point, SpotPlace, VarColour, VarOptions,
};
use lrfcal::sim::Rig;
use rand::SeedableRng;
use rand_pcg::Pcg64;

mod spot_common;

/// The spot `detect_image_with` reports with `--laser auto` and the spot colour `c` (the board
/// must be found).
fn detect(img: &image::RgbImage, rig: &Rig, c: SpotColor) -> Option<Spot> {
    let params = SpotParams {
        color: c,
        ..SpotParams::default()
    };
    let det = ChessboardDetector::default();
    detect_image_with(img, &rig.board, LaserMode::Auto, true, &det, &params)
        .expect("board found")
        .spot
}

/// Render one view (pose and spot place from `seed`), detect with `colour`; (truth, spot).
fn run(seed: u64, place: SpotPlace, o: &VarOptions, colour: SpotColor) -> ([f64; 2], Option<Spot>) {
    let rig = Rig::table2();
    let mut rng = Pcg64::seed_from_u64(seed);
    let (pose, _) = rig.sample_pose(&mut rng).expect("pose");
    let b = spot_point(&rig.board, place, &mut rng);
    let (t, _) = project_board(&rig, &pose, b).expect("spot in view");
    let img = render_variation(&rig, &pose, Some(b), o);
    (t, detect(&img, &rig, colour))
}

fn err(t: [f64; 2], s: &Spot) -> f64 {
    (s.px[0] - t[0]).hypot(s.px[1] - t[1])
}

#[test]
fn variation_spots_are_located() {
    let base = VarOptions {
        noise: 2.0,
        blur_px: 0.8,
        spot_sigma_mm: 1.5,
        peak: 1.0,
        ..VarOptions::default()
    };
    let cases = [
        // red spot on a white square near saturation: the red channel clips
        (
            "red on white 235",
            SpotPlace::White,
            VarOptions {
                white: 235.0,
                ..base
            },
            SpotColor::Red,
        ),
        ("red on black", SpotPlace::Black, base, SpotColor::Red),
        (
            "green on black",
            SpotPlace::Black,
            VarOptions {
                colour: VarColour::Green,
                ..base
            },
            SpotColor::Green,
        ),
        (
            "mono NIR on white",
            SpotPlace::White,
            VarOptions {
                colour: VarColour::Nir,
                peak: 0.3,
                white: 200.0,
                ..base
            },
            SpotColor::Ir,
        ),
        // auto colour finds the green spot too
        (
            "green, auto colour",
            SpotPlace::White,
            VarOptions {
                colour: VarColour::Green,
                white: 200.0,
                ..base
            },
            SpotColor::Auto,
        ),
    ];
    for (seed, (name, place, o, c)) in cases.into_iter().enumerate() {
        let o = VarOptions {
            seed: 100 + seed as u64,
            ..o
        };
        let (t, s) = run(10 + seed as u64, place, &o, c);
        let s = s.unwrap_or_else(|| panic!("{name}: spot not found"));
        let e = err(t, &s);
        eprintln!("{name}: error {e:.3} px, score {:.1}", s.score);
        assert!(e <= 0.3, "{name}: error {e:.3} px");
        assert!(s.cov.is_some(), "{name}: no covariance");
    }
}

#[test]
fn spot_free_renders_give_no_spot() {
    let rig = Rig::table2();
    for k in 0..6u64 {
        let mut rng = Pcg64::seed_from_u64(200 + k);
        let (pose, _) = rig.sample_pose(&mut rng).expect("pose");
        let colour = [VarColour::Red, VarColour::Green, VarColour::Nir][k as usize % 3];
        let mut o = VarOptions {
            colour,
            white: 245.0,
            seed: k,
            ..VarOptions::default()
        };
        if k % 2 == 0 {
            // glare over a corner, clipping the white squares
            o.glare = 80.0;
            o.glare_sigma_sq = 0.5;
            o.glare_at = spot_point(&rig.board, SpotPlace::Corner, &mut rng);
        } else {
            o.object_r = 10.0;
            o.object_at = [30.0, 30.0];
        }
        let img = render_variation(&rig, &pose, None, &o);
        let spot = detect(&img, &rig, SpotColor::Auto);
        assert!(spot.is_none(), "render {k}: false spot {spot:?}");
    }
}

#[test]
fn opencv_left_has_no_spot() {
    let Some(dir) = spot_common::opencv_left_dir() else {
        eprintln!("skipped: ../shared/data/opencv-left not found");
        return;
    };
    let f = spot_common::false_spots(&dir).expect("dataset");
    assert!(f.boards >= 12, "{} boards of {} views", f.boards, f.views);
    assert!(f.spots.is_empty(), "false spots in {:?}", f.spots);
}

#[test]
fn clipped_spot_has_a_larger_covariance() {
    // the same view and spot (on a white square), the white level below and at saturation: the
    // clipped red core carries no information, so the centre's covariance grows
    let o = VarOptions {
        noise: 2.0,
        blur_px: 0.8,
        spot_sigma_mm: 1.5,
        peak: 0.6,
        seed: 7,
        ..VarOptions::default()
    };
    let tr = |s: &Spot| {
        let c = s.cov.expect("covariance");
        c[0][0] + c[1][1]
    };
    let (t0, s0) = run(
        31,
        SpotPlace::White,
        &VarOptions { white: 100.0, ..o },
        SpotColor::Red,
    );
    let (t1, s1) = run(
        31,
        SpotPlace::White,
        &VarOptions { white: 240.0, ..o },
        SpotColor::Red,
    );
    let (s0, s1) = (s0.expect("spot, white 100"), s1.expect("spot, white 240"));
    eprintln!(
        "white 100: error {:.3} px, sd {:.3} px, {} clipped; white 240: error {:.3} px, sd {:.3} px, {} clipped",
        err(t0, &s0),
        tr(&s0).sqrt(),
        s0.saturated,
        err(t1, &s1),
        tr(&s1).sqrt(),
        s1.saturated
    );
    assert_eq!(s0.saturated, 0);
    assert!(s1.saturated > 5, "{} clipped", s1.saturated);
    assert!(tr(&s1) > 1.5 * tr(&s0), "{} vs {}", tr(&s1), tr(&s0));
}
