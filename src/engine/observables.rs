//! Per-trajectory observables from a finished trajectory's accumulators, and the settling verdict.
//!
//! Runs on the host after either backend; both hand it the same `Traj` fields (the GPU's are read
//! back from its state buffers), so the verdict cannot differ between backends by construction.

use crate::kernels::ensemble::Traj;
use crate::kernels::phase_fit::wrap_pi;
use crate::kernels::real::{Real, Width};
use crate::layout::{NFIT, SEC_S, SEC_V, SEC_V2, SEC_X, SEC_X2, STATUS_DIVERGED};

/// Settling verdict of one trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Periodic and settled: both relative spreads, and the extrapolated distance still to go
    /// ([`settle_estimate`]), at most the tolerance (the frequency's: [`freq_tol`]), and the
    /// drift of the window's thirds' mean frequencies ([`mean_drift_estimate`]) at most the
    /// tolerance itself.
    Ok,
    /// Not `ok` and not `irregular`: spreads above the tolerance but shrinking, or spreads within
    /// it but an extrapolated distance to the steady state (`settle_estimate`) above it.
    Unsettled,
    /// Spreads above 10× the tolerance and not shrinking: non-periodic motion.
    Irregular,
    /// Non-finite state or |x| beyond the bound; the trajectory was stopped.
    Diverged,
    /// With `--sections`: the section points repeat with a period p ≥ 2 (column `period`), a
    /// subharmonic or period-doubled state, whose one-period observables vary from period to
    /// period (so it is never `ok`).
    Subharmonic,
    /// With `--lyapunov`, forced model: an `irregular` trajectory whose largest Lyapunov
    /// exponent exceeds [`CHAOS_THRESHOLD`].
    Chaotic,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Unsettled => "unsettled",
            Status::Irregular => "irregular",
            Status::Diverged => "diverged",
            Status::Subharmonic => "subharmonic",
            Status::Chaotic => "chaotic",
        }
    }
}

/// What one trajectory's CSV row reports (the measured columns).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observables {
    /// Ω: mean advance rate of x's fundamental phase over the measurement interval.
    pub frequency: f64,
    /// A: fundamental amplitude of x (x1) at the end.
    pub amplitude: f64,
    /// max |x| over the measurement interval.
    pub peak: f64,
    /// Lag of x's fundamental behind the force's fundamental, in (−π, π].
    pub phase_lag: f64,
    /// Fundamental amplitude of x2 at the end.
    pub amplitude2: f64,
    /// Relative max−min of the one-period frequency over the interval.
    pub freq_spread: f64,
    /// Relative max−min of the fitted amplitude over the interval.
    pub amp_spread: f64,
    /// The estimated remaining relative distance of Ω and A from their steady values: the
    /// largest of [`settle_estimate`] of both spreads and [`mean_drift_estimate`].
    pub settle_estimate: f64,
    pub status: Status,
    /// With sections: the smallest p ≤ [`MAX_PERIOD`] with which the recorded section points
    /// repeat ([`section_period`]); None without sections or when none does.
    pub period: Option<u32>,
    /// With `--lyapunov`: the largest Lyapunov exponent per unit time ([`lyapunov_of`]).
    pub lyapunov: Option<f64>,
}

/// Largest Lyapunov exponent above which an `irregular` trajectory is `chaotic`. The estimate
/// of a periodic or quasi-periodic state tends to a value ≤ 0 as 1/T (T the accumulation
/// time; ~0.01 at T ≈ 100); the double well's chaos has 0.1–0.2 (tests/lyapunov.rs).
pub const CHAOS_THRESHOLD: f64 = 0.02;

/// The largest Lyapunov exponent of a finished trajectory run with `--lyapunov`: the tangent's
/// growth from the step `from` to the run's `total` steps of `dt`, ln(lyap_m · LYAP_SCALE^lyap_e
/// · |tangent|) / ((total − from)·dt). None when diverged or when no time was accumulated.
pub fn lyapunov_of<F: Real>(t: &Traj<F>, from: u32, total: u32, dt: f64) -> Option<f64> {
    if t.status == STATUS_DIVERGED || from >= total {
        return None;
    }
    let g = |v: F| v.to_f64();
    let n = (g(t.tx).powi(2) + g(t.tv).powi(2) + g(t.tx2).powi(2) + g(t.tv2).powi(2)).sqrt();
    let growth = g(t.lyap_m).ln() + g(t.lyap_e) * crate::layout::LYAP_SCALE.ln() + n.ln();
    let l = growth / ((total - from) as f64 * dt);
    l.is_finite().then_some(l)
}

