//! One joint problem for every laser kind (paper section 4.4, eq. 33, generalised to scanners).
//!
//! Every problem has the same state and the same global layout
//!
//! ```text
//! camera (N_CAM = 10) | laser block (L) | range model (2: scale - 1, offset mm)
//! ```
//!
//! and one 6-parameter board pose per view (CGR increment, eq. 34, and absolute translation),
//! held in one [`State`]: the globals `g` in that layout, the laser block's orientation (kept
//! outside `g`, whose entries for it are increments held at 0) and the board poses.
//! The corner residual block (eq. 33's first term, the camera's) is written once here; the laser
//! residual blocks depend on the sensor and are chosen by the data:
//!
//! | laser | laser block `L` | residual blocks per view |
//! |-------|-----------------|--------------------------|
//! | 1-D beam ([`crate::refine::model::JointProblem`]) | origin (3), direction (2, tangent) | spot on the beam (2, px, eq. 33's second term), range along the beam (1, mm) |
//! | 2-D / 3-D scanner ([`crate::lrf::problem::ScanProblem`]) | extrinsic rotation (3, CGR) and translation (3) | point-to-plane (1 per board point, mm) |
//!
//! A problem is a [`LaserBlock`]: its parameter count, its usage masks, its laser residuals with
//! their Jacobians per view and its state update. Everything else -- the corner block, the cost,
//! the Levenberg-Marquardt problem ([`Problem`], one implementation for all), the normal
//! equations at a state and the covariance -- is shared, so the covariance and the degeneracy
//! checks of every kind read the same Jacobian layout.

use crate::camera::division::distort_radii;
use crate::camera::ModelKind;
use crate::geometry::rotation::cgr;
use crate::obs::Observations;
use crate::refine::camera_block::N_CAM;
use crate::refine::lm::{covariance, Block, Normal, Problem, M6, V6};
use crate::refine::model::{
    division_project_jac_with, division_radius_in, project_generic, project_jac,
};
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector, Vector3};

/// First global parameter of the laser block (right after the camera block).
pub const I_LASER: usize = N_CAM;

/// Index of the range scale (`s - 1`) in a layout of `ng` globals; the offset follows it.
pub const fn range_index(ng: usize) -> usize {
    ng - 2
}

/// The camera model the corner block projects with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Distortion model.
    pub kind: ModelKind,
    /// Distortion centre tied to the principal point.
    pub tied: bool,
    /// Pixel length scaling the division coefficients ([`crate::refine::camera_block`]).
    pub scale: f64,
}

/// What the corner block reads of a problem: the observations, the board's corners and the
/// camera model.
#[derive(Clone, Debug)]
pub struct Corners<'a> {
    /// The observations.
    pub obs: &'a Observations,
    /// Board corner positions (board frame, mm).
    pub board: Vec<Vector3<f64>>,
    /// The camera model.
    pub model: CameraModel,
}

impl<'a> Corners<'a> {
    /// The corner block of `obs` projected by the camera model `(kind, tied, scale)`.
    pub fn new(obs: &'a Observations, kind: ModelKind, tied: bool, scale: f64) -> Self {
        Self {
            obs,
            board: obs.board.points(),
            model: CameraModel { kind, tied, scale },
        }
    }
}

/// The one parameter state of every joint problem (camera, laser pose, range model, board poses).
///
/// `L` is the laser block's orientation: the 1-D beam's unit direction `d` (a `Vector3`, moved
/// in its tangent plane by the increments at `model::I_DIR`) or a scanner's laser-to-camera
/// rotation `R` (a `Matrix3`, `R <- cgr(s_e) R` by the CGR increments at `problem::I_ER`);
/// those entries of `g` are always 0. `NG` is the problem's global count
/// (1-D: [`crate::refine::model::NG`] = 17, scanner: [`crate::lrf::problem::NG`] = 18).
#[derive(Clone, Debug)]
pub struct State<L, const NG: usize> {
    /// Global parameters: camera ([`N_CAM`]) | laser block | range model (`s - 1`, `b` mm).
    pub g: [f64; NG],
    /// The laser block's orientation (see the type's doc).
    pub orient: L,
    /// Board-to-camera rotation `R_i` of each view (stepped by CGR increments, eq. 34).
    pub rot: Vec<Matrix3<f64>>,
    /// Board-to-camera translation `t_i` of each view (mm).
    pub trans: Vec<Vector3<f64>>,
}

impl<L, const NG: usize> State<L, NG> {
    /// The range model `[s - 1, b (mm)]` (measured = `s * true + b`).
    pub fn range(&self) -> [f64; 2] {
        let k = range_index(NG);
        [self.g[k], self.g[k + 1]]
    }
}

