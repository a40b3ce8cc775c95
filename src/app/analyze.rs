//! `duffsweep analyze`: validates the flags (one sentence naming the flag, the value and what is
//! allowed; exit code 2), runs the analysis in `analysis/`, writes one CSV (atomically, or to
//! stdout). Knows nothing of wgpu or of the ensemble engine. No WGSL twin.

use crate::analysis::{backbone, gap, hb, multiple_scales, periodic};
use crate::app::cli::{
    AnalyzeCommand, BackboneArgs, CurveArgs, GapArgs, ModelArg, MsArgs, ParamArgs,
};
use crate::app::rows::write_table;
use crate::config::flags::{self, default_of, positive};
use crate::config::range::range_count;
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::output::table::{num, opt};
use crate::output::tabular::TableReader;
use std::f64::consts::PI;

/// Runs one `analyze` subcommand.
pub fn run(cmd: &AnalyzeCommand) -> anyhow::Result<()> {
    match cmd {
        AnalyzeCommand::Hb(a) => curves(a, false)?,
        AnalyzeCommand::Periodic(a) => curves(a, true)?,
        AnalyzeCommand::MultipleScales(a) => multiple_scales_cmd(a)?,
        AnalyzeCommand::Backbone(a) => backbone_cmd(a)?,
        AnalyzeCommand::Gap(a) => gap_cmd(a)?,
        AnalyzeCommand::Attractors(a) => crate::app::attractors::run(a)?,
        AnalyzeCommand::Boundary(a) => crate::app::boundary::run(a)?,
        AnalyzeCommand::Edge(a) => crate::app::edge::run(a)?,
        AnalyzeCommand::Shock(a) => crate::app::shock::run(a)?,
        AnalyzeCommand::Decay(a) => decay_cmd(a)?,
    }
    Ok(())
}

/// Most values of one RANGE of `analyze` (each costs a solve or a trajectory), counted before
/// any is made.
const MAX_GRID: f64 = 1e6;

/// A RANGE of `analyze`: at most [`MAX_GRID`] values.
fn grid_range(flag: &str, s: &str) -> Result<Vec<f64>> {
    if range_count(s) > MAX_GRID {
        return Err(Error::invalid(
            flag,
            s,
            format!(
                "{:.0} values; analyze takes at most {MAX_GRID:e} per RANGE",
                range_count(s)
            ),
        ));
    }
    crate::config::range::parse_range(flag, s)
}

// The flag checks are config::flags's, shared with `sweep`; these adapt them to clap's
// `Option<String>`.
fn scalar(flag: &str, v: &Option<String>, default: f64) -> Result<f64> {
    flags::number(flag, v.as_deref(), default)
}

fn required(flag: &str, v: &Option<String>) -> Result<f64> {
    flags::required(flag, v.as_deref())
}

/// Flags that the chosen mode does not use: an error naming the first one given.
fn reject_given(given: &[(&str, &Option<String>)], why: &str) -> Result<()> {
    let texts: Vec<(&str, Option<&str>)> = given.iter().map(|(f, v)| (*f, v.as_deref())).collect();
    flags::reject_given(&texts, why)
}

/// The theory's domain, where its continuations and shootings finish in bounded work (a branch
/// of 200,000 points at most): |v| ≤ hi, else bad input quoting what was typed.
fn within(flag: &str, typed: &Option<String>, v: f64, hi: f64) -> Result<()> {
    if v.abs() > hi {
        return Err(Error::invalid(
            flag,
            typed.clone().unwrap_or_else(|| format!("{v}")),
            format!(
                "the analysis covers |{}| ≤ {hi:e}",
                flag.trim_start_matches("--")
            ),
        ));
    }
    Ok(())
}

/// (f0, Q⁻¹, β) validated, with the model's defaults.
fn params(p: &ParamArgs, model: Model) -> Result<(f64, f64, f64)> {
    let f0 = scalar("--f0", &p.f0, default_of(model, Input::F0))?;
    let q_inv = positive(
        "--q-inv",
        scalar("--q-inv", &p.q_inv, default_of(model, Input::QInv))?,
    )?;
    flags::not_both(
        "--beta",
        p.beta.is_some(),
        "--beta-tilde",
        p.beta_tilde.as_deref(),
    )?;
    let beta = match (&p.beta, &p.beta_tilde) {
        (_, Some(_)) => scalar("--beta-tilde", &p.beta_tilde, 0.0)? * 4.0 / 3.0,
        _ => scalar("--beta", &p.beta, default_of(model, Input::Beta))?,
    };
    if f0 == 0.0 {
        return Err(Error::invalid("--f0", f0, "must be non-zero"));
    }
    within("--f0", &p.f0, f0, 1e3)?;
    within("--q-inv", &p.q_inv, q_inv, 10.0)?;
    if p.beta_tilde.is_some() {
        within("--beta-tilde", &p.beta_tilde, 0.75 * beta, 1e3)?;
    } else {
        within("--beta", &p.beta, beta, 1e3)?;
    }
    Ok((f0, q_inv, beta))
}

