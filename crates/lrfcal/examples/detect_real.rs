//! The front-end on real photos, one thread, against OpenCV's detectors measured on the same
//! images: `cargo run --release -p lrfcal --example detect_real [SET_DIR ...] [-- reps N]`
//! (default: the four sets under `../shared/data` or `$LRFCAL_DATA`; `-v` lists every image).
//!
//! Per set: CPU time per image of the decode (`load_image`) and of `detect_image` (laser
//! invisible), split into the board finder's attempts, the boards found, and the OpenCV figures
//! of `benches/opencv_ref.txt` (measured with `benches/opencv_ref.py`, see there). The ratio printed is
//! OpenCV classic's time over ours, both decode included; the whole-process figure (start-up
//! and JSON output included) is `taskset -c 0 lrfcal detect SET --laser invisible` (docs/detection.md).
//!
//! Time is the calling thread's CPU time (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`, exact to the
//! microsecond here, where `/proc/thread-self/schedstat` only moves in 4 ms ticks; not inflated by
//! other load on a shared machine), falling back to wall clock where that fails.
use lrfcal::detect::imgops::Plane;
use lrfcal::detect::{detect_pixels, finder, ChessboardDetector, GridMatch, LaserMode, SpotParams};
use lrfcal::io::Pixels;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[path = "../benches/common/real_sets.rs"]
mod real_sets;
use real_sets::{images, one_thread_pool, opencv_table, thread_cpu};

/// The corner gray the board is searched on and the luminance the corners are fitted on, as
/// `detect_pixels` makes them (laser invisible).
fn planes(img: &Pixels) -> (Plane<'_>, Plane<'_>) {
    match img {
        Pixels::Gray(g) => (Plane::from_gray(g), Plane::from_gray(g)),
        Pixels::Rgb(c) if lrfcal::detect::imgops::is_gray(c) => (
            Plane::from_rgb(c, [1.0, 0.0, 0.0]),
            Plane::from_rgb(c, [1.0, 0.0, 0.0]),
        ),
        Pixels::Rgb(c) => (
            Plane::from_rgb(c, [0.0, 0.5, 0.5]),
            Plane::from_rgb(c, [0.299, 0.587, 0.114]),
        ),
    }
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
        let root = real_sets::data_root();
        sets = opencv_table()
            .iter()
            .map(|s| root.join(&s.0))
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
    let pool = one_thread_pool();
    if args.iter().any(|a| a == "opencv") {
        let rounds: usize = args
            .iter()
            .position(|a| a == "rounds")
            .and_then(|i| args.get(i + 1)?.parse().ok())
            .unwrap_or(3);
        pool.install(|| side_by_side(&sets, reps, rounds));
        return;
    }
    pool.install(|| {
        println!("| set | images | decode ms | board finder ms | sub-pixel ms | gradient ms | detect_image ms | ours ms (decode incl.) | OpenCV classic ms | speed | boards ours / classic / SB |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|");
        for dir in &sets {
            run_set(dir, reps, verbose, true);
        }
    });
}

/// CPU time (user + sys, s) of the terminated children of this process.
fn children_cpu() -> f64 {
    // SAFETY: `ru` is a valid, writable rusage; RUSAGE_CHILDREN is a constant of the platform.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru) } != 0 {
        return f64::NAN;
    }
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    t(ru.ru_utime) + t(ru.ru_stime)
}

/// OpenCV classic on one set through `benches/opencv_ref.py --classic` (ms per image, decode
/// included, interpreter start-up excluded; boards), `None` when python3 / cv2 are missing.
fn opencv_classic(dir: &Path, reps: usize) -> Option<(f64, usize)> {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/opencv_ref.py");
    let out = std::process::Command::new("python3")
        .arg(&script)
        .arg("--classic")
        .arg(dir)
        .env("REPS", reps.to_string())
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.contains("classic "))?;
    let mut it = line.split("classic ").nth(1)?.split_whitespace();
    let ms: f64 = it.next()?.parse().ok()?;
    let boards: usize = it.nth(1)?.parse().ok()?;
    Some((ms, boards))
}

