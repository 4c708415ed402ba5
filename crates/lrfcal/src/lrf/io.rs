//! Scan file readers (and writers, for tests and the simulator): CSV (2-D `x,y` or
//! `angle,range`; 3-D `x,y,z`), whitespace `.xyz`, PCD (ascii / binary, fields `x y z` of type
//! `F` size 4 or 8) and PLY (ascii / binary little- and big-endian, `vertex` `x y z`).
//!
//! Readers return every point as read, NaN and zeros included: cleaning is [`clean_points`]'s job,
//! so that it can say how many points of which file were dropped.

use std::path::{Path, PathBuf};
use thiserror::Error;

/// Length unit of a scan file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    Mm,
    M,
}

impl Unit {
    /// Factor to millimetres.
    pub fn to_mm(self) -> f64 {
        match self {
            Unit::Mm => 1.0,
            Unit::M => 1000.0,
        }
    }
}

/// Errors of the scan readers; every variant names the file.
#[derive(Debug, Error)]
pub enum ScanIoError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}{}: {msg}", line.map(|l| format!(" line {l}")).unwrap_or_default())]
    Parse {
        path: PathBuf,
        line: Option<usize>,
        msg: String,
    },
}

fn perr(path: &Path, line: Option<usize>, msg: impl Into<String>) -> ScanIoError {
    ScanIoError::Parse {
        path: path.to_path_buf(),
        line,
        msg: msg.into(),
    }
}

/// A scan as read: points in the file's unit (2-D scans have `z = 0`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawScan {
    pub points: Vec<[f64; 3]>,
    /// 2 for a planar scan (`x,y` / `angle,range` CSV), 3 otherwise.
    pub dims: u8,
    /// Unit named by the file itself (CSV header suffix `_mm` / `_m`), if any.
    pub unit: Option<Unit>,
}

/// Scan file extensions recognised, in lookup order.
pub const EXTENSIONS: [&str; 4] = ["csv", "pcd", "ply", "xyz"];

/// Read a scan file, dispatching on the extension.
pub fn read_scan(path: &Path) -> Result<RawScan, ScanIoError> {
    let bytes = std::fs::read(path).map_err(|e| ScanIoError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "csv" | "txt" => parse_csv(path, text_of(path, &bytes)?),
        "xyz" => parse_xyz(path, text_of(path, &bytes)?),
        "pcd" => parse_pcd(path, &bytes),
        "ply" => parse_ply(path, &bytes),
        _ => Err(perr(
            path,
            None,
            format!("unknown scan extension '.{ext}' (use .csv, .xyz, .pcd or .ply)"),
        )),
    }
}

fn text_of<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a str, ScanIoError> {
    let t =
        std::str::from_utf8(bytes).map_err(|e| perr(path, None, format!("not UTF-8 text: {e}")))?;
    Ok(t.strip_prefix('\u{feff}').unwrap_or(t))
}

