//! Simulator of 2-D line-scan LRFs and multi-beam 3-D LiDARs looking at the same checkerboard as
//! the camera, inside a box-shaped room (so the board has to be found among walls, floor and
//! ceiling). Range noise is Gaussian along each ray; the ray directions are exact, so the true
//! point of any measured point is where its ray meets the true board plane (used by the
//! Cramer-Rao bound, [`super::cramer_rao`]).

use super::LrfKind;
use crate::camera::{Camera, Distortion, Division, Intrinsics};
use crate::geometry::rotation::cgr;
use crate::geometry::{Pose, PoseRecord};
use crate::obs::{Board, Observations, View};
use nalgebra::{Matrix3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// The scanning sensor.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Scanner {
    /// 2-D (one scan line in the laser's `z = 0` plane) or 3-D (rings).
    pub kind: LrfKind,
    /// Horizontal field of view (deg), centred on the laser's +x axis.
    pub fov_deg: f64,
    /// Angular step within a scan line (deg).
    pub step_deg: f64,
    /// 3-D: number of beams (rings), evenly spread over `vfov_deg`.
    pub beams: usize,
    /// 3-D: elevation span `[min, max]` (deg).
    pub vfov_deg: [f64; 2],
    /// Range noise (mm, 1 sigma, along the ray).
    pub noise_mm: f64,
    /// Longest range returned (mm); a ray hitting nothing nearer gives no point.
    pub max_range_mm: f64,
    /// Range model of the readings: measured = `range_scale * true + range_offset_mm`.
    #[serde(default = "one")]
    pub range_scale: f64,
    /// Range offset of the readings (mm; see `range_scale`).
    #[serde(default)]
    pub range_offset_mm: f64,
    /// 3-D: the rings' elevation table (deg); empty: `beams` evenly over `vfov_deg`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub elevations_deg: Vec<f64>,
    /// Beam divergence (mrad, full angle): a beam whose footprint straddles the board's edge
    /// returns a mixed range between the board and what lies behind (0: ideal thin beams).
    #[serde(default)]
    pub divergence_mrad: f64,
    /// A non-repetitive (Livox-like) scanner instead of rings: the rays of one frame follow a
    /// rosette ([`Rosette`]); `fov_deg`, `step_deg`, `beams` and the elevation table are then
    /// unused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rosette: Option<Rosette>,
}

/// Rosette scan pattern of a Livox-like scanner (two prisms turning in opposite directions): the
/// ray at time `t in [0, 1)` of a frame is off the laser's +x axis by
/// `a (cos 2 pi f1 t + cos 2 pi f2 t, sin 2 pi f1 t - sin 2 pi f2 t)` (azimuth, elevation),
/// `a = fov / 4`: dense at the centre, no rings, a different pattern in every frame when the
/// phase changes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Rosette {
    /// Circular field of view (deg, full angle).
    pub fov_deg: f64,
    /// Rays per frame.
    pub points: usize,
    /// Turns of the two prisms per frame.
    pub turns: [f64; 2],
}

fn one() -> f64 {
    1.0
}

/// A clutter object of the simulated room (laser frame, mm).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Obstacle {
    /// Axis-aligned box `[x_min, x_max, y_min, y_max, z_min, z_max]` (a table, a cabinet, a
    /// person-sized box).
    Box([f64; 6]),
    /// A flat rectangle (a board-sized panel, the board's own backing): centre, two in-plane
    /// half-axes.
    Panel {
        /// Centre (laser frame, mm).
        centre: [f64; 3],
        /// First in-plane half-axis (mm).
        half_u: [f64; 3],
        /// Second in-plane half-axis (mm).
        half_v: [f64; 3],
    },
}

