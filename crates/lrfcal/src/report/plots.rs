//! The report's plots, drawn with plotters' SVG backend (text as SVG `<text>`, no fonts linked).

pub use super::bars::{
    view_bar_chart, view_bars, view_chart, views_width, BarPair, BarText, ViewChart,
};
use super::data::{Coverage, Field, Scene, ViewCorners};
use super::esc;
use crate::calib::Calibration;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

type DrawResult = Result<(), Box<dyn std::error::Error>>;
pub(super) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// Error marker class: a plot that failed is replaced by `<div class="plot-error">`.
pub const ERROR_CLASS: &str = "plot-error";

/// Render one SVG of `w` x `h` px; a failure becomes an error marker naming the plot.
pub fn svg(name: &str, w: u32, h: u32, f: impl FnOnce(&Area) -> DrawResult) -> String {
    let mut s = String::new();
    let r = {
        let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
        let r = root
            .fill(&WHITE)
            .map_err(|e| e.into())
            .and_then(|_| f(&root));
        r.and_then(|_| root.present().map_err(|e| e.into()))
    };
    match r {
        Ok(()) => s,
        Err(e) => format!(
            "<div class=\"{ERROR_CLASS}\">plot '{}' failed: {}</div>",
            esc(name),
            esc(&e.to_string())
        ),
    }
}

/// A distinct colour per view (golden-ratio hues).
pub fn view_color(i: usize) -> HSLColor {
    HSLColor((i as f64 * 0.618_034) % 1.0, 0.75, 0.42)
}

pub(super) const FONT: (&str, u32) = ("sans-serif", 14);
pub(super) const TITLE: (&str, u32) = ("sans-serif", 18);

/// Corner residual scatter coloured by view (the paper's Figure 9).
pub fn residual_scatter(cal: &Calibration) -> String {
    svg("residual scatter", 520, 520, |root| {
        let m = cal
            .views
            .iter()
            .flat_map(|v| v.residuals.iter().flat_map(|r| [r[1].abs(), r[2].abs()]))
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max)
            .max(1e-3)
            * 1.1;
        let mut chart = ChartBuilder::on(root)
            .caption("Corner residuals (predicted - observed), by view", TITLE)
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(-m..m, -m..m)?;
        chart
            .configure_mesh()
            .x_desc("du (px)")
            .y_desc("dv (px)")
            .label_style(FONT)
            .draw()?;
        for (i, v) in cal.views.iter().enumerate().filter(|(_, v)| v.used) {
            let c = view_color(i);
            chart.draw_series(
                v.residuals
                    .iter()
                    .map(move |r| Circle::new((r[1], r[2]), 2, c.filled())),
            )?;
        }
        let r = 3.0 * cal.metrics.reprojection_rms_px / 2f64.sqrt();
        if r.is_finite() && r > 0.0 {
            let circle: Vec<(f64, f64)> = (0..=72)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 72.0;
                    (r * a.cos(), r * a.sin())
                })
                .collect();
            chart
                .draw_series(std::iter::once(PathElement::new(circle, BLACK.mix(0.5))))?
                .label("3 sigma per axis")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.mix(0.5)));
            legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    })
}

fn image_dims(cal: &Calibration, width: u32) -> (u32, f64, f64) {
    let [w, h] = cal.camera.image_size;
    let (w, h) = (w.max(1) as f64, h.max(1) as f64);
    let plot_w = width as f64 - 90.0;
    (((plot_w * h / w) + 100.0) as u32, w, h)
}

/// The legend of the series drawn with a label, at `pos` on a half-transparent white box.
fn legend<'a, 'b: 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, CT>,
    pos: SeriesLabelPosition,
) -> DrawResult {
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .label_font(FONT)
        .draw()?;
    Ok(())
}

