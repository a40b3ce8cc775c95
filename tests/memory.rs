//! Memory that does not grow with the rows: `analyze attractors` (the summary, and the labels
//! written alongside) on a file of 100× more rows peaks within a few MB of the small file's peak
//! resident memory (the child's own high-water mark). The rows are a real sweep's, the settled
//! starts of the bistable forced case repeated, so the clustering has cells to hold.

mod common;
use common::{bin, run_ok};
use std::path::Path;
use std::process::{Command, Stdio};

/// Peak resident memory (KB) of `duffsweep args` run in `dir`, which must succeed: the child's
/// VmHWM (its high-water mark, which only rises), read every millisecond until it exits.
#[cfg(target_os = "linux")]
fn peak_kb(dir: &Path, args: &[&str]) -> u64 {
    let mut child = Command::new(bin())
        .args(args)
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("binary runs");
    let status = format!("/proc/{}/status", child.id());
    let mut peak = 0;
    loop {
        if let Some(kb) = std::fs::read_to_string(&status).ok().and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        }) {
            peak = peak.max(kb);
        }
        if let Some(st) = child.try_wait().unwrap() {
            assert!(st.success(), "{args:?} failed");
            return peak;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

/// The small sweep's header and rows repeated `copies` times into `name`.
fn repeated(dir: &Path, csv: &str, copies: usize, name: &str) {
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    let rows: Vec<&str> = lines.collect();
    let mut out = String::with_capacity(csv.len() * copies);
    out.push_str(header);
    out.push('\n');
    for _ in 0..copies {
        for r in &rows {
            out.push_str(r);
            out.push('\n');
        }
    }
    std::fs::write(dir.join(name), out).unwrap();
}

#[cfg(target_os = "linux")]
#[test]
fn analyze_attractors_holds_no_row() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 64 starts at Ω = 1.7: both states of the bistable band.
    let csv = run_ok(
        d,
        &[
            "sweep",
            "--model",
            "forced",
            "--omega",
            "1.7",
            "--x0",
            "-8:8:8",
            "--v0",
            "-8:8:8",
            "--t-end",
            "600",
            "--backend",
            "cpu",
            "--quiet",
        ],
    );
    repeated(d, &csv, 60, "small.csv");
    repeated(d, &csv, 6000, "large.csv");
    let (h, rows) = common::csv_table(&csv);
    assert!(rows.iter().all(|r| r[h["status"]] == "ok"));
    let summary = |f: &str| {
        run_ok(d, &["analyze", "attractors", f, "--quiet"])
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(12).unwrap().parse::<usize>().unwrap())
            .collect::<Vec<_>>()
    };
    // The same two attractors, each with 100× the count.
    let (s, l) = (summary("small.csv"), summary("large.csv"));
    assert_eq!(s.len(), 2);
    assert_eq!(l, s.iter().map(|c| c * 100).collect::<Vec<_>>());
    for extra in [&[][..], &["--labels", "labels.csv"][..]] {
        let run = |f: &str| {
            let mut a = vec!["analyze", "attractors", f, "-o", "out.csv", "--quiet"];
            a.extend(extra);
            peak_kb(d, &a)
        };
        let (small, large) = (run("small.csv"), run("large.csv"));
        // 384,000 rows held as before this was streamed: about 35 MB more.
        assert!(
            large.saturating_sub(small) < 8 * 1024,
            "{extra:?}: peak {large} KB for 384,000 rows against {small} KB for 3,840"
        );
    }
    let labels = std::fs::read_to_string(d.join("labels.csv")).unwrap();
    assert_eq!(labels.lines().count(), 1 + 64 * 6000);
    assert!(labels.lines().skip(1).all(|l| !l.ends_with(",0")));
}