impl Obstacle {
    /// Range along the unit ray `u` from the laser origin, if it hits.
    pub fn hit(&self, u: &Vector3<f64>) -> Option<f64> {
        match self {
            Obstacle::Box(b) => {
                let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
                for a in 0..3 {
                    let (lo, hi) = (b[2 * a], b[2 * a + 1]);
                    if u[a].abs() < 1e-12 {
                        if 0.0 < lo || 0.0 > hi {
                            return None;
                        }
                        continue;
                    }
                    let (mut s0, mut s1) = (lo / u[a], hi / u[a]);
                    if s0 > s1 {
                        std::mem::swap(&mut s0, &mut s1);
                    }
                    t0 = t0.max(s0);
                    t1 = t1.min(s1);
                }
                (t0 <= t1 && t0 > 0.0).then_some(t0)
            }
            Obstacle::Panel {
                centre,
                half_u,
                half_v,
            } => {
                let (c, a, b) = (
                    Vector3::from(*centre),
                    Vector3::from(*half_u),
                    Vector3::from(*half_v),
                );
                let n = a.cross(&b);
                let den = n.dot(u);
                if den.abs() < 1e-12 {
                    return None;
                }
                let s = n.dot(&c) / den;
                if s <= 0.0 {
                    return None;
                }
                let q = u * s - c;
                let (x, y) = (q.dot(&a) / a.norm_squared(), q.dot(&b) / b.norm_squared());
                (x.abs() <= 1.0 && y.abs() <= 1.0).then_some(s)
            }
        }
    }
}

impl Scanner {
    /// A Hokuyo-like 2-D scanner: 270 deg, 0.25 deg steps, 10 mm noise.
    pub fn line_scanner() -> Self {
        Self {
            kind: LrfKind::TwoD,
            fov_deg: 270.0,
            step_deg: 0.25,
            beams: 1,
            vfov_deg: [0.0, 0.0],
            noise_mm: 10.0,
            max_range_mm: 30_000.0,
            range_scale: 1.0,
            range_offset_mm: 0.0,
            elevations_deg: vec![],
            divergence_mrad: 0.0,
            rosette: None,
        }
    }
    /// A 360-degree 2-D scanner of a ground robot: 0.7 deg steps, 20 mm noise.
    pub fn line_scanner_360() -> Self {
        Self {
            fov_deg: 360.0,
            step_deg: 0.7,
            noise_mm: 20.0,
            divergence_mrad: 3.0,
            ..Self::line_scanner()
        }
    }
    /// Velodyne VLP-16: rings -15..15 deg every 2 deg, 0.2 deg azimuth steps, 20 mm noise,
    /// 3 mrad divergence.
    pub fn vlp16() -> Self {
        Self {
            noise_mm: 20.0,
            elevations_deg: (0..16).map(|k| -15.0 + 2.0 * k as f64).collect(),
            divergence_mrad: 3.0,
            ..Self::lidar16()
        }
    }
    /// Ouster OS1-64 (gen 1): 64 rings over -16.6..16.6 deg, 1024 columns (0.35 deg), 15 mm
    /// noise, 3 mrad divergence.
    pub fn os1_64() -> Self {
        Self {
            beams: 64,
            step_deg: 360.0 / 1024.0,
            vfov_deg: [-16.6, 16.6],
            noise_mm: 15.0,
            divergence_mrad: 3.0,
            ..Self::lidar16()
        }
    }
    /// A 16-beam LiDAR (VLP-16-like): 360 deg, 0.2 deg steps, +-15 deg, 10 mm noise
    /// (28 800 points per scan).
    pub fn lidar16() -> Self {
        Self {
            kind: LrfKind::ThreeD,
            fov_deg: 360.0,
            step_deg: 0.2,
            beams: 16,
            vfov_deg: [-15.0, 15.0],
            noise_mm: 10.0,
            max_range_mm: 100_000.0,
            range_scale: 1.0,
            range_offset_mm: 0.0,
            elevations_deg: vec![],
            divergence_mrad: 0.0,
            rosette: None,
        }
    }

