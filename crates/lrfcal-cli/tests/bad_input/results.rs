//! Bad-input cases: result files.

use super::fixtures::*;
use serde_json::{json, Value};

pub fn cases() -> Vec<Case> {
    vec![
        // ---------------------------------------------------------------- result files
        c(
            "result JSON",
            "export: missing file",
            vec![],
            cli(&["export", "res.json", "--format", "json", "-o", "out.json"]),
            1,
            &["res.json", "cannot read"],
        ),
        c(
            "result JSON",
            "export: not JSON",
            vec![file("res.json", "{ camera: 1 }")],
            cli(&["export", "res.json", "--format", "json", "-o", "out.json"]),
            1,
            &["res.json", "not JSON"],
        ),
        c(
            "result JSON",
            "export: an observation file (no format_version)",
            vec![file("res.json", obs())],
            cli(&["export", "res.json", "--format", "ros", "-o", "out.yaml"]),
            1,
            &["res.json", "no format_version"],
        ),
        c(
            "result JSON",
            "export: future format_version",
            vec![file(
                "res.json",
                result_with(|v| v["format_version"] = json!(99)),
            )],
            cli(&[
                "export",
                "res.json",
                "--format",
                "opencv-yaml",
                "-o",
                "out.yaml",
            ]),
            1,
            &["res.json", "format 99", "re-run"],
        ),
        c(
            "result JSON",
            "report: missing field (camera)",
            vec![file(
                "res.json",
                result_with(|v| {
                    v.as_object_mut().expect("obj").remove("camera");
                }),
            )],
            cli(&["report", "res.json", "-o", "report.html"]),
            1,
            &["res.json", "not a complete", "camera"],
        ),
        c(
            "result JSON",
            "report: negative focal length",
            vec![file(
                "res.json",
                result_with(|v| v["camera"]["fx"] = json!(-800.0)),
            )],
            cli(&["report", "res.json", "-o", "report.html"]),
            1,
            &["res.json", "invalid", "fx -800"],
        ),
        c(
            "result JSON",
            "report: --obs from another camera",
            vec![
                file("res.json", res()),
                file(
                    "obs.json",
                    obs_with(|v| v["image_size"] = json!([640, 480])),
                ),
            ],
            cli(&[
                "report",
                "res.json",
                "--obs",
                "obs.json",
                "-o",
                "report.html",
            ]),
            1,
            &["640x480", "not the same data"],
        ),
        c(
            "result JSON",
            "project: --range on a camera-only result",
            vec![file("res.json", result_with(|v| v["laser"] = Value::Null))],
            cli(&["project", "--calib", "res.json", "--range", "1000"]),
            1,
            &["res.json", "no laser calibration"],
        ),
    ]
}
