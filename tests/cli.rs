//! The real binary in a fresh temp folder per test: CSV header and row order, the metadata
//! sidecar, stdout output, and every bad-input case (one sentence naming the flag, exit code 2,
//! no output file, no temporary left behind). Plus property tests of RANGE parsing.

use duffsweep::app::rows::header;
use duffsweep::config::range::parse_range;
use duffsweep::output::tabular::TableReader;
use proptest::prelude::*;
use std::path::Path;
use std::process::Command;

mod common;
use common::run_bin as run;

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

const QUICK: [&str; 6] = ["--backend", "cpu", "--t-end", "200", "--t-measure", "50"];

#[test]
fn sweep_writes_header_rows_in_order_and_sidecar() {
    let d = tempfile::tempdir().unwrap();
    let args = vec![
        "sweep",
        "--phi0",
        "0.2pi:0.8pi:4",
        "--x0",
        "0,1",
        "-o",
        "out.csv",
        "--quiet",
        "--backend",
        "cpu",
        "--t-end",
        "800",
        "--t-measure",
        "100",
    ];
    let o = run(d.path(), &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(files(d.path()), vec!["out.csv", "out.csv.json"]);
    let mut r = csv::Reader::from_path(d.path().join("out.csv")).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(h, header());
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), 8);
    // phi0 varies slowest, x0 fastest; unused inputs are empty.
    let phi: Vec<f64> = rows.iter().map(|x| x[0].parse().unwrap()).collect();
    let x0: Vec<f64> = rows.iter().map(|x| x[10].parse().unwrap()).collect();
    assert!(phi.windows(2).all(|w| w[0] <= w[1]));
    assert!((phi[0] - 0.2 * std::f64::consts::PI).abs() < 1e-15);
    assert_eq!(x0, vec![0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0]);
    assert_eq!(&rows[0][2], "", "omega_drive is empty for self-sustained");
    assert_eq!(&rows[0][18], "", "amplitude2 is empty for self-sustained");
    assert!(rows.iter().all(|x| &x[24] == "ok"));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("out.csv.json")).unwrap())
            .unwrap();
    assert_eq!(meta["device"]["backend"], "cpu");
    assert_eq!(meta["n_trajectories"], 8);
    assert_eq!(meta["precision"], "f32");
    assert_eq!(meta["method"], "rk4");
    assert!(meta["wall_time_s"].as_f64().unwrap() > 0.0);
    assert!(meta["version"].is_string());
}

#[test]
fn f64_on_the_gpu_runs_the_f64_kernel_or_says_why_not() {
    // `--backend gpu --precision f64`: the f64 kernel where the adapter has SHADER_F64 (lavapipe
    // has), with its check against the CPU reported; the CSV then equals the CPU f64 run to 1e-9.
    let d = tempfile::tempdir().unwrap();
    let common = [
        "sweep",
        "--phi0",
        "0.2pi,0.5pi,0.8pi",
        "--quiet",
        "--precision",
        "f64",
    ];
    let mut g = common.to_vec();
    g.extend([
        "--backend",
        "gpu",
        "--t-end",
        "300",
        "--t-measure",
        "60",
        "-o",
        "g.csv",
    ]);
    let o = run(d.path(), &g);
    if !o.status.success() {
        let require = std::env::var("DUFFSWEEP_REQUIRE_GPU").is_ok_and(|v| v == "1");
        assert!(!require, "{}", String::from_utf8_lossy(&o.stderr));
        eprintln!(
            "SKIPPED: no wgpu adapter ({})",
            String::from_utf8_lossy(&o.stderr)
        );
        return;
    }
    let mut c = common.to_vec();
    c.extend([
        "--backend",
        "cpu",
        "--t-end",
        "300",
        "--t-measure",
        "60",
        "-o",
        "c.csv",
    ]);
    assert!(run(d.path(), &c).status.success());
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("g.csv.json")).unwrap())
            .unwrap();
    assert_eq!(meta["precision"], "f64");
    let reason = meta["device"]["reason"].as_str().unwrap();
    if meta["device"]["backend"] == "gpu" {
        assert!(reason.contains("f64 kernel"), "{reason}");
    } else {
        assert!(reason.contains("runs on the CPU"), "{reason}");
    }
    let rows = |f: &str| -> Vec<csv::StringRecord> {
        csv::Reader::from_path(d.path().join(f))
            .unwrap()
            .records()
            .map(|x| x.unwrap())
            .collect()
    };
    let (gr, cr) = (rows("g.csv"), rows("c.csv"));
    assert_eq!(gr.len(), 3);
    for (a, b) in gr.iter().zip(&cr) {
        // frequency, amplitude, peak, phase_lag; then the status.
        for k in [14, 15, 16, 17] {
            let (x, y): (f64, f64) = (a[k].parse().unwrap(), b[k].parse().unwrap());
            assert!(
                (x - y).abs() <= 1e-9 * (1.0 + y.abs()),
                "column {k}: {x} vs {y}"
            );
        }
        assert_eq!(&a[24], &b[24]);
    }
}

