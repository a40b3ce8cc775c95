//! `analyze edge` under phase control (self-sustained and coupled models): edge tracking in the
//! closed loop's whole state. The loop is the mechanical state and the estimator's (force
//! phasor, basis clock, open slot, ring of slot integrals and boundary times, sums, Ω̂), so a
//! pair's ends are whole kernel states, f64, and a point between them is the state interpolated
//! field by field; both ends are kept in the same discrete mode (slot, ring fill, local time
//! origin), where the kernel's map is continuous in the floats.
//!
//! 1. The box's starts reaching the two attractors are paired and bisected as starts (a fresh
//!    estimator each, as any start): [`SECTIONS`](super::edge) points along each segment, each
//!    run to t-end and told by the attractor its (Ω, A, A2) is nearest.
//! 2. Both ends then run on together one nominal period (2π/Ω* in whole steps, Ω* the frequency
//!    of the attractor of larger A) at a time, as ramps continue: the state, estimator included,
//!    goes on, only the measurement restarts. A pair one end of which crossed a slot boundary
//!    a step before the other takes single steps (both ends) until their modes agree; if they
//!    still differ after two (their local time origins moved a step apart), the second end
//!    takes the first's estimator with its own mechanical state.
//! 3. Once their scaled distance exceeds 10³·eps (at most 10⁻⁴), the pair is bisected again
//!    (stagger-and-step; Attractors.jl's `edgetracking`), so the ends stay within the linear
//!    neighbourhood of the saddle while each bisection round costs 16 runs per pair.
//! 4. The edge state (the midpoint) has settled once its estimator's Ω̂ and fitted A change by
//!    less than `--edge-tol` (relative) in one period, or after `--periods`. It is run on to the
//!    force's next phase zero (to within half a step), carried back to exactly zero by one RK4
//!    step of the mechanical equations, and handed to the phase-control shooting of `analyze
//!    periodic` (`OrbitParams::polish`), whose orbit's stability is the closed loop's own
//!    (`engine::loop_floquet`): its largest non-neutral multiplier and how many lie outside the
//!    unit circle (one, for a saddle of the loop).
//!
//! No WGSL twin (host-side; the runs are the engine's, on either backend).

use super::edge::{bisect_by, nearest, orbit_params_of, sides_of, BoxRun, Found};
use crate::analysis::attractors::COORDS;
use crate::config::SweepConfig;
use crate::engine::backend::{Engine, States};
use crate::engine::grid::{traj_params, Inputs, ORBIT_OMEGA};
use crate::engine::loop_floquet::loop_floquet;
use crate::error::{Error, Result};
use crate::kernels::ensemble::Traj;
use crate::kernels::rhs::{accel1, accel2};
use crate::models::{Input, Model};

type State = Traj<f64>;

/// The initial-condition inputs, in the order of a mechanical state.
const IC: [Input; 4] = [Input::X0, Input::V0, Input::X2_0, Input::V2_0];

/// Whether two states are in the same discrete mode of the kernel (same open slot, ring fill,
/// local time origin and status), where interpolating their floats is meaningful.
fn same_mode(a: &State, b: &State) -> bool {
    (a.head, a.count, a.nloc, a.status) == (b.head, b.count, b.nloc, b.status)
}

/// The state a fraction `t` of the way from `a` to `b`, every float and ring entry interpolated
/// (the integers are `a`'s: both ends are in one mode).
fn lerp_state(a: &State, b: &State, t: f64) -> State {
    let mut m = a.clone();
    let (fa, fb) = (a.floats(), b.floats());
    let f: Vec<f64> = fa.iter().zip(&fb).map(|(x, y)| x + t * (y - x)).collect();
    m.set_floats(&f);
    for ((r, x), y) in m.ring.iter_mut().zip(&a.ring).zip(&b.ring) {
        *r = x + t * (y - x);
    }
    m
}

fn mech(s: &State) -> [f64; 4] {
    [s.x, s.v, s.x2, s.v2]
}

