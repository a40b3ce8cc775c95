//! `sweep --sample uniform:N|sobol:N --seed S`, through the binary, on the bistable forced
//! Duffing oscillator (Q⁻¹ = 0.1, β̃ = 0.1, f0 = 1, Ω = 1.7, box x0 ∈ [−8, 8], v0 ∈ [−16, 16]):
//! the basin fraction of the resonant state from N random (and N Sobol) starts agrees with a fine
//! grid's within 3 standard errors; the same seed gives the same starts and rows on the CPU and
//! the GPU, apart from a few starts next to the basin boundary; shards of a sampled run are its
//! rows; the sidecar records the sample.

use std::collections::HashMap;
use std::path::Path;

mod common;

fn ok(dir: &Path, args: &[&str]) {
    common::run_ok(dir, args);
}

/// A CSV file as a header index and rows of cells.
fn table(path: &Path) -> (HashMap<String, usize>, Vec<Vec<String>>) {
    common::csv_table(&std::fs::read_to_string(path).unwrap())
}

const FORCED: [&str; 14] = [
    "sweep",
    "--model",
    "forced",
    "--omega",
    "1.7",
    "--q-inv",
    "0.1",
    "--beta-tilde",
    "0.1",
    "--f0",
    "1",
    "--t-end",
    "600",
    "--quiet",
];

/// Each row's state: the resonant (large) orbit, the other one, or not settled.
fn states(path: &Path) -> Vec<Option<bool>> {
    let (h, rows) = table(path);
    rows.iter()
        .map(|r| (r[h["status"]] == "ok").then(|| r[h["amplitude"]].parse::<f64>().unwrap() > 2.0))
        .collect()
}

/// Share of the resonant state among all rows, and its standard error √(f(1−f)/N).
fn fraction(s: &[Option<bool>]) -> (f64, f64) {
    let n = s.len() as f64;
    let f = s.iter().filter(|x| **x == Some(true)).count() as f64 / n;
    (f, (f * (1.0 - f) / n).sqrt())
}

#[test]
fn sampled_fractions_agree_with_a_fine_grid() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut grid = FORCED.to_vec();
    grid.extend(["--x0", "-8:8:101", "--v0", "-16:16:101", "-o", "grid.csv"]);
    ok(d, &grid);
    let g = states(&d.join("grid.csv"));
    assert!(g.iter().all(Option::is_some), "every grid start settles");
    let (fg, _) = fraction(&g);
    for (spec, out) in [("uniform:4000", "u.csv"), ("sobol:4096", "s.csv")] {
        let mut a = FORCED.to_vec();
        a.extend([
            "--x0", "-8,8", "--v0", "-16,16", "--sample", spec, "--seed", "11", "-o", out,
        ]);
        ok(d, &a);
        let s = states(&d.join(out));
        assert_eq!(
            s.len(),
            spec.split(':').nth(1).unwrap().parse::<usize>().unwrap()
        );
        let (fs, se) = fraction(&s);
        eprintln!("{spec}: resonant fraction {fs:.4} ± {se:.4}; grid 101 × 101: {fg:.4}");
        assert!(
            (fs - fg).abs() < 3.0 * se,
            "{spec}: {fs} ± {se} against the grid's {fg}"
        );
        // The sidecar records the sample and its box.
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(format!("{out}.json"))).unwrap())
                .unwrap();
        let smp = &meta["config"]["sample"];
        assert_eq!(smp["kind"], spec.split(':').next().unwrap());
        assert_eq!(smp["seed"], 11);
        assert_eq!(smp["box"][1]["input"], "v0");
        assert_eq!(smp["box"][1]["hi"], 16.0);
    }
}

#[test]
fn a_seed_gives_the_same_starts_and_states_on_both_backends_and_in_shards() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = |out: &'static str, extra: &[&'static str]| {
        let mut a = FORCED.to_vec();
        a.extend([
            "--x0",
            "-8,8",
            "--v0",
            "-16,16",
            "--sample",
            "uniform:1500",
            "--seed",
            "7",
            "-o",
            out,
        ]);
        a.extend(extra);
        a
    };
    ok(d, &base("cpu.csv", &["--backend", "cpu"]));
    ok(d, &base("again.csv", &["--backend", "cpu"]));
    assert_eq!(
        std::fs::read(d.join("cpu.csv")).unwrap(),
        std::fs::read(d.join("again.csv")).unwrap(),
        "a seed is a run"
    );
    // Another seed: other starts.
    let mut other = base("other.csv", &["--backend", "cpu"]);
    let k = other.iter().position(|a| *a == "7").unwrap();
    other[k] = "8";
    ok(d, &other);
    let (h, a) = table(&d.join("cpu.csv"));
    let (_, b) = table(&d.join("other.csv"));
    assert!(a.iter().zip(&b).all(|(x, y)| x[h["x0"]] != y[h["x0"]]));
    // Shards: the rows of the whole run, block by block.
    ok(d, &base("sh0.csv", &["--backend", "cpu", "--shard", "0/2"]));
    ok(d, &base("sh1.csv", &["--backend", "cpu", "--shard", "1/2"]));
    let (hs, s0) = table(&d.join("sh0.csv"));
    let (_, s1) = table(&d.join("sh1.csv"));
    for (r, row) in s0.iter().chain(&s1).enumerate() {
        assert_eq!(row[hs["row"]], r.to_string());
        for c in ["x0", "v0", "amplitude", "status"] {
            assert_eq!(row[hs[c]], a[r][h[c]], "row {r}, {c}");
        }
    }
    if common::gpu_or_skip("a_seed_gives_the_same_starts_on_both_backends").is_none() {
        return;
    }
    ok(d, &base("gpu.csv", &["--backend", "gpu"]));
    let (hg, g) = table(&d.join("gpu.csv"));
    let sc = states(&d.join("cpu.csv"));
    let sg = states(&d.join("gpu.csv"));
    let mut differ = 0;
    for r in 0..a.len() {
        assert_eq!(g[r][hg["x0"]], a[r][h["x0"]], "row {r}: the same start");
        assert_eq!(g[r][hg["v0"]], a[r][h["v0"]], "row {r}: the same start");
        differ += (sc[r] != sg[r]) as usize;
    }
    eprintln!(
        "{differ} of {} starts end in another state on the GPU",
        a.len()
    );
    assert!(
        differ <= a.len() / 100,
        "{differ} starts differ between the backends"
    );
}
