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
    static FONT: std::sync::Once = std::sync::Once::new();
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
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
