//! `lrfcal undistort`: undistorted copies of images with the calibrated model.

use anyhow::{bail, Context, Result};
use lrfcal::undistort::{OutputCamera, UndistortMap};
use std::path::PathBuf;

/// Arguments of `lrfcal undistort`.
#[derive(clap::Args)]
pub struct Args {
    /// Result file of `lrfcal calibrate`.
    #[arg(long)]
    pub calib: PathBuf,
    /// Images (PNG or JPEG) from the calibrated camera at its calibrated resolution.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Output folder (same file names).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Output camera: `same` keeps the calibrated K; `crop` shows only valid pixels; `full`
    /// keeps every source pixel; or a number in [0, 1] in between (OpenCV's alpha).
    #[arg(long, default_value = "same")]
    pub camera: String,
}

fn parse_camera(s: &str) -> Result<OutputCamera> {
    Ok(match s {
        "same" => OutputCamera::Same,
        "crop" => OutputCamera::Alpha(0.0),
        "full" => OutputCamera::Alpha(1.0),
        x => match x.parse::<f64>() {
            Ok(a) if (0.0..=1.0).contains(&a) => OutputCamera::Alpha(a),
            _ => bail!("--camera '{x}': expected same, crop, full or a number in [0, 1]"),
        },
    })
}

pub fn run(a: Args) -> Result<()> {
    let cal = crate::project_cmd::load_result(&a.calib)?;
    let out_cam = parse_camera(&a.camera)?;
    let map = UndistortMap::new(&cal.camera(), cal.camera.image_size, out_cam)?;
    let k = map.camera_matrix;
    println!(
        "output camera matrix: fx {:.4} fy {:.4} cx {:.4} cy {:.4} (no distortion); {:.1} % of output pixels have a source",
        k[0][0], k[1][1], k[0][2], k[1][2], 100.0 * map.valid_fraction()
    );
    let mut failed = 0;
    for p in &a.images {
        let r = (|| -> Result<PathBuf> {
            let img =
                image::open(p).with_context(|| format!("cannot read image {}", p.display()))?;
            let size = [img.width(), img.height()];
            let name = p.file_name().context("image path has no file name")?;
            let dst = a.output.join(name);
            let bytes = match img {
                image::DynamicImage::ImageLuma8(g) => {
                    let o = map.remap(g.as_raw(), size, 1)?;
                    encode(
                        image::GrayImage::from_raw(size[0], size[1], o)
                            .context("buffer")?
                            .into(),
                        &dst,
                    )?
                }
                other => {
                    let rgb = other.to_rgb8();
                    let o = map.remap(rgb.as_raw(), size, 3)?;
                    encode(
                        image::RgbImage::from_raw(size[0], size[1], o)
                            .context("buffer")?
                            .into(),
                        &dst,
                    )?
                }
            };
            crate::fsutil::write_atomic(&dst, &bytes)?;
            Ok(dst)
        })();
        match r {
            Ok(d) => println!("{} -> {}", p.display(), d.display()),
            Err(e) => {
                eprintln!("error: {}: {e:#}", p.display());
                failed += 1;
            }
        }
    }
    if failed > 0 {
        bail!("{failed} of {} images failed", a.images.len());
    }
    Ok(())
}

fn encode(img: image::DynamicImage, dst: &std::path::Path) -> Result<Vec<u8>> {
    let fmt = image::ImageFormat::from_path(dst).unwrap_or(image::ImageFormat::Png);
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, fmt)
        .with_context(|| format!("cannot encode {}", dst.display()))?;
    Ok(buf.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistorts_png_and_rejects_wrong_size() {
        let (d, cal) = crate::project_cmd::tests::fixture("undist");
        let [w, h] = cal.camera.image_size;
        let img = image::RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([(x % 256) as u8, (y % 256) as u8, 128])
        });
        img.save(d.join("a.png")).unwrap();
        image::GrayImage::from_pixel(w / 2, h / 2, image::Luma([9]))
            .save(d.join("small.png"))
            .unwrap();
        let out = d.join("out");
        let ok = run(Args {
            calib: d.join("result.json"),
            images: vec![d.join("a.png")],
            output: out.clone(),
            camera: "crop".into(),
        });
        ok.unwrap();
        let u = image::open(out.join("a.png")).unwrap();
        assert_eq!((u.width(), u.height()), (w, h));
        let e = run(Args {
            calib: d.join("result.json"),
            images: vec![d.join("small.png")],
            output: out.clone(),
            camera: "same".into(),
        })
        .unwrap_err();
        assert!(format!("{e:#}").contains("1 of 1 images failed"));
        assert!(!out.join("small.png").exists());
        assert!(
            parse_camera("2").is_err()
                && parse_camera("0.5").is_ok()
                && parse_camera("full").is_ok()
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}
