//! Nearest Brown-Conrady model to a calibration, for tools that have no division model.
//!
//! The division model (paper eq. 2) and Brown's polynomial model are different functions; no
//! coefficient conversion is exact. We sample a dense grid of *distorted* pixels over the image,
//! map each through our model to its viewing ray `(x, y, 1)` (closed form, eq. 2 then `K^-1`), and
//! fit the Brown camera `K' D(x, y)` to the grid pixels by Levenberg-Marquardt, minimising the
//! pixel error. The fit's maximum and RMS error are measured on a grid twice as dense plus the
//! image border, so they bound what a user of the exported model loses.

use super::ExportError;
use crate::calib::Calibration;
use crate::camera::Camera;
use nalgebra::{DMatrix, DVector, Vector2};
use serde::{Deserialize, Serialize};

/// Which Brown-family model to fit (OpenCV coefficient order in every case).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NearestModel {
    /// `k1, k2, p1, p2` (Kalibr's `radtan`).
    Radtan4,
    /// `k1, k2, p1, p2, k3` (OpenCV default, ROS `plumb_bob`).
    Brown5,
    /// `k1, k2, p1, p2, k3, k4, k5, k6` (OpenCV `CALIB_RATIONAL_MODEL`, ROS `rational_polynomial`).
    Rational8,
}

impl NearestModel {
    /// Number of distortion coefficients.
    pub fn n_coeffs(self) -> usize {
        match self {
            NearestModel::Radtan4 => 4,
            NearestModel::Brown5 => 5,
            NearestModel::Rational8 => 8,
        }
    }

    /// Human-readable name.
    pub fn name(self) -> &'static str {
        match self {
            NearestModel::Radtan4 => "radial-tangential (k1 k2 p1 p2)",
            NearestModel::Brown5 => "Brown-Conrady (k1 k2 p1 p2 k3)",
            NearestModel::Rational8 => "rational (k1 k2 p1 p2 k3 k4 k5 k6)",
        }
    }
}

/// Fit settings.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct FitOptions {
    /// The Brown-family model to fit.
    pub model: NearestModel,
    /// Fit grid (columns, rows) of distorted pixels spanning the whole image, border included.
    pub grid: [usize; 2],
    /// Let `fx, fy, cx, cy` move (Brown distortion is centred on the principal point, ours on its
    /// own centre, so freeing them lowers the error). `false` keeps our `K`.
    pub free_intrinsics: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            model: NearestModel::Brown5,
            grid: [64, 48],
            free_intrinsics: true,
        }
    }
}

/// A fitted Brown-family camera (zero skew) and how far it is from ours.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BrownFit {
    /// The model fitted.
    pub model: NearestModel,
    /// Image size (px).
    pub image_size: [u32; 2],
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// OpenCV order, `model.n_coeffs()` entries.
    pub coeffs: Vec<f64>,
    /// Largest pixel distance between the fitted model and ours over the image.
    pub max_error_px: f64,
    /// RMS pixel distance over the evaluation grid.
    pub rms_error_px: f64,
    /// Evaluation samples used (pixels where our model is defined).
    pub n_samples: usize,
    /// Evaluation samples skipped because our model is undefined there.
    pub n_skipped: usize,
}

impl BrownFit {
    /// The camera matrix rows.
    pub fn camera_matrix(&self) -> [[f64; 3]; 3] {
        [
            [self.fx, 0.0, self.cx],
            [0.0, self.fy, self.cy],
            [0.0, 0.0, 1.0],
        ]
    }

    /// OpenCV distortion of normalised coordinates.
    pub fn distort(&self, n: &Vector2<f64>) -> Vector2<f64> {
        distort(self.model, &self.coeffs, n)
    }

    /// Distorted pixel of a normalised ideal point `(x/z, y/z)`.
    pub fn project(&self, n: &Vector2<f64>) -> Vector2<f64> {
        let d = self.distort(n);
        Vector2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy)
    }

    /// One line stating the fit quality, written into every export.
    pub fn quality_line(&self) -> String {
        format!(
            "nearest {} fit to the lrfcal model over the {}x{} image: max error {:.4} px, RMS {:.4} px ({} samples)",
            self.model.name(),
            self.image_size[0],
            self.image_size[1],
            self.max_error_px,
            self.rms_error_px,
            self.n_samples
        )
    }
}