impl<L: Clone, const NG: usize> JointState for State<L, NG> {
    fn camera(&self) -> &[f64] {
        &self.g[..N_CAM]
    }
    fn board_rot(&self) -> &[Matrix3<f64>] {
        &self.rot
    }
    fn board_trans(&self) -> &[Vector3<f64>] {
        &self.trans
    }
    fn boards_mut(&mut self) -> (&mut [Matrix3<f64>], &mut [Vector3<f64>]) {
        (&mut self.rot, &mut self.trans)
    }
}

/// What the shared code reads of a state: the camera block and the board poses.
pub trait JointState: Clone {
    /// The [`N_CAM`] camera parameters (layout of [`crate::refine::camera_block`]).
    fn camera(&self) -> &[f64];
    /// Board rotations per view (board to camera).
    fn board_rot(&self) -> &[Matrix3<f64>];
    /// Board translations per view (mm).
    fn board_trans(&self) -> &[Vector3<f64>];
    /// Both, to update them.
    fn boards_mut(&mut self) -> (&mut [Matrix3<f64>], &mut [Vector3<f64>]);
}

/// A joint problem's laser: its state, parameter count, usage and residual blocks.
pub trait LaserBlock {
    /// The parameter state (camera, laser block, range model, board poses).
    type State: JointState;
    /// Number of global parameters: `N_CAM + laser block + 2`.
    const NG: usize;
    /// The observations, board and camera model of the corner block.
    fn corners(&self) -> &Corners<'_>;
    /// The observations.
    fn observations(&self) -> &Observations {
        self.corners().obs
    }
    /// Whether the corners of view `i` enter the cost.
    fn corners_used(&self, i: usize) -> bool;
    /// Corner weight (1 / sigma, px^-1) of view `i`.
    fn corner_weight(&self, i: usize) -> f64;
    /// Huber threshold on weighted residuals (`None`: plain least squares).
    fn huber(&self) -> Option<f64> {
        None
    }
    /// Fixed global parameters (length [`LaserBlock::NG`]).
    fn fixed_mask(&self) -> Vec<bool>;
    /// Add the weighted laser residuals of view `i` to the normal equations (global part `a`,
    /// `g`; view block `bl`); returns their cost `1/2 |r|^2` and the number of requested
    /// residuals that could not be evaluated.
    fn linearize_laser(
        &self,
        s: &Self::State,
        i: usize,
        a: &mut DMatrix<f64>,
        g: &mut DVector<f64>,
        bl: &mut Block,
    ) -> (f64, usize);
    /// Cost of the laser residuals of view `i` (`f64::INFINITY` where one cannot be evaluated).
    fn laser_cost(&self, s: &Self::State, i: usize) -> f64;
    /// The state after a step `dg` of the globals (camera, laser block, range model); the board
    /// poses are updated by the caller.
    fn apply_globals(&self, s: &Self::State, dg: &DVector<f64>) -> Self::State;
}

/// Huber's rho on a residual norm (times 2, to match `r^2` below the threshold).
pub fn huber_rho(n: f64, k: Option<f64>) -> f64 {
    match k {
        Some(k) if n > k => 2.0 * k * n - k * k,
        _ => n * n,
    }
}

/// IRLS weight of a residual norm under Huber's loss.
pub fn huber_weight(norm: f64, k: Option<f64>) -> f64 {
    match k {
        Some(k) if norm > k => (k / norm).sqrt(),
        _ => 1.0,
    }
}

/// Unweighted corner residuals (px, predicted - detected) of view `i`, with the corner index;
/// corners that cannot be projected are left out.
pub fn corner_residuals<P: LaserBlock>(p: &P, s: &P::State, i: usize) -> Vec<(usize, [f64; 2])> {
    let c = p.corners();
    let (v, m, board) = (&c.obs.views[i], c.model, &c.board);
    let (r, t) = (&s.board_rot()[i], &s.board_trans()[i]);
    let mut out = Vec::with_capacity(v.corners.len());
    for (j, c) in v.corners.iter().enumerate() {
        if let Some(c) = c {
            let pc = r * board[j] + t;
            if let Some(x) =
                project_generic(s.camera(), m.kind, m.tied, m.scale, [pc.x, pc.y, pc.z])
            {
                out.push((j, [x[0] - c[0], x[1] - c[1]]));
            }
        }
    }
    out
}

