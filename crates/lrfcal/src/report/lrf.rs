//! The HTML report of a 2-D line-scanner or 3-D LiDAR calibration ([`LrfCalibration`], issue
//! #6): the same self-contained page as the 1-D report ([`super::render_html`]: one file, inline
//! SVG, no network), with the sections a scanning sensor needs:
//!
//! - camera parameters of the joint solve beside the camera-only ones, each with its 1 sigma
//!   (does the laser tighten the intrinsics?);
//! - the laser-to-camera extrinsic `X_c = R X_l + t` with the std of the rotation about each
//!   camera axis and of the translation;
//! - warnings (observability, views without scan or board, outliers);
//! - per view: corners, scan size, board candidates, board points, outliers, point-to-plane
//!   median / RMS and the indices of the scan points taken as board points;
//! - plots: per-view point-to-plane residual bars; with the scans (observations given) every
//!   board point's point-to-plane residual by view and, per view, the scan around the board with
//!   the points taken as board points in red (2-D: the scan plane seen from above with the camera's
//!   board line; 3-D: the points as the sensor sees them, azimuth x elevation).
//!
//! Point-to-plane residual of a scan point `p` (laser frame) in view `i`: `n_i . (R p + t) - d_i`
//! with the camera-frame board plane `n_i . X = d_i` of the view's pose (the residual the joint
//! refinement minimises, before the range-noise weighting of [`crate::lrf::problem`]).

use super::html::{esc, figure, opt, page_foot, page_head, warnings_section};
use super::plots::{
    svg, view_bar_chart, view_chart, view_color, views_width, Area, BarPair, BarText, ViewChart,
};
use crate::calib::{CameraResult, Uncertainty};
use crate::camera::ModelKind;
use crate::geometry::Pose;
use crate::lrf::{LrfCalibration, LrfKind, LrfViewResult};
use crate::obs::Observations;
use nalgebra::{Matrix3, Vector3};
use plotters::prelude::*;
use std::fmt::Write;

pub mod photo;
pub use photo::{Photo, Photos};

use super::data::{bounds, equal_aspect};
use super::plots::{FONT, TITLE};

/// Most scan points drawn per view plot (board points and the rest each); the rest are evenly
/// subsampled, so a 30k-point LiDAR cloud stays a small SVG.
pub const MAX_DRAWN: usize = 1000;

/// Sensor kind of a result (`laser.kind`).
pub fn kind_of(cal: &LrfCalibration) -> LrfKind {
    if cal.laser.base.kind == crate::laser::LaserKind::TwoD {
        LrfKind::TwoD
    } else {
        LrfKind::ThreeD
    }
}

/// One view's scan as the calibration saw it: the points after the same cleaning as
/// [`crate::lrf::calibrate_scans`] (NaN / inf / zero-range points dropped, `z = 0` for a 2-D
/// scanner), so that [`LrfViewResult::board_point_indices`] index into it.
#[derive(Clone, Debug)]
pub struct ViewScan {
    /// Index of the view in the observations.
    pub view: usize,
    /// The scan's points (scanner frame, mm) as the calibration read them.
    pub points: Vec<[f64; 3]>,
    /// Board points' point-to-plane residuals (mm), in `board_point_indices` order; empty when
    /// the view has no pose or no board points.
    pub residuals_mm: Vec<f64>,
    /// The board indices do not fit this scan (the observations are not the result's data).
    pub mismatch: bool,
}

/// The result's views matched by name with the observations' scans.
pub fn scans(cal: &LrfCalibration, obs: &Observations) -> Vec<ViewScan> {
    let kind = kind_of(cal);
    let e = cal.extrinsic();
    cal.views
        .iter()
        .enumerate()
        .filter_map(|(i, v)| {
            let ov = obs.views.iter().find(|o| o.name == v.name)?;
            let (mut points, _, _) = crate::lrf::io::clean_points(&ov.scan_points);
            if kind == LrfKind::TwoD {
                for p in &mut points {
                    p[2] = 0.0;
                }
            }
            let mismatch = v.board_point_indices.iter().any(|&k| k >= points.len());
            let residuals_mm = match (&v.pose, mismatch) {
                (Some(pr), false) => {
                    let pose = Pose::from(pr);
                    let n = pose.r.column(2).into_owned();
                    let d = n.dot(&pose.t);
                    v.board_point_indices
                        .iter()
                        .map(|&k| n.dot(&(e.r * Vector3::from(points[k]) + e.t)) - d)
                        .collect()
                }
                _ => vec![],
            };
            Some(ViewScan {
                view: i,
                points,
                residuals_mm,
                mismatch,
            })
        })
        .collect()
}

