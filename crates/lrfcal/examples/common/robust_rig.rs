//! Shared by the `robust_*` examples: the rig named by the first argument.

use lrfcal::study::robust::RobustRig;

/// The rig named by `args[1]` (`table2` when absent); exits with status 2 and the list of rigs
/// when the name is unknown.
pub fn rig_arg(args: &[String]) -> RobustRig {
    let name = args.get(1).map_or("table2", String::as_str);
    RobustRig::from_name(name).unwrap_or_else(|| {
        eprintln!("unknown rig {name:?}: one of table2, table4, wide, altimeter");
        std::process::exit(2);
    })
}

/// One trial of the rig named by `args[1]`: its number (`args[2]`, default 0) and a one-trial
/// study configuration (12 views, seed 1, planted when `args[3]` is given) with `options`.
#[allow(dead_code)] // used by robust_nan and robust_one, not by every example including this file
pub fn one_trial(
    args: &[String],
    options: lrfcal::Options,
) -> (lrfcal::study::robust::RobustConfig, usize) {
    let trial = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let cfg = config(rig_arg(args), 1, args.get(3).is_some(), options);
    (cfg, trial)
}

/// The examples' study configuration: `trials` sets of `rig`, 12 views each, seed 1.
pub fn config(
    rig: RobustRig,
    trials: usize,
    plant: bool,
    options: lrfcal::Options,
) -> lrfcal::study::robust::RobustConfig {
    lrfcal::study::robust::RobustConfig {
        rig,
        trials,
        views: 12,
        seed: 1,
        plant,
        options,
    }
}