/// One recorded section crossing: its time and the state there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionPoint {
    pub t: f64,
    pub x: f64,
    pub v: f64,
    pub x2: f64,
    pub v2: f64,
}

/// The convergence time of a trajectory from its section points: the time of the first crossing
/// from which every later one lies within `tol` of the last (relative to the largest |x|, |v|,
/// |x2|, |v2| over the points, per coordinate); NaN without points. For a periodic state the last
/// point is the attractor's, so this is when the trajectory came within `tol` of its attractor and
/// stayed. A ring that dropped earlier crossings gives the first kept one's time at most: an
/// upper bound then (`basins continue` reruns such starts to find the crossings it dropped).
pub fn convergence_time(sec: &[SectionPoint], tol: f64) -> f64 {
    let Some(last) = sec.last() else {
        return f64::NAN;
    };
    sec[near_from(sec, last, &section_scale(sec), tol)].t
}

fn coords(p: &SectionPoint) -> [f64; 4] {
    [p.x, p.v, p.x2, p.v2]
}

/// Each coordinate's largest finite |value| over section points (the scale of
/// [`convergence_time`]).
pub fn section_scale(sec: &[SectionPoint]) -> [f64; 4] {
    let mut scale = [0.0f64; 4];
    for p in sec {
        for (s, c) in scale.iter_mut().zip(coords(p)) {
            if c.is_finite() {
                *s = s.max(c.abs());
            }
        }
    }
    scale
}

/// The first index from which every point of `sec` lies within `tol` of `target` (per
/// coordinate, relative to `scale`; a coordinate that is not finite, or of scale 0, counts as
/// near); `sec.len()` where the last point does not.
pub fn near_from(sec: &[SectionPoint], target: &SectionPoint, scale: &[f64; 4], tol: f64) -> usize {
    let l = coords(target);
    let near = |p: &SectionPoint| {
        coords(p).iter().zip(&l).zip(scale).all(|((c, e), s)| {
            !(c.is_finite() && e.is_finite()) || *s == 0.0 || (c - e).abs() <= tol * s
        })
    };
    sec.iter().rposition(|p| !near(p)).map_or(0, |k| k + 1)
}

/// Largest period (in section crossings) that `period` reports.
pub const MAX_PERIOD: usize = 32;
/// The f32 floor of the period test's tolerance (section points of a settled f32 orbit repeat
/// to a few 1e-6 of their scale; the interpolant's error varies with the crossing's fraction).
pub const F32_PERIOD_FLOOR: f64 = 1e-5;

/// The recorded section crossings of a finished trajectory, oldest first (the last
/// min(`sec_n`, K) of them; time (step + s)·dt).
pub fn section_points<F: Real>(t: &Traj<F>, dt: f64) -> Vec<SectionPoint> {
    let k = t.sec_step.len();
    if k == 0 {
        return Vec::new();
    }
    let n = (t.sec_n as usize).min(k);
    let first = t.sec_n as usize - n;
    let f = |j: usize, field: u32| t.sec[field as usize * k + j].to_f64();
    (first..first + n)
        .map(|m| {
            let j = m % k;
            SectionPoint {
                t: (t.sec_step[j] as f64 + f(j, SEC_S)) * dt,
                x: f(j, SEC_X),
                v: f(j, SEC_V),
                x2: f(j, SEC_X2),
                v2: f(j, SEC_V2),
            }
        })
        .collect()
}

/// How far apart the points of a period p ≥ 2 must be, in units of the repeat tolerance, for p
/// to count: a decaying transient at an incommensurate frequency (a slowly ringing linear mode)
/// nearly repeats after some p whose points all lie within the transient's amplitude, and is
/// not a subharmonic.
pub const PERIOD_SEPARATION: f64 = 10.0;

