//! Observations: the seam between detection and calibration (the `observations.json` file).
//!
//! Board points are `(c * square, r * square, 0)` for corner index `r * cols + c` (row-major);
//! pixel (0, 0) is the centre of the top-left pixel.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A planar checkerboard, counted in inner corners.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Board {
    pub cols: usize,
    pub rows: usize,
    pub square_mm: f64,
}

impl Board {
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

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

    pub fn n_corners(&self) -> usize {
        self.corners.iter().filter(|c| c.is_some()).count()
    }
}

/// The observation file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observations {
    pub image_size: [u32; 2],
    pub board: Board,
    pub views: Vec<View>,
}
