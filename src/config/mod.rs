//! Validated run descriptions. Raw strings from the CLI, and from a TOML file (`--config`) for
//! what the CLI leaves out, become a [`SweepConfig`] in one step ([`SweepConfig::from_inputs`]);
//! everything downstream works on the validated form only. Defaults live in `models.rs`.

use crate::error::{Error, Result};
use crate::models::{Input, Model};
pub use crate::output::tabular::TableFormat;
use crate::output::tabular::TableReader;
pub mod range;

pub mod builder;
pub mod flags;
pub mod sample;

pub use builder::SweepBuilder;
pub use range::Given;
pub use sample::Sample;
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Rk4,
    Rk2,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F32,
    F64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    Auto,
    Gpu,
    Cpu,
}

/// A closed choice of the configuration, named as the command line and a `--config` file
/// write it.
pub trait Choice: Sized + Copy + 'static {
    /// Every variant, in the order help texts list them.
    const ALL: &'static [Self];
    /// The name the command line takes.
    fn name(self) -> &'static str;
    /// The variant of `name`, if any.
    fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|v| v.name() == name)
    }
}

impl Choice for Method {
    const ALL: &'static [Self] = &[Method::Rk4, Method::Rk2];
    fn name(self) -> &'static str {
        match self {
            Method::Rk4 => "rk4",
            Method::Rk2 => "rk2",
        }
    }
}

impl Choice for Precision {
    const ALL: &'static [Self] = &[Precision::F32, Precision::F64];
    fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

impl Choice for TableFormat {
    const ALL: &'static [Self] = &[TableFormat::Csv, TableFormat::Parquet];
    fn name(self) -> &'static str {
        match self {
            TableFormat::Csv => "csv",
            TableFormat::Parquet => "parquet",
        }
    }
}

impl Choice for BackendChoice {
    const ALL: &'static [Self] = &[BackendChoice::Auto, BackendChoice::Gpu, BackendChoice::Cpu];
    fn name(self) -> &'static str {
        match self {
            BackendChoice::Auto => "auto",
            BackendChoice::Gpu => "gpu",
            BackendChoice::Cpu => "cpu",
        }
    }
}

/// Band Ω̂ is clamped to (documented in the README).
pub const OMEGA_LO: f64 = 0.05;
pub const OMEGA_HI: f64 = 20.0;
/// |x| or |x2| beyond this marks a trajectory diverged.
pub const DIVERGE_BOUND: f64 = 1.0e6;
/// Largest time step accepted.
pub const DT_MAX: f64 = 0.1;
/// t-measure must cover at least this many periods (of the drive for `forced`, of the linear
/// natural frequency otherwise).
pub const MIN_MEASURE_PERIODS: f64 = 4.0;
/// Most section crossings a trajectory keeps (`--sections K`, K ≤ this): its ring is K·24
/// bytes in f32, at most 24 KiB.
pub const MAX_SECTIONS: u32 = 1024;
/// Largest ensemble of one run.
pub const MAX_TRAJECTORIES: usize = 1 << 31;

/// The raw, unvalidated inputs of `duffsweep sweep` (None: not given on the command line).
#[derive(Clone, Debug, Default)]
pub struct SweepInputs {
    pub model: Option<Model>,
    /// One RANGE (the flag's text, or numbers from [`SweepBuilder`]) per `Input`.
    pub ranges: Vec<(Input, Option<Given>)>,
    pub beta_tilde: Option<Given>,
    pub dt: Option<Given>,
    pub t_end: Option<Given>,
    pub t_measure: Option<Given>,
    pub settle_tol: Option<Given>,
    pub method: Option<Method>,
    pub precision: Option<Precision>,
    pub backend: Option<BackendChoice>,
    pub output: Option<PathBuf>,
    pub meta: Option<PathBuf>,
    pub quiet: bool,
    /// `--ramp INPUT` and `--ramp-down`.
    pub ramp: Option<String>,
    pub ramp_down: bool,
    /// `--config FILE`: a TOML file whose keys are `sweep`'s long flags; it supplies what the
    /// command line leaves out.
    pub config_file: Option<PathBuf>,
    /// `--points FILE.csv`: explicit rows of some inputs (see [`Points`]).
    pub points: Option<PathBuf>,
    /// `--shard I/N`.
    pub shard: Option<String>,
    /// `--sections K`, `--section-phase ψ`, `--t-transient T`, `--sections-out FILE`.
    pub sections: Option<Given>,
    pub sections_out: Option<PathBuf>,
    pub section_phase: Option<Given>,
    pub t_transient: Option<Given>,
    /// `--lyapunov`.
    pub lyapunov: bool,
    /// `--sample KIND:N` and `--seed S`.
    pub sample: Option<String>,
    pub seed: Option<String>,
    /// `--format csv|parquet` (default: by the output's extension).
    pub format: Option<TableFormat>,
    /// `--checkpoint FILE`, `--checkpoint-every SECONDS`, `--resume FILE`.
    pub checkpoint: Option<PathBuf>,
    pub checkpoint_every: Option<String>,
    pub resume: Option<PathBuf>,
}

/// The keys a config file may hold: `sweep`'s long flags (without `--`; `_` may stand for `-`).
pub const CONFIG_KEYS: [&str; 37] = [
    "model",
    "phi0",
    "omega",
    "alpha",
    "f0",
    "q-inv",
    "beta",
    "beta-tilde",
    "omega2",
    "q2-inv",
    "j1",
    "j2",
    "x0",
    "v0",
    "x2-0",
    "v2-0",
    "dt",
    "t-end",
    "t-measure",
    "settle-tol",
    "method",
    "precision",
    "backend",
    "output",
    "meta",
    "quiet",
    "ramp",
    "ramp-down",
    "points",
    "sections",
    "section-phase",
    "t-transient",
    "sections-out",
    "lyapunov",
    "sample",
    "seed",
    "format",
];

