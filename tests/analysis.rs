//! Tests of `analysis/` (`duffsweep analyze`): every curve against something independent —
//! closed forms, the paper's numbers, dense sign-change scans, direct integration, a second
//! integrator, the weakly nonlinear limit.

use duffsweep::analysis::backbone;
use duffsweep::analysis::gap;
use duffsweep::analysis::hb::{self, ForcedParams, PhaseParams};
use duffsweep::analysis::multiple_scales::SlowFlow;
use duffsweep::analysis::periodic::{self, OrbitModel, OrbitParams};
use duffsweep::engine::decay::decay_of;
use duffsweep::engine::grid::inputs_at;
use duffsweep::models::{Input, Model};
use std::collections::BTreeMap;
use std::f64::consts::PI;

mod common;

fn fig2() -> PhaseParams {
    PhaseParams::self_sustained(1.0, 0.1, 0.1)
}

fn fig4() -> PhaseParams {
    PhaseParams {
        f0: 1.0,
        q_inv: 0.03,
        beta_tilde: 0.75 * 0.005,
        omega2: 1.3,
        q2_inv: 0.003 * 1.3,
        j1: 1e-4,
        j2: 1.0,
    }
}

fn grid(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| a + (b - a) * k as f64 / (n - 1) as f64)
        .collect()
}

/// Sign changes of f on a dense grid of (lo, hi].
fn sign_changes(f: &dyn Fn(f64) -> f64, lo: f64, hi: f64, n: usize) -> usize {
    let mut count = 0;
    let mut prev = f(lo);
    for k in 1..=n {
        let v = f(lo + (hi - lo) * k as f64 / n as f64);
        if v * prev < 0.0 {
            count += 1;
        }
        if v != 0.0 {
            prev = v;
        }
    }
    count
}

/// Rows at each requested parameter value.
fn per_grid(rows: &[hb::HbRow]) -> BTreeMap<u64, Vec<&hb::HbRow>> {
    let mut m: BTreeMap<u64, Vec<&hb::HbRow>> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.on_grid) {
        m.entry(r.param.to_bits()).or_default().push(r);
    }
    m
}

#[test]
fn hb_self_sustained_fig2_single_branch_with_tiny_residuals() {
    let g: Vec<f64> = (1..=99).map(|k| k as f64 * 0.01 * PI).collect();
    let rows = hb::phase_curves(&fig2(), &g, 0.01);
    assert!(rows.len() > 99, "adaptive points between the grid values");
    for r in &rows {
        assert!(r.residual < 1e-10, "{r:?}");
        assert!(r.frequency.is_finite() && r.amplitude > 0.0);
        assert!(r.stable, "phase control: stable along the whole curve");
        assert!(!r.fold);
    }
    let m = per_grid(&rows);
    assert_eq!(m.len(), 99);
    for (bits, rs) in &m {
        let phi0 = f64::from_bits(*bits);
        let p = fig2();
        let scan = sign_changes(&|w| p.scan_function(phi0, w), 1e-3, 6.0, 200_000);
        assert_eq!(rs.len(), 1, "φ0 = {phi0}");
        assert_eq!(scan, 1, "φ0 = {phi0}");
    }
    // π/2: force in phase with the velocity, A = Q f0 / Ω and Ω² = 1 + β̃ A².
    let r = m[&(0.5 * PI).to_bits()][0];
    assert!((r.frequency * r.amplitude - 10.0).abs() < 1e-10);
    assert!((r.frequency.powi(2) - 1.0 - 0.1 * r.amplitude.powi(2)).abs() < 1e-10);
}

