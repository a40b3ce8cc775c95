//! Harmonic balance (first harmonic): every real branch, with stability. No WGSL twin.
//!
//! **Phase control** (self-sustained, eq. (algeb); coupled, eqs. (algebres)). The linear mode
//! enters only through x2's response to x1: eqs. 3–4 of (algebres) give
//! A2 e^{iψ2} = ω2² J2 A1 / D, D = ω2² − Ω² + i ω2 Q2⁻¹ Ω, so with κ = J1 J2 ω2² D̄ / |D|²
//! eqs. 1–2 become one complex equation for the Duffing mode alone:
//! ```text
//!   [R(Ω) + β̃ A²] A = f0 cos φ0,   S(Ω) A = f0 sin φ0,
//!   R = 1 − Ω² − Re κ,   S = Q⁻¹ Ω − Im κ = Ω (Q⁻¹ + J1 J2 ω2³ Q2⁻¹ / |D|²)
//! ```
//! (J1 = 0 is eq. (algeb)). Eliminating A = f0 sin φ0 / S and clearing denominators
//! (u = Ω², d = |D|², r = (1 − u) d − J1J2ω2²(ω2² − u), s = Q⁻¹ d + J1J2ω2³Q2⁻¹) gives one
//! polynomial in Ω, of degree 16 (degree 4 without coupling; for the coupled model it is expanded
//! in t = Ω − ω2, about which its roots cluster):
//! ```text
//!   P(Ω) = σ u r s² + β̃ σ³ d³ − c Ω³ s³,    σ = f0 sin φ0, c = f0 cos φ0,
//! ```
//! whose positive real roots are all the solutions at that φ0: companion-matrix eigenvalues
//! (nalgebra), polished by complex Newton on P and then by Newton on the two equations. These
//! seeds start pseudo-arclength continuation in (φ0, Ω, A) (`continuation`, `family`), which
//! samples adaptively near folds and peaks, finds folds, and joins the seeds into branches
//! (including isolas such as the coupled model's island). Stability: inferred from the folds
//! (see `family`).
//!
//! **Frequency control** (forced): for each Ω, A² solves the cubic
//! β̃² y³ + 2β̃(1 − Ω²) y² + [(1 − Ω²)² + Q⁻²Ω²] y − f0² = 0; stability from the slow flow of
//! x = a cos Ωt + b sin Ωt (averaging): Ω ȧ = K b − Q⁻¹Ω a, Ω ḃ = f0 − K a − Q⁻¹Ω b with
//! K = 1 − Ω² + β̃(a² + b²); its Jacobian's eigenvalues (nalgebra) at the fixed point decide.

use super::continuation::{Eval, Opts};
use super::family::{branches, components, restrict, BranchPoint};
use crate::kernels::dual::Dual;
use nalgebra::{Complex, DMatrix, DVector, Matrix2};

/// One harmonic-balance solution (legacy shape used by the engine's tests).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HbPoint {
    pub frequency: f64,
    pub amplitude: f64,
}

/// Parameters of the phase-controlled oscillator; j1 = 0 (or j2 = 0) is the self-sustained one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseParams {
    pub f0: f64,
    pub q_inv: f64,
    pub beta_tilde: f64,
    pub omega2: f64,
    pub q2_inv: f64,
    pub j1: f64,
    pub j2: f64,
}

