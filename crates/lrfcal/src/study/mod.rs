//! Monte Carlo studies of the paper's section 5.1 (Figures 4-6) against the Cramer-Rao bound.
//!
//! A study is a list of points (a noise level, a number of views or a range noise); at each point
//! `trials` independent rigs are simulated ([`crate::sim::Rig::simulate`]: new random board poses
//! and noise per trial) and calibrated by each [`Estimator`]: our maximum-likelihood estimate, the
//! paper's cost (eq. 33, gamma = 5), the linear stages alone (section 4) and optionally the Brown
//! model ("Zhang's method" of Table 4). Each trial also gets the Cramer-Rao bound at its true
//! parameters ([`crate::calib::cramer_rao`]): the covariance of an efficient estimator.
//! The errors are those of eq. 36 (relative focal and principal point errors in %, beam origin
//! error E_t in mm, beam direction error E_R in degrees) plus E_dr (eq. 35) and E_rp (eq. 37).
//! See [`stats`] for the efficiency ratios and their intervals.
//!
//! Determinism: trial `(point p, trial t)` is simulated from the seed `mix(seed, p, t)`, never from
//! thread order; trials run in parallel (rayon) and are collected in index order, so a result is
//! identical whatever the number of threads.

#[cfg(feature = "report")]
pub mod plot;
pub mod report;
pub mod robust;
pub mod scan;
pub mod stats;

use crate::calib::{cramer_rao, CenterMode, CostKind, ModelOptions, Options};
use crate::camera::{Distortion, ModelKind};
use crate::metrics::truth_errors;
use crate::refine::model::{I_DIR, I_FU, I_FV, I_O, I_U0, I_V0};
use crate::sim::{Noise, Rig, Scenario};
use nalgebra::{Matrix2, Matrix3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use stats::{column_stats, mean_and_sd, BoundMoments, ColumnStats};

/// Study errors (invalid configuration; failed trials are counted, not errors).
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A configuration value out of its range (the message names it).
    #[error("invalid study configuration: {0}")]
    Config(String),
    /// Writing a plot failed.
    #[error("plot failed: {0}")]
    Plot(String),
    /// Every trial of a study failed.
    #[error("no trial succeeded ({0})")]
    NoTrial(String),
}

/// Which of the paper's simulation studies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StudyKind {
    /// Figure 4: corner and spot noise 0.1 to 1.5 px, 12 views, 1 mm range noise.
    Noise,
    /// Figure 5: 3 to 15 views at 0.5 px, 1 mm.
    Views,
    /// Figure 6: range noise 1 to 15 mm at 0.5 px, 12 views.
    RangeNoise,
}

impl StudyKind {
    /// The kind's spelling (`noise`, `views`, `range-noise`), as in the CLI and the result file.
    pub fn name(self) -> &'static str {
        match self {
            StudyKind::Noise => "noise",
            StudyKind::Views => "views",
            StudyKind::RangeNoise => "range-noise",
        }
    }
    /// The paper's figure.
    pub fn figure(self) -> u32 {
        match self {
            StudyKind::Noise => 4,
            StudyKind::Views => 5,
            StudyKind::RangeNoise => 6,
        }
    }
    /// Label of the varied quantity.
    pub fn x_label(self) -> &'static str {
        match self {
            StudyKind::Noise => "corner / spot noise (px)",
            StudyKind::Views => "number of views",
            StudyKind::RangeNoise => "range noise (mm)",
        }
    }
    /// The default levels: 8 noise levels, 13 view counts, 8 range noise levels.
    pub fn default_levels(self) -> Vec<f64> {
        match self {
            StudyKind::Noise => vec![0.1, 0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5],
            StudyKind::Views => (3..=15).map(f64::from).collect(),
            StudyKind::RangeNoise => vec![1.0, 3.0, 5.0, 7.0, 9.0, 11.0, 13.0, 15.0],
        }
    }
}

