use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::sim::render::{render, RenderOptions};
use lrfcal::sim::{Noise, Rig};

fn stats(name: &str, o: RenderOptions, n: usize) {
    let rig = Rig::table2();
    let (_, truth) = rig.simulate(n, Noise::none(), 11, false).unwrap();
    let det = ChessboardDetector::default();
    let (mut se, mut cnt) = (0.0, 0);
    for k in 0..n {
        let pose: Pose = (&truth.poses[k]).into();
        let spot = rig.beam.point(truth.ranges_mm[k]);
        let img = render(&rig, &pose, Some(spot), &o);
        if k == 4 {
            img.save(format!("/tmp/spot_{name}.png")).unwrap();
        }
        let d = detect_image(&img, &rig.board, LaserMode::Visible, true, &det).unwrap();
        let t = truth.spots_px[k];
        if let Some(s) = d.spot {
            let e = [s.px[0] - t[0], s.px[1] - t[1]];
            se += e[0] * e[0] + e[1] * e[1];
            cnt += 1;
            let b = pose.inverse().apply(&spot) / 15.0;
            eprintln!("  {name} view {k}: board ({:.2},{:.2}) err ({:+.3},{:+.3}) sigma {:.2} amp {:.2} snr {:.1} sat {}", b.x, b.y, e[0], e[1], s.sigma_px, s.amplitude, s.snr, s.saturated);
        } else {
            eprintln!("  {name} view {k}: none");
        }
    }
    eprintln!("{name}: spot RMS {:.4}", (se / cnt as f64).sqrt());
}

#[test]
fn scratch() {
    let c = RenderOptions::clean();
    stats("clean", c, 8);
    stats("blur", RenderOptions { blur_px: 0.6, ..c }, 8);
    stats("all", RenderOptions::default(), 8);
}
