//! `duffsweep analyze edge`: the saddle on the boundary between two basins, by edge tracking
//! (Skufca, Yorke and Eckhardt, PRL 96, 174101 (2006); Attractors.jl's `edgetracking`), on many
//! pairs at once, and its exact periodic orbit. The box of starts (the initial-condition grid or
//! `--sample`) runs once to find two attractors and pairs of starts reaching each; then, for every
//! pair together on the ensemble, in f64:
//!
//! 1. bisect: [`SECTIONS`] points along the segment run to t-end and are told apart by the
//!    attractor their (Ω, A) is nearest; the segment shrinks to the two neighbours whose
//!    attractors differ, until it is shorter than `--eps`;
//! 2. step: both ends run one drive period (the step divides the period exactly, so each lands
//!    on the drive's phase zero), and the pair is bisected again.
//!
//! The midpoint (the edge state) then follows the boundary onto the saddle. Once it moves less
//! than `--edge-tol` in one period (or after `--periods` steps) it is handed to the shooting of
//! `analyze periodic` (`OrbitParams::polish`), which polishes it into the saddle's periodic orbit
//! and reports its Floquet multipliers. That is the forced model's tracking; under phase control
//! the state includes the estimator's, and the pairs are whole kernel states
//! (`app::edge_phase`). Both write the rows here. No WGSL twin.

use crate::analysis::attractors::{classify, Kind, Outcome, COORDS};
use crate::analysis::periodic::{Orbit, OrbitModel, OrbitParams};
use crate::app::attractors::outcome;
use crate::app::cli::EdgeArgs;
use crate::app::rows::write_table;
use crate::config::range::parse_single;
use crate::config::{Precision, SweepConfig};
use crate::engine::backend::{self, Engine};
use crate::engine::grid::{chunk_inputs, Inputs};
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::output::table::num;

/// Points per segment in one bisection round (the segment shrinks by SECTIONS − 1 per round).
const SECTIONS: usize = 16;

const HEADER: [&str; 17] = [
    "pair",
    "x0",
    "v0",
    "x2_0",
    "v2_0",
    "edge_x0",
    "edge_v0",
    "edge_x2_0",
    "edge_v2_0",
    "frequency",
    "amplitude",
    "amplitude2",
    "phase_lag",
    "floquet_max",
    "unstable_multipliers",
    "edge_distance",
    "periods",
];

/// One pair's ends, (x, v) at the drive's phase zero.
type Pair = ([f64; 2], [f64; 2]);

/// The attractor (index into `att`) whose (Ω, A) is nearest, relative, and (Ω, A, A2) where the
/// attractor has a second mode.
pub(crate) fn nearest(o: &crate::engine::observables::Observables, att: &[[f64; COORDS]]) -> usize {
    let d = |a: &[f64; COORDS]| {
        let a2 = if a[2] > 0.0 {
            ((o.amplitude2 - a[2]) / a[2]).abs()
        } else {
            0.0
        };
        ((o.amplitude - a[1]) / a[1]).abs() + ((o.frequency - a[0]) / a[0]).abs() + a2
    };
    (0..att.len())
        .min_by(|&i, &j| d(&att[i]).total_cmp(&d(&att[j])))
        .unwrap_or(0)
}

/// Runs `inputs` (fresh starts) for `cfg`'s t-end, in chunks the engine takes, and returns the
/// attractor of `att` each one ends nearest.
pub(crate) fn sides_of(
    engine: &mut Engine,
    cfg: &SweepConfig,
    inputs: &[Inputs],
    att: &[[f64; COORDS]],
) -> Result<Vec<usize>> {
    let mut ends = Vec::with_capacity(inputs.len());
    for part in inputs.chunks(engine.chunk_cap(cfg)) {
        ends.extend(
            engine
                .run_chunk(cfg, part)?
                .obs
                .iter()
                .map(|o| nearest(o, att)),
        );
    }
    Ok(ends)
}

/// Runs the starts (x, v) from phase zero for `cfg`'s t-end and returns each one's side.
fn sides(
    cfg: &SweepConfig,
    engine: &mut Engine,
    base: &Inputs,
    starts: &[[f64; 2]],
    att: &[[f64; COORDS]; 2],
) -> Result<Vec<usize>> {
    let inputs: Vec<Inputs> = starts
        .iter()
        .map(|s| {
            let mut i = *base;
            i[Input::X0 as usize] = s[0];
            i[Input::V0 as usize] = s[1];
            i
        })
        .collect();
    sides_of(engine, cfg, &inputs, att)
}

