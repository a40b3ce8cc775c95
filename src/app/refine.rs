//! `duffsweep basins refine`: a basin map at full resolution for a fraction of the full grid's
//! cost, by adaptive refinement of the boundary. The two initial conditions with ranges give the
//! final grid (nx × ny nodes, `start:stop:count`); the nodes at spacing `--coarse S` (a power of
//! two dividing nx − 1 and ny − 1) run first, and the coarse run's attractors (clustered as
//! `analyze attractors` does) name the labels. Then, halving the spacing s until it is 1: each
//! square of side s whose four corners carry one label is filled with it, and each square whose
//! corners differ has its new nodes (the edge midpoints and the centre) integrated. Every node
//! ends with a label: computed, or filled from a uniform square. A structure of another basin that
//! fits inside one coarse square without touching a corner is filled over; so the refined map
//! equals the full grid away from the boundary at the resolution the coarse grid resolves
//! (tests/refine.rs compares them cell for cell).
//!
//! Output: `-o FILE` (the labels as a raw array: one text line `duffsweep-labels 1 NX NY X_COLUMN
//! X_LO X_HI Y_COLUMN Y_LO Y_HI`, then NX·NY bytes, row-major with x fastest; 0 is never written,
//! 1… are attractor ids, 251 unsettled, 252 irregular, 253 diverged, 254 a periodic state none of
//! the coarse attractors is near), its sidecar FILE.json (the attractors, the computed fraction,
//! basin entropy, the parameter set; `analyze boundary` reads both), and `--plot FILE.png`, the map
//! (at most 1024 pixels a side). No WGSL twin.

use crate::analysis::attractors::{classify, Kind, Outcome, COORDS};
use crate::analysis::basin_entropy::{basin_entropy, uncertainty};
use crate::app::attractors::{outcome, tol_of, PALETTE};
use crate::app::cli::{RefineArgs, NOT_TAKEN_BY_REFINE};
use crate::config::SweepConfig;
use crate::engine::backend::{self, Engine};
use crate::engine::grid::{inputs_at, Inputs};
use crate::engine::observables::Observables;
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::output::AtomicFile;
use serde::Serialize;
use std::io::Write;

/// Labels of the non-periodic outcomes and of an unknown periodic state.
const UNSETTLED: u8 = 251;
const IRREGULAR: u8 = 252;
const DIVERGED: u8 = 253;
const OTHER: u8 = 254;
/// Relative distance in (Ω, A, A2) within which a periodic state is a coarse attractor's.
const NEAR: f64 = 1e-2;
/// Longest side of the PNG, in pixels.
const MAX_PX: usize = 1024;

#[derive(Serialize)]
struct AttractorMeta {
    id: u8,
    frequency: f64,
    amplitude: f64,
    amplitude2: f64,
    phase_lag: f64,
}

#[derive(Serialize)]
struct Meta {
    nx: usize,
    ny: usize,
    x: (String, f64, f64),
    y: (String, f64, f64),
    coarse: usize,
    attractors: Vec<AttractorMeta>,
    computed: usize,
    computed_fraction: f64,
    sb: f64,
    sbb: f64,
    entropy_box: usize,
    uncertainty_exponent: f64,
    /// The values of the parameters the model uses, by CSV column (`analyze boundary` reads
    /// them back; the others are empty cells, as in a sweep's CSV).
    parameters: Vec<(String, f64)>,
    command: String,
}

/// The label of one outcome against the coarse attractors' means.
fn label(model: Model, o: &Observables, att: &[[f64; COORDS]]) -> u8 {
    match Kind::parse(o.status.as_str()) {
        Some(Kind::Periodic) => {
            let p = outcome(model, o).point;
            att.iter()
                .enumerate()
                .map(|(k, a)| (k, crate::analysis::matching::distance(a, &p)))
                .filter(|(_, d)| *d < NEAR)
                .min_by(|x, y| x.1.total_cmp(&y.1))
                .map_or(OTHER, |(k, _)| (k + 1) as u8)
        }
        Some(Kind::Unsettled) | None => UNSETTLED,
        Some(Kind::Irregular) => IRREGULAR,
        Some(Kind::Diverged) => DIVERGED,
    }
}

/// The grid: the two varying initial conditions, their values, the coarse spacing.
struct Grid {
    cfg: SweepConfig,
    xi: Input,
    yi: Input,
    xs: Vec<f64>,
    ys: Vec<f64>,
    coarse: usize,
}

