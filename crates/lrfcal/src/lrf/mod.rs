//! 2-D line-scan LRFs and 3-D LiDARs calibrated with the same checkerboard, the same camera
//! calibration and the same refinement machinery as the 1-D case (project issue #6).
//!
//! Pipeline of [`calibrate_scans`]:
//! 1. camera-only calibration ([`crate::calibrate`], corners only) -> board planes
//!    `n_i . X = d_i` in the camera frame;
//! 2. board candidates in every scan ([`segment`]): straight segments (2-D) or bounded plane
//!    regions (3-D), gated by the board's size; a user [`Region`] when automation fails;
//! 3. which candidate is the board: RANSAC over views of the closed-form extrinsic
//!    ([`closed_form`]: Zhang-Pless for 2-D, plane-to-plane for 3-D), then every view's board
//!    points re-taken *guided* by that extrinsic (points within the printed pattern's rectangle and
//!    near its plane);
//! 4. joint Levenberg-Marquardt ([`problem`]) over camera, extrinsic and board poses with corner
//!    and point-to-plane residuals weighted by their noise (re-estimated), outlier points
//!    rejected; covariance -> uncertainty of the 6-DOF extrinsic, observability warnings.
//!
//! Convention: `X_c = R X_l + t` (laser to camera, mm), like the 1-D result.
#![allow(clippy::needless_range_loop)]

pub mod closed_form;
#[cfg(feature = "detect")]
pub mod dataset;
pub mod io;
pub mod observe;
pub mod problem;
pub mod range_model;
pub mod segment;
pub mod select3d;
pub mod sim;

use crate::calib::{
    uncertainty_of, CameraResult, CenterMode, LaserResult, Options, RangeModel, Uncertainty,
    Warning,
};
use crate::camera::ModelKind;
use crate::error::{Error, Result};
use crate::geometry::{Pose, PoseRecord};
use crate::obs::Observations;
use crate::refine::lm::{covariance, minimize, Normal, Problem};
use closed_form::PlanePoints;
use nalgebra::{DMatrix, Matrix3, Vector3};
use problem::{Config, NoiseModel, ScanProblem, State, I_ER, I_RB, I_RS, NG};
use rand::{Rng, SeedableRng};
use segment::{Candidate, Gate};
use serde::{Deserialize, Serialize};

pub use segment::Region;

/// Result format version of [`LrfCalibration`].
pub const FORMAT_VERSION: u32 = 1;

/// Kind of range sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum LrfKind {
    #[serde(rename = "2d")]
    TwoD,
    #[serde(rename = "3d")]
    ThreeD,
}

impl LrfKind {
    pub fn as_str(self) -> &'static str {
        match self {
            LrfKind::TwoD => "2d",
            LrfKind::ThreeD => "3d",
        }
    }
}

/// Options of [`calibrate_scans`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrfOptions {
    /// `None`: 2-D if every scan point has `z = 0`, else 3-D.
    pub kind: Option<LrfKind>,
    /// Camera model and camera-only calibration options.
    pub camera: Options,
    /// Scan noise (mm, 1 sigma). `None`: estimated from the residuals.
    pub sigma_scan_mm: Option<f64>,
    /// Prior scan noise used by the segmentation thresholds (mm).
    pub sigma_prior_mm: f64,
    pub noise: NoiseModel,
    /// Only points inside this region are considered.
    pub region: Region,
    /// Physical board size `[long, short]` (mm) for the size gate; default: up to twice the
    /// printed pattern plus 100 mm.
    pub board_size_mm: Option<[f64; 2]>,
    /// 3-D region growing neighbour distance (mm); default `0.3 x` the pattern's short side,
    /// within 40..150 mm.
    pub cluster_mm: Option<f64>,
    /// Board points are taken this far inside the printed pattern's outer edge (mm).
    pub edge_guard_mm: f64,
    /// Reject outlier scan points (> 4 robust sigma) and inconsistent views.
    pub reject_outliers: bool,
    /// Board points per view entering the refinement (evenly subsampled above this).
    pub max_points_per_view: usize,
    /// Refine the camera jointly with the laser (else the camera-only result is held fixed).
    pub joint: bool,
    pub max_iter: usize,
    /// Largest distance between the camera and the laser (mm): a board candidate must be about
    /// as far from the laser as the board is from the camera, within this plus the board's size.
    pub max_sensor_offset_mm: f64,
    /// Write a result even when a direction of the extrinsic is not determined (its `status` is
    /// then `"degenerate"`); by default that is [`Error::Undetermined`].
    #[serde(default)]
    pub allow_degenerate: bool,
}

impl Default for LrfOptions {
    fn default() -> Self {
        Self {
            kind: None,
            camera: Options::default(),
            sigma_scan_mm: None,
            sigma_prior_mm: 10.0,
            noise: NoiseModel::Range,
            region: Region::default(),
            board_size_mm: None,
            cluster_mm: None,
            edge_guard_mm: 15.0,
            reject_outliers: true,
            max_points_per_view: 3000,
            joint: true,
            max_iter: 100,
            max_sensor_offset_mm: 500.0,
            allow_degenerate: false,
        }
    }
}

/// Laser part of the result: the same keys as the 1-D [`LaserResult`] (`kind` is `"2d"` /
/// `"3d"`, `origin = translation`, `direction` = the laser's z axis in the camera frame, i.e. the
/// scan-plane normal of a 2-D scanner) plus the extrinsic's uncertainty.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrfLaser {
    #[serde(flatten)]
    pub base: LaserResult,
    /// 1 sigma of the rotation about the camera's x, y, z axes (deg).
    pub rotation_std_deg: [f64; 3],
    /// 1 sigma of the translation (mm).
    pub translation_std_mm: [f64; 3],
    /// 6x6 covariance of `(rotation vector (rad, camera axes), translation (mm))`.
    pub covariance: Vec<Vec<f64>>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct LrfMetrics {
    pub reprojection_rms_px: f64,
    /// Point-to-plane distance of the board points to the camera's board planes (mm).
    pub point_plane_median_mm: f64,
    pub point_plane_rms_mm: f64,
    pub sigma_corner_px: f64,
    pub sigma_scan_mm: f64,
    pub iterations: usize,
    pub n_board_points: usize,
    pub n_outlier_points: usize,
    /// RMS point-to-plane distance of the closed-form estimate (mm).
    pub closed_form_rms_mm: f64,
}

/// Per-view outcome.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrfViewResult {
    pub name: String,
    pub used: bool,
    pub laser_used: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    pub n_corners: usize,
    pub corner_rms_px: Option<f64>,
    pub n_scan_points: usize,
    pub n_candidates: usize,
    pub n_board_points: usize,
    /// 3-D ring-structured scans: rings (beams) with >= 3 board points used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_rings: Option<usize>,
    pub n_outliers: usize,
    pub point_plane_median_mm: Option<f64>,
    pub point_plane_rms_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseRecord>,
    /// Indices (into the view's `scan_points`) of the board points used.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub board_point_indices: Vec<usize>,
}

/// The result file of a 2-D / 3-D calibration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrfCalibration {
    pub format_version: u32,
    /// `"ok"`, or `"degenerate"` (only with [`LrfOptions::allow_degenerate`]): the directions in
    /// `undetermined` are not determined by the views and their std is meaningless.
    #[serde(default = "status_ok")]
    pub status: String,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub undetermined: Vec<String>,
    pub camera: CameraResult,
    pub laser: LrfLaser,
    pub metrics: LrfMetrics,
    /// Camera uncertainty of the joint solve (laser fields of the 1-D layout are 0).
    pub uncertainty: Uncertainty,
    /// The camera-only calibration the joint solve started from, for comparison.
    pub camera_only: CameraResult,
    pub camera_only_uncertainty: Uncertainty,
    pub views: Vec<LrfViewResult>,
    pub warnings: Vec<Warning>,
    pub board: crate::obs::Board,
    /// Covariance of the 16 global parameters (camera 10 as `calib::PARAM_NAMES[..10]`,
    /// extrinsic CGR increment 3, translation 3).
    pub covariance: Vec<Vec<f64>>,
}

fn status_ok() -> String {
    "ok".into()
}

