//! Figures with plotters, each drawn twice from the same code: PNG and SVG.

use std::path::Path;

use anyhow::anyhow;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::judge::Diff;

const SIZE: (u32, u32) = (800, 560);

/// Register the text font once (shared with the arena pictures).
fn font() -> anyhow::Result<()> {
    chapar_view::render::font().map_err(|e| anyhow!(e))
}

/// A named series of estimates, one per x category.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub color: RGBColor,
    pub points: Vec<Diff>,
}

pub const BLUE_: RGBColor = RGBColor(31, 119, 180);
pub const ORANGE_: RGBColor = RGBColor(255, 127, 14);
pub const GREEN_: RGBColor = RGBColor(44, 160, 44);
pub const RED_: RGBColor = RGBColor(214, 39, 40);
/// Series colours in order (matplotlib's tab10); a series past the last takes the first again.
pub const PALETTE: [RGBColor; 8] = [
    BLUE_,
    ORANGE_,
    GREEN_,
    RED_,
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// The colour of series `i`.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// What the y axis shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum YAxis {
    /// From 0 to a little above the largest value.
    Free,
    /// A percentage: from 0 to 100, error bars cut there.
    Percent,
}

impl YAxis {
    fn top(self, values: impl Iterator<Item = f64>) -> f64 {
        match self {
            YAxis::Percent => 100.0,
            YAxis::Free => (values.filter(|v| v.is_finite()).fold(0.0, f64::max) * 1.15).max(1.0),
        }
    }
    fn clip(self, v: f64) -> f64 {
        match self {
            YAxis::Percent => v.clamp(0.0, 100.0),
            YAxis::Free => v.max(0.0),
        }
    }
}

/// Says what the error bars are: "error bars: mean ± 95 % CI over n = 10 runs".
fn bars_note<'a>(estimates: impl Iterator<Item = &'a Diff>) -> String {
    let ns: Vec<usize> = estimates.map(|e| e.n).filter(|&n| n > 0).collect();
    let (lo, hi) = (ns.iter().min().copied().unwrap_or(0), ns.iter().max().copied().unwrap_or(0));
    if hi <= 1 {
        return "one measurement a point, no error bars".into();
    }
    let n = if lo == hi { format!("{hi}") } else { format!("{lo}-{hi}") };
    format!("error bars: 95 % CI over n = {n} runs")
}

type Chart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// A white chart whose x axis is the categories `x` (at 0, 1, ...) and y runs from 0 to `top`.
fn categorical_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    x: &[String],
    top: f64,
    note: &str,
) -> anyhow::Result<Chart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    area.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(60)
        .y_label_area_size(56)
        .build_cartesian_2d(-0.5f64..(x.len() as f64 - 0.5), 0f64..top)
        .map_err(|e| anyhow!("{e:?}"))?;
    let labels = x.to_vec();
    chart
        .configure_mesh()
        .x_labels(x.len())
        .x_label_formatter(&|v| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 {
                labels.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(y_label)
        .x_desc(note)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| anyhow!("{e:?}"))?;
    Ok(chart)
}

/// The series labels, boxed, in a corner.
fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>, at: SeriesLabelPosition) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(at)
        .draw()
        .map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
}

fn draw_lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    x: &[String],
    series: &[Series],
    y: YAxis,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    lines_into(area, title, y_label, x, series, y)?;
    area.present().map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
}

/// One line chart into `area` (not presented: a panel of a larger figure, or the whole).
fn lines_into<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    x: &[String],
    series: &[Series],
    y: YAxis,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let top = y.top(series.iter().flat_map(|s| s.points.iter().map(|p| p.hi())));
    let note = bars_note(series.iter().flat_map(|s| s.points.iter()));
    let mut chart = categorical_chart(area, title, y_label, x, top, &note)?;
    for (k, s) in series.iter().enumerate() {
        // Offset the series a little so that their error bars do not hide each other.
        let dx = (k as f64 - (series.len() as f64 - 1.0) / 2.0) * 0.06;
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.mean.is_finite())
            .map(|(i, p)| (i as f64 + dx, p.mean))
            .collect();
        let color = s.color;
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(3)))
            .map_err(|e| anyhow!("{e:?}"))?
            .label(s.name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 5, color.filled()))).map_err(|e| anyhow!("{e:?}"))?;
        chart
            .draw_series(s.points.iter().enumerate().filter(|(_, p)| p.lo.is_finite() && p.hi.is_finite()).map(
                |(i, p)| {
                    ErrorBar::new_vertical(
                        i as f64 + dx,
                        y.clip(p.lo()),
                        p.mean,
                        y.clip(p.hi()),
                        color.stroke_width(2),
                        10,
                    )
                },
            ))
            .map_err(|e| anyhow!("{e:?}"))?;
    }
    legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
    Ok(())
}

