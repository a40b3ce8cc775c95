//! `duffsweep analyze boundary`: how mixed a basin map is. Reads a grid sweep's CSV (or Parquet),
//! labels each start by its attractor (`analysis::attractors`, as `analyze attractors` does; each
//! non-periodic kind is a label of its own), lays each parameter set's starts out as the grid over
//! the two initial conditions that vary, and writes one row per parameter set: basin entropy,
//! boundary basin entropy and the uncertainty exponent (`analysis::basin_entropy`). Or reads the
//! labels file of `basins refine` (its full-resolution array, labelled already; the parameter set
//! from its sidecar) and writes its one row. Bad input: one sentence, exit code 2, no output. No
//! WGSL twin.

use crate::analysis::attractors::{classify, Kind};
use crate::analysis::basin_entropy::{basin_entropy, uncertainty};
use crate::app::attractors::{read, tol_of, Table, N_PARAMS};
use crate::app::cli::BoundaryArgs;
use crate::app::rows::write_table;
use crate::error::{Error, Result};
use crate::models::Input;
use crate::output::table::num;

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

/// The first bytes of a `basins refine` labels file.
const LABELS_MAGIC: &[u8] = b"duffsweep-labels ";
/// Labels of a labels file above this are non-periodic kinds (and an unknown periodic state).
const LABELS_KINDS: u8 = 250;

/// A labels file's array, its side lengths and the names of its axes; None when `bytes` are not
/// one (wrong header, or not NX·NY labels after it).
fn labels_file(bytes: &[u8]) -> Option<(Vec<u32>, usize, usize, String, String)> {
    let nl = bytes.iter().position(|&b| b == b'\n')?;
    let head = std::str::from_utf8(&bytes[..nl]).ok()?;
    let f: Vec<&str> = head.split(' ').collect();
    if f.len() != 10 || f[0] != "duffsweep-labels" || f[1] != "1" {
        return None;
    }
    let (nx, ny): (usize, usize) = (f[2].parse().ok()?, f[3].parse().ok()?);
    let lab = &bytes[nl + 1..];
    if nx.checked_mul(ny)? != lab.len() {
        return None;
    }
    let grid = lab
        .iter()
        .map(|&l| {
            if l > LABELS_KINDS {
                u32::MAX - (255 - l as u32)
            } else {
                l as u32
            }
        })
        .collect();
    Some((grid, nx, ny, f[4].to_string(), f[7].to_string()))
}

/// `--box`, checked against the map's sides.
fn box_of(text: &str, nx: usize, ny: usize) -> Result<usize> {
    let b: usize = text
        .trim()
        .parse()
        .ok()
        .filter(|&b| b >= 2)
        .ok_or_else(|| Error::invalid("--box", text, "a whole number of cells ≥ 2"))?;
    if b > nx.min(ny) {
        return Err(Error::invalid(
            "--box",
            b,
            format!("must not exceed the map's shorter side ({nx} × {ny} cells)"),
        ));
    }
    Ok(b)
}

/// One summary row: the parameter cells `key`, then the map's measures (and the note on stderr).
#[allow(clippy::too_many_arguments)]
fn summary(
    key: Vec<String>,
    (map_x, map_y): (&str, &str),
    grid: &[u32],
    (nx, ny): (usize, usize),
    attractors: usize,
    b: usize,
    set: usize,
    quiet: bool,
) -> Vec<String> {
    let e = basin_entropy(grid, nx, ny, b);
    let u = uncertainty(grid, nx, ny);
    let mut row = key;
    row.extend([
        map_x.to_string(),
        map_y.to_string(),
        nx.to_string(),
        ny.to_string(),
        attractors.to_string(),
        b.to_string(),
        e.boxes.to_string(),
        e.boundary_boxes.to_string(),
        num(e.sb),
        num(e.sbb),
        (e.sbb > std::f64::consts::LN_2).to_string(),
        num(u.exponent),
        num(u.exponent_err),
    ]);
    if !quiet {
        let f: Vec<String> = u
            .points
            .iter()
            .map(|(k, f)| format!("f({k}) = {f:.4}"))
            .collect();
        // α needs a boundary to count uncertain boxes on, at two scales at least.
        let alpha = if u.exponent.is_finite() {
            format!("α = {:.3} ± {:.3}", u.exponent, u.exponent_err)
        } else {
            "α not defined (no basin boundary in the map, or too few scales to fit)".to_string()
        };
        crate::note!(
            "duffsweep analyze boundary: set {set}: {nx} × {ny}, Sb = {:.4}, Sbb = {:.4}, {alpha}; {}",
            e.sb,
            e.sbb,
            f.join(", ")
        );
    }
    row
}