impl LrfCalibration {
    /// Laser-to-camera pose.
    pub fn extrinsic(&self) -> Pose {
        Pose {
            r: Matrix3::from_fn(|i, j| self.laser.base.rotation[i][j]),
            t: Vector3::from(self.laser.base.translation),
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = v.len() / 2;
    v.select_nth_unstable_by(k, f64::total_cmp);
    v[k]
}

/// Infer the sensor kind from the points: 2-D when every point has `z = 0`.
pub fn infer_kind(obs: &Observations) -> Option<LrfKind> {
    let mut any = false;
    for v in &obs.views {
        for p in &v.scan_points {
            any = true;
            if p[2] != 0.0 {
                return Some(LrfKind::ThreeD);
            }
        }
    }
    any.then_some(LrfKind::TwoD)
}

/// Size gate from the board and options.
pub fn gate_of(board: &crate::obs::Board, opts: &LrfOptions) -> Gate {
    let w = (board.cols + 1) as f64 * board.square_mm;
    let h = (board.rows + 1) as f64 * board.square_mm;
    let pattern = [w.max(h), w.min(h)];
    let max = match opts.board_size_mm {
        Some([a, b]) => [a.max(b).max(pattern[0]), a.min(b).max(pattern[1])],
        None => [2.0 * pattern[0] + 100.0, 2.0 * pattern[1] + 100.0],
    };
    Gate { pattern, max }
}

/// Camera-frame board plane of a pose, oriented so that `d > 0`.
fn plane_of(p: &Pose) -> (Vector3<f64>, f64) {
    let n = p.r.column(2).into_owned();
    let d = n.dot(&p.t);
    if d < 0.0 {
        (-n, -d)
    } else {
        (n, d)
    }
}

fn v3(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

/// Median absolute point-to-plane distance of `pts` to `(n, d)` under `e`.
fn med_err(pts: &[Vector3<f64>], n: &Vector3<f64>, d: f64, e: &Pose) -> f64 {
    median(
        pts.iter()
            .map(|p| (n.dot(&(e.r * p + e.t)) - d).abs())
            .collect(),
    )
}

/// The views' candidates and planes, for the selection.
struct ViewData {
    plane: Option<(Vector3<f64>, f64)>,
    pose: Option<Pose>,
    cands: Vec<Candidate>,
}

fn cand_points(points: &[[f64; 3]], c: &Candidate, max: usize) -> Vec<Vector3<f64>> {
    let step = (c.indices.len() / max.max(1)).max(1);
    c.indices
        .iter()
        .step_by(step)
        .map(|&i| v3(&points[i]))
        .collect()
}

/// Pick one candidate per view consistent with a common extrinsic (RANSAC over views).
/// Returns the extrinsic and the chosen candidate index per view.
fn select(
    kind: LrfKind,
    obs: &Observations,
    vd: &[ViewData],
    thr: f64,
    outline: Option<f64>,
) -> Option<(Pose, Vec<Option<usize>>)> {
    let sq = obs.board.square_mm;
    let rect = [
        -sq,
        obs.board.cols as f64 * sq,
        -sq,
        obs.board.rows as f64 * sq,
    ];
    // the piece's centroid inside the camera board's outline extended by `margin`
    let inside = |i: usize, cand: &Candidate, e: &Pose| -> bool {
        let (Some(m), Some(p)) = (outline, vd[i].pose.as_ref()) else {
            return true;
        };
        let b = p.inverse().apply(&(e.r * cand.centroid + e.t));
        b.x >= rect[0] - m && b.x <= rect[1] + m && b.y >= rect[2] - m && b.y <= rect[3] + m
    };
    let usable: Vec<usize> = (0..vd.len())
        .filter(|&i| vd[i].plane.is_some() && !vd[i].cands.is_empty())
        .collect();
    if usable.len() < 3 {
        return None;
    }
    let pts: Vec<Vec<Vec<Vector3<f64>>>> = vd
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v.cands
                .iter()
                .map(|c| cand_points(&obs.views[i].scan_points, c, 200))
                .collect()
        })
        .collect();
    let hyp = |choice: &[(usize, usize)]| -> Option<Pose> {
        match kind {
            LrfKind::ThreeD => {
                let cam: Vec<_> = choice
                    .iter()
                    .map(|&(i, _)| vd[i].plane.unwrap_or_default())
                    .collect();
                let las: Vec<_> = choice
                    .iter()
                    .map(|&(i, c)| (vd[i].cands[c].normal, vd[i].cands[c].offset))
                    .collect();
                let e = closed_form::plane_to_plane(&cam, &las)?;
                let pp: Vec<PlanePoints> = choice
                    .iter()
                    .map(|&(i, c)| {
                        let (n, d) = vd[i].plane.unwrap_or_default();
                        PlanePoints {
                            n,
                            d,
                            points: pts[i][c].clone(),
                        }
                    })
                    .collect();
                Some(closed_form::polish(&pp, &e, 10).0)
            }
            LrfKind::TwoD => {
                let pp: Vec<PlanePoints> = choice
                    .iter()
                    .map(|&(i, c)| {
                        let (n, d) = vd[i].plane.unwrap_or_default();
                        PlanePoints {
                            n,
                            d,
                            points: pts[i][c].clone(),
                        }
                    })
                    .collect();
                match closed_form::linear_2d(&pp) {
                    Some(e) => Some(closed_form::polish(&pp, &e, 20).0),
                    None => closed_form::search(&pp, 1000, 3).map(|x| x.0),
                }
            }
        }
    };
    let score = |e: &Pose| -> (usize, f64, Vec<Option<usize>>) {
        let mut n_ok = 0;
        let mut sum = 0.0;
        let mut pick = vec![None; vd.len()];
        for &i in &usable {
            let (n, d) = vd[i].plane.unwrap_or_default();
            let mut best: Option<(f64, usize)> = None;
            for (c, cand) in vd[i].cands.iter().enumerate() {
                if kind == LrfKind::ThreeD && (e.r * cand.normal).dot(&n) < 0.94 {
                    continue;
                }
                let err = med_err(&pts[i][c], &n, d, e);
                // prefer the larger of near-equal fits
                let key = err / (cand.indices.len() as f64).powf(0.1);
                if err < thr && best.is_none_or(|b| key < b.0) && inside(i, cand, e) {
                    best = Some((key, c));
                }
            }
            if let Some((k, c)) = best {
                n_ok += 1;
                sum += k;
                pick[i] = Some(c);
            }
        }
        (n_ok, sum, pick)
    };
    let m = if kind == LrfKind::ThreeD {
        3
    } else {
        5.min(usable.len())
    };
    let single = usable.iter().all(|&i| vd[i].cands.len() == 1);
    let mut best: Option<(usize, f64, Pose, Vec<Option<usize>>)> = None;
    let consider = |e: Pose, best: &mut Option<(usize, f64, Pose, Vec<Option<usize>>)>| {
        let (n_ok, sum, pick) = score(&e);
        if best
            .as_ref()
            .is_none_or(|b| n_ok > b.0 || (n_ok == b.0 && sum < b.1))
        {
            *best = Some((n_ok, sum, e, pick));
        }
    };
    if single {
        let choice: Vec<(usize, usize)> = usable.iter().map(|&i| (i, 0)).collect();
        if let Some(e) = hyp(&choice) {
            consider(e, &mut best);
        }
    }
    let enough = |b: &Option<(usize, f64, Pose, Vec<Option<usize>>)>| {
        b.as_ref().is_some_and(|b| b.0 == usable.len())
    };
    if !enough(&best) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let iters = if kind == LrfKind::ThreeD { 400 } else { 600 };
        for _ in 0..iters {
            let mut idx = usable.clone();
            for k in 0..m {
                let j = rng.random_range(k..idx.len());
                idx.swap(k, j);
            }
            // candidates drawn in proportion to their number of points (the board is near)
            let choice: Vec<(usize, usize)> = idx[..m]
                .iter()
                .map(|&i| {
                    let tot: usize = vd[i].cands.iter().map(|c| c.indices.len()).sum();
                    let mut x = rng.random_range(0..tot.max(1));
                    let mut pick = 0;
                    for (k, c) in vd[i].cands.iter().enumerate() {
                        if x < c.indices.len() {
                            pick = k;
                            break;
                        }
                        x -= c.indices.len();
                    }
                    (i, pick)
                })
                .collect();
            if kind == LrfKind::ThreeD {
                // normals of the chosen views must span 3-D
                let nm = Matrix3::from_columns(
                    &[0, 1, 2].map(|k| vd[choice[k].0].plane.unwrap_or_default().0),
                );
                if nm.determinant().abs() < 0.05 {
                    continue;
                }
            }
            if let Some(e) = hyp(&choice) {
                consider(e, &mut best);
            }
            if enough(&best) {
                break;
            }
        }
    }
    let (n_ok, _, mut e, mut pick) = best?;
    if n_ok < 3 {
        return None;
    }
    // refit on all consistent views, re-score once
    for _ in 0..2 {
        let pp: Vec<PlanePoints> = (0..vd.len())
            .filter_map(|i| {
                let c = pick[i]?;
                let (n, d) = vd[i].plane?;
                Some(PlanePoints {
                    n,
                    d,
                    points: pts[i][c].clone(),
                })
            })
            .collect();
        let e2 = closed_form::polish(&pp, &e, 50).0;
        let (n2, _, p2) = score(&e2);
        if n2 < 3 {
            break;
        }
        e = e2;
        pick = p2;
    }
    Some((e, pick))
}

