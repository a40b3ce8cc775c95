//! `duffsweep analyze attractors`: reads a `sweep` CSV, groups its rows by parameter set,
//! clusters each group's settled rows into attractors (`analysis::attractors`), and writes one
//! summary row per attractor (and per non-periodic kind present), optionally the input rows
//! with their attractor id, and a basin map over two input columns or a bifurcation diagram
//! over one parameter (PNG + SVG). Bad input: one sentence, exit code 2, no output. No WGSL
//! twin.

use crate::analysis::attractors::{
    attractors_per_group, not_settled, Basin, Clusters, Kind, Outcome, Scales, COORDS,
};
use crate::app::cli::AttractorArgs;
use crate::app::rows::write_table;
use crate::config::range::parse_single;
use crate::engine::grid::N_INPUTS;
use crate::engine::observables::Observables;
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::output::plot::{render, Figure, Legend, Panel, Series, Style};
use crate::output::table::num;
use crate::output::tabular::{ColKind, TableFormat, TableReader, TableSink};
use crate::output::AtomicFile;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Number of parameter columns (`phi0` … `j2`; a group is one combination of them); the other
/// four inputs are the initial conditions.
pub(crate) const N_PARAMS: usize = Input::X0 as usize;
/// Observable columns read, in `Outcome::point` order.
const POINT_COLUMNS: [&str; COORDS] = ["frequency", "amplitude", "amplitude2", "phase_lag"];
/// Most parameter sets one map draws (one panel each).
const MAX_PANELS: usize = 16;

/// The summary's own columns, between the parameter columns and the initial conditions.
const SUMMARY_OWN: [&str; 9] = [
    "attractor",
    "kind",
    "count",
    "fraction",
    "frequency",
    "amplitude",
    "amplitude2",
    "phase_lag",
    "spread",
];

/// The summary's header: the ten parameter columns, `SUMMARY_OWN`, the four initial conditions.
pub fn summary_header() -> Vec<&'static str> {
    let cols = Input::ALL.map(|i| i.column());
    cols[..N_PARAMS]
        .iter()
        .chain(&SUMMARY_OWN)
        .chain(&cols[N_PARAMS..])
        .copied()
        .collect()
}

/// A sweep file's rows in clustering terms, one pass at a time: the columns found in its header
/// and its parameter sets as numbered in order of first appearance (the same in every pass).
pub(crate) struct Rows {
    flag: &'static str,
    path: PathBuf,
    /// Column index of each input (`Input::ALL` order), of each point column, and of `status`.
    inputs: [usize; N_INPUTS],
    point: [usize; COORDS],
    status: usize,
    index: HashMap<Vec<String>, usize>,
    /// Each group's parameter cells (as written).
    pub(crate) groups: Vec<Vec<String>>,
    /// The rows the first pass read: a later pass must read the same.
    first_pass: Option<usize>,
}

/// One row: where it ended (its group set) and its initial conditions x0, v0, x2_0, v2_0 (NaN
/// where empty; the sweep writes them in the shortest form that reads back exactly, so printing
/// them again with `{}` gives the same text).
pub(crate) struct Row {
    pub(crate) outcome: Outcome,
    pub(crate) ics: [f64; 4],
}

impl Rows {
    /// Opens a sweep CSV or Parquet file and checks its header; `flag` names the file in an
    /// error (the subcommand's INPUT).
    pub(crate) fn open(flag: &'static str, path: &Path) -> Result<Rows> {
        let bad = |why: String| Error::invalid(flag, path.display(), why);
        let r = TableReader::open(path).map_err(bad)?;
        let h = r.headers().clone();
        crate::config::flags::check_header(flag, &path.display().to_string(), h.iter())?;
        let col = |name: &str| {
            h.iter().position(|c| c == name).ok_or_else(|| {
                bad(format!(
                    "has no '{name}' column; expected a CSV written by duffsweep sweep"
                ))
            })
        };
        let mut inputs = [0usize; N_INPUTS];
        for (k, i) in Input::ALL.iter().enumerate() {
            inputs[k] = col(i.column())?;
        }
        let mut point = [0usize; COORDS];
        for (k, c) in POINT_COLUMNS.iter().enumerate() {
            point[k] = col(c)?;
        }
        Ok(Rows {
            flag,
            path: path.to_path_buf(),
            inputs,
            point,
            status: col("status")?,
            index: HashMap::new(),
            groups: Vec::new(),
            first_pass: None,
        })
    }

