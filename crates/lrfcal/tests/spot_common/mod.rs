//! Shared by the spot test (`detect_spot_variation`) and the spot study example
//! (`spot_variation`): the real laser-free photos of `../shared/data/opencv-left` run through
//! `detect_dataset` with `--laser auto`, and the views where a spot was reported.

use lrfcal::detect::{detect_dataset, DetectOptions, LaserMode};
use lrfcal::io::Dataset;
use std::path::PathBuf;

/// `../shared/data/opencv-left` relative to the crate (`None`: not present).
pub fn opencv_left_dir() -> Option<PathBuf> {
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/opencv-left");
    dir.exists().then_some(dir)
}

/// What `lrfcal detect DIR --laser auto` finds: views with a board, views, and the names of the
/// views with a spot.
pub struct FalseSpots {
    pub boards: usize,
    pub views: usize,
    pub spots: Vec<String>,
}

/// Detects every view of the dataset in `dir` with `--laser auto` (no laser in these photos:
/// every spot reported is a false one).
pub fn false_spots(dir: &std::path::Path) -> Result<FalseSpots, String> {
    let ds = Dataset::open(dir).map_err(|e| e.to_string())?;
    let opts = DetectOptions {
        laser: LaserMode::Auto,
        ..Default::default()
    };
    let (obs, _) = detect_dataset(&ds, &opts, |_| {});
    Ok(FalseSpots {
        boards: obs.views.iter().filter(|v| v.n_corners() > 0).count(),
        views: obs.views.len(),
        spots: obs
            .views
            .iter()
            .filter(|v| v.laser_px.is_some())
            .map(|v| v.name.clone())
            .collect(),
    })
}
