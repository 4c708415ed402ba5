//! The joint problem of paper section 4.4 (eq. 33): corner reprojection, laser-spot reprojection
//! (the spot is where the beam meets board plane `i`) and range residuals, over the camera,
//! every board pose (CGR increments, eq. 34) and the beam.
//!
//! Global parameter layout (17): `fu fv skew u0 v0 | c0..c4 | Ox Oy Oz | a b | ds db`.
//! Division: `c0 = l1 S^2`, `c1 = l2 S^4` (`S` = half image diagonal, for conditioning),
//! `c2, c3 = du, dv`; Brown: `k1 k2 p1 p2 k3`. `(a, b)` move the direction in its tangent plane;
//! the range model is `measured = (1 + ds) * true + db`.

use crate::camera::division::distort_radius;
use crate::camera::ModelKind;
use crate::geometry::lines::tangent_basis;
use crate::obs::Observations;
use crate::refine::joint::{self, add_row, corner_residuals, huber_weight, Corners, LaserBlock};
use crate::refine::lm::{Block, V6};
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector, Vector3};
use num_dual::{DualNum, DualSVec64};

/// Number of global parameters of the 1-D problem (camera 10, origin 3, direction 2, range 2).
pub const NG: usize = 17;
pub use super::camera_block::{CameraBlock, I_C, I_FU, I_FV, I_SKEW, I_U0, I_V0, N_CAM};
/// First of the beam origin `O = (Ox, Oy, Oz)` (mm, camera frame).
pub const I_O: usize = N_CAM;
/// First of the two tangent increments `(a, b)` of the beam direction `d`.
pub const I_DIR: usize = 13;
/// Range scale minus one, `ds` of `measured = (1 + ds) * true + db`.
pub const I_RS: usize = 15;
/// Range offset `db` (mm).
pub const I_RB: usize = 16;

/// Parameter state of the 1-D problem (eq. 33's unknowns), the one [`joint::State`]: globals
/// `g` in the layout above (entries `I_DIR..I_DIR+2` always 0, tangent increments), `orient` the
/// unit beam direction `d` (camera frame), the board poses.
pub type State = joint::State<Vector3<f64>, NG>;

/// Static configuration of the problem.
#[derive(Clone, Debug)]
pub struct Config {
    /// Distortion model.
    pub kind: ModelKind,
    /// Distortion centre tied to the principal point.
    pub tied: bool,
    /// Pixel length scaling the division coefficients.
    pub scale: f64,
    /// Global parameters held at their value.
    pub fixed: [bool; NG],
    /// Corner residual weight, 1 / sigma (px^-1).
    pub w_corner: f64,
    /// Spot residual weight, 1 / sigma (px^-1; the paper's eq. 33 uses `gamma` here).
    pub w_spot: f64,
    /// Range residual weight, 1 / sigma (mm^-1).
    pub w_range: f64,
    /// Huber threshold on weighted residuals (`None`: plain least squares).
    pub huber: Option<f64>,
    /// Per view: the factor of `w_corner` for that view's corners (its own corner noise,
    /// variance components per view); empty (or a missing entry): 1.
    pub view_corner_w: Vec<f64>,
}

impl Config {
    /// The corner weight (1 / sigma) of view `i`: `w_corner` times the view's factor.
    pub fn w_corner_of(&self, i: usize) -> f64 {
        self.w_corner * self.view_corner_w.get(i).copied().unwrap_or(1.0)
    }
}

/// Which measurements of each view enter the cost.
#[derive(Clone, Debug)]
pub struct Usage {
    /// Per view: its corners enter (its board pose is estimated).
    pub corners: Vec<bool>,
    /// Per view: its spot pixel enters (eq. 33's spot term).
    pub spot: Vec<bool>,
    /// Per view: its range enters.
    pub range: Vec<bool>,
}

