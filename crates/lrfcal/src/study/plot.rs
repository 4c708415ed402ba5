//! SVG figure of a study, after the paper's Figures 4-6: (a) E_dr, (b) the intrinsics (split in
//! focal length and principal point so that the bound stays readable), (c) E_t, (d) E_R. Each
//! panel shows the mean error of every estimator and the mean error of an efficient estimator
//! (the Cramer-Rao bound), on a logarithmic error axis so that a ratio reads the same everywhere.

use super::{Estimator, StudyError, StudyResult};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

fn color(e: Option<Estimator>) -> RGBColor {
    match e {
        Some(Estimator::Ml) => RGBColor(31, 119, 180),
        Some(Estimator::Paper) => RGBColor(230, 120, 20),
        Some(Estimator::Linear) => RGBColor(44, 160, 44),
        Some(Estimator::Brown) => RGBColor(148, 60, 190),
        None => RGBColor(0, 0, 0),
    }
}

fn perr<E: std::fmt::Debug>(e: E) -> StudyError {
    StudyError::Plot(format!("{e:?}"))
}

/// One curve: a colour (estimator, or `None` for the bound), a style (0 solid + circles,
/// 1 dashed + triangles) and the points.
struct Curve {
    who: Option<Estimator>,
    style: usize,
    pts: Vec<(f64, f64)>,
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<(), StudyError> {
    let xs: Vec<f64> = curves
        .iter()
        .flat_map(|c| c.pts.iter().map(|p| p.0))
        .collect();
    let ys: Vec<f64> = curves
        .iter()
        .flat_map(|c| c.pts.iter().map(|p| p.1))
        .filter(|y| y.is_finite() && *y > 0.0)
        .collect();
    if xs.is_empty() || ys.is_empty() {
        return Ok(());
    }
    let (x0, x1) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &x| {
        (a.0.min(x), a.1.max(x))
    });
    let pad = if x1 > x0 { 0.04 * (x1 - x0) } else { 0.5 };
    let (y0, y1) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &y| {
        (a.0.min(y), a.1.max(y))
    });
    let (y0, y1) = (y0 / 1.3, y1 * 1.3);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d((x0 - pad)..(x1 + pad), (y0..y1).log_scale())
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_labels(8)
        .y_labels(8)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .x_label_formatter(&|x| {
            if (x - x.round()).abs() < 1e-9 {
                format!("{x:.0}")
            } else {
                format!("{x:.1}")
            }
        })
        .y_label_formatter(&|y| {
            if *y >= 100.0 {
                format!("{y:.0}")
            } else {
                let d = (1 - y.log10().floor() as i32).clamp(0, 6) as usize;
                format!("{y:.d$}")
            }
        })
        .draw()
        .map_err(perr)?;
    for c in curves {
        let col = color(c.who);
        let width = if c.who.is_none() { 3 } else { 2 };
        let pts: Vec<(f64, f64)> = c
            .pts
            .iter()
            .copied()
            .filter(|p| p.1.is_finite() && p.1 > 0.0)
            .collect();
        let st = ShapeStyle {
            color: col.to_rgba(),
            filled: true,
            stroke_width: width,
        };
        if c.style == 0 {
            chart
                .draw_series(LineSeries::new(pts.clone(), st))
                .map_err(perr)?;
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, st)))
                .map_err(perr)?;
        } else {
            chart
                .draw_series(DashedLineSeries::new(pts.clone(), 8, 5, st))
                .map_err(perr)?;
            chart
                .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 5, st)))
                .map_err(perr)?;
        }
    }
    Ok(())
}

fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    ests: &[Estimator],
) -> Result<(), StudyError> {
    let font = ("sans-serif", 17).into_font();
    let mut y = 40;
    let entry = |yref: &mut i32,
                 who: Option<Estimator>,
                 label: &str,
                 style: usize|
     -> Result<(), StudyError> {
        let yy = *yref;
        let st = ShapeStyle {
            color: color(who).to_rgba(),
            filled: true,
            stroke_width: if who.is_none() { 3 } else { 2 },
        };
        let (xa, xb) = (30, 90);
        let y = yy;
        if style == 0 {
            area.draw(&PathElement::new(vec![(xa, y), (xb, y)], st))
                .map_err(perr)?;
            area.draw(&Circle::new(((xa + xb) / 2, y), 4, st))
                .map_err(perr)?;
        } else {
            area.draw(&DashedPathElement::new(vec![(xa, y), (xb, y)], 8, 5, st))
                .map_err(perr)?;
            area.draw(&TriangleMarker::new(((xa + xb) / 2, y), 5, st))
                .map_err(perr)?;
        }
        area.draw(&Text::new(
            label.to_string(),
            (xb + 14, y - 9),
            font.clone(),
        ))
        .map_err(perr)?;
        *yref += 34;
        Ok(())
    };
    for &e in ests {
        entry(&mut y, Some(e), e.label(), 0)?;
    }
    entry(&mut y, None, "Cramer-Rao bound (efficient estimator)", 0)?;
    y += 10;
    entry(&mut y, None, "solid, circles: E_fu / E_u0", 0)?;
    entry(&mut y, None, "dashed, triangles: E_fv / E_v0", 1)?;
    area.draw(&Text::new(
        "mean error over the trials; log scale".to_string(),
        (30, y),
        ("sans-serif", 15).into_font(),
    ))
    .map_err(perr)?;
    Ok(())
}

/// The study's figure as an SVG document (1500 x 900).
pub fn figure_svg(r: &StudyResult) -> Result<String, StudyError> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (1500, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(perr)?;
        let c = &r.config;
        let title = format!(
            "lrfcal study {} (paper Figure {}): {} trials/point, scenario {}, poses {}, centre {}",
            c.kind.name(),
            c.kind.figure(),
            c.trials,
            serde_json::to_value(c.scenario)
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_default(),
            c.poses.name(),
            match c.center {
                crate::calib::CenterMode::Free => "free",
                crate::calib::CenterMode::Tied => "tied",
            }
        );
        let (top, body) = root.split_vertically(36);
        top.draw(&Text::new(title, (20, 8), ("sans-serif", 20).into_font()))
            .map_err(perr)?;
        let areas = body.split_evenly((2, 3));
        let xl = c.kind.x_label();
        let ests = &c.estimators;
        let xs: Vec<f64> = r.points.iter().map(|p| p.point.x).collect();
        let est_curve = |k: usize, col: Option<usize>, style: usize| Curve {
            who: Some(ests[k]),
            style,
            pts: r
                .points
                .iter()
                .zip(&xs)
                .map(|(p, &x)| {
                    let e = &p.estimators[k];
                    (x, col.map(|c| e.cols[c].mean).unwrap_or(e.e_dr[0]))
                })
                .collect(),
        };
        let bound_curve = |col: usize, style: usize| Curve {
            who: None,
            style,
            pts: r
                .points
                .iter()
                .zip(&xs)
                .map(|(p, &x)| (x, p.bound[col].bound_mean))
                .collect(),
        };
        let pair = |a: usize, b: usize| {
            let mut v = vec![];
            for k in 0..ests.len() {
                v.push(est_curve(k, Some(a), 0));
                v.push(est_curve(k, Some(b), 1));
            }
            v.push(bound_curve(a, 0));
            v.push(bound_curve(b, 1));
            v
        };
        let single = |a: usize| {
            let mut v: Vec<Curve> = (0..ests.len()).map(|k| est_curve(k, Some(a), 0)).collect();
            v.push(bound_curve(a, 0));
            v
        };
        let dr: Vec<Curve> = (0..ests.len()).map(|k| est_curve(k, None, 0)).collect();
        panel(&areas[0], "(a) E_dr (eq. 35)", xl, "E_dr (px)", &dr)?;
        panel(
            &areas[1],
            "(b) focal length E_fu, E_fv",
            xl,
            "error (%)",
            &pair(0, 1),
        )?;
        panel(
            &areas[2],
            "(b) principal point E_u0, E_v0",
            xl,
            "error (%)",
            &pair(2, 3),
        )?;
        panel(&areas[3], "(c) beam origin E_t", xl, "E_t (mm)", &single(4))?;
        panel(
            &areas[4],
            "(d) beam direction E_R",
            xl,
            "E_R (deg)",
            &single(5),
        )?;
        legend(&areas[5], ests)?;
        root.present().map_err(perr)?;
    }
    Ok(buf)
}
