//! `duffsweep basins continue`: attractors and their basin fractions continued along one
//! parameter. At each value of `--param` (in the order given) the same box of starts (the
//! initial-condition grid, or `--sample`) runs fresh, and beside it up to `--seeds` trajectories of
//! each attractor of the previous value run on from their final states (as a ramp does); the
//! settled states are clustered (`analysis::attractors`) and matched to the previous value's
//! attractors (`analysis::matching`), so an attractor keeps its id along its branch, a new one
//! gets the next id (`born`), and one not matched at the next value has `died`. Fractions count
//! the box's starts only, with the binomial standard error √(f(1−f)/N). Optional: the tipping
//! probabilities between consecutive values (the share of basin i at p_k whose starts lie in basin
//! j at p_k+1) and a figure (stacked fractions, and each attractor's A, against the parameter).
//! Bad input: one sentence, exit code 2, no output. No WGSL twin.

use crate::analysis::attractors::{classify, Kind, Outcome, COORDS};
use crate::analysis::matching::match_attractors;
use crate::app::attractors::{outcome, tol_of, PALETTE};
use crate::app::cli::{ContinueArgs, NOT_TAKEN_BY_CONTINUE};
use crate::app::rows::write_table;
use crate::config::range::parse_single;
use crate::config::MAX_SECTIONS;
use crate::config::{parameter_named, SweepConfig};
use crate::engine::backend::{self, Engine, States};
use crate::engine::grid::{chunk_inputs, Inputs};
use crate::engine::observables::{
    convergence_time, near_from, section_scale, Observables, SectionPoint,
};
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::output::plot::{render, Figure, Legend, Panel, Series, Style};
use crate::output::table::num;
use std::collections::BTreeMap;
use std::time::Instant;

/// Most seeds per attractor.
const MAX_SEEDS: usize = 1024;
/// Box starts (from the first of each value's chunks) whose final states are kept as seeds.
const KEPT_BOX_STATES: usize = 4096;

/// The continuation's own columns, after the parameter's.
const OWN: [&str; 19] = [
    "attractor",
    "kind",
    "frequency",
    "amplitude",
    "amplitude2",
    "phase_lag",
    "count",
    "fraction",
    "fraction_err",
    "seeds",
    "seeds_landed",
    "born",
    "died",
    "t_conv_mean",
    "t_conv_median",
    "t_conv_max",
    "basin_stability_t",
    "min_shock",
    "tips_to",
];

/// One attractor (or non-periodic kind) at one parameter value.
#[derive(Clone, Debug)]
struct Row {
    value: f64,
    /// Continued id (0 for a non-periodic kind).
    id: usize,
    kind: Kind,
    mean: [f64; COORDS],
    count: usize,
    fraction: f64,
    /// Seeds run from the previous value, and how many of them settled here.
    seeds: usize,
    landed: usize,
    born: bool,
    died: bool,
    /// With `--t-basin`: the members' convergence times (mean, median, max) and the share of the
    /// box that reached this attractor by t-basin.
    conv: Option<[f64; 4]>,
    /// With `--shock`: the minimal critical shock (scaled) and the id it tips to.
    shock: Option<(f64, usize)>,
}

/// One tipping count: (from value, to value, from id, to id, starts that moved, starts in the
/// from basin); id 0 is "not settled on a periodic state".
type Tip = (f64, f64, usize, usize, usize, usize);

/// The continuation's inputs, checked.
struct Plan {
    cfg: SweepConfig,
    param: Input,
    values: Vec<f64>,
    seeds: usize,
    tol: f64,
    threshold: f64,
    /// `--t-basin` and `--conv-tol`.
    t_basin: Option<(f64, f64)>,
    /// `--overlay periodic`.
    overlay: bool,
    /// `--shock D`, `--shock-eps` and `--shock-refine`.
    shock: Option<(usize, f64, usize)>,
}

