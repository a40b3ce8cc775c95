//! Backend choice: Auto / Cpu / Gpu. Picks, falls back, and reports which ran and why.
//!
//! `auto` takes a hardware GPU adapter when wgpu sees one, else the CPU twins; a software adapter
//! (llvmpipe/lavapipe) is used only when asked for with `--backend gpu`. The GPU runs f32 only;
//! `--precision f64` runs on the CPU and says so.

use crate::config::{BackendChoice, Precision, SweepConfig};
use crate::cpu::Simd;
use crate::error::{Error, Result};
use crate::gpu::{self, GpuEnsemble};
use crate::observables::{observe, Observables};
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
                return Ok((
                    Engine::Cpu(Precision::F64, Simd::detect()),
                    cpu_info(format!(
                        "--precision f64 runs on the CPU: the GPU kernels are f32 (adapter {} not used)",
                        ctx.info.name
                    )),
                ));
            }
            let info = ctx.device_info("--backend gpu");
            Ok((Engine::Gpu(Box::new(GpuEnsemble::new(ctx)?)), info))
        }
        BackendChoice::Auto => {
            if cfg.precision == Precision::F64 {
                return Ok((
                    Engine::Cpu(Precision::F64, Simd::detect()),
                    cpu_info(
                        "auto: --precision f64 runs on the CPU (the GPU kernels are f32)".into(),
                    ),
                ));
            }
            match gpu::GpuContext::open(true) {
                Ok(Some(ctx)) => {
                    let info = ctx.device_info("auto: a hardware GPU adapter was found");
                    Ok((Engine::Gpu(Box::new(GpuEnsemble::new(ctx)?)), info))
                }
                Ok(None) => Ok((
                    Engine::Cpu(cfg.precision, Simd::detect()),
                    cpu_info(
                        "auto: no hardware GPU adapter (software adapters need --backend gpu)"
                            .into(),
                    ),
                )),
                Err(e) => Ok((
                    Engine::Cpu(cfg.precision, Simd::detect()),
                    cpu_info(format!("auto: the GPU could not be opened ({e})")),
                )),
            }
        }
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
            Engine::Gpu(g) => {
                let trajs = g.run(cfg, inputs)?;
                Ok(trajs.iter().map(|t| observe(t, cfg.settle_tol)).collect())
            }
        }
    }
}
