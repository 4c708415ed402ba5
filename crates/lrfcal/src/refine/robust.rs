//! Robust estimation that keeps good data: noise levels from the data (variance components) and
//! outliers by standardized residuals (Baarda's data snooping / Pope's tau test).
//!
//! For the weighted least-squares fit with whitened Jacobian `J` and covariance `Sigma = (J^T
//! J)^-1`, the hat matrix is `H = J Sigma J^T`; a datum's fitted residual has covariance
//! `sigma^2 (I - H_ii)` and one left out of the fit (predicted) `sigma^2 (I + H_ii)`.
//! - Variance components (Foerstner 1979, Helmert's estimator in its iterated form): the variance
//!   of group `g` is `sigma_g^2 = sum_g e^T W e / r_g` with the group's redundancy
//!   `r_g = n_g - sum_{i in g} tr H_ii`; iterated (re-weight, re-fit) to convergence. The
//!   redundancies of all groups add up to `n - u`.
//! - A datum is tested by `T = e^T (I - H_ii)^-1 e / sigma_g^2` (`d` = 1 for a range, 2 for a
//!   spot). With `sigma_g` estimated from the same group (redundancy `r`), the datum-free
//!   statistic `T (r - d) / (d (r - T))` is F(d, r - d) distributed (Pope's tau test in its
//!   externally studentized form); with `sigma_g` given, `T` is chi-square(d) (Baarda). A datum set
//!   aside is tested by its predicted residual: `e^T (I + H_ii)^-1 e / sigma_g^2 / d ~ F(d, r)`.
#![warn(missing_docs)] // issue 20: every public item documented

use super::lm::{covariance, Normal, Problem};
use super::model::{JointProblem, LaserRow, State, NG};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

/// A spot's whitened residual and its 2x2 hat block.
pub type SpotHat = ([f64; 2], [[f64; 2]; 2]);

/// Whitened laser residuals and their hat blocks at a fitted state.
#[derive(Clone, Debug)]
pub struct LaserHat {
    /// Per view: spot residual (whitened, current weights) and its 2x2 hat block.
    pub spot: Vec<Option<SpotHat>>,
    /// Per view: range residual (whitened) and its leverage `h_ii`.
    pub range: Vec<Option<(f64, f64)>>,
    /// Covariance of the global parameters (unscaled, weighted units).
    pub cov: DMatrix<f64>,
    /// Every evaluated laser row, for the off-diagonal hat entries ([`LaserHat::cross`]).
    pub rows: Vec<HatRow>,
}

/// One whitened laser row of the hat matrix in factored form: with the block-arrow normal
/// matrix, `H_ij = a_i^T Cov_gg a_j + [view_i = view_j] jp_i^T C_i^-1 jp_j`, where
/// `a = J_g - B C^-1 J_p` is the row's global Jacobian with its view's pose eliminated.
#[derive(Clone, Debug)]
pub struct HatRow {
    /// The view the row belongs to.
    pub view: usize,
    /// 0 spot x, 1 spot y, 2 range.
    pub kind: usize,
    /// `a = J_g - B C^-1 J_p`: the row's global Jacobian with its view's pose eliminated.
    pub a: SVector<f64, NG>,
    /// The row's Jacobian in its view's pose.
    pub jp: SVector<f64, 6>,
    /// `C_i^-1 jp`.
    pub cjp: SVector<f64, 6>,
}

impl LaserHat {
    /// The hat entry `H_jk` of two evaluated rows (indices into [`LaserHat::rows`]).
    pub fn cross(&self, j: usize, k: usize) -> f64 {
        let (a, b) = (&self.rows[j], &self.rows[k]);
        let cgg = &self.cov;
        let mut g = 0.0;
        for p in 0..NG {
            if a.a[p] == 0.0 {
                continue;
            }
            for q in 0..NG {
                g += a.a[p] * cgg[(p, q)] * b.a[q];
            }
        }
        if a.view == b.view {
            g += a.jp.dot(&b.cjp);
        }
        g
    }
}

