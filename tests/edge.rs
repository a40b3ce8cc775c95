//! `analyze edge` through the binary: at Ω = 1.7 (the bistable forced oscillator) every pair's
//! edge state converges onto the unstable periodic orbit of `analyze periodic` to 1e-6 in
//! (x0, v0), before and after the polish, with exactly one Floquet multiplier outside the unit
//! circle; under phase control (coupled, φ0 = 0.7: between the plateau's and the island's
//! basins) it converges onto the unstable orbit of the closed loop, with exactly one loop
//! multiplier outside the unit circle; bad input is one sentence, exit code 2, no output.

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
            &["analyze", "edge"][..],
            &common::FORCED_17,
            &["--pairs", "4", "--quiet"],
        ]
        .concat(),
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

/// The coupled model at φ0 = 0.7 has three orbits (`analyze periodic`): the island (Ω = 1.296),
/// the plateau (Ω = 1.372) and, between them, a saddle of the closed loop (Ω = 1.304, one loop
/// multiplier 1.19). Edge tracking in the loop's whole state finds that saddle: the polished
/// orbit is `analyze periodic`'s, and the edge state itself lies within 1e-5 of it (scaled by
/// the attractors' A and A2; what remains at this edge tolerance is the slowest stable
/// direction).
#[test]
fn under_phase_control_the_edge_state_is_the_loops_saddle() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (hp, orbits) = csv_table(&ok(
        d,
        &["analyze", "periodic", "--model", "coupled", "--phi0", "0.7"],
    ));
    let saddle: Vec<&Vec<String>> = orbits
        .iter()
        .filter(|r| r[hp["stable"]] == "false")
        .collect();
    assert_eq!(orbits.len(), 3);
    assert_eq!(saddle.len(), 1, "one unstable orbit at φ0 = 0.7");
    let s = saddle[0];
    let y: Vec<f64> = ["x0", "v0", "x2_0", "v2_0"]
        .iter()
        .map(|c| f(s, &hp, c))
        .collect();
    let (he, edges) = csv_table(&ok(
        d,
        &[
            &["analyze", "edge"][..],
            &common::COUPLED_07,
            &[
                "--pairs",
                "2",
                "--periods",
                "1000",
                "--edge-tol",
                "1e-9",
                "--quiet",
            ],
        ]
        .concat(),
    ));
    assert_eq!(edges.len(), 2);
    // The scale of the distance: the attractors' largest A and A2 and the frequency at that A.
    let (a, a2) = (15.58, 1891.1);
    let omega = 1.372;
    let scale = [a, omega * a, a2, omega * a2];
    let dist = |r: &Vec<String>, cols: [&str; 4]| {
        (0..4)
            .map(|c| ((f(r, &he, cols[c]) - y[c]) / scale[c]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    for r in &edges {
        let polished = dist(r, ["x0", "v0", "x2_0", "v2_0"]);
        let edge = dist(r, ["edge_x0", "edge_v0", "edge_x2_0", "edge_v2_0"]);
        eprintln!(
            "polished {polished:.2e}, edge state {edge:.2e}, {} periods",
            r[he["periods"]]
        );
        assert!(
            polished < 1e-8,
            "the polished orbit is analyze periodic's: {polished}"
        );
        assert!(edge < 1e-5, "the edge state is on the saddle: {edge}");
        assert!((f(r, &he, "edge_distance") - edge).abs() < 1e-6);
        assert!((f(r, &he, "frequency") / f(s, &hp, "frequency") - 1.0).abs() < 1e-10);
        assert!((f(r, &he, "amplitude2") / f(s, &hp, "amplitude2") - 1.0).abs() < 1e-8);
        assert_eq!(r[he["unstable_multipliers"]], "1");
        let (m, ms) = (f(r, &he, "floquet_max"), f(s, &hp, "loop_multiplier_max"));
        assert!(m > 1.1 && (m - ms).abs() < 1e-6, "{m} vs {ms}");
    }
}

#[test]
fn bad_edge_input_is_one_sentence_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, needle) in [
        // The refused value as given: the default, or the flag's text.
        (
            vec!["--model", "self-sustained"],
            "'0.01pi:0.99pi:99 (the default)' for --phi0: analyze edge works at one parameter set",
        ),
        (
            vec!["--model", "self-sustained", "--phi0", "0.5"],
            "two basins",
        ),
        (
            vec!["--model", "forced", "--omega", "1.5,1.7"],
            "'1.5,1.7' for --omega: analyze edge works at one parameter set",
        ),
        (
            vec![
                "--model",
                "forced",
                "--omega",
                "1.7",
                "--beta-tilde",
                "0.1,0.2",
            ],
            "'0.1,0.2' for --beta-tilde",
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