/// The 1-D problem of eq. 33: corner, spot and range residuals over [`State`]; the beam's laser
/// block of [`crate::refine::joint`].
pub struct JointProblem<'a> {
    /// The observations.
    pub obs: &'a Observations,
    /// Weights, fixed parameters, camera model.
    pub cfg: Config,
    /// Which measurements enter.
    pub usage: Usage,
    corners: Corners<'a>,
    /// Per view: lower-triangular `L^-1` of the spot's covariance relative to the set's typical
    /// spot ([`spot_whiteners`]: the detector's `laser_px_cov` over the median of
    /// `sqrt(det)` of the known ones; identity when unknown). The spot residual enters as
    /// `w_spot L^-1 (x - x_obs)`: the covariance is the weight, shape *and* size (a spot with a
    /// 10x larger covariance counts 10x less), and the spot group's variance factor from the
    /// data (`w_spot^-2`, variance components) scales them all, so `w_spot` stays 1 / (the
    /// typical spot's sigma in px).
    pub spot_white: Vec<[[f64; 2]; 2]>,
}

pub use super::whiten::{shape_whitener, spot_whiteners, whitener};

impl<'a> JointProblem<'a> {
    /// The problem over `obs` with the spot whiteners of its `laser_px_cov`.
    pub fn new(obs: &'a Observations, cfg: Config, usage: Usage) -> Self {
        Self {
            corners: Corners::new(obs, cfg.kind, cfg.tied, cfg.scale),
            obs,
            cfg,
            usage,
            spot_white: spot_whiteners(
                &obs.views.iter().map(|v| v.laser_px_cov).collect::<Vec<_>>(),
            ),
        }
    }

    /// The spot residual `e` (px) of view `i` whitened by its shape (not by `w_spot`).
    pub fn white_spot<T: DualNum<Primitive = f64> + Copy>(&self, i: usize, e: [T; 2]) -> [T; 2] {
        let m = &self.spot_white[i];
        [e[0] * m[0][0], e[0] * m[1][0] + e[1] * m[1][1]]
    }
}

/// Distorted pixel of a camera-frame point, generic for automatic differentiation.
/// The division model's root solve runs in `f64`; one Newton step in `T` then carries the exact
/// derivative (implicit function theorem), since the `f64` root already satisfies the equation.
pub fn project_generic<T: DualNum<Primitive = f64> + Copy>(
    cam: &[T],
    kind: ModelKind,
    tied: bool,
    scale: f64,
    p: [T; 3],
) -> Option<[T; 2]> {
    project_generic_with(cam, kind, tied, scale, p, distort_radius)
}

/// The undistorted side of [`project_generic`]'s division model: `(x_u, e, l1, l2)` with
/// `x_u - e` and its squared length (px).
type GenericFront<T> = ([T; 2], [T; 2], T, T, [T; 2], T);

#[inline]
fn generic_front<T: DualNum<Primitive = f64> + Copy>(
    cam: &[T],
    tied: bool,
    scale: f64,
    p: [T; 3],
) -> GenericFront<T> {
    let x = p[0] / p[2];
    let y = p[1] / p[2];
    let (fu, fv, sk, u0, v0) = (cam[0], cam[1], cam[2], cam[3], cam[4]);
    let uu = fu * x + sk * y + u0;
    let vu = fv * y + v0;
    let (du, dv) = if tied { (u0, v0) } else { (cam[7], cam[8]) };
    let l1 = cam[5] * (1.0 / (scale * scale));
    let l2 = cam[6] * (1.0 / scale.powi(4));
    let dx = uu - du;
    let dy = vu - dv;
    ([uu, vu], [du, dv], l1, l2, [dx, dy], dx * dx + dy * dy)
}

/// The undistorted radius `r_u` (px) [`project_generic`] solves the division model's radius
/// for (`None` where it does not solve one: behind the camera, at the centre).
pub fn generic_radius_in(cam: &[f64], tied: bool, scale: f64, p: [f64; 3]) -> Option<f64> {
    // the same arithmetic as `generic_front` at f64
    let f = division_front(cam, tied, scale, &Vector3::new(p[0], p[1], p[2]))?;
    (f.d[0] * f.d[0] + f.d[1] * f.d[1] >= 1e-18).then_some(f.ru)
}

