//! Noise of every residual group from the data (variance components) and the standardized
//! residual test of every spot and range.

use super::*;

/// Minimum redundancy of a spot or range group for its noise to be estimated (below it the
/// stated prior is used: the spot group takes the corner sigma, the ranges `sigma_range_mm`).
pub(super) const MIN_REDUNDANCY: f64 = 3.0;

/// Significance of the range-scale Wald test of `--range-model auto` (two-sided 1 %), and the
/// largest scale std at which the ranges are taken to span enough to tell (1 %).
pub(super) const SCALE_Z: f64 = 2.576;
pub(super) const SCALE_STD_MAX: f64 = 0.01;

/// Rate of Bartlett's test of equal corner noise over the views: below it each view's corners
/// get their own variance component, otherwise one pooled corner sigma.
pub const VIEW_NOISE_ALPHA: f64 = 0.01;

/// Bartlett's test of equal variances: `(v_i, r_i)` the groups' variance estimates and their
/// dof. Returns the p-value of `M / C ~ chi-square(k - 1)`, `M = R ln v_p - sum r_i ln v_i`,
/// `C = 1 + (sum 1 / r_i - 1 / R) / (3 (k - 1))`, `v_p = sum r_i v_i / R` (Bartlett 1937).
pub fn bartlett_p(groups: &[(f64, f64)]) -> Option<f64> {
    let g: Vec<(f64, f64)> = groups
        .iter()
        .copied()
        .filter(|(v, r)| *v > 0.0 && v.is_finite() && *r >= 1.0)
        .collect();
    let k = g.len();
    if k < 2 {
        return None;
    }
    let rt: f64 = g.iter().map(|x| x.1).sum();
    let vp = g.iter().map(|x| x.0 * x.1).sum::<f64>() / rt;
    let m = rt * vp.ln() - g.iter().map(|x| x.1 * x.0.ln()).sum::<f64>();
    let c = 1.0 + (g.iter().map(|x| 1.0 / x.1).sum::<f64>() - 1.0 / rt) / (3.0 * (k - 1) as f64);
    let df = (k - 1) as f64;
    Some(crate::refine::robust::f_sf(m / c / df, df, f64::INFINITY))
}

/// Outcome of one variance-component fit.
pub(super) struct VceFit {
    pub(super) hat: Option<crate::refine::robust::LaserHat>,
    pub(super) noise: NoiseReport,
    /// The range noise prior (`Options::range_sigma_prior_dof`) in the whitened units of `hat`:
    /// (variance, pseudo-dof).
    pub(super) range_prior: Option<(f64, f64)>,
}

/// `NoiseLevel::source` of a range noise estimated from the data with a prior of some
/// pseudo-dof (`Options::range_sigma_prior_dof`).
pub(super) const PRIOR_SOURCE: &str = "estimated with prior";

