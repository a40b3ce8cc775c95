//! The per-trajectory ensemble kernel: the state and the step loop. Twin of
//! `shaders/ensemble.wgsl`, in its order (`ring_get`, `ring_set`, `slot_acc`, `set_slot_acc`,
//! `mech_ok`, `sample_clock`, `slot_piece`, `step_traj`, `advance`, `advance_integrate`,
//! `free_steps`; `run_steps` / `run_steps_integrate` ↔ the entry points `main` /
//! `main_integrate`; checked by tests/twins.rs). The initial state is host set-up for both
//! backends (`engine::setup`).
//!
//! One call of `advance` is one time step: the RK step with the force phasor and the divergence
//! check (`step_traj`), the peak, and the clock of the phase fit (`sample_clock`: the slot
//! integrals over the step, and `phase_fit::fit_push` at every crossing of a slot boundary, at
//! its exact fractional time).

use super::phase_fit::{
    fit_push, hermite, run_end, simpson_add, sincos_small, slot_step, SlotAcc, TWO_PI,
};
use super::real::{c, Num, Real};
use super::rhs::{accel1, accel2, TrajParams};
use super::stepper::{rotate, step_mech, step_tangent, Mech};
use crate::layout::{
    LYAP_EVERY, LYAP_SCALE, METHOD_RK4, MODEL_COUPLED, MODEL_FORCED, NFIT, RING_LEN, SEC_S, SEC_V,
    SEC_V2, SEC_X, SEC_X2, STATUS_DIVERGED, STATUS_RUNNING,
};

/// Run-wide settings as the twin sees them (the generic form of `layout::SimParams`).
#[derive(Clone, Copy, Debug)]
pub struct Sim<F> {
    pub model: u32,
    pub method: u32,
    pub dt: F,
    pub omega_lo: F,
    pub omega_hi: F,
    pub diverge_bound: F,
    pub measure_step: u32,
    pub total_steps: u32,
    /// Section ring length K (0: no sections) and the first step recorded.
    pub sec_k: u32,
    pub sec_from: u32,
    /// (cos ψ, sin ψ) of the section's force phase ψ.
    pub sec_c: F,
    pub sec_s: F,
    /// 1: the tangent is integrated (`--lyapunov`); its growth is accumulated from `lyap_from`.
    pub lyap: u32,
    pub lyap_from: u32,
}

/// Start value of the measured minima (and, negated, maxima).
pub const BIG: f64 = 1.0e30;

