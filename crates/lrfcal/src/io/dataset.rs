//! Dataset folder loading (see the module docs of [`crate::io`]).

use super::IoError;
use crate::obs::Board;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One image of a dataset with its range reading.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageEntry {
    /// File name inside `images/` (the view name).
    pub name: String,
    /// Its path.
    pub path: PathBuf,
    /// Range in mm; `None`: no reading.
    pub range_mm: Option<f64>,
}

/// A non-fatal problem found while loading; the view concerned is skipped.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetWarning {
    /// The file concerned.
    pub file: PathBuf,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for DatasetWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.file.display(), self.message)
    }
}

/// A loaded dataset folder: board, images (sorted by name) with ranges, common image size.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// The dataset folder.
    pub root: PathBuf,
    /// The board of board.toml.
    pub board: Board,
    /// The images, sorted by name, with their ranges.
    pub images: Vec<ImageEntry>,
    /// The common image size (px).
    pub image_size: [u32; 2],
    /// What was skipped while loading.
    pub warnings: Vec<DatasetWarning>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoardToml {
    cols: usize,
    rows: usize,
    square_mm: f64,
}

fn strip_bom(s: &str) -> &str {
    s.strip_prefix('\u{feff}').unwrap_or(s)
}

/// Parse `board.toml` text (`path` only names the file in errors).
pub fn parse_board_toml(text: &str, path: &Path) -> Result<Board, IoError> {
    let text = strip_bom(text);
    let b: BoardToml = toml::from_str(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
        IoError::Parse {
            path: path.to_path_buf(),
            line,
            msg: e.message().to_string(),
        }
    })?;
    let bad = |msg: String| IoError::Parse {
        path: path.to_path_buf(),
        line: None,
        msg,
    };
    if b.cols < 2 || b.rows < 2 {
        return Err(bad(format!(
            "cols = {}, rows = {}: both must be >= 2 (they count INNER corners, i.e. squares - 1)",
            b.cols, b.rows
        )));
    }
    if b.cols > 200 || b.rows > 200 {
        return Err(bad(format!(
            "cols = {}, rows = {}: implausibly large board",
            b.cols, b.rows
        )));
    }
    if !(b.square_mm.is_finite() && b.square_mm > 0.0) {
        return Err(bad(format!(
            "square_mm = {}: must be a positive number of millimetres",
            b.square_mm
        )));
    }
    Ok(Board {
        cols: b.cols,
        rows: b.rows,
        square_mm: b.square_mm,
    })
}

/// Parse `ranges.csv` text: header `image,range_mm`, one row per image, empty range = no reading.
/// Returns `(image name, range, line number)` rows.
pub fn parse_ranges_csv(
    text: &str,
    path: &Path,
) -> Result<Vec<(String, Option<f64>, usize)>, IoError> {
    let text = strip_bom(text);
    let err = |line: usize, msg: String| IoError::Parse {
        path: path.to_path_buf(),
        line: Some(line),
        msg,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r').trim()));
    let header = loop {
        match lines.next() {
            Some((_, "")) => continue,
            Some((n, l)) => break (n, l),
            None => {
                return Err(err(
                    1,
                    "empty file; expected the header `image,range_mm`".into(),
                ))
            }
        }
    };
    let cols: Vec<String> = header
        .1
        .split(',')
        .map(|s| s.trim().to_ascii_lowercase())
        .collect();
    if cols.len() != 2 || cols[0] != "image" || cols[1] != "range_mm" {
        return Err(err(
            header.0,
            format!("header is `{}`; expected `image,range_mm`", header.1),
        ));
    }
    let mut out = Vec::new();
    let mut seen = BTreeMap::new();
    for (n, l) in lines {
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != 2 {
            return Err(err(
                n,
                format!(
                    "`{l}`: expected 2 fields `image,range_mm`, found {}",
                    f.len()
                ),
            ));
        }
        let name = f[0].trim_matches('"').to_string();
        if name.is_empty() {
            return Err(err(n, "empty image name".into()));
        }
        let range = if f[1].is_empty() {
            None
        } else {
            let v: f64 = f[1].parse().map_err(|_| {
                err(
                    n,
                    format!(
                        "range `{}` of {name} is not a number (leave it empty for no reading)",
                        f[1]
                    ),
                )
            })?;
            if !v.is_finite() || v < 0.0 {
                return Err(err(
                    n,
                    format!("range {v} of {name}: must be a finite number >= 0 mm"),
                ));
            }
            Some(v)
        };
        if let Some(prev) = seen.insert(name.clone(), n) {
            return Err(err(n, format!("{name} already listed on line {prev}")));
        }
        out.push((name, range, n));
    }
    Ok(out)
}

fn is_image_name(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("png" | "jpg" | "jpeg")
    )
}

