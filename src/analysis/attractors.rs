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
//!
//! It runs in passes that hold no row: `Scales` (the scales), `Clusterer` (per-cell aggregates:
//! count, sums, extremes, first member), `Clusters::label` (a row's id from its cell), so a file
//! of any length is clustered in memory proportional to its parameter sets and occupied cells;
//! `classify` runs them over a slice.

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
    /// Largest extent over the members of any coordinate, relative to its scale (the phase lag's:
    /// twice its farthest member's distance from the circular mean; 2 where the members reach
    /// the mean's antipode, within one phase cell).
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
        attractors_per_group(&self.basins, groups)
    }
    /// Trajectories that did not settle on a periodic state (all groups).
    pub fn not_settled(&self) -> usize {
        not_settled(&self.basins)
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

/// A phase brought into [−π, π) the way the phase cells cut it, so a cell's phases form one
/// interval.
fn unwrap_phase(v: f64) -> f64 {
    (v + PI).rem_euclid(2.0 * PI) - PI
}

/// The first pass over the outcomes: each group's scale per coordinate (its settled rows'
/// largest |value|). Memory: one entry per parameter set.
#[derive(Clone, Debug)]
pub struct Scales {
    tol: f64,
    max: Vec<[f64; COORDS]>,
}

impl Scales {
    /// For relative tolerance `tol` (> 0).
    pub fn new(tol: f64) -> Scales {
        Scales {
            tol,
            max: Vec::new(),
        }
    }

    pub fn observe(&mut self, o: &Outcome) {
        if self.max.len() <= o.group {
            self.max.resize(o.group + 1, [0.0; COORDS]);
        }
        if o.kind != Kind::Periodic {
            return;
        }
        for k in 0..COORDS {
            if k != PHASE && o.point[k].is_finite() {
                self.max[o.group][k] = self.max[o.group][k].max(o.point[k].abs());
            }
        }
    }

    /// The clustering of `groups` parameter sets (at least those observed) on these scales.
    pub fn finish(self, groups: usize) -> Clusterer {
        let mut scale = self.max;
        scale.resize(groups.max(scale.len()), [0.0; COORDS]);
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
        let cells = Cells {
            tol: self.tol,
            // Phase cells around the circle: `m` cells of width ≥ tol·π, indices wrap modulo m.
            m_phase: ((2.0 / self.tol).floor() as i64).max(1),
            scale,
        };
        Clusterer {
            totals: vec![0; cells.scale.len()],
            cells,
            index: HashMap::new(),
            aggs: Vec::new(),
            other: HashMap::new(),
        }
    }
}

/// How outcomes are cut into cells.
#[derive(Clone, Debug)]
struct Cells {
    tol: f64,
    m_phase: i64,
    scale: Vec<[f64; COORDS]>,
}

type CellKey = (usize, [i64; COORDS]);

impl Cells {
    fn key(&self, o: &Outcome) -> CellKey {
        let mut c = [0i64; COORDS];
        for k in 0..COORDS {
            let v = o.point[k];
            c[k] = if !v.is_finite() {
                0
            } else if k == PHASE {
                let t = (v + PI).rem_euclid(2.0 * PI) / (2.0 * PI);
                ((t * self.m_phase as f64).floor() as i64).rem_euclid(self.m_phase)
            } else {
                (v / (self.tol * self.scale[o.group][k])).floor() as i64
            };
        }
        (o.group, c)
    }
}

/// What one occupied cell holds of its members: enough for the means, extents and first member
/// of the attractor it belongs to.
#[derive(Clone, Debug)]
struct CellAgg {
    group: usize,
    count: usize,
    first: usize,
    /// Sums of the non-phase coordinates (NaN stays NaN: amplitude2 of a one-mode model).
    sum: [f64; COORDS],
    sin: f64,
    cos: f64,
    /// Smallest and largest finite value of each coordinate (the phase unwrapped as its cell
    /// cuts it).
    lo: [f64; COORDS],
    hi: [f64; COORDS],
    /// The phases (as given) of the smallest and largest unwrapped one.
    phase_lo: f64,
    phase_hi: f64,
}

/// The second pass: outcomes added in input order, aggregated per occupied cell (settled rows)
/// or per group and kind (the others). Memory: one entry per occupied cell and parameter set,
/// independent of how many rows fall into them.
#[derive(Clone, Debug)]
pub struct Clusterer {
    cells: Cells,
    totals: Vec<usize>,
    index: HashMap<CellKey, usize>,
    aggs: Vec<CellAgg>,
    other: HashMap<(usize, Kind), (usize, usize)>,
}

impl Clusterer {
    /// Adds outcome `o`, row `row` of the input (rows added in increasing order). True when it is
    /// the first row of its cell or of its group's kind: the only rows a basin can name as its
    /// first member.
    pub fn add(&mut self, row: usize, o: &Outcome) -> bool {
        if self.totals.len() <= o.group {
            self.totals.resize(o.group + 1, 0);
        }
        self.totals[o.group] += 1;
        if o.kind != Kind::Periodic {
            let e = self.other.entry((o.group, o.kind));
            let new = matches!(e, std::collections::hash_map::Entry::Vacant(_));
            e.or_insert((0, row)).0 += 1;
            return new;
        }
        let key = self.cells.key(o);
        let n = self.aggs.len();
        let i = *self.index.entry(key).or_insert(n);
        let new = i == n;
        if new {
            self.aggs.push(CellAgg {
                group: o.group,
                count: 0,
                first: row,
                sum: [0.0; COORDS],
                sin: 0.0,
                cos: 0.0,
                lo: [f64::INFINITY; COORDS],
                hi: [f64::NEG_INFINITY; COORDS],
                phase_lo: f64::NAN,
                phase_hi: f64::NAN,
            });
        }
        let a = &mut self.aggs[i];
        a.count += 1;
        for k in 0..COORDS {
            let v = o.point[k];
            let w = if k == PHASE {
                a.sin += v.sin();
                a.cos += v.cos();
                unwrap_phase(v)
            } else {
                a.sum[k] += v;
                v
            };
            if w.is_finite() {
                if w < a.lo[k] {
                    a.lo[k] = w;
                    if k == PHASE {
                        a.phase_lo = v;
                    }
                }
                if w > a.hi[k] {
                    a.hi[k] = w;
                    if k == PHASE {
                        a.phase_hi = v;
                    }
                }
            }
        }
        new
    }

    /// Joins touching cells into attractors and numbers them.
    pub fn finish(self) -> Clusters {
        let Clusterer {
            cells,
            totals,
            index,
            aggs,
            other,
        } = self;
        let mut parent: Vec<usize> = (0..aggs.len()).collect();
        for (&(g, c), &idx) in &index {
            for code in 0..3i64.pow(COORDS as u32) {
                let mut nb = c;
                let mut rest = code;
                for (k, cell) in nb.iter_mut().enumerate() {
                    let d = rest % 3 - 1;
                    rest /= 3;
                    *cell += d;
                    if k == PHASE {
                        *cell = cell.rem_euclid(cells.m_phase);
                    }
                }
                if let Some(&j) = index.get(&(g, nb)) {
                    union(&mut parent, idx, j);
                }
            }
        }
        // Each cluster's cells, in order of their first member.
        let mut members: HashMap<usize, Vec<usize>> = HashMap::new();
        for i in 0..aggs.len() {
            members.entry(find(&mut parent, i)).or_default().push(i);
        }
        let mut basins: Vec<(usize, Basin)> = members
            .into_iter()
            .map(|(root, cl)| (root, periodic_basin(&cells, &totals, &aggs, &cl)))
            .collect();
        basins.sort_by(|(_, a), (_, b)| {
            (a.group, a.mean[1], a.mean[0], a.first)
                .partial_cmp(&(b.group, b.mean[1], b.mean[0], b.first))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let mut next = vec![1usize; totals.len()];
        let mut id_of_root = vec![0usize; aggs.len()];
        for (root, b) in &mut basins {
            b.id = next[b.group];
            next[b.group] += 1;
            id_of_root[*root] = b.id;
        }
        let label: HashMap<CellKey, usize> = index
            .into_iter()
            .map(|(k, i)| (k, id_of_root[find(&mut parent, i)]))
            .collect();
        let mut basins: Vec<Basin> = basins.into_iter().map(|(_, b)| b).collect();
        // Non-periodic kinds, one entry per group and kind present.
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
        Clusters {
            basins,
            cells,
            label,
        }
    }
}

/// One attractor from its cells (indices into `aggs`, in order of first member).
fn periodic_basin(cells: &Cells, totals: &[usize], aggs: &[CellAgg], cl: &[usize]) -> Basin {
    let first_cell = cl[0];
    let g = aggs[first_cell].group;
    let count: usize = cl.iter().map(|&i| aggs[i].count).sum();
    let (mut sin, mut cos) = (0.0, 0.0);
    let mut mean = [0.0; COORDS];
    for &i in cl {
        let a = &aggs[i];
        sin += a.sin;
        cos += a.cos;
        for k in 0..COORDS {
            if k != PHASE {
                mean[k] += a.sum[k];
            }
        }
    }
    for (k, v) in mean.iter_mut().enumerate() {
        *v = if k == PHASE {
            sin.atan2(cos)
        } else {
            *v / count as f64
        };
    }
    let mut spread: f64 = 0.0;
    for k in 0..COORDS {
        let ext = if k == PHASE {
            // The farthest member from the circular mean, over each cell's interval of phases:
            // at an end, or π where the interval holds the mean's antipode (an upper bound within
            // one cell's width of the farthest member then).
            let anti = unwrap_phase(mean[PHASE] + PI);
            cl.iter()
                .filter(|&&i| aggs[i].lo[k] <= aggs[i].hi[k])
                .map(|&i| {
                    let (lo, hi) = (aggs[i].lo[k], aggs[i].hi[k]);
                    if lo <= anti && anti <= hi {
                        PI
                    } else {
                        phase_dist(aggs[i].phase_lo, mean[PHASE])
                            .max(phase_dist(aggs[i].phase_hi, mean[PHASE]))
                    }
                })
                .fold(0.0, f64::max)
                * 2.0
        } else {
            let lo = cl
                .iter()
                .map(|&i| aggs[i].lo[k])
                .fold(f64::INFINITY, f64::min);
            let hi = cl
                .iter()
                .map(|&i| aggs[i].hi[k])
                .fold(f64::NEG_INFINITY, f64::max);
            if hi >= lo {
                hi - lo
            } else {
                0.0
            }
        };
        spread = spread.max(ext / cells.scale[g][k]);
    }
    Basin {
        group: g,
        kind: Kind::Periodic,
        id: 0,
        count,
        fraction: count as f64 / totals[g] as f64,
        mean,
        spread,
        first: aggs[first_cell].first,
    }
}

/// The clustering's result: every group's basins (periodic attractors first, by id; then the
/// non-periodic kinds present), and each occupied cell's attractor id, so a third pass can label
/// rows without holding them.
#[derive(Clone, Debug)]
pub struct Clusters {
    pub basins: Vec<Basin>,
    cells: Cells,
    label: HashMap<CellKey, usize>,
}

impl Clusters {
    /// The attractor id of an outcome that was added (0 for a non-periodic one).
    pub fn label(&self, o: &Outcome) -> usize {
        if o.kind != Kind::Periodic {
            return 0;
        }
        self.label.get(&self.cells.key(o)).copied().unwrap_or(0)
    }
}

/// Number of periodic attractors of each of `groups` parameter sets.
pub fn attractors_per_group(basins: &[Basin], groups: usize) -> Vec<usize> {
    let mut n = vec![0usize; groups];
    for b in basins.iter().filter(|b| b.kind == Kind::Periodic) {
        n[b.group] += 1;
    }
    n
}

/// Trajectories that did not settle on a periodic state (all groups).
pub fn not_settled(basins: &[Basin]) -> usize {
    basins
        .iter()
        .filter(|b| b.kind != Kind::Periodic)
        .map(|b| b.count)
        .sum()
}

/// Clusters the outcomes of `groups` parameter sets with relative tolerance `tol` (> 0): the
/// two passes and the labelling over a slice in memory.
pub fn classify(outcomes: &[Outcome], groups: usize, tol: f64) -> Classification {
    let mut s = Scales::new(tol);
    for o in outcomes {
        s.observe(o);
    }
    let mut c = s.finish(groups);
    for (r, o) in outcomes.iter().enumerate() {
        c.add(r, o);
    }
    let c = c.finish();
    let labels = outcomes.iter().map(|o| c.label(o)).collect();
    Classification {
        basins: c.basins,
        labels,
    }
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

    #[test]
    fn the_cell_aggregates_give_what_the_rows_give() {
        // Three states in each of two groups, one with its phase lag scattered across ±π, and
        // every 17th row unsettled; the attractors' counts, first members, means and spreads
        // against those computed from their member rows directly.
        let mut seed = 12345u64;
        let mut r = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let states = [(1.7, 4.4, 0.86), (1.7, 0.53, PI), (1.71, 2.0, -1.0)];
        let mut v = Vec::new();
        for i in 0..3000 {
            let (w, a, lag) = states[(i / 2) % 3];
            let lag = (lag + 4e-4 * r() + PI).rem_euclid(2.0 * PI) - PI;
            let kind = if i % 17 == 0 {
                Kind::Unsettled
            } else {
                Kind::Periodic
            };
            v.push(o(i % 2, kind, w + 1e-7 * r(), a * (1.0 + 2e-4 * r()), lag));
        }
        let c = classify(&v, 2, 1e-3);
        assert_eq!(c.attractors_per_group(2), vec![3, 3]);
        for b in c.basins.iter().filter(|b| b.kind == Kind::Periodic) {
            let rows: Vec<usize> = (0..v.len())
                .filter(|&r| {
                    v[r].group == b.group && v[r].kind == Kind::Periodic && c.labels[r] == b.id
                })
                .collect();
            assert_eq!(b.count, rows.len());
            assert_eq!(b.first, rows[0]);
            for k in [0, 1] {
                let mean = rows.iter().map(|&r| v[r].point[k]).sum::<f64>() / rows.len() as f64;
                assert!((b.mean[k] - mean).abs() <= 1e-13 * mean.abs());
            }
            let (s, cs) = rows.iter().fold((0.0, 0.0), |(s, cs), &r| {
                (s + v[r].point[PHASE].sin(), cs + v[r].point[PHASE].cos())
            });
            assert!(phase_dist(b.mean[PHASE], s.atan2(cs)) < 1e-13);
            // The group's scale of a coordinate: its settled rows' largest |value|.
            let scale = |k: usize| {
                (0..v.len())
                    .filter(|&r| v[r].group == b.group && v[r].kind == Kind::Periodic)
                    .map(|r| v[r].point[k].abs())
                    .fold(0.0, f64::max)
            };
            let mut spread: f64 = 0.0;
            for k in [0, 1] {
                let (lo, hi) = rows
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, z), &r| {
                        (a.min(v[r].point[k]), z.max(v[r].point[k]))
                    });
                spread = spread.max((hi - lo) / scale(k));
            }
            let far = rows
                .iter()
                .map(|&r| phase_dist(v[r].point[PHASE], b.mean[PHASE]))
                .fold(0.0, f64::max);
            spread = spread.max(2.0 * far / PI);
            assert!(
                (b.spread - spread).abs() <= 1e-12 * spread,
                "{} {spread}",
                b.spread
            );
        }
        // The state across ±π is one attractor, and its mean lag is at ±π.
        let across = c
            .basins
            .iter()
            .find(|b| b.kind == Kind::Periodic && (b.mean[1] - 0.53).abs() < 0.01)
            .unwrap();
        assert!((across.mean[PHASE].abs() - PI).abs() < 1e-4);
        assert_eq!(c.not_settled(), (0..3000).filter(|i| i % 17 == 0).count());
    }
}
