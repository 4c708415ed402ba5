//! Point-level simulator: a rig (camera + board + beam), random board poses that keep every corner
//! in the image and the spot on the board, and Gaussian noise on corners, spots and ranges.
//! Deterministic for a given seed (PCG64).

#![warn(missing_docs)]

/// Rendered images of simulated views (a dataset folder the detector reads).
#[cfg(feature = "detect")]
pub mod render;

use crate::camera::{Camera, Distortion, Division, Intrinsics};
use crate::geometry::rotation::cgr;
use crate::geometry::Pose;
use crate::laser::Beam;
use crate::obs::{Board, Observations, View};
use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// A simulated rig and how boards are placed in front of it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Rig {
    /// Image size (px).
    pub image_size: [u32; 2],
    /// The camera.
    pub camera: Camera,
    /// The board.
    pub board: Board,
    /// The laser beam (camera frame).
    pub beam: Beam,
    /// Range (mm) of the spot along the beam: uniform in this span.
    pub range_span: [f64; 2],
    /// Maximum board tilt from facing the camera, degrees.
    pub max_tilt_deg: f64,
    /// Maximum in-plane rotation of the board, degrees.
    pub max_roll_deg: f64,
    /// Corners must stay this many pixels inside the image.
    pub margin_px: f64,
}

/// Noise levels (standard deviations).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Noise {
    /// Corner noise (px).
    pub corner_px: f64,
    /// Spot noise (px).
    pub spot_px: f64,
    /// Range noise (mm).
    pub range_mm: f64,
}

impl Noise {
    /// Noise of corners (px), spots (px) and ranges (mm).
    pub fn new(corner_px: f64, spot_px: f64, range_mm: f64) -> Self {
        Self {
            corner_px,
            spot_px,
            range_mm,
        }
    }
    /// No noise.
    pub fn none() -> Self {
        Self::new(0.0, 0.0, 0.0)
    }

    /// `clean` with this Gaussian noise added (seeded, same poses): corners x then y, the spot,
    /// the range, view by view. The spread over such seeds is what the formal covariance
    /// predicts, which the uncertainty checks compare against.
    pub fn perturb(&self, clean: &Observations, seed: u64) -> Observations {
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut z = || -> f64 { rng.sample(rand_distr::StandardNormal) };
        let mut o = clean.clone();
        for v in &mut o.views {
            for c in v.corners.iter_mut().flatten() {
                c[0] += self.corner_px * z();
                c[1] += self.corner_px * z();
            }
            if let Some(p) = &mut v.laser_px {
                p[0] += self.spot_px * z();
                p[1] += self.spot_px * z();
            }
            if let Some(r) = &mut v.range_mm {
                *r += self.range_mm * z();
            }
        }
        o
    }
}

/// Ground truth written beside simulated observations.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Truth {
    /// The true camera.
    pub camera: Camera,
    /// The true beam.
    pub beam: Beam,
    /// The true board poses (board to camera), per view.
    pub poses: Vec<crate::geometry::PoseRecord>,
    /// True range of the spot per view (mm).
    pub ranges_mm: Vec<f64>,
    /// True distorted spot pixel per view.
    pub spots_px: Vec<[f64; 2]>,
}

/// Named scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// The paper's Table 2 rig.
    Table2,
    /// A wide-angle barrel lens (l1 < 0), like the shared altimeter camera.
    WideAngle,
    /// The Table 2 camera with a beam tilted 5 degrees off the optical axis.
    TiltedBeam,
}

impl Rig {
    /// Paper Table 2: 1024x768, fu = fv = 850, (u0, v0) = (512, 384), e = (509, 380),
    /// (l1, l2) = (6.15e-7, 1.6e-13), beam along the optical axis 50 mm off in X, 10x7 inner
    /// corners of 15 mm.
    pub fn table2() -> Self {
        Self {
            image_size: [1024, 768],
            camera: Camera {
                intrinsics: Intrinsics::new(850.0, 850.0, 0.0, 512.0, 384.0),
                distortion: Distortion::Division(Division::new([509.0, 380.0], 6.15e-7, 1.6e-13)),
            },
            board: Board {
                cols: 10,
                rows: 7,
                square_mm: 15.0,
            },
            beam: Beam::new(Vector3::new(50.0, 0.0, 0.0), Vector3::z()),
            range_span: [250.0, 650.0],
            max_tilt_deg: 45.0,
            max_roll_deg: 30.0,
            margin_px: 5.0,
        }
    }

