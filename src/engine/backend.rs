//! Backend choice: Auto / Cpu / Gpu. Picks, falls back, and reports which ran and why.
//!
//! `auto` takes a hardware GPU adapter when wgpu sees one, else the CPU twins; a software adapter
//! (llvmpipe/lavapipe) is used only when asked for with `--backend gpu`. `--precision f64` runs
//! the f64 kernel where the adapter has SHADER_F64 and its results pass a check against the CPU
//! f64 twin ([`f64_probe`]); otherwise on the CPU, and says why.

use super::device::{cpu_info, DeviceInfo};
use crate::config::builder::bench_sweep;
use crate::config::{BackendChoice, Precision, SweepConfig};
use crate::engine::cpu::Simd;
use crate::engine::gpu::{self, GpuEnsemble};
use crate::engine::grid::{chunk_inputs, Inputs};
use crate::engine::observables::{section_points, Observables, SectionPoint};
use crate::error::{Error, Result};
use crate::kernels::ensemble::Traj;
use crate::models::Model;

/// What runs a sweep's chunks.
pub enum Engine {
    /// The kernel twins on all cores, with the lanes loop compiled for the given instructions.
    Cpu(Precision, Simd),
    Gpu(Box<GpuEnsemble>),
}

/// Chooses the engine for a sweep; the returned reason is printed on stderr by the CLI.
pub fn select(cfg: &SweepConfig) -> Result<(Engine, DeviceInfo)> {
    Simd::check_env()?;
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
    let cfg = bench_sweep(Model::Coupled, 64, 4000, Precision::F64).build()?;
    let inputs = crate::engine::grid::chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let gpu = g.run_f64(&cfg, &inputs)?;
    let cpu = crate::engine::cpu::run_chunk_states::<f64>(&cfg, &inputs);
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

/// What a chunk hands back, in row order: each trajectory's observables and, with
/// `--sections`, its recorded section crossings (empty lists without).
#[derive(Debug, Default)]
pub struct ChunkOut {
    pub obs: Vec<Observables>,
    pub sections: Vec<Vec<SectionPoint>>,
}

/// Trajectories per task of [`observe_chunk`] at least (a few microseconds each).
const OBSERVE_BLOCK: usize = 256;

/// The observables (and section crossings) of a chunk's final states, on all cores (each
/// trajectory's on its own, in order: the same values as one by one). On the GPU this is host
/// work the device may wait for; on the CPU it would leave a core idle.
pub fn observe_chunk<F: crate::kernels::real::Real>(cfg: &SweepConfig, st: &[Traj<F>]) -> ChunkOut {
    use crate::engine::observables::{lyapunov_of, observe_with, Status, CHAOS_THRESHOLD};
    use rayon::prelude::*;
    // Each trajectory's section points, converted once: for its period and for the output.
    let sections: Vec<Vec<SectionPoint>> = st
        .par_iter()
        .with_min_len(OBSERVE_BLOCK)
        .map(|t| {
            if t.sec_step.is_empty() {
                Vec::new()
            } else {
                section_points(t, cfg.dt)
            }
        })
        .collect();
    let obs = st
        .par_iter()
        .zip(&sections)
        .with_min_len(OBSERVE_BLOCK)
        .map(|(t, sec)| {
            let mut o = observe_with(t, cfg.settle_tol, Some(sec));
            if let Some(from) = cfg.lyapunov {
                let from = (from / cfg.dt).round() as u32;
                o.lyapunov = lyapunov_of(t, from, cfg.total_steps(), cfg.dt);
                // Under phase control λ is the open loop's (the force taken as given): an orbit the
                // loop holds can be unstable as a forced one (λ > 0, the same for every dt), so
                // `chaotic` is the forced model's only.
                if cfg.model == crate::models::Model::Forced
                    && o.status == Status::Irregular
                    && o.lyapunov.is_some_and(|l| l > CHAOS_THRESHOLD)
                {
                    o.status = Status::Chaotic;
                }
            }
            o
        });
    let obs = obs.collect();
    ChunkOut {
        obs,
        sections: if cfg.sections.is_some() {
            sections
        } else {
            vec![Vec::new(); st.len()]
        },
    }
}

/// Final states of a chunk, kept between the values of a ramp.
pub enum States {
    F32(Vec<Traj<f32>>),
    F64(Vec<Traj<f64>>),
}

impl States {
    /// The states of trajectories `idx` (indices into these), in that order.
    pub fn select(&self, idx: &[usize]) -> States {
        match self {
            States::F32(v) => States::F32(idx.iter().map(|&i| v[i].clone()).collect()),
            States::F64(v) => States::F64(idx.iter().map(|&i| v[i].clone()).collect()),
        }
    }

    /// The states of `parts` one after another (None when there are none); all of one precision.
    pub fn concat(parts: Vec<States>) -> Option<States> {
        let mut it = parts.into_iter();
        let mut first = it.next()?;
        for p in it {
            match (&mut first, p) {
                (States::F32(a), States::F32(b)) => a.extend(b),
                (States::F64(a), States::F64(b)) => a.extend(b),
                _ => unreachable!("one run's states share its precision"),
            }
        }
        Some(first)
    }

    /// Each trajectory's position and velocity (x, v).
    pub fn positions(&self) -> Vec<[f64; 2]> {
        match self {
            States::F32(v) => v.iter().map(|t| [t.x as f64, t.v as f64]).collect(),
            States::F64(v) => v.iter().map(|t| [t.x, t.v]).collect(),
        }
    }

    /// Each trajectory's mechanical state (x, v, x2, v2) and its force's phase atan2(sd, cd).
    pub fn mechanical(&self) -> Vec<([f64; 4], f64)> {
        fn of<F: crate::kernels::real::Real>(v: &[Traj<F>]) -> Vec<([f64; 4], f64)> {
            v.iter()
                .map(|t| {
                    let y = [t.x, t.v, t.x2, t.v2].map(|c| c.to_f64());
                    (y, t.sd.to_f64().atan2(t.cd.to_f64()))
                })
                .collect()
        }
        match self {
            States::F32(v) => of(v),
            States::F64(v) => of(v),
        }
    }

    /// One copy of trajectory `i`'s state per kick, with the kick added to (x, v, x2, v2) and
    /// everything else (the drive's phase, the estimator's state) as it was.
    pub fn kicked(&self, i: usize, kicks: &[[f64; 4]]) -> States {
        fn of<F: crate::kernels::real::Real>(t: &Traj<F>, kicks: &[[f64; 4]]) -> Vec<Traj<F>> {
            kicks
                .iter()
                .map(|d| {
                    let mut k = t.clone();
                    k.x = F::from_f64(t.x.to_f64() + d[0]);
                    k.v = F::from_f64(t.v.to_f64() + d[1]);
                    k.x2 = F::from_f64(t.x2.to_f64() + d[2]);
                    k.v2 = F::from_f64(t.v2.to_f64() + d[3]);
                    k
                })
                .collect()
        }
        match self {
            States::F32(v) => States::F32(of(&v[i], kicks)),
            States::F64(v) => States::F64(of(&v[i], kicks)),
        }
    }

    /// Number of trajectories.
    pub fn len(&self) -> usize {
        match self {
            States::F32(v) => v.len(),
            States::F64(v) => v.len(),
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The float types a ramp's states come in.
impl States {
    /// The steps the trajectories have taken (the least, where they differ).
    pub fn steps_done(&self) -> u32 {
        match self {
            States::F32(v) => v.iter().map(|t| t.steps_done).min().unwrap_or(0),
            States::F64(v) => v.iter().map(|t| t.steps_done).min().unwrap_or(0),
        }
    }

    /// The kernel state of every trajectory (its float fields, integer fields and ring, in the
    /// GPU's field order), as bytes: floats as little-endian f64 (an f32 round-trips exactly),
    /// integers as little-endian u32. Sections are not included.
    pub fn to_bytes(&self) -> Vec<u8> {
        fn put<F: crate::kernels::real::Real>(v: &[Traj<F>], out: &mut Vec<u8>) {
            for t in v {
                for x in t.floats().iter().chain(t.ring.iter()) {
                    out.extend_from_slice(&x.to_f64().to_le_bytes());
                }
                for u in t.ints() {
                    out.extend_from_slice(&u.to_le_bytes());
                }
            }
        }
        let mut out = Vec::new();
        match self {
            States::F32(v) => put(v, &mut out),
            States::F64(v) => put(v, &mut out),
        }
        out
    }

    /// The states of `inputs` from [`States::to_bytes`]'s bytes, in `precision`; None when the
    /// bytes do not hold exactly that many states.
    pub fn from_bytes(
        cfg: &SweepConfig,
        inputs: &[Inputs],
        precision: Precision,
        bytes: &[u8],
    ) -> Option<States> {
        fn get<F: crate::kernels::real::Real>(
            cfg: &SweepConfig,
            inputs: &[Inputs],
            bytes: &[u8],
        ) -> Option<Vec<Traj<F>>> {
            let f64_at = |b: &[u8], k: usize| {
                let mut w = [0u8; 8];
                w.copy_from_slice(&b[8 * k..8 * k + 8]);
                F::from_f64(f64::from_le_bytes(w))
            };
            let mut out = Vec::with_capacity(inputs.len());
            let mut at = 0usize;
            for inp in inputs {
                let mut t = super::setup::init_one::<F>(cfg, inp);
                let (nf, nr, nu) = (t.floats().len(), t.ring.len(), t.ints().len());
                let need = 8 * (nf + nr) + 4 * nu;
                let b = bytes.get(at..at + need)?;
                let floats: Vec<F> = (0..nf).map(|k| f64_at(b, k)).collect();
                for k in 0..nr {
                    t.ring[k] = f64_at(b, nf + k);
                }
                let u: Vec<u32> = b[8 * (nf + nr)..]
                    .chunks_exact(4)
                    .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect();
                t.set_floats(&floats);
                t.set_ints(&u);
                out.push(t);
                at += need;
            }
            (at == bytes.len()).then_some(out)
        }
        Some(match precision {
            Precision::F32 => States::F32(get(cfg, inputs, bytes)?),
            Precision::F64 => States::F64(get(cfg, inputs, bytes)?),
        })
    }
}

/// The observables (and sections) of final states of either precision.
pub fn observe_states(cfg: &SweepConfig, st: &States) -> ChunkOut {
    match st {
        States::F32(v) => observe_chunk(cfg, v),
        States::F64(v) => observe_chunk(cfg, v),
    }
}

trait StateFloat: crate::kernels::real::Real + bytemuck::Pod {
    fn wrap(v: Vec<Traj<Self>>) -> States;
    fn unwrap(s: &States) -> Option<&[Traj<Self>]>;
}
impl StateFloat for f32 {
    fn wrap(v: Vec<Traj<f32>>) -> States {
        States::F32(v)
    }
    fn unwrap(s: &States) -> Option<&[Traj<f32>]> {
        match s {
            States::F32(v) => Some(v),
            States::F64(_) => None,
        }
    }
}
impl StateFloat for f64 {
    fn wrap(v: Vec<Traj<f64>>) -> States {
        States::F64(v)
    }
    fn unwrap(s: &States) -> Option<&[Traj<f64>]> {
        match s {
            States::F64(v) => Some(v),
            States::F32(_) => None,
        }
    }
}

/// One value of a ramp on the GPU (`gpu` given) or the CPU lanes loop.
fn ramp_step<F: StateFloat>(
    gpu: Option<&mut Box<GpuEnsemble>>,
    simd: Simd,
    cfg: &SweepConfig,
    inputs: &[Inputs],
    prev: Option<&States>,
) -> Result<(ChunkOut, States)> {
    let p = match prev {
        None => None,
        Some(s) => Some(
            F::unwrap(s)
                .ok_or_else(|| Error::Backend("a ramp's states changed precision".into()))?,
        ),
    };
    let start = super::setup::starts(cfg, inputs, p);
    let st = match gpu {
        Some(g) => g.run_from::<F>(cfg, inputs, start)?,
        None => crate::engine::cpu::run_chunk_states_from(simd, cfg, inputs, &start),
    };
    Ok((observe_chunk(cfg, &st), F::wrap(st)))
}

/// A GPU sweep's chunks: about this many, so that host and device work overlap
/// ([`Engine::sweep_chunk_len`]).
pub const PIPELINE_CHUNKS: usize = 8;
/// None smaller than this (2¹⁷: about what fills a large GPU).
pub const PIPELINE_MIN_CHUNK: usize = 1 << 17;

/// The GPU's chunk for a sweep of `n` trajectories whose chunks may hold `whole`
/// ([`Engine::sweep_chunk_len`]).
pub fn pipeline_chunk(n: usize, whole: usize) -> usize {
    if n > 2 * PIPELINE_MIN_CHUNK {
        n.div_ceil(PIPELINE_CHUNKS)
            .max(PIPELINE_MIN_CHUNK)
            .min(whole)
    } else {
        whole
    }
}

/// Most bytes the sections of one chunk take on the host, CPU backend: with K sections a
/// trajectory holds its ring, K·(5 floats + a u32), and its points as handed to the sink,
/// K·40 bytes: 64 KiB at K = 1024 in f32, so a chunk then has at most 1,024 trajectories.
pub const SECTION_CHUNK_BYTES_CPU: usize = 64 << 20;
/// The same for the GPU backend, whose chunks must stay large enough to fill a GPU: 4,096
/// trajectories at K = 1024 in f32, 65,536 at K = 64.
pub const SECTION_CHUNK_BYTES_GPU: usize = 256 << 20;

/// Most trajectories per chunk that `budget` bytes allow with `sec_k` sections of `word`-byte
/// floats (unbounded without sections).
pub fn section_chunk_cap(budget: usize, sec_k: u32, word: usize) -> usize {
    let per = sec_k as usize * (crate::layout::SECTION_FIELDS.len() * word + 4 + 40);
    budget.checked_div(per).map_or(usize::MAX, |c| c.max(1))
}

impl Engine {
    /// One segment of a checkpointed run: `inputs` from `starts` (their states at the end of
    /// the previous segment; None: their initial states) up to step `cfg.stop_at` (or the end).
    /// Segments joined end to end give the states of the whole run, bit for bit.
    pub fn run_segment(
        &mut self,
        cfg: &SweepConfig,
        inputs: &[Inputs],
        starts: Option<States>,
    ) -> Result<States> {
        use crate::engine::cpu::{run_chunk_states_from, run_chunk_states_with};
        let wrong = || Error::Backend("a checkpoint's states are of another precision".into());
        Ok(match (self, starts) {
            (Engine::Cpu(Precision::F32, simd), None) => {
                States::F32(run_chunk_states_with(*simd, cfg, inputs))
            }
            (Engine::Cpu(Precision::F64, simd), None) => {
                States::F64(run_chunk_states_with(*simd, cfg, inputs))
            }
            (Engine::Cpu(Precision::F32, simd), Some(States::F32(v))) => {
                States::F32(run_chunk_states_from(*simd, cfg, inputs, &v))
            }
            (Engine::Cpu(Precision::F64, simd), Some(States::F64(v))) => {
                States::F64(run_chunk_states_from(*simd, cfg, inputs, &v))
            }
            (Engine::Gpu(g), st) => match (g.precision, st) {
                (Precision::F32, None) => States::F32(g.run(cfg, inputs)?),
                (Precision::F64, None) => States::F64(g.run_f64(cfg, inputs)?),
                (Precision::F32, Some(States::F32(v))) => States::F32(g.run_from(cfg, inputs, v)?),
                (Precision::F64, Some(States::F64(v))) => States::F64(g.run_from(cfg, inputs, v)?),
                _ => return Err(wrong()),
            },
            _ => return Err(wrong()),
        })
    }

    /// Trajectories per chunk (bounded by the GPU's limits and memory, or a CPU batch, and by
    /// the sections' memory).
    pub fn chunk_len(&self, cfg: &SweepConfig) -> usize {
        cfg.n_trajectories().clamp(1, self.chunk_cap(cfg))
    }

    /// Most trajectories one chunk of `cfg`'s settings may hold, whatever the sweep's size (for
    /// callers that run their own lists of starts).
    pub fn chunk_cap(&self, cfg: &SweepConfig) -> usize {
        let k = cfg.sections.map_or(0, |s| s.k);
        match self {
            Engine::Cpu(p, _) => {
                let word = if *p == Precision::F32 { 4 } else { 8 };
                (1 << 16).min(section_chunk_cap(SECTION_CHUNK_BYTES_CPU, k, word))
            }
            Engine::Gpu(g) => g.max_chunk_for(k).max(1),
        }
    }

    /// Runs one chunk of a ramp: from the previous value's final states `prev` (None for the
    /// first value), returning the observables and the final states.
    pub fn run_chunk_from(
        &mut self,
        cfg: &SweepConfig,
        inputs: &[Inputs],
        prev: Option<&States>,
    ) -> Result<(ChunkOut, States)> {
        match self {
            Engine::Cpu(Precision::F32, simd) => ramp_step::<f32>(None, *simd, cfg, inputs, prev),
            Engine::Cpu(Precision::F64, simd) => ramp_step::<f64>(None, *simd, cfg, inputs, prev),
            Engine::Gpu(g) => match g.precision {
                Precision::F32 => ramp_step::<f32>(Some(g), Simd::Base, cfg, inputs, prev),
                Precision::F64 => ramp_step::<f64>(Some(g), Simd::Base, cfg, inputs, prev),
            },
        }
    }

    /// Rows `rows` of `cfg`'s sweep in chunks of `chunk`, each chunk's inputs and output handed
    /// to `done` in row order. On the GPU the host's work on a chunk (set-up, observables, the
    /// rows) overlaps the device's on the next ([`GpuEnsemble::run_pipelined`]); on the CPU the
    /// chunks run one after another (the rows' writer has a thread of its own).
    pub fn run_chunks(
        &mut self,
        cfg: &SweepConfig,
        rows: std::ops::Range<usize>,
        chunk: usize,
        mut done: impl FnMut(Vec<Inputs>, ChunkOut) -> Result<()>,
    ) -> Result<()> {
        let chunk = chunk.max(1);
        let end = rows.end;
        let chunks = rows
            .step_by(chunk)
            .map(move |start| chunk_inputs(cfg, start, chunk.min(end - start)));
        match self {
            Engine::Gpu(g) => match g.precision {
                Precision::F32 => g.run_pipelined::<f32>(cfg, chunks, |inputs, st| {
                    let out = observe_chunk(cfg, &st);
                    done(inputs, out)
                }),
                Precision::F64 => g.run_pipelined::<f64>(cfg, chunks, |inputs, st| {
                    let out = observe_chunk(cfg, &st);
                    done(inputs, out)
                }),
            },
            _ => {
                for inputs in chunks {
                    let out = self.run_chunk(cfg, &inputs)?;
                    done(inputs, out)?;
                }
                Ok(())
            }
        }
    }

    /// Trajectories per chunk of a sweep run by [`Engine::run_chunks`]: [`Engine::chunk_len`],
    /// except that on the GPU a sweep of more than `2 · PIPELINE_MIN_CHUNK` trajectories is cut
    /// into about `PIPELINE_CHUNKS` chunks (of at least `PIPELINE_MIN_CHUNK`), so that the host's
    /// work on one overlaps the device's on another (without, one chunk of up to 2²⁰ would leave
    /// the device idle while the host sets it up and observes it).
    pub fn sweep_chunk_len(&self, cfg: &SweepConfig) -> usize {
        let whole = self.chunk_len(cfg);
        match self {
            Engine::Gpu(_) => pipeline_chunk(cfg.n_trajectories(), whole),
            _ => whole,
        }
    }

    /// Runs one chunk of trajectories and returns their observables (and sections).
    pub fn run_chunk(&mut self, cfg: &SweepConfig, inputs: &[Inputs]) -> Result<ChunkOut> {
        use crate::engine::cpu::run_chunk_states_with;
        Ok(match self {
            Engine::Cpu(Precision::F32, simd) => {
                observe_chunk(cfg, &run_chunk_states_with::<f32>(*simd, cfg, inputs))
            }
            Engine::Cpu(Precision::F64, simd) => {
                observe_chunk(cfg, &run_chunk_states_with::<f64>(*simd, cfg, inputs))
            }
            Engine::Gpu(g) => match g.precision {
                Precision::F32 => observe_chunk(cfg, &g.run(cfg, inputs)?),
                Precision::F64 => observe_chunk(cfg, &g.run_f64(cfg, inputs)?),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_gpu_sweep_is_cut_into_chunks_that_overlap() {
        // Small sweeps keep one chunk; from 2·2¹⁷ on, about eight of at least 2¹⁷; never more
        // than the device's chunk.
        assert_eq!(pipeline_chunk(1000, 1 << 20), 1 << 20);
        assert_eq!(pipeline_chunk(2 * PIPELINE_MIN_CHUNK, 1 << 20), 1 << 20);
        assert_eq!(pipeline_chunk(1_000_000, 1 << 20), PIPELINE_MIN_CHUNK);
        assert_eq!(pipeline_chunk(8_000_000, 1 << 20), 1_000_000);
        assert_eq!(pipeline_chunk(80_000_000, 1 << 20), 1 << 20);
        assert_eq!(pipeline_chunk(1_000_000, 4096), 4096);
        let n: usize = 8_000_000;
        assert!(n.div_ceil(pipeline_chunk(n, 1 << 20)) == PIPELINE_CHUNKS);
    }
}
