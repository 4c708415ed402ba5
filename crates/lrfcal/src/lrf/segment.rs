//! Finding the board in a scan.
//!
//! * 2-D: the scan is ordered by bearing, cut at range jumps into runs, and each run is split
//!   into straight segments (iterative end-point fit, then a total-least-squares line per
//!   segment). Segments as long as a chord of the board are candidates.
//! * 3-D: plane regions are grown from locally planar seeds over a voxel grid (neighbours within
//!   `cluster_mm`, points within the inlier threshold of the region's plane); growth stops once a
//!   region is larger than the board can be (walls, floor). Regions whose in-plane extent fits the
//!   board are candidates.
//!
//! Which candidate is the board is decided across views by the extrinsic they imply
//! (`lrf::select`); a user [`Region`] restricts the points looked at.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A user region of the scan (laser frame, mm / degrees): points outside are ignored.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Bearing span `[from, to]` in degrees about the laser z axis (atan2(y, x)); `from > to`
    /// wraps through 180.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<[f64; 2]>,
    /// Axis-aligned box `[xmin, xmax, ymin, ymax, zmin, zmax]` (mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub box_mm: Option<[f64; 6]>,
}

impl Region {
    /// Whether the point `p` (scanner frame, mm) is inside every limit given (boundaries
    /// included; an angle range `[a, b]` with `a > b` wraps through 180 deg).
    pub fn contains(&self, p: &[f64; 3]) -> bool {
        if let Some([a, b]) = self.angle_deg {
            let t = p[1].atan2(p[0]).to_degrees();
            let inside = if a <= b {
                t >= a && t <= b
            } else {
                t >= a || t <= b
            };
            if !inside {
                return false;
            }
        }
        if let Some(b) = self.box_mm {
            if p[0] < b[0]
                || p[0] > b[1]
                || p[1] < b[2]
                || p[1] > b[3]
                || p[2] < b[4]
                || p[2] > b[5]
            {
                return false;
            }
        }
        true
    }

    /// No limit given (every point inside).
    pub fn is_empty(&self) -> bool {
        self.angle_deg.is_none() && self.box_mm.is_none()
    }
}

/// Size gate of the board (mm).
#[derive(Clone, Copy, Debug)]
pub struct Gate {
    /// Printed pattern `[long, short]` side (the outer squares' edges).
    pub pattern: [f64; 2],
    /// Largest the physical board can be `[long, short]`.
    pub max: [f64; 2],
}

impl Gate {
    /// Diagonal of the largest physical board (mm): no two board points are farther apart.
    pub fn diag_max(&self) -> f64 {
        self.max[0].hypot(self.max[1])
    }
}

/// A planar (3-D) or straight (2-D) piece of a scan that could be the board.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Indices into the scan's points.
    pub indices: Vec<usize>,
    /// 3-D: unit plane normal pointing away from the sensor; 2-D: the in-plane line normal.
    pub normal: Vector3<f64>,
    /// `normal . p = offset` (> 0).
    pub offset: f64,
    /// Mean of the points (scanner frame, mm).
    pub centroid: Vector3<f64>,
    /// In-plane extent `[long, short]` (2-D: `[length, 0]`).
    pub extent: [f64; 2],
    /// RMS distance of the points to the fitted plane / line (mm).
    pub rms: f64,
}

fn v3(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

/// Plane fit result: centroid, unit normal, eigenvalues ascending, axes (columns, same order).
pub type PlaneFit = (Vector3<f64>, Vector3<f64>, [f64; 3], Matrix3<f64>);

/// Plane fit by PCA: `(centroid, unit normal, eigenvalues ascending)`.
pub fn fit_plane(pts: &[Vector3<f64>]) -> Option<PlaneFit> {
    if pts.len() < 3 {
        return None;
    }
    let (c, mut m) = crate::geometry::lines::centred_scatter(pts);
    m /= pts.len() as f64;
    let e = m.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let vals = idx.map(|i| e.eigenvalues[i].max(0.0));
    let axes = Matrix3::from_columns(&idx.map(|i| e.eigenvectors.column(i).into_owned()));
    Some((c, axes.column(0).into_owned(), vals, axes))
}

fn percentile_span(mut v: Vec<f64>, lo: f64) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len() - 1;
    let a = v[((lo * n as f64).round() as usize).min(n)];
    let b = v[(((1.0 - lo) * n as f64).round() as usize).min(n)];
    b - a
}

