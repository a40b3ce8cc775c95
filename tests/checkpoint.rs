//! `sweep --checkpoint FILE` and `--resume FILE` through the binary: a run killed with SIGKILL (at
//! several moments, and again while resuming) and resumed writes the uninterrupted run's rows byte
//! for byte, on the CPU (several chunks, so finished rows and a chunk in flight are both in the
//! checkpoint) and on the GPU backend; SIGTERM saves and exits 143 with no output; the checkpoint
//! is gone after success; a checkpoint of another sweep or another build, and the combinations a
//! checkpoint cannot hold, are bad input (exit 2, no output).

mod common;
use common::{assert_bad, run_ok};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// 140,000 short forced trajectories: three CPU chunks, about two seconds here.
const CPU_SWEEP: &str = "sweep --quiet --backend cpu --model forced --omega 2 --x0 -4,4 --v0 -4,4 \
    --sample uniform:140000 --t-end 20 --t-measure 13";

fn args(s: &str, extra: &[&str]) -> Vec<String> {
    s.split_whitespace()
        .chain(extra.iter().copied())
        .map(String::from)
        .collect()
}

fn s(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn spawn(dir: &Path, a: &[String]) -> Child {
    Command::new(common::bin())
        .args(a)
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Starts `a`, and once `after` has passed and a checkpoint exists, kills it with `signal`
/// (9 or 15); returns its exit code (None when killed), or Some(0) if it finished first.
fn run_and_kill(dir: &Path, a: &[String], after: Duration, signal: i32) -> Option<i32> {
    kill_after(dir, a, after, signal, true)
}

/// Starts `a` and kills it with `signal` once `after` has passed and, with `wait_for_file`, a
/// checkpoint exists; its exit code (None when killed by the signal).
fn kill_after(
    dir: &Path,
    a: &[String],
    after: Duration,
    signal: i32,
    wait_for_file: bool,
) -> Option<i32> {
    let mut c = spawn(dir, a);
    let t0 = Instant::now();
    loop {
        if let Some(st) = c.try_wait().unwrap() {
            return st.code();
        }
        if t0.elapsed() >= after && (!wait_for_file || dir.join("ck").exists()) {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let s = format!("-{signal}");
    Command::new("kill")
        .args([&s, &c.id().to_string()])
        .status()
        .unwrap();
    c.wait().unwrap().code()
}

/// Kills a checkpointed run at each of `kills` (the first fresh, the others while resuming),
/// then resumes it to the end; the rows equal `whole.csv`'s and the checkpoint is gone.
fn killed_and_resumed_equals_whole(dir: &Path, sweep: &str, kills: &[u64]) {
    let _ = std::fs::remove_file(dir.join("r.csv"));
    let every = ["--checkpoint-every", "0.15"];
    let mut interrupted = 0;
    for (k, ms) in kills.iter().enumerate() {
        let flag = if k == 0 { "--checkpoint" } else { "--resume" };
        let a = args(sweep, &[&every[..], &["-o", "r.csv", flag, "ck"]].concat());
        let code = run_and_kill(dir, &a, Duration::from_millis(*ms), 9);
        if code == Some(0) {
            break; // finished before the kill: nothing left to resume
        }
        assert_eq!(code, None, "killed run {k} exited {code:?}");
        assert!(!dir.join("r.csv").exists(), "a killed run left its output");
        assert!(dir.join("ck").exists() && dir.join("ck.rows").exists());
        interrupted += 1;
    }
    assert!(
        interrupted > 0,
        "the runs finished before any kill: lengthen the sweep"
    );
    if !dir.join("r.csv").exists() {
        run_ok(dir, &s(&args(sweep, &["-o", "r.csv", "--resume", "ck"])));
    }
    assert_eq!(
        std::fs::read(dir.join("r.csv")).unwrap(),
        std::fs::read(dir.join("whole.csv")).unwrap(),
        "resumed rows differ from the uninterrupted run's"
    );
    assert!(!dir.join("ck").exists() && !dir.join("ck.rows").exists());
}

#[test]
fn cpu_run_killed_at_several_moments_resumes_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let whole = args(CPU_SWEEP, &["-o", "whole.csv"]);
    run_ok(d, &s(&whole));
    // Killed early, in the middle (while resuming), and late.
    killed_and_resumed_equals_whole(d, CPU_SWEEP, &[400, 500, 700]);
    // Once more, killed once only, later in the first run.
    killed_and_resumed_equals_whole(d, CPU_SWEEP, &[1100]);
}

#[test]
fn sigterm_saves_and_exits_143_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let whole = args(CPU_SWEEP, &["-o", "whole.csv"]);
    run_ok(d, &s(&whole));
    let a = args(
        CPU_SWEEP,
        &[
            "-o",
            "r.csv",
            "--checkpoint",
            "ck",
            "--checkpoint-every",
            "30",
        ],
    );
    // The interval is long: the state saved is the one the signal asked for.
    let code = kill_after(d, &a, Duration::from_millis(600), 15, false);
    assert_eq!(code, Some(143));
    assert!(!d.join("r.csv").exists() && d.join("ck").exists());
    run_ok(d, &s(&args(CPU_SWEEP, &["-o", "r.csv", "--resume", "ck"])));
    assert_eq!(
        std::fs::read(d.join("r.csv")).unwrap(),
        std::fs::read(d.join("whole.csv")).unwrap()
    );
}

#[test]
fn gpu_run_killed_resumes_byte_for_byte() {
    if common::gpu_or_skip("gpu_run_killed_resumes_byte_for_byte").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sweep = "sweep --quiet --backend gpu --model forced --omega 1.2:2.1:16 --x0 -3:5:16 \
        --v0 0:2:16 --t-end 600";
    run_ok(d, &s(&args(sweep, &["-o", "whole.csv"])));
    killed_and_resumed_equals_whole(d, sweep, &[900, 700]);
}

#[test]
fn bad_checkpoint_input_is_refused_with_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let small = "sweep --quiet --backend cpu --model forced --omega 1.5,1.7 --t-end 300";
    let a = |extra: &[&str]| args(small, extra);
    assert_bad(d, &s(&a(&["--checkpoint", "ck"])), "needs -o FILE", &["ck"]);
    assert_bad(
        d,
        &s(&a(&[
            "-o",
            "o.csv",
            "--checkpoint",
            "ck",
            "--sections",
            "4",
        ])),
        "--sections",
        &["o.csv", "ck"],
    );
    assert_bad(
        d,
        &s(&a(&[
            "-o",
            "o.csv",
            "--checkpoint",
            "ck",
            "--checkpoint-every",
            "0",
        ])),
        "--checkpoint-every",
        &["o.csv", "ck"],
    );
    assert_bad(
        d,
        &s(&a(&["-o", "o.csv", "--resume", "none"])),
        "invalid value 'none' for --resume: does not exist",
        &["o.csv"],
    );
    assert_bad(
        d,
        &s(&a(&["-o", "o.csv", "--checkpoint-every", "5"])),
        "--checkpoint",
        &["o.csv"],
    );
    // A checkpoint of another sweep: interrupt one, then resume it with other flags.
    let long = args(
        CPU_SWEEP,
        &[
            "-o",
            "r.csv",
            "--checkpoint",
            "ck",
            "--checkpoint-every",
            "0.1",
        ],
    );
    assert_eq!(run_and_kill(d, &long, Duration::from_millis(300), 9), None);
    let other = CPU_SWEEP.replace("--omega 2", "--omega 2.1");
    assert_bad(
        d,
        &s(&args(&other, &["-o", "r.csv", "--resume", "ck"])),
        "another sweep",
        &["r.csv"],
    );
    // The same sweep's checkpoint from another build (its header's build id changed).
    let bytes = std::fs::read(d.join("ck")).unwrap();
    let key = b"\"build\":\"";
    let at = bytes
        .windows(key.len())
        .position(|w| w == key)
        .expect("a build id in the header")
        + key.len();
    let mut other = bytes.clone();
    other[at..at + 16].copy_from_slice(b"00000000deadbeef");
    assert_ne!(other, bytes);
    std::fs::write(d.join("ck"), other).unwrap();
    assert_bad(
        d,
        &s(&args(CPU_SWEEP, &["-o", "r.csv", "--resume", "ck"])),
        "was written by build 00000000deadbeef",
        &["r.csv"],
    );
    // Another shard of the same sweep.
    let _ = std::fs::remove_file(d.join("ck"));
    let shard0 = args(
        CPU_SWEEP,
        &[
            "-o",
            "p.csv",
            "--shard",
            "0/2",
            "--checkpoint",
            "ck",
            "--checkpoint-every",
            "0.1",
        ],
    );
    assert_eq!(
        run_and_kill(d, &shard0, Duration::from_millis(300), 9),
        None
    );
    assert_bad(
        d,
        &s(&args(
            CPU_SWEEP,
            &["-o", "p.csv", "--shard", "1/2", "--resume", "ck"],
        )),
        "another sweep",
        &["p.csv"],
    );
    // Resumed in another precision: the message says so (before the rows hash, which differs
    // too).
    let f64_run = CPU_SWEEP.replace("--backend cpu", "--backend cpu --precision f64");
    assert_ne!(f64_run, CPU_SWEEP);
    assert_bad(
        d,
        &s(&args(
            &f64_run,
            &["-o", "p.csv", "--shard", "0/2", "--resume", "ck"],
        )),
        "was integrated on cpu in f32, this run is on cpu in f64",
        &["p.csv"],
    );
    // Resumed on another backend.
    let on_gpu = CPU_SWEEP.replace("--backend cpu", "--backend gpu");
    let o = common::run_bin(d, &s(&args(&on_gpu, &["-o", "r.csv", "--resume", "ck"])));
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!d.join("r.csv").exists());
}
