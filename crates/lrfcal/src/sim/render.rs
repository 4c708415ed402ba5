//! Image renderer: a checkerboard seen through the rig's camera (division model), with a white
//! margin, a textured background, optional blur, vignetting, sensor noise and the laser spot.
//!
//! Geometry: the board has `(cols + 1) x (rows + 1)` squares spanning
//! `x in [-sq, cols sq]`, `y in [-sq, rows sq]` (board frame, mm), so inner corner `(c, r)` is at
//! `(c sq, r sq)`. The square diagonally outside corner 0 is black (square `(i, j)` is black
//! when `i + j` is even, `i = floor(x / sq) + 1`), and a white margin one square wide surrounds
//! the checker. Beyond it the (textured) background.
//!
//! Every pixel corner of the image is traced through the camera (`Camera::ray`, closed-form
//! division undistortion) onto the board plane; within a pixel the board coordinates are
//! interpolated bilinearly from its four corners. Pixels whose footprint crosses a checker edge,
//! the board outline or the spot are supersampled `n x n`; each subsample additionally integrates
//! the interior checker edges analytically across its own footprint (a linear coverage ramp), so
//! edge positions are unbiased far below 0.005 px. Radiance is linear in [0, 1]:
//! `albedo * (ambient + spot(x))` per channel, then blur, vignetting, gain to 8 bits, noise.

/// Renders that vary the lighting, the spot and the sensor (detector stress tests).
pub mod variation;

use crate::camera::Distortion;
use crate::geometry::Pose;
use crate::io::{write_atomic, IoError};
use crate::obs::Board;
use crate::sim::{Noise, Rig, Truth};
use nalgebra::{Vector2, Vector3};
use rand::{RngCore, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The laser spot's look.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpotStyle {
    /// Gaussian sigma on the board plane, mm.
    pub sigma_mm: f64,
    /// Peak radiance added to the red channel, relative to the ambient light (1.0 = as bright
    /// as the ambient light again; > ~0.3 saturates on white squares).
    pub peak: f64,
    /// Fraction of the spot that bleeds into the green and blue channels.
    pub bleed: [f64; 2],
}

impl Default for SpotStyle {
    fn default() -> Self {
        Self {
            sigma_mm: 1.5,
            peak: 0.8,
            bleed: [0.12, 0.06],
        }
    }
}

/// Rendering options. `Default`: 0.6 px blur, 30 % vignetting, noise sigma 2 levels, spot
/// visible, 8x8 supersampling.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RenderOptions {
    /// Gaussian blur sigma in pixels (0: none).
    pub blur_px: f64,
    /// Sensor noise sigma in 8-bit levels (0: none).
    pub noise_sigma: f64,
    /// Relative darkening at the image corners (0: none), quadratic in the radius.
    pub vignetting: f64,
    /// The spot; `None`: invisible beam.
    pub spot: Option<SpotStyle>,
    /// Supersampling per axis for edge pixels.
    pub supersample: usize,
    /// Albedo of the white and the black squares.
    pub albedo: [f64; 2],
    /// Ambient light per channel.
    pub ambient: [f64; 3],
    /// Seed of the sensor noise.
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            blur_px: 0.6,
            noise_sigma: 2.0,
            vignetting: 0.3,
            spot: Some(SpotStyle::default()),
            supersample: 8,
            albedo: [0.85, 0.08],
            ambient: [0.95, 0.95, 0.95],
            seed: 0,
        }
    }
}

impl RenderOptions {
    /// No blur, no noise, no vignetting (for accuracy tests).
    pub fn clean() -> Self {
        Self {
            blur_px: 0.0,
            noise_sigma: 0.0,
            vignetting: 0.0,
            ..Self::default()
        }
    }
}

/// True (noise-free) distorted pixels of the inner corners, row-major.
pub fn corner_truth(rig: &Rig, pose: &Pose) -> Vec<Option<[f64; 2]>> {
    (0..rig.board.len())
        .map(|i| {
            rig.camera
                .project(&pose.apply(&rig.board.point(i)))
                .map(|p| [p.x, p.y])
        })
        .collect()
}

