//! Closed-loop Floquet multipliers: the stability of a periodic orbit under phase control with
//! this very estimator, computed from the loop itself rather than inferred from the folds.
//!
//! The closed loop of the kernel — the mechanical state, the force phasor, the basis clock and
//! the open slot's integrals, the ring of slot integrals and boundary samples, the sliding and
//! fresh sums, Ω̂ and the last fitted phase — is a finite-dimensional map over a whole number of
//! steps. Started on the orbit (`setup::init_on_orbit`), run until the loop has closed and
//! locked, its Jacobian over two periods is computed exactly by running the f64 twin itself
//! (`kernels::ensemble::run_steps`) on dual numbers (`kernels::dual`), 16 directions at a
//! time. Its eigenvalues are the squares of the closed-loop Floquet multipliers μ.
//!
//! - **The step.** So that two periods are a whole number of steps and the orbit is a fixed
//!   point of the two-period map, the step is dt' = T/P with P the odd number of steps nearest
//!   T/dt (|dt' − dt| ≤ dt²/T; the multipliers converge as dt⁴, like the fit). Two periods, not
//!   one: the sample-time ring holds two periods of boundaries and the local time origin moves
//!   once per two periods, so after 2P steps every field means what it meant before.
//! - **The neutral directions.** Under phase control two multipliers tend to 1 as dt → 0: the
//!   shifts along the orbit and of the basis clock against it (the fit measures the phase of x
//!   against the clock and sets the force's against the same clock). In the kernel as it steps,
//!   one is 1 to ~1e-11 and the other is 1 − O(dt) (~1 − 3e-3 per period at dt = 0.01; the map
//!   is smooth there: its dual derivative equals central differences). The second is told apart
//!   from a slow physical mode by halving the step: its gap to 1 halves, a physical one's
//!   changes by a few per mille. The forced model's fit only measures, and its loop is (x, v,
//!   drive phase): one neutral direction. The largest modulus of the others is
//!   `loop_multiplier_max`, and ln of it over T is `loop_decay_rate` (negative: stable).
//! - **Fields left out.** Those that never act back on the dynamics (the measurement: peak,
//!   Kahan sums, minima and maxima, the reported amp and rate), and x2, v2 and their integrals
//!   outside the coupled model (they would stay unit eigenvalues of a mode that is not there).
//!
//! Checked (tests/loop_floquet.rs) against the forced model's monodromy matrix
//! (`analysis::periodic`), the weakly nonlinear limit −Q⁻¹/2, and `analyze decay`'s kicks.
//! No WGSL twin (host-side, f64).

use super::grid::{initial, orbit_omega, traj_params, Inputs};
use super::setup::{init_on_orbit, init_traj, sim_for};
use crate::config::SweepConfig;
use crate::kernels::dual::Dual;
use crate::kernels::ensemble::{run_steps, Sim, Traj};
use crate::kernels::phase_fit::TWO_PI;
use crate::kernels::real::Real;
use crate::kernels::rhs::TrajParams;
use crate::layout::{
    MODEL_COUPLED, MODEL_FORCED, NFIT, NTIME, RING_DB, RING_F, RING_LEN, RING_T, RING_X2C,
    RING_X2S, RING_XC, RING_XS, STATUS_RUNNING,
};
use nalgebra::{Complex, DMatrix, Schur};
use rayon::prelude::*;

/// What the closed loop's Jacobian says about one orbit.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopFloquet {
    /// Largest |μ| among the non-neutral multipliers.
    pub multiplier_max: f64,
    /// ln(multiplier_max)/T: the slowest decay (negative) or the growth (positive) under the loop.
    pub decay_rate: f64,
    /// The multipliers set apart as neutral, |μ − 1| for each: the one closest to 1 (~1e-10),
    /// then, under phase control, the second, whose gap is O(dt) (~3e-3 at dt = 0.01).
    pub neutral_gap: Vec<f64>,
    /// All multipliers μ (square roots of the two-period map's eigenvalues, principal branch).
    pub multipliers: Vec<Complex<f64>>,
    /// ln|μ|/T of the non-neutral multipliers, slowest decay (or fastest growth) first.
    pub rates: Vec<f64>,
    /// The step used (dt' = T/P) and P.
    pub dt: f64,
    pub steps_per_period: u32,
}

/// Directions per dual pass.
const CHUNK: usize = 16;
/// Periods run before the Jacobian: one fills the window with the loop open, 1.5 more fill the
/// sample-time ring for the centroid rate, the rest let the discrete loop settle onto its own
/// fixed point (within O(dt⁴) of the exact orbit).
const WARM_PERIODS: u32 = 4;

/// One coordinate of the loop's state.
#[derive(Clone, Copy, Debug)]
enum Coord {
    Float(usize),
    Ring(usize),
}

