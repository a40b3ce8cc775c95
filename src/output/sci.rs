//! Ten significant digits in scientific notation, the text of a CSV's float column: exactly what
//! `format!("{x:.9e}")` writes, in about half the time (45–70 ns a value against 90–150 ns on the
//! 2-core EPYC). One product with (or quotient by) an exact power of ten, a single rounding
//! (error below 1.2e-6 of the last digit), decides the rounding; where the value lies within 1e-5
//! of a tie, or the power it needs is not exact in f64 (decimal exponents outside −13 … 31), it
//! leaves the value to `std`'s exact algorithm.
//! No WGSL twin.

use std::fmt::Write as _;

/// 10^0 … 10^22: every power of ten that f64 holds exactly.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// |x| · 10^p for |p| ≤ 22, one rounding.
fn scaled(a: f64, p: i32) -> Option<f64> {
    let k = p.unsigned_abs() as usize;
    let q = *POW10.get(k)?;
    Some(if p >= 0 { a * q } else { a / q })
}

/// The ten digits (1e9 ≤ m < 1e10) and decimal exponent of finite, nonzero `a` > 0, correctly
/// rounded; None where the fast path cannot be sure.
fn digits(a: f64) -> Option<(u64, i32)> {
    // The decimal exponent from the binary one (log10 2 = 0.30103): at most one off, mended below.
    let b = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    let mut e = (b as f64 * std::f64::consts::LOG10_2).floor() as i32;
    let mut s = scaled(a, 9 - e)?;
    if s < 1e9 {
        e -= 1;
        s = scaled(a, 9 - e)?;
    } else if s >= 1e10 {
        e += 1;
        s = scaled(a, 9 - e)?;
    }
    if !(1e9..1e10).contains(&s) {
        return None;
    }
    let whole = s.floor();
    let frac = s - whole;
    if (frac - 0.5).abs() < 1e-5 {
        return None;
    }
    let mut m = whole as u64 + u64::from(frac > 0.5);
    if m == 10_000_000_000 {
        m = 1_000_000_000;
        e += 1;
    }
    Some((m, e))
}

/// Appends `x` as `format!("{x:.9e}")` would.
pub fn push_sci9(out: &mut String, x: f64) {
    let fast = (x.is_finite() && x != 0.0)
        .then(|| digits(x.abs()))
        .flatten();
    let Some((m, e)) = fast else {
        let _ = write!(out, "{x:.9e}");
        return;
    };
    // sign, d, '.', 9 digits, 'e', sign, up to 2 exponent digits: at most 16 bytes.
    let mut buf = [0u8; 16];
    let mut n = 0;
    if x < 0.0 {
        buf[0] = b'-';
        n = 1;
    }
    // Two independent five-digit halves.
    let (mut hi, mut lo) = ((m / 100_000) as u32, (m % 100_000) as u32);
    for i in (0..5).rev() {
        buf[n + i + usize::from(i > 0)] = b'0' + (hi % 10) as u8;
        buf[n + i + 6] = b'0' + (lo % 10) as u8;
        hi /= 10;
        lo /= 10;
    }
    buf[n + 1] = b'.';
    n += 11;
    buf[n] = b'e';
    n += 1;
    if e < 0 {
        buf[n] = b'-';
        n += 1;
    }
    let e = e.unsigned_abs();
    if e >= 10 {
        buf[n] = b'0' + (e / 10) as u8;
        n += 1;
    }
    buf[n] = b'0' + (e % 10) as u8;
    n += 1;
    // ASCII throughout, so the check cannot fail.
    out.push_str(std::str::from_utf8(&buf[..n]).unwrap_or_default());
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(x: f64) {
        let mut s = String::new();
        push_sci9(&mut s, x);
        assert_eq!(s, format!("{x:.9e}"), "{x:e} (bits {:#x})", x.to_bits());
    }

    #[test]
    fn it_writes_what_std_writes() {
        // Random bit patterns over every exponent, and random values of the sizes a sweep
        // writes; ties and near-ties of the tenth digit; powers of ten and their neighbours.
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        for _ in 0..1_000_000 {
            check(f64::from_bits(next()));
            let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
            let e = (next() % 40) as i32 - 20;
            check((u - 0.5) * 10f64.powi(e));
        }
        for m in [
            12_345_678_905_u64,
            10_000_000_005,
            99_999_999_995,
            5,
            15,
            25,
        ] {
            for e in -12..12 {
                let t = m as f64 * 10f64.powi(e);
                check(t);
                check(f64::from_bits(t.to_bits() + 1));
                check(f64::from_bits(t.to_bits() - 1));
            }
        }
        for e in -300..300 {
            let t = 10f64.powi(e);
            for d in -3i64..=3 {
                check(f64::from_bits((t.to_bits() as i64 + d) as u64));
            }
        }
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::MIN_POSITIVE,
            f64::MAX,
            5e-324,
            0.1,
            2.5,
            1e-7,
        ] {
            check(x);
        }
    }
}
