// ensemble.wgsl, Rust twin: src/kernels/ensemble.rs
// the per-trajectory ensemble kernel (one invocation per trajectory; state kept
// in SoA storage buffers between dispatches).
// (`Traj`, `Sim`, `mech_ok`, `sample_clock`, `slot_piece`, `step_traj`, `advance`, `advance_integrate`;
// the entry points `main` and `main_integrate` loop over `advance` / `advance_integrate`, as
// `run_steps` and `run_steps_integrate` do there). Trajectories are initialised on
// the host by the twin's `init_traj` and uploaded.

struct Sim {
    model: u32,
    method: u32,
    dt: real,
    omega_lo: real,
    omega_hi: real,
    diverge_bound: real,
    measure_step: u32,
    total_steps: u32,
    sec_k: u32,
    sec_from: u32,
    sec_c: real,
    sec_s: real,
    lyap: u32,
    lyap_from: u32,
}

struct Traj {
    x: real,
    v: real,
    x2: real,
    v2: real,
    cd: real,
    sd: real,
    rc: real,
    rs: real,
    omega_hat: real,
    u: real,
    gc: real,
    gs: real,
    kxc: real,
    kxs: real,
    k2c: real,
    k2s: real,
    sum_xc: real,
    sum_xs: real,
    sum_fc: real,
    sum_fs: real,
    sum_2c: real,
    sum_2s: real,
    sum_db: real,
    acc_xc: real,
    acc_xs: real,
    acc_fc: real,
    acc_fs: real,
    acc_2c: real,
    acc_2s: real,
    acc_db: real,
    prev_off: real,
    beta_prev: real,
    amp: real,
    rate: real,
    peak: real,
    phase_acc: real,
    phase_c: real,
    time_acc: real,
    time_c: real,
    phase_at0: real,
    time_at0: real,
    phase_at1: real,
    time_at1: real,
    phase_at2: real,
    time_at2: real,
    phase_at3: real,
    time_at3: real,
    rmin1: real,
    rmax1: real,
    amin1: real,
    amax1: real,
    rmin2: real,
    rmax2: real,
    amin2: real,
    amax2: real,
    tx: real,
    tv: real,
    tx2: real,
    tv2: real,
    lyap_m: real,
    lyap_e: real,
    head: u32,
    count: u32,
    status: u32,
    nmeas: u32,
    steps_done: u32,
    nloc: u32,
    fit_from: u32,
    sec_n: u32,
}

@group(0) @binding(BIND_SIM) var<uniform> sim_params: SimParams;
@group(0) @binding(BIND_PARAMS) var<storage, read> params: array<real>;
@group(0) @binding(BIND_STATE_F) var<storage, read_write> state_f: array<real>;
@group(0) @binding(BIND_STATE_U) var<storage, read_write> state_u: array<u32>;
@group(0) @binding(BIND_RINGS) var<storage, read_write> rings: array<real>;
@group(0) @binding(BIND_SECTIONS) var<storage, read_write> sections: array<real>;
@group(0) @binding(BIND_SECTION_STEPS) var<storage, read_write> section_steps: array<u32>;

// This invocation's trajectory and the SoA stride; the ring stays in storage (coalesced:
// entry k of consecutive trajectories is contiguous), the twin keeps it in `Traj::ring`.
var<private> traj_index: u32;
var<private> traj_stride: u32;

fn ring_get(k: u32) -> real {
    return rings[k * traj_stride + traj_index];
}

fn ring_set(k: u32, v: real) {
    rings[k * traj_stride + traj_index] = v;
}

// Field f of section entry j (ring of k entries), SoA across trajectories.
fn sec_set(k: u32, j: u32, f: u32, v: real) {
    sections[(f * k + j) * traj_stride + traj_index] = v;
}

fn sec_step_set(j: u32, step: u32) {
    section_steps[j * traj_stride + traj_index] = step;
}

