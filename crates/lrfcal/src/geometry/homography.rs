//! Homographies board plane -> image (paper eq. 4) by the normalised DLT, and the Hartley
//! normalisation shared with the distortion-centre estimate.

use nalgebra::{DMatrix, Matrix3, Vector2};

/// Similarity `T` that moves points to zero mean and mean distance sqrt(2) (Hartley).
pub fn normalizing_transform(pts: &[Vector2<f64>]) -> Matrix3<f64> {
    let n = pts.len().max(1) as f64;
    let c = pts.iter().fold(Vector2::zeros(), |a, p| a + p) / n;
    let d = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / n;
    let s = if d > 1e-12 {
        std::f64::consts::SQRT_2 / d
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
}

/// `H (p, 1)` dehomogenised.
pub fn apply(h: &Matrix3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    let q = h * nalgebra::Vector3::new(p.x, p.y, 1.0);
    Vector2::new(q.x / q.z, q.y / q.z)
}

/// Null vector of `A` (right singular vector of the smallest singular value) and the two smallest
/// singular values `(s_min, s_next)`, for conditioning checks.
pub fn null_vector(a: &DMatrix<f64>) -> (Vec<f64>, f64, f64) {
    // SVD of A itself (not A^T A, which squares the condition number). A wide matrix is padded
    // with zero rows so the SVD has all right singular vectors.
    let n = a.ncols();
    let a = if a.nrows() < n {
        a.clone().insert_rows(a.nrows(), n - a.nrows(), 0.0)
    } else {
        a.clone()
    };
    let svd = a.svd(false, true);
    let Some(vt) = svd.v_t else {
        return (vec![0.0; n], 0.0, 0.0);
    };
    let s = &svd.singular_values;
    let mut idx: Vec<usize> = (0..s.len()).collect();
    idx.sort_by(|&i, &j| s[i].total_cmp(&s[j]));
    let v = vt.row(idx[0]).iter().copied().collect();
    (v, s[idx[0]], s[idx[1]])
}

/// DLT homography from `>= 4` correspondences `(board xy, pixel)`, normalised on both sides.
pub fn dlt(board: &[Vector2<f64>], img: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    if board.len() < 4 || board.len() != img.len() {
        return None;
    }
    let tb = normalizing_transform(board);
    let ti = normalizing_transform(img);
    let mut a = DMatrix::zeros(2 * board.len(), 9);
    for (k, (b, x)) in board.iter().zip(img).enumerate() {
        let b = apply(&tb, b);
        let x = apply(&ti, x);
        let row0 = [-b.x, -b.y, -1.0, 0.0, 0.0, 0.0, x.x * b.x, x.x * b.y, x.x];
        let row1 = [0.0, 0.0, 0.0, -b.x, -b.y, -1.0, x.y * b.x, x.y * b.y, x.y];
        for j in 0..9 {
            a[(2 * k, j)] = row0[j];
            a[(2 * k + 1, j)] = row1[j];
        }
    }
    let (h, _, _) = null_vector(&a);
    let hn = Matrix3::from_row_slice(&h);
    let h = ti.try_inverse()? * hn * tb;
    let s = h[(2, 2)];
    Some(if s.abs() > 1e-15 { h / s } else { h })
}
