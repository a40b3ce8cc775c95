//! The application: the command line ([`cli`], the only place with clap types) and one module per
//! subcommand. Each turns its arguments into a validated config, runs the engine or the theory,
//! and writes what comes back through `output/`. Nothing outside `app` imports it.

pub mod analyze;
pub mod attractors;
pub mod bench;
pub mod cli;
pub mod info;
pub mod reproduce;
pub mod rows;
pub mod sweep;

use cli::Command;

/// Runs one parsed command line.
pub fn run(cmd: &Command) -> anyhow::Result<()> {
    match cmd {
        Command::Sweep(a) => sweep::run(&a.inputs()),
        Command::Info => info::run(),
        Command::Bench(b) => Ok(bench::run(b)?),
        Command::Analyze(a) => analyze::run(a),
        Command::Reproduce(r) => reproduce::cmd(r),
    }
}
