//! `lrfcal validate`: how good is the calibration on this data? K-fold / leave-one-out hold-out
//! prediction, split-half comparison, optional bootstrap and range-model selection.

use crate::choice::Lrf;
use crate::flags::{scanning, BootstrapArgs, CalibFlags, ScanFlags};
use crate::fsutil::write_atomic;
use crate::input::{self, Source};
use anyhow::{Context, Result};
use lrfcal::report::text::ScanBootstrapReport;
use lrfcal::validate::{
    bootstrap_with_progress, kfold, model_name, select_range_model, split_half, BootstrapReport,
    KFoldOptions, KFoldReport, RangeModelSelection, SplitHalfOptions, SplitHalfReport,
};
use lrfcal::{Calibration, Options};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `lrfcal validate`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder (board.toml, ranges.csv and/or scans/, images/): detected first.
    pub dataset: Option<PathBuf>,
    /// Kind of LRF: 1d (a single beam), 2d (line scanner), 3d (LiDAR). Default: a scanner (2d
    /// when every scan point has z = 0, else 3d) when there are scans (DATASET/scans/, --scans,
    /// or scans/ beside the observation file), else 1d.
    #[arg(long, value_enum)]
    pub lrf: Option<Lrf>,
    /// Observation file (instead of a dataset folder).
    #[arg(long)]
    pub observations: Option<PathBuf>,
    /// Validation report (JSON) to write.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Number of folds of the hold-out prediction (default: 10, or the number of views when
    /// fewer); 0: skip.
    #[arg(long)]
    pub folds: Option<usize>,
    /// Leave-one-out (as many folds as views).
    #[arg(long, conflicts_with = "folds")]
    pub loo: bool,
    /// Random split-half comparisons (0: skip).
    #[arg(long, default_value_t = 5)]
    pub splits: usize,
    /// Fit the four range models and test which terms the data support.
    #[arg(long)]
    pub range_models: bool,
    /// Seed of the fold assignment and the splits.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub boot: BootstrapArgs,
    #[command(flatten)]
    pub flags: CalibFlags,
    #[command(flatten)]
    pub scan: ScanFlags,
}

impl Args {
    /// The hold-out folds of `n` views (`--loo`: as many as views; default 10, or `n` when
    /// fewer); `None` for `--folds 0`.
    fn kfold_options(&self, n: usize) -> Option<KFoldOptions> {
        let folds = if self.loo {
            n
        } else {
            self.folds.unwrap_or(n.min(10))
        };
        (folds > 0).then(|| KFoldOptions {
            folds,
            seed: self.seed,
            ..Default::default()
        })
    }

    fn source(&self) -> Source<'_> {
        Source {
            dataset: self.dataset.as_deref(),
            observations: self.observations.as_deref(),
        }
    }
}

#[derive(Serialize)]
struct Report {
    views: usize,
    calibration: Calibration,
    #[serde(skip_serializing_if = "Option::is_none")]
    kfold: Option<KFoldReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    split_half: Option<SplitHalfReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    bootstrap: Option<BootstrapReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    range_models: Option<RangeModelSelection>,
    seconds: std::collections::BTreeMap<String, f64>,
}

fn opt(x: Option<f64>, unit: &str) -> String {
    x.map(|v| format!("{v:.3} {unit}"))
        .unwrap_or_else(|| "-".into())
}

fn print_kfold(k: &KFoldReport, cal: &Calibration) {
    println!(
        "hold-out ({} folds): corner RMS {} (in-sample {:.3} px), range RMS {} (in-sample {}), without flagged views {}, spot RMS {}{}",
        k.folds,
        opt(k.corner_rms_px, "px"),
        cal.metrics.reprojection_rms_px,
        opt(k.range_rms_mm, "mm"),
        opt(cal.metrics.range_rms_mm, "mm"),
        opt(k.range_rms_unflagged_mm, "mm"),
        opt(k.spot_rms_px, "px"),
        k.plane_rms_mm
            .map(|p| format!(", point-to-plane RMS {p:.2} mm"))
            .unwrap_or_default()
    );
    println!(
        "  {:<14} {:>5} {:>10} {:>10} {:>10} {:>10}",
        "view", "fold", "corner px", "range mm", "resid mm", "spot px"
    );
    for v in &k.views {
        println!(
            "  {:<14} {:>5} {:>10} {:>10} {:>10} {:>10}{}{}",
            v.name,
            v.fold,
            v.corner_rms_px
                .map(|x| format!("{x:.3}"))
                .unwrap_or("-".into()),
            v.range_mm.map(|x| format!("{x:.1}")).unwrap_or("-".into()),
            v.range_residual_mm
                .map(|x| format!("{x:+.2}"))
                .unwrap_or("-".into()),
            v.spot_residual_px
                .map(|x| format!("{x:.2}"))
                .unwrap_or("-".into()),
            if v.flags.is_empty() {
                ""
            } else {
                "  <- FLAGGED: "
            },
            v.flags.join("; ")
        );
        if let Some(e) = &v.error {
            println!("    error: {e}");
        }
    }
    for (f, e) in &k.failed_folds {
        println!("  fold {f} failed: {e}");
    }
}

