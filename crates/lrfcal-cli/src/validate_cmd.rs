//! `lrfcal validate`: how good is the calibration on this data? K-fold / leave-one-out hold-out
//! prediction, split-half comparison, optional bootstrap and range-model selection.

use crate::flags::RunArgs;
use crate::fsutil::write_json;
use crate::input;
use anyhow::{Context, Result};
use lrfcal::validate::{
    bootstrap_scans_report, bootstrap_with_progress, kfold, kfold_scans, model_name,
    select_range_model, split_half, split_half_scans, BootstrapReport, ExtrinsicDiff, KFoldOptions,
    KFoldReport, RangeModelSelection, SplitHalfOptions, SplitHalfReport,
};
use lrfcal::Options;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Arguments of `lrfcal validate`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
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
}

/// The validation report of every laser kind (`-o`): the calibration of all views and what each
/// validation found; `S` is the split-half of the kind (camera, projection and laser for a beam,
/// the extrinsic for a scanner), `C` its calibration.
#[derive(Serialize)]
struct Report<'a, C, S> {
    views: usize,
    calibration: &'a C,
    #[serde(skip_serializing_if = "Option::is_none")]
    kfold: Option<KFoldReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    split_half: Option<S>,
    #[serde(skip_serializing_if = "Option::is_none")]
    bootstrap: Option<BootstrapReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    range_models: Option<RangeModelSelection>,
    seconds: BTreeMap<String, f64>,
}

/// The split-half of a scanner: each split's extrinsic difference and the median `chi2 / dof`.
#[derive(Serialize)]
struct ScanSplits {
    splits: Vec<ExtrinsicDiff>,
    median_ratio: f64,
    failed: Vec<String>,
}

/// Run `f` and record its wall time under `key`.
fn timed<T>(
    secs: &mut BTreeMap<String, f64>,
    key: &str,
    f: impl FnOnce() -> Result<T>,
) -> Result<T> {
    let t = Instant::now();
    let r = f()?;
    secs.insert(key.to_string(), t.elapsed().as_secs_f64());
    Ok(r)
}

/// A bootstrap of any laser kind behind a progress bar (`run` gets the per-resample `done`),
/// its table printed with the time it took.
fn bootstrap_shown(
    samples: usize,
    run: impl FnOnce(&(dyn Fn() + Sync)) -> lrfcal::Result<BootstrapReport>,
) -> Result<BootstrapReport> {
    let t = Instant::now();
    let r = crate::ui::counted(samples, "bootstrap", run).context("bootstrap")?;
    print!("{}", r.table());
    println!("  ({:.1} s)", t.elapsed().as_secs_f64());
    Ok(r)
}

fn opt(x: Option<f64>, unit: &str) -> String {
    x.map(|v| format!("{v:.3} {unit}"))
        .unwrap_or_else(|| "-".into())
}

fn cell(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map(f).unwrap_or_else(|| "-".into())
}