/// [`project_generic`] with the division model's `f64` radius from `radius(l1, l2, r_u)` (the
/// arithmetic of [`distort_radius`], e.g. a value of
/// [`crate::camera::division::distort_radii`] for all of a view's points at once).
pub fn project_generic_with<T: DualNum<Primitive = f64> + Copy>(
    cam: &[T],
    kind: ModelKind,
    tied: bool,
    scale: f64,
    p: [T; 3],
    radius: impl FnOnce(f64, f64, f64) -> Option<f64>,
) -> Option<[T; 2]> {
    if p[2].re() <= 1e-9 {
        return None;
    }
    match kind {
        ModelKind::Division => {
            let ([uu, vu], [du, dv], l1, l2, [dx, dy], ru2) = generic_front(cam, tied, scale, p);
            if ru2.re() < 1e-18 {
                return Some([uu, vu]);
            }
            let ru = ru2.sqrt();
            let r0 = radius(l1.re(), l2.re(), ru.re())?;
            let r = T::from(r0);
            let g = r - ru * (T::from(1.0) + l1 * r * r + l2 * r * r * r * r);
            let dg = T::from(1.0) - ru * (l1 * r * 2.0 + l2 * r * r * r * 4.0);
            let rd = r - g / dg;
            let k = T::from(1.0) + l1 * rd * rd + l2 * rd * rd * rd * rd;
            Some([du + dx * k, dv + dy * k])
        }
        ModelKind::Brown => {
            let x = p[0] / p[2];
            let y = p[1] / p[2];
            let (fu, fv, sk, u0, v0) = (cam[0], cam[1], cam[2], cam[3], cam[4]);
            let (k1, k2, p1, p2, k3) = (cam[5], cam[6], cam[7], cam[8], cam[9]);
            let r2 = x * x + y * y;
            let radial = T::from(1.0) + r2 * (k1 + r2 * (k2 + r2 * k3));
            let xd = x * radial + p1 * x * y * 2.0 + p2 * (r2 + x * x * 2.0);
            let yd = y * radial + p1 * (r2 + y * y * 2.0) + p2 * x * y * 2.0;
            Some([fu * xd + sk * yd + u0, fv * yd + v0])
        }
    }
}

/// Division-model projection of a camera-frame point with its analytic Jacobian: returns the
/// distorted pixel, `d x_d / d camera[0..10]` and `d x_d / d p`. Derivation: with
/// `delta = x_u - e`, `r_u = |delta|`, `r_d = r_u k(r_d)` and `D = 1 - r_u k'(r_d)`:
/// `dr_d = (k dr_u + r_u (r_d^2 dl1 + r_d^4 dl2)) / D`, `dk = k' dr_d + r_d^2 dl1 + r_d^4 dl2`,
/// `dx_d = de + k d delta + delta dk` (implicit function theorem on eq. 2).
pub fn division_project_jac(
    cam: &[f64],
    tied: bool,
    scale: f64,
    p: &Vector3<f64>,
) -> Option<([f64; 2], SMatrix<f64, 2, 10>, SMatrix<f64, 2, 3>)> {
    division_project_jac_with(cam, tied, scale, p, distort_radius)
}

/// `(l1, l2)` in px^-2, px^-4 and the undistorted radius `r_u` (px, from the distortion centre)
/// of a camera-frame point: the input of [`distort_radius`] in [`division_project_jac`].
#[inline]
pub fn division_radius_in(
    cam: &[f64],
    tied: bool,
    scale: f64,
    p: &Vector3<f64>,
) -> Option<(f64, f64, f64)> {
    division_front(cam, tied, scale, p).map(|f| (f.l1, f.l2, f.ru))
}

/// The undistorted side of the division projection of a camera-frame point, shared by
/// [`division_radius_in`] and [`division_project_jac_with`] (the same arithmetic in both).
struct DivisionFront {
    iz: f64,
    x: f64,
    y: f64,
    s2: f64,
    s4: f64,
    l1: f64,
    l2: f64,
    e: [f64; 2],
    d: [f64; 2],
    ru: f64,
}

#[inline]
fn division_front(cam: &[f64], tied: bool, scale: f64, p: &Vector3<f64>) -> Option<DivisionFront> {
    if p.z <= 1e-9 {
        return None;
    }
    let iz = 1.0 / p.z;
    let (x, y) = (p.x * iz, p.y * iz);
    let (fu, fv, sk, u0, v0) = (cam[0], cam[1], cam[2], cam[3], cam[4]);
    let (s2, s4) = (1.0 / (scale * scale), 1.0 / scale.powi(4));
    let (l1, l2) = (cam[5] * s2, cam[6] * s4);
    let xu = [fu * x + sk * y + u0, fv * y + v0];
    let e = if tied { [u0, v0] } else { [cam[7], cam[8]] };
    let d = [xu[0] - e[0], xu[1] - e[1]];
    let ru = (d[0] * d[0] + d[1] * d[1]).sqrt();
    Some(DivisionFront {
        iz,
        x,
        y,
        s2,
        s4,
        l1,
        l2,
        e,
        d,
        ru,
    })
}