fn split_fields(line: &str) -> Vec<&str> {
    if line.contains(',') {
        line.split(',').map(str::trim).collect()
    } else if line.contains(';') {
        line.split(';').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

fn parse_num(s: &str) -> Option<f64> {
    let t = s.trim();
    match t.to_ascii_lowercase().as_str() {
        "nan" | "-nan" => Some(f64::NAN),
        "inf" | "+inf" | "infinity" => Some(f64::INFINITY),
        "-inf" | "-infinity" => Some(f64::NEG_INFINITY),
        _ => t.parse().ok(),
    }
}

#[derive(Clone, Copy, PartialEq)]
enum CsvLayout {
    Xy,
    Xyz,
    /// angle in radians (factor to radians), range column.
    Polar(f64),
}

/// CSV: optional header naming the columns (`x_mm,y_mm`, `x_m,y_m,z_m`, `x,y,z`,
/// `angle_rad,range_mm`, `angle_deg,range_m`, ...); without a header, 2 columns are `x,y` and 3
/// are `x,y,z`. Separators: comma, semicolon or whitespace. `#` starts a comment line.
pub fn parse_csv(path: &Path, text: &str) -> Result<RawScan, ScanIoError> {
    let mut layout: Option<CsvLayout> = None;
    let mut cols = [0usize; 3];
    let mut unit = None;
    let mut pts = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let f = split_fields(line);
        if layout.is_none() && f.iter().any(|x| parse_num(x).is_none()) {
            // header
            let names: Vec<String> = f.iter().map(|s| s.to_ascii_lowercase()).collect();
            let find = |p: &str| {
                names
                    .iter()
                    .position(|n| n == p || n.starts_with(&format!("{p}_")))
            };
            let suffix_unit = |i: usize| {
                let n = &names[i];
                if n.ends_with("_mm") {
                    Some(Unit::Mm)
                } else if n.ends_with("_m") {
                    Some(Unit::M)
                } else {
                    None
                }
            };
            if let (Some(a), Some(r)) = (find("angle"), find("range")) {
                let fac = if names[a].ends_with("deg") {
                    std::f64::consts::PI / 180.0
                } else {
                    1.0
                };
                layout = Some(CsvLayout::Polar(fac));
                cols = [a, r, 0];
                unit = suffix_unit(r);
            } else if let (Some(x), Some(y)) = (find("x"), find("y")) {
                unit = suffix_unit(x);
                if let Some(z) = find("z") {
                    layout = Some(CsvLayout::Xyz);
                    cols = [x, y, z];
                } else {
                    layout = Some(CsvLayout::Xy);
                    cols = [x, y, 0];
                }
            } else {
                return Err(perr(
                    path,
                    Some(ln + 1),
                    format!("header '{line}' names neither x,y[,z] nor angle,range columns"),
                ));
            }
            continue;
        }
        let lay = *layout.get_or_insert_with(|| {
            if f.len() >= 3 {
                cols = [0, 1, 2];
                CsvLayout::Xyz
            } else {
                cols = [0, 1, 0];
                CsvLayout::Xy
            }
        });
        let need = match lay {
            CsvLayout::Xyz => cols.iter().max().copied().unwrap_or(0),
            _ => cols[0].max(cols[1]),
        };
        if f.len() <= need {
            return Err(perr(
                path,
                Some(ln + 1),
                format!("expected at least {} columns, found {}", need + 1, f.len()),
            ));
        }
        let num = |i: usize| {
            parse_num(f[i])
                .ok_or_else(|| perr(path, Some(ln + 1), format!("'{}' is not a number", f[i])))
        };
        pts.push(match lay {
            CsvLayout::Xy => [num(cols[0])?, num(cols[1])?, 0.0],
            CsvLayout::Xyz => [num(cols[0])?, num(cols[1])?, num(cols[2])?],
            CsvLayout::Polar(fac) => {
                let a = num(cols[0])? * fac;
                let r = num(cols[1])?;
                [r * a.cos(), r * a.sin(), 0.0]
            }
        });
    }
    let dims = if layout == Some(CsvLayout::Xyz) { 3 } else { 2 };
    Ok(RawScan {
        points: pts,
        dims,
        unit,
    })
}

/// Whitespace-separated `x y z [more columns]` per line; `#` comments.
pub fn parse_xyz(path: &Path, text: &str) -> Result<RawScan, ScanIoError> {
    let mut pts = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with("//") {
            continue;
        }
        let mut it = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty());
        let mut p = [0.0; 3];
        for v in &mut p {
            let s = it
                .next()
                .ok_or_else(|| perr(path, Some(ln + 1), "expected 3 numbers x y z"))?;
            *v = parse_num(s)
                .ok_or_else(|| perr(path, Some(ln + 1), format!("'{s}' is not a number")))?;
        }
        pts.push(p);
    }
    Ok(RawScan {
        points: pts,
        dims: 3,
        unit: None,
    })
}

