//! CPU time per calibration (process CPU time, so it stays meaningful on a loaded machine where
//! wall-clock benchmarks are inflated): `cargo run --release -p lrfcal --example cpu_time`.
//! First the work one default `calibrate` does on each set (LM runs, iterations, Jacobians,
//! covariance inversions, datum-test rounds: [`lrfcal::refine::counters`]), then the timings.
//! `-- counts` prints the counts only. `-- dump` prints every estimated parameter with its
//! reported std on both sets and on 30 clean sets each of the `table2` and `wide` robust rigs
//! (the sets of `robust_diag RIG 30 study`): diff two dumps to see how far a change moves the
//! results in units of their std (`docs/pipeline.md`, "cost of one calibration").
use lrfcal::obs::Board;
use lrfcal::refine::counters;
use lrfcal::sim::{Noise, Rig};
use lrfcal::{calibrate, Options};

use lrfcal::cputime::process_cpu_seconds as cpu_seconds;

/// `name value std` of every estimated parameter of `cal`, one a line, prefixed by `set`.
fn dump(set: &str, cal: &lrfcal::Calibration) {
    let (c, u) = (&cal.camera, &cal.uncertainty);
    let mut rows = vec![
        ("fx", c.fx, u.fx),
        ("fy", c.fy, u.fy),
        ("cx", c.cx, u.cx),
        ("cy", c.cy, u.cy),
    ];
    if let (Some(e), Some(l)) = (c.distortion_center, c.lambda) {
        rows.extend([
            ("du", e[0], u.distortion_center[0]),
            ("dv", e[1], u.distortion_center[1]),
            ("l1", l[0], u.lambda[0]),
            ("l2", l[1], u.lambda[1]),
        ]);
    }
    if let Some(l) = &cal.laser {
        for k in 0..3 {
            rows.push((["ox", "oy", "oz"][k], l.origin[k], u.origin_mm[k]));
        }
        // the direction as angles (deg) about the camera axes, against its cone std (deg)
        let d = l.direction;
        rows.push(("dir_x", d[0].atan2(d[2]).to_degrees(), u.direction_deg));
        rows.push(("dir_y", d[1].atan2(d[2]).to_degrees(), u.direction_deg));
        rows.push(("range_scale", l.range_scale, u.range_scale));
    }
    for (n, v, s) in rows {
        println!("{set} {n} {v:.12e} {s:.6e}");
    }
}

fn dump_all(sets: &[(&str, &lrfcal::Observations, usize)]) {
    let opts = Options::default();
    for (name, obs, _) in sets {
        match calibrate(obs, &opts) {
            Ok(cal) => dump(&name.replace(' ', "_"), &cal),
            Err(e) => println!("{} error {e}", name.replace(' ', "_")),
        }
    }
    for rig in ["table2", "wide"] {
        let Some(r) = lrfcal::study::robust::RobustRig::from_name(rig) else {
            continue;
        };
        let cfg = lrfcal::study::robust::RobustConfig {
            rig: r,
            trials: 30,
            views: 12,
            seed: 1,
            plant: false,
            options: opts.clone(),
        };
        for t in 0..30 {
            let seed = lrfcal::study::trial_seed(1, r as usize, t);
            let Some(set) = lrfcal::study::robust::planted_set(&cfg, seed) else {
                continue;
            };
            match calibrate(&set.obs, &opts) {
                Ok(cal) => dump(&format!("{rig}_{t}"), &cal),
                Err(e) => println!("{rig}_{t} error {e}"),
            }
        }
    }
}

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
    if std::env::args().any(|a| a == "dump") {
        dump_all(&sets);
        return;
    }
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
