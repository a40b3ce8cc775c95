//! `--lyapunov` (the tangent integrated beside the state by the same scheme) against things
//! independent of it: the Floquet multipliers of the exact periodic orbits of
//! `analysis::periodic` (forced, and the self-sustained orbit taken as a forced one, which is
//! what the tangent sees with the force as given), the trace identity (a complex pair has
//! ln|μ|/T = −Q⁻¹/2 exactly), and halving dt on a chaotic case.

use duffsweep::analysis::periodic::{self, OrbitModel, OrbitParams};
use duffsweep::config::{Precision, SweepBuilder, SweepConfig};
use duffsweep::engine::backend::observe_chunk;
use duffsweep::engine::cpu;
use duffsweep::engine::grid::chunk_inputs;
use duffsweep::models::{Input, Model};
use std::f64::consts::PI;

fn forced(alpha: f64, beta: f64, q_inv: f64, f0: f64) -> OrbitParams {
    OrbitParams {
        model: OrbitModel::Forced,
        f0,
        alpha,
        multiple: 1,
        q_inv,
        beta,
        omega2: 1.3,
        q2_inv: 0.0039,
        j1: 0.0,
        j2: 0.0,
        steps: 4096,
    }
}

fn run_lyapunov(cfg: &SweepConfig) -> Vec<(f64, &'static str)> {
    let inputs = chunk_inputs(cfg, 0, cfg.n_trajectories());
    let st = cpu::run_chunk_states::<f64>(cfg, &inputs);
    observe_chunk(cfg, &st)
        .obs
        .iter()
        .map(|o| (o.lyapunov.expect("a lyapunov value"), o.status.as_str()))
        .collect()
}

/// An f64 forced run from (x0, v0) with the tangent accumulated from t = 500 to t-end.
fn forced_config(
    op: &OrbitParams,
    omega: f64,
    starts: &[[f64; 2]],
    dt: f64,
    t_end: f64,
) -> SweepConfig {
    let mut b = SweepBuilder::new(Model::Forced)
        .value(Input::F0, op.f0)
        .value(Input::Alpha, op.alpha)
        .value(Input::QInv, op.q_inv)
        .value(Input::Beta, op.beta)
        .value(Input::OmegaDrive, omega)
        .dt(dt)
        .t_end(t_end)
        .t_measure(100.0)
        .precision(Precision::F64);
    if starts.len() == 1 {
        b = b
            .value(Input::X0, starts[0][0])
            .value(Input::V0, starts[0][1]);
    } else {
        b = b.values(Input::X0, starts.iter().map(|s| s[0]).collect::<Vec<_>>());
    }
    let mut cfg = b.build().unwrap();
    cfg.lyapunov = Some(500.0);
    cfg
}

/// ln|μ_max|/T of the stable orbit at Ω, and its start.
fn floquet_exponent(op: &OrbitParams, omega: f64) -> (f64, [f64; 2], bool) {
    let rows = periodic::curves(op, &[omega], 0.05);
    let r = rows
        .iter()
        .find(|r| r.on_grid && r.stable_folds && (r.param - omega).abs() < 1e-12)
        .expect("a stable orbit");
    let mu = r
        .orbit
        .floquet
        .iter()
        .map(|m| m.norm())
        .fold(0.0f64, f64::max);
    let complex = r.orbit.floquet.iter().any(|m| m.im.abs() > 1e-9);
    let period = 2.0 * PI / omega;
    (mu.ln() / period, [r.orbit.y0[0], r.orbit.y0[1]], complex)
}

#[test]
fn lyapunov_is_the_largest_floquet_exponent_of_forced_orbits() {
    // A complex pair (the single well at Ω = 1.2: ln|μ|/T = −Q⁻¹/2 by the trace), real
    // multipliers (the double well at f0 = 0.26, just before its period doubling, where one
    // multiplier nears −1), and the single well's lower branch near its fold.
    let cases = [
        (forced(1.0, 0.4 / 3.0, 0.1, 1.0), 1.2),
        (forced(-1.0, 1.0, 0.3, 0.26), 1.2),
        (forced(1.0, 0.4 / 3.0, 0.1, 1.0), 1.9),
    ];
    let mut kinds = Vec::new();
    for (op, omega) in cases {
        let (exact, y0, complex) = floquet_exponent(&op, omega);
        if complex {
            assert!((exact + 0.5 * op.q_inv).abs() < 1e-9, "trace: {exact}");
        }
        kinds.push(complex);
        let l = run_lyapunov(&forced_config(&op, omega, &[y0], 0.01, 20_000.0))[0].0;
        assert!(
            ((l - exact) / exact).abs() < 1e-3,
            "α {}, f0 {}, Ω {omega}: lyapunov {l} vs ln|μ|/T {exact}",
            op.alpha,
            op.f0
        );
    }
    assert!(kinds.contains(&true) && kinds.contains(&false), "{kinds:?}");
}

#[test]
fn chaos_in_the_double_well_has_a_positive_exponent_stable_under_halving_dt() {
    // f0 = 0.45, Q⁻¹ = 0.3, Ω = 1.2, α = −1, β = 1: four starts, t = 500 … 20,000. Measured:
    // 0.1696, 0.1708 (dt 0.01), 0.1681, 0.1734 (dt 0.005) for two of them.
    let op = forced(-1.0, 1.0, 0.3, 0.45);
    let starts = [[-1.0, 0.0], [-0.3, 0.0], [0.3, 0.0], [1.0, 0.0]];
    let mean = |dt: f64| {
        let r = run_lyapunov(&forced_config(&op, 1.2, &starts, dt, 20_000.0));
        assert!(r.iter().all(|(l, s)| *l > 0.1 && *s == "chaotic"), "{r:?}");
        r.iter().map(|x| x.0).sum::<f64>() / r.len() as f64
    };
    let (a, b) = (mean(0.01), mean(0.005));
    assert!(((a - b) / b).abs() < 0.05, "dt 0.01: {a}, dt 0.005: {b}");
}

#[test]
fn under_phase_control_it_is_the_orbits_exponent_as_a_forced_orbit() {
    // The tangent takes the force as given: on a settled self-sustained orbit it is the
    // orbit's largest Floquet exponent under frequency control at its own Ω (`floquet_max`
    // of analyze periodic), not the closed loop's (`loop_decay_rate`, analyze decay).
    let phi0 = 0.5 * PI;
    let op = OrbitParams {
        model: OrbitModel::SelfSustained,
        ..forced(1.0, 0.4 / 3.0, 0.1, 1.0)
    };
    let rows = periodic::curves(&op, &[phi0], 0.05);
    let r = rows
        .iter()
        .find(|r| r.on_grid && (r.param - phi0).abs() < 1e-12)
        .expect("the orbit at φ0 = π/2");
    let mu = r
        .orbit
        .floquet
        .iter()
        .map(|m| m.norm())
        .fold(0.0f64, f64::max);
    let exact = mu.ln() * r.orbit.frequency / (2.0 * PI);
    let mut cfg = SweepBuilder::new(Model::SelfSustained)
        .value(Input::Phi0, phi0)
        .value(Input::X0, r.orbit.y0[0])
        .value(Input::V0, r.orbit.y0[1])
        .t_end(20_000.0)
        .precision(Precision::F64)
        .build()
        .unwrap();
    cfg.lyapunov = Some(2000.0);
    let l = run_lyapunov(&cfg)[0].0;
    assert!(
        ((l - exact) / exact).abs() < 2e-3,
        "lyapunov {l} vs ln|μ|/T {exact}"
    );
}
