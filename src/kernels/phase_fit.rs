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
use crate::layout::{
    MODEL_FORCED, NFIT, RING_DB, RING_DT, RING_F, RING_X, RING_X2,
};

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

/// Recomputes every sliding sum from the ring (done once per period, at slot 0).
pub fn fit_recompute<F: Real>(t: &mut Traj<F>) {
    let z = c::<F>(0.0);
    let (mut xc, mut xs, mut fc, mut fs, mut yc, mut ys, mut sdt, mut sdb) = (z, z, z, z, z, z, z, z);
    for k in 0..NFIT as u32 {
        let (bc, bs) = basis::<F>(k);
        let i = k as usize;
        xc += t.ring[RING_X * NFIT + i] * bc;
        xs += t.ring[RING_X * NFIT + i] * bs;
        fc += t.ring[RING_F * NFIT + i] * bc;
        fs += t.ring[RING_F * NFIT + i] * bs;
        yc += t.ring[RING_X2 * NFIT + i] * bc;
        ys += t.ring[RING_X2 * NFIT + i] * bs;
        sdt += t.ring[RING_DT * NFIT + i];
        sdb += t.ring[RING_DB * NFIT + i];
    }
    t.sum_xc = xc;
    t.sum_xs = xs;
    t.sum_fc = fc;
    t.sum_fs = fs;
    t.sum_2c = yc;
    t.sum_2s = ys;
    t.sum_dt = sdt;
    t.sum_db = sdb;
}

/// Pushes one sample into the ring and updates the fit, the controller and the measurement.
///
/// `xs`, `fs`, `x2s`: x, the force cosine and x2 at the sample; `dts`: time since the previous
/// sample; `rem`: time from the sample to the end of the current step; `step`: the step's index.
pub fn fit_push<F: Real>(
    t: &mut Traj<F>,
    p: &TrajParams<F>,
    sim: &Sim<F>,
    xs: F,
    fs: F,
    x2s: F,
    dts: F,
    rem: F,
    step: u32,
) {
    let n = NFIT as u32;
    t.head = (t.head + 1) % n;
    let k = t.head;
    let i = k as usize;
    let (bc, bs) = basis::<F>(k);
    let dx = xs - t.ring[RING_X * NFIT + i];
    let df = fs - t.ring[RING_F * NFIT + i];
    let dy = x2s - t.ring[RING_X2 * NFIT + i];
    t.sum_xc += dx * bc;
    t.sum_xs += dx * bs;
    t.sum_fc += df * bc;
    t.sum_fs += df * bs;
    t.sum_2c += dy * bc;
    t.sum_2s += dy * bs;
    t.sum_dt += dts - t.ring[RING_DT * NFIT + i];
    t.ring[RING_X * NFIT + i] = xs;
    t.ring[RING_F * NFIT + i] = fs;
    t.ring[RING_X2 * NFIT + i] = x2s;
    t.ring[RING_DT * NFIT + i] = dts;
    let was_full = t.count == n;
    t.count = (t.count + 1).min(n);
    let full = t.count == n;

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
    t.sum_db += db - t.ring[RING_DB * NFIT + i];
    t.ring[RING_DB * NFIT + i] = db;
    if k == 0 {
        fit_recompute(t);
    }
    if !full {
        return;
    }

    let slot_phase = c::<F>(TWO_PI) / F::from_f64(NFIT as f64);
    let rate = (F::from_f64(t.count as f64) * slot_phase - t.sum_db) / t.sum_dt;
    let ya = norm * t.sum_2c;
    let yb = norm * t.sum_2s;
    t.amp = amp2.sqrt();
    t.amp2 = (ya * ya + yb * yb).sqrt();
    t.lag = wrap_pi(t.beta_prev - t.sum_fs.atan2(t.sum_fc));
    t.rate = rate;

    // Phase control: the force's phase is reset to the fit's phase of x plus φ0 and free-runs
    // at the new Ω̂ until the next sample.
    if sim.model != MODEL_FORCED {
        let w = rate.clamp(sim.omega_lo, sim.omega_hi);
        t.omega_hat = w;
        let psi = wrap_pi(slot_phase * F::from_f64(k as f64) - t.beta_prev + p.phi0 + w * rem);
        t.cd = psi.cos();
        t.sd = psi.sin();
        let half = w * sim.dt * c::<F>(0.5);
        t.rc = half.cos();
        t.rs = half.sin();
    }

    // Measurement over the last t-measure, split in two halves for the settling verdict.
    if step >= sim.measure_step {
        t.nmeas += 1;
        t.phase_acc += slot_phase - db;
        t.time_acc += dts;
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
