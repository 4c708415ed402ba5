//! Why the view bootstrap over-states the std of weakly determined parameters (issue #8), ignored:
//! `cargo test --release -p lrfcal --test validate_bootstrap_study -- --ignored --nocapture`.

mod validate_common;
use validate_common as common;

use lrfcal::sim::{Noise, Rig};
use lrfcal::validate::*;
use lrfcal::{calibrate, Observations, Options};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

fn replicate_resample(obs: &Observations, k: usize, seed: u64) -> Observations {
    let n = obs.views.len();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 77);
    let mut views = Vec::with_capacity(n * k);
    for j in 0..n * k {
        let i = rng.random_range(0..n);
        let mut v = obs.views[i].clone();
        v.name = format!("{}#{j}", v.name);
        views.push(v);
    }
    Observations {
        image_size: obs.image_size,
        board: obs.board,
        views,
    }
}

type Params = Vec<(String, f64)>;

fn stds(vals: &[Vec<(String, f64)>]) -> Vec<f64> {
    (0..vals[0].len())
        .map(|k| common::std_dev(&vals.iter().map(|v| v[k].1).collect::<Vec<_>>()))
        .collect()
}

/// The rig of the studies: paper Table 2, 37 clean views (seed 7), the noise added per seed,
/// options that know the range noise.
fn table2_37() -> (Observations, Noise, Options) {
    let noise = Noise::new(0.2, 0.3, 5.0);
    let (clean, _) = Rig::table2().simulate(37, Noise::none(), 7, false).unwrap();
    let opts = Options {
        sigma_range_mm: noise.range_mm,
        ..Options::default()
    };
    (clean, noise, opts)
}

#[test]
#[ignore]
fn study_bootstrap_mechanism() {
    let (clean, noise, opts) = table2_37();
    let o0 = common::noisy(&clean, noise, 1000);
    let base = calibrate(&o0, &opts).unwrap();
    let names: Vec<String> = param_values(&base, &base, &opts)
        .unwrap()
        .into_iter()
        .map(|x| x.0)
        .collect();
    let formal: Vec<f64> = bootstrap(
        &o0,
        &opts,
        &base,
        &BootstrapOptions {
            samples: 2,
            ..Default::default()
        },
    )
    .unwrap()
    .params
    .iter()
    .map(|p| p.formal_std)
    .collect();
    let seeds: Vec<Vec<(String, f64)>> =
        common::values_over_noise_seeds(&clean, noise, 0..60, &base, &opts);
    let sd_seeds = stds(&seeds);
    let nb = 200u64;
    // plain multinomial bootstrap, with diagnostics
    let runs: Vec<(Params, usize, usize)> = (0..nb)
        .into_par_iter()
        .map(|i| {
            let o = resample(&o0, 3, i);
            let distinct = o.views.iter().filter(|v| !v.name.contains('#')).count();
            let c = calibrate(&o, &opts).unwrap();
            let rej = c
                .views
                .iter()
                .filter(|v| !v.used || (v.range_mm.is_some() && !v.range_used))
                .count();
            (param_values(&c, &base, &opts).unwrap(), distinct, rej)
        })
        .collect();
    let plain: Vec<_> = runs.iter().map(|r| r.0.clone()).collect();
    let sd_plain = stds(&plain);
    let rej: usize = runs.iter().map(|r| r.2).sum();
    let rej_any = runs.iter().filter(|r| r.2 > 0).count();
    let md = common::median(runs.iter().map(|r| r.1 as f64).collect());
    println!("multinomial: median distinct views {md}, resamples with a rejection {rej_any} ({rej} views)");
    let hi: Vec<_> = runs
        .iter()
        .filter(|r| r.1 as f64 >= md)
        .map(|r| r.0.clone())
        .collect();
    let lo: Vec<_> = runs
        .iter()
        .filter(|r| (r.1 as f64) < md)
        .map(|r| r.0.clone())
        .collect();
    let (sd_hi, sd_lo) = (stds(&hi), stds(&lo));
    // without outlier rejection
    let no_rej = Options {
        reject_outliers: false,
        ..opts.clone()
    };
    let nr: Vec<_> = (0..nb)
        .into_par_iter()
        .map(|i| {
            param_values(
                &calibrate(&resample(&o0, 3, i), &no_rej).unwrap(),
                &base,
                &opts,
            )
            .unwrap()
        })
        .collect();
    let sd_nr = stds(&nr);
    // replicated (K copies, n K drawn), deviations scaled by sqrt(K): weight variance 1/K
    let mut sd_rep = vec![];
    for k in [2usize, 4] {
        let r: Vec<_> = (0..nb)
            .into_par_iter()
            .map(|i| {
                param_values(
                    &calibrate(&replicate_resample(&o0, k, i), &opts).unwrap(),
                    &base,
                    &opts,
                )
                .unwrap()
            })
            .collect();
        sd_rep.push(
            stds(&r)
                .iter()
                .map(|s| s * (k as f64).sqrt())
                .collect::<Vec<_>>(),
        );
    }
    println!("| param | formal | seeds/f | boot/f | hi-distinct/f | lo-distinct/f | no-reject/f | K=2/f | K=4/f |");
    for k in 0..names.len() {
        let f = formal[k];
        println!(
            "| {} | {:.3e} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
            names[k],
            f,
            sd_seeds[k] / f,
            sd_plain[k] / f,
            sd_hi[k] / f,
            sd_lo[k] / f,
            sd_nr[k] / f,
            sd_rep[0][k] / f,
            sd_rep[1][k] / f
        );
    }
}

