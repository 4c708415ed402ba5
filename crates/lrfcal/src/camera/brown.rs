//! Brown-Conrady distortion as OpenCV writes it (`k1, k2, p1, p2, k3`), on normalised coordinates.
//! Used for the paper's Table-4 comparison ("Zhang's method") and for exports to tools that have
//! no division model.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Brown-Conrady coefficients (OpenCV's `k1, k2, p1, p2, k3`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Brown {
    /// Radial, `r^2`.
    pub k1: f64,
    /// Radial, `r^4`.
    pub k2: f64,
    /// Tangential (decentering), first.
    pub p1: f64,
    /// Tangential (decentering), second.
    pub p2: f64,
    /// Radial, `r^6`.
    pub k3: f64,
}

impl Brown {
    /// OpenCV's order: `[k1, k2, p1, p2, k3]`.
    pub fn coeffs(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// From OpenCV's order `[k1, k2, p1, p2, k3]`.
    pub fn from_coeffs(c: [f64; 5]) -> Self {
        Self {
            k1: c[0],
            k2: c[1],
            p1: c[2],
            p2: c[3],
            k3: c[4],
        }
    }

    /// Distort normalised coordinates `(x/z, y/z)`.
    pub fn distort(&self, n: &Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Undistort normalised coordinates by Gauss-Newton on the 2x2 system (converges in a few
    /// steps inside the model's monotonic region). `None` if it does not converge.
    pub fn undistort(&self, d: &Vector2<f64>) -> Option<Vector2<f64>> {
        let mut n = *d;
        for _ in 0..50 {
            let f = self.distort(&n) - d;
            if f.norm() < 1e-14 {
                return Some(n);
            }
            let h = 1e-7;
            let jx = (self.distort(&(n + Vector2::new(h, 0.0))) - self.distort(&n)) / h;
            let jy = (self.distort(&(n + Vector2::new(0.0, h))) - self.distort(&n)) / h;
            let j = nalgebra::Matrix2::from_columns(&[jx, jy]);
            let step = j.try_inverse()? * f;
            n -= step;
            if !n.x.is_finite() {
                return None;
            }
        }
        ((self.distort(&n) - d).norm() < 1e-9).then_some(n)
    }
}
