//! `analyze attractors` on real sweeps, through the binary: the attractors found in a grid of
//! initial conditions are exactly the stable exact periodic orbits (`analyze periodic`), in the
//! bistable forced Duffing oscillator and in the coupled model's plateau/island window; the
//! labels file and the basin map; each attractor's recorded start, rerun with `sweep --points`,
//! reaches it; bad input (one sentence, exit code 2, no output file).

use std::collections::HashMap;
use std::path::Path;

mod common;
use common::run_bin as run;

use common::run_ok as ok;

use common::assert_bad as bad;

use common::csv_table as table;

fn f(row: &[String], h: &HashMap<String, usize>, c: &str) -> f64 {
    row[h[c]].parse().unwrap_or(f64::NAN)
}

/// The exact periodic orbits at one parameter value: (amplitude, amplitude2, stable).
fn exact_orbits(dir: &Path, args: &[&str], col: &str, at: f64) -> Vec<(f64, f64, bool)> {
    let text = ok(dir, args);
    let (h, rows) = table(&text);
    rows.iter()
        .filter(|r| (f(r, &h, col) - at).abs() < 1e-12)
        .map(|r| {
            (
                f(r, &h, "amplitude"),
                f(r, &h, "amplitude2"),
                r[h["stable"]] == "true",
            )
        })
        .collect()
}

/// Checks that the periodic attractors are exactly the stable orbits (by amplitude, within
/// `rtol`), and the fractions add up to 1.
fn assert_attractors_are_the_stable_orbits(
    summary: &str,
    orbits: &[(f64, f64, bool)],
    rtol: f64,
) -> Vec<f64> {
    let (h, rows) = table(summary);
    let total: f64 = rows.iter().map(|r| f(r, &h, "fraction")).sum();
    assert!((total - 1.0).abs() < 1e-12, "fractions sum to {total}");
    let periodic: Vec<&Vec<String>> = rows.iter().filter(|r| r[h["kind"]] == "periodic").collect();
    let stable: Vec<&(f64, f64, bool)> = orbits.iter().filter(|o| o.2).collect();
    assert_eq!(
        periodic.len(),
        stable.len(),
        "attractors {summary}\nexact orbits {orbits:?}"
    );
    let mut amps = Vec::new();
    for r in &periodic {
        let a = f(r, &h, "amplitude");
        let near = orbits
            .iter()
            .min_by(|x, y| (x.0 - a).abs().total_cmp(&(y.0 - a).abs()))
            .unwrap();
        assert!(
            near.2,
            "attractor A = {a} is nearest to an unstable orbit {near:?}"
        );
        assert!(
            (near.0 - a).abs() <= rtol * near.0,
            "attractor A = {a}, exact {}",
            near.0
        );
        if near.1.is_finite() {
            let a2 = f(r, &h, "amplitude2");
            assert!(
                (near.1 - a2).abs() <= rtol * near.1,
                "A2 {a2} vs {}",
                near.1
            );
        }
        assert!(f(r, &h, "spread") < 1e-3);
        amps.push(a);
    }
    amps
}

