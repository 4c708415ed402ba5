//! Outlier candidates of the paper policy: find, set aside, re-admit.

use super::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Outlier {
    View,
    Spot,
    Range,
}

/// Laser measurements present in the data but not in use (linear-stage suspects).
pub(super) fn linear_usage_candidates(obs: &Observations, usage: &Usage) -> Vec<(usize, Outlier)> {
    let mut out = Vec::new();
    for (i, v) in obs.views.iter().enumerate() {
        if !usage.corners[i] {
            continue;
        }
        if v.laser_px.is_some() && !usage.spot[i] && usage.spot.iter().any(|u| *u) {
            out.push((i, Outlier::Spot));
        }
        if v.range_mm.is_some() && !usage.range[i] && usage.range.iter().any(|u| *u) {
            out.push((i, Outlier::Range));
        }
    }
    out
}

/// Re-admit laser measurements that the (noisier) linear stage set aside but that fit the refined
/// model: within 4 robust standard deviations of the measurements in use. Their warnings go.
pub(super) fn readmit(
    obs: &Observations,
    p: &JointProblem,
    s: &State,
    cands: &[(usize, Outlier)],
    usage: &mut Usage,
    warnings: &mut Vec<Warning>,
) -> bool {
    if cands.is_empty() {
        return false;
    }
    let res: Vec<_> = (0..obs.views.len())
        .map(|i| p.raw_residuals(s, i))
        .collect();
    let spot_abs: Vec<f64> = res
        .iter()
        .enumerate()
        .filter(|(i, _)| usage.spot[*i])
        .filter_map(|(_, r)| r.spot.map(|x| x[0].hypot(x[1])))
        .collect();
    let range_abs: Vec<f64> = res
        .iter()
        .enumerate()
        .filter(|(i, _)| usage.range[*i])
        .filter_map(|(_, r)| r.range.map(f64::abs))
        .collect();
    // robust sigmas: the median of |2-D Gaussian| is 1.1774 sigma, of |1-D Gaussian| 0.6745 sigma
    let sig_s = (median(spot_abs) / 1.1774).max(0.05);
    let sig_r = (median(range_abs) / 0.6745).max(0.1);
    let mut any = false;
    for &(i, what) in cands {
        let ok = match what {
            Outlier::Spot => res[i].spot.is_some_and(|x| x[0].hypot(x[1]) < 4.0 * sig_s),
            Outlier::Range => res[i].range.is_some_and(|x| x.abs() < 4.0 * sig_r),
            Outlier::View => false,
        };
        if ok {
            any = true;
            let needle = if what == Outlier::Spot {
                "spot not used"
            } else {
                "range not used"
            };
            warnings.retain(|w| {
                !(w.view.as_deref() == Some(obs.views[i].name.as_str())
                    && w.message.contains(needle))
            });
            match what {
                Outlier::Spot => usage.spot[i] = true,
                _ => usage.range[i] = true,
            }
        }
    }
    any
}

/// Outliers by robust scale (median absolute residual): corners of a view, one spot, one range.
pub(super) fn find_outliers(
    obs: &Observations,
    res: &[ViewResiduals<f64>],
    usage: &Usage,
    _cfg: &Config,
) -> Vec<(usize, Outlier, String)> {
    let mut out = Vec::new();
    let rms = view_corner_rms(res, usage);
    let med = median(rms.iter().flatten().copied().collect());
    let active = rms.iter().flatten().count();
    if active > 4 {
        // the worst view only, one per round: one bad board inflates its neighbours' residuals
        if let Some((i, r)) = rms
            .iter()
            .enumerate()
            .filter_map(|(i, r)| r.map(|r| (i, r)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
        {
            if r > 4.0 * med && r > 0.5 {
                out.push((i, Outlier::View, format!(
                    "corner RMS {r:.2} px is {:.0}x the median view ({med:.2} px): board mis-detected? view rejected",
                    r / med
                )));
            }
        }
    }
    let spots: Vec<(usize, f64)> = res
        .iter()
        .enumerate()
        .filter(|(i, _)| usage.spot[*i])
        .filter_map(|(i, r)| r.spot.map(|s| (i, (s[0] * s[0] + s[1] * s[1]).sqrt())))
        .collect();
    if spots.len() >= 5 {
        let m = median(spots.iter().map(|s| s.1).collect()).max(0.05);
        if let Some(&(i, r)) = spots.iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
            // |2-D Gaussian| has median 1.18 sigma
            if r > 6.0 * m {
                out.push((i, Outlier::Spot, format!(
                    "laser spot residual {r:.2} px is {:.0}x the median ({m:.2} px): reflection or wrong blob? spot not used",
                    r / m
                )));
            }
        }
    }
    let ranges: Vec<(usize, f64)> = res
        .iter()
        .enumerate()
        .filter(|(i, _)| usage.range[*i])
        .filter_map(|(i, r)| r.range.map(|x| (i, x.abs())))
        .collect();
    if ranges.len() >= 6 {
        let m = median(ranges.iter().map(|s| s.1).collect()).max(0.1);
        if let Some(&(i, r)) = ranges.iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
            // |1-D Gaussian| has median 0.67 sigma: 8x median ~ 5.4 sigma
            if r > 8.0 * m && r > 3.0 {
                let v = &obs.views[i];
                out.push((i, Outlier::Range, format!(
                    "range {:.1} mm is {r:.1} mm off the beam-plane intersection ({:.0}x the median residual): range not used",
                    v.range_mm.unwrap_or(f64::NAN),
                    r / m
                )));
            }
        }
    }
    out
}
