//! The CPU backend: runs the kernel twins (`kernels/`) on all cores with rayon, in f32 (the
//! mirror of the GPU) or f64 (the reference).
//!
//! Trajectories go in groups of `LANES_F32` / `LANES_F64` side by side: the mechanical step
//! (`stepper::step_mech`, arithmetic only) and the phase fit's per-step sums
//! (`phase_fit::slot_step`) run on [`Lanes`], which the compiler vectorises, and a lane whose step
//! crosses a slot boundary (or starts the forced model's fit) runs the scalar
//! `ensemble::sample_clock` on its own `Traj`, unless at least `cross::LANEWISE_MIN` lanes cross
//! one boundary each in that step: those take it together (`cross::cross_lanes`). The steps before
//! any lane's fit, the measurement or the sections begin (the forced model's transient), without a
//! tangent, run in a loop of their own that does only the mechanics (`quiet_steps`), in blocks that
//! test for divergence once at their end and are taken again step by step when a lane failed
//! (`quiet_blocks_one`); on the AVX-512 path (f32) `GROUPS_F32_AVX512` groups take the quiet steps
//! they share interleaved, one dependency chain each in one loop (`quiet_shared`), those that
//! record sections too. Once every lane fits, before any sections and while every lane of the
//! group runs, the steps in which no lane's clock crosses a slot boundary run in `fit_steps`: the
//! mechanics (and the tangent), the slot sums, the clock and the peak, with nothing kept for a
//! crossing. A crossing, the forced model's first fitted step, the tangent's renormalisation and
//! a step after which a lane fails go to the loop's general step; a group with a stopped lane
//! takes every later step there (as fast as before `fit_steps` existed). On the AVX-512 path
//! (f32), the forced model's slot-boundary pushes of lanes that crossed together run one after
//! each of the fitted steps that follow (`cross::Deferred`). Every lane does exactly
//! the arithmetic of `ensemble::advance` (the divergence test is `ensemble::mech_ok` written
//! lane-wise), so a group's results equal the scalar twin's bit for bit (tested in
//! tests/gpu_twin.rs).
//!
//! The build targets x86-64-v3 (AVX2, `.cargo/config.toml`); where the CPU also has AVX-512 the
//! same lanes loop, compiled a second time with AVX-512 enabled (f32 on 16 lanes, f64 on 16), is
//! chosen at run time ([`Simd`]). Vector width changes no arithmetic (the kernels' fused steps
//! are `mul_add`, one FMA on every lane, and Rust contracts nothing else), so both paths give
//! the same bits.

use super::cross::{cross_lanes, CrossHot, Deferred, LANEWISE_MIN};
use super::setup::{init_one, sim_for};
use crate::config::SweepConfig;
use crate::engine::grid::{traj_params, Inputs};
use crate::engine::observables::{observe, Observables};
use crate::kernels::ensemble::{
    lyap_due, lyap_renorm, record_section, run_steps, sample_clock, section_crosses, Sim, Traj,
};
use crate::kernels::phase_fit::{slot_step, SlotAcc, TWO_PI};
use crate::kernels::real::{Lanes, Real, Width};
use crate::kernels::rhs::TrajParams;
use crate::kernels::stepper::{step_mech, step_tangent, Mech};
use crate::layout::{
    METHOD_RK4, MODEL_COUPLED, MODEL_FORCED, NFIT, STATUS_DIVERGED, STATUS_RUNNING,
};
use rayon::prelude::*;

/// Stores a step's new state (`m1`, the phasor `cd1`, `sd1`) into the group's arrays on the
/// running lanes `ok`; a stopped lane keeps its last state. A macro, not a function: taking the
/// arrays by reference through a call (even inlined) cost the lanes loop 7–30 %.
macro_rules! store_running {
    ($ok:ident, $m1:ident, $cd1:ident, $sd1:ident => $x:ident, $v:ident, $x2:ident, $v2:ident, $cd:ident, $sd:ident) => {
        if $ok.iter().fold(true, |a, &o| a & o) {
            // The common case: every lane is running; plain copies vectorise.
            ($x, $v, $x2, $v2) = ($m1.x.0, $m1.v.0, $m1.x2.0, $m1.v2.0);
            ($cd, $sd) = ($cd1.0, $sd1.0);
        } else {
            for l in 0..$ok.len() {
                if $ok[l] {
                    ($x[l], $v[l], $x2[l], $v2[l]) =
                        ($m1.x.0[l], $m1.v.0[l], $m1.x2.0[l], $m1.v2.0[l]);
                    ($cd[l], $sd[l]) = ($cd1.0[l], $sd1.0[l]);
                }
            }
        }
    };
}

/// `n` quiet steps of the groups `$g` of `hot` (`quiet_block`), each group's state and largest
/// |x|, |x2| in locals of its own (`$x` … `$sd`, `$hx`, `$hx2`), the groups' steps one after the
/// other in the loop: the groups' flags, whether each block stands (`block_stands`). A macro:
/// with the groups in arrays indexed by a loop over them, their states stayed in memory.
macro_rules! quiet_interleave {
    ($pl:ident, $k:ident, $rot:ident, $n:ident, $hot:ident;
     $(($g:literal, $x:ident, $v:ident, $x2:ident, $v2:ident, $cd:ident, $sd:ident,
        $hx:ident, $hx2:ident)),+) => {{
        let (coupled, rk4, dtl, bound) = $k;
        let zero = F::from_f64(0.0);
        $(
            let (mut $x, mut $v, mut $x2, mut $v2, mut $cd, mut $sd) = $hot[$g];
            let (mut $hx, mut $hx2) = ([zero; L], [zero; L]);
        )+
        for _ in 0..$n {
            $(
                let (_, m1, cd1, sd1) = lanes_step(
                    $pl[$g],
                    (coupled, rk4, dtl),
                    ($x, $v, $x2, $v2),
                    ($cd, $sd),
                    $rot[$g],
                );
                ($x, $v, $x2, $v2) = (m1.x.0, m1.v.0, m1.x2.0, m1.v2.0);
                ($cd, $sd) = (cd1.0, sd1.0);
                max_abs(&mut $hx, &$x);
                if coupled {
                    max_abs(&mut $hx2, &$x2);
                }
            )+
        }
        [$(block_stands(&mut $hot[$g], ($x, $v, $x2, $v2, $cd, $sd), &$hx, &$hx2, bound)),+]
    }};
}

/// The quiet steps `$steps` of the groups `$g` recording their sections (`quiet_sec_steps`):
/// each group's step exactly as `quiet_steps` with `SEC` takes it, its state, running flags
/// and local times in locals of its own (`$x` … `$sd`, `$al`, `$nl`), the groups' steps one
/// after the other in the loop. A macro, as `quiet_interleave!`.
macro_rules! quiet_sec_interleave {
    ($pl:ident, $k:ident, $rot:ident, $steps:ident, $hot:ident, $alive:ident, $nloc:ident,
     $rec:ident;
     $(($g:literal, $x:ident, $v:ident, $x2:ident, $v2:ident, $cd:ident, $sd:ident,
        $al:ident, $nl:ident)),+) => {{
        let (coupled, rk4, dtl, bound) = $k;
        let sim: &Sim<F> = $rec[0].2;
        $(
            let (mut $x, mut $v, mut $x2, mut $v2, mut $cd, mut $sd) = $hot[$g];
            let (mut $al, mut $nl) = ($alive[$g], $nloc[$g]);
        )+
        for step in $steps {
            $(
                let (m0, m1, cd1, sd1) = lanes_step(
                    $pl[$g],
                    (coupled, rk4, dtl),
                    ($x, $v, $x2, $v2),
                    ($cd, $sd),
                    $rot[$g],
                );
                let (cd_old, sd_old) = ($cd, $sd);
                let ok = lanes_ok(&$al, &m1, bound);
                $al = ok;
                store_running!(ok, m1, cd1, sd1 => $x, $v, $x2, $v2, $cd, $sd);
                for l in 0..L {
                    $nl[l] += ok[l] as u32;
                }
                let phasors = [$cd, $sd, cd_old, sd_old, $rot[$g].0, $rot[$g].1];
                if any_section_hit(sim, &phasors) {
                    let m_now = lanes_mech($x, $v, $x2, $v2);
                    let r = &mut $rec[$g];
                    record_hits_cold(&ok, &mut *r.0, r.1, r.2, (&m0, &m_now), phasors, step);
                }
            )+
        }
        $(
            $hot[$g] = ($x, $v, $x2, $v2, $cd, $sd);
            ($alive[$g], $nloc[$g]) = ($al, $nl);
        )+
    }};
}