#[test]
fn ramp_runs_rows_in_the_usual_order_and_records_itself() {
    // Forced, Ω ramped down through the bistable band from two starts: rows keep the documented
    // order (Ω slowest, x0 fastest), the sidecar names the ramp, and both starts keep to the
    // low branch down to Ω = 1.5.
    let d = tempfile::tempdir().unwrap();
    let ramp = |omega: &str, down: &[&str], out: &str| -> Vec<csv::StringRecord> {
        let mut args = vec![
            "sweep", "--model", "forced", "--omega", omega, "--x0", "0.5,6",
        ];
        args.extend(["--ramp", "omega"]);
        args.extend(down);
        args.extend([
            "--t-end",
            "300",
            "--t-measure",
            "60",
            "--backend",
            "cpu",
            "--quiet",
        ]);
        let o = run(d.path(), &[&args[..], &["-o", out]].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        csv::Reader::from_path(d.path().join(out))
            .unwrap()
            .records()
            .map(|x| x.unwrap())
            .collect()
    };
    let rows = ramp("1.5:2.5:5", &["--ramp-down"], "r.csv");
    assert_eq!(rows.len(), 10);
    let col = |k: usize| -> Vec<f64> { rows.iter().map(|r| r[k].parse().unwrap()).collect() };
    assert_eq!(
        col(2),
        vec![1.5, 1.5, 1.75, 1.75, 2.0, 2.0, 2.25, 2.25, 2.5, 2.5]
    );
    assert_eq!(
        col(10),
        vec![0.5, 6.0, 0.5, 6.0, 0.5, 6.0, 0.5, 6.0, 0.5, 6.0]
    );
    let amp = col(15);
    assert!(
        amp[0] < 1.5 && amp[1] < 1.5,
        "Ω = 1.5 on the low branch: {amp:?}"
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("r.csv.json")).unwrap())
            .unwrap();
    assert_eq!(meta["config"]["ramp"]["input"], "omega_drive");
    assert_eq!(meta["config"]["ramp"]["down"], true);
    // The direction is --ramp-down's, recorded in the sidecar: a ramp's values must ascend.
    rejected(
        &[
            "sweep",
            "--model",
            "forced",
            "--omega",
            "2.5:1.5:5",
            "--ramp",
            "omega",
            "-o",
            "down.csv",
        ],
        "'2.5:1.5:5' for --omega: a ramp's values must ascend",
        true,
    );
}

#[test]
fn sweep_to_stdout_and_meta_flag() {
    let d = tempfile::tempdir().unwrap();
    let mut args = vec![
        "sweep", "--model", "forced", "--omega", "1.2,1.5", "--meta", "m.json",
    ];
    args.extend(QUICK);
    let o = run(d.path(), &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0], header().join(","));
    assert_eq!(files(d.path()), vec!["m.json"]);
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(err.contains("cpu"), "stderr names the backend: {err}");
}

#[test]
fn coupled_model_writes_amplitude2() {
    let d = tempfile::tempdir().unwrap();
    let o = run(
        d.path(),
        &[
            "sweep",
            "--model",
            "coupled",
            "--phi0",
            "0.5",
            "--backend",
            "cpu",
            "--t-end",
            "300",
            "--t-measure",
            "50",
            "--quiet",
        ],
    );
    assert!(o.status.success());
    let out = String::from_utf8(o.stdout).unwrap();
    let row: Vec<&str> = out.lines().nth(1).unwrap().split(',').collect();
    assert!(
        row[18].parse::<f64>().unwrap() > 0.0,
        "amplitude2 = {}",
        row[18]
    );
    assert_eq!(row[6], "1.3");
}

fn bad(args: &[&str], flag: &str) {
    bad_lines(args, flag, true)
}

/// Like `bad`, for errors found by clap itself (an unknown enum value), whose message also lists
/// the possible values on a second line.
fn bad_clap(args: &[&str], flag: &str) {
    bad_lines(args, flag, false)
}

fn bad_lines(args: &[&str], flag: &str, one_line: bool) {
    let mut all = vec!["sweep", "-o", "out.csv", "--backend", "cpu"];
    all.extend(args);
    rejected(&all, flag, one_line);
}

/// The command fails with exit code 2, names `flag` (in one line if asked), and writes nothing.
fn rejected(all: &[&str], flag: &str, one_line: bool) {
    let d = tempfile::tempdir().unwrap();
    let o = run(d.path(), all);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{all:?}: exit {:?}, stderr {err}",
        o.status.code()
    );
    assert!(
        err.contains(flag),
        "{all:?}: message should name {flag}: {err}"
    );
    if one_line {
        assert_eq!(err.trim().lines().count(), 1, "{all:?}: one line: {err}");
    }
    assert!(
        files(d.path()).is_empty(),
        "{all:?} left files: {:?}",
        files(d.path())
    );
}

#[test]
fn bad_input_is_one_sentence_exit_2_and_no_file() {
    bad(&["--dt", "0"], "--dt");
    bad(&["--dt", "-0.01"], "--dt");
    bad(&["--dt", "nan"], "--dt");
    bad(&["--dt", "0.5"], "--dt");
    bad(&["--t-end", "0"], "--t-end");
    bad(&["--t-end", "100", "--t-measure", "200"], "--t-measure");
    bad(&["--t-measure", "5"], "--t-measure");
    bad(&["--phi0", "1:0:5", "--ramp", "phi0"], "--phi0");
    bad(&["--phi0", "0:1:0"], "--phi0");
    bad(&["--phi0", "0:1"], "--phi0");
    bad(&["--phi0", "inf"], "--phi0");
    bad(&["--phi0", ""], "--phi0");
    bad(&["--f0", "1,,2"], "--f0");
    bad(&["--x0", "abc"], "--x0");
    bad(&["--q-inv", "-0.1"], "--q-inv");
    bad(&["--beta", "0.1", "--beta-tilde", "0.1"], "--beta-tilde");
    bad(&["--omega", "1.2"], "--omega");
    bad(&["--omega2", "1.2"], "--omega2");
    bad(&["--j1", "0.1"], "--j1");
    bad(&["--x2-0", "0.1"], "--x2-0");
    bad(&["--model", "forced", "--phi0", "1"], "--phi0");
    bad(&["--model", "forced", "--omega", "0"], "--omega");
    bad(&["--model", "coupled", "--omega2", "-1"], "--omega2");
    bad(
        &["--phi0", "0:1:100000", "--f0", "0:1:100000"],
        "trajectories",
    );
    bad(&["--settle-tol", "0"], "--settle-tol");
    bad(&["--ramp", "x0"], "--ramp");
    bad(&["--ramp", "omega"], "--ramp");
    bad(&["--ramp", "nonsense"], "--ramp");
    bad(&["--model", "forced", "--ramp", "phi0"], "--ramp");
    bad(&["--ramp-down"], "--ramp-down");
    bad_clap(&["--method", "rk3"], "--method");
    bad_clap(&["--model", "van-der-pol"], "--model");
}

