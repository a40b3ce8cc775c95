//! `duffsweep reproduce all --quick`: every figure's files exist with the documented columns and
//! sizes, and every check in fig-check.csv passes (the same checks as the committed full run).

use duffsweep::output::plot::png_size;
use std::path::Path;
use std::process::Command;

fn header(path: &Path) -> Vec<String> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    r.headers().unwrap().iter().map(String::from).collect()
}

#[test]
fn reproduce_all_quick_writes_every_figure_and_passes_its_checks() {
    let d = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_duffsweep"))
        .args([
            "reproduce",
            "all",
            "--quick",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
        ])
        .arg(d.path())
        .env("XDG_RUNTIME_DIR", d.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = |n: &str| d.path().join(n);
    for (stem, size) in [
        ("fig2", (1860, 630)),
        ("fig3", (900, 770)),
        ("fig4", (1920, 1190)),
        ("fig4-omega2q2", (1920, 1190)),
        ("fig5", (1860, 590)),
    ] {
        let png = p(&format!("{stem}.png"));
        assert_eq!(png_size(&png), Some(size), "{stem}.png");
        assert!(
            std::fs::metadata(&png).unwrap().len() > 20_000,
            "{stem}.png is nearly empty"
        );
        let svg = std::fs::read_to_string(p(&format!("{stem}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.len() > 20_000, "{stem}.svg");
    }
    let hb = [
        "phi0",
        "branch",
        "frequency",
        "amplitude",
        "amplitude2",
        "psi2",
        "stable",
        "loop_multiplier_max",
        "loop_decay_rate",
        "stable_folds",
        "residual",
        "fold",
    ];
    for f in [
        "fig2-hb.csv",
        "fig3-hb.csv",
        "fig4-hb.csv",
        "fig4-omega2q2-hb.csv",
        "fig5-inset-hb.csv",
    ] {
        assert_eq!(header(&p(f)), hb, "{f}");
    }
    for f in [
        "fig2-periodic.csv",
        "fig4-periodic.csv",
        "fig4-omega2q2-periodic.csv",
    ] {
        let h = header(&p(f));
        assert_eq!(
            &h[..7],
            [
                "phi0",
                "branch",
                "frequency",
                "amplitude",
                "amplitude2",
                "psi2",
                "peak"
            ],
            "{f}"
        );
    }
    assert_eq!(
        header(&p("fig2-multiple-scales.csv")),
        ["phi0", "frequency", "amplitude"]
    );
    assert_eq!(
        header(&p("fig2-numerics.csv")),
        [
            "phi0",
            "x0",
            "frequency",
            "amplitude",
            "phase_lag",
            "status",
            "periodic_frequency",
            "periodic_amplitude",
            "dev_periodic",
            "hb_frequency",
            "hb_amplitude",
            "dev_hb_frequency",
            "dev_hb_amplitude"
        ]
    );
    assert_eq!(
        header(&p("fig3-trajectories.csv")),
        ["tau", "frequency", "amplitude", "trajectory"]
    );
    assert_eq!(
        header(&p("fig3-equilibrium.csv")),
        ["phi0", "frequency", "amplitude"]
    );
    assert_eq!(
        &header(&p("fig4-numerics.csv"))[..2],
        ["phi0", "initial_condition"]
    );
    assert_eq!(
        header(&p("fig5-nu.csv")),
        ["nu", "nu_err", "gap_lo", "gap_hi"]
    );
    assert_eq!(
        header(&p("fig-check.csv")),
        ["figure", "check", "measured", "expected", "pass"]
    );
    let mut r = csv::Reader::from_path(p("fig-check.csv")).unwrap();
    let mut figs = std::collections::BTreeSet::new();
    for rec in r.records() {
        let rec = rec.unwrap();
        assert_ne!(&rec[4], "false", "failed check: {rec:?}");
        figs.insert(rec[0].to_string());
    }
    let figs: Vec<String> = figs.into_iter().collect();
    assert_eq!(figs, ["fig2", "fig3", "fig4", "fig4-omega2q2", "fig5"]);
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("reproduce.json")).unwrap()).unwrap();
    assert_eq!(meta["figures"].as_array().unwrap().len(), 4);
    // No temporary files left behind.
    for e in std::fs::read_dir(d.path()).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(
            !n.contains(".part") && !n.starts_with(".duffsweep-"),
            "left {n}"
        );
    }
}