/// Board point indices as ranges: `"3-9, 12, 15-20"`, cut after `max` ranges (`", ... (N more)"`).
pub fn index_ranges(idx: &[usize], max: usize) -> String {
    let mut runs: Vec<(usize, usize)> = vec![];
    for &k in idx {
        match runs.last_mut() {
            Some(r) if k == r.1 + 1 => r.1 = k,
            _ => runs.push((k, k)),
        }
    }
    let mut s = String::new();
    for (j, (a, b)) in runs.iter().enumerate() {
        if j == max {
            let _ = write!(s, ", ... ({} more ranges)", runs.len() - max);
            break;
        }
        if j > 0 {
            s.push_str(", ");
        }
        if a == b {
            let _ = write!(s, "{a}");
        } else {
            let _ = write!(s, "{a}-{b}");
        }
    }
    s
}

fn param_rows(
    s: &mut String,
    c: &CameraResult,
    u: &Uncertainty,
    c0: &CameraResult,
    u0: &Uncertainty,
) {
    let row = |s: &mut String, name: &str, v: [f64; 2], sd: [f64; 2], unit: &str, sci: bool| {
        let f = |x: f64, sd: bool| {
            if !x.is_finite() {
                "&ndash;".to_string()
            } else if sci {
                if sd {
                    format!("{x:.2e}")
                } else {
                    format!("{x:.5e}")
                }
            } else {
                format!("{x:.4}")
            }
        };
        let _ = writeln!(
            s,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{unit}</td></tr>",
            esc(name),
            f(v[0], false),
            f(sd[0], true),
            f(v[1], false),
            f(sd[1], true)
        );
    };
    row(s, "fx", [c.fx, c0.fx], [u.fx, u0.fx], "px", false);
    row(s, "fy", [c.fy, c0.fy], [u.fy, u0.fy], "px", false);
    if c.skew != 0.0 || u.skew > 0.0 {
        row(s, "skew", [c.skew, c0.skew], [u.skew, u0.skew], "px", false);
    }
    row(s, "cx (u0)", [c.cx, c0.cx], [u.cx, u0.cx], "px", false);
    row(s, "cy (v0)", [c.cy, c0.cy], [u.cy, u0.cy], "px", false);
    match c.model {
        ModelKind::Division => {
            let nan2 = [f64::NAN; 2];
            let (e, l) = (
                c.distortion_center.unwrap_or(nan2),
                c.lambda.unwrap_or(nan2),
            );
            let (e0, l0) = (
                c0.distortion_center.unwrap_or(nan2),
                c0.lambda.unwrap_or(nan2),
            );
            for k in 0..2 {
                row(
                    s,
                    &format!("distortion centre {}", ["du", "dv"][k]),
                    [e[k], e0[k]],
                    [u.distortion_center[k], u0.distortion_center[k]],
                    "px",
                    false,
                );
            }
            for k in 0..2 {
                row(
                    s,
                    ["l1", "l2"][k],
                    [l[k], l0[k]],
                    [u.lambda[k], u0.lambda[k]],
                    ["px^-2", "px^-4"][k],
                    true,
                );
            }
        }
        ModelKind::Brown => {
            let b = c.brown.unwrap_or([f64::NAN; 5]);
            let b0 = c0.brown.unwrap_or([f64::NAN; 5]);
            for (k, name) in ["k1", "k2", "p1", "p2", "k3"].iter().enumerate() {
                row(s, name, [b[k], b0[k]], [u.brown[k], u0.brown[k]], "", true);
            }
        }
    }
}

/// Rotation vector (deg) of `r`.
fn rotvec_deg(r: &Matrix3<f64>) -> Vector3<f64> {
    nalgebra::Rotation3::from_matrix(r).scaled_axis() * 180.0 / std::f64::consts::PI
}

