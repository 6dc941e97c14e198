//! `stencil analyze`'s pictures (SVG and PNG): X(t) of both models on a log axis with the
//! switches marked, and S_F(r) on log–log axes with its fit, the S_U it implies, the
//! simulator's true S_U when given, and the r^(2/3) law.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::analyze::Analysis;
use super::structure::{Bin, Estimate};
use crate::plot::{
    self, legend_upper_left, sig, svg_and_png, DrawResult as Res, Figure, BLUE, GREEN, GREY, ORANGE, PURPLE,
};

/// One labelled series of points.
type Series = (String, RGBColor, Vec<(f64, f64)>);

/// X(t) from the ground's hearing of the mesh.
pub fn x_of_t(path: &Path, a: &Analysis) -> Res {
    svg_and_png(path, (900, 450), &XOfT(a))
}

struct XOfT<'a>(&'a Analysis);

impl Figure for XOfT<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Res
    where
        DB::ErrorType: 'static,
    {
        let a = self.0;
        let pts = |f: &dyn Fn(&super::analyze::Sample) -> Option<f64>| -> Vec<(f64, f64)> {
            a.series.iter().filter_map(|s| f(s).filter(|x| *x > 0.0).map(|x| (s.t, x))).collect()
        };
        let series = [
            ("X Model A (floppy), ground-computed", BLUE, pts(&|s| s.x_floppy)),
            ("X Model B (rigid), ground-computed", ORANGE, pts(&|s| s.x_rigid)),
            ("X as the daemons report it (model flown)", GREY, pts(&|s| s.x_daemons)),
        ];
        let all: Vec<&(f64, f64)> = series.iter().flat_map(|s| s.2.iter()).collect();
        let t0 = all.iter().map(|p| p.0).fold(f64::MAX, f64::min).min(0.0);
        let t1 = all.iter().map(|p| p.0).fold(1.0, f64::max);
        let lo = all.iter().map(|p| p.1).fold(f64::MAX, f64::min).min(1.0) / 2.0;
        let hi = all.iter().map(|p| p.1).fold(1e-6, f64::max) * 2.0;
        let caption = "pattern error X(t) from the recorded flight";
        let axes = ("t since the recording started, s", "X, m² per bot (log scale)");
        let mut c = plot::time_log_chart(root, caption, ((t0, t1), (lo, hi)), axes)?;
        for (label, col, p) in series {
            plot::labelled_line(&mut c, p, col, label.into())?;
        }
        for (k, (t, m)) in a.switches.iter().enumerate() {
            let label = (k == 0).then(|| format!("switch → {m} (t = {t:.1} s)"));
            plot::switch_marker(&mut c, *t, (lo, hi), label)?;
        }
        legend_upper_left(&mut c)
    }
}

/// S_F(r) of both models, the implied and the true S_U, and r^(2/3).
pub fn structure(path: &Path, a: &Analysis, truth: Option<&Estimate>) -> Res {
    svg_and_png(path, (1000, 450), &Structure { a, truth })
}

struct Structure<'a> {
    a: &'a Analysis,
    truth: Option<&'a Estimate>,
}

impl Figure for Structure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Res
    where
        DB::ErrorType: 'static,
    {
        let (a, truth) = (self.a, self.truth);
        let (left, right) = root.split_horizontally(500);
        let pts = |b: &[Bin]| -> Vec<(f64, f64)> { b.iter().filter(|b| b.s > 0.0).map(|b| (b.r, b.s)).collect() };
        let panel = |area: &DrawingArea<DB, Shift>, title: &str, ylabel: &str, series: Vec<Series>| -> Res {
            let all: Vec<(f64, f64)> = series.iter().flat_map(|s| s.2.iter().copied()).collect();
            let (r0, r1) = all.iter().fold((f64::MAX, 0.0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
            let (s0, s1) = all.iter().fold((f64::MAX, 0.0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
            let (r0, r1) = if r0 < r1 { (r0 / 1.3, r1 * 1.3) } else { (1.0, 10.0) };
            let (s0, s1) = if s0 < s1 { (s0 / 3.0, s1 * 3.0) } else { (1e-3, 1.0) };
            let mut c = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 15))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d((r0..r1).log_scale(), (s0..s1).log_scale())?;
            c.configure_mesh()
                .x_desc("pair distance r, m (log)")
                .y_desc(ylabel)
                .x_label_formatter(&sig)
                .y_label_formatter(&sig)
                .draw()?;
            for (label, col, p) in series {
                let dashed = label.contains("r^(2/3)");
                if dashed {
                    c.draw_series(DashedLineSeries::new(p, 5, 4, col.stroke_width(2)))?
                        .label(label)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
                } else {
                    c.draw_series(LineSeries::new(p.clone(), col.stroke_width(1)))?;
                    c.draw_series(p.iter().map(|q| Circle::new(*q, 4, col.filled())))?
                        .label(label)
                        .legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
                }
            }
            legend_upper_left(&mut c)
        };
        let slope = |e: &Estimate| e.slope.map_or("–".into(), |s| format!("{s:.2}"));
        let guide = |e: &Estimate| -> Vec<(f64, f64)> {
            let b: Vec<&Bin> = e.bins.iter().filter(|b| b.s > 0.0).collect();
            if b.len() < 2 {
                return Vec::new();
            }
            let c = b.iter().map(|b| b.s.ln() - (2.0 / 3.0) * b.r.ln()).sum::<f64>() / b.len() as f64;
            b.iter().map(|b| (b.r, c.exp() * b.r.powf(2.0 / 3.0))).collect()
        };
        panel(
            &left,
            "force structure function S_F(r)",
            "S_F, m² s⁻⁴ (log)",
            vec![
                (format!("Model B (rigid), slope {}", slope(&a.rigid.s_f)), ORANGE, pts(&a.rigid.s_f.bins)),
                (format!("Model A (floppy), slope {}", slope(&a.floppy.s_f)), BLUE, pts(&a.floppy.s_f.bins)),
                ("∝ r^(2/3) through Model B".into(), GREEN, guide(&a.rigid.s_f)),
            ],
        )?;
        let mut s = Vec::new();
        if let Some(b) = &a.rigid.s_u_implied {
            s.push((
                format!("implied by Model B's S_F / γ² (γ = {} s⁻¹)", a.gamma_per_s.unwrap_or(f64::NAN)),
                ORANGE,
                pts(b),
            ));
        }
        if let Some(t) = truth {
            s.push((format!("simulator's Eulerian S_U at the drones, slope {}", slope(t)), PURPLE, pts(&t.bins)));
            s.push(("∝ r^(2/3) through the truth".into(), GREEN, guide(t)));
        }
        panel(&right, "Eulerian S_U(r)", "S_U, m² s⁻² (log)", s)?;
        Ok(())
    }
}
