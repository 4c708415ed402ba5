//! The 1-D page of the report ([`render_html`]) and the page parts every report shares.

use super::{data, plots};

use crate::calib::Calibration;
use crate::camera::ModelKind;
use crate::obs::Observations;
use std::fmt::Write;

/// Number of yaw angles pre-rendered for the 3-D view's slider.
pub const YAW_STEPS: usize = 8;

/// `class` of every plot's `<figure>`; the page has one `<svg>` per figure except the 3-D
/// figure, which holds [`YAW_STEPS`] (one shown at a time).
pub const PLOT_CLASS: &str = "plot";

/// HTML-escape text.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

pub(super) fn opt(x: Option<f64>, prec: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.prec$}"),
        _ => "&ndash;".into(),
    }
}

pub(super) fn figure(out: &mut String, id: &str, caption: &str, body: &str) {
    let _ = writeln!(
        out,
        "<figure class=\"{PLOT_CLASS}\" id=\"{id}\">{body}<figcaption>{}</figcaption></figure>",
        esc(caption)
    );
}

pub(super) const CSS: &str = "body{font-family:sans-serif;margin:24px;color:#222;max-width:1400px}\
h1{font-size:1.6em}h2{margin-top:1.6em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}\
th{background:#f3f3f3}td.l,th.l{text-align:left}tr.rejected td{color:#a00;background:#fff3f3}\
.grid{display:flex;flex-wrap:wrap;gap:18px}figure{margin:0}figcaption{font-size:.9em;color:#555;max-width:600px}\
td.idx{font-size:.8em;max-width:260px}.warn{color:#a35a00}.flag{color:#b00;font-weight:bold}.plot-error{color:#fff;background:#b00;padding:8px}\
svg{display:block}";

