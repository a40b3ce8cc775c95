//! The ensemble kernel on the GPU: pipeline (created once, inside an error scope), SoA buffers,
//! bind group and staging buffer created once per run and reused by every chunk, many short
//! dispatches with the state kept on the GPU between them, and readback through the staging
//! buffer. A chunk runs in named steps: pack, upload, dispatch, read back, unpack; a sweep's
//! chunks run through `run_pipelined`, whose thread drives the device while the host prepares
//! the next chunk and finishes the last.
//!
//! Dispatch length adapts: each dispatch's wall time is measured and the next one's step count
//! is scaled towards `TARGET_DISPATCH_S` on a hardware GPU, so no dispatch comes near a driver
//! watchdog (~2 s), or towards `TARGET_DISPATCH_SOFTWARE_S` on a software adapter (lavapipe,
//! llvmpipe), which runs on the CPU's threads with no watchdog but costs 0.2 to 0.5 µs per
//! trajectory per dispatch (loading and storing the state), so short dispatches there would
//! spend most of their time on that.

use super::GpuContext;
use crate::config::{Precision, SweepConfig};
use crate::engine::grid::Inputs;
use crate::engine::observables::{observe, Observables};
use crate::engine::setup::{init_one, sim_for};
use crate::error::{Error, Result};
use crate::kernels::ensemble::{Sim, Traj};
use crate::kernels::real::{Real, Width};
use crate::layout::*;
use crate::shaders;
use rayon::prelude::*;
use std::time::Instant;

/// Wall time aimed at per dispatch on a hardware GPU.
pub const TARGET_DISPATCH_S: f64 = 0.15;
/// Wall time aimed at per dispatch on a software adapter (no watchdog there; see the module
/// doc). Measured on lavapipe, forced f32 with the fit on: 262,144 trajectories × 6000 steps
/// 89 s at 0.15 s per dispatch, 20 s at 1 s; 65,536 trajectories × 20,000 steps 7.3–8.2 s and
/// 6.2–6.9 s.
pub const TARGET_DISPATCH_SOFTWARE_S: f64 = 1.0;
/// Most trajectories per chunk (bounds GPU memory at 2²⁰ × `layout::BYTES_PER_TRAJ`, 870 MB in
/// f32, or `BYTES_PER_TRAJ_F64`, 1.7 GB in f64).
pub const MAX_CHUNK: usize = 1 << 20;
/// Most steps per dispatch. lavapipe was seen to end a dispatch early, silently, after about
/// 32,000 steps of one invocation; every run also checks `steps_done` on readback.
pub const MAX_STEPS_PER_DISPATCH: u32 = 4096;

pub struct GpuEnsemble {
    pub ctx: GpuContext,
    /// The float type the kernel was compiled for.
    pub precision: Precision,
    pipeline: wgpu::ComputePipeline,
    pipeline_integrate: wgpu::ComputePipeline,
    bind_layout: wgpu::BindGroupLayout,
    /// Dispatches issued by the last `run` (for tests and benchmarks).
    pub last_dispatches: usize,
    /// The run's buffers and bind group, made for the first chunk and reused (grown when a
    /// larger chunk comes).
    bufs: Option<Buffers>,
}

fn gpu_err(context: &str, e: impl std::fmt::Display) -> Error {
    Error::Gpu {
        context: context.to_string(),
        message: e.to_string(),
    }
}

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// The bind group layout entries the ensemble kernel is declared with (checked by the naga test).
pub fn ensemble_bindings() -> Vec<(u32, &'static str, bool)> {
    vec![
        (BIND_SIM, "uniform", true),
        (BIND_PARAMS, "storage", true),
        (BIND_STATE_F, "storage", false),
        (BIND_STATE_U, "storage", false),
        (BIND_RINGS, "storage", false),
        (BIND_SECTIONS, "storage", false),
        (BIND_SECTION_STEPS, "storage", false),
    ]
}

impl GpuEnsemble {
    /// Compiles the f32 kernel on this device; a shader or validation error names the kernel.
    pub fn new(ctx: GpuContext) -> Result<GpuEnsemble> {
        GpuEnsemble::with_precision(ctx, Precision::F32)
    }

