//! `duffsweep bench`: measures every model × backend × precision (`engine::bench`) and writes
//! the Markdown table of results/bench.md.

use crate::app::cli::BenchArgs;
use crate::engine::bench::measure_all;
use crate::error::Result;
use crate::output::AtomicFile;
use std::io::Write;

/// `duffsweep bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    let (n, steps, backends, report) = (
        args.trajectories,
        args.steps,
        args.backends.as_str(),
        args.report.as_path(),
    );
    check_args(n, steps, backends)?;
    let rows = measure_all(n, steps, backends)?;
    let mut md = String::new();
    md.push_str("# Throughput (`duffsweep bench`)\n\n");
    md.push_str(&format!(
        "Command: `duffsweep bench --trajectories {n} --steps {steps} --backends {backends}`; RK4, dt = 0.01, \
         t-measure = max(t-end/4, 60); forced: Ω = 0.5…3.5, self-sustained and coupled: φ0 = 0.01π…0.99π, \
         from x0 = 1. Whole runs timed (initialisation, integration with the phase fit, readback, \
         observables; not the CSV).\n\n"
    ));
    md.push_str("| model | backend | device | precision | trajectories | steps | seconds | trajectory-steps/s |\n");
    md.push_str("|---|---|---|---|---|---|---|---|\n");
    for r in &rows {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.2} | {:.3e} |\n",
            r.model, r.backend, r.device, r.precision, r.trajectories, r.steps, r.seconds, r.rate
        ));
    }
    let mut f = AtomicFile::create(report)?;
    f.writer()
        .write_all(md.as_bytes())
        .map_err(|e| crate::error::Error::Io {
            path: report.display().to_string(),
            source: e,
        })?;
    f.commit()?;
    Ok(())
}

/// Fewest steps the bench takes: it measures over max(t-end/4, 60) (at most t-end), which must
/// cover four periods of its slowest drive (Ω = 0.5), 16π ≈ 50.27 time units of dt = 0.01.
pub const MIN_STEPS: u32 = 5027;

/// `bench`'s own flags, named as the user typed them, before anything runs.
pub fn check_args(n: usize, steps: u32, backends: &str) -> Result<()> {
    use crate::config::MAX_TRAJECTORIES;
    use crate::error::Error;
    if n == 0 || n > MAX_TRAJECTORIES {
        return Err(Error::invalid(
            "--trajectories",
            n,
            format!("must be in [1, {MAX_TRAJECTORIES}]"),
        ));
    }
    if !(MIN_STEPS..=u32::MAX / 2).contains(&steps) {
        return Err(Error::invalid(
            "--steps",
            steps,
            format!(
                "must be in [{MIN_STEPS}, {}]: the bench measures over max(t-end/4, 60) time units, \
                 which must cover four periods at Ω = 0.5",
                u32::MAX / 2
            ),
        ));
    }
    for b in backends.split(',').map(str::trim) {
        if b != "cpu" && b != "gpu" {
            return Err(Error::invalid(
                "--backends",
                backends,
                "a comma list of cpu, gpu",
            ));
        }
    }
    Ok(())
}
