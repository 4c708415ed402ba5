//! Decode cost per image of one set, per way of decoding (thread CPU ms per image, one thread):
//! `cargo run --release -p lrfcal --example detect_decode -- SET_DIR [reps N]`.
//! `load_image` (RGB8, what the spot needs), `load_pixels(colour = true)` and
//! `load_pixels(colour = false)` (what `lrfcal detect --laser invisible` does: a JPEG to its
//! luminance only), and which kind of image the latter gives.
use std::path::{Path, PathBuf};

#[path = "../benches/common/real_sets.rs"]
mod real_sets;
use real_sets::thread_cpu;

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
    let files = real_sets::images(&dir);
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
