//! `duffsweep sweep`: validated config → backend → chunked run → CSV rows and the JSON sidecar,
//! which appear together when the run succeeds.

use super::rows::{SectionSink, SweepSink};
use crate::app::checkpoint::Checkpoint;
use crate::config::{Choice, SweepConfig, SweepInputs};
use crate::engine::backend::{self, Engine};
use crate::engine::device::DeviceInfo;
use crate::engine::sweep::{run_sweep, run_sweep_segmented, Chunk};
use crate::output::meta::{sidecar_path, write_json};
use crate::output::paths::check_outputs;
use crate::output::tabular::TableFormat;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The JSON sidecar of a sweep (`FILE.csv.json`): the configuration, the device and how long it
/// took, so every number names the device that produced it.
#[derive(Serialize)]
pub struct RunMeta<'a> {
    pub program: &'static str,
    pub version: &'static str,
    /// The build's id (`output::meta::BUILD_ID`): `merge` joins only shards of one build.
    pub build: &'static str,
    pub config: &'a SweepConfig,
    pub n_trajectories: usize,
    pub total_steps: u32,
    pub measure_from_step: u32,
    pub precision: String,
    pub method: String,
    pub device: &'a DeviceInfo,
    pub wall_time_s: f64,
    pub row_order: &'static str,
    pub status_counts: std::collections::BTreeMap<&'static str, usize>,
    /// This run's id (time and process), unique per run.
    pub run_id: String,
    /// With `--shard`: its block, the whole sweep's size, the hash of what its rows are (the
    /// same for every shard of one sweep) and the command that ran it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shard: Option<ShardMeta>,
    /// The rows' file (CSV or Parquet) this sidecar describes: its size and XXH64 hash, so a
    /// file and a sidecar of two different runs (two runs racing to the same `-o`) are told
    /// apart (`analyze` checks it). Absent from the copy in a Parquet file's own metadata.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub csv: Option<CsvPrint>,
    /// With `--sections`: the sections file and its print.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sections_file: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sections_csv: Option<CsvPrint>,
}

/// The key of the sidecar's copy in a Parquet file's key-value metadata.
pub const PARQUET_META_KEY: &str = "duffsweep.meta";

/// A shard's place in its sweep.
#[derive(Serialize)]
pub struct ShardMeta {
    pub index: usize,
    pub count: usize,
    pub first_row: usize,
    pub rows: usize,
    pub total_rows: usize,
    pub rows_hash: String,
    pub command: Vec<String>,
}

/// What identifies a CSV's content.
#[derive(Serialize)]
pub struct CsvPrint {
    pub bytes: u64,
    /// XXH64 of the file (`xxhsum -H64` prints it); sidecars before it held `fnv1a64`.
    pub xxh64: String,
}

impl CsvPrint {
    /// From a sink's `finish`: the bytes written and their XXH64.
    fn of((bytes, hash): (u64, u64)) -> CsvPrint {
        CsvPrint {
            bytes,
            xxh64: format!("{hash:016x}"),
        }
    }
}

/// The keys of a sweep's configuration (as its sidecar writes it) that are not what its rows
/// are: the output paths, the format, the shard, and `--backend`, whose place the backend that
/// ran takes. [`rows_hash`] leaves them out, and `merge` names the other keys where two sweeps
/// differ.
pub const NOT_THE_ROWS: [&str; 7] = [
    "output",
    "meta",
    "shard",
    "config_file",
    "sections_out",
    "format",
    "backend",
];

/// A hash of what a sweep's rows are: its configuration without [`NOT_THE_ROWS`], with the
/// backend that ran (`backend`, "cpu" or "gpu") in place of `--backend` (so `auto` and the
/// backend it picked give one hash, and `auto` on a GPU node and on a CPU node two). The shards
/// of one sweep share it, and `merge` checks it.
pub fn rows_hash(cfg: &SweepConfig, backend: &str) -> String {
    let mut c = serde_json::to_value(cfg).unwrap_or_default();
    if let Some(o) = c.as_object_mut() {
        for k in NOT_THE_ROWS {
            o.remove(k);
        }
        o.insert("backend_that_ran".into(), backend.into());
    }
    let mut h = crate::output::csv_out::Fnv1a::default();
    h.update(c.to_string().as_bytes());
    format!("{:016x}", h.0)
}

/// A run id: nanoseconds since 1970 and the process id, in hex.
pub fn run_id() -> String {
    let ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("{ns:x}-{:x}", std::process::id())
}

