//! The sensor_msgs types the import reads, decoded from either wire format ([`crate::wire`]).
//! Pixel payloads stay borrowed: a frame is only converted (and decimated) when it is used.

use crate::wire::{Reader, WResult, WireError};

/// Message kinds the import reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Image,
    CompressedImage,
    Range,
    LaserScan,
    PointCloud2,
    CameraInfo,
}

impl Kind {
    /// From a type name, ROS 1 (`sensor_msgs/Image`) or ROS 2 (`sensor_msgs/msg/Image`).
    pub fn from_type(t: &str) -> Option<Kind> {
        let t = t.replace("/msg/", "/");
        Some(match t.as_str() {
            "sensor_msgs/Image" => Kind::Image,
            "sensor_msgs/CompressedImage" => Kind::CompressedImage,
            "sensor_msgs/Range" => Kind::Range,
            "sensor_msgs/LaserScan" => Kind::LaserScan,
            "sensor_msgs/PointCloud2" => Kind::PointCloud2,
            "sensor_msgs/CameraInfo" => Kind::CameraInfo,
            _ => return None,
        })
    }
}

/// sensor_msgs/Image, pixels borrowed.
#[derive(Clone, Debug)]
pub struct RawImage<'a> {
    pub stamp_ns: i64,
    pub width: u32,
    pub height: u32,
    pub encoding: String,
    pub big_endian: bool,
    pub step: u32,
    pub data: &'a [u8],
}

/// sensor_msgs/CompressedImage, bytes borrowed.
#[derive(Clone, Debug)]
pub struct Compressed<'a> {
    pub stamp_ns: i64,
    pub format: String,
    pub data: &'a [u8],
}

/// A frame of either kind.
#[derive(Clone, Debug)]
pub enum Frame<'a> {
    Raw(RawImage<'a>),
    Compressed(Compressed<'a>),
}

impl Frame<'_> {
    pub fn stamp_ns(&self) -> i64 {
        match self {
            Frame::Raw(r) => r.stamp_ns,
            Frame::Compressed(c) => c.stamp_ns,
        }
    }
}

fn rd<'a>(data: &'a [u8], cdr: bool) -> WResult<Reader<'a>> {
    if cdr {
        Reader::cdr(data)
    } else {
        Ok(Reader::ros1(data))
    }
}

pub fn image(data: &[u8], cdr: bool) -> WResult<RawImage<'_>> {
    let mut r = rd(data, cdr)?;
    let stamp_ns = r.header()?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let encoding = r.string("encoding")?;
    let big_endian = r.u8("is_bigendian")? != 0;
    let step = r.u32("step")?;
    let data = r.byte_seq("data")?;
    let bpp = bytes_per_pixel(&encoding).ok_or_else(|| {
        WireError(format!(
            "image encoding '{encoding}' is not read (mono8, mono16, rgb8, bgr8, rgba8, bgra8, bayer_*8)"
        ))
    })?;
    if (step as usize) < width as usize * bpp || data.len() < step as usize * height as usize {
        return Err(WireError(format!(
            "{width}x{height} {encoding} image with step {step} needs {} bytes, has {}",
            step as usize * height as usize,
            data.len()
        )));
    }
    Ok(RawImage {
        stamp_ns,
        width,
        height,
        encoding,
        big_endian,
        step,
        data,
    })
}

pub fn bytes_per_pixel(enc: &str) -> Option<usize> {
    Some(match enc {
        "mono8" | "8UC1" => 1,
        "mono16" | "16UC1" => 2,
        "rgb8" | "bgr8" | "8UC3" => 3,
        "rgba8" | "bgra8" | "8UC4" => 4,
        e if e.starts_with("bayer_") && e.ends_with('8') => 1,
        e if e.starts_with("bayer_") && e.ends_with("16") => 2,
        _ => return None,
    })
}