/// Render the report of a 2-D / 3-D result. `obs`: the observations with the scans the result
/// came from (adds the per-point residuals and the per-view board point plots). The per-view
/// pictures are drawn on a grey frame; [`render_lrf_html_with_photos`] puts the camera photos
/// under them.
pub fn render_lrf_html(cal: &LrfCalibration, obs: Option<&Observations>) -> String {
    render_lrf_html_with_photos(cal, obs, &Photos::new())
}

/// [`render_lrf_html`] with the camera photos of the views (by view name; [`photo::Photo`],
/// [`photo::photos_of_dataset`] under the `io` feature) under each view's picture of its board
/// points at the calibrated extrinsic.
pub fn render_lrf_html_with_photos(
    cal: &LrfCalibration,
    obs: Option<&Observations>,
    photos: &Photos,
) -> String {
    let kind = kind_of(cal);
    let kname = if kind == LrfKind::TwoD {
        "2-D line scanner"
    } else {
        "3-D LiDAR"
    };
    let mut s = String::new();
    let c = &cal.camera;
    page_head(
        &mut s,
        &format!("lrfcal {} calibration report", kind.as_str()),
    );
    let n_used = cal.views.iter().filter(|v| v.used).count();
    let n_laser = cal.views.iter().filter(|v| v.laser_used).count();
    let m = &cal.metrics;
    let _ = writeln!(
        s,
        "<h1>lrfcal calibration report: camera + {kname}</h1><p id=\"summary\">laser.kind = {}; camera {}; \
         {n_used} of {} views used by the camera, {n_laser} with board points in the scan; reprojection RMS {:.4} px; \
         board points a median {:.2} mm (RMS {:.2} mm) from the camera's board planes.</p>",
        kind.as_str(),
        super::html::setup_text(c, &cal.board),
        cal.views.len(),
        m.reprojection_rms_px,
        m.point_plane_median_mm,
        m.point_plane_rms_mm
    );

    // Extrinsic
    let l = &cal.laser;
    let r = l.base.rotation;
    let t = l.base.translation;
    let (rs, ts) = (l.rotation_std_deg, l.translation_std_mm);
    let rv = rotvec_deg(&Matrix3::from_fn(|i, j| r[i][j]));
    let _ = writeln!(
        s,
        "<h2>Laser extrinsic</h2><p><b>laser-to-camera</b>: X<sub>camera</sub> = R X<sub>laser</sub> + t (mm); \
         R = [{:.6} {:.6} {:.6}; {:.6} {:.6} {:.6}; {:.6} {:.6} {:.6}] (rotation vector ({:.3}, {:.3}, {:.3}) deg).</p>",
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
        rv[0], rv[1], rv[2]
    );
    let _ = writeln!(s, "<table id=\"extrinsic\"><tr><th class=\"l\">parameter</th><th>value</th><th>std. dev. (1&sigma;)</th><th class=\"l\">unit</th></tr>");
    for k in 0..3 {
        let _ = writeln!(
            s,
            "<tr><td class=\"l\">translation t{}</td><td>{:.3}</td><td>{}</td><td class=\"l\">mm</td></tr>",
            ["x", "y", "z"][k],
            t[k],
            opt(Some(ts[k]), 3)
        );
    }
    for k in 0..3 {
        let _ = writeln!(
            s,
            "<tr><td class=\"l\">rotation, small angle about camera {}</td><td>&ndash;</td><td>{}</td><td class=\"l\">deg</td></tr>",
            ["x", "y", "z"][k],
            opt(Some(rs[k]), 4)
        );
    }
    let d = l.base.direction;
    let _ = writeln!(
        s,
        "<tr><td class=\"l\">laser z axis{}</td><td>({:.6}, {:.6}, {:.6})</td><td></td><td class=\"l\"></td></tr></table>",
        if kind == LrfKind::TwoD { " (scan-plane normal)" } else { "" },
        d[0],
        d[1],
        d[2]
    );
    let _ = writeln!(
        s,
        "<p>Ranges of the board points: {:.0}&ndash;{:.0} mm. The rotation's uncertainty is that of a small extra rotation of R about each camera axis (R' = exp([w]) R, w in deg); the 6x6 covariance of (w, t) is in the result file, <code>laser.covariance</code>.</p>",
        l.base.range_span_mm[0], l.base.range_span_mm[1]
    );

    // Camera
    let _ = writeln!(
        s,
        "<h2>Camera</h2><table id=\"parameters\"><tr><th class=\"l\">parameter</th><th>joint</th><th>std. dev. (1&sigma;)</th>\
         <th>camera only</th><th>std. dev. (1&sigma;)</th><th class=\"l\">unit</th></tr>"
    );
    param_rows(
        &mut s,
        c,
        &cal.uncertainty,
        &cal.camera_only,
        &cal.camera_only_uncertainty,
    );
    let _ = writeln!(s, "</table><p>Joint: the camera refined together with the laser's point-to-plane residuals (board poses free); camera only: the corners alone.</p>");
    let _ = writeln!(
        s,
        "<table id=\"metrics\"><tr><th class=\"l\">metric</th><th>value</th></tr>\
         <tr><td class=\"l\">reprojection RMS (px)</td><td>{:.4}</td></tr>\
         <tr><td class=\"l\">point-to-plane median / RMS (mm)</td><td>{:.3} / {:.3}</td></tr>\
         <tr><td class=\"l\">closed-form start, RMS point-to-plane (mm)</td><td>{:.3}</td></tr>\
         <tr><td class=\"l\">noise weights: corner px / scan mm</td><td>{:.3} / {:.3}</td></tr>\
         <tr><td class=\"l\">board points, outliers rejected</td><td>{}, {}</td></tr>\
         <tr><td class=\"l\">iterations</td><td>{}</td></tr></table>",
        m.reprojection_rms_px,
        m.point_plane_median_mm,
        m.point_plane_rms_mm,
        m.closed_form_rms_mm,
        m.sigma_corner_px,
        m.sigma_scan_mm,
        m.n_board_points,
        m.n_outlier_points,
        m.iterations
    );

    warnings_section(&mut s, &cal.warnings, &cal.routine);

    // Views
    let scans = obs.map(|o| scans(cal, o));
    super::html::scanner_views(&mut s, &cal.views);
    let _ = writeln!(s, "<p>Board point indices (first runs; all of them in the result file, <code>views[].board_point_indices</code>) count the scan's points in file order after NaN, infinite and zero-range points are dropped.</p>");

    // Residuals
    let _ = writeln!(
        s,
        "<h2 id=\"residuals\">Point-to-plane residuals</h2><div class=\"grid\">"
    );
    figure(
        &mut s,
        "plane-per-view",
        "Per view: median |point-to-plane distance| and RMS of the board points to the camera's board plane (mm); views whose laser data were not used are crossed in red.",
        &plane_bars(&cal.views, m.point_plane_rms_mm),
    );
    if let Some(sc) = &scans {
        figure(
            &mut s,
            "plane-scatter",
            "Every board point's signed point-to-plane residual (mm), by view (a view whose board is bent, mis-segmented or mis-timed stands out).",
            &plane_scatter(cal, sc),
        );
    }
    let _ = writeln!(s, "</div>");

    // Board points per view
    let _ = writeln!(s, "<h2 id=\"board-points\">Board points per view</h2>");
    let _ = writeln!(
        s,
        "<p>Per view, the camera {} with the printed pattern's outline at the view's calibrated pose (blue), the scan points taken as the board's projected into it at the calibrated extrinsic and camera (orange), and, dashed red, the rings that should have crossed the pattern by that geometry but gave fewer than 3 board points. {}</p>",
        if photos.is_empty() { "image frame (photos not given to the report: grey)" } else { "photo" },
        match &scans {
            None => "The scans are not available to the report (give the observations / dataset: <code>lrfcal report RESULT --dataset DIR</code>): only the outline is drawn; the indices of the board points are in the views table.".to_string(),
            Some(_) if kind == LrfKind::TwoD => format!("Beside it, the top view of the scan plane around the board: red the board points, grey the rest of the scan (at most {MAX_DRAWN} drawn); the dashed line is where the camera's board plane, mapped by the extrinsic, cuts the scan plane."),
            Some(_) => format!("Beside it, the cloud around the board as the sensor sees it (azimuth to the left, elevation up, deg): red the board points, grey the rest (at most {MAX_DRAWN} drawn)."),
        }
    );
    if obs.is_none() {
        let _ = writeln!(
            s,
            "<p id=\"no-scans\">No scans: the pictures show the pattern's outline only.</p>"
        );
    }
    let _ = writeln!(s, "<div class=\"grid\">");
    for (i, rv) in cal.views.iter().enumerate() {
        let v = scans
            .as_ref()
            .and_then(|sc| sc.iter().find(|v| v.view == i));
        let (pic, drawn) = photo::view_picture(cal, rv, v, photos.get(&rv.name));
        let cap = photo::caption(rv, &drawn, v);
        let side = match v {
            Some(v) if !v.mismatch && !rv.board_point_indices.is_empty() => {
                if kind == LrfKind::TwoD {
                    scan_2d(cal, rv, v)
                } else {
                    scan_3d(rv, v)
                }
            }
            Some(_) => "<div class=\"warn\">no board points in this scan</div>".to_string(),
            None => String::new(),
        };
        figure(&mut s, &format!("scan-{i}"), &cap, &format!("{pic}{side}"));
    }
    let _ = writeln!(s, "</div>");
    page_foot(
        &mut s,
        &format!("2-D/3-D result format {}", cal.format_version),
    );
    s
}