#[test]
fn hb_forced_bistable_band_has_three_branches_and_an_unstable_middle() {
    let p = ForcedParams {
        f0: 1.0,
        q_inv: 0.1,
        beta_tilde: 0.1,
    };
    let g = grid(0.5, 3.5, 61);
    let rows = hb::forced_curves(&p, &g, 0.01);
    let mut folds: Vec<f64> = rows.iter().filter(|r| r.fold).map(|r| r.param).collect();
    folds.sort_by(|a, b| a.total_cmp(b));
    folds.dedup_by(|a, b| (*a - *b).abs() < 1e-9); // a fold ends one branch and starts the next
    assert_eq!(folds.len(), 2, "{folds:?}");
    let (f_lo, f_hi) = (folds[0].min(folds[1]), folds[0].max(folds[1]));
    for (bits, rs) in per_grid(&rows) {
        let w = f64::from_bits(bits);
        // Independent count: sign changes of the modulus equation in A.
        let scan = sign_changes(
            &|a| {
                let k = 1.0 - w * w + 0.1 * a * a;
                a * (k * k + 0.01 * w * w).sqrt() - 1.0
            },
            1e-6,
            20.0,
            200_000,
        );
        assert_eq!(rs.len(), scan, "Ω = {w}");
        let expect = if w > f_lo && w < f_hi { 3 } else { 1 };
        assert_eq!(rs.len(), expect, "Ω = {w}");
        let mut amps: Vec<(f64, bool)> = rs.iter().map(|r| (r.amplitude, r.stable)).collect();
        amps.sort_by(|a, b| a.0.total_cmp(&b.0));
        if amps.len() == 3 {
            assert!(amps[0].1 && !amps[1].1 && amps[2].1, "Ω = {w}: {amps:?}");
        } else {
            assert!(amps[0].1);
        }
        for r in rs {
            assert!(r.residual < 1e-10);
        }
    }
    // The eigenvalues cross zero at the folds: det of the slow-flow Jacobian vanishes there.
    for r in rows.iter().filter(|r| r.fold) {
        let e = p.slow_flow_eigenvalues(r.frequency, r.amplitude);
        let emax = e[0].re.max(e[1].re);
        assert!(emax.abs() < 1e-6, "{e:?}");
    }
}

#[test]
fn hb_coupled_fig4_all_roots_island_and_up_down_peak() {
    let p = fig4();
    let g: Vec<f64> = (1..=99).map(|k| k as f64 * 0.01 * PI).collect();
    let rows = hb::phase_curves(&p, &g, 0.01);
    for r in &rows {
        assert!(r.residual < 1e-10, "{r:?}");
        assert!(r.amplitude2.unwrap().is_finite() && r.psi2.unwrap().is_finite());
    }
    // Branch count = roots of the reduced polynomial = sign changes of the reduced function.
    for (bits, rs) in per_grid(&rows) {
        let phi0 = f64::from_bits(bits);
        let scan = sign_changes(&|w| p.scan_function(phi0, w), 1e-3, 4.0, 400_000);
        let poly = p.solve(phi0).len();
        assert_eq!(rs.len(), scan, "φ0 = {phi0}");
        assert_eq!(poly, scan, "φ0 = {phi0}");
    }
    // Folds: the windows [0.618, 1.113], [2.123, 2.579] and the up-down peak near 3.05–3.08.
    let mut folds: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter(|r| r.fold)
        .map(|r| (r.param, r.frequency, r.amplitude))
        .collect();
    folds.sort_by(|a, b| a.0.total_cmp(&b.0));
    folds.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-9);
    let at: Vec<f64> = folds.iter().map(|f| f.0).collect();
    let expect = [0.6184, 1.1128, 2.1232, 2.5794, 3.0470, 3.0811];
    assert_eq!(at.len(), expect.len(), "{at:?}");
    for (a, e) in at.iter().zip(expect) {
        assert!((a - e).abs() < 2e-4, "{at:?}");
    }
    // Every fold sits at Ω ≈ ω2.
    for f in &folds {
        assert!((f.1 - 1.3).abs() < 0.02, "{folds:?}");
    }
    // The island: the branch over the peak (Ω up to ≈ 1.61), cut off by folds at both ends.
    let mut by_branch: BTreeMap<usize, Vec<&hb::HbRow>> = BTreeMap::new();
    for r in &rows {
        by_branch.entry(r.branch).or_default().push(r);
    }
    let island = by_branch
        .values()
        .find(|b| b.iter().any(|r| r.frequency > 1.6))
        .expect("a branch over the peak");
    assert!(island.first().unwrap().fold && island.last().unwrap().fold);
    assert!(island.iter().all(|r| r.stable));
    // The up-down peak: a fold pair on the low-amplitude branch (A < 2) near φ0 ≈ 3.05.
    let low: Vec<&(f64, f64, f64)> = folds.iter().filter(|f| f.2 < 2.0).collect();
    assert_eq!(low.len(), 2);
    // Inferred stability alternates along the curve.
    let stab: Vec<bool> = by_branch.values().map(|b| b[b.len() / 2].stable).collect();
    assert_eq!(stab, vec![true, false, true, false, true, false, true]);
}

