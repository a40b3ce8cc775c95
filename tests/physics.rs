//! Known answers of the ensemble numerics (CPU, f64):
//! - the paper's Fig. 2 set with the default times: every φ0 = k·0.01π, k = 1…99, from rest and
//!   from x0 = 5 settles (status ok) with phase_lag = φ0 within 1e-4 rad;
//! - self-consistency: the forced model at Ω = the measured frequency, started from the
//!   self-sustained final state, stays on the same orbit (same amplitude, lag φ0);
//! - the weakly nonlinear limit matches harmonic balance, eq. (algeb), within 1e-3;
//! - the self-sustained start (backbone Ω̂(0)) keeps a run started on a Fig. 4 plateau orbit
//!   there;
//! - `--ramp` traces the forced hysteresis loop on the exact orbits.

mod common;

use common::config;
use duffsweep::analysis::hb;
use duffsweep::config::{SweepBuilder, SweepConfig};
use duffsweep::engine::cpu;
use duffsweep::engine::grid::{chunk_inputs, traj_params};
use duffsweep::engine::observables::{observe, Status};
use duffsweep::engine::setup::{self, init_traj};
use duffsweep::kernels::ensemble::run_steps;
use duffsweep::layout::MODEL_FORCED;
use duffsweep::models::{Input, Model};
use std::f64::consts::PI;

#[test]
fn fig2_every_phi0_settles_on_its_phase_lag_from_rest_and_from_x0_5() {
    let cfg = SweepBuilder::new(Model::SelfSustained)
        .values(Input::X0, [0.0, 5.0])
        .precision(duffsweep::config::Precision::F64)
        .build()
        .unwrap();
    assert_eq!(cfg.n_trajectories(), 198);
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let obs = cpu::run_chunk::<f64>(&cfg, &inputs);
    let mut worst = 0.0f64;
    for (inp, o) in inputs.iter().zip(&obs) {
        let phi0 = inp[Input::Phi0 as usize];
        let err = (o.phase_lag - phi0).abs();
        worst = worst.max(err);
        assert_eq!(
            o.status,
            Status::Ok,
            "φ0 = {phi0}, x0 = {}: {o:?}",
            inp[Input::X0 as usize]
        );
        assert!(
            err < 1e-4,
            "φ0 = {phi0}, x0 = {}: lag {} (error {err:e})",
            inp[Input::X0 as usize],
            o.phase_lag
        );
    }
    eprintln!("worst |phase_lag − φ0| = {worst:e}");
}

/// The forced model at Ω = `omega`, started from the self-sustained final state `ts` with the
/// drive phase continuing the self-sustaining force's phase, observed over the last `t_measure`.
fn forced_from(
    ts: &duffsweep::kernels::ensemble::Traj<f64>,
    omega: f64,
    t_end: f64,
    t_measure: f64,
) -> duffsweep::engine::observables::Observables {
    let fcfg = config(
        Model::Forced,
        &[(Input::OmegaDrive, &format!("{omega}"))],
        0.01,
        t_end,
        t_measure,
    );
    let finp = chunk_inputs(&fcfg, 0, 1)[0];
    let p = traj_params::<f64>(&finp);
    let sim = setup::sim_for::<f64>(&fcfg);
    assert_eq!(sim.model, MODEL_FORCED);
    let mut tf = init_traj(&p, &sim, ts.x, ts.v, 0.0, 0.0);
    tf.cd = ts.cd;
    tf.sd = ts.sd;
    run_steps(&mut tf, &p, &sim, 0, sim.total_steps);
    observe(&tf, fcfg.settle_tol)
}