/// The whole state of one trajectory (fields in the order of `layout::STATE_F_FIELDS`,
/// `layout::STATE_U_FIELDS`, then the ring).
#[derive(Clone, Debug)]
pub struct Traj<F> {
    pub x: F,
    pub v: F,
    pub x2: F,
    pub v2: F,
    /// Force phasor (cos ψ, sin ψ).
    pub cd: F,
    pub sd: F,
    /// Half-step rotation (cos ωdt/2, sin ωdt/2) at the drive rate ω.
    pub rc: F,
    pub rs: F,
    pub omega_hat: F,
    /// Fraction of the current slot of the basis clock.
    pub u: F,
    /// The open slot's phasor offset and running integrals (`phase_fit::SlotAcc`).
    pub gc: F,
    pub gs: F,
    pub kxc: F,
    pub kxs: F,
    pub k2c: F,
    pub k2s: F,
    pub sum_xc: F,
    pub sum_xs: F,
    pub sum_fc: F,
    pub sum_fs: F,
    pub sum_2c: F,
    pub sum_2s: F,
    pub sum_db: F,
    /// Fresh sums over the current period (they replace the sliding ones at slot 0).
    pub acc_xc: F,
    pub acc_xs: F,
    pub acc_fc: F,
    pub acc_fs: F,
    pub acc_2c: F,
    pub acc_2s: F,
    pub acc_db: F,
    /// Length of the last move of the local time origin.
    pub prev_off: F,
    pub beta_prev: F,
    pub amp: F,
    pub rate: F,
    pub peak: F,
    pub phase_acc: F,
    /// Compensation of the Kahan sum `phase_acc`.
    pub phase_c: F,
    pub time_acc: F,
    /// Compensation of the Kahan sum `time_acc`.
    pub time_c: F,
    /// `phase_acc` and `time_acc` at slot-0 samples of the measuring window: its first, its
    /// last in the first third and in the second, and its last (whole periods of samples
    /// between them; the thirds' mean frequencies of `observables::mean_drift_estimate`).
    pub phase_at0: F,
    pub time_at0: F,
    pub phase_at1: F,
    pub time_at1: F,
    pub phase_at2: F,
    pub time_at2: F,
    pub phase_at3: F,
    pub time_at3: F,
    pub rmin1: F,
    pub rmax1: F,
    pub amin1: F,
    pub amax1: F,
    pub rmin2: F,
    pub rmax2: F,
    pub amin2: F,
    pub amax2: F,
    /// The tangent (δx, δv, δx2, δv2) of `--lyapunov`, unit length at each renormalisation.
    pub tx: F,
    pub tv: F,
    pub tx2: F,
    pub tv2: F,
    /// Its growth since `lyap_from`: lyap_m · LYAP_SCALE^lyap_e (`lyap_renorm`).
    pub lyap_m: F,
    pub lyap_e: F,
    pub head: u32,
    pub count: u32,
    pub status: u32,
    pub nmeas: u32,
    /// Steps taken (the GPU's readback is checked against the run's total).
    pub steps_done: u32,
    /// Steps since the local time origin (the fit's first step, re-based every two periods of
    /// samples): local time is `nloc · dt`, one rounding, never a running f32 sum of dt.
    pub nloc: u32,
    /// First step of the sample clock: 0, except for the forced model, whose drive does not
    /// need the fit: there it starts two drive periods before the measurement (one to fill the ring, the rest
    /// to fill the sample-time ring for the centroid rate).
    pub fit_from: u32,
    /// Section crossings recorded so far (the ring keeps the last K).
    pub sec_n: u32,
    pub ring: [F; RING_LEN],
    /// The section ring, `layout::SECTION_FIELDS` of each of its K entries: field f of entry j
    /// at f·K + j (empty without sections; the WGSL keeps it in the `sections` buffer).
    pub sec: Vec<F>,
    /// The step index of each entry (the `section_steps` buffer).
    pub sec_step: Vec<u32>,
}

impl<F: Real> Traj<F> {
    /// Ring entry `k` (the WGSL twin reads its ring straight from the `rings` storage buffer).
    #[inline(always)]
    pub fn ring_get(&self, k: u32) -> F {
        self.ring[k as usize]
    }
    /// Sets ring entry `k`.
    #[inline(always)]
    pub fn ring_set(&mut self, k: u32, v: F) {
        self.ring[k as usize] = v;
    }
    /// Sets field `f` of section entry `j` (ring of `k` entries).
    #[inline(always)]
    pub fn sec_set(&mut self, k: u32, j: u32, f: u32, v: F) {
        self.sec[(f * k + j) as usize] = v;
    }
    /// Sets the step index of section entry `j`.
    #[inline(always)]
    pub fn sec_step_set(&mut self, j: u32, step: u32) {
        self.sec_step[j as usize] = step;
    }
    /// The open slot's phasor and integrals.
    #[inline(always)]
    pub fn slot_acc(&self) -> SlotAcc<F> {
        SlotAcc {
            gc: self.gc,
            gs: self.gs,
            kxc: self.kxc,
            kxs: self.kxs,
            k2c: self.k2c,
            k2s: self.k2s,
        }
    }
    /// Sets the open slot's phasor and integrals.
    #[inline(always)]
    pub fn set_slot_acc(&mut self, a: SlotAcc<F>) {
        (self.gc, self.gs, self.kxc, self.kxs, self.k2c, self.k2s) =
            (a.gc, a.gs, a.kxc, a.kxs, a.k2c, a.k2s);
    }
}

