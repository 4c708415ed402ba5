//! The non-iterative stages of paper section 4, each callable on its own:
//! [`distortion_center`] (eqs. 7-11) -> [`decouple`] (eqs. 12-21) -> [`zhang`] (eqs. 22-27)
//! -> [`laser`] (eqs. 28-32). [`linear_estimate`] runs them in order.
//!
//! Two additions to the paper make the result usable as an estimate in its own right (within
//! 3x of the Cramer-Rao bound on the Table-2 studies, docs/studies.md), not only as a start:
//! - [`decouple::polish`]: the algebraic centre and decoupling (eqs. 7-19) are biased by the
//!   corner noise (errors in variables: tens of pixels on the centre at 0.5 px); the centre,
//!   `(l1, l2)` and the homographies are polished on the corner residuals (Zhang's own
//!   geometric homography step, joint over the views because they share the lens) before eq. 21;
//! - `focal_correction`: Zhang's closed form uses the corners only, but the ranges fix the
//!   boards' depths in mm and so the focal length; with 1 mm ranges they carry most of the
//!   information on it (the bound on fu with and without them differs by 2-4x), so the focal
//!   scale from the ranges is fused with the corners' own.

pub mod decouple;
pub mod distortion_center;
pub mod laser;
pub mod zhang;

use crate::camera::{Brown, Camera, Distortion, Division, ModelKind};
use crate::error::Warning;
use crate::error::{Error, Result};
use crate::geometry::homography::dlt;
use crate::geometry::Pose;
use crate::laser::Beam;
use crate::obs::Observations;
use crate::refine::camera_block::{CenterMode, ModelOptions};
use nalgebra::{Matrix3, Vector2};

/// One view's `(board xy, distorted pixel)` correspondences.
pub type ViewPair = (Vec<Vector2<f64>>, Vec<Vector2<f64>>);

/// Minimum corners for a view to enter the linear stages (F_H has 8 degrees of freedom).
pub const MIN_CORNERS: usize = 12;

/// Accepted Gauss-Newton steps of [`decouple::polish`].
const POLISH_ITERS: usize = 8;
/// Largest relative focal step of one round of the range-based correction ([`focal_correction`]).
const MAX_FOCAL_STEP: f64 = 0.2;
/// Rounds of the focal correction at most.
const FOCAL_ROUNDS: usize = 10;
/// The step below which the focal correction stops (1 %: the linearisation's second-order error
/// is then ~1e-4, well below the focal length's bound).
const FOCAL_TOL: f64 = 0.01;
/// The focal correction's largest total factor (with 3 nearly parallel boards the closed form
/// was seen 2.5x off where the ranges placed the focal length within 2 %).
const MAX_FOCAL_FACTOR: f64 = 4.0;

/// The linear (closed-form) estimate.
#[derive(Clone, Debug)]
pub struct LinearEstimate {
    /// The camera of the closed form (distortion centre eqs. 7-11, decoupling eqs. 12-19,
    /// intrinsics eqs. 20-26).
    pub camera: Camera,
    /// Board pose per view (`None`: view not usable).
    pub poses: Vec<Option<Pose>>,
    /// The beam (`None` when the laser data do not determine it).
    pub beam: Option<Beam>,
    /// Per view: spot pixel used (false: missing or outlier).
    pub spot_inlier: Vec<bool>,
    /// Per view: range used (false: missing or outlier).
    pub range_inlier: Vec<bool>,
    /// The distortion-centre estimate (eqs. 7-11) and whether it fell back to the image centre.
    pub center: distortion_center::CenterEstimate,
    /// What the linear stages noticed (fallbacks, outliers set aside).
    pub warnings: Vec<Warning>,
}