/// Lanes per group on the AVX2 path: 16 (f32) or 8 (f64), two AVX2 registers' worth. Measured
/// on the 2-core EPYC (whole forced `sweep`, 65,536 × 20,000 steps): f32 with 16 lanes 3.4–3.6 s,
/// with 32 lanes 3.8–3.9 s before the kernels fused their multiply-adds and 11–12 s after (the
/// compiler no longer vectorises 32-element groups with `mul_add` in them), with 24 lanes 8–10 s;
/// f64 with 8 lanes 5.8 s, with 16 lanes 8.0 s.
pub const LANES_F32: usize = 16;
pub const LANES_F64: usize = 8;
/// Lanes per group on the AVX-512 path: f32 one AVX-512 register's worth (32, two registers, was
/// faster before FMA, but 32-element groups with `mul_add` are no longer vectorised: the loop's
/// disassembly had 3.4× the scalar arithmetic and 2.3× the stack traffic of the AVX2 loop's; on
/// a Zen 5 EPYC 3× slower, and vectorised by a raised SLP budget, still slower from spills,
/// docs/performance.md; groups interleave instead, `GROUPS_F32_AVX512`), f64 two registers'
/// worth.
pub const LANES_F32_AVX512: usize = 16;
pub const LANES_F64_AVX512: usize = 16;
/// Groups of `LANES_F32_AVX512` lanes whose shared quiet steps run interleaved on the AVX-512
/// path, f32 (`quiet_shared`): one such group is one register per value, one dependency chain,
/// and the FMA units wait on its latency; more chains hide it, as the C loop's interleaved
/// registers do (benches/c/forced_rk4.c). On a Zen 5 EPYC, forced long transient: one group
/// 5.0–5.1 s, two 3.1–3.5 s, three 2.6–3.1 s, four 2.7–2.9 s (docs/performance.md). The other
/// paths' groups are two registers per value already.
pub const GROUPS_F32_AVX512: usize = 3;

/// The vector instruction set the lanes loop runs with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    /// What the build targets (AVX2 with the repository's `.cargo/config.toml`).
    Base,
    /// AVX-512 (F, VL, DQ, BW), when the CPU has it.
    Avx512,
}

impl Simd {
    /// The best level this CPU supports; `DUFFSWEEP_CPU_SIMD=base` (or `avx2`) forces the
    /// build's own level, for comparisons.
    pub fn detect() -> Simd {
        static LEVEL: std::sync::OnceLock<Simd> = std::sync::OnceLock::new();
        *LEVEL.get_or_init(|| {
            let forced_base = matches!(simd_env().map(|e| e.1).as_deref(), Some("base" | "avx2"));
            if !forced_base && Simd::Avx512.available() {
                Simd::Avx512
            } else {
                Simd::Base
            }
        })
    }

    /// Checks `DUFFSWEEP_CPU_SIMD`: unset or empty (the best level), `base` or `avx2` (the
    /// build's own), `avx512` where this CPU has it; anything else is refused, so that a
    /// comparison never runs on a level it did not ask for.
    pub fn check_env() -> crate::error::Result<()> {
        let Some((v, level)) = simd_env() else {
            return Ok(());
        };
        match level.as_str() {
            "" | "base" | "avx2" => Ok(()),
            "avx512" if Simd::Avx512.available() => Ok(()),
            "avx512" => Err(crate::error::Error::invalid(
                "DUFFSWEEP_CPU_SIMD",
                &v,
                "this CPU has no AVX-512 (F, VL, DQ and BW); use base, or leave it unset",
            )),
            _ => Err(crate::error::Error::invalid(
                "DUFFSWEEP_CPU_SIMD",
                &v,
                "base or avx2 (the build's own vector level), avx512, or unset (the best this \
                 CPU has)",
            )),
        }
    }

    /// Whether this CPU can run this level.
    pub fn available(self) -> bool {
        match self {
            Simd::Base => true,
            Simd::Avx512 => avx512_available(),
        }
    }

    /// Its name, as the metadata and `duffsweep info` print it.
    pub fn name(self) -> &'static str {
        match self {
            Simd::Avx512 => "AVX-512",
            Simd::Base if cfg!(target_feature = "avx2") => "AVX2",
            Simd::Base => "baseline SIMD",
        }
    }
}

/// `DUFFSWEEP_CPU_SIMD` where it is set: as given (lossily, for a message), and trimmed in lower
/// case (a value that is not Unicode reads as one no level has, so `check_env` refuses it);
/// `detect` and `check_env` read it through here alike.
fn simd_env() -> Option<(String, String)> {
    let v = std::env::var_os("DUFFSWEEP_CPU_SIMD")?;
    let level = match v.to_str() {
        Some(t) => t.trim().to_ascii_lowercase(),
        None => "\u{fffd}".to_string(),
    };
    Some((v.to_string_lossy().into_owned(), level))
}

#[cfg(target_arch = "x86_64")]
fn avx512_available() -> bool {
    is_x86_feature_detected!("avx512f")
        && is_x86_feature_detected!("avx512vl")
        && is_x86_feature_detected!("avx512dq")
        && is_x86_feature_detected!("avx512bw")
}

#[cfg(not(target_arch = "x86_64"))]
fn avx512_available() -> bool {
    false
}

/// Integrates one trajectory over the whole run with the scalar twin (`ensemble::run_steps`).
pub fn run_one<F: Real>(cfg: &SweepConfig, inp: &Inputs) -> Traj<F> {
    let sim = sim_for::<F>(cfg);
    let p = traj_params::<F>(inp);
    let mut t = init_one::<F>(cfg, inp);
    run_steps(&mut t, &p, &sim, 0, sim.total_steps);
    t
}

fn lanes_of<F: Real, const L: usize>(v: &[F]) -> Lanes<F, L> {
    let mut a = [v[0]; L];
    a[..v.len()].copy_from_slice(v);
    Lanes(a)
}

/// [`run_interleaved`] compiled with AVX-512 enabled; everything it calls on the hot path is
/// `#[inline(always)]`, so the whole lanes loop is generated for AVX-512.
///
/// Calling it needs `unsafe` outside AVX-512 code: the CPU must have AVX-512 F, VL, DQ and BW
/// ([`Simd::Avx512`]`.available()`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw")]
fn run_interleaved_avx512<F: Real, const L: usize, const G: usize>(
    cfg: &SweepConfig,
    inputs: &[Inputs],
    starts: &[Traj<F>],
) -> Vec<Traj<F>> {
    run_interleaved::<F, L, G, true>(cfg, inputs, starts)
}

/// Integrates up to `G`·`L` trajectories, from `starts`, as groups of `L` lanes, with the lanes
/// loop compiled for `simd` (see [`run_interleaved`]).
///
/// # Panics
/// If this CPU cannot run `simd`.
pub fn run_groups_with<F: Real, const L: usize, const G: usize>(
    simd: Simd,
    cfg: &SweepConfig,
    inputs: &[Inputs],
    starts: &[Traj<F>],
) -> Vec<Traj<F>> {
    assert!(
        simd.available(),
        "{} is not available on this CPU",
        simd.name()
    );
    match simd {
        Simd::Base => run_interleaved::<F, L, G, false>(cfg, inputs, starts),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has the features, checked just above.
        #[allow(unsafe_code)]
        Simd::Avx512 => unsafe { run_interleaved_avx512::<F, L, G>(cfg, inputs, starts) },
        #[cfg(not(target_arch = "x86_64"))]
        Simd::Avx512 => unreachable!(),
    }
}

/// Integrates up to `G`·`L` trajectories from `starts` as groups of `L` lanes: when there are
/// `G` groups, the quiet steps they all share run interleaved first (`quiet_shared`), then each
/// group runs the rest alone (`run_group_as`, from the states the shared steps left). Every lane
/// does the same arithmetic either way, so the bits are the same.
#[inline(always)]
fn run_interleaved<F: Real, const L: usize, const G: usize, const AVX512: bool>(
    cfg: &SweepConfig,
    inputs: &[Inputs],
    starts: &[Traj<F>],
) -> Vec<Traj<F>> {
    // The model's and method's branches in the step fold away when they are constants.
    match (
        cfg.model == crate::models::Model::Coupled,
        cfg.method == crate::config::Method::Rk4,
    ) {
        (true, true) => run_interleaved_as::<F, L, G, true, true, AVX512>(cfg, inputs, starts),
        (true, false) => run_interleaved_as::<F, L, G, true, false, AVX512>(cfg, inputs, starts),
        (false, true) => run_interleaved_as::<F, L, G, false, true, AVX512>(cfg, inputs, starts),
        (false, false) => run_interleaved_as::<F, L, G, false, false, AVX512>(cfg, inputs, starts),
    }
}

#[inline(always)]
fn run_interleaved_as<
    F: Real,
    const L: usize,
    const G: usize,
    const COUPLED: bool,
    const RK4: bool,
    const AVX512: bool,
>(
    cfg: &SweepConfig,
    inputs: &[Inputs],
    starts: &[Traj<F>],
) -> Vec<Traj<F>> {
    assert!(!inputs.is_empty() && inputs.len() <= G * L && starts.len() == inputs.len());
    let range = |g: usize| g * L..((g + 1) * L).min(inputs.len());
    let advanced;
    let group_starts: Vec<&[Traj<F>]> = if G > 1 && inputs.len() > (G - 1) * L {
        advanced = quiet_shared::<F, L, G, COUPLED, RK4>(cfg, inputs, starts);
        (0..G).map(|g| &advanced[g][..range(g).len()]).collect()
    } else {
        (0..inputs.len().div_ceil(L))
            .map(|g| &starts[range(g)])
            .collect()
    };
    let mut out = Vec::with_capacity(inputs.len());
    for (g, st) in group_starts.into_iter().enumerate() {
        out.extend(run_group_as::<F, L, COUPLED, RK4, AVX512>(
            cfg,
            &inputs[range(g)],
            st,
        ));
    }
    out
}