/// True when the new mechanical state is finite and within the divergence bound.
#[inline(always)]
pub fn mech_ok<F: Real>(m1: &Mech<F>, bound: F) -> bool {
    let finite = m1.x.is_finite() && m1.v.is_finite() && m1.x2.is_finite() && m1.v2.is_finite();
    finite && m1.x.abs() <= bound && m1.x2.abs() <= bound
}

/// Whether the force's phase passed the section's ψ (upwards) in a step that took the force
/// phasor from (cd0, sd0) to (cd1, sd1): sin(phase − ψ) turned from negative to non-negative
/// with cos(phase − ψ) > 0 (the step advances the phase by much less than π).
#[inline(always)]
pub fn section_crosses<F: Real>(sim: &Sim<F>, cd0: F, sd0: F, cd1: F, sd1: F) -> bool {
    let z = c::<F>(0.0);
    let s0 = sd0 * sim.sec_c - cd0 * sim.sec_s;
    let s1 = sd1 * sim.sec_c - cd1 * sim.sec_s;
    let c1 = cd1 * sim.sec_c + sd1 * sim.sec_s;
    // Non-short-circuit, so the lanes loop's per-lane test vectorises.
    (s0 < z) & !(s1 < z) & (c1 > z)
}

/// Records the section crossing inside the step from `m0` to `m1` (global index `step`; force
/// phasor (cd0, sd0) at its start, `t.cd, t.sd` at its end, the half-step rotation (rc, rs) the
/// step used): its fraction s of the step, where the force phase is ψ (the phase is linear in
/// the step: s = (ψ − phase₀)/(phase₁ − phase₀)), and the state there from the cubic Hermite
/// interpolants of x from (x, v) and of v from (v, a) at the step's ends (and x2, v2 alike),
/// into ring entry `sec_n mod K`.
#[inline(always)]
pub fn record_section<F: Real>(
    t: &mut Traj<F>,
    p: &TrajParams<F>,
    sim: &Sim<F>,
    m0: Mech<F>,
    m1: Mech<F>,
    cd0: F,
    sd0: F,
    rc: F,
    rs: F,
    step: u32,
) {
    let z = c::<F>(0.0);
    let one = c::<F>(1.0);
    let dt = sim.dt;
    let r0c = cd0 * sim.sec_c + sd0 * sim.sec_s;
    let r0s = sd0 * sim.sec_c - cd0 * sim.sec_s;
    let adv = (t.sd * cd0 - t.cd * sd0).atan2(t.cd * cd0 + t.sd * sd0);
    let mut s = z;
    if adv > z {
        s = ((-r0s).atan2(r0c) / adv).max(z).min(one);
    }
    // The force cosine at the step's end as the RK step saw it.
    let (ch, sh) = rotate(cd0, sd0, rc, rs);
    let (c1, _) = rotate(ch, sh, rc, rs);
    let a0 = accel1(p, m0.x, m0.v, m0.x2, cd0);
    let a1 = accel1(p, m1.x, m1.v, m1.x2, c1);
    let x = hermite(s, dt, m0.x, m0.v, m1.x, m1.v);
    let v = hermite(s, dt, m0.v, a0, m1.v, a1);
    let (mut x2, mut v2) = (z, z);
    if sim.model == MODEL_COUPLED {
        let b0 = accel2(p, m0.x, m0.x2, m0.v2);
        let b1 = accel2(p, m1.x, m1.x2, m1.v2);
        x2 = hermite(s, dt, m0.x2, m0.v2, m1.x2, m1.v2);
        v2 = hermite(s, dt, m0.v2, b0, m1.v2, b1);
    }
    let k = sim.sec_k;
    let j = t.sec_n % k;
    t.sec_set(k, j, SEC_S, s);
    t.sec_set(k, j, SEC_X, x);
    t.sec_set(k, j, SEC_V, v);
    t.sec_set(k, j, SEC_X2, x2);
    t.sec_set(k, j, SEC_V2, v2);
    t.sec_step_set(j, step);
    t.sec_n += 1;
}

