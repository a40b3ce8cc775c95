//! A whole table (header + rows, built in memory) written to a file — atomically — or to
//! stdout: CSV, or Parquet where the file's name ends in .parquet or .pq (its columns typed from
//! their cells). Used by `duffsweep analyze`, `basins` and `reproduce`, whose outputs are small.

use super::tabular::{ColKind, Column, TableFormat, TableSink};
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

/// Writes the table; with a path, the file appears only once it is complete. A path ending in
/// .parquet or .pq gets a Parquet file ([`write_parquet`]), any other CSV. `known` gives the
/// Parquet type of the columns it names (so a column has the same type in every file, whatever
/// its cells: a sweep input of whole values stays DOUBLE); the others are typed from their cells.
pub fn write_table(
    path: Option<&Path>,
    header: &[&str],
    rows: &[Vec<String>],
    known: fn(&str) -> Option<ColKind>,
) -> Result<()> {
    if let Some(p) = path.filter(|p| TableFormat::of_path(p) == TableFormat::Parquet) {
        return write_parquet(p, header, rows, known);
    }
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

/// The table as Parquet, each column typed from its cells: INT64 where every non-empty cell is
/// a whole number as `to_string` prints it, DOUBLE where every one is a number (what [`num`]
/// prints), else UTF8 text; an empty cell is null.
fn write_parquet(
    path: &Path,
    header: &[&str],
    rows: &[Vec<String>],
    known: fn(&str) -> Option<ColKind>,
) -> Result<()> {
    let mut kinds = column_kinds(header.len(), rows);
    for (k, name) in kinds.iter_mut().zip(header) {
        *k = known(name).unwrap_or(*k);
    }
    let columns: Vec<Column> = header
        .iter()
        .zip(&kinds)
        .map(|(&name, &kind)| Column { name, kind })
        .collect();
    let mut sink = TableSink::new(TableFormat::Parquet, &columns, Some(path))?;
    for r in rows {
        for c in 0..header.len() {
            let cell = r.get(c).map_or("", String::as_str);
            // The inferred kinds were read off these cells, so they parse; a known kind's
            // column holding something else is the caller's mistake, reported as a failure.
            sink.cell(cell).map_err(|e| Error::Io {
                path: path.display().to_string(),
                source: std::io::Error::other(format!("column {}: {e}", header[c])),
            })?;
        }
        sink.end_row()?;
    }
    sink.finish(&[]).map(|_| ())
}

/// Each column's kind from its non-empty cells (see [`write_parquet`]); a column with none is
/// DOUBLE, all null.
fn column_kinds(n: usize, rows: &[Vec<String>]) -> Vec<ColKind> {
    (0..n)
        .map(|c| {
            let cells = || {
                rows.iter()
                    .map(move |r| r.get(c).map_or("", |s| s.trim()))
                    .filter(|s| !s.is_empty())
            };
            if cells().all(|s| s.parse::<i64>().is_ok()) && cells().next().is_some() {
                ColKind::Int
            } else if cells().all(|s| s.parse::<f64>().is_ok()) {
                ColKind::Float
            } else {
                ColKind::Text
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::tabular::{is_parquet, TableReader};

    /// A table with every kind of column written as CSV and as Parquet reads back the same
    /// values from both: numbers equal exactly, whole numbers and text as written, empty cells
    /// empty; the Parquet file is Parquet, its columns typed.
    #[test]
    fn parquet_table_holds_the_csv_values() {
        let dir = tempfile::tempdir().unwrap();
        let header = ["branch", "frequency", "stable", "empty", "mixed"];
        let rows: Vec<Vec<String>> = (0..300)
            .map(|i| {
                vec![
                    (i % 3).to_string(),
                    if i % 17 == 0 {
                        String::new()
                    } else {
                        num(0.1 + i as f64 / 7.0)
                    },
                    if i % 2 == 0 { "true" } else { "false" }.to_string(),
                    String::new(),
                    if i == 5 { "n/a".into() } else { num(i as f64) },
                ]
            })
            .collect();
        let (csv, pq) = (dir.path().join("t.csv"), dir.path().join("t.parquet"));
        write_table(Some(&csv), &header, &rows, |_| None).unwrap();
        write_table(Some(&pq), &header, &rows, |_| None).unwrap();
        assert!(is_parquet(&pq) && !is_parquet(&csv));
        assert_eq!(
            column_kinds(header.len(), &rows),
            [
                ColKind::Int,
                ColKind::Float,
                ColKind::Text,
                ColKind::Float,
                ColKind::Text
            ]
        );
        let read = |p: &Path| -> Vec<Vec<String>> {
            let mut r = TableReader::open(p).unwrap();
            assert_eq!(r.headers().iter().collect::<Vec<_>>(), header);
            r.records()
                .map(|rec| rec.unwrap().iter().map(str::to_string).collect())
                .collect()
        };
        let (a, b) = (read(&csv), read(&pq));
        assert_eq!(a.len(), rows.len());
        assert_eq!(a.len(), b.len());
        for (ra, rb) in a.iter().zip(&b) {
            for (k, (x, y)) in ra.iter().zip(rb).enumerate() {
                match (x.parse::<f64>(), y.parse::<f64>()) {
                    // The same number (Parquet's cells print shortest, the CSV's 13 digits).
                    (Ok(u), Ok(v)) if k != 2 && k != 4 => assert_eq!(u.to_bits(), v.to_bits()),
                    _ => assert_eq!(x, y, "column {k}"),
                }
            }
        }
    }
}
