//! The demo's pictures (plotters, through [`stencil::plot`]), each written as SVG and as PNG
//! beside it: trajectories over the wind's vorticity (with its colour bar in s⁻¹ and a key for
//! the drones), ring snapshots on equal axes in metres, X(t) on a log axis with the mode switch
//! marked.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use stencil::formation::Point;
use stencil::plot::{self, colour_bar, diverging, equal_aspect, svg_and_png, DrawResult as Res, Figure};

use super::error::{DemoError, Result};
use super::flown::Flown;
use super::judge::Sample;
use super::verdict::XSeries;
use crate::wind::WindField;

/// The colour of slot `i` (the drones' key).
fn slot_colour(i: usize) -> RGBColor {
    let c = Palette99::pick(i).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// X(t) line colours.
const PHASE_COLOURS: [RGBColor; 2] = [plot::BLUE, plot::ORANGE];

/// (east min, east max, north min, north max) of every position, with a 10 % margin.
fn bounds(samples: &[Sample]) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in samples.iter().flat_map(|s| &s.pos).filter(|p| p.x.is_finite() && p.y.is_finite()) {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    if x0 > x1 {
        return (-1.0, 1.0, -1.0, 1.0);
    }
    let m = 0.1 * (x1 - x0).max(y1 - y0).max(1.0);
    (y0 - m, y1 + m, x0 - m, x1 + m)
}

/// Trajectories (east right, north up) over the vorticity of `wind` at its current time, with
/// a colour bar (s⁻¹) and a key of the drones' colours (start ○, end ×).
pub fn trajectories(path: &Path, samples: &[Sample], wind: &dyn WindField) -> Res {
    let b = bounds(samples);
    // The vorticity on a 60 × 60 grid over the square plotted (computed once for both files).
    let (e0, e1, n0, n1) = equal_aspect(b, (1, 1));
    let cells = 60;
    let (de, dn) = ((e1 - e0) / cells as f64, (n1 - n0) / cells as f64);
    let pts: Vec<Point<2>> = (0..cells * cells)
        .map(|k| Point::<2>::new(n0 + (k / cells) as f64 * dn + dn / 2.0, e0 + (k % cells) as f64 * de + de / 2.0))
        .collect();
    let mut w = vec![0.0; pts.len()];
    wind.vorticity(&pts, &mut w);
    let wmax = w.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let n = samples.first().map_or(0, |s| s.pos.len());
    let t_at = wind.time();
    let size = (1155, 900);
    // Equal aspect in the 900-px-wide main panel's plotting area (835 × 810 px).
    let range = equal_aspect(b, (900 - 20 - 55, 900 - 20 - 40 - 30));
    svg_and_png(path, size, &Trajectories { range, cell: (de, dn), pts: &pts, w: &w, wmax, samples, n, t_at })
}

/// The trajectories' picture, drawn twice (SVG, PNG) from the same precomputed vorticity grid.
struct Trajectories<'a> {
    /// (east min, east max, north min, north max) plotted, and the grid's cell (east, north).
    range: (f64, f64, f64, f64),
    cell: (f64, f64),
    /// The grid's cell centres (north, east) and the vorticity there, s⁻¹; its largest |value|.
    pts: &'a [Point<2>],
    w: &'a [f64],
    wmax: f64,
    samples: &'a [Sample],
    /// Vehicles, and the wind's time.
    n: usize,
    t_at: f64,
}

impl Figure for Trajectories<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Res
    where
        DB::ErrorType: 'static,
    {
        let Trajectories { range: (e0, e1, n0, n1), cell: (de, dn), pts, w, wmax, samples, n, t_at } = *self;
        let (main, side) = root.split_horizontally(900);
        let (bar, key) = side.split_horizontally(135);
        let mut chart = ChartBuilder::on(&main)
            .caption(
                format!("trajectories over the wind's vorticity at t = {t_at:.0} s (simulator ground truth)"),
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(e0..e1, n0..n1)?;
        chart
            .configure_mesh()
            .x_desc("east, m")
            .y_desc("north, m")
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()?;
        if wmax > 0.0 {
            chart.draw_series(pts.iter().zip(w).map(|(p, v)| {
                Rectangle::new(
                    [(p.y - de / 2.0, p.x - dn / 2.0), (p.y + de / 2.0, p.x + dn / 2.0)],
                    diverging(v / wmax).filled(),
                )
            }))?;
        }
        for i in 0..n {
            let c = slot_colour(i);
            let track: Vec<(f64, f64)> = samples
                .iter()
                .map(|s| (s.pos[i].y, s.pos[i].x))
                .filter(|(e, n)| e.is_finite() && n.is_finite())
                .collect();
            if let (Some(first), Some(last)) = (track.first().copied(), track.last().copied()) {
                chart.draw_series(std::iter::once(Circle::new(first, 4, c.stroke_width(2))))?;
                chart.draw_series(std::iter::once(Cross::new(last, 5, c.stroke_width(2))))?;
            }
            chart.draw_series(LineSeries::new(track, c.stroke_width(1)))?;
        }
        colour_bar(&bar, wmax, "vorticity Γ = ∂U_E/∂n − ∂U_N/∂e, s⁻¹", "red > 0: clockwise")?;
        drones_key(&key, n)
    }
}