/// The phase fit's clock over one step from `m0` to `m1` (force phasor `cd0, sd0` at the step's
/// start; `t.cd, t.sd` already hold its value at the end): the slot integrals over the step. A
/// step without a slot boundary is `phase_fit::slot_step`; one with boundaries is split at each,
/// at its exact fractional time, integrated against the basis phasor (`slot_piece`), and the
/// slot closes there (`fit_push`, which also samples the force). The forced model's first
/// fitted step (`fit_from`) sets the slot's g from the drive's phasor.
#[inline(always)]
pub fn sample_clock<F: Real>(
    t: &mut Traj<F>,
    p: &TrajParams<F>,
    sim: &Sim<F>,
    m0: Mech<F>,
    m1: Mech<F>,
    cd0: F,
    sd0: F,
    step: u32,
) {
    let dt = sim.dt;
    let w = t.omega_hat;
    let du = w * dt * (F::from_f64(NFIT as f64) / c::<F>(TWO_PI));
    let u_old = t.u;
    let u_new = u_old + du;
    let coupled = sim.model == MODEL_COUPLED;
    let one = c::<F>(1.0);
    let h = w * dt;
    if sim.model == MODEL_FORCED && step == t.fit_from {
        // The fit starts here, at θ' = 0 (u = 0): g from the drive's phasor, and the run's start.
        // The local time origin moves to this step: its boundary times would otherwise carry
        // the rounding of the whole transient's length (in f32, 5e-4 after 4·10⁵ steps).
        t.nloc = 0;
        (t.gc, t.gs) = (cd0, sd0);
        (t.kxc, t.kxs) = run_end(m0.x, m0.v, cd0, sd0, w, h);
        if coupled {
            (t.k2c, t.k2s) = run_end(m0.x2, m0.v2, cd0, sd0, w, h);
        }
    }
    if !(u_new >= one) {
        let a = slot_step(t.slot_acc(), coupled, t.cd, t.sd, m1);
        t.set_slot_acc(a);
        t.u = u_new;
        return;
    }
    let z = c::<F>(0.0);
    // The run of whole steps ends at this step's start: its integral h·(K − E), then back to
    // the basis phasor: e^{iθ'} = e^{iψ}·conj(g), J = (…)·conj(g).
    let (gc, gs) = (t.gc, -t.gs);
    let ex = run_end(m0.x, m0.v, cd0, sd0, w, h);
    let mut jx = rotate(h * (t.kxc - ex.0), h * (t.kxs - ex.1), gc, gs);
    let mut j2 = (z, z);
    if coupled {
        let e2 = run_end(m0.x2, m0.v2, cd0, sd0, w, h);
        j2 = rotate(h * (t.k2c - e2.0), h * (t.k2s - e2.1), gc, gs);
    }
    let mut ba = rotate(cd0, sd0, gc, gs);
    let (mut sa, mut ua) = (z, u_old);
    let (mut xa, mut x2a) = (m0.x, m0.x2);
    // The force phasor, turned with the basis piece by piece (within the step both advance at
    // Ω̂): at a boundary it is e^{i(ψ0 + Ω̂·dt·s)}.
    let mut fz = (cd0, sd0);
    let mut kcross = one;
    while kcross <= u_new {
        let s = (kcross - u_old) / du;
        let pc = slot_piece(coupled, dt, m0, m1, jx, j2, ba, sa, s, ua, one, xa, x2a);
        let fm = rotate(fz.0, fz.1, pc.e.0, pc.e.1);
        fz = rotate(fm.0, fm.1, pc.e.0, pc.e.1);
        let fs = fz.0;
        let ts = (F::from_f64(t.nloc as f64) + s) * dt;
        fit_push(
            t,
            p,
            sim,
            pc.jx.0,
            pc.jx.1,
            fs,
            pc.j2.0,
            pc.j2.1,
            ts,
            (one - s) * dt,
            step,
        );
        (jx, j2, ba) = ((z, z), (z, z), (one, z));
        (xa, x2a, sa, ua) = (pc.xb, pc.x2b, s, z);
        kcross += one;
    }
    let u_end = u_new - (kcross - one);
    let pc = slot_piece(coupled, dt, m0, m1, jx, j2, ba, sa, one, ua, u_end, xa, x2a);
    // The new slot's g from the force phasor at the step's end (after any reset of its phase),
    // and the next run's start there, at the new rate.
    let (gc, gs) = rotate(t.cd, t.sd, pc.b.0, -pc.b.1);
    let w1 = t.omega_hat;
    let h1 = w1 * dt;
    let ex = run_end(m1.x, m1.v, t.cd, t.sd, w1, h1);
    let (jc, js) = rotate(pc.jx.0, pc.jx.1, gc, gs);
    let (mut k2c, mut k2s) = (z, z);
    if coupled {
        let e2 = run_end(m1.x2, m1.v2, t.cd, t.sd, w1, h1);
        let (yc, ys) = rotate(pc.j2.0, pc.j2.1, gc, gs);
        (k2c, k2s) = (yc / h1 + e2.0, ys / h1 + e2.1);
    }
    t.set_slot_acc(SlotAcc {
        gc,
        gs,
        kxc: jc / h1 + ex.0,
        kxs: js / h1 + ex.1,
        k2c,
        k2s,
    });
    t.u = u_end;
}