fn f64_states(s: States) -> Result<Vec<State>> {
    match s {
        States::F64(v) => Ok(v),
        States::F32(_) => Err(Error::Backend(
            "analyze edge runs in f64, but the engine returned f32 states".into(),
        )),
    }
}

/// Runs `states` (all at the parameters of `input`) on under `cfg`: the observables and the
/// final states, in chunks the engine takes.
fn run_states(
    engine: &mut Engine,
    cfg: &SweepConfig,
    input: &Inputs,
    states: &[State],
) -> Result<(Vec<crate::engine::observables::Observables>, Vec<State>)> {
    let (mut obs, mut out) = (Vec::new(), Vec::new());
    for part in states.chunks(engine.chunk_cap(cfg)) {
        let ins = vec![*input; part.len()];
        let (o, st) = engine.run_chunk_from(cfg, &ins, Some(&States::F64(part.to_vec())))?;
        obs.extend(o.obs);
        out.extend(f64_states(st)?);
    }
    Ok((obs, out))
}

/// `cfg` cut to `steps` steps, measured over all of them, with no sections or tangent.
fn steps_cfg(cfg: &SweepConfig, steps: f64) -> SweepConfig {
    let mut c = cfg.clone();
    (c.sections, c.lyapunov) = (None, None);
    c.t_end = steps * c.dt;
    c.t_measure = c.t_end;
    c
}

/// Runs both ends of the pairs `idx` on under `cfg`.
fn run_pairs(
    engine: &mut Engine,
    cfg: &SweepConfig,
    input: &Inputs,
    pairs: &mut [(State, State)],
    idx: &[usize],
) -> Result<()> {
    let ends: Vec<State> = idx
        .iter()
        .flat_map(|&j| [pairs[j].0.clone(), pairs[j].1.clone()])
        .collect();
    let (_, st) = run_states(engine, cfg, input, &ends)?;
    for (n, &j) in idx.iter().enumerate() {
        pairs[j] = (st[2 * n].clone(), st[2 * n + 1].clone());
    }
    Ok(())
}

/// Brings the pairs `idx` into one mode each: a pair one end of which crossed a slot boundary a
/// step before the other takes single steps, both ends together so they stay at one time, until
/// the other has crossed too; a pair still apart after two (their local time origins moved a
/// step apart) gives its second end the first's estimator, keeping its own mechanical state.
fn align(
    engine: &mut Engine,
    cfg: &SweepConfig,
    input: &Inputs,
    pairs: &mut [(State, State)],
    idx: &[usize],
) -> Result<()> {
    let one = steps_cfg(cfg, 1.0);
    for _ in 0..2 {
        let off: Vec<usize> = idx
            .iter()
            .copied()
            .filter(|&j| !same_mode(&pairs[j].0, &pairs[j].1))
            .collect();
        if off.is_empty() {
            return Ok(());
        }
        run_pairs(engine, &one, input, pairs, &off)?;
    }
    for &j in idx {
        let p = &mut pairs[j];
        if !same_mode(&p.0, &p.1) {
            let mut b = p.0.clone();
            [b.x, b.v, b.x2, b.v2] = mech(&p.1);
            p.1 = b;
        }
    }
    Ok(())
}

/// The pairs `idx` bisected again as whole states until their ends are within `eps`; whether
/// each still straddles the boundary.
#[allow(clippy::too_many_arguments)]
fn rebisect(
    engine: &mut Engine,
    cfg: &SweepConfig,
    input: &Inputs,
    pairs: &mut [(State, State)],
    idx: &[usize],
    att: &[[f64; COORDS]],
    scale: &[f64; 4],
    eps: f64,
) -> Result<Vec<bool>> {
    let mut sub: Vec<(State, State)> = idx.iter().map(|&j| pairs[j].clone()).collect();
    let dist = |a: &State, b: &State| super::edge::scaled_dist(&mech(a), &mech(b), scale);
    let ok = bisect_by(&mut sub, eps, dist, lerp_state, |pts| {
        let (o, _) = run_states(engine, cfg, input, pts)?;
        Ok(o.iter().map(|o| nearest(o, att)).collect())
    })?;
    for (n, &j) in idx.iter().enumerate() {
        pairs[j] = sub[n].clone();
    }
    Ok(ok)
}