/// `--period-multiple M` (default 1), which only `analyze periodic --model forced` takes.
fn period_multiple(given: &Option<String>, allowed: bool) -> Result<usize> {
    let m = scalar("--period-multiple", given, 1.0)?;
    if !((1.0..=32.0).contains(&m) && m.fract() == 0.0) {
        return Err(Error::invalid(
            "--period-multiple",
            m,
            "must be a whole number in [1, 32]",
        ));
    }
    if m > 1.0 && !allowed {
        return Err(Error::invalid(
            "--period-multiple",
            m,
            "seeks period-m orbits of the forced model with analyze periodic (phase control has no drive period to multiply)",
        ));
    }
    Ok(m as usize)
}

/// `--alpha` of an analysis that takes it (default 1).
fn alpha_of(p: &ParamArgs) -> Result<f64> {
    let alpha = scalar("--alpha", &p.alpha, 1.0)?;
    within("--alpha", &p.alpha, alpha, 1e3)?;
    Ok(alpha)
}

/// `--alpha` for the analyses written for α = 1 (harmonic balance, multiple scales, the
/// backbone, the gap): any other value is bad input naming the one that takes it.
fn alpha_one(p: &ParamArgs, what: &str) -> Result<()> {
    match &p.alpha {
        Some(t) if alpha_of(p)? != 1.0 => Err(Error::invalid(
            "--alpha",
            t,
            format!("{what} is written for α = 1; analyze periodic takes any α"),
        )),
        _ => Ok(()),
    }
}

fn phi0_range(v: &Option<String>, default: &str) -> Result<Vec<f64>> {
    let s = v.clone().unwrap_or_else(|| default.to_string());
    let vals = grid_range("--phi0", &s)?;
    for &p in &vals {
        if !(p > 0.0 && p < PI) {
            return Err(Error::invalid(
                "--phi0",
                &s,
                format!("each φ0 must lie in (0, π), and {p} does not"),
            ));
        }
    }
    Ok(vals)
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(|a, b| a.total_cmp(b));
    v.dedup();
    v
}