/// View names as axis labels of a plot `w` px wide: as they are when they fit (about 7 px a
/// character), else without their extension and then without the prefix all of them share
/// ("target01.jpg".."target15.jpg" -> "01".."15", "target1.jpg".."target3.jpg" -> "1".."3").
pub fn short_names(views: &[LrfViewResult], w: u32) -> Vec<String> {
    let fits = |v: &[String]| {
        let m = v.iter().map(|s| s.chars().count()).max().unwrap_or(0);
        (m * 7 + 6) * v.len().max(1) <= w.saturating_sub(130) as usize
    };
    let mut names: Vec<String> = views.iter().map(|v| v.name.clone()).collect();
    if fits(&names) {
        return names;
    }
    names = names
        .into_iter()
        .map(|n| match n.rsplit_once('.') {
            Some((a, _)) if !a.is_empty() => a.to_string(),
            _ => n,
        })
        .collect();
    if fits(&names) || names.len() < 2 {
        return names;
    }
    let first: Vec<char> = names[0].chars().collect();
    let mut k = first.len();
    for n in &names[1..] {
        k = k.min(n.chars().zip(&first).take_while(|(a, b)| a == *b).count());
    }
    let shortest = names.iter().map(|n| n.chars().count()).min().unwrap_or(0);
    let k = k.min(shortest.saturating_sub(1));
    names
        .into_iter()
        .map(|n| n.chars().skip(k).collect())
        .collect()
}