/// Bisects every pair in place until `dist` of its ends is below `eps`: [`SECTIONS`] points
/// `lerp(a, b, t)` along every open segment run at once (`sides` tells each one's attractor),
/// each segment shrinking to the first two neighbours whose sides differ. Returns, per pair,
/// whether it still straddles the boundary (false: no two neighbours differed, and the pair is
/// left as it was).
pub(crate) fn bisect_by<P: Clone>(
    pairs: &mut [(P, P)],
    eps: f64,
    dist: impl Fn(&P, &P) -> f64,
    lerp: impl Fn(&P, &P, f64) -> P,
    mut sides: impl FnMut(&[P]) -> Result<Vec<usize>>,
) -> Result<Vec<bool>> {
    let mut straddles = vec![true; pairs.len()];
    for _ in 0..64 {
        let open: Vec<usize> = (0..pairs.len())
            .filter(|&k| straddles[k] && dist(&pairs[k].0, &pairs[k].1) >= eps)
            .collect();
        if open.is_empty() {
            break;
        }
        let mut pts = Vec::with_capacity(open.len() * SECTIONS);
        for &k in &open {
            let (a, b) = &pairs[k];
            for m in 0..SECTIONS {
                pts.push(lerp(a, b, m as f64 / (SECTIONS - 1) as f64));
            }
        }
        let s = sides(&pts)?;
        for (n, &k) in open.iter().enumerate() {
            let seg = &s[n * SECTIONS..(n + 1) * SECTIONS];
            // The first change of side along the segment (the ends are on opposite sides).
            match (0..SECTIONS - 1).find(|&m| seg[m] != seg[m + 1]) {
                Some(m) => {
                    let at = n * SECTIONS + m;
                    pairs[k] = (pts[at].clone(), pts[at + 1].clone());
                }
                None => straddles[k] = false,
            }
        }
    }
    Ok(straddles)
}

/// Bisects every forced pair (in place) until its ends are closer than `eps` (scaled distance).
fn bisect(
    cfg: &SweepConfig,
    engine: &mut Engine,
    base: &Inputs,
    pairs: &mut [Pair],
    att: &[[f64; COORDS]; 2],
    scale: [f64; 2],
    eps: f64,
) -> Result<()> {
    let dist = |a: &[f64; 2], b: &[f64; 2]| {
        (((a[0] - b[0]) / scale[0]).powi(2) + ((a[1] - b[1]) / scale[1]).powi(2)).sqrt()
    };
    let lerp =
        |a: &[f64; 2], b: &[f64; 2], t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
    bisect_by(pairs, eps, dist, lerp, |pts| {
        sides(cfg, engine, base, pts, att)
    })?;
    Ok(())
}

/// `--pairs`, `--eps`, `--edge-tol`, `--periods`, checked.
fn options(a: &EdgeArgs) -> Result<(f64, f64, f64, f64)> {
    let number = |flag: &str, t: &Option<String>, d: f64| match t {
        None => Ok(d),
        Some(s) => parse_single(flag, s),
    };
    let whole = |flag: &str, v: f64, hi: f64| {
        if (1.0..=hi).contains(&v) && v.fract() == 0.0 {
            Ok(v)
        } else {
            Err(Error::invalid(
                flag,
                v,
                format!("a whole number from 1 to {hi}"),
            ))
        }
    };
    let pairs = whole("--pairs", number("--pairs", &a.pairs, 8.0)?, 256.0)?;
    let eps = number("--eps", &a.eps, 1e-9)?;
    if !(eps > 0.0 && eps < 1e-2) {
        return Err(Error::invalid("--eps", eps, "must satisfy 0 < eps < 0.01"));
    }
    let edge_tol = number("--edge-tol", &a.edge_tol, 1e-8)?;
    if !(edge_tol > 0.0) {
        return Err(Error::invalid("--edge-tol", edge_tol, "must be > 0"));
    }
    let periods = whole("--periods", number("--periods", &a.periods, 200.0)?, 1e5)?;
    Ok((pairs, eps, edge_tol, periods))
}

