//! Nearest Brown-family fits to the division model: the fit error is measured against our model,
//! here on exact (noise-free) division cameras and on a calibrated Table-2 rig.

use lrfcal::camera::{Distortion, Division};
use lrfcal::export::{fit_nearest, FitOptions, NearestModel};
use lrfcal::sim::{Noise, Rig, Scenario};
use lrfcal::Calibration;
use nalgebra::Vector2;

pub fn calibration_of(rig: &Rig, seed: u64) -> Calibration {
    let (obs, _) = rig
        .simulate(12, Noise::new(0.5, 0.5, 1.0), seed, false)
        .unwrap();
    lrfcal::calibrate(&obs, &Default::default()).unwrap()
}

/// A calibration whose camera is exactly `rig`'s (so the fit is compared to a known lens).
fn exact(rig: &Rig) -> Calibration {
    let mut cal = calibration_of(rig, 1);
    let k = rig.camera.intrinsics;
    cal.camera.fx = k.fu;
    cal.camera.fy = k.fv;
    cal.camera.cx = k.u0;
    cal.camera.cy = k.v0;
    cal.camera.skew = 0.0;
    if let Distortion::Division(Division { center, l1, l2 }) = rig.camera.distortion {
        cal.camera.distortion_center = Some(center);
        cal.camera.lambda = Some([l1, l2]);
    }
    cal
}

fn fit(cal: &Calibration, model: NearestModel) -> lrfcal::export::BrownFit {
    let f = fit_nearest(
        cal,
        &FitOptions {
            model,
            ..Default::default()
        },
    )
    .unwrap();
    eprintln!(
        "{:?}: max {:.4} px rms {:.4} px  K' = {:.2} {:.2} {:.2} {:.2}  coeffs {:?}",
        model, f.max_error_px, f.rms_error_px, f.fx, f.fy, f.cx, f.cy, f.coeffs
    );
    f
}

/// The fitted model reproduces our model's pixels on points off the fit grid to within its
/// stated maximum error.
fn check_stated_bound(cal: &Calibration, f: &lrfcal::export::BrownFit) {
    let cam = cal.camera();
    let [w, h] = cal.camera.image_size;
    let mut worst = 0.0f64;
    for j in 0..37 {
        for i in 0..53 {
            let px = Vector2::new(
                (w - 1) as f64 * (i as f64 + 0.31) / 53.0,
                (h - 1) as f64 * (j as f64 + 0.57) / 37.0,
            );
            let r = cam.ray(&px).unwrap();
            let back = f.project(&Vector2::new(r.x, r.y));
            worst = worst.max((back - px).norm());
        }
    }
    assert!(
        worst <= f.max_error_px * 1.05 + 1e-6,
        "off-grid error {worst} above stated max {}",
        f.max_error_px
    );
}

// Bounds measured with `cargo test --release -p lrfcal --test export_fit -- --nocapture`. The
// error is dominated by the offset between the division centre and the principal point (Brown
// distortion is centred on the principal point; p1, p2 absorb the offset to first order only):
// with the centre on the principal point the rational model is exact to < 0.01 px.

#[test]
fn table2_lens() {
    // Table 2: 28 % pincushion at the image corner, centre 3 px / 4 px off the principal point.
    let cal = exact(&Rig::table2());
    let b5 = fit(&cal, NearestModel::Brown5);
    assert!(b5.max_error_px < 4.5, "Brown-5 max {}", b5.max_error_px);
    assert!(b5.rms_error_px < 0.4, "Brown-5 rms {}", b5.rms_error_px);
    check_stated_bound(&cal, &b5);
    let r8 = fit(&cal, NearestModel::Rational8);
    assert!(r8.rms_error_px <= b5.rms_error_px + 1e-9);
    assert!(r8.max_error_px < 4.5, "rational max {}", r8.max_error_px);
    check_stated_bound(&cal, &r8);
    let r4 = fit(&cal, NearestModel::Radtan4);
    assert!(r4.rms_error_px >= b5.rms_error_px - 1e-9);
    check_stated_bound(&cal, &r4);
}

#[test]
fn barrel_lens_wide_angle() {
    // Simulated wide-angle barrel lens (l1 = -1.6e-6 px^-2, 640x480), centre (4, -5) px off.
    let cal = exact(&Rig::scenario(Scenario::WideAngle));
    let b5 = fit(&cal, NearestModel::Brown5);
    assert!(b5.max_error_px < 2.2, "Brown-5 max {}", b5.max_error_px);
    assert!(b5.rms_error_px < 0.2, "Brown-5 rms {}", b5.rms_error_px);
    check_stated_bound(&cal, &b5);
    let r8 = fit(&cal, NearestModel::Rational8);
    assert!(
        r8.max_error_px < 2.6 && r8.rms_error_px <= b5.rms_error_px + 1e-9,
        "rational max {}",
        r8.max_error_px
    );
    check_stated_bound(&cal, &r8);
}

#[test]
fn centred_lenses_fit_closely() {
    for (rig, b5_max) in [
        (Rig::table2(), 2.0),
        (Rig::scenario(Scenario::WideAngle), 1.0),
    ] {
        let mut cal = exact(&rig);
        cal.camera.distortion_center = Some([cal.camera.cx, cal.camera.cy]);
        let b5 = fit(&cal, NearestModel::Brown5);
        assert!(b5.max_error_px < b5_max, "Brown-5 max {}", b5.max_error_px);
        let r8 = fit(&cal, NearestModel::Rational8);
        assert!(r8.max_error_px < 0.01, "rational max {}", r8.max_error_px);
        check_stated_bound(&cal, &b5);
        check_stated_bound(&cal, &r8);
    }
}

#[test]
fn calibrated_table2_fit() {
    let cal = calibration_of(&Rig::table2(), 1);
    let b5 = fit(&cal, NearestModel::Brown5);
    assert!(b5.max_error_px < 4.5 && b5.rms_error_px < 0.4);
    check_stated_bound(&cal, &b5);
}

#[test]
fn no_distortion_is_exact() {
    let mut cal = exact(&Rig::table2());
    cal.camera.lambda = Some([0.0, 0.0]);
    let b5 = fit(&cal, NearestModel::Brown5);
    assert!(b5.max_error_px < 1e-6, "{}", b5.max_error_px);
    assert!((b5.fx - 850.0).abs() < 1e-4 && (b5.cx - 512.0).abs() < 1e-4);
    assert!(b5.coeffs.iter().all(|c| c.abs() < 1e-8));
}