impl PhaseParams {
    pub fn self_sustained(f0: f64, q_inv: f64, beta_tilde: f64) -> Self {
        PhaseParams {
            f0,
            q_inv,
            beta_tilde,
            omega2: 1.0,
            q2_inv: 1.0,
            j1: 0.0,
            j2: 0.0,
        }
    }
    pub fn coupled(&self) -> bool {
        self.j1 * self.j2 != 0.0
    }
    /// (Re κ, Im κ) as duals.
    fn kappa<const N: usize>(&self, w: Dual<N>) -> (Dual<N>, Dual<N>) {
        let c = Dual::<N>::cst;
        if !self.coupled() {
            return (c(0.0), c(0.0));
        }
        let w2 = c(self.omega2 * self.omega2);
        let re_d = w2 - w * w;
        let im_d = c(self.omega2 * self.q2_inv) * w;
        let d = re_d * re_d + im_d * im_d;
        let k = c(self.j1 * self.j2 * self.omega2 * self.omega2);
        (k * re_d / d, -(k * im_d) / d)
    }
    /// A2 and ψ2 of the linear mode for (Ω, A1), eq. (A2).
    pub fn mode2(&self, omega: f64, a1: f64) -> (f64, f64) {
        let re_d = self.omega2 * self.omega2 - omega * omega;
        let im_d = self.omega2 * self.q2_inv * omega;
        let a2 = self.omega2 * self.omega2 * self.j2 * a1 / re_d.hypot(im_d);
        (a2, -(im_d.atan2(re_d)))
    }
    /// Residual of every equation of (algebres) (or (algeb)) at a solution: the largest |lhs − rhs|.
    pub fn residual(&self, phi0: f64, omega: f64, a1: f64) -> f64 {
        let bt = self.beta_tilde;
        let r1 = (1.0 - omega * omega) * a1 + bt * a1.powi(3);
        let r2 = self.q_inv * omega * a1;
        if !self.coupled() {
            return (r1 - self.f0 * phi0.cos())
                .abs()
                .max((r2 - self.f0 * phi0.sin()).abs());
        }
        let (a2, psi2) = self.mode2(omega, a1);
        let w2 = self.omega2 * self.omega2;
        let e1 = r1 - self.f0 * phi0.cos() - self.j1 * a2 * psi2.cos();
        let e2 = r2 - self.f0 * phi0.sin() - self.j1 * a2 * psi2.sin();
        let e3 = (w2 - omega * omega) * a2 * psi2.cos()
            - self.omega2 * self.q2_inv * omega * a2 * psi2.sin()
            - w2 * self.j2 * a1;
        let e4 = (w2 - omega * omega) * a2 * psi2.sin()
            + self.omega2 * self.q2_inv * omega * a2 * psi2.cos();
        // e3, e4 scale with A2 ~ ω2² J2 A1 / |D|: compare them relative to ω2² J2 A1.
        let s = (w2 * self.j2 * a1).abs().max(1.0);
        e1.abs().max(e2.abs()).max(e3.abs() / s).max(e4.abs() / s)
    }
    /// F(φ0, Ω, A) of the reduced equations and its Jacobian.
    pub fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let phi0 = Dual::<3>::var(z[0], 0);
        let w = Dual::<3>::var(z[1], 1);
        let a = Dual::<3>::var(z[2], 2);
        let c = Dual::<3>::cst;
        let (rek, imk) = self.kappa(w);
        let r = c(1.0) - w * w - rek;
        let s = c(self.q_inv) * w - imk;
        let f1 = (r + c(self.beta_tilde) * a * a) * a - c(self.f0) * phi0.cos();
        let f2 = s * a - c(self.f0) * phi0.sin();
        let fv = DVector::from_vec(vec![f1.v, f2.v]);
        let j = DMatrix::from_row_slice(
            2,
            3,
            &[f1.d[0], f1.d[1], f1.d[2], f2.d[0], f2.d[1], f2.d[2]],
        );
        Some((fv, j))
    }
    /// The reduced polynomial P at φ0 in the shifted variable t = Ω − Ω_c, coefficients in
    /// ascending powers of t, and the shift Ω_c (ω2 for the coupled model, whose roots cluster
    /// around Ω = ω2: expanding about it keeps the small coefficients accurate; 0 otherwise).
    pub fn polynomial(&self, phi0: f64) -> (Vec<f64>, f64) {
        let sig = self.f0 * phi0.sin();
        let cc = self.f0 * phi0.cos();
        let bt = self.beta_tilde;
        if !self.coupled() {
            // σ q² Ω²(1 − Ω²) + β̃ σ³ − c q³ Ω³
            let q = self.q_inv;
            return (
                vec![
                    bt * sig.powi(3),
                    0.0,
                    sig * q * q,
                    -cc * q.powi(3),
                    -sig * q * q,
                ],
                0.0,
            );
        }
        let w2 = self.omega2 * self.omega2;
        let jj = self.j1 * self.j2;
        let om = vec![self.omega2, 1.0]; // Ω = ω2 + t
        let u = pmul(&om, &om);
        // u − ω2² = t (2ω2 + t), formed without cancellation.
        let du = vec![0.0, 2.0 * self.omega2, 1.0];
        let d = padd(&pmul(&du, &du), &pscale(&u, w2 * self.q2_inv * self.q2_inv));
        let one_minus_u = padd(&[1.0], &pscale(&u, -1.0));
        // r = (1 − u) d − J1J2ω2²(ω2² − u) = (1 − u) d + J1J2ω2² (u − ω2²)
        let r = padd(&pmul(&one_minus_u, &d), &pscale(&du, jj * w2));
        let s = padd(
            &pscale(&d, self.q_inv),
            &[jj * w2 * self.omega2 * self.q2_inv],
        );
        let s2 = pmul(&s, &s);
        let s3 = pmul(&s2, &s);
        let d3 = pmul(&pmul(&d, &d), &d);
        let om3 = pmul(&u, &om);
        let t1 = pscale(&pmul(&pmul(&u, &r), &s2), sig);
        let t2 = pscale(&d3, bt * sig.powi(3));
        let t3 = pscale(&pmul(&om3, &s3), -cc);
        (padd(&padd(&t1, &t2), &t3), self.omega2)
    }
    /// Every solution (Ω, A) at one φ0 ∈ (0, π), sorted by Ω: polynomial roots, polished.
    pub fn solve(&self, phi0: f64) -> Vec<HbPoint> {
        let sig = self.f0 * phi0.sin();
        if sig <= 0.0 {
            return vec![];
        }
        let (coeffs, shift) = self.polynomial(phi0);
        let mut out: Vec<HbPoint> = Vec::new();
        // Near Ω ≈ ω2 roots cluster (the |D|² factors), and a real root can come out of the
        // eigenvalue solver with a sizeable imaginary part: every nearly real candidate is
        // tried by Newton on the real equations, and duplicates are dropped.
        // The coefficients span many orders of magnitude (the cluster sits where P ~ 1e-16
        // while its leading coefficients are O(1)), so the eigenvalues are also computed for
        // t = ρτ with ρ = 0.03 and 0.003, which resolves the cluster; all candidates are polished.
        let mut cands: Vec<Complex<f64>> = complex_roots(&coeffs);
        if self.coupled() {
            for rho in [0.03f64, 0.003] {
                let scaled: Vec<f64> = coeffs
                    .iter()
                    .enumerate()
                    .map(|(k, c)| c * rho.powi(k as i32))
                    .collect();
                cands.extend(complex_roots(&scaled).into_iter().map(|z| z * rho));
            }
        }
        for t in cands {
            let root = t + shift;
            if root.im.abs() > 0.05 * root.norm() || root.re <= 0.0 {
                continue;
            }
            let w = root.re;
            let s = self.q_inv * w - self.kappa(Dual::<1>::cst(w)).1.v;
            let guess = DVector::from_vec(vec![phi0, w, sig / s]);
            let Some(z) =
                super::continuation::solve_at(&|z: &DVector<f64>| self.eval(z), &guess, 1e-14)
            else {
                continue;
            };
            if !(z[1] > 0.0 && z[2] > 0.0) || self.residual(phi0, z[1], z[2]) > 1e-9 {
                continue;
            }
            if out
                .iter()
                .any(|p| (p.frequency - z[1]).abs() <= 1e-9 * (1.0 + z[1]))
            {
                continue;
            }
            out.push(HbPoint {
                frequency: z[1],
                amplitude: z[2],
            });
        }
        out.sort_by(|a, b| a.frequency.total_cmp(&b.frequency));
        out
    }
    /// The reduced scalar function F(Ω) = R A + β̃ A³ − f0 cos φ0 with A = f0 sin φ0 / S(Ω),
    /// whose sign changes count the solutions (an independent check of `solve`).
    pub fn scan_function(&self, phi0: f64, omega: f64) -> f64 {
        let w = Dual::<1>::cst(omega);
        let (rek, imk) = self.kappa(w);
        let s = self.q_inv * omega - imk.v;
        let a = self.f0 * phi0.sin() / s;
        (1.0 - omega * omega - rek.v) * a + self.beta_tilde * a.powi(3) - self.f0 * phi0.cos()
    }
}

