//! `duffsweep analyze shock`: the minimal critical shock of each attractor (Klinshov, Nekorkin
//! and Kurths, New J. Phys. 18, 013004 (2016); Attractors.jl's `minimal_critical_shock`): the
//! smallest kick of the mechanical state, applied to a point of the attractor, after which the
//! trajectory ends on another attractor. Distances are Euclidean in the scaled coordinates
//! (x / A*, v / (Ω* A*)) and, coupled, (x2 / A2*, v2 / (Ω* A2*)): A* and A2* the largest
//! attractor amplitudes of x and x2, Ω* the drive (forced) or the frequency of the attractor
//! with A*.
//!
//! The box of starts runs once (`BoxRun`, f64) for the attractors. The point kicked:
//! - forced: the exact periodic orbit's state at the drive's phase zero (the shooting polishes the
//!   final state of a member run to a whole number of periods); the kicked start runs from
//!   there with a fresh fit, as any start;
//! - self-sustained and coupled: a member's whole final state, estimator included, run on to the
//!   force's next phase zero (to within half a step). The kick changes (x, v, x2, v2) only: a
//!   mechanical shock hits the resonator, not the electronics, so the ring of slot integrals and
//!   the force's phase go on as they were, and the run continues from there (as a ramp
//!   continues).
//!
//! Directions: D angles θ_k = 2πk/D in the (x, v) plane, or, coupled, D points of a Sobol sequence
//! mapped to the unit sphere S³ (equal-area Hopf coordinates). Along all of them at once the kick
//! size is bisected on the ensemble (16 sizes in [lo, hi] run to t-end, the interval shrinks to the
//! first two neighbours whose end states differ: the smallest size that leaves, not any) until hi −
//! lo < `--eps`; or, with `--grid-step h`, every size 0, h, 2h, … is run, 16 at a time, up to the
//! first that leaves (the brute force the bisection is tested against). The result is the smallest
//! size over the directions, its direction and the attractor it tips to; a direction that does not
//! leave within the box's half-diagonal gives nothing. Only kicks along the D directions are seen
//! (an upper bound on the minimum over all directions), unless `--refine R` searches R rounds of
//! directions around the best one ([`refined_kick`]); a tongue of another basin thinner than one
//! sixteenth of the first interval (or than h) can be stepped over. `basins continue --shock D`
//! runs the same search at every value, from a member's final state run on to phase zero. No WGSL
//! twin.

use crate::analysis::attractors::COORDS;
use crate::app::cli::ShockArgs;
use crate::app::edge::{nearest, sides_of, BoxRun};
use crate::app::rows::write_table;
use crate::config::range::parse_single;
use crate::config::sample::sobol_bits;
use crate::config::SweepConfig;
use crate::engine::backend::{Engine, States};
use crate::engine::grid::Inputs;
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::output::table::num;

/// Sizes per interval in one round (and per block of the grid search).
const SIZES: usize = 16;

const HEADER: [&str; 21] = [
    "attractor",
    "frequency",
    "amplitude",
    "amplitude2",
    "fraction",
    "x0",
    "v0",
    "x2_0",
    "v2_0",
    "kick_phase",
    "min_shock",
    "direction",
    "shock_dx",
    "shock_dv",
    "shock_dx2",
    "shock_dv2",
    "tips_to",
    "directions",
    "refine",
    "eps",
    "grid_step",
];

/// How the kick sizes are searched: unit directions in the scaled space, the largest size, and
/// the bisection tolerance or the grid step.
pub(crate) struct Search {
    pub dirs: Vec<[f64; 4]>,
    pub r_max: f64,
    pub eps: f64,
    pub grid_step: Option<f64>,
}

/// The smallest kick found: its scaled size, the index of its direction, the attractor it ends on.
pub(crate) type Shock = (f64, usize, usize);

