//! CPU time of the image front-end and of the renderer, one thread (process CPU time from
//! /proc/self/stat, so it stays meaningful on a loaded machine where wall clock is inflated):
//! `cargo run --release -p lrfcal --example detect_cpu [reps] [all|detect|render]`.
//!
//! - detect: board + sub-pixel refinement + spot per rendered image (`detect_image`, the images
//!   are rendered and decoded beforehand, so no decode is included), 1024x768 (Table 2 rig) and
//!   1280x1024;
//! - render: one 1280x1024 image, with and without PNG encoding;
//! - stages: the 1024x768 detection split into its stages;
//! - real: the real 640x480 views of `../shared/data/giubilato-odd` (or `$LRFCAL_DATA`), per
//!   image, and which attempt found each board (all four real sets, per pyramid level and against
//!   OpenCV: `examples/detect_real.rs`).
use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::sim::render::{render, RenderOptions};
use lrfcal::sim::{Noise, Rig};

use lrfcal::cputime::process_cpu_seconds as cpu_seconds;
#[path = "../benches/common/real_sets.rs"]
mod real_sets;

fn images(rig: &Rig, n: usize, seed: u64) -> Vec<image::RgbImage> {
    let (_, truth) = rig.simulate(n, Noise::none(), seed, false).expect("poses");
    (0..n)
        .map(|k| {
            let pose: Pose = (&truth.poses[k]).into();
            render(
                rig,
                &pose,
                Some(rig.beam.point(truth.ranges_mm[k])),
                &RenderOptions {
                    seed: seed * 1000 + k as u64,
                    ..Default::default()
                },
            )
        })
        .collect()
}

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10);
    let what = std::env::args().nth(2).unwrap_or_else(|| "all".into());
    let pool = real_sets::one_thread_pool();
    pool.install(|| {
        let det = ChessboardDetector::default();
        let sizes = if what == "render" || what == "real" {
            0
        } else {
            2
        };
        for (name, rig, seed) in [
            ("1024x768", Rig::table2(), 11),
            ("1280x1024", Rig::table2_1280(), 12),
        ]
        .into_iter()
        .take(sizes)
        {
            let imgs = images(&rig, 8, seed);
            let c0 = cpu_seconds();
            for _ in 0..reps {
                for im in &imgs {
                    let d = detect_image(im, &rig.board, LaserMode::Auto, true, &det);
                    std::hint::black_box(d.expect("board"));
                }
            }
            println!(
                "detect {name} (board + refinement + spot, decode excluded): {:.2} ms CPU per image ({} images)",
                (cpu_seconds() - c0) * 1e3 / (reps * imgs.len()) as f64,
                reps * imgs.len()
            );
        }
        if what == "stages" {
            stages(&det, reps);
        }
        if what == "real" {
            real(&det, reps);
            return;
        }
        if what == "detect" || what == "stages" {
            return;
        }
        let rig = Rig::table2_1280();
        let (_, truth) = rig.simulate(1, Noise::none(), 3, false).expect("poses");
        let pose: Pose = (&truth.poses[0]).into();
        let spot = Some(rig.beam.point(truth.ranges_mm[0]));
        let n = reps.div_ceil(2).max(3);
        let c0 = cpu_seconds();
        for _ in 0..n {
            std::hint::black_box(render(&rig, &pose, spot, &RenderOptions::default()));
        }
        let t_render = (cpu_seconds() - c0) * 1e3 / n as f64;
        let c0 = cpu_seconds();
        for _ in 0..n {
            let img = render(&rig, &pose, spot, &RenderOptions::default());
            let mut bytes = Vec::new();
            img.write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .expect("png");
            std::hint::black_box(bytes);
        }
        let t_both = (cpu_seconds() - c0) * 1e3 / n as f64;
        println!("render 1280x1024: {t_render:.1} ms CPU per image; with PNG encode {t_both:.1} ms ({n} images)");
    });
}

