//! Metrics: E_rp (eq. 37), E_dr (eq. 35) and the simulation errors of eq. 36.

#![warn(missing_docs)]

use crate::camera::Camera;
use crate::laser::Beam;
use serde::{Deserialize, Serialize};

/// Errors of an estimate against ground truth (paper eq. 36): relative focal / principal point
/// errors (%), beam origin (mm), beam direction (deg).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct TruthErrors {
    /// Relative error of `fu` (%).
    pub e_fu: f64,
    /// Relative error of `fv` (%).
    pub e_fv: f64,
    /// Relative error of `u0` (%).
    pub e_u0: f64,
    /// Relative error of `v0` (%).
    pub e_v0: f64,
    /// Beam origin error, mm (E_t).
    pub e_t: f64,
    /// Beam direction error, degrees (E_R: the laser frame's rotation error, which for a 1-D LRF
    /// is the angle between the directions).
    pub e_r: f64,
}

/// Eq. 36 errors, in percent for the intrinsics.
pub fn truth_errors(
    est: &Camera,
    est_beam: &Beam,
    truth: &Camera,
    truth_beam: &Beam,
) -> TruthErrors {
    let (a, b) = (&est.intrinsics, &truth.intrinsics);
    TruthErrors {
        e_fu: 100.0 * (a.fu - b.fu).abs() / b.fu,
        e_fv: 100.0 * (a.fv - b.fv).abs() / b.fv,
        e_u0: 100.0 * (a.u0 - b.u0).abs() / b.u0,
        e_v0: 100.0 * (a.v0 - b.v0).abs() / b.v0,
        e_t: (est_beam.origin - truth_beam.origin).norm(),
        e_r: est_beam.angle_deg(truth_beam),
    }
}

/// `[min, max]` of some values (`[inf, -inf]` when there are none): the range span a result
/// records.
pub fn span(values: impl IntoIterator<Item = f64>) -> [f64; 2] {
    values
        .into_iter()
        .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], x| {
            [lo.min(x), hi.max(x)]
        })
}
