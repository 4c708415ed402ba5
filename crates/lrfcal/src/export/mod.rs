//! Exports of a [`Calibration`] to other tools: OpenCV FileStorage YAML, ROS `camera_info` YAML,
//! a Kalibr camchain, and a plain JSON. None of these tools has the paper's division model
//! (eq. 2), so each gets its nearest Brown-family model ([`fit::fit_nearest`]) with the fit's
//! maximum and RMS pixel error written into the file.
//!
//! The laser extrinsic is written both as a 4x4 homogeneous transform and as translation +
//! quaternion, always **laser-to-camera**: `X_camera = R X_laser + t` (Kalibr would name it
//! `T_cam_laser`). Its roll about the beam is a convention, not a measurement (a 1-D range finder
//! cannot observe it; see [`crate::laser`]).

#![warn(missing_docs)]

/// The nearest Brown-family camera of a calibration.
pub mod fit;

pub use fit::{fit_nearest, BrownFit, FitOptions, NearestModel};

use crate::calib::{Calibration, FORMAT_VERSION};
use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;
use std::fmt::Write;

/// Export errors.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The calibration cannot be written in the format (the message says why).
    #[error("cannot export: {0}")]
    Invalid(String),
    /// The nearest-model fit failed.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// The laser extrinsic, laser-to-camera (`X_c = R X_l + t`), in the forms users ask for.
#[derive(Clone, Debug, Serialize)]
pub struct LaserExtrinsic {
    /// Always `"laser-to-camera: X_camera = R * X_laser + t"`.
    pub direction: &'static str,
    /// Row-major 4x4 homogeneous `T_cam_laser`.
    pub matrix: [[f64; 4]; 4],
    /// `t` in mm (the beam origin in the camera frame).
    pub translation_mm: [f64; 3],
    /// Unit quaternion of `R`, order `[x, y, z, w]` (ROS / Eigen coefficient order), `w >= 0`.
    pub quaternion_xyzw: [f64; 4],
    /// The inverse, camera-to-laser (`X_l = R^T X_c - R^T t`), row-major 4x4.
    pub inverse_matrix: [[f64; 4]; 4],
    /// Unit beam direction in the camera frame (the laser's +Z axis).
    pub beam_direction: [f64; 3],
}

impl LaserExtrinsic {
    /// From a calibration; `None` when it has no laser.
    pub fn of(cal: &Calibration) -> Option<Self> {
        let l = cal.laser.as_ref()?;
        let r = Matrix3::from_fn(|i, j| l.rotation[i][j]);
        let t = Vector3::from(l.translation);
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
        let mut qv = [q.i, q.j, q.k, q.w];
        if qv[3] < 0.0 {
            qv.iter_mut().for_each(|x| *x = -*x);
        }
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
        let mut mi = Matrix4::identity();
        mi.fixed_view_mut::<3, 3>(0, 0).copy_from(&r.transpose());
        mi.fixed_view_mut::<3, 1>(0, 3)
            .copy_from(&(-(r.transpose() * t)));
        let rows = |m: &Matrix4<f64>| [0, 1, 2, 3].map(|i| [0, 1, 2, 3].map(|j| m[(i, j)]));
        Some(Self {
            direction: "laser-to-camera: X_camera = R * X_laser + t",
            matrix: rows(&m),
            translation_mm: l.translation,
            quaternion_xyzw: qv,
            inverse_matrix: rows(&mi),
            beam_direction: l.direction,
        })
    }
}

/// Output formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// OpenCV FileStorage YAML.
    OpencvYaml,
    /// ROS `camera_info` YAML.
    Ros,
    /// Plain JSON.
    Json,
    /// A Kalibr camchain YAML.
    Kalibr,
}

impl Format {
    /// The Brown-family model each format can hold.
    pub fn default_model(self) -> NearestModel {
        match self {
            Format::Kalibr => NearestModel::Radtan4,
            _ => NearestModel::Brown5,
        }
    }

    /// Whether the format can hold `m`.
    pub fn supports(self, m: NearestModel) -> bool {
        !(self == Format::Kalibr && m != NearestModel::Radtan4)
    }
}

