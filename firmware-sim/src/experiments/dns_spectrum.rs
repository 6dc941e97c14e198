//! Fig. S7: vorticity picture and time-averaged energy spectrum of the stationary DNS, with the
//! power law fitted over the inverse-cascade range (seed: k^(−5/3)).
//!
//! Outputs in `--out`: `vorticity.png` (n×n pixels, blue < 0 < red, scaled to ±3 Γ_rms),
//! `spectrum.svg` (log–log E(k), the fit, and a −5/3 reference), `spectrum.csv`, `energy.csv`
//! (E, Z during the averaging) and `summary.json` (returned).

use std::io::Write;
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde_json::json;

use crate::wind::dns::spectrum::{energy_spectrum, fit_slope};
use crate::wind::dns::state_file::{self, StateFileError};
use crate::wind::dns::Dns;

/// What the dns-spectrum experiment is asked (`stencil-sim experiment dns-spectrum`).
#[derive(Debug, Clone)]
pub struct Params {
    /// Spun-up state file (`stencil-sim dns spinup --out FILE`).
    pub state: PathBuf,
    /// Output directory.
    pub out: PathBuf,
    /// Spectra averaged (the state is advanced `interval` between them; 1 = the state alone).
    pub samples: usize,
    /// DNS time between averaged spectra.
    pub interval: f64,
    /// Lower end of the fit range (default: k_inj/26, rounded; 5 at k_inj = 130).
    pub k_lo: Option<usize>,
    /// Upper end of the fit range (default: k_inj/3, rounded; 43 at k_inj = 130).
    pub k_hi: Option<usize>,
}

/// Why the experiment stopped.
#[derive(Debug, thiserror::Error)]
pub enum DnsSpectrumError {
    #[error("--samples must be ≥ 1")]
    NoSamples,
    #[error("loading {path}: {error}")]
    State { path: PathBuf, error: StateFileError },
    #[error("fit range k ∈ [{k_lo}, {k_hi}] is empty")]
    EmptyRange { k_lo: usize, k_hi: usize },
    #[error("too few shells in the fit range k ∈ [{k_lo}, {k_hi}]")]
    FewShells { k_lo: usize, k_hi: usize },
    #[error("empty spectrum")]
    EmptySpectrum,
    #[error("creating {path}: {error}")]
    CreateDir { path: PathBuf, error: std::io::Error },
    #[error("writing {path}: {error}")]
    Write { path: PathBuf, error: std::io::Error },
    #[error("writing {path}: {message}")]
    Plot { path: PathBuf, message: String },
    #[error("summary.json: {0}")]
    Json(serde_json::Error),
}

type Result<T> = std::result::Result<T, DnsSpectrumError>;

/// The io error of writing `path`.
fn write_error(path: &Path) -> impl Fn(std::io::Error) -> DnsSpectrumError + '_ {
    move |error| DnsSpectrumError::Write { path: path.to_path_buf(), error }
}

/// The plotting error of drawing `path`.
fn plot_error<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> DnsSpectrumError + '_ {
    move |e| DnsSpectrumError::Plot { path: path.to_path_buf(), message: e.to_string() }
}

