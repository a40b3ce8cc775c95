//! Pseudo-arclength continuation of a one-parameter family of solutions F(z) = 0,
//! F: R^{n+1} → R^n, z = (p, y) with the parameter p first (φ0 or Ω). Used by every curve of
//! `duffsweep analyze`: harmonic balance (`hb`) and exact periodic orbits (`periodic`).
//!
//! Keller's scheme in scaled coordinates w = z / scale: predictor along the unit tangent t (the
//! null vector of J, oriented by the previous one), corrector by Newton on [F(w); tᵀ(w − w_i) − h]
//! = 0. The step h adapts: it halves when Newton needs more than a few iterations, fails, or the
//! tangent turns by more than `max_turn` radians, and grows by 1.5 (up to `h_max`) after easy
//! steps, so curves are sampled densely near folds and peaks and sparsely elsewhere. Folds (sign
//! changes of dp/ds) are located by bisection on the arclength to |dp/ds| < 1e-10, and the points
//! at the requested parameter values are inserted on each step (Newton at fixed p from the chord,
//! or regula falsi along the arclength). No WGSL twin (host-side analysis).

use nalgebra::{DMatrix, DVector};

/// F(z) and its Jacobian (n × (n+1)); `None` where F cannot be evaluated (e.g. a diverging orbit).
pub type Eval<'a> = dyn Fn(&DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> + 'a;

/// Settings of one continuation run.
#[derive(Clone, Debug)]
pub struct Opts {
    /// Typical size of each component of z (arclength is measured in z / scale).
    pub scale: DVector<f64>,
    pub h0: f64,
    pub h_min: f64,
    pub h_max: f64,
    /// Largest tangent turn per step (radians).
    pub max_turn: f64,
    /// Parameter bounds; the curve is cut exactly at them.
    pub lo: f64,
    pub hi: f64,
    /// Newton: converged when the scaled update is below this.
    pub tol: f64,
    pub max_points: usize,
}

/// Where a traced curve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    /// At a parameter bound.
    Boundary,
    /// Back at its starting point (an isola or closed loop).
    Closed,
    /// The step fell below `h_min`, F could not be evaluated, or `max_points` was reached.
    Stuck,
}

/// One point of a traced curve.
#[derive(Clone, Debug)]
pub struct Point {
    pub z: DVector<f64>,
    /// dp/ds in scaled coordinates (the parameter's component of the unit tangent).
    pub dp: f64,
    pub fold: bool,
    /// At one of the requested parameter values.
    pub on_grid: bool,
}

/// A traced curve, in order along its arclength.
#[derive(Clone, Debug)]
pub struct Curve {
    pub points: Vec<Point>,
    pub start_end: End,
    pub end: End,
}

struct Ctx<'a> {
    f: &'a Eval<'a>,
    o: &'a Opts,
}

impl Ctx<'_> {
    fn to_z(&self, w: &DVector<f64>) -> DVector<f64> {
        w.component_mul(&self.o.scale)
    }
    fn to_w(&self, z: &DVector<f64>) -> DVector<f64> {
        z.component_div(&self.o.scale)
    }
    /// F and the Jacobian with respect to w.
    fn eval_w(&self, w: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let (fz, mut j) = (self.f)(&self.to_z(w))?;
        for c in 0..j.ncols() {
            let s = self.o.scale[c];
            j.column_mut(c).scale_mut(s);
        }
        if fz.iter().chain(j.iter()).all(|v| v.is_finite()) {
            Some((fz, j))
        } else {
            None
        }
    }
    /// Unit null vector of J oriented along `prev`.
    fn tangent(&self, j: &DMatrix<f64>, prev: &DVector<f64>) -> Option<DVector<f64>> {
        let n = j.nrows();
        let mut a = DMatrix::zeros(n + 1, n + 1);
        a.view_mut((0, 0), (n, n + 1)).copy_from(j);
        a.row_mut(n).copy_from(&prev.transpose());
        let mut rhs = DVector::zeros(n + 1);
        rhs[n] = 1.0;
        let t = a.lu().solve(&rhs)?;
        let nrm = t.norm();
        (nrm.is_finite() && nrm > 0.0).then(|| t / nrm)
    }
    /// Newton on [F(w); tᵀ(w − w0) − h] from w0 + h t. Returns (w, iterations).
    fn correct(
        &self,
        w0: &DVector<f64>,
        t: &DVector<f64>,
        h: f64,
    ) -> Option<(DVector<f64>, usize)> {
        let mut w = w0 + t * h;
        let n = w.len() - 1;
        let mut last_dw = f64::INFINITY;
        // One evaluation per iteration; converged when the last update was negligible, or when
        // the residual is at rounding level (near a high-Q resonance updates stall at ~1e-10
        // while F is already ~1e-14).
        for it in 0..=12 {
            let (fz, j) = self.eval_w(&w)?;
            let arc = t.dot(&(&w - w0)) - h;
            let fr = (fz.norm_squared() + arc * arc).sqrt();
            let sc = self.o.tol * (1.0 + w.norm());
            if it > 0 && ((last_dw <= sc && fr <= 1e3 * sc) || (it >= 2 && fr <= 10.0 * sc)) {
                return Some((w, it));
            }
            if it == 12 {
                break;
            }
            let mut a = DMatrix::zeros(n + 1, n + 1);
            a.view_mut((0, 0), (n, n + 1)).copy_from(&j);
            a.row_mut(n).copy_from(&t.transpose());
            let mut r = DVector::zeros(n + 1);
            r.rows_mut(0, n).copy_from(&fz);
            r[n] = arc;
            let dw = a.lu().solve(&r)?;
            w -= &dw;
            last_dw = dw.norm();
            if !w.iter().all(|v| v.is_finite()) {
                return None;
            }
        }
        None
    }
}

