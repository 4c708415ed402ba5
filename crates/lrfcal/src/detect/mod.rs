//! Image front-end: checkerboard corners, sub-pixel refinement and the laser spot, per image and
//! for a whole dataset folder.
//!
//! Per image ([`detect_image`]):
//! 1. Corner gray = (G + B) / 2 for colour images (the red laser spot barely shows in it), the
//!    image itself for gray ones (gray files, and JPEG files decoded to their luminance when no
//!    spot is looked for: [`detect_pixels`], [`crate::io::load_pixels`]). The board is found by [`finder::find_board`]: our own
//!    [`SaddleGrid`] (saddle response + grid growing) over an image pyramid, 0.5x first (images
//!    at least 600 px wide), then 1x, then a x2 bilinear copy, stopping at the first level that
//!    yields the board's full grid; only then the given [`Detector`] (default:
//!    [`ChessboardDetector`], `calib-targets-chessboard`) at 1x, contrast-stretched, with a
//!    darkening gamma, and at 2x (the old retries; on the real sets here no board needs them
//!    any more). A grid is resolved at the scale it was found: holes are filled by grid growing
//!    (predicted corners accepted when the X-junction fit converges, see `complete`), sparse spurious lines outside the board are trimmed
//!    ([`finder::trim`]), and up to 10 % of border corners are placed where independent
//!    predictions agree ([`finder::fill_predicted`]). A board cut by the image edge is only
//!    accepted when all of its corners are found or placed (docs/detection.md).
//! 2. Labels follow the board convention of [`grid`] (origin from the corner-square colour where
//!    the squares are even x odd).
//! 3. Every corner is refined by [`subpix::refine`] on the full-resolution image with a disc of
//!    radius `0.45 x` the distance to its nearest grid neighbour (clamped to 2.5..8 px), on the
//!    luminance when no spot is looked for (real colour cameras: docs/detection.md), else on the
//!    corner gray. Corners the fit rejects keep the detector's position and are reported.
//! 4. The spot ([`spot::find_spot`]) is searched inside the board in the channel of
//!    [`SpotParams::color`] (red, green, the luminance for ir, red then green for auto; gray
//!    for gray images; the channels share one [`spot::Searcher`], and a channel is neither
//!    searched nor fitted once an earlier one passed); corners near it are refined again with
//!    the spot (shape known, amplitude free) in their model, then the spot is fitted again
//!    with those corners (fine fit only; the coarse search is not repeated) when it fell short
//!    of the threshold or a corner moved by more than 0.02 px. With
//!    [`LaserMode::Auto`] it is kept only when its test against "no spot" passes at [`SpotParams::false_alarm`] per image
//!    ([`spot::threshold`], Bonferroni over the searched positions and channels), its size is
//!    at most [`SpotParams::max_sigma_mm`] and (colour images) it has the laser's colour
//!    (`spot_colour_ok`: glare and white objects do not). No spot: the corners are refitted on
//!    the luminance.
//! 5. A gradient-orthogonality second opinion ([`gradient::polish`]) replaces a view's corners
//!    when they lie clearly closer to a smooth surface (real small-square views; never on the
//!    renderer's images).
//!
//! Cost per 1024x768 image, one core (`cargo run --release -p lrfcal --example detect_cpu 30
//! stages`; was 10.4-10.75 ms with calib-targets first): gray + half-size copy 0.25 ms,
//! [`SaddleGrid`] 0.67 ms, the sub-pixel fits 1.33 ms, the spot search 0.87 ms, the rest
//! (labelling, the spot-term refits near the spot, the spot fits, the gradient choice) ~1 ms;
//! 4.2 ms in all (3.63 ms in criterion's thread CPU time). The channel planes are views on the RGB bytes (no whole-image float copies).

pub mod fast;
pub mod finder;
pub mod folder;
pub mod gradient;
pub mod grid;
pub mod imgops;
pub mod spot;
pub mod subpix;

mod complete;
mod dataset;

pub use dataset::{detect_dataset, detect_dataset_with, overlay};
pub use fast::SaddleGrid;
pub use grid::{label, ChessboardDetector, Detector, GridCorner, GridMatch};
pub use spot::{threshold as spot_threshold, Spot};

