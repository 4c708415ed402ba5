//! Plain-text summaries the CLI prints (no feature needed): the 2-D / 3-D result
//! ([`scanner_summary`]; the 1-D one is [`crate::Calibration::summary`]). The bootstrap of every
//! laser kind prints as [`crate::validate::BootstrapReport::table`].

use crate::lrf::LrfCalibration;
use std::fmt::Write;

/// A std for the summary: never `0.000` for an estimated quantity: `undet.` when it could not
/// be computed (a degenerate result), `held` when the parameter was not estimated.
pub fn std_str(x: f64, prec: usize) -> String {
    if !x.is_finite() {
        "undet.".into()
    } else if x <= 0.0 {
        "held".into()
    } else {
        format!("{x:.prec$}")
    }
}

/// Text summary of a 2-D / 3-D result: joint and camera-only camera, the extrinsic with its
/// std, the range model, the metrics and the per-view table (what `lrfcal calibrate --lrf 2d|3d`
/// prints).
pub fn scanner_summary(c: &LrfCalibration) -> String {
    let mut s = String::new();
    let (k, u, k0, u0) = (
        &c.camera,
        &c.uncertainty,
        &c.camera_only,
        &c.camera_only_uncertainty,
    );
    let _ = writeln!(
        s,
        "camera ({:?}, {}x{})        joint                 camera only",
        k.model, k.image_size[0], k.image_size[1]
    );
    for (n, a, sa, b, sb) in [
        ("fx", k.fx, u.fx, k0.fx, u0.fx),
        ("fy", k.fy, u.fy, k0.fy, u0.fy),
        ("cx", k.cx, u.cx, k0.cx, u0.cx),
        ("cy", k.cy, u.cy, k0.cy, u0.cy),
    ] {
        let _ = writeln!(
            s,
            "  {n}  {a:12.3} +- {:>8} px   {b:12.3} +- {:>8} px",
            std_str(sa, 3),
            std_str(sb, 3)
        );
    }
    let l = &c.laser;
    let _ = writeln!(s, "laser ({}): X_c = R X_l + t", l.base.kind);
    for row in &l.base.rotation {
        let _ = writeln!(s, "  R  [{:+.6} {:+.6} {:+.6}]", row[0], row[1], row[2]);
    }
    let t = l.base.translation;
    let ts = l.translation_std_mm.map(|x| std_str(x, 2));
    let rs = l.rotation_std_deg.map(|x| std_str(x, 4));
    let _ = writeln!(
        s,
        "  t  ({:.2} +- {}, {:.2} +- {}, {:.2} +- {}) mm",
        t[0], ts[0], t[1], ts[1], t[2], ts[2]
    );
    let _ = writeln!(
        s,
        "  rotation std about camera x/y/z: {} / {} / {} deg",
        rs[0], rs[1], rs[2]
    );
    if c.status != "ok" {
        let _ = writeln!(
            s,
            "  STATUS {}: not determined: {}",
            c.status.to_uppercase(),
            c.undetermined.join("; ")
        );
    }
    if l.base.range_model != crate::calib::RangeModel::None {
        let _ = writeln!(
            s,
            "  range model (measured = scale * true + offset) {}",
            l.base.range_model.describe(
                l.base.range_scale,
                c.uncertainty.range_scale,
                l.base.range_offset_mm,
                c.uncertainty.range_offset_mm
            )
        );
    }
    let m = &c.metrics;
    let _ = writeln!(s, "corner RMS {:.3} px; point-to-plane median {:.2} mm, RMS {:.2} mm ({} board points, {} outliers); sigma scan {:.2} mm", m.reprojection_rms_px, m.point_plane_median_mm, m.point_plane_rms_mm, m.n_board_points, m.n_outlier_points, m.sigma_scan_mm);
    let _ = writeln!(
        s,
        "{:<16} {:>7} {:>6} {:>8} {:>6} {:>8} {:>9} {:>9}  laser",
        "view", "corners", "cands", "board", "rings", "outliers", "med mm", "rms mm"
    );
    if c.views.iter().any(|v| v.rings_expected.is_some()) {
        let _ = writeln!(s, "(rings: with >= 3 board points / expected to cross the pattern at the calibrated extrinsic)");
    }
    for v in &c.views {
        let f = |x: Option<f64>| x.map(|x| format!("{x:.2}")).unwrap_or_else(|| "-".into());
        let missed = if v.rings_missed.is_empty() {
            String::new()
        } else {
            let r: Vec<String> = v
                .rings_missed
                .iter()
                .map(|m| format!("{} ({:+.1} deg)", m.ring, m.elevation_deg))
                .collect();
            format!("; rings that missed: {}", r.join(", "))
        };
        let why = if v.laser_used {
            format!("used{missed}")
        } else {
            format!(
                "NOT USED: {}",
                v.reason.as_deref().unwrap_or(if v.used {
                    "no board points"
                } else {
                    "the board was not found in the image"
                })
            ) + &missed
        };
        let _ = writeln!(
            s,
            "{:<16} {:>7} {:>6} {:>8} {:>6} {:>8} {:>9} {:>9}  {why}",
            v.name,
            v.n_corners,
            v.n_candidates,
            v.n_board_points,
            match (v.n_rings, v.rings_expected) {
                (Some(r), Some(e)) => format!("{r}/{e}"),
                (Some(r), None) => r.to_string(),
                (None, Some(e)) => format!("0/{e}"),
                (None, None) => "-".into(),
            },
            v.n_outliers,
            f(v.point_plane_median_mm),
            f(v.point_plane_rms_mm)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_std_is_never_printed_as_zero() {
        assert_eq!(std_str(0.0, 3), "held");
        assert_eq!(std_str(f64::NAN, 3), "undet.");
        assert_eq!(std_str(0.01234, 3), "0.012");
    }
}
