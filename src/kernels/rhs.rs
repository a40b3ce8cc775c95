//! Right-hand sides of the three models (accelerations). Twin of `shaders/rhs.wgsl`.
//!
//! - forced and self-sustained: ẍ = f0 c − Q⁻¹ẋ − αx − βx³, with c = cos(Ωt) or cos(φ(t) + φ0);
//! - coupled, eqs. (adim1)–(adim2): ẍ1 = f0 c − Q1⁻¹ẋ1 − αx1 − βx1³ + J1 x2 and
//!   ẍ2 = ω2² (J2 x1 − x2) − ω2 Q2⁻¹ ẋ2 (eq. (adim2) multiplied by ω2²).
//!
//! For the forced and self-sustained models J1 = 0 and x2 stays 0, so `accel1` serves all three.
//!
//! Products that meet a sum are fused (`Num::fma`, WGSL `fma`), in the same order in both twins,
//! in the accelerations; the linearisations (`daccel1`, `daccel2`) are not: fused, they cost the
//! CPU lanes loop with a tangent its vectorisation (`--lyapunov` about 2.5× slower than unfused).

use super::real::Num;

/// Per-trajectory parameters as the kernels see them (SoA fields in `layout::PARAM_FIELDS`).
#[derive(Clone, Copy, Debug)]
pub struct TrajParams<F> {
    pub phi0: F,
    pub f0: F,
    pub omega_drive: F,
    pub alpha: F,
    pub q_inv: F,
    pub beta: F,
    pub omega2: F,
    pub q2_inv: F,
    pub j1: F,
    pub j2: F,
}

/// ẍ1 = f0·drive_c − Q⁻¹ v − α x − β x³ + J1 x2, where `drive_c` is the cosine of the force's phase;
/// fused as f0·drive_c + (J1 x2 − Q⁻¹ v) − (α + β x²)·x, the x and v chains side by side.
#[inline(always)]
pub fn accel1<F: Num>(p: &TrajParams<F>, x: F, v: F, x2: F, drive_c: F) -> F {
    let rest = p.f0.fma(drive_c, (-p.q_inv).fma(v, p.j1 * x2));
    (-x).fma(p.beta.fma(x * x, p.alpha), rest)
}

/// ẍ2 = ω2² (J2 x1 − x2) − ω2 Q2⁻¹ v2.
#[inline(always)]
pub fn accel2<F: Num>(p: &TrajParams<F>, x1: F, x2: F, v2: F) -> F {
    (p.omega2 * p.omega2).fma(p.j2.fma(x1, -x2), -(p.omega2 * p.q2_inv) * v2)
}

/// The linearisation of `accel1` at (x, ·): δẍ1 = −Q⁻¹ δv − (α + 3βx²) δx + J1 δx2 (the force
/// is a given function of time here: the variational equations of the open loop).
#[inline(always)]
pub fn daccel1<F: Num>(p: &TrajParams<F>, x: F, dx: F, dv: F, dx2: F) -> F {
    let three = super::real::c::<F>(3.0);
    -(p.q_inv * dv) - (p.alpha + three * p.beta * x * x) * dx + p.j1 * dx2
}

/// The linearisation of `accel2`: δẍ2 = ω2² (J2 δx1 − δx2) − ω2 Q2⁻¹ δv2.
#[inline(always)]
pub fn daccel2<F: Num>(p: &TrajParams<F>, dx1: F, dx2: F, dv2: F) -> F {
    p.omega2 * p.omega2 * (p.j2 * dx1 - dx2) - p.omega2 * p.q2_inv * dv2
}
