//! Whitening of the spot residuals by their 2x2 pixel covariances (the spot fit's, issue 15):
//! the weight matrix of eq. 33's spot term.

/// `sqrt(det)` of a 2x2 covariance when it is a usable one (finite, positive definite).
fn cov_size(c: &[[f64; 2]; 2]) -> Option<f64> {
    let (a, b, d) = (c[0][0], 0.5 * (c[0][1] + c[1][0]), c[1][1]);
    let det = a * d - b * b;
    (a.is_finite() && b.is_finite() && d.is_finite() && a > 0.0 && det > 0.0).then(|| det.sqrt())
}

/// `L^-1` of a 2x2 covariance divided by `k` (`L L^T = cov / k`); identity if it is not positive
/// definite or absent.
pub fn whitener(cov: Option<[[f64; 2]; 2]>, k: f64) -> [[f64; 2]; 2] {
    let id = [[1.0, 0.0], [0.0, 1.0]];
    let Some(c) = cov else { return id };
    if cov_size(&c).is_none() || !(k > 0.0 && k.is_finite()) {
        return id;
    }
    let (a, b, d) = (c[0][0] / k, 0.5 * (c[0][1] + c[1][0]) / k, c[1][1] / k);
    let l11 = a.sqrt();
    let l21 = b / l11;
    let l22 = (d - l21 * l21).max(1e-12).sqrt();
    [[1.0 / l11, 0.0], [-l21 / (l11 * l22), 1.0 / l22]]
}

/// `L^-1` of a 2x2 covariance scaled to unit determinant (its shape only; identity if it is not
/// positive definite or absent).
pub fn shape_whitener(cov: Option<[[f64; 2]; 2]>) -> [[f64; 2]; 2] {
    let k = cov.as_ref().and_then(cov_size).unwrap_or(1.0);
    whitener(cov, k)
}

/// The spot whiteners of a set: each known `laser_px_cov` over the set's reference size
/// `k = median sqrt(det)` of the known ones, so the relative weights of the spots are their
/// covariances' (the weight matrix of eq. 33's spot term is `Sigma_i^-1 / s^2` with the group's
/// variance factor `s^2 = (k w_spot^-2)`, estimated from the data). A spot without a covariance
/// is taken as the typical one (`k I`).
pub fn spot_whiteners(covs: &[Option<[[f64; 2]; 2]>]) -> Vec<[[f64; 2]; 2]> {
    let mut sizes: Vec<f64> = covs.iter().flatten().filter_map(cov_size).collect();
    sizes.sort_by(f64::total_cmp);
    let k = if sizes.is_empty() {
        1.0
    } else {
        0.5 * (sizes[(sizes.len() - 1) / 2] + sizes[sizes.len() / 2])
    };
    covs.iter().map(|c| whitener(*c, k)).collect()
}
