//! The regime map's pictures: heat maps of the thrust saving and the pattern-error ratio over
//! the map's two axes (one per model), and the measured |a|² saving against the one the wind's
//! non-affine share predicts, along the map's x axis at each y value.

use std::path::{Path, PathBuf};

use crate::experiments::plot::{self, Chart, Heatmap, Series, Style};
use crate::experiments::ExperimentError;

use super::{Summary, Versus};

/// Which model's comparison of a point.
type ModelOf = fn(&super::PointSummary) -> &Versus;
/// One number of a comparison.
type Pick = fn(&Versus) -> f64;

fn ticks(v: &[f64]) -> Vec<String> {
    v.iter().map(|x| format!("{x}")).collect()
}

/// The map's cells of `pick` for one model, rows along y.
fn grid(s: &Summary, model: fn(&super::PointSummary) -> &Versus, pick: fn(&Versus) -> f64) -> Vec<Vec<f64>> {
    let [(ax, xs), (ay, ys)] = &s.config.map;
    ys.iter()
        .map(|&y| {
            xs.iter()
                .map(|&x| {
                    s.points
                        .iter()
                        .find(|p| {
                            ax.get(&p.conditions) == x
                                && ay.get(&p.conditions) == y
                                && off_base_only_in(s, p, &[*ax, *ay])
                        })
                        .map_or(f64::NAN, |p| pick(model(p)))
                })
                .collect()
        })
        .collect()
}

/// Whether a point is the base point with only `axes` changed (on the map: the map's two axes;
/// on a line: its one axis).
fn off_base_only_in(s: &Summary, p: &super::PointSummary, axes: &[super::Axis]) -> bool {
    let mut c = s.config.base;
    for a in axes {
        a.set(&mut c, a.get(&p.conditions));
    }
    c == p.conditions
}

/// Writes every picture into `out`; their paths.
pub fn write(s: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let [(ax, xs), (ay, ys)] = &s.config.map;
    let models: [(&str, &str, ModelOf); 2] =
        [("floppy", "Model A (floppy)", |p| &p.floppy), ("rigid", "Model B (rigid, settled)", |p| &p.rigid)];
    let mut files = Vec::new();
    for (stem, name, model) in models {
        let maps: [(&str, String, Pick); 2] = [
            ("saving", format!("{name}: thrust saved, hold mean |a| / Stencil mean |a|"), |v| v.saving.mean),
            ("x_ratio", format!("{name}: pattern error, Stencil X / hold X"), |v| v.x_ratio.mean),
        ];
        for (what, title, pick) in maps {
            let path = out.join(format!("{what}_{stem}"));
            plot::heatmap(
                &path,
                &Heatmap {
                    title,
                    x_label: ax.label().into(),
                    y_label: ay.label().into(),
                    x_ticks: ticks(xs),
                    y_ticks: ticks(ys),
                    values: grid(s, model, pick),
                },
            )?;
            files.push(path.with_extension("svg"));
        }
    }
    let mut series = Vec::new();
    for (_, name, model) in models {
        let base_row = ys.iter().position(|&y| y == ay.get(&s.config.base)).unwrap_or(0);
        let rows: Vec<usize> = if base_row + 1 == ys.len() { vec![base_row] } else { vec![base_row, ys.len() - 1] };
        for row in rows {
            let y = ys[row];
            let measured = grid(s, model, |v| v.saving_sq.mean);
            let predicted = grid(s, model, |v| v.predicted_saving_sq);
            // The base row also takes the points of a line along the map's x axis.
            let extra = |pick: fn(&Versus) -> f64| -> Vec<(f64, f64)> {
                if row != base_row {
                    return Vec::new();
                }
                s.points
                    .iter()
                    .filter(|p| !xs.contains(&ax.get(&p.conditions)) && off_base_only_in(s, p, &[*ax]))
                    .map(|p| (ax.get(&p.conditions), pick(model(p))))
                    .collect()
            };
            let pts = |g: &Vec<Vec<f64>>, pick: fn(&Versus) -> f64| {
                let mut v: Vec<(f64, f64)> = xs.iter().zip(&g[row]).map(|(&x, &v)| (x, v)).collect();
                v.extend(extra(pick));
                v.sort_by(|a, b| a.0.total_cmp(&b.0));
                v
            };
            let short = &name[..7];
            series.push(Series {
                label: format!("{short}, {y}: measured"),
                points: pts(&measured, |v| v.saving_sq.mean),
                style: Style::LineAndPoints,
            });
            series.push(Series {
                label: format!("{short}, {y}: 1/share"),
                points: pts(&predicted, |v| v.predicted_saving_sq),
                style: Style::Line,
            });
        }
    }
    let path = out.join("predicted_vs_measured");
    plot::chart(
        &path,
        &Chart {
            title: format!("|a|^2 saving vs the non-affine share's prediction (series: model, {})", ay.label()),
            x_label: ax.label().into(),
            y_label: "hold mean |a|^2 / Stencil mean |a|^2".into(),
            series,
            log_x: true,
            log_y: true,
        },
    )?;
    files.push(path.with_extension("svg"));
    Ok(files)
}