/// The period of a sequence of section points: the smallest p ≤ [`MAX_PERIOD`] with
/// max |s_{n+p} − s_n| ≤ `tol`·(1 + max |s|) over every n (the largest component of (x, v, x2,
/// v2)), which needs at least 2p points (each point of a cycle compared with its next repeat);
/// a p ≥ 2 also needs consecutive points farther apart than [`PERIOD_SEPARATION`] times that
/// tolerance somewhere. None if no p passes (within a few tolerances of a period-doubling
/// point, where the two branches have not yet separated, the period is then not reported).
pub fn section_period(pts: &[SectionPoint], tol: f64) -> Option<u32> {
    let comp = |a: &SectionPoint| [a.x, a.v, a.x2, a.v2];
    let scale = pts
        .iter()
        .flat_map(|a| comp(a).map(f64::abs))
        .fold(0.0f64, f64::max);
    let lim = tol * (1.0 + scale);
    let mismatch = |p: usize| {
        (0..pts.len() - p)
            .map(|n| {
                let (a, b) = (comp(&pts[n]), comp(&pts[n + p]));
                (0..4).map(|i| (a[i] - b[i]).abs()).fold(0.0f64, f64::max)
            })
            .fold(0.0f64, f64::max)
    };
    let p = (1..=MAX_PERIOD.min(pts.len() / 2)).find(|&p| mismatch(p) <= lim)?;
    (p == 1 || mismatch(1) > PERIOD_SEPARATION * lim).then_some(p as u32)
}

/// The period test's tolerance in precision `F`: `--settle-tol`, at least [`F32_PERIOD_FLOOR`]
/// in f32.
pub fn period_tol<F: Real>(settle_tol: f64) -> f64 {
    match F::WIDTH {
        Width::F32 => settle_tol.max(F32_PERIOD_FLOOR),
        Width::F64 => settle_tol,
    }
}

fn rel_spread(lo: f64, hi: f64) -> f64 {
    if hi < lo {
        return 0.0;
    }
    let scale = hi.abs().max(lo.abs());
    if scale > 0.0 {
        (hi - lo) / scale
    } else {
        0.0
    }
}

/// The fraction of the shorter of two intervals [lo1, hi1], [lo2, hi2] that both cover.
fn overlap<F: Real>(lo1: F, hi1: F, lo2: F, hi2: F) -> f64 {
    let (lo1, hi1, lo2, hi2) = (lo1.to_f64(), hi1.to_f64(), lo2.to_f64(), hi2.to_f64());
    let shorter = (hi1 - lo1).min(hi2 - lo2);
    if !(shorter > 0.0) {
        return 0.0;
    }
    ((hi1.min(hi2) - lo1.max(lo2)) / shorter).max(0.0)
}

/// The floor of the one-period frequency's relative spread of a settled trajectory in f32: the
/// frequency test of status `ok` is against the larger of `--settle-tol` and this. Measured
/// (`sweep --model forced --omega 1.5:3:31 --x0 0.5,6 --t-end 2000`, CPU f32, every row settled
/// in f64 to 1e-10): 1.6e-6 median, 2.2e-6 at most for the forced model, whose fitted
/// frequency carries no transient (it is the drive's; the same at any t-end, the fit's times
/// being counted from its first step); self-sustained and coupled Fig. 2 and Fig. 4 sets: 5e-5
/// at most, which sets the floor. The amplitude spread, which a transient does show, is tested
/// against `--settle-tol` alone (its f32 floor is about 1e-5). In f64 the floors are below 1e-9.
pub const F32_FREQ_SPREAD_FLOOR: f64 = 3e-4;

/// The amplitude spread's f32 noise floor (about 1e-5 measured, see above), with margin.
pub const F32_AMP_SPREAD_FLOOR: f64 = 3e-5;
/// Both spreads' noise floor in f64 (settled trajectories: below 1e-9).
pub const F64_SPREAD_FLOOR: f64 = 1e-9;
/// Drift ratios between the window's halves above this are taken as this: the estimate is then
/// a lower bound (a drift slower than 5 % per half-window cannot be extrapolated from it).
pub const MAX_HALF_RATIO: f64 = 0.95;

/// The noise floors (frequency, amplitude) of the half-window spreads in precision `F`.
pub fn spread_floors<F: Real>() -> (f64, f64) {
    match F::WIDTH {
        Width::F32 => (F32_FREQ_SPREAD_FLOOR, F32_AMP_SPREAD_FLOOR),
        Width::F64 => (F64_SPREAD_FLOOR, F64_SPREAD_FLOOR),
    }
}

