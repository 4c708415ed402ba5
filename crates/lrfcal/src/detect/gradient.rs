//! A model-free second opinion on every corner: the gradient-orthogonality refinement
//! (Forstner; OpenCV's `cornerSubPix`), and a per-view choice between it and the X-junction fit
//! of [`super::subpix`].
//!
//! Why: the X-junction model is the efficient estimator when its assumptions hold (a blurred
//! ideal junction, as the renderer draws: 0.013 px RMS there, against 0.05-0.06 px for
//! `cornerSubPix`), but on the real wide-angle views of `shared/data/giubilato-odd`, whose squares
//! are often 5-12 px wide, its 11 parameters on a 2.5 px disc are poorly determined and the
//! model (edge profile, sensor response) is only approximate: there the gradient method gives
//! lower residuals in 28 of 35 views. Neither is better everywhere, so each view keeps the set
//! whose corners lie closer to a smooth surface: a quartic polynomial from board coordinates to
//! pixels (perspective and lens distortion over one board are smooth; corner noise is not), its
//! residual normalised by the degrees of freedom ([`smooth_residual`]).
//!
//! The gradient refinement: at the corner `q` every image gradient `g(p)` in a window is
//! orthogonal to `p - q` (on an edge `g` is normal to it and `p - q` along it; in flat areas
//! `g = 0`), so `q = (sum w g g^T)^-1 sum w g g^T p`, iterated. Window half-width `0.4 x` the
//! distance to the nearest grid neighbour, clamped to 2..5 px (a wider one reaches the
//! neighbouring corners on small squares), nearly flat weights `exp(-d^2 / (3 h)^2)`; the image is
//! sampled bilinearly at the window's sub-pixel positions. A corner the method moves by more than
//! half its window, or near the laser spot (whose light pulls the gradients), keeps the fit's
//! position.

use super::imgops::Plane;

/// The gradient set replaces the fit only when its smooth-surface residual is this much lower.
const MARGIN: f64 = 0.8;
/// Below this smooth-surface residual (px) the fit is left alone without trying: the gradient
/// method's own sub-pixel-phase bias (0.01-0.05 px) could not beat it by the margin, and the
/// rendered views (0.01-0.02 px) skip the cost.
const FLOOR: f64 = 0.05;

/// The image around one corner as floats (the plane mixes three channels on every read).
struct Local {
    x0: i64,
    y0: i64,
    w: i64,
    h: i64,
    v: Vec<f64>,
}

impl Local {
    fn new(img: &Plane, c: [f64; 2], half: i64) -> Self {
        let (x0, y0) = (c[0].floor() as i64 - half, c[1].floor() as i64 - half);
        let (w, h) = (2 * half + 2, 2 * half + 2);
        let (iw, ih) = (img.w as i64, img.h as i64);
        // row by row, the clamped columns once (no division per pixel)
        let xs: Vec<usize> = (x0..x0 + w).map(|x| x.clamp(0, iw - 1) as usize).collect();
        let mut v = Vec::with_capacity((w * h) as usize);
        for y in y0..y0 + h {
            let y = y.clamp(0, ih - 1) as usize;
            v.extend(xs.iter().map(|&x| img.at(x, y) as f64));
        }
        Self { x0, y0, w, h, v }
    }