/// Build a candidate from points (plane fit, orientation, extent); `None` if degenerate.
pub fn make_candidate(
    points: &[[f64; 3]],
    indices: Vec<usize>,
    planar_2d: bool,
) -> Option<Candidate> {
    let pts: Vec<Vector3<f64>> = indices.iter().map(|&i| v3(&points[i])).collect();
    let (c, mut n, vals, axes) = if planar_2d {
        // line in the xy plane: normal in-plane
        let p2: Vec<Vector3<f64>> = pts.iter().map(|p| Vector3::new(p.x, p.y, 0.0)).collect();
        let c = p2.iter().fold(Vector3::zeros(), |a, p| a + p) / p2.len() as f64;
        let mut m = nalgebra::Matrix2::zeros();
        for p in &p2 {
            let d = nalgebra::Vector2::new(p.x - c.x, p.y - c.y);
            m += d * d.transpose();
        }
        m /= p2.len() as f64;
        let e = m.symmetric_eigen();
        let (i0, i1) = if e.eigenvalues[0] < e.eigenvalues[1] {
            (0, 1)
        } else {
            (1, 0)
        };
        let nv = Vector3::new(e.eigenvectors[(0, i0)], e.eigenvectors[(1, i0)], 0.0);
        let dv = Vector3::new(e.eigenvectors[(0, i1)], e.eigenvectors[(1, i1)], 0.0);
        let vals = [e.eigenvalues[i0].max(0.0), e.eigenvalues[i1].max(0.0), 0.0];
        (c, nv, vals, Matrix3::from_columns(&[nv, dv, Vector3::z()]))
    } else {
        fit_plane(&pts)?
    };
    let mut offset = n.dot(&c);
    if offset < 0.0 {
        n = -n;
        offset = -offset;
    }
    let a1 = axes.column(if planar_2d { 1 } else { 2 }).into_owned();
    let a2 = axes.column(1).into_owned();
    let l1 = percentile_span(pts.iter().map(|p| a1.dot(&(p - c))).collect(), 0.01);
    let l2 = if planar_2d {
        0.0
    } else {
        percentile_span(pts.iter().map(|p| a2.dot(&(p - c))).collect(), 0.01)
    };
    Some(Candidate {
        indices,
        normal: n,
        offset,
        centroid: c,
        extent: [l1.max(l2), l1.min(l2)],
        rms: vals[0].sqrt(),
    })
}

/// 2-D candidates. `sigma` is the prior range noise (mm).
pub fn candidates_2d(
    points: &[[f64; 3]],
    keep: &[bool],
    gate: &Gate,
    sigma: f64,
) -> Vec<Candidate> {
    let mut order: Vec<(f64, usize)> = (0..points.len())
        .filter(|&i| keep[i])
        .map(|i| (points[i][1].atan2(points[i][0]), i))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    if order.len() < 5 {
        return vec![];
    }
    let mut steps: Vec<f64> = order
        .windows(2)
        .map(|w| w[1].0 - w[0].0)
        .filter(|d| *d > 1e-9)
        .collect();
    let dth = crate::stats::median_mut(&mut steps)
        .unwrap_or(0.01)
        .max(1e-5);
    let range = |i: usize| points[i][0].hypot(points[i][1]);
    // runs
    let mut runs: Vec<Vec<usize>> = vec![];
    let mut cur = vec![order[0].1];
    for w in order.windows(2) {
        let (a, b) = (w[0].1, w[1].1);
        let d = (points[a][0] - points[b][0]).hypot(points[a][1] - points[b][1]);
        let r = range(a).min(range(b));
        let jump = (6.0 * r * dth + 6.0 * sigma).max(50.0);
        if d > jump || w[1].0 - w[0].0 > 4.0 * dth {
            runs.push(std::mem::take(&mut cur));
        }
        cur.push(b);
    }
    runs.push(cur);
    let thr = (3.0 * sigma).max(10.0) + 5.0;
    let mut segs: Vec<Vec<usize>> = vec![];
    for run in runs {
        split_run(points, &run, thr, &mut segs);
    }
    let min_len = 0.35 * gate.pattern[1];
    let max_len = 1.05 * gate.diag_max() + 50.0;
    segs.into_iter()
        .filter(|s| s.len() >= 6)
        .filter_map(|s| make_candidate(points, s, true))
        .filter(|c| c.extent[0] >= min_len && c.extent[0] <= max_len && c.rms <= thr)
        .collect()
}

