//! f64 cosine, sine and two-argument arc tangent from arithmetic alone, for the f64 GPU kernel.
//! Twin of `shaders/real64.wgsl` (same functions, same order of operations).
//!
//! Vulkan's GLSL.std.450 defines `Sin`, `Cos` and `Atan2` for 16- and 32-bit floats only, so the
//! f64 kernel cannot call the WGSL built-ins; it calls these (through `rcos`, `rsin` and `ratan2`,
//! which the f32 kernel maps to the built-ins, see `shaders.rs`). The CPU f64 path keeps libm;
//! this twin exists to test the algorithm against libm (tests/real64.rs: within 2 ulp) and to
//! give the WGSL its constants (`shaders.rs` emits the tables below, so they cannot drift).
//!
//! The method is the classical one (Sun's fdlibm): reduction by the nearest multiple of π/2 with
//! a two-part π/2 (Cody–Waite), then minimax polynomials for sin and cos on [−π/4, π/4]; arc
//! tangent on [0, 1] by reduction about 0 or atan(1/2) and an odd polynomial, then the octant and
//! the quadrant. Accurate for |x| < 2¹⁹·π/2 (k·π/2 exact in the head); the kernels only pass
//! angles within a few π.

// The constants are written as fdlibm prints them (21 digits), so they can be checked against it.
#![allow(clippy::excessive_precision)]

/// sin(r) = r + r·z·(S1 + z·(S2 + … + z·S6)), z = r², |r| ≤ π/4.
pub const SIN_COEF: [f64; 6] = [
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
    2.75573137070700676789e-06,
    -2.50507602534068634195e-08,
    1.58969099521155010221e-10,
];

/// cos(r) = 1 − z/2 + z²·(C1 + z·(C2 + … + z·C6)), z = r², |r| ≤ π/4.
pub const COS_COEF: [f64; 6] = [
    4.16666666666666019037e-02,
    -1.38888888888741095749e-03,
    2.48015872894767294178e-05,
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
];

/// atan(x) = x − x·(z·(A0 + w·(A2 + …)) + w·(A1 + w·(A3 + …))), z = x², w = z², |x| < 7/16.
pub const ATAN_COEF: [f64; 11] = [
    3.33333333333329318027e-01,
    -1.99999999998764832476e-01,
    1.42857142725034663711e-01,
    -1.11111104054623557880e-01,
    9.09088713343650656196e-02,
    -7.69187620504482999495e-02,
    6.66107313738753120669e-02,
    -5.83357013379057348645e-02,
    4.97687799461593236017e-02,
    -3.65315727442169155270e-02,
    1.62858201153657823623e-02,
];

/// atan(1/2) and atan(1), each as head + tail.
pub const ATAN_HI: [f64; 2] = [4.63647609000806093515e-01, std::f64::consts::FRAC_PI_4];
pub const ATAN_LO: [f64; 2] = [2.26987774529616870924e-17, 3.06161699786838301793e-17];

/// π/2 for the reduction: a 33-bit head (k·head is exact for |k| < 2²⁰) and the rest.
pub const RED_PIO2_HI: f64 = 1.57079632673412561417e+00;
pub const RED_PIO2_LO: f64 = 6.07710050650619224932e-11;
/// 2/π.
pub const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
/// π/2 and π as the nearest double plus the rest.
pub const PIO2_HI: f64 = std::f64::consts::FRAC_PI_2;
pub const PIO2_LO: f64 = 6.12323399573676603587e-17;
pub const PI_HI: f64 = std::f64::consts::PI;
pub const PI_LO: f64 = 1.22464679914735317723e-16;

/// x = q·π/2 + r with |r| ≤ π/4 (about), q taken mod 4.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reduced {
    pub r: f64,
    pub q: i32,
}

/// Reduces x by the nearest multiple of π/2.
pub fn rem_pio2(x: f64) -> Reduced {
    let k = (x * TWO_OVER_PI + 0.5).floor();
    let r = (x - k * RED_PIO2_HI) - k * RED_PIO2_LO;
    Reduced {
        r,
        q: (k as i32) & 3,
    }
}

/// sin(r) for |r| ≤ π/4.
pub fn sin_kernel(r: f64) -> f64 {
    let s = &SIN_COEF;
    let z = r * r;
    let p = s[0] + z * (s[1] + z * (s[2] + z * (s[3] + z * (s[4] + z * s[5]))));
    r + r * z * p
}

/// cos(r) for |r| ≤ π/4: 1 − z/2 is formed exactly in two parts, then the polynomial's share.
pub fn cos_kernel(r: f64) -> f64 {
    let c = &COS_COEF;
    let z = r * r;
    let p = z * (c[0] + z * (c[1] + z * (c[2] + z * (c[3] + z * (c[4] + z * c[5])))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + z * p)
}

/// cos(x).
pub fn cos64(x: f64) -> f64 {
    let d = rem_pio2(x);
    match d.q {
        0 => cos_kernel(d.r),
        1 => -sin_kernel(d.r),
        2 => -cos_kernel(d.r),
        _ => sin_kernel(d.r),
    }
}

/// sin(x).
pub fn sin64(x: f64) -> f64 {
    let d = rem_pio2(x);
    match d.q {
        0 => sin_kernel(d.r),
        1 => cos_kernel(d.r),
        2 => -sin_kernel(d.r),
        _ => -cos_kernel(d.r),
    }
}

/// atan(t) for 0 ≤ t ≤ 1.
pub fn atan_unit(t: f64) -> f64 {
    let a = &ATAN_COEF;
    let mut x = t;
    let mut id = -1;
    if t >= 0.4375 {
        if t < 0.6875 {
            id = 0;
            x = (2.0 * t - 1.0) / (2.0 + t);
        } else {
            id = 1;
            x = (t - 1.0) / (t + 1.0);
        }
    }
    let z = x * x;
    let w = z * z;
    let s1 = z * (a[0] + w * (a[2] + w * (a[4] + w * (a[6] + w * (a[8] + w * a[10])))));
    let s2 = w * (a[1] + w * (a[3] + w * (a[5] + w * (a[7] + w * a[9]))));
    if id < 0 {
        x - x * (s1 + s2)
    } else {
        let k = id as usize;
        ATAN_HI[k] - ((x * (s1 + s2) - ATAN_LO[k]) - x)
    }
}

/// atan2(y, x) in [−π, π]; (0, 0) gives 0 and (0, x < 0) gives π (the sign of a zero is not
/// looked at; the kernel wraps the result, so ±π are the same to it).
pub fn atan2_64(y: f64, x: f64) -> f64 {
    let ax = x.abs();
    let ay = y.abs();
    if ay == 0.0 {
        return if x < 0.0 { PI_HI } else { 0.0 };
    }
    let swap = ay > ax;
    let t = if swap { ax / ay } else { ay / ax };
    let mut a = atan_unit(t);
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
