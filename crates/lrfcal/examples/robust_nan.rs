//! One simulated set of a `study robust` rig calibrated with `--allow-degenerate`: the noise
//! levels, the warnings and the covariance diagonal (why a trial ends "not determined").
//! `cargo run --release -p lrfcal --example robust_nan -- altimeter 7 [plant]`
use lrfcal::study::robust::planted_set;

#[path = "common/robust_rig.rs"]
mod robust_rig;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (cfg, trial) = robust_rig::one_trial(
        &a,
        lrfcal::Options {
            allow_degenerate: true,
            ..Default::default()
        },
    );
    let seed = lrfcal::study::trial_seed(cfg.seed, cfg.rig as usize, trial);
    let Some(set) = planted_set(&cfg, seed) else {
        println!("simulation failed");
        return;
    };
    match lrfcal::calibrate(&set.obs, &cfg.options) {
        Ok(cal) => {
            println!("status {}", cal.status);
            for w in &cal.warnings {
                println!("{w}");
            }
            println!("{:?}", cal.metrics.noise);
            let d: Vec<String> = (0..cal.covariance.len())
                .map(|k| format!("{:.3e}", cal.covariance[k][k]))
                .collect();
            println!("cov diag {}", d.join(" "));
            for v in &cal.views {
                println!(
                    "{} used {} range {:?} used {} res {:?} test {:?}",
                    v.name, v.used, v.range_mm, v.range_used, v.range_residual_mm, v.range_test
                );
            }
        }
        Err(e) => println!("{e}"),
    }
}
