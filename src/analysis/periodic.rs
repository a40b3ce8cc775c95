//! Exact periodic orbits (no harmonic truncation) by shooting with Newton and pseudo-arclength
//! continuation. No WGSL twin; the equations of motion are the kernels' own (`kernels::rhs`),
//! evaluated on dual numbers so the shooting Jacobian and the monodromy matrix are exact.
//!
//! The drive is f0 cos(Ωt); one period T = 2π/Ω is integrated in f64 by fixed-step
//! Dormand–Prince 5 (`ode`) with `steps` steps (default 4096; the step is T/steps), carrying the
//! quadratures a = (2/T)∫x cos Ωt, b = (2/T)∫x sin Ωt of the fundamental harmonic.
//! - forced: unknowns (x(0), v(0)) at each Ω, equations x(T) = x(0), v(T) = v(0); stability from
//!   the Floquet multipliers (eigenvalues of the monodromy matrix): stable iff all |μ| < 1.
//! - self-sustained and coupled (phase control): unknowns the initial state and Ω at each φ0,
//!   equations periodicity plus a sin φ0 − b cos φ0 = 0 (the fundamental of x (x1) lags the
//!   force by exactly φ0, with a cos φ0 + b sin φ0 > 0): precisely the steady state the sliding
//!   one-period phase fit converges to. Stability is inferred from the folds (`family`).
//!
//! Seeds come from harmonic balance at the requested parameter values (converged by Newton, damped
//! where plain Newton fails); every component a seed converges onto is traced through its folds
//! within the requested range.

use super::continuation::{solve_at, solve_at_damped, Eval, Opts};
use super::family::{branches, components, restrict, BranchPoint};
use super::hb::{ForcedParams, PhaseParams};
use super::ode::{dopri5_period, stage_theta, STAGES};
use crate::kernels::dual::Dual;
use crate::kernels::real::Num;
use crate::kernels::rhs::{accel1, accel2, TrajParams};
use nalgebra::{Complex, DMatrix, DVector, Matrix2};
use std::f64::consts::{PI, TAU};

/// Which equations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OrbitModel {
    Forced,
    SelfSustained,
    Coupled,
}

/// Model parameters and the integration resolution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitParams {
    pub model: OrbitModel,
    pub f0: f64,
    /// Linear stiffness α (1 in the paper).
    pub alpha: f64,
    pub q_inv: f64,
    pub beta: f64,
    pub omega2: f64,
    pub q2_inv: f64,
    pub j1: f64,
    pub j2: f64,
    /// Integration steps per period.
    pub steps: usize,
    /// Forced model: the orbits sought close after this many drive periods (1: period-1
    /// orbits; m: period-m orbits, a period-doubled or subharmonic state, and the period-1
    /// ones again); the multipliers are then those of m periods. 1 under phase control.
    pub multiple: usize,
}

/// What is reported for one orbit.
#[derive(Clone, Debug, PartialEq)]
pub struct Orbit {
    pub frequency: f64,
    pub amplitude: f64,
    pub phase_lag: f64,
    pub amplitude2: Option<f64>,
    pub psi2: Option<f64>,
    pub peak: f64,
    /// Largest |equation residual| (periodicity and, under phase control, the lag condition).
    pub residual: f64,
    /// Floquet multipliers under frequency control (for every model: the orbit as a forced one).
    pub floquet: Vec<Complex<f64>>,
    /// Initial state (x, v, x2, v2) at the force's phase zero.
    pub y0: [f64; 4],
}

/// One row of `analyze periodic`.
#[derive(Clone, Debug, PartialEq)]
pub struct OrbitRow {
    pub param: f64,
    pub branch: usize,
    /// Stable: from the closed loop's multipliers where `loop_stability` has them (the app
    /// fills it from `engine::loop_floquet`), else as `stable_folds` says.
    pub stable: bool,
    /// The fold heuristic under phase control (the small-φ0 end of a branch stable, stability
    /// changing at each fold); forced: all Floquet multipliers inside the unit circle.
    pub stable_folds: bool,
    /// The closed loop's largest non-neutral multiplier modulus and its ln|μ|/T.
    pub loop_stability: Option<(f64, f64)>,
    pub fold: bool,
    pub on_grid: bool,
    pub orbit: Orbit,
}