fn padd(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    (0..n)
        .map(|i| a.get(i).copied().unwrap_or(0.0) + b.get(i).copied().unwrap_or(0.0))
        .collect()
}
fn pscale(a: &[f64], s: f64) -> Vec<f64> {
    a.iter().map(|x| x * s).collect()
}
fn pmul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            r[i + j] += x * y;
        }
    }
    r
}

/// Every complex root of Σ c_k z^k (ascending): companion-matrix eigenvalues, then complex Newton.
pub fn complex_roots(c: &[f64]) -> Vec<Complex<f64>> {
    let mut c: Vec<f64> = c.to_vec();
    let big = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    while c.len() > 1 && c.last().unwrap().abs() <= 1e-300_f64.max(big * 1e-18) {
        c.pop();
    }
    let n = c.len() - 1;
    if n == 0 {
        return vec![];
    }
    let lead = c[n];
    let mut m = DMatrix::<f64>::zeros(n, n);
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    for i in 0..n {
        m[(i, n - 1)] = -c[i] / lead;
    }
    let eig = m.complex_eigenvalues();
    eig.iter()
        .map(|&z0| {
            let mut z = z0;
            for _ in 0..30 {
                let (mut p, mut dp) = (Complex::new(0.0, 0.0), Complex::new(0.0, 0.0));
                for &ck in c.iter().rev() {
                    dp = dp * z + p;
                    p = p * z + ck;
                }
                if dp.norm() == 0.0 {
                    break;
                }
                let dz = p / dp;
                z -= dz;
                if dz.norm() <= 1e-15 * (1.0 + z.norm()) {
                    break;
                }
            }
            z
        })
        .collect()
}

