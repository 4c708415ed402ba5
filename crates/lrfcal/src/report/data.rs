//! What the report plots, extracted from a [`Calibration`] (and the observations when given).

use crate::calib::Calibration;
use crate::geometry::Pose;
use crate::obs::Observations;
use nalgebra::{Vector2, Vector3};

/// Observed corner pixels of one view.
pub struct ViewCorners {
    /// Index of the view in the observations.
    pub view: usize,
    /// The calibration used the view.
    pub used: bool,
    /// Its corners (px).
    pub px: Vec<[f64; 2]>,
}

/// Corner pixels per view: the observations when given (every view, used or not), otherwise the
/// used views' corners rebuilt as `projection(pose, board point) - residual` (residual =
/// predicted - observed).
pub fn corners(cal: &Calibration, obs: Option<&Observations>) -> Vec<ViewCorners> {
    if let Some(o) = obs {
        return o
            .views
            .iter()
            .enumerate()
            .map(|(i, v)| ViewCorners {
                view: i,
                used: cal
                    .views
                    .iter()
                    .find(|r| r.name == v.name)
                    .is_some_and(|r| r.used),
                px: v.corners.iter().flatten().copied().collect(),
            })
            .collect();
    }
    let cam = cal.camera();
    cal.views
        .iter()
        .enumerate()
        .filter_map(|(i, v)| {
            let pose = Pose::from(v.pose.as_ref()?);
            let px = v
                .residuals
                .iter()
                .filter_map(|r| {
                    let j = r[0] as usize;
                    if j >= cal.board.len() {
                        return None;
                    }
                    let x = cam.project(&pose.apply(&cal.board.point(j)))?;
                    Some([x.x - r[1], x.y - r[2]])
                })
                .collect();
            Some(ViewCorners {
                view: i,
                used: v.used,
                px,
            })
        })
        .collect()
}

/// Corner counts on a `nx` x `ny` grid of image cells (used views only).
pub struct Coverage {
    /// Cells across.
    pub nx: usize,
    /// Cells down.
    pub ny: usize,
    /// Corners per cell, row-major.
    pub counts: Vec<usize>,
}

impl Coverage {
    /// Count the corners of the used views of an image of `size`.
    pub fn of(size: [u32; 2], corners: &[ViewCorners], nx: usize, ny: usize) -> Self {
        let mut counts = vec![0; nx * ny];
        let (w, h) = (size[0] as f64, size[1] as f64);
        for v in corners.iter().filter(|v| v.used) {
            for p in &v.px {
                let i = ((p[0] + 0.5) / w * nx as f64).floor();
                let j = ((p[1] + 0.5) / h * ny as f64).floor();
                if i >= 0.0 && j >= 0.0 && (i as usize) < nx && (j as usize) < ny {
                    counts[j as usize * nx + i as usize] += 1;
                }
            }
        }
        Self { nx, ny, counts }
    }

    /// Cell `(i, j)` lies on the image border.
    pub fn is_border(&self, i: usize, j: usize) -> bool {
        i == 0 || j == 0 || i + 1 == self.nx || j + 1 == self.ny
    }

    /// `(empty cells, empty border cells, border cells)`.
    pub fn empty(&self) -> (usize, usize, usize) {
        let mut e = 0;
        let mut eb = 0;
        let mut b = 0;
        for j in 0..self.ny {
            for i in 0..self.nx {
                let border = self.is_border(i, j);
                b += border as usize;
                if self.counts[j * self.nx + i] == 0 {
                    e += 1;
                    eb += border as usize;
                }
            }
        }
        (e, eb, b)
    }
}

/// Distortion displacement `undistort(px) - px` on a grid of distorted pixels (`None` where the
/// model is undefined).
pub struct Field {
    /// Grid points across.
    pub nx: usize,
    /// Grid points down.
    pub ny: usize,
    /// The distorted pixels of the grid, row-major.
    pub px: Vec<Vector2<f64>>,
    /// `undistort(px) - px` per grid point.
    pub disp: Vec<Option<Vector2<f64>>>,
}

impl Field {
    /// The field of `cal` on a `nx` x `ny` grid spanning the image.
    pub fn of(cal: &Calibration, nx: usize, ny: usize) -> Self {
        let cam = cal.camera();
        let [w, h] = cal.camera.image_size;
        let (w, h) = (w as f64 - 1.0, h as f64 - 1.0);
        let mut px = Vec::with_capacity(nx * ny);
        let mut disp = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let p = Vector2::new(
                    w * i as f64 / (nx - 1) as f64,
                    h * j as f64 / (ny - 1) as f64,
                );
                disp.push(cam.undistort(&p).map(|u| u - p).filter(|d| d.x.is_finite()));
                px.push(p);
            }
        }
        Self { nx, ny, px, disp }
    }

    /// Largest displacement (px).
    pub fn max_norm(&self) -> f64 {
        self.disp
            .iter()
            .flatten()
            .map(|d| d.norm())
            .fold(0.0, f64::max)
    }

    /// Iso-lines of `|disp|` at `level` by marching squares: line segments in pixels.
    pub fn contour(&self, level: f64) -> Vec<[(f64, f64); 2]> {
        let val = |i: usize, j: usize| self.disp[j * self.nx + i].map(|d| d.norm());
        let pt = |i: usize, j: usize| self.px[j * self.nx + i];
        let mut segs = Vec::new();
        for j in 0..self.ny - 1 {
            for i in 0..self.nx - 1 {
                let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                let v: Option<Vec<f64>> = c.iter().map(|&(a, b)| val(a, b)).collect();
                let Some(v) = v else { continue };
                // crossing points on the 4 edges
                let mut cross = Vec::new();
                for e in 0..4 {
                    let (a, b) = (e, (e + 1) % 4);
                    if (v[a] - level) * (v[b] - level) < 0.0 {
                        let t = (level - v[a]) / (v[b] - v[a]);
                        let pa = pt(c[a].0, c[a].1);
                        let pb = pt(c[b].0, c[b].1);
                        let p = pa + (pb - pa) * t;
                        cross.push((p.x, p.y));
                    }
                }
                if cross.len() == 2 {
                    segs.push([cross[0], cross[1]]);
                } else if cross.len() == 4 {
                    segs.push([cross[0], cross[1]]);
                    segs.push([cross[2], cross[3]]);
                }
            }
        }
        segs
    }
}

