//! GPU against the CPU f32 twin: the same ensembles (each model, both methods) on the wgpu
//! adapter and on the CPU agree on every observable within the tolerances below; the f64 kernel
//! against the CPU f64 twin (`F64_TOL`); and the f32 twin against f64. Skips with a message
//! without an adapter (the f64 kernel also without SHADER_F64); fails under
//! DUFFSWEEP_REQUIRE_GPU=1 when there is no adapter.
//!
//! Tolerances (non-chaotic, settled cases): frequency, amplitude and peak 2e-5 relative, phase lag
//! 2e-5 rad absolute. GPU and CPU differ only in cos/sin/atan2/sqrt rounding. Exception: the
//! coupled model's amplitudes get 2e-4 relative, because near the plateau the high-Q linear mode
//! amplifies frequency differences (d ln A2 / d ln Ω = 2Ω²/(ω2² − Ω²) is of order 100 there).

mod common;

use common::{assert_close, config, gpu_or_skip};
use duffsweep::config::{Method, SweepConfig};
use duffsweep::engine::cpu;
use duffsweep::engine::grid::chunk_inputs;
use duffsweep::engine::observables::{Observables, Status};
use duffsweep::engine::setup;
use duffsweep::models::{Input, Model};

fn cases() -> Vec<(&'static str, SweepConfig)> {
    let ss = config(
        Model::SelfSustained,
        &[(Input::Phi0, "0.1pi:0.9pi:10"), (Input::X0, "0,3")],
        0.01,
        600.0,
        60.0,
    );
    let forced = config(
        Model::Forced,
        &[(Input::OmegaDrive, "0.6:2.4:10"), (Input::X0, "0,3")],
        0.01,
        300.0,
        60.0,
    );
    let coupled = config(
        Model::Coupled,
        &[(Input::Phi0, "0.2pi,0.44pi,0.56pi"), (Input::X2_0, "0,0.2")],
        0.01,
        1500.0,
        100.0,
    );
    let mut out = Vec::new();
    for (name, c) in [
        ("self-sustained", ss),
        ("forced", forced),
        ("coupled", coupled),
    ] {
        for m in [Method::Rk4, Method::Rk2] {
            let mut c2 = with_sections(c.clone());
            c2.method = m;
            let label = if m == Method::Rk4 { "rk4" } else { "rk2" };
            out.push((
                Box::leak(format!("{name}-{label}").into_boxed_str()) as &str,
                c2,
            ));
        }
    }
    out
}

/// The configuration recording sections over its second half (ψ = 0.7) and the tangent of
/// `--lyapunov` from 0.3·t-end: both touch only their own state (the section ring, the tangent),
/// so every other comparison of these cases holds as without, and theirs are compared too.
fn with_sections(mut c: SweepConfig) -> SweepConfig {
    c.sections = Some(duffsweep::config::Sections {
        k: 8,
        phase: 0.7,
        t_transient: 0.5 * c.t_end,
    });
    c.lyapunov = Some(0.3 * c.t_end);
    c
}

/// (atol, rtol) of one observable in one case.
fn tolerance(case: &str, what: &str) -> (f64, f64) {
    match what {
        "phase_lag" => (2e-5, 0.0),
        "amplitude" | "amplitude2" | "peak" if case.starts_with("coupled") => (1e-6, 2e-4),
        _ => (1e-6, 2e-5),
    }
}

/// Compares every observable column of two runs of the same case.
fn compare_all(name: &str, a: &[Observables], b: &[Observables]) {
    for ((what, av), (_, bv)) in columns(a).into_iter().zip(columns(b)) {
        let (atol, rtol) = tolerance(name, what);
        assert_close(name, what, &av, &bv, atol, rtol);
    }
}

fn columns(o: &[Observables]) -> Vec<(&'static str, Vec<f64>)> {
    vec![
        ("frequency", o.iter().map(|x| x.frequency).collect()),
        ("amplitude", o.iter().map(|x| x.amplitude).collect()),
        ("amplitude2", o.iter().map(|x| x.amplitude2).collect()),
        ("peak", o.iter().map(|x| x.peak).collect()),
        ("phase_lag", o.iter().map(|x| x.phase_lag).collect()),
    ]
}

#[test]
fn gpu_matches_cpu_f32_twin_for_every_model_and_method() {
    let Some(mut gpu) = gpu_or_skip("gpu_matches_cpu_f32_twin") else {
        return;
    };
    for (name, cfg) in cases() {
        let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
        let g = gpu.run_observe(&cfg, &inputs).unwrap();
        let c = cpu::run_chunk::<f32>(&cfg, &inputs);
        assert!(
            g.iter().all(|o| o.status != Status::Diverged),
            "{name}: a GPU trajectory diverged"
        );
        compare_all(name, &g, &c);
    }
}

/// The f64 kernel (where the adapter has SHADER_F64) against the CPU f64 twin: they differ only
/// in cos/sin/atan2 (real64.rs against libm, within 1 ulp) and in any contraction into FMA the
/// driver does. On lavapipe they agree to 1e-14 (coupled A2: 7e-12) after up to 1.5·10⁵ steps;
/// the tolerance leaves room for drivers that contract differently.
const F64_TOL: (f64, f64) = (1e-12, 1e-9);

