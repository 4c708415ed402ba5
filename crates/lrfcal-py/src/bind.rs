//! The one module that names the `lrfcal` library's API (`lrfcal::calibrate`, `Calibration`,
//! `Options`, the detector, `sim`, `study`, `report`). Everything here is plain Rust (no PyO3):
//! `lib.rs` turns it into Python objects, and a change of the library's API is an edit here.
//!
//! Options arrive as JSON written by the Python layer (`python/lrfcal/__init__.py`) and are mapped
//! to [`lrfcal::Options`] exactly as the CLI's `calibrate_cmd::CalibFlags::options` does, with its
//! checks and messages (the flag named as the Python argument). File reading mirrors the CLI's
//! `fsutil::read_json` and `project_cmd::load_result`, so the messages are the CLI's.

use lrfcal::calib::{LaserMode, RunSettings, FORMAT_VERSION};
use lrfcal::{Calibration, Observations, Options};
use nalgebra::{Vector2, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

mod scan;
mod sim;
pub use scan::{
    calibrate_scans, scan_report, scan_result_from_json, BootFlags, ScanCalibrated, ScanFlags,
};
pub use sim::{
    simulate, study, study_config, study_jobs, study_other, OtherStudyFlags, SimFlags, StudyFlags,
};

/// The CLI's exit classes (its `fsutil::exit_code`): 1 bad input, 2 usage, 3 calibration failed
/// (of which "not determined" is a subclass here).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    BadInput,
    Usage,
    Calibration,
    Undetermined,
}

/// An error with its class and the CLI's message (without the CLI's `error: ` prefix).
#[derive(Debug)]
pub struct Failure {
    pub class: Class,
    pub message: String,
}

pub type Res<T> = std::result::Result<T, Failure>;

fn bad(message: impl Into<String>) -> Failure {
    Failure {
        class: Class::BadInput,
        message: message.into(),
    }
}

fn usage(message: impl Into<String>) -> Failure {
    Failure {
        class: Class::Usage,
        message: message.into(),
    }
}

/// A library error under the CLI's context (`calibration failed: ...`), classed as the CLI's
/// `exit_code` does.
fn lib(context: &str, e: lrfcal::Error) -> Failure {
    let class = match &e {
        lrfcal::Error::Invalid(_) | lrfcal::Error::BadView { .. } => Class::BadInput,
        lrfcal::Error::Undetermined { .. } => Class::Undetermined,
        _ => Class::Calibration,
    };
    Failure {
        class,
        message: format!("{context}: {e}"),
    }
}

/// One of `choices` or a usage error worded like clap's.
fn choice<T: Copy>(arg: &str, value: &str, choices: &[(&str, T)]) -> Res<T> {
    choices
        .iter()
        .find(|(n, _)| *n == value)
        .map(|(_, v)| *v)
        .ok_or_else(|| {
            let names: Vec<&str> = choices.iter().map(|(n, _)| *n).collect();
            usage(format!(
                "invalid value '{value}' for '{arg}' [possible values: {}]",
                names.join(", ")
            ))
        })
}

fn parse_json<'a, T: Deserialize<'a>>(what: &str, text: &'a str) -> Res<T> {
    serde_json::from_str(text).map_err(|e| usage(format!("invalid {what}: {e}")))
}

/// The calibration options of `lrfcal calibrate` (its `CalibFlags`), as the Python keywords.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct CalFlags {
    /// The library's calibration settings, checked by [`RunSettings::options`] (the Python layer
    /// checks the choices first and words them as the CLI's clap does).
    pub settings: RunSettings,
    /// The spot colour of a dataset's detection.
    pub spot_color: String,
    /// The `range_model` keyword: `auto` also selects a scanner's range model by BIC.
    pub range_model: String,
    /// `auto`, `1d`, `2d` or `3d`.
    pub lrf: String,
    /// The scanner keywords (2-D / 3-D only).
    #[serde(default)]
    pub scan: ScanFlags,
    /// `bootstrap=N`: the bootstrap over views beside the formal std.
    #[serde(default)]
    pub bootstrap: BootFlags,
}