/// Render the report. `obs` (the observations the calibration came from) is optional: with it,
/// the coverage plot shows every view's corners, rejected views included; without it, the used
/// views' corners are rebuilt from their poses and residuals.
pub fn render_html(cal: &Calibration, obs: Option<&Observations>) -> String {
    let mut s = String::new();
    let c = &cal.camera;
    page_head(&mut s, "lrfcal calibration report");
    let n_used = cal.views.iter().filter(|v| v.used).count();
    let _ = writeln!(
        s,
        "<h1>lrfcal calibration report</h1><p>{}; \
         {} of {} views used; reprojection RMS {:.4} px.</p>",
        setup_text(c, &cal.board),
        n_used,
        cal.views.len(),
        cal.metrics.reprojection_rms_px
    );

    // Parameters
    let u = &cal.uncertainty;
    let _ = writeln!(s, "<h2>Parameters</h2><table id=\"parameters\"><tr><th class=\"l\">parameter</th><th>value</th><th>std. dev. (1&sigma;)</th><th class=\"l\">unit</th></tr>");
    let row = |s: &mut String, name: &str, v: f64, sd: f64, unit: &str, sci: bool| {
        let (vs, ss) = if sci {
            (format!("{v:.5e}"), format!("{sd:.2e}"))
        } else {
            (format!("{v:.4}"), format!("{sd:.4}"))
        };
        let _ = writeln!(
            s,
            "<tr><td class=\"l\">{}</td><td>{vs}</td><td>{ss}</td><td class=\"l\">{unit}</td></tr>",
            esc(name)
        );
    };
    row(&mut s, "fx", c.fx, u.fx, "px", false);
    row(&mut s, "fy", c.fy, u.fy, "px", false);
    if c.skew != 0.0 || u.skew > 0.0 {
        row(&mut s, "skew", c.skew, u.skew, "px", false);
    }
    row(&mut s, "cx (u0)", c.cx, u.cx, "px", false);
    row(&mut s, "cy (v0)", c.cy, u.cy, "px", false);
    match c.model {
        ModelKind::Division => {
            if let (Some(e), Some(l)) = (c.distortion_center, c.lambda) {
                row(
                    &mut s,
                    "distortion centre du",
                    e[0],
                    u.distortion_center[0],
                    "px",
                    false,
                );
                row(
                    &mut s,
                    "distortion centre dv",
                    e[1],
                    u.distortion_center[1],
                    "px",
                    false,
                );
                row(&mut s, "l1", l[0], u.lambda[0], "px^-2", true);
                row(&mut s, "l2", l[1], u.lambda[1], "px^-4", true);
            }
        }
        ModelKind::Brown => {
            if let Some(b) = c.brown {
                for (k, name) in ["k1", "k2", "p1", "p2", "k3"].iter().enumerate() {
                    row(&mut s, name, b[k], u.brown[k], "", true);
                }
            }
        }
    }
    if let Some(l) = &cal.laser {
        for k in 0..3 {
            row(
                &mut s,
                &format!("beam origin {}", ["X", "Y", "Z"][k]),
                l.origin[k],
                u.origin_mm[k],
                "mm",
                false,
            );
        }
        let d = l.direction;
        let _ = writeln!(
            s,
            "<tr><td class=\"l\">beam direction</td><td>({:.6}, {:.6}, {:.6})</td><td>{:.4}</td><td class=\"l\">deg</td></tr>",
            d[0], d[1], d[2], u.direction_deg
        );
        // only the terms the range model estimates: a fixed term has no std to show
        use crate::calib::RangeModel as Rm;
        if matches!(l.range_model, Rm::Scale | Rm::OffsetScale) {
            row(
                &mut s,
                "range scale",
                l.range_scale,
                u.range_scale,
                "",
                false,
            );
        }
        if matches!(l.range_model, Rm::Offset | Rm::OffsetScale) {
            row(
                &mut s,
                "range offset",
                l.range_offset_mm,
                u.range_offset_mm,
                "mm",
                false,
            );
        }
    }
    let _ = writeln!(s, "</table>");
    if let Some(l) = &cal.laser {
        let r = l.rotation;
        let t = l.translation;
        let _ = writeln!(
            s,
            "<p>Laser extrinsic, <b>laser-to-camera</b> (X<sub>camera</sub> = R X<sub>laser</sub> + t, mm; the roll about the beam is a convention): \
             R = [{:.6} {:.6} {:.6}; {:.6} {:.6} {:.6}; {:.6} {:.6} {:.6}], t = ({:.3}, {:.3}, {:.3}) mm. \
             Laser {} beam, ranges {:.0}&ndash;{:.0} mm calibrated.</p>",
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
            t[0], t[1], t[2],
            if l.visible { "visible" } else { "invisible" },
            l.range_span_mm[0], l.range_span_mm[1]
        );
    }
    let m = &cal.metrics;
    let _ = writeln!(
        s,
        "<table id=\"metrics\"><tr><th class=\"l\">metric</th><th>value</th></tr>\
         <tr><td class=\"l\">reprojection RMS (px)</td><td>{:.4}</td></tr>\
         <tr><td class=\"l\">E_rp, mean corner distance (px, eq. 37)</td><td>{:.4}</td></tr>\
         <tr><td class=\"l\">E_dr (px, eq. 35)</td><td>{:.4}</td></tr>\
         <tr><td class=\"l\">spot RMS (px)</td><td>{}</td></tr>\
         <tr><td class=\"l\">range RMS (mm)</td><td>{}</td></tr>\
         <tr><td class=\"l\">noise weights: corner px / spot px / range mm</td><td>{:.3} / {:.3} / {:.3}</td></tr>\
         <tr><td class=\"l\">iterations, cost</td><td>{}, {:?}</td></tr></table>",
        m.reprojection_rms_px,
        m.e_rp,
        m.e_dr,
        opt(m.spot_rms_px, 4),
        opt(m.range_rms_mm, 4),
        m.sigma_corner_px,
        m.sigma_spot_px,
        m.sigma_range_mm,
        m.iterations,
        m.cost
    );

    warnings_section(&mut s, &cal.warnings, &cal.routine);

    // Views
    views_section(
        &mut s,
        &cal.views,
        &[
            ("spot residual (px)", "", &|v| opt(v.spot_residual_px, 3)),
            ("range (mm)", "", &|v| opt(v.range_mm, 1)),
            ("range residual (mm)", "", &|v| opt(v.range_residual_mm, 3)),
            ("reason / note", "l", &|v| {
                esc(v.reason.as_deref().unwrap_or(""))
            }),
        ],
    );

    // Residuals
    let _ = writeln!(s, "<h2 id=\"residuals\">Residuals</h2><div class=\"grid\">");
    let caption = if cal.views.iter().any(|v| v.spot_residual_px.is_some()) {
        "Corner RMS and laser spot residual per view; rejected views are grey and crossed in red."
    } else {
        "Corner RMS per view; rejected views are grey and crossed in red."
    };
    figure(&mut s, "per-view", caption, &plots::view_bars(cal));
    figure(
        &mut s,
        "scatter",
        "Corner residuals of all used views, one colour per view (cf. the paper's Figure 9).",
        &plots::residual_scatter(cal),
    );
    let _ = writeln!(s, "</div>");

    // Coverage and distortion
    let corners = data::corners(cal, obs);
    let cov = data::Coverage::of(c.image_size, &corners, 8, 6);
    let (empty, empty_border, border) = cov.empty();
    let _ = writeln!(s, "<h2>Coverage and distortion</h2>");
    if empty_border > 0 {
        let _ = writeln!(
            s,
            "<p class=\"flag\" id=\"coverage-flag\">{empty_border} of {border} border cells of the 8x6 grid have no corners: \
             the distortion there is extrapolated. Add views with the board near those edges and corners.</p>"
        );
    } else if empty > 0 {
        let _ = writeln!(s, "<p class=\"warn\" id=\"coverage-flag\">{empty} interior cells of the 8x6 grid have no corners.</p>");
    } else {
        let _ = writeln!(
            s,
            "<p id=\"coverage-flag\">Every cell of the 8x6 grid has corners.</p>"
        );
    }
    let field = data::Field::of(cal, 33, 25);
    let _ = writeln!(s, "<div class=\"grid\">");
    figure(&mut s, "coverage", "Observed corners by view (grey crosses: rejected views); cells without corners are red on the border, orange inside.", &plots::coverage(cal, &corners, &cov));
    figure(&mut s, "distortion", "Displacement from the distorted to the ideal pixel (division model, eq. 2): colour and contours give its length, arrows its direction (scaled).", &plots::distortion_field(cal, &field));
    let _ = writeln!(s, "</div>");

    // Scene
    let scene = data::Scene::of(cal);
    let _ = writeln!(s, "<h2>Camera, boards and beam</h2><div class=\"grid\">");
    let mut rot = String::from("<div id=\"scene3d\">");
    for k in 0..YAW_STEPS {
        let yaw = 0.2 + k as f64 * std::f64::consts::TAU / YAW_STEPS as f64;
        let _ = write!(
            rot,
            "<div class=\"yaw\" data-k=\"{k}\"{}>{}</div>",
            if k == 0 {
                ""
            } else {
                " style=\"display:none\""
            },
            plots::scene_3d(&scene, yaw, 0.35)
        );
    }
    let _ = write!(
        rot,
        "</div><label>rotate <input type=\"range\" id=\"yaw\" min=\"0\" max=\"{}\" value=\"0\" step=\"1\"></label>\
         <script>(function(){{var s=document.getElementById('yaw');if(!s)return;s.addEventListener('input',function(){{\
         var d=document.querySelectorAll('#scene3d .yaw');for(var i=0;i<d.length;i++){{d[i].style.display=(String(i)===s.value)?'':'none';}}}});}})();</script>",
        YAW_STEPS - 1
    );
    figure(&mut s, "scene-3d", "Camera frustum (black), board poses (one colour per view), laser beam (red) and the spots at the measured ranges (cf. the paper's Figure 10). Drag the slider to turn the view.", &rot);
    figure(
        &mut s,
        "scene-top",
        "Top view (x-z plane).",
        &plots::scene_2d(&scene, "Top view", [0, 2], ["x (mm)", "z (mm)"]),
    );
    figure(
        &mut s,
        "scene-side",
        "Side view (z-y plane).",
        &plots::scene_2d(&scene, "Side view", [2, 1], ["z (mm)", "y up (mm)"]),
    );
    let _ = writeln!(s, "</div>");

    // Laser
    let _ = writeln!(s, "<h2>Laser residuals against range</h2>");
    let has_laser = cal.views.iter().any(|v| {
        v.range_mm.is_some() && (v.spot_residual_px.is_some() || v.range_residual_mm.is_some())
    });
    if has_laser {
        figure(&mut s, "laser-range", "Spot and range residuals against the range reading. A trend in the range residual means a range scale error, a constant shift an offset (see --range-model).", &plots::laser_vs_range(cal));
        if cal
            .views
            .iter()
            .any(|v| v.range_test.is_some() || v.spot_test.is_some())
        {
            let alpha = cal.metrics.noise.as_ref().map_or(1e-3, |n| n.outlier_alpha);
            figure(&mut s, "laser-tests", &format!("Outlier test of each spot and range: the residual over its own predicted standard deviation (noise estimated from the data, leverage 1 - h_ii included; externally studentized, Pope's tau test), with the threshold at a {} % false-alarm rate per datum. Red crosses: set aside (tested by their prediction).", 100.0 * alpha), &plots::standardized_residuals(cal));
        }
    } else {
        let _ = writeln!(
            s,
            "<p id=\"no-laser\">No laser readings in this calibration.</p>"
        );
    }
    page_foot(&mut s, &format!("result format {}", cal.format_version));
    s
}

