//! The sliding one-period trigonometric phase fit, per trajectory. Twin of
//! `shaders/phase_fit.wgsl`.
//!
//! A *basis clock* θ(t) advances at the current estimate Ω̂ (θ = 2π (head + u) / NFIT, with `u` the
//! fraction of a slot elapsed). The basis period is cut into NFIT slots of 2π/NFIT. Over the kernel
//! integrates x e^{iθ} dθ over every step: the whole steps between two boundaries by the
//! end-corrected trapezoidal rule against the force phasor, which advances at the same rate
//! (`SlotAcc`: one complex multiply-add per step, no rotation or cos); a step in which θ crosses a
//! slot boundary is split there, at its exact fractional time, and its pieces are integrated by
//! Simpson's rule on the step's cubic Hermite interpolant against the basis phasor itself. When
//! slot k closes, its integrals ∫ x cos θ dθ, ∫ x sin θ dθ go to ring slot k, and the force cosine
//! (and the time) sampled at the boundary, whose basis phase is exactly 2πk/NFIT, go beside them.
//! The last NFIT slots therefore span exactly one period of the estimate, however Ω̂ moves, and the
//! fit x(s) ≈ a cos θ(s) + b sin θ(s) over that window is the Fourier integral
//!
//! ```text
//!   a = (1/π) ∫ x cos θ dθ,   b = (1/π) ∫ x sin θ dθ   (one period of θ),   A = √(a² + b²),
//!   φ = θ − β,  β = atan2(b, a)   (x ≈ A cos φ),
//! ```
//!
//! exact for a pure cosine at Ω̂ and for any periodic signal of period 2π/Ω̂, every harmonic
//! included, up to the O(dt⁴) error of the quadrature. (One sample per slot instead would let
//! harmonics NFIT ± 1, 2·NFIT ± 1, … alias onto the fundamental.) The force is sampled at the
//! boundaries: it is a harmonic of θ wherever the phase is defined, which NFIT samples integrate
//! exactly. The sums slide in O(1) per slot; a fresh accumulation of the same sums over each
//! period replaces them when slot 0 comes round, so f32 rounding cannot accumulate, and no step
//! ever loops over the ring.
//!
//! Ω̂ is the fitted phase's advance over the last period of slots, 2π − ΣΔβ (Δβ = wrap(β_k −
//! β_{k−1})), divided by the time between the centroids of the last window and of the window one
//! period earlier: a fit's phase is unbiased at its window's centroid even while Ω̂ is off, so the
//! estimate locks in about 1.5 periods instead of ringing (until 1.5 periods of boundary times
//! exist, the windows' ends are used). Ω̂ is clamped to [omega_lo, omega_hi]. While the ring is
//! filling, or when the fitted amplitude is zero (x = v = 0: atan2(0, 0)), Δβ = 0 and the phase
//! free-runs at Ω̂. Phase control: at each slot boundary the force's phase is set to φ at the
//! window centroid, carried forward at the new Ω̂, plus φ0.
//!
//! f32 safety: phases are a slot index plus a fraction and are wrapped; never Ω̂·t. Boundary times
//! are `(nloc + s)·dt` in a local frame whose origin is the fit's first step and moves to the
//! current step every 2·NFIT slots; entries of the time ring written before the move are read back
//! minus `prev_off` (the move's length), so no loop re-bases them. The force phasor the free steps
//! integrate against is re-normalised every step, and g is set afresh at every boundary.
//!
//! Memory per trajectory: `layout::RING_LEN` = 8·NFIT floats, independent of dt and Ω̂.

use super::ensemble::{Sim, Traj};
use super::real::{c, Num, Real};
use super::rhs::TrajParams;
use super::stepper::{rotate, Mech};
use crate::layout::{
    MODEL_FORCED, NFIT, NTIME, RING_DB, RING_F, RING_T, RING_X2C, RING_X2S, RING_XC, RING_XS,
};

pub const TWO_PI: f64 = std::f64::consts::TAU;

