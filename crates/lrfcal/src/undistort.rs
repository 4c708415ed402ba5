//! Image undistortion with the calibrated model: a per-pixel map from the output (ideal,
//! distortion-free) image to the source (distorted) image, and a bilinear remap of raw 8-bit
//! buffers (any channel count; the CLI decodes PNG/JPEG with the `image` crate).
//!
//! The output camera is `K' = S K` with `S` a uniform scale and shift of our ideal pixels, chosen
//! by [`OutputCamera`]: `Same` keeps `K` (ideal pixels of eq. 2 as they are), `Alpha(a)` frames the
//! undistorted image like OpenCV's `getOptimalNewCameraMatrix`: `a = 0` crops to pixels that all
//! have a source (no black border), `a = 1` keeps every source pixel (black corners). The source
//! pixel of an output pixel is the model's projection of its ray (the division model's
//! distortion, eq. 2 solved for `r_d`); the boundary is framed with the closed-form undistortion.

#![warn(missing_docs)]

use crate::camera::Camera;
use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;

/// Undistortion errors.
#[derive(Debug, thiserror::Error)]
pub enum UndistortError {
    /// The image is not of the calibrated size.
    #[error("image is {got_w}x{got_h} but the calibration is for {want_w}x{want_h}: undistort images from the calibrated camera at its calibrated resolution")]
    SizeMismatch {
        /// Image width (px).
        got_w: u32,
        /// Image height (px).
        got_h: u32,
        /// Calibrated width (px).
        want_w: u32,
        /// Calibrated height (px).
        want_h: u32,
    },
    /// The pixel buffer does not hold `w x h x channels` bytes.
    #[error("image buffer has {got} bytes, expected {want} ({w}x{h}x{channels})")]
    Buffer {
        /// Bytes given.
        got: usize,
        /// Bytes expected.
        want: usize,
        /// Width (px).
        w: u32,
        /// Height (px).
        h: u32,
        /// Channels per pixel.
        channels: usize,
    },
    /// The output camera cannot be formed.
    #[error("invalid output camera: {0}")]
    Invalid(String),
}

/// How to choose the output camera matrix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OutputCamera {
    /// Keep the calibrated `K`.
    Same,
    /// `0` = crop to valid pixels only, `1` = keep all source pixels; in between interpolates.
    Alpha(f64),
}

/// Output-to-source pixel map.
#[derive(Clone, Debug)]
pub struct UndistortMap {
    /// Output image size (px).
    pub size: [u32; 2],
    /// Output camera matrix rows (`K'`).
    pub camera_matrix: [[f64; 3]; 3],
    /// Source pixel per output pixel, row-major; NaN where there is none.
    map: Vec<[f32; 2]>,
    /// `S^-1` as (scale, tx, ty): ideal pixel `q = (o - t) / s`.
    s: f64,
    t: [f64; 2],
}

fn boundary(size: [u32; 2], n: usize) -> [Vec<Vector2<f64>>; 4] {
    let (w, h) = (size[0] as f64 - 1.0, size[1] as f64 - 1.0);
    let lin = |k: usize, m: f64| m * k as f64 / (n - 1) as f64;
    [
        (0..n).map(|k| Vector2::new(0.0, lin(k, h))).collect(), // left
        (0..n).map(|k| Vector2::new(w, lin(k, h))).collect(),   // right
        (0..n).map(|k| Vector2::new(lin(k, w), 0.0)).collect(), // top
        (0..n).map(|k| Vector2::new(lin(k, w), h)).collect(),   // bottom
    ]
}

