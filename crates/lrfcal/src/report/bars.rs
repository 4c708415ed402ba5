//! Plots with one column per view, shared by the 1-D and the 2-D / 3-D report: the view axis
//! ([`view_chart`]) and the paired per-view bars ([`view_bar_chart`]).

use super::plots::{svg, Area, FONT, TITLE};
use crate::calib::Calibration;
use plotters::prelude::*;

/// A chart over the views: x the view index (labelled with `names`), y `y`, with the mesh
/// drawn (shared by the per-view bars and strip plots of every report).
pub fn view_chart<'a, 'b>(
    root: &'a Area<'b>,
    caption: &str,
    names: &[String],
    y: std::ops::Range<f64>,
    y_desc: &str,
) -> Result<ViewChart<'a, 'b>, Box<dyn std::error::Error>> {
    let n = names.len().max(1);
    let mut chart = ChartBuilder::on(root)
        .caption(caption, TITLE)
        .margin(12)
        .x_label_area_size(60)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), y)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n.min(40))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .x_desc("view")
        .y_desc(y_desc)
        .label_style(FONT)
        .draw()?;
    Ok(chart)
}

/// The chart type of [`view_chart`].
pub type ViewChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Width of a plot with one column per view.
pub fn views_width(n: usize) -> u32 {
    (240 + 28 * n.max(1) as u32).clamp(560, 1200)
}

/// One view's pair of bars in [`view_bar_chart`].
pub struct BarPair {
    /// Left (blue) bar.
    pub left: Option<f64>,
    /// Right (orange) bar.
    pub right: Option<f64>,
    /// Draw the left bar grey (its data not used).
    pub left_grey: bool,
    /// Draw the right bar grey.
    pub right_grey: bool,
    /// Cross the view in red.
    pub crossed: bool,
}

/// The words of a [`view_bar_chart`].
pub struct BarText<'a> {
    /// Plot name (for an error marker).
    pub name: &'a str,
    /// Caption above the chart.
    pub caption: &'a str,
    /// Unit of the y axis.
    pub unit: &'a str,
    /// Legend of the left and right bars and of the red cross.
    pub legend: [&'a str; 3],
    /// The overall value drawn as a line, with its legend.
    pub overall: Option<(f64, String)>,
}

/// Two bars per view (e.g. corner RMS and spot residual; point-to-plane median and RMS), scaled
/// to the typical bar: a bar beyond 4x the median is clipped and labelled with its value.
pub fn view_bar_chart(t: &BarText, names: &[String], rows: &[BarPair]) -> String {
    let n = rows.len().max(1);
    let w = views_width(rows.len());
    svg(t.name, w, 380, |root| {
        let mut vals: Vec<f64> = rows
            .iter()
            .flat_map(|v| [v.left, v.right])
            .flatten()
            .filter(|x| x.is_finite())
            .collect();
        let top = vals.iter().copied().reduce(f64::max).unwrap_or(1.0);
        let median = crate::stats::median_mut(&mut vals).unwrap_or(1.0);
        let ymax = top.min(4.0 * median).max(1e-3) * 1.7; // headroom for the legend
        let clip = |r: f64| r.min(ymax);
        let mut chart = view_chart(root, t.caption, names, 0.0..ymax, t.unit)?;
        let blue = RGBColor(31, 119, 180);
        let orange = RGBColor(255, 127, 14);
        chart
            .draw_series(rows.iter().enumerate().filter_map(|(i, v)| {
                let x = i as f64;
                let c = if v.left_grey {
                    RGBColor(170, 170, 170).filled()
                } else {
                    blue.filled()
                };
                v.left
                    .map(|r| Rectangle::new([(x - 0.38, 0.0), (x, clip(r))], c))
            }))?
            .label(t.legend[0])
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], blue.filled()));
        chart
            .draw_series(rows.iter().enumerate().filter_map(|(i, v)| {
                let x = i as f64;
                let c = if v.right_grey {
                    RGBColor(210, 210, 210).filled()
                } else {
                    orange.filled()
                };
                v.right
                    .map(|r| Rectangle::new([(x, 0.0), (x + 0.38, clip(r))], c))
            }))?
            .label(t.legend[1])
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], orange.filled()));
        chart.draw_series(rows.iter().enumerate().flat_map(|(i, v)| {
            [v.left, v.right]
                .into_iter()
                .flatten()
                .filter(|r| *r > ymax)
                .map(move |r| {
                    Text::new(
                        format!("{r:.1}"),
                        (i as f64 - 0.3, ymax * 0.97),
                        ("sans-serif", 12).into_font(),
                    )
                })
        }))?;
        chart
            .draw_series(
                rows.iter()
                    .enumerate()
                    .filter(|(_, v)| v.crossed)
                    .map(|(i, _)| Cross::new((i as f64, ymax * 0.04), 7, RED.stroke_width(3))),
            )?
            .label(t.legend[2])
            .legend(|(x, y)| Cross::new((x + 6, y), 5, RED.stroke_width(3)));
        if let Some((r, label)) = t.overall.as_ref().filter(|(r, _)| r.is_finite()) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(-0.5, *r), (n as f64 - 0.5, *r)],
                    BLACK.mix(0.6).stroke_width(1),
                )))?
                .label(label.as_str())
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.mix(0.6)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font(FONT)
            .draw()?;
        Ok(())
    })
}

/// Per-view corner RMS and spot residual bars; rejected views greyed and crossed.
pub fn view_bars(cal: &Calibration) -> String {
    let names: Vec<String> = cal.views.iter().map(|v| v.name.clone()).collect();
    let rows: Vec<BarPair> = cal
        .views
        .iter()
        .map(|v| BarPair {
            left: v.corner_rms_px,
            right: v.spot_residual_px,
            left_grey: !v.used,
            right_grey: !v.laser_used,
            crossed: !v.used,
        })
        .collect();
    let r = cal.metrics.reprojection_rms_px;
    let text = BarText {
        name: "per-view errors",
        caption: "Per-view reprojection error",
        unit: "px",
        legend: ["corner RMS", "laser spot residual", "rejected view"],
        overall: Some((r, format!("overall RMS {r:.3} px"))),
    };
    view_bar_chart(&text, &names, &rows)
}
