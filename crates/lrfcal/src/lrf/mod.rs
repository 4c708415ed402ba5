//! 2-D line-scan LRFs and 3-D LiDARs calibrated with the same checkerboard, the same camera
//! calibration and the same refinement machinery as the 1-D case (project issue #6).
//!
//! Pipeline of [`calibrate_scans`]:
//! 1. camera-only calibration ([`crate::calibrate`], corners only) -> board planes
//!    `n_i . X = d_i` in the camera frame;
//! 2. board candidates in every scan ([`segment`]): straight segments (2-D) or bounded plane
//!    regions (3-D), gated by the board's size; a user [`Region`] when automation fails;
//! 3. which candidate is the board: RANSAC over views of the closed-form extrinsic
//!    ([`closed_form`]: Zhang-Pless for 2-D, plane-to-plane for 3-D), then every view's board
//!    points re-taken *guided* by that extrinsic (points within the printed pattern's rectangle and
//!    near its plane);
//! 4. joint Levenberg-Marquardt ([`problem`]) over camera, extrinsic and board poses with corner
//!    and point-to-plane residuals weighted by their noise (re-estimated), outlier points
//!    rejected; covariance -> uncertainty of the 6-DOF extrinsic, observability warnings.
//!
//! Convention: `X_c = R X_l + t` (laser to camera, mm), like the 1-D result.
#![allow(clippy::needless_range_loop)]

pub mod closed_form;
pub mod coverage;
#[cfg(feature = "detect")]
pub mod dataset;
mod diagnose;
pub mod hints;
pub mod io;
mod observability;
pub mod observe;
mod params;
mod pipeline;
pub mod problem;
pub mod range_model;
mod result;
pub mod segment;
mod select;
pub mod select3d;
pub mod sim;
mod writeup;

pub use diagnose::*;
pub use observability::*;
pub(crate) use params::*;
pub use pipeline::*;
pub use result::*;
pub use select::*;
use writeup::*;

use crate::calib::{
    uncertainty_of, CameraResult, CenterMode, LaserResult, Options, RangeModel, Uncertainty,
    ViewBase, Warning,
};
use crate::camera::ModelKind;
use crate::error::{Error, Result, WarningKind};
use crate::geometry::Pose;
use crate::laser::LaserKind;
use crate::obs::Observations;
use crate::refine::camera_block::{CameraBlock, N_CAM};
use crate::refine::lm::{covariance, minimize, Normal, Problem};
use closed_form::PlanePoints;
use nalgebra::{DMatrix, Matrix3, Vector3};
use problem::{Config, NoiseModel, ScanProblem, State, I_ER, I_RB, I_RS, NG};
use rand::{Rng, SeedableRng};
use segment::{Candidate, Gate};
use serde::{Deserialize, Serialize};

pub use segment::Region;
