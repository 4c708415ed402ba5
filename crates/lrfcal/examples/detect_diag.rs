use lrfcal::detect::{imgops, ChessboardDetector, Detector};
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    for p in &args {
        let img = image::open(p).unwrap().to_rgb8();
        let (w, h) = (img.width() as usize, img.height() as usize);
        let cg = imgops::Plane::from_rgb(&img, [0.0, 0.5, 0.5]);
        let g8 = cg.to_u8();
        for th in [15.0f32] {
            let det = ChessboardDetector::with_threshold(th);
            for (name, buf, f) in [
                ("1x", g8.clone(), 1usize),
                ("1x-st", imgops::stretch(&g8), 1),
                ("2x", imgops::upscale2(&g8, w, h), 2),
                ("1x-eq", imgops::equalize(&g8), 1),
                ("2x-eq", imgops::upscale2(&imgops::equalize(&g8), w, h), 2),
                ("1x-lc8", imgops::local_contrast(&g8, w, h, 8), 1),
                ("1x-lc16", imgops::local_contrast(&g8, w, h, 16), 1),
                (
                    "2x-lc8",
                    imgops::upscale2(&imgops::local_contrast(&g8, w, h, 8), w, h),
                    2,
                ),
                (
                    "2x-lc16",
                    imgops::upscale2(&imgops::local_contrast(&g8, w, h, 16), w, h),
                    2,
                ),
                (
                    "4x",
                    imgops::upscale2(&imgops::upscale2(&g8, w, h), 2 * w, 2 * h),
                    4,
                ),
                ("1x-gam", imgops::gamma(&imgops::stretch(&g8), 2.2), 1),
                ("1x-gam.5", imgops::gamma(&imgops::stretch(&g8), 0.5), 1),
            ] {
                let t = std::time::Instant::now();
                let g = det.grid(&buf, w * f, h * f);
                let (mut u0, mut u1, mut v0, mut v1) = (99, -99, 99, -99);
                for c in &g {
                    u0 = u0.min(c.u);
                    u1 = u1.max(c.u);
                    v0 = v0.min(c.v);
                    v1 = v1.max(c.v);
                }
                println!(
                    "{p} th={th} {name}: {} corners, u {u0}..{u1} v {v0}..{v1}  {:.1} ms",
                    g.len(),
                    t.elapsed().as_secs_f64() * 1e3
                );
            }
        }
    }
}
