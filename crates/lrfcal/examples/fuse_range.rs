//! Fuse a range reading with an image point: the scale-recovery use case of the paper's
//! introduction. A monocular camera knows only the *direction* to a pixel; the range finder gives
//! the distance to one point. With the calibration both live in the camera frame, so the laser
//! point fixes the scale of a plane through it (here: fronto-parallel to the camera, the simplest
//! assumption; with a known surface normal use that plane instead), and any pixel's ray meets that
//! plane at a metric 3-D point.
//!
//! ```text
//! cargo run --release -p lrfcal --example fuse_range -- result.json 480 700,420
//! ```
//! Without arguments it calibrates a simulated Table-2 rig first and uses that.

use lrfcal::Calibration;
use nalgebra::{Vector2, Vector3};

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cal: Calibration = match args.first() {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
            serde_json::from_str(&text)
                .map_err(|e| format!("{path} is not an lrfcal result: {e}"))?
        }
        None => {
            eprintln!("no result file given: calibrating a simulated Table-2 rig");
            let (obs, _) = lrfcal::sim::Rig::table2()
                .simulate(12, lrfcal::sim::Noise::new(0.5, 0.5, 1.0), 1, false)
                .ok_or("simulation failed")?;
            lrfcal::calibrate(&obs, &Default::default()).map_err(|e| e.to_string())?
        }
    };
    let range: f64 = match args.get(1) {
        Some(s) => s
            .parse()
            .map_err(|_| format!("range '{s}' is not a number"))?,
        None => 480.0,
    };
    let pixel: Vector2<f64> = match args.get(2) {
        Some(s) => {
            let v: Vec<f64> = s.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            if v.len() != 2 {
                return Err(format!("pixel '{s}': expected U,V"));
            }
            Vector2::new(v[0], v[1])
        }
        None => Vector2::new(700.0, 420.0),
    };
    let laser = cal.laser.as_ref().ok_or("this calibration has no laser")?;
    if range < laser.range_span_mm[0] || range > laser.range_span_mm[1] {
        eprintln!(
            "warning: range {range} mm is outside the calibrated span {:.0}-{:.0} mm",
            laser.range_span_mm[0], laser.range_span_mm[1]
        );
    }
    // 1. the laser point in the camera frame, and where its spot appears
    let p = cal.laser_point(range).ok_or("no laser point")?;
    println!(
        "laser point at {range} mm: ({:.2}, {:.2}, {:.2}) mm",
        p.x, p.y, p.z
    );
    if let Some(s) = cal.spot_pixel(range) {
        println!("its spot in the image: ({:.2}, {:.2}) px", s.x, s.y);
    }
    // 2. the ray of the image point (through the division model, closed form)
    let ray = cal.ray(&pixel).ok_or("pixel outside the lens model")?;
    // 3. intersect with the plane through the laser point, facing the camera (normal = z)
    let n = Vector3::z();
    let denom = ray.dot(&n);
    if denom.abs() < 1e-9 {
        return Err("ray parallel to the plane".into());
    }
    let t = p.dot(&n) / denom;
    let x = ray * t;
    println!(
        "pixel ({}, {}) -> ray ({:.5}, {:.5}, {:.5}) -> 3-D point ({:.2}, {:.2}, {:.2}) mm, {:.2} mm from the laser point",
        pixel.x,
        pixel.y,
        ray.x,
        ray.y,
        ray.z,
        x.x,
        x.y,
        x.z,
        (x - p).norm()
    );
    Ok(())
}
