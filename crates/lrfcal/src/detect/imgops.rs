//! Small image operations of the front-end: channel extraction, x2 upscaling, contrast stretch.

/// A single-channel view `a R + b G + c B` of an RGB image, computed per pixel on access (the
/// refinement and the spot fit only read small windows, so converting the whole image to a float
/// plane first cost more than all of the fits), or of an 8-bit gray image ([`Plane::from_gray`]:
/// one byte a pixel, no weights); pixel (0, 0) is the centre of the top-left pixel.
#[derive(Clone, Copy, Debug)]
pub struct Plane<'a> {
    /// Width (px).
    pub w: usize,
    /// Height (px).
    pub h: usize,
    rgb: &'a [u8],
    wts: [f32; 3],
    /// Bytes per pixel: 3 (an RGB mix) or 1 (gray, `wts` unused).
    step: usize,
}

impl<'a> Plane<'a> {
    #[inline]
    /// Gray value at pixel `(x, y)` (the weighted channel mix for RGB; no bounds check beyond the slice's).
    pub fn at(&self, x: usize, y: usize) -> f32 {
        if self.step == 1 {
            return self.rgb[y * self.w + x] as f32;
        }
        let i = 3 * (y * self.w + x);
        let p = &self.rgb[i..i + 3];
        self.wts[0] * p[0] as f32 + self.wts[1] * p[1] as f32 + self.wts[2] * p[2] as f32
    }

    /// An 8-bit gray image as it is (a view; nothing is converted).
    pub fn from_gray(img: &'a image::GrayImage) -> Self {
        Self::from_gray_raw(img.as_raw(), img.width() as usize, img.height() as usize)
    }

    /// 8-bit gray pixels, row-major `w x h` (a view); fewer than `w * h` bytes give a plane of
    /// the rows that are complete.
    pub fn from_gray_raw(px: &'a [u8], w: usize, h: usize) -> Self {
        let h = px.len().checked_div(w).map_or(0, |n| h.min(n));
        Self {
            w,
            h,
            rgb: px,
            wts: [1.0, 0.0, 0.0],
            step: 1,
        }
    }

    /// True for a view of a gray image ([`Plane::from_gray`]).
    pub fn is_gray_plane(&self) -> bool {
        self.step == 1
    }

    /// Channel mix `a R + b G + c B` of an RGB image (a view; nothing is converted).
    pub fn from_rgb(img: &'a image::RgbImage, wts: [f32; 3]) -> Self {
        let (w, h) = (img.width() as usize, img.height() as usize);
        Self {
            w,
            h,
            rgb: img.as_raw(),
            wts,
            step: 3,
        }
    }

    /// The whole plane rounded to 8 bits.
    pub fn to_u8(&self) -> Vec<u8> {
        if self.step == 1 {
            return self.rgb[..self.w * self.h].to_vec();
        }
        let wts = self.wts;
        self.rgb
            .chunks_exact(3)
            .map(|p| to_u8(wts[0] * p[0] as f32 + wts[1] * p[1] as f32 + wts[2] * p[2] as f32))
            .collect()
    }

    /// `downsample2(&self.to_u8(), w, h)` in one pass, without the full-resolution copy (integer
    /// arithmetic for the two mixes the detector uses, `(G + B) / 2` and `R`: same rounding).
    pub fn to_u8_half(&self) -> (Vec<u8>, usize, usize) {
        if self.step == 1 {
            return downsample2(&self.rgb[..self.w * self.h], self.w, self.h);
        }
        let wts = self.wts;
        if wts == [0.0, 0.5, 0.5] {
            self.half_with(|p| (p[1] as u32 + p[2] as u32 + 1) >> 1)
        } else if wts == [1.0, 0.0, 0.0] {
            self.half_with(|p| p[0] as u32)
        } else {
            self.half_with(|p| {
                to_u8(wts[0] * p[0] as f32 + wts[1] * p[1] as f32 + wts[2] * p[2] as f32) as u32
            })
        }
    }

