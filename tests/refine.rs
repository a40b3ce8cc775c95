//! `basins refine` through the binary, at Ω = 1.7 (the bistable forced oscillator): the refined
//! 129 × 129 map (coarse spacing 8 cells; at 16 the tip of a spiral arm entering the box between
//! coarse nodes is filled over) equals the full grid's labels (the same sweep, every node integrated) at every
//! node that is not itself uncertain at the finest scale (a 4-neighbour with another label),
//! integrating a fraction of the nodes; the labels file's header and size, its sidecar, the PNG;
//! bad input is one sentence, exit code 2, no output.

mod common;
use common::{csv_table, run_ok as ok};

#[test]
fn the_refined_map_is_the_full_grid_away_from_the_boundary() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let forced = [
        "--model",
        "forced",
        "--omega",
        "1.7",
        "--t-end",
        "600",
        "--quiet",
        "--backend",
        "cpu",
    ];
    let grid = ["--x0=-8:8:129", "--v0=-16:16:129"];
    let mut r = vec![
        "basins", "refine", "--coarse", "8", "--plot", "map.png", "-o", "map.bin",
    ];
    r.extend(forced);
    r.extend(grid);
    ok(d, &r);
    let bytes = std::fs::read(d.join("map.bin")).unwrap();
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    let header = String::from_utf8(bytes[..nl].to_vec()).unwrap();
    assert_eq!(header, "duffsweep-labels 1 129 129 x0 -8 8 v0 -16 16");
    let lab = &bytes[nl + 1..];
    assert_eq!(lab.len(), 129 * 129);
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("map.bin.json")).unwrap()).unwrap();
    let frac = meta["computed_fraction"].as_f64().unwrap();
    assert!(frac < 0.5, "refinement integrated {frac} of the grid");
    assert!(d.join("map.png").exists());
    // The full grid: the sweep's rows run x0 slow, v0 fast; the labels file x fastest.
    let mut s = vec!["sweep", "-o", "full.csv"];
    s.extend(forced);
    s.extend(grid);
    ok(d, &s);
    let (h, rows) = csv_table(&std::fs::read_to_string(d.join("full.csv")).unwrap());
    let n = 129;
    let mut full = vec![0u8; n * n];
    for (k, row) in rows.iter().enumerate() {
        let (i, j) = (k / n, k % n);
        assert_eq!(row[h["status"]], "ok");
        full[j * n + i] = if row[h["amplitude"]].parse::<f64>().unwrap() > 2.0 {
            2
        } else {
            1
        };
    }
    let (mut differ, mut uncertain) = (0, 0);
    for j in 0..n {
        for i in 0..n {
            let l = full[j * n + i];
            let nb = [
                (i.wrapping_sub(1), j),
                (i + 1, j),
                (i, j.wrapping_sub(1)),
                (i, j + 1),
            ];
            let edge = nb
                .iter()
                .any(|&(a, b)| a < n && b < n && full[b * n + a] != l);
            uncertain += edge as usize;
            if lab[j * n + i] != l {
                assert!(edge, "node ({i}, {j}) differs away from the boundary");
                differ += 1;
            }
        }
    }
    eprintln!(
        "refined: {:.1} % integrated; {differ} boundary nodes of {uncertain} differ",
        100.0 * frac
    );
}

#[test]
fn bad_refine_input_is_one_sentence_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = ["basins", "refine", "--model", "forced", "--omega", "1.7"];
    for (extra, needle) in [
        (
            vec!["--x0=-8:8:100", "--v0=-16:16:129"],
            "multiple of --coarse 32",
        ),
        (
            vec!["--x0=-8:8:129", "--v0=-16:16:129", "--coarse", "12"],
            "a power of two",
        ),
        (vec!["--x0=-8:8:129"], "exactly two initial conditions"),
        (
            vec!["--x0=-8:8:129", "--v0=-16:16:129", "--f0", "1,2"],
            "one parameter set",
        ),
    ] {
        let mut a = base.to_vec();
        a.extend(&extra);
        a.extend(["-o", "m.bin", "--plot", "m.png"]);
        common::assert_bad(d, &a, needle, &["m.bin", "m.bin.json", "m.png"]);
    }
}
