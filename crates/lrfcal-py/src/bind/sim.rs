//! `simulate` and `study` of the bindings: their options (the Python keywords) and the runs.

use super::*;

/// Options of `simulate`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct SimFlags {
    pub scenario: String,
    pub views: usize,
    pub corner_noise: f64,
    pub spot_noise: f64,
    pub range_noise: f64,
    pub seed: u64,
    pub invisible: bool,
    pub output: Option<PathBuf>,
    pub render: bool,
    pub blur: f64,
    pub image_noise: f64,
    pub vignetting: f64,
    pub spot_sigma: f64,
    pub spot_peak: f64,
}

impl SimFlags {
    pub fn from_json(text: &str) -> Res<Self> {
        parse_json("simulation options", text)
    }
}

const SCENARIO: [(&str, lrfcal::sim::Scenario); 3] = [
    ("table2", lrfcal::sim::Scenario::Table2),
    ("wide-angle", lrfcal::sim::Scenario::WideAngle),
    ("tilted-beam", lrfcal::sim::Scenario::TiltedBeam),
];

/// `lrfcal simulate`: (observations JSON, truth JSON); with `render`, the dataset folder is
/// written to `output` and the observations are `None`.
pub fn simulate(f: &SimFlags) -> Res<(Option<String>, String)> {
    use lrfcal::sim::render::{render_dataset, DatasetOptions, RenderOptions, SpotStyle};
    use lrfcal::sim::{Noise, Rig};
    let scenario = choice("scenario", &f.scenario, &SCENARIO)?;
    for (n, v) in [
        ("corner_noise", f.corner_noise),
        ("spot_noise", f.spot_noise),
        ("range_noise", f.range_noise),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(bad(format!("{n}={v} must be a non-negative number")));
        }
    }
    if f.views < 1 || f.views > 10_000 {
        return Err(bad(format!(
            "views={} must be between 1 and 10000",
            f.views
        )));
    }
    let rig = Rig::scenario(scenario);
    if f.render {
        let Some(out) = &f.output else {
            return Err(usage(
                "render=True writes a dataset folder: give output=PATH",
            ));
        };
        for (n, v) in [
            ("blur", f.blur),
            ("image_noise", f.image_noise),
            ("vignetting", f.vignetting),
            ("spot_sigma", f.spot_sigma),
            ("spot_peak", f.spot_peak),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(format!("{n}={v} must be a non-negative number")));
            }
        }
        let render = RenderOptions {
            blur_px: f.blur,
            noise_sigma: f.image_noise,
            vignetting: f.vignetting,
            spot: (!f.invisible).then_some(SpotStyle {
                sigma_mm: f.spot_sigma,
                peak: f.spot_peak,
                ..SpotStyle::default()
            }),
            ..RenderOptions::default()
        };
        let opts = DatasetOptions {
            render,
            range_noise_mm: f.range_noise,
        };
        let truth = render_dataset(&rig, f.views, &opts, f.seed, out)
            .map_err(|e| bad(format!("rendering into {}: {e}", out.display())))?;
        return Ok((None, to_json(&truth)));
    }
    let (obs, truth) = rig
        .simulate(
            f.views,
            Noise::new(f.corner_noise, f.spot_noise, f.range_noise),
            f.seed,
            f.invisible,
        )
        .ok_or_else(|| bad("could not place the boards for this scenario"))?;
    let (o, t) = (to_json(&obs), to_json(&truth));
    if let Some(out) = &f.output {
        write(&out.join("observations.json"), o.as_bytes())?;
        write(&out.join("truth.json"), t.as_bytes())?;
    }
    Ok((Some(o), t))
}

/// Options of `study`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct StudyFlags {
    pub kind: String,
    pub trials: usize,
    pub seed: u64,
    pub scenario: String,
    pub poses: String,
    pub center: String,
    pub model: String,
    pub levels: Option<Vec<f64>>,
    pub views: usize,
    pub output: Option<PathBuf>,
}

impl StudyFlags {
    pub fn from_json(text: &str) -> Res<Self> {
        parse_json("study options", text)
    }
}