/// Board-plane coordinates (mm) of a distorted pixel, `None` if the ray misses the plane.
fn board_xy(
    rig: &Rig,
    pose: &Pose,
    inv: &Pose,
    n: &Vector3<f64>,
    u: f64,
    v: f64,
) -> Option<[f64; 2]> {
    let ray = rig.camera.ray(&Vector2::new(u, v))?;
    let den = n.dot(&ray);
    if den.abs() < 1e-12 {
        return None;
    }
    let s = n.dot(&pose.t) / den;
    if s <= 0.0 {
        return None;
    }
    let b = inv.apply(&(ray * s));
    Some([b.x, b.y])
}

/// Smooth background texture (no corners), value in about [0.25, 0.65]. Rendered through
/// [`BackgroundTables`]; this is the definition they are tested against.
#[cfg(test)]
fn background(u: f64, v: f64) -> f64 {
    0.45 + 0.08 * (0.013 * u + 0.9 * (0.007 * v).sin()).sin()
        + 0.06 * (0.021 * v - 0.4 * (0.011 * u).cos()).sin()
        + 0.04 * (0.004 * (u + v)).cos()
}

/// `x.floor()` without the libm call (`f64::floor` is one on baseline x86-64, and the albedo
/// needs three per subsample); exact for |x| < 2^52.
#[inline]
fn floor_fast(x: f64) -> f64 {
    let i = x as i64 as f64;
    if i > x {
        i - 1.0
    } else {
        i
    }
}

/// [`background`] from per-column and per-row tables (angle-sum identities): five `sin`/`cos`
/// per pixel were half of the rendering time.
struct BackgroundTables {
    /// per column: sin, cos of 0.013 u; sin, cos of 0.4 cos(0.011 u); sin, cos of 0.004 u
    col: Vec<[f64; 6]>,
    /// per row: sin, cos of 0.9 sin(0.007 v); sin, cos of 0.021 v; sin, cos of 0.004 v
    row: Vec<[f64; 6]>,
}

impl BackgroundTables {
    fn new(w: usize, h: usize) -> Self {
        let sc = |a: f64| a.sin_cos();
        let col = (0..w)
            .map(|u| {
                let u = u as f64;
                let (a, b, c) = (sc(0.013 * u), sc(0.4 * (0.011 * u).cos()), sc(0.004 * u));
                [a.0, a.1, b.0, b.1, c.0, c.1]
            })
            .collect();
        let row = (0..h)
            .map(|v| {
                let v = v as f64;
                let (a, b, c) = (sc(0.9 * (0.007 * v).sin()), sc(0.021 * v), sc(0.004 * v));
                [a.0, a.1, b.0, b.1, c.0, c.1]
            })
            .collect();
        Self { col, row }
    }

    #[inline]
    fn at(&self, u: usize, v: usize) -> f64 {
        let (c, r) = (&self.col[u], &self.row[v]);
        // sin(x + y) = sx cy + cx sy, sin(x - y) = sx cy - cx sy, cos(x + y) = cx cy - sx sy
        0.45 + 0.08 * (c[0] * r[1] + c[1] * r[0])
            + 0.06 * (r[2] * c[3] - r[3] * c[2])
            + 0.04 * (c[5] * r[5] - c[4] * r[4])
    }
}

struct Scene<'a> {
    board: &'a Board,
    white: f64,
    black: f64,
    /// spot centre on the board (mm), style
    spot: Option<([f64; 2], SpotStyle)>,
}

