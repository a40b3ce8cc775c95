//! Row tables in either format: CSV (text, the default) or Parquet (typed columns, ZSTD
//! pages, streamed by row groups through the `parquet` crate of arrow-rs). A writer is told each
//! column's name and kind once; the rows are then pushed cell by cell, whatever the format. A
//! reader hands back the header and the rows as text cells from either format, so every command
//! that reads a sweep's rows reads both.
//!
//! The two formats carry the same cells: a CSV cell is the Parquet value printed as the CSV
//! prints its column ([`ColKind`]); empty in CSV is null in Parquet. Parquet keeps the full
//! binary value where the CSV prints 10 significant digits.

use super::csv_out::{CsvSink, Fnv1a};
use super::AtomicFile;
use crate::error::{Error, Result};
use parquet::basic::{Compression, ZstdLevel};
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::record::Field;
use serde::Serialize;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;

/// The format of a table file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TableFormat {
    Csv,
    Parquet,
}

impl TableFormat {
    /// The format a path's extension names: `.parquet` (or `.pq`) is Parquet, anything else CSV.
    pub fn of_path(path: &Path) -> TableFormat {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("parquet") || e.eq_ignore_ascii_case("pq") => {
                TableFormat::Parquet
            }
            _ => TableFormat::Csv,
        }
    }
    /// The format of an output: `given` (`--format`) if any, else its path's extension's (CSV
    /// on stdout).
    pub fn resolve(given: Option<TableFormat>, path: Option<&Path>) -> TableFormat {
        given.unwrap_or_else(|| path.map_or(TableFormat::Csv, TableFormat::of_path))
    }
    /// The extension of the format.
    pub fn extension(self) -> &'static str {
        match self {
            TableFormat::Csv => "csv",
            TableFormat::Parquet => "parquet",
        }
    }
}

/// What a column holds and how the CSV prints it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColKind {
    /// A whole number (Parquet INT64).
    Int,
    /// A number printed in its shortest form that reads back exactly (inputs; Parquet DOUBLE).
    Exact,
    /// A number printed with 10 significant digits (observables; Parquet DOUBLE).
    Float,
    /// Text (Parquet BYTE_ARRAY, UTF8).
    Text,
}

/// One column of a table.
#[derive(Clone, Copy, Debug)]
pub struct Column<'a> {
    pub name: &'a str,
    pub kind: ColKind,
}

/// Rows per Parquet row group: ~13 MB of buffered cells for a sweep's 26 columns.
const ROW_GROUP: usize = 1 << 16;

/// A table streamed to a file (atomically: it appears only when finished) or, CSV only, to
/// stdout.
pub struct TableSink {
    kinds: Vec<ColKind>,
    col: usize,
    inner: Sink,
}

// One sink per table: the size of the CSV variant does not matter.
#[allow(clippy::large_enum_variant)]
enum Sink {
    Csv { csv: CsvSink, rec: Vec<String> },
    Parquet(Box<ParquetSink>),
}

impl TableSink {
    /// Opens `path` (or stdout, CSV only) and, for CSV, writes the header.
    pub fn new(format: TableFormat, columns: &[Column], path: Option<&Path>) -> Result<TableSink> {
        let kinds = columns.iter().map(|c| c.kind).collect();
        let inner = match (format, path) {
            (TableFormat::Csv, _) => Sink::Csv {
                csv: CsvSink::new(&columns.iter().map(|c| c.name).collect::<Vec<_>>(), path)?,
                rec: Vec::with_capacity(columns.len()),
            },
            (TableFormat::Parquet, Some(p)) => {
                Sink::Parquet(Box::new(ParquetSink::new(columns, p)?))
            }
            (TableFormat::Parquet, None) => {
                return Err(Error::invalid(
                    "--format",
                    "parquet",
                    "writes a binary file: give -o FILE.parquet",
                ))
            }
        };
        Ok(TableSink {
            kinds,
            col: 0,
            inner,
        })
    }

