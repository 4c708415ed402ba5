//! Which directions of the extrinsic the views determine.
//!
//! The information of the 6-DOF extrinsic is the Schur complement of the joint normal matrix
//! `J^T W J` (corners and point-to-plane residuals, [`super::problem`]) after eliminating the
//! board poses and the camera (and range-model) parameters: `I_e = S_ee - S_eo S_oo^+ S_oe`, in
//! (rotation vector rad, translation mm), divided by the variance factor as the covariance is
//! multiplied by it. Its eigen-decomposition, with the rotation scaled by a lever (the median
//! board distance: a rotation `w` moves a board point by about `lever * w`), names the directions
//! with no usable information: an eigenvalue whose std exceeds [`max_std_mm`] (half the pattern's
//! diagonal) or is not positive.
//! Example: every board vertical and a horizontal 2-D scan plane: `n . (R p + t) = d` does not
//! change with `t_y` nor with rotations about the horizontal axes (`n . (w x p) = w . (p x n)`
//! and `p x n` is vertical), so the scanner's height, pitch and roll are not observed.

use crate::refine::lm::Normal;
use nalgebra::{DMatrix, Matrix6, Vector3, Vector6};

/// A direction whose std (mm at the lever) exceeds half the printed pattern's diagonal (at
/// least this many mm) is not determined: the views cannot place the scanner within the board's
/// own size along it.
pub const MIN_MAX_STD_MM: f64 = 100.0;

/// The std limit of [`undetermined`] for a board.
pub fn max_std_mm(board: &crate::obs::Board) -> f64 {
    let w = (board.cols + 1) as f64 * board.square_mm;
    let h = (board.rows + 1) as f64 * board.square_mm;
    (0.5 * w.hypot(h)).max(MIN_MAX_STD_MM)
}

/// Information matrix of the extrinsic `(rotation vector rad, translation mm)`; `i_er` is the
/// first extrinsic slot (CGR increment, 3, then translation, 3) of the global parameters.
pub fn extrinsic_information(ne: &Normal, fixed: &[bool], i_er: usize, vf: f64) -> Matrix6<f64> {
    let n = ne.a.nrows();
    let mut s = ne.a.clone();
    for bl in &ne.blocks {
        let ci = match bl.c.cholesky() {
            Some(c) => c.inverse(),
            None => {
                bl.c.pseudo_inverse(1e-12 * bl.c.norm().max(1e-300))
                    .unwrap_or_default()
            }
        };
        s -= &bl.b * ci * bl.b.transpose();
    }
    let ext: Vec<usize> = (i_er..i_er + 6).collect();
    let oth: Vec<usize> = (0..n)
        .filter(|k| !ext.contains(k) && !fixed.get(*k).copied().unwrap_or(false))
        .collect();
    let see = DMatrix::from_fn(6, 6, |i, j| s[(ext[i], ext[j])]);
    let mut info = see;
    if !oth.is_empty() {
        let soo = DMatrix::from_fn(oth.len(), oth.len(), |i, j| s[(oth[i], oth[j])]);
        let seo = DMatrix::from_fn(6, oth.len(), |i, j| s[(ext[i], oth[j])]);
        // Jacobi-scaled pseudo-inverse (the camera slots differ by orders of magnitude)
        let d: Vec<f64> = (0..oth.len())
            .map(|k| {
                let x = soo[(k, k)];
                if x > 0.0 {
                    1.0 / x.sqrt()
                } else {
                    1.0
                }
            })
            .collect();
        let sc = DMatrix::from_fn(oth.len(), oth.len(), |i, j| soo[(i, j)] * d[i] * d[j]);
        if let Ok(p) = sc.pseudo_inverse(1e-12) {
            let pinv = DMatrix::from_fn(oth.len(), oth.len(), |i, j| p[(i, j)] * d[i] * d[j]);
            info -= &seo * pinv * seo.transpose();
        }
    }
    let vf = if vf.is_finite() && vf > 0.0 { vf } else { 1.0 };
    // CGR increment = rotation vector / 2
    Matrix6::from_fn(|i, j| {
        let a = if i < 3 { 0.5 } else { 1.0 };
        let b = if j < 3 { 0.5 } else { 1.0 };
        info[(i, j)] * a * b / vf
    })
}

/// An undetermined direction: unit vector in `(lever * rotation vector, translation)` and its
/// std (mm at the lever; infinite when there is no information at all).
#[derive(Clone, Debug)]
pub struct Weak {
    /// Unit direction in `(lever * rotation vector (mm), translation (mm))`.
    pub dir: Vector6<f64>,
    /// Std along it (mm at the lever; infinite: no information).
    pub std_mm: f64,
}