/// Split `bytes` at the end of the header line starting with `marker` (inclusive).
fn split_header<'a>(
    path: &Path,
    bytes: &'a [u8],
    is_end: impl Fn(&str) -> bool,
) -> Result<(Vec<String>, &'a [u8]), ScanIoError> {
    let mut lines = Vec::new();
    let mut pos = 0;
    while pos < bytes.len() {
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|e| pos + e)
            .unwrap_or(bytes.len());
        let line = String::from_utf8_lossy(&bytes[pos..end]).trim().to_string();
        pos = (end + 1).min(bytes.len());
        let done = is_end(&line);
        lines.push(line);
        if done {
            return Ok((lines, &bytes[pos..]));
        }
        if lines.len() > 10_000 {
            break;
        }
    }
    Err(perr(
        path,
        None,
        "header never ends (truncated or not this format)",
    ))
}

#[derive(Clone, Copy, Debug)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Scalar {
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }
    fn read(self, b: &[u8], little: bool) -> f64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if little {
                    <$t>::from_le_bytes(a)
                } else {
                    <$t>::from_be_bytes(a)
                }) as f64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => rd!(i16, 2),
            Scalar::U16 => rd!(u16, 2),
            Scalar::I32 => rd!(i32, 4),
            Scalar::U32 => rd!(u32, 4),
            Scalar::I64 => rd!(i64, 8),
            Scalar::U64 => rd!(u64, 8),
            Scalar::F32 => rd!(f32, 4),
            Scalar::F64 => rd!(f64, 8),
        }
    }
    fn ply(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
}

