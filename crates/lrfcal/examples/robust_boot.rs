//! Why the view bootstrap over-stated the beam's std with the robust range start on (issue 13):
//! the rig, noise and options of `tests/validate_uncertainty.rs`'s invisible-beam agreement
//! (wide-angle rig, 6x5 board, 24 views, range noise 2 mm given, range scale free), `SETS` noisy
//! data sets. Per set: the ranges the full fit sets aside; per resample (the unconditional
//! bootstrap, every decision re-made) the ranges set aside, split into views drawn once and
//! views drawn more than once, and how many of them the full fit kept. Then the RMS bootstrap /
//! formal std of the beam with the outliers re-decided per resample and with the full fit's
//! decisions fixed (the default), and the time of each.
//! `cargo run --release -p lrfcal --example robust_boot -- [SETS] [RESAMPLES]`
use lrfcal::calib::{LaserMode, RangeModel};
use lrfcal::obs::Board;
use lrfcal::sim::{Noise, Rig, Scenario};
use lrfcal::validate::{bootstrap, resample_m, BootstrapOptions};
use lrfcal::{calibrate, Options};
use rayon::prelude::*;
use std::collections::HashMap;

const NOISE: Noise = Noise {
    corner_px: 0.2,
    spot_px: 0.3,
    range_mm: 2.0,
};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sets: u64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(12);
    let resamples: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(30);
    let mut rig = Rig::scenario(Scenario::WideAngle);
    rig.board = Board {
        cols: 6,
        rows: 5,
        square_mm: 45.0,
    };
    let Some((clean, _)) = rig.simulate(24, Noise::none(), 31, true) else {
        eprintln!("simulation failed");
        return;
    };
    let opts = Options {
        sigma_range_mm: NOISE.range_mm,
        estimate_range_noise: false,
        range_model_auto: false,
        laser: LaserMode::Invisible,
        range_model: RangeModel::Scale,
        ..Options::default()
    };
    // per resample: (set aside, of them drawn once, drawn more than once, kept by the full fit)
    let mut tot = [0usize; 5];
    let mut base_out = 0usize;
    let mut n_res = 0usize;
    let mut ratios: HashMap<(bool, String), Vec<f64>> = HashMap::new();
    let mut secs = [0.0f64; 2];
    for s in 0..sets {
        let o = NOISE.perturb(&clean, 500 + s);
        let Ok(base) = calibrate(&o, &opts) else {
            println!("set {s}: full fit failed");
            continue;
        };
        let kept: HashMap<&str, bool> = base
            .views
            .iter()
            .map(|v| (v.name.as_str(), v.range_used))
            .collect();
        let bo = base.views.iter().filter(|v| !v.range_used).count();
        base_out += bo;
        let m = 2 * o.views.len();
        let per: Vec<[usize; 5]> = (0..resamples as u64)
            .into_par_iter()
            .map(|i| {
                let r = resample_m(&o, 20 + s, i, m);
                let mut count: HashMap<String, usize> = HashMap::new();
                for v in &r.views {
                    let root = v.name.split('#').next().unwrap_or("").to_string();
                    *count.entry(root).or_default() += 1;
                }
                let mut t = [0usize; 5];
                if let Ok(c) = calibrate(&r, &opts) {
                    for v in c.views.iter().filter(|v| v.range_mm.is_some()) {
                        let root = v.name.split('#').next().unwrap_or("");
                        if !v.range_used {
                            t[0] += 1;
                            if count.get(root).copied().unwrap_or(0) > 1 {
                                t[2] += 1;
                            } else {
                                t[1] += 1;
                            }
                            if kept.get(root).copied().unwrap_or(false) {
                                t[3] += 1;
                            }
                        }
                        t[4] += 1;
                    }
                }
                t
            })
            .collect();
        for t in &per {
            for k in 0..5 {
                tot[k] += t[k];
            }
        }
        n_res += per.len();
        println!(
            "set {s}: full fit sets aside {bo} of {} ranges; resamples set aside {:.2} of {:.1} on average ({:.2} of them kept by the full fit)",
            base.views.len(),
            per.iter().map(|t| t[0]).sum::<usize>() as f64 / per.len().max(1) as f64,
            per.iter().map(|t| t[4]).sum::<usize>() as f64 / per.len().max(1) as f64,
            per.iter().map(|t| t[3]).sum::<usize>() as f64 / per.len().max(1) as f64,
        );
        for (k, refit) in [true, false].into_iter().enumerate() {
            let t0 = std::time::Instant::now();
            let b = bootstrap(
                &o,
                &opts,
                &base,
                &BootstrapOptions {
                    samples: resamples,
                    seed: 20 + s,
                    refit_outliers: refit,
                    ..Default::default()
                },
            );
            secs[k] += t0.elapsed().as_secs_f64();
            if let Ok(b) = b {
                for p in &b.params {
                    ratios
                        .entry((refit, p.name.clone()))
                        .or_default()
                        .push(p.bootstrap_std.powi(2) / p.formal_std.powi(2));
                }
            }
        }
    }
    println!(
        "full fits: {base_out} ranges set aside over {sets} sets; resamples ({n_res}): {:.3} % of the ranges set aside, {} from views drawn once, {} from views drawn twice or more, {} of them kept by the full fit",
        100.0 * tot[0] as f64 / tot[4].max(1) as f64,
        tot[1],
        tot[2],
        tot[3]
    );
    println!("RMS bootstrap / formal std (sqrt of the mean ratio of variances):");
    for name in "Ox Oy Oz dir_a dir_b range_scale fx l1".split(' ') {
        let r = |refit: bool| {
            ratios
                .get(&(refit, name.to_string()))
                .map_or(f64::NAN, |v| {
                    (v.iter().sum::<f64>() / v.len().max(1) as f64).sqrt()
                })
        };
        println!(
            "{name:<12} re-decided {:.2}  conditional {:.2}",
            r(true),
            r(false)
        );
    }
    println!(
        "time: re-decided {:.1} s, conditional {:.1} s",
        secs[0], secs[1]
    );
}
