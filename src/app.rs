//! The subcommands as library functions: validated config → backend → sweep → output.
//! The binary (`main.rs`) only parses the CLI and maps errors to exit codes.

use crate::backend::{self, Engine};
use crate::bench;
use crate::cli::BenchArgs;
use crate::config::{SweepConfig, SweepInputs};
use crate::output::csv_out::CsvSink;
use crate::output::meta::{write_meta, RunMeta};
use crate::sweep::run_sweep;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// Default sidecar path: `FILE.csv.json` next to the CSV.
pub fn default_meta_path(cfg: &SweepConfig) -> Option<PathBuf> {
    cfg.meta.clone().or_else(|| {
        cfg.output.as_ref().map(|p| {
            let mut s = p.as_os_str().to_owned();
            s.push(".json");
            PathBuf::from(s)
        })
    })
}

/// `duffsweep sweep`.
pub fn sweep(inp: &SweepInputs) -> anyhow::Result<()> {
    let cfg = SweepConfig::from_inputs(inp)?;
    let t0 = Instant::now();
    let (mut engine, dev) = backend::select(&cfg)?;
    if !cfg.quiet {
        eprintln!(
            "duffsweep: {} trajectories × {} steps on {} ({}): {}",
            cfg.n_trajectories(),
            cfg.total_steps(),
            dev.backend,
            dev.name,
            dev.reason
        );
    }
    let mut sink = CsvSink::new(cfg.model, cfg.output.as_deref())?;
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    run_sweep(&cfg, &mut engine, |inputs, obs| {
        for o in obs {
            *counts.entry(o.status.as_str().to_string()).or_default() += 1;
        }
        sink.write_rows(inputs, obs)
    })?;
    let precision = match &engine {
        Engine::Gpu(g) => format!("{:?}", g.precision).to_lowercase(),
        Engine::Cpu(p, _) => format!("{p:?}").to_lowercase(),
    };
    let meta = RunMeta {
        program: "duffsweep",
        version: env!("CARGO_PKG_VERSION"),
        config: &cfg,
        n_trajectories: cfg.n_trajectories(),
        total_steps: cfg.total_steps(),
        measure_from_step: cfg.measure_step(),
        precision,
        method: format!("{:?}", cfg.method).to_lowercase(),
        device: &dev,
        wall_time_s: t0.elapsed().as_secs_f64(),
        row_order: "Cartesian product in CSV column order: phi0 varies slowest, v2_0 fastest",
        status_counts: counts,
    };
    sink.finish()?;
    if let Some(mp) = default_meta_path(&cfg) {
        write_meta(&mp, &meta)?;
    }
    Ok(())
}

/// `duffsweep info`.
pub fn info() -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let adapters = crate::gpu::list_adapters();
    // Written in one go, so a closed pipe (`duffsweep info | head`) is an error the binary
    // treats as success rather than a panic in println!.
    let mut o = String::new();
    if adapters.is_empty() {
        let _ = writeln!(o, "no wgpu adapters found");
    }
    for a in &adapters {
        let _ = writeln!(o, "adapter: {}", a.name);
        let _ = writeln!(
            o,
            "  type: {}  backend: {}  driver: {} {}",
            a.device_type, a.backend, a.driver, a.driver_info
        );
        let _ = writeln!(
            o,
            "  shader f64: {}  max storage binding: {} B  max buffer: {} B  max workgroups/dim: {}",
            a.shader_f64,
            a.max_storage_buffer_binding_size,
            a.max_buffer_size,
            a.max_compute_workgroups_per_dimension
        );
        let _ = writeln!(o, "  hardware: {}", a.hardware);
        let _ = writeln!(
            o,
            "  --precision f64: {}",
            if a.shader_f64 {
                "the f64 kernel (SHADER_F64), after its check against the CPU"
            } else {
                "on the CPU (no SHADER_F64)"
            }
        );
    }
    let _ = writeln!(
        o,
        "cpu: {}",
        backend::cpu_description(crate::cpu::Simd::detect())
    );
    let auto = adapters.iter().find(|a| a.hardware);
    let _ = match auto {
        Some(a) => writeln!(o, "auto picks: gpu ({})", a.name),
        None => writeln!(
            o,
            "auto picks: cpu ({}); software adapters run only with --backend gpu",
            backend::cpu_description(crate::cpu::Simd::detect())
        ),
    };
    std::io::Write::write_all(&mut std::io::stdout().lock(), o.as_bytes())?;
    Ok(())
}

/// `duffsweep bench`.
pub fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    bench::run_report(args.trajectories, args.steps, &args.backends, &args.report)?;
    Ok(())
}

/// `duffsweep reproduce`: figures and checks; exit code 1 when a check fails (files are written).
pub fn reproduce(a: &crate::cli::ReproduceArgs) -> anyhow::Result<()> {
    let o = crate::reproduce::Opts {
        which: a.which,
        out: a.out.clone(),
        backend: a.backend,
        precision: a.precision,
        quick: a.quick,
        quiet: a.quiet,
    };
    let rep = crate::reproduce::run(&o)?;
    let failed: Vec<String> = rep
        .checks
        .iter()
        .filter(|c| c.pass == "false")
        .map(|c| {
            format!(
                "{}: {} (measured {}, expected {})",
                c.figure, c.check, c.measured, c.expected
            )
        })
        .collect();
    if !failed.is_empty() {
        anyhow::bail!("{} check(s) failed: {}", failed.len(), failed.join("; "));
    }
    Ok(())
}