    /// The Table-2 rig at 1280x1024: same lens and focal length, principal point at the image
    /// centre, distortion centre 3-4 px off it as in Table 2 (the front-end's second image size).
    pub fn table2_1280() -> Self {
        let mut r = Self::table2();
        r.image_size = [1280, 1024];
        r.camera = Camera {
            intrinsics: Intrinsics::new(850.0, 850.0, 0.0, 640.0, 512.0),
            distortion: Distortion::Division(Division::new([637.0, 508.0], 6.15e-7, 1.6e-13)),
        };
        r
    }

    /// The paper's real system (Tables 3-5) as a simulated rig: 1280x1024, fu = fv = 1055, weak
    /// barrel distortion, beam at (0.5, 32.6, 1.86) mm along the optical axis, boards 0.3-1.5 m.
    pub fn table4() -> Self {
        let mut r = Self::table2();
        r.image_size = [1280, 1024];
        r.camera = Camera {
            intrinsics: Intrinsics::new(1055.0, 1055.0, 0.0, 640.0, 512.0),
            distortion: Distortion::Division(Division::new([636.0, 509.0], -2.0e-7, 0.0)),
        };
        r.beam = Beam::new(Vector3::new(0.5, 32.6, 1.86), Vector3::z());
        r.range_span = [300.0, 1500.0];
        r
    }

    /// A 640x480 wide-angle lens (f = 330 px, division l1 = -1.6e-6), 8x6 board of 38.7 mm,
    /// boards 0.5-2.7 m (issue 13's wide-angle invisible-beam rig; simulate it `invisible`).
    pub fn wide_invisible() -> Self {
        let mut r = Self::scenario(Scenario::WideAngle);
        r.camera = Camera {
            intrinsics: Intrinsics::new(330.0, 330.0, 0.0, 322.0, 238.0),
            distortion: Distortion::Division(Division::new([318.0, 243.0], -1.6e-6, 0.0)),
        };
        r.range_span = [500.0, 2700.0];
        r
    }

    /// An altimeter-like rig: the wide-angle camera with boards 0.3-4.5 m (simulate it
    /// `invisible`, with 15 mm range noise and [`quantise_ranges`] at 10 mm).
    pub fn altimeter() -> Self {
        let mut r = Self::wide_invisible();
        r.range_span = [300.0, 4500.0];
        r
    }

    /// The rig of a named scenario.
    pub fn scenario(s: Scenario) -> Self {
        match s {
            Scenario::Table2 => Self::table2(),
            Scenario::WideAngle => {
                let mut r = Self::table2();
                r.image_size = [640, 480];
                r.camera = Camera {
                    intrinsics: Intrinsics::new(300.0, 300.0, 0.0, 322.0, 238.0),
                    distortion: Distortion::Division(Division::new([318.0, 243.0], -1.6e-6, 0.0)),
                };
                r.board = Board {
                    cols: 8,
                    rows: 6,
                    square_mm: 38.7,
                };
                r.beam = Beam::new(Vector3::new(40.0, -30.0, 0.0), Vector3::z());
                r.range_span = [400.0, 1400.0];
                r
            }
            Scenario::TiltedBeam => {
                let mut r = Self::table2();
                let a = 5f64.to_radians();
                r.beam = Beam::new(
                    Vector3::new(50.0, 10.0, -5.0),
                    Vector3::new(-a.sin(), 0.0, a.cos()),
                );
                r
            }
        }
    }

    fn in_image(&self, p: &Vector2<f64>) -> bool {
        let m = self.margin_px;
        p.x >= m
            && p.y >= m
            && p.x <= self.image_size[0] as f64 - 1.0 - m
            && p.y <= self.image_size[1] as f64 - 1.0 - m
    }