use complete::complete;

use crate::io::IoError;
use crate::obs::Board;
use imgops::Plane;
use std::path::PathBuf;
use thiserror::Error;

/// Errors of the detector (per image).
#[derive(Debug, Error)]
pub enum DetectError {
    #[error("no checkerboard found")]
    /// No grid of corners was found in the image.
    NotFound,
    #[error("found a {seen_cols}x{seen_rows} inner-corner grid ({count} corners) but the board is {cols}x{rows}: {hint}")]
    /// A complete grid was found but of another size than the board's.
    WrongSize {
        /// Inner-corner columns of the grid seen.
        seen_cols: usize,
        /// Inner-corner rows of the grid seen.
        seen_rows: usize,
        /// Corners in the grid seen.
        count: usize,
        /// Inner-corner columns of the board (board.toml).
        cols: usize,
        /// Inner-corner rows of the board.
        rows: usize,
        /// What to check (e.g. the board size counted in squares, not inner corners).
        hint: String,
    },
    #[error("only an incomplete grid was found ({count} corners within {seen_cols}x{seen_rows}; the board has {cols}x{rows}): occlusion, glare, or a board too small/far in the image?")]
    /// Only part of the board's grid was found.
    Incomplete {
        /// Inner-corner columns spanned by the corners found.
        seen_cols: usize,
        /// Inner-corner rows spanned by the corners found.
        seen_rows: usize,
        /// Corners found.
        count: usize,
        /// Inner-corner columns of the board.
        cols: usize,
        /// Inner-corner rows of the board.
        rows: usize,
    },
    #[error("image is too small ({w}x{h})")]
    /// The image is too small to hold a board the detector can find.
    TooSmall {
        /// Width (px).
        w: u32,
        /// Height (px).
        h: u32,
    },
    #[error(transparent)]
    /// The image could not be read or decoded.
    Io(#[from] IoError),
}

/// Laser spot handling.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LaserMode {
    /// A spot is expected in every view; a view without one gets a warning.
    Visible,
    /// No spot is searched (`laser_px` is always `None`).
    Invisible,
    /// Searched, kept when it stands out clearly (SNR >= 8).
    #[default]
    Auto,
}

/// The calibration's laser mode is the detector's: a spot is looked for unless the beam is
/// invisible.
impl From<crate::calib::LaserMode> for LaserMode {
    fn from(m: crate::calib::LaserMode) -> Self {
        match m {
            crate::calib::LaserMode::Auto => LaserMode::Auto,
            crate::calib::LaserMode::Visible => LaserMode::Visible,
            crate::calib::LaserMode::Invisible => LaserMode::Invisible,
        }
    }
}

/// Colour of the laser spot: which channel the spot is searched and fitted in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpotColor {
    /// Red laser: the red channel.
    Red,
    /// Green laser: the green channel.
    Green,
    /// Near-infrared laser (mono cameras, or a colour camera without an IR filter, where it is
    /// about equally bright in every channel): the luminance.
    Ir,
    /// Red and green both searched (the false-alarm threshold counts both); gray images are
    /// searched in gray whatever the colour.
    #[default]
    Auto,
}

/// How the spot is searched and when it is reported.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotParams {
    /// Laser colour: which channels the spot is searched in (`--spot-color`).
    pub color: SpotColor,
    /// False-alarm rate per image of [`LaserMode::Auto`]: a spot is only reported when its
    /// test statistic against "no spot" passes [`spot::threshold`] at this rate.
    pub false_alarm: f64,
    /// Largest spot sigma on the board (mm) of [`LaserMode::Auto`]: a larger bright blob is
    /// glare or an object, not the laser.
    pub max_sigma_mm: f64,
}

impl Default for SpotParams {
    fn default() -> Self {
        Self {
            color: SpotColor::Auto,
            false_alarm: 1e-4,
            max_sigma_mm: 4.0,
        }
    }
}

