//! The bad-input catalogue's case type and the files its cases write.

use lrfcal::sim::{Noise, Rig};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// How a case is run.
pub enum Run {
    /// `lrfcal ARGS...` in the case folder.
    Cli(Vec<String>),
    /// A library entry point (label, call): `Ok(warnings)` or `Err(message)`.
    Lib(&'static str, fn(&Path) -> Result<Vec<String>, String>),
}

pub struct Case {
    pub input: &'static str,
    pub what: &'static str,
    pub files: Vec<(String, Vec<u8>)>,
    pub run: Run,
    /// CLI exit code; for library cases 0 = Ok (with warnings), 1 = Err.
    pub code: i32,
    /// Substrings the message (stderr + stdout, or the error / warnings) must contain.
    pub needles: Vec<&'static str>,
    /// Files a successful run may create.
    pub outputs: Vec<&'static str>,
}

pub fn cli(args: &[&str]) -> Run {
    Run::Cli(args.iter().map(|s| s.to_string()).collect())
}

pub fn file(name: &str, bytes: impl Into<Vec<u8>>) -> (String, Vec<u8>) {
    (name.to_string(), bytes.into())
}

pub fn obs12() -> lrfcal::Observations {
    Rig::table2()
        .simulate(12, Noise::new(0.3, 0.3, 1.0), 1, false)
        .expect("simulate")
        .0
}

pub fn obs_value() -> Value {
    serde_json::to_value(obs12()).expect("json")
}

pub fn obs_with(f: impl FnOnce(&mut Value)) -> Vec<u8> {
    let mut v = obs_value();
    f(&mut v);
    serde_json::to_vec(&v).expect("json")
}

pub fn result_value() -> Value {
    let cal = lrfcal::calibrate(&obs12(), &lrfcal::Options::default()).expect("calibrate");
    serde_json::to_value(cal).expect("json")
}

pub fn result_with(f: impl FnOnce(&mut Value)) -> Vec<u8> {
    let mut v = result_value();
    f(&mut v);
    serde_json::to_vec(&v).expect("json")
}

/// An 8-px checker of `w` x `h` pixels, encoded as `format`.
fn checker(w: u32, h: u32, format: image::ImageFormat) -> Vec<u8> {
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        let g = if ((x / 8) + (y / 8)) % 2 == 0 {
            30
        } else {
            220
        };
        image::Rgb([g, g, g])
    });
    let mut c = std::io::Cursor::new(Vec::new());
    img.write_to(&mut c, format).expect("encode");
    c.into_inner()
}

pub fn png(w: u32, h: u32) -> Vec<u8> {
    checker(w, h, image::ImageFormat::Png)
}

pub fn png16(w: u32, h: u32) -> Vec<u8> {
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(w, h, |x, _| {
        image::Luma([(x * 1000) as u16])
    });
    let mut c = std::io::Cursor::new(Vec::new());
    image::DynamicImage::ImageLuma16(img)
        .write_to(&mut c, image::ImageFormat::Png)
        .expect("png16");
    c.into_inner()
}

pub fn jpeg(w: u32, h: u32) -> Vec<u8> {
    checker(w, h, image::ImageFormat::Jpeg)
}

/// The CRC-32 of a PNG chunk (type and data).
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

/// A minimal palette (colour type 3) PNG written by hand: the `image` encoder writes none.
pub fn png_palette(w: u32, h: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut c = kind.to_vec();
        c.extend_from_slice(data);
        out.extend_from_slice(&c);
        out.extend_from_slice(&crc32(&c).to_be_bytes());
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
pub fn png_huge_header(w: u32, h: u32) -> Vec<u8> {
    let mut p = png(16, 16);
    // IHDR data starts at byte 16: width, height; fix the CRC (bytes 29..33)
    p[16..20].copy_from_slice(&w.to_be_bytes());
    p[20..24].copy_from_slice(&h.to_be_bytes());
    let c = crc32(&p[12..29]);
    p[29..33].copy_from_slice(&c.to_be_bytes());
    p
}

pub const BOARD: &str = "cols = 4\nrows = 3\nsquare_mm = 10.0\n";
pub const RANGES: &str = "image,range_mm\n0001.png,1000\n0002.png,1100\n";

pub fn dataset(board: &str, ranges: &str, images: Vec<(&str, Vec<u8>)>) -> Vec<(String, Vec<u8>)> {
    let mut f = vec![file("ds/board.toml", board), file("ds/ranges.csv", ranges)];
    for (n, b) in images {
        f.push(file(&format!("ds/images/{n}"), b));
    }
    f
}

pub fn two_pngs() -> Vec<(&'static str, Vec<u8>)> {
    vec![("0001.png", png(64, 48)), ("0002.png", png(64, 48))]
}

pub fn open_dataset(dir: &Path) -> Result<Vec<String>, String> {
    let ds = lrfcal::io::Dataset::open(dir.join("ds")).map_err(|e| e.to_string())?;
    Ok(ds
        .warnings
        .iter()
        .map(|w| format!("{}: {}", w.file.display(), w.message))
        .collect())
}

/// Open the dataset and decode every image (what detection does first).
pub fn decode_dataset(dir: &Path) -> Result<Vec<String>, String> {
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

pub fn read_scan_file(dir: &Path) -> Result<Vec<String>, String> {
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

pub fn ranges_in_metres(dir: &Path) -> Result<Vec<String>, String> {
    let text = std::fs::read_to_string(dir.join("obs.json")).map_err(|e| e.to_string())?;
    let obs: lrfcal::Observations = serde_json::from_str(&text).map_err(|e| e.to_string())?;
    Ok(
        lrfcal::checks::range_unit(&obs, &lrfcal::Options::default())
            .into_iter()
            .collect(),
    )
}

/// An observation file of [`obs12`].
pub fn obs() -> Vec<u8> {
    serde_json::to_vec(&obs12()).expect("json")
}

/// A result file of [`result_value`].
pub fn res() -> Vec<u8> {
    serde_json::to_vec(&result_value()).expect("json")
}

/// `lrfcal calibrate --observations obs.json -o out.json EXTRA...`.
pub fn calib(extra: &[&'static str]) -> Run {
    let mut a = vec!["calibrate", "--observations", "obs.json", "-o", "out.json"];
    a.extend_from_slice(extra);
    cli(&a)
}

/// A case that writes no output.
pub fn c(
    input: &'static str,
    what: &'static str,
    files: Vec<(String, Vec<u8>)>,
    run: Run,
    code: i32,
    needles: &[&'static str],
) -> Case {
    Case {
        input,
        what,
        files,
        run,
        code,
        needles: needles.to_vec(),
        outputs: vec![],
    }
}