/// A TOML value as the command line would have written it: a string as is, a number in its
/// shortest round-trip form, an array as a comma list.
fn toml_text(key: &str, v: &toml::Value, bad: &dyn Fn(&str, String) -> Error) -> Result<String> {
    match v {
        toml::Value::String(s) => Ok(s.clone()),
        toml::Value::Integer(i) => Ok(i.to_string()),
        toml::Value::Float(f) => Ok(format!("{f}")),
        toml::Value::Array(a) if !a.is_empty() => a
            .iter()
            .map(|x| match x {
                toml::Value::Array(_) | toml::Value::Table(_) => Err(bad(
                    key,
                    "an array may hold numbers and strings only".into(),
                )),
                _ => toml_text(key, x, bad),
            })
            .collect::<Result<Vec<_>>>()
            .map(|v| v.join(",")),
        other => Err(bad(
            key,
            format!(
                "must be a number, a string (a RANGE) or an array of them, not {}",
                other.type_str()
            ),
        )),
    }
}

/// A choice (`method`, `precision`, `backend`) from a TOML string, by the same names the
/// command line takes.
fn value_enum<T: Choice>(
    key: &str,
    v: &toml::Value,
    bad: &dyn Fn(&str, String) -> Error,
) -> Result<T> {
    let names: Vec<&str> = T::ALL.iter().map(|x| x.name()).collect();
    match v {
        toml::Value::String(s) => T::from_name(s),
        _ => None,
    }
    .ok_or_else(|| bad(key, format!("must be one of {}", names.join(", "))))
}

impl SweepInputs {
    /// Input `i`'s flag and RANGE as given, for a message: the flag's text (or numbers),
    /// `--beta-tilde`'s for `beta` where that gave it, or else `model`'s default, said to be one.
    pub fn given_as(&self, i: Input, model: Model) -> (&'static str, String) {
        match (i, given_of(self, i), &self.beta_tilde) {
            (_, Some(g), _) => (i.flag(), g.shown()),
            (Input::Beta, None, Some(bt)) => ("--beta-tilde", bt.shown()),
            _ => (
                i.flag(),
                format!("{} (the default)", model.default_range(i)),
            ),
        }
    }

    /// Whether each flag of the sweep beyond the model, the parameters and the initial
    /// conditions is given, by its long flag (`-o` and `--quiet` left out).
    pub fn given_flags(&self) -> [(&'static str, bool); 25] {
        [
            ("--beta-tilde", self.beta_tilde.is_some()),
            ("--dt", self.dt.is_some()),
            ("--t-end", self.t_end.is_some()),
            ("--t-measure", self.t_measure.is_some()),
            ("--settle-tol", self.settle_tol.is_some()),
            ("--method", self.method.is_some()),
            ("--precision", self.precision.is_some()),
            ("--backend", self.backend.is_some()),
            ("--meta", self.meta.is_some()),
            ("--ramp", self.ramp.is_some()),
            ("--ramp-down", self.ramp_down),
            ("--config", self.config_file.is_some()),
            ("--points", self.points.is_some()),
            ("--shard", self.shard.is_some()),
            ("--sections", self.sections.is_some()),
            ("--sections-out", self.sections_out.is_some()),
            ("--section-phase", self.section_phase.is_some()),
            ("--t-transient", self.t_transient.is_some()),
            ("--sample", self.sample.is_some()),
            ("--seed", self.seed.is_some()),
            ("--format", self.format.is_some()),
            ("--checkpoint", self.checkpoint.is_some()),
            ("--checkpoint-every", self.checkpoint_every.is_some()),
            ("--resume", self.resume.is_some()),
            ("--lyapunov", self.lyapunov),
        ]
    }

    /// Refuses the first of the flags `not_taken` (groups of long flags, e.g. `--checkpoint`)
    /// that these inputs or their `--config` file give: `cmd` does not take it; `why` says what
    /// it does instead. Bad input naming the flag (and the file, where it set it).
    pub fn refuse(&self, cmd: &str, not_taken: &[&[&str]], why: &str) -> Result<()> {
        let merged = self.with_config_file()?;
        let given =
            |inp: &SweepInputs, flag: &str| inp.given_flags().iter().any(|&(f, g)| g && f == flag);
        for &flag in not_taken.iter().flat_map(|g| g.iter()) {
            if given(&merged, flag) {
                let whence = match &self.config_file {
                    Some(p) if !given(self, flag) => format!(" (set in --config {})", p.display()),
                    _ => String::new(),
                };
                // The shard's text comes from --shard or --shard-from-env alike.
                let shown = if flag == "--shard" {
                    "--shard (or --shard-from-env)"
                } else {
                    flag
                };
                return Err(Error::flag_only(
                    shown,
                    format!("is not taken by {cmd}{whence}: {why}; leave it out"),
                ));
            }
        }
        Ok(())
    }

    /// These inputs with the gaps filled from `config_file`, if one is given: every key must be
    /// one of [`CONFIG_KEYS`], and a value the command line also gives is the command line's.
    pub fn with_config_file(&self) -> Result<SweepInputs> {
        let Some(path) = &self.config_file else {
            return Ok(self.clone());
        };
        let shown = path.display().to_string();
        let bad = |key: &str, why: String| {
            Error::invalid("--config", &shown, format!("key '{key}': {why}"))
        };
        if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
            return Err(Error::invalid(
                "--config",
                &shown,
                "is not a regular file; give a TOML file",
            ));
        }
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::invalid("--config", &shown, format!("cannot be read ({e})")))?;
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let msg = e.message().trim().trim_end_matches('.').to_string();
            let at = e
                .span()
                .map(|sp| format!(" (line {})", text[..sp.start].lines().count().max(1)))
                .unwrap_or_default();
            Error::invalid("--config", &shown, format!("is not valid TOML: {msg}{at}"))
        })?;
        let mut out = self.clone();
        let mut seen: Vec<&str> = Vec::new();
        for (raw, v) in &table {
            let key = raw.replace('_', "-");
            let Some(&k) = CONFIG_KEYS.iter().find(|k| **k == key) else {
                return Err(bad(
                    raw,
                    format!("unknown; allowed: {}", CONFIG_KEYS.join(", ")),
                ));
            };
            if seen.contains(&k) {
                return Err(bad(raw, "given twice (with '-' and with '_')".into()));
            }
            seen.push(k);
            let flag = |b: bool| -> Result<bool> {
                match v {
                    toml::Value::Boolean(x) => Ok(b || *x),
                    _ => Err(bad(raw, "must be true or false".into())),
                }
            };
            let text = |cur: &Option<Given>| -> Result<Option<Given>> {
                match cur {
                    Some(c) => Ok(Some(c.clone())),
                    None => toml_text(raw, v, &bad).map(|t| Some(Given::Text(t))),
                }
            };
            let choice = |allowed: &[&str]| -> Result<String> {
                match v {
                    toml::Value::String(s) if allowed.contains(&s.as_str()) => Ok(s.clone()),
                    _ => Err(bad(raw, format!("must be one of {}", allowed.join(", ")))),
                }
            };
            match k {
                "model" => {
                    let m = choice(&["forced", "self-sustained", "coupled"])?;
                    if out.model.is_none() {
                        out.model = [Model::Forced, Model::SelfSustained, Model::Coupled]
                            .into_iter()
                            .find(|x| x.name() == m);
                    }
                }
                "method" => out.method = out.method.or(Some(value_enum(raw, v, &bad)?)),
                "precision" => out.precision = out.precision.or(Some(value_enum(raw, v, &bad)?)),
                "backend" => out.backend = out.backend.or(Some(value_enum(raw, v, &bad)?)),
                "format" => out.format = out.format.or(Some(value_enum(raw, v, &bad)?)),
                "output" | "meta" | "points" | "sections-out" => {
                    let toml::Value::String(p) = v else {
                        return Err(bad(raw, "must be a path (a string)".into()));
                    };
                    let slot = match k {
                        "output" => &mut out.output,
                        "meta" => &mut out.meta,
                        "sections-out" => &mut out.sections_out,
                        _ => &mut out.points,
                    };
                    if slot.is_none() {
                        *slot = Some(PathBuf::from(p));
                    }
                }
                "quiet" => out.quiet = flag(out.quiet)?,
                "lyapunov" => out.lyapunov = flag(out.lyapunov)?,
                "ramp-down" => out.ramp_down = flag(out.ramp_down)?,
                "ramp" => {
                    if out.ramp.is_none() {
                        out.ramp = Some(toml_text(raw, v, &bad)?);
                    }
                }
                "sample" => {
                    if out.sample.is_none() {
                        out.sample = Some(toml_text(raw, v, &bad)?);
                    }
                }
                "seed" => {
                    if out.seed.is_none() {
                        out.seed = Some(toml_text(raw, v, &bad)?);
                    }
                }
                "beta-tilde" => out.beta_tilde = text(&out.beta_tilde)?,
                "dt" => out.dt = text(&out.dt)?,
                "t-end" => out.t_end = text(&out.t_end)?,
                "t-measure" => out.t_measure = text(&out.t_measure)?,
                "settle-tol" => out.settle_tol = text(&out.settle_tol)?,
                "sections" => out.sections = text(&out.sections)?,
                "section-phase" => out.section_phase = text(&out.section_phase)?,
                "t-transient" => out.t_transient = text(&out.t_transient)?,
                _ => {
                    let input = Input::ALL
                        .into_iter()
                        .find(|i| i.flag().trim_start_matches("--") == k)
                        .expect("every other key is an input's flag");
                    match out.ranges.iter_mut().find(|(i, _)| *i == input) {
                        Some((_, cur)) => *cur = text(cur)?,
                        None => out.ranges.push((input, text(&None)?)),
                    }
                }
            }
        }
        Ok(out)
    }
}