    /// A Livox Mid-40-like non-repetitive scanner: 38.4 deg circular field of view, a rosette of
    /// 10 000 rays per frame (100 ms at 100 kHz), 20 mm noise, 3 mrad divergence.
    pub fn livox() -> Self {
        Self {
            noise_mm: 20.0,
            divergence_mrad: 3.0,
            rosette: Some(Rosette {
                fov_deg: 38.4,
                points: 10_000,
                turns: [73.1, 47.3],
            }),
            ..Self::lidar16()
        }
    }

    /// Rays per ring of [`Scanner::rays`] (rings are consecutive).
    /// A rosette scanner has one "ring": every ray of the frame.
    pub fn rays_per_ring(&self) -> usize {
        if let Some(r) = &self.rosette {
            return r.points.max(1);
        }
        ((self.fov_deg / self.step_deg).round() as usize).max(1)
    }

    /// Unit ray directions of one scan, in the laser frame.
    pub fn rays(&self) -> Vec<Vector3<f64>> {
        if let Some(r) = &self.rosette {
            let a = (r.fov_deg / 4.0).to_radians();
            let tau = std::f64::consts::TAU;
            return (0..r.points)
                .map(|k| {
                    let t = k as f64 / r.points as f64;
                    let (p1, p2) = (tau * r.turns[0] * t, tau * r.turns[1] * t);
                    let az = a * (p1.cos() + p2.cos());
                    let el = a * (p1.sin() - p2.sin());
                    let (se, ce) = el.sin_cos();
                    Vector3::new(ce * az.cos(), ce * az.sin(), se)
                })
                .collect();
        }
        let n = ((self.fov_deg / self.step_deg).round() as usize).max(1);
        let a0 = -self.fov_deg / 2.0;
        let elevations: Vec<f64> = if self.kind == LrfKind::TwoD || self.beams <= 1 {
            vec![0.0]
        } else if !self.elevations_deg.is_empty() {
            self.elevations_deg.clone()
        } else {
            (0..self.beams)
                .map(|k| {
                    self.vfov_deg[0]
                        + (self.vfov_deg[1] - self.vfov_deg[0]) * k as f64 / (self.beams - 1) as f64
                })
                .collect()
        };
        let mut out = Vec::with_capacity(n * elevations.len());
        for e in &elevations {
            let (se, ce) = e.to_radians().sin_cos();
            for k in 0..n {
                let a = (a0 + self.step_deg * k as f64).to_radians();
                out.push(Vector3::new(ce * a.cos(), ce * a.sin(), se));
            }
        }
        out
    }
}

/// Camera + scanner rig.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrfRig {
    /// Image width and height (px).
    pub image_size: [u32; 2],
    /// The true camera.
    pub camera: Camera,
    /// The checkerboard.
    pub board: Board,
    /// Physical board border beyond the printed squares (mm).
    pub board_margin_mm: f64,
    /// Laser to camera: `X_c = R X_l + t`.
    pub extrinsic: PoseRecord,
    /// The scanner.
    pub scanner: Scanner,
    /// Board centre distance from the camera (mm).
    pub distance_mm: [f64; 2],
    /// Maximum board tilt from facing the camera (deg).
    pub max_tilt_deg: f64,
    /// Maximum in-plane rotation of the board (deg).
    pub max_roll_deg: f64,
    /// Corners must stay this many pixels inside the image.
    pub margin_px: f64,
    /// Room walls in the laser frame: `[x_min, x_max, y_min, y_max, z_min (floor), z_max]` (mm).
    pub room_mm: [f64; 6],
    /// Minimum laser points on the board for a pose to be accepted.
    pub min_board_points: usize,
    /// Clutter in the room (tables, boxes, a second board-sized panel).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub clutter: Vec<Obstacle>,
    /// The board stands on a pole (a 40 mm square post from the board's lower edge to the floor).
    #[serde(default)]
    pub stand: bool,
    /// Every board vertical (normal perpendicular to the camera's y axis): the degenerate set of
    /// a horizontal 2-D scanner.
    #[serde(default)]
    pub vertical_boards: bool,
    /// Any board roll in `[-max_roll_deg, max_roll_deg]` plus, with this, 45 deg (a diamond).
    #[serde(default)]
    pub diamond: bool,
    /// A decoy: a second panel of the board's physical size, moved with the board in every view,
    /// displaced from it by this vector in the camera frame (mm). Its planes agree with the
    /// camera's boards under the extrinsic with `t - offset` as well as the board's under the true
    /// one: no geometry can tell them apart, a hint can (`--board-region`,
    /// `--initial-extrinsic`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decoy_offset_mm: Option<[f64; 3]>,
    /// 3-D: the board centre is placed at a horizontal image position uniform in this fraction
    /// of the image width (vertical: 0.2-0.8 of the height).
    #[serde(default = "centre_span")]
    pub centre_span: [f64; 2],
}