/// Edge tracking under phase control; `opts` = (pairs, eps, edge-tol, periods), `scale` the
/// distance's (A*, Ω*A*, A2*, Ω*A2*).
pub(crate) fn track(
    fb: &mut BoxRun,
    opts: (usize, f64, f64, usize),
    scale: [f64; 4],
) -> Result<Vec<Found>> {
    let (pairs_n, eps, edge_tol, periods) = opts;
    let att: Vec<[f64; COORDS]> = vec![fb.basins[0].mean, fb.basins[1].mean];
    let (m0, m1) = (fb.members(fb.basins[0].id), fb.members(fb.basins[1].id));
    let k = pairs_n.min(m0.len()).min(m1.len());
    let ic = |r: usize| IC.map(|i| fb.inputs[r][i as usize]);
    let mut starts: Vec<([f64; 4], [f64; 4])> = (0..k)
        .map(|j| (ic(m0[j * m0.len() / k]), ic(m1[j * m1.len() / k])))
        .collect();
    let base = fb.inputs[0];
    let with = |s: &[f64; 4]| {
        let mut i = base;
        for (c, &inp) in IC.iter().enumerate() {
            i[inp as usize] = s[c];
        }
        i
    };
    let mut class_cfg = fb.class_cfg.clone();
    (class_cfg.sections, class_cfg.lyapunov) = (None, None);
    let period_steps = (std::f64::consts::TAU / fb.omega / class_cfg.dt)
        .round()
        .max(1.0);
    let step_cfg = steps_cfg(&class_cfg, period_steps);
    let engine = &mut fb.engine;
    let dist = |a: &[f64; 4], b: &[f64; 4]| super::edge::scaled_dist(a, b, &scale);
    // 1. The starts, bisected with a fresh estimator each.
    let lerp4 = |a: &[f64; 4], b: &[f64; 4], t: f64| [0, 1, 2, 3].map(|c| a[c] + t * (b[c] - a[c]));
    bisect_by(&mut starts, eps, dist, lerp4, |pts| {
        let ins: Vec<Inputs> = pts.iter().map(with).collect();
        sides_of(engine, &class_cfg, &ins, &att)
    })?;
    // 2. Their first period, from t = 0, makes them whole states.
    let ins: Vec<Inputs> = starts
        .iter()
        .flat_map(|(a, b)| [with(a), with(b)])
        .collect();
    let (_, st) = engine.run_chunk_from(&step_cfg, &ins, None)?;
    let st = f64_states(st)?;
    let mut pairs: Vec<(State, State)> = (0..k)
        .map(|j| (st[2 * j].clone(), st[2 * j + 1].clone()))
        .collect();
    let all: Vec<usize> = (0..k).collect();
    align(engine, &step_cfg, &base, &mut pairs, &all)?;
    let sdist = |a: &State, b: &State| dist(&mech(a), &mech(b));
    let diverge = (1e3 * eps).min(1e-4).max(2.0 * eps);
    let mut alive = rebisect(
        engine, &class_cfg, &base, &mut pairs, &all, &att, &scale, eps,
    )?;
    // 3. Stagger and step until the edge state settles.
    let fingerprint = |p: &(State, State)| {
        let m = lerp_state(&p.0, &p.1, 0.5);
        [m.omega_hat, m.amp]
    };
    let mut moved = vec![f64::INFINITY; k];
    let mut done = vec![0usize; k];
    for it in 1..=periods {
        let open: Vec<usize> = (0..k)
            .filter(|&j| alive[j] && moved[j] >= edge_tol)
            .collect();
        if open.is_empty() {
            break;
        }
        let before: Vec<[f64; 2]> = open.iter().map(|&j| fingerprint(&pairs[j])).collect();
        run_pairs(engine, &step_cfg, &base, &mut pairs, &open)?;
        align(engine, &step_cfg, &base, &mut pairs, &open)?;
        let wide: Vec<usize> = open
            .iter()
            .copied()
            .filter(|&j| sdist(&pairs[j].0, &pairs[j].1) >= diverge)
            .collect();
        if !wide.is_empty() {
            let ok = rebisect(
                engine, &class_cfg, &base, &mut pairs, &wide, &att, &scale, eps,
            )?;
            for (n, ok) in ok.into_iter().enumerate() {
                alive[wide[n]] &= ok;
            }
        }
        for (n, &j) in open.iter().enumerate() {
            let now = fingerprint(&pairs[j]);
            moved[j] = (0..2)
                .map(|c| ((now[c] - before[n][c]) / now[c]).abs())
                .fold(0.0, f64::max);
            done[j] = it;
        }
    }
    // 4. Each edge state at the force's phase zero, polished, and its loop's multipliers.
    let op = orbit_params_of(&fb.box_cfg, 2000);
    let phi0 = base[Input::Phi0 as usize];
    let cfg = fb.box_cfg.clone();
    let mut found = Vec::with_capacity(k);
    for (j, p) in pairs.iter().enumerate() {
        let m = lerp_state(&p.0, &p.1, 0.5);
        let st = super::shock::at_phase_zero(
            &mut fb.engine,
            &class_cfg,
            &States::F64(vec![m]),
            0,
            base,
            p.0.omega_hat,
        )?;
        let e = f64_states(st)?.remove(0);
        let edge = back_to_phase_zero(&e, &base, fb.model);
        let orbit = op.polish(phi0, e.omega_hat, edge);
        let stability = orbit.as_ref().and_then(|o| {
            let mut inp = base;
            for (c, &i) in IC.iter().enumerate() {
                inp[i as usize] = o.y0[c];
            }
            inp[ORBIT_OMEGA] = o.frequency;
            let l = loop_floquet(&cfg, &inp)?;
            Some((
                l.multiplier_max,
                l.rates.iter().filter(|r| **r > 0.0).count(),
            ))
        });
        found.push(Found {
            edge,
            orbit,
            stability,
            periods: done[j],
        });
    }
    Ok(found)
}

