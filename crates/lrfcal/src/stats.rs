//! Statistics shared by every stage: the one [`median`] of the crate (its even-length rule
//! documented there), robust scale, sample standard deviation, RMS, the chi-square tail and the
//! Mahalanobis form. A neutral module: `refine`, `calib`, `lrf`, `validate` and `study` use it and
//! it uses none of them.

#![warn(missing_docs)]

use nalgebra::{DMatrix, DVector};

/// A value [`median_mut`] can order: `f64` and `f32`, compared by `total_cmp` (a NaN sorts
/// above every number, so it never panics the sort).
pub trait Sample: Copy {
    /// Total order.
    fn cmp_total(&self, other: &Self) -> std::cmp::Ordering;
    /// The midpoint `(a + b) / 2`.
    fn midpoint_of(a: Self, b: Self) -> Self;
}

impl Sample for f64 {
    fn cmp_total(&self, other: &Self) -> std::cmp::Ordering {
        self.total_cmp(other)
    }
    fn midpoint_of(a: Self, b: Self) -> Self {
        0.5 * (a + b)
    }
}

impl Sample for f32 {
    fn cmp_total(&self, other: &Self) -> std::cmp::Ordering {
        self.total_cmp(other)
    }
    fn midpoint_of(a: Self, b: Self) -> Self {
        0.5 * (a + b)
    }
}

/// The median of `v`, reordering `v` (no allocation, O(n)); `None` when empty.
///
/// The even-length rule, the one of the whole crate: the mean of the two middle values
/// (`[1, 2, 3, 4]` -> 2.5), the textbook sample median, unbiased for a symmetric distribution
/// (the upper middle alone is biased up by half a gap, which shows in small samples such as a
/// handful of views).
pub fn median_mut<T: Sample>(v: &mut [T]) -> Option<T> {
    let n = v.len();
    if n == 0 {
        return None;
    }
    let k = n / 2;
    let (lower, upper, _) = v.select_nth_unstable_by(k, T::cmp_total);
    let upper = *upper;
    if n % 2 == 1 {
        return Some(upper);
    }
    let below = lower.iter().copied().max_by(T::cmp_total).unwrap_or(upper);
    Some(T::midpoint_of(below, upper))
}

/// The median of `v` ([`median_mut`]'s even-length rule: the mean of the two middle values);
/// NaN for an empty slice.
pub fn median(v: &[f64]) -> f64 {
    median_mut(&mut v.to_vec()).unwrap_or(f64::NAN)
}

/// [`median`] of an owned vector (reordered in place, no copy); NaN when empty.
pub fn median_owned(mut v: Vec<f64>) -> f64 {
    median_mut(&mut v).unwrap_or(f64::NAN)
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
    fn median_takes_the_mean_of_the_two_middles_for_even_lengths() {
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[5.0, 1.0, 3.0]), 3.0);
        assert_eq!(median(&[7.0]), 7.0);
        assert!(median(&[]).is_nan());
        // duplicates at the middle
        assert_eq!(median(&[1.0, 2.0, 2.0, 9.0]), 2.0);
        let mut f = [3.0f32, 1.0, 4.0, 2.0];
        assert_eq!(median_mut(&mut f), Some(2.5));
        // a NaN does not panic; it sorts above the numbers
        assert_eq!(median(&[f64::NAN, 1.0, 2.0]), 2.0);
        // against a sort, on every length up to 9
        for n in 1..10usize {
            let v: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64).collect();
            let mut s = v.clone();
            s.sort_by(f64::total_cmp);
            let want = if n % 2 == 1 {
                s[n / 2]
            } else {
                0.5 * (s[n / 2 - 1] + s[n / 2])
            };
            assert_eq!(median(&v), want, "n {n}");
        }
    }

    #[test]
    fn robust_scale_of_gaussian_like() {
        let v = [-1.0, -0.5, 0.0, 0.5, 1.0, 100.0];
        let (m, s) = robust_scale(&v);
        assert!((m - 0.25).abs() < 1e-12);
        assert!(s > 0.5 && s < 2.0);
    }
}
