//! The decision against "no spot": the false-alarm threshold and the model-error floor.

/// Threshold on [`Spot::score`] for a false-alarm rate `alpha` per image when the search
/// tried `cells` positions in each of `channels` channels: the one-sided normal quantile at
/// `alpha / (cells channels)` (Bonferroni; the amplitude's t statistic of the fit is ~N(0, 1)
/// under "no spot" at a given position, and the search picks the largest of `cells` of them).
/// `cells` counts every 2x2 block searched, so neighbouring (correlated) positions are counted
/// as independent: conservative.
pub fn threshold(alpha: f64, cells: usize, channels: usize) -> f64 {
    let a = (alpha / (cells.max(1) * channels.max(1)) as f64).clamp(1e-300, 0.5);
    // upper tail of N(0, 1): erfc from Numerical Recipes' erfcc (relative error < 1.2e-7
    // everywhere, also in the far tail), solved by bisection
    let tail = |z: f64| {
        let x = z / std::f64::consts::SQRT_2;
        let t = 1.0 / (1.0 + 0.5 * x);
        let e = t
            * (-x * x - 1.26551223
                + t * (1.00002368
                    + t * (0.37409196
                        + t * (0.09678418
                            + t * (-0.18628806
                                + t * (0.27886807
                                    + t * (-1.13520398
                                        + t * (1.48851587
                                            + t * (-0.82215223 + t * 0.17087277)))))))))
                .exp();
        0.5 * e
    };
    let (mut lo, mut hi) = (0.0f64, 40.0f64);
    for _ in 0..80 {
        let m = 0.5 * (lo + hi);
        if tail(m) > a {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}

/// Share of the checker contrast taken as the model error of the albedo prediction in the
/// test against "no spot" (sharpening halos, JPEG ringing, print texture: on the real
/// `opencv-left` photos, which have no laser, blobs at edges and corners scored 7-12 against
/// a threshold of 5.6 with the residual noise alone).
const MISFIT: f64 = 0.03;

/// Factor on the amplitude's variance for the test: `(s2 + (MISFIT contrast)^2) / s2`.
pub(super) fn misfit_inflation(s2: f64, contrast: f64) -> f64 {
    (s2 + (MISFIT * contrast).powi(2)) / s2
}