/// PCD (Point Cloud Library) v0.7 / v0.6: `DATA ascii` or `DATA binary`; fields `x y z` must
/// exist (any other fields are skipped). `binary_compressed` is refused with a message.
pub fn parse_pcd(path: &Path, bytes: &[u8]) -> Result<RawScan, ScanIoError> {
    let (header, body) = split_header(path, bytes, |l| l.to_ascii_uppercase().starts_with("DATA"))?;
    let mut fields: Vec<String> = vec![];
    let mut sizes: Vec<usize> = vec![];
    let mut types: Vec<char> = vec![];
    let mut counts: Vec<usize> = vec![];
    let mut points: Option<usize> = None;
    let (mut width, mut height) = (None, None);
    let mut data = String::new();
    for l in &header {
        if l.starts_with('#') || l.is_empty() {
            continue;
        }
        let mut it = l.split_whitespace();
        let key = it.next().unwrap_or("").to_ascii_uppercase();
        let rest: Vec<&str> = it.collect();
        let nums = |v: &[&str]| -> Result<Vec<usize>, ScanIoError> {
            v.iter()
                .map(|s| {
                    s.parse().map_err(|_| {
                        perr(
                            path,
                            None,
                            format!("PCD header '{l}': '{s}' is not a count"),
                        )
                    })
                })
                .collect()
        };
        match key.as_str() {
            "FIELDS" | "COLUMNS" => fields = rest.iter().map(|s| s.to_ascii_lowercase()).collect(),
            "SIZE" => sizes = nums(&rest)?,
            "TYPE" => {
                types = rest
                    .iter()
                    .map(|s| s.chars().next().unwrap_or('?').to_ascii_uppercase())
                    .collect()
            }
            "COUNT" => counts = nums(&rest)?,
            "POINTS" => points = nums(&rest)?.first().copied(),
            "WIDTH" => width = nums(&rest)?.first().copied(),
            "HEIGHT" => height = nums(&rest)?.first().copied(),
            "DATA" => data = rest.first().unwrap_or(&"").to_ascii_lowercase(),
            _ => {}
        }
    }
    let nf = fields.len();
    if counts.is_empty() {
        counts = vec![1; nf];
    }
    if sizes.is_empty() && data == "ascii" {
        sizes = vec![4; nf];
        types = vec!['F'; nf];
    }
    if sizes.len() != nf || types.len() != nf || counts.len() != nf {
        return Err(perr(
            path,
            None,
            format!(
                "PCD header: FIELDS ({nf}), SIZE ({}), TYPE ({}), COUNT ({}) disagree",
                sizes.len(),
                types.len(),
                counts.len()
            ),
        ));
    }
    // COUNT 0 or absurd COUNT / SIZE values would make the record length wrong or overflow
    // (found by fuzzing): refuse them here
    if let Some(k) =
        (0..nf).find(|&k| counts[k] == 0 || counts[k] > 4096 || !matches!(sizes[k], 1 | 2 | 4 | 8))
    {
        return Err(perr(
            path,
            None,
            format!(
                "PCD header: field '{}' has COUNT {} and SIZE {} (COUNT must be 1-4096, SIZE 1, 2, 4 or 8)",
                fields.get(k).map(String::as_str).unwrap_or("?"),
                counts[k],
                sizes[k]
            ),
        ));
    }
    let idx: Vec<usize> = ["x", "y", "z"]
        .iter()
        .map(|n| {
            fields.iter().position(|f| f == n).ok_or_else(|| {
                perr(
                    path,
                    None,
                    format!("PCD has no field '{n}' (fields: {})", fields.join(" ")),
                )
            })
        })
        .collect::<Result<_, _>>()?;
    let n = points
        .or_else(|| Some(width? * height.unwrap_or(1)))
        .ok_or_else(|| perr(path, None, "PCD header has neither POINTS nor WIDTH"))?;
    let mut pts = Vec::with_capacity(n.min(10_000_000));
    match data.as_str() {
        "ascii" => {
            // value index of each field's first element
            let mut off = vec![0usize; nf];
            for k in 1..nf {
                off[k] = off[k - 1] + counts[k - 1];
            }
            let text = String::from_utf8_lossy(body);
            for (ln, line) in text.lines().enumerate() {
                let line = line.trim();
                if line.is_empty() {
                    continue;
                }
                let v: Vec<&str> = line.split_whitespace().collect();
                let mut p = [0.0; 3];
                for (k, &fi) in idx.iter().enumerate() {
                    let s = v.get(off[fi]).ok_or_else(|| perr(path, Some(header.len() + ln + 1), "too few values"))?;
                    p[k] = parse_num(s).ok_or_else(|| perr(path, Some(header.len() + ln + 1), format!("'{s}' is not a number")))?;
                }
                pts.push(p);
                if pts.len() == n {
                    break;
                }
            }
        }
        "binary" => {
            let mut off = vec![0usize; nf];
            for k in 1..nf {
                off[k] = off[k - 1] + sizes[k - 1] * counts[k - 1];
            }
            let rec = off[nf - 1] + sizes[nf - 1] * counts[nf - 1];
            let mut sc = [Scalar::F32; 3];
            for (k, &fi) in idx.iter().enumerate() {
                sc[k] = match (types[fi], sizes[fi]) {
                    ('F', 4) => Scalar::F32,
                    ('F', 8) => Scalar::F64,
                    ('I', 1) => Scalar::I8,
                    ('I', 2) => Scalar::I16,
                    ('I', 4) => Scalar::I32,
                    ('I', 8) => Scalar::I64,
                    ('U', 1) => Scalar::U8,
                    ('U', 2) => Scalar::U16,
                    ('U', 4) => Scalar::U32,
                    ('U', 8) => Scalar::U64,
                    (t, s) => return Err(perr(path, None, format!("PCD field '{}': TYPE {t} SIZE {s} not supported", fields[fi]))),
                };
            }
            if body.len() < rec * n {
                return Err(perr(path, None, format!("binary PCD truncated: {} bytes of data for {n} points of {rec} bytes", body.len())));
            }
            for r in body.chunks_exact(rec).take(n) {
                pts.push([0, 1, 2].map(|k| sc[k].read(&r[off[idx[k]]..], true)));
            }
        }
        "binary_compressed" => return Err(perr(path, None, "PCD 'DATA binary_compressed' is not supported: save it as binary or ascii (pcl_convert_pcd_ascii_binary)")),
        other => return Err(perr(path, None, format!("PCD 'DATA {other}' not understood"))),
    }
    if pts.len() < n {
        return Err(perr(
            path,
            None,
            format!("PCD announces {n} points but holds {}", pts.len()),
        ));
    }
    Ok(RawScan {
        points: pts,
        dims: 3,
        unit: None,
    })
}