/// Real roots of Σ c_k z^k (c ascending), sorted and deduplicated.
pub fn real_roots(c: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = complex_roots(c)
        .into_iter()
        .filter(|z| z.im.abs() <= 1e-7 * (1.0 + z.re.abs()))
        .map(|z| z.re)
        .collect();
    out.sort_by(|a, b| a.total_cmp(b));
    out.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * (1.0 + b.abs()));
    out
}

/// Every (Ω, A) with A > 0, Ω > 0 solving eq. (algeb) for one φ0.
pub fn self_sustained(phi0: f64, f0: f64, q_inv: f64, beta_tilde: f64) -> Vec<HbPoint> {
    PhaseParams::self_sustained(f0, q_inv, beta_tilde).solve(phi0)
}

/// Residuals of eq. (algeb) at (Ω, A).
pub fn residual(p: HbPoint, phi0: f64, f0: f64, q_inv: f64, beta_tilde: f64) -> (f64, f64) {
    let (w, a) = (p.frequency, p.amplitude);
    (
        (1.0 - w * w) * a + beta_tilde * a * a * a - f0 * phi0.cos(),
        q_inv * w * a - f0 * phi0.sin(),
    )
}

/// One row of `analyze hb`.
#[derive(Clone, Debug, PartialEq)]
pub struct HbRow {
    /// φ0 (phase control) or Ω (frequency control).
    pub param: f64,
    pub branch: usize,
    pub frequency: f64,
    pub amplitude: f64,
    pub amplitude2: Option<f64>,
    pub psi2: Option<f64>,
    /// Stable: under phase control from the closed loop's multipliers of the exact orbit this
    /// point converges to, where `loop_stability` has them (the app fills both), else as
    /// `stable_folds` says; forced: the slow flow's verdict.
    pub stable: bool,
    /// The fold heuristic under phase control (the small-φ0 end of a branch stable, stability
    /// changing at each fold); forced: the slow flow's verdict, as `stable`.
    pub stable_folds: bool,
    /// The closed loop's largest non-neutral multiplier modulus and its ln|μ|/T, of the exact
    /// orbit the shooting converges to from this point.
    pub loop_stability: Option<(f64, f64)>,
    pub residual: f64,
    pub fold: bool,
    pub on_grid: bool,
}

