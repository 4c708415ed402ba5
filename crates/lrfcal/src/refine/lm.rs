//! Levenberg-Marquardt on problems with a small global block and many 6-parameter per-view blocks
//! (board poses). The normal equations are reduced by a Schur complement over the per-view blocks,
//! so one iteration costs O(views) and the dense solve is only the global block's size.
//!
//! Minimises `1/2 |r|^2`; each step solves `(J^T J + mu D) delta = -J^T r` with Marquardt's
//! diagonal `D` (scale invariant, which matters when parameters differ by orders of magnitude).

use nalgebra::{DMatrix, DVector, SMatrix, SVector};

/// A 6x6 block: one board pose's `J_i^T J_i` (CGR increment of eq. 34, translation).
pub type M6 = SMatrix<f64, 6, 6>;
/// A 6-vector: one board pose's step or gradient.
pub type V6 = SVector<f64, 6>;

/// Per-view block of the normal equations.
#[derive(Clone, Debug)]
pub struct Block {
    /// `J_i^T J_i` (6x6).
    pub c: M6,
    /// `J_g^T J_i` (global x 6).
    pub b: DMatrix<f64>,
    /// `J_i^T r`.
    pub r: V6,
}

/// Normal equations `J^T J`, `J^T r` in block form.
#[derive(Clone, Debug)]
pub struct Normal {
    /// `J_g^T J_g` of the global parameters (n_global x n_global).
    pub a: DMatrix<f64>,
    /// `J_g^T r` of the global parameters.
    pub g: DVector<f64>,
    /// The per-view (board pose) blocks, in view order.
    pub blocks: Vec<Block>,
    /// Corner residual rows accumulated (0: not counted); with the cost it gives the variance
    /// factor `2 cost / rows` that [`Settings::step_std_tol`] scales the step test by.
    pub rows: usize,
}

impl Normal {
    /// All-zero normal equations for `n_global` globals and `n_blocks` pose blocks.
    pub fn zeros(n_global: usize, n_blocks: usize) -> Self {
        Self {
            a: DMatrix::zeros(n_global, n_global),
            g: DVector::zeros(n_global),
            blocks: vec![
                Block {
                    c: M6::zeros(),
                    b: DMatrix::zeros(n_global, 6),
                    r: V6::zeros()
                };
                n_blocks
            ],
            rows: 0,
        }
    }

    /// Zero the rows and columns of fixed global parameters (unit diagonal keeps it solvable).
    pub fn fix(&mut self, fixed: &[bool]) {
        for (k, &f) in fixed.iter().enumerate() {
            if f {
                self.a.row_mut(k).fill(0.0);
                self.a.column_mut(k).fill(0.0);
                self.a[(k, k)] = 1.0;
                self.g[k] = 0.0;
                for bl in &mut self.blocks {
                    bl.b.row_mut(k).fill(0.0);
                }
            }
        }
        // a view block with no residual (unused view) is made inert
        for bl in &mut self.blocks {
            if bl.c.diagonal().iter().all(|d| *d == 0.0) {
                bl.c = M6::identity();
            }
        }
    }
}

/// A least-squares problem in block form.
pub trait Problem {
    /// The parameters the problem is solved for (globals and per-view poses).
    type State: Clone;
    /// Number of global parameters (the dense block).
    fn n_global(&self) -> usize;
    /// Number of 6-parameter per-view blocks.
    fn n_blocks(&self) -> usize;
    /// Fixed global parameters.
    fn fixed(&self) -> Vec<bool>;
    /// Fill the normal equations at `s`; returns the cost `1/2 |r|^2`.
    fn linearize(&self, s: &Self::State, ne: &mut Normal) -> f64;
    /// Cost at `s`; `f64::INFINITY` where the model cannot be evaluated.
    fn cost(&self, s: &Self::State) -> f64;
    /// [`Problem::linearize`] when its cost is exactly [`Problem::cost`] and every residual
    /// could be evaluated; `None` otherwise (the default). Lets LM linearise a trial step once
    /// instead of evaluating its cost first and linearising it again once accepted.
    fn linearize_exact(&self, _s: &Self::State, _ne: &mut Normal) -> Option<f64> {
        None
    }
    /// Apply a step (global part, per-view parts).
    fn apply(&self, s: &Self::State, dg: &DVector<f64>, db: &[V6]) -> Self::State;
}

