//! Formal against bootstrap std of a real 1-D laser set (issue 13, giubilato-odd): is the
//! bootstrap / formal excess of a parameter the data's (range errors that are not independent
//! with one sigma) or the bootstrap's? `SYNTH=1` replaces every range by the model's prediction
//! at the fitted beam and pose plus independent Gaussian noise of the estimated sigma (the
//! corners stay real): on ranges that meet the noise model the two std must agree.
//! `cargo run --release -p lrfcal --example robust_giub -- OBS.json [SAMPLES]`
//! (OBS.json: `lrfcal calibrate ../shared/data/giubilato-odd --save-observations OBS.json`).
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let Some(path) = a.get(1) else {
        eprintln!("usage: robust_giub OBS.json [SAMPLES]");
        std::process::exit(2);
    };
    let samples: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(100);
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(2);
        }
    };
    let mut obs = match lrfcal::obs::Observations::from_json(&text, path) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let opts = lrfcal::Options::default();
    let mut cal = match lrfcal::calibrate(&obs, &opts) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    if std::env::var_os("SYNTH").is_some() {
        let (Some(beam), Some(l)) = (cal.beam(), cal.laser.as_ref()) else {
            eprintln!("no beam");
            std::process::exit(1);
        };
        let sigma = cal
            .metrics
            .noise
            .as_ref()
            .and_then(|n| n.range_mm.as_ref())
            .map_or(1.0, |l| l.value);
        let (scale, offset) = (l.range_scale, l.range_offset_mm);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let Ok(nd) = Normal::new(0.0, sigma) else {
            std::process::exit(1);
        };
        for (v, cv) in obs.views.iter_mut().zip(&cal.views) {
            let (Some(r), Some(p)) = (v.range_mm.as_mut(), &cv.pose) else {
                continue;
            };
            let n = nalgebra::Vector3::new(p.rotation[0][2], p.rotation[1][2], p.rotation[2][2]);
            let t = nalgebra::Vector3::from(p.translation);
            let rho = n.dot(&(t - beam.origin)) / n.dot(&beam.direction);
            *r = scale * rho + offset + nd.sample(&mut rng);
        }
        cal = match lrfcal::calibrate(&obs, &opts) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        };
    }
    let used = cal.views.iter().filter(|v| v.range_used).count();
    let with = obs.views.iter().filter(|v| v.range_mm.is_some()).count();
    let noise = cal
        .metrics
        .noise
        .as_ref()
        .and_then(|n| n.range_mm.as_ref())
        .map_or(String::new(), |l| {
            format!("{:.2} mm ({}, r {:.1})", l.value, l.source, l.redundancy)
        });
    println!(
        "ranges in use {used} of {with}; range noise {noise}; range model {:?}",
        cal.laser.as_ref().map(|l| l.range_model)
    );
    let b = lrfcal::validate::BootstrapOptions {
        samples,
        ..Default::default()
    };
    match lrfcal::settings::bootstrap_beam(&obs, &opts, &mut cal, &b, &|| {}) {
        Ok(r) => {
            println!(
                "{:12} {:>12} {:>12} {:>12} {:>12} {:>7} {:>7}",
                "param", "estimate", "formal", "sandwich", "bootstrap", "b/f", "s/f"
            );
            for p in &r.params {
                println!(
                    "{:12} {:12.5} {:12.5} {:12.5} {:12.5} {:7.2} {:7.2}",
                    p.name,
                    p.estimate,
                    p.formal_std,
                    p.sandwich_std,
                    p.bootstrap_std,
                    p.ratio,
                    p.sandwich_std / p.formal_std
                );
            }
            println!("{} of {} resamples calibrated", r.succeeded, r.samples);
        }
        Err(e) => eprintln!("bootstrap: {e}"),
    }
}
