//! Which planar piece of each 3-D scan is the board, decided jointly with the camera.
//!
//! The camera gives every view's board plane `n_i . X = d_i` (camera frame) and its outline; one
//! common extrinsic `X_c = R X_l + t` must map the board's laser plane `m . X = e` onto it:
//! `n_i = R m` and `d_i = e + n_i . t` (plane-to-plane correspondence, as in
//! [`super::closed_form::plane_to_plane`]). Rotations preserve angles, so a pair of views can
//! only hold the board in pieces `(a, b)` whose normals make the same angle as the camera normals
//! (and a triple the same handedness): this prunes the candidate triples before any extrinsic is
//! solved. Every surviving triple of well-spread views gives an extrinsic (rotation by Kabsch /
//! SVD of the normals, translation from the offsets); it is scored by the number of views in which
//! some piece agrees in normal angle, plane offset and position (the piece's centroid falls inside
//! the camera board's outline, extended to the largest backing board the size gate allows). The
//! best is refined on all agreeing views. Exhaustive over the pruned triples, hence deterministic
//! and not at the mercy of a sampling budget when a scan holds 20-30 board-sized pieces.

use super::segment::{Candidate, Gate};
use crate::geometry::Pose;
use nalgebra::{Matrix3, Vector3};

/// Tolerances of the agreement test.
#[derive(Clone, Copy, Debug)]
pub struct Tol {
    /// Normal angle (deg) between `R m` and the camera normal.
    pub angle_deg: f64,
    /// Plane offset (mm).
    pub offset_mm: f64,
    /// The outline is the printed pattern extended by this much on every side (mm).
    pub margin_mm: f64,
    /// Largest |t| (mm) of a hypothesis.
    pub max_t_mm: f64,
}

/// One view as the selection sees it.
pub struct SelView<'a> {
    /// Camera pose of the board (board -> camera).
    pub pose: Option<Pose>,
    /// The board-sized pieces of its scan.
    pub cands: &'a [Candidate],
}

/// Camera board plane of a pose oriented with `d > 0`.
fn plane(p: &Pose) -> (Vector3<f64>, f64) {
    let n = p.r.column(2).into_owned();
    let d = n.dot(&p.t);
    if d < 0.0 {
        (-n, -d)
    } else {
        (n, d)
    }
}

fn nearest_rotation(h: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    Some(u * d * vt)
}

/// A plane `n . X = d` as `(n, d)`.
pub type Plane = (Vector3<f64>, f64);

/// Extrinsic from plane correspondences `(camera plane, laser plane)`.
pub fn solve(pairs: &[(Plane, Plane)]) -> Option<Pose> {
    if pairs.len() < 3 {
        return None;
    }
    let mut h = Matrix3::zeros();
    for ((n, _), (m, _)) in pairs {
        h += n * m.transpose();
    }
    let r = nearest_rotation(&h)?;
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for ((n, d), (_, e)) in pairs {
        a += n * n.transpose();
        b += n * (d - e);
    }
    // minimum-norm translation when the normals do not span 3-D (boards turned about one axis:
    // the translation along it is not observed, which the refinement's observability test names)
    let t = a.pseudo_inverse(1e-9 * a.norm().max(1e-300)).ok()? * b;
    Some(Pose { r, t })
}

/// Board-frame rectangle `[x0, x1, y0, y1]` of the printed pattern (outer squares' edges).
fn pattern_rect(board: &crate::obs::Board) -> [f64; 4] {
    let sq = board.square_mm;
    [-sq, board.cols as f64 * sq, -sq, board.rows as f64 * sq]
}

/// Agreement error of piece `c` with view pose `p` under `e`: `None` when it disagrees, else a
/// normalised error (angle / tol + offset / tol).
fn agree(
    c: &Candidate,
    p: &Pose,
    e: &Pose,
    rect: &[f64; 4],
    tol: &Tol,
    cos_tol: f64,
) -> Option<f64> {
    let (n, d) = plane(p);
    let rn = e.r * c.normal;
    let cs = rn.dot(&n);
    if cs < cos_tol {
        return None;
    }
    let de = (c.offset + n.dot(&e.t) - d).abs();
    // a rotation error of the hypothesis moves a far piece's plane offset in proportion to its
    // range: the tolerance grows by [`FAR_SLOPE`] per mm beyond `offset_mm / FAR_SLOPE`
    let off_tol = tol.offset_mm.max(FAR_SLOPE * c.centroid.norm());
    if de > off_tol {
        return None;
    }
    let b = p.inverse().apply(&(e.r * c.centroid + e.t));
    let m = tol.margin_mm;
    if b.x < rect[0] - m || b.x > rect[1] + m || b.y < rect[2] - m || b.y > rect[3] + m {
        return None;
    }
    let ang = cs.clamp(-1.0, 1.0).acos().to_degrees();
    Some(ang / tol.angle_deg + de / off_tol)
}

