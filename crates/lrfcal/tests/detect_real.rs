//! Real data (shared/data/giubilato-odd): boards found and labelled consistently, and the
//! reprojection RMS of their calibration. Skips when the
//! data is absent (set LRFCAL_DATA to the folder holding `giubilato-odd/`).

use lrfcal::detect::{detect_dataset, DetectOptions, LaserMode};
use lrfcal::io::Dataset;
use std::path::PathBuf;

fn data_dir() -> Option<PathBuf> {
    let cands = [
        std::env::var_os("LRFCAL_DATA").map(PathBuf::from),
        Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")),
        Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data")),
    ];
    cands
        .into_iter()
        .flatten()
        .map(|d| d.join("giubilato-odd"))
        .find(|d| d.join("board.toml").is_file())
}

#[test]
fn giubilato_boards_found() {
    let Some(dir) = data_dir() else {
        eprintln!("skipping: giubilato-odd not found (set LRFCAL_DATA)");
        return;
    };
    let ds = Dataset::open(&dir).expect("dataset");
    assert_eq!(ds.images.len(), 37);
    let opts = DetectOptions {
        laser: LaserMode::Invisible,
        ..Default::default()
    };
    let (obs, warns) = detect_dataset(&ds, &opts, |_| {});
    for w in &warns {
        eprintln!("warning: {w}");
    }
    let found: Vec<_> = obs.views.iter().filter(|v| v.n_corners() > 0).collect();
    // corners the sub-pixel fit could not refine are left out (null): a found board may miss a
    // few; measured 25 corners in 6 of the 37 views (examples/unrefined_corners.rs)
    let missing: usize = found.iter().map(|v| obs.board.len() - v.n_corners()).sum();
    assert!(
        missing <= 40,
        "{missing} corners left out of the found boards"
    );
    eprintln!(
        "giubilato-odd: {} of {} boards found",
        found.len(),
        obs.views.len()
    );
    // target 35; measured 35 (0035 and 0057, small steep boards: no grid at all in any attempt;
    // 0071's 45-of-48 grid is now completed by grid growing)
    assert!(found.len() >= 35, "only {} boards", found.len());
    // consistent order: the c axis (corner 0 -> 7) points the same way (within 90 degrees) in every
    // view as in the median view, and the grid is right-handed in the image
    let cols = obs.board.cols;
    let axis = |v: &lrfcal::View| {
        let a = v.corners[0].unwrap();
        let b = v.corners[cols - 1].unwrap();
        (b[1] - a[1]).atan2(b[0] - a[0])
    };
    for v in &found {
        let (c0, c1, cc, ce) = (0, 1, cols, cols - 1);
        if [c0, c1, cc, ce].iter().any(|&k| v.corners[k].is_none()) {
            continue; // an unrefined corner where the orientation is read: the others decide
        }
        let ang = axis(v).to_degrees();
        assert!(ang.abs() < 90.0, "{}: c axis at {ang:.0} deg", v.name);
        let a = v.corners[0].unwrap();
        let b = v.corners[1].unwrap();
        let c = v.corners[cols].unwrap();
        let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        assert!(cross > 0.0, "{}: left-handed labelling", v.name);
    }
    // Issue #3's target: the calibration of these detections has a reprojection RMS <= 0.35 px
    // with the division model (range sigma 15 mm: the readings have 1 cm resolution). Measured
    // 0.329 px (0.4065 with the X-junction fit on green + blue only; detect/mod.rs, gradient.rs).
    let cal = lrfcal::calibrate(
        &obs,
        &lrfcal::Options {
            laser: lrfcal::calib::LaserMode::Invisible,
            sigma_range_mm: 15.0,
            ..Default::default()
        },
    )
    .expect("calibration");
    eprintln!(
        "giubilato-odd: reprojection RMS {:.4} px over {} views; beam origin {:?} mm",
        cal.metrics.reprojection_rms_px,
        cal.views.iter().filter(|v| v.used).count(),
        cal.laser.as_ref().map(|l| l.origin)
    );
    assert_eq!(cal.views.iter().filter(|v| v.used).count(), found.len());
    assert!(
        cal.metrics.reprojection_rms_px <= 0.35,
        "reprojection RMS {}",
        cal.metrics.reprojection_rms_px
    );
}