fn set_slot_acc(t: ptr<function, Traj>, a: SlotAcc) {
    (*t).gc = a.gc;
    (*t).gs = a.gs;
    (*t).kxc = a.kxc;
    (*t).kxs = a.kxs;
    (*t).k2c = a.k2c;
    (*t).k2s = a.k2s;
}

fn load_params(i: u32, n: u32) -> TrajParams {
    return TrajParams(
        params[P_PHI0 * n + i],
        params[P_F0 * n + i],
        params[P_OMEGA_DRIVE * n + i],
        params[P_ALPHA * n + i],
        params[P_Q_INV * n + i],
        params[P_BETA * n + i],
        params[P_OMEGA2 * n + i],
        params[P_Q2_INV * n + i],
        params[P_J1 * n + i],
        params[P_J2 * n + i],
    );
}

fn load_traj(i: u32, n: u32) -> Traj {
    var t: Traj;
    t.x = state_f[SF_X * n + i];
    t.v = state_f[SF_V * n + i];
    t.x2 = state_f[SF_X2 * n + i];
    t.v2 = state_f[SF_V2 * n + i];
    t.cd = state_f[SF_CD * n + i];
    t.sd = state_f[SF_SD * n + i];
    t.rc = state_f[SF_RC * n + i];
    t.rs = state_f[SF_RS * n + i];
    t.omega_hat = state_f[SF_OMEGA_HAT * n + i];
    t.u = state_f[SF_U * n + i];
    t.gc = state_f[SF_GC * n + i];
    t.gs = state_f[SF_GS * n + i];
    t.kxc = state_f[SF_KXC * n + i];
    t.kxs = state_f[SF_KXS * n + i];
    t.k2c = state_f[SF_K2C * n + i];
    t.k2s = state_f[SF_K2S * n + i];
    t.sum_xc = state_f[SF_SUM_XC * n + i];
    t.sum_xs = state_f[SF_SUM_XS * n + i];
    t.sum_fc = state_f[SF_SUM_FC * n + i];
    t.sum_fs = state_f[SF_SUM_FS * n + i];
    t.sum_2c = state_f[SF_SUM_2C * n + i];
    t.sum_2s = state_f[SF_SUM_2S * n + i];
    t.sum_db = state_f[SF_SUM_DB * n + i];
    t.acc_xc = state_f[SF_ACC_XC * n + i];
    t.acc_xs = state_f[SF_ACC_XS * n + i];
    t.acc_fc = state_f[SF_ACC_FC * n + i];
    t.acc_fs = state_f[SF_ACC_FS * n + i];
    t.acc_2c = state_f[SF_ACC_2C * n + i];
    t.acc_2s = state_f[SF_ACC_2S * n + i];
    t.acc_db = state_f[SF_ACC_DB * n + i];
    t.prev_off = state_f[SF_PREV_OFF * n + i];
    t.beta_prev = state_f[SF_BETA_PREV * n + i];
    t.amp = state_f[SF_AMP * n + i];
    t.rate = state_f[SF_RATE * n + i];
    t.peak = state_f[SF_PEAK * n + i];
    t.phase_acc = state_f[SF_PHASE_ACC * n + i];
    t.phase_c = state_f[SF_PHASE_C * n + i];
    t.time_acc = state_f[SF_TIME_ACC * n + i];
    t.time_c = state_f[SF_TIME_C * n + i];
    t.phase_at0 = state_f[SF_PHASE_AT0 * n + i];
    t.time_at0 = state_f[SF_TIME_AT0 * n + i];
    t.phase_at1 = state_f[SF_PHASE_AT1 * n + i];
    t.time_at1 = state_f[SF_TIME_AT1 * n + i];
    t.phase_at2 = state_f[SF_PHASE_AT2 * n + i];
    t.time_at2 = state_f[SF_TIME_AT2 * n + i];
    t.phase_at3 = state_f[SF_PHASE_AT3 * n + i];
    t.time_at3 = state_f[SF_TIME_AT3 * n + i];
    t.rmin1 = state_f[SF_RMIN1 * n + i];
    t.rmax1 = state_f[SF_RMAX1 * n + i];
    t.amin1 = state_f[SF_AMIN1 * n + i];
    t.amax1 = state_f[SF_AMAX1 * n + i];
    t.rmin2 = state_f[SF_RMIN2 * n + i];
    t.rmax2 = state_f[SF_RMAX2 * n + i];
    t.amin2 = state_f[SF_AMIN2 * n + i];
    t.amax2 = state_f[SF_AMAX2 * n + i];
    t.tx = state_f[SF_TX * n + i];
    t.tv = state_f[SF_TV * n + i];
    t.tx2 = state_f[SF_TX2 * n + i];
    t.tv2 = state_f[SF_TV2 * n + i];
    t.lyap_m = state_f[SF_LYAP_M * n + i];
    t.lyap_e = state_f[SF_LYAP_E * n + i];
    t.head = state_u[SU_HEAD * n + i];
    t.count = state_u[SU_COUNT * n + i];
    t.status = state_u[SU_STATUS * n + i];
    t.nmeas = state_u[SU_NMEAS * n + i];
    t.steps_done = state_u[SU_STEPS_DONE * n + i];
    t.nloc = state_u[SU_NLOC * n + i];
    t.fit_from = state_u[SU_FIT_FROM * n + i];
    t.sec_n = state_u[SU_SEC_N * n + i];
    return t;
}

