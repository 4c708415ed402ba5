//! `simulate` and `study` of the bindings: their options (the Python keywords) and the runs.

use super::*;
use lrfcal::calib::CenterMode;

/// Options of `simulate`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct SimFlags {
    pub scenario: String,
    pub views: usize,
    /// px; `None`: 0.5, or 0.3 for a scanner (the CLI's defaults).
    pub corner_noise: Option<f64>,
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
    /// `"1d"`, `"2d"` or `"3d"`.
    #[serde(default = "one_d")]
    pub lrf: String,
    /// The simulated scanner of `lrf="2d"|"3d"`.
    #[serde(default)]
    pub scanner: ScannerSim,
}

fn one_d() -> String {
    "1d".into()
}

/// The CLI's `simulate_cmd::ScannerSim`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields, default)]
pub struct ScannerSim {
    /// Scan range noise (mm).
    pub scan_noise: f64,
    /// Angular step (deg).
    pub step_deg: Option<f64>,
    /// `"vlp16"`, `"os1-64"`, `"line360"`; `None`: a 270-degree 2-D scanner or a 16-beam LiDAR.
    pub model: Option<String>,
    /// A cluttered room instead of an empty one.
    pub clutter: bool,
    /// Every board vertical (the degenerate set of a horizontal 2-D scanner).
    pub vertical_boards: bool,
}

impl Default for ScannerSim {
    fn default() -> Self {
        ScannerSim {
            scan_noise: 10.0,
            step_deg: None,
            model: None,
            clutter: false,
            vertical_boards: false,
        }
    }
}

/// The scanner rig of the keywords: the library's [`lrfcal::settings::ScannerSpec`] (as the
/// CLI's `simulate --lrf 2d|3d`), a model of the other kind a usage error.
fn scanner_rig(kind: lrfcal::lrf::LrfKind, f: &ScannerSim) -> Res<lrfcal::lrf::sim::LrfRig> {
    use lrfcal::settings::{Invalid, ScannerModel, ScannerSpec};
    let model = f
        .model
        .as_deref()
        .map(|m| choice("scanner", m, &ScannerModel::ALL))
        .transpose()?;
    ScannerSpec {
        model,
        step_deg: f.step_deg,
        clutter: f.clutter,
        vertical_boards: f.vertical_boards,
        ..ScannerSpec::of_kind(kind, f.scan_noise)
    }
    .rig()
    .map_err(|e| match e {
        Invalid::Mismatch(_) => usage(format!("scanner does not match lrf: {e}")),
        e => bad(e.to_string()),
    })
}