#[test]
fn gpu_f64_matches_cpu_f64_twin_for_every_model_and_method() {
    let Some(mut gpu) = common::gpu_f64_or_skip("gpu_f64_matches_cpu_f64_twin") else {
        return;
    };
    let mut worst = 0.0f64;
    for (name, cfg) in cases() {
        let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
        let g = gpu.run_observe(&cfg, &inputs).unwrap();
        let c = cpu::run_chunk::<f64>(&cfg, &inputs);
        for (a, b) in g.iter().zip(&c) {
            assert_eq!(a.status, b.status, "{name}: status");
        }
        for ((what, av), (_, bv)) in columns(&g).into_iter().zip(columns(&c)) {
            for (x, y) in av.iter().zip(&bv) {
                worst = worst.max((x - y).abs() / (F64_TOL.0 + F64_TOL.1 * y.abs()));
            }
            assert_close(name, what, &av, &bv, F64_TOL.0, F64_TOL.1);
        }
    }
    eprintln!("gpu f64 against cpu f64: worst {worst:.1e} of the tolerance");
}

#[test]
fn f32_twin_matches_f64_reference() {
    for (name, cfg) in cases() {
        let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
        let a = cpu::run_chunk::<f32>(&cfg, &inputs);
        let b = cpu::run_chunk::<f64>(&cfg, &inputs);
        compare_all(name, &a, &b);
    }
}

#[test]
fn gpu_readback_round_trips_the_state_layout() {
    // Zero-length runs are refused by validation, so use a run of 1 step and compare the full
    // state (every SoA field, the ring) with the twin after the same step.
    let Some(mut gpu) = gpu_or_skip("gpu_readback_round_trips") else {
        return;
    };
    let mut cfg = config(
        Model::Coupled,
        &[(Input::Phi0, "0.3,0.7"), (Input::X2_0, "0.1")],
        0.01,
        30.0,
        30.0,
    );
    cfg.t_end = 0.05; // 5 steps: the first samples land in the ring
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let g = gpu.run(&cfg, &inputs).unwrap();
    for (gt, inp) in g.iter().zip(&inputs) {
        assert_same_state(gt, &cpu::run_one::<f32>(&cfg, inp), 1e-5);
    }
}

#[test]
fn gpu_buffers_reused_across_chunks_of_different_sizes() {
    // One ensemble keeps its buffers between chunks: a small chunk, a larger one (the buffers
    // grow), then a small one again (it uses the front of the larger buffers). Each must equal
    // the twin, so no stale state of an earlier chunk leaks into a later one.
    let Some(mut gpu) = gpu_or_skip("gpu_buffers_reused_across_chunks") else {
        return;
    };
    for (phi0, n) in [("0.3:0.9:8", 8), ("0.1:2.9:300", 300), ("1.1:1.7:8", 8)] {
        let mut cfg = config(
            Model::Coupled,
            &[(Input::Phi0, phi0), (Input::X2_0, "0.1")],
            0.01,
            30.0,
            30.0,
        );
        cfg.t_end = 0.05;
        let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
        assert_eq!(inputs.len(), n);
        let g = gpu.run(&cfg, &inputs).unwrap();
        for (gt, inp) in g.iter().zip(&inputs) {
            assert_same_state(gt, &cpu::run_one::<f32>(&cfg, inp), 1e-5);
        }
    }
}

/// Every integer field equal, every float field and ring entry within `tol`·(1 + |twin's|).
fn assert_same_state<F: duffsweep::kernels::real::Real>(
    gpu: &duffsweep::kernels::ensemble::Traj<F>,
    twin: &duffsweep::kernels::ensemble::Traj<F>,
    tol: f64,
) {
    assert_eq!(gpu.ints(), twin.ints());
    let close = |a: F, b: F| (a.to_f64() - b.to_f64()).abs() <= tol * (1.0 + b.to_f64().abs());
    for (k, (a, b)) in gpu.floats().iter().zip(twin.floats()).enumerate() {
        let name = duffsweep::layout::STATE_F_FIELDS[k];
        assert!(close(*a, b), "field {name}: {a:?} vs {b:?}");
    }
    for k in 0..duffsweep::layout::RING_LEN {
        assert!(close(gpu.ring[k], twin.ring[k]), "ring {k}");
    }
}

#[test]
fn gpu_f64_readback_round_trips_the_state_layout() {
    // The f64 kernel's buffers (8-byte SoA fields, rings, the 64-byte uniform): after 700 steps
    // (the ring filled, the phase control running) every field equals the f64 twin's to 1e-12.
    let Some(mut gpu) = common::gpu_f64_or_skip("gpu_f64_readback_round_trips") else {
        return;
    };
    let mut cfg = config(
        Model::Coupled,
        &[(Input::Phi0, "0.3,0.7"), (Input::X2_0, "0.1")],
        0.01,
        30.0,
        30.0,
    );
    cfg.t_end = 7.0;
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let g = gpu.run_f64(&cfg, &inputs).unwrap();
    for (gt, inp) in g.iter().zip(&inputs) {
        assert!(
            gt.count as usize >= duffsweep::layout::NFIT,
            "the ring filled"
        );
        assert_same_state(gt, &cpu::run_one::<f64>(&cfg, inp), 1e-12);
    }
}