/// The shooting parameters of `cfg`'s model at its (first) parameter set, `steps` per period (the
/// second mode's and the coupling's only for the coupled model).
pub(crate) fn orbit_params_of(cfg: &SweepConfig, steps: usize) -> OrbitParams {
    let g = |i: Input| cfg.values[i as usize].1[0];
    let coupled = cfg.model == Model::Coupled;
    let c = |i: Input| if coupled { g(i) } else { 0.0 };
    OrbitParams {
        model: match cfg.model {
            Model::Forced => OrbitModel::Forced,
            Model::SelfSustained => OrbitModel::SelfSustained,
            Model::Coupled => OrbitModel::Coupled,
        },
        f0: g(Input::F0),
        alpha: g(Input::Alpha),
        q_inv: g(Input::QInv),
        beta: g(Input::Beta),
        omega2: c(Input::Omega2),
        q2_inv: c(Input::Q2Inv),
        j1: c(Input::J1),
        j2: c(Input::J2),
        steps,
        multiple: 1,
    }
}

/// What edge tracking and the critical shock share: the box run once and clustered, and, forced,
/// the run settings whose time step divides the drive period (the self-sustained models, which
/// only `analyze shock` takes, keep the box's settings).
pub(crate) struct BoxRun {
    pub engine: Engine,
    pub box_cfg: SweepConfig,
    /// Classification runs: t-end a whole number of periods, the step dividing the period.
    pub class_cfg: SweepConfig,
    /// One drive period (forced).
    pub step_cfg: SweepConfig,
    pub inputs: Vec<Inputs>,
    pub outcomes: Vec<Outcome>,
    pub labels: Vec<usize>,
    /// The periodic attractors, largest basin first.
    pub basins: Vec<crate::analysis::attractors::Basin>,
    /// The drive's Ω (forced), or the frequency of the attractor of largest A.
    pub omega: f64,
    pub model: Model,
}

impl BoxRun {
    /// Runs the box of `a` (one parameter set, f64) and clusters it; `cmd` names the subcommand
    /// in errors. Only the forced model unless `any_model`; the sweep flags it does not take
    /// (`cli::NOT_TAKEN_BY_BOX`) are refused first.
    pub(crate) fn run(
        a: &crate::app::cli::SweepArgs,
        cmd: &str,
        any_model: bool,
    ) -> Result<BoxRun> {
        let mut inp = a.inputs();
        inp.refuse(
            cmd,
            crate::app::cli::NOT_TAKEN_BY_BOX,
            "it runs one box of starts in f64 and writes one table (-o), with no sidecar",
        )?;
        let model = inp.model.unwrap_or(Model::SelfSustained);
        if model != Model::Forced && !any_model {
            return Err(Error::invalid(
                "--model",
                inp.model.map_or("self-sustained", |m| m.name()),
                format!("{cmd} works on the forced model; give --model forced"),
            ));
        }
        if inp.precision == Some(Precision::F32) {
            return Err(Error::invalid(
                "--precision",
                "f32",
                format!("{cmd} runs its box in f64 always; leave it out"),
            ));
        }
        inp.precision = Some(Precision::F64);
        inp.quiet = true;
        let box_cfg = SweepConfig::from_inputs(&inp)?;
        for &i in &Input::ALL[..Input::X0 as usize] {
            if box_cfg.values[i as usize].1.len() > 1 {
                let (flag, text) = inp.given_as(i, box_cfg.model);
                return Err(Error::invalid(
                    flag,
                    text,
                    format!("{cmd} works at one parameter set; give every parameter one value"),
                ));
            }
        }
        let (mut engine, _) = backend::select(&box_cfg)?;
        let n = box_cfg.n_trajectories();
        let inputs = chunk_inputs(&box_cfg, 0, n);
        let mut obs = Vec::with_capacity(n);
        for part in inputs.chunks(engine.chunk_len(&box_cfg)) {
            obs.extend(engine.run_chunk(&box_cfg, part)?.obs);
        }
        let outcomes: Vec<Outcome> = obs.iter().map(|o| outcome(model, o)).collect();
        let c = classify(&outcomes, 1, 1e-3);
        let mut basins: Vec<crate::analysis::attractors::Basin> = c
            .basins
            .iter()
            .filter(|b| b.kind == Kind::Periodic)
            .cloned()
            .collect();
        basins.sort_by_key(|b| std::cmp::Reverse(b.count));
        if basins.len() < 2 {
            return Err(Error::invalid(
                "--x0/--v0",
                format!("{n} starts"),
                format!(
                    "reach {} attractor(s); {cmd} needs starts in two basins (widen the box or change the parameters)",
                    basins.len()
                ),
            ));
        }
        let (omega, class_cfg, step_cfg) = if model == Model::Forced {
            let omega = box_cfg.values[Input::OmegaDrive as usize].1[0];
            let period = 2.0 * std::f64::consts::PI / omega;
            let steps = (period / box_cfg.dt).ceil();
            let mut class_cfg = box_cfg.clone();
            class_cfg.dt = period / steps;
            class_cfg.t_end = (box_cfg.t_end / period).ceil() * period;
            class_cfg.t_measure = box_cfg.t_measure.min(class_cfg.t_end / 2.0);
            let mut step_cfg = class_cfg.clone();
            step_cfg.t_end = period;
            step_cfg.t_measure = period;
            (omega, class_cfg, step_cfg)
        } else {
            let att: Vec<[f64; COORDS]> = basins.iter().map(|b| b.mean).collect();
            let omega = crate::app::shock::largest_frequency(&att);
            (omega, box_cfg.clone(), box_cfg.clone())
        };
        Ok(BoxRun {
            engine,
            box_cfg,
            class_cfg,
            step_cfg,
            inputs,
            outcomes,
            labels: c.labels,
            basins,
            omega,
            model,
        })
    }