    /// Reads the file once, calling `f(row, record, parsed)` for each row in order; returns the
    /// number of rows (an error where there are none). Memory: the parameter sets, not the rows.
    pub(crate) fn pass(
        &mut self,
        mut f: impl FnMut(usize, &csv::StringRecord, Row) -> Result<()>,
    ) -> Result<usize> {
        let (flag, path) = (self.flag, self.path.clone());
        let bad = |why: String| Error::invalid(flag, path.display(), why);
        let mut r = TableReader::open(&path).map_err(bad)?;
        let mut n = 0;
        for (row, rec) in r.records().enumerate() {
            let rec = rec.map_err(bad)?;
            let parsed = self.parse(row, &rec).map_err(bad)?;
            f(row, &rec, parsed)?;
            n += 1;
        }
        if n == 0 {
            return Err(bad("has no rows".into()));
        }
        match self.first_pass {
            Some(n0) if n0 != n => {
                return Err(bad(format!(
                    "changed while being read ({n0} rows, then {n})"
                )))
            }
            _ => self.first_pass = Some(n),
        }
        Ok(n)
    }

    fn parse(&mut self, row: usize, rec: &csv::StringRecord) -> std::result::Result<Row, String> {
        let get = |i: usize| rec.get(i).unwrap_or("");
        // Input cells are numbers or empty (an input the model lacks).
        for (k, inp) in Input::ALL.iter().enumerate() {
            let c = get(self.inputs[k]).trim();
            if !c.is_empty() && !c.parse::<f64>().is_ok_and(f64::is_finite) {
                return Err(format!(
                    "row {}, column {}: '{c}' is not a finite number",
                    row + 1,
                    inp.column()
                ));
            }
        }
        let key: Vec<String> = (0..N_PARAMS)
            .map(|k| get(self.inputs[k]).to_string())
            .collect();
        if self.first_pass.is_some() && !self.index.contains_key(&key) {
            let why = "has a parameter set the first pass did not see";
            return Err(format!("changed while being read (row {} {why})", row + 1));
        }
        let group = match self.index.get(&key) {
            Some(&g) => g,
            None => {
                let g = self.groups.len();
                self.index.insert(key.clone(), g);
                self.groups.push(key);
                g
            }
        };
        let st = get(self.status);
        let kind = Kind::parse(st).ok_or_else(|| {
            format!(
                "has status '{st}' at row {}; allowed: ok, unsettled, irregular, subharmonic, chaotic, diverged",
                row + 1
            )
        })?;
        let mut p = [0.0; COORDS];
        for k in 0..COORDS {
            p[k] = cell_num(get(self.point[k]));
        }
        if kind == Kind::Periodic && !(p[0].is_finite() && p[1].is_finite() && p[3].is_finite()) {
            return Err(format!(
                "has a settled row ({}) without frequency, amplitude and phase_lag",
                row + 1
            ));
        }
        Ok(Row {
            outcome: Outcome {
                group,
                kind,
                point: p,
            },
            ics: std::array::from_fn(|j| cell_num(get(self.inputs[N_PARAMS + j]))),
        })
    }
}

/// Row `r`'s value of input `k` (`Input::ALL` order): its initial condition, or its parameter
/// set's value (NaN where empty).
fn value_of(groups: &[Vec<String>], o: &Outcome, ics: &[f64; 4], k: usize) -> f64 {
    if k >= N_PARAMS {
        ics[k - N_PARAMS]
    } else {
        cell_num(&groups[o.group][k])
    }
}

/// Tracks which initial-condition columns differ between the rows seen.
#[derive(Default)]
struct Varying {
    first: Option<[f64; 4]>,
    differs: [bool; 4],
}