#[test]
fn one_diverging_trajectory_does_not_spoil_the_others() {
    // β < 0 with a large start escapes to infinity (softening Duffing); its neighbours settle.
    let cfg = config(
        Model::Forced,
        &[
            (Input::OmegaDrive, "1.2"),
            (Input::Beta, "-1,0.1"),
            (Input::X0, "3"),
        ],
        0.01,
        200.0,
        40.0,
    );
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let c = cpu::run_chunk::<f32>(&cfg, &inputs);
    assert_eq!(c[0].status, Status::Diverged);
    assert_eq!(c[1].status, Status::Ok);
    // In a lanes group the diverged lane freezes where the scalar twin stops, bit for bit, at
    // every instruction level, and its neighbour is untouched.
    for simd in [cpu::Simd::Base, cpu::Simd::Avx512] {
        if !simd.available() {
            continue;
        }
        let lanes = cpu::run_chunk_states_with::<f32>(simd, &cfg, &inputs);
        for (i, inp) in inputs.iter().enumerate() {
            let one = cpu::run_one::<f32>(&cfg, inp);
            assert_eq!(lanes[i].floats(), one.floats(), "{} lane {i}", simd.name());
            assert_eq!(lanes[i].ints(), one.ints(), "{} lane {i}", simd.name());
        }
    }
    if let Some(mut gpu) = gpu_or_skip("one_diverging_trajectory") {
        let g = gpu.run_observe(&cfg, &inputs).unwrap();
        assert_eq!(g[0].status, Status::Diverged);
        assert_eq!(g[1].status, Status::Ok);
        assert!((g[1].amplitude - c[1].amplitude).abs() < 1e-5 * c[1].amplitude);
    }
}

/// Every chunk of `cfg` through both compilations of the lanes loop (the build's own, AVX2, and
/// AVX-512 where the CPU has it) equals the scalar twin bit for bit, f32 and f64: the state,
/// the counters, the fit's ring and the sections.
fn assert_lanes_equal_the_scalar_twin(name: &str, cfg: &SweepConfig) {
    let inputs = chunk_inputs(cfg, 0, cfg.n_trajectories());
    for simd in [cpu::Simd::Base, cpu::Simd::Avx512] {
        if !simd.available() {
            eprintln!(
                "{name}: {} not available on this CPU, not tested",
                simd.name()
            );
            continue;
        }
        let l32 = cpu::run_chunk_states_with::<f32>(simd, cfg, &inputs);
        let l64 = cpu::run_chunk_states_with::<f64>(simd, cfg, &inputs);
        for (i, inp) in inputs.iter().enumerate() {
            let label = format!("{name} ({}) trajectory {i}", simd.name());
            let (s32, s64) = (cpu::run_one::<f32>(cfg, inp), cpu::run_one::<f64>(cfg, inp));
            assert_eq!(l32[i].floats(), s32.floats(), "{label} f32");
            assert_eq!(l32[i].ints(), s32.ints(), "{label} f32");
            assert_eq!(l32[i].ring, s32.ring, "{label} f32");
            assert_eq!(l32[i].sec, s32.sec, "{label} f32 sections");
            assert_eq!(l32[i].sec_step, s32.sec_step, "{label} f32 sections");
            assert_eq!(l64[i].floats(), s64.floats(), "{label} f64");
            assert_eq!(l64[i].ints(), s64.ints(), "{label} f64");
            assert_eq!(l64[i].ring, s64.ring, "{label} f64");
            assert_eq!(l64[i].sec, s64.sec, "{label} f64 sections");
            assert_eq!(l64[i].sec_step, s64.sec_step, "{label} f64 sections");
        }
    }
}

/// A softening forced oscillator started near its barrier: many starts escape (diverge) at
/// different steps of the transient, the others stay in the well.
fn softening_escapes() -> SweepConfig {
    config(
        Model::Forced,
        &[
            (Input::OmegaDrive, "1.2"),
            (Input::Beta, "-1"),
            (Input::F0, "0.2"),
            (Input::X0, "0.6:1.2:32"),
        ],
        0.01,
        200.0,
        40.0,
    )
}

#[test]
fn lanes_diverging_inside_a_quiet_block_stop_where_the_scalar_twin_stops() {
    // Softening starts near the barrier escape at many different steps of the transient, inside
    // the lanes loop's blocks of quiet steps (which test for divergence once per block and take
    // a failing block again step by step): each lane still stops at the scalar twin's last state.
    let cfg = softening_escapes();
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let one: Vec<_> = inputs
        .iter()
        .map(|i| cpu::run_one::<f32>(&cfg, i))
        .collect();
    // Where the diverged ones stopped (escaping in the transient, before the fit starts and
    // moves the local time origin, their local time counts the steps they took).
    let stops: std::collections::BTreeSet<u32> = one
        .iter()
        .filter(|t| t.status == duffsweep::layout::STATUS_DIVERGED)
        .map(|t| t.nloc)
        .collect();
    assert!(
        stops.len() >= 5,
        "too few distinct divergence steps: {stops:?}"
    );
    assert!(
        stops.iter().any(|&s| s > 200),
        "none diverges after the first blocks: {stops:?}"
    );
    assert!(one
        .iter()
        .any(|t| t.status != duffsweep::layout::STATUS_DIVERGED));
    assert_lanes_equal_the_scalar_twin("softening", &cfg);
}

