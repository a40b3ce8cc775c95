//! Sweeps: ranges, the ensemble layout, and the chunked run that streams rows to a sink.

pub mod grid;
pub mod range;

use crate::backend::Engine;
use crate::config::SweepConfig;
use crate::error::Result;
use crate::observables::Observables;
use grid::{chunk_inputs, Inputs};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// Runs the whole sweep chunk by chunk, handing each finished chunk (in row order) to `sink`.
pub fn run_sweep(
    cfg: &SweepConfig,
    engine: &mut Engine,
    mut sink: impl FnMut(&[Inputs], &[Observables]) -> Result<()>,
) -> Result<()> {
    let n = cfg.n_trajectories();
    let chunk = engine.chunk_len(cfg);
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
    let mut start = 0;
    while start < n {
        let len = chunk.min(n - start);
        let inputs = chunk_inputs(cfg, start, len);
        let obs = engine.run_chunk(cfg, &inputs)?;
        sink(&inputs, &obs)?;
        start += len;
        bar.set_position(start as u64);
    }
    bar.finish_and_clear();
    Ok(())
}
