//! `duffsweep reproduce fig2|fig3|fig4|fig5|all`: the paper's figures from the ensemble engine
//! and the analysis, each as CSVs of every plotted series, a PNG and an SVG, plus
//! `fig-check.csv` (measured value, expected value, pass) and `reproduce.json` (device, wall
//! times). The ensembles run through the same validated configs and backends as `sweep`; the
//! curves come from `analysis/`; drawing is in `output::plot`. No WGSL twin.

mod fig2;
mod fig3;
mod fig4;
mod fig5;

use crate::app::rows::write_table;
use crate::config::{BackendChoice, Precision, SweepBuilder, SweepConfig};
use crate::engine::backend::{self, Engine};
use crate::engine::device::DeviceInfo;
use crate::engine::grid::Inputs;
use crate::engine::observables::Observables;
use crate::engine::sweep::run_sweep;
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use crate::app::cli::Which;

/// Options of one `reproduce` run.
#[derive(Clone, Debug)]
pub struct Opts {
    pub which: Which,
    pub out: PathBuf,
    pub backend: BackendChoice,
    pub precision: Precision,
    /// Coarser φ0 grids and orbit resolution (what CI runs); the committed results are full.
    pub quick: bool,
    pub quiet: bool,
}

/// The outcome of a check, as `fig-check.csv`'s `pass` column writes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Holds: `true`.
    Pass,
    /// Does not hold: `false` (`reproduce` exits 1).
    Fail,
    /// A documented difference, reported and not asserted: `info`.
    Info,
}

impl Verdict {
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Pass => "true",
            Verdict::Fail => "false",
            Verdict::Info => "info",
        }
    }
}

/// One line of `fig-check.csv`.
#[derive(Clone, Debug)]
pub struct Check {
    pub figure: &'static str,
    pub check: String,
    pub measured: String,
    pub expected: String,
    pub pass: Verdict,
}

impl Check {
    pub fn new(
        figure: &'static str,
        check: &str,
        measured: String,
        expected: &str,
        ok: bool,
    ) -> Self {
        Check {
            figure,
            check: check.to_string(),
            measured,
            expected: expected.to_string(),
            pass: if ok { Verdict::Pass } else { Verdict::Fail },
        }
    }
    pub fn info(figure: &'static str, check: &str, measured: String, expected: &str) -> Self {
        Check {
            figure,
            check: check.to_string(),
            measured,
            expected: expected.to_string(),
            pass: Verdict::Info,
        }
    }
}

/// The ensemble engine, opened once and reused for every sweep of a run.
pub struct Ensemble {
    engine: Option<Engine>,
    pub device: Option<DeviceInfo>,
    backend: BackendChoice,
    precision: Precision,
    quiet: bool,
}

/// One finished trajectory.
#[derive(Clone, Copy, Debug)]
pub struct Dot {
    pub inputs: Inputs,
    pub obs: Observables,
}

impl Dot {
    pub fn get(&self, i: Input) -> f64 {
        self.inputs[i as usize]
    }
    pub fn ok(&self) -> bool {
        self.obs.status == crate::engine::observables::Status::Ok
    }
}

/// A RANGE string for a list of values (shortest round-trip formatting).
pub fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:?}"))
        .collect::<Vec<_>>()
        .join(",")
}