#[test]
fn hb_coupled_under_the_omega2_q2_reading_has_the_papers_plateau() {
    // ω2 Q2⁻¹ = 0.003 (the coefficient of eqs. (algebres)) instead of ω2⁻¹ Q2⁻¹ = 0.003.
    let p = PhaseParams {
        q2_inv: 0.003 / 1.3,
        ..fig4()
    };
    let g: Vec<f64> = (1..=99).map(|k| k as f64 * 0.01 * PI).collect();
    let rows = hb::phase_curves(&p, &g, 0.01);
    let mut folds: Vec<f64> = rows.iter().filter(|r| r.fold).map(|r| r.param).collect();
    folds.sort_by(|a, b| a.total_cmp(b));
    folds.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    assert_eq!(folds.len(), 4, "{folds:?}");
    assert!(
        (folds[0] - 0.612).abs() < 2e-3 && (folds[1] - 2.586).abs() < 2e-3,
        "{folds:?}"
    );
    // The preexisting solution (lowest Ω at each φ0) stays at Ω ≈ ω2 over the whole window.
    for (bits, rs) in per_grid(&rows) {
        let phi0 = f64::from_bits(bits);
        if phi0 > 0.7 && phi0 < 2.5 {
            assert_eq!(rs.len(), 3, "φ0 = {phi0}");
            let wmin = rs.iter().map(|r| r.frequency).fold(f64::INFINITY, f64::min);
            assert!((wmin - 1.3).abs() < 4e-3, "φ0 = {phi0}: {wmin}");
        }
    }
}

#[test]
fn multiple_scales_stationary_point_and_trajectory() {
    let sf = SlowFlow {
        phi0: 5.0 * PI / 6.0,
        f0: 1.0,
        q_inv: 0.1,
        beta_tilde: 0.1,
    };
    let (w, a) = sf.stationary();
    assert!((w - (2.25 + 3f64.sqrt() / 20.0)).abs() < 1e-12, "{w}");
    assert!((a - 5.0).abs() < 1e-12, "{a}");
    // Closed form vs RK4 on (sfinss) from (A, Ω) = (1, 1) at τ = 1.
    let taus = [2.0, 5.0, 20.0, 80.0];
    let cf = sf.trajectory(1.0, 1.0, 1.0, &taus);
    let (mut tau, mut aa, mut ww) = (1.0f64, 1.0f64, 0.0f64);
    let h = 1e-3;
    let mut k = 0;
    while k < taus.len() {
        if (tau - taus[k]).abs() < 1e-9 {
            assert!((cf[k].amplitude - aa).abs() < 1e-9, "τ {tau}");
            assert!(
                (cf[k].frequency - (1.0 + ww)).abs() < 1e-9,
                "τ {tau}: {} {}",
                cf[k].frequency,
                1.0 + ww
            );
            k += 1;
            continue;
        }
        let f = |t: f64, a: f64, w: f64| sf.rhs(t, a, w);
        let (k1a, k1w) = f(tau, aa, ww);
        let (k2a, k2w) = f(tau + h / 2.0, aa + h / 2.0 * k1a, ww + h / 2.0 * k1w);
        let (k3a, k3w) = f(tau + h / 2.0, aa + h / 2.0 * k2a, ww + h / 2.0 * k2w);
        let (k4a, k4w) = f(tau + h, aa + h * k3a, ww + h * k3w);
        aa += h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a);
        ww += h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
        tau = ((tau + h) * 1e6).round() / 1e6;
    }
    // And the trajectory approaches the equilibrium (A exponentially, Ω as 1/τ).
    let far = sf.trajectory(1.0, 1.0, 1.0, &[1e3, 1e5]);
    assert!((far[1].amplitude - 5.0).abs() < 1e-9);
    let (d3, d5) = ((far[0].frequency - w).abs(), (far[1].frequency - w).abs());
    assert!(d5 < 1e-3 && (d3 / d5 - 100.0).abs() < 1.0, "{d3} {d5}");
}

