//! `duffsweep bench`: measures every model × backend × precision (`engine::bench`), the
//! overheads of sections, the tangent and a uniform ensemble in interleaved pairs, the
//! short-trajectory case with and without writing the rows (what the host costs per
//! trajectory), and the forced f32 rate against this CPU's FMA peak; writes the Markdown tables
//! of results/bench.md.

use crate::app::cli::BenchArgs;
use crate::app::rows::SweepSink;
use crate::config::builder::short_sweep;
use crate::config::BackendChoice;
use crate::engine::bench::{
    fma_peak, measure, measure_all, measure_pairs, median, BenchRow, PairRow, FORCED_RK4_FLOPS,
};
use crate::error::Result;
use crate::output::tabular::TableFormat;
use crate::output::AtomicFile;
use std::io::Write;
use std::time::Instant;

/// The short-trajectory case on one backend: the engine alone (set-up, integration,
/// observables, readback; the rows dropped), and the whole sweep writing CSV, and Parquet.
pub struct ShortRow {
    pub backend: &'static str,
    pub device: String,
    pub trajectories: usize,
    pub steps: u32,
    pub engine_s: f64,
    pub csv_s: f64,
    pub parquet_s: f64,
    /// The writer alone, µs per row (`writer_us`): CSV, Parquet.
    pub writer_csv_us: f64,
    pub writer_parquet_us: f64,
}

impl ShortRow {
    /// What writing the rows adds, per trajectory, in µs.
    fn host_us(&self, whole: f64) -> f64 {
        (whole - self.engine_s) / self.trajectories as f64 * 1e6
    }
}

/// Times the short case on `backend` (each timing from the engine's selection on, so the
/// device's start-up is in all three alike), in `SHORT_ROUNDS` rounds.
fn short_case(backend: BackendChoice, n: usize) -> Result<Option<ShortRow>> {
    let io = |e: std::io::Error| crate::error::Error::Io {
        path: "a temporary folder".into(),
        source: e,
    };
    let base = short_sweep(n).backend(backend);
    let cfg = base.build()?;
    let dir = tempfile::tempdir().map_err(io)?;
    let whole = |name: &str| -> Result<f64> {
        let c = base.clone().output(dir.path().join(name)).build()?;
        let t0 = Instant::now();
        // Its own group: the files are in place (flushed) before the clock stops.
        crate::output::all_or_nothing(|| {
            crate::app::sweep::run_config(&c).map_err(|e| crate::error::Error::Io {
                path: name.into(),
                source: std::io::Error::other(format!("{e:#}")),
            })
        })?;
        let s = t0.elapsed().as_secs_f64();
        let _ = std::fs::remove_file(dir.path().join(name));
        Ok(s)
    };
    // Rounds of the engine, CSV and Parquet in turn: a machine's drift over the minute they
    // take falls on all three alike, and each is the median of its rounds.
    let (mut engine_r, mut csv_r, mut parquet_r) = (Vec::new(), Vec::new(), Vec::new());
    let mut chunk = None;
    let mut dev_name = String::new();
    for _ in 0..SHORT_ROUNDS {
        let t0 = Instant::now();
        let (mut engine, dev) = match crate::engine::backend::select(&cfg) {
            Ok(x) => x,
            Err(e) if backend == BackendChoice::Gpu => {
                crate::note!("bench: no GPU for the short case ({e})");
                return Ok(None);
            }
            Err(e) => return Err(e),
        };
        measure(&mut engine, &cfg)?;
        engine_r.push(t0.elapsed().as_secs_f64());
        if chunk.is_none() {
            // One chunk's rows, for the writer alone.
            let inputs = crate::engine::grid::chunk_inputs(&cfg, 0, n.min(WRITER_CHUNK));
            let obs = engine.run_chunk(&cfg, &inputs)?.obs;
            chunk = Some((inputs, obs));
            dev_name = format!("{} ({})", dev.name, dev.backend);
        }
        drop(engine);
        csv_r.push(whole("short.csv")?);
        parquet_r.push(whole("short.parquet")?);
    }
    let (engine_s, csv_s, parquet_s) = (median(&engine_r), median(&csv_r), median(&parquet_r));
    let (inputs, obs) = chunk.unwrap_or_default();
    let writer = |format: TableFormat, name: &str| -> Result<f64> {
        let us: Vec<f64> = (0..3)
            .map(|_| writer_us(&cfg, &inputs, &obs, format, &dir.path().join(name), n))
            .collect::<Result<_>>()?;
        Ok(median(&us))
    };
    let writer_csv_us = writer(TableFormat::Csv, "writer.csv")?;
    let writer_parquet_us = writer(TableFormat::Parquet, "writer.parquet")?;
    let row = ShortRow {
        backend: if backend == BackendChoice::Gpu {
            "gpu"
        } else {
            "cpu"
        },
        device: dev_name,
        trajectories: n,
        steps: cfg.total_steps(),
        engine_s,
        csv_s,
        parquet_s,
        writer_csv_us,
        writer_parquet_us,
    };
    crate::note!(
        "{} short case: engine {:.2} s, with CSV {:.2} s, with Parquet {:.2} s",
        row.backend,
        engine_s,
        csv_s,
        parquet_s
    );
    Ok(Some(row))
}