/// OpenCV's distortion (`cv::projectPoints` without thin-prism / tilt terms).
pub fn distort(model: NearestModel, c: &[f64], n: &Vector2<f64>) -> Vector2<f64> {
    let g = |i: usize| c.get(i).copied().unwrap_or(0.0);
    let (x, y) = (n.x, n.y);
    let r2 = x * x + y * y;
    let (k1, k2, p1, p2, k3) = (g(0), g(1), g(2), g(3), g(4));
    let mut radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    if model == NearestModel::Rational8 {
        radial /= 1.0 + r2 * (g(5) + r2 * (g(6) + r2 * g(7)));
    }
    Vector2::new(
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

/// `(normalised ideal point, distorted pixel)` pairs.
type Samples = Vec<(Vector2<f64>, Vector2<f64>)>;

/// `(normalised ideal point, distorted pixel)` samples on an `nx` x `ny` grid spanning the image;
/// also returns how many grid pixels our model could not map.
fn samples(cam: &Camera, size: [u32; 2], nx: usize, ny: usize) -> (Samples, usize) {
    let (w, h) = (size[0] as f64 - 1.0, size[1] as f64 - 1.0);
    let mut out = Vec::with_capacity(nx * ny);
    let mut skipped = 0;
    for j in 0..ny {
        for i in 0..nx {
            let px = Vector2::new(
                w * i as f64 / (nx - 1) as f64,
                h * j as f64 / (ny - 1) as f64,
            );
            match cam.ray(&px) {
                Some(r) if r.x.is_finite() && r.y.is_finite() => {
                    out.push((Vector2::new(r.x, r.y), px))
                }
                _ => skipped += 1,
            }
        }
    }
    (out, skipped)
}

/// Parameter vector layout: `[fx, fy, cx, cy, coeffs...]`.
fn residuals(model: NearestModel, p: &[f64], s: &[(Vector2<f64>, Vector2<f64>)]) -> DVector<f64> {
    let mut r = DVector::zeros(2 * s.len());
    for (k, (n, px)) in s.iter().enumerate() {
        let d = distort(model, &p[4..], n);
        r[2 * k] = p[0] * d.x + p[2] - px.x;
        r[2 * k + 1] = p[1] * d.y + p[3] - px.y;
    }
    r
}

/// Small dense Levenberg-Marquardt with central-difference Jacobian and Marquardt scaling.
fn lm(
    model: NearestModel,
    p0: Vec<f64>,
    free: &[bool],
    s: &[(Vector2<f64>, Vector2<f64>)],
) -> Vec<f64> {
    let idx: Vec<usize> = (0..p0.len()).filter(|&i| free[i]).collect();
    let mut p = p0;
    let mut r = residuals(model, &p, s);
    let mut cost = r.norm_squared();
    let mut mu = 1e-3;
    for _ in 0..200 {
        let mut j = DMatrix::zeros(r.len(), idx.len());
        for (c, &i) in idx.iter().enumerate() {
            let h = if i < 4 { 1e-4 } else { 1e-7 };
            let mut pp = p.clone();
            pp[i] += h;
            let rp = residuals(model, &pp, s);
            pp[i] -= 2.0 * h;
            let rm = residuals(model, &pp, s);
            j.set_column(c, &((rp - rm) / (2.0 * h)));
        }
        let jtj = j.transpose() * &j;
        let jtr = j.transpose() * &r;
        let mut improved = false;
        for _ in 0..30 {
            let mut a = jtj.clone();
            for d in 0..idx.len() {
                a[(d, d)] += mu * jtj[(d, d)].max(1e-12);
            }
            let Some(step) = a.lu().solve(&jtr) else {
                mu *= 10.0;
                continue;
            };
            let mut pn = p.clone();
            for (c, &i) in idx.iter().enumerate() {
                pn[i] -= step[c];
            }
            let rn = residuals(model, &pn, s);
            let cn = rn.norm_squared();
            if cn.is_finite() && cn < cost {
                let rel = (cost - cn) / cost.max(1e-300);
                p = pn;
                r = rn;
                cost = cn;
                mu = (mu * 0.3).max(1e-12);
                improved = rel > 1e-14;
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    p
}

/// Linear start for the rational model: with `K` and the tangential terms of the Brown-5 fit
/// held, `(x_d - tan) (1 + k4 r^2 + k5 r^4 + k6 r^6) = x_u (1 + k1 r^2 + k2 r^4 + k3 r^6)` is
/// linear in `k1..k6` (algebraic error, refined by LM afterwards).
fn rational_init(p5: &[f64], s: &[(Vector2<f64>, Vector2<f64>)]) -> Vec<f64> {
    let (p1, p2) = (p5[6], p5[7]);
    let mut a = DMatrix::zeros(2 * s.len(), 6);
    let mut b = DVector::zeros(2 * s.len());
    for (k, (n, px)) in s.iter().enumerate() {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let tx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let ty = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let xd = (px.x - p5[2]) / p5[0] - tx;
        let yd = (px.y - p5[3]) / p5[1] - ty;
        let pw = [r2, r2 * r2, r2 * r2 * r2];
        for (row, (u, d)) in [(x, xd), (y, yd)].into_iter().enumerate() {
            let i = 2 * k + row;
            for m in 0..3 {
                a[(i, m)] = u * pw[m];
                a[(i, 3 + m)] = -d * pw[m];
            }
            b[i] = d - u;
        }
    }
    let mut out = p5.to_vec();
    match a.svd(true, true).solve(&b, 1e-12) {
        Ok(k) => {
            out[4] = k[0];
            out[5] = k[1];
            out[8] = k[2];
            out.extend([k[3], k[4], k[5]]);
        }
        Err(_) => out.extend([0.0; 3]),
    }
    out
}

/// Fit the nearest Brown-family model to `cal`'s camera over its image (see the module doc).
pub fn fit_nearest(cal: &Calibration, opts: &FitOptions) -> Result<BrownFit, ExportError> {
    let size = cal.camera.image_size;
    if size[0] < 2 || size[1] < 2 {
        return Err(ExportError::Invalid(format!(
            "image size {}x{} is too small to fit a model over",
            size[0], size[1]
        )));
    }
    let [nx, ny] = [opts.grid[0].max(4), opts.grid[1].max(4)];
    let cam = cal.camera();
    let (fit_s, _) = samples(&cam, size, nx, ny);
    if fit_s.len() < 20 {
        return Err(ExportError::Invalid(format!(
            "the calibrated model is undefined over most of the image ({} of {} grid pixels usable)",
            fit_s.len(),
            nx * ny
        )));
    }
    let k = &cal.camera;
    // Stage 1: our K, polynomial coefficients (linear in them): one LM step solves it exactly.
    let base = if opts.model == NearestModel::Radtan4 {
        NearestModel::Radtan4
    } else {
        NearestModel::Brown5
    };
    let mut p = vec![k.fx, k.fy, k.cx, k.cy];
    p.extend(std::iter::repeat_n(0.0, base.n_coeffs()));
    let mut free = vec![false; p.len()];
    free[4..].iter_mut().for_each(|f| *f = true);
    p = lm(base, p, &free, &fit_s);
    // Stage 2: everything (K too when asked), the rational denominator when asked.
    // The rational model has many near-equivalent minima: start from the linear solution and
    // from Brown-5 (denominator 1), keep the better; it is then never worse than Brown-5.
    let starts = if opts.model == NearestModel::Rational8 {
        let mut b5 = p.clone();
        b5.extend([0.0; 3]);
        vec![rational_init(&p, &fit_s), b5]
    } else {
        vec![p]
    };
    let mut best: Option<(f64, Vec<f64>)> = None;
    for p0 in starts {
        let mut free = vec![opts.free_intrinsics; p0.len()];
        free[4..].iter_mut().for_each(|f| *f = true);
        let p1 = lm(opts.model, p0, &free, &fit_s);
        let c = residuals(opts.model, &p1, &fit_s).norm_squared();
        if c.is_finite() && best.as_ref().is_none_or(|(bc, _)| c < *bc) {
            best = Some((c, p1));
        }
    }
    let Some((_, p)) = best else {
        return Err(ExportError::Numerical(
            "the nearest-model fit diverged".into(),
        ));
    };
    if p.iter().any(|x| !x.is_finite()) {
        return Err(ExportError::Numerical(
            "the nearest-model fit diverged".into(),
        ));
    }
    // Evaluate on a denser grid (includes the four image corners).
    let (eval_s, skipped) = samples(&cam, size, 2 * nx - 1, 2 * ny - 1);
    let r = residuals(opts.model, &p, &eval_s);
    let mut max = 0.0f64;
    let mut sum = 0.0;
    for k in 0..eval_s.len() {
        let e2 = r[2 * k].powi(2) + r[2 * k + 1].powi(2);
        max = max.max(e2.sqrt());
        sum += e2;
    }
    Ok(BrownFit {
        model: opts.model,
        image_size: size,
        fx: p[0],
        fy: p[1],
        cx: p[2],
        cy: p[3],
        coeffs: p[4..].to_vec(),
        max_error_px: max,
        rms_error_px: (sum / eval_s.len().max(1) as f64).sqrt(),
        n_samples: eval_s.len(),
        n_skipped: skipped,
    })
}
