//! Bad and unusual input against the real binary, each case in a fresh temp folder: one
//! sentence on stderr naming the flag, exit code 2, no file left behind (only the files the case
//! set up). Then interruptions (SIGINT, SIGTERM, SIGKILL leave no file), outputs that appear
//! together, a failing stderr, a sidecar from another run, and a property test feeding random
//! argument vectors and random config and points files to the subcommands: exit 0 or 2, never a
//! panic (101) or an abort (134), nothing left behind on exit 2.
//!
//! `DUFFSWEEP_UNDER_TEST=/path/to/duffsweep` runs the table against another binary (an older
//! build) and only reports how many cases it mishandles, without failing.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> PathBuf {
    std::env::var_os("DUFFSWEEP_UNDER_TEST")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_duffsweep")))
}

fn other_binary() -> bool {
    std::env::var_os("DUFFSWEEP_UNDER_TEST").is_some()
}

/// Files in `dir` (names), sorted.
fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

/// Runs the binary in `dir` with a time limit; returns (exit code or -signal, stderr).
fn run_in(dir: &Path, args: &[&str], limit: Duration) -> (i32, String) {
    let mut child = Command::new(bin())
        .args(args)
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    let t0 = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            child.stderr.take().unwrap().read_to_string(&mut err).ok();
            #[cfg(unix)]
            {
                use std::os::unix::process::ExitStatusExt;
                if let Some(sig) = st.signal() {
                    return (-sig, err);
                }
            }
            return (st.code().unwrap_or(-1), err);
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return (-999, format!("still running after {limit:?}"));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A file a case needs before it runs.
type Setup = (&'static str, &'static str);

const POINTS_DUP: &str = "x0,x0\n1,2\n";
const POINTS_ABC: &str = "phi0\nabc\n";
const POINTS_NAN: &str = "phi0\nNaN\n";
const POINTS_OMEGA: &str = "omega\n1.5\n";
const NOT_CSV: &str = "\u{0}\u{1}garbage\"\n\"\n";
const CONFIG_OK: &str = "phi0 = 0.5\nt-end = 50\n";
const SWEEP_ABC: &str = "phi0,f0,omega_drive,alpha,q_inv,beta,omega2,q2_inv,j1,j2,x0,v0,x2_0,v2_0,frequency,amplitude,peak,phase_lag,amplitude2,freq_spread,amp_spread,status\nabc,1,,1,0.1,0.1333,,,,,1,0,,,1,1,1,1,,0,0,ok\n";

/// (args, files set up first, text stderr must contain). Every case must exit 2.
fn cases() -> Vec<(Vec<&'static str>, Vec<Setup>, &'static str)> {
    let c = |a: &[&'static str], s: &[Setup], want: &'static str| (a.to_vec(), s.to_vec(), want);
    vec![
        // Output paths.
        c(&["sweep", "-o", "sub"], &[("sub/.keep", "")], "--output"),
        c(
            &["sweep", "-o", "out.csv", "--meta", "out.csv"],
            &[],
            "--meta",
        ),
        c(
            &[
                "sweep", "--points", "p.csv", "--meta", "p.csv", "-o", "o.csv",
            ],
            &[("p.csv", "phi0\n0.5\n")],
            "--meta",
        ),
        c(
            &["sweep", "--points", "p.csv", "-o", "p.csv"],
            &[("p.csv", "phi0\n0.5\n")],
            "--output",
        ),
        c(
            &["sweep", "--config", "c.toml", "-o", "c.toml"],
            &[("c.toml", CONFIG_OK)],
            "--output",
        ),
        c(&["sweep", "-o", "/dev/full"], &[], "--output"),
        c(&["sweep", "-o", "missing/x.csv"], &[], "--output"),
        c(
            &["sweep", "-o", "x.csv", "--meta", "missing/x.json"],
            &[],
            "--meta",
        ),
        c(&["sweep", "-o", ""], &[], "--output"),
        c(
            &["analyze", "hb", "-o", "sub"],
            &[("sub/.keep", "")],
            "--output",
        ),
        c(
            &["analyze", "attractors", "a.csv", "-o", "a.csv"],
            &[("a.csv", SWEEP_ABC)],
            "--output",
        ),
        c(
            &[
                "analyze",
                "attractors",
                "a.csv",
                "--labels",
                "l.csv",
                "-o",
                "l.csv",
            ],
            &[("a.csv", SWEEP_ABC)],
            "--output",
        ),
        c(
            &["analyze", "attractors", "a.csv", "--plot", "missing/m"],
            &[("a.csv", SWEEP_ABC)],
            "--plot",
        ),
        c(
            &["analyze", "backbone", "--fit", "f.csv", "-o", "f.csv"],
            &[("f.csv", "frequency,amplitude\n1.1,1\n")],
            "--output",
        ),
        c(&["bench", "--report", "missing/b.md"], &[], "--report"),
        c(
            &["reproduce", "fig3", "--out", "f"],
            &[("f", "a file")],
            "--out",
        ),
        c(
            &["reproduce", "fig3", "--out", "missing/deeper"],
            &[],
            "--out",
        ),
        // Ranges and sizes.
        c(
            &["sweep", "--x0", "0:1:4294967296", "-o", "x.csv"],
            &[],
            "trajectories",
        ),
        c(
            &["sweep", "--x0", "0:1:18446744073709551615", "-o", "x.csv"],
            &[],
            "--x0",
        ),
        c(
            &[
                "sweep",
                "--x0",
                "0:1:99999999999999999999999",
                "-o",
                "x.csv",
            ],
            &[],
            "--x0",
        ),
        c(
            &[
                "sweep",
                "--x0",
                "0:1:60000",
                "--v0",
                "0:1:60000",
                "-o",
                "x.csv",
            ],
            &[],
            "trajectories",
        ),
        c(
            &["sweep", "--x0=-1e308:1e308:3", "-o", "x.csv"],
            &[],
            "--x0",
        ),
        c(&["sweep", "--x0", "1,2,,3", "-o", "x.csv"], &[], "item 3"),
        c(&["sweep", "--x0", "1,abc", "-o", "x.csv"], &[], "item 2"),
        c(
            &["sweep", "--dt", "0.01,0.005", "-o", "x.csv"],
            &[],
            "single number",
        ),
        c(
            &["sweep", "--t-end", "1:2:3", "-o", "x.csv"],
            &[],
            "single number",
        ),
        c(&["sweep", "--dt", "1e-12", "-o", "x.csv"], &[], "--dt"),
        c(&["sweep", "--phi0", "90", "-o", "x.csv"], &[], "pi"),
        c(&["sweep", "--phi0=-7", "-o", "x.csv"], &[], "--phi0"),
        c(&["sweep", "--phi0", "inf", "-o", "x.csv"], &[], "--phi0"),
        c(&["sweep", "--phi0", "nan", "-o", "x.csv"], &[], "--phi0"),
        c(&["sweep", "--phi0", "1e400", "-o", "x.csv"], &[], "--phi0"),
        c(&["sweep", "--phi0", "3:1:-5", "-o", "x.csv"], &[], "--phi0"),
        c(&["sweep", "--phi0", "1:2:0", "-o", "x.csv"], &[], "--phi0"),
        c(
            &["sweep", "--phi0", "1:2:1.5", "-o", "x.csv"],
            &[],
            "--phi0",
        ),
        c(&["sweep", "--phi0", "1:2", "-o", "x.csv"], &[], "--phi0"),
        c(&["sweep", "--dt", "0", "-o", "x.csv"], &[], "--dt"),
        c(&["sweep", "--dt", "0.5", "-o", "x.csv"], &[], "--dt"),
        c(&["sweep", "--t-end=-5", "-o", "x.csv"], &[], "--t-end"),
        c(
            &["sweep", "--t-measure", "1", "-o", "x.csv"],
            &[],
            "--t-measure",
        ),
        c(
            &["sweep", "--settle-tol", "2", "-o", "x.csv"],
            &[],
            "--settle-tol",
        ),
        c(&["sweep", "--q-inv=-1", "-o", "x.csv"], &[], "--q-inv"),
        c(
            &["sweep", "--model", "forced", "--omega", "50", "-o", "x.csv"],
            &[],
            "--omega",
        ),
        c(
            &["sweep", "--model", "forced", "--phi0", "1", "-o", "x.csv"],
            &[],
            "--phi0",
        ),
        c(
            &["sweep", "--beta", "1", "--beta-tilde", "1", "-o", "x.csv"],
            &[],
            "--beta",
        ),
        c(&["sweep", "--ramp-down", "-o", "x.csv"], &[], "--ramp-down"),
        c(&["sweep", "--ramp", "x0", "-o", "x.csv"], &[], "--ramp"),
        c(
            &["sweep", "--ramp", "nonsense", "-o", "x.csv"],
            &[],
            "--ramp",
        ),
        c(&["bench", "--trajectories", "0"], &[], "--trajectories"),
        c(&["bench", "--steps", "100"], &[], "--steps"),
        c(&["bench", "--backends", "cpu,tpu"], &[], "--backends"),
        c(&["bench", "--pairs", "21"], &[], "--pairs"),
        // Input files.
        c(
            &["sweep", "--points", "p.csv", "-o", "x.csv"],
            &[("p.csv", POINTS_DUP)],
            "twice",
        ),
        c(
            &["sweep", "--points", "p.csv", "-o", "x.csv"],
            &[("p.csv", POINTS_ABC)],
            "row 1",
        ),
        c(
            &["sweep", "--points", "p.csv", "-o", "x.csv"],
            &[("p.csv", POINTS_NAN)],
            "row 1",
        ),
        c(
            &["sweep", "--points", "p.csv", "-o", "x.csv"],
            &[("p.csv", POINTS_OMEGA)],
            "did you mean",
        ),
        c(
            &["sweep", "--points", "p.csv", "-o", "x.csv"],
            &[("p.csv", "")],
            "--points",
        ),
        c(
            &["sweep", "--points", "missing.csv", "-o", "x.csv"],
            &[],
            "--points",
        ),
        c(
            &["sweep", "--config", "c.toml", "-o", "x.csv"],
            &[("c.toml", "phi0 = [\n")],
            "--config",
        ),
        c(
            &["sweep", "--config", "c.toml", "-o", "x.csv"],
            &[("c.toml", "nonsense = 1\n")],
            "--config",
        ),
        c(
            &["sweep", "--config", "c.toml", "-o", "x.csv"],
            &[("c.toml", "dt = true\n")],
            "--config",
        ),
        c(
            &["sweep", "--config", "c.toml"],
            &[("c.toml", "output = \"missing/x.csv\"\n")],
            "--output",
        ),
        c(
            &["analyze", "attractors", "a.csv", "-o", "o.csv"],
            &[("a.csv", SWEEP_ABC)],
            "row 1",
        ),
        c(
            &["analyze", "attractors", "a.csv", "-o", "o.csv"],
            &[("a.csv", NOT_CSV)],
            "attractors",
        ),
        c(
            &["analyze", "attractors", "missing.csv", "-o", "o.csv"],
            &[],
            "attractors",
        ),
        c(
            &["analyze", "backbone", "--fit", "g.csv", "-o", "o.csv"],
            &[("g.csv", NOT_CSV)],
            "g.csv",
        ),
        c(
            &["analyze", "backbone", "--fit", "/dev/zero", "-o", "o.csv"],
            &[],
            "--fit",
        ),
        c(
            &["sweep", "--points", "/dev/zero", "-o", "o.csv"],
            &[],
            "--points",
        ),
        c(
            &["sweep", "--config", "/dev/zero", "-o", "o.csv"],
            &[],
            "--config",
        ),
        c(
            &["analyze", "attractors", "/dev/zero", "-o", "o.csv"],
            &[],
            "INPUT",
        ),
        c(
            &["analyze", "attractors", "sub", "-o", "o.csv"],
            &[("sub/.keep", "")],
            "INPUT",
        ),
        c(
            &["analyze", "backbone", "--fit", "g.csv", "-o", "o.csv"],
            &[("g.csv", "frequency,frequency,amplitude\n1,1,1\n")],
            "twice",
        ),
        c(
            &["analyze", "periodic", "--seeds", "s.csv", "-o", "o.csv"],
            &[("s.csv", "phi0,frequency,amplitude\n0.5,NaN,1\n")],
            "row 1",
        ),
        // Bounded work.
        c(
            &["analyze", "hb", "--max-step", "1e-300", "-o", "o.csv"],
            &[],
            "--max-step",
        ),
        c(
            &["analyze", "periodic", "--max-step", "1e-9", "-o", "o.csv"],
            &[],
            "--max-step",
        ),
        c(
            &[
                "analyze",
                "multiple-scales",
                "--a-init",
                "1e300",
                "--freq-init",
                "1",
                "-o",
                "o.csv",
            ],
            &[],
            "--a-init",
        ),
        c(
            &["analyze", "backbone", "--beta=-1", "-o", "o.csv"],
            &[],
            "'-1'",
        ),
        c(
            &["analyze", "decay", "--backend", "cpu", "-o", "o.csv"],
            &[],
            "--backend",
        ),
        c(
            &["analyze", "hb", "--phi0", "0.1:3:2000000000", "-o", "o.csv"],
            &[],
            "--phi0",
        ),
        c(&["sweep", "-o", "/dev/stdout"], &[], "--output"),
        c(&["sweep", "-o", "/proc/self/fd/1"], &[], "--output"),
        c(
            &["sweep", "--shard-count", "3", "-o", "x.csv"],
            &[],
            "--shard-from-env",
        ),
        c(
            &["sweep", "--phi0", "0.5", "--shard", "0/2", "-o", "x.csv"],
            &[],
            "--shard",
        ),
    ]
}

#[cfg(unix)]
#[test]
fn an_output_through_a_symbolic_link_keeps_the_link() {
    if other_binary() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::os::unix::fs::symlink("real.csv", d.join("link.csv")).unwrap();
    for phi0 in ["0.5", "0.6"] {
        let (code, err) = run_in(
            d,
            &[
                "sweep",
                "--quiet",
                "--backend",
                "cpu",
                "--phi0",
                phi0,
                "--t-end",
                "300",
                "-o",
                "link.csv",
            ],
            Duration::from_secs(60),
        );
        assert_eq!(code, 0, "{err}");
        let m = std::fs::symlink_metadata(d.join("link.csv")).unwrap();
        assert!(
            m.file_type().is_symlink(),
            "the link was replaced by a file"
        );
        let text = std::fs::read_to_string(d.join("real.csv")).unwrap();
        assert!(text.lines().nth(1).unwrap().starts_with(phi0), "{text}");
    }
}

#[test]
fn every_bad_input_is_one_sentence_exit_2_and_no_file() {
    let mut failed = Vec::new();
    let all = cases();
    for (args, setup, want) in &all {
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in setup {
            let p = dir.path().join(name);
            if let Some(d) = p.parent() {
                std::fs::create_dir_all(d).unwrap();
            }
            std::fs::write(&p, text).unwrap();
        }
        let before = files(dir.path());
        let (code, err) = run_in(dir.path(), args, Duration::from_secs(30));
        let after = files(dir.path());
        // One sentence: clap's usage lines after its own one-line errors aside.
        let lines = err
            .lines()
            .filter(|l| {
                !l.contains("XDG_RUNTIME_DIR")
                    && !l.trim().is_empty()
                    && !l.starts_with("Usage:")
                    && !l.starts_with("For more information")
                    // clap lists the missing arguments indented under its one sentence.
                    && !l.starts_with("  ")
            })
            .count();
        let ok = code == 2 && err.contains(want) && lines == 1 && after == before;
        if !ok {
            failed.push(format!(
                "{args:?}: exit {code}, want '{want}' in stderr ({lines} lines): {}; files {after:?} (before {before:?})",
                err.trim()
            ));
        }
    }
    eprintln!(
        "{} of {} bad-input cases mishandled",
        failed.len(),
        all.len()
    );
    if !other_binary() {
        assert!(failed.is_empty(), "{}", failed.join("\n"));
    }
}

#[cfg(unix)]
#[test]
fn an_interrupted_run_leaves_nothing() {
    if other_binary() {
        return;
    }
    for (sig, code) in [
        (libc_sig::SIGINT, 130),
        (libc_sig::SIGTERM, 143),
        (libc_sig::SIGKILL, -9),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let mut child = Command::new(bin())
            .args([
                "sweep",
                "--quiet",
                "--backend",
                "cpu",
                "--t-end",
                "200000",
                "-o",
                "long.csv",
            ])
            .current_dir(dir.path())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(700));
        let t0 = Instant::now();
        Command::new("kill")
            .args([format!("-{sig}"), child.id().to_string()])
            .status()
            .unwrap();
        let st = child.wait().unwrap();
        use std::os::unix::process::ExitStatusExt;
        let got = st.code().unwrap_or_else(|| -st.signal().unwrap_or(0));
        assert_eq!(got, code, "signal {sig}");
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "signal {sig}: slow to exit"
        );
        assert!(
            files(dir.path()).is_empty(),
            "signal {sig}: left {:?}",
            files(dir.path())
        );
    }
}

