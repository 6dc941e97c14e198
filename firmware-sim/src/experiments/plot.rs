//! The experiments' and the regime map's figures: x–y charts, heat maps and vorticity
//! snapshots, written as SVG and PNG by [`stencil::plot::svg_and_png`] (which draws them again
//! without text when no font loads).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use stencil::formation::Point;
use stencil::plot::{svg_and_png, DrawResult, Figure};

use super::ExperimentError;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    Points,
    Line,
    LineAndPoints,
}

/// One named series of (x, y).
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
}

/// An x–y chart. With `log_x` / `log_y` the data are given in linear units, drawn on a log10
/// axis (non-positive values dropped) and the ticks are labelled with the linear values.
/// Labels should carry units or "(dimensionless)".
#[derive(Clone, Debug, Default)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub log_x: bool,
    pub log_y: bool,
}

impl Chart {
    /// The series as drawn: log10 of the flagged coordinates, non-finite points dropped.
    fn drawn(&self) -> Vec<Series> {
        let t = |v: f64, log: bool| if log { v.log10() } else { v };
        self.series
            .iter()
            .map(|s| Series {
                points: s
                    .points
                    .iter()
                    .map(|&(x, y)| (t(x, self.log_x), t(y, self.log_y)))
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .collect(),
                ..s.clone()
            })
            .collect()
    }
}

/// Tick label of a coordinate: the value itself, or 10^v on a log axis.
fn tick(v: f64, log: bool) -> String {
    let x = if log { 10f64.powf(v) } else { v };
    let a = x.abs();
    if a != 0.0 && !(1e-3..1e4).contains(&a) {
        format!("{x:.1e}")
    } else {
        format!("{}", (x * 1e4).round() / 1e4)
    }
}

/// Distinct series colours (tab10 then the darker/lighter tab20 partners), so up to 16
/// series never share one.
fn colour(i: usize) -> RGBColor {
    const C: [RGBColor; 16] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(140, 86, 75),
        RGBColor(23, 190, 207),
        RGBColor(0, 0, 0),
        RGBColor(188, 189, 34),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(174, 199, 232),
        RGBColor(255, 152, 150),
        RGBColor(152, 223, 138),
        RGBColor(197, 176, 213),
        RGBColor(255, 187, 120),
    ];
    C[i % C.len()]
}

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-12 * (1.0 + hi.abs()));
    (lo - pad, hi + pad)
}

fn draw_chart<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Chart, text: bool) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let series = c.drawn();
    let (x0, x1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let (y0, y1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let mut b = ChartBuilder::on(root);
    b.margin(15);
    if text {
        b.caption(&c.title, ("sans-serif", 20)).x_label_area_size(45).y_label_area_size(70);
    }
    let mut chart = b.build_cartesian_2d(x0..x1, y0..y1)?;
    if text {
        let (lx, ly) = (c.log_x, c.log_y);
        chart
            .configure_mesh()
            .x_desc(&c.x_label)
            .y_desc(&c.y_label)
            .x_label_formatter(&|v| tick(*v, lx))
            .y_label_formatter(&|v| tick(*v, ly))
            .draw()?;
    } else {
        chart.configure_mesh().disable_x_mesh().disable_y_mesh().draw()?;
    }
    for (i, s) in series.iter().enumerate() {
        let col = colour(i);
        if matches!(s.style, Style::Line | Style::LineAndPoints) {
            let a = chart.draw_series(LineSeries::new(s.points.iter().copied(), col.stroke_width(2)))?;
            if text {
                a.label(&s.label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
            }
        }
        if matches!(s.style, Style::Points | Style::LineAndPoints) {
            let a = chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 4, col.filled())))?;
            if text && s.style == Style::Points {
                a.label(&s.label).legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
            }
        }
    }
    if text && !series.is_empty() {
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    }
    Ok(())
}

/// One panel of a snapshot: the vorticity on a grid and the bots (and ghosts) over it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Panel {
    pub title: String,
    /// Extent (x0, x1, y0, y1) of the grid.
    pub extent: (f64, f64, f64, f64),
    /// Row-major vorticity, `nx` per row, rows from y0 up.
    pub vorticity: Vec<f64>,
    pub nx: usize,
    pub bots: Vec<Point<2>>,
    pub ghosts: Vec<Point<2>>,
}

