//! Closed-loop decay rates: how fast a settled trajectory returns to its state after a small
//! kick, under the very phase fit and control that `sweep` runs (`duffsweep analyze decay`).
//!
//! Each trajectory is run to t-end in f64 by the CPU twin (`kernels::ensemble::run_steps`),
//! then continued twice from the same state — once as it is, once with x kicked by `eps`·A —
//! for `t_decay` more. The distance D(t) = |A′ − A|/A + |Ω′ − Ω|/Ω between the two runs' fitted
//! amplitude and rate (updated at every slot boundary) is sampled every step; its maxima over
//! blocks of two periods decay as e^{λt}, and λ is the least-squares slope of ln D over the
//! blocks between the kick's transient (the first block) and the round-off floor (D < 1e-11)
//! or, for a kick that grows, D > 1e-2. The phase of the orbit is neutral (a shifted orbit is
//! the same state for A and Ω), so λ is the slowest decay among the directions that move A or
//! Ω: negative where the closed loop is stable, positive where it is not. For the forced model
//! the fit only measures, and λ is the largest Floquet exponent ln|μ|/T of the orbit (tested
//! against `periodic`). No WGSL twin (host-side, f64).

use crate::config::SweepConfig;
use crate::engine::grid::{traj_params, Inputs};
use crate::engine::setup::{init_one, sim_for};
use crate::kernels::ensemble::{run_steps, Sim};
use crate::kernels::rhs::TrajParams;
use crate::layout::STATUS_RUNNING;

/// What one trajectory's decay measurement found.
#[derive(Clone, Debug, PartialEq)]
pub struct Decay {
    /// Fitted amplitude and rate at t-end (before the kick).
    pub amplitude: f64,
    pub frequency: f64,
    /// λ (per time unit); NaN when too few blocks were usable.
    pub rate: f64,
    /// Blocks in the fit, and D at the first and the last of them.
    pub blocks: usize,
    pub d_first: f64,
    pub d_last: f64,
}

/// D below this is round-off between the two runs.
pub const FLOOR: f64 = 1e-11;
/// D above this has left the linear regime.
pub const CEILING: f64 = 1e-2;

/// Measures λ for one trajectory of `cfg` (run in f64 whatever `cfg.precision` says).
pub fn decay_of(cfg: &SweepConfig, inp: &Inputs, eps: f64, t_decay: f64) -> Decay {
    let sim0 = sim_for::<f64>(cfg);
    let p: TrajParams<f64> = traj_params(inp);
    let mut base = init_one::<f64>(cfg, inp);
    run_steps(&mut base, &p, &sim0, 0, sim0.total_steps);
    let (amplitude, frequency) = (base.amp, base.rate);
    let nan = Decay {
        amplitude,
        frequency,
        rate: f64::NAN,
        blocks: 0,
        d_first: f64::NAN,
        d_last: f64::NAN,
    };
    if base.status != STATUS_RUNNING || !(amplitude > 0.0 && frequency > 0.0) {
        return nan;
    }
    let extra = (t_decay / cfg.dt).round() as u32;
    let sim = Sim {
        total_steps: sim0.total_steps + extra,
        ..sim0
    };
    let mut kicked = base.clone();
    kicked.x += eps * amplitude;
    let block = ((2.0 * std::f64::consts::TAU / frequency / cfg.dt).round() as u32).max(1);
    let (mut ts, mut ds) = (Vec::new(), Vec::new());
    let mut step = sim0.total_steps;
    while step < sim.total_steps {
        let n = block.min(sim.total_steps - step);
        let mut dmax: f64 = 0.0;
        for k in 0..n {
            run_steps(&mut base, &p, &sim, step + k, 1);
            run_steps(&mut kicked, &p, &sim, step + k, 1);
            let d = (kicked.amp - base.amp).abs() / base.amp
                + (kicked.rate - base.rate).abs() / base.rate;
            dmax = dmax.max(if d.is_finite() { d } else { f64::INFINITY });
        }
        step += n;
        ts.push((step - sim0.total_steps) as f64 * cfg.dt);
        ds.push(dmax);
        if !(FLOOR..=CEILING).contains(&dmax) {
            break;
        }
    }
    // The first block holds the kick's own transient (the fit's window filling with it).
    let used: Vec<(f64, f64)> = ts
        .iter()
        .zip(&ds)
        .skip(1)
        .filter(|(_, &d)| (FLOOR..=CEILING).contains(&d))
        .map(|(&t, &d)| (t, d.ln()))
        .collect();
    if used.len() < 4 {
        return Decay {
            blocks: used.len(),
            ..nan
        };
    }
    let n = used.len() as f64;
    let (mt, my) = (
        used.iter().map(|u| u.0).sum::<f64>() / n,
        used.iter().map(|u| u.1).sum::<f64>() / n,
    );
    let (sxy, sxx) = used.iter().fold((0.0, 0.0), |(a, b), &(t, y)| {
        (a + (t - mt) * (y - my), b + (t - mt) * (t - mt))
    });
    Decay {
        amplitude,
        frequency,
        rate: sxy / sxx,
        blocks: used.len(),
        d_first: used[0].1.exp(),
        d_last: used[used.len() - 1].1.exp(),
    }
}