impl Varying {
    fn see(&mut self, ics: &[f64; 4]) {
        let first = *self.first.get_or_insert(*ics);
        for j in 0..4 {
            self.differs[j] |= ics[j].total_cmp(&first[j]).is_ne();
        }
    }
    /// The varying columns as `Input::ALL` indices.
    fn columns(&self) -> Vec<usize> {
        (0..4)
            .filter(|&j| self.differs[j])
            .map(|j| N_PARAMS + j)
            .collect()
    }
}

/// A sweep file held in memory (for the tools that need every row at once: boundary maps).
pub(crate) struct Table {
    /// Each group's parameter cells (as written), in order of first appearance.
    pub(crate) groups: Vec<Vec<String>>,
    pub(crate) outcomes: Vec<Outcome>,
    /// Each row's initial conditions (as in `Row`).
    pub(crate) ics: Vec<[f64; 4]>,
}

impl Table {
    /// The initial-condition columns (`Input::ALL` indices) whose values differ between rows.
    pub(crate) fn varying_ics(&self) -> Vec<usize> {
        let mut v = Varying::default();
        for ic in &self.ics {
            v.see(ic);
        }
        v.columns()
    }

    /// Row `r`'s value of input `k` (`Input::ALL` order).
    pub(crate) fn value(&self, r: usize, k: usize) -> f64 {
        value_of(&self.groups, &self.outcomes[r], &self.ics[r], k)
    }
}

fn cell_num(s: &str) -> f64 {
    let t = s.trim();
    if t.is_empty() {
        f64::NAN
    } else {
        t.parse().unwrap_or(f64::NAN)
    }
}

/// Reads a whole sweep file into memory; `flag` names the file in an error.
pub(crate) fn read(flag: &'static str, path: &Path) -> Result<Table> {
    let mut rows = Rows::open(flag, path)?;
    let (mut outcomes, mut ics) = (Vec::new(), Vec::new());
    rows.pass(|_, _, r| {
        outcomes.push(r.outcome);
        ics.push(r.ics);
        Ok(())
    })?;
    Ok(Table {
        groups: rows.groups,
        outcomes,
        ics,
    })
}

/// The two map columns: the given ones (input columns), or the two initial conditions that
/// vary in the file.
fn map_columns(a: &AttractorArgs) -> Result<Option<(usize, usize)>> {
    if a.plot.is_none() {
        if let Some(m) = &a.map {
            return Err(Error::invalid(
                "--map",
                m,
                "draws with --plot; give --plot STEM",
            ));
        }
        return Ok(None);
    }
    let Some(m) = &a.map else {
        return Ok(Some((usize::MAX, usize::MAX)));
    };
    let parts: Vec<&str> = m.split(',').map(str::trim).collect();
    let idx = |s: &str| Input::ALL.iter().position(|i| i.column() == s);
    match parts.as_slice() {
        [x, y] if x != y => match (idx(x), idx(y)) {
            (Some(i), Some(j)) => Ok(Some((i, j))),
            _ => Err(Error::invalid(
                "--map",
                m,
                "give two input columns (phi0, f0, omega_drive, alpha, q_inv, beta, omega2, q2_inv, j1, j2, x0, v0, x2_0, v2_0)",
            )),
        },
        _ => Err(Error::invalid(
            "--map",
            m,
            "give two different input columns, e.g. x0,v0",
        )),
    }
}

/// Where a trajectory ended, from the engine's observables, for the clustering (group 0).
pub(crate) fn outcome(model: Model, o: &Observables) -> Outcome {
    Outcome {
        group: 0,
        kind: Kind::parse(o.status.as_str()).unwrap_or(Kind::Unsettled),
        point: [
            o.frequency,
            o.amplitude,
            if model == Model::Coupled {
                o.amplitude2
            } else {
                f64::NAN
            },
            o.phase_lag,
        ],
    }
}

/// `--tol` of the clustering: 0 < tol ≤ 0.1, default 1e-3.
pub(crate) fn tol_of(text: Option<&str>) -> Result<f64> {
    let tol = match text {
        None => 1e-3,
        Some(s) => parse_single("--tol", s)?,
    };
    if !(tol > 0.0 && tol <= 0.1) {
        return Err(Error::invalid("--tol", tol, "must satisfy 0 < tol ≤ 0.1"));
    }
    Ok(tol)
}

