//! `basins continue` through the binary, on the bistable forced Duffing oscillator (Q⁻¹ = 0.1,
//! β̃ = 0.1, f0 = 1) across Ω = 1.2 … 2.1: exactly two attractors between the exact folds of
//! `analyze periodic` and one outside, each branch keeping its id, the low branch born and the
//! resonant one dying at the values next to the folds, fractions within 3 standard errors of a
//! direct 64 × 64 grid count at each Ω, tipping probabilities that add to 1 and send the resonant
//! basin to the low state past the fold; bad input is one sentence, exit code 2, no output.

use std::collections::BTreeMap;

mod common;
use common::{csv_table, run_ok as ok};

const OMEGAS: &str = "1.2:2.1:10";

/// One row of the continuation: id, amplitude, fraction, its error, born, died.
type Attractor = (String, f64, f64, f64, bool, bool);

use common::cell as f;

#[test]
fn the_forced_bistable_band_continued() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = [
        "--model",
        "forced",
        "--omega",
        OMEGAS,
        "--t-end",
        "600",
        "--quiet",
        "--backend",
        "cpu",
    ];
    // The exact folds of the response curve.
    let (hp, orbits) = csv_table(&ok(
        d,
        &[
            "analyze",
            "periodic",
            "--model",
            "forced",
            "--omega",
            "1.2:2.1:91",
        ],
    ));
    // Each fold ends two branches, so it is listed twice.
    let mut folds: Vec<f64> = orbits
        .iter()
        .filter(|r| r[hp["fold"]] == "true")
        .map(|r| f(r, &hp, "omega_drive"))
        .collect();
    folds.sort_by(f64::total_cmp);
    folds.dedup();
    assert_eq!(folds.len(), 2, "{folds:?}");
    let (lo, hi) = (folds[0].min(folds[1]), folds[0].max(folds[1]));
    eprintln!("exact folds at Ω = {lo:.5}, {hi:.5}");

    let mut c = vec!["basins", "continue", "--param", "omega"];
    c.extend(base);
    c.extend([
        "--x0=-8,8",
        "--v0=-16,16",
        "--sample",
        "uniform:1000",
        "--seed",
        "2",
        "--tipping",
        "tip.csv",
        "--plot",
        "cont",
        "-o",
        "cont.csv",
    ]);
    ok(d, &c);
    assert!(d.join("cont.png").exists() && d.join("cont.svg").exists());
    let (h, rows) = csv_table(&std::fs::read_to_string(d.join("cont.csv")).unwrap());
    // Per Ω: (id, amplitude, fraction, err, born, died) of the periodic attractors.
    let mut at: BTreeMap<u64, Vec<Attractor>> = BTreeMap::new();
    for r in &rows {
        assert_eq!(r[h["kind"]], "periodic", "every start settles: {r:?}");
        at.entry(f(r, &h, "omega_drive").to_bits())
            .or_default()
            .push((
                r[h["attractor"]].clone(),
                f(r, &h, "amplitude"),
                f(r, &h, "fraction"),
                f(r, &h, "fraction_err"),
                r[h["born"]] == "true",
                r[h["died"]] == "true",
            ));
    }
    assert_eq!(at.len(), 10);
    let (mut resonant_id, mut low_id) = (None, None);
    for (bits, list) in &at {
        let w = f64::from_bits(*bits);
        let want = if w > lo && w < hi { 2 } else { 1 };
        assert_eq!(list.len(), want, "Ω = {w}: {list:?}");
        let total: f64 = list.iter().map(|a| a.2).sum();
        assert!((total - 1.0).abs() < 1e-12);
        for a in list {
            // Resonant: A > 2 (the exact orbits have A ≈ 0.3–1.2 and 2.7–5.1 here).
            let slot = if a.1 > 2.0 {
                &mut resonant_id
            } else {
                &mut low_id
            };
            match slot {
                None => *slot = Some(a.0.clone()),
                Some(id) => assert_eq!(*id, a.0, "Ω = {w}: a branch changed its id"),
            }
            assert_eq!(a.4, a.1 < 2.0 && w > lo && w - 0.1 < lo, "born at Ω = {w}");
            assert_eq!(a.5, a.1 > 2.0 && w < hi && w + 0.1 > hi, "died at Ω = {w}");
        }
    }
    assert_ne!(resonant_id, low_id);

    // A direct grid at each Ω: fractions within 3 standard errors of the sample's.
    let mut g = vec!["sweep"];
    g.extend(base);
    g.extend(["--x0=-8:8:64", "--v0=-16:16:64", "-o", "grid.csv"]);
    ok(d, &g);
    let (hg, grid) = csv_table(&std::fs::read_to_string(d.join("grid.csv")).unwrap());
    let mut count: BTreeMap<u64, (usize, usize)> = BTreeMap::new();
    for r in &grid {
        let e = count.entry(f(r, &hg, "omega_drive").to_bits()).or_default();
        e.1 += 1;
        e.0 += (f(r, &hg, "amplitude") > 2.0) as usize;
    }
    for (bits, list) in &at {
        let (n_res, n) = count[bits];
        let fg = n_res as f64 / n as f64;
        let (fs, se) = list
            .iter()
            .find(|a| a.1 > 2.0)
            .map_or((0.0, 0.0), |a| (a.2, a.3));
        eprintln!(
            "Ω = {:.2}: resonant {fs:.3} ± {se:.3}, grid {fg:.3}",
            f64::from_bits(*bits)
        );
        assert!(
            (fs - fg).abs() <= 3.0 * se.max(0.5 / n as f64),
            "Ω = {}: {fs} ± {se} vs the grid's {fg}",
            f64::from_bits(*bits)
        );
    }

    // Tipping: each basin's shares add to 1; past the upper fold the resonant basin tips to the low state.
    let (ht, tip) = csv_table(&std::fs::read_to_string(d.join("tip.csv")).unwrap());
    let mut sums: BTreeMap<(String, String), f64> = BTreeMap::new();
    for r in &tip {
        *sums
            .entry((r[ht["from_omega_drive"]].clone(), r[ht["from"]].clone()))
            .or_default() += f(r, &ht, "probability");
    }
    assert!(sums.values().all(|s| (s - 1.0).abs() < 1e-12), "{sums:?}");
    let past: Vec<&Vec<String>> = tip
        .iter()
        .filter(|r| {
            let a = f(r, &ht, "from_omega_drive");
            a < hi
                && f(r, &ht, "to_omega_drive") > hi
                && Some(&r[ht["from"]]) == resonant_id.as_ref()
        })
        .collect();
    assert_eq!(past.len(), 1, "{past:?}");
    assert_eq!(Some(&past[0][ht["to"]]), low_id.as_ref());
    assert_eq!(f(past[0], &ht, "probability"), 1.0);
}

