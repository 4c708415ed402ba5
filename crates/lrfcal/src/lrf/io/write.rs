//! Scan writers (tests and the simulator): `.xyz`, CSV, PCD and PLY.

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

/// Append `x y z` little-endian, as `f64` (`double`) or `f32`.
fn push_xyz_le(out: &mut Vec<u8>, p: &[f64; 3], double: bool) {
    for v in p {
        if double {
            out.extend_from_slice(&v.to_le_bytes());
        } else {
            out.extend_from_slice(&(*v as f32).to_le_bytes());
        }
    }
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
            push_xyz_le(&mut out, p, double);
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
            push_xyz_le(&mut out, p, double);
            out.push(7);
        } else {
            out.extend_from_slice(format!("{} {} {} 7\n", p[0], p[1], p[2]).as_bytes());
        }
    }
    out
}