/// Runs `analyze attractors`.
pub fn run(a: &AttractorArgs) -> Result<()> {
    let tol = tol_of(a.tol.as_deref())?;
    let diagram = match (&a.diagram, &a.plot, &a.map) {
        (None, _, _) => None,
        (Some(d), None, _) => {
            return Err(Error::invalid(
                "--diagram",
                d,
                "draws with --plot; give --plot STEM",
            ))
        }
        (Some(d), _, Some(_)) => {
            return Err(Error::invalid(
                "--diagram",
                d,
                "draws a diagram, --map a map: give one of them",
            ))
        }
        (Some(d), Some(_), None) => {
            let k = Input::ALL[..N_PARAMS]
                .iter()
                .position(|i| i.column() == d.trim())
                .ok_or_else(|| {
                    Error::invalid(
                        "--diagram",
                        d,
                        "give a parameter column (phi0, f0, omega_drive, alpha, q_inv, beta, omega2, q2_inv, j1, j2)",
                    )
                })?;
            Some(k)
        }
    };
    let mut map = if diagram.is_some() {
        None
    } else {
        map_columns(a)?
    };
    crate::output::meta::check_sidecar("analyze attractors INPUT", &a.input)?;
    // Pass 1: the parameter sets, the scales, the varying initial conditions.
    let mut rows = Rows::open("analyze attractors INPUT", &a.input)?;
    let mut scales = Scales::new(tol);
    let mut varying = Varying::default();
    let n = rows.pass(|_, _, r| {
        scales.observe(&r.outcome);
        varying.see(&r.ics);
        Ok(())
    })?;
    let groups = rows.groups.len();
    if map == Some((usize::MAX, usize::MAX)) {
        // Default map: the varying initial conditions.
        let varying = varying.columns();
        if varying.len() != 2 {
            let names: Vec<&str> = varying.iter().map(|&k| Input::ALL[k].column()).collect();
            return Err(Error::invalid(
                "--plot",
                a.plot.as_ref().unwrap().display(),
                format!(
                    "the map needs two varying columns and the file's varying initial conditions are [{}]; give --map X,Y",
                    names.join(", ")
                ),
            ));
        }
        map = Some((varying[0], varying[1]));
    }
    if let (Some(stem), Some(_)) = (&a.plot, map) {
        if groups > MAX_PANELS {
            return Err(Error::invalid(
                "--plot",
                stem.display(),
                format!(
                    "a map draws at most {MAX_PANELS} parameter sets and {} has {groups}",
                    a.input.display(),
                ),
            ));
        }
    }
    if let (Some(_), Some(k)) = (&a.plot, diagram) {
        check_diagram(&rows.groups, k, &a.input)?;
    }
    // Pass 2: the cells; the initial conditions of each cell's first row.
    let mut clusterer = scales.finish(groups);
    let mut first_ics: HashMap<usize, [f64; 4]> = HashMap::new();
    rows.pass(|i, _, r| {
        if clusterer.add(i, &r.outcome) {
            first_ics.insert(i, r.ics);
        }
        Ok(())
    })?;
    let c = clusterer.finish();
    if let (Some(stem), Some((i, j))) = (&a.plot, map) {
        // Pass 3: each row's place on the map and its label (the map's pixels need them all).
        let mut points = Vec::with_capacity(n);
        let g = rows.groups.clone();
        rows.pass(|_, _, r| {
            let o = r.outcome;
            points.push(MapPoint {
                group: o.group,
                kind: o.kind,
                label: c.label(&o),
                x: value_of(&g, &o, &r.ics, i),
                y: value_of(&g, &o, &r.ics, j),
            });
            Ok(())
        })?;
        draw_map(
            &rows.groups,
            &c.basins,
            &points,
            (i, j),
            tol,
            &a.input,
            stem,
        )?;
    }
    if let (Some(stem), Some(k)) = (&a.plot, diagram) {
        draw_diagram(&rows.groups, &c.basins, n, k, tol, &a.input, stem)?;
    }
    if let Some(p) = &a.labels {
        write_labels(&mut rows, &c, p)?;
    }
    let out: Vec<Vec<String>> = c
        .basins
        .iter()
        .map(|b| {
            let mut r = rows.groups[b.group].clone();
            r.push(if b.kind == Kind::Periodic {
                b.id.to_string()
            } else {
                String::new()
            });
            r.push(b.kind.name().to_string());
            r.push(b.count.to_string());
            r.push(num(b.fraction));
            r.extend(b.mean.iter().map(|&v| num(v)));
            r.push(num(b.spread));
            // The initial conditions of its first member: a start that reaches it.
            r.extend(first_ics[&b.first].iter().map(|&v| {
                if v.is_nan() {
                    String::new()
                } else {
                    format!("{v}")
                }
            }));
            r
        })
        .collect();
    if !a.quiet {
        let per_group = attractors_per_group(&c.basins, groups);
        let unsettled = not_settled(&c.basins);
        crate::note!(
            "duffsweep analyze: {n} trajectories, {groups} parameter sets, {} attractors ({} sets \
             with several), {unsettled} trajectories not settled",
            per_group.iter().sum::<usize>(),
            per_group.iter().filter(|&&n| n > 1).count()
        );
    }
    write_table(a.output.as_deref(), &summary_header(), &out)
}

