//! `lrfcal study robust`: does the robust estimation keep good data? Over simulated sets of one
//! rig, with default options (every noise level unknown, estimated from the data): the share of
//! good ranges and spots set aside, the share of planted outliers caught, and the mean error per
//! parameter group over the mean error the Cramer-Rao bound predicts (clean data, true noise).

use crate::calib::{cramer_rao, Options};
use crate::refine::model::{I_DIR, I_FU, I_O, I_U0};
use crate::sim::{quantise_ranges, Noise, Rig};
use crate::study::stats::BoundMoments;
use nalgebra::{Matrix2, Matrix3};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The rigs of issue 13.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RobustRig {
    /// Paper Table 2, beam visible, 0.5 px, 1 mm.
    Table2,
    /// The paper's real system (Table 4) simulated, beam visible, 0.5 px, 1 mm.
    Table4,
    /// 640x480 wide-angle (f 330 px, l1 -1.6e-6), beam invisible, 0.5-2.7 m, 0.5 px, 1 mm.
    Wide,
    /// The wide-angle camera, beam invisible, 0.3-4.5 m, 15 mm range noise, 1 cm quantisation.
    Altimeter,
}

impl RobustRig {
    /// Every rig, in the order of the study table.
    pub const ALL: [Self; 4] = [Self::Table2, Self::Table4, Self::Wide, Self::Altimeter];

    /// The rig's name as the CLI spells it (`table2`, `table4`, `wide`, `altimeter`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Table2 => "table2",
            Self::Table4 => "table4",
            Self::Wide => "wide",
            Self::Altimeter => "altimeter",
        }
    }

    /// The rig of a name ([`RobustRig::name`], case-insensitive); `None` for any other.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|r| r.name().eq_ignore_ascii_case(name.trim()))
    }

    /// Rig, noise, invisible beam, range quantum (mm).
    pub fn setup(self) -> (Rig, Noise, bool, f64) {
        match self {
            Self::Table2 => (Rig::table2(), Noise::new(0.5, 0.5, 1.0), false, 0.0),
            Self::Table4 => (Rig::table4(), Noise::new(0.5, 0.5, 1.0), false, 0.0),
            Self::Wide => (Rig::wide_invisible(), Noise::new(0.5, 0.5, 1.0), true, 0.0),
            Self::Altimeter => (Rig::altimeter(), Noise::new(0.5, 0.5, 15.0), true, 10.0),
        }
    }
}

/// Settings of a robust study.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RobustConfig {
    /// The simulated rig.
    pub rig: RobustRig,
    /// Number of simulated sets.
    pub trials: usize,
    /// Views per set.
    pub views: usize,
    /// Base seed ([`crate::study::trial_seed`] derives each trial's).
    pub seed: u64,
    /// Plant outliers: 10-20 % of the ranges 20-300 mm off, as many spots 5-30 px off.
    pub plant: bool,
    /// Calibration options of every trial (the defaults: every noise level unknown).
    pub options: Options,
}

/// Baarda's minimal detectable bias of one datum, in units of its prediction std: the
/// two-sided 0.1 % critical value 3.29 plus 0.84 for 80 % power.
pub const MDB_FACTOR: f64 = 4.13;

/// Parameter groups compared with the bound.
pub const GROUPS: [&str; 4] = [
    "origin (mm)",
    "direction (deg)",
    "focal (px)",
    "principal (px)",
];