fn store_traj(i: u32, n: u32, t: ptr<function, Traj>) {
    state_f[SF_X * n + i] = (*t).x;
    state_f[SF_V * n + i] = (*t).v;
    state_f[SF_X2 * n + i] = (*t).x2;
    state_f[SF_V2 * n + i] = (*t).v2;
    state_f[SF_CD * n + i] = (*t).cd;
    state_f[SF_SD * n + i] = (*t).sd;
    state_f[SF_RC * n + i] = (*t).rc;
    state_f[SF_RS * n + i] = (*t).rs;
    state_f[SF_OMEGA_HAT * n + i] = (*t).omega_hat;
    state_f[SF_U * n + i] = (*t).u;
    state_f[SF_GC * n + i] = (*t).gc;
    state_f[SF_GS * n + i] = (*t).gs;
    state_f[SF_KXC * n + i] = (*t).kxc;
    state_f[SF_KXS * n + i] = (*t).kxs;
    state_f[SF_K2C * n + i] = (*t).k2c;
    state_f[SF_K2S * n + i] = (*t).k2s;
    state_f[SF_SUM_XC * n + i] = (*t).sum_xc;
    state_f[SF_SUM_XS * n + i] = (*t).sum_xs;
    state_f[SF_SUM_FC * n + i] = (*t).sum_fc;
    state_f[SF_SUM_FS * n + i] = (*t).sum_fs;
    state_f[SF_SUM_2C * n + i] = (*t).sum_2c;
    state_f[SF_SUM_2S * n + i] = (*t).sum_2s;
    state_f[SF_SUM_DB * n + i] = (*t).sum_db;
    state_f[SF_ACC_XC * n + i] = (*t).acc_xc;
    state_f[SF_ACC_XS * n + i] = (*t).acc_xs;
    state_f[SF_ACC_FC * n + i] = (*t).acc_fc;
    state_f[SF_ACC_FS * n + i] = (*t).acc_fs;
    state_f[SF_ACC_2C * n + i] = (*t).acc_2c;
    state_f[SF_ACC_2S * n + i] = (*t).acc_2s;
    state_f[SF_ACC_DB * n + i] = (*t).acc_db;
    state_f[SF_PREV_OFF * n + i] = (*t).prev_off;
    state_f[SF_BETA_PREV * n + i] = (*t).beta_prev;
    state_f[SF_AMP * n + i] = (*t).amp;
    state_f[SF_RATE * n + i] = (*t).rate;
    state_f[SF_PEAK * n + i] = (*t).peak;
    state_f[SF_PHASE_ACC * n + i] = (*t).phase_acc;
    state_f[SF_PHASE_C * n + i] = (*t).phase_c;
    state_f[SF_TIME_ACC * n + i] = (*t).time_acc;
    state_f[SF_TIME_C * n + i] = (*t).time_c;
    state_f[SF_PHASE_AT0 * n + i] = (*t).phase_at0;
    state_f[SF_TIME_AT0 * n + i] = (*t).time_at0;
    state_f[SF_PHASE_AT1 * n + i] = (*t).phase_at1;
    state_f[SF_TIME_AT1 * n + i] = (*t).time_at1;
    state_f[SF_PHASE_AT2 * n + i] = (*t).phase_at2;
    state_f[SF_TIME_AT2 * n + i] = (*t).time_at2;
    state_f[SF_PHASE_AT3 * n + i] = (*t).phase_at3;
    state_f[SF_TIME_AT3 * n + i] = (*t).time_at3;
    state_f[SF_RMIN1 * n + i] = (*t).rmin1;
    state_f[SF_RMAX1 * n + i] = (*t).rmax1;
    state_f[SF_AMIN1 * n + i] = (*t).amin1;
    state_f[SF_AMAX1 * n + i] = (*t).amax1;
    state_f[SF_RMIN2 * n + i] = (*t).rmin2;
    state_f[SF_RMAX2 * n + i] = (*t).rmax2;
    state_f[SF_AMIN2 * n + i] = (*t).amin2;
    state_f[SF_AMAX2 * n + i] = (*t).amax2;
    state_f[SF_TX * n + i] = (*t).tx;
    state_f[SF_TV * n + i] = (*t).tv;
    state_f[SF_TX2 * n + i] = (*t).tx2;
    state_f[SF_TV2 * n + i] = (*t).tv2;
    state_f[SF_LYAP_M * n + i] = (*t).lyap_m;
    state_f[SF_LYAP_E * n + i] = (*t).lyap_e;
    state_u[SU_HEAD * n + i] = (*t).head;
    state_u[SU_COUNT * n + i] = (*t).count;
    state_u[SU_STATUS * n + i] = (*t).status;
    state_u[SU_NMEAS * n + i] = (*t).nmeas;
    state_u[SU_STEPS_DONE * n + i] = (*t).steps_done;
    state_u[SU_NLOC * n + i] = (*t).nloc;
    state_u[SU_FIT_FROM * n + i] = (*t).fit_from;
    state_u[SU_SEC_N * n + i] = (*t).sec_n;
}