/// The page's head (`<title>`, the style sheet), shared by every report.
pub(super) fn page_head(s: &mut String, title: &str) {
    let _ = writeln!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"generator\" content=\"lrfcal {}\"><title>{}</title>\
         <style>{CSS}</style></head><body>",
        env!("CARGO_PKG_VERSION"),
        esc(title)
    );
}

/// The page's end: the version line (`format`: which result format) and the self-check read by
/// the headless-browser tests (how many plot SVGs the browser parsed and how many it laid out
/// with a non-zero size).
pub(super) fn page_foot(s: &mut String, format: &str) {
    let _ = writeln!(
        s,
        "<p style=\"color:#888\">Generated by lrfcal {} ({format}).</p>",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        "<script>(function(){{var n=0,v=0,l=document.querySelectorAll('figure.{PLOT_CLASS} svg');\
         for(var i=0;i<l.length;i++){{n++;var r=l[i].getBoundingClientRect();if(r.width>0&&r.height>0)v++;}}\
         document.body.setAttribute('data-svg-count',n);document.body.setAttribute('data-svg-visible',v);}})();</script></body></html>"
    );
}

/// The camera and board of a report's first line: `Division model, image 1280x1024, board 9x6
/// inner corners of 30 mm`.
pub(super) fn setup_text(c: &crate::calib::CameraResult, board: &crate::obs::Board) -> String {
    format!(
        "{:?} model, image {}x{}, board {}x{} inner corners of {} mm",
        c.model, c.image_size[0], c.image_size[1], board.cols, board.rows, board.square_mm
    )
}