#[test]
fn bistable_forced_duffing_has_two_basins_on_the_stable_orbits() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(
        p,
        &[
            "sweep",
            "--model",
            "forced",
            "--omega",
            "1.7",
            "--x0=-8:8:16",
            "--v0=-16:16:16",
            "--t-end",
            "600",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "b.csv",
        ],
    );
    let summary = ok(
        p,
        &[
            "analyze",
            "attractors",
            "b.csv",
            "--labels",
            "lab.csv",
            "--plot",
            "map",
            "-o",
            "s.csv",
        ],
    );
    assert!(summary.is_empty());
    let note = run(p, &["analyze", "attractors", "b.csv", "-o", "s2.csv"]);
    let note = String::from_utf8_lossy(&note.stderr);
    assert!(
        note.contains("256 trajectories, 1 parameter sets, 2 attractors (1 sets with several)"),
        "{note}"
    );
    let quiet = run(
        p,
        &["analyze", "attractors", "b.csv", "-o", "s3.csv", "--quiet"],
    );
    assert!(quiet.stderr.is_empty());
    let summary = std::fs::read_to_string(p.join("s.csv")).unwrap();
    let orbits = exact_orbits(
        p,
        &[
            "analyze", "periodic", "--model", "forced", "--omega", "1.7", "--quiet",
        ],
        "omega_drive",
        1.7,
    );
    assert_eq!(orbits.iter().filter(|o| o.2).count(), 2, "{orbits:?}");
    let amps = assert_attractors_are_the_stable_orbits(&summary, &orbits, 1e-5);
    assert!(amps[0] < 1.0 && amps[1] > 4.0, "ids by amplitude: {amps:?}");
    // Labels: the input rows in order, each with the id of the attractor its amplitude is at.
    let (hi, input) = table(&std::fs::read_to_string(p.join("b.csv")).unwrap());
    let (hl, lab) = table(&std::fs::read_to_string(p.join("lab.csv")).unwrap());
    assert_eq!(lab.len(), input.len());
    assert_eq!(hl.len(), hi.len() + 1);
    for (a, b) in input.iter().zip(&lab) {
        assert_eq!(&b[..a.len()], &a[..]);
        let id: usize = b[hl["attractor"]].parse().unwrap();
        if a[hi["status"]] == "ok" {
            let amp = f(a, &hi, "amplitude");
            assert!((amp - amps[id - 1]).abs() < 1e-4 * amps[id - 1]);
        } else {
            assert_eq!(id, 0);
        }
    }
    // Each attractor's recorded start, run again through --points, reaches that attractor.
    ok(
        p,
        &[
            "sweep",
            "--model",
            "forced",
            "--points",
            "s.csv",
            "--t-end",
            "600",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "again.csv",
        ],
    );
    let (ha, again) = table(&std::fs::read_to_string(p.join("again.csv")).unwrap());
    assert_eq!(again.len(), amps.len());
    for (r, a) in again.iter().zip(&amps) {
        assert_eq!(r[ha["status"]], "ok");
        assert!(
            (f(r, &ha, "amplitude") - a).abs() < 1e-5 * a,
            "{r:?} vs {a}"
        );
    }
    for ext in ["png", "svg"] {
        assert!(
            std::fs::metadata(p.join(format!("map.{ext}")))
                .unwrap()
                .len()
                > 1000
        );
    }
    assert_eq!(
        duffsweep::output::plot::png_size(&p.join("map.png")),
        Some((720, 690))
    );
}

#[test]
fn coupled_plateau_and_island_basins_are_the_stable_orbits() {
    // φ0 = 0.7, Fig. 4 set: the plateau (Ω ≈ ω2) and the island are both stable; x2 started
    // excited reaches the plateau, x2 at rest the island.
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(
        p,
        &[
            "sweep",
            "--model",
            "coupled",
            "--phi0",
            "0.7",
            "--x0",
            "0:16:4",
            "--x2-0=-2000:2000:5",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "c.csv",
        ],
    );
    let summary = ok(p, &["analyze", "attractors", "c.csv"]);
    let orbits = exact_orbits(
        p,
        &[
            "analyze", "periodic", "--model", "coupled", "--phi0", "0.7", "--quiet",
        ],
        "phi0",
        0.7,
    );
    assert_eq!(orbits.len(), 3, "{orbits:?}");
    let amps = assert_attractors_are_the_stable_orbits(&summary, &orbits, 1e-5);
    assert_eq!(amps.len(), 2);
}

#[test]
fn attractors_seed_the_exact_orbits_harmonic_balance_misses() {
    // Forced, f0 = 10, Ω = 0.4: two stable orbits, one of them on a superharmonic branch with no
    // harmonic-balance root near it; `analyze periodic` at this single value finds it only
    // from the sweep's attractors.
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(
        p,
        &[
            "sweep",
            "--model",
            "forced",
            "--f0",
            "10",
            "--omega",
            "0.4",
            "--x0=-10:10:12",
            "--v0=-10:10:12",
            "--t-end",
            "1500",
            "--t-measure",
            "300",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "s.csv",
        ],
    );
    ok(p, &["analyze", "attractors", "s.csv", "-o", "att.csv"]);
    let base = [
        "analyze", "periodic", "--model", "forced", "--f0", "10", "--omega", "0.4", "--quiet",
    ];
    let plain = exact_orbits(p, &base, "omega_drive", 0.4);
    assert_eq!(plain.len(), 1, "{plain:?}");
    let mut seeded_args = base.to_vec();
    seeded_args.extend_from_slice(&["--seeds", "att.csv"]);
    let seeded = exact_orbits(p, &seeded_args, "omega_drive", 0.4);
    assert_eq!(seeded.len(), 2, "{seeded:?}");
    let att = std::fs::read_to_string(p.join("att.csv")).unwrap();
    let amps = assert_attractors_are_the_stable_orbits(&att, &seeded, 1e-5);
    assert_eq!(amps.len(), 2);
    // --seeds belongs to periodic, and needs the model's columns.
    std::fs::write(p.join("other.csv"), "a,b\n1,2\n").unwrap();
    for (args, needle) in [
        (
            vec![
                "analyze", "hb", "--model", "forced", "--omega", "0.4", "--seeds", "att.csv",
            ],
            "--seeds",
        ),
        (
            vec![
                "analyze",
                "periodic",
                "--seeds",
                "other.csv",
                "--phi0",
                "0.5",
            ],
            "no 'phi0' column",
        ),
    ] {
        bad(p, &args, needle, &[]);
    }
}

