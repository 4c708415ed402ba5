//! Per-view influence of the refined solution: the sandwich (case-resampling) covariance of the
//! global parameters, plain and leverage-corrected.
//!
//! Why: a bootstrap over views estimates, to first order, the *sandwich* covariance
//! `S^-1 (sum_i g_i g_i^T) S^-1` built from each view's score `g_i` at the fit (HC0 in the
//! regression literature). A view's residuals are fitted residuals: a view that pins a parameter
//! almost alone (high leverage `h_i`, e.g. the nearest and farthest spots for the beam origin,
//! which is an extrapolation to range zero) leaves residuals shrunk by about `1 - h_i`, so HC0 and
//! the bootstrap under-state that parameter's variance. HC2 divides each view's contribution by
//! its leverage, `(I - A_i S^-1)^-1/2 g_i`, and is unbiased for a linear model. The ratio
//! `sqrt(HC2_kk / HC0_kk)` is the per-parameter correction the bootstrap applies
//! ([`crate::validate::bootstrap`]).
//!
//! Views are the resampling units: each one's score and normal-matrix contribution are taken
//! after eliminating its own board pose (Schur complement), which is what a view brings to the
//! global parameters.
#![warn(missing_docs)] // issue 20: every public item documented

use super::lm::{Normal, Problem};
use super::model::{JointProblem, State, Usage};
use nalgebra::{DMatrix, DVector};

/// Sandwich covariances of the global parameters (weighted-residual units, like the solver's).
#[derive(Clone, Debug)]
pub struct Sandwich {
    /// Views that contributed.
    pub views: usize,
    /// HC0: what a view bootstrap estimates to first order.
    pub hc0: DMatrix<f64>,
    /// HC2: leverage-corrected.
    pub hc2: DMatrix<f64>,
    /// Largest per-view leverage (largest eigenvalue of `S^-1/2 A_i S^-1/2`).
    pub max_leverage: f64,
    /// Effective degrees of freedom of each diagonal entry of HC2 (Satterthwaite over the
    /// views' contributions `psi_ik^2`: `(sum_i psi_ik^2)^2 / sum_i psi_ik^4`): how many views
    /// carry the parameter.
    pub dof: Vec<f64>,
}

impl Sandwich {
    /// `sqrt(HC2_kk / HC0_kk)` per global parameter (1 where undefined, e.g. a fixed one).
    pub fn leverage_factors(&self) -> Vec<f64> {
        (0..self.hc0.nrows())
            .map(|k| {
                let (a, b) = (self.hc0[(k, k)], self.hc2[(k, k)]);
                if a > 0.0 && b.is_finite() && b > 0.0 {
                    (b / a).sqrt()
                } else {
                    1.0
                }
            })
            .collect()
    }
}