/// A start for the shooting from outside harmonic balance — typically a state that a sweep
/// settled on (`analyze periodic --seeds`), so orbits with no harmonic-balance counterpart (a
/// superharmonic branch, say) are found too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExtraSeed {
    /// Forced: an initial state (x, v, x2, v2) at the force's phase zero that reaches the orbit
    /// at drive frequency `omega`; it is integrated for [`SEED_PERIODS`] periods first.
    Start { omega: f64, y0: [f64; 4] },
    /// Phase control: the measured frequency and amplitude at phase shift `phi0`, turned into
    /// x ≈ A cos(Ωt − φ0) (and x2 from its linear response) as harmonic balance's roots are.
    Measured {
        phi0: f64,
        frequency: f64,
        amplitude: f64,
    },
}

/// Periods a forced [`ExtraSeed::Start`] is integrated before the shooting.
pub const SEED_PERIODS: usize = 200;

impl OrbitParams {
    fn coupled(&self) -> bool {
        self.model == OrbitModel::Coupled
    }
    /// Length of z = (parameter, unknowns…).
    pub fn dim(&self) -> usize {
        match self.model {
            OrbitModel::Forced => 3,
            OrbitModel::SelfSustained => 4,
            OrbitModel::Coupled => 6,
        }
    }
    /// (Ω, φ0 or None, initial state) from z, as duals (variable i = z[i]).
    fn unpack<T: Copy>(&self, z: &[T], zero: T) -> (T, Option<T>, [T; 4]) {
        match self.model {
            OrbitModel::Forced => (z[0], None, [z[1], z[2], zero, zero]),
            OrbitModel::SelfSustained => (z[3], Some(z[0]), [z[1], z[2], zero, zero]),
            OrbitModel::Coupled => (z[5], Some(z[0]), [z[1], z[2], z[3], z[4]]),
        }
    }
    fn params<T: Num>(&self) -> TrajParams<T> {
        let c = T::cst;
        TrajParams {
            phi0: c(0.0),
            f0: c(self.f0),
            omega_drive: c(0.0),
            alpha: c(self.alpha),
            q_inv: c(self.q_inv),
            beta: c(self.beta),
            omega2: c(self.omega2),
            q2_inv: c(self.q2_inv),
            j1: c(if self.coupled() { self.j1 } else { 0.0 }),
            j2: c(self.j2),
        }
    }
    /// One period from y0 at drive frequency Ω (`multiple` periods of the drive): the end state
    /// (x, v, x2, v2, ∫x cos, ∫x sin, ∫x2 cos, ∫x2 sin, the integrals divided by `multiple`).
    /// `observe` sees every step end.
    fn period<T: Num>(
        &self,
        omega: T,
        y0: [T; 4],
        observe: &mut dyn FnMut(usize, &[T; 8]),
    ) -> [T; 8] {
        let p = self.params::<T>();
        let coupled = self.coupled();
        let trig = drive_table(self.steps);
        let f = move |i: usize, _theta: f64, y: &[T; 8]| -> [T; 8] {
            let (c, s) = trig[i];
            let (ct, st) = (T::cst(c), T::cst(s));
            let a1 = accel1(&p, y[0], y[1], y[2], ct);
            let a2 = if coupled {
                accel2(&p, y[0], y[2], y[3])
            } else {
                T::cst(0.0)
            };
            [
                y[1],
                a1,
                y[3],
                a2,
                y[0] * ct,
                y[0] * st,
                y[2] * ct,
                y[2] * st,
            ]
        };
        let z = T::cst(0.0);
        let h = T::cst(TAU / self.steps as f64) / omega;
        let mut y = [y0[0], y0[1], y0[2], y0[3], z, z, z, z];
        let m = self.multiple.max(1);
        for _ in 0..m {
            y = dopri5_period(&f, y, h, self.steps, observe);
        }
        if m > 1 {
            let k = T::cst(1.0 / m as f64);
            for q in &mut y[4..] {
                *q *= k;
            }
        }
        y
    }
    /// Scale of x2 residuals relative to x1's (x2 ~ ω2² J2 A1 / |D| can be far larger).
    fn x2_scale(&self) -> f64 {
        if self.coupled() {
            (self.omega2 * self.j2.abs() / self.q2_inv).max(1.0)
        } else {
            1.0
        }
    }
    /// The shooting equations F(z) with their partial derivatives with respect to
    /// z[first..first + N] (the other unknowns are constants here).
    fn shoot<const N: usize>(&self, z: &DVector<f64>, first: usize) -> Option<Vec<Dual<N>>> {
        let n = self.dim();
        let zd: Vec<Dual<N>> = (0..n)
            .map(|i| {
                if (first..first + N).contains(&i) {
                    Dual::var(z[i], i - first)
                } else {
                    Dual::cst(z[i])
                }
            })
            .collect();
        let (omega, phi0, y0) = self.unpack(&zd, Dual::cst(0.0));
        if !(omega.v > 0.0) {
            return None;
        }
        let y = self.period(omega, y0, &mut |_, _| {});
        let s2 = Dual::cst(1.0 / self.x2_scale());
        let mut f: Vec<Dual<N>> = vec![y[0] - y0[0], y[1] - y0[1]];
        if self.coupled() {
            f.push((y[2] - y0[2]) * s2);
            f.push((y[3] - y0[3]) * s2);
        }
        if let Some(phi0) = phi0 {
            let k = omega / Dual::cst(PI);
            let (a, b) = (y[4] * k, y[5] * k);
            f.push(a * phi0.sin() - b * phi0.cos());
        }
        Some(f)
    }
    /// The shooting equations F(z) and their Jacobian. The gradient is split in two halves
    /// computed on two threads (`rayon::join`; each also computes the values, which are the
    /// same): the same numbers as one pass over all partials, in about 60 % of the time.
    pub fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        fn rows<const N: usize>(f: Option<Vec<Dual<N>>>) -> Option<Vec<(f64, Vec<f64>)>> {
            f.map(|f| f.iter().map(|d| (d.v, d.d.to_vec())).collect())
        }
        let n = self.dim();
        let (lo, hi) = match self.model {
            OrbitModel::Forced => rayon::join(
                || rows(self.shoot::<2>(z, 0)),
                || rows(self.shoot::<1>(z, 2)),
            ),
            OrbitModel::SelfSustained => rayon::join(
                || rows(self.shoot::<2>(z, 0)),
                || rows(self.shoot::<2>(z, 2)),
            ),
            OrbitModel::Coupled => rayon::join(
                || rows(self.shoot::<3>(z, 0)),
                || rows(self.shoot::<3>(z, 3)),
            ),
        };
        let (lo, hi) = (lo?, hi?);
        let split = lo[0].1.len();
        let fv = DVector::from_iterator(n - 1, lo.iter().map(|r| r.0));
        let j = DMatrix::from_fn(n - 1, n, |r, c| {
            if c < split {
                lo[r].1[c]
            } else {
                hi[r].1[c - split]
            }
        });
        if fv.iter().all(|v| v.is_finite()) && fv.iter().all(|v| v.abs() < 1e6) {
            Some((fv, j))
        } else {
            None
        }
    }
    /// How far the orbit through z fails to close when integrated with twice the steps per
    /// period: max |y(T) − y(0)| over the state, relative to 1 + max |y(0)|. A resolved orbit
    /// closes to the integrator's error (~1e-12 at 4096 steps); a fixed point of the discrete map
    /// that no true orbit is near (fast large-amplitude oscillations with a few steps each) does
    /// not close at all.
    pub fn closure_refined(&self, z: &DVector<f64>) -> f64 {
        let zs: Vec<f64> = z.iter().copied().collect();
        let (omega, _, y0) = self.unpack(&zs, 0.0);
        let fine = OrbitParams {
            steps: 2 * self.steps,
            ..*self
        };
        let y = fine.period(omega, y0, &mut |_, _| {});
        let size = 1.0 + y0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let gap = (0..4).fold(0.0f64, |m, i| m.max((y[i] - y0[i]).abs()));
        if gap.is_finite() {
            gap / size
        } else {
            f64::INFINITY
        }
    }
    /// Observables of the orbit through z (in f64), with its Floquet multipliers.
    pub fn orbit(&self, z: &DVector<f64>) -> Orbit {
        let zs: Vec<f64> = z.iter().copied().collect();
        let (omega, phi0, y0) = self.unpack(&zs, 0.0);
        // Peak of |x|: step ends plus a cubic Hermite refinement where v changes sign.
        let h = TAU / self.steps as f64 / omega;
        let mut prev = (y0[0], y0[1]);
        let mut peak = y0[0].abs();
        let y = self.period(omega, y0, &mut |_, y: &[f64; 8]| {
            let (x1, v1) = (y[0], y[1]);
            peak = peak.max(x1.abs());
            let (x0, v0) = prev;
            if v0 * v1 < 0.0 {
                peak = peak.max(hermite_extremum(x0, v0, x1, v1, h).abs());
            }
            prev = (x1, v1);
        });
        let k = omega / PI;
        let (a, b) = (y[4] * k, y[5] * k);
        let (a2, b2) = (y[6] * k, y[7] * k);
        let lag = b.atan2(a);
        let mut residual = (y[0] - y0[0]).abs().max((y[1] - y0[1]).abs());
        if self.coupled() {
            let s = self.x2_scale();
            residual = residual
                .max((y[2] - y0[2]).abs() / s)
                .max((y[3] - y0[3]).abs() / s);
        }
        if let Some(p) = phi0 {
            residual = residual.max((a * p.sin() - b * p.cos()).abs());
        }
        let (amplitude2, psi2) = if self.coupled() {
            let phi2 = b2.atan2(a2);
            (Some(a2.hypot(b2)), Some(wrap(lag - phi2)))
        } else {
            (None, None)
        };
        Orbit {
            frequency: omega,
            amplitude: a.hypot(b),
            phase_lag: lag,
            amplitude2,
            psi2,
            peak,
            residual,
            floquet: self.floquet(omega, y0),
            y0,
        }
    }
    /// Floquet multipliers of the orbit under frequency control.
    pub fn floquet(&self, omega: f64, y0: [f64; 4]) -> Vec<Complex<f64>> {
        let m = if self.coupled() { 4 } else { 2 };
        // Columns (∂/∂x, ∂/∂v) and, coupled, (∂/∂x2, ∂/∂v2) on two threads.
        let cols = |first: usize| -> [[f64; 2]; 4] {
            let yd: [Dual<2>; 4] = std::array::from_fn(|i| {
                if (first..first + 2).contains(&i) {
                    Dual::var(y0[i], i - first)
                } else {
                    Dual::cst(y0[i])
                }
            });
            let y = self.period(Dual::cst(omega), yd, &mut |_, _| {});
            std::array::from_fn(|r| y[r].d)
        };
        let (c01, c23) = if m == 4 {
            rayon::join(|| cols(0), || cols(2))
        } else {
            (cols(0), [[0.0; 2]; 4])
        };
        let mono = DMatrix::from_fn(m, m, |r, c| if c < 2 { c01[r][c] } else { c23[r][c - 2] });
        if m == 2 {
            let mm = Matrix2::new(mono[(0, 0)], mono[(0, 1)], mono[(1, 0)], mono[(1, 1)]);
            mm.complex_eigenvalues().iter().copied().collect()
        } else {
            mono.complex_eigenvalues().iter().copied().collect()
        }
    }
    /// z of a harmonic-balance guess: x ≈ A cos(Ωt − lag), x2 ≈ A2 cos(Ωt − lag2).
    fn guess(&self, param: f64, omega: f64, a: f64, lag: f64, a2: f64, lag2: f64) -> DVector<f64> {
        let (x0, v0) = (a * lag.cos(), a * omega * lag.sin());
        let (x20, v20) = (a2 * lag2.cos(), a2 * omega * lag2.sin());
        match self.model {
            OrbitModel::Forced => DVector::from_vec(vec![param, x0, v0]),
            OrbitModel::SelfSustained => DVector::from_vec(vec![param, x0, v0, omega]),
            OrbitModel::Coupled => DVector::from_vec(vec![param, x0, v0, x20, v20, omega]),
        }
    }
    /// Seeds: harmonic-balance solutions at each grid value, converged by Newton (the grid
    /// values in parallel; the order of the result does not depend on the threads).
    fn seeds(&self, grid: &[f64], extra: &[ExtraSeed]) -> Vec<DVector<f64>> {
        use rayon::prelude::*;
        let bt = 0.75 * self.beta;
        let f = |z: &DVector<f64>| self.eval(z);
        let from_extra: Vec<Option<DVector<f64>>> =
            extra.par_iter().map(|e| self.converge_seed(e)).collect();
        let per_value: Vec<Vec<DVector<f64>>> = grid
            .par_iter()
            .map(|&g| {
                let guesses: Vec<DVector<f64>> = match self.model {
                    OrbitModel::Forced => {
                        let fp = ForcedParams {
                            f0: self.f0,
                            q_inv: self.q_inv,
                            beta_tilde: bt,
                        };
                        fp.solve(g)
                            .into_iter()
                            .map(|a| self.guess(g, g, a, fp.lag(g, a), 0.0, 0.0))
                            .collect()
                    }
                    _ => {
                        let hp = self.phase_params();
                        hp.solve(g)
                            .into_iter()
                            .map(|s| {
                                let (a2, psi2) = if self.coupled() {
                                    hp.mode2(s.frequency, s.amplitude)
                                } else {
                                    (0.0, 0.0)
                                };
                                self.guess(g, s.frequency, s.amplitude, g, a2, g - psi2)
                            })
                            .collect()
                    }
                };
                // Plain Newton first; where it fails or lands on an orbit of another phase,
                // damped Newton from the same guess.
                guesses
                    .iter()
                    .filter_map(|gz| {
                        solve_at(&f, gz, 1e-12)
                            .filter(|z| self.accept(z))
                            .or_else(|| solve_at_damped(&f, gz, 1e-12).filter(|z| self.accept(z)))
                    })
                    .collect()
            })
            .collect();
        let mut out: Vec<DVector<f64>> = Vec::new();
        for z in per_value
            .into_iter()
            .flatten()
            .chain(from_extra.into_iter().flatten())
        {
            if !out.iter().any(|o| self.same(o, &z)) {
                out.push(z);
            }
        }
        out
    }
    /// The orbit an extra seed converges to: z = (parameter, unknowns…), or None when the
    /// seed does not fit this model, its start runs away, or the shooting does not converge.
    pub fn converge_seed(&self, e: &ExtraSeed) -> Option<DVector<f64>> {
        let gz = self.extra_guess(e)?;
        solve_at(&|z: &DVector<f64>| self.eval(z), &gz, 1e-12).filter(|z| self.accept(z))
    }
    /// The orbit the shooting converges to from the state `y0` at the force's phase zero, with
    /// no integration first (`y0` is taken as a point near the orbit, e.g. an edge state next to
    /// a saddle): forced, the period-`multiple` orbit at drive frequency `param` (`omega` is not
    /// used); under phase control, the orbit at phase shift `param`, `omega` the guess of its
    /// frequency. None when it does not converge (or, under phase control, converges onto the
    /// spurious lag φ0 + π).
    pub fn polish(&self, param: f64, omega: f64, y0: [f64; 4]) -> Option<Orbit> {
        let gz = match self.model {
            OrbitModel::Forced => vec![param, y0[0], y0[1]],
            OrbitModel::SelfSustained => vec![param, y0[0], y0[1], omega],
            OrbitModel::Coupled => vec![param, y0[0], y0[1], y0[2], y0[3], omega],
        };
        solve_at(
            &|z: &DVector<f64>| self.eval(z),
            &DVector::from_vec(gz),
            1e-12,
        )
        .filter(|z| self.accept(z))
        .map(|z| self.orbit(&z))
    }
    /// The shooting's starting point for an extra seed.
    fn extra_guess(&self, e: &ExtraSeed) -> Option<DVector<f64>> {
        match (*e, self.model) {
            (ExtraSeed::Start { omega, y0 }, OrbitModel::Forced) => {
                let mut y = y0;
                for _ in 0..SEED_PERIODS {
                    let e = self.period(omega, y, &mut |_, _| {});
                    y = [e[0], e[1], e[2], e[3]];
                    if !y.iter().all(|v| v.is_finite()) {
                        return None;
                    }
                }
                Some(DVector::from_vec(vec![omega, y[0], y[1]]))
            }
            (
                ExtraSeed::Measured {
                    phi0,
                    frequency,
                    amplitude,
                },
                OrbitModel::SelfSustained | OrbitModel::Coupled,
            ) => {
                let (a2, psi2) = if self.coupled() {
                    self.phase_params().mode2(frequency, amplitude)
                } else {
                    (0.0, 0.0)
                };
                Some(self.guess(phi0, frequency, amplitude, phi0, a2, phi0 - psi2))
            }
            _ => None,
        }
    }
    fn phase_params(&self) -> PhaseParams {
        PhaseParams {
            f0: self.f0,
            q_inv: self.q_inv,
            beta_tilde: 0.75 * self.beta,
            omega2: self.omega2,
            q2_inv: self.q2_inv,
            j1: if self.coupled() { self.j1 } else { 0.0 },
            j2: if self.coupled() { self.j2 } else { 0.0 },
        }
    }
    /// Rejects the spurious solutions of the lag condition (lag φ0 + π).
    fn accept(&self, z: &DVector<f64>) -> bool {
        if self.model == OrbitModel::Forced {
            return true;
        }
        let o = self.orbit(z);
        (wrap(o.phase_lag - z[0])).abs() < 1e-6 && o.frequency > 0.0
    }
    /// Whether two solutions at the same parameter are the same orbit: Ω to 1e-7 (relative) and
    /// the initial state to 1e-5 of its size (converged orbits near a high-Q resonance can differ
    /// by more than the residual suggests; distinct branches differ far more, except right at a
    /// fold).
    fn same(&self, a: &DVector<f64>, b: &DVector<f64>) -> bool {
        if a[0] != b[0] {
            return false;
        }
        let n = a.len();
        if self.model != OrbitModel::Forced && (a[n - 1] - b[n - 1]).abs() > 1e-7 * a[n - 1].abs() {
            return false;
        }
        let close = |i: usize, j: usize| {
            let size = 1.0 + a[i].hypot(a[j]).max(b[i].hypot(b[j]));
            (a[i] - b[i]).abs() <= 1e-5 * size && (a[j] - b[j]).abs() <= 1e-5 * size
        };
        close(1, 2) && (self.model != OrbitModel::Coupled || close(3, 4))
    }
}

