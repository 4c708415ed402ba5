//! The joint refinement: corners (camera) and scan points (laser) over the camera, the 6-DOF
//! laser-to-camera extrinsic and every board pose, solved by the Schur-complement
//! Levenberg-Marquardt of [`crate::refine::lm`].
//!
//! Global layout (18): camera `fu fv skew u0 v0 c0..c4` (as [`crate::refine::model`]) then the
//! extrinsic `s_e (3, CGR increment, R = cgr(s_e) R_0) | t_e (3, mm)`, then the range model
//! `s - 1, b` (measured range = `s * true + b`, fixed unless `--range-model` frees them). Per view:
//! the board pose `(s_i, t_i)`, same parameterisation as the 1-D problem.
//!
//! Range model (issue #8; not in the paper): a scan point `p` measured at range `rho = |p|` along
//! `u = p / rho` is at `p_t = u (rho - b) / s`. For a scanner both terms are identifiable (unlike
//! the 1-D beam, whose origin absorbs an offset): the boards lie at many ranges and the extrinsic
//! translation cannot mimic a radial stretch. The scale, like the 1-D one, is relative to the
//! board's stated square size.
//!
//! Scan residual of a point `p` (laser frame) on board `i` with camera-frame normal
//! `n_i = R_i e_z` through `t_i`: the point-to-plane distance `f = n_i . (R p + t - t_i)`. With
//! [`NoiseModel::Range`] (default) it is divided by `g = n_i . (R u)`, `u = p / |p|`: then
//! `f / g` is the range error along the ray, the exact maximum-likelihood residual for range noise
//! (the Zhang & Pless cost weighted by the scanner's noise).

use crate::camera::ModelKind;
use crate::geometry::rotation::cgr;
use crate::geometry::Pose;
use crate::obs::Observations;
use crate::refine::camera_block::N_CAM;
use crate::refine::joint::{self, corner_residuals, Corners, LaserBlock};
use crate::refine::lm::Block;
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// Number of global parameters of the scanner problem (camera 10, extrinsic 6, range 2).
pub const NG: usize = 18;
/// First of the extrinsic rotation's CGR increment `s_e` (3, eq. 34).
pub const I_ER: usize = 10;
/// First of the extrinsic translation `t_e` (3, mm).
pub const I_ET: usize = 13;
/// Range scale minus one.
pub const I_RS: usize = 16;
/// Range offset (mm).
pub const I_RB: usize = 17;

/// How scan noise enters the residual.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseModel {
    /// Noise along the ray (range noise): residual = point-to-plane / cos(incidence).
    #[default]
    Range,
    /// Isotropic: plain point-to-plane distance.
    Isotropic,
}

/// Parameter state of the scanner problem, the one [`joint::State`]: globals `g` (camera |
/// extrinsic rotation increment, always 0 | translation `t_e` mm | range model), `orient` the
/// laser-to-camera rotation `R` (`X_c = R X_l + t_e`), the board poses.
pub type State = joint::State<Matrix3<f64>, NG>;

impl State {
    /// The state of camera block `cam`, extrinsic `(r, t)`, range model `range` and board poses.
    pub fn of_parts(
        cam: &[f64; N_CAM],
        ext: &Pose,
        range: [f64; 2],
        rot: Vec<Matrix3<f64>>,
        trans: Vec<Vector3<f64>>,
    ) -> Self {
        let mut g = [0.0; NG];
        g[..N_CAM].copy_from_slice(cam);
        g[I_ET..I_ET + 3].copy_from_slice(ext.t.as_slice());
        g[I_RS] = range[0];
        g[I_RB] = range[1];
        Self {
            g,
            orient: ext.r,
            rot,
            trans,
        }
    }

    /// The camera block.
    pub fn cam(&self) -> [f64; N_CAM] {
        let mut c = [0.0; N_CAM];
        c.copy_from_slice(&self.g[..N_CAM]);
        c
    }

    /// Laser-to-camera translation `t_e` (mm).
    pub fn et(&self) -> Vector3<f64> {
        Vector3::new(self.g[I_ET], self.g[I_ET + 1], self.g[I_ET + 2])
    }

    /// Laser-to-camera pose `X_c = R X_l + t_e`.
    pub fn extrinsic(&self) -> Pose {
        Pose {
            r: self.orient,
            t: self.et(),
        }
    }