/// The dynamical coordinates of `model`'s loop.
fn coords(model: u32) -> Vec<Coord> {
    const SECOND_MODE: &[&str] = &[
        "x2", "v2", "k2c", "k2s", "sum_2c", "sum_2s", "acc_2c", "acc_2s",
    ];
    let names = Traj::<f64>::FLOAT_NAMES;
    if model == MODEL_FORCED {
        // The fit only measures; rc, rs are the drive's fixed rotation.
        return ["x", "v", "cd", "sd"]
            .iter()
            .filter_map(|n| names.iter().position(|m| m == n).map(Coord::Float))
            .collect();
    }
    let coupled = model == MODEL_COUPLED;
    // The loop's own fields come first in the state; the measurement starts at `amp`.
    let mut out: Vec<Coord> = names
        .iter()
        .take_while(|n| **n != "amp")
        .enumerate()
        .filter(|(_, n)| coupled || !SECOND_MODE.contains(n))
        .map(|(i, _)| Coord::Float(i))
        .collect();
    let n = NFIT as u32;
    let mut blocks = vec![RING_XC, RING_XS, RING_F, RING_DB];
    if coupled {
        blocks.extend([RING_X2C, RING_X2S]);
    }
    for b in blocks {
        out.extend((0..n).map(|k| Coord::Ring((b * n + k) as usize)));
    }
    out.extend((0..NTIME as u32).map(|k| Coord::Ring((RING_T * n + k) as usize)));
    debug_assert!(out
        .iter()
        .all(|c| !matches!(c, Coord::Ring(r) if *r >= RING_LEN)));
    out
}

fn get<F: Real>(t: &Traj<F>, floats: &[F], c: Coord) -> F {
    match c {
        Coord::Float(i) => floats[i],
        Coord::Ring(r) => t.ring[r],
    }
}

/// `t` in dual numbers, with coordinates `dirs` (indices into `coords`) as the variables.
fn seeded<const K: usize>(
    t: &Traj<f64>,
    all: &[Coord],
    dirs: std::ops::Range<usize>,
    like: Traj<Dual<K>>,
) -> Traj<Dual<K>> {
    let mut d = like;
    let mut floats: Vec<Dual<K>> = t.floats().into_iter().map(Dual::cst).collect();
    d.set_ints(&t.ints());
    for (r, v) in d.ring.iter_mut().zip(t.ring.iter()) {
        *r = Dual::cst(*v);
    }
    for (j, k) in dirs.enumerate() {
        match all[k] {
            Coord::Float(i) => floats[i] = Dual::var(floats[i].v, j),
            Coord::Ring(r) => d.ring[r] = Dual::var(t.ring[r], j),
        }
    }
    d.set_floats(&floats);
    d
}

fn dual_params<const K: usize>(p: &TrajParams<f64>) -> TrajParams<Dual<K>> {
    let c = Dual::<K>::cst;
    TrajParams {
        phi0: c(p.phi0),
        f0: c(p.f0),
        omega_drive: c(p.omega_drive),
        alpha: c(p.alpha),
        q_inv: c(p.q_inv),
        beta: c(p.beta),
        omega2: c(p.omega2),
        q2_inv: c(p.q2_inv),
        j1: c(p.j1),
        j2: c(p.j2),
    }
}

fn dual_sim<const K: usize>(s: &Sim<f64>) -> Sim<Dual<K>> {
    let c = Dual::<K>::cst;
    Sim {
        model: s.model,
        method: s.method,
        dt: c(s.dt),
        omega_lo: c(s.omega_lo),
        omega_hi: c(s.omega_hi),
        diverge_bound: c(s.diverge_bound),
        measure_step: s.measure_step,
        total_steps: s.total_steps,
        sec_k: 0,
        sec_from: u32::MAX,
        sec_c: c(1.0),
        sec_s: c(0.0),
        lyap: 0,
        lyap_from: u32::MAX,
    }
}

/// The loop's Floquet multipliers for the orbit trajectory `inp` of `cfg` starts on: a
/// `--points` row of `analyze periodic` (self-sustained, coupled: its frequency is in `inp`),
/// or, forced, the state (x0, v0) at drive phase zero of a periodic orbit at Ω = omega_drive.
/// `None` when the trajectory has no orbit frequency, leaves the divergence bound, or the
/// eigenvalues do not converge.
pub fn loop_floquet(cfg: &SweepConfig, inp: &Inputs) -> Option<LoopFloquet> {
    let forced = cfg.model.id() == MODEL_FORCED;
    let p: TrajParams<f64> = traj_params(inp);
    let omega = if forced {
        p.omega_drive
    } else {
        orbit_omega::<f64>(inp)?
    };
    if !(omega > 0.0 && omega.is_finite()) {
        return None;
    }
    let period = TWO_PI / omega;
    let steps = ((period / cfg.dt - 1.0) / 2.0).round().max(NFIT as f64) as u32 * 2 + 1;
    let (x0, v0, x20, v20) = initial::<f64>(inp);
    let y0 = [x0, v0, x20, v20];
    let base = sim_for::<f64>(cfg);
    let lams = two_period_eigenvalues(&base, &p, y0, omega, steps)?;
    let mus: Vec<Complex<f64>> = lams.iter().map(|e| e.sqrt()).collect();
    let gap = |m: &Complex<f64>| (m - 1.0).norm();
    let by_gap = |v: &[Complex<f64>]| {
        let mut o: Vec<usize> = (0..v.len()).collect();
        o.sort_by(|&a, &b| gap(&v[a]).total_cmp(&gap(&v[b])));
        o
    };
    let order = by_gap(&mus);
    let mut neutral = vec![*order.first()?];
    if !forced {
        neutral.push(clock_mode(&mus, &order, || {
            Some(
                two_period_eigenvalues(&base, &p, y0, omega, 2 * steps + 1)?
                    .iter()
                    .map(|e| e.sqrt())
                    .collect(),
            )
        })?);
    }
    let neutral_gap: Vec<f64> = neutral.iter().map(|&i| gap(&mus[i])).collect();
    let multiplier_max = (0..mus.len())
        .filter(|i| !neutral.contains(i))
        .map(|i| mus[i].norm())
        .fold(0.0, f64::max);
    let mut rates: Vec<f64> = (0..mus.len())
        .filter(|i| !neutral.contains(i))
        .map(|i| mus[i].norm().ln() / period)
        .collect();
    rates.sort_by(|a, b| b.total_cmp(a));
    Some(LoopFloquet {
        multiplier_max,
        decay_rate: multiplier_max.ln() / period,
        neutral_gap,
        multipliers: mus,
        rates,
        dt: period / steps as f64,
        steps_per_period: steps,
    })
}