/// `G` groups' start states (`starts[g·L..]` for `inputs[g·L..]`, each group padded to `L`
/// lanes with its last trajectory) advanced through the quiet steps that all their lanes share
/// (from the starts' step to the first step of any lane's fit or of the measurement: the span
/// `run_group_as` gives `run_quiet` first), interleaved: `quiet_blocks` on the `G` groups
/// before the sections begin, `quiet_sec_steps` from there; `run_group_as` takes them on from
/// there.
#[inline(always)]
fn quiet_shared<F: Real, const L: usize, const G: usize, const COUPLED: bool, const RK4: bool>(
    cfg: &SweepConfig,
    inputs: &[Inputs],
    starts: &[Traj<F>],
) -> [Vec<Traj<F>>; G] {
    let sim = sim_for::<F>(cfg);
    let range = |g: usize| g * L..((g + 1) * L).min(inputs.len());
    let mut trajs: [Vec<Traj<F>>; G] = std::array::from_fn(|g| {
        let s = &starts[range(g)];
        (0..L).map(|l| s[l.min(s.len() - 1)].clone()).collect()
    });
    let params: [_; G] = std::array::from_fn(|g| lane_params::<F, L>(&inputs[range(g)]));
    let from = starts[0].steps_done;
    debug_assert!(starts.iter().all(|t| t.steps_done == from));
    let to = cfg.stop_at.unwrap_or(sim.total_steps).min(sim.total_steps);
    let mut end = to;
    for t in &trajs {
        let fit_from: [u32; L] = std::array::from_fn(|l| t[l].fit_from);
        end = end.min(quiet_end(&sim, &fit_from, from, to));
    }
    if end <= from {
        return trajs;
    }
    // Without sections before `split` (in blocks), recording them from there (step by step),
    // as `run_quiet` splits a group's quiet steps.
    let split = if sim.sec_k > 0 {
        sim.sec_from.clamp(from, end)
    } else {
        end
    };
    let lane =
        |g: usize, f: fn(&Traj<F>) -> F| -> [F; L] { std::array::from_fn(|l| f(&trajs[g][l])) };
    let mut hot: [Hot<F, L>; G] = std::array::from_fn(|g| {
        let (x, v, x2, v2) = (
            lane(g, |t| t.x),
            lane(g, |t| t.v),
            lane(g, |t| t.x2),
            lane(g, |t| t.v2),
        );
        (x, v, x2, v2, lane(g, |t| t.cd), lane(g, |t| t.sd))
    });
    let rot: [([F; L], [F; L]); G] =
        std::array::from_fn(|g| (lane(g, |t| t.rc), lane(g, |t| t.rs)));
    let mut alive: [[bool; L]; G] =
        std::array::from_fn(|g| std::array::from_fn(|l| trajs[g][l].status != STATUS_DIVERGED));
    let mut nloc: [[u32; L]; G] =
        std::array::from_fn(|g| std::array::from_fn(|l| trajs[g][l].nloc));
    let pl: [_; G] = std::array::from_fn(|g| &params[g].1);
    let k = (COUPLED, RK4, Lanes([sim.dt; L]), sim.diverge_bound);
    let mut ps = params.iter().map(|p| &p.0[..]);
    let mut rec: [Rec<F>; G] = trajs
        .each_mut()
        .map(|t| (&mut t[..], ps.next().unwrap_or(&[]), &sim));
    quiet_blocks::<F, L, G>(
        pl,
        k,
        rot,
        from..split,
        &mut hot,
        &mut alive,
        &mut nloc,
        &mut rec,
    );
    quiet_sec_steps::<F, L, G>(
        pl,
        k,
        rot,
        split..end,
        &mut hot,
        &mut alive,
        &mut nloc,
        &mut rec,
    );
    for (g, group) in trajs.iter_mut().enumerate() {
        for (l, t) in group.iter_mut().enumerate() {
            let h = &hot[g];
            (t.x, t.v, t.x2, t.v2, t.cd, t.sd) = (h.0[l], h.1[l], h.2[l], h.3[l], h.4[l], h.5[l]);
            t.nloc = nloc[g][l];
            if !alive[g][l] {
                t.status = STATUS_DIVERGED;
            }
            t.steps_done = end;
        }
    }
    trajs
}

/// Integrates up to `L` trajectories side by side (see the module doc), from the start states
/// `starts[i]` of `inputs[i]` (the initial conditions, a ramp's continuation, a checkpoint's
/// segment or the states `quiet_shared` left), with the build's own vector instructions
/// (`AVX512` false) or inside [`run_interleaved_avx512`] (true: its out-of-line callee then takes
/// its AVX-512 copy too).
#[inline(always)]
fn run_group_as<
    F: Real,
    const L: usize,
    const COUPLED: bool,
    const RK4: bool,
    const AVX512: bool,
