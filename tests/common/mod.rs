//! Helpers shared by the integration tests: GPU availability (skip, or fail under
//! `DUFFSWEEP_REQUIRE_GPU=1`), configs from flag-like pairs, elementwise comparison with a report
//! of the worst trajectory, artifacts under `target/test-artifacts/` on failure, and the real
//! binary run in a folder.
#![allow(dead_code)]
// `!(x <= y)` also catches NaN, which must count as the worst element.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use duffsweep::config::range::parse_range;
use duffsweep::config::{SweepBuilder, SweepConfig};
use duffsweep::engine::gpu::{GpuContext, GpuEnsemble};
use duffsweep::models::{Input, Model};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A GPU ensemble on the first adapter, or None (printed) when there is none; panics instead when
/// `DUFFSWEEP_REQUIRE_GPU=1`, so a run meant to exercise the GPU cannot pass silently.
pub fn gpu_or_skip(test: &str) -> Option<GpuEnsemble> {
    let require = std::env::var("DUFFSWEEP_REQUIRE_GPU")
        .map(|v| v == "1")
        .unwrap_or(false);
    match GpuContext::open(false) {
        Ok(Some(ctx)) => {
            eprintln!(
                "{test}: running on adapter {} ({})",
                ctx.info.name, ctx.info.backend
            );
            Some(GpuEnsemble::new(ctx).expect("ensemble kernel compiles"))
        }
        Ok(None) | Err(_) if !require => {
            eprintln!(
                "{test}: SKIPPED: no wgpu adapter (set DUFFSWEEP_REQUIRE_GPU=1 to make this fail)"
            );
            None
        }
        other => panic!(
            "{test}: DUFFSWEEP_REQUIRE_GPU=1 but no usable wgpu adapter: {:?}",
            other.err()
        ),
    }
}

/// The f64 kernel on the first adapter, or None (printed) when there is no adapter or it has no
/// SHADER_F64; without an adapter it panics under `DUFFSWEEP_REQUIRE_GPU=1` like `gpu_or_skip`.
pub fn gpu_f64_or_skip(test: &str) -> Option<GpuEnsemble> {
    let g = gpu_or_skip(test)?;
    if !g.ctx.f64_enabled {
        eprintln!(
            "{test}: SKIPPED: adapter {} has no SHADER_F64",
            g.ctx.info.name
        );
        return None;
    }
    Some(
        GpuEnsemble::with_precision(g.ctx, duffsweep::config::Precision::F64)
            .expect("f64 ensemble kernel compiles"),
    )
}

/// Exact-orbit parameters with the coupled mode's paper values (ω2 = 1.3, J1 = 1e-4, J2 = 1)
/// and `q2_inv`, `steps` integration steps per period.
pub fn orbit_params(
    model: duffsweep::analysis::periodic::OrbitModel,
    f0: f64,
    q_inv: f64,
    beta: f64,
    q2_inv: f64,
    steps: usize,
) -> duffsweep::analysis::periodic::OrbitParams {
    duffsweep::analysis::periodic::OrbitParams {
        model,
        f0,
        alpha: 1.0,
        multiple: 1,
        q_inv,
        beta,
        omega2: 1.3,
        q2_inv,
        j1: 1e-4,
        j2: 1.0,
        steps,
    }
}

/// A validated config from (input, RANGE as a user would type it) pairs and the times.
pub fn config(
    model: Model,
    ranges: &[(Input, &str)],
    dt: f64,
    t_end: f64,
    t_measure: f64,
) -> SweepConfig {
    ranges
        .iter()
        .fold(SweepBuilder::new(model), |b, (i, s)| {
            b.values(*i, parse_range(i.flag(), s).expect("valid test RANGE"))
        })
        .dt(dt)
        .t_end(t_end)
        .t_measure(t_measure)
        .build()
        .expect("valid test config")
}

/// Folder for artifacts of failed comparisons.
pub fn artifact_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .map(|p| p.join("test-artifacts"))
        .unwrap_or_else(|| PathBuf::from("target/test-artifacts"));
    std::fs::create_dir_all(&d).ok();
    d
}