/// Points of used data as filled circles of `colour` ("used"), of rejected data as red crosses
/// ("rejected", no legend entry when there are none).
fn used_and_rejected<'a, 'b: 'a>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    used: &[(f64, f64)],
    rejected: &[(f64, f64)],
    colour: RGBColor,
) -> DrawResult {
    chart
        .draw_series(used.iter().map(|p| Circle::new(*p, 4, colour.filled())))?
        .label("used")
        .legend(move |(x, y)| Circle::new((x + 6, y), 4, colour.filled()));
    if !rejected.is_empty() {
        chart
            .draw_series(
                rejected
                    .iter()
                    .map(|p| Cross::new(*p, 5, RED.stroke_width(2))),
            )?
            .label("rejected")
            .legend(|(x, y)| Cross::new((x + 6, y), 4, RED.stroke_width(2)));
    }
    Ok(())
}

/// A chart over the image plane of a `w` x `h` image (u right, v down, pixel centres at integer
/// coordinates), its axes drawn without a mesh.
fn image_chart<'a, 'b>(
    root: &'a Area<'b>,
    caption: &str,
    w: f64,
    h: f64,
) -> Result<
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    Box<dyn std::error::Error>,
> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, TITLE)
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(-0.5..w - 0.5, h - 0.5..-0.5)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("u (px)")
        .y_desc("v (px)")
        .label_style(FONT)
        .draw()?;
    Ok(chart)
}

/// Where the corners fell, on a grid of cells; empty cells hatched (red on the border, where
/// coverage decides the distortion estimate).
pub fn coverage(cal: &Calibration, corners: &[ViewCorners], cov: &Coverage) -> String {
    let (height, w, h) = image_dims(cal, 600);
    svg("corner coverage", 600, height, |root| {
        let mut chart = image_chart(root, "Corner coverage of the image", w, h)?;
        let (cw, ch) = (w / cov.nx as f64, h / cov.ny as f64);
        let maxc = cov.counts.iter().copied().max().unwrap_or(1).max(1) as f64;
        chart.draw_series(
            (0..cov.ny)
                .flat_map(|j| (0..cov.nx).map(move |i| (i, j)))
                .map(|(i, j)| {
                    let c = cov.counts[j * cov.nx + i];
                    let x0 = i as f64 * cw - 0.5;
                    let y0 = j as f64 * ch - 0.5;
                    let style = if c == 0 {
                        if cov.is_border(i, j) {
                            RGBColor(220, 40, 40).mix(0.35).filled()
                        } else {
                            RGBColor(255, 160, 0).mix(0.3).filled()
                        }
                    } else {
                        RGBColor(31, 119, 180)
                            .mix(0.05 + 0.25 * c as f64 / maxc)
                            .filled()
                    };
                    Rectangle::new([(x0, y0), (x0 + cw, y0 + ch)], style)
                }),
        )?;
        chart.draw_series(
            (0..cov.ny)
                .flat_map(|j| (0..cov.nx).map(move |i| (i, j)))
                .map(|(i, j)| {
                    let x0 = i as f64 * cw - 0.5;
                    let y0 = j as f64 * ch - 0.5;
                    Rectangle::new([(x0, y0), (x0 + cw, y0 + ch)], BLACK.mix(0.15))
                }),
        )?;
        for v in corners {
            if v.used {
                let c = view_color(v.view);
                chart.draw_series(
                    v.px.iter()
                        .map(move |p| Circle::new((p[0], p[1]), 2, c.filled())),
                )?;
            } else {
                chart.draw_series(
                    v.px.iter()
                        .map(|p| Cross::new((p[0], p[1]), 3, RGBColor(120, 120, 120))),
                )?;
            }
        }
        Ok(())
    })
}

fn heat(t: f64) -> RGBColor {
    // blue -> green -> yellow -> red
    let t = t.clamp(0.0, 1.0);
    let stops = [
        (49.0, 54.0, 149.0),
        (69.0, 160.0, 120.0),
        (254.0, 224.0, 80.0),
        (215.0, 48.0, 39.0),
    ];
    let x = t * 3.0;
    let k = (x.floor() as usize).min(2);
    let f = x - k as f64;
    let (a, b) = (stops[k], stops[k + 1]);
    RGBColor(
        (a.0 + (b.0 - a.0) * f) as u8,
        (a.1 + (b.1 - a.1) * f) as u8,
        (a.2 + (b.2 - a.2) * f) as u8,
    )
}

