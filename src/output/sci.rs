//! The text of a CSV's number cells, each exactly what `std`'s formatting writes, faster.
//! [`push_sci9`]: a float column's ten significant digits in scientific notation, as
//! `format!("{x:.9e}")` (45–70 ns a value against 90–150 ns on the 2-core EPYC, and less since
//! its text is built in two words, docs/performance.md): one product
//! with (or quotient by) an exact power of ten, a single rounding (error below 1.2e-6 of the
//! last digit), decides the rounding; where the value lies within 1e-5 of a tie, or the power it
//! needs is not exact in f64 (decimal exponents outside −13 … 31), it leaves the value to `std`'s
//! exact algorithm. [`push_shortest`]: an input's shortest text that reads back exactly, as
//! `format!("{x}")`: the shortest digits from `zmij` (Schubfach), laid out as `std` lays them.
//! No WGSL twin.
use std::io::Write as _;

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
pub fn push_sci9(out: &mut Vec<u8>, x: f64) {
    let fast = (x.is_finite() && x != 0.0)
        .then(|| digits(x.abs()))
        .flatten();
    let Some((m, e)) = fast else {
        let _ = write!(out, "{x:.9e}");
        return;
    };
    // The text in two words built in registers (digits by SWAR, `ascii8`) and stored whole:
    // bytes stored one by one into a buffer and read back as one wide word stall the store
    // buffer (a quarter of this function's time). [d, '.', six digits] and [two digits, the
    // last, 'e', the exponent: '-'?, one or two digits].
    let (lead, rest) = (m / 1_000_000_000, (m % 1_000_000_000) as u32);
    let mid = ascii8(rest / 10);
    let head = (b'0' as u64 + lead) | (u64::from(b'.') << 8) | (mid << 16);
    let ea = u64::from(e.unsigned_abs());
    let (mut exp, mut elen) = if ea >= 10 {
        ((b'0' as u64 + ea / 10) | ((b'0' as u64 + ea % 10) << 8), 2)
    } else {
        (b'0' as u64 + ea, 1)
    };
    if e < 0 {
        (exp, elen) = (u64::from(b'-') | (exp << 8), elen + 1);
    }
    let tail = (mid >> 48)
        | ((b'0' as u64 + u64::from(rest % 10)) << 16)
        | (u64::from(b'e') << 24)
        | (exp << 32);
    if x < 0.0 {
        out.push(b'-');
    }
    out.extend_from_slice(&head.to_le_bytes());
    let len = out.len();
    out.extend_from_slice(&tail.to_le_bytes());
    out.truncate(len + 4 + elen);
}

/// The eight decimal digits of `n` < 10⁸ as ASCII, the first in the lowest byte: the two
/// halves of four digits, then their pairs, then their digits, split in the lanes of one word
/// (a quotient by 100 of a number below 10⁴ is (v·10486) >> 20, by 10 of one below 100
/// (v·103) >> 10; a unit test checks every n).
#[inline(always)]
fn ascii8(n: u32) -> u64 {
    let x = u64::from(n / 10_000) | (u64::from(n % 10_000) << 32);
    let hundreds = ((x * 10_486) >> 20) & 0x0000_007f_0000_007f;
    let x = hundreds | ((x - hundreds * 100) << 16);
    let tens = ((x * 103) >> 10) & 0x000f_000f_000f_000f;
    let x = tens | ((x - tens * 10) << 8);
    x + 0x3030_3030_3030_3030
}

/// Digits a shortest text can hold before the point's zeros: 17 significant ones, and zeros
/// `zmij` may write before an exponent.
const SHORTEST_DIGITS: usize = 40;

