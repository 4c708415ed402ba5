//! Speed of the calibration core (issue #2 targets): observations -> refined result with
//! covariance, and the linear stages alone, in CPU time of the benchmark thread (one core,
//! meaningful on a shared machine). Run: `cargo bench -p lrfcal --bench calibrate`.

#[path = "common/thread_cpu.rs"]
mod thread_cpu;

use criterion::{criterion_group, criterion_main, Criterion};
use lrfcal::obs::Board;
use lrfcal::sim::{Noise, Rig};
use lrfcal::{calibrate, Options};
use std::hint::black_box;

fn rigs() -> Vec<(&'static str, lrfcal::Observations)> {
    let noise = Noise::new(0.5, 0.5, 1.0);
    let small = Rig::table2().simulate(12, noise, 1, false).expect("sim");
    let mut big_rig = Rig::table2();
    big_rig.board = Board {
        cols: 10,
        rows: 10,
        square_mm: 12.0,
    };
    let big = big_rig.simulate(100, noise, 2, false).expect("sim");
    vec![
        ("12 views x 70 corners", small.0),
        ("100 views x 100 corners", big.0),
    ]
}

fn bench(c: &mut Criterion<thread_cpu::ThreadCpu>) {
    let opts = Options::default();

    for (name, obs) in rigs() {
        c.bench_function(
            &format!("calibrate (linear + LM + covariance), {name}"),
            |b| b.iter(|| calibrate(black_box(&obs), &opts).expect("calibrate")),
        );
        c.bench_function(&format!("linear stages only, {name}"), |b| {
            b.iter(|| {
                lrfcal::init::linear_estimate(black_box(&obs), &opts.model, 20.0).expect("linear")
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(thread_cpu::ThreadCpu).sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