/// Iterative end-point fit: split at the point farthest from the chord until all are within `thr`.
fn split_run(points: &[[f64; 3]], run: &[usize], thr: f64, out: &mut Vec<Vec<usize>>) {
    if run.len() < 6 {
        if !run.is_empty() {
            out.push(run.to_vec());
        }
        return;
    }
    let a = points[run[0]];
    let b = points[run[run.len() - 1]];
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l = dx.hypot(dy).max(1e-9);
    let (mut worst, mut wi) = (0.0, 0);
    for (k, &i) in run.iter().enumerate() {
        let p = points[i];
        let d = ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / l;
        if d > worst {
            worst = d;
            wi = k;
        }
    }
    if worst > thr && wi > 0 && wi < run.len() - 1 {
        split_run(points, &run[..=wi], thr, out);
        split_run(points, &run[wi + 1..], thr, out);
    } else {
        out.push(run.to_vec());
    }
}

/// Fast hasher for packed cell keys (splitmix64): SipHash dominated the
/// region growing's profile.
#[derive(Default, Clone, Copy)]
struct CellHasher(u64);

impl std::hash::Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ b as u64).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u64(&mut self, x: u64) {
        // splitmix64 finaliser: every key bit reaches the low (bucket) and high (tag) bits
        let mut z = (self.0 ^ x).wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        self.0 = z ^ (z >> 31);
    }
}

type CellMap = HashMap<u64, u32, std::hash::BuildHasherDefault<CellHasher>>;

/// Voxel grid: the kept points sorted by cell (CSR layout), cells found by a fast hash. Each
/// cell's unclaimed points are kept at the front of its slice (`live` of them) so that the region
/// growing visits only points it may still add.
struct Grid {
    cell: f64,
    /// cell key -> cell id
    map: CellMap,
    /// cell id -> (start, end) into `idx`
    cells: Vec<(u32, u32)>,
    live: Vec<u32>,
    idx: Vec<u32>,
    /// point -> position in `idx` (u32::MAX: not kept)
    pos: Vec<u32>,
    cell_of: Vec<u32>,
}

fn pack(k: (i32, i32, i32)) -> u64 {
    let f = |v: i32| (v as i64 + (1 << 20)) as u64 & 0x1f_ffff;
    (f(k.0) << 42) | (f(k.1) << 21) | f(k.2)
}

