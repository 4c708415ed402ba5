//! A whole dataset folder ([`detect_dataset`]) and the overlay image of one detection.

use super::{
    detect_pixels, ChessboardDetector, DetectError, DetectOptions, Detector, ImageDetection,
    LaserMode, Warning, WarningKind,
};
use crate::io::{load_pixels, Dataset};
use crate::obs::{Observations, View};
use rayon::prelude::*;
use std::path::Path;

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
                laser_px_cov: None,
                scan_points: vec![],
            };
            let mut by_colour = true;
            // colour only where the spot needs it: else a JPEG is decoded to its luminance (the
            // overlay is then drawn on that gray, so that the detection does not depend on it)
            let r = load_pixels(&e.path, opts.laser != LaserMode::Invisible)
                .map_err(DetectError::from)
                .and_then(|img| {
                    let d = detect_pixels(&img, &board, opts.laser, opts.retry, det, &opts.spot)?;
                    if let Some(dir) = &opts.overlay_dir {
                        let p = dir.join(Path::new(&e.name).with_extension("png"));
                        let ov = overlay(&img.into_rgb(), &d);
                        let mut bytes = Vec::new();
                        if ov
                            .write_to(
                                &mut std::io::Cursor::new(&mut bytes),
                                image::ImageFormat::Png,
                            )
                            .is_err()
                            || crate::io::write_atomic(&p, &bytes).is_err()
                        {
                            warns.push(Warning::new(
                                WarningKind::OutputNotWritten,
                                Some(&e.name),
                                format!("could not write overlay {}", p.display()),
                            ));
                        }
                    }
                    Ok(d)
                });
            match r {
                Ok(d) => {
                    view.corners = d.corners.clone();
                    if !d.unrefined.is_empty() {
                        if !opts.keep_unrefined {
                            for &i in &d.unrefined {
                                view.corners[i] = None;
                            }
                        }
                        warns.push(Warning::corners_unrefined(
                            &e.name,
                            d.unrefined.len(),
                            opts.keep_unrefined,
                        ));
                    }
                    view.laser_px = d.spot.map(|s| s.px);
                    view.laser_px_cov = d.spot.and_then(|s| s.cov);
                    by_colour = d.oriented_by_colour;
                    warns.extend(d.notes.into_iter().map(|n| n.in_view(&e.name)));
                }
                Err(err) => warns.push(Warning::new(
                    WarningKind::ViewSkipped,
                    Some(&e.name),
                    format!("view skipped: {err}"),
                )),
            }
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(k);
            (view, warns, by_colour)
        })
        .collect();
    let mut warnings: Vec<Warning> = ds
        .warnings
        .iter()
        .map(|w| Warning::new(WarningKind::DatasetEntry, None, w.to_string()))
        .collect();
    let found: Vec<&(View, Vec<Warning>, bool)> =
        results.iter().filter(|r| r.0.n_corners() > 0).collect();
    if found.iter().any(|r| !r.2) {
        let why = if (board.cols + board.rows).is_multiple_of(2) {
            format!(
                "the board has {}x{} squares (odd x odd or even x even), so its two ends look alike",
                board.cols + 1,
                board.rows + 1
            )
        } else {
            "the corner-square colour could not be read".to_string()
        };
        for r in found.iter().filter(|r| !r.2) {
            warnings.push(Warning::orientation_chosen(&r.0.name, &why));
        }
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
