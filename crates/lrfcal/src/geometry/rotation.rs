//! Rotations: Cayley-Gibbs-Rodrigues parameters (paper eq. 34) and projection onto SO(3).
//!
//! The refinement parameterises each rotation as `R = R_cgr(s) R_0` with `s = 0` at the current
//! estimate, so the CGR singularity at 180 degrees is never approached (a board upside down in the
//! image is a 180-degree rotation).

use nalgebra::{Matrix3, Vector3};
use num_dual::DualNum;

/// Rotation matrix of CGR parameters `s` (eq. 34), generic so the refinement can differentiate it.
pub fn cgr_to_matrix<T: DualNum<Primitive = f64> + Copy>(s: [T; 3]) -> [[T; 3]; 3] {
    let [a, b, c] = s;
    let one = T::from(1.0);
    let two = T::from(2.0);
    let n = one + a * a + b * b + c * c;
    let inv = n.recip();
    [
        [
            (one + a * a - b * b - c * c) * inv,
            (two * a * b - two * c) * inv,
            (two * a * c + two * b) * inv,
        ],
        [
            (two * a * b + two * c) * inv,
            (one - a * a + b * b - c * c) * inv,
            (two * b * c - two * a) * inv,
        ],
        [
            (two * a * c - two * b) * inv,
            (two * b * c + two * a) * inv,
            (one - a * a - b * b + c * c) * inv,
        ],
    ]
}

/// `f64` rotation matrix of CGR parameters.
pub fn cgr(s: &Vector3<f64>) -> Matrix3<f64> {
    let m = cgr_to_matrix([s.x, s.y, s.z]);
    Matrix3::from_fn(|i, j| m[i][j])
}

/// CGR parameters of a rotation (`s = axis * tan(angle / 2)`); `None` at 180 degrees.
pub fn matrix_to_cgr(r: &Matrix3<f64>) -> Option<Vector3<f64>> {
    let w = 1.0 + r.trace();
    if w <= 1e-12 {
        return None;
    }
    Some(
        Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        ) / w,
    )
}

/// Nearest rotation (Frobenius) to a 3x3 matrix, by SVD with a determinant fix.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    // Both factors were requested, so they are present; NaN (not a panic, not a plausible
    // rotation) if nalgebra ever returns without them.
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Matrix3::from_element(f64::NAN);
    };
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    u * d * vt
}

/// Angle of the rotation `a^T b` in degrees.
pub fn angle_between_deg(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let c = ((a.transpose() * b).trace() - 1.0) / 2.0;
    c.clamp(-1.0, 1.0).acos().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cgr_round_trip_and_orthonormal() {
        for s in [
            Vector3::new(0.1, -0.3, 0.7),
            Vector3::new(2.0, 1.0, -4.0),
            Vector3::zeros(),
        ] {
            let r = cgr(&s);
            assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            assert!((matrix_to_cgr(&r).unwrap() - s).norm() < 1e-10);
        }
    }
}
