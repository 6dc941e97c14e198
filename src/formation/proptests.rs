//! Property tests of every invariant of the formation math (2-D and 3-D).

use nalgebra::{DMatrix, SMatrix};
use proptest::prelude::*;

use super::swarm::{floppy, rigid, FloppySpec, RigidSpec};
use super::*;

fn ring(n: usize) -> Pattern<2> {
    Pattern::ring(n, 1.0).unwrap()
}

/// 26 points of a 3×3×3 cube lattice without its centre.
fn cube() -> Pattern<3> {
    let mut v = Vec::new();
    for x in -1..=1 {
        for y in -1..=1 {
            for z in -1..=1 {
                if (x, y, z) != (0, 0, 0) {
                    v.push(Point::<3>::new(x as f64, y as f64, z as f64));
                }
            }
        }
    }
    Pattern::from_points(v, None).unwrap()
}

/// Points on a sphere (Fibonacci lattice).
fn sphere(n: usize) -> Pattern<3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let v = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let t = golden * i as f64;
            Point::<3>::new(r * t.cos(), r * t.sin(), z)
        })
        .collect();
    Pattern::from_points(v, None).unwrap()
}

fn floppy_of<const D: usize>(p: &Pattern<D>, k: Option<usize>, h: f64) -> Formation<D> {
    floppy(p, &FloppySpec { h_x: h, neighbours: k }).unwrap()
}

fn rigid_of<const D: usize>(p: &Pattern<D>, h: f64) -> Formation<D> {
    rigid(p, &RigidSpec::with_h_x(h)).unwrap()
}

fn rigid_3d(p: &Pattern<3>, h: f64) -> Formation<3> {
    let mut spec = RigidSpec::with_h_x(h);
    spec.ghost_offset = Some(0.3);
    rigid(p, &spec).unwrap()
}

fn perturb<const D: usize>(pts: &[Point<D>], noise: &[f64], amp: f64) -> Vec<Point<D>> {
    pts.iter()
        .enumerate()
        .map(|(i, p)| p + Point::<D>::from_fn(|a, _| amp * noise[(i * D + a) % noise.len()]))
        .collect()
}

/// h_X times the central-difference gradient of N·X (exact for a quadratic up to round-off).
fn fd_force<const D: usize>(f: &Formation<D>, bots: &[Point<D>], ghosts: &[Point<D>], i: usize) -> Point<D> {
    let e = 1e-4;
    Point::<D>::from_fn(|a, _| {
        let (mut up, mut dn) = (bots.to_vec(), bots.to_vec());
        up[i][a] += e;
        dn[i][a] -= e;
        f.h_x() * (f.total_non_affinity(&up, ghosts) - f.total_non_affinity(&dn, ghosts)) / (2.0 * e)
    })
}

fn assert_forces_match_fd<const D: usize>(f: &Formation<D>, bots: &[Point<D>], ghosts: &[Point<D>]) {
    let mut ev = Evaluation::default();
    f.evaluate(bots, ghosts, &mut ev);
    let scale = ev.force.iter().map(|x| x.norm()).fold(1e-12, f64::max);
    for i in 0..f.len() {
        let fd = fd_force(f, bots, ghosts, i);
        assert!((ev.force[i] - fd).norm() <= 1e-6 * scale, "bot {i}: analytic {:?} vs fd {:?}", ev.force[i], fd);
        assert!((f.force_on(i, bots, ghosts) - ev.force[i]).norm() <= 1e-12 * scale, "stencil path, bot {i}");
    }
}

fn affine<const D: usize>(coef: &[f64], pts: &[Point<D>]) -> Vec<Point<D>> {
    let a = SMatrix::<f64, D, D>::from_fn(|r, c| if r == c { 1.0 } else { 0.0 } + coef[r * D + c]);
    let t = Point::<D>::from_fn(|r, _| 3.0 * coef[(D * D + r) % coef.len()]);
    pts.iter().map(|p| a * p + t).collect()
}

