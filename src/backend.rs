//! Backend choice: Auto / Cpu / Gpu. Picks, falls back, and reports which ran and why.
//!
//! `auto` takes a hardware GPU adapter when wgpu sees one, else the CPU twins; a software adapter
//! (llvmpipe/lavapipe) is used only when asked for with `--backend gpu`. `--precision f64` runs
//! the f64 kernel where the adapter has SHADER_F64 and its results pass a check against the CPU
//! f64 twin ([`f64_probe`]); otherwise on the CPU, and says why.

use crate::config::{BackendChoice, Precision, SweepConfig};
use crate::cpu::Simd;
use crate::error::{Error, Result};
use crate::gpu::{self, GpuEnsemble};
use crate::observables::Observables;
use crate::output::meta::DeviceInfo;
use crate::sweep::grid::Inputs;

/// What runs a sweep's chunks.
pub enum Engine {
    /// The kernel twins on all cores, with the lanes loop compiled for the given instructions.
    Cpu(Precision, Simd),
    Gpu(Box<GpuEnsemble>),
}

fn cpu_info(reason: String) -> DeviceInfo {
    DeviceInfo {
        backend: "cpu".into(),
        name: cpu_name(),
        api: format!(
            "rayon ({} threads), {}",
            rayon::current_num_threads(),
            Simd::detect().name()
        ),
        driver: String::new(),
        device_type: "Cpu".into(),
        reason,
    }
}

/// The CPU's model name, from /proc/cpuinfo where there is one.
pub fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// The CPU as reports name it: model, threads and the vector instructions of the lanes loop.
pub fn cpu_description(simd: Simd) -> String {
    format!(
        "{} ({} threads, {})",
        cpu_name(),
        rayon::current_num_threads(),
        simd.name()
    )
}

/// Chooses the engine for a sweep; the returned reason is printed on stderr by the CLI.
pub fn select(cfg: &SweepConfig) -> Result<(Engine, DeviceInfo)> {
    match cfg.backend {
        BackendChoice::Cpu => Ok((
            Engine::Cpu(cfg.precision, Simd::detect()),
            cpu_info("--backend cpu".into()),
        )),
        BackendChoice::Gpu => {
            let ctx = gpu::GpuContext::open(false)?.ok_or_else(|| {
                Error::Backend(
                    "--backend gpu: no wgpu adapter was found (install a Vulkan driver, e.g. \
                     mesa-vulkan-drivers for the software device lavapipe, or use --backend cpu)"
                        .into(),
                )
            })?;
            if cfg.precision == Precision::F64 {
                return gpu_f64_or_cpu(ctx, "--backend gpu");
            }
            let info = ctx.device_info("--backend gpu");
            Ok((Engine::Gpu(Box::new(GpuEnsemble::new(ctx)?)), info))
        }
        BackendChoice::Auto => match gpu::GpuContext::open(true) {
            Ok(Some(ctx)) if cfg.precision == Precision::F64 => gpu_f64_or_cpu(ctx, "auto"),
            Ok(Some(ctx)) => {
                let info = ctx.device_info("auto: a hardware GPU adapter was found");
                Ok((Engine::Gpu(Box::new(GpuEnsemble::new(ctx)?)), info))
            }
            Ok(None) => Ok((
                Engine::Cpu(cfg.precision, Simd::detect()),
                cpu_info(
                    "auto: no hardware GPU adapter (software adapters need --backend gpu)".into(),
                ),
            )),
            Err(e) => Ok((
                Engine::Cpu(cfg.precision, Simd::detect()),
                cpu_info(format!("auto: the GPU could not be opened ({e})")),
            )),
        },
    }
}

/// Largest deviation allowed between the f64 kernel and the CPU f64 twin in [`f64_probe`],
/// relative to 1 + |value|. Seen: lavapipe 0 to a few 1e-15.
pub const F64_PROBE_TOL: f64 = 1e-10;