    /// Compiles the kernel in `precision` on this device. f64 needs an adapter with
    /// SHADER_F64 (`GpuContext::open` requests it where there is one).
    pub fn with_precision(ctx: GpuContext, precision: Precision) -> Result<GpuEnsemble> {
        if precision == Precision::F64 && !ctx.f64_enabled {
            return Err(gpu_err(
                "creating the f64 ensemble kernel",
                format!("{} has no SHADER_F64", ctx.info.name),
            ));
        }
        let device = &ctx.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let label = match precision {
            Precision::F32 => "ensemble.wgsl (f32)",
            Precision::F64 => "ensemble.wgsl (f64)",
        };
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(shaders::ensemble_source(precision).into()),
        });
        let mut entries = vec![wgpu::BindGroupLayoutEntry {
            binding: BIND_SIM,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }];
        entries.push(storage_entry(BIND_PARAMS, true));
        entries.push(storage_entry(BIND_STATE_F, false));
        entries.push(storage_entry(BIND_STATE_U, false));
        entries.push(storage_entry(BIND_RINGS, false));
        entries.push(storage_entry(BIND_SECTIONS, false));
        entries.push(storage_entry(BIND_SECTION_STEPS, false));
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ensemble bindings"),
            entries: &entries,
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ensemble layout"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        let make = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let pipeline = make(shaders::ENSEMBLE_ENTRY);
        let pipeline_integrate = make(shaders::ENSEMBLE_INTEGRATE_ENTRY);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(gpu_err(
                &format!("creating the ensemble kernel ({label})"),
                e,
            ));
        }
        Ok(GpuEnsemble {
            ctx,
            precision,
            pipeline,
            pipeline_integrate,
            bind_layout,
            last_dispatches: 0,
            bufs: None,
        })
    }

    /// Most trajectories per chunk without sections ([`GpuEnsemble::max_chunk_for`]).
    pub fn max_chunk(&self) -> usize {
        self.max_chunk_for(0)
    }

    /// Most trajectories per chunk with `sec_k` sections: the largest binding (the ring buffer,
    /// or the sections) must fit `max_storage_buffer_binding_size` and `max_buffer_size`, and
    /// the sections at most `backend::SECTION_CHUNK_BYTES_GPU` in all.
    pub fn max_chunk_for(&self, sec_k: u32) -> usize {
        let lim = self
            .ctx
            .limits
            .max_storage_buffer_binding_size
            .min(self.ctx.limits.max_buffer_size);
        let word = match self.precision {
            Precision::F32 => 4,
            Precision::F64 => 8,
        };
        let per = (word * RING_LEN.max(SECTION_FIELDS.len() * sec_k as usize)) as u64;
        ((lim / per) as usize)
            .min(MAX_CHUNK)
            .min(crate::engine::backend::section_chunk_cap(
                crate::engine::backend::SECTION_CHUNK_BYTES_GPU,
                sec_k,
                word,
            ))
            .max(WORKGROUP_SIZE as usize)
    }

    /// Workgroup grid for `n` trajectories within `max_compute_workgroups_per_dimension`.
    pub fn grid(&self, n: usize) -> (u32, u32) {
        let wg = (n as u64).div_ceil(WORKGROUP_SIZE as u64).max(1);
        let maxd = self.ctx.limits.max_compute_workgroups_per_dimension.max(1) as u64;
        let x = wg.min(maxd);
        let y = wg.div_ceil(x);
        (x as u32, y as u32)
    }

    /// Integrates `inputs` over the whole run with the f32 kernel and returns their final states.
    pub fn run(&mut self, cfg: &SweepConfig, inputs: &[Inputs]) -> Result<Vec<Traj<f32>>> {
        self.run_as::<f32>(cfg, inputs, None)
    }

    /// The same with the f64 kernel.
    pub fn run_f64(&mut self, cfg: &SweepConfig, inputs: &[Inputs]) -> Result<Vec<Traj<f64>>> {
        self.run_as::<f64>(cfg, inputs, None)
    }

    /// Integrates `inputs` from the given start states (`starts[i]` for `inputs[i]`, a ramp's
    /// continuation) in the kernel's precision; `F` must be that precision.
    pub fn run_from<F: Real + bytemuck::Pod>(
        &mut self,
        cfg: &SweepConfig,
        inputs: &[Inputs],
        starts: Vec<Traj<F>>,
    ) -> Result<Vec<Traj<F>>> {
        self.run_as::<F>(cfg, inputs, Some(starts))
    }

    /// Integrates `inputs` in the kernel's precision and returns their observables.
    pub fn run_observe(
        &mut self,
        cfg: &SweepConfig,
        inputs: &[Inputs],
    ) -> Result<Vec<Observables>> {
        let tol = cfg.settle_tol;
        Ok(match self.precision {
            Precision::F32 => self
                .run(cfg, inputs)?
                .iter()
                .map(|t| observe(t, tol))
                .collect(),
            Precision::F64 => self
                .run_f64(cfg, inputs)?
                .iter()
                .map(|t| observe(t, tol))
                .collect(),
        })
    }

    /// One chunk, in named steps: the host's set-up ([`prepare`]: start states, packed), the
    /// device's work ([`GpuEnsemble::integrate`]: upload, dispatches, readback) and the host's
    /// again ([`finish`]: unpack, check).
    fn run_as<F: Real + bytemuck::Pod>(
        &mut self,
        cfg: &SweepConfig,
        inputs: &[Inputs],
        starts: Option<Vec<Traj<F>>>,
    ) -> Result<Vec<Traj<F>>> {
        let (trajs, job) = prepare(cfg, inputs, starts)?;
        let total = job.total;
        let back = self.integrate(job)?;
        finish(trajs, &back, total)
    }

    /// Runs chunk after chunk, handing each one's inputs and final states to `done` in the
    /// order of `chunks`, with the host's work overlapped with the device's: a thread of its own
    /// drives the device (upload, dispatches, readback) while this one prepares the next chunk
    /// and finishes the last one (unpacks it and runs `done`: observables, rows). One chunk is
    /// integrated while the next waits ready, so the device waits for the host only when the
    /// host's work on a chunk takes longer than the device's. The same states, bit for bit, as
    /// [`GpuEnsemble::run`] on each chunk (tested). At most four chunks are held at once (the
    /// one being finished, the one integrated, the one waiting and its packed copy). The first
    /// error ends the run: the device thread stops after its current chunk.
    pub fn run_pipelined<F: Real + bytemuck::Pod + Send>(
        &mut self,
        cfg: &SweepConfig,
        chunks: impl IntoIterator<Item = Vec<Inputs>>,
        mut done: impl FnMut(Vec<Inputs>, Vec<Traj<F>>) -> Result<()>,
    ) -> Result<()> {
        let mut chunks = chunks.into_iter();
        let gpu = &mut *self;
        std::thread::scope(|scope| {
            let (job_tx, job_rx) = std::sync::mpsc::sync_channel::<GpuJob<F>>(1);
            let (back_tx, back_rx) = std::sync::mpsc::sync_channel::<Result<Packed<F>>>(1);
            scope.spawn(move || {
                for job in job_rx {
                    let back = gpu.integrate(job);
                    let failed = back.is_err();
                    if back_tx.send(back).is_err() || failed {
                        break;
                    }
                }
            });
            let stopped = || gpu_err("the device thread", "it stopped before its chunk was done");
            let mut send = |inputs: Vec<Inputs>| -> Result<(Vec<Inputs>, Vec<Traj<F>>, u32)> {
                let (trajs, job) = prepare::<F>(cfg, &inputs, None)?;
                let total = job.total;
                job_tx.send(job).map_err(|_| stopped())?;
                Ok((inputs, trajs, total))
            };
            let mut next = chunks.next().map(&mut send).transpose()?;
            while let Some((inputs, trajs, total)) = next.take() {
                // The chunk after this one waits ready while this one is integrated.
                next = chunks.next().map(&mut send).transpose()?;
                let back = back_rx.recv().map_err(|_| stopped())??;
                let trajs = finish(trajs, &back, total)?;
                drop(back);
                done(inputs, trajs)?;
            }
            Ok(())
        })
    }

    /// The device's part of a chunk: check it, upload it into the run's buffers (created once,
    /// grown for a larger chunk), dispatch until its last step and read it back through the
    /// staging buffer.
    fn integrate<F: Real + bytemuck::Pod>(&mut self, job: GpuJob<F>) -> Result<Packed<F>> {
        let n = job.packed.n;
        self.check_chunk::<F>(n, job.sim.sec_k)?;
        // The packed copy is dropped once wgpu holds the upload.
        self.upload(&job.packed, job.sim.sec_k)?;
        drop(job.packed);
        self.dispatch(&job.sim, n, job.plain_until, job.from, job.total)?;
        self.read_back::<F>(n, job.sim.sec_k)
    }

    /// A chunk must be in the kernel's precision and within [`GpuEnsemble::max_chunk`].
    fn check_chunk<F: Real>(&self, n: usize, sec_k: u32) -> Result<()> {
        let want = match F::WIDTH {
            Width::F32 => Precision::F32,
            Width::F64 => Precision::F64,
        };
        if want != self.precision {
            return Err(gpu_err(
                "run",
                format!(
                    "the kernel is {:?}, the run asked for {}",
                    self.precision,
                    F::NAME
                ),
            ));
        }
        if n > self.max_chunk_for(sec_k) {
            return Err(gpu_err(
                "run",
                format!("chunk of {n} exceeds {}", self.max_chunk_for(sec_k)),
            ));
        }
        Ok(())
    }

    /// The run's buffers for a chunk of `n`: those of the previous chunk when they are large
    /// enough, else new ones of capacity `n` (the kernel's strides are `n_traj`, so a chunk may
    /// use the front of larger buffers).
    fn buffers_for<F: Real>(&mut self, n: usize, sec_k: u32) -> Result<&Buffers> {
        if self
            .bufs
            .as_ref()
            .is_none_or(|b| b.cap < n || b.sec_k != sec_k)
        {
            self.bufs = None;
            let b = Buffers::new(
                &self.ctx.device,
                &self.bind_layout,
                self.precision,
                n,
                std::mem::size_of::<F>(),
                sec_k,
            )?;
            self.bufs = Some(b);
        }
        Ok(self.bufs.as_ref().expect("buffers were just made"))
    }

    /// Writes a packed chunk into the front of the run's buffers (the sections are written by
    /// the kernel before they are read: none are uploaded).
    fn upload<F: Real + bytemuck::Pod>(&mut self, p: &Packed<F>, sec_k: u32) -> Result<()> {
        let n = p.n;
        let queue = self.ctx.queue.clone();
        let b = self.buffers_for::<F>(n, sec_k)?;
        queue.write_buffer(&b.params, 0, bytemuck::cast_slice(&p.params));
        queue.write_buffer(&b.state_f, 0, bytemuck::cast_slice(&p.state_f));
        queue.write_buffer(&b.state_u, 0, bytemuck::cast_slice(&p.state_u));
        queue.write_buffer(&b.rings, 0, bytemuck::cast_slice(&p.rings));
        Ok(())
    }

    /// Runs the `n` uploaded trajectories from step `from` to step `to` (of the run's
    /// `sim.total_steps`) in many short dispatches, each aimed at the target wall time (module
    /// doc); before `fit_from` the integration-only entry point.
    fn dispatch<F: Real>(
        &mut self,
        sim: &Sim<F>,
        n: usize,
        fit_from: u32,
        from: u32,
        to: u32,
    ) -> Result<()> {
        let (gx, gy) = self.grid(n);
        let total = to;
        // First dispatch: about 2^21 trajectory-steps, then adapt to the measured time.
        let mut steps_per =
            ((1u64 << 20) / n as u64).clamp(1, MAX_STEPS_PER_DISPATCH as u64) as u32;
        let target_s = if self.ctx.info.hardware {
            TARGET_DISPATCH_S
        } else {
            TARGET_DISPATCH_SOFTWARE_S
        };
        let device = &self.ctx.device;
        let queue = &self.ctx.queue;
        let b = self.bufs.as_ref().expect("upload made the buffers");
        let mut step0 = from;
        let mut dispatches = 0;
        while step0 < total {
            let integrate_only = step0 < fit_from;
            let end = if integrate_only {
                fit_from.min(total)
            } else {
                total
            };
            let steps = steps_per.min(end - step0);
            let sp = SimParamsF64 {
                n_traj: n as u32,
                model: sim.model,
                method: sim.method,
                steps,
                step0,
                measure_step: sim.measure_step,
                total_steps: sim.total_steps,
                _pad0: 0,
                sec_k: sim.sec_k,
                sec_from: sim.sec_from,
                lyap: sim.lyap,
                lyap_from: sim.lyap_from,
                dt: sim.dt.to_f64(),
                omega_lo: sim.omega_lo.to_f64(),
                omega_hi: sim.omega_hi.to_f64(),
                diverge_bound: sim.diverge_bound.to_f64(),
                sec_c: sim.sec_c.to_f64(),
                sec_s: sim.sec_s.to_f64(),
                _pad3: 0.0,
                _pad4: 0.0,
            };
            match self.precision {
                // The f32 values round-trip through f64 exactly.
                Precision::F32 => {
                    let s32 = SimParams {
                        n_traj: sp.n_traj,
                        model: sp.model,
                        method: sp.method,
                        steps: sp.steps,
                        step0: sp.step0,
                        measure_step: sp.measure_step,
                        total_steps: sp.total_steps,
                        _pad0: 0,
                        sec_k: sp.sec_k,
                        sec_from: sp.sec_from,
                        lyap: sp.lyap,
                        lyap_from: sp.lyap_from,
                        dt: sp.dt as f32,
                        omega_lo: sp.omega_lo as f32,
                        omega_hi: sp.omega_hi as f32,
                        diverge_bound: sp.diverge_bound as f32,
                        sec_c: sp.sec_c as f32,
                        sec_s: sp.sec_s as f32,
                        _pad3: 0.0,
                        _pad4: 0.0,
                    };
                    queue.write_buffer(&b.sim, 0, bytemuck::bytes_of(&s32))
                }
                Precision::F64 => queue.write_buffer(&b.sim, 0, bytemuck::bytes_of(&sp)),
            }
            let t0 = Instant::now();
            let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("steps"),
            });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("ensemble"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(if integrate_only {
                    &self.pipeline_integrate
                } else {
                    &self.pipeline
                });
                pass.set_bind_group(0, &b.bind, &[]);
                pass.dispatch_workgroups(gx, gy, 1);
            }
            queue.submit([enc.finish()]);
            device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| gpu_err("waiting for a dispatch", e))?;
            let el = t0.elapsed().as_secs_f64().max(1e-4);
            dispatches += 1;
            step0 += steps;
            let scale = (target_s / el).clamp(0.25, 4.0);
            steps_per = ((steps as f64 * scale) as u32).clamp(1, MAX_STEPS_PER_DISPATCH);
        }
        self.last_dispatches = dispatches;
        Ok(())
    }

    /// Reads back the front `n` trajectories' state, integer state, rings and (`sec_k` > 0)
    /// sections, one after another through the one staging buffer (sized for the largest).
    fn read_back<F: Real + bytemuck::Pod>(&self, n: usize, sec_k: u32) -> Result<Packed<F>> {
        let b = self.bufs.as_ref().expect("upload made the buffers");
        let k = sec_k as usize;
        let (sections, section_steps) = if k > 0 {
            (
                self.read_one::<F>(&b.sections, SECTION_FIELDS.len() * k * n)?,
                self.read_one::<u32>(&b.section_steps, k * n)?,
            )
        } else {
            (Vec::new(), Vec::new())
        };
        Ok(Packed {
            n,
            params: Vec::new(),
            state_f: self.read_one::<F>(&b.state_f, STATE_F_FIELDS.len() * n)?,
            state_u: self.read_one::<u32>(&b.state_u, STATE_U_FIELDS.len() * n)?,
            rings: self.read_one::<F>(&b.rings, RING_LEN * n)?,
            sections,
            section_steps,
        })
    }

    /// Copies the first `len` values of a storage buffer into the staging buffer, maps it and
    /// returns them: map, poll, copy out, drop the view, unmap.
    fn read_one<T: bytemuck::Pod>(&self, src: &wgpu::Buffer, len: usize) -> Result<Vec<T>> {
        let device = &self.ctx.device;
        let staging = &self.bufs.as_ref().expect("upload made the buffers").staging;
        let size = (len * std::mem::size_of::<T>()) as u64;
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
        enc.copy_buffer_to_buffer(src, 0, staging, 0, size);
        self.ctx.queue.submit([enc.finish()]);
        let slice = staging.slice(..size);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| gpu_err("waiting for readback", e))?;
        rx.recv()
            .map_err(|e| gpu_err("readback", e))?
            .map_err(|e| gpu_err("mapping the staging buffer", e))?;
        let out = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| gpu_err("mapped range", e))?;
            match bytemuck::try_cast_slice::<u8, T>(&view) {
                Ok(v) => v.to_vec(),
                Err(_) => bytemuck::pod_collect_to_vec::<u8, T>(&view),
            }
        };
        staging.unmap();
        Ok(out)
    }
}

