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
//! least-trimmed-squares one (Rousseeuw & Leroy 1987) over `h = m - floor(m / 4)` of the `m`
//! ranges, exhaustive over the subsets when there are few, weighted by each equation's variance
//! `s2 (n_i . d)^2 + v_i` (`v_i`: the board pose's share from the corners-only covariance, which
//! grows with the distance). Its variance factor `s2` (the range noise) comes from the inlier set.
//! Every range is then tested by its external prediction, the residual over
//! `sqrt(s2 c_i + v_i + a_i^T Cov(x_(i)) a_i)` from the fit *without* that range, against F(1, nu)
//! at the stated rate; the inlier set is re-formed from the passing ranges until it is stable.
//! What fails is set aside before the joint refinement, whose data snooping re-tests it after
//! every model change ([`super::refine_loop`]).

use super::*;
use crate::geometry::lines::tangent_basis;
use nalgebra::{Matrix5, Vector5, Vector6};

/// What the robust start found.
pub(super) struct RangeStart {
    /// Views whose range fails its external prediction test (set aside).
    pub(super) out: Vec<usize>,
    /// The range noise (mm) estimated from the inlier set.
    pub(super) sigma_mm: f64,
}

/// One range's board: its normal `n` and point `t` (corners only), its range `r` and the pose's
/// variance share `v` of the plane residual at the beam's point.
#[derive(Clone, Copy)]
struct Eq {
    n: Vector3<f64>,
    t: Vector3<f64>,
    r: f64,
    v: f64,
}

/// A beam fit: origin, unit direction, covariance of `(o, tangent increments)`.
#[derive(Clone, Copy)]
struct Fit {
    o: Vector3<f64>,
    d: Vector3<f64>,
    cov: Matrix5<f64>,
}

