//! Log-log line plots to PNG (plotters' bitmap backend). The font is embedded (assets/fonts, DejaVu Sans),
//! so no system font library is needed. Without the `plots` feature the studies skip their PNGs.

#[cfg(feature = "plots")]
use crate::error::Error;
use crate::error::Result;
use std::path::Path;

/// One plotted series: its legend and (x, y) points, both positive.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// Log-log axes (errors against dt or wall time).
#[cfg(feature = "plots")]
pub fn loglog(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<()> {
    chart(path, title, x_label, y_label, series, true, &[])
}

/// Linear axes (sweep outputs against an input).
#[cfg(feature = "plots")]
pub fn lines(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<()> {
    chart(path, title, x_label, y_label, series, false, &[])
}

/// Linear axes with a vertical bar per point of each series from `ranges[k]`'s (x, low, high) (the
/// spread over seeds).
#[cfg(feature = "plots")]
pub fn lines_with_ranges(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series], ranges: &[Vec<(f64, f64, f64)>]) -> Result<()> {
    chart(path, title, x_label, y_label, series, false, ranges)
}

#[cfg(feature = "plots")]
fn chart(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series], log: bool, ranges: &[Vec<(f64, f64, f64)>]) -> Result<()> {
    use plotters::coord::ranged1d::{Ranged, ValueFormatter};
    use plotters::coord::types::RangedCoordf64;
    use plotters::prelude::*;
    register_font();
    let fail = |e: String| Error::invalid("plot", path.display(), e, "check that the output folder is writable");
    let ok = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && (!log || (x > 0.0 && y > 0.0));
    let pts: Vec<(f64, f64)> = series.iter().flat_map(|s| s.points.iter().copied()).filter(ok).collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts.iter().chain(ranges.iter().flatten().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]).filter(ok).collect::<Vec<_>>().iter()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    // an input over two decades or more (a modulus from 1e7 to 3e11) reads on a log axis
    let log_x = !log && x0 > 0.0 && x1 >= 100.0 * x0;
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let mut builder = ChartBuilder::on(&root);
    builder.caption(title, ("sans-serif", 22)).margin(12).x_label_area_size(45).y_label_area_size(70);

    #[allow(clippy::too_many_arguments)]
    fn draw<'a, X, Y>(
        mut chart: ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
        x_label: &str,
        y_label: &str,
        series: &[Series],
        ranges: &[Vec<(f64, f64, f64)>],
        ok: &dyn Fn(&(f64, f64)) -> bool,
        fmt: &dyn Fn(&f64) -> String,
    ) -> std::result::Result<(), DrawError>
    where
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(fmt)
            .y_label_formatter(fmt)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(DrawError::of)?;
        for (k, s) in series.iter().enumerate() {
            let colour = Palette99::pick(k).to_rgba();
            let points: Vec<(f64, f64)> = s.points.iter().copied().filter(|p| ok(p)).collect();
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
                .map_err(DrawError::of)?
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, colour.filled()))).map_err(DrawError::of)?;
            if let Some(bars) = ranges.get(k) {
                let bars = bars.iter().filter(|&&(x, lo, hi)| ok(&(x, lo)) && ok(&(x, hi)) && hi > lo);
                chart.draw_series(bars.map(|&(x, lo, hi)| PathElement::new(vec![(x, lo), (x, hi)], colour.stroke_width(2)))).map_err(DrawError::of)?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(DrawError::of)?;
        Ok(())
    }
    if log {
        let c = builder.build_cartesian_2d((x0 / 1.5..x1 * 1.5).log_scale(), (y0 / 3.0..y1 * 3.0).log_scale()).map_err(|e| fail(e.to_string()))?;
        draw(c, x_label, y_label, series, ranges, &ok, &|v| format!("{v:.0e}")).map_err(|e| fail(e.to_string()))?;
    } else if log_x {
        let dy = (y1 - y0).abs().max(1e-12) * 0.1;
        let c = builder.build_cartesian_2d((x0 / 1.5..x1 * 1.5).log_scale(), RangedCoordf64::from(y0 - dy..y1 + dy)).map_err(|e| fail(e.to_string()))?;
        draw(c, x_label, y_label, series, ranges, &ok, &|v| if *v >= 1e4 || *v < 1e-2 { format!("{v:.0e}") } else { format!("{v:.3}") })
            .map_err(|e| fail(e.to_string()))?;
    } else {
        let (dx, dy) = ((x1 - x0).abs().max(1e-12) * 0.05, (y1 - y0).abs().max(1e-12) * 0.1);
        let c = builder
            .build_cartesian_2d::<RangedCoordf64, RangedCoordf64>((x0 - dx..x1 + dx).into(), (y0 - dy..y1 + dy).into())
            .map_err(|e| fail(e.to_string()))?;
        draw(c, x_label, y_label, series, ranges, &ok, &|v| format!("{v:.3}")).map_err(|e| fail(e.to_string()))?;
    }
    root.present().map_err(|e| fail(e.to_string()))?;
    Ok(())
}