// WGSL has no isFinite built-in: NaN fails every comparison, ±inf exceeds the largest finite
// value of the float type (REAL_MAX).
// (The twin uses Rust's `is_finite`, which says the same.)
fn is_finite(a: real) -> bool {
    return abs(a) <= REAL_MAX;
}

fn mech_ok(m1: Mech, bound: real) -> bool {
    let finite = is_finite(m1.x) && is_finite(m1.v) && is_finite(m1.x2) && is_finite(m1.v2);
    return finite && abs(m1.x) <= bound && abs(m1.x2) <= bound;
}

// The force's phase passed the section's psi upwards in this step (see the twin).
fn section_crosses(sim: Sim, cd0: real, sd0: real, cd1: real, sd1: real) -> bool {
    let s0 = sd0 * sim.sec_c - cd0 * sim.sec_s;
    let s1 = sd1 * sim.sec_c - cd1 * sim.sec_s;
    let c1 = cd1 * sim.sec_c + sd1 * sim.sec_s;
    return (s0 < 0.0) & !(s1 < 0.0) & (c1 > 0.0);
}

// The crossing's fraction of the step and the Hermite-interpolated state there, into ring
// entry sec_n mod K (see the twin).
fn record_section(t: ptr<function, Traj>, p: TrajParams, sim: Sim, m0: Mech, m1: Mech, cd0: real, sd0: real, rc: real, rs: real, step: u32) {
    let dt = sim.dt;
    let r0c = cd0 * sim.sec_c + sd0 * sim.sec_s;
    let r0s = sd0 * sim.sec_c - cd0 * sim.sec_s;
    let adv = ratan2((*t).sd * cd0 - (*t).cd * sd0, (*t).cd * cd0 + (*t).sd * sd0);
    var s = real(0.0);
    if adv > 0.0 {
        s = min(max(ratan2(-r0s, r0c) / adv, 0.0), 1.0);
    }
    let h = rotate(cd0, sd0, rc, rs);
    let e = rotate(h.x, h.y, rc, rs);
    let a0 = accel1(p, m0.x, m0.v, m0.x2, cd0);
    let a1 = accel1(p, m1.x, m1.v, m1.x2, e.x);
    let x = hermite(s, dt, m0.x, m0.v, m1.x, m1.v);
    let v = hermite(s, dt, m0.v, a0, m1.v, a1);
    var x2 = real(0.0);
    var v2 = real(0.0);
    if sim.model == MODEL_COUPLED {
        let b0 = accel2(p, m0.x, m0.x2, m0.v2);
        let b1 = accel2(p, m1.x, m1.x2, m1.v2);
        x2 = hermite(s, dt, m0.x2, m0.v2, m1.x2, m1.v2);
        v2 = hermite(s, dt, m0.v2, b0, m1.v2, b1);
    }
    let k = sim.sec_k;
    let j = (*t).sec_n % k;
    sec_set(k, j, SEC_S, s);
    sec_set(k, j, SEC_X, x);
    sec_set(k, j, SEC_V, v);
    sec_set(k, j, SEC_X2, x2);
    sec_set(k, j, SEC_V2, v2);
    sec_step_set(j, step);
    (*t).sec_n += 1u;
}

