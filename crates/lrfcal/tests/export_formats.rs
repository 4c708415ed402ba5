//! Round trips of the export writers: parse what we write with a YAML / JSON parser and check the
//! numbers and the transform direction.

use lrfcal::export::{export, Format, LaserExtrinsic, NearestModel};
use lrfcal::sim::{Noise, Rig};
use lrfcal::Calibration;
use nalgebra::{Matrix3, Matrix4, Quaternion, UnitQuaternion, Vector3, Vector4};
use serde::Deserialize;
use std::collections::BTreeMap;

fn cal() -> Calibration {
    let mut rig = Rig::scenario(lrfcal::sim::Scenario::TiltedBeam);
    rig.range_span = [250.0, 650.0];
    let (obs, _) = rig
        .simulate(12, Noise::new(0.5, 0.5, 1.0), 1, false)
        .unwrap();
    lrfcal::calibrate(&obs, &Default::default()).unwrap()
}

#[derive(Deserialize)]
struct CvMat {
    rows: usize,
    cols: usize,
    dt: String,
    data: Vec<f64>,
}

#[derive(Deserialize)]
struct CvFile {
    image_width: u32,
    image_height: u32,
    camera_matrix: CvMat,
    distortion_coefficients: CvMat,
    distortion_fit_max_error_px: f64,
    distortion_fit_rms_error_px: f64,
    laser_transform_direction: String,
    #[serde(rename = "T_cam_laser")]
    t_cam_laser: CvMat,
    laser_translation_mm: CvMat,
    laser_quaternion_xyzw: CvMat,
    #[serde(rename = "T_laser_cam")]
    t_laser_cam: CvMat,
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn opencv_yaml_round_trip() {
    let cal = cal();
    let (text, fit) = export(&cal, Format::OpencvYaml, None).unwrap();
    assert!(
        text.starts_with("%YAML:1.0\n---\n"),
        "OpenCV needs its header"
    );
    assert!(text.contains("camera_matrix: !!opencv-matrix"));
    // OpenCV's "%YAML:1.0" is not a YAML 1.2 directive: a generic parser reads the rest.
    let body = text.strip_prefix("%YAML:1.0\n").unwrap();
    let f: CvFile = serde_saphyr::from_str(body).unwrap();
    assert_eq!([f.image_width, f.image_height], cal.camera.image_size);
    assert_eq!((f.camera_matrix.rows, f.camera_matrix.cols), (3, 3));
    assert_eq!(f.camera_matrix.dt, "d");
    let k = fit.camera_matrix();
    for i in 0..9 {
        assert!(close(f.camera_matrix.data[i], k[i / 3][i % 3], 1e-15));
    }
    assert_eq!(f.distortion_coefficients.cols, 5);
    for (a, b) in f.distortion_coefficients.data.iter().zip(&fit.coeffs) {
        assert!(close(*a, *b, 1e-15));
    }
    assert!(close(
        f.distortion_fit_max_error_px,
        fit.max_error_px,
        1e-15
    ));
    assert!(close(
        f.distortion_fit_rms_error_px,
        fit.rms_error_px,
        1e-15
    ));
    assert!(text.contains(&format!("max error {:.4} px", fit.max_error_px)));
    assert!(f.laser_transform_direction.starts_with("laser-to-camera"));
    // The 4x4, the translation + quaternion and the inverse agree and map laser to camera:
    // the laser origin goes to the beam origin, the laser Z axis to the beam direction.
    let l = cal.laser.as_ref().unwrap();
    let m = Matrix4::from_row_slice(&f.t_cam_laser.data);
    let o = m * Vector4::new(0.0, 0.0, 0.0, 1.0);
    let z = m * Vector4::new(0.0, 0.0, 1.0, 0.0);
    for i in 0..3 {
        assert!(close(o[i], l.origin[i], 1e-12));
        assert!(close(z[i], l.direction[i], 1e-9), "{z} {:?}", l.direction);
        assert!(close(
            f.laser_translation_mm.data[i],
            l.translation[i],
            1e-15
        ));
    }
    let q = &f.laser_quaternion_xyzw.data;
    let uq = UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2]));
    let r = Matrix3::from_fn(|i, j| l.rotation[i][j]);
    assert!((uq.to_rotation_matrix().matrix() - r).norm() < 1e-9);
    let mi = Matrix4::from_row_slice(&f.t_laser_cam.data);
    assert!((m * mi - Matrix4::identity()).norm() < 1e-9);
}