/// (cos θ, sin θ) at every stage of a period of `n` steps, computed once per `n` and shared (the
/// shooting evaluates thousands of periods with the same stages).
fn drive_table(n: usize) -> std::sync::Arc<Vec<(f64, f64)>> {
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex, OnceLock};
    type Table = Arc<Vec<(f64, f64)>>;
    static TABLES: OnceLock<Mutex<HashMap<usize, Table>>> = OnceLock::new();
    let mut m = TABLES
        .get_or_init(|| Mutex::new(HashMap::new()))
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    m.entry(n)
        .or_insert_with(|| {
            Arc::new(
                (0..n * STAGES)
                    .map(|i| {
                        let th = stage_theta(i / STAGES, i % STAGES, n);
                        (th.cos(), th.sin())
                    })
                    .collect(),
            )
        })
        .clone()
}

/// Extremum of the cubic Hermite interpolant of x on a step where v changes sign.
fn hermite_extremum(x0: f64, v0: f64, x1: f64, v1: f64, h: f64) -> f64 {
    // v is linear-ish on a short step: root of the Hermite derivative by a few Newton steps.
    let xs = |s: f64| {
        let (s2, s3) = (s * s, s * s * s);
        (2.0 * s3 - 3.0 * s2 + 1.0) * x0
            + (s3 - 2.0 * s2 + s) * h * v0
            + (-2.0 * s3 + 3.0 * s2) * x1
            + (s3 - s2) * h * v1
    };
    let dxs = |s: f64| {
        let s2 = s * s;
        (6.0 * s2 - 6.0 * s) * x0
            + (3.0 * s2 - 4.0 * s + 1.0) * h * v0
            + (-6.0 * s2 + 6.0 * s) * x1
            + (3.0 * s2 - 2.0 * s) * h * v1
    };
    let (mut a, mut b) = (0.0, 1.0);
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if dxs(a) * dxs(m) <= 0.0 {
            b = m;
        } else {
            a = m;
        }
    }
    xs(0.5 * (a + b))
}