pub fn compressed(data: &[u8], cdr: bool) -> WResult<Compressed<'_>> {
    let mut r = rd(data, cdr)?;
    let stamp_ns = r.header()?;
    let format = r.string("format")?;
    let data = r.byte_seq("data")?;
    Ok(Compressed {
        stamp_ns,
        format,
        data,
    })
}

/// sensor_msgs/Range: `(stamp, range in mm, min mm, max mm)`.
pub fn range(data: &[u8], cdr: bool) -> WResult<(i64, f64, f64, f64)> {
    let mut r = rd(data, cdr)?;
    let stamp = r.header()?;
    r.u8("radiation_type")?;
    r.f32("field_of_view")?;
    let min = r.f32("min_range")? as f64 * 1000.0;
    let max = r.f32("max_range")? as f64 * 1000.0;
    let v = r.f32("range")? as f64 * 1000.0;
    Ok((stamp, v, min, max))
}

/// sensor_msgs/LaserScan as points `(x, y, 0)` in metres of the scanner frame; ranges outside
/// `[range_min, range_max]` or not finite are dropped (ROS's convention for "no return").
pub fn laser_scan(data: &[u8], cdr: bool) -> WResult<(i64, Vec<[f64; 3]>)> {
    let mut r = rd(data, cdr)?;
    let stamp = r.header()?;
    let a0 = r.f32("angle_min")? as f64;
    r.f32("angle_max")?;
    let da = r.f32("angle_increment")? as f64;
    r.f32("time_increment")?;
    r.f32("scan_time")?;
    let rmin = r.f32("range_min")? as f64;
    let rmax = r.f32("range_max")? as f64;
    let ranges = r.f32_seq("ranges")?;
    let pts = ranges
        .iter()
        .enumerate()
        .filter(|(_, &v)| v.is_finite() && (v as f64) >= rmin && (v as f64) <= rmax)
        .map(|(i, &v)| {
            let a = a0 + da * i as f64;
            [v as f64 * a.cos(), v as f64 * a.sin(), 0.0]
        })
        .collect();
    Ok((stamp, pts))
}

/// A decoded PointCloud2: points in metres, and the `ring` of each when the cloud has one.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cloud {
    pub stamp_ns: i64,
    pub points: Vec<[f64; 3]>,
    pub ring: Option<Vec<u16>>,
    /// Points dropped as NaN / infinite.
    pub dropped: usize,
}

/// sensor_msgs/PointCloud2 header part: stamp only (the cheap first pass).
pub fn stamp_only(data: &[u8], cdr: bool) -> WResult<i64> {
    rd(data, cdr)?.header()
}

/// sensor_msgs/PointCloud2: x, y, z of FLOAT32 (7) or FLOAT64 (8), any other fields, any
/// point_step, organised or not, either byte order; `ring` of any integer type kept.
/// The unsigned integer of `n` (1-8) bytes at the start of `b`, in the cloud's byte order; 0 when
/// `b` is shorter.
fn uint(b: &[u8], n: usize, big: bool) -> u64 {
    let Some(b) = b.get(..n) else { return 0 };
    let fold = |acc: u64, &x: &u8| (acc << 8) | x as u64;
    if big {
        b.iter().fold(0, fold)
    } else {
        b.iter().rev().fold(0, fold)
    }
}

