//! `lrfcal calibrate`: observations (or a dataset folder) -> result JSON + summary, for every
//! laser kind (`--lrf 1d|2d|3d`; default: a scanner when the dataset folder has `scans/`).

use crate::flags::RunArgs;
use crate::fsutil::{write_json, write_noted};
use crate::input;
use anyhow::{Context, Result};
use lrfcal::report::text::scanner_summary;
use lrfcal::validate::BootstrapReport;
use std::path::PathBuf;

/// Arguments of `lrfcal calibrate`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// Also write the self-contained HTML report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Also write the observations here (detected from the dataset; a scanner's with its scans).
    #[arg(long)]
    pub save_observations: Option<PathBuf>,
    /// Options of a bag given as DATASET (imported to a temporary folder first).
    #[command(flatten)]
    pub bag: crate::import_cmd::BagFlags,
}

pub fn run(mut a: Args) -> Result<()> {
    // a bag (ROS 1 / ROS 2) as DATASET: import it to a temporary folder, then go on with that
    let bag_dir = match &a.run.input.dataset {
        Some(d) => crate::import_cmd::dataset_of_bag(d, &a.bag)?,
        None => None,
    };
    if let Some(t) = &bag_dir {
        a.run.input.dataset = Some(t.0.clone());
    }
    if a.run.input.scanning(&a.run.scan) {
        return run_scanner(&a);
    }
    let opts = a.run.flags.options()?;
    let (obs, routine) = input::beam_noted(a.run.input.source(), &a.run.flags)?;
    // --range-model auto: the library chooses none / scale before testing ranges for outliers
    let mut cal = lrfcal::calibrate(&obs, &opts).context("calibration failed")?;
    lrfcal::error::merge_routine(&mut cal.routine, routine);
    let boot = match a.run.boot.options()? {
        Some(b) => Some(
            crate::ui::counted(b.samples, "bootstrap", |done| {
                lrfcal::settings::bootstrap_beam(&obs, &opts, &mut cal, &b, done)
            })
            .context("bootstrap failed")?,
        ),
        None => None,
    };
    print!("{}", cal.summary());
    let html = || lrfcal::report::render_html(&cal, Some(&obs));
    write_outputs(&a, &cal, &obs, boot.as_ref(), html)
}

/// What every laser kind writes: the bootstrap table (and `RESULT.bootstrap.json` beside `-o`),
/// the result (`-o`), the observations (`--save-observations`), the HTML report (`--report`).
fn write_outputs(
    a: &Args,
    cal: &impl serde::Serialize,
    obs: &lrfcal::Observations,
    boot: Option<&BootstrapReport>,
    html: impl FnOnce() -> String,
) -> Result<()> {
    if let Some(r) = boot {
        print!("{}", r.table());
        if let Some(o) = &a.run.output {
            write_json(&o.with_extension("bootstrap.json"), r)?;
        }
    }
    if let Some(o) = &a.run.output {
        write_json(o, cal)?;
    }
    if let Some(o) = &a.save_observations {
        write_json(o, obs)?;
    }
    if let Some(r) = &a.report {
        write_noted(r, html().as_bytes())?;
    }
    Ok(())
}

/// A 2-D / 3-D scanner: the scans segmented, the camera and the extrinsic refined jointly
/// ([`lrfcal::lrf::calibrate_scans`]); with `--bootstrap N`, the bootstrap of the extrinsic over
/// views on the board points segmented once ([`lrfcal::validate::bootstrap_scans_report`]).
pub fn run_scanner(a: &Args) -> Result<()> {
    let mut opts = a.run.scan.options(&a.run.flags, a.run.input.lrf)?;
    let obs = input::with_scans(
        a.run.input.source(),
        a.run.scan.scans.as_deref(),
        a.run.scan.unit(),
    )?;
    let cal = if a.run.flags.select_range_model() {
        let (cal, sel) =
            lrfcal::lrf::range_model::calibrate_scans_with_range_selection(&obs, &opts)
                .context("calibration failed")?;
        print!("{}", sel.table());
        opts.camera.range_model = sel.chosen;
        cal
    } else {
        lrfcal::lrf::calibrate_scans(&obs, &opts).context("calibration failed")?
    };
    print!("{}", scanner_summary(&cal));
    for w in &cal.warnings {
        println!("warning: {w}");
    }
    let boot = match a.run.boot.options()? {
        Some(b) => Some(
            crate::ui::counted(b.samples, "bootstrap", |done| {
                lrfcal::validate::bootstrap_scans_report(&obs, &opts, &cal, &b, done)
            })
            .context("bootstrap failed")?,
        ),
        None => None,
    };
    for n in &cal.routine {
        println!("note: {n}");
    }
    let html = || input::scanner_html(&cal, Some(&obs), a.run.input.dataset.as_deref());
    write_outputs(a, &cal, &obs, boot.as_ref(), html)
}