/// Fit with the noise of every group from the data: re-weight by the variance-component
/// estimate `sigma_g^2 = sum e^2 / r_g` and re-fit until the sigmas move by less than 0.5 %
/// ([`crate::refine::robust`]). `cand_*`: the laser data whose hat blocks are wanted (in use or
/// set aside).
#[allow(clippy::too_many_arguments)]
pub(super) fn fit_vce(
    obs: &Observations,
    cfg: &mut Config,
    usage: &Usage,
    mut s: State,
    opts: &Options,
    iters: &mut usize,
    mut mu0: f64,
    cands: (&[bool], &[bool]),
) -> (State, VceFit) {
    use crate::refine::counters::{bump, Counter};
    bump(Counter::VceFits);
    let n = obs.views.len();
    let mut last = None;
    let mut bumps = 0;
    let (mut range_once, mut spot_once, mut range_held) = (false, false, false);
    for _round in 0..15 {
        bump(Counter::VceRounds);
        let p = JointProblem::new(obs, cfg.clone(), usage.clone());
        let set = Settings {
            rel_tol: 1e-9,
            abs_tol: 0.0,
            mu0,
            ..Settings::new(opts.max_iter)
        };
        mu0 = 1e-8;
        let (s1, rep, ne) = crate::refine::lm::minimize_normal(&p, s.clone(), set);
        *iters += rep.iterations;
        s = s1;
        // the hat blocks from the fit's own normal equations at `s` (no re-linearisation)
        let hat = crate::refine::robust::laser_hat_at(&p, &s, &ne, cands.0, cands.1);
        // corner residual sums (px^2), per view
        let (mut scp, mut nc, mut nv) = (0.0, 0usize, 0usize);
        let mut view_ss = vec![(0.0, 0usize); n];
        for (i, vs) in view_ss.iter_mut().enumerate() {
            if usage.corners[i] {
                nv += 1;
                for (_, c) in &p.raw_residuals(&s, i).corners {
                    let e2 = c[0] * c[0] + c[1] * c[1];
                    scp += e2;
                    vs.0 += e2;
                    vs.1 += 2;
                    nc += 2;
                }
            }
        }
        let n_free = cfg.fixed.iter().filter(|f| !**f).count() + 6 * nv;
        let (mut ss, mut ns, mut ts, mut sr, mut nr, mut tr) = (0.0, 0usize, 0.0, 0.0, 0usize, 0.0);
        if let Some(h) = &hat {
            for i in 0..n {
                if usage.spot[i] {
                    if let Some((e, hh)) = h.spot[i] {
                        ss += e[0] * e[0] + e[1] * e[1];
                        ns += 2;
                        ts += hh[0][0] + hh[1][1];
                    }
                }
                if usage.range[i] {
                    if let Some((e, hh)) = h.range[i] {
                        sr += e * e;
                        nr += 1;
                        tr += hh;
                    }
                }
            }
        }
        let r_s = ns as f64 - ts;
        let r_r = nr as f64 - tr;
        let share = (n_free as f64 - ts - tr).max(0.0);
        let r_c = nc as f64 - share;
        let sig_c_old = 1.0 / cfg.w_corner;
        let sig_c = if r_c >= 1.0 {
            (scp / r_c).sqrt().max(1e-6)
        } else {
            sig_c_old
        };
        // Per view: its corners' variance `v_i = sum e^2 / r_i` with its redundancy `r_i` (its
        // corners less its pose and its share of the rest, in proportion to its corners; the
        // r_i add up to r_c). Bartlett's test on the (v_i, r_i) decides whether the views
        // differ: then each view is its own variance component (weight 1 / sqrt(v_i)).
        let view_var: Vec<Option<(f64, f64)>> = (0..n)
            .map(|i| {
                let (ss, m) = view_ss[i];
                let r = m as f64 - share * m as f64 / (nc.max(1) as f64);
                (usage.corners[i] && m > 0 && r >= 1.0).then(|| (ss / r, r))
            })
            .collect();
        let views_p = if opts.corner_noise_per_view && r_c >= 1.0 {
            bartlett_p(&view_var.iter().flatten().copied().collect::<Vec<_>>())
        } else {
            None
        };
        let per_view = views_p.is_some_and(|p| p < VIEW_NOISE_ALPHA);
        let view_w: Vec<f64> = if per_view {
            view_var
                .iter()
                .map(|v| v.map_or(1.0, |(v, _)| sig_c / v.sqrt().max(1e-6)))
                .collect()
        } else {
            Vec::new()
        };
        let level = |value: f64, est: bool, source: &str, r: f64, n: usize| NoiseLevel {
            value,
            estimated: est,
            source: source.into(),
            redundancy: r,
            n,
        };
        let corner = level(sig_c, true, "estimated", r_c, nc);
        let spot = if hat.is_some() && (r_s >= MIN_REDUNDANCY || (spot_once && r_s >= 1.0)) {
            spot_once = true;
            level(
                ((ss / r_s).sqrt() / cfg.w_spot).max(1e-3),
                true,
                "estimated",
                r_s,
                ns,
            )
        } else {
            level(sig_c, false, "prior", r_s, ns)
        };
        let nu0 = opts.range_sigma_prior_dof;
        let with_prior = opts.estimate_range_noise && nu0 > 0.0 && hat.is_some() && nr > 0;
        let range = if !opts.estimate_range_noise {
            level(opts.sigma_range_mm, false, "given", r_r, nr)
        } else if with_prior {
            // the prior counts as nu0 residuals of variance sigma_range_mm^2 (no degenerate
            // fixed point at zero: the estimate tends to the prior as the redundancy vanishes)
            let w = cfg.w_range;
            let s0 = opts.sigma_range_mm;
            level(
                ((sr / (w * w) + nu0 * s0 * s0) / (r_r.max(0.0) + nu0)).sqrt(),
                true,
                PRIOR_SOURCE,
                r_r,
                nr,
            )
        } else if hat.is_some() && (r_r >= MIN_REDUNDANCY || (range_once && r_r >= 1.0)) {
            // once estimated, the estimate is kept while any redundancy is left (the redundancy
            // moves with the weight: falling back to the prior there would oscillate)
            range_once = true;
            level(
                ((sr / r_r).sqrt() / cfg.w_range).max(1e-6 * opts.sigma_range_mm),
                true,
                "estimated",
                r_r,
                nr,
            )
        } else if hat.is_some() && range_once {
            // The estimate ran down to where the board poses absorb the ranges (with this little
            // redundancy the iteration's fixed point is zero): not estimable, the prior is used.
            range_once = false;
            range_held = true;
            level(opts.sigma_range_mm, false, "prior", r_r, nr)
        } else if hat.is_some() && nr >= 6 && bumps < 3 && !range_held {
            // Too little redundancy at this weight: each board's pose absorbs its range (an
            // invisible beam, far boards). A larger sigma frees the ranges; the estimate then
            // comes back down to what the residuals say.
            bumps += 1;
            level(10.0 / cfg.w_range, false, "prior", r_r, nr)
        } else {
            level(opts.sigma_range_mm, false, "prior", r_r, nr)
        };
        // the prior in whitened units of the weight the hat blocks were formed with
        let range_prior = with_prior.then(|| {
            let v0 = opts.sigma_range_mm * cfg.w_range;
            (v0 * v0, nu0)
        });
        let moved = |new: f64, w: f64| ((new * w) - 1.0).abs() > 5e-3;
        let view_moved = view_w.len() != cfg.view_corner_w.len()
            || view_w
                .iter()
                .zip(&cfg.view_corner_w)
                .any(|(a, b)| (a / b - 1.0).abs() > 5e-3);
        let changed = view_moved
            || moved(corner.value, cfg.w_corner)
            || (ns > 0 && moved(spot.value, cfg.w_spot))
            || (nr > 0 && moved(range.value, cfg.w_range));
        cfg.w_corner = 1.0 / corner.value;
        cfg.view_corner_w = view_w;
        cfg.w_spot = 1.0 / spot.value;
        cfg.w_range = 1.0 / range.value;
        let noise = NoiseReport {
            corner_px: Some(corner),
            spot_px: (ns > 0).then_some(spot),
            range_mm: (nr > 0).then_some(range),
            outlier_alpha: opts.outlier_alpha,
            corner_px_per_view: per_view
                .then(|| view_var.iter().map(|v| v.map(|(v, _)| v.sqrt())).collect()),
            corner_views_equal_p: views_p,
        };
        let fit = VceFit {
            hat,
            noise,
            range_prior,
        };
        if !changed {
            // the hat blocks were formed with these weights (to 0.5 %)
            return (s, fit);
        }
        last = Some(fit);
    }
    // not converged in 15 rounds: the last weights, hat blocks re-formed with them
    let p = JointProblem::new(obs, cfg.clone(), usage.clone());
    let mut fit = last.unwrap_or(VceFit {
        hat: None,
        noise: NoiseReport::default(),
        range_prior: None,
    });
    // the prior re-whitened with the last weights
    let w_old = fit.range_prior.map(|_| {
        fit.noise
            .range_mm
            .as_ref()
            .map_or(cfg.w_range, |l| 1.0 / l.value)
    });
    if let (Some((v0, nu0)), Some(w_old)) = (fit.range_prior, w_old) {
        let k = cfg.w_range / w_old;
        fit.range_prior = Some((v0 * k * k, nu0));
    }
    fit.hat = crate::refine::robust::laser_hat(&p, &s, cands.0, cands.1);
    (s, fit)
}