/// One piece of a step split at slot boundaries, as `slot_piece` returns it.
#[derive(Clone, Copy, Debug)]
pub struct Piece<F> {
    /// The slot integrals of x and x2 after the piece.
    pub jx: (F, F),
    pub j2: (F, F),
    /// The basis phasor at the piece's end.
    pub b: (F, F),
    /// The half-rotation of the piece: e^{iΔθ/2}, Δθ the piece's basis angle.
    pub e: (F, F),
    /// x and x2 at the piece's end (x2 = 0 unless coupled).
    pub xb: F,
    pub x2b: F,
}

/// The piece [sa, sb] (fractions of the step from `m0` to `m1`) that takes the basis clock from
/// slot fraction `ua` to `ub`: Simpson's rule on the Hermite interpolant (x = `xa`, `x2a` at its
/// start), the phasor rotated from `ba` by two halves of the piece's basis angle (at most π/16
/// each: `sincos_small`).
#[inline(always)]
pub fn slot_piece<F: Num>(
    coupled: bool,
    dt: F,
    m0: Mech<F>,
    m1: Mech<F>,
    jx: (F, F),
    j2: (F, F),
    ba: (F, F),
    sa: F,
    sb: F,
    ua: F,
    ub: F,
    xa: F,
    x2a: F,
) -> Piece<F> {
    let half = c::<F>(0.5);
    let slot_phase = c::<F>(TWO_PI) / F::cst(NFIT as f64);
    let sm = half * (sa + sb);
    let hang = half * slot_phase * (ub - ua);
    let (ec, es) = sincos_small(hang);
    let bm = rotate(ba.0, ba.1, ec, es);
    let bb = rotate(bm.0, bm.1, ec, es);
    let q = hang / c::<F>(3.0);
    let xb = hermite(sb, dt, m0.x, m0.v, m1.x, m1.v);
    let xm = hermite(sm, dt, m0.x, m0.v, m1.x, m1.v);
    let jx = simpson_add(jx.0, jx.1, q, xa, xm, xb, ba, bm, bb);
    let mut j2 = j2;
    let mut x2b = c::<F>(0.0);
    if coupled {
        x2b = hermite(sb, dt, m0.x2, m0.v2, m1.x2, m1.v2);
        let x2m = hermite(sm, dt, m0.x2, m0.v2, m1.x2, m1.v2);
        j2 = simpson_add(j2.0, j2.1, q, x2a, x2m, x2b, ba, bm, bb);
    }
    Piece {
        jx,
        j2,
        b: bb,
        e: (ec, es),
        xb,
        x2b,
    }
}

