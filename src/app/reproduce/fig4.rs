//! Fig. 4: the self-sustained Duffing mode coupled to a linear mode (β = 0.005, f0 = 1, ω2 = 1.3,
//! Q1⁻¹ = 0.03, J1 = 1e-4, J2 = 1), for the printed ω2⁻¹Q2⁻¹ = 0.003 and for the reading
//! ω2Q2⁻¹ = 0.003 that reproduces the text (README). Lines: eqs. (algebres), stable solid,
//! unstable dotted (from the closed loop's multipliers of the exact orbit each point converges
//! to, as `analyze hb` has them); open dots: the ensemble from three kinds of initial
//! condition — x1 small, x1 large, and x2 excited near its plateau amplitude — on the paper's
//! φ0 grid plus refined grids in the three-solution windows. Each dot is matched to the nearest
//! exact periodic orbit (`analyze periodic`) at its φ0, which says which state it reached and
//! whether that state's orbit is stable under the loop.

use super::fig2::branches_xy;
use super::{csv, rel, Check, Dot, Ensemble, Opts};
use crate::analysis::hb::{self, PhaseParams};
use crate::analysis::periodic::{self, OrbitModel, OrbitParams, OrbitRow};
use crate::app::analyze::{hb_loop_stability, hb_table, loop_stability, periodic_table};
use crate::error::Result;
use crate::models::{Input, Model};
use crate::output::plot::{render, Figure, Legend, Panel, Series, Style};
use crate::output::table::num;
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Initial conditions: (label, x0, x2_0); the last kind starts on each exact orbit at its φ0
/// (x, v, x2, v2 of `analyze periodic` at the force's phase zero).
const ICS: [(&str, f64, f64); 4] = [
    ("x1 small (x0 = 0.5)", 0.5, 0.0),
    ("x1 large (x0 = 15)", 15.0, 0.0),
    ("x2 excited (x0 = 13.5, x2_0 = 1500)", 13.5, 1500.0),
    ("started on each exact orbit", f64::NAN, f64::NAN),
];
const IC_COLORS: [(u8, u8, u8); 4] = [(30, 90, 200), (20, 140, 60), (210, 40, 40), (230, 130, 0)];

struct Reading {
    tag: &'static str,
    name: &'static str,
    q2_inv: f64,
}

pub fn run(o: &Opts, ens: &mut Ensemble) -> Result<Vec<Check>> {
    let mut checks = Vec::new();
    for r in [
        Reading {
            tag: "fig4",
            name: "as printed: ω2⁻¹Q2⁻¹ = 0.003 (Q2⁻¹ = 0.0039)",
            q2_inv: 0.003 * 1.3,
        },
        Reading {
            tag: "fig4-omega2q2",
            name: "reading ω2Q2⁻¹ = 0.003 (Q2⁻¹ = 0.0023077)",
            q2_inv: 0.003 / 1.3,
        },
    ] {
        checks.extend(one(o, ens, &r)?);
    }
    Ok(checks)
}

fn grid(o: &Opts) -> (Vec<f64>, Vec<f64>) {
    let main: Vec<f64> = if o.quick {
        (1..=9).map(|k| k as f64 * 0.1 * PI).collect()
    } else {
        (1..=99).map(|k| k as f64 * 0.01 * PI).collect()
    };
    let refined: Vec<f64> = if o.quick {
        vec![0.65, 0.8, 1.0, 2.2, 2.4, 2.55, 3.03, 3.06]
    } else {
        let mut v = Vec::new();
        for (a, b, n) in [(0.60, 1.15, 23), (2.10, 2.60, 21), (3.00, 3.10, 21)] {
            for k in 0..n {
                v.push(a + (b - a) * k as f64 / (n - 1) as f64);
            }
        }
        v
    };
    let mut all: Vec<f64> = main.iter().chain(&refined).copied().collect();
    all.sort_by(|a, b| a.total_cmp(b));
    all.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    (main, all)
}

