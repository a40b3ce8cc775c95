//! Poincaré sections recorded in the kernels (`sweep --sections`), against things independent of
//! them: the exact periodic orbit of `analysis::periodic` at the section's drive phase (f64, to
//! 1e-8), the order of the interpolant (halving dt), a period-2 orbit found by shooting over two
//! drive periods (`--period-multiple 2`), and the GPU (lavapipe) against the CPU f32 twin.

mod common;

use duffsweep::analysis::periodic::{self, OrbitModel, OrbitParams};
use duffsweep::config::{Precision, Sections, SweepBuilder, SweepConfig};
use duffsweep::engine::cpu;
use duffsweep::engine::grid::chunk_inputs;
use duffsweep::engine::observables::{section_points, SectionPoint};
use duffsweep::models::{Input, Model};
use std::f64::consts::PI;

/// The double-well forced oscillator of the showcase: α = −1, β = 1, Q⁻¹ = 0.3, Ω = 1.2.
fn double_well(f0: f64, multiple: usize) -> OrbitParams {
    OrbitParams {
        model: OrbitModel::Forced,
        f0,
        alpha: -1.0,
        multiple,
        q_inv: 0.3,
        beta: 1.0,
        omega2: 1.3,
        q2_inv: 0.0039,
        j1: 0.0,
        j2: 0.0,
        steps: 4096,
    }
}

/// A forced f64 sweep of one start (x0, v0) with K sections at phase ψ over the last K periods.
fn strobe_config(
    op: &OrbitParams,
    omega: f64,
    y0: [f64; 2],
    dt: f64,
    k: u32,
    psi: f64,
) -> SweepConfig {
    let t_end = 300.0;
    let mut cfg = SweepBuilder::new(Model::Forced)
        .value(Input::F0, op.f0)
        .value(Input::Alpha, op.alpha)
        .value(Input::QInv, op.q_inv)
        .value(Input::Beta, op.beta)
        .value(Input::OmegaDrive, omega)
        .value(Input::X0, y0[0])
        .value(Input::V0, y0[1])
        .dt(dt)
        .t_end(t_end)
        .t_measure(50.0)
        .precision(Precision::F64)
        .build()
        .unwrap();
    cfg.sections = Some(Sections {
        k,
        phase: psi,
        t_transient: t_end - (k as f64 + 1.0) * 2.0 * PI / omega,
    });
    cfg
}

/// The orbit's state a time `tau` after y0 (classical RK4, 20,000 steps: error ~1e-15).
fn flow(op: &OrbitParams, omega: f64, y0: [f64; 2], tau: f64) -> [f64; 2] {
    let f = |t: f64, y: [f64; 2]| {
        [
            y[1],
            op.f0 * (omega * t).cos() - op.q_inv * y[1] - op.alpha * y[0] - op.beta * y[0].powi(3),
        ]
    };
    let n = 20_000;
    let h = tau / n as f64;
    let mut y = y0;
    for i in 0..n {
        let t = i as f64 * h;
        let ax = |a: [f64; 2], s: f64, k: [f64; 2]| [a[0] + s * k[0], a[1] + s * k[1]];
        let k1 = f(t, y);
        let k2 = f(t + h / 2.0, ax(y, h / 2.0, k1));
        let k3 = f(t + h / 2.0, ax(y, h / 2.0, k2));
        let k4 = f(t + h, ax(y, h, k3));
        for c in 0..2 {
            y[c] += h / 6.0 * (k1[c] + 2.0 * (k2[c] + k3[c]) + k4[c]);
        }
    }
    y
}

/// The recorded sections of the config's one trajectory (scalar f64 twin).
fn sections_of(cfg: &SweepConfig) -> Vec<SectionPoint> {
    let inp = chunk_inputs(cfg, 0, 1)[0];
    section_points(&cpu::run_one::<f64>(cfg, &inp), cfg.dt)
}