/// A ramp: the values of one parameter visited in order, each run continuing from the final
/// state of the previous one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Ramp {
    /// The ramped input (a model parameter, not an initial condition).
    #[serde(serialize_with = "ser_input")]
    pub input: Input,
    /// Visit its values from the last to the first.
    pub down: bool,
}

fn ser_input<S: serde::Serializer>(i: &Input, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(i.column())
}

/// Explicit rows of some inputs (`--points FILE.csv`): the sweep is these rows, in file order,
/// times the product of the other inputs' ranges. Each used column is one of the sweep's input
/// columns (`phi0` … `v2_0`) with a value in some row; other columns are ignored, so the CSVs of
/// `sweep`, `analyze periodic` and `analyze attractors` can be read as they are.
#[derive(Clone, Debug, Serialize)]
pub struct Points {
    pub file: PathBuf,
    /// The inputs the file gives (column names).
    #[serde(serialize_with = "ser_inputs")]
    pub columns: Vec<Input>,
    /// One value per used column, per row.
    #[serde(skip)]
    pub rows: Vec<Vec<f64>>,
    /// Number of rows (recorded in the sidecar; the rows themselves are in the output CSV).
    pub n_rows: usize,
    /// For a file of `analyze periodic` (its header has `frequency` and `floquet_max`, and its
    /// x0, v0, x2_0, v2_0 are the orbit's state at the force's phase zero): each row's orbit
    /// frequency. The self-sustained models then start on the orbit (`engine::setup`: Ω̂(0) = Ω,
    /// force phase 0) instead of at the backbone frequency of (x0, v0).
    /// (In the sidecar as `on_orbits`, whether the rows start on their orbits.)
    #[serde(rename = "on_orbits", serialize_with = "ser_is_some")]
    pub orbit_omega: Option<Vec<f64>>,
}

fn ser_is_some<S: serde::Serializer>(
    v: &Option<Vec<f64>>,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_bool(v.is_some())
}

fn ser_inputs<S: serde::Serializer>(v: &[Input], s: S) -> std::result::Result<S::Ok, S::Error> {
    s.collect_seq(v.iter().map(|i| i.column()))
}

