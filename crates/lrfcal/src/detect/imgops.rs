//! Small image operations of the front-end: channel extraction, x2 upscaling, contrast stretch.

/// A single-channel float image, row-major; pixel (0, 0) is the centre of the top-left pixel.
#[derive(Clone, Debug)]
pub struct Plane {
    pub w: usize,
    pub h: usize,
    pub data: Vec<f32>,
}

impl Plane {
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.w + x]
    }

    /// Channel mix `a R + b G + c B` of an RGB image.
    pub fn from_rgb(img: &image::RgbImage, wts: [f32; 3]) -> Self {
        let (w, h) = (img.width() as usize, img.height() as usize);
        let data = img
            .as_raw()
            .chunks_exact(3)
            .map(|p| wts[0] * p[0] as f32 + wts[1] * p[1] as f32 + wts[2] * p[2] as f32)
            .collect();
        Self { w, h, data }
    }

    pub fn to_u8(&self) -> Vec<u8> {
        self.data
            .iter()
            .map(|v| v.round().clamp(0.0, 255.0) as u8)
            .collect()
    }

    /// Mean over the pixels within `r` of `(x, y)` (clipped to the image); `None` if none.
    pub fn disc_mean(&self, x: f64, y: f64, r: f64) -> Option<f64> {
        let (x0, x1) = (
            (x - r).floor().max(0.0) as i64,
            (x + r).ceil().min(self.w as f64 - 1.0) as i64,
        );
        let (y0, y1) = (
            (y - r).floor().max(0.0) as i64,
            (y + r).ceil().min(self.h as f64 - 1.0) as i64,
        );
        let (mut s, mut n) = (0.0, 0usize);
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                if (xx as f64 - x).powi(2) + (yy as f64 - y).powi(2) <= r * r {
                    s += self.at(xx as usize, yy as usize) as f64;
                    n += 1;
                }
            }
        }
        (n > 0).then(|| s / n as f64)
    }
}

/// True if the three channels of (almost) every pixel agree: a gray image stored as RGB.
pub fn is_gray(img: &image::RgbImage) -> bool {
    img.as_raw()
        .chunks_exact(3)
        .step_by(7)
        .all(|p| p[0].abs_diff(p[1]) <= 2 && p[1].abs_diff(p[2]) <= 2)
}

/// Bilinear x2 upscale of an 8-bit image, pixel-centre convention: output pixel `U` samples
/// input position `(U + 0.5) / 2 - 0.5`.
pub fn upscale2(src: &[u8], w: usize, h: usize) -> Vec<u8> {
    let (ow, oh) = (2 * w, 2 * h);
    let mut out = vec![0u8; ow * oh];
    let coord = |o: usize, n: usize| -> (usize, usize, f32) {
        let x = ((o as f32 + 0.5) * 0.5 - 0.5).max(0.0);
        let x0 = (x.floor() as usize).min(n - 1);
        let x1 = (x0 + 1).min(n - 1);
        (x0, x1, x - x0 as f32)
    };
    for oy in 0..oh {
        let (y0, y1, fy) = coord(oy, h);
        for ox in 0..ow {
            let (x0, x1, fx) = coord(ox, w);
            let p = |x: usize, y: usize| src[y * w + x] as f32;
            let v = (1.0 - fy) * ((1.0 - fx) * p(x0, y0) + fx * p(x1, y0))
                + fy * ((1.0 - fx) * p(x0, y1) + fx * p(x1, y1));
            out[oy * ow + ox] = v.round() as u8;
        }
    }
    out
}

/// Stretch the 1st..99th percentile to 0..255.
pub fn stretch(src: &[u8]) -> Vec<u8> {
    let mut hist = [0usize; 256];
    src.iter().for_each(|&v| hist[v as usize] += 1);
    let n = src.len().max(1);
    let pct = |q: f64| {
        let target = (q * n as f64) as usize;
        let mut acc = 0;
        for (i, c) in hist.iter().enumerate() {
            acc += c;
            if acc > target {
                return i as f32;
            }
        }
        255.0
    };
    let (lo, hi) = (pct(0.01), pct(0.99));
    if hi - lo < 4.0 {
        return src.to_vec();
    }
    let s = 255.0 / (hi - lo);
    src.iter()
        .map(|&v| ((v as f32 - lo) * s).round().clamp(0.0, 255.0) as u8)
        .collect()
}

/// Gamma curve `255 (v / 255)^g` (g > 1 darkens, spreading overexposed bright boards).
pub fn gamma(src: &[u8], g: f32) -> Vec<u8> {
    let lut: Vec<u8> = (0..256)
        .map(|v| (255.0 * (v as f32 / 255.0).powf(g)).round() as u8)
        .collect();
    src.iter().map(|&v| lut[v as usize]).collect()
}

/// 2x2 box downsampling (output pixel `U` covers input `2U, 2U + 1`, i.e. input position
/// `2U + 0.5`).
pub fn downsample2(src: &[u8], w: usize, h: usize) -> (Vec<u8>, usize, usize) {
    let (ow, oh) = (w / 2, h / 2);
    let mut out = vec![0u8; ow * oh];
    for y in 0..oh {
        for x in 0..ow {
            let s = src[2 * y * w + 2 * x] as u32
                + src[2 * y * w + 2 * x + 1] as u32
                + src[(2 * y + 1) * w + 2 * x] as u32
                + src[(2 * y + 1) * w + 2 * x + 1] as u32;
            out[y * ow + x] = ((s + 2) / 4) as u8;
        }
    }
    (out, ow, oh)
}