/// Add the corner block of view `i` (eq. 33's reprojection term) to the normal equations;
/// returns its cost and the number of corners that could not be projected. `free`: the camera
/// parameters that are not held fixed (the rows and columns of fixed ones are not added: the
/// normal equations are masked with [`Normal::fix`] before any use).
fn linearize_corners<P: LaserBlock>(
    p: &P,
    s: &P::State,
    i: usize,
    ne: &mut Normal,
    free: &[usize],
) -> (f64, usize) {
    let cb = p.corners();
    let (v, m, board) = (&cb.obs.views[i], cb.model, &cb.board);
    let camv = s.camera();
    let (rot, trans) = (&s.board_rot()[i], &s.board_trans()[i]);
    let wc = p.corner_weight(i);
    let huber = p.huber();
    // the used corners' camera-frame points: q = R X (for the pose derivative) and q + t
    let pts: Vec<(usize, Vector3<f64>, Vector3<f64>)> = v
        .corners
        .iter()
        .enumerate()
        .filter(|(_, c)| c.is_some())
        .map(|(j, _)| {
            let q = rot * board[j];
            (j, q, q + trans)
        })
        .collect();
    // division model: the distorted radii of all the view's corners first, in one pass
    // (`distort_radii`: the same values as one `distort_radius` per corner, overlapped)
    let radii = (m.kind == ModelKind::Division).then(|| {
        let ru: Vec<f64> = pts
            .iter()
            .map(|(_, _, pc)| {
                division_radius_in(camv, m.tied, m.scale, pc).map_or(f64::NAN, |x| x.2)
            })
            .collect();
        let (s2, s4) = (1.0 / (m.scale * m.scale), 1.0 / m.scale.powi(4));
        let mut out = Vec::with_capacity(ru.len());
        distort_radii(camv[5] * s2, camv[6] * s4, &ru, &mut out);
        out
    });
    let bl = &mut ne.blocks[i];
    let (mut cost, mut missing) = (0.0, 0usize);
    let mut acc_a = SMatrix::<f64, 10, 10>::zeros();
    let mut acc_b = SMatrix::<f64, 10, 6>::zeros();
    let mut acc_c = SMatrix::<f64, 6, 6>::zeros();
    let mut acc_g = SVector::<f64, 10>::zeros();
    for (kc, (j, q, pc)) in pts.iter().enumerate() {
        let Some(c) = v.corners[*j] else { continue };
        // residual and Jacobian rows (camera 10 | point 3)
        let proj = match &radii {
            Some(radii) => {
                division_project_jac_with(camv, m.tied, m.scale, pc, |_, _, _| radii[kc])
            }
            None => project_jac(camv, m.kind, m.tied, m.scale, pc),
        };
        let Some((x, jcam, jpt)) = proj else {
            missing += 1;
            continue;
        };
        let r = [(x[0] - c[0]) * wc, (x[1] - c[1]) * wc];
        let w = huber_weight((r[0] * r[0] + r[1] * r[1]).sqrt(), huber);
        // d pc / d pose (3x6): at the zero CGR increment d(R q)/ds = -2 [q]x, d/dt = I
        let mut dpose = SMatrix::<f64, 3, 6>::zeros();
        let qx = Matrix3::new(0.0, -q.z, q.y, q.z, 0.0, -q.x, -q.y, q.x, 0.0);
        dpose.fixed_view_mut::<3, 3>(0, 0).copy_from(&(qx * -2.0));
        dpose
            .fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        let jpose = jpt * dpose; // 2x6
        for (row, &rv) in r.iter().enumerate() {
            let res = rv * w;
            let jg: SVector<f64, 10> = jcam.row(row).transpose() * (wc * w);
            let jp: SVector<f64, 6> = jpose.row(row).transpose() * (wc * w);
            cost += 0.5 * res * res;
            // symmetric rank-1 updates of the lower triangles (mirrored below)
            acc_a.syger(1.0, &jg, &jg, 1.0);
            acc_b += jg * jp.transpose();
            acc_g += jg * res;
            acc_c.syger(1.0, &jp, &jp, 1.0);
            bl.r += jp * res;
        }
    }
    acc_a.fill_upper_triangle_with_lower_triangle();
    acc_c.fill_upper_triangle_with_lower_triangle();
    bl.c += acc_c;
    for &a in free {
        for &b in free {
            ne.a[(a, b)] += acc_a[(a, b)];
        }
        for b in 0..6 {
            bl.b[(a, b)] += acc_b[(a, b)];
        }
        ne.g[a] += acc_g[a];
    }
    (cost, missing)
}