/// [`division_project_jac`] with the distorted radius from `radius(l1, l2, r_u)` (the same
/// arithmetic as [`distort_radius`], e.g. a value [`crate::camera::division::distort_radii`]
/// computed for a whole view at once).
#[inline]
pub fn division_project_jac_with(
    cam: &[f64],
    tied: bool,
    scale: f64,
    p: &Vector3<f64>,
    radius: impl FnOnce(f64, f64, f64) -> Option<f64>,
) -> Option<([f64; 2], SMatrix<f64, 2, 10>, SMatrix<f64, 2, 3>)> {
    let f = division_front(cam, tied, scale, p)?;
    let (iz, x, y, e, d, ru) = (f.iz, f.x, f.y, f.e, f.d, f.ru);
    let (s2, s4, l1, l2) = (f.s2, f.s4, f.l1, f.l2);
    let (fu, fv, sk) = (cam[0], cam[1], cam[2]);
    let (rd, k, kp) = if ru < 1e-9 {
        (0.0, 1.0, 0.0)
    } else {
        let rd = radius(l1, l2, ru)?;
        let rd2 = rd * rd;
        (
            rd,
            1.0 + l1 * rd2 + l2 * rd2 * rd2,
            2.0 * l1 * rd + 4.0 * l2 * rd2 * rd,
        )
    };
    let den = 1.0 - ru * kp;
    if den.abs() < 1e-12 {
        return None;
    }
    let xd = [e[0] + d[0] * k, e[1] + d[1] * k];
    // d x_d / d x_u = k I + c d d^T with c = k k' / (D r_u) (from dr_u = d . dx_u / r_u);
    // d x_d / d e = I - d x_d / d x_u; d x_d / d l = d r_d^2 (1 + r_u k' / D) (times r_d^2 for l2)
    let c = if ru < 1e-9 { 0.0 } else { k * kp / (den * ru) };
    let a = [
        [k + c * d[0] * d[0], c * d[0] * d[1]],
        [c * d[1] * d[0], k + c * d[1] * d[1]],
    ];
    let rd2 = rd * rd;
    let gl = rd2 * (1.0 + ru * kp / den);
    let mut jc = SMatrix::<f64, 2, 10>::zeros();
    for r in 0..2 {
        jc[(r, 0)] = a[r][0] * x;
        jc[(r, 1)] = a[r][1] * y;
        jc[(r, 2)] = a[r][0] * y;
        if tied {
            // x_u and e move together: d = x_u - e is unchanged
            jc[(r, 3)] = if r == 0 { 1.0 } else { 0.0 };
            jc[(r, 4)] = if r == 1 { 1.0 } else { 0.0 };
        } else {
            jc[(r, 3)] = a[r][0];
            jc[(r, 4)] = a[r][1];
            jc[(r, 7)] = if r == 0 { 1.0 } else { 0.0 } - a[r][0];
            jc[(r, 8)] = if r == 1 { 1.0 } else { 0.0 } - a[r][1];
        }
        jc[(r, 5)] = d[r] * gl * s2;
        jc[(r, 6)] = d[r] * gl * rd2 * s4;
    }
    // d x_u / d p = [[fu, sk], [0, fv]] * d(x, y)/d p
    let kx = [[fu, sk], [0.0, fv]];
    let dxdp = [[iz, 0.0, -x * iz], [0.0, iz, -y * iz]];
    let mut jp = SMatrix::<f64, 2, 3>::zeros();
    for r in 0..2 {
        let row = [
            a[r][0] * kx[0][0] + a[r][1] * kx[1][0],
            a[r][0] * kx[0][1] + a[r][1] * kx[1][1],
        ];
        for j in 0..3 {
            jp[(r, j)] = row[0] * dxdp[0][j] + row[1] * dxdp[1][j];
        }
    }
    Some((xd, jc, jp))
}