/// Growth of the plane-offset tolerance with the piece's range (tan 2 deg: a hypothesis 2 deg
/// off moves a plane 7 m away by up to 245 mm). Boards within `offset_mm / FAR_SLOPE` (3.4 m for
/// the default 120 mm) keep the fixed tolerance.
pub const FAR_SLOPE: f64 = 0.035;

/// Local optimisation of a hypothesis (as LO-RANSAC): re-solve on every agreeing view and
/// re-score while the number of agreeing views grows (at most 3 rounds). A triple of far,
/// similarly oriented boards fixes the translation poorly; its agreeing views fix it better.
fn locally_optimise(
    views: &[SelView],
    planes: &[(Vector3<f64>, f64)],
    board: &crate::obs::Board,
    tol: &Tol,
    mut cur: (usize, f64, Pose, Vec<Option<usize>>),
) -> (usize, f64, Pose, Vec<Option<usize>>) {
    for _ in 0..3 {
        let pairs: Vec<_> = (0..views.len())
            .filter_map(|v| {
                let q = cur.3[v]?;
                let c = &views[v].cands[q];
                Some((planes[v], (c.normal, c.offset)))
            })
            .collect();
        let Some(e2) = solve(&pairs) else { break };
        if e2.t.norm() > tol.max_t_mm {
            break;
        }
        let (n2, s2, p2) = score(views, &e2, board, tol);
        if n2 > cur.0 || (n2 == cur.0 && s2 < cur.1) {
            let grew = n2 > cur.0;
            cur = (n2, s2, e2, p2);
            if !grew {
                break;
            }
        } else {
            break;
        }
    }
    cur
}

/// Score of an extrinsic: number of agreeing views, summed error, and the piece per view.
pub fn score(
    views: &[SelView],
    e: &Pose,
    board: &crate::obs::Board,
    tol: &Tol,
) -> (usize, f64, Vec<Option<usize>>) {
    let rect = pattern_rect(board);
    let cos_tol = tol.angle_deg.to_radians().cos();
    tally(views.len(), 0..views.len(), |i| {
        let v = &views[i];
        let p = v.pose.as_ref()?;
        least(v.cands.iter().enumerate().filter_map(|(k, c)| {
            // near-equal fits: the larger piece
            agree(c, p, e, &rect, tol, cos_tol)
                .map(|err| (err - 0.05 * (c.indices.len() as f64).ln(), k))
        }))
    })
}

/// The `(key, piece)` of least key (the first of equal keys).
pub(super) fn least(it: impl Iterator<Item = (f64, usize)>) -> Option<(f64, usize)> {
    it.fold(None, |b: Option<(f64, usize)>, x| {
        if b.is_none_or(|b| x.0 < b.0) {
            Some(x)
        } else {
            b
        }
    })
}

/// A score over views: `best(i)` is view `i`'s `(key, piece)` or `None`; returns the number of
/// views with a piece, their summed key and the piece per view (of `n_views`).
pub(super) fn tally(
    n_views: usize,
    views: impl IntoIterator<Item = usize>,
    mut best: impl FnMut(usize) -> Option<(f64, usize)>,
) -> (usize, f64, Vec<Option<usize>>) {
    let mut pick = vec![None; n_views];
    let (mut n, mut sum) = (0, 0.0);
    for i in views {
        if let Some((k, c)) = best(i) {
            n += 1;
            sum += k;
            pick[i] = Some(c);
        }
    }
    (n, sum, pick)
}