fn rotation<const D: usize>(angles: &[f64]) -> SMatrix<f64, D, D> {
    let mut w = DMatrix::<f64>::zeros(D, D);
    let mut k = 0;
    for r in 0..D {
        for c in r + 1..D {
            w[(r, c)] = angles[k % angles.len()];
            w[(c, r)] = -angles[k % angles.len()];
            k += 1;
        }
    }
    SMatrix::<f64, D, D>::from_column_slice(w.exp().as_slice())
}

fn rigidly<const D: usize>(rot: &SMatrix<f64, D, D>, t: &Point<D>, pts: &[Point<D>]) -> Vec<Point<D>> {
    pts.iter().map(|p| rot * p + t).collect()
}

fn check_projector(p: &Projection, d: usize) {
    let full = p.full(d);
    let n = p.len();
    assert!((&full - full.transpose()).abs().max() < 1e-12, "P symmetric");
    assert!((&full * &full - &full).abs().max() < 1e-10, "P idempotent");
    let rank = full.clone().svd(false, false).singular_values.iter().filter(|s| **s > 1e-8).count();
    assert_eq!(rank, d * n - d * d, "rank d N_Ω − d²");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn projector_is_symmetric_idempotent_of_rank_dn_minus_d2(
        n in 3usize..10, xs in proptest::collection::vec(-2.0f64..2.0, 30)
    ) {
        let off2: Vec<Point<2>> = (0..n).map(|j| Point::<2>::new(xs[2 * j], xs[2 * j + 1])).collect();
        if let Ok(p) = Projection::new(0, &off2) { check_projector(&p, 2) }
        let off3: Vec<Point<3>> = (0..n.max(4)).map(|j| Point::<3>::new(xs[3 * j % 30], xs[(3 * j + 1) % 30], xs[(3 * j + 2) % 30])).collect();
        if let Ok(p) = Projection::new(0, &off3) { check_projector(&p, 3) }
    }

    #[test]
    fn model_a_chi_vanishes_for_every_affine_map(coef in proptest::collection::vec(-0.8f64..0.8, 12)) {
        let p = ring(32);
        let f = floppy_of(&p, None, -1000.0);
        let r = affine::<2>(&coef, p.points());
        for k in 0..32 { prop_assert!(f.chi(k, &r, &[]).abs() < 1e-20 + 1e-12 * coef.iter().map(|c| c * c).sum::<f64>()); }
        let c = cube();
        let f3 = floppy_of(&c, Some(12), -10.0);
        let r3 = affine::<3>(&coef, c.points());
        prop_assert!(f3.total_non_affinity(&r3, &[]).abs() < 1e-10);
        let s = sphere(40);
        let fs = floppy_of(&s, None, -10.0);
        prop_assert!(fs.total_non_affinity(&affine::<3>(&coef, s.points()), &[]).abs() < 1e-10);
    }

    #[test]
    fn model_b_chi_vanishes_for_rigid_motion_with_ghosts_and_not_for_dilation(
        angle in -3.0f64..3.0, tx in -5.0f64..5.0, ty in -5.0f64..5.0, dil in 0.05f64..0.5
    ) {
        let p = ring(32);
        let f = rigid_of(&p, -1.0);
        let rot = rotation::<2>(&[angle]);
        let t = Point::<2>::new(tx, ty);
        let (r, g) = (rigidly(&rot, &t, p.points()), rigidly(&rot, &t, f.ghost_reference()));
        prop_assert!(f.total_non_affinity(&r, &g) < 1e-12);
        // An affine dilation of the bots alone is non-affine relative to the stencil.
        let grown: Vec<_> = r.iter().map(|x| t + (x - t) * (1.0 + dil)).collect();
        prop_assert!(f.total_non_affinity(&grown, &g) > 1e-6);
        let c = cube();
        let f3 = rigid_3d(&c, -1.0);
        let rot3 = rotation::<3>(&[angle, 0.5 * angle, -0.3]);
        let t3 = Point::<3>::new(tx, ty, 1.0);
        prop_assert!(f3.total_non_affinity(&rigidly(&rot3, &t3, c.points()), &rigidly(&rot3, &t3, f3.ghost_reference())) < 1e-12);
    }

    #[test]
    fn generic_perturbation_is_non_affine(noise in proptest::collection::vec(-1.0f64..1.0, 96)) {
        prop_assume!(noise.iter().map(|x| x * x).sum::<f64>() > 1.0);
        let p = ring(32);
        let r = perturb(p.points(), &noise, 0.05);
        for f in [floppy_of(&p, None, -1.0), rigid_of(&p, -1.0)] {
            let mut ev = Evaluation::default();
            f.evaluate(&r, f.ghost_reference(), &mut ev);
            prop_assert!(ev.chi.iter().all(|c| *c >= -1e-15), "χ_i ≥ 0 (P is a projector)");
            prop_assert!(ev.x > 0.0);
        }
        let c = cube();
        prop_assert!(floppy_of(&c, Some(12), -1.0).total_non_affinity(&perturb(c.points(), &noise, 0.05), &[]) > 0.0);
    }

    #[test]
    fn analytic_force_is_h_times_the_gradient_of_nx(noise in proptest::collection::vec(-1.0f64..1.0, 96), amp in 0.01f64..0.3) {
        let p = ring(32);
        let r = perturb(p.points(), &noise, amp);
        let fa = floppy_of(&p, None, -1000.0);
        assert_forces_match_fd(&fa, &r, &[]);
        let fb = rigid_of(&p, -2.0);
        let g = perturb(fb.ghost_reference(), &noise[7..], 0.1 * amp);
        assert_forces_match_fd(&fb, &r, &g);
        let c = cube();
        let r3 = perturb(c.points(), &noise, amp);
        assert_forces_match_fd(&floppy_of(&c, Some(12), -10.0), &r3, &[]);
        let f3 = rigid_3d(&c, -1.0);
        assert_forces_match_fd(&f3, &r3, f3.ghost_reference());
    }

    #[test]
    fn model_a_forces_sum_to_zero_and_exert_no_torque(noise in proptest::collection::vec(-1.0f64..1.0, 96), amp in 0.01f64..0.5) {
        let p = ring(32);
        let r = perturb(p.points(), &noise, amp);
        let mut ev = Evaluation::default();
        floppy_of(&p, None, -1000.0).evaluate(&r, &[], &mut ev);
        let scale: f64 = ev.force.iter().map(|f| f.norm()).sum::<f64>().max(1e-12);
        let net: Point<2> = ev.force.iter().sum();
        let torque: f64 = r.iter().zip(&ev.force).map(|(x, f)| x[0] * f[1] - x[1] * f[0]).sum();
        prop_assert!(net.norm() < 1e-10 * scale);
        prop_assert!(torque.abs() < 1e-10 * scale);
        let c = cube();
        let r3 = perturb(c.points(), &noise, amp);
        let mut e3 = Evaluation::default();
        floppy_of(&c, Some(12), -10.0).evaluate(&r3, &[], &mut e3);
        let s3: f64 = e3.force.iter().map(|f| f.norm()).sum::<f64>().max(1e-12);
        let net3: Point<3> = e3.force.iter().sum();
        let tq3: Point<3> = r3.iter().zip(&e3.force).map(|(x, f)| x.cross(f)).sum();
        prop_assert!(net3.norm() < 1e-10 * s3 && tq3.norm() < 1e-10 * s3);
    }

    #[test]
    fn missing_bots_give_the_gradient_of_the_reduced_non_affinity(
        noise in proptest::collection::vec(-1.0f64..1.0, 96), gone in proptest::collection::btree_set(0usize..32, 1..4)
    ) {
        let p = ring(32);
        let r = perturb(p.points(), &noise, 0.05);
        for f in [floppy_of(&p, None, -1000.0), rigid_of(&p, -1.0)] {
            let g = f.ghost_reference().to_vec();
            let opt: Vec<Option<Point<2>>> = r.iter().enumerate().map(|(i, x)| (!gone.contains(&i)).then_some(*x)).collect();
            let mut cache = ReducedCache::new();
            let ev = f.evaluate_partial(&opt, &g, &mut cache);
            let reduced_nx = |bots: &[Option<Point<2>>], cache: &mut ReducedCache<2>| -> f64 {
                f.evaluate_partial(bots, &g, cache).chi.iter().flatten().sum()
            };
            for i in 0..32 {
                if gone.contains(&i) {
                    prop_assert_eq!(ev.force[i].clone(), Err(CannotCompute::OwnPositionUnknown { bot: i }));
                    continue;
                }
                let Ok(force) = ev.force[i] else { continue };
                let fd = Point::<2>::from_fn(|a, _| {
                    let (mut up, mut dn) = (opt.clone(), opt.clone());
                    up[i].as_mut().unwrap()[a] += 1e-4;
                    dn[i].as_mut().unwrap()[a] -= 1e-4;
                    f.h_x() * (reduced_nx(&up, &mut cache) - reduced_nx(&dn, &mut cache)) / 2e-4
                });
                prop_assert!((force - fd).norm() <= 1e-6 * force.norm().max(1e-9), "bot {}: {:?} vs {:?}", i, force, fd);
            }
        }
    }
}