fn sample_clock(t: ptr<function, Traj>, p: TrajParams, sim: Sim, m0: Mech, m1: Mech, cd0: real, sd0: real, step: u32) {
    let dt = sim.dt;
    let w = (*t).omega_hat;
    let du = w * dt * (real(NFIT) / TWO_PI);
    let u_old = (*t).u;
    let u_new = u_old + du;
    let coupled = sim.model == MODEL_COUPLED;
    let one: real = 1.0;
    let h = w * dt;
    if sim.model == MODEL_FORCED && step == (*t).fit_from {
        (*t).nloc = 0u;
        (*t).gc = cd0;
        (*t).gs = sd0;
        let e = run_end(m0.x, m0.v, cd0, sd0, w, h);
        (*t).kxc = e.x;
        (*t).kxs = e.y;
        if coupled {
            let e2 = run_end(m0.x2, m0.v2, cd0, sd0, w, h);
            (*t).k2c = e2.x;
            (*t).k2s = e2.y;
        }
    }
    if !(u_new >= one) {
        let k = slot_step(vec4<real>((*t).kxc, (*t).kxs, (*t).k2c, (*t).k2s), coupled, (*t).cd, (*t).sd, m1);
        (*t).kxc = k.x;
        (*t).kxs = k.y;
        (*t).k2c = k.z;
        (*t).k2s = k.w;
        (*t).u = u_new;
        return;
    }
    let z: real = 0.0;
    let gc = (*t).gc;
    let gs = -(*t).gs;
    let ex = run_end(m0.x, m0.v, cd0, sd0, w, h);
    var jx = rotate(h * ((*t).kxc - ex.x), h * ((*t).kxs - ex.y), gc, gs);
    var j2 = vec2<real>(z, z);
    if coupled {
        let e2 = run_end(m0.x2, m0.v2, cd0, sd0, w, h);
        j2 = rotate(h * ((*t).k2c - e2.x), h * ((*t).k2s - e2.y), gc, gs);
    }
    var ba = rotate(cd0, sd0, gc, gs);
    var sa = z;
    var ua = u_old;
    var xa = m0.x;
    var x2a = m0.x2;
    var fz = vec2<real>(cd0, sd0);
    var kcross = one;
    while kcross <= u_new {
        let s = (kcross - u_old) / du;
        let pc = slot_piece(coupled, dt, m0, m1, jx, j2, ba, sa, s, ua, one, xa, x2a);
        let fm = rotate(fz.x, fz.y, pc.e.x, pc.e.y);
        fz = rotate(fm.x, fm.y, pc.e.x, pc.e.y);
        let fs = fz.x;
        let ts = (real((*t).nloc) + s) * dt;
        fit_push(t, p, sim, pc.jx.x, pc.jx.y, fs, pc.j2.x, pc.j2.y, ts, (one - s) * dt, step);
        jx = vec2<real>(z, z);
        j2 = vec2<real>(z, z);
        ba = vec2<real>(one, z);
        xa = pc.xb;
        x2a = pc.x2b;
        sa = s;
        ua = z;
        kcross += one;
    }
    let u_end = u_new - (kcross - one);
    let pc = slot_piece(coupled, dt, m0, m1, jx, j2, ba, sa, one, ua, u_end, xa, x2a);
    let g = rotate((*t).cd, (*t).sd, pc.b.x, -pc.b.y);
    let w1 = (*t).omega_hat;
    let h1 = w1 * dt;
    let ex1 = run_end(m1.x, m1.v, (*t).cd, (*t).sd, w1, h1);
    let kx = rotate(pc.jx.x, pc.jx.y, g.x, g.y);
    var k2 = vec2<real>(z, z);
    if coupled {
        let e2 = run_end(m1.x2, m1.v2, (*t).cd, (*t).sd, w1, h1);
        let y = rotate(pc.j2.x, pc.j2.y, g.x, g.y);
        k2 = vec2<real>(y.x / h1 + e2.x, y.y / h1 + e2.y);
    }
    set_slot_acc(t, SlotAcc(g.x, g.y, kx.x / h1 + ex1.x, kx.y / h1 + ex1.y, k2.x, k2.y));
    (*t).u = u_end;
}