/// A stable period-1 orbit of `op` at Ω (its state at drive phase 0).
fn stable_orbit(op: &OrbitParams, omega: f64) -> [f64; 2] {
    let rows = periodic::curves(op, &[omega], 0.05);
    let r = rows
        .iter()
        .find(|r| r.on_grid && r.stable_folds && (r.param - omega).abs() < 1e-12)
        .expect("a stable orbit at the grid value");
    [r.orbit.y0[0], r.orbit.y0[1]]
}

#[test]
fn stroboscopic_points_are_the_exact_orbit_at_the_drive_phase() {
    // Single well (the Fig. 2 forced set at Ω = 1.2) and the double well's in-well orbit.
    let single = OrbitParams {
        alpha: 1.0,
        f0: 1.0,
        q_inv: 0.1,
        beta: 0.4 / 3.0,
        ..double_well(1.0, 1)
    };
    for (op, omega) in [(single, 1.2), (double_well(0.2, 1), 1.2)] {
        let y0 = stable_orbit(&op, omega);
        for psi in [0.0, 0.5 * PI] {
            let exact = flow(&op, omega, y0, psi / omega);
            let pts = sections_of(&strobe_config(&op, omega, y0, 0.005, 8, psi));
            assert_eq!(pts.len(), 8);
            for p in &pts {
                // The crossing time: (n + ψ/2π)·T exactly, to rounding.
                let n = (p.t * omega - psi) / (2.0 * PI);
                assert!(
                    (n - n.round()).abs() < 1e-9,
                    "t {} is not a section time",
                    p.t
                );
                let d = (p.x - exact[0]).abs().max((p.v - exact[1]).abs());
                assert!(
                    d < 1e-8,
                    "α {}, ψ {psi}: section ({}, {}) vs orbit {exact:?}: {d:e}",
                    op.alpha,
                    p.x,
                    p.v
                );
            }
        }
    }
}

#[test]
fn halving_dt_divides_the_section_error_by_sixteen_in_the_limit() {
    // Fourth order: the RK4 state and the Hermite interpolants of x and v. A start on the
    // orbit, a short run (a transient's error is then the step's, not the settling's).
    let op = double_well(0.2, 1);
    let omega = 1.2;
    let y0 = stable_orbit(&op, omega);
    let psi = 0.3 * PI;
    let exact = flow(&op, omega, y0, psi / omega);
    let err = |dt: f64| {
        let pts = sections_of(&strobe_config(&op, omega, y0, dt, 4, psi));
        pts.iter()
            .map(|p| (p.x - exact[0]).abs().max((p.v - exact[1]).abs()))
            .fold(0.0f64, f64::max)
    };
    // Measured: ratios 13.65, 14.96, 15.60 on halving dt = 0.04 → 0.02 → 0.01 → 0.005. The
    // error is C·dt⁴·(1 + c·dt + …): each ratio is 16·(1 − c'·dt + …), its shortfall from 16
    // (2.35, 1.04, 0.40) at least halving with dt, so the ratio's limit, extrapolated as
    // 2·r3 − r2, is the fourth order's 16 (measured 16.24).
    let errs: Vec<f64> = [0.04, 0.02, 0.01, 0.005]
        .iter()
        .map(|&dt| err(dt))
        .collect();
    assert!(
        errs[2] > 1e-10,
        "the error {:e} at dt = 0.01 is resolvable",
        errs[2]
    );
    let r: Vec<f64> = errs.windows(2).map(|w| w[0] / w[1]).collect();
    assert!(
        r[0] < r[1] && r[1] < r[2] && r[2] < 16.0,
        "halving dt: ratios {r:?} do not rise towards 16"
    );
    let shortfall = (16.0 - r[1]) / (16.0 - r[2]);
    assert!(
        (1.8..=3.5).contains(&shortfall),
        "the ratios' shortfall from 16 does not (at least) halve with dt: {r:?}"
    );
    let limit = 2.0 * r[2] - r[1];
    eprintln!("errors {errs:?}, ratios {r:?}, limit {limit}");
    assert!(
        (limit - 16.0).abs() < 0.5,
        "the ratio's limit {limit} is not 16 (fourth order): {r:?}"
    );
}