/// cos(2πk/NFIT) and sin(2πk/NFIT), k = 0…15 (the WGSL gets the same literals from `shaders.rs`).
/// The literals are the computed f64 values bit for bit (some equal 1/√2, hence the allow).
#[allow(clippy::approx_constant)]
pub const BASIS_COS: [f64; NFIT] = [
    1.0,
    0.9238795325112867,
    0.7071067811865476,
    0.38268343236508984,
    6.123233995736766e-17,
    -0.3826834323650897,
    -0.7071067811865475,
    -0.9238795325112867,
    -1.0,
    -0.9238795325112868,
    -0.7071067811865477,
    -0.38268343236509034,
    -1.8369701987210297e-16,
    0.38268343236509,
    0.7071067811865474,
    0.9238795325112865,
];
#[allow(clippy::approx_constant)]
pub const BASIS_SIN: [f64; NFIT] = [
    0.0,
    0.3826834323650898,
    0.7071067811865475,
    0.9238795325112867,
    1.0,
    0.9238795325112867,
    0.7071067811865476,
    0.3826834323650899,
    1.2246467991473532e-16,
    -0.38268343236508967,
    -0.7071067811865475,
    -0.9238795325112865,
    -1.0,
    -0.9238795325112866,
    -0.7071067811865477,
    -0.3826834323650904,
];

/// The largest |angle| for which [`sincos_small`] holds: π/16 (the series' bound below), which
/// is half a slot's basis angle π/NFIT.
pub const SMALL_ANGLE: f64 = std::f64::consts::PI / 16.0;
const _: () = assert!(
    NFIT == 16,
    "a piece's half angle π/NFIT must stay within SMALL_ANGLE"
);
/// Taylor coefficients of cos a in powers a⁰, a², …, a¹⁰ and of sin a in a¹, a³, …, a¹¹ (the
/// WGSL gets the same literals from `shaders.rs`).
pub const SMALL_COS: [f64; 6] = [
    1.0,
    -0.5,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40320.0,
    -1.0 / 3628800.0,
];
pub const SMALL_SIN: [f64; 6] = [
    1.0,
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362880.0,
    -1.0 / 39916800.0,
];

/// (cos a, sin a) for |a| ≤ [`SMALL_ANGLE`] by their Taylor series (the first terms left out,
/// a¹²/12! and a¹³/13!, are at most 6.9·10⁻¹⁸ and 1.1·10⁻¹⁹ there, under half an f64 ulp), in
/// fused Horner steps: arithmetic alone, no range reduction, no branch. Against glibc's cos and
/// sin (a unit test) within 0.52 ulp in f32 and 1 ulp in f64. A slot's pieces never turn the
/// basis by more than twice this, so their half-rotations always lie in range.
#[inline(always)]
pub fn sincos_small<F: Num>(a: F) -> (F, F) {
    let a2 = a * a;
    let k = |v: f64| F::cst(v);
    let (cc, sc) = (SMALL_COS, SMALL_SIN);
    let cs = a2
        .fma(k(cc[5]), k(cc[4]))
        .fma(a2, k(cc[3]))
        .fma(a2, k(cc[2]))
        .fma(a2, k(cc[1]))
        .fma(a2, k(cc[0]));
    let sn = a2
        .fma(k(sc[5]), k(sc[4]))
        .fma(a2, k(sc[3]))
        .fma(a2, k(sc[2]))
        .fma(a2, k(sc[1]))
        .fma(a2 * a, a);
    (cs, sn)
}

/// Cubic Hermite interpolant at fraction s ∈ [0, 1] of a step of length h with end values
/// (y0, dy0), (y1, dy1).
#[inline(always)]
pub fn hermite<F: Num>(s: F, h: F, y0: F, dy0: F, y1: F, dy1: F) -> F {
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = c::<F>(2.0) * s3 - c::<F>(3.0) * s2 + c(1.0);
    let h10 = s3 - c::<F>(2.0) * s2 + s;
    let h01 = c::<F>(3.0) * s2 - c::<F>(2.0) * s3;
    let h11 = s3 - s2;
    h00 * y0 + h10 * h * dy0 + h01 * y1 + h11 * h * dy1
}

