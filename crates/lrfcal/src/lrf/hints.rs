//! Optional hints for the board choice in whole-scene scans (issue #14): `--board-region` and
//! `--initial-extrinsic`. Neither is needed when the geometry decides (the joint choice of
//! [`super::select3d`]); both only *restrict* which planar pieces (3-D) or straight segments (2-D)
//! of a scan may be the board, before that choice. The board points themselves are still taken
//! from the whole scan, guided by the calibrated extrinsic, so a loose region does not crop the
//! board. They resolve what geometry cannot: a second panel that moves with the board (two
//! extrinsics explain the views equally well), or a set with too few views to outvote clutter.
//!
//! Conventions: scanner frame, mm; the extrinsic maps laser to camera, `X_c = R X_l + t`, as the
//! result file's `laser.rotation` / `laser.translation`.

use super::segment::{Candidate, Gate};
use crate::error::{Error, Result};
use crate::geometry::rotation::cgr;
use crate::geometry::{Pose, PoseRecord};
use crate::obs::Board;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Where the board is, in the scanner frame (mm): a piece is kept when its centroid is inside.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoardRegion {
    /// Axis-aligned box `[xmin, xmax, ymin, ymax, zmin, zmax]`.
    Box([f64; 6]),
    /// Ball: centre and radius.
    Sphere {
        /// Centre (mm, scanner frame).
        centre: [f64; 3],
        /// Radius (mm).
        radius: f64,
    },
}

impl BoardRegion {
    /// From the numbers of `--board-region`: 6 (a box `XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX`) or 4 (a
    /// sphere `X,Y,Z,RADIUS`).
    pub fn from_numbers(v: &[f64]) -> Result<Self> {
        if v.iter().any(|x| !x.is_finite()) {
            return Err(Error::Invalid(format!(
                "--board-region {v:?}: every number must be finite (mm, scanner frame)"
            )));
        }
        match v.len() {
            6 => {
                if v[0] >= v[1] || v[2] >= v[3] || v[4] >= v[5] {
                    return Err(Error::Invalid(format!(
                        "--board-region box {v:?}: each minimum must be below its maximum (XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX in mm)"
                    )));
                }
                Ok(BoardRegion::Box([v[0], v[1], v[2], v[3], v[4], v[5]]))
            }
            4 => {
                if v[3] <= 0.0 {
                    return Err(Error::Invalid(format!(
                        "--board-region sphere {v:?}: the radius must be > 0 mm"
                    )));
                }
                Ok(BoardRegion::Sphere {
                    centre: [v[0], v[1], v[2]],
                    radius: v[3],
                })
            }
            n => Err(Error::Invalid(format!(
                "--board-region takes 6 numbers (a box XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX) or 4 (a sphere X,Y,Z,RADIUS), in mm in the scanner frame; got {n}"
            ))),
        }
    }

    /// Whether the point `p` (scanner frame, mm) is inside the region (its boundary included).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        match self {
            BoardRegion::Box(b) => {
                p.x >= b[0]
                    && p.x <= b[1]
                    && p.y >= b[2]
                    && p.y <= b[3]
                    && p.z >= b[4]
                    && p.z <= b[5]
            }
            BoardRegion::Sphere { centre, radius } => {
                (p - Vector3::from(*centre)).norm() <= *radius
            }
        }
    }
}

/// The hints of a run; `Default`: none.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Hints {
    /// Where the board is (`--board-region`): pieces whose centroid is outside are dropped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub board_region: Option<BoardRegion>,
    /// A rough laser-to-camera extrinsic (a tape measure and a protractor: within about 10 deg and
    /// 200 mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_extrinsic: Option<PoseRecord>,
}

impl Hints {
    /// No hint given.
    pub fn is_empty(&self) -> bool {
        self.board_region.is_none() && self.initial_extrinsic.is_none()
    }
}

/// For error messages: which hints restricted the pieces ("" without hints).
pub fn describe(h: &Hints) -> String {
    let mut v = vec![];
    if h.board_region.is_some() {
        v.push("--board-region");
    }
    if h.initial_extrinsic.is_some() {
        v.push("--initial-extrinsic");
    }
    if v.is_empty() {
        String::new()
    } else {
        format!(
            ", counted after {} restricted the pieces: check the hint (scanner frame, mm; laser to camera) or leave it out",
            v.join(" and ")
        )
    }
}

/// How far a piece may be from the board the camera sees under the initial extrinsic.
pub const GUESS_ANGLE_DEG: f64 = 15.0;
/// Plane-offset / point-to-plane tolerance of the initial extrinsic (mm).
pub const GUESS_OFFSET_MM: f64 = 250.0;
/// The piece's centroid within the camera board's outline extended by this (mm), beyond the
/// backing board.
pub const GUESS_MARGIN_MM: f64 = 300.0;

