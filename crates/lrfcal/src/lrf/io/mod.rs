//! Scan file readers (and writers, for tests and the simulator): CSV (2-D `x,y` or
//! `angle,range`; 3-D `x,y,z`), whitespace `.xyz`, PCD (ascii / binary, fields `x y z` of type
//! `F` size 4 or 8) and PLY (ascii / binary little- and big-endian, `vertex` `x y z`).
//!
//! Readers return every point as read, NaN and zeros included: cleaning is [`clean_points`]'s job,
//! so that it can say how many points of which file were dropped.

use std::path::Path;

mod binary;
mod text;
mod write;
pub use binary::{parse_pcd, parse_ply};
pub use text::{parse_csv, parse_xyz};
pub use write::{write_csv_2d, write_csv_3d, write_pcd, write_ply, write_xyz};

/// Length unit of a scan file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// Millimetres.
    Mm,
    /// Metres.
    M,
}

impl Unit {
    /// Factor to millimetres.
    pub fn to_mm(self) -> f64 {
        match self {
            Unit::Mm => 1.0,
            Unit::M => 1000.0,
        }
    }
}

/// Errors of the scan readers: the file layer's [`crate::io::IoError`] (`Io` when the file
/// cannot be read, `Parse` with the line where it does not parse); every variant names the file.
pub type ScanIoError = crate::io::IoError;

pub(super) fn perr(path: &Path, line: Option<usize>, msg: impl Into<String>) -> ScanIoError {
    ScanIoError::parse(path, line, msg)
}

/// A scan as read: points in the file's unit (2-D scans have `z = 0`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawScan {
    /// The points `[x, y, z]` in the file's unit, scanner frame (2-D: `z = 0`).
    pub points: Vec<[f64; 3]>,
    /// 2 for a planar scan (`x,y` / `angle,range` CSV), 3 otherwise.
    pub dims: u8,
    /// Unit named by the file itself (CSV header suffix `_mm` / `_m`), if any.
    pub unit: Option<Unit>,
}

/// Scan file extensions recognised, in lookup order.
pub const EXTENSIONS: [&str; 4] = ["csv", "pcd", "ply", "xyz"];

/// Read a scan file, dispatching on the extension.
pub fn read_scan(path: &Path) -> Result<RawScan, ScanIoError> {
    let bytes = std::fs::read(path).map_err(|e| ScanIoError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "csv" | "txt" => parse_csv(path, text_of(path, &bytes)?),
        "xyz" => parse_xyz(path, text_of(path, &bytes)?),
        "pcd" => parse_pcd(path, &bytes),
        "ply" => parse_ply(path, &bytes),
        _ => Err(perr(
            path,
            None,
            format!("unknown scan extension '.{ext}' (use .csv, .xyz, .pcd or .ply)"),
        )),
    }
}

fn text_of<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a str, ScanIoError> {
    let t =
        std::str::from_utf8(bytes).map_err(|e| perr(path, None, format!("not UTF-8 text: {e}")))?;
    Ok(t.strip_prefix('\u{feff}').unwrap_or(t))
}

pub(super) fn split_fields(line: &str) -> Vec<&str> {
    if line.contains(',') {
        line.split(',').map(str::trim).collect()
    } else if line.contains(';') {
        line.split(';').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

pub(super) fn parse_num(s: &str) -> Option<f64> {
    let t = s.trim();
    match t.to_ascii_lowercase().as_str() {
        "nan" | "-nan" => Some(f64::NAN),
        "inf" | "+inf" | "infinity" => Some(f64::INFINITY),
        "-inf" | "-infinity" => Some(f64::NEG_INFINITY),
        _ => t.parse().ok(),
    }
}

/// Drop non-finite and zero (`|p| < 1e-9`) points; returns the kept points and the number
/// dropped of each kind `(non-finite, zero)`.
pub fn clean_points(points: &[[f64; 3]]) -> (Vec<[f64; 3]>, usize, usize) {
    let (mut nf, mut nz) = (0, 0);
    let mut out = Vec::with_capacity(points.len());
    for p in points {
        if !p.iter().all(|v| v.is_finite()) {
            nf += 1;
        } else if p[0] * p[0] + p[1] * p[1] + p[2] * p[2] < 1e-18 {
            nz += 1;
        } else {
            out.push(*p);
        }
    }
    (out, nf, nz)
}

/// Guess the unit from the median distance of the points to the sensor: a scene in metres has
/// median ranges of a few units, one in millimetres of hundreds or thousands.
pub fn guess_unit(points: &[[f64; 3]]) -> Option<Unit> {
    let mut r: Vec<f64> = points
        .iter()
        .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
        .filter(|r| r.is_finite() && *r > 0.0)
        .collect();
    if r.is_empty() {
        return None;
    }
    let k = r.len() / 2;
    let (_, m, _) = r.select_nth_unstable_by(k, f64::total_cmp);
    let m = *m;
    if m < 40.0 {
        Some(Unit::M)
    } else if m > 80.0 {
        Some(Unit::Mm)
    } else {
        None
    }
}