/// Predicted spot point and beam parameter `tau` (distance from O) for view `i`.
fn laser_predict<T: DualNum<Primitive = f64> + Copy>(
    g: &[T],
    dir0: &Vector3<f64>,
    dp: &[T],
    r0: &Matrix3<f64>,
) -> Option<([T; 3], T)> {
    let (b1, b2) = tangent_basis(dir0);
    let (a, b) = (g[I_DIR], g[I_DIR + 1]);
    let mut d = [T::from(0.0); 3];
    for k in 0..3 {
        d[k] = a * b1[k] + b * b2[k] + dir0[k];
    }
    let dn = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    for dk in &mut d {
        *dk /= dn;
    }
    let o = [g[I_O], g[I_O + 1], g[I_O + 2]];
    // board normal = cgr(s) R e_z, point = t. Every caller evaluates at the zero increment
    // `s = dp[0..3] = 0`, where `cgr(s) = I + 2 [s]x` to first order: the same value and
    // derivative as the full `cgr_to_matrix` (eq. 34) in far fewer dual operations
    let z = [r0[(0, 2)], r0[(1, 2)], r0[(2, 2)]];
    let (sa, sb, sc) = (dp[0], dp[1], dp[2]);
    let n = [
        (sb * z[2] - sc * z[1]) * 2.0 + z[0],
        (sc * z[0] - sa * z[2]) * 2.0 + z[1],
        (sa * z[1] - sb * z[0]) * 2.0 + z[2],
    ];
    let t = [dp[3], dp[4], dp[5]];
    let num = n[0] * (t[0] - o[0]) + n[1] * (t[1] - o[1]) + n[2] * (t[2] - o[2]);
    let den = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
    if den.re().abs() < 1e-9 {
        return None;
    }
    let tau = num / den;
    Some((
        [o[0] + d[0] * tau, o[1] + d[1] * tau, o[2] + d[2] * tau],
        tau,
    ))
}

/// Residuals of one view, generic: `(corner residuals (2 per corner used), spot (2), range (1))`.
/// Residuals are *weighted* (divided by their sigma).
pub struct ViewResiduals<T> {
    /// `(corner index, [du, dv])` of each corner that could be projected.
    pub corners: Vec<(usize, [T; 2])>,
    /// Spot residual (predicted - detected).
    pub spot: Option<[T; 2]>,
    /// Range residual (measured - predicted).
    pub range: Option<T>,
}

impl JointProblem<'_> {
    /// Unweighted residuals in f64 at state `s` for view `i`: corner (px), spot (px), range (mm).
    pub fn raw_residuals(&self, s: &State, i: usize) -> ViewResiduals<f64> {
        let (spot, range) = self.laser_residuals(s, i);
        ViewResiduals {
            corners: corner_residuals(self, s, i),
            spot,
            range,
        }
    }

    /// Unweighted laser residuals of view `i` at `s`: spot (px, not whitened) and range (mm,
    /// measured - predicted), where the view has them and they can be evaluated.
    pub fn laser_residuals(&self, s: &State, i: usize) -> (Option<[f64; 2]>, Option<f64>) {
        let v = &self.obs.views[i];
        let mut dp = [0.0; 6];
        dp[3..6].copy_from_slice(s.trans[i].as_slice());
        let (mut spot, mut range) = (None, None);
        if let Some((p, tau)) = laser_predict(&s.g, &s.orient, &dp, &s.rot[i]) {
            if let Some(px) = v.laser_px {
                if let Some(x) = project_generic(
                    &s.g[..N_CAM],
                    self.cfg.kind,
                    self.cfg.tied,
                    self.cfg.scale,
                    p,
                ) {
                    spot = Some([x[0] - px[0], x[1] - px[1]]);
                }
            }
            if let Some(r) = v.range_mm {
                range = Some(r - ((1.0 + s.g[I_RS]) * tau + s.g[I_RB]));
            }
        }
        (spot, range)
    }
}

fn jac<const N: usize>(x: &DualSVec64<N>) -> SVector<f64, N> {
    x.eps.0.unwrap_or_else(SVector::zeros)
}

/// Laser residual Jacobian length: 17 globals + 6 pose.
pub const NL: usize = 23;

/// Which laser datum a residual row belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaserRow {
    /// Spot row 0 or 1 (whitened image axes).
    Spot(usize),
    /// The range row.
    Range,
}

