//! Fig. 2 (Q⁻¹ = 0.1, β̃ = 0.1, f0 = 1): Ω and A against φ0 and the resonance curve A(Ω).
//! Solid: harmonic balance (algeb); dotted: multiple-scales stationary points (sfinss); red:
//! the exact phase-controlled periodic orbits; open dots: the ensemble (self-sustained model,
//! the `sweep` defaults but t-end 12000, x0 = 1) at φ0 = 0.01π … 0.99π.

use super::{csv, rel, sci, Check, Dot, Ensemble, Opts};
use crate::analysis::hb::{self, PhaseParams};
use crate::analysis::multiple_scales::SlowFlow;
use crate::analysis::periodic::{self, OrbitModel, OrbitParams};
use crate::app::analyze::{hb_loop_stability, hb_table, loop_stability, periodic_table};
use crate::error::Result;
use crate::models::{Input, Model};
use crate::output::plot::{render, Figure, Legend, Panel, Series, Style};
use crate::output::table::num;
use std::f64::consts::PI;

const BLACK: (u8, u8, u8) = (0, 0, 0);
const BLUE: (u8, u8, u8) = (30, 90, 200);
const RED: (u8, u8, u8) = (210, 40, 40);
const GREEN: (u8, u8, u8) = (20, 140, 60);

/// Fig. 2's parameters: f0, Q⁻¹, β̃.
const F0: f64 = 1.0;
const Q_INV: f64 = 0.1;
const BETA_TILDE: f64 = 0.1;
/// The dots' t-end: the `sweep` default, 10000, leaves φ0 = 0.01π (relaxation time ~1,200)
/// 5.8e-5 from its orbit, where f32's `settle_estimate`, good to a factor 2–3 there, can call it
/// `unsettled` (it does: 1.1e-4); at 12000 its estimate is 1.2e-5.
const T_END: f64 = 12000.0;

/// Fig. 2 in named steps: the theory's curves, the ensemble, their comparison, the checks, the
/// figure.
pub fn run(o: &Opts, ens: &mut Ensemble) -> Result<Vec<Check>> {
    let grid: Vec<f64> = if o.quick {
        (1..=19).map(|k| k as f64 * 0.05 * PI).collect()
    } else {
        (1..=99).map(|k| k as f64 * 0.01 * PI).collect()
    };
    let c = curves(o, &grid)?;
    let dots = ens.run_to(
        Model::SelfSustained,
        &[(Input::Phi0, grid.clone()), (Input::X0, vec![1.0])],
        T_END,
    )?;
    let m = compare(o, &c, &dots)?;
    let checks = checks(&m, dots.len());
    draw(o, &grid, &c, &dots)?;
    Ok(checks)
}

/// The theory's curves over the φ0 grid: harmonic balance, multiple scales (a finer grid) and the
/// exact periodic orbits, each written as a CSV.
struct Curves {
    hbr: Vec<hb::HbRow>,
    ms: Vec<(f64, f64, f64)>,
    per: Vec<periodic::OrbitRow>,
}

fn curves(o: &Opts, grid: &[f64]) -> Result<Curves> {
    let (f0, q_inv, bt) = (F0, Q_INV, BETA_TILDE);
    let hp = PhaseParams::self_sustained(f0, q_inv, bt);
    let mut hbr = hb::phase_curves(&hp, grid, 0.01);
    let ms_grid: Vec<f64> = (1..=199).map(|k| k as f64 * 0.005 * PI).collect();
    let ms: Vec<(f64, f64, f64)> = ms_grid
        .iter()
        .map(|&phi0| {
            let (w, a) = SlowFlow {
                phi0,
                f0,
                q_inv,
                beta_tilde: bt,
            }
            .stationary();
            (phi0, w, a)
        })
        .collect();
    let rows: Vec<Vec<String>> = ms
        .iter()
        .map(|&(p, w, a)| vec![num(p), num(w), num(a)])
        .collect();
    csv(
        &o.out,
        "fig2-multiple-scales.csv",
        &["phi0", "frequency", "amplitude"],
        &rows,
    )?;

    let op = OrbitParams {
        model: OrbitModel::SelfSustained,
        f0,
        alpha: 1.0,
        multiple: 1,
        q_inv,
        beta: bt * 4.0 / 3.0,
        omega2: 1.3,
        q2_inv: 0.0039,
        j1: 0.0,
        j2: 0.0,
        steps: if o.quick { 1024 } else { 4096 },
    };
    let dt = Model::SelfSustained.default_times().0;
    hb_loop_stability(&op, dt, &mut hbr);
    let (h, rows) = hb_table("phi0", &hbr);
    csv(&o.out, "fig2-hb.csv", &h, &rows)?;
    let mut per = periodic::curves(&op, grid, 0.05);
    loop_stability(&op, dt, &mut per);
    let (h, rows) = periodic_table("phi0", &per);
    csv(&o.out, "fig2-periodic.csv", &h, &rows)?;

    Ok(Curves { hbr, ms, per })
}

