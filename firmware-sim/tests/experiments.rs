//! The experiments at tiny sizes: each runs in well under a second and must show its physics.

use stencil::formation::{Model, Point};
use stencil_sim::experiments::scaling::GridPoint;
use stencil_sim::experiments::{self, Common, Context, ExperimentError, Meter};
use stencil_sim::wind::{Uniform, WindField};

fn tiny(ensembles: usize, steps: usize) -> Common {
    Common { ensembles, steps, seed: 3, dt: 0.001, n_modes: 40, phase: Default::default() }
}

#[test]
fn scaling_non_affinity_grows_as_v0_squared_in_the_linear_regime() {
    let p = |v0| GridPoint { model: Model::Floppy, v0, h_x: -600.0, gamma: 1.0 };
    let cfg = experiments::scaling::Config {
        common: tiny(2, 400),
        grid: vec![p(0.2), p(0.6), GridPoint { model: Model::Rigid, v0: 1.0, h_x: -1.0, gamma: 1.0 }],
        ..experiments::scaling::Config::quick()
    };
    let meter = Meter::default();
    let s = experiments::scaling::run(&cfg, &Context::silent(&meter)).unwrap();
    assert_eq!(s.models.len(), 2);
    let a = &s.models[0].points;
    // The same realisations with U scaled by 3: small deformations respond linearly, X ∝ V₀².
    let ratio = a[1].mean_x / a[0].mean_x;
    assert!((ratio / 9.0 - 1.0).abs() < 0.1, "X(0.6)/X(0.2) = {ratio}");
    assert!(s.models[1].points[0].mean_x > 0.0 && s.models[1].points[0].tangled_fraction == 0.0);
    // Mode evaluations: runs × (steps + 1) × bots × modes.
    assert_eq!(meter.total(), 6 * 401 * 32 * 40);
}

#[test]
fn power_histogram_is_normalised_and_kinetic_energy_positive() {
    let cfg = experiments::power::Config { common: tiny(2, 300), ..experiments::power::Config::quick() };
    let s = experiments::power::run(&cfg, &Context::silent(&Meter::default())).unwrap();
    for c in &s.cases {
        let w = c.histogram[1].0 - c.histogram[0].0;
        let total: f64 = c.histogram.iter().map(|h| h.1 * w).sum();
        assert!((total - 1.0).abs() < 1e-9, "histogram integrates to {total}");
        assert!(c.std > 0.0 && c.ke_steady > 0.0 && c.kinetic_energy.iter().all(|k| k.1 > 0.0));
    }
}

#[test]
fn harmonic_reports_fractions_and_model_b_stays_untangled() {
    let cfg = experiments::harmonic::Config { common: tiny(2, 300), ..experiments::harmonic::Config::quick() };
    let s = experiments::harmonic::run(&cfg, &Context::silent(&Meter::default())).unwrap();
    assert_eq!(s.controllers.len(), 3);
    for c in &s.controllers {
        assert!((0.0..=1.0).contains(&c.tangled_fraction) && c.tangled_at_end <= c.tangled_fraction);
    }
    assert_eq!(s.controllers[2].tangled_fraction, 0.0);
}

#[test]
fn structure_functions_vanish_in_a_uniform_wind_via_the_factory_hook() {
    let cfg = experiments::structure::Config {
        common: tiny(1, 200),
        abs_h_x: vec![5.0],
        sample_every: 20,
        eulerian_points: 4,
        ..experiments::structure::Config::quick()
    };
    let uniform = |_r: u64| -> Result<Box<dyn WindField>, ExperimentError> {
        Ok(Box::new(Uniform { velocity: Point::<2>::new(0.3, 0.1), time: 0.0 }))
    };
    let s =
        experiments::structure::run_with(&cfg, &Context::silent(&Meter::default()), &uniform, 0, "uniform").unwrap();
    assert!(!s.eulerian.is_empty() && s.eulerian.iter().all(|p| p.1 < 1e-24));
    assert!(s.cells[0].forces.iter().all(|p| p.1 < 1e-20), "{:?}", s.cells[0].forces);
    // In the synthetic flow both are positive.
    let s = experiments::structure::run(&cfg, &Context::silent(&Meter::default())).unwrap();
    assert!(s.eulerian.iter().all(|p| p.1 > 0.0) && s.cells[0].forces.iter().all(|p| p.1 > 0.0));
    // The chord-bin statistics leave out exactly the two chord-free bins (when they hold samples).
    assert_eq!(s.chordless_bins.len(), 2);
    let c = &s.cells[0];
    assert!(c.error_chords.is_finite() && c.error_chords >= 0.0 && c.slope_chords.is_finite());
    let kept = c.forces.iter().filter(|p| s.chordless_bins.iter().all(|b| (b - p.0).abs() > 1e-9)).count();
    assert!(kept >= 10 && kept <= c.forces.len(), "{kept} of {}", c.forces.len());
    assert_eq!(s.best[0].best_abs_hx_chords, 5.0);
}