fn diverging(v: f64) -> RGBColor {
    // Blue (−1) – white (0) – red (+1).
    let t = v.clamp(-1.0, 1.0);
    let w = |a: f64| (255.0 * (1.0 - a) + 0.5) as u8;
    if t >= 0.0 {
        RGBColor(255, w(t * 0.85), w(t * 0.85))
    } else {
        RGBColor(w(-t * 0.85), w(-t * 0.85), 255)
    }
}

fn draw_panels<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, panels: &[Panel], text: bool) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols);
    let areas = root.split_evenly((rows, cols));
    for (area, p) in areas.into_iter().zip(panels) {
        let (x0, x1, y0, y1) = p.extent;
        let scale = p.vorticity.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-12);
        let mut b = ChartBuilder::on(&area);
        b.margin(8);
        if text {
            // The colour key in the caption: the map is blue (−scale) – white – red (+scale).
            b.caption(format!("{} | vorticity -{scale:.0} (blue) .. +{scale:.0} (red)", p.title), ("sans-serif", 12));
            b.x_label_area_size(28).y_label_area_size(36);
        }
        let mut chart = b.build_cartesian_2d(x0..x1, y0..y1)?;
        if text {
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(4)
                .y_labels(4)
                .x_desc("x (R_s)")
                .y_desc("y (R_s)")
                .x_label_formatter(&|v| format!("{v:.1}"))
                .y_label_formatter(&|v| format!("{v:.1}"))
                .draw()?;
        }
        let ny = p.vorticity.len() / p.nx.max(1);
        let (dx, dy) = ((x1 - x0) / p.nx as f64, (y1 - y0) / ny.max(1) as f64);
        chart.draw_series((0..ny).flat_map(|j| {
            (0..p.nx).map(move |i| {
                let (x, y) = (x0 + i as f64 * dx, y0 + j as f64 * dy);
                Rectangle::new([(x, y), (x + dx, y + dy)], diverging(p.vorticity[j * p.nx + i] / scale).filled())
            })
        }))?;
        chart.draw_series(p.ghosts.iter().map(|g| Circle::new((g.x, g.y), 2, RGBColor(120, 170, 220).filled())))?;
        let n = p.bots.len();
        chart.draw_series((0..n).map(|i| {
            let (a, b) = (p.bots[i], p.bots[(i + 1) % n]);
            PathElement::new(vec![(a.x, a.y), (b.x, b.y)], BLACK.stroke_width(1))
        }))?;
        chart.draw_series(p.bots.iter().map(|b| Circle::new((b.x, b.y), 3, RGBColor(20, 40, 120).filled())))?;
    }
    Ok(())
}

/// Writes `stem.svg` and `stem.png` for a chart (text drawn if a font loads).
pub fn chart(stem: &Path, c: &Chart) -> Result<(), ExperimentError> {
    write(stem, (900, 650), &Texted(c))
}

/// A grid of cells coloured by value on a log scale (blue low, red high), each cell labelled
/// with its value: `values[row][col]` at (`x_ticks[col]`, `y_ticks[row]`); NaN cells are grey.
#[derive(Clone, Debug, Default)]
pub struct Heatmap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_ticks: Vec<String>,
    pub y_ticks: Vec<String>,
    pub values: Vec<Vec<f64>>,
}