impl Scene<'_> {
    /// Albedo at board point (x, y) with interior checker edges integrated over a box of half
    /// widths (hx, hy) mm; `None` outside the board (background).
    #[inline]
    fn albedo(&self, x: f64, y: f64, hx: f64, hy: f64) -> Option<f64> {
        let sq = self.board.square_mm;
        let (xs, ys) = (x / sq, y / sq);
        let (c, r) = (self.board.cols as f64, self.board.rows as f64);
        if xs < -2.0 || ys < -2.0 || xs > c + 1.0 || ys > r + 1.0 {
            return None;
        }
        if xs < -1.0 || ys < -1.0 || xs > c || ys > r {
            return Some(self.white);
        }
        // smooth parity along x: nearest line k, ramp across it
        let par = |t: f64, h: f64, lo: f64, hi: f64| -> f64 {
            let k = floor_fast(t + 0.5);
            let sign_right = if (k as i64).rem_euclid(2) == 0 {
                1.0
            } else {
                -1.0
            };
            if k <= lo || k >= hi {
                // checker outline: hard
                let f = floor_fast(t);
                return if (f as i64).rem_euclid(2) == 0 {
                    1.0
                } else {
                    -1.0
                };
            }
            let d = (t - k) * sq;
            sign_right * (d / h.max(1e-12)).clamp(-1.0, 1.0)
        };
        let sx = par(xs, hx, -1.0, c);
        let sy = par(ys, hy, -1.0, r);
        // black when parity product is +1
        let wf = 0.5 - 0.5 * sx * sy;
        Some(self.black + (self.white - self.black) * wf)
    }

    #[inline]
    fn spot(&self, x: f64, y: f64) -> f64 {
        match &self.spot {
            Some((c, s)) => {
                let d2 = (x - c[0]).powi(2) + (y - c[1]).powi(2);
                (-0.5 * d2 / (s.sigma_mm * s.sigma_mm)).exp()
            }
            None => 0.0,
        }
    }

    /// Does the footprint bbox need supersampling?
    fn needs_ss(&self, bb: [f64; 4]) -> bool {
        let sq = self.board.square_mm;
        let (c, r) = (self.board.cols as f64, self.board.rows as f64);
        let [x0, y0, x1, y1] = bb;
        if x1 < -2.0 * sq || y1 < -2.0 * sq || x0 > (c + 1.0) * sq || y0 > (r + 1.0) * sq {
            return false; // background only
        }
        let crosses = |a: f64, b: f64| floor_fast(a / sq) != floor_fast(b / sq);
        let inside_checker = x1 >= -sq && y1 >= -sq && x0 <= c * sq && y0 <= r * sq;
        let outline =
            |a: f64, b: f64, lo: f64, hi: f64| (a <= lo && b >= lo) || (a <= hi && b >= hi);
        if inside_checker && (crosses(x0, x1) || crosses(y0, y1)) {
            return true;
        }
        if outline(x0, x1, -2.0 * sq, (c + 1.0) * sq) || outline(y0, y1, -2.0 * sq, (r + 1.0) * sq)
        {
            return true;
        }
        if let Some((p, s)) = &self.spot {
            let m = 6.0 * s.sigma_mm;
            if x1 >= p[0] - m && x0 <= p[0] + m && y1 >= p[1] - m && y0 <= p[1] + m {
                return true;
            }
        }
        false
    }
}

