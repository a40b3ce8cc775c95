//! `analyze shock` through the binary, at Ω = 1.7 (the bistable forced oscillator): each
//! attractor's point is its exact orbit's state at phase zero (`analyze periodic`), and its minimal
//! critical shock over 32 directions agrees, within one bisection tolerance plus the grid step,
//! with a brute-force search: every kick of a fine radial grid along the same directions, run by
//! `sweep --points`; bad input is one sentence, exit code 2, no output.

use std::fmt::Write;

mod common;
use common::{csv_table, run_ok as ok};

use common::cell as f;

#[test]
fn the_minimal_critical_shock_matches_a_brute_force_search() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let forced = [
        "--model", "forced", "--omega", "1.7", "--t-end", "600", "--quiet",
    ];
    let (dirs, eps, step) = (32usize, 1e-3, 2e-3);
    let mut a = vec![
        "analyze",
        "shock",
        "--x0=-8:8:8",
        "--v0=-16:16:8",
        "--directions",
        "32",
        "--eps",
        "1e-3",
    ];
    a.extend(forced);
    let (h, rows) = csv_table(&ok(d, &a));
    assert_eq!(rows.len(), 2);
    let (hp, orbits) = csv_table(&ok(
        d,
        &["analyze", "periodic", "--model", "forced", "--omega", "1.7"],
    ));
    let a_star = rows
        .iter()
        .map(|r| f(r, &h, "amplitude"))
        .fold(0.0, f64::max);
    let scale = [a_star, 1.7 * a_star];
    for r in &rows {
        // The attractor's point is its exact orbit's state at phase zero.
        let (y0, y1) = (f(r, &h, "x0"), f(r, &h, "v0"));
        assert!(orbits.iter().any(|o| {
            (f(o, &hp, "omega_drive") - 1.7).abs() < 1e-12
                && o[hp["stable"]] == "true"
                && (f(o, &hp, "x0") - y0).abs() < 1e-8
                && (f(o, &hp, "v0") - y1).abs() < 1e-8
        }));
        let shock = f(r, &h, "min_shock");
        let resonant = f(r, &h, "amplitude") > 2.0;
        // Brute force: kicks r = 0, step, 2·step, … past the tool's answer along each direction.
        let n_r = ((shock + 0.05) / step).ceil() as usize;
        let mut pts = String::from("x0,v0\n");
        for k in 0..dirs {
            let th = 2.0 * std::f64::consts::PI * k as f64 / dirs as f64;
            for m in 0..n_r {
                let s = m as f64 * step;
                writeln!(
                    pts,
                    "{},{}",
                    y0 + s * th.cos() * scale[0],
                    y1 + s * th.sin() * scale[1]
                )
                .unwrap();
            }
        }
        std::fs::write(d.join("kicks.csv"), pts).unwrap();
        let mut s = vec![
            "sweep",
            "--points",
            "kicks.csv",
            "--precision",
            "f64",
            "--backend",
            "cpu",
            "-o",
            "kicked.csv",
        ];
        s.extend(forced);
        ok(d, &s);
        let (hk, kicked) = csv_table(&std::fs::read_to_string(d.join("kicked.csv")).unwrap());
        let mut brute = f64::INFINITY;
        for k in 0..dirs {
            if let Some(m) =
                (0..n_r).find(|&m| (f(&kicked[k * n_r + m], &hk, "amplitude") > 2.0) != resonant)
            {
                brute = brute.min(m as f64 * step);
            }
        }
        eprintln!(
            "attractor A = {:.4}: min shock {shock:.5}, brute force {brute:.5}",
            f(r, &h, "amplitude")
        );
        assert!((shock - brute).abs() <= eps + step, "{shock} vs {brute}");
    }
}

#[test]
fn bad_shock_input_is_one_sentence_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, needle) in [
        (vec!["--model", "coupled"], "give --model forced"),
        (
            vec!["--model", "forced", "--directions", "2"],
            "from 4 to 4096",
        ),
        (vec!["--model", "forced", "--eps", "0"], "0 < eps < 0.1"),
    ] {
        let mut a = vec!["analyze", "shock"];
        a.extend(&args);
        a.extend(["-o", "out.csv"]);
        common::assert_bad(d, &a, needle, &["out.csv"]);
    }
}
