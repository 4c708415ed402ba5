//! Render the Table-2 rig at 1280x1024 (same lens, principal point at the image centre) as a
//! dataset folder, for the issue #3 target "a 12-image 1280x1024 dataset from folder to result":
//! `cargo run --release -p lrfcal --example render_1280 -- /tmp/ds1280 && time lrfcal calibrate /tmp/ds1280`.
use lrfcal::sim::render::{render_dataset, DatasetOptions};
use lrfcal::sim::Rig;

fn main() {
    let dir = std::env::args().nth(1).unwrap_or_else(|| "ds1280".into());
    let r = Rig::table2_1280();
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