/// The outlier tests of every spot and range with a hat block (in use or set aside).
pub(super) type Tests = Vec<[Option<crate::refine::robust::DatumTest>; 2]>;

/// The outlier tests of the spot group and the range group
/// ([`crate::refine::robust::group_tests`]: each datum in use against its group's variance
/// re-estimated without it, each datum set aside by its prediction; untestable data marked).
pub(super) fn datum_tests(fit: &VceFit, usage: &Usage, alpha: f64) -> Tests {
    crate::refine::counters::bump(crate::refine::counters::Counter::DatumTestRounds);
    use crate::refine::robust::{group_tests, Reference};
    let Some(h) = &fit.hat else {
        return vec![[None, None]; usage.corners.len()];
    };
    let reference = |l: Option<&NoiseLevel>| match l.map(|l| l.source.as_str()) {
        Some("estimated") | Some(PRIOR_SOURCE) => Reference::Estimated,
        Some("given") => Reference::Given,
        Some("prior") => Reference::Prior,
        _ => Reference::Unknown,
    };
    let spot = group_tests(
        h,
        &[0, 1],
        &usage.spot,
        reference(fit.noise.spot_px.as_ref()),
        alpha,
        None,
    );
    let mut range = group_tests(
        h,
        &[2],
        &usage.range,
        reference(fit.noise.range_mm.as_ref()),
        alpha,
        fit.range_prior,
    );
    // the solver's range row is predicted - measured; report measured - predicted
    for t in range.iter_mut().flatten() {
        t.standardized = -t.standardized;
    }
    spot.into_iter().zip(range).map(|(a, b)| [a, b]).collect()
}