    /// The next cell of the row: a number (None, or not finite: empty / null).
    pub fn num(&mut self, v: Option<f64>) {
        let v = v.filter(|x| x.is_finite());
        let kind = self.kinds[self.col];
        match &mut self.inner {
            Sink::Csv { rec, .. } => rec.push(match (v, kind) {
                (None, _) => String::new(),
                (Some(x), ColKind::Float) => format!("{x:.9e}"),
                (Some(x), ColKind::Int) => format!("{}", x as i64),
                (Some(x), _) => format!("{x}"),
            }),
            Sink::Parquet(p) => match kind {
                ColKind::Int => p.push_int(self.col, v.map(|x| x as i64)),
                _ => p.push_num(self.col, v),
            },
        }
        self.col += 1;
    }

    /// The next cell of the row: a whole number.
    pub fn int(&mut self, v: Option<i64>) {
        match &mut self.inner {
            Sink::Csv { rec, .. } => rec.push(v.map_or(String::new(), |x| x.to_string())),
            Sink::Parquet(p) => p.push_int(self.col, v),
        }
        self.col += 1;
    }

    /// The next cell of the row: text (None: empty / null).
    pub fn text(&mut self, v: Option<&str>) {
        match &mut self.inner {
            Sink::Csv { rec, .. } => rec.push(v.unwrap_or("").to_string()),
            Sink::Parquet(p) => p.push_text(self.col, v),
        }
        self.col += 1;
    }

    /// The next cell from its text (as a reader gives it), typed by the column's kind; bad
    /// input when a number column holds something else.
    pub fn cell(&mut self, s: &str) -> std::result::Result<(), String> {
        let t = s.trim();
        match self.kinds[self.col] {
            ColKind::Text => self.text((!s.is_empty()).then_some(s)),
            ColKind::Int if t.is_empty() => self.int(None),
            ColKind::Int => self.int(Some(
                t.parse()
                    .map_err(|_| format!("'{t}' is not a whole number"))?,
            )),
            _ if t.is_empty() => self.num(None),
            _ => self.num(Some(
                t.parse().map_err(|_| format!("'{t}' is not a number"))?,
            )),
        }
        Ok(())
    }

    /// Ends the row (after one cell per column).
    pub fn end_row(&mut self) -> Result<()> {
        debug_assert_eq!(self.col, self.kinds.len(), "one cell per column");
        self.col = 0;
        match &mut self.inner {
            Sink::Csv { csv, rec } => {
                csv.write_record(rec.iter())?;
                rec.clear();
                Ok(())
            }
            Sink::Parquet(p) => p.end_row(),
        }
    }

    /// Flushes and, for a file, moves it into place; returns the bytes written and their hash.
    /// `meta` (key, value) pairs go into a Parquet file's key-value metadata (CSV has none).
    pub fn finish(self, meta: &[(&str, String)]) -> Result<(u64, Fnv1a)> {
        match self.inner {
            Sink::Csv { csv, .. } => csv.finish(),
            Sink::Parquet(p) => p.finish(meta),
        }
    }
}

/// Counts and hashes the bytes on their way to the file (the sidecar's print of it).
struct Hashing {
    inner: std::io::BufWriter<std::fs::File>,
    n: u64,
    h: Fnv1a,
}

impl Write for Hashing {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let k = self.inner.write(buf)?;
        self.h.update(&buf[..k]);
        self.n += k as u64;
        Ok(k)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// One column's cells of the row group being filled, with their definition levels (1: a
/// value, 0: null).
enum Buf {
    Num(Vec<f64>, Vec<i16>),
    Int(Vec<i64>, Vec<i16>),
    Text(Vec<ByteArray>, Vec<i16>),
}

/// A Parquet file written row group by row group.
struct ParquetSink {
    w: SerializedFileWriter<Hashing>,
    file: AtomicFile,
    bufs: Vec<Buf>,
    rows: usize,
}

fn pq_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e.to_string()),
    }
}