/// `analyze hb` and `analyze periodic`.
fn curves(a: &CurveArgs, exact: bool) -> Result<()> {
    let model: Model = a.model.unwrap_or(ModelArg::SelfSustained).into();
    let (f0, q_inv, beta) = params(&a.params, model)?;
    let coupled = model == Model::Coupled;
    if !coupled {
        reject_given(
            &[
                ("--omega2", &a.mode.omega2),
                ("--q2-inv", &a.mode.q2_inv),
                ("--j1", &a.mode.j1),
                ("--j2", &a.mode.j2),
            ],
            &format!("the {} model does not use it", model.name()),
        )?;
    }
    let omega2 = positive("--omega2", scalar("--omega2", &a.mode.omega2, 1.3)?)?;
    let q2_inv = positive("--q2-inv", scalar("--q2-inv", &a.mode.q2_inv, 0.0039)?)?;
    let j1 = scalar("--j1", &a.mode.j1, 1e-4)?;
    let j2 = scalar("--j2", &a.mode.j2, 1.0)?;
    within("--omega2", &a.mode.omega2, omega2, 100.0)?;
    within("--q2-inv", &a.mode.q2_inv, q2_inv, 10.0)?;
    within("--j1", &a.mode.j1, j1, 1e3)?;
    within("--j2", &a.mode.j2, j2, 1e3)?;
    let h_max = scalar("--max-step", &a.max_step, if exact { 0.05 } else { 0.01 })?;
    // Smaller steps could not cover a branch within the continuation's point budget (hb 200,000
    // points, periodic 20,000), and would run for hours.
    let h_floor = if exact { 1e-3 } else { 1e-4 };
    if !(h_floor..=1.0).contains(&h_max) {
        return Err(Error::invalid(
            "--max-step",
            h_max,
            format!("must be in [{h_floor:e}, 1] (arclength per continuation step)"),
        ));
    }
    let steps = scalar("--steps-per-period", &a.steps_per_period, 4096.0)?;
    if !((64.0..=1e6).contains(&steps) && steps.fract() == 0.0) {
        return Err(Error::invalid(
            "--steps-per-period",
            steps,
            "must be a whole number in [64, 1000000]",
        ));
    }
    let forced = model == Model::Forced;
    let grid = if forced {
        if let Some(p) = &a.phi0 {
            return Err(Error::invalid(
                "--phi0",
                p,
                "the forced model is swept with --omega",
            ));
        }
        let s = a.omega.clone().unwrap_or_else(|| "0.5:3.5:31".into());
        let v = grid_range("--omega", &s)?;
        for &w in &v {
            if !(w > 0.0) {
                return Err(Error::invalid("--omega", w, "each Ω must be > 0"));
            }
        }
        sorted(v)
    } else {
        if let Some(w) = &a.omega {
            return Err(Error::invalid(
                "--omega",
                w,
                format!("the {} model is swept with --phi0", model.name()),
            ));
        }
        sorted(phi0_range(&a.phi0, "0.01pi:0.99pi:99")?)
    };
    let pcol = if forced { "omega_drive" } else { "phi0" };
    if let (false, true, Some(dt)) = (exact, forced, &a.dt) {
        return Err(Error::invalid(
            "--dt",
            dt,
            "is the step of the closed loop whose multipliers judge the orbits under phase control; the forced model has none",
        ));
    }
    if let (false, Some(path)) = (exact, &a.seeds) {
        return Err(Error::invalid(
            "--seeds",
            path.display(),
            "seeds the exact orbits: use it with analyze periodic",
        ));
    }
    let multiple = period_multiple(&a.period_multiple, exact && forced)?;
    let by_loop = match a.stability.as_deref().map(str::trim) {
        None | Some("loop") => true,
        Some("folds") => false,
        Some(s) => return Err(Error::invalid("--stability", s, "must be loop or folds")),
    };
    if let (Some(s), true) = (&a.stability, exact || forced) {
        return Err(Error::invalid(
            "--stability",
            s,
            "chooses how analyze hb judges orbits under phase control; analyze periodic always uses the closed loop, the forced hb its slow flow",
        ));
    }
    if let (false, Some(dt)) = (by_loop, &a.dt) {
        return Err(Error::invalid(
            "--dt",
            dt,
            "is the closed loop's step; --stability folds does not run the loop",
        ));
    }
    let p = periodic::OrbitParams {
        model: match model {
            Model::Forced => periodic::OrbitModel::Forced,
            Model::SelfSustained => periodic::OrbitModel::SelfSustained,
            Model::Coupled => periodic::OrbitModel::Coupled,
        },
        f0,
        alpha: alpha_of(&a.params)?,
        multiple,
        q_inv,
        beta,
        omega2,
        q2_inv,
        j1,
        j2,
        steps: steps as usize,
    };
    let dt = positive("--dt", scalar("--dt", &a.dt, model.default_times().0)?)?;
    if !(1e-4..=0.1).contains(&dt) {
        return Err(Error::invalid("--dt", dt, "must be in [1e-4, 0.1]"));
    }
    let (header, rows, mut folds) = if !exact {
        alpha_one(&a.params, "analyze hb")?;
        let out = hb_rows(&p, &grid, h_max, dt, by_loop, a.quiet);
        let folds: Vec<f64> = out.iter().filter(|r| r.fold).map(|r| r.param).collect();
        let (h, r) = hb_table(pcol, &out);
        (h, r, folds)
    } else {
        let extra = match &a.seeds {
            None => Vec::new(),
            Some(path) => {
                let (extra, skipped) = read_seeds(path, &p, &grid)?;
                if !a.quiet {
                    crate::note!(
                        "duffsweep analyze: {} extra seeds from {} ({skipped} rows skipped: not \
                         settled, another parameter set, or outside the {pcol} range)",
                        extra.len(),
                        path.display()
                    );
                }
                extra
            }
        };
        let (mut out, dropped) = periodic::curves_seeded(&p, &grid, h_max, &extra);
        // Period-m orbits of the forced model: stable from their m-period monodromy (the open
        // loop), as `stable_folds` has it.
        let kept = if multiple == 1 {
            loop_stability(&p, dt, &mut out)
        } else {
            0
        };
        if kept > 0 && !a.quiet {
            crate::note!(
                "duffsweep analyze: {kept} orbits without closed-loop multipliers (the loop \
                 diverges, or Ω is outside the band): their stable column is the fold heuristic's"
            );
        }
        if dropped > 0 && !a.quiet {
            crate::note!(
                "duffsweep analyze: {dropped} traced points left out: with twice the \
                 --steps-per-period ({}) they do not close to {:e} (fast oscillations the \
                 steps do not resolve; raise --steps-per-period to look at them)",
                2 * p.steps,
                periodic::RESOLVED_TOL
            );
        }
        if out.is_empty() && dropped == 0 && !a.quiet {
            let tried = if a.seeds.is_none() {
                "harmonic balance's"
            } else {
                "harmonic balance's or --seeds'"
            };
            crate::note!(
                "duffsweep analyze: no exact orbit found: Newton converged from none of {tried} seeds; \
                 seed it from simulations with --seeds FILE (a sweep's rows at these parameters)"
            );
        }
        let folds: Vec<f64> = out.iter().filter(|r| r.fold).map(|r| r.param).collect();
        let (h, r) = periodic_table(pcol, &out);
        (h, r, folds)
    };
    if !a.quiet {
        folds.sort_by(|x, y| x.total_cmp(y));
        folds.dedup_by(|x, y| (*x - *y).abs() < 1e-9);
        let list: Vec<String> = folds.iter().map(|f| format!("{f:.6}")).collect();
        crate::note!(
            "duffsweep analyze: {} points; folds at {pcol} = [{}]",
            rows.len(),
            list.join(", ")
        );
    }
    write_table(a.output.as_deref(), &header, &rows)
}