/// How boards are placed (a variant of the scenario's pose distribution).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PoseSet {
    /// The scenario's own distribution (Table 2: spot at 250-650 mm, tilt up to 45 deg).
    #[default]
    Default,
    /// Tilt up to 70 deg.
    Tilted,
    /// Nearer boards (Table 2: 150-400 mm), filling more of the image.
    Near,
    /// Both.
    NearTilted,
    /// A deep range span (Table 2: 150-1500 mm, the span of the paper's real experiment).
    Deep,
}

impl PoseSet {
    /// The pose set's spelling (`default`, `tilted`, `near`, `near-tilted`, `deep`).
    pub fn name(self) -> &'static str {
        match self {
            PoseSet::Default => "default",
            PoseSet::Tilted => "tilted",
            PoseSet::Near => "near",
            PoseSet::NearTilted => "near-tilted",
            PoseSet::Deep => "deep",
        }
    }
}

/// The estimators compared at each trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimator {
    /// Maximum likelihood (residuals weighted by their noise), the default of `calibrate`.
    Ml,
    /// The paper's cost, eq. 33 with gamma = 5.
    Paper,
    /// The linear stages alone (section 4), no refinement.
    Linear,
    /// Brown model fit on the same data ("Zhang's method" of Table 4), ML cost. Mis-specified
    /// for division-model data: no bound.
    Brown,
}

impl Estimator {
    /// The estimator's spelling in the result file (`ml`, `paper`, `linear`, `brown`).
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Ml => "ml",
            Estimator::Paper => "paper",
            Estimator::Linear => "linear",
            Estimator::Brown => "brown",
        }
    }
    /// The estimator's label in tables and plots.
    pub fn label(self) -> &'static str {
        match self {
            Estimator::Ml => "ML (ours)",
            Estimator::Paper => "paper cost (gamma 5)",
            Estimator::Linear => "linear stages",
            Estimator::Brown => "Brown model (ML)",
        }
    }
    /// Whether the Cramer-Rao bound of the simulated model applies.
    pub fn has_bound(self) -> bool {
        !matches!(self, Estimator::Brown)
    }
}

/// The error columns of eq. 36, in display units.
pub const COLUMNS: [&str; 6] = ["E_fu", "E_fv", "E_u0", "E_v0", "E_t", "E_R"];
/// Units of [`COLUMNS`].
pub const UNITS: [&str; 6] = ["%", "%", "%", "%", "mm", "deg"];

/// A study's configuration. [`StudyConfig::new`] gives the paper's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyConfig {
    /// What is varied (noise, view count or range noise).
    pub kind: StudyKind,
    /// Simulated rig (camera, board, beam).
    pub scenario: Scenario,
    /// Board pose distribution.
    pub poses: PoseSet,
    /// Distortion centre free (default) or tied to the principal point. With `Tied` the simulated
    /// lens has its centre at the principal point (so the tied model is the true one) and the
    /// bound is the tied model's.
    pub center: CenterMode,
    /// Estimators run on each trial's data.
    pub estimators: Vec<Estimator>,
    /// Trials per point (seeds from [`StudyConfig::seed`]).
    pub trials: usize,
    /// Base seed of the trials.
    pub seed: u64,
    /// The varied quantity's values (px, views or mm).
    pub levels: Vec<f64>,
    /// Views per trial when not varied.
    pub views: usize,
    /// Corner and spot noise (px) when not varied.
    pub pixel_noise: f64,
    /// Range noise (mm) when not varied.
    pub range_noise: f64,
}

impl StudyConfig {
    /// The paper's study: Table-2 rig, 100 trials, ML + paper cost + linear stages.
    pub fn new(kind: StudyKind) -> Self {
        Self {
            kind,
            scenario: Scenario::Table2,
            poses: PoseSet::Default,
            center: CenterMode::Free,
            estimators: vec![Estimator::Ml, Estimator::Paper, Estimator::Linear],
            trials: 100,
            seed: 1,
            levels: kind.default_levels(),
            views: 12,
            pixel_noise: 0.5,
            range_noise: 1.0,
        }
    }

