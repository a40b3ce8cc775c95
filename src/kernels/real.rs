//! The float type the CPU twins are generic over.
//!
//! Every kernel twin in `src/kernels/` is written once against [`Real`], so the same code runs as
//! the f32 mirror of the WGSL kernels (to check the GPU) and as f64 (the numerical reference).
//! No WGSL twin: WGSL is f32 throughout and uses the built-ins these methods stand for.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real scalar: f32 or f64. Methods are named after the WGSL built-ins they mirror.
pub trait Real:
    Copy
    + Debug
    + PartialOrd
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
    /// Name used in metadata (`"f32"` or `"f64"`).
    const NAME: &'static str;
    /// Below this, a fitted squared amplitude counts as zero (no defined phase).
    const TINY: Self;
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
    fn cos(self) -> Self;
    fn sin(self) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn atan2(self, x: Self) -> Self;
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
    ($t:ty, $name:expr, $tiny:expr) => {
        impl Real for $t {
            const NAME: &'static str = $name;
            const TINY: Self = $tiny;
            #[inline(always)]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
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

impl_real!(f32, "f32", 1.0e-24);
impl_real!(f64, "f64", 1.0e-60);

/// Shorthand for a constant in the kernel's float type.
#[inline(always)]
pub fn c<F: Real>(v: f64) -> F {
    F::from_f64(v)
}