impl Points {
    /// Reads and checks the file for `model`; `given` says which inputs the command line (or the
    /// config file) also gives, which the file may not.
    fn read(path: &std::path::Path, model: Model, given: &[Input]) -> Result<Points> {
        let shown = path.display().to_string();
        let bad = |why: String| Error::invalid("--points", &shown, why);
        if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
            return Err(bad(
                "is not a regular file; give a CSV or Parquet file".into()
            ));
        }
        let mut r = TableReader::open(path).map_err(bad)?;
        let h = r.headers().clone();
        flags::check_header("--points", &shown, h.iter())?;
        let cols: Vec<(Input, usize)> = Input::ALL
            .iter()
            .filter_map(|&i| h.iter().position(|c| c == i.column()).map(|k| (i, k)))
            .collect();
        let orbit_col = h
            .iter()
            .position(|c| c == "frequency")
            .filter(|_| h.iter().any(|c| c == "floquet_max"));
        let mut orbit_omega = Vec::new();
        let mut cells: Vec<Vec<Option<f64>>> = Vec::new();
        for (n, rec) in r.records().enumerate() {
            let rec = rec.map_err(bad)?;
            if let Some(k) = orbit_col {
                let t = rec.get(k).unwrap_or("").trim();
                match t.parse::<f64>() {
                    Ok(w) if w.is_finite() && w > 0.0 => orbit_omega.push(w),
                    _ => {
                        return Err(bad(format!(
                            "row {}, column frequency: '{t}' is not an orbit frequency (> 0)",
                            n + 1
                        )))
                    }
                }
            }
            let mut row = Vec::with_capacity(cols.len());
            for &(i, k) in &cols {
                let t = rec.get(k).unwrap_or("").trim();
                row.push(if t.is_empty() {
                    None
                } else {
                    let v: f64 = t.parse().map_err(|_| {
                        bad(format!(
                            "row {}, column {}: '{t}' is not a number",
                            n + 1,
                            i.column()
                        ))
                    })?;
                    if !v.is_finite() {
                        return Err(bad(format!(
                            "row {}, column {}: '{t}' is not finite",
                            n + 1,
                            i.column()
                        )));
                    }
                    Some(v)
                });
            }
            cells.push(row);
        }
        if cells.is_empty() {
            return Err(bad("has no rows".into()));
        }
        // Used columns: those with a value in some row; then every row needs one.
        let used: Vec<usize> = (0..cols.len())
            .filter(|&c| cells.iter().any(|r| r[c].is_some()))
            .collect();
        if used.is_empty() {
            return Err(bad(format!(
                "has none of the input columns ({}) with values",
                Input::ALL.map(|i| i.column()).join(", ")
            )));
        }
        for &c in &used {
            let i = cols[c].0;
            if given.contains(&i) {
                return Err(bad(format!(
                    "gives column {} and so does {}; give it in one place",
                    i.column(),
                    i.flag()
                )));
            }
            if !model.uses(i) {
                return Err(bad(format!(
                    "gives column {}, which the {} model does not use",
                    i.column(),
                    model.name()
                )));
            }
            if let Some(n) = cells.iter().position(|r| r[c].is_none()) {
                return Err(bad(format!(
                    "row {} has no value in column {}",
                    n + 1,
                    i.column()
                )));
            }
        }
        let columns: Vec<Input> = used.iter().map(|&c| cols[c].0).collect();
        let rows: Vec<Vec<f64>> = cells
            .iter()
            .map(|r| used.iter().map(|&c| r[c].unwrap()).collect())
            .collect();
        for (k, &i) in columns.iter().enumerate() {
            let vals: Vec<f64> = rows.iter().map(|r| r[k]).collect();
            flags::check_input(i, &vals).map_err(|e| match e {
                Error::Invalid { value, allowed, .. } => {
                    bad(format!("column {}: {value} {allowed}", i.column()))
                }
                other => other,
            })?;
        }
        let on_orbit =
            orbit_col.is_some() && [Input::X0, Input::V0].iter().all(|i| columns.contains(i));
        Ok(Points {
            file: path.to_path_buf(),
            columns,
            n_rows: rows.len(),
            rows,
            orbit_omega: on_orbit.then_some(orbit_omega),
        })
    }
}

/// A validated sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepConfig {
    pub model: Model,
    /// Values of every input, in `Input::ALL` order (a single 0 for inputs the model lacks).
    pub values: Vec<(String, Vec<f64>)>,
    pub dt: f64,
    pub t_end: f64,
    pub t_measure: f64,
    pub settle_tol: f64,
    pub method: Method,
    pub precision: Precision,
    pub backend: BackendChoice,
    pub omega_band: (f64, f64),
    pub diverge_bound: f64,
    pub output: Option<PathBuf>,
    pub meta: Option<PathBuf>,
    /// `--ramp`, if given.
    pub ramp: Option<Ramp>,
    /// `--config`, if given (its values are already in the fields above).
    pub config_file: Option<PathBuf>,
    /// `--points`, if given: its rows are the slowest factor of the product, and `values` holds
    /// a single placeholder (the first row's value) for each of its columns.
    pub points: Option<Points>,
    /// `--shard I/N`, if given: this run is block I (from 0) of N of the rows.
    pub shard: Option<Shard>,
    /// `--sections K`, if given: the last K crossings of the section are recorded.
    pub sections: Option<Sections>,
    /// `--sections-out`, if given.
    pub sections_out: Option<PathBuf>,
    /// `--lyapunov`: the time from which the tangent's growth is accumulated (the transient's
    /// end), if on.
    pub lyapunov: Option<f64>,
    /// `--sample`, if given: its `n` starts are the fastest factor of the rows, and `values`
    /// holds a single placeholder (the box's lower end) for each of its box's inputs.
    pub sample: Option<Sample>,
    /// The rows' file format (`--format`, else the output's extension; CSV on stdout).
    pub format: TableFormat,
    /// `--checkpoint` / `--resume`, if given (not part of what the rows are).
    #[serde(skip)]
    pub checkpoint: Option<Checkpointing>,
    /// Integrate only up to this step (a segment of a checkpointed run; None: to the end).
    /// The kernels' settings still count from step 0 to `total_steps`, so segments joined end
    /// to end are the whole run.
    #[serde(skip)]
    pub stop_at: Option<u32>,
    #[serde(skip)]
    pub quiet: bool,
}