impl Grid {
    fn key(&self, p: &[f64; 3]) -> (i32, i32, i32) {
        (
            (p[0] / self.cell).floor() as i32,
            (p[1] / self.cell).floor() as i32,
            (p[2] / self.cell).floor() as i32,
        )
    }
    fn new(points: &[[f64; 3]], keep: &[bool], cell: f64) -> Self {
        let mut g = Grid {
            cell,
            map: CellMap::default(),
            cells: vec![],
            live: vec![],
            idx: vec![],
            pos: vec![u32::MAX; points.len()],
            cell_of: vec![u32::MAX; points.len()],
        };
        let mut keyed: Vec<(u64, u32)> = points
            .iter()
            .enumerate()
            .filter(|(i, _)| keep[*i])
            .map(|(i, p)| (pack(g.key(p)), i as u32))
            .collect();
        keyed.sort_unstable();
        g.idx = keyed.iter().map(|x| x.1).collect();
        let mut s = 0;
        while s < keyed.len() {
            let mut e = s + 1;
            while e < keyed.len() && keyed[e].0 == keyed[s].0 {
                e += 1;
            }
            let id = g.cells.len() as u32;
            g.map.insert(keyed[s].0, id);
            g.cells.push((s as u32, e as u32));
            g.live.push((e - s) as u32);
            for k in s..e {
                g.pos[keyed[k].1 as usize] = k as u32;
                g.cell_of[keyed[k].1 as usize] = id;
            }
            s = e;
        }
        g
    }
    /// Mark point `j` claimed: it is no longer returned by [`Grid::near_live`].
    fn claim(&mut self, j: usize) {
        let c = self.cell_of[j];
        if c == u32::MAX {
            return;
        }
        let (a, _) = self.cells[c as usize];
        let p = self.pos[j] as usize;
        let live = self.live[c as usize] as usize;
        if p >= a as usize + live {
            return; // already claimed
        }
        let last = a as usize + live - 1;
        let other = self.idx[last] as usize;
        self.idx.swap(p, last);
        self.pos[other] = p as u32;
        self.pos[j] = last as u32;
        self.live[c as usize] -= 1;
    }
    /// Points within `r` of `p` (r <= cell * reach); `live_only`: unclaimed points only.
    fn near_impl(
        &self,
        points: &[[f64; 3]],
        p: &[f64; 3],
        r: f64,
        live_only: bool,
        out: &mut Vec<u32>,
    ) {
        out.clear();
        let reach = (r / self.cell).ceil() as i32;
        let (kx, ky, kz) = self.key(p);
        let r2 = r * r;
        for dx in -reach..=reach {
            for dy in -reach..=reach {
                for dz in -reach..=reach {
                    if let Some(&c) = self.map.get(&pack((kx + dx, ky + dy, kz + dz))) {
                        let (a, b) = self.cells[c as usize];
                        let b = if live_only {
                            a + self.live[c as usize]
                        } else {
                            b
                        };
                        for &j in &self.idx[a as usize..b as usize] {
                            let q = &points[j as usize];
                            let d2 = (q[0] - p[0]).powi(2)
                                + (q[1] - p[1]).powi(2)
                                + (q[2] - p[2]).powi(2);
                            if d2 <= r2 {
                                out.push(j);
                            }
                        }
                    }
                }
            }
        }
    }
    fn near(&self, points: &[[f64; 3]], p: &[f64; 3], r: f64, out: &mut Vec<u32>) {
        self.near_impl(points, p, r, false, out)
    }
    fn near_live(&self, points: &[[f64; 3]], p: &[f64; 3], r: f64, out: &mut Vec<u32>) {
        self.near_impl(points, p, r, true, out)
    }
}

/// Angular sampling of a scan (rad): the spacing of neighbouring rays along a scan line and
/// across scan lines (the ring gap of a spinning LiDAR; for a scanner without rings, e.g. a
/// Livox-like rosette, both are the typical gap between neighbouring rays).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AngularStep {
    /// Spacing of neighbouring rays along a scan line (rad).
    pub along: f64,
    /// Spacing across scan lines (rad).
    pub across: f64,
}

fn median_of(mut v: Vec<f64>) -> Option<f64> {
    crate::stats::median_mut(&mut v)
}

