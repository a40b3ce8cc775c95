//! One time step of the equations of motion. Twin of `shaders/stepper.wgsl`.
//!
//! The force's phase is linear in time within a step (it advances at the drive rate ω: Ω for the
//! forced model, Ω̂ for the self-sustained ones), so its cosine at the stage times is obtained by
//! rotating the phasor (cd, sd) = (cos ψ, sin ψ) by (rc, rs) = (cos ωdt/2, sin ωdt/2): no `cos`
//! on the hot path.
//!
//! Products that meet a sum are fused (`Num::fma`, WGSL `fma`), in the same order in both twins:
//! the rotations, the `axpy` updates and RK4's weighted sum.
//!
//! RK4 (classical, order 4):          RK2 (explicit midpoint, order 2):
//! ```text
//!   0  |                              0   |
//!  1/2 | 1/2                         1/2  | 1/2
//!  1/2 |  0   1/2                    -----+---------
//!   1  |  0    0    1                     |  0    1
//!  ----+--------------------
//!      | 1/6  1/3  1/3  1/6
//! ```

use super::real::{c, Num};
use super::rhs::{accel1, accel2, daccel1, daccel2, TrajParams};

/// State of the mechanical degrees of freedom (x, v, x2, v2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mech<F> {
    pub x: F,
    pub v: F,
    pub x2: F,
    pub v2: F,
}

/// Rotates the phasor (cd, sd) by the angle whose (cos, sin) is (rc, rs).
#[inline(always)]
pub fn rotate<F: Num>(cd: F, sd: F, rc: F, rs: F) -> (F, F) {
    (cd.fma(rc, -(sd * rs)), sd.fma(rc, cd * rs))
}

/// The phasor a full step later, re-normalised to unit length by one Newton step.
#[inline(always)]
pub fn advance_phasor<F: Num>(cd: F, sd: F, rc: F, rs: F) -> (F, F) {
    let (ch, sh) = rotate(cd, sd, rc, rs);
    let (c1, s1) = rotate(ch, sh, rc, rs);
    // (3 − |p|²)/2 as 1.5 − |p|²/2 in one fused step: the same bits, halving being exact.
    let g = c1.fma(c1, s1 * s1).fma(c::<F>(-0.5), c::<F>(1.5));
    (c1 * g, s1 * g)
}

/// Derivative of the mechanical state with the force cosine `dc` at the stage time.
#[inline(always)]
pub fn deriv<F: Num>(p: &TrajParams<F>, coupled: bool, m: Mech<F>, dc: F) -> Mech<F> {
    let a1 = accel1(p, m.x, m.v, m.x2, dc);
    let a2 = if coupled {
        accel2(p, m.x, m.x2, m.v2)
    } else {
        c(0.0)
    };
    Mech {
        x: m.v,
        v: a1,
        x2: m.v2,
        v2: a2,
    }
}

/// m + h·k (fused), componentwise; without the linear mode (x2 ≡ v2 ≡ 0 there) x2 and v2 are carried
/// unchanged, which is the same value without the arithmetic.
#[inline(always)]
pub fn axpy<F: Num>(coupled: bool, m: Mech<F>, h: F, k: Mech<F>) -> Mech<F> {
    let (x2, v2) = if coupled {
        (h.fma(k.x2, m.x2), h.fma(k.v2, m.v2))
    } else {
        (m.x2, m.v2)
    };
    Mech {
        x: h.fma(k.x, m.x),
        v: h.fma(k.v, m.v),
        x2,
        v2,
    }
}

/// RK4's weighted sum m + w·(k1 + 2(k2 + k3) + k4), w = dt/6, componentwise (k1 + 2s fused is
/// the same value, 2s being exact; k4, the last to be ready, added last); without the linear
/// mode x2 and v2 are carried unchanged.
#[inline(always)]
pub fn rk4_combine<F: Num>(
    coupled: bool,
    m: Mech<F>,
    w: F,
    k1: Mech<F>,
    k2: Mech<F>,
    k3: Mech<F>,
    k4: Mech<F>,
) -> Mech<F> {
    let two = c::<F>(2.0);
    let (x2, v2) = if coupled {
        (
            w.fma(two.fma(k2.x2 + k3.x2, k1.x2) + k4.x2, m.x2),
            w.fma(two.fma(k2.v2 + k3.v2, k1.v2) + k4.v2, m.v2),
        )
    } else {
        (m.x2, m.v2)
    };
    Mech {
        x: w.fma(two.fma(k2.x + k3.x, k1.x) + k4.x, m.x),
        v: w.fma(two.fma(k2.v + k3.v, k1.v) + k4.v, m.v),
        x2,
        v2,
    }
}