const SPOT_COLOR: [(&str, lrfcal::detect::SpotColor); 4] = [
    ("red", lrfcal::detect::SpotColor::Red),
    ("green", lrfcal::detect::SpotColor::Green),
    ("ir", lrfcal::detect::SpotColor::Ir),
    ("auto", lrfcal::detect::SpotColor::Auto),
];

impl CalFlags {
    pub fn from_json(text: &str) -> Res<Self> {
        parse_json("calibration options", text)
    }

    /// [`Options`] of these flags: the CLI's `CalibFlags::options` ([`RunSettings::options`]).
    pub fn options(&self) -> Res<Options> {
        choice("spot_color", &self.spot_color, &SPOT_COLOR)?;
        self.settings.options().map_err(|e| bad(e.to_string()))
    }
}

/// Where the observations come from.
pub enum Input {
    /// Observations as a JSON value (a Python dict in the observation-file format).
    Json(serde_json::Value),
    /// An observation file.
    File(PathBuf),
    /// A dataset folder (board.toml, ranges.csv, images/), detected first.
    Dataset(PathBuf),
}

/// What a calibration returns: the result, the observations it used, the front-end's notes
/// (detection warnings, the laser decision) that the CLI prints on stderr, and the bootstrap
/// (the CLI's `*.bootstrap.json`) when asked for.
pub struct Calibrated {
    pub cal: Calibration,
    pub obs: Observations,
    pub notes: Vec<String>,
    pub bootstrap: Option<lrfcal::validate::BootstrapReport>,
}

/// A calibration of either kind.
pub enum Outcome {
    /// A 1-D beam (or the camera alone).
    Beam(Calibrated),
    /// A 2-D / 3-D scanner.
    Scanner(ScanCalibrated),
}

/// `lrfcal calibrate`: a scanner when `lrf` names one or (`auto`) the input has scans, else the
/// 1-D beam.
pub fn calibrate_any(input: &Input, flags: &CalFlags) -> Res<Outcome> {
    match scan::scanning(input, flags)? {
        Some(kind) => calibrate_scans(input, flags, kind).map(Outcome::Scanner),
        None => calibrate(input, flags).map(Outcome::Beam),
    }
}

/// `lrfcal calibrate` (1-D LRF) without its printing: options, observations, calibration, and
/// with `bootstrap=N` the bootstrap (the CLI's `calibrate_cmd::run`).
pub fn calibrate(input: &Input, flags: &CalFlags) -> Res<Calibrated> {
    let opts = flags.options()?;
    let boot = flags.bootstrap.options().map_err(|e| bad(e.to_string()))?;
    let mut notes = Vec::new();
    let mut routine = Vec::new();
    let obs = match input {
        Input::Json(v) => observations_from_value(v.clone())?,
        Input::File(p) => read_observations(p)?,
        Input::Dataset(d) => {
            let color = choice("spot_color", &flags.spot_color, &SPOT_COLOR)?;
            detect_folder(d, flags.settings.laser, color, &mut notes, &mut routine)?
        }
    };
    let mut cal = lrfcal::calibrate(&obs, &opts).map_err(|e| lib("calibration failed", e))?;
    lrfcal::error::merge_routine(&mut cal.routine, routine);
    let bootstrap = match boot {
        Some(b) => {
            let r = lrfcal::settings::bootstrap_beam(&obs, &opts, &mut cal, &b, &|| {})
                .map_err(|e| lib("bootstrap failed", e))?;
            notes.push(r.table());
            Some(r)
        }
        None => None,
    };
    Ok(Calibrated {
        cal,
        obs,
        notes,
        bootstrap,
    })
}

/// Observations of a JSON value (a Python dict), with the checks of an observation file.
pub fn observations_from_value(v: serde_json::Value) -> Res<Observations> {
    if let Some(n) = v.get("format_version") {
        return Err(bad(format!(
            "observations have format_version {n}, but observations of this lrfcal {} have none: a result, or written by a newer lrfcal (update lrfcal)",
            env!("CARGO_PKG_VERSION")
        )));
    }
    let obs: Observations = serde_json::from_value(v).map_err(|e| {
        bad(format!(
            "observations are not a valid observation dict: {e}"
        ))
    })?;
    obs.check_extent("observations")
        .map_err(|e| bad(e.to_string()))?;
    Ok(obs)
}

