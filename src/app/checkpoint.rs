//! `sweep --checkpoint FILE` / `--resume FILE`: a run's progress saved so that a crash costs at
//! most one checkpoint interval. Two files:
//! - `FILE.rows`, append-only: the observables of every finished row, in row order, 78 bytes
//!   each ([`encode`]);
//! - `FILE`, replaced atomically at each checkpoint: a versioned header (magic, version, a JSON
//!   line with the sweep's rows hash, the build, the engine, the finished rows and how many bytes
//!   of `FILE.rows` hold them) and the full kernel state (rings included) of the chunk in flight.
//!
//! A resumed run reads both, checks that they belong to this sweep, this build and this engine,
//! hands the finished rows to the writers again and continues the chunk in flight from its states:
//! the rows come out as the uninterrupted run's, byte for byte.

use crate::config::{Precision, SweepConfig};
use crate::engine::backend::States;
use crate::engine::grid::chunk_inputs;
use crate::engine::observables::{Observables, Status};
use crate::engine::sweep::Progress;
use crate::error::{Error, Result};
use crate::output::AtomicFile;
use serde::{Deserialize, Serialize};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

const MAGIC: &[u8; 8] = b"DUFFCKPT";
const VERSION: u32 = 3;
/// Bytes of one row in `FILE.rows`.
pub const ROW_BYTES: usize = 8 * 8 + 1 + 4 + 1 + 8;

/// The header of a checkpoint.
#[derive(Serialize, Deserialize, Debug)]
struct Header {
    rows_hash: String,
    /// The build that wrote it (`output::meta::BUILD_ID`): another build's kernels would continue
    /// the states with other arithmetic.
    build: String,
    /// The backend and precision that integrated it (a resumed run must use the same).
    engine: String,
    precision: String,
    /// Rows before this one are in `FILE.rows`.
    next_row: usize,
    rows_bytes: u64,
    /// The chunk in flight: its trajectories (0: none) and the steps they have taken.
    in_flight: usize,
    steps_done: u32,
}

const STATUSES: [Status; 6] = [
    Status::Ok,
    Status::Unsettled,
    Status::Irregular,
    Status::Diverged,
    Status::Subharmonic,
    Status::Chaotic,
];

/// One row's observables as bytes (little-endian): the eight numbers, the status, the period
/// (u32::MAX for none) and the Lyapunov exponent (a flag, then the value).
pub fn encode(o: &Observables, out: &mut Vec<u8>) {
    for x in [
        o.frequency,
        o.amplitude,
        o.peak,
        o.phase_lag,
        o.amplitude2,
        o.freq_spread,
        o.amp_spread,
        o.settle_estimate,
    ] {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out.push(STATUSES.iter().position(|s| *s == o.status).unwrap_or(0) as u8);
    out.extend_from_slice(&o.period.unwrap_or(u32::MAX).to_le_bytes());
    out.push(o.lyapunov.is_some() as u8);
    out.extend_from_slice(&o.lyapunov.unwrap_or(0.0).to_le_bytes());
}

/// The inverse of [`encode`] for one row of [`ROW_BYTES`] bytes.
pub fn decode(b: &[u8]) -> Option<Observables> {
    let f = |k: usize| {
        let mut w = [0u8; 8];
        w.copy_from_slice(&b[8 * k..8 * k + 8]);
        f64::from_le_bytes(w)
    };
    let status = *STATUSES.get(b[64] as usize)?;
    let period = u32::from_le_bytes([b[65], b[66], b[67], b[68]]);
    let mut w = [0u8; 8];
    w.copy_from_slice(&b[70..78]);
    Some(Observables {
        frequency: f(0),
        amplitude: f(1),
        peak: f(2),
        phase_lag: f(3),
        amplitude2: f(4),
        freq_spread: f(5),
        amp_spread: f(6),
        settle_estimate: f(7),
        status,
        period: (period != u32::MAX).then_some(period),
        lyapunov: (b[69] != 0).then_some(f64::from_le_bytes(w)),
    })
}

/// The rows log's path, `FILE.rows`.
fn rows_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".rows");
    PathBuf::from(s)
}

fn io(path: &Path, e: std::io::Error) -> Error {
    Error::Io {
        path: path.display().to_string(),
        source: e,
    }
}

/// A resumed run's start: its finished rows and the chunk in flight.
pub struct Resumed {
    pub rows: Vec<Observables>,
    pub progress: Progress,
}

