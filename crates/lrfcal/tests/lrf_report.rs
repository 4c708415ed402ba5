//! The HTML report of 2-D / 3-D scanner results: self-contained, every section present, numbers
//! from the calibration, and the scan points it shows as board points checked against the
//! simulation's ground truth.

use lrfcal::geometry::Pose;
use lrfcal::lrf::sim::{LrfRig, LrfTruth, Scanner};
use lrfcal::lrf::{calibrate_scans, LrfCalibration, LrfOptions};
use lrfcal::report::lrf::{index_ranges, scans, MAX_DRAWN};
use lrfcal::report::{esc, render_lrf_html, PLOT_CLASS};
use lrfcal::Observations;
use nalgebra::Vector3;

fn setup(scanner: Scanner, seed: u64) -> (LrfRig, Observations, LrfTruth, LrfCalibration) {
    let rig = LrfRig::new(scanner);
    let (mut obs, truth) = rig.simulate(10, 0.3, seed).expect("simulation");
    // a view without a scan (warned, laser not used) and a name to escape
    obs.views[2].scan_points.clear();
    obs.views[4].name = "<odd & name>".into();
    let cal = calibrate_scans(&obs, &LrfOptions::default()).expect("calibration");
    (rig, obs, truth, cal)
}

fn count(h: &str, pat: &str) -> usize {
    h.matches(pat).count()
}

fn check_common(html: &str, cal: &LrfCalibration) {
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.trim_end().ends_with("</html>"));
    assert_eq!(count(html, "<svg"), count(html, "</svg>"));
    assert_eq!(count(html, "class=\"plot-error\""), 0, "no plot failed");
    for bad in ["https://", "<link", "src=\"", "@import", "url("] {
        assert_eq!(count(html, bad), 0, "external reference {bad}");
    }
    assert_eq!(
        count(html, "http://"),
        count(html, "http://www.w3.org/"),
        "external reference http://"
    );
    assert!(html.contains(&format!("laser.kind = {}", cal.laser.base.kind)));
    assert!(html.contains("laser-to-camera"));
    // extrinsic with its std, the joint and the camera-only camera
    let l = &cal.laser;
    for k in 0..3 {
        assert!(html.contains(&format!("<td>{:.3}</td>", l.base.translation[k])));
        assert!(html.contains(&format!("<td>{:.3}</td>", l.translation_std_mm[k])));
        assert!(html.contains(&format!("<td>{:.4}</td>", l.rotation_std_deg[k])));
    }
    assert!(html.contains(&format!("{:.4}", cal.camera.fx)));
    assert!(html.contains(&format!("{:.4}", cal.uncertainty.fx)));
    assert!(html.contains(&format!("{:.4}", cal.camera_only.fx)));
    assert!(html.contains(&format!("{:.4}", cal.camera_only_uncertainty.fx)));
    // every view a row, names escaped, warnings and reasons shown
    assert_eq!(
        count(html, "<tr class=\"used\">") + count(html, "<tr class=\"rejected\">"),
        cal.views.len()
    );
    assert!(html.contains("&lt;odd &amp; name&gt;"));
    assert!(!html.contains("<odd & name>"));
    assert!(!cal.warnings.is_empty());
    for w in &cal.warnings {
        assert!(html.contains(&esc(&w.to_string())), "warning {w} missing");
    }
    for v in &cal.views {
        if !v.board_point_indices.is_empty() {
            assert!(html.contains(&esc(&index_ranges(&v.board_point_indices, 4))));
        }
    }
}

/// Does the ray of laser point `p` meet the true board (physical rectangle) at about `|p|`?
fn truly_on_board(rig: &LrfRig, truth: &LrfTruth, view: usize, p: &[f64; 3]) -> bool {
    let e = Pose::from(&truth.extrinsic);
    let pose = Pose::from(&truth.poses[view]);
    let inv = pose.inverse();
    let p = Vector3::from(*p);
    let o = inv.apply(&e.t);
    let v = inv.r * (e.r * p.normalize());
    if v.z.abs() < 1e-9 {
        return false;
    }
    let s = -o.z / v.z;
    let q = o + v * s;
    let [x0, x1, y0, y1] = rig.board_rect();
    s > 0.0
        && q.x >= x0
        && q.x <= x1
        && q.y >= y0
        && q.y <= y1
        && (p.norm() - s).abs() < 6.0 * truth.noise_scan_mm
}

