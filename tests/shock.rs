//! `analyze shock` through the binary, at Ω = 1.7 (the bistable forced oscillator): each
//! attractor's point is its exact orbit's state at phase zero (`analyze periodic`), and its minimal
//! critical shock over 32 directions agrees, within one bisection tolerance plus the grid step,
//! with a brute-force search: every kick of a fine radial grid along the same directions, run by
//! `sweep --points`. Under phase control (coupled, φ0 = 0.7: plateau and island) the kick hits a
//! member's whole final state, estimator included: the point kicked lies on its attractor's orbit,
//! and the bisection agrees with the brute-force grid search (`--grid-step`) along the same
//! directions on S³. Bad input is one sentence, exit code 2, no output.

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
fn under_phase_control_the_bisection_matches_the_grid_search_on_the_sphere() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (eps, step) = (1e-2, 5e-3);
    let run = |search: &[&str]| {
        let mut a = vec!["analyze", "shock", "--quiet", "--directions", "8"];
        a.extend(common::COUPLED_07);
        a.extend(search);
        csv_table(&ok(d, &a))
    };
    let (h, bis) = run(&["--eps", "1e-2"]);
    let (hg, grid) = run(&["--grid-step", "5e-3"]);
    assert_eq!(bis.len(), 2, "plateau and island");
    let a_star = bis
        .iter()
        .map(|r| f(r, &h, "amplitude"))
        .fold(0.0, f64::max);
    let a2_star = bis
        .iter()
        .map(|r| f(r, &h, "amplitude2"))
        .fold(0.0, f64::max);
    for (b, g) in bis.iter().zip(&grid) {
        assert_eq!(b[h["attractor"]], g[hg["attractor"]]);
        // The point kicked is on its attractor: x2 moves at Ω with amplitude A2 there.
        let (om, a2) = (f(b, &h, "frequency"), f(b, &h, "amplitude2"));
        let r2 = f(b, &h, "x2_0").hypot(f(b, &h, "v2_0") / om);
        assert!((r2 / a2 - 1.0).abs() < 0.02, "{r2} vs A2 = {a2}");
        let (sb, sg) = (f(b, &h, "min_shock"), f(g, &hg, "min_shock"));
        eprintln!("A2 = {a2:.1}: bisection {sb:.5}, grid {sg:.5}");
        // Size 0 (the grid's first) stays: the state kicked is its own attractor's.
        assert!(sg > 0.0);
        assert!((sb - sg).abs() <= eps + step, "{sb} vs {sg}");
        assert_eq!(b[h["tips_to"]], g[hg["tips_to"]]);
        // The kick reported has the size reported, in (x/A*, v/(ΩA*), x2/A2*, v2/(ΩA2*)).
        let om_star = bis
            .iter()
            .find(|r| f(r, &h, "amplitude") == a_star)
            .map(|r| f(r, &h, "frequency"))
            .unwrap();
        let n = [
            f(b, &h, "shock_dx") / a_star,
            f(b, &h, "shock_dv") / (om_star * a_star),
            f(b, &h, "shock_dx2") / a2_star,
            f(b, &h, "shock_dv2") / (om_star * a2_star),
        ]
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt();
        assert!((n - sb).abs() < 1e-9 * sb.max(1.0), "{n} vs {sb}");
    }
}

/// `--refine`: 8 directions and 4 rounds around the best of them find, for both forced states at
/// Ω = 1.7, a shock no larger than 8 directions alone and no larger than 64 directions give
/// (within one bisection tolerance); on the sphere (coupled, φ0 = 0.7) 8 directions and 3
/// rounds beat 8 directions alone by more than the tolerance.
#[test]
fn refining_around_the_best_direction_beats_more_directions() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let shocks = |model: &[&str], extra: &[&str]| -> Vec<f64> {
        let mut a = vec!["analyze", "shock", "--quiet"];
        a.extend(model);
        a.extend(extra);
        let (h, rows) = csv_table(&ok(d, &a));
        rows.iter().map(|r| f(r, &h, "min_shock")).collect()
    };
    let forced = [&common::FORCED_17[..], &["--eps", "1e-3"]].concat();
    let few = shocks(&forced, &["--directions", "8"]);
    let refined = shocks(&forced, &["--directions", "8", "--refine", "4"]);
    let many = shocks(&forced, &["--directions", "64"]);
    eprintln!("forced: 8 {few:?}, 8 + 4 rounds {refined:?}, 64 {many:?}");
    assert_eq!(refined.len(), 2);
    for k in 0..2 {
        assert!(refined[k] <= few[k]);
        assert!(refined[k] <= many[k] + 1e-3, "{refined:?} vs {many:?}");
    }
    let mut coupled = common::COUPLED_07.to_vec();
    coupled.extend(["--eps", "1e-2", "--directions", "8"]);
    let few = shocks(&coupled, &[]);
    let refined = shocks(&coupled, &["--refine", "3"]);
    eprintln!("coupled: 8 {few:?}, 8 + 3 rounds {refined:?}");
    assert_eq!(refined.len(), 2);
    for k in 0..2 {
        assert!(refined[k] < few[k] - 1e-2, "{refined:?} vs {few:?}");
    }
}

#[test]
fn bad_shock_input_is_one_sentence_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, needle) in [
        (
            vec!["--model", "forced", "--omega", "1.0"],
            "needs starts in two basins",
        ),
        (vec!["--model", "forced", "--grid-step", "0"], "0 < h < 1"),
        (
            vec!["--model", "forced", "--directions", "2"],
            "from 4 to 4096",
        ),
        (vec!["--model", "forced", "--eps", "0"], "0 < eps < 0.1"),
        (vec!["--model", "forced", "--refine", "1.5"], "from 0 to 20"),
    ] {
        let mut a = vec!["analyze", "shock"];
        a.extend(&args);
        a.extend(["-o", "out.csv"]);
        common::assert_bad(d, &a, needle, &["out.csv"]);
    }
}