impl Ensemble {
    pub fn new(backend: BackendChoice, precision: Precision, quiet: bool) -> Self {
        Ensemble {
            engine: None,
            device: None,
            backend,
            precision,
            quiet,
        }
    }
    /// Runs the Cartesian product of `ranges` (other inputs and the times at the model's defaults).
    pub fn run(&mut self, model: Model, ranges: &[(Input, Vec<f64>)]) -> Result<Vec<Dot>> {
        let cfg = self.config(model, ranges, None)?;
        self.run_cfg(cfg)
    }
    /// As [`Ensemble::run`], to `t_end` instead of the model's default.
    pub fn run_to(
        &mut self,
        model: Model,
        ranges: &[(Input, Vec<f64>)],
        t_end: f64,
    ) -> Result<Vec<Dot>> {
        let cfg = self.config(model, ranges, Some(t_end))?;
        self.run_cfg(cfg)
    }
    /// One trajectory started on a periodic orbit of frequency `omega` whose state at the
    /// force's phase zero `ranges` gives (as `sweep --points` of an `analyze periodic` file).
    pub fn run_on_orbit(
        &mut self,
        model: Model,
        ranges: &[(Input, Vec<f64>)],
        omega: f64,
    ) -> Result<Vec<Dot>> {
        let mut cfg = self.config(model, ranges, None)?;
        cfg.points = Some(crate::config::Points {
            file: "(analyze periodic orbit)".into(),
            columns: Vec::new(),
            rows: vec![Vec::new()],
            n_rows: 1,
            orbit_omega: Some(vec![omega]),
        });
        self.run_cfg(cfg)
    }
    /// The Cartesian product of `ranges`, to `t_end` or the model's default.
    fn config(
        &self,
        model: Model,
        ranges: &[(Input, Vec<f64>)],
        t_end: Option<f64>,
    ) -> Result<SweepConfig> {
        let b = ranges
            .iter()
            .fold(SweepBuilder::new(model), |b, (i, v)| {
                b.values(*i, v.clone())
            })
            .precision(self.precision)
            .backend(self.backend);
        match t_end {
            Some(t) => b.t_end(t),
            None => b,
        }
        .build()
    }
    fn run_cfg(&mut self, cfg: SweepConfig) -> Result<Vec<Dot>> {
        if self.engine.is_none() {
            let (e, d) = backend::select(&cfg)?;
            if !self.quiet {
                crate::note!(
                    "duffsweep reproduce: ensembles on {} ({}): {}",
                    d.backend,
                    d.name,
                    d.reason
                );
            }
            self.engine = Some(e);
            self.device = Some(d);
        }
        let engine = self.engine.as_mut().unwrap();
        let mut out = Vec::with_capacity(cfg.n_trajectories());
        run_sweep(&cfg, engine, |(inputs, obs, _)| {
            out.extend(
                inputs
                    .into_iter()
                    .zip(obs)
                    .map(|(inputs, obs)| Dot { inputs, obs }),
            );
            Ok(())
        })?;
        Ok(out)
    }
}

/// Writes a CSV into the output folder.
pub fn csv(dir: &Path, name: &str, header: &[&str], rows: &[Vec<String>]) -> Result<()> {
    write_table(Some(&dir.join(name)), header, rows)
}

/// What `reproduce` produced: the checks, for the caller to report.
pub struct Report {
    pub checks: Vec<Check>,
}

