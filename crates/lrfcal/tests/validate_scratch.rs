use lrfcal::calib::{LaserMode, RangeModel};
use lrfcal::obs::Observations;
use lrfcal::sim::{Noise, Rig, Scenario};
use lrfcal::validate::*;
use lrfcal::{calibrate, Options};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

fn noisy(clean: &Observations, n: Noise, seed: u64) -> Observations {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let g = Normal::new(0.0, 1.0).unwrap();
    let mut o = clean.clone();
    for v in &mut o.views {
        for c in v.corners.iter_mut().flatten() {
            c[0] += n.corner_px * g.sample(&mut rng);
            c[1] += n.corner_px * g.sample(&mut rng);
        }
        if let Some(p) = &mut v.laser_px {
            p[0] += n.spot_px * g.sample(&mut rng);
            p[1] += n.spot_px * g.sample(&mut rng);
        }
        if let Some(r) = &mut v.range_mm {
            *r += n.range_mm * g.sample(&mut rng);
        }
    }
    o
}

fn study(name: &str, rig: Rig, invisible: bool, rm: RangeModel) {
    let noise = Noise::new(0.2, 0.3, 5.0);
    let (clean, _t) = rig.simulate(37, Noise::none(), 7, invisible).unwrap();
    let opts = Options {
        laser: if invisible {
            LaserMode::Invisible
        } else {
            LaserMode::Auto
        },
        sigma_range_mm: 5.0,
        range_model: rm,
        ..Options::default()
    };
    let o0 = noisy(&clean, noise, 1000);
    let base = calibrate(&o0, &opts).unwrap();
    let t = std::time::Instant::now();
    let b = bootstrap(&o0, &opts, &base, &BootstrapOptions::default()).unwrap();
    let tb = t.elapsed();
    // conditional spread: same poses, new noise
    let vals: Vec<Vec<(String, f64)>> = (0..60u64)
        .into_par_iter()
        .map(|s| {
            let c = calibrate(&noisy(&clean, noise, s), &opts).unwrap();
            param_values(&c, &base, &opts).unwrap()
        })
        .collect();
    // unconditional: new poses
    let valsu: Vec<Vec<(String, f64)>> = (0..60u64)
        .into_par_iter()
        .map(|s| {
            let (o, _) = rig.simulate(37, noise, 100 + s, invisible).unwrap();
            let c = calibrate(&o, &opts).unwrap();
            param_values(&c, &base, &opts).unwrap()
        })
        .collect();
    println!(
        "== {name} (bootstrap {tb:?})\n{:<14} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "param", "formal", "boot", "boot_rob", "seeds|pose", "seeds"
    );
    for (k, p) in b.params.iter().enumerate() {
        let sd = |vv: &Vec<Vec<(String, f64)>>| {
            let x: Vec<f64> = vv.iter().map(|v| v[k].1).collect();
            let m = x.iter().sum::<f64>() / x.len() as f64;
            (x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
        };
        println!("{:<14} {:>10.3e} {:>10.3e} {:>10.3e} {:>10.3e} {:>10.3e}   ratios boot {:.2} cond {:.2} uncond {:.2}", p.name, p.formal_std, p.bootstrap_std, p.bootstrap_robust_std, sd(&vals), sd(&valsu), p.bootstrap_std / p.formal_std, sd(&vals) / p.formal_std, sd(&valsu) / p.formal_std);
    }
}

#[test]
fn scratch() {
    study("table2 visible", Rig::table2(), false, RangeModel::None);
    study(
        "wide invisible",
        Rig::scenario(Scenario::WideAngle),
        true,
        RangeModel::Scale,
    );
}

#[test]
fn bad_range_rejected() {
    let mut r = Rig::scenario(Scenario::WideAngle);
    r.board = lrfcal::obs::Board {
        cols: 6,
        rows: 5,
        square_mm: 45.0,
    };
    let (mut obs, _) = r.simulate(24, Noise::new(0.2, 0.3, 3.0), 21, true).unwrap();
    obs.views[7].range_mm = obs.views[7].range_mm.map(|r| r + 60.0);
    let opts = Options {
        laser: LaserMode::Invisible,
        sigma_range_mm: 3.0,
        ..Options::default()
    };
    let c = calibrate(&obs, &opts).unwrap();
    println!("warn {:?} rr {:?}", c.warnings, c.metrics.range_rms_mm);
    for v in &c.views {
        print!("{:.1} ", v.range_residual_mm.unwrap());
    }
    println!();
}

#[test]
fn giu_minima() {
    let p = "/tmp/val/giu_obs.json";
    let obs: Observations = if let Ok(t) = std::fs::read_to_string(p) {
        serde_json::from_str(&t).unwrap()
    } else {
        let ds = lrfcal::io::Dataset::open("/work/shared/data/giubilato-odd").unwrap();
        let (o, _) = lrfcal::detect::detect_dataset(
            &ds,
            &lrfcal::detect::DetectOptions {
                laser: lrfcal::detect::LaserMode::Invisible,
                ..Default::default()
            },
            |_| {},
        );
        std::fs::write(p, serde_json::to_string(&o).unwrap()).unwrap();
        o
    };
    for rs in [1.0, 10.0, 36.0] {
        for rm in [RangeModel::None, RangeModel::Scale] {
            for rej in [true, false] {
                let opts = Options {
                    laser: LaserMode::Invisible,
                    sigma_range_mm: rs,
                    range_model: rm,
                    reject_outliers: rej,
                    max_iter: 500,
                    ..Options::default()
                };
                let c = calibrate(&obs, &opts).unwrap();
                let l = c.laser.as_ref().unwrap();
                println!("rs {rs} {rm:?} rej {rej}: it {} rr {:?} s {:.4} O {:?} d {:?} vf {:.3} sc {:.3} warns {}", c.metrics.iterations, c.metrics.range_rms_mm, l.range_scale, l.origin.map(|x| x.round()), l.direction.map(|x| (x * 1000.0).round() / 1000.0), c.uncertainty.variance_factor, c.metrics.sigma_corner_px, c.warnings.len());
            }
        }
    }
}