/// Pixel of a camera-frame point with its Jacobians over the camera block (2 x 10) and the
/// point (2 x 3): analytic for the division model ([`division_project_jac`]), by dual numbers
/// over those 13 for Brown.
pub fn project_jac(
    cam: &[f64],
    kind: ModelKind,
    tied: bool,
    scale: f64,
    p: &Vector3<f64>,
) -> Option<([f64; 2], SMatrix<f64, 2, 10>, SMatrix<f64, 2, 3>)> {
    if kind == ModelKind::Division {
        return division_project_jac(cam, tied, scale, p);
    }
    let cd: [DualSVec64<13>; N_CAM] =
        std::array::from_fn(|k| DualSVec64::from_re(cam[k]).derivative(k));
    let pd = [0, 1, 2].map(|k| DualSVec64::<13>::from_re(p[k]).derivative(10 + k));
    let x = project_generic(&cd, kind, tied, scale, pd)?;
    let (j0, j1) = (jac(&x[0]), jac(&x[1]));
    let jc = SMatrix::<f64, 2, 10>::from_fn(|r, k| if r == 0 { j0[k] } else { j1[k] });
    let jp = SMatrix::<f64, 2, 3>::from_fn(|r, k| if r == 0 { j0[10 + k] } else { j1[10 + k] });
    Some(([x[0].re, x[1].re], jc, jp))
}

/// The beam's point on board plane `i` and its parameter with their analytic derivatives
/// (the geometry of [`laser_predict`] at the zero CGR increment): the spot point
/// `p = O + tau d`, `tau = n.(t - O) / n.d` with `n = R e_z`, `d` the unit direction.
struct BeamHit {
    /// The spot point (mm, camera frame).
    p: Vector3<f64>,
    /// `tau` (mm): distance from `O` along `d`.
    tau: f64,
    /// `d p / d (O 3 | a b 2 | s 3 | t 3)` (3 x 11).
    dp: SMatrix<f64, 3, 11>,
    /// `d tau / d (O 3 | a b 2 | s 3 | t 3)`.
    dtau: SVector<f64, 11>,
}

/// [`BeamHit`] of view `i` at `s`. Derivation (eq. 33's spot and range terms): with
/// `w = t - O`, `den = n.d`: `dtau/dO = -n / den`, `dtau/dt = n / den`, `dtau/dd = -tau n / den`,
/// `dtau/dn = (w - tau d) / den`; `dn/ds = -2 [n]x` (eq. 34 at zero), so
/// `dtau/ds = 2 n x (w - tau d) / den`; `dd/da = (I - d d^T) b1 / |d_u|` (b2 for `b`);
/// `dp = d dtau + tau dd` (plus `I` for `O`).
fn beam_hit(s: &State, i: usize) -> Option<BeamHit> {
    let dir0 = &s.orient;
    let (b1, b2) = tangent_basis(dir0);
    let du = dir0 + b1 * s.g[I_DIR] + b2 * s.g[I_DIR + 1];
    let dn = du.norm();
    let d = du / dn;
    let o = Vector3::new(s.g[I_O], s.g[I_O + 1], s.g[I_O + 2]);
    let n: Vector3<f64> = s.rot[i].column(2).into_owned();
    let w = s.trans[i] - o;
    let den = n.dot(&d);
    if den.abs() < 1e-9 {
        return None;
    }
    let tau = n.dot(&w) / den;
    let dd_a = (b1 - d * d.dot(&b1)) / dn;
    let dd_b = (b2 - d * d.dot(&b2)) / dn;
    let mut dtau = SVector::<f64, 11>::zeros();
    let nd = n / den;
    let m = (w - d * tau) / den;
    let ds = n.cross(&m) * 2.0;
    for k in 0..3 {
        dtau[k] = -nd[k];
        dtau[5 + k] = ds[k];
        dtau[8 + k] = nd[k];
    }
    dtau[3] = -tau * nd.dot(&dd_a);
    dtau[4] = -tau * nd.dot(&dd_b);
    let mut dp = d * dtau.transpose();
    for k in 0..3 {
        dp[(k, k)] += 1.0;
        dp[(k, 3)] += tau * dd_a[k];
        dp[(k, 4)] += tau * dd_b[k];
    }
    Some(BeamHit {
        p: o + d * tau,
        tau,
        dp,
        dtau,
    })
}

