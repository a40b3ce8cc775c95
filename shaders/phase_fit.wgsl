// phase_fit.wgsl, Rust twin: src/kernels/phase_fit.rs
// the sliding one-period trigonometric phase fit (sample clock, ring, sliding
// Fourier sums, averaged rate, phase control, measurement).
// (the method is documented there).

fn hermite(s: f32, h: f32, y0: f32, dy0: f32, y1: f32, dy1: f32) -> f32 {
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = 3.0 * s2 - 2.0 * s3;
    let h11 = s3 - s2;
    return h00 * y0 + h10 * h * dy0 + h01 * y1 + h11 * h * dy1;
}

fn wrap_pi(a: f32) -> f32 {
    let tp = TWO_PI;
    return a + tp * floor(0.5 - a / tp);
}

fn basis(k: u32) -> vec2<f32> {
    let th = (TWO_PI / f32(NFIT)) * f32(k);
    return vec2<f32>(cos(th), sin(th));
}

// Kahan-compensated sum + x; returns (sum, compensation).
fn kahan_add(sum: f32, comp: f32, x: f32) -> vec2<f32> {
    let y = x - comp;
    let s = sum + y;
    return vec2<f32>(s, (s - sum) - y);
}

fn time_slot(head: u32, j: u32) -> u32 {
    return (head + NTIME - j) % NTIME;
}

fn fit_recompute(t: ptr<function, Traj>) {
    var xc = 0.0;
    var xs = 0.0;
    var fc = 0.0;
    var fs = 0.0;
    var yc = 0.0;
    var ys = 0.0;
    var sdb = 0.0;
    for (var k = 0u; k < NFIT; k++) {
        let b = basis(k);
        xc += ring_get(RING_X * NFIT + k) * b.x;
        xs += ring_get(RING_X * NFIT + k) * b.y;
        fc += ring_get(RING_F * NFIT + k) * b.x;
        fs += ring_get(RING_F * NFIT + k) * b.y;
        yc += ring_get(RING_X2 * NFIT + k) * b.x;
        ys += ring_get(RING_X2 * NFIT + k) * b.y;
        sdb += ring_get(RING_DB * NFIT + k);
    }
    (*t).sum_xc = xc;
    (*t).sum_xs = xs;
    (*t).sum_fc = fc;
    (*t).sum_fs = fs;
    (*t).sum_2c = yc;
    (*t).sum_2s = ys;
    (*t).sum_db = sdb;
}

fn fit_push(t: ptr<function, Traj>, p: TrajParams, sim: Sim, xs: f32, fs: f32, x2s: f32, ts: f32, rem: f32, step: u32) {
    let n = NFIT;
    let nt = NTIME;
    (*t).head = ((*t).head + 1u) % nt;
    let h = (*t).head;
    let k = h % n;
    let b = basis(k);
    let dx = xs - ring_get(RING_X * NFIT + k);
    let df = fs - ring_get(RING_F * NFIT + k);
    let dy = x2s - ring_get(RING_X2 * NFIT + k);
    (*t).sum_xc += dx * b.x;
    (*t).sum_xs += dx * b.y;
    (*t).sum_fc += df * b.x;
    (*t).sum_fs += df * b.y;
    (*t).sum_2c += dy * b.x;
    (*t).sum_2s += dy * b.y;
    ring_set(RING_X * NFIT + k, xs);
    ring_set(RING_F * NFIT + k, fs);
    ring_set(RING_X2 * NFIT + k, x2s);
    let dts = ts - ring_get(RING_T * NFIT + time_slot(h, 1u));
    ring_set(RING_T * NFIT + h, ts);
    let was_full = (*t).count >= n;
    (*t).count = min((*t).count + 1u, nt);
    let full = (*t).count >= n;

    let norm = 2.0 / f32(NFIT);
    let a = norm * (*t).sum_xc;
    let bb = norm * (*t).sum_xs;
    let amp2 = a * a + bb * bb;
    var db = 0.0;
    if full {
        var beta = (*t).beta_prev;
        if amp2 > TINY {
            beta = atan2(bb, a);
        }
        if was_full {
            db = wrap_pi(beta - (*t).beta_prev);
        }
        (*t).beta_prev = beta;
    }
    (*t).sum_db += db - ring_get(RING_DB * NFIT + k);
    ring_set(RING_DB * NFIT + k, db);
    if k == 0u {
        fit_recompute(t);
    }
    if h == 0u {
        let off = f32((*t).nloc) * sim.dt;
        for (var j = 0u; j < NTIME; j++) {
            ring_set(RING_T * NFIT + j, ring_get(RING_T * NFIT + j) - off);
        }
        (*t).nloc = 0u;
    }
    if !full {
        return;
    }

    let m = n / 2u;
    let half = 0.5;
    let tnow = ring_get(RING_T * NFIT + time_slot(h, 0u));
    let tc_now = half * (ring_get(RING_T * NFIT + time_slot(h, m - 1u)) + ring_get(RING_T * NFIT + time_slot(h, m)));
    var span = tnow - ring_get(RING_T * NFIT + time_slot(h, n));
    if (*t).count >= n + m + 1u {
        span = tc_now - half * (ring_get(RING_T * NFIT + time_slot(h, n + m - 1u)) + ring_get(RING_T * NFIT + time_slot(h, n + m)));
    }
    let slot_phase = TWO_PI / f32(NFIT);
    let rate = (TWO_PI - (*t).sum_db) / span;
    let ya = norm * (*t).sum_2c;
    let yb = norm * (*t).sum_2s;
    (*t).amp = sqrt(amp2);
    (*t).amp2 = sqrt(ya * ya + yb * yb);
    (*t).lag = wrap_pi((*t).beta_prev - atan2((*t).sum_fs, (*t).sum_fc));
    (*t).rate = rate;

    if sim.model != MODEL_FORCED {
        let w = clamp(rate, sim.omega_lo, sim.omega_hi);
        (*t).omega_hat = w;
        let theta_c = slot_phase * f32(k) - PI + half * slot_phase;
        let psi = wrap_pi(theta_c - (*t).beta_prev + p.phi0 + w * (tnow - tc_now + rem));
        (*t).cd = cos(psi);
        (*t).sd = sin(psi);
        let hw = w * sim.dt * half;
        (*t).rc = cos(hw);
        (*t).rs = sin(hw);
    }

    if step >= sim.measure_step {
        (*t).nmeas += 1u;
        let pa = kahan_add((*t).phase_acc, (*t).phase_c, slot_phase - db);
        (*t).phase_acc = pa.x;
        (*t).phase_c = pa.y;
        let ta = kahan_add((*t).time_acc, (*t).time_c, dts);
        (*t).time_acc = ta.x;
        (*t).time_c = ta.y;
        let mid = sim.measure_step + (sim.total_steps - sim.measure_step) / 2u;
        if step < mid {
            (*t).rmin1 = min((*t).rmin1, rate);
            (*t).rmax1 = max((*t).rmax1, rate);
            (*t).amin1 = min((*t).amin1, (*t).amp);
            (*t).amax1 = max((*t).amax1, (*t).amp);
        } else {
            (*t).rmin2 = min((*t).rmin2, rate);
            (*t).rmax2 = max((*t).rmax2, rate);
            (*t).amin2 = min((*t).amin2, (*t).amp);
            (*t).amax2 = max((*t).amax2, (*t).amp);
        }
    }
}