#[test]
fn interleaved_groups_equal_the_scalar_twin() {
    // On the AVX-512 path, f32, groups of lanes take the quiet steps they share interleaved
    // (`cpu::quiet_shared`, `cpu::GROUPS_F32_AVX512` groups at a time): 40 softening starts at
    // two drive frequencies make two groups of 16 and a short one of 8 (padded), some escaping
    // inside the shared steps; the same run in two segments, the second from the first's states
    // (as a resumed checkpoint runs it), starts its shared steps there; and both with sections.
    // All equal the scalar twin bit for bit.
    let cfg = config(
        Model::Forced,
        &[
            (Input::OmegaDrive, "1.18,1.22"),
            (Input::Beta, "-1"),
            (Input::F0, "0.2"),
            (Input::X0, "0.6:1.2:20"),
        ],
        0.01,
        200.0,
        40.0,
    );
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let one: Vec<_> = inputs
        .iter()
        .map(|i| cpu::run_one::<f32>(&cfg, i))
        .collect();
    let diverged = |ts: &[duffsweep::kernels::ensemble::Traj<f32>]| {
        ts.iter()
            .filter(|t| t.status == duffsweep::layout::STATUS_DIVERGED)
            .count()
    };
    assert!(diverged(&one[..16]) > 0 && diverged(&one[32..]) > 0);
    assert_eq!(
        one.len(),
        cpu::GROUPS_F32_AVX512 * cpu::LANES_F32_AVX512 - 8
    );
    assert!(diverged(&one) < one.len());
    assert_lanes_equal_the_scalar_twin("softening, 16 + 16 + 8", &cfg);
    // The same with sections from the median escape: the shared steps before them run in
    // blocks (`cpu::quiet_blocks`), those after step by step, recording (`cpu::quiet_sec_steps`);
    // some lanes escape in each part (a lane's local time is its steps until then: the fit,
    // which restarts it, begins after every escape here).
    let mut escapes: Vec<u32> = one
        .iter()
        .filter(|t| t.status == duffsweep::layout::STATUS_DIVERGED)
        .map(|t| t.nloc)
        .collect();
    escapes.sort_unstable();
    let split = escapes[escapes.len() / 2];
    assert!(escapes[0] < split && split < 3000, "{escapes:?}");
    let mut sec = cfg.clone();
    sec.sections = Some(duffsweep::config::Sections {
        k: 64,
        phase: 0.3,
        t_transient: f64::from(split) * 0.01,
    });
    let one_sec: Vec<_> = inputs
        .iter()
        .map(|i| cpu::run_one::<f32>(&sec, i))
        .collect();
    assert!(one_sec.iter().any(|t| t.sec_n > 0));
    assert_lanes_equal_the_scalar_twin("softening, sections from the median escape", &sec);
    for (c, stop, one) in [(&cfg, 3000, &one), (&sec, split + 700, &one_sec)] {
        assert_segments_equal_the_scalar_twin("softening", c, &inputs, stop, one);
    }
}

/// `cfg` run on the lanes (both compilations, f32) to `stop` and on from those states to its
/// end, as a resumed checkpoint runs it, equals the scalar twin's whole run `one` bit for bit.
fn assert_segments_equal_the_scalar_twin(
    name: &str,
    cfg: &SweepConfig,
    inputs: &[duffsweep::engine::grid::Inputs],
    stop: u32,
    one: &[duffsweep::kernels::ensemble::Traj<f32>],
) {
    let mut first = cfg.clone();
    first.stop_at = Some(stop);
    for simd in [cpu::Simd::Base, cpu::Simd::Avx512] {
        if !simd.available() {
            eprintln!("{} not available on this CPU, not tested", simd.name());
            continue;
        }
        let mid = cpu::run_chunk_states_with::<f32>(simd, &first, inputs);
        assert!(mid.iter().all(|t| t.steps_done == stop));
        let end = cpu::run_chunk_states_from::<f32>(simd, cfg, inputs, &mid);
        for (i, (e, o)) in end.iter().zip(one).enumerate() {
            let label = format!("{name}, {} segments at {stop}, trajectory {i}", simd.name());
            assert_eq!(e.floats(), o.floats(), "{label}");
            assert_eq!(e.ints(), o.ints(), "{label}");
            assert_eq!(e.ring, o.ring, "{label}");
            assert_eq!(e.sec, o.sec, "{label} sections");
            assert_eq!(e.sec_step, o.sec_step, "{label} sections");
        }
    }
}

