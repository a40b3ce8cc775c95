//! Fig. 3: multiple-scales trajectories in the (Ω, A) plane for φ0 = 5π/6, τi = 1, from several
//! initial conditions, with arrows; the equilibrium (9/4 + √3/20, 5) as a full dot; the
//! harmonic-balance resonance curve dashed.

use super::{csv, sci, Check, Opts};
use crate::analysis::hb::{self, PhaseParams};
use crate::analysis::multiple_scales::SlowFlow;
use crate::app::analyze::hb_table;
use crate::error::Result;
use crate::output::plot::{render, Figure, Legend, Panel, Series, Style};
use crate::output::table::num;
use std::f64::consts::PI;

const COLORS: [(u8, u8, u8); 8] = [
    (30, 90, 200),
    (210, 40, 40),
    (20, 140, 60),
    (150, 60, 170),
    (230, 130, 0),
    (0, 150, 160),
    (120, 90, 40),
    (90, 90, 90),
];

pub fn run(o: &Opts) -> Result<Vec<Check>> {
    let sf = SlowFlow {
        phi0: 5.0 * PI / 6.0,
        f0: 1.0,
        q_inv: 0.1,
        beta_tilde: 0.1,
    };
    let (we, ae) = sf.stationary();
    let starts: [(f64, f64); 8] = [
        (0.5, 1.0),
        (0.5, 9.0),
        (1.5, 0.5),
        (3.0, 1.0),
        (3.5, 9.0),
        (1.0, 5.0),
        (3.5, 5.0),
        (2.0, 10.0),
    ];
    let (tau_i, tau_end, n) = (1.0f64, 2000.0f64, 600usize);
    let taus: Vec<f64> = (0..n)
        .map(|k| tau_i * (tau_end / tau_i).powf(k as f64 / (n - 1) as f64))
        .collect();
    let mut rows = Vec::new();
    let mut trajs = Vec::new();
    let mut worst_ratio = 0.0f64;
    let mut all_decreasing = true;
    for (id, &(w0, a0)) in starts.iter().enumerate() {
        let mut t = vec![crate::analysis::multiple_scales::SlowPoint {
            tau: tau_i,
            frequency: w0,
            amplitude: a0,
        }];
        t.extend(sf.trajectory(tau_i, a0, w0, &taus[1..]));
        for p in &t {
            rows.push(vec![
                num(p.tau),
                num(p.frequency),
                num(p.amplitude),
                id.to_string(),
            ]);
        }
        let dist = |p: &crate::analysis::multiple_scales::SlowPoint| {
            (p.frequency - we).hypot(p.amplitude - ae)
        };
        let d0 = dist(&t[0]);
        let d_end = dist(t.last().unwrap());
        worst_ratio = worst_ratio.max(d_end / d0);
        // Monotone approach over the second half of the slow time (log scale).
        let half = &t[t.len() / 2..];
        if half
            .windows(2)
            .any(|w| dist(&w[1]) > dist(&w[0]) * (1.0 + 1e-12))
        {
            all_decreasing = false;
        }
        trajs.push(t);
    }
    csv(
        &o.out,
        "fig3-trajectories.csv",
        &["tau", "frequency", "amplitude", "trajectory"],
        &rows,
    )?;
    csv(
        &o.out,
        "fig3-equilibrium.csv",
        &["phi0", "frequency", "amplitude"],
        &[vec![num(sf.phi0), num(we), num(ae)]],
    )?;
    let hp = PhaseParams::self_sustained(1.0, 0.1, 0.1);
    let grid: Vec<f64> = (1..=199).map(|k| k as f64 * 0.005 * PI).collect();
    let hbr = hb::phase_curves(&hp, &grid, 0.01);
    let (h, r) = hb_table("phi0", &hbr);
    csv(&o.out, "fig3-hb.csv", &h, &r)?;

    let exact_w = 2.25 + 3f64.sqrt() / 20.0;
    let checks = vec![
        Check::new(
            "fig3",
            "equilibrium (Omega, A) minus (9/4 + sqrt(3)/20, 5), max abs",
            sci((we - exact_w).abs().max((ae - 5.0).abs())),
            "< 1e-12",
            (we - exact_w).abs() < 1e-12 && (ae - 5.0).abs() < 1e-12,
        ),
        Check::new(
            "fig3",
            "largest (distance to the equilibrium at tau = 2000) / (initial distance)",
            sci(worst_ratio),
            "< 0.02 (every trajectory approaches it)",
            worst_ratio < 0.02,
        ),
        Check::new(
            "fig3",
            "distance to the equilibrium decreases over the second half of every trajectory",
            all_decreasing.to_string(),
            "true",
            all_decreasing,
        ),
    ];

    let mut p = Panel {
        title: "φ0 = 5π/6, τi = 1".into(),
        x_label: "Ω".into(),
        y_label: "A".into(),
        x_range: Some((0.0, 6.0)),
        y_range: Some((0.0, 11.0)),
        legend: Some(Legend::LowerRight),
        ..Default::default()
    };
    p.series.push(Series::new(
        Some("resonance curve, eq. (algeb)"),
        Style::Dashed,
        (0, 0, 0),
        hbr.iter().map(|r| (r.frequency, r.amplitude)).collect(),
    ));
    for (k, t) in trajs.iter().enumerate() {
        let col = COLORS[k % COLORS.len()];
        p.series.push(Series::new(
            if k == 0 {
                Some("multiple scales, eqs. (asol)-(wsol)")
            } else {
                None
            },
            Style::Solid,
            col,
            t.iter().map(|q| (q.frequency, q.amplitude)).collect(),
        ));
        p.series.push(Series::new(
            None,
            Style::Cross(4),
            col,
            vec![(t[0].frequency, t[0].amplitude)],
        ));
        // Arrows where the trajectory has moved 15 %, 40 % and 70 % of its path length.
        let mut len = vec![0.0];
        for w in t.windows(2) {
            let d = (w[1].frequency - w[0].frequency).hypot(w[1].amplitude - w[0].amplitude);
            len.push(len.last().unwrap() + d);
        }
        let total = *len.last().unwrap();
        for frac in [0.15, 0.4, 0.7] {
            if let Some(i) = len.iter().position(|&l| l >= frac * total) {
                let j = (i + 1).min(t.len() - 1);
                if j > i {
                    p.arrows.push((
                        (t[i].frequency, t[i].amplitude),
                        (t[j].frequency, t[j].amplitude),
                        col,
                    ));
                }
            }
        }
    }
    p.series.push(Series::new(
        Some("equilibrium (9/4 + √3/20, 5)"),
        Style::Filled(7),
        (0, 0, 0),
        vec![(we, ae)],
    ));
    let fig = Figure {
        title: "Fig. 3 — multiple-scales trajectories under phase control   [duffsweep reproduce fig3]".into(),
        params: "Q⁻¹ = 0.1, 3β/4 = 0.1, f0 = 1; crosses: initial conditions at τ = 1; slow time to τ = 2000".into(),
        panels: vec![p],
        cols: 1,
        panel_size: (900, 700),
    };
    render(&fig, &o.out.join("fig3"))?;
    Ok(checks)
}