#[test]
fn gap_estimate_reproduces_the_papers_nu() {
    let (nu, err) = gap::nu_estimate(63.7, 0.8, 0.16, 0.2, 0.0, 0.01);
    assert!((nu - 10.8).abs() < 0.05, "{nu}");
    assert!((err - 0.2).abs() < 0.03, "{err}");
    // Consistency with the curve: with Q2⁻¹ = 0 and this ν the gap is ΔΩ wide (large-Q2 limit).
    let (lo, hi) = gap::gap_interval(63.7, 0.0, 0.16, nu).unwrap();
    assert!(((hi - lo) - 0.8).abs() < 0.01, "{lo} {hi}");
    assert!((gap::sin_phi0(lo, 63.7, 0.0, 0.16, nu) - 1.0).abs() < 1e-9);
    assert!((gap::sin_phi0(hi, 63.7, 0.0, 0.16, nu) - 1.0).abs() < 1e-9);
    assert!(gap::sin_phi0(63.7 + 0.1, 63.7, 0.0, 0.16, nu) > 1.0);
    assert!(gap::sin_phi0(63.7 + 1.0, 63.7, 0.0, 0.16, nu) < 1.0);
}

#[test]
fn backbone_fit_recovers_parameters_and_matches_hb_at_high_q() {
    let (a1, w1) = (0.064, 46.0);
    let w: Vec<f64> = grid(50.0, 70.0, 40);
    let amp: Vec<f64> = w
        .iter()
        .map(|&x| a1 * ((x / w1).powi(2) - 1.0).sqrt())
        .collect();
    let f = backbone::fit(&w, &amp).unwrap();
    assert!(
        (f.a1 - a1).abs() < 1e-9 && (f.omega1 - w1).abs() < 1e-7,
        "{f:?}"
    );
    // With deterministic "noise" of 0.015 the estimates stay within 4 standard errors.
    let noisy: Vec<f64> = amp
        .iter()
        .enumerate()
        .map(|(i, a)| a + 0.015 * ((i as f64 * 2.399).sin()))
        .collect();
    let f = backbone::fit(&w, &noisy).unwrap();
    assert!(f.a1_err > 0.0 && f.omega1_err > 0.0);
    // Points that do not determine a1 and ω1 apart are refused, not given errors of 0: all at
    // one Ω, and on a line A ∝ Ω through the origin (where the fit runs off to a1, ω1 → 0).
    let one_omega = backbone::fit(&[1.7; 5], &[1.0, 1.1, 0.9, 1.05, 0.95]).unwrap_err();
    assert!(one_omega.contains("at one Ω"), "{one_omega}");
    let locked = backbone::fit(&[1.7, 1.7 + 1e-7, 1.7 - 2e-7], &[1.0, 4.4, 0.5]).unwrap_err();
    assert!(locked.contains("at one Ω"), "{locked}");
    let line: Vec<f64> = w.iter().map(|&x| 2.0 * x).collect();
    let on_line = backbone::fit(&w, &line).unwrap_err();
    assert!(on_line.contains("do not determine"), "{on_line}");
    assert!((f.a1 - a1).abs() < 4.0 * f.a1_err, "{f:?}");
    assert!((f.omega1 - w1).abs() < 4.0 * f.omega1_err, "{f:?}");
    // The HB peak (φ0 = π/2) lies on the backbone: Ω² = 1 + β̃A² exactly.
    let p = PhaseParams::self_sustained(1.0, 1e-3, 0.1);
    let s = p.solve(0.5 * PI)[0];
    assert!((backbone::amplitude(s.frequency, 0.1).unwrap() - s.amplitude).abs() < 1e-9);
}

fn orbit_params(model: OrbitModel, q_inv: f64, beta: f64, f0: f64) -> OrbitParams {
    common::orbit_params(model, f0, q_inv, beta, 0.0039, 2048)
}