impl UndistortMap {
    /// Build the map for images of `size` (the calibrated size).
    pub fn new(cam: &Camera, size: [u32; 2], out: OutputCamera) -> Result<Self, UndistortError> {
        if size[0] < 2 || size[1] < 2 {
            return Err(UndistortError::Invalid(format!(
                "image size {}x{}",
                size[0], size[1]
            )));
        }
        let (w, h) = (size[0] as f64, size[1] as f64);
        let (s, t) = match out {
            OutputCamera::Same => (1.0, [0.0, 0.0]),
            OutputCamera::Alpha(a) => {
                if !(0.0..=1.0).contains(&a) {
                    return Err(UndistortError::Invalid(format!(
                        "alpha {a} is not in [0, 1]"
                    )));
                }
                let edges = boundary(size, 64).map(|e| {
                    e.iter()
                        .filter_map(|p| cam.undistort(p))
                        .collect::<Vec<_>>()
                });
                if edges.iter().any(|e| e.len() < 2) {
                    return Err(UndistortError::Invalid(
                        "the model is undefined on the image border: use OutputCamera::Same".into(),
                    ));
                }
                let fold = |e: &Vec<Vector2<f64>>, f: &dyn Fn(&Vector2<f64>) -> f64, max: bool| {
                    e.iter().map(f).fold(
                        if max {
                            f64::NEG_INFINITY
                        } else {
                            f64::INFINITY
                        },
                        |a, b| if max { a.max(b) } else { a.min(b) },
                    )
                };
                let all: Vec<Vector2<f64>> = edges.iter().flatten().copied().collect();
                let outer = [
                    fold(&all, &|p| p.x, false),
                    fold(&all, &|p| p.x, true),
                    fold(&all, &|p| p.y, false),
                    fold(&all, &|p| p.y, true),
                ];
                let inner = [
                    fold(&edges[0], &|p| p.x, true),
                    fold(&edges[1], &|p| p.x, false),
                    fold(&edges[2], &|p| p.y, true),
                    fold(&edges[3], &|p| p.y, false),
                ];
                if inner[1] <= inner[0] || inner[3] <= inner[2] {
                    return Err(UndistortError::Invalid("no valid inner rectangle".into()));
                }
                // pixel centres span [0, w-1]: map box edges to -0.5 .. w-0.5
                let s0 = (w / (inner[1] - inner[0])).max(h / (inner[3] - inner[2]));
                let s1 = (w / (outer[1] - outer[0])).min(h / (outer[3] - outer[2]));
                let c0 = [(inner[0] + inner[1]) / 2.0, (inner[2] + inner[3]) / 2.0];
                let c1 = [(outer[0] + outer[1]) / 2.0, (outer[2] + outer[3]) / 2.0];
                let s = s0 * (1.0 - a) + s1 * a;
                let c = [c0[0] * (1.0 - a) + c1[0] * a, c0[1] * (1.0 - a) + c1[1] * a];
                (s, [(w - 1.0) / 2.0 - s * c[0], (h - 1.0) / 2.0 - s * c[1]])
            }
        };
        let k = cam.intrinsics;
        let camera_matrix = [
            [s * k.fu, s * k.skew, s * k.u0 + t[0]],
            [0.0, s * k.fv, s * k.v0 + t[1]],
            [0.0, 0.0, 1.0],
        ];
        let map: Vec<[f32; 2]> = (0..size[1] as usize * size[0] as usize)
            .into_par_iter()
            .map(|idx| {
                let o = Vector2::new(
                    (idx % size[0] as usize) as f64,
                    (idx / size[0] as usize) as f64,
                );
                let q = (o - Vector2::new(t[0], t[1])) / s;
                let r = k.ray(&q);
                match cam.project(&Vector3::new(r.x, r.y, 1.0)) {
                    Some(p) if p.x.is_finite() && p.y.is_finite() => [p.x as f32, p.y as f32],
                    _ => [f32::NAN, f32::NAN],
                }
            })
            .collect();
        Ok(Self {
            size,
            camera_matrix,
            map,
            s,
            t,
        })
    }

    /// Source (distorted) pixel of output pixel `(x, y)`.
    pub fn source(&self, x: u32, y: u32) -> Option<Vector2<f64>> {
        let m = self
            .map
            .get(y as usize * self.size[0] as usize + x as usize)?;
        m[0].is_finite()
            .then(|| Vector2::new(m[0] as f64, m[1] as f64))
    }

    /// Output pixel of an ideal pixel of the calibrated `K` (`o = s q + t`).
    pub fn output_of_ideal(&self, q: &Vector2<f64>) -> Vector2<f64> {
        q * self.s + Vector2::new(self.t[0], self.t[1])
    }

    /// Fraction of output pixels whose source lies inside the source image.
    pub fn valid_fraction(&self) -> f64 {
        let (w, h) = (self.size[0] as f32 - 1.0, self.size[1] as f32 - 1.0);
        let n = self
            .map
            .iter()
            .filter(|m| m[0] >= 0.0 && m[1] >= 0.0 && m[0] <= w && m[1] <= h)
            .count();
        n as f64 / self.map.len().max(1) as f64
    }