/// The hat-matrix blocks of the laser data of `p` at `s`: for the data in use `H_ii = J_i Sigma
/// J_i^T` of the fit; for data present but not in use (`spot_all`/`range_all` select which are
/// evaluated) the same form is the prediction's leverage. `Sigma` is the joint covariance of
/// the globals and the view's pose from the Schur complement (`Cov_gi = -Cov_gg B_i C_i^-1`,
/// `Cov_ii = C_i^-1 + C_i^-1 B_i^T Cov_gg B_i C_i^-1`). `None` when the normal matrix is singular.
pub fn laser_hat(
    p: &JointProblem,
    s: &State,
    spot_all: &[bool],
    range_all: &[bool],
) -> Option<LaserHat> {
    let mut ne = Normal::zeros(NG, p.n_blocks());
    p.linearize(s, &mut ne);
    ne.fix(&p.fixed());
    laser_hat_at(p, s, &ne, spot_all, range_all)
}

/// [`laser_hat`] from the normal equations `ne` of `p` at `s` (fixed parameters masked, as
/// [`crate::refine::lm::minimize_normal`] returns them): no linearisation.
pub fn laser_hat_at(
    p: &JointProblem,
    s: &State,
    ne: &Normal,
    spot_all: &[bool],
    range_all: &[bool],
) -> Option<LaserHat> {
    super::counters::bump(super::counters::Counter::LaserHats);
    let nb = p.n_blocks();
    let fixed = p.fixed();
    let (cov, _) = covariance(ne, &fixed)?;
    let cgg = SMatrix::<f64, NG, NG>::from_fn(|a, b| cov[(a, b)]);
    let mut out = LaserHat {
        spot: vec![None; nb],
        range: vec![None; nb],
        cov,
        rows: Vec::new(),
    };
    for i in 0..nb {
        if !p.usage.corners[i] || !(spot_all[i] || range_all[i]) {
            continue;
        }
        let bl = &ne.blocks[i];
        let Some(ch) = bl.c.cholesky() else { continue };
        let ci = ch.inverse();
        let b = SMatrix::<f64, NG, 6>::from_fn(|a, k| bl.b[(a, k)]);
        let cgi = -(cgg * b * ci);
        let cii = ci + ci * b.transpose() * cgg * b * ci;
        let (rows, _) = p.laser_rows(s, i, spot_all[i], range_all[i]);
        for r in &rows {
            let jg = r.2.fixed_rows::<NG>(0).into_owned();
            let jp = r.2.fixed_rows::<6>(NG).into_owned();
            let cjp = ci * jp;
            out.rows.push(HatRow {
                view: i,
                kind: match r.0 {
                    LaserRow::Spot(k) => k.min(1),
                    LaserRow::Range => 2,
                },
                a: jg - b * cjp,
                jp,
                cjp,
            });
        }
        let sig = |j: &SVector<f64, 23>| -> SVector<f64, 23> {
            let jg = j.fixed_rows::<NG>(0).into_owned();
            let jp = j.fixed_rows::<6>(NG).into_owned();
            let ug = cgg * jg + cgi * jp;
            let up = cgi.transpose() * jg + cii * jp;
            let mut u = SVector::<f64, 23>::zeros();
            u.fixed_rows_mut::<NG>(0).copy_from(&ug);
            u.fixed_rows_mut::<6>(NG).copy_from(&up);
            u
        };
        let spot: Vec<_> = rows
            .iter()
            .filter(|r| matches!(r.0, LaserRow::Spot(_)))
            .collect();
        if spot.len() == 2 {
            let u: Vec<_> = spot.iter().map(|r| sig(&r.2)).collect();
            let h = [
                [spot[0].2.dot(&u[0]), spot[0].2.dot(&u[1])],
                [spot[1].2.dot(&u[0]), spot[1].2.dot(&u[1])],
            ];
            out.spot[i] = Some(([spot[0].1, spot[1].1], h));
        }
        if let Some(r) = rows.iter().find(|r| r.0 == LaserRow::Range) {
            out.range[i] = Some((r.1, r.2.dot(&sig(&r.2))));
        }
    }
    Some(out)
}

