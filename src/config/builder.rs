//! The typed builder of sweep configurations, for library callers (benches, `reproduce`, the
//! f64 probe, tests): numbers stay numbers, and [`SweepBuilder::build`] runs the same validation
//! as the command line ([`SweepConfig::from_inputs`]), so a bad value is the same `Error::Invalid`
//! naming the flag it stands for.
//!
//! ```
//! use duffsweep::config::{Precision, SweepBuilder};
//! use duffsweep::models::{Input, Model};
//! let cfg = SweepBuilder::new(Model::Forced)
//!     .linspace(Input::OmegaDrive, 1.0, 2.0, 11)
//!     .values(Input::X0, [0.0, 5.0])
//!     .t_end(600.0)
//!     .precision(Precision::F64)
//!     .build()
//!     .unwrap();
//! assert_eq!(cfg.n_trajectories(), 22);
//! ```

use super::range::{linspace, Given};
use super::{BackendChoice, Method, Precision, SweepConfig, SweepInputs};
use crate::error::Result;
use crate::models::{Input, Model};
use std::path::PathBuf;

/// A sweep under construction: every input not set takes the model's default, as on the command
/// line. Library runs are quiet unless [`SweepBuilder::quiet`] says otherwise.
#[derive(Clone, Debug)]
pub struct SweepBuilder {
    inp: SweepInputs,
}

impl SweepBuilder {
    /// A sweep of `model` with every input and time at its default.
    pub fn new(model: Model) -> SweepBuilder {
        SweepBuilder {
            inp: SweepInputs {
                model: Some(model),
                quiet: true,
                ..Default::default()
            },
        }
    }

    /// `--sample KIND:N --seed S` (KIND uniform or sobol) over the box the initial conditions'
    /// values span.
    pub fn sample(mut self, spec: &str, seed: u64) -> SweepBuilder {
        self.inp.sample = Some(spec.to_string());
        self.inp.seed = Some(seed.to_string());
        self
    }

    /// The values of one input (a factor of the Cartesian product), in order.
    pub fn values(mut self, input: Input, values: impl Into<Vec<f64>>) -> SweepBuilder {
        let g = Some(Given::Values(values.into()));
        match self.inp.ranges.iter_mut().find(|(i, _)| *i == input) {
            Some((_, cur)) => *cur = g,
            None => self.inp.ranges.push((input, g)),
        }
        self
    }

    /// One value of one input.
    pub fn value(self, input: Input, value: f64) -> SweepBuilder {
        self.values(input, [value])
    }

    /// `count` evenly spaced values from `start` to `stop` inclusive: the values the command
    /// line's `start:stop:count` gives.
    pub fn linspace(self, input: Input, start: f64, stop: f64, count: usize) -> SweepBuilder {
        self.values(input, linspace(start, stop, count))
    }

    /// β̃ = ¾β instead of β (`--beta-tilde`).
    pub fn beta_tilde(mut self, values: impl Into<Vec<f64>>) -> SweepBuilder {
        self.inp.beta_tilde = Some(Given::Values(values.into()));
        self
    }

    /// Time step (`--dt`).
    pub fn dt(mut self, dt: f64) -> SweepBuilder {
        self.inp.dt = Some(Given::Values(vec![dt]));
        self
    }

    /// Length of the run (`--t-end`).
    pub fn t_end(mut self, t_end: f64) -> SweepBuilder {
        self.inp.t_end = Some(Given::Values(vec![t_end]));
        self
    }

    /// Length of the measuring window at the end of the run (`--t-measure`).
    pub fn t_measure(mut self, t_measure: f64) -> SweepBuilder {
        self.inp.t_measure = Some(Given::Values(vec![t_measure]));
        self
    }

    /// Relative spread below which a state counts as settled (`--settle-tol`).
    pub fn settle_tol(mut self, tol: f64) -> SweepBuilder {
        self.inp.settle_tol = Some(Given::Values(vec![tol]));
        self
    }

    pub fn method(mut self, method: Method) -> SweepBuilder {
        self.inp.method = Some(method);
        self
    }

    pub fn precision(mut self, precision: Precision) -> SweepBuilder {
        self.inp.precision = Some(precision);
        self
    }

    pub fn backend(mut self, backend: BackendChoice) -> SweepBuilder {
        self.inp.backend = Some(backend);
        self
    }

    /// `--ramp`: `input`'s values run one after another, each from the previous one's final
    /// states (`down`: from the last value to the first).
    pub fn ramp(mut self, input: Input, down: bool) -> SweepBuilder {
        self.inp.ramp = Some(input.column().to_string());
        self.inp.ramp_down = down;
        self
    }

    /// `--points FILE.csv`.
    pub fn points(mut self, path: impl Into<PathBuf>) -> SweepBuilder {
        self.inp.points = Some(path.into());
        self
    }

    /// `-o`: where the app writes the CSV (the engine does not look at it).
    pub fn output(mut self, path: impl Into<PathBuf>) -> SweepBuilder {
        self.inp.output = Some(path.into());
        self
    }

    /// Progress bar and notes on stderr (off by default for library runs).
    pub fn quiet(mut self, quiet: bool) -> SweepBuilder {
        self.inp.quiet = quiet;
        self
    }

    /// Validates, exactly as the command line would.
    pub fn build(&self) -> Result<SweepConfig> {
        SweepConfig::from_inputs(&self.inp)
    }
}

/// The short-trajectory case of `duffsweep bench`: `n` forced starts drawn uniformly (seed 0)
/// from x0, v0 ∈ [−4, 4] at Ω = 2, dt = 0.01, t-end 20, t-measure 13: 2,000 steps each, where
/// the cost of everything done once per trajectory (set-up, observables, the rows) shows.
pub fn short_sweep(n: usize) -> SweepBuilder {
    SweepBuilder::new(Model::Forced)
        .value(Input::OmegaDrive, 2.0)
        .values(Input::X0, [-4.0, 4.0])
        .values(Input::V0, [-4.0, 4.0])
        .sample(&format!("uniform:{n}"), 0)
        .dt(0.01)
        .t_end(20.0)
        .t_measure(13.0)
        .backend(BackendChoice::Cpu)
}

/// The benchmark sweep of `duffsweep bench`, `benches/throughput.rs` and the f64 probe: `n`
/// trajectories × `steps` RK4 steps of dt = 0.01, t-measure = max(t-end/4, 60) capped at t-end;
/// forced: Ω = 0.5…3.5, the others: φ0 = 0.01π…0.99π; from the default x0 = 1.
pub fn bench_sweep(model: Model, n: usize, steps: u32, precision: Precision) -> SweepBuilder {
    let dt = 0.01;
    let t_end = steps as f64 * dt;
    let pi = std::f64::consts::PI;
    let b = match model {
        Model::Forced => SweepBuilder::new(model).linspace(Input::OmegaDrive, 0.5, 3.5, n),
        _ => SweepBuilder::new(model).linspace(Input::Phi0, 0.01 * pi, 0.99 * pi, n),
    };
    b.dt(dt)
        .t_end(t_end)
        .t_measure((t_end / 4.0).max(60.0).min(t_end))
        .precision(precision)
        .backend(BackendChoice::Cpu)
}
