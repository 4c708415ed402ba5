//! Import of bags written by another tool (`tests/fixtures/make_bags.py`: the Python `rosbags`
//! writer), checked view by view against the truth the generator wrote beside them.

use lrfcal_bag::{import, BagError, ImportOptions, LaserKind, LaserTopic};
use std::path::{Path, PathBuf};

fn fx(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn board() -> lrfcal::obs::Board {
    lrfcal::obs::Board {
        cols: 7,
        rows: 5,
        square_mm: 30.0,
    }
}

/// (middle stamp ns, frames, median range mm) per segment.
fn truth(name: &str) -> Vec<(i64, usize, f64)> {
    std::fs::read_to_string(fx(name))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
                f[3].parse().unwrap(),
            )
        })
        .collect()
}

fn run(
    bag: &str,
    opts: &ImportOptions,
) -> (
    tempfile::TempDir,
    PathBuf,
    Result<lrfcal_bag::ImportReport, BagError>,
) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let r = import(&fx(bag), &out, opts, &|_, _| {});
    (tmp, out, r)
}

fn check_ranges(bag: &str, truth_file: &str) {
    let (_t, out, r) = run(bag, &ImportOptions::new(board()));
    let rep = r.unwrap_or_else(|e| panic!("{bag}: {e}"));
    let tr = truth(truth_file);
    assert_eq!(
        rep.image_topic,
        if bag == "calib.bag" {
            "/camera/image_raw/compressed"
        } else {
            "/camera/image_raw"
        }
    );
    assert_eq!(
        rep.laser_topic,
        Some(("/lrf/range".to_string(), LaserKind::Range))
    );
    assert_eq!(rep.segments, tr.len(), "{bag}: one segment per still pose");
    assert_eq!(rep.views.len(), tr.len(), "{bag}");
    assert_eq!(rep.skipped_similar, 0);
    for (v, t) in rep.views.iter().zip(&tr) {
        assert_eq!(v.stamp_ns, t.0, "{bag} {}: the middle frame", v.name);
        assert_eq!(v.frames, t.1, "{bag} {}", v.name);
        assert_eq!(
            v.range_mm,
            Some(t.2),
            "{bag} {}: median of the segment's ranges",
            v.name
        );
        assert_eq!(v.laser_count, 5);
        assert!(
            (v.laser_offset_ms.unwrap() - 3.0).abs() < 1e-6,
            "{:?}",
            v.laser_offset_ms
        );
        assert_eq!(v.segment_end_ns - v.segment_start_ns, 400_000_000);
    }
    let csv = std::fs::read_to_string(out.join("ranges.csv")).unwrap();
    let ds = lrfcal::io::Dataset::open(&out).unwrap();
    assert_eq!(ds.images.len(), tr.len(), "{csv}");
    assert_eq!(ds.image_size, [320, 240]);
    for (im, t) in ds.images.iter().zip(&tr) {
        assert_eq!(im.range_mm, Some(t.2), "{csv}");
    }
}

#[test]
fn ros1_uncompressed_png_frames_one_view_per_still_segment() {
    check_ranges("calib.bag", "calib_truth.csv");
    // the PNG written is the recorded one: same pixels as the folder the bag was made from
    let (_t, out, r) = run("calib.bag", &ImportOptions::new(board()));
    r.unwrap();
    for k in 0..8 {
        let n = format!("images/{k:04}.png");
        let a = image::open(out.join(&n)).unwrap().to_luma8();
        let b = image::open(fx("calib_folder").join(&n)).unwrap().to_luma8();
        assert!(a == b, "{n} differs from the source folder");
    }
}

#[test]
fn ros1_bz2_bayer_and_lz4_bgr8() {
    check_ranges("bayer_bz2.bag", "three_truth.csv");
    check_ranges("bgr8_lz4.bag", "three_truth.csv");
    // the lz4 bag's bgr8 frames come out gray (the scene is gray): R = G = B
    let (_t, out, r) = run("bgr8_lz4.bag", &ImportOptions::new(board()));
    r.unwrap();
    let im = image::open(out.join("images/0001.png")).unwrap().to_rgb8();
    assert!(im.pixels().all(|p| p[0] == p[1] && p[1] == p[2]));
}

