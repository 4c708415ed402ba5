//! 3-D LRF calibration from files: 12 views x ~29k LiDAR points (.xyz) -> result.
use criterion::{criterion_group, criterion_main, Criterion};
use lrfcal::lrf::sim::{LrfRig, Scanner};

fn bench(c: &mut Criterion) {
    let rig = LrfRig::new(Scanner::lidar16());
    let (mut obs, _) = rig.simulate(12, 0.3, 5).expect("sim");
    let dir = std::env::temp_dir().join(format!("lrfcal-bench-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("scans")).expect("dir");
    for v in &mut obs.views {
        std::fs::write(
            dir.join("scans").join(format!("{}.xyz", v.name)),
            lrfcal::lrf::io::write_xyz(&v.scan_points),
        )
        .expect("write");
        v.scan_points.clear();
    }
    let opts = lrfcal::lrf::LrfOptions::default();
    c.bench_function("lrf3d_12x29k_files_to_result", |b| {
        b.iter(|| {
            let mut o = obs.clone();
            lrfcal::lrf::dataset::attach_scans(&mut o, &dir, None);
            lrfcal::lrf::calibrate_scans(&o, &opts).expect("cal")
        })
    });
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group! {name = benches; config = Criterion::default().sample_size(10); targets = bench}
criterion_main!(benches);