/// Candidates for the clock's neutral mode: this many multipliers next closest to 1.
const CANDIDATES: usize = 6;
/// A second multiplier this close to 1 is the clock's (both neutral modes are then exact to
/// round-off, as on the Fig. 4 plateau), with no need to halve the step.
const EXACT_GAP: f64 = 1e-6;

/// Index (into `mus`, ordered by gap to 1 in `order`) of the clock's neutral mode: the second
/// closest to 1 if it is within `EXACT_GAP`, else the candidate whose gap to 1 shrinks most
/// (at least 1.4×; ≈ 2× for the clock) at half the step (`fine`, computed only then); if none
/// shrinks so, the second closest to 1.
fn clock_mode(
    mus: &[Complex<f64>],
    order: &[usize],
    fine: impl FnOnce() -> Option<Vec<Complex<f64>>>,
) -> Option<usize> {
    let gap = |m: &Complex<f64>| (m - 1.0).norm();
    let second = *order.get(1)?;
    if gap(&mus[second]) < EXACT_GAP {
        return Some(second);
    }
    let fine = fine()?;
    let best = order
        .iter()
        .skip(1)
        .take(CANDIDATES)
        .map(|&i| {
            let near = fine
                .iter()
                .min_by(|a, b| (*a - mus[i]).norm().total_cmp(&(*b - mus[i]).norm()))
                .map_or(f64::NAN, gap);
            (i, gap(&mus[i]) / near.max(1e-300))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    Some(if best.1 > 1.4 { best.0 } else { second })
}

/// Eigenvalues of the loop's Jacobian over two periods, the period being `steps` steps.
fn two_period_eigenvalues(
    base: &Sim<f64>,
    p: &TrajParams<f64>,
    y0: [f64; 4],
    omega: f64,
    steps: u32,
) -> Option<Vec<Complex<f64>>> {
    let forced = base.model == MODEL_FORCED;
    let sim = Sim {
        dt: TWO_PI / omega / steps as f64,
        // No measurement (the forced model's fit, which only measures, never starts).
        measure_step: u32::MAX,
        total_steps: u32::MAX,
        ..*base
    };
    let mut t = if forced {
        init_traj(p, &sim, y0[0], y0[1], y0[2], y0[3])
    } else {
        init_on_orbit(p, &sim, y0, omega)
    };
    // Warm-up, then half a period more: the Jacobian's ends lie mid-period.
    let a = WARM_PERIODS * steps + steps / 2;
    run_steps(&mut t, p, &sim, 0, a);
    if t.status != STATUS_RUNNING {
        return None;
    }
    let all = coords(sim.model);
    let n = all.len();
    let chunks: Vec<usize> = (0..n).step_by(CHUNK).collect();
    let cols: Vec<Option<Vec<[f64; CHUNK]>>> = chunks
        .par_iter()
        .map(|&first| {
            let pd = dual_params::<CHUNK>(p);
            let sd = dual_sim::<CHUNK>(&sim);
            let z = Dual::cst(0.0);
            let like = init_traj(&pd, &sd, z, z, z, z);
            let mut d = seeded(&t, &all, first..(first + CHUNK).min(n), like);
            run_steps(&mut d, &pd, &sd, a, 2 * steps);
            if d.status != STATUS_RUNNING {
                return None;
            }
            let floats = d.floats();
            Some(all.iter().map(|&c| get(&d, &floats, c).d).collect())
        })
        .collect();
    let mut jac = DMatrix::<f64>::zeros(n, n);
    for (&first, col) in chunks.iter().zip(cols) {
        let col = col?;
        for (r, row) in col.iter().enumerate() {
            for j in 0..CHUNK.min(n - first) {
                jac[(r, first + j)] = row[j];
            }
        }
    }
    if !jac.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(
        Schur::try_new(jac, 1e-14, 100_000)?
            .complex_eigenvalues()
            .iter()
            .copied()
            .collect(),
    )
}