    /// The simulated rig: the scenario with the pose variant (and centre) applied.
    pub fn rig(&self) -> Rig {
        let mut r = Rig::scenario(self.scenario);
        let [lo, hi] = r.range_span;
        match self.poses {
            PoseSet::Default => {}
            PoseSet::Tilted => r.max_tilt_deg = 70.0,
            PoseSet::Near => r.range_span = [0.6 * lo, 0.6 * hi],
            PoseSet::NearTilted => {
                r.range_span = [0.6 * lo, 0.6 * hi];
                r.max_tilt_deg = 70.0;
            }
            PoseSet::Deep => r.range_span = [0.6 * lo, hi * 1500.0 / 650.0],
        }
        if self.center == CenterMode::Tied {
            if let Distortion::Division(d) = &mut r.camera.distortion {
                d.center = [r.camera.intrinsics.u0, r.camera.intrinsics.v0];
            }
        }
        r
    }

    /// The study's points, in order.
    pub fn points(&self) -> Vec<StudyPoint> {
        self.levels
            .iter()
            .enumerate()
            .map(|(index, &x)| {
                let (views, px, mm) = match self.kind {
                    StudyKind::Noise => (self.views, x, self.range_noise),
                    StudyKind::Views => (x.round() as usize, self.pixel_noise, self.range_noise),
                    StudyKind::RangeNoise => (self.views, self.pixel_noise, x),
                };
                StudyPoint {
                    index,
                    x,
                    views,
                    noise: Noise::new(px, px, mm),
                }
            })
            .collect()
    }

    fn validate(&self) -> Result<(), StudyError> {
        let bad = |m: String| Err(StudyError::Config(m));
        if self.trials == 0 {
            return bad("--trials must be at least 1".into());
        }
        if self.levels.is_empty() {
            return bad("no levels to study".into());
        }
        if self.estimators.is_empty() {
            return bad("no estimator selected".into());
        }
        for p in self.points() {
            if p.views < 3 {
                return bad(format!(
                    "{} views at level {}: the camera needs at least 3",
                    p.views, p.x
                ));
            }
            let n = p.noise;
            let ok = |v: f64| v.is_finite() && v > 0.0;
            if !(ok(n.corner_px) && ok(n.range_mm)) {
                return bad(format!(
                    "noise must be positive and finite (level {}: {} px, {} mm)",
                    p.x, n.corner_px, n.range_mm
                ));
            }
        }
        Ok(())
    }

    /// Calibration options of an estimator at a point.
    pub fn options(&self, e: Estimator, p: &StudyPoint) -> Options {
        let model = ModelOptions {
            center: self.center,
            ..Default::default()
        };
        let base = Options {
            model,
            sigma_range_mm: p.noise.range_mm,
            ..Default::default()
        };
        match e {
            Estimator::Ml => base,
            Estimator::Paper => Options {
                cost: CostKind::Paper,
                gamma: 5.0,
                ..base
            },
            Estimator::Linear => Options {
                linear_only: true,
                ..base
            },
            Estimator::Brown => Options {
                model: ModelOptions {
                    kind: ModelKind::Brown,
                    center: CenterMode::Free,
                    ..Default::default()
                },
                ..base
            },
        }
    }
}

/// One point of a study.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct StudyPoint {
    /// Index of the point in the study.
    pub index: usize,
    /// The varied value.
    pub x: f64,
    /// Views per trial at this point.
    pub views: usize,
    /// Noise levels at this point.
    pub noise: Noise,
}

/// Errors of one estimate against the truth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialErrors {
    /// [`COLUMNS`] in [`UNITS`]: |error| (eq. 36).
    pub abs: [f64; 6],
    /// Signed errors fu, fv, u0, v0 (px) and origin x, y, z (mm).
    pub signed: [f64; 7],
    /// E_dr (eq. 35), px.
    pub e_dr: f64,
    /// E_rp (eq. 37), px.
    pub e_rp: f64,
}

/// The bound at one trial's true parameters, per column.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialBound {
    /// Moments of the bound of each table column (the six reported parameters).
    pub cols: [BoundMoments; 6],
}