/// Rough split of the 1024x768 detection into its stages (public building blocks only).
fn stages(det: &ChessboardDetector, reps: usize) {
    use lrfcal::detect::{grid::Detector, imgops, spot::find_spot, SaddleGrid};
    let rig = Rig::table2();
    let imgs = images(&rig, 8, 11);
    let n = (reps * imgs.len()) as f64;
    let time = |name: &str, f: &mut dyn FnMut(&image::RgbImage)| {
        let c0 = cpu_seconds();
        for _ in 0..reps {
            for im in &imgs {
                f(im);
            }
        }
        let ms = (cpu_seconds() - c0) * 1e3 / n;
        println!("  {name}: {ms:.2} ms CPU per image");
        ms
    };
    let (w, h) = (1024, 768);
    let g8: Vec<Vec<u8>> = imgs
        .iter()
        .map(|im| imgops::Plane::from_rgb(im, [0.0, 0.5, 0.5]).to_u8())
        .collect();
    let half: Vec<Vec<u8>> = g8.iter().map(|g| imgops::downsample2(g, w, h).0).collect();
    let mut k;
    time("gray u8 (G+B)/2 + 0.5x downsample", &mut |im| {
        std::hint::black_box(imgops::Plane::from_rgb(im, [0.0, 0.5, 0.5]).to_u8_half());
    });
    k = 0;
    time("grid (lrfcal SaddleGrid) at 0.5x", &mut |_| {
        std::hint::black_box(SaddleGrid::default().grid(&half[k % 8], w / 2, h / 2));
        k += 1;
    });
    k = 0;
    time(
        "grid (calib-targets-chessboard) at 0.5x (fallback)",
        &mut |_| {
            std::hint::black_box(det.grid(&half[k % 8], w / 2, h / 2));
            k += 1;
        },
    );
    let mut attempts = std::collections::BTreeMap::new();
    let corners: Vec<Vec<[f64; 2]>> = imgs
        .iter()
        .map(|im| {
            let d = detect_image(im, &rig.board, LaserMode::Invisible, true, det).expect("board");
            *attempts.entry(d.attempt).or_insert(0) += 1;
            d.corners.iter().flatten().copied().collect()
        })
        .collect();
    println!("  grids found by attempt: {attempts:?}");
    let raw: Vec<Vec<[f64; 2]>> = half
        .iter()
        .zip(&imgs)
        .map(|(g, im)| {
            let mut gr = SaddleGrid::default().grid(g, w / 2, h / 2);
            for c in &mut gr {
                c.x = 2.0 * c.x + 0.5;
                c.y = 2.0 * c.y + 0.5;
            }
            let cg = imgops::Plane::from_rgb(im, [0.0, 0.5, 0.5]);
            match lrfcal::detect::label(&gr, &rig.board, &cg) {
                lrfcal::detect::GridMatch::Full { corners, .. } => corners,
                _ => panic!("no full grid"),
            }
        })
        .collect();
    k = 0;
    time(
        "sub-pixel refinement of the 70 corners (refine_all)",
        &mut |im| {
            let cg = imgops::Plane::from_rgb(im, [0.0, 0.5, 0.5]);
            std::hint::black_box(lrfcal::detect::refine_all(&cg, &rig.board, &raw[k % 8]));
            k += 1;
        },
    );
    let red: Vec<imgops::Plane> = imgs
        .iter()
        .map(|im| imgops::Plane::from_rgb(im, [1.0, 0.0, 0.0]))
        .collect();
    k = 0;
    time("find_spot (one call)", &mut |_| {
        std::hint::black_box(find_spot(&red[k % 8], &rig.board, &corners[k % 8], 0.8));
        k += 1;
    });
    let t_inv = time("detect_image, laser invisible", &mut |im| {
        std::hint::black_box(detect_image(im, &rig.board, LaserMode::Invisible, true, det).ok());
    });
    let t_auto = time("detect_image, laser auto", &mut |im| {
        std::hint::black_box(detect_image(im, &rig.board, LaserMode::Auto, true, det).ok());
    });
    println!(
        "  the spot path (auto - invisible: search, fit, decision, corner refit): {:.2} ms CPU per image",
        t_auto - t_inv
    );
}

/// CPU time per real view (giubilato-odd, decoded beforehand) and the attempt that found each.
fn real(det: &ChessboardDetector, reps: usize) {
    let root = std::env::var_os("LRFCAL_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
        });
    let Ok(ds) = lrfcal::io::Dataset::open(root.join("giubilato-odd")) else {
        println!(
            "skipping: giubilato-odd not found under {} (set LRFCAL_DATA)",
            root.display()
        );
        return;
    };
    let imgs: Vec<image::RgbImage> = ds
        .images
        .iter()
        .filter_map(|e| lrfcal::io::load_image(&e.path).ok())
        .collect();
    let mut attempts = std::collections::BTreeMap::new();
    let c0 = cpu_seconds();
    for rep in 0..reps.max(1) {
        for im in &imgs {
            let d = detect_image(im, &ds.board, LaserMode::Invisible, true, det);
            if rep == 0 {
                *attempts
                    .entry(d.as_ref().map_or("not found", |d| d.attempt))
                    .or_insert(0) += 1;
            }
        }
    }
    println!(
        "giubilato-odd ({} views, laser invisible): {:.2} ms CPU per image; found by attempt: {attempts:?}",
        imgs.len(),
        (cpu_seconds() - c0) * 1e3 / (reps.max(1) * imgs.len()) as f64
    );
}