#[test]
fn saturation_fit_recovers_a_two_thirds_law() {
    let n = [2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0];
    let y: Vec<f64> = n.iter().map(|v: &f64| 0.03 * (1.0 - 0.8 * v.powf(-2.0 / 3.0))).collect();
    let (x_c, c, p) = experiments::modes::fit_saturation(&n, &y);
    assert!((p + 2.0 / 3.0).abs() < 0.006 && (x_c - 0.03).abs() < 1e-4 && (c - 0.8).abs() < 0.02, "{x_c} {c} {p}");
}

#[test]
fn structure_chord_bins_flag_the_bins_without_a_reference_chord() {
    let cfg = experiments::structure::Config::paper();
    let keep = cfg.chord_bins();
    let e = cfg.edges();
    assert_eq!(keep.len(), cfg.bins);
    // R_s = 2, N = 128: chords 0.098 (bin 0), 0.196 (bin 2, just below the edge 0.2001); bin 1
    // [0.116, 0.152) and bin 3 [0.2001, 0.263) hold none; every larger bin holds some.
    assert!(e[2] < 0.19630 && 0.19630 < e[3] && e[3] < 0.2002, "{e:?}");
    assert_eq!(keep.iter().filter(|k| !**k).count(), 2);
    assert!(!keep[1] && !keep[3] && keep[0] && keep[2] && keep[4..].iter().all(|k| *k));
    // Scale-free: the DNS geometry (R_s = π/5) has the same bins.
    let dns = experiments::structure::Config { radius: std::f64::consts::PI / 5.0, ..cfg };
    assert_eq!(dns.chord_bins(), keep);
}

#[test]
fn table_si_rows_are_as_printed() {
    let t = experiments::modes::table_si();
    let a: Vec<_> = t.iter().filter(|r| r.model == Model::Floppy).collect();
    let b: Vec<_> = t.iter().filter(|r| r.model == Model::Rigid).collect();
    assert_eq!((a.len(), b.len()), (8, 7));
    let row = |r: &experiments::modes::Row| (r.v0, -r.h_x, r.gamma, r.c, r.box_size, r.radius, r.n_bots);
    assert_eq!(row(a[1]), (0.6, 600.0, 1.0, 0.5, 20.0, 1.0, 32));
    assert_eq!(row(a[4]), (0.2, 600.0, 5.0, 0.5, 20.0, 1.0, 32));
    assert_eq!(row(a[7]), (0.2, 800.0, 1.0, 1.0, 40.0, 2.0, 128));
    assert_eq!(row(b[2]), (1.0, 1.0, 5.0, 1.0, 20.0, 1.0, 32));
    assert_eq!(row(b[3]), (1.0, 3.0, 2.0, 0.5, 20.0, 1.0, 32));
    assert_eq!(row(b[6]), (1.0, 1.0, 1.0, 1.0, 40.0, 2.0, 128));
    assert_eq!((a[0].label.as_str(), b[6].label.as_str()), ("A1", "B7"));
}