struct Piece {
    jx: vec2<real>,
    j2: vec2<real>,
    b: vec2<real>,
    e: vec2<real>,
    xb: real,
    x2b: real,
}

fn slot_piece(coupled: bool, dt: real, m0: Mech, m1: Mech, jx: vec2<real>, j2: vec2<real>, ba: vec2<real>, sa: real, sb: real, ua: real, ub: real, xa: real, x2a: real) -> Piece {
    let half: real = 0.5;
    let slot_phase = TWO_PI / real(NFIT);
    let sm = half * (sa + sb);
    let hang = half * slot_phase * (ub - ua);
    let e = sincos_small(hang);
    let ec = e.x;
    let es = e.y;
    let bm = rotate(ba.x, ba.y, ec, es);
    let bb = rotate(bm.x, bm.y, ec, es);
    let q = hang / 3.0;
    let xb = hermite(sb, dt, m0.x, m0.v, m1.x, m1.v);
    let xm = hermite(sm, dt, m0.x, m0.v, m1.x, m1.v);
    let jxn = simpson_add(jx.x, jx.y, q, xa, xm, xb, ba, bm, bb);
    var j2n = j2;
    var x2b: real = 0.0;
    if coupled {
        x2b = hermite(sb, dt, m0.x2, m0.v2, m1.x2, m1.v2);
        let x2m = hermite(sm, dt, m0.x2, m0.v2, m1.x2, m1.v2);
        j2n = simpson_add(j2.x, j2.y, q, x2a, x2m, x2b, ba, bm, bb);
    }
    return Piece(jxn, j2n, bb, e, xb, x2b);
}

struct StepOut {
    ok: bool,
    m0: Mech,
    m1: Mech,
    cd0: real,
    sd0: real,
}