/// Lowest φ0 traced internally (the curve is traced over (PHI0_EPS, π − PHI0_EPS) so that the
/// stability inference does not depend on the requested range).
pub const PHI0_EPS: f64 = 1e-3;

fn phase_opts(h_max: f64) -> Opts {
    Opts {
        scale: DVector::from_vec(vec![1.0, 1.0, 1.0]),
        h0: 1e-3,
        h_min: 1e-11,
        h_max,
        max_turn: 0.05,
        lo: PHI0_EPS,
        hi: std::f64::consts::PI - PHI0_EPS,
        tol: 1e-13,
        max_points: 200_000,
    }
}

/// All harmonic-balance branches under phase control for the φ0 values in `grid` (each in
/// (0, π)), with the adaptive points between them. `h_max` bounds the arclength step.
pub fn phase_curves(p: &PhaseParams, grid: &[f64], h_max: f64) -> Vec<HbRow> {
    let opts = phase_opts(h_max);
    // Seeds: the requested values and a coarse internal grid (so every component that crosses
    // either is found, whatever the requested range).
    let n_int = 400;
    let mut seed_grid: Vec<f64> = (0..=n_int)
        .map(|k| opts.lo + (opts.hi - opts.lo) * k as f64 / n_int as f64)
        .filter(|v| grid.iter().all(|g| (g - v).abs() > 1e-9))
        .collect();
    seed_grid.extend_from_slice(grid);
    seed_grid.sort_by(|a, b| a.total_cmp(b));
    seed_grid.dedup();
    let seeds: Vec<DVector<f64>> = seed_grid
        .iter()
        .flat_map(|&phi0| {
            p.solve(phi0)
                .into_iter()
                .map(move |s| DVector::from_vec(vec![phi0, s.frequency, s.amplitude]))
        })
        .collect();
    let f = |z: &DVector<f64>| p.eval(z);
    let f: &Eval = &f;
    let same = |a: &DVector<f64>, b: &DVector<f64>| {
        (a[1] - b[1]).abs() < 1e-7 * (1.0 + a[1].abs())
            && (a[2] - b[2]).abs() < 1e-7 * (1.0 + a[2].abs())
    };
    let comps = components(f, &seeds, &opts, &seed_grid, &same);
    let pts = branches(&comps, opts.lo, &|z| z[1]);
    let (lo, hi) = bounds(grid);
    restrict(pts, lo, hi)
        .into_iter()
        .map(|b: BranchPoint| {
            let (phi0, w, a) = (b.z[0], b.z[1], b.z[2]);
            let (a2, psi2) = if p.coupled() {
                let (a2, psi2) = p.mode2(w, a);
                (Some(a2), Some(psi2))
            } else {
                (None, None)
            };
            HbRow {
                param: phi0,
                branch: b.branch,
                frequency: w,
                amplitude: a,
                amplitude2: a2,
                psi2,
                stable: b.stable,
                stable_folds: b.stable,
                loop_stability: None,
                residual: p.residual(phi0, w, a),
                fold: b.fold,
                on_grid: grid.contains(&phi0),
            }
        })
        .collect()
}

fn bounds(grid: &[f64]) -> (f64, f64) {
    grid.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &g| {
            (l.min(g), h.max(g))
        })
}

/// Parameters of the forced (frequency-controlled) Duffing oscillator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForcedParams {
    pub f0: f64,
    pub q_inv: f64,
    pub beta_tilde: f64,
}

