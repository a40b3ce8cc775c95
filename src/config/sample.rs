//! `--sample uniform:N|sobol:N --seed S`: N starts drawn from the box that the ranges of the
//! initial-condition flags span (each of x0, v0, x2_0, v2_0 given with more than one value
//! contributes [min, max]; one with a single value stays fixed). A start is a pure function of
//! (seed, index, dimension), computed on the host, so both backends and every shard of a run see
//! the same starts, and row r of a sweep is the same start whatever the chunking.
//!
//! - `uniform`: independent uniform coordinates on [lo, hi) from a counter-based hash
//!   (SplitMix64's finaliser of seed, index and dimension): no state, no sequence to replay.
//! - `sobol`: the Sobol low-discrepancy sequence (Joe–Kuo direction numbers, 32 bits, at most
//!   four dimensions) with a random digital shift drawn from the seed. The shift keeps the net
//!   property: the first 2^m points of the first two dimensions put exactly one point in each
//!   elementary box of area 2^-m, and every coordinate alone is stratified into 2^m equal cells.

use crate::error::{Error, Result};
use crate::models::{Input, Model};
use serde::Serialize;

/// Initial-condition inputs a sample can span, in box-dimension order.
pub const IC_INPUTS: [Input; 4] = [Input::X0, Input::V0, Input::X2_0, Input::V2_0];

/// How the starts are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SampleKind {
    Uniform,
    Sobol,
}

/// One box dimension: an initial condition and its interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BoxDim {
    #[serde(serialize_with = "ser_input")]
    pub input: Input,
    pub lo: f64,
    pub hi: f64,
}

fn ser_input<S: serde::Serializer>(i: &Input, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(i.column())
}

/// A validated `--sample`: its starts are the fastest-varying factor of the sweep's rows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sample {
    pub kind: SampleKind,
    pub n: usize,
    pub seed: u64,
    #[serde(rename = "box")]
    pub dims: Vec<BoxDim>,
}

/// SplitMix64's finaliser: a bijection of u64 with full avalanche.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Joe–Kuo primitive polynomials (degree s, coefficients a) and initial direction numbers m_k
/// of Sobol dimensions 2–4 (dimension 1 is the van der Corput sequence).
const JOE_KUO: [(u32, u32, [u32; 3]); 3] =
    [(1, 0, [1, 0, 0]), (2, 1, [1, 3, 0]), (3, 1, [1, 3, 1])];

/// The 32 direction numbers v_1 … v_32 (as 32-bit fractions) of Sobol dimension `d` (0-based).
fn directions(d: usize) -> [u32; 32] {
    let mut v = [0u32; 32];
    if d == 0 {
        for (k, vk) in v.iter_mut().enumerate() {
            *vk = 1u32 << (31 - k);
        }
        return v;
    }
    let (s, a, m) = JOE_KUO[d - 1];
    let s = s as usize;
    for k in 0..s {
        v[k] = m[k] << (31 - k);
    }
    for k in s..32 {
        let mut x = v[k - s] ^ (v[k - s] >> s);
        for i in 1..s {
            if (a >> (s - 1 - i)) & 1 == 1 {
                x ^= v[k - i];
            }
        }
        v[k] = x;
    }
    v
}

/// Point `index` of Sobol dimension `d` as a 32-bit fraction (unshifted).
pub fn sobol_bits(index: u64, d: usize) -> u32 {
    let v = directions(d);
    let mut x = 0u32;
    let mut i = index;
    let mut k = 0;
    while i != 0 && k < 32 {
        if i & 1 == 1 {
            x ^= v[k];
        }
        i >>= 1;
        k += 1;
    }
    x
}