fn step_traj(t: ptr<function, Traj>, p: TrajParams, sim: Sim) -> StepOut {
    (*t).steps_done += 1u;
    let m0 = Mech((*t).x, (*t).v, (*t).x2, (*t).v2);
    let cd0 = (*t).cd;
    let sd0 = (*t).sd;
    var out = StepOut(false, m0, m0, cd0, sd0);
    if (*t).status != STATUS_RUNNING {
        return out;
    }
    let coupled = sim.model == MODEL_COUPLED;
    let r = step_mech(p, coupled, sim.method == METHOD_RK4, sim.dt, m0, cd0, sd0, (*t).rc, (*t).rs);
    let m1 = r.m;
    if !mech_ok(m1, sim.diverge_bound) {
        (*t).status = STATUS_DIVERGED;
        return out;
    }
    if sim.lyap != 0u {
        let d0 = Mech((*t).tx, (*t).tv, (*t).tx2, (*t).tv2);
        let d1 = step_tangent(p, coupled, sim.method == METHOD_RK4, sim.dt, m0, d0, cd0, sd0, (*t).rc, (*t).rs);
        (*t).tx = d1.x;
        (*t).tv = d1.v;
        (*t).tx2 = d1.x2;
        (*t).tv2 = d1.v2;
    }
    (*t).x = m1.x;
    (*t).v = m1.v;
    (*t).x2 = m1.x2;
    (*t).v2 = m1.v2;
    (*t).cd = r.ph.x;
    (*t).sd = r.ph.y;
    out.ok = true;
    out.m1 = m1;
    return out;
}

fn lyap_due(sim: Sim, step: u32) -> bool {
    return sim.lyap != 0u && (step % LYAP_EVERY == 0u || step == sim.lyap_from);
}

// The tangent back to unit length; its growth since lyap_from kept as lyap_m * LYAP_SCALE^lyap_e.
fn lyap_renorm(t: ptr<function, Traj>, sim: Sim, step: u32) {
    let n = sqrt((*t).tx * (*t).tx + (*t).tv * (*t).tv + (*t).tx2 * (*t).tx2 + (*t).tv2 * (*t).tv2);
    if !(n > 0.0 && is_finite(n)) {
        return;
    }
    if step > sim.lyap_from {
        let big = LYAP_SCALE;
        let small = 1.0 / LYAP_SCALE;
        (*t).lyap_m *= n;
        if (*t).lyap_m > big {
            (*t).lyap_m *= small;
            (*t).lyap_e += 1.0;
        } else if (*t).lyap_m < small {
            (*t).lyap_m *= big;
            (*t).lyap_e -= 1.0;
        }
    }
    let inv = 1.0 / n;
    (*t).tx = (*t).tx * inv;
    (*t).tv = (*t).tv * inv;
    (*t).tx2 = (*t).tx2 * inv;
    (*t).tv2 = (*t).tv2 * inv;
}

fn advance(t: ptr<function, Traj>, p: TrajParams, sim: Sim, step: u32) {
    if lyap_due(sim, step) && (*t).status == STATUS_RUNNING {
        lyap_renorm(t, sim, step);
    }
    let rc = (*t).rc;
    let rs = (*t).rs;
    let o = step_traj(t, p, sim);
    if !o.ok {
        return;
    }
    if step >= sim.measure_step {
        (*t).peak = max((*t).peak, abs(o.m1.x));
    }
    if step >= (*t).fit_from {
        sample_clock(t, p, sim, o.m0, o.m1, o.cd0, o.sd0, step);
    }
    if sim.sec_k > 0u && step >= sim.sec_from && section_crosses(sim, o.cd0, o.sd0, (*t).cd, (*t).sd) {
        record_section(t, p, sim, o.m0, o.m1, o.cd0, o.sd0, rc, rs, step);
    }
    (*t).nloc += 1u;
}

fn advance_integrate(t: ptr<function, Traj>, p: TrajParams, sim: Sim) {
    if step_traj(t, p, sim).ok {
        (*t).nloc += 1u;
    }
}

