//! `sweep --shard I/N` and `duffsweep merge` through the binary: N shards merged equal the whole
//! sweep byte for byte (CPU, and with --shard-from-env under Slurm's variables); a missing shard is
//! named with a command that reruns it (and running that command completes the set); a duplicate
//! shard, a shard of another sweep or of another build and a shard CSV that does not match its
//! sidecar are refused (exit 2, no output); the shards' sections files merge into the whole
//! sweep's.

use std::path::Path;
use std::process::Command;

fn duffsweep(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_duffsweep"))
        .args(args)
        .current_dir(dir)
        // Not the variables of a scheduler these tests might run under.
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT")
        .env_remove("SLURM_ARRAY_TASK_MIN")
        .env_remove("HQ_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .envs(env.iter().copied())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

const SWEEP: &[&str] = &[
    "sweep",
    "--quiet",
    "--backend",
    "cpu",
    "--model",
    "forced",
    "--omega",
    "1:2:11",
    "--x0",
    "0,3,6",
    "--t-end",
    "300",
];

/// Runs a printed command line in bash, with this build's duffsweep first on PATH.
fn run_shell(dir: &Path, cmd: &str) {
    let bin = Path::new(env!("CARGO_BIN_EXE_duffsweep"))
        .parent()
        .unwrap()
        .display()
        .to_string();
    let path = format!("{bin}:{}", std::env::var("PATH").unwrap_or_default());
    let st = Command::new("bash")
        .args(["-c", cmd])
        .current_dir(dir)
        .env("PATH", path)
        .status()
        .unwrap();
    assert!(st.success(), "{cmd}");
}

fn with<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    SWEEP.iter().copied().chain(extra.iter().copied()).collect()
}

#[test]
fn shards_merge_into_the_whole_sweep_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert_eq!(duffsweep(d, &with(&["-o", "whole.csv"]), &[]).0, 0);
    // 33 rows in 4 shards (8, 8, 8, 9 rows), and 5 shards from Slurm's variables (an array 1-5).
    for i in 0..4 {
        let s = format!("{i}/4");
        let o = format!("part-{i}.csv");
        let (c, e) = duffsweep(d, &with(&["--shard", &s, "-o", &o]), &[]);
        assert_eq!(c, 0, "{e}");
    }
    let (c, e) = duffsweep(
        d,
        &[
            "merge",
            "part-0.csv",
            "part-1.csv",
            "part-2.csv",
            "part-3.csv",
            "-o",
            "merged.csv",
        ],
        &[],
    );
    assert_eq!(c, 0, "{e}");
    // One line says what was merged; --quiet, nothing.
    assert_eq!(
        e.trim_end(),
        "duffsweep merge: 4 shards, 33 rows to merged.csv",
        "{e}"
    );
    assert_eq!(
        std::fs::read(d.join("merged.csv")).unwrap(),
        std::fs::read(d.join("whole.csv")).unwrap()
    );
    let (c, e) = duffsweep(d, &["merge", ".", "--quiet", "-o", "quiet.csv"], &[]);
    assert_eq!((c, e.as_str()), (0, ""));
    std::fs::create_dir(d.join("slurm")).unwrap();
    for id in 1..=5 {
        let o = format!("slurm/task-{id}.csv");
        let ids = id.to_string();
        let env = [
            ("SLURM_ARRAY_TASK_ID", ids.as_str()),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "5"),
        ];
        let (c, e) = duffsweep(d, &with(&["--shard-from-env", "-o", &o]), &env);
        assert_eq!(c, 0, "{e}");
    }
    let (c, e) = duffsweep(d, &["merge", "slurm", "-o", "merged5.csv"], &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(
        std::fs::read(d.join("merged5.csv")).unwrap(),
        std::fs::read(d.join("whole.csv")).unwrap()
    );
    // A shard's rows keep their numbers in the whole sweep.
    let p2 = std::fs::read_to_string(d.join("part-2.csv")).unwrap();
    assert!(p2.starts_with("row,phi0,"));
    assert!(p2.lines().nth(1).unwrap().starts_with("16,"), "{p2}");
}

