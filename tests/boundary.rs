//! `analyze boundary` through the binary: a monostable map has no entropy and no uncertain
//! start; the bistable forced map (Ω = 1.7) has a boundary, with Sbb below the log-2 criterion
//! and an uncertainty exponent between 0.5 and 1 on a coarse and a finer grid (fitted over ε from
//! one cell to an eighth of the side, so the two fits cover different ε); every parameter
//! set gets its row; bad input (not a grid, a box larger than the map, a bad --box) is one
//! sentence, exit code 2, no output.

mod common;
use common::csv_table;

use common::run_ok as ok;

const FORCED: [&str; 8] = [
    "sweep",
    "--model",
    "forced",
    "--t-end",
    "600",
    "--quiet",
    "--backend",
    "cpu",
];

#[test]
fn entropy_and_uncertainty_of_forced_basin_maps() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Ω = 1.0 (below the bistable band) and 1.7 (inside it), 64 × 64 starts each.
    let mut a = FORCED.to_vec();
    a.extend([
        "--omega",
        "1.0,1.7",
        "--x0=-8:8:64",
        "--v0=-16:16:64",
        "-o",
        "m.csv",
    ]);
    ok(d, &a);
    let (h, rows) = csv_table(&ok(
        d,
        &["analyze", "boundary", "m.csv", "--box", "4", "--quiet"],
    ));
    assert_eq!(rows.len(), 2);
    let f = |r: usize, c: &str| rows[r][h[c]].parse::<f64>().unwrap();
    assert_eq!(rows[0][h["omega_drive"]], "1");
    assert_eq!(
        (f(0, "attractors"), f(0, "sb"), f(0, "sbb")),
        (1.0, 0.0, 0.0)
    );
    assert_eq!(f(0, "boxes"), 256.0);
    assert_eq!(f(0, "boundary_boxes"), 0.0);
    assert_eq!(rows[0][h["uncertainty_exponent"]], "");
    assert_eq!(f(1, "attractors"), 2.0);
    let (sb, sbb, alpha) = (f(1, "sb"), f(1, "sbb"), f(1, "uncertainty_exponent"));
    assert!(
        sb > 0.0 && sbb > sb && sbb < std::f64::consts::LN_2,
        "{sb} {sbb}"
    );
    assert_eq!(rows[1][h["fractal"]], "false");
    assert!(alpha > 0.5 && alpha <= 1.1, "α = {alpha}");
    // A finer grid of the same box reaches smaller ε; the fit stays in the same band.
    let mut fine = FORCED.to_vec();
    fine.extend([
        "--omega",
        "1.7",
        "--x0=-8:8:160",
        "--v0=-16:16:160",
        "-o",
        "f.csv",
    ]);
    ok(d, &fine);
    let (hf, rf) = csv_table(&ok(d, &["analyze", "boundary", "f.csv", "--quiet"]));
    let alpha_f: f64 = rf[0][hf["uncertainty_exponent"]].parse().unwrap();
    let err: f64 = rf[0][hf["uncertainty_err"]].parse().unwrap();
    eprintln!("α: 64 × 64 {alpha}, 160 × 160 {alpha_f} ± {err}");
    assert!(alpha_f > 0.5 && alpha_f <= 1.1 && (alpha_f - alpha).abs() < 0.25);
}

#[test]
fn bad_boundary_input_is_one_sentence_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut a = FORCED.to_vec();
    a.extend([
        "--omega",
        "1.7",
        "--x0=-8:8:6",
        "--v0=-16:16:6",
        "-o",
        "g.csv",
    ]);
    ok(d, &a);
    let mut s = FORCED.to_vec();
    s.extend([
        "--omega",
        "1.7",
        "--x0=-8,8",
        "--v0=-16,16",
        "--sample",
        "uniform:40",
        "-o",
        "s.csv",
    ]);
    ok(d, &s);
    for (args, needle) in [
        (vec!["s.csv"], "not a grid over (x0, v0)"),
        (
            vec!["g.csv", "--box", "7"],
            "must not exceed the map's shorter side",
        ),
        (vec!["g.csv", "--box", "1"], "a whole number of cells ≥ 2"),
        (vec!["g.csv", "--tol", "0"], "0 < tol ≤ 0.1"),
        (vec!["missing.csv"], "missing.csv"),
    ] {
        let mut full = vec!["analyze", "boundary"];
        full.extend(&args);
        full.extend(["-o", "out.csv"]);
        common::assert_bad(d, &full, needle, &["out.csv"]);
    }
}
