//! An independent renderer for the spot study of issue 15 (not the one the detector was tuned
//! on, [`super::render`]): levels in 8-bit units, the spot *added* per channel with colour
//! weights (not multiplied by the albedo), clipped at 255, point-sampled supersampling (4 x 4 on
//! pixels that cross an edge or lie near the spot) instead of analytic edge coverage, linear
//! shading instead of radial vignetting, Box-Muller noise, optional glare and a bright object.
//!
//! Pixel value of channel `k` before blur: `shade(p) (black + (white - black) wf(p))
//! + 255 peak w_k g(p) + glare(p)`, `g` the spot Gaussian of `sigma_mm` on the board plane,
//! `w_k` the colour weights of [`VarColour`], then Gaussian blur, noise, rounding and clipping
//! to [0, 255]. A mono camera (`Nir`) gets one noise draw per pixel for all three channels.

use crate::geometry::Pose;
use crate::sim::Rig;
use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;

/// Laser / camera colour of a variation render.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarColour {
    /// Red laser, colour camera: mostly R, a little G and B.
    Red,
    /// Green laser, colour camera.
    Green,
    /// Near-infrared laser seen by a mono camera: gray image.
    Nir,
}

impl VarColour {
    /// Weights of the spot per channel (R, G, B).
    pub fn weights(self) -> [f64; 3] {
        match self {
            VarColour::Red => [1.0, 0.15, 0.08],
            VarColour::Green => [0.12, 1.0, 0.25],
            VarColour::Nir => [1.0, 1.0, 1.0],
        }
    }
}

/// Options of [`render_variation`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VarOptions {
    /// White and black square levels (8-bit, at the brightest shading).
    pub white: f64,
    /// Black square level (8-bit).
    pub black: f64,
    /// Spot sigma on the board (mm), peak in units of 255 (1 = reaches 255 on its own), colour.
    pub spot_sigma_mm: f64,
    /// Spot peak (1 = reaches 255 on its own).
    pub peak: f64,
    /// Spot colour.
    pub colour: VarColour,
    /// Sensor noise sigma (levels), blur sigma (px).
    pub noise: f64,
    /// Blur sigma (px).
    pub blur_px: f64,
    /// Relative linear shading across the image (0.1: 10 % darker at the far side).
    pub shading: f64,
    /// Direction of the shading ramp (radians).
    pub shading_dir: f64,
    /// Glare: a broad Gaussian (sigma in squares) on the board at a board point (mm) with this
    /// amplitude (levels, all channels); 0 = none.
    pub glare: f64,
    /// Glare centre on the board (mm).
    pub glare_at: [f64; 2],
    /// Glare sigma (squares).
    pub glare_sigma_sq: f64,
    /// A saturated bright disc in the background (radius px, centre px); 0 = none.
    pub object_r: f64,
    /// Bright disc centre (px).
    pub object_at: [f64; 2],
    /// Noise seed.
    pub seed: u64,
}

impl Default for VarOptions {
    fn default() -> Self {
        Self {
            white: 230.0,
            black: 30.0,
            spot_sigma_mm: 1.5,
            peak: 1.0,
            colour: VarColour::Red,
            noise: 2.0,
            blur_px: 0.8,
            shading: 0.1,
            shading_dir: 0.3,
            glare: 0.0,
            glare_at: [0.0, 0.0],
            glare_sigma_sq: 0.8,
            object_r: 0.0,
            object_at: [0.0, 0.0],
            seed: 0,
        }
    }
}

/// The variation study's `k`-th spot-free case: one of `rigs` drawn at random, a board pose, the
/// colour cycling red / green / NIR with `k`, the study's draw and its clutter
/// ([`VarOptions::with_clutter`]). `None` when no pose was found.
pub fn spot_free_case<'a>(
    rigs: &'a [Rig],
    k: u64,
    rng: &mut Pcg64,
) -> Option<(&'a Rig, Pose, VarOptions)> {
    let rig = &rigs[rng.random_range(0..rigs.len())];
    let (pose, _) = rig.sample_pose(rng)?;
    let colour = [VarColour::Red, VarColour::Green, VarColour::Nir][k as usize % 3];
    let o = VarOptions::study(rng, colour).with_clutter(k, &rig.board, rig.image_size, rng);
    Some((rig, pose, o))
}