fn centre_span() -> [f64; 2] {
    [0.2, 0.8]
}

/// Ground truth of a simulated dataset.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LrfTruth {
    /// The true camera.
    pub camera: Camera,
    /// The true laser-to-camera extrinsic.
    pub extrinsic: PoseRecord,
    /// The true board-to-camera pose of each view.
    pub poses: Vec<PoseRecord>,
    /// Corner noise simulated (px, 1 sigma per axis).
    pub noise_corner_px: f64,
    /// Range noise simulated (mm, 1 sigma along the ray).
    pub noise_scan_mm: f64,
    /// Number of simulated points that hit the board, per view.
    pub board_hits: Vec<usize>,
    /// Number of rings (scan lines) with >= 3 visible points on the board, per view.
    #[serde(default)]
    pub board_rings: Vec<usize>,
}

/// Laser axes (x forward, y left, z up) in camera axes (x right, y down, z forward).
pub fn lidar_to_camera_axes() -> Matrix3<f64> {
    Matrix3::new(0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0)
}

impl LrfRig {
    /// A 1024x768 camera (fu = fv = 850, mild division distortion), an 8x6-inner-corner board of
    /// 50 mm squares (25 mm border), boards 1.0-2.5 m away, and the given scanner mounted
    /// 120 mm below and 60 mm beside the camera, rotated by a few degrees from the nominal axes.
    pub fn new(scanner: Scanner) -> Self {
        let r = cgr(&Vector3::new(0.02, -0.025, 0.012)) * lidar_to_camera_axes();
        Self {
            image_size: [1024, 768],
            camera: Camera {
                intrinsics: Intrinsics::new(850.0, 850.0, 0.0, 512.0, 384.0),
                distortion: Distortion::Division(Division::new([509.0, 380.0], 6.15e-7, 1.6e-13)),
            },
            board: Board {
                cols: 8,
                rows: 6,
                square_mm: 50.0,
            },
            board_margin_mm: 25.0,
            extrinsic: (&Pose {
                r,
                t: Vector3::new(60.0, 120.0, -40.0),
            })
                .into(),
            scanner,
            distance_mm: [1000.0, 2500.0],
            max_tilt_deg: 50.0,
            max_roll_deg: 25.0,
            margin_px: 5.0,
            room_mm: [-4000.0, 7000.0, -5000.0, 5000.0, -1300.0, 2200.0],
            min_board_points: 0,
            clutter: vec![],
            stand: false,
            vertical_boards: false,
            diamond: false,
            decoy_offset_mm: None,
            centre_span: centre_span(),
        }
    }

