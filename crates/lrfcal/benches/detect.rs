//! Board + refinement + spot per 1024x768 rendered image (Table 2 rig), one thread; the images
//! are rendered (not decoded) before timing, so one iteration is exactly `detect_image` on one
//! image (the four images in turn). Wall clock: on a loaded machine prefer the CPU time of
//! `cargo run --release -p lrfcal --example detect_cpu`.
//! `cargo bench -p lrfcal --bench detect`

use criterion::{criterion_group, criterion_main, Criterion};
use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::sim::render::{render, RenderOptions};
use lrfcal::sim::{Noise, Rig};

fn bench(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let rig = Rig::table2();
    let (_, truth) = rig.simulate(4, Noise::none(), 3, false).expect("poses");
    let imgs: Vec<_> = (0..4)
        .map(|k| {
            let pose: Pose = (&truth.poses[k]).into();
            render(
                &rig,
                &pose,
                Some(rig.beam.point(truth.ranges_mm[k])),
                &RenderOptions {
                    seed: k as u64,
                    ..Default::default()
                },
            )
        })
        .collect();
    let det = ChessboardDetector::default();
    let mut g = c.benchmark_group("detect");
    g.sample_size(20);
    let mut k = 0;
    g.bench_function("1024x768 board+refine+spot, per image", |b| {
        b.iter(|| {
            let im = &imgs[k % imgs.len()];
            k += 1;
            pool.install(|| {
                let d = detect_image(im, &rig.board, LaserMode::Auto, true, &det).expect("board");
                std::hint::black_box(d);
            })
        })
    });
    let pose: Pose = (&truth.poses[0]).into();
    g.bench_function("render 1024x768", |b| {
        b.iter(|| {
            pool.install(|| {
                std::hint::black_box(render(
                    &rig,
                    &pose,
                    Some(rig.beam.point(truth.ranges_mm[0])),
                    &RenderOptions::default(),
                ))
            })
        })
    });
    let mut big = rig.clone();
    big.image_size = [1280, 1024];
    g.bench_function("render 1280x1024", |b| {
        b.iter(|| {
            pool.install(|| {
                std::hint::black_box(render(
                    &big,
                    &pose,
                    Some(rig.beam.point(truth.ranges_mm[0])),
                    &RenderOptions::default(),
                ))
            })
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
