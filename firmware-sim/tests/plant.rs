//! The S14 integrator: energy conservation without drag, relaxation to the wind with drag.

use stencil::formation::swarm::{FloppySpec, RigidSpec};
use stencil::formation::{Harmonic, Model, Pattern, Point, Swarm};
use stencil_sim::plant::{Controller, InitialVelocity, PlantParams, World};
use stencil_sim::wind::Uniform;

fn perturbed_ring() -> (Pattern<2>, Vec<Point<2>>, Vec<Point<2>>) {
    let p = Pattern::ring(16, 1.0).unwrap();
    let pos: Vec<Point<2>> = p
        .points()
        .iter()
        .enumerate()
        .map(|(i, r)| r * (1.0 + 0.05 * ((3 * i) as f64).sin()) + Point::<2>::new(0.02 * (i as f64).cos(), 0.0))
        .collect();
    let vel = (0..16).map(|i| Point::<2>::new(0.1 * (i as f64).sin(), -0.05)).collect();
    (p, pos, vel)
}

fn spring_energy(p: &Pattern<2>, r: &[Point<2>], k: f64) -> f64 {
    let (n, rr) = (r.len(), p.points());
    (0..n).map(|i| 0.5 * k * ((r[i] - r[(i + 1) % n]).norm() - (rr[i] - rr[(i + 1) % n]).norm()).powi(2)).sum()
}

/// Relative energy drift over `steps` steps of a γ = 0 world whose potential is `pe`.
fn drift(dt: f64, steps: usize, controller: Controller, pe: &dyn Fn(&[Point<2>]) -> f64) -> f64 {
    let (_, pos, vel) = perturbed_ring();
    let params = PlantParams { dt, gamma: 0.0, mass: 1.0, initial_velocity: InitialVelocity::Zero };
    let mut w = World::new(&params, controller, pos, Uniform::default()).unwrap();
    w.plant.set_velocities(&vel);
    let e0 = w.plant.kinetic_energy() + pe(w.plant.positions());
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        w.step();
        worst = worst.max((w.plant.kinetic_energy() + pe(w.plant.positions()) - e0).abs());
    }
    worst / e0
}

#[test]
fn springs_without_drag_conserve_energy_to_second_order() {
    let (p, _, _) = perturbed_ring();
    let k = 50.0;
    let pe = |r: &[Point<2>]| spring_energy(&p, r, k);
    let coarse = drift(0.004, 500, Controller::Harmonic(Harmonic::ring(&p, k).unwrap()), &pe);
    let fine = drift(0.002, 1000, Controller::Harmonic(Harmonic::ring(&p, k).unwrap()), &pe);
    assert!(coarse < 1e-3, "relative drift {coarse}");
    let order = (coarse / fine).log2();
    assert!((order - 2.0).abs() < 0.4, "error order {order} ({coarse} → {fine})");
}

#[test]
fn model_a_without_drag_conserves_kinetic_minus_hx_nx() {
    let (p, _, _) = perturbed_ring();
    let h_x = -20.0;
    let make = || {
        let s = Swarm::new(&p, &FloppySpec { h_x, neighbours: None }, &RigidSpec::with_h_x(h_x), Model::Floppy);
        Controller::NonAffine(Box::new(s.unwrap()))
    };
    let swarm =
        Swarm::new(&p, &FloppySpec { h_x, neighbours: None }, &RigidSpec::with_h_x(h_x), Model::Floppy).unwrap();
    // F = −∂(−h_X N X)/∂r, so the potential is −h_X N X.
    let pe = |r: &[Point<2>]| -h_x * swarm.active().total_non_affinity(r, &[]);
    let coarse = drift(0.002, 1000, make(), &pe);
    let fine = drift(0.001, 2000, make(), &pe);
    assert!(coarse < 1e-3, "relative drift {coarse}");
    assert!(coarse / fine > 3.0, "error does not fall as δt²: {coarse} → {fine}");
}

#[test]
fn free_bots_relax_to_a_uniform_wind_at_rate_gamma() {
    let gamma = 2.0;
    let u = Point::<2>::new(0.7, -0.3);
    let params = PlantParams { dt: 0.001, gamma, mass: 1.0, initial_velocity: InitialVelocity::Zero };
    let start = vec![Point::<2>::zeros(); 3];
    let mut w = World::new(&params, Controller::None, start, Uniform { velocity: u, time: 0.0 }).unwrap();
    for n in 1..=3000 {
        w.step();
        if n % 500 == 0 {
            let t = n as f64 * 0.001;
            let want = u * (1.0 - (-gamma * t).exp());
            let got = w.plant.velocities()[0];
            assert!((got - want).norm() < 1e-6, "t {t}: v {got} vs {want}");
        }
    }
    // Starting with v = U, the bots simply drift with the wind.
    let params = PlantParams { initial_velocity: InitialVelocity::Wind, ..params };
    let mut w =
        World::new(&params, Controller::None, vec![Point::<2>::zeros()], Uniform { velocity: u, time: 0.0 }).unwrap();
    (0..1000).for_each(|_| w.step());
    assert!((w.plant.positions()[0] - u).norm() < 1e-9 && (w.plant.velocities()[0] - u).norm() < 1e-12);
}