#[test]
fn ros2_sqlite3_jpeg_with_laser_scans() {
    let (_t, out, r) = run("scan_sqlite3", &ImportOptions::new(board()));
    let rep = r.unwrap();
    assert_eq!(
        rep.laser_topic,
        Some(("/scan".to_string(), LaserKind::Scan))
    );
    assert_eq!(rep.views.len(), 3);
    let tr = truth("three_truth.csv");
    for (v, t) in rep.views.iter().zip(&tr) {
        assert_eq!(v.stamp_ns, t.0);
        assert_eq!(
            v.name.rsplit('.').next(),
            Some("jpg"),
            "JPEG written as recorded"
        );
        assert_eq!(v.laser_count, 121, "every beam returns (board or wall)");
        assert!((v.laser_offset_ms.unwrap() - 4.0).abs() < 1e-6);
    }
    let scan = std::fs::read_to_string(out.join("scans/0000.csv")).unwrap();
    assert!(scan.starts_with("x_m,y_m\n"));
    let raw = lrfcal::lrf::io::read_scan(&out.join("scans/0000.csv")).unwrap();
    assert_eq!((raw.points.len(), raw.dims), (121, 2));
    assert!(std::fs::read_to_string(out.join("board.toml"))
        .unwrap()
        .contains("scan_unit = \"m\""));
    assert!(!out.join("ranges.csv").exists());
}

#[test]
fn ros2_mcap_clouds_with_ring_and_a_repeated_pose_skipped() {
    for bag in ["cloud_mcap", "cloud_mcap/cloud_mcap.mcap"] {
        let (_t, out, r) = run(bag, &ImportOptions::new(board()));
        let rep = r.unwrap_or_else(|e| panic!("{bag}: {e}"));
        assert_eq!(
            rep.laser_topic,
            Some(("/points".to_string(), LaserKind::Cloud)),
            "{bag}"
        );
        assert_eq!(rep.segments, 4, "{bag}");
        assert_eq!(rep.views.len(), 3, "{bag}: the 4th pose repeats the 1st");
        assert_eq!(rep.skipped_similar, 1, "{bag}");
        for v in &rep.views {
            assert_eq!(v.laser_count, 4 * 41);
            assert!((v.laser_offset_ms.unwrap() - 4.0).abs() < 1e-6);
        }
        let text = std::fs::read_to_string(out.join("scans/0002.csv")).unwrap();
        assert!(text.starts_with("x_m,y_m,z_m,ring\n"), "{bag}");
        let rings: std::collections::BTreeSet<&str> = text
            .lines()
            .skip(1)
            .map(|l| l.rsplit(',').next().unwrap())
            .collect();
        assert_eq!(rings.len(), 4, "ring kept");
        let raw = lrfcal::lrf::io::read_scan(&out.join("scans/0002.csv")).unwrap();
        assert_eq!((raw.points.len(), raw.dims), (164, 3));
    }
}

#[test]
fn explicit_topic_of_the_wrong_type_names_topic_and_type() {
    let mut o = ImportOptions::new(board());
    o.image_topic = Some("/imu".into());
    let (_t, out, r) = run("calib.bag", &o);
    let e = r.unwrap_err().to_string();
    assert!(
        e.contains("calib.bag") && e.contains("/imu") && e.contains("sensor_msgs/Imu"),
        "{e}"
    );
    assert!(!out.exists());
    o.image_topic = None;
    o.laser = LaserTopic::Cloud("/nope".into());
    let e = run("calib.bag", &o).2.unwrap_err().to_string();
    assert!(
        e.contains("no topic /nope") && e.contains("/lrf/range"),
        "{e}"
    );
}