#[test]
fn forced_run_at_the_measured_frequency_stays_on_the_self_sustained_orbit() {
    for &phi0 in &[0.3 * PI, 0.5 * PI, 5.0 * PI / 6.0] {
        let cfg = config(
            Model::SelfSustained,
            &[(Input::Phi0, &format!("{phi0}"))],
            0.01,
            2000.0,
            200.0,
        );
        let inp = chunk_inputs(&cfg, 0, 1)[0];
        let ts = cpu::run_one::<f64>(&cfg, &inp);
        let o = observe(&ts, cfg.settle_tol);
        assert_eq!(o.status, Status::Ok);
        let of = forced_from(&ts, o.frequency, 60.0, 40.0);
        assert!(
            (of.amplitude - o.amplitude).abs() < 1e-6 * o.amplitude,
            "φ0 = {phi0}: A {} vs {}",
            of.amplitude,
            o.amplitude
        );
        assert!(
            (of.phase_lag - phi0).abs() < 1e-5,
            "φ0 = {phi0}: forced lag {}",
            of.phase_lag
        );
        assert!((of.frequency - o.frequency).abs() < 1e-7 * o.frequency);
        // The paper's point: φ0 = 5π/6 lies on the middle branch, unstable under frequency
        // control, so given time the forced run leaves the orbit; the others stay on it.
        let long = forced_from(&ts, o.frequency, 1500.0, 200.0);
        let moved = (long.amplitude - o.amplitude).abs() / o.amplitude;
        if phi0 > 0.8 * PI {
            assert!(
                moved > 0.1,
                "φ0 = 5π/6 should be unstable under frequency control: moved {moved}"
            );
        } else {
            assert!(
                moved < 1e-6,
                "φ0 = {phi0}: stable forced orbit moved by {moved}"
            );
        }
    }
}

#[test]
fn weakly_nonlinear_limit_matches_harmonic_balance() {
    let (q_inv, beta_tilde, f0) = (0.01, 1e-4, 0.01);
    let cfg = {
        SweepBuilder::new(Model::SelfSustained)
            .linspace(Input::Phi0, 0.1 * PI, 0.9 * PI, 9)
            .value(Input::QInv, q_inv)
            .value(Input::F0, f0)
            .beta_tilde([beta_tilde])
            .t_end(4000.0)
            .t_measure(200.0)
            .precision(duffsweep::config::Precision::F64)
            .build()
            .unwrap()
    };
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let obs = cpu::run_chunk::<f64>(&cfg, &inputs);
    for (inp, o) in inputs.iter().zip(&obs) {
        let phi0 = inp[Input::Phi0 as usize];
        let sols = hb::self_sustained(phi0, f0, q_inv, beta_tilde);
        assert_eq!(sols.len(), 1, "one HB branch at φ0 = {phi0}");
        let s = sols[0];
        let (r1, r2) = hb::residual(s, phi0, f0, q_inv, beta_tilde);
        assert!(r1.abs() < 1e-12 && r2.abs() < 1e-12);
        assert_eq!(o.status, Status::Ok, "φ0 = {phi0}: {o:?}");
        assert!(
            (o.frequency - s.frequency).abs() < 1e-3 * s.frequency,
            "φ0 = {phi0}: Ω {} vs HB {}",
            o.frequency,
            s.frequency
        );
        assert!(
            (o.amplitude - s.amplitude).abs() < 1e-3 * s.amplitude,
            "φ0 = {phi0}: A {} vs HB {}",
            o.amplitude,
            s.amplitude
        );
    }
}

#[test]
fn harmonic_balance_branch_count_for_the_fig2_set() {
    // Fig. 2 set: one solution for each φ0 (the resonance curve is single-valued in φ0).
    for k in 1..100 {
        let phi0 = k as f64 * 0.01 * PI;
        let sols = hb::self_sustained(phi0, 1.0, 0.1, 0.1);
        assert_eq!(sols.len(), 1, "φ0 = {phi0}: {sols:?}");
        let (r1, r2) = hb::residual(sols[0], phi0, 1.0, 0.1, 0.1);
        assert!(r1.abs() < 1e-10 && r2.abs() < 1e-10);
    }
}

