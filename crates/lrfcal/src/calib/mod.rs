//! The calibration pipeline: validate observations -> linear estimate ([`crate::init`]) -> joint
//! refinement ([`crate::refine`]) with noise re-estimation and outlier rejection -> covariance ->
//! [`Calibration`] (the result file).

pub mod checks;
mod degeneracy;
mod options;
mod outliers;
mod pipeline;
mod range_start;
mod refine_loop;
mod result;
mod sanitize;
mod state;
mod vce;
mod writeup;

pub use degeneracy::*;
pub use options::*;
use outliers::*;
pub use pipeline::*;
use range_start::*;
use refine_loop::*;
pub use result::*;
pub use sanitize::*;
pub use state::*;
use vce::*;
pub use writeup::*;

use crate::camera::{Brown, Camera, Distortion, Division, Intrinsics, ModelKind};
pub use crate::error::Warning;
use crate::error::{Error, Result, WarningKind};
use crate::geometry::{Pose, PoseRecord};
use crate::init::{linear_estimate_with_noise, LinearEstimate};
use crate::laser::Beam;
use crate::obs::Observations;
pub use crate::refine::camera_block::{CenterMode, ModelOptions};
use crate::refine::lm::{covariance, minimize_with, Normal, Problem, Settings};
use crate::refine::model::*;
use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
