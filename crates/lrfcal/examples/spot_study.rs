//! Spot accuracy over many noise draws at both image sizes, with the Cramer-Rao bound of the
//! spot centre of every view:
//! `cargo run --release -p lrfcal --example spot_study [draws] [views]`
//! (default 30 draws of the 8 views of each size: Table 2 rig 1024x768 seed 11, and the
//! 1280x1024 rig of `tests/detect_accuracy.rs` seed 12; renderer defaults: 0.6 px blur,
//! vignetting, noise sigma 2 levels, red spot sigma 1.5 mm).
//!
//! Cramer-Rao bound: the noise-free image of the view gives the local albedo level `L(x)` (its
//! green channel, the spot's bleed into it divided out); the mean of channel `k` near the spot is
//! `L(x) (1 + a_k g(x))`, `g` the elliptical Gaussian the detector fits on the noise-free image,
//! `a_G = 0.12 a_R`, `a_B = 0.06 a_R` (the renderer's bleed). The Fisher information of
//! `(centre, amplitude, shape)` over all three channels, with sensor noise sigma 2 (+ 1/12 for
//! the rounding) and the information a pixel clipped at 255 still carries (censored Gaussian),
//! is inverted; the bound on the centre is reported per axis and radially
//! (`sqrt(var x + var y)`, comparable with the radial RMS error). The bound treats the albedo
//! levels and edges as known (the detector fits them too).
//!
//! Environment: `BLUR`, `VIG`, `NOISE` override the render options; `TRUE_CORNERS=1` also fits
//! the noise-free image on the true corners (the model error alone). Draws with an error above
//! 0.3 px are listed on stderr.
use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::sim::render::{render, RenderOptions};
use lrfcal::sim::{Noise, Rig};
use nalgebra::{SMatrix, SVector};

#[path = "common/censored.rs"]
mod censored;
use censored::censored_weight;
#[path = "common/errstats.rs"]
mod errstats;
use errstats::ErrStats;

/// Cramer-Rao bound (sd x, sd y) of the spot centre, see the module docs.
fn crb(nf: &image::RgbImage, c: [f64; 2], q: [f64; 3], a: f64, noise: f64) -> [f64; 2] {
    let s2 = noise * noise + 1.0 / 12.0;
    let det = q[0] * q[2] - q[1] * q[1];
    let sig = det.powf(-0.25);
    let r = 6.0 * sig + 3.0;
    let mut f = SMatrix::<f64, 6, 6>::zeros();
    let (w, h) = (nf.width() as i64, nf.height() as i64);
    let bleed = [1.0, 0.12, 0.06];
    for y in (c[1] - r).floor() as i64..=(c[1] + r).ceil() as i64 {
        for x in (c[0] - r).floor() as i64..=(c[0] + r).ceil() as i64 {
            if x < 0 || y < 0 || x >= w || y >= h {
                continue;
            }
            let (dx, dy) = (x as f64 - c[0], y as f64 - c[1]);
            let g = (-0.5 * (q[0] * dx * dx + 2.0 * q[1] * dx * dy + q[2] * dy * dy)).exp();
            let p = nf.get_pixel(x as u32, y as u32);
            let l = p[1] as f64 / (1.0 + 0.12 * a * g);
            for b in &bleed {
                let ak = a * b;
                let mu = l * (1.0 + ak * g);
                let wgt = censored_weight(mu, 254.5, s2.sqrt()) / s2;
                let lg = l * ak * g;
                let grad = SVector::<f64, 6>::from_column_slice(&[
                    lg * (q[0] * dx + q[1] * dy),
                    lg * (q[1] * dx + q[2] * dy),
                    l * b * g,
                    -0.5 * lg * dx * dx,
                    -lg * dx * dy,
                    -0.5 * lg * dy * dy,
                ]);
                f += grad * grad.transpose() * wgt;
            }
        }
    }
    match f.try_inverse() {
        Some(ci) => [ci[(0, 0)].sqrt(), ci[(1, 1)].sqrt()],
        None => [f64::NAN; 2],
    }
}

