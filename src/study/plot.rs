//! Line plots as SVG: one figure of side-by-side panels sharing a caption, each panel with
//! labelled axes (units in the label) and a legend.

use super::error::StudyError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One curve.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates, as many as `x`.
    pub y: Vec<f64>,
}

/// One set of axes.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Panel heading.
    pub title: String,
    /// x-axis label with unit, e.g. `time (s)`.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
    /// Top of the y axis when the data's own range would leave the legend no room (e.g. a
    /// normalized creep force that reaches its bound 1); `None`: from the data.
    pub y_top: Option<f64>,
}

/// Panel width and height in SVG pixels.
const PANEL_WIDTH_PX: u32 = 620;
const PANEL_HEIGHT_PX: u32 = 460;
/// Height kept for the figure caption above the panels.
const CAPTION_HEIGHT_PX: u32 = 44;

/// Colour-blind-safe palette (Okabe–Ito), in the order series are drawn.
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Axis range covering every finite point, padded so curves do not sit on the frame.
fn range(values: impl Iterator<Item = f64>, pad_fraction: f64) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    // A flat series would give an empty axis; give it a unit (or 10 %) of room instead.
    let pad = if span > 0.0 { span * pad_fraction } else { (lo.abs() * 0.1).max(1.0) };
    (lo - pad, hi + pad)
}

/// The legend corner that hides the fewest data points. The legend box is estimated as a
/// fraction of the plot area (the SVG backend cannot measure text exactly anyway).
fn legend_position(panel: &Panel, x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
    let longest = panel.series.iter().map(|s| s.label.chars().count()).max().unwrap_or(0) as f64;
    let w = (0.08 + longest * 0.0135).min(0.9);
    let h = (0.05 + 0.055 * panel.series.len() as f64).min(0.9);
    let candidates = [
        (SeriesLabelPosition::UpperRight, 1.0 - w, 1.0, 1.0 - h, 1.0),
        (SeriesLabelPosition::LowerRight, 1.0 - w, 1.0, 0.0, h),
        (SeriesLabelPosition::UpperLeft, 0.0, w, 1.0 - h, 1.0),
        (SeriesLabelPosition::LowerLeft, 0.0, w, 0.0, h),
        (SeriesLabelPosition::MiddleRight, 1.0 - w, 1.0, 0.5 - h / 2.0, 0.5 + h / 2.0),
    ];
    let count = |(x0, x1, y0, y1): (f64, f64, f64, f64)| {
        panel
            .series
            .iter()
            .flat_map(|s| s.x.iter().zip(&s.y))
            .filter(|(&px, &py)| {
                let u = (px - x.0) / (x.1 - x.0);
                let v = (py - y.0) / (y.1 - y.0);
                // A margin around the box: curves just outside it still crowd the text.
                u >= x0 - 0.03 && u <= x1 + 0.03 && v >= y0 - 0.03 && v <= y1 + 0.03
            })
            .count()
    };
    let mut best = (usize::MAX, SeriesLabelPosition::UpperRight);
    for (pos, x0, x1, y0, y1) in candidates {
        let n = count((x0, x1, y0, y1));
        if n < best.0 {
            best = (n, pos);
        }
    }
    best.1
}

fn draw_panel(area: &DrawingArea<SVGBackend, Shift>, panel: &Panel) -> Result<(), StudyError> {
    let e = |e: DrawingAreaErrorKind<_>| StudyError::Plot(format!("drawing {}: {e}", panel.title));
    let (x0, x1) = range(panel.series.iter().flat_map(|s| s.x.iter().copied()), 0.0);
    let (y0, y1) = range(panel.series.iter().flat_map(|s| s.y.iter().copied()), 0.05);
    // Start distance, speed and time axes at zero, as the dissertation's figures do.
    let x0 = if x0 >= 0.0 { 0.0 } else { x0 };
    let y0 = if y0 >= 0.0 || panel.series.iter().all(|s| s.y.iter().all(|&v| v >= 0.0)) { y0.max(0.0) } else { y0 };
    let y1 = panel.y_top.map_or(y1, |top| top.max(y1));
    let legend_at = legend_position(panel, (x0, x1), (y0, y1));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 19))
        .margin(12)
        .x_label_area_size(46)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .axis_desc_style(("sans-serif", 16))
        .label_style(("sans-serif", 13))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(e)?;
    for (i, s) in panel.series.iter().enumerate() {
        let c = colour(i);
        let points: Vec<(f64, f64)> =
            s.x.iter().zip(&s.y).filter(|(x, y)| x.is_finite() && y.is_finite()).map(|(&x, &y)| (x, y)).collect();
        // Every other series dashed, and the first drawn wider, so that curves lying on top
        // of each other stay visible.
        let style = c.stroke_width(if i == 0 { 4 } else { 2 });
        if i % 2 == 1 {
            chart.draw_series(DashedLineSeries::new(points, 7, 5, style)).map_err(e)?
        } else {
            chart.draw_series(LineSeries::new(points, style)).map_err(e)?
        }
        .label(&s.label)
        .legend(move |(x, y)| {
            // The legend sample matches the curve: two dashes for dashed series.
            let w = c.stroke_width(3);
            let dashed = i % 2 == 1;
            EmptyElement::at((x, y))
                + PathElement::new(vec![(0, 0), (if dashed { 8 } else { 22 }, 0)], w)
                + PathElement::new(if dashed { vec![(14, 0), (22, 0)] } else { vec![] }, w)
        });
    }
    chart
        .configure_series_labels()
        .position(legend_at)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    Ok(())
}

/// Writes `panels` under `caption` into an SVG file: side by side up to three, else in two
/// rows.
pub fn write_svg(path: &Path, caption: &str, panels: &[Panel]) -> Result<(), StudyError> {
    let n = u32::try_from(panels.len().max(1)).map_err(|_| StudyError::Plot("too many panels".into()))?;
    let rows = if n <= 3 { 1 } else { 2 };
    let cols = n.div_ceil(rows);
    let size = (PANEL_WIDTH_PX * cols, PANEL_HEIGHT_PX * rows + CAPTION_HEIGHT_PX);
    let root = SVGBackend::new(path, size).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| StudyError::Plot(format!("drawing {}: {e}", path.display()));
    root.fill(&WHITE).map_err(e)?;
    let (top, body) = root.split_vertically(CAPTION_HEIGHT_PX);
    top.titled(caption, ("sans-serif", 22)).map_err(e)?;
    let areas = body.split_evenly((rows as usize, cols as usize));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_pads_and_survives_flat_and_empty_data() {
        assert_eq!(range([0.0, 10.0].into_iter(), 0.1), (-1.0, 11.0));
        assert_eq!(range([5.0, 5.0].into_iter(), 0.1), (4.0, 6.0));
        assert_eq!(range(std::iter::empty(), 0.1), (0.0, 1.0));
        assert_eq!(range([f64::NAN, 2.0, 4.0].into_iter(), 0.0), (2.0, 4.0));
    }
}