/// Runs the experiment; returns the summary (also written to `summary.json`).
pub fn run(args: &Params) -> Result<serde_json::Value> {
    if args.samples < 1 {
        return Err(DnsSpectrumError::NoSamples);
    }
    let mut dns = state_file::load(&args.state, None)
        .map_err(|error| DnsSpectrumError::State { path: args.state.clone(), error })?;
    std::fs::create_dir_all(&args.out)
        .map_err(|error| DnsSpectrumError::CreateDir { path: args.out.clone(), error })?;
    let p = dns.params().clone();
    let k_lo = args.k_lo.unwrap_or(((p.k_inj / 26.0).round() as usize).max(2));
    let k_hi = args.k_hi.unwrap_or((p.k_inj / 3.0).round() as usize);
    if k_lo >= k_hi {
        return Err(DnsSpectrumError::EmptyRange { k_lo, k_hi });
    }
    let t_start = dns.time();
    picture(&mut dns, &args.out.join("vorticity.png"))?;
    let mean = mean_spectrum(&mut dns, args)?;
    let slope = fit_slope(&mean, k_lo, k_hi).ok_or(DnsSpectrumError::FewShells { k_lo, k_hi })?;
    let csv_path = args.out.join("spectrum.csv");
    let mut csv = std::fs::File::create(&csv_path).map_err(write_error(&csv_path))?;
    writeln!(csv, "k,E").map_err(write_error(&csv_path))?;
    for (k, e) in mean.iter().enumerate().skip(1) {
        writeln!(csv, "{k},{e:.9e}").map_err(write_error(&csv_path))?;
    }
    // Prefactor of the fit through the range's geometric centre (for the plot).
    let kc = ((k_lo * k_hi) as f64).sqrt();
    let fit_at = |k: f64| {
        let (lk, le): (Vec<f64>, Vec<f64>) =
            (k_lo..=k_hi).filter(|&k| mean[k] > 0.0).map(|k| ((k as f64).ln(), mean[k].ln())).unzip();
        let (mx, my) = (lk.iter().sum::<f64>() / lk.len() as f64, le.iter().sum::<f64>() / le.len() as f64);
        (my + slope * (k.ln() - mx)).exp()
    };
    plot_spectrum(&mean, k_lo, k_hi, slope, &fit_at, kc, p.k_inj, &args.out.join("spectrum.svg"))?;
    let summary = json!({
        "experiment": "dns-spectrum",
        "figure": "S7",
        "n": p.n,
        "params": p,
        "eps_inj": p.eps_inj(),
        "state": args.state,
        "time_start": t_start,
        "time_end": dns.time(),
        "samples": args.samples,
        "interval": args.interval,
        "energy": dns.energy(),
        "enstrophy": dns.enstrophy(),
        "fit_k_range": [k_lo, k_hi],
        "slope": slope,
        "seed_slope": -5.0 / 3.0,
        "files": ["vorticity.png", "spectrum.svg", "spectrum.csv", "energy.csv"],
    });
    let path = args.out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).map_err(DnsSpectrumError::Json)?;
    std::fs::write(&path, text).map_err(write_error(&path))?;
    Ok(summary)
}

/// The energy spectrum averaged over `args.samples` states `args.interval` apart (the first is
/// the state as loaded), logging E and Z of each to `energy.csv`.
fn mean_spectrum(dns: &mut Dns, args: &Params) -> Result<Vec<f64>> {
    let path = args.out.join("energy.csv");
    let mut elog = std::fs::File::create(&path).map_err(write_error(&path))?;
    writeln!(elog, "time,energy,enstrophy").map_err(write_error(&path))?;
    let mut mean: Vec<f64> = Vec::new();
    for s in 0..args.samples {
        if s > 0 {
            dns.advance_to(dns.time() + args.interval);
        }
        writeln!(elog, "{},{:.9e},{:.9e}", dns.time(), dns.energy(), dns.enstrophy()).map_err(write_error(&path))?;
        let e = energy_spectrum(dns);
        if mean.is_empty() {
            mean = vec![0.0; e.len()];
        }
        mean.iter_mut().zip(&e).for_each(|(m, v)| *m += v / args.samples as f64);
        tracing::info!(sample = s, t = dns.time(), energy = dns.energy(), "spectrum sample");
    }
    Ok(mean)
}

/// Fig. S7a: vorticity, one pixel per grid point, diverging colour map at ±3 Γ_rms.
fn picture(dns: &mut Dns, path: &Path) -> Result<()> {
    let n = dns.params().n;
    let (_, _, g) = dns.grid_fields();
    let rms = (g.iter().map(|w| w * w).sum::<f64>() / g.len() as f64).sqrt().max(f64::MIN_POSITIVE);
    let root = BitMapBackend::new(path, (n as u32, n as u32)).into_drawing_area();
    for j in 0..n {
        for i in 0..n {
            let s = (g[j * n + i] / (3.0 * rms)).clamp(-1.0, 1.0);
            let (r, gg, b) = diverging(s);
            // y up: row j = y_j drawn from the bottom.
            root.draw_pixel((i as i32, (n - 1 - j) as i32), &RGBColor(r, gg, b)).map_err(plot_error(path))?;
        }
    }
    root.present().map_err(plot_error(path))?;
    Ok(())
}

