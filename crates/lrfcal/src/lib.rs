//! # lrfcal
//!
//! Calibration of a camera combined with a laser range finder (LRF) from checkerboard views, after
//! Zhang, Zhao, Liu, Yan & Ma, "A Convenient Calibration Method for LRF-Camera Combination Systems
//! Based on a Checkerboard", Sensors 19(6):1315, 2019.
//!
//! Data flows one way:
//! [`obs`] (observations) -> [`init`] (linear, non-iterative estimate, paper section 4)
//! -> [`refine`] (joint Levenberg-Marquardt, section 4.4, with covariance)
//! -> [`calib::Calibration`] (parameters, uncertainty, metrics).
//! [`sim`] makes ground-truth data; [`camera`] and [`geometry`] are the models underneath.
//!
//! Cargo features (all on by default): `io` (dataset folders: `board.toml`, `ranges.csv`, images,
//! scans), `detect` (image decoding, checkerboard and spot detection, rendered images; implies
//! `io`) and `report` (HTML reports and SVG plots). With `--no-default-features` the crate is the
//! solver alone: observations in, [`Calibration`] out, no `image`, `plotters` or `toml`.

// Every public item documented (issue 20).
#![warn(missing_docs)]
// No unwrap/expect in library code (tests excepted): every failure on user data is an Error.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod calib;
pub mod camera;
pub use calib::checks;
pub mod cputime;
#[cfg(feature = "detect")]
#[allow(missing_docs)]
pub mod detect;
pub mod error;
pub mod export;
pub mod geometry;
pub mod init;
pub mod io;
pub mod laser;
pub mod lrf;
pub mod metrics;
pub mod obs;
pub mod refine;
pub mod report;
pub mod settings;
pub mod sim;
pub mod stats;
pub mod study;
pub mod summary;
pub mod undistort;
pub mod validate;

pub use calib::{calibrate, Calibration, Options};
pub use error::{Error, Result};
pub use obs::{Board, Observations, View};
