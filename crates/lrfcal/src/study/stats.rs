//! Statistics of a study point: efficiency ratios against the Cramer-Rao bound with confidence
//! intervals, and the expected error of an efficient estimator.
//!
//! Definitions (per column, over the trials of one point where the estimator succeeded):
//! - **RMS ratio** `r = sqrt(sum_i |e_i|^2 / sum_i tr(S_i))`, with `e_i` the signed error (a scalar
//!   for fu, fv, u0, v0; the 3-D origin error for E_t; the 2-D tangent error of the direction for
//!   E_R) and `S_i` the bound's covariance of that quantity at trial `i`'s true parameters.
//!   `r = 1` is an efficient estimator.
//! - **95 % interval** on `r`: if `e_i ~ N(0, rho^2 S_i)`, `sum |e_i|^2 / rho^2` is a weighted sum of
//!   chi-square(1) variables; Satterthwaite's approximation makes it `(T / k) chi2_k` with
//!   `T = sum tr S_i`, `k = T^2 / sum tr(S_i^2)` (k = n for equal scalar variances), so
//!   `rho` lies in `[r sqrt(k / q_0.975), r sqrt(k / q_0.025)]`. Chi-square quantiles by
//!   Wilson-Hilferty (accurate to < 1 % for k >= 10).
//! - **Mean ratio**: mean |e_i| over the mean over trials of `E|N(0, S_i)|` (`sqrt(2/pi) sd` for a
//!   scalar; by a fixed set of Gaussian samples for the 2-D and 3-D norms). This compares the
//!   paper's statistic (the average error) with what an efficient estimator would average.

use nalgebra::{DMatrix, Matrix2, Matrix3};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;
use std::sync::OnceLock;

/// Standard normal quantile at 0.975.
const Z975: f64 = 1.959_963_984_540_054;

/// Chi-square quantile at probability `p` in {0.025, 0.975} with `k` degrees of freedom
/// (Wilson-Hilferty).
fn chi2_quantile(k: f64, upper: bool) -> f64 {
    let z = if upper { Z975 } else { -Z975 };
    let a = 2.0 / (9.0 * k);
    (k * (1.0 - a + z * a.sqrt()).powi(3)).max(1e-12)
}

/// 95 % confidence interval of an RMS ratio `r` from `k` effective degrees of freedom.
pub fn ratio_ci(r: f64, k: f64) -> [f64; 2] {
    if k.is_nan() || k <= 0.0 || !r.is_finite() {
        return [f64::NAN, f64::NAN];
    }
    [
        r * (k / chi2_quantile(k, true)).sqrt(),
        r * (k / chi2_quantile(k, false)).sqrt(),
    ]
}

fn samples() -> &'static [[f64; 3]] {
    static S: OnceLock<Vec<[f64; 3]>> = OnceLock::new();
    S.get_or_init(|| {
        let mut rng = Pcg64::seed_from_u64(0x5eed_cafe);
        (0..8192)
            .map(|_| {
                [
                    StandardNormal.sample(&mut rng),
                    StandardNormal.sample(&mut rng),
                    StandardNormal.sample(&mut rng),
                ]
            })
            .collect()
    })
}

/// `E|x|` for `x ~ N(0, diag(eig))` (the eigenvalues of a covariance), by a fixed set of 8192
/// Gaussian samples (deterministic; relative error ~0.5 %). Up to 3 dimensions.
pub fn expected_norm(eig: &[f64]) -> f64 {
    let s = samples();
    let e: Vec<f64> = eig.iter().map(|v| v.max(0.0)).collect();
    let sum: f64 = s
        .iter()
        .map(|z| {
            e.iter()
                .zip(z.iter())
                .map(|(l, zk)| l * zk * zk)
                .sum::<f64>()
                .sqrt()
        })
        .sum();
    sum / s.len() as f64
}

/// Moments of a covariance block used by the statistics: `tr S`, `tr S^2`, `E|N(0, S)|`.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoundMoments {
    /// `tr S`.
    pub trace: f64,
    /// `tr S^2`.
    pub trace_sq: f64,
    /// `E|N(0, S)|`, the mean length of an error of covariance `S`.
    pub mean_norm: f64,
}

impl BoundMoments {
    /// A scalar of variance `v`, scaled by `k` (display units).
    pub fn scalar(v: f64, k: f64) -> Self {
        let v = v.max(0.0) * k * k;
        Self {
            trace: v,
            trace_sq: v * v,
            mean_norm: (2.0 * v / std::f64::consts::PI).sqrt(),
        }
    }
    /// A 3x3 covariance block, scaled by `k`.
    pub fn mat3(m: &Matrix3<f64>, k: f64) -> Self {
        Self::block(DMatrix::from_column_slice(3, 3, m.as_slice()), k)
    }
    /// A 2x2 covariance block, scaled by `k`.
    pub fn mat2(m: &Matrix2<f64>, k: f64) -> Self {
        Self::block(DMatrix::from_column_slice(2, 2, m.as_slice()), k)
    }
    fn block(m: DMatrix<f64>, k: f64) -> Self {
        let m = m.symmetric_part() * (k * k);
        let eig = m.symmetric_eigenvalues();
        Self {
            trace: m.trace(),
            trace_sq: (&m * &m).trace(),
            mean_norm: expected_norm(eig.as_slice()),
        }
    }
}