/// Simpson's rule for one piece of a slot: adds q·(ya·ba + 4·ym·bm + yb·bb) to the integral
/// `(jc, js)` of y e^{iθ} dθ, where y is `ya`, `ym`, `yb` and the phasor e^{iθ} is `ba`, `bm`,
/// `bb` at the piece's start, middle and end, and q = (θ_end − θ_start)/6.
#[inline(always)]
pub fn simpson_add<F: Num>(
    jc: F,
    js: F,
    q: F,
    ya: F,
    ym: F,
    yb: F,
    ba: (F, F),
    bm: (F, F),
    bb: (F, F),
) -> (F, F) {
    let four = c::<F>(4.0);
    (
        jc + q * (ya * ba.0 + four * ym * bm.0 + yb * bb.0),
        js + q * (ya * ba.1 + four * ym * bm.1 + yb * bb.1),
    )
}

/// The open slot's running integrals (fields of `Traj`, and of the CPU's lanes). Within a slot
/// the force's phase ψ and the basis phase θ' (measured from the slot's start) advance at the
/// same rate, so the integrals are kept against the force phasor, which every step computes
/// anyway: ∫ x e^{iψ} dθ = g·∫ x e^{iθ'} dθ with the slot's constant g = e^{i(ψ − θ')}. Over
/// the whole steps between two slot boundaries θ advances by the same h = Ω̂·dt per step, and the
/// integral of f = x e^{iψ} is the end-corrected trapezoidal rule (Euler–Maclaurin, O(h⁴)):
///
/// ```text
///   ∫ f dθ = h·(f_a/2 + f_1 + … + f_{n−1} + f_b/2) + (h²/12)(f'_a − f'_b) = h·(K − E_b),
///   K = E_a + f_1 + … + f_n,   E = f/2 + (h/12)·f',   f' = df/dθ = (v/Ω̂ + i x) e^{iψ},
/// ```
///
/// so a step only adds f at its end to K (`slot_step`); the ends are added and taken off where
/// a run of whole steps starts and stops (`run_end`).
#[derive(Clone, Copy, Debug)]
pub struct SlotAcc<F> {
    /// g = e^{i(ψ − θ')}, set where the slot (or the fit) starts.
    pub gc: F,
    pub gs: F,
    /// K for x and for x2 (the part of the slot before the run, divided by h, included).
    pub kxc: F,
    pub kxs: F,
    pub k2c: F,
    pub k2s: F,
}

/// The fit's work on a whole step that crosses no slot boundary: f = x e^{iψ} at the step's end
/// (state `m1`, force phasor `(cd1, sd1)`) added to K (fused). x2 only if `coupled`.
#[inline(always)]
pub fn slot_step<F: Num>(a: SlotAcc<F>, coupled: bool, cd1: F, sd1: F, m1: Mech<F>) -> SlotAcc<F> {
    let (mut k2c, mut k2s) = (a.k2c, a.k2s);
    if coupled {
        k2c = m1.x2.fma(cd1, k2c);
        k2s = m1.x2.fma(sd1, k2s);
    }
    SlotAcc {
        gc: a.gc,
        gs: a.gs,
        kxc: m1.x.fma(cd1, a.kxc),
        kxs: m1.x.fma(sd1, a.kxs),
        k2c,
        k2s,
    }
}

/// E = f/2 + (h/12)·f' for f = y e^{iψ} at a run's end (y, its rate dy, the force phasor
/// `(cd, sd)`, basis rate `w`, h = w·dt): added to K where a run starts, taken off where it ends.
#[inline(always)]
pub fn run_end<F: Num>(y: F, dy: F, cd: F, sd: F, w: F, h: F) -> (F, F) {
    let half = c::<F>(0.5);
    let k = h / c::<F>(12.0);
    let yw = dy / w;
    (
        half * y * cd + k * (yw * cd - y * sd),
        half * y * sd + k * (yw * sd + y * cd),
    )
}

