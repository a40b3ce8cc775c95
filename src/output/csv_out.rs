//! CSV of a sweep: the swept inputs (empty where the model lacks the input), then the observables.

use super::AtomicFile;
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::observables::Observables;
use crate::sweep::grid::Inputs;
use std::io::Write;
use std::path::Path;

/// Observable columns, after the 13 input columns.
pub const OBSERVABLE_COLUMNS: [&str; 8] = [
    "frequency",
    "amplitude",
    "peak",
    "phase_lag",
    "amplitude2",
    "freq_spread",
    "amp_spread",
    "status",
];

/// The full header, in order.
pub fn header() -> Vec<&'static str> {
    Input::ALL
        .iter()
        .map(|i| i.column())
        .chain(OBSERVABLE_COLUMNS)
        .collect()
}

/// The 13 input cells of a row: each value in the shortest form that reads back exactly, empty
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

/// Streams rows to a file (atomically) or to stdout.
pub struct CsvSink {
    model: Model,
    w: csv::Writer<Box<dyn Write>>,
    file: Option<AtomicFile>,
}

impl CsvSink {
    pub fn new(model: Model, path: Option<&Path>) -> Result<CsvSink> {
        let (boxed, file): (Box<dyn Write>, Option<AtomicFile>) = match path {
            None => (Box::new(std::io::BufWriter::new(std::io::stdout())), None),
            Some(p) => {
                let mut f = AtomicFile::create(p)?;
                let clone = f.writer().try_clone().map_err(|e| Error::Io {
                    path: p.display().to_string(),
                    source: e,
                })?;
                (Box::new(std::io::BufWriter::new(clone)), Some(f))
            }
        };
        let mut w = csv::WriterBuilder::new().from_writer(boxed);
        w.write_record(header())?;
        Ok(CsvSink { model, w, file })
    }

    /// Writes one row per trajectory.
    pub fn write_rows(&mut self, inputs: &[Inputs], obs: &[Observables]) -> Result<()> {
        let mut rec: Vec<String> = Vec::with_capacity(21);
        for (inp, o) in inputs.iter().zip(obs) {
            rec.clear();
            rec.extend(input_cells(self.model, inp));
            let num = |v: f64| {
                if v.is_finite() {
                    format!("{v:.9e}")
                } else {
                    String::new()
                }
            };
            let diverged = o.status == crate::observables::Status::Diverged;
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
            rec.push(o.status.as_str().to_string());
            self.w.write_record(&rec)?;
        }
        Ok(())
    }

    /// Flushes and, for a file, moves it into place.
    pub fn finish(self) -> Result<()> {
        let CsvSink { w, file, .. } = self;
        let mut inner = w.into_inner().map_err(|e| Error::Io {
            path: "CSV output".into(),
            source: e.into_error(),
        })?;
        inner.flush().map_err(|e| Error::Io {
            path: "CSV output".into(),
            source: e,
        })?;
        drop(inner);
        if let Some(f) = file {
            f.commit()?;
        }
        Ok(())
    }
}