/// Poincaré sections (`--sections`): each trajectory keeps the last `k` crossings of the force's
/// phase through `phase` (ψ; forced: the drive's phase Ωt, the stroboscopic section t = (n +
/// ψ/2π)T; phase control: φ(t) + φ0) after `t_transient`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sections {
    pub k: u32,
    pub phase: f64,
    pub t_transient: f64,
}

impl Sections {
    /// First step recorded.
    pub fn from_step(&self, dt: f64) -> u32 {
        (self.t_transient / dt).round() as u32
    }
}

/// `--sections`, `--section-phase` and `--t-transient`, checked. The default transient is
/// t-end − (K + 1) periods of the slowest drive (forced), or t-end / 2 under phase control, where
/// Ω is an outcome (the ring keeps the last K crossings, so recording early costs little).
fn sections_of(
    inp: &SweepInputs,
    model: Model,
    values: &[(String, Vec<f64>)],
    points: Option<&Points>,
    t_end: f64,
) -> Result<Option<Sections>> {
    let Some(kg) = &inp.sections else {
        if inp.section_phase.is_some() {
            return Err(Error::flag_only("--section-phase", "needs --sections K"));
        }
        if inp.t_transient.is_some() && !inp.lyapunov {
            return Err(Error::flag_only(
                "--t-transient",
                "needs --sections K or --lyapunov (it ends their transient)",
            ));
        }
        return Ok(None);
    };
    let k = flags::given_number("--sections", Some(kg), 0.0)?;
    let max = MAX_SECTIONS;
    if !(k >= 1.0 && k <= max as f64 && k.fract() == 0.0) {
        return Err(Error::invalid(
            "--sections",
            fmt(k),
            format!("must be a whole number in [1, {max}]"),
        ));
    }
    let phase = scalar("--section-phase", &inp.section_phase, 0.0)?;
    if !(phase.abs() <= 2.0 * std::f64::consts::PI) {
        return Err(Error::invalid(
            "--section-phase",
            fmt(phase),
            "must satisfy |ψ| ≤ 2π (radians; write π/2 as 0.5pi)",
        ));
    }
    let default = if model == Model::Forced {
        let omega_min = forced_omega_min(values, points);
        (t_end - (k + 1.0) * std::f64::consts::TAU / omega_min).max(0.0)
    } else {
        0.5 * t_end
    };
    let t_transient = scalar("--t-transient", &inp.t_transient, default)?;
    if !(t_transient >= 0.0 && t_transient < t_end) {
        return Err(Error::invalid(
            "--t-transient",
            fmt(t_transient),
            format!("must satisfy 0 ≤ t-transient < t-end ({})", fmt(t_end)),
        ));
    }
    Ok(Some(Sections {
        k: k as u32,
        phase,
        t_transient,
    }))
}

/// `--lyapunov`: the accumulation's start, the sections' t-transient, else `--t-transient`,
/// else t-end / 2.
/// A checkpointed run: where its progress goes, how often, and whether it continues one.
#[derive(Clone, Debug)]
pub struct Checkpointing {
    pub path: PathBuf,
    pub every_s: f64,
    pub resume: bool,
}

/// `--checkpoint`, `--checkpoint-every` and `--resume`: the output must be a file (a resumed
/// run writes it whole at its end), and neither sections nor ramps combine with them.
fn checkpoint_of(inp: &SweepInputs, sections: bool, ramp: bool) -> Result<Option<Checkpointing>> {
    let path = match (&inp.checkpoint, &inp.resume) {
        (None, None) => {
            if let Some(e) = &inp.checkpoint_every {
                return Err(Error::invalid(
                    "--checkpoint-every",
                    e,
                    "needs --checkpoint FILE (or --resume FILE)",
                ));
            }
            return Ok(None);
        }
        (Some(c), Some(r)) if c != r => {
            return Err(Error::invalid(
                "--checkpoint",
                c.display(),
                format!(
                    "differs from --resume {}: a resumed run goes on checkpointing to the file it resumes",
                    r.display()
                ),
            ))
        }
        (Some(c), _) => c.clone(),
        (None, Some(r)) => r.clone(),
    };
    let flag = if inp.resume.is_some() {
        "--resume"
    } else {
        "--checkpoint"
    };
    let shown = path.display().to_string();
    if inp.output.is_none() {
        return Err(Error::invalid(
            flag,
            &shown,
            "needs -o FILE: a checkpointed run writes its rows to a file when it ends",
        ));
    }
    if sections {
        return Err(Error::invalid(
            flag,
            &shown,
            "does not combine with --sections (the section rings are not checkpointed)",
        ));
    }
    if ramp {
        return Err(Error::invalid(
            flag,
            &shown,
            "does not combine with --ramp (its values run one after another)",
        ));
    }
    let every_s = match &inp.checkpoint_every {
        None => 60.0,
        Some(t) => match t.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => v,
            _ => {
                return Err(Error::invalid(
                    "--checkpoint-every",
                    t,
                    "must be a number of seconds > 0",
                ))
            }
        },
    };
    if let Some(r) = inp.resume.as_deref().filter(|r| !r.is_file()) {
        let what = if r.exists() {
            "is not a file"
        } else {
            "does not exist"
        };
        return Err(Error::invalid(
            "--resume",
            &shown,
            format!("{what} (give the file that --checkpoint FILE wrote)"),
        ));
    }
    Ok(Some(Checkpointing {
        path,
        every_s,
        resume: inp.resume.is_some(),
    }))
}