/// Detection options.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectOptions {
    /// Whether to look for a laser spot (visible, invisible, auto).
    pub laser: LaserMode,
    /// Spot colour and false-alarm rate.
    pub spot: SpotParams,
    /// Retry on contrast-stretched and x2 upscaled copies when no full grid is found.
    pub retry: bool,
    /// Write overlay PNGs (corners red +, spot green x) into this folder.
    pub overlay_dir: Option<PathBuf>,
    /// Keep corners the sub-pixel fit could not refine, at the coarse detector's position, with
    /// a refined corner's weight; `false` (the default) leaves them out of the view.
    pub keep_unrefined: bool,
}

impl Default for DetectOptions {
    fn default() -> Self {
        Self {
            laser: LaserMode::Auto,
            spot: SpotParams::default(),
            retry: true,
            overlay_dir: None,
            keep_unrefined: false,
        }
    }
}

/// A non-fatal problem, attached to a view where there is one: the library's one warning type.
pub use crate::error::{Warning, WarningKind};

/// What was found in one image.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageDetection {
    /// Row-major board order, all `Some` (a grid is only accepted complete).
    pub corners: Vec<Option<[f64; 2]>>,
    /// The laser spot, when one was searched for and passed the test.
    pub spot: Option<Spot>,
    /// Corners the sub-pixel fit could not refine (board order indices). They stand at the
    /// coarse detector's position in `corners`; [`DetectOptions::keep_unrefined`] decides
    /// whether a dataset keeps them.
    pub unrefined: Vec<usize>,
    /// The 180-degree ambiguity was decided by the corner-square colour.
    pub oriented_by_colour: bool,
    /// Which attempt found the grid ([`finder::find_board`]): "0.5x-fast" / "1x-fast" /
    /// "2x-fast" ([`SaddleGrid`] on the pyramid), "0.5x" (images at least 1000 px wide), "1x",
    /// "1x-stretched", "1x-gamma", "2x", "2x-stretched", "2x-gamma" (the given detector).
    pub attempt: &'static str,
    /// Mean fitted edge width (px) of the corners.
    pub edge_width_px: f64,
    /// Which sub-pixel estimate the view kept: "x-junction" ([`subpix`]) or "gradient"
    /// ([`gradient`]), whichever set lies closer to a smooth surface.
    pub refined_by: &'static str,
    /// What the detection noted (no view named: the dataset names it).
    pub notes: Vec<Warning>,
}

/// Detect board corners (and spot, unless `laser` is `Invisible`) in one RGB image, with the
/// default [`SpotParams`].
pub fn detect_image(
    img: &image::RgbImage,
    board: &Board,
    laser: LaserMode,
    retry: bool,
    det: &dyn Detector,
) -> Result<ImageDetection, DetectError> {
    detect_image_with(img, board, laser, retry, det, &SpotParams::default())
}

/// [`detect_image`] with the given spot colour and false-alarm rate.
pub fn detect_image_with(
    img: &image::RgbImage,
    board: &Board,
    laser: LaserMode,
    retry: bool,
    det: &dyn Detector,
    sp_params: &SpotParams,
) -> Result<ImageDetection, DetectError> {
    too_small(img.width(), img.height())?;
    if imgops::is_gray(img) {
        let g = Plane::from_rgb(img, [1.0, 0.0, 0.0]);
        return detect_planes(g, g, None, board, laser, retry, det, sp_params);
    }
    let luma = Plane::from_rgb(img, [0.299, 0.587, 0.114]);
    let cg = Plane::from_rgb(img, [0.0, 0.5, 0.5]);
    detect_planes(luma, cg, Some(img), board, laser, retry, det, sp_params)
}

/// [`detect_image_with`] on a decoded image as [`crate::io::load_pixels`] gives it: a gray one
/// (gray files; JPEG files decoded to their luminance when no colour is needed) is searched,
/// fitted and (laser) looked at in its one channel, as a gray image stored as RGB would be.
pub fn detect_pixels(
    img: &crate::io::Pixels,
    board: &Board,
    laser: LaserMode,
    retry: bool,
    det: &dyn Detector,
    sp_params: &SpotParams,
) -> Result<ImageDetection, DetectError> {
    match img {
        crate::io::Pixels::Rgb(rgb) => detect_image_with(rgb, board, laser, retry, det, sp_params),
        crate::io::Pixels::Gray(g) => {
            too_small(g.width(), g.height())?;
            let p = Plane::from_gray(g);
            detect_planes(p, p, None, board, laser, retry, det, sp_params)
        }
    }
}

