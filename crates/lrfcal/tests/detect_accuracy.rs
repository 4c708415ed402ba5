//! Corner and spot accuracy on rendered images against the noise-free truth (Table 2 rig).

use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::sim::render::{corner_truth, render, RenderOptions};
use lrfcal::sim::{Noise, Rig};

struct Stats {
    corner_rms: f64,
    corner_max: f64,
    spot_rms: f64,
    spots: usize,
    boards: usize,
}

fn run(rig: &Rig, n: usize, seed: u64, opts: &RenderOptions) -> Stats {
    let (_, truth) = rig.simulate(n, Noise::none(), seed, false).expect("poses");
    let det = ChessboardDetector::default();
    let (mut se, mut cnt, mut mx) = (0.0, 0usize, 0f64);
    let (mut sse, mut sn, mut boards) = (0.0, 0usize, 0usize);
    for k in 0..n {
        let pose: Pose = (&truth.poses[k]).into();
        let spot = rig.beam.point(truth.ranges_mm[k]);
        let mut o = *opts;
        o.seed = seed * 1000 + k as u64;
        let img = render(rig, &pose, Some(spot), &o);
        let tc = corner_truth(rig, &pose);
        let d = match detect_image(&img, &rig.board, LaserMode::Auto, true, &det) {
            Ok(d) => d,
            Err(e) => {
                eprintln!("view {k}: {e}");
                continue;
            }
        };
        boards += 1;
        for (c, t) in d.corners.iter().zip(&tc) {
            let (c, t) = (c.unwrap(), t.unwrap());
            let e = (c[0] - t[0]).hypot(c[1] - t[1]);
            se += e * e;
            cnt += 1;
            mx = mx.max(e);
            if e > 0.1 {
                let sp = truth.spots_px[k];
                eprintln!(
                    "view {k}: corner error {e:.3} px at ({:.0}, {:.0}), {:.1} px from the spot",
                    t[0],
                    t[1],
                    (t[0] - sp[0]).hypot(t[1] - sp[1])
                );
            }
        }
        if let Some(s) = d.spot {
            let t = truth.spots_px[k];
            let e = (s.px[0] - t[0]).hypot(s.px[1] - t[1]);
            sse += e * e;
            sn += 1;
            if e > 0.3 {
                eprintln!(
                    "view {k}: spot error {e:.3} px (snr {:.1}, sat {})",
                    s.snr, s.saturated
                );
            }
        } else if o.spot.is_some() {
            eprintln!("view {k}: spot not found");
        }
    }
    let st = Stats {
        corner_rms: (se / cnt.max(1) as f64).sqrt(),
        corner_max: mx,
        spot_rms: (sse / sn.max(1) as f64).sqrt(),
        spots: sn,
        boards,
    };
    eprintln!(
        "{}x{}: boards {}/{n}, corner RMS {:.4} px, max {:.4} px; spot RMS {:.4} px over {} spots",
        rig.image_size[0],
        rig.image_size[1],
        st.boards,
        st.corner_rms,
        st.corner_max,
        st.spot_rms,
        st.spots
    );
    st
}

#[test]
fn corners_and_spot_1024x768() {
    let s = run(&Rig::table2(), 8, 11, &RenderOptions::default());
    assert_eq!(s.boards, 8);
    assert!(s.corner_rms <= 0.03, "corner RMS {}", s.corner_rms);
    assert!(s.corner_max <= 0.3, "corner max {}", s.corner_max);
    assert!(s.spots >= 7);
    // one noise draw per view: 0.166 px here, of which view 7 (a spot on a black square, ~15
    // levels of amplitude, Cramer-Rao bound 0.14 px radial) draws 0.33 px; the target is checked
    // over many draws in `spot_rms_over_noise_draws`
    assert!(s.spot_rms <= 0.2, "spot RMS {}", s.spot_rms);
}

#[test]
fn corners_and_spot_1280x1024() {
    let s = run(&Rig::table2_1280(), 6, 12, &RenderOptions::default());
    assert_eq!(s.boards, 6);
    assert!(s.corner_rms <= 0.03, "corner RMS {}", s.corner_rms);
    assert!(s.corner_max <= 0.3, "corner max {}", s.corner_max);
    assert!(s.spots >= 5);
    // measured 0.088 px (0.143 before the full-window spot model)
    assert!(s.spot_rms <= 0.12, "spot RMS {}", s.spot_rms);
}