/// A chunk made ready for the device by the host: its parameters and start states packed, and
/// the steps to run.
struct GpuJob<F> {
    sim: Sim<F>,
    packed: Packed<F>,
    /// Dispatches before this step run the integration-only entry point.
    plain_until: u32,
    from: u32,
    total: u32,
}

/// The host's set-up of a chunk: its start states (`starts`, a ramp's continuation, or fresh
/// ones) and their packed copy.
fn prepare<F: Real>(
    cfg: &SweepConfig,
    inputs: &[Inputs],
    starts: Option<Vec<Traj<F>>>,
) -> Result<(Vec<Traj<F>>, GpuJob<F>)> {
    let n = inputs.len();
    let sim = sim_for::<F>(cfg);
    let trajs: Vec<Traj<F>> = match starts {
        Some(s) if s.len() == n => s,
        Some(s) => {
            return Err(gpu_err(
                "run",
                format!("{} start states for {n} trajectories", s.len()),
            ))
        }
        None => inputs
            .par_iter()
            .map(|inp| init_one::<F>(cfg, inp))
            .collect(),
    };
    let packed = pack(inputs, &trajs);
    // Until every trajectory's fit starts (and sections are recorded), dispatches run the
    // integration-only entry point; not at all with a tangent, which `main` renormalises.
    let fit_from = trajs.iter().map(|t| t.fit_from).min().unwrap_or(0);
    let plain_until = if sim.lyap != 0 {
        0
    } else {
        fit_from.min(sim.sec_from)
    };
    // From where the starts are (0, or a segment's end) to the end or `cfg.stop_at`.
    let from = trajs.iter().map(|t| t.steps_done).min().unwrap_or(0);
    let total = cfg
        .stop_at
        .unwrap_or(sim.total_steps)
        .min(sim.total_steps)
        .max(from);
    Ok((
        trajs,
        GpuJob {
            sim,
            packed,
            plain_until,
            from,
            total,
        },
    ))
}

