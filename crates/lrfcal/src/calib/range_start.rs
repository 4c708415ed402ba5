//! A robust start for the ranges of an invisible beam (against masking, issue 13).
//!
//! With the beam invisible, the ranges are the only information on the beam (5 parameters from
//! about a dozen ranges), so one or two gross ranges pull the beam and inflate the estimated
//! range noise until neither fails its test. This start cannot contain them: the board poses come
//! from the corners alone (the camera fit does not need the ranges when the beam is invisible),
//! and each range gives the beam equation (paper-notes step 7, the invisible-beam form of eqs.
//! 28-32)
//!
//! `n_i . o + r_i n_i . d' = n_i . t_i`,
//!
//! linear in `(o, d')` (`d' = d / scale`: the unnormalised direction also absorbs a range scale,
//! and `o` along the beam an offset, so the start is free of the range-model choice). The fit is a
//! least-trimmed-squares one (Rousseeuw & Leroy 1987) over `h = m - max(1, floor(m / 6))` of
//! the `m` ranges, exhaustive over the subsets when there are few, weighted by each equation's variance
//! `s2 (n_i . d)^2 + v_i` (`v_i`: the board pose's share from the corners-only covariance, which
//! grows with the distance). Its variance factor `s2` (the range noise) comes from the inlier set.
//! Every range is then tested by its external prediction, the residual over
//! `sqrt(s2 c_i + v_i + a_i^T Cov(x_(i)) a_i)` from the fit *without* that range, against F(1, nu)
//! at the stated rate (`nu` from the restricted likelihood's information on `s2`, small when the
//! corners' share dominates); the inlier set is re-formed from the passing ranges until it is stable.
//! What fails is set aside before the joint refinement, whose data snooping re-tests it after
//! every model change ([`super::refine_loop`]).

use super::*;
use crate::geometry::lines::tangent_basis;
use nalgebra::{DMatrix, DVector, Matrix5, Vector5, Vector6};

/// The start's rate relative to the stated one: it sets aside only what is clearly gross (the
/// plane residuals' covariance from the corners is a linearisation), the joint data snooping
/// decides the rest at the stated rate.
const START_ALPHA_FACTOR: f64 = 0.1;

/// The least-trimmed-squares fit keeps `h = m - max(1, floor(m / TRIM_DIVISOR))` of `m` ranges.
const TRIM_DIVISOR: usize = 6;

/// What the robust start found.
pub(super) struct RangeStart {
    /// Views whose range fails its external prediction test (set aside).
    pub(super) out: Vec<usize>,
    /// The range noise (mm) estimated from the inlier set.
    pub(super) sigma_mm: f64,
}

/// The boards with a range: normal `n` and point `t` (corners only), range `r`, the range
/// noise's coefficient `c = (n . d)^2` in the plane residual, and the plane residuals' covariance
/// `vp` from the corners (board poses and camera; the camera's part is common to the views).
struct Boards {
    n: Vec<Vector3<f64>>,
    t: Vec<Vector3<f64>>,
    r: Vec<f64>,
    c: Vec<f64>,
    vp: DMatrix<f64>,
    /// The range noise variance when it is given (`--range-sigma`, not estimated): the start
    /// then tests against it (Baarda) instead of estimating it from its inliers.
    given: Option<f64>,
}

/// A beam fit: origin, unit direction, covariance of `(o, tangent increments)`, and the
/// weighted residual sum `e^T V^-1 e`.
#[derive(Clone)]
struct Fit {
    o: Vector3<f64>,
    d: Vector3<f64>,
    cov: Matrix5<f64>,
    wss: f64,
}

impl Boards {
    /// Residual `n . t - n . (o + r d)` of board `k` and its row in `(o, a, b)`,
    /// `d = normalize(d0 + a b1 + b b2)`.
    fn row(&self, k: usize, o: &Vector3<f64>, d: &Vector3<f64>) -> (f64, Vector5<f64>) {
        let (b1, b2) = tangent_basis(d);
        let n = &self.n[k];
        let e = n.dot(&self.t[k]) - n.dot(&(o + d * self.r[k]));
        let a = Vector5::new(
            n[0],
            n[1],
            n[2],
            self.r[k] * n.dot(&b1),
            self.r[k] * n.dot(&b2),
        );
        (e, a)
    }