pub fn point_cloud2(data: &[u8], cdr: bool) -> WResult<Cloud> {
    let mut r = rd(data, cdr)?;
    let stamp_ns = r.header()?;
    let height = r.u32("height")? as usize;
    let width = r.u32("width")? as usize;
    let nf = r.u32("fields")? as usize;
    if nf > 1000 {
        return Err(WireError(format!("{nf} point fields: corrupt message")));
    }
    let mut fields = Vec::with_capacity(nf);
    for _ in 0..nf {
        let name = r.string("fields.name")?;
        let offset = r.u32("fields.offset")? as usize;
        let dt = r.u8("fields.datatype")?;
        r.u32("fields.count")?;
        fields.push((name, offset, dt));
    }
    let big = r.u8("is_bigendian")? != 0;
    let step = r.u32("point_step")? as usize;
    let row_step = r.u32("row_step")? as usize;
    let d = r.byte_seq("data")?;
    let find = |n: &str| fields.iter().find(|f| f.0 == n).map(|f| (f.1, f.2));
    let (Some(x), Some(y), Some(z)) = (find("x"), find("y"), find("z")) else {
        let names: Vec<&str> = fields.iter().map(|f| f.0.as_str()).collect();
        return Err(WireError(format!(
            "point cloud without x, y, z fields (fields: {})",
            names.join(", ")
        )));
    };
    let size = |dt: u8| -> Option<usize> {
        Some(match dt {
            1 | 2 => 1,
            3 | 4 => 2,
            5..=7 => 4,
            8 => 8,
            _ => return None,
        })
    };
    for (n, (off, dt)) in [("x", x), ("y", y), ("z", z)] {
        if !matches!(dt, 7 | 8) {
            return Err(WireError(format!(
                "point field {n} has datatype {dt}; x, y, z must be FLOAT32 (7) or FLOAT64 (8)"
            )));
        }
        if off + size(dt).unwrap_or(8) > step {
            return Err(WireError(format!(
                "point field {n} at offset {off} lies outside point_step {step}"
            )));
        }
    }
    let ring = find("ring").filter(|&(off, dt)| size(dt).is_some_and(|s| off + s <= step));
    let n = width * height;
    if step == 0
        || row_step < width * step
        || d.len() < row_step * height.saturating_sub(1) + width * step
    {
        return Err(WireError(format!(
            "{width}x{height} cloud with point_step {step}, row_step {row_step} needs more than its {} bytes",
            d.len()
        )));
    }
    let get = |p: &[u8], (off, dt): (usize, u8)| -> f64 {
        let b = &p[off..];
        if dt == 7 {
            let a = [b[0], b[1], b[2], b[3]];
            (if big {
                f32::from_be_bytes(a)
            } else {
                f32::from_le_bytes(a)
            }) as f64
        } else {
            let a = [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
            if big {
                f64::from_be_bytes(a)
            } else {
                f64::from_le_bytes(a)
            }
        }
    };
    let geti = |p: &[u8], (off, dt): (usize, u8)| -> u16 {
        let b = &p[off..];
        let v: i64 = match dt {
            1 => b[0] as i8 as i64,
            2 => b[0] as i64,
            3 => uint(b, 2, big) as u16 as i16 as i64,
            4 => uint(b, 2, big) as i64,
            5 => uint(b, 4, big) as u32 as i32 as i64,
            6 => uint(b, 4, big) as i64,
            7 => get(p, (off, dt)) as i64,
            _ => 0,
        };
        v.clamp(0, u16::MAX as i64) as u16
    };
    let mut out = Cloud {
        stamp_ns,
        points: Vec::with_capacity(n),
        ring: ring.map(|_| Vec::with_capacity(n)),
        dropped: 0,
    };
    for row in 0..height {
        for col in 0..width {
            let s = row * row_step + col * step;
            let p = &d[s..s + step];
            let q = [get(p, x), get(p, y), get(p, z)];
            if !q.iter().all(|v| v.is_finite()) {
                out.dropped += 1;
                continue;
            }
            out.points.push(q);
            if let (Some(rf), Some(rv)) = (ring, out.ring.as_mut()) {
                rv.push(geti(p, rf));
            }
        }
    }
    Ok(out)
}

/// sensor_msgs/CameraInfo: `(stamp, width, height)`.
pub fn camera_info(data: &[u8], cdr: bool) -> WResult<(i64, u32, u32)> {
    let mut r = rd(data, cdr)?;
    let stamp = r.header()?;
    let h = r.u32("height")?;
    let w = r.u32("width")?;
    Ok((stamp, w, h))
}