/// Board points of a view guided by an extrinsic: inside the printed pattern (shrunk by the edge
/// guard) and within `gz` of the board plane.
fn guided(
    points: &[[f64; 3]],
    keep: &[bool],
    pose: &Pose,
    e: &Pose,
    board: &crate::obs::Board,
    guard: f64,
    gz: f64,
) -> Vec<usize> {
    let sq = board.square_mm;
    let (x0, x1) = (-sq + guard, board.cols as f64 * sq - guard);
    let (y0, y1) = (-sq + guard, board.rows as f64 * sq - guard);
    let inv = pose.inverse();
    // the laser origin in the board frame: the in-board position is taken where the point's ray
    // meets the board plane, which does not depend on the point's range noise (testing the noisy
    // point itself keeps, near the edges, points by the sign of their noise: a biased selection)
    let o_b = inv.apply(&e.t);
    (0..points.len())
        .filter(|&k| keep[k])
        .filter(|&k| {
            let p = v3(&points[k]);
            let b = inv.apply(&(e.r * p + e.t));
            if b.z.abs() >= gz {
                return false;
            }
            let v_b = inv.r * (e.r * p);
            if v_b.z.abs() < 1e-12 {
                return false;
            }
            let x = o_b + v_b * (-o_b.z / v_b.z);
            x.x >= x0 && x.x <= x1 && x.y >= y0 && x.y <= y1
        })
        .collect()
}

/// Fixed parameters of the scanner problem: the camera's as the options say, the range model's
/// unless `o.range_model` frees them.
pub(crate) fn scan_fixed(o: &Options) -> [bool; NG] {
    let mut f = [false; NG];
    let (off, sc) = match o.range_model {
        RangeModel::None => (false, false),
        RangeModel::Offset => (true, false),
        RangeModel::Scale => (false, true),
        RangeModel::OffsetScale => (true, true),
    };
    f[I_RS] = !sc;
    f[I_RB] = !off;
    f[2] = !o.model.estimate_skew;
    if o.model.kind == ModelKind::Division {
        f[9] = true;
        f[6] = !o.model.two_coeffs;
        let tied = o.model.center == CenterMode::Tied;
        f[7] = tied;
        f[8] = tied;
    }
    f
}

pub(crate) fn cam_slots(c: &CameraResult, scale: f64) -> [f64; 10] {
    let mut g = [0.0; 10];
    g[0] = c.fx;
    g[1] = c.fy;
    g[2] = c.skew;
    g[3] = c.cx;
    g[4] = c.cy;
    match c.model {
        ModelKind::Division => {
            let l = c.lambda.unwrap_or([0.0; 2]);
            let e = c.distortion_center.unwrap_or([c.cx, c.cy]);
            g[5] = l[0] * scale * scale;
            g[6] = l[1] * scale.powi(4);
            g[7] = e[0];
            g[8] = e[1];
        }
        ModelKind::Brown => g[5..10].copy_from_slice(&c.brown.unwrap_or([0.0; 5])),
    }
    g
}

fn camera_result(
    g: &[f64; 10],
    kind: ModelKind,
    tied: bool,
    scale: f64,
    image_size: [u32; 2],
) -> CameraResult {
    let (dc, lambda, brown) = match kind {
        ModelKind::Division => (
            Some(if tied { [g[3], g[4]] } else { [g[7], g[8]] }),
            Some([g[5] / (scale * scale), g[6] / scale.powi(4)]),
            None,
        ),
        ModelKind::Brown => (None, None, Some([g[5], g[6], g[7], g[8], g[9]])),
    };
    CameraResult {
        model: kind,
        image_size,
        fx: g[0],
        fy: g[1],
        skew: g[2],
        cx: g[3],
        cy: g[4],
        distortion_center: dc,
        lambda,
        brown,
    }
}

/// 17x17 covariance in the 1-D layout from the scanner's (camera and range model; the 1-D beam
/// slots stay 0).
fn cov17(cov: &DMatrix<f64>) -> DMatrix<f64> {
    use crate::refine::model::{I_RB as J_RB, I_RS as J_RS};
    let map = |k: usize| match k {
        0..=9 => Some(k),
        I_RS => Some(J_RS),
        I_RB => Some(J_RB),
        _ => None,
    };
    let mut c = DMatrix::zeros(17, 17);
    for i in 0..NG {
        for j in 0..NG {
            if let (Some(a), Some(b)) = (map(i), map(j)) {
                c[(a, b)] = cov[(i, j)];
            }
        }
    }
    c
}

fn model_cfg(o: &Options, scale: f64) -> crate::refine::model::Config {
    let mut fixed = [false; 17];
    fixed[..10].copy_from_slice(&scan_fixed(o)[..10]);
    crate::refine::model::Config {
        kind: o.model.kind,
        tied: o.model.center == CenterMode::Tied,
        scale,
        fixed,
        w_corner: 1.0,
        w_spot: 1.0,
        w_range: 1.0,
        huber: None,
    }
}

/// Extrinsic std and 6x6 covariance (rotation vector = 2 x CGR increment).
fn extrinsic_cov(cov: &DMatrix<f64>) -> ([f64; 3], [f64; 3], Vec<Vec<f64>>) {
    let sc = |k: usize| if k < 3 { 2.0 } else { 1.0 };
    let c6: Vec<Vec<f64>> = (0..6)
        .map(|i| {
            (0..6)
                .map(|j| cov[(I_ER + i, I_ER + j)] * sc(i) * sc(j))
                .collect()
        })
        .collect();
    let rs = [0, 1, 2].map(|k| c6[k][k].max(0.0).sqrt().to_degrees());
    let ts = [3, 4, 5].map(|k| c6[k][k].max(0.0).sqrt());
    (rs, ts, c6)
}

/// Scans cleaned of NaN / inf / zero points (and z of a 2-D scan zeroed), each change warned:
/// the observations every stage after loading works on (board point indices refer to them).
pub(crate) fn clean_scans(
    obs_in: &Observations,
    kind: LrfKind,
    warnings: &mut Vec<Warning>,
) -> Observations {
    let mut obs = obs_in.clone();
    for v in &mut obs.views {
        let (pts, nf, nz) = io::clean_points(&v.scan_points);
        if nf + nz > 0 {
            warnings.push(Warning::view(
                &v.name,
                format!("scan: {nf} NaN/inf and {nz} zero-range points dropped"),
            ));
            v.scan_points = pts;
        }
        if kind == LrfKind::TwoD && v.scan_points.iter().any(|p| p[2] != 0.0) {
            warnings.push(Warning::view(
                &v.name,
                "2-D scan with non-zero z: z ignored".into(),
            ));
            for p in &mut v.scan_points {
                p[2] = 0.0;
            }
        }
    }
    obs
}

