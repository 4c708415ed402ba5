//! Board coordinates of a pixel lattice from the cell homographies of the refined corners.

use nalgebra::Matrix3;

/// The projective map of the unit square onto the quad `q` (`q[0]` = (0, 0), `q[1]` = (1, 0),
/// `q[2]` = (0, 1), `q[3]` = (1, 1)) in closed form (Heckbert 1989); a DLT per cell cost more than
/// the whole search.
pub(super) fn square_to_quad(q: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    let ([x0, y0], [x1, y1], [x2, y2], [x3, y3]) = (q[0], q[1], q[3], q[2]);
    let (sx, sy) = (x0 - x1 + x2 - x3, y0 - y1 + y2 - y3);
    let (dx1, dx2, dy1, dy2) = (x1 - x2, x3 - x2, y1 - y2, y3 - y2);
    let den = dx1 * dy2 - dx2 * dy1;
    if den.abs() < 1e-12 {
        return None;
    }
    let g = (sx * dy2 - dx2 * sy) / den;
    let h = (dx1 * sy - sx * dy1) / den;
    Some(Matrix3::new(
        x1 - x0 + g * x1,
        x3 - x0 + h * x3,
        x0,
        y1 - y0 + g * y1,
        y3 - y0 + h * y3,
        y0,
        g,
        h,
        1.0,
    ))
}

/// Board coordinates (in squares) and local cell size (px) on the lattice
/// `(x0 + off + i s, y0 + off + j s)`, `i < bw`, `j < bh`; NaN outside the inner-corner area.
/// Only the cells whose bounding box meets the lattice are mapped.
pub(super) struct Coords {
    pub(super) bc: Vec<[f32; 3]>,
    pub(super) x0: usize,
    pub(super) y0: usize,
    pub(super) bw: usize,
    pub(super) bh: usize,
}

impl Coords {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        corners: &[[f64; 2]],
        cols: usize,
        rows: usize,
        origin: [usize; 2],
        size: [usize; 2],
        s: usize,
        off: f64,
    ) -> Self {
        let [x0, y0] = origin;
        let [bw, bh] = size;
        let mut bc = vec![[f32::NAN; 3]; bw * bh];
        let sf = s as f64;
        for r in 0..rows - 1 {
            for c in 0..cols - 1 {
                let q = [
                    corners[r * cols + c],
                    corners[r * cols + c + 1],
                    corners[(r + 1) * cols + c],
                    corners[(r + 1) * cols + c + 1],
                ];
                let lo = |k: usize| q.iter().map(|p| p[k]).fold(f64::MAX, f64::min);
                let hi = |k: usize| q.iter().map(|p| p[k]).fold(f64::MIN, f64::max);
                // lattice index range of the cell's bounding box
                let i0 = ((lo(0) - x0 as f64 - off) / sf).ceil().max(0.0);
                let j0 = ((lo(1) - y0 as f64 - off) / sf).ceil().max(0.0);
                let i1 = ((hi(0) - x0 as f64 - off) / sf)
                    .floor()
                    .min(bw as f64 - 1.0);
                let j1 = ((hi(1) - y0 as f64 - off) / sf)
                    .floor()
                    .min(bh as f64 - 1.0);
                if i0 > i1 || j0 > j1 {
                    continue;
                }
                let Some(hinv) = square_to_quad(&q).and_then(|h| h.try_inverse()) else {
                    continue;
                };
                let size = 0.25
                    * ((q[1][0] - q[0][0]).hypot(q[1][1] - q[0][1])
                        + (q[3][0] - q[2][0]).hypot(q[3][1] - q[2][1])
                        + (q[2][0] - q[0][0]).hypot(q[2][1] - q[0][1])
                        + (q[3][0] - q[1][0]).hypot(q[3][1] - q[1][1]));
                for j in j0 as usize..=j1 as usize {
                    let y = (y0 + j * s) as f64 + off;
                    // the row's homogeneous terms are affine in x
                    let (ax, ay, aw) = (
                        hinv[(0, 1)] * y + hinv[(0, 2)],
                        hinv[(1, 1)] * y + hinv[(1, 2)],
                        hinv[(2, 1)] * y + hinv[(2, 2)],
                    );
                    for i in i0 as usize..=i1 as usize {
                        let x = (x0 + i * s) as f64 + off;
                        let iw = 1.0 / (hinv[(2, 0)] * x + aw);
                        let bx = (hinv[(0, 0)] * x + ax) * iw;
                        let by = (hinv[(1, 0)] * x + ay) * iw;
                        if (0.0..=1.0).contains(&bx) && (0.0..=1.0).contains(&by) {
                            bc[j * bw + i] =
                                [(c as f64 + bx) as f32, (r as f64 + by) as f32, size as f32];
                        }
                    }
                }
            }
        }
        Self { bc, x0, y0, bw, bh }
    }

    /// At pixel `(x, y)` (stride 1, offset 0 only), `None` outside the lattice or the board.
    pub(super) fn get(&self, x: i64, y: i64) -> Option<[f32; 3]> {
        let (u, v) = (x - self.x0 as i64, y - self.y0 as i64);
        if u < 0 || v < 0 || u >= self.bw as i64 || v >= self.bh as i64 {
            return None;
        }
        let b = self.bc[v as usize * self.bw + u as usize];
        (!b[0].is_nan()).then_some(b)
    }
}