    /// `n x n` bilinear samples at `(x + i, y + j)` into `out` (row-major): every sample has the
    /// same sub-pixel phase, so the weights are computed once (what [`Local::at`] gives per
    /// sample, to rounding; clamped at the buffer's border the same way).
    fn patch(&self, x: f64, y: f64, n: usize, out: &mut [f64]) {
        let (xf, yf) = (x - self.x0 as f64, y - self.y0 as f64);
        let (xi, yi) = (xf.floor(), yf.floor());
        let (fx, fy) = (xf - xi, yf - yi);
        let (xi, yi) = (xi as i64, yi as i64);
        let w = self.w as usize;
        let inside = xi >= 0 && yi >= 0 && xi + (n as i64) < self.w && yi + (n as i64) < self.h;
        if !inside {
            for (k, v) in out.iter_mut().enumerate().take(n * n) {
                *v = self.at(x + (k % n) as f64, y + (k / n) as f64);
            }
            return;
        }
        let (w00, w01, w10, w11) = (
            (1.0 - fx) * (1.0 - fy),
            fx * (1.0 - fy),
            (1.0 - fx) * fy,
            fx * fy,
        );
        for j in 0..n {
            let row = (yi as usize + j) * w + xi as usize;
            let (a, b) = (&self.v[row..row + n + 1], &self.v[row + w..row + w + n + 1]);
            for (i, o) in out[j * n..(j + 1) * n].iter_mut().enumerate() {
                *o = w00 * a[i] + w01 * a[i + 1] + w10 * b[i] + w11 * b[i + 1];
            }
        }
    }

    /// Bilinear sample (clamped at the buffer's border).
    fn at(&self, x: f64, y: f64) -> f64 {
        let (xf, yf) = (x - self.x0 as f64, y - self.y0 as f64);
        let (xi, yi) = (xf.floor(), yf.floor());
        let (fx, fy) = (xf - xi, yf - yi);
        let (xi, yi) = (
            (xi as i64).clamp(0, self.w - 2),
            (yi as i64).clamp(0, self.h - 2),
        );
        let k = (yi * self.w + xi) as usize;
        let w = self.w as usize;
        let top = self.v[k] * (1.0 - fx) + self.v[k + 1] * fx;
        let bot = self.v[k + w] * (1.0 - fx) + self.v[k + w + 1] * fx;
        top * (1.0 - fy) + bot * fy
    }
}

/// Gradient-orthogonality refinement from `init` with window half-width `hw` px. `None` when
/// the structure tensor is singular (no corner), the result is not finite, or it wanders more
/// than the window's half-width.
pub fn refine_gradient(img: &Plane, init: [f64; 2], hw: f64) -> Option<[f64; 2]> {
    let r = hw.ceil() as i64;
    let s2 = (3.0 * hw).powi(2);
    let n = (2 * r + 3) as usize;
    let local = Local::new(img, init, 2 * r + 3);
    // the Gaussian weight `exp(-(dx^2 + dy^2) / s2)` as the product of its two factors: 2r + 1
    // exponentials per corner instead of (2r + 1)^2 (the same weights to rounding)
    let g: Vec<f64> = (-r..=r).map(|d| (-((d * d) as f64) / s2).exp()).collect();
    let wts: Vec<f64> = (0..(2 * r + 1).pow(2))
        .map(|k| g[(k % (2 * r + 1)) as usize] * g[(k / (2 * r + 1)) as usize])
        .collect();
    let mut patch = vec![0.0f64; n * n];
    let (mut qx, mut qy) = (init[0], init[1]);
    for _ in 0..20 {
        // patch of (2r + 3)^2 samples around q: gradients by central differences inside
        local.patch(qx - (r + 1) as f64, qy - (r + 1) as f64, n, &mut patch);
        let mut t = StructureTensor::default();
        for dy in -r..=r {
            for dx in -r..=r {
                let (i, j) = ((dx + r + 1) as usize, (dy + r + 1) as usize);
                let gx = 0.5 * (patch[j * n + i + 1] - patch[j * n + i - 1]);
                let gy = 0.5 * (patch[(j + 1) * n + i] - patch[(j - 1) * n + i]);
                let w = wts[((dy + r) * (2 * r + 1) + dx + r) as usize];
                // positions relative to q: the solve gives the step
                t.add(w * gx * gx, w * gx * gy, w * gy * gy, dx as f64, dy as f64);
            }
        }
        let [sx, sy] = t.solve(1e-12)?;
        qx += sx;
        qy += sy;
        if !(qx.is_finite() && qy.is_finite()) || (qx - init[0]).hypot(qy - init[1]) > hw {
            return None;
        }
        // 0.005 px: a tenth of the method's own bias on sharp edges
        if sx.hypot(sy) < 5e-3 {
            break;
        }
    }
    Some([qx, qy])
}