/// Read an observation file: the CLI's `fsutil::read_json(path, "observation")`, whose checks
/// are the library's ([`Observations::from_json`]).
pub fn read_observations(path: &Path) -> Res<Observations> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        bad(format!(
            "cannot read observation file {}: {e}",
            path.display()
        ))
    })?;
    Observations::from_json(&text, &path.display().to_string()).map_err(|e| bad(e.to_string()))
}

/// The CLI's `input::detect_folder` ([`lrfcal::detect::folder::detect_folder`]): detect, note
/// the warnings and the laser decision, count the routine warnings, keep the views with a board.
fn detect_folder(
    dir: &Path,
    laser: LaserMode,
    color: lrfcal::detect::SpotColor,
    notes: &mut Vec<String>,
    routine: &mut Vec<lrfcal::error::RoutineNote>,
) -> Res<Observations> {
    let d = lrfcal::detect::folder::detect_folder(dir, laser, color, |_| {})
        .map_err(|e| bad(e.to_string()))?;
    notes.extend(d.warnings.iter().map(|w| w.to_string()));
    notes.extend(d.lines.iter().cloned());
    *routine = lrfcal::error::routine_notes(&d.warnings);
    d.board_views()
        .map(|d| d.obs)
        .map_err(|e| bad(e.to_string()))
}

/// `lrfcal detect DATASET`: every view (with or without a board) and the warnings as text.
pub fn detect_dataset(
    dir: &Path,
    laser: lrfcal::detect::LaserMode,
    color: lrfcal::detect::SpotColor,
    false_alarm: f64,
    retry: bool,
    context: &str,
) -> Res<(Observations, Vec<String>)> {
    use lrfcal::detect::{DetectOptions, SpotParams};
    let ds = lrfcal::io::Dataset::open(dir)
        .map_err(|e| bad(format!("{context} {}: {e}", dir.display())))?;
    if !(false_alarm.is_finite() && false_alarm > 0.0 && false_alarm < 1.0) {
        return Err(bad(format!(
            "false_alarm={false_alarm} must be a rate in (0, 1)"
        )));
    }
    let opts = DetectOptions {
        laser,
        spot: SpotParams {
            color,
            false_alarm,
            ..SpotParams::default()
        },
        retry,
        overlay_dir: None,
        ..DetectOptions::default()
    };
    let (obs, warnings) = lrfcal::detect::detect_dataset(&ds, &opts, |_| {});
    Ok((obs, warnings.into_iter().map(|w| w.to_string()).collect()))
}

/// Options of `detect` / `detect_image`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct DetectFlags {
    pub laser: String,
    pub spot_color: String,
    pub false_alarm: f64,
    pub retry: bool,
}

impl DetectFlags {
    pub fn from_json(text: &str) -> Res<Self> {
        parse_json("detection options", text)
    }
    fn modes(&self) -> Res<(lrfcal::detect::LaserMode, lrfcal::detect::SpotColor)> {
        use lrfcal::detect::LaserMode as L;
        let laser = choice(
            "laser",
            &self.laser,
            &[
                ("auto", L::Auto),
                ("visible", L::Visible),
                ("invisible", L::Invisible),
            ],
        )?;
        Ok((laser, choice("spot_color", &self.spot_color, &SPOT_COLOR)?))
    }
}

/// `lrfcal detect DATASET` as JSON observations (every view kept, as the CLI writes them).
pub fn detect(dir: &Path, flags: &DetectFlags) -> Res<(String, Vec<String>)> {
    let (laser, color) = flags.modes()?;
    let (obs, warnings) = detect_dataset(
        dir,
        laser,
        color,
        flags.false_alarm,
        flags.retry,
        "opening dataset",
    )?;
    if obs.views.iter().all(|v| v.n_corners() == 0) {
        return Err(bad(
            "no board found in any image; check board.toml (cols/rows count INNER corners)",
        ));
    }
    Ok((to_json(&obs), warnings))
}

