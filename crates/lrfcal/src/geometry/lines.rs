//! 3-D lines and planes: line fit (SVD of centred points, paper eq. 32) and ray-plane intersection.

use nalgebra::{Matrix3, Vector3};

/// Centroid and scatter matrix `sum (p - c)(p - c)^T` of points (zeros for none): the matrix
/// whose principal axes give the line (paper eq. 32) and plane fits.
pub fn centred_scatter(pts: &[Vector3<f64>]) -> (Vector3<f64>, Matrix3<f64>) {
    let c = pts.iter().fold(Vector3::zeros(), |a, p| a + p) / pts.len().max(1) as f64;
    let mut m = Matrix3::zeros();
    for p in pts {
        let d = p - c;
        m += d * d.transpose();
    }
    (c, m)
}

/// Least-squares 3-D line through points: `(centroid, unit direction)`; the direction is the
/// principal axis of the centred points. `None` for fewer than 2 distinct points.
pub fn fit_line(pts: &[Vector3<f64>]) -> Option<(Vector3<f64>, Vector3<f64>)> {
    if pts.len() < 2 {
        return None;
    }
    let (c, m) = centred_scatter(pts);
    let eig = m.symmetric_eigen();
    let i = eig.eigenvalues.imax();
    if eig.eigenvalues[i] <= 1e-18 {
        return None;
    }
    Some((c, eig.eigenvectors.column(i).into_owned()))
}

/// Intersection of the ray `o + s v` with the plane through `p` with normal `n`: `Some(s)`.
pub fn ray_plane(
    o: &Vector3<f64>,
    v: &Vector3<f64>,
    n: &Vector3<f64>,
    p: &Vector3<f64>,
) -> Option<f64> {
    let den = n.dot(v);
    if den.abs() < 1e-12 * v.norm() {
        return None;
    }
    Some(n.dot(&(p - o)) / den)
}

/// Two unit vectors completing `d` to an orthonormal basis.
pub fn tangent_basis(d: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = if d.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let b1 = d.cross(&a).normalize();
    let b2 = d.cross(&b1);
    (b1, b2)
}
