//! One IF-RK4 step of the eq. S19 solver at 256², 512², 1024² (seed parameters rescaled to the
//! grid; a developed random k^(−5/3) field so the work is the real work), and one step of the
//! optional IF-RK3 scheme at 256², 512² (`dns_step_rk3`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use stencil_sim::wind::dns::{Dns, DnsParams, TimeScheme};

fn step(c: &mut Criterion) {
    let mut g = c.benchmark_group("dns_step");
    g.sample_size(20);
    for n in [256usize, 512, 1024] {
        let mut d = Dns::zero(DnsParams::scaled(n)).expect("valid preset");
        d.set_random_spectrum(1, 2.0, n as f64 / 4.0, -5.0 / 3.0, 1e-3);
        // Fixed step: the integrating factors are cached, as in a run at a steady CFL rung.
        d.step_fixed(0.01);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| b.iter(|| d.step_fixed(0.01)));
    }
    g.finish();
    let mut g = c.benchmark_group("dns_step_rk3");
    g.sample_size(20);
    for n in [256usize, 512] {
        let mut d = Dns::zero(DnsParams::scaled(n)).expect("valid preset");
        d.set_random_spectrum(1, 2.0, n as f64 / 4.0, -5.0 / 3.0, 1e-3);
        d.set_scheme(TimeScheme::IfRk3);
        d.step_fixed(0.01);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| b.iter(|| d.step_fixed(0.01)));
    }
    g.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