impl JointProblem<'_> {
    /// Weighted laser residual rows of view `i` at `s` with their Jacobians over
    /// `(17 globals | 6 pose)` (the pose part as a CGR increment at zero and the absolute
    /// translation, as in the normal equations), for the spot and / or the range (whether or not
    /// in use); and the number of requested residuals that could not be evaluated. Analytic
    /// ([`beam_hit`], [`project_jac`]); the dual-number form it replaced is the test's reference.
    pub fn laser_rows(
        &self,
        s: &State,
        i: usize,
        spot: bool,
        range: bool,
    ) -> (Vec<(LaserRow, f64, SVector<f64, NL>)>, usize) {
        let v = &self.obs.views[i];
        let mut out = Vec::with_capacity(3);
        let mut missing = 0;
        let Some(h) = beam_hit(s, i) else {
            return (out, 1);
        };
        // columns of the 11 beam-hit derivatives in the row layout (globals | pose)
        const COL: [usize; 11] = [
            I_O,
            I_O + 1,
            I_O + 2,
            I_DIR,
            I_DIR + 1,
            NG,
            NG + 1,
            NG + 2,
            NG + 3,
            NG + 4,
            NG + 5,
        ];
        if spot {
            if let Some(px) = v.laser_px {
                let cam = &s.g[..N_CAM];
                match project_jac(cam, self.cfg.kind, self.cfg.tied, self.cfg.scale, &h.p) {
                    Some((x, jc, jp)) => {
                        // pixel rows over (camera | beam hit)
                        let jh = jp * h.dp; // 2 x 11
                        let mut j = [SVector::<f64, NL>::zeros(); 2];
                        for (r, jr) in j.iter_mut().enumerate() {
                            for k in 0..N_CAM {
                                jr[k] = jc[(r, k)];
                            }
                            for (k, &c) in COL.iter().enumerate() {
                                jr[c] = jh[(r, k)];
                            }
                        }
                        let e = self.white_spot(i, [x[0] - px[0], x[1] - px[1]]);
                        let m = &self.spot_white[i];
                        let jw = [j[0] * m[0][0], j[0] * m[1][0] + j[1] * m[1][1]];
                        let ws = self.cfg.w_spot;
                        let r = [e[0] * ws, e[1] * ws];
                        let w = huber_weight((r[0] * r[0] + r[1] * r[1]).sqrt(), self.cfg.huber);
                        for k in 0..2 {
                            out.push((LaserRow::Spot(k), r[k] * w, jw[k] * (ws * w)));
                        }
                    }
                    None => missing += 1,
                }
            }
        }
        if range {
            if let Some(rm) = v.range_mm {
                let sc = s.g[I_RS] + 1.0;
                let pred = sc * h.tau + s.g[I_RB];
                let wr = self.cfg.w_range;
                let r = (pred - rm) * wr;
                let w = huber_weight(r.abs(), self.cfg.huber);
                let mut j = SVector::<f64, NL>::zeros();
                for (k, &c) in COL.iter().enumerate() {
                    j[c] = sc * h.dtau[k];
                }
                j[I_RS] = h.tau;
                j[I_RB] = 1.0;
                out.push((LaserRow::Range, r * w, j * (wr * w)));
            }
        }
        (out, missing)
    }

    /// [`JointProblem::laser_rows`] by dual numbers over all 23 columns (the reference of the
    /// analytic form).
    #[cfg(test)]
    fn laser_rows_dual(
        &self,
        s: &State,
        i: usize,
        spot: bool,
        range: bool,
    ) -> (Vec<(LaserRow, f64, SVector<f64, NL>)>, usize) {
        let v = &self.obs.views[i];
        let mut out = Vec::with_capacity(3);
        let mut missing = 0;
        let mut g = [DualSVec64::<NL>::from_re(0.0); NG];
        for (k, x) in g.iter_mut().enumerate() {
            *x = DualSVec64::from_re(s.g[k]).derivative(k);
        }
        let mut dp = [DualSVec64::<NL>::from_re(0.0); 6];
        for (k, d) in dp.iter_mut().enumerate() {
            let re = if k < 3 { 0.0 } else { s.trans[i][k - 3] };
            *d = DualSVec64::from_re(re).derivative(NG + k);
        }
        let Some((p, tau)) = laser_predict(&g, &s.orient, &dp, &s.rot[i]) else {
            return (out, 1);
        };
        if spot {
            if let Some(px) = v.laser_px {
                match project_generic(&g[..N_CAM], self.cfg.kind, self.cfg.tied, self.cfg.scale, p)
                {
                    Some(x) => {
                        let e = self.white_spot(i, [x[0] - px[0], x[1] - px[1]]);
                        let r = [e[0] * self.cfg.w_spot, e[1] * self.cfg.w_spot];
                        let w = huber_weight(
                            (r[0].re * r[0].re + r[1].re * r[1].re).sqrt(),
                            self.cfg.huber,
                        );
                        for (k, rk) in r.iter().enumerate() {
                            let rr = *rk * w;
                            out.push((LaserRow::Spot(k), rr.re, jac(&rr)));
                        }
                    }
                    None => missing += 1,
                }
            }
        }
        if range {
            if let Some(rm) = v.range_mm {
                let pred = (g[I_RS] + 1.0) * tau + g[I_RB];
                let r = (pred - rm) * self.cfg.w_range;
                let w = huber_weight(r.re.abs(), self.cfg.huber);
                let rr = r * w;
                out.push((LaserRow::Range, rr.re, jac(&rr)));
            }
        }
        (out, missing)
    }
}

