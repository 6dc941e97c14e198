//! The Fig. S7 experiment end to end on a small state.

use stencil_sim::experiments::dns_spectrum::{run, Params};
use stencil_sim::wind::dns::spectrum::{energy_spectrum, fit_slope};
use stencil_sim::wind::dns::{state_file, Dns, DnsParams};

#[test]
fn dns_spectrum_writes_figure_files_and_the_fitted_slope() {
    let dir = tempfile::tempdir().unwrap();
    let p = DnsParams { n: 64, k_inj: 15.0, nu_hyper: 1e-22, ..DnsParams::seed_paper() };
    let mut d = Dns::new(p).unwrap();
    d.set_random_spectrum(9, 2.0, 15.5, -5.0 / 3.0, 1e-3);
    let state = dir.path().join("s.state");
    state_file::save(&d, &state).unwrap();
    let out = dir.path().join("out");
    let args =
        Params { state: state.clone(), out: out.clone(), samples: 1, interval: 1.0, k_lo: Some(2), k_hi: Some(12) };
    let summary = run(&args).unwrap();
    let want = fit_slope(&energy_spectrum(&d), 2, 12).unwrap();
    let got = summary["slope"].as_f64().unwrap();
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    // The random start was drawn with E(k) ∝ k^(−5/3).
    assert!((got + 5.0 / 3.0).abs() < 0.3, "{got}");
    for f in ["vorticity.png", "spectrum.svg", "spectrum.csv", "energy.csv", "summary.json"] {
        let m = std::fs::metadata(out.join(f)).unwrap();
        assert!(m.len() > 40, "{f} is {} bytes", m.len());
    }
    // Averaging over later samples advances the flow.
    let args2 = Params { samples: 3, interval: 0.5, out: dir.path().join("out2"), ..args };
    let s2 = run(&args2).unwrap();
    assert!((s2["time_end"].as_f64().unwrap() - 1.0).abs() < 1e-9);
}