/// The checkpoint of a running sweep.
pub struct Checkpoint {
    path: PathBuf,
    every_s: f64,
    last: Instant,
    rows_hash: String,
    engine: String,
    precision: Precision,
    /// The sweep's (or the shard's) first row, and whether this run resumed: for the message
    /// at a signal.
    first_row: usize,
    resumed: bool,
    log: std::io::BufWriter<std::fs::File>,
    log_bytes: u64,
    buf: Vec<u8>,
}

impl Checkpoint {
    /// Starts the checkpoint of `cfg` (a fresh `FILE.rows`), or, resuming, reads it back:
    /// the rows it holds and where the run stood. `engine` names the backend that runs.
    pub fn open(
        cfg: &SweepConfig,
        rows_hash: String,
        engine: String,
    ) -> Result<(Checkpoint, Option<Resumed>)> {
        let spec = cfg.checkpoint.as_ref().expect("a checkpointed run");
        let path = spec.path.clone();
        let rp = rows_path(&path);
        let mut resumed = None;
        let mut log_bytes = 0;
        if spec.resume {
            let (r, bytes) = read(cfg, &path, &rows_hash, &engine)?;
            resumed = Some(r);
            log_bytes = bytes;
        }
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&rp)
            .map_err(|e| io(&rp, e))?;
        // Anything past the last checkpoint's rows is dropped (they run again).
        f.set_len(log_bytes).map_err(|e| io(&rp, e))?;
        f.seek(std::io::SeekFrom::End(0)).map_err(|e| io(&rp, e))?;
        Ok((
            Checkpoint {
                path,
                every_s: spec.every_s,
                last: Instant::now(),
                rows_hash,
                engine,
                precision: cfg.precision,
                first_row: cfg.row_range().start,
                resumed: spec.resume,
                log: std::io::BufWriter::with_capacity(1 << 20, f),
                log_bytes,
                buf: Vec::new(),
            },
            resumed,
        ))
    }

    /// The seconds a segment should take: a few per interval, at most one.
    pub fn segment_s(&self) -> f64 {
        (self.every_s / 4.0).min(1.0)
    }

    /// Appends a finished chunk's rows to `FILE.rows` (written out at the next checkpoint).
    pub fn log_rows(&mut self, obs: &[Observables]) -> Result<()> {
        self.buf.clear();
        for o in obs {
            encode(o, &mut self.buf);
        }
        self.log
            .write_all(&self.buf)
            .map_err(|e| io(&self.path, e))?;
        self.log_bytes += self.buf.len() as u64;
        Ok(())
    }

    /// After a segment or a chunk: saves the progress when the interval is up or a signal
    /// came; after a signal, exits with 128 + the signal once it is saved.
    pub fn at_segment(&mut self, p: &Progress) -> Result<()> {
        let sig = crate::output::interrupted();
        if sig.is_none() && self.last.elapsed().as_secs_f64() < self.every_s {
            return Ok(());
        }
        self.save(p)?;
        if let Some(s) = sig {
            let done = match p.next_row.saturating_sub(self.first_row) {
                1 => "1 row finished".to_string(),
                n => format!("{n} rows finished"),
            };
            let flight = if p.states.is_some() {
                ", and the chunk in flight"
            } else {
                ""
            };
            let how = if self.resumed {
                "rerun the same command".to_string()
            } else {
                let ck = self.path.display();
                format!("rerun the command with --resume {ck} in place of --checkpoint {ck}")
            };
            crate::note!(
                "duffsweep: interrupted; progress saved to {} ({done}{flight}): to go on, {how}",
                self.path.display(),
            );
            std::process::exit(128 + s);
        }
        Ok(())
    }

    /// Writes the checkpoint: `FILE.rows` flushed to the disk, then `FILE` replaced.
    fn save(&mut self, p: &Progress) -> Result<()> {
        let rp = rows_path(&self.path);
        self.log.flush().map_err(|e| io(&rp, e))?;
        self.log.get_ref().sync_data().map_err(|e| io(&rp, e))?;
        let states = p.states.as_ref().map(States::to_bytes).unwrap_or_default();
        let h = Header {
            rows_hash: self.rows_hash.clone(),
            build: crate::output::meta::BUILD_ID.to_string(),
            engine: self.engine.clone(),
            precision: format!("{:?}", self.precision).to_lowercase(),
            next_row: p.next_row,
            rows_bytes: self.log_bytes,
            in_flight: p.states.as_ref().map_or(0, States::len),
            steps_done: p.states.as_ref().map_or(0, States::steps_done),
        };
        let json = serde_json::to_vec(&h).map_err(|e| io(&self.path, std::io::Error::other(e)))?;
        let mut f = AtomicFile::create(&self.path)?;
        let w = f.writer();
        w.write_all(MAGIC)
            .and_then(|_| w.write_all(&VERSION.to_le_bytes()))
            .and_then(|_| w.write_all(&(json.len() as u32).to_le_bytes()))
            .and_then(|_| w.write_all(&json))
            .and_then(|_| w.write_all(&states))
            .map_err(|e| io(&self.path, e))?;
        // In place now, not with the run's other outputs at its end.
        crate::output::all_or_nothing(|| f.commit())?;
        self.last = Instant::now();
        Ok(())
    }

    /// The run is complete (its outputs written): the checkpoint goes.
    pub fn remove(self) {
        let rp = rows_path(&self.path);
        drop(self.log);
        let _ = std::fs::remove_file(&self.path);
        let _ = std::fs::remove_file(rp);
    }
}

