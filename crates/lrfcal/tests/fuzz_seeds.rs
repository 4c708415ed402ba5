//! Writes the fuzzing seed corpus `fuzz/corpus/<target>/` (small valid and near-valid inputs).
//! Not a test of anything: ignored, run on purpose with
//! `cargo test --release -p lrfcal --test fuzz_seeds -- --ignored`. Deterministic.
use lrfcal::lrf::io;
use lrfcal::sim::{Noise, Rig};
use lrfcal::{Observations, Options};
use std::path::Path;

fn put(target: &str, name: &str, bytes: &[u8]) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    std::fs::create_dir_all(&dir).expect("corpus folder");
    std::fs::write(dir.join(name), bytes).expect("corpus file");
}

fn small_obs(views: usize, seed: u64, invisible: bool) -> Observations {
    let mut rig = Rig::table2();
    rig.board.cols = 5;
    rig.board.rows = 4;
    let noise = Noise {
        corner_px: 0.3,
        spot_px: 0.3,
        range_mm: 1.0,
    };
    rig.simulate(views, noise, seed, invisible)
        .expect("simulate")
        .0
}

fn round(o: &mut Observations) {
    for v in &mut o.views {
        for p in v.corners.iter_mut().flatten() {
            p[0] = (p[0] * 100.0).round() / 100.0;
            p[1] = (p[1] * 100.0).round() / 100.0;
        }
        if let Some(p) = &mut v.laser_px {
            p[0] = (p[0] * 100.0).round() / 100.0;
            p[1] = (p[1] * 100.0).round() / 100.0;
        }
        if let Some(r) = &mut v.range_mm {
            *r = (*r * 10.0).round() / 10.0;
        }
    }
}