#[test]
fn bifurcation_diagram_shows_the_bistable_band_between_the_folds() {
    // Forced, Fig. 2 set: two attractors exactly where the response has three branches (HB folds
    // 1.3642 and 1.9245), one elsewhere.
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(
        p,
        &[
            "sweep",
            "--model",
            "forced",
            "--omega",
            "1:2.2:25",
            "--x0=-6:6:6",
            "--v0=-10:10:6",
            "--t-end",
            "600",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "b.csv",
        ],
    );
    ok(
        p,
        &[
            "analyze",
            "attractors",
            "b.csv",
            "--plot",
            "bif",
            "--diagram",
            "omega_drive",
            "-o",
            "a.csv",
        ],
    );
    let (h, rows) = table(&std::fs::read_to_string(p.join("a.csv")).unwrap());
    let mut count: std::collections::BTreeMap<String, usize> = Default::default();
    for r in rows.iter().filter(|r| r[h["kind"]] == "periodic") {
        *count.entry(r[h["omega_drive"]].clone()).or_default() += 1;
    }
    assert_eq!(count.len(), 25);
    for (w, n) in &count {
        let w: f64 = w.parse().unwrap();
        if w > 1.3642 + 0.06 && w < 1.9245 - 0.06 {
            assert_eq!(*n, 2, "Ω = {w} inside the band");
        } else if !(1.3642..=1.9245).contains(&w) {
            assert_eq!(*n, 1, "Ω = {w} outside the band");
        }
    }
    assert_eq!(
        duffsweep::output::plot::png_size(&p.join("bif.png")),
        Some((1120, 550))
    );
    // A diagram needs --plot, no --map, a parameter column, and one parameter varying.
    ok(
        p,
        &[
            "sweep",
            "--model",
            "forced",
            "--omega",
            "1.5,1.6",
            "--f0",
            "1,1.1",
            "--t-end",
            "200",
            "--t-measure",
            "60",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "two.csv",
        ],
    );
    for (args, needle) in [
        (vec!["b.csv", "--diagram", "omega_drive"], "--plot"),
        (
            vec![
                "b.csv",
                "--plot",
                "m",
                "--diagram",
                "omega_drive",
                "--map",
                "x0,v0",
            ],
            "one of them",
        ),
        (
            vec!["b.csv", "--plot", "m", "--diagram", "x0"],
            "parameter column",
        ),
        (
            vec!["two.csv", "--plot", "m", "--diagram", "omega_drive"],
            "also differ in f0",
        ),
    ] {
        let mut all = vec!["analyze", "attractors"];
        all.extend_from_slice(&args);
        bad(p, &all, needle, &["m.png", "m.svg"]);
    }
}

#[test]
fn bad_input_gets_one_sentence_exit_2_and_no_output() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(
        p,
        &[
            "sweep",
            "--model",
            "forced",
            "--omega",
            "1.7,2",
            "--x0",
            "1,2",
            "--t-end",
            "100",
            "--t-measure",
            "60",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "b.csv",
        ],
    );
    std::fs::write(p.join("other.csv"), "a,b\n1,2\n").unwrap();
    let cases: [(&[&str], &str); 7] = [
        (&["b.csv", "--tol", "0"], "--tol"),
        (&["b.csv", "--tol", "0.5"], "--tol"),
        (&["missing.csv"], "cannot be read"),
        (&["other.csv"], "no 'phi0' column"),
        (&["b.csv", "--map", "x0,v0"], "--map"),
        (&["b.csv", "--plot", "m", "--map", "x0,x0"], "--map"),
        // Only x0 varies in b.csv: the default map has no second column.
        (&["b.csv", "--plot", "m"], "--plot"),
    ];
    for (args, needle) in cases {
        let mut all = vec!["analyze", "attractors"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["-o", "out.csv"]);
        bad(p, &all, needle, &["out.csv", "m.png", "m.svg"]);
    }
}