/// Newton at fixed parameter z[0] from `guess`; returns the solution in z.
pub fn solve_at(f: &Eval, guess: &DVector<f64>, tol: f64) -> Option<DVector<f64>> {
    let mut z = guess.clone();
    let n = z.len() - 1;
    let mut last_dy = f64::INFINITY;
    // As in `correct`: one evaluation per iteration, converged on a negligible update or a
    // residual at rounding level.
    for it in 0..=40 {
        let (fz, j) = f(&z)?;
        let scale = 1.0 + z.rows(1, n).norm();
        let fr = fz.norm();
        if it > 0
            && ((last_dy <= tol * scale && fr <= 1e3 * tol * scale) || fr <= 10.0 * tol * scale)
        {
            return Some(z);
        }
        if it == 40 {
            break;
        }
        let a = j.view((0, 1), (n, n)).into_owned();
        let dy = a.lu().solve(&fz)?;
        for i in 0..n {
            z[i + 1] -= dy[i];
        }
        last_dy = dy.norm();
        if !z.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    None
}

/// [`solve_at`] for a guess outside plain Newton's reach (a large orbit whose harmonic-balance
/// seed is a few percent off): each Newton step halved, up to 30 times, until it lowers the
/// residual's norm, for at most 100 steps, then polished by `solve_at` (so its convergence
/// test is `solve_at`'s).
pub fn solve_at_damped(f: &Eval, guess: &DVector<f64>, tol: f64) -> Option<DVector<f64>> {
    let mut z = guess.clone();
    let n = z.len() - 1;
    let (mut fz, mut j) = f(&z)?;
    for _ in 0..100 {
        let scale = 1.0 + z.rows(1, n).norm();
        if fz.norm() <= 1e3 * tol * scale {
            break;
        }
        let a = j.view((0, 1), (n, n)).into_owned();
        let dy = a.lu().solve(&fz)?;
        let mut lam = 1.0;
        let mut stepped = false;
        for _ in 0..30 {
            let mut zt = z.clone();
            for i in 0..n {
                zt[i + 1] -= lam * dy[i];
            }
            if zt.iter().all(|v| v.is_finite()) {
                if let Some((ft, jt)) = f(&zt) {
                    if ft.norm() < fz.norm() {
                        (z, fz, j, stepped) = (zt, ft, jt, true);
                        break;
                    }
                }
            }
            lam *= 0.5;
        }
        if !stepped {
            return None;
        }
    }
    solve_at(f, &z, tol)
}

/// Traces the curve through the solution `z0` in one direction (`dir` = ±1 along increasing p
/// where the curve is not vertical there).
fn trace_one(f: &Eval, z0: &DVector<f64>, dir: f64, o: &Opts, grid: &[f64]) -> (Vec<Point>, End) {
    let ctx = Ctx { f, o };
    let n1 = z0.len();
    let w_start = ctx.to_w(z0);
    let mut e0 = DVector::zeros(n1);
    e0[0] = dir;
    let Some((_, j0)) = ctx.eval_w(&w_start) else {
        return (vec![], End::Stuck);
    };
    // Orient the first tangent along +dir in p; if the curve is vertical in p there, along any
    // other axis the null vector has a component on.
    let mut t = match ctx.tangent(&j0, &e0) {
        Some(t) => t,
        None => {
            let mut e1 = DVector::zeros(n1);
            e1[1] = dir;
            match ctx.tangent(&j0, &e1) {
                Some(t) => t,
                None => return (vec![], End::Stuck),
            }
        }
    };
    let t_start = t.clone();
    let mut w = w_start.clone();
    let mut h = o.h0;
    let mut pts = vec![Point {
        z: z0.clone(),
        dp: t[0],
        fold: false,
        on_grid: false,
    }];
    while pts.len() < o.max_points {
        let Some((w1, it)) = ctx.correct(&w, &t, h) else {
            h *= 0.5;
            if h < o.h_min {
                return (pts, End::Stuck);
            }
            continue;
        };
        let Some((_, j1)) = ctx.eval_w(&w1) else {
            h *= 0.5;
            if h < o.h_min {
                return (pts, End::Stuck);
            }
            continue;
        };
        let Some(t1) = ctx.tangent(&j1, &t) else {
            return (pts, End::Stuck);
        };
        let turn = t.dot(&t1).clamp(-1.0, 1.0).acos();
        if (turn > o.max_turn || it > 5) && h > o.h_min * 2.0 {
            h *= 0.5;
            continue;
        }
        let z1 = ctx.to_z(&w1);
        let p1 = z1[0];
        if p1 < o.lo || p1 > o.hi {
            // Cut exactly at the bound.
            let b = if p1 < o.lo { o.lo } else { o.hi };
            let z_prev = &pts.last().unwrap().z;
            if (z_prev[0] - b).abs() <= 1e-14 * (1.0 + b.abs()) {
                return (pts, End::Boundary); // already on the bound
            }
            let a = (b - z_prev[0]) / (p1 - z_prev[0]);
            let mut guess = z_prev + (&z1 - z_prev) * a;
            guess[0] = b;
            if let Some(zb) = solve_at(f, &guess, o.tol) {
                let dp = ctx
                    .eval_w(&ctx.to_w(&zb))
                    .and_then(|(_, jb)| ctx.tangent(&jb, &t1))
                    .map(|tb| tb[0])
                    .unwrap_or(t1[0]);
                pts.push(Point {
                    z: zb,
                    dp,
                    fold: false,
                    on_grid: grid.contains(&b),
                });
            }
            return (pts, End::Boundary);
        }
        // Back at the start: a closed curve.
        if pts.len() > 3 && (&w1 - &w_start).norm() < h.max(1e-6) && t1.dot(&t_start) > 0.9 {
            pts.push(Point {
                z: z0.clone(),
                dp: t_start[0],
                fold: false,
                on_grid: false,
            });
            return (pts, End::Closed);
        }
        // A fold between w and w1: locate it; then the requested parameter values on each
        // monotone piece.
        let z_prev = pts.last().unwrap().z.clone();
        let mut pieces = vec![];
        if t[0] * t1[0] < 0.0 {
            if let Some((pf, hf)) = locate_fold(&ctx, &w, &t, h) {
                pieces.push(((0.0, z_prev.clone()), (hf, pf.z.clone())));
                pieces.push(((hf, pf.z.clone()), (h, z1.clone())));
                let gp = grid_points(&ctx, &w, &t, &pieces[0], grid);
                pts.extend(gp);
                pts.push(pf);
                let gp = grid_points(&ctx, &w, &t, &pieces[1], grid);
                pts.extend(gp);
            }
        } else {
            pieces.push(((0.0, z_prev), (h, z1.clone())));
            let gp = grid_points(&ctx, &w, &t, &pieces[0], grid);
            pts.extend(gp);
        }
        let on_grid = grid.contains(&z1[0]);
        pts.push(Point {
            z: z1,
            dp: t1[0],
            fold: false,
            on_grid,
        });
        w = w1;
        t = t1;
        if it <= 3 {
            h = (h * 1.5).min(o.h_max);
        }
    }
    (pts, End::Stuck)
}

/// Bisection on the arclength step from (w, t) for dp/ds = 0.
fn locate_fold(ctx: &Ctx, w: &DVector<f64>, t: &DVector<f64>, h: f64) -> Option<(Point, f64)> {
    let (mut a, mut b) = (0.0, h);
    let mut best = None;
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        let (wm, _) = ctx.correct(w, t, m)?;
        let (_, jm) = ctx.eval_w(&wm)?;
        let tm = ctx.tangent(&jm, t)?;
        best = Some((wm, tm[0], m));
        if tm[0].abs() < 1e-10 || (b - a) < 1e-14 {
            break;
        }
        if tm[0] * t[0] > 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    best.map(|(wm, dp, m)| {
        (
            Point {
                z: ctx.to_z(&wm),
                dp,
                fold: true,
                on_grid: false,
            },
            m,
        )
    })
}

/// One end of a monotone piece: (arclength, solution).
type PieceEnd = (f64, DVector<f64>);

/// The solutions at the requested parameter values strictly inside one monotone piece of a
/// step, between arclengths a and b from (w, t) with solutions za, zb, in arclength order. Fast
/// path: Newton at fixed parameter from the chord, accepted only if it stays near the chord;
/// otherwise regula falsi on the arclength with the pseudo-arclength corrector, which cannot
/// jump to a neighbouring branch.
fn grid_points(
    ctx: &Ctx,
    w: &DVector<f64>,
    t: &DVector<f64>,
    piece: &(PieceEnd, PieceEnd),
    grid: &[f64],
) -> Vec<Point> {
    let ((a, za), (b, zb)) = piece;
    let (pa, pb) = (za[0], zb[0]);
    let (lo, hi) = (pa.min(pb), pa.max(pb));
    let mut gs: Vec<f64> = grid.iter().copied().filter(|&g| g > lo && g < hi).collect();
    gs.sort_by(|x, y| x.total_cmp(y));
    if pb < pa {
        gs.reverse();
    }
    let chord = (zb - za).norm();
    let mut out = Vec::new();
    for g in gs {
        let frac = (g - pa) / (pb - pa);
        let mut guess = za + (zb - za) * frac;
        guess[0] = g;
        let mut found = solve_at(ctx.f, &guess, ctx.o.tol)
            .filter(|z| (z - &guess).norm() <= 0.25 * chord + 1e-12);
        if found.is_none() {
            // Regula falsi (Illinois) on s ∈ [a, b] for p(s) = g.
            let p_at = |s: f64| -> Option<(f64, DVector<f64>)> {
                let (ws, _) = ctx.correct(w, t, s)?;
                let z = ctx.to_z(&ws);
                Some((z[0] - g, z))
            };
            let (mut s0, mut s1) = (*a, *b);
            let (mut f0, mut f1) = (pa - g, pb - g);
            let mut side = 0;
            for _ in 0..60 {
                let sm = (s0 * f1 - s1 * f0) / (f1 - f0);
                let Some((fm, zm)) = p_at(sm) else { break };
                if fm.abs() <= 1e-9 * (1.0 + g.abs()) {
                    let mut zg = zm.clone();
                    zg[0] = g;
                    found = solve_at(ctx.f, &zg, ctx.o.tol);
                    break;
                }
                if fm * f1 > 0.0 {
                    (s1, f1) = (sm, fm);
                    if side == 1 {
                        f0 *= 0.5;
                    }
                    side = 1;
                } else {
                    (s0, f0) = (sm, fm);
                    if side == -1 {
                        f1 *= 0.5;
                    }
                    side = -1;
                }
            }
        }
        if let Some(z) = found {
            out.push(Point {
                z,
                dp: f64::NAN,
                fold: false,
                on_grid: true,
            });
        }
    }
    out
}

/// Traces the whole curve through `z0`: both directions, joined (or one loop if closed).
pub fn trace(f: &Eval, z0: &DVector<f64>, o: &Opts, grid: &[f64]) -> Curve {
    let (mut fwd, end) = trace_one(f, z0, 1.0, o, grid);
    // (empty when F cannot be evaluated at the seed)
    if let Some(p) = fwd.first_mut() {
        p.on_grid = grid.contains(&z0[0]);
    }
    if end == End::Closed {
        return Curve {
            points: fwd,
            start_end: End::Closed,
            end,
        };
    }
    let (bwd, start_end) = trace_one(f, z0, -1.0, o, grid);
    let mut points: Vec<Point> = bwd.into_iter().skip(1).rev().collect();
    points.extend(fwd);
    Curve {
        points,
        start_end,
        end,
    }
}
