//! Board + refinement + spot per 1024x768 rendered image (Table 2 rig), in CPU time of the
//! benchmark thread (one core, meaningful on a shared machine); the images are rendered (not
//! decoded) before timing, so one iteration is exactly `detect_image` on one image (the four
//! images in turn). The rayon pool is this one thread (`use_current_thread`), so the renderer's
//! parallel loops are measured as one core too. Issue #3 targets: <= 10 ms, and 3x faster than
//! OpenCV's findChessboardCorners + cornerSubPix (12-16 ms here), i.e. <= 4 ms.
//! `cargo bench -p lrfcal --bench detect`

#[path = "common/thread_cpu.rs"]
mod thread_cpu;

use criterion::{criterion_group, criterion_main, Criterion};
use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::geometry::Pose;
use lrfcal::sim::render::{render, RenderOptions};
use lrfcal::sim::{Noise, Rig};

fn bench(c: &mut Criterion<thread_cpu::ThreadCpu>) {
    // one worker, the benchmark thread itself (a no-op if the global pool already exists)
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .use_current_thread()
        .build_global();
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
    let mut k = 0;
    g.bench_function("1024x768 board+refine+spot, per image", |b| {
        b.iter(|| {
            let im = &imgs[k % imgs.len()];
            k += 1;
            let d = detect_image(im, &rig.board, LaserMode::Auto, true, &det).expect("board");
            std::hint::black_box(d);
        })
    });
    let pose: Pose = (&truth.poses[0]).into();
    g.bench_function("render 1024x768", |b| {
        b.iter(|| {
            std::hint::black_box(render(
                &rig,
                &pose,
                Some(rig.beam.point(truth.ranges_mm[0])),
                &RenderOptions::default(),
            ))
        })
    });
    let mut big = rig.clone();
    big.image_size = [1280, 1024];
    g.bench_function("render 1280x1024", |b| {
        b.iter(|| {
            std::hint::black_box(render(
                &big,
                &pose,
                Some(rig.beam.point(truth.ranges_mm[0])),
                &RenderOptions::default(),
            ))
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(thread_cpu::ThreadCpu).sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