#[test]
fn with_everyone_present_the_partial_force_is_the_full_force() {
    let p = ring(32);
    let noise: Vec<f64> = (0..64).map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0).collect();
    let r = perturb(p.points(), &noise, 0.1);
    for f in [floppy_of(&p, None, -1000.0), rigid_of(&p, -1.0)] {
        let opt: Vec<_> = r.iter().copied().map(Some).collect();
        let mut cache = ReducedCache::new();
        for i in 0..32 {
            let a = f.force_on_partial(i, &opt, f.ghost_reference(), &mut cache).unwrap();
            assert!((a - f.force_on(i, &r, f.ghost_reference())).norm() < 1e-9);
        }
        assert!(cache.is_empty(), "no reduced projector needed");
    }
}

#[test]
fn a_neighbourhood_left_degenerate_cannot_compute_and_never_gives_nan() {
    // Model A bot 0 keeps only bots 1 and 2 (its others lost): two points in 2-D cannot show a
    // non-affine mode (N_Ω ≤ d).
    let p = ring(32);
    let f = floppy_of(&p, None, -1000.0);
    let mut opt: Vec<_> = p.points().iter().copied().map(Some).collect();
    opt[31] = None;
    opt[30] = None;
    let mut cache = ReducedCache::new();
    let r = f.force_on_partial(0, &opt, &[], &mut cache);
    assert_eq!(r, Err(CannotCompute::Degenerate { bot: 0, present: 2, total: 4 }));
    let ev = f.evaluate_partial(&opt, &[], &mut cache);
    for (i, x) in ev.force.iter().enumerate() {
        if let Ok(x) = x {
            assert!(x.iter().all(|c| c.is_finite()), "bot {i}");
        }
    }
}