/// A robust start of the data snooping (against masking): with several gross errors in a
/// group whose noise is estimated, each inflates the others' reference variance and none fails
/// its test. For each group with an estimated noise, the standardized residuals of the data in
/// use (`w^2 = e^T (I - H_ii)^-1 e / d`, testable data only) are scaled by their median (the
/// median of chi-square(d) / d: 0.4549 for a range, 0.6931 for a spot) and every datum beyond
/// the chi-square(d) / d critical value at `alpha` on that robust scale is returned, to be set
/// aside before the first test (at most all but 5 of the group). What it sets aside is re-tested
/// and re-admitted one at a time by the exact test like everything else set aside. A range is
/// screened in its prediction form, `e_pred^2 / (s + P)` with `P = h / (1 - h)` its parameters'
/// share (whitened), the group's factor `s` solved so that the median is 0.4549: a range its board
/// pose absorbs is judged against the pose's uncertainty.
pub(super) fn robust_screen(fit: &VceFit, usage: &Usage, alpha: f64) -> Vec<(usize, usize)> {
    use crate::refine::robust::{f_crit, MIN_DATUM_REDUNDANCY};
    let Some(h) = &fit.hat else {
        return vec![];
    };
    let n = usage.corners.len();
    let mut out = Vec::new();
    for k in 0..2 {
        let est = if k == 0 {
            fit.noise.spot_px.as_ref()
        } else {
            fit.noise.range_mm.as_ref()
        }
        .is_some_and(|l| l.source == "estimated" || l.source == PRIOR_SOURCE);
        if !est {
            continue;
        }
        // (prediction residual^2, its parameter share P) per datum in use: the screen's
        // statistic is `e_pred^2 / (s + P)` with the group's variance factor `s` found
        // robustly (a range whose board pose absorbs it is judged against the pose's share)
        let mut w2: Vec<(f64, f64, usize)> = Vec::new();
        for i in 0..n {
            let w = if k == 0 {
                if !usage.spot[i] {
                    continue;
                }
                h.spot[i].and_then(|(e, hh)| {
                    let (a, b, c) = (1.0 - hh[0][0], -0.5 * (hh[0][1] + hh[1][0]), 1.0 - hh[1][1]);
                    let det = a * c - b * b;
                    (det > 1e-12 && 0.5 * (a + c) >= SPOT_SCREEN_REDUNDANCY).then(|| {
                        (
                            (c * e[0] * e[0] - 2.0 * b * e[0] * e[1] + a * e[1] * e[1]) / det / 2.0,
                            0.0,
                        )
                    })
                })
            } else {
                if !usage.range[i] {
                    continue;
                }
                h.range[i]
                    .filter(|(_, hh)| 1.0 - hh >= MIN_DATUM_REDUNDANCY)
                    .map(|(e, hh)| {
                        let r = 1.0 - hh;
                        ((e / r) * (e / r), hh / r)
                    })
            };
            if let Some((w, pp)) = w.filter(|w| w.0.is_finite() && w.1.is_finite()) {
                w2.push((w, pp, i));
            }
        }
        if w2.len() < 6 {
            continue;
        }
        let d = if k == 0 { 2.0 } else { 1.0 };
        let target = if k == 0 {
            std::f64::consts::LN_2
        } else {
            0.4549
        };
        let med_at = |s: f64| {
            let mut v: Vec<f64> = w2.iter().map(|x| x.0 / (s + x.1)).collect();
            v.sort_by(f64::total_cmp);
            0.5 * (v[(v.len() - 1) / 2] + v[v.len() / 2])
        };
        // the median falls as s grows: bisect on a log scale for median = target
        let scale = if med_at(0.0) <= target {
            0.0
        } else {
            let (mut lo, mut hi) = (1e-12f64, 1e12f64);
            for _ in 0..100 {
                let mid = (lo * hi).sqrt();
                if med_at(mid) > target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            (lo * hi).sqrt()
        };
        let crit = f_crit(alpha, d, f64::INFINITY);
        let mut bad: Vec<(f64, usize)> = w2
            .iter()
            .filter(|x| scale + x.1 > 0.0)
            .map(|x| (x.0 / (scale + x.1), x.2))
            .filter(|(w, _)| *w > crit)
            .collect();
        bad.sort_by(|a, b| b.0.total_cmp(&a.0));
        bad.truncate(w2.len() - 5);
        out.extend(bad.into_iter().map(|(_, i)| (i, k)));
    }
    out
}

/// Spots whose redundancy is below this are left out of the robust screen's scale.
const SPOT_SCREEN_REDUNDANCY: f64 = 0.05;

pub(super) fn drop_datum_warnings(warnings: &mut Vec<Warning>, name: &str, needle: &str) {
    warnings.retain(|w| !(w.view.as_deref() == Some(name) && w.message.contains(needle)));
}