/// Calibrate a camera and a 2-D or 3-D range sensor from checkerboard views whose
/// `scan_points` hold each view's scan (laser frame, mm; the whole scene or only the board).
/// Views without a scan, or whose scan holds no board, still calibrate the camera.
pub fn calibrate_scans(obs_in: &Observations, opts: &LrfOptions) -> Result<LrfCalibration> {
    let mut warnings = Vec::new();
    let kind = match opts.kind {
        Some(k) => k,
        None => infer_kind(obs_in).ok_or_else(|| {
            Error::Laser(
                "no view has scan points: give scans/NAME.csv|pcd|ply|xyz beside the images".into(),
            )
        })?,
    };
    let obs = clean_scans(obs_in, kind, &mut warnings);
    // 1. camera only
    let mut cam_obs = obs.clone();
    for v in &mut cam_obs.views {
        v.laser_px = None;
        v.range_mm = None;
        v.scan_points.clear();
    }
    let cam_opts = Options {
        reject_outliers: opts.camera.reject_outliers,
        camera_only: true,
        ..opts.camera.clone()
    };
    let cal0 = crate::calibrate(&cam_obs, &cam_opts)?;
    warnings.extend(
        cal0.warnings
            .iter()
            .filter(|w| !w.message.starts_with("laser not calibrated"))
            .cloned(),
    );
    let n = obs.views.len();
    let poses0: Vec<Option<Pose>> = cal0
        .views
        .iter()
        .map(|v| {
            if v.used {
                v.pose.as_ref().map(Pose::from)
            } else {
                None
            }
        })
        .collect();
    // 2. candidates
    let gate = gate_of(&obs.board, opts);
    let sig = opts.sigma_prior_mm.max(0.1);
    let cluster = opts
        .cluster_mm
        .unwrap_or((0.3 * gate.pattern[1]).clamp(40.0, 150.0));
    let inlier = (3.0 * sig).max(15.0);
    let keeps: Vec<Vec<bool>> = obs
        .views
        .iter()
        .map(|v| {
            v.scan_points
                .iter()
                .map(|p| opts.region.contains(p))
                .collect()
        })
        .collect();
    let vd: Vec<ViewData> = {
        use rayon::prelude::*;
        (0..n)
            .into_par_iter()
            .map(|i| {
                let v = &obs.views[i];
                let cands = if v.scan_points.is_empty() || poses0[i].is_none() {
                    vec![]
                } else {
                    match kind {
                        LrfKind::TwoD => {
                            segment::candidates_2d(&v.scan_points, &keeps[i], &gate, sig)
                        }
                        LrfKind::ThreeD => segment::candidates_3d(
                            &v.scan_points,
                            &keeps[i],
                            &gate,
                            cluster,
                            inlier,
                        ),
                    }
                };
                // rigidly mounted sensors are close: the board is about as far from the laser as
                // from the camera
                let cands = match &poses0[i] {
                    Some(p) => {
                        let bc = p
                            .apply(&Vector3::new(
                                (obs.board.cols - 1) as f64 * obs.board.square_mm / 2.0,
                                (obs.board.rows - 1) as f64 * obs.board.square_mm / 2.0,
                                0.0,
                            ))
                            .norm();
                        let tol = opts.max_sensor_offset_mm + 0.5 * gate.diag_max();
                        cands
                            .into_iter()
                            .filter(|c| (c.centroid.norm() - bc).abs() <= tol)
                            .collect()
                    }
                    None => cands,
                };
                ViewData {
                    plane: poses0[i].as_ref().map(plane_of),
                    pose: poses0[i],
                    cands,
                }
            })
            .collect()
    };
    for (i, v) in obs.views.iter().enumerate() {
        if v.scan_points.is_empty() {
            warnings.push(Warning::view(
                &v.name,
                "no scan for this view: camera only".into(),
            ));
        } else if poses0[i].is_none() {
            warnings.push(Warning::view(
                &v.name,
                "scan not used: the board was not found in the image".into(),
            ));
        } else if vd[i].cands.is_empty() {
            warnings.push(Warning::view(&v.name, format!("no board-sized {} found in the scan ({} points{}): give a region (--region-angle / --region-box) if the board is there", if kind == LrfKind::TwoD { "straight segment" } else { "plane" }, v.scan_points.len(), if opts.region.is_empty() { "" } else { ", inside the region" })));
        }
    }
    // 3. selection
    let thr_sel = (5.0 * sig).max(40.0);
    let selected = match kind {
        LrfKind::ThreeD => {
            let sv: Vec<select3d::SelView> = (0..n)
                .map(|i| select3d::SelView {
                    pose: poses0[i],
                    cands: &vd[i].cands,
                })
                .collect();
            select3d::select(&sv, &obs.board, &gate, &sel_tol(&gate, opts))
        }
        // with the outline test first; without it when no extrinsic passes it (a direction the
        // views do not observe moves the outline: the observability test then names it)
        LrfKind::TwoD => {
            let m = sel_tol(&gate, opts).margin_mm;
            select(kind, &obs, &vd, thr_sel, Some(m))
                .or_else(|| select(kind, &obs, &vd, thr_sel, None))
        }
    };
    let (mut ext, pick) = selected.ok_or_else(|| Error::Laser(format!(
        "fewer than 3 views with a board found in the scan and the image ({} views with a candidate); the extrinsic needs >= 3 boards with non-parallel planes",
        vd.iter().filter(|v| v.plane.is_some() && !v.cands.is_empty()).count()
    )))?;
    // closed form on the selected candidates (all of them), for the record
    let sel_pp: Vec<PlanePoints> = (0..n)
        .filter_map(|i| {
            let c = pick[i]?;
            let (nn, d) = vd[i].plane?;
            Some(PlanePoints {
                n: nn,
                d,
                points: cand_points(&obs.views[i].scan_points, &vd[i].cands[c], 400),
            })
        })
        .collect();
    let cf = match kind {
        LrfKind::ThreeD => {
            let cam: Vec<_> = (0..n)
                .filter(|&i| pick[i].is_some())
                .filter_map(|i| vd[i].plane)
                .collect();
            let las: Vec<_> = (0..n)
                .filter_map(|i| pick[i].map(|c| (vd[i].cands[c].normal, vd[i].cands[c].offset)))
                .collect();
            closed_form::plane_to_plane(&cam, &las).map(|e| closed_form::polish(&sel_pp, &e, 50))
        }
        LrfKind::TwoD => closed_form::extrinsic_2d(&sel_pp),
    };
    if let Some((e, c)) = cf {
        if c <= closed_form::rms(&sel_pp, &ext) {
            ext = e;
        }
    }
    // guided board points (twice: the second with the polished extrinsic)
    let mut board_idx: Vec<Vec<usize>> = vec![vec![]; n];
    let mut cf_rms = closed_form::rms(&sel_pp, &ext);
    for _ in 0..2 {
        let gz = (3.0 * sig).max(4.0 * cf_rms).max(15.0);
        for i in 0..n {
            if let Some(p) = &poses0[i] {
                board_idx[i] = guided(
                    &obs.views[i].scan_points,
                    &keeps[i],
                    p,
                    &ext,
                    &obs.board,
                    opts.edge_guard_mm,
                    gz,
                );
            }
        }
        // the outline test needs the whole extrinsic; when a direction of it is not observed
        // (e.g. the height of a 2-D scanner over vertical boards) it fails in (nearly) every
        // view: then the selected pieces, which agreed with the camera's planes, are the board
        // (and the refinement's observability test names the direction)
        if (0..n)
            .filter(|&i| board_idx[i].len() >= min_points(kind))
            .count()
            < 3
        {
            for i in 0..n {
                if let Some(c) = pick[i] {
                    board_idx[i] = vd[i].cands[c].indices.clone();
                }
            }
        }
        let pp: Vec<PlanePoints> = (0..n)
            .filter(|&i| board_idx[i].len() >= min_points(kind))
            .filter_map(|i| {
                let (nn, d) = vd[i].plane?;
                Some(PlanePoints {
                    n: nn,
                    d,
                    points: board_idx[i]
                        .iter()
                        .map(|&k| v3(&obs.views[i].scan_points[k]))
                        .collect(),
                })
            })
            .collect();
        if pp.len() < 3 {
            break;
        }
        let (e, c) = closed_form::polish(&pp, &ext, 50);
        ext = e;
        cf_rms = c;
    }
    for i in 0..n {
        if poses0[i].is_some()
            && !obs.views[i].scan_points.is_empty()
            && board_idx[i].len() < min_points(kind)
        {
            if !board_idx[i].is_empty() || !vd[i].cands.is_empty() {
                warnings.push(Warning::view(&obs.views[i].name, format!("only {} scan points on the board (need {}; {} board-sized pieces in the scan, {} agreeing with the other views): laser data of this view not used", board_idx[i].len(), min_points(kind), vd[i].cands.len(), if pick[i].is_some() { "one" } else { "none" })));
            }
            board_idx[i].clear();
        }
    }
    refine_and_write(
        &obs,
        kind,
        opts,
        &cal0,
        &poses0,
        ext,
        board_idx,
        vd.iter().map(|v| v.cands.len()).collect(),
        cf_rms,
        warnings,
    )
}

