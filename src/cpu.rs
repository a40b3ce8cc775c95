//! The CPU backend: runs the kernel twins (`kernels/`) on all cores with rayon, in f32 (the
//! mirror of the GPU) or f64 (the reference).

use crate::config::SweepConfig;
use crate::kernels::ensemble::{init_traj, run_steps, Sim, Traj};
use crate::kernels::real::Real;
use crate::observables::{observe, Observables};
use crate::sweep::grid::{initial, traj_params, Inputs};
use rayon::prelude::*;

/// The twin's run-wide settings for a sweep.
pub fn sim_for<F: Real>(cfg: &SweepConfig) -> Sim<F> {
    Sim {
        model: cfg.model.id(),
        method: match cfg.method {
            crate::config::Method::Rk4 => crate::layout::METHOD_RK4,
            crate::config::Method::Rk2 => crate::layout::METHOD_RK2,
        },
        dt: F::from_f64(cfg.dt),
        omega_lo: F::from_f64(cfg.omega_band.0),
        omega_hi: F::from_f64(cfg.omega_band.1),
        diverge_bound: F::from_f64(cfg.diverge_bound),
        measure_step: cfg.measure_step(),
        total_steps: cfg.total_steps(),
    }
}

/// Integrates one trajectory over the whole run and returns its final state.
pub fn run_one<F: Real>(cfg: &SweepConfig, inp: &Inputs) -> Traj<F> {
    let sim = sim_for::<F>(cfg);
    let p = traj_params::<F>(inp);
    let (x0, v0, x20, v20) = initial::<F>(inp);
    let mut t = init_traj(&p, &sim, x0, v0, x20, v20);
    run_steps(&mut t, &p, &sim, 0, sim.total_steps);
    t
}

/// Observables of a chunk of trajectories, in parallel.
pub fn run_chunk<F: Real>(cfg: &SweepConfig, inputs: &[Inputs]) -> Vec<Observables> {
    inputs
        .par_iter()
        .with_min_len(1)
        .map(|inp| observe(&run_one::<F>(cfg, inp), cfg.settle_tol))
        .collect()
}
