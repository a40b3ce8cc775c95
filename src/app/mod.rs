//! The application: the command line ([`cli`], the only place with clap types) and one module per
//! subcommand. Each turns its arguments into a validated config, runs the engine or the theory,
//! and writes what comes back through `output/`. Nothing outside `app` imports it.

pub mod analyze;
pub mod attractors;
pub mod basins;
pub mod bench;
pub mod boundary;
pub mod checkpoint;
pub mod cli;
pub mod diagram;
pub mod diagram_from;
pub mod edge;
pub mod edge_phase;
pub mod info;
pub mod merge;
pub mod refine;
pub mod reproduce;
pub mod rows;
pub mod shock;
pub mod sweep;

use crate::output::{all_or_nothing, paths::check_outputs};
use cli::{AnalyzeCommand, Command};
use std::path::{Path, PathBuf};

/// Runs one parsed command line: its output paths are checked before any work starts (bad ones
/// are bad input), and its files appear together when it succeeds, or none of them.
pub fn run(cmd: &Command) -> anyhow::Result<()> {
    // A command's own flags first, so a bad value is blamed before a default path is.
    if let Command::Bench(b) = cmd {
        bench::check_args(b.trajectories, b.steps, &b.backends, b.pairs)?;
    }
    let (outputs, inputs) = paths_of(cmd);
    let o: Vec<(&str, &Path)> = outputs.iter().map(|(f, p)| (*f, p.as_path())).collect();
    let i: Vec<(&str, &Path)> = inputs.iter().map(|(f, p)| (*f, p.as_path())).collect();
    check_outputs(&o, &i)?;
    match cmd {
        Command::Sweep(a) => all_or_nothing(|| sweep::run(&a.sweep.inputs(), a.dry_run)),
        Command::Info => info::run(),
        Command::Bench(b) => all_or_nothing(|| Ok(bench::run(b)?)),
        Command::Analyze(a) => all_or_nothing(|| analyze::run(a)),
        Command::Merge(m) => all_or_nothing(|| Ok(merge::run(m)?)),
        Command::Diagram(d) => all_or_nothing(|| diagram::run(d)),
        Command::Basins(b) => match b.as_ref() {
            cli::BasinsCommand::Continue(c) => all_or_nothing(|| Ok(basins::run(c)?)),
            cli::BasinsCommand::Refine(r) => all_or_nothing(|| Ok(refine::run(r)?)),
        },
        // Its files are written even when a check fails (exit 1 then).
        Command::Reproduce(r) => reproduce::cmd(r),
    }
}

/// A path and the flag that gave it.
type FlagPath = (&'static str, PathBuf);

/// The files a command line names: (flag, path) of its outputs and of its inputs. `sweep`'s
/// outputs from a `--config` file are checked once the file is read (`sweep::run`).
fn paths_of(cmd: &Command) -> (Vec<FlagPath>, Vec<FlagPath>) {
    let mut out: Vec<(&'static str, PathBuf)> = Vec::new();
    let mut inp: Vec<(&'static str, PathBuf)> = Vec::new();
    let mut o = |flag: &'static str, p: &Option<PathBuf>| {
        if let Some(p) = p {
            out.push((flag, p.clone()));
        }
    };
    let sweep_inputs = |s: &cli::SweepArgs, inp: &mut Vec<(&'static str, PathBuf)>| {
        if let Some(p) = &s.points {
            inp.push(("--points", p.clone()));
        }
        if let Some(p) = &s.config {
            inp.push(("--config", p.clone()));
        }
    };
    match cmd {
        Command::Sweep(a) => {
            o("--output", &a.sweep.output);
            o("--meta", &a.sweep.meta);
            sweep_inputs(&a.sweep, &mut inp);
        }
        Command::Info => {}
        Command::Diagram(d) => {
            o("--output", &d.sweep.output);
            o("--counts", &d.counts);
            if let Some(p) = &d.sweep.output {
                out.push(("sidecar", crate::output::meta::sidecar_path(p)));
            }
            sweep_inputs(&d.sweep, &mut inp);
        }
        Command::Bench(b) => o("--report", &Some(b.report.clone())),
        Command::Basins(b) => match b.as_ref() {
            cli::BasinsCommand::Continue(c) => {
                o("--output", &c.sweep.output);
                o("--tipping", &c.tipping);
                if let Some(stem) = &c.plot {
                    o("--plot", &Some(stem.with_extension("png")));
                    o("--plot", &Some(stem.with_extension("svg")));
                }
                sweep_inputs(&c.sweep, &mut inp);
            }
            cli::BasinsCommand::Refine(r) => {
                o("--output", &r.sweep.output);
                o("--plot", &r.plot);
                if let Some(p) = &r.sweep.output {
                    out.push(("sidecar", crate::output::meta::sidecar_path(p)));
                }
                sweep_inputs(&r.sweep, &mut inp);
            }
        },
        Command::Reproduce(_) => {}
        Command::Merge(m) => {
            o("--output", &m.output);
            for p in m.inputs.iter().filter(|p| !p.is_dir()) {
                inp.push(("merge", p.clone()));
            }
        }
        Command::Analyze(a) => match a.as_ref() {
            AnalyzeCommand::Hb(c) | AnalyzeCommand::Periodic(c) => {
                o("--output", &c.output);
                if let Some(p) = &c.seeds {
                    inp.push(("--seeds", p.clone()));
                }
            }
            AnalyzeCommand::MultipleScales(m) => o("--output", &m.output),
            AnalyzeCommand::Backbone(b) => {
                o("--output", &b.output);
                if let Some(p) = &b.fit {
                    inp.push(("--fit", p.clone()));
                }
            }
            AnalyzeCommand::Gap(g) => o("--output", &g.output),
            AnalyzeCommand::Attractors(t) => {
                o("--output", &t.output);
                o("--labels", &t.labels);
                if let Some(stem) = &t.plot {
                    o("--plot", &Some(stem.with_extension("png")));
                    o("--plot", &Some(stem.with_extension("svg")));
                }
                inp.push(("INPUT", t.input.clone()));
            }
            AnalyzeCommand::Edge(e) => {
                o("--output", &e.sweep.output);
                sweep_inputs(&e.sweep, &mut inp);
            }
            AnalyzeCommand::Shock(e) => {
                o("--output", &e.sweep.output);
                sweep_inputs(&e.sweep, &mut inp);
            }
            AnalyzeCommand::Boundary(b) => {
                o("--output", &b.output);
                inp.push(("INPUT", b.input.clone()));
            }
            AnalyzeCommand::Decay(d) => {
                o("--output", &d.sweep.output);
                o("--meta", &d.sweep.meta);
                sweep_inputs(&d.sweep, &mut inp);
            }
        },
    }
    (out, inp)
}