/// Solve the damped system by the Schur complement. `None` if singular.
pub fn solve(ne: &Normal, mu: f64) -> Option<(DVector<f64>, Vec<V6>)> {
    let n = ne.a.nrows();
    let mut s = ne.a.clone();
    for k in 0..n {
        s[(k, k)] += mu * ne.a[(k, k)].max(1e-12);
    }
    let mut rhs = -ne.g.clone();
    let mut cinv = Vec::with_capacity(ne.blocks.len());
    for bl in &ne.blocks {
        let mut c = bl.c;
        for k in 0..6 {
            c[(k, k)] += mu * bl.c[(k, k)].max(1e-12);
        }
        let ci = c.cholesky()?.inverse();
        let bci = &bl.b * ci; // g x 6
        s -= &bci * bl.b.transpose();
        rhs += &bci * bl.r; // - (-B C^-1 r_i)
        cinv.push(ci);
    }
    // Jacobi-scaled Cholesky of the reduced system
    let d: DVector<f64> = s
        .diagonal()
        .map(|x| if x > 0.0 { 1.0 / x.sqrt() } else { 1.0 });
    let ss = DMatrix::from_fn(n, n, |i, j| s[(i, j)] * d[i] * d[j]);
    let y = ss.cholesky()?.solve(&rhs.component_mul(&d));
    let dg = y.component_mul(&d);
    let db = ne
        .blocks
        .iter()
        .zip(&cinv)
        .map(|(bl, ci)| ci * (-bl.r - bl.b.transpose() * &dg))
        .collect();
    Some((dg, db))
}

/// `dx^T H dx` of a step `(dg, db)` in the (undamped) normal matrix of `ne`:
/// `dg^T A dg + 2 sum dg^T B_i db_i + sum db_i^T C_i db_i`.
pub fn step_norm2(ne: &Normal, dg: &DVector<f64>, db: &[V6]) -> f64 {
    let mut q = dg.dot(&(&ne.a * dg));
    for (bl, d) in ne.blocks.iter().zip(db) {
        let bd = &bl.b * d;
        q += 2.0 * dg.dot(&bd) + d.dot(&(bl.c * d));
    }
    q
}

/// Covariance of the global parameters (`(J^T J)^-1` restricted to the global block, i.e. the
/// inverse Schur complement) and the 6x6 marginal covariance of each view block. Fixed parameters
/// get zero variance.
pub fn covariance(ne: &Normal, fixed: &[bool]) -> Option<(DMatrix<f64>, Vec<M6>)> {
    super::counters::bump(super::counters::Counter::Covariances);
    let n = ne.a.nrows();
    let mut s = ne.a.clone();
    let mut cinv = Vec::with_capacity(ne.blocks.len());
    for bl in &ne.blocks {
        let ci = bl.c.cholesky()?.inverse();
        s -= &bl.b * ci * bl.b.transpose();
        cinv.push(ci);
    }
    let d: DVector<f64> = s
        .diagonal()
        .map(|x| if x > 0.0 { 1.0 / x.sqrt() } else { 1.0 });
    let ss = DMatrix::from_fn(n, n, |i, j| s[(i, j)] * d[i] * d[j]);
    let inv = ss.cholesky()?.inverse();
    let mut cov = DMatrix::from_fn(n, n, |i, j| inv[(i, j)] * d[i] * d[j]);
    for (k, &f) in fixed.iter().enumerate() {
        if f {
            cov.row_mut(k).fill(0.0);
            cov.column_mut(k).fill(0.0);
        }
    }
    let blocks = ne
        .blocks
        .iter()
        .zip(&cinv)
        .map(|(bl, ci)| {
            let x = bl.b.transpose() * &cov * &bl.b; // 6x6 dynamic
            ci + ci * M6::from_fn(|i, j| x[(i, j)]) * ci
        })
        .collect();
    Some((cov, blocks))
}

/// Outcome of a run.
#[derive(Clone, Debug)]
pub struct Report {
    /// Iterations run (accepted and rejected trial steps).
    pub iterations: usize,
    /// Cost `1/2 |r|^2` at the start.
    pub initial_cost: f64,
    /// Cost at the end.
    pub final_cost: f64,
    /// The decrease fell below the tolerances of [`Settings`] or no descent step is left at the
    /// damping limit; false: the iteration cap (or a system singular at every damping) ended it.
    pub converged: bool,
}

/// Stopping and damping settings of [`minimize_with`].
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// Iteration cap.
    pub max_iter: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction. With the cost
    /// `0.5 chi^2` of `N` residuals, a relative decrease `rel` moves the parameters by about
    /// `sqrt(2 N rel)` standard deviations (`1e-9` at `N = 10^4`: 0.005 sigma).
    pub rel_tol: f64,
    /// Stop when an accepted step lowers the cost by less than this (cost units).
    pub abs_tol: f64,
    /// Initial damping (relative to the normal matrix's diagonal). Small for a warm start near
    /// the optimum: damping slows progress along the nearly-degenerate centre/principal-point
    /// valley, and a failed step raises it anyway.
    pub mu0: f64,
    /// Stop before trying a step that moves every parameter by less than this many standard
    /// deviations (0: off). The step `dx` of the normal matrix `H` moves parameter `k` by at
    /// most `sqrt(dx^T H dx / s0^2)` of its std `s0 sqrt((H^-1)_kk)` (Cauchy-Schwarz), with the
    /// variance factor `s0^2 = 2 cost / rows` ([`Normal::rows`]); the step is then not worth its
    /// linearisation.
    pub step_std_tol: f64,
}