/// The remaining relative distance to the steady state of a quantity whose relative spreads
/// over the measuring window's first and second halves are `s1` and `s2`. An exponential
/// approach d(t) = C e^{λt} drifts by s1 and s2 = r·s1 over the halves (r = e^{λh}), and has
/// d = s2·r/(1 − r) left at the window's end. Spreads at or below `floor` are the precision's
/// noise and count as they are; r is capped at [`MAX_HALF_RATIO`] (a lower bound then). A
/// trajectory whose spreads are within the tolerance but which is still 2.9e-4 from its orbit
/// (φ0 = 0.01π of the Fig. 2 set at t = 8000 in f64, relaxation time ~1,200, six times the
/// 200-unit window) shows it here: estimate 2.7e-4 (tests/physics.rs).
pub fn settle_estimate(s1: f64, s2: f64, floor: f64) -> f64 {
    if !(s2 > floor) {
        return s2.max(0.0);
    }
    let r = if s1 > 0.0 { s2 / s1 } else { f64::INFINITY };
    let r = r.min(MAX_HALF_RATIO);
    s2 * r / (1.0 - r)
}

/// The slowest decay [`mean_drift_estimate`] extrapolates: e^{λT/3} at most this (T the
/// measuring window); a slower drift gives a lower bound.
pub const MAX_THIRD_RATIO: f64 = 0.97;

/// The remaining relative distance of the reported frequency (the window's mean) from the
/// steady one, from the mean frequencies M1, M2, M3 of three stretches of whole periods of
/// samples that tile the window's thirds. An exponential approach M(t) = Ω∞ + K e^{λt} gives
/// drifts D1 = M2 − M1 and D2 = M3 − M2 whose ratio is a known function of λ (the stretches'
/// means of e^{λt}); λ (at most ln([`MAX_THIRD_RATIO`])·3/T) and then K follow, and the
/// window's mean is off by K(e^{λT} − 1)/(λT). Drifts of opposite sign are not
/// extrapolated (the larger counts). The stretches' means are phase differences over ~60
/// radians between samples at the same slot, so their noise is about 1e-7 relative in f32,
/// where the one-period rates' is 3e-4 ([`F32_FREQ_SPREAD_FLOOR`]); the ratio D2/D1 carries
/// it, so near 1e-4 the f32 estimate is good to a factor 2–3 (f64: to 2 %). φ0 = 0.01π of the
/// Fig. 2 set at t = 8000 is 3e-4 from its orbit with spreads within the tolerance in either
/// precision; this sees it in f32 too (tests/physics.rs). 0 when a stretch holds no period.
pub fn mean_drift_estimate<F: Real>(t: &Traj<F>) -> f64 {
    let g = |v: F| v.to_f64();
    drift_of_thirds(
        [t.phase_at0, t.phase_at1, t.phase_at2, t.phase_at3].map(g),
        [t.time_at0, t.time_at1, t.time_at2, t.time_at3].map(g),
        g(t.phase_acc),
        g(t.time_acc),
    )
}

/// [`mean_drift_estimate`] from the phase and time sums `ph`, `tm` at the four slot-0 samples
/// and at the window's end (`phase`, `total`), all counted from the window's start.
pub fn drift_of_thirds(ph: [f64; 4], tm: [f64; 4], phase: f64, total: f64) -> f64 {
    let mean = phase / total;
    let len = [tm[1] - tm[0], tm[2] - tm[1], tm[3] - tm[2]];
    if !(len.iter().all(|&l| l > 0.0) && mean.is_finite() && mean != 0.0) {
        return 0.0;
    }
    let m: [f64; 3] = std::array::from_fn(|k| (ph[k + 1] - ph[k]) / len[k]);
    let c: [f64; 3] = std::array::from_fn(|k| 0.5 * (tm[k] + tm[k + 1]));
    let (d1, d2) = (m[1] - m[0], m[2] - m[1]);
    if d2 == 0.0 {
        return 0.0;
    }
    if d1 * d2 <= 0.0 {
        return d1.abs().max(d2.abs()) / mean.abs();
    }
    let (s1, s2) = (c[1] - c[0], c[2] - c[1]);
    let (lo, hi) = (-20.0 / s2, MAX_THIRD_RATIO.ln() * 3.0 / total);
    // e^{λt} averaged over the stretches, and the drift ratio it gives.
    let means = |lam: f64| -> [f64; 3] {
        std::array::from_fn(|k| (lam * tm[k]).exp() * (lam * len[k]).exp_m1() / (lam * len[k]))
    };
    let log_ratio = |lam: f64| {
        let e = means(lam);
        ((e[2] - e[1]) / (e[1] - e[0])).ln()
    };
    let want = (d2 / d1).ln();
    // Start from the ratio of point values at the centres, e^{λ(s1+s2)/2}·s2/s1, then secant
    // steps on the stretches' exact means (the start is off by O(λ·ΔL) relative in λ).
    let mut lam = (2.0 * (d2 / d1 * s1 / s2).ln() / (s1 + s2)).max(lo).min(hi);
    let mut prev = (lam * 1.01).max(lo).min(hi);
    let mut h_prev = log_ratio(prev) - want;
    for _ in 0..4 {
        let h = log_ratio(lam) - want;
        if h == 0.0 || h == h_prev || !h.is_finite() {
            break;
        }
        let next = (lam - h * (lam - prev) / (h - h_prev)).max(lo).min(hi);
        (prev, h_prev, lam) = (lam, h, next);
    }
    let e = means(lam);
    let k = d2 / (e[2] - e[1]);
    let off = k * (lam * total).exp_m1() / (lam * total);
    let est = (off / mean).abs();
    if est.is_finite() {
        est
    } else {
        f64::INFINITY
    }
}