    /// Point of a measured scan point after the range model (laser frame).
    pub fn corrected(&self, p: &Vector3<f64>) -> Vector3<f64> {
        range_corrected(p, self.range())
    }
}

/// A measured scan point moved along its ray to the true range under the range model
/// `range = [s - 1, b (mm)]` (measured = `s * true + b`); the point itself at the origin.
pub fn range_corrected(p: &Vector3<f64>, range: [f64; 2]) -> Vector3<f64> {
    let rho = p.norm();
    if rho <= 0.0 {
        return *p;
    }
    p * ((rho - range[1]) / ((1.0 + range[0]) * rho))
}

/// Static configuration of the scanner problem.
#[derive(Clone, Debug)]
pub struct Config {
    /// Distortion model.
    pub kind: ModelKind,
    /// Distortion centre tied to the principal point.
    pub tied: bool,
    /// Pixel length `S` scaling the division coefficients.
    pub scale: f64,
    /// Global parameters held at their value.
    pub fixed: [bool; NG],
    /// Corner residual weight, 1 / sigma (px^-1).
    pub w_corner: f64,
    /// Scan residual weight, 1 / sigma (mm^-1).
    pub w_scan: f64,
    /// How scan noise enters the residual.
    pub noise: NoiseModel,
}

/// The scanner problem: corner residuals and point-to-plane scan residuals over [`State`]; the
/// scanner's laser block of [`crate::refine::joint`].
pub struct ScanProblem<'a> {
    /// The observations.
    pub obs: &'a Observations,
    /// Weights, fixed parameters, camera model.
    pub cfg: Config,
    /// Views whose corners enter.
    pub use_corners: Vec<bool>,
    /// Board points per view (laser frame, mm).
    pub pts: Vec<Vec<Vector3<f64>>>,
    corners: Corners<'a>,
}

const MIN_COS: f64 = 0.05;

impl<'a> ScanProblem<'a> {
    /// The problem over `obs` with board points `pts` (per view, laser frame, mm) and the views
    /// whose corners enter.
    pub fn new(
        obs: &'a Observations,
        cfg: Config,
        use_corners: Vec<bool>,
        pts: Vec<Vec<Vector3<f64>>>,
    ) -> Self {
        Self {
            corners: Corners::new(obs, cfg.kind, cfg.tied, cfg.scale),
            obs,
            cfg,
            use_corners,
            pts,
        }
    }

    /// Unweighted scan residuals of view `i`: `(point-to-plane mm, model residual mm)`; the model
    /// residual is in the units of the measured range (`s` times the true-range error).
    pub fn scan_residuals(&self, s: &State, i: usize) -> Vec<(f64, f64)> {
        let n = s.rot[i].column(2).into_owned();
        let ti = s.trans[i];
        let (et, range) = (s.et(), s.range());
        self.pts[i]
            .iter()
            .map(|p| {
                let x = s.orient * range_corrected(p, range) + et;
                let f = n.dot(&(x - ti));
                let m = match self.cfg.noise {
                    NoiseModel::Isotropic => f,
                    NoiseModel::Range => {
                        let g = n.dot(&(s.orient * p.normalize()));
                        f / clamp_cos(g)
                    }
                };
                // in measured-range units (see `linearize`)
                (f, m * (1.0 + range[0]))
            })
            .collect()
    }

    /// Corner residuals (px) of view `i`.
    pub fn corner_residuals(&self, s: &State, i: usize) -> Vec<(usize, [f64; 2])> {
        corner_residuals(self, s, i)
    }
}

fn clamp_cos(g: f64) -> f64 {
    if g.abs() < MIN_COS {
        MIN_COS.copysign(g)
    } else {
        g
    }
}