/// `n` unit directions in the scaled (x, v, x2, v2) space: the (x, v) plane's θ_k = 2πk/n, or,
/// with `four` (coupled), Sobol points on S³: (√u cos 2πs, √u sin 2πs, √(1−u) cos 2πw,
/// √(1−u) sin 2πw) with (u, s, w) the k-th point, uniform on the sphere.
pub(crate) fn directions(n: usize, four: bool) -> Vec<[f64; 4]> {
    use std::f64::consts::TAU;
    (0..n)
        .map(|k| {
            if four {
                let u = |d: usize| (sobol_bits(k as u64, d) as f64 + 0.5) / 4_294_967_296.0;
                let (a, b) = (u(0).sqrt(), (1.0 - u(0)).sqrt());
                let (s, w) = (TAU * u(1), TAU * u(2));
                [a * s.cos(), a * s.sin(), b * w.cos(), b * w.sin()]
            } else {
                let th = TAU * k as f64 / n as f64;
                [th.cos(), th.sin(), 0.0, 0.0]
            }
        })
        .collect()
}

/// Half the box's diagonal in the scaled coordinates (at least 1): the largest kick tried.
pub(crate) fn box_radius(inputs: &[Inputs], scale: [f64; 4]) -> f64 {
    let ic = [Input::X0, Input::V0, Input::X2_0, Input::V2_0];
    let r2: f64 = ic
        .iter()
        .zip(scale)
        .map(|(&i, s)| {
            let (lo, hi) = inputs
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                    (l.min(x[i as usize]), h.max(x[i as usize]))
                });
            ((hi - lo) / 2.0 / s).powi(2)
        })
        .filter(|x| x.is_finite())
        .sum();
    r2.sqrt().max(1.0)
}

/// The scale (A*, Ω*A*, A2*, Ω*A2*) of attractors `att` at frequency `omega`, and the scale the
/// box's spans are measured in. Coupled, A2* is A* where no attractor moves x2; otherwise x2 is
/// not kicked (scale 0) and the box's x2 span counts for nothing.
pub(crate) fn scale_of(att: &[[f64; COORDS]], omega: f64, coupled: bool) -> ([f64; 4], [f64; 4]) {
    let a = att.iter().map(|p| p[1]).fold(0.0, f64::max);
    if !coupled {
        return (
            [a, omega * a, 0.0, 0.0],
            [a, omega * a, f64::INFINITY, f64::INFINITY],
        );
    }
    let a2 = att
        .iter()
        .map(|p| p[2])
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    let a2 = if a2 > 0.0 { a2 } else { a };
    let s = [a, omega * a, a2, omega * a2];
    (s, s)
}

/// The frequency of the attractor (of `att`) with the largest A: Ω* under phase control.
pub(crate) fn largest_frequency(att: &[[f64; COORDS]]) -> f64 {
    att.iter()
        .max_by(|p, q| p[1].total_cmp(&q[1]))
        .map_or(1.0, |q| q[0])
}