/// `analyze hb`'s rows: harmonic balance for `p`'s model over `grid` (forced: against Ω, with
/// the slow flow's stability; phase control: against φ0, judged by the closed loop at step `dt`
/// when `by_loop`, else by the fold rule).
pub fn hb_rows(
    p: &periodic::OrbitParams,
    grid: &[f64],
    h_max: f64,
    dt: f64,
    by_loop: bool,
    quiet: bool,
) -> Vec<hb::HbRow> {
    let beta_tilde = 0.75 * p.beta;
    if p.model == periodic::OrbitModel::Forced {
        let fp = hb::ForcedParams {
            f0: p.f0,
            q_inv: p.q_inv,
            beta_tilde,
        };
        return hb::forced_curves(&fp, grid, h_max);
    }
    let coupled = p.model == periodic::OrbitModel::Coupled;
    let hp = hb::PhaseParams {
        f0: p.f0,
        q_inv: p.q_inv,
        beta_tilde,
        omega2: p.omega2,
        q2_inv: p.q2_inv,
        j1: if coupled { p.j1 } else { 0.0 },
        j2: if coupled { p.j2 } else { 0.0 },
    };
    let mut out = hb::phase_curves(&hp, grid, h_max);
    let kept = if by_loop {
        hb_loop_stability(p, dt, &mut out)
    } else {
        0
    };
    if kept > 0 && !quiet {
        crate::note!(
            "duffsweep analyze: {kept} points without an exact orbit within {} % or without \
             closed-loop multipliers: their stable column is the fold heuristic's",
            100.0 * HB_ORBIT_MATCH
        );
    }
    out
}

/// The `analyze hb` table: header and rows.
pub fn hb_table(pcol: &'static str, out: &[hb::HbRow]) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let header = vec![
        pcol,
        "branch",
        "frequency",
        "amplitude",
        "amplitude2",
        "psi2",
        "stable",
        "loop_multiplier_max",
        "loop_decay_rate",
        "stable_folds",
        "residual",
        "fold",
    ];
    let rows = out
        .iter()
        .map(|r| {
            vec![
                num(r.param),
                r.branch.to_string(),
                num(r.frequency),
                num(r.amplitude),
                opt(r.amplitude2),
                opt(r.psi2),
                r.stable.to_string(),
                opt(r.loop_stability.map(|l| l.0)),
                opt(r.loop_stability.map(|l| l.1)),
                r.stable_folds.to_string(),
                num(r.residual),
                r.fold.to_string(),
            ]
        })
        .collect();
    (header, rows)
}

/// Fills each orbit's `loop_stability` from the closed loop's Floquet multipliers
/// (`engine::loop_floquet`, the f64 kernel at step ≈ `dt`) and sets `stable` from them
/// (|μ|max < 1); an orbit whose loop cannot be analysed (it diverges, or Ω̂ would leave the
/// band) keeps the fold heuristic's verdict. Returns how many kept it.
pub fn loop_stability(
    op: &periodic::OrbitParams,
    dt: f64,
    rows: &mut [periodic::OrbitRow],
) -> usize {
    use crate::config::SweepBuilder;
    use crate::engine::grid::{inputs_at, ORBIT_OMEGA};
    use crate::engine::loop_floquet::loop_floquet;
    use rayon::prelude::*;
    let model = match op.model {
        periodic::OrbitModel::Forced => Model::Forced,
        periodic::OrbitModel::SelfSustained => Model::SelfSustained,
        periodic::OrbitModel::Coupled => Model::Coupled,
    };
    let mut b = SweepBuilder::new(model)
        .value(Input::F0, op.f0)
        .value(Input::QInv, op.q_inv)
        .value(Input::Beta, op.beta)
        .value(Input::Alpha, op.alpha)
        .dt(dt);
    if model == Model::Coupled {
        b = b
            .value(Input::Omega2, op.omega2)
            .value(Input::Q2Inv, op.q2_inv)
            .value(Input::J1, op.j1)
            .value(Input::J2, op.j2);
    }
    let Ok(cfg) = b.build() else {
        return rows.len();
    };
    let pcol = if model == Model::Forced {
        Input::OmegaDrive
    } else {
        Input::Phi0
    };
    let found: Vec<Option<(f64, f64)>> = rows
        .par_iter()
        .map(|r| {
            let mut inp = inputs_at(&cfg, 0);
            inp[pcol as usize] = r.param;
            for (k, i) in [Input::X0, Input::V0, Input::X2_0, Input::V2_0]
                .iter()
                .enumerate()
            {
                inp[*i as usize] = r.orbit.y0[k];
            }
            inp[ORBIT_OMEGA] = r.orbit.frequency;
            let (lo, hi) = cfg.omega_band;
            if !(lo..=hi).contains(&r.orbit.frequency) {
                return None;
            }
            loop_floquet(&cfg, &inp).map(|l| (l.multiplier_max, l.decay_rate))
        })
        .collect();
    let mut kept = 0;
    for (r, f) in rows.iter_mut().zip(found) {
        r.loop_stability = f;
        match f {
            Some((m, _)) => r.stable = m < 1.0,
            None => kept += 1,
        }
    }
    kept
}

/// How far (relative, in Ω and in A each) the exact orbit the shooting converges to from a
/// harmonic-balance point may lie from it and still be that point's orbit: harmonic balance is
/// within 5.4 % in Ω and 1.3 % in A of the exact orbits on the Fig. 2 set (the 5.4 % at φ0 =
/// 0.01π), so a point that lands farther has converged onto another branch.
pub const HB_ORBIT_MATCH: f64 = 0.1;