/// `6` numbers `RX,RY,RZ,TX,TY,TZ`: rotation vector (deg, axis times angle) and translation (mm).
pub fn extrinsic_from_numbers(v: &[f64]) -> Result<Pose> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Error::Invalid(format!(
            "--initial-extrinsic {v:?}: every number must be finite"
        )));
    }
    match v.len() {
        6 => {
            let w = Vector3::new(v[0], v[1], v[2]).map(f64::to_radians);
            let ang = w.norm();
            // CGR vector s = axis tan(angle / 2)
            let s = if ang < 1e-15 {
                Vector3::zeros()
            } else {
                w * ((ang / 2.0).tan() / ang)
            };
            if ang >= std::f64::consts::PI {
                return Err(Error::Invalid(format!(
                    "--initial-extrinsic: rotation of {:.1} deg; give the rotation vector with an angle below 180 deg",
                    ang.to_degrees()
                )));
            }
            Ok(Pose {
                r: cgr(&s),
                t: Vector3::new(v[3], v[4], v[5]),
            })
        }
        12 | 16 => {
            let r = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
            let t = Vector3::new(v[3], v[7], v[11]);
            pose_checked(r, t)
        }
        n => Err(Error::Invalid(format!(
            "--initial-extrinsic takes 6 numbers RX,RY,RZ,TX,TY,TZ (rotation vector in degrees, translation in mm, laser to camera), or a file; got {n} numbers"
        ))),
    }
}

fn pose_checked(r: Matrix3<f64>, t: Vector3<f64>) -> Result<Pose> {
    let err = (r.transpose() * r - Matrix3::identity()).abs().max();
    if !err.is_finite() || err > 1e-3 || r.determinant() < 0.0 {
        return Err(Error::Invalid(format!(
            "--initial-extrinsic: the rotation is not a rotation matrix (|R^T R - I| = {err:.2e}, det {:.3})",
            r.determinant()
        )));
    }
    // re-orthonormalise
    let svd = r.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(Error::Invalid(
            "--initial-extrinsic: rotation SVD failed".into(),
        ));
    };
    Ok(Pose { r: u * vt, t })
}

/// The text of `--initial-extrinsic FILE`: an lrfcal result (JSON with `laser.rotation` and
/// `laser.translation`, or top-level `rotation` / `translation`, in mm), or plain text holding 6
/// numbers (as [`extrinsic_from_numbers`]), 12 (`[R | t]` row-major) or 16 (a 4x4 matrix).
pub fn extrinsic_from_text(text: &str) -> Result<Pose> {
    if text.trim_start().starts_with('{') {
        let v: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| Error::Invalid(format!("--initial-extrinsic: not valid JSON: {e}")))?;
        let obj = v.get("laser").unwrap_or(&v);
        let (Some(r), Some(t)) = (obj.get("rotation"), obj.get("translation")) else {
            return Err(Error::Invalid(
                "--initial-extrinsic: the JSON needs `rotation` (3x3) and `translation` (mm), at the top or under `laser`".into(),
            ));
        };
        let r: [[f64; 3]; 3] = serde_json::from_value(r.clone()).map_err(|e| {
            Error::Invalid(format!("--initial-extrinsic: `rotation` is not 3x3: {e}"))
        })?;
        let t: [f64; 3] = serde_json::from_value(t.clone()).map_err(|e| {
            Error::Invalid(format!(
                "--initial-extrinsic: `translation` is not 3 numbers: {e}"
            ))
        })?;
        return pose_checked(Matrix3::from_fn(|i, j| r[i][j]), Vector3::from(t));
    }
    let nums: std::result::Result<Vec<f64>, _> = text
        .split(|c: char| c.is_whitespace() || c == ',' || c == ';')
        .filter(|s| !s.is_empty())
        .map(str::parse::<f64>)
        .collect();
    let nums =
        nums.map_err(|e| Error::Invalid(format!("--initial-extrinsic: not a number: {e}")))?;
    extrinsic_from_numbers(&nums)
}

/// `--initial-extrinsic ARG`: 6 comma-separated numbers, else a file ([`extrinsic_from_text`]).
pub fn parse_extrinsic_arg(arg: &str) -> Result<Pose> {
    let parts: Vec<&str> = arg.split(',').map(str::trim).collect();
    if parts.len() == 6 {
        if let Ok(v) = parts
            .iter()
            .map(|s| s.parse::<f64>())
            .collect::<std::result::Result<Vec<f64>, _>>()
        {
            return extrinsic_from_numbers(&v);
        }
    }
    let text = std::fs::read_to_string(arg).map_err(|e| {
        Error::Invalid(format!(
            "--initial-extrinsic {arg}: neither 6 numbers RX,RY,RZ,TX,TY,TZ nor a readable file ({e})"
        ))
    })?;
    extrinsic_from_text(&text)
}