/// RMS residual (px, normalised by the degrees of freedom) of a quartic polynomial from board
/// coordinates `(column, row)` to pixels, fitted to the corners of one view. `None` with fewer
/// than 24 corners (a quartic has 15 terms).
pub fn smooth_residual(corners: &[Option<[f64; 2]>], cols: usize) -> Option<f64> {
    Smooth::new(corners, cols)?.residual(corners)
}

/// The quartic fit of [`smooth_residual`] for one pattern of present corners: the left singular
/// vectors of its design matrix (singular values above 1e-12, as `SVD::solve` keeps them), so
/// that both corner sets of [`polish`] (the same corners present) are measured with one SVD.
struct Smooth {
    idx: Vec<usize>,
    /// Orthonormal basis (`n x rank`) of the design matrix's column space.
    u: nalgebra::DMatrix<f64>,
    dof: f64,
}

impl Smooth {
    fn new(corners: &[Option<[f64; 2]>], cols: usize) -> Option<Self> {
        use nalgebra::DMatrix;
        const TERMS: [(i32, i32); 15] = [
            (0, 0),
            (1, 0),
            (0, 1),
            (2, 0),
            (1, 1),
            (0, 2),
            (3, 0),
            (2, 1),
            (1, 2),
            (0, 3),
            (4, 0),
            (3, 1),
            (2, 2),
            (1, 3),
            (0, 4),
        ];
        let idx: Vec<usize> = (0..corners.len())
            .filter(|&j| corners[j].is_some())
            .collect();
        if idx.len() < 24 || cols == 0 {
            return None;
        }
        let (mu, mv) = idx.iter().fold((0.0, 0.0), |a, &j| {
            (a.0 + (j % cols) as f64, a.1 + (j / cols) as f64)
        });
        let (mu, mv) = (mu / idx.len() as f64, mv / idx.len() as f64);
        let a = DMatrix::from_fn(idx.len(), TERMS.len(), |r, k| {
            let j = idx[r];
            let (u, v) = (
                ((j % cols) as f64 - mu) / 4.0,
                ((j / cols) as f64 - mv) / 4.0,
            );
            u.powi(TERMS[k].0) * v.powi(TERMS[k].1)
        });
        let svd = a.svd(true, false);
        let u_all = svd.u?;
        let keep: Vec<usize> = (0..svd.singular_values.len())
            .filter(|&k| svd.singular_values[k] > 1e-12)
            .collect();
        let u = DMatrix::from_fn(idx.len(), keep.len(), |r, c| u_all[(r, keep[c])]);
        let dof = (idx.len() - TERMS.len()) as f64;
        Some(Self { idx, u, dof })
    }

    /// Whether `corners` has the same corners present as the set this fit was made for.
    fn fits(&self, corners: &[Option<[f64; 2]>]) -> bool {
        corners.iter().filter(|c| c.is_some()).count() == self.idx.len()
            && self
                .idx
                .iter()
                .all(|&j| corners.get(j).is_some_and(|c| c.is_some()))
    }

    /// The residual of `corners` (the pattern of [`Smooth::fits`]): `|y - U U^T y|`, x and y.
    fn residual(&self, corners: &[Option<[f64; 2]>]) -> Option<f64> {
        use nalgebra::DVector;
        let mut ss = 0.0;
        for d in 0..2 {
            let y = DVector::from_fn(self.idx.len(), |r, _| {
                corners[self.idx[r]].map_or(0.0, |c| c[d])
            });
            let proj = &self.u * (self.u.transpose() * &y);
            ss += (y - proj).norm_squared();
        }
        ss.is_finite().then(|| (ss / self.dof).sqrt())
    }
}

