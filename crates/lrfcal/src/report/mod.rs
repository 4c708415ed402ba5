//! Self-contained HTML report of a calibration: one file, inline SVG plots drawn with plotters,
//! no network access, opens from disk.
//!
//! Contents: parameters with standard deviations, warnings, views used / rejected and why;
//! per-view reprojection error bars and the residual scatter by view (the paper's Figure 9);
//! corner coverage of the image with empty cells flagged and the distortion field (eq. 2) as
//! colour, contours and arrows; the camera, boards, beam and spots in 3-D (the paper's Figure 10)
//! with fixed top / side projections and a yaw slider (pre-rendered angles, a few lines of inline
//! JavaScript); laser residuals against range with a trend line (range bias / scale error).
//!
//! `lrfcal report result.json -o report.html` and `lrfcal calibrate ... --report report.html`
//! both call [`render_html`]. A 2-D / 3-D scanner result ([`crate::lrf::LrfCalibration`]) has its
//! own sections (extrinsic with its std, joint vs camera-only camera, per-view point-to-plane
//! residuals, the scan points taken as board points): [`lrf::render_lrf_html`], same page style.

#![warn(missing_docs)]

//!
//! The text summaries ([`text`]) need no feature; the HTML pages and plots need `report`.

#[cfg(feature = "report")]
mod bars;
/// What the plots draw, computed from a calibration.
#[cfg(feature = "report")]
pub mod data;
#[cfg(feature = "report")]
mod html;
/// The report of a 2-D / 3-D scanner calibration.
#[cfg(feature = "report")]
pub mod lrf;
/// The SVG plots.
#[cfg(feature = "report")]
pub mod plots;
/// Text tables (the bootstrap reports, the scanner summary).
pub mod text;

#[cfg(feature = "report")]
pub use html::{esc, render_html, PLOT_CLASS, YAW_STEPS};
#[cfg(feature = "report")]
pub use lrf::render_lrf_html;
