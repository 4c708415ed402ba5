use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::sim::render::{corner_truth, render, RenderOptions};
use lrfcal::sim::{Noise, Rig};

fn stats(name: &str, o: RenderOptions, n: usize) {
    let rig = Rig::table2();
    let (_, truth) = rig.simulate(n, Noise::none(), 11, false).unwrap();
    let det = ChessboardDetector::default();
    let (mut se, mut cnt, mut mx) = (0.0, 0, 0f64);
    for k in 0..n {
        let pose: Pose = (&truth.poses[k]).into();
        let spot = rig.beam.point(truth.ranges_mm[k]);
        let img = render(&rig, &pose, Some(spot), &o);
        let tc = corner_truth(&rig, &pose);
        let d = detect_image(&img, &rig.board, LaserMode::Invisible, true, &det).unwrap();
        for (i, (c, t)) in d.corners.iter().zip(&tc).enumerate() {
            let (c, t) = (c.unwrap(), t.unwrap());
            let e = (c[0] - t[0]).hypot(c[1] - t[1]);
            se += e * e;
            cnt += 1;
            if e > 0.1 {
                eprintln!(
                    "  {name} view {k} corner {i} err {e:.3} at ({:.0},{:.0}); spot at {:?}",
                    t[0], t[1], truth.spots_px[k]
                );
            }
            mx = mx.max(e);
        }
    }
    eprintln!("{name}: RMS {:.4} max {:.4}", (se / cnt as f64).sqrt(), mx);
}

#[test]
fn scratch() {
    let c = RenderOptions::clean();
    stats("clean", RenderOptions { spot: None, ..c }, 4);
    stats(
        "blur",
        RenderOptions {
            spot: None,
            blur_px: 0.6,
            ..c
        },
        4,
    );
    stats(
        "blur+vig",
        RenderOptions {
            spot: None,
            blur_px: 0.6,
            vignetting: 0.3,
            ..c
        },
        4,
    );
    stats(
        "blur+noise",
        RenderOptions {
            spot: None,
            blur_px: 0.6,
            noise_sigma: 2.0,
            ..c
        },
        4,
    );
    stats("all", RenderOptions::default(), 4);
}