/// Joint selection (see the module doc). Returns the extrinsic and the piece chosen per view, or
/// `None` when no triple of views agrees.
pub fn select(
    views: &[SelView],
    board: &crate::obs::Board,
    gate: &Gate,
    tol: &Tol,
) -> Option<(Pose, Vec<Option<usize>>)> {
    let _ = gate;
    let rect = pattern_rect(board);
    let cos_tol = tol.angle_deg.to_radians().cos();
    let usable: Vec<usize> = (0..views.len())
        .filter(|&i| views[i].pose.is_some() && !views[i].cands.is_empty())
        .collect();
    if usable.len() < 3 {
        return None;
    }
    let planes: Vec<(Vector3<f64>, f64)> = views
        .iter()
        .map(|v| v.pose.as_ref().map(plane).unwrap_or_default())
        .collect();
    // view triples ordered by the spread of their normals
    let mut triples: Vec<(f64, [usize; 3])> = vec![];
    for a in 0..usable.len() {
        for b in a + 1..usable.len() {
            for c in b + 1..usable.len() {
                let [i, j, k] = [usable[a], usable[b], usable[c]];
                let det = Matrix3::from_columns(&[planes[i].0, planes[j].0, planes[k].0])
                    .determinant()
                    .abs();
                if det > 0.02 {
                    triples.push((det, [i, j, k]));
                }
            }
        }
    }
    if triples.is_empty() {
        // every normal in (nearly) one plane: the rotation is still fixed by two non-parallel
        // normals; rank the triples by their largest pairwise angle
        for a in 0..usable.len() {
            for b in a + 1..usable.len() {
                for c in b + 1..usable.len() {
                    let [i, j, k] = [usable[a], usable[b], usable[c]];
                    let sp = [(i, j), (i, k), (j, k)]
                        .iter()
                        .map(|&(x, y)| planes[x].0.cross(&planes[y].0).norm())
                        .fold(0.0, f64::max);
                    if sp > 0.2 {
                        triples.push((1e-3 * sp, [i, j, k]));
                    }
                }
            }
        }
    }
    triples.sort_by(|x, y| y.0.total_cmp(&x.0));
    triples.truncate(400);
    let ang_tol = (2.0 * tol.angle_deg).to_radians();
    // candidate normals compared by angle
    let pair_ok = |i: usize, a: usize, j: usize, b: usize| -> bool {
        let cam = planes[i].0.dot(&planes[j].0).clamp(-1.0, 1.0).acos();
        let las = views[i].cands[a]
            .normal
            .dot(&views[j].cands[b].normal)
            .clamp(-1.0, 1.0)
            .acos();
        (cam - las).abs() <= ang_tol
    };
    let mut best: Option<(usize, f64, Pose, Vec<Option<usize>>)> = None;
    let n_usable = usable.len();
    'outer: for (_, [i, j, k]) in &triples {
        let (i, j, k) = (*i, *j, *k);
        let det = Matrix3::from_columns(&[planes[i].0, planes[j].0, planes[k].0]).determinant();
        // handedness is only meaningful for normals that span 3-D
        let sgn = if det.abs() > 0.02 { det.signum() } else { 0.0 };
        for a in 0..views[i].cands.len() {
            for b in 0..views[j].cands.len() {
                if !pair_ok(i, a, j, b) {
                    continue;
                }
                for c in 0..views[k].cands.len() {
                    if !pair_ok(i, a, k, c) || !pair_ok(j, b, k, c) {
                        continue;
                    }
                    let (ma, mb, mc) = (
                        views[i].cands[a].normal,
                        views[j].cands[b].normal,
                        views[k].cands[c].normal,
                    );
                    if sgn != 0.0
                        && Matrix3::from_columns(&[ma, mb, mc]).determinant().signum() != sgn
                    {
                        continue;
                    }
                    let lp =
                        |v: usize, q: usize| (views[v].cands[q].normal, views[v].cands[q].offset);
                    let Some(e) = solve(&[
                        (planes[i], lp(i, a)),
                        (planes[j], lp(j, b)),
                        (planes[k], lp(k, c)),
                    ]) else {
                        continue;
                    };
                    if e.t.norm() > tol.max_t_mm {
                        continue;
                    }
                    // the three pieces must themselves agree
                    let ok = [(i, a), (j, b), (k, c)].iter().all(|&(v, q)| {
                        views[v]
                            .pose
                            .as_ref()
                            .and_then(|p| agree(&views[v].cands[q], p, &e, &rect, tol, cos_tol))
                            .is_some()
                    });
                    if !ok {
                        continue;
                    }
                    let (n, s, pick) = score(views, &e, board, tol);
                    // near the best so far: optimise locally before comparing
                    let (n, s, e, pick) = if n > 3 && best.as_ref().is_none_or(|bb| n + 1 >= bb.0) {
                        locally_optimise(views, &planes, board, tol, (n, s, e, pick))
                    } else {
                        (n, s, e, pick)
                    };
                    if best
                        .as_ref()
                        .is_none_or(|bb| n > bb.0 || (n == bb.0 && s < bb.1))
                    {
                        best = Some((n, s, e, pick));
                        if n == n_usable {
                            break 'outer;
                        }
                    }
                }
            }
        }
    }
    let (n, _, mut e, mut pick) = best?;
    if n < 3 {
        return None;
    }
    // refine on every agreeing view, re-score
    for _ in 0..3 {
        let pairs: Vec<_> = (0..views.len())
            .filter_map(|v| {
                let q = pick[v]?;
                let c = &views[v].cands[q];
                Some((planes[v], (c.normal, c.offset)))
            })
            .collect();
        match solve(&pairs) {
            Some(e2) => e = e2,
            None => break,
        }
        let (n2, _, p2) = score(views, &e, board, tol);
        if n2 < 3 {
            return None;
        }
        pick = p2;
    }
    Some((e, pick))
}
