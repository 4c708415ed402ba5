//! Validation of a calibration on the user's own data: is the result right, and is its reported
//! uncertainty honest?
//!
//! - [`kfold`] / [`leave_one_out`]: calibrate without some views, then predict them (their corners
//!   after re-estimating only their board pose, their range through the beam-plane intersection of
//!   paper eq. 29-31, their spot pixel); outlying views are flagged.
//! - [`split_half`]: calibrate two disjoint halves and compare the projections over the image and
//!   the laser ray with what the two covariances predict (the cross-validation idea of mrcal).
//! - [`bootstrap`]: resample views with replacement, re-run the whole pipeline, report the
//!   bootstrap standard deviation of every parameter beside the formal one (the inverse of the
//!   Gauss-Newton matrix of eq. 33, scaled by the residual variance factor).
//! - [`select_range_model`]: fit `measured = s * true + b` with each of the four range models and
//!   test which terms the data support (likelihood ratio, AIC, BIC).
//!
//! Everything runs in parallel with rayon and is deterministic for a given seed whatever the number
//! of threads.

mod bootstrap;
mod holdout;
mod kfold;
pub(crate) mod range_model;
mod resampling;
mod scans;
mod split;
pub(crate) use crate::stats;

pub use crate::calib::{model_name, LrTest, RangeModelFit, RangeModelSelection};
pub use crate::obs::subset;
#[cfg(test)]
pub(crate) use bootstrap::conditioned;
pub use bootstrap::{
    bootstrap, bootstrap_with_progress, param_values, resample, resample_m, BootstrapOptions,
    BootstrapReport, ParamSpread,
};
pub use holdout::{fit_pose, predict_view, HeldOutView};
pub use kfold::{kfold, leave_one_out, KFoldOptions, KFoldReport};
pub use range_model::{calibrate_with_range_selection, select_range_model};
pub use scans::{
    bootstrap_scans, bootstrap_scans_report, camera_of_result, compare_extrinsics, jackknife_scans,
    kfold_scans, predict_scan_view, segmented_observations, split_half_scans, ExtrinsicDiff,
};
pub use split::{
    split_half, LaserDiff, ProjectionDiff, SplitHalfOptions, SplitHalfReport, SplitResult,
};
pub use stats::{chi2_sf, median, robust_scale};

use crate::calib::{camera_of, CenterMode, LaserMode, Options};
use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::obs::Observations;
use crate::refine::model::{CameraBlock, State, I_O, I_RB, I_RS, NG, N_CAM};
use crate::Calibration;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Views a calibration needs: 3 boards for the camera; an invisible beam needs 6 views with a
/// range (the RANSAC plane-point solve), a visible one 2 views with a spot and a range.
pub fn min_views(obs: &Observations, opts: &Options) -> usize {
    let with_range = obs.views.iter().any(|v| v.range_mm.is_some());
    if !with_range {
        return 3;
    }
    let spots = obs.views.iter().filter(|v| v.laser_px.is_some()).count();
    let visible = match opts.laser {
        LaserMode::Visible => true,
        LaserMode::Invisible => false,
        LaserMode::Auto => spots >= 2,
    };
    if visible {
        3
    } else {
        6
    }
}

/// A deterministic permutation of `0..n` for `seed`.
pub fn permutation(n: usize, seed: u64) -> Vec<usize> {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        p.swap(i, j);
    }
    p
}

/// The global parameter vector of a result in the layout of [`crate::calib::PARAM_NAMES`] (the
/// layout of [`Calibration::covariance`]); the two direction entries are 0 (tangent increments
/// about the result's own direction).
pub fn params_of(cal: &Calibration) -> [f64; NG] {
    let s = cal.covariance_scale;
    let mut g = [0.0; NG];
    g[..N_CAM].copy_from_slice(&CameraBlock::of_camera(&cal.camera(), s).0);
    if let Some(l) = &cal.laser {
        g[I_O..I_O + 3].copy_from_slice(&l.origin);
        g[I_RS] = l.range_scale - 1.0;
        g[I_RB] = l.range_offset_mm;
    }
    g
}

/// The camera of a parameter vector in the layout of [`params_of`].
pub fn camera_from_params(g: &[f64; NG], cal: &Calibration, opts: &Options) -> Camera {
    let s = State {
        g: *g,
        orient: Vector3::z(),
        rot: vec![],
        trans: vec![],
    };
    camera_of(
        &s,
        cal.camera.model,
        opts.model.center == CenterMode::Tied,
        cal.covariance_scale,
    )
}

/// The covariance of a result as a matrix (NaN entries kept).
pub fn covariance_matrix(cal: &Calibration) -> Option<nalgebra::DMatrix<f64>> {
    if cal.covariance.len() != NG || cal.covariance.iter().any(|r| r.len() != NG) {
        return None;
    }
    Some(nalgebra::DMatrix::from_fn(NG, NG, |i, j| {
        cal.covariance[i][j]
    }))
}

pub(crate) fn too_few(usable: usize, needed: usize, hint: String) -> Error {
    Error::TooFewViews {
        usable,
        needed,
        hint,
    }
}

/// Ensure `idx` leaves enough views; a helper for the hold-out schemes.
pub(crate) fn check_training(n_train: usize, need: usize, what: &str) -> Result<()> {
    if n_train < need {
        return Err(too_few(n_train, need, what.to_string()));
    }
    Ok(())
}