fn header() -> Vec<&'static str> {
    let cols = Input::ALL.map(|i| i.column());
    cols[..N_PARAMS].iter().chain(&OWN).copied().collect()
}

/// `analyze boundary` of a `basins refine` labels file: one row, the parameter set from its
/// sidecar (empty cells without one).
fn run_labels(a: &BoundaryArgs, bytes: &[u8]) -> Result<()> {
    if let Some(t) = &a.tol {
        return Err(Error::invalid(
            "--tol",
            t,
            "clusters a sweep's rows; a labels file of basins refine is labelled already",
        ));
    }
    let (grid, nx, ny, map_x, map_y) = labels_file(bytes).ok_or_else(|| {
        Error::invalid(
            FLAG,
            a.input.display(),
            "is not a labels file of basins refine (its header or its size is wrong)",
        )
    })?;
    let b = box_of(&a.box_size, nx, ny)?;
    // The sidecar gives the parameter set; without one the cells stay empty, but one that is
    // there and unreadable is bad input, not silently no parameters.
    let side = crate::output::meta::sidecar_path(&a.input);
    let params: Vec<(String, f64)> = match std::fs::read_to_string(&side) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        read => read
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| serde_json::from_value(v["parameters"].clone()).ok())
            .ok_or_else(|| {
                Error::invalid(
                    FLAG,
                    a.input.display(),
                    format!(
                        "has a sidecar {} that is not the JSON basins refine writes (its parameters unreadable); restore it, or remove it to leave the parameter cells empty",
                        side.display()
                    ),
                )
            })?,
    };
    let key: Vec<String> = Input::ALL[..N_PARAMS]
        .iter()
        .map(|i| {
            params
                .iter()
                .find(|p| p.0 == i.column())
                .map_or(String::new(), |p| format!("{}", p.1))
        })
        .collect();
    let mut ids: Vec<u32> = grid
        .iter()
        .copied()
        .filter(|&l| l <= LABELS_KINDS as u32)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    let row = summary(
        key,
        (&map_x, &map_y),
        &grid,
        (nx, ny),
        ids.len(),
        b,
        1,
        a.quiet,
    );
    write_table(a.output.as_deref(), &header(), &[row])
}

/// Runs `analyze boundary`.
pub fn run(a: &BoundaryArgs) -> Result<()> {
    let mut head = [0u8; LABELS_MAGIC.len()];
    let is_labels = std::fs::File::open(&a.input)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .is_ok()
        && head == LABELS_MAGIC;
    if is_labels {
        let bytes = std::fs::read(&a.input).map_err(|e| Error::Io {
            path: a.input.display().to_string(),
            source: e,
        })?;
        return run_labels(a, &bytes);
    }
    let tol = tol_of(a.tol.as_deref())?;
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
        let b = box_of(&a.box_size, nx, ny)?;
        out.push(summary(
            key.clone(),
            (Input::ALL[cols.0].column(), Input::ALL[cols.1].column()),
            &grid,
            (nx, ny),
            per_group[g],
            b,
            g + 1,
            a.quiet,
        ));
    }
    write_table(a.output.as_deref(), &header(), &out)
}