impl Eq {
    /// Residual `n . t - n . (o + r d)` and its row in `(o, a, b)`, `d = normalize(d0 + a b1 + b b2)`.
    fn row(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> (f64, Vector5<f64>) {
        let (b1, b2) = tangent_basis(d);
        let e = self.n.dot(&self.t) - self.n.dot(&(o + d * self.r));
        let a = Vector5::new(
            self.n[0],
            self.n[1],
            self.n[2],
            self.r * self.n.dot(&b1),
            self.r * self.n.dot(&b2),
        );
        (e, a)
    }
    /// The residual's variance at range-noise factor `s2`.
    fn var(&self, s2: f64, d: &Vector3<f64>) -> f64 {
        let nd = self.n.dot(d);
        (s2 * nd * nd + self.v).max(1e-12)
    }
}

/// Weighted Gauss-Newton fit of the beam (range model none, 5 parameters) to the boards `set` at
/// variance factor `s2`, from `start`.
fn wls(eqs: &[Eq], set: &[usize], s2: f64, start: &Fit) -> Option<Fit> {
    let (mut o, mut d) = (start.o, start.d);
    let mut cov = Matrix5::zeros();
    for _ in 0..4 {
        let mut nm = Matrix5::zeros();
        let mut g = Vector5::zeros();
        for &k in set {
            let (e, a) = eqs[k].row(&o, &d);
            let w = 1.0 / eqs[k].var(s2, &d);
            nm += a * a.transpose() * w;
            g += a * (e * w);
        }
        cov = nm.try_inverse()?;
        let dx = cov * g;
        let (b1, b2) = tangent_basis(&d);
        o += Vector3::new(dx[0], dx[1], dx[2]);
        d = (d + b1 * dx[3] + b2 * dx[4]).normalize();
        if !(o.iter().chain(d.iter()).all(|v| v.is_finite())) {
            return None;
        }
        if dx.norm() < 1e-9 * (1.0 + o.norm()) {
            break;
        }
    }
    Some(Fit { o, d, cov })
}

/// Weighted residual sum of the boards `set` at a fit.
fn wss(eqs: &[Eq], set: &[usize], s2: f64, f: &Fit) -> f64 {
    set.iter()
        .map(|&k| {
            let (e, _) = eqs[k].row(&f.o, &f.d);
            e * e / eqs[k].var(s2, &f.d)
        })
        .sum()
}

/// The variance factor of the boards `set` (at least 6 of them): the `s2 >= 0` with
/// `sum e^2 / (s2 c + v) = |set| - 5` at the fit with that factor (a few fixed-point rounds).
fn factor(eqs: &[Eq], set: &[usize], s2_start: f64, start: &Fit) -> Option<(f64, Fit)> {
    let dof = set.len() as f64 - 5.0;
    if dof < 1.0 {
        return None;
    }
    let mut s2 = s2_start.max(1e-6);
    let mut fit = wls(eqs, set, s2, start)?;
    for _ in 0..8 {
        let new = if wss(eqs, set, 0.0, &fit) <= dof {
            0.0
        } else {
            let (mut lo, mut hi) = (0.0f64, 1e10f64);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if wss(eqs, set, mid, &fit) > dof {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        let done = (new - s2).abs() <= 1e-3 * s2.max(1e-6);
        s2 = new;
        fit = wls(eqs, set, s2, &fit)?;
        if done {
            break;
        }
    }
    Some((s2, fit))
}

/// The trimmed criterion of a subset: its weighted residual sum at the factor `s2`.
fn trimmed_cost(eqs: &[Eq], set: &[usize], s2: f64, start: &Fit) -> Option<f64> {
    let f = wls(eqs, set, s2, start)?;
    Some(wss(eqs, set, s2, &f))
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

/// The least-trimmed-squares subset of `h` boards: exhaustive when there are at most 5000
/// subsets, otherwise 500 random elemental starts each concentrated (C-steps) to `h`.
fn lts_subset(eqs: &[Eq], h: usize, s2: f64, start: &Fit) -> Option<Vec<usize>> {
    let m = eqs.len();
    let cost_of = |set: &[usize]| trimmed_cost(eqs, set, s2, start);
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
        for _ in 0..3 {
            let Some(f) = wls(eqs, &set, s2, start) else {
                break;
            };
            let mut r: Vec<(f64, usize)> = (0..m)
                .map(|k| {
                    let (e, _) = eqs[k].row(&f.o, &f.d);
                    (e * e / eqs[k].var(s2, &f.d), k)
                })
                .collect();
            r.sort_by(|a, b| a.0.total_cmp(&b.0));
            set = r[..h].iter().map(|x| x.1).collect();
            set.sort_unstable();
        }
        if let Some(c) = cost_of(&set) {
            if best.as_ref().is_none_or(|b| c < b.0) {
                best = Some((c, set));
            }
        }
    }
    best.map(|b| b.1)
}

/// External prediction test of every board against the fit of `inl` without it: `Some(pass)`.
fn prediction_tests(
    eqs: &[Eq],
    inl: &[usize],
    s2: f64,
    alpha: f64,
    start: &Fit,
) -> Vec<Option<bool>> {
    (0..eqs.len())
        .map(|k| {
            let rest: Vec<usize> = inl.iter().copied().filter(|&j| j != k).collect();
            let (s2k, f) = factor(eqs, &rest, s2, start)?;
            let (e, a) = eqs[k].row(&f.o, &f.d);
            let var = eqs[k].var(s2k, &f.d) + (a.transpose() * f.cov * a)[(0, 0)];
            let nu = rest.len() as f64 - 5.0;
            let crit = crate::refine::robust::f_crit(alpha, 1.0, nu);
            if std::env::var_os("LTS_DEBUG").is_some() {
                let pv = (a.transpose() * f.cov * a)[(0, 0)];
                eprintln!("   test {k}: e {e:.2} v {:.2} pred {pv:.2} s2k {s2k:.3} F {:.2} crit {crit:.2}", eqs[k].v, e * e / var);
            }
            (var > 0.0).then(|| e * e / var <= crit)
        })
        .collect()
}

/// The robust start of the ranges of an invisible beam (module docs). `cand`: the views whose
/// range may enter the fit. `None` when there are fewer than 9 ranges or a fit fails (the joint
/// refinement then starts from all of them as before).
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
    // each pose's covariance given the camera (the inverse of its own block): the camera's
    // uncertainty is common to every view and mostly moves the beam with it
    let blocks: Vec<nalgebra::Matrix6<f64>> = ne
        .blocks
        .iter()
        .map(|b| b.c.cholesky().map(|c| c.inverse()))
        .collect::<Option<_>>()?;
    let dir = s.dir;
    let o0 = Vector3::new(s.g[I_O], s.g[I_O + 1], s.g[I_O + 2]);
    let eqs: Vec<Eq> = idx
        .iter()
        .map(|&i| {
            let n: Vector3<f64> = sc.rot[i].column(2).into_owned();
            let t = sc.trans[i];
            let r = obs.views[i].range_mm.unwrap_or(f64::NAN);
            // the pose's share at the beam's point on the board: e = n . (x - t),
            // de = 2 c . (n x (x - t)) - n . dt (CGR increment, first order)
            let w = n.cross(&(o0 + dir * r - t)) * 2.0;
            let gv = Vector6::new(w[0], w[1], w[2], -n[0], -n[1], -n[2]);
            let v = blocks
                .get(i)
                .map_or(0.0, |b| (gv.transpose() * b * gv)[(0, 0)].max(0.0));
            Eq { n, t, r, v }
        })
        .collect();
    if eqs
        .iter()
        .any(|e| !(e.n.dot(&e.t).is_finite() && e.r.is_finite() && e.v.is_finite()))
    {
        return None;
    }
    let start = Fit {
        o: o0,
        d: dir,
        cov: Matrix5::zeros(),
    };
    let h = m - m / 4;
    // the subset search weights with a factor; two rounds: from the prior range noise, then from
    // the inliers' own
    let mut s2 = opts.sigma_range_mm * opts.sigma_range_mm;
    let mut best = Vec::new();
    for _ in 0..2 {
        best = lts_subset(&eqs, h, s2, &start)?;
        let (f, _) = factor(&eqs, &best, s2, &start)?;
        // a trimmed set's variance understates the whole one's: the consistency factor of the
        // h / m trimmed normal (Croux & Rousseeuw 1992), 1 / (1 - 2 q phi(q) / (h / m))
        let frac = h as f64 / m as f64;
        let q = crate::refine::robust::f_crit(1.0 - frac, 1.0, f64::INFINITY).sqrt();
        let phi = (-0.5 * q * q).exp() / (2.0 * std::f64::consts::PI).sqrt();
        s2 = f / (1.0 - 2.0 * q * phi / frac).max(0.1);
        if std::env::var_os("LTS_DEBUG").is_some() {
            eprintln!("lts round: best {best:?} f {f:.3} s2 {s2:.3}");
        }
    }
    // re-form the inlier set from the passing ranges until it is stable
    let mut inl = best;
    for _ in 0..6 {
        let (f, _) = factor(&eqs, &inl, s2, &start)?;
        s2 = f;
        let pass = prediction_tests(&eqs, &inl, s2, alpha, &start);
        let next: Vec<usize> = (0..m).filter(|&k| pass[k] != Some(false)).collect();
        if next.len() < 8 {
            return None;
        }
        if next == inl {
            break;
        }
        inl = next;
    }
    if std::env::var_os("LTS_DEBUG").is_some() {
        eprintln!("lts m {m} h {h} s2 {s2:.3} inl {inl:?}");
        for (k, e) in eqs.iter().enumerate() {
            eprintln!("  {k} view {} v {:.3}", idx[k], e.v);
        }
    }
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
