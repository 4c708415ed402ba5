//! Scans beside the images: `DATASET/scans/NAME.{csv,pcd,ply,xyz}` for image `NAME.*`.
//! Units from the flag, else `scan_unit = "mm" | "m"` in `board.toml`, else guessed per file
//! from the median range (a message when files disagree).

use super::io::{clean_points, guess_unit, read_scan, Unit, EXTENSIONS};
use crate::calib::Warning;
use crate::error::WarningKind;
use crate::obs::Observations;
use std::path::{Path, PathBuf};

/// The scan file of view `name` (image file name or stem), if any.
pub fn scan_path(dataset: &Path, name: &str) -> Option<PathBuf> {
    let stem = Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.to_string());
    let dir = dataset.join("scans");
    EXTENSIONS
        .iter()
        .map(|e| dir.join(format!("{stem}.{e}")))
        .find(|p| p.is_file())
}

/// `scan_unit` (or `scan_units`) from `board.toml`, if present.
pub fn unit_from_board_toml(dataset: &Path) -> Option<Unit> {
    let text = std::fs::read_to_string(dataset.join("board.toml")).ok()?;
    for line in text.lines() {
        let l = line.split('#').next().unwrap_or("").trim();
        if let Some((k, v)) = l.split_once('=') {
            if matches!(k.trim(), "scan_unit" | "scan_units") {
                return match v
                    .trim()
                    .trim_matches('"')
                    .trim_matches('\'')
                    .to_ascii_lowercase()
                    .as_str()
                {
                    "mm" | "millimetre" | "millimeter" => Some(Unit::Mm),
                    "m" | "metre" | "meter" => Some(Unit::M),
                    _ => None,
                };
            }
        }
    }
    None
}

/// What was loaded.
#[derive(Clone, Debug, Default)]
pub struct ScanLoadReport {
    /// Per view: the scan file read (`None`: no scan for that view).
    pub files: Vec<Option<PathBuf>>,
    /// What the loading noticed (unreadable rows, missing scans).
    pub warnings: Vec<Warning>,
    /// 2 or 3 per view (0: no scan).
    pub dims: Vec<u8>,
}

/// Read every view's scan into `scan_points` (mm), dropping NaN/inf/zero points with a message
/// naming the file. `unit`: the flag (or board.toml) unit; `None` guesses per file.
pub fn attach_scans(obs: &mut Observations, dataset: &Path, unit: Option<Unit>) -> ScanLoadReport {
    let unit = unit.or_else(|| unit_from_board_toml(dataset));
    let mut rep = ScanLoadReport::default();
    let mut guessed: Vec<(usize, Unit, Option<Unit>)> = vec![];
    for (i, v) in obs.views.iter_mut().enumerate() {
        let Some(path) = scan_path(dataset, &v.name) else {
            rep.warnings.push(Warning::new(
                WarningKind::DatasetEntry,
                Some(&v.name),
                format!(
                    "no scan file scans/{}.{{csv,pcd,ply,xyz}}: camera only",
                    Path::new(&v.name)
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default()
                ),
            ));
            rep.files.push(None);
            rep.dims.push(0);
            continue;
        };
        let raw = match read_scan(&path) {
            Ok(r) => r,
            Err(e) => {
                rep.warnings.push(Warning::new(
                    WarningKind::DatasetEntry,
                    Some(&v.name),
                    format!("scan not read: {e}"),
                ));
                rep.files.push(Some(path));
                rep.dims.push(0);
                continue;
            }
        };
        let (pts, nf, nz) = clean_points(&raw.points);
        if nf + nz > 0 {
            rep.warnings.push(Warning::new(
                WarningKind::DatasetEntry,
                Some(&v.name),
                format!(
                    "{}: {nf} NaN/inf and {nz} zero points dropped",
                    path.display()
                ),
            ));
        }
        if pts.is_empty() {
            rep.warnings.push(Warning::new(
                WarningKind::DatasetEntry,
                Some(&v.name),
                format!("{}: no valid points: camera only", path.display()),
            ));
        }
        let g = guess_unit(&pts);
        let u = raw.unit.or(unit).or(g).unwrap_or(Unit::Mm);
        if let (Some(stated), Some(gu)) = (raw.unit.or(unit), g) {
            if stated != gu {
                rep.warnings.push(Warning::new(WarningKind::DatasetEntry, Some(&v.name), format!("{}: the points look like {gu:?} (median range) but the stated unit is {stated:?}: file skipped; fix the unit (--scan-unit) or the file", path.display())));
                rep.files.push(Some(path));
                rep.dims.push(0);
                continue;
            }
        }
        guessed.push((i, u, g));
        let f = u.to_mm();
        v.scan_points = pts.iter().map(|p| [p[0] * f, p[1] * f, p[2] * f]).collect();
        rep.files.push(Some(path));
        rep.dims.push(raw.dims);
    }
    // mixed guessed units: say so, per file
    let (nm, nmm) = guessed.iter().fold((0, 0), |a, g| match g.1 {
        Unit::M => (a.0 + 1, a.1),
        Unit::Mm => (a.0, a.1 + 1),
    });
    if nm > 0 && nmm > 0 {
        let major = if nm >= nmm { Unit::M } else { Unit::Mm };
        for &(i, u, _) in &guessed {
            if u != major {
                rep.warnings.push(Warning::new(WarningKind::DatasetEntry, Some(&obs.views[i].name), format!("scan read as {u:?} while most scans are {major:?} (mixed units): converted by its own median range; check the file")));
            }
        }
    }
    rep
}

