//! The closed loop's Floquet multipliers (`engine::loop_floquet`) against independent numbers.

mod common;

use duffsweep::analysis::periodic::{curves, OrbitModel, OrbitParams, OrbitRow};
use duffsweep::config::{Precision, SweepBuilder, SweepConfig};
use duffsweep::engine::decay::decay_of;
use duffsweep::engine::grid::{inputs_at, Inputs, ORBIT_OMEGA};
use duffsweep::engine::loop_floquet::loop_floquet;
use duffsweep::models::{Input, Model};

use std::f64::consts::PI;

fn orbit_params(model: OrbitModel, f0: f64, q_inv: f64, beta: f64) -> OrbitParams {
    orbit_params2(model, f0, q_inv, beta, 0.0039)
}

fn orbit_params2(model: OrbitModel, f0: f64, q_inv: f64, beta: f64, q2_inv: f64) -> OrbitParams {
    common::orbit_params(model, f0, q_inv, beta, q2_inv, 4096)
}

/// The Fig. 2 set and Fig. 4 as printed and under the ω2Q2⁻¹ reading.
fn paper_sets() -> (OrbitParams, OrbitParams, OrbitParams) {
    (
        orbit_params(OrbitModel::SelfSustained, 1.0, 0.1, 0.4 / 3.0),
        orbit_params2(OrbitModel::Coupled, 1.0, 0.03, 0.005, 0.003 * 1.3),
        orbit_params2(OrbitModel::Coupled, 1.0, 0.03, 0.005, 0.003 / 1.3),
    )
}

/// The sweep inputs that start on `row`'s orbit.
fn start_on(model: Model, op: &OrbitParams, row: &OrbitRow, dt: f64) -> (SweepConfig, Inputs) {
    start_for(model, op, row, dt, 100.0)
}

fn start_for(
    model: Model,
    op: &OrbitParams,
    row: &OrbitRow,
    dt: f64,
    t_end: f64,
) -> (SweepConfig, Inputs) {
    let o = &row.orbit;
    let mut b = SweepBuilder::new(model)
        .value(Input::F0, op.f0)
        .value(Input::QInv, op.q_inv)
        .value(Input::Beta, op.beta)
        .value(Input::X0, o.y0[0])
        .value(Input::V0, o.y0[1])
        .dt(dt)
        .t_end(t_end)
        .t_measure(t_end.min(50.0))
        .precision(Precision::F64);
    b = if model == Model::Forced {
        b.value(Input::OmegaDrive, row.param)
    } else {
        b.value(Input::Phi0, row.param)
    };
    if model == Model::Coupled {
        b = b
            .value(Input::X2_0, o.y0[2])
            .value(Input::V2_0, o.y0[3])
            .value(Input::Omega2, op.omega2)
            .value(Input::Q2Inv, op.q2_inv)
            .value(Input::J1, op.j1)
            .value(Input::J2, op.j2);
    }
    let cfg = b.build().expect("valid config");
    let mut inp = inputs_at(&cfg, 0);
    inp[ORBIT_OMEGA] = o.frequency;
    (cfg, inp)
}

/// Open loop: the forced model's loop multipliers are the orbit's Floquet multipliers, from the
/// shooting's monodromy matrix (`analysis::periodic`), on stable and unstable orbits alike.
#[test]
fn forced_loop_is_the_monodromy() {
    let op = orbit_params(OrbitModel::Forced, 1.0, 0.1, 0.4 / 3.0);
    let rows = curves(&op, &[1.2, 1.5, 1.7, 2.5], 0.05);
    let mut unstable = 0;
    for r in rows.iter().filter(|r| r.on_grid) {
        let (cfg, inp) = start_on(Model::Forced, &op, r, 0.01);
        let lf = loop_floquet(&cfg, &inp).expect("loop multipliers");
        let fm = r.orbit.floquet.iter().map(|m| m.norm()).fold(0.0, f64::max);
        let rel = (lf.multiplier_max - fm).abs() / fm;
        assert!(
            rel < 1e-6,
            "Ω = {}: loop {} against monodromy {fm}",
            r.param,
            lf.multiplier_max
        );
        assert!(lf.neutral_gap[0] < 1e-12, "{:?}", lf.neutral_gap);
        unstable += usize::from(fm > 1.0);
    }
    assert!(unstable >= 2, "the band's middle branch is in the test");
}