    #[inline(always)]
    fn half_with(&self, gray: impl Fn(&[u8]) -> u32) -> (Vec<u8>, usize, usize) {
        let (w, ow, oh) = (self.w, self.w / 2, self.h / 2);
        let mut out = vec![0u8; ow * oh];
        for (y, orow) in out.chunks_exact_mut(ow.max(1)).enumerate().take(oh) {
            let r0 = &self.rgb[6 * y * w..6 * y * w + 6 * ow];
            let r1 = &self.rgb[(6 * y + 3) * w..(6 * y + 3) * w + 6 * ow];
            for ((o, a), b) in orow
                .iter_mut()
                .zip(r0.chunks_exact(6))
                .zip(r1.chunks_exact(6))
            {
                let s = gray(&a[..3]) + gray(&a[3..]) + gray(&b[..3]) + gray(&b[3..]);
                *o = ((s + 2) / 4) as u8;
            }
        }
        (out, ow, oh)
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
/// Every 7th pixel is compared (`chunks_exact(21)`: one pixel per chunk, plus the remainder's
/// first; the same pixels as `chunks_exact(3).step_by(7)`, whose iterator cost 0.1-0.2 ms on a
/// 640x480 gray view).
pub fn is_gray(img: &image::RgbImage) -> bool {
    let ok = |p: &[u8]| p[0].abs_diff(p[1]) <= 2 && p[1].abs_diff(p[2]) <= 2;
    let c = img.as_raw().chunks_exact(21);
    let rest = c.remainder();
    c.into_iter().all(ok) && (rest.len() < 3 || ok(rest))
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
            out[oy * ow + ox] = to_u8(v);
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
    src.iter().map(|&v| to_u8((v as f32 - lo) * s)).collect()
}

/// Gamma curve `255 (v / 255)^g` (g > 1 darkens, spreading overexposed bright boards).
pub fn gamma(src: &[u8], g: f32) -> Vec<u8> {
    let lut: Vec<u8> = (0..256)
        .map(|v| (255.0 * (v as f32 / 255.0).powf(g)).round() as u8)
        .collect();
    src.iter().map(|&v| lut[v as usize]).collect()
}

/// A function that runs its portable body compiled for AVX2 where the CPU has it, else as
/// compiled for the baseline: `avx2_dispatch! { /// docs  pub fn name(a: A, ..) -> R = body; }`
/// defines `name`, which calls `body` (an `#[inline(always)]` function, so each variant gets
/// its own copy of it) through a `#[target_feature(enable = "avx2")]` wrapper when
/// `is_x86_feature_detected!("avx2")`. The same operations either way; for integer code, or
/// float code without reassociation, the same result to the bit (each user's test compares the
/// two).
macro_rules! avx2_dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($a:ident: $t:ty),* $(,)?) -> $ret:ty = $body:ident;) => {
        $(#[$m])*
        $vis fn $name($($a: $t),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn avx2($($a: $t),*) -> $ret {
                    $body($($a),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2 (checked just above), all `avx2` requires.
                    return unsafe { avx2($($a),*) };
                }
            }
            $body($($a),*)
        }
    };
}
pub(crate) use avx2_dispatch;

avx2_dispatch! {
    /// 2x2 box downsampling (output pixel `U` covers input `2U, 2U + 1`, i.e. input position
    /// `2U + 0.5`); integer arithmetic, the same bytes with or without AVX2.
    pub fn downsample2(src: &[u8], w: usize, h: usize) -> (Vec<u8>, usize, usize) = downsample2_impl;
}