/// One panel of a figure of several: a line chart.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub x: Vec<String>,
    pub series: Vec<Series>,
}

/// Several line charts side by side (`cols` a row), one figure: `stem.png` and `stem.svg`.
pub fn panels(stem: &Path, y_label: &str, panels: &[Panel], cols: usize, y: YAxis) -> anyhow::Result<()> {
    font()?;
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let size = (SIZE.0 / 2 * cols as u32, SIZE.1 * 3 / 4 * rows as u32);
    fn draw<DB: DrawingBackend>(
        area: DrawingArea<DB, Shift>,
        y_label: &str,
        panels: &[Panel],
        grid: (usize, usize),
        y: YAxis,
    ) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        area.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
        for (cell, p) in area.split_evenly(grid).iter().zip(panels) {
            lines_into(cell, &p.title, y_label, &p.x, &p.series, y)?;
        }
        area.present().map_err(|e| anyhow!("{e:?}"))?;
        Ok(())
    }
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw(BitMapBackend::new(&png, size).into_drawing_area(), y_label, panels, (rows, cols), y)?;
    draw(SVGBackend::new(&svg, size).into_drawing_area(), y_label, panels, (rows, cols), y)?;
    Ok(())
}

/// Mean (with 95 % error bars) per x category, one line per series: `stem.png` and `stem.svg`.
pub fn lines(stem: &Path, title: &str, y_label: &str, x: &[String], series: &[Series], y: YAxis) -> anyhow::Result<()> {
    font()?;
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw_lines(&BitMapBackend::new(&png, SIZE).into_drawing_area(), title, y_label, x, series, y)?;
    draw_lines(&SVGBackend::new(&svg, SIZE).into_drawing_area(), title, y_label, x, series, y)?;
    Ok(())
}

/// One bar per label with 95 % error bars, and optional reference values (the paper's) drawn
/// as black diamonds.
#[derive(Debug, Clone)]
pub struct Bar {
    pub label: String,
    pub value: Diff,
    pub reference: Option<f64>,
}

fn draw_bars<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    bars: &[Bar],
    reference_name: &str,
    y: YAxis,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let top = y.top(bars.iter().flat_map(|b| [b.value.hi(), b.reference.unwrap_or(0.0)]));
    let labels: Vec<String> = bars.iter().map(|b| b.label.clone()).collect();
    let note = bars_note(bars.iter().map(|b| &b.value));
    let mut chart = categorical_chart(area, title, y_label, &labels, top, &note)?;
    for (i, b) in bars.iter().enumerate() {
        let color = color(i);
        let x = i as f64;
        if b.value.mean.is_finite() {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.3, 0.0), (x + 0.3, b.value.mean)],
                    color.mix(0.8).filled(),
                )))
                .map_err(|e| anyhow!("{e:?}"))?;
        }
        if b.value.lo.is_finite() && b.value.hi.is_finite() {
            // Whiskers only: the bar itself shows the mean.
            let (lo, hi) = (y.clip(b.value.lo()), y.clip(b.value.hi()));
            let whisker =
                [vec![(x, lo), (x, hi)], vec![(x - 0.06, lo), (x + 0.06, lo)], vec![(x - 0.06, hi), (x + 0.06, hi)]];
            chart
                .draw_series(whisker.into_iter().map(|p| PathElement::new(p, BLACK.stroke_width(2))))
                .map_err(|e| anyhow!("{e:?}"))?;
        }
    }
    let refs: Vec<(f64, f64)> =
        bars.iter().enumerate().filter_map(|(i, b)| b.reference.map(|r| (i as f64 + 0.18, r))).collect();
    if !refs.is_empty() {
        chart
            .draw_series(
                refs.iter().map(|&p| {
                    EmptyElement::at(p) + Polygon::new(vec![(0, -8), (8, 0), (0, 8), (-8, 0)], BLACK.filled())
                }),
            )
            .map_err(|e| anyhow!("{e:?}"))?
            .label(reference_name.to_string())
            .legend(|(x, y)| {
                Polygon::new(vec![(x + 10, y - 6), (x + 16, y), (x + 10, y + 6), (x + 4, y)], BLACK.filled())
            });
        // Bars fill the top of the chart: the legend goes low, over a bar's solid colour.
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    }
    area.present().map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
}

pub fn bars(
    stem: &Path,
    title: &str,
    y_label: &str,
    bars: &[Bar],
    reference_name: &str,
    y: YAxis,
) -> anyhow::Result<()> {
    font()?;
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw_bars(&BitMapBackend::new(&png, SIZE).into_drawing_area(), title, y_label, bars, reference_name, y)?;
    draw_bars(&SVGBackend::new(&svg, SIZE).into_drawing_area(), title, y_label, bars, reference_name, y)?;
    Ok(())
}