/// A decoded image as the detector takes it ([`crate::detect::detect_pixels`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Pixels {
    /// One byte a pixel: a gray file, or a colour JPEG decoded to its luminance only.
    Gray(image::GrayImage),
    /// RGB8.
    Rgb(image::RgbImage),
}

impl Pixels {
    /// Width in pixels.
    pub fn width(&self) -> u32 {
        match self {
            Pixels::Gray(g) => g.width(),
            Pixels::Rgb(c) => c.width(),
        }
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        match self {
            Pixels::Gray(g) => g.height(),
            Pixels::Rgb(c) => c.height(),
        }
    }

    /// As RGB8 (a gray image copied to the three channels, as [`load_image`] gives it).
    pub fn into_rgb(self) -> image::RgbImage {
        match self {
            Pixels::Rgb(c) => c,
            Pixels::Gray(g) => gray_to_rgb(g),
        }
    }
}

/// Gray to RGB8 by copying (`into_rgb8` goes through image 0.25's colour-space cast, float and
/// rounded per sample: 2 ms of a 640x480 view's 3.2 ms decode; the copy gives the same bytes).
fn gray_to_rgb(g: image::GrayImage) -> image::RgbImage {
    let (w, h) = g.dimensions();
    let raw = g.into_raw();
    let mut rgb = vec![0u8; 3 * raw.len()];
    for (o, &v) in rgb.chunks_exact_mut(3).zip(&raw) {
        o.fill(v);
    }
    image::ImageBuffer::from_raw(w, h, rgb).unwrap_or_else(|| image::RgbImage::new(w, h))
}

/// Decode an image file (PNG or JPEG) for the detector; errors name the file.
///
/// Gray files stay gray ([`Pixels::Gray`]: no RGB copy, no gray test on it). With `colour` false
/// (no laser spot looked for and no overlay drawn: only the luminance is used), a YCbCr JPEG is
/// decoded to its luminance channel Y alone: zune-jpeg skips the dequantisation and IDCT of the
/// chroma blocks (their Huffman codes are still read), the chroma upsampling and the colour
/// conversion. JFIF's Y is BT.601 luma, the `0.299 R + 0.587 G + 0.114 B` the detector computes
/// from RGB (up to the rounding of the RGB conversion). Everything else is decoded as RGB8, as
/// [`load_image`] does.
pub fn load_pixels(path: &Path, colour: bool) -> Result<Pixels, IoError> {
    use std::io::Read;
    let reader = image::ImageReader::open(path)
        .map_err(|e| IoError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| IoError::io(path, e))?;
    let bad = |e: image::ImageError| IoError::Image {
        path: path.to_path_buf(),
        msg: format!("{e} (truncated or corrupt file?)"),
    };
    let img = if !colour && reader.format() == Some(image::ImageFormat::Jpeg) {
        let mut bytes = Vec::new();
        reader
            .into_inner()
            .read_to_end(&mut bytes)
            .map_err(|e| IoError::io(path, e))?;
        if let Some(g) = jpeg_luma(&bytes) {
            return Ok(Pixels::Gray(g));
        }
        // not YCbCr / gray, or not decodable that way: image's decoder (and its error message)
        image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg).map_err(bad)?
    } else {
        reader.decode().map_err(bad)?
    };
    Ok(match img {
        image::DynamicImage::ImageLuma8(g) => Pixels::Gray(g),
        other => Pixels::Rgb(other.into_rgb8()),
    })
}

/// The luminance (Y) of a YCbCr or gray JPEG, `None` for other colour spaces (RGB, CMYK, YCCK)
/// or when zune-jpeg refuses the file. The decoder options are image 0.25's for JPEG (not
/// strict, no size limit), so a file decodes to the same Y here as inside image's RGB decode.
fn jpeg_luma(bytes: &[u8]) -> Option<image::GrayImage> {
    use zune_core::{bytestream::ZCursor, colorspace::ColorSpace, options::DecoderOptions};
    let opts = DecoderOptions::default()
        .set_strict_mode(false)
        .set_max_width(usize::MAX)
        .set_max_height(usize::MAX);
    let mut d = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), opts);
    d.decode_headers().ok()?;
    if !matches!(d.input_colorspace()?, ColorSpace::YCbCr | ColorSpace::Luma) {
        return None;
    }
    d.set_options(d.options().jpeg_set_out_colorspace(ColorSpace::Luma));
    let (w, h) = d.dimensions()?;
    let px = d.decode().ok()?;
    image::GrayImage::from_raw(u32::try_from(w).ok()?, u32::try_from(h).ok()?, px)
}