/// Fit the format's model (or `model`) and write the file text.
pub fn export(
    cal: &Calibration,
    format: Format,
    model: Option<NearestModel>,
) -> Result<(String, BrownFit), ExportError> {
    let model = model.unwrap_or(format.default_model());
    if !format.supports(model) {
        return Err(ExportError::Invalid(format!(
            "Kalibr's pinhole-radtan camera holds k1 k2 p1 p2 only, not the {}",
            model.name()
        )));
    }
    let fit = fit_nearest(
        cal,
        &FitOptions {
            model,
            ..Default::default()
        },
    )?;
    let text = match format {
        Format::OpencvYaml => opencv_yaml(cal, &fit),
        Format::Ros => ros_yaml(cal, &fit, "lrfcal_camera"),
        Format::Kalibr => kalibr_yaml(cal, &fit)?,
        Format::Json => json(cal, &fit)?,
    };
    Ok((text, fit))
}

/// A YAML 1.1/1.2 float: always a decimal point, exponent signed (`1.5e-07`), so PyYAML,
/// yaml-cpp and OpenCV all read it as a float.
pub fn yaml_num(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            ".nan".into()
        } else if x > 0.0 {
            ".inf".into()
        } else {
            "-.inf".into()
        };
    }
    if x == 0.0 {
        return "0.0".into();
    }
    let a = x.abs();
    if (1e-4..1e9).contains(&a) {
        let s = format!("{x}");
        return if s.contains('.') { s } else { format!("{s}.0") };
    }
    let s = format!("{x:e}");
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    let m = if m.contains('.') {
        m.to_string()
    } else {
        format!("{m}.0")
    };
    let e = if e.starts_with('-') {
        e.to_string()
    } else {
        format!("+{e}")
    };
    format!("{m}e{e}")
}

fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| yaml_num(*x)).collect();
    format!("[ {} ]", items.join(", "))
}

fn flat<const N: usize>(m: &[[f64; N]]) -> Vec<f64> {
    m.iter().flat_map(|r| r.iter().copied()).collect()
}

fn header(cal: &Calibration, fit: &BrownFit, out: &mut String) {
    let _ = writeln!(
        out,
        "# lrfcal {} (result format {}): {:?} model, reprojection RMS {:.4} px",
        env!("CARGO_PKG_VERSION"),
        cal.format_version,
        cal.camera.model,
        cal.metrics.reprojection_rms_px
    );
    let _ = writeln!(out, "# {}", fit.quality_line());
    if fit.n_skipped > 0 {
        let _ = writeln!(
            out,
            "# {} image pixels of the evaluation grid lie outside the lrfcal model's valid region",
            fit.n_skipped
        );
    }
    if cal.laser.is_some() {
        let _ = writeln!(
            out,
            "# laser extrinsic is LASER-TO-CAMERA: X_camera = R * X_laser + t (mm); quaternion order x y z w;"
        );
        let _ = writeln!(
            out,
            "# the laser frame's roll about the beam (its Z axis) is a convention, not measured"
        );
    }
}

fn cv_matrix(out: &mut String, name: &str, rows: usize, cols: usize, data: &[f64]) {
    let _ = writeln!(out, "{name}: !!opencv-matrix");
    let _ = writeln!(out, "   rows: {rows}");
    let _ = writeln!(out, "   cols: {cols}");
    let _ = writeln!(out, "   dt: d");
    let _ = writeln!(out, "   data: {}", list(data));
}