/// Directions of the extrinsic with no usable information (see the module doc).
pub fn undetermined(info: &Matrix6<f64>, lever_mm: f64, max_std: f64) -> Vec<Weak> {
    let l = lever_mm.max(1.0);
    let u = Matrix6::from_fn(|i, j| {
        let a = if i < 3 { 1.0 / l } else { 1.0 };
        let b = if j < 3 { 1.0 / l } else { 1.0 };
        info[(i, j)] * a * b
    });
    if !u.iter().all(|x| x.is_finite()) {
        return vec![Weak {
            dir: Vector6::zeros(),
            std_mm: f64::INFINITY,
        }];
    }
    let u = (u + u.transpose()) * 0.5;
    let e = u.symmetric_eigen();
    let lmax = e.eigenvalues.max().max(0.0);
    let mut out = vec![];
    for k in 0..6 {
        let lam = e.eigenvalues[k];
        let std = if lam > 1e-12 * lmax && lam > 0.0 {
            1.0 / lam.sqrt()
        } else {
            f64::INFINITY
        };
        if std > max_std {
            out.push(Weak {
                dir: e.eigenvectors.column(k).into_owned(),
                std_mm: std,
            });
        }
    }
    out
}

const AXIS: [&str; 3] = ["X", "Y", "Z"];

/// Names of the undetermined directions: a coordinate (rotation about / translation along a
/// camera axis) is named when >= 90 % of it lies in the undetermined subspace, else the mixed
/// directions are given as vectors.
pub fn names(weak: &[Weak]) -> Vec<String> {
    if weak.iter().any(|w| w.dir.norm() == 0.0) {
        return vec!["the whole extrinsic (its information is not finite)".into()];
    }
    let mut out = vec![];
    let mut covered = 0.0;
    for k in 0..6 {
        let proj: f64 = weak.iter().map(|w| w.dir[k].powi(2)).sum();
        if proj >= 0.9 {
            covered += 1.0;
            out.push(if k < 3 {
                format!(
                    "rotation about camera {} ({})",
                    AXIS[k],
                    ["pitch", "yaw", "roll"][k]
                )
            } else {
                format!(
                    "translation along camera {}{}",
                    AXIS[k - 3],
                    if k == 4 { " (the scanner height)" } else { "" }
                )
            });
        }
    }
    if covered < weak.len() as f64 {
        for w in weak {
            let r = Vector3::new(w.dir[0], w.dir[1], w.dir[2]);
            let t = Vector3::new(w.dir[3], w.dir[4], w.dir[5]);
            out.push(format!(
                "the combination rotation ({:.2}, {:.2}, {:.2}) x lever + translation ({:.2}, {:.2}, {:.2}) (std {})",
                r.x,
                r.y,
                r.z,
                t.x,
                t.y,
                t.z,
                if w.std_mm.is_finite() {
                    format!("{:.0} mm", w.std_mm)
                } else {
                    "infinite".into()
                }
            ));
        }
    }
    out
}

/// What to do: the camera axis that every board normal is (nearly) perpendicular to, when there
/// is one, tells how to turn the board.
pub fn fix_hint(normals: &[Vector3<f64>]) -> String {
    if normals.is_empty() {
        return "add views with the board in the scan".into();
    }
    let mut m = nalgebra::Matrix3::zeros();
    for n in normals {
        m += n * n.transpose();
    }
    let e = m.symmetric_eigen();
    let k = e.eigenvalues.imin();
    let a = e.eigenvectors.column(k).into_owned();
    let spread = (e.eigenvalues[k].max(0.0) / e.eigenvalues.max().max(1e-300)).sqrt();
    if spread < 0.2 {
        let (i, _) = a.iamax_full();
        let (ax, how) = match i {
            1 => ("Y", "tilt the board forward or back (about a horizontal axis) by 20 degrees or more in some views, so that its normal points partly up or down"),
            0 => ("X", "turn the board left or right (about a vertical axis) by 20 degrees or more in some views"),
            _ => ("Z", "turn the board so that it faces the camera at different angles"),
        };
        format!(
            "every board normal is nearly perpendicular to camera {ax} ({:.2}, {:.2}, {:.2}) (spread {spread:.3}): {how}",
            a.x, a.y, a.z
        )
    } else {
        "add views with other board orientations and positions".into()
    }
}