/// Whether `a` (finite, > 0) is exactly t · 10^k / 2 for the odd t: the midpoint of two
/// neighbouring texts (t = 2D ± 1 around the digits D, k the last digit's place).
fn is_tie(a: f64, t: u64, k: i32) -> bool {
    let bits = a.to_bits();
    let (be, frac) = ((bits >> 52) as i32, bits & ((1 << 52) - 1));
    let (m, e) = if be == 0 {
        (frac, -1074)
    } else {
        (frac | 1 << 52, be - 1075)
    };
    if m == 0 {
        return false;
    }
    // a = odd · 2^e2; the midpoint t·10^k/2 = t·5^k · 2^(k−1).
    let tz = m.trailing_zeros() as i32;
    let (odd, e2) = (u128::from(m >> tz), e + tz);
    let Some(p5) = 5u128.checked_pow(k.unsigned_abs()) else {
        return false;
    };
    let t = u128::from(t);
    e2 == k - 1
        && if k >= 0 {
            t.checked_mul(p5) == Some(odd)
        } else {
            odd.checked_mul(p5) == Some(t)
        }
}

/// Appends `x` as `format!("{x}")` would: the shortest digits that read back as `x`, without
/// an exponent (`0.000001`, `1000000000000000000000`), `-0` for negative zero.
pub fn push_shortest(out: &mut Vec<u8>, x: f64) {
    if !x.is_finite() || x == 0.0 {
        let _ = write!(out, "{x}");
        return;
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(x).as_bytes();
    if s.contains(&b'e') {
        return lay_out(out, x, s);
    }
    // Plain decimal, as std writes it but for a whole number's ".0".
    let s = s.strip_suffix(b".0").unwrap_or(s);
    let body = s.strip_prefix(b"-").unwrap_or(s);
    let (int, frac) = match body.iter().position(|&c| c == b'.') {
        Some(i) => (&body[..i], &body[i + 1..]),
        None => (body, &body[..0]),
    };
    // The digits D and the last one's place k: |x| = D · 10^k.
    let zeros = int.iter().rev().take_while(|&&c| c == b'0').count();
    let (int, k) = match frac.is_empty() {
        true => (&int[..int.len() - zeros], zeros as i32),
        false => (int, -(frac.len() as i32)),
    };
    let digits = int.iter().chain(frac);
    let lead = digits.clone().take_while(|&&c| c == b'0').count();
    if int.len() + frac.len() - lead > 19
        || tie(
            x.abs(),
            digits.fold(0, |v, &c| v * 10 + u64::from(c - b'0')),
            k,
        )
    {
        let _ = write!(out, "{x}");
        return;
    }
    out.extend_from_slice(s);
}

/// Whether `a` lies exactly halfway between the digits D · 10^k and a neighbour, where `zmij`
/// and `std` may pick either (only values of 17 or 18 exact digits).
fn tie(a: f64, digits: u64, k: i32) -> bool {
    is_tie(a, 2 * digits + 1, k) || is_tie(a, 2 * digits - 1, k)
}

/// [`push_shortest`] of a text `s` of `zmij`'s with an exponent: its digits laid out as std's.
fn lay_out(out: &mut Vec<u8>, x: f64, s: &[u8]) {
    // The significant digits d and the point's place p: |x| = 0.d × 10^p.
    let mut d = [0u8; SHORTEST_DIGITS];
    let (mut n, mut p, mut after_point) = (0usize, 0i32, false);
    let mut i = usize::from(s.first() == Some(&b'-'));
    while let Some(&c) = s.get(i) {
        match c {
            b'.' => after_point = true,
            b'0'..=b'9' if n == 0 && c == b'0' => p -= i32::from(after_point),
            b'0'..=b'9' if n < SHORTEST_DIGITS => {
                d[n] = c;
                n += 1;
                p += i32::from(!after_point);
            }
            b'e' | b'E' => break,
            _ => {
                // Not the text expected: std's, the slow way.
                let _ = write!(out, "{x}");
                return;
            }
        }
        i += 1;
    }
    if let Some(exp) = s.get(i + 1..) {
        let Some(e) = std::str::from_utf8(exp)
            .ok()
            .and_then(|e| e.parse::<i32>().ok())
        else {
            let _ = write!(out, "{x}");
            return;
        };
        p += e;
    }
    while n > 1 && d[n - 1] == b'0' {
        n -= 1;
    }
    let d = &d[..n];
    // Exactly halfway between two texts of n digits: std's choice, the slow way.
    let halfway = || {
        let digits = d.iter().fold(0u64, |v, &c| v * 10 + u64::from(c - b'0'));
        tie(x.abs(), digits, p - n as i32)
    };
    if n > 17 || halfway() {
        let _ = write!(out, "{x}");
        return;
    }
    if x < 0.0 {
        out.push(b'-');
    }
    let zeros =
        |out: &mut Vec<u8>, k: i32| out.extend(std::iter::repeat_n(b'0', k.max(0) as usize));
    if p <= 0 {
        out.extend_from_slice(b"0.");
        zeros(out, -p);
        out.extend_from_slice(d);
    } else if p as usize >= n {
        out.extend_from_slice(d);
        zeros(out, p - n as i32);
    } else {
        out.extend_from_slice(&d[..p as usize]);
        out.push(b'.');
        out.extend_from_slice(&d[p as usize..]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `push(x)`'s text is `want`.
    fn same(push: fn(&mut Vec<u8>, f64), x: f64, want: String) {
        let mut s = Vec::new();
        push(&mut s, x);
        assert_eq!(
            String::from_utf8(s).unwrap(),
            want,
            "bits {:#x}",
            x.to_bits()
        );
    }

    fn check(x: f64) {
        same(push_sci9, x, format!("{x:.9e}"));
        same(push_shortest, x, format!("{x}"));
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

    /// Every n < 10⁸: its eight digits, leading zeros included.
    #[test]
    fn ascii8_writes_every_eight_digits() {
        for n in 0..100_000_000u32 {
            let got = ascii8(n).to_le_bytes();
            let mut want = [b'0'; 8];
            let mut k = n;
            for b in want.iter_mut().rev() {
                *b = b'0' + (k % 10) as u8;
                k /= 10;
            }
            assert_eq!(got, want, "{n}");
        }
    }

    /// The inputs' shortest text where `zmij` and `std` could part: powers of two (the interval
    /// of a shortest text is lopsided there), integers and their neighbours up to 2^64, every
    /// decimal exponent's edges, the subnormals, and 17-digit values.
    #[test]
    fn the_shortest_text_is_what_std_writes() {
        let shortest = |x: f64| same(push_shortest, x, format!("{x}"));
        for e in -1074..1024 {
            let t = 2f64.powi(e);
            for d in -2i64..=2 {
                let v = f64::from_bits((t.to_bits() as i64 + d) as u64);
                shortest(v);
                shortest(-v);
            }
        }
        for k in 0..200_000u64 {
            shortest(k as f64);
            shortest(f64::from_bits((k as f64).to_bits() + 1));
            shortest(-f64::from_bits((k as f64).to_bits().saturating_sub(1)));
            let bits = k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            shortest(f64::from_bits(bits));
            shortest(-f64::from_bits(bits >> 1));
            shortest((k as f64) * 0.001);
            shortest((k * 1_000_003) as f64 * 1e-9);
            shortest(k.wrapping_mul(0x9E37_79B9_7F4A_7C15) as f64);
        }
        for bits in (0..1u64 << 52).step_by((1 << 52) / 100_000) {
            shortest(f64::from_bits(bits));
        }
        for e in -330..310 {
            for m in [
                1.0,
                9.999_999_999_999_999,
                1.000_000_000_000_000_2,
                1.234_567_890_123_456_7,
            ] {
                let t = m * 10f64.powi(e);
                shortest(t);
                shortest(f64::from_bits(t.to_bits().wrapping_add(1)));
                shortest(f64::from_bits(t.to_bits().wrapping_sub(1)));
            }
        }
        // Exactly halfway between two shortest texts in the plain range (16777216.0009765625).
        let halfway = 2f64.powi(24) + 2f64.powi(-10);
        assert!(tie(halfway, 16_777_216_000_976_562, -9));
        shortest(halfway);
        for x in [
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            5e-324,
            0.1,
            1e21,
            1e22,
            1e23,
            1e15,
            1e16,
            1e17,
        ] {
            shortest(x);
        }
    }
}