/// Rounds of the short case's three whole runs (engine, CSV, Parquet).
const SHORT_ROUNDS: usize = 3;

/// Rows per chunk the writer's measurement writes again and again (the CPU backend's chunk).
const WRITER_CHUNK: usize = 65_536;

/// The writer alone: the rows `inputs`, `obs` written through the sweep's own sink
/// (`SweepSink`) to `path` again and again until `total` rows, then finished (the file's hash
/// and its move into place); µs per row on this one thread. It is what the host does per
/// trajectory beyond the engine, without the engine's noise around it.
fn writer_us(
    cfg: &crate::config::SweepConfig,
    inputs: &[crate::engine::grid::Inputs],
    obs: &[crate::engine::observables::Observables],
    format: TableFormat,
    path: &std::path::Path,
    total: usize,
) -> Result<f64> {
    let t0 = Instant::now();
    // Its own group, as `short_case`'s whole runs: the file is in place before the clock stops.
    crate::output::all_or_nothing(|| -> Result<()> {
        let mut sink = SweepSink::new(cfg.model, format, Some(path), None)?;
        let mut done = 0;
        while done < total {
            let k = (total - done).min(inputs.len());
            sink.write_rows(&inputs[..k], &obs[..k])?;
            done += k;
        }
        sink.finish(&[])?;
        Ok(())
    })?;
    let us = t0.elapsed().as_secs_f64() / total as f64 * 1e6;
    let _ = std::fs::remove_file(path);
    Ok(us)
}

/// `duffsweep bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    let (n, steps, backends, report) = (
        args.trajectories,
        args.steps,
        args.backends.as_str(),
        args.report.as_path(),
    );
    check_args(n, steps, backends, args.pairs)?;
    let rows = measure_all(n, steps, backends)?;
    let pairs = measure_pairs(n, steps, backends, args.pairs)?;
    let mut short = Vec::new();
    if args.short_trajectories > 0 {
        for b in backends.split(',').map(str::trim) {
            let choice = if b == "gpu" {
                BackendChoice::Gpu
            } else {
                BackendChoice::Cpu
            };
            short.extend(short_case(choice, args.short_trajectories)?);
        }
    }
    let peak = if backends.split(',').any(|b| b.trim() == "cpu") {
        fma_peak()
    } else {
        None
    };
    let mut md = String::new();
    md.push_str("# Throughput (`duffsweep bench`)\n\n");
    // The whole command, every option spelled out, so that the report says how to rerun it.
    let (short_n, pairs_n) = (args.short_trajectories, args.pairs);
    md.push_str(&format!(
        "Command: `duffsweep bench --trajectories {n} --steps {steps} --backends {backends} \
         --short-trajectories {short_n} --pairs {pairs_n} --report {}`; RK4, dt = 0.01, \
         t-measure = max(t-end/4, 60); forced: Ω = 0.5…3.5, self-sustained and coupled: φ0 = 0.01π…0.99π, \
         from x0 = 1. Whole runs timed (initialisation, integration with the phase fit, readback, \
         observables; not the CSV).\n\n",
        report.display()
    ));
    md.push_str("| model | backend | device | precision | trajectories | steps | seconds | trajectory-steps/s |\n");
    md.push_str("|---|---|---|---|---|---|---|---|\n");
    for r in &rows {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.2} | {:.3e} |\n",
            r.model, r.backend, r.device, r.precision, r.trajectories, r.steps, r.seconds, r.rate
        ));
    }
    md.push_str(&pair_table(&pairs));
    md.push_str(&short_table(&short));
    md.push_str(&peak_table(&rows, peak));
    let mut f = AtomicFile::create(report)?;
    f.writer()
        .write_all(md.as_bytes())
        .map_err(|e| crate::error::Error::Io {
            path: report.display().to_string(),
            source: e,
        })?;
    f.commit()?;
    Ok(())
}

/// Most pairs `--pairs` takes.
pub const MAX_PAIRS: usize = 20;

/// The paired comparisons' table.
fn pair_table(pairs: &[PairRow]) -> String {
    let mut md = String::new();
    if pairs.is_empty() {
        return md;
    }
    md.push_str(
        "\n## Overheads, measured in pairs\n\n\
         The rows above run minutes apart, and on a shared machine their ratios carry its drift. \
         Here each comparison runs its baseline and its variant in turn (A B A B …, same \
         trajectories and steps as above), and each pair's time ratio variant/baseline is taken; \
         quote the median.\n\n",
    );
    md.push_str("| variant | baseline | backend | device | pairs | ratios | median ratio |\n");
    md.push_str("|---|---|---|---|---|---|---|\n");
    for r in pairs {
        let list: Vec<String> = r.ratios.iter().map(|x| format!("{x:.3}")).collect();
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.3} |\n",
            r.variant,
            r.baseline,
            r.backend,
            r.device,
            r.ratios.len(),
            list.join(", "),
            r.median()
        ));
    }
    md
}

