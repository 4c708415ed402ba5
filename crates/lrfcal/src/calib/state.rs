//! Between the linear estimate, the refinement state and the result: global parameter vector,
//! fixed mask, camera of a state, and the refined [`Solution`].

use super::*;

/// Global parameter vector (layout of [`PARAM_NAMES`]) of a camera and a beam; the direction
/// slots are tangent increments (0) and the range model starts at identity.
pub(super) fn globals_of(camera: &Camera, beam: &Beam, scale: f64) -> [f64; NG] {
    let mut g = [0.0; NG];
    g[..N_CAM].copy_from_slice(&CameraBlock::of_camera(camera, scale).0);
    g[I_O..I_O + 3].copy_from_slice(beam.origin.as_slice());
    g
}

/// Camera parameters held fixed by the model options (skew, unused / tied distortion slots).
pub(super) fn model_fixed(model: &ModelOptions) -> [bool; NG] {
    let mut fixed = [false; NG];
    fixed[..N_CAM].copy_from_slice(&model.fixed_camera());
    fixed
}

pub(super) fn state_from_linear(lin: &LinearEstimate, scale: f64, n: usize) -> State {
    let beam = lin
        .beam
        .unwrap_or(Beam::new(Vector3::zeros(), Vector3::z()));
    let g = globals_of(&lin.camera, &beam, scale);
    let mut rot = vec![Matrix3::identity(); n];
    let mut trans = vec![Vector3::new(0.0, 0.0, 1000.0); n];
    for (i, p) in lin.poses.iter().enumerate() {
        if let Some(p) = p {
            rot[i] = p.r;
            trans[i] = p.t;
        }
    }
    State {
        g,
        orient: beam.direction,
        rot,
        trans,
    }
}

/// Camera from a state.
pub fn camera_of(s: &State, kind: ModelKind, tied: bool, scale: f64) -> Camera {
    CameraBlock::of_slice(&s.g).camera(kind, tied, scale)
}

/// Everything a refinement run produced, before it is written up.
#[derive(Clone, Debug)]
pub struct Solution {
    /// The refined parameters (camera, board poses, beam, range model).
    pub state: State,
    /// The problem's configuration at the end (weights, fixed parameters).
    pub cfg: Config,
    /// Which measurements entered the cost.
    pub usage: Usage,
    /// Levenberg-Marquardt iterations.
    pub iterations: usize,
    /// Final cost `1/2 sum r^2` of the weighted residuals (eq. 33 with the weights of `cfg`).
    pub cost: f64,
    /// Unscaled `(J^T J)^-1` of the global parameters (weighted residuals).
    pub cov: DMatrix<f64>,
    /// Scalar residuals in the cost (2 per corner and spot, 1 per range).
    pub n_residuals: usize,
    /// Free parameters: the free globals plus 6 per view with corners in use.
    pub n_free: usize,
    /// Outlier tests of each view's spot and range (ML cost).
    pub tests: Vec<[Option<crate::refine::robust::DatumTest>; 2]>,
    /// The noise levels and how they were obtained (ML cost).
    pub noise: Option<NoiseReport>,
}

pub(super) use crate::stats::median_owned as median;

pub(super) fn finish(p: &JointProblem, s: State, iterations: usize) -> Solution {
    let mut ne = Normal::zeros(NG, p.n_blocks());
    let cost = p.linearize(&s, &mut ne);
    let fixed = p.fixed();
    ne.fix(&fixed);
    let cov = covariance(&ne, &fixed)
        .map(|c| c.0)
        .unwrap_or_else(|| DMatrix::from_element(NG, NG, f64::NAN));
    let mut n_res = 0;
    let mut n_views = 0;
    for (i, v) in p.obs.views.iter().enumerate() {
        if p.usage.corners[i] {
            n_res += 2 * v.n_corners();
            n_views += 1;
        }
        if p.usage.spot[i] && v.laser_px.is_some() {
            n_res += 2;
        }
        if p.usage.range[i] && v.range_mm.is_some() {
            n_res += 1;
        }
    }
    let n_free = fixed.iter().filter(|f| !**f).count() + 6 * n_views;
    Solution {
        state: s,
        cfg: p.cfg.clone(),
        usage: p.usage.clone(),
        iterations,
        cost,
        cov,
        n_residuals: n_res,
        n_free,
        tests: vec![[None, None]; p.obs.views.len()],
        noise: None,
    }
}
