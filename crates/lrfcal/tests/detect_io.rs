//! Dataset loading: good and bad inputs, errors naming the file and line; atomic write;
//! observation JSON round trip.

use lrfcal::io::{
    parse_board_toml, parse_ranges_csv, read_observations, write_atomic, write_observations,
    Dataset, IoError,
};
use lrfcal::obs::{Board, Observations, View};
use std::path::Path;

fn png(path: &Path, w: u32, h: u32) {
    image::RgbImage::from_pixel(w, h, image::Rgb([128, 128, 128]))
        .save(path)
        .unwrap();
}

fn dataset(dir: &Path, ranges: &str) {
    std::fs::create_dir_all(dir.join("images")).unwrap();
    std::fs::write(
        dir.join("board.toml"),
        "cols = 8\nrows = 6\nsquare_mm = 38.7\n",
    )
    .unwrap();
    std::fs::write(dir.join("ranges.csv"), ranges).unwrap();
    png(&dir.join("images/a.png"), 64, 48);
    png(&dir.join("images/b.png"), 64, 48);
}

#[test]
fn loads_with_bom_crlf_and_empty_range() {
    let t = tempfile::tempdir().unwrap();
    dataset(
        t.path(),
        "\u{feff}image,range_mm\r\na.png,560\r\nb.png,\r\n",
    );
    let ds = Dataset::open(t.path()).unwrap();
    assert_eq!(
        ds.board,
        Board {
            cols: 8,
            rows: 6,
            square_mm: 38.7
        }
    );
    assert_eq!(ds.images.len(), 2);
    assert_eq!(ds.images[0].range_mm, Some(560.0));
    assert_eq!(ds.images[1].range_mm, None);
    assert_eq!(ds.image_size, [64, 48]);
    assert!(ds.warnings.is_empty());
}

#[test]
fn listed_but_absent_and_unlisted_are_warnings() {
    let t = tempfile::tempdir().unwrap();
    dataset(t.path(), "image,range_mm\na.png,1\nc.png,2\n");
    let ds = Dataset::open(t.path()).unwrap();
    assert_eq!(ds.images.len(), 1);
    let w: Vec<String> = ds.warnings.iter().map(|w| w.to_string()).collect();
    assert!(
        w.iter()
            .any(|m| m.contains("line 3") && m.contains("c.png")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|m| m.contains("b.png") && m.contains("not listed")),
        "{w:?}"
    );
}

#[test]
fn bad_ranges_name_file_and_line() {
    let p = Path::new("DS/ranges.csv");
    for (text, line, what) in [
        ("image,range_mm\na.png,-3\n", 2, "-3"),
        ("image,range_mm\na.png,NaN\n", 2, "NaN"),
        ("image,range_mm\na.png,1\nb.png,abc\n", 3, "abc"),
        ("image,range_mm\na.png,1,2\n", 2, "fields"),
        ("img,range\n", 1, "header"),
        ("image,range_mm\na.png,1\na.png,2\n", 3, "already"),
    ] {
        let e = parse_ranges_csv(text, p).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("DS/ranges.csv") && m.contains(&format!("line {line}")) && m.contains(what),
            "{m}"
        );
    }
}