/// The rows' format: `--format`, else the output's extension. Parquet needs a file, and a
/// `--format` that contradicts the output's `.csv` or `.parquet` is refused.
fn format_of(inp: &SweepInputs) -> Result<TableFormat> {
    table_format(inp.format, inp.output.as_deref())
}

/// A table's format (`sweep`'s and `merge`'s rows): `format` (`--format`), else the extension
/// of `output` (`-o`; CSV on stdout). Parquet needs a file, and a `--format` that contradicts
/// the output's `.csv` or `.parquet` is refused.
pub fn table_format(format: Option<TableFormat>, output: Option<&Path>) -> Result<TableFormat> {
    let by_path = output.map(TableFormat::of_path);
    let explicit = output.and_then(|p| p.extension()).is_some_and(|e| {
        ["csv", "parquet", "pq"]
            .iter()
            .any(|x| e.eq_ignore_ascii_case(x))
    });
    let resolved = TableFormat::resolve(format, output);
    match (format, output) {
        (Some(TableFormat::Parquet), None) => Err(Error::invalid(
            "--format",
            "parquet",
            "writes a binary file: give -o FILE.parquet (stdout takes CSV only)",
        )),
        (Some(f), Some(p)) if explicit && by_path != Some(f) => Err(Error::invalid(
            "--format",
            f.name(),
            format!(
                "contradicts -o {} (a {} name); name the file .{} or drop --format",
                p.display(),
                by_path.map_or("csv", |b| b.name()),
                f.extension()
            ),
        )),
        _ => Ok(resolved),
    }
}

fn lyapunov_of(inp: &SweepInputs, sections: Option<&Sections>, t_end: f64) -> Result<Option<f64>> {
    if !inp.lyapunov {
        return Ok(None);
    }
    if let Some(s) = sections {
        return Ok(Some(s.t_transient));
    }
    let t = scalar("--t-transient", &inp.t_transient, 0.5 * t_end)?;
    if !(t >= 0.0 && t < t_end) {
        return Err(Error::invalid(
            "--t-transient",
            fmt(t),
            format!("must satisfy 0 ≤ t-transient < t-end ({})", fmt(t_end)),
        ));
    }
    Ok(Some(t))
}

/// The smallest drive frequency Ω of a forced sweep (its ranges and `--points` rows).
fn forced_omega_min(values: &[(String, Vec<f64>)], points: Option<&Points>) -> f64 {
    let from_points = points.iter().flat_map(|p| {
        let c = p.columns.iter().position(|&i| i == Input::OmegaDrive);
        p.rows.iter().filter_map(move |r| c.map(|c| r[c]))
    });
    values[Input::OmegaDrive as usize]
        .1
        .iter()
        .cloned()
        .chain(from_points)
        .fold(f64::INFINITY, f64::min)
}

/// One of N contiguous blocks of a sweep's rows (numbered as in the whole run), for running a
/// sweep as N jobs (a Slurm job array) and merging them (`duffsweep merge`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Parses `I/N` (0 ≤ I < N).
    pub fn parse(flag: &str, s: &str) -> Result<Shard> {
        let bad = || Error::invalid(flag, s, "must be I/N with whole numbers 0 ≤ I < N");
        // From the environment: "I/N (where they came from)".
        let t = s.split(" (").next().unwrap_or(s);
        let (i, n) = t.trim().split_once('/').ok_or_else(bad)?;
        let (i, n): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || i >= n {
            return Err(bad());
        }
        Ok(Shard { index: i, count: n })
    }

    /// The rows of this block of `n`: [I·n/N, (I+1)·n/N).
    pub fn rows(&self, n: usize) -> std::ops::Range<usize> {
        let at = |k: usize| ((k as u128 * n as u128) / self.count as u128) as usize;
        at(self.index)..at(self.index + 1)
    }
}

fn scalar(flag: &str, s: &Option<Given>, default: f64) -> Result<f64> {
    flags::given_number(flag, s.as_ref(), default)
}

/// One run's size: at most [`MAX_TRAJECTORIES`] trajectories.
fn too_many(n: f64) -> Result<()> {
    if n > MAX_TRAJECTORIES as f64 {
        return Err(Error::invalid(
            "the parameter ranges",
            format!("{n:.0} trajectories"),
            format!("one run holds at most {MAX_TRAJECTORIES} trajectories; split the sweep"),
        ));
    }
    Ok(())
}

/// The RANGE given for an input, if any.
fn given_of(inp: &SweepInputs, i: Input) -> Option<&Given> {
    inp.ranges
        .iter()
        .find(|(k, _)| *k == i)
        .and_then(|(_, v)| v.as_ref())
}

/// The product's size from the counts alone, before any range is made.
fn check_counts(inp: &SweepInputs, model: Model) -> Result<()> {
    let counted: f64 = Input::ALL
        .iter()
        .filter(|&&i| model.uses(i))
        .map(|&i| match (i, given_of(inp, i), &inp.beta_tilde) {
            (Input::Beta, None, Some(bt)) => bt.count(),
            (_, Some(g), _) => g.count(),
            _ => range::range_count(model.default_range(i)),
        })
        .product();
    // One range too long on its own is that flag's fault.
    for (i, g) in inp
        .ranges
        .iter()
        .filter_map(|(i, g)| g.as_ref().map(|g| (*i, g)))
    {
        if g.count() > MAX_TRAJECTORIES as f64 {
            return Err(Error::invalid(
                i.flag(),
                g.shown(),
                format!(
                    "{:.0} values; one run holds at most {MAX_TRAJECTORIES} trajectories",
                    g.count()
                ),
            ));
        }
    }
    too_many(counted)
}