/// The input file again (CSV or Parquet), each row with its attractor id appended (0 where not
/// settled), as CSV; streamed.
fn write_labels(rows: &mut Rows, c: &Clusters, out: &Path) -> Result<()> {
    let r = TableReader::open(&rows.path)
        .map_err(|e| Error::invalid("INPUT", rows.path.display(), e))?;
    let mut h = r.headers().clone();
    drop(r);
    h.push_field("attractor");
    if TableFormat::of_path(out) == TableFormat::Parquet {
        return write_labels_parquet(rows, c, out, &h);
    }
    let mut f = AtomicFile::create(out)?;
    {
        let mut w = csv::Writer::from_writer(std::io::BufWriter::new(f.writer()));
        w.write_record(&h)?;
        rows.pass(|_, rec, row| {
            let mut rec = rec.clone();
            rec.push_field(&c.label(&row.outcome).to_string());
            w.write_record(&rec)?;
            Ok(())
        })?;
        w.flush().map_err(|e| Error::Io {
            path: out.display().to_string(),
            source: e,
        })?;
    }
    f.commit()
}

/// [`write_labels`] to a Parquet file (`--labels FILE.parquet`): the rows' columns typed as a
/// sweep's (`rows::kind_of`), `attractor` a whole number.
fn write_labels_parquet(
    rows: &mut Rows,
    c: &Clusters,
    out: &Path,
    h: &csv::StringRecord,
) -> Result<()> {
    let names: Vec<&str> = h.iter().collect();
    let mut cols = crate::app::rows::columns(&names);
    if let Some(last) = cols.last_mut() {
        last.kind = ColKind::Int;
    }
    let mut sink = TableSink::new(TableFormat::Parquet, &cols, Some(out))?;
    let input = rows.path.display().to_string();
    rows.pass(|k, rec, row| {
        for (j, cell) in rec.iter().enumerate() {
            sink.cell(cell).map_err(|e| {
                Error::invalid(
                    "INPUT",
                    &input,
                    format!(
                        "row {}, column {}: {e}, for --labels FILE.parquet",
                        k + 1,
                        names[j]
                    ),
                )
            })?;
        }
        sink.int(Some(c.label(&row.outcome) as i64));
        sink.end_row()
    })?;
    sink.finish(&[]).map(|_| ())
}

/// Colours of attractors 1, 2, …, then of the non-periodic kinds.
pub(crate) const PALETTE: [(u8, u8, u8); 8] = [
    (30, 90, 200),
    (230, 130, 20),
    (20, 150, 70),
    (200, 40, 40),
    (140, 80, 190),
    (20, 170, 190),
    (190, 170, 20),
    (230, 110, 170),
];