#[test]
fn periodic_weakly_nonlinear_agrees_with_hb_and_closes() {
    // Q⁻¹ = 0.01, β̃ = 1e-4, f0 = 0.01: first-harmonic balance is accurate.
    let p = orbit_params(OrbitModel::SelfSustained, 0.01, 4e-4 / 3.0, 0.01);
    let g = grid(0.2 * PI, 0.8 * PI, 7);
    let rows = periodic::curves(&p, &g, 0.05);
    let hbp = PhaseParams::self_sustained(0.01, 0.01, 1e-4);
    let on: Vec<_> = rows.iter().filter(|r| r.on_grid).collect();
    assert_eq!(on.len(), 7);
    for r in on {
        let h = hbp.solve(r.param)[0];
        let o = &r.orbit;
        assert!(
            (o.frequency / h.frequency - 1.0).abs() < 1e-4,
            "{} {}",
            o.frequency,
            h.frequency
        );
        assert!(
            (o.amplitude / h.amplitude - 1.0).abs() < 1e-3,
            "{} {}",
            o.amplitude,
            h.amplitude
        );
        assert!((o.phase_lag - r.param).abs() < 1e-9);
        assert!(o.residual < 1e-9);
        // Re-integrated over one period with an independent integrator (RK4, kernels' rhs, f64).
        let closure = rk4_closure(&p, o.frequency, o.y0);
        assert!(closure < 1e-9, "closure {closure:e}");
    }
}

