//! Text scan readers: CSV (2-D `x,y` or `angle,range`; 3-D `x,y,z`) and whitespace `.xyz`.

use super::{parse_num, perr, split_fields, RawScan, ScanIoError, Unit};
use std::path::Path;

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