    /// A cluttered room for `scanner`: walls, floor and ceiling, two tables, two person-sized
    /// boxes, a cabinet and a second board-sized panel (the board's own size, on the floor
    /// against a box), and the board on a stand with a 60 mm backing border, any roll, diamonds
    /// included.
    pub fn cluttered(scanner: Scanner) -> Self {
        let mut r = Self::new(scanner);
        r.board_margin_mm = 60.0;
        r.stand = true;
        r.diamond = true;
        r.max_roll_deg = 45.0;
        let [w, h] = [
            (r.board.cols + 1) as f64 * r.board.square_mm + 2.0 * 10.0,
            (r.board.rows + 1) as f64 * r.board.square_mm + 2.0 * 10.0,
        ];
        r.clutter = vec![
            // tables (top slab and nothing under: legs are too thin to matter)
            Obstacle::Box([1500.0, 2300.0, 1800.0, 3000.0, -560.0, -520.0]),
            Obstacle::Box([-2500.0, -1500.0, -3000.0, -1800.0, -560.0, -520.0]),
            // person-sized boxes
            Obstacle::Box([3000.0, 3400.0, -2600.0, -2200.0, -1300.0, 500.0]),
            Obstacle::Box([-1200.0, -800.0, 2400.0, 2800.0, -1300.0, 500.0]),
            // cabinet against the back wall
            Obstacle::Box([6200.0, 7000.0, -1000.0, 1000.0, -1300.0, 700.0]),
            // a board-sized panel, standing, facing the sensors from the side
            Obstacle::Panel {
                centre: [2600.0, 2500.0, -300.0],
                half_u: [w / 2.0 * 0.6, -w / 2.0 * 0.8, 0.0],
                half_v: [0.0, 0.0, h / 2.0],
            },
        ];
        r
    }

    /// [`LrfRig::cluttered`] with far boards: the vlp16-odd board (7 x 5 inner corners of
    /// 95 mm on a 100 mm backing border) 2-8 m from the camera in a 14 m long room, so that a
    /// VLP-16 crosses it with as few as 3 rings 250-280 mm apart.
    pub fn far(scanner: Scanner) -> Self {
        let mut r = Self::cluttered(scanner);
        r.board = Board {
            cols: 7,
            rows: 5,
            square_mm: 95.0,
        };
        r.board_margin_mm = 100.0;
        // from 2 m: boards at 4-8 m alone (about 100 px wide) leave the camera's own calibration
        // (focal length against distance) undetermined, poses 1 m and 5 deg off
        r.distance_mm = [2000.0, 8000.0];
        r.max_tilt_deg = 40.0;
        r.room_mm[1] = 14_000.0;
        r.room_mm[2] = -7000.0;
        r.room_mm[3] = 7000.0;
        for o in &mut r.clutter {
            // the cabinet to the new back wall
            if let Obstacle::Box(b) = o {
                if b[0] > 6000.0 {
                    b[0] += 7000.0;
                    b[1] += 7000.0;
                }
            }
        }
        r
    }

    /// The camera image of a view: the board at `pose` rendered by [`crate::sim::render`] (the
    /// checker, a white margin one square wide, a textured background standing in for the room).
    #[cfg(feature = "detect")]
    pub fn render(&self, pose: &Pose, opts: &crate::sim::render::RenderOptions) -> image::RgbImage {
        let rig = crate::sim::Rig {
            image_size: self.image_size,
            camera: self.camera,
            board: self.board,
            beam: crate::laser::Beam::new(Vector3::zeros(), Vector3::z()),
            range_span: self.distance_mm,
            max_tilt_deg: self.max_tilt_deg,
            max_roll_deg: self.max_roll_deg,
            margin_px: self.margin_px,
        };
        crate::sim::render::render(&rig, pose, None, opts)
    }

    /// The scanner's kind.
    pub fn kind(&self) -> LrfKind {
        self.scanner.kind
    }

    /// Physical board rectangle in board coordinates: `[x0, x1, y0, y1]` (mm).
    pub fn board_rect(&self) -> [f64; 4] {
        let b = &self.board;
        let m = b.square_mm + self.board_margin_mm;
        [
            -m,
            (b.cols - 1) as f64 * b.square_mm + m,
            -m,
            (b.rows - 1) as f64 * b.square_mm + m,
        ]
    }