/// An image under 16 px on a side has no room for a board.
fn too_small(w: u32, h: u32) -> Result<(), DetectError> {
    if w < 16 || h < 16 {
        Err(DetectError::TooSmall { w, h })
    } else {
        Ok(())
    }
}

/// The detection of [`detect_image_with`] on its planes: the luminance `luma`, the corner gray
/// `cg` the board is searched on, and the RGB image for the spot's colour channels and colour
/// check (`None`: a gray image, `luma` and `cg` the same plane).
#[allow(clippy::too_many_arguments)]
fn detect_planes(
    luma: Plane,
    cg: Plane,
    rgb: Option<&image::RgbImage>,
    board: &Board,
    laser: LaserMode,
    retry: bool,
    det: &dyn Detector,
    sp_params: &SpotParams,
) -> Result<ImageDetection, DetectError> {
    let gray_img = rgb.is_none();
    // Corners are fitted on the luminance (BT.601) when no spot is looked for (or none is
    // found), else on green + blue, which a red spot barely reaches. Luminance matters on real colour cameras:
    // many deliver YUV with subsampled chroma, so only the luminance has full resolution and no
    // colour channel alone does (giubilato-odd: reprojection RMS 0.36 px on luminance, 0.41 on
    // green + blue or on green alone).
    // the board is searched on `cg` either way (measured: one real board fewer on luminance)
    let fit_plane = if laser == LaserMode::Invisible {
        luma
    } else {
        cg
    };
    let (raw, by_colour, attempt) = finder::find_board(&cg, board, retry, det, None)?;
    let mut out = refine_all(&fit_plane, board, &raw);
    out.oriented_by_colour = by_colour;
    out.attempt = attempt;
    if laser != LaserMode::Invisible {
        // (plane, [laser channel, reference channel] for the colour check)
        let chans: Vec<(Plane, Option<[usize; 2]>)> = match rgb {
            None => vec![(cg, None)],
            Some(img) => {
                let red = (Plane::from_rgb(img, [1.0, 0.0, 0.0]), Some([0, 2]));
                let green = (Plane::from_rgb(img, [0.0, 1.0, 0.0]), Some([1, 0]));
                match sp_params.color {
                    SpotColor::Red => vec![red],
                    SpotColor::Green => vec![green],
                    SpotColor::Ir => vec![(luma, None)],
                    SpotColor::Auto => vec![red, green],
                }
            }
        };
        let corners: Vec<[f64; 2]> = out
            .corners
            .iter()
            .zip(&raw)
            .map(|(c, r)| c.unwrap_or(*r))
            .collect();
        // the spot in each channel; reported when its test statistic against "no spot" passes
        // the threshold of the false-alarm rate (Bonferroni over the searched positions and
        // channels), the channel with the largest margin kept
        let nch = chans.len();
        // the spot is fitted in every colour channel jointly
        let fit_chans: Vec<Plane> = match rgb {
            None => vec![cg],
            Some(img) => vec![
                Plane::from_rgb(img, [1.0, 0.0, 0.0]),
                Plane::from_rgb(img, [0.0, 1.0, 0.0]),
                Plane::from_rgb(img, [0.0, 0.0, 1.0]),
            ],
        };
        let mut best: Option<(f64, Plane, spot::Candidate, Spot)> = None;
        // the block lattice and the search of the mean of R, G and B, shared by the channels
        let searcher = spot::Searcher::new(board, &corners, out.edge_width_px, [cg.w, cg.h]);
        for (ch, colour) in &chans {
            // channels in order of preference (red before green): the first that passes is
            // kept, so the later ones need no search nor fit
            if best.as_ref().is_some_and(|b| b.0 >= 0.0) {
                break;
            }
            let Some(c) = searcher.with_summed(ch, &fit_chans) else {
                continue;
            };
            let Some(s) = spot::fit(ch, &fit_chans, board, &corners, out.edge_width_px, &c) else {
                continue;
            };
            // "no spot" also covers glare and bright objects: a spot larger than the largest
            // laser spot, or (colour images) one not of the laser's colour, is not one
            if laser != LaserMode::Visible
                && (spot_sigma_mm(&s, board, &corners) > sp_params.max_sigma_mm
                    || colour.is_some_and(|c| {
                        !spot::colour_ok(&s, c)
                            .unwrap_or_else(|| rgb.is_none_or(|img| spot_colour_ok(img, &s, c)))
                    }))
            {
                continue;
            }
            let margin = s.score - spot::threshold(sp_params.false_alarm, s.cells, nch);
            if best.as_ref().is_none_or(|b| b.0 < 0.0 && margin > b.0) {
                best = Some((margin, *ch, c, s));
            }
        }
        let chan = best.as_ref().map_or(chans[0].0, |b| b.1);
        let cand = best.as_ref().map(|b| b.2);
        let thr = best.as_ref().map_or(f64::INFINITY, |b| b.3.score - b.0);
        // the corners next to the spot are biased by it, which inflates the first fit's
        // residuals: a candidate within half the threshold gets the corner refit and is decided
        // on the refitted spot
        let mut sp = best
            .filter(|b| laser == LaserMode::Visible || b.3.score >= 0.5 * thr)
            .map(|b| b.3);
        let corners_before = out.corners.clone();
        if let (Some(s0), Some(cand)) = (sp, cand) {
            // the spot changes the corners near it: refit them with the spot term
            let near =
                |c: &[f64; 2], s: &Spot| (c[0] - s.px[0]).hypot(c[1] - s.px[1]) < spot_reach(s);
            let mut fixed = corners.clone();
            // the largest move of a corner (px)
            let mut moved = 0.0f64;
            for (i, c) in raw.iter().enumerate() {
                if near(c, &s0) {
                    let shape = subpix::SpotShape {
                        center: s0.px,
                        q: s0.q,
                    };
                    if let Some(rf) = refine_one(&cg, board, &raw, i, Some(shape)) {
                        out.corners[i] = Some(rf.pos);
                        moved = moved.max((rf.pos[0] - fixed[i][0]).hypot(rf.pos[1] - fixed[i][1]));
                        fixed[i] = rf.pos;
                    }
                }
            }
            // then the spot again with the corrected corners (the coarse search is not
            // repeated), when that can change something: it is decided on the better score
            // when short of the threshold, and located anew when a corner moved by more than
            // REFIT_MOVE. Otherwise the refit only jitters it (spot_variation -- 10 0: the 58
            // of 113 refits skipped so moved the spot by <= 0.0054 px, the others by up to
            // 0.78 px; tests/detect_accuracy.rs: 137 of 148 skipped, 0.0040 px RMS)
            let refit = (s0.score < thr || moved > REFIT_MOVE)
                .then(|| spot::fit(&chan, &fit_chans, board, &fixed, out.edge_width_px, &cand))
                .flatten();
            if let Some(s1) = refit {
                if (s1.px[0] - s0.px[0]).hypot(s1.px[1] - s0.px[1]) < 2.0 * s0.sigma_px + 2.0 {
                    sp = Some(s1);
                }
            }
            if laser != LaserMode::Visible && sp.is_some_and(|s| s.score.max(s0.score) < thr) {
                // no spot after all: the corners as before
                sp = None;
                out.corners = corners_before;
            }
            if let Some(s) = sp {
                if s.saturated > 0 {
                    out.notes.push(Warning::spot_saturated(None, s.saturated));
                }
            }
        } else if laser == LaserMode::Visible {
            out.notes.push(Warning::new(
                WarningKind::SpotNotFound,
                None,
                "no laser spot found on the board".into(),
            ));
        }
        out.spot = sp;
        if sp.is_none() && !gray_img {
            // no spot after all: the luminance fit, as for an invisible beam
            let again = refine_all(&luma, board, &raw);
            out.corners = again.corners;
            out.unrefined = again.unrefined;
            out.edge_width_px = again.edge_width_px;
        }
    }
    // a model-free second opinion per view (gradient orthogonality), on the luminance, kept
    // where its corners lie closer to a smooth surface; corners near the spot keep the fit with
    // the spot term
    let avoid = out.spot.map(|s| (s.px, spot_reach(&s)));
    if gradient::polish(&luma, &mut out.corners, board.cols, avoid) {
        out.refined_by = "gradient";
    }
    Ok(out)
}

