//! Image front-end: checkerboard corners, sub-pixel refinement and the laser spot, per image and
//! for a whole dataset folder.
//!
//! Per image ([`detect_image`]):
//! 1. Corner gray = (G + B) / 2 for colour images (the red laser spot barely shows in it), the
//!    image itself for gray ones. The grid comes from a [`Detector`] (default:
//!    [`ChessboardDetector`], `calib-targets-chessboard`); when it finds no complete grid it is
//!    retried on a contrast-stretched copy, on a x2 bilinear upscale and on both (small far
//!    boards).
//! 2. Labels follow the board convention of [`grid`] (origin from the corner-square colour where
//!    the squares are even x odd).
//! 3. Every corner is refined by [`subpix::refine`] on the full-resolution image with a disc of
//!    radius `0.45 x` the distance to its nearest grid neighbour (clamped to 2.5..8 px).
//! 4. The spot ([`spot::find_spot`]) is searched in the red channel (gray for gray images) inside
//!    the board; corners near it are refined again without the spot pixels.

pub mod grid;
pub mod imgops;
pub mod spot;
pub mod subpix;

pub use grid::{label, ChessboardDetector, Detector, GridCorner, GridMatch};
pub use spot::Spot;

use crate::io::{load_image, Dataset, IoError};
use crate::obs::{Board, Observations, View};
use imgops::Plane;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors of the detector (per image).
#[derive(Debug, Error)]
pub enum DetectError {
    #[error("no checkerboard found")]
    NotFound,
    #[error("found a {seen_cols}x{seen_rows} inner-corner grid ({count} corners) but the board is {cols}x{rows}: {hint}")]
    WrongSize {
        seen_cols: usize,
        seen_rows: usize,
        count: usize,
        cols: usize,
        rows: usize,
        hint: String,
    },
    #[error("image is too small ({w}x{h})")]
    TooSmall { w: u32, h: u32 },
    #[error(transparent)]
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

/// Detection options.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectOptions {
    pub laser: LaserMode,
    /// Retry on contrast-stretched and x2 upscaled copies when no full grid is found.
    pub retry: bool,
    /// Write overlay PNGs (corners red +, spot green x) into this folder.
    pub overlay_dir: Option<PathBuf>,
}

impl Default for DetectOptions {
    fn default() -> Self {
        Self {
            laser: LaserMode::Auto,
            retry: true,
            overlay_dir: None,
        }
    }
}

/// A non-fatal problem, attached to a view where there is one.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Warning {
    pub view: Option<String>,
    pub message: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.view {
            Some(v) => write!(f, "{v}: {}", self.message),
            None => write!(f, "{}", self.message),
        }
    }
}

/// What was found in one image.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageDetection {
    /// Row-major board order, all `Some` (a grid is only accepted complete).
    pub corners: Vec<Option<[f64; 2]>>,
    pub spot: Option<Spot>,
    /// Corners the refinement rejected (kept at the detector's position).
    pub unrefined: usize,
    /// The 180-degree ambiguity was decided by the corner-square colour.
    pub oriented_by_colour: bool,
    /// Which attempt found the grid: "1x", "1x-stretched", "2x", "2x-stretched".
    pub attempt: &'static str,
    /// Mean fitted edge width (px) of the corners.
    pub edge_width_px: f64,
    pub notes: Vec<String>,
}