impl VarOptions {
    /// The variation study's draw (issue 15) for `colour`: white level 180-255, black 10-60,
    /// spot sigma 0.5-3 mm, peak 0.5-10 x saturation (log-uniform), noise 1-4 levels, blur
    /// 0.5-1.5 px, shading 0-20 % in a random direction, a random noise seed.
    pub fn study(rng: &mut impl Rng, colour: VarColour) -> Self {
        Self {
            white: rng.random_range(180.0..=255.0),
            black: rng.random_range(10.0..=60.0),
            spot_sigma_mm: rng.random_range(0.5..=3.0),
            peak: (rng.random_range(0.5f64.ln()..=10f64.ln())).exp(),
            colour,
            noise: rng.random_range(1.0..=4.0),
            blur_px: rng.random_range(0.5..=1.5),
            shading: rng.random_range(0.0..=0.2),
            shading_dir: rng.random_range(0.0..std::f64::consts::TAU),
            seed: rng.random(),
            ..Self::default()
        }
    }

    /// The study's `k`-th spot-free render's extras: glare on the board (even `k`: 20-120
    /// levels, sigma 0.3-1.5 squares, at a random checker corner) and a saturated bright disc
    /// of radius 3-15 px anywhere in the `image_size` image (`k % 4 == 1`).
    pub fn with_clutter(
        mut self,
        k: u64,
        board: &crate::obs::Board,
        image_size: [u32; 2],
        rng: &mut impl Rng,
    ) -> Self {
        if k.is_multiple_of(2) {
            self.glare = rng.random_range(20.0..=120.0);
            self.glare_sigma_sq = rng.random_range(0.3..=1.5);
            self.glare_at = spot_point(board, SpotPlace::Corner, rng);
        }
        if k % 4 == 1 {
            let [w, h] = image_size;
            self.object_r = rng.random_range(3.0..=15.0);
            self.object_at = [
                rng.random_range(0.0..w as f64),
                rng.random_range(0.0..h as f64),
            ];
        }
        self
    }
}

/// Board point (mm) of the pixel position `(u, v)` (`None`: the ray misses the plane).
fn to_board(rig: &Rig, inv: &Pose, n: &Vector3<f64>, d: f64, u: f64, v: f64) -> Option<[f64; 2]> {
    let ray = rig.camera.ray(&Vector2::new(u, v))?;
    let den = n.dot(&ray);
    if den.abs() < 1e-12 {
        return None;
    }
    let s = d / den;
    if s <= 0.0 {
        return None;
    }
    let b = inv.apply(&(ray * s));
    Some([b.x, b.y])
}

