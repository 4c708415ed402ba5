//! Decode cost per image of one set, per way of decoding (thread CPU ms per image, one thread):
//! `cargo run --release -p lrfcal --example detect_decode -- SET_DIR [reps N]`.
//! `load_image` (RGB8, what the spot needs), `load_pixels(colour = true)` and
//! `load_pixels(colour = false)` (what `lrfcal detect --laser invisible` does: a JPEG to its
//! luminance only), and which kind of image the latter gives.
use std::path::{Path, PathBuf};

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
        f64::NAN
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let reps: usize = args
        .iter()
        .position(|a| a == "reps")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(5);
    let Some(dir) = args
        .iter()
        .find(|a| Path::new(a).is_dir())
        .map(PathBuf::from)
    else {
        println!("usage: detect_decode SET_DIR [reps N]");
        return;
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("images"))
        .map(|rd| rd.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    files.retain(|p| {
        matches!(
            p.extension().and_then(|e| e.to_str()),
            Some("png" | "jpg" | "jpeg")
        )
    });
    files.sort();
    if files.is_empty() {
        println!("{}: no images", dir.display());
        return;
    }
    let n = (files.len() * reps) as f64;
    let time = |f: &dyn Fn(&Path) -> bool| {
        let t0 = thread_cpu();
        let mut ok = 0;
        for _ in 0..reps {
            ok += files.iter().filter(|p| f(p)).count();
        }
        ((thread_cpu() - t0) * 1e3 / n, ok / reps)
    };
    let (t_rgb, _) = time(&|p| lrfcal::io::load_image(p).is_ok());
    let (t_col, _) = time(&|p| lrfcal::io::load_pixels(p, true).is_ok());
    let (t_gray, ngray) = time(&|p| {
        matches!(
            lrfcal::io::load_pixels(p, false),
            Ok(lrfcal::io::Pixels::Gray(_))
        )
    });
    println!(
        "{}: {} images; load_image {t_rgb:.3} ms, load_pixels(colour) {t_col:.3} ms, \
         load_pixels(no colour) {t_gray:.3} ms ({ngray} of them gray)",
        dir.display(),
        files.len()
    );
}