#[test]
fn a_period_two_state_has_period_two_and_the_shooting_orbits_points() {
    // The double well at f0 = 0.28 after its first period doubling.
    let op = double_well(0.28, 2);
    let omega = 1.2;
    let mut cfg = strobe_config(&op, omega, [1.0, 0.0], 0.005, 32, 0.0);
    cfg.t_end = 1500.0;
    cfg.sections = Some(Sections {
        k: 32,
        phase: 0.0,
        t_transient: 1300.0,
    });
    let inp = chunk_inputs(&cfg, 0, 1)[0];
    let t = cpu::run_one::<f64>(&cfg, &inp);
    let o = duffsweep::engine::observables::observe(&t, cfg.settle_tol);
    assert_eq!(o.period, Some(2), "{o:?}");
    assert_eq!(o.status.as_str(), "subharmonic");
    let pts = section_points(&t, cfg.dt);
    // Shooting over 2T from the last section point (after 200 double periods of settling).
    let seed = periodic::ExtraSeed::Start {
        omega,
        y0: [pts[31].x, pts[31].v, 0.0, 0.0],
    };
    let z = op.converge_seed(&seed).expect("the period-2 orbit");
    let orbit = [z[1], z[2]];
    // The orbit is a period-2 one (its one-period image is elsewhere) and both section points
    // are on it: the last point is the orbit's start, the one before its image after T.
    let one = flow(&op, omega, orbit, 2.0 * PI / omega);
    assert!(
        (one[0] - orbit[0]).abs() > 1e-3,
        "not period 1: {one:?} {orbit:?}"
    );
    for (p, e) in [
        (&pts[31], orbit),
        (&pts[30], flow(&op, omega, orbit, -2.0 * PI / omega)),
    ] {
        let d = (p.x - e[0]).abs().max((p.v - e[1]).abs());
        assert!(d < 1e-7, "section ({}, {}) vs orbit {e:?}: {d:e}", p.x, p.v);
    }
}

#[test]
fn the_gpu_records_the_sections_of_the_cpu_twin() {
    let Some(mut gpu) = common::gpu_or_skip("sections on the gpu") else {
        return;
    };
    // Periodic cases of every model (forced: both wells and the single well; self-sustained and
    // coupled: φ0 through the force's phase ψ = 0.4).
    let cases = [
        common::config(
            Model::Forced,
            &[
                (Input::Alpha, "-1"),
                (Input::Beta, "1"),
                (Input::QInv, "0.3"),
                (Input::F0, "0.2"),
                (Input::OmegaDrive, "1.2"),
                (Input::X0, "-1,1"),
            ],
            0.01,
            400.0,
            50.0,
        ),
        common::config(
            Model::SelfSustained,
            &[(Input::Phi0, "0.3pi,0.7pi")],
            0.01,
            2000.0,
            100.0,
        ),
        common::config(
            Model::Coupled,
            &[(Input::Phi0, "0.4pi")],
            0.01,
            3000.0,
            200.0,
        ),
    ];
    for mut cfg in cases {
        cfg.sections = Some(Sections {
            k: 16,
            phase: 0.4,
            t_transient: 0.6 * cfg.t_end,
        });
        let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
        let g = gpu.run(&cfg, &inputs).unwrap();
        let c = cpu::run_chunk_states::<f32>(&cfg, &inputs);
        for (a, b) in g.iter().zip(&c) {
            let (pa, pb) = (section_points(a, cfg.dt), section_points(b, cfg.dt));
            assert_eq!(pa.len(), 16, "{:?}", cfg.model);
            assert_eq!(pa.len(), pb.len());
            let scale = pb
                .iter()
                .map(|p| p.x.abs().max(p.v.abs()))
                .fold(1.0f64, f64::max);
            let worst = pa
                .iter()
                .zip(&pb)
                .map(|(p, q)| (p.t - q.t).abs())
                .fold(0.0f64, f64::max);
            eprintln!(
                "{:?}: crossing times differ by {worst:e} at most",
                cfg.model
            );
            for (p, q) in pa.iter().zip(&pb) {
                // Same crossing: forced to rounding (measured 6e-10); under phase control the
                // f32 frequencies of the two differ by rounding in the fit, a phase drift over
                // the run (measured 0.8–1.5e-4; 1e-2 while the GPU's Kahan compensation was
                // folded away), while the state at the force's phase agrees.
                let dt_tol = 1e-3;
                assert!(
                    (p.t - q.t).abs() < dt_tol,
                    "{:?}: t {} vs {}",
                    cfg.model,
                    p.t,
                    q.t
                );
                let d = [(p.x, q.x), (p.v, q.v), (p.x2, q.x2), (p.v2, q.v2)]
                    .iter()
                    .map(|(u, w)| (u - w).abs())
                    .fold(0.0f64, f64::max);
                assert!(d <= 2e-4 * scale, "{:?}: {p:?} vs {q:?}", cfg.model);
            }
        }
    }
}

