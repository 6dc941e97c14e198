//! The in-process flight's speed (issue 14, item 1): 10 simulated seconds of the demo's
//! 16-drone formation flight (the real daemon cores, the PX4 emulation, the signed in-memory
//! mesh, the synthetic wind), from formation reached. Simulated seconds per wall second =
//! 10 s / the median (docs/performance.md, "In-process flights"; target ≥ 20× on 2 cores).

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use stencil_sim::demo::{in_process, Law, Options};

/// Simulated seconds measured per iteration.
const FLOWN_S: f64 = 10.0;

fn formation_flight(c: &mut Criterion) {
    let out = std::env::temp_dir().join(format!("stencil-bench-inproc-{}", std::process::id()));
    let demo = Options { vehicles: 16, duration: 60.0, ..Options::default() };
    let mut g = c.benchmark_group("inproc");
    g.sample_size(10);
    g.bench_function("16_drones_10_simulated_s_in_formation", |b| {
        b.iter_batched(
            || {
                let (mut f, _) = in_process::prepare(&demo, Law::Stencil, &out, None).expect("the demo's flight");
                while f.ground().milestones.t_floppy.is_none() {
                    assert!(!f.done() && f.time() < 200.0, "the swarm reached formation");
                    f.step();
                }
                f
            },
            |mut f| {
                let end = f.time() + FLOWN_S;
                f.run(end);
                f
            },
            BatchSize::PerIteration,
        )
    });
    g.finish();
    let _ = std::fs::remove_dir_all(out);
}

criterion_group!(benches, formation_flight);
criterion_main!(benches);
