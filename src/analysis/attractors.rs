//! Attractors and their basins: the settled trajectories of a sweep grouped by parameter set and
//! clustered by where they ended (frequency, amplitude, amplitude2, phase lag), so each group's
//! distinct periodic states, and the share of initial conditions reaching each, can be read off
//! (`duffsweep analyze attractors`). Pure host code on the observables; no WGSL twin.
//!
//! Clustering is single linkage on a grid: each coordinate is cut into cells of width
//! `tol · scale` (scale: the group's largest |value| of that coordinate among settled rows, and π
//! for the phase lag, which wraps around at ±π), and occupied cells that touch (including
//! diagonally) belong to one attractor. Two settled rows closer than `tol · scale` in every
//! coordinate therefore always share an attractor, and two rows in one attractor are joined by a
//! chain of such steps. Linear in the number of rows.

use std::collections::HashMap;
use std::f64::consts::PI;

/// Coordinates an outcome is clustered on.
pub const COORDS: usize = 4;
/// Index of the phase lag in a point (the coordinate that wraps).
const PHASE: usize = 3;

/// How a trajectory ended, as the sweep's `status` column says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// Settled on a periodic state (`ok`): clustered into attractors.
    Periodic,
    Unsettled,
    Irregular,
    Diverged,
}

impl Kind {
    /// From the sweep's `status` text.
    pub fn parse(s: &str) -> Option<Kind> {
        match s {
            "ok" => Some(Kind::Periodic),
            "unsettled" => Some(Kind::Unsettled),
            // A period-p state (p ≥ 2, found from sections): not clustered by its one-period
            // observables, which vary from period to period.
            "irregular" | "subharmonic" | "chaotic" => Some(Kind::Irregular),
            "diverged" => Some(Kind::Diverged),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Kind::Periodic => "periodic",
            Kind::Unsettled => "unsettled",
            Kind::Irregular => "irregular",
            Kind::Diverged => "diverged",
        }
    }
}

/// One trajectory's outcome.
#[derive(Clone, Copy, Debug)]
pub struct Outcome {
    /// Index of its parameter set.
    pub group: usize,
    pub kind: Kind,
    /// frequency, amplitude, amplitude2 (NaN where the model has no x2), phase_lag.
    pub point: [f64; COORDS],
}

/// One attractor of one group, or one group's trajectories of one non-periodic kind.
#[derive(Clone, Debug)]
pub struct Basin {
    pub group: usize,
    pub kind: Kind,
    /// 1, 2, … within the group in order of increasing amplitude; 0 for the non-periodic kinds.
    pub id: usize,
    /// Trajectories in it, and their share of the group's.
    pub count: usize,
    pub fraction: f64,
    /// Mean point (the phase lag as a circular mean); NaN for the non-periodic kinds.
    pub mean: [f64; COORDS],
    /// Largest extent over the members of any coordinate, relative to its scale.
    pub spread: f64,
    /// Index (in the input) of its first member.
    pub first: usize,
}

/// The result: every group's basins (periodic attractors first, by id; then the non-periodic
/// kinds present), and each outcome's attractor id (0 for a non-periodic one).
#[derive(Clone, Debug)]
pub struct Classification {
    pub basins: Vec<Basin>,
    pub labels: Vec<usize>,
}

impl Classification {
    /// Number of periodic attractors of each of `groups` parameter sets.
    pub fn attractors_per_group(&self, groups: usize) -> Vec<usize> {
        let mut n = vec![0usize; groups];
        for b in self.basins.iter().filter(|b| b.kind == Kind::Periodic) {
            n[b.group] += 1;
        }
        n
    }
    /// Trajectories that did not settle on a periodic state (all groups).
    pub fn not_settled(&self) -> usize {
        self.basins
            .iter()
            .filter(|b| b.kind != Kind::Periodic)
            .map(|b| b.count)
            .sum()
    }
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        parent[ra.max(rb)] = ra.min(rb);
    }
}

/// Wrapped difference of two phases, in [0, π].
fn phase_dist(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}