/// Wraps an angle into (−π, π].
pub fn wrap(a: f64) -> f64 {
    let mut r = a.rem_euclid(TAU);
    if r > PI {
        r -= TAU;
    }
    r
}

/// Largest [`OrbitParams::closure_refined`] of an orbit that is reported.
pub const RESOLVED_TOL: f64 = 1e-6;

/// All periodic-orbit branches for the parameter values in `grid` (Ω for forced, φ0 otherwise),
/// traced within [min grid, max grid]; `h_max` bounds the arclength step. Points the step count
/// does not resolve are left out (see [`curves_checked`]).
pub fn curves(p: &OrbitParams, grid: &[f64], h_max: f64) -> Vec<OrbitRow> {
    curves_checked(p, grid, h_max).0
}

/// [`curves`], and how many traced points were left out because they do not close to
/// [`RESOLVED_TOL`] with twice the steps per period: the discrete map's fixed points that are
/// not orbits of the equations (seen for the forced model at f0 = 30, Ω = 0.2–0.6: "orbits"
/// with |x| up to 500 and about 8 steps per fast oscillation, gone at 16,384 steps per period).
pub fn curves_checked(p: &OrbitParams, grid: &[f64], h_max: f64) -> (Vec<OrbitRow>, usize) {
    curves_seeded(p, grid, h_max, &[])
}