/// The exact orbit nearest to a dot at its φ0: (relative distance, row).
fn nearest<'a>(per: &'a [OrbitRow], d: &Dot) -> Option<(f64, &'a OrbitRow)> {
    let phi0 = d.get(Input::Phi0);
    per.iter()
        .filter(|r| r.on_grid && r.param == phi0)
        .map(|r| {
            (
                rel(d.obs.frequency, r.orbit.frequency)
                    .max(rel(d.obs.amplitude, r.orbit.amplitude)),
                r,
            )
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

fn one(o: &Opts, ens: &mut Ensemble, rd: &Reading) -> Result<Vec<Check>> {
    let (main, all) = grid(o);
    let c = curves(o, rd, &all)?;
    let dots = run_ensembles(ens, rd, &c.per, &all)?;
    let cl = classify(o, rd.tag, &c.per, &dots)?;
    let (checks, w) = checks(rd.tag, &all, &c, &dots, &cl);
    draw(o, rd, &main, &all, &c, &dots, &w)?;
    Ok(checks)
}

/// Harmonic balance and the exact periodic orbits of one reading over the φ0 grid, each
/// written as a CSV.
struct Curves {
    hbr: Vec<hb::HbRow>,
    per: Vec<OrbitRow>,
}

fn curves(o: &Opts, rd: &Reading, all: &[f64]) -> Result<Curves> {
    let tag: &'static str = rd.tag;
    let hp = PhaseParams {
        f0: 1.0,
        q_inv: 0.03,
        beta_tilde: 0.75 * 0.005,
        omega2: 1.3,
        q2_inv: rd.q2_inv,
        j1: 1e-4,
        j2: 1.0,
    };
    // Quick: a coarser arclength step, since every point is judged by the closed loop.
    let mut hbr = hb::phase_curves(&hp, all, if o.quick { 0.05 } else { 0.01 });
    let op = OrbitParams {
        model: OrbitModel::Coupled,
        f0: 1.0,
        alpha: 1.0,
        multiple: 1,
        q_inv: 0.03,
        beta: 0.005,
        omega2: 1.3,
        q2_inv: rd.q2_inv,
        j1: 1e-4,
        j2: 1.0,
        steps: if o.quick { 1024 } else { 4096 },
    };
    let dt = Model::Coupled.default_times().0;
    hb_loop_stability(&op, dt, &mut hbr);
    let (h, rows) = hb_table("phi0", &hbr);
    csv(&o.out, &format!("{tag}-hb.csv"), &h, &rows)?;
    let mut per = periodic::curves(&op, all, 0.05);
    loop_stability(&op, dt, &mut per);
    let (h, rows) = periodic_table("phi0", &per);
    csv(&o.out, &format!("{tag}-periodic.csv"), &h, &rows)?;

    Ok(Curves { hbr, per })
}

/// The ensembles: each initial condition of `ICS` over the φ0 grid, and (the NaN row) one run
/// started on every exact orbit. Each dot carries its initial condition's index.
fn run_ensembles(
    ens: &mut Ensemble,
    rd: &Reading,
    per: &[OrbitRow],
    all: &[f64],
) -> Result<Vec<(usize, Dot)>> {
    let q2 = vec![rd.q2_inv];
    let mut dots: Vec<(usize, Dot)> = Vec::new();
    for (k, &(_, x0, x20)) in ICS.iter().enumerate() {
        if x0.is_nan() {
            for r in per.iter().filter(|r| r.on_grid) {
                let y = r.orbit.y0;
                let d = ens.run_on_orbit(
                    Model::Coupled,
                    &[
                        (Input::Phi0, vec![r.param]),
                        (Input::Q2Inv, q2.clone()),
                        (Input::X0, vec![y[0]]),
                        (Input::V0, vec![y[1]]),
                        (Input::X2_0, vec![y[2]]),
                        (Input::V2_0, vec![y[3]]),
                    ],
                    r.orbit.frequency,
                )?;
                dots.extend(d.into_iter().map(|d| (k, d)));
            }
            continue;
        }
        let d = ens.run(
            Model::Coupled,
            &[
                (Input::Phi0, all.to_vec()),
                (Input::Q2Inv, q2.clone()),
                (Input::X0, vec![x0]),
                (Input::X2_0, vec![x20]),
            ],
        )?;
        dots.extend(d.into_iter().map(|d| (k, d)));
    }
    Ok(dots)
}

/// Which exact orbit each settled dot reached (the rows of `TAG-numerics.csv`, written here).
struct Classified {
    n_ok: usize,
    on_unstable: Vec<f64>,
    /// Settled dots on an orbit whose instability a run of t-end cannot resolve.
    on_weak: Vec<f64>,
    far: Vec<f64>,
    /// φ0 (bits) → the distinct branches reached there, with the initial condition that first
    /// reached each.
    reached: BTreeMap<u64, Vec<(usize, usize)>>,
}

fn classify(o: &Opts, tag: &str, per: &[OrbitRow], dots: &[(usize, Dot)]) -> Result<Classified> {
    // Which state each settled dot reached.
    let mut rows = Vec::new();
    let mut on_unstable: Vec<f64> = Vec::new();
    let mut on_weak: Vec<f64> = Vec::new();
    let mut far: Vec<f64> = Vec::new();
    let mut n_ok = 0;
    // An unstable orbit with λ·t-end below ln(1e-3 / 1e-7) cannot be told from a stable one by a
    // run of t-end that starts within f32 rounding of it: a dot still on it is no contradiction.
    let t_end = Model::Coupled.default_times().1;
    let resolved = |r: &OrbitRow| r.loop_stability.is_none_or(|l| l.1 * t_end > (1e4f64).ln());
    // φ0 → set of distinct reached branches (by branch id of the matched orbit).
    let mut reached: BTreeMap<u64, Vec<(usize, usize)>> = BTreeMap::new();
    for (k, d) in dots {
        let m = nearest(per, d);
        let (dev, branch, stable, pw, weak) = match m {
            Some((dev, r)) => (
                dev,
                r.branch as i64,
                r.stable,
                r.orbit.frequency,
                !resolved(r),
            ),
            None => (f64::NAN, -1, false, f64::NAN, false),
        };
        let phi0 = d.get(Input::Phi0);
        if d.ok() {
            n_ok += 1;
            if dev < 1e-3 {
                if !stable && weak {
                    on_weak.push(phi0);
                } else if !stable {
                    on_unstable.push(phi0);
                }
                let e = reached.entry(phi0.to_bits()).or_default();
                if !e.iter().any(|&(b, _)| b as i64 == branch) {
                    e.push((branch as usize, *k));
                }
            } else {
                far.push(phi0);
            }
        }
        rows.push(vec![
            num(phi0),
            ICS[*k].0.to_string(),
            num(d.get(Input::X0)),
            num(d.get(Input::X2_0)),
            num(d.get(Input::V0)),
            num(d.get(Input::V2_0)),
            num(d.obs.frequency),
            num(d.obs.amplitude),
            num(d.obs.amplitude2),
            num(d.obs.phase_lag),
            d.obs.status.as_str().to_string(),
            branch.to_string(),
            stable.to_string(),
            num(pw),
            num(dev),
        ]);
    }
    csv(
        &o.out,
        &format!("{tag}-numerics.csv"),
        &[
            "phi0",
            "initial_condition",
            "x0",
            "x2_0",
            "v0",
            "v2_0",
            "frequency",
            "amplitude",
            "amplitude2",
            "phase_lag",
            "status",
            "periodic_branch",
            "periodic_stable",
            "periodic_frequency",
            "dev_periodic",
        ],
        &rows,
    )?;

    Ok(Classified {
        n_ok,
        on_unstable,
        on_weak,
        far,
        reached,
    })
}

/// The windows the figure's legend names: where the exact orbits have three solutions, and where
/// the ensemble reached two distinct states.
struct Windows {
    three: Vec<f64>,
    seen_two: Vec<f64>,
}

/// One reading's checks against the exact orbits, HB's folds and the paper's plateau.
fn checks(
    tag: &'static str,
    all: &[f64],
    c: &Curves,
    dots: &[(usize, Dot)],
    cl: &Classified,
) -> (Vec<Check>, Windows) {
    let (hbr, per) = (&c.hbr, &c.per);
    let Classified {
        n_ok,
        ref on_unstable,
        ref on_weak,
        ref far,
        ref reached,
    } = *cl;
    // Windows where the exact orbits have three solutions (from the folds), and where the
    // numerics reached two distinct states.
    let mut folds: Vec<f64> = per.iter().filter(|r| r.fold).map(|r| r.param).collect();
    folds.sort_by(|a, b| a.total_cmp(b));
    folds.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let mut hb_folds: Vec<f64> = hbr.iter().filter(|r| r.fold).map(|r| r.param).collect();
    hb_folds.sort_by(|a, b| a.total_cmp(b));
    hb_folds.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let count_at = |phi0: f64| per.iter().filter(|r| r.on_grid && r.param == phi0).count();
    let stable_at = |phi0: f64| {
        per.iter()
            .filter(|r| r.on_grid && r.param == phi0 && r.stable)
            .count()
    };
    let bistable: Vec<f64> = all.iter().copied().filter(|&p| stable_at(p) >= 2).collect();
    let both: Vec<f64> = bistable
        .iter()
        .copied()
        .filter(|p| reached.get(&p.to_bits()).is_some_and(|v| v.len() >= 2))
        .collect();
    let seen_two: Vec<f64> = reached
        .iter()
        .filter(|(_, v)| v.len() >= 2)
        .map(|(b, _)| f64::from_bits(*b))
        .collect();
    let fmt_list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let three: Vec<f64> = all.iter().copied().filter(|&p| count_at(p) >= 3).collect();
    // Started on a loop-stable orbit (in `per` order) and ended elsewhere.
    let started: Vec<&Dot> = dots
        .iter()
        .filter(|(k, _)| *k == 3)
        .map(|(_, d)| d)
        .collect();
    let mut left: Vec<f64> = Vec::new();
    for (r, d) in per.iter().filter(|r| r.on_grid).zip(&started) {
        let stayed = d.ok()
            && rel(d.obs.frequency, r.orbit.frequency).max(rel(d.obs.amplitude, r.orbit.amplitude))
                < 1e-3;
        if r.stable && !stayed && !left.contains(&r.param) {
            left.push(r.param);
        }
    }
    let mut checks = vec![
        Check::new(
            tag,
            "ensemble dots with status ok",
            format!("{n_ok}/{}", dots.len()),
            "all (or nearly; none may lie on an unstable branch)",
            n_ok * 10 >= dots.len() * 9,
        ),
        Check::new(
            tag,
            "settled dots on an orbit unstable under the loop, λ·t-end > ln 1e4 (phi0 values)",
            if on_unstable.is_empty() {
                "none".into()
            } else {
                fmt_list(on_unstable)
            },
            "none",
            on_unstable.is_empty(),
        ),
        Check::info(
            tag,
            "settled dots on a weakly unstable orbit, λ·t-end ≤ ln 1e4 (phi0 values)",
            if on_weak.is_empty() {
                "none".into()
            } else {
                fmt_list(on_weak)
            },
            "any: a run of t-end started within f32 rounding of it need not leave it",
        ),
        Check::new(
            tag,
            "settled dots farther than 1e-3 from every exact orbit (phi0 values)",
            if far.is_empty() { "none".into() } else { fmt_list(far) },
            "none",
            far.is_empty(),
        ),
        Check::info(
            tag,
            "folds in phi0: exact periodic orbits | harmonic balance",
            format!("{} | {}", fmt_list(&folds), fmt_list(&hb_folds)),
            "paper: three solutions on 0.6-2.6 and 2.7-3",
        ),
        Check::info(
            tag,
            "phi0 windows with three exact orbits (on the grid)",
            ranges(all, &three),
            "paper: 0.6 <~ phi0 <~ 2.6 and 2.7 <~ phi0 <~ 3",
        ),
        Check::new(
            tag,
            "phi0 where the numerics reached two distinct states but fewer than three exact orbits exist",
            {
                let bad: Vec<f64> = seen_two.iter().copied().filter(|&p| count_at(p) < 3).collect();
                if bad.is_empty() { "none".into() } else { fmt_list(&bad) }
            },
            "none (coexistence only inside the three-solution windows)",
            seen_two.iter().all(|&p| count_at(p) >= 3),
        ),
        Check::info(
            tag,
            "phi0 with two loop-stable orbits where the numerics reached both",
            format!("{}/{}: {}", both.len(), bistable.len(), ranges(all, &both)),
            "all, if both basins hold some of the five initial conditions",
        ),
        Check::new(
            tag,
            "loop-stable orbits that the closed loop leaves when started on them (phi0)",
            if left.is_empty() { "none".into() } else { ranges(all, &left) },
            "none (started on the orbit: Ω̂(0) = Ω, force phase 0)",
            left.is_empty(),
        ),
        Check::info(
            tag,
            "phi0 windows where the numerics reached two distinct states",
            ranges(all, &seen_two),
            "inside the windows with three exact orbits",
        ),
    ];
    // The plateau: the lowest-frequency settled state at each φ0, where Ω stays within 1e-2 of ω2.
    let mut low: BTreeMap<u64, f64> = BTreeMap::new();
    for (_, d) in dots.iter().filter(|(_, d)| d.ok()) {
        let e = low
            .entry(d.get(Input::Phi0).to_bits())
            .or_insert(f64::INFINITY);
        *e = e.min(d.obs.frequency);
    }
    let plateau: Vec<f64> = low
        .iter()
        .filter(|(_, w)| (**w - 1.3).abs() < 1e-2)
        .map(|(b, _)| f64::from_bits(*b))
        .collect();
    checks.push(Check::info(
        tag,
        "phi0 where a settled state has |Omega - omega2| < 1e-2 (the plateau)",
        ranges(all, &plateau),
        "paper: 0.6 <~ phi0 <~ 2.6",
    ));
    // Which initial conditions reached which state, in the windows (the figure's legend says it).
    let mut who = Vec::new();
    for (b, v) in reached.iter().filter(|(_, v)| v.len() >= 2) {
        let p = f64::from_bits(*b);
        let desc: Vec<String> = v
            .iter()
            .map(|&(br, k)| format!("branch {br} from {}", ICS[k].0))
            .collect();
        who.push(format!("{p:.3}: {}", desc.join("; ")));
    }
    if let Some(first) = who.first() {
        checks.push(Check::info(
            tag,
            "example: states reached where two coexist",
            first.clone(),
            "both stable states, from different initial conditions",
        ));
    }

    (checks, Windows { three, seen_two })
}

/// Contiguous runs of `v` on the grid `all`, as "[a, b] [c, d]".
fn ranges(all: &[f64], v: &[f64]) -> String {
    let mut out = Vec::new();
    let mut i = 0;
    while i < all.len() {
        if v.contains(&all[i]) {
            let s = all[i];
            let mut e = s;
            while i + 1 < all.len() && v.contains(&all[i + 1]) {
                i += 1;
                e = all[i];
            }
            out.push(format!("[{s:.3}, {e:.3}]"));
        }
        i += 1;
    }
    out.join(" ")
}

/// The six panels: (a)–(c) as in the paper, (d)–(f) close-ups.
fn draw(
    o: &Opts,
    rd: &Reading,
    main: &[f64],
    all: &[f64],
    c: &Curves,
    dots: &[(usize, Dot)],
    w: &Windows,
) -> Result<()> {
    let tag: &'static str = rd.tag;
    let (hbr, per) = (&c.hbr, &c.per);
    let Windows { three, seen_two } = w;
    // The figure: (a)–(c) as in the paper, (d)–(f) close-ups.
    let hb_br = branches_xy(hbr, |r| {
        (r.param, r.frequency, r.amplitude, r.branch, r.stable)
    });
    let per_br = branches_xy(per, |r| {
        (
            r.param,
            r.orbit.frequency,
            r.orbit.amplitude,
            r.branch,
            r.stable,
        )
    });
    let in_main = |p: f64| main.iter().any(|m| (m - p).abs() < 1e-12);
    let panel = |title: &str,
                 xl: &str,
                 yl: &str,
                 pick: &dyn Fn(f64, f64, f64) -> (f64, f64),
                 xr: Option<(f64, f64)>,
                 yr: Option<(f64, f64)>,
                 refined: bool,
                 legend: Option<Legend>| {
        let mut p = Panel {
            legend,
            title: title.into(),
            x_label: xl.into(),
            y_label: yl.into(),
            x_range: xr,
            y_range: yr,
            ..Default::default()
        };
        for (st, b) in &hb_br {
            p.series.push(Series::new(
                Some(if *st {
                    "eqs. (algebres), stable"
                } else {
                    "eqs. (algebres), unstable"
                }),
                if *st { Style::Solid } else { Style::Dotted },
                (0, 0, 0),
                b.iter().map(|&(x, w, a)| pick(x, w, a)).collect(),
            ));
        }
        if refined {
            for (st, b) in &per_br {
                let mut s = Series::new(
                    Some("exact periodic orbits"),
                    if *st { Style::Solid } else { Style::Dotted },
                    (150, 150, 150),
                    b.iter().map(|&(x, w, a)| pick(x, w, a)).collect(),
                );
                s.width = 1;
                p.series.push(s);
            }
        }
        for (k, (label, _, _)) in ICS.iter().enumerate() {
            p.series.push(Series::new(
                Some(label),
                Style::Open(if k == 3 {
                    7
                } else if k == 2 {
                    5
                } else {
                    3
                }),
                IC_COLORS[k],
                dots.iter()
                    .filter(|(kk, d)| {
                        *kk == k && d.ok() && (refined || in_main(d.get(Input::Phi0)))
                    })
                    .map(|(_, d)| pick(d.get(Input::Phi0), d.obs.frequency, d.obs.amplitude))
                    .collect(),
            ));
        }
        p
    };
    let mut first = panel(
        "(a) frequency",
        "φ0",
        "Ω",
        &|x, w, _| (x, w),
        Some((0.0, PI)),
        Some((0.6, 1.8)),
        false,
        Some(Legend::LowerMiddle),
    );
    first.notes = vec![
        format!("three exact orbits: {}", ranges(all, three)),
        format!("two states reached: {}", ranges(all, seen_two)),
        "paper: 0.6 ≲ φ0 ≲ 2.6 and 2.7 ≲ φ0 ≲ 3".to_string(),
    ];
    let panels = vec![
        first,
        panel(
            "(b) amplitude",
            "φ0",
            "A1",
            &|x, _, a| (x, a),
            Some((0.0, PI)),
            Some((0.0, 24.0)),
            false,
            None,
        ),
        panel(
            "(c) resonance curve",
            "Ω",
            "A1",
            &|_, w, a| (w, a),
            Some((0.6, 1.8)),
            Some((0.0, 24.0)),
            false,
            None,
        ),
        panel(
            "(d) close-up: plateau and island, Ω near ω2",
            "φ0",
            "Ω",
            &|x, w, _| (x, w),
            Some((0.5, 2.7)),
            Some((1.285, 1.335)),
            true,
            None,
        ),
        panel(
            "(e) close-up: the up-down peak",
            "φ0",
            "Ω",
            &|x, w, _| (x, w),
            Some((2.98, 3.11)),
            Some((1.26, 1.34)),
            true,
            Some(Legend::LowerLeft),
        ),
        panel(
            "(f) close-up: the gap in the resonance curve",
            "Ω",
            "A1",
            &|_, w, a| (w, a),
            Some((1.285, 1.335)),
            Some((12.5, 15.0)),
            true,
            None,
        ),
    ];
    let fig = Figure {
        title: format!("Fig. 4 — internal resonance, {}   [duffsweep reproduce fig4]", rd.name),
        params: format!(
            "β = 0.005, f0 = 1, ω2 = 1.3, Q1⁻¹ = 0.03, Q2⁻¹ = {:.7}, J1 = 1e-4, J2 = 1; ensemble RK4 dt = 0.01, t = 6000; close-ups with refined φ0 and the exact orbits (grey){}",
            rd.q2_inv,
            if o.quick { "; quick resolution" } else { "" }
        ),
        panels,
        cols: 3,
        panel_size: (640, 560),
    };
    render(&fig, &o.out.join(tag))?;
    Ok(())
}