/// A view result of any laser kind: the first columns of its row in the views table.
pub(super) trait ViewRow {
    /// Name, used, laser used, corners, corner RMS (px).
    fn head(&self) -> ViewHead<'_>;
}

/// Every laser kind's view result, through its [`crate::calib::ViewBase`].
impl<V: std::ops::Deref<Target = crate::calib::ViewBase>> ViewRow for V {
    fn head(&self) -> ViewHead<'_> {
        ViewHead(
            &self.name,
            self.used,
            self.laser_used,
            self.n_corners,
            self.corner_rms_px,
        )
    }
}

/// A column of the views table after the first ones: header, cell class ("" right-aligned
/// numbers, "l" left-aligned text) and the cell of a view (HTML, escaped).
pub(super) type Column<'c, V> = (&'c str, &'c str, &'c dyn Fn(&V) -> String);

/// The "Views" section of every report: heading and [`views_table`] of `views`, with the
/// columns `cols` after the first ones.
pub(super) fn views_section<V: ViewRow>(s: &mut String, views: &[V], cols: &[Column<'_, V>]) {
    let _ = writeln!(s, "<h2>Views</h2>");
    let heads: Vec<(&str, &str)> = cols.iter().map(|(h, c, _)| (*h, *c)).collect();
    views_table(
        s,
        &heads,
        views
            .iter()
            .map(|v| (v.head(), cols.iter().map(|(_, _, cell)| cell(v)).collect())),
    );
}

/// The views section of a 2-D / 3-D scanner's report ([`super::lrf`]): scan points, board
/// candidates and points, outliers, point-to-plane residuals, board point indices.
pub(super) fn scanner_views(s: &mut String, views: &[crate::lrf::LrfViewResult]) {
    let idx =
        |v: &crate::lrf::LrfViewResult| esc(&super::lrf::index_ranges(&v.board_point_indices, 4));
    views_section(
        s,
        views,
        &[
            ("scan points", "", &|v| v.n_scan_points.to_string()),
            ("board candidates", "", &|v| v.n_candidates.to_string()),
            ("board points", "", &|v| v.n_board_points.to_string()),
            ("outliers", "", &|v| v.n_outliers.to_string()),
            ("point-to-plane median (mm)", "", &|v| {
                opt(v.point_plane_median_mm, 3)
            }),
            ("point-to-plane RMS (mm)", "", &|v| {
                opt(v.point_plane_rms_mm, 3)
            }),
            ("board point indices", "l idx", &idx),
            ("reason / note", "l", &|v| {
                esc(v.reason.as_deref().unwrap_or(""))
            }),
        ],
    );
}

/// The first columns of a row of the views table, the same in every report: the view's name,
/// used, laser used, number of corners, corner RMS (px).
pub(super) struct ViewHead<'a>(pub &'a str, pub bool, pub bool, pub usize, pub Option<f64>);

