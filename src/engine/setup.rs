//! Host-side set-up shared by both backends: the run-wide settings of a sweep (`sim_for`), the
//! initial state of a trajectory (`init_traj`, with the self-sustained models' backbone start)
//! and the start of the next value of a ramp (`continue_traj`). The GPU backend packs these
//! states into its buffers; the CPU backend runs them on the kernel twins. Not a twin: no WGSL
//! counterpart (the kernels receive states already initialised).

use super::grid::{initial, orbit_omega, traj_params, Inputs};
use crate::config::{Method, SweepConfig};
use crate::kernels::ensemble::{Sim, Traj, BIG};
use crate::kernels::phase_fit::{run_end, TWO_PI};
use crate::kernels::real::{c, Real};
use crate::kernels::rhs::TrajParams;
use crate::layout::{
    METHOD_RK2, METHOD_RK4, MODEL_COUPLED, MODEL_FORCED, RING_LEN, SECTION_FIELDS, STATUS_DIVERGED,
    STATUS_RUNNING,
};

/// The twin's run-wide settings for a sweep.
pub fn sim_for<F: Real>(cfg: &SweepConfig) -> Sim<F> {
    Sim {
        model: cfg.model.id(),
        method: match cfg.method {
            Method::Rk4 => METHOD_RK4,
            Method::Rk2 => METHOD_RK2,
        },
        dt: F::from_f64(cfg.dt),
        omega_lo: F::from_f64(cfg.omega_band.0),
        omega_hi: F::from_f64(cfg.omega_band.1),
        diverge_bound: F::from_f64(cfg.diverge_bound),
        measure_step: cfg.measure_step(),
        total_steps: cfg.total_steps(),
        sec_k: cfg.sections.map_or(0, |s| s.k),
        sec_from: cfg.sections.map_or(u32::MAX, |s| s.from_step(cfg.dt)),
        sec_c: F::from_f64(cfg.sections.map_or(1.0, |s| s.phase.cos())),
        sec_s: F::from_f64(cfg.sections.map_or(0.0, |s| s.phase.sin())),
        lyap: cfg.lyapunov.is_some() as u32,
        lyap_from: cfg
            .lyapunov
            .map_or(u32::MAX, |t| (t / cfg.dt).round() as u32),
    }
}

/// The initial state of one trajectory.
pub fn init_one<F: Real>(cfg: &SweepConfig, inp: &Inputs) -> Traj<F> {
    let sim = sim_for::<F>(cfg);
    let p = traj_params::<F>(inp);
    let (x0, v0, x20, v20) = initial::<F>(inp);
    match orbit_omega::<F>(inp) {
        Some(w) if sim.model != MODEL_FORCED => init_on_orbit(&p, &sim, [x0, v0, x20, v20], w),
        _ => init_traj(&p, &sim, x0, v0, x20, v20),
    }
}

/// A self-sustained start on a periodic orbit of frequency `omega` whose state at the force's
/// phase zero is `y0` (a row of `analyze periodic`): Ω̂(0) = Ω and the force phase ψ(0) = 0.
/// While the fit's window fills (its first NFIT slots, one period of the basis clock at Ω̂ = Ω),
/// the kernel leaves the force's phase to run at Ω̂: the loop is open, the force is the orbit's
/// own f0 cos Ωt, and the window fills with the orbit's last period. When the loop closes, its
/// fit returns the orbit's phase and Ω, so a stable orbit is not left and an unstable one is
/// left only by its own instability (tests/loop_floquet.rs). Ω outside the band is clamped there.
pub fn init_on_orbit<F: Real>(p: &TrajParams<F>, sim: &Sim<F>, y0: [F; 4], omega: F) -> Traj<F> {
    let mut t = init_traj(p, sim, y0[0], y0[1], y0[2], y0[3]);
    let w = omega.clamp(sim.omega_lo, sim.omega_hi);
    let half = w * sim.dt * c::<F>(0.5);
    let one = c::<F>(1.0);
    let z = c::<F>(0.0);
    (t.cd, t.sd, t.gc, t.gs) = (one, z, one, z);
    (t.rc, t.rs) = (half.cos(), half.sin());
    (t.omega_hat, t.rate) = (w, w);
    // The first slot's run of whole steps starts here: its end term, as where the forced
    // model's fit starts (without it the first slot, and so the first window, is off by O(dt)).
    let h = w * sim.dt;
    (t.kxc, t.kxs) = run_end(y0[0], y0[1], one, z, w, h);
    if sim.model == MODEL_COUPLED {
        (t.k2c, t.k2s) = run_end(y0[2], y0[3], one, z, w, h);
    }
    t
}

