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
//!    height over the robust noise (MAD) of the excess map is the detection SNR, its position
//!    the centroid of the blocks above half the peak near it (a clipped plateau's centre).
//! 3. Fine fit, first on the pixels away from the edges of the searched channel with the albedo
//!    predicted from the nearby square levels (`v = L(p) (1 + a exp(-d^T Q d / 2))`, saturated
//!    pixels censored, also in the edge band), which gives the spot's size, then with the full
//!    model of
//!    `model::fit_full` on the whole window and every colour channel jointly: the spot a
//!    Gaussian on the board plane *added* to the checker albedo predicted from the fitted board
//!    (the cell homographies of the refined corners, black and white levels per channel,
//!    shading, line offsets and bends, edges rendered as area coverage blurred by a 3-tap
//!    kernel or, beyond it, a box x Gaussian), one amplitude per channel (the colour ratios are
//!    free), an albedo mix `kappa` (fitted held at 1, the spot scaling with the albedo, and at
//!    0, adding to it; the lower cost kept), and the clipped pixels censored (`-2 sigma^2 ln P(v >= 254.5)`), so that a spot on a white square
//!    near saturation is located from where it clips and from the channels it clips later.
//!
//! 4. The decision (issue 15): [`Spot::score`] is the smaller of main's test (the amplitude's
//!    t statistic of the multiplicative single-channel fit of `model_mult`, of the edge-free
//!    fit when that fails) and the square root of the joint fit's likelihood ratio against the
//!    same model with no spot (amplitudes 0, the albedo refitted), each channel's term in units
//!    of its residual noise plus a model-error floor of `MISFIT` of its contrast; compared with
//!    [`threshold`]. The smaller of the two keeps every decision at most as permissive as
//!    main's on the same candidate. The fit's centre covariance (px^2) is [`Spot::cov`]
//!    (censored pixels carry little information, so a clipped spot gets a larger one).
//!    On a mono image the chi-square score of the joint fit also decides when at least 4
//!    clipped pixels lie more than 5 sd above the fitted albedo ([`Spot::clip_excess`]) and the
//!    fit near the spot is about as good as far from it ([`Spot::near_misfit`] <= 4); a mono
//!    spot without the joint fit scores 0.
//! 5. Glare is "no spot" by its shape: a blob whose sigma on the board with the blur taken out
//!    ([`Spot::sigma_mm`]) exceeds [`LASER_MAX_MM`], in the fit or (mono images, where no
//!    colour tells glare apart) in an edge-free refit on a window three times wider, scores 0.
//!
//! Measured numbers (renders, the real spot-free photos, CPU): docs/spot.md.

// Every public item documented (issue 20; `detect` as a whole is not yet).
#![warn(missing_docs)]

mod coords;
mod decide;
mod fit;
mod model;
mod model_mult;
mod search;
mod window;

pub use decide::threshold;
pub use fit::{fit, take_stage_seconds, LASER_MAX_MM};
pub use search::{search, search_with, Searcher};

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
    /// Geometric-mean sigma (mm) of the spot on the board with the blur (the fitted edge blur)
    /// taken out, from the full fit (NaN without it); above [`LASER_MAX_MM`] the blob is not
    /// the laser's spot and [`Spot::score`] is 0.
    pub sigma_mm: f64,
    /// The chi-square score (normal scale, [`threshold`]'s units) of the joint fit's likelihood
    /// ratio against "no spot" with the model error only at edges and corners (NaN without
    /// the joint fit); part of [`Spot::score`] on colour images.
    pub lr_z: f64,
    /// Sigma (mm, blur out) of the mono glare refit on the wider window (NaN: not tried or
    /// failed); above [`LASER_MAX_MM`] the score is 0.
    pub broad_mm: f64,
    /// Saturated pixels of the fit window (censored in the fits).
    pub saturated: usize,
    /// Clipped observations (pixel x channel) the no-spot model of the joint fit cannot reach
    /// (more than 5 sd of noise and local model error below the clip level; 0 without the
    /// joint fit): on a mono image at least 4 let the likelihood ratio decide.
    pub clip_excess: usize,
    /// Mean squared residual of the joint fit near the spot over that far from it and the
    /// lines (NaN: unknown): about 1 for the model's Gaussian spot; above 4 the clipped pixels
    /// do not count (a saturated disc is not a spot).
    pub near_misfit: f64,
    /// In [0, 1].
    pub confidence: f64,
    /// Fitted shape `exp(-d^T Q d / 2)`, `Q = [[q0, q1], [q1, q2]]` (px^-2).
    pub q: [f64; 3],
    /// Fitted relative amplitude over the albedo.
    pub amplitude: f64,
    /// Covariance (px^2) of the centre from the full fit (`None`: only the edge-free fit
    /// converged).
    pub cov: Option<[[f64; 2]; 2]>,
    /// Test statistic against "no spot": the square root of the full fit's likelihood ratio
    /// against the refitted no-spot model (the edge-free fit's amplitude over its standard
    /// deviation when the full fit failed); see [`threshold`].
    pub score: f64,
    /// Noise sigma (levels) estimated from the full fit's residuals (NaN without it).
    pub noise: f64,
    /// Positions the coarse search tried (2x2 blocks): the Bonferroni count of [`threshold`].
    pub cells: usize,
    /// The spot's light at its centre per channel (R, G, B; levels; NaN for a channel not
    /// fitted) from the full fit, clipped pixels censored: the laser's colour even where the
    /// image clips (`None`: only the edge-free fit converged).
    pub colour: Option<[f64; 3]>,
    /// Standard deviations of [`Spot::colour`] from the fit.
    pub colour_sd: Option<[f64; 3]>,
}