/// Weakly nonlinear limit: with β → 0 and Q⁻¹ small, the amplitude relaxes at −Q⁻¹/2 (the
/// linear oscillator's envelope), whatever φ0; the loop adds no slower mode.
#[test]
fn weakly_nonlinear_rate_is_half_the_damping() {
    let q_inv = 0.02;
    let op = orbit_params(OrbitModel::SelfSustained, 0.02, q_inv, 1e-4);
    let rows = curves(&op, &[0.3 * PI, 0.5 * PI, 0.7 * PI], 0.05);
    let mut n = 0;
    for r in rows.iter().filter(|r| r.on_grid) {
        let (cfg, inp) = start_on(Model::SelfSustained, &op, r, 0.01);
        let lf = loop_floquet(&cfg, &inp).expect("loop multipliers");
        let want = -q_inv / 2.0;
        assert!(
            (lf.decay_rate - want).abs() < 0.03 * want.abs(),
            "φ0 = {}: λ = {} against −Q⁻¹/2 = {want}",
            r.param,
            lf.decay_rate
        );
        n += 1;
    }
    assert_eq!(n, 3);
}

/// Against kicks: the Fig. 2 curve and both Fig. 4 readings, λ from the multipliers within 6 %
/// (Fig. 2; coupled 15 %) of λ from two runs of the f64 twin, one kicked. Fig. 2: `analyze decay` (`engine::decay`,
/// x kicked, the distance in fitted A and Ω). Coupled: the slowest modes live in x2 (J1 = 1e-4
/// lets x2 act on x1 only weakly), which a kick of x barely excites — `analyze decay` then
/// reports a faster mode or a mixture (φ0 = 0.5π: −0.0062 against the slowest −0.0025) — so x2
/// is kicked instead (`kick_x2`); where the two slowest modes lie within a factor 3, the
/// kicks' λ must lie between them.
#[test]
fn multipliers_agree_with_kicks() {
    let (fig2, fig4a, fig4b) = paper_sets();
    let cases = [
        (
            Model::SelfSustained,
            fig2,
            vec![0.1 * PI, 0.5 * PI, 0.9 * PI],
        ),
        (Model::Coupled, fig4a, vec![0.2 * PI, 0.5 * PI]),
        (Model::Coupled, fig4b, vec![0.2 * PI, 0.5 * PI]),
    ];
    for (model, op, grid) in cases {
        let rows = curves(&op, &grid, 0.05);
        for r in rows.iter().filter(|r| r.on_grid) {
            let (cfg, inp) = start_for(model, &op, r, 0.01, 400.0);
            let lf = loop_floquet(&cfg, &inp).expect("loop multipliers");
            // Kicks over 1,500 time units cannot resolve |λ| ≲ 1e-3 (the φ0 = 0.2π orbit at
            // Ω = 1.3286: +1.4e-4 from the multipliers, a weakly growing oscillation).
            // Unstable orbits are left before the kick (`starts_on_orbits` times their growth).
            if lf.decay_rate > -2e-3 {
                continue;
            }
            let kick = if model == Model::Coupled {
                kick_x2(&cfg, &inp)
            } else {
                decay_of(&cfg, &inp, 1e-6, 1500.0).rate
            };
            let rel = (lf.decay_rate - kick).abs() / kick.abs();
            // Two coupled modes within a factor 3 (φ0 = 0.2π: −0.0055 and −0.0075) are not
            // separated by 1,000 time units of kicks: the kicks' λ then lies between them.
            let next = lf.rates.iter().copied().find(|r| *r < lf.decay_rate * 1.05);
            let between = model == Model::Coupled
                && next.is_some_and(|n| {
                    n >= lf.decay_rate * 3.0 && kick <= lf.decay_rate && kick >= n
                });
            let rel = if between { 0.0 } else { rel };
            eprintln!(
                "{model:?} φ0 = {:.4}: multipliers λ = {:.5?}, kicks λ = {kick:.5}",
                r.param,
                &lf.rates[..3],
            );
            // Coupled kicks see the slowest mode through its weak effect on A and Ω, mixed with
            // the next ones: 15 % (Fig. 4, second reading, φ0 = 0.5π: −0.0030 against −0.0034).
            let tol = if model == Model::Coupled { 0.15 } else { 0.06 };
            assert!(
                rel < tol,
                "{model:?} φ0 = {}: λ {} from the multipliers, {} from kicks",
                r.param,
                lf.decay_rate,
                kick
            );
        }
    }
}