fn grid_of(a: &RefineArgs) -> Result<Grid> {
    let inp = a.sweep.inputs();
    inp.refuse(
        "basins refine",
        NOT_TAKEN_BY_REFINE,
        "it refines the map of a grid of two initial conditions at one parameter set, written to -o FILE.bin with its sidecar FILE.bin.json",
    )?;
    let mut cfg = SweepConfig::from_inputs(&inp)?;
    for &i in &Input::ALL[..Input::X0 as usize] {
        if cfg.values[i as usize].1.len() > 1 {
            let (flag, text) = inp.given_as(i, cfg.model);
            return Err(Error::invalid(
                flag,
                text,
                "basins refine maps one parameter set; give every parameter one value",
            ));
        }
    }
    let varying: Vec<Input> = [Input::X0, Input::V0, Input::X2_0, Input::V2_0]
        .into_iter()
        .filter(|&i| cfg.values[i as usize].1.len() > 1)
        .collect();
    if varying.len() != 2 {
        return Err(Error::invalid(
            "--x0/--v0",
            format!("{} varying initial conditions", varying.len()),
            "basins refine needs exactly two initial conditions with ranges (start:stop:count)",
        ));
    }
    let coarse = match &a.coarse {
        None => 32,
        Some(t) => t
            .trim()
            .parse::<usize>()
            .ok()
            .filter(|&s| s >= 2 && s.is_power_of_two())
            .ok_or_else(|| Error::invalid("--coarse", t, "a power of two ≥ 2"))?,
    };
    let (xi, yi) = (varying[0], varying[1]);
    let xs = cfg.values[xi as usize].1.clone();
    let ys = cfg.values[yi as usize].1.clone();
    for (i, v) in [(xi, &xs), (yi, &ys)] {
        // The labels' header and sidecar give each axis as LO HI, and the map's PNG has y up.
        if v.windows(2).any(|w| !(w[1] > w[0])) {
            let (flag, text) = inp.given_as(i, cfg.model);
            return Err(Error::invalid(
                flag,
                text,
                "basins refine's grid ascends along each initial condition; give the range \
                 upward (start below stop)",
            ));
        }
        if (v.len() - 1) % coarse != 0 {
            let (flag, text) = inp.given_as(i, cfg.model);
            return Err(Error::invalid(
                flag,
                text,
                format!(
                    "{} values; count − 1 must be a multiple of --coarse {coarse} (e.g. {})",
                    v.len(),
                    coarse * ((v.len() - 1) / coarse).max(1) + 1
                ),
            ));
        }
    }
    cfg.values[xi as usize].1 = vec![xs[0]];
    cfg.values[yi as usize].1 = vec![ys[0]];
    cfg.quiet = true;
    Ok(Grid {
        cfg,
        xi,
        yi,
        xs,
        ys,
        coarse,
    })
}

/// Integrates the nodes `idx` (i, j) and returns their outcomes.
fn run_nodes(g: &Grid, engine: &mut Engine, idx: &[(usize, usize)]) -> Result<Vec<Observables>> {
    let base = inputs_at(&g.cfg, 0);
    let inputs: Vec<Inputs> = idx
        .iter()
        .map(|&(i, j)| {
            let mut v = base;
            v[g.xi as usize] = g.xs[i];
            v[g.yi as usize] = g.ys[j];
            v
        })
        .collect();
    let mut out = Vec::with_capacity(inputs.len());
    for part in inputs.chunks(engine.chunk_cap(&g.cfg)) {
        out.extend(engine.run_chunk(&g.cfg, part)?.obs);
    }
    Ok(out)
}