/// Largest move (px) of a corner refit with the spot term below which the spot is not fitted
/// again with the moved corners ([`detect_planes`]).
const REFIT_MOVE: f64 = 0.02;

/// The spot's sigma on the board (mm): its fitted sigma in px, less a typical 1 px of blur,
/// over the local scale (px per mm) of the nearest grid cell.
fn spot_sigma_mm(s: &Spot, board: &Board, corners: &[[f64; 2]]) -> f64 {
    let cols = board.cols;
    let Some((i, _)) = corners.iter().enumerate().min_by(|a, b| {
        let d = |c: &[f64; 2]| (c[0] - s.px[0]).hypot(c[1] - s.px[1]);
        d(a.1).total_cmp(&d(b.1))
    }) else {
        return f64::INFINITY;
    };
    let (c, r) = (i % cols, i / cols);
    let mut scale = Vec::new();
    let p = corners[i];
    for (dc, dr) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
        let (cc, rr) = (c as i64 + dc, r as i64 + dr);
        if cc >= 0 && rr >= 0 && (cc as usize) < cols && (rr as usize) < board.rows {
            let q = corners[rr as usize * cols + cc as usize];
            scale.push((q[0] - p[0]).hypot(q[1] - p[1]) / board.square_mm);
        }
    }
    let px_per_mm = scale.iter().sum::<f64>() / scale.len().max(1) as f64;
    if px_per_mm <= 0.0 {
        return f64::INFINITY;
    }
    (s.sigma_px * s.sigma_px - 1.0).max(0.0).sqrt() / px_per_mm
}

