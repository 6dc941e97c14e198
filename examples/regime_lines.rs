//! Prints the closed-loop model's predictions along the regime map's lines through the base
//! point (docs/results.md), for docs/physics.md's comparison:
//! `cargo run --release --example regime_lines` (`TUNE_DELAY=0.05` adds a delay, s).

use stencil::formation::{Model, Pattern};
use stencil::tune::model::{Airframe, Wind};
use stencil::tune::modes::Modes;
use stencil::tune::predict::{self, Gains, Hold};

fn main() {
    let m = |model| Modes::of(&Pattern::ring(16, 8.0).unwrap(), model).unwrap();
    let (a, b) = (m(Model::Floppy), m(Model::Rigid));
    let delay: f64 = std::env::var("TUNE_DELAY").ok().and_then(|d| d.parse().ok()).unwrap_or(0.0);
    let base = Airframe { tau: 0.17, sigma: 0.02, tau_sigma: 1.0, delay, ..Airframe::EMULATED };
    println!("delay {delay} s");
    let wind = Wind::kolmogorov(2.0, 40.0, 8.0);
    let row = |name: &str, air: Airframe, gain: f64, c: f64| {
        let ga = Gains { h_x: 0.5 * gain, damping: c, affine_k: 0.01, affine_c: 0.3 };
        let gb = Gains { h_x: 0.3 * gain, ..ga };
        let pa = predict::stencil(&a, &air, &wind, &ga);
        let pb = predict::stencil(&b, &air, &wind, &gb);
        let ha = predict::hold(&a, &air, &wind, &Hold::EMULATED_PX4);
        let hb = predict::hold(&b, &air, &wind, &Hold::EMULATED_PX4);
        println!(
            "| {name} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} % |",
            ha.accel_mean / pa.accel_mean,
            pa.x / ha.x,
            hb.accel_mean / pb.accel_mean,
            pb.x / hb.x,
            100.0 * pa.load.max(pb.load)
        );
    };
    row("base", base, 1.0, 0.5);
    for tau in [0.05, 0.3, 0.5] {
        row(&format!("τ = {tau} s"), Airframe { tau: tau + 0.02, ..base }, 1.0, 0.5);
    }
    for s in [0.1, 0.3, 1.0] {
        row(&format!("σ = {s} m"), Airframe { sigma: s, ..base }, 1.0, 0.5);
    }
    for g in [0.5, 2.0, 4.0] {
        row(&format!("gain = {g}"), base, g, 0.5);
    }
    for c in [0.0, 1.5] {
        row(&format!("damping = {c} s⁻¹"), base, 1.0, c);
    }
}