/// One trial: errors per estimator (in [`StudyConfig::estimators`] order; `None` = failed) and
/// the bound.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Index of the point ([`StudyPoint::index`]).
    pub point: usize,
    /// Trial index within the point.
    pub trial: usize,
    /// Seed of this trial's data.
    pub seed: u64,
    /// Errors of each estimator (in [`StudyConfig::estimators`] order; `None`: it failed).
    pub errors: Vec<Option<TrialErrors>>,
    /// The bound at the trial's true parameters (`None`: not computable).
    pub bound: Option<TrialBound>,
}

/// Summary of one estimator at one point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EstimatorSummary {
    /// The estimator summarised.
    pub estimator: Estimator,
    /// Trials where it succeeded.
    pub n_ok: usize,
    /// Trials where it failed.
    pub n_failed: usize,
    /// Per [`COLUMNS`]; ratios are NaN where the bound does not apply.
    pub cols: [ColumnStats; 6],
    /// Mean and spread of E_dr (px).
    pub e_dr: [f64; 2],
    /// Mean and spread of E_rp (px).
    pub e_rp: [f64; 2],
}

/// Summary of one point.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PointSummary {
    /// The point.
    pub point: StudyPoint,
    /// The bound over all trials of the point: RMS (`bound_rms`) and mean error (`bound_mean`)
    /// of an efficient estimator, per column (other fields unused).
    pub bound: [ColumnStats; 6],
    /// Statistics of each estimator at this point.
    pub estimators: Vec<EstimatorSummary>,
}

/// A study's result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StudyResult {
    /// The configuration the study ran.
    pub config: StudyConfig,
    /// Every trial's errors and bound.
    pub trials: Vec<TrialRecord>,
    /// Summaries per point.
    pub points: Vec<PointSummary>,
}

/// SplitMix64 finaliser.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The simulation seed of trial `trial` of point `point`.
pub fn trial_seed(seed: u64, point: usize, trial: usize) -> u64 {
    mix64(mix64(mix64(seed) ^ point as u64) ^ (trial as u64).wrapping_mul(0x2545_f491_4f6c_dd1d))
}

/// Run one trial (public for tests and benches).
pub fn run_trial(cfg: &StudyConfig, rig: &Rig, p: &StudyPoint, trial: usize) -> TrialRecord {
    let seed = trial_seed(cfg.seed, p.index, trial);
    let mut rec = TrialRecord {
        point: p.index,
        trial,
        seed,
        errors: vec![None; cfg.estimators.len()],
        bound: None,
    };
    let Some((obs, truth)) = rig.simulate(p.views, p.noise, seed, false) else {
        return rec;
    };
    let k = truth.camera.intrinsics;
    let pct = [100.0 / k.fu, 100.0 / k.fv, 100.0 / k.u0, 100.0 / k.v0];
    for (slot, &e) in rec.errors.iter_mut().zip(&cfg.estimators) {
        let opts = cfg.options(e, p);
        let Ok(cal) = crate::calibrate(&obs, &opts) else {
            continue;
        };
        let Some(beam) = cal.beam() else { continue };
        let cam = cal.camera();
        let te = truth_errors(&cam, &beam, &truth.camera, &truth.beam);
        let c = cam.intrinsics;
        let d_o = beam.origin - truth.beam.origin;
        let v = TrialErrors {
            abs: [te.e_fu, te.e_fv, te.e_u0, te.e_v0, te.e_t, te.e_r],
            signed: [
                c.fu - k.fu,
                c.fv - k.fv,
                c.u0 - k.u0,
                c.v0 - k.v0,
                d_o.x,
                d_o.y,
                d_o.z,
            ],
            e_dr: cal.metrics.e_dr,
            e_rp: cal.metrics.e_rp,
        };
        if v.abs.iter().all(|x| x.is_finite()) {
            *slot = Some(v);
        }
    }
    let bopts = cfg.options(Estimator::Ml, p);
    if let Some((_, cov)) = cramer_rao(&obs, &truth, &p.noise, &bopts) {
        let o = Matrix3::from_fn(|i, j| cov[(I_O + i, I_O + j)]);
        let d = Matrix2::from_fn(|i, j| cov[(I_DIR + i, I_DIR + j)]);
        let cols = [
            BoundMoments::scalar(cov[(I_FU, I_FU)], pct[0]),
            BoundMoments::scalar(cov[(I_FV, I_FV)], pct[1]),
            BoundMoments::scalar(cov[(I_U0, I_U0)], pct[2]),
            BoundMoments::scalar(cov[(I_V0, I_V0)], pct[3]),
            BoundMoments::mat3(&o, 1.0),
            BoundMoments::mat2(&d, 180.0 / std::f64::consts::PI),
        ];
        if cols
            .iter()
            .all(|c| c.trace.is_finite() && c.mean_norm.is_finite())
        {
            rec.bound = Some(TrialBound { cols });
        }
    }
    rec
}