/// Summary of one column (one error kind) of one estimator at one point.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ColumnStats {
    /// Trials that entered.
    pub n: usize,
    /// Mean error (the paper's statistic), display units.
    pub mean: f64,
    /// Standard deviation of the error over the trials (the spread).
    pub sd: f64,
    /// RMS error.
    pub rms: f64,
    /// sqrt(mean tr S) over the same trials: the RMS error of an efficient estimator.
    pub bound_rms: f64,
    /// Mean of E|N(0, S_i)| over the same trials: the mean error of an efficient estimator.
    pub bound_mean: f64,
    /// rms / bound_rms.
    pub ratio: f64,
    /// 95 % interval of the ratio.
    pub ci: [f64; 2],
    /// mean / bound_mean.
    pub mean_ratio: f64,
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    if x.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = x.iter().sum::<f64>() / n;
    let v = if x.len() > 1 {
        x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, v.sqrt())
}

/// Mean and sample standard deviation.
pub fn mean_and_sd(x: &[f64]) -> (f64, f64) {
    mean_sd(x)
}

/// Column statistics from per-trial absolute errors (norms) and, when available, the bound's
/// moments of the same trials (same length, same order).
pub fn column_stats(abs: &[f64], bound: Option<&[BoundMoments]>) -> ColumnStats {
    let (mean, sd) = mean_sd(abs);
    let n = abs.len();
    let rms = if n > 0 {
        (abs.iter().map(|a| a * a).sum::<f64>() / n as f64).sqrt()
    } else {
        f64::NAN
    };
    let (mut bound_rms, mut bound_mean, mut ratio, mut ci, mut mean_ratio) =
        (f64::NAN, f64::NAN, f64::NAN, [f64::NAN; 2], f64::NAN);
    if let Some(b) = bound.filter(|b| b.len() == n && n > 0) {
        let t: f64 = b.iter().map(|m| m.trace).sum();
        let t2: f64 = b.iter().map(|m| m.trace_sq).sum();
        bound_rms = (t / n as f64).sqrt();
        bound_mean = b.iter().map(|m| m.mean_norm).sum::<f64>() / n as f64;
        if bound_rms > 0.0 {
            ratio = rms / bound_rms;
            ci = ratio_ci(ratio, t * t / t2);
        }
        if bound_mean > 0.0 {
            mean_ratio = mean / bound_mean;
        }
    }
    ColumnStats {
        n,
        mean,
        sd,
        rms,
        bound_rms,
        bound_mean,
        ratio,
        ci,
        mean_ratio,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_quantiles_match_tables() {
        // chi2_{0.975}(100) = 129.56, chi2_{0.025}(100) = 74.22
        assert!((chi2_quantile(100.0, true) - 129.56).abs() < 0.2);
        assert!((chi2_quantile(100.0, false) - 74.22).abs() < 0.2);
        // chi2_{0.975}(10) = 20.48, chi2_{0.025}(10) = 3.247
        assert!((chi2_quantile(10.0, true) - 20.48).abs() < 0.15);
        assert!((chi2_quantile(10.0, false) - 3.247).abs() < 0.1);
    }

    #[test]
    fn expected_norm_of_known_cases() {
        // scalar: sqrt(2/pi); 2-D isotropic: sqrt(pi/2); 3-D isotropic: 2 sqrt(2/pi)
        let pi = std::f64::consts::PI;
        assert!((expected_norm(&[1.0]) - (2.0 / pi).sqrt()).abs() < 0.01);
        assert!((expected_norm(&[1.0, 1.0]) - (pi / 2.0).sqrt()).abs() < 0.01);
        assert!((expected_norm(&[1.0, 1.0, 1.0]) - 2.0 * (2.0 / pi).sqrt()).abs() < 0.015);
    }

    #[test]
    fn efficient_gaussian_errors_give_ratio_one() {
        let mut rng = Pcg64::seed_from_u64(7);
        let n = 4000;
        let sd = 2.0;
        let abs: Vec<f64> = (0..n)
            .map(|_| {
                let z: f64 = StandardNormal.sample(&mut rng);
                (sd * z).abs()
            })
            .collect();
        let b = vec![BoundMoments::scalar(sd * sd, 1.0); n];
        let c = column_stats(&abs, Some(&b));
        assert!((c.ratio - 1.0).abs() < 0.05, "{c:?}");
        assert!((c.mean_ratio - 1.0).abs() < 0.05, "{c:?}");
        assert!(c.ci[0] < 1.0 && c.ci[1] > 1.0, "{c:?}");
        // 100 trials: the interval is about +-14 %
        let ci = ratio_ci(1.0, 100.0);
        assert!(
            ci[0] > 0.85 && ci[0] < 0.9 && ci[1] > 1.12 && ci[1] < 1.2,
            "{ci:?}"
        );
    }
}