#[test]
fn slow_settling_is_unsettled_and_chaotic_forcing_is_irregular() {
    let status = |cfg: &SweepConfig| -> Vec<Status> {
        let inputs = chunk_inputs(cfg, 0, cfg.n_trajectories());
        cpu::run_chunk::<f64>(cfg, &inputs)
            .iter()
            .map(|o| o.status)
            .collect()
    };
    // φ0 = 0.01π drifts slowly towards its orbit (it needs t ≈ 7000): at t = 3000 the two halves
    // of the measurement follow each other rather than overlap.
    let slow = config(
        Model::SelfSustained,
        &[(Input::Phi0, "0.01pi")],
        0.01,
        3000.0,
        200.0,
    );
    assert_eq!(status(&slow), vec![Status::Unsettled]);
    // Strongly forced Duffing (Q⁻¹ = 0.05, β = 1): f0 = 7.5 at Ω = 1 and f0 = 10 at Ω = 0.8 stay
    // non-periodic, their neighbours lock.
    let forced = config(
        Model::Forced,
        &[
            (Input::QInv, "0.05"),
            (Input::Beta, "1"),
            (Input::F0, "7.5,10"),
            (Input::OmegaDrive, "0.8,1"),
        ],
        0.01,
        2000.0,
        400.0,
    );
    assert_eq!(
        status(&forced),
        vec![Status::Ok, Status::Irregular, Status::Irregular, Status::Ok]
    );
}

#[test]
fn backbone_start_solves_its_equation() {
    use duffsweep::engine::setup::backbone_start;
    assert_eq!(backbone_start(1.0, 0.1f64, 0.0, 0.0, 10.0), 1.0);
    assert_eq!(backbone_start(4.0, 0.1f64, 0.0, 0.0, 10.0), 2.0);
    for &(alpha, beta, x0, v0) in &[
        (1.0, 0.1f64, 1.0, 0.0),
        (1.0, 0.005, 13.5, 4.0),
        (1.0, 0.1333, 5.0, -3.0),
        (0.5, 0.1333, 2.0, 1.0),
        // The double well above its barrier: a cross-well backbone orbit.
        (-1.0, 1.0, 2.0, 0.0),
        (-1.0, 1.0, 0.5, 2.0),
    ] {
        let w = backbone_start(alpha, beta, x0, v0, 10.0);
        let a2 = x0 * x0 + (v0 / w) * (v0 / w);
        assert!(
            (w * w - alpha - 0.75 * beta * a2).abs() < 1e-12,
            "α {alpha}, β {beta}: Ω {w}"
        );
    }
    // Softening: the plain amplitude, never an imaginary frequency.
    assert!((backbone_start(1.0, -0.1f64, 1.0, 0.0, 10.0) - 0.925f64.sqrt()).abs() < 1e-15);
    assert_eq!(backbone_start(1.0, -10.0f64, 3.0, 0.0, 10.0), 0.0);
    // Inside a well of the double well (and at rest on the barrier): the well's own √(−2α).
    assert_eq!(backbone_start(-1.0, 1.0f64, 1.0, 0.0, 10.0), 2f64.sqrt());
    assert_eq!(backbone_start(-1.0, 1.0f64, 0.0, 0.0, 10.0), 2f64.sqrt());
}