/// Whether the fitted light of the spot (`Spot::colour`) has the laser's colour: channel
/// `ch[0]` (the laser's) exceeds `COLOUR_RATIO` times channel `ch[1]` (a reference the laser
/// barely reaches) by 3 standard deviations of the reference's share. One-sided: a laser channel
/// clipped over the core is poorly determined upwards only (its censored pixels say "at least"),
/// so its own deviation is not counted. Glare and white objects add about as much light to every
/// channel and fail. `None` when the full fit gave no colour or left a channel undetermined.
pub fn colour_ok(s: &Spot, ch: [usize; 2]) -> Option<bool> {
    let (c, sd) = (s.colour?, s.colour_sd?);
    let (a, b, sb) = (*c.get(ch[0])?, *c.get(ch[1])?, *sd.get(ch[1])?);
    if !(a.is_finite() && b.is_finite() && sb.is_finite()) {
        return None;
    }
    Some(a - COLOUR_RATIO * b.max(0.0) > 3.0 * COLOUR_RATIO * sb)
}

/// Least ratio of the laser channel's light to the reference channel's in [`colour_ok`].
const COLOUR_RATIO: f64 = 1.5;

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
    /// Found on the mean of the R, G and B channels rather than the laser's
    /// ([`search_with`]): the peak and levels are in that mean.
    pub summed: bool,
}

/// Find the spot in channel `chan` given the refined corners (row-major, complete) of `board`
/// and the corners' edge width `edge_w` (px). `None` when no spot stands out.
pub fn find_spot(chan: &Plane, board: &Board, corners: &[[f64; 2]], edge_w: f64) -> Option<Spot> {
    let c = search(chan, board, corners, edge_w)?;
    fit(chan, &[], board, corners, edge_w, &c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spot(colour: [f64; 3], sd: [f64; 3]) -> Spot {
        Spot {
            px: [0.0, 0.0],
            snr: 10.0,
            sigma_px: 2.0,
            sigma_mm: 1.0,
            lr_z: f64::NAN,
            broad_mm: f64::NAN,
            saturated: 0,
            clip_excess: 0,
            near_misfit: f64::NAN,
            confidence: 1.0,
            q: [0.25, 0.0, 0.25],
            amplitude: 1.0,
            cov: None,
            score: 10.0,
            noise: 2.0,
            cells: 1000,
            colour: Some(colour),
            colour_sd: Some(sd),
        }
    }

    #[test]
    fn colour_of_the_fitted_light() {
        // a red laser clipped in R (its amplitude large and loose), a little in G and B: red
        let s = spot([400.0, 60.0, 30.0], [200.0, 3.0, 3.0]);
        assert_eq!(colour_ok(&s, [0, 2]), Some(true));
        // not green
        assert_eq!(colour_ok(&s, [1, 0]), Some(false));
        // glare: about the same light in every channel
        let g = spot([80.0, 78.0, 75.0], [4.0, 4.0, 4.0]);
        assert_eq!(colour_ok(&g, [0, 2]), Some(false));
        assert_eq!(colour_ok(&g, [1, 0]), Some(false));
        // a reference channel the fit left undetermined: the caller's pixel check decides
        let u = spot([400.0, 60.0, 30.0], [200.0, 3.0, f64::NAN]);
        assert_eq!(colour_ok(&u, [0, 2]), None);
        // no full fit
        let n = Spot { colour: None, ..s };
        assert_eq!(colour_ok(&n, [0, 2]), None);
    }
}