/// `simulate --lrf 2d|3d`: (observations JSON with the scan points in the views, truth JSON);
/// with `output`, the CLI's files (observations.json, scans/NAME.csv|xyz, truth.json).
fn simulate_scanner(f: &SimFlags, kind: lrfcal::lrf::LrfKind) -> Res<(Option<String>, String)> {
    if f.render {
        return Err(usage(
            "render=True is for lrf=\"1d\" (scanners are simulated as scans)",
        ));
    }
    let rig = scanner_rig(kind, &f.scanner)?;
    let (obs, truth) = rig
        .simulate(f.views, f.corner_noise.unwrap_or(0.3), f.seed)
        .ok_or_else(|| bad("could not place the boards"))?;
    let t = to_json(&truth);
    if let Some(out) = &f.output {
        let mut files = obs.clone();
        for (path, bytes) in lrfcal::export::take_scan_files(&mut files, kind) {
            write(&out.join(path), &bytes)?;
        }
        write(&out.join("observations.json"), to_json(&files).as_bytes())?;
        write(&out.join("truth.json"), t.as_bytes())?;
    }
    Ok((Some(to_json(&obs)), t))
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
    let kind = choice(
        "lrf",
        &f.lrf,
        &[
            ("1d", None),
            ("2d", Some(lrfcal::lrf::LrfKind::TwoD)),
            ("3d", Some(lrfcal::lrf::LrfKind::ThreeD)),
        ],
    )?;
    if f.views < 1 || f.views > 10_000 {
        return Err(bad(format!(
            "views={} must be between 1 and 10000",
            f.views
        )));
    }
    if let Some(v) = f.corner_noise.filter(|v| !(v.is_finite() && *v >= 0.0)) {
        return Err(bad(format!(
            "corner_noise={v} must be a non-negative number"
        )));
    }
    if let Some(kind) = kind {
        return simulate_scanner(f, kind);
    }
    let corner_noise = f.corner_noise.unwrap_or(0.5);
    let scenario = choice("scenario", &f.scenario, &SCENARIO)?;
    for (n, v) in [("spot_noise", f.spot_noise), ("range_noise", f.range_noise)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(bad(format!("{n}={v} must be a non-negative number")));
        }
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
            Noise::new(corner_noise, f.spot_noise, f.range_noise),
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

/// Options of `study("robust")` and `study(lrf="2d"|"3d")` (the CLI's `study robust` and
/// `study --lrf 2d|3d`).
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct OtherStudyFlags {
    /// `"robust"` or `"scanner"`.
    pub kind: String,
    pub lrf: String,
    pub trials: usize,
    pub seed: u64,
    pub views: usize,
    /// `study robust`: `table2`, `table4`, `wide`, `altimeter`.
    pub rig: String,
    /// `study robust`: plant 10-20 % range outliers 20-300 mm off and as many spots 5-30 px off.
    pub plant: bool,
    /// Scanner study: corner noise (px), scan noise (mm), step (deg), residual `range|isotropic`.
    pub corner_noise: f64,
    pub scan_noise: f64,
    pub step_deg: Option<f64>,
    pub noise: String,
    pub output: Option<PathBuf>,
}

impl OtherStudyFlags {
    pub fn from_json(text: &str) -> Res<Self> {
        parse_json("study options", text)
    }
}

/// `lrfcal study robust` / `lrfcal study --lrf 2d|3d`: (the JSON the CLI writes, its table).
/// With `output`, the CLI's file (`robust.json` / `scan-study.json`) is written there.
pub fn study_other(
    f: &OtherStudyFlags,
    stop: &std::sync::atomic::AtomicBool,
) -> Res<Option<(String, String)>> {
    if f.trials < 1 || f.views < 3 {
        return Err(bad(format!(
            "trials={} and views={} must be >= 1 and >= 3",
            f.trials, f.views
        )));
    }
    let (json, table, file) = match f.kind.as_str() {
        "robust" => {
            use lrfcal::study::robust::{self, RobustConfig, RobustRig};
            let rigs = [
                ("table2", RobustRig::Table2),
                ("table4", RobustRig::Table4),
                ("wide", RobustRig::Wide),
                ("altimeter", RobustRig::Altimeter),
            ];
            let cfg = RobustConfig {
                rig: choice("rig", &f.rig, &rigs)?,
                trials: f.trials,
                views: f.views,
                seed: f.seed,
                plant: f.plant,
                options: lrfcal::Options::default(),
            };
            let Some((sum, trials)) = robust::run_until(&cfg, stop, &|| {}) else {
                return Ok(None);
            };
            let j = serde_json::json!({ "summary": sum, "trials": trials });
            (j, sum.table(), "robust.json")
        }
        "scanner" => {
            use lrfcal::lrf::problem::NoiseModel;
            use lrfcal::lrf::LrfKind;
            let cfg = lrfcal::study::scan::ScanStudyConfig {
                kind: choice(
                    "lrf",
                    &f.lrf,
                    &[("2d", LrfKind::TwoD), ("3d", LrfKind::ThreeD)],
                )?,
                views: f.views,
                trials: f.trials,
                corner_noise_px: f.corner_noise,
                scan_noise_mm: f.scan_noise,
                step_deg: f.step_deg,
                noise: choice(
                    "noise",
                    &f.noise,
                    &[
                        ("range", NoiseModel::Range),
                        ("isotropic", NoiseModel::Isotropic),
                    ],
                )?,
                diag: false,
            };
            let Some(res) = lrfcal::study::scan::run_until(&cfg, stop, &|| {})
                .map_err(|e| bad(e.to_string()))?
            else {
                return Ok(None);
            };
            let mut j = res.to_json();
            j["failed"] = serde_json::json!(res.failed);
            (j, res.table(), "scan-study.json")
        }
        k => return Err(usage(format!("study kind '{k}' unknown"))),
    };
    let text = to_json(&json);
    if let Some(dir) = &f.output {
        write(&dir.join(file), text.as_bytes())?;
    }
    Ok(Some((text, table)))
}
