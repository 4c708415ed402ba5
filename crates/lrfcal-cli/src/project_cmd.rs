//! `lrfcal project`: where a range reading's spot appears and its 3-D point, or the ray of a pixel.
//! Also the result-file loader shared by `report`, `export` and `undistort`.

use anyhow::{bail, Context, Result};
use lrfcal::calib::FORMAT_VERSION;
use lrfcal::Calibration;
use nalgebra::Vector2;
use std::path::{Path, PathBuf};

/// Load a result file, with a clear message for another version or missing fields.
pub fn load_result(path: &Path) -> Result<Calibration> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read result file {}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not JSON (expected an lrfcal result file)",
            path.display()
        )
    })?;
    match v.get("format_version").and_then(|x| x.as_u64()) {
        None => bail!(
            "{} has no format_version: not an lrfcal result file (an observation file? results come from `lrfcal calibrate -o result.json`)",
            path.display()
        ),
        Some(n) if n != FORMAT_VERSION as u64 => bail!(
            "{} is result format {n}; this lrfcal {} reads format {FORMAT_VERSION}: re-run `lrfcal calibrate` with this version",
            path.display(),
            env!("CARGO_PKG_VERSION")
        ),
        _ => {}
    }
    let cal: Calibration = serde_json::from_value(v).with_context(|| {
        format!(
            "{} is not a complete lrfcal result file (format {FORMAT_VERSION})",
            path.display()
        )
    })?;
    let c = &cal.camera;
    if !(c.fx.is_finite() && c.fy.is_finite() && c.fx > 0.0 && c.fy > 0.0)
        || c.image_size[0] == 0
        || c.image_size[1] == 0
    {
        bail!(
            "{}: the camera in this result is invalid (fx {}, fy {}, image {}x{})",
            path.display(),
            c.fx,
            c.fy,
            c.image_size[0],
            c.image_size[1]
        );
    }
    Ok(cal)
}

/// Warn when a range lies outside the calibrated span (the model is extrapolated there).
pub fn range_warning(cal: &Calibration, range_mm: f64) -> Option<String> {
    let l = cal.laser.as_ref()?;
    let [a, b] = l.range_span_mm;
    (range_mm < a || range_mm > b).then(|| {
        format!("warning: range {range_mm} mm is outside the calibrated span {a:.0}-{b:.0} mm: the result is extrapolated")
    })
}

/// Arguments of `lrfcal project`.
#[derive(clap::Args)]
pub struct Args {
    /// Result file of `lrfcal calibrate`.
    #[arg(long)]
    pub calib: PathBuf,
    /// Range reading (mm): print the spot pixel and the 3-D point.
    #[arg(long, allow_negative_numbers = true)]
    pub range: Vec<f64>,
    /// Distorted pixel "U,V": print the ideal pixel and the viewing ray.
    #[arg(long, value_parser = parse_pixel)]
    pub pixel: Vec<[f64; 2]>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn parse_pixel(s: &str) -> std::result::Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 2 {
        return Err(format!("'{s}': expected U,V (e.g. 512.5,384)"));
    }
    let u: f64 = parts[0]
        .parse()
        .map_err(|_| format!("'{}' is not a number", parts[0]))?;
    let v: f64 = parts[1]
        .parse()
        .map_err(|_| format!("'{}' is not a number", parts[1]))?;
    if !(u.is_finite() && v.is_finite()) {
        return Err(format!("'{s}': not finite"));
    }
    Ok([u, v])
}