/// Asserts |g − c| ≤ atol + rtol |c| elementwise; on failure writes both series to
/// `target/test-artifacts/NAME.csv` and reports the worst element.
pub fn assert_close(name: &str, what: &str, g: &[f64], c: &[f64], atol: f64, rtol: f64) {
    assert_eq!(g.len(), c.len());
    let mut worst = (0usize, 0.0f64, 0.0f64);
    for (i, (a, b)) in g.iter().zip(c).enumerate() {
        let err = (a - b).abs();
        let excess = err / (atol + rtol * b.abs());
        if !(excess <= worst.2) {
            worst = (i, err, excess);
        }
    }
    if !(worst.2 <= 1.0) {
        let path = artifact_dir().join(format!("{name}-{what}.csv"));
        let mut s = String::from("index,first,second\n");
        for (i, (a, b)) in g.iter().zip(c).enumerate() {
            s.push_str(&format!("{i},{a:e},{b:e}\n"));
        }
        std::fs::write(&path, s).ok();
        panic!(
            "{name}: {what} differs at trajectory {} by {:e} (atol {atol:e}, rtol {rtol:e}); values {} vs {}; both series in {}",
            worst.0, worst.1, g[worst.0], c[worst.0], path.display()
        );
    }
    eprintln!(
        "{name}: {what} worst error {:e} at trajectory {}",
        worst.1, worst.0
    );
}

/// The `duffsweep` binary under test: `DUFFSWEEP_BIN` where set (a test executable run away
/// from its build tree, as `scripts/gpu-check.sh` does), else the one cargo built.
pub fn bin() -> std::path::PathBuf {
    std::env::var_os("DUFFSWEEP_BIN")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| env!("CARGO_BIN_EXE_duffsweep").into())
}

/// Runs the real `duffsweep` binary with `args` in `dir` (lavapipe's runtime folder there too).
pub fn run_bin(dir: &Path, args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", dir)
        .output()
        .expect("binary runs")
}

/// A CSV text as a header index (column name → position) and rows of cells.
pub fn csv_table(text: &str) -> (std::collections::HashMap<String, usize>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let h = r
        .headers()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, c)| (c.to_string(), i))
        .collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

/// Runs the binary like [`run_bin`], asserts it succeeded (quoting its stderr), returns stdout.
pub fn run_ok(dir: &Path, args: &[&str]) -> String {
    let o = run_bin(dir, args);
    assert!(
        o.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// Bad input: `args` exits with code 2 and one line on stderr containing `needle`, and none of
/// `outputs` (relative to `dir`) exists afterwards.
pub fn assert_bad(dir: &Path, args: &[&str], needle: &str, outputs: &[&str]) {
    let o = run_bin(dir, args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    for f in outputs {
        assert!(!dir.join(f).exists(), "{args:?} left {f}");
    }
}

/// A numeric cell of a [`csv_table`] row (NaN when empty).
pub fn cell(row: &[String], h: &std::collections::HashMap<String, usize>, c: &str) -> f64 {
    row[h[c]].parse().unwrap_or(f64::NAN)
}

/// The coupled model at φ0 = 0.7 (plateau and island) and its box of starts (tests/shock.rs,
/// tests/edge.rs).
pub const COUPLED_07: [&str; 13] = [
    "--model",
    "coupled",
    "--phi0",
    "0.7",
    "--x0",
    "0,20",
    "--x2-0=-2500,2500",
    "--sample",
    "sobol:64",
    "--seed",
    "1",
    "--t-end",
    "3000",
];

/// The forced model at Ω = 1.7 (the bistable band) and its 8 × 8 box of starts
/// (tests/shock.rs, tests/edge.rs).
pub const FORCED_17: [&str; 8] = [
    "--model",
    "forced",
    "--omega",
    "1.7",
    "--x0=-8:8:8",
    "--v0=-16:16:8",
    "--t-end",
    "600",
];
