//! Criterion benchmark of trajectory-steps per second; the bodies are the library's
//! (`duffsweep::engine::bench`), which `duffsweep bench` also runs for results/bench.md.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use duffsweep::config::Precision;
use duffsweep::engine::backend::Engine;
use duffsweep::engine::bench::{bench_config, measure};
use duffsweep::engine::cpu::Simd;
use duffsweep::models::Model;

fn cpu(c: &mut Criterion) {
    let (n, steps) = (4096, 6000);
    let mut g = c.benchmark_group("cpu");
    g.sample_size(10);
    // The lanes loop at every instruction level this CPU runs (AVX2, and AVX-512 where present).
    let levels = [Simd::Base, Simd::Avx512]
        .into_iter()
        .filter(|s| s.available());
    for simd in levels {
        for model in [Model::Forced, Model::SelfSustained, Model::Coupled] {
            for (p, name) in [(Precision::F32, "f32"), (Precision::F64, "f64")] {
                let cfg = bench_config(model, n, steps, p).expect("bench config");
                g.throughput(Throughput::Elements((n as u64) * steps as u64));
                let id = format!("{}-{name}-{}", model.name(), simd.name());
                g.bench_function(id, |b| {
                    let mut e = Engine::Cpu(p, simd);
                    b.iter(|| measure(&mut e, &cfg).expect("run"))
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, cpu);
criterion_main!(benches);
