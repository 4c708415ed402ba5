//! The detector on arbitrary small images. Input: 2 bytes width, height (16..=80 px), 1 byte
//! board size / laser mode, then pixel bytes (grey, repeated to fill). Inputs starting with the
//! PNG or JPEG signature are decoded instead (with memory limits, as a dataset image would be),
//! exercising the decoders on truncated and corrupt files.
#![no_main]
use libfuzzer_sys::fuzz_target;
use lrfcal::detect::{detect_image, ChessboardDetector, LaserMode};
use lrfcal::Board;
use std::sync::OnceLock;

fn detector() -> &'static ChessboardDetector {
    static D: OnceLock<ChessboardDetector> = OnceLock::new();
    D.get_or_init(ChessboardDetector::default)
}

fuzz_target!(|data: &[u8]| {
    let img = if data.starts_with(b"\x89PNG") || data.starts_with(b"\xff\xd8") {
        let Ok(mut r) = image::ImageReader::new(std::io::Cursor::new(data)).with_guessed_format()
        else {
            return;
        };
        let mut lim = image::Limits::default();
        lim.max_image_width = Some(256);
        lim.max_image_height = Some(256);
        lim.max_alloc = Some(8 << 20);
        r.limits(lim);
        match r.decode() {
            Ok(i) => i.into_rgb8(),
            Err(_) => return,
        }
    } else {
        if data.len() < 4 {
            return;
        }
        let w = 16 + data[0] as u32 % 65;
        let h = 16 + data[1] as u32 % 65;
        let px = &data[3..];
        if px.is_empty() {
            return;
        }
        image::RgbImage::from_fn(w, h, |x, y| {
            let g = px[((y * w + x) as usize) % px.len()];
            image::Rgb([g, g, g])
        })
    };
    let sel = data.get(2).copied().unwrap_or(0);
    let board = Board {
        cols: 3 + (sel % 4) as usize,
        rows: 3 + ((sel >> 2) % 3) as usize,
        square_mm: 10.0,
    };
    let laser = if sel & 0x40 != 0 {
        LaserMode::Invisible
    } else {
        LaserMode::Auto
    };
    let _ = detect_image(&img, &board, laser, sel & 0x80 != 0, detector());
});
