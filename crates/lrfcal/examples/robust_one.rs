//! One simulated set of a `study robust` rig, calibrated with default options: the noise levels
//! and the per-datum tests (a debugging aid for issue 13).
//! `cargo run --release -p lrfcal --example robust_one -- altimeter 3 [plant]`
use lrfcal::study::robust::{run_trial, RobustConfig};

#[path = "common/robust_rig.rs"]
mod robust_rig;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let rig = robust_rig::rig_arg(&a);
    let trial: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let cfg = RobustConfig {
        rig,
        trials: 1,
        views: 12,
        seed: 1,
        plant: a.get(3).is_some(),
        options: lrfcal::Options {
            allow_degenerate: std::env::var_os("ALLOW_DEGENERATE").is_some(),
            ..Default::default()
        },
    };
    let t = run_trial(&cfg, trial);
    println!("{}", serde_json::to_string_pretty(&t).unwrap_or_default());
}
