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

/// The self-sustained f32 pair that shows what divergence at slot boundaries costs: every
/// trajectory at φ0 = 0.5π (all cross their slot boundaries at the same steps) against φ0
/// spread over 0.01π…0.99π (the plain row's set, whose clocks drift apart).
pub fn phase_control_pair(n: usize, steps: u32) -> Result<Vec<(&'static str, SweepConfig)>> {
    let spread = bench_config(Model::SelfSustained, n, steps, Precision::F32)?;
    let mut uniform = spread.clone();
    let k = crate::models::Input::Phi0 as usize;
    uniform.values[k].1 = vec![0.5 * std::f64::consts::PI; n];
    Ok(vec![
        ("self-sustained, φ0 spread 0.01π…0.99π", spread),
        ("self-sustained, uniform φ0 = 0.5π", uniform),
    ])
}

/// Floating-point operations of one forced RK4 step as the kernel writes it
/// (`kernels::stepper::step_mech`, not coupled; an FMA counts 2): the force phasor's half and
/// full rotations (6 + 6), four evaluations of `accel1` (10 each: 4 FMAs, 2 multiplications),
/// three `axpy` (4 each: 2 FMAs), the RK4 combination (12, and 2 for dt/2 and dt/6), and
/// `advance_phasor` (19).
pub const FORCED_RK4_FLOPS: u32 = 6 + 6 + 4 * 10 + 3 * 4 + 12 + 2 + 19;

/// The measured FMA peak of this CPU, in flop/s (an FMA counts 2), on all threads: 12
/// independent chains of FMAs on the widest vectors the CPU has (AVX-512: 16 f32 lanes, AVX2 +
/// FMA: 8), long enough (~0.5 s) to be timed; and what ran. None without an FMA unit.
pub fn fma_peak() -> Option<(f64, &'static str)> {
    #[cfg(target_arch = "x86_64")]
    {
        use rayon::prelude::*;
        let threads = rayon::current_num_threads();
        let (lanes, what) = if is_x86_feature_detected!("avx512f") {
            (16usize, "AVX-512 FMA, f32")
        } else if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            (8, "AVX2 FMA, f32")
        } else {
            return None;
        };
        let run = |iters: usize| -> f64 {
            let t0 = Instant::now();
            let sums: Vec<f32> = (0..threads)
                .into_par_iter()
                .map(|k| {
                    // SAFETY: the CPU has the instructions, detected just above.
                    #[allow(unsafe_code)]
                    unsafe {
                        if lanes == 16 {
                            fma_chains_avx512(iters, k as f32)
                        } else {
                            fma_chains_avx2(iters, k as f32)
                        }
                    }
                })
                .collect();
            std::hint::black_box(sums);
            t0.elapsed().as_secs_f64()
        };
        // Calibrate to about half a second.
        let mut iters = 1usize << 16;
        while run(iters) < 0.05 {
            iters *= 2;
        }
        iters *= 10;
        let best = (0..3).map(|_| run(iters)).fold(f64::INFINITY, f64::min);
        let flops = 2.0 * (lanes * CHAINS) as f64 * iters as f64 * threads as f64;
        Some((flops / best, what))
    }
    #[cfg(not(target_arch = "x86_64"))]
    None
}

/// Independent FMA chains of the peak measurement (enough to cover the FMA latency on two
/// pipes).
const CHAINS: usize = 12;

/// `iters` rounds of `CHAINS` independent vector FMAs (a ← a·b + c) on 8 f32 lanes, the
/// accumulators in registers (written with intrinsics: left to the vectorizer, an array of
/// chains went through memory by gathers and scatters, a tenth of the peak).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn fma_chains_avx2(iters: usize, seed: f32) -> f32 {
    use std::arch::x86_64::{_mm256_fmadd_ps, _mm256_set1_ps};
    let b = _mm256_set1_ps(std::hint::black_box(0.999_999_9f32));
    let c = _mm256_set1_ps(std::hint::black_box(1e-7f32));
    let mut acc = [_mm256_set1_ps(seed); CHAINS];
    for _ in 0..iters {
        for a in acc.iter_mut() {
            *a = _mm256_fmadd_ps(*a, b, c);
        }
    }
    // SAFETY: __m256 is 8 f32 lanes.
    #[allow(unsafe_code)]
    let lanes: [[f32; 8]; CHAINS] = unsafe { std::mem::transmute(acc) };
    lanes.iter().flatten().sum()
}

/// As [`fma_chains_avx2`], on 16 lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn fma_chains_avx512(iters: usize, seed: f32) -> f32 {
    use std::arch::x86_64::{_mm512_fmadd_ps, _mm512_set1_ps};
    let b = _mm512_set1_ps(std::hint::black_box(0.999_999_9f32));
    let c = _mm512_set1_ps(std::hint::black_box(1e-7f32));
    let mut acc = [_mm512_set1_ps(seed); CHAINS];
    for _ in 0..iters {
        for a in acc.iter_mut() {
            *a = _mm512_fmadd_ps(*a, b, c);
        }
    }
    // SAFETY: __m512 is 16 f32 lanes.
    #[allow(unsafe_code)]
    let lanes: [[f32; 16]; CHAINS] = unsafe { std::mem::transmute(acc) };
    lanes.iter().flatten().sum()
}

