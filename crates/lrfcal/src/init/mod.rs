//! The non-iterative stages of paper section 4, each callable on its own:
//! [`distortion_center`] (eqs. 7-11) -> [`decouple`] (eqs. 12-21) -> [`zhang`] (eqs. 22-27)
//! -> [`laser`] (eqs. 28-32). [`linear_estimate`] runs them in order.

pub mod decouple;
pub mod distortion_center;
pub mod laser;
pub mod zhang;

use crate::calib::{CenterMode, ModelOptions, Warning};
use crate::camera::{Brown, Camera, Distortion, Division, ModelKind};
use crate::error::{Error, Result};
use crate::geometry::homography::dlt;
use crate::geometry::Pose;
use crate::laser::Beam;
use crate::obs::Observations;
use nalgebra::Vector2;

/// Minimum corners for a view to enter the linear stages (F_H has 8 degrees of freedom).
pub const MIN_CORNERS: usize = 12;

/// The linear (closed-form) estimate.
#[derive(Clone, Debug)]
pub struct LinearEstimate {
    pub camera: Camera,
    /// Board pose per view (`None`: view not usable).
    pub poses: Vec<Option<Pose>>,
    /// The beam (`None` when the laser data do not determine it).
    pub beam: Option<Beam>,
    /// Per view: laser data used for the beam (false: missing or RANSAC outlier).
    pub laser_inlier: Vec<bool>,
    pub center: distortion_center::CenterEstimate,
    pub warnings: Vec<Warning>,
}

/// `(board xy, pixel)` pairs per view, `None` for views with too few corners.
pub fn view_pairs(obs: &Observations) -> Vec<Option<(Vec<Vector2<f64>>, Vec<Vector2<f64>>)>> {
    obs.views
        .iter()
        .map(|v| {
            let c = v.correspondences(&obs.board);
            (c.len() >= MIN_CORNERS).then(|| {
                (
                    c.iter().map(|(b, _)| b.xy()).collect(),
                    c.iter().map(|(_, x)| *x).collect(),
                )
            })
        })
        .collect()
}

/// Run the linear stages.
pub fn linear_estimate(
    obs: &Observations,
    model: &ModelOptions,
    invisible_threshold_mm: f64,
) -> Result<LinearEstimate> {
    let pairs = view_pairs(obs);
    let mut warnings = Vec::new();
    let idx: Vec<usize> = (0..pairs.len()).filter(|&i| pairs[i].is_some()).collect();
    for (i, p) in pairs.iter().enumerate() {
        if p.is_none() {
            warnings.push(Warning::view(
                &obs.views[i].name,
                format!("fewer than {MIN_CORNERS} corners: view not used; retake it with the whole board in the image"),
            ));
        }
    }
    let need = if model.estimate_skew { 3 } else { 3 };
    if idx.len() < need {
        return Err(Error::TooFewViews {
            usable: idx.len(),
            needed: need,
            hint: "add views of the board at different tilts".into(),
        });
    }
    let used: Vec<(Vec<Vector2<f64>>, Vec<Vector2<f64>>)> = idx
        .iter()
        .map(|&i| pairs[i].clone().unwrap_or_default())
        .collect();
    let [w, h] = obs.image_size;
    let scale = 0.5 * ((w as f64).powi(2) + (h as f64).powi(2)).sqrt();

    let center = distortion_center::estimate_center(&used, obs.image_size);
    let (hs, distortion) = match model.kind {
        ModelKind::Division => {
            if center.fallback && model.center == CenterMode::Free {
                warnings.push(Warning::global(format!(
                    "distortion too weak to place its centre (F_H stack ratio {:.3}): using the image centre as the initial centre",
                    center.ratio
                )));
            }
            let d = decouple::decouple(&used, center.center, scale, model.two_coeffs).ok_or(
                Error::Numerical {
                    stage: "decoupling (eq. 19)",
                    reason: "singular linear system".into(),
                },
            )?;
            (
                d.homographies,
                Distortion::Division(Division::new(
                    [center.center.x, center.center.y],
                    d.l1,
                    d.l2,
                )),
            )
        }
        ModelKind::Brown => {
            let hs: Option<Vec<_>> = used.iter().map(|(b, x)| dlt(b, x)).collect();
            let hs = hs.ok_or(Error::Numerical {
                stage: "homography",
                reason: "DLT failed".into(),
            })?;
            (hs, Distortion::Brown(Brown::default()))
        }
    };
    let (intr, ratio) = zhang::intrinsics(&hs, obs.image_size, !model.estimate_skew).ok_or_else(|| Error::Degenerate {
        what: "the closed-form intrinsics have no solution (boards nearly parallel or too few distinct tilts)".into(),
        unobserved: "focal length and principal point".into(),
        fix: "tilt the board by 20-45 degrees about different axes between views".into(),
    })?;
    if ratio > 0.5 {
        warnings.push(Warning::global(format!(
            "closed-form intrinsics poorly conditioned (singular value ratio {ratio:.2}): boards may be nearly parallel"
        )));
    }
    let mut camera = Camera {
        intrinsics: intr,
        distortion,
    };
    if let (Distortion::Division(d), CenterMode::Tied) = (&mut camera.distortion, model.center) {
        d.center = [intr.u0, intr.v0];
    }
    let mut poses = vec![None; obs.views.len()];
    for (k, &i) in idx.iter().enumerate() {
        poses[i] = zhang::pose_from_homography(&intr, &hs[k]);
        if poses[i].is_none() {
            warnings.push(Warning::view(
                &obs.views[i].name,
                "board pose has no solution: view not used".into(),
            ));
        }
    }
    let (beam, laser_inlier) =
        initial_beam(obs, &camera, &poses, invisible_threshold_mm, &mut warnings);
    Ok(LinearEstimate {
        camera,
        poses,
        beam,
        laser_inlier,
        center,
        warnings,
    })
}

