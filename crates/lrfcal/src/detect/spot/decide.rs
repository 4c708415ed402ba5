//! The decision against "no spot": the false-alarm threshold and the model-error floor.

/// Threshold on [`Spot::score`] for a false-alarm rate `alpha` per image when the search
/// tried `cells` positions in each of `channels` channels: the one-sided normal quantile at
/// `alpha / (cells channels)` (Bonferroni; the amplitude's t statistic of the fit is ~N(0, 1)
/// under "no spot" at a given position, and the search picks the largest of `cells` of them).
/// `cells` counts every 2x2 block searched, so neighbouring (correlated) positions are counted
/// as independent: conservative.
pub fn threshold(alpha: f64, cells: usize, channels: usize) -> f64 {
    let a = (alpha / (cells.max(1) * channels.max(1)) as f64).clamp(1e-300, 0.5);
    let la = a.ln();
    let (mut lo, mut hi) = (0.0f64, 40.0f64);
    for _ in 0..80 {
        let m = 0.5 * (lo + hi);
        if ln_upper_tail(m) > la {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}

/// `ln Q(z)`, `Q(z) = P(N(0, 1) > z)`, accurate far into both tails: erfc from Numerical
/// Recipes' erfcc (relative error < 1.2e-7 everywhere), kept in log form for large `z`.
pub(super) fn ln_upper_tail(z: f64) -> f64 {
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.5 * x);
    // ln erfc(x) for x >= 0
    let ln_erfc = t.ln()
        + (-x * x - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398
                                    + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))));
    let ln_q_pos = ln_erfc - std::f64::consts::LN_2;
    if z >= 0.0 {
        ln_q_pos
    } else {
        // Q(z) = 1 - Q(-z)
        (-ln_q_pos.exp()).ln_1p()
    }
}

/// The censored observation "at least `c`" of a Gaussian of mean `mu` and sd `sigma`, as a
/// least-squares term: its cost `-2 sigma^2 ln Q(z)`, `z = (c - mu) / sigma` (the same scale
/// as a squared residual; it tends to `(mu - c)^2` for `mu << c` and to 0 for `mu >> c`),
/// the equivalent residual `-sigma lambda(z)` (half the cost's derivative in `mu`) and the
/// Gauss-Newton weight `lambda (lambda - z)` in `[0, 1]` (half its second derivative),
/// `lambda = phi / Q` the inverse Mills ratio.
pub(super) fn censored_term(mu: f64, c: f64, sigma: f64) -> (f64, f64, f64) {
    let z = (c - mu) / sigma;
    let lq = ln_upper_tail(z);
    let ln_phi = -0.5 * z * z - 0.5 * (2.0 * std::f64::consts::PI).ln();
    let lam = (ln_phi - lq).exp();
    let h = (lam * (lam - z)).clamp(0.0, 1.0);
    (-2.0 * sigma * sigma * lq, -sigma * lam, h)
}

/// Share of the checker contrast taken as the model error of the albedo prediction in the
/// test against "no spot" (sharpening halos, JPEG ringing, print texture: on the real
/// `opencv-left` photos, which have no laser, blobs at edges and corners scored 7-12 against
/// a threshold of 5.6 with the residual noise alone).
const MISFIT: f64 = 0.03;

/// Degrees of freedom of the spot model against "no spot" in the joint fit on `nch` channels:
/// the centre (2) and the shape (3) on the board, one amplitude per channel. Under "no spot"
/// these parameters are only fitted noise, so the likelihood ratio of the fit's position is
/// chi-square with this many degrees of freedom (Wilks), the search's choice of the position
/// accounted for by [`threshold`]'s Bonferroni count of the searched positions.
pub(super) fn spot_dof(nch: usize) -> usize {
    5 + nch
}

/// The normal-scale score of a likelihood-ratio statistic `lr` of `dof` degrees of freedom:
/// `z` with `Q(z) = 2 P(chi2_dof > lr)`, so that [`threshold`] (the normal quantile at `alpha /
/// (cells channels)`) applies to it unchanged: the spot is reported when the chi-square p-value
/// of its ratio, times the searched positions and channels, is below the false-alarm rate
/// `alpha` per image. The factor 2 pays for the two albedo mixes fitted (the lower cost kept).
pub(super) fn lr_to_z(lr: f64, dof: usize) -> f64 {
    if lr.is_nan() || lr <= 0.0 {
        return 0.0;
    }
    let p = (2.0 * crate::stats::chi2_sf(lr, dof)).min(1.0);
    if p <= 0.0 {
        // beyond f64 (lr >~ 1400): the asymptotic tail `ln P ~ -lr / 2 + (dof / 2 - 1) ln lr`
        let lp = -0.5 * lr + (0.5 * dof as f64 - 1.0) * lr.ln();
        return normal_quantile_ln(lp);
    }
    normal_quantile_ln(p.ln()).max(0.0)
}