impl ForcedParams {
    /// Every amplitude A > 0 of the response at drive frequency Ω, ascending.
    pub fn solve(&self, omega: f64) -> Vec<f64> {
        let bt = self.beta_tilde;
        let k = 1.0 - omega * omega;
        let qw = self.q_inv * omega;
        let cubic = [-self.f0 * self.f0, k * k + qw * qw, 2.0 * bt * k, bt * bt];
        let mut out: Vec<f64> = real_roots(&cubic)
            .into_iter()
            .filter(|&y| y > 0.0)
            .map(|y| y.sqrt())
            .collect();
        out.sort_by(|a, b| a.total_cmp(b));
        out
    }
    /// G(Ω, A) = A √(K² + Q⁻²Ω²) − f0 and its Jacobian.
    pub fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let w = Dual::<2>::var(z[0], 0);
        let a = Dual::<2>::var(z[1], 1);
        let c = Dual::<2>::cst;
        let k = c(1.0) - w * w + c(self.beta_tilde) * a * a;
        let qw = c(self.q_inv) * w;
        let g = a * (k * k + qw * qw).sqrt() - c(self.f0);
        Some((
            DVector::from_vec(vec![g.v]),
            DMatrix::from_row_slice(1, 2, &[g.d[0], g.d[1]]),
        ))
    }
    /// Lag of the response behind the drive, in (0, π).
    pub fn lag(&self, omega: f64, a: f64) -> f64 {
        let k = 1.0 - omega * omega + self.beta_tilde * a * a;
        (self.q_inv * omega * a).atan2(k * a)
    }
    /// Eigenvalues of the slow-flow Jacobian at the fixed point (Ω, A).
    pub fn slow_flow_eigenvalues(&self, omega: f64, amp: f64) -> [Complex<f64>; 2] {
        let psi = self.lag(omega, amp);
        let (a, b) = (amp * psi.cos(), amp * psi.sin());
        let bt = self.beta_tilde;
        let k = 1.0 - omega * omega + bt * (a * a + b * b);
        let qw = self.q_inv * omega;
        let j = Matrix2::new(
            (2.0 * bt * a * b - qw) / omega,
            (k + 2.0 * bt * b * b) / omega,
            (-k - 2.0 * bt * a * a) / omega,
            (-2.0 * bt * a * b - qw) / omega,
        );
        let e = j.complex_eigenvalues();
        [e[0], e[1]]
    }
    pub fn stable(&self, omega: f64, amp: f64) -> bool {
        self.slow_flow_eigenvalues(omega, amp)
            .iter()
            .all(|e| e.re < 0.0)
    }
    /// Residual of eq. (algeb) with φ0 the lag: |(1 − Ω²)A + β̃A³ − f0 cos ψ|, |Q⁻¹ΩA − f0 sin ψ|
    /// where ψ is the lag at which |force| = f0, i.e. the modulus equation's residual.
    pub fn residual(&self, omega: f64, a: f64) -> f64 {
        let k = 1.0 - omega * omega + self.beta_tilde * a * a;
        ((k * a).hypot(self.q_inv * omega * a) - self.f0).abs()
    }
}

/// All harmonic-balance branches of the forced response for the Ω values in `grid` (> 0).
pub fn forced_curves(p: &ForcedParams, grid: &[f64], h_max: f64) -> Vec<HbRow> {
    let (lo, hi) = bounds(grid);
    let amax = p
        .solve(lo)
        .into_iter()
        .chain(p.solve(hi))
        .fold(1.0f64, f64::max);
    let opts = Opts {
        scale: DVector::from_vec(vec![1.0, amax.max(1.0)]),
        h0: 1e-3,
        h_min: 1e-11,
        h_max,
        max_turn: 0.05,
        lo,
        hi,
        tol: 1e-13,
        max_points: 200_000,
    };
    let seeds: Vec<DVector<f64>> = grid
        .iter()
        .flat_map(|&w| {
            p.solve(w)
                .into_iter()
                .map(move |a| DVector::from_vec(vec![w, a]))
        })
        .collect();
    let f = |z: &DVector<f64>| p.eval(z);
    let f: &Eval = &f;
    let same = |a: &DVector<f64>, b: &DVector<f64>| (a[1] - b[1]).abs() < 1e-7 * (1.0 + a[1].abs());
    let comps = components(f, &seeds, &opts, grid, &same);
    let pts = branches(&comps, lo, &|z| z[0]);
    restrict(pts, lo, hi)
        .into_iter()
        .map(|b| {
            let (w, a) = (b.z[0], b.z[1]);
            let stable = p.stable(w, a);
            HbRow {
                param: w,
                branch: b.branch,
                frequency: w,
                amplitude: a,
                amplitude2: None,
                psi2: None,
                stable,
                stable_folds: stable,
                loop_stability: None,
                residual: p.residual(w, a),
                fold: b.fold,
                on_grid: grid.contains(&w),
            }
        })
        .collect()
}