#[test]
fn bad_continuation_input_is_one_sentence_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = [
        "basins",
        "continue",
        "--model",
        "forced",
        "--x0=-8,8",
        "--quiet",
    ];
    for (extra, needle) in [
        (
            vec!["--param", "omega", "--omega", "1.7"],
            "at least two values",
        ),
        (
            vec!["--param", "x0", "--omega", "1.5,1.7"],
            "must name a parameter",
        ),
        (
            vec!["--param", "omega", "--omega", "1.5,1.7", "--f0", "1,2"],
            "'1,2' for --f0: basins continue follows one parameter (--param omega_drive); give the others one value",
        ),
        (
            vec!["--param", "omega", "--omega", "1.5,1.7", "--seeds", "0"],
            "--seeds",
        ),
        (
            vec![
                "--param",
                "omega",
                "--omega",
                "1.5,1.7",
                "--shock-refine",
                "2",
            ],
            "give --shock D",
        ),
        (
            vec![
                "--param",
                "omega",
                "--omega",
                "1.5,1.7",
                "--shock",
                "8",
                "--shock-refine",
                "21",
            ],
            "from 0 to 20",
        ),
        (
            vec!["--param", "omega", "--omega", "1.5,1.7", "--ramp", "omega"],
            "--ramp",
        ),
        (
            vec!["--param", "omega", "--omega", "1.5,1.7", "--overlay", "hb"],
            "give --overlay periodic",
        ),
        (
            vec!["--param", "omega", "--omega", "1.5,1.7", "--t-basin", "0"],
            "0 < t-basin",
        ),
        (
            vec![
                "--param",
                "omega",
                "--omega",
                "1.5,1.7",
                "--conv-tol",
                "1e-4",
            ],
            "give --t-basin",
        ),
        (
            vec![
                "--param",
                "omega",
                "--omega",
                "1.5,1.7",
                "--match-threshold",
                "2",
            ],
            "0 < threshold ≤ 1",
        ),
        (
            vec!["--param", "omega", "--omega", "1.5,1.7", "--shock", "2"],
            "from 4 to 4096",
        ),
        (
            vec![
                "--param",
                "omega",
                "--omega",
                "1.5,1.7",
                "--shock-eps",
                "1e-3",
            ],
            "give --shock D",
        ),
    ] {
        let mut a = base.to_vec();
        a.extend(&extra);
        a.extend(["-o", "out.csv", "--plot", "p", "--tipping", "t.csv"]);
        common::assert_bad(d, &a, needle, &["out.csv", "p.png", "p.svg", "t.csv"]);
    }
}