/// What the mechanical part of a step hands to the rest of it.
#[derive(Clone, Copy, Debug)]
pub struct StepOut<F> {
    /// False when the trajectory is stopped (diverged now or earlier).
    pub ok: bool,
    pub m0: Mech<F>,
    pub m1: Mech<F>,
    pub cd0: F,
    pub sd0: F,
}

/// The mechanical part of a step: the RK step and the phasor, the divergence check, the store.
#[inline(always)]
pub fn step_traj<F: Real>(t: &mut Traj<F>, p: &TrajParams<F>, sim: &Sim<F>) -> StepOut<F> {
    t.steps_done += 1;
    let m0 = Mech {
        x: t.x,
        v: t.v,
        x2: t.x2,
        v2: t.v2,
    };
    let (cd0, sd0) = (t.cd, t.sd);
    let mut out = StepOut {
        ok: false,
        m0,
        m1: m0,
        cd0,
        sd0,
    };
    if t.status != STATUS_RUNNING {
        return out;
    }
    let coupled = sim.model == MODEL_COUPLED;
    let (m1, cd1, sd1) = step_mech(
        p,
        coupled,
        sim.method == METHOD_RK4,
        sim.dt,
        m0,
        cd0,
        sd0,
        t.rc,
        t.rs,
    );
    if !mech_ok(&m1, sim.diverge_bound) {
        t.status = STATUS_DIVERGED;
        return out;
    }
    if sim.lyap != 0 {
        let d0 = Mech {
            x: t.tx,
            v: t.tv,
            x2: t.tx2,
            v2: t.tv2,
        };
        let d1 = step_tangent(
            p,
            coupled,
            sim.method == METHOD_RK4,
            sim.dt,
            m0,
            d0,
            cd0,
            sd0,
            t.rc,
            t.rs,
        );
        (t.tx, t.tv, t.tx2, t.tv2) = (d1.x, d1.v, d1.x2, d1.v2);
    }
    t.x = m1.x;
    t.v = m1.v;
    t.x2 = m1.x2;
    t.v2 = m1.v2;
    t.cd = cd1;
    t.sd = sd1;
    out.ok = true;
    out.m1 = m1;
    out
}

/// Whether the tangent is renormalised before step `step`: every `LYAP_EVERY` steps, and at
/// `lyap_from`, where the accumulation starts.
#[inline(always)]
pub fn lyap_due<F: Real>(sim: &Sim<F>, step: u32) -> bool {
    sim.lyap != 0 && (step.is_multiple_of(LYAP_EVERY) || step == sim.lyap_from)
}

/// Renormalises the tangent to unit length before step `step`; after `lyap_from` its length
/// (the growth since the last renormalisation) multiplies lyap_m, which is kept within
/// [1/LYAP_SCALE, LYAP_SCALE] by counting powers of LYAP_SCALE in lyap_e.
#[inline(always)]
pub fn lyap_renorm<F: Real>(t: &mut Traj<F>, sim: &Sim<F>, step: u32) {
    let n = (t.tx * t.tx + t.tv * t.tv + t.tx2 * t.tx2 + t.tv2 * t.tv2).sqrt();
    if !(n > c::<F>(0.0) && n.is_finite()) {
        return;
    }
    if step > sim.lyap_from {
        let big = c::<F>(LYAP_SCALE);
        let small = c::<F>(1.0 / LYAP_SCALE);
        t.lyap_m *= n;
        if t.lyap_m > big {
            t.lyap_m *= small;
            t.lyap_e += c::<F>(1.0);
        } else if t.lyap_m < small {
            t.lyap_m *= big;
            t.lyap_e -= c::<F>(1.0);
        }
    }
    let inv = c::<F>(1.0) / n;
    (t.tx, t.tv, t.tx2, t.tv2) = (t.tx * inv, t.tv * inv, t.tx2 * inv, t.tv2 * inv);
}

