//! Binary-capable scan readers: PCD (ascii / binary, fields `x y z` of type `F` size 4 or 8) and
//! PLY (ascii / binary little- and big-endian, `vertex` `x y z`).

use super::{parse_num, perr, RawScan, ScanIoError};
use std::path::Path;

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