fn print_split(s: &SplitHalfReport) {
    println!(
        "split-half ({} splits): chi2/dof camera {:.2}, projection {:.2}, laser {} (about 1 when the model and the uncertainty are right)",
        s.splits.len(),
        s.camera_ratio,
        s.projection_ratio,
        s.laser_ratio
            .map(|x| format!("{x:.2}"))
            .unwrap_or("-".into())
    );
    for (k, sp) in s.splits.iter().enumerate() {
        let p = &sp.projection;
        print!(
            "  split {k}: projection diff RMS {:.3} px (predicted {:.3}, max {:.3})",
            p.rms_px, p.predicted_rms_px, p.max_px
        );
        if let Some(l) = &sp.laser {
            print!(
                "; laser direction {:.3} deg (pred {:.3}), point at {:.0} mm {:.2} mm (pred {:.2}), at {:.0} mm {:.2} mm (pred {:.2}){}",
                l.direction_deg,
                l.direction_predicted_deg,
                l.near.range_mm,
                l.near.norm_mm,
                l.near.predicted_mm,
                l.far.range_mm,
                l.far.norm_mm,
                l.far.predicted_mm,
                l.range_scale_diff
                    .zip(l.range_scale_predicted)
                    .map(|(d, p)| format!(", scale diff {d:+.5} (pred {p:.5})"))
                    .unwrap_or_default()
            );
        }
        println!();
    }
    for (k, e) in &s.failed {
        println!("  split {k} failed: {e}");
    }
    for w in &s.warnings {
        println!("warning: {w}");
    }
}