use crate::stats::ln_gamma;

/// Continued fraction of the incomplete beta (Numerical Recipes `betacf`).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let tiny = 1e-300;
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < tiny {
        d = tiny;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        // modified Lentz: the even step, then the odd one
        h *= lentz_step(m * (b - m) * x / ((qam + m2) * (a + m2)), &mut c, &mut d);
        let del = lentz_step(
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
            &mut c,
            &mut d,
        );
        h *= del;
        if (del - 1.0).abs() < 1e-14 {
            break;
        }
    }
    h
}

/// One step of the modified Lentz algorithm with coefficient `aa`: updates `c`, `d` (kept away
/// from 0) and returns the factor `c d` of the continued fraction.
fn lentz_step(aa: f64, c: &mut f64, d: &mut f64) -> f64 {
    const TINY: f64 = 1e-300;
    *d = 1.0 + aa * *d;
    if d.abs() < TINY {
        *d = TINY;
    }
    *c = 1.0 + aa / *c;
    if c.abs() < TINY {
        *c = TINY;
    }
    *d = 1.0 / *d;
    *d * *c
}

/// Regularized incomplete beta `I_x(a, b)`.
pub fn beta_inc(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let bt = (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        bt * beta_cf(a, b, x) / a
    } else {
        1.0 - bt * beta_cf(b, a, 1.0 - x) / b
    }
}

/// Upper tail `P(F > x)` of the F(d1, d2) distribution; `d2 = inf` gives chi-square(d1) / d1.
pub fn f_sf(x: f64, d1: f64, d2: f64) -> f64 {
    if x.is_nan() || x <= 0.0 {
        return 1.0;
    }
    if !d2.is_finite() {
        // chi-square(d1) upper tail at d1 x, for d1 = 1 or 2 in closed form
        let q = d1 * x;
        return if (d1 - 2.0).abs() < 1e-12 {
            (-0.5 * q).exp()
        } else if (d1 - 1.0).abs() < 1e-12 {
            erfc((0.5 * q).sqrt())
        } else {
            f_sf(x, d1, 1e7)
        };
    }
    beta_inc(0.5 * d2, 0.5 * d1, d2 / (d2 + d1 * x))
}

/// Complementary error function (Numerical Recipes `erfcc`, relative error < 1.2e-7).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// Critical value `x` with `P(F(d1, d2) > x) = alpha` (bisection on a log scale).
pub fn f_crit(alpha: f64, d1: f64, d2: f64) -> f64 {
    let (mut lo, mut hi) = (1e-6f64, 1e6f64);
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if f_sf(mid, d1, d2) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi / lo < 1.0 + 1e-10 {
            break;
        }
    }
    (lo * hi).sqrt()
}

/// JSON has no infinity: serde_json writes a non-finite number as `null`; read it back as
/// infinity (an infinite dof or statistic), so a result file with one stays readable.
fn f64_or_inf<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v: Option<f64> = serde::Deserialize::deserialize(d)?;
    Ok(v.unwrap_or(f64::INFINITY))
}

fn pair_or_inf<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let v: [Option<f64>; 2] = serde::Deserialize::deserialize(d)?;
    Ok(v.map(|x| x.unwrap_or(f64::INFINITY)))
}

