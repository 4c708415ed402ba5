//! One small picture per view of a scanner report (issue #14, "what the user sees"): the camera
//! photo (downscaled, embedded as a base64 JPEG in an SVG `<image>`), the printed pattern's
//! outline at the view's calibrated pose, the view's board points projected through the
//! calibrated camera at the calibrated extrinsic (`x = pi(K, R p + t)`, eqs. (1)-(2) of the
//! paper), and, dashed, the rings that should have crossed the pattern by that geometry but gave
//! fewer than 3 board points ([`crate::lrf::coverage`]).
//!
//! The SVG's `viewBox` is the camera image in pixels, so every drawn point's `cx, cy` is its
//! pixel. Decoding the photos needs the `io` feature ([`Photo::load`], [`photos_of_dataset`]);
//! without photos the same picture is drawn on a grey frame.

use super::ViewScan;
use crate::geometry::Pose;
use crate::lrf::coverage::{ring_crossings, RingCrossing};
use crate::lrf::{LrfCalibration, LrfViewResult};
use crate::report::esc;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Width (display px) of a view's picture and of its embedded photo.
pub const PHOTO_WIDTH: u32 = 440;

/// Most board points drawn per picture (evenly subsampled above this).
const MAX_POINTS: usize = 1500;

/// A downscaled camera photo, encoded for embedding.
#[derive(Clone, Debug, PartialEq)]
pub struct Photo {
    /// Width of the encoded (downscaled) image, px.
    pub width: u32,
    /// Its height, px.
    pub height: u32,
    /// `image/jpeg` or `image/png`.
    pub mime: &'static str,
    /// The encoded bytes.
    pub data: Vec<u8>,
}

/// Photos by view name (the image file name).
pub type Photos = BTreeMap<String, Photo>;

#[cfg(feature = "io")]
impl Photo {
    /// `img` downscaled to at most `max_width` px wide (aspect kept) as a quality-80 JPEG.
    pub fn from_image(img: &image::DynamicImage, max_width: u32) -> Option<Photo> {
        let (w, h) = (img.width().max(1), img.height().max(1));
        let tw = w.min(max_width.max(1));
        let th = ((h as f64 * tw as f64 / w as f64).round() as u32).max(1);
        let small = img
            .resize_exact(tw, th, image::imageops::FilterType::Triangle)
            .to_rgb8();
        let mut data = vec![];
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut data, 80)
            .encode(small.as_raw(), tw, th, image::ExtendedColorType::Rgb8)
            .ok()?;
        Some(Photo {
            width: tw,
            height: th,
            mime: "image/jpeg",
            data,
        })
    }

    /// The photo at `path`, decoded and downscaled ([`Photo::from_image`]); `None` when it
    /// cannot be read or decoded.
    pub fn load(path: &std::path::Path, max_width: u32) -> Option<Photo> {
        let img = image::ImageReader::open(path)
            .ok()?
            .with_guessed_format()
            .ok()?
            .decode()
            .ok()?;
        Photo::from_image(&img, max_width)
    }
}

