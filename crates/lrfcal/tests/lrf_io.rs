//! Scan readers: round trips through the writers, NaN/zero cleaning, unit guess, bad input.

use lrfcal::lrf::io::*;
use std::path::Path;

fn pts() -> Vec<[f64; 3]> {
    (0..50)
        .map(|k| {
            [
                k as f64 * 1.25 - 3.0,
                (k as f64).sin() * 100.0,
                2.5 + k as f64,
            ]
        })
        .collect()
}

fn close(a: &[[f64; 3]], b: &[[f64; 3]], tol: f64) {
    assert_eq!(a.len(), b.len());
    for (p, q) in a.iter().zip(b) {
        for k in 0..3 {
            assert!(
                (p[k] - q[k]).abs() <= tol * (1.0 + p[k].abs()),
                "{p:?} vs {q:?}"
            );
        }
    }
}

#[test]
fn pcd_ply_xyz_csv_round_trips() {
    let p = pts();
    let path = Path::new("t");
    for (bin, dbl) in [(false, false), (true, false), (true, true), (false, true)] {
        let r = parse_pcd(path, &write_pcd(&p, bin, dbl)).unwrap();
        close(&p, &r.points, if dbl || !bin { 1e-12 } else { 1e-6 });
        let r = parse_ply(path, &write_ply(&p, bin, dbl)).unwrap();
        close(&p, &r.points, if dbl || !bin { 1e-12 } else { 1e-6 });
    }
    let r = parse_xyz(path, std::str::from_utf8(&write_xyz(&p)).unwrap()).unwrap();
    close(&p, &r.points, 1e-12);
    let r = parse_csv(path, std::str::from_utf8(&write_csv_3d(&p)).unwrap()).unwrap();
    assert_eq!(r.dims, 3);
    assert_eq!(r.unit, Some(Unit::Mm));
    close(&p, &r.points, 1e-12);
    let flat: Vec<[f64; 3]> = p.iter().map(|q| [q[0], q[1], 0.0]).collect();
    for polar in [false, true] {
        let r = parse_csv(
            path,
            std::str::from_utf8(&write_csv_2d(&flat, polar)).unwrap(),
        )
        .unwrap();
        assert_eq!(r.dims, 2);
        close(&flat, &r.points, 1e-9);
    }
}

#[test]
fn csv_headers_units_and_errors() {
    let r = parse_csv(Path::new("a.csv"), "angle_deg,range_m\n90,2\n").unwrap();
    assert_eq!(r.unit, Some(Unit::M));
    assert!(r.points[0][0].abs() < 1e-12 && (r.points[0][1] - 2.0).abs() < 1e-12);
    let e = parse_csv(Path::new("bad.csv"), "x,y\n1,abc\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.csv") && e.contains("line 2"), "{e}");
    let e = parse_pcd(
        Path::new("c.pcd"),
        b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 1\nDATA binary_compressed\n",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("c.pcd") && e.contains("binary_compressed"),
        "{e}"
    );
    let mut trunc = write_ply(&pts(), true, false);
    trunc.truncate(trunc.len() - 10);
    assert!(parse_ply(Path::new("t.ply"), &trunc).is_err());
}

#[test]
fn cleaning_and_unit_guess() {
    let p = vec![
        [f64::NAN, 0.0, 1.0],
        [0.0, 0.0, 0.0],
        [1.0, f64::INFINITY, 0.0],
        [1.5, 0.3, 0.2],
    ];
    let r = parse_xyz(Path::new("n.xyz"), "nan 0 1\n0 0 0\n1 inf 0\n1.5 0.3 0.2\n").unwrap();
    assert_eq!(r.points.len(), 4);
    let (k, nf, nz) = clean_points(&p);
    assert_eq!((k.len(), nf, nz), (1, 2, 1));
    let m: Vec<[f64; 3]> = (0..100)
        .map(|i| [2.0 + i as f64 * 0.01, 0.5, 0.1])
        .collect();
    assert_eq!(guess_unit(&m), Some(Unit::M));
    let mm: Vec<[f64; 3]> = m
        .iter()
        .map(|p| [p[0] * 1000.0, p[1] * 1000.0, p[2] * 1000.0])
        .collect();
    assert_eq!(guess_unit(&mm), Some(Unit::Mm));
}

/// Found by the `scan` fuzz target (fuzz/crashes/scan/ply-huge-element-count, first byte = the
/// target's format selector): a PLY header announcing ~4e17 elements of an unknown kind before
/// the vertices made the ASCII skipping loop run for ever (a 20 s libFuzzer timeout), and a huge
/// binary list length could overflow the offset. Both are now errors naming the file.
#[test]
fn ply_with_impossible_element_counts_is_an_error() {
    let crash: &[u8] = include_bytes!("../../../fuzz/crashes/scan/ply-huge-element-count");
    let e = lrfcal::lrf::io::parse_ply(std::path::Path::new("scan.ply"), &crash[1..])
        .expect_err("impossible count");
    let msg = e.to_string();
    assert!(
        msg.contains("scan.ply") && msg.contains("elements"),
        "{msg}"
    );
    // binary: a list length of 2^32-1 items of 8 bytes in an element before the vertices
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uint double idx\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    b.extend_from_slice(&u32::MAX.to_le_bytes());
    b.extend_from_slice(&[0u8; 12]);
    let e = lrfcal::lrf::io::parse_ply(std::path::Path::new("b.ply"), &b).expect_err("truncated");
    assert!(e.to_string().contains("truncated"), "{e}");
}