/// Signal numbers (Linux).
#[cfg(unix)]
mod libc_sig {
    pub const SIGINT: i32 = 2;
    pub const SIGKILL: i32 = 9;
    pub const SIGTERM: i32 = 15;
}

#[test]
fn a_failing_stderr_is_no_panic() {
    if other_binary() {
        return;
    }
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec!["sweep", "--phi0", "0.5", "--t-end", "50", "-o", "x.csv"],
        vec!["sweep", "--dt", "abc"],
        vec![
            "analyze",
            "gap",
            "--omega2",
            "1e300",
            "--sin-phi0-uncoupled",
            "0.5",
            "--nu",
            "1",
        ],
    ] {
        let st = Command::new(bin())
            .args(&args)
            .current_dir(dir.path())
            .stdout(Stdio::null())
            .stderr(full.try_clone().unwrap())
            .status()
            .unwrap();
        assert!(matches!(st.code(), Some(0) | Some(2)), "{args:?}: {st}");
    }
}

#[test]
fn a_sidecar_of_another_run_is_detected() {
    if other_binary() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (phi0, out) in [("0.5", "a.csv"), ("0.6", "b.csv")] {
        let (code, err) = run_in(
            d,
            &[
                "sweep",
                "--quiet",
                "--backend",
                "cpu",
                "--phi0",
                phi0,
                "--t-end",
                "300",
                "-o",
                out,
            ],
            Duration::from_secs(60),
        );
        assert_eq!(code, 0, "{err}");
    }
    let (code, err) = run_in(
        d,
        &["analyze", "attractors", "a.csv", "--quiet", "-o", "s.csv"],
        Duration::from_secs(30),
    );
    assert_eq!(code, 0, "{err}");
    std::fs::copy(d.join("b.csv"), d.join("a.csv")).unwrap();
    let (code, err) = run_in(
        d,
        &["analyze", "attractors", "a.csv", "--quiet", "-o", "t.csv"],
        Duration::from_secs(30),
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("sidecar"), "{err}");
    assert!(!d.join("t.csv").exists());
    // The print is XXH64, as xxhsum computes it (where xxhsum is installed: .ci/run installs it).
    let side = |f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(f)).unwrap()).unwrap()
    };
    let b = side("b.csv.json");
    let print = b["csv"]["xxh64"].as_str().unwrap().to_string();
    match Command::new("xxhsum")
        .args(["-H64", "b.csv"])
        .current_dir(d)
        .output()
    {
        Ok(o) if o.status.success() => {
            let out = String::from_utf8_lossy(&o.stdout);
            assert_eq!(out.split_whitespace().next(), Some(print.as_str()), "{out}");
        }
        _ => eprintln!("xxhsum not found: the XXH64 print is checked by the unit test only"),
    }
    // A sidecar from before XXH64 names its CSV by FNV-1a, which is still checked.
    let csv = std::fs::read(d.join("a.csv")).unwrap();
    let fnv = csv.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| {
        (h ^ x as u64).wrapping_mul(0x100_0000_01b3)
    });
    for (hash, want) in [(format!("{fnv:016x}"), 0), ("0123456789abcdef".into(), 2)] {
        let mut old = b.clone();
        old["csv"] = serde_json::json!({ "bytes": csv.len(), "fnv1a64": hash });
        std::fs::write(d.join("a.csv.json"), old.to_string()).unwrap();
        let (code, err) = run_in(
            d,
            &["analyze", "attractors", "a.csv", "--quiet", "-o", "u.csv"],
            Duration::from_secs(30),
        );
        assert_eq!(code, want, "{err}");
        let _ = std::fs::remove_file(d.join("u.csv"));
    }
}