>(
    cfg: &SweepConfig,
    inputs: &[Inputs],
    starts: &[Traj<F>],
) -> Vec<Traj<F>> {
    assert!(!inputs.is_empty() && inputs.len() <= L && starts.len() == inputs.len());
    let sim = sim_for::<F>(cfg);
    let used = inputs.len();
    // Pad the group with copies of its last trajectory; their results are dropped.
    let mut trajs: Vec<Traj<F>> = (0..L).map(|l| starts[l.min(used - 1)].clone()).collect();
    let (ps, pl) = lane_params::<F, L>(inputs);
    let (
        (mut x, mut v, mut x2, mut v2),
        (mut cd, mut sd, mut rc, mut rs),
        (mut u, mut w, mut peak, mut acc),
        (mut nloc, fit_from, mut alive, mut d),
    ) = load_group::<F, L>(&trajs);
    let mut pk = 0; // the peak's buffer read from (see `track_peak`)
    let forced = sim.model == MODEL_FORCED;
    debug_assert_eq!(COUPLED, sim.model == MODEL_COUPLED);
    debug_assert_eq!(RK4, sim.method == METHOD_RK4);
    let (coupled, rk4) = (COUPLED, RK4);
    let dt = sim.dt;
    let dtl = Lanes([dt; L]);
    let sections = sim.sec_k > 0;
    // du = Ω̂·dt·N/2π, evaluated in the order of `sample_clock`.
    let per_2pi = F::from_f64(NFIT as f64) / F::from_f64(TWO_PI);
    let (one, zero) = (F::from_f64(1.0), F::from_f64(0.0));
    let bound = sim.diverge_bound;
    let tangent = sim.lyap != 0;
    // From where the starts are (0, or a segment's end) to the end, or to `cfg.stop_at`.
    let from = trajs[0].steps_done;
    debug_assert!(trajs.iter().all(|t| t.steps_done == from));
    let to = cfg.stop_at.unwrap_or(sim.total_steps).min(sim.total_steps);
    // Steps before any fit or measurement, with no tangent: mechanics (and sections) alone.
    let quiet_to = quiet_end(&sim, &fit_from, from, to);
    let (mut h, span) = ((x, v, x2, v2, cd, sd), from..quiet_to);
    let rec = (&mut trajs[..], &ps[..], &sim);
    let k = (coupled, rk4, dtl, bound);
    run_quiet(&pl, k, (rc, rs), span, &mut h, &mut alive, &mut nloc, rec);
    (x, v, x2, v2, cd, sd) = h;
    // From the last lane's first fitted step on, every lane running and before any sections,
    // `fit_run` takes the steps that cross nothing; the loop below takes the step it stops at.
    let fit_max = fit_from.iter().copied().max().unwrap_or(0);
    let free_to = if sections { sim.sec_from.min(to) } else { to };
    let mut step = quiet_to;
    // The forced model's slot-boundary pushes of lanes that crossed together, put off on the
    // AVX-512 f32 path (a group is one register per value there, and a step's chain leaves the
    // core room for a push's; on the AVX2 path and in f64 it made the run slower). Off by a
    // constant in the coupled instantiation: its queue's code alone made that run slower.
    let defer_pushes = !COUPLED && forced && AVX512 && F::WIDTH == Width::F32;
    let mut deferred = Deferred::<F, L>::default();
    while step < to {
        if step >= fit_max && step < free_to && alive.iter().all(|&a| a) {
            let mut fs = FitHot {
                x: &mut x,
                v: &mut v,
                x2: &mut x2,
                v2: &mut v2,
                cd: &mut cd,
                sd: &mut sd,
                u: &mut u,
                acc: &mut acc,
                peak: &mut peak,
                pk: &mut pk,
                nloc: &mut nloc,
                d: &mut d,
            };
            let fit = (&pl, k, (rc, rs), &w, &fit_from);
            let pushes = (&mut deferred, &mut trajs[..], &ps[..]);
            step = fit_run::<F, L, AVX512>(fit, step..free_to, &mut fs, &sim, pushes, defer_pushes);
            if step >= to {
                break;
            }
        }
        // Every push put off runs before the general step reads or crosses anything.
        deferred.flush(&mut trajs, &ps, &sim);
        if tangent && lyap_due(&sim, step) {
            renorm_lanes(&mut trajs, &mut d, &alive, &sim, step);
        }
        let (m0, m1, cd1, sd1) =
            lanes_step(&pl, (coupled, rk4, dtl), (x, v, x2, v2), (cd, sd), (rc, rs));
        let d1 = if tangent {
            lanes_tangent(&pl, (coupled, rk4, dtl), m0, d, (cd, sd), (rc, rs))
        } else {
            d
        };
        let (cd_old, sd_old, u_old, rc_old, rs_old) = (cd, sd, u, rc, rs);
        // Branch-free per-lane bookkeeping (divergence, store, clock, local time) that vectorises.
        let ok = lanes_ok(&alive, &m1, bound);
        alive = ok;
        if tangent {
            for l in 0..L {
                if ok[l] {
                    set_lane_mech(&mut d, l, lane_mech(&d1, l));
                }
            }
        }
        store_running!(ok, m1, cd1, sd1 => x, v, x2, v2, cd, sd);
        let mut crossing = [false; L];
        let mut free_fit = [false; L];
        let mut all_fit = true;
        for l in 0..L {
            let fitting = ok[l] & (step >= fit_from[l]);
            all_fit &= fitting;
            let du = w[l] * dt * per_2pi;
            let un = u[l] + du;
            // A boundary, or the forced model's first fitted step: the scalar sample clock.
            let special = (un >= one) | (forced & (step == fit_from[l]));
            crossing[l] = fitting & special;
            free_fit[l] = fitting & !special;
            // u + 0 is u (the clock is never −0): selecting the increment, not the stored
            // value, keeps the store plain (a select of the value it overwrites compiles to
            // a masked store, slow on AMD).
            u[l] += if fitting { du } else { zero };
            nloc[l] += ok[l] as u32;
        }
        let cross = crossing.iter().fold(false, |a, &c| a | c);
        // The accumulators before this step's `slot_step`: what a crossing lane's scalar sample
        // clock starts from.
        let acc0 = acc;
        if all_fit {
            // Every lane fits (the common case): `slot_step` on all of them, no blend; the
            // crossing lanes' own values are replaced by their sample clock below.
            acc = slot_step(acc, coupled, Lanes(cd), Lanes(sd), m1);
        } else if free_fit.iter().fold(false, |a, &c| a | c) {
            // The fit's work on the lanes whose step crosses no slot boundary, blended in.
            let a = slot_step(acc, coupled, Lanes(cd), Lanes(sd), m1);
            blend_sums(&mut acc, &a, &free_fit, coupled);
        }
        if step >= sim.measure_step {
            pk = track_peak(&mut peak, pk, &alive, &x);
        }
        // The state after the step, as stored (a stopped lane keeps its last state).
        let m_now = lanes_mech(x, v, x2, v2);
        if cross {
            // The lanes whose step crosses exactly one slot boundary (past the forced model's
            // fit start) take the sample clock lane-wise when there are enough of them.
            let two = one + one;
            let lanewise: [bool; L] = std::array::from_fn(|l| {
                crossing[l] & (u[l] >= one) & (u[l] < two) & !(forced & (step == fit_from[l]))
            });
            let lanewise_on = lanewise.iter().filter(|&&c| c).count() >= LANEWISE_MIN;
            if lanewise_on {
                let hot = CrossHot {
                    cd: &mut cd,
                    sd: &mut sd,
                    rc: &mut rc,
                    rs: &mut rs,
                    u: &mut u,
                    w: &mut w,
                    nloc: &mut nloc,
                    acc: &mut acc,
                };
                let before = (&m0, (cd_old, sd_old), u_old, &acc0);
                // Not where sections are recorded: they read the lanes' `Traj`s in this step.
                let defer = (defer_pushes & (step < free_to)).then_some(&mut deferred);
                cross_lanes(
                    &lanewise, &mut trajs, &ps, &sim, coupled, before, &m_now, hot, step, defer,
                );
            }
            // The other crossing lanes run the scalar sample clock.
            for l in 0..L {
                if !crossing[l] || (lanewise_on & lanewise[l]) {
                    continue;
                }
                let t = &mut trajs[l];
                let (l0, l1) = (lane_mech(&m0, l), lane_mech(&m_now, l));
                (t.cd, t.sd, t.rc, t.rs) = (cd[l], sd[l], rc[l], rs[l]);
                (t.u, t.omega_hat, t.nloc) = (u_old[l], w[l], nloc[l] - 1);
                set_lane(&mut *t, &acc0, l);
                sample_clock(t, &ps[l], &sim, l0, l1, cd_old[l], sd_old[l], step);
                (cd[l], sd[l], rc[l], rs[l]) = (t.cd, t.sd, t.rc, t.rs);
                (u[l], w[l], nloc[l]) = (t.u, t.omega_hat, t.nloc + 1);
                get_lane(&mut acc, t, l);
            }
        }
        if sections && step >= sim.sec_from {
            let phasors = [cd, sd, cd_old, sd_old, rc_old, rs_old];
            record_lane_sections(&mut trajs, &ok, &ps, &sim, (&m0, &m_now), phasors, step);
        }
        step += 1;
    }
    deferred.flush(&mut trajs, &ps, &sim);
    let state = (
        (x, v, x2, v2),
        (cd, sd, rc, rs),
        (u, w, peak, acc),
        (nloc, fit_from, alive, d),
    );
    store_group(&mut trajs, state, pk, to.max(from));
    trajs.truncate(used);
    trajs
}

/// A group's state in the lanes loop's own arrays: the mechanics (x, v, x2, v2); the force
/// phasor and half-step rotation (cd, sd, rc, rs); the clock, Ω̂, the peak (two buffers, see
/// `track_peak`) and the open slots; the local times, the fit's first steps, the running flags
/// and the tangent.
type GroupState<F, const L: usize> = (
    ([F; L], [F; L], [F; L], [F; L]),
    ([F; L], [F; L], [F; L], [F; L]),
    ([F; L], [F; L], [[F; L]; 2], SlotAcc<Lanes<F, L>>),
    ([u32; L], [u32; L], [bool; L], Mech<Lanes<F, L>>),
);

/// A group's state from its lanes' `Traj`s (a start from a checkpoint's segment may hold
/// stopped lanes).
#[inline(always)]
fn load_group<F: Real, const L: usize>(trajs: &[Traj<F>]) -> GroupState<F, L> {
    let hot = |f: fn(&Traj<F>) -> F| -> [F; L] { std::array::from_fn(|l| f(&trajs[l])) };
    let lanes = |f: fn(&Traj<F>) -> F| Lanes(hot(f));
    let acc = SlotAcc {
        gc: lanes(|t| t.gc),
        gs: lanes(|t| t.gs),
        kxc: lanes(|t| t.kxc),
        kxs: lanes(|t| t.kxs),
        k2c: lanes(|t| t.k2c),
        k2s: lanes(|t| t.k2s),
    };
    let d = Mech {
        x: lanes(|t| t.tx),
        v: lanes(|t| t.tv),
        x2: lanes(|t| t.tx2),
        v2: lanes(|t| t.tv2),
    };
    (
        (hot(|t| t.x), hot(|t| t.v), hot(|t| t.x2), hot(|t| t.v2)),
        (hot(|t| t.cd), hot(|t| t.sd), hot(|t| t.rc), hot(|t| t.rs)),
        (
            hot(|t| t.u),
            hot(|t| t.omega_hat),
            [hot(|t| t.peak); 2],
            acc,
        ),
        (
            std::array::from_fn(|l| trajs[l].nloc),
            std::array::from_fn(|l| trajs[l].fit_from),
            std::array::from_fn(|l| trajs[l].status != STATUS_DIVERGED),
            d,
        ),
    )
}

/// A group's state back into its lanes' `Traj`s (the peak from buffer `pk`), `steps_done` the
/// step they reached; a lane that stopped is marked diverged.
#[inline(always)]
fn store_group<F: Real, const L: usize>(
    trajs: &mut [Traj<F>],
    state: GroupState<F, L>,
    pk: usize,
    steps_done: u32,
) {
    let ((x, v, x2, v2), (cd, sd, rc, rs), (u, w, peak, acc), (nloc, _, alive, d)) = state;
    for (l, t) in trajs.iter_mut().enumerate() {
        (t.x, t.v, t.x2, t.v2) = (x[l], v[l], x2[l], v2[l]);
        let dl = lane_mech(&d, l);
        (t.tx, t.tv, t.tx2, t.tv2) = (dl.x, dl.v, dl.x2, dl.v2);
        (t.cd, t.sd, t.rc, t.rs) = (cd[l], sd[l], rc[l], rs[l]);
        (t.u, t.omega_hat, t.peak, t.nloc) = (u[l], w[l], peak[pk][l], nloc[l]);
        set_lane(t, &acc, l);
        if !alive[l] {
            t.status = STATUS_DIVERGED;
        }
        debug_assert!(t.status == STATUS_RUNNING || !alive[l]);
        t.steps_done = steps_done;
    }
}

/// The open slots' sums `new` into `acc` on the lanes `on` (`slot_step`'s on the lanes whose
/// fitted step crosses no boundary, where not every lane fits); x2's only if `coupled`.
#[inline(always)]
fn blend_sums<F: Real, const L: usize>(
    acc: &mut SlotAcc<Lanes<F, L>>,
    new: &SlotAcc<Lanes<F, L>>,
    on: &[bool; L],
    coupled: bool,
) {
    let blend = |new: &Lanes<F, L>, old: &mut Lanes<F, L>| {
        for l in 0..L {
            old.0[l] = if on[l] { new.0[l] } else { old.0[l] };
        }
    };
    blend(&new.kxc, &mut acc.kxc);
    blend(&new.kxs, &mut acc.kxs);
    if coupled {
        blend(&new.k2c, &mut acc.k2c);
        blend(&new.k2s, &mut acc.k2s);
    }
}