/// Detect board corners (and spot, unless `laser` is `Invisible`) in one RGB image.
pub fn detect_image(
    img: &image::RgbImage,
    board: &Board,
    laser: LaserMode,
    retry: bool,
    det: &dyn Detector,
) -> Result<ImageDetection, DetectError> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w < 16 || h < 16 {
        return Err(DetectError::TooSmall {
            w: img.width(),
            h: img.height(),
        });
    }
    let gray_img = imgops::is_gray(img);
    let cg = if gray_img {
        Plane::from_rgb(img, [1.0, 0.0, 0.0])
    } else {
        Plane::from_rgb(img, [0.0, 0.5, 0.5])
    };
    let g8 = cg.to_u8();
    let mut last_mismatch = None;
    let mut found = None;
    let attempts: &[&'static str] = if retry {
        &["1x", "1x-stretched", "2x", "2x-stretched"]
    } else {
        &["1x"]
    };
    for &a in attempts {
        let (buf, f) = match a {
            "1x" => (g8.clone(), 1.0),
            "1x-stretched" => (imgops::stretch(&g8), 1.0),
            "2x" => (imgops::upscale2(&g8, w, h), 2.0),
            _ => (imgops::upscale2(&imgops::stretch(&g8), w, h), 2.0),
        };
        let (bw, bh) = ((w as f64 * f) as usize, (h as f64 * f) as usize);
        let mut g = det.grid(&buf, bw, bh);
        if f != 1.0 {
            for c in &mut g {
                c.x = (c.x + 0.5) / f - 0.5;
                c.y = (c.y + 0.5) / f - 0.5;
            }
        }
        match label(&g, board, &cg) {
            GridMatch::Full { corners, by_colour } => {
                found = Some((corners, by_colour, a));
                break;
            }
            GridMatch::Mismatch { seen, count } => {
                if last_mismatch.is_none_or(|(_, c): ((usize, usize), usize)| count > c) {
                    last_mismatch = Some((seen, count));
                }
            }
            GridMatch::None => {}
        }
    }
    let Some((raw, by_colour, attempt)) = found else {
        return Err(match last_mismatch {
            Some(((su, sv), count)) if count >= 6 => {
                let (cols, rows) = (board.cols, board.rows);
                let (sc, sr) = if (su >= sv) == (cols >= rows) {
                    (su, sv)
                } else {
                    (sv, su)
                };
                let hint = if su * sv == count && (sc > cols || sr > rows || sc * sr != count) {
                    format!("if the board really has {}x{} squares, set cols = {sc}, rows = {sr} in board.toml", sc + 1, sr + 1)
                } else if su * sv == count {
                    format!("either part of the board is hidden/out of the image, or the board has {}x{} squares (cols = {sc}, rows = {sr})", sc + 1, sr + 1)
                } else {
                    "the grid found is incomplete (occlusion, glare or a small far board?)"
                        .to_string()
                };
                DetectError::WrongSize {
                    seen_cols: sc,
                    seen_rows: sr,
                    count,
                    cols,
                    rows,
                    hint,
                }
            }
            _ => DetectError::NotFound,
        });
    };
    let mut out = refine_all(&cg, board, &raw);
    out.oriented_by_colour = by_colour;
    out.attempt = attempt;
    if laser != LaserMode::Invisible {
        let chan = if gray_img {
            cg.clone()
        } else {
            Plane::from_rgb(img, [1.0, 0.0, 0.0])
        };
        let corners: Vec<[f64; 2]> = out
            .corners
            .iter()
            .zip(&raw)
            .map(|(c, r)| c.unwrap_or(*r))
            .collect();
        let mut sp = spot::find_spot(&chan, board, &corners, out.edge_width_px)
            .filter(|s| laser == LaserMode::Visible || s.snr >= 8.0);
        if let Some(s0) = sp {
            // the spot changes the corners near it: refit them with the spot term, then the spot
            // with the corrected corners
            let near = |c: &[f64; 2], s: &Spot| {
                (c[0] - s.px[0]).hypot(c[1] - s.px[1]) < 4.0 * s.sigma_px + 10.0
            };
            let mut fixed = corners.clone();
            for (i, c) in raw.iter().enumerate() {
                if near(c, &s0) {
                    let shape = subpix::SpotShape {
                        center: s0.px,
                        q: s0.q,
                    };
                    if let Some(rf) = refine_one(&cg, board, &raw, i, Some(shape)) {
                        out.corners[i] = Some(rf.pos);
                        fixed[i] = rf.pos;
                    }
                }
            }
            if let Some(s1) = spot::find_spot(&chan, board, &fixed, out.edge_width_px) {
                if (s1.px[0] - s0.px[0]).hypot(s1.px[1] - s0.px[1]) < 2.0 * s0.sigma_px + 2.0 {
                    sp = Some(s1);
                }
            }
            if let Some(s) = sp {
                if s.saturated > 0 {
                    out.notes.push(format!(
                        "spot saturated ({} px left out of the fit)",
                        s.saturated
                    ));
                }
            }
        } else if laser == LaserMode::Visible {
            out.notes.push("no laser spot found on the board".into());
        }
        out.spot = sp;
    }
    Ok(out)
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

fn refine_all(cg: &Plane, board: &Board, raw: &[[f64; 2]]) -> ImageDetection {
    let mut corners = Vec::with_capacity(raw.len());
    let (mut unrefined, mut wsum, mut wn) = (0, 0.0, 0);
    for (i, p) in raw.iter().enumerate() {
        match refine_one(cg, board, raw, i, None) {
            Some(rf) => {
                corners.push(Some(rf.pos));
                wsum += rf.width;
                wn += 1;
            }
            None => {
                unrefined += 1;
                corners.push(Some(*p));
            }
        }
    }
    let mut notes = Vec::new();
    if unrefined > 0 {
        notes.push(format!(
            "{unrefined} corner(s) could not be refined (kept at the detector's position)"
        ));
    }
    ImageDetection {
        corners,
        spot: None,
        unrefined,
        oriented_by_colour: false,
        attempt: "1x",
        edge_width_px: if wn > 0 { wsum / wn as f64 } else { 1.0 },
        notes,
    }
}