/// Default sidecar path: `FILE.csv.json` next to the CSV.
pub fn default_meta_path(cfg: &SweepConfig) -> Option<PathBuf> {
    cfg.meta
        .clone()
        .or_else(|| cfg.output.as_deref().map(sidecar_path))
}

/// The sections file of a run with `--sections`: `--sections-out`, else `OUTPUT.sections.csv`
/// (`.sections.parquet` for Parquet rows) next to the rows (with the rows on stdout,
/// `--sections-out` is needed).
pub fn sections_path(
    cfg: &SweepConfig,
    given: Option<&Path>,
) -> crate::error::Result<Option<PathBuf>> {
    use crate::error::Error;
    match (cfg.sections, given, &cfg.output) {
        (None, Some(p), _) => Err(Error::invalid(
            "--sections-out",
            p.display(),
            "needs --sections K (the crossings to record)",
        )),
        (None, None, _) => Ok(None),
        (Some(_), Some(p), _) => Ok(Some(p.to_path_buf())),
        (Some(_), None, Some(o)) => Ok(Some(default_sections_path(o, cfg.format))),
        (Some(s), None, None) => Err(Error::invalid(
            "--sections",
            s.k,
            "writes a sections file: give -o FILE (it goes to FILE.sections.csv) or --sections-out FILE",
        )),
    }
}

/// The sections file beside rows written to `output` in `format`: FILE.csv → FILE.sections.csv,
/// FILE.parquet → FILE.sections.parquet, any other name gets `.sections.csv` (`.parquet`) added.
pub fn default_sections_path(
    output: &Path,
    format: crate::output::tabular::TableFormat,
) -> PathBuf {
    let ext = format.extension();
    match output.extension().and_then(|e| e.to_str()) {
        Some(e) if e == ext => output.with_extension(format!("sections.{ext}")),
        _ => {
            let mut s = output.as_os_str().to_owned();
            s.push(format!(".sections.{ext}"));
            PathBuf::from(s)
        }
    }
}

/// `duffsweep sweep`; with `dry_run` (`--dry-run`) only its checks of the flags, values and
/// paths, and what it would do (the backend is not opened, a `--resume` file not read).
pub fn run(inp: &SweepInputs, dry_run: bool) -> anyhow::Result<()> {
    let cfg = SweepConfig::from_inputs(inp)?;
    if dry_run {
        // On stderr, as the run's own notes (stdout is where rows go without -o), and with
        // --quiet too: it is what was asked for.
        let (meta, sections) = outputs(&cfg)?;
        crate::note!(
            "{}",
            dry_run_summary(&cfg, meta.as_deref(), sections.as_deref())
        );
        return Ok(());
    }
    run_config(&cfg)
}

/// What a checked sweep would do, in a few lines: its rows (a shard's block of them), steps,
/// model, method and precision, the backend asked for, and the files it would write.
fn dry_run_summary(cfg: &SweepConfig, meta: Option<&Path>, sections: Option<&Path>) -> String {
    let rows = cfg.row_range();
    let n = cfg.n_trajectories();
    let block = match cfg.shard {
        Some(s) => format!(
            "shard {}/{} of {n} rows: rows {}…{} ({} rows)",
            s.index,
            s.count,
            rows.start,
            rows.end.saturating_sub(1),
            rows.len()
        ),
        None => format!("{n} rows"),
    };
    let file = |p: Option<&Path>| p.map_or("none".to_string(), |p| p.display().to_string());
    let rows_to = match &cfg.output {
        Some(p) => format!("{} ({})", p.display(), cfg.format.extension()),
        None => "stdout (csv)".to_string(),
    };
    let mut s = format!(
        "duffsweep sweep --dry-run: {block}, {} steps each (t-end {}, dt {}, measured over the last {}); model {}, {}, {}, backend {}\n",
        cfg.total_steps(),
        cfg.t_end,
        cfg.dt,
        cfg.t_measure,
        cfg.model.name(),
        cfg.method.name(),
        cfg.precision.name(),
        cfg.backend.name(),
    );
    s += &format!("  rows to {rows_to}; sidecar {}", file(meta));
    if cfg.sections.is_some() {
        s += &format!("; sections to {}", file(sections));
    }
    if let Some(c) = &cfg.checkpoint {
        let how = if c.resume {
            "resumed from"
        } else {
            "checkpointed to"
        };
        s += &format!("; {how} {}", c.path.display());
    }
    s + "\n  the flags and paths are good; nothing was integrated or written"
}