    /// Sample one board pose with the whole grid in the image and the spot on the board.
    /// Returns the pose and the true range.
    pub fn sample_pose(&self, rng: &mut Pcg64) -> Option<(Pose, f64)> {
        let b = &self.board;
        let (w, h) = (
            (b.cols - 1) as f64 * b.square_mm,
            (b.rows - 1) as f64 * b.square_mm,
        );
        for _ in 0..1000 {
            let rho = rng.random_range(self.range_span[0]..=self.range_span[1]);
            let p = self.beam.point(rho);
            // tilt about a random in-plane axis, then roll about the board normal
            let tilt = rng.random_range(0.0..=self.max_tilt_deg).to_radians();
            let az = rng.random_range(0.0..std::f64::consts::TAU);
            let roll = rng
                .random_range(-self.max_roll_deg..=self.max_roll_deg)
                .to_radians();
            let axis = Vector3::new(az.cos(), az.sin(), 0.0);
            let r_tilt = cgr(&(axis * (tilt / 2.0).tan()));
            let r_roll = cgr(&(Vector3::z() * (roll / 2.0).tan()));
            let r = r_tilt * r_roll;
            // spot somewhere on the inner-corner area of the board
            let sx = rng.random_range(0.1 * w..=0.9 * w);
            let sy = rng.random_range(0.1 * h..=0.9 * h);
            let t = p - r * Vector3::new(sx, sy, 0.0);
            let pose = Pose { r, t };
            let ok = (0..b.len()).all(|i| {
                let pc = pose.apply(&b.point(i));
                pc.z > 1.0 && self.camera.project(&pc).is_some_and(|x| self.in_image(&x))
            });
            let spot_ok = self.camera.project(&p).is_some_and(|x| self.in_image(&x));
            if ok && spot_ok {
                return Some((pose, rho));
            }
        }
        None
    }

    /// Simulate `n` views with the given noise; spots visible unless `invisible`.
    pub fn simulate(
        &self,
        n: usize,
        noise: Noise,
        seed: u64,
        invisible: bool,
    ) -> Option<(Observations, Truth)> {
        let mut rng = Pcg64::seed_from_u64(seed);
        let gauss = |s: f64| Normal::new(0.0, s.max(0.0)).ok();
        let (gc, gs, gr) = (
            gauss(noise.corner_px)?,
            gauss(noise.spot_px)?,
            gauss(noise.range_mm)?,
        );
        let mut views = Vec::with_capacity(n);
        let mut truth = Truth {
            camera: self.camera,
            beam: self.beam,
            poses: vec![],
            ranges_mm: vec![],
            spots_px: vec![],
        };
        for k in 0..n {
            let (pose, rho) = self.sample_pose(&mut rng)?;
            let corners = (0..self.board.len())
                .map(|i| {
                    let x = self.camera.project(&pose.apply(&self.board.point(i)))?;
                    Some([x.x + gc.sample(&mut rng), x.y + gc.sample(&mut rng)])
                })
                .collect();
            let spot = self.camera.project(&self.beam.point(rho))?;
            let spot_noisy = [spot.x + gs.sample(&mut rng), spot.y + gs.sample(&mut rng)];
            views.push(View {
                name: format!("{:04}", k + 1),
                corners,
                laser_px: (!invisible).then_some(spot_noisy),
                range_mm: Some(rho + gr.sample(&mut rng)),
                laser_px_cov: None,
                scan_points: vec![],
            });
            truth.poses.push((&pose).into());
            truth.ranges_mm.push(rho);
            truth.spots_px.push([spot.x, spot.y]);
        }
        Some((
            Observations {
                image_size: self.image_size,
                board: self.board,
                views,
            },
            truth,
        ))
    }
}

/// Round every range to a multiple of `quantum_mm` (a reading's resolution).
pub fn quantise_ranges(obs: &mut Observations, quantum_mm: f64) {
    if quantum_mm > 0.0 {
        for v in &mut obs.views {
            if let Some(r) = v.range_mm.as_mut() {
                *r = (*r / quantum_mm).round() * quantum_mm;
            }
        }
    }
}