/// Draw an overlay: corners as red `+`, the spot as a green `x`, corner 0 circled.
pub fn overlay(img: &image::RgbImage, det: &ImageDetection) -> image::RgbImage {
    let mut o = img.clone();
    let (w, h) = (o.width() as i64, o.height() as i64);
    let mut put = |x: i64, y: i64, c: [u8; 3]| {
        if x >= 0 && y >= 0 && x < w && y < h {
            o.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    };
    for (i, c) in det.corners.iter().enumerate() {
        if let Some(c) = c {
            let (x, y) = (c[0].round() as i64, c[1].round() as i64);
            for d in -4..=4 {
                put(x + d, y, [255, 0, 0]);
                put(x, y + d, [255, 0, 0]);
            }
            if i == 0 {
                for k in 0..48 {
                    let a = k as f64 * std::f64::consts::TAU / 48.0;
                    put(
                        (c[0] + 7.0 * a.cos()).round() as i64,
                        (c[1] + 7.0 * a.sin()).round() as i64,
                        [255, 255, 0],
                    );
                }
            }
        }
    }
    if let Some(s) = det.spot {
        let (x, y) = (s.px[0].round() as i64, s.px[1].round() as i64);
        for d in -5..=5 {
            put(x + d, y + d, [0, 255, 0]);
            put(x + d, y - d, [0, 255, 0]);
        }
    }
    o
}

/// Detect every view of a dataset in parallel (rayon; one decoded image per worker).
/// `progress(k)` is called with the number of images done so far. Views whose image cannot be
/// decoded or where no board is found are kept with all corners `None` and reported in the
/// warnings; dataset-level warnings (unlisted images, ...) come first.
pub fn detect_dataset(
    ds: &Dataset,
    opts: &DetectOptions,
    progress: impl Fn(usize) + Sync,
) -> (Observations, Vec<Warning>) {
    detect_dataset_with(ds, opts, &ChessboardDetector::default(), progress)
}

/// [`detect_dataset`] with a given grid detector.
pub fn detect_dataset_with(
    ds: &Dataset,
    opts: &DetectOptions,
    det: &dyn Detector,
    progress: impl Fn(usize) + Sync,
) -> (Observations, Vec<Warning>) {
    let done = std::sync::atomic::AtomicUsize::new(0);
    let board = ds.board;
    let results: Vec<(View, Vec<Warning>, bool)> = ds
        .images
        .par_iter()
        .map(|e| {
            let mut warns = Vec::new();
            let mut view = View {
                name: e.name.clone(),
                corners: vec![None; board.len()],
                laser_px: None,
                range_mm: e.range_mm,
                scan_points: vec![],
            };
            let mut by_colour = true;
            let r = load_image(&e.path)
                .map_err(DetectError::from)
                .and_then(|img| {
                    let d = detect_image(&img, &board, opts.laser, opts.retry, det)?;
                    if let Some(dir) = &opts.overlay_dir {
                        let p = dir.join(Path::new(&e.name).with_extension("png"));
                        let ov = overlay(&img, &d);
                        let mut bytes = Vec::new();
                        if ov
                            .write_to(
                                &mut std::io::Cursor::new(&mut bytes),
                                image::ImageFormat::Png,
                            )
                            .is_err()
                            || crate::io::write_atomic(&p, &bytes).is_err()
                        {
                            warns.push(Warning {
                                view: Some(e.name.clone()),
                                message: format!("could not write overlay {}", p.display()),
                            });
                        }
                    }
                    Ok(d)
                });
            match r {
                Ok(d) => {
                    view.corners = d.corners.clone();
                    view.laser_px = d.spot.map(|s| s.px);
                    by_colour = d.oriented_by_colour;
                    for n in d.notes {
                        warns.push(Warning {
                            view: Some(e.name.clone()),
                            message: n,
                        });
                    }
                }
                Err(err) => warns.push(Warning {
                    view: Some(e.name.clone()),
                    message: format!("view skipped: {err}"),
                }),
            }
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(k);
            (view, warns, by_colour)
        })
        .collect();
    let mut warnings: Vec<Warning> = ds
        .warnings
        .iter()
        .map(|w| Warning {
            view: None,
            message: w.to_string(),
        })
        .collect();
    let found: Vec<&(View, Vec<Warning>, bool)> =
        results.iter().filter(|r| r.0.n_corners() > 0).collect();
    let n_dir = found.iter().filter(|r| !r.2).count();
    if n_dir > 0 {
        let why = if (board.cols + board.rows) % 2 == 0 {
            format!(
                "the board has {}x{} squares (odd x odd or even x even), so its two ends look alike",
                board.cols + 1,
                board.rows + 1
            )
        } else {
            "the corner-square colour could not be read".to_string()
        };
        warnings.push(Warning {
            view: None,
            message: format!(
                "orientation of {n_dir} of {} boards chosen with corner 0 towards the image top-left: {why}; a board turned by more than 90 degrees between views would be labelled inconsistently",
                found.len()
            ),
        });
    }
    let mut views = Vec::with_capacity(results.len());
    for (v, w, _) in results {
        warnings.extend(w);
        views.push(v);
    }
    (
        Observations {
            image_size: ds.image_size,
            board,
            views,
        },
        warnings,
    )
}