#[test]
fn bad_board_toml() {
    let p = Path::new("b.toml");
    assert!(parse_board_toml("cols = 8\nrows = 6\n", p)
        .unwrap_err()
        .to_string()
        .contains("square_mm"));
    assert!(parse_board_toml("cols = 1\nrows = 6\nsquare_mm = 3\n", p)
        .unwrap_err()
        .to_string()
        .contains("INNER"));
    assert!(parse_board_toml("cols = 8\nrows = 6\nsquare_mm = -3\n", p).is_err());
    let e = parse_board_toml("cols = 8\nrows = six\nsquare_mm = 3\n", p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2"), "{e}");
}

#[test]
fn missing_things() {
    let t = tempfile::tempdir().unwrap();
    assert!(matches!(
        Dataset::open(t.path().join("nope")),
        Err(IoError::NotFound { .. })
    ));
    dataset(t.path(), "image,range_mm\na.png,1\n");
    std::fs::remove_file(t.path().join("ranges.csv")).unwrap();
    let e = Dataset::open(t.path()).unwrap_err().to_string();
    assert!(e.contains("ranges.csv") && e.contains("not found"), "{e}");
    std::fs::remove_file(t.path().join("board.toml")).unwrap();
    let e = Dataset::open(t.path()).unwrap_err().to_string();
    assert!(e.contains("board.toml"), "{e}");
}

#[test]
fn different_sizes_and_truncated_images() {
    let t = tempfile::tempdir().unwrap();
    dataset(t.path(), "image,range_mm\na.png,1\nb.png,2\n");
    png(&t.path().join("images/b.png"), 32, 48);
    let e = Dataset::open(t.path()).unwrap_err().to_string();
    assert!(e.contains("b.png") && e.contains("32x48"), "{e}");
    // truncated: header fine, decoding fails -> the view is skipped with a warning naming it
    png(&t.path().join("images/b.png"), 64, 48);
    let bytes = std::fs::read(t.path().join("images/b.png")).unwrap();
    std::fs::write(t.path().join("images/b.png"), &bytes[..bytes.len() / 2]).unwrap();
    let ds = Dataset::open(t.path()).unwrap();
    let e = lrfcal::io::load_image(&ds.images[1].path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("b.png"), "{e}");
    let (obs, warns) = lrfcal::detect::detect_dataset(&ds, &Default::default(), |_| {});
    assert_eq!(obs.views.len(), 2);
    assert!(
        warns.iter().any(|w| w.to_string().contains("b.png")),
        "{warns:?}"
    );
    // garbage with an image name: error at open, naming the file
    std::fs::write(t.path().join("images/b.png"), b"not an image").unwrap();
    let e = Dataset::open(t.path()).unwrap_err().to_string();
    assert!(e.contains("b.png"), "{e}");
}

#[test]
fn atomic_write_and_observation_round_trip() {
    let t = tempfile::tempdir().unwrap();
    let p = t.path().join("obs.json");
    let obs = Observations {
        image_size: [640, 480],
        board: Board {
            cols: 2,
            rows: 2,
            square_mm: 10.0,
        },
        views: vec![View {
            name: "a".into(),
            corners: vec![Some([1.0, 2.0]), None, Some([3.0, 4.0]), Some([5.0, 6.0])],
            laser_px: Some([7.0, 8.0]),
            range_mm: None,
            laser_px_cov: None,
            scan_points: vec![],
        }],
    };
    write_observations(&p, &obs).unwrap();
    assert_eq!(read_observations(&p).unwrap(), obs);
    let names: Vec<_> = std::fs::read_dir(t.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "temporary file left behind: {names:?}");
    write_atomic(&p, b"{\"image_size\": [1, 1]}").unwrap();
    let e = read_observations(&p).unwrap_err().to_string();
    assert!(e.contains("obs.json"), "{e}");
    assert!(write_atomic(t.path().join("no/such/dir/x"), b"x").is_err());
}

/// `load_pixels`: a colour JPEG without colour is its luminance (BT.601 of the RGB decode to
/// within the rounding of zune-jpeg's colour conversion, and its clipping of saturated colours:
/// measured mean 0.18, max 5.5 levels on this image), with colour the RGB decode itself; a
/// gray PNG stays gray, byte for byte what `load_image` puts in each channel.
#[test]
fn load_pixels_luma_jpeg_and_gray_png() {
    use lrfcal::io::{load_image, load_pixels, Pixels};
    let t = tempfile::tempdir().unwrap();
    let (w, h) = (67u32, 45u32);
    // a colour checker with smooth colour gradients (chroma varies, so a wrong plane shows)
    let rgb = image::RgbImage::from_fn(w, h, |x, y| {
        let sq = ((x / 8 + y / 8) % 2) as u8;
        image::Rgb([
            40 + 150 * sq + (x % 8) as u8,
            200 - 120 * sq + (y * 2) as u8 % 40,
            (x * 3 + y) as u8 % 200,
        ])
    });
    let jpg = t.path().join("c.jpg");
    rgb.save(&jpg).unwrap();
    let full = load_image(&jpg).unwrap();
    match load_pixels(&jpg, true).unwrap() {
        Pixels::Rgb(c) => assert_eq!(c, full),
        Pixels::Gray(_) => panic!("colour asked, gray given"),
    }
    let Pixels::Gray(y) = load_pixels(&jpg, false).unwrap() else {
        panic!("a YCbCr JPEG without colour must decode to its luminance");
    };
    assert_eq!(y.dimensions(), (w, h));
    let (mut worst, mut sum) = (0.0f64, 0.0);
    for (p, g) in full.pixels().zip(y.pixels()) {
        let l = 0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64;
        let d = (l - g[0] as f64).abs();
        worst = worst.max(d);
        sum += d;
    }
    let mean = sum / (w * h) as f64;
    assert!(
        worst <= 8.0 && mean <= 0.5,
        "Y vs luma of RGB: max {worst}, mean {mean}"
    );
    // the luminance, not a colour channel: green alone differs by far more
    let off_g: f64 = full
        .pixels()
        .zip(y.pixels())
        .map(|(p, g)| (p[1] as f64 - g[0] as f64).abs())
        .sum::<f64>()
        / (w * h) as f64;
    assert!(off_g > 5.0, "Y too close to green ({off_g})");

    let gray = image::GrayImage::from_fn(w, h, |x, y| image::Luma([(x * 3 + y * 5) as u8]));
    let png = t.path().join("g.png");
    gray.save(&png).unwrap();
    for colour in [false, true] {
        assert_eq!(
            load_pixels(&png, colour).unwrap(),
            Pixels::Gray(gray.clone())
        );
    }
    let as_rgb = load_image(&png).unwrap();
    assert!(as_rgb
        .pixels()
        .zip(gray.pixels())
        .all(|(p, g)| p.0 == [g[0]; 3]));
    // a truncated JPEG is an error naming the file, not a panic (or decoded gray fill)
    let bytes = std::fs::read(&jpg).unwrap();
    let cut = t.path().join("cut.jpg");
    std::fs::write(&cut, &bytes[..40]).unwrap();
    for colour in [false, true] {
        match load_pixels(&cut, colour) {
            Err(e) => assert!(e.to_string().contains("cut.jpg"), "{e}"),
            Ok(p) => assert_eq!(
                (p.width(), p.height()),
                (w, h),
                "a truncated file decoded to something else"
            ),
        }
    }
}