/// `lrfcal detect DIR --laser invisible -q -j 1` as a whole process (CPU ms per image: start-up,
/// dataset scan, decode, detection, JSON output), `None` when the binary is missing or refuses
/// the folder.
fn whole_process(dir: &Path, n: usize) -> Option<f64> {
    let bin = std::env::var_os("LRFCAL_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/release/lrfcal")
        });
    let out = std::env::temp_dir().join(format!("detect_real_{}.json", std::process::id()));
    let c0 = children_cpu();
    let st = std::process::Command::new(&bin)
        .arg("detect")
        .arg(dir)
        .args(["--laser", "invisible", "-q", "-j", "1", "-o"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .ok()?;
    let _ = std::fs::remove_file(&out);
    st.success()
        .then(|| (children_cpu() - c0) * 1e3 / n.max(1) as f64)
}

/// Ours and OpenCV classic side by side, `rounds` times in turn on every set (the machine's load
/// changes both alike): per set the median over the rounds of each, and of their ratio.
fn side_by_side(sets: &[PathBuf], reps: usize, rounds: usize) {
    let med = |v: &mut Vec<f64>| -> f64 {
        v.retain(|x| x.is_finite());
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(f64::total_cmp);
        let k = v.len();
        if k % 2 == 1 {
            v[k / 2]
        } else {
            0.5 * (v[k / 2 - 1] + v[k / 2])
        }
    };
    println!("| set | images | ours in-process ms (decode incl.) | ours whole process ms | OpenCV classic ms | speed in-process | speed whole process | boards ours / classic |");
    println!("|---|---|---|---|---|---|---|---|");
    for dir in sets {
        let n = images(dir).len();
        let (mut ours, mut whole, mut cv, mut r_in, mut r_whole) =
            (vec![], vec![], vec![], vec![], vec![]);
        let (mut found, mut cv_found) = (0, None);
        for _ in 0..rounds {
            let Some((t, f)) = run_set(dir, reps, false, false) else {
                return;
            };
            found = f;
            let w = (0..reps)
                .map(|_| whole_process(dir, n))
                .collect::<Option<Vec<f64>>>()
                .map_or(f64::NAN, |v| v.iter().sum::<f64>() / v.len().max(1) as f64);
            let c = opencv_classic(dir, reps);
            let cms = c.map_or(f64::NAN, |c| c.0);
            cv_found = c.map(|c| c.1).or(cv_found);
            ours.push(t);
            whole.push(w);
            cv.push(cms);
            r_in.push(cms / t);
            r_whole.push(cms / w);
        }
        let name = dir.file_name().and_then(|s| s.to_str()).unwrap_or("?");
        let f2 = |x: f64| {
            if x.is_finite() {
                format!("{x:.2}")
            } else {
                "-".into()
            }
        };
        println!(
            "| {name} | {n} | {} | {} | {} | {}x | {}x | {found} / {} |",
            f2(med(&mut ours)),
            f2(med(&mut whole)),
            f2(med(&mut cv)),
            f2(med(&mut r_in)),
            f2(med(&mut r_whole)),
            cv_found.map_or("-".into(), |c: usize| c.to_string()),
        );
    }
}

/// One set: prints its row (when `print`) and returns (ours ms per image with the decode, boards
/// found); `None` when the set cannot be read.
fn run_set(dir: &Path, reps: usize, verbose: bool, print: bool) -> Option<(f64, usize)> {
    let name = dir
        .file_name()
        .and_then(|s| s.to_str())
        .unwrap_or("?")
        .to_string();
    let Ok(text) = std::fs::read_to_string(dir.join("board.toml")) else {
        println!("{name}: no board.toml");
        return None;
    };
    let Ok(board) = lrfcal::io::parse_board_toml(&text, &dir.join("board.toml")) else {
        println!("{name}: bad board.toml");
        return None;
    };
    let files = images(dir);
    let det = ChessboardDetector::default();
    let (mut t_dec, mut t_find, mut t_det, mut t_sub, mut t_grad) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut per_attempt: BTreeMap<&'static str, (usize, f64)> = BTreeMap::new();
    let mut by: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut found = 0;
    for f in &files {
        let (mut dec, mut fnd, mut dt, mut sub, mut grad) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let mut trail = Vec::new();
        let mut res = "not found";
        for rep in 0..reps {
            let c0 = thread_cpu();
            // as `lrfcal detect --laser invisible` decodes: no colour (a JPEG to its luminance)
            let Ok(img) = lrfcal::io::load_pixels(f, false) else {
                println!("{}: cannot decode", f.display());
                return None;
            };
            let c1 = thread_cpu();
            dec += c1 - c0;
            let d = detect_pixels(
                &img,
                &board,
                LaserMode::Invisible,
                true,
                &det,
                &SpotParams::default(),
            );
            let c2 = thread_cpu();
            dt += c2 - c1;
            if print {
                // the board finder alone, attempt by attempt
                let (cg, luma) = planes(&img);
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
                let raw = finder::find_board(&cg, &board, true, &det, Some(&mut tr));
                let c4 = thread_cpu();
                fnd += c4 - c3;
                // the sub-pixel stage on the luminance (laser invisible), then the gradient
                // second opinion
                if let Ok((raw, _, _)) = raw {
                    let mut r = lrfcal::detect::refine_all(&luma, &board, &raw);
                    let c5 = thread_cpu();
                    lrfcal::detect::gradient::polish(&luma, &mut r.corners, board.cols, None);
                    let c6 = thread_cpu();
                    sub += c5 - c4;
                    grad += c6 - c5;
                }
            }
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
        t_sub += sub / n;
        t_grad += grad / n;
        if verbose {
            println!(
                "  {}: decode {:.2} ms, finder {:.2} ms, sub-pixel {:.2} ms, gradient {:.2} ms, detect_image {:.2} ms, {res}; {}",
                f.file_name().and_then(|s| s.to_str()).unwrap_or("?"),
                dec / n * 1e3,
                fnd / n * 1e3,
                sub / n * 1e3,
                grad / n * 1e3,
                dt / n * 1e3,
                trail.join(", ")
            );
        }
    }
    let k = files.len().max(1) as f64;
    let ours = (t_dec + t_det) / k * 1e3;
    if !print {
        return Some((ours, found));
    }
    let table = opencv_table();
    let cv = table.iter().find(|s| s.0 == name);
    println!(
        "| {name} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {ours:.2} | {} | {} | {found} / {} / {} |",
        files.len(),
        t_dec / k * 1e3,
        t_find / k * 1e3,
        t_sub / k * 1e3,
        t_grad / k * 1e3,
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
    Some((ours, found))
}