#[cfg(not(feature = "plots"))]
pub fn loglog(_path: &Path, _title: &str, _x_label: &str, _y_label: &str, _series: &[Series]) -> Result<()> {
    Ok(())
}

#[cfg(not(feature = "plots"))]
pub fn lines(_path: &Path, _title: &str, _x_label: &str, _y_label: &str, _series: &[Series]) -> Result<()> {
    Ok(())
}

#[cfg(not(feature = "plots"))]
pub fn lines_with_ranges(_path: &Path, _title: &str, _x_label: &str, _y_label: &str, _series: &[Series], _ranges: &[Vec<(f64, f64, f64)>]) -> Result<()> {
    Ok(())
}

/// One panel of a small-multiples figure: its title, its axes (each in one unit) and its series, drawn
/// in the figure legend's order.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Draw reference lines of slope 1 and 2 (orders of convergence) through the panel's data.
    pub slopes: bool,
}

/// Small multiples on log-log axes: one panel per quantity, `columns` a row, with one legend above them
/// all (outside every panel's data): `legend[k]` names the k-th series of every panel, then the reference
/// slopes. Series k is drawn in style k: the first solid with filled circles, the second dashed with
/// hollow squares over it, so that where two coincide both still show.
#[cfg(feature = "plots")]
pub fn loglog_panels(path: &Path, title: &str, legend: &[&str], panels: &[Panel], columns: usize) -> Result<()> {
    use plotters::prelude::*;
    register_font();
    let fail = |e: String| Error::invalid("plot", path.display(), e, "check that the output folder is writable");
    let columns = columns.max(1);
    let rows = panels.len().div_ceil(columns).max(1);
    let width = 560 * columns as u32;
    let header = 40 + 30 * legend_lines(legend, panels.iter().any(|p| p.slopes), width as i32);
    let row_height = 380u32;
    let root = BitMapBackend::new(path, (width, header + row_height * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let (top, body) = root.split_vertically(header);
    legend_row(&top, title, legend, panels.iter().any(|p| p.slopes)).map_err(|e| fail(e.to_string()))?;
    for (area, panel) in body.split_evenly((rows, columns)).iter().zip(panels) {
        loglog_panel(area, panel).map_err(|e| fail(e.to_string()))?;
    }
    root.present().map_err(|e| fail(e.to_string()))?;
    Ok(())
}

/// How the k-th series of a panel is drawn, each so that it shows over those before it: the first thick
/// and solid with filled dots, the second dashed with hollow squares, the rest thin with wide hollow
/// rings.
#[derive(Clone, Copy, PartialEq)]
#[cfg(feature = "plots")]
enum Stroke {
    Solid,
    Dashed,
    Ringed,
}

#[cfg(feature = "plots")]
fn panel_style(k: usize) -> (plotters::style::RGBAColor, u32, Stroke) {
    use plotters::prelude::*;
    match k {
        0 => (RGBColor(31, 119, 180).to_rgba(), 3, Stroke::Solid),
        1 => (RGBColor(214, 39, 40).to_rgba(), 2, Stroke::Dashed),
        k => (Palette99::pick(k + 2).to_rgba(), 1, Stroke::Ringed),
    }
}

/// The reference slopes' styles: (order, colour).
#[cfg(feature = "plots")]
const SLOPES: [(f64, plotters::style::RGBColor); 2] = [(1.0, plotters::style::RGBColor(150, 150, 150)), (2.0, plotters::style::RGBColor(90, 90, 90))];

/// The legend's width in pixels of each entry (its mark, its text, the gap after it).
#[cfg(feature = "plots")]
fn legend_widths(legend: &[&str], slopes: bool) -> Vec<i32> {
    let mut w: Vec<i32> = legend.iter().map(|name| 34 + 9 * name.len() as i32 + 24).collect();
    if slopes {
        w.extend(SLOPES.iter().map(|_| 34 + 9 * 16 + 24));
    }
    w
}

/// Lines the legend takes in `width` pixels, its entries laid left to right and wrapped.
#[cfg(feature = "plots")]
fn legend_lines(legend: &[&str], slopes: bool, width: i32) -> u32 {
    let (mut lines, mut x) = (1, 16);
    for w in legend_widths(legend, slopes) {
        if x + w > width && x > 16 {
            lines += 1;
            x = 16;
        }
        x += w;
    }
    lines
}

#[cfg(feature = "plots")]
fn legend_row(
    area: &plotters::drawing::DrawingArea<plotters::prelude::BitMapBackend<'_>, plotters::coord::Shift>,
    title: &str,
    legend: &[&str],
    slopes: bool,
) -> std::result::Result<(), DrawError> {
    use plotters::prelude::*;
    area.draw(&Text::new(title.to_string(), (16, 8), ("sans-serif", 22))).map_err(DrawError::of)?;
    let room = area.dim_in_pixel().0 as i32;
    let widths = legend_widths(legend, slopes);
    // the next entry's place: on this line, or at the start of the next where it would run past the edge
    let mut at = (16, 50);
    let mut place = |k: usize| {
        if at.0 + widths[k] > room && at.0 > 16 {
            at = (16, at.1 + 30);
        }
        let here = at;
        at.0 += widths[k];
        here
    };
    let font = ("sans-serif", 15);
    for (k, name) in legend.iter().enumerate() {
        let (x, y) = place(k);
        let (colour, width, stroke_kind) = panel_style(k);
        let stroke = colour.stroke_width(width);
        match stroke_kind {
            Stroke::Dashed => {
                area.draw(&PathElement::new(vec![(x, y), (x + 10, y)], stroke)).map_err(DrawError::of)?;
                area.draw(&PathElement::new(vec![(x + 16, y), (x + 26, y)], stroke)).map_err(DrawError::of)?;
                area.draw(&Rectangle::new([(x + 9, y - 4), (x + 17, y + 4)], stroke)).map_err(DrawError::of)?;
            }
            Stroke::Solid => {
                area.draw(&PathElement::new(vec![(x, y), (x + 26, y)], stroke)).map_err(DrawError::of)?;
                area.draw(&Circle::new((x + 13, y), 4, colour.filled())).map_err(DrawError::of)?;
            }
            Stroke::Ringed => {
                area.draw(&PathElement::new(vec![(x, y), (x + 26, y)], stroke)).map_err(DrawError::of)?;
                area.draw(&Circle::new((x + 13, y), 7, colour.stroke_width(2))).map_err(DrawError::of)?;
            }
        }
        area.draw(&Text::new(name.to_string(), (x + 34, y - 8), font)).map_err(DrawError::of)?;
    }
    for (j, (order, colour)) in SLOPES.into_iter().enumerate().filter(|_| slopes) {
        let (x, y) = place(legend.len() + j);
        area.draw(&PathElement::new(vec![(x, y), (x + 26, y)], colour.stroke_width(1))).map_err(DrawError::of)?;
        area.draw(&Text::new(format!("slope {order:.0} (order {order:.0})"), (x + 34, y - 8), font)).map_err(DrawError::of)?;
    }
    Ok(())
}

#[cfg(feature = "plots")]
fn loglog_panel(
    area: &plotters::drawing::DrawingArea<plotters::prelude::BitMapBackend<'_>, plotters::coord::Shift>,
    panel: &Panel,
) -> std::result::Result<(), DrawError> {
    use plotters::prelude::*;
    let ok = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && x > 0.0 && y > 0.0;
    let pts: Vec<(f64, f64)> = panel.series.iter().flat_map(|s| s.points.iter().copied()).filter(ok).collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (x0, x1, y0, y1) = pts.iter().fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |(a, b, c, d), &(x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 14))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((x0 / 1.5..x1 * 1.5).log_scale(), (y0 / 3.0..y1 * 3.0).log_scale())
        .map_err(DrawError::of)?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .x_labels(5)
        .y_labels(6)
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(DrawError::of)?;
    if panel.slopes {
        // through the middle point of the first series, over its x span
        let first: Vec<(f64, f64)> = panel.series.first().map(|s| s.points.iter().copied().filter(ok).collect()).unwrap_or_default();
        if let Some(&(xa, ya)) = first.get(first.len() / 2) {
            let (lo, hi) = first.iter().fold((f64::MAX, f64::MIN), |(a, b), &(x, _)| (a.min(x), b.max(x)));
            for (order, colour) in SLOPES {
                let line = [lo, hi].map(|x| (x, ya * (x / xa).powf(order)));
                chart.draw_series(LineSeries::new(line, colour.stroke_width(1))).map_err(DrawError::of)?;
            }
        }
    }
    for (k, s) in panel.series.iter().enumerate() {
        let (colour, width, stroke_kind) = panel_style(k);
        let points: Vec<(f64, f64)> = s.points.iter().copied().filter(ok).collect();
        let stroke = colour.stroke_width(width);
        match stroke_kind {
            Stroke::Dashed => {
                chart.draw_series(DashedLineSeries::new(points.clone(), 8, 5, stroke)).map_err(DrawError::of)?;
                chart
                    .draw_series(points.iter().map(|&p| EmptyElement::at(p) + Rectangle::new([(-4, -4), (4, 4)], colour.stroke_width(2))))
                    .map_err(DrawError::of)?;
            }
            Stroke::Solid => {
                chart.draw_series(LineSeries::new(points.clone(), stroke)).map_err(DrawError::of)?;
                chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled()))).map_err(DrawError::of)?;
            }
            Stroke::Ringed => {
                chart.draw_series(LineSeries::new(points.clone(), stroke)).map_err(DrawError::of)?;
                chart.draw_series(points.iter().map(|&p| Circle::new(p, 7, colour.stroke_width(2)))).map_err(DrawError::of)?;
            }
        }
    }
    Ok(())
}