fn main() {
    let draws: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(30);
    let views: Vec<usize> = std::env::args()
        .nth(2)
        .map(|a| a.split(',').filter_map(|v| v.parse().ok()).collect())
        .unwrap_or_else(|| (0..8).collect());
    let det = ChessboardDetector::default();
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let base = RenderOptions {
        blur_px: env("BLUR", 0.6),
        vignetting: env("VIG", 0.3),
        noise_sigma: env("NOISE", 2.0),
        ..Default::default()
    };
    for (name, rig, seed) in [
        ("1024x768", Rig::table2(), 11u64),
        ("1280x1024", Rig::table2_1280(), 12),
    ] {
        let (_, truth) = rig.simulate(8, Noise::none(), seed, false).expect("poses");
        let (mut tot_se, mut tot_n, mut tot_crb2, mut tot_missed) = (0.0, 0usize, 0.0, 0usize);
        for &k in views.iter().filter(|&&k| k < 8) {
            let pose: Pose = (&truth.poses[k]).into();
            let spot = Some(rig.beam.point(truth.ranges_mm[k]));
            let t = truth.spots_px[k];
            let clean = RenderOptions {
                noise_sigma: 0.0,
                ..base
            };
            let nf = render(&rig, &pose, spot, &clean);
            let dnf = detect_image(&nf, &rig.board, LaserMode::Visible, true, &det).ok();
            let bound = dnf
                .as_ref()
                .and_then(|d| d.spot)
                .map(|s| crb(&nf, t, s.q, s.amplitude, 2.0));
            if std::env::var("TRUE_CORNERS").is_ok() {
                // noise-free image, the fit on the true corners: the model error alone
                let tc: Vec<[f64; 2]> = lrfcal::sim::render::corner_truth(&rig, &pose)
                    .into_iter()
                    .flatten()
                    .collect();
                let red = lrfcal::detect::imgops::Plane::from_rgb(&nf, [1.0, 0.0, 0.0]);
                let w = dnf.as_ref().map_or(0.8, |d| d.edge_width_px);
                let sp = lrfcal::detect::spot::search(&red, &rig.board, &tc, w)
                    .and_then(|c| lrfcal::detect::spot::fit(&red, &[], &rig.board, &tc, w, &c));
                if let Some(sp) = sp {
                    println!(
                        "{name} view {k} noise-free, true corners: error ({:+.3}, {:+.3}) px, sigma {:.2} px, q {:?}, a {:.3}",
                        sp.px[0] - t[0],
                        sp.px[1] - t[1],
                        sp.sigma_px,
                        sp.q,
                        sp.amplitude
                    );
                }
            }
            let (mut st, mut sat) = (ErrStats::default(), 0);
            for d in 0..draws {
                let o = RenderOptions {
                    seed: 5000 + d,
                    ..base
                };
                let img = render(&rig, &pose, spot, &o);
                let Some(sp) = detect_image(&img, &rig.board, LaserMode::Auto, true, &det)
                    .ok()
                    .and_then(|d| d.spot)
                else {
                    tot_missed += 1;
                    continue;
                };
                st.add(sp.px, t);
                sat += sp.saturated;
                let e = (sp.px[0] - t[0]).hypot(sp.px[1] - t[1]);
                if e > 0.3 {
                    eprintln!(
                        "  {name} view {k} draw {d}: error {e:.3} px (snr {:.1}, sigma {:.2} px, amplitude {:.2})",
                        sp.snr, sp.sigma_px, sp.amplitude
                    );
                }
            }
            let (n, b) = (st.n, bound.unwrap_or([f64::NAN; 2]));
            println!(
                "{name} view {k}: {n}/{draws} found, bias ({:+.3}, {:+.3}) sd ({:.3}, {:.3}) RMS {:.3} px | CRB sd ({:.3}, {:.3}) radial {:.3} px | saturated {:.0} px",
                st.mean(0),
                st.mean(1),
                st.sd(0),
                st.sd(1),
                st.rms(),
                b[0],
                b[1],
                b[0].hypot(b[1]),
                sat as f64 / n
            );
            tot_se += st.sse();
            tot_n += n as usize;
            tot_crb2 += (b[0] * b[0] + b[1] * b[1]) * n;
        }
        println!(
            "{name}: spot RMS {:.4} px over {tot_n} spots ({tot_missed} missed); CRB radial RMS {:.4} px",
            (tot_se / tot_n.max(1) as f64).sqrt(),
            (tot_crb2 / tot_n.max(1) as f64).sqrt()
        );
    }
}
