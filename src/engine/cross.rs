//! The slot-boundary crossings of the CPU lanes loop (`cpu::run_group_as`), lane-wise: where
//! enough lanes of a group cross one slot boundary each in the same step (a forced sweep's or a
//! basin map's lanes, whose clocks run together), the arithmetic of `ensemble::sample_clock`'s
//! one-boundary case runs on all of them at once, on [`Lanes`] (the kernels' own `run_end`,
//! `rotate` and `slot_piece`, which the compiler vectorises), and the boundary's
//! `phase_fit::fit_push` (the ring, the fit, the controller, the measurement) lane by lane on
//! each lane's own `Traj`. No twin of its own: it is `sample_clock` with its lanes side by side,
//! every lane doing exactly its arithmetic in its order, so a lane's bits are the scalar twin's
//! (tests/gpu_twin.rs). A lane crossing in a step of its own (the self-sustained ensembles,
//! whose clocks run apart), the forced model's first fitted step and a step over two
//! boundaries stay with the scalar clock. On the AVX-512 f32 path the forced model's pushes
//! wait for the fitted steps that follow, one after each ([`Deferred`]): a push changes nothing
//! the mechanics read there, and the core overlaps its chain with a step's.

use crate::kernels::ensemble::{slot_piece, Sim, Traj};
use crate::kernels::phase_fit::{fit_push, run_end, SlotAcc, TWO_PI};
use crate::kernels::real::{Lanes, Real};
use crate::kernels::rhs::TrajParams;
use crate::kernels::stepper::{rotate, Mech};
use crate::layout::{NFIT, NTIME};

/// The fewest lanes of a group whose crossings in one step [`cross_lanes`] takes; fewer go to
/// the scalar sample clock one by one.
pub const LANEWISE_MIN: usize = 4;

/// What [`cross_lanes`] updates on the crossing lanes: the force phasor and half-step rotation
/// (which the phase control resets), the clock, Ω̂, the local time and the open slots.
pub struct CrossHot<'a, F, const L: usize> {
    pub cd: &'a mut [F; L],
    pub sd: &'a mut [F; L],
    pub rc: &'a mut [F; L],
    pub rs: &'a mut [F; L],
    pub u: &'a mut [F; L],
    pub w: &'a mut [F; L],
    pub nloc: &'a mut [u32; L],
    pub acc: &'a mut SlotAcc<Lanes<F, L>>,
}

/// A group's state before its step, as [`cross_lanes`] reads it: the mechanics, the force
/// phasor, the clock and the open slots' sums.
pub type Before<'a, F, const L: usize> = (
    &'a Mech<Lanes<F, L>>,
    ([F; L], [F; L]),
    [F; L],
    &'a SlotAcc<Lanes<F, L>>,
);

/// The forced model's `fit_push` calls of a group's crossing lanes, put off to the fitted steps
/// that follow (one after each, `cpu::run_group_as`), where the core runs each push's chain of
/// divisions and polynomials beside a step's instead of sixteen pushes in a row. The forced
/// model's push changes nothing the mechanics or the clock read (the force's phase is the
/// drive's; the local time's reset at the time ring's wrap is done at the crossing), so a push
/// may wait until the lane's next crossing; every one runs before it, and before anything else
/// reads the lane's `Traj` (`flush`). The same calls with the same arguments: the same bits.
pub struct Deferred<F, const L: usize> {
    /// Lanes with a push waiting, in the order they were put off.
    queue: [usize; L],
    len: usize,
    /// Each lane's push: (jxc, jxs, fs, j2c, j2s, ts, rem), the step, the local time before it.
    args: [[F; 7]; L],
    step: [u32; L],
    nloc: [u32; L],
}

impl<F: Real, const L: usize> Default for Deferred<F, L> {
    fn default() -> Self {
        let z = F::from_f64(0.0);
        Deferred {
            queue: [0; L],
            len: 0,
            args: [[z; 7]; L],
            step: [0; L],
            nloc: [0; L],
        }
    }
}

impl<F: Real, const L: usize> Deferred<F, L> {
    /// Whether no push is waiting.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn push(&mut self, l: usize, args: [F; 7], step: u32, nloc: u32) {
        debug_assert!(self.len < L && !self.queue[..self.len].contains(&l));
        self.queue[self.len] = l;
        self.len += 1;
        (self.args[l], self.step[l], self.nloc[l]) = (args, step, nloc);
    }

    /// Runs the newest waiting push, if any.
    #[inline(never)]
    pub fn run_one(&mut self, trajs: &mut [Traj<F>], ps: &[TrajParams<F>], sim: &Sim<F>) {
        if self.len == 0 {
            return;
        }
        self.len -= 1;
        let l = self.queue[self.len];
        let t = &mut trajs[l];
        let [jxc, jxs, fs, j2c, j2s, ts, rem] = self.args[l];
        t.nloc = self.nloc[l];
        fit_push(
            t,
            &ps[l],
            sim,
            jxc,
            jxs,
            fs,
            j2c,
            j2s,
            ts,
            rem,
            self.step[l],
        );
    }

    /// Runs every waiting push.
    pub fn flush(&mut self, trajs: &mut [Traj<F>], ps: &[TrajParams<F>], sim: &Sim<F>) {
        while self.len > 0 {
            self.run_one(trajs, ps, sim);
        }
    }
}