/// Beam from spots when at least two views show one, else from planes and ranges.
fn initial_beam(
    obs: &Observations,
    camera: &Camera,
    poses: &[Option<Pose>],
    threshold_mm: f64,
    warnings: &mut Vec<Warning>,
) -> (Option<Beam>, Vec<bool>) {
    let n = obs.views.len();
    let mut spots = Vec::new();
    let mut ranges = Vec::new();
    let mut which = Vec::new();
    for (i, v) in obs.views.iter().enumerate() {
        if let (Some(p), Some(px)) = (&poses[i], v.laser_px) {
            if let Some(s) = laser::spot_point(camera, p, &Vector2::new(px[0], px[1])) {
                spots.push(s);
                ranges.push(v.range_mm);
                which.push(i);
            }
        }
    }
    if spots.len() >= 2 {
        let beam = laser::beam_from_spots(&spots, &ranges);
        let mut mask = vec![false; n];
        for &i in &which {
            mask[i] = true;
        }
        if beam.is_none() {
            warnings.push(Warning::global(
                "laser spots seen but no view has a range: the beam origin cannot be placed".into(),
            ));
        }
        return (beam, mask);
    }
    // invisible beam
    let mut planes = Vec::new();
    let mut rs = Vec::new();
    let mut which = Vec::new();
    for (i, v) in obs.views.iter().enumerate() {
        if let (Some(p), Some(r)) = (&poses[i], v.range_mm) {
            planes.push(p.plane());
            rs.push(r);
            which.push(i);
        }
    }
    if planes.is_empty() {
        return (None, vec![false; n]);
    }
    if planes.len() < 6 {
        warnings.push(Warning::global(format!(
            "beam not visible and only {} views with a range: the invisible-beam solve needs at least 6",
            planes.len()
        )));
        return (None, vec![false; n]);
    }
    match laser::beam_from_planes_ransac(&planes, &rs, threshold_mm, 7) {
        Some((b, inl)) => {
            let mut mask = vec![false; n];
            for (k, &i) in which.iter().enumerate() {
                mask[i] = inl[k];
                if !inl[k] {
                    warnings.push(Warning::view(
                        &obs.views[i].name,
                        format!("range is a RANSAC outlier (more than {threshold_mm:.0} mm off its board plane): laser data of this view not used"),
                    ));
                }
            }
            (Some(b), mask)
        }
        None => {
            warnings.push(Warning::global(
                "invisible-beam solve failed: planes and ranges do not determine a line".into(),
            ));
            (None, vec![false; n])
        }
    }
}
