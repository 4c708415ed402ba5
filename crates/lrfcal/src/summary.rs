//! Human-readable summary of a calibration (what `lrfcal calibrate` prints).

#![warn(missing_docs)]

use crate::calib::Calibration;
use crate::camera::ModelKind;
use std::fmt::Write;

impl Calibration {
    /// Parameters with their standard deviations, the per-view residual table and the warnings.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let c = &self.camera;
        let u = &self.uncertainty;
        let _ = writeln!(
            s,
            "camera ({:?} model, {}x{})",
            c.model, c.image_size[0], c.image_size[1]
        );
        let _ = writeln!(s, "  fx    {:12.4} +- {:.4} px", c.fx, u.fx);
        let _ = writeln!(s, "  fy    {:12.4} +- {:.4} px", c.fy, u.fy);
        if u.skew > 0.0 || c.skew != 0.0 {
            let _ = writeln!(s, "  skew  {:12.4} +- {:.4} px", c.skew, u.skew);
        }
        let _ = writeln!(s, "  cx    {:12.4} +- {:.4} px", c.cx, u.cx);
        let _ = writeln!(s, "  cy    {:12.4} +- {:.4} px", c.cy, u.cy);
        match c.model {
            ModelKind::Division => {
                if let (Some(e), Some(l)) = (c.distortion_center, c.lambda) {
                    let _ = writeln!(
                        s,
                        "  du    {:12.4} +- {:.4} px",
                        e[0], u.distortion_center[0]
                    );
                    let _ = writeln!(
                        s,
                        "  dv    {:12.4} +- {:.4} px",
                        e[1], u.distortion_center[1]
                    );
                    let _ = writeln!(s, "  l1    {:12.4e} +- {:.2e} px^-2", l[0], u.lambda[0]);
                    let _ = writeln!(s, "  l2    {:12.4e} +- {:.2e} px^-4", l[1], u.lambda[1]);
                    let _ = writeln!(
                        s,
                        "  corr(du,u0) {:+.3}  corr(dv,v0) {:+.3}",
                        u.corr_center_principal[0], u.corr_center_principal[1]
                    );
                }
            }
            ModelKind::Brown => {
                if let Some(b) = c.brown {
                    for (k, name) in ["k1", "k2", "p1", "p2", "k3"].iter().enumerate() {
                        let _ = writeln!(s, "  {name}    {:12.5e} +- {:.2e}", b[k], u.brown[k]);
                    }
                }
            }
        }
        if let Some(l) = &self.laser {
            let _ = writeln!(
                s,
                "laser ({}, beam {}), laser-to-camera X_c = R X_l + t",
                l.kind,
                if l.visible { "visible" } else { "invisible" }
            );
            let o = l.origin;
            let _ = writeln!(
                s,
                "  origin     ({:.3}, {:.3}, {:.3}) +- ({:.3}, {:.3}, {:.3}) mm",
                o[0], o[1], o[2], u.origin_mm[0], u.origin_mm[1], u.origin_mm[2]
            );
            let d = l.direction;
            let _ = writeln!(
                s,
                "  direction  ({:.6}, {:.6}, {:.6}) +- {:.4} deg",
                d[0], d[1], d[2], u.direction_deg
            );
            if l.range_model != crate::calib::RangeModel::None {
                let _ = writeln!(
                    s,
                    "  range model {}",
                    l.range_model.describe(
                        l.range_scale,
                        u.range_scale,
                        l.range_offset_mm,
                        u.range_offset_mm
                    )
                );
            }
        }
        let m = &self.metrics;
        let _ = writeln!(s, "metrics");
        let _ = writeln!(
            s,
            "  reprojection RMS {:.4} px, E_rp {:.4} px, E_dr {:.4} px",
            m.reprojection_rms_px, m.e_rp, m.e_dr
        );
        if let Some(x) = m.spot_rms_px {
            let _ = writeln!(s, "  spot RMS {x:.4} px");
        }
        if let Some(x) = m.range_rms_mm {
            let _ = writeln!(s, "  range RMS {x:.4} mm");
        }
        let _ = writeln!(
            s,
            "  noise used as weights: corner {:.4} px, spot {:.4} px, range {:.4} mm ({:?} cost, {} iterations)",
            m.sigma_corner_px, m.sigma_spot_px, m.sigma_range_mm, m.cost, m.iterations
        );
        let _ = writeln!(
            s,
            "views\n  {:<16} {:>4} {:>8} {:>10} {:>10} {:>10}",
            "name", "used", "corners", "rms px", "spot px", "range mm"
        );
        for v in &self.views {
            let f = |x: Option<f64>| x.map(|x| format!("{x:.4}")).unwrap_or_else(|| "-".into());
            let _ = writeln!(
                s,
                "  {:<16} {:>4} {:>8} {:>10} {:>10} {:>10}",
                v.name,
                if v.used {
                    if v.laser_used {
                        "yes"
                    } else {
                        "cam"
                    }
                } else {
                    "no"
                },
                v.n_corners,
                f(v.corner_rms_px),
                f(v.spot_residual_px),
                f(v.range_residual_mm)
            );
        }
        if !self.warnings.is_empty() {
            let _ = writeln!(s, "warnings");
            for w in &self.warnings {
                let _ = writeln!(s, "  - {w}");
            }
        }
        s
    }
}
