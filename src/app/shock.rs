//! `duffsweep analyze shock`: the minimal critical shock of each attractor of the forced model
//! (Klinshov, Nekorkin and Kurths, New J. Phys. 18, 013004 (2016); Attractors.jl's
//! `minimal_critical_shock`): the smallest kick of (x, v), applied at the drive's phase zero to
//! a point of the attractor, after which the trajectory ends on another attractor. Distances are
//! Euclidean in (x / A*, v / (Ω A*)), A* the largest attractor's amplitude, so both axes are
//! in units of that orbit's size.
//!
//! The box of starts runs once (`ForcedBox`, f64, a time step dividing the period) for the
//! attractors; each attractor's point at phase zero is the exact periodic orbit's state there
//! (the shooting polishes the final state of a member run to a whole number of periods). Then, for
//! `--directions D` directions θ_k = 2πk/D at once, the kick size is bisected on the ensemble:
//! 16 sizes in [lo, hi] run to t-end, the interval shrinks to the first two neighbours whose end
//! states differ (the smallest size that leaves, not any), until hi − lo < `--eps`. The result is
//! the smallest hi over the directions, its direction and the attractor it tips to. A direction
//! that does not leave within the box's half-diagonal gives nothing. Only kicks along the D
//! directions are seen, and a tongue of another basin thinner than one sixteenth of the first
//! interval can be stepped over. No WGSL twin.

use crate::analysis::attractors::COORDS;
use crate::app::cli::ShockArgs;
use crate::app::edge::{nearest, ForcedBox};
use crate::config::range::parse_number;
use crate::engine::grid::Inputs;
use crate::error::{Error, Result};
use crate::models::Input;
use crate::output::table::{num, write_table};

/// Sizes per interval in one round.
const SIZES: usize = 16;

const HEADER: [&str; 13] = [
    "attractor",
    "frequency",
    "amplitude",
    "fraction",
    "x0",
    "v0",
    "min_shock",
    "direction",
    "shock_dx",
    "shock_dv",
    "tips_to",
    "directions",
    "eps",
];

/// Runs `analyze shock`.
pub fn run(a: &ShockArgs) -> Result<()> {
    let dirs = match &a.directions {
        None => 64.0,
        Some(t) => parse_number("--directions", t)?,
    };
    if !((4.0..=4096.0).contains(&dirs) && dirs.fract() == 0.0) {
        return Err(Error::invalid(
            "--directions",
            dirs,
            "a whole number from 4 to 4096",
        ));
    }
    let dirs = dirs as usize;
    let eps = match &a.eps {
        None => 1e-4,
        Some(t) => parse_number("--eps", t)?,
    };
    if !(eps > 0.0 && eps < 0.1) {
        return Err(Error::invalid("--eps", eps, "must satisfy 0 < eps < 0.1"));
    }
    let mut fb = ForcedBox::run(&a.sweep, "analyze shock")?;
    let att: Vec<[f64; COORDS]> = fb.basins.iter().map(|b| b.mean).collect();
    let a_star = att.iter().map(|p| p[1]).fold(0.0, f64::max);
    let scale = [a_star, fb.omega * a_star];
    // The kick's largest size: the box's half-diagonal, scaled.
    let span = |k: usize| {
        let (lo, hi) = fb
            .inputs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), i| {
                (l.min(i[k]), h.max(i[k]))
            });
        (hi - lo) / 2.0
    };
    let r_max = ((span(Input::X0 as usize) / scale[0]).powi(2)
        + (span(Input::V0 as usize) / scale[1]).powi(2))
    .sqrt()
    .max(1.0);
    let op = fb.orbit_params();
    let n_box = fb.outcomes.len();
    let (class_cfg, omega) = (fb.class_cfg.clone(), fb.omega);
    let mut rows = Vec::new();
    for (ai, b) in fb.basins.clone().iter().enumerate() {
        let member = fb.members(b.id)[0];
        let start = fb.inputs_at(fb.start(member));
        let (_, st) = fb.engine.run_chunk_from(&class_cfg, &[start], None)?;
        let y = st.positions()[0];
        let y = op
            .polish(omega, [y[0], y[1], 0.0, 0.0])
            .map_or(y, |o| [o.y0[0], o.y0[1]]);
        let kick = |r: f64, th: f64| {
            [
                y[0] + r * th.cos() * scale[0],
                y[1] + r * th.sin() * scale[1],
            ]
        };
        // Per direction: [lo, hi] and, once it leaves, where to.
        let theta: Vec<f64> = (0..dirs)
            .map(|k| 2.0 * std::f64::consts::PI * k as f64 / dirs as f64)
            .collect();
        let mut iv: Vec<Option<(f64, f64, usize)>> = vec![Some((0.0, r_max, usize::MAX)); dirs];
        loop {
            let open: Vec<usize> = (0..dirs)
                .filter(|&k| iv[k].is_some_and(|(lo, hi, to)| to == usize::MAX || hi - lo >= eps))
                .collect();
            if open.is_empty() {
                break;
            }
            let mut ins: Vec<Inputs> = Vec::with_capacity(open.len() * SIZES);
            for &k in &open {
                let (lo, hi, _) = iv[k].unwrap_or((0.0, 0.0, 0));
                for m in 0..SIZES {
                    let r = lo + (hi - lo) * m as f64 / (SIZES - 1) as f64;
                    ins.push(fb.inputs_at(kick(r, theta[k])));
                }
            }
            let mut ends = Vec::with_capacity(ins.len());
            for part in ins.chunks(fb.engine.chunk_cap(&class_cfg)) {
                ends.extend(
                    fb.engine
                        .run_chunk(&class_cfg, part)?
                        .obs
                        .iter()
                        .map(|o| nearest(o, &att)),
                );
            }
            for (n, &k) in open.iter().enumerate() {
                let (lo, hi, _) = iv[k].unwrap_or((0.0, 0.0, 0));
                let e = &ends[n * SIZES..(n + 1) * SIZES];
                iv[k] = (1..SIZES).find(|&m| e[m] != ai).map(|m| {
                    let r = |m: usize| lo + (hi - lo) * m as f64 / (SIZES - 1) as f64;
                    (r(m - 1), r(m), e[m])
                });
            }
        }
        let best = (0..dirs)
            .filter_map(|k| iv[k].map(|(_, hi, to)| (hi, k, to)))
            .min_by(|p, q| p.0.total_cmp(&q.0));
        let mut row = vec![
            b.id.to_string(),
            num(b.mean[0]),
            num(b.mean[1]),
            num(b.count as f64 / n_box as f64),
            format!("{}", y[0]),
            format!("{}", y[1]),
        ];
        match best {
            Some((r, k, to)) => row.extend([
                num(r),
                num(theta[k]),
                num(r * theta[k].cos() * scale[0]),
                num(r * theta[k].sin() * scale[1]),
                fb.basins[to].id.to_string(),
            ]),
            None => row.extend(std::iter::repeat_n(String::new(), 5)),
        }
        row.extend([dirs.to_string(), num(eps)]);
        rows.push(row);
    }
    rows.sort_by_key(|r| r[0].parse::<usize>().unwrap_or(0));
    write_table(a.sweep.output.as_deref(), &HEADER, &rows)
}