#[test]
fn started_on_a_fig4_plateau_orbit_the_closed_loop_stays_there() {
    // Fig. 4 under the ω2·Q2⁻¹ = 0.003 reading, φ0 inside the plateau, at values where the
    // closed loop used to leave the exact orbit: Ω̂(0) was 1 while the orbit runs at Ω ≈ ω2 =
    // 1.3, which kicked the force phase by up to ~1.5 rad while the fit's window filled. With
    // the backbone start the loop stays on the orbit; with the old start it leaves.
    use duffsweep::analysis::periodic::{self, OrbitModel, OrbitParams};
    let q2_inv = 0.003 / 1.3;
    let op = OrbitParams {
        model: OrbitModel::Coupled,
        f0: 1.0,
        alpha: 1.0,
        multiple: 1,
        q_inv: 0.03,
        beta: 0.005,
        omega2: 1.3,
        q2_inv,
        j1: 1e-4,
        j2: 1.0,
        steps: 4096,
    };
    for phi0 in [1.2, 1.5] {
        let rows = periodic::curves(&op, &[phi0], 0.05);
        let orb = rows
            .iter()
            .find(|r| (r.orbit.frequency - 1.3).abs() < 1e-2)
            .unwrap_or_else(|| panic!("a plateau orbit at φ0 = {phi0}"))
            .orbit
            .clone();
        let y = orb.y0;
        let cfg = config(
            Model::Coupled,
            &[
                (Input::Phi0, &format!("{phi0:?}")),
                (Input::Q2Inv, &format!("{q2_inv:?}")),
                (Input::X0, &format!("{:?}", y[0])),
                (Input::V0, &format!("{:?}", y[1])),
                (Input::X2_0, &format!("{:?}", y[2])),
                (Input::V2_0, &format!("{:?}", y[3])),
            ],
            0.01,
            6000.0,
            400.0,
        );
        let inputs = chunk_inputs(&cfg, 0, 1);
        let sim = setup::sim_for::<f64>(&cfg);
        let p = traj_params::<f64>(&inputs[0]);
        let mut t = setup::init_one::<f64>(&cfg, &inputs[0]);
        assert!(
            (t.omega_hat - orb.frequency).abs() < 0.05,
            "Ω̂(0) = {}",
            t.omega_hat
        );
        // The old start: Ω̂(0) = 1 and φ(0) = atan2(−v0, x0).
        let mut old = t.clone();
        let (w, psi) = (1.0f64, (-y[1]).atan2(y[0]) + phi0);
        (old.omega_hat, old.rate) = (w, w);
        (old.cd, old.sd) = (psi.cos(), psi.sin());
        (old.rc, old.rs) = ((0.5 * w * cfg.dt).cos(), (0.5 * w * cfg.dt).sin());
        run_steps(&mut t, &p, &sim, 0, sim.total_steps);
        run_steps(&mut old, &p, &sim, 0, sim.total_steps);
        let (o, o_old) = (observe(&t, cfg.settle_tol), observe(&old, cfg.settle_tol));
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert_eq!(o.status, Status::Ok, "φ0 = {phi0}");
        assert!(
            rel(o.frequency, orb.frequency) < 1e-6 && rel(o.amplitude, orb.amplitude) < 1e-5,
            "φ0 = {phi0}: Ω {} A {} against the orbit's {} {}",
            o.frequency,
            o.amplitude,
            orb.frequency,
            orb.amplitude
        );
        assert!(
            rel(o_old.frequency, orb.frequency) > 1e-3,
            "φ0 = {phi0}: the old start now stays too (Ω {}), update the README",
            o_old.frequency
        );
    }
}

fn ramp_config(omega: &[f64], down: bool) -> SweepConfig {
    SweepBuilder::new(Model::Forced)
        .values(Input::OmegaDrive, omega)
        .t_end(300.0)
        .t_measure(60.0)
        .precision(duffsweep::config::Precision::F64)
        .ramp(Input::OmegaDrive, down)
        .build()
        .unwrap()
}

fn run_all(cfg: &SweepConfig) -> Vec<duffsweep::engine::observables::Observables> {
    let mut e = duffsweep::engine::backend::Engine::Cpu(cfg.precision, cpu::Simd::detect());
    let mut out = Vec::new();
    duffsweep::engine::sweep::run_sweep(cfg, &mut e, |(_, o, _)| {
        out.extend(o);
        Ok(())
    })
    .unwrap();
    out
}

#[test]
fn ramps_trace_the_forced_hysteresis_loop_on_the_exact_orbits() {
    // Forced Duffing (f0 = 1, Q⁻¹ = 0.1, β̃ = 0.1): bistable for Ω ∈ [1.365, 1.931] (the exact
    // orbits' folds). Ramping Ω up from 1 stays on the resonant branch through the band and
    // falls off past its upper fold; ramping down from 2.5 stays on the low branch and jumps up
    // past the lower fold. Inside the band both ramps sit on the exact orbits (largest and
    // smallest amplitude) to 1e-5; a plain sweep from x0 = 1 reaches only one of them.
    use duffsweep::analysis::periodic::{self, OrbitModel, OrbitParams};
    let grid = &duffsweep::config::range::linspace(1.0, 2.5, 16);
    let up = run_all(&ramp_config(grid, false));
    let down = run_all(&ramp_config(grid, true));
    let omegas: Vec<f64> = (0..16).map(|k| 1.0 + 0.1 * k as f64).collect();
    let op = OrbitParams {
        model: OrbitModel::Forced,
        f0: 1.0,
        alpha: 1.0,
        multiple: 1,
        q_inv: 0.1,
        beta: 0.4 / 3.0,
        omega2: 1.3,
        q2_inv: 0.0,
        j1: 0.0,
        j2: 0.0,
        steps: 2048,
    };
    for (k, &w) in omegas.iter().enumerate() {
        if !(1.45..=1.85).contains(&w) {
            continue;
        }
        let orbits = periodic::curves(&op, &[w], 0.05);
        let amps: Vec<f64> = orbits.iter().map(|r| r.orbit.amplitude).collect();
        assert_eq!(amps.len(), 3, "Ω = {w}: three orbits");
        let (hi, lo) = (
            amps.iter().cloned().fold(0.0, f64::max),
            amps.iter().cloned().fold(f64::INFINITY, f64::min),
        );
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(
            rel(up[k].amplitude, hi) < 1e-5,
            "Ω = {w}: up {} vs {hi}",
            up[k].amplitude
        );
        assert!(
            rel(down[k].amplitude, lo) < 1e-5,
            "Ω = {w}: down {} vs {lo}",
            down[k].amplitude
        );
    }
    // The jumps: up falls off between 1.9 and 2.0, down jumps up between 1.4 and 1.3.
    assert!(up[9].amplitude > 4.0 && up[10].amplitude < 0.5);
    assert!(down[4].amplitude < 1.5 && down[3].amplitude > 3.0);
    // The first value of each ramp is a plain run from the initial conditions.
    let plain = run_all(&{
        let mut c = ramp_config(grid, false);
        c.ramp = None;
        c
    });
    assert_eq!(up[0], plain[0]);
    assert_eq!(down[15], plain[15]);
}