/// Median and RMS point-to-plane bars per view ([`super::plots::view_bar_chart`]).
fn plane_bars(views: &[LrfViewResult], overall_rms: f64) -> String {
    let names = short_names(views, views_width(views.len()));
    let rows: Vec<BarPair> = views
        .iter()
        .map(|v| BarPair {
            left: v.point_plane_median_mm,
            right: v.point_plane_rms_mm,
            left_grey: false,
            right_grey: false,
            crossed: !v.laser_used,
        })
        .collect();
    let text = BarText {
        name: "point-to-plane per view",
        caption: "Per-view point-to-plane distance",
        unit: "mm",
        legend: ["median |distance|", "RMS", "laser data not used"],
        overall: Some((overall_rms, format!("overall RMS {overall_rms:.2} mm"))),
    };
    view_bar_chart(&text, &names, &rows)
}

/// Every `len / max`-th index (all when fewer than `max`).
fn every(len: usize, max: usize) -> impl Iterator<Item = usize> {
    let step = len.div_ceil(max.max(1)).max(1);
    (0..len).step_by(step)
}

/// Signed point-to-plane residuals by view (strip plot, deterministic jitter).
fn plane_scatter(cal: &LrfCalibration, sc: &[ViewScan]) -> String {
    let n = cal.views.len().max(1);
    let w = views_width(cal.views.len());
    svg("point-to-plane scatter", w, 400, |root| {
        let all: Vec<f64> = sc
            .iter()
            .flat_map(|v| v.residuals_mm.iter().map(|x| x.abs()))
            .filter(|x| x.is_finite())
            .collect();
        let top = all.iter().copied().reduce(f64::max).unwrap_or(1.0);
        let med = crate::stats::median_mut(&mut all.clone()).unwrap_or(1.0);
        // robust sigma 1.4826 median |r|; clip beyond 6 of them
        let m = top.min(6.0 * 1.4826 * med).max(1e-3) * 1.1;
        let names = short_names(&cal.views, w);
        let mut chart = view_chart(
            root,
            "Board points' point-to-plane residuals, by view",
            &names,
            -m..m,
            "n . (R p + t) - d (mm)",
        )?;
        for v in sc {
            let c = view_color(v.view);
            let x0 = v.view as f64;
            let r = &v.residuals_mm;
            chart.draw_series(every(r.len(), 400).map(|k| {
                let jit = ((k as f64 * 0.618_034) % 1.0 - 0.5) * 0.6;
                Circle::new((x0 + jit, r[k].clamp(-m, m)), 2, c.filled())
            }))?;
        }
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(-0.5, 0.0), (n as f64 - 0.5, 0.0)],
            BLACK.mix(0.5),
        )))?;
        Ok(())
    })
}

