//! The HTML report: self-contained, every plot present, numbers and names from the calibration.

use lrfcal::report::{render_html, PLOT_CLASS, YAW_STEPS};
use lrfcal::sim::{Noise, Rig};

fn setup() -> (lrfcal::Observations, lrfcal::Calibration) {
    let (mut obs, _) = Rig::table2()
        .simulate(12, Noise::new(0.5, 0.5, 1.0), 1, false)
        .unwrap();
    // one bad view, to be rejected and shown as such
    obs.views[3].laser_px = obs.views[3].laser_px.map(|p| [p[0] + 60.0, p[1] - 40.0]);
    obs.views[5].name = "<odd & name>".into();
    let cal = lrfcal::calibrate(&obs, &Default::default()).unwrap();
    (obs, cal)
}

fn count(h: &str, pat: &str) -> usize {
    h.matches(pat).count()
}

#[test]
fn report_has_every_plot_and_no_external_resource() {
    let (obs, cal) = setup();
    for html in [render_html(&cal, Some(&obs)), render_html(&cal, None)] {
        if std::env::var_os("LRFCAL_REPORT_OUT").is_some() {
            std::fs::write(std::env::var("LRFCAL_REPORT_OUT").unwrap(), &html).unwrap();
        }
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.trim_end().ends_with("</html>"));
        let figures = count(&html, &format!("<figure class=\"{PLOT_CLASS}\""));
        // issue 13 added the laser data's standardized-residual plot (#laser-tests)
        assert_eq!(figures, 9, "9 figures");
        assert!(html.contains("id=\"laser-tests\""));
        // 8 single plots + the 3-D slider's pre-rendered angles
        assert_eq!(count(&html, "<svg"), 8 + YAW_STEPS);
        assert_eq!(count(&html, "</svg>"), 8 + YAW_STEPS);
        assert_eq!(
            count(&html, "plot-error"),
            count(&html, ".plot-error"),
            "no plot failed"
        );
        // offline: nothing fetched
        for bad in ["http://", "https://", "<link", "src=\"", "@import", "url("] {
            let n = html.matches(bad).filter(|_| true).count();
            let allowed = if bad == "http://" {
                count(&html, "http://www.w3.org/")
            } else {
                0
            };
            assert_eq!(n, allowed, "external reference {bad}");
        }
        // names escaped, parameters and views present
        assert!(html.contains("&lt;odd &amp; name&gt;"));
        assert!(!html.contains("<odd & name>"));
        assert!(html.contains(&format!("{:.4}", cal.camera.fx)));
        assert!(html.contains(&format!("{:.4}", cal.uncertainty.fx)));
        assert!(html.contains("laser-to-camera"));
        assert_eq!(
            count(&html, "<tr class=\"used\">") + count(&html, "<tr class=\"rejected\">"),
            cal.views.len()
        );
    }
}

#[test]
fn rejected_views_and_reasons_shown() {
    let (obs, cal) = setup();
    let html = render_html(&cal, Some(&obs));
    let r = cal.views[3]
        .reason
        .as_deref()
        .expect("the corrupted spot should be flagged");
    assert!(r.contains("spot"), "{r}");
    for v in &cal.views {
        if let Some(r) = &v.reason {
            assert!(
                html.contains(&lrfcal::report::esc(r)),
                "reason '{r}' missing"
            );
        }
    }
    for w in &cal.warnings {
        assert!(html.contains(&lrfcal::report::esc(&w.to_string())));
    }
}

#[test]
fn coverage_flags_empty_border() {
    // Table-2 boards stay near the centre at these ranges: some border cells are empty.
    let (obs, cal) = setup();
    let corners = lrfcal::report::data::corners(&cal, Some(&obs));
    let cov = lrfcal::report::data::Coverage::of(cal.camera.image_size, &corners, 8, 6);
    let (_, eb, _) = cov.empty();
    let html = render_html(&cal, Some(&obs));
    assert_eq!(
        eb > 0,
        html.contains("border cells of the 8x6 grid have no corners")
    );
    // corners rebuilt from poses + residuals match the observations
    let rebuilt = lrfcal::report::data::corners(&cal, None);
    for rv in &rebuilt {
        let ov = &obs.views[rv.view];
        let cal_v = &cal.views[rv.view];
        for (r, p) in cal_v.residuals.iter().zip(&rv.px) {
            let o = ov.corners[r[0] as usize].unwrap();
            assert!((o[0] - p[0]).abs() < 1e-6 && (o[1] - p[1]).abs() < 1e-6);
        }
    }
}

