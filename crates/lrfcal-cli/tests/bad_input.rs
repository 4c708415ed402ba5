//! The bad-input catalogue (project issue #7): every input lrfcal reads, given wrong.
//!
//! Each case writes its files into a fresh temporary folder, runs the built `lrfcal` binary there
//! (or, for inputs the CLI does not read yet, the library function the CLI will call) and asserts:
//! the exit code, that the message names the file / line / view / flag, that nothing panicked, and
//! that a failed run leaves no output or temporary file behind.
//!
//! `docs/bad-input.md` is generated from these cases: `LRFCAL_WRITE_CATALOGUE=1 cargo test
//! --release -p lrfcal-cli --test bad_input` rewrites it; without the variable the test fails when
//! the committed table differs from what the cases produce, so the table cannot drift.

use lrfcal::sim::{Noise, Rig};
use serde_json::{json, Value};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

/// How a case is run.
enum Run {
    /// `lrfcal ARGS...` in the case folder.
    Cli(Vec<String>),
    /// A library entry point (label, call): `Ok(warnings)` or `Err(message)`.
    Lib(&'static str, fn(&Path) -> Result<Vec<String>, String>),
}

struct Case {
    input: &'static str,
    what: &'static str,
    files: Vec<(String, Vec<u8>)>,
    run: Run,
    /// CLI exit code; for library cases 0 = Ok (with warnings), 1 = Err.
    code: i32,
    /// Substrings the message (stderr + stdout, or the error / warnings) must contain.
    needles: Vec<&'static str>,
    /// Files a successful run may create.
    outputs: Vec<&'static str>,
}

fn cli(args: &[&str]) -> Run {
    Run::Cli(args.iter().map(|s| s.to_string()).collect())
}

fn file(name: &str, bytes: impl Into<Vec<u8>>) -> (String, Vec<u8>) {
    (name.to_string(), bytes.into())
}

fn obs12() -> lrfcal::Observations {
    Rig::table2()
        .simulate(12, Noise::new(0.3, 0.3, 1.0), 1, false)
        .expect("simulate")
        .0
}

fn obs_value() -> Value {
    serde_json::to_value(obs12()).expect("json")
}

fn obs_with(f: impl FnOnce(&mut Value)) -> Vec<u8> {
    let mut v = obs_value();
    f(&mut v);
    serde_json::to_vec(&v).expect("json")
}

fn result_value() -> Value {
    let cal = lrfcal::calibrate(&obs12(), &lrfcal::Options::default()).expect("calibrate");
    serde_json::to_value(cal).expect("json")
}

fn result_with(f: impl FnOnce(&mut Value)) -> Vec<u8> {
    let mut v = result_value();
    f(&mut v);
    serde_json::to_vec(&v).expect("json")
}

fn png(w: u32, h: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        let g = if ((x / 8) + (y / 8)) % 2 == 0 {
            30
        } else {
            220
        };
        image::Rgb([g, g, g])
    });
    let mut c = std::io::Cursor::new(Vec::new());
    img.write_to(&mut c, image::ImageFormat::Png).expect("png");
    c.into_inner()
}

fn png16(w: u32, h: u32) -> Vec<u8> {
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(w, h, |x, _| {
        image::Luma([(x * 1000) as u16])
    });
    let mut c = std::io::Cursor::new(Vec::new());
    image::DynamicImage::ImageLuma16(img)
        .write_to(&mut c, image::ImageFormat::Png)
        .expect("png16");
    c.into_inner()
}

fn jpeg(w: u32, h: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        let g = if ((x / 8) + (y / 8)) % 2 == 0 {
            30
        } else {
            220
        };
        image::Rgb([g, g, g])
    });
    let mut c = std::io::Cursor::new(Vec::new());
    img.write_to(&mut c, image::ImageFormat::Jpeg)
        .expect("jpeg");
    c.into_inner()
}