/// Runs `basins refine`.
pub fn run(a: &RefineArgs) -> Result<()> {
    let tol = tol_of(a.tol.as_deref())?;
    let g = grid_of(a)?;
    let Some(out) = &a.sweep.output else {
        return Err(Error::invalid(
            "--output",
            "none",
            "basins refine writes a file: give -o FILE",
        ));
    };
    let ext = |p: &std::path::Path| {
        p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
    };
    if let Some(e @ ("csv" | "parquet" | "pq" | "png" | "json")) = ext(out).as_deref() {
        return Err(Error::invalid(
            "--output",
            out.display(),
            format!("is a .{e} name, but basins refine writes its map as raw label bytes (see its sidecar FILE.bin.json): name it FILE.bin (--plot FILE.png draws it)"),
        ));
    }
    if let Some(png) = a.plot.as_ref().filter(|p| ext(p).as_deref() != Some("png")) {
        return Err(Error::invalid(
            "--plot",
            png.display(),
            "must name a .png file",
        ));
    }
    let (mut engine, _) = backend::select(&g.cfg)?;
    let (nx, ny, s0) = (g.xs.len(), g.ys.len(), g.coarse);
    let mut lab = vec![0u8; nx * ny];
    // Coarse nodes, and the attractors they name.
    let coarse: Vec<(usize, usize)> = (0..ny)
        .step_by(s0)
        .flat_map(|j| (0..nx).step_by(s0).map(move |i| (i, j)))
        .collect();
    let obs = run_nodes(&g, &mut engine, &coarse)?;
    let model = g.cfg.model;
    let outcomes: Vec<Outcome> = obs.iter().map(|o| outcome(model, o)).collect();
    let c = classify(&outcomes, 1, tol);
    let att: Vec<[f64; COORDS]> = c
        .basins
        .iter()
        .filter(|b| b.kind == Kind::Periodic)
        .take(250)
        .map(|b| b.mean)
        .collect();
    for (&(i, j), o) in coarse.iter().zip(&obs) {
        lab[j * nx + i] = label(model, o, &att);
    }
    let mut computed = coarse.len();
    let mut s = s0;
    while s > 1 {
        let h = s / 2;
        let mut todo: Vec<(usize, usize)> = Vec::new();
        let mut fill: Vec<(usize, usize, u8)> = Vec::new();
        for j in (0..ny - 1).step_by(s) {
            for i in (0..nx - 1).step_by(s) {
                let corners = [
                    lab[j * nx + i],
                    lab[j * nx + i + s],
                    lab[(j + s) * nx + i],
                    lab[(j + s) * nx + i + s],
                ];
                let new = [
                    (i + h, j),
                    (i, j + h),
                    (i + h, j + h),
                    (i + s, j + h),
                    (i + h, j + s),
                ];
                if corners.iter().all(|&l| l == corners[0]) {
                    fill.extend(new.iter().map(|&(x, y)| (x, y, corners[0])));
                } else {
                    todo.extend(new);
                }
            }
        }
        todo.sort_unstable();
        todo.dedup();
        todo.retain(|&(i, j)| lab[j * nx + i] == 0);
        let obs = run_nodes(&g, &mut engine, &todo)?;
        for (&(i, j), o) in todo.iter().zip(&obs) {
            lab[j * nx + i] = label(model, o, &att);
        }
        computed += todo.len();
        // A node shared by a uniform square and a refined one keeps its computed label.
        for (i, j, l) in fill {
            if lab[j * nx + i] == 0 {
                lab[j * nx + i] = l;
            }
        }
        s = h;
    }
    let ids: Vec<u32> = lab.iter().map(|&l| l as u32).collect();
    let e = basin_entropy(&ids, nx, ny, 5);
    let u = uncertainty(&ids, nx, ny);
    let frac = computed as f64 / (nx * ny) as f64;
    if !a.sweep.quiet {
        crate::note!(
            "duffsweep basins refine: {nx} × {ny} map, {computed} trajectories integrated ({:.1} % of the full grid), {} attractors, Sb = {:.4}, Sbb = {:.4} (boxes of 5), α = {:.3}",
            100.0 * frac,
            att.len(),
            e.sb,
            e.sbb,
            u.exponent
        );
    }
    // The labels file, its sidecar, the PNG.
    let (xr, yr) = (
        (g.xi.column().to_string(), g.xs[0], g.xs[nx - 1]),
        (g.yi.column().to_string(), g.ys[0], g.ys[ny - 1]),
    );
    let mut f = AtomicFile::create(out)?;
    {
        let io = |e: std::io::Error| Error::Io {
            path: out.display().to_string(),
            source: e,
        };
        let mut w = std::io::BufWriter::new(f.writer());
        writeln!(
            w,
            "duffsweep-labels 1 {nx} {ny} {} {} {} {} {} {}",
            xr.0, xr.1, xr.2, yr.0, yr.1, yr.2
        )
        .map_err(io)?;
        w.write_all(&lab).map_err(io)?;
        w.flush().map_err(io)?;
    }
    let meta = Meta {
        nx,
        ny,
        x: xr,
        y: yr,
        coarse: s0,
        attractors: att
            .iter()
            .enumerate()
            .map(|(k, p)| AttractorMeta {
                id: (k + 1) as u8,
                frequency: p[0],
                amplitude: p[1],
                amplitude2: p[2],
                phase_lag: p[3],
            })
            .collect(),
        computed,
        computed_fraction: frac,
        sb: e.sb,
        sbb: e.sbb,
        entropy_box: 5,
        uncertainty_exponent: u.exponent,
        parameters: Input::ALL[..Input::X0 as usize]
            .iter()
            .filter(|&&i| g.cfg.model.uses(i))
            .map(|&i| (i.column().to_string(), g.cfg.values[i as usize].1[0]))
            .collect(),
        command: std::env::args().collect::<Vec<_>>().join(" "),
    };
    if let Some(png) = &a.plot {
        write_png(&lab, nx, ny, png)?;
    }
    crate::output::meta::write_json(&crate::output::meta::sidecar_path(out), &meta)?;
    f.commit()
}

/// The map as a PNG, y upwards, at most [`MAX_PX`] pixels a side (nearest node).
fn write_png(lab: &[u8], nx: usize, ny: usize, path: &std::path::Path) -> Result<()> {
    let k = nx.max(ny).div_ceil(MAX_PX).max(1);
    let (w, h) = (nx.div_ceil(k), ny.div_ceil(k));
    let mut rgb = Vec::with_capacity(w * h * 3);
    for py in 0..h {
        let j = (ny - 1).saturating_sub(py * k);
        for px in 0..w {
            let l = lab[j * nx + (px * k).min(nx - 1)];
            let c = match l {
                1..=250 => PALETTE[(l as usize - 1) % PALETTE.len()],
                DIVERGED => (20, 20, 20),
                IRREGULAR => (110, 110, 110),
                _ => (200, 200, 200),
            };
            rgb.extend([c.0, c.1, c.2]);
        }
    }
    crate::output::density::write_png(path, &rgb, (w as u32, h as u32))
}