/// The host's end of a chunk: the read-back states unpacked into its trajectories, each of
/// which must have reached step `total`.
fn finish<F: Real>(mut trajs: Vec<Traj<F>>, back: &Packed<F>, total: u32) -> Result<Vec<Traj<F>>> {
    unpack(&mut trajs, back);
    if let Some(t) = trajs.iter().find(|t| t.steps_done != total) {
        return Err(gpu_err(
            "the ensemble kernel",
            format!(
                "a trajectory took {} of {} steps: the device cut a dispatch short",
                t.steps_done, total
            ),
        ));
    }
    Ok(trajs)
}

/// A chunk in the kernel's structure-of-arrays layout: field `k` of trajectory `i` at
/// `k · n + i`.
struct Packed<F> {
    n: usize,
    params: Vec<F>,
    state_f: Vec<F>,
    state_u: Vec<u32>,
    rings: Vec<F>,
    /// Read back only: the section ring (entry j's field f of trajectory i at (f·K + j)·n + i)
    /// and its step indices (j·n + i).
    sections: Vec<F>,
    section_steps: Vec<u32>,
}

/// Packs the parameters and start states of a chunk. The first `PARAM_FIELDS.len()` inputs are
/// the parameters, in the same order (tested).
fn pack<F: Real>(inputs: &[Inputs], trajs: &[Traj<F>]) -> Packed<F> {
    let n = inputs.len();
    let zero = F::from_f64(0.0);
    let mut params = vec![zero; PARAM_FIELDS.len() * n];
    let nf = STATE_F_FIELDS.len();
    let nu = STATE_U_FIELDS.len();
    let mut state_f = vec![zero; nf * n];
    let mut state_u = vec![0u32; nu * n];
    let mut rings = vec![zero; RING_LEN * n];
    let b = PACK_BLOCK;
    let blocks = soa_blocks(&mut params, n, b)
        .into_iter()
        .zip(soa_blocks(&mut state_f, n, b))
        .zip(soa_blocks(&mut state_u, n, b))
        .zip(soa_blocks(&mut rings, n, b))
        .collect::<Vec<_>>();
    blocks
        .into_par_iter()
        .zip(inputs.par_chunks(b).zip(trajs.par_chunks(b)))
        .for_each(|((((mut pc, mut fc), mut uc), mut rc), (inp, ts))| {
            for (i, (inp, t)) in inp.iter().zip(ts).enumerate() {
                for (k, c) in pc.iter_mut().enumerate() {
                    c[i] = F::from_f64(inp[k]);
                }
                for (c, v) in fc.iter_mut().zip(t.floats()) {
                    c[i] = v;
                }
                for (c, v) in uc.iter_mut().zip(t.ints()) {
                    c[i] = v;
                }
                for (c, v) in rc.iter_mut().zip(&t.ring) {
                    c[i] = *v;
                }
            }
        });
    Packed {
        n,
        params,
        state_f,
        state_u,
        rings,
        sections: Vec::new(),
        section_steps: Vec::new(),
    }
}