/// Every input's values, in `Input::ALL` order (a single 0 for inputs the model lacks), checked.
fn input_values(inp: &SweepInputs, model: Model) -> Result<Vec<(String, Vec<f64>)>> {
    let mut values: Vec<(String, Vec<f64>)> = Vec::new();
    for &i in Input::ALL.iter() {
        let given = given_of(inp, i).cloned();
        if i == Input::Beta {
            let bt = inp.beta_tilde.as_ref().map(Given::shown);
            flags::not_both("--beta", given.is_some(), "--beta-tilde", bt.as_deref())?;
        }
        let given_tilde = i == Input::Beta && inp.beta_tilde.is_some();
        if !model.uses(i) {
            if let Some(v) = &given {
                return Err(Error::invalid(
                    i.flag(),
                    v.shown(),
                    format!("the {} model does not use {}", model.name(), i.flag()),
                ));
            }
            values.push((i.column().to_string(), vec![0.0]));
            continue;
        }
        let vals = if given_tilde {
            let s = inp.beta_tilde.as_ref().unwrap();
            s.values("--beta-tilde")?
                .into_iter()
                .map(|bt| bt * 4.0 / 3.0)
                .collect()
        } else {
            let s = given.unwrap_or_else(|| Given::Text(model.default_range(i).to_string()));
            s.values(i.flag())?
        };
        flags::check_input(i, &vals)?;
        values.push((i.column().to_string(), vals));
    }
    Ok(values)
}

/// `--points`: the file's rows, with its columns' placeholders set in `values`.
fn read_points(
    inp: &SweepInputs,
    model: Model,
    values: &mut [(String, Vec<f64>)],
) -> Result<Option<Points>> {
    Ok(match &inp.points {
        None => None,
        Some(path) => {
            let given: Vec<Input> = Input::ALL
                .into_iter()
                .filter(|&i| {
                    inp.ranges.iter().any(|(k, v)| *k == i && v.is_some())
                        || (i == Input::Beta && inp.beta_tilde.is_some())
                })
                .collect();
            let p = Points::read(path, model, &given)?;
            for (c, &i) in p.columns.iter().enumerate() {
                values[i as usize].1 = vec![p.rows[0][c]];
            }
            Some(p)
        }
    })
}

/// `--sample` and `--seed`.
fn sample_of(
    inp: &SweepInputs,
    model: Model,
    values: &mut [(String, Vec<f64>)],
) -> Result<Option<Sample>> {
    match (&inp.sample, &inp.seed) {
        (None, None) => Ok(None),
        (None, Some(s)) => Err(Error::invalid(
            "--seed",
            s,
            "seeds --sample; give --sample uniform:N or sobol:N",
        )),
        (Some(t), seed) => Sample::parse(t, seed.as_deref(), model, values).map(Some),
    }
}

/// The times and the settling tolerance, (dt, t-end, t-measure, settle-tol), checked.
fn times(
    inp: &SweepInputs,
    model: Model,
    values: &[(String, Vec<f64>)],
    points: Option<&Points>,
) -> Result<(f64, f64, f64, f64)> {
    let (dt0, te0, tm0) = model.default_times();
    let dt = scalar("--dt", &inp.dt, dt0)?;
    if !(dt > 0.0 && dt <= DT_MAX) {
        return Err(Error::invalid(
            "--dt",
            fmt(dt),
            format!("must satisfy 0 < dt ≤ {DT_MAX}"),
        ));
    }
    let t_end = scalar("--t-end", &inp.t_end, te0)?;
    if !(t_end > 0.0) {
        return Err(Error::invalid("--t-end", fmt(t_end), "must be > 0"));
    }
    let t_measure = scalar("--t-measure", &inp.t_measure, tm0.min(t_end))?;
    if !(t_measure > 0.0) || t_measure > t_end {
        return Err(Error::invalid(
            "--t-measure",
            fmt(t_measure),
            format!("must satisfy 0 < t-measure ≤ t-end ({})", fmt(t_end)),
        ));
    }
    let omega_min = if model == Model::Forced {
        forced_omega_min(values, points)
    } else {
        1.0
    };
    let min_measure = MIN_MEASURE_PERIODS * std::f64::consts::TAU / omega_min;
    if t_measure < min_measure {
        return Err(Error::invalid(
            "--t-measure",
            fmt(t_measure),
            format!(
                "must cover at least {MIN_MEASURE_PERIODS} periods, i.e. be ≥ {min_measure:.4}"
            ),
        ));
    }
    let steps = (t_end / dt).round();
    if steps > u32::MAX as f64 / 2.0 {
        // Blame the flag the user gave (dt when both or only dt were given).
        let (flag, v) = if inp.dt.is_some() {
            ("--dt", dt)
        } else {
            ("--t-end", t_end)
        };
        return Err(Error::invalid(
            flag,
            fmt(v),
            format!(
                "t-end/dt = {steps:.3e} steps; at most {} (t-end {}, dt {})",
                u32::MAX / 2,
                fmt(t_end),
                fmt(dt)
            ),
        ));
    }
    let settle_tol = scalar("--settle-tol", &inp.settle_tol, 1e-4)?;
    if !(settle_tol > 0.0 && settle_tol < 1.0) {
        return Err(Error::invalid(
            "--settle-tol",
            fmt(settle_tol),
            "must be in (0, 1)",
        ));
    }
    Ok((dt, t_end, t_measure, settle_tol))
}

/// `--ramp` and `--ramp-down`. The ramped values must ascend: the direction is `--ramp-down`'s,
/// which the sidecar records and `diagram` names its layers by.
fn ramp_of(
    inp: &SweepInputs,
    model: Model,
    points: Option<&Points>,
    values: &[(String, Vec<f64>)],
) -> Result<Option<Ramp>> {
    if let (Some(name), Some(p)) = (&inp.ramp, points) {
        return Err(Error::invalid(
            "--ramp",
            name,
            format!(
                "cannot be combined with --points ({}); ramp a sweep of ranges",
                p.file.display()
            ),
        ));
    }
    Ok(match &inp.ramp {
        None if inp.ramp_down => {
            return Err(Error::flag_only(
                "--ramp-down",
                "needs --ramp INPUT (the parameter to ramp down)",
            ))
        }
        None => None,
        Some(name) => {
            let input = parameter_named("--ramp", name, model)?;
            if values[input as usize].1.windows(2).any(|w| !(w[1] > w[0])) {
                let (flag, text) = inp.given_as(input, model);
                return Err(Error::invalid(
                    flag,
                    text,
                    "a ramp's values must ascend (to ramp down, give them ascending and add \
                     --ramp-down)",
                ));
            }
            Some(Ramp {
                input,
                down: inp.ramp_down,
            })
        }
    })
}

