//! One simulated set of a `study robust` rig, calibrated with default options: the noise levels
//! and the per-datum tests (a debugging aid for issue 13).
//! `cargo run --release -p lrfcal --example robust_one -- altimeter 3 [plant]`
//! (`START0=1`: the robust range start off; `KEEP=1`: nothing rejected)
use lrfcal::study::robust::run_trial;

#[path = "common/robust_rig.rs"]
mod robust_rig;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (cfg, trial) = robust_rig::one_trial(
        &a,
        lrfcal::Options {
            allow_degenerate: std::env::var_os("ALLOW_DEGENERATE").is_some(),
            robust_range_start: std::env::var_os("START0").is_none(),
            reject_outliers: std::env::var_os("KEEP").is_none(),
            ..Default::default()
        },
    );
    let t = run_trial(&cfg, trial);
    println!("{}", serde_json::to_string_pretty(&t).unwrap_or_default());
}