/// Trajectory-steps per second of one run of `engine` over `cfg`, and the seconds it took.
pub fn measure(engine: &mut Engine, cfg: &SweepConfig) -> Result<(f64, f64)> {
    let t0 = Instant::now();
    crate::engine::sweep::run_sweep(cfg, engine, |(_, obs, _)| {
        std::hint::black_box(obs);
        Ok(())
    })?;
    let s = t0.elapsed().as_secs_f64();
    Ok((
        cfg.n_trajectories() as f64 * cfg.total_steps() as f64 / s,
        s,
    ))
}

/// The comparisons the report makes in pairs: (variant, baseline, their configurations), the
/// diagrams' additions against the plain forced f32 run and the uniform self-sustained ensemble
/// against the spread one.
pub fn paired_cases(
    n: usize,
    steps: u32,
) -> Result<Vec<(&'static str, &'static str, SweepConfig, SweepConfig)>> {
    let forced = bench_config(Model::Forced, n, steps, Precision::F32)?;
    let mut v: Vec<_> = extras(n, steps)?
        .into_iter()
        .map(|(what, cfg)| (what, "forced", cfg, forced.clone()))
        .collect();
    let pc = phase_control_pair(n, steps)?;
    v.push((pc[1].0, pc[0].0, pc[1].1.clone(), pc[0].1.clone()));
    Ok(v)
}

/// `pairs` runs of `baseline` and `variant` in turn (A B A B …) on `engine`: each pair's time
/// ratio variant/baseline. Taken pair by pair, the ratio holds when a shared machine's speed
/// drifts between the report's rows.
pub fn paired(
    engine: &mut Engine,
    variant: &SweepConfig,
    baseline: &SweepConfig,
    pairs: usize,
) -> Result<Vec<f64>> {
    (0..pairs)
        .map(|_| {
            let (_, b) = measure(engine, baseline)?;
            let (_, v) = measure(engine, variant)?;
            Ok(v / b)
        })
        .collect()
}

/// The report's name of a GPU adapter: its name, API and device type.
fn gpu_name(ctx: &GpuContext) -> String {
    format!(
        "{} ({}, {})",
        ctx.info.name, ctx.info.backend, ctx.info.device_type
    )
}

/// One paired comparison of the report.
pub struct PairRow {
    pub variant: &'static str,
    pub baseline: &'static str,
    pub backend: &'static str,
    pub device: String,
    /// Each pair's time ratio variant/baseline, in the order run.
    pub ratios: Vec<f64>,
}

impl PairRow {
    /// The median of the ratios.
    pub fn median(&self) -> f64 {
        median(&self.ratios)
    }
}

/// The median of `v`, not empty (the mean of the middle two for an even count).
pub fn median(v: &[f64]) -> f64 {
    let mut r = v.to_vec();
    r.sort_by(f64::total_cmp);
    let m = r.len() / 2;
    if r.len() % 2 == 1 {
        r[m]
    } else {
        0.5 * (r[m - 1] + r[m])
    }
}

/// The paired comparisons on each of `backends` (CPU: its best vector instructions; GPU: f32).
pub fn measure_pairs(n: usize, steps: u32, backends: &str, pairs: usize) -> Result<Vec<PairRow>> {
    let mut rows = Vec::new();
    if pairs == 0 {
        return Ok(rows);
    }
    for b in backends.split(',').map(str::trim) {
        let (mut engine, backend, device) = if b == "gpu" {
            let Some(ctx) = GpuContext::open(false)? else {
                continue;
            };
            let name = gpu_name(&ctx);
            (Engine::Gpu(Box::new(GpuEnsemble::new(ctx)?)), "gpu", name)
        } else {
            let simd = Simd::detect();
            (
                Engine::Cpu(Precision::F32, simd),
                "cpu",
                cpu_description(simd),
            )
        };
        for (variant, baseline, v, base) in paired_cases(n, steps)? {
            let ratios = paired(&mut engine, &v, &base, pairs)?;
            crate::note!("{backend} {variant} / {baseline}: {ratios:.3?}");
            rows.push(PairRow {
                variant,
                baseline,
                backend,
                device: device.clone(),
                ratios,
            });
        }
    }
    Ok(rows)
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
                for (what, cfg) in extras(n, steps)?
                    .into_iter()
                    .chain(phase_control_pair(n, steps)?)
                {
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
                let name = gpu_name(&ctx);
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
                        let mut v = extras(n, steps)?;
                        v.extend(phase_control_pair(n, steps)?);
                        v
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