/// λ from kicking x2 by 1e-4 on the orbit (after 400 time units there) and timing the decay of
/// the block maxima of |ΔA|/A + |ΔΩ̂|/Ω̂ (fitted, as `analyze decay`'s D: blind to the neutral
/// phase) from block 10 to block 30 (50 time units each).
fn kick_x2(cfg: &SweepConfig, inp: &Inputs) -> f64 {
    use duffsweep::engine::grid::traj_params;
    use duffsweep::engine::setup::{init_one, sim_for};
    use duffsweep::kernels::ensemble::{run_steps, Sim};
    let p = traj_params::<f64>(inp);
    let sim = Sim {
        total_steps: u32::MAX,
        measure_step: u32::MAX,
        ..sim_for::<f64>(cfg)
    };
    let block = (50.0 / cfg.dt).round() as u32;
    let mut step = (400.0 / cfg.dt).round() as u32;
    let mut b = init_one::<f64>(cfg, inp);
    run_steps(&mut b, &p, &sim, 0, step);
    let mut k = b.clone();
    k.x2 += 1e-4;
    let mut ln_d = Vec::new();
    for _ in 0..=30 {
        let mut m: f64 = 0.0;
        for _ in 0..block {
            run_steps(&mut b, &p, &sim, step, 1);
            run_steps(&mut k, &p, &sim, step, 1);
            step += 1;
            m = m.max((k.amp - b.amp).abs() / b.amp + (k.rate - b.rate).abs() / b.rate);
        }
        ln_d.push(m.ln());
    }
    (ln_d[30] - ln_d[10]) / (20.0 * 50.0)
}

/// Started on an orbit of `analyze periodic` (Ω̂(0) = Ω, force phase 0: `engine::setup::
/// init_on_orbit`), the loop stays on a stable orbit: 20 periods on, the fitted Ω and A are the
/// orbit's within 1e-6 (relative), on the Fig. 2 curve and both Fig. 4 readings (dt = 0.0025,
/// so that the step's own offset from the exact orbit is far below that).
#[test]
fn starts_on_orbits_stay_there() {
    let (fig2, fig4a, fig4b) = paper_sets();
    let cases = [
        (
            Model::SelfSustained,
            fig2,
            vec![0.05 * PI, 0.5 * PI, 0.95 * PI],
        ),
        (Model::Coupled, fig4a, vec![0.2 * PI, 0.5 * PI, 0.97 * PI]),
        (Model::Coupled, fig4b, vec![0.2 * PI, 0.97 * PI]),
    ];
    let mut n = 0;
    for (model, op, grid) in cases {
        for r in curves(&op, &grid, 0.05).iter().filter(|r| r.on_grid) {
            let period = 2.0 * PI / r.orbit.frequency;
            let (cfg, inp) = start_for(model, &op, r, 0.0025, 20.0 * period);
            let Some(lf) = loop_floquet(&cfg, &inp) else {
                continue;
            };
            if lf.decay_rate >= 0.0 {
                continue;
            }
            let p = duffsweep::engine::grid::traj_params::<f64>(&inp);
            let sim = duffsweep::engine::setup::sim_for::<f64>(&cfg);
            let mut t = duffsweep::engine::setup::init_one::<f64>(&cfg, &inp);
            duffsweep::kernels::ensemble::run_steps(&mut t, &p, &sim, 0, sim.total_steps);
            let dw = (t.rate - r.orbit.frequency).abs() / r.orbit.frequency;
            let da = (t.amp - r.orbit.amplitude).abs() / r.orbit.amplitude;
            assert!(
                dw < 1e-6 && da < 1e-6,
                "{model:?} φ0 = {}, Ω = {}: after 20 periods ΔΩ/Ω = {dw:e}, ΔA/A = {da:e}",
                r.param,
                r.orbit.frequency
            );
            n += 1;
        }
    }
    assert!(n >= 8, "{n} stable orbits tried");
}