/// `z` with `ln Q(z) = lp` (`lp <= 0`), by bisection on [`ln_upper_tail`].
fn normal_quantile_ln(lp: f64) -> f64 {
    let (mut lo, mut hi) = (-40.0f64, 60.0f64);
    for _ in 0..100 {
        let m = 0.5 * (lo + hi);
        if ln_upper_tail(m) > lp {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}

/// The score of a spot from main's statistic `main` (the multiplicative single-channel fit's
/// amplitude t, or the edge-free fit's), the joint fit's likelihood ratio `t` (square root;
/// global model-error floor) and `t_local` (square root of the ratio with the model error only
/// at edges and corners), on `nch` channels. Everywhere the smaller of `main` and `t`. On a
/// colour image (three channels: glare, white objects and corners, which add light in every
/// channel, fail the colour test of `detect`) also the chi-square score of `t_local^2`
/// ([`lr_to_z`], [`spot_dof`] degrees of freedom) when larger: a spot clipped on a white
/// square, whose amplitude main's single-channel test cannot determine (its clipped core says
/// only "at least"), is still far from "no spot" in the censored likelihood ratio. The
/// threshold it is compared with is the stated false-alarm rate's ([`threshold`]); its null
/// distribution on spot-free renders of both renderers is checked by
/// `examples/spot_null.rs` (docs/detection.md).
///
/// Not on a mono image (no colour test): there the chi-square score alone passed 3 of the 14
/// spot-free real `opencv-left` photos even when restricted to spots inside one square, away
/// from the lines, not glare by the wide refit (print texture and the photos' correlated noise
/// are not the null model's white noise); the smaller of `main` and `t` decides, unless the
/// fit has at least [`MIN_CLIP_EXCESS`] clipped pixels the no-spot model cannot reach
/// (`clip_excess`: more than 5 sd of noise and local model error below the clip level): a
/// saturated blob brighter than the white level allows, which main's amplitude test cannot
/// weigh (its clipped core says only "at least"; a NIR spot on a white square is seen only so)
/// and which texture or correlated noise does not make.
pub(super) fn joint_score(main: f64, t: f64, t_local: f64, nch: usize, clip_excess: usize) -> f64 {
    let both = t.min(main);
    if nch >= 3 || clip_excess >= MIN_CLIP_EXCESS {
        both.max(lr_to_z(t_local * t_local, spot_dof(nch)))
    } else {
        both
    }
}

/// Largest [`Spot::near_misfit`](super::Spot::near_misfit) (residual variance near the spot
/// over that far from it) for the clipped pixels to count in [`joint_score`]: a saturated disc
/// (spot-free renders of `spot_variation`, seed 0: 2 of 200 reported) is a step, not a
/// Gaussian, and leaves residuals of several times the noise on its rim.
pub(super) const MAX_NEAR_MISFIT: f64 = 4.0;

/// Least count of clipped observations beyond the no-spot model's reach for the chi-square
/// score to decide on a mono image ([`joint_score`]).
pub(super) const MIN_CLIP_EXCESS: usize = 4;

/// Factor on the noise variance for the test: `(s2 + (MISFIT contrast)^2) / s2`.
pub(super) fn misfit_inflation(s2: f64, contrast: f64) -> f64 {
    (s2 + misfit_var(contrast)) / s2
}

/// Variance (levels^2) of the albedo model's error on a checker edge of `contrast` levels:
/// `(MISFIT contrast)^2`.
pub(super) fn misfit_var(contrast: f64) -> f64 {
    (MISFIT * contrast).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi_square_score() {
        // dof 2: P(chi2 > x) = exp(-x / 2); 2 exp(-x / 2) = 0.05 at x = 2 ln 40
        let x = 2.0 * 40f64.ln();
        assert!((lr_to_z(x, 2) - 1.644854).abs() < 1e-3, "{}", lr_to_z(x, 2));
        // monotone, finite far beyond f64's tail, 0 for no evidence
        let mut last = f64::MIN;
        for lr in [20.0, 50.0, 200.0, 1000.0, 1500.0, 5000.0] {
            let z = lr_to_z(lr, spot_dof(3));
            assert!(z.is_finite() && z > last, "{lr}: {z}");
            last = z;
        }
        assert_eq!(lr_to_z(0.0, 8), 0.0);
        assert_eq!(lr_to_z(3.0, 8), 0.0);
        assert_eq!(lr_to_z(f64::NAN, 8), 0.0);
        // the ratio a colour spot needs at 1e-4 per image over 20000 positions and 1 channel:
        // P(chi2_8 > lr) = 2.5e-9, lr ~ 55 (the divisor 3.5 of `t_local` it replaces asked for ~400)
        let thr = threshold(1e-4, 20000, 1);
        let (mut lo, mut hi) = (1.0, 1000.0);
        for _ in 0..60 {
            let m = 0.5 * (lo + hi);
            if lr_to_z(m, 8) < thr {
                lo = m;
            } else {
                hi = m;
            }
        }
        assert!((50.0..65.0).contains(&lo), "{lo}");
    }

    #[test]
    fn tail_and_censored_term() {
        // Q(0) = 1/2, Q(1.6449) = 0.05, Q(-1.6449) = 0.95, Q(8) = 6.22e-16
        assert!((ln_upper_tail(0.0) - 0.5f64.ln()).abs() < 1e-6);
        assert!((ln_upper_tail(1.644854) - 0.05f64.ln()).abs() < 1e-5);
        assert!((ln_upper_tail(-1.644854) - 0.95f64.ln()).abs() < 1e-6);
        assert!((ln_upper_tail(8.0) - 6.220961e-16f64.ln()).abs() < 1e-4);
        assert!((threshold(0.05, 1, 1) - 1.644854).abs() < 1e-4);
        // far below the clip: a plain squared residual; far above: free
        let (c, r, h) = censored_term(200.0, 254.5, 2.0);
        assert!((r - (200.0 - 254.5)).abs() < 0.2, "{r}");
        assert!((h - 1.0).abs() < 0.01 && (c / (54.5 * 54.5) - 1.0).abs() < 0.02);
        let (c, r, h) = censored_term(270.0, 254.5, 2.0);
        assert!(c < 1e-6 && r.abs() < 1e-6 && h < 1e-6);
    }
}