/// `fit_steps` (with the tangent, `fit_steps_tangent`) over `steps` of a group that `fit` and
/// `h` describe, the forced model's pushes put off at the last crossing (`pushes`: the queue,
/// the group's states and parameters) running one after each of its first steps where `defer`
/// (see `cross::Deferred`); returns the first step not taken, as `fit_steps` does.
#[allow(clippy::type_complexity)]
#[inline(always)]
fn fit_run<F: Real, const L: usize, const AVX512: bool>(
    (pl, k, r, w, fit_from): (
        &TrajParams<Lanes<F, L>>,
        (bool, bool, Lanes<F, L>, F),
        ([F; L], [F; L]),
        &[F; L],
        &[u32; L],
    ),
    steps: std::ops::Range<u32>,
    h: &mut FitHot<'_, F, L>,
    sim: &Sim<F>,
    (deferred, trajs, ps): (&mut Deferred<F, L>, &mut [Traj<F>], &[TrajParams<F>]),
    defer: bool,
) -> u32 {
    let tangent = sim.lyap != 0;
    macro_rules! fit_span {
        ($span:expr) => {
            if tangent {
                fit_steps_tangent::<F, L, AVX512>(pl, k, r, w, fit_from, $span, h, sim)
            } else {
                fit_steps::<F, L, false>(pl, k, r, w, fit_from, $span, h, sim)
            }
        };
    }
    let mut step = steps.start;
    while defer && !deferred.is_empty() && step < steps.end {
        let next = fit_span!(step..step + 1);
        deferred.run_one(trajs, ps, sim);
        if next == step {
            return step;
        }
        step = next;
    }
    fit_span!(step..steps.end)
}

/// The state `fit_steps` advances: a group's mechanics, clock, open slots, peak and local times.
struct FitHot<'a, F, const L: usize> {
    x: &'a mut [F; L],
    v: &'a mut [F; L],
    x2: &'a mut [F; L],
    v2: &'a mut [F; L],
    cd: &'a mut [F; L],
    sd: &'a mut [F; L],
    u: &'a mut [F; L],
    acc: &'a mut SlotAcc<Lanes<F, L>>,
    peak: &'a mut [[F; L]; 2],
    pk: &'a mut usize,
    nloc: &'a mut [u32; L],
    /// The tangent of `--lyapunov` (advanced with `TANGENT` only).
    d: &'a mut Mech<Lanes<F, L>>,
}

/// The fitted steps of `steps` in which no lane's clock crosses a slot boundary, while every
/// lane runs (see `run_group_as`, whose loop does exactly this arithmetic on such a step:
/// `step_mech`, with `TANGENT` the tangent's `step_tangent`, the stores, `slot_step` on every
/// lane, the clock, the local time and, in the measuring window, the peak); returns the first
/// step it did not take: the end of `steps`, a step in which some lane's clock crosses a
/// boundary, the forced model's fit starts or the tangent is renormalised (`lyap_due`), or one
/// after which some lane fails `lanes_ok` (nothing of that step is kept).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fit_steps<F: Real, const L: usize, const TANGENT: bool>(
    pl: &TrajParams<Lanes<F, L>>,
    (coupled, rk4, dtl, bound): (bool, bool, Lanes<F, L>, F),
    (rc, rs): ([F; L], [F; L]),
    w: &[F; L],
    fit_from: &[u32; L],
    steps: std::ops::Range<u32>,
    h: &mut FitHot<'_, F, L>,
    sim: &Sim<F>,
) -> u32 {
    let forced = sim.model == MODEL_FORCED;
    let per_2pi = F::from_f64(NFIT as f64) / F::from_f64(TWO_PI);
    let one = F::from_f64(1.0);
    let dt = sim.dt;
    let all_running = [true; L];
    let (mut x, mut v, mut x2, mut v2, mut cd, mut sd) = (*h.x, *h.v, *h.x2, *h.v2, *h.cd, *h.sd);
    let (mut u, mut acc, mut pk) = (*h.u, *h.acc, *h.pk);
    let du: [F; L] = std::array::from_fn(|l| w[l] * dt * per_2pi);
    let mut step = steps.start;
    while step < steps.end {
        let mut special = false;
        for l in 0..L {
            special |= (u[l] + du[l] >= one) | (forced & (step == fit_from[l]));
        }
        if special || (TANGENT && lyap_due(sim, step)) {
            break;
        }
        let (m0, m1, cd1, sd1) =
            lanes_step(pl, (coupled, rk4, dtl), (x, v, x2, v2), (cd, sd), (rc, rs));
        // The tangent is read and written through `h` only with `TANGENT` (the plain run
        // measured 5 % slower carrying a copy of it).
        let d1 =
            TANGENT.then(|| lanes_tangent(pl, (coupled, rk4, dtl), m0, *h.d, (cd, sd), (rc, rs)));
        if !lanes_ok(&all_running, &m1, bound).iter().all(|&o| o) {
            break;
        }
        if let Some(d1) = d1 {
            *h.d = d1;
        }
        (x, v, x2, v2) = (m1.x.0, m1.v.0, m1.x2.0, m1.v2.0);
        (cd, sd) = (cd1.0, sd1.0);
        acc = slot_step(acc, coupled, Lanes(cd), Lanes(sd), m1);
        for l in 0..L {
            u[l] += du[l];
        }
        if step >= sim.measure_step {
            pk = track_peak_all(h.peak, pk, &x);
        }
        step += 1;
    }
    let n = step - steps.start;
    for c in h.nloc.iter_mut() {
        *c += n;
    }
    (*h.x, *h.v, *h.x2, *h.v2, *h.cd, *h.sd) = (x, v, x2, v2, cd, sd);
    (*h.u, *h.acc, *h.pk) = (u, acc, pk);
    step
}

/// `fit_steps` with the tangent, out of line: inlined beside the plain one, it made the plain
/// run 3 % slower. Out of line it keeps the crate's target features, so the AVX-512 loop
/// (`AVX512`) calls a copy compiled for AVX-512.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fit_steps_tangent<F: Real, const L: usize, const AVX512: bool>(
    pl: &TrajParams<Lanes<F, L>>,
    k: (bool, bool, Lanes<F, L>, F),
    r: ([F; L], [F; L]),
    w: &[F; L],
    fit_from: &[u32; L],
    steps: std::ops::Range<u32>,
    h: &mut FitHot<'_, F, L>,
    sim: &Sim<F>,
) -> u32 {
    #[cfg(target_arch = "x86_64")]
    if AVX512 {
        // SAFETY: `AVX512` is true only inside `run_interleaved_avx512`, which runs after the
        // CPU's AVX-512 F, VL, DQ and BW were checked (`run_groups_with`).
        #[allow(unsafe_code)]
        return unsafe { fit_steps_tangent_avx512(pl, k, r, w, fit_from, steps, h, sim) };
    }
    fit_steps_tangent_base(pl, k, r, w, fit_from, steps, h, sim)
}

/// [`fit_steps_tangent`]'s copy for the build's own vector instructions.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn fit_steps_tangent_base<F: Real, const L: usize>(
    pl: &TrajParams<Lanes<F, L>>,
    k: (bool, bool, Lanes<F, L>, F),
    r: ([F; L], [F; L]),
    w: &[F; L],
    fit_from: &[u32; L],
    steps: std::ops::Range<u32>,
    h: &mut FitHot<'_, F, L>,
    sim: &Sim<F>,
) -> u32 {
    fit_steps::<F, L, true>(pl, k, r, w, fit_from, steps, h, sim)
}

/// [`fit_steps_tangent`]'s copy compiled for AVX-512 (the CPU must have F, VL, DQ and BW).
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[inline(never)]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw")]
fn fit_steps_tangent_avx512<F: Real, const L: usize>(
    pl: &TrajParams<Lanes<F, L>>,
    k: (bool, bool, Lanes<F, L>, F),
    r: ([F; L], [F; L]),
    w: &[F; L],
    fit_from: &[u32; L],
    steps: std::ops::Range<u32>,
    h: &mut FitHot<'_, F, L>,
    sim: &Sim<F>,
) -> u32 {
    fit_steps::<F, L, true>(pl, k, r, w, fit_from, steps, h, sim)
}

/// Where a group's quiet steps (`quiet_steps`) end: at the first step of any lane's fit or of
/// the measurement, within `from..to`; at `from` with a tangent.
fn quiet_end<F: Real, const L: usize>(
    sim: &Sim<F>,
    fit_from: &[u32; L],
    from: u32,
    to: u32,
) -> u32 {
    if sim.lyap != 0 {
        return from;
    }
    let fit = fit_from.iter().copied().min().unwrap_or(0);
    to.min(fit).min(sim.measure_step).max(from)
}

/// What recording sections in the quiet steps needs: the group's states, each lane's
/// parameters, the run's settings.
type Rec<'a, F> = (&'a mut [Traj<F>], &'a [TrajParams<F>], &'a Sim<F>);