/// OpenCV FileStorage YAML (`cv::FileStorage` reads it; `%YAML:1.0` header, `!!opencv-matrix`).
pub fn opencv_yaml(cal: &Calibration, fit: &BrownFit) -> String {
    let mut s = String::from("%YAML:1.0\n---\n");
    header(cal, fit, &mut s);
    let _ = writeln!(s, "image_width: {}", fit.image_size[0]);
    let _ = writeln!(s, "image_height: {}", fit.image_size[1]);
    cv_matrix(&mut s, "camera_matrix", 3, 3, &flat(&fit.camera_matrix()));
    cv_matrix(
        &mut s,
        "distortion_coefficients",
        1,
        fit.coeffs.len(),
        &fit.coeffs,
    );
    let _ = writeln!(
        s,
        "distortion_fit_max_error_px: {}",
        yaml_num(fit.max_error_px)
    );
    let _ = writeln!(
        s,
        "distortion_fit_rms_error_px: {}",
        yaml_num(fit.rms_error_px)
    );
    let _ = writeln!(
        s,
        "reprojection_rms_px: {}",
        yaml_num(cal.metrics.reprojection_rms_px)
    );
    if let Some(e) = LaserExtrinsic::of(cal) {
        let _ = writeln!(s, "laser_transform_direction: \"{}\"", e.direction);
        cv_matrix(&mut s, "T_cam_laser", 4, 4, &flat(&e.matrix));
        cv_matrix(&mut s, "laser_translation_mm", 3, 1, &e.translation_mm);
        cv_matrix(&mut s, "laser_quaternion_xyzw", 4, 1, &e.quaternion_xyzw);
        cv_matrix(&mut s, "T_laser_cam", 4, 4, &flat(&e.inverse_matrix));
    }
    s
}

fn ros_matrix(out: &mut String, name: &str, rows: usize, cols: usize, data: &[f64]) {
    let _ = writeln!(out, "{name}:");
    let _ = writeln!(out, "  rows: {rows}");
    let _ = writeln!(out, "  cols: {cols}");
    let _ = writeln!(out, "  data: {}", list(data));
}

/// ROS `camera_info` YAML as `camera_calibration_parsers` reads it (`plumb_bob` for Brown-5,
/// `rational_polynomial` for the rational model). The laser extrinsic goes in comments: the ROS
/// way to publish it is a static transform, whose arguments are given there.
pub fn ros_yaml(cal: &Calibration, fit: &BrownFit, camera_name: &str) -> String {
    let mut s = String::new();
    header(cal, fit, &mut s);
    let _ = writeln!(s, "image_width: {}", fit.image_size[0]);
    let _ = writeln!(s, "image_height: {}", fit.image_size[1]);
    let _ = writeln!(s, "camera_name: {camera_name}");
    ros_matrix(&mut s, "camera_matrix", 3, 3, &flat(&fit.camera_matrix()));
    let model = match fit.model {
        NearestModel::Rational8 => "rational_polynomial",
        _ => "plumb_bob",
    };
    let _ = writeln!(s, "distortion_model: {model}");
    let mut d = fit.coeffs.clone();
    if d.len() == 4 {
        d.push(0.0); // plumb_bob has 5
    }
    ros_matrix(&mut s, "distortion_coefficients", 1, d.len(), &d);
    ros_matrix(
        &mut s,
        "rectification_matrix",
        3,
        3,
        &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
    );
    ros_matrix(
        &mut s,
        "projection_matrix",
        3,
        4,
        &[
            fit.fx, 0.0, fit.cx, 0.0, 0.0, fit.fy, fit.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
    );
    if let Some(e) = LaserExtrinsic::of(cal) {
        let t = e.translation_mm.map(|x| x / 1000.0);
        let q = e.quaternion_xyzw;
        let _ = writeln!(
            s,
            "# laser-to-camera as a ROS static transform (metres; parent = camera frame, child = laser frame):"
        );
        let _ = writeln!(
            s,
            "#   ros2 run tf2_ros static_transform_publisher --x {} --y {} --z {} --qx {} --qy {} --qz {} --qw {} --frame-id camera --child-frame-id laser",
            t[0], t[1], t[2], q[0], q[1], q[2], q[3]
        );
        let _ = writeln!(s, "# T_cam_laser (mm) rows:");
        for r in e.matrix {
            let _ = writeln!(s, "#   {}", list(&r));
        }
    }
    s
}

/// Kalibr camchain (`pinhole` + `radtan`), with the laser as `T_cam_laser` (metres, Kalibr's
/// `T_cam_imu` naming: maps laser coordinates into the camera frame).
pub fn kalibr_yaml(cal: &Calibration, fit: &BrownFit) -> Result<String, ExportError> {
    if fit.model != NearestModel::Radtan4 {
        return Err(ExportError::Invalid(
            "Kalibr's radtan model needs a 4-coefficient fit".into(),
        ));
    }
    let mut s = String::new();
    header(cal, fit, &mut s);
    let _ = writeln!(s, "cam0:");
    let _ = writeln!(s, "  camera_model: pinhole");
    let _ = writeln!(
        s,
        "  intrinsics: {}",
        list(&[fit.fx, fit.fy, fit.cx, fit.cy])
    );
    let _ = writeln!(s, "  distortion_model: radtan");
    let _ = writeln!(s, "  distortion_coeffs: {}", list(&fit.coeffs));
    let _ = writeln!(
        s,
        "  resolution: [{}, {}]",
        fit.image_size[0], fit.image_size[1]
    );
    let _ = writeln!(s, "  rostopic: /camera/image_raw");
    if let Some(e) = LaserExtrinsic::of(cal) {
        let _ = writeln!(
            s,
            "  # T_cam_laser: laser-to-camera, p_cam = T_cam_laser * p_laser, translation in METRES"
        );
        let _ = writeln!(s, "  T_cam_laser:");
        for (i, r) in e.matrix.iter().enumerate() {
            let mut r = *r;
            if i < 3 {
                r[3] /= 1000.0;
            }
            let _ = writeln!(s, "  - {}", list(&r));
        }
    }
    Ok(s)
}

#[derive(Serialize)]
struct JsonExport<'a> {
    lrfcal_version: &'static str,
    result_format_version: u32,
    image_size: [u32; 2],
    /// Our own model, unchanged (division or Brown as calibrated).
    native: &'a crate::calib::CameraResult,
    /// Nearest Brown-family model, for tools without the division model.
    nearest: &'a BrownFit,
    laser_extrinsic: Option<LaserExtrinsic>,
    range_model: Option<RangeInfo>,
}

