//! The README and every page of docs/ stay true: each fenced block tagged `sh` runs as written,
//! in order, in one fresh folder per page, with this build's `duffsweep` first on the PATH, and
//! must exit 0. Blocks tagged `console` (cargo, apt-get), `text`, `toml` and others are not run.
//! A few long commands are scaled down by the rewrites in [`SCALE`]; each must still match its
//! page (a rewrite that no longer matches fails), so the page and the test move together.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// (page, text in a block, what the test runs instead, why).
const SCALE: &[(&str, &str, &str, &str)] = &[
    (
        "README.md",
        "--omega 1.3:2.0:36 --x0=-8,8 --v0=-16,16 --sample sobol:4096",
        "--omega 1.3:2.0:8 --x0=-8,8 --v0=-16,16 --sample sobol:256",
        "36 values x 4096 starts take 35 s; 8 x 256 run the same command",
    ),
    (
        "docs/reproducing.md",
        "duffsweep reproduce all --out paper",
        "duffsweep reproduce all --out paper --quick",
        "full resolution takes minutes; --quick runs every figure and check on coarse grids",
    ),
    (
        "docs/performance.md",
        "duffsweep bench --trajectories 65536 --steps 20000",
        "duffsweep bench --trajectories 2048 --steps 6000 --short-trajectories 20000",
        "the committed measurement takes 6 min",
    ),
    (
        "docs/basins-and-diagrams.md",
        "--x0 0:20:81 --x2-0=-2500:2500:81",
        "--x0 0:20:9 --x2-0=-2500:2500:9",
        "the 81 x 81 coupled map takes 20 s; 9 x 9 still reaches both states",
    ),
    (
        "docs/basins-and-diagrams.md",
        "--pairs 2 --periods 1000 --edge-tol 1e-9 -o edge-coupled.csv",
        "--pairs 2 --periods 40 -o edge-coupled.csv",
        "the coupled edge tracking takes 12 s; 40 periods run the same command",
    ),
    (
        "docs/basins-and-diagrams.md",
        "--omega 1:2.2:121 --x0=-8:8:24 --v0=-16:16:24",
        "--omega 1:2.2:25 --x0=-8:8:8 --v0=-16:16:8",
        "the 121 x 576 diagram takes 16 s; 25 x 64 runs the same commands",
    ),
    (
        "docs/diagrams.md",
        "--f0 0.2:0.5:4000 --x0=-1:1:8",
        "--f0 0.2:0.5:40 --x0=-1:1:2",
        "the 8.2 M-point showcase takes 25-40 s; 40 values x 2 starts run the same command",
    ),
    (
        "docs/diagrams.md",
        "--f0 10:70:1600 --x0=-2:2:4",
        "--f0 10:70:16 --x0=-2:2:2",
        "1600 values x 4 starts take 20 s; 16 x 2 run the same command",
    ),
    (
        "docs/diagrams.md",
        "--phi0 0.01pi:0.99pi:800 --x0 0,5",
        "--phi0 0.01pi:0.99pi:8 --x0 0,5",
        "800 values x 2 starts of 10^6 steps take a minute; 8 x 2 run the same command",
    ),
    (
        "README.md",
        "--f0 0.2:0.5:4000 --x0=-1:1:8",
        "--f0 0.2:0.5:40 --x0=-1:1:2",
        "the 8.2 M-point showcase takes 25-40 s; 40 values x 2 starts run the same command",
    ),
    (
        "README.md",
        "--omega 1:2.2:121 --x0=-8:8:24 --v0=-16:16:24",
        "--omega 1:2.2:25 --x0=-8:8:8 --v0=-16:16:8",
        "the 121 x 576 diagram takes 16 s; 25 x 64 runs the same commands",
    ),
];