/// Colour check of a spot in a colour image: a laser adds light to its channel `ch[0]` far more
/// than to the reference channel `ch[1]`, so their ratio rises at the spot; white glare or a
/// white object moves it towards 1. Compares the ratio of the channel means over the spot's
/// core (within 1 sigma) with that over its surround (2.5 to 4 sigma: the same squares, since
/// the ratio of a gray board is the same on black and white squares). A core clipped in the
/// laser channel passes when the reference channel is not clipped there too (a saturated
/// white object clips all channels). Glare adds about equally to both channels, which moves
/// the ratio towards 1: on a gray board it does not rise.
fn spot_colour_ok(img: &image::RgbImage, s: &Spot, ch: [usize; 2]) -> bool {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let sg = s.sigma_px.max(1.0);
    let r = (4.0 * sg).ceil() as i64;
    let (cx, cy) = (s.px[0].round() as i64, s.px[1].round() as i64);
    let (mut core, mut ring) = ([0.0f64; 3], [0.0f64; 3]);
    for y in (cy - r).max(0)..=(cy + r).min(h - 1) {
        for x in (cx - r).max(0)..=(cx + r).min(w - 1) {
            let d = (x as f64 - s.px[0]).hypot(y as f64 - s.px[1]) / sg;
            let p = img.get_pixel(x as u32, y as u32);
            let (a, b) = (p[ch[0]] as f64, p[ch[1]] as f64);
            if d <= 1.0 {
                core[0] += a;
                core[1] += b;
                core[2] += 1.0;
            } else if (2.5..=4.0).contains(&d) {
                ring[0] += a;
                ring[1] += b;
                ring[2] += 1.0;
            }
        }
    }
    if core[2] < 1.0 || ring[2] < 4.0 {
        return false;
    }
    let (ca, cb) = (core[0] / core[2], core[1] / core[2]);
    let (ra, rb) = (ring[0] / ring[2], ring[1] / ring[2]);
    if ca >= 250.0 {
        return cb < 250.0;
    }
    // the ratio must rise by 3 of its standard deviations (noise sigma from the fit, 2 levels
    // when unknown) and by 5 % at least
    let sn = if s.noise.is_finite() { s.noise } else { 2.0 };
    let (rc, rr) = ((ca + 1.0) / (cb + 1.0), (ra + 1.0) / (rb + 1.0));
    let rel = |a: f64, b: f64, n: f64| {
        ((sn / (a + 1.0)).powi(2) / n + (sn / (b + 1.0)).powi(2) / n).sqrt()
    };
    let sd = rc * rel(ca, cb, core[2]) + rr * rel(ra, rb, ring[2]);
    rc > rr * 1.05 + 3.0 * sd
}

