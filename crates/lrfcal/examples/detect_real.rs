//! The front-end on real photos, one thread, against OpenCV's detectors measured on the same
//! images: `cargo run --release -p lrfcal --example detect_real [SET_DIR ...] [-- reps N]`
//! (default: the four sets under `../shared/data` or `$LRFCAL_DATA`; `-v` lists every image).
//!
//! Per set: CPU time per image of the decode (`load_image`) and of `detect_image` (laser
//! invisible), split into the board finder's attempts, the boards found, and the OpenCV figures
//! of [`OPENCV`] (measured with `benches/opencv_ref.py`, see there). The ratio printed is
//! OpenCV classic's time over ours, both decode included; the whole-process figure (start-up
//! and JSON output included) is `taskset -c 0 lrfcal detect SET --laser invisible` (docs/detection.md).
//!
//! Time is the calling thread's CPU time (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`, exact to the
//! microsecond here, where `/proc/thread-self/schedstat` only moves in 4 ms ticks; not inflated by
//! other load on a shared machine), falling back to wall clock where that fails.
use lrfcal::detect::{detect_image, finder, ChessboardDetector, GridMatch, LaserMode};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// OpenCV 5.1.0 (opencv-python-headless from PyPI), one thread, measured on 2026-12-17 with
/// `taskset -c 0 python3 crates/lrfcal/benches/opencv_ref.py /work/shared/data/{opencv-left,giubilato-odd,lcct-3d,vlp16-odd}`:
/// (set, classic findChessboardCorners(ADAPTIVE_THRESH | NORMALIZE_IMAGE) + cornerSubPix ms per
/// image, its boards, findChessboardCornersSB(NORMALIZE | EXHAUSTIVE | ACCURACY) ms per image,
/// its boards), decode (cv2.imread) included.
pub const OPENCV: [(&str, f64, usize, f64, usize); 4] = [
    ("opencv-left", 7.13, 14, 120.98, 14),
    ("giubilato-odd", 31.42, 24, 162.28, 33),
    ("lcct-3d", 4.34, 15, 138.66, 15),
    ("vlp16-odd", 140.78, 20, 1281.10, 18),
];

fn thread_cpu() -> f64 {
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

fn images(dir: &Path) -> Vec<PathBuf> {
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

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let verbose = args.iter().any(|a| a == "-v");
    let reps: usize = args
        .iter()
        .position(|a| a == "reps")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(3);
    let mut sets: Vec<PathBuf> = args
        .iter()
        .filter(|a| Path::new(a).is_dir())
        .map(PathBuf::from)
        .collect();
    if sets.is_empty() {
        let root = std::env::var_os("LRFCAL_DATA")
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
            });
        sets = OPENCV
            .iter()
            .map(|s| root.join(s.0))
            .filter(|p| p.is_dir())
            .collect();
        if sets.is_empty() {
            println!(
                "skipping: no real set under {} (set LRFCAL_DATA)",
                root.display()
            );
            return;
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    pool.install(|| {
        println!("| set | images | decode ms | board finder ms | detect_image ms | ours ms (decode incl.) | OpenCV classic ms | speed | boards ours / classic / SB |");
        println!("|---|---|---|---|---|---|---|---|---|");
        for dir in &sets {
            run_set(dir, reps, verbose);
        }
    });
}

fn run_set(dir: &Path, reps: usize, verbose: bool) {
    let name = dir
        .file_name()
        .and_then(|s| s.to_str())
        .unwrap_or("?")
        .to_string();
    let Ok(text) = std::fs::read_to_string(dir.join("board.toml")) else {
        println!("{name}: no board.toml");
        return;
    };
    let Ok(board) = lrfcal::io::parse_board_toml(&text, &dir.join("board.toml")) else {
        println!("{name}: bad board.toml");
        return;
    };
    let files = images(dir);
    let det = ChessboardDetector::default();
    let (mut t_dec, mut t_find, mut t_det) = (0.0, 0.0, 0.0);
    let mut per_attempt: BTreeMap<&'static str, (usize, f64)> = BTreeMap::new();
    let mut by: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut found = 0;
    for f in &files {
        let (mut dec, mut fnd, mut dt) = (0.0, 0.0, 0.0);
        let mut trail = Vec::new();
        let mut res = "not found";
        for rep in 0..reps {
            let c0 = thread_cpu();
            let Ok(img) = lrfcal::io::load_image(f) else {
                println!("{}: cannot decode", f.display());
                return;
            };
            let c1 = thread_cpu();
            dec += c1 - c0;
            let d = detect_image(&img, &board, LaserMode::Invisible, true, &det);
            let c2 = thread_cpu();
            dt += c2 - c1;
            // the board finder alone, attempt by attempt
            let gray = lrfcal::detect::imgops::is_gray(&img);
            let cg = lrfcal::detect::imgops::Plane::from_rgb(
                &img,
                if gray {
                    [1.0, 0.0, 0.0]
                } else {
                    [0.0, 0.5, 0.5]
                },
            );
            let mut last = thread_cpu();
            let c3 = last;
            let mut tr = |a: &'static str, m: &GridMatch| {
                let now = thread_cpu();
                if rep == 0 {
                    let e = per_attempt.entry(a).or_insert((0, 0.0));
                    e.0 += 1;
                    trail.push(format!(
                        "{a} {:.2} ms {}",
                        (now - last) * 1e3,
                        match m {
                            GridMatch::Full { .. } => "full".to_string(),
                            GridMatch::Mismatch { seen, count } =>
                                format!("{}x{}/{count}", seen.0, seen.1),
                            GridMatch::None => "-".to_string(),
                        }
                    ));
                }
                per_attempt.entry(a).or_insert((0, 0.0)).1 += (now - last) / reps as f64;
                last = now;
            };
            let _ = finder::find_board(&cg, &board, true, &det, Some(&mut tr));
            fnd += thread_cpu() - c3;
            if rep == 0 {
                if let Ok(d) = &d {
                    found += 1;
                    res = d.attempt;
                    *by.entry(d.attempt).or_insert(0) += 1;
                }
            }
        }
        let n = reps as f64;
        t_dec += dec / n;
        t_find += fnd / n;
        t_det += dt / n;
        if verbose {
            println!(
                "  {}: decode {:.2} ms, finder {:.2} ms, detect_image {:.2} ms, {res}; {}",
                f.file_name().and_then(|s| s.to_str()).unwrap_or("?"),
                dec / n * 1e3,
                fnd / n * 1e3,
                dt / n * 1e3,
                trail.join(", ")
            );
        }
    }
    let k = files.len().max(1) as f64;
    let ours = (t_dec + t_det) / k * 1e3;
    let cv = OPENCV.iter().find(|s| s.0 == name);
    println!(
        "| {name} | {} | {:.2} | {:.2} | {:.2} | {ours:.2} | {} | {} | {found} / {} / {} |",
        files.len(),
        t_dec / k * 1e3,
        t_find / k * 1e3,
        t_det / k * 1e3,
        cv.map_or("-".into(), |c| format!("{:.2}", c.1)),
        cv.map_or("-".into(), |c| format!("{:.2}x", c.1 / ours)),
        cv.map_or("-".into(), |c| c.2.to_string()),
        cv.map_or("-".into(), |c| c.4.to_string()),
    );
    let pa: Vec<String> = per_attempt
        .iter()
        .map(|(a, (n, t))| format!("{a}: {n} runs {:.2} ms", t * 1e3))
        .collect();
    println!(
        "  finder time per attempt (sum over the set): {}; boards by attempt: {by:?}",
        pa.join(", ")
    );
}