/// Contour levels (px) below `max`.
pub fn contour_levels(max: f64) -> Vec<f64> {
    let mut v: Vec<f64> = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0]
        .into_iter()
        .filter(|l| *l < max * 0.98)
        .collect();
    while v.len() > 6 {
        v.remove(0);
    }
    v
}

/// Distortion field: |undistort(p) - p| as colour and contours, the displacement as arrows.
pub fn distortion_field(cal: &Calibration, field: &Field) -> String {
    let (height, w, h) = image_dims(cal, 600);
    svg("distortion field", 600, height, |root| {
        let max = field.max_norm().max(1e-9);
        let mut chart = image_chart(root, &format!("Distortion field (max {max:.1} px)"), w, h)?;
        let (sx, sy) = (w / (field.nx - 1) as f64, h / (field.ny - 1) as f64);
        chart.draw_series(field.px.iter().zip(&field.disp).map(|(p, d)| {
            let style = match d {
                Some(d) => heat(d.norm() / max).mix(0.55).filled(),
                None => BLACK.mix(0.6).filled(),
            };
            Rectangle::new(
                [
                    (p.x - sx / 2.0, p.y - sy / 2.0),
                    (p.x + sx / 2.0, p.y + sy / 2.0),
                ],
                style,
            )
        }))?;
        for l in contour_levels(max) {
            let segs = field.contour(l);
            let label_at = segs.get(segs.len() / 3).map(|s| s[0]);
            chart.draw_series(
                segs.into_iter()
                    .map(|s| PathElement::new(vec![s[0], s[1]], BLACK.stroke_width(1))),
            )?;
            if let Some(p) = label_at {
                chart.draw_series(std::iter::once(Text::new(
                    format!("{l} px"),
                    p,
                    ("sans-serif", 12).into_font(),
                )))?;
            }
        }
        // arrows every other grid node, longest = 1.6 grid steps
        let scale = 1.6 * sx.min(sy) / max;
        let step = 2;
        for j in (0..field.ny).step_by(step) {
            for i in (0..field.nx).step_by(step) {
                let k = j * field.nx + i;
                let (p, Some(d)) = (field.px[k], field.disp[k]) else {
                    continue;
                };
                let q = p + d * scale;
                let dir = (q - p).try_normalize(1e-12);
                let mut pts = vec![(p.x, p.y), (q.x, q.y)];
                if let Some(u) = dir {
                    let n = nalgebra::Vector2::new(-u.y, u.x);
                    let hl = ((q - p).norm() * 0.3).min(8.0);
                    let a = q - u * hl + n * hl * 0.5;
                    let b = q - u * hl - n * hl * 0.5;
                    pts.extend([(a.x, a.y), (q.x, q.y), (b.x, b.y)]);
                }
                chart.draw_series(std::iter::once(PathElement::new(pts, BLACK.mix(0.75))))?;
            }
        }
        let e = cal
            .camera
            .distortion_center
            .unwrap_or([cal.camera.cx, cal.camera.cy]);
        chart
            .draw_series(std::iter::once(Cross::new(
                (e[0], e[1]),
                7,
                RED.stroke_width(2),
            )))?
            .label("distortion centre")
            .legend(|(x, y)| Cross::new((x + 6, y), 5, RED.stroke_width(2)));
        chart
            .draw_series(std::iter::once(Circle::new(
                (cal.camera.cx, cal.camera.cy),
                6,
                BLUE.stroke_width(2),
            )))?
            .label("principal point")
            .legend(|(x, y)| Circle::new((x + 6, y), 5, BLUE.stroke_width(2)));
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
}

/// Bounds of the scene in (X, -Y, Z) with equal extents.
fn scene_cube(scene: &Scene) -> [(f64, f64); 3] {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut add = |p: &nalgebra::Vector3<f64>| {
        let q = [p.x, -p.y, p.z];
        for k in 0..3 {
            if q[k].is_finite() {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
    };
    scene
        .boards
        .iter()
        .flat_map(|b| b.1.iter())
        .for_each(&mut add);
    scene.spots.iter().for_each(|s| add(&s.1));
    scene.beam.iter().flatten().for_each(&mut add);
    scene.frustum.iter().flatten().for_each(&mut add);
    let ext = (0..3).map(|k| hi[k] - lo[k]).fold(1.0, f64::max) * 1.05;
    [0, 1, 2].map(|k| {
        let c = if lo[k].is_finite() {
            0.5 * (lo[k] + hi[k])
        } else {
            0.0
        };
        (c - ext / 2.0, c + ext / 2.0)
    })
}

/// The paper's Figure 10: camera, board poses, beam and spots, in 3-D (camera frame, y up).
pub fn scene_3d(scene: &Scene, yaw: f64, pitch: f64) -> String {
    svg("3-D scene", 620, 560, |root| {
        let [xr, yr, zr] = scene_cube(scene);
        let mut chart = ChartBuilder::on(root)
            .caption(
                "Camera, boards and laser beam (mm; x right, y up, z forward)",
                TITLE,
            )
            .margin(12)
            .build_cartesian_3d(xr.0..xr.1, yr.0..yr.1, zr.0..zr.1)?;
        chart.with_projection(|mut p| {
            p.yaw = yaw;
            p.pitch = pitch;
            p.scale = 0.8;
            p.into_matrix()
        });
        chart
            .configure_axes()
            .light_grid_style(BLACK.mix(0.08))
            .max_light_lines(3)
            .label_style(("sans-serif", 11))
            .draw()?;
        let e = scene_elements(scene, |p| (p.x, -p.y, p.z));
        chart.draw_series(e.frustum)?;
        chart.draw_series(e.boards)?;
        chart.draw_series(e.beam)?;
        chart.draw_series(e.spots)?;
        Ok(())
    })
}

/// The scene's elements in a chart's coordinates `C` (`q` maps a camera-frame point): the
/// camera's frustum edges (black), the board outlines and spots (in their view's colour) and
/// the beam (red).
struct SceneElements<C> {
    frustum: Vec<PathElement<C>>,
    boards: Vec<PathElement<C>>,
    beam: Option<PathElement<C>>,
    spots: Vec<Circle<C, i32>>,
}

fn scene_elements<C>(scene: &Scene, q: impl Fn(&nalgebra::Vector3<f64>) -> C) -> SceneElements<C> {
    let path = |pts: &[nalgebra::Vector3<f64>], style: ShapeStyle| {
        PathElement::new(pts.iter().map(&q).collect::<Vec<_>>(), style)
    };
    SceneElements {
        frustum: scene
            .frustum
            .iter()
            .map(|s| path(s, BLACK.stroke_width(2)))
            .collect(),
        boards: scene
            .boards
            .iter()
            .map(|(i, b)| path(b, view_color(*i).stroke_width(2)))
            .collect(),
        beam: scene.beam.as_ref().map(|b| path(b, RED.stroke_width(2))),
        spots: scene
            .spots
            .iter()
            .map(|(i, p)| Circle::new(q(p), 4, view_color(*i).filled()))
            .collect(),
    }
}

/// A fixed 2-D projection of the scene: `axes` picks (horizontal, vertical) of (X, -Y, Z).
pub fn scene_2d(scene: &Scene, title: &str, axes: [usize; 2], labels: [&str; 2]) -> String {
    svg(title, 520, 520, |root| {
        let cube = scene_cube(scene);
        let (hr, vr) = (cube[axes[0]], cube[axes[1]]);
        let mut chart = ChartBuilder::on(root)
            .caption(title, TITLE)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(hr.0..hr.1, vr.0..vr.1)?;
        chart
            .configure_mesh()
            .x_desc(labels[0])
            .y_desc(labels[1])
            .light_line_style(BLACK.mix(0.05))
            .label_style(FONT)
            .draw()?;
        let e = scene_elements(scene, |p| {
            let v = [p.x, -p.y, p.z];
            (v[axes[0]], v[axes[1]])
        });
        chart
            .draw_series(e.frustum)?
            .label("camera")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.stroke_width(2)));
        chart.draw_series(e.boards)?;
        if let Some(b) = e.beam {
            chart
                .draw_series(std::iter::once(b))?
                .label("laser beam")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], RED.stroke_width(2)));
        }
        chart.draw_series(e.spots)?;
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    })
}