/// The frequency-spread tolerance of status `ok` in precision `F`.
pub fn freq_tol<F: Real>(settle_tol: f64) -> f64 {
    match F::WIDTH {
        Width::F32 => settle_tol.max(F32_FREQ_SPREAD_FLOOR),
        Width::F64 => settle_tol,
    }
}

/// Observables of a finished trajectory; `settle_tol` is the spread tolerance of status `ok`
/// (for the frequency, at least the precision's floor, [`freq_tol`]).
pub fn observe<F: Real>(t: &Traj<F>, settle_tol: f64) -> Observables {
    observe_with(t, settle_tol, None)
}

/// [`observe`], given the trajectory's section points where the caller has them already
/// ([`section_points`] at any dt: the period needs the points, not their times).
pub fn observe_with<F: Real>(
    t: &Traj<F>,
    settle_tol: f64,
    points: Option<&[SectionPoint]>,
) -> Observables {
    let g = |v: F| v.to_f64();
    let (rmin, rmax) = (g(t.rmin1).min(g(t.rmin2)), g(t.rmax1).max(g(t.rmax2)));
    let (amin, amax) = (g(t.amin1).min(g(t.amin2)), g(t.amax1).max(g(t.amax2)));
    let freq_spread = rel_spread(rmin, rmax);
    let amp_spread = rel_spread(amin, amax);
    let (f1, f2) = (
        rel_spread(g(t.rmin1), g(t.rmax1)),
        rel_spread(g(t.rmin2), g(t.rmax2)),
    );
    let (a1, a2) = (
        rel_spread(g(t.amin1), g(t.amax1)),
        rel_spread(g(t.amin2), g(t.amax2)),
    );
    let (s1, s2) = (f1.max(a1), f2.max(a2));
    let (floor_f, floor_a) = spread_floors::<F>();
    let (est_f, est_a) = (
        settle_estimate(f1, f2, floor_f),
        settle_estimate(a1, a2, floor_a),
    );
    let est_m = mean_drift_estimate(t);
    let tol_f = freq_tol::<F>(settle_tol);
    let frequency = if g(t.time_acc) > 0.0 {
        g(t.phase_acc) / g(t.time_acc)
    } else {
        f64::NAN
    };
    let status = if t.status == STATUS_DIVERGED {
        Status::Diverged
    } else if (t.nmeas as usize) < 2 * NFIT || !frequency.is_finite() {
        Status::Unsettled
    } else if freq_spread <= tol_f
        && amp_spread <= settle_tol
        && est_f <= tol_f
        && est_a <= settle_tol
        && est_m <= settle_tol
    {
        Status::Ok
    } else if s2 > 10.0 * settle_tol
        && s2 >= 0.5 * s1
        && overlap(t.rmin1, t.rmax1, t.rmin2, t.rmax2) >= 0.5
        && overlap(t.amin1, t.amax1, t.amin2, t.amax2) >= 0.5
    {
        // Not shrinking, and both halves range over the same values: non-periodic motion. A
        // slow monotone drift (a trajectory still settling) has halves that follow each other
        // instead of overlapping, and stays `unsettled`.
        Status::Irregular
    } else {
        Status::Unsettled
    };
    // The lag of x's fundamental behind the force's, and x2's amplitude, from the final sliding
    // sums (the window of the last sample), in the kernel's precision.
    let lag = wrap_pi(t.beta_prev - t.sum_fs.atan2(t.sum_fc));
    let norm = F::from_f64(std::f64::consts::FRAC_1_PI);
    let (ya, yb) = (norm * t.sum_2c, norm * t.sum_2s);
    let period = if t.sec_step.is_empty() || t.status == STATUS_DIVERGED {
        None
    } else {
        let tol = period_tol::<F>(settle_tol);
        match points {
            Some(p) => section_period(p, tol),
            // The period needs the points, not their times: dt does not matter here.
            None => section_period(&section_points(t, 1.0), tol),
        }
    };
    let status = match period {
        Some(p) if p >= 2 && status != Status::Diverged => Status::Subharmonic,
        _ => status,
    };
    Observables {
        frequency,
        amplitude: g(t.amp),
        peak: g(t.peak),
        phase_lag: g(lag),
        amplitude2: g((ya * ya + yb * yb).sqrt()),
        freq_spread,
        amp_spread,
        settle_estimate: est_f.max(est_a).max(est_m),
        status,
        period,
        lyapunov: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The phase and time sums of a frequency Ω(t) = w + k·e^{λt} at the slot-0 times `tm`
    /// and at the window's end `total`, and the window mean's true relative offset.
    fn exp_drift(w: f64, k: f64, lam: f64, tm: [f64; 4], total: f64) -> ([f64; 4], f64, f64) {
        let phase = |t: f64| w * t + k * (lam * t).exp_m1() / lam;
        let off = k * (lam * total).exp_m1() / (lam * total);
        (tm.map(phase), phase(total), off / (phase(total) / total))
    }

    #[test]
    fn drift_of_thirds_extrapolates_an_exponential_approach() {
        // Unequal stretches, as slot 0 falls: 2, 3 and 3 periods of 21 in a 200-unit window.
        let tm = [12.0, 54.0, 117.0, 180.0];
        for (k, lam) in [
            (1e-4, -1.0 / 1200.0),
            (-3e-3, -1.0 / 300.0),
            (2e-5, -1.0 / 2000.0),
        ] {
            let (ph, phase, want) = exp_drift(0.3, k, lam, tm, 200.0);
            let got = drift_of_thirds(ph, tm, phase, 200.0);
            assert!(
                (got - want.abs()).abs() < 1e-6 * want.abs(),
                "λ {lam}: {got:e} vs {want:e}"
            );
        }
        // Slower than e^{λT/3} = 0.97: a lower bound.
        let (ph, phase, want) = exp_drift(0.3, 1e-4, -1.0 / 20000.0, tm, 200.0);
        let got = drift_of_thirds(ph, tm, phase, 200.0);
        assert!(
            got < want.abs() && got > 0.05 * want.abs(),
            "{got:e} vs {want:e}"
        );
        // No drift; a drift that changes sign counts its larger step; a third without a period.
        let (ph, phase, _) = exp_drift(0.3, 0.0, -1e-3, tm, 200.0);
        assert!(drift_of_thirds(ph, tm, phase, 200.0) < 1e-13);
        let ph = [12.0 * 0.3, 54.0 * 0.3 + 1e-5, 117.0 * 0.3, 180.0 * 0.3];
        let got = drift_of_thirds(ph, tm, 60.0, 200.0);
        let steps = [1e-5 / 42.0 + 1e-5 / 63.0, 1e-5 / 63.0];
        assert!((got - steps[0] / 0.3).abs() < 1e-12, "{got:e} {steps:?}");
        assert_eq!(
            drift_of_thirds(ph, [12.0, 54.0, 54.0, 180.0], 60.0, 200.0),
            0.0
        );
    }

    #[test]
    fn convergence_time_is_the_first_crossing_after_which_all_stay_near() {
        // x = 1 + e^{-t/10} at t = 0, 1, …, 199, scale 2: within 1e-3 · 2 of the last from
        // t = 10 ln 500 = 62.1, so from the crossing at 63.
        let sec: Vec<SectionPoint> = (0..200)
            .map(|k| {
                let t = k as f64;
                SectionPoint {
                    t,
                    x: 1.0 + (-t / 10.0).exp(),
                    v: 0.5,
                    x2: f64::NAN,
                    v2: f64::NAN,
                }
            })
            .collect();
        assert_eq!(convergence_time(&sec, 1e-3), 63.0);
        assert!(convergence_time(&[], 1e-3).is_nan());
        assert_eq!(
            convergence_time(&sec[150..], 1e-3),
            150.0,
            "an upper bound from the ring"
        );
    }
}
