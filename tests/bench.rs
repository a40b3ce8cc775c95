//! `duffsweep bench` through the binary, small: the report has every table (the rates, the
//! self-sustained uniform/spread pair, the overheads measured in pairs, the short-trajectory case
//! with its host cost per trajectory, the forced f32 row against the FMA peak) with finite,
//! consistent numbers, and the short case's rows files are gone afterwards. Speed itself is not
//! asserted.

mod common;
use common::run_ok;

/// The cells of the table rows (`| … |`) that follow `heading`.
fn table_after(md: &str, heading: &str) -> Vec<Vec<String>> {
    let at = md
        .find(heading)
        .unwrap_or_else(|| panic!("no '{heading}' in {md}"));
    md[at..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

#[test]
fn the_report_has_every_table_with_finite_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_ok(
        d,
        &[
            "bench",
            "--trajectories",
            "256",
            "--steps",
            "5100",
            "--backends",
            "cpu",
            "--short-trajectories",
            "3000",
            "--pairs",
            "2",
            "--report",
            "r.md",
        ],
    );
    let md = std::fs::read_to_string(d.join("r.md")).unwrap();
    // The report names the command that reruns it, every option given.
    assert!(
        md.contains(
            "Command: `duffsweep bench --trajectories 256 --steps 5100 --backends cpu \
             --short-trajectories 3000 --pairs 2 --report r.md`"
        ),
        "{md}"
    );
    let rates = table_after(&md, "# Throughput");
    for name in [
        "forced",
        "self-sustained, φ0 spread 0.01π…0.99π",
        "self-sustained, uniform φ0 = 0.5π",
    ] {
        let row = rates
            .iter()
            .find(|r| r[0] == name)
            .unwrap_or_else(|| panic!("no row '{name}' in {md}"));
        let rate: f64 = row[7].parse().unwrap();
        assert!(rate.is_finite() && rate > 0.0, "{row:?}");
    }
    // The overheads in pairs: two ratios each, the median their mean, all positive.
    let pairs = table_after(&md, "## Overheads, measured in pairs");
    let variants: Vec<&str> = pairs.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        variants,
        [
            "forced, --sections 256 from t = 0",
            "forced, --lyapunov",
            "self-sustained, uniform φ0 = 0.5π"
        ],
        "{md}"
    );
    for r in &pairs {
        assert_eq!((r[2].as_str(), r[4].as_str()), ("cpu", "2"), "{r:?}");
        let ratios: Vec<f64> = r[5].split(", ").map(|x| x.parse().unwrap()).collect();
        let median: f64 = r[6].parse().unwrap();
        assert!(
            ratios.len() == 2 && ratios.iter().all(|&x| x > 0.0),
            "{r:?}"
        );
        assert!(
            (median - 0.5 * (ratios[0] + ratios[1])).abs() <= 0.0015,
            "{r:?}"
        );
    }
    let short = table_after(&md, "## Short trajectories");
    assert_eq!(short.len(), 1, "{md}");
    let r = &short[0];
    assert_eq!(
        (r[0].as_str(), r[2].as_str(), r[3].as_str()),
        ("cpu", "3000", "2000")
    );
    let f = |k: usize| -> f64 { r[k].parse().unwrap() };
    let (engine, csv, pq) = (f(4), f(5), f(6));
    assert!(engine > 0.0 && csv > 0.0 && pq > 0.0, "{r:?}");
    // host = (whole − engine) / N in µs, and the ratios, as printed (seconds to 3 decimals).
    let e = 0.0005;
    let host = |whole: f64| {
        (
            (whole - engine - 2.0 * e) / 3e-3,
            (whole - engine + 2.0 * e) / 3e-3,
        )
    };
    for (k, whole) in [(7, csv), (8, pq)] {
        let (lo, hi) = host(whole);
        assert!(f(k) >= lo - 0.01 && f(k) <= hi + 0.01, "{k}: {r:?}");
    }
    // The writer alone, measured directly: a positive cost per row, both formats.
    for k in [11, 12] {
        assert!(f(k) > 0.0 && f(k).is_finite(), "{k}: {r:?}");
    }
    for (k, whole) in [(9, csv), (10, pq)] {
        let (lo, hi) = ((whole - e) / (engine + e), (whole + e) / (engine - e));
        assert!(f(k) >= lo - 0.001 && f(k) <= hi + 0.001, "{k}: {r:?}");
    }
    if is_x86_feature_detected_fma() {
        // One row per lane width the CPU runs (AVX2, and AVX-512 where it has it).
        let peak = table_after(&md, "## Forced f32 on the CPU against its FMA peak");
        assert!(!peak.is_empty() && peak.len() <= 2, "{md}");
        for row in &peak {
            let frac: f64 = row[3].parse().unwrap();
            // The kernel does not reach the FMA peak; anything above it would be a counting
            // (or a peak-measuring) error.
            assert!(frac > 0.0 && frac < 1.0, "{row:?}");
        }
        assert!(md.contains("97 floating-point operations"), "{md}");
    }
    // Only the report is left.
    let left: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, vec![std::ffi::OsString::from("r.md")]);
}

fn is_x86_feature_detected_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}