/// The drones' key: slot i's colour (○ start, × end of the plotted flight).
fn drones_key<DB: DrawingBackend>(key: &DrawingArea<DB, Shift>, n: usize) -> Res
where
    DB::ErrorType: 'static,
{
    let style = ("sans-serif", 13).into_font();
    key.draw(&Text::new("drones (slot)", (4, 40), style.clone()))?;
    key.draw(&Text::new("○ start  × end", (4, 58), style.clone()))?;
    let rows = n.min(40);
    for i in 0..rows {
        let y = 80 + 18 * i as i32;
        key.draw(&PathElement::new(vec![(6, y), (30, y)], slot_colour(i).stroke_width(3)))?;
        key.draw(&Text::new(format!("{i}"), (36, y - 7), style.clone()))?;
    }
    if n > rows {
        key.draw(&Text::new(format!("… {} more", n - rows), (4, 80 + 18 * rows as i32), style))?;
    }
    Ok(())
}

/// The ring at a few instants, each panel on equal axes (m) with the same scale.
pub fn snapshots(path: &Path, snaps: &[(String, &Sample)]) -> Res {
    let half = snaps
        .iter()
        .map(|(_, s)| {
            let (e0, e1, n0, n1) = bounds(std::slice::from_ref(*s));
            (e1 - e0).max(n1 - n0) / 2.0
        })
        .fold(1.0f64, f64::max);
    let size = (340 * snaps.len().max(1) as u32, 360);
    svg_and_png(path, size, &Snapshots { snaps, half })
}

/// The ring's panels, each `half` metres either side of its centre (before the aspect).
struct Snapshots<'a, 'b> {
    snaps: &'a [(String, &'b Sample)],
    half: f64,
}

impl Figure for Snapshots<'_, '_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Res
    where
        DB::ErrorType: 'static,
    {
        let (snaps, half) = (self.snaps, self.half);
        let panels = root.split_evenly((1, snaps.len().max(1)));
        for (panel, (label, s)) in panels.iter().zip(snaps) {
            let titled = panel.titled(label, ("sans-serif", 15))?;
            let (w, h) = titled.dim_in_pixel();
            let (margin, xl, yl) = (8u32, 40u32, 50u32);
            let plot = (w.saturating_sub(2 * margin + yl), h.saturating_sub(2 * margin + xl));
            let (e0, e1, n0, n1) = bounds(std::slice::from_ref(*s));
            let (ce, cn) = ((e0 + e1) / 2.0, (n0 + n1) / 2.0);
            let (a0, a1, b0, b1) = equal_aspect((ce - half, ce + half, cn - half, cn + half), plot);
            let mut chart = ChartBuilder::on(&titled)
                .margin(margin)
                .x_label_area_size(xl)
                .y_label_area_size(yl)
                .build_cartesian_2d(a0..a1, b0..b1)?;
            chart.configure_mesh().x_desc("east, m").y_desc("north, m").x_labels(5).y_labels(5).draw()?;
            let ring: Vec<(f64, f64)> = s.pos.iter().chain(s.pos.first()).map(|p| (p.y, p.x)).collect();
            chart.draw_series(LineSeries::new(ring, BLACK.stroke_width(1)))?;
            chart.draw_series(
                s.pos.iter().enumerate().map(|(i, p)| Circle::new((p.y, p.x), 4, slot_colour(i).filled())),
            )?;
        }
        Ok(())
    }
}

/// X(t) of each phase on a log axis (the floppy phase's X is decades below the rigid
/// measure's), with the mode switch marked in its own colour.
pub fn x_of_t(path: &Path, phases: &[(String, Vec<(f64, f64)>)], switch_t: Option<f64>) -> Res {
    let all = phases.iter().flat_map(|(_, s)| s.iter()).filter(|(_, x)| *x > 0.0 && x.is_finite());
    let (t0, t1, lo, hi) = all.fold((f64::MAX, f64::MIN, f64::MAX, 0.0f64), |(a, b, l, h), (t, x)| {
        (a.min(*t), b.max(*t), l.min(*x), h.max(*x))
    });
    let (t0, t1) = if t0 <= t1 { (t0, t1.max(t0 + 1.0)) } else { (0.0, 1.0) };
    let (lo, hi) = if lo <= hi { (lo / 2.0, hi * 2.0) } else { (1e-4, 1.0) };
    svg_and_png(path, (900, 450), &XOfT { phases, switch_t, range: ((t0, t1), (lo, hi)) })
}