/// Under phase control: fills each harmonic-balance point's `loop_stability` from the closed
/// loop's multipliers of the exact orbit the shooting converges to from it (seeded as
/// `analyze periodic --seeds` seeds a measured state, accepted within [`HB_ORBIT_MATCH`]) and
/// sets `stable` from them; a point without such an orbit, or whose loop cannot be analysed,
/// keeps the fold heuristic's verdict. Returns how many kept it.
pub fn hb_loop_stability(op: &periodic::OrbitParams, dt: f64, rows: &mut [hb::HbRow]) -> usize {
    use rayon::prelude::*;
    let close = |a: f64, b: f64| (a - b).abs() <= HB_ORBIT_MATCH * b.abs();
    let orbits: Vec<Option<periodic::OrbitRow>> = rows
        .par_iter()
        .map(|r| {
            let seed = periodic::ExtraSeed::Measured {
                phi0: r.param,
                frequency: r.frequency,
                amplitude: r.amplitude,
            };
            let orbit = op.orbit(&op.converge_seed(&seed)?);
            let same = close(orbit.frequency, r.frequency) && close(orbit.amplitude, r.amplitude);
            same.then_some(periodic::OrbitRow {
                param: r.param,
                branch: r.branch,
                stable: r.stable,
                stable_folds: r.stable_folds,
                loop_stability: None,
                fold: r.fold,
                on_grid: r.on_grid,
                orbit,
            })
        })
        .collect();
    let (at, mut found): (Vec<usize>, Vec<periodic::OrbitRow>) = orbits
        .into_iter()
        .enumerate()
        .filter_map(|(k, o)| o.map(|o| (k, o)))
        .unzip();
    loop_stability(op, dt, &mut found);
    for (k, o) in at.into_iter().zip(found) {
        rows[k].loop_stability = o.loop_stability;
        rows[k].stable = o.stable;
    }
    rows.iter().filter(|r| r.loop_stability.is_none()).count()
}

/// The `analyze periodic` table: header and rows (the last four columns are the orbit's state
/// at the force's phase zero, from which an ensemble can be started on it).
pub fn periodic_table(
    pcol: &'static str,
    out: &[periodic::OrbitRow],
) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let header = vec![
        pcol,
        "branch",
        "frequency",
        "amplitude",
        "amplitude2",
        "psi2",
        "peak",
        "stable",
        "loop_multiplier_max",
        "loop_decay_rate",
        "stable_folds",
        "residual",
        "fold",
        "floquet_max",
        "x0",
        "v0",
        "x2_0",
        "v2_0",
    ];
    let rows = out
        .iter()
        .map(|r| {
            let o = &r.orbit;
            let fmax = o.floquet.iter().map(|m| m.norm()).fold(0.0, f64::max);
            let coupled = o.amplitude2.is_some();
            let x2 = |v: f64| if coupled { num(v) } else { String::new() };
            vec![
                num(r.param),
                r.branch.to_string(),
                num(o.frequency),
                num(o.amplitude),
                opt(o.amplitude2),
                opt(o.psi2),
                num(o.peak),
                r.stable.to_string(),
                opt(r.loop_stability.map(|l| l.0)),
                opt(r.loop_stability.map(|l| l.1)),
                r.stable_folds.to_string(),
                num(o.residual),
                r.fold.to_string(),
                num(fmax),
                num(o.y0[0]),
                num(o.y0[1]),
                x2(o.y0[2]),
                x2(o.y0[3]),
            ]
        })
        .collect();
    (header, rows)
}

/// `analyze multiple-scales`.
fn multiple_scales_cmd(a: &MsArgs) -> Result<()> {
    alpha_one(&a.params, "analyze multiple-scales")?;
    let (f0, q_inv, beta) = params(&a.params, Model::SelfSustained)?;
    let bt = 0.75 * beta;
    let traj = a.a_init.is_some() || a.freq_init.is_some();
    if !traj {
        reject_given(
            &[
                ("--tau-i", &a.tau_i),
                ("--tau-end", &a.tau_end),
                ("--points", &a.points),
            ],
            "only trajectories (--a-init with --freq-init) use it",
        )?;
        let grid = phi0_range(&a.phi0, "0.01pi:0.99pi:99")?;
        let rows: Vec<Vec<String>> = grid
            .iter()
            .map(|&phi0| {
                let sf = multiple_scales::SlowFlow {
                    phi0,
                    f0,
                    q_inv,
                    beta_tilde: bt,
                };
                let (w, amp) = sf.stationary();
                vec![num(phi0), num(w), num(amp)]
            })
            .collect();
        return write_table(
            a.output.as_deref(),
            &["phi0", "frequency", "amplitude"],
            &rows,
        );
    }
    let (Some(ai), Some(fi)) = (&a.a_init, &a.freq_init) else {
        let (flag, v) = if a.a_init.is_none() {
            ("--a-init", "(missing)")
        } else {
            ("--freq-init", "(missing)")
        };
        return Err(Error::invalid(
            flag,
            v,
            "trajectories need both --a-init and --freq-init",
        ));
    };
    let phi0s = phi0_range(&a.phi0, &format!("{}", 5.0 * PI / 6.0))?;
    if phi0s.len() != 1 {
        return Err(Error::invalid(
            "--phi0",
            a.phi0.as_deref().unwrap_or(""),
            "trajectories take a single φ0",
        ));
    }
    let a_inits = grid_range("--a-init", ai)?;
    for &v in &a_inits {
        if !(v > 0.0 && v <= 1e6) {
            return Err(Error::invalid(
                "--a-init",
                v,
                "must be in (0, 1e6] (the engine's divergence bound)",
            ));
        }
    }
    let f_inits = grid_range("--freq-init", fi)?;
    let tau_i = positive("--tau-i", scalar("--tau-i", &a.tau_i, 1.0)?)?;
    let tau_end = scalar("--tau-end", &a.tau_end, 200.0)?;
    if tau_end <= tau_i {
        return Err(Error::invalid(
            "--tau-end",
            tau_end,
            format!("must exceed --tau-i ({tau_i})"),
        ));
    }
    let points = scalar("--points", &a.points, 400.0)?;
    if !((2.0..=1e6).contains(&points) && points.fract() == 0.0) {
        return Err(Error::invalid(
            "--points",
            points,
            "must be a whole number in [2, 1000000]",
        ));
    }
    let n = points as usize;
    let taus: Vec<f64> = (0..n)
        .map(|k| tau_i * (tau_end / tau_i).powf(k as f64 / (n - 1) as f64))
        .collect();
    let sf = multiple_scales::SlowFlow {
        phi0: phi0s[0],
        f0,
        q_inv,
        beta_tilde: bt,
    };
    let mut rows = Vec::new();
    let mut id = 0;
    for &a0 in &a_inits {
        for &w0 in &f_inits {
            for p in sf.trajectory(tau_i, a0, w0, &taus) {
                rows.push(vec![
                    num(p.tau),
                    num(p.frequency),
                    num(p.amplitude),
                    id.to_string(),
                ]);
            }
            id += 1;
        }
    }
    write_table(
        a.output.as_deref(),
        &["tau", "frequency", "amplitude", "trajectory"],
        &rows,
    )
}