#[test]
fn convergence_times_follow_the_floquet_decay_rate() {
    // Near an attractor the distance falls as e^{−λt}, λ = −ln|μ|·Ω/2π from its Floquet
    // multipliers; so tightening the tolerance tenfold adds ln 10 / λ to every convergence time.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run_tol = |tol: &str, t_basin: &str, out: &str| {
        ok(
            d,
            &[
                "basins",
                "continue",
                "--param",
                "omega",
                "--model",
                "forced",
                "--omega",
                "1.5,1.7",
                "--x0=-8,8",
                "--v0=-16,16",
                "--sample",
                "sobol:1024",
                "--t-end",
                "600",
                "--quiet",
                "--backend",
                "cpu",
                "--t-basin",
                t_basin,
                "--conv-tol",
                tol,
                "-o",
                out,
            ],
        );
        csv_table(&std::fs::read_to_string(d.join(out)).unwrap())
    };
    let (h3, r3) = run_tol("1e-3", "600", "c3.csv");
    let (h4, r4) = run_tol("1e-4", "50", "c4.csv");
    let (hp, orbits) = csv_table(&ok(
        d,
        &[
            "analyze", "periodic", "--model", "forced", "--omega", "1.5,1.7",
        ],
    ));
    assert_eq!(r3.len(), 4);
    for (a, b) in r3.iter().zip(&r4) {
        let w = f(a, &h3, "omega_drive");
        let amp = f(a, &h3, "amplitude");
        let orbit = orbits
            .iter()
            .find(|o| {
                (f(o, &hp, "omega_drive") - w).abs() < 1e-12
                    && o[hp["stable"]] == "true"
                    && (f(o, &hp, "amplitude") - amp).abs() < 1e-4
            })
            .expect("the attractor is a stable exact orbit");
        let lambda = -f(orbit, &hp, "floquet_max").ln() * w / (2.0 * std::f64::consts::PI);
        let gap = f(b, &h4, "t_conv_median") - f(a, &h3, "t_conv_median");
        let want = 10f64.ln() / lambda;
        eprintln!(
            "Ω = {w}, A = {amp:.4}: λ = {lambda:.5}, median gap {gap:.2} vs ln 10/λ = {want:.2}"
        );
        assert!((gap / want - 1.0).abs() < 0.15, "{gap} vs {want}");
        // Finite-time basin stability: the whole basin by t-end, none by t = 50.
        assert_eq!(f(a, &h3, "basin_stability_t"), f(a, &h3, "fraction"));
        assert_eq!(f(b, &h4, "basin_stability_t"), 0.0);
        assert!(f(a, &h3, "t_conv_max") >= f(a, &h3, "t_conv_median"));
    }
}

/// The section ring keeps a trajectory's last 1024 crossings. At t-end 9000 (about 2,400
/// crossings at Ω = 1.7) every start converges (t ≈ 150) within crossings the ring dropped, so
/// its time was only an upper bound (the first kept crossing's, t ≈ 5200); `basins continue`
/// reruns such starts, stopped ever earlier, until it finds them. The times must then be those of
/// a run to t-end 600, which keeps every crossing; on the GPU too, in f32, whose one-period rates
/// are too noisy at such times for Ω = 1.7 to count as settled: there Ω = 1.4 and 1.5 to t-end
/// 6000 (about 1,400 crossings).
#[test]
fn convergence_times_do_not_depend_on_how_long_the_run_is() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |omegas: &str, t_end: &str, backend: &[&str], out: &str| {
        let mut a = vec![
            "basins",
            "continue",
            "--param",
            "omega",
            "--model",
            "forced",
            "--omega",
            omegas,
            "--x0=-8,8",
            "--v0=-16,16",
            "--sample",
            "sobol:32",
            "--t-end",
            t_end,
            "--quiet",
            "--t-basin",
            "150",
            "-o",
            out,
        ];
        a.extend(backend);
        ok(d, &a);
        csv_table(&std::fs::read_to_string(d.join(out)).unwrap())
    };
    let mut cases = vec![(
        "1.5,1.7",
        "9000",
        vec!["--backend", "cpu", "--precision", "f64"],
    )];
    if common::gpu_or_skip("convergence_times_do_not_depend_on_how_long_the_run_is").is_some() {
        cases.push(("1.4,1.5", "6000", vec!["--backend", "gpu"]));
    }
    for (omegas, t_end, backend) in cases {
        let (hs, short) = run(omegas, "600", &backend, "short.csv");
        let (hl, long) = run(omegas, t_end, &backend, "long.csv");
        assert_eq!(short.len(), 4, "{backend:?}: {short:?}");
        assert_eq!(long.len(), 4, "{backend:?}: {long:?}");
        for (s, l) in short.iter().zip(&long) {
            assert_eq!(s[hs["kind"]], "periodic");
            for c in [
                "t_conv_mean",
                "t_conv_median",
                "t_conv_max",
                "basin_stability_t",
            ] {
                let (a, b) = (f(s, &hs, c), f(l, &hl, c));
                assert!(a < 200.0, "{c} {a}");
                assert!(
                    (a - b).abs() <= 1e-9 * a,
                    "{backend:?} Ω {}: {c} {a} vs {b}",
                    s[hs["omega_drive"]]
                );
            }
        }
    }
}

