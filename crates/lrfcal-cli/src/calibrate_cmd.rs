//! `lrfcal calibrate`: observations (or a dataset folder) -> result JSON + summary, for every
//! laser kind (`--lrf 1d|2d|3d`; default: a scanner when the dataset folder has `scans/`).

use crate::choice::Lrf;
use crate::flags::{scanning, BootstrapArgs, CalibFlags, ScanFlags};
use crate::fsutil::write_atomic;
use crate::input::{self, Source};
use anyhow::{Context, Result};
use lrfcal::report::text::{scanner_summary, ScanBootstrapReport};
use lrfcal::Options;
use std::path::PathBuf;

/// Arguments of `lrfcal calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder (board.toml, ranges.csv, images/), or a ROS bag (see `lrfcal import`).
    pub dataset: Option<PathBuf>,
    /// Observation file (instead of a dataset folder).
    #[arg(long)]
    pub observations: Option<PathBuf>,
    /// Result JSON to write.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Also write the self-contained HTML report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Also write the observations here (detected from the dataset; a scanner's with its scans).
    #[arg(long)]
    pub save_observations: Option<PathBuf>,
    /// Kind of LRF: 1d (a single beam), 2d (line scanner), 3d (LiDAR). Default: a scanner (2d
    /// when every scan point has z = 0, else 3d) when there are scans (DATASET/scans/, --scans,
    /// or scans/ beside the observation file), else 1d.
    #[arg(long, value_enum)]
    pub lrf: Option<Lrf>,
    #[command(flatten)]
    pub flags: CalibFlags,
    #[command(flatten)]
    pub scan: ScanFlags,
    #[command(flatten)]
    pub boot: BootstrapArgs,
    /// Options of a bag given as DATASET (imported to a temporary folder first).
    #[command(flatten)]
    pub bag: crate::import_cmd::BagFlags,
}

impl Args {
    fn source(&self) -> Source<'_> {
        Source {
            dataset: self.dataset.as_deref(),
            observations: self.observations.as_deref(),
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    // a bag (ROS 1 / ROS 2) as DATASET: import it to a temporary folder, then go on with that
    let bag_dir = match &a.dataset {
        Some(d) => crate::import_cmd::dataset_of_bag(d, &a.bag)?,
        None => None,
    };
    let a = match &bag_dir {
        Some(t) => Args {
            dataset: Some(t.0.clone()),
            ..a
        },
        None => a,
    };
    if scanning(a.lrf, a.source(), a.scan.scans.as_deref()) {
        return run_scanner(&a);
    }
    let opts = a.flags.options()?;
    let (obs, routine) = input::beam_noted(a.source(), &a.flags)?;
    // --range-model auto: the library chooses none / scale before testing ranges for outliers
    let mut cal = lrfcal::calibrate(&obs, &opts).context("calibration failed")?;
    lrfcal::error::merge_routine(&mut cal.routine, routine);
    let opts = Options {
        range_model: cal
            .laser
            .as_ref()
            .map_or(opts.range_model, |l| l.range_model),
        range_model_auto: false,
        ..opts
    };
    let boot = match a.boot.options() {
        Some(b) => {
            let bar = crate::ui::progress(b.samples, "bootstrap");
            let r = lrfcal::validate::bootstrap_with_progress(&obs, &opts, &cal, &b, &|| bar.inc())
                .context("bootstrap failed")?;
            bar.finish();
            cal.warnings.extend(
                r.warnings
                    .iter()
                    .cloned()
                    .map(lrfcal::calib::Warning::global),
            );
            Some(r)
        }
        None => None,
    };
    print!("{}", cal.summary());
    if let Some(r) = &boot {
        print!("{}", r.table());
        if let Some(o) = &a.output {
            let p = o.with_extension("bootstrap.json");
            write_atomic(&p, serde_json::to_string_pretty(r)?.as_bytes())?;
            println!("wrote {}", p.display());
        }
    }
    if let Some(o) = &a.output {
        write_atomic(o, serde_json::to_string_pretty(&cal)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    if let Some(o) = &a.save_observations {
        write_atomic(o, serde_json::to_string_pretty(&obs)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    if let Some(r) = &a.report {
        write_atomic(r, lrfcal::report::render_html(&cal, Some(&obs)).as_bytes())?;
        println!("wrote {}", r.display());
    }
    Ok(())
}

/// A 2-D / 3-D scanner: the scans segmented, the camera and the extrinsic refined jointly
/// ([`lrfcal::lrf::calibrate_scans`]); with `--bootstrap N`, the bootstrap of the extrinsic over
/// views on the board points segmented once ([`lrfcal::validate::bootstrap_scans`]).
pub fn run_scanner(a: &Args) -> Result<()> {
    let mut opts = a.scan.options(&a.flags, a.lrf)?;
    let obs = input::with_scans(a.source(), a.scan.scans.as_deref(), a.scan.unit())?;
    let cal = if a.flags.select_range_model() {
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
    if let Some(o) = &a.output {
        write_atomic(o, serde_json::to_string_pretty(&cal)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    if let Some(o) = &a.save_observations {
        write_atomic(o, serde_json::to_string_pretty(&obs)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    if let Some(r) = &a.report {
        write_atomic(
            r,
            lrfcal::report::render_lrf_html(&cal, Some(&obs)).as_bytes(),
        )?;
        println!("report written to {}", r.display());
    }
    if let Some(b) = a.boot.options() {
        let (names, formal, boot, failed) =
            lrfcal::validate::bootstrap_scans(&obs, &opts, &cal, &b).context("bootstrap failed")?;
        let rep = ScanBootstrapReport::new(&names, &formal, &boot, failed, &b);
        print!("{}", rep.table());
        if let Some(o) = &a.output {
            let p = o.with_extension("bootstrap.json");
            write_atomic(&p, serde_json::to_string_pretty(&rep)?.as_bytes())?;
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}