    /// Covariance of the plane residuals of `rows` x `cols` at range-noise factor `s2`.
    fn v(&self, rows: &[usize], cols: &[usize], s2: f64) -> DMatrix<f64> {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| {
            let (a, b) = (rows[i], cols[j]);
            self.vp[(a, b)] + if a == b { s2 * self.c[a] } else { 0.0 }
        })
    }

    /// Generalised least squares (Gauss-Newton, range model none, 5 parameters) of the beam to
    /// the boards `set` at factor `s2`, from `start`.
    fn gls(&self, set: &[usize], s2: f64, start: &Fit) -> Option<Fit> {
        let w = self.v(set, set, s2).cholesky()?.inverse();
        let (mut o, mut d) = (start.o, start.d);
        let mut out = None;
        for _ in 0..5 {
            let mut a = DMatrix::zeros(set.len(), 5);
            let mut e = DVector::zeros(set.len());
            for (i, &k) in set.iter().enumerate() {
                let (ek, ak) = self.row(k, &o, &d);
                e[i] = ek;
                a.row_mut(i).copy_from(&ak.transpose());
            }
            let nm = a.transpose() * &w * &a;
            let cov = Matrix5::from_fn(|i, j| nm[(i, j)]).try_inverse()?;
            let g = a.transpose() * &w * &e;
            let dx = cov * Vector5::from_fn(|i, _| g[i]);
            let wss = (e.transpose() * &w * &e)[(0, 0)];
            out = Some(Fit { o, d, cov, wss });
            let (b1, b2) = tangent_basis(&d);
            o += Vector3::new(dx[0], dx[1], dx[2]);
            d = (d + b1 * dx[3] + b2 * dx[4]).normalize();
            if !o.iter().chain(d.iter()).all(|v| v.is_finite()) {
                return None;
            }
            if dx.norm() < 1e-9 * (1.0 + o.norm()) {
                break;
            }
        }
        // the weighted sum at the final point
        let mut f = out?;
        f.o = o;
        f.d = d;
        let e = DVector::from_iterator(set.len(), set.iter().map(|&k| self.row(k, &o, &d).0));
        f.wss = (e.transpose() * &w * &e)[(0, 0)];
        Some(f)
    }

    /// The range-noise factor of the boards `set` (at least 6): the `s2 >= 0` whose fit's
    /// weighted residual sum is its dof `|set| - 5` (0 when the corners' share alone explains
    /// the residuals).
    fn factor(&self, set: &[usize], start: &Fit) -> Option<(f64, Fit)> {
        let dof = set.len() as f64 - 5.0;
        if dof < 1.0 {
            return None;
        }
        if let Some(s2) = self.given {
            return Some((s2, self.gls(set, s2, start)?));
        }
        let f0 = self.gls(set, 0.0, start)?;
        if f0.wss <= dof {
            return Some((0.0, f0));
        }
        let (mut lo, mut hi) = (0.0f64, 1e8f64);
        let mut fit = f0;
        for _ in 0..60 {
            let mid = (lo * hi).sqrt().max(0.5 * (lo + hi) * 1e-6);
            let mid = if lo == 0.0 { hi * 1e-6 } else { mid };
            let f = self.gls(set, mid, &fit)?;
            if f.wss > dof {
                lo = mid;
            } else {
                hi = mid;
            }
            fit = f;
            if hi - lo <= 1e-4 * hi {
                break;
            }
        }
        let s2 = 0.5 * (lo + hi);
        Some((s2, self.gls(set, s2, &fit)?))
    }

    /// `tr(P C P C)` of the boards `set` at factor `s2` and fit `f`, with `C = diag(c)` and
    /// `P = W - W A (A^T W A)^-1 A^T W` (`W = V^-1`): the restricted likelihood's Fisher
    /// information on `s2` is half of it, so the estimate's variance is `2 / tr(P C P C)` and
    /// its effective dof `s2^2 tr(P C P C)` (Searle, Casella & McCulloch 1992, ch. 6).
    fn s2_info(&self, set: &[usize], s2: f64, f: &Fit) -> Option<f64> {
        let w = self.v(set, set, s2).cholesky()?.inverse();
        let mut a = DMatrix::zeros(set.len(), 5);
        for (i, &j) in set.iter().enumerate() {
            let (_, aj) = self.row(j, &f.o, &f.d);
            a.row_mut(i).copy_from(&aj.transpose());
        }
        let wa = &w * &a;
        let nm = a.transpose() * &wa;
        let ni = nm.try_inverse()?;
        let pm = &w - &wa * ni * wa.transpose();
        let pc = DMatrix::from_fn(set.len(), set.len(), |i, j| pm[(i, j)] * self.c[set[j]]);
        let t = (&pc * &pc).trace();
        t.is_finite().then_some(t.max(0.0))
    }

    /// External prediction test of board `k` from the boards `rest` (`k` not among them): the
    /// best linear prediction of its residual from theirs (their errors are correlated through
    /// the camera), `F = (e_k - V_kR W e_R)^2 / var`, `var = V_kk - V_kR W V_Rk + g Cov g^T`,
    /// `g = a_k - V_kR W A_R`; reference F(1, nu) with Welch-Satterthwaite's
    /// `nu = var^2 tr(P C P C) / c_k^2` (only the range noise is estimated, with variance
    /// `2 / tr(P C P C)`, [`Self::s2_info`]). `Some(pass)`.
    ///
    /// The dof is the estimate's, not `|rest| - 5`: on the altimeter rig (camera from the
    /// corners alone at 0.3-4.5 m: focal std 2-60 px) the corners' share of the plane
    /// residuals is a common camera mode spanning most of the 12 dimensions, the range noise
    /// is barely determined (often estimated 0), and `|rest| - 5` took that 0 as exact: good
    /// near ranges failed at F 15-50 (docs/robust.md, 1.95 % of the clean good ranges).
    fn predict_test(
        &self,
        k: usize,
        rest: &[usize],
        alpha: f64,
        s2_min: f64,
        start: &Fit,
    ) -> Option<bool> {
        let (s2, f) = self.factor(rest, start)?;
        let (s2, f) = if s2 < s2_min {
            (s2_min, self.gls(rest, s2_min, &f)?)
        } else {
            (s2, f)
        };
        let w = self.v(rest, rest, s2).cholesky()?.inverse();
        let vkr = self.v(&[k], rest, s2);
        let mut a = DMatrix::zeros(rest.len(), 5);
        let mut e = DVector::zeros(rest.len());
        for (i, &j) in rest.iter().enumerate() {
            let (ej, aj) = self.row(j, &f.o, &f.d);
            e[i] = ej;
            a.row_mut(i).copy_from(&aj.transpose());
        }
        let (ek, ak) = self.row(k, &f.o, &f.d);
        let kw = &vkr * &w;
        let pred = ek - (&kw * &e)[(0, 0)];
        let g = ak.transpose() - &kw * &a;
        let g5 = Vector5::from_fn(|i, _| g[(0, i)]);
        let var = self.vp[(k, k)] + s2 * self.c[k] - (&kw * vkr.transpose())[(0, 0)]
            + (g5.transpose() * f.cov * g5)[(0, 0)];
        if var.is_nan() || var <= 0.0 {
            return None;
        }
        // Welch-Satterthwaite with the estimate's variance `2 / tr(P C P C)`: `nu = var^2
        // tr(P C P C) / c_k^2` (finite at s2 = 0, where the corners' share explains the
        // residuals and the estimate says little)
        let ck = self.c[k];
        let nu = if self.given.is_some() || ck <= 0.0 {
            f64::INFINITY
        } else {
            (var * var * self.s2_info(rest, s2, &f)? / (ck * ck)).clamp(0.5, 1e6)
        };
        let stat = pred * pred / var;
        let crit = crate::refine::robust::f_crit(alpha, 1.0, nu);
        Some(stat <= crit)
    }
}