#[derive(Serialize)]
struct RangeInfo {
    /// `measured = scale * true + offset`.
    scale: f64,
    offset_mm: f64,
    calibrated_span_mm: [f64; 2],
}

/// Plain JSON: the native model, the nearest Brown fit and the extrinsic in both directions.
pub fn json(cal: &Calibration, fit: &BrownFit) -> Result<String, ExportError> {
    let v = JsonExport {
        lrfcal_version: env!("CARGO_PKG_VERSION"),
        result_format_version: FORMAT_VERSION,
        image_size: cal.camera.image_size,
        native: &cal.camera,
        nearest: fit,
        laser_extrinsic: LaserExtrinsic::of(cal),
        range_model: cal.laser.as_ref().map(|l| RangeInfo {
            scale: l.range_scale,
            offset_mm: l.range_offset_mm,
            calibrated_span_mm: l.range_span_mm,
        }),
    };
    serde_json::to_string_pretty(&v)
        .map(|mut s| {
            s.push('\n');
            s
        })
        .map_err(|e| ExportError::Invalid(e.to_string()))
}

/// The scan files of observations with scan points (`simulate --lrf 2d|3d`): each view's points
/// taken out of the view and written as `scans/NAME.csv` (`x,y` with a header, 2-D) or
/// `scans/NAME.xyz` (3-D), as (path relative to the output folder, bytes); the views keep
/// their corners, so the observations are then those of an `observations.json` beside `scans/`.
pub fn take_scan_files(
    obs: &mut crate::Observations,
    kind: crate::lrf::LrfKind,
) -> Vec<(String, Vec<u8>)> {
    use crate::lrf::{io, LrfKind};
    obs.views
        .iter_mut()
        .map(|v| {
            let pts = std::mem::take(&mut v.scan_points);
            match kind {
                LrfKind::TwoD => (
                    format!("scans/{}.csv", v.name),
                    io::write_csv_2d(&pts, true),
                ),
                LrfKind::ThreeD => (format!("scans/{}.xyz", v.name), io::write_xyz(&pts)),
            }
        })
        .collect()
}