    fn room_hit(&self, u: &Vector3<f64>) -> Option<f64> {
        let r = &self.room_mm;
        let mut best = f64::INFINITY;
        for (axis, lo, hi) in [(0, r[0], r[1]), (1, r[2], r[3]), (2, r[4], r[5])] {
            let c = u[axis];
            if c.abs() < 1e-12 {
                continue;
            }
            let s = if c > 0.0 { hi / c } else { lo / c };
            if s > 0.0 && s < best {
                best = s;
            }
        }
        (best.is_finite() && best <= self.scanner.max_range_mm).then_some(best)
    }

    /// Range along laser ray `u` to the board with pose `pose` (camera frame), if it hits.
    fn board_hit(&self, pose: &Pose, u: &Vector3<f64>) -> Option<f64> {
        self.board_plane_hit(pose, u)
            .and_then(|(s, sd)| (sd >= 0.0).then_some(s))
    }

    /// Where laser ray `u` meets the board's plane: range and signed distance to the board's
    /// outline (> 0 inside).
    fn board_plane_hit(&self, pose: &Pose, u: &Vector3<f64>) -> Option<(f64, f64)> {
        let e = Pose::from(&self.extrinsic);
        let inv = pose.inverse();
        let o_b = inv.apply(&e.t);
        let v_b = inv.r * (e.r * u);
        if v_b.z.abs() < 1e-9 {
            return None;
        }
        let s = -o_b.z / v_b.z;
        if s <= 0.0 {
            return None;
        }
        let p = o_b + v_b * s;
        let [x0, x1, y0, y1] = self.board_rect();
        let (dx, dy) = ((x0 - p.x).max(p.x - x1), (y0 - p.y).max(p.y - y1));
        let sd = if dx <= 0.0 && dy <= 0.0 {
            -dx.max(dy)
        } else {
            -(dx.max(0.0).hypot(dy.max(0.0)))
        };
        Some((s, sd))
    }

    /// The stand of the board (laser frame box), if any: a 40 mm post from the board's lowest
    /// corner to the floor.
    fn stand_box(&self, pose: &Pose) -> Option<Obstacle> {
        if !self.stand {
            return None;
        }
        let e = Pose::from(&self.extrinsic);
        let inv = e.inverse();
        let [x0, x1, y0, y1] = self.board_rect();
        let low = [[x0, y0], [x0, y1], [x1, y0], [x1, y1]]
            .iter()
            .map(|c| inv.apply(&pose.apply(&Vector3::new(c[0], c[1], 0.0))))
            .min_by(|a, b| a.z.total_cmp(&b.z))?;
        let floor = self.room_mm[4];
        (low.z > floor).then_some(Obstacle::Box([
            low.x + 30.0,
            low.x + 70.0,
            low.y - 20.0,
            low.y + 20.0,
            floor,
            low.z,
        ]))
    }

    /// The decoy of [`LrfRig::decoy_offset_mm`] for the board at `pose` (laser frame).
    fn decoy_panel(&self, pose: &Pose) -> Option<Obstacle> {
        let off = Vector3::from(self.decoy_offset_mm?);
        let e = Pose::from(&self.extrinsic);
        let inv = e.inverse();
        let [x0, x1, y0, y1] = self.board_rect();
        let c = pose.apply(&Vector3::new(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0)) + off;
        let hu = inv.r * (pose.r * Vector3::x() * (0.5 * (x1 - x0)));
        let hv = inv.r * (pose.r * Vector3::y() * (0.5 * (y1 - y0)));
        let cl = inv.apply(&c);
        Some(Obstacle::Panel {
            centre: [cl.x, cl.y, cl.z],
            half_u: [hu.x, hu.y, hu.z],
            half_v: [hv.x, hv.y, hv.z],
        })
    }

    /// Range to the background (room, clutter, stand, decoy) along `u`.
    fn background_hit(
        &self,
        u: &Vector3<f64>,
        stand: Option<&Obstacle>,
        decoy: Option<&Obstacle>,
    ) -> Option<f64> {
        let mut best = self.room_hit(u);
        for o in self.clutter.iter().chain(stand).chain(decoy) {
            if let Some(s) = o.hit(u) {
                if best.is_none_or(|b| s < b) {
                    best = Some(s);
                }
            }
        }
        best
    }

