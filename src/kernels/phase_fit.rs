//! The sliding one-period trigonometric phase fit, per trajectory. Twin of `shaders/phase_fit.wgsl`.
//!
//! A *basis clock* θ(t) advances at the current estimate Ω̂ (θ = 2π (head + u) / NFIT, with `u`
//! the fraction of a slot elapsed). Each time θ crosses a multiple of 2π/NFIT, x (and the force
//! cosine, and x2) is sampled there by cubic Hermite interpolation inside the step, at its exact
//! fractional time, and written to ring slot `head`, whose basis phase is exactly 2π·head/NFIT.
//! The last NFIT samples therefore span exactly one period of the estimate, however Ω̂ moves,
//! and the fit x(s) ≈ a cos θ(s) + b sin θ(s) over that window is the discrete Fourier sum
//!
//! ```text
//!   a = (2/N) Σ x_k cos(2πk/N),   b = (2/N) Σ x_k sin(2πk/N),   A = √(a² + b²),
//!   φ = θ − atan2(b, a)           (x ≈ A cos φ),
//! ```
//!
//! exact for a pure cosine at Ω̂ and for any periodic signal of period 2π/Ω̂ with harmonics below
//! NFIT − 1 (only the O(dt⁴) interpolation error remains). The sums slide in O(1) per sample and
//! are recomputed from the ring once per period (slot 0), so f32 rounding cannot accumulate.
//! Ω̂ is the advance rate of φ averaged over the last period of samples:
//! Ω̂ = (count·2π/N − ΣΔβ) / ΣΔt, where Δβ = wrap(β_k − β_{k−1}) and Δt are the ring's per-sample
//! increments; it is clamped to [omega_lo, omega_hi]. While the ring is filling, or when the fitted
//! amplitude is zero (x = v = 0: atan2(0, 0)), Δβ = 0 and the phase free-runs at Ω̂.
//! Phases never involve Ω̂·t: θ is a slot index plus a fraction, and every angle is wrapped.
//!
//! Memory per trajectory: `layout::RING_LEN` = 5·NFIT floats, independent of dt and Ω̂.

use super::ensemble::{Sim, Traj};
use super::real::{c, Real};
use super::rhs::TrajParams;
use crate::layout::{MODEL_FORCED, NFIT, NTIME, RING_DB, RING_F, RING_T, RING_X, RING_X2};

pub const TWO_PI: f64 = std::f64::consts::TAU;

/// Cubic Hermite interpolant at fraction s ∈ [0, 1] of a step of length h with end values
/// (y0, dy0), (y1, dy1).
#[inline(always)]
pub fn hermite<F: Real>(s: F, h: F, y0: F, dy0: F, y1: F, dy1: F) -> F {
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = c::<F>(2.0) * s3 - c::<F>(3.0) * s2 + c(1.0);
    let h10 = s3 - c::<F>(2.0) * s2 + s;
    let h01 = c::<F>(3.0) * s2 - c::<F>(2.0) * s3;
    let h11 = s3 - s2;
    h00 * y0 + h10 * h * dy0 + h01 * y1 + h11 * h * dy1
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
    let th = (c::<F>(TWO_PI) / F::from_f64(NFIT as f64)) * F::from_f64(k as f64);
    (th.cos(), th.sin())
}

/// Kahan-compensated `sum += x` (the measurement's long sums stay exact to f32 rounding).
#[inline(always)]
pub fn kahan_add<F: Real>(sum: &mut F, comp: &mut F, x: F) {
    let y = x - *comp;
    let s = *sum + y;
    *comp = (s - *sum) - y;
    *sum = s;
}

/// Index in the sample-time ring of the sample `j` samples before the one at `head`.
#[inline(always)]
pub fn time_slot(head: u32, j: u32) -> u32 {
    (head + NTIME as u32 - j) % NTIME as u32
}

/// Recomputes every sliding sum from the ring (done once per period, at slot 0).
pub fn fit_recompute<F: Real>(t: &mut Traj<F>) {
    let z = c::<F>(0.0);
    let (mut xc, mut xs, mut fc, mut fs, mut yc, mut ys, mut sdb) = (z, z, z, z, z, z, z);
    for k in 0..NFIT as u32 {
        let (bc, bs) = basis::<F>(k);
            xc += t.ring_get(RING_X * NFIT as u32 + k) * bc;
        xs += t.ring_get(RING_X * NFIT as u32 + k) * bs;
        fc += t.ring_get(RING_F * NFIT as u32 + k) * bc;
        fs += t.ring_get(RING_F * NFIT as u32 + k) * bs;
        yc += t.ring_get(RING_X2 * NFIT as u32 + k) * bc;
        ys += t.ring_get(RING_X2 * NFIT as u32 + k) * bs;
        sdb += t.ring_get(RING_DB * NFIT as u32 + k);
    }
    t.sum_xc = xc;
    t.sum_xs = xs;
    t.sum_fc = fc;
    t.sum_fs = fs;
    t.sum_2c = yc;
    t.sum_2s = ys;
    t.sum_db = sdb;
}