/// Whether piece `c` of a view could be the board the camera sees at `pose` under the initial
/// extrinsic `e0`: its points near the camera's board plane (median distance), for 3-D its normal
/// within [`GUESS_ANGLE_DEG`], and its centroid within the board's outline extended by
/// [`GUESS_MARGIN_MM`] beyond the backing board.
pub fn agrees_with_guess(
    c: &Candidate,
    points: &[[f64; 3]],
    pose: &Pose,
    e0: &Pose,
    board: &Board,
    gate: &Gate,
    three_d: bool,
) -> bool {
    let (n, d) = {
        let n = pose.r.column(2).into_owned();
        let d = n.dot(&pose.t);
        if d < 0.0 {
            (-n, -d)
        } else {
            (n, d)
        }
    };
    if three_d && (e0.r * c.normal).dot(&n).abs() < GUESS_ANGLE_DEG.to_radians().cos() {
        return false;
    }
    let step = (c.indices.len() / 200).max(1);
    let mut dist: Vec<f64> = c
        .indices
        .iter()
        .step_by(step)
        .map(|&k| {
            let p = Vector3::from(points[k]);
            (n.dot(&(e0.r * p + e0.t)) - d).abs()
        })
        .collect();
    if dist.is_empty() {
        return false;
    }
    let mid = dist.len() / 2;
    dist.select_nth_unstable_by(mid, f64::total_cmp);
    if dist[mid] > GUESS_OFFSET_MM {
        return false;
    }
    let b = pose.inverse().apply(&(e0.r * c.centroid + e0.t));
    let sq = board.square_mm;
    let m = GUESS_MARGIN_MM + 0.5 * (gate.max[0] - gate.pattern[1]).max(0.0);
    b.x >= -sq - m
        && b.x <= board.cols as f64 * sq + m
        && b.y >= -sq - m
        && b.y <= board.rows as f64 * sq + m
}

/// The pieces of one view that the hints allow (all of them without hints).
pub fn restrict(
    cands: Vec<Candidate>,
    points: &[[f64; 3]],
    pose: Option<&Pose>,
    hints: &Hints,
    board: &Board,
    gate: &Gate,
    three_d: bool,
) -> Vec<Candidate> {
    cands
        .into_iter()
        .filter(|c| {
            hints
                .board_region
                .as_ref()
                .is_none_or(|r| r.contains(&c.centroid))
        })
        .filter(|c| match (&hints.initial_extrinsic, pose) {
            (Some(e0), Some(p)) => {
                agrees_with_guess(c, points, p, &Pose::from(e0), board, gate, three_d)
            }
            _ => true,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn region_numbers() {
        let b = BoardRegion::from_numbers(&[0.0, 1.0, -1.0, 1.0, -1.0, 1.0]).expect("box");
        assert!(b.contains(&Vector3::new(0.5, 0.0, 0.0)));
        assert!(!b.contains(&Vector3::new(1.5, 0.0, 0.0)));
        let s = BoardRegion::from_numbers(&[1000.0, 0.0, 0.0, 500.0]).expect("sphere");
        assert!(s.contains(&Vector3::new(1400.0, 0.0, 0.0)));
        assert!(!s.contains(&Vector3::new(1600.0, 0.0, 0.0)));
        assert!(BoardRegion::from_numbers(&[1.0, 0.0, 0.0, 1.0, 0.0, 1.0]).is_err());
        assert!(BoardRegion::from_numbers(&[1.0, 2.0, 3.0]).is_err());
        assert!(BoardRegion::from_numbers(&[0.0, 0.0, 0.0, -1.0]).is_err());
        assert!(BoardRegion::from_numbers(&[f64::NAN, 0.0, 0.0, 1.0]).is_err());
    }

    #[test]
    fn extrinsic_forms_agree() {
        // 90 deg about z, t = (1, 2, 3)
        let a = parse_extrinsic_arg("0,0,90,1,2,3").expect("numbers");
        assert!((a.r * Vector3::x() - Vector3::y()).norm() < 1e-12);
        assert_eq!(a.t, Vector3::new(1.0, 2.0, 3.0));
        let b = extrinsic_from_text("0 -1 0 1\n1 0 0 2\n0 0 1 3\n").expect("3x4");
        assert!((a.r - b.r).abs().max() < 1e-12 && a.t == b.t);
        let c = extrinsic_from_text(
            r#"{"laser": {"rotation": [[0,-1,0],[1,0,0],[0,0,1]], "translation": [1,2,3]}}"#,
        )
        .expect("json");
        assert!((a.r - c.r).abs().max() < 1e-12 && a.t == c.t);
        assert!(extrinsic_from_text("1 2 3").is_err());
        assert!(extrinsic_from_text("2 0 0 0 0 1 0 0 0 0 1 0").is_err());
        assert!(parse_extrinsic_arg("/nonexistent/file.json").is_err());
        assert!(extrinsic_from_numbers(&[0.0, 0.0, 200.0, 0.0, 0.0, 0.0]).is_err());
    }
}
