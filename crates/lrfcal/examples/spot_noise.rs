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

#[path = "common/errstats.rs"]
mod errstats;
use errstats::ErrStats;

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
        let (mut st, mut sat, mut amp) = (ErrStats::default(), 0, 0.0);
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
            st.add(sp.px, t);
            sat += sp.saturated;
            amp += sp.amplitude;
        }
        let n = st.n;
        println!(
            "view {k}: found {n}/{n_real}, mean error ({:.3}, {:.3}) px, sd ({:.3}, {:.3}) px, RMS {:.3} px; mean saturated px {:.0}, amplitude {:.2}",
            st.mean(0),
            st.mean(1),
            st.sd(0),
            st.sd(1),
            st.rms(),
            sat as f64 / n,
            amp / n
        );
    }
}
