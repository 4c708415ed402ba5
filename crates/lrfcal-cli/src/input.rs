//! The one place where commands load their input: an observation file or a dataset folder,
//! detected here, for a single beam ([`beam`]) or with the scans of a 2-D / 3-D scanner
//! ([`with_scans`]). The detection and the scan readers are the library's
//! ([`lrfcal::detect::detect_dataset`], [`lrfcal::lrf::dataset`]); this module picks the source,
//! prints the warnings and says what it found.

use crate::flags::CalibFlags;
pub use crate::flags::Source;
use crate::fsutil::read_json;
use anyhow::{Context, Result};
use lrfcal::calib::LaserMode;
use lrfcal::detect::folder::{self, FolderError};
use lrfcal::detect::SpotColor;
use lrfcal::error::{RoutineNote, Warning};
use lrfcal::lrf::io::Unit;
use lrfcal::Observations;
use std::path::Path;

fn missing() -> anyhow::Error {
    anyhow::anyhow!("give a DATASET folder or --observations OBS.json")
}

/// Observations of a single beam: the observation file, or the dataset folder detected with the
/// laser and spot flags (views without a board dropped).
pub fn beam(src: Source, flags: &CalibFlags) -> Result<Observations> {
    Ok(beam_noted(src, flags)?.0)
}

/// [`beam`], with the front-end's routine warnings counted per kind (none for an observation
/// file), for the result file ([`lrfcal::Calibration::routine`]).
pub fn beam_noted(src: Source, flags: &CalibFlags) -> Result<(Observations, Vec<RoutineNote>)> {
    match (src.observations, src.dataset) {
        (Some(p), _) => Ok((read_json(p, "observation")?, vec![])),
        (None, Some(d)) => {
            let (obs, warnings) = detect_folder(d, flags.laser.0, flags.spot_color.0)?;
            Ok((obs, lrfcal::error::routine_notes(&warnings)))
        }
        (None, None) => Err(missing()),
    }
}

/// Run the image front-end on a dataset folder ([`lrfcal::detect::folder::detect_folder`]),
/// printing its warnings and what it decided about the laser; the views with a board and the
/// warnings.
pub fn detect_folder(
    dir: &Path,
    laser: LaserMode,
    color: SpotColor,
) -> Result<(Observations, Vec<Warning>)> {
    let ds = match folder::open(dir) {
        Ok(ds) => ds,
        Err(FolderError::Open { dir, source }) => {
            return Err(anyhow::Error::new(source)
                .context(format!("cannot open dataset {}", dir.display())))
        }
        Err(e) => return Err(e.into()),
    };
    let bar = crate::ui::progress(ds.images.len(), "detecting");
    let d = folder::detect_opened(&ds, laser, color, |k| bar.set_position(k));
    bar.finish();
    crate::ui::print_warnings(&d.warnings);
    for l in &d.lines {
        eprintln!("{l}");
    }
    let d = d.board_views()?;
    Ok((d.obs, d.warnings))
}

/// Observations with their scans: a dataset folder (corners detected, `scans/` read), or an
/// observation file whose views carry scan points already or whose scans are read from
/// `scans_dir/scans/` (default: the observation file's folder). The loading warnings (a scan
/// that could not be read, named by file) are printed first, so that they are seen even when
/// the calibration then fails for want of those scans.
pub fn with_scans(
    src: Source,
    scans_dir: Option<&Path>,
    unit: Option<Unit>,
) -> Result<Observations> {
    let (obs, warnings) = match (src.observations, src.dataset) {
        (Some(p), _) => {
            let mut obs: Observations = read_json(p, "observation")?;
            let mut warnings = vec![];
            if obs.views.iter().all(|v| v.scan_points.is_empty()) {
                let dir = scans_dir
                    .map(Path::to_path_buf)
                    .or_else(|| p.parent().map(Path::to_path_buf))
                    .unwrap_or_default();
                warnings = lrfcal::lrf::dataset::attach_scans(&mut obs, &dir, unit).warnings;
            }
            (obs, warnings)
        }
        (None, Some(d)) => lrfcal::lrf::dataset::load(d, unit)
            .with_context(|| format!("cannot load dataset {}", d.display()))?,
        (None, None) => return Err(missing()),
    };
    crate::ui::print_warnings(&warnings);
    Ok(obs)
}

/// A scanner's HTML report, with the camera photos under the per-view pictures when the input
/// is a dataset folder (`calibrate --report`, `report`).
pub fn scanner_html(
    cal: &lrfcal::lrf::LrfCalibration,
    obs: Option<&Observations>,
    dataset: Option<&Path>,
) -> String {
    let photos = dataset
        .map(|d| {
            let names: Vec<&str> = cal.views.iter().map(|v| v.name.as_str()).collect();
            lrfcal::report::lrf::photo::photos_of_dataset(d, &names)
        })
        .unwrap_or_default();
    lrfcal::report::lrf::render_lrf_html_with_photos(cal, obs, &photos)
}