/// `ensemble::sample_clock` on the lanes `on` of a group, each of whose step (from the state
/// `before` to `m1`, the state after it) crosses exactly one slot boundary and is not the
/// forced model's first fitted step. The other lanes' values are computed and dropped.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn cross_lanes<F: Real, const L: usize>(
    on: &[bool; L],
    trajs: &mut [Traj<F>],
    ps: &[TrajParams<F>],
    sim: &Sim<F>,
    coupled: bool,
    (m0, (cd0, sd0), u_old, acc0): Before<'_, F, L>,
    m1: &Mech<Lanes<F, L>>,
    h: CrossHot<'_, F, L>,
    step: u32,
    mut defer: Option<&mut Deferred<F, L>>,
) {
    let dt = Lanes([sim.dt; L]);
    let (one, z) = (Lanes([F::from_f64(1.0); L]), Lanes([F::from_f64(0.0); L]));
    let per_2pi = F::from_f64(NFIT as f64) / F::from_f64(TWO_PI);
    let (cd0, sd0, uo) = (Lanes(cd0), Lanes(sd0), Lanes(u_old));
    // The step up to the boundary: the run of whole steps ends at its start, then its piece.
    let w = Lanes(*h.w);
    let du = w * dt * Lanes([per_2pi; L]);
    let u_new = uo + du;
    let hw = w * dt;
    let (gc, gs) = (acc0.gc, -acc0.gs);
    let ex = run_end(m0.x, m0.v, cd0, sd0, w, hw);
    let jx = rotate(hw * (acc0.kxc - ex.0), hw * (acc0.kxs - ex.1), gc, gs);
    let mut j2 = (z, z);
    if coupled {
        let e2 = run_end(m0.x2, m0.v2, cd0, sd0, w, hw);
        j2 = rotate(hw * (acc0.k2c - e2.0), hw * (acc0.k2s - e2.1), gc, gs);
    }
    let ba = rotate(cd0, sd0, gc, gs);
    let s = (one - uo) / du;
    let pc = slot_piece(
        coupled, dt, *m0, *m1, jx, j2, ba, z, s, uo, one, m0.x, m0.x2,
    );
    let fm = rotate(cd0, sd0, pc.e.0, pc.e.1);
    let fz = rotate(fm.0, fm.1, pc.e.0, pc.e.1);
    let mut nl = [F::from_f64(0.0); L];
    for l in 0..L {
        nl[l] = F::from_f64(h.nloc[l].wrapping_sub(1) as f64);
    }
    let ts = (Lanes(nl) + s) * dt;
    let rem = (one - s) * dt;
    // The boundary, lane by lane on each lane's own state: `fit_push` (ring, fit, controller,
    // measurement); the forced model's later (`defer`), its local time's reset now.
    for l in 0..L {
        if !on[l] {
            continue;
        }
        let t = &mut trajs[l];
        let (jxc, jxs, j2c, j2s) = (pc.jx.0 .0[l], pc.jx.1 .0[l], pc.j2.0 .0[l], pc.j2.1 .0[l]);
        let (fs, tsl, rl) = (fz.0 .0[l], ts.0[l], rem.0[l]);
        if let Some(d) = defer.as_deref_mut() {
            d.push(l, [jxc, jxs, fs, j2c, j2s, tsl, rl], step, h.nloc[l] - 1);
            if (t.head + 1).is_multiple_of(NTIME as u32) {
                h.nloc[l] = 1;
            }
            continue;
        }
        (t.cd, t.sd, t.rc, t.rs) = (h.cd[l], h.sd[l], h.rc[l], h.rs[l]);
        (t.omega_hat, t.nloc) = (h.w[l], h.nloc[l] - 1);
        fit_push(t, &ps[l], sim, jxc, jxs, fs, j2c, j2s, tsl, rl, step);
        (h.cd[l], h.sd[l], h.rc[l], h.rs[l]) = (t.cd, t.sd, t.rc, t.rs);
        (h.w[l], h.nloc[l]) = (t.omega_hat, t.nloc + 1);
    }
    // The rest of the step, in the new slot: its g, and the next run's start at the new rate.
    let (tcd, tsd) = (Lanes(*h.cd), Lanes(*h.sd));
    let u_end = u_new - one;
    let (ba, zz) = ((one, z), (z, z));
    let pc2 = slot_piece(
        coupled, dt, *m0, *m1, zz, zz, ba, s, one, z, u_end, pc.xb, pc.x2b,
    );
    let (gc, gs) = rotate(tcd, tsd, pc2.b.0, -pc2.b.1);
    let w1 = Lanes(*h.w);
    let h1 = w1 * dt;
    let ex = run_end(m1.x, m1.v, tcd, tsd, w1, h1);
    let (jc, js) = rotate(pc2.jx.0, pc2.jx.1, gc, gs);
    let (mut k2c, mut k2s) = (z, z);
    if coupled {
        let e2 = run_end(m1.x2, m1.v2, tcd, tsd, w1, h1);
        let (yc, ys) = rotate(pc2.j2.0, pc2.j2.1, gc, gs);
        (k2c, k2s) = (yc / h1 + e2.0, ys / h1 + e2.1);
    }
    let (kxc, kxs) = (jc / h1 + ex.0, js / h1 + ex.1);
    let a = &mut *h.acc;
    for l in 0..L {
        if on[l] {
            (a.gc.0[l], a.gs.0[l]) = (gc.0[l], gs.0[l]);
            (a.kxc.0[l], a.kxs.0[l]) = (kxc.0[l], kxs.0[l]);
            (a.k2c.0[l], a.k2s.0[l]) = (k2c.0[l], k2s.0[l]);
            h.u[l] = u_end.0[l];
        }
    }
}