/// The test of one datum (a spot or a range) against the fit.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DatumTest {
    /// Standardized residual: residual over its own predicted std `sigma sqrt(1 - h_ii)` (a
    /// range, signed: measured - predicted) or the root of the 2-dof quadratic form (a spot);
    /// for a datum set aside, over `sigma sqrt(1 + h_ii)` (its prediction's std).
    #[serde(deserialize_with = "f64_or_inf")]
    pub standardized: f64,
    /// The test statistic: F(d, dof) distributed when the datum fits.
    #[serde(deserialize_with = "f64_or_inf")]
    pub statistic: f64,
    /// Its critical value at the false-alarm rate.
    #[serde(deserialize_with = "f64_or_inf")]
    pub critical: f64,
    /// The reference distribution's degrees of freedom: `F(dof[0], dof[1])` (`dof[1]`
    /// infinite: chi-square(d) / d, the noise given).
    #[serde(deserialize_with = "pair_or_inf")]
    pub dof: [f64; 2],
    /// The statistic's tail probability under that reference.
    #[serde(deserialize_with = "f64_or_inf")]
    pub p_value: f64,
    /// `1 - h_ii` (mean over the spot's two axes): the datum's redundancy.
    #[serde(deserialize_with = "f64_or_inf")]
    pub redundancy: f64,
    /// Whether the datum entered the fit.
    pub in_fit: bool,
    /// Whether the datum can be tested at all (its redundancy is at least
    /// [`MIN_DATUM_REDUNDANCY`] and the reference variance has at least [`MIN_TEST_DOF`]
    /// dof); an untestable datum always passes and is reported as such.
    #[serde(default = "yes")]
    pub testable: bool,
}

fn yes() -> bool {
    true
}

impl DatumTest {
    /// The datum fits: its statistic is at most the critical value.
    pub fn passes(&self) -> bool {
        self.statistic <= self.critical
    }
}

/// Test of a datum with whitened residual `e` (units of the group's sigma, current weights) and
/// hat block `h` (`d x d`, `d` = 1 or 2). `r`: the group's redundancy; `estimated`: whether the
/// group's sigma came from these data.
pub fn test_datum(
    e: &[f64],
    h: &[[f64; 2]; 2],
    in_fit: bool,
    r: f64,
    estimated: bool,
    alpha: f64,
) -> Option<DatumTest> {
    let d = e.len();
    let sgn = if in_fit { -1.0 } else { 1.0 };
    let q = |a: usize, b: usize| (if a == b { 1.0 } else { 0.0 }) + sgn * h[a][b];
    let t = if d == 1 {
        let q0 = q(0, 0);
        if q0.is_nan() || q0 <= 1e-9 {
            return None;
        }
        e[0] * e[0] / q0
    } else {
        let (a, b, c) = (q(0, 0), 0.5 * (q(0, 1) + q(1, 0)), q(1, 1));
        let det = a * c - b * b;
        if !(det > 1e-12 && a > 0.0) {
            return None;
        }
        (c * e[0] * e[0] - 2.0 * b * e[0] * e[1] + a * e[1] * e[1]) / det
    };
    let df = d as f64;
    let redundancy = if d == 1 {
        1.0 - h[0][0]
    } else {
        1.0 - 0.5 * (h[0][0] + h[1][1])
    };
    let standardized = if d == 1 {
        t.sqrt().copysign(e[0])
    } else {
        t.sqrt()
    };
    let (stat, dof) = if !estimated {
        (t / df, [df, f64::INFINITY])
    } else if in_fit {
        // externally studentized: the group's sigma without this datum
        // fewer than 3 degrees of freedom left for the datum-free sigma: not testable (the
        // statistic then runs to infinity for any datum carrying the group's residual)
        let m = r - df;
        if m < 3.0 {
            return None;
        }
        let stat = if t >= r - 1e-9 {
            f64::INFINITY
        } else {
            t * m / (df * (r - t))
        };
        (stat, [df, m])
    } else {
        if r < 3.0 {
            return None;
        }
        (t / df, [df, r])
    };
    Some(DatumTest {
        standardized,
        statistic: stat,
        critical: f_crit(alpha, dof[0], dof[1]),
        dof,
        p_value: if stat.is_finite() {
            f_sf(stat, dof[0], dof[1])
        } else {
            0.0
        },
        redundancy,
        in_fit,
        testable: true,
    })
}