fn check_scans(rig: &LrfRig, obs: &Observations, truth: &LrfTruth, cal: &LrfCalibration) {
    let sc = scans(cal, obs);
    assert_eq!(sc.len(), cal.views.len(), "every view matched by name");
    let mut n_board = 0;
    for v in &sc {
        let rv = &cal.views[v.view];
        assert!(!v.mismatch);
        n_board += rv.board_point_indices.len();
        for &k in &rv.board_point_indices {
            assert!(
                truly_on_board(rig, truth, v.view, &v.points[k]),
                "view {}: point {k} shown as a board point is not on the board",
                rv.name
            );
        }
        // the report's residuals are the result's
        if let Some(m) = rv.point_plane_median_mm {
            let a: Vec<f64> = v.residuals_mm.iter().map(|x| x.abs()).collect();
            let med = lrfcal::stats::median(&a);
            assert!((med - m).abs() < 1e-6, "view {}: {med} vs {m}", rv.name);
        }
    }
    assert!(n_board > 0);
    assert!(cal.views[2].board_point_indices.is_empty() && !cal.views[2].laser_used);
}

fn check_kind(scanner: Scanner, seed: u64) {
    let (rig, obs, truth, cal) = setup(scanner, seed);
    check_scans(&rig, &obs, &truth, &cal);
    let with = render_lrf_html(&cal, Some(&obs));
    if let Some(p) = std::env::var_os("LRFCAL_REPORT_OUT") {
        std::fs::write(
            format!("{}-{}.html", p.to_string_lossy(), cal.laser.base.kind),
            &with,
        )
        .unwrap();
    }
    check_common(&with, &cal);
    // per-view bars, the residual scatter and one figure per view; an SVG for every view with
    // board points (the view without a scan says so instead)
    let n_fig = count(&with, &format!("<figure class=\"{PLOT_CLASS}\""));
    assert_eq!(n_fig, 2 + cal.views.len());
    let with_pts = cal
        .views
        .iter()
        .filter(|v| !v.board_point_indices.is_empty())
        .count();
    // one picture per view (the board points in the camera image) and, per view with board
    // points, the scan plot beside it (3-D: the cloud; 2-D: the scan plane)
    assert_eq!(count(&with, "class=\"view-photo\""), cal.views.len());
    assert_eq!(count(&with, "<svg"), 2 + cal.views.len() + with_pts);
    assert!(with.contains("no board points in this scan"));
    for v in cal
        .views
        .iter()
        .filter(|v| !v.board_point_indices.is_empty())
    {
        assert!(with.contains(&format!(
            "{}: {} board points of {} scan points",
            esc(&v.name),
            v.board_point_indices.len(),
            v.n_scan_points
        )));
    }
    // board points drawn red: one circle each (up to MAX_DRAWN per view)
    let red = count(&with, "fill=\"#FF0000\"");
    let expect: usize = cal
        .views
        .iter()
        .map(|v| v.board_point_indices.len().min(MAX_DRAWN))
        .sum();
    assert!(
        red >= expect && red <= expect + 2 * cal.views.len(),
        "{red} red vs {expect}"
    );
    let without = render_lrf_html(&cal, None);
    check_common(&without, &cal);
    // the bars and one picture per view (the pattern's outline only)
    assert_eq!(
        count(&without, &format!("<figure class=\"{PLOT_CLASS}\"")),
        1 + cal.views.len()
    );
    assert_eq!(count(&without, "class=\"view-photo\""), cal.views.len());
    assert_eq!(count(&without, "<circle"), 0);
    assert!(without.contains("id=\"no-scans\""));
}

#[test]
fn report_2d_sections_and_board_points() {
    check_kind(Scanner::line_scanner(), 3);
}

#[test]
fn report_3d_sections_and_board_points() {
    check_kind(Scanner::lidar16(), 4);
}

#[test]
fn mismatched_scans_and_degenerate_results_do_not_panic() {
    let (_, mut obs, _, cal) = setup(Scanner::line_scanner(), 5);
    // a scan shorter than the result's indices: flagged, not drawn
    let i = cal
        .views
        .iter()
        .position(|v| !v.board_point_indices.is_empty())
        .unwrap();
    obs.views[i].scan_points.truncate(3);
    let html = render_lrf_html(&cal, Some(&obs));
    assert!(html.contains("the board indices do not fit this scan"));
    assert!(scans(&cal, &obs)[i].mismatch);
    let mut a = cal.clone();
    a.metrics.point_plane_rms_mm = f64::NAN;
    a.laser.translation_std_mm = [f64::NAN; 3];
    for v in &mut a.views {
        v.point_plane_median_mm = Some(f64::INFINITY);
        v.pose = None;
    }
    let h = render_lrf_html(&a, Some(&obs));
    assert!(h.contains("</html>"));
    let mut b = cal;
    b.views.clear();
    assert!(render_lrf_html(&b, Some(&obs)).contains("</html>"));
}