/// The body of [`downsample2`] (inlined into each compiled variant).
#[inline(always)]
fn downsample2_impl(src: &[u8], w: usize, h: usize) -> (Vec<u8>, usize, usize) {
    let (ow, oh) = (w / 2, h / 2);
    let mut out = vec![0u8; ow * oh];
    for (y, orow) in out.chunks_exact_mut(ow.max(1)).enumerate().take(oh) {
        let r0 = &src[2 * y * w..2 * y * w + 2 * ow];
        let r1 = &src[(2 * y + 1) * w..(2 * y + 1) * w + 2 * ow];
        for ((o, a), b) in orow
            .iter_mut()
            .zip(r0.chunks_exact(2))
            .zip(r1.chunks_exact(2))
        {
            let s = a[0] as u32 + a[1] as u32 + b[0] as u32 + b[1] as u32;
            *o = ((s + 2) / 4) as u8;
        }
    }
    (out, ow, oh)
}

/// Round to the nearest 8-bit level, clamped (`as` saturates; no libm call).
#[inline]
pub fn to_u8(v: f32) -> u8 {
    (v + 0.5) as u8
}

/// `tanh` through one `exp` (glibc's `tanh` is about 3x slower); absolute error < 1e-15, exactly +-1
/// beyond |x| = 19.
#[inline]
pub fn tanh_fast(x: f64) -> f64 {
    if x.abs() > 19.0 {
        return x.signum();
    }
    let e = (2.0 * x).exp();
    (e - 1.0) / (e + 1.0)
}

