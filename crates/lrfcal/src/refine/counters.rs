//! Work counters of the refinement core (what one calibration costs): Levenberg-Marquardt runs
//! and iterations, full linearisations (Jacobian evaluations), cost evaluations, covariance
//! inversions, hat-matrix formations, variance-component rounds and datum-test rounds.
//!
//! Process-wide relaxed atomics (a few increments per LM iteration, nothing per residual); the
//! library never prints them. Read them with [`snapshot`] around a call, as
//! `examples/cpu_time.rs` does (`docs/pipeline.md`, "cost of one calibration").
#![warn(missing_docs)]

use std::sync::atomic::{AtomicUsize, Ordering};

/// One counter of [`Counts`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Counter {
    /// Levenberg-Marquardt runs (`minimize_with` calls).
    LmRuns,
    /// LM iterations (trial steps, accepted or not).
    LmIterations,
    /// LM trial steps rejected (the cost rose: their linearisation is discarded).
    LmRejected,
    /// Full linearisations: the Jacobian of every residual, accumulated into the normal equations.
    Linearizations,
    /// Cost evaluations (residuals only).
    CostEvals,
    /// Covariance inversions (inverse Schur complement of the normal equations).
    Covariances,
    /// Hat-matrix formations of the laser data (`robust::laser_hat`).
    LaserHats,
    /// Variance-component fits (`fit_vce` calls).
    VceFits,
    /// Variance-component rounds (re-weight and re-fit) over all fits.
    VceRounds,
    /// Datum-test rounds (every spot and range tested, `datum_tests` calls).
    DatumTestRounds,
    /// Per-view sandwich covariances (`influence::view_sandwich` calls).
    Sandwiches,
}

const N: usize = 11;
static COUNTS: [AtomicUsize; N] = [const { AtomicUsize::new(0) }; N];

/// Add one to a counter.
#[inline]
pub fn bump(c: Counter) {
    COUNTS[c as usize].fetch_add(1, Ordering::Relaxed);
}

/// Add `k` to a counter.
#[inline]
pub fn add(c: Counter, k: usize) {
    COUNTS[c as usize].fetch_add(k, Ordering::Relaxed);
}

/// The counters' values at one moment (subtract two snapshots with [`Counts::since`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts(pub [usize; N]);

/// Names of the counters, in [`Counter`] order.
pub const NAMES: [&str; N] = [
    "LM runs",
    "LM iterations",
    "LM rejected steps",
    "linearisations (Jacobians)",
    "cost evaluations",
    "covariance inversions",
    "laser hat matrices",
    "VCE fits",
    "VCE rounds",
    "datum-test rounds",
    "sandwich covariances",
];

/// The counters now.
pub fn snapshot() -> Counts {
    Counts(std::array::from_fn(|k| COUNTS[k].load(Ordering::Relaxed)))
}

impl Counts {
    /// The work done between `earlier` and `self`.
    pub fn since(&self, earlier: &Counts) -> Counts {
        Counts(std::array::from_fn(|k| {
            self.0[k].saturating_sub(earlier.0[k])
        }))
    }

    /// One counter's value.
    pub fn get(&self, c: Counter) -> usize {
        self.0[c as usize]
    }
}

impl std::fmt::Display for Counts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = NAMES
            .iter()
            .zip(self.0)
            .map(|(n, v)| format!("{n} {v}"))
            .collect();
        write!(f, "{}", parts.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapshots_count_the_work_between_them() {
        let a = snapshot();
        bump(Counter::LmRuns);
        add(Counter::LmIterations, 3);
        let d = snapshot().since(&a);
        // other tests may run LM concurrently: at least what was added here
        assert!(d.get(Counter::LmRuns) >= 1);
        assert!(d.get(Counter::LmIterations) >= 3);
    }
}