/// The views table (`id="views"`): view, used, laser used, corners, corner RMS, then the columns `cols`
/// (header, cell class: "" right-aligned numbers, "l" left-aligned text) whose cells (HTML,
/// escaped by the caller) each row brings; a row of a view not used has class `rejected`.
pub(super) fn views_table<'a>(
    s: &mut String,
    cols: &[(&str, &str)],
    rows: impl IntoIterator<Item = (ViewHead<'a>, Vec<String>)>,
) {
    use std::fmt::Write;
    let class = |c: &str| {
        if c.is_empty() {
            String::new()
        } else {
            format!(" class=\"{c}\"")
        }
    };
    let _ = write!(
        s,
        "<table id=\"views\"><tr><th class=\"l\">view</th><th>used</th><th>laser used</th><th>corners</th><th>corner RMS (px)</th>"
    );
    for (h, c) in cols {
        let _ = write!(
            s,
            "<th{}>{}</th>",
            class(c.split(' ').next().unwrap_or("")),
            esc(h)
        );
    }
    let _ = writeln!(s, "</tr>");
    for (ViewHead(name, used, laser_used, n_corners, rms), cells) in rows {
        let _ = write!(
            s,
            "<tr class=\"{}\"><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{n_corners}</td><td>{}</td>",
            if used { "used" } else { "rejected" },
            esc(name),
            if used { "yes" } else { "<b>no</b>" },
            if laser_used { "yes" } else { "no" },
            opt(rms, 4),
        );
        for (k, cell) in cells.iter().enumerate() {
            let c = cols.get(k).map_or("", |c| c.1);
            let _ = write!(s, "<td{}>{cell}</td>", class(c));
        }
        let _ = writeln!(s, "</tr>");
    }
    let _ = writeln!(s, "</table>");
}

/// The report's warnings section (`id="warnings"`, one `li.warn` per warning that changes the
/// result), then the routine ones counted per kind with every view they name (`id="routine"`,
/// one `li.routine` per kind), shared by the 1-D and the 2-D / 3-D report.
pub(super) fn warnings_section(
    s: &mut String,
    warnings: &[crate::calib::Warning],
    routine: &[crate::error::RoutineNote],
) {
    use std::fmt::Write;
    let _ = writeln!(s, "<h2>Warnings</h2>");
    if warnings.is_empty() {
        let _ = writeln!(s, "<p id=\"warnings\">None.</p>");
    } else {
        let _ = writeln!(s, "<ul id=\"warnings\">");
        for w in warnings {
            let _ = writeln!(s, "<li class=\"warn\">{}</li>", esc(&w.to_string()));
        }
        let _ = writeln!(s, "</ul>");
    }
    if !routine.is_empty() {
        let _ = writeln!(
            s,
            "<p>Routine notes (expected on good data; the result stands):</p><ul id=\"routine\">"
        );
        for n in routine {
            let _ = writeln!(
                s,
                "<li class=\"routine\" data-kind=\"{}\">{}: {} view(s): {}</li>",
                n.kind,
                esc(&n.message),
                n.views.len(),
                esc(&n.views.join(", "))
            );
        }
        let _ = writeln!(s, "</ul>");
    }
}
