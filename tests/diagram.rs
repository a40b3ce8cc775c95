//! `duffsweep diagram` and the section flags from the command line: the files a diagram writes
//! (PNG, sidecar, counts) and that they agree with each other and with the run's size; a ramp's
//! two layers; bad input (exit 2, one sentence naming the flag, no file).

mod common;

use common::run_bin as run;
use std::path::Path;

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn ok(dir: &Path, args: &[&str]) {
    let o = run(dir, args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The double well over f0 = 0.2…0.3 (the period doubling) with λ, on the CPU, to d.png and
/// its counts; the sections are the caller's.
const DOUBLE_WELL: &str = "diagram --model forced --alpha=-1 --beta 1 --q-inv 0.3 --omega 1.2 \
     --f0 0.2:0.3:40 --x0=-1,1 --t-end 600 --lyapunov --param f0 --bins 200,120 --backend cpu \
     -o d.png --counts d-counts.csv";

#[test]
fn a_diagram_writes_its_image_sidecar_and_counts_which_agree() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    // The double well over the period doubling: 40 values × 2 starts × 32 sections, and λ.
    ok(p, &args_with(DOUBLE_WELL, &["--sections", "32", "--quiet"]));
    assert_eq!(files(p), ["d-counts.csv", "d.png", "d.png.json"]);
    let size = duffsweep::output::plot::png_size(&p.join("d.png")).unwrap();
    assert!(size.0 > 200 && size.1 > 120 + 120, "{size:?}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("d.png.json")).unwrap()).unwrap();
    let layers = meta["layers"].as_array().unwrap();
    assert_eq!(layers[0]["name"], "all");
    assert_eq!(layers[0]["points"], 40 * 2 * 32);
    assert_eq!(layers[0]["outside"], 0);
    assert_eq!(layers[1]["name"], "lyapunov");
    assert_eq!(layers[1]["points"], 40 * 2);
    // The counts file holds every point of every layer.
    let mut r = csv::Reader::from_path(p.join("d-counts.csv")).unwrap();
    assert_eq!(r.headers().unwrap(), vec!["layer", "f0", "y", "count"]);
    let mut sums = std::collections::BTreeMap::<String, u64>::new();
    for rec in r.records() {
        let rec = rec.unwrap();
        *sums.entry(rec[0].to_string()).or_default() += rec[3].parse::<u64>().unwrap();
        let y: f64 = rec[2].parse().unwrap();
        let yr = if &rec[0] == "all" {
            &meta["y_range"]
        } else {
            &meta["lyapunov_range"]
        };
        let lo = yr[0].as_f64().expect("both panels' ranges in the sidecar");
        assert!(y >= lo && y <= yr[1].as_f64().unwrap(), "{y} outside {yr}");
    }
    assert_eq!(sums["all"], 40 * 2 * 32);
    assert_eq!(sums["lyapunov"], 40 * 2);
}

#[test]
fn the_lyapunov_panel_takes_a_given_range() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    // The double well's exponents over f0 = 0.2…0.3 run from about −0.15 to 0: a range that cuts
    // the lower half off keeps its bounds (not cropped to the drawn rows), counts the rest as
    // outside, and says so.
    let args = args_with(
        DOUBLE_WELL,
        &["--sections", "8", "--lyapunov-range=-0.08:0.02"],
    );
    let o = run(p, &args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("d.png.json")).unwrap()).unwrap();
    assert_eq!(meta["lyapunov_range"], serde_json::json!([-0.08, 0.02]));
    let lyap = &meta["layers"][1];
    assert_eq!(lyap["name"], "lyapunov");
    assert_eq!(lyap["points"], 40 * 2);
    let outside = lyap["outside"].as_u64().unwrap();
    let mut inside = 0;
    let mut r = csv::Reader::from_path(p.join("d-counts.csv")).unwrap();
    for rec in r.records() {
        let rec = rec.unwrap();
        if &rec[0] == "lyapunov" {
            let y: f64 = rec[2].parse().unwrap();
            assert!((-0.08..=0.02).contains(&y), "{y}");
            inside += rec[3].parse::<u64>().unwrap();
        }
    }
    assert!(
        outside > 0 && inside > 0,
        "inside {inside}, outside {outside}"
    );
    assert_eq!(inside + outside, 40 * 2);
    assert!(
        err.contains("fell outside the Lyapunov range [-0.08, 0.02]"),
        "{err}"
    );
}