/// Add one weighted residual row `res` with its Jacobian over `(globals | 6 pose)` to the normal
/// equations (globals with a zero derivative are skipped).
pub fn add_row(
    a: &mut DMatrix<f64>,
    g: &mut DVector<f64>,
    bl: &mut Block,
    res: f64,
    jg: &[f64],
    jp: &V6,
) {
    for (k, &x) in jg.iter().enumerate() {
        if x == 0.0 {
            continue;
        }
        for (l, &y) in jg.iter().enumerate() {
            a[(k, l)] += x * y;
        }
        for b in 0..6 {
            bl.b[(k, b)] += x * jp[b];
        }
        g[k] += x * res;
    }
    bl.c += jp * jp.transpose();
    bl.r += jp * res;
}

/// Normal equations and cost of the whole problem at `s`, with the number of residuals that
/// could not be evaluated (a point behind the camera or outside the model's image circle).
pub fn linearize_counting<P: LaserBlock>(p: &P, s: &P::State, ne: &mut Normal) -> (f64, usize) {
    super::counters::bump(super::counters::Counter::Linearizations);
    let (mut cost, mut missing) = (0.0, 0usize);
    let fixed = p.fixed_mask();
    let free: Vec<usize> = (0..N_CAM).filter(|&k| !fixed[k]).collect();
    for i in 0..p.observations().views.len() {
        if p.corners_used(i) {
            let (c, m) = linearize_corners(p, s, i, ne, &free);
            cost += c;
            missing += m;
        }
        let Normal { a, g, blocks } = ne;
        let (c, m) = p.linearize_laser(s, i, a, g, &mut blocks[i]);
        cost += c;
        missing += m;
    }
    (cost, missing)
}

/// The normal equations at `s` with the fixed parameters masked ([`Normal::fix`]), and the cost:
/// the one input of the covariance and of the degeneracy checks of every kind.
pub fn normal_at<P: LaserBlock>(p: &P, s: &P::State) -> (Normal, f64) {
    let mut ne = Normal::zeros(P::NG, p.observations().views.len());
    let cost = p.linearize(s, &mut ne);
    ne.fix(&p.fixed_mask());
    (ne, cost)
}

/// Unscaled covariance `(J^T J)^-1` of the globals at `s` (NaN where the normal matrix is
/// singular), the view blocks' marginal covariances (empty then), the normal equations and the
/// cost.
pub fn covariance_at<P: LaserBlock>(p: &P, s: &P::State) -> (DMatrix<f64>, Vec<M6>, Normal, f64) {
    let (ne, cost) = normal_at(p, s);
    let (cov, blocks) = covariance(&ne, &p.fixed_mask())
        .unwrap_or_else(|| (DMatrix::from_element(P::NG, P::NG, f64::NAN), vec![]));
    (cov, blocks, ne, cost)
}

impl<P: LaserBlock> Problem for P {
    type State = P::State;

    fn n_global(&self) -> usize {
        P::NG
    }

    fn n_blocks(&self) -> usize {
        self.observations().views.len()
    }

    fn fixed(&self) -> Vec<bool> {
        self.fixed_mask()
    }

    fn linearize(&self, s: &P::State, ne: &mut Normal) -> f64 {
        linearize_counting(self, s, ne).0
    }

    fn linearize_exact(&self, s: &P::State, ne: &mut Normal) -> Option<f64> {
        // with Huber the linearisation's cost is the IRLS surrogate, not the objective
        if self.huber().is_some() {
            return None;
        }
        let (c, missing) = linearize_counting(self, s, ne);
        (missing == 0).then_some(c)
    }

    fn cost(&self, s: &P::State) -> f64 {
        super::counters::bump(super::counters::Counter::CostEvals);
        let obs = self.observations();
        let huber = self.huber();
        let mut cost = 0.0;
        for (i, v) in obs.views.iter().enumerate() {
            if self.corners_used(i) {
                let r = corner_residuals(self, s, i);
                if r.len() != v.n_corners() {
                    return f64::INFINITY;
                }
                let wc = self.corner_weight(i);
                for (_, c) in &r {
                    cost += 0.5 * huber_rho((c[0] * c[0] + c[1] * c[1]).sqrt() * wc, huber);
                }
            }
            cost += self.laser_cost(s, i);
            if !cost.is_finite() {
                return f64::INFINITY;
            }
        }
        cost
    }

    fn apply(&self, s: &P::State, dg: &DVector<f64>, db: &[V6]) -> P::State {
        let mut n = self.apply_globals(s, dg);
        let (rot, trans) = n.boards_mut();
        for (i, d) in db.iter().enumerate() {
            rot[i] = cgr(&Vector3::new(d[0], d[1], d[2])) * rot[i];
            trans[i] += Vector3::new(d[3], d[4], d[5]);
        }
        n
    }
}