/// Least-squares line `y = a + b x`; `None` with fewer than 2 distinct x.
pub fn line_fit(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 1e-12).then(|| {
        let b = sxy / sxx;
        (my - b * mx, b)
    })
}

/// Laser residuals against range: spot (px) and range (mm, signed), with a trend line that
/// exposes a range bias (offset) or scale error (slope).
pub fn laser_vs_range(cal: &Calibration) -> String {
    svg("laser residuals vs range", 640, 620, |root| {
        let pts = |f: &dyn Fn(&crate::calib::ViewResult) -> Option<f64>, used: bool| {
            cal.views
                .iter()
                .filter(|v| v.laser_used == used)
                .filter_map(|v| Some((v.range_mm?, f(v)?)))
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect::<Vec<_>>()
        };
        let spot_u = pts(&|v| v.spot_residual_px, true);
        let spot_r = pts(&|v| v.spot_residual_px, false);
        let rng_u = pts(&|v| v.range_residual_mm, true);
        let rng_r = pts(&|v| v.range_residual_mm, false);
        let all_r: Vec<f64> = cal
            .views
            .iter()
            .filter_map(|v| v.range_mm)
            .filter(|x| x.is_finite())
            .collect();
        let (r0, r1) = all_r
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(*x), b.max(*x))
            });
        let (r0, r1) = if r0.is_finite() && r1 > r0 {
            let pad = 0.05 * (r1 - r0);
            (r0 - pad, r1 + pad)
        } else {
            (0.0, 1000.0)
        };
        // no spot at all (invisible beam): the range panel alone, not an empty spot panel
        let has_spot = !(spot_u.is_empty() && spot_r.is_empty());
        let areas = if has_spot {
            root.split_evenly((2, 1))
        } else {
            vec![root.clone()]
        };
        if has_spot {
            let smax = spot_u
                .iter()
                .chain(&spot_r)
                .map(|p| p.1)
                .fold(0.0, f64::max)
                .max(1e-3)
                * 1.5;
            let mut c1 = ChartBuilder::on(&areas[0])
                .caption("Laser spot residual vs range", TITLE)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(r0..r1, 0.0..smax)?;
            c1.configure_mesh()
                .x_desc("range reading (mm)")
                .y_desc("spot residual (px)")
                .label_style(FONT)
                .draw()?;
            used_and_rejected(&mut c1, &spot_u, &spot_r, RGBColor(255, 127, 14))?;
            legend(&mut c1, SeriesLabelPosition::UpperLeft)?;
        }
        let rm = rng_u
            .iter()
            .chain(&rng_r)
            .map(|p| p.1.abs())
            .fold(0.0, f64::max)
            .max(1e-3)
            * 1.6;
        let mut c2 = ChartBuilder::on(&areas[areas.len() - 1])
            .caption("Range residual (measured - predicted) vs range", TITLE)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(r0..r1, -rm..rm)?;
        c2.configure_mesh()
            .x_desc("range reading (mm)")
            .y_desc("range residual (mm)")
            .label_style(FONT)
            .draw()?;
        c2.draw_series(std::iter::once(PathElement::new(
            vec![(r0, 0.0), (r1, 0.0)],
            BLACK.mix(0.4),
        )))?;
        used_and_rejected(&mut c2, &rng_u, &rng_r, RGBColor(31, 119, 180))?;
        if let Some((a, b)) = line_fit(&rng_u) {
            c2.draw_series(std::iter::once(PathElement::new(
                vec![(r0, a + b * r0), (r1, a + b * r1)],
                RGBColor(31, 119, 180).stroke_width(2),
            )))?
            .label(format!("trend: {:+.3} mm per m of range", b * 1000.0))
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 14, y)],
                    RGBColor(31, 119, 180).stroke_width(2),
                )
            });
        }
        legend(&mut c2, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    })
}