/// Distance (px) within which the spot's light reaches a corner's fit: those corners are refit
/// with the spot in their model, and keep that fit rather than the gradient estimate.
fn spot_reach(s: &Spot) -> f64 {
    4.0 * s.sigma_px + 10.0
}

/// Refine corner `i` of the raw grid (disc radius from its nearest neighbour).
fn refine_one(
    cg: &Plane,
    board: &Board,
    raw: &[[f64; 2]],
    i: usize,
    spot: Option<subpix::SpotShape>,
) -> Option<subpix::Refined> {
    let (cols, rows) = (board.cols, board.rows);
    let (c, r) = (i % cols, i / cols);
    let p = raw[i];
    let nb = |dc: i64, dr: i64| -> Option<[f64; 2]> {
        let (cc, rr) = (c as i64 + dc, r as i64 + dr);
        (cc >= 0 && rr >= 0 && cc < cols as i64 && rr < rows as i64)
            .then(|| raw[rr as usize * cols + cc as usize])
    };
    let dir = |a: Option<[f64; 2]>, b: Option<[f64; 2]>| -> [f64; 2] {
        match (a, b) {
            (Some(a), Some(b)) => [a[0] - b[0], a[1] - b[1]],
            (Some(a), None) => [a[0] - p[0], a[1] - p[1]],
            (None, Some(b)) => [p[0] - b[0], p[1] - b[1]],
            _ => [1.0, 0.0],
        }
    };
    let du = dir(nb(1, 0), nb(-1, 0));
    let dv = dir(nb(0, 1), nb(0, -1));
    let dmin = [nb(1, 0), nb(-1, 0), nb(0, 1), nb(0, -1)]
        .iter()
        .flatten()
        .map(|q| (q[0] - p[0]).hypot(q[1] - p[1]))
        .fold(f64::MAX, f64::min);
    let radius = (0.45 * dmin).clamp(2.5, 8.0);
    subpix::refine(cg, p, [du, dv], radius, spot)
}

/// Step 3 of [`detect_image`]: refine every corner of a labelled grid (`raw`, board order) on
/// the corner plane `cg` (public for the stage timing of `examples/detect_cpu.rs`).
pub fn refine_all(cg: &Plane, board: &Board, raw: &[[f64; 2]]) -> ImageDetection {
    let mut corners = Vec::with_capacity(raw.len());
    let (mut unrefined, mut wsum, mut wn) = (Vec::new(), 0.0, 0);
    let inside = |p: &[f64; 2]| {
        p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= cg.w as f64 - 1.0 && p[1] <= cg.h as f64 - 1.0
    };
    for (i, p) in raw.iter().enumerate() {
        // a corner placed outside the image (a cut board's border corner predicted by
        // `finder::fill_predicted`) was not measured: never refined, so left out
        let fit = if inside(p) {
            refine_one(cg, board, raw, i, None)
        } else {
            None
        };
        match fit {
            Some(rf) => {
                corners.push(Some(rf.pos));
                wsum += rf.width;
                wn += 1;
            }
            None => {
                unrefined.push(i);
                corners.push(Some(*p));
            }
        }
    }
    // the note on unrefined corners is the dataset's (it knows whether they are kept)
    let notes = Vec::new();
    ImageDetection {
        corners,
        spot: None,
        unrefined,
        oriented_by_colour: false,
        attempt: "1x",
        edge_width_px: if wn > 0 { wsum / wn as f64 } else { 1.0 },
        refined_by: "x-junction",
        notes,
    }
}