/// The `sh` blocks of a Markdown page, in order.
fn sh_blocks(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur: Option<String> = None;
    for line in text.lines() {
        let t = line.trim_start();
        match &mut cur {
            None if t.starts_with("```") => {
                if t.trim_start_matches('`').trim() == "sh" {
                    cur = Some(String::new());
                } else {
                    // Skip a block of another kind up to its closing fence.
                    cur = Some("\u{0}skip".into());
                }
            }
            None => {}
            Some(b) if t.starts_with("```") => {
                if !b.starts_with('\u{0}') {
                    out.push(std::mem::take(b));
                }
                cur = None;
            }
            Some(b) if !b.starts_with('\u{0}') => {
                b.push_str(line);
                b.push('\n');
            }
            Some(_) => {}
        }
    }
    assert!(cur.is_none(), "an unclosed ``` block");
    out
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs every `sh` block of `page` (relative to the crate root) in a fresh folder.
fn run_page(page: &str) {
    let text = std::fs::read_to_string(root().join(page)).expect("page exists");
    let mut blocks = sh_blocks(&text);
    for (p, from, to, why) in SCALE.iter().filter(|r| r.0 == page) {
        let hit = blocks.iter().any(|b| b.contains(from));
        assert!(
            hit,
            "{p}: the scaling rule for `{from}` ({why}) matches no sh block"
        );
        for b in &mut blocks {
            *b = b.replace(from, to);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join(".bin");
    std::fs::create_dir(&bin).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_duffsweep"), bin.join("duffsweep")).unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    for (k, b) in blocks.iter().enumerate() {
        let t0 = Instant::now();
        let out = Command::new("bash")
            .arg("-euo")
            .arg("pipefail")
            .arg("-c")
            .arg(b)
            .current_dir(dir.path())
            .env("PATH", &path)
            .output()
            .expect("bash runs");
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: String = err.lines().rev().take(8).collect::<Vec<_>>().join("\n");
        assert!(
            out.status.success(),
            "{page}, sh block {} failed ({}):\n{b}\nstderr (last lines, newest first):\n{tail}",
            k + 1,
            out.status
        );
        eprintln!(
            "{page}, sh block {}: {:.1} s",
            k + 1,
            t0.elapsed().as_secs_f64()
        );
    }
}

/// The pages with a test below; a new page of docs/ must be added here.
const PAGES: &[&str] = &[
    "README.md",
    "docs/architecture.md",
    "docs/backends.md",
    "docs/basins-and-diagrams.md",
    "docs/cluster.md",
    "docs/diagrams.md",
    "docs/discrepancies.md",
    "docs/performance.md",
    "docs/phase-fit.md",
    "docs/reproducing.md",
    "docs/sweeps.md",
    "docs/testing.md",
    "docs/theory.md",
];

#[test]
fn every_page_has_a_test() {
    let mut found: Vec<String> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension().and_then(|x| x.to_str()) == Some("md"))
                .then(|| format!("docs/{}", p.file_name().unwrap().to_str().unwrap()))
        })
        .collect();
    found.push("README.md".into());
    found.sort();
    let mut listed: Vec<String> = PAGES.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(
        found, listed,
        "PAGES must list README.md and every docs/*.md"
    );
}

#[test]
fn the_block_reader_takes_sh_blocks_only() {
    let md = "a\n```sh\necho 1\n```\n```console\ncargo build\n```\n```text\nx\n```\n  ```sh\necho 2\n  ```\n";
    assert_eq!(sh_blocks(md), ["echo 1\n", "echo 2\n"]);
}

macro_rules! page_tests {
    ($($name:ident => $page:expr),* $(,)?) => {$(
        #[test]
        fn $name() {
            assert!(Path::new(&root().join($page)).exists(), "{} is missing", $page);
            run_page($page);
        }
    )*};
}

page_tests! {
    readme => "README.md",
    architecture => "docs/architecture.md",
    backends => "docs/backends.md",
    basins_and_diagrams => "docs/basins-and-diagrams.md",
    cluster => "docs/cluster.md",
    diagrams => "docs/diagrams.md",
    discrepancies => "docs/discrepancies.md",
    performance => "docs/performance.md",
    phase_fit => "docs/phase-fit.md",
    reproducing => "docs/reproducing.md",
    sweeps => "docs/sweeps.md",
    testing => "docs/testing.md",
    theory => "docs/theory.md",
}