/// On an unstable orbit the distance from it grows at the computed rate: started on the
/// orbit, the run's Ω̂ departs from Ω as e^{λt} (timed from 1e-9 to 1e-4 of relative distance;
/// the step's O(dt⁴) offset from the exact orbit seeds it), λ within 10 %.
#[test]
fn unstable_orbits_are_left_at_the_computed_rate() {
    let fig4a = orbit_params2(OrbitModel::Coupled, 1.0, 0.03, 0.005, 0.003 * 1.3);
    let rows = curves(&fig4a, &[0.2 * PI], 0.05);
    let mut n = 0;
    for r in rows.iter().filter(|r| r.on_grid) {
        let (cfg, inp) = start_for(Model::Coupled, &fig4a, r, 0.01, 100.0);
        let lf = loop_floquet(&cfg, &inp).expect("loop multipliers");
        if lf.decay_rate < 0.01 {
            continue;
        }
        let p = duffsweep::engine::grid::traj_params::<f64>(&inp);
        let sim = duffsweep::kernels::ensemble::Sim {
            total_steps: u32::MAX,
            measure_step: u32::MAX,
            ..duffsweep::engine::setup::sim_for::<f64>(&cfg)
        };
        let mut t = duffsweep::engine::setup::init_one::<f64>(&cfg, &inp);
        let (mut pts, mut step) = (Vec::new(), 0u32);
        while step < 4_000_000 {
            duffsweep::kernels::ensemble::run_steps(&mut t, &p, &sim, step, 100);
            step += 100;
            let d = (t.rate - r.orbit.frequency).abs() / r.orbit.frequency;
            if d > 1e-4 {
                break;
            }
            if d > 1e-9 && step as f64 * cfg.dt > 50.0 {
                pts.push((step as f64 * cfg.dt, d.ln()));
            }
        }
        assert!(
            pts.len() > 10,
            "Ω = {}: {} samples",
            r.orbit.frequency,
            pts.len()
        );
        let (t0, y0) = pts[0];
        let (t1, y1) = pts[pts.len() - 1];
        let rate = (y1 - y0) / (t1 - t0);
        eprintln!(
            "unstable Ω = {}: left at {rate}, multipliers {}",
            r.orbit.frequency, lf.decay_rate
        );
        assert!(
            (rate - lf.decay_rate).abs() < 0.1 * lf.decay_rate,
            "Ω = {}: left at {rate}, multipliers say {}",
            r.orbit.frequency,
            lf.decay_rate
        );
        n += 1;
    }
    assert_eq!(n, 1, "the middle orbit at φ0 = 0.2π is unstable");
}