#[test]
fn lanes_recording_sections_in_the_quiet_steps_equal_the_scalar_twin() {
    // Sections from t = 0 without a tangent: the transient runs in the lanes loop's quiet steps
    // (`cpu::quiet_steps` with the sections), which the other cases, all with a tangent, never
    // reach; with softening (β < 0), lanes also diverge there. On the AVX-512 path the
    // hardening case's first 48 lanes take the interleaved groups' steps with every lane running
    // (`cpu::quiet_sec_steps`). Every crossing and every final state equals the scalar twin's,
    // bit for bit.
    let mut soft = softening_escapes();
    let mut hard = config(
        Model::Forced,
        &[(Input::OmegaDrive, "0.5:3.5:40"), (Input::X0, "0.5,3")],
        0.01,
        200.0,
        60.0,
    );
    for c in [&mut soft, &mut hard] {
        c.sections = Some(duffsweep::config::Sections {
            k: 256,
            phase: 0.3,
            t_transient: 0.0,
        });
    }
    for (name, cfg) in [("softening", soft), ("hardening", hard)] {
        let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
        let one: Vec<_> = inputs
            .iter()
            .map(|i| cpu::run_one::<f32>(&cfg, i))
            .collect();
        assert!(
            one.iter().all(|t| t.sec_n > 0),
            "{name}: a trajectory recorded no section"
        );
        // Some lanes of the softening case diverge, some run to the end.
        if name == "softening" {
            let diverged = one
                .iter()
                .filter(|t| t.status == duffsweep::layout::STATUS_DIVERGED)
                .count();
            assert!(diverged > 0 && diverged < one.len(), "{diverged} diverged");
        }
        assert_lanes_equal_the_scalar_twin(name, &cfg);
    }
}

#[test]
fn cpu_lanes_equal_the_scalar_twin_bit_for_bit() {
    for (name, cfg) in cases() {
        let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
        for (i, inp) in inputs.iter().enumerate() {
            let s32 = cpu::run_one::<f32>(&cfg, inp);
            assert!(s32.sec_n > 0, "{name}: trajectory {i} recorded no section");
        }
        assert_lanes_equal_the_scalar_twin(name, &cfg);
    }
}

#[test]
fn lanes_in_fit_steps_equal_the_scalar_twin() {
    // The lanes loop takes the fitted steps before any sections in which no lane's clock
    // crosses a slot boundary by `cpu::fit_steps`, and hands the others (a crossing, the forced
    // model's fit start, the tangent's renormalisation, a lane failing, the sections' steps) to
    // its general step: every model and method, with and without the tangent, without
    // sections and with sections over the second half (`fit_steps` up to their start; both
    // together in `cpu_lanes_equal_the_scalar_twin_bit_for_bit`), softening starts that
    // escape after their fit began (their clock closed a slot; the other lanes of their group
    // fit on), and the same starts with the tangent, escaping in its transient (the general
    // step, the tangent having no quiet steps) or after their fit began.
    for (name, cfg) in cases() {
        let mut no_sections = cfg.clone();
        no_sections.sections = None;
        assert_lanes_equal_the_scalar_twin(name, &no_sections);
        let mut no_tangent = cfg;
        no_tangent.lyapunov = None;
        assert_lanes_equal_the_scalar_twin(name, &no_tangent);
        no_tangent.sections = None;
        assert_lanes_equal_the_scalar_twin(name, &no_tangent);
    }
    let mut soft = softening_escapes();
    soft.t_measure = 190.0;
    let inputs = chunk_inputs(&soft, 0, soft.n_trajectories());
    let fitted_then_diverged = inputs
        .iter()
        .map(|i| cpu::run_one::<f32>(&soft, i))
        .filter(|t| t.status == duffsweep::layout::STATUS_DIVERGED && t.count > 0)
        .count();
    assert!(
        fitted_then_diverged >= 2,
        "{fitted_then_diverged} starts diverged after their fit began"
    );
    assert_lanes_equal_the_scalar_twin("softening, long window", &soft);
    let mut soft_tangent = softening_escapes();
    soft_tangent.lyapunov = Some(20.0);
    assert_lanes_equal_the_scalar_twin("softening, tangent", &soft_tangent);
}

#[test]
fn lanes_crossing_a_boundary_together_equal_the_scalar_twin() {
    // Where four or more lanes of a group cross a slot boundary in the same step, they take it
    // together (`engine::cross::cross_lanes`): starts of one parameter set, whose clocks run
    // together (the forced model's exactly, its clock running at the drive's Ω from both wells;
    // the self-sustained ones' nearly, from starts 10⁻⁵ apart, and the coupled ones' as long as
    // their estimates Ω̂ agree, the controllers resetting each lane's phase), for every model
    // and method, with and without sections.
    let groups = [
        (
            Model::Forced,
            (Input::OmegaDrive, "1.2"),
            (Input::X0, "-1.5:1.5:16"),
            300.0,
        ),
        (
            Model::SelfSustained,
            (Input::Phi0, "0.5pi"),
            (Input::V0, "0:1e-5:16"),
            600.0,
        ),
        (
            Model::Coupled,
            (Input::Phi0, "0.44pi"),
            (Input::X2_0, "0:0.05:16"),
            1500.0,
        ),
    ];
    for (model, param, starts, t_end) in groups {
        let cfg = config(model, &[param, starts], 0.01, t_end, 60.0);
        assert_eq!(cfg.n_trajectories(), 16, "{model:?}: one group of starts");
        for m in [Method::Rk4, Method::Rk2] {
            let mut c = cfg.clone();
            c.method = m;
            let name = format!("{model:?} {m:?}, one parameter set");
            assert_lanes_equal_the_scalar_twin(&name, &c);
            assert_lanes_equal_the_scalar_twin(&format!("{name}, sections"), &with_sections(c));
        }
    }
}

