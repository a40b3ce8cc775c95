//! Fig. 5: the backbone approximation. Inset of the paper: the Q = 10 resonance curve (Fig. 2 set)
//! with its backbone A = √((Ω² − 1)/β̃). Main plot: the backbone fitted to the experiment,
//! A1 = a1 √((Ω/ω1)² − 1) with the paper's a1 = 0.064 mV, ω1 = 46 kHz, and its gap at
//! ω2 = 63.7 kHz, ΔΩ = 0.8 kHz, with ν from eq. (gap) in the large-Q2 limit. The experimental
//! points are not public; the paper's numbers are used as stated, and the checks say where they
//! are inconsistent with each other.

use super::{csv, sci, Check, Opts};
use crate::analysis::{backbone, gap, hb};
use crate::app::analyze::hb_table;
use crate::error::Result;
use crate::output::plot::{render, Figure, Legend, Panel, Series, Style};
use crate::output::table::num;
use std::f64::consts::PI;

pub fn run(o: &Opts) -> Result<Vec<Check>> {
    let mut checks = Vec::new();
    // Inset: Q = 10 resonance curve and backbone.
    let hp = hb::PhaseParams::self_sustained(1.0, 0.1, 0.1);
    let grid: Vec<f64> = (1..=199).map(|k| k as f64 * 0.005 * PI).collect();
    let hbr = hb::phase_curves(&hp, &grid, 0.01);
    let (h, r) = hb_table("phi0", &hbr);
    csv(&o.out, "fig5-inset-hb.csv", &h, &r)?;
    let bb: Vec<(f64, f64)> = (0..=300)
        .map(|k| 1.0 + 1.6 * k as f64 / 300.0)
        .map(|w| (w, backbone::amplitude(w, 0.1).unwrap()))
        .collect();
    let rows: Vec<Vec<String>> = bb
        .iter()
        .map(|&(w, a)| vec![num(w), num(a), num(backbone::sin_phi0(w, a, 0.1, 1.0))])
        .collect();
    csv(
        &o.out,
        "fig5-inset-backbone.csv",
        &["frequency", "amplitude", "sin_phi0"],
        &rows,
    )?;
    // The peak (φ0 = π/2) lies on the backbone exactly.
    let pk = hp.solve(0.5 * PI)[0];
    let dpk = (backbone::amplitude(pk.frequency, 0.1).unwrap() - pk.amplitude).abs();
    checks.push(Check::new(
        "fig5",
        "inset: |A_backbone(Omega_peak) - A_peak| for Q = 10",
        sci(dpk),
        "< 1e-9 (the peak lies on the backbone)",
        dpk < 1e-9,
    ));

    // Main: ν from the gap, and the backbone with its gap.
    let (omega2, width, s) = (63.7, 0.8, 0.16);
    let (nu, nu_err) = gap::nu_estimate(omega2, width, s, 0.2, 0.0, 0.01);
    checks.push(Check::new(
        "fig5",
        "nu from omega2 = 63.7(2) kHz, gap 0.8 kHz, sin Phi0 = 0.16(1) (kHz)",
        format!("{nu:.3} +- {nu_err:.3}"),
        "10.8 +- 0.2",
        (nu - 10.8).abs() <= 0.2 && (nu_err - 0.2).abs() <= 0.05,
    ));
    let (glo, ghi) = gap::gap_interval(omega2, 0.0, s, nu).expect("a gap");
    checks.push(Check::new(
        "fig5",
        "gap edges from eq. (gap) with that nu, Q2 -> infinity (kHz)",
        format!("[{glo:.3}, {ghi:.3}], width {:.3}", ghi - glo),
        "width 0.8 around 63.7 (the paper: 63.3 to 64.1)",
        ((ghi - glo) - 0.8).abs() < 0.02 && ((glo + ghi) / 2.0 - omega2).abs() < 0.02,
    ));
    let (a1, w1) = (0.064, 46.0);
    let printed = |w: f64| a1 * ((w / w1).powi(2) - 1.0).sqrt();
    let reading = |w: f64| a1 * (w * w - w1 * w1).sqrt();
    checks.push(Check::info(
        "fig5",
        "A1 at the gap edges with the printed A1 = a1 sqrt((Omega/omega1)^2 - 1), a1 = 0.064 mV (mV)",
        format!("{:.4}, {:.4}", printed(glo), printed(ghi)),
        "paper's data: 2.8 to 2.9 mV (inconsistent: off by the factor omega1 = 46)",
    ));
    let (ra, rb) = (reading(glo), reading(ghi));
    checks.push(Check::new(
        "fig5",
        "A1 at the gap edges with A1 = a1 sqrt(Omega^2 - omega1^2), a1 = 0.064 mV/kHz (mV)",
        format!("{ra:.3}, {rb:.3}"),
        "2.8 to 2.9 mV (the paper's gap amplitudes)",
        ra > 2.75 && ra < 2.95 && rb > 2.75 && rb < 2.95,
    ));
    let ws: Vec<f64> = (0..=1200)
        .map(|k| 46.0 + 24.0 * k as f64 / 1200.0)
        .collect();
    let mut rows = Vec::new();
    for &w in &ws {
        let sp = gap::sin_phi0(w, omega2, 0.0, s, nu);
        if !sp.is_finite() {
            continue; // Ω = ω2 exactly with Q2⁻¹ = 0
        }
        rows.push(vec![
            num(w),
            num(reading(w)),
            num(printed(w)),
            num(sp),
            (sp > 1.0).to_string(),
        ]);
    }
    csv(
        &o.out,
        "fig5-backbone-gap.csv",
        &[
            "frequency_khz",
            "amplitude_mv",
            "amplitude_printed_formula_mv",
            "sin_phi0",
            "in_gap",
        ],
        &rows,
    )?;
    csv(
        &o.out,
        "fig5-nu.csv",
        &["nu", "nu_err", "gap_lo", "gap_hi"],
        &[vec![num(nu), num(nu_err), num(glo), num(ghi)]],
    )?;

    let mut inset = Panel {
        title: "(a) Q = 10: resonance curve and backbone".into(),
        x_label: "Ω".into(),
        y_label: "A".into(),
        x_range: Some((0.0, 2.6)),
        y_range: Some((0.0, 11.0)),
        legend: Some(Legend::LowerRight),
        ..Default::default()
    };
    inset.series.push(Series::new(
        Some("eq. (algeb)"),
        Style::Solid,
        (0, 0, 0),
        hbr.iter().map(|r| (r.frequency, r.amplitude)).collect(),
    ));
    inset.series.push(Series::new(
        Some("backbone √((Ω² − 1)/β̃)".replace("β̃", "(3β/4)").as_str()),
        Style::Dashed,
        (210, 40, 40),
        bb.clone(),
    ));
    let mut main = Panel {
        title: "(b) backbone fit with the internal-resonance gap".into(),
        x_label: "Ω (kHz)".into(),
        y_label: "A1 (mV)".into(),
        x_range: Some((46.0, 70.0)),
        y_range: Some((0.0, 3.6)),
        legend: Some(Legend::LowerRight),
        notes: vec![
            format!("ν = {nu:.2} ± {nu_err:.2} kHz (eq. (gap), large Q2)"),
            "A1 = a1 √(Ω² − ω1²), a1 = 0.064 mV/kHz, ω1 = 46 kHz".into(),
        ],
        ..Default::default()
    };
    let left: Vec<(f64, f64)> = ws
        .iter()
        .filter(|&&w| w <= glo)
        .map(|&w| (w, reading(w)))
        .collect();
    let right: Vec<(f64, f64)> = ws
        .iter()
        .filter(|&&w| w >= ghi)
        .map(|&w| (w, reading(w)))
        .collect();
    main.series
        .push(Series::new(Some("backbone"), Style::Solid, (0, 0, 0), left));
    main.series.push(Series::new(
        Some("backbone"),
        Style::Solid,
        (0, 0, 0),
        right,
    ));
    for g in [glo, ghi] {
        main.series.push(Series::new(
            Some("gap edges"),
            Style::Dashed,
            (30, 90, 200),
            vec![(g, 0.0), (g, 3.6)],
        ));
    }
    let mut sp = Panel {
        title: "(c) eq. (gap): sin φ0 against Ω".into(),
        x_label: "Ω (kHz)".into(),
        y_label: "sin φ0".into(),
        x_range: Some((60.0, 67.5)),
        y_range: Some((0.0, 1.6)),
        legend: Some(Legend::UpperRight),
        ..Default::default()
    };
    sp.series.push(Series::new(
        Some("sin φ0, ν = 10.8 kHz, sin Φ0 = 0.16"),
        Style::Solid,
        (0, 0, 0),
        ws.iter()
            .filter(|&&w| (60.0..=67.5).contains(&w))
            .map(|&w| (w, gap::sin_phi0(w, omega2, 0.0, s, nu).min(1.6)))
            .collect(),
    ));
    sp.series.push(Series::new(
        Some("sin φ0 = 1"),
        Style::Dashed,
        (210, 40, 40),
        vec![(60.0, 1.0), (67.5, 1.0)],
    ));
    let fig = Figure {
        title: "Fig. 5 — backbone approximation and the gap   [duffsweep reproduce fig5]".into(),
        params: "inset: Q⁻¹ = 0.1, 3β/4 = 0.1, f0 = 1; main: a1 = 0.064, ω1 = 46 kHz, ω2 = 63.7 kHz, ΔΩ = 0.8 kHz, sin Φ0 = 0.16".into(),
        panels: vec![inset, main, sp],
        cols: 3,
        panel_size: (620, 520),
    };
    render(&fig, &o.out.join("fig5"))?;
    Ok(checks)
}