/// An image handed over from numpy: row-major, `channels` 1 or 3, 8 or 16 bits (native endian).
pub struct RawImage<'a> {
    pub data: &'a [u8],
    pub width: u32,
    pub height: u32,
    pub channels: u32,
    pub bits: u32,
}

/// The RGB8 image the CLI's `io::load_image` would decode from the same pixels (gray copied to
/// the three channels; 16 bits through `image`'s `into_rgb8`, as a 16-bit PNG is).
fn rgb_of(r: &RawImage) -> Res<image::RgbImage> {
    let n = r.width as usize * r.height as usize * r.channels as usize;
    let bytes = n * (r.bits as usize / 8);
    if r.data.len() != bytes {
        return Err(bad(format!(
            "image buffer of {} bytes for a {}x{}x{} {}-bit image (needs {bytes})",
            r.data.len(),
            r.height,
            r.width,
            r.channels,
            r.bits
        )));
    }
    let wrong = || bad("image: pixel buffer of the wrong size");
    let u16s = || -> Vec<u16> {
        r.data
            .chunks_exact(2)
            .map(|c| u16::from_ne_bytes([c[0], c[1]]))
            .collect()
    };
    use image::{DynamicImage, ImageBuffer};
    Ok(match (r.channels, r.bits) {
        (1, 8) => {
            let mut rgb = vec![0u8; 3 * r.data.len()];
            for (o, &v) in rgb.chunks_exact_mut(3).zip(r.data) {
                o.fill(v);
            }
            image::RgbImage::from_raw(r.width, r.height, rgb).ok_or_else(wrong)?
        }
        (3, 8) => {
            image::RgbImage::from_raw(r.width, r.height, r.data.to_vec()).ok_or_else(wrong)?
        }
        (1, 16) => DynamicImage::ImageLuma16(
            ImageBuffer::from_raw(r.width, r.height, u16s()).ok_or_else(wrong)?,
        )
        .into_rgb8(),
        (3, 16) => DynamicImage::ImageRgb16(
            ImageBuffer::from_raw(r.width, r.height, u16s()).ok_or_else(wrong)?,
        )
        .into_rgb8(),
        (c, b) => {
            return Err(bad(format!(
                "image with {c} channels of {b} bits: give HxW or HxWx3 uint8/uint16"
            )))
        }
    })
}

/// Decode an image file as the CLI does (RGB8, row-major).
pub fn read_image(path: &Path) -> Res<(Vec<u8>, u32, u32)> {
    let img = lrfcal::io::load_image(path).map_err(|e| bad(e.to_string()))?;
    let (w, h) = img.dimensions();
    Ok((img.into_raw(), w, h))
}

/// What `detect_image` found (the Python layer makes numpy arrays of it).
pub struct Found {
    /// Row-major board order, `None` when no board was found.
    pub corners: Option<Vec<[f64; 2]>>,
    pub spot: Option<lrfcal::detect::spot::Spot>,
    /// Why no board was found.
    pub error: Option<String>,
    pub attempt: &'static str,
    pub refined_by: &'static str,
    pub unrefined: usize,
    pub edge_width_px: f64,
    pub oriented_by_colour: bool,
    pub notes: Vec<String>,
}