// Steps without a sample on local copies of the fields involved; stops before a step that
// would sample or diverge (see the twin's comment).
fn free_steps(t: ptr<function, Traj>, p: TrajParams, sim: Sim, step0: u32, steps: u32) -> u32 {
    if (*t).status != STATUS_RUNNING {
        return 0u;
    }
    let coupled = sim.model == MODEL_COUPLED;
    let forced = sim.model == MODEL_FORCED;
    let rk4 = sim.method == METHOD_RK4;
    let sections = sim.sec_k > 0u;
    let dt = sim.dt;
    let du = (*t).omega_hat * dt * (real(NFIT) / TWO_PI);
    let rc = (*t).rc;
    let rs = (*t).rs;
    let fit_from = (*t).fit_from;
    var m = Mech((*t).x, (*t).v, (*t).x2, (*t).v2);
    var cd = (*t).cd;
    var sd = (*t).sd;
    var u = (*t).u;
    var peak = (*t).peak;
    var nloc = (*t).nloc;
    var kx = vec4<real>((*t).kxc, (*t).kxs, (*t).k2c, (*t).k2s);
    let tangent = sim.lyap != 0u;
    var d = Mech((*t).tx, (*t).tv, (*t).tx2, (*t).tv2);
    var k = 0u;
    while k < steps {
        let step = step0 + k;
        let fit = step >= fit_from;
        if fit && (u + du >= 1.0 || (forced && step == fit_from)) {
            break;
        }
        if lyap_due(sim, step) {
            break;
        }
        let r = step_mech(p, coupled, rk4, dt, m, cd, sd, rc, rs);
        if !mech_ok(r.m, sim.diverge_bound) {
            break;
        }
        if sections && step >= sim.sec_from && section_crosses(sim, cd, sd, r.ph.x, r.ph.y) {
            break;
        }
        if tangent {
            d = step_tangent(p, coupled, rk4, dt, m, d, cd, sd, rc, rs);
        }
        if fit {
            kx = slot_step(kx, coupled, r.ph.x, r.ph.y, r.m);
            u += du;
        }
        m = r.m;
        cd = r.ph.x;
        sd = r.ph.y;
        if step >= sim.measure_step {
            peak = max(peak, abs(m.x));
        }
        nloc += 1u;
        k += 1u;
    }
    (*t).x = m.x;
    (*t).v = m.v;
    (*t).x2 = m.x2;
    (*t).v2 = m.v2;
    (*t).cd = cd;
    (*t).sd = sd;
    (*t).u = u;
    (*t).kxc = kx.x;
    (*t).kxs = kx.y;
    (*t).k2c = kx.z;
    (*t).k2s = kx.w;
    (*t).tx = d.x;
    (*t).tv = d.v;
    (*t).tx2 = d.x2;
    (*t).tv2 = d.v2;
    (*t).peak = peak;
    (*t).nloc = nloc;
    (*t).steps_done += k;
    return k;
}

fn sim_of(sp: SimParams) -> Sim {
    return Sim(sp.model, sp.method, sp.dt, sp.omega_lo, sp.omega_hi, sp.diverge_bound, sp.measure_step, sp.total_steps, sp.sec_k, sp.sec_from, sp.sec_c, sp.sec_s, sp.lyap, sp.lyap_from);
}

// The full step (fit, control, measurement).
@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    let n = sim_params.n_traj;
    if i >= n {
        return;
    }
    traj_index = i;
    traj_stride = n;
    let sim = sim_of(sim_params);
    let p = load_params(i, n);
    var t = load_traj(i, n);
    var k = 0u;
    while k < sim_params.steps {
        k += free_steps(&t, p, sim, sim_params.step0 + k, sim_params.steps - k);
        if k < sim_params.steps {
            advance(&t, p, sim, sim_params.step0 + k);
            k += 1u;
        }
    }
    store_traj(i, n, &t);
}

// Steps before every trajectory's fit_from and before the measurement (forced model): no fit.
@compute @workgroup_size(WORKGROUP_SIZE)
fn main_integrate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    let n = sim_params.n_traj;
    if i >= n {
        return;
    }
    let sim = sim_of(sim_params);
    let p = load_params(i, n);
    var t = load_traj(i, n);
    for (var k = 0u; k < sim_params.steps; k++) {
        advance_integrate(&t, p, sim);
    }
    store_traj(i, n, &t);
}
