//! A sweep as a real Slurm job array: the test starts a single-node Slurm cluster on this
//! machine (munged as user munge, slurmctld and slurmd as root, a generated slurm.conf on ports
//! of its own), submits `scripts/slurm/sweep-array.sh` with 4 shards, waits for its merge job,
//! checks that the merged CSV and sections file (`--sections 4`) equal the whole sweep's run
//! here byte for byte, resubmits two lost shards alone (`ARRAY=1,3`) and checks the merge
//! again, runs it in Parquet (`FORMAT=parquet`), and stops the
//! daemons it started. It skips, saying why, where Slurm or munge is not installed or the test
//! does not run as root (`.ci/run` installs `slurm-wlm` and `munge`, so CI runs it). The script's
//! checks before it submits anything need no Slurm and run everywhere.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn have(cmd: &str) -> bool {
    ["/usr/sbin", "/usr/bin", "/sbin", "/bin"]
        .iter()
        .any(|d| Path::new(d).join(cmd).exists())
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// The daemons this test started, stopped when it ends (also when it fails).
struct Cluster {
    dir: PathBuf,
    munged: Option<Child>,
    conf: PathBuf,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for pid in ["slurmd.pid", "slurmctld.pid"] {
            if let Ok(p) = std::fs::read_to_string(self.dir.join(pid)) {
                let _ = Command::new("kill").arg(p.trim()).status();
            }
        }
        if let Some(mut m) = self.munged.take() {
            // runuser keeps munged as its child: stop munged itself by its pid file.
            if let Ok(p) = std::fs::read_to_string("/run/munge/munged.pid") {
                let _ = Command::new("kill").arg(p.trim()).status();
            }
            let _ = m.kill();
            let _ = m.wait();
        }
    }
}

