//! What `stencil tune` prints: the airframe the model used, each model's proposal with its
//! predicted X and |a| against position hold's, and a swarm-file snippet. Pure (strings).

use std::fmt::Write;

use super::model::{Airframe, Wind};
use super::propose::{effort_bound, Proposal};
use crate::formation::Model;

/// The human-readable report and the snippet.
pub fn text(air: &Airframe, wind: &Wind, a: &Proposal, b: &Proposal) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "airframe: lag {:.3} s, delay {:.3} s, drag {:.3} 1/s, position noise {:.3} m (correlation {:.2} s), velocity noise {:.3} m/s",
        air.tau, air.delay, air.gamma, air.sigma, air.tau_sigma, air.sigma_vel
    );
    if air.gamma < 0.05 {
        let _ = writeln!(
            s,
            "note: no drag seen (the autopilot tracks a path, e.g. ArduPilot without GUID_OPTIONS bit 5): it fights the \
             wind itself, so the X and |a| below cover position noise only, and Stencil cannot save thrust"
        );
    }
    let _ = writeln!(
        s,
        "wind: {:.2} m/s r.m.s., integral length {:.1} m, correlation time {:.1} s",
        wind.rms, wind.integral_length, wind.correlation_time
    );
    for (model, p) in [(Model::Floppy, a), (Model::Rigid, b)] {
        let g = &p.gains;
        let _ = writeln!(
            s,
            "{model}: h_X = -{:.3} s^-2, damping {:.2} s^-1{} -> X {:.4} m2, mean |a| {:.3} m/s2 (hold: X {:.4} m2, |a| {:.3}); \
             stiffest mode at {:.0} % of its limit; effort goal (<= {:.1} x hold's |a|) {}",
            g.h_x,
            g.damping,
            if model == Model::Floppy { format!(", affine hold {:.3} s^-2 / {:.2} s^-1", g.affine_k, g.affine_c) } else { String::new() },
            p.predicted.x,
            p.predicted.accel_mean,
            p.hold.x,
            p.hold.accel_mean,
            100.0 * p.predicted.load,
            effort_bound(model),
            if p.meets_effort_goal { "met" } else { "NOT met (least effort shown)" }
        );
    }
    let _ = write!(
        s,
        "\n# swarm-file snippet (stencil tune)\n[floppy]\nh_x = -{:.3}\n\n[rigid]\nh_x = -{:.3}\n\n[control]\n\
         damping = {{ floppy = {:.2}, rigid = {:.2} }}\naffine_hold = {{ stiffness = {:.3}, damping = {:.2} }}\n",
        a.gains.h_x, b.gains.h_x, a.gains.damping, b.gains.damping, a.gains.affine_k, a.gains.affine_c
    );
    s
}