/// Trajectories per task of `pack` and `unpack`: their fields' columns stay in the cache
/// while a task runs through its block.
const PACK_BLOCK: usize = 1024;

/// A structure-of-arrays buffer (field k of trajectory i at k·n + i) cut into blocks of
/// `block` trajectories: for each block, its piece of every field's column, so that the
/// blocks can be filled side by side.
fn soa_blocks<T>(buf: &mut [T], n: usize, block: usize) -> Vec<Vec<&mut [T]>> {
    let mut per: Vec<Vec<&mut [T]>> = (0..n.div_ceil(block)).map(|_| Vec::new()).collect();
    if n > 0 {
        for col in buf.chunks_mut(n) {
            for (piece, part) in per.iter_mut().zip(col.chunks_mut(block)) {
                piece.push(part);
            }
        }
    }
    per
}

/// Writes read-back states into the chunk's trajectories, on all cores.
fn unpack<F: Real>(trajs: &mut [Traj<F>], p: &Packed<F>) {
    let n = p.n;
    let nf = STATE_F_FIELDS.len();
    let nu = STATE_U_FIELDS.len();
    trajs
        .par_chunks_mut(PACK_BLOCK)
        .enumerate()
        .for_each(|(b, ts)| {
            let mut fv = vec![F::from_f64(0.0); nf];
            let mut uv = vec![0u32; nu];
            for (j, t) in ts.iter_mut().enumerate() {
                let i = b * PACK_BLOCK + j;
                for k in 0..nf {
                    fv[k] = p.state_f[k * n + i];
                }
                for k in 0..nu {
                    uv[k] = p.state_u[k * n + i];
                }
                t.set_floats(&fv);
                t.set_ints(&uv);
                for k in 0..RING_LEN {
                    t.ring[k] = p.rings[k * n + i];
                }
                let k = t.sec_step.len();
                if k > 0 && !p.section_steps.is_empty() {
                    for e in 0..SECTION_FIELDS.len() * k {
                        t.sec[e] = p.sections[e * n + i];
                    }
                    for j in 0..k {
                        t.sec_step[j] = p.section_steps[j * n + i];
                    }
                }
            }
        });
}