impl Settings {
    /// Defaults for a start of unknown quality.
    pub fn new(max_iter: usize) -> Self {
        Self {
            max_iter,
            rel_tol: 1e-13,
            abs_tol: 1e-6,
            mu0: 1e-4,
            step_std_tol: 1e-3,
        }
    }
}

/// Levenberg-Marquardt from `s0` with [`Settings::new`].
pub fn minimize<P: Problem>(p: &P, s0: P::State, max_iter: usize) -> (P::State, Report) {
    minimize_with(p, s0, Settings::new(max_iter))
}

/// Levenberg-Marquardt from `s0`.
pub fn minimize_with<P: Problem>(p: &P, s0: P::State, set: Settings) -> (P::State, Report) {
    let (s, rep, _) = minimize_normal(p, s0, set);
    (s, rep)
}

/// [`minimize_with`], also returning the normal equations at the returned state with the fixed
/// parameters masked ([`Normal::fix`]): exactly what linearising the problem there gives, so a
/// caller that needs them (covariance, hat matrix) does not linearise again.
pub fn minimize_normal<P: Problem>(
    p: &P,
    s0: P::State,
    set: Settings,
) -> (P::State, Report, Normal) {
    super::counters::bump(super::counters::Counter::LmRuns);
    let max_iter = set.max_iter;
    let fixed = p.fixed();
    let mut s = s0;
    let mut ne = Normal::zeros(p.n_global(), p.n_blocks());
    // Steps are judged on the objective itself: with a robust loss the linearisation's cost is
    // the reweighted (IRLS) surrogate, which lies below the objective, and comparing a trial's
    // objective with it would reject every step near the optimum.
    let mut cost = match p.linearize_exact(&s, &mut ne) {
        Some(c) => c,
        None => {
            ne = Normal::zeros(p.n_global(), p.n_blocks());
            p.linearize(&s, &mut ne);
            p.cost(&s)
        }
    };
    ne.fix(&fixed);
    let initial_cost = cost;
    let mut mu = set.mu0;
    let mut converged = false;
    let mut it = 0;
    while it < max_iter {
        it += 1;
        let Some((dg, db)) = solve(&ne, mu) else {
            mu *= 10.0;
            if mu > 1e12 {
                break;
            }
            continue;
        };
        if set.step_std_tol > 0.0 && ne.rows > 0 && cost.is_finite() {
            let s02 = 2.0 * cost / ne.rows as f64;
            if step_norm2(&ne, &dg, &db) < set.step_std_tol.powi(2) * s02 {
                converged = true;
                break;
            }
        }
        let trial = p.apply(&s, &dg, &db);
        let mut ne_trial = Normal::zeros(p.n_global(), p.n_blocks());
        let exact = p.linearize_exact(&trial, &mut ne_trial);
        let c = exact.unwrap_or_else(|| p.cost(&trial));
        if c.is_finite() && c <= cost {
            let rel = (cost - c) / cost.max(1e-300);
            let cost_before = cost;
            s = trial;
            // shrink fast: the centre/principal-point valley is narrow, so even a small damping
            // slows the approach to the minimum to a crawl
            mu = (mu / 10.0).max(1e-15);
            cost = c;
            if exact.is_none() {
                ne_trial = Normal::zeros(p.n_global(), p.n_blocks());
                p.linearize(&s, &mut ne_trial);
            }
            ne_trial.fix(&fixed);
            ne = ne_trial;
            // Stop when the decrease is far below the noise (see `Settings`; Gauss-Newton
            // converges only linearly on noisy data) or below round-off.
            if cost_before - cost < set.abs_tol || rel < set.rel_tol || cost < 1e-28 {
                converged = true;
                break;
            }
        } else {
            super::counters::bump(super::counters::Counter::LmRejected);
            mu *= 4.0;
            if mu > 1e12 {
                converged = true; // no descent direction left at this precision
                break;
            }
        }
    }
    super::counters::add(super::counters::Counter::LmIterations, it);
    (
        s,
        Report {
            iterations: it,
            initial_cost,
            final_cost: cost,
            converged,
        },
        ne,
    )
}
