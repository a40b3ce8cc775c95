// stepper.wgsl, Rust twin: src/kernels/stepper.rs
// one RK4 or RK2 (midpoint) step with the rotating force phasor.
// (tableaux there). Products that meet a sum are fused as in the twin.

struct Mech {
    x: real,
    v: real,
    x2: real,
    v2: real,
}

fn rotate(cd: real, sd: real, rc: real, rs: real) -> vec2<real> {
    return vec2<real>(fma(cd, rc, -(sd * rs)), fma(sd, rc, cd * rs));
}

fn advance_phasor(cd: real, sd: real, rc: real, rs: real) -> vec2<real> {
    let h = rotate(cd, sd, rc, rs);
    let o = rotate(h.x, h.y, rc, rs);
    let g = fma(fma(o.x, o.x, o.y * o.y), -0.5, 1.5);
    return vec2<real>(o.x * g, o.y * g);
}

fn deriv(p: TrajParams, coupled: bool, m: Mech, dc: real) -> Mech {
    let a1 = accel1(p, m.x, m.v, m.x2, dc);
    var a2: real = 0.0;
    if coupled {
        a2 = accel2(p, m.x, m.x2, m.v2);
    }
    return Mech(m.v, a1, m.v2, a2);
}

fn axpy(coupled: bool, m: Mech, h: real, k: Mech) -> Mech {
    var x2 = m.x2;
    var v2 = m.v2;
    if coupled {
        x2 = fma(h, k.x2, m.x2);
        v2 = fma(h, k.v2, m.v2);
    }
    return Mech(fma(h, k.x, m.x), fma(h, k.v, m.v), x2, v2);
}

fn rk4_combine(coupled: bool, m: Mech, w: real, k1: Mech, k2: Mech, k3: Mech, k4: Mech) -> Mech {
    let two: real = 2.0;
    var x2 = m.x2;
    var v2 = m.v2;
    if coupled {
        x2 = fma(w, fma(two, k2.x2 + k3.x2, k1.x2) + k4.x2, m.x2);
        v2 = fma(w, fma(two, k2.v2 + k3.v2, k1.v2) + k4.v2, m.v2);
    }
    return Mech(
        fma(w, fma(two, k2.x + k3.x, k1.x) + k4.x, m.x),
        fma(w, fma(two, k2.v + k3.v, k1.v) + k4.v, m.v),
        x2,
        v2,
    );
}

fn rk4_step(p: TrajParams, coupled: bool, dt: real, m: Mech, c0: real, ch: real, c1: real) -> Mech {
    let half = dt * 0.5;
    let k1 = deriv(p, coupled, m, c0);
    let k2 = deriv(p, coupled, axpy(coupled, m, half, k1), ch);
    let k3 = deriv(p, coupled, axpy(coupled, m, half, k2), ch);
    let k4 = deriv(p, coupled, axpy(coupled, m, dt, k3), c1);
    return rk4_combine(coupled, m, dt * (1.0 / 6.0), k1, k2, k3, k4);
}

fn rk2_step(p: TrajParams, coupled: bool, dt: real, m: Mech, c0: real, ch: real) -> Mech {
    let half = dt * 0.5;
    let k1 = deriv(p, coupled, m, c0);
    let k2 = deriv(p, coupled, axpy(coupled, m, half, k1), ch);
    return axpy(coupled, m, dt, k2);
}

struct MechStep {
    m: Mech,
    ph: vec2<real>,
}

fn step_mech(p: TrajParams, coupled: bool, rk4: bool, dt: real, m0: Mech, cd0: real, sd0: real, rc: real, rs: real) -> MechStep {
    let h = rotate(cd0, sd0, rc, rs);
    var m1: Mech;
    if rk4 {
        let o = rotate(h.x, h.y, rc, rs);
        m1 = rk4_step(p, coupled, dt, m0, cd0, h.x, o.x);
    } else {
        m1 = rk2_step(p, coupled, dt, m0, cd0, h.x);
    }
    let ph = advance_phasor(cd0, sd0, rc, rs);
    return MechStep(m1, ph);
}

fn tangent_deriv(p: TrajParams, coupled: bool, m: Mech, d: Mech) -> Mech {
    let a1 = daccel1(p, m.x, d.x, d.v, d.x2);
    var a2: real = 0.0;
    if coupled {
        a2 = daccel2(p, d.x, d.x2, d.v2);
    }
    return Mech(d.v, a1, d.v2, a2);
}

// The tangent carried through step_mech's step (the derivative of the RK map; see the twin).
fn step_tangent(p: TrajParams, coupled: bool, rk4: bool, dt: real, m0: Mech, d0: Mech, cd0: real, sd0: real, rc: real, rs: real) -> Mech {
    let half = dt * 0.5;
    let h = rotate(cd0, sd0, rc, rs);
    let k1 = deriv(p, coupled, m0, cd0);
    let t1 = tangent_deriv(p, coupled, m0, d0);
    let ma = axpy(coupled, m0, half, k1);
    let da = axpy(coupled, d0, half, t1);
    let t2 = tangent_deriv(p, coupled, ma, da);
    if !rk4 {
        return axpy(coupled, d0, dt, t2);
    }
    let k2 = deriv(p, coupled, ma, h.x);
    let mb = axpy(coupled, m0, half, k2);
    let db = axpy(coupled, d0, half, t2);
    let t3 = tangent_deriv(p, coupled, mb, db);
    let k3 = deriv(p, coupled, mb, h.x);
    let mc = axpy(coupled, m0, dt, k3);
    let dc = axpy(coupled, d0, dt, t3);
    let t4 = tangent_deriv(p, coupled, mc, dc);
    return rk4_combine(coupled, d0, dt * (1.0 / 6.0), t1, t2, t3, t4);
}