/// The bootstrap of one data set estimates the std from that data set's own per-view scatter:
/// over several data sets (same poses, new noise) its ratio to the formal std scatters.
#[test]
#[ignore]
fn study_bootstrap_over_data_sets() {
    let (clean, noise, opts) = table2_37();
    let kk: usize = std::env::var("BOOT_K")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(4);
    let nsets: u64 = std::env::var("BOOT_SETS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(6);
    let mut plain_r: Vec<Vec<f64>> = vec![];
    let mut rep_r: Vec<Vec<f64>> = vec![];
    let mut names = vec![];
    for s in 0..nsets {
        let o = common::noisy(&clean, noise, 2000 + s);
        let base = calibrate(&o, &opts).unwrap();
        let b = bootstrap(
            &o,
            &opts,
            &base,
            &BootstrapOptions {
                samples: 200,
                seed: 3 + s,
                oversample: 1,
                ..Default::default()
            },
        )
        .unwrap();
        names = b.params.iter().map(|p| p.name.clone()).collect();
        plain_r.push(b.params.iter().map(|p| p.ratio).collect());
        let r: Vec<_> = (0..100u64)
            .into_par_iter()
            .map(|i| {
                param_values(
                    &calibrate(&replicate_resample(&o, kk, i + 1000 * s), &opts).unwrap(),
                    &base,
                    &opts,
                )
                .unwrap()
            })
            .collect();
        rep_r.push(
            stds(&r)
                .iter()
                .zip(&b.params)
                .map(|(sd, p)| sd * (kk as f64).sqrt() / p.formal_std)
                .collect(),
        );
    }
    println!("per data set boot/formal: plain multinomial | replicated K={kk}");
    for k in 0..names.len() {
        let p: Vec<f64> = plain_r.iter().map(|v| v[k]).collect();
        let q: Vec<f64> = rep_r.iter().map(|v| v[k]).collect();
        let m = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        println!(
            "{:<6} plain mean {:.2} sd {:.2} [{}] | rep mean {:.2} sd {:.2} [{}]",
            names[k],
            m(&p),
            common::std_dev(&p),
            p.iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(" "),
            m(&q),
            common::std_dev(&q),
            q.iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
}

/// Formal std, spread over many noise seeds and the mean bootstrap over many data sets, on the
/// small rig of validate_uncertainty.rs.
#[test]
#[ignore]
fn study_small_rig_three_way() {
    let wide = std::env::var_os("WIDE").is_some();
    let rig = if wide {
        common::small_wide()
    } else {
        common::small_table2()
    };
    let noise = Noise::new(0.2, 0.3, 2.0);
    let pose_seed: u64 = std::env::var("POSE_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(31);
    let (clean, _) = rig.simulate(24, Noise::none(), pose_seed, wide).unwrap();
    let opts = Options {
        sigma_range_mm: noise.range_mm,
        laser: if wide {
            lrfcal::calib::LaserMode::Invisible
        } else {
            lrfcal::calib::LaserMode::Auto
        },
        range_model: if wide {
            lrfcal::calib::RangeModel::Scale
        } else {
            lrfcal::calib::RangeModel::None
        },
        ..Options::default()
    };
    let o0 = common::noisy(&clean, noise, 1000);
    let base = calibrate(&o0, &opts).unwrap();
    let seeds: Vec<Vec<(String, f64)>> =
        common::values_over_noise_seeds(&clean, noise, 0..200, &base, &opts);
    let sd_seeds = stds(&seeds);
    let repk: usize = std::env::var("REPK")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let sets = if repk > 0 { 8u64 } else { 16 };
    let mut formal = vec![0.0; sd_seeds.len()];
    let mut boot = vec![vec![]; sd_seeds.len()];
    for s in 0..sets {
        let o = common::noisy(&clean, noise, 500 + s);
        let b_ = calibrate(&o, &opts).unwrap();
        let b = bootstrap(
            &o,
            &opts,
            &b_,
            &BootstrapOptions {
                samples: if repk > 0 || std::env::var_os("JACK").is_some() {
                    2
                } else {
                    60
                },
                seed: 20 + s,
                oversample: std::env::var("OVERSAMPLE")
                    .ok()
                    .and_then(|s| s.parse().ok())
                    .unwrap_or(1),
                ..Default::default()
            },
        )
        .unwrap();
        let jack = std::env::var_os("JACK").is_some();
        let jk: Option<Vec<f64>> = jack.then(|| {
            let n = o.views.len();
            let r: Vec<_> = (0..n)
                .into_par_iter()
                .map(|i| {
                    let idx: Vec<usize> = (0..n).filter(|&j| j != i).collect();
                    param_values(&calibrate(&subset(&o, &idx), &opts).unwrap(), &b_, &opts).unwrap()
                })
                .collect();
            (0..r[0].len())
                .map(|k| {
                    let v: Vec<f64> = r.iter().map(|x| x[k].1).collect();
                    let m = v.iter().sum::<f64>() / n as f64;
                    ((n as f64 - 1.0) / n as f64 * v.iter().map(|x| (x - m).powi(2)).sum::<f64>())
                        .sqrt()
                })
                .collect()
        });
        let rep: Option<Vec<f64>> = (repk > 0).then(|| {
            let r: Vec<_> = (0..40u64)
                .into_par_iter()
                .map(|i| {
                    param_values(
                        &calibrate(&replicate_resample(&o, repk, i + 1000 * s), &opts).unwrap(),
                        &b_,
                        &opts,
                    )
                    .unwrap()
                })
                .collect();
            (0..r[0].len())
                .map(|k| {
                    let v: Vec<f64> = r.iter().map(|x| x[k].1).collect();
                    let (med, rb) = robust_scale(&v);
                    let kept: Vec<f64> = v
                        .into_iter()
                        .filter(|x| (x - med).abs() <= 5.0 * rb)
                        .collect();
                    common::std_dev(&kept) * (repk as f64).sqrt()
                })
                .collect()
        });
        for (k, p) in b.params.iter().enumerate() {
            formal[k] += p.formal_std / sets as f64;
            boot[k].push(
                jk.as_ref()
                    .or(rep.as_ref())
                    .map(|r| r[k])
                    .unwrap_or(p.bootstrap_std),
            );
        }
    }
    let names: Vec<String> = seeds[0].iter().map(|x| x.0.clone()).collect();
    println!("| param | formal (mean) | seeds/formal (200) | boot mean/formal (16 x 60) | boot rms/formal | boot sd/formal |");
    for k in 0..names.len() {
        let m = boot[k].iter().sum::<f64>() / sets as f64;
        let rms = (boot[k].iter().map(|x| x * x).sum::<f64>() / sets as f64).sqrt();
        println!(
            "| {} | {:.3e} | {:.2} | {:.2} | {:.2} | {:.2} |",
            names[k],
            formal[k],
            sd_seeds[k] / formal[k],
            m / formal[k],
            rms / formal[k],
            common::std_dev(&boot[k]) / formal[k]
        );
    }
}