/// A datum in use whose redundancy `1 - h_ii` (mean over a spot's two axes) is below this cannot
/// be tested: its fit residual is then numerically all absorbed (the test is in its prediction
/// form, valid at any leverage above this: a range whose board pose absorbs most of it is tested
/// against that pose's uncertainty). It stays as it is and is reported untestable
/// (`DatumTest::testable` false).
pub const MIN_DATUM_REDUNDANCY: f64 = 1e-6;

/// Fewest effective degrees of freedom of an estimated group variance for its data to be
/// tested against it (with fewer, the F reference has no usable critical value at 0.1 %).
pub const MIN_TEST_DOF: f64 = 2.0;

/// Where a group's variance (the test's reference) came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reference {
    /// Estimated from these data (variance components): the tau test.
    Estimated,
    /// Given by the user: Baarda's test against chi-square.
    Given,
    /// Not estimable from these data (the variance-component iteration ran down to zero with
    /// the group's redundancy: the data agree with any small noise), the stated prior is the
    /// weight: Baarda's test against it. The prediction variance of such a datum is mostly its
    /// board pose's share (`sigma^2 h / (1 - h)`, from the corners), which the prior barely
    /// changes.
    Prior,
    /// Neither (too little redundancy, a stated prior stands in for the weight): the data
    /// cannot be tested against it.
    Unknown,
}

/// Satterthwaite's effective degrees of freedom of a quadratic form `e^T e` whose
/// covariance is `M` (in units of the group's variance): `tr(M)^2 / tr(M^2)`. `M = I - H`
/// restricted to one group is not idempotent when other groups share the parameters, so its
/// sum of squares is not chi-square(r) but a weighted sum of chi-square(1) with weights in
/// [0, 1]; this is the chi-square it is closest to in its first two moments.
/// Given `tr(M)` and `tr(M^2)` (the squared Frobenius norm of the symmetric `M`), so that `M`
/// need not be formed: `(tr(M), tr(M)^2 / tr(M^2))`.
fn satterthwaite(tr: f64, tr2: f64) -> (f64, f64) {
    (tr, if tr2 > 0.0 { tr * tr / tr2 } else { 0.0 })
}

/// A group's variance from its residual sum `ss` over its redundancy `r` (Satterthwaite dof
/// `nu`), pooled with a prior `(v0, nu0)` that counts as `nu0` residuals of variance `v0`:
/// `(ss + nu0 v0) / (r + nu0)` with `nu + nu0` dof (the scaled-inverse-chi-square prior).
fn pooled(ss: f64, r: f64, nu: f64, prior: Option<(f64, f64)>) -> (f64, f64) {
    match prior.filter(|p| p.1 > 0.0 && p.0.is_finite()) {
        Some((v0, nu0)) => ((ss + nu0 * v0) / (r.max(0.0) + nu0), nu.max(0.0) + nu0),
        None if r > 0.0 => (ss / r, nu),
        None => (f64::NAN, nu),
    }
}