#[test]
fn a_chaotic_case_has_the_same_section_distribution_on_the_gpu() {
    // Chaos (the double well at f0 = 0.45) cannot agree point by point between two float
    // implementations; its invariant measure can. The statistic: the largest distance between
    // the empirical distributions of x at the section (Kolmogorov–Smirnov), 32 starts × 256
    // sections each. The points of one start are correlated, so the bound is looser than the
    // independent-sample 0.1 % level (0.043 for these sizes): 0.08.
    let Some(mut gpu) = common::gpu_or_skip("chaotic sections on the gpu") else {
        return;
    };
    let mut cfg = common::config(
        Model::Forced,
        &[
            (Input::Alpha, "-1"),
            (Input::Beta, "1"),
            (Input::QInv, "0.3"),
            (Input::F0, "0.45"),
            (Input::OmegaDrive, "1.2"),
            (Input::X0, "-1:1:32"),
        ],
        0.01,
        1800.0,
        50.0,
    );
    cfg.sections = Some(Sections {
        k: 256,
        phase: 0.0,
        t_transient: 400.0,
    });
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let xs = |st: &[duffsweep::kernels::ensemble::Traj<f32>]| -> Vec<f64> {
        st.iter()
            .flat_map(|t| section_points(t, cfg.dt).into_iter().map(|p| p.x))
            .collect()
    };
    let (mut a, mut b) = (
        xs(&gpu.run(&cfg, &inputs).unwrap()),
        xs(&cpu::run_chunk_states::<f32>(&cfg, &inputs)),
    );
    assert_eq!((a.len(), b.len()), (32 * 256, 32 * 256));
    // Wherever the GPU's arithmetic differs from the twin's by a rounding (lavapipe's `fma`
    // does: most points end up apart), chaos parts the trajectories within a few hundred
    // periods and the distributions are what is compared.
    let apart = a
        .iter()
        .zip(&b)
        .filter(|(p, q)| (*p - *q).abs() > 0.1)
        .count();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let cdf = |v: &[f64], x: f64| v.partition_point(|&y| y <= x) as f64 / v.len() as f64;
    let ks = a
        .iter()
        .chain(&b)
        .map(|&x| (cdf(&a, x) - cdf(&b, x)).abs())
        .fold(0.0f64, f64::max);
    assert!(ks < 0.08, "Kolmogorov–Smirnov distance {ks}");
    eprintln!(
        "chaotic sections, GPU against CPU f32: {apart} of {} points apart, KS distance {ks:.4}",
        a.len()
    );
}
