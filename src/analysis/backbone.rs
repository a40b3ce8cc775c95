//! The backbone approximation (Sect. 4.2): A = √((Ω² − 1)/β̃), with sin φ0 = ΩA/(Q f0) along
//! it; and the least-squares fit A1 = a1 √((Ω/ω1)² − 1) to measured (Ω, A) pairs
//! (Levenberg–Marquardt from the linear fit of A² against Ω², standard errors from
//! s² (JᵀJ)⁻¹, s² = SSR/(n − 2)). No WGSL twin.

use nalgebra::{Matrix2, Vector2};

/// Amplitude on the backbone at Ω (None below Ω = 1, where it does not exist).
pub fn amplitude(omega: f64, beta_tilde: f64) -> Option<f64> {
    let v = (omega * omega - 1.0) / beta_tilde;
    (v >= 0.0).then(|| v.sqrt())
}

/// sin φ0 along the backbone: Ω A / (Q f0) = Q⁻¹ Ω A / f0.
pub fn sin_phi0(omega: f64, a: f64, q_inv: f64, f0: f64) -> f64 {
    q_inv * omega * a / f0
}

/// The fitted backbone parameters with their standard errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BackboneFit {
    pub a1: f64,
    pub a1_err: f64,
    pub omega1: f64,
    pub omega1_err: f64,
    /// Root-mean-square residual of A.
    pub rms: f64,
}

fn model(a1: f64, w1: f64, omega: f64) -> (f64, f64, f64) {
    // A, ∂A/∂a1, ∂A/∂ω1
    let r = (omega / w1).powi(2) - 1.0;
    let s = r.max(0.0).sqrt();
    let ds = if s > 0.0 {
        -(omega * omega) / (w1 * w1 * w1) / s
    } else {
        0.0
    };
    (a1 * s, s, a1 * ds)
}

/// Fits A = a1 √((Ω/ω1)² − 1) to the points (Ω_i, A_i). Needs at least 3 points with Ω > 0,
/// spread over more than 10⁻⁴ of Ω; refused where the points do not determine a1 and ω1 apart
/// (the fit's two sensitivities parallel, e.g. points on a line A ∝ Ω through the origin, to
/// which the fit runs off with a1, ω1 → 0 and their ratio fixed).
pub fn fit(omega: &[f64], amp: &[f64]) -> Result<BackboneFit, String> {
    let n = omega.len();
    if n < 3 || amp.len() != n {
        return Err(format!(
            "a backbone fit needs at least 3 (Ω, A) points, got {n}"
        ));
    }
    let (wmin, wmax) = omega
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &w| {
            (lo.min(w), hi.max(w))
        });
    // A measured frequency locked to a drive varies in its last digits only.
    if wmax - wmin <= 1e-4 * wmax.abs() {
        return Err(format!(
            "all {n} points are at one Ω ({wmin:.6}–{wmax:.6}): a backbone fit needs points along the backbone, at several Ω"
        ));
    }
    // Start: A² = (a1²/ω1²) Ω² − a1² is linear in Ω².
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for (&w, &a) in omega.iter().zip(amp) {
        let (x, y) = (w * w, a * a);
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let nf = n as f64;
    let slope = (nf * sxy - sx * sy) / (nf * sxx - sx * sx);
    let icpt = (sy - slope * sx) / nf;
    let (mut a1, mut w1) = if slope > 0.0 && icpt < 0.0 {
        ((-icpt).sqrt(), ((-icpt) / slope).sqrt())
    } else {
        let wmin = omega.iter().copied().fold(f64::INFINITY, f64::min);
        (amp.iter().copied().fold(0.0, f64::max), 0.9 * wmin)
    };
    let ssr = |a1: f64, w1: f64| -> f64 {
        omega
            .iter()
            .zip(amp)
            .map(|(&w, &a)| (a - model(a1, w1, w).0).powi(2))
            .sum()
    };
    let mut lambda = 1e-3;
    let mut cur = ssr(a1, w1);
    for _ in 0..200 {
        let mut jtj = Matrix2::zeros();
        let mut jtr = Vector2::zeros();
        for (&w, &a) in omega.iter().zip(amp) {
            let (m, d1, d2) = model(a1, w1, w);
            let j = Vector2::new(d1, d2);
            jtj += j * j.transpose();
            jtr += j * (a - m);
        }
        let mut damped = jtj;
        damped[(0, 0)] *= 1.0 + lambda;
        damped[(1, 1)] *= 1.0 + lambda;
        let Some(step) = damped.lu().solve(&jtr) else {
            break;
        };
        let (na1, nw1) = (a1 + step[0], w1 + step[1]);
        let next = ssr(na1, nw1);
        if next.is_finite() && next <= cur && nw1 > 0.0 {
            let done = (cur - next) <= 1e-15 * cur.max(1e-300)
                && step[0].abs() <= 1e-12 * a1.abs()
                && step[1].abs() <= 1e-12 * w1.abs();
            a1 = na1;
            w1 = nw1;
            cur = next;
            lambda = (lambda * 0.3).max(1e-12);
            if done {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    let mut jtj = Matrix2::zeros();
    for &w in omega {
        let (_, d1, d2) = model(a1, w1, w);
        let j = Vector2::new(d1, d2);
        jtj += j * j.transpose();
    }
    let s2 = if n > 2 { cur / (n - 2) as f64 } else { 0.0 };
    if !(a1.is_finite() && w1.is_finite()) {
        return Err("the backbone fit did not converge".into());
    }
    // The sensitivities' correlation: 1 where they are parallel (a1 and ω1 trade off exactly).
    let corr = jtj[(0, 1)].abs() / (jtj[(0, 0)] * jtj[(1, 1)]).sqrt();
    let degenerate = format!(
        "the points do not determine a1 and ω1 apart (the fit reached a1 = {a1:.3e}, ω1 = {w1:.3e}, where changes of the two trade off exactly): they do not follow a backbone A = a1 √((Ω/ω1)² − 1) over a range of Ω that fixes both"
    );
    if !(corr < 1.0 - 1e-9) {
        return Err(degenerate);
    }
    let inv = jtj.try_inverse().ok_or(degenerate.clone())?;
    if !(inv[(0, 0)] > 0.0 && inv[(1, 1)] > 0.0) {
        return Err(degenerate);
    }
    let cov = inv * s2;
    Ok(BackboneFit {
        a1,
        a1_err: cov[(0, 0)].max(0.0).sqrt(),
        omega1: w1,
        omega1_err: cov[(1, 1)].max(0.0).sqrt(),
        rms: (cur / n as f64).sqrt(),
    })
}