/// Runs the requested figures into `o.out`.
pub fn run(o: &Opts) -> Result<Report> {
    std::fs::create_dir_all(&o.out).map_err(|e| Error::Io {
        path: o.out.display().to_string(),
        source: e,
    })?;
    let mut ens = Ensemble::new(o.backend, o.precision, o.quiet);
    let mut checks = Vec::new();
    let mut times: Vec<(String, f64)> = Vec::new();
    let figs: Vec<Which> = match o.which {
        Which::All => vec![Which::Fig2, Which::Fig3, Which::Fig4, Which::Fig5],
        w => vec![w],
    };
    for f in figs {
        let t0 = Instant::now();
        let (name, mut c) = match f {
            Which::Fig2 => ("fig2", fig2::run(o, &mut ens)?),
            Which::Fig3 => ("fig3", fig3::run(o)?),
            Which::Fig4 => ("fig4", fig4::run(o, &mut ens)?),
            Which::Fig5 => ("fig5", fig5::run(o)?),
            Which::All => unreachable!(),
        };
        let dt = t0.elapsed().as_secs_f64();
        if !o.quiet {
            let failed = c.iter().filter(|x| x.pass == Verdict::Fail).count();
            crate::note!(
                "duffsweep reproduce: {name} in {dt:.1} s, {} checks, {failed} failed",
                c.len()
            );
        }
        times.push((name.to_string(), dt));
        checks.append(&mut c);
    }
    // fig-check.csv: merged with the rows of figures not rerun this time.
    let path = o.out.join("fig-check.csv");
    let rerun: Vec<&str> = times.iter().map(|(n, _)| n.as_str()).collect();
    let mut rows: Vec<Vec<String>> = Vec::new();
    if let Ok(mut r) = csv::Reader::from_path(&path) {
        for rec in r.records().flatten() {
            let of_rerun = rerun
                .iter()
                .any(|n| rec[0] == **n || rec[0].starts_with(&format!("{n}-")));
            if rec.len() == 5 && !of_rerun {
                rows.push(rec.iter().map(String::from).collect());
            }
        }
    }
    for c in &checks {
        rows.push(vec![
            c.figure.to_string(),
            c.check.clone(),
            c.measured.clone(),
            c.expected.clone(),
            c.pass.as_str().to_string(),
        ]);
    }
    rows.sort_by(|a, b| a[0].cmp(&b[0]));
    write_table(
        Some(&path),
        &["figure", "check", "measured", "expected", "pass"],
        &rows,
    )?;
    // reproduce.json: device and wall time per figure (figures not rerun keep their entries).
    let dev = ens.device.clone();
    let json_path = o.out.join("reproduce.json");
    let mut figures: Vec<serde_json::Value> = std::fs::read_to_string(&json_path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["figures"].as_array().cloned())
        .unwrap_or_default()
        .into_iter()
        .filter(|f| !rerun.iter().any(|n| f["figure"] == *n))
        .collect();
    let device_json = dev.as_ref().map(|d| {
        serde_json::json!({
            "backend": d.backend, "name": d.name, "api": d.api, "driver": d.driver, "reason": d.reason
        })
    });
    for (n, t) in &times {
        figures.push(serde_json::json!({
            "figure": n,
            "wall_time_s": t,
            "quick": o.quick,
            "precision": format!("{:?}", o.precision).to_lowercase(),
            // fig3 and fig5 run no ensemble.
            "ensemble_device": if n == "fig2" || n == "fig4" { device_json.clone() } else { None },
        }));
    }
    figures.sort_by(|a, b| a["figure"].as_str().cmp(&b["figure"].as_str()));
    let meta = serde_json::json!({
        "program": "duffsweep",
        "version": env!("CARGO_PKG_VERSION"),
        "build": crate::output::meta::BUILD_ID,
        "figures": figures,
        "cpu_threads": rayon::current_num_threads(),
    });
    let mut f = crate::output::AtomicFile::create(&json_path)?;
    use std::io::Write;
    f.writer()
        .write_all(
            serde_json::to_string_pretty(&meta)
                .unwrap_or_default()
                .as_bytes(),
        )
        .map_err(|e| Error::Io {
            path: "reproduce.json".into(),
            source: e,
        })?;
    f.commit()?;
    Ok(Report { checks })
}

/// Relative difference.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// Scientific formatting for the check table.
pub fn sci(v: f64) -> String {
    format!("{v:.3e}")
}

/// `duffsweep reproduce`: figures and checks; exit code 1 when a check fails (files are written).
pub fn cmd(a: &crate::app::cli::ReproduceArgs) -> anyhow::Result<()> {
    let o = Opts {
        which: a.which,
        out: a.out.clone(),
        backend: a.backend,
        precision: a.precision,
        quick: a.quick,
        quiet: a.quiet,
    };
    crate::output::paths::check_out_folder("--out", &o.out)?;
    // Every file of the run appears at its end, or none (a failed check still writes them).
    let rep = crate::output::all_or_nothing(|| run(&o))?;
    let failed: Vec<String> = rep
        .checks
        .iter()
        .filter(|c| c.pass == Verdict::Fail)
        .map(|c| {
            format!(
                "{}: {} (measured {}, expected {})",
                c.figure, c.check, c.measured, c.expected
            )
        })
        .collect();
    if !failed.is_empty() {
        anyhow::bail!("{} check(s) failed: {}", failed.len(), failed.join("; "));
    }
    Ok(())
}