/// The smallest kick along `s`'s directions after which the run ends away from `home`; `ends`
/// runs a list of scaled kicks and says which attractor each ends on.
pub(crate) fn smallest_kick(
    s: &Search,
    home: usize,
    mut ends: impl FnMut(&[[f64; 4]]) -> Result<Vec<usize>>,
) -> Result<Option<Shock>> {
    let nd = s.dirs.len();
    let kick = |k: usize, r: f64| s.dirs[k].map(|c| c * r);
    // Per direction: the first size that leaves, and where to.
    let mut found: Vec<Option<(f64, usize)>> = vec![None; nd];
    match s.grid_step {
        None => {
            // [lo, hi] per direction; None once it is known not to leave.
            let mut iv: Vec<Option<(f64, f64)>> = vec![Some((0.0, s.r_max)); nd];
            loop {
                let open: Vec<usize> = (0..nd)
                    .filter(|&k| {
                        iv[k].is_some_and(|(lo, hi)| found[k].is_none() || hi - lo >= s.eps)
                    })
                    .collect();
                if open.is_empty() {
                    break;
                }
                let r =
                    |(lo, hi): (f64, f64), m: usize| lo + (hi - lo) * m as f64 / (SIZES - 1) as f64;
                let mut kicks = Vec::with_capacity(open.len() * SIZES);
                for &k in &open {
                    let b = iv[k].unwrap_or((0.0, 0.0));
                    kicks.extend((0..SIZES).map(|m| kick(k, r(b, m))));
                }
                let e = ends(&kicks)?;
                for (n, &k) in open.iter().enumerate() {
                    let b = iv[k].unwrap_or((0.0, 0.0));
                    let e = &e[n * SIZES..(n + 1) * SIZES];
                    match (1..SIZES).find(|&m| e[m] != home) {
                        Some(m) => {
                            iv[k] = Some((r(b, m - 1), r(b, m)));
                            found[k] = Some((r(b, m), e[m]));
                        }
                        None => iv[k] = None,
                    }
                }
            }
        }
        Some(h) => {
            let n_max = (s.r_max / h).floor() as usize;
            let mut open: Vec<usize> = (0..nd).collect();
            let mut m0 = 0;
            while m0 <= n_max && !open.is_empty() {
                let ms: Vec<usize> = (m0..(m0 + SIZES).min(n_max + 1)).collect();
                let kicks: Vec<[f64; 4]> = open
                    .iter()
                    .flat_map(|&k| ms.iter().map(move |&m| (k, m)))
                    .map(|(k, m)| kick(k, m as f64 * h))
                    .collect();
                let e = ends(&kicks)?;
                for (n, &k) in open.iter().enumerate() {
                    let e = &e[n * ms.len()..(n + 1) * ms.len()];
                    found[k] = (0..ms.len())
                        .find(|&j| e[j] != home)
                        .map(|j| (ms[j] as f64 * h, e[j]));
                }
                open.retain(|&k| found[k].is_none());
                m0 += SIZES;
            }
        }
    }
    Ok((0..nd)
        .filter_map(|k| found[k].map(|(r, to)| (r, k, to)))
        .min_by(|p, q| p.0.total_cmp(&q.0)))
}

/// A shock found: its scaled size, its unit direction, the attractor it ends on.
pub(crate) type Kick = (f64, [f64; 4], usize);

/// Directions per refinement round.
const REFINE_DIRS: usize = 16;

/// [`smallest_kick`] over `s`'s directions, then `rounds` rounds of refinement around the best
/// direction: [`REFINE_DIRS`] directions near it (a fan within an angle ρ in the (x, v) plane; on
/// S³ tangent offsets of lengths ρ/4 … ρ along Sobol directions, turning by up to atan ρ),
/// searched up to the best size so
/// far; the best of them, if smaller, is the new centre, and ρ shrinks (by 4 in the plane, 2 on
/// S³). ρ starts at the directions' spacing, 2π/D or (2π²/D)^(1/3), so the first round searches
/// between the sampled directions the minimum fell between.
pub(crate) fn refined_kick(
    s: &Search,
    rounds: usize,
    home: usize,
    mut ends: impl FnMut(&[[f64; 4]]) -> Result<Vec<usize>>,
) -> Result<Option<Kick>> {
    let Some((mut r, k, mut to)) = smallest_kick(s, home, &mut ends)? else {
        return Ok(None);
    };
    let mut d = s.dirs[k];
    let four = s.dirs.iter().any(|u| u[2] != 0.0 || u[3] != 0.0);
    let n = s.dirs.len() as f64;
    let mut rho = if four {
        (2.0 * std::f64::consts::PI.powi(2) / n).cbrt()
    } else {
        std::f64::consts::TAU / n
    };
    for _ in 0..rounds {
        let dirs = if four {
            let tangents = directions(REFINE_DIRS, true);
            tangents
                .iter()
                .enumerate()
                .map(|(j, t)| {
                    let dot: f64 = (0..4).map(|c| t[c] * d[c]).sum();
                    let tan: [f64; 4] = std::array::from_fn(|c| t[c] - dot * d[c]);
                    let len = tan.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
                    let step = rho * ((j % 4) + 1) as f64 / 4.0;
                    let u: [f64; 4] = std::array::from_fn(|c| d[c] + step * tan[c] / len);
                    let norm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
                    u.map(|x| x / norm)
                })
                .collect()
        } else {
            let th = d[1].atan2(d[0]);
            (0..REFINE_DIRS)
                .map(|j| {
                    let a = th + rho * (2.0 * (j as f64 + 0.5) / REFINE_DIRS as f64 - 1.0);
                    [a.cos(), a.sin(), 0.0, 0.0]
                })
                .collect()
        };
        let local = Search {
            dirs,
            r_max: r,
            eps: s.eps,
            grid_step: s.grid_step,
        };
        if let Some((r2, k2, to2)) = smallest_kick(&local, home, &mut ends)? {
            if r2 < r {
                (r, d, to) = (r2, local.dirs[k2], to2);
            }
        }
        rho /= if four { 2.0 } else { 4.0 };
    }
    Ok(Some((r, d, to)))
}