fn plan(a: &ContinueArgs) -> Result<Plan> {
    let s = &a.sweep;
    let inp = s.inputs();
    inp.refuse(
        "basins continue",
        NOT_TAKEN_BY_CONTINUE,
        "it runs the values of --param in sequence from the box of starts and writes one table (-o)",
    )?;
    let mut cfg = SweepConfig::from_inputs(&inp)?;
    let param = parameter_named("--param", &a.param, cfg.model)?;
    let values = cfg.values[param as usize].1.clone();
    if values.len() < 2 {
        return Err(Error::invalid(
            "--param",
            &a.param,
            format!(
                "continues a range: give {} at least two values",
                param.flag()
            ),
        ));
    }
    for &i in &Input::ALL[..Input::X0 as usize] {
        if i != param && cfg.values[i as usize].1.len() > 1 {
            let (flag, text) = inp.given_as(i, cfg.model);
            return Err(Error::invalid(
                flag,
                text,
                format!(
                    "basins continue follows one parameter (--param {}); give the others one value",
                    param.column()
                ),
            ));
        }
    }
    let seeds = match &a.seeds {
        None => 16,
        Some(t) => t
            .trim()
            .parse::<usize>()
            .ok()
            .filter(|&k| (1..=MAX_SEEDS).contains(&k))
            .ok_or_else(|| {
                Error::invalid(
                    "--seeds",
                    t,
                    format!("a whole number from 1 to {MAX_SEEDS}"),
                )
            })?,
    };
    let tol = tol_of(a.tol.as_deref())?;
    let threshold = match &a.match_threshold {
        None => 0.25,
        Some(t) => parse_single("--match-threshold", t)?,
    };
    if !(threshold > 0.0 && threshold <= 1.0) {
        return Err(Error::invalid(
            "--match-threshold",
            threshold,
            "must satisfy 0 < threshold ≤ 1 (a relative distance)",
        ));
    }
    let t_basin = match &a.t_basin {
        None => None,
        Some(t) => {
            let tb = parse_single("--t-basin", t)?;
            if !(tb > 0.0 && tb <= cfg.t_end) {
                return Err(Error::invalid(
                    "--t-basin",
                    t,
                    format!("must satisfy 0 < t-basin ≤ t-end ({})", cfg.t_end),
                ));
            }
            let tol = match &a.conv_tol {
                None => 1e-3,
                Some(c) => parse_single("--conv-tol", c)?,
            };
            if !(tol > 0.0 && tol < 0.1) {
                return Err(Error::invalid(
                    "--conv-tol",
                    tol,
                    "must satisfy 0 < tol < 0.1",
                ));
            }
            // Every crossing of the force's phase zero from t = 0 (the ring keeps the last 1024).
            cfg.sections = Some(crate::config::Sections {
                k: crate::config::MAX_SECTIONS,
                phase: 0.0,
                t_transient: 0.0,
            });
            Some((tb, tol))
        }
    };
    if a.conv_tol.is_some() && t_basin.is_none() {
        return Err(Error::invalid(
            "--conv-tol",
            a.conv_tol.as_deref().unwrap_or(""),
            "sets the tolerance of --t-basin; give --t-basin T",
        ));
    }
    let overlay = match &a.overlay {
        None => false,
        Some(o) if o == "periodic" && cfg.model == Model::Forced && a.plot.is_some() => true,
        Some(o) => {
            return Err(Error::invalid(
                "--overlay",
                o,
                "draws the forced model's exact orbits on --plot: give --overlay periodic with --model forced and --plot",
            ))
        }
    };
    let shock = match (&a.shock, &a.shock_eps, &a.shock_refine) {
        (None, None, None) => None,
        (None, Some(e), _) => {
            return Err(Error::invalid(
                "--shock-eps",
                e,
                "sets the tolerance of --shock; give --shock D",
            ))
        }
        (None, None, Some(r)) => {
            return Err(Error::invalid(
                "--shock-refine",
                r,
                "refines the search of --shock; give --shock D",
            ))
        }
        (d, e, r) => {
            let (dirs, eps) = crate::app::shock::search_options(
                ("--shock", d.as_deref()),
                ("--shock-eps", e.as_deref()),
                1e-3,
            )?;
            let rounds = crate::app::shock::refine_rounds("--shock-refine", r.as_deref())?;
            Some((dirs, eps, rounds))
        }
    };
    cfg.values[param as usize].1 = vec![values[0]];
    cfg.quiet = true;
    Ok(Plan {
        shock,
        overlay,
        cfg,
        param,
        values,
        seeds,
        tol,
        threshold,
        t_basin,
    })
}

/// Trajectories run on from the previous value: their inputs, states and previous attractor.
struct Seeds {
    inputs: Vec<Inputs>,
    states: Option<States>,
    from: Vec<usize>,
}

/// One value's run: every trajectory's observables and inputs (box first, then the seeds), and
/// the final states of the first [`KEPT_BOX_STATES`] box starts and of the seeds.
struct ValueRun {
    obs: Vec<Observables>,
    /// Each trajectory's convergence time (with `--t-basin`; else empty).
    conv: Vec<f64>,
    /// Box starts whose convergence time stayed an upper bound.
    conv_bounds: usize,
    inputs: Vec<Inputs>,
    kept: Option<States>,
    seed_states: Option<States>,
}