fn kind_colour(k: Kind) -> (u8, u8, u8) {
    match k {
        Kind::Periodic => (0, 0, 0),
        Kind::Unsettled => (200, 200, 200),
        Kind::Irregular => (110, 110, 110),
        Kind::Diverged => (20, 20, 20),
    }
}

/// The grid spacing of a map axis: the smallest positive gap between its distinct values (1
/// when there is a single value).
fn spacing(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(|a, b| a.total_cmp(b));
    v.dedup();
    let d = v
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    if d.is_finite() && d > 0.0 {
        d
    } else {
        1.0
    }
}

/// One row on a basin map.
struct MapPoint {
    group: usize,
    kind: Kind,
    label: usize,
    x: f64,
    y: f64,
}

fn draw_map(
    groups: &[Vec<String>],
    basins: &[Basin],
    points: &[MapPoint],
    (i, j): (usize, usize),
    tol: f64,
    input: &Path,
    stem: &Path,
) -> Result<()> {
    let (xi, yi) = (Input::ALL[i], Input::ALL[j]);
    // Parameter columns that differ between groups title the panels.
    let differs: Vec<usize> = (0..N_PARAMS)
        .filter(|&k| groups.iter().any(|g| g[k] != groups[0][k]))
        .collect();
    let mut panels = Vec::new();
    for (g, key) in groups.iter().enumerate() {
        let rows: Vec<&MapPoint> = points.iter().filter(|p| p.group == g).collect();
        let dx = spacing(rows.iter().map(|p| p.x).collect());
        let dy = spacing(rows.iter().map(|p| p.y).collect());
        let mut series = Vec::new();
        for b in basins.iter().filter(|b| b.group == g) {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|p| p.kind == b.kind && (b.kind != Kind::Periodic || p.label == b.id))
                .map(|p| (p.x, p.y))
                .collect();
            let (label, colour) = if b.kind == Kind::Periodic {
                let mut l = format!("{}: Ω = {:.4}, A = {:.4}", b.id, b.mean[0], b.mean[1]);
                if b.mean[2].is_finite() {
                    l.push_str(&format!(", A2 = {:.4}", b.mean[2]));
                }
                l.push_str(&format!(" ({:.1} %)", 100.0 * b.fraction));
                (l, PALETTE[(b.id - 1) % PALETTE.len()])
            } else {
                (
                    format!("{} ({:.1} %)", b.kind.name(), 100.0 * b.fraction),
                    kind_colour(b.kind),
                )
            };
            series.push(Series::new(Some(&label), Style::Cell(dx, dy), colour, pts));
        }
        let (mut xs, mut ys) = (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        );
        for p in &rows {
            if p.x.is_finite() && p.y.is_finite() {
                xs = (xs.0.min(p.x), xs.1.max(p.x));
                ys = (ys.0.min(p.y), ys.1.max(p.y));
            }
        }
        let title = if differs.is_empty() {
            "basins".to_string()
        } else {
            differs
                .iter()
                .map(|&k| format!("{} = {}", Input::ALL[k].column(), short(&key[k])))
                .collect::<Vec<_>>()
                .join(", ")
        };
        panels.push(Panel {
            title,
            x_label: xi.column().to_string(),
            y_label: yi.column().to_string(),
            series,
            x_range: xs
                .0
                .is_finite()
                .then_some((xs.0 - 0.5 * dx, xs.1 + 0.5 * dx)),
            y_range: ys
                .0
                .is_finite()
                .then_some((ys.0 - 0.5 * dy, ys.1 + 0.5 * dy)),
            legend: Some(Legend::UpperRight),
            ..Default::default()
        });
    }
    let cols = panels.len().clamp(1, 2);
    let fig = Figure {
        title: format!("Basins of attraction: {} (tol {tol:e})", file_label(input)),
        params: params_line(groups, &differs),
        panels,
        cols,
        panel_size: (720, 620),
    };
    render(&fig, stem)
}