/// Kicks of a whole final state: copies of `point`'s trajectory `i` (inputs `input`) with the
/// scaled kicks (times `scale`) added, run on under `cfg` from there (drive phase and estimator
/// as they were), each told by the attractor of `att` it ends nearest.
pub(crate) fn state_kicks<'a>(
    engine: &'a mut Engine,
    cfg: &'a SweepConfig,
    point: &'a States,
    i: usize,
    input: Inputs,
    scale: [f64; 4],
    att: &'a [[f64; COORDS]],
) -> impl FnMut(&[[f64; 4]]) -> Result<Vec<usize>> + 'a {
    move |kicks: &[[f64; 4]]| {
        let cap = engine.chunk_cap(cfg);
        let mut out = Vec::with_capacity(kicks.len());
        for part in kicks.chunks(cap) {
            let real: Vec<[f64; 4]> = part
                .iter()
                .map(|k| [0, 1, 2, 3].map(|c| k[c] * scale[c]))
                .collect();
            let inputs = vec![input; part.len()];
            let (o, _) = engine.run_chunk_from(cfg, &inputs, Some(&point.kicked(i, &real)))?;
            out.extend(o.obs.iter().map(|o| nearest(o, att)));
        }
        Ok(out)
    }
}

/// Trajectory `i` of `st` (inputs `input`) run on to its force's next phase zero, as a state of
/// its own: `omega` is its frequency. Forced, the step is trimmed to divide the time left, so it
/// lands there exactly; under phase control the step stays (the estimator's slots are counted in
/// it) and it lands within half a step's phase, Ω·dt/2.
pub(crate) fn at_phase_zero(
    engine: &mut Engine,
    cfg: &SweepConfig,
    st: &States,
    i: usize,
    input: Inputs,
    omega: f64,
) -> Result<States> {
    use std::f64::consts::TAU;
    let psi = st.mechanical()[i].1.rem_euclid(TAU);
    let tau = (TAU - psi) / omega;
    let mut c = cfg.clone();
    (c.sections, c.lyapunov) = (None, None);
    let n = (tau / cfg.dt).round().max(1.0);
    if cfg.model == Model::Forced {
        c.dt = tau / n;
    }
    c.t_end = n * c.dt;
    c.t_measure = c.t_end;
    let (_, out) = engine.run_chunk_from(&c, &[input], Some(&st.select(&[i])))?;
    Ok(out)
}

/// The number of directions (flag `flag_d`, default 64) and the bisection tolerance (flag
/// `flag_e`), checked.
pub(crate) fn search_options(
    (flag_d, directions): (&str, Option<&str>),
    (flag_e, eps): (&str, Option<&str>),
    eps_default: f64,
) -> Result<(usize, f64)> {
    let dirs = match directions {
        None => 64.0,
        Some(t) => parse_single(flag_d, t)?,
    };
    if !((4.0..=4096.0).contains(&dirs) && dirs.fract() == 0.0) {
        return Err(Error::invalid(
            flag_d,
            dirs,
            "a whole number from 4 to 4096",
        ));
    }
    let eps = match eps {
        None => eps_default,
        Some(t) => parse_single(flag_e, t)?,
    };
    if !(eps > 0.0 && eps < 0.1) {
        return Err(Error::invalid(flag_e, eps, "must satisfy 0 < eps < 0.1"));
    }
    Ok((dirs as usize, eps))
}

/// Rounds of refinement (`flag`'s text): a whole number from 0 to 20, default 0.
pub(crate) fn refine_rounds(flag: &str, text: Option<&str>) -> Result<usize> {
    let Some(t) = text else {
        return Ok(0);
    };
    let r = parse_single(flag, t)?;
    if !((0.0..=20.0).contains(&r) && r.fract() == 0.0) {
        return Err(Error::invalid(flag, r, "a whole number from 0 to 20"));
    }
    Ok(r as usize)
}

