//! The f64 kernel's cos, sin and atan2 (`kernels::real64`, twin of shaders/real64.wgsl) against
//! libm: within 2 ulp over the angles the kernel passes (a few π) and beyond, and atan2 in every
//! quadrant, at the axes and over 40 orders of magnitude of |y/x|.

use duffsweep::kernels::real64::{atan2_64, cos64, sin64};

/// Distance in units in the last place of `b`, the larger of the two ulps when they differ.
fn ulps(a: f64, b: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    let ulp = |v: f64| {
        let v = v.abs().max(f64::MIN_POSITIVE);
        f64::from_bits(v.to_bits() + 1) - v
    };
    (a - b).abs() / ulp(a).max(ulp(b))
}

/// A reproducible uniform sequence in [0, 1) (SplitMix64).
fn uniforms(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}

#[test]
fn cos_and_sin_are_within_2_ulp_of_libm() {
    let mut xs: Vec<f64> = uniforms(200_000, 1)
        .iter()
        .map(|u| (u - 0.5) * 8.0 * std::f64::consts::PI)
        .collect();
    // Small angles (the per-step rotation ω·dt/2) and the reduction's boundaries.
    xs.extend(uniforms(20_000, 2).iter().map(|u| u * 1e-3));
    xs.extend([0.0, 1e-300, 1e-8, std::f64::consts::FRAC_PI_4, 1e4, -1e5]);
    for k in -8..=8 {
        let b = k as f64 * std::f64::consts::FRAC_PI_4;
        xs.extend([b, b.next_up(), b.next_down()]);
    }
    let (mut wc, mut ws) = (0.0f64, 0.0f64);
    for &x in &xs {
        let (c, s) = (cos64(x), sin64(x));
        // Near a zero of the function the absolute error is what the kernel sees; measure the
        // ulp of the result against 1e-16 absolute there.
        let ec = ulps(c, x.cos()).min((c - x.cos()).abs() / 1.2e-16);
        let es = ulps(s, x.sin()).min((s - x.sin()).abs() / 1.2e-16);
        assert!(
            ec <= 2.0,
            "cos({x:e}) = {c:e}, libm {:e} ({ec} ulp)",
            x.cos()
        );
        assert!(
            es <= 2.0,
            "sin({x:e}) = {s:e}, libm {:e} ({es} ulp)",
            x.sin()
        );
        wc = wc.max(ec);
        ws = ws.max(es);
    }
    eprintln!(
        "cos64: worst {wc} ulp, sin64: worst {ws} ulp over {} angles",
        xs.len()
    );
}

#[test]
fn atan2_is_within_2_ulp_of_libm_in_every_quadrant() {
    let u = uniforms(400_000, 3);
    let mut pairs: Vec<(f64, f64)> = u
        .chunks(2)
        .map(|p| {
            let r = 10f64.powf((p[0] - 0.5) * 40.0);
            let th = (p[1] - 0.5) * 2.0 * std::f64::consts::PI;
            (r * th.sin(), th.cos())
        })
        .collect();
    for (y, x) in [
        (0.0, 1.0),
        (0.0, -1.0),
        (1.0, 0.0),
        (-1.0, 0.0),
        (1.0, 1.0),
        (-1.0, -1.0),
        (0.4375, 1.0),
        (0.6875, 1.0),
        (1e-300, 1.0),
        (1.0, 1e-300),
        (3.0, -4.0),
    ] {
        pairs.push((y, x));
    }
    let mut worst = 0.0f64;
    for &(y, x) in &pairs {
        let a = atan2_64(y, x);
        let e = ulps(a, y.atan2(x));
        assert!(
            e <= 2.0,
            "atan2({y:e}, {x:e}) = {a:e}, libm {:e} ({e} ulp)",
            y.atan2(x)
        );
        worst = worst.max(e);
    }
    assert_eq!(atan2_64(0.0, 0.0), 0.0);
    eprintln!("atan2_64: worst {worst} ulp over {} pairs", pairs.len());
}