#[test]
fn blurred_noise_free_corners() {
    // blur only: what is left is the model error of the refinement (tanh edge profile)
    let o = RenderOptions {
        spot: None,
        blur_px: 0.6,
        ..RenderOptions::clean()
    };
    let s = run(&Rig::table2(), 3, 5, &o);
    assert_eq!(s.boards, 3);
    assert!(s.corner_rms <= 0.015, "corner RMS {}", s.corner_rms);
    // no blur at all: the box-filtered edge fits the tanh profile less well (still < 0.03)
    let s = run(
        &Rig::table2(),
        3,
        5,
        &RenderOptions {
            spot: None,
            ..RenderOptions::clean()
        },
    );
    assert!(s.corner_rms <= 0.03, "corner RMS {}", s.corner_rms);
}

/// Spot RMS error over several sensor-noise draws of the 8 views of each size (fixed seeds, so
/// deterministic): one draw per view is too noisy a figure for the 0.15 px target (the spots on
/// black squares have a radial Cramer-Rao bound of 0.14 px on their own). Measured 0.138 px at
/// 1024x768 (12 draws) and 0.126 px at 1280x1024 (4 draws), 0.150 / 0.195 px before the
/// full-window spot model; `--example spot_study 30` gives the figures over 30 draws with the
/// Cramer-Rao bound of every view.
#[test]
fn spot_rms_over_noise_draws() {
    let det = ChessboardDetector::default();
    for (rig, seed, draws) in [(Rig::table2(), 11, 12), (Rig::table2_1280(), 12, 4)] {
        let (_, truth) = rig.simulate(8, Noise::none(), seed, false).expect("poses");
        let (mut se, mut n, mut missed) = (0.0, 0usize, 0usize);
        for k in 0..8 {
            let pose: Pose = (&truth.poses[k]).into();
            let spot = Some(rig.beam.point(truth.ranges_mm[k]));
            let t = truth.spots_px[k];
            for d in 0..draws {
                let o = RenderOptions {
                    seed: 5000 + d,
                    ..Default::default()
                };
                let img = render(&rig, &pose, spot, &o);
                let det = detect_image(&img, &rig.board, LaserMode::Visible, true, &det);
                match det.ok().and_then(|d| d.spot) {
                    Some(s) => {
                        se += (s.px[0] - t[0]).powi(2) + (s.px[1] - t[1]).powi(2);
                        n += 1;
                    }
                    None => missed += 1,
                }
            }
        }
        let rms = (se / n.max(1) as f64).sqrt();
        eprintln!(
            "{}x{}: spot RMS {rms:.4} px over {n} spots, {missed} missed",
            rig.image_size[0], rig.image_size[1]
        );
        assert_eq!(missed, 0);
        assert!(rms <= 0.15, "spot RMS {rms}");
    }
}

/// The faint unsaturated red spot of 1024x768 view 1 (seed 11: about 20 levels on a black
/// square) is reported with `--laser auto` in every draw: the joint censored likelihood ratio's
/// chi-square score at the stated false-alarm rate decides it (main's amplitude test alone, with
/// the former `t_local / 3.5`, found it in 5 of `spot_study 30`'s 30 draws).
#[test]
fn faint_spot_is_reported_by_auto() {
    let rig = Rig::table2();
    let det = ChessboardDetector::default();
    let (_, truth) = rig.simulate(8, Noise::none(), 11, false).expect("poses");
    let pose: Pose = (&truth.poses[1]).into();
    let spot = Some(rig.beam.point(truth.ranges_mm[1]));
    let t = truth.spots_px[1];
    for d in 0..6 {
        let o = RenderOptions {
            seed: 5000 + d,
            ..Default::default()
        };
        let img = render(&rig, &pose, spot, &o);
        let s = detect_image(&img, &rig.board, LaserMode::Auto, true, &det)
            .expect("board")
            .spot
            .unwrap_or_else(|| panic!("draw {d}: no spot reported"));
        let e = (s.px[0] - t[0]).hypot(s.px[1] - t[1]);
        assert!(e < 0.6, "draw {d}: error {e} px");
    }
}