#[test]
fn modes_fly_each_distinct_row_once_and_summarise_per_model() {
    let t = experiments::modes::table_si();
    let cfg = experiments::modes::Config {
        common: tiny(2, 300),
        // S4 at γ = 1 is Table SI's B2: flown once, reported twice.
        rows: vec![experiments::modes::s4_row(1.0), t[0].clone(), t[9].clone()],
        modes: vec![2, 10, 40],
        fit_kc_rs: 3.0,
        bootstrap: 20,
    };
    assert_eq!(cfg.runs(), 2 * 3 * 2);
    let meter = Meter::default();
    let s = experiments::modes::run(&cfg, &Context::silent(&meter)).unwrap();
    assert_eq!(meter.total(), 2 * 2 * 301 * 32 * (2 + 10 + 40));
    assert_eq!((s.curves.len(), s.table_si.len(), s.models.len()), (1, 2, 2));
    assert_eq!(s.curves[0].points, s.table_si[1].points);
    assert_eq!(s.table_si[0].row.label, "A1");
    for c in s.curves.iter().chain(&s.table_si) {
        assert_eq!(c.points.len(), 3);
        assert!(c.points.iter().all(|p| p.1 > 0.0 && p.2 >= 0.0), "{:?}", c.points);
        assert_eq!(c.delta_x.len(), 3);
    }
    assert_eq!((s.models[0].model, s.models[0].rows), (Model::Floppy, 1));
    assert_eq!(s.models[1].exponent, s.table_si[1].exponent);
    assert_eq!(s.exponent, (s.table_si[0].exponent + s.table_si[1].exponent) / 2.0);
    let dir = std::env::temp_dir().join(format!("stencil-sim-modes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let files = experiments::modes::plot(&s, &dir).unwrap();
    assert_eq!(files.len(), 4, "{files:?}");
    assert!(files.iter().all(|f| std::fs::metadata(f).map(|m| m.len() > 1000).unwrap_or(false)));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn mode_sums_the_variance_saturates_as_two_thirds_and_the_neighbour_difference_later() {
    use experiments::modes::{bessel_j0, fit_saturation, mode_sums};
    assert!((bessel_j0(0.0) - 1.0).abs() < 1e-12);
    assert!(bessel_j0(2.404825557695773).abs() < 1e-9);
    assert!((bessel_j0(10.0) + 0.2459357644513483).abs() < 1e-9);
    assert!((bessel_j0(60.0) + 0.091471804089).abs() < 1e-9);
    let n = [2usize, 5, 10, 20, 50, 100, 200, 500];
    let a = 2.0 * (std::f64::consts::PI / 32.0).sin();
    let sums: Vec<(f64, f64)> = n.iter().map(|&m| mode_sums(0.5, 20.0, m, a)).collect();
    let nf: Vec<f64> = n.iter().map(|&m| m as f64).collect();
    let (_, _, pv) = fit_saturation(&nf, &sums.iter().map(|s| s.0).collect::<Vec<_>>());
    assert!((pv + 2.0 / 3.0).abs() < 0.05, "variance exponent {pv}");
    assert!(sums.windows(2).all(|w| w[1].0 > w[0].0 && w[1].1 > w[0].1));
    assert!(sums.iter().all(|s| s.1 > 0.0 && s.1 < 2.0 * s.0));
    // Against the n → ∞ limits: Σ E Δk is S17's V*², δ ∝ n^(−2/3); across a neighbour spacing
    // (k_c a = 31 at n = 500) the small scales are still being added, so δ falls more slowly.
    let m = experiments::modes::row_mode_sums(&experiments::modes::s4_row(1.0), &n);
    assert!((m.spacing - a).abs() < 1e-12 && (m.kc_spacing_max - 30.79).abs() < 0.01);
    assert!((m.variance_delta_slope + 2.0 / 3.0).abs() < 0.05, "{m:?}");
    assert!(m.neighbour_delta_slope > m.variance_delta_slope + 0.15, "{m:?}");
    assert!(m.neighbour_saturation > 0.8 && m.neighbour_saturation < 0.95, "{m:?}");
}

#[test]
fn snapshots_picture_three_times_per_model_and_write_figures() {
    let mut cfg = experiments::snapshots::Config::sized(tiny(1, 100));
    cfg.panels.iter_mut().for_each(|p| p.grid = 12);
    let s = experiments::snapshots::run(&cfg, &Context::silent(&Meter::default())).unwrap();
    assert_eq!(s.panels.len(), 6);
    assert!(s.panels[4].ghosts.len() == 64 && s.panels[1].ghosts.is_empty());
    let dir = std::env::temp_dir().join(format!("stencil-sim-snapshots-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let files = experiments::snapshots::plot(&s, &dir).unwrap();
    assert!(files.iter().all(|f| std::fs::metadata(f).map(|m| m.len() > 1000).unwrap_or(false)));
    std::fs::remove_dir_all(&dir).unwrap();
}