/// The scan's [`AngularStep`], measured from its points (those with `keep`):
/// * ring-structured ([`rings`]): across = the median elevation gap between neighbouring rings,
///   along = the median azimuth step within a ring;
/// * otherwise: twice the median angle from a point to its nearest neighbour (for points spread
///   evenly over the field of view the gap between neighbouring rays is about twice the mean
///   nearest-neighbour angle), from a fixed subsample of 256 query points.
///
/// `None` for fewer than 100 points.
pub fn angular_step(points: &[[f64; 3]], keep: &[bool]) -> Option<AngularStep> {
    let pts: Vec<[f64; 3]> = points
        .iter()
        .zip(keep)
        .filter(|(p, &k)| k && p.iter().any(|c| *c != 0.0))
        .map(|(p, _)| *p)
        .collect();
    if pts.len() < 100 {
        return None;
    }
    let el = |p: &[f64; 3]| p[2].atan2(p[0].hypot(p[1]));
    let az = |p: &[f64; 3]| p[1].atan2(p[0]);
    if let Some(ring) = rings(&pts) {
        let nr = ring.iter().copied().max().unwrap_or(0) as usize + 1;
        let mut els: Vec<Vec<f64>> = vec![vec![]; nr];
        let mut azs: Vec<Vec<f64>> = vec![vec![]; nr];
        for (p, &r) in pts.iter().zip(&ring) {
            els[r as usize].push(el(p));
            azs[r as usize].push(az(p));
        }
        let centres: Vec<f64> = els
            .iter()
            .filter(|e| e.len() >= 50)
            .filter_map(|e| median_of(e.clone()))
            .collect();
        let gaps: Vec<f64> = centres.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
        let steps: Vec<f64> = azs
            .iter_mut()
            .filter(|a| a.len() >= 50)
            .filter_map(|a| {
                a.sort_by(f64::total_cmp);
                median_of(
                    a.windows(2)
                        .map(|w| w[1] - w[0])
                        .filter(|d| *d > 1e-7)
                        .collect(),
                )
            })
            .collect();
        let along = median_of(steps)?;
        let across = median_of(gaps).unwrap_or(along);
        return Some(AngularStep { along, across });
    }
    let dirs: Vec<Vector3<f64>> = pts.iter().map(|p| v3(p).normalize()).collect();
    let stride = (dirs.len() / 256).max(1);
    let nn: Vec<f64> = (0..dirs.len())
        .step_by(stride)
        .filter_map(|q| {
            let best = dirs
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != q)
                .map(|(_, d)| d.dot(&dirs[q]))
                .fold(-1.0f64, f64::max);
            (best > -1.0).then(|| best.clamp(-1.0, 1.0).acos())
        })
        .filter(|a| *a > 1e-7)
        .collect();
    let a = 2.0 * median_of(nn)?;
    Some(AngularStep {
        along: a,
        across: a,
    })
}

/// Neighbour distance of region growing at range `rho` (mm): at least `cluster_mm`, and
/// `1.6 rho step.across` so that neighbouring scan lines on a board tilted up to ~50 degrees
/// (the gap grows as `1 / cos(tilt)`) are joined at any range; at most the pattern's short side
/// (a larger gap cannot show the board as a plane).
fn reach_at(rho: f64, cluster_mm: f64, step: Option<AngularStep>, gate: &Gate) -> f64 {
    match step {
        Some(s) => (1.6 * rho * s.across).min(gate.pattern[1]).max(cluster_mm),
        None => cluster_mm,
    }
}