/// One trial.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RobustTrial {
    /// The trial's simulation seed.
    pub seed: u64,
    /// Calibrated, with finite errors and bound.
    pub ok: bool,
    /// Why not (the calibration's error, or the simulation failed).
    pub error: Option<String>,
    /// Good (not planted) ranges in the set.
    pub good_ranges: usize,
    /// Of them, set aside by the calibration.
    pub good_ranges_dropped: usize,
    /// Good spots in the set (visible beam only).
    pub good_spots: usize,
    /// Of them, set aside.
    pub good_spots_dropped: usize,
    /// Planted outliers (ranges and spots).
    pub planted: usize,
    /// Of them, set aside (caught).
    pub planted_caught: usize,
    /// Planted outliers that cannot be tested (redundancy below
    /// [`crate::refine::robust::MIN_DATUM_REDUNDANCY`] or no noise reference): kept, neither
    /// caught nor missed.
    #[serde(default)]
    pub planted_untestable: usize,
    /// Good ranges / spots that cannot be tested (kept).
    #[serde(default)]
    pub good_untestable: usize,
    /// Planted range offsets beyond Baarda's minimal detectable bias ([`MDB_FACTOR`] times the
    /// range's prediction std from all other data, at the truth with the true noise:
    /// [`crate::calib::range_prediction_std`]), and how many of them were caught.
    #[serde(default)]
    pub planted_ranges_detectable: usize,
    /// Of the detectable planted ranges, how many were caught.
    #[serde(default)]
    pub planted_ranges_detectable_caught: usize,
    /// Planted ranges, and how many were caught (all offsets).
    #[serde(default)]
    pub planted_ranges: usize,
    /// Planted ranges caught (all offsets).
    #[serde(default)]
    pub planted_ranges_caught: usize,
    /// Per planted range: (offset / its prediction std, caught).
    #[serde(default)]
    pub planted_range_sizes: Vec<(f64, bool)>,
    /// Errors per group ([`GROUPS`]).
    pub errors: [f64; 4],
    /// The bound's mean error per group.
    pub bound: [f64; 4],
    /// Estimated range noise (mm).
    pub range_sigma_mm: Option<f64>,
    /// `--range-model auto` chose a range scale.
    pub range_scale_chosen: bool,
    /// The free distortion centre fell back to the tied one (the bound keeps it free).
    #[serde(default)]
    pub centre_tied: bool,
}

/// Summary over the trials.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RobustSummary {
    /// The study's settings.
    pub config: RobustConfig,
    /// Trials that calibrated ([`RobustTrial::ok`]).
    pub trials_ok: usize,
    /// The error of every trial that did not.
    pub failures: Vec<String>,
    /// Good ranges set aside, % of the good ranges (trials ok).
    pub good_ranges_dropped_pct: f64,
    /// Good spots set aside, %.
    pub good_spots_dropped_pct: f64,
    /// Planted outliers (ranges and spots) caught, % (`None`: nothing planted).
    pub planted_caught_pct: Option<f64>,
    /// Planted outliers caught among those that can be tested.
    #[serde(default)]
    pub planted_caught_testable_pct: Option<f64>,
    /// Planted outliers that could not be tested (kept).
    #[serde(default)]
    pub planted_untestable: usize,
    /// Good data that could not be tested (kept).
    #[serde(default)]
    pub good_untestable: usize,
    /// Planted ranges caught: all, and those beyond the minimal detectable bias (count, %).
    #[serde(default)]
    pub planted_ranges_caught_pct: Option<f64>,
    /// Planted ranges beyond the minimal detectable bias (count).
    #[serde(default)]
    pub planted_ranges_detectable: usize,
    /// Of them, caught (%).
    #[serde(default)]
    pub planted_ranges_detectable_caught_pct: Option<f64>,
    /// Planted ranges in all (count).
    #[serde(default)]
    pub planted_ranges: usize,
    /// Mean error / mean bound per group.
    pub ratio: [f64; 4],
    /// Mean error per group ([`GROUPS`]).
    pub mean_error: [f64; 4],
    /// Mean of the bound's mean error per group.
    pub mean_bound: [f64; 4],
    /// Mean estimated range noise (mm).
    pub mean_range_sigma_mm: f64,
    /// Trials in which `--range-model auto` chose a range scale, %.
    pub scale_chosen_pct: f64,
}

