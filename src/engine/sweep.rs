//! The chunked run of a sweep, which hands each finished chunk's rows to a sink (the app writes
//! them); with `--ramp`, the ramped parameter's values run one after another from each other's
//! final states.

use super::grid::{chunk_inputs, Inputs};
use crate::config::SweepConfig;
use crate::engine::backend::{Engine, States};
use crate::engine::observables::{Observables, SectionPoint};
use crate::error::Result;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// A finished chunk as a sink gets it, to keep (no copy): its inputs, observables and section
/// points, one per trajectory, in row order.
pub type Chunk = (Vec<Inputs>, Vec<Observables>, Vec<Vec<SectionPoint>>);

/// Runs the whole sweep chunk by chunk, handing each finished chunk (in row order) to `sink`:
/// its inputs, observables and (with `--sections`, else empty lists) section crossings.
pub fn run_sweep(
    cfg: &SweepConfig,
    engine: &mut Engine,
    mut sink: impl FnMut(Chunk) -> Result<()>,
) -> Result<()> {
    let rows = cfg.row_range();
    let n = rows.len();
    let show = !cfg.quiet && std::io::stderr().is_terminal();
    let bar = if show {
        let b = ProgressBar::with_draw_target(Some(n as u64), ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} trajectories  {per_sec}  ETA {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    if cfg.ramp.is_some() {
        return run_ramp(cfg, engine, sink, bar);
    }
    // Rows are numbered as in the whole sweep; a shard runs its block of them.
    let chunk = engine.sweep_chunk_len(cfg);
    let mut done_rows = 0;
    engine.run_chunks(cfg, rows, chunk, |inputs, out| {
        done_rows += inputs.len();
        sink((inputs, out.obs, out.sections))?;
        bar.set_position(done_rows as u64);
        Ok(())
    })?;
    bar.finish_and_clear();
    Ok(())
}

/// `--ramp`: the product of the other inputs ("lanes") runs in parallel as usual, chunk by
/// chunk; within a chunk the ramped values run one after another, each from the previous
/// value's final states (`ensemble::continue_traj`). The observables (and sections) are kept and
/// written in the usual row order at the end.
fn run_ramp(
    cfg: &SweepConfig,
    engine: &mut Engine,
    mut sink: impl FnMut(Chunk) -> Result<()>,
    bar: ProgressBar,
) -> Result<()> {
    let Some(ramp) = cfg.ramp else {
        return Ok(());
    };
    let r = ramp.input as usize;
    let vals = cfg.values[r].1.clone();
    let nr = vals.len();
    let order: Vec<usize> = if ramp.down {
        (0..nr).rev().collect()
    } else {
        (0..nr).collect()
    };
    // Row index = outer · (nr · inner) + j · inner + inner index, j the ramp value's index.
    let inner: usize = cfg.values[r + 1..]
        .iter()
        .map(|(_, v)| v.len())
        .product::<usize>()
        * cfg.sample.as_ref().map_or(1, |s| s.n);
    let n = cfg.n_trajectories();
    let lanes = n / nr;
    let chunk = engine.chunk_len(cfg).min(lanes).max(1);
    let mut all: Vec<Option<Observables>> = vec![None; n];
    let mut all_sec: Vec<Vec<SectionPoint>> = vec![Vec::new(); n];
    let mut start = 0;
    let mut done = 0u64;
    while start < lanes {
        let len = chunk.min(lanes - start);
        let mut prev: Option<States> = None;
        for &j in &order {
            let mut one = cfg.clone();
            one.values[r].1 = vec![vals[j]];
            let inputs = chunk_inputs(&one, start, len);
            let (out, st) = engine.run_chunk_from(&one, &inputs, prev.as_ref())?;
            for (k, (o, sec)) in out.obs.into_iter().zip(out.sections).enumerate() {
                let lane = start + k;
                let row = (lane / inner) * nr * inner + j * inner + lane % inner;
                all[row] = Some(o);
                all_sec[row] = sec;
            }
            prev = Some(st);
            done += len as u64;
            bar.set_position(done);
        }
        start += len;
    }
    bar.finish_and_clear();
    let mut s = 0;
    while s < n {
        let len = chunk.min(n - s);
        let inputs = chunk_inputs(cfg, s, len);
        let obs: Vec<Observables> = all[s..s + len]
            .iter_mut()
            .map(|o| o.take().expect("every ramp row was run"))
            .collect();
        let sec: Vec<Vec<SectionPoint>> =
            all_sec[s..s + len].iter_mut().map(std::mem::take).collect();
        sink((inputs, obs, sec))?;
        s += len;
    }
    Ok(())
}

/// Where a checkpointed run stands: the rows before `next_row` are finished (handed to the
/// sink); the chunk that starts at `next_row` is in flight at `states` (None: not started).
pub struct Progress {
    pub next_row: usize,
    pub states: Option<States>,
}

/// [`run_sweep`] in segments of about `segment_s` seconds each, from `resume` (a checkpoint's
/// progress, or the start of the rows): after every segment and every finished chunk
/// `at_segment` sees the progress (the app writes a checkpoint when one is due). Each chunk's
/// segments joined end to end are its whole run, so the rows are those of `run_sweep`, bit for
/// bit. Not for ramps (their values run one after another) or sections (the section rings are
/// not part of a segment's states); the config refuses those combinations.
pub fn run_sweep_segmented(
    cfg: &SweepConfig,
    engine: &mut Engine,
    resume: Progress,
    segment_s: f64,
    mut sink: impl FnMut(Chunk) -> Result<()>,
    mut at_segment: impl FnMut(&Progress) -> Result<()>,
) -> Result<()> {
    let rows = cfg.row_range();
    let chunk = engine.chunk_len(cfg);
    let total = cfg.total_steps();
    let (mut start, mut states) = (resume.next_row.max(rows.start), resume.states);
    while start < rows.end {
        // A resumed chunk keeps the length it was checkpointed with.
        let len = states
            .as_ref()
            .map_or(chunk.min(rows.end - start), |s| s.len());
        let inputs = chunk_inputs(cfg, start, len);
        // First segment: about 2^22 trajectory-steps, then aimed at `segment_s`.
        let mut steps_per = ((1u64 << 22) / len as u64).clamp(1, total.max(1) as u64) as u32;
        loop {
            let from = states.as_ref().map_or(0, States::steps_done);
            if from >= total && states.is_some() {
                break;
            }
            let to = from.saturating_add(steps_per).min(total);
            let mut seg = cfg.clone();
            seg.stop_at = Some(to);
            let t0 = std::time::Instant::now();
            states = Some(engine.run_segment(&seg, &inputs, states.take())?);
            let el = t0.elapsed().as_secs_f64().max(1e-3);
            let scale = (segment_s / el).clamp(0.25, 4.0);
            steps_per = ((steps_per as f64 * scale) as u32).clamp(1, total.max(1));
            if to < total {
                let p = Progress {
                    next_row: start,
                    states,
                };
                at_segment(&p)?;
                states = p.states;
            }
        }
        let done = states.take().expect("a chunk's segments ran");
        let out = super::backend::observe_states(cfg, &done);
        sink((inputs, out.obs, out.sections))?;
        start += len;
        at_segment(&Progress {
            next_row: start,
            states: None,
        })?;
    }
    Ok(())
}