/// What the dots show against the curves (the rows of fig2-numerics.csv, written here).
struct Comparison {
    worst_lag: f64,
    worst_per: f64,
    n_ok: usize,
    on_unstable: usize,
    /// (φ0, relative HB deviation in Ω, in A) per dot.
    hb_dev: Vec<(f64, f64, f64)>,
}

fn compare(o: &Opts, c: &Curves, dots: &[Dot]) -> Result<Comparison> {
    let (hbr, per) = (&c.hbr, &c.per);
    // Deviations per φ0: from the exact orbit (nearest, if several) and from HB.
    let mut rows = Vec::new();
    let (mut worst_lag, mut worst_per, mut n_ok) = (0.0f64, 0.0f64, 0);
    let mut on_unstable = 0;
    let mut hb_dev: Vec<(f64, f64, f64)> = Vec::new();
    for d in dots {
        let phi0 = d.get(Input::Phi0);
        let (w, a) = (d.obs.frequency, d.obs.amplitude);
        let lag_err = (d.obs.phase_lag - phi0).abs();
        let best = per
            .iter()
            .filter(|r| r.on_grid && r.param == phi0)
            .map(|r| (rel(w, r.orbit.frequency).max(rel(a, r.orbit.amplitude)), r))
            .min_by(|x, y| x.0.total_cmp(&y.0));
        let h = hbr.iter().find(|r| r.on_grid && r.param == phi0);
        let (dp, pw, pa, pst) = match best {
            Some((dev, r)) => (dev, r.orbit.frequency, r.orbit.amplitude, r.stable),
            None => (f64::NAN, f64::NAN, f64::NAN, false),
        };
        let (hw, ha) = h
            .map(|r| (r.frequency, r.amplitude))
            .unwrap_or((f64::NAN, f64::NAN));
        if d.ok() {
            n_ok += 1;
            worst_lag = worst_lag.max(lag_err);
            worst_per = worst_per.max(if dp.is_finite() { dp } else { f64::INFINITY });
            if !pst {
                on_unstable += 1;
            }
        }
        hb_dev.push((phi0, (hw - w) / w, (ha - a) / a));
        rows.push(vec![
            num(phi0),
            num(d.get(Input::X0)),
            num(w),
            num(a),
            num(d.obs.phase_lag),
            d.obs.status.as_str().to_string(),
            num(pw),
            num(pa),
            num(dp),
            num(hw),
            num(ha),
            num((hw - w) / w),
            num((ha - a) / a),
        ]);
    }
    csv(
        &o.out,
        "fig2-numerics.csv",
        &[
            "phi0",
            "x0",
            "frequency",
            "amplitude",
            "phase_lag",
            "status",
            "periodic_frequency",
            "periodic_amplitude",
            "dev_periodic",
            "hb_frequency",
            "hb_amplitude",
            "dev_hb_frequency",
            "dev_hb_amplitude",
        ],
        &rows,
    )?;

    Ok(Comparison {
        worst_lag,
        worst_per,
        n_ok,
        on_unstable,
        hb_dev,
    })
}

/// Fig. 2's checks: every dot settled, on its phase lag and on the exact curve, none on an
/// unstable branch; where HB is farthest from the dots.
fn checks(m: &Comparison, n_dots: usize) -> Vec<Check> {
    let Comparison {
        worst_lag,
        worst_per,
        n_ok,
        on_unstable,
        ref hb_dev,
    } = *m;
    let mut checks = vec![
        Check::new(
            "fig2",
            "ensemble dots with status ok",
            format!("{n_ok}/{n_dots}"),
            "all",
            n_ok == n_dots,
        ),
        Check::new(
            "fig2",
            "max |phase_lag - phi0| over the dots (rad)",
            sci(worst_lag),
            "< 1e-3",
            worst_lag < 1e-3,
        ),
        Check::new(
            "fig2",
            "max relative distance of a dot from the exact periodic curve (Omega, A)",
            sci(worst_per),
            "< 1e-3",
            worst_per < 1e-3,
        ),
        Check::new(
            "fig2",
            "dots on an orbit unstable under the loop",
            on_unstable.to_string(),
            "0",
            on_unstable == 0,
        ),
    ];
    // HB: close except near the peak — where is it farthest, and how far.
    let (pk, _, worst_a) = hb_dev
        .iter()
        .copied()
        .filter(|x| x.0 > 0.1 * PI) // the superharmonic corner φ0 < 0.1π is not the peak
        .fold((0.0, 0.0, 0.0f64), |m, x| {
            if x.2.abs() > m.2.abs() {
                x
            } else {
                m
            }
        });
    checks.push(Check::new(
        "fig2",
        "phi0/pi where HB is farthest from the dots in A (phi0 > 0.1pi)",
        format!("{:.2}", pk / PI),
        "near the peak: within [0.35, 0.65]",
        (pk / PI - 0.5).abs() <= 0.15,
    ));
    checks.push(Check::info(
        "fig2",
        "largest |A_hb/A - 1| over the dots (phi0 > 0.1pi)",
        sci(worst_a.abs()),
        "small (the paper: very satisfactory except near the peak)",
    ));

    checks
}

