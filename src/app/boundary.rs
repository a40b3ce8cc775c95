//! `duffsweep analyze boundary`: how mixed a basin map is. Reads a grid sweep's CSV, labels each
//! start by its attractor (`analysis::attractors`, as `analyze attractors` does; each
//! non-periodic kind is a label of its own), lays each parameter set's starts out as the grid over
//! the two initial conditions that vary, and writes one row per parameter set: basin entropy,
//! boundary basin entropy and the uncertainty exponent (`analysis::basin_entropy`). Bad input:
//! one sentence, exit code 2, no output. No WGSL twin.

use crate::analysis::attractors::{classify, Kind};
use crate::analysis::basin_entropy::{basin_entropy, uncertainty};
use crate::app::attractors::{read, tol_of, Table, N_PARAMS};
use crate::app::cli::BoundaryArgs;
use crate::error::{Error, Result};
use crate::models::Input;
use crate::output::table::{num, write_table};

const FLAG: &str = "analyze boundary INPUT";

/// The summary's own columns, after the ten parameter columns.
const OWN: [&str; 13] = [
    "map_x",
    "map_y",
    "nx",
    "ny",
    "attractors",
    "box",
    "boxes",
    "boundary_boxes",
    "sb",
    "sbb",
    "fractal",
    "uncertainty_exponent",
    "uncertainty_err",
];

/// A label per non-periodic kind, above every attractor id.
fn kind_label(k: Kind) -> u32 {
    match k {
        Kind::Periodic => 0,
        Kind::Unsettled => u32::MAX - 2,
        Kind::Irregular => u32::MAX - 1,
        Kind::Diverged => u32::MAX,
    }
}

/// One parameter set's label array over the grid of its starts in columns (i, j), or why it is
/// not a grid.
fn grid_of(
    t: &Table,
    rows: &[usize],
    labels: &[u32],
    (i, j): (usize, usize),
) -> std::result::Result<(Vec<u32>, usize, usize), String> {
    let distinct = |k: usize| {
        let mut v: Vec<f64> = rows.iter().map(|&r| t.value(r, k)).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let (xs, ys) = (distinct(i), distinct(j));
    let (nx, ny) = (xs.len(), ys.len());
    if nx * ny != rows.len() {
        return Err(format!(
            "its {} starts are not a grid over ({}, {}): {nx} × {ny} distinct values",
            rows.len(),
            Input::ALL[i].column(),
            Input::ALL[j].column()
        ));
    }
    let mut grid = vec![u32::MAX; nx * ny];
    let mut seen = vec![false; nx * ny];
    for &r in rows {
        let a = xs
            .binary_search_by(|v| v.total_cmp(&t.value(r, i)))
            .unwrap_or(0);
        let b = ys
            .binary_search_by(|v| v.total_cmp(&t.value(r, j)))
            .unwrap_or(0);
        if seen[b * nx + a] {
            return Err(format!(
                "its starts repeat a point of the grid over ({}, {})",
                Input::ALL[i].column(),
                Input::ALL[j].column()
            ));
        }
        seen[b * nx + a] = true;
        grid[b * nx + a] = labels[r];
    }
    Ok((grid, nx, ny))
}

/// Runs `analyze boundary`.
pub fn run(a: &BoundaryArgs) -> Result<()> {
    let tol = tol_of(a.tol.as_deref())?;
    let b: usize = a
        .box_size
        .trim()
        .parse()
        .ok()
        .filter(|&b| b >= 2)
        .ok_or_else(|| Error::invalid("--box", &a.box_size, "a whole number of cells ≥ 2"))?;
    crate::output::meta::check_sidecar(FLAG, &a.input)?;
    let t = read(FLAG, &a.input)?;
    let varying = t.varying_ics();
    if varying.len() != 2 {
        let names: Vec<&str> = varying.iter().map(|&k| Input::ALL[k].column()).collect();
        return Err(Error::invalid(
            FLAG,
            a.input.display(),
            format!(
                "a map needs two varying initial conditions and the file's are [{}]",
                names.join(", ")
            ),
        ));
    }
    let cols = (varying[0], varying[1]);
    let c = classify(&t.outcomes, t.groups.len(), tol);
    let labels: Vec<u32> = t
        .outcomes
        .iter()
        .zip(&c.labels)
        .map(|(o, &l)| {
            if o.kind == Kind::Periodic {
                l as u32
            } else {
                kind_label(o.kind)
            }
        })
        .collect();
    let per_group = c.attractors_per_group(t.groups.len());
    let mut out = Vec::new();
    for (g, key) in t.groups.iter().enumerate() {
        let rows: Vec<usize> = (0..t.outcomes.len())
            .filter(|&r| t.outcomes[r].group == g)
            .collect();
        let (grid, nx, ny) = grid_of(&t, &rows, &labels, cols).map_err(|why| {
            Error::invalid(
                FLAG,
                a.input.display(),
                format!("parameter set {}: {why}", g + 1),
            )
        })?;
        if b > nx.min(ny) {
            return Err(Error::invalid(
                "--box",
                b,
                format!("must not exceed the map's shorter side ({nx} × {ny} cells)"),
            ));
        }
        let e = basin_entropy(&grid, nx, ny, b);
        let u = uncertainty(&grid, nx, ny);
        let mut row = key.clone();
        row.extend([
            Input::ALL[cols.0].column().to_string(),
            Input::ALL[cols.1].column().to_string(),
            nx.to_string(),
            ny.to_string(),
            per_group[g].to_string(),
            b.to_string(),
            e.boxes.to_string(),
            e.boundary_boxes.to_string(),
            num(e.sb),
            num(e.sbb),
            (e.sbb > std::f64::consts::LN_2).to_string(),
            num(u.exponent),
            num(u.exponent_err),
        ]);
        out.push(row);
        if !a.quiet {
            let f: Vec<String> = u
                .points
                .iter()
                .map(|(k, f)| format!("f({k}) = {f:.4}"))
                .collect();
            crate::note!(
                "duffsweep analyze boundary: set {}: {nx} × {ny}, Sb = {:.4}, Sbb = {:.4}, α = {:.3} ± {:.3}; {}",
                g + 1,
                e.sb,
                e.sbb,
                u.exponent,
                u.exponent_err,
                f.join(", ")
            );
        }
    }
    let cols = Input::ALL.map(|i| i.column());
    let header: Vec<&str> = cols[..N_PARAMS].iter().chain(&OWN).copied().collect();
    write_table(a.output.as_deref(), &header, &out)
}