/// The study configuration (the CLI's `study_cmd::config`), validated by the library.
pub fn study_config(f: &StudyFlags) -> Res<lrfcal::study::StudyConfig> {
    use lrfcal::study::{Estimator as E, PoseSet as P, StudyConfig, StudyKind as K};
    let kind = choice(
        "kind",
        &f.kind,
        &[
            ("noise", K::Noise),
            ("views", K::Views),
            ("range-noise", K::RangeNoise),
        ],
    )?;
    let mut c = StudyConfig::new(kind);
    c.trials = f.trials;
    c.seed = f.seed;
    c.views = f.views;
    c.scenario = choice("scenario", &f.scenario, &SCENARIO)?;
    c.poses = choice(
        "poses",
        &f.poses,
        &[
            ("default", P::Default),
            ("tilted", P::Tilted),
            ("near", P::Near),
            ("near-tilted", P::NearTilted),
            ("deep", P::Deep),
        ],
    )?;
    c.center = choice(
        "center",
        &f.center,
        &[("free", CenterMode::Free), ("tied", CenterMode::Tied)],
    )?;
    c.estimators = choice(
        "model",
        &f.model,
        &[("division", 0u8), ("brown", 1), ("both", 2)],
    )
    .map(|m| match m {
        0 => vec![E::Ml, E::Paper, E::Linear],
        1 => vec![E::Brown],
        _ => vec![E::Ml, E::Paper, E::Linear, E::Brown],
    })?;
    if let Some(l) = &f.levels {
        c.levels = l.clone();
    }
    Ok(c)
}

/// Trials a study runs.
pub fn study_jobs(c: &lrfcal::study::StudyConfig) -> usize {
    c.trials * c.levels.len()
}

/// Run a study as `lrfcal study` does (`lrfcal::study::run_study`: the same trials in the same
/// order, the same summaries), except that `stop` is checked before every trial: once it is set
/// no trial starts and `Ok(None)` is returned after the running ones end (Ctrl-C). The library's
/// `run_study` offers only an after-trial callback, and unwinding out of it does not stop rayon
/// from starting the pending trials (measured: 400+ trials ran on after the unwind), so the loop
/// and its summary (`summarize`, `validate`: private in the library) are repeated here; the
/// parity test `test_study_equals_cli` compares every output file with the CLI's.
/// Returns the result JSON and the markdown table; writes the CLI's files when `output` is set.
pub fn study(
    c: &lrfcal::study::StudyConfig,
    output: Option<&Path>,
    stop: &std::sync::atomic::AtomicBool,
) -> Res<Option<(String, String)>> {
    use lrfcal::study::{self, run_trial, StudyResult, TrialRecord};
    use rayon::prelude::*;
    use std::sync::atomic::Ordering;
    validate_study(c)?;
    let rig = c.rig();
    let points = c.points();
    let jobs: Vec<(usize, usize)> = (0..points.len())
        .flat_map(|p| (0..c.trials).map(move |t| (p, t)))
        .collect();
    let done: Vec<Option<TrialRecord>> = jobs
        .par_iter()
        .map(|&(p, t)| (!stop.load(Ordering::Relaxed)).then(|| run_trial(c, &rig, &points[p], t)))
        .collect();
    if stop.load(Ordering::Relaxed) {
        return Ok(None);
    }
    let trials: Vec<TrialRecord> = done.into_iter().flatten().collect();
    let summaries = points
        .iter()
        .map(|p| lrfcal::study::summarize(c, p, &trials))
        .collect();
    let res = StudyResult {
        config: c.clone(),
        trials,
        points: summaries,
    };
    let md = study::report::markdown(&res);
    if let Some(dir) = output {
        let name = c.kind.name();
        write(
            &dir.join("summary.csv"),
            study::report::summary_csv(&res).as_bytes(),
        )?;
        write(
            &dir.join("trials.csv"),
            study::report::trials_csv(&res).as_bytes(),
        )?;
        write(&dir.join(format!("{name}.md")), md.as_bytes())?;
        let svg = study::plot::figure_svg(&res).map_err(|e| bad(e.to_string()))?;
        write(&dir.join(format!("{name}.svg")), svg.as_bytes())?;
    }
    Ok(Some((to_json(&res), md)))
}

/// `StudyConfig::validate` (private in the library), same checks and messages.
fn validate_study(c: &lrfcal::study::StudyConfig) -> Res<()> {
    let fail = |m: String| Err(bad(format!("invalid study configuration: {m}")));
    if c.trials == 0 {
        return fail("trials must be at least 1".into());
    }
    if c.levels.is_empty() {
        return fail("no levels to study".into());
    }
    if c.estimators.is_empty() {
        return fail("no estimator selected".into());
    }
    for p in c.points() {
        if p.views < 3 {
            return fail(format!(
                "{} views at level {}: the camera needs at least 3",
                p.views, p.x
            ));
        }
        let n = p.noise;
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !(ok(n.corner_px) && ok(n.range_mm)) {
            return fail(format!(
                "noise must be positive and finite (level {}: {} px, {} mm)",
                p.x, n.corner_px, n.range_mm
            ));
        }
    }
    Ok(())
}
