//! CPU time of the spot detector alone (coarse search, fine fit, both; the fit split by stage
//! with `spot::take_stage_seconds`), one thread, on the 8
//! rendered views of each image size of `tests/detect_accuracy.rs` (corners from
//! `detect_image` beforehand): `cargo run --release -p lrfcal --example spot_cpu [reps]`.
//! Also prints the candidate SNR per view and, for the same views rendered without a spot, what
//! the search returns (`None`: nothing above its SNR 5 threshold; `auto` keeps spots >= 8).
use lrfcal::cputime::process_cpu_seconds as cpu_seconds;
use lrfcal::detect::{detect_image, imgops::Plane, spot, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::sim::render::{render, RenderOptions};
use lrfcal::sim::{Noise, Rig};

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    pool.install(|| {
        let det = ChessboardDetector::default();
        for (name, rig, seed) in [
            ("1024x768", Rig::table2(), 11u64),
            ("1280x1024", Rig::table2_1280(), 12),
        ] {
            let (_, truth) = rig.simulate(8, Noise::none(), seed, false).expect("poses");
            let mut data = Vec::new();
            for k in 0..8 {
                let pose: Pose = (&truth.poses[k]).into();
                let o = RenderOptions {
                    seed: seed * 1000 + k as u64,
                    ..Default::default()
                };
                let img = render(&rig, &pose, Some(rig.beam.point(truth.ranges_mm[k])), &o);
                let d = detect_image(&img, &rig.board, LaserMode::Invisible, true, &det)
                    .expect("board");
                let c: Vec<[f64; 2]> = d.corners.iter().flatten().copied().collect();
                data.push((img, c, d.edge_width_px));
                // no spot: the search's best SNR is the false-alarm level
                let o = RenderOptions { spot: None, ..o };
                let img = render(&rig, &pose, None, &o);
                let p = Plane::from_rgb(&img, [1.0, 0.0, 0.0]);
                let w = data[k].2;
                let fa = spot::search(&p, &rig.board, &data[k].1, w);
                println!("{name} view {k} without spot: {:?}", fa.map(|c| c.snr));
            }
            let planes: Vec<Plane> = data
                .iter()
                .map(|(im, _, _)| Plane::from_rgb(im, [1.0, 0.0, 0.0]))
                .collect();
            let n = (reps * data.len()) as f64;
            let c0 = cpu_seconds();
            let mut cands = Vec::new();
            for _ in 0..reps {
                cands.clear();
                for (p, (_, c, w)) in planes.iter().zip(&data) {
                    cands.push(spot::search(p, &rig.board, c, *w));
                }
            }
            let t_search = (cpu_seconds() - c0) * 1e3 / n;
            let c0 = cpu_seconds();
            spot::take_stage_seconds();
            for _ in 0..reps {
                for ((p, (im, c, w)), cand) in planes.iter().zip(&data).zip(&cands) {
                    if let Some(cand) = cand {
                        // the joint fit over R, G and B, as `detect_image` does
                        let rgb = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
                            .map(|w| Plane::from_rgb(im, w));
                        std::hint::black_box(spot::fit(p, &rgb, &rig.board, c, *w, cand));
                    }
                }
            }
            let t_fit = (cpu_seconds() - c0) * 1e3 / n;
            // the fit's CPU time split by the wall-time shares of its stages
            let st = spot::take_stage_seconds();
            let tot: f64 = st.iter().sum::<f64>().max(1e-12);
            let share = st.map(|v| t_fit * v / tot);
            let snrs: Vec<String> = cands
                .iter()
                .map(|c| c.map_or("-".into(), |c| format!("{:.1}", c.snr)))
                .collect();
            println!(
                "{name}: candidate SNR per view {}",
                snrs.join(" ")
            );
            println!(
                "{name}: spot search {t_search:.3} ms, fit {t_fit:.3} ms CPU per image ({} of 8 found), search + fit {:.3} ms",
                cands.iter().flatten().count(),
                t_search + t_fit
            );
            println!(
                "{name}: fit stages (ms): edge-free {:.3}, single-channel full model {:.3}, joint full model {:.3}, rest {:.3}",
                share[0], share[1], share[2], share[3]
            );
        }
    });
}
