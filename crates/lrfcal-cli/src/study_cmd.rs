//! `lrfcal study noise|views|range-noise`: the paper's Monte Carlo studies (section 5.1, Figures
//! 4-6) with the Cramer-Rao bound beside every curve. Writes `summary.csv`, `trials.csv`,
//! `<study>.md` and `<study>.svg` into the output folder and prints the efficiency table.

use anyhow::{Context, Result};
use lrfcal::calib::CenterMode;
use lrfcal::sim::Scenario;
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
pub enum RigArg {
    /// Paper Table 2, visible beam, 0.5 px, 1 mm.
    Table2,
    /// The paper's real system (Table 4) simulated: 1280x1024, f 1055, 0.3-1.5 m, visible.
    Table4,
    /// 640x480 wide-angle (f 330, l1 -1.6e-6), invisible beam, 0.5-2.7 m, 1 mm.
    Wide,
    /// Wide-angle camera, invisible beam, 0.3-4.5 m, 15 mm noise, 1 cm quantisation.
    Altimeter,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ScenarioArg {
    /// The paper's Table 2 rig.
    Table2,
    /// A 640x480 wide-angle barrel lens (l1 < 0), 8x6 board of 38.7 mm.
    WideAngle,
    /// The Table 2 camera with a beam tilted 5 degrees off the optical axis.
    TiltedBeam,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum PosesArg {
    /// The scenario's pose distribution (Table 2: spot at 250-650 mm, tilt <= 45 deg).
    Default,
    /// Tilt up to 70 deg.
    Tilted,
    /// Ranges scaled by 0.6 (Table 2: 150-390 mm).
    Near,
    /// Both.
    NearTilted,
    /// Ranges from 0.6x the nearest to 2.3x the farthest (Table 2: 150-1500 mm, the span of the
    /// paper's real experiment).
    Deep,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum CenterArg {
    /// Distortion centre estimated (the paper's model).
    Free,
    /// Distortion centre tied to the principal point (the simulated lens is centred on it).
    Tied,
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
    /// Which study.
    #[arg(value_enum)]
    pub kind: Kind,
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
    pub scenario: ScenarioArg,
    #[arg(long, value_enum, default_value = "default")]
    pub poses: PosesArg,
    #[arg(long, value_enum, default_value = "free")]
    pub center: CenterArg,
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
    pub rig: RigArg,
    /// `study robust`: plant 10-20 % range outliers 20-300 mm off and as many spots 5-30 px off.
    #[arg(long)]
    pub plant: bool,
}

fn run_robust(a: &Args) -> Result<()> {
    use lrfcal::study::robust::{self, RobustConfig, RobustRig};
    let cfg = RobustConfig {
        rig: match a.rig {
            RigArg::Table2 => RobustRig::Table2,
            RigArg::Table4 => RobustRig::Table4,
            RigArg::Wide => RobustRig::Wide,
            RigArg::Altimeter => RobustRig::Altimeter,
        },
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
    let (sum, trials) = pool.install(|| robust::run(&cfg));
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
pub fn config(a: &Args) -> StudyConfig {
    let kind = match a.kind {
        Kind::Noise => StudyKind::Noise,
        Kind::Views => StudyKind::Views,
        Kind::RangeNoise | Kind::Robust => StudyKind::RangeNoise,
    };
    let mut c = StudyConfig::new(kind);
    c.trials = a.trials;
    c.seed = a.seed;
    c.views = a.views;
    c.scenario = match a.scenario {
        ScenarioArg::Table2 => Scenario::Table2,
        ScenarioArg::WideAngle => Scenario::WideAngle,
        ScenarioArg::TiltedBeam => Scenario::TiltedBeam,
    };
    c.poses = match a.poses {
        PosesArg::Default => PoseSet::Default,
        PosesArg::Tilted => PoseSet::Tilted,
        PosesArg::Near => PoseSet::Near,
        PosesArg::NearTilted => PoseSet::NearTilted,
        PosesArg::Deep => PoseSet::Deep,
    };
    c.center = match a.center {
        CenterArg::Free => CenterMode::Free,
        CenterArg::Tied => CenterMode::Tied,
    };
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
    if matches!(a.kind, Kind::Robust) {
        return run_robust(&a);
    }
    let cfg = config(&a);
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
