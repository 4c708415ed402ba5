//! Pinhole intrinsics (paper eq. 1): `K = [[fu, s, u0], [0, fv, v0], [0, 0, 1]]`.

use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// The five-parameter intrinsic matrix of eq. (1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along u (px).
    pub fu: f64,
    /// Focal length along v (px).
    pub fv: f64,
    /// Skew `s` (0 for square-pixel sensors; fixed to 0 by default).
    pub skew: f64,
    /// Principal point u (px).
    pub u0: f64,
    /// Principal point v (px).
    pub v0: f64,
}

impl Intrinsics {
    /// Intrinsics from the five entries of `K`.
    pub fn new(fu: f64, fv: f64, skew: f64, u0: f64, v0: f64) -> Self {
        Self {
            fu,
            fv,
            skew,
            u0,
            v0,
        }
    }

    /// The matrix `K`.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fu, self.skew, self.u0, 0.0, self.fv, self.v0, 0.0, 0.0, 1.0,
        )
    }

    /// Ideal (undistorted) pixel of a camera-frame point; `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        if p.z <= 1e-12 {
            return None;
        }
        let (x, y) = (p.x / p.z, p.y / p.z);
        Some(Vector2::new(
            self.fu * x + self.skew * y + self.u0,
            self.fv * y + self.v0,
        ))
    }

    /// Ray direction `K^-1 [u, v, 1]` (z = 1) of an ideal pixel. Unlike the paper's eq. (31)
    /// this keeps the principal point and the skew.
    pub fn ray(&self, px: &Vector2<f64>) -> Vector3<f64> {
        let y = (px.y - self.v0) / self.fv;
        let x = (px.x - self.u0 - self.skew * y) / self.fu;
        Vector3::new(x, y, 1.0)
    }
}
