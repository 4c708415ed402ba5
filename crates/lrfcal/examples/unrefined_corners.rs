//! Corners the sub-pixel fit could not refine: keep them at the coarse detector's position, or
//! leave them out? Measured by the held-out corner error (issue #19).
//!
//! For every dataset folder given (default: the real sets in ../shared/data), the images are
//! detected twice, once keeping the unrefined corners and once leaving them out. A camera-only
//! calibration is fitted on 9/10 of the views; each held-out view's board pose is re-estimated
//! with the camera fixed from its refined corners only (the same test corners for both
//! choices), and its corner RMS is the held-out error.
//!
//! `cargo run --release -p lrfcal --example unrefined_corners [DATASET...]`

use lrfcal::detect::{detect_dataset, DetectOptions};
use lrfcal::validate::predict_view;
use lrfcal::{Observations, Options};
use std::path::PathBuf;

const FOLDS: usize = 10;

/// Held-out corner RMS (px) over all test views: train on `train`, test on `test` (same views).
fn held_out(train: &Observations, test: &Observations) -> Option<(f64, usize)> {
    let n = train.views.len();
    let opts = Options {
        camera_only: true,
        ..Options::default()
    };
    let (mut ss, mut m) = (0.0, 0usize);
    for f in 0..FOLDS.min(n) {
        let mut tr = train.clone();
        tr.views = train
            .views
            .iter()
            .enumerate()
            .filter(|(k, _)| k % FOLDS != f)
            .map(|(_, v)| v.clone())
            .collect();
        let cal = match lrfcal::calibrate(&tr, &opts) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("  fold {f}: {e}");
                continue;
            }
        };
        for (k, v) in test.views.iter().enumerate() {
            if k % FOLDS != f {
                continue;
            }
            let h = predict_view(&cal, &test.board, v, f);
            if let Some(r) = h.corner_rms_px {
                ss += r * r * h.n_corners as f64;
                m += h.n_corners;
            }
        }
    }
    (m > 0).then(|| ((ss / m as f64).sqrt(), m))
}

fn main() {
    let mut dirs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if dirs.is_empty() {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
        for d in ["giubilato-odd", "opencv-left", "lcct-3d", "vlp16-odd"] {
            if root.join(d).is_dir() {
                dirs.push(root.join(d));
            }
        }
    }
    if dirs.is_empty() {
        eprintln!("no dataset given and ../shared/data not found");
        return;
    }
    println!(
        "| set | views | unrefined corners (views) | held-out RMS kept | held-out RMS left out |"
    );
    println!("|---|---|---|---|---|");
    for dir in dirs {
        let ds = match lrfcal::io::Dataset::open(&dir) {
            Ok(d) => d,
            Err(e) => {
                eprintln!("{}: {e}", dir.display());
                continue;
            }
        };
        let keep = DetectOptions {
            keep_unrefined: true,
            ..DetectOptions::default()
        };
        let (a, _) = detect_dataset(&ds, &keep, |_| {});
        let (b, _) = detect_dataset(&ds, &DetectOptions::default(), |_| {});
        let (mut nu, mut nv) = (0, 0);
        for (va, vb) in a.views.iter().zip(&b.views) {
            let d = va.n_corners() - vb.n_corners();
            nu += d;
            nv += usize::from(d > 0);
        }
        let name = dir
            .file_name()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        let fmt = |r: Option<(f64, usize)>| {
            r.map_or("-".into(), |(x, m)| format!("{x:.6} px ({m} corners)"))
        };
        println!(
            "| {name} | {} | {nu} ({nv}) | {} | {} |",
            a.views.len(),
            fmt(held_out(&a, &b)),
            fmt(held_out(&b, &b))
        );
    }
}