    fn in_image(&self, p: &Vector2<f64>) -> bool {
        let m = self.margin_px;
        p.x >= m
            && p.y >= m
            && p.x <= self.image_size[0] as f64 - 1.0 - m
            && p.y <= self.image_size[1] as f64 - 1.0 - m
    }

    /// Sample a board pose seen whole by the camera and hit by at least `min_hits` laser rays.
    fn sample_pose(&self, rng: &mut Pcg64, rays: &[Vector3<f64>], min_hits: usize) -> Option<Pose> {
        let b = &self.board;
        let c = Vector3::new(
            (b.cols - 1) as f64 * b.square_mm / 2.0,
            (b.rows - 1) as f64 * b.square_mm / 2.0,
            0.0,
        );
        let e = Pose::from(&self.extrinsic);
        let k = &self.camera.intrinsics;
        for _ in 0..2000 {
            let dist = rng.random_range(self.distance_mm[0]..=self.distance_mm[1]);
            // board centre: on the scan plane for a 2-D scanner, anywhere in view for a 3-D one
            let centre = if self.kind() == LrfKind::TwoD {
                let az = rng.random_range(-0.5..0.5f64);
                let dir_l = Vector3::new(az.cos(), az.sin(), 0.0);
                let p = e.r * (dir_l * dist) + e.t;
                p + e.r * Vector3::z() * rng.random_range(-0.2..0.2) * b.square_mm * (b.rows as f64)
            } else {
                let [u0, u1] = self.centre_span;
                let u = rng.random_range(u0..u1.max(u0 + 1e-9)) * self.image_size[0] as f64;
                let v = rng.random_range(0.2..0.8) * self.image_size[1] as f64;
                let ray = Vector3::new((u - k.u0) / k.fu, (v - k.v0) / k.fv, 1.0).normalize();
                ray * dist
            };
            // face the camera, then tilt and roll
            let zc = if self.vertical_boards {
                Vector3::new(centre.x, 0.0, centre.z).normalize()
            } else {
                centre.normalize()
            };
            let xc = Vector3::y().cross(&zc).normalize();
            let yc = zc.cross(&xc);
            let face = Matrix3::from_columns(&[xc, yc, zc]);
            let tilt = rng.random_range(0.0..=self.max_tilt_deg).to_radians();
            let az = rng.random_range(0.0..std::f64::consts::TAU);
            let roll = if self.diamond && rng.random_bool(0.5) {
                45f64.to_radians() * if rng.random_bool(0.5) { 1.0 } else { -1.0 }
            } else {
                rng.random_range(-self.max_roll_deg..=self.max_roll_deg)
                    .to_radians()
            };
            // a vertical board only turns about the vertical (camera y) axis
            let axis = if self.vertical_boards {
                Vector3::y()
            } else {
                Vector3::new(az.cos(), az.sin(), 0.0)
            };
            let r = face
                * cgr(&(axis * (tilt / 2.0).tan()))
                * cgr(&(Vector3::z() * (roll / 2.0).tan()));
            let pose = Pose {
                r,
                t: centre - r * c,
            };
            let ok = (0..b.len()).all(|i| {
                let pc = pose.apply(&b.point(i));
                pc.z > 1.0 && self.camera.project(&pc).is_some_and(|x| self.in_image(&x))
            });
            if !ok {
                continue;
            }
            let hits = rays
                .iter()
                .filter(|u| self.board_hit(&pose, u).is_some())
                .count();
            if hits >= min_hits {
                return Some(pose);
            }
        }
        None
    }