/// Detect the board (and spot) in one image: the detector `lrfcal detect` runs on each view.
pub fn detect_image(img: &RawImage, board: [f64; 3], flags: &DetectFlags) -> Res<Found> {
    let (laser, color) = flags.modes()?;
    let [cols, rows, square] = board;
    if !(cols.fract() == 0.0 && rows.fract() == 0.0 && cols >= 2.0 && rows >= 2.0) {
        return Err(bad(format!(
            "board=({cols}, {rows}, {square}): cols and rows count the INNER corners (integers >= 2)"
        )));
    }
    if !(square.is_finite() && square > 0.0) {
        return Err(bad(format!(
            "board square {square} must be a positive number of mm"
        )));
    }
    if !(flags.false_alarm.is_finite() && flags.false_alarm > 0.0 && flags.false_alarm < 1.0) {
        return Err(bad(format!(
            "false_alarm={} must be a rate in (0, 1)",
            flags.false_alarm
        )));
    }
    let board = lrfcal::Board {
        cols: cols as usize,
        rows: rows as usize,
        square_mm: square,
    };
    let rgb = rgb_of(img)?;
    let sp = lrfcal::detect::SpotParams {
        color,
        false_alarm: flags.false_alarm,
        ..Default::default()
    };
    let det = lrfcal::detect::grid::ChessboardDetector::default();
    use lrfcal::detect::DetectError as E;
    match lrfcal::detect::detect_image_with(&rgb, &board, laser, flags.retry, &det, &sp) {
        Ok(d) => Ok(Found {
            corners: d.corners.iter().copied().collect::<Option<Vec<_>>>(),
            spot: d.spot,
            error: None,
            attempt: d.attempt,
            refined_by: d.refined_by,
            unrefined: d.unrefined.len(),
            edge_width_px: d.edge_width_px,
            oriented_by_colour: d.oriented_by_colour,
            notes: d.notes.into_iter().map(|w| w.message).collect(),
        }),
        Err(e @ (E::TooSmall { .. } | E::Io(_))) => Err(bad(e.to_string())),
        Err(e) => Ok(Found {
            corners: None,
            spot: None,
            error: Some(e.to_string()),
            attempt: "",
            refined_by: "",
            unrefined: 0,
            edge_width_px: f64::NAN,
            oriented_by_colour: false,
            notes: vec![],
        }),
    }
}

/// Pretty JSON, as the CLI writes its files.
pub fn to_json<T: serde::Serialize>(v: &T) -> String {
    // serialising these plain structs cannot fail (no maps with non-string keys)
    serde_json::to_string_pretty(v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// A result of JSON text (`Calibration.from_dict`), checked as the CLI checks a result file.
pub fn result_from_json(text: &str, name: &str) -> Res<Calibration> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        bad(format!(
            "{name} is not JSON (expected an lrfcal result file): {e}"
        ))
    })?;
    match v.get("format_version").and_then(|x| x.as_u64()) {
        None => return Err(bad(format!(
            "{name} has no format_version: not an lrfcal result file (an observation file? results come from `lrfcal calibrate -o result.json`)"
        ))),
        Some(n) if n != FORMAT_VERSION as u64 => return Err(bad(format!(
            "{name} is result format {n}; this lrfcal {} reads format {FORMAT_VERSION}: re-run `lrfcal calibrate` with this version",
            env!("CARGO_PKG_VERSION")
        ))),
        _ => {}
    }
    let cal: Calibration = serde_json::from_value(v).map_err(|e| {
        bad(format!(
            "{name} is not a complete lrfcal result file (format {FORMAT_VERSION}): {e}"
        ))
    })?;
    let c = &cal.camera;
    if !(c.fx.is_finite() && c.fy.is_finite() && c.fx > 0.0 && c.fy > 0.0)
        || c.image_size[0] == 0
        || c.image_size[1] == 0
    {
        return Err(bad(format!(
            "{name}: the camera in this result is invalid (fx {}, fy {}, image {}x{})",
            c.fx, c.fy, c.image_size[0], c.image_size[1]
        )));
    }
    Ok(cal)
}

fn write(path: &Path, bytes: &[u8]) -> Res<()> {
    if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad(format!("cannot create folder {}: {e}", dir.display())))?;
    }
    lrfcal::io::write_atomic(path, bytes).map_err(|e| match e {
        lrfcal::io::IoError::Io { source, .. } => bad(format!(
            "cannot write the output {}: {source}",
            path.display()
        )),
        e => bad(e.to_string()),
    })
}

/// Spot pixel and 3-D point (camera frame, mm) of a range reading (`lrfcal project --range`);
/// NaN where the result has no laser or the point does not project.
pub fn project_range(cal: &Calibration, range_mm: f64) -> ([f64; 2], [f64; 3]) {
    let p = cal.laser_point(range_mm);
    let px = cal.spot_pixel(range_mm);
    (
        px.map_or([f64::NAN; 2], |v| [v.x, v.y]),
        p.map_or([f64::NAN; 3], |v| [v.x, v.y, v.z]),
    )
}