/// A minimal palette (colour type 3) PNG written by hand: the `image` encoder writes none.
fn png_palette(w: u32, h: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut c = kind.to_vec();
        c.extend_from_slice(data);
        out.extend_from_slice(&c);
        out.extend_from_slice(&crc32(&c).to_be_bytes());
    }
    fn crc32(b: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &x in b {
            c ^= x as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    fn adler(b: &[u8]) -> u32 {
        let (mut a, mut s) = (1u32, 0u32);
        for &x in b {
            a = (a + x as u32) % 65521;
            s = (s + a) % 65521;
        }
        (s << 16) | a
    }
    let mut raw = Vec::new();
    for y in 0..h {
        raw.push(0u8);
        for x in 0..w {
            raw.push((((x / 8) + (y / 8)) % 2) as u8);
        }
    }
    // zlib stream with stored (uncompressed) deflate blocks
    let mut z = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65535).collect();
    for (i, b) in blocks.iter().enumerate() {
        z.push(u8::from(i + 1 == blocks.len()));
        z.extend_from_slice(&(b.len() as u16).to_le_bytes());
        z.extend_from_slice(&(!(b.len() as u16)).to_le_bytes());
        z.extend_from_slice(b);
    }
    z.extend_from_slice(&adler(&raw).to_be_bytes());
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 3, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"PLTE", &[20, 20, 20, 230, 230, 230]);
    chunk(&mut out, b"IDAT", &z);
    chunk(&mut out, b"IEND", &[]);
    out
}

/// A PNG whose header claims `w x h` (valid IHDR CRC) with a tiny body.
fn png_huge_header(w: u32, h: u32) -> Vec<u8> {
    let mut p = png(16, 16);
    // IHDR data starts at byte 16: width, height; fix the CRC (bytes 29..33)
    p[16..20].copy_from_slice(&w.to_be_bytes());
    p[20..24].copy_from_slice(&h.to_be_bytes());
    let mut c = 0xffff_ffffu32;
    for &x in &p[12..29] {
        c ^= x as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    p[29..33].copy_from_slice(&(!c).to_be_bytes());
    p
}

const BOARD: &str = "cols = 4\nrows = 3\nsquare_mm = 10.0\n";
const RANGES: &str = "image,range_mm\n0001.png,1000\n0002.png,1100\n";

fn dataset(board: &str, ranges: &str, images: Vec<(&str, Vec<u8>)>) -> Vec<(String, Vec<u8>)> {
    let mut f = vec![file("ds/board.toml", board), file("ds/ranges.csv", ranges)];
    for (n, b) in images {
        f.push(file(&format!("ds/images/{n}"), b));
    }
    f
}

fn two_pngs() -> Vec<(&'static str, Vec<u8>)> {
    vec![("0001.png", png(64, 48)), ("0002.png", png(64, 48))]
}

fn open_dataset(dir: &Path) -> Result<Vec<String>, String> {
    let ds = lrfcal::io::Dataset::open(dir.join("ds")).map_err(|e| e.to_string())?;
    Ok(ds
        .warnings
        .iter()
        .map(|w| format!("{}: {}", w.file.display(), w.message))
        .collect())
}

/// Open the dataset and decode every image (what detection does first).
fn decode_dataset(dir: &Path) -> Result<Vec<String>, String> {
    let ds = lrfcal::io::Dataset::open(dir.join("ds")).map_err(|e| e.to_string())?;
    for im in &ds.images {
        lrfcal::io::load_image(&im.path).map_err(|e| e.to_string())?;
    }
    Ok(ds
        .warnings
        .iter()
        .map(|w| format!("{}: {}", w.file.display(), w.message))
        .collect())
}

fn read_scan_file(dir: &Path) -> Result<Vec<String>, String> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir.join("scans"))
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    names.sort();
    let mut notes = vec![];
    for p in names {
        let s = lrfcal::lrf::io::read_scan(&p).map_err(|e| e.to_string())?;
        notes.push(format!("{}: {} points", p.display(), s.points.len()));
    }
    Ok(notes)
}

fn ranges_in_metres(dir: &Path) -> Result<Vec<String>, String> {
    let text = std::fs::read_to_string(dir.join("obs.json")).map_err(|e| e.to_string())?;
    let obs: lrfcal::Observations = serde_json::from_str(&text).map_err(|e| e.to_string())?;
    Ok(
        lrfcal::checks::range_unit(&obs, &lrfcal::Options::default())
            .into_iter()
            .collect(),
    )
}