#[test]
fn distortion_field_and_contours() {
    let (_, cal) = setup();
    let f = lrfcal::report::data::Field::of(&cal, 33, 25);
    // Table-2 pincushion: ideal pixels move inwards, ~28 % of the corner radius
    let max = f.max_norm();
    assert!(max > 100.0 && max < 250.0, "{max}");
    for l in lrfcal::report::plots::contour_levels(max) {
        let segs = f.contour(l);
        assert!(!segs.is_empty(), "level {l}");
        // every contour point lies at about |disp| = level: check against the model
        let cam = cal.camera();
        for s in segs.iter().take(50) {
            let p = nalgebra::Vector2::new(s[0].0, s[0].1);
            let d = (cam.undistort(&p).unwrap() - p).norm();
            assert!((d - l).abs() < 0.1 * l + 0.5, "level {l}: {d}");
        }
    }
}

#[test]
fn report_without_laser() {
    let (obs, mut cal) = setup();
    cal.laser = None;
    for v in &mut cal.views {
        v.spot_residual_px = None;
        v.range_residual_mm = None;
    }
    let html = render_html(&cal, Some(&obs));
    assert_eq!(count(&html, "<figure class=\"plot\""), 7);
    assert!(html.contains("No laser readings"));
    assert!(!html.contains("plot '"));
}

#[test]
fn degenerate_results_do_not_panic() {
    let (_, cal) = setup();
    let mut a = cal.clone();
    a.camera.image_size = [0, 0];
    a.metrics.reprojection_rms_px = f64::NAN;
    let _ = render_html(&a, None);
    let mut b = cal.clone();
    b.views.clear();
    let html = render_html(&b, None);
    assert!(html.contains("</html>"));
    let mut c = cal;
    for v in &mut c.views {
        v.pose = None;
        v.residuals.clear();
        v.corner_rms_px = Some(f64::INFINITY);
    }
    c.camera.lambda = Some([-1e-3, 0.0]); // model undefined over most of the image
    let _ = render_html(&c, None);
}

#[test]
fn range_scale_error_shows_as_a_trend() {
    // ranges read 3 % long, calibrated without a range model: the range-residual trend line of
    // the report's laser plot must show it (positive slope), and not without the error.
    let slope = |scale: f64| {
        let (mut obs, _) = Rig::table2()
            .simulate(16, Noise::new(0.3, 0.3, 0.3), 4, false)
            .unwrap();
        for v in &mut obs.views {
            v.range_mm = v.range_mm.map(|r| r * scale);
        }
        // range model none imposed (the default `auto` would fit the 3 % scale away)
        let opts = lrfcal::Options {
            range_model_auto: false,
            ..Default::default()
        };
        let cal = lrfcal::calibrate(&obs, &opts).unwrap();
        let pts: Vec<(f64, f64)> = cal
            .views
            .iter()
            .filter(|v| v.laser_used)
            .filter_map(|v| Some((v.range_mm?, v.range_residual_mm?)))
            .collect();
        let html = render_html(&cal, Some(&obs));
        let (_, b) = lrfcal::report::plots::line_fit(&pts).unwrap();
        assert!(html.contains(&format!("trend: {:+.3} mm per m", b * 1000.0)));
        b * 1000.0
    };
    let bad = slope(1.03);
    let good = slope(1.0);
    eprintln!("trend mm/m: 3 % scale error {bad:.3}, none {good:.3}");
    assert!(
        bad.abs() > 3.0 * good.abs().max(0.5),
        "bad {bad} good {good}"
    );
}

/// An invisible beam (no spot anywhere): the laser figure holds the range panel only, no empty
/// spot panel; a visible beam keeps both.
#[test]
fn invisible_beam_report_has_no_empty_spot_panel() {
    let (obs, cal) = setup();
    let visible = render_html(&cal, Some(&obs));
    assert!(visible.contains("Laser spot residual vs range"));
    assert!(visible.contains("Range residual (measured - predicted) vs range"));
    let mut inv = cal.clone();
    for v in &mut inv.views {
        v.spot_residual_px = None;
    }
    let html = render_html(&inv, Some(&obs));
    assert!(!html.contains("Laser spot residual vs range"));
    // nor an empty spot series in the per-view bars (issue 19: only plots that have data)
    assert!(per_view_svg(&visible).contains("laser spot residual"));
    assert!(!per_view_svg(&html).contains("laser spot residual"));
    assert!(html.contains("Range residual (measured - predicted) vs range"));
    assert!(!html.contains("plot '"), "a plot failed to render");
}