#[test]
fn long_view_names_shortened_on_axes() {
    let (_, _, _, mut cal) = setup(Scanner::line_scanner(), 3);
    cal.views.truncate(3);
    for (k, v) in cal.views.iter_mut().enumerate() {
        v.name = format!("target{:02}.jpg", k + 1);
    }
    assert_eq!(
        lrfcal::report::lrf::short_names(&cal.views, 2000),
        ["target01.jpg", "target02.jpg", "target03.jpg"]
    );
    assert_eq!(
        lrfcal::report::lrf::short_names(&cal.views, 300),
        ["1", "2", "3"]
    );
}

#[test]
fn index_ranges_compress_runs() {
    assert_eq!(index_ranges(&[1, 2, 3, 5, 7, 8], 10), "1-3, 5, 7-8");
    assert_eq!(index_ranges(&[], 10), "");
    assert_eq!(index_ranges(&[0, 2, 4, 6], 2), "0, 2, ... (2 more ranges)");
}

/// The numbers of attribute `name="..."` in `s`, in order.
fn attr_values(s: &str, name: &str) -> Vec<f64> {
    let pat = format!(" {name}=\"");
    s.match_indices(&pat)
        .filter_map(|(i, _)| {
            let rest = &s[i + pat.len()..];
            rest[..rest.find('"')?].parse().ok()
        })
        .collect()
}

