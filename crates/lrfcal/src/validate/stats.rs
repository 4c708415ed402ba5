//! Small statistics helpers: chi-square tail, robust scale, sample standard deviation.

use nalgebra::{DMatrix, DVector};

/// Median (NaN for an empty slice).
pub fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Robust standard deviation `1.4826 * MAD` (consistent for a Gaussian) and the median.
pub fn robust_scale(v: &[f64]) -> (f64, f64) {
    let m = median(v);
    let dev: Vec<f64> = v.iter().map(|x| (x - m).abs()).collect();
    (m, 1.4826 * median(&dev))
}

/// Sample standard deviation (n - 1); NaN below 2 values.
pub fn std_dev(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Root mean square; `None` when empty.
pub fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

/// `ln Gamma(x)` for x > 0 (also used by the outlier tests, `refine::robust`).
pub(crate) fn ln_gamma(x: f64) -> f64 {
    // Lanczos (g = 7, n = 9), |error| < 1e-13 for x > 0.5
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised upper incomplete gamma `Q(a, x)` (series below `a + 1`, Lentz continued fraction
/// above).
fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let lg = ln_gamma(a);
    if x < a + 1.0 {
        let (mut sum, mut del, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..500 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - lg).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..500 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - lg).exp() * h
    }
}

/// Chi-square survival function `P(X > x)` for `dof` degrees of freedom (the p-value of a
/// likelihood-ratio statistic `x`).
pub fn chi2_sf(x: f64, dof: usize) -> f64 {
    if dof == 0 || !x.is_finite() {
        return if x.is_finite() { 1.0 } else { 0.0 };
    }
    gamma_q(dof as f64 / 2.0, x.max(0.0) / 2.0).clamp(0.0, 1.0)
}

/// Mahalanobis form `d^T C^+ d` with the pseudo-inverse over the eigenvalues above
/// `1e-10 * max`; returns `(value, rank)`. Non-finite entries give `None`.
pub fn mahalanobis(d: &DVector<f64>, c: &DMatrix<f64>) -> Option<(f64, usize)> {
    if d.iter().any(|x| !x.is_finite()) || c.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let sym = (c + c.transpose()) * 0.5;
    let e = sym.symmetric_eigen();
    let max = e.eigenvalues.iter().copied().fold(0.0, f64::max);
    if max <= 0.0 {
        return None;
    }
    let (mut q, mut rank) = (0.0, 0);
    for k in 0..e.eigenvalues.len() {
        let l = e.eigenvalues[k];
        if l > 1e-10 * max {
            let p = e.eigenvectors.column(k).dot(d);
            q += p * p / l;
            rank += 1;
        }
    }
    Some((q, rank))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_tail_matches_closed_forms() {
        for x in [0.1, 1.0, 3.84, 10.0, 30.0] {
            // dof 2: exp(-x/2)
            assert!((chi2_sf(x, 2) - (-x / 2.0f64).exp()).abs() < 1e-10, "x {x}");
            // dof 4: exp(-x/2) (1 + x/2)
            let want = (-x / 2.0f64).exp() * (1.0 + x / 2.0);
            assert!((chi2_sf(x, 4) - want).abs() < 1e-10, "x {x}");
        }
        // dof 1 at the 95% point
        assert!((chi2_sf(3.841_458_820_694_124, 1) - 0.05).abs() < 1e-9);
        assert!((chi2_sf(6.634_896_601_021_214, 1) - 0.01).abs() < 1e-9);
    }

    #[test]
    fn robust_scale_of_gaussian_like() {
        let v = [-1.0, -0.5, 0.0, 0.5, 1.0, 100.0];
        let (m, s) = robust_scale(&v);
        assert!((m - 0.25).abs() < 1e-12);
        assert!(s > 0.5 && s < 2.0);
    }
}
