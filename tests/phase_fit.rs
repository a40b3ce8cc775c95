//! Unit tests of the sliding phase fit (`kernels/phase_fit.rs`), driven by synthetic signals
//! stepped through the fit's own clock (`ensemble::sample_clock`, the slot integrals included),
//! in f64: exactness for pure cosines over the band and for periodic non-harmonic signals with
//! harmonics up to and beyond NFIT, the quadrature's order, tracking of a frequency step, and
//! x ≡ 0.

use duffsweep::engine::setup::init_traj;
use duffsweep::kernels::ensemble::{sample_clock, Sim, Traj};
use duffsweep::kernels::phase_fit::{hermite, wrap_pi, TWO_PI};
use duffsweep::kernels::rhs::TrajParams;
use duffsweep::kernels::stepper::{advance_phasor, Mech};
use duffsweep::layout::{METHOD_RK4, MODEL_FORCED, MODEL_SELF_SUSTAINED, NFIT};
use std::f64::consts::PI;

fn params(omega: f64) -> TrajParams<f64> {
    TrajParams {
        phi0: 0.0,
        f0: 0.0,
        omega_drive: omega,
        alpha: 1.0,
        q_inv: 0.1,
        beta: 0.0,
        omega2: 1.0,
        q2_inv: 0.0,
        j1: 0.0,
        j2: 0.0,
    }
}

fn sim(model: u32, dt: f64) -> Sim<f64> {
    Sim {
        model,
        method: METHOD_RK4,
        dt,
        omega_lo: 0.05,
        omega_hi: 20.0,
        diverge_bound: 1e6,
        measure_step: u32::MAX,
        total_steps: u32::MAX,
        sec_k: 0,
        sec_from: u32::MAX,
        sec_c: 1.0,
        sec_s: 0.0,
        lyap: 0,
        lyap_from: u32::MAX,
    }
}

/// The fit's time step in these tests (the quadrature error is O(dt⁴)).
const DT: f64 = 1e-3;

/// Steps `signal` (x; v by central difference) through the fit's clock with step `dt` until
/// `t_end`; returns the trajectory, the time of the last slot boundary, and (time, rate) at
/// every boundary.
fn drive_dt(
    model: u32,
    omega0: f64,
    signal: &dyn Fn(f64) -> f64,
    t_end: f64,
    dt: f64,
) -> (Traj<f64>, f64, Vec<(f64, f64)>) {
    let p = params(omega0);
    let s = sim(model, dt);
    let mut t = init_traj(&p, &s, 0.0, 0.0, 0.0, 0.0);
    t.omega_hat = omega0;
    (t.rc, t.rs) = ((0.5 * omega0 * dt).cos(), (0.5 * omega0 * dt).sin());
    let h = 1e-5;
    let mech = |time: f64| Mech {
        x: signal(time),
        v: (signal(time + h) - signal(time - h)) / (2.0 * h),
        x2: 0.0,
        v2: 0.0,
    };
    let mut hist = Vec::new();
    let mut last = 0.0;
    let mut step = 0u32;
    let mut m0 = mech(0.0);
    while (step as f64) * dt < t_end {
        let time = step as f64 * dt;
        let m1 = mech(time + dt);
        let (head, u_old, du) = (t.head, t.u, t.omega_hat * dt * NFIT as f64 / TWO_PI);
        // The force phasor advances as in `step_traj` (the slot integrals run against it).
        let (cd0, sd0) = (t.cd, t.sd);
        (t.cd, t.sd) = advance_phasor(cd0, sd0, t.rc, t.rs);
        sample_clock(&mut t, &p, &s, m0, m1, cd0, sd0, step);
        t.nloc += 1;
        if t.head != head {
            // One boundary per step at these step sizes, at fraction (1 − u_old)/du.
            last = time + (1.0 - u_old) / du * dt;
            hist.push((last, t.rate));
        }
        m0 = m1;
        step += 1;
    }
    (t, last, hist)
}

fn drive(
    model: u32,
    omega0: f64,
    signal: &dyn Fn(f64) -> f64,
    t_end: f64,
) -> (Traj<f64>, f64, Vec<(f64, f64)>) {
    drive_dt(model, omega0, signal, t_end, DT)
}

/// Phase of x's fundamental at the last sample, from the fit: θ − β.
fn fit_phase(t: &Traj<f64>) -> f64 {
    wrap_pi(TWO_PI / NFIT as f64 * t.head as f64 - t.beta_prev)
}

#[test]
fn exact_for_pure_cosines_across_the_band() {
    for &w in &[0.2, 0.45, 1.0, 2.5, 5.0] {
        let (a0, th0) = (1.7, 0.3);
        let sig = move |s: f64| a0 * (w * s + th0).cos();
        let (t, time, _) = drive(MODEL_FORCED, w, &sig, 3.0 * TWO_PI / w);
        // Quadrature error O((ω dt)⁴): 2e-12 at ω = 5, dt = 1e-3.
        assert!((t.amp - a0).abs() < 1e-11, "ω = {w}: A = {}", t.amp);
        let want = wrap_pi(w * time + th0);
        assert!(
            wrap_pi(fit_phase(&t) - want).abs() < 1e-11,
            "ω = {w}: phase {} vs {want}",
            fit_phase(&t)
        );
        assert!((t.rate - w).abs() < 1e-11 * w, "ω = {w}: rate {}", t.rate);
    }
}

#[test]
fn exact_fundamental_of_periodic_non_harmonic_signals() {
    let w = 1.3;
    let sig = move |s: f64| {
        let th = w * s - 0.8;
        th.cos() + 0.3 * (3.0 * th).cos() + 0.05 * (5.0 * th + 0.4).sin()
    };
    let (t, time, _) = drive(MODEL_FORCED, w, &sig, 4.0 * TWO_PI / w);
    assert!((t.amp - 1.0).abs() < 1e-12, "A = {}", t.amp);
    assert!(wrap_pi(fit_phase(&t) - (w * time - 0.8)).abs() < 1e-11);
}