#[test]
fn outputs_of_one_run_appear_together_or_not_at_all() {
    if other_binary() {
        return;
    }
    // The sidecar's folder vanishes while the run goes: neither the CSV nor the sidecar appear.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("m")).unwrap();
    let mut child = Command::new(bin())
        .args([
            "sweep",
            "--quiet",
            "--backend",
            "cpu",
            "--t-end",
            "3000",
            "-o",
            "x.csv",
            "--meta",
            "m/x.json",
        ])
        .current_dir(d)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(150));
    let _ = std::fs::remove_dir(d.join("m"));
    let st = child.wait().unwrap();
    if st.success() {
        // The run finished before the folder went: both are there.
        assert!(d.join("x.csv").exists() && d.join("m/x.json").exists());
    } else {
        assert!(
            !d.join("x.csv").exists(),
            "the CSV appeared without its sidecar"
        );
    }
}

mod property {
    use super::*;
    use proptest::prelude::*;

    const VALUES: &[&str] = &[
        "0",
        "1",
        "-1",
        "0.5",
        "2",
        "1e300",
        "-1e308:1e308:3",
        "nan",
        "inf",
        "abc",
        "",
        "0.5pi",
        "1,2",
        "1,,2",
        "0:1:3",
        "0:1:0",
        "3:1:4",
        "1:2",
        "0.01",
        "1e-12",
        "90",
        "forced",
        "coupled",
        "self-sustained",
        "rk2",
        "f64",
        "cpu",
        "gpu",
        "x.csv",
        "sub",
        "p.csv",
        "c.toml",
        "/dev/full",
        "/dev/zero",
        "missing/x",
        "phi0",
        "omega",
        "18446744073709551615",
    ];
    const SWEEP_FLAGS: &[&str] = &[
        "--phi0",
        "--f0",
        "--omega",
        "--q-inv",
        "--beta",
        "--beta-tilde",
        "--omega2",
        "--q2-inv",
        "--j1",
        "--j2",
        "--x0",
        "--v0",
        "--x2-0",
        "--v2-0",
        "--dt",
        "--t-end",
        "--t-measure",
        "--settle-tol",
        "--method",
        "--precision",
        "--backend",
        "--model",
        "--ramp",
        "--ramp-down",
        "--points",
        "--config",
        "-o",
        "--meta",
        "--quiet",
    ];
    const ANALYZE: &[(&str, &[&str])] = &[
        (
            "hb",
            &[
                "--model",
                "--phi0",
                "--omega",
                "--f0",
                "--q-inv",
                "--beta",
                "--max-step",
                "-o",
            ],
        ),
        (
            "multiple-scales",
            &[
                "--phi0",
                "--a-init",
                "--freq-init",
                "--tau-i",
                "--tau-end",
                "--points",
                "-o",
            ],
        ),
        (
            "backbone",
            &[
                "--omega",
                "--beta",
                "--beta-tilde",
                "--fit",
                "--freq-col",
                "--amp-col",
                "-o",
            ],
        ),
        (
            "gap",
            &[
                "--omega2",
                "--q2-inv",
                "--nu",
                "--sin-phi0-uncoupled",
                "--omega",
                "-o",
            ],
        ),
        (
            "attractors",
            &["--tol", "--labels", "--plot", "--map", "--diagram", "-o"],
        ),
    ];
    const POINTS: &[&str] = &[
        "phi0\n0.5\n",
        "x0,x0\n1,2\n",
        "phi0\nabc\n",
        "omega\n1\n",
        "phi0,x0\n0.5,\n",
        "",
        "phi0\n1e400\n",
        "q_inv\n-1\n",
        "phi0,f0\n0.5,1\n0.6,2\n",
    ];
    const CONFIGS: &[&str] = &[
        "phi0 = 0.5\n",
        "dt = true\n",
        "nonsense = 1\n",
        "t-end = \"abc\"\n",
        "[x]\n",
        "output = \"sub\"\n",
        "model = \"forced\"\nomega = 1.5\n",
        "phi0 = [0.5, \"0.6\"]\n",
    ];

