//! Convergence order of the integrators (forced model, f64): halving dt cuts the RK4 error about
//! 16× and the RK2 (midpoint) error about 4×, measured against a run with dt/64 at T = 20.

use duffsweep::engine::setup::init_traj;
use duffsweep::kernels::ensemble::{run_steps, Sim};
use duffsweep::kernels::rhs::TrajParams;
use duffsweep::layout::{METHOD_RK2, METHOD_RK4, MODEL_FORCED};

fn state_at(method: u32, dt: f64, t_end: f64) -> (f64, f64) {
    let p = TrajParams {
        phi0: 0.0,
        f0: 1.0,
        omega_drive: 1.4,
        alpha: 1.0,
        q_inv: 0.1,
        beta: 0.4 / 3.0,
        omega2: 1.0,
        q2_inv: 0.0,
        j1: 0.0,
        j2: 0.0,
    };
    let steps = (t_end / dt).round() as u32;
    let sim = Sim {
        model: MODEL_FORCED,
        method,
        dt,
        omega_lo: 0.05,
        omega_hi: 20.0,
        diverge_bound: 1e6,
        measure_step: steps,
        total_steps: steps,
        sec_k: 0,
        sec_from: u32::MAX,
        sec_c: 1.0,
        sec_s: 0.0,
        lyap: 0,
        lyap_from: u32::MAX,
    };
    let mut t = init_traj(&p, &sim, 1.0, 0.0, 0.0, 0.0);
    run_steps(&mut t, &p, &sim, 0, steps);
    (t.x, t.v)
}

fn ratios(method: u32) -> Vec<f64> {
    let t_end = 20.0;
    let dts = [0.08, 0.04, 0.02];
    let (xr, vr) = state_at(method, dts[2] / 64.0, t_end);
    let errs: Vec<f64> = dts
        .iter()
        .map(|&dt| {
            let (x, v) = state_at(method, dt, t_end);
            ((x - xr).powi(2) + (v - vr).powi(2)).sqrt()
        })
        .collect();
    eprintln!("method {method}: errors {errs:?}");
    errs.windows(2).map(|w| w[0] / w[1]).collect()
}

#[test]
fn rk4_is_fourth_order() {
    for r in ratios(METHOD_RK4) {
        assert!(
            (13.0..19.5).contains(&r),
            "RK4 error ratio {r}, want about 16"
        );
    }
}

#[test]
fn rk2_is_second_order() {
    for r in ratios(METHOD_RK2) {
        assert!((3.4..4.6).contains(&r), "RK2 error ratio {r}, want about 4");
    }
}