/// The mechanical state of `s` carried to its force's exact phase zero: one RK4 step of the
/// mechanical equations back over τ = ψ/Ω̂ (ψ the force's phase wrapped to (−π, π], within half
/// a step of zero), the force's phase advancing at Ω̂ meanwhile as in the kernel's steps.
fn back_to_phase_zero(s: &State, input: &Inputs, model: Model) -> [f64; 4] {
    let p = traj_params::<f64>(input);
    let coupled = model == Model::Coupled;
    let psi = s.sd.atan2(s.cd);
    let (w, h) = (s.omega_hat, -psi / s.omega_hat);
    let f = |t: f64, y: [f64; 4]| {
        let c = (psi + w * t).cos();
        let a2 = if coupled {
            accel2(&p, y[0], y[2], y[3])
        } else {
            0.0
        };
        [y[1], accel1(&p, y[0], y[1], y[2], c), y[3], a2]
    };
    let y = mech(s);
    let add = |y: [f64; 4], k: [f64; 4], a: f64| [0, 1, 2, 3].map(|c| y[c] + a * k[c]);
    let k1 = f(0.0, y);
    let k2 = f(h / 2.0, add(y, k1, h / 2.0));
    let k3 = f(h / 2.0, add(y, k2, h / 2.0));
    let k4 = f(h, add(y, k3, h));
    let out = [0, 1, 2, 3].map(|c| y[c] + h / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]));
    if coupled {
        out
    } else {
        [out[0], out[1], 0.0, 0.0]
    }
}
