//! The rows of a sweep's CSV: the 14 input columns (empty where the model lacks the input), then
//! the observables. The engine hands back `(Inputs, Observables)`; this is how the app writes them
//! (and how `analyze` writes rows that look like a sweep's).

use crate::engine::grid::Inputs;
use crate::engine::observables::{Observables, SectionPoint, Status};
use crate::error::Result;
use crate::models::{Input, Model};
use crate::output::tabular::{ColKind, Column, CsvRows, TableFormat, TableSink};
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

/// A whole table of `analyze`, `basins` or `reproduce` (`output::table::write_table`), the
/// columns a sweep also has (its inputs, `status`) typed in a Parquet file as [`kind_of`] types
/// the sweep's; the rest typed from their cells (a name such as `period` may mean other things
/// there).
pub fn write_table(
    path: Option<&std::path::Path>,
    header: &[&str],
    rows: &[Vec<String>],
) -> crate::error::Result<()> {
    crate::output::table::write_table(path, header, rows, |c| {
        Some(kind_of(c)).filter(|k| matches!(k, ColKind::Exact | ColKind::Text))
    })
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

/// Rows per task of a sweep's CSV, and rows laid out before they are written (about 10 MB of
/// text: two tasks a core on 16 cores).
const CSV_BLOCK: usize = 2048;
const CSV_WINDOW: usize = 32 * CSV_BLOCK;

/// A sweep's CSV records of `inputs`, `obs` into `out`, numbered from `row` (a shard's `row`
/// column) if given.
fn lay_out_rows(
    rows: &mut CsvRows,
    out: &mut Vec<u8>,
    model: Model,
    row: Option<usize>,
    inputs: &[Inputs],
    obs: &[Observables],
) {
    for (j, (inp, o)) in inputs.iter().zip(obs).enumerate() {
        if let Some(r) = row {
            rows.int(out, Some((r + j) as i64));
        }
        for (k, i) in Input::ALL.iter().enumerate() {
            rows.num(out, model.uses(*i).then_some(inp[k]));
        }
        for v in measured(model, o) {
            rows.num(out, v);
        }
        rows.int(out, o.period.map(|p| p as i64));
        rows.num(out, o.lyapunov);
        rows.text(out, Some(o.status.as_str()));
        rows.end_row(out);
    }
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
            self.write_columns(inputs, obs)
        } else {
            self.write_csv(inputs, obs)
        }
    }

    /// [`SweepSink::write_rows`] cell by cell, row by row (either format; the reference the
    /// tests hold the faster paths to).
    #[cfg(test)]
    fn write_cells(&mut self, inputs: &[Inputs], obs: &[Observables]) -> Result<()> {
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

    /// [`SweepSink::write_rows`] for CSV: blocks of [`CSV_BLOCK`] rows laid out on all cores,
    /// each by a formatter of its own (the same bytes as row by row), written in order, at
    /// most [`CSV_WINDOW`] rows' text held at once.
    fn write_csv(&mut self, inputs: &[Inputs], obs: &[Observables]) -> Result<()> {
        use rayon::prelude::*;
        let n = inputs.len().min(obs.len());
        let Some(proto) = self.out.csv_rows() else {
            return Ok(());
        };
        let model = self.model;
        let mut done = 0;
        while done < n {
            let k = (n - done).min(CSV_WINDOW);
            let first = self.row.map(|r| r + done);
            let (inp, o) = (&inputs[done..done + k], &obs[done..done + k]);
            let blocks: Vec<Vec<u8>> = inp
                .par_chunks(CSV_BLOCK)
                .zip(o.par_chunks(CSV_BLOCK))
                .enumerate()
                .map(|(b, (inp, o))| {
                    let mut rows = proto.fresh();
                    let mut out = Vec::with_capacity(inp.len() * 160);
                    let row = first.map(|r| r + b * CSV_BLOCK);
                    lay_out_rows(&mut rows, &mut out, model, row, inp, o);
                    out
                })
                .collect();
            for b in &blocks {
                self.out.append_csv(b)?;
            }
            done += k;
        }
        if let Some(r) = &mut self.row {
            *r += n;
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
                if model.uses(*i) {
                    b.num(inp.iter().map(|x| Some(x[j])));
                } else {
                    b.nulls();
                }
            }
            // The cells of `measured`, a column at a time: each column reads its one field.
            let ok = |o: &Observables| o.status != Status::Diverged;
            b.num(o.iter().map(|o| ok(o).then_some(o.frequency)));
            b.num(o.iter().map(|o| ok(o).then_some(o.amplitude)));
            b.num(o.iter().map(|o| ok(o).then_some(o.peak)));
            b.num(o.iter().map(|o| ok(o).then_some(o.phase_lag)));
            if model == Model::Coupled {
                b.num(o.iter().map(|o| ok(o).then_some(o.amplitude2)));
            } else {
                b.nulls();
            }
            b.num(o.iter().map(|o| ok(o).then_some(o.freq_spread)));
            b.num(o.iter().map(|o| ok(o).then_some(o.amp_spread)));
            b.num(o.iter().map(|o| ok(o).then_some(o.settle_estimate)));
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

    /// Writes the crossings of a chunk whose first row is `first_row`: row by row for CSV,
    /// column by column for Parquet (as [`SweepSink::write_rows`]).
    pub fn write_chunk(&mut self, first_row: usize, sections: &[Vec<SectionPoint>]) -> Result<()> {
        if self.out.room().is_some() {
            self.write_columns(first_row, sections)
        } else {
            self.write_cells(first_row, sections)
        }
    }

    /// [`SectionSink::write_chunk`] cell by cell.
    fn write_cells(&mut self, first_row: usize, sections: &[Vec<SectionPoint>]) -> Result<()> {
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

    /// [`SectionSink::write_chunk`] a column at a time, in batches of at most [`BATCH`]
    /// crossings that end where the row groups do; a batch may span trajectories.
    fn write_columns(&mut self, first_row: usize, sections: &[Vec<SectionPoint>]) -> Result<()> {
        let coupled = self.coupled;
        // The batch's first crossing: point `k` of trajectory `r`.
        let (mut r, mut k) = (0, 0);
        while r < sections.len() {
            let room = self.out.room().unwrap_or(BATCH).min(BATCH);
            // Where the batch ends, and its length.
            let (mut r1, mut k1, mut n) = (r, k, 0);
            while r1 < sections.len() && n < room {
                let take = (sections[r1].len() - k1).min(room - n);
                (n, k1) = (n + take, k1 + take);
                if k1 == sections[r1].len() {
                    (r1, k1) = (r1 + 1, 0);
                }
            }
            if n > 0 {
                // The batch's crossings in order: (trajectory, index, point).
                let pts = || {
                    sections[r..=r1.min(sections.len() - 1)]
                        .iter()
                        .enumerate()
                        .flat_map(move |(i, p)| {
                            let from = if i == 0 { k } else { 0 };
                            p[from..]
                                .iter()
                                .enumerate()
                                .map(move |(j, pt)| (r + i, from + j, pt))
                        })
                        .take(n)
                };
                let Some(mut b) = self.out.batch(n) else {
                    break;
                };
                b.int(pts().map(|(i, _, _)| Some((first_row + i) as i64)));
                b.int(pts().map(|(_, j, _)| Some(j as i64)));
                b.num(pts().map(|(_, _, p)| Some(p.t)));
                b.num(pts().map(|(_, _, p)| Some(p.x)));
                b.num(pts().map(|(_, _, p)| Some(p.v)));
                if coupled {
                    b.num(pts().map(|(_, _, p)| Some(p.x2)));
                    b.num(pts().map(|(_, _, p)| Some(p.v2)));
                } else {
                    b.nulls();
                    b.nulls();
                }
                b.end()?;
            }
            (r, k) = (r1, k1);
        }
        Ok(())
    }

    /// Flushes and moves the file into place.
    pub fn finish(self, meta: &[(&str, String)]) -> Result<(u64, u64)> {
        self.out.finish(meta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(r: usize) -> Observables {
        let x = (r as f64 * 0.754_877_666).fract();
        let status = match r % 13 {
            0 => Status::Diverged,
            1 => Status::Unsettled,
            _ => Status::Ok,
        };
        Observables {
            frequency: 1.0 + x,
            amplitude: 2.0 * x,
            peak: if r.is_multiple_of(17) {
                f64::NAN
            } else {
                3.0 * x
            },
            phase_lag: -x,
            amplitude2: x * x,
            freq_spread: 1e-9 * x,
            amp_spread: 1e-7 * x,
            settle_estimate: x / 3.0,
            status,
            period: (r.is_multiple_of(5)).then_some((r % 4) as u32 + 1),
            lyapunov: (r.is_multiple_of(3)).then_some(-x),
        }
    }

    /// The Parquet batches write the very file the cells write: each model's sweep (its own
    /// inputs; `amplitude2` the coupled one's) with a `row` column, nulls of every origin, in
    /// chunks of uneven sizes over two row groups.
    #[test]
    fn sweep_batches_write_the_file_cells_write() {
        let n = 70_001;
        let inputs: Vec<Inputs> = (0..n)
            .map(|r| std::array::from_fn(|k| (r * 31 + k) as f64 * 0.001))
            .collect();
        let o: Vec<Observables> = (0..n).map(obs).collect();
        let cuts = [(0, 3), (3, 40_000), (40_000, 40_000), (40_000, n)];
        same_both_ways(
            TableFormat::Parquet,
            &inputs,
            &o,
            &cuts,
            SweepSink::write_columns,
        );
    }

    /// Writes the rows of every model twice, with a `row` column, in the chunks `cuts`: cell by
    /// cell and by `fast`; the two files are the same bytes.
    fn same_both_ways(
        format: TableFormat,
        inputs: &[Inputs],
        o: &[Observables],
        cuts: &[(usize, usize)],
        fast: fn(&mut SweepSink, &[Inputs], &[Observables]) -> Result<()>,
    ) {
        let dir = tempfile::tempdir().unwrap();
        for model in [Model::Forced, Model::SelfSustained, Model::Coupled] {
            let mut files = vec![];
            for by_cells in [true, false] {
                let path = dir
                    .path()
                    .join(format!("s{by_cells}.{}", format.extension()));
                let mut s = SweepSink::new(model, format, Some(&path), Some(5)).unwrap();
                for &(a, b) in cuts {
                    if by_cells {
                        s.write_cells(&inputs[a..b], &o[a..b]).unwrap();
                    } else {
                        fast(&mut s, &inputs[a..b], &o[a..b]).unwrap();
                    }
                }
                s.finish(&[]).unwrap();
                files.push(std::fs::read(&path).unwrap());
            }
            assert!(files[0] == files[1], "{model:?}");
        }
    }

    /// The CSV's rows laid out block by block on all cores are the bytes of row by row: every
    /// model, a `row` column, chunks of uneven sizes, one longer than a window of blocks.
    #[test]
    fn parallel_csv_rows_are_the_bytes_of_row_by_row() {
        let n = CSV_WINDOW + 3 * CSV_BLOCK + 17;
        let inputs: Vec<Inputs> = (0..n)
            .map(|r| std::array::from_fn(|k| ((r / 3) * 31 + k) as f64 * 0.001 - 7.0))
            .collect();
        let o: Vec<Observables> = (0..n).map(obs).collect();
        let cuts = [(0, 3), (3, 1000), (1000, 1000), (1000, n)];
        same_both_ways(TableFormat::Csv, &inputs, &o, &cuts, SweepSink::write_rows);
    }

    /// Likewise for the sections file: trajectories with no, one and many crossings, batches
    /// spanning trajectories and row groups.
    #[test]
    fn section_batches_write_the_file_cells_write() {
        let dir = tempfile::tempdir().unwrap();
        let chunk: Vec<Vec<SectionPoint>> = (0..600)
            .map(|r| {
                (0..(r * 7) % 300)
                    .map(|k| {
                        let x = (r * 1000 + k) as f64;
                        SectionPoint {
                            t: x,
                            x: -x,
                            v: x * 0.5,
                            x2: x * 0.25,
                            v2: 1.0 / (x + 1.0),
                        }
                    })
                    .collect()
            })
            .collect();
        let total: usize = chunk.iter().map(Vec::len).sum();
        assert!(total > crate::output::tabular::ROW_GROUP, "{total}");
        for model in [Model::Forced, Model::Coupled] {
            let mut files = vec![];
            for batched in [false, true] {
                let path = dir.path().join(format!("x{batched}.parquet"));
                let mut s = SectionSink::new(model, TableFormat::Parquet, &path).unwrap();
                for (first, part) in [(0, &chunk[..250]), (250, &chunk[250..])] {
                    if batched {
                        s.write_columns(first, part).unwrap();
                    } else {
                        s.write_cells(first, part).unwrap();
                    }
                }
                s.finish(&[]).unwrap();
                files.push(std::fs::read(&path).unwrap());
            }
            assert_eq!(files[0], files[1], "{model:?}");
        }
    }
}