pub fn run(a: Args) -> Result<()> {
    let cal = load_result(&a.calib)?;
    if a.range.is_empty() && a.pixel.is_empty() {
        bail!("nothing to do: give --range MM and/or --pixel U,V");
    }
    let mut out = vec![];
    for &r in &a.range {
        if !r.is_finite() {
            bail!("range {r} is not a number");
        }
        if cal.laser.is_none() {
            bail!(
                "{} has no laser calibration: --range needs one",
                a.calib.display()
            );
        }
        if let Some(w) = range_warning(&cal, r) {
            eprintln!("{w}");
        }
        let p = cal
            .laser_point(r)
            .with_context(|| format!("range {r} mm: no laser point"))?;
        let px = cal.spot_pixel(r);
        let [w, h] = cal.camera.image_size;
        let inside = px.is_some_and(|q| {
            q.x >= -0.5 && q.y >= -0.5 && q.x <= w as f64 - 0.5 && q.y <= h as f64 - 0.5
        });
        if a.json {
            out.push(serde_json::json!({"range_mm": r, "point_mm": [p.x, p.y, p.z], "spot_px": px.map(|q| [q.x, q.y]), "in_image": inside}));
        } else {
            println!(
                "range {r} mm -> 3-D point ({:.3}, {:.3}, {:.3}) mm (camera frame)",
                p.x, p.y, p.z
            );
            match px {
                Some(q) => println!(
                    "  spot pixel ({:.3}, {:.3}){}",
                    q.x,
                    q.y,
                    if inside { "" } else { "  (outside the image)" }
                ),
                None => println!(
                    "  spot pixel: not imaged (behind the camera or outside the lens model)"
                ),
            }
        }
    }
    for px in &a.pixel {
        let p = Vector2::new(px[0], px[1]);
        let [w, h] = cal.camera.image_size;
        if p.x < -0.5 || p.y < -0.5 || p.x > w as f64 - 0.5 || p.y > h as f64 - 0.5 {
            eprintln!(
                "warning: pixel ({}, {}) is outside the {w}x{h} calibrated image",
                p.x, p.y
            );
        }
        let (Some(u), Some(ray)) = (cal.undistort(&p), cal.ray(&p)) else {
            bail!(
                "pixel ({}, {}) is outside the region where the lens model is defined",
                p.x,
                p.y
            );
        };
        if a.json {
            out.push(serde_json::json!({"pixel": px, "ideal_px": [u.x, u.y], "ray": [ray.x, ray.y, ray.z]}));
        } else {
            println!("pixel ({}, {}) -> ideal pixel ({:.3}, {:.3}), unit ray ({:.6}, {:.6}, {:.6}) (camera frame)", p.x, p.y, u.x, u.y, ray.x, ray.y, ray.z);
        }
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A temp folder with a calibrated Table-2 `result.json`.
    pub fn fixture(tag: &str) -> (PathBuf, Calibration) {
        let d = std::env::temp_dir().join(format!("lrfcal-cli-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let (obs, _) = lrfcal::sim::Rig::table2()
            .simulate(12, lrfcal::sim::Noise::new(0.5, 0.5, 1.0), 1, false)
            .unwrap();
        let cal = lrfcal::calibrate(&obs, &Default::default()).unwrap();
        std::fs::write(d.join("result.json"), serde_json::to_string(&cal).unwrap()).unwrap();
        (d, cal)
    }

    #[test]
    fn loader_messages() {
        let (d, cal) = fixture("load");
        let ok = load_result(&d.join("result.json")).unwrap();
        assert_eq!(ok.camera.fx, cal.camera.fx);
        let mut v: serde_json::Value = serde_json::to_value(&cal).unwrap();
        v["format_version"] = 99.into();
        std::fs::write(d.join("v99.json"), v.to_string()).unwrap();
        let e = format!("{:#}", load_result(&d.join("v99.json")).unwrap_err());
        assert!(
            e.contains("format 99") && e.contains("reads format 1"),
            "{e}"
        );
        let mut v: serde_json::Value = serde_json::to_value(&cal).unwrap();
        v["camera"].as_object_mut().unwrap().remove("cy");
        std::fs::write(d.join("missing.json"), v.to_string()).unwrap();
        let e = format!("{:#}", load_result(&d.join("missing.json")).unwrap_err());
        assert!(e.contains("missing field `cy`"), "{e}");
        std::fs::write(
            d.join("obs.json"),
            r#"{"image_size":[1,1],"board":{},"views":[]}"#,
        )
        .unwrap();
        let e = format!("{:#}", load_result(&d.join("obs.json")).unwrap_err());
        assert!(e.contains("not an lrfcal result file"), "{e}");
        std::fs::write(d.join("junk.json"), "not json").unwrap();
        assert!(load_result(&d.join("junk.json")).is_err());
        assert!(load_result(&d.join("absent.json")).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn range_span_warning() {
        let (d, cal) = fixture("range");
        let [a, b] = cal.laser.as_ref().unwrap().range_span_mm;
        assert!(range_warning(&cal, 0.5 * (a + b)).is_none());
        assert!(range_warning(&cal, b + 100.0)
            .unwrap()
            .contains("outside the calibrated span"));
        assert!(range_warning(&cal, a - 1.0).is_some());
        // project itself succeeds (a warning, not an error) and pixel parsing is strict
        let args = Args {
            calib: d.join("result.json"),
            range: vec![b * 3.0],
            pixel: vec![[10.0, 20.0]],
            json: true,
        };
        run(args).unwrap();
        assert!(parse_pixel("1,2").is_ok());
        assert!(
            parse_pixel("1;2").is_err()
                && parse_pixel("a,2").is_err()
                && parse_pixel("1,2,3").is_err()
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}