/// Open a dataset folder for 2-D / 3-D calibration: `board.toml` (the `scan_*` keys of this
/// module are taken out before the board parser sees it), `images/`, `scans/`; `ranges.csv` is
/// optional here (a 2-D / 3-D sensor has no single range).
pub fn open(root: &Path) -> Result<crate::io::Dataset, crate::io::IoError> {
    use crate::io::{Dataset, ImageEntry, IoError};
    if root.join("ranges.csv").is_file() {
        return Dataset::open(root);
    }
    let bp = root.join("board.toml");
    let text = std::fs::read_to_string(&bp).map_err(|e| IoError::Io {
        path: bp.clone(),
        source: e,
    })?;
    let filtered: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("scan_"))
        .map(|l| format!("{l}\n"))
        .collect();
    let board = crate::io::parse_board_toml(&filtered, &bp)?;
    let dir = root.join("images");
    let mut images = vec![];
    let rd = std::fs::read_dir(&dir).map_err(|e| IoError::Io {
        path: dir.clone(),
        source: e,
    })?;
    for e in rd.flatten() {
        let p = e.path();
        let ext = p
            .extension()
            .map(|x| x.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if p.is_file() && matches!(ext.as_str(), "png" | "jpg" | "jpeg") {
            images.push(ImageEntry {
                name: e.file_name().to_string_lossy().into_owned(),
                path: p,
                range_mm: None,
            });
        }
    }
    images.sort_by(|a, b| a.name.cmp(&b.name));
    let first = images.first().ok_or_else(|| IoError::Empty {
        path: dir.clone(),
        msg: "no *.png / *.jpg in images/".into(),
    })?;
    let (w, h) = image::ImageReader::open(&first.path)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| IoError::Io {
            path: first.path.clone(),
            source: e,
        })?
        .into_dimensions()
        .map_err(|e| IoError::Image {
            path: first.path.clone(),
            msg: e.to_string(),
        })?;
    Ok(Dataset {
        root: root.to_path_buf(),
        board,
        images,
        image_size: [w, h],
        warnings: vec![],
    })
}

/// Detect the corners of every image and attach every scan: observations ready for
/// [`super::calibrate_scans`], plus the warnings (detection and scans).
pub fn load(
    root: &Path,
    unit: Option<Unit>,
) -> Result<(Observations, Vec<Warning>), crate::io::IoError> {
    let ds = open(root)?;
    let opts = crate::detect::DetectOptions {
        laser: crate::detect::LaserMode::Invisible,
        ..Default::default()
    };
    let (mut obs, dw) = crate::detect::detect_dataset(&ds, &opts, |_| {});
    let mut warnings: Vec<Warning> = dw;
    let rep = attach_scans(&mut obs, root, unit);
    warnings.extend(rep.warnings);
    Ok((obs, warnings))
}