/// All `h`-subsets of `0..m` (lexicographic), or `None` when there are more than `cap`.
fn subsets(m: usize, h: usize, cap: usize) -> Option<Vec<Vec<usize>>> {
    let mut count = 1f64;
    for k in 0..(m - h) {
        count *= (m - k) as f64 / (k + 1) as f64;
    }
    if count > cap as f64 {
        return None;
    }
    let mut out = Vec::new();
    let mut idx: Vec<usize> = (0..h).collect();
    loop {
        out.push(idx.clone());
        // the rightmost index that can still move right
        let Some(i) = (0..h).rev().find(|&i| idx[i] < m - h + i) else {
            return Some(out);
        };
        idx[i] += 1;
        for j in i + 1..h {
            idx[j] = idx[j - 1] + 1;
        }
    }
}

/// The least-trimmed-squares subset of `h` boards (the smallest `e^T V^-1 e` of an `h`-subset
/// at the factor `s2`): exhaustive when there are at most 5000 subsets, otherwise 500 random
/// elemental starts each concentrated (C-steps) to `h`.
fn lts_subset(b: &Boards, h: usize, s2: f64, start: &Fit) -> Option<Vec<usize>> {
    let m = b.r.len();
    let cost_of = |set: &[usize]| b.gls(set, s2, start).map(|f| f.wss);
    if let Some(all) = subsets(m, h, 5000) {
        return all
            .into_iter()
            .filter_map(|s| cost_of(&s).map(|c| (c, s)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|x| x.1);
    }
    use rand::seq::index::sample;
    use rand::SeedableRng;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0x1757);
    let mut best: Option<(f64, Vec<usize>)> = None;
    for _ in 0..500 {
        let mut set: Vec<usize> = sample(&mut rng, m, 6).into_vec();
        set.sort_unstable();
        for _ in 0..3 {
            let Some(f) = b.gls(&set, s2, start) else {
                break;
            };
            let mut r: Vec<(f64, usize)> = (0..m)
                .map(|k| {
                    let (e, _) = b.row(k, &f.o, &f.d);
                    (e * e / (b.vp[(k, k)] + s2 * b.c[k]).max(1e-12), k)
                })
                .collect();
            r.sort_by(|x, y| x.0.total_cmp(&y.0));
            set = r[..h].iter().map(|x| x.1).collect();
            set.sort_unstable();
        }
        if let Some(c) = cost_of(&set) {
            if best.as_ref().is_none_or(|x| c < x.0) {
                best = Some((c, set));
            }
        }
    }
    best.map(|x| x.1)
}

