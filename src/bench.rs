//! Throughput measurement shared by `duffsweep bench` and `benches/throughput.rs`:
//! trajectory-steps per second per model × backend × precision, with the device name.

use crate::backend::{cpu_description, Engine};
use crate::config::{BackendChoice, Precision, SweepConfig, SweepInputs};
use crate::cpu::Simd;
use crate::error::Result;
use crate::gpu::{GpuContext, GpuEnsemble};
use crate::models::{Input, Model};
use crate::output::AtomicFile;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// A benchmark configuration: `n` trajectories × `steps` steps of `model`, dt = 0.01, RK4.
pub fn bench_config(
    model: Model,
    n: usize,
    steps: u32,
    precision: Precision,
) -> Result<SweepConfig> {
    let dt = 0.01;
    let t_end = steps as f64 * dt;
    let sweep_input = match model {
        Model::Forced => Input::OmegaDrive,
        _ => Input::Phi0,
    };
    let range = match model {
        Model::Forced => format!("0.5:3.5:{n}"),
        _ => format!("0.01pi:0.99pi:{n}"),
    };
    let inp = SweepInputs {
        model: Some(model),
        ranges: vec![(sweep_input, Some(range))],
        dt: Some(format!("{dt}")),
        t_end: Some(format!("{t_end}")),
        t_measure: Some(format!("{}", (t_end / 4.0).max(60.0).min(t_end))),
        precision: Some(precision),
        backend: Some(BackendChoice::Cpu),
        quiet: true,
        ..Default::default()
    };
    SweepConfig::from_inputs(&inp)
}

/// Trajectory-steps per second of one run of `engine` over `cfg`, and the seconds it took.
pub fn measure(engine: &mut Engine, cfg: &SweepConfig) -> Result<(f64, f64)> {
    let t0 = Instant::now();
    crate::sweep::run_sweep(cfg, engine, |_, obs| {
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

/// Runs every model × backend × precision and writes a Markdown table to `report`.
pub fn run_report(n: usize, steps: u32, backends: &str, report: &Path) -> Result<Vec<BenchRow>> {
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
                        eprintln!(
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
            }
            "gpu" => {
                let Some(ctx) = GpuContext::open(false)? else {
                    eprintln!("bench: no wgpu adapter, skipping gpu");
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
                    eprintln!("bench: {name} has no SHADER_F64, gpu f64 not measured");
                }
                for (p, pn, g) in engines {
                    let mut e = Engine::Gpu(Box::new(g));
                    for m in models {
                        let cfg = bench_config(m, n, steps, p)?;
                        let (rate, s) = measure(&mut e, &cfg)?;
                        eprintln!("gpu {} {pn}: {rate:.3e} trajectory-steps/s", m.name());
                        rows.push(BenchRow {
                            model: m.name(),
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
    let mut md = String::new();
    md.push_str("# Throughput (`duffsweep bench`)\n\n");
    md.push_str(&format!(
        "Command: `duffsweep bench --trajectories {n} --steps {steps} --backends {backends}`; RK4, dt = 0.01, \
         t-measure = max(t-end/4, 60); forced: Ω = 0.5…3.5, self-sustained and coupled: φ0 = 0.01π…0.99π, \
         from x0 = 1. Whole runs timed (initialisation, integration with the phase fit, readback, \
         observables; not the CSV).\n\n"
    ));
    md.push_str("| model | backend | device | precision | trajectories | steps | seconds | trajectory-steps/s |\n");
    md.push_str("|---|---|---|---|---|---|---|---|\n");
    for r in &rows {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.2} | {:.3e} |\n",
            r.model, r.backend, r.device, r.precision, r.trajectories, r.steps, r.seconds, r.rate
        ));
    }
    if let Some(d) = report.parent() {
        if !d.as_os_str().is_empty() {
            std::fs::create_dir_all(d).map_err(|e| crate::error::Error::Io {
                path: d.display().to_string(),
                source: e,
            })?;
        }
    }
    let mut f = AtomicFile::create(report)?;
    f.writer()
        .write_all(md.as_bytes())
        .map_err(|e| crate::error::Error::Io {
            path: report.display().to_string(),
            source: e,
        })?;
    f.commit()?;
    Ok(rows)
}