#[derive(Debug)]
struct PlyProp {
    name: String,
    scalar: Scalar,
    /// list: type of the count
    list: Option<Scalar>,
}

#[derive(Debug)]
struct PlyElem {
    name: String,
    count: usize,
    props: Vec<PlyProp>,
}

/// PLY: `format ascii 1.0`, `binary_little_endian 1.0` or `binary_big_endian 1.0`; reads the
/// `vertex` element's `x y z` (any scalar type). Elements before `vertex` may hold lists.
pub fn parse_ply(path: &Path, bytes: &[u8]) -> Result<RawScan, ScanIoError> {
    if !bytes.starts_with(b"ply") {
        return Err(perr(
            path,
            Some(1),
            "not a PLY file (first line must be 'ply')",
        ));
    }
    let (header, body) = split_header(path, bytes, |l| l == "end_header")?;
    let mut format = String::new();
    let mut elems: Vec<PlyElem> = vec![];
    for (ln, l) in header.iter().enumerate() {
        let w: Vec<&str> = l.split_whitespace().collect();
        match w.first().copied() {
            Some("format") => format = w.get(1).unwrap_or(&"").to_string(),
            Some("element") => {
                let count = w
                    .get(2)
                    .and_then(|c| c.parse().ok())
                    .ok_or_else(|| perr(path, Some(ln + 1), format!("bad element line '{l}'")))?;
                elems.push(PlyElem {
                    name: w.get(1).unwrap_or(&"").to_string(),
                    count,
                    props: vec![],
                });
            }
            Some("property") => {
                let e = elems
                    .last_mut()
                    .ok_or_else(|| perr(path, Some(ln + 1), "property before any element"))?;
                let bad = || perr(path, Some(ln + 1), format!("bad property line '{l}'"));
                if w.get(1) == Some(&"list") {
                    let c = Scalar::ply(w.get(2).ok_or_else(bad)?).ok_or_else(bad)?;
                    let s = Scalar::ply(w.get(3).ok_or_else(bad)?).ok_or_else(bad)?;
                    e.props.push(PlyProp {
                        name: w.get(4).unwrap_or(&"").to_string(),
                        scalar: s,
                        list: Some(c),
                    });
                } else {
                    let s = Scalar::ply(w.get(1).ok_or_else(bad)?).ok_or_else(bad)?;
                    e.props.push(PlyProp {
                        name: w.get(2).unwrap_or(&"").to_string(),
                        scalar: s,
                        list: None,
                    });
                }
            }
            _ => {}
        }
    }
    // every element takes at least one byte of data: a larger count is a corrupt header (and
    // would make the skipping loops below run for ever)
    if let Some(e) = elems.iter().find(|e| e.count > body.len()) {
        return Err(perr(
            path,
            None,
            format!(
                "PLY announces {} '{}' elements but holds only {} bytes of data",
                e.count,
                e.name,
                body.len()
            ),
        ));
    }
    let vi = elems
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| perr(path, None, "PLY has no 'vertex' element"))?;
    let v = &elems[vi];
    let idx: Vec<usize> = ["x", "y", "z"]
        .iter()
        .map(|n| {
            v.props
                .iter()
                .position(|p| p.name == *n && p.list.is_none())
                .ok_or_else(|| {
                    perr(
                        path,
                        None,
                        format!("PLY vertex has no scalar property '{n}'"),
                    )
                })
        })
        .collect::<Result<_, _>>()?;
    let mut pts = Vec::with_capacity(v.count.min(10_000_000));
    match format.as_str() {
        "ascii" => {
            let text = String::from_utf8_lossy(body);
            let mut lines = text
                .lines()
                .enumerate()
                .filter(|(_, l)| !l.trim().is_empty());
            for e in &elems[..vi] {
                for _ in 0..e.count {
                    lines.next();
                }
            }
            for _ in 0..v.count {
                let (ln, line) = lines.next().ok_or_else(|| {
                    perr(
                        path,
                        None,
                        format!("PLY announces {} vertices but holds fewer", v.count),
                    )
                })?;
                let f: Vec<&str> = line.split_whitespace().collect();
                let mut p = [0.0; 3];
                for (k, &i) in idx.iter().enumerate() {
                    let s = f
                        .get(i)
                        .ok_or_else(|| perr(path, Some(header.len() + ln + 1), "too few values"))?;
                    p[k] = parse_num(s).ok_or_else(|| {
                        perr(
                            path,
                            Some(header.len() + ln + 1),
                            format!("'{s}' is not a number"),
                        )
                    })?;
                }
                pts.push(p);
            }
        }
        "binary_little_endian" | "binary_big_endian" => {
            let little = format == "binary_little_endian";
            let mut pos = 0usize;
            let short = || perr(path, None, "binary PLY truncated");
            // skip the elements before the vertices
            for e in &elems[..vi] {
                for _ in 0..e.count {
                    for p in &e.props {
                        let step = match p.list {
                            None => Some(p.scalar.size()),
                            Some(c) => {
                                let end = pos.checked_add(c.size()).ok_or_else(short)?;
                                let b = body.get(pos..end).ok_or_else(short)?;
                                let k = c.read(b, little).max(0.0) as usize;
                                k.checked_mul(p.scalar.size())
                                    .and_then(|x| x.checked_add(c.size()))
                            }
                        };
                        pos = step
                            .and_then(|x| pos.checked_add(x))
                            .filter(|&x| x <= body.len())
                            .ok_or_else(short)?;
                    }
                }
            }
            if v.props.iter().any(|p| p.list.is_some()) {
                return Err(perr(
                    path,
                    None,
                    "PLY vertex element with list properties is not supported",
                ));
            }
            let mut off = vec![0usize; v.props.len()];
            for k in 1..v.props.len() {
                off[k] = off[k - 1] + v.props[k - 1].scalar.size();
            }
            let rec: usize = v.props.iter().map(|p| p.scalar.size()).sum();
            let end = rec
                .checked_mul(v.count)
                .and_then(|x| x.checked_add(pos))
                .ok_or_else(short)?;
            let data = body.get(pos..end).ok_or_else(short)?;
            for r in data.chunks_exact(rec) {
                pts.push([0, 1, 2].map(|k| v.props[idx[k]].scalar.read(&r[off[idx[k]]..], little)));
            }
        }
        other => {
            return Err(perr(
                path,
                None,
                format!("PLY format '{other}' not understood"),
            ))
        }
    }
    Ok(RawScan {
        points: pts,
        dims: 3,
        unit: None,
    })
}

