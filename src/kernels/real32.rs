//! f32 cosine, sine and two-argument arc tangent from arithmetic alone, for the f32 GPU kernel.
//! Twin of `shaders/real32.wgsl` (same functions, same order of operations).
//!
//! Vulkan bounds the built-in `Sin` and `Cos` only absolutely (2⁻¹¹ on [−π, π]) and `Atan2` in
//! thousands of ulp, so a driver may use coarse approximations; lavapipe's moved the f32 kernel's
//! amplitudes by up to 3e-5 on the Fig. 2 set where the CPU twin is within 8e-6 of the exact
//! orbits (docs/backends.md). The f32 kernel calls these instead (through `rcos`, `rsin`,
//! `ratan2`, see `shaders.rs`); the CPU f32 path keeps libm except at the phase fit's slot
//! boundaries, which call these too (`Real::kcos`, `ksin`, `katan2`). This twin tests the algorithm
//! against libm (tests/real32.rs: within 2 ulp, or 2⁻²⁴ absolute near a zero) and gives the WGSL
//! its constants (`shaders.rs` emits the tables below, so they cannot drift).
//!
//! The method is Cephes' single-precision one: reduction by the nearest multiple of π/2 with a
//! three-part π/2 (Cody–Waite; the head has 8 bits, so k·head is exact for |k| < 2¹⁶), then
//! minimax polynomials for sin and cos on [−π/4, π/4]; arc tangent on [0, 1] about 0 or about
//! π/4 (t > tan π/8) and an odd polynomial, then the octant and the quadrant. Accurate for
//! |x| < 2¹⁶·π/2; the kernels pass angles within a few π.

// The constants are written as Cephes prints them, so they can be checked against it.
#![allow(clippy::excessive_precision)]

/// sin(r) = r + r·z·(S1 + z·(S2 + z·S3)), z = r², |r| ≤ π/4.
pub const SIN_COEF: [f32; 3] = [-1.6666654611e-1, 8.3321608736e-3, -1.9515295891e-4];

/// cos(r) = (1 − z/2) + z²·(C1 + z·(C2 + z·C3)), z = r², |r| ≤ π/4.
pub const COS_COEF: [f32; 3] = [
    4.166664568298827e-2,
    -1.388731625493765e-3,
    2.443315711809948e-5,
];

/// atan(x) = x + x·z·(((A0·z + A1)·z + A2)·z + A3), z = x², |x| ≤ tan π/8.
pub const ATAN_COEF: [f32; 4] = [
    8.05374449538e-2,
    -1.38776856032e-1,
    1.99777106478e-1,
    -3.33329491539e-1,
];

/// π/2 in three parts for the reduction: an 8-bit head, then the next bits, then the rest.
pub const RED_PIO2: [f32; 3] = [1.5703125, 4.837512969970703125e-4, 7.54978995489188216e-8];
/// 2/π.
pub const TWO_OVER_PI: f32 = std::f32::consts::FRAC_2_PI;
/// tan(π/8), where the arc tangent's reduction about π/4 starts.
pub const TAN_PI8: f32 = 0.414_213_56;
/// π/4, π/2, π as the nearest f32 plus the rest.
pub const PIO4_HI: f32 = std::f32::consts::FRAC_PI_4;
pub const PIO4_LO: f32 = -2.185_569_5e-8;
pub const PIO2_HI: f32 = std::f32::consts::FRAC_PI_2;
pub const PIO2_LO: f32 = -4.371_139e-8;
pub const PI_HI: f32 = std::f32::consts::PI;
pub const PI_LO: f32 = -8.742_278e-8;

/// x = q·π/2 + r with |r| ≤ π/4 (about), q taken mod 4.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reduced32 {
    pub r: f32,
    pub q: i32,
}

/// Reduces x by the nearest multiple of π/2.
#[inline]
pub fn rem_pio2_32(x: f32) -> Reduced32 {
    let k = (x * TWO_OVER_PI + 0.5).floor();
    let r = ((x - k * RED_PIO2[0]) - k * RED_PIO2[1]) - k * RED_PIO2[2];
    Reduced32 {
        r,
        q: (k as i32) & 3,
    }
}

/// sin(r), |r| ≤ π/4.
#[inline]
pub fn sin_kernel32(r: f32) -> f32 {
    let s = &SIN_COEF;
    let z = r * r;
    r + r * z * (s[0] + z * (s[1] + z * s[2]))
}

/// cos(r), |r| ≤ π/4.
#[inline]
pub fn cos_kernel32(r: f32) -> f32 {
    let c = &COS_COEF;
    let z = r * r;
    (1.0 - 0.5 * z) + z * z * (c[0] + z * (c[1] + z * c[2]))
}

/// cos(x).
#[inline]
pub fn cos32(x: f32) -> f32 {
    let d = rem_pio2_32(x);
    match d.q {
        0 => cos_kernel32(d.r),
        1 => -sin_kernel32(d.r),
        2 => -cos_kernel32(d.r),
        _ => sin_kernel32(d.r),
    }
}

/// sin(x).
#[inline]
pub fn sin32(x: f32) -> f32 {
    let d = rem_pio2_32(x);
    match d.q {
        0 => sin_kernel32(d.r),
        1 => cos_kernel32(d.r),
        2 => -sin_kernel32(d.r),
        _ => -cos_kernel32(d.r),
    }
}

/// atan(t) for 0 ≤ t ≤ 1.
#[inline]
pub fn atan_unit32(t: f32) -> f32 {
    let a = &ATAN_COEF;
    let mut x = t;
    if t > TAN_PI8 {
        x = (t - 1.0) / (t + 1.0);
    }
    let z = x * x;
    let p = (((a[0] * z + a[1]) * z + a[2]) * z + a[3]) * z;
    if t > TAN_PI8 {
        PIO4_HI + ((x + x * p) + PIO4_LO)
    } else {
        x + x * p
    }
}

/// atan2(y, x) in [−π, π]; (0, 0) gives 0 and (0, x < 0) gives π (the sign of a zero is not
/// looked at; the kernel wraps the result, so ±π are the same to it).
#[inline]
pub fn atan2_32(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let ay = y.abs();
    if ay == 0.0 {
        return if x < 0.0 { PI_HI } else { 0.0 };
    }
    let swap = ay > ax;
    let t = if swap { ax / ay } else { ay / ax };
    let mut a = atan_unit32(t);
    if swap {
        a = (PIO2_HI - a) + PIO2_LO;
    }
    if x < 0.0 {
        a = (PI_HI - a) + PI_LO;
    }
    if y < 0.0 {
        -a
    } else {
        a
    }
}