/// `--shock` kicks a member's final state run on to the drive's phase zero (t-end = 600 is not a
/// whole number of periods): the exact orbit's state there, which `analyze shock` kicks from
/// fresh starts, so the two must agree. Along the band the resonant state's shock falls towards
/// the upper fold (where its saddle meets it).
#[test]
fn the_continued_shock_is_analyze_shocks_and_vanishes_towards_the_fold() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let omega = 1.7f64;
    let common = [
        "--model",
        "forced",
        "--x0=-8:8:8",
        "--v0=-16:16:8",
        "--precision",
        "f64",
        "--t-end",
        "600",
        "--quiet",
    ];
    let mut c = vec![
        "basins", "continue", "--param", "omega", "--omega", "1.7,1.7",
    ];
    c.extend(common);
    c.extend(["--shock", "32", "--shock-eps", "1e-3"]);
    let (hc, cont) = csv_table(&ok(d, &c));
    let mut s = vec![
        "analyze",
        "shock",
        "--omega",
        "1.7",
        "--directions",
        "32",
        "--eps",
        "1e-3",
    ];
    s.extend(common);
    let (hs, shock) = csv_table(&ok(d, &s));
    assert_eq!(shock.len(), 2);
    // The continued row of the attractor with amplitude `a` at Ω, and its shock.
    let continued = |rows: &[Vec<String>], h: &std::collections::HashMap<String, usize>, a: f64| {
        let m = rows
            .iter()
            .find(|q| {
                f(q, h, "omega_drive") == omega && (f(q, h, "amplitude") / a - 1.0).abs() < 1e-3
            })
            .expect("the attractor is continued");
        f(m, h, "min_shock")
    };
    for r in &shock {
        let a = f(r, &hs, "amplitude");
        let (sc, ss) = (continued(&cont, &hc, a), f(r, &hs, "min_shock"));
        eprintln!("A = {a:.4}: continue {sc:.5}, analyze shock {ss:.5}");
        assert!((sc - ss).abs() <= 2e-3, "{sc} vs {ss}");
    }
    // Refined (8 directions and 4 rounds) the two agree too, and lie at or below 32 directions'.
    c.truncate(c.len() - 4);
    c.extend(["--shock", "8", "--shock-eps", "1e-3", "--shock-refine", "4"]);
    let (hr, refined) = csv_table(&ok(d, &c));
    s.extend(["--refine", "4"]);
    s[5] = "8";
    let (hsr, shock_r) = csv_table(&ok(d, &s));
    for (r, r32) in shock_r.iter().zip(&shock) {
        let a = f(r, &hsr, "amplitude");
        let (sc, ss) = (continued(&refined, &hr, a), f(r, &hsr, "min_shock"));
        eprintln!("A = {a:.4}, refined: continue {sc:.5}, analyze shock {ss:.5}");
        assert!((sc - ss).abs() <= 2e-3, "{sc} vs {ss}");
        assert!(ss <= f(r32, &hs, "min_shock") + 1e-3);
    }
    // Towards the upper fold (1.930621) the resonant state's shock falls.
    let c = vec![
        "basins",
        "continue",
        "--param",
        "omega",
        "--model",
        "forced",
        "--omega",
        "1.7,1.8,1.9,1.925",
        "--x0=-8:8:8",
        "--v0=-16:16:8",
        "--t-end",
        "600",
        "--shock",
        "16",
        "--shock-eps",
        "1e-3",
        "--quiet",
    ];
    let (h, rows) = csv_table(&ok(d, &c));
    let res: Vec<f64> = rows
        .iter()
        .filter(|r| r[h["kind"]] == "periodic" && f(r, &h, "amplitude") > 2.0)
        .map(|r| f(r, &h, "min_shock"))
        .collect();
    eprintln!("resonant shock towards the fold: {res:?}");
    assert_eq!(res.len(), 4);
    assert!(res.windows(2).all(|w| w[1] < w[0]), "{res:?}");
    assert!(res[3] < 0.25 * res[0], "{res:?}");
}
