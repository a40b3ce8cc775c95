//! All branches of a one-parameter solution family: seeds (solutions found independently at the
//! requested parameter values) → continuation of each connected component that a seed lies on
//! (`continuation`) → branches (the pieces between folds) → stability. Shared by `hb` and
//! `periodic`. No WGSL twin.
//!
//! Stability under phase control is inferred as the paper does (Sect. 4): on the component that
//! reaches the low end of the parameter range, the piece there is stable; on a component whose
//! lowest parameter is a fold (an isola), the piece leaving that fold at the higher frequency is
//! stable; stability alternates across every fold. This is a heuristic; the ensemble numerics
//! decide where they disagree (see README).

use super::continuation::{trace, Curve, End, Eval, Opts, Point};
use nalgebra::DVector;

/// One point of one branch.
#[derive(Clone, Debug)]
pub struct BranchPoint {
    pub z: DVector<f64>,
    pub branch: usize,
    /// Inferred (phase control) or computed (frequency control) stability; set by the caller
    /// for the latter.
    pub stable: bool,
    pub fold: bool,
    /// True at the requested parameter values (as opposed to the adaptive points in between).
    pub on_grid: bool,
}

/// A connected piece of the solution set, as traced.
#[derive(Clone, Debug)]
pub struct Component {
    pub points: Vec<(Point, bool)>,
    pub closed: bool,
    pub start_end: End,
    pub end: End,
}

/// Traces every component that one of `seeds` lies on. `same(a, b)` says whether two solutions
/// at the same parameter value are the same point.
pub fn components(
    f: &Eval,
    seeds: &[DVector<f64>],
    opts: &Opts,
    grid: &[f64],
    same: &dyn Fn(&DVector<f64>, &DVector<f64>) -> bool,
) -> Vec<Component> {
    let mut done = vec![false; seeds.len()];
    let mut out = Vec::new();
    for i in 0..seeds.len() {
        if done[i] {
            continue;
        }
        let curve: Curve = trace(f, &seeds[i], opts, grid);
        let closed = curve.end == End::Closed;
        let pts: Vec<(Point, bool)> = curve
            .points
            .iter()
            .map(|p| (p.clone(), p.on_grid))
            .collect();
        for (k, s) in seeds.iter().enumerate() {
            if !done[k]
                && pts
                    .iter()
                    .any(|(p, g)| *g && p.z[0] == s[0] && same(&p.z, s))
            {
                done[k] = true;
            }
        }
        // The seed itself lies on the curve even if the grid insertion missed it (e.g. a
        // single-valued range).
        done[i] = true;
        out.push(Component {
            points: pts,
            closed,
            start_end: curve.start_end,
            end: curve.end,
        });
    }
    out
}

/// Splits components into branches at folds (a fold point ends one branch and starts the next)
/// and infers phase-control stability. `freq` extracts the frequency from z. Branch ids are
/// consecutive across components.
pub fn branches(
    comps: &[Component],
    lo: f64,
    freq: &dyn Fn(&DVector<f64>) -> f64,
) -> Vec<BranchPoint> {
    let mut out = Vec::new();
    let mut next_id = 0;
    for c in comps {
        let mut pts = c.points.clone();
        if pts.is_empty() {
            continue;
        }
        // A closed loop starts at its first fold, so no branch is split at the seam.
        if c.closed {
            if let Some(k) = pts.iter().position(|(p, _)| p.fold) {
                pts.pop(); // the repeated start point
                pts.rotate_left(k);
                let first = pts[0].clone();
                pts.push(first);
            }
        }
        let mut segs: Vec<Vec<(Point, bool)>> = vec![vec![]];
        for (p, g) in pts {
            let fold = p.fold;
            segs.last_mut().unwrap().push((p.clone(), g));
            if fold && segs.last().unwrap().len() > 1 {
                segs.push(vec![(p, g)]);
            }
        }
        // A fold as the very last point (a loop's seam) ends its branch; it starts none.
        if segs.len() > 1 && segs.last().unwrap().len() == 1 {
            segs.pop();
        }
        segs.retain(|s| !s.is_empty());
        // Where is the component's lowest parameter?
        let (mut si, mut pi, mut pmin) = (0, 0, f64::INFINITY);
        for (a, s) in segs.iter().enumerate() {
            for (b, (p, _)) in s.iter().enumerate() {
                if p.z[0] < pmin {
                    (si, pi, pmin) = (a, b, p.z[0]);
                }
            }
        }
        let at_fold = segs[si][pi].0.fold && (pmin - lo).abs() > 1e-12;
        let stable_seg = if at_fold {
            // The fold joins segment si and its neighbour: pick the higher-frequency one.
            let other = if pi == 0 {
                si.checked_sub(1)
                    .or(if c.closed { Some(segs.len() - 1) } else { None })
            } else {
                (si + 1 < segs.len())
                    .then_some(si + 1)
                    .or(if c.closed { Some(0) } else { None })
            };
            match other {
                Some(o) => {
                    let mean = |s: &Vec<(Point, bool)>| {
                        s.iter().map(|(p, _)| freq(&p.z)).sum::<f64>() / s.len() as f64
                    };
                    if mean(&segs[o]) > mean(&segs[si]) {
                        o
                    } else {
                        si
                    }
                }
                None => si,
            }
        } else {
            si
        };
        for (a, s) in segs.iter().enumerate() {
            let stable = (a as i64 - stable_seg as i64) % 2 == 0;
            for (p, g) in s {
                out.push(BranchPoint {
                    z: p.z.clone(),
                    branch: next_id,
                    stable,
                    fold: p.fold,
                    on_grid: *g,
                });
            }
            next_id += 1;
        }
    }
    out
}

/// Keeps the points with parameter in [lo, hi] (all of them on the grid when lo == hi).
pub fn restrict(points: Vec<BranchPoint>, lo: f64, hi: f64) -> Vec<BranchPoint> {
    points
        .into_iter()
        .filter(|p| {
            if lo == hi {
                p.on_grid && p.z[0] == lo
            } else {
                p.z[0] >= lo - 1e-12 && p.z[0] <= hi + 1e-12
            }
        })
        .collect()
}