/// Sandwich covariances at the solution `s` of `p`. `None` with fewer than 2 contributing views
/// or a singular reduced normal matrix.
pub fn view_sandwich(p: &JointProblem, s: &State) -> Option<Sandwich> {
    super::counters::bump(super::counters::Counter::Sandwiches);
    let ng = p.n_global();
    let nb = p.n_blocks();
    let fixed = p.fixed();
    let mut parts: Vec<(DMatrix<f64>, DVector<f64>)> = Vec::new();
    let mut total = DMatrix::<f64>::zeros(ng, ng);
    let mut ne = Normal::zeros(ng, nb);
    // one problem whose usage holds view i's data only, moved from view to view
    let none = vec![false; nb];
    let mut q = JointProblem::new(
        p.obs,
        p.cfg.clone(),
        Usage {
            corners: none.clone(),
            spot: none.clone(),
            range: none,
        },
    );
    for i in 0..nb {
        if i > 0 {
            q.usage.corners[i - 1] = false;
            q.usage.spot[i - 1] = false;
            q.usage.range[i - 1] = false;
        }
        q.usage.corners[i] = p.usage.corners[i];
        q.usage.spot[i] = p.usage.spot[i];
        q.usage.range[i] = p.usage.range[i];
        if !(q.usage.corners[i] || q.usage.spot[i] || q.usage.range[i]) {
            continue;
        }
        ne.a.fill(0.0);
        ne.g.fill(0.0);
        let bl = &mut ne.blocks[i];
        bl.b.fill(0.0);
        bl.c.fill(0.0);
        bl.r.fill(0.0);
        q.linearize(s, &mut ne);
        let bl = &ne.blocks[i];
        // eliminate the view's own pose: what the view tells the global parameters
        let (mut a, mut g) = (ne.a.clone(), ne.g.clone());
        if bl.c.diagonal().iter().any(|d| *d != 0.0) {
            let ci = bl.c.cholesky()?.inverse();
            let bci = &bl.b * ci;
            a -= &bci * bl.b.transpose();
            g -= &bci * bl.r;
        }
        for (k, &f) in fixed.iter().enumerate() {
            if f {
                a.row_mut(k).fill(0.0);
                a.column_mut(k).fill(0.0);
                g[k] = 0.0;
            }
        }
        total += &a;
        parts.push((a, g));
    }
    if parts.len() < 2 {
        return None;
    }
    for (k, &f) in fixed.iter().enumerate() {
        if f {
            total[(k, k)] = 1.0;
        }
    }
    // Jacobi scaling: the parameters span ~15 orders of magnitude (l2 against the focal length)
    let d: DVector<f64> = total
        .diagonal()
        .map(|x| if x > 0.0 { 1.0 / x.sqrt() } else { 1.0 });
    let scale = |m: &DMatrix<f64>| DMatrix::from_fn(ng, ng, |i, j| m[(i, j)] * d[i] * d[j]);
    let eig = scale(&total).symmetric_eigen();
    if eig.eigenvalues.iter().any(|e| e.is_nan() || *e <= 1e-12) {
        return None;
    }
    let vs = &eig.eigenvectors;
    // S^-1/2 and S^-1 in the scaled coordinates
    let w = vs * DMatrix::from_diagonal(&eig.eigenvalues.map(|e| 1.0 / e.sqrt())) * vs.transpose();
    let sinv = &w * &w;
    let (mut hc0, mut hc2) = (DMatrix::zeros(ng, ng), DMatrix::zeros(ng, ng));
    let mut max_lev: f64 = 0.0;
    let (mut p2, mut p4) = (vec![0.0; ng], vec![0.0; ng]);
    for (a, g) in &parts {
        let gs = g.component_mul(&d);
        let m = &w * scale(a) * &w;
        let e = m.symmetric_eigen();
        max_lev = max_lev.max(e.eigenvalues.max());
        // (I - M)^-1/2, leverage capped: a view that alone fixes a direction (h -> 1) would
        // otherwise blow up; 0.95 bounds the correction at 4.5x
        let f = e
            .eigenvalues
            .map(|h| 1.0 / (1.0 - h.clamp(0.0, 0.95)).sqrt());
        let corr = &e.eigenvectors * DMatrix::from_diagonal(&f) * e.eigenvectors.transpose();
        let psi0 = &sinv * &gs;
        let psi2 = &w * (corr * (&w * &gs));
        hc0 += &psi0 * psi0.transpose();
        hc2 += &psi2 * psi2.transpose();
        for k in 0..ng {
            let x = psi2[k] * psi2[k];
            p2[k] += x;
            p4[k] += x * x;
        }
    }
    let unscale = |m: DMatrix<f64>| DMatrix::from_fn(ng, ng, |i, j| m[(i, j)] * d[i] * d[j]);
    let (mut hc0, mut hc2) = (unscale(hc0), unscale(hc2));
    for (k, &f) in fixed.iter().enumerate() {
        if f {
            for m in [&mut hc0, &mut hc2] {
                m.row_mut(k).fill(0.0);
                m.column_mut(k).fill(0.0);
            }
        }
    }
    Some(Sandwich {
        views: parts.len(),
        hc0,
        hc2,
        max_leverage: max_lev,
        dof: p2
            .iter()
            .zip(&p4)
            .map(|(a, b)| if *b > 0.0 { a * a / b } else { 0.0 })
            .collect(),
    })
}
