//! The demo's pictures (SVG, plotters): trajectories over the wind's vorticity, ring snapshots,
//! X(t) with the mode switch marked.

use std::path::Path;

use plotters::prelude::*;
use stencil::formation::Point;

use super::judge::Sample;
use crate::wind::WindField;

type Res = Result<(), Box<dyn std::error::Error>>;

fn bounds(samples: &[Sample]) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in samples.iter().flat_map(|s| &s.pos) {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    let m = 0.1 * (x1 - x0).max(y1 - y0).max(1.0);
    (y0 - m, y1 + m, x0 - m, x1 + m)
}

/// Trajectories (east right, north up) over the vorticity of `wind` at its current time.
pub fn trajectories(path: &Path, samples: &[Sample], wind: &dyn WindField) -> Res {
    let root = SVGBackend::new(path, (900, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let (e0, e1, n0, n1) = bounds(samples);
    let mut chart = ChartBuilder::on(&root)
        .caption("trajectories over the wind's vorticity (east →, north ↑)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(e0..e1, n0..n1)?;
    chart.configure_mesh().x_desc("east, m").y_desc("north, m").draw()?;
    let cells = 60;
    let (de, dn) = ((e1 - e0) / cells as f64, (n1 - n0) / cells as f64);
    let pts: Vec<Point<2>> = (0..cells * cells)
        .map(|k| Point::<2>::new(n0 + (k / cells) as f64 * dn + dn / 2.0, e0 + (k % cells) as f64 * de + de / 2.0))
        .collect();
    let mut w = vec![0.0; pts.len()];
    wind.vorticity(&pts, &mut w);
    let wmax = w.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if wmax > 0.0 {
        chart.draw_series(pts.iter().zip(&w).map(|(p, v)| {
            let s = (v / wmax).clamp(-1.0, 1.0);
            let c = if s > 0.0 {
                RGBColor(255, (255.0 * (1.0 - s)) as u8, (255.0 * (1.0 - s)) as u8)
            } else {
                RGBColor((255.0 * (1.0 + s)) as u8, (255.0 * (1.0 + s)) as u8, 255)
            };
            Rectangle::new([(p.y - de / 2.0, p.x - dn / 2.0), (p.y + de / 2.0, p.x + dn / 2.0)], c.filled())
        }))?;
    }
    let n = samples.first().map_or(0, |s| s.pos.len());
    for i in 0..n {
        let c = Palette99::pick(i).to_rgba();
        chart.draw_series(LineSeries::new(samples.iter().map(|s| (s.pos[i].y, s.pos[i].x)), c.stroke_width(1)))?;
    }
    root.present()?;
    Ok(())
}

/// The ring at a few instants.
pub fn snapshots(path: &Path, snaps: &[(String, &Sample)]) -> Res {
    let root = SVGBackend::new(path, (300 * snaps.len().max(1) as u32, 330)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, snaps.len().max(1)));
    for (panel, (label, s)) in panels.iter().zip(snaps) {
        let one = [(*s).clone()];
        let (e0, e1, n0, n1) = bounds(&one);
        let half = (e1 - e0).max(n1 - n0) / 2.0;
        let (ce, cn) = ((e0 + e1) / 2.0, (n0 + n1) / 2.0);
        let mut chart = ChartBuilder::on(panel)
            .caption(label, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(25)
            .y_label_area_size(35)
            .build_cartesian_2d(ce - half..ce + half, cn - half..cn + half)?;
        chart.configure_mesh().draw()?;
        let ring: Vec<(f64, f64)> = s.pos.iter().chain(s.pos.first()).map(|p| (p.y, p.x)).collect();
        chart.draw_series(LineSeries::new(ring, BLACK.stroke_width(1)))?;
        chart.draw_series(
            s.pos.iter().enumerate().map(|(i, p)| Circle::new((p.y, p.x), 4, Palette99::pick(i).filled())),
        )?;
    }
    root.present()?;
    Ok(())
}

/// X(t) of each phase, with the switch marked.
pub fn x_of_t(path: &Path, phases: &[(String, Vec<(f64, f64)>)], switch_t: Option<f64>) -> Res {
    let root = SVGBackend::new(path, (900, 450)).into_drawing_area();
    root.fill(&WHITE)?;
    let all = phases.iter().flat_map(|(_, s)| s.iter());
    let (t0, t1, xmax) = all.fold((f64::MAX, f64::MIN, 0.0f64), |(a, b, m), (t, x)| (a.min(*t), b.max(*t), m.max(*x)));
    let ymax = if xmax > 0.0 { xmax * 1.1 } else { 1e-3 };
    let mut chart = ChartBuilder::on(&root)
        .caption("X(t) from the ground truth (m²)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1.max(t0 + 1.0), 0.0..ymax)?;
    chart.configure_mesh().x_desc("t, s").y_desc("X, m²").draw()?;
    for (k, (label, s)) in phases.iter().enumerate() {
        let c = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(s.iter().copied(), c.stroke_width(2)))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    if let Some(t) = switch_t {
        chart
            .draw_series(LineSeries::new(vec![(t, 0.0), (t, ymax)], RED.stroke_width(2)))?
            .label("stencil mode rigid")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    }
    chart.configure_series_labels().border_style(BLACK).background_style(WHITE).draw()?;
    root.present()?;
    Ok(())
}