/// Re-solve from board points segmented beforehand (validation resamples, issue #8): every scan
/// point of a view is taken to lie on that view's board, e.g. the `board_point_indices` of a
/// [`calibrate_scans`] of all views. Runs steps 1 and 4 of [`calibrate_scans`] (camera-only
/// calibration, closed-form extrinsic on these points, joint refinement with outlier rejection)
/// and skips the segmentation and candidate selection, the expensive part on whole-scene scans.
pub fn calibrate_segmented(
    obs: &Observations,
    kind: LrfKind,
    opts: &LrfOptions,
) -> Result<LrfCalibration> {
    let mut warnings = Vec::new();
    let mut cam_obs = obs.clone();
    for v in &mut cam_obs.views {
        v.laser_px = None;
        v.range_mm = None;
        v.scan_points.clear();
    }
    let cam_only = Options {
        camera_only: true,
        ..opts.camera.clone()
    };
    let cal0 = crate::calibrate(&cam_obs, &cam_only)?;
    let n = obs.views.len();
    let poses0: Vec<Option<Pose>> = cal0
        .views
        .iter()
        .map(|v| v.pose.as_ref().filter(|_| v.used).map(Pose::from))
        .collect();
    let with_laser: Vec<usize> = (0..n)
        .filter(|&i| poses0[i].is_some() && obs.views[i].scan_points.len() >= min_points(kind))
        .collect();
    let pp: Vec<PlanePoints> = with_laser
        .iter()
        .filter_map(|&i| {
            let (nn, d) = plane_of(poses0[i].as_ref()?);
            Some(PlanePoints {
                n: nn,
                d,
                points: obs.views[i].scan_points.iter().map(v3).collect(),
            })
        })
        .collect();
    let cf = match kind {
        LrfKind::ThreeD => {
            let cam: Vec<_> = pp.iter().map(|p| (p.n, p.d)).collect();
            let las: Vec<_> = with_laser
                .iter()
                .filter_map(|&i| {
                    let pts = &obs.views[i].scan_points;
                    segment::make_candidate(pts, (0..pts.len()).collect(), false)
                        .map(|c| (c.normal, c.offset))
                })
                .collect();
            closed_form::plane_to_plane(&cam, &las).map(|e| closed_form::polish(&pp, &e, 50))
        }
        LrfKind::TwoD => closed_form::extrinsic_2d(&pp),
    };
    let (ext, cf_rms) = cf.ok_or_else(|| {
        Error::Laser(format!(
            "closed-form extrinsic failed on {} views with board points (needs >= 3 non-parallel boards)",
            pp.len()
        ))
    })?;
    let board_idx: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            if with_laser.contains(&i) {
                (0..obs.views[i].scan_points.len()).collect()
            } else {
                vec![]
            }
        })
        .collect();
    warnings.extend(cal0.warnings.iter().cloned());
    refine_and_write(
        obs,
        kind,
        opts,
        &cal0,
        &poses0,
        ext,
        board_idx,
        vec![1; n],
        cf_rms,
        warnings,
    )
}

/// Agreement tolerances of the 3-D selection ([`select3d`]).
fn sel_tol(gate: &Gate, opts: &LrfOptions) -> select3d::Tol {
    select3d::Tol {
        angle_deg: 6.0,
        offset_mm: (6.0 * opts.sigma_prior_mm).max(60.0),
        margin_mm: (0.5 * (gate.max[0] - gate.pattern[1])).max(50.0),
        max_t_mm: opts.max_sensor_offset_mm.max(100.0) * 4.0,
    }
}

fn min_points(kind: LrfKind) -> usize {
    match kind {
        LrfKind::TwoD => 5,
        LrfKind::ThreeD => 20,
    }
}

fn subsample(idx: &[usize], max: usize) -> Vec<usize> {
    if idx.len() <= max || max == 0 {
        return idx.to_vec();
    }
    (0..max).map(|k| idx[k * idx.len() / max]).collect()
}