#[test]
fn a_missing_shard_is_named_with_the_command_that_reruns_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for i in [0, 2] {
        let s = format!("{i}/3");
        let o = format!("part-{i}.csv");
        assert_eq!(duffsweep(d, &with(&["--shard", &s, "-o", &o]), &[]).0, 0);
    }
    let (c, e) = duffsweep(d, &["merge", ".", "-o", "merged.csv"], &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("lacks shard(s) 1 of 3"), "{e}");
    assert!(!d.join("merged.csv").exists());
    let cmd = e
        .split("rerun them with: ")
        .nth(1)
        .unwrap()
        .trim()
        .to_string();
    run_shell(d, &cmd);
    let (c, e) = duffsweep(d, &["merge", ".", "-o", "merged.csv"], &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(duffsweep(d, &with(&["-o", "whole.csv"]), &[]).0, 0);
    assert_eq!(
        std::fs::read(d.join("merged.csv")).unwrap(),
        std::fs::read(d.join("whole.csv")).unwrap()
    );
}

#[test]
fn wrong_sets_of_shards_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (s, o) in [("0/2", "a0.csv"), ("1/2", "a1.csv")] {
        assert_eq!(duffsweep(d, &with(&["--shard", s, "-o", o]), &[]).0, 0);
    }
    // The same sweep with another t-end: another rows hash.
    let other: Vec<&str> = with(&["--shard", "1/2", "-o", "b1.csv"])
        .into_iter()
        .map(|w| if w == "300" { "400" } else { w })
        .collect();
    assert_eq!(duffsweep(d, &other, &[]).0, 0);
    std::fs::copy(d.join("a1.csv"), d.join("c1.csv")).unwrap();
    std::fs::copy(d.join("a1.csv.json"), d.join("c1.csv.json")).unwrap();
    for (files, want) in [
        // The message names the setting in which the two differ.
        (
            vec!["a0.csv", "b1.csv"],
            "another sweep than a0.csv (they differ in t_end (300.0, 400.0))",
        ),
        (vec!["a0.csv", "a1.csv", "c1.csv"], "again"),
        (
            vec!["a0.csv", "nope.csv"],
            "nope.csv' for merge: does not exist",
        ),
    ] {
        let mut args = vec!["merge"];
        args.extend(files.iter().copied());
        args.extend(["-o", "m.csv"]);
        let (c, e) = duffsweep(d, &args, &[]);
        assert_eq!(c, 2, "{files:?}: {e}");
        assert!(e.contains(want), "{files:?}: {e}");
        assert!(!d.join("m.csv").exists());
    }
    // Shards written by two builds (one sidecar's build id changed): refused, naming the larger
    // group's build and the command that reruns the others and the missing ones; the sidecar
    // records the build `--version` names. Shards 0, 1, 3 of 4: shard 0 "by another build".
    let version = Command::new(env!("CARGO_BIN_EXE_duffsweep"))
        .arg("--version")
        .output()
        .unwrap();
    let version = String::from_utf8_lossy(&version.stdout).to_string();
    for i in [0, 1, 3] {
        let (s, o) = (format!("{i}/4"), format!("q-{i}.csv"));
        assert_eq!(duffsweep(d, &with(&["--shard", &s, "-o", &o]), &[]).0, 0);
    }
    let side = std::fs::read_to_string(d.join("q-0.csv.json")).unwrap();
    let meta: serde_json::Value = serde_json::from_str(&side).unwrap();
    let build = meta["build"].as_str().unwrap().to_string();
    assert!(
        build.len() == 16 && version.contains(&format!("(build {build})")),
        "{build} {version}"
    );
    let other_build = side.replace(&build, "00000000deadbeef");
    assert_ne!(other_build, side);
    std::fs::write(d.join("q-0.csv.json"), other_build).unwrap();
    let q = ["merge", "q-0.csv", "q-1.csv", "q-3.csv", "-o", "m.csv"];
    let (c, e) = duffsweep(d, &q, &[]);
    assert_eq!(c, 2, "{e}");
    assert!(
        e.contains("shard(s) 0 by build 00000000deadbeef; shard(s) 1, 3 by build")
            && e.contains(&format!("rerun shard(s) 0, 2 with build {build}"))
            && e.contains("for i in 0 2; do duffsweep sweep")
            && e.contains("-o \"q-$i.csv\""),
        "{e}"
    );
    assert!(!d.join("m.csv").exists());
    // Running that command completes the set, and the merge goes through.
    let cmd = e.split(": for i in ").nth(1).unwrap().trim();
    run_shell(d, &format!("for i in {cmd}"));
    let (c, e) = duffsweep(
        d,
        &[
            "merge", "q-0.csv", "q-1.csv", "q-2.csv", "q-3.csv", "-o", "m.csv",
        ],
        &[],
    );
    assert_eq!(c, 0, "{e}");
    std::fs::remove_file(d.join("m.csv")).unwrap();
    // A shard CSV edited after the run no longer matches its sidecar.
    let mut t = std::fs::read_to_string(d.join("a1.csv")).unwrap();
    t.push_str("99,,1,2,0.1,0.1,,,,,0,0,,,1,1,1,1,,0,0,ok\n");
    std::fs::write(d.join("a1.csv"), t).unwrap();
    let (c, e) = duffsweep(d, &["merge", "a0.csv", "a1.csv", "-o", "m.csv"], &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("sidecar"), "{e}");
    for bad in ["4/4", "1/0", "x/2", "1/2/3", "1", "-1/4"] {
        let (c, e) = duffsweep(d, &with(&["--shard", bad, "-o", "z.csv"]), &[]);
        assert_eq!(c, 2, "--shard {bad}: {e}");
        assert!(
            e.contains(&format!("invalid value '{bad}' for --shard")),
            "{e}"
        );
    }
    let (c, e) = duffsweep(
        d,
        &with(&["--shard", "0/2", "--ramp", "omega", "-o", "z.csv"]),
        &[],
    );
    assert_eq!(c, 2, "{e}");
    // --shard-from-env where no scheduler's variables are set, or only an index without a
    // count: one sentence that says what is missing.
    let (c, e) = duffsweep(d, &with(&["--shard-from-env", "-o", "z.csv"]), &[]);
    assert_eq!(c, 2, "{e}");
    assert!(
        e.contains("--shard-from-env found no shard: none of SLURM_ARRAY_TASK_ID")
            && !e.contains("'?"),
        "{e}"
    );
    let (c, e) = duffsweep(
        d,
        &with(&["--shard-from-env", "-o", "z.csv"]),
        &[("HQ_TASK_ID", "1")],
    );
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("give --shard-count N"), "{e}");
    // merge's --format must agree with its -o name, as sweep's.
    let (c, e) = duffsweep(
        d,
        &[
            "merge", "q-0.csv", "q-1.csv", "q-2.csv", "q-3.csv", "--format", "parquet", "-o",
            "z.csv",
        ],
        &[],
    );
    assert_eq!(c, 2, "{e}");
    assert!(
        e.contains("--format") && e.contains("contradicts -o z.csv"),
        "{e}"
    );
    assert!(!d.join("z.csv").exists());
}

