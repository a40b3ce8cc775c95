//! A whole table (header + rows, built in memory) written as CSV to a file — atomically — or to
//! stdout. Used by `duffsweep analyze`, whose outputs are small.

use super::AtomicFile;
use crate::error::{Error, Result};
use std::path::Path;

/// A number as the analysis CSVs print it: 13 significant digits; empty when not finite.
pub fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.12e}")
    } else {
        String::new()
    }
}

/// An optional number: empty when absent.
pub fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// Writes the table; with a path, the file appears only once it is complete.
pub fn write_table(path: Option<&Path>, header: &[&str], rows: &[Vec<String>]) -> Result<()> {
    let io = |p: &str, e: std::io::Error| Error::Io {
        path: p.to_string(),
        source: e,
    };
    match path {
        None => {
            let out = std::io::stdout();
            let mut w = csv::Writer::from_writer(std::io::BufWriter::new(out.lock()));
            w.write_record(header)?;
            for r in rows {
                w.write_record(r)?;
            }
            w.flush().map_err(|e| io("stdout", e))?;
            Ok(())
        }
        Some(p) => {
            let mut f = AtomicFile::create(p)?;
            {
                let mut w = csv::Writer::from_writer(std::io::BufWriter::new(f.writer()));
                w.write_record(header)?;
                for r in rows {
                    w.write_record(r)?;
                }
                w.flush().map_err(|e| io(&p.display().to_string(), e))?;
            }
            f.commit()
        }
    }
}