/// Write points as `.xyz` text.
pub fn write_xyz(points: &[[f64; 3]]) -> Vec<u8> {
    let mut s = String::with_capacity(points.len() * 30);
    for p in points {
        s.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
    }
    s.into_bytes()
}

/// Write a 2-D scan as CSV, `x_mm,y_mm` or (polar) `angle_rad,range_mm`.
pub fn write_csv_2d(points: &[[f64; 3]], polar: bool) -> Vec<u8> {
    let mut s = String::new();
    if polar {
        s.push_str("angle_rad,range_mm\n");
        for p in points {
            s.push_str(&format!("{},{}\n", p[1].atan2(p[0]), p[0].hypot(p[1])));
        }
    } else {
        s.push_str("x_mm,y_mm\n");
        for p in points {
            s.push_str(&format!("{},{}\n", p[0], p[1]));
        }
    }
    s.into_bytes()
}

/// Write a 3-D CSV `x_mm,y_mm,z_mm`.
pub fn write_csv_3d(points: &[[f64; 3]]) -> Vec<u8> {
    let mut s = String::from("x_mm,y_mm,z_mm\n");
    for p in points {
        s.push_str(&format!("{},{},{}\n", p[0], p[1], p[2]));
    }
    s.into_bytes()
}

/// Write a PCD file with fields `x y z` (`double`: SIZE 8, else 4) and an extra `intensity`
/// field (so readers must skip fields), ascii or binary.
pub fn write_pcd(points: &[[f64; 3]], binary: bool, double: bool) -> Vec<u8> {
    let sz = if double { 8 } else { 4 };
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE {sz} {sz} {sz} 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {}\nDATA {}\n",
        points.len(),
        points.len(),
        if binary { "binary" } else { "ascii" }
    )
    .into_bytes();
    for p in points {
        if binary {
            for v in p {
                if double {
                    out.extend_from_slice(&v.to_le_bytes());
                } else {
                    out.extend_from_slice(&(*v as f32).to_le_bytes());
                }
            }
            out.extend_from_slice(&1.0f32.to_le_bytes());
        } else {
            out.extend_from_slice(format!("{} {} {} 1\n", p[0], p[1], p[2]).as_bytes());
        }
    }
    out
}