/// The robust start of the ranges of an invisible beam (module docs). `cand`: the views whose
/// range may enter the fit. `None` when there are fewer than 9 ranges or a fit fails (the joint
/// refinement then goes on from its own start).
pub(super) fn range_start(
    obs: &Observations,
    cfg: &Config,
    usage: &Usage,
    s: &State,
    cand: &[bool],
    opts: &Options,
    alpha: f64,
) -> Option<RangeStart> {
    let n = obs.views.len();
    let idx: Vec<usize> = (0..n)
        .filter(|&i| cand[i] && usage.corners[i] && obs.views[i].range_mm.is_some())
        .collect();
    let m = idx.len();
    if m < 9 {
        return None;
    }
    // the board poses and their covariance from the corners alone
    let mut c2 = cfg.clone();
    for f in &mut c2.fixed[I_O..NG] {
        *f = true;
    }
    let u2 = Usage {
        corners: usage.corners.clone(),
        spot: vec![false; n],
        range: vec![false; n],
    };
    let p = JointProblem::new(obs, c2, u2);
    let set = Settings {
        rel_tol: 1e-9,
        abs_tol: 0.0,
        mu0: 1e-8,
        ..Settings::new(opts.max_iter)
    };
    let (sc, _) = minimize_with(&p, s.clone(), set);
    let mut ne = Normal::zeros(NG, p.n_blocks());
    p.linearize(&sc, &mut ne);
    let fixed = p.fixed();
    ne.fix(&fixed);
    let (gcov, _) = covariance(&ne, &fixed)?;
    let dir = s.orient;
    let o0 = Vector3::new(s.g[I_O], s.g[I_O + 1], s.g[I_O + 2]);
    let mut bd = Boards {
        n: Vec::new(),
        t: Vec::new(),
        r: Vec::new(),
        c: Vec::new(),
        vp: DMatrix::zeros(m, m),
        given: (!opts.estimate_range_noise).then(|| opts.sigma_range_mm.powi(2)),
    };
    // each plane residual's gradient in its pose (e = n . (x - t) at the beam's point x:
    // de = 2 c . (n x (x - t)) - n . dt, CGR increment to first order), its pose-only variance
    // `gv^T C^-1 gv` and its camera coupling `u = B C^-1 gv` (Cov(e_i, e_j) = u_i^T Cov_g u_j)
    let mut own = Vec::with_capacity(m);
    let mut us: Vec<DVector<f64>> = Vec::with_capacity(m);
    for &i in &idx {
        let nv: Vector3<f64> = sc.rot[i].column(2).into_owned();
        let t = sc.trans[i];
        let r = obs.views[i].range_mm.unwrap_or(f64::NAN);
        let w = nv.cross(&(o0 + dir * r - t)) * 2.0;
        let gv = Vector6::new(w[0], w[1], w[2], -nv[0], -nv[1], -nv[2]);
        let bl = ne.blocks.get(i)?;
        let ci = bl.c.cholesky()?.inverse();
        let cg = ci * gv;
        own.push(gv.dot(&cg));
        us.push(&bl.b * DVector::from_column_slice(cg.as_slice()));
        let nd = nv.dot(&dir);
        bd.n.push(nv);
        bd.t.push(t);
        bd.r.push(r);
        bd.c.push(nd * nd);
    }
    for a in 0..m {
        for b in 0..m {
            let x = (us[a].transpose() * &gcov * &us[b])[(0, 0)];
            bd.vp[(a, b)] = x + if a == b { own[a] } else { 0.0 };
        }
    }
    if !bd.vp.iter().chain(&bd.r).all(|v| v.is_finite()) {
        return None;
    }
    let start = Fit {
        o: o0,
        d: dir,
        cov: Matrix5::zeros(),
        wss: 0.0,
    };
    // at most a sixth trimmed: with a quarter (9 of 12 kept for 5 parameters, the far boards
    // carrying little), the kept set was fitted nearly exactly and good near ranges were set
    // aside with it (docs/robust.md: wide planted 1.45 % -> 0.68 % good dropped)
    let h = m - (m / TRIM_DIVISOR).max(1);
    // the subset search weights with the prior range noise, then with the inliers' own
    let mut s2 = opts.sigma_range_mm * opts.sigma_range_mm;
    let mut best = Vec::new();
    for _ in 0..2 {
        best = lts_subset(&bd, h, s2, &start)?;
        let (f, _) = bd.factor(&best, &start)?;
        // a trimmed set's variance understates the whole one's: the consistency factor of the
        // h / m trimmed normal (Croux & Rousseeuw 1992), 1 / (1 - 2 q phi(q) / (h / m))
        let frac = h as f64 / m as f64;
        let q = crate::refine::robust::f_crit(1.0 - frac, 1.0, f64::INFINITY).sqrt();
        let phi = (-0.5 * q * q).exp() / (2.0 * std::f64::consts::PI).sqrt();
        s2 = if bd.given.is_some() {
            f
        } else {
            f / (1.0 - 2.0 * q * phi / frac).max(0.1)
        };
    }
    // re-form the inlier set from the passing boards (each tested from the inliers without it)
    // until it is stable
    // (the first round from the trimmed set, whose own variance understates the noise: the
    // consistency-corrected factor is its floor)
    let mut inl = best;
    for round in 0..6 {
        let s2_min = if round == 0 { s2 } else { 0.0 };
        let pass: Vec<Option<bool>> = (0..m)
            .map(|k| {
                let rest: Vec<usize> = inl.iter().copied().filter(|&j| j != k).collect();
                bd.predict_test(k, &rest, alpha * START_ALPHA_FACTOR, s2_min, &start)
            })
            .collect();
        let next: Vec<usize> = (0..m).filter(|&k| pass[k] != Some(false)).collect();
        if next.len() < 8 {
            return None;
        }
        if next == inl {
            break;
        }
        inl = next;
    }
    // The estimate is no prior of the joint fit (dof 0): the start's beam has no range model,
    // so a range scale error inflates it (giubilato-odd, scale 1.027: 20.3 mm against the joint
    // 14.6 mm when it was passed with its effective dof `s2^2 tr(P C P C)`); the joint loop
    // estimates the range noise alone, with this value only as its fallback (docs/robust.md).
    let (s2, _) = bd.factor(&inl, &start)?;
    let out = (0..m)
        .filter(|k| !inl.contains(k))
        .map(|k| idx[k])
        .collect();
    Some(RangeStart {
        out,
        sigma_mm: s2.sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::subsets;

    #[test]
    fn subsets_enumerates_every_combination_once() {
        let all = subsets(6, 4, 1000).unwrap_or_default();
        assert_eq!(all.len(), 15);
        let mut seen = std::collections::HashSet::new();
        for s in &all {
            assert_eq!(s.len(), 4);
            assert!(s.windows(2).all(|w| w[0] < w[1]));
            assert!(seen.insert(s.clone()));
        }
        assert!(subsets(30, 20, 1000).is_none());
    }
}
