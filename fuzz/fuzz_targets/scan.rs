//! Scan file readers of `lrfcal::lrf::io` (CSV, .xyz, PCD, PLY; first byte picks the format),
//! then the cleaning and unit guess applied to every scan.
#![no_main]
use libfuzzer_sys::fuzz_target;
use lrfcal::lrf::io;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let r = match sel % 4 {
        0 => std::str::from_utf8(rest)
            .ok()
            .map(|t| io::parse_csv(Path::new("scan.csv"), t)),
        1 => std::str::from_utf8(rest)
            .ok()
            .map(|t| io::parse_xyz(Path::new("scan.xyz"), t)),
        2 => Some(io::parse_pcd(Path::new("scan.pcd"), rest)),
        _ => Some(io::parse_ply(Path::new("scan.ply"), rest)),
    };
    if let Some(Ok(scan)) = r {
        let (pts, _, _) = io::clean_points(&scan.points);
        let _ = io::guess_unit(&pts);
    }
});
