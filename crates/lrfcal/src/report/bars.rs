//! Plots with one column per view, shared by the 1-D and the 2-D / 3-D report: the view axis
//! ([`view_chart`]) and the paired per-view bars ([`view_bar_chart`]).

use super::plots::{svg, Area, FONT, TITLE};
use crate::calib::Calibration;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Approximate advance of one character of the axis font (sans-serif 14 px), px.
const CHAR_PX: f64 = 8.0;
/// Distance between two rotated x labels: the font's height and a gap, px.
pub const ROTATED_PITCH_PX: f64 = 18.0;
/// Longest x label drawn (characters); a longer view name keeps its last characters.
const MAX_LABEL_CHARS: usize = 18;

/// How the view names sit under a [`view_chart`] whose plot is `plot_px` wide: every name
/// horizontal when each fits in its column, else turned 90 degrees and only every `step`-th
/// view labelled so that two labels are at least [`ROTATED_PITCH_PX`] apart (a tick stays on
/// every view).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct XLabels {
    /// Label every `step`-th view (0, step, 2 step, ...).
    pub step: usize,
    /// Names turned 90 degrees (reading downwards).
    pub rotated: bool,
    /// Height of the label area under the plot, px.
    pub area_px: u32,
}

impl XLabels {
    /// The layout of `names` on a plot `plot_px` wide.
    pub fn of(names: &[String], plot_px: f64) -> Self {
        let n = names.len().max(1);
        let per_view = plot_px / n as f64;
        let longest = names
            .iter()
            .map(|s| s.chars().count().min(MAX_LABEL_CHARS))
            .max()
            .unwrap_or(1);
        let text_px = longest as f64 * CHAR_PX;
        if text_px + 6.0 <= per_view {
            return Self {
                step: 1,
                rotated: false,
                area_px: 60,
            };
        }
        Self {
            step: (ROTATED_PITCH_PX / per_view).ceil().max(1.0) as usize,
            rotated: true,
            area_px: (text_px as u32 + 40).clamp(60, 200),
        }
    }
}

/// A view name as drawn under the axis: at most [`MAX_LABEL_CHARS`] characters, the end kept
/// (where frame numbers differ).
fn label(name: &str) -> String {
    let n = name.chars().count();
    if n <= MAX_LABEL_CHARS {
        name.to_string()
    } else {
        let tail: String = name.chars().skip(n - (MAX_LABEL_CHARS - 1)).collect();
        format!("\u{2026}{tail}")
    }
}

/// A chart over the views: x the view index (labelled with `names`, laid out by [`XLabels`]),
/// y `y`, with the mesh drawn (shared by the per-view bars and strip plots of every report).
pub fn view_chart<'a, 'b>(
    root: &'a Area<'b>,
    caption: &str,
    names: &[String],
    y: std::ops::Range<f64>,
    y_desc: &str,
) -> Result<ViewChart<'a, 'b>, Box<dyn std::error::Error>> {
    const MARGIN: u32 = 12;
    const Y_AREA: u32 = 60;
    let n = names.len().max(1);
    let plot_px = f64::from(root.dim_in_pixel().0.saturating_sub(2 * MARGIN + Y_AREA));
    let layout = XLabels::of(names, plot_px);
    let mut chart = ChartBuilder::on(root)
        .caption(caption, TITLE)
        .margin(MARGIN)
        .x_label_area_size(layout.area_px)
        .y_label_area_size(Y_AREA)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), y.clone())?;
    let horizontal = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && !layout.rotated {
            names.get(i as usize).map(|s| label(s)).unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&horizontal)
        .x_desc("view")
        .y_desc(y_desc)
        .label_style(FONT)
        .axis_desc_style(FONT)
        .draw()?;
    if layout.rotated {
        // plotters centres a turned label on its tick (half of it inside the plot): draw them
        // here, starting just under the axis and reading downwards
        let base = root.get_base_pixel();
        let style = TextStyle::from(FONT.into_font())
            .transform(FontTransform::Rotate90)
            .pos(Pos::new(HPos::Left, VPos::Center));
        for (i, name) in names.iter().enumerate().step_by(layout.step) {
            let (px, py) = chart.backend_coord(&(i as f64, y.start));
            root.draw(&Text::new(
                label(name),
                (px - base.0, py - base.1 + 8),
                style.clone(),
            ))?;
        }
    }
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
        // a series no view has (no spot on an invisible beam, no rejected view) is not drawn
        // and has no legend entry
        type Side = fn(&BarPair) -> (Option<f64>, bool);
        let sides: [(Side, f64, RGBColor, RGBColor, &str); 2] = [
            (
                |v| (v.left, v.left_grey),
                -0.38,
                blue,
                RGBColor(170, 170, 170),
                t.legend[0],
            ),
            (
                |v| (v.right, v.right_grey),
                0.0,
                orange,
                RGBColor(210, 210, 210),
                t.legend[1],
            ),
        ];
        for (side, x0, colour, grey, legend) in sides {
            if rows.iter().all(|v| side(v).0.is_none()) {
                continue;
            }
            chart
                .draw_series(rows.iter().enumerate().filter_map(|(i, v)| {
                    let (r, greyed) = side(v);
                    let x = i as f64 + x0;
                    let c = if greyed { grey } else { colour };
                    r.map(|r| Rectangle::new([(x, 0.0), (x + 0.38, clip(r))], c.filled()))
                }))?
                .label(legend)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                });
        }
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
        if rows.iter().any(|v| v.crossed) {
            chart
                .draw_series(
                    rows.iter()
                        .enumerate()
                        .filter(|(_, v)| v.crossed)
                        .map(|(i, _)| Cross::new((i as f64, ymax * 0.04), 7, RED.stroke_width(3))),
                )?
                .label(t.legend[2])
                .legend(|(x, y)| Cross::new((x + 6, y), 5, RED.stroke_width(3)));
        }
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