/// The start of the next value of a ramp (`sweep --ramp`, host side for both backends): the final
/// state `prev` of the previous value, continued under the new parameters `p`. Self-sustained
/// models keep their whole state, phase fit included (it is part of the closed loop), and only
/// the measurement restarts; the forced model keeps x, v and the drive's phase and restarts its
/// fit (which only measures) at the new Ω. A diverged `prev` restarts from the given initial
/// conditions.
pub fn continue_traj<F: Real>(
    prev: &Traj<F>,
    p: &TrajParams<F>,
    sim: &Sim<F>,
    x0: F,
    v0: F,
    x2_0: F,
    v2_0: F,
) -> Traj<F> {
    if prev.status == STATUS_DIVERGED {
        return init_traj(p, sim, x0, v0, x2_0, v2_0);
    }
    if sim.model == MODEL_FORCED {
        let mut t = init_traj(p, sim, prev.x, prev.v, prev.x2, prev.v2);
        (t.cd, t.sd) = (prev.cd, prev.sd);
        return t;
    }
    let z = c::<F>(0.0);
    let big = c::<F>(BIG);
    let mut t = prev.clone();
    (t.peak, t.phase_acc, t.phase_c, t.time_acc, t.time_c) = (z, z, z, z, z);
    (t.phase_at0, t.time_at0, t.phase_at1, t.time_at1) = (z, z, z, z);
    (t.phase_at2, t.time_at2, t.phase_at3, t.time_at3) = (z, z, z, z);
    (t.rmin1, t.rmax1, t.amin1, t.amax1) = (big, -big, big, -big);
    (t.rmin2, t.rmax2, t.amin2, t.amax2) = (big, -big, big, -big);
    (t.nmeas, t.steps_done, t.fit_from, t.sec_n) = (0, 0, 0, 0);
    (t.lyap_m, t.lyap_e) = (c::<F>(1.0), z);
    t
}

/// The self-sustained models' first frequency estimate: the backbone frequency of the initial
/// state, Ω with Ω² = α + ¾β A² and A² = x0² + (v0/Ω)² (the free oscillation of the Duffing
/// mode through (x0, v0), about x = 0; √α from rest), by bisection for β > 0; for β ≤ 0,
/// A = |(x0, v0)|. Where no such oscillation passes through (x0, v0) — the double well
/// (α < 0 < β) started inside a well, below the barrier's backbone — it is the small oscillation
/// about the well's bottom x² = −α/β, √(−2α); 0 where neither exists (α ≤ 0, β ≤ 0). Clamped to
/// the band by the caller.
pub fn backbone_start<F: Real>(alpha: F, beta: F, x0: F, v0: F, hi: F) -> F {
    let z = c::<F>(0.0);
    let k = c::<F>(0.75) * beta;
    if !(beta > z) {
        let a2 = x0 * x0 + v0 * v0;
        return (alpha + k * a2).max(z).sqrt();
    }
    // g(Ω) = Ω² − α − ¾β (x0² + v0²/Ω²) increases with Ω; g(√α) ≤ 0 for α > 0.
    let g = |w: F| w * w - alpha - k * (x0 * x0 + (v0 / w) * (v0 / w));
    let mut lo = if alpha > z {
        alpha.sqrt()
    } else {
        c::<F>(1e-6) * hi
    };
    if g(lo) > z {
        return (c::<F>(-2.0) * alpha).max(z).sqrt();
    }
    let mut top = hi.max(lo);
    if !(g(top) > z) {
        return top;
    }
    for _ in 0..60 {
        let mid = c::<F>(0.5) * (lo + top);
        if g(mid) > c::<F>(0.0) {
            top = mid;
        } else {
            lo = mid;
        }
    }
    c::<F>(0.5) * (lo + top)
}

