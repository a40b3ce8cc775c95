//! Multiple scales under phase control: the slow flow (sfinss), with ε = 1 so Ω = 1 + ω,
//! ```text
//!   2A' = −Q⁻¹ A + f0 sin φ0,      2Aω' = τ⁻¹ (β̃ A³ − f0 cos φ0 − 2Aω),
//! ```
//! its stationary point A = Q f0 sin φ0, ω = (β̃ A³ − f0 cos φ0)/(2A), and its trajectories in the
//! closed form (asol)–(wsol): A(τ) = A∞ + (A(τi) − A∞) e^{−(τ−τi)/2Q},
//! ω(τ) = τ⁻¹ [τi ω(τi) + ∫_{τi}^{τ} W], W = (β̃A³ − f0 cos φ0)/(2A); the integral by adaptive
//! Gauss–Kronrod (7/15) quadrature to 1e-13. No WGSL twin.

/// Parameters of the slow flow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlowFlow {
    pub phi0: f64,
    pub f0: f64,
    pub q_inv: f64,
    pub beta_tilde: f64,
}

/// A point of the slow flow: slow time, frequency Ω = 1 + ω, amplitude A.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlowPoint {
    pub tau: f64,
    pub frequency: f64,
    pub amplitude: f64,
}

impl SlowFlow {
    /// A∞ = Q f0 sin φ0.
    pub fn a_inf(&self) -> f64 {
        self.f0 * self.phi0.sin() / self.q_inv
    }
    /// The stationary point (Ω, A).
    pub fn stationary(&self) -> (f64, f64) {
        let a = self.a_inf();
        (1.0 + self.w_of(a), a)
    }
    /// W(A) = (β̃A³ − f0 cos φ0)/(2A).
    pub fn w_of(&self, a: f64) -> f64 {
        (self.beta_tilde * a * a * a - self.f0 * self.phi0.cos()) / (2.0 * a)
    }
    /// A(τ) from A(τi), eq. (asol).
    pub fn amplitude(&self, tau_i: f64, a_i: f64, tau: f64) -> f64 {
        let ai = self.a_inf();
        ai + (a_i - ai) * (-(tau - tau_i) * self.q_inv / 2.0).exp()
    }
    /// The right-hand side (A', ω') at τ (for direct integration).
    pub fn rhs(&self, tau: f64, a: f64, w: f64) -> (f64, f64) {
        let da = 0.5 * (-self.q_inv * a + self.f0 * self.phi0.sin());
        let dw = (self.beta_tilde * a.powi(3) - self.f0 * self.phi0.cos() - 2.0 * a * w)
            / (2.0 * a * tau);
        (da, dw)
    }
    /// The closed-form trajectory from (A(τi), Ω(τi)) at the given slow times (ascending, ≥ τi).
    pub fn trajectory(&self, tau_i: f64, a_i: f64, freq_i: f64, taus: &[f64]) -> Vec<SlowPoint> {
        let w_i = freq_i - 1.0;
        let mut integral = 0.0;
        let mut last = tau_i;
        taus.iter()
            .map(|&tau| {
                integral += gauss_kronrod(
                    &|t| self.w_of(self.amplitude(tau_i, a_i, t)),
                    last,
                    tau,
                    1e-13,
                );
                last = tau;
                let w = (tau_i * w_i + integral) / tau;
                SlowPoint {
                    tau,
                    frequency: 1.0 + w,
                    amplitude: self.amplitude(tau_i, a_i, tau),
                }
            })
            .collect()
    }
}

const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_18,
    0.140_653_259_715_525_92,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_83,
];
/// Gauss weights for the nodes XGK[1], XGK[3], XGK[5], XGK[7].
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

/// ∫_a^b f by adaptive Gauss–Kronrod 7/15, to |error| ≤ tol·(1 + |∫|).
pub fn gauss_kronrod(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    fn rule(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
        let c = 0.5 * (a + b);
        let h = 0.5 * (b - a);
        let fc = f(c);
        let (mut k, mut g) = (WGK[7] * fc, WG[3] * fc);
        for i in 0..7 {
            let s = f(c - h * XGK[i]) + f(c + h * XGK[i]);
            k += WGK[i] * s;
            if i % 2 == 1 {
                g += WG[i / 2] * s;
            }
        }
        (k * h, (k - g).abs() * h)
    }
    // Bounded work: a non-finite estimate is not refined (no bisection makes it finite), and at
    // most `budget` rules are evaluated in all (the finest pieces then keep their estimate).
    fn rec(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64, depth: u32, budget: &mut u32) -> f64 {
        let (k, e) = rule(f, a, b);
        *budget = budget.saturating_sub(1);
        if !(e.is_finite() && k.is_finite())
            || e <= tol * (1.0 + k.abs())
            || depth == 0
            || *budget == 0
        {
            return k;
        }
        let m = 0.5 * (a + b);
        rec(f, a, m, tol * 0.5, depth - 1, budget) + rec(f, m, b, tol * 0.5, depth - 1, budget)
    }
    if a == b {
        return 0.0;
    }
    let mut budget = 100_000;
    rec(f, a, b, tol, 40, &mut budget)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn gauss_kronrod_integrates_known_functions() {
        let e = gauss_kronrod(&|x: f64| x.exp(), 0.0, 1.0, 1e-14);
        assert!((e - (1f64.exp() - 1.0)).abs() < 1e-14);
        let s = gauss_kronrod(&|x: f64| x.sqrt(), 0.0, 4.0, 1e-13);
        assert!((s - 16.0 / 3.0).abs() < 1e-11, "{s}");
        let p = gauss_kronrod(&|x: f64| x.powi(13), -1.0, 2.0, 1e-14);
        assert!((p - (2f64.powi(14) - 1.0) / 14.0).abs() < 1e-10);
    }
}