/// The buffers of a run, made once and reused by every chunk that fits their capacity.
struct Buffers {
    /// Trajectories they hold.
    cap: usize,
    sim: wgpu::Buffer,
    params: wgpu::Buffer,
    state_f: wgpu::Buffer,
    state_u: wgpu::Buffer,
    rings: wgpu::Buffer,
    /// Section ring length K the section buffers were made for (they hold 4 bytes when 0).
    sec_k: u32,
    sections: wgpu::Buffer,
    section_steps: wgpu::Buffer,
    /// Readback of state_f, state_u, rings and sections, one at a time.
    staging: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

impl Buffers {
    /// Buffers for `cap` trajectories of `word`-byte floats, inside an error scope.
    fn new(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        precision: Precision,
        cap: usize,
        word: usize,
        sec_k: u32,
    ) -> Result<Buffers> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let (cap64, w) = (cap as u64, word as u64);
        let mk = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        let f_bytes = STATE_F_FIELDS.len() as u64 * cap64 * w;
        let u_bytes = STATE_U_FIELDS.len() as u64 * cap64 * 4;
        let r_bytes = RING_LEN as u64 * cap64 * w;
        let params = mk("params", PARAM_FIELDS.len() as u64 * cap64 * w, storage);
        let state_f = mk("state_f", f_bytes, storage);
        let state_u = mk("state_u", u_bytes, storage);
        let rings = mk("rings", r_bytes, storage);
        let s_bytes = (SECTION_FIELDS.len() as u64 * sec_k as u64 * cap64 * w).max(16);
        let sections = mk("sections", s_bytes, storage);
        let section_steps = mk("section_steps", (sec_k as u64 * cap64 * 4).max(16), storage);
        let sim_size = match precision {
            Precision::F32 => std::mem::size_of::<SimParams>(),
            Precision::F64 => std::mem::size_of::<SimParamsF64>(),
        };
        let sim = mk(
            "sim",
            sim_size as u64,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        // Readback goes one buffer at a time: the staging buffer holds the largest.
        let staging = mk(
            "staging",
            f_bytes.max(u_bytes).max(r_bytes).max(s_bytes),
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        fn entry(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry {
                binding,
                resource: b.as_entire_binding(),
            }
        }
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ensemble"),
            layout,
            entries: &[
                entry(BIND_SIM, &sim),
                entry(BIND_PARAMS, &params),
                entry(BIND_STATE_F, &state_f),
                entry(BIND_STATE_U, &state_u),
                entry(BIND_RINGS, &rings),
                entry(BIND_SECTIONS, &sections),
                entry(BIND_SECTION_STEPS, &section_steps),
            ],
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(gpu_err("creating the ensemble buffers", e));
        }
        Ok(Buffers {
            cap,
            sim,
            params,
            state_f,
            state_u,
            rings,
            sec_k,
            sections,
            section_steps,
            staging,
            bind,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::builder::short_sweep;
    use crate::engine::grid::chunk_inputs;

    /// Packing (block by block, in parallel) and unpacking give back every field of every
    /// trajectory, over a chunk that is not a whole number of blocks; each parameter lands at
    /// k·n + i.
    #[test]
    fn pack_then_unpack_is_the_identity() {
        let n = 2 * PACK_BLOCK + 37;
        let cfg = short_sweep(n).build().unwrap();
        let inputs = chunk_inputs(&cfg, 0, n);
        let mut trajs: Vec<Traj<f32>> = inputs.iter().map(|i| init_one(&cfg, i)).collect();
        for (i, t) in trajs.iter_mut().enumerate() {
            let f: Vec<f32> = (0..t.floats().len())
                .map(|k| (i * 1000 + k) as f32)
                .collect();
            let u: Vec<u32> = (0..t.ints().len()).map(|k| (i * 100 + k) as u32).collect();
            t.set_floats(&f);
            t.set_ints(&u);
            for (k, r) in t.ring.iter_mut().enumerate() {
                *r = -((i * 1000 + k) as f32);
            }
        }
        let p = pack(&inputs, &trajs);
        for (i, inp) in inputs.iter().enumerate() {
            for k in 0..PARAM_FIELDS.len() {
                assert_eq!(p.params[k * n + i], inp[k] as f32);
            }
        }
        let mut back: Vec<Traj<f32>> = inputs.iter().map(|i| init_one(&cfg, i)).collect();
        unpack(&mut back, &p);
        for (a, b) in trajs.iter().zip(&back) {
            assert_eq!(a.floats(), b.floats());
            assert_eq!(a.ints(), b.ints());
            assert_eq!(a.ring, b.ring);
        }
    }
}
