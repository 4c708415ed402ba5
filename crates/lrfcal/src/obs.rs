//! Observations: the seam between detection and calibration (the `observations.json` file).
//!
//! Board points are `(c * square, r * square, 0)` for corner index `r * cols + c` (row-major);
//! pixel (0, 0) is the centre of the top-left pixel.

#![warn(missing_docs)]

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A planar checkerboard, counted in inner corners.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Board {
    /// Inner corners along a row.
    pub cols: usize,
    /// Inner corners along a column.
    pub rows: usize,
    /// Side of a square (mm).
    pub square_mm: f64,
}

impl Board {
    /// Number of inner corners, `cols * rows`.
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    /// No corner at all.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Board-frame point of corner `i` (row-major), on z = 0.
    pub fn point(&self, i: usize) -> Vector3<f64> {
        let (r, c) = (i / self.cols, i % self.cols);
        Vector3::new(c as f64 * self.square_mm, r as f64 * self.square_mm, 0.0)
    }

    /// Board-frame points of all corners.
    pub fn points(&self) -> Vec<Vector3<f64>> {
        (0..self.len()).map(|i| self.point(i)).collect()
    }
}

/// One view: the corners seen, the laser spot pixel (when visible) and the range (when read).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct View {
    /// The view's name (the image file name).
    pub name: String,
    /// `cols * rows` entries, row-major; `None` for a corner not seen.
    pub corners: Vec<Option<[f64; 2]>>,
    /// Distorted spot pixel; `None`: not visible.
    #[serde(default)]
    pub laser_px: Option<[f64; 2]>,
    /// Covariance of `laser_px` from the spot fit (px^2, row-major 2x2); `None`: not known, the
    /// spot noise group's common variance applies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub laser_px_cov: Option<[[f64; 2]; 2]>,
    /// Range reading in mm; `None`: no reading.
    #[serde(default)]
    pub range_mm: Option<f64>,
    /// For 2-D/3-D LRFs: the laser points on the board, laser frame, mm.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub scan_points: Vec<[f64; 3]>,
}

impl View {
    /// `(board point, pixel)` pairs of the corners seen.
    pub fn correspondences(&self, board: &Board) -> Vec<(Vector3<f64>, Vector2<f64>)> {
        self.corners
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.map(|c| (board.point(i), Vector2::new(c[0], c[1]))))
            .collect()
    }

    /// Corners seen (not `None`).
    pub fn n_corners(&self) -> usize {
        self.corners.iter().filter(|c| c.is_some()).count()
    }
}

/// The observation file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observations {
    /// Image width and height (px).
    pub image_size: [u32; 2],
    /// The board of every view.
    pub board: Board,
    /// The views, in file order.
    pub views: Vec<View>,
}

/// Why the text of an observation file is not observations this lrfcal can use.
#[derive(Debug, thiserror::Error)]
pub enum ObservationFileError {
    /// Nothing but white space.
    #[error("observation file {name} is empty")]
    Empty {
        /// The file (or dict) named in the message.
        name: String,
    },
    /// Not valid JSON, or not the observation format.
    #[error("{name} is not a valid observation file{hint}: {reason}")]
    Invalid {
        /// The file named in the message.
        name: String,
        /// What points to a result file, when the text has a `format_version`.
        hint: String,
        /// The parser's message (line and column).
        reason: String,
    },
    /// Parses, but has a `format_version`: a result file, or from a newer lrfcal.
    #[error("{name} has format_version {version}, but observation files of this lrfcal {} have none: a result file, or written by a newer lrfcal (update lrfcal)", env!("CARGO_PKG_VERSION"))]
    Versioned {
        /// The file named in the message.
        name: String,
        /// Its `format_version`, as written.
        version: String,
    },
    /// Every corner lies outside `image_size`: the wrong image size (or another camera's
    /// corners), said here instead of "too few usable views" later.
    #[error("{name}: every corner ({seen} of them) lies outside the {w}x{h} image of image_size (view '{view}' has one at ({x:.1}, {y:.1})): fix image_size to the size of the images the corners were detected in", x = at[0], y = at[1])]
    OutsideImage {
        /// The file named in the message.
        name: String,
        /// Finite corners seen.
        seen: usize,
        /// `image_size` width.
        w: u32,
        /// `image_size` height.
        h: u32,
        /// The first view with a corner outside.
        view: String,
        /// That corner (px).
        at: [f64; 2],
    },
}

/// The observations restricted to views `idx` (in that order; an index may repeat, as in a
/// bootstrap resample). Panics on an index out of range: `idx` comes from the caller's own
/// `0..views.len()`.
pub fn subset(obs: &Observations, idx: &[usize]) -> Observations {
    Observations {
        image_size: obs.image_size,
        board: obs.board,
        views: idx.iter().map(|&i| obs.views[i].clone()).collect(),
    }
}

impl Observations {
    /// Observations from the text of an observation file named `name` (a leading BOM skipped),
    /// with the checks of [`Observations::check_extent`] and no `format_version`.
    pub fn from_json(text: &str, name: &str) -> Result<Self, ObservationFileError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        if text.trim().is_empty() {
            return Err(ObservationFileError::Empty { name: name.into() });
        }
        let version = || {
            serde_json::from_str::<serde_json::Value>(text)
                .ok()
                .and_then(|v| v.get("format_version").map(|v| v.to_string()))
        };
        match serde_json::from_str::<Observations>(text) {
            Ok(obs) => {
                obs.check_extent(name)?;
                match version() {
                    Some(version) => Err(ObservationFileError::Versioned {
                        name: name.into(),
                        version,
                    }),
                    None => Ok(obs),
                }
            }
            Err(e) => Err(ObservationFileError::Invalid {
                name: name.into(),
                hint: version().map_or(String::new(), |v| {
                    format!(" (it has format_version {v}: an lrfcal result file? observations come from `lrfcal simulate` or the detector)")
                }),
                reason: e.to_string(),
            }),
        }
    }

    /// [`ObservationFileError::OutsideImage`] when every finite corner lies outside
    /// `image_size` (a zero size passes: the calibration names it).
    pub fn check_extent(&self, name: &str) -> Result<(), ObservationFileError> {
        let [w, h] = self.image_size;
        if w == 0 || h == 0 {
            return Ok(());
        }
        let inside = |p: &[f64; 2]| {
            p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= w as f64 - 0.5 && p[1] <= h as f64 - 0.5
        };
        let mut seen = 0usize;
        let mut first_out: Option<(&str, [f64; 2])> = None;
        for v in &self.views {
            for p in v.corners.iter().flatten() {
                if !(p[0].is_finite() && p[1].is_finite()) {
                    continue;
                }
                seen += 1;
                if inside(p) {
                    return Ok(());
                }
                first_out.get_or_insert((v.name.as_str(), *p));
            }
        }
        match first_out {
            Some((view, at)) => Err(ObservationFileError::OutsideImage {
                name: name.into(),
                seen,
                w,
                h,
                view: view.into(),
                at,
            }),
            None => Ok(()),
        }
    }
}