/// Replace the corners of one view by their gradient refinement when that set lies closer to a
/// smooth surface ([`smooth_residual`]). `avoid`: a disc `(centre, radius)` (the laser spot)
/// whose corners keep the fit's position. Returns whether the gradient set was taken.
pub fn polish(
    img: &Plane,
    corners: &mut [Option<[f64; 2]>],
    cols: usize,
    avoid: Option<([f64; 2], f64)>,
) -> bool {
    let nearest = |j: usize, c: [f64; 2]| -> Option<f64> {
        let mut best: Option<f64> = None;
        let cand = [
            (!j.is_multiple_of(cols)).then(|| j - 1),
            (j % cols + 1 < cols).then_some(j + 1),
            j.checked_sub(cols),
            Some(j + cols),
        ];
        for k in cand.into_iter().flatten() {
            if let Some(Some(q)) = corners.get(k) {
                let d = (q[0] - c[0]).hypot(q[1] - c[1]);
                best = Some(best.map_or(d, |b: f64| b.min(d)));
            }
        }
        best
    };
    let Some(fit) = Smooth::new(corners, cols) else {
        return false;
    };
    let Some(a) = fit.residual(corners) else {
        return false;
    };
    if a < FLOOR {
        return false;
    }
    let alt: Vec<Option<[f64; 2]>> = (0..corners.len())
        .map(|j| {
            let c = corners[j]?;
            let hw = (0.4 * nearest(j, c)?).clamp(2.0, 5.0);
            if let Some((s, r)) = avoid {
                if (c[0] - s[0]).hypot(c[1] - s[1]) < r + hw + 1.0 {
                    return Some(c);
                }
            }
            match refine_gradient(img, c, hw) {
                Some(q) if (q[0] - c[0]).hypot(q[1] - c[1]) <= 0.5 * hw => Some(q),
                _ => Some(c),
            }
        })
        .collect();
    let b = if fit.fits(&alt) {
        fit.residual(&alt)
    } else {
        smooth_residual(&alt, cols)
    };
    match b {
        Some(b) if b < MARGIN * a => {
            corners.copy_from_slice(&alt);
            true
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A blurred ideal X-junction at a sub-pixel position, rotated: the gradient refinement finds
    /// its centre to a few hundredths of a pixel. (Not exactly: bilinear sampling at a sub-pixel
    /// centre breaks the junction's point symmetry, a bias of 0.01-0.05 px on sharp synthetic edges
    /// that depends on the sub-pixel phase; that is why the X-junction fit is kept where its
    /// corners are smoother.)
    #[test]
    fn gradient_refinement_finds_a_blurred_junction() {
        let (w, h) = (40usize, 40usize);
        let (cx, cy, th) = (19.37f64, 20.81f64, 0.3f64);
        let (c, s) = (th.cos(), th.sin());
        let rgb = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
            let (x, y) = (x as f64 - cx, y as f64 - cy);
            let (u, v) = (c * x + s * y, -s * x + c * y);
            let g = (128.0 + 100.0 * (u / 0.8).tanh() * (v / 0.8).tanh()).round() as u8;
            image::Rgb([g, g, g])
        });
        let img = Plane::from_rgb(&rgb, [1.0 / 3.0; 3]);
        let q = refine_gradient(&img, [cx + 0.8, cy - 0.6], 4.0).unwrap();
        assert!((q[0] - cx).hypot(q[1] - cy) < 0.05, "{q:?} vs ({cx}, {cy})");
    }

    /// The local buffer holds the image clamped at its border (inside, at a corner and across
    /// the edges).
    #[test]
    fn local_buffer_clamps_at_the_border() {
        let rgb = image::RgbImage::from_fn(20, 15, |x, y| {
            let g = ((x * 13 + y * 29) % 251) as u8;
            image::Rgb([g, g, g])
        });
        let img = Plane::from_rgb(&rgb, [1.0, 0.0, 0.0]);
        for c in [[10.2, 7.6], [0.4, 0.3], [19.5, 14.2], [3.0, 12.9]] {
            let l = Local::new(&img, c, 6);
            assert_eq!(l.v.len(), (l.w * l.h) as usize);
            for k in 0..l.w * l.h {
                let (x, y) = ((l.x0 + k % l.w).clamp(0, 19), (l.y0 + k / l.w).clamp(0, 14));
                assert_eq!(
                    l.v[k as usize],
                    img.at(x as usize, y as usize) as f64,
                    "{c:?} {k}"
                );
            }
        }
    }

    /// The shared-weight patch sampling gives what per-sample bilinear sampling gives.
    #[test]
    fn patch_matches_per_sample_bilinear() {
        let rgb = image::RgbImage::from_fn(30, 30, |x, y| {
            let g = ((x * 37 + y * 11) % 251) as u8;
            image::Rgb([g, g, g])
        });
        let img = Plane::from_rgb(&rgb, [1.0, 0.0, 0.0]);
        for c in [[15.3, 14.7], [2.2, 3.9], [27.6, 1.1]] {
            let local = Local::new(&img, c, 6);
            let n = 7;
            let mut out = vec![0.0; n * n];
            let (x, y) = (c[0] - 3.4, c[1] - 2.6);
            local.patch(x, y, n, &mut out);
            for (k, v) in out.iter().enumerate() {
                let e = local.at(x + (k % n) as f64, y + (k / n) as f64);
                assert!((v - e).abs() < 1e-9, "{c:?} sample {k}: {v} vs {e}");
            }
        }
    }

    /// The smooth-surface residual is ~0 for a projectively mapped grid and grows with noise.
    #[test]
    fn smooth_residual_measures_corner_noise() {
        let (cols, rows) = (8usize, 6usize);
        let map = |u: f64, v: f64| {
            let d = 1.0 + 0.01 * u + 0.02 * v;
            [
                (100.0 + 30.0 * u + 3.0 * v) / d,
                (80.0 + 2.0 * u + 28.0 * v) / d,
            ]
        };
        let clean: Vec<Option<[f64; 2]>> = (0..cols * rows)
            .map(|j| Some(map((j % cols) as f64, (j / cols) as f64)))
            .collect();
        let r0 = smooth_residual(&clean, cols).unwrap();
        let noisy: Vec<Option<[f64; 2]>> = clean
            .iter()
            .enumerate()
            .map(|(j, c)| c.map(|c| [c[0] + 0.3 * ((j * 7 % 5) as f64 - 2.0) / 1.4, c[1]]))
            .collect();
        let r1 = smooth_residual(&noisy, cols).unwrap();
        assert!(r0 < 0.01, "{r0}");
        assert!(r1 > 0.15 && r1 < 0.5, "{r1}");
    }
}