/// [`curves_checked`] with extra seeds besides harmonic balance's (those whose parameter lies
/// outside the grid's span are left out by the caller; a seed that does not converge is
/// dropped, one that converges to a known orbit adds nothing).
pub fn curves_seeded(
    p: &OrbitParams,
    grid: &[f64],
    h_max: f64,
    extra: &[ExtraSeed],
) -> (Vec<OrbitRow>, usize) {
    use rayon::prelude::*;
    let seeds = p.seeds(grid, extra);
    let (lo, hi) = grid
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &g| {
            (l.min(g), h.max(g))
        });
    // Arclength scale: the parameter and Ω as they are, each state component by its largest
    // size over the seeds (x2 can be hundreds of times x1).
    let n = p.dim();
    let scale = DVector::from_fn(n, |i, _| {
        let is_state = i > 0 && !(p.model != OrbitModel::Forced && i == n - 1);
        if is_state {
            seeds.iter().map(|z| z[i].abs()).fold(1e-3, f64::max)
        } else {
            1.0
        }
    });
    let opts = Opts {
        scale,
        h0: 1e-3,
        h_min: 1e-9,
        h_max,
        max_turn: 0.05,
        lo,
        hi,
        tol: 1e-12,
        max_points: 20_000,
    };
    let f = |z: &DVector<f64>| p.eval(z);
    let f: &Eval = &f;
    let same = |a: &DVector<f64>, b: &DVector<f64>| p.same(a, b);
    let comps = if lo < hi {
        components(f, &seeds, &opts, grid, &same)
    } else {
        vec![]
    };
    let freq_idx = p.dim() - 1;
    let pts: Vec<BranchPoint> = if lo < hi {
        branches(&comps, lo, &|z: &DVector<f64>| {
            if p.model == OrbitModel::Forced {
                z[0]
            } else {
                z[freq_idx]
            }
        })
    } else {
        // A single parameter value: the seeds themselves, one branch each.
        seeds
            .iter()
            .enumerate()
            .map(|(i, z)| BranchPoint {
                z: z.clone(),
                branch: i,
                stable: i % 2 == 0,
                fold: false,
                on_grid: true,
            })
            .collect()
    };
    let pts: Vec<BranchPoint> = restrict(pts, lo, hi)
        .into_iter()
        .filter(|b| p.accept(&b.z))
        .collect();
    let keep: Vec<bool> = pts
        .par_iter()
        .map(|b| p.closure_refined(&b.z) <= RESOLVED_TOL)
        .collect();
    let dropped = keep.iter().filter(|k| !**k).count();
    let rows = pts
        .into_iter()
        .zip(keep)
        .filter_map(|(b, k)| k.then_some(b))
        .map(|b| {
            let orbit = p.orbit(&b.z);
            let stable = if p.model == OrbitModel::Forced {
                orbit.floquet.iter().all(|m| m.norm() < 1.0)
            } else {
                b.stable
            };
            OrbitRow {
                param: b.z[0],
                branch: b.branch,
                stable,
                stable_folds: stable,
                loop_stability: None,
                fold: b.fold,
                on_grid: grid.contains(&b.z[0]),
                orbit,
            }
        })
        .collect();
    (rows, dropped)
}
