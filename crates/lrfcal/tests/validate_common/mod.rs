//! Shared helpers of the validate_* tests: small rigs (fast) and noise-only resampling.
#![allow(dead_code, unused_imports)]

use lrfcal::obs::{Board, Observations};
use lrfcal::sim::{Noise, Rig, Scenario};

/// Table-2 camera with a 7x5 board of 20 mm (35 corners): fast, visible spot.
pub fn small_table2() -> Rig {
    let mut r = Rig::table2();
    r.board = Board {
        cols: 7,
        rows: 5,
        square_mm: 20.0,
    };
    r
}

/// Wide-angle altimeter-like rig with a 6x5 board.
pub fn small_wide() -> Rig {
    let mut r = Rig::scenario(Scenario::WideAngle);
    r.board = Board {
        cols: 6,
        rows: 5,
        square_mm: 45.0,
    };
    r
}

/// Add Gaussian noise to noise-free observations (same poses, new noise: the spread over such
/// seeds is what the formal covariance predicts).
pub fn noisy(clean: &Observations, n: Noise, seed: u64) -> Observations {
    n.perturb(clean, seed)
}

pub use lrfcal::stats::{median_owned as median, std_dev};

/// The reported parameters ([`lrfcal::validate::param_values`], about `base`) of a calibration of
/// `clean` with fresh noise `n` for every seed of `seeds` (in parallel): the spread over noise
/// seeds that a bootstrap std is compared with.
pub fn values_over_noise_seeds(
    clean: &Observations,
    n: Noise,
    seeds: std::ops::Range<u64>,
    base: &lrfcal::Calibration,
    opts: &lrfcal::Options,
) -> Vec<Vec<(String, f64)>> {
    use rayon::prelude::*;
    seeds
        .into_par_iter()
        .map(|s| {
            let cal = lrfcal::calibrate(&noisy(clean, n, s), opts).expect("calibration");
            lrfcal::validate::param_values(&cal, base, opts).expect("laser in the calibration")
        })
        .collect()
}