fn heat_colour(v: f64, lo: f64, hi: f64) -> RGBColor {
    if !v.is_finite() || v <= 0.0 {
        return RGBColor(200, 200, 200);
    }
    let t = if hi > lo { ((v.ln() - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.5 };
    // From a light blue through white-ish to a strong red.
    if t < 0.5 {
        let t2 = t * 2.0;
        let m = |a: f64, b: f64| (a + (b - a) * t2).round() as u8;
        RGBColor(m(49.0, 247.0), m(130.0, 247.0), m(189.0, 247.0))
    } else {
        let t2 = (t - 0.5) * 2.0;
        let m = |a: f64, b: f64| (a + (b - a) * t2).round() as u8;
        RGBColor(m(247.0, 202.0), m(247.0, 0.0), m(247.0, 32.0))
    }
}

fn draw_heatmap<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, h: &Heatmap, text: bool) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (nx, ny) = (h.x_ticks.len().max(1), h.y_ticks.len().max(1));
    let logs: Vec<f64> = h.values.iter().flatten().filter(|v| v.is_finite() && **v > 0.0).map(|v| v.ln()).collect();
    let lo = logs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut b = ChartBuilder::on(root);
    b.margin(15);
    if text {
        b.caption(&h.title, ("sans-serif", 18)).x_label_area_size(45).y_label_area_size(70);
    }
    let mut chart = b.build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)?;
    if text {
        let (xt, yt) = (h.x_ticks.clone(), h.y_ticks.clone());
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&h.x_label)
            .y_desc(&h.y_label)
            .x_labels(nx * 2 + 1)
            .y_labels(ny * 2 + 1)
            .x_label_formatter(&move |v| cell_tick(*v, &xt))
            .y_label_formatter(&move |v| cell_tick(*v, &yt))
            .draw()?;
    }
    for (r, row) in h.values.iter().enumerate() {
        for (c, &v) in row.iter().enumerate() {
            let (x0, y0) = (c as f64, r as f64);
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x0, y0), (x0 + 1.0, y0 + 1.0)],
                heat_colour(v, lo, hi).filled(),
            )))?;
            if text {
                let label = if v.is_finite() { format!("{}", (v * 100.0).round() / 100.0) } else { "–".into() };
                chart.draw_series(std::iter::once(Text::new(
                    label,
                    (x0 + 0.3, y0 + 0.6),
                    ("sans-serif", 15).into_font().color(&BLACK),
                )))?;
            }
        }
    }
    Ok(())
}

/// The tick label at a cell's centre, nothing elsewhere.
fn cell_tick(v: f64, ticks: &[String]) -> String {
    let i = (v - 0.5).round();
    if (v - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
        ticks.get(i as usize).cloned().unwrap_or_default()
    } else {
        String::new()
    }
}

/// Writes `stem.svg` and `stem.png` for a heat map.
pub fn heatmap(stem: &Path, h: &Heatmap) -> Result<(), ExperimentError> {
    write(stem, (820, 620), &Texted(h))
}

/// Writes `stem.svg` and `stem.png` for snapshot panels.
pub fn snapshots(stem: &Path, panels: &[Panel]) -> Result<(), ExperimentError> {
    let cols = panels.len().clamp(1, 3) as u32;
    let rows = panels.len().div_ceil(3).max(1) as u32;
    // Square plot areas (equal aspect: the ring's shape matters) after caption and labels.
    write(stem, (380 * cols, 420 * rows), &Texted(panels))
}

/// This module's pictures, drawn with or without text.
trait Picture {
    fn picture<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, text: bool) -> DrawResult
    where
        DB::ErrorType: 'static;
}

impl Picture for Chart {
    fn picture<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, text: bool) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        draw_chart(root, self, text)
    }
}

impl Picture for Heatmap {
    fn picture<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, text: bool) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        draw_heatmap(root, self, text)
    }
}

impl Picture for [Panel] {
    fn picture<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, text: bool) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        draw_panels(root, self, text)
    }
}

/// A [`Picture`] as a [`Figure`]: text when a font loads, none otherwise.
struct Texted<'a, T: ?Sized>(&'a T);

impl<T: Picture + ?Sized> Figure for Texted<'_, T> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        self.0.picture(root, true)
    }

    fn draw_without_text<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        self.0.picture(root, false)
    }
}

fn write(stem: &Path, size: (u32, u32), figure: &impl Figure) -> Result<(), ExperimentError> {
    svg_and_png(&stem.with_extension("svg"), size, figure).map_err(|e| ExperimentError::Output {
        path: format!("{} (.svg, .png)", stem.display()),
        message: e.to_string(),
    })
}
