//! The rows of a sweep's CSV: the 14 input columns (empty where the model lacks the input), then
//! the observables. The engine hands back `(Inputs, Observables)`; this is how the app writes them
//! (and how `analyze` writes rows that look like a sweep's).

use crate::engine::grid::Inputs;
use crate::engine::observables::{Observables, SectionPoint, Status};
use crate::error::Result;
use crate::models::{Input, Model};
use crate::output::tabular::{ColKind, Column, TableFormat, TableSink};
use std::path::Path;

/// Observable columns, after the 14 input columns.
pub const OBSERVABLE_COLUMNS: [&str; 11] = [
    "frequency",
    "amplitude",
    "peak",
    "phase_lag",
    "amplitude2",
    "freq_spread",
    "amp_spread",
    "settle_estimate",
    "period",
    "lyapunov",
    "status",
];

/// Columns of the sections file (`--sections`): one row per recorded crossing.
pub const SECTION_COLUMNS: [&str; 7] = ["row", "k", "t", "x", "v", "x2", "v2"];

/// The full header, in order.
pub fn header() -> Vec<&'static str> {
    Input::ALL
        .iter()
        .map(|i| i.column())
        .chain(OBSERVABLE_COLUMNS)
        .collect()
}

/// The 14 input cells of a row: each value in the shortest form that reads back exactly, empty
/// where the model lacks the input.
pub fn input_cells(model: Model, inp: &Inputs) -> impl Iterator<Item = String> + '_ {
    Input::ALL.iter().enumerate().map(move |(k, i)| {
        if model.uses(*i) {
            format!("{}", inp[k])
        } else {
            String::new()
        }
    })
}

/// What a column of a sweep's rows (or its sections file) holds: `row`, `k` and `period`
/// whole numbers, `status` text, the inputs exact numbers, the rest numbers to 10 digits.
pub fn kind_of(column: &str) -> ColKind {
    match column {
        "row" | "k" | "period" => ColKind::Int,
        "status" => ColKind::Text,
        c if Input::ALL.iter().any(|i| i.column() == c) => ColKind::Exact,
        _ => ColKind::Float,
    }
}

/// The columns of `names`, typed by [`kind_of`].
pub fn columns<'a>(names: &[&'a str]) -> Vec<Column<'a>> {
    names
        .iter()
        .map(|&name| Column {
            name,
            kind: kind_of(name),
        })
        .collect()
}

/// Rows per Parquet batch: their inputs and observables (about 230 bytes a row) stay in the
/// core's L2 cache while each of the ~26 columns reads them; whole chunks read column by column
/// would stream ~15 MB from memory per column.
const BATCH: usize = 1024;

/// The observable columns from `frequency` to `settle_estimate`: empty for a diverged
/// trajectory, `amplitude2` only for the coupled model.
const MEASURED: usize = 8;

/// A row's cells of the [`MEASURED`] columns.
#[inline(always)]
fn measured(model: Model, o: &Observables) -> [Option<f64>; MEASURED] {
    let m = o.status != Status::Diverged;
    let m2 = m && model == Model::Coupled;
    [
        m.then_some(o.frequency),
        m.then_some(o.amplitude),
        m.then_some(o.peak),
        m.then_some(o.phase_lag),
        m2.then_some(o.amplitude2),
        m.then_some(o.freq_spread),
        m.then_some(o.amp_spread),
        m.then_some(o.settle_estimate),
    ]
}

/// A sweep's rows (CSV or Parquet): the header, then one row per trajectory, streamed.
pub struct SweepSink {
    model: Model,
    out: TableSink,
    /// With `--shard`: the next row's number in the whole sweep (a first column `row`).
    row: Option<usize>,
}

impl SweepSink {
    /// Opens `path` (atomically) or stdout and writes the header; `first_row` (a shard's) adds
    /// a first column `row`, the row's number in the whole sweep.
    pub fn new(
        model: Model,
        format: TableFormat,
        path: Option<&Path>,
        first_row: Option<usize>,
    ) -> Result<SweepSink> {
        let mut h = header();
        if first_row.is_some() {
            h.insert(0, "row");
        }
        Ok(SweepSink {
            model,
            out: TableSink::new(format, &columns(&h), path)?,
            row: first_row,
        })
    }

