//! `basins refine` through the binary, at Ω = 1.7 (the bistable forced oscillator): the refined 129
//! × 129 map (coarse spacing 8 cells; at 16 the tip of a spiral arm entering the box between coarse
//! nodes is filled over) equals the full grid's labels (the same sweep, every node integrated) at
//! every node that is not itself uncertain at the finest scale (a 4-neighbour with another label),
//! integrating a fraction of the nodes; the labels file's header and size, its sidecar, the PNG;
//! bad input is one sentence, exit code 2, no output.

mod common;
use common::cell as f;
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
    // `analyze boundary` reads the labels file: its basin entropy is the sidecar's, its
    // parameter cells are the sweep's, and it agrees with the full grid's CSV as far as the
    // maps agree (they differ at `differ` boundary nodes only).
    let (hb, refined) = csv_table(&ok(d, &["analyze", "boundary", "map.bin", "--quiet"]));
    let (hf, fullb) = csv_table(&ok(d, &["analyze", "boundary", "full.csv", "--quiet"]));
    let (r, g) = (&refined[0], &fullb[0]);
    assert_eq!(refined.len(), 1);
    for k in ["sb", "sbb"] {
        let m = meta[k].as_f64().unwrap();
        assert!((f(r, &hb, k) - m).abs() <= 1e-10 * m.abs(), "{k}");
    }
    for k in [
        "omega_drive",
        "f0",
        "q_inv",
        "beta",
        "phi0",
        "alpha",
        "omega2",
        "j1",
    ] {
        assert_eq!(r[hb[k]], g[hf[k]], "{k}");
    }
    for k in ["map_x", "map_y", "nx", "ny", "attractors", "box", "boxes"] {
        assert_eq!(r[hb[k]], g[hf[k]], "{k}");
    }
    let (bb_r, bb_f) = (f(r, &hb, "boundary_boxes"), f(g, &hf, "boundary_boxes"));
    assert!((bb_r - bb_f).abs() <= differ as f64, "{bb_r} vs {bb_f}");
    let (sb_r, sb_f) = (f(r, &hb, "sb"), f(g, &hf, "sb"));
    eprintln!(
        "Sb refined {sb_r}, full {sb_f}; Sbb {} vs {}",
        f(r, &hb, "sbb"),
        f(g, &hf, "sbb")
    );
    assert!(
        (sb_r - sb_f).abs() <= 0.05 * sb_f + 1e-12,
        "{sb_r} vs {sb_f}"
    );
    if differ == 0 {
        assert_eq!(r[hb["uncertainty_exponent"]], g[hf["uncertainty_exponent"]]);
    }
}

#[test]
fn bad_refine_input_is_one_sentence_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = ["basins", "refine", "--model", "forced", "--omega", "1.7"];
    // A labels file cut short, and --tol (for clustering a CSV) with a labels file.
    std::fs::write(
        d.join("cut.bin"),
        b"duffsweep-labels 1 4 4 x0 -8 8 v0 -16 16\n\x01\x02",
    )
    .unwrap();
    common::assert_bad(
        d,
        &["analyze", "boundary", "cut.bin", "-o", "b.csv"],
        "is not a labels file",
        &["b.csv"],
    );
    std::fs::write(
        d.join("ok.bin"),
        b"duffsweep-labels 1 2 2 x0 -8 8 v0 -16 16\n\x01\x02\x01\x02",
    )
    .unwrap();
    common::assert_bad(
        d,
        &[
            "analyze", "boundary", "ok.bin", "--box", "2", "--tol", "1e-3", "-o", "b.csv",
        ],
        "labelled already",
        &["b.csv"],
    );
    for (extra, needle) in [
        (
            vec!["--x0=-8:8:100", "--v0=-16:16:129"],
            "'-8:8:100' for --x0: 100 values; count − 1 must be a multiple of --coarse 32",
        ),
        (
            vec!["--x0=-8:8:129", "--v0=-16:16:129", "--coarse", "12"],
            "a power of two",
        ),
        (vec!["--x0=-8:8:129"], "exactly two initial conditions"),
        (
            vec!["--x0=8:-8:129", "--v0=-16:16:129"],
            "'8:-8:129' for --x0: basins refine's grid ascends",
        ),
        (
            vec!["--x0=-8:8:129", "--v0=-16:16:129", "--f0", "1,2"],
            "'1,2' for --f0: basins refine maps one parameter set",
        ),
    ] {
        let mut a = base.to_vec();
        a.extend(&extra);
        a.extend(["-o", "m.bin", "--plot", "m.png"]);
        common::assert_bad(d, &a, needle, &["m.bin", "m.bin.json", "m.png"]);
    }
}