/// Pushes one sample into the ring and updates the fit, the controller and the measurement.
///
/// `xs`, `fs`, `x2s`: x, the force cosine and x2 at the sample; `ts`: the sample's local time;
/// `rem`: time from the sample to the end of the current step; `step`: the step's index.
pub fn fit_push<F: Real>(
    t: &mut Traj<F>,
    p: &TrajParams<F>,
    sim: &Sim<F>,
    xs: F,
    fs: F,
    x2s: F,
    ts: F,
    rem: F,
    step: u32,
) {
    let n = NFIT as u32;
    let nt = NTIME as u32;
    t.head = (t.head + 1) % nt;
    let h = t.head;
    let k = h % n;
    let (bc, bs) = basis::<F>(k);
    let dx = xs - t.ring_get(RING_X * NFIT as u32 + k);
    let df = fs - t.ring_get(RING_F * NFIT as u32 + k);
    let dy = x2s - t.ring_get(RING_X2 * NFIT as u32 + k);
    t.sum_xc += dx * bc;
    t.sum_xs += dx * bs;
    t.sum_fc += df * bc;
    t.sum_fs += df * bs;
    t.sum_2c += dy * bc;
    t.sum_2s += dy * bs;
    t.ring_set(RING_X * NFIT as u32 + k, xs);
    t.ring_set(RING_F * NFIT as u32 + k, fs);
    t.ring_set(RING_X2 * NFIT as u32 + k, x2s);
    let dts = ts - t.ring_get(RING_T * NFIT as u32 + time_slot(h, 1));
    t.ring_set(RING_T * NFIT as u32 + h, ts);
    let was_full = t.count >= n;
    t.count = (t.count + 1).min(nt);
    let full = t.count >= n;

    // The fit of x over the window; Δβ = 0 while filling or when there is no defined phase.
    let norm = c::<F>(2.0) / F::from_f64(NFIT as f64);
    let a = norm * t.sum_xc;
    let b = norm * t.sum_xs;
    let amp2 = a * a + b * b;
    let mut db = c::<F>(0.0);
    if full {
        let mut beta = t.beta_prev;
        if amp2 > F::TINY {
            beta = b.atan2(a);
        }
        if was_full {
            db = wrap_pi(beta - t.beta_prev);
        }
        t.beta_prev = beta;
    }
    t.sum_db += db - t.ring_get(RING_DB * NFIT as u32 + k);
    t.ring_set(RING_DB * NFIT as u32 + k, db);
    if k == 0 {
        fit_recompute(t);
    }
    // Re-base the local time every two periods of samples, so it stays small in f32.
    // The origin moves to the start of the current step (a whole number of steps).
    if h == 0 {
        let off = F::from_f64(t.nloc as f64) * sim.dt;
        for j in 0..NTIME as u32 {
            t.ring_set(RING_T * NFIT as u32 + j, t.ring_get(RING_T * NFIT as u32 + j) - off);
        }
        t.nloc = 0;
    }
    if !full {
        return;
    }

    // Ω̂: the fitted phase's advance over the last period of samples, 2π − ΣΔβ, divided by the
    // time between the centroids of the two windows (where a fit's phase is unbiased when Ω̂ is
    // off); until 1.5 periods of sample times exist, by the time between the windows' ends.
    let m = n / 2;
    let tt = |j: u32| t.ring_get(RING_T * NFIT as u32 + time_slot(h, j));
    let half = c::<F>(0.5);
    let tnow = tt(0);
    let tc_now = half * (tt(m - 1) + tt(m));
    let mut span = tnow - tt(n);
    if t.count >= n + m + 1 {
        span = tc_now - half * (tt(n + m - 1) + tt(n + m));
    }
    let slot_phase = c::<F>(TWO_PI) / F::from_f64(NFIT as f64);
    let rate = (c::<F>(TWO_PI) - t.sum_db) / span;
    let ya = norm * t.sum_2c;
    let yb = norm * t.sum_2s;
    t.amp = amp2.sqrt();
    t.amp2 = (ya * ya + yb * yb).sqrt();
    t.lag = wrap_pi(t.beta_prev - t.sum_fs.atan2(t.sum_fc));
    t.rate = rate;

    // Phase control: the force's phase is set to the fit's phase of x at the window centroid,
    // carried to the end of the step at the new Ω̂, plus φ0; it free-runs until the next sample.
    if sim.model != MODEL_FORCED {
        let w = rate.clamp(sim.omega_lo, sim.omega_hi);
        t.omega_hat = w;
        let theta_c = slot_phase * F::from_f64(k as f64) - c::<F>(std::f64::consts::PI) + half * slot_phase;
        let psi = wrap_pi(theta_c - t.beta_prev + p.phi0 + w * (tnow - tc_now + rem));
        t.cd = psi.cos();
        t.sd = psi.sin();
        let hw = w * sim.dt * half;
        t.rc = hw.cos();
        t.rs = hw.sin();
    }

    // Measurement over the last t-measure, split in two halves for the settling verdict.
    if step >= sim.measure_step {
        t.nmeas += 1;
        kahan_add(&mut t.phase_acc, &mut t.phase_c, slot_phase - db);
        kahan_add(&mut t.time_acc, &mut t.time_c, dts);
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
