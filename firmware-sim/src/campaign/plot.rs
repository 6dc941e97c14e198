//! The campaign's figure: per backend, the paired Stencil/hold ratios at each point with their
//! 95 % intervals (the interval's ends as points), on a log axis where 1 is a tie.

use std::path::{Path, PathBuf};

use super::summary::{Group, Summary};
use crate::experiments::plot::{self, Chart, Series, Style};
use crate::experiments::ExperimentError;
use crate::regime::stats::Ci;

type Pick = fn(&Group) -> Ci;

/// Writes `ratios_<backend>.svg/.png` into `out`; their paths.
pub fn write(s: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let picks: [(&str, Pick); 4] = [
        ("X_A", |g| g.floppy.x_ratio),
        ("X_B settled", |g| g.settled.x_ratio),
        ("mean |a|, A", |g| g.floppy.accel_ratio),
        ("mean |a|, B", |g| g.settled.accel_ratio),
    ];
    let mut files = Vec::new();
    for backend in &s.config.backends {
        let groups: Vec<&Group> = s.groups.iter().filter(|g| g.backend == *backend).collect();
        let mut series = Vec::new();
        for (name, pick) in picks {
            let at = |f: fn(&Ci) -> f64| -> Vec<(f64, f64)> {
                groups.iter().enumerate().map(|(i, g)| ((i + 1) as f64, f(&pick(g)))).collect()
            };
            series.push(Series {
                label: format!("{name}: Stencil / hold"),
                points: at(|c| c.mean),
                style: Style::LineAndPoints,
            });
            series.push(Series {
                label: format!("{name}: 95 % interval"),
                points: [at(|c| c.lo), at(|c| c.hi)].concat(),
                style: Style::Points,
            });
        }
        let labels: Vec<String> = groups
            .iter()
            .enumerate()
            .map(|(i, g)| format!("{}: ({}, {} m/s)", i + 1, g.point.l_over_r, g.point.wind_rms_m_s))
            .collect();
        let path = out.join(format!("ratios_{}", backend.name()));
        plot::chart(
            &path,
            &Chart {
                title: format!("{}: Stencil over position hold, paired per wind realisation", backend.name()),
                x_label: format!("point (L/R_s, U_rms): {}", labels.join(", ")),
                y_label: "ratio Stencil / hold (dimensionless)".into(),
                series,
                log_x: false,
                log_y: true,
            },
        )?;
        files.push(path.with_extension("svg"));
    }
    Ok(files)
}