/// The outlier tests of the laser data ([`crate::refine::robust`]): per view, the externally
/// standardized residual `sqrt(d F)` of the range (signed: measured - predicted) and of the spot
/// (`d` = 2, positive), with the threshold `sqrt(d F_crit)` at the stated false-alarm rate.
/// Data set aside are red crosses.
pub fn standardized_residuals(cal: &Calibration) -> String {
    svg("standardized residuals", 640, 360, |root| {
        let sval = |t: &crate::refine::robust::DatumTest, signed: bool| {
            let v = (t.statistic.min(1e6) * t.dof[0]).sqrt();
            if signed {
                v.copysign(t.standardized)
            } else {
                v
            }
        };
        let mut pts: Vec<(f64, f64, bool, bool)> = Vec::new(); // x, y, range?, used?
        let mut thr_r: f64 = 0.0;
        let mut thr_s: f64 = 0.0;
        for (i, v) in cal.views.iter().enumerate() {
            if let Some(t) = &v.range_test {
                pts.push((i as f64, sval(t, true), true, v.range_used));
                thr_r = thr_r.max((t.critical * t.dof[0]).sqrt());
            }
            if let Some(t) = &v.spot_test {
                pts.push((i as f64, sval(t, false), false, v.spot_used));
                thr_s = thr_s.max((t.critical * t.dof[0]).sqrt());
            }
        }
        let ymax = pts
            .iter()
            .map(|p| p.1.abs())
            .fold(thr_r.max(thr_s), f64::max)
            .clamp(1.0, 50.0)
            * 1.15;
        let n = cal.views.len().max(1) as f64;
        let mut c = ChartBuilder::on(root)
            .caption(
                "Laser data: standardized residual and test threshold",
                TITLE,
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5..n - 0.5, -ymax..ymax)?;
        c.configure_mesh()
            .x_desc("view (index)")
            .y_desc("standardized residual")
            .label_style(FONT)
            .draw()?;
        for (thr, col, name) in [
            (thr_r, RGBColor(31, 119, 180), "range threshold"),
            (thr_s, RGBColor(255, 127, 14), "spot threshold"),
        ] {
            if thr > 0.0 {
                let lines = if name.starts_with("range") {
                    vec![thr, -thr]
                } else {
                    vec![thr]
                };
                for (k, y) in lines.into_iter().enumerate() {
                    let s = c.draw_series(std::iter::once(PathElement::new(
                        vec![(-0.5, y), (n - 0.5, y)],
                        col.stroke_width(1),
                    )))?;
                    if k == 0 {
                        s.label(format!("{name} {thr:.2}")).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 14, y)], col.stroke_width(1))
                        });
                    }
                }
            }
        }
        let y = |p: &(f64, f64, bool, bool)| (p.0, p.1.clamp(-ymax, ymax));
        c.draw_series(
            pts.iter()
                .filter(|p| p.2 && p.3)
                .map(|p| Circle::new(y(p), 4, RGBColor(31, 119, 180).filled())),
        )?
        .label("range")
        .legend(|(x, y)| Circle::new((x + 6, y), 4, RGBColor(31, 119, 180).filled()));
        c.draw_series(
            pts.iter()
                .filter(|p| !p.2 && p.3)
                .map(|p| TriangleMarker::new(y(p), 5, RGBColor(255, 127, 14).filled())),
        )?
        .label("spot")
        .legend(|(x, y)| TriangleMarker::new((x + 6, y), 5, RGBColor(255, 127, 14).filled()));
        if pts.iter().any(|p| !p.3) {
            c.draw_series(
                pts.iter()
                    .filter(|p| !p.3)
                    .map(|p| Cross::new(y(p), 5, RED.stroke_width(2))),
            )?
            .label("set aside")
            .legend(|(x, y)| Cross::new((x + 6, y), 4, RED.stroke_width(2)));
        }
        legend(&mut c, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
}
