//! One simulated set of a `study robust` rig, calibrated with default options: the noise levels
//! and the per-datum tests (a debugging aid for issue 13).
//! `cargo run --release -p lrfcal --example robust_one -- altimeter 3 [plant]`
use lrfcal::study::robust::run_trial;

#[path = "common/robust_rig.rs"]
mod robust_rig;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (cfg, trial) = robust_rig::one_trial(
        &a,
        lrfcal::Options {
            allow_degenerate: std::env::var_os("ALLOW_DEGENERATE").is_some(),
            ..Default::default()
        },
    );
    let t = run_trial(&cfg, trial);
    println!("{}", serde_json::to_string_pretty(&t).unwrap_or_default());
}