/// Decode an image file (PNG or JPEG) as RGB8; errors name the file.
pub fn load_image(path: &Path) -> Result<image::RgbImage, IoError> {
    let reader = image::ImageReader::open(path)
        .map_err(|e| IoError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| IoError::io(path, e))?;
    let img = reader.decode().map_err(|e| IoError::Image {
        path: path.to_path_buf(),
        msg: format!("{e} (truncated or corrupt file?)"),
    })?;
    Ok(match img {
        // gray files (opencv-left): copied, see `gray_to_rgb`
        image::DynamicImage::ImageLuma8(g) => gray_to_rgb(g),
        other => other.into_rgb8(),
    })
}

impl Dataset {
    /// Load a dataset folder: reads `board.toml`, `ranges.csv`, lists `images/` and reads every
    /// image header (sizes must agree). Images are not decoded here.
    pub fn open(root: impl AsRef<Path>) -> Result<Self, IoError> {
        let root = root.as_ref().to_path_buf();
        if !root.is_dir() {
            return Err(IoError::NotFound {
                path: root,
                hint: " (expected a dataset folder with board.toml, ranges.csv and images/)".into(),
            });
        }
        let board_path = root.join("board.toml");
        let board_text = std::fs::read_to_string(&board_path).map_err(|e| {
            match IoError::io(&board_path, e) {
                IoError::NotFound { path, .. } => IoError::NotFound {
                    path,
                    hint:
                        " (write e.g. `cols = 10`, `rows = 7` (inner corners), `square_mm = 15.0`)"
                            .into(),
                },
                other => other,
            }
        })?;
        let board = parse_board_toml(&board_text, &board_path)?;

        let img_dir = root.join("images");
        if !img_dir.is_dir() {
            return Err(IoError::NotFound {
                path: img_dir,
                hint: " (the folder of *.png / *.jpg views)".into(),
            });
        }
        let mut files: BTreeMap<String, PathBuf> = BTreeMap::new();
        for e in std::fs::read_dir(&img_dir).map_err(|e| IoError::io(&img_dir, e))? {
            let e = e.map_err(|e| IoError::io(&img_dir, e))?;
            let p = e.path();
            if p.is_file() && is_image_name(&p) {
                files.insert(e.file_name().to_string_lossy().into_owned(), p);
            }
        }

        let mut warnings = Vec::new();
        let ranges_path = root.join("ranges.csv");
        let rows: Vec<(String, Option<f64>, usize)> = match std::fs::read_to_string(&ranges_path) {
            Ok(t) => parse_ranges_csv(&t, &ranges_path)?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(IoError::NotFound {
                path: ranges_path,
                hint: " (header `image,range_mm`; leave the range empty where there is no reading)"
                    .into(),
            }),
            Err(e) => return Err(IoError::io(&ranges_path, e)),
        };
        let mut images = Vec::new();
        let mut listed = std::collections::BTreeSet::new();
        for (name, range, line) in rows {
            listed.insert(name.clone());
            match files.get(&name) {
                Some(p) => images.push(ImageEntry { name, path: p.clone(), range_mm: range }),
                None => warnings.push(DatasetWarning {
                    file: ranges_path.clone(),
                    message: format!("line {line}: {name} is listed but images/{name} does not exist; view skipped"),
                }),
            }
        }
        for (name, p) in &files {
            if !listed.contains(name) {
                warnings.push(DatasetWarning {
                    file: p.clone(),
                    message: format!("not listed in ranges.csv; view skipped (add `{name},` for a view without range)"),
                });
            }
        }
        images.sort_by(|a, b| a.name.cmp(&b.name));
        if images.is_empty() {
            return Err(IoError::Empty {
                path: root,
                msg: "no image of images/ is listed in ranges.csv".into(),
            });
        }
        let mut size: Option<[u32; 2]> = None;
        for im in &images {
            let (w, h) = image::ImageReader::open(&im.path)
                .map_err(|e| IoError::io(&im.path, e))?
                .with_guessed_format()
                .map_err(|e| IoError::io(&im.path, e))?
                .into_dimensions()
                .map_err(|e| IoError::Image {
                    path: im.path.clone(),
                    msg: e.to_string(),
                })?;
            match size {
                None => size = Some([w, h]),
                Some([sw, sh]) if (sw, sh) != (w, h) => {
                    return Err(IoError::ImageSize {
                        path: im.path.clone(),
                        got_w: w,
                        got_h: h,
                        want_w: sw,
                        want_h: sh,
                    })
                }
                _ => {}
            }
        }
        let image_size = size.unwrap_or([0, 0]);
        Ok(Self {
            root,
            board,
            images,
            image_size,
            warnings,
        })
    }
}