pub fn run(a: Args) -> Result<()> {
    if scanning(a.lrf, a.source(), a.scan.scans.as_deref()) {
        return run_scans(a);
    }
    let opts: Options = a.flags.options()?;
    let obs = input::beam(a.source(), &a.flags)?;
    let n = obs.views.len();
    let mut secs = std::collections::BTreeMap::new();
    let t = Instant::now();
    let cal = lrfcal::calibrate(&obs, &opts).context("calibration of all views failed")?;
    secs.insert("calibrate".to_string(), t.elapsed().as_secs_f64());
    println!(
        "{n} views; calibration of all: corner RMS {:.3} px{}",
        cal.metrics.reprojection_rms_px,
        cal.laser
            .as_ref()
            .map(|l| format!(
                ", range model {} (scale {:.5} +- {:.5}, offset {:.2} mm)",
                model_name(l.range_model),
                l.range_scale,
                cal.uncertainty.range_scale,
                l.range_offset_mm
            ))
            .unwrap_or_default()
    );
    let kf = if let Some(ko) = a.kfold_options(n) {
        let t = Instant::now();
        let k = kfold(&obs, &opts, &ko).context("hold-out validation")?;
        secs.insert("kfold".into(), t.elapsed().as_secs_f64());
        print_kfold(&k, &cal);
        Some(k)
    } else {
        None
    };
    let sh = if a.splits > 0 {
        let t = Instant::now();
        let s = split_half(
            &obs,
            &opts,
            &SplitHalfOptions {
                seed: a.seed,
                repeats: a.splits,
                ..Default::default()
            },
        )
        .context("split-half comparison")?;
        secs.insert("split_half".into(), t.elapsed().as_secs_f64());
        print_split(&s);
        Some(s)
    } else {
        None
    };
    let bs = match a.boot.options() {
        Some(b) => {
            let t = Instant::now();
            let bar = crate::ui::progress(b.samples, "bootstrap");
            let r = bootstrap_with_progress(&obs, &opts, &cal, &b, &|| bar.inc())
                .context("bootstrap")?;
            bar.finish();
            let dt = t.elapsed().as_secs_f64();
            secs.insert("bootstrap".into(), dt);
            print!("{}", r.table());
            println!("  ({dt:.1} s)");
            Some(r)
        }
        None => None,
    };
    let rm = if a.range_models {
        let t = Instant::now();
        let s = select_range_model(&obs, &opts).context("range-model selection")?;
        secs.insert("range_models".into(), t.elapsed().as_secs_f64());
        print!("{}", s.table());
        Some(s)
    } else {
        None
    };
    if let Some(o) = &a.output {
        let rep = Report {
            views: n,
            calibration: cal,
            kfold: kf,
            split_half: sh,
            bootstrap: bs,
            range_models: rm,
            seconds: secs,
        };
        write_atomic(o, serde_json::to_string_pretty(&rep)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    Ok(())
}

/// `lrfcal validate` on a 2-D/3-D dataset (a `scans/` folder beside the images): hold-out
/// point-to-plane prediction, split-half extrinsic comparison and the bootstrap of the extrinsic
/// (the scans segmented once, each resample re-solving from those board points).
fn run_scans(a: Args) -> Result<()> {
    let opts = a.scan.options(&a.flags, a.lrf)?;
    let obs = input::with_scans(a.source(), a.scan.scans.as_deref(), a.scan.unit())?;
    let n = obs.views.len();
    let mut secs = std::collections::BTreeMap::new();
    let mut out = serde_json::Map::new();
    let t = Instant::now();
    let base = lrfcal::lrf::calibrate_scans(&obs, &opts).context("calibration of all views")?;
    secs.insert("calibrate".to_string(), t.elapsed().as_secs_f64());
    println!(
        "{n} views; calibration of all: corner RMS {:.3} px, point-to-plane RMS {:.3} mm (median {:.3} mm)",
        base.metrics.reprojection_rms_px,
        base.metrics.point_plane_rms_mm,
        base.metrics.point_plane_median_mm
    );
    if let Some(ko) = a.kfold_options(n) {
        let folds = ko.folds;
        let t = Instant::now();
        let k = lrfcal::validate::kfold_scans(&obs, &opts, &ko).context("hold-out validation")?;
        secs.insert("kfold".into(), t.elapsed().as_secs_f64());
        println!(
            "hold-out ({folds} folds): point-to-plane RMS {} (in-sample {:.3} mm), corner RMS {}",
            opt(k.plane_rms_mm, "mm"),
            base.metrics.point_plane_rms_mm,
            opt(k.corner_rms_px, "px")
        );
        for v in &k.views {
            println!(
                "  {:<14} held-out point-to-plane {}{}",
                v.name,
                opt(v.plane_rms_mm, "mm"),
                if v.flags.is_empty() {
                    String::new()
                } else {
                    format!("  FLAGGED: {}", v.flags.join("; "))
                }
            );
        }
        for (f, e) in &k.failed_folds {
            println!("  fold {f} failed: {e}");
        }
        out.insert("kfold".into(), serde_json::to_value(&k)?);
    }
    if a.splits > 0 {
        let t = Instant::now();
        let (d, ratio, failed) = lrfcal::validate::split_half_scans(&obs, &opts, a.seed, a.splits)
            .context("split-half comparison")?;
        secs.insert("split_half".into(), t.elapsed().as_secs_f64());
        println!(
            "split-half ({} splits): median chi2/dof of the extrinsic {ratio:.2} (about 1 when the model and the uncertainty are right)",
            a.splits
        );
        for (k, x) in d.iter().enumerate() {
            println!(
                "  split {k}: rotation {:.3} deg (pred {:.3}), translation {:.2} mm (pred {:.2}), chi2 {:.1}/{}",
                x.rotation_deg,
                x.rotation_predicted_deg,
                x.translation_mm,
                x.translation_predicted_mm,
                x.chi2,
                x.dof
            );
        }
        for f in &failed {
            println!("  {f}");
        }
        if ratio > 2.0 {
            println!("warning: split-half extrinsic: the halves differ {ratio:.1}x more (in variance) than their uncertainty predicts (std about {:.1}x too small)", ratio.sqrt());
        }
        out.insert(
            "split_half".into(),
            serde_json::json!({ "splits": d, "median_ratio": ratio, "failed": failed }),
        );
    }
    if a.range_models {
        let t = Instant::now();
        let s = lrfcal::lrf::range_model::select_range_model_scans(&obs, &opts)
            .context("range-model selection")?;
        secs.insert("range_models".into(), t.elapsed().as_secs_f64());
        print!("{}", s.table());
        out.insert("range_models".into(), serde_json::to_value(&s)?);
    }
    if let Some(b) = a.boot.options() {
        let t = Instant::now();
        let (names, formal, boot, failed) =
            lrfcal::validate::bootstrap_scans(&obs, &opts, &base, &b).context("bootstrap")?;
        let dt = t.elapsed().as_secs_f64();
        secs.insert("bootstrap".into(), dt);
        let rep = ScanBootstrapReport::new(&names, &formal, &boot, failed, &b);
        print!("{}", rep.table());
        println!("  ({dt:.1} s)");
        out.insert("bootstrap".into(), serde_json::to_value(&rep)?);
    }
    if let Some(o) = &a.output {
        out.insert("views".into(), n.into());
        out.insert("calibration".into(), serde_json::to_value(&base)?);
        out.insert("seconds".into(), serde_json::to_value(&secs)?);
        write_atomic(o, serde_json::to_string_pretty(&out)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    Ok(())
}
