//! How mixed the basins of a map are: basin entropy and boundary basin entropy (Daza, Wagemakers,
//! Georgeot, Guéry-Odelin and Sanjuán, Sci. Rep. 6, 31416 (2016)) and the uncertainty exponent
//! (McDonald, Grebogi, Ott and Yorke, Physica D 17, 125 (1985)), on a label array: one label per
//! cell of an nx × ny grid of starts, row-major with x fastest (`labels[j·nx + i]`). Pure host
//! code on labels; no WGSL twin.
//!
//! - Basin entropy: the grid is tiled from its first cell by non-overlapping boxes of b × b cells
//!   (cells past the last whole box are left out). Box i with label shares p_ij has the Gibbs
//!   entropy S_i = −Σ_j p_ij ln p_ij (natural log); Sb is the mean of S_i over all boxes, Sbb the
//!   mean over the boxes that hold more than one label (0 when none does). Sbb > ln 2 is a
//!   sufficient condition for a fractal boundary (Daza et al.'s log 2 criterion).
//! - Uncertainty: a cell is ε-uncertain (ε = k cells) when a cell k away along x or y has
//!   another label; f(ε) is the share of uncertain cells among those with all four neighbours at
//!   k inside the grid, at k = 1, 2, 4, … up to an eighth of the shorter side. f(ε) ∝ ε^α; α, the
//!   slope of ln f against ln ε by least squares, is 1 for a smooth boundary and below 1 for a
//!   fractal one (α = D − d_boundary).

/// Basin entropy of one map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entropy {
    pub sb: f64,
    pub sbb: f64,
    /// Whole boxes, and those among them with more than one label.
    pub boxes: usize,
    pub boundary_boxes: usize,
}

/// Sb and Sbb of an `nx` × `ny` label array with boxes of `b` × `b` cells (b ≥ 1; no box fits
/// when b exceeds a side, and then every count is 0 and both entropies are NaN).
pub fn basin_entropy(labels: &[u32], nx: usize, ny: usize, b: usize) -> Entropy {
    assert_eq!(labels.len(), nx * ny);
    let (bx, by) = (nx / b.max(1), ny / b.max(1));
    let mut sum = 0.0;
    let mut boundary = 0usize;
    let mut counts: Vec<(u32, usize)> = Vec::new();
    for jb in 0..by {
        for ib in 0..bx {
            counts.clear();
            for j in jb * b..(jb + 1) * b {
                for &l in &labels[j * nx + ib * b..j * nx + (ib + 1) * b] {
                    match counts.iter_mut().find(|(k, _)| *k == l) {
                        Some((_, c)) => *c += 1,
                        None => counts.push((l, 1)),
                    }
                }
            }
            if counts.len() > 1 {
                let n = (b * b) as f64;
                let s: f64 = counts
                    .iter()
                    .map(|&(_, c)| {
                        let p = c as f64 / n;
                        -p * p.ln()
                    })
                    .sum();
                sum += s;
                boundary += 1;
            }
        }
    }
    let boxes = bx * by;
    Entropy {
        sb: sum / boxes as f64,
        sbb: if boundary > 0 {
            sum / boundary as f64
        } else if boxes > 0 {
            0.0
        } else {
            f64::NAN
        },
        boxes,
        boundary_boxes: boundary,
    }
}

/// The uncertainty exponent of a map.
#[derive(Clone, Debug, PartialEq)]
pub struct Uncertainty {
    /// (k, f(k)): the uncertain share at ε = k cells.
    pub points: Vec<(usize, f64)>,
    /// The slope α of ln f against ln k, and its standard error (NaN with fewer than three
    /// points with f > 0).
    pub exponent: f64,
    pub exponent_err: f64,
}

/// Share of ε-uncertain cells at ε = `k` cells (NaN when no cell has its four neighbours inside).
pub fn uncertain_fraction(labels: &[u32], nx: usize, ny: usize, k: usize) -> f64 {
    if nx <= 2 * k || ny <= 2 * k {
        return f64::NAN;
    }
    let mut n = 0usize;
    let mut bad = 0usize;
    for j in k..ny - k {
        for i in k..nx - k {
            let l = labels[j * nx + i];
            let other = labels[j * nx + i - k] != l
                || labels[j * nx + i + k] != l
                || labels[(j - k) * nx + i] != l
                || labels[(j + k) * nx + i] != l;
            n += 1;
            bad += other as usize;
        }
    }
    bad as f64 / n as f64
}