    /// Bilinear remap of an 8-bit row-major buffer with `channels` interleaved channels; black
    /// where the source falls outside the image.
    pub fn remap(
        &self,
        src: &[u8],
        size: [u32; 2],
        channels: usize,
    ) -> Result<Vec<u8>, UndistortError> {
        if size != self.size {
            return Err(UndistortError::SizeMismatch {
                got_w: size[0],
                got_h: size[1],
                want_w: self.size[0],
                want_h: self.size[1],
            });
        }
        let (w, h) = (size[0] as usize, size[1] as usize);
        let want = w * h * channels;
        if src.len() != want || channels == 0 {
            return Err(UndistortError::Buffer {
                got: src.len(),
                want,
                w: size[0],
                h: size[1],
                channels,
            });
        }
        let mut out = vec![0u8; want];
        out.par_chunks_mut(w * channels)
            .enumerate()
            .for_each(|(y, row)| {
                for x in 0..w {
                    let m = self.map[y * w + x];
                    let (u, v) = (m[0], m[1]);
                    if !(u >= 0.0 && v >= 0.0 && u <= (w - 1) as f32 && v <= (h - 1) as f32) {
                        continue;
                    }
                    let (x0, y0) = (u.floor() as usize, v.floor() as usize);
                    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
                    let (fx, fy) = (u - x0 as f32, v - y0 as f32);
                    for c in 0..channels {
                        let p = |xx: usize, yy: usize| src[(yy * w + xx) * channels + c] as f32;
                        let val = p(x0, y0) * (1.0 - fx) * (1.0 - fy)
                            + p(x1, y0) * fx * (1.0 - fy)
                            + p(x0, y1) * (1.0 - fx) * fy
                            + p(x1, y1) * fx * fy;
                        row[x * channels + c] = val.round().clamp(0.0, 255.0) as u8;
                    }
                }
            });
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Rig, Scenario};

    fn in_img(p: &Vector2<f64>, size: [u32; 2]) -> bool {
        p.x >= -1e-6
            && p.y >= -1e-6
            && p.x <= size[0] as f64 - 1.0 + 1e-6
            && p.y <= size[1] as f64 - 1.0 + 1e-6
    }

    #[test]
    fn map_inverts_the_closed_form_undistortion() {
        for rig in [Rig::table2(), Rig::scenario(Scenario::WideAngle)] {
            let m = UndistortMap::new(&rig.camera, rig.image_size, OutputCamera::Same).unwrap();
            let mut n = 0;
            for y in (0..rig.image_size[1]).step_by(17) {
                for x in (0..rig.image_size[0]).step_by(13) {
                    if let Some(src) = m.source(x, y) {
                        let q = rig.camera.undistort(&src).unwrap();
                        assert!(
                            (q - Vector2::new(x as f64, y as f64)).norm() < 1e-3,
                            "{x} {y} {q}"
                        );
                        n += 1;
                    }
                }
            }
            assert!(n > 1000);
        }
    }

    #[test]
    fn alpha_zero_crops_alpha_one_keeps_all() {
        for rig in [Rig::table2(), Rig::scenario(Scenario::WideAngle)] {
            let size = rig.image_size;
            let crop = UndistortMap::new(&rig.camera, size, OutputCamera::Alpha(0.0)).unwrap();
            assert!(
                crop.valid_fraction() > 0.999,
                "crop {}",
                crop.valid_fraction()
            );
            let full = UndistortMap::new(&rig.camera, size, OutputCamera::Alpha(1.0)).unwrap();
            // every source border pixel lands inside the full output
            for e in boundary(size, 40) {
                for p in e {
                    let o = full.output_of_ideal(&rig.camera.undistort(&p).unwrap());
                    assert!(
                        o.x >= -0.6
                            && o.y >= -0.6
                            && o.x <= size[0] as f64 - 0.4
                            && o.y <= size[1] as f64 - 0.4,
                        "{o}"
                    );
                }
            }
            assert!(full.valid_fraction() < 1.0);
            let k0 = crop.camera_matrix[0][0];
            let k1 = full.camera_matrix[0][0];
            assert!(k0 > k1, "crop zooms in");
            let _ = in_img;
        }
    }

    #[test]
    fn remap_recovers_an_ideal_pattern() {
        // source image = smooth pattern of the ideal pixel; the undistorted image is the pattern.
        let rig = Rig::scenario(Scenario::WideAngle);
        let size = rig.image_size;
        let g = |q: Vector2<f64>| 127.5 + 100.0 * (q.x / 23.0).sin() * (q.y / 31.0).cos();
        let mut src = vec![0u8; (size[0] * size[1]) as usize];
        for y in 0..size[1] {
            for x in 0..size[0] {
                let q = rig
                    .camera
                    .undistort(&Vector2::new(x as f64, y as f64))
                    .unwrap();
                src[(y * size[0] + x) as usize] = g(q).round() as u8;
            }
        }
        let m = UndistortMap::new(&rig.camera, size, OutputCamera::Same).unwrap();
        let out = m.remap(&src, size, 1).unwrap();
        let (mut err, mut n) = (0.0, 0);
        for y in (100..380).step_by(7) {
            for x in (100..540).step_by(7) {
                let v = out[(y * size[0] + x) as usize] as f64;
                err += (v - g(Vector2::new(x as f64, y as f64))).abs();
                n += 1;
            }
        }
        assert!(err / (n as f64) < 3.0, "mean abs error {}", err / n as f64);
        assert!(matches!(
            m.remap(&src, [320, 240], 1),
            Err(UndistortError::SizeMismatch { .. })
        ));
        assert!(matches!(
            m.remap(&src[1..], size, 1),
            Err(UndistortError::Buffer { .. })
        ));
    }
}