    /// Writes one row per trajectory: row by row for CSV, column by column (in batches that
    /// end where the row groups do) for Parquet.
    pub fn write_rows(&mut self, inputs: &[Inputs], obs: &[Observables]) -> Result<()> {
        if self.out.room().is_some() {
            return self.write_columns(inputs, obs);
        }
        let out = &mut self.out;
        for (inp, o) in inputs.iter().zip(obs) {
            if let Some(r) = &mut self.row {
                out.int(Some(*r as i64));
                *r += 1;
            }
            for (k, i) in Input::ALL.iter().enumerate() {
                out.num(self.model.uses(*i).then_some(inp[k]));
            }
            for v in measured(self.model, o) {
                out.num(v);
            }
            out.int(o.period.map(|p| p as i64));
            out.num(o.lyapunov);
            out.text(Some(o.status.as_str()));
            out.end_row()?;
        }
        Ok(())
    }

    /// [`SweepSink::write_rows`] for Parquet: the same cells, a column at a time, [`BATCH`]
    /// rows at a time.
    fn write_columns(&mut self, inputs: &[Inputs], obs: &[Observables]) -> Result<()> {
        let (model, n) = (self.model, inputs.len().min(obs.len()));
        let mut done = 0;
        while done < n {
            let k = self.out.room().unwrap_or(n).min(n - done).min(BATCH);
            let (inp, o) = (&inputs[done..done + k], &obs[done..done + k]);
            let Some(mut b) = self.out.batch(k) else {
                break;
            };
            if let Some(r) = &mut self.row {
                b.int((*r..*r + k).map(|r| Some(r as i64)));
                *r += k;
            }
            for (j, i) in Input::ALL.iter().enumerate() {
                let uses = model.uses(*i);
                b.num(inp.iter().map(|x| uses.then_some(x[j])));
            }
            for j in 0..MEASURED {
                b.num(o.iter().map(|o| measured(model, o)[j]));
            }
            b.int(o.iter().map(|o| o.period.map(|p| p as i64)));
            b.num(o.iter().map(|o| o.lyapunov));
            b.text(o.iter().map(|o| Some(o.status.as_str())));
            b.end()?;
            done += k;
        }
        Ok(())
    }

    /// Flushes and, for a file, moves it into place (`meta` into a Parquet file's footer).
    /// Returns the file's size in bytes and its XXH64, for the sidecar.
    pub fn finish(self, meta: &[(&str, String)]) -> Result<(u64, u64)> {
        self.out.finish(meta)
    }
}

/// The sections file of a sweep (`--sections`): a row per recorded crossing, `row` the
/// trajectory's row number in the whole sweep (from 0), `k` the crossing's index among the
/// trajectory's recorded ones (oldest first), streamed chunk by chunk.
pub struct SectionSink {
    coupled: bool,
    out: TableSink,
}

impl SectionSink {
    /// Opens `path` (atomically) and writes the header.
    pub fn new(model: Model, format: TableFormat, path: &Path) -> Result<SectionSink> {
        Ok(SectionSink {
            coupled: model == Model::Coupled,
            out: TableSink::new(format, &columns(&SECTION_COLUMNS), Some(path))?,
        })
    }

    /// Writes the crossings of a chunk whose first row is `first_row`.
    pub fn write_chunk(&mut self, first_row: usize, sections: &[Vec<SectionPoint>]) -> Result<()> {
        let out = &mut self.out;
        for (r, pts) in sections.iter().enumerate() {
            for (k, p) in pts.iter().enumerate() {
                out.int(Some((first_row + r) as i64));
                out.int(Some(k as i64));
                out.num(Some(p.t));
                out.num(Some(p.x));
                out.num(Some(p.v));
                out.num(self.coupled.then_some(p.x2));
                out.num(self.coupled.then_some(p.v2));
                out.end_row()?;
            }
        }
        Ok(())
    }

    /// Flushes and moves the file into place.
    pub fn finish(self, meta: &[(&str, String)]) -> Result<(u64, u64)> {
        self.out.finish(meta)
    }
}