/// 3-D candidates by region growing. `cluster_mm`: the smallest neighbour distance, raised with
/// the range to the sensor's angular step ([`angular_step`], `reach_at`: a board 8 m from a
/// VLP-16 has its rings 280 mm apart); `inlier_mm`: distance to the plane. Deterministic (seeds
/// in index order, strided).
pub fn candidates_3d(
    points: &[[f64; 3]],
    keep: &[bool],
    gate: &Gate,
    cluster_mm: f64,
    inlier_mm: f64,
) -> Vec<Candidate> {
    let step = angular_step(points, keep);
    let reach = |p: &[f64; 3]| reach_at(v3(p).norm(), cluster_mm, step, gate);
    let mut grid = Grid::new(points, keep, cluster_mm);
    let n = points.len();
    let mut taken = vec![false; n];
    let mut in_region = vec![u32::MAX; n];
    let abort = 1.15 * gate.diag_max();
    let mut out = vec![];
    let mut buf = Vec::new();
    let mut region_id = 0u32;
    // seeds: a stride through the points so that the whole scene is visited early
    let stride = 7usize;
    let seeds = (0..stride).flat_map(|s| (s..n).step_by(stride));
    for seed in seeds {
        if !keep[seed] || taken[seed] {
            continue;
        }
        let r_seed = reach(&points[seed]);
        grid.near(points, &points[seed], 1.5 * r_seed, &mut buf);
        if buf.len() < 6 {
            continue;
        }
        let loc: Vec<Vector3<f64>> = buf.iter().map(|&j| v3(&points[j as usize])).collect();
        let Some((c, nrm, vals, _)) = fit_plane(&loc) else {
            continue;
        };
        // planar (thin) but not a line
        if vals[0].sqrt() > 0.5 * inlier_mm || vals[1].sqrt() < 0.15 * r_seed {
            continue;
        }
        region_id += 1;
        let (mut nrm, mut e) = (nrm, nrm.dot(&c));
        let seed_p = v3(&points[seed]);
        let mut region: Vec<usize> = vec![];
        let mut queue = std::collections::VecDeque::new();
        for &j in &buf {
            let j = j as usize;
            if !taken[j]
                && in_region[j] != region_id
                && (nrm.dot(&v3(&points[j])) - e).abs() < inlier_mm
            {
                in_region[j] = region_id;
                grid.claim(j);
                region.push(j);
                queue.push_back(j);
            }
        }
        let mut big = false;
        let mut next_refit = 2 * region.len().max(8);
        while let Some(i) = queue.pop_front() {
            grid.near_live(points, &points[i], reach(&points[i]), &mut buf);
            for &j in &buf {
                let j = j as usize;
                if taken[j] || in_region[j] == region_id {
                    continue;
                }
                let q = v3(&points[j]);
                if (nrm.dot(&q) - e).abs() < inlier_mm {
                    in_region[j] = region_id;
                    grid.claim(j);
                    region.push(j);
                    queue.push_back(j);
                    if (q - seed_p).norm() > abort {
                        big = true;
                    }
                }
            }
            if big {
                break;
            }
            if region.len() >= next_refit {
                let pts: Vec<Vector3<f64>> = region.iter().map(|&j| v3(&points[j])).collect();
                if let Some((c2, n2, _, _)) = fit_plane(&pts) {
                    nrm = n2;
                    e = n2.dot(&c2);
                }
                next_refit *= 2;
            }
        }
        if big {
            // a wall or the floor: everything reachable on this plane is not the board
            for &j in &region {
                taken[j] = true;
            }
            continue;
        }
        for &j in &region {
            taken[j] = true;
        }
        if region.len() < 20 {
            continue;
        }
        if let Some(c) = make_candidate(points, region, false) {
            let ok = c.extent[0] >= 0.5 * gate.pattern[1]
                && c.extent[1] >= 0.3 * gate.pattern[1]
                && c.extent[0] <= 1.1 * gate.diag_max()
                && c.extent[1] <= 1.1 * gate.max[0];
            if ok {
                out.push(c);
            }
        }
    }
    out
}

/// Ring (beam) of every point of a spinning multi-beam scan, recovered from the elevation angle
/// `atan2(z, hypot(x, y))` when the file has no ring field: the sorted elevations fall into tight
/// clusters (one per beam) separated by gaps > `0.1 deg`. `None` when the scan has no such
/// structure (fewer than 2 or more than 256 clusters, or clusters too sparse: a non-repetitive
/// scanner or a 2-D scan).
pub fn rings(points: &[[f64; 3]]) -> Option<Vec<u16>> {
    if points.len() < 100 {
        return None;
    }
    let el: Vec<f64> = points
        .iter()
        .map(|p| p[2].atan2(p[0].hypot(p[1])).to_degrees())
        .collect();
    let mut order: Vec<usize> = (0..el.len()).collect();
    order.sort_by(|&a, &b| el[a].total_cmp(&el[b]));
    let mut ring = vec![0u16; el.len()];
    let mut k = 0usize;
    let mut size = 0usize;
    let mut sizes = vec![];
    for w in 0..order.len() {
        if w > 0 && el[order[w]] - el[order[w - 1]] > 0.1 {
            sizes.push(size);
            size = 0;
            k += 1;
            if k > 255 {
                return None;
            }
        }
        ring[order[w]] = k as u16;
        size += 1;
    }
    sizes.push(size);
    let dense = sizes.iter().filter(|&&s| s >= 50).count();
    (sizes.len() >= 2 && dense * 10 >= sizes.len() * 8).then_some(ring)
}