/// The quiet steps `span` of a group: those before `sim.sec_from` (all, without sections)
/// without recording, the rest recording the sections.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn run_quiet<F: Real, const L: usize>(
    pl: &TrajParams<Lanes<F, L>>,
    k: (bool, bool, Lanes<F, L>, F),
    rot: ([F; L], [F; L]),
    span: std::ops::Range<u32>,
    hot: &mut Hot<F, L>,
    alive: &mut [bool; L],
    nloc: &mut [u32; L],
    mut rec: Rec<F>,
) {
    let split = if rec.2.sec_k > 0 {
        rec.2.sec_from.clamp(span.start, span.end)
    } else {
        span.end
    };
    quiet_blocks_one::<F, L>(pl, k, rot, span.start..split, hot, alive, nloc, &mut rec);
    quiet_steps::<F, L, true>(pl, k, rot, split..span.end, hot, alive, nloc, &mut rec);
}

/// Steps per block of `quiet_blocks`.
const QUIET_BLOCK: u32 = 64;

/// The quiet steps `steps` without sections, in blocks of `QUIET_BLOCK` steps that test for
/// divergence once, at their end: while every lane runs, a block takes the steps with nothing
/// but `step_mech` and each lane's largest |x| (and |x2|); it stands if every lane passes
/// `lanes_ok` at every step, which is exactly when those largest values are within the bound
/// and the final state is finite (a non-finite state stays non-finite: NaN and ∞ propagate
/// through the step). Otherwise the block is taken again from its start by `quiet_steps`, step
/// by step, so a diverging lane still stops at its last state that passes, and the bits are
/// those of `quiet_steps` either way.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn quiet_blocks_one<F: Real, const L: usize>(
    pl: &TrajParams<Lanes<F, L>>,
    (coupled, rk4, dtl, bound): (bool, bool, Lanes<F, L>, F),
    (rc, rs): ([F; L], [F; L]),
    steps: std::ops::Range<u32>,
    hot: &mut Hot<F, L>,
    alive: &mut [bool; L],
    nloc: &mut [u32; L],
    rec: &mut Rec<F>,
) {
    let k = (coupled, rk4, dtl, bound);
    let zero = F::from_f64(0.0);
    let mut at = steps.start;
    while at < steps.end {
        let n = (steps.end - at).min(QUIET_BLOCK);
        if alive.iter().all(|&a| a) {
            let (mut x, mut v, mut x2, mut v2, mut cd, mut sd) = *hot;
            let (mut hx, mut hx2) = ([zero; L], [zero; L]);
            for _ in 0..n {
                let (_, m1, cd1, sd1) =
                    lanes_step(pl, (coupled, rk4, dtl), (x, v, x2, v2), (cd, sd), (rc, rs));
                (x, v, x2, v2) = (m1.x.0, m1.v.0, m1.x2.0, m1.v2.0);
                (cd, sd) = (cd1.0, sd1.0);
                max_abs(&mut hx, &x);
                if coupled {
                    max_abs(&mut hx2, &x2);
                }
            }
            let mut ok = true;
            for l in 0..L {
                ok &= (hx[l] <= bound)
                    & (hx2[l] <= bound)
                    & (x2[l].abs() <= bound)
                    & x[l].is_finite()
                    & v[l].is_finite()
                    & x2[l].is_finite()
                    & v2[l].is_finite();
            }
            if ok {
                *hot = (x, v, x2, v2, cd, sd);
                for c in nloc.iter_mut() {
                    *c += n;
                }
                at += n;
                continue;
            }
        }
        quiet_steps::<F, L, false>(pl, k, (rc, rs), at..at + n, hot, alive, nloc, rec);
        at += n;
    }
}

/// The quiet steps `steps` without sections of `G` groups side by side, in the blocks of
/// `quiet_blocks_one`: while every lane of every group runs, a block takes the groups' steps one
/// after the other in the same loop (`quiet_block`: `G` independent dependency chains, where
/// one group of one vector register per value leaves the FMA units waiting on latency), and a
/// group whose block does not stand takes it again step by step (`quiet_steps`); while some
/// group has a stopped lane, each group takes the block alone (`quiet_blocks_one`). The bits
/// are those of `quiet_blocks_one` on each group.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn quiet_blocks<F: Real, const L: usize, const G: usize>(
    pl: [&TrajParams<Lanes<F, L>>; G],
    k: (bool, bool, Lanes<F, L>, F),
    rot: [([F; L], [F; L]); G],
    steps: std::ops::Range<u32>,
    hot: &mut [Hot<F, L>; G],
    alive: &mut [[bool; L]; G],
    nloc: &mut [[u32; L]; G],
    rec: &mut [Rec<F>; G],
) {
    let mut at = steps.start;
    while at < steps.end {
        let n = (steps.end - at).min(QUIET_BLOCK);
        let span = at..at + n;
        // Plain loops, no `array::from_fn`: a closure capturing `k` passed it to an out-of-line
        // call, and the model's and method's flags in it stopped folding (the interleaved loop
        // kept their tests and ran a third slower).
        let mut running = true;
        for a in alive.iter() {
            running &= a.iter().all(|&a| a);
        }
        if running {
            let stands = quiet_block::<F, L, G>(pl, k, rot, n, hot);
            for g in 0..G {
                if stands[g] {
                    for c in nloc[g].iter_mut() {
                        *c += n;
                    }
                } else {
                    let (h, a, c) = (&mut hot[g], &mut alive[g], &mut nloc[g]);
                    quiet_steps::<F, L, false>(
                        pl[g],
                        k,
                        rot[g],
                        span.clone(),
                        h,
                        a,
                        c,
                        &mut rec[g],
                    );
                }
            }
        } else {
            for g in 0..G {
                let (h, a, c) = (&mut hot[g], &mut alive[g], &mut nloc[g]);
                quiet_blocks_one::<F, L>(pl[g], k, rot[g], span.clone(), h, a, c, &mut rec[g]);
            }
        }
        at += n;
    }
}

/// `n` quiet steps of `G` groups whose lanes all run, interleaved (see `quiet_blocks`): a
/// group's new state is stored in `hot` where its block stands (every lane within the bound at
/// every step, and finite), and the flags say where. Two to four groups (`quiet_interleave!`).
#[inline(always)]
fn quiet_block<F: Real, const L: usize, const G: usize>(
    pl: [&TrajParams<Lanes<F, L>>; G],
    k: (bool, bool, Lanes<F, L>, F),
    rot: [([F; L], [F; L]); G],
    n: u32,
    hot: &mut [Hot<F, L>; G],
) -> [bool; G] {
    let stands: &[bool] = match G {
        2 => &quiet_interleave!(pl, k, rot, n, hot;
            (0, x, v, x2, v2, cd, sd, hx, hx2),
            (1, y, u, y2, u2, ce, se, hy, hy2)),
        3 => &quiet_interleave!(pl, k, rot, n, hot;
            (0, x, v, x2, v2, cd, sd, hx, hx2),
            (1, y, u, y2, u2, ce, se, hy, hy2),
            (2, z, w, z2, w2, cf, sf, hz, hz2)),
        4 => &quiet_interleave!(pl, k, rot, n, hot;
            (0, x, v, x2, v2, cd, sd, hx, hx2),
            (1, y, u, y2, u2, ce, se, hy, hy2),
            (2, z, w, z2, w2, cf, sf, hz, hz2),
            (3, p, q, p2, q2, cg, sg, hp, hp2)),
        _ => unreachable!("quiet_block interleaves two to four groups"),
    };
    let mut out = [false; G];
    out.copy_from_slice(stands);
    out
}

/// The quiet steps `steps` of `G` groups side by side, recording their sections: each group's
/// step is `quiet_steps`' with `SEC` (the step, the divergence test, the stores of the running
/// lanes, the local time, the sections), so the bits are the same, and the groups' steps run
/// one after the other in one loop (`quiet_sec_interleave!`), `G` independent dependency
/// chains, as `quiet_block`'s. Two to four groups.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn quiet_sec_steps<F: Real, const L: usize, const G: usize>(
    pl: [&TrajParams<Lanes<F, L>>; G],
    k: (bool, bool, Lanes<F, L>, F),
    rot: [([F; L], [F; L]); G],
    steps: std::ops::Range<u32>,
    hot: &mut [Hot<F, L>; G],
    alive: &mut [[bool; L]; G],
    nloc: &mut [[u32; L]; G],
    rec: &mut [Rec<F>; G],
) {
    if steps.is_empty() {
        return;
    }
    match G {
        2 => quiet_sec_interleave!(pl, k, rot, steps, hot, alive, nloc, rec;
            (0, x, v, x2, v2, cd, sd, al, nl),
            (1, y, u, y2, u2, ce, se, am, nm)),
        3 => quiet_sec_interleave!(pl, k, rot, steps, hot, alive, nloc, rec;
            (0, x, v, x2, v2, cd, sd, al, nl),
            (1, y, u, y2, u2, ce, se, am, nm),
            (2, z, w, z2, w2, cf, sf, an, nn)),
        4 => quiet_sec_interleave!(pl, k, rot, steps, hot, alive, nloc, rec;
            (0, x, v, x2, v2, cd, sd, al, nl),
            (1, y, u, y2, u2, ce, se, am, nm),
            (2, z, w, z2, w2, cf, sf, an, nn),
            (3, p, q, p2, q2, cg, sg, ao, no)),
        _ => unreachable!("quiet_sec_steps interleaves two to four groups"),
    }
}