/// Runs the box and the seeds at one value.
fn run_value(
    cfg: &SweepConfig,
    engine: &mut Engine,
    seeds: &Seeds,
    param: usize,
    value: f64,
    conv_tol: Option<f64>,
) -> Result<ValueRun> {
    let n_box = cfg.n_trajectories();
    let chunk = engine.chunk_len(cfg);
    let mut obs = Vec::with_capacity(n_box + seeds.inputs.len());
    let mut inputs = Vec::with_capacity(n_box + seeds.inputs.len());
    let mut kept = None;
    let mut conv = Vec::new();
    let mut censored = Vec::new();
    let mut start = 0;
    while start < n_box {
        let len = chunk.min(n_box - start);
        let inp = chunk_inputs(cfg, start, len);
        let (out, st) = engine.run_chunk_from(cfg, &inp, None)?;
        if start == 0 {
            kept = Some(st.select(&(0..len.min(KEPT_BOX_STATES)).collect::<Vec<_>>()));
        }
        if let Some(tol) = conv_tol {
            for (k, sec) in out.sections.iter().enumerate() {
                let t = convergence_time(sec, tol);
                if sec.len() == MAX_SECTIONS as usize && t == sec[0].t {
                    censored.push(Censored::of(start + k, sec));
                }
                conv.push(t);
            }
        }
        obs.extend(out.obs);
        inputs.extend(inp);
        start += len;
    }
    let bounds = match conv_tol {
        Some(tol) if !censored.is_empty() => {
            resolve_censored(cfg, engine, &inputs, censored, &mut conv, tol)?
        }
        _ => 0,
    };
    let mut seed_states = None;
    if let Some(prev) = &seeds.states {
        let inp: Vec<Inputs> = seeds
            .inputs
            .iter()
            .map(|i| {
                let mut i = *i;
                i[param] = value;
                i
            })
            .collect();
        let mut parts = Vec::new();
        let cap = engine.chunk_cap(cfg);
        for lo in (0..inp.len()).step_by(cap) {
            let idx: Vec<usize> = (lo..inp.len().min(lo + cap)).collect();
            let part = &inp[lo..lo + idx.len()];
            let (out, st) = engine.run_chunk_from(cfg, part, Some(&prev.select(&idx)))?;
            if let Some(tol) = conv_tol {
                conv.extend(out.sections.iter().map(|sec| convergence_time(sec, tol)));
            }
            obs.extend(out.obs);
            parts.push(st);
        }
        inputs.extend(inp);
        seed_states = States::concat(parts);
    }
    Ok(ValueRun {
        obs,
        conv,
        conv_bounds: bounds,
        inputs,
        kept,
        seed_states,
    })
}

/// Says on stderr how many convergence times at `value` stayed upper bounds (none: nothing).
fn note_bounds(quiet: bool, param: Input, value: f64, bounds: usize) {
    if bounds > 0 && !quiet {
        crate::note!(
            "duffsweep basins continue: at {} = {value}, {bounds} convergence times stay upper bounds (their reruns did not reach back to the crossings their rings dropped)",
            param.column()
        );
    }
}

/// A box start whose convergence time is only an upper bound: every crossing its ring kept lies
/// near the last, and the ring dropped the earlier ones.
#[derive(Clone, Copy)]
struct Censored {
    row: usize,
    /// Its last crossing (the attractor's point) and the scale of the points seen so far.
    target: SectionPoint,
    scale: [f64; 4],
    /// The earliest crossing seen: the one a rerun must reproduce.
    first: SectionPoint,
    /// Rerun in a chunk of its own: a chunk's later stop overran its ring.
    alone: bool,
}

impl Censored {
    fn of(row: usize, sec: &[SectionPoint]) -> Censored {
        Censored {
            row,
            target: sec[sec.len() - 1],
            scale: section_scale(sec),
            first: sec[0],
            alone: false,
        }
    }
}