#[test]
fn forced_pushes_put_off_after_a_crossing_equal_the_scalar_twin() {
    // On the AVX-512 path (f32) the slot-boundary pushes of a forced group's lanes that crossed
    // together run one after each fitted step that follows (`cross::Deferred`). Groups of one
    // parameter set at Ω = 1.2 (33 steps a slot: every push has run by the next crossing) and
    // Ω = 3.5 (11 steps a slot: the next crossing comes with pushes still waiting), each whole
    // and stopped at twelve steps around crossings (as a checkpoint stops it, some pushes
    // waiting) and run on from there: all equal the scalar twin bit for bit.
    for omega in ["1.2", "3.5"] {
        let cfg = config(
            Model::Forced,
            &[(Input::OmegaDrive, omega), (Input::X0, "-1.5:1.5:16")],
            0.01,
            300.0,
            60.0,
        );
        assert_lanes_equal_the_scalar_twin(&format!("forced, Ω = {omega}"), &cfg);
        let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
        let one: Vec<_> = inputs
            .iter()
            .map(|i| cpu::run_one::<f32>(&cfg, i))
            .collect();
        let fit = one[0].fit_from;
        for stop in (0..12).map(|k| fit + 1000 + 3 * k) {
            assert_segments_equal_the_scalar_twin(
                &format!("Ω = {omega}"),
                &cfg,
                &inputs,
                stop,
                &one,
            );
        }
    }
}

#[test]
fn integration_only_steps_equal_full_steps_before_the_fit_starts() {
    // The GPU's `main_integrate` runs `advance_integrate` until every trajectory's fit_from;
    // there it must do exactly what `advance` does.
    use duffsweep::kernels::ensemble::{run_steps, run_steps_integrate};
    let cfg = config(
        Model::Forced,
        &[(Input::OmegaDrive, "0.7,1.9"), (Input::X0, "0,2")],
        0.01,
        300.0,
        60.0,
    );
    for inp in chunk_inputs(&cfg, 0, cfg.n_trajectories()) {
        let sim = setup::sim_for::<f64>(&cfg);
        let p = duffsweep::engine::grid::traj_params::<f64>(&inp);
        let mut a = setup::init_one::<f64>(&cfg, &inp);
        let mut b = a.clone();
        let until = a.fit_from;
        assert!(until > 1000);
        run_steps(&mut a, &p, &sim, 0, until);
        run_steps_integrate(&mut b, &p, &sim, until);
        assert_eq!(a.floats(), b.floats());
        assert_eq!(a.ints(), b.ints());
        assert_eq!(a.ring, b.ring);
    }
}

#[test]
fn free_steps_equal_advance_step_by_step() {
    // `run_steps` (the body of the WGSL `main`) takes the steps without a sample through
    // `free_steps`; the result must be exactly that of `advance` on every step, for every
    // model, across samples, the start of the fit and of the measurement, and a divergence.
    use duffsweep::kernels::ensemble::{advance, run_steps};
    let cases = [
        config(
            Model::Forced,
            &[(Input::OmegaDrive, "0.7,1.9"), (Input::X0, "0,2")],
            0.01,
            200.0,
            60.0,
        ),
        config(
            Model::SelfSustained,
            &[(Input::Phi0, "0.2pi,0.8pi"), (Input::X0, "0,5")],
            0.01,
            200.0,
            60.0,
        ),
        config(
            Model::Coupled,
            &[(Input::Phi0, "0.3pi"), (Input::X2_0, "0,800")],
            0.01,
            200.0,
            60.0,
        ),
        // f0 = 1e6 diverges within the first steps
        config(
            Model::Forced,
            &[
                (Input::OmegaDrive, "1"),
                (Input::F0, "1e6"),
                (Input::Beta, "10"),
            ],
            0.01,
            200.0,
            60.0,
        ),
    ];
    for cfg in &cases.map(with_sections) {
        for inp in chunk_inputs(cfg, 0, cfg.n_trajectories()) {
            let sim = setup::sim_for::<f64>(cfg);
            let p = duffsweep::engine::grid::traj_params::<f64>(&inp);
            let mut a = setup::init_one::<f64>(cfg, &inp);
            let mut b = a.clone();
            // In uneven chunks, as the GPU dispatches do.
            let mut done = 0;
            for chunk in [1u32, 7, 333, 4096, 20_000].iter().cycle() {
                let n = (*chunk).min(sim.total_steps - done);
                run_steps(&mut a, &p, &sim, done, n);
                done += n;
                if done == sim.total_steps {
                    break;
                }
            }
            for k in 0..sim.total_steps {
                advance(&mut b, &p, &sim, k);
            }
            assert_eq!(a.floats(), b.floats(), "{:?} {inp:?}", cfg.model);
            assert_eq!(a.ints(), b.ints(), "{:?} {inp:?}", cfg.model);
            assert_eq!(a.ring, b.ring);
            assert_eq!((&a.sec, &a.sec_step), (&b.sec, &b.sec_step));
        }
    }
}

