//! Board + refinement + spot per 1024x768 rendered image (Table 2 rig), in CPU time of the
//! benchmark thread (one core, meaningful on a shared machine); the images are rendered (not
//! decoded) before timing, so one iteration is exactly `detect_image` on one image (the four
//! images in turn). The rayon pool is this one thread (`use_current_thread`), so the renderer's
//! parallel loops are measured as one core too. Issue #3 targets: <= 10 ms, and 3x faster than
//! OpenCV's findChessboardCorners + cornerSubPix (12-16 ms here), i.e. <= 4 ms.
//!
//! Real photos (issue #16): per set of `../shared/data` (skipped with a message when absent), one
//! iteration decodes one image as `lrfcal detect --laser invisible` does (`io::load_pixels`
//! without colour: a JPEG to its luminance) and runs `detect_pixels` on it, the set's images in
//! turn. Before criterion's figures, one line per set: the boards found, our thread CPU ms per
//! image over one pass (decode included), and OpenCV's classic / SB figures of
//! `benches/opencv_ref.txt` (measured on the same sets; its header says when and how) with the
//! ratio. The ratio of record is measured side by side (`examples/detect_real.rs -- opencv`):
//! the table's figures come from another moment's load.
//! `cargo bench -p lrfcal --bench detect`

#[path = "common/real_sets.rs"]
mod real_sets;
#[path = "common/thread_cpu.rs"]
mod thread_cpu;

use criterion::{criterion_group, criterion_main, Criterion};
use lrfcal::detect::{detect_image, detect_pixels, ChessboardDetector, LaserMode, SpotParams};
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
    real_photos(c);
}

fn real_photos(c: &mut Criterion<thread_cpu::ThreadCpu>) {
    let root = real_sets::data_root();
    let table = real_sets::opencv_table();
    let det = ChessboardDetector::default();
    let sp = SpotParams::default();
    let mut g = c.benchmark_group("detect-real");
    for (set, cv_ms, cv_boards, sb_ms, sb_boards) in &table {
        let dir = root.join(set);
        let board = std::fs::read_to_string(dir.join("board.toml"))
            .ok()
            .and_then(|t| lrfcal::io::parse_board_toml(&t, &dir.join("board.toml")).ok());
        let files = real_sets::images(&dir);
        let Some(board) = board.filter(|_| !files.is_empty()) else {
            println!(
                "detect-real/{set}: skipped, no board.toml or images under {}",
                dir.display()
            );
            continue;
        };
        let run = |f: &std::path::Path| {
            lrfcal::io::load_pixels(f, false)
                .ok()
                .and_then(|img| {
                    detect_pixels(&img, &board, LaserMode::Invisible, true, &det, &sp).ok()
                })
                .is_some()
        };
        let t0 = real_sets::thread_cpu();
        let found = files.iter().filter(|f| run(f)).count();
        let ours = (real_sets::thread_cpu() - t0) * 1e3 / files.len() as f64;
        println!(
            "detect-real/{set}: {} images, boards ours {found} / OpenCV classic {cv_boards} / SB {sb_boards}; \
             ours {ours:.2} ms per image (one pass, thread CPU, decode incl.), OpenCV classic \
             {cv_ms:.2} ms ({:.2}x ours), SB {sb_ms:.2} ms (benches/opencv_ref.txt)",
            files.len(),
            cv_ms / ours,
        );
        let mut k = 0;
        g.bench_function(format!("{set} decode+detect, per image"), |b| {
            b.iter(|| {
                let f = &files[k % files.len()];
                k += 1;
                std::hint::black_box(run(f))
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(thread_cpu::ThreadCpu).sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