#[test]
fn a_ramped_diagram_has_an_up_and_a_down_layer() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(
        p,
        &[
            "diagram",
            "--model",
            "forced",
            "--param",
            "omega_drive",
            "--omega",
            "1:2.2:30",
            "--x0",
            "0.5",
            "--ramp",
            "omega",
            "--t-end",
            "300",
            "--var",
            "amplitude",
            "--bins",
            "100,80",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "r.png",
        ],
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("r.png.json")).unwrap()).unwrap();
    let names: Vec<&str> = meta["layers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["up", "down"]);
    for l in meta["layers"].as_array().unwrap() {
        assert_eq!(l["points"], 30);
    }
}

/// The words of `base` followed by `extra`.
fn args_with(base: &'static str, extra: &[&'static str]) -> Vec<&'static str> {
    base.split(' ').chain(extra.iter().copied()).collect()
}

/// The command fails with exit 2, names `flag`, and writes nothing.
fn rejected(args: &[&str], flag: &str) {
    let d = tempfile::tempdir().unwrap();
    let o = run(d.path(), args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(flag), "{args:?} should name {flag}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
    assert!(
        files(d.path()).is_empty(),
        "{args:?} left {:?}",
        files(d.path())
    );
}

#[test]
fn bad_diagram_and_section_input_is_refused() {
    let with = |extra: &[&'static str]| {
        args_with("diagram --model forced --omega 1.2 --f0 0.2:0.3:4", extra)
    };
    rejected(&with(&["--param", "f0", "-o", "d.csv"]), "--output");
    rejected(&with(&["--param", "f0"]), "--output");
    rejected(&with(&["--param", "q_inv", "-o", "d.png"]), "--param");
    rejected(&with(&["--param", "nonsense", "-o", "d.png"]), "--param");
    rejected(&with(&["--param", "phi0", "-o", "d.png"]), "--param");
    rejected(
        &with(&["--param", "f0", "--var", "x2", "-o", "d.png"]),
        "--var",
    );
    rejected(
        &with(&["--param", "f0", "--var", "y", "-o", "d.png"]),
        "--var",
    );
    rejected(
        &with(&["--param", "f0", "--bins", "10,10", "-o", "d.png"]),
        "--bins",
    );
    rejected(
        &with(&["--param", "f0", "--y-range", "1:0", "-o", "d.png"]),
        "--y-range",
    );
    // The Lyapunov panel's range: malformed, or without the exponents to draw.
    rejected(
        &with(&[
            "--param",
            "f0",
            "--lyapunov",
            "--lyapunov-range",
            "0.1",
            "-o",
            "d.png",
        ]),
        "--lyapunov-range",
    );
    rejected(
        &with(&["--param", "f0", "--lyapunov-range", "-1:1", "-o", "d.png"]),
        "--lyapunov-range",
    );
    rejected(
        &with(&[
            "--param",
            "f0",
            "--var",
            "amplitude",
            "--sections",
            "8",
            "-o",
            "d.png",
        ]),
        "--sections",
    );
    let sweep = |extra: &[&'static str]| -> Vec<&'static str> {
        ["sweep", "--model", "forced", "--omega", "1.2"]
            .iter()
            .copied()
            .chain(extra.iter().copied())
            .collect()
    };
    rejected(&sweep(&["--sections", "0", "-o", "s.csv"]), "--sections");
    rejected(&sweep(&["--sections", "2000", "-o", "s.csv"]), "--sections");
    rejected(&sweep(&["--sections", "8"]), "--sections");
    rejected(
        &sweep(&["--sections-out", "x.csv", "-o", "s.csv"]),
        "--sections-out",
    );
    rejected(
        &sweep(&["--section-phase", "1", "-o", "s.csv"]),
        "--section-phase",
    );
    rejected(
        &sweep(&["--t-transient", "10", "-o", "s.csv"]),
        "--t-transient",
    );
    rejected(
        &sweep(&["--sections", "8", "--t-transient", "2000", "-o", "s.csv"]),
        "--t-transient",
    );
    rejected(
        &sweep(&["--lyapunov", "--t-transient=-1", "-o", "s.csv"]),
        "--t-transient",
    );
    rejected(&sweep(&["--alpha", "x", "-o", "s.csv"]), "--alpha");
    rejected(&["analyze", "hb", "--alpha=-1", "-o", "h.csv"], "--alpha");
    rejected(
        &[
            "analyze",
            "periodic",
            "--period-multiple",
            "2",
            "-o",
            "p.csv",
        ],
        "--period-multiple",
    );
}

/// The stable polylines' y at parameter `w` (every crossing of the polyline with that Ω).
fn curve_ys(curves: &[serde_json::Value], w: f64) -> Vec<f64> {
    let mut ys = Vec::new();
    for c in curves.iter().filter(|c| c["stable"] == true) {
        let p: Vec<(f64, f64)> = c["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|q| (q[0].as_f64().unwrap(), q[1].as_f64().unwrap()))
            .collect();
        for s in p.windows(2) {
            let (a, b) = (s[0], s[1]);
            if (a.0 - w) * (b.0 - w) <= 0.0 && a.0 != b.0 {
                ys.push(a.1 + (b.1 - a.1) * (w - a.0) / (b.0 - a.0));
            }
        }
    }
    ys
}

/// The overlay in `dir`'s d.png.json, and how many of the populated bins of c.csv (x column
/// `col`, 300 rows of bins) lie within `tol` bins of a stable curve: (overlay, near, all).
fn bins_on_stable(dir: &Path, col: &str, tol: f64) -> (serde_json::Value, usize, usize) {
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("d.png.json")).unwrap()).unwrap();
    let ov = meta["overlay"].clone();
    let curves = ov["curves"].as_array().unwrap();
    let r = |a: &str, k: usize| meta[a][k].as_f64().unwrap();
    let bin = (r("y_range", 1) - r("y_range", 0)) / 300.0;
    let text = std::fs::read_to_string(dir.join("c.csv")).unwrap();
    let (h, rows) = common::csv_table(&text);
    let mut near = 0;
    for row in &rows {
        // The counts' x has 10 digits; the curves end at the x range's ends exactly.
        let w = common::cell(row, &h, col).clamp(r("x_range", 0), r("x_range", 1));
        let y = common::cell(row, &h, "y");
        if curve_ys(curves, w)
            .iter()
            .any(|c| (c - y).abs() <= tol * bin)
        {
            near += 1;
        } else {
            eprintln!("{col} = {w}, y = {y} is on no stable curve");
        }
    }
    (ov, near, rows.len())
}

#[test]
fn the_periodic_overlay_runs_through_the_settled_section_points() {
    // Ω across the bistable band from 16 starts each: every settled section point lies on a
    // stable exact orbit's x at the section (phase 0 and 0.5π), within two bins; the unstable
    // middle branch is drawn too (dashed), and the picture has the overlay's red.
    for psi in ["0", "0.5pi"] {
        let d = tempfile::tempdir().unwrap();
        ok(
            d.path(),
            &[
                "diagram",
                "--quiet",
                "--backend",
                "cpu",
                "--model",
                "forced",
                "--param",
                "omega",
                "--omega",
                "1.0:2.2:25",
                "--x0=-8:8:4",
                "--v0=-16:16:4",
                "--t-end",
                "600",
                "--section-phase",
                psi,
                "--var",
                "x",
                "--bins",
                "400,300",
                "--overlay",
                "periodic",
                "--counts",
                "c.csv",
                "-o",
                "d.png",
            ],
        );
        let (ov, near, all) = bins_on_stable(d.path(), "omega_drive", 2.0);
        assert_eq!(ov["theory"], "periodic");
        assert!(ov["stable_runs"].as_u64().unwrap() >= 2, "{ov}");
        assert!(ov["unstable_runs"].as_u64().unwrap() >= 1, "{ov}");
        assert!(all > 25, "{all} bins");
        assert!(
            near as f64 >= 0.98 * all as f64,
            "ψ = {psi}: {near} of {all} populated bins lie on a stable exact orbit"
        );
        let img = image::open(d.path().join("d.png")).unwrap().to_rgb8();
        assert!(
            img.pixels().any(|p| p.0 == [215, 40, 40]),
            "no overlay colour in the PNG"
        );
    }
}

#[test]
fn under_phase_control_the_overlay_is_the_loop_stable_exact_orbits() {
    // Fig. 2 (self-sustained, one attractor per φ0; its amplitude, and x at the force's phase
    // π/2) and Fig. 4's plateau and island (coupled; x2 at phase 0): every settled value lies on
    // an exact orbit that the closed loop's multipliers call stable, within two bins; the coupled
    // branches have unstable runs too (the island's lower side, dashed).
    for (model, phi0, var, extra, min_unstable) in [
        (
            "self-sustained",
            "0.05pi:0.95pi:19",
            "amplitude",
            vec!["--x0", "0.5"],
            0u64,
        ),
        (
            "self-sustained",
            "0.05pi:0.95pi:19",
            "x",
            vec!["--x0", "0.5", "--section-phase", "0.5pi"],
            0,
        ),
        (
            "coupled",
            "0.6:0.8:5",
            "x2",
            vec!["--x0", "0:20:3", "--x2-0=-2500:2500:3"],
            1,
        ),
    ] {
        let d = tempfile::tempdir().unwrap();
        let mut a = vec![
            "diagram",
            "--quiet",
            "--backend",
            "cpu",
            "--model",
            model,
            "--param",
            "phi0",
            "--phi0",
            phi0,
            "--var",
            var,
            "--bins",
            "200,300",
            "--overlay",
            "periodic",
            "--counts",
            "c.csv",
            "-o",
            "d.png",
        ];
        a.extend(extra);
        ok(d.path(), &a);
        let (ov, near, all) = bins_on_stable(d.path(), "phi0", 2.0);
        assert!(ov["stable_runs"].as_u64().unwrap() >= 1, "{ov}");
        assert!(
            ov["unstable_runs"].as_u64().unwrap() >= min_unstable,
            "{model}: {ov}"
        );
        assert!(all >= 5, "{all} bins");
        assert!(
            near as f64 >= 0.98 * all as f64,
            "{model} {var}: {near} of {all} populated bins lie on a loop-stable exact orbit"
        );
    }
}

#[test]
fn under_phase_control_harmonic_balance_is_judged_by_the_loop() {
    // Fig. 4's plateau and island (x2 at phase 0) against harmonic balance: every settled value
    // lies on a branch the closed loop calls stable, within harmonic balance's own error (3 % of
    // the y range here, about 30 in x2, where its x2 is 10–25 off the exact orbits'); the
    // island's lower side is dashed.
    let d = tempfile::tempdir().unwrap();
    ok(
        d.path(),
        &[
            "diagram",
            "--quiet",
            "--backend",
            "cpu",
            "--model",
            "coupled",
            "--param",
            "phi0",
            "--phi0",
            "0.55:0.8:11",
            "--var",
            "x2",
            "--x0",
            "0:20:3",
            "--x2-0=-2500:2500:3",
            "--bins",
            "200,300",
            "--overlay",
            "hb",
            "--counts",
            "c.csv",
            "-o",
            "d.png",
        ],
    );
    let (ov, near, all) = bins_on_stable(d.path(), "phi0", 9.0);
    assert_eq!(ov["theory"], "hb");
    assert!(ov["unstable_runs"].as_u64().unwrap() >= 1, "{ov}");
    assert!(all >= 11, "{all} bins");
    assert_eq!(near, all, "populated bins off every loop-stable hb branch");
}

#[test]
fn overlay_input_is_checked() {
    let with = |extra: &[&'static str]| {
        args_with(
            "diagram --model forced --omega 1.2:1.8:4 --param omega -o d.png",
            extra,
        )
    };
    rejected(&with(&["--overlay", "nonsense"]), "--overlay");
    rejected(
        &with(&["--overlay", "periodic", "--f0", "1,2"]),
        "--overlay",
    );
    rejected(&with(&["--overlay", "hb", "--alpha", "-1"]), "--overlay");
    let loop_with = |extra: &[&'static str]| {
        args_with(
            "diagram --model self-sustained --phi0 0.1pi:0.9pi:4 --param phi0 -o d.png",
            extra,
        )
    };
    rejected(
        &loop_with(&["--overlay", "periodic", "--var", "amplitude", "--f0", "1,2"]),
        "--overlay",
    );
    rejected(
        &[
            "diagram",
            "--model",
            "forced",
            "--omega",
            "1.2",
            "--f0",
            "0.2:0.3:4",
            "--param",
            "f0",
            "--overlay",
            "periodic",
            "-o",
            "d.png",
        ],
        "--overlay",
    );
}

/// The sweep of `flags` in `n` Parquet shards under `dir/parts`, merged into
/// `dir/merged.parquet`.
fn sharded_and_merged(dir: &Path, flags: &str, n: usize) {
    std::fs::create_dir(dir.join("parts")).unwrap();
    for i in 0..n {
        let (s, o) = (format!("{i}/{n}"), format!("parts/part-{i}.parquet"));
        let mut a = vec!["sweep"];
        a.extend(flags.split(' '));
        a.extend(["--shard", &s, "-o", &o]);
        ok(dir, &a);
    }
    ok(dir, &["merge", "parts", "-o", "merged.parquet"]);
}

/// The output of `args` run in `dir`: exit code and stderr.
fn code(dir: &Path, args: &[&str]) -> (i32, String) {
    let o = run(dir, args);
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_diagram_from_a_merged_sweep_is_the_diagram_of_the_run() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let flags = "--model forced --omega 1:2.2:13 --x0 0,4 --t-end 300 --sections 8 --lyapunov --backend cpu --quiet";
    let draw = ["--param", "omega_drive", "--bins", "200,120"];
    let diagram = |extra: &[&'static str]| {
        let mut a = vec!["diagram"];
        a.extend(flags.split(' '));
        a.extend(draw);
        a.extend(extra);
        ok(p, &a);
    };
    diagram(&["-o", "direct.png", "--counts", "direct.csv"]);
    let y = ["--y-range", "-2:4"];
    diagram(&[&y[..], &["-o", "direct-y.png", "--counts", "direct-y.csv"]].concat());
    // The same sweep in three Parquet shards, merged into Parquet (every bit kept) and CSV.
    sharded_and_merged(p, flags, 3);
    ok(p, &["merge", "parts", "-o", "merged.csv"]);
    let from = |file: &'static str, extra: &[&'static str]| {
        let mut a = vec!["diagram", "--from", file, "--quiet"];
        a.extend(draw);
        a.extend(extra);
        ok(p, &a);
    };
    from(
        "merged.parquet",
        &["-o", "from.png", "--counts", "from.csv"],
    );
    from(
        "merged.csv",
        &[&y[..], &["-o", "from-y.png", "--counts", "from-y.csv"]].concat(),
    );
    let read = |f: &str| std::fs::read(p.join(f)).unwrap();
    // The same points in the same bins (the automatic y ranges included), the same picture;
    // from CSV (ten digits, which move an automatic range's last digits) the same section
    // points' bins with the y range given.
    assert_eq!(read("from.csv"), read("direct.csv"));
    assert_eq!(read("from.png"), read("direct.png"));
    let main_bins = |f: &str| {
        let t = String::from_utf8(read(f)).unwrap();
        t.lines()
            .filter(|l| l.starts_with("all,"))
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    assert_eq!(
        main_bins("from-y.csv").len(),
        main_bins("direct-y.csv").len()
    );
    assert!(!main_bins("direct-y.csv").is_empty());
    assert_eq!(main_bins("from-y.csv"), main_bins("direct-y.csv"));
    let meta: serde_json::Value = serde_json::from_slice(&read("from-y.png.json")).unwrap();
    assert_eq!(meta["from"]["file"], "merged.csv");
    assert_eq!(meta["from"]["sections_file"], "merged.sections.csv");
    assert_eq!(meta["layers"][0]["points"], 13 * 2 * 8);
    assert_eq!(meta["layers"][1]["points"], 13 * 2);
    assert_eq!(meta["config"]["model"], "forced");
    // One point per row for an observable.
    let mut amp = vec!["diagram", "--from", "merged.csv", "--var", "amplitude"];
    amp.extend(draw);
    amp.extend(["-o", "amp.png"]);
    // Without --quiet, one line says what is drawn.
    let (c, e) = code(p, &amp);
    assert_eq!(
        (c, e.trim_end()),
        (
            0,
            "duffsweep diagram: 26 rows from merged.csv drawn to amp.png"
        )
    );
    let meta: serde_json::Value = serde_json::from_slice(&read("amp.png.json")).unwrap();
    assert_eq!(meta["layers"][0]["points"], 13 * 2);
    assert!(meta["from"]["sections_file"].is_null(), "{meta}");
    // Bad input: exit 2, naming the flag or the file, and no file written.
    let refused = |extra: &[&str], what: &str| {
        let before = files(p);
        let mut a = vec!["diagram", "--param", "omega_drive", "-o", "bad.png"];
        a.extend(extra);
        let (c, e) = code(p, &a);
        assert_eq!(c, 2, "{extra:?}: {e}");
        assert!(e.contains(what), "{extra:?}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{e}");
        assert_eq!(files(p), before, "{extra:?}");
    };
    refused(&["--from", "merged.csv", "--dt", "0.02"], "--dt");
    refused(&["--from", "merged.csv", "--overlay", "hb"], "--overlay");
    refused(&["--from", "parts/part-0.parquet"], "shard");
    refused(&["--from", "nothing.csv"], "--from");
    refused(&["--from", "merged.csv", "--var", "x2"], "--var");
    // Rows without sections, and a sections file that is not the one the sidecar describes.
    ok(
        p,
        &[
            "sweep",
            "--model",
            "forced",
            "--omega",
            "1:2:5",
            "--t-end",
            "300",
            "--backend",
            "cpu",
            "--quiet",
            "-o",
            "plain.csv",
        ],
    );
    refused(&["--from", "plain.csv"], "--sections");
    // --lyapunov checks that the rows have exponents; diagram itself takes no shard.
    refused(
        &["--from", "plain.csv", "--var", "amplitude", "--lyapunov"],
        "Lyapunov",
    );
    refused(
        &[
            "--from",
            "plain.csv",
            "--var",
            "amplitude",
            "--lyapunov-range=-1:1",
        ],
        "--lyapunov-range",
    );
    let mut lyap = vec!["diagram", "--from", "merged.csv", "--lyapunov", "--quiet"];
    lyap.extend(draw);
    lyap.extend(["-o", "lyap.png"]);
    ok(p, &lyap);
    refused(
        &["--model", "forced", "--omega", "1:2:5", "--shard", "0/2"],
        "--shard",
    );
    let mut t = std::fs::read_to_string(p.join("merged.sections.csv")).unwrap();
    t.push_str("25,8,1,1,1,,\n");
    std::fs::write(p.join("merged.sections.csv"), t).unwrap();
    refused(&["--from", "merged.csv"], "sections file");
    // Without a print to check, the files' own order is checked as they are read: crossings out
    // of row order, and crossings of rows the rows file lacks.
    let side = p.join("merged.csv.json");
    let mut meta: serde_json::Value = serde_json::from_slice(&read("merged.csv.json")).unwrap();
    meta.as_object_mut().unwrap().remove("sections_csv");
    std::fs::write(&side, serde_json::to_vec(&meta).unwrap()).unwrap();
    let good = std::fs::read_to_string(p.join("merged.sections.csv")).unwrap();
    let mut lines: Vec<&str> = good.lines().collect();
    lines.truncate(lines.len() - 1);
    lines.swap(1, 20);
    std::fs::write(p.join("merged.sections.csv"), lines.join("\n") + "\n").unwrap();
    refused(&["--from", "merged.csv"], "out of order");
    let mut beyond = good
        .lines()
        .take(good.lines().count() - 1)
        .collect::<Vec<_>>()
        .join("\n");
    beyond.push_str("\n26,0,1,1,1,,\n");
    std::fs::write(p.join("merged.sections.csv"), beyond).unwrap();
    refused(&["--from", "merged.csv"], "not one of the file's 26 rows");
}

#[test]
fn a_diagram_from_a_file_reads_it_in_the_runs_chunks() {
    // 2,500 rows with 1,024 sections each: the CPU's chunks hold 1,024 rows, so the rows and
    // their crossings are read in three chunks, the first setting the automatic y range.
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let flags = "--model forced --omega 1:2.5:2500 --f0 2 --t-end 80 --t-measure 52 --sections 1024 --t-transient 0 --backend cpu --quiet";
    let draw = ["--param", "omega_drive", "--bins", "300,200"];
    let mut a = vec!["diagram"];
    a.extend(flags.split(' '));
    a.extend(draw);
    a.extend(["-o", "direct.png", "--counts", "direct.csv"]);
    ok(p, &a);
    sharded_and_merged(p, flags, 2);
    let mut a = vec!["diagram", "--from", "merged.parquet", "--quiet"];
    a.extend(draw);
    a.extend(["-o", "from.png", "--counts", "from.csv"]);
    ok(p, &a);
    let read = |f: &str| std::fs::read(p.join(f)).unwrap();
    assert_eq!(read("from.csv"), read("direct.csv"));
    assert_eq!(read("from.png"), read("direct.png"));
    let meta: serde_json::Value = serde_json::from_slice(&read("from.png.json")).unwrap();
    let points = meta["layers"][0]["points"].as_u64().unwrap();
    assert!(points > 2500 * 10, "{points}");
}