/// The scanner's laser block: the 6-DOF extrinsic (CGR increment 3, translation 3); one
/// point-to-plane residual block per view with board points.
impl LaserBlock for ScanProblem<'_> {
    type State = State;
    const NG: usize = NG;

    fn corners(&self) -> &Corners<'_> {
        &self.corners
    }
    fn corners_used(&self, i: usize) -> bool {
        self.use_corners[i]
    }
    fn corner_weight(&self, _i: usize) -> f64 {
        self.cfg.w_corner
    }
    fn fixed_mask(&self) -> Vec<bool> {
        self.cfg.fixed.to_vec()
    }

    fn linearize_laser(
        &self,
        s: &State,
        i: usize,
        ne_a: &mut DMatrix<f64>,
        ne_g: &mut DVector<f64>,
        bl: &mut Block,
    ) -> (f64, usize) {
        let mut cost = 0.0;
        if self.pts[i].is_empty() {
            return (0.0, 0);
        }
        let n0 = s.rot[i].column(2).into_owned();
        let ti = s.trans[i];
        let w = self.cfg.w_scan;
        // extrinsic 6 + range model 2
        let mut a6 = SMatrix::<f64, 8, 8>::zeros();
        let mut b66 = SMatrix::<f64, 8, 6>::zeros(); // (ext, range) x pose
        let mut g6 = SVector::<f64, 8>::zeros();
        let (et, range) = (s.et(), s.range());
        let s1 = 1.0 + range[0];
        for p in &self.pts[i] {
            let q = s.orient * range_corrected(p, range);
            let x = q + et;
            let f = n0.dot(&(x - ti));
            // d f: ext (s_e, t_e), pose (s_i, t_i)
            let dfe_s = q.cross(&n0) * 2.0;
            let dfp_s = n0.cross(&(x - ti)) * 2.0;
            // range model: d p_t / d(s-1) = -p_t / s, d p_t / d b = -u / s
            let ru = s.orient * p.normalize();
            let df_rs = -n0.dot(&q) / s1;
            let df_rb = -n0.dot(&ru) / s1;
            let (r, je, jp, jr) = match self.cfg.noise {
                NoiseModel::Isotropic => {
                    let je = SVector::<f64, 6>::new(dfe_s.x, dfe_s.y, dfe_s.z, n0.x, n0.y, n0.z);
                    let jp = SVector::<f64, 6>::new(dfp_s.x, dfp_s.y, dfp_s.z, -n0.x, -n0.y, -n0.z);
                    (f, je, jp, [df_rs, df_rb])
                }
                NoiseModel::Range => {
                    let g0 = n0.dot(&ru);
                    let g = clamp_cos(g0);
                    let r = f / g;
                    let (dge_s, dgp_s) = if g0.abs() < MIN_COS {
                        (Vector3::zeros(), Vector3::zeros())
                    } else {
                        (ru.cross(&n0) * 2.0, n0.cross(&ru) * 2.0)
                    };
                    let e_s = (dfe_s - dge_s * r) / g;
                    let p_s = (dfp_s - dgp_s * r) / g;
                    let nt = n0 / g;
                    let je = SVector::<f64, 6>::new(e_s.x, e_s.y, e_s.z, nt.x, nt.y, nt.z);
                    let jp = SVector::<f64, 6>::new(p_s.x, p_s.y, p_s.z, -nt.x, -nt.y, -nt.z);
                    (r, je, jp, [df_rs / g, df_rb / g])
                }
            };
            // the noise is on the measured range: the ML residual is `s` times the
            // true-range one (without it a scale > 1 would win by shrinking the noise)
            let res = s1 * r * w;
            let jr = [r + s1 * jr[0], s1 * jr[1]];
            let je =
                SVector::<f64, 8>::from_fn(|k, _| if k < 6 { s1 * je[k] } else { jr[k - 6] }) * w;
            let jp = jp * (s1 * w);
            cost += 0.5 * res * res;
            a6 += je * je.transpose();
            b66 += je * jp.transpose();
            g6 += je * res;
            bl.c += jp * jp.transpose();
            bl.r += jp * res;
        }
        for a in 0..8 {
            for b in 0..8 {
                ne_a[(I_ER + a, I_ER + b)] += a6[(a, b)];
            }
            for b in 0..6 {
                bl.b[(I_ER + a, b)] += b66[(a, b)];
            }
            ne_g[I_ER + a] += g6[a];
        }
        (cost, 0)
    }

    fn laser_cost(&self, s: &State, i: usize) -> f64 {
        self.scan_residuals(s, i)
            .iter()
            .map(|(_, m)| 0.5 * (m * self.cfg.w_scan).powi(2))
            .sum()
    }

    fn apply_globals(&self, s: &State, dg: &DVector<f64>) -> State {
        let mut n = s.clone();
        for k in 0..NG {
            if !(I_ER..I_ER + 3).contains(&k) {
                n.g[k] += dg[k];
            }
        }
        n.orient = cgr(&Vector3::new(dg[I_ER], dg[I_ER + 1], dg[I_ER + 2])) * s.orient;
        n
    }
}