    /// One scan (laser frame, mm) with the board at `pose` (`None`: the board is not in the
    /// room): the points, how many hit the board and the number of rings with >= 3 board hits.
    pub fn scan(
        &self,
        pose: Option<&Pose>,
        rays: &[Vector3<f64>],
        gr: &Normal<f64>,
        rng: &mut Pcg64,
    ) -> (Vec<[f64; 3]>, usize, usize) {
        let mut pts = Vec::with_capacity(rays.len());
        let mut hits = 0;
        let stand = pose.and_then(|p| self.stand_box(p));
        let decoy = pose.and_then(|p| self.decoy_panel(p));
        let half_div = 0.5e-3 * self.scanner.divergence_mrad;
        let n_rings = (rays.len() / self.scanner.rays_per_ring()).max(1);
        let mut ring_hits = vec![0usize; n_rings];
        for (ri, u) in rays.iter().enumerate() {
            let bp = pose.and_then(|p| self.board_plane_hit(p, u));
            let rr = self.background_hit(u, stand.as_ref(), decoy.as_ref());
            let front = |b: f64| rr.is_none_or(|r| b < r);
            let range = match bp {
                Some((b, sd)) if sd >= 0.0 && front(b) => {
                    hits += 1;
                    ring_hits[(ri / self.scanner.rays_per_ring()).min(n_rings - 1)] += 1;
                    // footprint straddling the edge: a mixed return
                    let rf = b * half_div;
                    match rr {
                        Some(r) if sd < rf => {
                            let f = 0.5 * (1.0 - sd / rf);
                            (1.0 - f) * b + f * r
                        }
                        _ => b,
                    }
                }
                Some((b, sd)) if sd < 0.0 && front(b) && -sd < b * half_div => {
                    let rf = b * half_div;
                    let f = 0.5 * (1.0 + sd / rf);
                    match rr {
                        Some(r) => (1.0 - f) * r + f * b,
                        None => continue,
                    }
                }
                _ => match rr {
                    Some(r) => r,
                    None => continue,
                },
            };
            let m =
                self.scanner.range_scale * range + self.scanner.range_offset_mm + gr.sample(rng);
            pts.push([u.x * m, u.y * m, u.z * m]);
        }
        (pts, hits, ring_hits.iter().filter(|&&h| h >= 3).count())
    }

    /// Simulate `n` views: corners with `corner_px` noise and a whole-scene scan per view
    /// (board + room) with the scanner's range noise, in the laser frame (mm). Deterministic.
    pub fn simulate(
        &self,
        n: usize,
        corner_px: f64,
        seed: u64,
    ) -> Option<(Observations, LrfTruth)> {
        let mut rng = Pcg64::seed_from_u64(seed);
        let gc = Normal::new(0.0, corner_px.max(0.0)).ok()?;
        let gr = Normal::new(0.0, self.scanner.noise_mm.max(0.0)).ok()?;
        let rays = self.scanner.rays();
        let min_hits = if self.min_board_points > 0 {
            self.min_board_points
        } else if self.kind() == LrfKind::TwoD {
            15
        } else {
            60
        };
        let mut views = Vec::with_capacity(n);
        let mut truth = LrfTruth {
            camera: self.camera,
            extrinsic: self.extrinsic,
            poses: vec![],
            noise_corner_px: corner_px,
            noise_scan_mm: self.scanner.noise_mm,
            board_hits: vec![],
            board_rings: vec![],
        };
        for k in 0..n {
            let pose = self.sample_pose(&mut rng, &rays, min_hits)?;
            let corners = (0..self.board.len())
                .map(|i| {
                    let x = self.camera.project(&pose.apply(&self.board.point(i)))?;
                    Some([x.x + gc.sample(&mut rng), x.y + gc.sample(&mut rng)])
                })
                .collect();
            let (pts, hits, rings) = self.scan(Some(&pose), &rays, &gr, &mut rng);
            views.push(View {
                name: format!("{:04}", k + 1),
                corners,
                laser_px: None,
                range_mm: None,
                laser_px_cov: None,
                scan_points: pts,
            });
            truth.poses.push((&pose).into());
            truth.board_hits.push(hits);
            truth.board_rings.push(rings);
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