/// Resolves upper bounds of convergence times: each censored start runs again from t = 0 to
/// just past its earliest crossing seen (the same start and steps, stopped early: bit for bit the
/// same trajectory, checked by that crossing coming out identical), so its ring now holds the
/// crossings before; repeated until the time is found or the start of the run is reached.
/// Starts are run in chunks of similar stopping times; one whose crossing the chunk's later stop
/// pushed out of the ring runs again on its own. Returns how many stay upper bounds (a rerun that
/// did not reproduce the crossing).
fn resolve_censored(
    cfg: &SweepConfig,
    engine: &mut Engine,
    inputs: &[Inputs],
    mut pending: Vec<Censored>,
    conv: &mut [f64],
    tol: f64,
) -> Result<usize> {
    let chunk = engine.chunk_cap(cfg).max(1);
    let mut bounds = 0;
    while !pending.is_empty() {
        pending.sort_by(|a, b| {
            (a.alone, a.first.t)
                .partial_cmp(&(b.alone, b.first.t))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let shared = pending.iter().filter(|p| !p.alone).count();
        let parts = pending[..shared]
            .chunks(chunk)
            .chain(pending[shared..].chunks(1));
        let mut next = Vec::new();
        for part in parts {
            let last_t = part[part.len() - 1].first.t;
            let mut c = cfg.clone();
            c.stop_at = Some(((last_t / cfg.dt).ceil() as u32).saturating_add(2));
            let inp: Vec<Inputs> = part.iter().map(|p| inputs[p.row]).collect();
            let st = engine.run_segment(&c, &inp, None)?;
            let out = backend::observe_states(&c, &st);
            for (p, ring) in part.iter().zip(&out.sections) {
                let same = |q: &SectionPoint| {
                    q.t == p.first.t
                        && q.x.total_cmp(&p.first.x).is_eq()
                        && q.v.total_cmp(&p.first.v).is_eq()
                };
                let full = ring.len() == MAX_SECTIONS as usize;
                let at = ring.iter().position(same);
                if (at.is_none() || at == Some(0)) && full && !p.alone {
                    // The chunk's later stop may have pushed the crossing out of the ring: once
                    // more with its own stop.
                    next.push(Censored { alone: true, ..*p });
                    continue;
                }
                let Some(at) = at else {
                    bounds += 1;
                    continue;
                };
                if at == 0 {
                    // Nothing earlier: the first crossing of the run (else the ring overran).
                    bounds += usize::from(full);
                    continue;
                }
                let earlier = &ring[..at];
                let mut scale = p.scale;
                for (s, e) in scale.iter_mut().zip(section_scale(earlier)) {
                    *s = s.max(e);
                }
                let i = near_from(earlier, &p.target, &scale, tol);
                if i < earlier.len() {
                    conv[p.row] = earlier[i].t;
                }
                if i == 0 && full {
                    next.push(Censored {
                        row: p.row,
                        target: p.target,
                        scale,
                        first: earlier[0],
                        alone: false,
                    });
                }
            }
        }
        pending = next;
    }
    Ok(bounds)
}

/// Seeds for the next value: up to `k` per attractor (`ids[ci]` of cluster ci), its own seeds
/// first, then box starts whose states were kept; `labels` are every trajectory's ids (box, then
/// seeds).
fn next_seeds(run: &ValueRun, labels: &[usize], ids: &[usize], n_box: usize, k: usize) -> Seeds {
    let n_seeds = labels.len() - n_box;
    let kept_n = run.kept.as_ref().map_or(0, States::len);
    let (mut pick_seed, mut pick_box) = (Vec::new(), Vec::new());
    for (ci, &id) in ids.iter().enumerate() {
        let own = (0..n_seeds)
            .filter(|&s| labels[n_box + s] == id)
            .map(|s| (s, ci));
        let taken = pick_seed.len();
        pick_seed.extend(own.take(k));
        let left = k - (pick_seed.len() - taken);
        pick_box.extend(
            (0..kept_n)
                .filter(|&r| labels[r] == id)
                .map(|r| (r, ci))
                .take(left),
        );
    }
    let mut next = Seeds {
        inputs: Vec::new(),
        states: None,
        from: Vec::new(),
    };
    let mut parts: Vec<States> = Vec::new();
    for (st, picks, offset) in [
        (&run.seed_states, &pick_seed, n_box),
        (&run.kept, &pick_box, 0),
    ] {
        if let (Some(st), false) = (st, picks.is_empty()) {
            parts.push(st.select(&picks.iter().map(|q| q.0).collect::<Vec<_>>()));
            next.inputs
                .extend(picks.iter().map(|q| run.inputs[offset + q.0]));
            next.from.extend(picks.iter().map(|q| q.1));
        }
    }
    next.states = States::concat(parts);
    next
}

/// The convergence times (mean, median, max) of the box starts on attractor `id` and the share
/// of the box (`labels.len()` starts) that reached it by `t_basin`.
fn conv_stats(labels: &[usize], conv: &[f64], id: usize, t_basin: f64) -> [f64; 4] {
    let mut t: Vec<f64> = (0..labels.len())
        .filter(|&r| labels[r] == id)
        .map(|r| conv[r])
        .filter(|t| t.is_finite())
        .collect();
    t.sort_by(f64::total_cmp);
    let n = t.len();
    if n == 0 {
        return [f64::NAN, f64::NAN, f64::NAN, 0.0];
    }
    let median = if n % 2 == 1 {
        t[n / 2]
    } else {
        (t[n / 2 - 1] + t[n / 2]) / 2.0
    };
    let within = t.iter().filter(|&&x| x <= t_basin).count();
    [
        t.iter().sum::<f64>() / n as f64,
        median,
        t[n - 1],
        within as f64 / labels.len() as f64,
    ]
}

/// Deaths: each previous attractor (id, point) that no cluster continues (`matched`) has `died`
/// on its last row.
fn mark_deaths(rows: &mut [Row], prev: &[(usize, [f64; COORDS])], matched: &[Option<usize>]) {
    for (i, q) in prev.iter().enumerate() {
        if !matched.contains(&Some(i)) {
            if let Some(r) = rows
                .iter_mut()
                .rev()
                .find(|r| r.id == q.0 && r.kind == Kind::Periodic)
            {
                r.died = true;
            }
        }
    }
}

/// Seeds' votes: for each previous attractor (index into the previous value's), how many of its
/// seeds (`from`, rows n_box.. of `outcomes`) settled on each cluster.
fn seed_votes(
    from: &[usize],
    outcomes: &[Outcome],
    clusters: &[&crate::analysis::attractors::Basin],
    labels: &[usize],
    n_box: usize,
    n_prev: usize,
) -> Vec<Vec<usize>> {
    let mut votes = vec![vec![0usize; clusters.len()]; n_prev];
    for (s, &f) in from.iter().enumerate() {
        let r = n_box + s;
        if outcomes[r].kind == Kind::Periodic {
            if let Some(ci) = clusters.iter().position(|b| b.id == labels[r]) {
                votes[f][ci] += 1;
            }
        }
    }
    votes
}

/// The minimal critical shock of every cluster at one value (`--shock`, as `analyze shock`
/// searches it; all None without it): kicks of a member's final state (a kept box start's, else
/// a seed's) run on to the force's phase zero, then run under `cfg` without sections; `states`
/// are the kept box states and the seeds' states, whose trajectories are rows 0.. and n_box.. of
/// `labels`/`inputs`. Each entry: the shock and the continued id it tips to; None where no
/// member's state was kept or no direction leaves.
#[allow(clippy::too_many_arguments)]
fn shocks_at(
    cfg: &SweepConfig,
    engine: &mut Engine,
    shock: Option<(usize, f64, usize)>,
    points: &[[f64; COORDS]],
    inputs: &[Inputs],
    n_box: usize,
    states: [&Option<States>; 2],
    labels: &[usize],
    ids: &[usize],
) -> Result<Vec<Option<(f64, usize)>>> {
    use crate::app::shock::{
        at_phase_zero, box_radius, directions, refined_kick, scale_of, state_kicks, Search,
    };
    let Some((n_dirs, eps, rounds)) = shock else {
        return Ok(vec![None; ids.len()]);
    };
    let mut kcfg = cfg.clone();
    kcfg.sections = None;
    let coupled = cfg.model == Model::Coupled;
    let omega = if cfg.model == Model::Forced {
        cfg.values[Input::OmegaDrive as usize].1[0]
    } else {
        crate::app::shock::largest_frequency(points)
    };
    let (scale, span) = scale_of(points, omega, coupled);
    let search = Search {
        dirs: directions(n_dirs, coupled),
        r_max: box_radius(&inputs[..n_box], span),
        eps,
        grid_step: None,
    };
    let mut out = Vec::with_capacity(ids.len());
    for (ci, &id) in ids.iter().enumerate() {
        // (states, index in them, row)
        let member = [(0usize, 0usize), (1, n_box)].iter().find_map(|&(w, off)| {
            let st = states[w].as_ref()?;
            (0..st.len())
                .find(|&i| labels[off + i] == id)
                .map(|i| (st, i, off + i))
        });
        let Some((st, i, row)) = member else {
            out.push(None);
            continue;
        };
        let w = if cfg.model == Model::Forced {
            omega
        } else {
            points[ci][0]
        };
        let st = at_phase_zero(engine, &kcfg, st, i, inputs[row], w)?;
        let ends = state_kicks(engine, &kcfg, &st, 0, inputs[row], scale, points);
        out.push(refined_kick(&search, rounds, ci, ends)?.map(|(r, _, to)| (r, ids[to])));
    }
    Ok(out)
}

/// Runs `basins continue`.
pub fn run(a: &ContinueArgs) -> Result<()> {
    let p = plan(a)?;
    let (mut engine, dev) = backend::select(&p.cfg)?;
    let n_box = p.cfg.n_trajectories();
    let quiet = a.sweep.quiet;
    if !quiet {
        crate::note!(
            "duffsweep basins continue: {} values of {} × {n_box} starts (+ up to {} seeds per attractor) on {} ({})",
            p.values.len(),
            p.param.column(),
            p.seeds,
            dev.backend,
            dev.name
        );
    }
    let t0 = Instant::now();
    let mut engine_time = 0.0;
    let k_param = p.param as usize;
    let mut rows: Vec<Row> = Vec::new();
    // The previous value's attractors: (id, mean point), and each box start's id (0: none).
    let mut prev: Vec<(usize, [f64; COORDS])> = Vec::new();
    let mut prev_labels: Vec<usize> = Vec::new();
    let mut tipping: Vec<Tip> = Vec::new();
    let mut seeds = Seeds {
        inputs: Vec::new(),
        states: None,
        from: Vec::new(),
    };
    let mut next_id = 1;
    for (k, &value) in p.values.iter().enumerate() {
        let mut cfg = p.cfg.clone();
        cfg.values[k_param].1 = vec![value];
        let te = Instant::now();
        let ValueRun {
            obs,
            conv,
            conv_bounds,
            inputs,
            kept,
            seed_states,
        } = run_value(
            &cfg,
            &mut engine,
            &seeds,
            k_param,
            value,
            p.t_basin.map(|t| t.1),
        )?;
        engine_time += te.elapsed().as_secs_f64();
        note_bounds(quiet, p.param, value, conv_bounds);
        let outcomes: Vec<Outcome> = obs.iter().map(|o| outcome(cfg.model, o)).collect();
        let c = classify(&outcomes, 1, p.tol);
        let clusters: Vec<&crate::analysis::attractors::Basin> = c
            .basins
            .iter()
            .filter(|b| b.kind == Kind::Periodic)
            .collect();
        let votes = seed_votes(
            &seeds.from,
            &outcomes,
            &clusters,
            &c.labels,
            n_box,
            prev.len(),
        );
        let points: Vec<[f64; COORDS]> = clusters.iter().map(|b| b.mean).collect();
        let prev_points: Vec<[f64; COORDS]> = prev.iter().map(|q| q.1).collect();
        let matched = match_attractors(&prev_points, &points, &votes, p.threshold);
        let ids: Vec<usize> = matched
            .iter()
            .map(|m| match m {
                Some(i) => prev[*i].0,
                None => {
                    next_id += 1;
                    next_id - 1
                }
            })
            .collect();
        mark_deaths(&mut rows, &prev, &matched);
        // Box counts per cluster, and each box start's id.
        let label_of = |r: usize| -> usize {
            if outcomes[r].kind != Kind::Periodic {
                return 0;
            }
            clusters
                .iter()
                .position(|b| b.id == c.labels[r])
                .map_or(0, |ci| ids[ci])
        };
        let labels: Vec<usize> = (0..n_box).map(label_of).collect();
        let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
        let mut kinds: BTreeMap<&'static str, (Kind, usize)> = BTreeMap::new();
        for (r, &l) in labels.iter().enumerate() {
            if l > 0 {
                *counts.entry(l).or_default() += 1;
            } else {
                kinds
                    .entry(outcomes[r].kind.name())
                    .or_insert((outcomes[r].kind, 0))
                    .1 += 1;
            }
        }
        let all_labels: Vec<usize> = (0..outcomes.len()).map(label_of).collect();
        let te = Instant::now();
        let members = [&kept, &seed_states];
        let shocks = shocks_at(
            &cfg,
            &mut engine,
            p.shock,
            &points,
            &inputs,
            n_box,
            members,
            &all_labels,
            &ids,
        )?;
        engine_time += te.elapsed().as_secs_f64();
        let mut order: Vec<usize> = (0..clusters.len()).collect();
        order.sort_by_key(|&ci| ids[ci]);
        for &ci in &order {
            let id = ids[ci];
            let count = counts.get(&id).copied().unwrap_or(0);
            let from = matched[ci];
            let conv_stats = p.t_basin.map(|(tb, _)| conv_stats(&labels, &conv, id, tb));
            rows.push(Row {
                conv: conv_stats,
                value,
                id,
                kind: Kind::Periodic,
                mean: clusters[ci].mean,
                count,
                fraction: count as f64 / n_box as f64,
                seeds: from.map_or(0, |i| seeds.from.iter().filter(|&&f| f == i).count()),
                landed: from.map_or(0, |i| votes[i][ci]),
                born: from.is_none() && k > 0,
                died: false,
                shock: shocks[ci],
            });
        }
        for (kind, n) in kinds.values() {
            rows.push(Row {
                value,
                id: 0,
                kind: *kind,
                mean: [f64::NAN; COORDS],
                count: *n,
                fraction: *n as f64 / n_box as f64,
                seeds: 0,
                landed: 0,
                born: false,
                died: false,
                conv: None,
                shock: None,
            });
        }
        if a.tipping.is_some() && k > 0 {
            let mut m: BTreeMap<(usize, usize), usize> = BTreeMap::new();
            for (r, &l) in labels.iter().enumerate() {
                *m.entry((prev_labels[r], l)).or_default() += 1;
            }
            let from_total = |i: usize| prev_labels.iter().filter(|&&x| x == i).count();
            for ((i, j), n) in m {
                tipping.push((p.values[k - 1], value, i, j, n, from_total(i)));
            }
        }
        let next = next_seeds(
            &ValueRun {
                obs: Vec::new(),
                conv: Vec::new(),
                conv_bounds,
                inputs,
                kept,
                seed_states,
            },
            &all_labels,
            &ids,
            n_box,
            p.seeds,
        );
        seeds = next;
        prev = clusters
            .iter()
            .enumerate()
            .map(|(ci, b)| (ids[ci], b.mean))
            .collect();
        prev_labels = labels;
    }
    let total = t0.elapsed().as_secs_f64();
    if !quiet {
        crate::note!(
            "duffsweep basins continue: {} attractors in all, {:.2} s ({:.1} % outside the integration)",
            next_id - 1,
            total,
            100.0 * (1.0 - engine_time / total)
        );
    }
    write(a, &p, &rows, &tipping, n_box)
}

/// The outputs: the figure, the tipping CSV and the continuation's CSV.
fn write(a: &ContinueArgs, p: &Plan, rows: &[Row], tipping: &[Tip], n_box: usize) -> Result<()> {
    if let Some(stem) = &a.plot {
        draw(p, rows, n_box, stem)?;
    }
    if let Some(path) = &a.tipping {
        let col = p.param.column();
        let (from_c, to_c) = (format!("from_{col}"), format!("to_{col}"));
        let header = [
            from_c.as_str(),
            to_c.as_str(),
            "from",
            "to",
            "count",
            "probability",
        ];
        let t: Vec<Vec<String>> = tipping
            .iter()
            .map(|&(f, t, i, j, n, of)| {
                vec![
                    format!("{f}"),
                    format!("{t}"),
                    i.to_string(),
                    j.to_string(),
                    n.to_string(),
                    num(n as f64 / of as f64),
                ]
            })
            .collect();
        write_table(Some(path), &header, &t)?;
    }
    let header: Vec<&str> = std::iter::once(p.param.column()).chain(OWN).collect();
    let out: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let f = r.fraction;
            vec![
                format!("{}", r.value),
                if r.id > 0 {
                    r.id.to_string()
                } else {
                    String::new()
                },
                r.kind.name().to_string(),
                num(r.mean[0]),
                num(r.mean[1]),
                num(r.mean[2]),
                num(r.mean[3]),
                r.count.to_string(),
                num(f),
                num((f * (1.0 - f) / n_box as f64).sqrt()),
                r.seeds.to_string(),
                r.landed.to_string(),
                r.born.to_string(),
                r.died.to_string(),
            ]
            .into_iter()
            .chain(match r.conv {
                Some(c) => c.map(num).to_vec(),
                None => vec![String::new(); 4],
            })
            .chain(match r.shock {
                Some((m, to)) => vec![num(m), to.to_string()],
                None => vec![String::new(); 2],
            })
            .collect()
        })
        .collect();
    write_table(a.sweep.output.as_deref(), &header, &out)
}