#[test]
fn routine_warnings_round_trip_through_the_result_file_and_show_in_the_report() {
    use lrfcal::error::{routine_notes, Warning, WarningKind};
    let (obs, mut cal) = setup();
    let front_end = [
        Warning::spot_saturated(Some("0002"), 4),
        Warning::spot_saturated(Some("0007"), 1),
        Warning::corners_unrefined("0003", 2, false),
        Warning::view("0004", "view skipped: unreadable".into()).of_kind(WarningKind::ViewSkipped),
    ];
    lrfcal::error::merge_routine(&mut cal.routine, routine_notes(&front_end));
    assert_eq!(cal.routine.len(), 2, "{:?}", cal.routine);
    let text = serde_json::to_string(&cal).unwrap();
    assert!(
        text.contains(r#""kind":"spot_saturated""#),
        "kind in the file"
    );
    let back: lrfcal::Calibration = serde_json::from_str(&text).unwrap();
    assert_eq!(back.routine, cal.routine);
    assert_eq!(back.routine[0].views, ["0002", "0007"]);
    assert_eq!(back.routine[0].count, 2);
    // the result-changing warnings keep their kind through the file too
    assert_eq!(
        back.warnings.iter().map(|w| w.kind).collect::<Vec<_>>(),
        cal.warnings.iter().map(|w| w.kind).collect::<Vec<_>>()
    );
    // a file without the list (written before it existed) reads back with none
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("routine");
    let old: lrfcal::Calibration = serde_json::from_value(v).unwrap();
    assert!(old.routine.is_empty());
    let html = render_html(&back, Some(&obs));
    assert_eq!(count(&html, "<li class=\"routine\""), 2);
    assert!(html.contains("data-kind=\"spot_saturated\""));
    assert!(html.contains("2 view(s): 0002, 0007"));
    assert!(html.contains("data-kind=\"corners_left_out\""));
}

/// The SVG of the per-view bar chart of a report.
fn per_view_svg(html: &str) -> &str {
    let at = html.find("id=\"per-view\"").expect("per-view figure");
    let svg = at + html[at..].find("<svg").expect("its svg");
    &html[svg..svg + html[svg..].find("</svg>").expect("svg end")]
}

/// `(x, rotated, text)` of every `<text>` of an SVG whose text is in `names`.
fn labels_of(svg: &str, names: &[String]) -> Vec<(f64, bool, String)> {
    let mut out = vec![];
    for el in svg.split("<text").skip(1) {
        let Some((attrs, rest)) = el.split_once('>') else {
            continue;
        };
        let text = rest.split("</text>").next().unwrap_or("").trim();
        if !names.iter().any(|n| n == text) {
            continue;
        }
        let x: f64 = attrs
            .split("x=\"")
            .nth(1)
            .and_then(|a| a.split('"').next())
            .and_then(|a| a.parse().ok())
            .expect("x of a label");
        out.push((x, attrs.contains("rotate(90"), text.to_string()));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// Issue 19: the per-view chart stays readable up to 200 views: its x labels never overlap
/// (horizontal names at least their width apart, turned ones at least a line of 14 px text
/// apart), the first view is labelled, and enough views are named to find one by its neighbours
/// (at least every 10th).
#[test]
fn per_view_labels_do_not_overlap_up_to_200_views() {
    let (_, cal) = setup();
    for n in [8usize, 30, 60, 200] {
        let mut big = cal.clone();
        big.views = (0..n)
            .map(|i| {
                let mut v = cal.views[i % cal.views.len()].clone();
                // short names stand horizontal under a few views
                v.name = if n <= 8 {
                    format!("v{i}")
                } else {
                    format!("frame_{i:04}.png")
                };
                v
            })
            .collect();
        let names: Vec<String> = big.views.iter().map(|v| v.name.clone()).collect();
        let html = render_html(&big, None);
        assert!(!html.contains("plot '"), "a plot failed to render");
        let labels = labels_of(per_view_svg(&html), &names);
        assert_eq!(labels[0].2, names[0], "{n} views: first view labelled");
        assert_eq!(
            labels[0].1,
            n > 8,
            "{n} views: names turned only when they do not fit"
        );
        assert!(
            labels.len() * 10 >= n,
            "{n} views: only {} labels",
            labels.len()
        );
        for w in labels.windows(2) {
            let gap = w[1].0 - w[0].0;
            // 14 px sans-serif: a digit or a lower-case letter is at most about 8 px wide
            let need = if w[0].1 {
                14.0
            } else {
                8.0 * w[0].2.len() as f64
            };
            assert!(
                gap >= need,
                "{n} views: labels {} and {} {gap:.1} px apart, need {need}",
                w[0].2,
                w[1].2
            );
        }
        eprintln!(
            "{n} views: {} labels, rotated {}",
            labels.len(),
            labels[0].1
        );
    }
}
