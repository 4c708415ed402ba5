//! Spot error over sensor-noise realisations of the same rendered views (Table 2 rig, the views
//! of the 1024x768 accuracy test, seed 11): separates the noise-limited scatter from the bias.
//! `cargo run --release -p lrfcal --example spot_noise [views, e.g. 0,4,7] [realisations]`
//!
//! For a Gaussian spot of amplitude `A` over noise `sigma_n`, the Cramer-Rao bound of each centre
//! coordinate is `sigma_n / A * sqrt(2 / pi)` whatever the spot size (0.10 px for a spot on a
//! black square, `A` ~ 16 levels, at sigma_n = 2).
use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::sim::render::{render, RenderOptions};
use lrfcal::sim::{Noise, Rig};

fn main() {
    let views: Vec<usize> = std::env::args()
        .nth(1)
        .map(|a| a.split(',').filter_map(|v| v.parse().ok()).collect())
        .unwrap_or_else(|| (0..8).collect());
    let n_real: u64 = std::env::args()
        .nth(2)
        .and_then(|a| a.parse().ok())
        .unwrap_or(30);
    let rig = Rig::table2();
    let (_, truth) = rig.simulate(8, Noise::none(), 11, false).expect("poses");
    let det = ChessboardDetector::default();
    for k in views.into_iter().filter(|&k| k < 8) {
        let pose: Pose = (&truth.poses[k]).into();
        let t = truth.spots_px[k];
        let (mut s, mut ss, mut n, mut sat, mut amp) = ([0.0; 2], [0.0; 2], 0.0, 0, 0.0);
        for seed in 0..n_real {
            let o = RenderOptions {
                seed: 5000 + seed,
                ..Default::default()
            };
            let img = render(&rig, &pose, Some(rig.beam.point(truth.ranges_mm[k])), &o);
            let Ok(d) = detect_image(&img, &rig.board, LaserMode::Auto, true, &det) else {
                continue;
            };
            let Some(sp) = d.spot else { continue };
            for a in 0..2 {
                let e = sp.px[a] - t[a];
                s[a] += e;
                ss[a] += e * e;
            }
            n += 1.0;
            sat += sp.saturated;
            amp += sp.amplitude;
        }
        let sd = |a: usize| (ss[a] / n - (s[a] / n).powi(2)).max(0.0).sqrt();
        println!(
            "view {k}: found {n}/{n_real}, mean error ({:.3}, {:.3}) px, sd ({:.3}, {:.3}) px, RMS {:.3} px; mean saturated px {:.0}, amplitude {:.2}",
            s[0] / n,
            s[1] / n,
            sd(0),
            sd(1),
            ((ss[0] + ss[1]) / n).sqrt(),
            sat as f64 / n,
            amp / n
        );
    }
}