/// The outlier tests of one residual group (`kinds`: `[0, 1]` the spots, `[2]` the ranges)
/// of a fit whose variances came from the data (`estimated`) or were given.
///
/// `in_use[v]`: the view's datum of this group entered the fit. A datum in use, rows `D`, is
/// tested against the group's variance estimated **without it**, by the exact (linearized)
/// leave-one-out downdate of the fit: the other residuals become
/// `e_O(i) = e_O + H_OD (I - H_DD)^-1 e_D`, their hat `H(i)_OO = H_OO + H_OD (I - H_DD)^-1
/// H_DO`, so `sigma_(i)^2 = |e_O(i)|^2 / tr(I - H(i)_OO)` with the Satterthwaite dof of
/// `I - H(i)_OO`; the datum's prediction residual is independent of it, so
/// `e_D^T (I - H_DD)^-1 e_D / (d sigma_(i)^2) ~ F(d, nu_(i))` (Pope's tau test made exact for a
/// group that shares its parameters with others; with one group and `M` idempotent it is
/// `T (r - d) / (d (r - T))`). A datum set aside is tested by its prediction,
/// `e^T (I + H_DD)^-1 e / (d sigma^2) ~ F(d, nu)`, with the in-use group's sigma and dof. With
/// the variance given, the reference is chi-square(d) / d (Baarda). `None`: the view has no
/// evaluated datum of this group; a datum in use below [`MIN_DATUM_REDUNDANCY`], or any datum
/// whose reference has fewer than [`MIN_TEST_DOF`] dof, gets a test with `testable` false
/// (never failing; a datum set aside that cannot be tested is not re-admitted by it).
pub fn group_tests(
    hat: &LaserHat,
    kinds: &[usize],
    in_use: &[bool],
    reference: Reference,
    alpha: f64,
    prior: Option<(f64, f64)>,
) -> Vec<Option<DatumTest>> {
    let estimated = reference == Reference::Estimated;
    let nv = in_use.len();
    // the group's rows and whitened residuals, view by view
    let idx: Vec<usize> = (0..hat.rows.len())
        .filter(|&k| kinds.contains(&hat.rows[k].kind))
        .collect();
    let e_of = |k: usize| -> Option<f64> {
        let r = &hat.rows[k];
        match r.kind {
            2 => hat.range.get(r.view).copied().flatten().map(|x| x.0),
            c => hat.spot.get(r.view).copied().flatten().map(|x| x.0[c]),
        }
    };
    let n = idx.len();
    let mut e = DVector::zeros(n);
    for (a, &k) in idx.iter().enumerate() {
        match e_of(k) {
            Some(x) => e[a] = x,
            None => return vec![None; nv],
        }
    }
    // H = A Cov A^T (+ the same view's pose term jp^T C^-1 jp): the entries of
    // [`LaserHat::cross`] as two matrix products
    let am = DMatrix::from_fn(n, NG, |a, p| hat.rows[idx[a]].a[p]);
    let mut h = &am * (&hat.cov * am.transpose());
    for a in 0..n {
        for b in 0..n {
            let (ra, rb) = (&hat.rows[idx[a]], &hat.rows[idx[b]]);
            if ra.view == rb.view {
                h[(a, b)] += ra.jp.dot(&rb.cjp);
            }
        }
    }
    let used: Vec<bool> = idx
        .iter()
        .map(|&k| in_use.get(hat.rows[k].view).copied().unwrap_or(false))
        .collect();
    let used_ix: Vec<usize> = (0..n).filter(|&a| used[a]).collect();
    // the in-use group: sum of squares, redundancy and dof (reference of the set-aside data), of
    // `K = I - H` over the rows in use, with each row's sum of squares `|K_a.|^2` kept for the
    // leave-one-out downdates below
    let kk = |x: usize, y: usize| f64::from(u8::from(x == y)) - h[(x, y)];
    let mut k_row2 = vec![0.0; n];
    for &x in &used_ix {
        k_row2[x] = used_ix.iter().map(|&y| kk(x, y) * kk(x, y)).sum();
    }
    let k_tr: f64 = used_ix.iter().map(|&x| kk(x, x)).sum();
    let k_f2: f64 = used_ix.iter().map(|&x| k_row2[x]).sum();
    let (r_all, nu_all) = satterthwaite(k_tr, k_f2);
    let s_all: f64 = used_ix.iter().map(|&a| e[a] * e[a]).sum();
    // H^2 over the rows in use (formed once, for the downdated `M`'s `tr(M^2)`)
    let mut h2: Option<(Vec<usize>, DMatrix<f64>, DMatrix<f64>)> = None;
    let mut out = vec![None; nv];
    for (v, slot) in out.iter_mut().enumerate() {
        let d_ix: Vec<usize> = (0..n).filter(|&a| hat.rows[idx[a]].view == v).collect();
        if d_ix.is_empty() || d_ix.len() > 2 {
            continue;
        }
        let d = d_ix.len();
        let in_fit = used[d_ix[0]];
        let sgn = if in_fit { -1.0 } else { 1.0 };
        let q = DMatrix::from_fn(d, d, |a, b| {
            f64::from(u8::from(a == b)) + sgn * h[(d_ix[a], d_ix[b])]
        });
        let ed = DVector::from_fn(d, |a, _| e[d_ix[a]]);
        let hd: Vec<f64> = d_ix.iter().map(|&a| h[(a, a)]).collect();
        let mean_h = hd.iter().sum::<f64>() / d as f64;
        let redundancy = if in_fit {
            1.0 - mean_h
        } else {
            // what it would have if admitted: 1 - h / (1 + h)
            1.0 / (1.0 + mean_h.max(0.0))
        };
        let Some(qi) = q.clone().try_inverse() else {
            continue;
        };
        let t = (ed.transpose() * &qi * &ed)[(0, 0)];
        if !t.is_finite() {
            continue;
        }
        // the group's other data in use, and their hat entries to this datum
        let o_ix: Vec<usize> = used_ix
            .iter()
            .copied()
            .filter(|a| !d_ix.contains(a))
            .collect();
        let hod = DMatrix::from_fn(o_ix.len(), d, |a, b| h[(o_ix[a], d_ix[b])]);
        // the reference variance (whitened units) and its dof
        let (s2, nu) = if reference == Reference::Unknown || nu_all.is_nan() {
            (1.0, 0.0)
        } else if !estimated {
            (1.0, f64::INFINITY)
        } else if in_fit {
            let eo = DVector::from_fn(o_ix.len(), |a, _| e[o_ix[a]]) + &hod * (&qi * &ed);
            // M = K_OO - U Q^-1 U^T with U = H_OD, without forming it (o x o per datum):
            // tr M = tr K_OO - tr(Q^-1 G), G = U^T U;
            // |M|^2 = |K_OO|^2 - 2 tr(Q^-1 U^T K_OO U) + tr(Q^-1 G Q^-1 G),
            // U^T K_OO U = G - U^T H_OO U, the last from H^2 over the rows in use
            let (pos, hu, p2) = h2.get_or_insert_with(|| {
                let mut pos = vec![usize::MAX; n];
                for (k, &a) in used_ix.iter().enumerate() {
                    pos[a] = k;
                }
                let hu = DMatrix::from_fn(used_ix.len(), used_ix.len(), |a, b| {
                    h[(used_ix[a], used_ix[b])]
                });
                let p2 = &hu * &hu;
                (pos, hu, p2)
            });
            let pd: Vec<usize> = d_ix.iter().map(|&a| pos[a]).collect();
            let g = hod.transpose() * &hod;
            // U^T H_OO U over O = used \ D: the sums over all rows in use less those through D
            let x = DMatrix::from_fn(d, d, |i, j| {
                let (di, dj) = (pd[i], pd[j]);
                let all: f64 = (0..used_ix.len()).map(|c| hu[(di, c)] * p2[(c, dj)]).sum();
                let via_a: f64 = pd.iter().map(|&a| hu[(di, a)] * p2[(a, dj)]).sum();
                let via_b: f64 = pd.iter().map(|&b| p2[(di, b)] * hu[(b, dj)]).sum();
                let both: f64 = pd
                    .iter()
                    .flat_map(|&a| pd.iter().map(move |&b| (a, b)))
                    .map(|(a, b)| hu[(di, a)] * hu[(a, b)] * hu[(b, dj)])
                    .sum();
                all - via_a - via_b + both
            });
            let k_oo_tr = k_tr - d_ix.iter().map(|&a| kk(a, a)).sum::<f64>();
            let k_oo_f2 = k_f2 - 2.0 * d_ix.iter().map(|&a| k_row2[a]).sum::<f64>()
                + d_ix
                    .iter()
                    .flat_map(|&a| d_ix.iter().map(move |&b| (a, b)))
                    .map(|(a, b)| kk(a, b) * kk(a, b))
                    .sum::<f64>();
            let qg = &qi * &g;
            let tr2 = k_oo_f2 - 2.0 * (&qi * (&g - x)).trace() + (&qg * &qg).trace();
            let (r, nu) = satterthwaite(k_oo_tr - qg.trace(), tr2);
            pooled(eo.norm_squared(), r, nu, prior)
        } else {
            pooled(s_all, r_all, nu_all, prior)
        };
        let df = d as f64;
        // The datum's prediction residual and its covariance (whitened units): the datum's own
        // noise `I` plus the parameters' share `P` (its board pose and the globals). In use:
        // `e_pred = (I - H)^-1 e`, `P = (I - H)^-1 - I`; set aside: `e_pred = e`, `P = H`.
        // Of `P`, the part the group's own data carry, `S = H_DO H_OD` (in use: `(I - H)^-1
        // H_DO H_OD (I - H)^-1`, the leave-one-out hat entries to the group's other data), scales
        // with the group's variance factor `s2` like `I`; the rest comes from the other groups
        // (the corners: thousands of dof) and is taken as known. So the statistic is
        // `e_pred^T (s2 (I + S) + P - S)^-1 e_pred / d`, with Welch-Satterthwaite's dof
        // `nu (tr(s2 (I + S) + P - S) / tr(s2 (I + S)))^2`. With one group and an idempotent
        // `I - H`, `S = P` and this is the tau test above; with `s2 = 1` and `nu` infinite it is
        // `e^T (I -+ H)^-1 e / d` (Baarda). A range whose board pose absorbs most of it
        // (redundancy near 0) is tested against its pose's uncertainty, which the corners pin,
        // not against a range variance with few dof.
        let hh = hod.transpose() * &hod;
        let (e_pred, p_mat, s_mat) = if in_fit {
            (&qi * &ed, &qi - DMatrix::identity(d, d), &qi * hh * &qi)
        } else {
            (ed.clone(), &q - DMatrix::identity(d, d), hh)
        };
        // the share of P that the group's own data carry (`d P / d s2` at the fit: the squared
        // hat entries to the group's other data in use) scales with s2 too; the rest is known
        let s2c = if s2.is_finite() { s2.max(0.0) } else { s2 };
        let own = DMatrix::identity(d, d) + &s_mat;
        let denom = &own * s2c + &p_mat - &s_mat;
        let stat = denom.try_inverse().map_or(f64::NAN, |di| {
            (e_pred.transpose() * di * &e_pred)[(0, 0)] / df
        });
        let (a_tr, b_tr) = (s2c * own.trace(), (p_mat.trace() - s_mat.trace()).max(0.0));
        let nu = if nu.is_finite() && a_tr > 0.0 {
            let k = (a_tr + b_tr) / a_tr;
            nu * k * k
        } else {
            nu
        };
        // numerically a datum in use whose pose absorbs all but 1e-6 of it cannot be resolved
        let testable = (!in_fit || redundancy >= MIN_DATUM_REDUNDANCY)
            && nu >= MIN_TEST_DOF
            && stat.is_finite();
        let standardized = if d == 1 {
            (df * stat).sqrt().copysign(ed[0])
        } else {
            (df * stat).sqrt()
        };
        let (critical, p_value) = if testable {
            (f_crit(alpha, df, nu), f_sf(stat, df, nu))
        } else {
            (f64::INFINITY, 1.0)
        };
        *slot = Some(DatumTest {
            standardized,
            statistic: stat,
            critical,
            dof: [df, nu],
            p_value,
            redundancy,
            in_fit,
            testable,
        });
    }
    out
}

#[cfg(test)]
#[path = "robust_tests.rs"]
mod tests;