#[allow(clippy::too_many_arguments)]
fn refine_and_write(
    obs: &Observations,
    kind: LrfKind,
    opts: &LrfOptions,
    cal0: &crate::Calibration,
    poses0: &[Option<Pose>],
    ext0: Pose,
    board_idx: Vec<Vec<usize>>,
    n_cands: Vec<usize>,
    cf_rms: f64,
    mut warnings: Vec<Warning>,
) -> Result<LrfCalibration> {
    let n = obs.views.len();
    let [w, h] = obs.image_size;
    let scale = 0.5 * ((w as f64).powi(2) + (h as f64).powi(2)).sqrt();
    let tied = opts.camera.model.center == CenterMode::Tied;
    let mut fixed = scan_fixed(&opts.camera);
    if !opts.joint {
        for f in fixed.iter_mut().take(10) {
            *f = true;
        }
    }
    let use_corners: Vec<bool> = poses0.iter().map(|p| p.is_some()).collect();
    if board_idx.iter().all(|b| b.is_empty()) {
        return Err(Error::Laser(
            "no view has board points in its scan (the board was found in no scan that agrees with the camera)".into(),
        ));
    }
    let mut idx: Vec<Vec<usize>> = board_idx
        .iter()
        .map(|b| subsample(b, opts.max_points_per_view))
        .collect();
    let sig_c0 = cal0.metrics.sigma_corner_px.max(1e-3);
    let sig_s0 = opts.sigma_scan_mm.unwrap_or((cf_rms).max(0.5));
    let mut cfg = Config {
        kind: opts.camera.model.kind,
        tied,
        scale,
        fixed,
        w_corner: 1.0 / sig_c0,
        w_scan: 1.0 / sig_s0,
        noise: opts.noise,
    };
    let mut s = State {
        cam: cam_slots(&cal0.camera, scale),
        er: ext0.r,
        et: ext0.t,
        rot: poses0
            .iter()
            .map(|p| p.map(|p| p.r).unwrap_or_else(Matrix3::identity))
            .collect(),
        trans: poses0
            .iter()
            .map(|p| p.map(|p| p.t).unwrap_or(Vector3::new(0.0, 0.0, 1000.0)))
            .collect(),
        range: [0.0, 0.0],
    };
    let pts_of = |idx: &[Vec<usize>]| -> Vec<Vec<Vector3<f64>>> {
        (0..n)
            .map(|i| {
                idx[i]
                    .iter()
                    .map(|&k| v3(&obs.views[i].scan_points[k]))
                    .collect()
            })
            .collect()
    };
    let mut n_out = vec![0usize; n];
    let mut iters = 0;
    let mut views_dropped = vec![false; n];
    for pass in 0..6 {
        let p = ScanProblem::new(obs, cfg.clone(), use_corners.clone(), pts_of(&idx));
        let (s1, rep) = minimize(&p, s.clone(), opts.max_iter);
        iters += rep.iterations;
        s = s1;
        // noise re-estimation
        let (mut sc, mut nc, mut nv) = (0.0, 0usize, 0usize);
        let mut all_m = vec![];
        for i in 0..n {
            if use_corners[i] {
                nv += 1;
                for (_, c) in p.corner_residuals(&s, i) {
                    sc += c[0] * c[0] + c[1] * c[1];
                    nc += 2;
                }
            }
            all_m.extend(p.scan_residuals(&s, i).into_iter().map(|x| x.1));
        }
        let n_cam = cfg.fixed[..10].iter().filter(|f| !**f).count();
        let sig_c = (sc / (nc as f64 - 6.0 * nv as f64 - n_cam as f64).max(1.0))
            .sqrt()
            .max(1e-6);
        let n_pts = all_m.len();
        let n_lviews = idx.iter().filter(|x| !x.is_empty()).count();
        let dof_s = (n_pts as f64 - 3.0 * n_lviews as f64 - 6.0).max(1.0);
        let sig_s = opts.sigma_scan_mm.unwrap_or_else(|| {
            (all_m.iter().map(|x| x * x).sum::<f64>() / dof_s)
                .sqrt()
                .max(1e-3)
        });
        let mut changed = ((sig_c * cfg.w_corner) - 1.0).abs() > 0.02
            || ((sig_s * cfg.w_scan) - 1.0).abs() > 0.02;
        cfg.w_corner = 1.0 / sig_c;
        cfg.w_scan = 1.0 / sig_s;
        if opts.reject_outliers && pass < 5 {
            let robust = 1.4826 * median(all_m.iter().map(|x| x.abs()).collect());
            let lim = 4.0 * robust.max(1e-6);
            // view-level: median residual far above the others'
            let meds: Vec<Option<f64>> = (0..n)
                .map(|i| {
                    (!idx[i].is_empty()).then(|| {
                        median(p.scan_residuals(&s, i).iter().map(|x| x.0.abs()).collect())
                    })
                })
                .collect();
            let gm = median(meds.iter().flatten().copied().collect());
            if meds.iter().flatten().count() > 4 {
                if let Some((wi, wm)) = meds
                    .iter()
                    .enumerate()
                    .filter_map(|(i, m)| m.map(|m| (i, m)))
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                {
                    if wm > 6.0 * gm && wm > 3.0 * sig_s {
                        warnings.push(Warning::view(&obs.views[wi].name, format!("scan board points lie a median {wm:.1} mm from the board plane ({:.0}x the other views): laser data of this view not used", wm / gm)));
                        idx[wi].clear();
                        views_dropped[wi] = true;
                        changed = true;
                    }
                }
            }
            for i in 0..n {
                if idx[i].is_empty() {
                    continue;
                }
                let r = p.scan_residuals(&s, i);
                let keep: Vec<usize> = idx[i]
                    .iter()
                    .zip(&r)
                    .filter(|(_, x)| x.1.abs() <= lim)
                    .map(|(k, _)| *k)
                    .collect();
                if keep.len() < idx[i].len() {
                    n_out[i] += idx[i].len() - keep.len();
                    idx[i] = keep;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    let p = ScanProblem::new(obs, cfg.clone(), use_corners.clone(), pts_of(&idx));
    let mut ne = Normal::zeros(NG, n);
    let cost = p.linearize(&s, &mut ne);
    let fixedv = p.fixed();
    ne.fix(&fixedv);
    let cov = covariance(&ne, &fixedv)
        .map(|c| c.0)
        .unwrap_or_else(|| DMatrix::from_element(NG, NG, f64::NAN));
    let n_res: usize = (0..n).map(|i| if use_corners[i] { 2 * obs.views[i].n_corners() } else { 0 } + idx[i].len()).sum();
    let n_free =
        fixedv.iter().filter(|f| !**f).count() + 6 * use_corners.iter().filter(|u| **u).count();
    let vf = 2.0 * cost / (n_res as f64 - n_free as f64).max(1.0);
    let cov = cov * vf;
    // write-up
    let (rs, ts, c6) = extrinsic_cov(&cov);
    // observability: the directions of the extrinsic the views do not determine
    let lever = median(
        (0..n)
            .flat_map(|i| idx[i].iter().map(move |&k| (i, k)))
            .map(|(i, k)| v3(&obs.views[i].scan_points[k]).norm())
            .collect(),
    );
    let info = observe::extrinsic_information(&ne, &fixedv, I_ER, vf);
    let max_std = observe::max_std_mm(&obs.board);
    let weak = observe::undetermined(
        &info,
        if lever.is_finite() { lever } else { 1000.0 },
        max_std,
    );
    let bad_std = rs.iter().chain(&ts).any(|x| !x.is_finite() || *x <= 0.0);
    let mut undetermined = vec![];
    if !weak.is_empty() || bad_std {
        let mut names = observe::names(&weak);
        if names.is_empty() {
            names.push("the extrinsic's std (its covariance could not be computed)".into());
        }
        let normals: Vec<Vector3<f64>> = (0..n)
            .filter(|&i| !idx[i].is_empty())
            .map(|i| s.rot[i].column(2).into_owned())
            .collect();
        let n_lv = normals.len();
        let params = format!("extrinsic: {}", names.join("; "));
        let cause = format!(
            "the point-to-plane distances of the {n_lv} views with board points do not change along {} (std > {:.0} mm, half the pattern's diagonal, at the {:.0} mm board distance){}",
            if names.len() > 1 { "these directions" } else { "this direction" },
            max_std,
            lever,
            if kind == LrfKind::TwoD { "; a 2-D scan line on a plane constrains only the in-plane position" } else { "" }
        );
        let fix = observe::fix_hint(&normals);
        if !opts.allow_degenerate {
            return Err(Error::Undetermined { params, cause, fix });
        }
        warnings.push(Warning::global(format!(
            "degenerate (--allow-degenerate): not determined: {params}; {cause}. Fix: {fix}"
        )));
        undetermined = names;
    }
    observability(obs, &s, &idx, &c6, kind, &mut warnings);
    let mut views = Vec::with_capacity(n);
    let (mut all_f, mut c2, mut nc) = (vec![], 0.0, 0usize);
    let mut ranges = vec![];
    for i in 0..n {
        let v = &obs.views[i];
        let cr = if use_corners[i] {
            p.corner_residuals(&s, i)
        } else {
            vec![]
        };
        let d2: Vec<f64> = cr.iter().map(|(_, c)| c[0] * c[0] + c[1] * c[1]).collect();
        c2 += d2.iter().sum::<f64>();
        nc += d2.len();
        let f: Vec<f64> = p.scan_residuals(&s, i).iter().map(|x| x.0).collect();
        all_f.extend(f.iter().copied());
        ranges.extend(idx[i].iter().map(|&k| v3(&v.scan_points[k]).norm()));
        views.push(LrfViewResult {
            name: v.name.clone(),
            used: use_corners[i],
            laser_used: !idx[i].is_empty(),
            reason: warnings
                .iter()
                .rev()
                .find(|w| w.view.as_deref() == Some(&v.name))
                .map(|w| w.message.clone()),
            n_corners: v.n_corners(),
            corner_rms_px: (!d2.is_empty())
                .then(|| (d2.iter().sum::<f64>() / d2.len() as f64).sqrt()),
            n_scan_points: v.scan_points.len(),
            n_candidates: n_cands[i],
            n_board_points: board_idx[i].len(),
            n_rings: if kind == LrfKind::ThreeD && !idx[i].is_empty() {
                segment::rings(&v.scan_points).map(|r| {
                    let mut c = std::collections::HashMap::new();
                    for &k in &idx[i] {
                        *c.entry(r[k]).or_insert(0usize) += 1;
                    }
                    c.values().filter(|&&x| x >= 3).count()
                })
            } else {
                None
            },
            n_outliers: n_out[i],
            point_plane_median_mm: (!f.is_empty())
                .then(|| median(f.iter().map(|x| x.abs()).collect())),
            point_plane_rms_mm: (!f.is_empty())
                .then(|| (f.iter().map(|x| x * x).sum::<f64>() / f.len() as f64).sqrt()),
            pose: use_corners[i].then(|| {
                (&Pose {
                    r: s.rot[i],
                    t: s.trans[i],
                })
                    .into()
            }),
            board_point_indices: idx[i].clone(),
        });
    }
    let _ = views_dropped;
    let camera = camera_result(&s.cam, cfg.kind, tied, scale, obs.image_size);
    let mcfg = model_cfg(&opts.camera, scale);
    let unc = uncertainty_of(&cov17(&cov), &mcfg, vf);
    let r = s.er;
    let dir = r.column(2).into_owned();
    let base = LaserResult {
        kind: kind.as_str().into(),
        visible: false,
        origin: [s.et.x, s.et.y, s.et.z],
        direction: [dir.x, dir.y, dir.z],
        rotation: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
        translation: [s.et.x, s.et.y, s.et.z],
        range_model: opts.camera.range_model,
        range_scale: 1.0 + s.range[0],
        range_offset_mm: s.range[1],
        range_span_mm: [
            ranges.iter().copied().fold(f64::INFINITY, f64::min),
            ranges.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ],
    };
    let metrics = LrfMetrics {
        reprojection_rms_px: (c2 / nc.max(1) as f64).sqrt(),
        point_plane_median_mm: median(all_f.iter().map(|x| x.abs()).collect()),
        point_plane_rms_mm: (all_f.iter().map(|x| x * x).sum::<f64>() / all_f.len().max(1) as f64)
            .sqrt(),
        sigma_corner_px: 1.0 / cfg.w_corner,
        sigma_scan_mm: 1.0 / cfg.w_scan,
        iterations: iters,
        n_board_points: all_f.len(),
        n_outlier_points: n_out.iter().sum(),
        closed_form_rms_mm: cf_rms,
    };
    Ok(LrfCalibration {
        format_version: FORMAT_VERSION,
        status: if undetermined.is_empty() {
            status_ok()
        } else {
            "degenerate".into()
        },
        undetermined,
        camera,
        laser: LrfLaser {
            base,
            rotation_std_deg: rs,
            translation_std_mm: ts,
            covariance: c6,
        },
        metrics,
        uncertainty: unc,
        camera_only: cal0.camera.clone(),
        camera_only_uncertainty: cal0.uncertainty.clone(),
        views,
        warnings,
        board: obs.board,
        covariance: (0..NG)
            .map(|i| (0..NG).map(|j| cov[(i, j)]).collect())
            .collect(),
    })
}

/// Observability warnings: board normals spread (plane constraints leave the translation along a
/// common rotation axis free) and the weakest direction of the extrinsic covariance.
fn observability(
    obs: &Observations,
    s: &State,
    idx: &[Vec<usize>],
    c6: &[Vec<f64>],
    kind: LrfKind,
    warnings: &mut Vec<Warning>,
) {
    let mut m = Matrix3::zeros();
    let mut k = 0;
    for i in 0..obs.views.len() {
        if !idx[i].is_empty() {
            let nn = s.rot[i].column(2).into_owned();
            m += nn * nn.transpose();
            k += 1;
        }
    }
    if k >= 3 {
        let e = (m / k as f64).symmetric_eigen();
        let i0 = e.eigenvalues.imin();
        let ratio = (e.eigenvalues[i0].max(0.0) / e.eigenvalues.max()).sqrt();
        if ratio < 0.15 {
            let a = e.eigenvectors.column(i0);
            warnings.push(Warning::global(format!(
                "the board normals nearly all lie in one plane (spread ratio {ratio:.3}): the boards are all rotated about one axis, ({:.2}, {:.2}, {:.2}) in the camera frame, which leaves the translation along it {}; tilt the board about a second axis",
                a[0], a[1], a[2], if kind == LrfKind::ThreeD { "unconstrained by the planes" } else { "and the rotation weakly constrained" }
            )));
        }
    }
    let cm = nalgebra::Matrix3::from_fn(|i, j| c6[i][j]);
    let ct = nalgebra::Matrix3::from_fn(|i, j| c6[3 + i][3 + j]);
    let er = cm.symmetric_eigen();
    let et = ct.symmetric_eigen();
    let (ir, it) = (er.eigenvalues.imax(), et.eigenvalues.imax());
    let rstd = er.eigenvalues[ir].max(0.0).sqrt().to_degrees();
    let tstd = et.eigenvalues[it].max(0.0).sqrt();
    if !(rstd.is_finite() && tstd.is_finite()) {
        warnings.push(Warning::global(
            "the extrinsic's covariance could not be computed: the data do not determine it".into(),
        ));
        return;
    }
    if rstd > 1.0 {
        let a = er.eigenvectors.column(ir);
        warnings.push(Warning::global(format!("extrinsic rotation weakly determined: {rstd:.2} deg (1 sigma) about ({:.2}, {:.2}, {:.2}); add views with other board tilts", a[0], a[1], a[2])));
    }
    if tstd > 20.0 {
        let a = et.eigenvectors.column(it);
        warnings.push(Warning::global(format!("extrinsic translation weakly determined: {tstd:.1} mm (1 sigma) along ({:.2}, {:.2}, {:.2}); add views with other board tilts", a[0], a[1], a[2])));
    }
}

/// Cramer-Rao bound of the extrinsic (and camera) for simulated data: the covariance of the ML
/// estimate at the true parameters with the true noise levels, from the same residual code, over
/// the same board points the estimate used (`board_idx` per view; their true positions are where
/// each point's ray meets the true board plane). Returns (rotation std deg, translation std mm,
/// 16x16 covariance).
///
/// The noise model is the simulator's and the estimator's ([`NoiseModel::Range`] by default:
/// Gaussian range noise along exact rays, so a point-to-plane distance has the std
/// `sigma |n . R u|`, the information the residual `f / g` of [`problem`] carries); the board
/// poses are nuisance parameters eliminated jointly with the camera (Schur complement of
/// [`covariance`]), exactly as in the estimator's covariance. Every view's corners enter: use
/// [`cramer_rao_of`] to count only the views the estimate used.
pub fn cramer_rao(
    obs: &Observations,
    truth: &sim::LrfTruth,
    board_idx: &[Vec<usize>],
    opts: &LrfOptions,
) -> Option<([f64; 3], [f64; 3], DMatrix<f64>)> {
    cramer_rao_with(obs, truth, board_idx, &vec![true; obs.views.len()], opts)
}

/// [`cramer_rao`] over exactly the data a calibration used: its board points per view and the
/// views whose corners entered (a view the camera-only calibration dropped is not in the bound).
pub fn cramer_rao_of(
    obs: &Observations,
    truth: &sim::LrfTruth,
    cal: &LrfCalibration,
    opts: &LrfOptions,
) -> Option<([f64; 3], [f64; 3], DMatrix<f64>)> {
    let idx: Vec<Vec<usize>> = cal
        .views
        .iter()
        .map(|v| v.board_point_indices.clone())
        .collect();
    let used: Vec<bool> = cal.views.iter().map(|v| v.used).collect();
    cramer_rao_with(obs, truth, &idx, &used, opts)
}

fn cramer_rao_with(
    obs: &Observations,
    truth: &sim::LrfTruth,
    board_idx: &[Vec<usize>],
    used: &[bool],
    opts: &LrfOptions,
) -> Option<([f64; 3], [f64; 3], DMatrix<f64>)> {
    let n = obs.views.len();
    if used.len() != n {
        return None;
    }
    let [w, h] = obs.image_size;
    let scale = 0.5 * ((w as f64).powi(2) + (h as f64).powi(2)).sqrt();
    let tied = opts.camera.model.center == CenterMode::Tied;
    let k = &truth.camera.intrinsics;
    let mut g = [0.0; 10];
    g[0] = k.fu;
    g[1] = k.fv;
    g[2] = k.skew;
    g[3] = k.u0;
    g[4] = k.v0;
    match &truth.camera.distortion {
        crate::camera::Distortion::Division(d) => {
            g[5] = d.l1 * scale * scale;
            g[6] = d.l2 * scale.powi(4);
            g[7] = d.center[0];
            g[8] = d.center[1];
        }
        crate::camera::Distortion::Brown(b) => g[5..10].copy_from_slice(&b.coeffs()),
    }
    let e = Pose::from(&truth.extrinsic);
    let poses: Vec<Pose> = truth.poses.iter().map(Pose::from).collect();
    let s = State {
        cam: g,
        er: e.r,
        et: e.t,
        rot: poses.iter().map(|p| p.r).collect(),
        trans: poses.iter().map(|p| p.t).collect(),
        range: [0.0, 0.0],
    };
    // true points along the measured rays
    let pts: Vec<Vec<Vector3<f64>>> = (0..n)
        .map(|i| {
            let (nn, d) = plane_of(&poses[i]);
            board_idx
                .get(i)
                .map(|b| b.as_slice())
                .unwrap_or(&[])
                .iter()
                .filter_map(|&kk| {
                    let u = v3(&obs.views[i].scan_points[kk]).normalize();
                    // n . (R u rho + t) = d
                    let den = nn.dot(&(e.r * u));
                    (den.abs() > 1e-9).then(|| u * ((d - nn.dot(&e.t)) / den))
                })
                .collect()
        })
        .collect();
    let mut fixed = scan_fixed(&opts.camera);
    if !opts.joint {
        for f in fixed.iter_mut().take(10) {
            *f = true;
        }
    }
    let cfg = Config {
        kind: opts.camera.model.kind,
        tied,
        scale,
        fixed,
        w_corner: 1.0 / truth.noise_corner_px.max(1e-9),
        w_scan: 1.0 / truth.noise_scan_mm.max(1e-9),
        noise: opts.noise,
    };
    // laser points of a view whose pose is not estimated carry no information
    let pts = pts
        .into_iter()
        .zip(used)
        .map(|(p, &u)| if u { p } else { vec![] })
        .collect();
    let p = ScanProblem::new(obs, cfg, used.to_vec(), pts);
    let mut ne = Normal::zeros(NG, n);
    p.linearize(&s, &mut ne);
    ne.fix(&fixed);
    let (cov, _) = covariance(&ne, &fixed)?;
    let (rs, ts, _) = extrinsic_cov(&cov);
    Some((rs, ts, cov))
}

/// Errors of an estimated extrinsic against the truth: (rotation angle deg, translation mm).
pub fn extrinsic_errors(est: &Pose, truth: &Pose) -> (f64, f64) {
    (
        crate::geometry::rotation::angle_between_deg(&est.r, &truth.r),
        (est.t - truth.t).norm(),
    )
}

/// Diagnostics of one simulated trial (efficiency study): extrinsic errors (rotation deg,
/// translation mm) and costs of the estimator's own problem.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Diag {
    /// Cost of the estimator's final problem at its estimate and at the truth.
    pub cost_est: f64,
    pub cost_truth: f64,
    /// Same problem re-minimised from the truth: errors and cost.
    pub from_truth_err: (f64, f64),
    pub cost_from_truth: f64,
    /// Oracle: board points selected by their true position, true noise weights, started at the
    /// truth: errors and the bound over those points.
    pub oracle_err: (f64, f64),
    pub oracle_crb: ([f64; 3], [f64; 3]),
}

fn truth_state(truth: &sim::LrfTruth, scale: f64) -> State {
    let k = &truth.camera.intrinsics;
    let mut g = [0.0; 10];
    g[0] = k.fu;
    g[1] = k.fv;
    g[2] = k.skew;
    g[3] = k.u0;
    g[4] = k.v0;
    match &truth.camera.distortion {
        crate::camera::Distortion::Division(d) => {
            g[5] = d.l1 * scale * scale;
            g[6] = d.l2 * scale.powi(4);
            g[7] = d.center[0];
            g[8] = d.center[1];
        }
        crate::camera::Distortion::Brown(b) => g[5..10].copy_from_slice(&b.coeffs()),
    }
    let e = Pose::from(&truth.extrinsic);
    let poses: Vec<Pose> = truth.poses.iter().map(Pose::from).collect();
    State {
        cam: g,
        er: e.r,
        et: e.t,
        rot: poses.iter().map(|p| p.r).collect(),
        trans: poses.iter().map(|p| p.t).collect(),
        range: [0.0, 0.0],
    }
}

/// See [`Diag`].
pub fn diagnose(
    obs: &Observations,
    truth: &sim::LrfTruth,
    cal: &LrfCalibration,
    opts: &LrfOptions,
) -> Diag {
    let n = obs.views.len();
    let [w, h] = obs.image_size;
    let scale = 0.5 * ((w as f64).powi(2) + (h as f64).powi(2)).sqrt();
    let tied = opts.camera.model.center == CenterMode::Tied;
    let fixed = scan_fixed(&opts.camera);
    let st = truth_state(truth, scale);
    let tp = Pose::from(&truth.extrinsic);
    let ep = cal.extrinsic();
    let se = State {
        cam: cam_slots(&cal.camera, scale),
        er: ep.r,
        et: ep.t,
        rot: cal
            .views
            .iter()
            .map(|v| {
                v.pose
                    .as_ref()
                    .map(|p| Pose::from(p).r)
                    .unwrap_or_else(Matrix3::identity)
            })
            .collect(),
        trans: cal
            .views
            .iter()
            .map(|v| v.pose.as_ref().map(|p| Pose::from(p).t).unwrap_or_default())
            .collect(),
        range: [
            cal.laser.base.range_scale - 1.0,
            cal.laser.base.range_offset_mm,
        ],
    };
    let cfg = Config {
        kind: opts.camera.model.kind,
        tied,
        scale,
        fixed,
        w_corner: 1.0 / cal.metrics.sigma_corner_px,
        w_scan: 1.0 / cal.metrics.sigma_scan_mm,
        noise: opts.noise,
    };
    let pts: Vec<Vec<Vector3<f64>>> = (0..n)
        .map(|i| {
            cal.views[i]
                .board_point_indices
                .iter()
                .map(|&k| v3(&obs.views[i].scan_points[k]))
                .collect()
        })
        .collect();
    let use_c = cal.views.iter().map(|v| v.used).collect::<Vec<_>>();
    let p = ScanProblem::new(obs, cfg.clone(), use_c.clone(), pts);
    let cost_est = p.cost(&se);
    let cost_truth = p.cost(&st);
    let (s1, r1) = minimize(&p, st.clone(), 100);
    let e1 = Pose { r: s1.er, t: s1.et };
    // oracle selection: the ray meets the true board plane inside the guarded pattern
    let sq = obs.board.square_mm;
    let g = opts.edge_guard_mm;
    let (x0, x1) = (-sq + g, obs.board.cols as f64 * sq - g);
    let (y0, y1) = (-sq + g, obs.board.rows as f64 * sq - g);
    let mut oidx: Vec<Vec<usize>> = vec![vec![]; n];
    let mut opts_pts: Vec<Vec<Vector3<f64>>> = vec![vec![]; n];
    for i in 0..n {
        let pose = Pose::from(&truth.poses[i]);
        let inv = pose.inverse();
        let (nn, d) = plane_of(&pose);
        for (k, q) in obs.views[i].scan_points.iter().enumerate() {
            let u = v3(q).normalize();
            let den = nn.dot(&(tp.r * u));
            if den.abs() < 1e-9 {
                continue;
            }
            let rho = (d - nn.dot(&tp.t)) / den;
            if rho <= 0.0 || (v3(q).norm() - rho).abs() > 5.0 * truth.noise_scan_mm {
                continue;
            }
            let b = inv.apply(&(tp.r * (u * rho) + tp.t));
            if b.x >= x0 && b.x <= x1 && b.y >= y0 && b.y <= y1 {
                oidx[i].push(k);
                opts_pts[i].push(v3(q));
            }
        }
    }
    let ocfg = Config {
        w_corner: 1.0 / truth.noise_corner_px,
        w_scan: 1.0 / truth.noise_scan_mm,
        ..cfg
    };
    let po = ScanProblem::new(obs, ocfg, vec![true; n], opts_pts);
    let (s2, _) = minimize(&po, st.clone(), 100);
    let e2 = Pose { r: s2.er, t: s2.et };
    let crb = cramer_rao(obs, truth, &oidx, opts)
        .map(|x| (x.0, x.1))
        .unwrap_or_default();
    Diag {
        cost_est,
        cost_truth,
        from_truth_err: extrinsic_errors(&e1, &tp),
        cost_from_truth: r1.final_cost,
        oracle_err: extrinsic_errors(&e2, &tp),
        oracle_crb: crb,
    }
}
