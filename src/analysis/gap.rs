//! The internal-resonance gap, eq. (gap):
//! ```text
//!   sin φ0 = [1 + ν⁴ / ((ω2² − Ω²)² + ω2² Q2⁻² Ω²)] sin Φ0,
//! ```
//! where no real φ0 exists (sin φ0 > 1) the backbone has a gap: the Lorentzian denominator is
//! below L = ν⁴ sin Φ0 / (1 − sin Φ0), a quadratic in Ω² whose roots bound the gap. In the
//! large-Q2 limit the gap width ΔΩ gives ν⁴ = (ω2 ΔΩ)² (1 − sin Φ0)/sin Φ0 (the paper's
//! estimate, with ΔΩ ≈ 2|ω2 − Ω| ⇒ (ω2² − Ω²)² ≈ (ω2 ΔΩ)² at the edges), and its error by
//! first-order propagation of independent uncertainties. No WGSL twin.

/// sin φ0 at Ω.
pub fn sin_phi0(omega: f64, omega2: f64, q2_inv: f64, sin_phi0_uncoupled: f64, nu: f64) -> f64 {
    let den = (omega2 * omega2 - omega * omega).powi(2) + (omega2 * q2_inv * omega).powi(2);
    (1.0 + nu.powi(4) / den) * sin_phi0_uncoupled
}

/// The frequency interval(s) where sin φ0 > 1 (no real φ0): at most one, [lo, hi].
pub fn gap_interval(omega2: f64, q2_inv: f64, s: f64, nu: f64) -> Option<(f64, f64)> {
    if s >= 1.0 {
        return None; // sin φ0 ≥ 1 everywhere: no curve at all
    }
    let l = nu.powi(4) * s / (1.0 - s);
    // (ω2² − u)² + ω2² Q2⁻² u − L < 0, u = Ω²:  u² − (2ω2² − ω2²Q2⁻²) u + ω2⁴ − L < 0
    let w2 = omega2 * omega2;
    let b = 2.0 * w2 - w2 * q2_inv * q2_inv;
    let c = w2 * w2 - l;
    let disc = b * b - 4.0 * c;
    if disc <= 0.0 {
        return None;
    }
    let (u1, u2) = ((b - disc.sqrt()) / 2.0, (b + disc.sqrt()) / 2.0);
    if u2 <= 0.0 {
        return None;
    }
    Some((u1.max(0.0).sqrt(), u2.sqrt()))
}

/// ν and its standard error from a measured gap (large-Q2 limit).
pub fn nu_estimate(
    omega2: f64,
    gap_width: f64,
    s: f64,
    omega2_err: f64,
    gap_width_err: f64,
    s_err: f64,
) -> (f64, f64) {
    let nu4 = (omega2 * gap_width).powi(2) * (1.0 - s) / s;
    let nu = nu4.powf(0.25);
    // ln ν = ½ ln ω2 + ½ ln ΔΩ + ¼ ln(1 − s) − ¼ ln s
    let rel_w = 0.5 * omega2_err / omega2;
    let rel_g = 0.5 * gap_width_err / gap_width;
    let rel_s = 0.25 * s_err * (1.0 / (1.0 - s) + 1.0 / s);
    let err = nu * (rel_w * rel_w + rel_g * rel_g + rel_s * rel_s).sqrt();
    (nu, err)
}