/// `--backend auto` and the backend it picked are one sweep (the rows hash takes the backend
/// that ran); where auto picks a GPU, a shard of it and a CPU shard are two sweeps, and the
/// message says so.
#[test]
fn the_rows_hash_takes_the_backend_that_ran() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let auto: Vec<&str> = with(&["--shard", "0/2", "-o", "s0.csv"])
        .into_iter()
        .map(|w| if w == "cpu" { "auto" } else { w })
        .collect();
    assert_eq!(duffsweep(d, &auto, &[]).0, 0);
    assert_eq!(
        duffsweep(d, &with(&["--shard", "1/2", "-o", "s1.csv"]), &[]).0,
        0
    );
    let ran = json(&d.join("s0.csv.json"))["device"]["backend"]
        .as_str()
        .unwrap()
        .to_string();
    let (c, e) = duffsweep(d, &["merge", "s0.csv", "s1.csv", "-o", "m.csv"], &[]);
    if ran == "cpu" {
        assert_eq!(c, 0, "{e}");
        assert_eq!(duffsweep(d, &with(&["-o", "whole.csv"]), &[]).0, 0);
        assert_eq!(
            std::fs::read(d.join("m.csv")).unwrap(),
            std::fs::read(d.join("whole.csv")).unwrap()
        );
    } else {
        assert_eq!(c, 2, "{e}");
        assert!(e.contains("the backend that ran (\"gpu\", \"cpu\")"), "{e}");
    }
}

/// Shards moved to another folder after their run: the command that reruns a missing one
/// writes it beside them, and running it completes the set.
#[test]
fn the_rerun_of_moved_shards_writes_beside_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("moved")).unwrap();
    for i in [0, 2] {
        let (s, o) = (format!("{i}/3"), format!("part-{i}.csv"));
        assert_eq!(duffsweep(d, &with(&["--shard", &s, "-o", &o]), &[]).0, 0);
        for f in [o.clone(), format!("{o}.json")] {
            std::fs::rename(d.join(&f), d.join("moved").join(&f)).unwrap();
        }
    }
    let (c, e) = duffsweep(d, &["merge", "moved", "-o", "merged.csv"], &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("-o \"moved/part-$i.csv\""), "{e}");
    let cmd = e.split("rerun them with: ").nth(1).unwrap().trim();
    run_shell(d, cmd);
    assert!(d.join("moved/part-1.csv").is_file());
    let (c, e) = duffsweep(d, &["merge", "moved", "-o", "merged.csv"], &[]);
    assert_eq!(c, 0, "{e}");
}

