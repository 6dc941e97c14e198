//! The per-tick cost of the formation core: one bot's force (what a daemon computes each
//! tick) and the whole swarm (what the simulator computes each step).
//!
//! cargo bench --bench formation

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use stencil::formation::swarm::{FloppySpec, RigidSpec};
use stencil::formation::{Evaluation, Model, Pattern, Point, Swarm};

fn swarm(n: usize, model: Model) -> (Swarm<2>, Vec<Point<2>>) {
    let p = Pattern::ring(n, 1.0).unwrap();
    let s = Swarm::new(&p, &FloppySpec { h_x: -1000.0, neighbours: None }, &RigidSpec::with_h_x(-1.0), model).unwrap();
    let r = p.points().iter().enumerate().map(|(i, x)| x * (1.0 + 0.01 * ((7 * i) % 13) as f64)).collect();
    (s, r)
}

fn one_bot(c: &mut Criterion) {
    let mut g = c.benchmark_group("force_on_one_bot");
    for model in [Model::Floppy, Model::Rigid] {
        let (s, r) = swarm(32, model);
        g.bench_function(BenchmarkId::from_parameter(model), |b| b.iter(|| s.force_on(black_box(5), black_box(&r))));
    }
    g.finish();
}

fn whole_swarm(c: &mut Criterion) {
    let mut g = c.benchmark_group("evaluate_swarm");
    for model in [Model::Floppy, Model::Rigid] {
        for n in [32, 128, 1024] {
            let (s, r) = swarm(n, model);
            let mut ev = Evaluation::default();
            g.throughput(Throughput::Elements(n as u64));
            g.bench_with_input(BenchmarkId::new(model.to_string(), n), &n, |b, _| {
                b.iter(|| s.evaluate(black_box(&r), &mut ev));
            });
        }
    }
    g.finish();
}

criterion_group!(benches, one_bot, whole_swarm);
criterion_main!(benches);
