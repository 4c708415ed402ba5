//! Text outputs of a study: `summary.csv` (one row per point x estimator x column), `trials.csv`
//! (every trial's errors and bound) and a markdown report. All deterministic for a given result.

use super::stats::ColumnStats;
use super::{Estimator, StudyResult, COLUMNS, UNITS};
use crate::calib::CenterMode;
use std::fmt::Write;

/// Six significant digits, empty for NaN (CSV).
fn g(x: f64) -> String {
    if !x.is_finite() {
        return String::new();
    }
    if x == 0.0 {
        return "0".into();
    }
    let d = (5 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
    format!("{x:.d$}")
}

/// A studied value as written: shortest round-trip form (`0.1`, `12`, `1.5`).
fn gx(x: f64) -> String {
    format!("{x}")
}

/// Three significant digits for tables, "-" for NaN.
fn g3(x: f64) -> String {
    if !x.is_finite() {
        return "-".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let d = (2 - x.abs().log10().floor() as i32).clamp(0, 8) as usize;
    format!("{x:.d$}")
}

fn scenario_name(r: &StudyResult) -> String {
    serde_json::to_value(r.config.scenario)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_else(|| format!("{:?}", r.config.scenario))
}

fn center_name(c: CenterMode) -> &'static str {
    match c {
        CenterMode::Free => "free",
        CenterMode::Tied => "tied",
    }
}

/// `summary.csv`: per point, estimator and column: n, mean, sd, rms, the bound's RMS and mean,
/// the RMS ratio with its 95 % interval, and the mean ratio. Estimator `bound` rows give the
/// bound over all trials of the point; columns `E_dr` and `E_rp` have mean and sd only.
pub fn summary_csv(r: &StudyResult) -> String {
    let c = &r.config;
    let mut s = String::from(
        "study,scenario,poses,center,point,x,views,pixel_noise_px,range_noise_mm,estimator,n_ok,n_failed,column,unit,mean,sd,rms,bound_rms,bound_mean,ratio,ci_lo,ci_hi,mean_ratio\n",
    );
    let head = format!(
        "{},{},{},{}",
        c.kind.name(),
        scenario_name(r),
        c.poses.name(),
        center_name(c.center)
    );
    for p in &r.points {
        let pt = &p.point;
        let pre = format!(
            "{head},{},{},{},{},{}",
            pt.index,
            gx(pt.x),
            pt.views,
            gx(pt.noise.corner_px),
            gx(pt.noise.range_mm)
        );
        let row = |s: &mut String, est: &str, n: usize, f: usize, col: usize, cs: &ColumnStats| {
            let _ = writeln!(
                s,
                "{pre},{est},{n},{f},{},{},{},{},{},{},{},{},{},{},{}",
                COLUMNS[col],
                UNITS[col],
                g(cs.mean),
                g(cs.sd),
                g(cs.rms),
                g(cs.bound_rms),
                g(cs.bound_mean),
                g(cs.ratio),
                g(cs.ci[0]),
                g(cs.ci[1]),
                g(cs.mean_ratio)
            );
        };
        for e in &p.estimators {
            for col in 0..6 {
                row(
                    &mut s,
                    e.estimator.name(),
                    e.n_ok,
                    e.n_failed,
                    col,
                    &e.cols[col],
                );
            }
            for (name, v) in [("E_dr", e.e_dr), ("E_rp", e.e_rp)] {
                let _ = writeln!(
                    s,
                    "{pre},{},{},{},{name},px,{},{},,,,,,,",
                    e.estimator.name(),
                    e.n_ok,
                    e.n_failed,
                    g(v[0]),
                    g(v[1])
                );
            }
        }
        for col in 0..6 {
            let b = &p.bound[col];
            let _ = writeln!(
                s,
                "{pre},bound,{},,{},{},,,,{},{},,,,",
                b.n,
                COLUMNS[col],
                UNITS[col],
                g(b.bound_rms),
                g(b.bound_mean)
            );
        }
    }
    s
}

/// `trials.csv`: every trial and estimator: the eq. 36 errors, the signed errors (px, mm),
/// E_dr and E_rp; estimator `bound` rows give sqrt(tr S) per column and the expected |error|.
pub fn trials_csv(r: &StudyResult) -> String {
    let mut s = String::from("point,x,trial,seed,estimator,ok");
    for c in COLUMNS {
        let _ = write!(s, ",{c}");
    }
    s.push_str(",d_fu_px,d_fv_px,d_u0_px,d_v0_px,d_ox_mm,d_oy_mm,d_oz_mm,E_dr,E_rp");
    for c in COLUMNS {
        let _ = write!(s, ",bound_mean_{c}");
    }
    s.push('\n');
    for t in &r.trials {
        let x = r.points.get(t.point).map(|p| p.point.x).unwrap_or(f64::NAN);
        let pre = format!("{},{},{},{}", t.point, gx(x), t.trial, t.seed);
        for (k, e) in r.config.estimators.iter().enumerate() {
            let _ = write!(s, "{pre},{},", e.name());
            match t.errors.get(k).copied().flatten() {
                Some(v) => {
                    s.push('1');
                    for a in v.abs {
                        let _ = write!(s, ",{}", g(a));
                    }
                    for a in v.signed {
                        let _ = write!(s, ",{}", g(a));
                    }
                    let _ = write!(s, ",{},{}", g(v.e_dr), g(v.e_rp));
                }
                None => s.push_str("0,,,,,,,,,,,,,,,,"),
            }
            s.push_str(",,,,,,\n");
        }
        let _ = write!(s, "{pre},bound,");
        match &t.bound {
            Some(b) => {
                s.push('1');
                for m in &b.cols {
                    let _ = write!(s, ",{}", g(m.trace.sqrt()));
                }
                s.push_str(",,,,,,,,,");
                for m in &b.cols {
                    let _ = write!(s, ",{}", g(m.mean_norm));
                }
            }
            None => s.push_str("0,,,,,,,,,,,,,,,,,,,,,"),
        }
        s.push('\n');
    }
    s
}

/// Whether the ratio meets `target` (point estimate), with a mark when the interval straddles it.
fn verdict(cs: &ColumnStats, target: f64) -> &'static str {
    if !cs.ratio.is_finite() {
        "-"
    } else if cs.ratio <= target {
        "yes"
    } else if cs.ci[0] <= target {
        "no (interval includes the target)"
    } else {
        "no"
    }
}