impl ParquetSink {
    fn new(columns: &[Column], path: &Path) -> Result<ParquetSink> {
        let mut schema = String::from("message duffsweep {\n");
        for c in columns {
            let ty = match c.kind {
                ColKind::Int => "INT64",
                ColKind::Exact | ColKind::Float => "DOUBLE",
                ColKind::Text => "BYTE_ARRAY",
            };
            let ann = if c.kind == ColKind::Text {
                " (UTF8)"
            } else {
                ""
            };
            schema.push_str(&format!("  OPTIONAL {ty} {}{ann};\n", c.name));
        }
        schema.push('}');
        let schema =
            parquet::schema::parser::parse_message_type(&schema).map_err(|e| pq_err(path, e))?;
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(
                ZstdLevel::try_new(3).map_err(|e| pq_err(path, e))?,
            ))
            .set_created_by(format!("duffsweep {}", env!("CARGO_PKG_VERSION")))
            .build();
        let mut file = AtomicFile::create(path)?;
        let clone = file.writer().try_clone().map_err(|e| Error::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let sink = Hashing {
            inner: std::io::BufWriter::with_capacity(1 << 20, clone),
            n: 0,
            h: Fnv1a::default(),
        };
        let w = SerializedFileWriter::new(sink, Arc::new(schema), Arc::new(props))
            .map_err(|e| pq_err(path, e))?;
        let bufs = columns
            .iter()
            .map(|c| match c.kind {
                ColKind::Int => Buf::Int(Vec::new(), Vec::new()),
                ColKind::Exact | ColKind::Float => Buf::Num(Vec::new(), Vec::new()),
                ColKind::Text => Buf::Text(Vec::new(), Vec::new()),
            })
            .collect();
        Ok(ParquetSink {
            w,
            file,
            bufs,
            rows: 0,
        })
    }

    fn push_num(&mut self, col: usize, v: Option<f64>) {
        if let Buf::Num(vals, def) = &mut self.bufs[col] {
            def.push(v.is_some() as i16);
            vals.extend(v);
        }
    }

    fn push_int(&mut self, col: usize, v: Option<i64>) {
        if let Buf::Int(vals, def) = &mut self.bufs[col] {
            def.push(v.is_some() as i16);
            vals.extend(v);
        }
    }

    fn push_text(&mut self, col: usize, v: Option<&str>) {
        if let Buf::Text(vals, def) = &mut self.bufs[col] {
            def.push(v.is_some() as i16);
            vals.extend(v.map(ByteArray::from));
        }
    }

    fn end_row(&mut self) -> Result<()> {
        self.rows += 1;
        if self.rows == ROW_GROUP {
            self.flush_group()?;
        }
        Ok(())
    }

    /// Writes the buffered rows as one row group.
    fn flush_group(&mut self) -> Result<()> {
        if self.rows == 0 {
            return Ok(());
        }
        let path = self.file.path().to_path_buf();
        let e = |e| pq_err(&path, e);
        let mut g = self.w.next_row_group().map_err(e)?;
        for b in &mut self.bufs {
            let mut c = g
                .next_column()
                .map_err(e)?
                .ok_or_else(|| pq_err(&path, "the schema has fewer columns than the rows"))?;
            match b {
                Buf::Num(v, d) => {
                    c.typed::<DoubleType>()
                        .write_batch(v, Some(d), None)
                        .map_err(e)?;
                    v.clear();
                    d.clear();
                }
                Buf::Int(v, d) => {
                    c.typed::<Int64Type>()
                        .write_batch(v, Some(d), None)
                        .map_err(e)?;
                    v.clear();
                    d.clear();
                }
                Buf::Text(v, d) => {
                    c.typed::<ByteArrayType>()
                        .write_batch(v, Some(d), None)
                        .map_err(e)?;
                    v.clear();
                    d.clear();
                }
            }
            c.close().map_err(e)?;
        }
        g.close().map_err(e)?;
        self.rows = 0;
        Ok(())
    }