/// Reads a checkpoint of `cfg`: its rows and progress, and the bytes of `FILE.rows` they fill.
fn read(cfg: &SweepConfig, path: &Path, rows_hash: &str, engine: &str) -> Result<(Resumed, u64)> {
    let shown = path.display().to_string();
    let bad = |why: String| Error::invalid("--resume", &shown, why);
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|e| bad(format!("cannot be read ({e})")))?;
    if bytes.len() < 16 || &bytes[..8] != MAGIC {
        return Err(bad("is not a duffsweep checkpoint".into()));
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if version != VERSION {
        return Err(bad(format!(
            "is a checkpoint of format {version}; this duffsweep reads {VERSION}"
        )));
    }
    let n = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as usize;
    let h: Header = bytes
        .get(16..16 + n)
        .and_then(|j| serde_json::from_slice(j).ok())
        .ok_or_else(|| bad("has a damaged header".into()))?;
    let precision = format!("{:?}", cfg.precision).to_lowercase();
    if h.engine != engine || h.precision != precision {
        return Err(bad(format!(
            "was integrated on {} in {}, this run is on {engine} in {precision}: resume it with the same --backend and --precision",
            h.engine, h.precision
        )));
    }
    if h.build != crate::output::meta::BUILD_ID {
        return Err(bad(format!(
            "was written by build {} of duffsweep, this is build {} (the kernels may differ in their last digits): resume it with the binary that wrote it, or run the sweep again without --resume",
            h.build,
            crate::output::meta::BUILD_ID
        )));
    }
    if h.rows_hash != rows_hash {
        return Err(bad(format!(
            "was written by another sweep (rows hash {}, this one {rows_hash}: other flags or values, or another shard): resume it with the command that wrote it",
            h.rows_hash
        )));
    }
    let rows = cfg.row_range();
    let done = h.next_row.saturating_sub(rows.start);
    if h.next_row < rows.start || h.next_row > rows.end || h.rows_bytes != (done * ROW_BYTES) as u64
    {
        return Err(bad("has a damaged header (rows out of range)".into()));
    }
    let rp = rows_path(path);
    let mut log = Vec::new();
    std::fs::File::open(&rp)
        .and_then(|f| f.take(h.rows_bytes).read_to_end(&mut log))
        .map_err(|e| bad(format!("has no readable {} ({e})", rp.display())))?;
    if log.len() as u64 != h.rows_bytes {
        return Err(bad(format!(
            "lacks rows: {} holds {} of its {} bytes",
            rp.display(),
            log.len(),
            h.rows_bytes
        )));
    }
    let obs: Vec<Observables> = log
        .chunks_exact(ROW_BYTES)
        .map(decode)
        .collect::<Option<_>>()
        .ok_or_else(|| bad(format!("{} holds a damaged row", rp.display())))?;
    let states = if h.in_flight > 0 {
        let len = h.in_flight.min(rows.end - h.next_row);
        let inputs = chunk_inputs(cfg, h.next_row, len);
        let st = States::from_bytes(cfg, &inputs, cfg.precision, &bytes[16 + n..])
            .ok_or_else(|| bad("holds damaged states".into()))?;
        Some(st)
    } else {
        None
    };
    Ok((
        Resumed {
            rows: obs,
            progress: Progress {
                next_row: h.next_row,
                states,
            },
        },
        h.rows_bytes,
    ))
}
