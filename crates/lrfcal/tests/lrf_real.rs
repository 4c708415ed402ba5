//! The real lcct-3d data (CMU Laser-Camera Calibration Toolbox sample): the board is found in
//! every cloud, and after calibration the board points lie a median <= 5 mm from the camera's
//! board planes in every view. Skips when the data are absent.

use std::path::PathBuf;

fn data() -> Option<PathBuf> {
    let root = std::env::var("LRFCAL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        });
    let p = root.join("lcct-3d");
    p.join("scans").is_dir().then_some(p)
}

#[test]
fn lcct_3d_board_found_and_fits() {
    let Some(dir) = data() else {
        eprintln!("skipping: lcct-3d not found");
        return;
    };
    let (obs, warns) = lrfcal::lrf::dataset::load(&dir, None).expect("dataset");
    for w in &warns {
        eprintln!("load: {w}");
    }
    let opts = lrfcal::lrf::LrfOptions::default();
    let cal = lrfcal::lrf::calibrate_scans(&obs, &opts).expect("calibration");
    for w in &cal.warnings {
        eprintln!("warn: {w}");
    }
    for v in &cal.views {
        eprintln!(
            "{} used {} laser {} corners {} cands {} board {} out {} med {:?} rms {:?}",
            v.name,
            v.used,
            v.laser_used,
            v.n_corners,
            v.n_candidates,
            v.n_board_points,
            v.n_outliers,
            v.point_plane_median_mm,
            v.point_plane_rms_mm
        );
    }
    eprintln!(
        "R {:?}\nt {:?} +- {:?}\nrot std {:?}",
        cal.laser.base.rotation,
        cal.laser.base.translation,
        cal.laser.translation_std_mm,
        cal.laser.rotation_std_deg
    );
    eprintln!(
        "camera only fx {} +- {}, joint fx {} +- {}",
        cal.camera_only.fx, cal.camera_only_uncertainty.fx, cal.camera.fx, cal.uncertainty.fx
    );
    eprintln!("metrics {:?}", cal.metrics);
    let with_corners: Vec<_> = cal.views.iter().filter(|v| v.used).collect();
    assert!(
        with_corners.len() >= 10,
        "corners found in {} views",
        with_corners.len()
    );
    for v in &with_corners {
        assert!(v.laser_used, "board not found in the scan of {}", v.name);
        let m = v.point_plane_median_mm.unwrap_or(f64::INFINITY);
        assert!(m <= 5.0, "{}: median point-to-plane {m} mm", v.name);
    }
}