/// A diagram against parameter column `k` needs a file whose parameter sets differ in `k` only,
/// and a value of it in each.
fn check_diagram(groups: &[Vec<String>], k: usize, input: &Path) -> Result<()> {
    let name = Input::ALL[k].column();
    let bad = |why: String| Error::invalid("--diagram", name, why);
    if let Some(other) =
        (0..N_PARAMS).find(|&j| j != k && groups.iter().any(|g| g[j] != groups[0][j]))
    {
        return Err(bad(format!(
            "the parameter sets of {} also differ in {}; a diagram needs a sweep of one parameter",
            input.display(),
            Input::ALL[other].column()
        )));
    }
    if groups.iter().any(|g| !cell_num(&g[k]).is_finite()) {
        return Err(bad(format!("is empty in {}", input.display())));
    }
    Ok(())
}

/// The bifurcation diagram: every attractor of every parameter set, its Ω, A (and A2) against
/// parameter column `k`; black where it is the only one, one colour per rank (1 = the smallest
/// amplitude) where several coexist.
fn draw_diagram(
    groups: &[Vec<String>],
    basins: &[Basin],
    n_rows: usize,
    k: usize,
    tol: f64,
    input: &Path,
    stem: &Path,
) -> Result<()> {
    let name = Input::ALL[k].column();
    let xs: Vec<f64> = groups.iter().map(|g| cell_num(&g[k])).collect();
    let coupled = basins.iter().any(|b| b.mean[2].is_finite());
    let ranks = basins.iter().map(|b| b.id).max().unwrap_or(0);
    let mut panels = Vec::new();
    let coords: &[(usize, &str)] = if coupled {
        &[(0, "Ω"), (1, "A1"), (2, "A2")]
    } else {
        &[(0, "Ω"), (1, "A")]
    };
    // Attractors per parameter set: where there is one, black; where several coexist, one
    // colour per rank, so the multistable windows stand out.
    let per_group = attractors_per_group(basins, groups.len());
    for &(q, label) in coords {
        let pick = |single: bool, id: usize| -> Vec<(f64, f64)> {
            basins
                .iter()
                .filter(|b| {
                    b.kind == Kind::Periodic
                        && (per_group[b.group] == 1) == single
                        && (single || b.id == id)
                })
                .map(|b| (xs[b.group], b.mean[q]))
                .collect()
        };
        let mut series = vec![Series::new(
            Some("the only attractor"),
            Style::Filled(3),
            (0, 0, 0),
            pick(true, 0),
        )];
        for id in 1..=ranks {
            let pts = pick(false, id);
            if pts.is_empty() {
                continue;
            }
            let l = if id == 1 {
                "coexisting: 1 (smallest A)".to_string()
            } else {
                format!("coexisting: {id}")
            };
            series.push(Series::new(
                Some(&l),
                Style::Filled(3),
                PALETTE[(id - 1) % PALETTE.len()],
                pts,
            ));
        }
        panels.push(Panel {
            title: format!("{label} of the attractors"),
            x_label: name.to_string(),
            y_label: label.to_string(),
            series,
            legend: Some(Legend::Best),
            ..Default::default()
        });
    }
    let unsettled = not_settled(basins);
    let fig = Figure {
        title: format!(
            "Attractors against {name}: {} (tol {tol:e}; {} of {} trajectories not settled)",
            file_label(input),
            unsettled,
            n_rows
        ),
        params: params_line(groups, &[k]),
        cols: panels.len(),
        panels,
        panel_size: (560, 480),
    };
    render(&fig, stem)
}

/// The file's name for a figure title.
fn file_label(input: &Path) -> String {
    input
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The figure's parameter line: the parameters every set shares (all but `skip`), as
/// `name = value`.
fn params_line(groups: &[Vec<String>], skip: &[usize]) -> String {
    (0..N_PARAMS)
        .filter(|k| !skip.contains(k) && !groups[0][*k].is_empty())
        .map(|k| format!("{} = {}", Input::ALL[k].column(), short(&groups[0][k])))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A parameter cell shortened for a title (6 decimals, trailing zeros dropped).
fn short(s: &str) -> String {
    match s.trim().parse::<f64>() {
        Ok(v) => {
            let f = format!("{v:.6}");
            f.trim_end_matches('0').trim_end_matches('.').to_string()
        }
        Err(_) => s.to_string(),
    }
}