/// The photos of a dataset folder's views: `DIR/images/NAME` (else `DIR/NAME`), decoded and
/// downscaled to [`PHOTO_WIDTH`]; views whose photo cannot be read are left out (the report
/// draws their picture on a grey frame and says so).
#[cfg(feature = "io")]
pub fn photos_of_dataset(dir: &std::path::Path, names: &[&str]) -> Photos {
    use rayon::prelude::*;
    names
        .par_iter()
        .filter_map(|&n| {
            let p = [dir.join("images").join(n), dir.join(n)]
                .into_iter()
                .find(|p| p.is_file())?;
            Some((n.to_string(), Photo::load(&p, PHOTO_WIDTH)?))
        })
        .collect()
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// What a view's picture shows, for its caption.
pub struct Drawn {
    /// Board points drawn (inside the image).
    pub inside: usize,
    /// Board points projecting outside the image (not drawn).
    pub outside: usize,
    /// The rings that missed (drawn dashed).
    pub missed: Vec<RingCrossing>,
    /// A photo was embedded.
    pub photo: bool,
}

/// The picture of view `rv` (its scan `scan`, when the observations are known) as an inline
/// SVG, and what it shows.
pub fn view_picture(
    cal: &LrfCalibration,
    rv: &LrfViewResult,
    scan: Option<&ViewScan>,
    photo: Option<&Photo>,
) -> (String, Drawn) {
    let [iw, ih] = cal.camera.image_size;
    let (iw, ih) = (iw.max(1) as f64, ih.max(1) as f64);
    let cam = crate::validate::camera_of_result(&cal.camera);
    let e = cal.extrinsic();
    let pose = rv.pose.as_ref().map(Pose::from);
    let px = |q: Vector3<f64>| -> Option<(f64, f64)> {
        if q.z <= 0.0 {
            return None;
        }
        let x = cam.project(&q)?;
        (x.x.is_finite() && x.y.is_finite()).then_some((x.x, x.y))
    };
    let in_image = |p: &(f64, f64)| p.0 >= 0.0 && p.0 <= iw && p.1 >= 0.0 && p.1 <= ih;
    let sw = iw / PHOTO_WIDTH as f64;
    let disp_h = (PHOTO_WIDTH as f64 * ih / iw).round().max(1.0);
    let mut s = String::new();
    let _ = write!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"view-photo\" data-view=\"{}\" data-image-size=\"{} {}\" width=\"{PHOTO_WIDTH}\" height=\"{disp_h}\" viewBox=\"0 0 {iw} {ih}\">\
         <rect width=\"{iw}\" height=\"{ih}\" fill=\"#ccc\"/>",
        esc(&rv.name),
        iw,
        ih
    );
    if let Some(p) = photo {
        let _ = write!(
            s,
            "<image href=\"data:{};base64,{}\" x=\"0\" y=\"0\" width=\"{iw}\" height=\"{ih}\" preserveAspectRatio=\"none\"/>",
            p.mime,
            base64(&p.data)
        );
    }
    let poly = |pts: &[(f64, f64)]| -> String {
        pts.iter()
            .map(|p| format!("{:.1},{:.1}", p.0, p.1))
            .collect::<Vec<_>>()
            .join(" ")
    };
    // the printed pattern's outline at the calibrated pose, 16 points an edge (the lens bends
    // the straight edges)
    if let Some(pose) = &pose {
        let sq = cal.board.square_mm;
        let (x1, y1) = (cal.board.cols as f64 * sq, cal.board.rows as f64 * sq);
        let c = [(-sq, -sq), (x1, -sq), (x1, y1), (-sq, y1), (-sq, -sq)];
        let outline: Vec<(f64, f64)> = c
            .windows(2)
            .flat_map(|w| {
                let (a, b) = (w[0], w[1]);
                (0..16).map(move |k| {
                    let f = k as f64 / 16.0;
                    (a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f)
                })
            })
            .chain(std::iter::once(c[0]))
            .filter_map(|(x, y)| px(pose.apply(&Vector3::new(x, y, 0.0))))
            .collect();
        let _ = write!(
            s,
            "<polyline class=\"pattern\" points=\"{}\" fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"{:.2}\"/>",
            poly(&outline),
            1.5 * sw
        );
    }
    let mut drawn = Drawn {
        inside: 0,
        outside: 0,
        missed: vec![],
        photo: photo.is_some(),
    };
    if let Some(v) = scan.filter(|v| !v.mismatch) {
        let pts: Vec<(f64, f64)> = rv
            .board_point_indices
            .iter()
            .filter_map(|&k| px(e.r * Vector3::from(*v.points.get(k)?) + e.t))
            .collect();
        let (ins, outs): (Vec<_>, Vec<_>) = pts.into_iter().partition(in_image);
        drawn.inside = ins.len();
        drawn.outside = outs.len();
        let step = ins.len().div_ceil(MAX_POINTS).max(1);
        let _ = write!(s, "<g class=\"board-points\" fill=\"#ff8c00\">");
        for p in ins.iter().step_by(step) {
            let _ = write!(
                s,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{:.2}\"/>",
                p.0,
                p.1,
                1.6 * sw
            );
        }
        let _ = write!(s, "</g>");
        if let Some(pose) = &pose {
            let guard = crate::lrf::LrfOptions::default().edge_guard_mm;
            let all = ring_crossings(
                &v.points,
                &rv.board_point_indices,
                pose,
                &e,
                &cal.board,
                guard,
            );
            // the result's own list when it has one (same rule, its edge guard)
            drawn.missed = all
                .into_iter()
                .filter(|c| {
                    if rv.rings_expected.is_some() {
                        rv.rings_missed.iter().any(|m| m.ring == c.ring)
                    } else {
                        c.missed()
                    }
                })
                .collect();
            let _ = write!(
                s,
                "<g class=\"missed-rings\" fill=\"none\" stroke=\"#d62728\" stroke-width=\"{:.2}\" stroke-dasharray=\"{:.1} {:.1}\">",
                1.5 * sw,
                6.0 * sw,
                4.0 * sw
            );
            for c in &drawn.missed {
                let path: Vec<(f64, f64)> = c
                    .path
                    .iter()
                    .filter_map(|q| px(e.r * Vector3::from(*q) + e.t))
                    .collect();
                if let Some(first) = path.first() {
                    let _ = write!(
                        s,
                        "<polyline data-ring=\"{}\" points=\"{}\"/><text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{:.1}\" fill=\"#d62728\" stroke=\"none\">ring {}</text>",
                        c.ring,
                        poly(&path),
                        first.0,
                        first.1 - 3.0 * sw,
                        11.0 * sw,
                        c.ring
                    );
                }
            }
            let _ = write!(s, "</g>");
        }
    }
    s.push_str("</svg>");
    (s, drawn)
}