const GREY: RGBColor = RGBColor(150, 150, 150);

/// An equal-aspect chart around `pts` on a `w` x `h` plot (y labels `yl` px wide), padded by
/// `frac` of the points' larger span plus `abs`; with its x and y ranges.
#[allow(clippy::type_complexity)]
fn chart_around<'a, 'b>(
    root: &'a Area<'b>,
    pts: impl Iterator<Item = (f64, f64)>,
    [frac, abs]: [f64; 2],
    [w, h, yl]: [u32; 3],
    caption: String,
) -> Result<(ViewChart<'a, 'b>, [f64; 2], [f64; 2]), Box<dyn std::error::Error>> {
    let (bx, by) = bounds(pts).unwrap_or(([-1.0, 1.0], [-1.0, 1.0]));
    let pad = frac * (bx[1] - bx[0]).max(by[1] - by[0]) + abs;
    let (xr, yr) = equal_aspect(
        [bx[0] - pad, bx[1] + pad],
        [by[0] - pad, by[1] + pad],
        w as f64 - 80.0,
        h as f64 - 90.0,
    );
    let chart = ChartBuilder::on(root)
        .caption(caption, TITLE)
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(yl)
        .build_cartesian_2d(xr[0]..xr[1], yr[0]..yr[1])?;
    Ok((chart, xr, yr))
}