/// Distance of `p` to the segment `a`-`b`.
fn seg_dist(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = (dx * dx + dy * dy).max(1e-12);
    let t = (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0);
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

/// Is `p` inside the closed polygon `poly` (even-odd rule)?
fn inside_polygon(p: (f64, f64), poly: &[(f64, f64)]) -> bool {
    let mut inside = false;
    for k in 0..poly.len() {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        if (a.1 > p.1) != (b.1 > p.1) && p.0 < a.0 + (p.1 - a.1) * (b.0 - a.0) / (b.1 - a.1) {
            inside = !inside;
        }
    }
    inside
}

/// Issue #14, "what the user sees": one picture per view with the camera photo embedded, the
/// view's board points drawn inside the image and inside the printed pattern's outline (so at
/// the calibrated extrinsic, not anywhere), and a ring whose board points were taken away named
/// as a ring that missed, in the result and in the picture.
#[test]
fn report_3d_photo_per_view_with_points_and_missed_rings() {
    use lrfcal::report::lrf::photo::{Photo, Photos, PHOTO_WIDTH};
    let rig = LrfRig::new(Scanner::vlp16());
    let (mut obs, truth) = rig.simulate(6, 0.3, 11).expect("simulation");
    let opts = LrfOptions::default();
    let cal0 = calibrate_scans(&obs, &opts).expect("calibration");
    // view 0: the board points of its best-covered ring removed from the scan
    let pts0 = obs.views[0].scan_points.clone();
    let ring = lrfcal::lrf::segment::rings(&pts0).expect("ring structure");
    let mut per_ring = std::collections::BTreeMap::new();
    for &k in &cal0.views[0].board_point_indices {
        *per_ring.entry(ring[k]).or_insert(0usize) += 1;
    }
    let (&r0, &n0) = per_ring.iter().max_by_key(|x| *x.1).expect("board points");
    assert!(n0 >= 10, "ring {r0}: {n0} board points");
    let el0 = {
        let on: Vec<f64> = cal0.views[0]
            .board_point_indices
            .iter()
            .filter(|&&k| ring[k] == r0)
            .map(|&k| pts0[k][2].atan2(pts0[k][0].hypot(pts0[k][1])).to_degrees())
            .collect();
        on.iter().sum::<f64>() / on.len() as f64
    };
    let drop: std::collections::BTreeSet<usize> = cal0.views[0]
        .board_point_indices
        .iter()
        .copied()
        .filter(|&k| ring[k] == r0)
        .collect();
    obs.views[0].scan_points = pts0
        .iter()
        .enumerate()
        .filter(|(k, _)| !drop.contains(k))
        .map(|(_, p)| *p)
        .collect();
    let cal = calibrate_scans(&obs, &opts).expect("calibration");
    let v0 = &cal.views[0];
    assert!(
        v0.rings_missed
            .iter()
            .any(|m| (m.elevation_deg - el0).abs() < 0.5 && m.expected_points >= 3),
        "ring at {el0:.2} deg not named as missed: {:?}",
        v0.rings_missed
    );
    assert_eq!(v0.rings_expected, v0.n_rings.map(|n| n + 1));
    // the other views: every ring expected to cross gave its points (a wrong geometry would
    // expect rings elsewhere)
    for v in &cal.views[1..] {
        assert!(
            v.rings_missed.is_empty(),
            "{}: {:?}",
            v.name,
            v.rings_missed
        );
        assert_eq!(v.rings_expected, v.n_rings, "{}", v.name);
    }
    // the photos: the simulated camera images of the views
    let photos: Photos = cal
        .views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let img = rig.render(
                &Pose::from(&truth.poses[i]),
                &lrfcal::sim::render::RenderOptions::default(),
            );
            let p =
                Photo::from_image(&image::DynamicImage::ImageRgb8(img), PHOTO_WIDTH).expect("jpeg");
            assert_eq!((p.width, p.height), (PHOTO_WIDTH, 330));
            (v.name.clone(), p)
        })
        .collect();
    let html = lrfcal::report::lrf::render_lrf_html_with_photos(&cal, Some(&obs), &photos);
    if let Some(p) = std::env::var_os("LRFCAL_REPORT_OUT") {
        std::fs::write(format!("{}-photos.html", p.to_string_lossy()), &html).unwrap();
    }
    check_common_light(&html);
    let pics: Vec<&str> = html
        .split("<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"view-photo\"")
        .skip(1)
        .map(|p| &p[..p.find("</svg>").expect("closed")])
        .collect();
    assert_eq!(pics.len(), cal.views.len(), "one picture per view");
    let [iw, ih] = cal.camera.image_size.map(|x| x as f64);
    for (v, pic) in cal.views.iter().zip(&pics) {
        assert!(pic.contains(&format!("data-view=\"{}\"", esc(&v.name))));
        assert!(
            pic.contains("<image href=\"data:image/jpeg;base64,/9j/"),
            "{}: photo",
            v.name
        );
        let start = pic.find("class=\"pattern\" points=\"").expect("outline") + 24;
        let outline: Vec<(f64, f64)> = pic[start..start + pic[start..].find('"').unwrap()]
            .split(' ')
            .map(|xy| {
                let (x, y) = xy.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect();
        let g = &pic[pic.find("class=\"board-points\"").expect("points")..];
        let g = &g[..g.find("</g>").unwrap()];
        let (cx, cy) = (attr_values(g, "cx"), attr_values(g, "cy"));
        assert_eq!(cx.len(), cy.len());
        assert_eq!(
            cx.len(),
            v.board_point_indices.len().min(1500),
            "{}",
            v.name
        );
        assert!(cx.len() >= 10, "{}: {} points", v.name, cx.len());
        // inside the outline, or (range noise along the laser's ray, seen from the camera
        // ~140 mm away, moves a point sideways by up to ~10 mm at 3 sigma) within 12 px of it
        let mut off = 0;
        for (&x, &y) in cx.iter().zip(&cy) {
            assert!((0.0..=iw).contains(&x) && (0.0..=ih).contains(&y));
            if !inside_polygon((x, y), &outline) {
                off += 1;
                let d = outline
                    .windows(2)
                    .map(|w| seg_dist((x, y), w[0], w[1]))
                    .fold(f64::INFINITY, f64::min);
                assert!(d < 12.0, "{}: ({x}, {y}) {d:.1} px off the board", v.name);
            }
        }
        assert!(
            off * 50 <= cx.len(),
            "{}: {off} of {} off the board",
            v.name,
            cx.len()
        );
    }
    // the missed ring drawn in view 0's picture and listed in its caption
    let m = &v0.rings_missed[0];
    assert!(pics[0].contains(&format!("data-ring=\"{}\"", m.ring)));
    assert!(html.contains(&format!("rings that missed (dashed): ring {}", m.ring)));
}

fn check_common_light(html: &str) {
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert_eq!(count(html, "<svg"), count(html, "</svg>"));
    assert_eq!(count(html, "class=\"plot-error\""), 0);
    for bad in ["https://", "<link", "src=\"", "url("] {
        assert_eq!(count(html, bad), 0, "external reference {bad}");
    }
}