#[test]
#[ignore = "writes fuzz/corpus: run on purpose"]
fn write_fuzz_seeds() {
    // observations: small valid sets, and a few damaged ones
    for (i, (n, seed, inv)) in [(4, 1, false), (5, 2, false), (6, 3, true), (3, 4, false)]
        .into_iter()
        .enumerate()
    {
        let mut o = small_obs(n, seed, inv);
        round(&mut o);
        put(
            "observations",
            &format!("valid{i}.json"),
            serde_json::to_string(&o).unwrap().as_bytes(),
        );
        if i == 0 {
            let mut d = o.clone();
            d.views[1].corners[3] = None;
            d.views[2].range_mm = Some(-4.0);
            put(
                "observations",
                "damaged0.json",
                serde_json::to_string(&d).unwrap().as_bytes(),
            );
            let mut d = o.clone();
            d.views.push(d.views[0].clone());
            d.board.square_mm = 0.0;
            put(
                "observations",
                "damaged1.json",
                serde_json::to_string(&d).unwrap().as_bytes(),
            );
        }
    }
    for (i, s) in [
        r#"{"image_size":[640,480],"board":{"cols":2,"rows":2,"square_mm":10},"views":[]}"#,
        r#"{"image_size":[0,0],"board":{"cols":0,"rows":0,"square_mm":-1},"views":[{"name":"a","corners":[]}]}"#,
        r#"{"image_size":[64,48],"board":{"cols":1,"rows":1,"square_mm":1e308},"views":[{"name":"a","corners":[[1,2]],"laser_px":[0,0],"range_mm":0}]}"#,
    ]
    .iter()
    .enumerate()
    {
        put("observations", &format!("edge{i}.json"), s.as_bytes());
    }
    // observations_sim: byte programs (4 bytes an operation)
    for (i, prog) in [
        vec![],
        vec![0, 1, 2, 3],
        vec![2, 5, 7, 9, 9, 3, 1, 0],
        vec![6, 0, 0, 0, 7, 4, 0, 0, 11, 0, 1, 0],
        vec![10, 2, 200, 7, 10, 3, 20, 8, 11, 1, 0, 0],
    ]
    .into_iter()
    .enumerate()
    {
        put("observations_sim", &format!("prog{i}"), &prog);
    }
    // result: real results of the valid sets (laser visible / invisible), and a Brown one
    for (i, (seed, inv, brown)) in [(1, false, false), (3, true, false), (5, false, true)]
        .into_iter()
        .enumerate()
    {
        let o = small_obs(8, seed, inv);
        let mut opts = Options::default();
        if brown {
            opts.model.kind = lrfcal::camera::ModelKind::Brown;
        }
        let cal = lrfcal::calibrate(&o, &opts).expect("calibrate");
        let s = serde_json::to_string(&cal).unwrap();
        put("result", &format!("result{i}.json"), s.as_bytes());
    }
    // dataset_text: first byte 0 = board.toml, 1 = ranges.csv
    let texts: [(u8, &str, &str); 9] = [
        (0, "board0", "cols = 10\nrows = 7\nsquare_mm = 15.0\n"),
        (
            0,
            "board1",
            "\u{feff}# comment\r\ncols = 8\r\nrows = 6\r\nsquare_mm = 38.7\r\n",
        ),
        (
            0,
            "board2",
            "cols = 8\nrows = 6\nsquare_mm = 30\nscan_unit = \"m\"\n",
        ),
        (0, "board3", "cols = -1\nrows = 6.5\nsquare_mm = \"x\"\n"),
        (
            1,
            "ranges0",
            "image,range_mm\n0001.png,1234.5\n0002.png,\n0003.png,987\n",
        ),
        (
            1,
            "ranges1",
            "\u{feff}image,range_mm\r\n0001.png,1000\r\n0001.png,1001\r\n",
        ),
        (
            1,
            "ranges2",
            "image,range_mm\na.jpg,nan\nb.jpg,-3\nc.jpg,1e400\n",
        ),
        (1, "ranges3", "image;range_mm\na.png;12\n"),
        (1, "ranges4", "range_mm,image\n12,a.png\n"),
    ];
    for (sel, name, t) in texts {
        let mut b = vec![sel];
        b.extend_from_slice(t.as_bytes());
        put("dataset_text", name, &b);
    }
    // scan: first byte 0 csv, 1 xyz, 2 pcd, 3 ply
    let pts: Vec<[f64; 3]> = (0..12)
        .map(|i| [i as f64 * 10.0, 500.0 - i as f64, (i % 3) as f64 * 7.5])
        .collect();
    let pts2: Vec<[f64; 3]> = pts.iter().map(|p| [p[0], p[1], 0.0]).collect();
    let mut scans: Vec<(u8, String, Vec<u8>)> = vec![
        (0, "csv2d".into(), io::write_csv_2d(&pts2, false)),
        (0, "csvpolar".into(), io::write_csv_2d(&pts2, true)),
        (0, "csv3d".into(), io::write_csv_3d(&pts)),
        (1, "xyz".into(), io::write_xyz(&pts)),
    ];
    for (b, d) in [(false, false), (true, false), (true, true)] {
        scans.push((2, format!("pcd_{b}_{d}"), io::write_pcd(&pts, b, d)));
        scans.push((3, format!("ply_{b}_{d}"), io::write_ply(&pts, b, d)));
    }
    scans.push((
        0,
        "csv_m".into(),
        b"x_m,y_m\n0.1,2.0\nnan,1\n0,0\n".to_vec(),
    ));
    for (sel, name, bytes) in scans {
        let mut b = vec![sel];
        b.extend_from_slice(&bytes);
        put("scan", &name, &b);
    }
    // detect: raw grey programs and small encoded images of a rendered-like checkerboard
    let (w, h, sq) = (48u32, 40u32, 8u32);
    let board = image::RgbImage::from_fn(w, h, |x, y| {
        let inside = (4..44).contains(&x) && (4..36).contains(&y);
        let black = inside && (((x - 4) / sq + (y - 4) / sq) % 2 == 0);
        let g = if black { 20 } else { 230 };
        image::Rgb([g, g, g])
    });
    let mut png = std::io::Cursor::new(Vec::new());
    board.write_to(&mut png, image::ImageFormat::Png).unwrap();
    put("detect", "board.png", png.get_ref());
    let mut jpg = std::io::Cursor::new(Vec::new());
    board.write_to(&mut jpg, image::ImageFormat::Jpeg).unwrap();
    put("detect", "board.jpg", jpg.get_ref());
    let n = png.get_ref().len();
    put("detect", "truncated.png", &png.get_ref()[..n / 2]);
    let mut raw = vec![(w - 16) as u8, (h - 16) as u8, 1u8];
    raw.extend(board.pixels().map(|p| p[0]));
    put("detect", "raw_board", &raw);
    put("detect", "raw_flat", &[10, 10, 0, 128]);
    put("detect", "raw_stripes", &[64, 64, 0x41, 0, 255, 0, 255]);
}