/// 2-D scan around the board, top view of the scan plane, with the camera's board line.
fn scan_2d(cal: &LrfCalibration, rv: &LrfViewResult, v: &ViewScan) -> String {
    let (w, h) = (440u32, 400u32);
    svg(&format!("scan {}", rv.name), w, h, |root| {
        let board: Vec<(f64, f64)> = rv
            .board_point_indices
            .iter()
            .map(|&k| (v.points[k][0], v.points[k][1]))
            .collect();
        // the board and the sensor, with a margin
        let (mut chart, xr, yr) = chart_around(
            root,
            board.iter().copied().chain(std::iter::once((0.0, 0.0))),
            [0.15, 200.0],
            [w, h, 60],
            format!("{}: scan plane", rv.name),
        )?;
        chart
            .configure_mesh()
            .x_labels(6)
            .y_labels(8)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .x_desc("laser x (mm)")
            .y_desc("laser y (mm)")
            .label_style(FONT)
            .draw()?;
        let inside =
            |p: &[f64; 3]| p[0] >= xr[0] && p[0] <= xr[1] && p[1] >= yr[0] && p[1] <= yr[1];
        let rest: Vec<(f64, f64)> = v
            .points
            .iter()
            .filter(|p| inside(p))
            .map(|p| (p[0], p[1]))
            .collect();
        chart.draw_series(
            every(rest.len(), MAX_DRAWN).map(|k| Circle::new(rest[k], 1, GREY.filled())),
        )?;
        chart.draw_series(
            every(board.len(), MAX_DRAWN).map(|k| Circle::new(board[k], 2, RED.filled())),
        )?;
        chart.draw_series(std::iter::once(TriangleMarker::new(
            (0.0, 0.0),
            6,
            BLACK.filled(),
        )))?;
        // the camera's board plane in the laser frame: n_l . x = d_l, cut by z = 0
        if let Some(pr) = &rv.pose {
            let e = cal.extrinsic();
            let pose = Pose::from(pr);
            let n = pose.r.column(2).into_owned();
            let nl = e.r.transpose() * n;
            let dl = n.dot(&pose.t) - n.dot(&e.t);
            let (a, b) = (nl.x, nl.y);
            let nn = (a * a + b * b).sqrt();
            if nn > 1e-6 {
                // the point of the line nearest the board points' centroid, the line along (-b, a)
                let c = board.iter().fold((0.0, 0.0), |s, p| (s.0 + p.0, s.1 + p.1));
                let c = (c.0 / board.len() as f64, c.1 / board.len() as f64);
                let off = (a * c.0 + b * c.1 - dl) / (nn * nn);
                let p0 = (c.0 - a * off, c.1 - b * off);
                // a little longer than the board points' extent
                let (ex, ey) = bounds(board.iter().copied()).unwrap_or(([0.0; 2], [0.0; 2]));
                let half = (ex[1] - ex[0]).hypot(ey[1] - ey[0]) * 0.75 + 100.0;
                let dir = (-b / nn, a / nn);
                let line = [
                    (p0.0 - dir.0 * half, p0.1 - dir.1 * half),
                    (p0.0 + dir.0 * half, p0.1 + dir.1 * half),
                ];
                let segs: Vec<Vec<(f64, f64)>> = (0..20)
                    .step_by(2)
                    .map(|k| {
                        let f = |t: f64| {
                            (
                                line[0].0 + (line[1].0 - line[0].0) * t,
                                line[0].1 + (line[1].1 - line[0].1) * t,
                            )
                        };
                        vec![f(k as f64 / 20.0), f((k + 1) as f64 / 20.0)]
                    })
                    .collect();
                chart.draw_series(
                    segs.into_iter()
                        .map(|s| PathElement::new(s, BLUE.mix(0.8).stroke_width(2))),
                )?;
            }
        }
        Ok(())
    })
}

/// 3-D cloud around the board as the sensor sees it: azimuth (to the left) x elevation.
fn scan_3d(rv: &LrfViewResult, v: &ViewScan) -> String {
    let (w, h) = (440u32, 400u32);
    svg(&format!("scan {}", rv.name), w, h, |root| {
        // the board's mean direction sets the azimuth origin (no wrap at +-180 deg)
        let mut c = Vector3::zeros();
        for &k in &rv.board_point_indices {
            c += Vector3::from(v.points[k]).normalize();
        }
        let az0 = c.y.atan2(c.x);
        let ang = |p: &[f64; 3]| -> (f64, f64) {
            let mut a = p[1].atan2(p[0]) - az0;
            if a > std::f64::consts::PI {
                a -= std::f64::consts::TAU;
            } else if a < -std::f64::consts::PI {
                a += std::f64::consts::TAU;
            }
            // azimuth grows to the left (y left): plotted leftwards
            (-a.to_degrees(), p[2].atan2(p[0].hypot(p[1])).to_degrees())
        };
        let board: Vec<(f64, f64)> = rv
            .board_point_indices
            .iter()
            .map(|&k| ang(&v.points[k]))
            .collect();
        let (mut chart, xr, yr) = chart_around(
            root,
            board.iter().copied(),
            [0.5, 2.0],
            [w, h, 50],
            format!("{}: cloud around the board", rv.name),
        )?;
        chart
            .configure_mesh()
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .x_desc("- azimuth (deg)")
            .y_desc("elevation (deg)")
            .label_style(FONT)
            .draw()?;
        let rest: Vec<(f64, f64)> = v
            .points
            .iter()
            .map(ang)
            .filter(|q| q.0 >= xr[0] && q.0 <= xr[1] && q.1 >= yr[0] && q.1 <= yr[1])
            .collect();
        chart.draw_series(
            every(rest.len(), MAX_DRAWN).map(|k| Circle::new(rest[k], 1, GREY.filled())),
        )?;
        chart.draw_series(
            every(board.len(), MAX_DRAWN).map(|k| Circle::new(board[k], 1, RED.filled())),
        )?;
        Ok(())
    })
}