/// `analyze hb` under phase control: each harmonic-balance point carries the closed loop's
/// verdict on the exact orbit it converges to. On the Fig. 2 set and Fig. 4 as printed, every
/// on-grid point that has one agrees (|μ|max to 1e-6, `stable` exactly) with `analyze
/// periodic`'s orbit at that φ0 within 10 % in Ω and A; a point without one has no such orbit;
/// and on Fig. 4 the loop overturns the fold heuristic somewhere (the island's side next to
/// φ0 ≈ 0.62 and 2.57).
#[test]
fn harmonic_balance_points_take_their_exact_orbits_loop_verdict() {
    use duffsweep::analysis::hb::{phase_curves, PhaseParams};
    use duffsweep::app::analyze::{hb_loop_stability, loop_stability, HB_ORBIT_MATCH};
    let fig2 = common::orbit_params(OrbitModel::SelfSustained, 1.0, 0.1, 0.4 / 3.0, 0.0039, 1024);
    let fig4 = common::orbit_params(OrbitModel::Coupled, 1.0, 0.03, 0.005, 0.0039, 1024);
    let hp2 = PhaseParams::self_sustained(1.0, 0.1, 0.1);
    let hp4 = PhaseParams {
        f0: 1.0,
        q_inv: 0.03,
        beta_tilde: 0.75 * 0.005,
        omega2: 1.3,
        q2_inv: 0.0039,
        j1: 1e-4,
        j2: 1.0,
    };
    let mut overturned = 0;
    // Fig. 2 at 0.0125π: harmonic balance is 10 % off the exact orbit there (min_judged
    // leaves it out).
    for (op, hp, grid, min_judged) in [
        (
            fig2,
            hp2,
            vec![0.0125 * PI, 0.05 * PI, 0.3 * PI, 0.7 * PI, 0.95 * PI],
            4,
        ),
        (
            fig4,
            hp4,
            vec![0.3, 0.62, 0.625, 1.0, 2.0, 2.57, 2.575, 3.0],
            8,
        ),
    ] {
        let mut hb: Vec<_> = phase_curves(&hp, &grid, 0.05)
            .into_iter()
            .filter(|r| r.on_grid)
            .collect();
        hb_loop_stability(&op, 0.01, &mut hb);
        let mut per: Vec<OrbitRow> = curves(&op, &grid, 0.05)
            .into_iter()
            .filter(|r| r.on_grid)
            .collect();
        loop_stability(&op, 0.01, &mut per);
        let mut judged = 0;
        for h in &hb {
            let near = |r: &&OrbitRow| {
                r.param == h.param
                    && (r.orbit.frequency - h.frequency).abs() <= HB_ORBIT_MATCH * h.frequency
                    && (r.orbit.amplitude - h.amplitude).abs() <= HB_ORBIT_MATCH * h.amplitude
            };
            match h.loop_stability {
                Some((mu, _)) => {
                    judged += 1;
                    let same = per
                        .iter()
                        .filter(near)
                        .filter_map(|r| r.loop_stability.map(|l| (l.0, r.stable)))
                        .find(|(m, _)| (m - mu).abs() < 1e-6);
                    assert_eq!(
                        same.map(|s| s.1),
                        Some(h.stable),
                        "φ0 = {}, Ω = {}: hb's |μ| = {mu} is no exact orbit's near it",
                        h.param,
                        h.frequency
                    );
                    assert_eq!(h.stable, mu < 1.0);
                    if h.stable != h.stable_folds {
                        overturned += 1;
                    }
                }
                None => assert!(
                    per.iter().filter(near).all(|r| r.loop_stability.is_none()),
                    "φ0 = {}, Ω = {}: an exact orbit with multipliers lies within 10 %",
                    h.param,
                    h.frequency
                ),
            }
        }
        assert!(
            judged >= min_judged,
            "{judged} of {} points judged",
            hb.len()
        );
    }
    assert!(
        overturned >= 1,
        "the loop agrees with the fold heuristic everywhere"
    );
}
