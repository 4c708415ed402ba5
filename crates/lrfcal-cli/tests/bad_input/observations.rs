//! Bad-input cases: observation files.

use super::fixtures::*;
use lrfcal::sim::{Noise, Rig};
use serde_json::json;

pub fn cases() -> Vec<Case> {
    let mut v = vec![
        // ---------------------------------------------------------------- observation JSON
        c(
            "observation JSON",
            "missing file",
            vec![],
            calib(&[]),
            1,
            &["obs.json", "cannot read"],
        ),
        c(
            "observation JSON",
            "empty file",
            vec![file("obs.json", "")],
            calib(&[]),
            1,
            &["obs.json", "empty"],
        ),
        c(
            "observation JSON",
            "not JSON",
            vec![file("obs.json", "image_size: 640x480\n")],
            calib(&[]),
            1,
            &["obs.json", "line 1"],
        ),
        c(
            "observation JSON",
            "truncated JSON",
            vec![file("obs.json", {
                let o = obs();
                o[..o.len() / 2].to_vec()
            })],
            calib(&[]),
            1,
            &["obs.json", "EOF"],
        ),
        c(
            "observation JSON",
            "wrong type (cols is a string)",
            vec![file(
                "obs.json",
                obs_with(|v| v["board"]["cols"] = json!("ten")),
            )],
            calib(&[]),
            1,
            &["obs.json", "invalid type", "line"],
        ),
        c(
            "observation JSON",
            "NaN as a string in a corner",
            vec![file(
                "obs.json",
                obs_with(|v| v["views"][2]["corners"][0] = json!(["NaN", 3.0])),
            )],
            calib(&[]),
            1,
            &["obs.json", "invalid type"],
        ),
        c(
            "observation JSON",
            "missing field (board)",
            vec![file(
                "obs.json",
                obs_with(|v| {
                    v.as_object_mut().expect("obj").remove("board");
                }),
            )],
            calib(&[]),
            1,
            &["obs.json", "missing field `board`"],
        ),
        c(
            "observation JSON",
            "negative square size",
            vec![file(
                "obs.json",
                obs_with(|v| v["board"]["square_mm"] = json!(-30.0)),
            )],
            calib(&[]),
            1,
            &["square -30 mm", "positive square size"],
        ),
        c(
            "observation JSON",
            "zero image size",
            vec![file(
                "obs.json",
                obs_with(|v| v["image_size"] = json!([0, 768])),
            )],
            calib(&[]),
            1,
            &["image_size 0x768"],
        ),
        c(
            "observation JSON",
            "negative image size",
            vec![file(
                "obs.json",
                obs_with(|v| v["image_size"] = json!([-1024, 768])),
            )],
            calib(&[]),
            1,
            &["obs.json", "invalid value"],
        ),
        c(
            "observation JSON",
            "board bigger than the image (every corner outside it)",
            vec![file(
                "obs.json",
                obs_with(|v| v["image_size"] = json!([64, 48])),
            )],
            calib(&[]),
            1,
            &[
                "obs.json",
                "every corner",
                "outside the 64x48 image",
                "view '0001'",
                "image_size",
            ],
        ),
        c(
            "observation JSON",
            "corner count does not match the board",
            vec![file(
                "obs.json",
                obs_with(|v| {
                    v["views"][4]["corners"].as_array_mut().expect("arr").pop();
                }),
            )],
            calib(&[]),
            1,
            &["view '0005'", "69 corner entries", "10x7"],
        ),
        c(
            "observation JSON",
            "no views",
            vec![file("obs.json", obs_with(|v| v["views"] = json!([])))],
            calib(&[]),
            3,
            &["no views"],
        ),
        c(
            "observation JSON",
            "two views only",
            vec![file(
                "obs.json",
                obs_with(|v| {
                    v["views"].as_array_mut().expect("arr").truncate(2);
                }),
            )],
            calib(&[]),
            3,
            &["too few usable views: 2"],
        ),
        c(
            "observation JSON",
            "future format_version",
            vec![file(
                "obs.json",
                obs_with(|v| v["format_version"] = json!(99)),
            )],
            calib(&[]),
            1,
            &["obs.json", "format_version 99", "newer lrfcal"],
        ),
        c(
            "observation JSON",
            "a result file given as observations",
            vec![file("obs.json", res())],
            calib(&[]),
            1,
            &["obs.json", "result file"],
        ),
        Case { outputs: vec!["out.json"], ..c(
            "observation JSON",
            "all boards parallel (max tilt 0.5 deg): with ranges the focal stays observed, the principal point is flagged",
            vec![file("obs.json", {
                let mut rig = Rig::table2();
                rig.max_tilt_deg = 0.5;
                serde_json::to_vec(
                    &rig.simulate(12, Noise::new(0.3, 0.3, 1.0), 6, false)
                        .expect("sim")
                        .0,
                )
                .expect("json")
            })],
            calib(&[]),
            0,
            &["degenerate", "principal point poorly observed"],
        ) },
    ];
    v.push(Case {
        outputs: vec!["out.json"],
        ..c(
            "observation JSON",
            "duplicate view names (a warning, the result is written)",
            vec![file(
                "obs.json",
                obs_with(|v| v["views"][3]["name"] = json!("0001")),
            )],
            calib(&[]),
            0,
            &["0001", "duplicate view name"],
        )
    });
    v.push(Case {
        outputs: vec!["out.json"],
        ..c(
            "observation JSON",
            "corner outside the image, range -5, spot NaN-like (warnings name the views)",
            vec![file(
                "obs.json",
                obs_with(|v| {
                    v["views"][1]["corners"][0] = json!([5000.0, 3.0]);
                    v["views"][2]["range_mm"] = json!(-5.0);
                    v["views"][3]["laser_px"] = json!([1e300, 3.0]);
                }),
            )],
            calib(&[]),
            0,
            &[
                "0002",
                "outside the image",
                "0003",
                "range -5 mm",
                "0004",
                "laser spot",
            ],
        )
    });
    v
}