/// The outputs as the merged configuration has them (a --config file may name them), checked
/// against the file system, the inputs and each other: the sidecar's path and the sections'.
fn outputs(cfg: &SweepConfig) -> anyhow::Result<(Option<PathBuf>, Option<PathBuf>)> {
    let meta_path = default_meta_path(cfg);
    let sections_path = sections_path(cfg, cfg.sections_out.as_deref())?;
    let mut outs: Vec<(&str, &Path)> = Vec::new();
    if let Some(p) = &cfg.output {
        outs.push(("--output", p));
    }
    if let Some(p) = &sections_path {
        outs.push(("--sections-out", p));
    }
    if let Some(p) = &meta_path {
        outs.push(("--meta", p));
    }
    if let Some(c) = &cfg.checkpoint {
        outs.push((if c.resume { "--resume" } else { "--checkpoint" }, &c.path));
    }
    let mut ins: Vec<(&str, &Path)> = Vec::new();
    if let Some(p) = &cfg.points {
        ins.push(("--points", &p.file));
    }
    if let Some(p) = &cfg.config_file {
        ins.push(("--config", p));
    }
    check_outputs(&outs, &ins)?;
    Ok((meta_path, sections_path))
}

/// A validated sweep, run and written: the rows, the sections and the sidecar.
pub fn run_config(cfg: &SweepConfig) -> anyhow::Result<()> {
    let cfg = cfg.clone();
    let (meta_path, sections_path) = outputs(&cfg)?;
    let t0 = Instant::now();
    let (mut engine, dev) = backend::select(&cfg)?;
    let hash = rows_hash(&cfg, &dev.backend);
    if !cfg.quiet {
        crate::note!(
            "duffsweep: {} trajectories × {} steps on {} ({}): {}",
            cfg.n_trajectories(),
            cfg.total_steps(),
            dev.backend,
            dev.name,
            dev.reason
        );
    }
    let first_row = cfg.shard.map(|_| cfg.row_range().start);
    let mut sink = SweepSink::new(cfg.model, cfg.format, cfg.output.as_deref(), first_row)?;
    // The sections take the rows' format, or the one --sections-out's extension names.
    let sec_format = match &cfg.sections_out {
        Some(p) => TableFormat::of_path(p),
        None => cfg.format,
    };
    let mut sec_sink = match &sections_path {
        Some(p) => Some(SectionSink::new(cfg.model, sec_format, p)?),
        None => None,
    };
    // The rows are written on a thread of their own while the engine integrates the next
    // chunk (one chunk waits at most, so memory stays bounded); the files are committed here,
    // on this thread, with the sidecar.
    // With --checkpoint: the run goes in segments, its progress saved as it goes.
    let mut checkpoint = match &cfg.checkpoint {
        None => None,
        Some(_) => {
            crate::output::defer_interrupts();
            let name = if dev.backend == "gpu" {
                format!("gpu ({})", dev.name)
            } else {
                "cpu".to_string()
            };
            // The rows hash names the sweep; a shard's block is part of what it resumes.
            let hash = match cfg.shard {
                Some(s) => format!("{hash}-shard-{}-of-{}", s.index, s.count),
                None => hash.clone(),
            };
            let (ck, resumed) = Checkpoint::open(&cfg, hash, name)?;
            Some((ck, resumed))
        }
    };
    let (tx, rx) = std::sync::mpsc::sync_channel::<Chunk>(1);
    let first = cfg.row_range().start;
    // Under phase control, rows whose measured Ω lies above the estimator's band, where Ω̂ is
    // clamped and the loop cannot follow (below it are the decaying runs of φ0 outside (0, π),
    // whose amplitude the drive removes: explained in docs/sweeps.md, not by the band).
    let hi = cfg.omega_band.1;
    let band = cfg.model != crate::models::Model::Forced;
    let (sink, sec_sink, (counts, out_of_band)) =
        std::thread::scope(|scope| -> anyhow::Result<_> {
            let writer = scope.spawn(move || -> crate::error::Result<_> {
                // Keyed by the status's static name: no allocation per row.
                let mut counts: BTreeMap<&'static str, usize> = BTreeMap::new();
                let mut out_of_band = 0usize;
                let mut next_row = first;
                for (inputs, obs, sections) in rx {
                    for o in &obs {
                        *counts.entry(o.status.as_str()).or_default() += 1;
                        out_of_band += (band && o.frequency > hi) as usize;
                    }
                    if let Some(s) = &mut sec_sink {
                        s.write_chunk(next_row, &sections)?;
                    }
                    next_row += inputs.len();
                    sink.write_rows(&inputs, &obs)?;
                }
                Ok((sink, sec_sink, (counts, out_of_band)))
            });
            // The chunk moves to the writer thread as it is: no copy.
            let send = |chunk: Chunk| {
                tx.send(chunk).map_err(|_| crate::error::Error::Io {
                    path: "the rows' writer".into(),
                    source: std::io::Error::other("stopped"),
                })
            };
            let ran = match checkpoint.as_mut() {
                None => run_sweep(&cfg, &mut engine, send),
                Some((ck, resumed)) => {
                    let progress = match resumed.take() {
                        // The rows it had finished go to the writers again, chunk by chunk.
                        Some(r) => {
                            let chunk = engine.chunk_len(&cfg);
                            let mut at = cfg.row_range().start;
                            for obs in r.rows.chunks(chunk) {
                                let inputs = crate::engine::grid::chunk_inputs(&cfg, at, obs.len());
                                send((inputs, obs.to_vec(), vec![Vec::new(); obs.len()]))?;
                                at += obs.len();
                            }
                            r.progress
                        }
                        None => crate::engine::sweep::Progress {
                            next_row: cfg.row_range().start,
                            states: None,
                        },
                    };
                    let ck = std::cell::RefCell::new(ck);
                    let seg = ck.borrow().segment_s();
                    run_sweep_segmented(
                        &cfg,
                        &mut engine,
                        progress,
                        seg,
                        |chunk| {
                            ck.borrow_mut().log_rows(&chunk.1)?;
                            send(chunk)
                        },
                        |p| ck.borrow_mut().at_segment(p),
                    )
                }
            };
            drop(tx);
            let written = writer
                .join()
                .map_err(|_| anyhow::anyhow!("the rows' writer stopped unexpectedly"))?;
            // The writer's error first: it is why a chunk could not be handed over.
            let w = written?;
            ran?;
            Ok(w)
        })?;
    let precision = match &engine {
        Engine::Gpu(g) => format!("{:?}", g.precision).to_lowercase(),
        Engine::Cpu(p, _) => format!("{p:?}").to_lowercase(),
    };
    let mut meta = RunMeta {
        program: "duffsweep",
        version: env!("CARGO_PKG_VERSION"),
        build: crate::output::meta::BUILD_ID,
        config: &cfg,
        n_trajectories: cfg.row_range().len(),
        total_steps: cfg.total_steps(),
        measure_from_step: cfg.measure_step(),
        precision,
        method: format!("{:?}", cfg.method).to_lowercase(),
        device: &dev,
        wall_time_s: t0.elapsed().as_secs_f64(),
        row_order: "Cartesian product in CSV column order: phi0 varies slowest, v2_0 fastest",
        status_counts: counts,
        run_id: run_id(),
        shard: cfg.shard.map(|s| ShardMeta {
            index: s.index,
            count: s.count,
            first_row: cfg.row_range().start,
            rows: cfg.row_range().len(),
            total_rows: cfg.n_trajectories(),
            rows_hash: hash,
            command: std::env::args().collect(),
        }),
        csv: None,
        sections_csv: None,
        sections_file: sections_path.clone(),
    };
    // A Parquet file carries the sidecar in its own metadata (without its own print).
    let embedded = |m: &RunMeta| -> Vec<(&'static str, String)> {
        vec![(
            PARQUET_META_KEY,
            serde_json::to_string(m).unwrap_or_default(),
        )]
    };
    if let Some(s) = sec_sink {
        meta.sections_csv = Some(CsvPrint::of(s.finish(&embedded(&meta))?));
    }
    meta.csv = Some(CsvPrint::of(sink.finish(&embedded(&meta))?));
    if let Some(mp) = meta_path {
        write_json(&mp, &meta)?;
    }
    if let Some((ck, _)) = checkpoint {
        ck.remove();
    }
    if out_of_band > 0 && !cfg.quiet {
        let (lo, n) = (cfg.omega_band.0, out_of_band);
        let (what, them) = if n == 1 {
            (
                "1 trajectory".to_string(),
                "it; its row is not a steady state",
            )
        } else {
            (
                format!("{n} trajectories"),
                "them; their rows are not steady states",
            )
        };
        crate::note!(
            "duffsweep: {what} ran faster than the phase fit's band [{lo}, {hi}], where its \
             estimate Ω̂ is clamped: the phase control did not follow {them} of the model \
             (see the frequency column)"
        );
    }
    Ok(())
}