/// Whether a block of quiet steps from a group's `hot` to `h` stands, given each lane's largest
/// |x| (`hx`) and |x2| (`hx2`) over it (see `quiet_blocks`); if it does, `h` is stored. The
/// same test as `quiet_blocks_one`'s, which keeps its own copy: through this function its AVX2
/// loop ran 1.5× slower (the long transient, 5.8–6.0 s against 9.1–9.3 s).
#[inline(always)]
fn block_stands<F: Real, const L: usize>(
    hot: &mut Hot<F, L>,
    h: Hot<F, L>,
    hx: &[F; L],
    hx2: &[F; L],
    bound: F,
) -> bool {
    let (x, v, x2, v2, _, _) = h;
    let mut ok = true;
    for l in 0..L {
        ok &= (hx[l] <= bound)
            & (hx2[l] <= bound)
            & (x2[l].abs() <= bound)
            & x[l].is_finite()
            & v[l].is_finite()
            & x2[l].is_finite()
            & v2[l].is_finite();
    }
    if ok {
        *hot = h;
    }
    ok
}

/// Each lane's largest |x| so far, `h`, with `x`.
#[inline(always)]
fn max_abs<F: Real, const L: usize>(h: &mut [F; L], x: &[F; L]) {
    for l in 0..L {
        let a = x[l].abs();
        h[l] = if a > h[l] { a } else { h[l] };
    }
}

/// A group's (x, v, x2, v2, cd, sd) on its lanes.
type Hot<F, const L: usize> = ([F; L], [F; L], [F; L], [F; L], [F; L], [F; L]);

/// The steps `steps` of a group before anything but the mechanics (and, with `SEC`, the
/// sections) runs (see `run_group_as`): exactly its arithmetic there (`step_mech`, `lanes_ok`,
/// the stores of the running lanes, the local time, the sections), so the same bits, in a loop
/// that keeps nothing else live.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn quiet_steps<F: Real, const L: usize, const SEC: bool>(
    pl: &TrajParams<Lanes<F, L>>,
    (coupled, rk4, dtl, bound): (bool, bool, Lanes<F, L>, F),
    (rc, rs): ([F; L], [F; L]),
    steps: std::ops::Range<u32>,
    hot: &mut Hot<F, L>,
    alive: &mut [bool; L],
    nloc: &mut [u32; L],
    rec: &mut Rec<F>,
) {
    let (mut x, mut v, mut x2, mut v2, mut cd, mut sd) = *hot;
    for step in steps {
        let (m0, m1, cd1, sd1) =
            lanes_step(pl, (coupled, rk4, dtl), (x, v, x2, v2), (cd, sd), (rc, rs));
        let ok = lanes_ok(alive, &m1, bound);
        *alive = ok;
        let (cd_old, sd_old) = (cd, sd);
        store_running!(ok, m1, cd1, sd1 => x, v, x2, v2, cd, sd);
        for l in 0..L {
            nloc[l] += ok[l] as u32;
        }
        if SEC {
            let m_now = lanes_mech(x, v, x2, v2);
            let phasors = [cd, sd, cd_old, sd_old, rc, rs];
            record_lane_sections(rec.0, &ok, rec.1, rec.2, (&m0, &m_now), phasors, step);
        }
    }
    *hot = (x, v, x2, v2, cd, sd);
}

/// `step_mech` on a group's lanes from (x, v, x2, v2) with the force phasor (cd, sd) and the
/// half-step rotation (rc, rs): the state before the step and after it, and the phasor after.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn lanes_step<F: Real, const L: usize>(
    pl: &TrajParams<Lanes<F, L>>,
    (coupled, rk4, dtl): (bool, bool, Lanes<F, L>),
    (x, v, x2, v2): ([F; L], [F; L], [F; L], [F; L]),
    (cd, sd): ([F; L], [F; L]),
    (rc, rs): ([F; L], [F; L]),
) -> (
    Mech<Lanes<F, L>>,
    Mech<Lanes<F, L>>,
    Lanes<F, L>,
    Lanes<F, L>,
) {
    let m0 = lanes_mech(x, v, x2, v2);
    let (m1, cd1, sd1) = step_mech(
        pl,
        coupled,
        rk4,
        dtl,
        m0,
        Lanes(cd),
        Lanes(sd),
        Lanes(rc),
        Lanes(rs),
    );
    (m0, m1, cd1, sd1)
}

/// `step_tangent` on a group's lanes: the tangent `d` carried over the step from `m0` with the
/// force phasor (cd, sd) and the half-step rotation (rc, rs).
#[inline(always)]
fn lanes_tangent<F: Real, const L: usize>(
    pl: &TrajParams<Lanes<F, L>>,
    (coupled, rk4, dtl): (bool, bool, Lanes<F, L>),
    m0: Mech<Lanes<F, L>>,
    d: Mech<Lanes<F, L>>,
    (cd, sd): ([F; L], [F; L]),
    (rc, rs): ([F; L], [F; L]),
) -> Mech<Lanes<F, L>> {
    step_tangent(
        pl,
        coupled,
        rk4,
        dtl,
        m0,
        d,
        Lanes(cd),
        Lanes(sd),
        Lanes(rc),
        Lanes(rs),
    )
}

/// Which lanes are still running after the step to `m1`: `ensemble::mech_ok`, lane-wise.
#[inline(always)]
fn lanes_ok<F: Real, const L: usize>(
    alive: &[bool; L],
    m1: &Mech<Lanes<F, L>>,
    bound: F,
) -> [bool; L] {
    let mut ok = [false; L];
    for l in 0..L {
        ok[l] = alive[l]
            & (m1.x.0[l].abs() <= bound)
            & (m1.x2.0[l].abs() <= bound)
            & m1.v.0[l].is_finite()
            & m1.v2.0[l].is_finite();
    }
    ok
}

/// The running lanes' largest |x| so far: read from `peak[from]`, written to the other buffer,
/// whose index it returns. Two buffers, because a select of the very value a store overwrites
/// (`p = if a > p { a } else { p }`) compiles to a masked store, slow on AMD.
#[inline(always)]
fn track_peak<F: Real, const L: usize>(
    peak: &mut [[F; L]; 2],
    from: usize,
    alive: &[bool; L],
    x: &[F; L],
) -> usize {
    let to = from ^ 1;
    for l in 0..L {
        let p = peak[from][l];
        peak[to][l] = if alive[l] { p.max(x[l].abs()) } else { p };
    }
    to
}

/// `track_peak` with every lane running, without its test of each lane's flag: the same
/// comparison (`Real::max`), which vectorises here; with the test, even of the constant
/// all-running flags, `fit_steps` compiled to a scalar `vmaxss` and store per lane.
#[inline(always)]
fn track_peak_all<F: Real, const L: usize>(
    peak: &mut [[F; L]; 2],
    from: usize,
    x: &[F; L],
) -> usize {
    let to = from ^ 1;
    for l in 0..L {
        peak[to][l] = peak[from][l].max(x[l].abs());
    }
    to
}

/// Each lane's parameters (a short group padded with its last trajectory's), and the same as
/// lanes.
fn lane_params<F: Real, const L: usize>(
    inputs: &[Inputs],
) -> (Vec<TrajParams<F>>, TrajParams<Lanes<F, L>>) {
    let used = inputs.len();
    let ps: Vec<TrajParams<F>> = (0..L)
        .map(|l| traj_params::<F>(&inputs[l.min(used - 1)]))
        .collect();
    let field =
        |f: fn(&TrajParams<F>) -> F| lanes_of::<F, L>(&ps.iter().map(f).collect::<Vec<_>>());
    let pl = TrajParams {
        phi0: field(|p| p.phi0),
        f0: field(|p| p.f0),
        omega_drive: field(|p| p.omega_drive),
        alpha: field(|p| p.alpha),
        q_inv: field(|p| p.q_inv),
        beta: field(|p| p.beta),
        omega2: field(|p| p.omega2),
        q2_inv: field(|p| p.q2_inv),
        j1: field(|p| p.j1),
        j2: field(|p| p.j2),
    };
    (ps, pl)
}

/// The running lanes (`ok`) whose force phase passed the section in this step record it
/// (scalar, as `advance`): `m` is the state before and after the step, `phasors` the force phasor after it
/// (cd, sd), before it (cd_old, sd_old) and its rotation before it (rc_old, rs_old). Inlined: as
/// a call of its own it cost the lanes loop 2–3 % (its spills around the call).
#[inline(always)]
fn record_lane_sections<F: Real, const L: usize>(
    trajs: &mut [Traj<F>],
    ok: &[bool; L],
    ps: &[TrajParams<F>],
    sim: &Sim<F>,
    m: (&Mech<Lanes<F, L>>, &Mech<Lanes<F, L>>),
    phasors: [[F; L]; 6],
    step: u32,
) {
    let hit = section_hits(ok, sim, &phasors);
    if !hit.iter().fold(false, |a, &h| a | h) {
        return;
    }
    record_hits(&hit, trajs, ps, sim, m, phasors, step);
}

/// The running lanes (`ok`) whose force phase passes the section in this step (`phasors` as
/// `record_lane_sections` takes them).
#[inline(always)]
fn section_hits<F: Real, const L: usize>(
    ok: &[bool; L],
    sim: &Sim<F>,
    phasors: &[[F; L]; 6],
) -> [bool; L] {
    let [cd, sd, cd_old, sd_old, _, _] = phasors;
    let mut hit = [false; L];
    for l in 0..L {
        hit[l] = ok[l] & section_crosses(sim, cd_old[l], sd_old[l], cd[l], sd[l]);
    }
    hit
}