/// One time step of trajectory `t` (global step index `step`): the mechanical step, the peak,
/// from step `fit_from` on the phase fit's sample clock, and from `sec_from` on (with sections)
/// a section crossing's record.
#[inline(always)]
pub fn advance<F: Real>(t: &mut Traj<F>, p: &TrajParams<F>, sim: &Sim<F>, step: u32) {
    if lyap_due(sim, step) && t.status == STATUS_RUNNING {
        lyap_renorm(t, sim, step);
    }
    let (rc, rs) = (t.rc, t.rs);
    let o = step_traj(t, p, sim);
    if !o.ok {
        return;
    }
    if step >= sim.measure_step {
        t.peak = t.peak.max(o.m1.x.abs());
    }
    if step >= t.fit_from {
        sample_clock(t, p, sim, o.m0, o.m1, o.cd0, o.sd0, step);
    }
    if sim.sec_k > 0 && step >= sim.sec_from && section_crosses(sim, o.cd0, o.sd0, t.cd, t.sd) {
        record_section(t, p, sim, o.m0, o.m1, o.cd0, o.sd0, rc, rs, step);
    }
    t.nloc += 1;
}

/// A step before `fit_from` and before the measurement: `advance` without the fit and the peak
/// (the GPU runs whole dispatches of these through its `main_integrate` entry point, which then
/// carries none of the fit's code).
#[inline(always)]
pub fn advance_integrate<F: Real>(t: &mut Traj<F>, p: &TrajParams<F>, sim: &Sim<F>) {
    if step_traj(t, p, sim).ok {
        t.nloc += 1;
    }
}

/// The steps from global step `step0` on which no slot boundary of the fit falls, at most
/// `steps`, returning how many were taken: exactly `advance` on such steps (mechanics, peak, the
/// slot integrals and the clock's phase, local time), but on local copies of the few fields
/// involved. It stops before a step that would cross a boundary, start the forced model's fit,
/// diverge or cross the section (while sections are recorded), which `advance` then takes (a
/// section's step is computed twice, once here to find it, rarely enough not to matter). (On lavapipe, keeping the
/// hot loop out of the `Traj` struct made the fit phase about 5× faster.)
pub fn free_steps<F: Real>(
    t: &mut Traj<F>,
    p: &TrajParams<F>,
    sim: &Sim<F>,
    step0: u32,
    steps: u32,
) -> u32 {
    if t.status != STATUS_RUNNING {
        return 0;
    }
    let coupled = sim.model == MODEL_COUPLED;
    let forced = sim.model == MODEL_FORCED;
    let rk4 = sim.method == METHOD_RK4;
    let sections = sim.sec_k > 0;
    let dt = sim.dt;
    let du = t.omega_hat * dt * (F::from_f64(NFIT as f64) / c::<F>(TWO_PI));
    let (rc, rs) = (t.rc, t.rs);
    let fit_from = t.fit_from;
    let mut m = Mech {
        x: t.x,
        v: t.v,
        x2: t.x2,
        v2: t.v2,
    };
    let (mut cd, mut sd) = (t.cd, t.sd);
    let (mut u, mut peak, mut nloc) = (t.u, t.peak, t.nloc);
    let mut acc = t.slot_acc();
    let tangent = sim.lyap != 0;
    let mut d = Mech {
        x: t.tx,
        v: t.tv,
        x2: t.tx2,
        v2: t.tv2,
    };
    let mut k = 0;
    while k < steps {
        let step = step0 + k;
        let fit = step >= fit_from;
        if fit && (u + du >= c(1.0) || (forced && step == fit_from)) {
            break;
        }
        if lyap_due(sim, step) {
            break;
        }
        let (m1, cd1, sd1) = step_mech(p, coupled, rk4, dt, m, cd, sd, rc, rs);
        if !mech_ok(&m1, sim.diverge_bound) {
            break;
        }
        if sections && step >= sim.sec_from && section_crosses(sim, cd, sd, cd1, sd1) {
            break;
        }
        if tangent {
            d = step_tangent(p, coupled, rk4, dt, m, d, cd, sd, rc, rs);
        }
        if fit {
            acc = slot_step(acc, coupled, cd1, sd1, m1);
            u += du;
        }
        m = m1;
        cd = cd1;
        sd = sd1;
        if step >= sim.measure_step {
            peak = peak.max(m.x.abs());
        }
        nloc += 1;
        k += 1;
    }
    t.x = m.x;
    t.v = m.v;
    t.x2 = m.x2;
    t.v2 = m.v2;
    t.cd = cd;
    t.sd = sd;
    t.u = u;
    t.set_slot_acc(acc);
    (t.tx, t.tv, t.tx2, t.tv2) = (d.x, d.v, d.x2, d.v2);
    t.peak = peak;
    t.nloc = nloc;
    t.steps_done += k;
    k
}