/// |y(T) − y(0)| for the forced equation at Ω by classical RK4 with 40000 steps.
fn rk4_closure(p: &OrbitParams, omega: f64, y0: [f64; 4]) -> f64 {
    let n = 40_000;
    let h = 2.0 * PI / omega / n as f64;
    let acc =
        |t: f64, x: f64, v: f64| p.f0 * (omega * t).cos() - p.q_inv * v - x - p.beta * x * x * x;
    let (mut x, mut v) = (y0[0], y0[1]);
    for k in 0..n {
        let t = k as f64 * h;
        let (k1x, k1v) = (v, acc(t, x, v));
        let (k2x, k2v) = (
            v + 0.5 * h * k1v,
            acc(t + 0.5 * h, x + 0.5 * h * k1x, v + 0.5 * h * k1v),
        );
        let (k3x, k3v) = (
            v + 0.5 * h * k2v,
            acc(t + 0.5 * h, x + 0.5 * h * k2x, v + 0.5 * h * k2v),
        );
        let (k4x, k4v) = (v + h * k3v, acc(t + h, x + h * k3x, v + h * k3v));
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    (x - y0[0]).hypot(v - y0[1])
}

#[test]
fn periodic_forced_floquet_stability_flips_at_the_hb_folds_when_weakly_nonlinear() {
    // Weak nonlinearity (β̃A² ≈ 0.09) but a real bistable band, Ω ∈ [≈1.018, ≈1.041]:
    // Q⁻¹ = 0.01, β̃ = 0.01, f0 = 0.03.
    let p = orbit_params(OrbitModel::Forced, 0.01, 4.0 / 3.0 * 0.01, 0.03);
    let hp = ForcedParams {
        f0: 0.03,
        q_inv: 0.01,
        beta_tilde: 0.01,
    };
    let g = grid(0.99, 1.06, 15);
    let hb_rows = hb::forced_curves(&hp, &g, 0.005);
    let mut hb_folds: Vec<f64> = hb_rows.iter().filter(|r| r.fold).map(|r| r.param).collect();
    hb_folds.sort_by(|a, b| a.total_cmp(b));
    hb_folds.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let rows = periodic::curves(&p, &g, 0.02);
    let mut folds: Vec<f64> = rows.iter().filter(|r| r.fold).map(|r| r.param).collect();
    folds.sort_by(|a, b| a.total_cmp(b));
    folds.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    assert_eq!(hb_folds.len(), 2, "{hb_folds:?}");
    assert_eq!(folds.len(), 2, "{folds:?}");
    for (a, b) in folds.iter().zip(&hb_folds) {
        assert!(
            (a - b).abs() < 2e-4,
            "periodic {folds:?} vs hb {hb_folds:?}"
        );
    }
    // Stability changes exactly at the folds: a multiplier crosses 1 there.
    for r in rows.iter().filter(|r| r.fold) {
        let m = r.orbit.floquet.iter().map(|m| m.norm()).fold(0.0, f64::max);
        assert!((m - 1.0).abs() < 1e-5, "{m}");
    }
    // Between the folds: three orbits, the middle one unstable.
    let mid = 0.5 * (folds[0] + folds[1]);
    let near: Vec<_> = rows
        .iter()
        .filter(|r| r.on_grid && (r.param - mid).abs() < 0.25 * (folds[1] - folds[0]))
        .collect();
    assert!(!near.is_empty());
    for w in near.iter().map(|r| r.param) {
        let mut at: Vec<_> = rows.iter().filter(|r| r.on_grid && r.param == w).collect();
        at.sort_by(|a, b| a.orbit.amplitude.total_cmp(&b.orbit.amplitude));
        assert_eq!(at.len(), 3);
        assert!(at[0].stable && !at[1].stable && at[2].stable);
    }
}

#[test]
fn periodic_leaves_out_fixed_points_of_the_discrete_map_that_are_not_orbits() {
    // Forced, f0 = 30, Ω = 0.25: with 4096 steps per period the shooting map has a fixed point
    // with v0 ≈ −4.5e4 and |x| up to 416 (about 8 steps per fast oscillation), which the
    // continuation over Ω = 0.2…0.6 reaches; it is no orbit of the equations (16,384 steps do not
    // find it), and with twice the steps it does not close. A resolved orbit at the same Ω does.
    let p = OrbitParams {
        steps: 4096,
        ..orbit_params(OrbitModel::Forced, 0.1, 4.0 / 3.0 * 0.1, 30.0)
    };
    let f = |z: &nalgebra::DVector<f64>| p.eval(z);
    let spurious = duffsweep::analysis::continuation::solve_at(
        &f,
        &nalgebra::DVector::from_vec(vec![0.25, -74.53083206494, -44835.15086845]),
        1e-12,
    )
    .expect("the discrete map's fixed point converges");
    let (res, _) = p.eval(&spurious).unwrap();
    assert!(
        res.amax() < 1e-6,
        "a fixed point at 4096 steps: {}",
        res.amax()
    );
    let c = p.closure_refined(&spurious);
    assert!(c > 1e-3, "does not close with 8192 steps: {c:e}");
    let good = duffsweep::analysis::continuation::solve_at(
        &f,
        &nalgebra::DVector::from_vec(vec![0.25, 4.692238445948, -1.496223606019]),
        1e-12,
    )
    .expect("the resolved orbit converges");
    let c = p.closure_refined(&good);
    assert!(c < 1e-9, "a resolved orbit closes: {c:e}");
    assert!(periodic::RESOLVED_TOL > 1e3 * c && periodic::RESOLVED_TOL < 1e-3);
    // And the independent RK4 agrees that it is an orbit.
    let o = p.orbit(&good);
    assert!(rk4_closure(&p, 0.25, o.y0) < 1e-6 * (1.0 + o.peak));
}

#[test]
fn periodic_extra_seeds_find_the_orbits_harmonic_balance_misses() {
    // Forced, f0 = 10 (strongly anharmonic), Ω = 0.4: inside a superharmonic fold pair
    // (0.3960, 0.4032) there are three orbits, but harmonic balance has one root, so at this
    // single value the shooting finds one. A start that a sweep sent to the other stable orbit
    // (x0 = v0 = −10) finds it.
    let p = orbit_params(OrbitModel::Forced, 0.1, 0.1 / 0.75, 10.0);
    let (plain, _) = periodic::curves_checked(&p, &[0.4], 0.05);
    assert_eq!(plain.len(), 1);
    assert!((plain[0].orbit.amplitude - 3.955889).abs() < 1e-5);
    let seed = periodic::ExtraSeed::Start {
        omega: 0.4,
        y0: [-10.0, -10.0, 0.0, 0.0],
    };
    let (rows, _) = periodic::curves_seeded(&p, &[0.4], 0.05, &[seed]);
    assert_eq!(rows.len(), 2, "{rows:?}");
    let new = rows
        .iter()
        .find(|r| (r.orbit.amplitude - 3.955889).abs() > 1e-3)
        .unwrap();
    assert!(
        (new.orbit.amplitude - 3.393391).abs() < 1e-5,
        "{:?}",
        new.orbit
    );
    assert!(new.stable && new.orbit.residual < 1e-10);
    assert!(rk4_closure(&p, 0.4, new.orbit.y0) < 1e-9);
    // A seed at a known orbit adds nothing; one of another model's kind is ignored.
    let again = periodic::ExtraSeed::Start {
        omega: 0.4,
        y0: plain[0].orbit.y0,
    };
    let other = periodic::ExtraSeed::Measured {
        phi0: 0.4,
        frequency: 1.0,
        amplitude: 1.0,
    };
    assert_eq!(
        periodic::curves_seeded(&p, &[0.4], 0.05, &[seed, again, other])
            .0
            .len(),
        2
    );
    // Phase control: the coupled island state as a sweep measured it (φ0 = 0.7, f32) converges
    // to the exact island orbit.
    let c = OrbitParams {
        steps: 4096,
        ..orbit_params(OrbitModel::Coupled, 0.03, 0.005, 1.0)
    };
    let z = c
        .converge_seed(&periodic::ExtraSeed::Measured {
            phi0: 0.7,
            frequency: 1.371864,
            amplitude: 15.5761,
        })
        .expect("the island seed converges");
    let o = c.orbit(&z);
    assert!((o.frequency - 1.3718642094).abs() < 1e-8, "{o:?}");
    assert!((o.amplitude2.unwrap() - 137.00415).abs() < 1e-3, "{o:?}");
}

#[test]
fn closed_loop_decay_rates_match_floquet_and_the_weakly_nonlinear_limit() {
    // Forced (the fit only measures): λ is the orbit's Floquet exponent ln|μ|/T, here −Q⁻¹/2
    // (a complex pair, Liouville), on both stable orbits at f0 = 10, Ω = 0.4.
    let p = orbit_params(OrbitModel::Forced, 0.1, 0.1 / 0.75, 10.0);
    let seed = periodic::ExtraSeed::Start {
        omega: 0.4,
        y0: [-10.0, -10.0, 0.0, 0.0],
    };
    let (rows, _) = periodic::curves_seeded(&p, &[0.4], 0.05, &[seed]);
    assert_eq!(rows.len(), 2);
    for r in &rows {
        let mu = r.orbit.floquet.iter().map(|m| m.norm()).fold(0.0, f64::max);
        let floquet = mu.ln() / (2.0 * PI / 0.4);
        let y = r.orbit.y0;
        let cfg = duffsweep::config::SweepBuilder::new(Model::Forced)
            .value(Input::F0, 10.0)
            .value(Input::OmegaDrive, 0.4)
            .value(Input::X0, y[0])
            .value(Input::V0, y[1])
            .dt(0.01)
            .t_end(600.0)
            .t_measure(300.0)
            .build()
            .unwrap();
        let d = decay_of(&cfg, &inputs_at(&cfg, 0), 1e-6, 3000.0);
        assert!(
            (d.rate - floquet).abs() < 0.02 * floquet.abs(),
            "λ {} vs Floquet {floquet} ({d:?})",
            d.rate
        );
    }
    // Self-sustained, weakly nonlinear (Q⁻¹ = 0.01, β̃ = 1e-4, f0 = 0.01): the amplitude relaxes
    // at Q⁻¹/2, dA/dt = −(Q⁻¹/2)A + (f0/2) sin φ0.
    let cfg = {
        duffsweep::config::SweepBuilder::new(Model::SelfSustained)
            .values(Input::Phi0, [0.3 * PI, 0.5 * PI, 0.7 * PI])
            .value(Input::QInv, 0.01)
            .value(Input::F0, 0.01)
            .beta_tilde([1e-4])
            .t_end(3000.0)
            .build()
            .unwrap()
    };
    for i in 0..3 {
        let d = decay_of(&cfg, &inputs_at(&cfg, i), 1e-6, 4000.0);
        assert!((d.rate + 0.005).abs() < 5e-5, "{d:?}");
    }
    // Fig. 2 set: every state stable (the paper's claim), the slowest at φ0 = 0.01π (λ ≈ −8e-4,
    // the slow settling the README describes).
    let cfg = {
        duffsweep::config::SweepBuilder::new(Model::SelfSustained)
            .values(Input::Phi0, [0.01 * PI, 0.5 * PI, 0.99 * PI])
            .build()
            .unwrap()
    };
    let rates: Vec<f64> = (0..3)
        .map(|i| decay_of(&cfg, &inputs_at(&cfg, i), 1e-6, 6000.0).rate)
        .collect();
    assert!(rates.iter().all(|&r| r < 0.0), "{rates:?}");
    assert!((-1e-3..-7e-4).contains(&rates[0]), "{rates:?}");
}

#[test]
fn a_large_orbit_is_found_at_a_single_phi0() {
    // f0 = 10, φ0 = π/2: harmonic balance's seed (Ω = 5.668, A = 17.64) is 2 % off the exact
    // orbit, outside plain Newton's reach; damped Newton finds it alone, the same orbit that
    // continuation from φ0 = 0.6π reaches (0.6π first: the trace starts at the first seed, and
    // the seed at π/2 then joins it as a point already traced).
    let p = OrbitParams {
        steps: 4096,
        ..orbit_params(OrbitModel::SelfSustained, 0.1, 4.0 / 3.0 * 0.1, 10.0)
    };
    let (alone, dropped) = periodic::curves_checked(&p, &[0.5 * PI], 0.05);
    assert_eq!((alone.len(), dropped), (1, 0), "{alone:?}");
    let (traced, _) = periodic::curves_checked(&p, &[0.6 * PI, 0.5 * PI], 0.05);
    let at = traced.iter().find(|r| r.param == 0.5 * PI).unwrap();
    let (a, b) = (&alone[0].orbit, &at.orbit);
    assert!(
        (a.frequency - b.frequency).abs() < 1e-9 * b.frequency,
        "{a:?} {b:?}"
    );
    assert!(
        (a.amplitude - b.amplitude).abs() < 1e-9 * b.amplitude,
        "{a:?} {b:?}"
    );
    assert!((a.frequency - 5.68535).abs() < 1e-5 && (a.amplitude - 17.2920).abs() < 1e-4);
}

#[test]
fn next_to_a_fold_the_inferred_stable_island_is_unstable_under_the_closed_loop() {
    // Fig. 4 as printed, φ0 = 0.626 (the island's fold is at 0.614): harmonic balance's fold
    // alternation calls the island orbit stable; started on it and kicked while still there,
    // the closed loop moves away (λ > 0). Away from folds the same test gives λ < 0 (plateau and
    // island at φ0 = 1.2 under the ω2Q2⁻¹ reading, see the README).
    let p = OrbitParams {
        steps: 4096,
        ..orbit_params(OrbitModel::Coupled, 0.03, 0.005, 1.0)
    };
    let (rows, _) = periodic::curves_checked(&p, &[0.626], 0.05);
    let island = rows
        .iter()
        .filter(|r| r.stable)
        .max_by(|a, b| a.orbit.frequency.total_cmp(&b.orbit.frequency))
        .unwrap();
    assert!(
        (island.orbit.frequency - 1.32699).abs() < 1e-4,
        "{:?}",
        island.orbit
    );
    let y = island.orbit.y0;
    let cfg = duffsweep::config::SweepBuilder::new(Model::Coupled)
        .value(Input::Phi0, 0.626)
        .value(Input::X0, y[0])
        .value(Input::V0, y[1])
        .value(Input::X2_0, y[2])
        .value(Input::V2_0, y[3])
        .dt(0.01)
        .t_end(300.0)
        .t_measure(50.0)
        .build()
        .unwrap();
    let d = decay_of(&cfg, &inputs_at(&cfg, 0), 1e-6, 3000.0);
    assert!(d.rate > 3e-4, "{d:?}");
}