#[test]
fn truncated_bag_is_an_error_naming_bag_topic_and_time() {
    let tmp = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(fx("calib.bag")).unwrap();
    let p = tmp.path().join("cut.bag");
    std::fs::write(&p, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let out = tmp.path().join("ds");
    let e = import(&p, &out, &ImportOptions::new(board()), &|_, _| {}).unwrap_err();
    let s = e.to_string();
    assert!(matches!(e, BagError::Container { .. }), "{s}");
    assert!(
        s.contains("cut.bag")
            && s.contains("truncated")
            && s.contains("last complete message is on /")
            && s.contains("1700000"),
        "{s}"
    );
    assert!(!out.exists());
    // nothing half-written beside it either
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
}

#[test]
fn no_still_segment_and_no_overlap_are_errors() {
    let (_t, out, r) = run("moving.bag", &ImportOptions::new(board()));
    let e = r.unwrap_err().to_string();
    assert!(
        e.contains("moving.bag")
            && e.contains("no still segment")
            && e.contains("/camera/image_raw/compressed"),
        "{e}"
    );
    assert!(!out.exists());
    let (_t, out, r) = run("no_overlap.bag", &ImportOptions::new(board()));
    let e = r.unwrap_err().to_string();
    assert!(
        e.contains("no_overlap.bag")
            && e.contains("/lrf/range")
            && e.contains("do not overlap")
            && e.contains("1700000"),
        "{e}"
    );
    assert!(!out.exists());
}

#[test]
fn longer_still_ms_than_the_segments_finds_none() {
    let mut o = ImportOptions::new(board());
    o.still_ms = 450.0;
    let e = run("bayer_bz2.bag", &o).2.unwrap_err().to_string();
    assert!(e.contains("longest still run 400 ms"), "{e}");
}

/// A split ROS 2 bag (`ros2 bag record --max-bag-duration`): the sqlite3 fixture cut in two at a
/// time inside its recording, each half its own file, both named by `metadata.yaml`. It must
/// import to the very views of the whole bag (the halves are read one after the other).
#[test]
fn ros2_split_bag_imports_as_the_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("split");
    std::fs::create_dir(&dir).unwrap();
    let src = fx("scan_sqlite3/scan_sqlite3.db3");
    let (t0, t1): (i64, i64) = {
        let c = rusqlite::Connection::open(&src).unwrap();
        c.query_row(
            "SELECT MIN(timestamp), MAX(timestamp) FROM messages",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap()
    };
    // cut between the second and the third still segment (the truth's stamps)
    let tr = truth("three_truth.csv");
    let cut = (tr[1].0 + tr[2].0) / 2;
    assert!(t0 < cut && cut < t1);
    for (name, keep) in [
        ("part_0.db3", "timestamp < ?1"),
        ("part_1.db3", "timestamp >= ?1"),
    ] {
        let p = dir.join(name);
        std::fs::copy(&src, &p).unwrap();
        let c = rusqlite::Connection::open(&p).unwrap();
        let n = c
            .execute(&format!("DELETE FROM messages WHERE NOT ({keep})"), [cut])
            .unwrap();
        assert!(n > 0, "{name}: the cut removed nothing");
    }
    let meta = std::fs::read_to_string(fx("scan_sqlite3/metadata.yaml"))
        .unwrap()
        .replace(
            "relative_file_paths:\n  - scan_sqlite3.db3",
            "relative_file_paths:\n  - part_0.db3\n  - part_1.db3",
        );
    assert!(meta.contains("part_1.db3"));
    std::fs::write(dir.join("metadata.yaml"), meta).unwrap();

    let whole = run("scan_sqlite3", &ImportOptions::new(board())).2.unwrap();
    let out = tmp.path().join("ds");
    let split = import(&dir, &out, &ImportOptions::new(board()), &|_, _| {}).unwrap();
    assert_eq!(split.frames, whole.frames);
    assert_eq!(split.views.len(), 3);
    for (a, b) in split.views.iter().zip(&whole.views) {
        assert_eq!(
            (a.stamp_ns, a.frames, a.laser_count),
            (b.stamp_ns, b.frames, b.laser_count)
        );
    }
    let bag = lrfcal_bag::Bag::open(&dir).unwrap();
    let whole_bag = lrfcal_bag::Bag::open(&fx("scan_sqlite3")).unwrap();
    assert_eq!(
        bag.topics(),
        whole_bag.topics(),
        "counts summed over the files"
    );
}

/// CameraInfo whose size disagrees with the images (a wrong camera_info topic, or images resized
/// after recording) is an error naming the bag, the topic and the two sizes, and nothing is
/// written. The fixture's 58 CameraInfo messages are patched in place (an uncompressed ROS 1 bag
/// has no checksum): width 320 -> 321, found as `height, width` followed by `"plumb_bob"`.
#[test]
fn camera_info_of_another_size_is_an_error_naming_both_sizes() {
    let mut bytes = std::fs::read(fx("calib.bag")).unwrap();
    let mut pat = 240u32.to_le_bytes().to_vec();
    pat.extend(320u32.to_le_bytes());
    pat.extend(9u32.to_le_bytes());
    pat.extend(b"plumb_bob");
    let mut patched = 0;
    let mut i = 0;
    while let Some(k) = bytes[i..]
        .windows(pat.len())
        .position(|w| w == pat.as_slice())
    {
        bytes[i + k + 4..i + k + 8].copy_from_slice(&321u32.to_le_bytes());
        patched += 1;
        i += k + pat.len();
    }
    assert_eq!(patched, 58, "the fixture's CameraInfo messages");
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("info.bag");
    std::fs::write(&p, &bytes).unwrap();
    let out = tmp.path().join("ds");
    let e = import(&p, &out, &ImportOptions::new(board()), &|_, _| {}).unwrap_err();
    let s = e.to_string();
    assert!(matches!(e, BagError::Message { .. }), "{s}");
    assert!(
        s.contains("info.bag")
            && s.contains("/camera/camera_info")
            && s.contains("321x240")
            && s.contains("320x240"),
        "{s}"
    );
    assert!(!out.exists());
}