/// X(t) of the phases over `range` ((t0, t1), (X lo, X hi)).
struct XOfT<'a> {
    phases: &'a [(String, Vec<(f64, f64)>)],
    switch_t: Option<f64>,
    range: ((f64, f64), (f64, f64)),
}

impl Figure for XOfT<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Res
    where
        DB::ErrorType: 'static,
    {
        let caption = "pattern error X(t) of the model flown, from the simulator's ground truth";
        let mut chart = plot::time_log_chart(root, caption, self.range, ("simulator time t, s", "X, m² (log scale)"))?;
        for (k, (label, s)) in self.phases.iter().enumerate() {
            let c = PHASE_COLOURS[k % PHASE_COLOURS.len()];
            plot::labelled_line(&mut chart, s.iter().copied().filter(|(_, x)| *x > 0.0), c, label.clone())?;
        }
        if let Some(t) = self.switch_t {
            let label = format!("`stencil mode rigid` (t = {t:.1} s)");
            plot::switch_marker(&mut chart, t, self.range.1, Some(label))?;
        }
        plot::legend_upper_left(&mut chart)
    }
}

/// The flight's pictures into `out`: trajectories over the vorticity at the end, the ring at
/// four instants, and X(t) of both phases. A picture that fails is reported, not fatal.
pub fn pictures(out: &Path, f: &Flown, (sf, sr): &(XSeries, XSeries)) -> Result<()> {
    let flown: Vec<Sample> = f.samples.iter().filter(|s| s.t >= f.t_floppy && s.t <= f.t_end).cloned().collect();
    let mut wind = crate::sim::world::wind_field(&f.cfg.wind).map_err(DemoError::lib)?;
    wind.advance(f.t_end);
    let at = |t: f64| f.samples.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()));
    let snaps: Vec<(String, &Sample)> = [
        ("floppy start", f.t_floppy),
        ("before switch", f.t_switch),
        ("rigid +5 s", f.t_switch + 5.0),
        ("rigid end", f.t_end),
    ]
    .iter()
    .filter_map(|(l, t)| at(*t).map(|s| (format!("{l} (t = {:.0} s)", s.t), s)))
    .collect();
    let pics = [
        trajectories(&out.join("trajectories.svg"), &flown, wind.as_ref()),
        snapshots(&out.join("ring.svg"), &snaps),
        x_of_t(&out.join("x_t.svg"), &[("floppy".into(), sf.clone()), ("rigid".into(), sr.clone())], Some(f.t_switch)),
    ];
    for p in pics {
        if let Err(e) = p {
            eprintln!("picture failed: {e}");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_picture_is_written_as_svg_and_png() {
        let dir = tempfile::tempdir().unwrap();
        let ring = |t: f64, r: f64| Sample {
            t,
            pos: (0..6)
                .map(|i| {
                    let a = i as f64 * std::f64::consts::TAU / 6.0;
                    Point::<2>::new(r * a.cos(), r * a.sin())
                })
                .collect(),
            vel: vec![Point::<2>::zeros(); 6],
            acc: vec![Point::<2>::zeros(); 6],
        };
        let samples = vec![ring(0.0, 5.0), ring(1.0, 5.2)];
        let wind = crate::wind::Uniform::default();
        trajectories(&dir.path().join("trajectories.svg"), &samples, &wind).unwrap();
        snapshots(&dir.path().join("ring.svg"), &[("a".into(), &samples[0]), ("b".into(), &samples[1])]).unwrap();
        let x = vec![(0.0, 0.006), (1.0, 0.004)];
        x_of_t(
            &dir.path().join("x_t.svg"),
            &[("floppy".into(), x.clone()), ("rigid".into(), vec![(1.0, 20.0)])],
            Some(1.0),
        )
        .unwrap();
        for f in ["trajectories", "ring", "x_t"] {
            for ext in ["svg", "png"] {
                let p = dir.path().join(format!("{f}.{ext}"));
                assert!(std::fs::metadata(&p).map(|m| m.len() > 1000).unwrap_or(false), "{}", p.display());
            }
        }
        let svg = std::fs::read_to_string(dir.path().join("x_t.svg")).unwrap();
        assert!(svg.contains("log scale") && svg.contains("stencil mode rigid"));
    }
}
