//! The ensemble layout: the Cartesian product of the swept inputs, one trajectory per
//! combination, in row-major order of the CSV columns (`phi0` varies slowest, `v2_0` fastest);
//! with `--points`, the file's rows (in file order) vary slower still; with `--sample`, the
//! sample's starts (`config::sample`) vary faster than every input.

use crate::config::SweepConfig;
use crate::kernels::real::Real;
use crate::kernels::rhs::TrajParams;
use crate::models::Input;

/// Number of inputs (CSV input columns).
pub const N_INPUTS: usize = Input::ALL.len();

/// One trajectory's inputs, in `Input::ALL` order, then [`ORBIT_OMEGA`].
pub type Inputs = [f64; N_INPUTS + 1];

/// Slot of [`Inputs`] after the inputs: the frequency Ω of the periodic orbit the row starts
/// on, for `--points` rows from `analyze periodic` (`config::Points::orbit_omega`); NaN for
/// every other start. Not an input column: the CSV shows the inputs only.
pub const ORBIT_OMEGA: usize = N_INPUTS;

/// Inputs of trajectory `index` of the sweep.
pub fn inputs_at(cfg: &SweepConfig, index: usize) -> Inputs {
    let mut out = [0.0; N_INPUTS + 1];
    out[ORBIT_OMEGA] = f64::NAN;
    let mut rem = index;
    // `--sample`: the start's index in the sample varies fastest.
    let drawn = cfg.sample.as_ref().map(|s| {
        let j = rem % s.n;
        rem /= s.n;
        (s, j)
    });
    for k in (0..N_INPUTS).rev() {
        let vals = &cfg.values[k].1;
        out[k] = vals[rem % vals.len()];
        rem /= vals.len();
    }
    if let Some(p) = &cfg.points {
        // What is left of the index is the row (its columns have single placeholders above).
        for (c, &i) in p.columns.iter().enumerate() {
            out[i as usize] = p.rows[rem][c];
        }
        if let Some(w) = &p.orbit_omega {
            out[ORBIT_OMEGA] = w[rem];
        }
    }
    if let Some((s, j)) = drawn {
        for (d, b) in s.dims.iter().enumerate() {
            out[b.input as usize] = s.value(j, d);
        }
    }
    out
}

/// The frequency of the orbit a trajectory starts on (see [`ORBIT_OMEGA`]), if any.
pub fn orbit_omega<F: Real>(inp: &Inputs) -> Option<F> {
    let w = inp[ORBIT_OMEGA];
    w.is_finite().then(|| F::from_f64(w))
}

/// Inputs of trajectories `start..start + len`.
pub fn chunk_inputs(cfg: &SweepConfig, start: usize, len: usize) -> Vec<Inputs> {
    (start..start + len).map(|i| inputs_at(cfg, i)).collect()
}

/// Kernel parameters of one trajectory.
pub fn traj_params<F: Real>(inp: &Inputs) -> TrajParams<F> {
    let g = |i: Input| F::from_f64(inp[i as usize]);
    TrajParams {
        phi0: g(Input::Phi0),
        f0: g(Input::F0),
        omega_drive: g(Input::OmegaDrive),
        alpha: g(Input::Alpha),
        q_inv: g(Input::QInv),
        beta: g(Input::Beta),
        omega2: g(Input::Omega2),
        q2_inv: g(Input::Q2Inv),
        j1: g(Input::J1),
        j2: g(Input::J2),
    }
}

/// Initial conditions (x0, v0, x2_0, v2_0) of one trajectory.
pub fn initial<F: Real>(inp: &Inputs) -> (F, F, F, F) {
    let g = |i: Input| F::from_f64(inp[i as usize]);
    (g(Input::X0), g(Input::V0), g(Input::X2_0), g(Input::V2_0))
}
