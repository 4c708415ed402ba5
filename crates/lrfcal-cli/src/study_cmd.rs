//! `lrfcal study noise|views|range-noise`: the paper's Monte Carlo studies (section 5.1, Figures
//! 4-6) with the Cramer-Rao bound beside every curve. Writes `summary.csv`, `trials.csv`,
//! `<study>.md` and `<study>.svg` into the output folder and prints the efficiency table.
//! `lrfcal study --lrf 2d|3d`: the scanner's extrinsic against its bound ([`lrfcal::study::scan`]).

use crate::choice::{Choice, Lrf};
use anyhow::{Context, Result};
use lrfcal::calib::CenterMode;
use lrfcal::lrf::problem::NoiseModel;
use lrfcal::sim::Scenario;
use lrfcal::study::robust::RobustRig;
use lrfcal::study::scan::ScanStudyConfig;
use lrfcal::study::{self, Estimator, PoseSet, StudyConfig, StudyKind};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Kind {
    /// Figure 4: corner/spot noise 0.1 to 1.5 px, 12 views, 1 mm range noise.
    Noise,
    /// Figure 5: 3 to 15 views at 0.5 px, 1 mm.
    Views,
    /// Figure 6: range noise 1 to 15 mm at 0.5 px, 12 views.
    RangeNoise,
    /// Issue 13: good data set aside, planted outliers caught, error / bound, default options
    /// (noise unknown) on one `--rig`.
    Robust,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ModelArg {
    /// Division model: ML, paper cost, linear stages.
    Division,
    /// Brown model only (ML cost), errors without a bound.
    Brown,
    /// Both: the paper's Table 4 comparison.
    Both,
}

/// Arguments of `lrfcal study`.
#[derive(clap::Args)]
pub struct Args {
    /// Which study (a single beam; with --lrf 2d|3d the scanner study, no KIND).
    #[arg(value_enum, required_unless_present = "lrf")]
    pub kind: Option<Kind>,
    /// Kind of LRF: 1d (the paper's studies, KIND), 2d / 3d (the extrinsic of a simulated
    /// scanner against the Cramer-Rao bound).
    #[arg(long, value_enum)]
    pub lrf: Option<Lrf>,
    /// Trials per point.
    #[arg(long, default_value_t = 100)]
    pub trials: usize,
    /// Study seed (trial seeds are derived from it, the point and the trial index).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (default: study-<kind>).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "table2")]
    pub scenario: Choice<Scenario>,
    #[arg(long, value_enum, default_value = "default")]
    pub poses: Choice<PoseSet>,
    #[arg(long, value_enum, default_value = "free")]
    pub center: Choice<CenterMode>,
    #[arg(long, value_enum, default_value = "division")]
    pub model: ModelArg,
    /// Override the studied values (comma-separated px, views or mm).
    #[arg(long, value_delimiter = ',')]
    pub levels: Option<Vec<f64>>,
    /// Views per trial where not varied.
    #[arg(long, default_value_t = 12)]
    pub views: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// `study robust`: the rig.
    #[arg(long, value_enum, default_value = "table2")]
    pub rig: Choice<RobustRig>,
    /// `study robust`: plant 10-20 % range outliers 20-300 mm off and as many spots 5-30 px off.
    #[arg(long)]
    pub plant: bool,
    #[command(flatten)]
    pub scan: ScanStudyArgs,
}

/// The scanner study (`--lrf 2d|3d`).
#[derive(clap::Args)]
#[command(next_help_heading = "2-D / 3-D scanner (--lrf 2d|3d)")]
pub struct ScanStudyArgs {
    /// Corner noise (px).
    #[arg(long, default_value_t = 0.3)]
    pub corner_noise: f64,
    /// Scan range noise (mm).
    #[arg(long, default_value_t = 10.0)]
    pub scan_noise: f64,
    /// Angular step of the scanner (deg).
    #[arg(long)]
    pub step_deg: Option<f64>,
    /// Also re-solve from the truth and with oracle board points (diagnostics of efficiency).
    #[arg(long)]
    pub diag: bool,
    /// Scan residual of the estimator and the bound: `range` (noise along the ray, the
    /// simulator's model: the maximum-likelihood weighting) or `isotropic` (plain
    /// point-to-plane distances, equal weights; for comparison).
    #[arg(long, value_enum, default_value = "range")]
    pub noise: Choice<NoiseModel>,
}

/// `study --lrf 2d|3d` (and the deprecated `lrf study`): prints the table, writes the JSON of
/// the trials to `json` when given.
pub fn run_scanner(
    kind: lrfcal::lrf::LrfKind,
    views: usize,
    trials: usize,
    s: &ScanStudyArgs,
    json: Option<&std::path::Path>,
) -> Result<()> {
    let cfg = ScanStudyConfig {
        kind,
        views,
        trials,
        corner_noise_px: s.corner_noise,
        scan_noise_mm: s.scan_noise,
        step_deg: s.step_deg,
        noise: s.noise.0,
        diag: s.diag,
    };
    let never = std::sync::atomic::AtomicBool::new(false);
    let res = crate::ui::counted(trials, "scanner study", |done| {
        lrfcal::study::scan::run_until(&cfg, &never, done)
    })?
    .ok_or_else(|| anyhow::anyhow!("the scanner study stopped"))?;
    for f in &res.failed {
        eprintln!("{f}");
    }
    print!("{}", res.table());
    if let Some(o) = json {
        crate::fsutil::write_atomic(o, serde_json::to_string_pretty(&res.to_json())?.as_bytes())?;
    }
    Ok(())
}

fn run_robust(a: &Args) -> Result<()> {
    use lrfcal::study::robust::{self, RobustConfig};
    let cfg = RobustConfig {
        rig: a.rig.0,
        trials: a.trials,
        views: a.views,
        seed: a.seed,
        plant: a.plant,
        options: lrfcal::Options::default(),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .context("cannot start the worker threads")?;
    let t0 = std::time::Instant::now();
    let never = std::sync::atomic::AtomicBool::new(false);
    let (sum, trials) = crate::ui::counted(cfg.trials, "study robust", |done| {
        pool.install(|| robust::run_until(&cfg, &never, done))
    })
    .context("the robust study stopped")?;
    print!("{}", sum.table());
    println!(
        "{} trials in {:.1} s on {} threads",
        trials.len(),
        t0.elapsed().as_secs_f64(),
        pool.current_num_threads()
    );
    if let Some(dir) = &a.output {
        let j = serde_json::json!({ "summary": sum, "trials": trials });
        crate::fsutil::write_atomic(
            &dir.join("robust.json"),
            serde_json::to_string_pretty(&j)?.as_bytes(),
        )?;
        println!("wrote {}", dir.join("robust.json").display());
    }
    Ok(())
}

/// The study configuration of the arguments.
pub fn config(a: &Args, kind: Kind) -> StudyConfig {
    let kind = match kind {
        Kind::Noise => StudyKind::Noise,
        Kind::Views => StudyKind::Views,
        Kind::RangeNoise | Kind::Robust => StudyKind::RangeNoise,
    };
    let mut c = StudyConfig::new(kind);
    c.trials = a.trials;
    c.seed = a.seed;
    c.views = a.views;
    c.scenario = a.scenario.0;
    c.poses = a.poses.0;
    c.center = a.center.0;
    c.estimators = match a.model {
        ModelArg::Division => vec![Estimator::Ml, Estimator::Paper, Estimator::Linear],
        ModelArg::Brown => vec![Estimator::Brown],
        ModelArg::Both => vec![
            Estimator::Ml,
            Estimator::Paper,
            Estimator::Linear,
            Estimator::Brown,
        ],
    };
    if let Some(l) = &a.levels {
        c.levels = l.clone();
    }
    c
}

pub fn run(a: Args) -> Result<()> {
    if let Some(kind) = a.lrf.and_then(Lrf::scanner) {
        anyhow::ensure!(
            a.kind.is_none(),
            "--lrf {}: the scanner study has no KIND (noise, views, ... are the single beam's)",
            a.lrf.map_or("", |l| l.name())
        );
        let json = a.output.as_ref().map(|d| d.join("scan-study.json"));
        return run_scanner(kind, a.views, a.trials, &a.scan, json.as_deref());
    }
    let Some(kind) = a.kind else {
        anyhow::bail!("give the study KIND (noise, views, range-noise, robust) or --lrf 2d|3d");
    };
    if matches!(kind, Kind::Robust) {
        return run_robust(&a);
    }
    let cfg = config(&a, kind);
    let dir = a
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("study-{}", cfg.kind.name())));
    let n_jobs = (cfg.trials * cfg.levels.len()) as u64;
    let bar = crate::ui::progress(n_jobs as usize, &format!("study {}", cfg.kind.name()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .context("cannot start the worker threads")?;
    let t0 = std::time::Instant::now();
    let res = pool.install(|| study::run_study(&cfg, &|| bar.inc()))?;
    let dt = t0.elapsed().as_secs_f64();
    bar.finish();
    let name = cfg.kind.name();
    let md = study::report::markdown(&res);
    crate::fsutil::write_atomic(
        &dir.join("summary.csv"),
        study::report::summary_csv(&res).as_bytes(),
    )?;
    crate::fsutil::write_atomic(
        &dir.join("trials.csv"),
        study::report::trials_csv(&res).as_bytes(),
    )?;
    crate::fsutil::write_atomic(&dir.join(format!("{name}.md")), md.as_bytes())?;
    let svg = study::plot::figure_svg(&res)?;
    crate::fsutil::write_atomic(&dir.join(format!("{name}.svg")), svg.as_bytes())?;
    println!("{md}");
    println!(
        "{} trials x {} estimators + bound in {:.1} s on {} threads; outputs in {}",
        res.trials.len(),
        cfg.estimators.len(),
        dt,
        pool.current_num_threads(),
        dir.display()
    );
    Ok(())
}