/// `(board xy, pixel)` pairs per view, `None` for views with too few corners.
pub fn view_pairs(obs: &Observations) -> Vec<Option<ViewPair>> {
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

/// The noise model of the camera stage, a priori for the focal-scale fusion
/// ([`focal_correction`]): from [`decouple::polish`]'s residuals and normal equations.
#[derive(Clone, Debug, Default)]
struct StageNoise {
    /// Variance of the relative focal error of Zhang's closed form
    /// ([`zhang::focal_scale_variance`]).
    zhang_focal_var: Option<f64>,
    /// Corner noise variance (px^2), the polish's residual cost over its degrees of freedom.
    sigma2_px: Option<f64>,
    /// Per view: the covariance of its homography's entries (its own part, [`decouple::HomographyCovariance`]).
    h_cov: Option<Vec<nalgebra::SMatrix<f64, 9, 9>>>,
}

/// Output of [`camera_stage`]: camera, per-view homographies, centre, the closed form's
/// singular value ratio (infinite: it failed and the stage fell back) and the noise model.
type Stage = (
    Camera,
    Vec<Matrix3<f64>>,
    distortion_center::CenterEstimate,
    f64,
    StageNoise,
);

/// Camera, per-view homographies and centre from the views `idx` (stages 1-3).
fn camera_stage(
    obs: &Observations,
    pairs: &[Option<ViewPair>],
    idx: &[usize],
    model: &ModelOptions,
) -> Result<Stage> {
    let used: Vec<ViewPair> = idx
        .iter()
        .map(|&i| pairs[i].clone().unwrap_or_default())
        .collect();
    let [w, h] = obs.image_size;
    let scale = crate::refine::camera_block::half_diagonal([w, h]);
    // The stacked-F_H centre (eq. 11) is biased by the corner noise (errors in variables); it is
    // only the start of `decouple::polish` below, which estimates the centre on the corner
    // residuals. (The radial-alignment polish `distortion_center::refine_center` that was run
    // here is not needed any more: from the raw centre the polish reaches the same optimum.)
    let mut center = distortion_center::estimate_center(&used, obs.image_size);
    let mut hcov = None;
    let (hs, distortion) = match model.kind {
        ModelKind::Division => {
            let mut d = decouple::decouple(&used, center.center, scale, model.two_coeffs).ok_or(
                Error::Numerical {
                    stage: "decoupling (eq. 19)",
                    reason: "singular linear system".into(),
                },
            )?;
            // the algebraic centre and decoupling carry the errors-in-variables bias of eqs.
            // 7-19: polish centre, coefficients and homographies on the corner residuals
            // (Zhang's geometric homography step, joint because the views share the lens)
            if let Some((e, p)) = decouple::polish(
                &used,
                center.center,
                &d,
                scale,
                model.two_coeffs,
                !center.fallback,
                POLISH_ITERS,
            ) {
                center.center = e;
                hcov = p.covariance.clone();
                d = p;
            }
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
    let degenerate = || {
        Error::Degenerate {
        what: "the closed-form intrinsics have no solution (boards nearly parallel or too few distinct tilts)".into(),
        unobserved: "focal length and principal point".into(),
        fix: "tilt the board by 20-45 degrees about different axes between views".into(),
    }
    };
    let (intr, ratio) = match zhang::intrinsics(&hs, obs.image_size, !model.estimate_skew) {
        Some(x) => x,
        // Parallel boards leave Zhang's system without a solution, but with spots and ranges
        // the focal length is still observed (the ranges fix the boards' depths): start from
        // the image centre and a focal length of the image's size, which the range-based
        // correction then replaces (`focal_correction`, iterated). The infinite ratio marks it.
        None if idx
            .iter()
            .filter(|&&i| obs.views[i].laser_px.is_some() && obs.views[i].range_mm.is_some())
            .count()
            >= 4 =>
        {
            let [w, h] = obs.image_size;
            let f = 0.5 * (w + h) as f64;
            let k = crate::camera::Intrinsics::new(
                f,
                f,
                0.0,
                (w as f64 - 1.0) / 2.0,
                (h as f64 - 1.0) / 2.0,
            );
            // the camera-only focal length with that principal point, when it has one
            let k = match zhang::focal_scale_from_views(&k, &hs) {
                Some((e, _)) if e > -0.5 && e < 1.0 => {
                    crate::camera::Intrinsics::new(f * (1.0 + e), f * (1.0 + e), 0.0, k.u0, k.v0)
                }
                _ => k,
            };
            (k, f64::INFINITY)
        }
        None => return Err(degenerate()),
    };
    let mut camera = Camera {
        intrinsics: intr,
        distortion,
    };
    if let (Distortion::Division(d), CenterMode::Tied) = (&mut camera.distortion, model.center) {
        d.center = [intr.u0, intr.v0];
    }
    let noise = StageNoise {
        zhang_focal_var: hcov.as_ref().and_then(|c| {
            ratio
                .is_finite()
                .then(|| zhang::focal_scale_variance(&hs, obs.image_size, !model.estimate_skew, c))
                .flatten()
        }),
        sigma2_px: hcov.as_ref().map(|c| c.sigma2),
        h_cov: hcov.map(|c| c.views.into_iter().map(|v| v.0).collect()),
    };
    Ok((camera, hs, center, ratio, noise))
}

/// RMS residual (px) of a view's undistorted corners against its decoupled homography (eq. 21):
/// consistent with the shared distortion but free of the shared intrinsics and poses, so a
/// mislabelled board stands out even when it has pulled the shared estimate.
fn view_rms(camera: &Camera, h: &Matrix3<f64>, pair: &ViewPair) -> f64 {
    let mut s = 0.0;
    let mut n = 0usize;
    for (bp, x) in pair.0.iter().zip(&pair.1) {
        if let Some(xu) = camera.undistort(x) {
            s += (crate::geometry::homography::apply(h, bp) - xu).norm_squared();
            n += 1;
        }
    }
    if n < pair.0.len() / 2 {
        return f64::INFINITY;
    }
    (s / n.max(1) as f64).sqrt()
}

use crate::stats::median_owned as median;

/// Run the linear stages, rejecting views that do not fit the linear model (a mislabelled board
/// would otherwise corrupt the shared distortion centre and intrinsics).
pub fn linear_estimate(
    obs: &Observations,
    model: &ModelOptions,
    invisible_threshold_mm: f64,
) -> Result<LinearEstimate> {
    linear_estimate_with_noise(obs, model, invisible_threshold_mm, 1.0)
}

/// [`linear_estimate`] with the range noise (mm, as [`crate::Options::sigma_range_mm`]): the
/// a-priori weight of the range-based focal scale (`focal_correction`).
pub fn linear_estimate_with_noise(
    obs: &Observations,
    model: &ModelOptions,
    invisible_threshold_mm: f64,
    sigma_range_mm: f64,
) -> Result<LinearEstimate> {
    let pairs = view_pairs(obs);
    let mut warnings = Vec::new();
    let mut idx: Vec<usize> = (0..pairs.len()).filter(|&i| pairs[i].is_some()).collect();
    for (i, p) in pairs.iter().enumerate() {
        if p.is_none() {
            warnings.push(Warning::view(
                &obs.views[i].name,
                format!("fewer than {MIN_CORNERS} corners: view not used; retake it with the whole board in the image"),
            ));
        }
    }
    let need = 3;
    if idx.len() < need {
        return Err(Error::TooFewViews {
            usable: idx.len(),
            needed: need,
            hint: "add views of the board at different tilts".into(),
        });
    }
    let mut stage = camera_stage(obs, &pairs, &idx, model);
    // (an infinite ratio: the closed form failed and `camera_stage` fell back, see there)
    let failed = |st: &Result<Stage>| st.as_ref().map_or(true, |s| s.3.is_infinite());
    if failed(&stage) && idx.len() > need {
        // one bad view can make the closed form fail: retry without each view in turn
        let mut best: Option<(usize, f64)> = None;
        for k in 0..idx.len() {
            let sub: Vec<usize> = idx
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != k)
                .map(|(_, &i)| i)
                .collect();
            if let Ok((cam, hs, _, r, _)) = camera_stage(obs, &pairs, &sub, model) {
                if r.is_infinite() {
                    continue;
                }
                let errs: Vec<f64> = sub
                    .iter()
                    .zip(&hs)
                    .map(|(&i, h)| {
                        pairs[i]
                            .as_ref()
                            .map_or(f64::INFINITY, |p| view_rms(&cam, h, p))
                    })
                    .collect();
                let m = median(errs);
                if best.is_none_or(|b| m < b.1) {
                    best = Some((k, m));
                }
            }
        }
        if let Some((k, _)) = best {
            let i = idx.remove(k);
            warnings.push(Warning::view(
                &obs.views[i].name,
                "the closed-form intrinsics fail with this view and succeed without it: view rejected (mis-detected board?)".into(),
            ));
            stage = camera_stage(obs, &pairs, &idx, model);
        }
    }
    let (mut camera, mut hs, mut center, mut ratio, mut noise) = stage?;
    // iterative rejection of views that the linear model does not fit
    loop {
        let errs: Vec<f64> = idx
            .iter()
            .zip(&hs)
            .map(|(&i, h)| {
                pairs[i]
                    .as_ref()
                    .map_or(f64::INFINITY, |p| view_rms(&camera, h, p))
            })
            .collect();
        let med = median(errs.clone());
        let (k, worst) = errs
            .iter()
            .enumerate()
            .fold((0, 0.0), |a, (k, &e)| if e > a.1 { (k, e) } else { a });
        if idx.len() <= need || !(worst > 5.0 * med && worst > 2.0) {
            break;
        }
        let i = idx[k];
        let sub: Vec<usize> = idx.iter().copied().filter(|&j| j != i).collect();
        let Ok(next) = camera_stage(obs, &pairs, &sub, model) else {
            break;
        };
        if next.3.is_infinite() && ratio.is_finite() {
            break; // without the view the closed form fails: keep it
        }
        warnings.push(Warning::view(
            &obs.views[i].name,
            format!("linear-stage corner RMS {worst:.1} px is {:.0}x the median view ({med:.2} px): mis-detected board? view rejected", worst / med),
        ));
        idx = sub;
        (camera, hs, center, ratio, noise) = next;
    }
    if center.fallback && model.center == CenterMode::Free && model.kind == ModelKind::Division {
        warnings.push(Warning::global(format!(
            "distortion too weak to place its centre (F_H stack ratio {:.3}): using the image centre as the initial centre",
            center.ratio
        )));
    }
    // `camera_stage`'s fallback for boards that leave Zhang's system without a solution
    let zhang_failed = ratio.is_infinite();
    if zhang_failed {
        warnings.push(Warning::global(
            "closed-form intrinsics have no solution (boards nearly parallel): principal point started at the image centre, focal length from the ranges".into(),
        ));
    } else if ratio > 0.5 {
        warnings.push(Warning::global(format!(
            "closed-form intrinsics poorly conditioned (singular value ratio {ratio:.2}): boards may be nearly parallel"
        )));
    }
    let poses_of = |camera: &Camera| {
        let mut poses = vec![None; obs.views.len()];
        for (k, &i) in idx.iter().enumerate() {
            poses[i] = zhang::pose_from_homography(&camera.intrinsics, &hs[k]);
        }
        poses
    };
    let mut poses = poses_of(&camera);
    let mut beam_warnings = Vec::new();
    let (mut beam, mut spot_inlier, mut range_inlier) = initial_beam(
        obs,
        &camera,
        &poses,
        invisible_threshold_mm,
        &mut beam_warnings,
    );
    // The fused correction is linearised about the current focal length: iterated while it is
    // not small (its second-order error is ~eps^2), each step limited to MAX_FOCAL_STEP. With 3
    // views the closed form is sometimes 10-40 % off (nearly parallel boards) and the ranges
    // still place the focal length: a single step capped at 20 % (as before) left those
    // trials at 20-44 % error (one at 150 %). The total correction stays within
    // MAX_FOCAL_FACTOR (beyond it, something other than the focal length is wrong); from the
    // parallel-board fallback the start is the image's size and the factor is not limited.
    let f0 = camera.intrinsics.fu;
    for _ in 0..FOCAL_ROUNDS {
        let Some(eps) = focal_correction(
            obs,
            &camera,
            &idx,
            &hs,
            &noise,
            sigma_range_mm,
            (&beam, &spot_inlier, &range_inlier),
        ) else {
            break;
        };
        let eps = eps.clamp(-MAX_FOCAL_STEP, MAX_FOCAL_STEP);
        let total = camera.intrinsics.fu * (1.0 + eps) / f0;
        if !zhang_failed && !(1.0 / MAX_FOCAL_FACTOR..=MAX_FOCAL_FACTOR).contains(&total) {
            break;
        }
        let mut c = camera;
        c.intrinsics.fu *= 1.0 + eps;
        c.intrinsics.fv *= 1.0 + eps;
        c.intrinsics.skew *= 1.0 + eps;
        let p = poses_of(&c);
        let mut w = Vec::new();
        let (b, s, r) = initial_beam(obs, &c, &p, invisible_threshold_mm, &mut w);
        if b.is_none() {
            break;
        }
        (
            camera,
            poses,
            beam,
            spot_inlier,
            range_inlier,
            beam_warnings,
        ) = (c, p, b, s, r, w);
        if eps.abs() < FOCAL_TOL {
            break;
        }
    }
    for &i in &idx {
        if poses[i].is_none() {
            warnings.push(Warning::view(
                &obs.views[i].name,
                "board pose has no solution: view not used".into(),
            ));
        }
    }
    warnings.extend(beam_warnings);
    Ok(LinearEstimate {
        camera,
        poses,
        beam,
        spot_inlier,
        range_inlier,
        center,
        warnings,
    })
}

/// The focal scale correction of the linear stages: Zhang's closed form uses the corners only,
/// but the ranges (mm) fix the boards' depths and so the focal length
/// ([`laser::focal_scale_from_ranges`]); the two estimates (the camera-only one re-solved with
/// [`zhang::focal_scale_from_views`]) are fused by their inverse variances. `None` without a
/// visible beam, with fewer than 3 spot + range views, or when the estimates are unusable.
///
/// The fusion weights are a-priori variances from the noise model where the division model's
/// polish gives one ([`StageNoise`]): the residuals of the two fits have few degrees of freedom
/// with few views (3 views: 3 for the ranges), and the camera-only fit's residuals miss the
/// principal point's uncertainty. Measured at 3 views (100 trials, 0.5 px, 1 mm, mean error over
/// the bound's): E_fu 3.52 with the residual variances, 2.60 iterated, 2.20 with Zhang's
/// propagated variance, 1.92 with the range side's a-priori variance too (docs/studies.md).
fn focal_correction(
    obs: &Observations,
    camera: &Camera,
    idx: &[usize],
    hs: &[Matrix3<f64>],
    noise: &StageNoise,
    sigma_range_mm: f64,
    (beam, spot_inlier, range_inlier): (&Option<Beam>, &[bool], &[bool]),
) -> Option<f64> {
    let beam = beam.as_ref()?;
    let mut h_cov = Vec::new();
    let views: Vec<(Matrix3<f64>, Vector2<f64>, f64)> = idx
        .iter()
        .zip(hs)
        .enumerate()
        .filter_map(|(k, (&i, h))| {
            let v = &obs.views[i];
            match (v.laser_px, v.range_mm) {
                (Some(px), Some(r)) if spot_inlier[i] && range_inlier[i] => {
                    if let Some(l) = noise.h_cov.as_ref().and_then(|c| c.get(k)) {
                        h_cov.push(*l);
                    }
                    Some((*h, Vector2::new(px[0], px[1]), r))
                }
                _ => None,
            }
        })
        .collect();
    let h_cov = (h_cov.len() == views.len()).then_some(h_cov.as_slice());
    // a-priori weights: the spot noise taken as the corners' (estimated by the polish over all
    // corners), the range noise as given
    let nz = noise
        .sigma2_px
        .filter(|_| sigma_range_mm.is_finite() && sigma_range_mm > 0.0)
        .map(|s2| (s2.sqrt(), sigma_range_mm));
    let (er, vr) = laser::focal_scale_from_ranges(camera, &views, &beam.direction, nz, h_cov)?;
    // the camera-only estimate, with the a-priori variance of Zhang's focal length (its own
    // residual variance holds the principal point and was ~10x too small with 3 views)
    let zv = zhang::focal_scale_from_views(&camera.intrinsics, hs)
        .map(|(e, v)| (e, noise.zhang_focal_var.unwrap_or(v)));
    let (eps, var) = match zv {
        Some((ec, vc)) => (
            (er / vr + ec / vc) / (1.0 / vr + 1.0 / vc),
            1.0 / (1.0 / vr + 1.0 / vc),
        ),
        None => (er, vr),
    };
    (eps.is_finite() && var.is_finite()).then_some(eps)
}

/// Beam from spots when at least two views show one, else from planes and ranges.
fn initial_beam(
    obs: &Observations,
    camera: &Camera,
    poses: &[Option<Pose>],
    threshold_mm: f64,
    warnings: &mut Vec<Warning>,
) -> (Option<Beam>, Vec<bool>, Vec<bool>) {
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
        let (beam, spot_ok, range_ok) = laser::robust_beam_from_spots(&spots, &ranges);
        let mut sm = vec![false; n];
        let mut rm = vec![false; n];
        for (k, &i) in which.iter().enumerate() {
            sm[i] = spot_ok[k];
            rm[i] = range_ok[k];
            if !spot_ok[k] {
                warnings.push(Warning::view(&obs.views[i].name, "laser spot is off the line through the other spots (reflection or wrong blob?): spot not used".into()));
            } else if ranges[k].is_some() && !range_ok[k] {
                warnings.push(Warning::view(
                    &obs.views[i].name,
                    format!("range {:.1} mm disagrees with the other views' beam origin: range not used", ranges[k].unwrap_or(f64::NAN)),
                ));
            }
        }
        // views with a range but no spot still constrain the beam through their plane
        for (i, v) in obs.views.iter().enumerate() {
            if poses[i].is_some() && v.range_mm.is_some() && v.laser_px.is_none() {
                rm[i] = true;
            }
        }
        if beam.is_none() {
            warnings.push(Warning::global(
                "laser spots seen but no view has a range: the beam origin cannot be placed".into(),
            ));
        }
        return (beam, sm, rm);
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
        return (None, vec![false; n], vec![false; n]);
    }
    if planes.len() < 6 {
        warnings.push(Warning::global(format!(
            "beam not visible and only {} views with a range: the invisible-beam solve needs at least 6",
            planes.len()
        )));
        return (None, vec![false; n], vec![false; n]);
    }
    match laser::beam_from_planes_ransac(&planes, &rs, threshold_mm, 7) {
        Some((b, inl)) => {
            let mut mask = vec![false; n];
            for (k, &i) in which.iter().enumerate() {
                mask[i] = inl[k];
                if !inl[k] {
                    warnings.push(Warning::view(
                        &obs.views[i].name,
                        if threshold_mm > 0.0 {
                            format!("range is a RANSAC outlier (more than {threshold_mm:.0} mm off its board plane): range not used")
                        } else {
                            "range is a RANSAC outlier of the linear stage (beyond 3.29 robust std of the board-plane residuals): range not used".into()
                        },
                    ));
                }
            }
            (Some(b), vec![false; n], mask)
        }
        None => {
            warnings.push(Warning::global(
                "invisible-beam solve failed: planes and ranges do not determine a line".into(),
            ));
            (None, vec![false; n], vec![false; n])
        }
    }
}