/// `record_lane_sections` on the running lanes `ok`, out of line for the interleaved quiet steps
/// (`quiet_sec_interleave!`), where it is rare (a lane passes the section once a period) and,
/// inlined, its scalar loop kept the groups' states from staying in registers.
#[cold]
#[inline(never)]
fn record_hits_cold<F: Real, const L: usize>(
    ok: &[bool; L],
    trajs: &mut [Traj<F>],
    ps: &[TrajParams<F>],
    sim: &Sim<F>,
    m: (&Mech<Lanes<F, L>>, &Mech<Lanes<F, L>>),
    phasors: [[F; L]; 6],
    step: u32,
) {
    let hit = section_hits(ok, sim, &phasors);
    record_hits(&hit, trajs, ps, sim, m, phasors, step);
}

/// Whether some lane's force phase passes the section in this step, running or not (a stopped
/// lane's phasor stays; `section_hits` then leaves it out).
#[inline(always)]
fn any_section_hit<F: Real, const L: usize>(sim: &Sim<F>, phasors: &[[F; L]; 6]) -> bool {
    let [cd, sd, cd_old, sd_old, _, _] = phasors;
    let mut any = false;
    for l in 0..L {
        any |= section_crosses(sim, cd_old[l], sd_old[l], cd[l], sd[l]);
    }
    any
}

/// The lanes `hit` record the section crossed in this step (see `record_lane_sections`).
#[inline(always)]
fn record_hits<F: Real, const L: usize>(
    hit: &[bool; L],
    trajs: &mut [Traj<F>],
    ps: &[TrajParams<F>],
    sim: &Sim<F>,
    m: (&Mech<Lanes<F, L>>, &Mech<Lanes<F, L>>),
    phasors: [[F; L]; 6],
    step: u32,
) {
    let [cd, sd, cd_old, sd_old, rc_old, rs_old] = phasors;
    for l in (0..L).filter(|&l| hit[l]) {
        let t = &mut trajs[l];
        let (l0, l1) = (lane_mech(m.0, l), lane_mech(m.1, l));
        (t.cd, t.sd) = (cd[l], sd[l]);
        record_section(
            t, &ps[l], sim, l0, l1, cd_old[l], sd_old[l], rc_old[l], rs_old[l], step,
        );
    }
}

/// A lanes state from its four arrays.
#[inline(always)]
fn lanes_mech<F: Real, const L: usize>(
    x: [F; L],
    v: [F; L],
    x2: [F; L],
    v2: [F; L],
) -> Mech<Lanes<F, L>> {
    Mech {
        x: Lanes(x),
        v: Lanes(v),
        x2: Lanes(x2),
        v2: Lanes(v2),
    }
}

/// Lane `l` of a lanes state.
#[inline(always)]
fn lane_mech<F: Real, const L: usize>(m: &Mech<Lanes<F, L>>, l: usize) -> Mech<F> {
    Mech {
        x: m.x.0[l],
        v: m.v.0[l],
        x2: m.x2.0[l],
        v2: m.v2.0[l],
    }
}

/// Sets lane `l` of a lanes state.
#[inline(always)]
fn set_lane_mech<F: Real, const L: usize>(m: &mut Mech<Lanes<F, L>>, l: usize, v: Mech<F>) {
    (m.x.0[l], m.v.0[l], m.x2.0[l], m.v2.0[l]) = (v.x, v.v, v.x2, v.v2);
}

/// The tangent's renormalisation of `advance` (`ensemble::lyap_renorm`), lane by lane on the
/// running lanes, through their `Traj`s (which keep the accumulated growth).
#[inline(always)]
fn renorm_lanes<F: Real, const L: usize>(
    trajs: &mut [Traj<F>],
    d: &mut Mech<Lanes<F, L>>,
    alive: &[bool; L],
    sim: &Sim<F>,
    step: u32,
) {
    for l in (0..L).filter(|&l| alive[l]) {
        let t = &mut trajs[l];
        let dl = lane_mech(d, l);
        (t.tx, t.tv, t.tx2, t.tv2) = (dl.x, dl.v, dl.x2, dl.v2);
        lyap_renorm(t, sim, step);
        set_lane_mech(
            d,
            l,
            Mech {
                x: t.tx,
                v: t.tv,
                x2: t.tx2,
                v2: t.tv2,
            },
        );
    }
}

/// Lane `l` of the lanes loop's slot accumulators into `t`.
#[inline(always)]
fn set_lane<F: Real, const L: usize>(t: &mut Traj<F>, a: &SlotAcc<Lanes<F, L>>, l: usize) {
    (t.gc, t.gs) = (a.gc.0[l], a.gs.0[l]);
    (t.kxc, t.kxs, t.k2c, t.k2s) = (a.kxc.0[l], a.kxs.0[l], a.k2c.0[l], a.k2s.0[l]);
}

/// `t`'s slot accumulators into lane `l`.
#[inline(always)]
fn get_lane<F: Real, const L: usize>(a: &mut SlotAcc<Lanes<F, L>>, t: &Traj<F>, l: usize) {
    (a.gc.0[l], a.gs.0[l]) = (t.gc, t.gs);
    (a.kxc.0[l], a.kxs.0[l], a.k2c.0[l], a.k2s.0[l]) = (t.kxc, t.kxs, t.k2c, t.k2s);
}

/// Final states of a chunk of trajectories, groups of lanes in parallel, with the best vector
/// instructions this CPU has ([`Simd::detect`]).
pub fn run_chunk_states<F: Real>(cfg: &SweepConfig, inputs: &[Inputs]) -> Vec<Traj<F>> {
    run_chunk_states_with::<F>(Simd::detect(), cfg, inputs)
}

/// Final states of a chunk of trajectories with the lanes loop compiled for `simd`.
pub fn run_chunk_states_with<F: Real>(
    simd: Simd,
    cfg: &SweepConfig,
    inputs: &[Inputs],
) -> Vec<Traj<F>> {
    // Each group's starts are made where it runs: no chunk-sized copy of them first.
    run_groups(simd, cfg, inputs, |_, g| {
        std::borrow::Cow::Owned(g.iter().map(|i| init_one::<F>(cfg, i)).collect())
    })
}

/// Final states of a chunk of trajectories from given start states (`starts[i]` for
/// `inputs[i]`).
pub fn run_chunk_states_from<F: Real>(
    simd: Simd,
    cfg: &SweepConfig,
    inputs: &[Inputs],
    starts: &[Traj<F>],
) -> Vec<Traj<F>> {
    assert_eq!(inputs.len(), starts.len());
    run_groups(simd, cfg, inputs, |off, g| {
        std::borrow::Cow::Borrowed(&starts[off..off + g.len()])
    })
}

/// The chunk in groups of the lanes loop's width (`GROUPS_F32_AVX512` groups at a time where
/// they interleave), on all cores; `start_of(offset, inputs)` gives those inputs' start states.
/// The groups' states are joined in order.
fn run_groups<'a, F: Real>(
    simd: Simd,
    cfg: &SweepConfig,
    inputs: &[Inputs],
    start_of: impl Fn(usize, &[Inputs]) -> std::borrow::Cow<'a, [Traj<F>]> + Sync,
) -> Vec<Traj<F>> {
    let (lanes, per) = match (simd, F::WIDTH) {
        (Simd::Base, Width::F32) => (LANES_F32, 1),
        (Simd::Base, Width::F64) => (LANES_F64, 1),
        (Simd::Avx512, Width::F32) => (LANES_F32_AVX512, GROUPS_F32_AVX512),
        (Simd::Avx512, Width::F64) => (LANES_F64_AVX512, 1),
    };
    let groups: Vec<Vec<Traj<F>>> = inputs
        .par_chunks(lanes * per)
        .enumerate()
        .map(|(k, g)| {
            let st = start_of(k * lanes * per, g);
            match (simd, F::WIDTH) {
                (Simd::Base, Width::F32) => run_groups_with::<F, LANES_F32, 1>(simd, cfg, g, &st),
                (Simd::Base, Width::F64) => run_groups_with::<F, LANES_F64, 1>(simd, cfg, g, &st),
                (Simd::Avx512, Width::F32) => {
                    run_groups_with::<F, LANES_F32_AVX512, GROUPS_F32_AVX512>(simd, cfg, g, &st)
                }
                (Simd::Avx512, Width::F64) => {
                    run_groups_with::<F, LANES_F64_AVX512, 1>(simd, cfg, g, &st)
                }
            }
        })
        .collect();
    let mut out = Vec::with_capacity(inputs.len());
    for g in groups {
        out.extend(g);
    }
    out
}

/// Observables of a chunk of trajectories, with the best vector instructions this CPU has.
pub fn run_chunk<F: Real>(cfg: &SweepConfig, inputs: &[Inputs]) -> Vec<Observables> {
    run_chunk_with::<F>(Simd::detect(), cfg, inputs)
}

/// Observables of a chunk of trajectories with the lanes loop compiled for `simd`.
pub fn run_chunk_with<F: Real>(
    simd: Simd,
    cfg: &SweepConfig,
    inputs: &[Inputs],
) -> Vec<Observables> {
    run_chunk_states_with::<F>(simd, cfg, inputs)
        .iter()
        .map(|t| observe(t, cfg.settle_tol))
        .collect()
}
