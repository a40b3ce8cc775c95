//! Forward-mode automatic differentiation: `Dual<N>` carries a value and its N partial
//! derivatives. It implements the kernels' [`Num`] and [`Real`] traits, so the twins of the WGSL
//! are differentiated exactly, with no second copy of the physics: the equations of motion
//! (`kernels::rhs`) for shooting Newton and Floquet multipliers in `analysis::periodic` and the
//! Jacobians of harmonic balance in `analysis::hb`, and the whole f64 ensemble kernel — RK step,
//! phase fit, controller — for the closed loop's Floquet multipliers (`engine::loop_floquet`).
//! No WGSL twin.
//!
//! As a `Real`, comparisons and `floor` act on the value (their derivative is zero, or the
//! branch is the value's), which is the derivative of the kernel's map wherever it is smooth:
//! away from the instants where a slot boundary falls exactly on a step end.

use crate::kernels::real::{Num, Real, Width};
use std::cmp::Ordering;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A value and its gradient with respect to N independent variables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize> {
    pub v: f64,
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A constant (zero gradient).
    #[inline(always)]
    pub fn cst(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }
    /// The independent variable number `i` with value `v`.
    #[inline(always)]
    pub fn var(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Dual { v, d }
    }
    /// f(self) given f(v) and f'(v).
    #[inline(always)]
    fn chain(self, f: f64, df: f64) -> Self {
        let mut d = self.d;
        for x in d.iter_mut() {
            *x *= df;
        }
        Dual { v: f, d }
    }
    #[inline(always)]
    pub fn cos(self) -> Self {
        self.chain(self.v.cos(), -self.v.sin())
    }
    #[inline(always)]
    pub fn sin(self) -> Self {
        self.chain(self.v.sin(), self.v.cos())
    }
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s)
    }
    /// atan2(self, x).
    #[inline(always)]
    pub fn atan2(self, x: Self) -> Self {
        let r2 = self.v * self.v + x.v * x.v;
        let mut d = [0.0; N];
        for (i, di) in d.iter_mut().enumerate() {
            *di = (x.v * self.d[i] - self.v * x.d[i]) / r2;
        }
        Dual {
            v: self.v.atan2(x.v),
            d,
        }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a += b;
        }
        Dual { v: self.v + o.v, d }
    }
}
impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a -= b;
        }
        Dual { v: self.v - o.v, d }
    }
}
impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for (i, di) in d.iter_mut().enumerate() {
            *di = self.d[i] * o.v + self.v * o.d[i];
        }
        Dual { v: self.v * o.v, d }
    }
}
impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.v;
        let q = self.v * inv;
        let mut d = [0.0; N];
        for (i, di) in d.iter_mut().enumerate() {
            *di = (self.d[i] - q * o.d[i]) * inv;
        }
        Dual { v: q, d }
    }
}
impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut d = self.d;
        for x in d.iter_mut() {
            *x = -*x;
        }
        Dual { v: -self.v, d }
    }
}
impl<const N: usize> AddAssign for Dual<N> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<const N: usize> SubAssign for Dual<N> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<const N: usize> MulAssign for Dual<N> {
    #[inline(always)]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}
impl<const N: usize> Num for Dual<N> {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Dual::cst(v)
    }
    /// The value fused as the kernels fuse it; the derivative b·δa + a·δb + δc.
    #[inline(always)]
    fn fma(self, b: Self, c: Self) -> Self {
        let mut d = c.d;
        for (i, di) in d.iter_mut().enumerate() {
            *di += self.d[i] * b.v + self.v * b.d[i];
        }
        Dual {
            v: self.v.mul_add(b.v, c.v),
            d,
        }
    }
}

impl<const N: usize> PartialOrd for Dual<N> {
    /// By value (so `min`, `max` and `clamp` pick the value's branch, with its derivatives).
    #[inline(always)]
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        self.v.partial_cmp(&o.v)
    }
}

impl<const N: usize> Real for Dual<N> {
    const NAME: &'static str = "f64";
    const WIDTH: Width = Width::F64;
    const TINY: Self = Dual {
        v: 1.0e-60,
        d: [0.0; N],
    };
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.v
    }
    #[inline(always)]
    fn cos(self) -> Self {
        Dual::cos(self)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        Dual::sin(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Dual::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        if self.v < 0.0 {
            -self
        } else {
            self
        }
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        Dual::atan2(self, x)
    }
    /// The value is an f64, whose kernel functions are libm's: the same as `cos`, `sin`, `atan2`.
    #[inline(always)]
    fn kcos(self) -> Self {
        Dual::cos(self)
    }
    #[inline(always)]
    fn ksin(self) -> Self {
        Dual::sin(self)
    }
    #[inline(always)]
    fn katan2(self, x: Self) -> Self {
        Dual::atan2(self, x)
    }
    /// Piecewise constant: the derivative is zero.
    #[inline(always)]
    fn floor(self) -> Self {
        Dual::cst(self.v.floor())
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        self.v.is_finite() && self.d.iter().all(|d| d.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_closed_forms() {
        let x = Dual::<2>::var(0.7, 0);
        let y = Dual::<2>::var(-1.3, 1);
        let f = (x * y).sin() / (x * x + y * y).sqrt() + y.atan2(x);
        // Central differences of the same expression in f64.
        let g = |a: f64, b: f64| (a * b).sin() / (a * a + b * b).sqrt() + b.atan2(a);
        let h = 1e-6;
        let dx = (g(0.7 + h, -1.3) - g(0.7 - h, -1.3)) / (2.0 * h);
        let dy = (g(0.7, -1.3 + h) - g(0.7, -1.3 - h)) / (2.0 * h);
        assert!((f.v - g(0.7, -1.3)).abs() < 1e-15);
        assert!((f.d[0] - dx).abs() < 1e-8, "{} {}", f.d[0], dx);
        assert!((f.d[1] - dy).abs() < 1e-8, "{} {}", f.d[1], dy);
    }

    #[test]
    fn real_methods_follow_the_value() {
        let x = Dual::<1>::var(-2.5, 0);
        let y = Dual::<1>::var(0.25, 0);
        assert_eq!(Real::abs(x).d[0], -1.0);
        assert_eq!(Real::floor(x).v, -3.0);
        assert_eq!(Real::floor(x).d[0], 0.0);
        // clamp picks the bound's branch (a constant) or the value's.
        let lo = Dual::<1>::cst(0.5);
        let hi = Dual::<1>::cst(1.0);
        assert_eq!(y.clamp(lo, hi), lo);
        assert_eq!(Dual::<1>::var(0.75, 0).clamp(lo, hi).d[0], 1.0);
        assert!(x < y && y.max(x) == y);
    }
}