#[test]
fn strongly_anharmonic_forced_orbits_match_the_exact_fundamental() {
    // f0 = 10 at low Ω: x is far from sinusoidal (harmonics 3 … 13 of amplitude 0.1–0.6, and
    // c15 + c17 ≈ 0.027). The phase fit's slot integrals give the fundamental's amplitude of the
    // exact periodic orbit (shooting, `analyze periodic`) to the quadrature error; one sample
    // per slot gave 4.04 against 4.066 at Ω = 0.2.
    use duffsweep::analysis::periodic::{self, OrbitModel, OrbitParams};
    let op = OrbitParams {
        model: OrbitModel::Forced,
        f0: 10.0,
        alpha: 1.0,
        multiple: 1,
        q_inv: 0.1,
        beta: 0.4 / 3.0,
        omega2: 1.3,
        q2_inv: 0.0,
        j1: 0.0,
        j2: 0.0,
        steps: 4096,
    };
    for w in [0.2, 0.3] {
        let orbits = periodic::curves(&op, &[w], 0.05);
        assert_eq!(orbits.len(), 1, "Ω = {w}: one orbit");
        let orb = &orbits[0].orbit;
        let mut cfg = config(
            Model::Forced,
            &[
                (Input::F0, "10"),
                (Input::OmegaDrive, &format!("{w:?}")),
                (Input::X0, "0"),
            ],
            0.01,
            800.0,
            160.0,
        );
        cfg.precision = duffsweep::config::Precision::F64;
        let o = &run_all(&cfg)[0];
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert_eq!(o.status, Status::Ok, "Ω = {w}");
        assert!(
            rel(o.amplitude, orb.amplitude) < 1e-7,
            "Ω = {w}: A {} against the orbit's {}",
            o.amplitude,
            orb.amplitude
        );
    }
}

