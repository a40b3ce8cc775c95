//! The float types the CPU twins are generic over.
//!
//! Every kernel twin in `src/kernels/` is written once: the arithmetic-only parts (`rhs.rs`,
//! `stepper.rs`) against [`Num`], the rest against [`Real`], so the same code runs as the f32
//! mirror of the WGSL kernels (to check the GPU), as f64 (the numerical reference), and — for the
//! arithmetic-only parts — on SIMD lanes ([`Lanes`]: one trajectory per lane, plain arrays that
//! the compiler vectorises). No WGSL twin: the WGSL uses `alias real` (f32 or f64, see
//! `shaders.rs`), and its f64 cos/sin/atan2 have their own twin, `real64.rs`.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Arithmetic only: what the equations of motion and the RK steps need.
pub trait Num:
    Copy
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// The constant `v` in this type (every lane, for `Lanes`).
    fn cst(v: f64) -> Self;
    /// self·b + c with one rounding (WGSL `fma`; `mul_add`, one instruction on the x86-64-v3
    /// build, libm's exact `fmaf`/`fma` on a CPU without FMA).
    fn fma(self, b: Self, c: Self) -> Self;
}

/// Which float a [`Real`] is, for the paths that differ by precision (lane counts, which
/// kernel a GPU ensemble compiled).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Width {
    F32,
    F64,
}

/// A real scalar: f32 or f64. Methods are named after the WGSL built-ins they mirror.
pub trait Real: Num + Debug + PartialOrd {
    /// Name used in metadata and messages (`"f32"` or `"f64"`).
    const NAME: &'static str;
    /// The type as a value, to choose precision-dependent paths by.
    const WIDTH: Width;
    /// Below this, a fitted squared amplitude counts as zero (no defined phase).
    const TINY: Self;
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        Self::cst(v)
    }
    fn to_f64(self) -> f64;
    fn cos(self) -> Self;
    fn sin(self) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn atan2(self, x: Self) -> Self;
    /// cos, sin and atan2 as the phase fit's slot boundaries (`phase_fit::fit_push`) take them:
    /// in f32 the GPU kernel's own, `kernels::real32`'s (Cephes, for |x| < 2¹⁶·π/2; what the
    /// f32 WGSL's `rcos`, `rsin`, `ratan2` compute), so that path is the same arithmetic on
    /// both backends, and its atan2 shorter than libm's on the CPU; in f64 libm's, the
    /// reference (the f64 WGSL has `real64.rs`, within an ulp of it).
    fn kcos(self) -> Self;
    fn ksin(self) -> Self;
    fn katan2(self, x: Self) -> Self;
    fn floor(self) -> Self;
    fn is_finite(self) -> bool;
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        if o < self {
            o
        } else {
            self
        }
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if o > self {
            o
        } else {
            self
        }
    }
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
}

macro_rules! impl_real {
    ($t:ty, $name:expr, $width:expr, $tiny:expr, $kcos:path, $ksin:path, $katan2:path) => {
        impl Num for $t {
            #[inline(always)]
            fn cst(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn fma(self, b: Self, c: Self) -> Self {
                <$t>::mul_add(self, b, c)
            }
        }
        impl Real for $t {
            const NAME: &'static str = $name;
            const WIDTH: Width = $width;
            const TINY: Self = $tiny;
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn cos(self) -> Self {
                <$t>::cos(self)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                <$t>::sin(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn atan2(self, x: Self) -> Self {
                <$t>::atan2(self, x)
            }
            #[inline(always)]
            fn kcos(self) -> Self {
                $kcos(self)
            }
            #[inline(always)]
            fn ksin(self) -> Self {
                $ksin(self)
            }
            #[inline(always)]
            fn katan2(self, x: Self) -> Self {
                $katan2(self, x)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                <$t>::floor(self)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}

use super::real32::{atan2_32, cos32, sin32};
impl_real!(f32, "f32", Width::F32, 1.0e-24, cos32, sin32, atan2_32);
impl_real!(
    f64,
    "f64",
    Width::F64,
    1.0e-60,
    f64::cos,
    f64::sin,
    f64::atan2
);

/// Shorthand for a constant in the kernel's float type.
#[inline(always)]
pub fn c<F: Num>(v: f64) -> F {
    F::cst(v)
}

/// `L` trajectories side by side, one per lane; every operation is lane-wise over a plain array,
/// which the compiler turns into SIMD instructions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes<T, const L: usize>(pub [T; L]);

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt, $tra:ident, $fa:ident, $opa:tt) => {
        impl<T: Real, const L: usize> $tr for Lanes<T, L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self.0;
                for l in 0..L {
                    r[l] = self.0[l] $op o.0[l];
                }
                Lanes(r)
            }
        }
        impl<T: Real, const L: usize> $tra for Lanes<T, L> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                for l in 0..L {
                    self.0[l] $opa o.0[l];
                }
            }
        }
    };
}
lane_op!(Add, add, +, AddAssign, add_assign, +=);
lane_op!(Sub, sub, -, SubAssign, sub_assign, -=);
lane_op!(Mul, mul, *, MulAssign, mul_assign, *=);

impl<T: Real, const L: usize> Div for Lanes<T, L> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let mut r = self.0;
        for l in 0..L {
            r[l] = self.0[l] / o.0[l];
        }
        Lanes(r)
    }
}

impl<T: Real, const L: usize> Neg for Lanes<T, L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut r = self.0;
        for l in 0..L {
            r[l] = -self.0[l];
        }
        Lanes(r)
    }
}

impl<T: Real, const L: usize> Num for Lanes<T, L> {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Lanes([T::from_f64(v); L])
    }
    #[inline(always)]
    fn fma(self, b: Self, c: Self) -> Self {
        let mut r = self.0;
        for l in 0..L {
            r[l] = self.0[l].fma(b.0[l], c.0[l]);
        }
        Lanes(r)
    }
}
