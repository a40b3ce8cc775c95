//! Criterion benchmark of trajectory-steps per second; the bodies are the library's
//! (`duffsweep::engine::bench`), which `duffsweep bench` also runs for results/bench.md; and
//! the writer alone: one chunk of the short case's rows written 16 times through the sweep's
//! own sink (`app::rows::SweepSink`) into one file, CSV and Parquet, rows per second (as
//! `duffsweep bench`'s writer column: a file of many row groups, not one chunk's).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use duffsweep::app::rows::SweepSink;
use duffsweep::config::builder::short_sweep;
use duffsweep::config::Precision;
use duffsweep::engine::backend::Engine;
use duffsweep::engine::bench::{bench_config, measure};
use duffsweep::engine::cpu::Simd;
use duffsweep::engine::grid::chunk_inputs;
use duffsweep::models::Model;
use duffsweep::output::tabular::TableFormat;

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

fn writer(c: &mut Criterion) {
    // One CPU chunk of the short case (`duffsweep bench`'s host-cost row): real rows.
    let n = 65_536;
    let cfg = short_sweep(n).build().expect("short config");
    let inputs = chunk_inputs(&cfg, 0, n);
    let mut e = Engine::Cpu(Precision::F32, Simd::detect());
    let obs = e.run_chunk(&cfg, &inputs).expect("run").obs;
    let dir = tempfile::tempdir().expect("temporary folder");
    let mut g = c.benchmark_group("writer");
    g.sample_size(10);
    let repeats = 16;
    g.throughput(Throughput::Elements((n * repeats) as u64));
    for format in [TableFormat::Csv, TableFormat::Parquet] {
        let path = dir.path().join(format!("rows.{}", format.extension()));
        g.bench_function(format.extension(), |b| {
            b.iter(|| {
                let mut sink = SweepSink::new(cfg.model, format, Some(&path), None).expect("open");
                for _ in 0..repeats {
                    sink.write_rows(&inputs, &obs).expect("rows");
                }
                sink.finish(&[]).expect("finish")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, cpu, writer);
criterion_main!(benches);