    fn finish(mut self, meta: &[(&str, String)]) -> Result<(u64, Fnv1a)> {
        self.flush_group()?;
        let path = self.file.path().to_path_buf();
        for (k, v) in meta {
            self.w
                .append_key_value_metadata(KeyValue::new(k.to_string(), v.clone()));
        }
        let mut sink = self.w.into_inner().map_err(|e| pq_err(&path, e))?;
        sink.flush().map_err(|e| Error::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let print = (sink.n, sink.h);
        drop(sink);
        self.file.commit()?;
        Ok(print)
    }
}

/// Whether a file is Parquet (its first four bytes are `PAR1`).
pub fn is_parquet(path: &Path) -> bool {
    use std::io::Read;
    let mut magic = [0u8; 4];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok_and(|_| &magic == b"PAR1")
}

/// A table read from a CSV or a Parquet file (told apart by the file's first bytes): its header
/// and its rows as text cells, Parquet's printed as the CSV prints an input (the shortest form
/// that reads back exactly; null as empty).
pub struct TableReader {
    header: csv::StringRecord,
    inner: Reader,
}

enum Reader {
    Csv(csv::Reader<std::fs::File>),
    Parquet(parquet::record::reader::RowIter<'static>),
}

impl TableReader {
    /// Opens `path`; the error is a phrase for "FILE …" ("cannot be read (…)", "has no header").
    pub fn open(path: &Path) -> std::result::Result<TableReader, String> {
        if is_parquet(path) {
            let f = std::fs::File::open(path).map_err(|e| format!("cannot be read ({e})"))?;
            let r = parquet::file::serialized_reader::SerializedFileReader::new(f)
                .map_err(|e| format!("is not a readable Parquet file ({e})"))?;
            use parquet::file::reader::FileReader;
            let header: csv::StringRecord = r
                .metadata()
                .file_metadata()
                .schema_descr()
                .columns()
                .iter()
                .map(|c| c.name().to_string())
                .collect();
            Ok(TableReader {
                header,
                inner: Reader::Parquet(r.into_iter()),
            })
        } else {
            let mut r =
                csv::Reader::from_path(path).map_err(|e| format!("cannot be read ({e})"))?;
            let header = r
                .headers()
                .map_err(|e| format!("has no CSV header ({e})"))?
                .clone();
            Ok(TableReader {
                header,
                inner: Reader::Csv(r),
            })
        }
    }

    /// The column names.
    pub fn headers(&self) -> &csv::StringRecord {
        &self.header
    }

    /// The key-value metadata of a Parquet file's footer under `key` (None for CSV).
    pub fn parquet_meta(path: &Path, key: &str) -> Option<String> {
        use parquet::file::reader::FileReader;
        let f = std::fs::File::open(path).ok()?;
        let r = parquet::file::serialized_reader::SerializedFileReader::new(f).ok()?;
        r.metadata()
            .file_metadata()
            .key_value_metadata()?
            .iter()
            .find(|kv| kv.key == key)
            .and_then(|kv| kv.value.clone())
    }

    /// The rows, in file order; an error names what is wrong ("is not valid CSV at row N (…)").
    pub fn records(
        &mut self,
    ) -> Box<dyn Iterator<Item = std::result::Result<csv::StringRecord, String>> + '_> {
        match &mut self.inner {
            Reader::Csv(r) => Box::new(r.records().enumerate().map(|(k, rec)| {
                rec.map_err(|e| format!("is not valid CSV at row {} ({e})", k + 1))
            })),
            Reader::Parquet(it) => Box::new(it.enumerate().map(|(k, row)| {
                let row =
                    row.map_err(|e| format!("is not valid Parquet at row {} ({e})", k + 1))?;
                let mut rec = csv::StringRecord::new();
                for (_, f) in row.get_column_iter() {
                    rec.push_field(&field_text(f));
                }
                Ok(rec)
            })),
        }
    }
}

/// A Parquet cell as text: numbers in their shortest exact form, null empty.
fn field_text(f: &Field) -> String {
    match f {
        Field::Null => String::new(),
        Field::Double(x) => format!("{x}"),
        Field::Float(x) => format!("{x}"),
        Field::Long(x) => x.to_string(),
        Field::Int(x) => x.to_string(),
        Field::Str(s) => s.clone(),
        Field::Bool(b) => b.to_string(),
        other => other.to_string(),
    }
}
