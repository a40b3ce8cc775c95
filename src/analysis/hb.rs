//! Harmonic balance of the self-sustained Duffing oscillator, eq. (algeb):
//!
//! ```text
//!   (1 − Ω²) A + β̃ A³ = f0 cos φ0,      Q⁻¹ Ω A = f0 sin φ0.
//! ```
//!
//! With Ω = f0 sin φ0 / (Q⁻¹ A), the first becomes the polynomial (in A²… written in A)
//! β̃ A⁴ + A² − f0 cos φ0 · A − (f0 sin φ0 / Q⁻¹)² = 0 after multiplying by A; its real
//! positive roots (companion-matrix eigenvalues, nalgebra, then Newton polishing) give every
//! branch.

use nalgebra::DMatrix;

/// One harmonic-balance solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HbPoint {
    pub frequency: f64,
    pub amplitude: f64,
}

/// Real roots of Σ c_k z^k (c in ascending order, leading coefficient non-zero).
pub fn real_roots(c: &[f64]) -> Vec<f64> {
    let n = c.len() - 1;
    let lead = c[n];
    let mut m = DMatrix::<f64>::zeros(n, n);
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    for i in 0..n {
        m[(i, n - 1)] = -c[i] / lead;
    }
    let eig = m.complex_eigenvalues();
    let mut out: Vec<f64> = eig
        .iter()
        .filter(|z| z.im.abs() <= 1e-7 * (1.0 + z.re.abs()))
        .map(|z| {
            // Newton polishing on the real polynomial.
            let mut x = z.re;
            for _ in 0..50 {
                let (mut p, mut dp) = (0.0, 0.0);
                for &ck in c.iter().rev() {
                    dp = dp * x + p;
                    p = p * x + ck;
                }
                if dp == 0.0 {
                    break;
                }
                let dx = p / dp;
                x -= dx;
                if dx.abs() <= 1e-15 * (1.0 + x.abs()) {
                    break;
                }
            }
            x
        })
        .collect();
    out.sort_by(|a, b| a.partial_cmp(b).unwrap());
    out.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * (1.0 + b.abs()));
    out
}

/// Every (Ω, A) with A > 0, Ω > 0 solving eq. (algeb) for one φ0.
pub fn self_sustained(phi0: f64, f0: f64, q_inv: f64, beta_tilde: f64) -> Vec<HbPoint> {
    let s = f0 * phi0.sin();
    let cphi = f0 * phi0.cos();
    let k = s / q_inv; // Ω A
                       // (1 − k²/A²) A + β̃ A³ = f0 cos φ0  ⇔  β̃ A⁴ + A² − f0 cos φ0 A − k² = 0
    let roots = real_roots(&[-k * k, -cphi, 1.0, 0.0, beta_tilde]);
    roots
        .into_iter()
        .filter(|&a| a > 0.0)
        .map(|a| HbPoint {
            frequency: k / a,
            amplitude: a,
        })
        .filter(|p| p.frequency > 0.0)
        .collect()
}

/// Residuals of eq. (algeb) at (Ω, A).
pub fn residual(p: HbPoint, phi0: f64, f0: f64, q_inv: f64, beta_tilde: f64) -> (f64, f64) {
    let (w, a) = (p.frequency, p.amplitude);
    (
        (1.0 - w * w) * a + beta_tilde * a * a * a - f0 * phi0.cos(),
        q_inv * w * a - f0 * phi0.sin(),
    )
}
