//! The refinement loop: joint LM with noise re-estimation and outlier rejection (robust and
//! paper policies).

use super::*;

/// Refinement with the noise of every group estimated from the data (variance components) and
/// outliers found by data snooping on standardized residuals, one at a time, worst first, at the
/// stated false-alarm rate; what is set aside is re-tested after every model change and
/// re-admitted when it fits. With `--range-model auto` the range model is chosen before any
/// range is tested ([`crate::refine::robust`]).
pub(super) fn refine_loop(
    obs: &Observations,
    mut cfg: Config,
    mut usage: Usage,
    s0: State,
    opts: &Options,
    warnings: &mut Vec<Warning>,
) -> Solution {
    let mut s = s0;
    let mut iters = 0;
    let mut warm = false;
    // A free distortion centre and the principal point form a flat, curved valley (they are
    // nearly degenerate when close); from a poor linear start LM can crawl along it. Solve with
    // the centre tied to the principal point first (well conditioned), then free it from there.
    if cfg.kind == ModelKind::Division && !cfg.tied && !cfg.fixed[I_C + 2] {
        let mut tied = cfg.clone();
        tied.tied = true;
        tied.fixed[I_C + 2] = true;
        tied.fixed[I_C + 3] = true;
        let p = JointProblem::new(obs, tied, usage.clone());
        // a rough pass is enough to leave the valley floor; the free solve polishes
        let rough = Settings {
            rel_tol: 1e-5,
            ..Settings::new(opts.max_iter.min(8))
        };
        let (s1, rep) = minimize_with(&p, s.clone(), rough);
        iters += rep.iterations;
        if rep.final_cost.is_finite() {
            let free = JointProblem::new(obs, cfg.clone(), usage.clone());
            let mut cand = s1;
            cand.g[I_C + 2] = cand.g[I_U0];
            cand.g[I_C + 3] = cand.g[I_V0];
            // keep whichever start is better for the free model
            if free.cost(&cand) < free.cost(&s) {
                s = cand;
                warm = true;
            }
        }
    }
    if opts.cost != CostKind::Ml {
        return refine_loop_paper(obs, cfg, usage, s, opts, warnings, iters, warm);
    }
    let n = obs.views.len();
    let has_laser = usage.spot.iter().chain(&usage.range).any(|u| *u);
    // laser data that can enter the fit: every spot / range of a view with a board in use
    // (the linear stage's suspects are tested like the rest)
    let cand_spot: Vec<bool> = (0..n)
        .map(|i| has_laser && cfg_visible(&usage) && obs.views[i].laser_px.is_some())
        .collect();
    let cand_range: Vec<bool> = (0..n)
        .map(|i| has_laser && obs.views[i].range_mm.is_some())
        .collect();
    let alpha = opts.outlier_alpha;
    let mut model_open = opts.range_model_auto && has_laser && cfg.fixed[I_RS];
    let mut seen = std::collections::HashSet::new();
    let key = |u: &Usage| (u.corners.clone(), u.spot.clone(), u.range.clone());
    seen.insert(key(&usage));
    let mut view_rounds = 0;
    let mut mu0 = if warm { 1e-8 } else { 1e-4 };
    let (mut s_fit, mut fit) = fit_vce(
        obs,
        &mut cfg,
        &usage,
        s.clone(),
        opts,
        &mut iters,
        mu0,
        (&cand_spot, &cand_range),
    );
    mu0 = 1e-8;
    if fit.hat.is_none() && has_laser {
        // The linear stage set aside so much laser data that the rest does not determine the
        // beam (a singular fit: no tests, so nothing could be re-admitted): start from all of it
        // and let the robust screen and the tests below decide.
        let mut all = usage.clone();
        for i in 0..n {
            all.spot[i] = cand_spot[i] && all.corners[i];
            all.range[i] = cand_range[i] && all.corners[i];
        }
        if key(&all) != key(&usage) {
            let (cs, cr) = (all.spot.clone(), all.range.clone());
            let (s2, f2) = fit_vce(
                obs,
                &mut cfg,
                &all,
                s_fit.clone(),
                opts,
                &mut iters,
                1e-4,
                (&cs, &cr),
            );
            if f2.hat.is_some() {
                for i in 0..n {
                    if all.range[i] && !usage.range[i] {
                        drop_datum_warnings(warnings, &obs.views[i].name, "range not used");
                    }
                    if all.spot[i] && !usage.spot[i] {
                        drop_datum_warnings(warnings, &obs.views[i].name, "spot not used");
                    }
                }
                usage = all;
                seen.insert(key(&usage));
                (s_fit, fit) = (s2, f2);
            }
        }
    }
    // the range-noise fallback of the variance components (the robust start's estimate when it ran)
    let mut opts_l = opts.clone();
    if opts.reject_outliers {
        // a robust start against masking; what it sets aside is re-admitted one at a time below
        let mut flagged = robust_screen(&fit, &usage, alpha);
        // the start re-admits the linear stage's suspects it finds good: the fit must follow
        let mut readmitted = false;
        if !cfg_visible(&usage) && opts.robust_range_start {
            // an invisible beam: the ranges' start from the corners' board poses and a
            // least-trimmed-squares beam, which the gross ranges cannot pull
            if let Some(st) = range_start(obs, &cfg, &usage, &s_fit, &cand_range, opts, alpha) {
                flagged.retain(|f| f.1 == 0);
                for (i, &cand) in cand_range.iter().enumerate() {
                    let back = cand && usage.corners[i] && !usage.range[i];
                    if back && !st.out.contains(&i) {
                        usage.range[i] = true;
                        readmitted = true;
                        drop_datum_warnings(warnings, &obs.views[i].name, "range not used");
                    }
                }
                flagged.extend(st.out.iter().map(|&i| (i, 1)));
                if opts.estimate_range_noise && opts.range_sigma_prior_dof <= 0.0 {
                    // the start's estimate is only the range noise's fallback, not a prior
                    // (its beam has no range model: `range_start`); the variance components
                    // estimate the range noise from the data alone
                    opts_l.sigma_range_mm = st.sigma_mm.max(opts.sigma_range_mm);
                }
            }
        }
        if !flagged.is_empty() || readmitted {
            for &(i, k) in &flagged {
                if k == 0 {
                    usage.spot[i] = false;
                } else {
                    usage.range[i] = false;
                }
            }
            // the screen's state starts the search: the state before it must stay reachable
            // (re-admitting everything it set aside returns there)
            seen.clear();
            seen.insert(key(&usage));
            let cs: Vec<bool> = (0..n).map(|i| cand_spot[i] && usage.corners[i]).collect();
            let cr: Vec<bool> = (0..n).map(|i| cand_range[i] && usage.corners[i]).collect();
            (s_fit, fit) = fit_vce(
                obs,
                &mut cfg,
                &usage,
                s_fit.clone(),
                &opts_l,
                &mut iters,
                mu0,
                (&cs, &cr),
            );
        }
    }
    // the tests of the final (fit, usage) when the loop ended without changing them since
    let mut last_tests: Option<Tests> = None;
    for _step in 0..(3 * n + 10) {
        s = s_fit.clone();
        let cands = |u: &Usage| -> (Vec<bool>, Vec<bool>) {
            (
                (0..n).map(|i| cand_spot[i] && u.corners[i]).collect(),
                (0..n).map(|i| cand_range[i] && u.corners[i]).collect(),
            )
        };
        let mut next = usage.clone();
        let mut what = String::new();
        if opts.reject_outliers && view_rounds < 3 {
            let res: Vec<_> = {
                let p = JointProblem::new(obs, cfg.clone(), usage.clone());
                (0..n).map(|i| p.raw_residuals(&s, i)).collect()
            };
            if let Some((i, why)) = worst_view(&res, &usage) {
                view_rounds += 1;
                next.corners[i] = false;
                next.spot[i] = false;
                next.range[i] = false;
                warnings.push(Warning::view(&obs.views[i].name, why).of_kind(WarningKind::Outlier));
                what = "view".into();
            }
        }
        let tests = datum_tests(&fit, &usage, alpha);
        if what.is_empty() {
            // 1. re-admit the datum set aside that fits the current model best (one at a time:
            // each re-admission re-estimates the noise, which the next one is tested against;
            // one that cannot be tested, for want of a noise reference, stays out)
            let mut back = Vec::new();
            let mut best: Option<(f64, usize, usize)> = None;
            for (i, t) in tests.iter().enumerate() {
                if !usage.corners[i] {
                    continue;
                }
                for (k, tk) in t.iter().enumerate() {
                    let (cand, used) = if k == 0 {
                        (cand_spot[i], usage.spot[i])
                    } else {
                        (cand_range[i], usage.range[i])
                    };
                    if let Some(tk) = tk
                        .as_ref()
                        .filter(|t| cand && !used && t.testable && t.passes())
                    {
                        let r = tk.statistic / tk.critical;
                        if best.is_none_or(|b| r < b.0) {
                            best = Some((r, i, k));
                        }
                    }
                }
            }
            if let Some((_, i, k)) = best {
                if k == 0 {
                    next.spot[i] = true;
                    back.push((i, "spot not used"));
                } else {
                    next.range[i] = true;
                    back.push((i, "range not used"));
                }
            }
            if !back.is_empty() && !seen.contains(&key(&next)) {
                for (i, needle) in back {
                    drop_datum_warnings(warnings, &obs.views[i].name, needle);
                }
                what = "readmit".into();
            } else {
                next = usage.clone();
            }
        }
        if what.is_empty() && model_open {
            // 2. the range model, before any range is called an outlier
            model_open = false;
            let mut c2 = cfg.clone();
            c2.fixed[I_RS] = false;
            let (cs, cu) = cands(&usage);
            let (s2, f2) = fit_vce(
                obs,
                &mut c2,
                &usage,
                s.clone(),
                &opts_l,
                &mut iters,
                mu0,
                (&cs, &cu),
            );
            let (ds, sd) = (
                s2.g[I_RS],
                f2.hat
                    .as_ref()
                    .map_or(f64::NAN, |h| h.cov[(I_RS, I_RS)].max(0.0).sqrt()),
            );
            let z = ds.abs() / sd;
            if sd.is_finite() && sd < SCALE_STD_MAX && z > SCALE_Z {
                warnings.push(Warning::global(format!(
                    "--range-model auto: range scale {:.5} +- {sd:.5} differs from 1 by {z:.1} std (> {SCALE_Z}, 1 % two-sided): fitting measured = scale * true (the scale is relative to the board's stated square size)",
                    1.0 + ds
                )).of_kind(WarningKind::RangeModel));
                cfg = c2;
                s_fit = s2;
                fit = f2;
                continue;
            }
            // scale not chosen: no warning (the result says range_model none; the rule is in
            // docs/robust.md)
        }
        if what.is_empty() && opts.reject_outliers {
            // 3. the worst datum in use that fails its test, one at a time
            let mut worst: Option<(f64, usize, usize)> = None;
            for (i, t) in tests.iter().enumerate() {
                for (k, tk) in t.iter().enumerate() {
                    let in_use = if k == 0 {
                        usage.spot[i]
                    } else {
                        usage.range[i]
                    };
                    if let Some(tk) = tk.as_ref().filter(|t| in_use && !t.passes()) {
                        let r = tk.statistic / tk.critical;
                        if worst.is_none_or(|w| r > w.0) {
                            worst = Some((r, i, k));
                        }
                    }
                }
            }
            if let Some((_, i, k)) = worst {
                let Some(t) = tests[i][k].as_ref() else {
                    last_tests = Some(tests.clone());
                    break;
                };
                let v = &obs.views[i];
                let msg = if k == 0 {
                    next.spot[i] = false;
                    format!(
                        "laser spot fails the outlier test: standardized residual {:.1} (F {:.1} > {:.1} at {} % false alarms): reflection or wrong blob? spot not used",
                        t.standardized, t.statistic, t.critical, 100.0 * alpha
                    )
                } else {
                    next.range[i] = false;
                    format!(
                        "range {:.1} mm fails the outlier test: standardized residual {:.1} (F {:.1} > {:.1} at {} % false alarms): range not used",
                        v.range_mm.unwrap_or(f64::NAN),
                        t.standardized, t.statistic, t.critical, 100.0 * alpha
                    )
                };
                let needle = if k == 0 {
                    "spot not used"
                } else {
                    "range not used"
                };
                drop_datum_warnings(warnings, &v.name, needle);
                warnings.push(Warning::view(&v.name, msg).of_kind(WarningKind::Outlier));
                what = "reject".into();
            }
        }
        if what.is_empty() || seen.contains(&key(&next)) && what != "view" {
            // fit and usage are those the tests were formed with: they are the final tests
            last_tests = Some(tests);
            break;
        }
        seen.insert(key(&next));
        usage = next;
        let (cs, cu) = cands(&usage);
        (s_fit, fit) = fit_vce(
            obs,
            &mut cfg,
            &usage,
            s.clone(),
            &opts_l,
            &mut iters,
            mu0,
            (&cs, &cu),
        );
    }
    // what stays set aside says so with its test
    let tests = last_tests.unwrap_or_else(|| datum_tests(&fit, &usage, alpha));
    for (i, v) in obs.views.iter().enumerate() {
        if !usage.corners[i] {
            continue;
        }
        for (k, needle) in [(0, "spot not used"), (1, "range not used")] {
            let in_use = if k == 0 {
                usage.spot[i]
            } else {
                usage.range[i]
            };
            let cand = if k == 0 { cand_spot[i] } else { cand_range[i] };
            if in_use || !cand {
                continue;
            }
            if let Some(t) = &tests[i][k] {
                let has = warnings.iter().any(|w| {
                    w.view.as_deref() == Some(v.name.as_str())
                        && w.message.contains("fails the outlier test")
                        && w.message.contains(needle)
                });
                if !has {
                    let what = if k == 0 { "laser spot" } else { "range" };
                    let msg = if t.testable {
                        format!(
                            "{what} set aside: its prediction's standardized residual {:.1} (F {:.1}, critical {:.1} at {} %): {needle}",
                            t.standardized, t.statistic, t.critical, 100.0 * alpha
                        )
                    } else {
                        format!(
                            "{what} set aside (a robust screen or the linear stage) and not re-tested: too few degrees of freedom ({:.1}) for its group's noise: {needle}",
                            t.dof[1]
                        )
                    };
                    drop_datum_warnings(warnings, &v.name, needle);
                    warnings.push(Warning::view(&v.name, msg).of_kind(WarningKind::Outlier));
                }
            }
        }
    }
    let p = JointProblem::new(obs, cfg.clone(), usage.clone());
    let mut sol = finish(&p, s_fit, iters);
    sol.tests = tests;
    sol.noise = Some(fit.noise);
    sol
}

