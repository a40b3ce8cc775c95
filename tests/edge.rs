//! `analyze edge` through the binary: at Ω = 1.7 (the bistable forced oscillator) every pair's
//! edge state converges onto the unstable periodic orbit of `analyze periodic` to 1e-6 in
//! (x0, v0), before and after the polish, with exactly one Floquet multiplier outside the unit
//! circle; bad input is one sentence, exit code 2, no output.

mod common;
use common::{csv_table, run_ok as ok};

use common::cell as f;

#[test]
fn the_edge_state_is_the_saddle_orbit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (hp, orbits) = csv_table(&ok(
        d,
        &["analyze", "periodic", "--model", "forced", "--omega", "1.7"],
    ));
    let saddle: Vec<&Vec<String>> = orbits
        .iter()
        .filter(|r| (f(r, &hp, "omega_drive") - 1.7).abs() < 1e-12 && r[hp["stable"]] == "false")
        .collect();
    assert_eq!(saddle.len(), 1, "one unstable orbit at Ω = 1.7");
    let (sx, sv) = (f(saddle[0], &hp, "x0"), f(saddle[0], &hp, "v0"));
    let (he, edges) = csv_table(&ok(
        d,
        &[
            "analyze",
            "edge",
            "--model",
            "forced",
            "--omega",
            "1.7",
            "--x0=-8:8:8",
            "--v0=-16:16:8",
            "--t-end",
            "600",
            "--pairs",
            "4",
            "--quiet",
        ],
    ));
    assert_eq!(edges.len(), 4);
    for r in &edges {
        for (x, v) in [
            (f(r, &he, "x0"), f(r, &he, "v0")),
            (f(r, &he, "edge_x0"), f(r, &he, "edge_v0")),
        ] {
            assert!(
                (x - sx).abs() < 1e-6 && (v - sv).abs() < 1e-6,
                "({x}, {v}) vs the saddle ({sx}, {sv})"
            );
        }
        assert_eq!(r[he["unstable_multipliers"]], "1");
        assert!((f(r, &he, "floquet_max") - f(saddle[0], &hp, "floquet_max")).abs() < 1e-6);
        assert!((f(r, &he, "amplitude") - f(saddle[0], &hp, "amplitude")).abs() < 1e-8);
    }
}

#[test]
fn bad_edge_input_is_one_sentence_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, needle) in [
        (vec!["--model", "self-sustained"], "give --model forced"),
        (
            vec!["--model", "forced", "--omega", "1.5,1.7"],
            "one parameter set",
        ),
        (
            vec!["--model", "forced", "--omega", "1.7", "--eps", "0.5"],
            "0 < eps < 0.01",
        ),
        (
            vec![
                "--model",
                "forced",
                "--omega",
                "1.0",
                "--x0=-8:8:4",
                "--t-end",
                "600",
            ],
            "two basins",
        ),
    ] {
        let mut a = vec!["analyze", "edge"];
        a.extend(&args);
        a.extend(["-o", "out.csv"]);
        common::assert_bad(d, &a, needle, &["out.csv"]);
    }
}