    /// Caps the run of a valid random vector: a short integration.
    fn short(mut v: Vec<String>) -> Vec<String> {
        for (f, x) in [("--t-end", "20"), ("--t-measure", "10")] {
            if !v.iter().any(|a| a == f) {
                v.push(f.into());
                v.push(x.into());
            }
        }
        v
    }

    fn case() -> impl Strategy<Value = (Vec<String>, usize, usize)> {
        let pair = |flags: &'static [&'static str]| {
            (prop::sample::select(flags), prop::sample::select(VALUES))
                .prop_map(|(f, v)| vec![f.to_string(), v.to_string()])
        };
        let sweep = prop::collection::vec(pair(SWEEP_FLAGS), 0..5).prop_map(|ps| {
            let mut v = vec!["sweep".to_string()];
            v.extend(ps.into_iter().flatten());
            short(v)
        });
        let analyze = (0..ANALYZE.len()).prop_flat_map(move |k| {
            let (name, flags) = ANALYZE[k];
            prop::collection::vec(pair(flags), 0..4).prop_map(move |ps| {
                let mut v = vec!["analyze".to_string(), name.to_string()];
                if name == "attractors" {
                    v.push("a.csv".into());
                }
                v.extend(ps.into_iter().flatten());
                v
            })
        });
        let bench = prop::collection::vec(
            pair(&["--trajectories", "--steps", "--backends", "--report"]),
            1..3,
        )
        .prop_map(|ps| {
            let mut v = vec!["bench".to_string(), "--steps".into(), "10".into()];
            v.extend(ps.into_iter().flatten());
            v
        });
        (
            prop_oneof![6 => sweep, 3 => analyze, 1 => bench],
            0..POINTS.len(),
            0..CONFIGS.len(),
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 3000,
            failure_persistence: None,
            // The same 3,000 cases every run, so CI time and outcome are reproducible.
            rng_seed: proptest::test_runner::RngSeed::Fixed(20261215),
            ..ProptestConfig::default()
        })]
        #[test]
        fn random_argument_vectors_never_panic_and_leave_nothing_on_bad_input(
            (args, p, c) in case()
        ) {
            if other_binary() {
                return Ok(());
            }
            let dir = tempfile::tempdir().unwrap();
            let d = dir.path();
            std::fs::create_dir(d.join("sub")).unwrap();
            std::fs::write(d.join("p.csv"), POINTS[p]).unwrap();
            std::fs::write(d.join("c.toml"), CONFIGS[c]).unwrap();
            std::fs::write(d.join("a.csv"), SWEEP_ABC.replace("abc", "0.5")).unwrap();
            let before = files(d);
            let mut a: Vec<&str> = args.iter().map(String::as_str).collect();
            // `analyze hb` under phase control judges every point by the closed loop (seconds
            // to minutes; tests/loop_floquet.rs checks it): here the fold rule keeps each case
            // short. The forced model takes no --stability.
            let forced = a.windows(2).any(|w| w == ["--model", "forced"]);
            if a.get(1) == Some(&"hb") && !forced {
                a.extend(["--stability", "folds"]);
            }
            let (code, err) = run_in(d, &a, Duration::from_secs(30));
            prop_assert!(code == 0 || code == 2, "{args:?}: exit {code}: {err}");
            prop_assert!(!err.contains("panicked"), "{args:?}: {err}");
            if code == 2 {
                prop_assert_eq!(files(d), before, "{:?} left files", args);
            }
        }
    }
}