#[test]
fn info_lists_adapters_and_the_auto_choice() {
    let d = tempfile::tempdir().unwrap();
    let o = run(d.path(), &["info"]);
    assert!(o.status.success());
    let s = String::from_utf8(o.stdout).unwrap();
    assert!(s.contains("auto picks:"), "{s}");
    assert!(s.contains("cpu: ") && s.contains("threads, "), "{s}");
}

/// Without a window system (no WAYLAND_DISPLAY, no XDG_RUNTIME_DIR, as in a batch job) looking
/// for adapters prints nothing about it: libwayland's `XDG_RUNTIME_DIR is invalid` lines, which
/// lavapipe's Vulkan instance set off, are kept quiet (`engine::gpu::quiet_window_system`).
#[test]
fn no_window_system_gives_no_wayland_errors() {
    let d = tempfile::tempdir().unwrap();
    let o = Command::new(common::bin())
        .args(["info"])
        .current_dir(d.path())
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
}

/// A small `basins refine` (a 9 × 9 grid at Ω = 1.7, coarse spacing 4).
const REFINE: &[&str] = &[
    "basins",
    "refine",
    "--model",
    "forced",
    "--omega",
    "1.7",
    "--x0=-8:8:9",
    "--v0=-16:16:9",
    "--t-end",
    "100",
    "--t-measure",
    "30",
    "--coarse",
    "4",
    "-o",
    "r.bin",
];

/// A sweep flag that a subcommand running sweeps of its own does not take is refused (exit 2,
/// one sentence naming it and the subcommand, no file), whether given on the command line or in
/// a --config file, and hidden from that subcommand's --help; before, several were accepted and
/// silently ignored (`basins refine --checkpoint`, `analyze decay --sections`, `analyze shock
/// --meta`, …).
#[test]
fn sweep_flags_a_subcommand_does_not_take_are_refused_and_hidden() {
    let cases: [(&[&str], &[&str]); 6] = [
        (
            REFINE,
            &[
                "--checkpoint",
                "--lyapunov",
                "--meta",
                "--format",
                "--sections-out",
            ],
        ),
        (
            &[
                "basins",
                "continue",
                "--param",
                "omega",
                "--model",
                "forced",
                "--omega",
                "1.5,1.7",
                "--x0=-8,8",
                "--v0=-16,16",
                "--sample",
                "sobol:16",
                "--t-end",
                "100",
                "--t-measure",
                "30",
                "-o",
                "c.csv",
            ],
            &["--checkpoint", "--meta", "--ramp-down", "--resume"],
        ),
        (
            &[
                "analyze",
                "shock",
                "--model",
                "forced",
                "--omega",
                "1.7",
                "--x0=-8:8:2",
                "--v0=-16:16:2",
                "--t-end",
                "100",
                "--t-measure",
                "30",
                "-o",
                "s.csv",
            ],
            &["--meta", "--lyapunov", "--checkpoint"],
        ),
        (
            &[
                "analyze",
                "edge",
                "--model",
                "forced",
                "--omega",
                "1.7",
                "--x0=-8:8:2",
                "--v0=-16:16:2",
                "--t-end",
                "100",
                "--t-measure",
                "30",
                "-o",
                "e.csv",
            ],
            &["--ramp-down", "--sections", "--format"],
        ),
        (
            &[
                "analyze",
                "decay",
                "--phi0",
                "0.5pi",
                "--t-decay",
                "100",
                "--t-end",
                "100",
                "--t-measure",
                "30",
                "-o",
                "d.csv",
            ],
            &[
                "--sections",
                "--lyapunov",
                "--format",
                "--checkpoint",
                "--shard",
            ],
        ),
        (
            &[
                "diagram",
                "--model",
                "forced",
                "--omega",
                "1:2:4",
                "--param",
                "omega",
                "--t-end",
                "60",
                "--t-measure",
                "30",
                "-o",
                "d.png",
            ],
            &["--checkpoint", "--format", "--resume"],
        ),
    ];
    let value = |flag: &str| -> Option<&str> {
        match flag {
            "--lyapunov" | "--ramp-down" => None,
            "--meta" => Some("m.json"),
            "--format" => Some("csv"),
            "--sections" => Some("4"),
            "--sections-out" => Some("s.sections.csv"),
            "--precision" => Some("f32"),
            "--shard" => Some("0/1"),
            _ => Some("ck"),
        }
    };
    for (base, flags) in cases {
        let cmd = base[..2]
            .iter()
            .take_while(|w| !w.starts_with('-'))
            .copied()
            .collect::<Vec<_>>()
            .join(" ");
        for &flag in flags {
            let mut all: Vec<&str> = base.to_vec();
            all.push("--quiet");
            all.push(flag);
            all.extend(value(flag));
            let d = tempfile::tempdir().unwrap();
            if flag == "--resume" {
                std::fs::write(d.path().join("ck"), b"x").unwrap();
            }
            let o = run(d.path(), &all);
            let err = String::from_utf8_lossy(&o.stderr).to_string();
            assert_eq!(o.status.code(), Some(2), "{all:?}: {err}");
            assert!(
                err.contains(flag) && err.contains(&format!("not taken by {cmd}")),
                "{all:?}: {err}"
            );
            assert_eq!(err.trim().lines().count(), 1, "{all:?}: {err}");
            let left: Vec<String> = files(d.path()).into_iter().filter(|f| f != "ck").collect();
            assert!(left.is_empty(), "{all:?} left {left:?}");
        }
        // Hidden from the subcommand's help, which still lists the flags it takes.
        let mut help: Vec<&str> = base[..2]
            .iter()
            .take_while(|w| !w.starts_with('-'))
            .copied()
            .collect();
        help.push("--help");
        let d = tempfile::tempdir().unwrap();
        let text = String::from_utf8(run(d.path(), &help).stdout).unwrap();
        assert!(text.contains("--t-end"), "{help:?}: {text}");
        // A flag's own help line starts with it (after "-o, " for a short one), followed by a
        // space, its value's name or the line's end.
        let listed = |flag: &str| {
            text.lines().any(|l| {
                let l = l.trim_start();
                let l = l
                    .split_once(", ")
                    .filter(|(s, _)| s.len() == 2)
                    .map_or(l, |(_, r)| r);
                l.strip_prefix(flag)
                    .is_some_and(|rest| rest.is_empty() || rest.starts_with([' ', '<']))
            })
        };
        assert!(listed("--t-end") && listed("--quiet"), "{help:?}: {text}");
        for &flag in flags {
            assert!(!listed(flag), "{help:?} lists {flag}: {text}");
        }
    }
    // From a --config file too, which the message names.
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("c.toml"), "lyapunov = true\n").unwrap();
    let o = run(d.path(), &[REFINE, &["--config", "c.toml"]].concat());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--lyapunov") && err.contains("c.toml"),
        "{err}"
    );
    assert!(!d.path().join("r.bin").exists());
}