fn hostname() -> String {
    let o = Command::new("hostname").arg("-s").output().unwrap();
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

fn start(dir: &Path) -> Cluster {
    for d in ["state", "spool", "log"] {
        std::fs::create_dir_all(dir.join(d)).unwrap();
    }
    // munged, unless one runs already (its socket answers).
    let running = Command::new("sh")
        .args(["-c", "munge -n | unmunge"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    let munged = if running {
        None
    } else {
        std::fs::create_dir_all("/run/munge").unwrap();
        let _ = Command::new("chown")
            .args(["munge:munge", "/run/munge"])
            .status();
        let child = Command::new("runuser")
            .args(["-u", "munge", "--", "/usr/sbin/munged", "--foreground"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("munged starts");
        std::thread::sleep(Duration::from_millis(500));
        Some(child)
    };
    let host = hostname();
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let d = dir.display();
    let conf = format!(
        "ClusterName=duffsweep-test\nSlurmctldHost={host}\nSlurmctldPort=16817\nSlurmdPort=16818\n\
         SlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\nStateSaveLocation={d}/state\n\
         SlurmdSpoolDir={d}/spool\nSlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
         SlurmctldLogFile={d}/log/slurmctld.log\nSlurmdLogFile={d}/log/slurmd.log\n\
         ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nSelectType=select/cons_tres\n\
         SelectTypeParameters=CR_Core\nReturnToService=2\nMpiDefault=none\n\
         JobAcctGatherType=jobacct_gather/none\n\
         NodeName={host} CPUs={cpus} State=UNKNOWN\n\
         PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n"
    );
    let conf_path = dir.join("slurm.conf");
    std::fs::write(&conf_path, conf).unwrap();
    let cluster = Cluster {
        dir: dir.to_path_buf(),
        munged,
        conf: conf_path.clone(),
    };
    for daemon in ["/usr/sbin/slurmctld", "/usr/sbin/slurmd"] {
        let st = Command::new(daemon)
            .arg("-f")
            .arg(&conf_path)
            .env("SLURM_CONF", &conf_path)
            .status()
            .unwrap();
        assert!(st.success(), "{daemon} did not start");
    }
    // Wait for the node to be idle.
    let t0 = Instant::now();
    loop {
        let o = Command::new("sinfo")
            .args(["-h", "-o", "%t"])
            .env("SLURM_CONF", &conf_path)
            .output()
            .unwrap();
        if String::from_utf8_lossy(&o.stdout).trim() == "idle" {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the Slurm node did not come up: {}",
            std::fs::read_to_string(dir.join("log/slurmctld.log")).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(300));
    }
    cluster
}

#[test]
fn a_sweep_as_a_slurm_job_array_merges_into_the_whole_sweep() {
    let missing: Vec<&str> = [
        "slurmctld",
        "slurmd",
        "sbatch",
        "sinfo",
        "munged",
        "munge",
        "runuser",
    ]
    .into_iter()
    .filter(|c| !have(c))
    .collect();
    if !missing.is_empty() {
        eprintln!("skipped: Slurm is not installed (missing {missing:?}; apt-get install slurm-wlm munge)");
        return;
    }
    if !is_root() {
        eprintln!("skipped: starting slurmctld and slurmd needs root");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cluster = start(&d.join("cluster"));
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_duffsweep"));
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm/sweep-array.sh");
    let flags = [
        "--backend",
        "cpu",
        "--model",
        "forced",
        "--omega",
        "1:2:13",
        "--x0",
        "0,3,6",
        "--t-end",
        "300",
        "--sections",
        "4",
    ];
    // The script (N shards into `dir`), waiting for its merge job, with extra variables.
    let submit = |n: &str, dir: &str, env: &[(&str, &str)]| {
        let st = Command::new("bash")
            .arg(&script)
            .args([n, dir, "--"])
            .args(flags)
            .current_dir(d)
            .env("SLURM_CONF", &cluster.conf)
            .env("DUFFSWEEP", &bin)
            .env("SBATCH_WAIT", "1")
            .envs(env.iter().copied())
            .status()
            .unwrap();
        assert!(
            st.success(),
            "the job array or its merge failed: {:?}",
            std::fs::read_dir(d.join(dir))
                .map(|r| r.flatten().map(|e| e.file_name()).collect::<Vec<_>>())
        );
    };
    submit("4", "atlas", &[]);
    let st = Command::new(&bin)
        .args(["sweep", "--quiet"])
        .args(flags)
        .args(["-o", "whole.csv"])
        .current_dir(d)
        .status()
        .unwrap();
    assert!(st.success());
    let merged =
        std::fs::read(d.join("atlas/sweep.csv")).expect("the merge job wrote atlas/sweep.csv");
    assert_eq!(merged, std::fs::read(d.join("whole.csv")).unwrap());
    assert_eq!(
        std::fs::read(d.join("atlas/sweep.sections.csv")).expect("the merged sections"),
        std::fs::read(d.join("whole.sections.csv")).unwrap()
    );
    for k in 0..4 {
        assert!(d.join(format!("atlas/part-{k}.csv")).exists());
    }
    // Two lost shards resubmitted alone (ARRAY=1,3): they run as shards 1/4 and 3/4 (an array
    // of two tasks counts two, which --shard-from-env would take for N), and the merge job
    // joins them with the others into the whole sweep again.
    for k in [1, 3] {
        std::fs::remove_file(d.join(format!("atlas/part-{k}.csv"))).unwrap();
        std::fs::remove_file(d.join(format!("atlas/part-{k}.csv.json"))).unwrap();
    }
    std::fs::remove_file(d.join("atlas/sweep.csv")).unwrap();
    submit("4", "atlas", &[("ARRAY", "1,3")]);
    assert_eq!(
        std::fs::read(d.join("atlas/sweep.csv")).expect("the second merge"),
        std::fs::read(d.join("whole.csv")).unwrap()
    );
    // FORMAT=parquet: Parquet shards and their merge; the shards merge into the whole CSV too.
    submit("2", "pq", &[("FORMAT", "parquet")]);
    assert!(d.join("pq/sweep.parquet").exists() && d.join("pq/sweep.sections.parquet").exists());
    let st = Command::new(&bin)
        .args(["merge", "pq", "-o", "from-pq.csv"])
        .current_dir(d)
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(
        std::fs::read(d.join("from-pq.csv")).unwrap(),
        std::fs::read(d.join("whole.csv")).unwrap()
    );
    // Flags the script sets itself are refused before anything is submitted.
    let st = Command::new("bash")
        .arg(&script)
        .args(["4", "atlas", "--", "-o", "x.csv"])
        .current_dir(d)
        .env("DUFFSWEEP", &bin)
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(2));
    drop(cluster);
}

/// What the script checks before it submits anything (no Slurm needed): the flags it sets
/// itself, `--format` (FORMAT sets it), a checkpoint (one file for every task) and a sweep flag
/// that `sweep --dry-run` refuses each stop it with exit 2, and an OUTDIR it made is gone
/// again; one that was there before stays.
#[test]
fn the_array_script_checks_the_sweep_before_submitting() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_duffsweep"));
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm/sweep-array.sh");
    let run = |out: &str, flags: &[&str]| {
        let o = Command::new("bash")
            .arg(&script)
            .args(["4", out, "--", "--backend", "cpu", "--model", "forced"])
            .args(flags)
            .current_dir(d)
            .env("DUFFSWEEP", &bin)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    for (flags, want) in [
        (&["-o", "x.csv"][..], "leave -o out"),
        (&["--dry-run"], "the script runs one itself"),
        (&["--meta", "m.json"], "leave --meta out"),
        (&["--sections-out", "s.csv"], "leave --sections-out out"),
        (&["--format", "parquet"], "set FORMAT=csv or FORMAT=parquet"),
        (
            &["--checkpoint", "c.ck"],
            "every task would save to the same file",
        ),
        (&["--q-inv", "abc"], "for --q-inv"),
        (&["--omega", "1:2:3", "--t-end", "-5"], "for --t-end"),
        // More shards than rows: the sweep's own check of --shard, here on shard 0 of 4.
        (&["--omega", "1,2"], "N must not exceed the sweep's 2 rows"),
    ] {
        let (code, e) = run("atlas", flags);
        assert_eq!(code, Some(2), "{flags:?}: {e}");
        assert!(e.contains(want), "{flags:?}: {e}");
        assert!(!d.join("atlas").exists(), "{flags:?} left atlas/ behind");
    }
    // A --config file that names the sidecar or the sections file (every task's one file).
    std::fs::write(d.join("meta.toml"), "meta = \"m.json\"\n").unwrap();
    std::fs::write(
        d.join("sec.toml"),
        "sections = 4\nsections-out = \"s.csv\"\n",
    )
    .unwrap();
    std::fs::write(d.join("fine.toml"), "sections = 4\n").unwrap();
    // One that names neither passes every check and fails only at sbatch, where there is no
    // Slurm (where there is, it would submit to the cluster the other test may have up: not
    // run there).
    let fine: &[(&str, Option<&str>)] = if have("sbatch") {
        &[]
    } else {
        &[("fine.toml", None)]
    };
    for &(file, want) in [
        ("meta.toml", Some("names meta")),
        ("sec.toml", Some("names sections-out")),
    ]
    .iter()
    .chain(fine)
    {
        let (code, e) = run("atlas", &["--omega", "1:2:8", "--config", file]);
        match want {
            Some(w) => {
                assert_eq!(code, Some(2), "{file}: {e}");
                assert!(e.contains(w), "{file}: {e}");
            }
            None => assert!(code == Some(1) && e.contains("sbatch"), "{file}: {e}"),
        }
        assert!(!d.join("atlas").exists(), "{file} left atlas/ behind");
    }
    // Of a nested OUTDIR, every folder the script made goes again.
    let (code, e) = run("deep/er/atlas", &["--q-inv", "abc"]);
    assert_eq!(code, Some(2), "{e}");
    assert!(!d.join("deep").exists(), "left deep/ behind");
    std::fs::create_dir(d.join("kept")).unwrap();
    let (code, e) = run("kept", &["--q-inv", "abc"]);
    assert_eq!(code, Some(2), "{e}");
    assert!(d.join("kept").is_dir());
}