/// The noise-free linear image (3 channels interleaved, blurred, not clipped) of the board at
/// `pose` with the spot at board point `spot_mm` (`None`: spot-free).
pub fn render_linear(
    rig: &Rig,
    pose: &Pose,
    spot_mm: Option<[f64; 2]>,
    o: &VarOptions,
) -> Vec<f32> {
    let [w, h] = rig.image_size;
    let (w, h) = (w as usize, h as usize);
    let inv = pose.inverse();
    let (n, _) = pose.plane();
    let d = n.dot(&pose.t);
    let b = &rig.board;
    let sq = b.square_mm;
    let (cmax, rmax) = (b.cols as f64, b.rows as f64);
    // pixel-corner lattice
    let mut lat = vec![[f64::NAN; 2]; (w + 1) * (h + 1)];
    lat.par_chunks_mut(w + 1).enumerate().for_each(|(j, row)| {
        for (i, q) in row.iter_mut().enumerate() {
            if let Some(p) = to_board(rig, &inv, &n, d, i as f64 - 0.5, j as f64 - 0.5) {
                *q = p;
            }
        }
    });
    // albedo level: 1 white, 0 black, None background
    let albedo = |x: f64, y: f64| -> Option<f64> {
        let (xs, ys) = (x / sq, y / sq);
        if xs < -2.0 || ys < -2.0 || xs > cmax + 1.0 || ys > rmax + 1.0 {
            return None;
        }
        if xs < -1.0 || ys < -1.0 || xs > cmax || ys > rmax {
            return Some(1.0);
        }
        let (i, j) = (xs.floor() as i64 + 1, ys.floor() as i64 + 1);
        Some(if (i + j).rem_euclid(2) == 0 { 0.0 } else { 1.0 })
    };
    let wts = o.colour.weights();
    let amp = 255.0 * o.peak;
    let s2 = o.spot_sigma_mm * o.spot_sigma_mm;
    let gs = o.glare_sigma_sq * sq;
    let (cdir, sdir) = (o.shading_dir.cos(), o.shading_dir.sin());
    let diag = ((w * w + h * h) as f64).sqrt();
    let mut rad = vec![0f32; w * h * 3];
    rad.par_chunks_mut(w * 3).enumerate().for_each(|(v, row)| {
        for u in 0..w {
            let q = [
                lat[v * (w + 1) + u],
                lat[v * (w + 1) + u + 1],
                lat[(v + 1) * (w + 1) + u],
                lat[(v + 1) * (w + 1) + u + 1],
            ];
            let (uf, vf) = (u as f64, v as f64);
            let shade = 1.0 - o.shading * (0.5 + ((uf * cdir + vf * sdir) / diag).clamp(-0.5, 0.5));
            let bgv = 70.0 + 30.0 * ((0.02 * uf).sin() * (0.015 * vf).cos());
            let objv = |x: f64, y: f64| {
                if o.object_r > 0.0 && (x - o.object_at[0]).hypot(y - o.object_at[1]) < o.object_r {
                    Some(300.0)
                } else {
                    None
                }
            };
            let sample = |x: f64, y: f64| -> [f64; 3] {
                match albedo(x, y) {
                    Some(a) => {
                        let base = shade * (o.black + (o.white - o.black) * a);
                        let g = match spot_mm {
                            Some(c) => {
                                (-0.5 * ((x - c[0]).powi(2) + (y - c[1]).powi(2)) / s2).exp()
                            }
                            None => 0.0,
                        };
                        let gl = if o.glare > 0.0 {
                            o.glare
                                * (-0.5
                                    * ((x - o.glare_at[0]).powi(2) + (y - o.glare_at[1]).powi(2))
                                    / (gs * gs))
                                    .exp()
                        } else {
                            0.0
                        };
                        [0, 1, 2].map(|k| base + amp * wts[k] * g + gl)
                    }
                    None => [bgv; 3],
                }
            };
            let px = if q.iter().any(|p| p[0].is_nan()) {
                [bgv; 3]
            } else {
                let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
                for p in &q {
                    x0 = x0.min(p[0]);
                    y0 = y0.min(p[1]);
                    x1 = x1.max(p[0]);
                    y1 = y1.max(p[1]);
                }
                let crosses = (x0 / sq).floor() != (x1 / sq).floor()
                    || (y0 / sq).floor() != (y1 / sq).floor();
                let near_spot = spot_mm.is_some_and(|c| {
                    let m = 4.0 * o.spot_sigma_mm;
                    x1 >= c[0] - m && x0 <= c[0] + m && y1 >= c[1] - m && y0 <= c[1] + m
                });
                let ns = if crosses || near_spot { 4 } else { 1 };
                let mut acc = [0.0; 3];
                for sj in 0..ns {
                    let fy = (sj as f64 + 0.5) / ns as f64;
                    for si in 0..ns {
                        let fx = (si as f64 + 0.5) / ns as f64;
                        let x = (1.0 - fy) * ((1.0 - fx) * q[0][0] + fx * q[1][0])
                            + fy * ((1.0 - fx) * q[2][0] + fx * q[3][0]);
                        let y = (1.0 - fy) * ((1.0 - fx) * q[0][1] + fx * q[1][1])
                            + fy * ((1.0 - fx) * q[2][1] + fx * q[3][1]);
                        let s = sample(x, y);
                        for k in 0..3 {
                            acc[k] += s[k];
                        }
                    }
                }
                acc.map(|a| a / (ns * ns) as f64)
            };
            let px = match objv(uf, vf) {
                Some(ov) => [ov; 3],
                None => px,
            };
            for k in 0..3 {
                row[3 * u + k] = px[k] as f32;
            }
        }
    });
    if o.blur_px > 0.0 {
        super::gaussian_blur_rgb(&mut rad, w, h, o.blur_px);
    }
    rad
}

/// [`render_linear`] with sensor noise, rounding and clipping to 8 bits.
pub fn render_variation(
    rig: &Rig,
    pose: &Pose,
    spot_mm: Option<[f64; 2]>,
    o: &VarOptions,
) -> image::RgbImage {
    let [w, h] = rig.image_size;
    quantize(
        &render_linear(rig, pose, spot_mm, o),
        w as usize,
        h as usize,
        o,
    )
}