/// Clusters the outcomes of `groups` parameter sets with relative tolerance `tol` (> 0).
pub fn classify(outcomes: &[Outcome], groups: usize, tol: f64) -> Classification {
    // Scales per group and coordinate (phase: π).
    let mut scale = vec![[0.0f64; COORDS]; groups];
    for o in outcomes.iter().filter(|o| o.kind == Kind::Periodic) {
        for k in 0..COORDS {
            if k != PHASE && o.point[k].is_finite() {
                scale[o.group][k] = scale[o.group][k].max(o.point[k].abs());
            }
        }
    }
    for s in &mut scale {
        for (k, v) in s.iter_mut().enumerate() {
            *v = if k == PHASE {
                PI
            } else if *v > 0.0 {
                *v
            } else {
                1.0
            };
        }
    }
    // Phase cells around the circle: `m` cells of width ≥ tol·π, indices wrap modulo m.
    let m_phase = ((2.0 / tol).floor() as i64).max(1);
    let cell_of = |o: &Outcome| -> [i64; COORDS] {
        let mut c = [0i64; COORDS];
        for k in 0..COORDS {
            let v = o.point[k];
            c[k] = if !v.is_finite() {
                0
            } else if k == PHASE {
                let t = (v + PI).rem_euclid(2.0 * PI) / (2.0 * PI);
                ((t * m_phase as f64).floor() as i64).rem_euclid(m_phase)
            } else {
                (v / (tol * scale[o.group][k])).floor() as i64
            };
        }
        c
    };
    // Occupied cells and the union-find over them.
    let mut cells: HashMap<(usize, [i64; COORDS]), usize> = HashMap::new();
    let mut cell_of_row = vec![usize::MAX; outcomes.len()];
    for (r, o) in outcomes.iter().enumerate() {
        if o.kind != Kind::Periodic {
            continue;
        }
        let n = cells.len();
        cell_of_row[r] = *cells.entry((o.group, cell_of(o))).or_insert(n);
    }
    let mut parent: Vec<usize> = (0..cells.len()).collect();
    let keys: Vec<((usize, [i64; COORDS]), usize)> = cells.iter().map(|(k, &v)| (*k, v)).collect();
    for ((g, c), idx) in keys {
        for code in 0..3i64.pow(COORDS as u32) {
            let mut nb = c;
            let mut rest = code;
            for (k, cell) in nb.iter_mut().enumerate() {
                let d = rest % 3 - 1;
                rest /= 3;
                *cell += d;
                if k == PHASE {
                    *cell = cell.rem_euclid(m_phase);
                }
            }
            if let Some(&j) = cells.get(&(g, nb)) {
                union(&mut parent, idx, j);
            }
        }
    }
    // Clusters per group: members, then ids by increasing mean amplitude.
    let mut members: HashMap<usize, Vec<usize>> = HashMap::new();
    for (r, &c) in cell_of_row.iter().enumerate() {
        if c != usize::MAX {
            members.entry(find(&mut parent, c)).or_default().push(r);
        }
    }
    let mut totals = vec![0usize; groups];
    for o in outcomes {
        totals[o.group] += 1;
    }
    let mut basins: Vec<Basin> = members
        .into_values()
        .map(|rows| {
            let o0 = outcomes[rows[0]];
            let g = o0.group;
            let mut mean = [0.0; COORDS];
            let (mut ps, mut pc) = (0.0, 0.0);
            for &r in &rows {
                let p = outcomes[r].point;
                for k in 0..COORDS {
                    if k == PHASE {
                        ps += p[k].sin();
                        pc += p[k].cos();
                    } else {
                        mean[k] += p[k];
                    }
                }
            }
            for (k, v) in mean.iter_mut().enumerate() {
                *v = if k == PHASE {
                    ps.atan2(pc)
                } else {
                    *v / rows.len() as f64
                };
            }
            let mut spread: f64 = 0.0;
            for k in 0..COORDS {
                let vals = rows.iter().map(|&r| outcomes[r].point[k]);
                let ext = if k == PHASE {
                    vals.map(|v| phase_dist(v, mean[PHASE])).fold(0.0, f64::max) * 2.0
                } else {
                    let (lo, hi) = vals
                        .filter(|v| v.is_finite())
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                            (a.min(v), b.max(v))
                        });
                    if hi >= lo {
                        hi - lo
                    } else {
                        0.0
                    }
                };
                spread = spread.max(ext / scale[g][k]);
            }
            Basin {
                group: g,
                kind: Kind::Periodic,
                id: 0,
                count: rows.len(),
                fraction: rows.len() as f64 / totals[g] as f64,
                mean,
                spread,
                first: rows[0],
            }
        })
        .collect();
    basins.sort_by(|a, b| {
        (a.group, a.mean[1], a.mean[0], a.first)
            .partial_cmp(&(b.group, b.mean[1], b.mean[0], b.first))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut next = vec![1usize; groups];
    let mut id_of_first: HashMap<usize, usize> = HashMap::new();
    for b in &mut basins {
        b.id = next[b.group];
        next[b.group] += 1;
        id_of_first.insert(b.first, b.id);
    }
    let mut labels = vec![0usize; outcomes.len()];
    {
        // Each row's cluster root → the id of the basin whose first member shares it.
        let mut id_of_root: HashMap<usize, usize> = HashMap::new();
        for b in &basins {
            id_of_root.insert(find(&mut parent, cell_of_row[b.first]), b.id);
        }
        for (r, &c) in cell_of_row.iter().enumerate() {
            if c != usize::MAX {
                labels[r] = id_of_root[&find(&mut parent, c)];
            }
        }
    }
    // Non-periodic kinds, one entry per group and kind present.
    let mut other: HashMap<(usize, Kind), (usize, usize)> = HashMap::new();
    for (r, o) in outcomes.iter().enumerate() {
        if o.kind != Kind::Periodic {
            other.entry((o.group, o.kind)).or_insert((0, r)).0 += 1;
        }
    }
    for ((g, kind), (count, first)) in other {
        basins.push(Basin {
            group: g,
            kind,
            id: 0,
            count,
            fraction: count as f64 / totals[g] as f64,
            mean: [f64::NAN; COORDS],
            spread: f64::NAN,
            first,
        });
    }
    let rank = |k: Kind| match k {
        Kind::Periodic => 0,
        Kind::Unsettled => 1,
        Kind::Irregular => 2,
        Kind::Diverged => 3,
    };
    basins.sort_by_key(|b| (b.group, rank(b.kind), b.id));
    Classification { basins, labels }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn o(group: usize, kind: Kind, w: f64, a: f64, lag: f64) -> Outcome {
        Outcome {
            group,
            kind,
            point: [w, a, f64::NAN, lag],
        }
    }

    #[test]
    fn two_states_and_the_others_are_told_apart() {
        let mut v = Vec::new();
        for i in 0..50 {
            let e = 1e-6 * i as f64;
            v.push(o(0, Kind::Periodic, 1.7, 4.439 + e, 0.865));
            v.push(o(0, Kind::Periodic, 1.7, 0.535 - e, 3.0505));
        }
        v.push(o(0, Kind::Unsettled, 1.7, 2.0, 1.0));
        v.push(o(1, Kind::Periodic, 2.0, 0.33, -PI + 1e-4));
        v.push(o(1, Kind::Periodic, 2.0, 0.33, PI - 1e-4)); // the same lag across ±π
        v.push(o(1, Kind::Diverged, f64::NAN, f64::NAN, f64::NAN));
        let c = classify(&v, 2, 1e-3);
        let ids: Vec<(usize, Kind, usize, usize)> = c
            .basins
            .iter()
            .map(|b| (b.group, b.kind, b.id, b.count))
            .collect();
        assert_eq!(
            ids,
            vec![
                (0, Kind::Periodic, 1, 50),
                (0, Kind::Periodic, 2, 50),
                (0, Kind::Unsettled, 0, 1),
                (1, Kind::Periodic, 1, 2),
                (1, Kind::Diverged, 0, 1),
            ]
        );
        assert!((c.basins[0].mean[1] - (0.535 - 24.5e-6)).abs() < 1e-12);
        assert!((c.basins[3].mean[3].abs() - PI).abs() < 1e-3);
        assert_eq!(c.labels[0], 2);
        assert_eq!(c.labels[1], 1);
        assert_eq!(c.labels[100], 0);
        let f: f64 = c
            .basins
            .iter()
            .filter(|b| b.group == 0)
            .map(|b| b.fraction)
            .sum();
        assert!((f - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_tolerance_decides_what_is_one_state() {
        // Two states 1e-2 apart (relative) in amplitude: one at tol 2e-2, two at tol 1e-3.
        let v = vec![
            o(0, Kind::Periodic, 1.0, 1.0, 0.5),
            o(0, Kind::Periodic, 1.0, 0.99, 0.5),
        ];
        assert_eq!(classify(&v, 1, 2e-2).basins.len(), 1);
        assert_eq!(classify(&v, 1, 1e-3).basins.len(), 2);
        // A chain of close points is one state (single linkage).
        let chain: Vec<Outcome> = (0..100)
            .map(|i| o(0, Kind::Periodic, 1.0, 1.0 + 5e-4 * i as f64, 0.5))
            .collect();
        assert_eq!(classify(&chain, 1, 1e-3).basins.len(), 1);
    }
}