#[test]
fn switching_into_rigid_at_a_rigidly_moved_ring_does_not_kick() {
    let p = ring(32);
    let mut s =
        Swarm::new(&p, &FloppySpec { h_x: -1000.0, neighbours: None }, &RigidSpec::with_h_x(-1.0), Model::Floppy)
            .unwrap();
    let rot = rotation::<2>(&[1.1]);
    let r = rigidly(&rot, &Point::<2>::new(4.0, -2.0), p.points());
    s.switch(Model::Rigid, &r);
    let mut ev = Evaluation::default();
    s.evaluate(&r, &mut ev);
    assert!(ev.force.iter().all(|f| f.norm() < 1e-9), "no force after the switch");
    assert_eq!(s.model(), Model::Rigid);
    s.switch(Model::Floppy, &r);
    assert!(s.ghosts().is_empty());
}

#[test]
fn model_b_neighbourhood_holds_two_bots_and_six_ghosts_so_i_enters_three_chis() {
    let f = rigid_of(&ring(32), -1.0);
    assert_eq!(f.neighbourhood(3).members.len(), 8);
    assert_eq!(f.supporters(3).len(), 2);
    assert_eq!(f.support(3), vec![1, 2, 4, 5]);
    let a = floppy_of(&ring(32), None, -1.0);
    assert_eq!(a.support(0), vec![1, 2, 3, 4, 28, 29, 30, 31]);
}