#[derive(Deserialize)]
struct RosMat {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

#[derive(Deserialize)]
struct RosInfo {
    image_width: u32,
    image_height: u32,
    camera_name: String,
    camera_matrix: RosMat,
    distortion_model: String,
    distortion_coefficients: RosMat,
    rectification_matrix: RosMat,
    projection_matrix: RosMat,
}

#[test]
fn ros_camera_info_round_trip() {
    let cal = cal();
    for (model, name, n) in [
        (NearestModel::Brown5, "plumb_bob", 5),
        (NearestModel::Rational8, "rational_polynomial", 8),
    ] {
        let (text, fit) = export(&cal, Format::Ros, Some(model)).unwrap();
        let f: RosInfo = serde_saphyr::from_str(&text).unwrap();
        assert_eq!([f.image_width, f.image_height], cal.camera.image_size);
        assert!(!f.camera_name.is_empty());
        assert_eq!(f.distortion_model, name);
        assert_eq!(
            (
                f.distortion_coefficients.rows,
                f.distortion_coefficients.cols
            ),
            (1, n)
        );
        assert_eq!(f.distortion_coefficients.data, fit.coeffs);
        assert_eq!(f.camera_matrix.data.len(), 9);
        assert_eq!(
            f.rectification_matrix.data,
            vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        );
        assert_eq!((f.projection_matrix.rows, f.projection_matrix.cols), (3, 4));
        assert_eq!(f.projection_matrix.data[0], fit.fx);
        assert_eq!(f.projection_matrix.data[2], fit.cx);
        assert!(text.contains("static_transform_publisher"));
    }
}

#[derive(Deserialize)]
struct KalibrCam {
    camera_model: String,
    intrinsics: Vec<f64>,
    distortion_model: String,
    distortion_coeffs: Vec<f64>,
    resolution: Vec<u32>,
    #[serde(rename = "T_cam_laser")]
    t_cam_laser: Vec<Vec<f64>>,
}

#[test]
fn kalibr_round_trip_and_model_check() {
    let cal = cal();
    let (text, fit) = export(&cal, Format::Kalibr, None).unwrap();
    let f: BTreeMap<String, KalibrCam> = serde_saphyr::from_str(&text).unwrap();
    let c = &f["cam0"];
    assert_eq!(c.camera_model, "pinhole");
    assert_eq!(c.distortion_model, "radtan");
    assert_eq!(c.distortion_coeffs.len(), 4);
    assert_eq!(c.distortion_coeffs, fit.coeffs);
    assert_eq!(c.intrinsics, vec![fit.fx, fit.fy, fit.cx, fit.cy]);
    assert_eq!(c.resolution, cal.camera.image_size.to_vec());
    // metres in Kalibr
    let l = cal.laser.as_ref().unwrap();
    assert!(close(c.t_cam_laser[0][3], l.translation[0] / 1000.0, 1e-12));
    assert_eq!(c.t_cam_laser[3], vec![0.0, 0.0, 0.0, 1.0]);
    assert!(export(&cal, Format::Kalibr, Some(NearestModel::Brown5)).is_err());
}

#[test]
fn json_round_trip() {
    let cal = cal();
    let (text, fit) = export(&cal, Format::Json, None).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(close(
        v["nearest"]["max_error_px"].as_f64().unwrap(),
        fit.max_error_px,
        1e-15
    ));
    assert!(close(
        v["native"]["fx"].as_f64().unwrap(),
        cal.camera.fx,
        1e-15
    ));
    let e = LaserExtrinsic::of(&cal).unwrap();
    assert_eq!(v["laser_extrinsic"]["direction"], e.direction);
    let q: Vec<f64> =
        serde_json::from_value(v["laser_extrinsic"]["quaternion_xyzw"].clone()).unwrap();
    assert!((Vector3::new(q[0], q[1], q[2]).norm_squared() + q[3] * q[3] - 1.0).abs() < 1e-12);
    assert!(q[3] >= 0.0);
}

#[test]
fn yaml_numbers_are_floats_everywhere() {
    use lrfcal::export::yaml_num;
    for (x, s) in [
        (0.0, "0.0"),
        (850.0, "850.0"),
        (1e-7, "1.0e-7"),
        (-2.5e-12, "-2.5e-12"),
        (3.2e12, "3.2e+12"),
    ] {
        assert_eq!(yaml_num(x), s);
        let back: f64 = serde_saphyr::from_str(&yaml_num(x)).unwrap();
        assert_eq!(back, x);
    }
}

#[test]
fn no_laser_still_exports_camera() {
    let mut cal = cal();
    cal.laser = None;
    for f in [
        Format::OpencvYaml,
        Format::Ros,
        Format::Kalibr,
        Format::Json,
    ] {
        let (text, _) = export(&cal, f, None).unwrap();
        assert!(!text.contains("T_cam_laser"));
    }
}
