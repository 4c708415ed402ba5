//! Library errors and warnings. Every error variant names what is wrong and, where it can, the
//! view and the fix; a [`Warning`] is what a run reports and goes on.

use serde::{Deserialize, Serialize};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum Error {
    #[error("too few usable views: {usable} (need at least {needed}); {hint}")]
    TooFewViews {
        usable: usize,
        needed: usize,
        hint: String,
    },
    #[error("view '{view}': {reason}")]
    BadView { view: String, reason: String },
    #[error("invalid observations: {0}")]
    Invalid(String),
    #[error("degenerate geometry: {what}; leaves {unobserved} unobserved. Fix: {fix}")]
    Degenerate {
        what: String,
        unobserved: String,
        fix: String,
    },
    /// A parameter the run set out to estimate is not determined by the data (infinite or absurd
    /// std, or a direction the views cannot observe): no calibration is reported (exit 3).
    #[error("not determined: {params}; {cause}. Fix: {fix}")]
    Undetermined {
        params: String,
        cause: String,
        fix: String,
    },
    #[error("numerical failure in {stage}: {reason}")]
    Numerical { stage: &'static str, reason: String },
    /// The beam was declared visible but too few views show its spot.
    #[error("laser: the beam is declared visible but only {spots} views have a spot pixel (needs >= 2); calibrate it as invisible (needs >= 6 views with ranges)")]
    TooFewSpots {
        /// Views with a spot pixel.
        spots: usize,
    },
    /// A 2-D / 3-D calibration without any scan point.
    #[error(
        "laser: no view has scan points: give a scan (NAME.csv|pcd|ply|xyz) beside each image"
    )]
    NoScans,
    /// The board was found in too few scans to place the scanner.
    #[error("laser: fewer than 3 views with a board found in the scan and the image ({candidates} views with a candidate{hints}); the extrinsic needs >= 3 boards with non-parallel planes")]
    BoardNotInScans {
        /// Views whose scan holds a board candidate.
        candidates: usize,
        /// Which hints restricted the candidates ("" without hints).
        hints: String,
    },
    /// The closed-form scanner extrinsic (Zhang-Pless / plane-to-plane) has no solution.
    #[error("laser: closed-form extrinsic failed on {views} views with board points (needs >= 3 non-parallel boards)")]
    ClosedFormFailed {
        /// Views with board points.
        views: usize,
    },
    /// No scan point lies on a board, so nothing constrains the scanner.
    #[error("laser: no view has board points in its scan ({what})")]
    NoBoardPoints {
        /// What needed them.
        what: &'static str,
    },
    /// A range-model study found no laser to study.
    #[error("laser: no beam calibrated: a range model needs ranges on at least 6 views (invisible beam) or spots and ranges")]
    NoBeam,
    /// No range model of a comparison could be fitted.
    #[error("laser: no range model could be fitted")]
    NoRangeModel,
}

pub type Result<T> = std::result::Result<T, Error>;

/// A warning, optionally tied to a view.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub view: Option<String>,
    pub message: String,
}

impl Warning {
    pub fn view(name: &str, message: String) -> Self {
        Self {
            view: Some(name.to_string()),
            message,
        }
    }
    pub fn global(message: String) -> Self {
        Self {
            view: None,
            message,
        }
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.view {
            Some(v) => write!(f, "view '{v}': {}", self.message),
            None => write!(f, "{}", self.message),
        }
    }
}