/// The forced model's exact periodic orbits over the continued range (`analyze periodic`): one
/// line per run of one stability along a branch, stable solid, unstable dashed.
fn exact_orbits(p: &Plan) -> Vec<Series> {
    let op = crate::app::edge::orbit_params_of(&p.cfg, 512);
    let rows = crate::analysis::periodic::curves(&op, &p.values, 0.05);
    let mut out: Vec<Series> = Vec::new();
    let (mut stable_shown, mut unstable_shown) = (false, false);
    let mut k = 0;
    while k < rows.len() {
        let (b, st) = (rows[k].branch, rows[k].stable_folds);
        let mut pts = Vec::new();
        while k < rows.len() && rows[k].branch == b && rows[k].stable_folds == st {
            pts.push((rows[k].param, rows[k].orbit.amplitude));
            k += 1;
        }
        // Join the run to the next point so the curve has no gap at a change of stability.
        if k < rows.len() && rows[k].branch == b {
            pts.push((rows[k].param, rows[k].orbit.amplitude));
        }
        let shown = if st {
            &mut stable_shown
        } else {
            &mut unstable_shown
        };
        let label = (!*shown).then_some(if st {
            "exact orbits, stable"
        } else {
            "exact orbits, unstable (the saddle)"
        });
        *shown = true;
        out.push(Series::new(
            label,
            if st { Style::Solid } else { Style::Dashed },
            (0, 0, 0),
            pts,
        ));
    }
    out
}

