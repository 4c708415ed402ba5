//! A dataset folder detected for a calibration ([`detect_folder`]): the image front-end over
//! every image, the views without a board dropped, and what it found said in words (boards,
//! spots, and the laser decision of [`crate::calib::LaserMode::Auto`]). The CLI prints these
//! lines on stderr; the Python package returns them as notes.

use super::{detect_dataset, DetectOptions, SpotColor, SpotParams, Warning};
use crate::calib::LaserMode;
use crate::io::Dataset;
use crate::obs::Observations;
use std::path::{Path, PathBuf};

/// Why a dataset folder gave no observations.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// The folder is not a dataset (no board.toml, unreadable ranges.csv, ...).
    #[error("cannot open dataset {}: {source}", dir.display())]
    Open {
        /// The folder.
        dir: PathBuf,
        /// What the dataset reader said.
        #[source]
        source: crate::io::IoError,
    },
    /// No image shows the board.
    #[error("no board found in any image of {}; check board.toml (cols/rows count INNER corners)", dir.display())]
    NoBoard {
        /// The folder.
        dir: PathBuf,
    },
}

/// What [`detect_folder`] found.
#[derive(Clone, Debug)]
pub struct FolderDetection {
    /// The folder.
    pub dir: PathBuf,
    /// Every view, with or without a board ([`FolderDetection::board_views`] keeps those with).
    pub obs: Observations,
    /// Views with a board.
    pub boards: usize,
    /// The front-end's warnings, every view's (also those dropped).
    pub warnings: Vec<Warning>,
    /// What was found, in words: "DIR: board found in B of N images, laser spot in S" and, for
    /// [`LaserMode::Auto`], the laser decision ("laser: visible (...)").
    pub lines: Vec<String>,
}

/// Detect every image of the dataset folder `dir` with the spot colour `color` and the laser
/// mode `laser` (sub-pixel retries on, unrefined corners left out); `progress` is called with
/// the number of images done. Say what was found ([`FolderDetection::lines`]) before
/// [`FolderDetection::board_views`], which fails when no image shows the board.
pub fn detect_folder(
    dir: &Path,
    laser: LaserMode,
    color: SpotColor,
    progress: impl Fn(usize) + Sync,
) -> Result<FolderDetection, FolderError> {
    Ok(detect_opened(&open(dir)?, laser, color, progress))
}

/// Open the dataset folder `dir` ([`crate::io::Dataset::open`]).
pub fn open(dir: &Path) -> Result<Dataset, FolderError> {
    Dataset::open(dir).map_err(|source| FolderError::Open {
        dir: dir.to_path_buf(),
        source,
    })
}

/// [`detect_folder`] of a dataset already opened (so that a caller knows the number of images
/// before the detection runs).
pub fn detect_opened(
    ds: &Dataset,
    laser: LaserMode,
    color: SpotColor,
    progress: impl Fn(usize) + Sync,
) -> FolderDetection {
    let dir = ds.root.as_path();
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
    let (obs, warnings) = detect_dataset(ds, &opts, progress);
    let boards = obs.views.iter().filter(|v| v.n_corners() > 0).count();
    let spots = obs.views.iter().filter(|v| v.laser_px.is_some()).count();
    let mut lines = vec![format!(
        "{}: board found in {boards} of {n} images, laser spot in {spots}",
        dir.display()
    )];
    if laser == LaserMode::Auto {
        lines.push(format!("laser: {}", auto_laser_decision(&obs)));
    }
    FolderDetection {
        dir: dir.to_path_buf(),
        obs,
        boards,
        warnings,
        lines,
    }
}

impl FolderDetection {
    /// The views with a board (the others carry no information for a calibration), or
    /// [`FolderError::NoBoard`] when no image shows it.
    pub fn board_views(mut self) -> Result<Self, FolderError> {
        if self.boards == 0 {
            return Err(FolderError::NoBoard { dir: self.dir });
        }
        self.obs.views.retain(|v| v.n_corners() > 0);
        Ok(self)
    }
}

/// What [`LaserMode::Auto`] decides about the beam of `obs`
/// ([`crate::calib::auto_laser_visible`]), in words.
pub fn auto_laser_decision(obs: &Observations) -> String {
    let (visible, b, s) = crate::calib::auto_laser_visible(obs);
    if visible {
        format!("visible (spots on {s} of {b} boards), calibrating with spot and range residuals")
    } else if s > 0 {
        format!("invisible (spots on only {s} of {b} boards: taken as reflections and ignored), calibrating from board planes and ranges")
    } else {
        "invisible (no spots found), calibrating from board planes and ranges".to_string()
    }
}