#[test]
fn a_ramp_on_the_gpu_matches_the_cpu_twin() {
    // `--ramp`: each value starts from the previous one's final state, uploaded again; both
    // backends must carry the same state across (here through the forced hysteresis jump, and
    // along the coupled model's low branch, below the plateau where A2 is hypersensitive).
    let Some(gpu) = gpu_or_skip("a_ramp_on_the_gpu") else {
        return;
    };
    use duffsweep::config::SweepBuilder;
    let cases = [
        (
            "forced ramp",
            SweepBuilder::new(Model::Forced)
                .linspace(Input::OmegaDrive, 1.7, 2.1, 5)
                .values(Input::X0, [1.0, 2.0])
                .ramp(Input::OmegaDrive, false)
                .t_end(300.0)
                .t_measure(60.0)
                .build()
                .unwrap(),
        ),
        (
            "coupled ramp",
            SweepBuilder::new(Model::Coupled)
                .values(Input::Phi0, [0.2, 0.3, 0.4])
                .value(Input::Q2Inv, 0.0023077)
                .ramp(Input::Phi0, false)
                .t_end(1500.0)
                .t_measure(60.0)
                .build()
                .unwrap(),
        ),
    ];
    let mut g = duffsweep::engine::backend::Engine::Gpu(Box::new(gpu));
    for (name, cfg) in cases {
        let mut c = duffsweep::engine::backend::Engine::Cpu(cfg.precision, cpu::Simd::detect());
        let run = |e: &mut duffsweep::engine::backend::Engine| {
            let mut out = Vec::new();
            duffsweep::engine::sweep::run_sweep(&cfg, e, |(_, o, _)| {
                out.extend(o);
                Ok(())
            })
            .unwrap();
            out
        };
        let (go, co) = (run(&mut g), run(&mut c));
        assert_eq!(go.len(), cfg.n_trajectories());
        compare_all(name, &go, &co);
    }
}

/// The f32 kernel against the exact orbits (`analysis::periodic`), not only against its twin:
/// on the Fig. 2 set (the sweep's defaults, φ0 = 0.05π … 0.95π) the GPU's relative errors in Ω
/// and A, median and largest, are within 2× the CPU f32 twin's (plus 2e-8 for rounding ties).
/// Before the kernel had its own cos/sin/atan2 (real32.wgsl) and an opaque 1 in its Kahan sums,
/// lavapipe's f32 Ω was 5.9e-6 off (median; the twin 1.2e-7): its compiler had reassociated the
/// compensation away, and its built-ins moved A by up to 3e-5.
#[test]
fn gpu_f32_is_as_close_to_the_exact_orbits_as_the_cpu_twin() {
    use duffsweep::analysis::periodic::{curves, OrbitModel};
    let Some(mut gpu) = gpu_or_skip("gpu_f32_is_as_close_to_the_exact_orbits") else {
        return;
    };
    let cfg = duffsweep::config::SweepBuilder::new(Model::SelfSustained)
        .values(
            Input::Phi0,
            (0..37)
                .map(|k| (0.05 + 0.025 * k as f64) * std::f64::consts::PI)
                .collect::<Vec<f64>>(),
        )
        .build()
        .expect("the Fig. 2 defaults");
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let g = gpu.run_observe(&cfg, &inputs).unwrap();
    let c = cpu::run_chunk::<f32>(&cfg, &inputs);
    let op = common::orbit_params(OrbitModel::SelfSustained, 1.0, 0.1, 0.4 / 3.0, 0.0039, 4096);
    let grid: Vec<f64> = inputs.iter().map(|i| i[Input::Phi0 as usize]).collect();
    let exact = curves(&op, &grid, 0.05);
    let mut err: [[Vec<f64>; 2]; 2] = Default::default();
    for (k, phi0) in grid.iter().enumerate() {
        let o = exact
            .iter()
            .filter(|r| r.on_grid && r.param == *phi0)
            .min_by(|a, b| {
                let d = |r: &&duffsweep::analysis::periodic::OrbitRow| {
                    (r.orbit.frequency - c[k].frequency).abs()
                };
                d(a).total_cmp(&d(b))
            })
            .expect("an exact orbit at every φ0");
        for (b, run) in [&g, &c].into_iter().enumerate() {
            assert_eq!(run[k].status, Status::Ok, "φ0 = {phi0}");
            err[b][0].push((run[k].frequency / o.orbit.frequency - 1.0).abs());
            err[b][1].push((run[k].amplitude / o.orbit.amplitude - 1.0).abs());
        }
    }
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    for (q, what) in ["frequency", "amplitude"].iter().enumerate() {
        let (gm, cm) = (median(&err[0][q]), median(&err[1][q]));
        let (gx, cx) = (max(&err[0][q]), max(&err[1][q]));
        eprintln!("{what}: GPU median {gm:.2e} max {gx:.2e}; CPU f32 median {cm:.2e} max {cx:.2e}");
        assert!(
            gm <= 2.0 * cm + 2e-8 && gx <= 2.0 * cx + 2e-8,
            "{what}: the GPU's error (median {gm:e}, max {gx:e}) is not within 2× the CPU f32 \
             twin's (median {cm:e}, max {cx:e})"
        );
    }
}

