//! Camera models: pinhole intrinsics, the paper's division distortion (eq. 2) with its own
//! centre, and Brown-Conrady for comparison and export.

#![warn(missing_docs)]

/// Brown-Conrady distortion.
pub mod brown;
/// The paper's division distortion (eq. 2).
pub mod division;
/// Pinhole intrinsics (eq. 1).
pub mod pinhole;

pub use brown::Brown;
pub use division::Division;
pub use pinhole::Intrinsics;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Lens distortion model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "lowercase")]
pub enum Distortion {
    /// Division model, applied in pixels about its own centre (eq. 2).
    Division(Division),
    /// Brown-Conrady, applied to normalised coordinates (OpenCV convention).
    Brown(Brown),
}

/// Which distortion model to fit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// The division model (eq. 2, the paper's; default).
    #[default]
    Division,
    /// Brown-Conrady (OpenCV's five coefficients).
    Brown,
}

/// A full camera: intrinsics plus distortion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Pinhole intrinsics `K`.
    pub intrinsics: Intrinsics,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl Camera {
    /// Distorted pixel of a camera-frame point; `None` behind the camera or outside the model.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        match &self.distortion {
            Distortion::Division(d) => d.distort(&self.intrinsics.project(p)?),
            Distortion::Brown(b) => {
                if p.z <= 1e-12 {
                    return None;
                }
                let n = b.distort(&Vector2::new(p.x / p.z, p.y / p.z));
                let k = &self.intrinsics;
                Some(Vector2::new(
                    k.fu * n.x + k.skew * n.y + k.u0,
                    k.fv * n.y + k.v0,
                ))
            }
        }
    }

    /// Ideal (undistorted) pixel of a distorted pixel.
    pub fn undistort(&self, px: &Vector2<f64>) -> Option<Vector2<f64>> {
        match &self.distortion {
            Distortion::Division(d) => d.undistort(px),
            Distortion::Brown(b) => {
                let k = &self.intrinsics;
                let r = k.ray(px);
                let n = b.undistort(&Vector2::new(r.x, r.y))?;
                Some(Vector2::new(
                    k.fu * n.x + k.skew * n.y + k.u0,
                    k.fv * n.y + k.v0,
                ))
            }
        }
    }

    /// Viewing ray (z = 1, camera frame) of a distorted pixel.
    pub fn ray(&self, px: &Vector2<f64>) -> Option<Vector3<f64>> {
        Some(self.intrinsics.ray(&self.undistort(px)?))
    }
}