/// Unit viewing ray of a distorted pixel (`lrfcal project --pixel`).
pub fn pixel_ray(cam: &lrfcal::camera::Camera, px: [f64; 2]) -> [f64; 3] {
    cam.ray(&Vector2::new(px[0], px[1]))
        .map(|r| r.normalize())
        .map_or([f64::NAN; 3], |v| [v.x, v.y, v.z])
}

/// Ideal (undistorted) pixel of a distorted pixel.
pub fn undistort_point(cam: &lrfcal::camera::Camera, px: [f64; 2]) -> [f64; 2] {
    cam.undistort(&Vector2::new(px[0], px[1]))
        .map_or([f64::NAN; 2], |v| [v.x, v.y])
}

/// Distorted pixel of an ideal pixel (the inverse of [`undistort_point`]).
pub fn distort_point(cam: &lrfcal::camera::Camera, px: [f64; 2]) -> [f64; 2] {
    let ray: Vector3<f64> = cam.intrinsics.ray(&Vector2::new(px[0], px[1]));
    cam.project(&ray).map_or([f64::NAN; 2], |v| [v.x, v.y])
}

/// A result of either kind, as held by the Python `Calibration`.
pub enum AnyResult {
    /// A 1-D beam (or the camera alone): `lrfcal::Calibration`.
    Beam(Calibration),
    /// A 2-D / 3-D scanner: `lrfcal::lrf::LrfCalibration`.
    Scanner(lrfcal::lrf::LrfCalibration),
}

impl AnyResult {
    /// The result file's JSON text.
    pub fn to_json(&self) -> String {
        match self {
            AnyResult::Beam(c) => to_json(c),
            AnyResult::Scanner(c) => to_json(c),
        }
    }
    /// The text summary `lrfcal calibrate` prints.
    pub fn summary(&self) -> String {
        match self {
            AnyResult::Beam(c) => c.summary(),
            AnyResult::Scanner(c) => lrfcal::report::text::scanner_summary(c),
        }
    }
    /// The calibrated camera.
    pub fn camera(&self) -> lrfcal::camera::Camera {
        match self {
            AnyResult::Beam(c) => c.camera(),
            AnyResult::Scanner(c) => c.camera.camera(),
        }
    }
    /// Write the result file (atomically), as `lrfcal calibrate -o` does.
    pub fn save(&self, path: &Path) -> Res<()> {
        write(path, self.to_json().as_bytes())
    }
    /// The self-contained HTML report (`lrfcal calibrate --report`).
    pub fn report(&self, obs: Option<&Observations>, path: &Path) -> Res<()> {
        match self {
            AnyResult::Beam(c) => write(path, lrfcal::report::render_html(c, obs).as_bytes()),
            AnyResult::Scanner(c) => scan_report(c, obs, path),
        }
    }
}

/// A result file of either kind (a scanner's has `laser.kind` "2d" or "3d").
pub fn load_any(path: &Path) -> Res<AnyResult> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(format!("cannot read result file {}: {e}", path.display())))?;
    any_result_from_json(&text, &path.display().to_string())
}

/// A result of JSON text of either kind, checked as the CLI checks a result file.
pub fn any_result_from_json(text: &str, name: &str) -> Res<AnyResult> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        bad(format!(
            "{name} is not JSON (expected an lrfcal result file): {e}"
        ))
    })?;
    let kind = v.pointer("/laser/kind").and_then(|k| k.as_str());
    if matches!(kind, Some("2d" | "3d")) {
        let fv = lrfcal::lrf::FORMAT_VERSION as u64;
        if v.get("format_version").and_then(|x| x.as_u64()) != Some(fv) {
            return Err(bad(format!(
                "{name}: a scanner result of another format (this lrfcal {} reads format {fv}): re-run `lrfcal calibrate` with this version",
                env!("CARGO_PKG_VERSION")
            )));
        }
        return scan_result_from_json(v, name).map(AnyResult::Scanner);
    }
    result_from_json(text, name).map(AnyResult::Beam)
}

/// The library's version.
pub fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}