/// Colour of attractor `id` (1, 2, …), as in `analyze attractors`.
fn colour(id: usize) -> (u8, u8, u8) {
    PALETTE[(id.max(1) - 1) % PALETTE.len()]
}

/// The figure: stacked basin fractions, and each attractor's A, against the parameter.
fn draw(p: &Plan, rows: &[Row], n_box: usize, stem: &std::path::Path) -> Result<()> {
    let dx = p
        .values
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(f64::INFINITY, f64::min)
        .max(1e-12);
    let step = 0.004;
    let mut bands: BTreeMap<usize, Vec<(f64, f64)>> = BTreeMap::new();
    let mut amps: BTreeMap<usize, Vec<(f64, f64)>> = BTreeMap::new();
    let mut shocks: BTreeMap<usize, Vec<(f64, f64)>> = BTreeMap::new();
    for &v in &p.values {
        let mut cum = 0.0;
        // Attractors by id, then the non-periodic kinds (grey, id 0).
        let mut here: Vec<&Row> = rows.iter().filter(|r| r.value == v).collect();
        here.sort_by_key(|r| if r.id == 0 { usize::MAX } else { r.id });
        for r in here {
            let cells = (r.fraction / step).round() as usize;
            let e = bands.entry(r.id).or_default();
            for m in 0..cells {
                e.push((v, cum + (m as f64 + 0.5) * step));
            }
            cum += cells as f64 * step;
            if r.id > 0 {
                amps.entry(r.id).or_default().push((v, r.mean[1]));
                if let Some((m, _)) = r.shock {
                    shocks.entry(r.id).or_default().push((v, m));
                }
            }
        }
    }
    let label = |id: usize| {
        if id == 0 {
            "not settled on a periodic state".to_string()
        } else {
            format!("attractor {id}")
        }
    };
    let grey = (170, 170, 170);
    let band_series = bands
        .iter()
        .map(|(&id, pts)| {
            Series::new(
                Some(&label(id)),
                Style::Cell(dx, step),
                if id == 0 { grey } else { colour(id) },
                pts.clone(),
            )
        })
        .collect();
    let mut amp_series: Vec<Series> = amps
        .iter()
        .map(|(&id, pts)| Series::new(Some(&label(id)), Style::Filled(4), colour(id), pts.clone()))
        .collect();
    if p.overlay {
        amp_series.extend(exact_orbits(p));
    }
    let name = p.param.column();
    let (lo, hi) = (
        p.values.iter().copied().fold(f64::INFINITY, f64::min) - dx / 2.0,
        p.values.iter().copied().fold(f64::NEG_INFINITY, f64::max) + dx / 2.0,
    );
    let mut panels = vec![
        Panel {
            title: format!("basin fractions (stacked), {n_box} starts each"),
            x_label: name.into(),
            y_label: "fraction".into(),
            series: band_series,
            x_range: Some((lo, hi)),
            y_range: Some((0.0, 1.0)),
            legend: Some(Legend::UpperRight),
            ..Default::default()
        },
        Panel {
            title: "attractors' amplitude".into(),
            x_label: name.into(),
            y_label: "A".into(),
            series: amp_series,
            x_range: Some((lo, hi)),
            legend: Some(Legend::UpperLeft),
            ..Default::default()
        },
    ];
    if let Some((n_dirs, _, rounds)) = p.shock {
        // From 0 (where a state meets its saddle), with room above for the legend.
        let top = shocks
            .values()
            .flatten()
            .map(|q| q.1)
            .fold(0.0, f64::max)
            .max(1e-3);
        panels.push(Panel {
            title: if rounds > 0 {
                format!("minimal critical shock ({n_dirs} directions, {rounds} refinements)")
            } else {
                format!("minimal critical shock ({n_dirs} directions)")
            },
            x_label: name.into(),
            y_label: "shock (scaled by A*)".into(),
            series: shocks
                .iter()
                .map(|(&id, pts)| {
                    Series::new(Some(&label(id)), Style::Filled(4), colour(id), pts.clone())
                })
                .collect(),
            x_range: Some((lo, hi)),
            y_range: Some((0.0, 1.25 * top)),
            legend: Some(Legend::UpperRight),
            ..Default::default()
        });
    }
    let fig = Figure {
        title: format!("Attractors and basin fractions continued in {name}"),
        params: format!("{} model, {n_box} starts per value", p.cfg.model.name()),
        cols: panels.len(),
        panels,
        panel_size: (640, 480),
    };
    render(&fig, stem)
}