/// The short-trajectory table.
fn short_table(short: &[ShortRow]) -> String {
    let mut md = String::new();
    if short.is_empty() {
        return md;
    }
    md.push_str(
        "\n## Short trajectories: what the host costs per trajectory\n\n\
         Forced, Ω = 2, N starts drawn uniformly from x0, v0 ∈ [−4, 4] (`--sample uniform:N \
         --seed 0`), dt = 0.01, t-end 20, t-measure 13: 2,000 steps each (`config::builder::short_sweep`). \
         *engine*: set-up, integration with the phase fit, readback and observables, the rows \
         dropped; *CSV*, *Parquet*: the whole `sweep` writing them to a file (and its sidecar), \
         each timed from the backend's selection on, in three rounds of the three in turn, each \
         the median of its rounds. *host* = (whole − engine) / N: a difference of whole runs, \
         so it carries their noise (on a shared 2-core machine ±0.5 µs). \
         *writer*: the writer alone, measured directly: the rows of one chunk (its inputs and \
         observables, up to 65,536) written through the sweep's own sink again and again to N \
         rows, the file finished (hashed, moved into place), its wall time; the median of three. \
         A CSV's rows are laid out on all cores (blocks of 2,048 rows, written in order), and \
         a Parquet row group's column chunks encoded there. Beside the CPU backend's integration, on a \
         machine whose cores it fills, the writer costs about its CPU time, which for CSV is \
         more than the wall time here.\n\n",
    );
    md.push_str("| backend | device | trajectories | steps | engine s | CSV s | Parquet s | host µs/traj, CSV | host µs/traj, Parquet | CSV / engine | Parquet / engine | writer µs/row, CSV | writer µs/row, Parquet |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in short {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
            r.backend,
            r.device,
            r.trajectories,
            r.steps,
            r.engine_s,
            r.csv_s,
            r.parquet_s,
            r.host_us(r.csv_s),
            r.host_us(r.parquet_s),
            r.csv_s / r.engine_s,
            r.parquet_s / r.engine_s,
            r.writer_csv_us,
            r.writer_parquet_us
        ));
    }
    md
}

/// The forced f32 CPU rows against the measured FMA peak.
fn peak_table(rows: &[BenchRow], peak: Option<(f64, &'static str)>) -> String {
    let Some((peak, what)) = peak else {
        return String::new();
    };
    let mut md = format!(
        "\n## Forced f32 on the CPU against its FMA peak\n\n\
         A forced RK4 step as the kernel writes it is {FORCED_RK4_FLOPS} floating-point operations \
         (`engine::bench::FORCED_RK4_FLOPS`, counted from `kernels::stepper::step_mech`; the phase \
         fit adds 7 per step inside the measuring window, and its slot boundaries more, not counted). \
         This CPU's measured peak ({what}, all threads, an FMA counted as 2): {:.1} Gflop/s. \
         The kernel fuses its products into sums where the algorithm has them (`Num::fma`): 36 FMAs, 72 of \
         its {FORCED_RK4_FLOPS} flops.\n\n\
         | device | trajectory-steps/s | Gflop/s | fraction of the FMA peak |\n|---|---|---|---|\n",
        peak / 1e9
    );
    for r in rows
        .iter()
        .filter(|r| r.model == "forced" && r.backend == "cpu" && r.precision == "f32")
    {
        let g = r.rate * FORCED_RK4_FLOPS as f64;
        md.push_str(&format!(
            "| {} | {:.3e} | {:.1} | {:.3} |\n",
            r.device,
            r.rate,
            g / 1e9,
            g / peak
        ));
    }
    md
}

/// Fewest steps the bench takes: it measures over max(t-end/4, 60) (at most t-end), which must
/// cover four periods of its slowest drive (Ω = 0.5), 16π ≈ 50.27 time units of dt = 0.01.
pub const MIN_STEPS: u32 = 5027;

/// `bench`'s own flags, named as the user typed them, before anything runs.
pub fn check_args(n: usize, steps: u32, backends: &str, pairs: usize) -> Result<()> {
    use crate::config::MAX_TRAJECTORIES;
    use crate::error::Error;
    if n == 0 || n > MAX_TRAJECTORIES {
        return Err(Error::invalid(
            "--trajectories",
            n,
            format!("must be in [1, {MAX_TRAJECTORIES}]"),
        ));
    }
    if !(MIN_STEPS..=u32::MAX / 2).contains(&steps) {
        return Err(Error::invalid(
            "--steps",
            steps,
            format!(
                "must be in [{MIN_STEPS}, {}]: the bench measures over max(t-end/4, 60) time units, \
                 which must cover four periods at Ω = 0.5",
                u32::MAX / 2
            ),
        ));
    }
    if pairs > MAX_PAIRS {
        return Err(Error::invalid(
            "--pairs",
            pairs,
            format!("must be in [0, {MAX_PAIRS}]"),
        ));
    }
    for b in backends.split(',').map(str::trim) {
        if b != "cpu" && b != "gpu" {
            return Err(Error::invalid(
                "--backends",
                backends,
                "a comma list of cpu, gpu",
            ));
        }
    }
    Ok(())
}
