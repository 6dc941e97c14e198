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
}

#[test]
fn saturation_fit_recovers_a_two_thirds_law() {
    let n = [2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0];
    let y: Vec<f64> = n.iter().map(|v: &f64| 0.03 * (1.0 - 0.8 * v.powf(-2.0 / 3.0))).collect();
    let (x_c, c, p) = experiments::modes::fit_saturation(&n, &y);
    assert!((p + 2.0 / 3.0).abs() < 0.006 && (x_c - 0.03).abs() < 1e-4 && (c - 0.8).abs() < 0.02, "{x_c} {c} {p}");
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