/// Wraps an angle to (−π, π].
#[inline(always)]
pub fn wrap_pi<F: Real>(a: F) -> F {
    let tp = c::<F>(TWO_PI);
    a + tp * (c::<F>(0.5) - a / tp).floor()
}

/// Basis (cos, sin) of ring slot `k`: the basis phase there is exactly 2πk/N.
#[inline(always)]
pub fn basis<F: Real>(k: u32) -> (F, F) {
    (
        F::from_f64(BASIS_COS[k as usize]),
        F::from_f64(BASIS_SIN[k as usize]),
    )
}

/// 1, from a run-time value (the run has steps), so that a compiler cannot see it is 1: the
/// GPU drivers' compilers may reassociate float arithmetic, which turns a Kahan compensation
/// (s − sum) − y into 0 (lavapipe did: a bias of 5e-6 in the f32 kernel's Ω on the Fig. 2 set).
#[inline(always)]
pub fn opaque_one<F: Real>(sim: &Sim<F>) -> F {
    F::from_f64(if sim.total_steps > 0 { 1.0 } else { 0.0 })
}

/// Kahan-compensated `sum += x` (the measurement's long sums stay exact to f32 rounding); `one`
/// is [`opaque_one`], which keeps the compensation from being simplified away on the GPU.
#[inline(always)]
pub fn kahan_add<F: Real>(sum: &mut F, comp: &mut F, x: F, one: F) {
    let y = x - *comp;
    let s = *sum + y;
    *comp = ((s * one) - *sum) - y;
    *sum = s;
}

/// Index in the sample-time ring of the sample `j` samples before the one at `head`.
#[inline(always)]
pub fn time_slot(head: u32, j: u32) -> u32 {
    (head + NTIME as u32 - j) % NTIME as u32
}

/// Local time of the sample `j` samples before the newest: entries at slots above `head` were
/// written before the origin last moved, and are shifted by `prev_off`.
#[inline(always)]
pub fn sample_time<F: Real>(t: &Traj<F>, j: u32) -> F {
    let k = time_slot(t.head, j);
    let mut v = t.ring_get(RING_T * NFIT as u32 + k);
    if k > t.head {
        v -= t.prev_off;
    }
    v
}

