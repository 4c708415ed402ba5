//! Laser spot detection inside the detected board.
//!
//! 1. Coarse search on 2x2 block means (a quarter of the work of a per-pixel map, and the
//!    averaging halves the noise): the homography of each cell's four corners maps the block
//!    centres to board coordinates; only blocks inside the inner-corner area are searched
//!    (reflections and saturated blobs elsewhere are ignored), those near checker edges are left
//!    out. The level of every square is a plane (vignetting makes a large square a ramp of
//!    several levels) fitted by least squares to its blocks within 8, then 3 levels of its
//!    median (robust to the spot).
//! 2. The excess over the square level, binomial-smoothed 3x3 blocks, peaks at the spot; its
//!    height over the robust noise (MAD) of the excess map is the detection SNR.
//! 3. Fine fit, first on the pixels away from the edges with the albedo predicted from the
//!    nearby square levels (`v = L(p) (1 + a exp(-d^T Q d / 2))`, saturated pixels left out),
//!    which gives the spot's size, then with the full model of [`fit_full`] on the whole window:
//!    the spot a Gaussian on the board plane, the checker albedo with the edges rendered as area
//!    coverage blurred by a 3-tap kernel, free levels, shading, line offsets and bends, the blur
//!    acting on albedo x spot, and the clipped pixels censored. Dividing by the albedo keeps
//!    the centre from being pulled onto white squares, and the edge band (where a spot
//!    straddling an edge has its most informative pixels) is used instead of left out.
//!
//! 4. The decision (issue 15): the full fit's amplitude at the centre over its standard
//!    deviation (residual noise plus a model-error floor of `MISFIT` of the contrast), see
//!    [`Spot::score`] and [`threshold`]; the fit's centre covariance is [`Spot::cov`]
//!    (censored pixels carry no information, so a clipped spot gets a larger one).
//!
//! Accuracy on the renderer's images (`--example spot_study 30`, 8 views x 30 noise draws):
//! RMS 0.128 px at 1024x768 and 0.115 px at 1280x1024, against a Cramer-Rao bound of 0.099 and
//! 0.082 px (the bound with the albedo known; a pixel-space Gaussian with the edge band left out
//! gave 0.150 and 0.195 px).

mod coords;
mod decide;
mod fit;
mod model;
mod search;

pub use decide::threshold;
pub use fit::fit;
pub use search::search;

use super::imgops::Plane;
use crate::obs::Board;

/// A detected spot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spot {
    /// Sub-pixel centre (distorted pixel).
    pub px: [f64; 2],
    /// Peak excess over the robust noise of the excess map.
    pub snr: f64,
    /// Geometric-mean sigma of the fitted Gaussian, px.
    pub sigma_px: f64,
    /// Saturated pixels left out of the fit.
    pub saturated: usize,
    /// In [0, 1].
    pub confidence: f64,
    /// Fitted shape `exp(-d^T Q d / 2)`, `Q = [[q0, q1], [q1, q2]]` (px^-2).
    pub q: [f64; 3],
    /// Fitted relative amplitude over the albedo.
    pub amplitude: f64,
    /// Covariance (px^2) of the centre from the full fit (`None`: only the edge-free fit
    /// converged).
    pub cov: Option<[[f64; 2]; 2]>,
    /// Test statistic against "no spot": the fitted amplitude over its standard deviation
    /// (noise from the window's residuals), 0 without the full fit; see [`threshold`].
    pub score: f64,
    /// Noise sigma (levels) estimated from the full fit's residuals (NaN without it).
    pub noise: f64,
    /// Positions the coarse search tried (2x2 blocks): the Bonferroni count of [`threshold`].
    pub cells: usize,
}

/// Result of the coarse search: where the spot peaks and the local white / black levels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Pixel of the peak of the smoothed excess.
    pub peak: [f64; 2],
    /// Peak excess over the robust noise of the excess map.
    pub snr: f64,
    /// Median levels of the even and the odd squares around the peak.
    pub levels: [f64; 2],
    /// Positions (2x2 blocks) searched.
    pub cells: usize,
}

/// Find the spot in channel `chan` given the refined corners (row-major, complete) of `board`
/// and the corners' edge width `edge_w` (px). `None` when no spot stands out.
pub fn find_spot(chan: &Plane, board: &Board, corners: &[[f64; 2]], edge_w: f64) -> Option<Spot> {
    let c = search(chan, board, corners, edge_w)?;
    fit(chan, &[], board, corners, edge_w, &c)
}
