//! Rigid transforms `X_c = R X + t`.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid transform `X_c = R X + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation `R`.
    pub r: Matrix3<f64>,
    /// Translation `t` (mm).
    pub t: Vector3<f64>,
}

impl Pose {
    /// `R = I`, `t = 0`.
    pub fn identity() -> Self {
        Self {
            r: Matrix3::identity(),
            t: Vector3::zeros(),
        }
    }

    /// `R p + t`.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.r * p + self.t
    }

    /// Board plane in the camera frame: unit normal (board z axis) and a point (board origin).
    pub fn plane(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.r.column(2).into_owned(), self.t)
    }

    /// The inverse transform `(R^T, -R^T t)`.
    pub fn inverse(&self) -> Self {
        let rt = self.r.transpose();
        Self {
            r: rt,
            t: -(rt * self.t),
        }
    }
}

/// Serialisable pose: rotation rows and translation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Rotation rows.
    pub rotation: [[f64; 3]; 3],
    /// Translation (mm).
    pub translation: [f64; 3],
}

impl From<&Pose> for PoseRecord {
    fn from(p: &Pose) -> Self {
        Self {
            rotation: [0, 1, 2].map(|i| [0, 1, 2].map(|j| p.r[(i, j)])),
            translation: [p.t.x, p.t.y, p.t.z],
        }
    }
}

impl From<&PoseRecord> for Pose {
    fn from(p: &PoseRecord) -> Self {
        Self {
            r: Matrix3::from_fn(|i, j| p.rotation[i][j]),
            t: Vector3::from(p.translation),
        }
    }
}