/// Blue (−1) – white (0) – red (+1).
fn diverging(s: f64) -> (u8, u8, u8) {
    let f = |x: f64| (255.0 * x).round().clamp(0.0, 255.0) as u8;
    if s < 0.0 {
        (f(1.0 + s), f(1.0 + s), 255)
    } else {
        (255, f(1.0 - s), f(1.0 - s))
    }
}

/// Writes the spectrum figure as SVG at `path` and as PNG beside it.
#[allow(clippy::too_many_arguments)]
fn plot_spectrum(
    e: &[f64],
    k_lo: usize,
    k_hi: usize,
    slope: f64,
    fit_at: &dyn Fn(f64) -> f64,
    kc: f64,
    k_inj: f64,
    path: &Path,
) -> Result<()> {
    let args = (e, k_lo, k_hi, slope, fit_at, kc, k_inj);
    draw_spectrum(SVGBackend::new(path, (720, 540)).into_drawing_area(), args, path)?;
    let png = path.with_extension("png");
    draw_spectrum(BitMapBackend::new(&png, (720, 540)).into_drawing_area(), args, &png)
}

type SpectrumArgs<'a> = (&'a [f64], usize, usize, f64, &'a dyn Fn(f64) -> f64, f64, f64);

fn draw_spectrum<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    (e, k_lo, k_hi, slope, fit_at, kc, k_inj): SpectrumArgs<'_>,
    path: &Path,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let pts: Vec<(f64, f64)> =
        e.iter().enumerate().skip(1).filter(|(_, v)| **v > 0.0).map(|(k, v)| (k as f64, *v)).collect();
    if pts.is_empty() {
        return Err(DnsSpectrumError::EmptySpectrum);
    }
    let emax = pts.iter().map(|p| p.1).fold(f64::MIN, f64::max);
    let emin = (emax * 1e-10).max(pts.iter().map(|p| p.1).fold(f64::MAX, f64::min));
    let kmax = pts.last().map(|p| p.0).unwrap_or(2.0);
    root.fill(&WHITE).map_err(plot_error(path))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("E(k), fitted slope {slope:.3} on k ∈ [{k_lo}, {k_hi}]"), ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((1.0..kmax).log_scale(), (emin..emax * 3.0).log_scale())
        .map_err(plot_error(path))?;
    chart
        .configure_mesh()
        .x_desc("wavenumber k (2 pi-periodic box, dimensionless)")
        .y_desc("E(k) (dimensionless)")
        .draw()
        .map_err(plot_error(path))?;
    chart
        .draw_series(LineSeries::new(pts.iter().copied(), BLACK.stroke_width(2)))
        .map_err(plot_error(path))?
        .label("E(k)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    chart
        .draw_series(LineSeries::new(
            [(k_lo as f64, fit_at(k_lo as f64)), (k_hi as f64, fit_at(k_hi as f64))],
            RED.stroke_width(3),
        ))
        .map_err(plot_error(path))?
        .label(format!("fit k^{slope:.2}"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    // −5/3 reference through the fit at the range centre, offset ×3 for visibility.
    let c = 3.0 * fit_at(kc) * kc.powf(5.0 / 3.0);
    let (a, b) = (1.0f64, k_inj);
    chart
        .draw_series(LineSeries::new([(a, c * a.powf(-5.0 / 3.0)), (b, c * b.powf(-5.0 / 3.0))], BLUE.stroke_width(1)))
        .map_err(plot_error(path))?
        .label("k^(-5/3)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart.configure_series_labels().background_style(WHITE).border_style(BLACK).draw().map_err(plot_error(path))?;
    root.present().map_err(plot_error(path))?;
    Ok(())
}