/// Render one view: the board at `pose`, the spot at camera-frame point `spot` (ignored when
/// `opts.spot` is `None` or the point is not on the board plane).
pub fn render(
    rig: &Rig,
    pose: &Pose,
    spot: Option<Vector3<f64>>,
    opts: &RenderOptions,
) -> image::RgbImage {
    let [w, h] = rig.image_size;
    let (w, h) = (w as usize, h as usize);
    let inv = pose.inverse();
    let (n, _) = pose.plane();
    let spot_board = match (opts.spot, spot) {
        (Some(style), Some(p)) => {
            let b = inv.apply(&p);
            Some(([b.x, b.y], style))
        }
        _ => None,
    };
    let scene = Scene {
        board: &rig.board,
        white: opts.albedo[0],
        black: opts.albedo[1],
        spot: spot_board,
    };

    // board coordinates of the pixel-corner lattice (w+1) x (h+1); pixel (u, v) spans
    // [u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]
    let mut lat = vec![[f64::NAN; 2]; (w + 1) * (h + 1)];
    match &rig.camera.distortion {
        Distortion::Division(dm) => {
            // closed form: undistort (eq. 2), then the plane-to-ray homography
            // [r1 r2 t]^-1 on the normalised ray (one inverse for the whole image instead of a
            // ray-plane intersection per point); z of the homogeneous result = 1 / depth, so
            // it must be > 0 (in front of the camera)
            let r = &pose.r;
            let m = nalgebra::Matrix3::from_columns(&[
                r.column(0).into_owned(),
                r.column(1).into_owned(),
                pose.t,
            ]);
            let minv = m.try_inverse().unwrap_or_else(nalgebra::Matrix3::zeros);
            let k = &rig.camera.intrinsics;
            let (cx, cy) = (dm.center[0], dm.center[1]);
            lat.par_chunks_mut(w + 1).enumerate().for_each(|(j, row)| {
                let yd = j as f64 - 0.5 - cy;
                for (i, o) in row.iter_mut().enumerate() {
                    let xd = i as f64 - 0.5 - cx;
                    let f = dm.factor(xd * xd + yd * yd);
                    if f <= 1e-9 {
                        continue;
                    }
                    let (xu, yu) = (cx + xd / f, cy + yd / f);
                    let ny = (yu - k.v0) / k.fv;
                    let nx = (xu - k.u0 - k.skew * ny) / k.fu;
                    let b = minv * Vector3::new(nx, ny, 1.0);
                    if b.z > 1e-12 {
                        *o = [b.x / b.z, b.y / b.z];
                    }
                }
            });
        }
        _ => lat.par_chunks_mut(w + 1).enumerate().for_each(|(j, row)| {
            for (i, o) in row.iter_mut().enumerate() {
                if let Some(b) = board_xy(rig, pose, &inv, &n, i as f64 - 0.5, j as f64 - 0.5) {
                    *o = b;
                }
            }
        }),
    }
    let lat_at = |k: usize| {
        let p = lat[k];
        (!p[0].is_nan()).then_some(p)
    };
    let bgt = BackgroundTables::new(w, h);

    let ss = opts.supersample.max(1);
    let amb = opts.ambient;
    let spot_rgb = opts
        .spot
        .map(|s| [s.peak, s.peak * s.bleed[0], s.peak * s.bleed[1]])
        .unwrap_or([0.0; 3]);
    // linear radiance, 3 channels
    let mut rad = vec![0f32; w * h * 3];
    rad.par_chunks_mut(w * 3).enumerate().for_each(|(v, row)| {
        for u in 0..w {
            let q = [
                lat_at(v * (w + 1) + u),
                lat_at(v * (w + 1) + u + 1),
                lat_at((v + 1) * (w + 1) + u),
                lat_at((v + 1) * (w + 1) + u + 1),
            ];
            let bg = || {
                let bgv = bgt.at(u, v);
                [bgv * amb[0], bgv * amb[1] * 0.97, bgv * amb[2] * 0.92]
            };
            let px = match q {
                [Some(a), Some(b), Some(c), Some(d)] => {
                    let bb = [
                        a[0].min(b[0]).min(c[0]).min(d[0]),
                        a[1].min(b[1]).min(c[1]).min(d[1]),
                        a[0].max(b[0]).max(c[0]).max(d[0]),
                        a[1].max(b[1]).max(c[1]).max(d[1]),
                    ];
                    if scene.needs_ss(bb) {
                        // Jacobian d(board)/d(pixel), footprint half widths of a subsample
                        let jx = [
                            0.5 * (b[0] - a[0] + d[0] - c[0]),
                            0.5 * (b[1] - a[1] + d[1] - c[1]),
                        ];
                        let jy = [
                            0.5 * (c[0] - a[0] + d[0] - b[0]),
                            0.5 * (c[1] - a[1] + d[1] - b[1]),
                        ];
                        let hx = 0.5 * (jx[0].abs() + jy[0].abs()) / ss as f64;
                        let hy = 0.5 * (jx[1].abs() + jy[1].abs()) / ss as f64;
                        let mut acc = [0.0f64; 3];
                        for sj in 0..ss {
                            let fy = (sj as f64 + 0.5) / ss as f64;
                            for si in 0..ss {
                                let fx = (si as f64 + 0.5) / ss as f64;
                                let x = (1.0 - fy) * ((1.0 - fx) * a[0] + fx * b[0])
                                    + fy * ((1.0 - fx) * c[0] + fx * d[0]);
                                let y = (1.0 - fy) * ((1.0 - fx) * a[1] + fx * b[1])
                                    + fy * ((1.0 - fx) * c[1] + fx * d[1]);
                                match scene.albedo(x, y, hx, hy) {
                                    Some(al) => {
                                        let g = scene.spot(x, y);
                                        for k in 0..3 {
                                            acc[k] += al * (amb[k] + spot_rgb[k] * g);
                                        }
                                    }
                                    None => {
                                        let bg = bg();
                                        for k in 0..3 {
                                            acc[k] += bg[k];
                                        }
                                    }
                                }
                            }
                        }
                        let s = 1.0 / (ss * ss) as f64;
                        [acc[0] * s, acc[1] * s, acc[2] * s]
                    } else {
                        let x = 0.25 * (a[0] + b[0] + c[0] + d[0]);
                        let y = 0.25 * (a[1] + b[1] + c[1] + d[1]);
                        match scene.albedo(x, y, 1e-9, 1e-9) {
                            Some(al) => {
                                let g = scene.spot(x, y);
                                [0, 1, 2].map(|k| al * (amb[k] + spot_rgb[k] * g))
                            }
                            None => bg(),
                        }
                    }
                }
                _ => bg(),
            };
            for k in 0..3 {
                row[3 * u + k] = px[k] as f32;
            }
        }
    });

    if opts.blur_px > 0.0 {
        gaussian_blur_rgb(&mut rad, w, h, opts.blur_px);
    }

    let (cx, cy) = (0.5 * (w as f64 - 1.0), 0.5 * (h as f64 - 1.0));
    let r2max = cx * cx + cy * cy;
    let vig = opts.vignetting;
    let sigma = opts.noise_sigma as f32;
    let mut out = vec![0u8; w * h * 3];
    out.par_chunks_mut(w * 3).enumerate().for_each(|(v, row)| {
        let mut rng =
            Pcg64::seed_from_u64(opts.seed ^ (v as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let dy = v as f64 - cy;
        for u in 0..w {
            let dx = u as f64 - cx;
            let gain = (255.0 * (1.0 - vig * (dx * dx + dy * dy) / r2max)) as f32;
            for k in 0..3 {
                let mut val = rad[(v * w + u) * 3 + k] * gain;
                if sigma > 0.0 {
                    val += sigma * gauss_approx(&mut rng);
                }
                // round half up; `as` saturates (f32::round is a libm call on baseline x86-64)
                row[3 * u + k] = (val + 0.5).max(0.0) as u8;
            }
        }
    });
    image::RgbImage::from_raw(w as u32, h as u32, out)
        .unwrap_or_else(|| image::RgbImage::new(w as u32, h as u32))
}

/// Standard normal deviate, Irwin-Hall approximation (sum of 4 uniforms), fast and deterministic.
#[inline]
fn gauss_approx(rng: &mut Pcg64) -> f32 {
    let x = rng.next_u64();
    let s: u32 = (0..4).map(|i| ((x >> (16 * i)) & 0xffff) as u32).sum();
    // mean 4 * 32767.5, variance 4 * (65536^2 - 1) / 12
    ((s as f32) - 131_070.0) / 37_837.2
}

/// In-place separable Gaussian blur of an interleaved RGB float image (edges clamped).
pub fn gaussian_blur_rgb(img: &mut [f32], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as usize;
    let mut k: Vec<f32> = (0..=2 * r)
        .map(|i| (-0.5 * ((i as f64 - r as f64) / sigma).powi(2)).exp() as f32)
        .collect();
    let s: f32 = k.iter().sum();
    k.iter_mut().for_each(|x| *x /= s);
    let mut tmp = vec![0f32; img.len()];
    // horizontal: on a copy of the row padded by r clamped pixels each side, tap by tap over the
    // whole row (contiguous, vectorised; same summation order as per pixel)
    tmp.par_chunks_mut(w * 3)
        .zip(img.par_chunks(w * 3))
        .for_each(|(o, i)| {
            let mut pad = Vec::with_capacity((w + 2 * r) * 3);
            for uu in 0..w + 2 * r {
                let u = uu.saturating_sub(r).min(w - 1);
                pad.extend_from_slice(&i[3 * u..3 * u + 3]);
            }
            o.iter_mut().for_each(|x| *x = 0.0);
            for (t, kv) in k.iter().enumerate() {
                for (a, b) in o.iter_mut().zip(&pad[3 * t..3 * t + 3 * w]) {
                    *a += kv * b;
                }
            }
        });
    // vertical
    let tmp = &tmp;
    img.par_chunks_mut(w * 3).enumerate().for_each(|(v, o)| {
        for x in o.iter_mut() {
            *x = 0.0;
        }
        for (t, kv) in k.iter().enumerate() {
            let vv = (v + t).saturating_sub(r).min(h - 1);
            let src = &tmp[vv * w * 3..(vv + 1) * w * 3];
            for (a, b) in o.iter_mut().zip(src) {
                *a += kv * b;
            }
        }
    });
}

/// Options of [`render_dataset`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DatasetOptions {
    /// How each image is rendered.
    pub render: RenderOptions,
    /// Range noise sigma (mm) of the readings written to ranges.csv.
    pub range_noise_mm: f64,
}

/// Render a complete dataset folder `dir` (board.toml, ranges.csv, images/NNNN.png, truth.json)
/// of `n_views` views of `rig`, poses and ranges from [`Rig::simulate`] with `seed`. The spot is
/// drawn unless `opts.render.spot` is `None`. Returns the truth.
pub fn render_dataset(
    rig: &Rig,
    n_views: usize,
    opts: &DatasetOptions,
    seed: u64,
    dir: &Path,
) -> Result<Truth, IoError> {
    let invisible = opts.render.spot.is_none();
    let (obs, truth) = rig
        .simulate(
            n_views,
            Noise::new(0.0, 0.0, opts.range_noise_mm),
            seed,
            invisible,
        )
        .ok_or_else(|| IoError::Empty {
            path: dir.to_path_buf(),
            msg: "the rig admits no board pose (simulate failed)".into(),
        })?;
    let img_dir = dir.join("images");
    std::fs::create_dir_all(&img_dir).map_err(|e| IoError::io(&img_dir, e))?;
    let b = &rig.board;
    write_atomic(
        dir.join("board.toml"),
        format!(
            "# rendered by lrfcal; inner corners\ncols = {}\nrows = {}\nsquare_mm = {}\n",
            b.cols, b.rows, b.square_mm
        )
        .as_bytes(),
    )?;
    let mut csv = String::from("image,range_mm\n");
    for v in &obs.views {
        match v.range_mm {
            Some(r) => csv.push_str(&format!("{}.png,{r:.3}\n", v.name)),
            None => csv.push_str(&format!("{}.png,\n", v.name)),
        }
    }
    write_atomic(dir.join("ranges.csv"), csv.as_bytes())?;
    (0..obs.views.len())
        .into_par_iter()
        .try_for_each(|k| -> Result<(), IoError> {
            let pose: Pose = (&truth.poses[k]).into();
            let spot = rig.beam.point(truth.ranges_mm[k]);
            let mut o = opts.render;
            o.seed = opts
                .render
                .seed
                .wrapping_add(seed)
                .wrapping_add(k as u64 * 7919);
            let img = render(rig, &pose, Some(spot), &o);
            let path = img_dir.join(format!("{}.png", obs.views[k].name));
            let mut bytes = Vec::new();
            img.write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .map_err(|e| IoError::Image {
                path: path.clone(),
                msg: e.to_string(),
            })?;
            write_atomic(&path, &bytes)
        })?;
    let json = serde_json::to_vec_pretty(&truth).map_err(|e| IoError::Parse {
        path: dir.join("truth.json"),
        line: None,
        msg: e.to_string(),
    })?;
    write_atomic(dir.join("truth.json"), &json)?;
    Ok(truth)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_fast_is_floor() {
        for x in [
            -3.5,
            -3.0,
            -2.9999,
            -0.5,
            -0.0,
            0.0,
            0.2,
            1.0,
            1.5,
            7.999,
            1e9 + 0.5,
        ] {
            assert_eq!(floor_fast(x), x.floor(), "{x}");
        }
    }

    #[test]
    fn background_tables_match_the_texture() {
        let t = BackgroundTables::new(1300, 1100);
        for (u, v) in [(0, 0), (17, 911), (1299, 1099), (640, 3), (5, 512)] {
            let d = (t.at(u, v) - background(u as f64, v as f64)).abs();
            assert!(d < 1e-12, "({u}, {v}): {d}");
        }
    }
}
