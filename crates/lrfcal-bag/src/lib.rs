//! ROS bags in: read a ROS 1 `.bag` (uncompressed, bz2 or lz4 chunks), a ROS 2 bag (sqlite3 or
//! MCAP storage, or a bare `.mcap`), decode the few sensor_msgs types a camera + laser
//! calibration needs, find the still segments of the board and write one view per segment into
//! an lrfcal dataset folder (`board.toml`, `images/`, `ranges.csv` or `scans/`).
//!
//! The board must be still while a view is taken (the paper's views are static: each view's
//! corners and range are one pose, eqs. 12-14 and 19): a segment counts when the detected
//! corners move less than `still_px` for at least `still_ms`.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod container;
pub mod error;
pub mod import;
pub mod msg;
pub mod pixels;
mod still;
pub mod wire;

pub use container::{Bag, TopicInfo};
pub use error::BagError;
pub use import::{import, ImportOptions, ImportReport, LaserKind, LaserTopic, ViewReport};

/// Is `path` a bag (a ROS 1 / MCAP / sqlite3 file by its first bytes, or a folder with a ROS 2
/// `metadata.yaml`) rather than a dataset folder?
pub fn is_bag(path: &std::path::Path) -> bool {
    if path.is_dir() {
        return path.join("metadata.yaml").is_file() && !path.join("board.toml").is_file();
    }
    let mut head = [0u8; 16];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    let h = &head[..n];
    h.starts_with(b"#ROSBAG") || h.starts_with(b"\x89MCAP") || h.starts_with(b"SQLite format 3\0")
}

/// Parse `COLSxROWSxSQUARE_MM` (inner corners, as in `board.toml`), e.g. `7x5x30`.
pub fn parse_board(s: &str) -> Result<lrfcal::obs::Board, String> {
    let p: Vec<&str> = s.split(['x', 'X']).map(str::trim).collect();
    let bad = || {
        format!("--board '{s}': expected COLSxROWSxSQUARE_MM with COLS, ROWS the INNER corners (e.g. 7x5x30)")
    };
    if p.len() != 3 {
        return Err(bad());
    }
    let cols: usize = p[0].parse().map_err(|_| bad())?;
    let rows: usize = p[1].parse().map_err(|_| bad())?;
    let square_mm: f64 = p[2].parse().map_err(|_| bad())?;
    if cols < 2
        || rows < 2
        || cols > 200
        || rows > 200
        || !(square_mm.is_finite() && square_mm > 0.0)
    {
        return Err(bad());
    }
    Ok(lrfcal::obs::Board {
        cols,
        rows,
        square_mm,
    })
}