/// `ok` means converged: φ0 = 0.01π of the Fig. 2 set (relaxation time ~1,200, six times the
/// measuring window) has spreads within the tolerance at t = 8000 while 2.9e-4 from its exact
/// orbit; `settle_estimate` sees it (in f64 within 5 % of the actual distance, in f32, whose
/// one-period rates are too noisy for it and where the thirds' mean frequencies see it, within a
/// factor 2) and makes it `unsettled`. At the default t-end it is within 1e-4 of the orbit
/// (5.6e-5): `ok` in f64; in f32, whose estimate is good to a factor 2–3 there, its status is
/// what its estimate says (1.1e-4 with the fused kernels: `unsettled`).
#[test]
fn settle_estimate_tells_a_slow_drift_from_a_settled_state() {
    let orbit = duffsweep::analysis::periodic::curves(
        &common::orbit_params(
            duffsweep::analysis::periodic::OrbitModel::SelfSustained,
            1.0,
            0.1,
            0.4 / 3.0,
            0.0039,
            4096,
        ),
        &[0.01 * PI],
        0.05,
    )
    .into_iter()
    .find(|r| r.on_grid)
    .unwrap()
    .orbit;
    use duffsweep::config::Precision;
    let cases = [
        (Precision::F64, Some(8000.0), Some(Status::Unsettled)),
        (Precision::F64, None, Some(Status::Ok)),
        (Precision::F32, Some(8000.0), Some(Status::Unsettled)),
        // None: the status its estimate gives (checked below), the distance being within 1e-4.
        (Precision::F32, None, None),
    ];
    for (precision, t_end, want) in cases {
        let mut b = SweepBuilder::new(Model::SelfSustained)
            .value(Input::Phi0, 0.01 * PI)
            .precision(precision);
        if let Some(t) = t_end {
            b = b.t_end(t);
        }
        let cfg = b.build().unwrap();
        let inputs = chunk_inputs(&cfg, 0, 1);
        let o = match precision {
            Precision::F64 => cpu::run_chunk::<f64>(&cfg, &inputs)[0],
            Precision::F32 => cpu::run_chunk::<f32>(&cfg, &inputs)[0],
        };
        let dist = ((o.frequency - orbit.frequency) / orbit.frequency)
            .abs()
            .max(((o.amplitude - orbit.amplitude) / orbit.amplitude).abs());
        let what = format!(
            "{precision:?}, t-end {}: {o:?}, distance {dist:e}",
            cfg.t_end
        );
        assert!(
            o.freq_spread <= cfg.settle_tol && o.amp_spread <= cfg.settle_tol,
            "{what}"
        );
        let by_estimate = want.is_none();
        let from_estimate = if o.settle_estimate <= cfg.settle_tol {
            Status::Ok
        } else {
            Status::Unsettled
        };
        let want = want.unwrap_or(from_estimate);
        assert_eq!(o.status, want, "{what}");
        let close = match precision {
            Precision::F64 => (o.settle_estimate - dist).abs() < 0.05 * dist,
            // The thirds' means carry f32 noise of ~1e-7 relative: a factor 2 where it matters,
            // 3 near the tolerance.
            Precision::F32 if by_estimate => {
                o.settle_estimate > dist / 3.0 && o.settle_estimate < 3.0 * dist
            }
            Precision::F32 => {
                want == Status::Ok
                    || (o.settle_estimate > 0.5 * dist && o.settle_estimate < 2.0 * dist)
            }
        };
        assert!(close, "{what}");
        if want == Status::Ok || by_estimate {
            assert!(dist < 1e-4, "{dist:e}");
        }
    }
}

/// The forced model's fit starts two drive periods before the measurement, after the whole
/// transient; its boundary times are counted from that step, so in f32 the one-period rates'
/// noise does not grow with the transient's length. Forced Ω = 1.7 (both attractors of the
/// Fig. 2 comparison case), 16 starts, CPU f32: at t-end 600, 6000 and 20,000 (up to 1.5·10⁶
/// steps of transient) every row settles with a frequency spread below 1e-5 (about 2e-6
/// measured; counting from step 0, the spread grew with t-end, to 3e-4 at 6000, and no row
/// was `ok`) and its frequency is the drive's to 1e-6.
#[test]
fn forced_f32_rates_do_not_carry_the_rounding_of_a_long_transient() {
    use duffsweep::config::Precision;
    for t_end in [600.0, 6000.0, 20000.0] {
        let cfg = SweepBuilder::new(Model::Forced)
            .value(Input::OmegaDrive, 1.7)
            .values(Input::X0, [-8.0, -8.0 / 3.0, 8.0 / 3.0, 8.0])
            .values(Input::V0, [-16.0, -16.0 / 3.0, 16.0 / 3.0, 16.0])
            .precision(Precision::F32)
            .t_end(t_end)
            .build()
            .unwrap();
        let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
        for o in cpu::run_chunk::<f32>(&cfg, &inputs) {
            let what = format!("t-end {t_end}: {o:?}");
            assert_eq!(o.status, Status::Ok, "{what}");
            assert!(o.freq_spread < 1e-5, "{what}");
            assert!((o.frequency / 1.7 - 1.0).abs() < 1e-6, "{what}");
        }
    }
}
