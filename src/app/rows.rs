//! The rows of a sweep's CSV: the 14 input columns (empty where the model lacks the input), then
//! the observables. The engine hands back `(Inputs, Observables)`; this is how the app writes them
//! (and how `analyze` writes rows that look like a sweep's).

use crate::engine::grid::Inputs;
use crate::engine::observables::{Observables, SectionPoint, Status};
use crate::error::Result;
use crate::models::{Input, Model};
use crate::output::csv_out::CsvSink;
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

/// A sweep's CSV: the header, then one row per trajectory, streamed.
pub struct SweepSink {
    model: Model,
    csv: CsvSink,
    /// With `--shard`: the next row's number in the whole sweep (a first column `row`).
    row: Option<usize>,
}

impl SweepSink {
    /// Opens `path` (atomically) or stdout and writes the header; `first_row` (a shard's) adds
    /// a first column `row`, the row's number in the whole sweep.
    pub fn new(model: Model, path: Option<&Path>, first_row: Option<usize>) -> Result<SweepSink> {
        let mut h = header();
        if first_row.is_some() {
            h.insert(0, "row");
        }
        Ok(SweepSink {
            model,
            csv: CsvSink::new(&h, path)?,
            row: first_row,
        })
    }

    /// Writes one row per trajectory.
    pub fn write_rows(&mut self, inputs: &[Inputs], obs: &[Observables]) -> Result<()> {
        let mut rec: Vec<String> = Vec::with_capacity(25);
        for (inp, o) in inputs.iter().zip(obs) {
            rec.clear();
            if let Some(r) = &mut self.row {
                rec.push(r.to_string());
                *r += 1;
            }
            rec.extend(input_cells(self.model, inp));
            let num = |v: f64| {
                if v.is_finite() {
                    format!("{v:.9e}")
                } else {
                    String::new()
                }
            };
            let diverged = o.status == Status::Diverged;
            let m = |v: f64| if diverged { String::new() } else { num(v) };
            rec.push(m(o.frequency));
            rec.push(m(o.amplitude));
            rec.push(m(o.peak));
            rec.push(m(o.phase_lag));
            rec.push(if self.model == Model::Coupled {
                m(o.amplitude2)
            } else {
                String::new()
            });
            rec.push(m(o.freq_spread));
            rec.push(m(o.amp_spread));
            rec.push(m(o.settle_estimate));
            rec.push(o.period.map_or(String::new(), |p| p.to_string()));
            rec.push(o.lyapunov.map_or(String::new(), num));
            rec.push(o.status.as_str().to_string());
            self.csv.write_record(&rec)?;
        }
        Ok(())
    }

    /// Flushes and, for a file, moves it into place.
    /// Returns the CSV's size in bytes and its FNV-1a hash, for the sidecar.
    pub fn finish(self) -> Result<(u64, crate::output::csv_out::Fnv1a)> {
        self.csv.finish()
    }
}

/// The sections file of a sweep (`--sections`): a row per recorded crossing, `row` the
/// trajectory's row number in the whole sweep (from 0), `k` the crossing's index among the
/// trajectory's recorded ones (oldest first), streamed chunk by chunk.
pub struct SectionSink {
    coupled: bool,
    csv: CsvSink,
}

impl SectionSink {
    /// Opens `path` (atomically) and writes the header.
    pub fn new(model: Model, path: &Path) -> Result<SectionSink> {
        Ok(SectionSink {
            coupled: model == Model::Coupled,
            csv: CsvSink::new(&SECTION_COLUMNS, Some(path))?,
        })
    }

    /// Writes the crossings of a chunk whose first row is `first_row`.
    pub fn write_chunk(&mut self, first_row: usize, sections: &[Vec<SectionPoint>]) -> Result<()> {
        let num = |v: f64| {
            if v.is_finite() {
                format!("{v:.9e}")
            } else {
                String::new()
            }
        };
        let mut rec: Vec<String> = Vec::with_capacity(SECTION_COLUMNS.len());
        for (r, pts) in sections.iter().enumerate() {
            for (k, p) in pts.iter().enumerate() {
                rec.clear();
                rec.push((first_row + r).to_string());
                rec.push(k.to_string());
                rec.extend([num(p.t), num(p.x), num(p.v)]);
                if self.coupled {
                    rec.extend([num(p.x2), num(p.v2)]);
                } else {
                    rec.extend([String::new(), String::new()]);
                }
                self.csv.write_record(&rec)?;
            }
        }
        Ok(())
    }

    /// Flushes and moves the file into place.
    pub fn finish(self) -> Result<(u64, crate::output::csv_out::Fnv1a)> {
        self.csv.finish()
    }
}
