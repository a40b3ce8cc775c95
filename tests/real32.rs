//! The f32 kernel's cos, sin and atan2 (`kernels::real32`, twin of shaders/real32.wgsl) against
//! libm: within 2 ulp (or 2⁻²⁴ absolute near a zero of the function) over the angles the kernel
//! passes (a few π) and beyond, and atan2 in every quadrant, at the axes and over 20 orders of
//! magnitude of |y/x|.

use duffsweep::kernels::real32::{atan2_32, cos32, sin32};

/// Distance in units in the last place of `b`, the larger of the two ulps when they differ.
fn ulps(a: f32, b: f32) -> f64 {
    if a == b {
        return 0.0;
    }
    let ulp = |v: f32| {
        let v = v.abs().max(f32::MIN_POSITIVE);
        (f32::from_bits(v.to_bits() + 1) - v) as f64
    };
    (a as f64 - b as f64).abs() / ulp(a).max(ulp(b))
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
    let pi = std::f32::consts::PI;
    let mut xs: Vec<f32> = uniforms(200_000, 1)
        .iter()
        .map(|u| ((u - 0.5) * 8.0) as f32 * pi)
        .collect();
    // Small angles (the per-step rotation ω·dt/2) and the reduction's boundaries.
    xs.extend(uniforms(20_000, 2).iter().map(|u| (u * 1e-3) as f32));
    xs.extend([0.0, 1e-30, 1e-8, std::f32::consts::FRAC_PI_4, 1e3, -1e4]);
    for k in -8..=8 {
        let b = k as f32 * std::f32::consts::FRAC_PI_4;
        xs.extend([b, b.next_up(), b.next_down()]);
    }
    let (mut wc, mut ws) = (0.0f64, 0.0f64);
    for &x in &xs {
        // libm in f64, rounded: the correctly rounded f32 value but for rare ties.
        let (lc, ls) = ((x as f64).cos() as f32, (x as f64).sin() as f32);
        let (c, s) = (cos32(x), sin32(x));
        // Near a zero of the function the absolute error is what the kernel sees.
        let abs = |a: f32, b: f32| (a as f64 - b as f64).abs() / 2f64.powi(-24);
        let ec = ulps(c, lc).min(abs(c, lc));
        let es = ulps(s, ls).min(abs(s, ls));
        assert!(ec <= 2.0, "cos({x:e}) = {c:e}, libm {lc:e} ({ec} ulp)");
        assert!(es <= 2.0, "sin({x:e}) = {s:e}, libm {ls:e} ({es} ulp)");
        wc = wc.max(ec);
        ws = ws.max(es);
    }
    eprintln!(
        "cos32: worst {wc} ulp, sin32: worst {ws} ulp over {} angles",
        xs.len()
    );
}

#[test]
fn atan2_is_within_2_ulp_of_libm_in_every_quadrant() {
    let u = uniforms(400_000, 3);
    let mut pairs: Vec<(f32, f32)> = u
        .chunks(2)
        .map(|p| {
            let r = 10f64.powf((p[0] - 0.5) * 20.0);
            let th = (p[1] - 0.5) * 2.0 * std::f64::consts::PI;
            ((r * th.sin()) as f32, th.cos() as f32)
        })
        .collect();
    for (y, x) in [
        (0.0, 1.0),
        (0.0, -1.0),
        (1.0, 0.0),
        (-1.0, 0.0),
        (1.0, 1.0),
        (-1.0, -1.0),
        (0.41421357, 1.0),
        (0.41421354, 1.0),
        (1e-30, 1.0),
        (1.0, 1e-30),
        (3.0, -4.0),
    ] {
        pairs.push((y, x));
    }
    let mut worst = 0.0f64;
    for &(y, x) in &pairs {
        let a = atan2_32(y, x);
        let l = (y as f64).atan2(x as f64) as f32;
        let e = ulps(a, l);
        assert!(
            e <= 2.0,
            "atan2({y:e}, {x:e}) = {a:e}, libm {l:e} ({e} ulp)"
        );
        worst = worst.max(e);
    }
    assert_eq!(atan2_32(0.0, 0.0), 0.0);
    eprintln!("atan2_32: worst {worst} ulp over {} pairs", pairs.len());
}