/// `sweep --dry-run` checks the flags and the outputs, says what the run would do, and writes
/// nothing; bad flags and bad paths are refused as by the run itself.
#[test]
fn a_dry_run_checks_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = Command::new(env!("CARGO_BIN_EXE_duffsweep"))
        .args(with(&[
            "--dry-run",
            "--shard",
            "1/4",
            "-o",
            "p.csv",
            "--sections",
            "4",
        ]))
        .current_dir(d)
        .output()
        .unwrap();
    // On stderr (stdout is the rows' without -o), --quiet or not.
    let out = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && o.stdout.is_empty(), "{out}");
    // 33 rows, shard 1 of 4: rows 8…15; 30,000 steps.
    assert!(
        out.contains("shard 1/4 of 33 rows: rows 8…15 (8 rows), 30000 steps each")
            && out.contains("rows to p.csv (csv); sidecar p.csv.json; sections to p.sections.csv")
            && out.contains("nothing was integrated or written"),
        "{out}"
    );
    assert_eq!(std::fs::read_dir(d).unwrap().count(), 0, "it wrote a file");
    for (args, flag) in [
        (with(&["--dry-run", "--q-inv", "abc"]), "--q-inv"),
        (
            with(&["--dry-run", "-o", "no/such/folder/p.csv"]),
            "--output",
        ),
        (
            with(&["--dry-run", "--format", "parquet", "-o", "p.csv"]),
            "--format",
        ),
        // The sweep's own check of its outputs against each other.
        (
            with(&[
                "--dry-run",
                "--sections",
                "4",
                "--sections-out",
                "p.csv",
                "-o",
                "p.csv",
            ]),
            "--sections-out",
        ),
    ] {
        let (c, e) = duffsweep(d, &args, &[]);
        assert_eq!(c, 2, "{args:?}: {e}");
        assert!(e.contains(flag), "{args:?}: {e}");
    }
    assert_eq!(std::fs::read_dir(d).unwrap().count(), 0, "it wrote a file");
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_merged_file_gets_the_whole_sweeps_sidecar_in_place_of_a_stale_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert_eq!(duffsweep(d, &with(&["-o", "whole.csv"]), &[]).0, 0);
    for i in 0..4 {
        let (s, o) = (format!("{i}/4"), format!("part-{i}.csv"));
        assert_eq!(duffsweep(d, &with(&["--shard", &s, "-o", &o]), &[]).0, 0);
    }
    // merged.csv and its sidecar from an earlier, other sweep.
    let other = ["sweep", "--quiet", "--backend", "cpu", "-o", "merged.csv"];
    assert_eq!(duffsweep(d, &other, &[]).0, 0);
    let parts = ["part-0.csv", "part-1.csv", "part-2.csv", "part-3.csv"];
    let mut args = vec!["merge"];
    args.extend(parts);
    args.extend(["-o", "merged.csv"]);
    let (c, e) = duffsweep(d, &args, &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(
        std::fs::read(d.join("merged.csv")).unwrap(),
        std::fs::read(d.join("whole.csv")).unwrap()
    );
    let (whole, merged) = (
        json(&d.join("whole.csv.json")),
        json(&d.join("merged.csv.json")),
    );
    assert!(merged.get("shard").is_none(), "{merged}");
    assert_eq!(merged["n_trajectories"], 33);
    assert_eq!(merged["status_counts"], whole["status_counts"]);
    assert_eq!(merged["build"], whole["build"]);
    assert_eq!(merged["device"], whole["device"]);
    let bytes = std::fs::metadata(d.join("merged.csv")).unwrap().len();
    assert_eq!(merged["csv"]["bytes"], bytes);
    assert_eq!(merged["csv"]["xxh64"], whole["csv"]["xxh64"]);
    let config = |v: &serde_json::Value| {
        let mut c = v["config"].clone();
        c.as_object_mut().unwrap().remove("output");
        c
    };
    assert_eq!(config(&merged), config(&whole));
    assert_eq!(merged["config"]["output"], "merged.csv");
    let shards = merged["merged"]["shards"].as_array().unwrap();
    assert_eq!(shards.len(), 4);
    assert_eq!(shards[3]["first_row"], 24);
    assert_eq!(shards[3]["rows"], 9);
    // Commands that check a file against its sidecar take the merged file.
    let an = ["analyze", "attractors", "merged.csv", "-o", "att.csv"];
    let (c, e) = duffsweep(d, &an, &[]);
    assert_eq!(c, 0, "{e}");
    // The merged file is no shard: the folder merges again without it.
    let (c, e) = duffsweep(d, &["merge", ".", "-o", "again.csv"], &[]);
    assert_eq!(c, 0, "{e}");
    // Parquet: the sidecar, and its copy in the file's own metadata.
    let mut args = vec!["merge"];
    args.extend(parts);
    args.extend(["-o", "merged.parquet"]);
    let (c, e) = duffsweep(d, &args, &[]);
    assert_eq!(c, 0, "{e}");
    let pq = json(&d.join("merged.parquet.json"));
    assert_eq!(pq["config"]["format"], "parquet");
    assert_eq!(
        pq["csv"]["bytes"],
        std::fs::metadata(d.join("merged.parquet")).unwrap().len()
    );
    // The footer's copy is the sidecar but for the file's own print.
    let footer = duffsweep::output::tabular::TableReader::parquet_meta(
        &d.join("merged.parquet"),
        "duffsweep.meta",
    )
    .unwrap();
    let footer: serde_json::Value = serde_json::from_str(&footer).unwrap();
    let mut side = pq.clone();
    side.as_object_mut().unwrap().remove("csv");
    assert_eq!(footer, side);
    let an = ["analyze", "attractors", "merged.parquet", "-o", "att2.csv"];
    let (c, e) = duffsweep(d, &an, &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(
        std::fs::read(d.join("att.csv")).unwrap(),
        std::fs::read(d.join("att2.csv")).unwrap()
    );
    // The output may not be a shard (nor a shard's sidecar): refused, the shard untouched.
    let before = std::fs::read(d.join("part-0.csv")).unwrap();
    let mut args = vec!["merge"];
    args.extend(parts);
    args.extend(["-o", "part-0.csv"]);
    let (c, e) = duffsweep(d, &args, &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--output") && e.contains("part-0.csv"), "{e}");
    assert_eq!(std::fs::read(d.join("part-0.csv")).unwrap(), before);
    let side_before = std::fs::read(d.join("part-0.csv.json")).unwrap();
    for out in ["part-0.csv", "part-0.csv.json"] {
        // Shards found in a folder, and a shard's sidecar, are inputs too.
        let (c, e) = duffsweep(d, &["merge", ".", "-o", out], &[]);
        assert_eq!(c, 2, "{out}: {e}");
        assert!(e.contains("--output") && e.contains(out), "{e}");
        assert_eq!(std::fs::read(d.join("part-0.csv")).unwrap(), before);
        assert_eq!(
            std::fs::read(d.join("part-0.csv.json")).unwrap(),
            side_before
        );
    }
}

/// The cells of a CSV or Parquet file, as `merge` reads them.
fn cells(path: &Path) -> Vec<Vec<String>> {
    let mut r = duffsweep::output::tabular::TableReader::open(path).unwrap();
    let mut v = vec![r.headers().iter().map(str::to_string).collect()];
    for rec in r.records() {
        v.push(rec.unwrap().iter().map(str::to_string).collect());
    }
    v
}

#[test]
fn the_shards_sections_files_merge_into_the_whole_sweeps() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sec = ["--sections", "4"];
    assert_eq!(
        duffsweep(d, &with(&[&sec[..], &["-o", "whole.csv"]].concat()), &[]).0,
        0
    );
    // Three shards, one of them Parquet (its sections file too).
    std::fs::create_dir(d.join("parts")).unwrap();
    for (i, ext) in [(0, "csv"), (1, "parquet"), (2, "csv")] {
        let (s, o) = (format!("{i}/3"), format!("parts/part-{i}.{ext}"));
        let (c, e) = duffsweep(
            d,
            &with(&[&sec[..], &["--shard", &s, "-o", &o]].concat()),
            &[],
        );
        assert_eq!(c, 0, "{e}");
    }
    assert!(d.join("parts/part-1.sections.parquet").exists());
    let (c, e) = duffsweep(d, &["merge", "parts", "-o", "merged.csv"], &[]);
    assert_eq!(c, 0, "{e}");
    let read = |f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(read("merged.csv"), read("whole.csv"));
    assert_eq!(read("merged.sections.csv"), read("whole.sections.csv"));
    let (whole, merged) = (
        json(&d.join("whole.csv.json")),
        json(&d.join("merged.csv.json")),
    );
    assert_eq!(merged["sections_file"], "merged.sections.csv");
    assert_eq!(merged["sections_csv"], whole["sections_csv"]);
    assert!(merged["config"]["sections_out"].is_null(), "{merged}");
    assert_eq!(merged["config"]["sections"], whole["config"]["sections"]);
    assert_eq!(
        merged["merged"]["shards"][1]["sections_file"],
        "parts/part-1.sections.parquet"
    );
    // A shell glob that takes the sections files along with the rows: they are left to
    // their shards' sidecars.
    let mut glob = vec!["merge"];
    let names: Vec<String> = [
        "part-0.csv",
        "part-0.sections.csv",
        "part-1.parquet",
        "part-1.sections.parquet",
        "part-2.csv",
        "part-2.sections.csv",
    ]
    .iter()
    .map(|f| format!("parts/{f}"))
    .collect();
    glob.extend(names.iter().map(String::as_str));
    glob.extend(["-o", "globbed.csv"]);
    let (c, e) = duffsweep(d, &glob, &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(
        e.trim_end(),
        "duffsweep merge: 3 shards, 33 rows to globbed.csv, their sections to globbed.sections.csv"
    );
    assert_eq!(read("globbed.sections.csv"), read("whole.sections.csv"));
    // Moved with their shards, the sections files are found beside them.
    std::fs::rename(d.join("parts"), d.join("moved")).unwrap();
    let args = [
        "merge",
        "moved",
        "-o",
        "again.parquet",
        "--sections-out",
        "again-sec.csv",
    ];
    let (c, e) = duffsweep(d, &args, &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(read("again-sec.csv"), read("whole.sections.csv"));
    let again = json(&d.join("again.parquet.json"));
    assert_eq!(again["config"]["sections_out"], "again-sec.csv");
    assert_eq!(
        again["merged"]["shards"][2]["sections_file"],
        "moved/part-2.sections.csv"
    );
    // Parquet shards merged into Parquet: the whole Parquet sweep's sections, value for value.
    let whole_pq = [&sec[..], &["-o", "whole.parquet"]].concat();
    assert_eq!(duffsweep(d, &with(&whole_pq), &[]).0, 0);
    std::fs::create_dir(d.join("pq")).unwrap();
    for i in 0..3 {
        let (s, o) = (format!("{i}/3"), format!("pq/part-{i}.parquet"));
        let (c, e) = duffsweep(
            d,
            &with(&[&sec[..], &["--shard", &s, "-o", &o]].concat()),
            &[],
        );
        assert_eq!(c, 0, "{e}");
    }
    let (c, e) = duffsweep(d, &["merge", "pq", "-o", "pq.parquet"], &[]);
    assert_eq!(c, 0, "{e}");
    // To stdout the sections are not joined, which the one closing line says.
    let (c, e) = duffsweep(d, &["merge", "pq"], &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(
        e.contains("33 rows to stdout; their sections files not joined"),
        "{e}"
    );
    assert_eq!(
        cells(&d.join("pq.sections.parquet")),
        cells(&d.join("whole.sections.parquet"))
    );
    // A shard's sections file that is not the one its sidecar describes: refused, nothing
    // written, and the command that reruns the shard named.
    let stale = d.join("moved/part-2.sections.csv");
    let mut t = std::fs::read_to_string(&stale).unwrap();
    t.push_str("32,4,1,1,1,,\n");
    std::fs::write(&stale, t).unwrap();
    let (c, e) = duffsweep(d, &["merge", "moved", "-o", "bad.csv"], &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("part-2") && e.contains("--shard $i/3"), "{e}");
    for f in ["bad.csv", "bad.csv.json", "bad.sections.csv"] {
        assert!(!d.join(f).exists(), "{f}");
    }
    // --sections-out for shards without sections is bad input.
    std::fs::create_dir(d.join("plain")).unwrap();
    for i in 0..2 {
        let (s, o) = (format!("{i}/2"), format!("plain/p-{i}.csv"));
        assert_eq!(duffsweep(d, &with(&["--shard", &s, "-o", &o]), &[]).0, 0);
    }
    let args = [
        "merge",
        "plain",
        "-o",
        "p.csv",
        "--sections-out",
        "p-sec.csv",
    ];
    let (c, e) = duffsweep(d, &args, &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--sections-out"), "{e}");
    assert!(!d.join("p.csv").exists());
}