    /// The box rows that reached the periodic attractor `id`.
    pub(crate) fn members(&self, id: usize) -> Vec<usize> {
        (0..self.outcomes.len())
            .filter(|&r| self.outcomes[r].kind == Kind::Periodic && self.labels[r] == id)
            .collect()
    }

    /// Row r's start (x0, v0).
    pub(crate) fn start(&self, r: usize) -> [f64; 2] {
        [
            self.inputs[r][Input::X0 as usize],
            self.inputs[r][Input::V0 as usize],
        ]
    }

    /// The inputs of a start (x, v) at the box's parameters.
    pub(crate) fn inputs_at(&self, s: [f64; 2]) -> Inputs {
        let mut i = self.inputs[0];
        i[Input::X0 as usize] = s[0];
        i[Input::V0 as usize] = s[1];
        i
    }

    /// The periodic orbit's shooting parameters at the box's parameter set.
    pub(crate) fn orbit_params(&self) -> OrbitParams {
        orbit_params_of(&self.box_cfg, 2000)
    }
}

/// One pair's result: the edge state at the force's phase zero, the orbit the shooting polished
/// it into (None: no convergence), the orbit's largest multiplier modulus and how many lie
/// outside the unit circle, and the periods followed.
pub(crate) struct Found {
    pub edge: [f64; 4],
    pub orbit: Option<Orbit>,
    pub stability: Option<(f64, usize)>,
    pub periods: usize,
}

