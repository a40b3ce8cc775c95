//! Throughput measurement shared by `duffsweep bench` (`app::bench` writes the report) and
//! `benches/throughput.rs`: trajectory-steps per second per model × backend × precision, with
//! the device name.

use super::backend::Engine;
use super::device::cpu_description;
use crate::config::builder::bench_sweep;
use crate::config::{Precision, SweepConfig};
use crate::engine::cpu::Simd;
use crate::engine::gpu::{GpuContext, GpuEnsemble};
use crate::error::Result;
use crate::models::Model;
use std::time::Instant;

/// The benchmark configuration ([`bench_sweep`]): `n` trajectories × `steps` steps of `model`,
/// dt = 0.01, RK4.
pub fn bench_config(
    model: Model,
    n: usize,
    steps: u32,
    precision: Precision,
) -> Result<SweepConfig> {
    bench_sweep(model, n, steps, precision).build()
}

/// The forced f32 benchmark with what the diagrams add: 256 sections recorded from t = 0 (the
/// most recording a run can do), or the tangent of `--lyapunov`. Their rows in the report
/// against the plain forced row give what each costs a step.
pub fn extras(n: usize, steps: u32) -> Result<Vec<(&'static str, SweepConfig)>> {
    let base = bench_config(Model::Forced, n, steps, Precision::F32)?;
    let mut sec = base.clone();
    sec.sections = Some(crate::config::Sections {
        k: 256,
        phase: 0.0,
        t_transient: 0.0,
    });
    let mut lyap = base;
    lyap.lyapunov = Some(0.0);
    Ok(vec![
        ("forced, --sections 256 from t = 0", sec),
        ("forced, --lyapunov", lyap),
    ])
}

/// Trajectory-steps per second of one run of `engine` over `cfg`, and the seconds it took.
pub fn measure(engine: &mut Engine, cfg: &SweepConfig) -> Result<(f64, f64)> {
    let t0 = Instant::now();
    crate::engine::sweep::run_sweep(cfg, engine, |_, obs, _| {
        std::hint::black_box(obs);
        Ok(())
    })?;
    let s = t0.elapsed().as_secs_f64();
    Ok((
        cfg.n_trajectories() as f64 * cfg.total_steps() as f64 / s,
        s,
    ))
}

/// One row of the report.
pub struct BenchRow {
    pub model: &'static str,
    pub backend: String,
    pub device: String,
    pub precision: &'static str,
    pub trajectories: usize,
    pub steps: u32,
    pub seconds: f64,
    pub rate: f64,
}

/// Measures every model × backend × precision (`backends`: a comma list of cpu, gpu).
pub fn measure_all(n: usize, steps: u32, backends: &str) -> Result<Vec<BenchRow>> {
    let mut rows = Vec::new();
    let models = [Model::Forced, Model::SelfSustained, Model::Coupled];
    for b in backends.split(',').map(str::trim) {
        match b {
            "cpu" => {
                // The best vector instructions this CPU has, and the build's own where those
                // differ, so the report shows what the run-time choice gains.
                let mut levels = vec![Simd::detect()];
                if levels[0] != Simd::Base {
                    levels.push(Simd::Base);
                }
                for (simd, m) in levels
                    .iter()
                    .flat_map(|&s| models.iter().map(move |&m| (s, m)))
                {
                    for (p, pn) in [(Precision::F32, "f32"), (Precision::F64, "f64")] {
                        let cfg = bench_config(m, n, steps, p)?;
                        let mut e = Engine::Cpu(p, simd);
                        let (rate, s) = measure(&mut e, &cfg)?;
                        crate::note!(
                            "cpu ({}) {} {pn}: {rate:.3e} trajectory-steps/s",
                            simd.name(),
                            m.name()
                        );
                        rows.push(BenchRow {
                            model: m.name(),
                            backend: "cpu".into(),
                            device: cpu_description(simd),
                            precision: pn,
                            trajectories: n,
                            steps,
                            seconds: s,
                            rate,
                        });
                    }
                }
                for (what, cfg) in extras(n, steps)? {
                    let mut e = Engine::Cpu(Precision::F32, levels[0]);
                    let (rate, s) = measure(&mut e, &cfg)?;
                    crate::note!("cpu {what} f32: {rate:.3e} trajectory-steps/s");
                    rows.push(BenchRow {
                        model: what,
                        backend: "cpu".into(),
                        device: cpu_description(levels[0]),
                        precision: "f32",
                        trajectories: n,
                        steps,
                        seconds: s,
                        rate,
                    });
                }
            }
            "gpu" => {
                let Some(ctx) = GpuContext::open(false)? else {
                    crate::note!("bench: no wgpu adapter, skipping gpu");
                    continue;
                };
                let name = format!(
                    "{} ({}, {})",
                    ctx.info.name, ctx.info.backend, ctx.info.device_type
                );
                // f32, and f64 where the adapter has SHADER_F64 (a second device for it).
                let f64_ok = ctx.f64_enabled;
                let mut engines = vec![(Precision::F32, "f32", GpuEnsemble::new(ctx)?)];
                if f64_ok {
                    if let Some(c64) = GpuContext::open(false)? {
                        engines.push((
                            Precision::F64,
                            "f64",
                            GpuEnsemble::with_precision(c64, Precision::F64)?,
                        ));
                    }
                } else {
                    crate::note!("bench: {name} has no SHADER_F64, gpu f64 not measured");
                }
                for (p, pn, g) in engines {
                    let mut e = Engine::Gpu(Box::new(g));
                    let more = if p == Precision::F32 {
                        extras(n, steps)?
                    } else {
                        Vec::new()
                    };
                    let plain: Vec<(&'static str, SweepConfig)> = models
                        .iter()
                        .map(|&m| Ok((m.name(), bench_config(m, n, steps, p)?)))
                        .collect::<Result<_>>()?;
                    for (mname, cfg) in plain.into_iter().chain(more) {
                        let m = mname;
                        let (rate, s) = measure(&mut e, &cfg)?;
                        crate::note!("gpu {m} {pn}: {rate:.3e} trajectory-steps/s");
                        rows.push(BenchRow {
                            model: m,
                            backend: "gpu".into(),
                            device: name.clone(),
                            precision: pn,
                            trajectories: n,
                            steps,
                            seconds: s,
                            rate,
                        });
                    }
                }
            }
            other => {
                return Err(crate::error::Error::invalid(
                    "--backends",
                    other,
                    "a comma list of cpu, gpu",
                ))
            }
        }
    }
    Ok(rows)
}
