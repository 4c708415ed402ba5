//! The 1-D laser beam: origin `O` and unit direction `d` in the camera frame, with the spot of view
//! `i` at `P_i = O + rho_i d` (paper section 3.2).
//!
//! Roll about the beam is not observable for a 1-D LRF, so the frame `R_l2c` is a convention
//! (paper-notes): `X_l = normalize(Y_c x d)`, `Y_l = d x X_l`, `R_l2c = [X_l Y_l d]`, `t_l2c = O`,
//! which gives `R = I` for a beam along the optical axis. (The paper's "X_l parallel to the camera
//! xy plane" is degenerate exactly there.)

#![warn(missing_docs)]

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Kind of range sensor: the one spelling of `laser.kind` in every result file (serde and
/// [`std::fmt::Display`] both write `1d` / `2d` / `3d`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum LaserKind {
    /// Single-beam LRF: a spot on the beam and a range along it (paper section 3.2).
    #[serde(rename = "1d")]
    OneD,
    /// Line scanner: points in one scan plane.
    #[serde(rename = "2d")]
    TwoD,
    /// 3-D LiDAR: points in space.
    #[serde(rename = "3d")]
    ThreeD,
}

impl LaserKind {
    /// `1d`, `2d` or `3d`.
    pub fn as_str(self) -> &'static str {
        match self {
            LaserKind::OneD => "1d",
            LaserKind::TwoD => "2d",
            LaserKind::ThreeD => "3d",
        }
    }
}

impl std::fmt::Display for LaserKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for LaserKind {
    type Err = crate::error::Error;
    fn from_str(s: &str) -> crate::error::Result<Self> {
        match s {
            "1d" => Ok(LaserKind::OneD),
            "2d" => Ok(LaserKind::TwoD),
            "3d" => Ok(LaserKind::ThreeD),
            _ => Err(crate::error::Error::Invalid(format!(
                "laser kind '{s}': expected 1d, 2d or 3d"
            ))),
        }
    }
}

/// A 1-D beam: origin and direction in the camera frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Beam {
    /// Origin (range zero point), mm, camera frame.
    pub origin: Vector3<f64>,
    /// Unit direction, camera frame, pointing away from the rig.
    pub direction: Vector3<f64>,
}

impl Beam {
    /// A beam from `origin` along `direction` (normalised here).
    pub fn new(origin: Vector3<f64>, direction: Vector3<f64>) -> Self {
        Self {
            origin,
            direction: direction.normalize(),
        }
    }

    /// Point at range `rho` along the beam.
    pub fn point(&self, rho: f64) -> Vector3<f64> {
        self.origin + self.direction * rho
    }

    /// Range at which the beam meets the plane `(n, p)`; `None` if parallel.
    pub fn hit(&self, n: &Vector3<f64>, p: &Vector3<f64>) -> Option<f64> {
        crate::geometry::lines::ray_plane(&self.origin, &self.direction, n, p)
    }

    /// Laser-to-camera rotation under the convention above (`X_c = R X_l + t`).
    pub fn rotation(&self) -> Matrix3<f64> {
        let d = self.direction;
        let mut x = Vector3::y().cross(&d);
        if x.norm() < 1e-9 {
            // beam along the camera's y axis: fall back to Z_c x d
            x = Vector3::z().cross(&d);
        }
        let x = x.normalize();
        let y = d.cross(&x);
        Matrix3::from_columns(&[x, y, d])
    }

    /// Angle between two beams' directions, degrees.
    pub fn angle_deg(&self, other: &Beam) -> f64 {
        self.direction
            .dot(&other.direction)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convention_identity_on_axis() {
        let b = Beam::new(Vector3::new(50.0, 0.0, 0.0), Vector3::z());
        assert!((b.rotation() - Matrix3::identity()).norm() < 1e-12);
        let b = Beam::new(Vector3::zeros(), Vector3::new(0.1, -0.2, 1.0));
        let r = b.rotation();
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        assert!((r.column(2) - b.direction).norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }
}