/// `steps` consecutive steps from global step `step0` (the body of the WGSL entry `main`).
pub fn run_steps<F: Real>(
    t: &mut Traj<F>,
    p: &TrajParams<F>,
    sim: &Sim<F>,
    step0: u32,
    steps: u32,
) {
    let mut k = 0;
    while k < steps {
        k += free_steps(t, p, sim, step0 + k, steps - k);
        if k < steps {
            advance(t, p, sim, step0 + k);
            k += 1;
        }
    }
}

/// `steps` consecutive `advance_integrate` steps (the body of the WGSL entry `main_integrate`).
pub fn run_steps_integrate<F: Real>(t: &mut Traj<F>, p: &TrajParams<F>, sim: &Sim<F>, steps: u32) {
    for _ in 0..steps {
        advance_integrate(t, p, sim);
    }
}

macro_rules! traj_fields {
    (floats: $($f:ident),* ; ints: $($u:ident),*) => {
        impl<F: Real> Traj<F> {
            /// Names of the float fields in SoA order (checked against `layout::STATE_F_FIELDS`).
            pub const FLOAT_NAMES: &'static [&'static str] = &[$(stringify!($f)),*];
            /// Names of the integer fields in SoA order (checked against `layout::STATE_U_FIELDS`).
            pub const INT_NAMES: &'static [&'static str] = &[$(stringify!($u)),*];
            /// The float fields in SoA order.
            pub fn floats(&self) -> Vec<F> {
                vec![$(self.$f),*]
            }
            /// The integer fields in SoA order.
            pub fn ints(&self) -> Vec<u32> {
                vec![$(self.$u),*]
            }
            /// Sets the float fields from SoA order.
            pub fn set_floats(&mut self, v: &[F]) {
                let mut it = v.iter();
                $(self.$f = *it.next().expect("float field");)*
            }
            /// Sets the integer fields from SoA order.
            pub fn set_ints(&mut self, v: &[u32]) {
                let mut it = v.iter();
                $(self.$u = *it.next().expect("int field");)*
            }
        }
    };
}

traj_fields!(floats: x, v, x2, v2, cd, sd, rc, rs, omega_hat, u, gc, gs, kxc, kxs, k2c, k2s, sum_xc, sum_xs, sum_fc,
    sum_fs, sum_2c, sum_2s, sum_db, acc_xc, acc_xs, acc_fc, acc_fs, acc_2c, acc_2s, acc_db,
    prev_off, beta_prev, amp, rate, peak, phase_acc,
    phase_c, time_acc, time_c, phase_at0, time_at0, phase_at1, time_at1, phase_at2, time_at2,
    phase_at3, time_at3, rmin1, rmax1, amin1, amax1, rmin2, rmax2, amin2, amax2, tx, tv, tx2,
    tv2, lyap_m, lyap_e;
    ints: head, count, status, nmeas, steps_done, nloc, fit_from, sec_n);