/// The embedded font, registered once for every chart.
#[cfg(feature = "plots")]
fn register_font() {
    use plotters::prelude::*;
    static FONT: std::sync::Once = std::sync::Once::new();
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

#[cfg(not(feature = "plots"))]
pub fn loglog_panels(_path: &Path, _title: &str, _legend: &[&str], _panels: &[Panel], _columns: usize) -> Result<()> {
    Ok(())
}

/// Least-squares slope of log y against log x (the observed order of convergence).
pub fn loglog_slope(points: &[(f64, f64)]) -> Option<f64> {
    let p: Vec<(f64, f64)> = points.iter().filter(|&&(x, y)| x > 0.0 && y > 0.0).map(|&(x, y)| (x.ln(), y.ln())).collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let (sx, sy) = p.iter().fold((0.0, 0.0), |(a, b), &(x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let (sxx, sxy) = p.iter().fold((0.0, 0.0), |(a, b), &(x, y)| (a + (x - mx).powi(2), b + (x - mx) * (y - my)));
    (sxx > 0.0).then(|| sxy / sxx)
}

/// A plotting backend's error while drawing a chart (plotters' errors are generic over the backend).
#[cfg(feature = "plots")]
#[derive(Debug, thiserror::Error)]
#[error("drawing the chart: {0}")]
struct DrawError(String);

#[cfg(feature = "plots")]
impl DrawError {
    fn of(e: impl std::fmt::Display) -> Self {
        DrawError(e.to_string())
    }
}
