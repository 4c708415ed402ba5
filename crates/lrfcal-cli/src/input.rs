//! The one place where commands load their input: an observation file or a dataset folder,
//! detected here, for a single beam ([`beam`]) or with the scans of a 2-D / 3-D scanner
//! ([`with_scans`]). The detection and the scan readers are the library's
//! ([`lrfcal::detect::detect_dataset`], [`lrfcal::lrf::dataset`]); this module picks the source,
//! prints the warnings and says what it found.

use crate::flags::CalibFlags;
use crate::fsutil::read_json;
use anyhow::{Context, Result};
use lrfcal::calib::LaserMode;
use lrfcal::detect::{detect_dataset, DetectOptions, SpotColor, SpotParams};
use lrfcal::lrf::io::Unit;
use lrfcal::Observations;
use std::path::Path;

/// Where a command's observations come from.
#[derive(Clone, Copy)]
pub struct Source<'a> {
    /// Dataset folder (board.toml, images/, ranges.csv and/or scans/).
    pub dataset: Option<&'a Path>,
    /// Observation file (instead of a dataset folder).
    pub observations: Option<&'a Path>,
}

impl Source<'_> {
    fn missing() -> anyhow::Error {
        anyhow::anyhow!("give a DATASET folder or --observations OBS.json")
    }
}

/// Observations of a single beam: the observation file, or the dataset folder detected with the
/// laser and spot flags (views without a board dropped).
pub fn beam(src: Source, flags: &CalibFlags) -> Result<Observations> {
    match (src.observations, src.dataset) {
        (Some(p), _) => read_json(p, "observation"),
        (None, Some(d)) => detect_folder(d, flags.laser.0, flags.spot_color.0),
        (None, None) => Err(Source::missing()),
    }
}

/// Run the image front-end on a dataset folder, printing its warnings and what it decided about
/// the laser.
pub fn detect_folder(dir: &Path, laser: LaserMode, color: SpotColor) -> Result<Observations> {
    let ds = lrfcal::io::Dataset::open(dir)
        .with_context(|| format!("cannot open dataset {}", dir.display()))?;
    let opts = DetectOptions {
        laser: laser.into(),
        spot: SpotParams {
            color,
            ..Default::default()
        },
        retry: true,
        overlay_dir: None,
        keep_unrefined: false,
    };
    let n = ds.images.len();
    let bar = crate::ui::progress(n, "detecting");
    let (obs, warnings) = detect_dataset(&ds, &opts, |k| bar.set_position(k));
    bar.finish();
    crate::ui::print_warnings(warnings.into_iter().map(|w| (w.view, w.message)));
    let boards = obs.views.iter().filter(|v| v.n_corners() > 0).count();
    let spots = obs.views.iter().filter(|v| v.laser_px.is_some()).count();
    eprintln!(
        "{}: board found in {boards} of {n} images, laser spot in {spots}",
        dir.display()
    );
    if laser == LaserMode::Auto {
        let (visible, b, s) = lrfcal::calib::auto_laser_visible(&obs);
        eprintln!(
            "laser: {}",
            if visible {
                format!("visible (spots on {s} of {b} boards), calibrating with spot and range residuals")
            } else if s > 0 {
                format!("invisible (spots on only {s} of {b} boards: taken as reflections and ignored), calibrating from board planes and ranges")
            } else {
                "invisible (no spots found), calibrating from board planes and ranges".to_string()
            }
        );
    }
    if boards == 0 {
        anyhow::bail!(
            "no board found in any image of {}; check board.toml (cols/rows count INNER corners)",
            dir.display()
        );
    }
    // views without a board carry no information for the calibration
    let mut obs = obs;
    obs.views.retain(|v| v.n_corners() > 0);
    Ok(obs)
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
        (None, None) => return Err(Source::missing()),
    };
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    Ok(obs)
}