/// A one-paragraph description of the setting.
pub fn setting(r: &StudyResult) -> String {
    let c = &r.config;
    let rig = c.rig();
    let fixed = match c.kind {
        super::StudyKind::Noise => format!("{} views, range noise {} mm", c.views, c.range_noise),
        super::StudyKind::Views => format!(
            "corner/spot noise {} px, range noise {} mm",
            c.pixel_noise, c.range_noise
        ),
        super::StudyKind::RangeNoise => {
            format!("{} views, corner/spot noise {} px", c.views, c.pixel_noise)
        }
    };
    format!(
        "Scenario `{}`, poses `{}` (spot at {:.0}-{:.0} mm, tilt up to {:.0} deg, roll up to {:.0} deg), distortion centre {}; {}; {} trials per point, seed {}.",
        scenario_name(r),
        c.poses.name(),
        rig.range_span[0],
        rig.range_span[1],
        rig.max_tilt_deg,
        rig.max_roll_deg,
        match c.center {
            CenterMode::Free => "free",
            CenterMode::Tied => "tied to the principal point (simulated lens centred on it)",
        },
        fixed,
        c.trials,
        c.seed
    )
}

/// The markdown report: errors table (mean ± spread, with the efficient estimator's mean error),
/// efficiency table (RMS ratio with 95 % interval), mean-ratio table, target check, and the
/// Table 4 comparison when the Brown model is included.
pub fn markdown(r: &StudyResult) -> String {
    let c = &r.config;
    let mut s = String::new();
    let xl = c.kind.x_label();
    let _ = writeln!(
        s,
        "## Study `{}` (paper Figure {})\n\n{}\n",
        c.kind.name(),
        c.kind.figure(),
        setting(r)
    );
    // errors
    let _ = writeln!(
        s,
        "### Mean error ± spread (standard deviation) over the trials\n\n`bound` is the mean error an efficient estimator would have (Cramer-Rao bound at each trial's true parameters).\n"
    );
    let _ = write!(s, "| {xl} | estimator | ok | E_dr (px) |");
    for (k, u) in COLUMNS.iter().zip(UNITS) {
        let _ = write!(s, " {k} ({u}) |");
    }
    s.push_str("\n|---|---|---|---|---|---|---|---|---|---|\n");
    for p in &r.points {
        for e in &p.estimators {
            let _ = write!(
                s,
                "| {} | {} | {}/{} | {} ± {} |",
                gx(p.point.x),
                e.estimator.label(),
                e.n_ok,
                e.n_ok + e.n_failed,
                g3(e.e_dr[0]),
                g3(e.e_dr[1])
            );
            for cs in &e.cols {
                let _ = write!(s, " {} ± {} |", g3(cs.mean), g3(cs.sd));
            }
            s.push('\n');
        }
        let _ = write!(
            s,
            "| {} | **bound** | {} | - |",
            gx(p.point.x),
            p.bound[0].n
        );
        for b in &p.bound {
            let _ = write!(s, " **{}** |", g3(b.bound_mean));
        }
        s.push('\n');
    }
    // efficiency
    let rated: Vec<Estimator> = c
        .estimators
        .iter()
        .copied()
        .filter(|e| e.has_bound())
        .collect();
    type Cell = fn(&ColumnStats) -> String;
    let sections: [(&str, Cell); 2] = [
        (
            "Efficiency: RMS error / bound [95 % interval]\n\nRMS of the signed error (of the norm for E_t and E_R) over the trials divided by sqrt(mean bound variance) (trace for E_t, E_R) over the same trials; 1 = efficient.",
            |cs| format!("{:.2} [{:.2}, {:.2}]", cs.ratio, cs.ci[0], cs.ci[1]),
        ),
        (
            "Mean error / efficient mean error\n\nThe paper's statistic (mean |error|) over the bound's expected mean |error| (sqrt(2/pi) sd for a scalar).",
            |cs| format!("{:.2}", cs.mean_ratio),
        ),
    ];
    for (title, cell) in sections {
        let _ = writeln!(s, "\n### {title}\n");
        let _ = write!(s, "| {xl} | estimator |");
        for k in COLUMNS {
            let _ = write!(s, " {k} |");
        }
        s.push_str("\n|---|---|---|---|---|---|---|---|\n");
        for p in &r.points {
            for e in p.estimators.iter().filter(|e| rated.contains(&e.estimator)) {
                let _ = write!(s, "| {} | {} |", gx(p.point.x), e.estimator.label());
                for cs in &e.cols {
                    let _ = write!(s, " {} |", cell(cs));
                }
                s.push('\n');
            }
        }
    }
    // targets
    let _ = writeln!(
        s,
        "\n### Targets\n\nML RMS ratio <= 1.10 and linear stages <= 3 at every point, per column. Misses:\n"
    );
    let mut misses = 0;
    for p in &r.points {
        for e in &p.estimators {
            let target = match e.estimator {
                Estimator::Ml => 1.10,
                Estimator::Linear => 3.0,
                _ => continue,
            };
            for (k, cs) in e.cols.iter().enumerate() {
                let v = verdict(cs, target);
                if v != "yes" {
                    misses += 1;
                    let _ = writeln!(
                        s,
                        "- {} = {}: {} {} ratio {:.2} [{:.2}, {:.2}] > {target}: {v}",
                        xl,
                        gx(p.point.x),
                        e.estimator.label(),
                        COLUMNS[k],
                        cs.ratio,
                        cs.ci[0],
                        cs.ci[1]
                    );
                }
            }
            if e.n_failed > 0 {
                let _ = writeln!(
                    s,
                    "- {} = {}: {} failed on {} of {} trials",
                    xl,
                    gx(p.point.x),
                    e.estimator.label(),
                    e.n_failed,
                    e.n_ok + e.n_failed
                );
            }
        }
    }
    if misses == 0 {
        s.push_str("- none\n");
    }
    // Table 4
    if c.estimators.contains(&Estimator::Brown) {
        let _ = writeln!(
            s,
            "\n### Table 4 comparison: division model (ours) vs Brown model on the same data\n\nMean errors and mean reprojection error E_rp (eq. 37). The data follow the division model, so the Brown fit is mis-specified: no bound.\n"
        );
        let _ = writeln!(
            s,
            "| {xl} | model | E_fu (%) | E_fv (%) | E_u0 (%) | E_v0 (%) | E_t (mm) | E_R (deg) | E_rp (px) |\n|---|---|---|---|---|---|---|---|---|"
        );
        for p in &r.points {
            for e in p
                .estimators
                .iter()
                .filter(|e| matches!(e.estimator, Estimator::Ml | Estimator::Brown))
            {
                let _ = write!(s, "| {} | {} |", gx(p.point.x), e.estimator.label());
                for cs in &e.cols {
                    let _ = write!(s, " {} |", g3(cs.mean));
                }
                let _ = writeln!(s, " {} |", g3(e.e_rp[0]));
            }
        }
    }
    s
}
