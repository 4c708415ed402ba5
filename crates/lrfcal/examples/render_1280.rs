//! Render the Table-2 rig at 1280x1024 (same lens, principal point at the image centre) as a
//! dataset folder, for the issue #3 target "a 12-image 1280x1024 dataset from folder to result":
//! `cargo run --release -p lrfcal --example render_1280 -- /tmp/ds1280 && time lrfcal calibrate /tmp/ds1280`.
use lrfcal::camera::{Camera, Distortion, Division, Intrinsics};
use lrfcal::sim::render::{render_dataset, DatasetOptions};
use lrfcal::sim::Rig;

fn main() {
    let dir = std::env::args().nth(1).unwrap_or_else(|| "ds1280".into());
    let mut r = Rig::table2();
    r.image_size = [1280, 1024];
    r.camera = Camera {
        intrinsics: Intrinsics::new(850.0, 850.0, 0.0, 640.0, 512.0),
        distortion: Distortion::Division(Division::new([637.0, 508.0], 6.15e-7, 1.6e-13)),
    };
    let opts = DatasetOptions {
        range_noise_mm: 1.0,
        ..DatasetOptions::default()
    };
    match render_dataset(&r, 12, &opts, 1, std::path::Path::new(&dir)) {
        Ok(_) => println!("rendered 12 views into {dir}"),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