fn cases() -> Vec<Case> {
    let obs = || serde_json::to_vec(&obs12()).expect("json");
    let res = || serde_json::to_vec(&result_value()).expect("json");
    let calib = |extra: &[&'static str]| {
        let mut a = vec!["calibrate", "--observations", "obs.json", "-o", "out.json"];
        a.extend_from_slice(extra);
        cli(&a)
    };
    let c = |input, what, files, run, code, needles: &[&'static str]| Case {
        input,
        what,
        files,
        run,
        code,
        needles: needles.to_vec(),
        outputs: vec![],
    };
    let mut v = vec![
        // ---------------------------------------------------------------- command-line values
        c(
            "command line",
            "negative --range-sigma",
            vec![file("obs.json", obs())],
            calib(&["--range-sigma=-1"]),
            1,
            &["--range-sigma", "positive"],
        ),
        c(
            "command line",
            "negative --range-sigma as a separate word",
            vec![file("obs.json", obs())],
            calib(&["--range-sigma", "-1"]),
            1,
            &["--range-sigma", "positive"],
        ),
        c(
            "command line",
            "negative render blur (simulate --render --blur -1)",
            vec![],
            cli(&["simulate", "--render", "--blur", "-1", "-o", "ds"]),
            1,
            &["--blur", "non-negative"],
        ),
        c(
            "command line",
            "zero --gamma",
            vec![file("obs.json", obs())],
            calib(&["--gamma", "0"]),
            1,
            &["--gamma"],
        ),
        c(
            "command line",
            "NaN --huber",
            vec![file("obs.json", obs())],
            calib(&["--huber", "nan"]),
            1,
            &["--huber"],
        ),
        c(
            "command line",
            "unknown --model",
            vec![file("obs.json", obs())],
            calib(&["--model", "fisheye"]),
            2,
            &["--model", "fisheye"],
        ),
        c(
            "command line",
            "--range-sigma not a number",
            vec![file("obs.json", obs())],
            calib(&["--range-sigma", "one"]),
            2,
            &["--range-sigma"],
        ),
        c(
            "command line",
            "neither a dataset nor --observations",
            vec![],
            cli(&["calibrate"]),
            1,
            &["DATASET", "--observations"],
        ),
        c(
            "command line",
            "simulate --views 0",
            vec![],
            cli(&["simulate", "--views", "0", "-o", "sim"]),
            1,
            &["--views 0"],
        ),
        c(
            "command line",
            "simulate negative --corner-noise",
            vec![],
            cli(&["simulate", "--corner-noise=-0.5", "-o", "sim"]),
            1,
            &["--corner-noise", "non-negative"],
        ),
        c(
            "command line",
            "unknown --format of export",
            vec![file("res.json", res())],
            cli(&["export", "res.json", "--format", "matlab"]),
            2,
            &["--format", "matlab"],
        ),
        c(
            "command line",
            "project --pixel with three numbers",
            vec![file("res.json", res())],
            cli(&["project", "--calib", "res.json", "--pixel", "1,2,3"]),
            2,
            &["--pixel", "U,V"],
        ),
        c(
            "command line",
            "project --range nan",
            vec![file("res.json", res())],
            cli(&["project", "--calib", "res.json", "--range", "nan"]),
            1,
            &["range NaN"],
        ),
        c(
            "command line",
            "project with nothing to do",
            vec![file("res.json", res())],
            cli(&["project", "--calib", "res.json"]),
            1,
            &["--range", "--pixel"],
        ),
        c(
            "command line",
            "output path is an existing folder",
            vec![file("obs.json", obs()), file("out.json/keep", "x")],
            calib(&[]),
            1,
            &["out.json"],
        ),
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
    v.extend([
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
        // ---------------------------------------------------------------- dataset folder
        c(
            "dataset folder",
            "not a folder",
            vec![],
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ds", "not found", "dataset folder"],
        ),
        c(
            "board.toml",
            "missing",
            vec![
                file("ds/ranges.csv", RANGES),
                file("ds/images/0001.png", png(64, 48)),
            ],
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml", "not found", "cols = 10"],
        ),
        c(
            "board.toml",
            "wrong type (cols = \"ten\")",
            dataset(
                "cols = \"ten\"\nrows = 3\nsquare_mm = 10\n",
                RANGES,
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml", "line 1"],
        ),
        c(
            "board.toml",
            "zero square size",
            dataset("cols = 4\nrows = 3\nsquare_mm = 0\n", RANGES, two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml", "square_mm"],
        ),
        c(
            "board.toml",
            "square_mm = nan",
            dataset("cols = 4\nrows = 3\nsquare_mm = nan\n", RANGES, two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml", "square_mm"],
        ),
        c(
            "board.toml",
            "empty file",
            dataset("", RANGES, two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml"],
        ),
        c(
            "ranges.csv",
            "missing",
            vec![
                file("ds/board.toml", BOARD),
                file("ds/images/0001.png", png(64, 48)),
            ],
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "not found", "image,range_mm"],
        ),
        c(
            "ranges.csv",
            "BOM and CRLF (accepted)",
            dataset(
                BOARD,
                "\u{feff}image,range_mm\r\n0001.png,1000\r\n0002.png,1100\r\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            0,
            &[],
        ),
        c(
            "ranges.csv",
            "duplicate image name",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,1000\n0002.png,1100\n0001.png,1200\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "line 4", "0001.png", "line 2"],
        ),
        c(
            "ranges.csv",
            "range NaN",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,nan\n0002.png,1100\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "line 2"],
        ),
        c(
            "ranges.csv",
            "negative range",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,-1000\n0002.png,1100\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "line 2"],
        ),
        c(
            "ranges.csv",
            "wrong header",
            dataset(BOARD, "file;range\n0001.png;1000\n", two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "line 1"],
        ),
        c(
            "ranges.csv",
            "listed image missing (a warning)",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,1000\n0002.png,1100\n0003.png,1200\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            0,
            &["ranges.csv", "line 4", "0003.png"],
        ),
        c(
            "images",
            "extra image not listed (a warning)",
            dataset(
                BOARD,
                RANGES,
                vec![
                    ("0001.png", png(64, 48)),
                    ("0002.png", png(64, 48)),
                    ("0009.png", png(64, 48)),
                ],
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            0,
            &["0009.png", "not listed"],
        ),
        c(
            "images",
            "no image listed",
            dataset(BOARD, "image,range_mm\n", two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ds", "no usable views"],
        ),
        c(
            "images",
            "different image sizes",
            dataset(
                BOARD,
                RANGES,
                vec![("0001.png", png(64, 48)), ("0002.png", png(48, 64))],
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["0002.png", "48x64", "64x48"],
        ),
        c(
            "images",
            "truncated PNG",
            dataset(
                BOARD,
                RANGES,
                vec![
                    ("0001.png", png(64, 48)),
                    ("0002.png", {
                        let p = png(64, 48);
                        p[..p.len() * 2 / 3].to_vec()
                    }),
                ],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            1,
            &["0002.png", "truncated or corrupt"],
        ),
        c(
            "images",
            "truncated JPEG",
            dataset(
                BOARD,
                "image,range_mm\n0001.jpg,1000\n",
                vec![("0001.jpg", {
                    let p = jpeg(64, 48);
                    p[..p.len() / 2].to_vec()
                })],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            1,
            &["0001.jpg"],
        ),
        c(
            "images",
            "not an image (text named .png)",
            dataset(
                BOARD,
                RANGES,
                vec![("0001.png", png(64, 48)), ("0002.png", b"hello".to_vec())],
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["0002.png"],
        ),
        c(
            "images",
            "16-bit PNG (accepted, converted)",
            dataset(
                BOARD,
                RANGES,
                vec![("0001.png", png16(64, 48)), ("0002.png", png16(64, 48))],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            0,
            &[],
        ),
        c(
            "images",
            "palette PNG (accepted, converted)",
            dataset(
                BOARD,
                RANGES,
                vec![
                    ("0001.png", png_palette(64, 48)),
                    ("0002.png", png_palette(64, 48)),
                ],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            0,
            &[],
        ),
        c(
            "images",
            "huge dimensions in the header (100000x100000), refused before allocating",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,1000\n",
                vec![("0001.png", png_huge_header(100_000, 100_000))],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            1,
            &["0001.png", "limit"],
        ),
        // ---------------------------------------------------------------- scan files
        c(
            "scan file",
            "empty .xyz (read as 0 points; the calibration then names the view)",
            vec![file("scans/0001.xyz", "")],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            0,
            &["0001.xyz", "0 points"],
        ),
        c(
            "scan file",
            "text in a number (.csv)",
            vec![file("scans/0001.csv", "x,y\n1,2\n3,abc\n")],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            1,
            &["0001.csv", "line 3"],
        ),
        c(
            "scan file",
            "binary PCD shorter than its header says",
            vec![file("scans/0001.pcd", {
                let mut p = lrfcal::lrf::io::write_pcd(&[[1.0, 2.0, 3.0]; 10], true, false);
                p.truncate(p.len() - 20);
                p
            })],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            1,
            &["0001.pcd"],
        ),
        c(
            "scan file",
            "PLY without a vertex element",
            vec![file(
                "scans/0001.ply",
                "ply\nformat ascii 1.0\nelement face 0\nend_header\n",
            )],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            1,
            &["0001.ply"],
        ),
        c(
            "scan file",
            "unknown extension",
            vec![file("scans/0001.las", "1 2 3\n")],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            1,
            &["0001.las"],
        ),
        // ---------------------------------------------------------------- calibrate --lrf 2d|3d
        c("command line", "calibrate --lrf 3d: negative --scan-sigma", vec![file("obs.json", obs())],
          cli(&["calibrate", "--lrf", "3d", "--observations", "obs.json", "--scan-sigma=-2", "-o", "out.json"]), 1, &["--scan-sigma -2"]),
        c("command line", "calibrate --lrf 3d: --region-box with 3 numbers", vec![file("obs.json", obs())],
          cli(&["calibrate", "--lrf", "3d", "--observations", "obs.json", "--region-box", "1,2,3", "-o", "out.json"]), 2, &["--region-box"]),
        c("command line", "deprecated `lrf calibrate` (note naming the new spelling) with --lrf 1d", vec![file("obs.json", obs())],
          cli(&["lrf", "calibrate", "--observations", "obs.json", "--lrf", "1d", "-o", "out.json"]), 1, &["deprecated", "lrfcal calibrate --lrf 2d|3d", "--lrf 1d", "lrfcal calibrate` (single-beam"]),
        c("dataset folder", "calibrate --lrf 3d: dataset without board.toml", vec![file("ds/images/0001.png", png(64, 48))],
          cli(&["calibrate", "--lrf", "3d", "ds", "-o", "out.json"]), 1, &["board.toml"]),
        c("scan file", "calibrate: truncated binary PCD beside the observations (the reader's error, naming the file, comes before the calibration's)",
          vec![file("obs.json", obs()), file("scans/0001.pcd", {
              let mut p = lrfcal::lrf::io::write_pcd(&[[1.0, 2.0, 3.0]; 10], true, false);
              p.truncate(p.len() - 20);
              p
          })],
          cli(&["calibrate", "--observations", "obs.json", "-o", "out.json"]), 3, &["scans/0001.pcd", "truncated", "no view has scan points"]),
        // ---------------------------------------------------------------- units
        Case { outputs: vec!["out.json"], ..c(
            "observation JSON",
            "ranges in metres given as mm (a warning from the fitted residuals)",
            vec![file("obs.json", {
                let mut o = obs12();
                for v in &mut o.views {
                    v.range_mm = v.range_mm.map(|r| r / 1000.0);
                }
                serde_json::to_vec(&o).expect("json")
            })],
            calib(&[]),
            0,
            &["look like metres", "multiply them by 1000"],
        ) },
        // ---------------------------------------------------------------- undetermined (issue 13)
        c(
            "observation JSON",
            "all 12 views identical: the focal length is not determined (exit 3, no result file)",
            vec![file("obs.json", {
                let mut o = obs12();
                let first = o.views[0].clone();
                for (k, v) in o.views.iter_mut().enumerate() {
                    *v = lrfcal::obs::View { name: format!("{:04}", k + 1), ..first.clone() };
                }
                serde_json::to_vec(&o).expect("json")
            })],
            calib(&[]),
            3,
            &["not determined", "fx"],
        ),
        c(
            "observation JSON",
            "no range in any view (1-D laser): the beam is not determined (exit 3, no result file)",
            vec![file("obs.json", {
                let mut o = obs12();
                for v in &mut o.views {
                    v.range_mm = None;
                }
                serde_json::to_vec(&o).expect("json")
            })],
            calib(&[]),
            3,
            &["not determined", "laser beam", "--camera-only"],
        ),
        Case { outputs: vec!["out.json"], ..c(
            "observation JSON",
            "no range in any view with --camera-only: a camera calibration on purpose",
            vec![file("obs.json", {
                let mut o = obs12();
                for v in &mut o.views {
                    v.range_mm = None;
                }
                serde_json::to_vec(&o).expect("json")
            })],
            calib(&["--camera-only"]),
            0,
            &["camera-only"],
        ) },
        c(
            "observation JSON",
            "ranges in mm (control: no unit warning)",
            vec![file("obs.json", obs())],
            Run::Lib("lrfcal::checks::range_unit(obs.json)", ranges_in_metres),
            0,
            &[],
        ),
    ]);
    v
}

fn snapshot(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        if let Ok(rd) = std::fs::read_dir(&d) {
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p.clone());
                }
                out.insert(p.strip_prefix(dir).map(Path::to_path_buf).unwrap_or(p));
            }
        }
    }
    out
}

struct Row {
    input: &'static str,
    what: &'static str,
    command: String,
    message: String,
    code: String,
}

fn one_line(s: &str) -> String {
    let s = s
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" / ");
    let s = s.replace('|', "\\|");
    if s.chars().count() > 400 {
        format!("{}...", s.chars().take(400).collect::<String>())
    } else {
        s
    }
}

fn run_case(i: usize, case: &Case, failures: &mut Vec<String>) -> Row {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    for (name, bytes) in &case.files {
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().expect("parent")).expect("mkdir");
        std::fs::write(&p, bytes).expect("write");
    }
    let before = snapshot(dir);
    let (code, message, command) = match &case.run {
        Run::Cli(args) => {
            let out = Command::new(env!("CARGO_BIN_EXE_lrfcal"))
                .args(args)
                .current_dir(dir)
                .output()
                .expect("run lrfcal");
            let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
            let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
            let code = out.status.code().unwrap_or(-1);
            // the table shows stderr, and the warnings of a successful run
            let msg = if code == 0 {
                // the warnings of the summary ("warnings" then "  - ..." lines) and stderr
                let mut w: Vec<&str> = stdout
                    .lines()
                    .skip_while(|l| l.trim() != "warnings")
                    .skip(1)
                    .take_while(|l| l.starts_with("  - "))
                    .collect();
                w.extend(stderr.lines());
                w.join("\n")
            } else {
                stderr.clone()
            };
            if stderr.contains("panicked") || stdout.contains("panicked") {
                failures.push(format!("case {i} ({}): panicked: {stderr}", case.what));
            }
            let full = format!("{stderr}\n{stdout}");
            for n in &case.needles {
                if !full.contains(n) {
                    failures.push(format!(
                        "case {i} ({}): output lacks {n:?}: {full}",
                        case.what
                    ));
                }
            }
            (code, msg, format!("`lrfcal {}`", args.join(" ")))
        }
        Run::Lib(label, f) => {
            let r = std::panic::catch_unwind(|| f(dir));
            let (code, msg) = match r {
                Ok(Ok(w)) => (0, w.join("\n")),
                Ok(Err(e)) => (1, e),
                Err(_) => {
                    failures.push(format!("case {i} ({}): panicked", case.what));
                    (-1, "panicked".into())
                }
            };
            // paths in library messages are absolute: show them relative to the case folder
            let prefix = format!("{}/", dir.display());
            let msg = msg.replace(&prefix, "");
            for n in &case.needles {
                if !msg.contains(n) {
                    failures.push(format!(
                        "case {i} ({}): message lacks {n:?}: {msg}",
                        case.what
                    ));
                }
            }
            if case.needles.is_empty() && !msg.is_empty() {
                failures.push(format!(
                    "case {i} ({}): expected no warning: {msg}",
                    case.what
                ));
            }
            (code, msg, format!("`{label}`"))
        }
    };
    if code != case.code {
        failures.push(format!(
            "case {i} ({}): exit {code}, expected {}: {message}",
            case.what, case.code
        ));
    }
    let after = snapshot(dir);
    let created: Vec<_> = after
        .difference(&before)
        .filter(|p| !case.outputs.iter().any(|o| Path::new(o) == p.as_path()))
        .collect();
    if !created.is_empty() {
        failures.push(format!(
            "case {i} ({}): left files behind: {created:?}",
            case.what
        ));
    }
    let code = match (&case.run, code) {
        (Run::Cli(_), c) => c.to_string(),
        (Run::Lib(..), 0) => "Ok".into(),
        (Run::Lib(..), _) => "Err".into(),
    };
    Row {
        input: case.input,
        what: case.what,
        command,
        message: one_line(&message),
        code,
    }
}

fn catalogue(rows: &[Row]) -> String {
    let mut s = String::from(
        "# Bad-input catalogue\n\n\
         Generated by `crates/lrfcal-cli/tests/bad_input.rs` (do not edit by hand): \
         `LRFCAL_WRITE_CATALOGUE=1 cargo test --release -p lrfcal-cli --test bad_input`. \
         The test runs every case in CI and fails when this table no longer matches \
         (numbers aside: columns and fitted values may move).\n\n\
         Each case runs in a fresh folder; paths are relative to it. For every case the test \
         asserts the exit code, that the message names the file / line / view / flag, that \
         nothing panicked and that no output or temporary file is left behind after a failure.\n\n\
         Exit codes of `lrfcal`: **0** success (warnings are printed), **1** bad input (a file \
         or a value, including observations the library refuses: image or board size, a view's \
         corner count), **2** usage (unknown flag, value that does not parse: clap), **3** \
         calibration failed (too few usable views, degenerate geometry, numerical or laser \
         failure).\n\n\
         Rows whose command is a library call are inputs the CLI does not read yet (dataset \
         folders, scan files): the call shown is the one the CLI's dataset path uses; **Ok** / \
         **Err** is its result.\n\n\
         | # | input | case | command | message | exit |\n|---|---|---|---|---|---|\n",
    );
    for (i, r) in rows.iter().enumerate() {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            i + 1,
            r.input,
            r.what,
            r.command,
            r.message,
            r.code
        ));
    }
    s
}

fn digits_blanked(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut in_digits = false;
    for ch in s.chars() {
        if ch.is_ascii_digit() {
            if !in_digits {
                out.push('#');
            }
            in_digits = true;
        } else {
            in_digits = false;
            out.push(ch);
        }
    }
    out
}

#[test]
fn bad_input_catalogue() {
    let cases = cases();
    assert!(cases.len() >= 30, "the catalogue needs at least 30 cases");
    let mut failures = Vec::new();
    let rows: Vec<Row> = cases
        .iter()
        .enumerate()
        .map(|(i, c)| run_case(i + 1, c, &mut failures))
        .collect();
    let table = catalogue(&rows);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/bad-input.md");
    if std::env::var_os("LRFCAL_WRITE_CATALOGUE").is_some() {
        std::fs::create_dir_all(path.parent().expect("docs")).expect("mkdir docs");
        std::fs::write(&path, &table).expect("write docs/bad-input.md");
    } else {
        match std::fs::read_to_string(&path) {
            // numbers (columns, fitted values) may move with the simulator or the solver: the
            // table is compared with every digit run replaced, the rest must match exactly
            Ok(old) if digits_blanked(&old) == digits_blanked(&table) => {}
            Ok(_) => failures.push(
                "docs/bad-input.md is out of date: regenerate it with LRFCAL_WRITE_CATALOGUE=1 \
                 cargo test --release -p lrfcal-cli --test bad_input"
                    .into(),
            ),
            Err(e) => failures.push(format!("docs/bad-input.md: {e}")),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// Found by the `scan` fuzz target (fuzz/crashes/scan/, first byte = the target's format
/// selector): `parse_pcd` panics on a header with `COUNT 0` for a coordinate field (it slices past
/// the record in lrf/io.rs `Scalar::read`) and on a huge `COUNT` (`size * count` overflows: a
/// panic with overflow checks, a wrong record length without). The fix belongs to the lrf
/// branch: reject `COUNT 0` for x, y, z and use checked arithmetic for the record length, with
/// errors naming the file and the field.
#[test]
fn pcd_header_crashes_found_by_fuzzing_are_errors() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let cases: [(&str, &[u8]); 2] = [
        (
            "count-zero",
            include_bytes!("../../../fuzz/crashes/scan/pcd-count-zero"),
        ),
        (
            "count-overflow",
            include_bytes!("../../../fuzz/crashes/scan/pcd-count-overflow"),
        ),
    ];
    for (name, bytes) in cases {
        let p = tmp.path().join(format!("{name}.pcd"));
        std::fs::write(&p, &bytes[1..]).expect("write");
        match std::panic::catch_unwind(|| lrfcal::lrf::io::read_scan(&p)) {
            Ok(Err(e)) => assert!(e.to_string().contains(name), "{e}"),
            Ok(Ok(s)) => panic!("{name}: accepted, {} points", s.points.len()),
            Err(_) => panic!("{name}: parse_pcd panicked"),
        }
    }
}