/// `analyze backbone`.
fn backbone_cmd(a: &BackboneArgs) -> Result<()> {
    alpha_one(&a.params, "analyze backbone")?;
    if let Some(path) = &a.fit {
        reject_given(
            &[
                ("--omega", &a.omega),
                ("--f0", &a.params.f0),
                ("--q-inv", &a.params.q_inv),
            ],
            "--fit reads the points from the file; leave it out",
        )?;
        let fc = a.freq_col.clone().unwrap_or_else(|| "frequency".into());
        let ac = a.amp_col.clone().unwrap_or_else(|| "amplitude".into());
        let (w, amp) = read_columns(path, &fc, &ac)?;
        let r = backbone::fit(&w, &amp).map_err(|m| Error::invalid("--fit", path.display(), m))?;
        let rows = vec![vec![
            num(r.a1),
            num(r.a1_err),
            num(r.omega1),
            num(r.omega1_err),
            num(r.rms),
            w.len().to_string(),
        ]];
        return write_table(
            a.output.as_deref(),
            &["a1", "a1_err", "omega1", "omega1_err", "rms", "n"],
            &rows,
        );
    }
    let (f0, q_inv, beta) = params(&a.params, Model::SelfSustained)?;
    let bt = 0.75 * beta;
    if !(beta > 0.0) {
        let (flag, typed) = match (&a.params.beta, &a.params.beta_tilde) {
            (_, Some(t)) => ("--beta-tilde", t.clone()),
            (Some(t), None) => ("--beta", t.clone()),
            (None, None) => ("--beta", format!("{beta}")),
        };
        return Err(Error::invalid(
            flag,
            typed,
            "must be > 0 (the backbone of a hardening spring)",
        ));
    }
    let s = a.omega.clone().unwrap_or_else(|| "1:3:201".into());
    let grid = grid_range("--omega", &s)?;
    for &w in &grid {
        if w < 1.0 {
            return Err(Error::invalid(
                "--omega",
                w,
                "the backbone exists for Ω ≥ 1",
            ));
        }
    }
    let rows: Vec<Vec<String>> = grid
        .iter()
        .map(|&w| {
            let amp = backbone::amplitude(w, bt).unwrap_or(f64::NAN);
            vec![num(w), num(amp), num(backbone::sin_phi0(w, amp, q_inv, f0))]
        })
        .collect();
    write_table(
        a.output.as_deref(),
        &["frequency", "amplitude", "sin_phi0"],
        &rows,
    )
}