/// `tanh` through an inlined, branch-free `exp` (range reduction by `ln 2` and a degree-10
/// Taylor polynomial on |r| <= ln 2 / 2, relative error < 3e-13): no libm call, so the
/// sub-pixel model's pixel loop stays in registers (the `exp` call was a fifth of the fit).
/// Absolute error < 1e-12; exactly +-1 beyond |x| = 19.
#[inline(always)]
pub fn tanh_poly(x: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: adding it rounds to an integer
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let y = 2.0 * x.clamp(-19.0, 19.0);
    let t = y * std::f64::consts::LOG2_E + MAGIC;
    let k = t - MAGIC;
    let r = y - k * LN2_HI - k * LN2_LO;
    let mut q = 1.0 / 3_628_800.0;
    for c in [
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        q = q * r + c;
    }
    let ki = (t.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let e = q * f64::from_bits(((ki + 1023) << 52) as u64);
    (e - 1.0) / (e + 1.0)
}

/// Global histogram equalisation.
pub fn equalize(src: &[u8]) -> Vec<u8> {
    let mut hist = [0usize; 256];
    src.iter().for_each(|&v| hist[v as usize] += 1);
    let n = src.len().max(1) as f32;
    let mut lut = [0u8; 256];
    let mut acc = 0usize;
    for (i, c) in hist.iter().enumerate() {
        acc += c;
        lut[i] = to_u8(255.0 * acc as f32 / n);
    }
    src.iter().map(|&v| lut[v as usize]).collect()
}

/// Local contrast normalisation (a CLAHE-like stand-in): `(v - mean) / (std + 4)` over a
/// `(2r+1)^2` box, mapped to 128 +- 64 per standard deviation.
pub fn local_contrast(src: &[u8], w: usize, h: usize, r: usize) -> Vec<u8> {
    let iw = w + 1;
    let mut s1 = vec![0f64; iw * (h + 1)];
    let mut s2 = vec![0f64; iw * (h + 1)];
    for y in 0..h {
        let (mut a, mut b) = (0f64, 0f64);
        for x in 0..w {
            let v = src[y * w + x] as f64;
            a += v;
            b += v * v;
            s1[(y + 1) * iw + x + 1] = s1[y * iw + x + 1] + a;
            s2[(y + 1) * iw + x + 1] = s2[y * iw + x + 1] + b;
        }
    }
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let n = ((y1 - y0) * (x1 - x0)) as f64;
            let box_sum =
                |s: &[f64]| s[y1 * iw + x1] - s[y0 * iw + x1] - s[y1 * iw + x0] + s[y0 * iw + x0];
            let m = box_sum(&s1) / n;
            let var = (box_sum(&s2) / n - m * m).max(0.0);
            let v = 128.0 + 64.0 * (src[y * w + x] as f64 - m) / (var.sqrt() + 4.0);
            out[y * w + x] = to_u8(v as f32);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dispatched 2x2 downsampling (AVX2 where the CPU has it) gives the portable bytes.
    #[test]
    fn dispatched_downsample2_matches_portable() {
        let (w, h) = (75, 41);
        let g: Vec<u8> = (0..w * h)
            .map(|k| ((k * 7919 + k / 7) % 256) as u8)
            .collect();
        let (a, b) = (downsample2(&g, w, h), downsample2_impl(&g, w, h));
        assert_eq!(a, b);
        assert_eq!((a.1, a.2), (37, 20));
    }

    #[test]
    fn tanh_poly_matches_tanh() {
        let mut x = -25.0;
        while x < 25.0 {
            let e = (tanh_poly(x) - x.tanh()).abs();
            assert!(e < 1e-12, "tanh({x}): error {e}");
            x += 0.0137;
        }
        assert_eq!(tanh_poly(30.0), 1.0);
        assert_eq!(tanh_poly(-30.0), -1.0);
    }

    #[test]
    fn is_gray_samples_every_seventh_pixel() {
        let reference = |img: &image::RgbImage| {
            img.as_raw()
                .chunks_exact(3)
                .step_by(7)
                .all(|p| p[0].abs_diff(p[1]) <= 2 && p[1].abs_diff(p[2]) <= 2)
        };
        for n in [1u32, 6, 7, 8, 13, 14, 15, 50] {
            for bad in 0..n {
                let img = image::RgbImage::from_fn(n, 1, |x, _| {
                    let g = (x * 9) as u8;
                    if x == bad {
                        image::Rgb([g, g.wrapping_add(5), g])
                    } else {
                        image::Rgb([g, g, g.wrapping_add(1)])
                    }
                });
                assert_eq!(is_gray(&img), reference(&img), "{n} px, colour at {bad}");
            }
        }
    }

    #[test]
    fn half_gray_matches_full_then_downsample() {
        let (w, h) = (9, 6);
        let raw: Vec<u8> = (0..w * h * 3)
            .map(|i| ((i * 37 + i / 5) % 256) as u8)
            .collect();
        let img = image::RgbImage::from_raw(w as u32, h as u32, raw).unwrap();
        for wts in [[0.0, 0.5, 0.5], [1.0, 0.0, 0.0], [0.3, 0.3, 0.4]] {
            let p = Plane::from_rgb(&img, wts);
            assert_eq!(p.to_u8_half(), downsample2(&p.to_u8(), w, h), "{wts:?}");
        }
    }

    #[test]
    fn gray_plane_reads_what_an_rgb_copy_reads() {
        let (w, h) = (9, 7);
        let g: Vec<u8> = (0..w * h).map(|i| ((i * 53 + i / 3) % 256) as u8).collect();
        let gray = image::GrayImage::from_raw(w as u32, h as u32, g.clone()).unwrap();
        let rgb: Vec<u8> = g.iter().flat_map(|&v| [v, v, v]).collect();
        let rgb = image::RgbImage::from_raw(w as u32, h as u32, rgb).unwrap();
        let (pg, pr) = (
            Plane::from_gray(&gray),
            Plane::from_rgb(&rgb, [1.0, 0.0, 0.0]),
        );
        assert!(pg.is_gray_plane() && !pr.is_gray_plane());
        for y in 0..h {
            for x in 0..w {
                assert_eq!(pg.at(x, y), pr.at(x, y), "({x}, {y})");
            }
        }
        assert_eq!(pg.to_u8(), pr.to_u8());
        assert_eq!(pg.to_u8_half(), pr.to_u8_half());
        assert_eq!(pg.to_u8_half(), downsample2(&g, w, h));
        // a short buffer gives the complete rows only, never a read past its end
        let short = Plane::from_gray_raw(&g[..w * 3 + 2], w, h);
        assert_eq!((short.w, short.h), (w, 3));
        assert_eq!(Plane::from_gray_raw(&g, 0, h).h, 0);
    }
}
