//! Shared by the spot examples (`spot_study`, `spot_variation`): the information of a clipped
//! (censored) Gaussian observation, for their Cramer-Rao bounds.

/// Standard normal pdf and cdf (Abramowitz-Stegun 7.1.26 erf, |error| < 1.5e-7).
fn phi(z: f64) -> (f64, f64) {
    let pdf = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.3275911 * x);
    let poly = t
        * (0.254829592
            + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    let erf = 1.0 - poly * (-x * x).exp();
    let cdf = if z >= 0.0 {
        0.5 * (1.0 + erf)
    } else {
        0.5 * (1.0 - erf)
    };
    (pdf, cdf)
}

/// Fisher information (per sigma^-2) of one observation clipped at `c` about its mean `mu`.
pub fn censored_weight(mu: f64, c: f64, sigma: f64) -> f64 {
    let z = (c - mu) / sigma;
    let (p, cdf) = phi(z);
    let tail = (1.0 - cdf).max(1e-300);
    (cdf - z * p + p * p / tail).clamp(0.0, 1.0)
}
