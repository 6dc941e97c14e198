//! Mode-evaluation rate of the synthetic wind (bots × modes per second), N = 32, N_k = 500:
//! one core (one swarm) and all cores (rayon over independent realisations, as the ensembles do).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rayon::prelude::*;
use stencil::formation::{Pattern, Point};
use stencil_sim::wind::{Synthetic, SyntheticParams, WindField};

const N: usize = 32;
const N_K: usize = 500;

fn bench(c: &mut Criterion) {
    let params = SyntheticParams { n_modes: N_K, ..Default::default() };
    let ring: Vec<Point<2>> = Pattern::ring(N, 1.0).unwrap().points().to_vec();
    let mut g = c.benchmark_group("wind");
    g.throughput(Throughput::Elements((N * N_K) as u64));
    let mut field = Synthetic::new(&params, 0).unwrap();
    let mut out = vec![Point::<2>::zeros(); N];
    g.bench_function(BenchmarkId::new("velocity_1core", format!("N{N}_Nk{N_K}")), |b| {
        b.iter(|| {
            field.advance(0.001);
            field.velocity(std::hint::black_box(&ring), &mut out);
            std::hint::black_box(&out);
        })
    });
    let threads = rayon::current_num_threads();
    let batch = 64 * threads;
    let mut fields: Vec<(Synthetic, Vec<Point<2>>)> =
        (0..batch as u64).map(|r| (Synthetic::new(&params, r).unwrap(), vec![Point::<2>::zeros(); N])).collect();
    g.throughput(Throughput::Elements((N * N_K * batch) as u64));
    g.bench_function(BenchmarkId::new(format!("velocity_{threads}threads"), format!("N{N}_Nk{N_K}x{batch}")), |b| {
        b.iter(|| {
            fields.par_iter_mut().for_each(|(f, out)| {
                f.advance(0.001);
                f.velocity(&ring, out);
            });
            std::hint::black_box(&fields);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