/// Closes a slot: pushes its integrals and boundary samples into the ring and updates the fit,
/// the controller and the measurement.
///
/// `(jxc, jxs)`, `(j2c, j2s)`: the slot's integrals of x e^{iθ'} dθ and x2 e^{iθ'} dθ, with θ'
/// the basis phase measured from the slot's start; `fs`: the force cosine at the boundary;
/// `ts`: the boundary's local time; `rem`: time from it to the end of the current step; `step`:
/// the step's index.
pub fn fit_push<F: Real>(
    t: &mut Traj<F>,
    p: &TrajParams<F>,
    sim: &Sim<F>,
    jxc: F,
    jxs: F,
    fs: F,
    j2c: F,
    j2s: F,
    ts: F,
    rem: F,
    step: u32,
) {
    let n = NFIT as u32;
    let nt = NTIME as u32;
    t.head = (t.head + 1) % nt;
    let h = t.head;
    let k = h % n;
    // Every 2·NFIT boundaries the local origin moves to the start of the current step.
    let mut tsl = ts;
    if h == 0 {
        let off = F::from_f64(t.nloc as f64) * sim.dt;
        t.prev_off = off;
        t.nloc = 0;
        tsl = ts - off;
    }
    let dts = tsl - sample_time(t, 1);
    t.ring_set(RING_T * NFIT as u32 + h, tsl);

    // The slot that closes at boundary k starts at basis phase 2π(k − 1)/N.
    let (sc, ss) = basis::<F>((k + n - 1) % n);
    let (xc, xs) = rotate(jxc, jxs, sc, ss);
    let (yc, ys) = rotate(j2c, j2s, sc, ss);
    let (bc, bs) = basis::<F>(k);
    let dxc = xc - t.ring_get(RING_XC * NFIT as u32 + k);
    let dxs = xs - t.ring_get(RING_XS * NFIT as u32 + k);
    let df = fs - t.ring_get(RING_F * NFIT as u32 + k);
    let dyc = yc - t.ring_get(RING_X2C * NFIT as u32 + k);
    let dys = ys - t.ring_get(RING_X2S * NFIT as u32 + k);
    t.sum_xc += dxc;
    t.sum_xs += dxs;
    t.sum_fc += df * bc;
    t.sum_fs += df * bs;
    t.sum_2c += dyc;
    t.sum_2s += dys;
    t.acc_xc += xc;
    t.acc_xs += xs;
    t.acc_fc += fs * bc;
    t.acc_fs += fs * bs;
    t.acc_2c += yc;
    t.acc_2s += ys;
    t.ring_set(RING_XC * NFIT as u32 + k, xc);
    t.ring_set(RING_XS * NFIT as u32 + k, xs);
    t.ring_set(RING_F * NFIT as u32 + k, fs);
    t.ring_set(RING_X2C * NFIT as u32 + k, yc);
    t.ring_set(RING_X2S * NFIT as u32 + k, ys);
    let was_full = t.count >= n;
    t.count = (t.count + 1).min(nt);
    let full = t.count >= n;

    // The fit of x over the window; Δβ = 0 while filling or when there is no defined phase.
    let norm = F::from_f64(std::f64::consts::FRAC_1_PI);
    let a = norm * t.sum_xc;
    let b = norm * t.sum_xs;
    let amp2 = a * a + b * b;
    let mut db = c::<F>(0.0);
    if full {
        let mut beta = t.beta_prev;
        if amp2 > F::TINY {
            beta = b.katan2(a);
        }
        if was_full {
            db = wrap_pi(beta - t.beta_prev);
        }
        t.beta_prev = beta;
    }
    t.sum_db += db - t.ring_get(RING_DB * NFIT as u32 + k);
    t.acc_db += db;
    t.ring_set(RING_DB * NFIT as u32 + k, db);
    // Slot 0 closes a period of fresh sums: they replace the sliding ones.
    if k == 0 {
        t.sum_xc = t.acc_xc;
        t.sum_xs = t.acc_xs;
        t.sum_fc = t.acc_fc;
        t.sum_fs = t.acc_fs;
        t.sum_2c = t.acc_2c;
        t.sum_2s = t.acc_2s;
        t.sum_db = t.acc_db;
        let z = c::<F>(0.0);
        t.acc_xc = z;
        t.acc_xs = z;
        t.acc_fc = z;
        t.acc_fs = z;
        t.acc_2c = z;
        t.acc_2s = z;
        t.acc_db = z;
    }
    if !full {
        return;
    }

    let m = n / 2;
    let half = c::<F>(0.5);
    let tnow = tsl;
    // The window's centroid is the boundary m = N/2 slots back.
    let tc_now = sample_time(t, m);
    let mut span = tnow - sample_time(t, n);
    if t.count > n + m {
        span = tc_now - sample_time(t, n + m);
    }
    let slot_phase = c::<F>(TWO_PI) / F::from_f64(NFIT as f64);
    let rate = (c::<F>(TWO_PI) - t.sum_db) / span;
    t.amp = amp2.sqrt();
    t.rate = rate;

    if sim.model != MODEL_FORCED {
        let w = rate.clamp(sim.omega_lo, sim.omega_hi);
        t.omega_hat = w;
        let theta_c = slot_phase * F::from_f64(k as f64) - c::<F>(std::f64::consts::PI);
        let psi = wrap_pi(theta_c - t.beta_prev + p.phi0 + w * (tnow - tc_now + rem));
        t.cd = psi.kcos();
        t.sd = psi.ksin();
        // The half-step rotation at Ω̂: by the series wherever it is in range (dt·Ω̂ ≤ π/8).
        let hw = w * sim.dt * half;
        (t.rc, t.rs) = if hw.abs() <= F::from_f64(SMALL_ANGLE) {
            sincos_small(hw)
        } else {
            (hw.kcos(), hw.ksin())
        };
    }

    // Measurement over the last t-measure, split in two halves for the settling verdict.
    if step >= sim.measure_step {
        t.nmeas += 1;
        let one = opaque_one(sim);
        kahan_add(&mut t.phase_acc, &mut t.phase_c, slot_phase - db, one);
        kahan_add(&mut t.time_acc, &mut t.time_c, dts, one);
        // The sums at slot 0 (whole periods of samples between them, so the fit's error
        // pattern over a period cancels): at the window's first slot 0, its last in the first
        // and in the second third, and its last. The thirds' mean frequencies measure a drift
        // far below the one-period rates' noise.
        if k == 0 {
            if t.time_at0 == c::<F>(0.0) {
                (t.phase_at0, t.time_at0) = (t.phase_acc, t.time_acc);
            }
            let third = (sim.total_steps - sim.measure_step) / 3;
            if step < sim.measure_step + third {
                (t.phase_at1, t.time_at1) = (t.phase_acc, t.time_acc);
            }
            if step < sim.measure_step + 2 * third {
                (t.phase_at2, t.time_at2) = (t.phase_acc, t.time_acc);
            }
            (t.phase_at3, t.time_at3) = (t.phase_acc, t.time_acc);
        }
        let mid = sim.measure_step + (sim.total_steps - sim.measure_step) / 2;
        if step < mid {
            t.rmin1 = t.rmin1.min(rate);
            t.rmax1 = t.rmax1.max(rate);
            t.amin1 = t.amin1.min(t.amp);
            t.amax1 = t.amax1.max(t.amp);
        } else {
            t.rmin2 = t.rmin2.min(rate);
            t.rmax2 = t.rmax2.max(rate);
            t.amin2 = t.amin2.min(t.amp);
            t.amax2 = t.amax2.max(t.amp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{sincos_small, SMALL_ANGLE};

    /// |got − want| in ulps of f32 (or f64) at `want`: the smaller of the spacings either side
    /// of the float nearest `want` (so a value just below a power of two is not let off by 2×).
    fn ulps32(got: f32, want: f64) -> f64 {
        let w = (want as f32).abs();
        let ulp = (w.next_up() - w).min(w - w.next_down());
        (got as f64 - want).abs() / ulp as f64
    }

    fn ulps64(got: f64, want: f64) -> f64 {
        let w = want.abs();
        (got - want).abs() / (w.next_up() - w).min(w - w.next_down())
    }

    /// The series against libm's cos and sin over the whole range, both signs, its ends and
    /// the small angles where sin a ≈ a, in f32 (against the f64 values) and in f64; and out
    /// of range it is visibly wrong, so the range is a real limit.
    #[test]
    fn sincos_small_is_within_one_ulp_on_its_range() {
        let n = 200_000;
        let mut worst = (0.0f64, 0.0f64);
        for i in 0..=n {
            for a in [
                SMALL_ANGLE * i as f64 / n as f64,
                -SMALL_ANGLE * i as f64 / n as f64,
                1e-6 * i as f64 / n as f64,
            ] {
                let (c64, s64) = sincos_small(a);
                worst.1 = worst.1.max(ulps64(c64, a.cos())).max(ulps64(s64, a.sin()));
                let a32 = a as f32;
                let (c32, s32) = sincos_small(a32);
                let e = a32 as f64;
                worst.0 = worst.0.max(ulps32(c32, e.cos())).max(ulps32(s32, e.sin()));
            }
        }
        // f32 against the f64 values; f64 against libm's own, itself within an ulp (glibc: 1
        // measured), so 2 allowed there.
        assert!(
            worst.0 <= 1.0 && worst.1 <= 2.0,
            "worst ulps f32, f64: {worst:?}"
        );
        let far = 3.0 * SMALL_ANGLE;
        let (c, s) = sincos_small(far);
        assert!(ulps64(c, far.cos()) > 100.0 || ulps64(s, far.sin()) > 100.0);
    }
}