#[test]
fn gpu_pipelined_chunks_equal_the_chunks_run_one_by_one() {
    // A sweep's chunks through the device thread (the next prepared while one integrates, the
    // last finished meanwhile) come back in order, each with its own inputs, in exactly the
    // states that `run` gives the same chunk on its own.
    let Some(mut gpu) = gpu_or_skip("gpu_pipelined_chunks") else {
        return;
    };
    let cfg = config(
        Model::SelfSustained,
        &[(Input::Phi0, "0.1pi:0.9pi:50"), (Input::X0, "0,3")],
        0.01,
        40.0,
        30.0,
    );
    let n = cfg.n_trajectories();
    let chunk = 23;
    let chunks: Vec<_> = (0..n)
        .step_by(chunk)
        .map(|s| chunk_inputs(&cfg, s, chunk.min(n - s)))
        .collect();
    let mut got = Vec::new();
    gpu.run_pipelined::<f32>(&cfg, chunks.clone(), |inputs, st| {
        got.push((inputs, st));
        Ok(())
    })
    .unwrap();
    assert_eq!(got.len(), chunks.len());
    for ((inputs, st), want_inputs) in got.iter().zip(&chunks) {
        // (Debug text: an input left unset is NaN, which == would call unequal.)
        assert_eq!(format!("{inputs:?}"), format!("{want_inputs:?}"));
        let alone = gpu.run(&cfg, inputs).unwrap();
        assert_eq!(st.len(), alone.len());
        for (a, b) in st.iter().zip(&alone) {
            assert_eq!(a.ints(), b.ints());
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.floats()), bits(&b.floats()));
            assert_eq!(bits(&a.ring), bits(&b.ring));
        }
    }
}

#[test]
fn gpu_pipeline_stops_at_the_first_error_of_its_host_side() {
    // An error while a chunk is finished (a full disk, say) ends the run with that error; the
    // device thread stops after its chunk and no later chunk is handed on.
    let Some(mut gpu) = gpu_or_skip("gpu_pipeline_stops") else {
        return;
    };
    let cfg = config(
        Model::Forced,
        &[(Input::OmegaDrive, "1.5:2.4:40")],
        0.01,
        20.0,
        17.0,
    );
    let chunks: Vec<_> = (0..5).map(|k| chunk_inputs(&cfg, 8 * k, 8)).collect();
    let mut seen = 0;
    let r = gpu.run_pipelined::<f32>(&cfg, chunks, |_, _| {
        seen += 1;
        if seen == 2 {
            Err(duffsweep::error::Error::Io {
                path: "rows".into(),
                source: std::io::Error::other("disk full"),
            })
        } else {
            Ok(())
        }
    });
    assert!(r.unwrap_err().to_string().contains("disk full"));
    assert_eq!(seen, 2);
}

#[test]
fn a_pipelined_gpu_sweep_writes_the_rows_of_its_unpipelined_shards() {
    // 270,000 trajectories: `sweep --backend gpu` cuts them into three chunks run through the
    // device thread; each of two shards (135,000, under 2·2¹⁷) runs as one chunk without it.
    // Merged, the shards give the whole sweep's file byte for byte.
    if gpu_or_skip("a_pipelined_gpu_sweep").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "--quiet",
            "--backend",
            "gpu",
            "--model",
            "forced",
            "--omega",
            "10",
            "--x0",
            "-1:1:600",
            "--v0",
            "-1:1:450",
            "--t-end",
            "2.6",
            "--t-measure",
            "2.55",
        ];
        args.extend_from_slice(extra);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_duffsweep"))
            .args(&args)
            .current_dir(d)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    run(&["-o", "whole.csv"]);
    run(&["--shard", "0/2", "-o", "s0.csv"]);
    run(&["--shard", "1/2", "-o", "s1.csv"]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_duffsweep"))
        .args(["merge", "s0.csv", "s1.csv", "-o", "merged.csv"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(out.status.success());
    let whole = std::fs::read(d.join("whole.csv")).unwrap();
    assert_eq!(whole.iter().filter(|&&b| b == b'\n').count(), 270_001);
    assert!(whole == std::fs::read(d.join("merged.csv")).unwrap());
}

/// The WGSL counts the forced fit's boundary times from its first step, as the twin does: after
/// a transient of 6·10⁵ steps the GPU's one-period rates are as quiet as the CPU f32 twin's
/// (`tests/physics.rs`), every row `ok` with a frequency spread below 1e-5.
#[test]
fn gpu_forced_rates_do_not_carry_the_rounding_of_a_long_transient() {
    let Some(mut gpu) = gpu_or_skip("gpu_forced_rates_do_not_carry_the_rounding") else {
        return;
    };
    let cfg = config(
        Model::Forced,
        &[
            (Input::OmegaDrive, "1.7"),
            (Input::X0, "-8,8"),
            (Input::V0, "-16,16"),
        ],
        0.01,
        6000.0,
        100.0,
    );
    let inputs = chunk_inputs(&cfg, 0, cfg.n_trajectories());
    let g = gpu.run_observe(&cfg, &inputs).unwrap();
    let c = cpu::run_chunk::<f32>(&cfg, &inputs);
    for (o, c) in g.iter().zip(&c) {
        assert_eq!(o.status, Status::Ok, "GPU {o:?}");
        assert!(o.freq_spread < 1e-5, "GPU {o:?}, CPU twin {c:?}");
        assert!(c.freq_spread < 1e-5, "CPU twin {c:?}");
    }
}