/// Sensor noise (`o.noise`, seed `o.seed`), rounding and clipping of a linear image from
/// [`render_linear`].
pub fn quantize(rad: &[f32], w: usize, h: usize, o: &VarOptions) -> image::RgbImage {
    let mono = o.colour == VarColour::Nir;
    let mut out = vec![0u8; w * h * 3];
    out.par_chunks_mut(w * 3).enumerate().for_each(|(v, row)| {
        let mut rng = Pcg64::seed_from_u64(o.seed.wrapping_mul(1_000_003) ^ (v as u64 + 1));
        let mut gauss = || {
            let u1: f64 = rng.random::<f64>().max(1e-300);
            let u2: f64 = rng.random::<f64>();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        for u in 0..w {
            let i = 3 * (v * w + u);
            if i + 3 > rad.len() {
                break;
            }
            if mono {
                let val = rad[i] as f64 + o.noise * gauss();
                let b = val.round().clamp(0.0, 255.0) as u8;
                row[3 * u..3 * u + 3].copy_from_slice(&[b, b, b]);
            } else {
                for k in 0..3 {
                    let val = rad[i + k] as f64 + o.noise * gauss();
                    row[3 * u + k] = val.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    });
    image::RgbImage::from_raw(w as u32, h as u32, out)
        .unwrap_or_else(|| image::RgbImage::new(w as u32, h as u32))
}

/// Where a spot sits on the checker.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpotPlace {
    /// On a black square.
    Black,
    /// On a white square.
    White,
    /// On an edge between two squares.
    Edge,
    /// On a checker corner.
    Corner,
}

/// A board point (mm) of the given kind in the inner-corner area, from `rng`: a square centre
/// (+- 0.2 squares), an edge midpoint (+- 0.05 squares across, +- 0.2 along) or an inner corner
/// (+- 0.05 squares).
pub fn spot_point(board: &crate::obs::Board, place: SpotPlace, rng: &mut impl Rng) -> [f64; 2] {
    let sq = board.square_mm;
    let (nc, nr) = (board.cols as i64, board.rows as i64);
    let jit = |rng: &mut dyn rand::RngCore, s: f64| (rng.random::<f64>() * 2.0 - 1.0) * s;
    match place {
        SpotPlace::Black | SpotPlace::White => loop {
            // square (c, r) spans [c sq, (c + 1) sq], inner squares c < cols - 1
            let c = rng.random_range(0..nc - 1);
            let r = rng.random_range(0..nr - 1);
            // square index (i, j) = (c + 1, r + 1): black when i + j is even
            let black = (c + r).rem_euclid(2) == 0;
            if black == (place == SpotPlace::Black) {
                return [
                    (c as f64 + 0.5 + jit(rng, 0.2)) * sq,
                    (r as f64 + 0.5 + jit(rng, 0.2)) * sq,
                ];
            }
        },
        SpotPlace::Edge => {
            let c = rng.random_range(0..nc - 1) as f64;
            let r = rng.random_range(1..nr - 1) as f64;
            let along = 0.5 + jit(rng, 0.2);
            let across = jit(rng, 0.05);
            if rng.random::<bool>() {
                [(c + along) * sq, (r + across) * sq]
            } else {
                // vertical edge: x on a line, y along
                let c = rng.random_range(1..nc - 1) as f64;
                let r = rng.random_range(0..nr - 1) as f64;
                [(c + across) * sq, (r + along) * sq]
            }
        }
        SpotPlace::Corner => {
            let c = rng.random_range(1..nc - 1) as f64;
            let r = rng.random_range(1..nr - 1) as f64;
            [(c + jit(rng, 0.05)) * sq, (r + jit(rng, 0.05)) * sq]
        }
    }
}

/// Distorted pixel of board point `b` (mm) and the Jacobian d pixel / d board (px per mm).
pub fn project_board(rig: &Rig, pose: &Pose, b: [f64; 2]) -> Option<([f64; 2], [[f64; 2]; 2])> {
    let p = |x: f64, y: f64| rig.camera.project(&pose.apply(&Vector3::new(x, y, 0.0)));
    let c = p(b[0], b[1])?;
    let e = 1e-3;
    let (px, mx) = (p(b[0] + e, b[1])?, p(b[0] - e, b[1])?);
    let (py, my) = (p(b[0], b[1] + e)?, p(b[0], b[1] - e)?);
    let j = [
        [(px.x - mx.x) / (2.0 * e), (py.x - my.x) / (2.0 * e)],
        [(px.y - mx.y) / (2.0 * e), (py.y - my.y) / (2.0 * e)],
    ];
    Some(([c.x, c.y], j))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spot_adds_in_the_weighted_channels_and_clips() {
        let rig = Rig::table2();
        let mut rng = Pcg64::seed_from_u64(3);
        let (pose, _) = rig.sample_pose(&mut rng).expect("pose");
        let b = spot_point(&rig.board, SpotPlace::Black, &mut rng);
        let o = VarOptions {
            noise: 0.0,
            blur_px: 0.0,
            shading: 0.0,
            peak: 2.0,
            ..VarOptions::default()
        };
        let img = render_variation(&rig, &pose, Some(b), &o);
        let (c, _) = project_board(&rig, &pose, b).expect("in view");
        let p = img.get_pixel(c[0].round() as u32, c[1].round() as u32);
        // black 30 + 2 x 255 clips in red; green gets 30 + 0.15 x 510 ~ 106
        assert_eq!(p[0], 255);
        assert!((p[1] as f64 - 106.0).abs() < 12.0, "{p:?}");
        let free = render_variation(&rig, &pose, None, &o);
        let q = free.get_pixel(c[0].round() as u32, c[1].round() as u32);
        assert_eq!(q[0], 30, "{q:?}");
    }
}