/// Sums of the gradient structure tensor `sum g g^T` and of its position moments `sum g g^T p`
/// over a window (Forstner's operator, OpenCV's cornerSubPix step): the offset it solves for is
/// where the lines through the window's gradients meet best (`sum g g^T (p - q) = 0`).
#[derive(Clone, Copy, Default)]
pub(crate) struct StructureTensor {
    a11: f64,
    a12: f64,
    a22: f64,
    b1: f64,
    b2: f64,
}

impl StructureTensor {
    /// Adds one pixel's (weighted) gradient products at window position `(px, py)`.
    #[inline(always)]
    pub(crate) fn add(&mut self, gxx: f64, gxy: f64, gyy: f64, px: f64, py: f64) {
        self.a11 += gxx;
        self.a12 += gxy;
        self.a22 += gyy;
        self.b1 += gxx * px + gxy * py;
        self.b2 += gxy * px + gyy * py;
    }

    /// The tensor's trace `sum |g|^2`.
    #[inline(always)]
    pub(crate) fn trace(&self) -> f64 {
        self.a11 + self.a22
    }

    /// The offset `q` solving `A q = b`; `None` unless the determinant exceeds `rel` times the
    /// squared trace (a straight edge or a flat window has no meeting point; NaN fails too).
    #[inline(always)]
    pub(crate) fn solve(&self, rel: f64) -> Option<[f64; 2]> {
        let (a11, a12, a22, b1, b2) = (self.a11, self.a12, self.a22, self.b1, self.b2);
        let det = a11 * a22 - a12 * a12;
        if det.partial_cmp(&(rel * self.trace().powi(2))) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        Some([(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det])
    }
}