/// The f64 kernel on this adapter against the CPU f64 twin: 64 coupled trajectories (every term
/// of the equations, the phase fit and the phase control) over 4000 RK4 steps. Returns the
/// largest deviation of any float of the final states, relative to 1 + |value|.
pub fn f64_probe(g: &mut GpuEnsemble) -> Result<f64> {
    let cfg = crate::bench::bench_config(crate::models::Model::Coupled, 64, 4000, Precision::F64)?;
    let inputs = crate::sweep::grid::chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let gpu = g.run_f64(&cfg, &inputs)?;
    let cpu = crate::cpu::run_chunk_states::<f64>(&cfg, &inputs);
    let mut worst = 0.0f64;
    for (a, b) in gpu.iter().zip(&cpu) {
        for (x, y) in a.floats().iter().zip(b.floats()) {
            let d = (x - y).abs() / (1.0 + y.abs());
            // NaN counts as the worst deviation.
            worst = if d.is_nan() {
                f64::INFINITY
            } else {
                worst.max(d)
            };
        }
        if a.ints() != b.ints() {
            worst = f64::INFINITY;
        }
    }
    Ok(worst)
}

/// `--precision f64` with a GPU context: the f64 kernel where the adapter has SHADER_F64 and
/// passes [`f64_probe`], else the CPU f64 twins, with the reason.
fn gpu_f64_or_cpu(ctx: gpu::GpuContext, why: &str) -> Result<(Engine, DeviceInfo)> {
    let name = ctx.info.name.clone();
    if !ctx.f64_enabled {
        return Ok((
            Engine::Cpu(Precision::F64, Simd::detect()),
            cpu_info(format!(
                "{why}: --precision f64 runs on the CPU: adapter {name} has no SHADER_F64"
            )),
        ));
    }
    let mut g = GpuEnsemble::with_precision(ctx, Precision::F64)?;
    match f64_probe(&mut g) {
        Ok(dev) if dev <= F64_PROBE_TOL => {
            let info = g.ctx.device_info(&format!(
                "{why}: f64 kernel (SHADER_F64; checked against the CPU f64 twin: largest \
                 deviation {dev:.1e})"
            ));
            Ok((Engine::Gpu(Box::new(g)), info))
        }
        Ok(dev) => Ok((
            Engine::Cpu(Precision::F64, Simd::detect()),
            cpu_info(format!(
                "{why}: --precision f64 runs on the CPU: the f64 kernel on {name} deviates from \
                 the CPU f64 twin by {dev:.1e} (allowed {F64_PROBE_TOL:e})"
            )),
        )),
        Err(e) => Ok((
            Engine::Cpu(Precision::F64, Simd::detect()),
            cpu_info(format!(
                "{why}: --precision f64 runs on the CPU: the f64 kernel failed on {name} ({e})"
            )),
        )),
    }
}

impl Engine {
    /// Trajectories per chunk (bounded by the GPU's limits and memory, or a CPU batch).
    pub fn chunk_len(&self, cfg: &SweepConfig) -> usize {
        let n = cfg.n_trajectories();
        match self {
            Engine::Cpu(..) => n.clamp(1, 1 << 16),
            Engine::Gpu(g) => g.max_chunk().min(n).max(1),
        }
    }

    /// Runs one chunk of trajectories and returns their observables.
    pub fn run_chunk(&mut self, cfg: &SweepConfig, inputs: &[Inputs]) -> Result<Vec<Observables>> {
        match self {
            Engine::Cpu(Precision::F32, simd) => {
                Ok(crate::cpu::run_chunk_with::<f32>(*simd, cfg, inputs))
            }
            Engine::Cpu(Precision::F64, simd) => {
                Ok(crate::cpu::run_chunk_with::<f64>(*simd, cfg, inputs))
            }
            Engine::Gpu(g) => g.run_observe(cfg, inputs),
        }
    }
}