/// The parameter input (`phi0` … `j2`, by column or flag name) that `flag` names, one the model
/// uses.
pub fn parameter_named(flag: &str, name: &str, model: Model) -> Result<Input> {
    let want = name.trim().trim_start_matches("--").replace('-', "_");
    let input = Input::ALL.iter().copied().find(|i| {
        i.column() == want || i.flag().trim_start_matches("--").replace('-', "_") == want
    });
    match input {
        Some(i) if (i as usize) < Input::X0 as usize && model.uses(i) => Ok(i),
        _ => {
            let allowed: Vec<&str> = Input::ALL
                .iter()
                .filter(|i| (**i as usize) < Input::X0 as usize && model.uses(**i))
                .map(|i| i.flag().trim_start_matches("--"))
                .collect();
            Err(Error::invalid(
                flag,
                name,
                format!(
                    "must name a parameter of the {} model: {}",
                    model.name(),
                    allowed.join(", ")
                ),
            ))
        }
    }
}

/// What the text of `--shard-from-env` (`I/N (where from)`) holds in place of an index or a
/// count that the scheduler's variables do not give; the where-from then says what is missing.
pub const SHARD_UNKNOWN: &str = "?";

/// `--shard` (or `--shard-from-env`) of a sweep of `rows` rows.
fn shard_of(inp: &SweepInputs, ramp: Option<&Ramp>, rows: usize) -> Result<Option<Shard>> {
    Ok(match &inp.shard {
        None => None,
        Some(t) => {
            let flag = if t.contains(" (") {
                "--shard-from-env"
            } else {
                "--shard"
            };
            if let Some((value, why)) = t.split_once(" (") {
                if value.contains(SHARD_UNKNOWN) {
                    let why = why.strip_suffix(')').unwrap_or(why);
                    return Err(Error::flag_only(flag, format!("found no shard: {why}")));
                }
            }
            let sh = Shard::parse(flag, t)?;
            if let Some(r) = ramp {
                return Err(Error::invalid(
                    "--shard",
                    t,
                    format!(
                        "cannot be combined with --ramp {} (a ramp's values run in sequence); shard a sweep of ranges",
                        r.input.column()
                    ),
                ));
            }
            if sh.count > rows {
                return Err(Error::invalid(
                    flag,
                    t,
                    format!("N must not exceed the sweep's {rows} rows (a shard would be empty)"),
                ));
            }
            Some(sh)
        }
    })
}

impl SweepConfig {
    /// Validates raw inputs; every problem is reported as one `Error::Invalid` naming the flag.
    pub fn from_inputs(inp: &SweepInputs) -> Result<SweepConfig> {
        let merged = inp.with_config_file()?;
        let inp = &merged;
        let model = inp.model.unwrap_or(Model::SelfSustained);
        check_counts(inp, model)?;
        let mut values = input_values(inp, model)?;
        let points = read_points(inp, model, &mut values)?;
        let sample = sample_of(inp, model, &mut values)?;
        let (dt, t_end, t_measure, settle_tol) = times(inp, model, &values, points.as_ref())?;
        let n: f64 = values.iter().map(|(_, v)| v.len() as f64).product::<f64>()
            * points.as_ref().map_or(1.0, |p| p.rows.len() as f64)
            * sample.as_ref().map_or(1.0, |s| s.n as f64);
        too_many(n)?;
        let ramp = ramp_of(inp, model, points.as_ref(), &values)?;
        let shard = shard_of(inp, ramp.as_ref(), n as usize)?;
        let sections = sections_of(inp, model, &values, points.as_ref(), t_end)?;
        let lyapunov = lyapunov_of(inp, sections.as_ref(), t_end)?;
        let format = format_of(inp)?;
        Ok(SweepConfig {
            model,
            values,
            dt,
            t_end,
            t_measure,
            settle_tol,
            method: inp.method.unwrap_or(Method::Rk4),
            precision: inp.precision.unwrap_or(Precision::F32),
            backend: inp.backend.unwrap_or(BackendChoice::Auto),
            omega_band: (OMEGA_LO, OMEGA_HI),
            diverge_bound: DIVERGE_BOUND,
            output: inp.output.clone(),
            meta: inp.meta.clone(),
            ramp,
            config_file: inp.config_file.clone(),
            points,
            shard,
            sections,
            sections_out: inp.sections_out.clone(),
            lyapunov,
            sample,
            format,
            stop_at: None,
            checkpoint: checkpoint_of(inp, sections.is_some(), ramp.is_some())?,
            quiet: inp.quiet,
        })
    }

    /// The rows this run integrates: all of them, or its shard's block.
    pub fn row_range(&self) -> std::ops::Range<usize> {
        let n = self.n_trajectories();
        match self.shard {
            Some(s) => s.rows(n),
            None => 0..n,
        }
    }

    /// Number of trajectories (the size of the Cartesian product).
    pub fn n_trajectories(&self) -> usize {
        self.values.iter().map(|(_, v)| v.len()).product::<usize>()
            * self.points.as_ref().map_or(1, |p| p.rows.len())
            * self.sample.as_ref().map_or(1, |s| s.n)
    }

    /// Total number of steps (t-end / dt, rounded).
    pub fn total_steps(&self) -> u32 {
        (self.t_end / self.dt).round() as u32
    }

    /// First measured step (t-end − t-measure, in steps).
    pub fn measure_step(&self) -> u32 {
        let m = ((self.t_end - self.t_measure) / self.dt).round() as u32;
        m.min(self.total_steps().saturating_sub(1))
    }
}

fn fmt(v: f64) -> String {
    format!("{v}")
}
