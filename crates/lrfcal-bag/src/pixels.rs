//! Pixel conversions: a decimated gray frame for the still-segment search (cheap, every sampled
//! frame) and the full frame written into the dataset (only the chosen ones).

use crate::msg::RawImage;
use crate::wire::WireError;

/// A gray frame, row-major.
#[derive(Clone, Debug)]
pub struct Gray {
    pub w: usize,
    pub h: usize,
    pub px: Vec<u8>,
}

/// 8-bit value of pixel `(x, y)` channel `c` (16-bit data: the high byte).
#[inline]
fn sample(im: &RawImage, bpp: usize, x: usize, y: usize, c: usize) -> u8 {
    let row = y * im.step as usize;
    if bpp == 2 {
        let i = row + 2 * x;
        if im.big_endian {
            im.data[i]
        } else {
            im.data[i + 1]
        }
    } else {
        im.data[row + x * bpp + c]
    }
}

/// Luminance of pixel `(x, y)` (BT.601 for colour; Bayer sites give their own value).
#[inline]
fn luma(im: &RawImage, enc: Enc, x: usize, y: usize) -> u32 {
    match enc {
        Enc::Mono(bpp) | Enc::Bayer(bpp, _) => sample(im, bpp, x, y, 0) as u32,
        Enc::Color { bpp, r, g, b } => {
            let s = |c| sample(im, bpp, x, y, c) as u32;
            (299 * s(r) + 587 * s(g) + 114 * s(b) + 500) / 1000
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum Enc {
    Mono(usize),
    Color {
        bpp: usize,
        r: usize,
        g: usize,
        b: usize,
    },
    /// bytes per sample, colour of the site (0,0),(1,0),(0,1),(1,1) as 0 = R, 1 = G, 2 = B
    Bayer(usize, [usize; 4]),
}

fn color(bpp: usize, [r, g, b]: [usize; 3]) -> Enc {
    Enc::Color { bpp, r, g, b }
}

fn enc_of(e: &str) -> Result<Enc, WireError> {
    Ok(match e {
        "mono8" | "8UC1" => Enc::Mono(1),
        "mono16" | "16UC1" => Enc::Mono(2),
        // byte offsets of red, green and blue in a pixel of 3 or 4 bytes
        "rgb8" | "8UC3" => color(3, [0, 1, 2]),
        "bgr8" => color(3, [2, 1, 0]),
        "rgba8" | "8UC4" => color(4, [0, 1, 2]),
        "bgra8" => color(4, [2, 1, 0]),
        e if e.starts_with("bayer_") => {
            let bpp = if e.ends_with("16") { 2 } else { 1 };
            let pat = match &e[6..e.len().min(10)] {
                "rggb" => [0, 1, 1, 2],
                "bggr" => [2, 1, 1, 0],
                "gbrg" => [1, 2, 0, 1],
                "grbg" => [1, 0, 2, 1],
                p => return Err(WireError(format!("Bayer pattern '{p}' unknown"))),
            };
            Enc::Bayer(bpp, pat)
        }
        e => return Err(WireError(format!("image encoding '{e}' is not read"))),
    })
}

/// The gray frame decimated by `f` (1 or 2) in each direction by box averaging; a Bayer frame
/// is always averaged over its 2x2 cells (one of each colour).
pub fn decimated_gray(im: &RawImage, f: usize) -> Result<Gray, WireError> {
    let enc = enc_of(&im.encoding)?;
    let f = if matches!(enc, Enc::Bayer(..)) {
        2
    } else {
        f.max(1)
    };
    let (w, h) = (im.width as usize / f, im.height as usize / f);
    let mut px = Vec::with_capacity(w * h);
    if f == 1 {
        for y in 0..h {
            for x in 0..w {
                px.push(luma(im, enc, x, y) as u8);
            }
        }
    } else if let Enc::Mono(1) | Enc::Bayer(1, _) = enc {
        // the hot path of the benchmark: 8-bit single channel, f x f boxes summed row by row
        let st = im.step as usize;
        let mut acc = vec![0u32; w];
        let half = (f * f / 2) as u32;
        for y in 0..h {
            acc.fill(0);
            for dy in 0..f {
                let r = (f * y + dy) * st;
                let row = &im.data[r..r + f * w];
                for (a, c) in acc.iter_mut().zip(row.chunks_exact(f)) {
                    *a += c.iter().map(|&v| v as u32).sum::<u32>();
                }
            }
            px.extend(acc.iter().map(|&a| ((a + half) / (f * f) as u32) as u8));
        }
    } else {
        for y in 0..h {
            for x in 0..w {
                let mut s = 0;
                for dy in 0..f {
                    for dx in 0..f {
                        s += luma(im, enc, f * x + dx, f * y + dy);
                    }
                }
                px.push(((s + (f * f / 2) as u32) / (f * f) as u32) as u8);
            }
        }
    }
    Ok(Gray { w, h, px })
}

/// The full frame for the dataset: gray for mono, RGB for colour, RGB by bilinear demosaicing
/// (each colour averaged over the sites of that colour in the 3x3 neighbourhood, so no shift) for
/// Bayer.
pub fn full_image(im: &RawImage) -> Result<image::DynamicImage, WireError> {
    let enc = enc_of(&im.encoding)?;
    let (w, h) = (im.width as usize, im.height as usize);
    let bad = || WireError("pixel buffer of the wrong size".into());
    Ok(match enc {
        Enc::Mono(bpp) => {
            let mut px = Vec::with_capacity(w * h);
            for y in 0..h {
                for x in 0..w {
                    px.push(sample(im, bpp, x, y, 0));
                }
            }
            image::DynamicImage::ImageLuma8(
                image::GrayImage::from_raw(w as u32, h as u32, px).ok_or_else(bad)?,
            )
        }
        Enc::Color { bpp, r, g, b } => {
            let mut px = Vec::with_capacity(3 * w * h);
            for y in 0..h {
                for x in 0..w {
                    px.extend_from_slice(&[
                        sample(im, bpp, x, y, r),
                        sample(im, bpp, x, y, g),
                        sample(im, bpp, x, y, b),
                    ]);
                }
            }
            image::DynamicImage::ImageRgb8(
                image::RgbImage::from_raw(w as u32, h as u32, px).ok_or_else(bad)?,
            )
        }
        Enc::Bayer(bpp, pat) => {
            let site = |x: usize, y: usize| pat[(x & 1) + 2 * (y & 1)];
            let mut px = Vec::with_capacity(3 * w * h);
            for y in 0..h {
                for x in 0..w {
                    let mut s = [0u32; 3];
                    let mut n = [0u32; 3];
                    for yy in y.saturating_sub(1)..(y + 2).min(h) {
                        for xx in x.saturating_sub(1)..(x + 2).min(w) {
                            let c = site(xx, yy);
                            s[c] += sample(im, bpp, xx, yy, 0) as u32;
                            n[c] += 1;
                        }
                    }
                    for c in 0..3 {
                        px.push((s[c] + n[c] / 2).checked_div(n[c]).unwrap_or(0) as u8);
                    }
                }
            }
            image::DynamicImage::ImageRgb8(
                image::RgbImage::from_raw(w as u32, h as u32, px).ok_or_else(bad)?,
            )
        }
    })
}

/// Gray of a decoded (compressed) image, decimated by `f`.
pub fn gray_of_dynamic(img: &image::DynamicImage, f: usize) -> Gray {
    let g = img.to_luma8();
    let (w0, h0) = (g.width() as usize, g.height() as usize);
    let f = f.max(1);
    let (w, h) = (w0 / f, h0 / f);
    let raw = g.as_raw();
    let mut px = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let mut s = 0u32;
            for dy in 0..f {
                for dx in 0..f {
                    s += raw[(f * y + dy) * w0 + f * x + dx] as u32;
                }
            }
            px.push(((s + (f * f / 2) as u32) / (f * f) as u32) as u8);
        }
    }
    Gray { w, h, px }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4x2 test pattern of distinct RGB values.
    fn rgb(x: usize, y: usize) -> [u8; 3] {
        [
            (10 + 40 * x + y) as u8,
            (20 + 30 * y + x) as u8,
            (200 - 20 * x - y) as u8,
        ]
    }

    fn raw<'a>(enc: &str, bpp: usize, big_endian: bool, data: &'a [u8]) -> RawImage<'a> {
        RawImage {
            stamp_ns: 0,
            width: 4,
            height: 2,
            encoding: enc.into(),
            big_endian,
            step: (4 * bpp) as u32,
            data,
        }
    }

    /// Every colour layout that sensor_msgs/Image names for us gives the same RGB frame, and its
    /// gray is BT.601 luminance of it.
    #[test]
    fn every_colour_encoding_gives_the_same_rgb_and_luma() {
        for (enc, bpp, order) in [
            ("rgb8", 3, [0, 1, 2]),
            ("bgr8", 3, [2, 1, 0]),
            ("rgba8", 4, [0, 1, 2]),
            ("bgra8", 4, [2, 1, 0]),
        ] {
            let mut data = vec![0u8; 8 * bpp];
            for y in 0..2 {
                for x in 0..4 {
                    let p = rgb(x, y);
                    let i = (y * 4 + x) * bpp;
                    for c in 0..3 {
                        data[i + c] = p[order[c]];
                    }
                    if bpp == 4 {
                        data[i + 3] = 255;
                    }
                }
            }
            let im = raw(enc, bpp, false, &data);
            let full = full_image(&im).unwrap().to_rgb8();
            let g = decimated_gray(&im, 1).unwrap();
            for y in 0..2 {
                for x in 0..4 {
                    let p = rgb(x, y);
                    assert_eq!(
                        full.get_pixel(x as u32, y as u32).0,
                        p,
                        "{enc} at ({x},{y})"
                    );
                    let l =
                        (299 * p[0] as u32 + 587 * p[1] as u32 + 114 * p[2] as u32 + 500) / 1000;
                    assert_eq!(g.px[y * 4 + x] as u32, l, "{enc} luma at ({x},{y})");
                }
            }
        }
    }

    /// mono16 keeps the high byte in either byte order; decimation by 2 averages 2x2 boxes.
    #[test]
    fn mono16_in_both_byte_orders_and_decimation() {
        let vals: Vec<u16> = (0..8).map(|i| 1000 + 7000 * i as u16).collect();
        for big in [false, true] {
            let data: Vec<u8> = vals
                .iter()
                .flat_map(|v| {
                    if big {
                        v.to_be_bytes()
                    } else {
                        v.to_le_bytes()
                    }
                })
                .collect();
            let im = raw("mono16", 2, big, &data);
            let full = full_image(&im).unwrap().to_luma8();
            for (i, v) in vals.iter().enumerate() {
                assert_eq!(
                    full.as_raw()[i],
                    (v >> 8) as u8,
                    "big endian {big}, pixel {i}"
                );
            }
            let g = decimated_gray(&im, 2).unwrap();
            assert_eq!((g.w, g.h), (2, 1));
            let hi = |i: usize| (vals[i] >> 8) as u32;
            assert_eq!(g.px[0] as u32, (hi(0) + hi(1) + hi(4) + hi(5) + 2) / 4);
        }
    }

    /// A Bayer frame demosaics to the colour of a flat scene at every pixel (no shift), for each
    /// of the four patterns; an unknown pattern and an unknown encoding are errors, not panics.
    #[test]
    fn bayer_patterns_demosaic_a_flat_scene_and_unknown_ones_are_errors() {
        let scene = [180u8, 90, 30];
        for (enc, pat) in [
            ("bayer_rggb8", [0, 1, 1, 2]),
            ("bayer_bggr8", [2, 1, 1, 0]),
            ("bayer_gbrg8", [1, 2, 0, 1]),
            ("bayer_grbg8", [1, 0, 2, 1]),
        ] {
            let data: Vec<u8> = (0..8)
                .map(|i| scene[pat[((i % 4) & 1) + 2 * ((i / 4) & 1)]])
                .collect();
            let full = full_image(&raw(enc, 1, false, &data)).unwrap().to_rgb8();
            for p in full.pixels() {
                assert_eq!(p.0, scene, "{enc}");
            }
        }
        assert!(full_image(&raw("bayer_xxxx8", 1, false, &[0; 8])).is_err());
        assert!(decimated_gray(&raw("yuv422", 2, false, &[0; 16]), 1).is_err());
    }
}
