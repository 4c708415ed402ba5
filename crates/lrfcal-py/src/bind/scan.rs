//! 2-D / 3-D scanners and the bootstrap from Python: the CLI's `calibrate --lrf 2d|3d`
//! (`calibrate_cmd::run_scanner`, `flags::ScanFlags::options`, `input::with_scans`) and
//! `calibrate --bootstrap N`, with the CLI's checks and messages.

use super::*;
use lrfcal::lrf::{LrfCalibration, LrfKind, LrfOptions};
use lrfcal::settings::{scans_present, BootSettings, ScanSettings};

/// The scanner keywords of `calibrate` (the CLI's `ScanFlags`): where the scans are and their
/// unit, and the library's [`ScanSettings`] (checked by [`ScanSettings::options`]).
#[derive(Deserialize, Clone, Debug, Default)]
#[serde(default)]
pub struct ScanFlags {
    /// Folder holding `scans/` (default: the dataset, or the observation file's folder).
    pub scans: Option<PathBuf>,
    /// `"mm"` or `"m"` (default: board.toml's `scan_unit`, else guessed per file).
    pub scan_unit: Option<String>,
    /// Noise, board hints, board size, fixed camera.
    #[serde(flatten)]
    pub settings: ScanSettings,
}

/// `bootstrap=N` (0: off), its seed and oversampling: the library's [`BootSettings`].
pub type BootFlags = BootSettings;

/// Does this run calibrate a scanner? `lrf` when it names one, else (`auto`) whether there are
/// scans: `scans` given, a `scans/` folder in the dataset or beside the observation file, or
/// scan points in the observation dict (the CLI's `calibrate_cmd::scanning`).
pub fn scanning(input: &Input, flags: &CalFlags) -> Res<Option<Option<LrfKind>>> {
    let kind = choice(
        "lrf",
        &flags.lrf,
        &[
            ("auto", None),
            ("1d", Some(None)),
            ("2d", Some(Some(LrfKind::TwoD))),
            ("3d", Some(Some(LrfKind::ThreeD))),
        ],
    )?;
    Ok(match kind {
        Some(None) => None,
        Some(k) => Some(k),
        None => {
            let found = match input {
                Input::Dataset(d) => scans_present(Some(d), None, flags.scan.scans.as_deref()),
                Input::File(p) => scans_present(None, Some(p), flags.scan.scans.as_deref()),
                Input::Json(v) => {
                    flags.scan.scans.is_some()
                        || v.get("views").and_then(|v| v.as_array()).is_some_and(|vs| {
                            vs.iter().any(|v| {
                                v.get("scan_points")
                                    .and_then(|s| s.as_array())
                                    .is_some_and(|s| !s.is_empty())
                            })
                        })
                }
            };
            found.then_some(None)
        }
    })
}

/// The scanner options of the keywords (the CLI's `ScanFlags::options`).
pub fn scanner_options(flags: &CalFlags, kind: Option<LrfKind>) -> Res<LrfOptions> {
    flags
        .scan
        .settings
        .options(flags.options()?, kind)
        .map_err(|e| bad(e.to_string()))
}

fn unit(flags: &ScanFlags) -> Res<Option<lrfcal::lrf::io::Unit>> {
    use lrfcal::lrf::io::Unit;
    flags
        .scan_unit
        .as_deref()
        .map(|u| choice("scan_unit", u, &[("mm", Unit::Mm), ("m", Unit::M)]))
        .transpose()
}

/// The observations with their scan points (the CLI's `input::with_scans`); the loading
/// warnings (a scan that could not be read, named by file) go to `notes`.
fn observations(input: &Input, s: &ScanFlags, notes: &mut Vec<String>) -> Res<Observations> {
    let unit = unit(s)?;
    let attach = |mut obs: Observations, beside: Option<&Path>, notes: &mut Vec<String>| {
        if obs.views.iter().all(|v| v.scan_points.is_empty()) {
            let dir = s
                .scans
                .clone()
                .or_else(|| beside.map(Path::to_path_buf))
                .unwrap_or_default();
            let rep = lrfcal::lrf::dataset::attach_scans(&mut obs, &dir, unit);
            notes.extend(rep.warnings.iter().map(|w| w.to_string()));
        }
        obs
    };
    Ok(match input {
        Input::Json(v) => attach(observations_from_value(v.clone())?, None, notes),
        Input::File(p) => attach(read_observations(p)?, p.parent(), notes),
        Input::Dataset(d) => {
            let (obs, w) = lrfcal::lrf::dataset::load(d, unit)
                .map_err(|e| bad(format!("cannot load dataset {}: {e}", d.display())))?;
            notes.extend(w.iter().map(|w| w.to_string()));
            obs
        }
    })
}

/// A scanner calibration and what came with it.
pub struct ScanCalibrated {
    pub cal: LrfCalibration,
    pub obs: Observations,
    pub notes: Vec<String>,
    /// The CLI's `*.bootstrap.json` of `--bootstrap N`.
    pub bootstrap: Option<lrfcal::validate::BootstrapReport>,
}

/// `lrfcal calibrate --lrf 2d|3d` without its printing (the range-model table and the
/// bootstrap table go to `notes`).
pub fn calibrate_scans(
    input: &Input,
    flags: &CalFlags,
    kind: Option<LrfKind>,
) -> Res<ScanCalibrated> {
    let mut opts = scanner_options(flags, kind)?;
    let boot = flags.bootstrap.options().map_err(|e| bad(e.to_string()))?;
    let mut notes = Vec::new();
    let obs = observations(input, &flags.scan, &mut notes)?;
    let cal = if flags.range_model == "auto" {
        let (cal, sel) =
            lrfcal::lrf::range_model::calibrate_scans_with_range_selection(&obs, &opts)
                .map_err(|e| lib("calibration failed", e))?;
        notes.push(sel.table());
        opts.camera.range_model = sel.chosen;
        cal
    } else {
        lrfcal::lrf::calibrate_scans(&obs, &opts).map_err(|e| lib("calibration failed", e))?
    };
    let bootstrap = match boot {
        Some(b) => {
            let rep = lrfcal::validate::bootstrap_scans_report(&obs, &opts, &cal, &b, &|| {})
                .map_err(|e| lib("bootstrap failed", e))?;
            notes.push(rep.table());
            Some(rep)
        }
        None => None,
    };
    Ok(ScanCalibrated {
        cal,
        obs,
        notes,
        bootstrap,
    })
}

/// A scanner result file (`Calibration.load` of a `--lrf 2d|3d` result), checked as the CLI's
/// `report_cmd` checks one.
pub fn scan_result_from_json(v: serde_json::Value, name: &str) -> Res<LrfCalibration> {
    serde_json::from_value(v).map_err(|e| {
        bad(format!(
            "{name} is not a complete lrfcal scanner result file (format {}): {e}",
            lrfcal::lrf::FORMAT_VERSION
        ))
    })
}

/// The scanner's HTML report.
pub fn scan_report(cal: &LrfCalibration, obs: Option<&Observations>, path: &Path) -> Res<()> {
    write(path, lrfcal::report::render_lrf_html(cal, obs).as_bytes())
}