/// Classical RK4 step of length dt; the force cosine is `c0` at t, `ch` at t + dt/2, `c1` at t + dt.
#[inline(always)]
pub fn rk4_step<F: Num>(
    p: &TrajParams<F>,
    coupled: bool,
    dt: F,
    m: Mech<F>,
    c0: F,
    ch: F,
    c1: F,
) -> Mech<F> {
    let half = dt * c::<F>(0.5);
    let k1 = deriv(p, coupled, m, c0);
    let k2 = deriv(p, coupled, axpy(coupled, m, half, k1), ch);
    let k3 = deriv(p, coupled, axpy(coupled, m, half, k2), ch);
    let k4 = deriv(p, coupled, axpy(coupled, m, dt, k3), c1);
    rk4_combine(coupled, m, dt * c::<F>(1.0 / 6.0), k1, k2, k3, k4)
}

/// Explicit midpoint RK2 step of length dt (the paper's second-order Runge–Kutta).
#[inline(always)]
pub fn rk2_step<F: Num>(
    p: &TrajParams<F>,
    coupled: bool,
    dt: F,
    m: Mech<F>,
    c0: F,
    ch: F,
) -> Mech<F> {
    let half = dt * c::<F>(0.5);
    let k1 = deriv(p, coupled, m, c0);
    let k2 = deriv(p, coupled, axpy(coupled, m, half, k1), ch);
    axpy(coupled, m, dt, k2)
}

/// One step of the mechanical state and of the force phasor: the scheme's step with the force
/// cosine at the stage times, then the phasor a full step later. Arithmetic only, so it also runs
/// on SIMD lanes (`real::Lanes`, the CPU backend's hot loop).
#[inline(always)]
pub fn step_mech<F: Num>(
    p: &TrajParams<F>,
    coupled: bool,
    rk4: bool,
    dt: F,
    m0: Mech<F>,
    cd0: F,
    sd0: F,
    rc: F,
    rs: F,
) -> (Mech<F>, F, F) {
    let (ch, sh) = rotate(cd0, sd0, rc, rs);
    let m1 = if rk4 {
        let (c1, _) = rotate(ch, sh, rc, rs);
        rk4_step(p, coupled, dt, m0, cd0, ch, c1)
    } else {
        rk2_step(p, coupled, dt, m0, cd0, ch)
    };
    let (cd1, sd1) = advance_phasor(cd0, sd0, rc, rs);
    (m1, cd1, sd1)
}

/// The variational right-hand side: J(m)·d, the derivative of `deriv` at `m` along `d`.
#[inline(always)]
pub fn tangent_deriv<F: Num>(p: &TrajParams<F>, coupled: bool, m: Mech<F>, d: Mech<F>) -> Mech<F> {
    let a1 = daccel1(p, m.x, d.x, d.v, d.x2);
    let a2 = if coupled {
        daccel2(p, d.x, d.x2, d.v2)
    } else {
        c(0.0)
    };
    Mech {
        x: d.v,
        v: a1,
        x2: d.v2,
        v2: a2,
    }
}

/// The tangent `d0` at `m0` carried through the step `step_mech` takes: the exact derivative
/// of the RK map (stage by stage, the stages recomputed), so it is the variational equations
/// integrated by the same scheme. The force cosines are those of `step_mech`.
#[inline(always)]
pub fn step_tangent<F: Num>(
    p: &TrajParams<F>,
    coupled: bool,
    rk4: bool,
    dt: F,
    m0: Mech<F>,
    d0: Mech<F>,
    cd0: F,
    sd0: F,
    rc: F,
    rs: F,
) -> Mech<F> {
    let half = dt * c::<F>(0.5);
    let (ch, _) = rotate(cd0, sd0, rc, rs);
    let k1 = deriv(p, coupled, m0, cd0);
    let t1 = tangent_deriv(p, coupled, m0, d0);
    let ma = axpy(coupled, m0, half, k1);
    let da = axpy(coupled, d0, half, t1);
    let t2 = tangent_deriv(p, coupled, ma, da);
    if !rk4 {
        return axpy(coupled, d0, dt, t2);
    }
    let k2 = deriv(p, coupled, ma, ch);
    let mb = axpy(coupled, m0, half, k2);
    let db = axpy(coupled, d0, half, t2);
    let t3 = tangent_deriv(p, coupled, mb, db);
    let k3 = deriv(p, coupled, mb, ch);
    let mc = axpy(coupled, m0, dt, k3);
    let dc = axpy(coupled, d0, dt, t3);
    let t4 = tangent_deriv(p, coupled, mc, dc);
    rk4_combine(coupled, d0, dt * c::<F>(1.0 / 6.0), t1, t2, t3, t4)
}