/// `analyze decay`.
fn decay_cmd(a: &crate::app::cli::DecayArgs) -> Result<()> {
    use crate::app::rows::input_cells;
    use crate::engine::decay;
    use rayon::prelude::*;
    let s = &a.sweep;
    s.inputs().refuse(
        "analyze decay",
        crate::app::cli::NOT_TAKEN_BY_DECAY,
        "it runs each trajectory in f64 on the CPU, kicks it on its own and writes one table (-o), with no sidecar",
    )?;
    let eps = scalar("--eps", &a.eps, 1e-6)?;
    if !(eps > 0.0 && eps <= 1e-2) {
        return Err(Error::invalid("--eps", eps, "must satisfy 0 < eps ≤ 0.01"));
    }
    let t_decay = positive("--t-decay", scalar("--t-decay", &a.t_decay, 3000.0)?)?;
    let cfg = crate::config::SweepConfig::from_inputs(&s.inputs())?;
    if (cfg.t_end + t_decay) / cfg.dt > (u32::MAX / 2) as f64 {
        return Err(Error::invalid(
            "--t-decay",
            t_decay,
            "(t-end + t-decay)/dt must be below 2147483647 steps",
        ));
    }
    let n = cfg.n_trajectories();
    let out: Vec<(crate::engine::grid::Inputs, decay::Decay)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let inp = crate::engine::grid::inputs_at(&cfg, i);
            (inp, decay::decay_of(&cfg, &inp, eps, t_decay))
        })
        .collect();
    let mut header: Vec<&str> = Input::ALL.iter().map(|i| i.column()).collect();
    header.extend([
        "frequency",
        "amplitude",
        "decay_rate",
        "blocks",
        "d_first",
        "d_last",
    ]);
    let rows: Vec<Vec<String>> = out
        .iter()
        .map(|(inp, d)| {
            let mut r: Vec<String> = input_cells(cfg.model, inp).collect();
            r.extend([
                num(d.frequency),
                num(d.amplitude),
                num(d.rate),
                d.blocks.to_string(),
                num(d.d_first),
                num(d.d_last),
            ]);
            r
        })
        .collect();
    if !s.quiet {
        let rates: Vec<f64> = out
            .iter()
            .map(|o| o.1.rate)
            .filter(|r| r.is_finite())
            .collect();
        let unstable = rates.iter().filter(|&&r| r > 0.0).count();
        crate::note!(
            "duffsweep analyze: {n} trajectories, {} with a measured rate, {unstable} of them \
             growing",
            rates.len()
        );
    }
    write_table(s.output.as_deref(), &header, &rows)
}

/// Most extra seeds one run takes (each costs a shooting, forced ones 200 periods more).
const MAX_SEEDS: usize = 1000;

/// Extra seeds for `periodic` from a CSV of settled states, and how many rows were skipped
/// (not settled, another parameter set, or a parameter outside the grid's span).
fn read_seeds(
    path: &std::path::Path,
    p: &periodic::OrbitParams,
    grid: &[f64],
) -> Result<(Vec<periodic::ExtraSeed>, usize)> {
    let shown = path.display().to_string();
    let bad = |why: String| Error::invalid("--seeds", &shown, why);
    crate::output::meta::check_sidecar("--seeds", path)?;
    let mut r = TableReader::open(path).map_err(bad)?;
    let h = r.headers().clone();
    crate::config::flags::check_header("--seeds", &shown, h.iter())?;
    let col = |n: &str| h.iter().position(|c| c == n);
    let need = |n: &str| col(n).ok_or_else(|| bad(format!("has no '{n}' column")));
    let forced = p.model == periodic::OrbitModel::Forced;
    let (pc, c1, c2) = if forced {
        (need("omega_drive")?, need("x0")?, need("v0")?)
    } else {
        (need("phi0")?, need("frequency")?, need("amplitude")?)
    };
    let x2 = (col("x2_0"), col("v2_0"));
    let status = col("status");
    let kind = col("kind");
    // Rows of other parameter sets are not seeds for this one.
    let fixed: Vec<(usize, f64)> = [
        ("f0", p.f0),
        ("q_inv", p.q_inv),
        ("beta", p.beta),
        ("omega2", p.omega2),
        ("q2_inv", p.q2_inv),
        ("j1", p.j1),
        ("j2", p.j2),
    ]
    .into_iter()
    .filter(|(n, _)| {
        p.model == periodic::OrbitModel::Coupled || !["omega2", "q2_inv", "j1", "j2"].contains(n)
    })
    .filter_map(|(n, v)| col(n).map(|c| (c, v)))
    .collect();
    let (lo, hi) = (grid[0], grid[grid.len() - 1]);
    let (mut out, mut skipped) = (Vec::new(), 0usize);
    for (n, rec) in r.records().enumerate() {
        let rec = rec.map_err(bad)?;
        let num = |c: usize| {
            rec.get(c)
                .unwrap_or("")
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
        };
        // A used cell is a finite number or empty (a row without the value is skipped).
        for c in [pc, c1, c2] {
            let t = rec.get(c).unwrap_or("").trim();
            if !t.is_empty() && num(c).is_none() {
                return Err(bad(format!(
                    "row {}, column {}: '{t}' is not a finite number",
                    n + 1,
                    &h[c]
                )));
            }
        }
        let settled = status.is_none_or(|c| matches!(rec.get(c), Some("ok" | "subharmonic")))
            && kind.is_none_or(|c| rec.get(c) == Some("periodic"));
        let same_set = fixed
            .iter()
            .all(|&(c, v)| num(c).is_none_or(|x| (x - v).abs() <= 1e-12 * v.abs().max(1e-300)));
        let (Some(par), Some(a), Some(b)) = (num(pc), num(c1), num(c2)) else {
            skipped += 1;
            continue;
        };
        if !settled || !same_set || par < lo || par > hi {
            skipped += 1;
            continue;
        }
        out.push(if forced {
            let y2 = (
                x2.0.and_then(num).unwrap_or(0.0),
                x2.1.and_then(num).unwrap_or(0.0),
            );
            periodic::ExtraSeed::Start {
                omega: par,
                y0: [a, b, y2.0, y2.1],
            }
        } else {
            periodic::ExtraSeed::Measured {
                phi0: par,
                frequency: a,
                amplitude: b,
            }
        });
    }
    if out.len() > MAX_SEEDS {
        return Err(bad(format!(
            "gives {} seeds, more than {MAX_SEEDS}; pass `analyze attractors` output (one row per attractor)",
            out.len()
        )));
    }
    Ok((out, skipped))
}