/// Runs `analyze shock`.
pub fn run(a: &ShockArgs) -> Result<()> {
    let (n_dirs, eps) = search_options(
        ("--directions", a.directions.as_deref()),
        ("--eps", a.eps.as_deref()),
        1e-4,
    )?;
    let grid_step = match &a.grid_step {
        None => None,
        Some(t) => {
            let h = parse_single("--grid-step", t)?;
            if !(h > 0.0 && h < 1.0) {
                return Err(Error::invalid("--grid-step", h, "must satisfy 0 < h < 1"));
            }
            Some(h)
        }
    };
    let refine = refine_rounds("--refine", a.refine.as_deref())?;
    let mut fb = BoxRun::run(&a.sweep, "analyze shock", true)?;
    let att: Vec<[f64; COORDS]> = fb.basins.iter().map(|b| b.mean).collect();
    let coupled = fb.model == Model::Coupled;
    let (scale, span_scale) = scale_of(&att, fb.omega, coupled);
    let search = Search {
        dirs: directions(n_dirs, coupled),
        r_max: box_radius(&fb.inputs, span_scale),
        eps,
        grid_step,
    };
    let op = fb.orbit_params();
    let n_box = fb.outcomes.len();
    let (class_cfg, omega) = (fb.class_cfg.clone(), fb.omega);
    let mut rows = Vec::new();
    for (ai, b) in fb.basins.clone().iter().enumerate() {
        let member = fb.members(b.id)[0];
        let start = fb.inputs[member];
        let (_, st) = fb.engine.run_chunk_from(&class_cfg, &[start], None)?;
        let (y, phase, shock) = if fb.model == Model::Forced {
            let y = st.positions()[0];
            let y = op
                .polish(omega, omega, [y[0], y[1], 0.0, 0.0])
                .map_or(y, |o| [o.y0[0], o.y0[1]]);
            let fbr = &mut fb;
            let shock = refined_kick(&search, refine, ai, |kicks| {
                let ins: Vec<Inputs> = kicks
                    .iter()
                    .map(|k| fbr.inputs_at([y[0] + k[0] * scale[0], y[1] + k[1] * scale[1]]))
                    .collect();
                sides_of(&mut fbr.engine, &class_cfg, &ins, &att)
            })?;
            ([y[0], y[1], 0.0, 0.0], 0.0, shock)
        } else {
            let st = at_phase_zero(&mut fb.engine, &class_cfg, &st, 0, start, b.mean[0])?;
            let (y, phase) = st.mechanical()[0];
            let ends = state_kicks(&mut fb.engine, &class_cfg, &st, 0, start, scale, &att);
            (y, phase, refined_kick(&search, refine, ai, ends)?)
        };
        let mut row = vec![
            b.id.to_string(),
            num(b.mean[0]),
            num(b.mean[1]),
            if coupled {
                num(b.mean[2])
            } else {
                String::new()
            },
            num(b.count as f64 / n_box as f64),
        ];
        // A model without x2, v2 leaves their cells empty, as `analyze edge` does.
        let dims = if coupled { 4 } else { 2 };
        let cell = |c: usize, text: String| if c < dims { text } else { String::new() };
        row.extend((0..4).map(|c| cell(c, format!("{}", y[c]))));
        row.push(num(phase));
        match shock {
            Some((r, d, to)) => {
                row.push(num(r));
                row.push(num(d[1].atan2(d[0])));
                row.extend((0..4).map(|c| cell(c, num(r * d[c] * scale[c]))));
                row.push(fb.basins[to].id.to_string());
            }
            None => row.extend(std::iter::repeat_n(String::new(), 7)),
        }
        row.extend([
            n_dirs.to_string(),
            refine.to_string(),
            if grid_step.is_some() {
                String::new()
            } else {
                num(eps)
            },
            grid_step.map_or(String::new(), num),
        ]);
        rows.push(row);
    }
    rows.sort_by_key(|r| r[0].parse::<usize>().unwrap_or(0));
    write_table(a.sweep.output.as_deref(), &HEADER, &rows)
}
