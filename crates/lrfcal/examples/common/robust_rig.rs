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