/// The three panels: Ω(φ0), A(φ0), A(Ω).
fn draw(o: &Opts, grid: &[f64], c: &Curves, dots: &[Dot]) -> Result<()> {
    let (hbr, ms, per) = (&c.hbr, &c.ms, &c.per);
    // The figure.
    let per_branches = branches_xy(per, |r| {
        (
            r.param,
            r.orbit.frequency,
            r.orbit.amplitude,
            r.branch,
            r.stable,
        )
    });
    let hb_branches = branches_xy(hbr, |r| {
        (r.param, r.frequency, r.amplitude, r.branch, r.stable)
    });
    let panel = |title: &str, xl: &str, yl: &str, pick: &dyn Fn(f64, f64, f64) -> (f64, f64)| {
        let mut p = Panel {
            title: title.into(),
            x_label: xl.into(),
            y_label: yl.into(),
            ..Default::default()
        };
        for (_, b) in &hb_branches {
            p.series.push(Series::new(
                Some("harmonic balance, eq. (algeb)"),
                Style::Solid,
                BLACK,
                b.iter().map(|&(x, w, a)| pick(x, w, a)).collect(),
            ));
        }
        p.series.push(Series::new(
            Some("multiple scales, eqs. (sfinss)"),
            Style::Dotted,
            BLUE,
            ms.iter().map(|&(x, w, a)| pick(x, w, a)).collect(),
        ));
        for (_, b) in &per_branches {
            let mut s = Series::new(
                Some("exact periodic orbits"),
                Style::Solid,
                RED,
                b.iter().map(|&(x, w, a)| pick(x, w, a)).collect(),
            );
            s.width = 1;
            p.series.push(s);
        }
        p.series.push(Series::new(
            Some("ensemble (sweep), x0 = 1"),
            Style::Open(4),
            GREEN,
            dots.iter()
                .map(|d| pick(d.get(Input::Phi0), d.obs.frequency, d.obs.amplitude))
                .collect(),
        ));
        p
    };
    let mut a = panel("(a) frequency", "φ0", "Ω", &|x, w, _| (x, w));
    let mut b = panel("(b) amplitude", "φ0", "A", &|x, _, a| (x, a));
    let mut c = panel("(c) resonance curve", "Ω", "A", &|_, w, a| (w, a));
    a.legend = Some(Legend::LowerMiddle);
    b.legend = Some(Legend::LowerMiddle);
    c.legend = Some(Legend::UpperLeft);
    a.x_range = Some((0.0, PI));
    b.x_range = Some((0.0, PI));
    a.y_range = Some((0.0, 2.6));
    b.y_range = Some((0.0, 11.0));
    c.x_range = Some((0.0, 2.6));
    c.y_range = Some((0.0, 11.0));
    let fig =
        Figure {
            title: "Fig. 2 — self-sustained Duffing oscillator under phase control   [duffsweep reproduce fig2]".into(),
            params: format!(
            "Q⁻¹ = 0.1, 3β/4 = 0.1, f0 = 1; ensemble: RK4, dt = 0.01, t = {T_END}, {} φ0 values; {}",
            grid.len(),
            if o.quick { "quick resolution" } else { "full resolution" }
        ),
            panels: vec![a, b, c],
            cols: 3,
            panel_size: (620, 560),
        };
    render(&fig, &o.out.join("fig2"))?;
    Ok(())
}

/// One run of a branch: its stability and its (parameter, Ω, A) points.
pub type Branch = (bool, Vec<(f64, f64, f64)>);

/// Splits rows into runs of one branch and one stability, in row order; `f` gives (parameter,
/// Ω, A, branch id, stable).
pub fn branches_xy<T>(rows: &[T], f: impl Fn(&T) -> (f64, f64, f64, usize, bool)) -> Vec<Branch> {
    let mut out: Vec<Branch> = Vec::new();
    let mut last = (usize::MAX, false);
    for r in rows {
        let (x, w, a, b, st) = f(r);
        if (b, st) != last {
            // A run ends where its branch or its stability changes; a run of the same branch
            // starts at the last point of the one before, so the branch is drawn unbroken.
            let joint = match out.last() {
                Some((_, pts)) if b == last.0 => pts.last().copied(),
                _ => None,
            };
            out.push((st, joint.into_iter().collect()));
            last = (b, st);
        }
        out.last_mut().unwrap().1.push((x, w, a));
    }
    out
}
