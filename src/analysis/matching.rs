//! Matching the attractors of one parameter value to those of the previous one, for the
//! continuation of attractors and basin fractions (`duffsweep basins continue`). Pure host code on
//! the attractors' mean observables and on where the previous attractors' seeds ended; no WGSL
//! twin.
//!
//! A new attractor inherits the id of a previous one in two passes, each taking pairs in order and
//! never reusing an attractor:
//! 1. by lineage: pairs (previous i, new c) with at least one of i's seeds (trajectories continued
//!    from i's states) settled on c, by the share of i's settled seeds that settled on c, largest
//!    first, ties broken by distance; with no bound on the distance, since a branch near a fold
//!    moves far between two values;
//! 2. by distance alone, nearest first, for what is left, only within `threshold`.
//!
//! Limitation: if an attractor dies and its seeds land on an attractor born at the same value
//! (which has no seeds of its own), the newborn inherits the dead one's id. The distance of two
//! points (frequency, amplitude, amplitude2, phase lag) is the largest of |Δ| / max(|a|, |b|) over
//! the first three (a coordinate NaN in both is skipped) and the wrapped |Δ lag| / π. So a branch
//! that persists keeps its id as long as its seeds stay on it (they follow it continuously), and
//! when an attractor dies its seeds, which land on a survivor, lose the tie against the survivor's
//! own seeds by distance.

use super::attractors::COORDS;
use std::f64::consts::PI;

/// Distance of two attractors' points (see the module doc).
pub fn distance(a: &[f64; COORDS], b: &[f64; COORDS]) -> f64 {
    let mut d: f64 = 0.0;
    for k in 0..COORDS - 1 {
        let (x, y) = (a[k], b[k]);
        if x.is_nan() && y.is_nan() {
            continue;
        }
        let s = x.abs().max(y.abs());
        let r = if s > 0.0 { (x - y).abs() / s } else { 0.0 };
        d = d.max(if r.is_nan() { f64::INFINITY } else { r });
    }
    let w = (a[COORDS - 1] - b[COORDS - 1]).rem_euclid(2.0 * PI);
    d.max(w.min(2.0 * PI - w) / PI)
}

/// For each new attractor (`new[c]`), the index into `prev` it continues, or None (born here).
/// `votes[i][c]`: how many seeds of `prev[i]` settled on `new[c]`.
pub fn match_attractors(
    prev: &[[f64; COORDS]],
    new: &[[f64; COORDS]],
    votes: &[Vec<usize>],
    threshold: f64,
) -> Vec<Option<usize>> {
    let mut out = vec![None; new.len()];
    let mut used = vec![false; prev.len()];
    // Lineage: (share of i's settled seeds on c, distance, i, c), largest share first, then
    // nearest; no distance bound (a branch near a fold moves fast).
    let mut lineage: Vec<(f64, f64, usize, usize)> = Vec::new();
    for (i, v) in votes.iter().enumerate().take(prev.len()) {
        let landed: usize = v.iter().sum();
        for (c, &n) in v.iter().enumerate().take(new.len()) {
            if n > 0 {
                lineage.push((n as f64 / landed as f64, distance(&prev[i], &new[c]), i, c));
            }
        }
    }
    lineage.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.total_cmp(&b.1)));
    // Then distance alone, within the threshold.
    let mut rest: Vec<(f64, f64, usize, usize)> = Vec::new();
    for (i, p) in prev.iter().enumerate() {
        for (c, q) in new.iter().enumerate() {
            let d = distance(p, q);
            if d <= threshold {
                rest.push((0.0, d, i, c));
            }
        }
    }
    rest.sort_by(|a, b| a.1.total_cmp(&b.1));
    for (_, _, i, c) in lineage.into_iter().chain(rest) {
        if !used[i] && out[c].is_none() {
            used[i] = true;
            out[c] = Some(i);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(w: f64, a: f64) -> [f64; COORDS] {
        [w, a, f64::NAN, 0.5]
    }

    #[test]
    fn distance_is_relative_and_wraps_the_lag() {
        assert_eq!(distance(&pt(1.0, 2.0), &pt(1.0, 2.0)), 0.0);
        assert!((distance(&pt(1.0, 2.0), &pt(1.0, 2.5)) - 0.2).abs() < 1e-15);
        let (mut a, mut b) = (pt(1.0, 1.0), pt(1.0, 1.0));
        a[3] = PI - 0.1;
        b[3] = -PI + 0.1;
        assert!((distance(&a, &b) - 0.2 / PI).abs() < 1e-12);
        b[2] = 3.0;
        assert_eq!(distance(&a, &b), f64::INFINITY, "A2 in one only");
    }

    #[test]
    fn seeds_keep_labels_even_when_branches_come_close() {
        // Two branches whose amplitudes cross between the values: by distance alone they would
        // swap, by their seeds they do not.
        let prev = [pt(1.5, 1.0), pt(1.5, 1.2)];
        let new = [pt(1.5, 1.25), pt(1.5, 0.95)];
        let votes = vec![vec![0, 8], vec![8, 0]];
        assert_eq!(
            match_attractors(&prev, &new, &votes, 0.5),
            vec![Some(1), Some(0)]
        );
        assert_eq!(
            match_attractors(&prev, &new, &[], 0.5),
            vec![Some(1), Some(0)],
            "without seeds: nearest first"
        );
        let swap_votes = vec![vec![8, 0], vec![0, 8]];
        assert_eq!(
            match_attractors(&prev, &new, &swap_votes, 0.5),
            vec![Some(0), Some(1)]
        );
    }

    #[test]
    fn a_death_and_a_birth() {
        // Previous: low (0.5) and resonant (4.4); the resonant one dies and its seeds fall onto
        // the low one, which keeps the low one's id by distance; then a new far attractor is born.
        let prev = [pt(1.9, 0.5), pt(1.9, 4.4)];
        let new = [pt(1.95, 0.52), pt(1.95, 9.0)];
        let votes = vec![vec![8, 0], vec![8, 0]];
        assert_eq!(
            match_attractors(&prev, &new, &votes, 0.25),
            vec![Some(0), None]
        );
        // Fewer seeds of the survivor change nothing: shares, not counts, are compared.
        let votes = vec![vec![2, 0], vec![16, 0]];
        assert_eq!(
            match_attractors(&prev, &new, &votes, 0.25),
            vec![Some(0), None]
        );
    }

    #[test]
    fn lineage_follows_a_branch_that_moves_past_the_threshold() {
        // Near a fold the low branch moves by 30 % between two values; its seeds carry its id.
        let prev = [pt(1.4, 3.4), pt(1.4, 1.21)];
        let new = [pt(1.5, 3.77), pt(1.5, 0.84)];
        let votes = vec![vec![16, 0], vec![0, 16]];
        assert_eq!(
            match_attractors(&prev, &new, &votes, 0.25),
            vec![Some(0), Some(1)]
        );
        assert_eq!(
            match_attractors(&prev, &new, &[], 0.25),
            vec![Some(0), None],
            "by distance alone it would be born"
        );
    }
}