fn angle_deg(a: &nalgebra::Vector3<f64>, b: &nalgebra::Vector3<f64>) -> f64 {
    a.normalize()
        .dot(&b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// One simulated set of a study: the observations (with outliers planted when `cfg.plant`),
/// the clean observations, the truth and which ranges / spots were planted.
pub struct PlantedSet {
    /// The observations as calibrated (outliers planted).
    pub obs: crate::obs::Observations,
    /// The same before planting.
    pub clean: crate::obs::Observations,
    /// The simulation's truth.
    pub truth: crate::sim::Truth,
    /// Per view: its range was planted.
    pub bad_range: Vec<bool>,
    /// Per view: its spot was planted.
    pub bad_spot: Vec<bool>,
}

/// Simulate the set of trial seed `seed` ([`crate::study::trial_seed`]) and plant outliers.
pub fn planted_set(cfg: &RobustConfig, seed: u64) -> Option<PlantedSet> {
    let (rig, noise, invisible, quantum) = cfg.rig.setup();
    let (mut obs, truth) = rig.simulate(cfg.views, noise, seed, invisible)?;
    quantise_ranges(&mut obs, quantum);
    let clean = obs.clone();
    let n = obs.views.len();
    let mut bad_range = vec![false; n];
    let mut bad_spot = vec![false; n];
    if cfg.plant {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
        let k = ((rng.random_range(0.10..=0.20) * n as f64).round() as usize).max(1);
        let mut idx: Vec<usize> = (0..n).collect();
        for j in 0..k {
            let t = rng.random_range(j..n);
            idx.swap(j, t);
            let i = idx[j];
            let off =
                rng.random_range(20.0..=300.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            if let Some(r) = obs.views[i].range_mm.as_mut() {
                *r = (*r + off).max(1.0);
                bad_range[i] = true;
            }
        }
        if !invisible {
            for _ in 0..k {
                let i = rng.random_range(0..n);
                let (d, a) = (
                    rng.random_range(5.0..=30.0),
                    rng.random_range(0.0..std::f64::consts::TAU),
                );
                if let Some(p) = obs.views[i].laser_px.as_mut() {
                    let q = [p[0] + d * a.cos(), p[1] + d * a.sin()];
                    let [w, h] = obs.image_size;
                    if q[0] > 0.0 && q[1] > 0.0 && q[0] < w as f64 - 1.0 && q[1] < h as f64 - 1.0 {
                        *p = q;
                        bad_spot[i] = true;
                    }
                }
            }
        }
    }
    Some(PlantedSet {
        obs,
        clean,
        truth,
        bad_range,
        bad_spot,
    })
}

/// One trial of the study.
pub fn run_trial(cfg: &RobustConfig, trial: usize) -> RobustTrial {
    run_trial_on(cfg, trial, false)
}

/// [`run_trial`]; `oracle`: calibrate the clean set with the data that would be planted left
/// out (a perfect rejection), against the bound of the whole clean set, to tell what the
/// planted data's information costs from what the rejection costs.
pub fn run_trial_on(cfg: &RobustConfig, trial: usize, oracle: bool) -> RobustTrial {
    let seed = crate::study::trial_seed(cfg.seed, cfg.rig as usize, trial);
    let mut rec = RobustTrial {
        seed,
        ..Default::default()
    };
    let (_, noise, invisible, quantum) = cfg.rig.setup();
    let Some(PlantedSet {
        obs,
        clean,
        truth,
        bad_range,
        bad_spot,
    }) = planted_set(cfg, seed)
    else {
        rec.error = Some("simulation failed".into());
        return rec;
    };
    let obs = if oracle {
        let mut o = clean.clone();
        for (i, v) in o.views.iter_mut().enumerate() {
            if bad_range[i] {
                v.range_mm = None;
            }
            if bad_spot[i] {
                v.laser_px = None;
                v.laser_px_cov = None;
            }
        }
        o
    } else {
        obs
    };
    // the bound: clean data, true noise (range noise with the quantisation's q^2 / 12)
    let eff = Noise::new(
        noise.corner_px,
        noise.spot_px,
        (noise.range_mm.powi(2) + quantum * quantum / 12.0).sqrt(),
    );
    let bopts = Options {
        range_model_auto: false,
        ..cfg.options.clone()
    };
    if let Some((_, cov)) = cramer_rao(&clean, &truth, &eff, &bopts) {
        let o = Matrix3::from_fn(|i, j| cov[(I_O + i, I_O + j)]);
        let d = Matrix2::from_fn(|i, j| cov[(I_DIR + i, I_DIR + j)]);
        let pp = Matrix2::from_fn(|i, j| cov[(I_U0 + i, I_U0 + j)]);
        let f = 0.5 * (cov[(I_FU, I_FU)] + cov[(I_FU + 1, I_FU + 1)]);
        rec.bound = [
            BoundMoments::mat3(&o, 1.0).mean_norm,
            BoundMoments::mat2(&d, 180.0 / std::f64::consts::PI).mean_norm,
            BoundMoments::scalar(f, 1.0).mean_norm,
            BoundMoments::mat2(&pp, 1.0).mean_norm,
        ];
    }
    let pred_sd = if cfg.plant {
        crate::calib::range_prediction_std(&clean, &truth, &eff, &bopts)
    } else {
        Vec::new()
    };
    let cal = match crate::calibrate(&obs, &cfg.options) {
        Ok(c) => c,
        Err(e) => {
            rec.error = Some(e.to_string());
            return rec;
        }
    };
    let Some(beam) = cal.beam() else {
        rec.error = Some("no beam".into());
        return rec;
    };
    // a datum is testable when its final test says so (a view dropped whole counts as tested)
    let testable = |t: &Option<crate::refine::robust::DatumTest>, used_view: bool| {
        !used_view || t.as_ref().is_some_and(|t| t.testable)
    };
    for (i, v) in cal.views.iter().enumerate() {
        let has_range = obs.views[i].range_mm.is_some();
        let has_spot = obs.views[i].laser_px.is_some() && !invisible;
        if has_range {
            let ok = testable(&v.range_test, v.used);
            if bad_range[i] {
                rec.planted += 1;
                rec.planted_caught += usize::from(!v.range_used);
                rec.planted_ranges += 1;
                rec.planted_ranges_caught += usize::from(!v.range_used);
                let off = (obs.views[i].range_mm.unwrap_or(f64::NAN)
                    - clean.views[i].range_mm.unwrap_or(f64::NAN))
                .abs();
                let z = pred_sd
                    .get(i)
                    .copied()
                    .flatten()
                    .map_or(f64::NAN, |sd| off / sd);
                rec.planted_range_sizes.push((z, !v.range_used));
                if z > MDB_FACTOR {
                    rec.planted_ranges_detectable += 1;
                    rec.planted_ranges_detectable_caught += usize::from(!v.range_used);
                }
                rec.planted_untestable += usize::from(!ok && v.range_used);
            } else {
                rec.good_ranges += 1;
                rec.good_ranges_dropped += usize::from(!v.range_used);
                rec.good_untestable += usize::from(!ok);
            }
        }
        if has_spot {
            let ok = testable(&v.spot_test, v.used);
            if bad_spot[i] {
                rec.planted += 1;
                rec.planted_caught += usize::from(!v.spot_used);
                rec.planted_untestable += usize::from(!ok && v.spot_used);
            } else {
                rec.good_spots += 1;
                rec.good_spots_dropped += usize::from(!v.spot_used);
                rec.good_untestable += usize::from(!ok);
            }
        }
    }
    let cam = cal.camera();
    let k = cam.intrinsics;
    let kt = truth.camera.intrinsics;
    rec.errors = [
        (beam.origin - truth.beam.origin).norm(),
        angle_deg(&beam.direction, &truth.beam.direction),
        ((k.fu - kt.fu).powi(2) + (k.fv - kt.fv).powi(2)).sqrt() / 2f64.sqrt(),
        ((k.u0 - kt.u0).powi(2) + (k.v0 - kt.v0).powi(2)).sqrt(),
    ];
    rec.range_sigma_mm = cal
        .metrics
        .noise
        .as_ref()
        .and_then(|n| n.range_mm.as_ref())
        .map(|l| l.value);
    rec.range_scale_chosen = cal
        .laser
        .as_ref()
        .is_some_and(|l| l.range_model != crate::calib::RangeModel::None);
    rec.centre_tied = cal.warnings.iter().any(|w| {
        w.kind == crate::error::WarningKind::Fallback && w.message.contains("centre tied")
    });
    rec.ok = rec.errors.iter().chain(&rec.bound).all(|x| x.is_finite());
    rec
}

/// Run every trial (in parallel on the current rayon pool) and summarise.
pub fn run(cfg: &RobustConfig) -> (RobustSummary, Vec<RobustTrial>) {
    run_with(cfg, false)
}

/// [`run`] with the trials of [`run_trial_on`] (`oracle`: the planted data left out).
pub fn run_with(cfg: &RobustConfig, oracle: bool) -> (RobustSummary, Vec<RobustTrial>) {
    let trials = (0..cfg.trials)
        .into_par_iter()
        .map(|t| run_trial_on(cfg, t, oracle))
        .collect();
    summarize(cfg, trials)
}

/// [`run`] that starts no further trial once `stop` is set (`None`: stopped), for callers that
/// interrupt a long study (the Python package's Ctrl-C), calling `done` after each trial (a
/// progress bar).
pub fn run_until(
    cfg: &RobustConfig,
    stop: &std::sync::atomic::AtomicBool,
    done: &(dyn Fn() + Sync),
) -> Option<(RobustSummary, Vec<RobustTrial>)> {
    use std::sync::atomic::Ordering;
    let trials: Vec<Option<RobustTrial>> = (0..cfg.trials)
        .into_par_iter()
        .map(|t| {
            let r = (!stop.load(Ordering::Relaxed)).then(|| run_trial(cfg, t));
            done();
            r
        })
        .collect();
    let trials: Option<Vec<RobustTrial>> = trials.into_iter().collect();
    Some(summarize(cfg, trials?))
}

/// The summary over the trials.
fn summarize(cfg: &RobustConfig, trials: Vec<RobustTrial>) -> (RobustSummary, Vec<RobustTrial>) {
    let ok: Vec<&RobustTrial> = trials.iter().filter(|t| t.ok).collect();
    let sum = |f: &dyn Fn(&RobustTrial) -> usize| ok.iter().map(|t| f(t)).sum::<usize>() as f64;
    let pct = |a: f64, b: f64| if b > 0.0 { 100.0 * a / b } else { 0.0 };
    let m = ok.len().max(1) as f64;
    let mut mean_error = [0.0; 4];
    let mut mean_bound = [0.0; 4];
    for t in &ok {
        for g in 0..4 {
            mean_error[g] += t.errors[g] / m;
            mean_bound[g] += t.bound[g] / m;
        }
    }
    let planted = sum(&|t| t.planted);
    let sig: Vec<f64> = ok.iter().filter_map(|t| t.range_sigma_mm).collect();
    let summary = RobustSummary {
        config: cfg.clone(),
        trials_ok: ok.len(),
        failures: trials.iter().filter_map(|t| t.error.clone()).collect(),
        good_ranges_dropped_pct: pct(sum(&|t| t.good_ranges_dropped), sum(&|t| t.good_ranges)),
        good_spots_dropped_pct: pct(sum(&|t| t.good_spots_dropped), sum(&|t| t.good_spots)),
        planted_caught_pct: (planted > 0.0).then(|| pct(sum(&|t| t.planted_caught), planted)),
        planted_caught_testable_pct: (planted - sum(&|t| t.planted_untestable) > 0.0).then(|| {
            pct(
                sum(&|t| t.planted_caught),
                planted - sum(&|t| t.planted_untestable),
            )
        }),
        planted_untestable: sum(&|t| t.planted_untestable) as usize,
        good_untestable: sum(&|t| t.good_untestable) as usize,
        planted_ranges_caught_pct: (sum(&|t| t.planted_ranges) > 0.0).then(|| {
            pct(
                sum(&|t| t.planted_ranges_caught),
                sum(&|t| t.planted_ranges),
            )
        }),
        planted_ranges_detectable: sum(&|t| t.planted_ranges_detectable) as usize,
        planted_ranges: sum(&|t| t.planted_ranges) as usize,
        planted_ranges_detectable_caught_pct: (sum(&|t| t.planted_ranges_detectable) > 0.0).then(
            || {
                pct(
                    sum(&|t| t.planted_ranges_detectable_caught),
                    sum(&|t| t.planted_ranges_detectable),
                )
            },
        ),
        ratio: [0, 1, 2, 3].map(|g| mean_error[g] / mean_bound[g]),
        mean_error,
        mean_bound,
        mean_range_sigma_mm: sig.iter().sum::<f64>() / sig.len().max(1) as f64,
        scale_chosen_pct: pct(
            ok.iter().filter(|t| t.range_scale_chosen).count() as f64,
            ok.len() as f64,
        ),
    };
    (summary, trials)
}

impl RobustSummary {
    /// Plain-text table.
    pub fn table(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "robust study: rig {:?}, {} views, {} trials ({} ok), seed {}, outliers {}\n",
            c.rig,
            c.views,
            c.trials,
            self.trials_ok,
            c.seed,
            if c.plant { "planted" } else { "none planted" }
        );
        s += &format!(
            "good ranges set aside: {:.2} %   good spots set aside: {:.2} %\n",
            self.good_ranges_dropped_pct, self.good_spots_dropped_pct
        );
        if let Some(p) = self.planted_caught_pct {
            s += &format!(
                "planted outliers caught: {p:.1} % of all; {} % of the testable ({} untestable, kept)\n",
                self.planted_caught_testable_pct
                    .map_or("-".to_string(), |x| format!("{x:.1}")),
                self.planted_untestable
            );
        }
        if let Some(p) = self.planted_ranges_caught_pct {
            s += &format!(
                "planted ranges caught: {p:.1} % of all {}; {} % of the {} beyond the minimal detectable bias ({MDB_FACTOR} x the range's prediction std at the truth; the {} below it cannot be caught at the rate by any test)\n",
                self.planted_ranges,
                self.planted_ranges_detectable_caught_pct
                    .map_or("-".to_string(), |x| format!("{x:.1}")),
                self.planted_ranges_detectable,
                self.planted_ranges.saturating_sub(self.planted_ranges_detectable)
            );
        }
        s += &format!(
            "good data untestable (redundancy < {}, or no noise reference; kept): {}\n",
            crate::refine::robust::MIN_DATUM_REDUNDANCY,
            self.good_untestable
        );
        s += &format!(
            "estimated range noise: mean {:.2} mm; range scale chosen in {:.0} % of trials\n",
            self.mean_range_sigma_mm, self.scale_chosen_pct
        );
        s += &format!(
            "{:<18} {:>12} {:>12} {:>8}\n",
            "group", "mean error", "bound", "ratio"
        );
        for (g, name) in GROUPS.iter().enumerate() {
            s += &format!(
                "{:<18} {:>12.4} {:>12.4} {:>8.2}\n",
                name, self.mean_error[g], self.mean_bound[g], self.ratio[g]
            );
        }
        if !self.failures.is_empty() {
            s += &format!(
                "{} trials failed, e.g.: {}\n",
                self.failures.len(),
                self.failures[0]
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The conditional bootstrap's pool: a wide-rig set with two gross ranges planted (the
    /// `study robust` wide rig, trial 9, which the default options catch) keeps every view, drops
    /// exactly the two ranges the full fit set aside, keeps every other range, and its resamples
    /// run without outlier rejection.
    #[test]
    fn the_conditional_pool_keeps_the_full_fits_decisions() {
        let Some(rig) = RobustRig::from_name("wide") else {
            panic!("rig wide");
        };
        let opts = Options::default();
        let cfg = RobustConfig {
            rig,
            trials: 1,
            views: 12,
            seed: 1,
            plant: true,
            options: opts.clone(),
        };
        let Some(set) = planted_set(&cfg, crate::study::trial_seed(1, rig as usize, 9)) else {
            panic!("simulated set");
        };
        let base = match crate::calibrate(&set.obs, &opts) {
            Ok(c) => c,
            Err(e) => panic!("calibrate: {e}"),
        };
        let (pool, ropts) = crate::validate::conditioned(&set.obs, &base, &opts);
        assert!(!ropts.reject_outliers && opts.reject_outliers);
        assert_eq!(pool.views.len(), set.obs.views.len());
        let dropped: Vec<usize> = (0..pool.views.len())
            .filter(|&i| set.obs.views[i].range_mm.is_some() && pool.views[i].range_mm.is_none())
            .collect();
        let planted: Vec<usize> = (0..pool.views.len())
            .filter(|&i| set.bad_range[i])
            .collect();
        assert_eq!(dropped, planted);
        assert_eq!(planted.len(), 2);
    }

    /// The oracle trial calibrates the clean set without the planted data: on the wide rig's
    /// trial 9 (two gross ranges planted) it has nothing planted to catch and the 10 other
    /// ranges, all good, against the same bound as the ordinary trial.
    #[test]
    fn the_oracle_trial_leaves_exactly_the_planted_data_out() {
        let cfg = RobustConfig {
            rig: RobustRig::Wide,
            trials: 1,
            views: 12,
            seed: 1,
            plant: true,
            options: Options::default(),
        };
        let plain = run_trial_on(&cfg, 9, false);
        let oracle = run_trial_on(&cfg, 9, true);
        assert_eq!(plain.planted_ranges, 2);
        assert_eq!(oracle.planted_ranges, 0);
        assert_eq!(oracle.good_ranges, plain.good_ranges);
        assert_eq!(oracle.good_ranges, 10);
        assert!(oracle.ok);
        assert_eq!(oracle.bound, plain.bound);
    }

    #[test]
    fn every_rig_is_found_by_its_name_and_nothing_else_is() {
        for r in RobustRig::ALL {
            assert_eq!(RobustRig::from_name(r.name()), Some(r));
            assert_eq!(RobustRig::from_name(&r.name().to_uppercase()), Some(r));
        }
        assert_eq!(RobustRig::from_name("table3"), None);
        assert_eq!(RobustRig::from_name(""), None);
    }
}