/// The hold-out of any laser kind: the overall RMS of each error the views have beside its
/// in-sample value, then one row per view with the columns that have data (corner, range and
/// spot for a beam, point-to-plane for a scanner).
fn print_kfold(k: &KFoldReport, corner_px: f64, range_mm: Option<f64>, plane_mm: Option<f64>) {
    let mut parts = vec![format!(
        "corner RMS {} (in-sample {corner_px:.3} px)",
        opt(k.corner_rms_px, "px")
    )];
    let beam = k.views.iter().any(|v| v.range_mm.is_some());
    if beam {
        parts.push(format!(
            "range RMS {} (in-sample {}), without flagged views {}, spot RMS {}",
            opt(k.range_rms_mm, "mm"),
            opt(range_mm, "mm"),
            opt(k.range_rms_unflagged_mm, "mm"),
            opt(k.spot_rms_px, "px")
        ));
    }
    let plane = k.plane_rms_mm.is_some() || plane_mm.is_some();
    if plane {
        parts.push(format!(
            "point-to-plane RMS {} (in-sample {})",
            opt(k.plane_rms_mm, "mm"),
            opt(plane_mm, "mm")
        ));
    }
    println!("hold-out ({} folds): {}", k.folds, parts.join(", "));
    let mut head = format!("  {:<14} {:>5} {:>10}", "view", "fold", "corner px");
    if beam {
        head += &format!(" {:>10} {:>10} {:>10}", "range mm", "resid mm", "spot px");
    }
    if plane {
        head += &format!(" {:>10}", "plane mm");
    }
    println!("{head}");
    for v in &k.views {
        let mut row = format!(
            "  {:<14} {:>5} {:>10}",
            v.name,
            v.fold,
            cell(v.corner_rms_px, |x| format!("{x:.3}"))
        );
        if beam {
            row += &format!(
                " {:>10} {:>10} {:>10}",
                cell(v.range_mm, |x| format!("{x:.1}")),
                cell(v.range_residual_mm, |x| format!("{x:+.2}")),
                cell(v.spot_residual_px, |x| format!("{x:.2}"))
            );
        }
        if plane {
            row += &format!(" {:>10}", cell(v.plane_rms_mm, |x| format!("{x:.3}")));
        }
        if !v.flags.is_empty() {
            row += &format!("  <- FLAGGED: {}", v.flags.join("; "));
        }
        println!("{row}");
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
    if a.run.input.scanning(&a.run.scan) {
        return run_scans(a);
    }
    let opts: Options = a.run.flags.options()?;
    let obs = input::beam(a.run.input.source(), &a.run.flags)?;
    let n = obs.views.len();
    let mut secs = BTreeMap::new();
    let cal = timed(&mut secs, "calibrate", || {
        lrfcal::calibrate(&obs, &opts).context("calibration of all views failed")
    })?;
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
    let mut rep = Report::new(n, &cal, secs);
    if let Some(ko) = a.kfold_options(n) {
        let k = timed(&mut rep.seconds, "kfold", || {
            kfold(&obs, &opts, &ko).context("hold-out validation")
        })?;
        print_kfold(
            &k,
            cal.metrics.reprojection_rms_px,
            cal.metrics.range_rms_mm,
            None,
        );
        rep.kfold = Some(k);
    }
    if a.splits > 0 {
        let so = SplitHalfOptions {
            seed: a.seed,
            repeats: a.splits,
            ..Default::default()
        };
        let s = timed(&mut rep.seconds, "split_half", || {
            split_half(&obs, &opts, &so).context("split-half comparison")
        })?;
        print_split(&s);
        rep.split_half = Some(s);
    }
    if let Some(b) = a.run.boot.options()? {
        rep.bootstrap = Some(timed(&mut rep.seconds, "bootstrap", || {
            bootstrap_shown(b.samples, |done| {
                bootstrap_with_progress(&obs, &opts, &cal, &b, done)
            })
        })?);
    }
    if a.range_models {
        let s = timed(&mut rep.seconds, "range_models", || {
            select_range_model(&obs, &opts).context("range-model selection")
        })?;
        print!("{}", s.table());
        rep.range_models = Some(s);
    }
    rep.write(&a)
}

impl<'a, C: Serialize, S: Serialize> Report<'a, C, S> {
    fn new(views: usize, calibration: &'a C, seconds: BTreeMap<String, f64>) -> Self {
        Report {
            views,
            calibration,
            kfold: None,
            split_half: None,
            bootstrap: None,
            range_models: None,
            seconds,
        }
    }

    /// Write the report to `-o` (when given).
    fn write(&self, a: &Args) -> Result<()> {
        a.run
            .output
            .as_ref()
            .map_or(Ok(()), |o| write_json(o, self))
    }
}

/// `lrfcal validate` on a 2-D/3-D dataset (a `scans/` folder beside the images): hold-out
/// point-to-plane prediction, split-half extrinsic comparison and the bootstrap of the extrinsic
/// (the scans segmented once, each resample re-solving from those board points).
fn run_scans(a: Args) -> Result<()> {
    let opts = a.run.scan.options(&a.run.flags, a.run.input.lrf)?;
    let obs = input::with_scans(
        a.run.input.source(),
        a.run.scan.scans.as_deref(),
        a.run.scan.unit(),
    )?;
    let n = obs.views.len();
    let mut secs = BTreeMap::new();
    let base = timed(&mut secs, "calibrate", || {
        lrfcal::lrf::calibrate_scans(&obs, &opts).context("calibration of all views")
    })?;
    let m = &base.metrics;
    println!(
        "{n} views; calibration of all: corner RMS {:.3} px, point-to-plane RMS {:.3} mm (median {:.3} mm)",
        m.reprojection_rms_px, m.point_plane_rms_mm, m.point_plane_median_mm
    );
    let mut rep: Report<_, ScanSplits> = Report::new(n, &base, secs);
    if let Some(ko) = a.kfold_options(n) {
        let k = timed(&mut rep.seconds, "kfold", || {
            kfold_scans(&obs, &opts, &ko).context("hold-out validation")
        })?;
        print_kfold(&k, m.reprojection_rms_px, None, Some(m.point_plane_rms_mm));
        rep.kfold = Some(k);
    }
    if a.splits > 0 {
        let (d, ratio, failed) = timed(&mut rep.seconds, "split_half", || {
            split_half_scans(&obs, &opts, a.seed, a.splits).context("split-half comparison")
        })?;
        println!(
            "split-half ({} splits): median chi2/dof of the extrinsic {ratio:.2} (about 1 when the model and the uncertainty are right)",
            a.splits
        );
        for (k, x) in d.iter().enumerate() {
            println!("  split {k}: {x}");
        }
        for f in &failed {
            println!("  {f}");
        }
        if ratio > 2.0 {
            println!("warning: split-half extrinsic: the halves differ {ratio:.1}x more (in variance) than their uncertainty predicts (std about {:.1}x too small)", ratio.sqrt());
        }
        rep.split_half = Some(ScanSplits {
            splits: d,
            median_ratio: ratio,
            failed,
        });
    }
    if a.range_models {
        let s = timed(&mut rep.seconds, "range_models", || {
            lrfcal::lrf::range_model::select_range_model_scans(&obs, &opts)
                .context("range-model selection")
        })?;
        print!("{}", s.table());
        rep.range_models = Some(s);
    }
    if let Some(b) = a.run.boot.options()? {
        rep.bootstrap = Some(timed(&mut rep.seconds, "bootstrap", || {
            bootstrap_shown(b.samples, |done| {
                bootstrap_scans_report(&obs, &opts, &base, &b, done)
            })
        })?);
    }
    rep.write(&a)
}
