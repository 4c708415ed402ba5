//! Plausibility checks that catch a confident wrong answer no residual threshold flags alone.

use crate::calib::Options;
use crate::camera::Camera;
use crate::geometry::Pose;
use crate::laser::Beam;
use crate::obs::Observations;
use nalgebra::{Vector2, Vector3};

/// Ranges in the wrong unit (metres, centimetres, inches or micrometres written as mm).
///
/// From the linear (closed-form) stage, whose beam line does not depend on the range values when
/// the spot is visible (paper section 4.3: spot points on the board planes), each view's laser
/// point `P_i` is placed on its board plane; differences of readings must equal the distances
/// between these points, `|r_i - r_j| = |P_i - P_j|` (eq. 31 with unit scale). The median ratio
/// over pairs more than 20 mm apart is the unit factor; a warning names it when it is outside
/// 0.8..1.25. Without a visible spot the points come from the linear beam line and the board
/// planes. `None`: consistent, or not enough laser data to tell.
pub fn range_unit(obs: &Observations, opts: &Options) -> Option<String> {
    let lin = crate::calibrate(
        obs,
        &Options {
            linear_only: true,
            ..opts.clone()
        },
    )
    .ok()?;
    range_unit_in(obs, &lin)
}

/// [`range_unit`] on the board poses and camera of a calibration (`calibrate` runs it on its
/// refined result when the fitted range residuals are inconsistent with the range noise).
pub fn range_unit_in(obs: &Observations, cal: &crate::Calibration) -> Option<String> {
    let poses: Vec<Option<Pose>> = cal
        .views
        .iter()
        .map(|v| v.pose.as_ref().map(Pose::from))
        .collect();
    let k = range_ratio(obs, &cal.camera(), &poses, cal.beam().as_ref())?;
    unit_message(k).map(|(m, _)| m)
}

/// Median of `|r_i - r_j| / |P_i - P_j|` over view pairs whose laser points `P` (spot ray, or
/// the beam, met with the board plane) are more than 20 mm apart; `None` with fewer than 3 pairs.
pub fn range_ratio(
    obs: &Observations,
    cam: &Camera,
    poses: &[Option<Pose>],
    beam: Option<&Beam>,
) -> Option<f64> {
    let mut pts: Vec<(f64, Vector3<f64>)> = Vec::new();
    for (v, pose) in obs.views.iter().zip(poses) {
        let (Some(r), Some(pose)) = (v.range_mm, pose.as_ref()) else {
            continue;
        };
        if !(r.is_finite() && r > 0.0) {
            continue;
        }
        let (n, t) = pose.plane();
        // a line o + s d meets the plane n.(X - t) = 0 at s = n.(t - o) / n.d
        let hit = |o: Vector3<f64>, d: Vector3<f64>| {
            let den = n.dot(&d);
            (den.abs() > 1e-9).then(|| o + d * (n.dot(&(t - o)) / den))
        };
        let p = match (v.laser_px, beam) {
            (Some(px), _) => cam
                .ray(&Vector2::new(px[0], px[1]))
                .and_then(|d| hit(Vector3::zeros(), d)),
            (None, Some(b)) => hit(b.origin, b.direction),
            (None, None) => None,
        };
        if let Some(p) = p.filter(|p| p.iter().all(|x| x.is_finite())) {
            pts.push((r, p));
        }
    }
    let mut ratios = Vec::new();
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            let dp = (pts[i].1 - pts[j].1).norm();
            if dp > 20.0 {
                ratios.push((pts[i].0 - pts[j].0).abs() / dp);
            }
        }
    }
    if ratios.len() < 3 {
        return None;
    }
    crate::stats::median_mut(&mut ratios)
}

/// The warning for a range ratio `k` outside 0.8..1.25, and whether `k` matches a common unit
/// mistake (metres, centimetres, inches, micrometres) within 20 %.
pub fn unit_message(k: f64) -> Option<(String, bool)> {
    if (0.8..=1.25).contains(&k) {
        return None;
    }
    let guess = [
        (0.001, "metres", "multiply them by 1000"),
        (0.01, "centimetres", "multiply them by 10"),
        (1.0 / 25.4, "inches", "multiply them by 25.4"),
        (1000.0, "micrometres", "divide them by 1000"),
    ]
    .into_iter()
    .find(|(f, _, _)| (k / f - 1.0).abs() < 0.2);
    Some(match guess {
        Some((_, unit, fix)) => (
            format!(
                "the range readings change by {k:.4} mm per mm of distance between the laser \
                 points: they look like {unit}, not millimetres; {fix}"
            ),
            true,
        ),
        None => (
            format!(
                "the range readings change by {k:.3} mm per mm of distance between the laser \
                 points (expected 1): a wrong unit or a range scale error; check the unit or try \
                 --range-model scale"
            ),
            false,
        ),
    })
}

/// Distortion too weak to place its centre, judged from the refined covariance.
///
/// The distortion centre `e` of the division model (paper eq. 3) is observable only through the
/// distortion itself: as `lambda -> 0` its column of the Jacobian vanishes and its covariance
/// grows without bound. The linear stage falls back to the image centre when the `F_H` stack
/// (section 4.1) does not determine it, but with noise that stack can look determined while the
/// refined centre wanders off the image. This check reads the refined covariance: a centre
/// standard deviation above a quarter of the image size means the data do not place it. The
/// intrinsics are not affected (their covariance is separate); the advice is to tie the centre.
pub fn distortion_centre(cal: &crate::Calibration) -> Option<String> {
    let c = &cal.camera;
    let centre = c.distortion_center?;
    if centre == [c.cx, c.cy] {
        return None; // tied to the principal point (--center tied): placed by the pinhole part
    }
    let s = cal.uncertainty.distortion_center;
    let limit = 0.25 * c.image_size[0].max(c.image_size[1]) as f64;
    let sd = s[0].max(s[1]);
    // no distortion detected at all: every coefficient within 3 sigma of zero
    let undetected = c.lambda.is_some_and(|l| {
        let u = cal.uncertainty.lambda;
        l[0].abs() < 3.0 * u[0] && l[1].abs() < 3.0 * u[1]
    });
    if sd.is_finite() && sd <= limit && !undetected {
        return None;
    }
    let lambda = c
        .lambda
        .map(|l| {
            format!(
                "; lambda1 = {:.3e} +- {:.1e}",
                l[0], cal.uncertainty.lambda[0]
            )
        })
        .unwrap_or_default();
    Some(format!(
        "distortion too weak to place its centre: the refined centre ({:.0}, {:.0}) has a \
         standard deviation of ({:.0}, {:.0}) px{lambda}; the centre is not determined by these \
         views (focal length and principal point are unaffected): calibrate with --center tied",
        centre[0], centre[1], s[0], s[1]
    ))
}