/// Initial state (host side for both backends): the given (x0, v0, x2_0, v2_0); Ω̂ = Ω for the
/// forced model, else the backbone frequency of (x0, v0) ([`backbone_start`]; √α from rest),
/// clamped to the band; the force phase ψ(0) = 0 for the forced model, else φ(0) + φ0 with
/// φ(0) = atan2(−v0/Ω̂, x0), the phase of a harmonic at Ω̂ through (x0, v0) (0 at x0 = v0 = 0).
/// Started on a periodic orbit, the loop then starts close to its steady state; with Ω̂ = 1 it
/// was kicked by up to (Ω − 1)·2π/Ω of force phase while the window filled, enough to leave the
/// Fig. 4 plateau (README).
pub fn init_traj<F: Real>(
    p: &TrajParams<F>,
    sim: &Sim<F>,
    x0: F,
    v0: F,
    x2_0: F,
    v2_0: F,
) -> Traj<F> {
    let z = c::<F>(0.0);
    let big = c::<F>(BIG);
    let coupled = sim.model == MODEL_COUPLED;
    let (w, psi) = if sim.model == MODEL_FORCED {
        (p.omega_drive, z)
    } else {
        let w =
            backbone_start(p.alpha, p.beta, x0, v0, sim.omega_hi).clamp(sim.omega_lo, sim.omega_hi);
        (w, (-v0 / w).atan2(x0) + p.phi0)
    };
    let w = w.clamp(sim.omega_lo, sim.omega_hi); // the forced model's Ω (the other is clamped)
    let mut fit_from = 0u32;
    if sim.model == MODEL_FORCED {
        let lead = (c::<F>(2.0 * TWO_PI) / (w * sim.dt)).to_f64().ceil() as u32 + 1;
        fit_from = sim.measure_step.saturating_sub(lead);
    }
    let half = w * sim.dt * c::<F>(0.5);
    Traj {
        x: x0,
        v: v0,
        x2: x2_0,
        v2: v2_0,
        cd: psi.cos(),
        sd: psi.sin(),
        rc: half.cos(),
        rs: half.sin(),
        omega_hat: w,
        u: z,
        // g = e^{iψ(0)} (θ' = 0); the forced model's fit starts later and sets it there.
        gc: psi.cos(),
        gs: psi.sin(),
        kxc: z,
        kxs: z,
        k2c: z,
        k2s: z,
        sum_xc: z,
        sum_xs: z,
        sum_fc: z,
        sum_fs: z,
        sum_2c: z,
        sum_2s: z,
        sum_db: z,
        acc_xc: z,
        acc_xs: z,
        acc_fc: z,
        acc_fs: z,
        acc_2c: z,
        acc_2s: z,
        acc_db: z,
        prev_off: z,
        beta_prev: z,
        amp: z,
        rate: w,
        peak: z,
        phase_acc: z,
        phase_c: z,
        time_acc: z,
        time_c: z,
        phase_at0: z,
        time_at0: z,
        phase_at1: z,
        time_at1: z,
        phase_at2: z,
        time_at2: z,
        phase_at3: z,
        time_at3: z,
        rmin1: big,
        rmax1: -big,
        amin1: big,
        amax1: -big,
        rmin2: big,
        rmax2: -big,
        amin2: big,
        amax2: -big,
        // A generic unit direction (every component of the model's state, so no mode is
        // missed; x2 and v2 stay 0 without the linear mode, whose tangent would not move).
        tx: if coupled { c::<F>(0.5) } else { c::<F>(0.6) },
        tv: if coupled { c::<F>(0.5) } else { c::<F>(0.8) },
        tx2: if coupled { c::<F>(0.5) } else { z },
        tv2: if coupled { c::<F>(0.5) } else { z },
        lyap_m: c::<F>(1.0),
        lyap_e: z,
        head: 0,
        count: 0,
        status: STATUS_RUNNING,
        nmeas: 0,
        steps_done: 0,
        nloc: 0,
        fit_from,
        sec_n: 0,
        ring: [z; RING_LEN],
        sec: vec![z; sim.sec_k as usize * SECTION_FIELDS.len()],
        sec_step: vec![0; sim.sec_k as usize],
    }
}

/// Start states of a chunk: the initial conditions, or the previous value's final states
/// continued under the new parameters (`ensemble::continue_traj`).
pub fn starts<F: Real>(
    cfg: &SweepConfig,
    inputs: &[Inputs],
    prev: Option<&[Traj<F>]>,
) -> Vec<Traj<F>> {
    match prev {
        None => inputs.iter().map(|i| init_one::<F>(cfg, i)).collect(),
        Some(prev) => {
            let sim = sim_for::<F>(cfg);
            inputs
                .iter()
                .zip(prev)
                .map(|(i, t)| {
                    let (x0, v0, x20, v20) = initial::<F>(i);
                    continue_traj(t, &traj_params::<F>(i), &sim, x0, v0, x20, v20)
                })
                .collect()
        }
    }
}