/// `analyze` tables named .parquet are Parquet files (their columns typed), read back by the
/// same reader with the CSV's values; before, they were CSV text under a .parquet name.
#[test]
fn analyze_tables_named_parquet_are_parquet() {
    let d = tempfile::tempdir().unwrap();
    for name in ["b.csv", "b.parquet"] {
        let o = run(
            d.path(),
            &["analyze", "backbone", "--omega", "1.2:3:20", "-o", name],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let pq = d.path().join("b.parquet");
    assert_eq!(&std::fs::read(&pq).unwrap()[..4], b"PAR1");
    let read = |p: &Path| -> Vec<Vec<f64>> {
        let mut r = TableReader::open(p).unwrap();
        r.records()
            .map(|rec| rec.unwrap().iter().map(|c| c.parse().unwrap()).collect())
            .collect()
    };
    let (a, b) = (read(&d.path().join("b.csv")), read(&pq));
    assert_eq!(a.len(), 20);
    assert_eq!(a, b);
    // And `--fit` reads it.
    let o = run(d.path(), &["analyze", "backbone", "--fit", "b.parquet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // A sweep's labelled rows as Parquet: the CSV's values, the inputs DOUBLE, the labels INT64.
    let o = run(
        d.path(),
        &[
            "sweep",
            "--model",
            "forced",
            "--omega",
            "1.7",
            "--x0=-8:8:4",
            "--v0=-16:16:4",
            "--t-end",
            "300",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "g.csv",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for labels in ["l.csv", "l.parquet"] {
        let o = run(
            d.path(),
            &[
                "analyze",
                "attractors",
                "g.csv",
                "--labels",
                labels,
                "--quiet",
                "-o",
                "a.csv",
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let cells = |p: &Path| -> Vec<Vec<String>> {
        let mut r = TableReader::open(p).unwrap();
        r.records()
            .map(|rec| rec.unwrap().iter().map(str::to_string).collect())
            .collect()
    };
    let (lc, lp) = (
        cells(&d.path().join("l.csv")),
        cells(&d.path().join("l.parquet")),
    );
    assert_eq!(lc.len(), 16);
    for (a, b) in lc.iter().zip(&lp) {
        for (x, y) in a.iter().zip(b) {
            match (x.parse::<f64>(), y.parse::<f64>()) {
                (Ok(u), Ok(v)) => assert_eq!(u.to_bits(), v.to_bits(), "{x} {y}"),
                _ => assert_eq!(x, y),
            }
        }
    }
    let meta = parquet_schema(&d.path().join("l.parquet"));
    assert!(
        meta.contains("DOUBLE x0") && meta.contains("INT64 attractor"),
        "{meta}"
    );
}

/// A Parquet file's schema as text (`OPTIONAL DOUBLE x0;` …).
fn parquet_schema(p: &Path) -> String {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let r = SerializedFileReader::new(std::fs::File::open(p).unwrap()).unwrap();
    let mut out = Vec::new();
    parquet::schema::printer::print_schema(
        &mut out,
        r.metadata().file_metadata().schema_descr().root_schema(),
    );
    String::from_utf8(out).unwrap()
}

/// `basins refine` writes label bytes: an -o named as a table or an image, and a --plot that
/// is not a PNG, are refused before anything runs.
#[test]
fn refine_refuses_table_and_image_names_for_its_labels() {
    for name in ["r.csv", "r.parquet", "r.png"] {
        let mut all = REFINE[..REFINE.len() - 1].to_vec();
        all.push(name);
        rejected(&all, "--output", true);
    }
    let mut all = REFINE.to_vec();
    all.extend(["--plot", "map.jpg"]);
    rejected(&all, "--plot", true);
    // analyze shock runs f64: --precision f64 is taken (hidden), f32 refused.
    let shock = [
        "analyze",
        "shock",
        "--model",
        "forced",
        "--omega",
        "1.7",
        "--x0=-8:8:2",
        "--v0=-16:16:2",
        "--precision",
        "f32",
        "-o",
        "s.csv",
    ];
    rejected(&shock, "--precision", true);
}

proptest! {
    #[test]
    fn ranges_are_inclusive_evenly_spaced(start in -100.0f64..100.0, len in 0.0f64..50.0, count in 1usize..200) {
        let stop = start + len;
        let s = if count == 1 { format!("{start}:{start}:1") } else { format!("{start}:{stop}:{count}") };
        let v = parse_range("--x", &s).unwrap();
        prop_assert_eq!(v.len(), count);
        prop_assert_eq!(v[0], start);
        if count > 1 {
            prop_assert_eq!(v[count - 1], stop);
            let h = (stop - start) / (count - 1) as f64;
            for w in v.windows(2) {
                prop_assert!(w[1] >= w[0]);
                prop_assert!(((w[1] - w[0]) - h).abs() <= 1e-9 * (1.0 + h.abs() + start.abs()));
            }
            // Downward, stop:start:count is the same values in reverse, bit for bit.
            let mut down = parse_range("--x", &format!("{stop}:{start}:{count}")).unwrap();
            down.reverse();
            prop_assert_eq!(down, v);
        }
    }

    #[test]
    fn comma_lists_round_trip(vals in proptest::collection::vec(-1e6f64..1e6, 1..20)) {
        let s = vals.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(",");
        prop_assert_eq!(parse_range("--x", &s).unwrap(), vals);
    }

    #[test]
    fn pi_suffix_multiplies(m in -10.0f64..10.0) {
        let v = parse_range("--x", &format!("{m}pi")).unwrap();
        prop_assert!((v[0] - m * std::f64::consts::PI).abs() <= 1e-12 * (1.0 + m.abs()));
    }

    #[test]
    fn garbage_is_rejected_naming_the_flag(s in "[a-oq-z#@ ]{1,8}") {
        let e = parse_range("--phi0", &s).unwrap_err().to_string();
        prop_assert!(e.contains("--phi0"));
    }
}

#[test]
fn pi_forms() {
    assert_eq!(
        parse_range("--x", "pi").unwrap(),
        vec![std::f64::consts::PI]
    );
    assert_eq!(
        parse_range("--x", "-pi").unwrap(),
        vec![-std::f64::consts::PI]
    );
    let v = parse_range("--x", "0.01pi:0.99pi:99").unwrap();
    assert_eq!(v.len(), 99);
    assert!((v[49] - 0.5 * std::f64::consts::PI).abs() < 1e-15);
}

/// `analyze periodic` with no orbit found says so and what to do (here Q⁻¹ = 0.001 at φ0 = 0.99π,
/// where harmonic balance's seed converges to nothing).
#[test]
fn periodic_without_an_orbit_says_why() {
    let d = tempfile::tempdir().unwrap();
    let o = run(
        d.path(),
        &[
            "analyze", "periodic", "--f0", "1", "--q-inv", "0.001", "--phi0", "0.99pi", "-o",
            "p.csv",
        ],
    );
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no exact orbit found: Newton converged from none of harmonic balance's seeds; seed it from simulations with --seeds FILE"),
        "{err}"
    );
    let rows = std::fs::read_to_string(d.path().join("p.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1, "{rows}");
}

/// A trajectory whose frequency leaves the phase fit's band [0.05, 20] is named on stderr (its
/// Ω̂ is clamped there), and only then.
#[test]
fn a_run_outside_the_estimator_band_says_so() {
    let d = tempfile::tempdir().unwrap();
    let sweep = |f0: &str, out: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_duffsweep"))
            .args([
                "sweep",
                "--backend",
                "cpu",
                "--phi0",
                "0.5pi",
                "--beta",
                "10",
            ])
            .args(["--f0", f0, "--t-end", "2000", "-o", out])
            .current_dir(d.path())
            .env("XDG_RUNTIME_DIR", d.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let rows = std::fs::read_to_string(d.path().join(out)).unwrap();
        let row: Vec<String> = rows
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(String::from)
            .collect();
        (
            String::from_utf8_lossy(&o.stderr).into_owned(),
            row[14].parse::<f64>().unwrap(),
        )
    };
    let (err, freq) = sweep("1000", "far.csv");
    assert!(freq > 20.0, "{freq}");
    assert!(
        err.contains("1 trajectory ran faster than the phase fit's band [0.05, 20]"),
        "{err}"
    );
    let (err, freq) = sweep("1", "near.csv");
    assert!(freq < 20.0, "{freq}");
    assert!(!err.contains("band"), "{err}");
}

/// `DUFFSWEEP_CPU_SIMD` names a level or is refused (exit 2, one sentence, no file); any
/// level it names gives the same bytes.
#[test]
fn the_cpu_simd_override_is_checked() {
    let d = tempfile::tempdir().unwrap();
    let sweep = |simd: &str, out: &str| {
        Command::new(env!("CARGO_BIN_EXE_duffsweep"))
            .args([
                "sweep",
                "--backend",
                "cpu",
                "--phi0",
                "0.3pi",
                "--t-end",
                "100",
            ])
            .args(["--t-measure", "30", "--quiet", "-o", out])
            .current_dir(d.path())
            .env("DUFFSWEEP_CPU_SIMD", simd)
            .output()
            .unwrap()
    };
    let o = sweep("bogus", "bad.csv");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("'bogus' for DUFFSWEEP_CPU_SIMD") && err.trim().lines().count() == 1,
        "{err}"
    );
    assert!(files(d.path()).is_empty());
    for (simd, out) in [("", "best.csv"), ("AVX2", "avx2.csv"), ("base", "base.csv")] {
        assert!(sweep(simd, out).status.success(), "{simd}");
    }
    let read = |f: &str| std::fs::read(d.path().join(f)).unwrap();
    assert_eq!(read("best.csv"), read("avx2.csv"));
    assert_eq!(read("base.csv"), read("avx2.csv"));
}

#[test]
fn no_adapter_gpu_is_a_clear_error_and_auto_falls_back_to_cpu() {
    // WGPU_BACKEND=metal leaves no adapter on Linux.
    let d = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_duffsweep"))
        .args(["sweep", "--backend", "gpu", "--phi0", "1", "-o", "out.csv"])
        .current_dir(d.path())
        .env("XDG_RUNTIME_DIR", d.path())
        .env("WGPU_BACKEND", "metal")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--backend gpu") && err.contains("no wgpu adapter"),
        "{err}"
    );
    assert!(files(d.path()).is_empty());
    let o = Command::new(env!("CARGO_BIN_EXE_duffsweep"))
        .args([
            "sweep",
            "--phi0",
            "1",
            "--t-end",
            "100",
            "--t-measure",
            "30",
            "-o",
            "out.csv",
        ])
        .current_dir(d.path())
        .env("XDG_RUNTIME_DIR", d.path())
        .env("WGPU_BACKEND", "metal")
        .output()
        .unwrap();
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("on cpu") && err.contains("auto"), "{err}");
}

#[test]
fn a_closed_pipe_is_not_an_error() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let d = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_duffsweep"))
        .args([
            "sweep",
            "--backend",
            "cpu",
            "--quiet",
            "--phi0",
            "0.1:3:2000",
            "--t-end",
            "60",
            "--t-measure",
            "30",
        ])
        .current_dir(d.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("phi0,"));
    // stdout is dropped here: the rest of the output meets a closed pipe.
    let o = child.wait_with_output().unwrap();
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `duffsweep analyze …`: exit code 2, one line naming the flag, no file.
fn bad_analyze(args: &[&str], flag: &str) {
    let mut all = vec!["analyze"];
    all.extend(args);
    all.extend(["-o", "out.csv"]);
    rejected(&all, flag, true);
}

#[test]
fn analyze_bad_input_is_one_sentence_exit_2_and_no_file() {
    bad_analyze(&["hb", "--q-inv", "0"], "--q-inv");
    bad_analyze(&["hb", "--q-inv", "-0.1"], "--q-inv");
    bad_analyze(&["hb", "--f0", "nan"], "--f0");
    bad_analyze(&["hb", "--phi0", ""], "--phi0");
    bad_analyze(&["hb", "--phi0", "1:0:3"], "--phi0");
    bad_analyze(&["hb", "--phi0", "0:1:3"], "--phi0");
    bad_analyze(&["hb", "--phi0", "pi"], "--phi0");
    bad_analyze(&["hb", "--f0", "1,2"], "--f0");
    bad_analyze(&["hb", "--omega2", "1.2"], "--omega2");
    bad_analyze(&["hb", "--model", "forced", "--phi0", "1"], "--phi0");
    bad_analyze(&["hb", "--model", "forced", "--omega", "0"], "--omega");
    bad_analyze(&["hb", "--model", "coupled", "--q2-inv", "0"], "--q2-inv");
    bad_analyze(&["hb", "--stability", "maybe"], "--stability");
    bad_analyze(
        &["hb", "--model", "forced", "--stability", "loop"],
        "--stability",
    );
    bad_analyze(&["periodic", "--stability", "folds"], "--stability");
    bad_analyze(&["hb", "--stability", "folds", "--dt", "0.01"], "--dt");
    bad_analyze(&["hb", "--model", "forced", "--dt", "0.01"], "--dt");
    bad_analyze(&["hb", "--dt", "0.5"], "--dt");
    bad_analyze(
        &["periodic", "--steps-per-period", "10"],
        "--steps-per-period",
    );
    bad_analyze(&["periodic", "--q-inv", "inf"], "--q-inv");
    bad_analyze(&["multiple-scales", "--a-init", "1"], "--freq-init");
    bad_analyze(
        &["multiple-scales", "--a-init", "-1", "--freq-init", "1"],
        "--a-init",
    );
    bad_analyze(
        &[
            "multiple-scales",
            "--a-init",
            "1",
            "--freq-init",
            "1",
            "--tau-end",
            "0.5",
        ],
        "--tau-end",
    );
    bad_analyze(&["backbone", "--omega", "0.5:2:4"], "--omega");
    bad_analyze(&["backbone", "--fit", "missing.csv"], "--fit");
    bad_analyze(
        &[
            "gap",
            "--omega2",
            "63.7",
            "--sin-phi0-uncoupled",
            "1.5",
            "--gap-width",
            "0.8",
        ],
        "--sin-phi0-uncoupled",
    );
    bad_analyze(
        &["gap", "--sin-phi0-uncoupled", "0.16", "--gap-width", "0.8"],
        "--omega2",
    );
    bad_analyze(
        &["gap", "--omega2", "63.7", "--sin-phi0-uncoupled", "0.16"],
        "--nu",
    );
}

fn analyze_csv(args: &[&str]) -> (Vec<String>, Vec<csv::StringRecord>) {
    let d = tempfile::tempdir().unwrap();
    let mut all = vec!["analyze"];
    all.extend(args);
    all.extend(["-o", "out.csv"]);
    let o = run(d.path(), &all);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(files(d.path()), vec!["out.csv"]);
    let mut r = csv::Reader::from_path(d.path().join("out.csv")).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    // Every point is finite: numbers are written empty only when not finite, and only the
    // linear mode's columns (models without it) and the loop's (forced hb: no loop) may be empty.
    for row in &rows {
        for (c, v) in h.iter().zip(row.iter()) {
            if v.is_empty() {
                assert!(
                    [
                        "amplitude2",
                        "psi2",
                        "x2_0",
                        "v2_0",
                        "loop_multiplier_max",
                        "loop_decay_rate"
                    ]
                    .contains(&c.as_str()),
                    "{args:?}: empty {c}"
                );
            } else if let Ok(x) = v.parse::<f64>() {
                assert!(x.is_finite(), "{args:?}: {c} = {v}");
            }
        }
    }
    (h, rows)
}

#[test]
fn analyze_commands_write_their_documented_columns() {
    let (h, rows) = analyze_csv(&["hb", "--phi0", "0.1pi:0.9pi:9"]);
    assert_eq!(
        h,
        [
            "phi0",
            "branch",
            "frequency",
            "amplitude",
            "amplitude2",
            "psi2",
            "stable",
            "loop_multiplier_max",
            "loop_decay_rate",
            "stable_folds",
            "residual",
            "fold"
        ]
    );
    assert!(rows.len() > 9);
    // Fig. 2 at 0.1π–0.9π: every point's exact orbit is judged by the loop, and stable there.
    for r in &rows {
        let mu: f64 = r[7].parse().expect("loop_multiplier_max");
        assert!(mu < 1.0 && &r[6] == "true" && &r[9] == "true", "{r:?}");
    }
    let (_, folds) = analyze_csv(&["hb", "--phi0", "0.1pi:0.9pi:9", "--stability", "folds"]);
    assert_eq!(folds.len(), rows.len());
    assert!(folds.iter().all(|r| r[7].is_empty() && r[6] == r[9]));
    let (h, rows) = analyze_csv(&["hb", "--model", "forced", "--omega", "1:2:11"]);
    assert_eq!(h[0], "omega_drive");
    assert!(
        rows.iter().any(|r| &r[6] == "false"),
        "the middle branch is unstable"
    );
    let (h, rows) = analyze_csv(&["periodic", "--phi0", "0.5pi", "--steps-per-period", "1024"]);
    assert_eq!(
        h,
        [
            "phi0",
            "branch",
            "frequency",
            "amplitude",
            "amplitude2",
            "psi2",
            "peak",
            "stable",
            "loop_multiplier_max",
            "loop_decay_rate",
            "stable_folds",
            "residual",
            "fold",
            "floquet_max",
            "x0",
            "v0",
            "x2_0",
            "v2_0"
        ]
    );
    assert_eq!(rows.len(), 1);
    let col = |name: &str| h.iter().position(|c| c.as_str() == name).unwrap();
    assert!(rows[0][col("residual")].parse::<f64>().unwrap() < 1e-9);
    let mu: f64 = rows[0][col("loop_multiplier_max")].parse().unwrap();
    assert!(
        mu > 0.5 && mu < 1.0,
        "Fig. 2 at φ0 = π/2 is stable under the loop: |μ| = {mu}"
    );
    assert_eq!(&rows[0][col("stable")], "true");
    let (h, rows) = analyze_csv(&["multiple-scales", "--phi0", "0.8333333333333334pi"]);
    assert_eq!(h, ["phi0", "frequency", "amplitude"]);
    assert!((rows[0][1].parse::<f64>().unwrap() - (2.25 + 3f64.sqrt() / 20.0)).abs() < 1e-10);
    let (h, rows) = analyze_csv(&[
        "multiple-scales",
        "--a-init",
        "1,8",
        "--freq-init",
        "1,3",
        "--points",
        "50",
    ]);
    assert_eq!(h, ["tau", "frequency", "amplitude", "trajectory"]);
    assert_eq!(rows.len(), 200);
    let (h, rows) = analyze_csv(&[
        "gap",
        "--omega2",
        "63.7",
        "--gap-width",
        "0.8",
        "--sin-phi0-uncoupled",
        "0.16",
        "--omega2-err",
        "0.2",
        "--sin-phi0-err",
        "0.01",
    ]);
    assert_eq!(h, ["nu", "nu_err"]);
    assert!((rows[0][0].parse::<f64>().unwrap() - 10.8).abs() < 0.05);
    let (h, _) = analyze_csv(&[
        "gap",
        "--omega2",
        "63.7",
        "--nu",
        "10.8",
        "--sin-phi0-uncoupled",
        "0.16",
    ]);
    assert_eq!(h, ["frequency", "sin_phi0", "in_gap"]);
    let (h, rows) = analyze_csv(&["backbone", "--omega", "1:2:11"]);
    assert_eq!(h, ["frequency", "amplitude", "sin_phi0"]);
    assert_eq!(rows.len(), 11);
    // backbone --fit on a file written by the backbone command itself.
    let d = tempfile::tempdir().unwrap();
    let o = run(
        d.path(),
        &[
            "analyze",
            "backbone",
            "--omega",
            "1.1:3:20",
            "--beta-tilde",
            "0.2",
            "-o",
            "bb.csv",
        ],
    );
    assert!(o.status.success());
    let o = run(
        d.path(),
        &["analyze", "backbone", "--fit", "bb.csv", "-o", "fit.csv"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut r = csv::Reader::from_path(d.path().join("fit.csv")).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(&h[..4], ["a1", "a1_err", "omega1", "omega1_err"]);
    let row = r.records().next().unwrap().unwrap();
    // A = √((Ω² − 1)/β̃) is a1 √((Ω/ω1)² − 1) with a1 = 1/√β̃, ω1 = 1.
    assert!((row[0].parse::<f64>().unwrap() - 1.0 / 0.2f64.sqrt()).abs() < 1e-8);
    assert!((row[2].parse::<f64>().unwrap() - 1.0).abs() < 1e-9);
}

#[test]
fn config_file_gives_the_flags_and_the_command_line_overrides_it() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    std::fs::write(
        p.join("run.toml"),
        "# a study\nmodel = \"self-sustained\"\nphi0 = \"0.2pi:0.8pi:4\"\nx0 = [0, 5]\n\
         beta_tilde = 0.1\nt-end = 300\nt-measure = 60\nbackend = \"cpu\"\nquiet = true\n\
         output = \"a.csv\"\n",
    )
    .unwrap();
    let o = run(p, &["sweep", "--config", "run.toml"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        o.stderr.is_empty(),
        "quiet = true: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let flags = [
        "sweep",
        "--phi0",
        "0.2pi:0.8pi:4",
        "--x0",
        "0,5",
        "--beta-tilde",
        "0.1",
        "--t-end",
        "300",
        "--t-measure",
        "60",
        "--backend",
        "cpu",
        "--quiet",
        "-o",
        "b.csv",
    ];
    assert!(run(p, &flags).status.success());
    let a = std::fs::read(p.join("a.csv")).unwrap();
    assert_eq!(a, std::fs::read(p.join("b.csv")).unwrap());
    assert_eq!(a.iter().filter(|&&c| c == b'\n').count(), 9);
    let meta = std::fs::read_to_string(p.join("a.csv.json")).unwrap();
    assert!(meta.contains("\"config_file\": \"run.toml\""), "{meta}");
    // The command line wins: another output, another x0, another t-end.
    let o = run(
        p,
        &[
            "sweep", "--config", "run.toml", "-o", "c.csv", "--x0", "1", "--t-end", "200",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = std::fs::read_to_string(p.join("c.csv")).unwrap();
    assert_eq!(c.lines().count(), 5);
    assert!(
        c.lines().skip(1).all(|l| l.split(',').nth(10) == Some("1")),
        "{c}"
    );
    let meta = std::fs::read_to_string(p.join("c.csv.json")).unwrap();
    assert!(meta.contains("\"t_end\": 200.0"), "{meta}");
}

#[test]
fn bad_config_files_are_one_sentence_exit_2_and_no_file() {
    let cases: [(&str, &str); 9] = [
        ("foo = 1\n", "key 'foo': unknown"),
        ("phi0 = true\n", "key 'phi0': must be a number"),
        ("model = \"x\"\n", "key 'model': must be one of"),
        ("x0 = [[1]]\n", "key 'x0': an array"),
        ("q_inv = 0.1\nq-inv = 0.2\n", "given twice"),
        ("x = [\n", "is not valid TOML"),
        ("quiet = 1\n", "key 'quiet': must be true or false"),
        ("dt = 0\n", "for --dt"),
        ("omega = 1\n", "does not use --omega"),
    ];
    for (text, needle) in cases {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("bad.toml"), text).unwrap();
        let o = run(
            d.path(),
            &["sweep", "--config", "bad.toml", "-o", "out.csv"],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(needle), "{text}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert_eq!(files(d.path()), vec!["bad.toml".to_string()], "{text}");
    }
    let d = tempfile::tempdir().unwrap();
    let o = run(d.path(), &["sweep", "--config", "missing.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot be read"));
}

#[test]
fn points_rows_times_the_ranges_and_exact_orbit_starts_stay_on_their_orbits() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let o = run(
        p,
        &[
            "analyze", "periodic", "--model", "forced", "--omega", "1.7", "--quiet", "-o",
            "orb.csv",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Keep the orbits at exactly Ω = 1.7 (continuation adds points around it).
    let text = std::fs::read_to_string(p.join("orb.csv")).unwrap();
    let mut lines = text.lines();
    let mut keep = vec![lines.next().unwrap().to_string()];
    keep.extend(
        lines
            .filter(|l| l.starts_with("1.700000000000e0,"))
            .map(String::from),
    );
    assert_eq!(keep.len(), 4, "three orbits at Ω = 1.7: {text}");
    std::fs::write(p.join("orb17.csv"), keep.join("\n") + "\n").unwrap();
    let o = run(
        p,
        &[
            "sweep",
            "--model",
            "forced",
            "--points",
            "orb17.csv",
            "--f0",
            "1,1.0000001",
            "--t-end",
            "200",
            "--t-measure",
            "60",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "p.csv",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut r = csv::Reader::from_path(p.join("p.csv")).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    // Rows: the file's rows slowest, then --f0.
    assert_eq!(rows.len(), 6);
    let mut orbits = csv::Reader::from_path(p.join("orb17.csv")).unwrap();
    let oh: Vec<String> = orbits.headers().unwrap().iter().map(String::from).collect();
    let ocol = |n: &str| oh.iter().position(|c| c == n).unwrap();
    for (k, orbit) in orbits.records().map(|x| x.unwrap()).enumerate() {
        let x0: f64 = orbit[ocol("x0")].parse().unwrap();
        let amp: f64 = orbit[ocol("amplitude")].parse().unwrap();
        for (j, f0) in ["1", "1.0000001"].iter().enumerate() {
            let row = &rows[2 * k + j];
            assert_eq!(&row[col("f0")], *f0);
            assert_eq!(&row[col("omega_drive")], "1.7");
            assert_eq!(row[col("x0")].parse::<f64>().unwrap(), x0);
            // Started on a stable orbit, the run stays on it (f32; the unstable one may leave).
            if &orbit[ocol("stable")] == "true" {
                assert_eq!(&row[col("status")], "ok");
                let a: f64 = row[col("amplitude")].parse().unwrap();
                assert!(
                    (a - amp).abs() < 2e-5 * amp,
                    "row {k}: A {a} vs exact {amp}"
                );
            }
        }
    }
    let meta = std::fs::read_to_string(p.join("p.csv.json")).unwrap();
    assert!(meta.contains("\"n_rows\": 3"), "{meta}");
}

#[test]
fn bad_points_files_are_one_sentence_exit_2_and_no_file() {
    let cases: [(&str, &[&str], &str); 8] = [
        ("x0,v0\n1,0\n", &["--x0", "2"], "so does --x0"),
        ("omega_drive,x0\n1,0\n", &[], "does not use"),
        ("x0,v0\n1,0\n2,\n", &[], "row 2 has no value in column v0"),
        ("x0\nabc\n", &[], "is not a number"),
        ("a,b\n1,2\n", &[], "has none of the input columns"),
        ("x0\n", &[], "has no rows"),
        (
            "x0\n1\n",
            &["--ramp", "phi0"],
            "cannot be combined with --points",
        ),
        ("q_inv\n-1\n", &[], "column q_inv"),
    ];
    for (text, extra, needle) in cases {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("pts.csv"), text).unwrap();
        let mut args = vec!["sweep", "--points", "pts.csv", "-o", "out.csv"];
        args.extend_from_slice(extra);
        let o = run(d.path(), &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(needle), "{text}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert_eq!(files(d.path()), vec!["pts.csv".to_string()], "{text}");
    }
}

#[test]
fn analyze_decay_writes_its_columns_and_rejects_what_it_does_not_use() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let o = run(
        p,
        &[
            "analyze",
            "decay",
            "--phi0",
            "0.5pi",
            "--t-end",
            "1000",
            "--t-decay",
            "1000",
            "-o",
            "d.csv",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(p.join("d.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &head[14..],
        [
            "frequency",
            "amplitude",
            "decay_rate",
            "blocks",
            "d_first",
            "d_last"
        ]
    );
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert!(row[16].parse::<f64>().unwrap() < 0.0, "{text}");
    for (args, flag) in [
        (vec!["--backend", "gpu"], "--backend"),
        (vec!["--precision", "f32"], "--precision"),
        (vec!["--eps", "0"], "--eps"),
        (vec!["--t-decay", "-1"], "--t-decay"),
        (vec!["--ramp", "phi0"], "--ramp"),
    ] {
        let mut all = vec!["analyze", "decay", "-o", "bad.csv"];
        all.extend_from_slice(&args);
        let o = run(p, &all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{all:?}: {err}");
        assert!(
            err.contains(flag) && err.trim().lines().count() == 1,
            "{err}"
        );
        assert!(!p.join("bad.csv").exists());
    }
}