impl JointProblem<'_> {
    /// Cost of the laser residuals (spot, range) of view `i`.
    fn laser_cost_of(&self, s: &State, i: usize) -> f64 {
        let v = &self.obs.views[i];
        let want_spot = self.usage.spot[i] && v.laser_px.is_some();
        let want_range = self.usage.range[i] && v.range_mm.is_some();
        if !want_spot && !want_range {
            return 0.0;
        }
        let (spot, range) = self.laser_residuals(s, i);
        let mut cost = 0.0;
        if want_spot {
            let Some(sp) = spot else {
                return f64::INFINITY;
            };
            let sp = self.white_spot(i, sp);
            let n = (sp[0] * sp[0] + sp[1] * sp[1]).sqrt() * self.cfg.w_spot;
            cost += 0.5 * huber_rho(n, self.cfg.huber);
        }
        if want_range {
            let Some(rr) = range else {
                return f64::INFINITY;
            };
            cost += 0.5 * huber_rho(rr.abs() * self.cfg.w_range, self.cfg.huber);
        }
        cost
    }
}

/// The 1-D beam's laser block: origin (3) and direction (2, tangent increments); residual
/// blocks spot-on-beam (2) and range-along-beam (1) per view, as the data and [`Usage`] have them.
impl LaserBlock for JointProblem<'_> {
    type State = State;
    const NG: usize = NG;

    fn corners(&self) -> &Corners<'_> {
        &self.corners
    }
    fn corners_used(&self, i: usize) -> bool {
        self.usage.corners[i]
    }
    fn corner_weight(&self, i: usize) -> f64 {
        self.cfg.w_corner_of(i)
    }
    fn huber(&self) -> Option<f64> {
        self.cfg.huber
    }
    fn fixed_mask(&self) -> Vec<bool> {
        self.cfg.fixed.to_vec()
    }

    fn linearize_laser(
        &self,
        s: &State,
        i: usize,
        a: &mut DMatrix<f64>,
        g: &mut DVector<f64>,
        bl: &mut Block,
    ) -> (f64, usize) {
        let v = &self.obs.views[i];
        let want_spot = self.usage.spot[i] && v.laser_px.is_some();
        let want_range = self.usage.range[i] && v.range_mm.is_some();
        if !want_spot && !want_range {
            return (0.0, 0);
        }
        let (rows, missing) = self.laser_rows(s, i, want_spot, want_range);
        let mut cost = 0.0;
        for (_, res, jv) in rows {
            cost += 0.5 * res * res;
            let jp: V6 = jv.fixed_rows::<6>(NG).into_owned();
            add_row(a, g, bl, res, &jv.as_slice()[..NG], &jp);
        }
        (cost, missing)
    }

    fn laser_cost(&self, s: &State, i: usize) -> f64 {
        self.laser_cost_of(s, i)
    }

    fn apply_globals(&self, s: &State, dg: &DVector<f64>) -> State {
        let mut n = s.clone();
        for k in 0..NG {
            if k != I_DIR && k != I_DIR + 1 {
                n.g[k] += dg[k];
            }
        }
        let (b1, b2) = tangent_basis(&s.orient);
        n.orient = (s.orient + b1 * dg[I_DIR] + b2 * dg[I_DIR + 1]).normalize();
        n
    }
}

pub use super::joint::huber_rho;

#[cfg(test)]
#[path = "model_tests.rs"]
mod tests;
