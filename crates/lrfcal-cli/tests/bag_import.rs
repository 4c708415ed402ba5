//! `lrfcal import` / `lrfcal calibrate BAG` on the bag fixtures of crates/lrfcal-bag (written by
//! the Python `rosbags` writer, see its tests/fixtures/make_bags.py).

use std::path::{Path, PathBuf};
use std::process::Command;

fn fx(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../lrfcal-bag/tests/fixtures")
        .join(name)
}

fn lrfcal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_lrfcal"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn calibrate_bag_gives_the_calibration_of_the_folder_it_was_made_from() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("bag.json");
    let b = tmp.path().join("folder.json");
    let bag = fx("calib.bag");
    let folder = fx("calib_folder");
    let o = lrfcal(&[
        "calibrate",
        bag.to_str().unwrap(),
        "--board",
        "7x5x30",
        "-o",
        a.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("8 view(s)"), "{err}");
    let o = lrfcal(&[
        "calibrate",
        folder.to_str().unwrap(),
        "-o",
        b.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ja: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&a).unwrap()).unwrap();
    let jb: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&b).unwrap()).unwrap();
    for key in [
        "camera",
        "laser",
        "metrics",
        "uncertainty",
        "views",
        "status",
    ] {
        assert_eq!(ja[key], jb[key], "{key} differs");
    }
    assert!(ja["laser"].is_object(), "a laser was calibrated");
    assert_eq!(ja["views"].as_array().map(|v| v.len()), Some(8));
}

#[test]
fn import_writes_a_folder_and_bad_bags_exit_1_with_nothing_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let bag = fx("bayer_bz2.bag");
    let import = || {
        lrfcal(&[
            "import",
            bag.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--board",
            "7x5x30",
        ])
    };
    let o = import();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("ranges.csv").is_file() && out.join("import.csv").is_file());
    // the same folder again: refused, not overwritten
    let o = import();
    assert_eq!(o.status.code(), Some(1));
    let cut = tmp.path().join("cut.bag");
    let bytes = std::fs::read(fx("calib.bag")).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    for (bag, extra, needle) in [
        (cut.clone(), vec![], "truncated"),
        (fx("moving.bag"), vec![], "no still segment"),
        (fx("no_overlap.bag"), vec![], "do not overlap"),
        (
            fx("calib.bag"),
            vec!["--range-topic", "/imu"],
            "sensor_msgs/Imu",
        ),
    ] {
        let out2 = tmp.path().join("ds2");
        let mut args = vec![
            "import",
            bag.to_str().unwrap(),
            "-o",
            out2.to_str().unwrap(),
            "--board",
            "7x5x30",
        ];
        args.extend(extra);
        let o = lrfcal(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        let name = bag.file_name().unwrap().to_str().unwrap();
        assert!(err.contains(needle) && err.contains(name), "{err}");
        assert!(!out2.exists());
    }
    let o = lrfcal(&[
        "import",
        fx("calib.bag").to_str().unwrap(),
        "-o",
        tmp.path().join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--board"));
}