/// Scene of the paper's Figure 10 in the camera frame (mm).
pub struct Scene {
    /// Board outlines (closed polygons), per used view.
    pub boards: Vec<(usize, Vec<Vector3<f64>>)>,
    /// Beam segment from its origin to past the farthest spot.
    pub beam: Option<[Vector3<f64>; 2]>,
    /// Spot 3-D points per view with a range.
    pub spots: Vec<(usize, Vector3<f64>)>,
    /// Camera frustum edges (apex at the origin).
    pub frustum: Vec<[Vector3<f64>; 2]>,
}

impl Scene {
    /// The scene of `cal` (boards, beam, spots, frustum).
    pub fn of(cal: &Calibration) -> Self {
        let b = &cal.board;
        let (w, h) = (
            (b.cols.max(2) - 1) as f64 * b.square_mm,
            (b.rows.max(2) - 1) as f64 * b.square_mm,
        );
        let corners = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(w, 0.0, 0.0),
            Vector3::new(w, h, 0.0),
            Vector3::new(0.0, h, 0.0),
            Vector3::new(0.0, 0.0, 0.0),
        ];
        let boards: Vec<_> = cal
            .views
            .iter()
            .enumerate()
            .filter_map(|(i, v)| {
                let p = Pose::from(v.pose.as_ref()?);
                Some((i, corners.iter().map(|c| p.apply(c)).collect::<Vec<_>>()))
            })
            .collect();
        let spots: Vec<_> = cal
            .views
            .iter()
            .enumerate()
            .filter(|(_, v)| v.used)
            .filter_map(|(i, v)| Some((i, cal.laser_point(v.range_mm?)?)))
            .collect();
        let max_depth = boards
            .iter()
            .flat_map(|(_, c)| c.iter().map(|p| p.z))
            .chain(spots.iter().map(|(_, p)| p.z))
            .fold(100.0, f64::max);
        let beam = cal.beam().map(|bm| {
            let far = spots
                .iter()
                .map(|(_, p)| (p - bm.origin).dot(&bm.direction))
                .fold(max_depth, f64::max);
            [bm.origin, bm.point(far * 1.1)]
        });
        // frustum: rays of the four image corners to a quarter of the scene depth
        let cam = cal.camera();
        let [iw, ih] = cal.camera.image_size;
        let d = 0.25 * max_depth;
        let rc: Vec<Vector3<f64>> = [
            (0.0, 0.0),
            (iw as f64 - 1.0, 0.0),
            (iw as f64 - 1.0, ih as f64 - 1.0),
            (0.0, ih as f64 - 1.0),
        ]
        .iter()
        .map(|&(u, v)| {
            let r = cam
                .ray(&nalgebra::Vector2::new(u, v))
                .unwrap_or_else(|| cal.camera().intrinsics.ray(&nalgebra::Vector2::new(u, v)));
            r / r.z * d
        })
        .collect();
        let mut frustum = Vec::new();
        for k in 0..4 {
            frustum.push([Vector3::zeros(), rc[k]]);
            frustum.push([rc[k], rc[(k + 1) % 4]]);
        }
        Self {
            boards,
            beam,
            spots,
            frustum,
        }
    }
}

/// Axis ranges with equal scale in a `w` x `h` plot area, around `[x0, x1] x [y0, y1]`.
pub(super) fn equal_aspect(x: [f64; 2], y: [f64; 2], w: f64, h: f64) -> ([f64; 2], [f64; 2]) {
    let (cx, cy) = ((x[0] + x[1]) / 2.0, (y[0] + y[1]) / 2.0);
    let (mut dx, mut dy) = ((x[1] - x[0]).max(1e-6), (y[1] - y[0]).max(1e-6));
    if dx / dy > w / h {
        dy = dx * h / w;
    } else {
        dx = dy * w / h;
    }
    (
        [cx - dx / 2.0, cx + dx / 2.0],
        [cy - dy / 2.0, cy + dy / 2.0],
    )
}

/// The bounding box `([x0, x1], [y0, y1])` of the finite points; `None` without one.
pub(super) fn bounds(pts: impl Iterator<Item = (f64, f64)>) -> Option<([f64; 2], [f64; 2])> {
    let mut b: Option<([f64; 2], [f64; 2])> = None;
    for (x, y) in pts.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        let e = b.get_or_insert(([x, x], [y, y]));
        e.0[0] = e.0[0].min(x);
        e.0[1] = e.0[1].max(x);
        e.1[0] = e.1[0].min(y);
        e.1[1] = e.1[1].max(y);
    }
    b
}