#[test]
fn every_harmonic_integrates_out_including_nfit_plus_minus_one() {
    // One sample per slot would alias harmonics NFIT ± 1, 2·NFIT ± 1 onto the fundamental
    // (an error up to their amplitudes, 0.024 here); the slot integrals do not.
    let w = 0.7;
    let sig = move |s: f64| {
        let th = w * s;
        th.cos()
            + 0.2 * (7.0 * th + 0.3).cos()
            + 0.1 * (13.0 * th).sin()
            + 0.01 * (15.0 * th + 0.5).cos()
            + 0.008 * (17.0 * th).cos()
            + 0.004 * (31.0 * th + 1.1).sin()
            + 0.002 * (33.0 * th).cos()
    };
    let (t, time, _) = drive(MODEL_FORCED, w, &sig, 4.0 * TWO_PI / w);
    assert!((t.amp - 1.0).abs() < 1e-11, "A = {}", t.amp);
    assert!(wrap_pi(fit_phase(&t) - w * time).abs() < 1e-11);
}

#[test]
fn quadrature_error_is_fourth_order_in_dt() {
    // A strongly anharmonic periodic signal (harmonics up to 9 with slowly falling amplitudes):
    // the fitted amplitude's error falls about 16× or more when dt halves.
    let w = 1.1;
    let sig = move |s: f64| {
        let th = w * s;
        (1..=9)
            .step_by(2)
            .map(|k| (k as f64 * th + 0.1 * k as f64).cos() / (k * k) as f64)
            .sum::<f64>()
    };
    let want = 1.0;
    let err = |dt: f64| {
        let (t, _, _) = drive_dt(MODEL_FORCED, w, &sig, 3.0 * TWO_PI / w, dt);
        (t.amp - want).abs()
    };
    // Measured: 1.0e-9, 4.9e-11, 1.3e-12, 4.5e-14 at dt = 0.04, 0.02, 0.01, 0.005 (ratios 21,
    // 37, 30: fourth order, the constant depending on where the slot boundaries fall).
    let (e1, e2) = (err(0.02), err(0.01));
    let ratio = e1 / e2;
    assert!(e1 > 1e-11, "error at dt = 0.02 should be resolvable: {e1}");
    assert!(
        (12.0..64.0).contains(&ratio),
        "errors {e1:e}, {e2:e}: ratio {ratio}, want ≥ 16 (fourth order)"
    );
}

#[test]
fn locks_onto_the_signal_frequency_from_a_wrong_estimate() {
    // Self-sustained mode: Ω̂ follows the averaged advance rate of the fitted phase.
    let w = 1.6;
    let sig = move |s: f64| (w * s).cos();
    let (t, _, _) = drive(MODEL_SELF_SUSTAINED, 1.0, &sig, 80.0);
    assert!((t.omega_hat - w).abs() < 1e-9, "Ω̂ = {}", t.omega_hat);
    assert!((t.amp - 1.0).abs() < 1e-9);
}

#[test]
fn tracks_a_frequency_step_within_a_few_periods() {
    let (w1, w2, ts) = (1.0, 1.5, 60.0);
    let sig = move |s: f64| {
        let ph = if s < ts {
            w1 * s
        } else {
            w1 * ts + w2 * (s - ts)
        };
        ph.cos()
    };
    let (_, _, hist) = drive(MODEL_SELF_SUSTAINED, 1.0, &sig, ts + 12.0 * TWO_PI / w2);
    let before = hist.iter().rfind(|(s, _)| *s < ts).unwrap().1;
    assert!((before - w1).abs() < 1e-9, "before the step: {before}");
    let settle = ts + 5.0 * TWO_PI / w2;
    for &(s, r) in hist.iter().filter(|(s, _)| *s > settle) {
        assert!((r - w2).abs() < 1e-3 * w2, "t = {s}: rate {r}, want {w2}");
    }
}

#[test]
fn zero_signal_free_runs_without_nan() {
    let sig = |_s: f64| 0.0;
    let (t, _, hist) = drive(MODEL_SELF_SUSTAINED, 1.0, &sig, 50.0);
    assert!(hist.iter().all(|(_, r)| r.is_finite()));
    assert_eq!(t.amp, 0.0);
    assert!((t.omega_hat - 1.0).abs() < 1e-12, "Ω̂ = {}", t.omega_hat);
    assert!(t.cd.is_finite() && t.sd.is_finite());
}

#[test]
fn hermite_is_exact_for_cubics() {
    let f = |s: f64| 0.3 - 1.2 * s + 0.7 * s * s + 2.1 * s * s * s;
    let df = |s: f64| -1.2 + 1.4 * s + 6.3 * s * s;
    let (t0, h) = (0.4, 0.25);
    for k in 0..=10 {
        let s = k as f64 / 10.0;
        let got = hermite(s, h, f(t0), df(t0), f(t0 + h), df(t0 + h));
        assert!((got - f(t0 + s * h)).abs() < 1e-14);
    }
}

#[test]
fn wrap_pi_lands_in_the_half_open_interval() {
    for k in -40..=40 {
        let a = k as f64 * 0.37 * PI;
        let w = wrap_pi(a);
        assert!(w > -PI && w <= PI + 1e-15, "{a} -> {w}");
        assert!(((a - w) / TWO_PI - ((a - w) / TWO_PI).round()).abs() < 1e-12);
    }
    assert_eq!(wrap_pi(PI), PI);
    assert!((wrap_pi(-PI) - PI).abs() < 1e-15);
}