/// Write a PLY file (vertex `x y z` as `float` or `double`, plus a `uchar` property and one face
/// element before the vertices, so readers must skip them), ascii or binary little-endian.
pub fn write_ply(points: &[[f64; 3]], binary: bool, double: bool) -> Vec<u8> {
    let ty = if double { "double" } else { "float" };
    let mut out = format!(
        "ply\nformat {} 1.0\ncomment lrfcal test\nelement face 1\nproperty list uchar int vertex_indices\nelement vertex {}\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\nproperty uchar quality\nend_header\n",
        if binary { "binary_little_endian" } else { "ascii" },
        points.len()
    )
    .into_bytes();
    if binary {
        out.push(3);
        for k in 0..3i32 {
            out.extend_from_slice(&k.to_le_bytes());
        }
    } else {
        out.extend_from_slice(b"3 0 1 2\n");
    }
    for p in points {
        if binary {
            for v in p {
                if double {
                    out.extend_from_slice(&v.to_le_bytes());
                } else {
                    out.extend_from_slice(&(*v as f32).to_le_bytes());
                }
            }
            out.push(7);
        } else {
            out.extend_from_slice(format!("{} {} {} 7\n", p[0], p[1], p[2]).as_bytes());
        }
    }
    out
}

/// Drop non-finite and zero (`|p| < 1e-9`) points; returns the kept points and the number
/// dropped of each kind `(non-finite, zero)`.
pub fn clean_points(points: &[[f64; 3]]) -> (Vec<[f64; 3]>, usize, usize) {
    let (mut nf, mut nz) = (0, 0);
    let mut out = Vec::with_capacity(points.len());
    for p in points {
        if !p.iter().all(|v| v.is_finite()) {
            nf += 1;
        } else if p[0] * p[0] + p[1] * p[1] + p[2] * p[2] < 1e-18 {
            nz += 1;
        } else {
            out.push(*p);
        }
    }
    (out, nf, nz)
}

/// Guess the unit from the median distance of the points to the sensor: a scene in metres has
/// median ranges of a few units, one in millimetres of hundreds or thousands.
pub fn guess_unit(points: &[[f64; 3]]) -> Option<Unit> {
    let mut r: Vec<f64> = points
        .iter()
        .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
        .filter(|r| r.is_finite() && *r > 0.0)
        .collect();
    if r.is_empty() {
        return None;
    }
    let k = r.len() / 2;
    let (_, m, _) = r.select_nth_unstable_by(k, f64::total_cmp);
    let m = *m;
    if m < 40.0 {
        Some(Unit::M)
    } else if m > 80.0 {
        Some(Unit::Mm)
    } else {
        None
    }
}
