//! CPU time per calibration (process CPU time, so it stays meaningful on a loaded machine where
//! wall-clock benchmarks are inflated): `cargo run --release -p lrfcal --example cpu_time`.
//! First the work one default `calibrate` does on each set (LM runs, iterations, Jacobians,
//! covariance inversions, datum-test rounds: [`lrfcal::refine::counters`]), then the timings.
//! `-- counts` prints the counts only.
use lrfcal::obs::Board;
use lrfcal::refine::counters;
use lrfcal::sim::{Noise, Rig};
use lrfcal::{calibrate, Options};

use lrfcal::cputime::process_cpu_seconds as cpu_seconds;

fn main() {
    let counts_only = std::env::args().any(|a| a == "counts");
    let noise = Noise::new(0.5, 0.5, 1.0);
    let small = Rig::table2().simulate(12, noise, 1, false).expect("sim").0;
    let mut big_rig = Rig::table2();
    big_rig.board = Board {
        cols: 10,
        rows: 10,
        square_mm: 12.0,
    };
    let big = big_rig.simulate(100, noise, 2, false).expect("sim").0;
    let opts = Options::default();
    let lin = Options {
        linear_only: true,
        ..Options::default()
    };
    let sets = [
        ("12 views x 70 corners", &small, 400),
        ("100 views x 100 corners", &big, 30),
    ];
    for (name, obs, _) in sets {
        let c0 = counters::snapshot();
        let cal = calibrate(obs, &opts).expect("calibrate");
        let d = counters::snapshot().since(&c0);
        println!("one default calibrate, {name}:");
        for (k, n) in counters::NAMES.iter().enumerate() {
            println!("  {n:28} {:6}", d.0[k]);
        }
        println!(
            "  (result: fx {:.6}, origin z {:.6} mm, {} LM iterations reported)",
            cal.camera.fx,
            cal.laser.as_ref().map_or(f64::NAN, |l| l.origin[2]),
            cal.metrics.iterations
        );
    }
    if counts_only {
        return;
    }
    for (name, obs, reps) in sets {
        for (what, o) in [
            ("calibrate (linear + LM + covariance)", &opts),
            ("linear stages only", &lin),
        ] {
            let c0 = cpu_seconds();
            for _ in 0..reps {
                std::hint::black_box(calibrate(obs, o).expect("calibrate"));
            }
            println!(
                "{what}, {name}: {:.2} ms CPU per run ({reps} runs)",
                (cpu_seconds() - c0) * 1e3 / reps as f64
            );
        }
    }
}