impl Sample {
    /// Coordinate `d` of start `index` on [0, 1).
    pub fn unit(&self, index: usize, d: usize) -> f64 {
        let seed = mix(self.seed);
        match self.kind {
            SampleKind::Uniform => {
                let h = mix(seed ^ mix(((index as u64) << 2) | d as u64));
                (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
            }
            SampleKind::Sobol => {
                let shift = (mix(seed ^ (0x50b0_1000 + d as u64)) >> 32) as u32;
                // The cell's midpoint in the last bit: in [2^-33, 1 − 2^-33], never an end.
                ((sobol_bits(index as u64, d) ^ shift) as f64 + 0.5) / 4_294_967_296.0
            }
        }
    }

    /// The value of box dimension `d` of start `index`.
    pub fn value(&self, index: usize, d: usize) -> f64 {
        let b = self.dims[d];
        b.lo + self.unit(index, d) * (b.hi - b.lo)
    }

    /// Parses `--sample KIND:N` and `--seed S` for `model`; `ranges` are the inputs' values
    /// (`Input::ALL` order), whose initial conditions with several values span the box. The
    /// box's inputs then get a single placeholder value (their lower end).
    pub fn parse(
        text: &str,
        seed: Option<&str>,
        model: Model,
        ranges: &mut [(String, Vec<f64>)],
    ) -> Result<Sample> {
        let allowed = "uniform:N or sobol:N, N a whole number ≥ 1";
        let (kind, n) = text
            .trim()
            .split_once(':')
            .ok_or_else(|| Error::invalid("--sample", text, allowed))?;
        let kind = match kind.trim() {
            "uniform" => SampleKind::Uniform,
            "sobol" => SampleKind::Sobol,
            _ => return Err(Error::invalid("--sample", text, allowed)),
        };
        let n: usize = n
            .trim()
            .parse()
            .ok()
            .filter(|&n| n >= 1)
            .ok_or_else(|| Error::invalid("--sample", text, allowed))?;
        if n > super::MAX_TRAJECTORIES {
            return Err(Error::invalid(
                "--sample",
                text,
                format!(
                    "N may be at most {} (one run's trajectories)",
                    super::MAX_TRAJECTORIES
                ),
            ));
        }
        let seed = match seed {
            None => 0,
            Some(s) => s.trim().parse::<u64>().map_err(|_| {
                Error::invalid("--seed", s, "a whole number from 0 to 18446744073709551615")
            })?,
        };
        let mut dims = Vec::new();
        for i in IC_INPUTS.into_iter().filter(|&i| model.uses(i)) {
            let vals = &mut ranges[i as usize].1;
            if vals.len() > 1 {
                let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if hi > lo {
                    dims.push(BoxDim { input: i, lo, hi });
                    *vals = vec![lo];
                }
            }
        }
        if dims.is_empty() {
            let flags: Vec<&str> = IC_INPUTS
                .iter()
                .filter(|&&i| model.uses(i))
                .map(|i| i.flag())
                .collect();
            return Err(Error::invalid(
                "--sample",
                text,
                format!(
                    "samples the box the initial-condition ranges span, and none is given: give one or more of {} as LO,HI",
                    flags.join(", ")
                ),
            ));
        }
        Ok(Sample {
            kind,
            n,
            seed,
            dims,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(kind: SampleKind, seed: u64, dims: usize) -> Sample {
        Sample {
            kind,
            n: 1 << 12,
            seed,
            dims: IC_INPUTS[..dims]
                .iter()
                .map(|&input| BoxDim {
                    input,
                    lo: -1.0,
                    hi: 3.0,
                })
                .collect(),
        }
    }

    #[test]
    fn sobol_first_points_of_dimension_two_are_the_known_ones() {
        // Direct (not Gray-code) order: x_i = XOR of v_k over the set bits of i.
        let want = [0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875];
        for (i, w) in want.iter().enumerate() {
            assert_eq!(
                sobol_bits(i as u64, 1) as f64 / 4_294_967_296.0,
                *w,
                "i = {i}"
            );
        }
    }

    #[test]
    fn shifted_sobol_is_a_zero_m_two_net_and_stratified_in_each_dimension() {
        for seed in [0u64, 7, 123_456_789] {
            let s = sample(SampleKind::Sobol, seed, 4);
            for m in [4u32, 8, 10] {
                let n = 1usize << m;
                // Every elementary box 2^-a × 2^-(m−a) holds exactly one of the first 2^m points.
                for a in 0..=m {
                    let mut seen = vec![false; n];
                    for i in 0..n {
                        let cx = (s.unit(i, 0) * (1u64 << a) as f64) as usize;
                        let cy = (s.unit(i, 1) * (1u64 << (m - a)) as f64) as usize;
                        let c = (cx << (m - a)) | cy;
                        assert!(!seen[c], "seed {seed}, m {m}, a {a}: box {c} twice");
                        seen[c] = true;
                    }
                }
                for d in 0..4 {
                    let mut seen = vec![false; n];
                    for i in 0..n {
                        let c = (s.unit(i, d) * n as f64) as usize;
                        assert!(
                            !seen[c],
                            "seed {seed}, m {m}, dimension {d}: cell {c} twice"
                        );
                        seen[c] = true;
                    }
                }
            }
        }
    }

    #[test]
    fn uniform_is_deterministic_in_range_and_uncorrelated() {
        let s = sample(SampleKind::Uniform, 42, 2);
        let t = sample(SampleKind::Uniform, 43, 2);
        let n = 200_000;
        let (mut mean, mut var, mut cov, mut differ) = (0.0, 0.0, 0.0, 0);
        for i in 0..n {
            let (x, y) = (s.value(i, 0), s.value(i, 1));
            assert!((-1.0..3.0).contains(&x) && (-1.0..3.0).contains(&y));
            assert_eq!(x, s.value(i, 0));
            differ += (t.value(i, 0) != x) as usize;
            mean += x;
            var += (x - 1.0) * (x - 1.0);
            cov += (x - 1.0) * (y - 1.0);
        }
        let nf = n as f64;
        // U(−1, 3): mean 1, variance 16/12; the tolerances are 5 standard errors.
        assert!((mean / nf - 1.0).abs() < 5.0 * (16.0f64 / 12.0 / nf).sqrt());
        assert!((var / nf - 16.0 / 12.0).abs() < 5.0 * (16.0 * 16.0 / 180.0 / nf).sqrt());
        assert!((cov / nf).abs() < 5.0 * (16.0 / 12.0) / nf.sqrt());
        assert!(differ > n - 10, "another seed gives other starts");
    }

    #[test]
    fn parse_takes_the_box_from_the_varying_initial_conditions() {
        let mut r: Vec<(String, Vec<f64>)> = Input::ALL
            .iter()
            .map(|i| (i.column().to_string(), vec![0.0]))
            .collect();
        r[Input::X0 as usize].1 = vec![-8.0, 8.0];
        r[Input::V0 as usize].1 = vec![2.0];
        let s = Sample::parse("sobol:1000", Some("5"), Model::Forced, &mut r).unwrap();
        assert_eq!(s.n, 1000);
        assert_eq!(s.seed, 5);
        assert_eq!(s.dims.len(), 1);
        assert_eq!((s.dims[0].lo, s.dims[0].hi), (-8.0, 8.0));
        assert_eq!(r[Input::X0 as usize].1, vec![-8.0]);
        for bad in ["uniform", "uniform:0", "halton:10", "sobol:x"] {
            assert!(Sample::parse(bad, None, Model::Forced, &mut r.clone()).is_err());
        }
        r[Input::X0 as usize].1 = vec![1.0];
        assert!(Sample::parse("uniform:10", None, Model::Forced, &mut r).is_err());
    }
}