/// f(ε) at ε = 1, 2, 4, … cells up to an eighth of the shorter side, and the fitted exponent.
pub fn uncertainty(labels: &[u32], nx: usize, ny: usize) -> Uncertainty {
    let kmax = (nx.min(ny) / 8).max(1);
    let mut points = Vec::new();
    let mut k = 1;
    while k <= kmax {
        points.push((k, uncertain_fraction(labels, nx, ny, k)));
        k *= 2;
    }
    let fit: Vec<(f64, f64)> = points
        .iter()
        .filter(|(_, f)| *f > 0.0)
        .map(|&(k, f)| ((k as f64).ln(), f.ln()))
        .collect();
    let (exponent, exponent_err) = if fit.len() >= 3 {
        slope(&fit)
    } else {
        (f64::NAN, f64::NAN)
    };
    Uncertainty {
        points,
        exponent,
        exponent_err,
    }
}

/// Least-squares slope of y on x and its standard error.
fn slope(p: &[(f64, f64)]) -> (f64, f64) {
    let n = p.len() as f64;
    let mx = p.iter().map(|q| q.0).sum::<f64>() / n;
    let my = p.iter().map(|q| q.1).sum::<f64>() / n;
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    let b = sxy / sxx;
    let ss: f64 = p.iter().map(|q| (q.1 - my - b * (q.0 - mx)).powi(2)).sum();
    (b, (ss / (n - 2.0) / sxx).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::LN_2;

    fn map(nx: usize, ny: usize, f: impl Fn(usize, usize) -> u32) -> Vec<u32> {
        (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i, j)))
            .map(|(i, j)| f(i, j))
            .collect()
    }

    #[test]
    fn one_basin_has_no_entropy_and_no_uncertain_cell() {
        let l = map(64, 48, |_, _| 3);
        let e = basin_entropy(&l, 64, 48, 5);
        assert_eq!(
            (e.sb, e.sbb, e.boxes, e.boundary_boxes),
            (0.0, 0.0, 12 * 9, 0)
        );
        assert_eq!(uncertain_fraction(&l, 64, 48, 1), 0.0);
        assert!(uncertainty(&l, 64, 48).exponent.is_nan());
    }

    #[test]
    fn a_checkerboard_at_the_box_size_has_ln_2_everywhere() {
        let l = map(40, 40, |i, j| ((i + j) % 2) as u32);
        for b in [2, 4, 10] {
            let e = basin_entropy(&l, 40, 40, b);
            assert!(
                (e.sb - LN_2).abs() < 1e-13 && (e.sbb - LN_2).abs() < 1e-13,
                "{e:?}"
            );
            assert_eq!(e.boundary_boxes, e.boxes);
        }
        assert_eq!(uncertain_fraction(&l, 40, 40, 1), 1.0);
        // At an even distance every neighbour has the same colour.
        assert_eq!(uncertain_fraction(&l, 40, 40, 2), 0.0);
    }

    #[test]
    fn a_straight_boundary_has_the_entropy_of_its_split_and_exponent_one() {
        // Boundary between columns 202 and 203: the boxes of 5 over cells 200–204 split 3:2.
        let (nx, ny) = (400, 200);
        let l = map(nx, ny, |i, _| (i >= 203) as u32);
        let e = basin_entropy(&l, nx, ny, 5);
        let s = -(0.6f64 * 0.6f64.ln() + 0.4 * 0.4f64.ln());
        assert_eq!((e.boxes, e.boundary_boxes), (80 * 40, 40));
        assert!((e.sbb - s).abs() < 1e-14, "{e:?}");
        assert!((e.sb - s * 40.0 / 3200.0).abs() < 1e-14);
        // Uncertain cells at k: the 2k columns next to the boundary, among nx − 2k.
        for k in [1, 2, 4, 16] {
            let want = (2 * k) as f64 / (nx - 2 * k) as f64;
            assert!((uncertain_fraction(&l, nx, ny, k) - want).abs() < 1e-15);
        }
        let u = uncertainty(&l, nx, ny);
        assert_eq!(u.points.len(), 5);
        assert!((u.exponent - 1.0).abs() < 0.05, "{u:?}");
    }

    #[test]
    fn a_random_map_is_uncertain_at_every_scale() {
        // Independent labels: f does not fall with ε, α ≈ 0 (a "riddled" extreme).
        let l: Vec<u32> = (0..256u64 * 256)
            .map(|n| {
                let mut s = n.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x1234_5678;
                s ^= s >> 31;
                s = s.wrapping_mul(0xbf58_476d_1ce4_e5b9);
                s ^= s >> 29;
                (s >> 63) as u32
            })
            .collect();
        let u = uncertainty(&l, 256, 256);
        assert!(u.exponent.abs() < 0.02, "{u:?}");
        let e = basin_entropy(&l, 256, 256, 16);
        assert!(e.sbb > 0.68 && e.sbb <= LN_2, "{e:?}");
    }
}