/// The caption of a view's picture: what it contributed, the rings that missed, why it was not
/// used.
pub fn caption(rv: &LrfViewResult, d: &Drawn, scan: Option<&ViewScan>) -> String {
    let mut c = format!("{}: ", rv.name);
    match scan {
        None => c.push_str("scan not available to the report"),
        Some(v) if v.mismatch => {
            let _ = write!(
                c,
                "the board indices do not fit this scan ({} points): not the data of this result",
                v.points.len()
            );
        }
        Some(v) => {
            let _ = write!(
                c,
                "{} board points of {} scan points",
                rv.board_point_indices.len(),
                v.points.len()
            );
            if let Some(r) = rv.n_rings {
                let _ = write!(c, " on {r} rings");
            }
            if let Some(x) = rv.rings_expected {
                let _ = write!(c, " ({x} expected at the calibrated geometry)");
            }
            if d.outside > 0 {
                let _ = write!(c, "; {} project outside the image", d.outside);
            }
        }
    }
    if !d.missed.is_empty() {
        let list: Vec<String> = d
            .missed
            .iter()
            .map(|m| {
                format!(
                    "ring {} ({:+.1} deg: {} of ~{} points)",
                    m.ring, m.elevation_deg, m.board_points, m.expected_points
                )
            })
            .collect();
        let _ = write!(c, "; rings that missed (dashed): {}", list.join(", "));
    }
    if !rv.laser_used {
        let _ = write!(
            c,
            "; laser data NOT USED: {}",
            rv.reason.as_deref().unwrap_or(if rv.used {
                "no board points"
            } else {
                "the board was not found in the image"
            })
        );
    }
    if !d.photo {
        c.push_str(" (photo not available: grey frame)");
    }
    c
}

#[cfg(test)]
mod tests {
    use super::base64;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }
}