/// Whether the spot term is in use at all (the beam is treated as visible).
pub(super) fn cfg_visible(usage: &Usage) -> bool {
    usage.spot.iter().any(|u| *u)
}

/// Corner RMS of each view whose corners are in use (`None` otherwise).
pub(super) fn view_corner_rms(res: &[ViewResiduals<f64>], usage: &Usage) -> Vec<Option<f64>> {
    res.iter()
        .enumerate()
        .map(|(i, r)| {
            (usage.corners[i] && !r.corners.is_empty()).then(|| {
                (r.corners
                    .iter()
                    .map(|(_, c)| c[0] * c[0] + c[1] * c[1])
                    .sum::<f64>()
                    / r.corners.len() as f64)
                    .sqrt()
            })
        })
        .collect()
}

/// The worst view by corner RMS when it is beyond 4x the median view (a mis-detected board).
pub(super) fn worst_view(res: &[ViewResiduals<f64>], usage: &Usage) -> Option<(usize, String)> {
    let rms = view_corner_rms(res, usage);
    let med = median(rms.iter().flatten().copied().collect());
    if rms.iter().flatten().count() <= 4 {
        return None;
    }
    let (i, r) = rms
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.map(|r| (i, r)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    (r > 4.0 * med && r > 0.5).then(|| {
        (i, format!(
            "corner RMS {r:.2} px is {:.0}x the median view ({med:.2} px): board mis-detected? view rejected",
            r / med
        ))
    })
}

/// The paper's cost (eq. 33, fixed weights): the earlier median-based outlier rules.
#[allow(clippy::too_many_arguments)]
pub(super) fn refine_loop_paper(
    obs: &Observations,
    cfg: Config,
    mut usage: Usage,
    mut s: State,
    opts: &Options,
    warnings: &mut Vec<Warning>,
    mut iters: usize,
    warm: bool,
) -> Solution {
    let n = obs.views.len();
    let mut rejected_rounds = 0;
    let mut pass = 0;
    loop {
        let p = JointProblem::new(obs, cfg.clone(), usage.clone());
        let set = Settings {
            rel_tol: 1e-9,
            abs_tol: 0.0,
            mu0: if pass == 0 && !warm { 1e-4 } else { 1e-8 },
            ..Settings::new(opts.max_iter)
        };
        let (s1, rep) = minimize_with(&p, s.clone(), set);
        iters += rep.iterations;
        s = s1;
        pass += 1;
        let res: Vec<_> = (0..n).map(|i| p.raw_residuals(&s, i)).collect();
        let mut changed = false;
        if pass == 1
            && readmit(
                obs,
                &p,
                &s,
                &linear_usage_candidates(obs, &usage),
                &mut usage,
                warnings,
            )
        {
            changed = true;
        }
        if opts.reject_outliers && rejected_rounds < 3 {
            let rej = find_outliers(obs, &res, &usage, &cfg);
            if !rej.is_empty() {
                rejected_rounds += 1;
                for (i, what, why) in rej {
                    match what {
                        Outlier::View => usage.corners[i] = false,
                        Outlier::Spot => usage.spot[i] = false,
                        Outlier::Range => usage.range[i] = false,
                    }
                    if what == Outlier::View {
                        usage.spot[i] = false;
                        usage.range[i] = false;
                    }
                    warnings
                        .push(Warning::view(&obs.views[i].name, why).of_kind(WarningKind::Outlier));
                }
                changed = true;
            }
        }
        if !changed || pass >= 4 {
            let p = JointProblem::new(obs, cfg.clone(), usage.clone());
            return finish(&p, s, iters);
        }
    }
}
