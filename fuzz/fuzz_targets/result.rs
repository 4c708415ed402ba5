//! Result JSON (`lrfcal calibrate -o`) -> `Calibration`, then everything `export`, `report` and
//! `project` do with it: summary, camera projection / undistortion, beam points, export formats
//! and the HTML report. The CLI's loader (`project_cmd::load_result`) first checks the format
//! version and that fx, fy are finite and positive and the image size non-zero: the same gate
//! is applied here.
#![no_main]
use libfuzzer_sys::fuzz_target;
use lrfcal::calib::FORMAT_VERSION;
use lrfcal::export::{export, Format, NearestModel};
use lrfcal::Calibration;
use nalgebra::{Vector2, Vector3};

fuzz_target!(|data: &[u8]| {
    let Ok(cal) = serde_json::from_slice::<Calibration>(data) else {
        return;
    };
    let c = &cal.camera;
    if cal.format_version != FORMAT_VERSION
        || !(c.fx.is_finite() && c.fy.is_finite() && c.fx > 0.0 && c.fy > 0.0)
        || c.image_size[0] == 0
        || c.image_size[1] == 0
        || c.image_size[0] > 8192
        || c.image_size[1] > 8192
        || cal.views.len() > 200
        || cal.views.iter().any(|v| v.residuals.len() > 2000)
    {
        return;
    }
    let _ = cal.summary();
    let cam = cal.camera();
    let [w, h] = c.image_size;
    for p in [
        Vector2::new(0.0, 0.0),
        Vector2::new(w as f64 * 0.5, h as f64 * 0.5),
        Vector2::new(w as f64 - 1.0, h as f64 - 1.0),
    ] {
        if let Some(u) = cal.undistort(&p) {
            let _ = cam.project(&Vector3::new(u.x, u.y, 1.0));
        }
        let _ = cal.ray(&p);
    }
    let _ = cam.project(&Vector3::new(0.1, -0.2, 1.0));
    let _ = cal.beam();
    for r in [100.0, 1000.0, -5.0, f64::NAN] {
        let _ = cal.laser_point(r);
        let _ = cal.spot_pixel(r);
    }
    for f in [
        Format::OpencvYaml,
        Format::Ros,
        Format::Json,
        Format::Kalibr,
    ] {
        let _ = export(&cal, f, None);
    }
    let _ = export(&cal, Format::OpencvYaml, Some(NearestModel::Rational8));
    let _ = lrfcal::report::render_html(&cal, None);
});
