//! Unit tests of the sliding phase fit (`kernels/phase_fit.rs`), driven by synthetic signals
//! sampled on the fit's own sample clock, in f64: exactness for pure cosines over the band and
//! for periodic non-harmonic signals, tracking of a frequency step, and x ≡ 0.

use duffsweep::kernels::ensemble::{init_traj, Sim, Traj};
use duffsweep::kernels::phase_fit::{fit_push, hermite, wrap_pi, TWO_PI};
use duffsweep::kernels::rhs::TrajParams;
use duffsweep::layout::{METHOD_RK4, MODEL_FORCED, MODEL_SELF_SUSTAINED, NFIT};
use std::f64::consts::PI;

fn params(omega: f64) -> TrajParams<f64> {
    TrajParams {
        phi0: 0.0,
        f0: 0.0,
        omega_drive: omega,
        q_inv: 0.1,
        beta: 0.0,
        omega2: 1.0,
        q2_inv: 0.0,
        j1: 0.0,
        j2: 0.0,
    }
}

fn sim(model: u32) -> Sim<f64> {
    Sim {
        model,
        method: METHOD_RK4,
        dt: 0.01,
        omega_lo: 0.05,
        omega_hi: 20.0,
        diverge_bound: 1e6,
        measure_step: u32::MAX,
        total_steps: u32::MAX,
    }
}

/// Feeds `signal` at the fit's sample times for `periods` basis periods; returns the trajectory,
/// the time of the last sample, and (time, rate) after every sample.
fn drive(
    model: u32,
    omega0: f64,
    signal: &dyn Fn(f64) -> f64,
    t_end: f64,
) -> (Traj<f64>, f64, Vec<(f64, f64)>) {
    let p = params(omega0);
    let s = sim(model);
    let mut t = init_traj(&p, &s, 0.0, 0.0, 0.0, 0.0);
    t.omega_hat = omega0;
    let mut time = 0.0;
    let mut hist = Vec::new();
    while time < t_end {
        let dts = TWO_PI / NFIT as f64 / t.omega_hat;
        time += dts;
        // One "step" per sample, ending at the sample (as `advance` does with s = 1).
        let ts = t.ring_get(
            duffsweep::layout::RING_T * NFIT as u32
                + duffsweep::kernels::phase_fit::time_slot(t.head, 0),
        ) + dts;
        fit_push(&mut t, &p, &s, signal(time), 0.0, 0.0, ts, 0.0, 0);
        hist.push((time, t.rate));
    }
    (t, time, hist)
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
        assert!((t.amp - a0).abs() < 1e-12, "ω = {w}: A = {}", t.amp);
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
fn harmonics_below_nfit_minus_one_are_exact_and_nfit_plus_minus_one_alias() {
    // NFIT samples per period integrate harmonics 2 … NFIT − 2 out exactly; harmonics
    // k ≡ ±1 (mod NFIT), first NFIT − 1 and NFIT + 1, alias onto the fundamental. The error is
    // bounded by their amplitudes and depends on where the samples fall (README, phase fit).
    assert_eq!(
        NFIT, 16,
        "the harmonics below are chosen for 16 samples per period"
    );
    let w = 0.7;
    let exact = move |s: f64| {
        let th = w * s;
        th.cos() + 0.2 * (7.0 * th + 0.3).cos() + 0.1 * (13.0 * th).sin() + 0.05 * (14.0 * th).cos()
    };
    let (t, time, _) = drive(MODEL_FORCED, w, &exact, 4.0 * TWO_PI / w);
    assert!((t.amp - 1.0).abs() < 1e-12, "A = {}", t.amp);
    assert!(wrap_pi(fit_phase(&t) - w * time).abs() < 1e-11);
    let (c15, c17) = (0.01, 0.004);
    let aliased = move |s: f64| {
        let th = w * s;
        th.cos() + c15 * (15.0 * th + 0.5).cos() + c17 * (17.0 * th).cos()
    };
    let (t, _, _) = drive(MODEL_FORCED, w, &aliased, 4.0 * TWO_PI / w);
    let err = (t.amp - 1.0).abs();
    assert!(
        err <= c15 + c17 + 1e-12,
        "aliasing error {err} above the bound"
    );
    assert!(err > 1e-4, "harmonics 15 and 17 do alias (error {err})");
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