/// Run a study: all trials in parallel on the current rayon pool, `progress` called once per
/// finished trial (from any thread).
pub fn run_study(
    cfg: &StudyConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<StudyResult, StudyError> {
    cfg.validate()?;
    let rig = cfg.rig();
    let points = cfg.points();
    let jobs: Vec<(usize, usize)> = (0..points.len())
        .flat_map(|p| (0..cfg.trials).map(move |t| (p, t)))
        .collect();
    let trials: Vec<TrialRecord> = jobs
        .par_iter()
        .map(|&(p, t)| {
            let r = run_trial(cfg, &rig, &points[p], t);
            progress();
            r
        })
        .collect();
    let summaries = points.iter().map(|p| summarize(cfg, p, &trials)).collect();
    Ok(StudyResult {
        config: cfg.clone(),
        trials,
        points: summaries,
    })
}

/// The statistics of one study point over its trials (public for callers that run the
/// trials themselves, such as the Python binding, which checks for Ctrl-C between them).
pub fn summarize(cfg: &StudyConfig, p: &StudyPoint, trials: &[TrialRecord]) -> PointSummary {
    let mine: Vec<&TrialRecord> = trials.iter().filter(|t| t.point == p.index).collect();
    let bound = std::array::from_fn(|c| {
        let b: Vec<BoundMoments> = mine
            .iter()
            .filter_map(|t| t.bound.map(|b| b.cols[c]))
            .collect();
        let zero = vec![0.0; b.len()];
        column_stats(&zero, Some(&b))
    });
    let estimators = cfg
        .estimators
        .iter()
        .enumerate()
        .map(|(k, &e)| {
            // trials where this estimator succeeded (and, for the ratios, the bound exists)
            let ok: Vec<(&TrialErrors, Option<&TrialBound>)> = mine
                .iter()
                .filter_map(|t| t.errors[k].as_ref().map(|v| (v, t.bound.as_ref())))
                .collect();
            // with a bound: the statistics over the trials that have both (a bound failure is
            // not expected at all: the simulated poses are in general position)
            let rated: Vec<(&TrialErrors, &TrialBound)> = if e.has_bound() {
                ok.iter().filter_map(|(v, b)| b.map(|b| (*v, b))).collect()
            } else {
                vec![]
            };
            let cols = std::array::from_fn(|c| {
                if e.has_bound() {
                    let abs: Vec<f64> = rated.iter().map(|(v, _)| v.abs[c]).collect();
                    let b: Vec<BoundMoments> = rated.iter().map(|(_, b)| b.cols[c]).collect();
                    column_stats(&abs, Some(&b))
                } else {
                    let abs: Vec<f64> = ok.iter().map(|(v, _)| v.abs[c]).collect();
                    column_stats(&abs, None)
                }
            });
            let (m_dr, s_dr) = mean_and_sd(&ok.iter().map(|(v, _)| v.e_dr).collect::<Vec<_>>());
            let (m_rp, s_rp) = mean_and_sd(&ok.iter().map(|(v, _)| v.e_rp).collect::<Vec<_>>());
            EstimatorSummary {
                estimator: e,
                n_ok: ok.len(),
                n_failed: mine.len() - ok.len(),
                cols,
                e_dr: [m_dr, s_dr],
                e_rp: [m_rp, s_rp],
            }
        })
        .collect();
    PointSummary {
        point: *p,
        bound,
        estimators,
    }
}
