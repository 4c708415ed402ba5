//! The camera's ten parameters as every solver holds them: `fu fv skew u0 v0 | c0..c4`, the
//! first ten global parameters of both the 1-D problem ([`crate::refine::model`]) and the
//! scanner problem ([`crate::lrf::problem`]).
//!
//! Division model: `c0 = l1 S^2`, `c1 = l2 S^4` with `S` the half image diagonal
//! ([`half_diagonal`], for conditioning), `c2, c3` the distortion centre (px), `c4` unused (held
//! fixed); Brown: OpenCV `k1 k2 p1 p2 k3`. Packing ([`CameraBlock::of_camera`]), unpacking
//! ([`CameraBlock::camera`]) and the fixed mask ([`CameraBlock::fixed`]) live here only.

use crate::camera::{Brown, Camera, Distortion, Division, Intrinsics, ModelKind};
use serde::{Deserialize, Serialize};

/// Number of camera parameters.
pub const N_CAM: usize = 10;
/// Focal length along u (px).
pub const I_FU: usize = 0;
/// Focal length along v (px).
pub const I_FV: usize = 1;
/// Skew (px).
pub const I_SKEW: usize = 2;
/// Principal point u (px).
pub const I_U0: usize = 3;
/// Principal point v (px).
pub const I_V0: usize = 4;
/// First of the five distortion slots.
pub const I_C: usize = 5;

/// Half the image diagonal (px): the length `S` that scales the division coefficients.
pub fn half_diagonal(image_size: [u32; 2]) -> f64 {
    let [w, h] = image_size;
    0.5 * ((w as f64).powi(2) + (h as f64).powi(2)).sqrt()
}

/// The camera block of a parameter vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraBlock(pub [f64; N_CAM]);

impl CameraBlock {
    /// The block of the first [`N_CAM`] entries of a global parameter vector.
    pub fn of_slice(g: &[f64]) -> Self {
        let mut c = [0.0; N_CAM];
        c.copy_from_slice(&g[..N_CAM]);
        Self(c)
    }

    /// Pack a camera (`scale`: [`half_diagonal`]).
    pub fn of_camera(camera: &Camera, scale: f64) -> Self {
        let k = &camera.intrinsics;
        let mut g = [0.0; N_CAM];
        g[I_FU] = k.fu;
        g[I_FV] = k.fv;
        g[I_SKEW] = k.skew;
        g[I_U0] = k.u0;
        g[I_V0] = k.v0;
        match &camera.distortion {
            Distortion::Division(d) => {
                g[I_C] = d.l1 * scale * scale;
                g[I_C + 1] = d.l2 * scale.powi(4);
                g[I_C + 2] = d.center[0];
                g[I_C + 3] = d.center[1];
            }
            Distortion::Brown(b) => g[I_C..I_C + 5].copy_from_slice(&b.coeffs()),
        }
        Self(g)
    }

    /// Unpack: the camera of model `kind`, with the distortion centre at the principal point
    /// when `tied`.
    pub fn camera(&self, kind: ModelKind, tied: bool, scale: f64) -> Camera {
        let g = &self.0;
        let intrinsics = Intrinsics::new(g[I_FU], g[I_FV], g[I_SKEW], g[I_U0], g[I_V0]);
        let distortion = match kind {
            ModelKind::Division => {
                let c = if tied {
                    [g[I_U0], g[I_V0]]
                } else {
                    [g[I_C + 2], g[I_C + 3]]
                };
                Distortion::Division(Division::new(
                    c,
                    g[I_C] / (scale * scale),
                    g[I_C + 1] / scale.powi(4),
                ))
            }
            ModelKind::Brown => {
                let mut c = [0.0; 5];
                c.copy_from_slice(&g[I_C..I_C + 5]);
                Distortion::Brown(Brown::from_coeffs(c))
            }
        };
        Camera {
            intrinsics,
            distortion,
        }
    }

    /// Camera parameters held fixed: the skew unless estimated; for the division model the
    /// unused slot `c4`, `c1` with one coefficient and the centre when tied to the principal
    /// point.
    pub fn fixed(
        kind: ModelKind,
        estimate_skew: bool,
        tied: bool,
        two_coeffs: bool,
    ) -> [bool; N_CAM] {
        let mut fixed = [false; N_CAM];
        fixed[I_SKEW] = !estimate_skew;
        if kind == ModelKind::Division {
            fixed[I_C + 4] = true;
            fixed[I_C + 1] = !two_coeffs;
            fixed[I_C + 2] = tied;
            fixed[I_C + 3] = tied;
        }
        fixed
    }
}

/// Where the distortion centre comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CenterMode {
    /// Estimated (default).
    #[default]
    Free,
    /// Tied to the principal point.
    Tied,
}

/// Camera model choices.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelOptions {
    /// Distortion model: division (paper eq. 2, default) or Brown.
    pub kind: ModelKind,
    /// Estimate the skew `s` of `K` (default: held at 0).
    pub estimate_skew: bool,
    /// Division model: the distortion centre estimated or tied to the principal point.
    pub center: CenterMode,
    /// Two division coefficients (default) or one.
    pub two_coeffs: bool,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            kind: ModelKind::Division,
            estimate_skew: false,
            center: CenterMode::Free,
            two_coeffs: true,
        }
    }
}

impl ModelOptions {
    /// Camera parameters these options hold fixed ([`CameraBlock::fixed`]).
    pub fn fixed_camera(&self) -> [bool; N_CAM] {
        CameraBlock::fixed(
            self.kind,
            self.estimate_skew,
            self.center == CenterMode::Tied,
            self.two_coeffs,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pack_then_unpack_is_the_same_camera() {
        let s = half_diagonal([640, 480]);
        assert_eq!(s, 400.0);
        let cams = [
            Camera {
                intrinsics: Intrinsics::new(800.0, 810.0, 0.5, 320.0, 240.0),
                distortion: Distortion::Division(Division::new([322.0, 238.0], -2e-7, 3e-13)),
            },
            Camera {
                intrinsics: Intrinsics::new(800.0, 810.0, 0.0, 320.0, 240.0),
                distortion: Distortion::Brown(Brown::from_coeffs([-0.1, 0.02, 1e-3, -2e-3, 0.0])),
            },
        ];
        for (c, kind) in cams.iter().zip([ModelKind::Division, ModelKind::Brown]) {
            let b = CameraBlock::of_camera(c, s);
            let back = CameraBlock::of_camera(&b.camera(kind, false, s), s);
            for k in 0..N_CAM {
                assert!(
                    (b.0[k] - back.0[k]).abs() <= 1e-12 * b.0[k].abs().max(1.0),
                    "{k}"
                );
            }
        }
        // tied: the centre follows the principal point
        let b = CameraBlock::of_camera(&cams[0], s);
        match b.camera(ModelKind::Division, true, s).distortion {
            Distortion::Division(d) => assert_eq!(d.center, [320.0, 240.0]),
            Distortion::Brown(_) => panic!("division expected"),
        }
        let f = CameraBlock::fixed(ModelKind::Division, false, true, false);
        assert_eq!(
            f,
            [false, false, true, false, false, false, true, true, true, true]
        );
        assert_eq!(
            CameraBlock::fixed(ModelKind::Brown, true, true, false),
            [false; N_CAM]
        );
    }
}
