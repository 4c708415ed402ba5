//! Shared by the real-photo bench (`benches/detect.rs`) and the detection examples
//! (`detect_real`, `detect_decode`, `detect_cpu`): where the real sets are, their image files,
//! OpenCV's reference figures and the calling thread's CPU clock. Included with `#[path]`, so
//! each user takes what it needs.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// OpenCV's figures measured on the real sets (`benches/opencv_ref.txt`: the date, load and
/// command are in its header): (set, classic findChessboardCorners(ADAPTIVE_THRESH |
/// NORMALIZE_IMAGE) + cornerSubPix ms per image, its boards, findChessboardCornersSB(NORMALIZE |
/// EXHAUSTIVE | ACCURACY) ms per image, its boards), decode (cv2.imread) included.
pub fn opencv_table() -> Vec<(String, f64, usize, f64, usize)> {
    include_str!("../opencv_ref.txt")
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            Some((
                f.first()?.to_string(),
                f.get(1)?.parse().ok()?,
                f.get(2)?.parse().ok()?,
                f.get(3)?.parse().ok()?,
                f.get(4)?.parse().ok()?,
            ))
        })
        .collect()
}

/// The real data folder: `$LRFCAL_DATA`, else `../shared/data` beside the workspace.
pub fn data_root() -> PathBuf {
    std::env::var_os("LRFCAL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

/// The PNG / JPEG files under `SET/images`, sorted; empty when there are none.
pub fn images(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join("images"))
        .map(|rd| rd.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    v.retain(|p| {
        matches!(
            p.extension().and_then(|e| e.to_str()),
            Some("png" | "jpg" | "jpeg")
        )
    });
    v.sort();
    v
}

/// CPU seconds of the calling thread (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`, exact to the
/// microsecond, not inflated by other load on a shared machine); wall clock since the first call
/// where that clock fails.
pub fn thread_cpu() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant of the platform.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc == 0 {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        use std::sync::OnceLock;
        static T0: OnceLock<std::time::Instant> = OnceLock::new();
        T0.get_or_init(std::time::Instant::now)
            .elapsed()
            .as_secs_f64()
    }
}

/// A rayon pool of one thread, so that every figure means "one core".
pub fn one_thread_pool() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool")
}