/// Scaled distance between two mechanical states (components of scale 0 left out).
pub(crate) fn scaled_dist(a: &[f64; 4], b: &[f64; 4], scale: &[f64; 4]) -> f64 {
    (0..4)
        .filter(|&c| scale[c] > 0.0)
        .map(|c| ((a[c] - b[c]) / scale[c]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Runs `analyze edge`.
pub fn run(a: &EdgeArgs) -> Result<()> {
    let (pairs_n, eps, edge_tol, periods) = options(a)?;
    let mut fb = BoxRun::run(&a.sweep, "analyze edge", true)?;
    let att = [fb.basins[0].mean, fb.basins[1].mean];
    let coupled = fb.model == Model::Coupled;
    let (scale, _) = crate::app::shock::scale_of(&att, fb.omega, coupled);
    let opts = (pairs_n as usize, eps, edge_tol, periods as usize);
    let found = if fb.model == Model::Forced {
        track_forced(&mut fb, opts)?
    } else {
        crate::app::edge_phase::track(&mut fb, opts, scale)?
    };
    let opt = |v: Option<f64>| v.map_or(String::new(), num);
    let rows: Vec<Vec<String>> = found
        .iter()
        .enumerate()
        .map(|(j, f)| {
            let y = f.orbit.as_ref().map_or(f.edge, |o| o.y0);
            let mut r = vec![j.to_string()];
            let second = |v: &[f64; 4], r: &mut Vec<String>| {
                r.extend([format!("{}", v[0]), format!("{}", v[1])]);
                if coupled {
                    r.extend([format!("{}", v[2]), format!("{}", v[3])]);
                } else {
                    r.extend([String::new(), String::new()]);
                }
            };
            second(&y, &mut r);
            second(&f.edge, &mut r);
            match &f.orbit {
                Some(o) => r.extend([
                    num(o.frequency),
                    num(o.amplitude),
                    opt(o.amplitude2.filter(|_| coupled)),
                    num(o.phase_lag),
                ]),
                None => r.extend(std::iter::repeat_n(String::new(), 4)),
            }
            match f.stability {
                Some((m, n)) => r.extend([num(m), n.to_string()]),
                None => r.extend([String::new(), String::new()]),
            }
            r.push(opt(f
                .orbit
                .as_ref()
                .map(|o| scaled_dist(&o.y0, &f.edge, &scale))));
            r.push(f.periods.to_string());
            r
        })
        .collect();
    if !a.sweep.quiet {
        crate::note!(
            "duffsweep analyze edge: {} pairs between the attractors A = {:.5} and A = {:.5}, {} periods at most",
            rows.len(),
            att[0][1],
            att[1][1],
            periods
        );
    }
    write_table(a.sweep.output.as_deref(), &HEADER, &rows)
}

/// Forced edge tracking: pairs of (x, v) at the drive's phase zero, stepped one drive period
/// and bisected again, every period; `opts` = (pairs, eps, edge-tol, periods).
fn track_forced(fb: &mut BoxRun, opts: (usize, f64, f64, usize)) -> Result<Vec<Found>> {
    let (pairs_n, eps, edge_tol, periods) = opts;
    let basins = &fb.basins;
    let att = [basins[0].mean, basins[1].mean];
    let (m0, m1) = (fb.members(basins[0].id), fb.members(basins[1].id));
    let k = pairs_n.min(m0.len()).min(m1.len());
    // Pairs spread over both members' lists.
    let mut pairs: Vec<Pair> = (0..k)
        .map(|j| {
            (
                fb.start(m0[j * m0.len() / k]),
                fb.start(m1[j * m1.len() / k]),
            )
        })
        .collect();
    let omega = fb.omega;
    let base = fb.inputs[0];
    let (class_cfg, step_cfg) = (fb.class_cfg.clone(), fb.step_cfg.clone());
    let op = fb.orbit_params();
    let engine = &mut fb.engine;
    let scale = [att[0][1].max(att[1][1]), omega * att[0][1].max(att[1][1])];
    let mid = |p: &Pair| [(p.0[0] + p.1[0]) / 2.0, (p.0[1] + p.1[1]) / 2.0];
    bisect(&class_cfg, engine, &base, &mut pairs, &att, scale, eps)?;
    let mut moved = vec![f64::INFINITY; pairs.len()];
    let mut done = vec![0usize; pairs.len()];
    for it in 1..=periods {
        let open: Vec<usize> = (0..pairs.len()).filter(|&j| moved[j] >= edge_tol).collect();
        if open.is_empty() {
            break;
        }
        // One period of both ends of every open pair.
        let starts: Vec<[f64; 2]> = open
            .iter()
            .flat_map(|&j| [pairs[j].0, pairs[j].1])
            .collect();
        let ins: Vec<Inputs> = starts
            .iter()
            .map(|s| {
                let mut i = base;
                i[Input::X0 as usize] = s[0];
                i[Input::V0 as usize] = s[1];
                i
            })
            .collect();
        let (_, st) = engine.run_chunk_from(&step_cfg, &ins, None)?;
        let ends = st.positions();
        let before: Vec<[f64; 2]> = open.iter().map(|&j| mid(&pairs[j])).collect();
        let mut sub: Vec<Pair> = open
            .iter()
            .enumerate()
            .map(|(n, _)| (ends[2 * n], ends[2 * n + 1]))
            .collect();
        bisect(&class_cfg, engine, &base, &mut sub, &att, scale, eps)?;
        for (n, &j) in open.iter().enumerate() {
            pairs[j] = sub[n];
            let m = mid(&pairs[j]);
            moved[j] = (((m[0] - before[n][0]) / scale[0]).powi(2)
                + ((m[1] - before[n][1]) / scale[1]).powi(2))
            .sqrt();
            done[j] = it;
        }
    }
    // Polish each edge state into the saddle's orbit; its multipliers are the monodromy's.
    Ok(pairs
        .iter()
        .zip(done)
        .map(|(p, periods)| {
            let e = mid(p);
            let edge = [e[0], e[1], 0.0, 0.0];
            let orbit = op.polish(omega, omega, edge);
            let stability = orbit.as_ref().map(|o| {
                let fm = o.floquet.iter().map(|m| m.norm()).fold(0.0, f64::max);
                (fm, o.floquet.iter().filter(|m| m.norm() > 1.0).count())
            });
            Found {
                edge,
                orbit,
                stability,
                periods,
            }
        })
        .collect())
}