/// Reads two numeric columns of a table (CSV or Parquet): rows with an empty or non-numeric cell
/// are skipped, and where the table has a `status` column (a sweep's), rows whose status is not
/// `ok`.
fn read_columns(path: &std::path::Path, fc: &str, ac: &str) -> Result<(Vec<f64>, Vec<f64>)> {
    let shown = path.display().to_string();
    let bad = |why: String| Error::invalid("--fit", &shown, why);
    let mut r = TableReader::open(path).map_err(bad)?;
    let h = r.headers().clone();
    crate::config::flags::check_header("--fit", &shown, h.iter())?;
    let find = |name: &str, flag: &str| {
        h.iter().position(|c| c == name).ok_or_else(|| {
            Error::invalid(flag, name, format!("no such column in {}", path.display()))
        })
    };
    let (i, j) = (find(fc, "--freq-col")?, find(ac, "--amp-col")?);
    // A sweep's rows: only the settled ones (status ok) are points of a branch.
    let status = h.iter().position(|c| c == "status");
    let (mut w, mut a) = (Vec::new(), Vec::new());
    for rec in r.records() {
        let rec = rec.map_err(bad)?;
        if status.is_some_and(|s| rec.get(s).is_some_and(|v| v != "ok")) {
            continue;
        }
        let (Some(x), Some(y)) = (rec.get(i), rec.get(j)) else {
            continue;
        };
        if let (Ok(x), Ok(y)) = (x.trim().parse::<f64>(), y.trim().parse::<f64>()) {
            if x.is_finite() && y.is_finite() {
                w.push(x);
                a.push(y);
            }
        }
    }
    Ok((w, a))
}

/// `analyze gap`.
fn gap_cmd(a: &GapArgs) -> Result<()> {
    let omega2 = positive("--omega2", required("--omega2", &a.omega2)?)?;
    let s = required("--sin-phi0-uncoupled", &a.sin_phi0_uncoupled)?;
    if !(s > 0.0 && s < 1.0) {
        return Err(Error::invalid(
            "--sin-phi0-uncoupled",
            s,
            "must lie in (0, 1)",
        ));
    }
    if a.gap_width.is_some() {
        reject_given(
            &[
                ("--nu", &a.nu),
                ("--q2-inv", &a.q2_inv),
                ("--omega", &a.omega),
            ],
            "the estimate from --gap-width does not use it",
        )?;
        let width = positive("--gap-width", required("--gap-width", &a.gap_width)?)?;
        let nonneg = |flag: &str, v: &Option<String>| -> Result<f64> {
            let x = scalar(flag, v, 0.0)?;
            if x < 0.0 {
                return Err(Error::invalid(flag, x, "must be ≥ 0"));
            }
            Ok(x)
        };
        let (nu, err) = gap::nu_estimate(
            omega2,
            width,
            s,
            nonneg("--omega2-err", &a.omega2_err)?,
            nonneg("--gap-width-err", &a.gap_width_err)?,
            nonneg("--sin-phi0-err", &a.sin_phi0_err)?,
        );
        return write_table(
            a.output.as_deref(),
            &["nu", "nu_err"],
            &[vec![num(nu), num(err)]],
        );
    }
    reject_given(
        &[
            ("--omega2-err", &a.omega2_err),
            ("--gap-width-err", &a.gap_width_err),
            ("--sin-phi0-err", &a.sin_phi0_err),
        ],
        "only the estimate (--gap-width) uses it",
    )?;
    let nu = required("--nu", &a.nu)?;
    let q2_inv = scalar("--q2-inv", &a.q2_inv, 0.0)?;
    if q2_inv < 0.0 {
        return Err(Error::invalid("--q2-inv", q2_inv, "must be ≥ 0"));
    }
    if a.intervals {
        let rows: Vec<Vec<String>> = gap::gap_interval(omega2, q2_inv, s, nu)
            .into_iter()
            .map(|(lo, hi)| vec![num(lo), num(hi)])
            .collect();
        return write_table(a.output.as_deref(), &["gap_lo", "gap_hi"], &rows);
    }
    let default = format!("{}:{}:2000", 0.95 * omega2, 1.05 * omega2);
    let grid = grid_range("--omega", a.omega.as_deref().unwrap_or(&default))?;
    for &w in &grid {
        positive("--omega", w)?;
    }
    // Ω = ω2 with Q2⁻¹ = 0 makes sin φ0 infinite (deep in the gap): such points are left out.
    let rows: Vec<Vec<String>> = grid
        .iter()
        .map(|&w| (w, gap::sin_phi0(w, omega2, q2_inv, s, nu)))
        .filter(|(_, sp)| sp.is_finite())
        .map(|(w, sp)| vec![num(w), num(sp), (sp > 1.0).to_string()])
        .collect();
    if rows.len() < grid.len() {
        crate::note!(
            "duffsweep analyze gap: {} of {} frequencies left out: sin φ0 is not finite there \
             (Ω = ω2 with Q2⁻¹ = 0, or values beyond a double's range)",
            grid.len() - rows.len(),
            grid.len()
        );
    }
    write_table(
        a.output.as_deref(),
        &["frequency", "sin_phi0", "in_gap"],
        &rows,
    )
}
