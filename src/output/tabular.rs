//! Row tables in either format: CSV (text, the default) or Parquet (typed columns, ZSTD
//! pages, streamed by row groups through the `parquet` crate of arrow-rs). A writer is told each
//! column's name and kind once; the rows are then pushed cell by cell, whatever the format, or,
//! for Parquet, a batch of rows column by column ([`TableSink::batch`]: one tight loop per
//! column instead of a dispatch per cell; the same file, byte for byte), or, for CSV, whole
//! records laid out elsewhere by a [`CsvRows`] formatter (on other threads) and appended in
//! order ([`TableSink::append_csv`]; the same bytes). A reader hands back
//! the header and the rows as text cells from either format, so every command that reads a
//! sweep's rows reads both.
//!
//! The two formats carry the same cells: a CSV cell is the Parquet value printed as the CSV
//! prints its column ([`ColKind`]); empty in CSV is null in Parquet. Parquet keeps the full
//! binary value where the CSV prints 10 significant digits.

use super::csv_out::{push_field, CsvSink, Xxh64};
use super::AtomicFile;
use crate::error::{Error, Result};
use parquet::basic::{Compression, Encoding, ZstdLevel};
use parquet::data_type::ByteArray;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::ColumnPath;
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
pub const ROW_GROUP: usize = 1 << 16;

/// The pages' ZSTD level: −1, zstd's fastest strategy with its literals stored as they are (the
/// low mantissa bytes of measured values are noise, which level 1's Huffman coding tries and
/// fails to shrink). Against level 1 on the short case's rows: the writer about 15 % faster,
/// the file about 4 % larger (docs/performance.md).
const ZSTD_LEVEL: i32 = -1;

/// The largest dictionary page of a Parquet column chunk, in bytes (8,192 whole numbers).
const DICTIONARY_LIMIT: usize = 64 * 1024;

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
    Csv { csv: CsvSink, rows: CsvRows },
    Parquet(Box<ParquetSink>),
}

impl TableSink {
    /// Opens `path` (or stdout, CSV only) and, for CSV, writes the header.
    pub fn new(format: TableFormat, columns: &[Column], path: Option<&Path>) -> Result<TableSink> {
        let kinds = columns.iter().map(|c| c.kind).collect();
        let inner = match (format, path) {
            (TableFormat::Csv, _) => Sink::Csv {
                csv: CsvSink::new(&columns.iter().map(|c| c.name).collect::<Vec<_>>(), path)?,
                rows: CsvRows::new(columns),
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
        let (col, kind) = (self.col, self.kinds[self.col]);
        match &mut self.inner {
            Sink::Csv { csv, rows } => rows.num(csv.buf(), v),
            Sink::Parquet(p) => match kind {
                ColKind::Int => p.push_int(col, v.map(|x| x as i64)),
                _ => p.push_num(col, v),
            },
        }
        self.col += 1;
    }

    /// The next cell of the row: a whole number.
    pub fn int(&mut self, v: Option<i64>) {
        match &mut self.inner {
            Sink::Csv { csv, rows } => rows.int(csv.buf(), v),
            Sink::Parquet(p) => p.push_int(self.col, v),
        }
        self.col += 1;
    }

    /// The next cell of the row: text (None: empty / null).
    pub fn text(&mut self, v: Option<&str>) {
        match &mut self.inner {
            Sink::Csv { csv, rows } => rows.text(csv.buf(), v),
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
            Sink::Csv { csv, rows } => {
                rows.end_row(csv.buf());
                csv.flush_full()
            }
            Sink::Parquet(p) => p.end_row(),
        }
    }

    /// For CSV, a formatter of this table's records (fresh, as at its first row) to lay rows
    /// out elsewhere, on other threads, and hand them to [`TableSink::append_csv`] in order:
    /// the bytes cell-by-cell rows would write. None for Parquet.
    pub fn csv_rows(&self) -> Option<CsvRows> {
        match &self.inner {
            Sink::Csv { rows, .. } => Some(rows.fresh()),
            Sink::Parquet(_) => None,
        }
    }

    /// Appends whole CSV records laid out by a [`TableSink::csv_rows`] formatter. Call
    /// between rows.
    pub fn append_csv(&mut self, records: &[u8]) -> Result<()> {
        debug_assert_eq!(self.col, 0, "records go in between rows");
        match &mut self.inner {
            Sink::Csv { csv, .. } => csv.append(records),
            Sink::Parquet(_) => Err(Error::Io {
                path: "a Parquet table".into(),
                source: std::io::Error::other("CSV records appended to a Parquet table"),
            }),
        }
    }

    /// For Parquet, a batch of `n` rows to be filled column by column, `n` at most
    /// [`TableSink::room`]; None for CSV, which goes row by row. Call between rows.
    pub fn batch(&mut self, n: usize) -> Option<ColumnBatch<'_>> {
        debug_assert_eq!(self.col, 0, "a batch starts between rows");
        match &mut self.inner {
            // More rows than the row group takes is an error at the batch's end.
            Sink::Parquet(p) => Some(ColumnBatch { p, col: 0, n }),
            Sink::Csv { .. } => None,
        }
    }

    /// The rows the current Parquet row group still takes (a batch fills at most these, so
    /// row groups close where cell-by-cell rows would close them); None for CSV.
    pub fn room(&self) -> Option<usize> {
        match &self.inner {
            Sink::Parquet(p) => Some(ROW_GROUP - p.rows),
            Sink::Csv { .. } => None,
        }
    }

    /// Flushes and, for a file, moves it into place; returns the bytes written and their XXH64.
    /// `meta` (key, value) pairs go into a Parquet file's key-value metadata (CSV has none).
    pub fn finish(self, meta: &[(&str, String)]) -> Result<(u64, u64)> {
        match self.inner {
            Sink::Csv { csv, .. } => csv.finish(),
            Sink::Parquet(p) => p.finish(meta),
        }
    }
}

/// Lays a CSV table's records out into a byte buffer, cell by cell: a comma before every cell
/// but the first, quotes only where a text column's cell needs them (every cell of a lone
/// column may), a lone empty field as `""`, `\n` at the end: the bytes `csv::Writer` writes
/// with its defaults. Numbers as their column's kind prints them ([`ColKind`]).
#[derive(Clone, Debug)]
pub struct CsvRows {
    kinds: Arc<[ColKind]>,
    /// Per column, an input's text while its value repeats, and that value's bits.
    kept: Vec<Vec<u8>>,
    last: Vec<Option<u64>>,
    col: usize,
    /// Where the open record begins in the buffer.
    start: usize,
}

impl CsvRows {
    /// A formatter of records of `columns`.
    pub fn new(columns: &[Column]) -> CsvRows {
        CsvRows {
            kinds: columns.iter().map(|c| c.kind).collect(),
            kept: vec![Vec::new(); columns.len()],
            last: vec![None; columns.len()],
            col: 0,
            start: 0,
        }
    }

    /// The same formatter, at the start of a record, its kept texts dropped.
    pub fn fresh(&self) -> CsvRows {
        CsvRows {
            kinds: self.kinds.clone(),
            kept: vec![Vec::new(); self.kinds.len()],
            last: vec![None; self.kinds.len()],
            col: 0,
            start: 0,
        }
    }

    /// Starts the next cell in `out`: its kind, and whether it is the record's first.
    #[inline(always)]
    fn next(&mut self, out: &mut Vec<u8>) -> (usize, ColKind) {
        let col = self.col;
        if col == 0 {
            self.start = out.len();
        } else {
            out.push(b',');
        }
        self.col += 1;
        (col, self.kinds[col])
    }

    /// The next cell: a number (None, or not finite: empty).
    pub fn num(&mut self, out: &mut Vec<u8>, v: Option<f64>) {
        use std::io::Write as _;
        let (col, kind) = self.next(out);
        match (v.filter(|x| x.is_finite()), kind) {
            (None, _) => self.last[col] = None,
            // An input repeats from row to row: its text is kept while its value does.
            (Some(x), ColKind::Exact) => {
                if self.last[col] != Some(x.to_bits()) {
                    self.kept[col].clear();
                    super::sci::push_shortest(&mut self.kept[col], x);
                    self.last[col] = Some(x.to_bits());
                }
                out.extend_from_slice(&self.kept[col]);
            }
            (Some(x), ColKind::Float) => super::sci::push_sci9(out, x),
            (Some(x), ColKind::Int) => {
                let _ = write!(out, "{}", x as i64);
            }
            (Some(x), ColKind::Text) => super::sci::push_shortest(out, x),
        }
    }

    /// The next cell: a whole number (None: empty).
    pub fn int(&mut self, out: &mut Vec<u8>, v: Option<i64>) {
        use std::io::Write as _;
        self.next(out);
        if let Some(x) = v {
            let _ = write!(out, "{x}");
        }
    }

    /// The next cell: text (None: empty).
    pub fn text(&mut self, out: &mut Vec<u8>, v: Option<&str>) {
        let (_, kind) = self.next(out);
        let f = v.unwrap_or("").as_bytes();
        if kind == ColKind::Text || self.kinds.len() == 1 {
            push_field(out, f);
        } else {
            out.extend_from_slice(f);
        }
    }

    /// Ends the record (after one cell per column).
    pub fn end_row(&mut self, out: &mut Vec<u8>) {
        debug_assert_eq!(self.col, self.kinds.len(), "one cell per column");
        if self.kinds.len() == 1 && out.len() == self.start {
            out.extend_from_slice(b"\"\"");
        }
        out.push(b'\n');
        self.col = 0;
    }
}

/// A batch of rows of a Parquet table, given column by column in the columns' order, each
/// column's values for all the batch's rows at once ([`TableSink::batch`]); the cells are the
/// ones [`TableSink::num`], [`TableSink::int`] and [`TableSink::text`] would store.
pub struct ColumnBatch<'a> {
    p: &'a mut ParquetSink,
    col: usize,
    n: usize,
}

impl ColumnBatch<'_> {
    /// The next column: numbers (None, or not finite: null).
    pub fn num(&mut self, vals: impl Iterator<Item = Option<f64>>) {
        let vals = vals.take(self.n).map(|v| v.filter(|x| x.is_finite()));
        match &mut self.p.bufs[self.col] {
            Buf::Num(c) => c.fill(self.n, vals),
            Buf::Int(c) => c.fill(self.n, vals.map(|v| v.map(|x| x as i64))),
            Buf::Text(..) => debug_assert!(false, "a number in a text column"),
        }
        self.col += 1;
    }

    /// The next column: whole numbers.
    pub fn int(&mut self, vals: impl Iterator<Item = Option<i64>>) {
        if let Buf::Int(c) = &mut self.p.bufs[self.col] {
            c.fill(self.n, vals);
        }
        self.col += 1;
    }

    /// The next column: all `n` cells null (an input the model lacks).
    pub fn nulls(&mut self) {
        let n = self.n;
        match &mut self.p.bufs[self.col] {
            Buf::Num(c) => c.nulls(n),
            Buf::Int(c) => c.nulls(n),
            Buf::Text(_, def, _) => def.resize(def.len() + n, 0),
        }
        self.col += 1;
    }

    /// The next column: text (None: null), from a fixed set of texts (a status): each cell
    /// refers to the static text, neither copied nor counted.
    pub fn text(&mut self, vals: impl Iterator<Item = Option<&'static str>>) {
        if let Buf::Text(out, def, _) = &mut self.p.bufs[self.col] {
            def.reserve(self.n);
            for v in vals.take(self.n) {
                def.push(v.is_some() as i16);
                if let Some(t) = v {
                    out.push(ByteArray::from(bytes::Bytes::from_static(t.as_bytes())));
                }
            }
        }
        self.col += 1;
    }

    /// Ends the batch (after one column per table column), closing the row group when full. A
    /// batch that did not give every column its `n` cells (a writer's bug) is an error here,
    /// before it could misalign the file's columns.
    pub fn end(self) -> Result<()> {
        self.p.rows += self.n;
        let rows = self.p.rows;
        let full = self.p.bufs.iter().all(|b| match b {
            Buf::Num(c) => c.nd == rows,
            Buf::Int(c) => c.nd == rows,
            Buf::Text(_, d, _) => d.len() == rows,
        });
        if self.col != self.p.bufs.len() || !full || rows > ROW_GROUP {
            return Err(pq_err(
                self.p.file.path(),
                format!(
                    "a batch of {} rows filled {} of the table's {} columns, or not each with all its rows, or more rows than the row group takes",
                    self.n,
                    self.col,
                    self.p.bufs.len()
                ),
            ));
        }
        if rows == ROW_GROUP {
            self.p.flush_group()?;
        }
        Ok(())
    }
}

/// A number column's cells of the row group being filled: value slots and definition levels
/// (1: a value, 0: null) allocated once for a whole row group (zeroed pages, mapped as they
/// are touched), and how many of each hold cells. A batch writes straight into them: clearing
/// the slots it was about to overwrite (a `resize`) cost a tenth of the writer.
struct Slots<T> {
    vals: Vec<T>,
    nv: usize,
    def: Vec<i16>,
    nd: usize,
}

impl<T: Copy + Default> Slots<T> {
    fn new() -> Slots<T> {
        Slots {
            vals: vec![T::default(); ROW_GROUP],
            nv: 0,
            def: vec![0; ROW_GROUP],
            nd: 0,
        }
    }

    /// One cell.
    fn push(&mut self, v: Option<T>) {
        // `end_row` closes the row group at ROW_GROUP rows, so a cell always has its slot.
        self.def[self.nd] = v.is_some() as i16;
        self.nd += 1;
        if let Some(x) = v {
            self.vals[self.nv] = x;
            self.nv += 1;
        }
    }

    /// At most `n` cells (within the row group), without a branch per cell: every cell stores
    /// a value slot, and only a value's slot is kept (the next cell's overwrites a null's).
    #[inline(always)]
    fn fill(&mut self, n: usize, vals: impl Iterator<Item = Option<T>>) {
        // Within the row group: a batch of more rows leaves its columns short (an error at
        // its end), not a write past the slots.
        let n = n.min(ROW_GROUP - self.nd);
        let d = &mut self.def[self.nd..self.nd + n];
        let o = &mut self.vals[self.nv..self.nv + n];
        let (mut i, mut w) = (0, 0);
        for v in vals.take(n) {
            let (set, x) = match v {
                Some(x) => (1, x),
                None => (0, T::default()),
            };
            d[i] = set;
            o[w] = x;
            (i, w) = (i + 1, w + set as usize);
        }
        self.nd += i;
        self.nv += w;
    }

    /// Empties it for the next row group (the slots stay).
    fn clear(&mut self) {
        (self.nv, self.nd) = (0, 0);
    }

    /// `n` null cells.
    fn nulls(&mut self, n: usize) {
        let n = n.min(ROW_GROUP - self.nd);
        self.def[self.nd..self.nd + n].fill(0);
        self.nd += n;
    }
}

/// The text cell `t` as a Parquet value: a shared copy of the column's last one when it repeats
/// (a status), not a new allocation per row.
fn shared_text(last: &mut Option<ByteArray>, t: &str) -> ByteArray {
    match last {
        Some(l) if l.data() == t.as_bytes() => l.clone(),
        _ => last.insert(ByteArray::from(t)).clone(),
    }
}

/// The bytes on their way to a Parquet file, counted and hashed (the sidecar's print of it).
type Hashing = super::csv_out::Hashing<std::io::BufWriter<std::fs::File>>;

/// One column's cells of the row group being filled, with their definition levels (1: a
/// value, 0: null).
enum Buf {
    Num(Slots<f64>),
    Int(Slots<i64>),
    /// Text cells, and the last one: a repeated text (a status) is a shared copy of it, not a
    /// new allocation per row.
    Text(Vec<ByteArray>, Vec<i16>, Option<ByteArray>),
}

/// A Parquet file written row group by row group.
struct ParquetSink {
    w: SerializedFileWriter<Hashing>,
    file: AtomicFile,
    bufs: Vec<Buf>,
    rows: usize,
    /// Row groups written column by column through `next_column`, on this thread: the
    /// reference a test holds the parallel encoding to (nothing else sets it).
    serial: bool,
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
        let mut props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(
                ZstdLevel::try_new(ZSTD_LEVEL).map_err(|e| pq_err(path, e))?,
            ))
            .set_created_by(format!("duffsweep {}", env!("CARGO_PKG_VERSION")));
        // Numbers go without a dictionary, byte-stream-split (byte k of every value together:
        // ZSTD finds the shared exponent and leading mantissa bytes there, and runs faster on
        // it). Measured values are all different; the inputs' dictionaries (a sampled input
        // hashed every value before falling back) took 12 % of the writer's profile for files
        // of about the same size (docs/performance.md). Counts and text repeat and keep
        // theirs, up to 8,192 distinct values a row group.
        props = props.set_dictionary_page_size_limit(DICTIONARY_LIMIT);
        for c in columns.iter() {
            let path = ColumnPath::from(c.name);
            if matches!(c.kind, ColKind::Float | ColKind::Exact) {
                props = props.set_column_dictionary_enabled(path.clone(), false);
                props = props.set_column_encoding(path, Encoding::BYTE_STREAM_SPLIT);
            }
        }
        let props = props.build();
        let mut file = AtomicFile::create(path)?;
        let clone = file.writer().try_clone().map_err(|e| Error::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let sink = Hashing {
            inner: std::io::BufWriter::with_capacity(1 << 20, clone),
            n: 0,
            h: Xxh64::default(),
        };
        let w = SerializedFileWriter::new(sink, Arc::new(schema), Arc::new(props))
            .map_err(|e| pq_err(path, e))?;
        let bufs = columns
            .iter()
            .map(|c| match c.kind {
                ColKind::Int => Buf::Int(Slots::new()),
                ColKind::Exact | ColKind::Float => Buf::Num(Slots::new()),
                ColKind::Text => Buf::Text(Vec::new(), Vec::new(), None),
            })
            .collect();
        Ok(ParquetSink {
            w,
            file,
            bufs,
            rows: 0,
            serial: false,
        })
    }

    fn push_num(&mut self, col: usize, v: Option<f64>) {
        if let Buf::Num(c) = &mut self.bufs[col] {
            c.push(v);
        }
    }

    fn push_int(&mut self, col: usize, v: Option<i64>) {
        if let Buf::Int(c) = &mut self.bufs[col] {
            c.push(v);
        }
    }

    fn push_text(&mut self, col: usize, v: Option<&str>) {
        if let Buf::Text(vals, def, last) = &mut self.bufs[col] {
            def.push(v.is_some() as i16);
            if let Some(t) = v {
                vals.push(shared_text(last, t));
            }
        }
    }

    fn end_row(&mut self) -> Result<()> {
        self.rows += 1;
        if self.rows == ROW_GROUP {
            self.flush_group()?;
        }
        Ok(())
    }

    /// Writes the buffered rows as one row group: each column chunk encoded and compressed
    /// in memory on a core of its own, then spliced into the file in the columns' order (the
    /// bytes `next_column` would write there, its offsets rebased).
    fn flush_group(&mut self) -> Result<()> {
        use rayon::prelude::*;
        if self.rows == 0 {
            return Ok(());
        }
        let path = self.file.path().to_path_buf();
        let e = |e| pq_err(&path, e);
        if self.serial {
            write_group_serially(&mut self.w, &self.bufs).map_err(e)?;
        } else {
            let (schema, props) = (self.w.schema_descr(), self.w.properties());
            let chunks: Vec<_> = self
                .bufs
                .par_iter()
                .enumerate()
                .map(|(i, b)| encode_chunk(schema.column(i), props.clone(), b))
                .collect();
            let mut g = self.w.next_row_group().map_err(e)?;
            for c in chunks {
                let (bytes, close) = c.map_err(e)?;
                g.append_column(&bytes, close).map_err(e)?;
            }
            g.close().map_err(e)?;
        }
        for b in &mut self.bufs {
            match b {
                Buf::Num(s) => s.clear(),
                Buf::Int(s) => s.clear(),
                Buf::Text(v, d, _) => {
                    v.clear();
                    d.clear();
                }
            }
        }
        self.rows = 0;
        Ok(())
    }

    fn finish(mut self, meta: &[(&str, String)]) -> Result<(u64, u64)> {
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
        let print = (sink.n, sink.h.digest());
        drop(sink);
        self.file.commit()?;
        Ok(print)
    }
}

/// A row group written column by column through the file's own writer (`next_column`).
fn write_group_serially(
    w: &mut SerializedFileWriter<Hashing>,
    bufs: &[Buf],
) -> parquet::errors::Result<()> {
    use parquet::data_type::{ByteArrayType, DoubleType, Int64Type};
    let mut g = w.next_row_group()?;
    for b in bufs {
        let Some(mut c) = g.next_column()? else {
            return Err(parquet::errors::ParquetError::General(
                "the schema has fewer columns than the rows".into(),
            ));
        };
        match b {
            Buf::Num(s) => {
                c.typed::<DoubleType>()
                    .write_batch(&s.vals[..s.nv], Some(&s.def[..s.nd]), None)?;
            }
            Buf::Int(s) => {
                c.typed::<Int64Type>()
                    .write_batch(&s.vals[..s.nv], Some(&s.def[..s.nd]), None)?;
            }
            Buf::Text(v, d, _) => {
                c.typed::<ByteArrayType>().write_batch(v, Some(d), None)?;
            }
        }
        c.close()?;
    }
    g.close()?;
    Ok(())
}

/// One column chunk of a row group, encoded and compressed into memory: its bytes, and what
/// closing its writer reported (for `append_column`).
fn encode_chunk(
    descr: parquet::schema::types::ColumnDescPtr,
    props: parquet::file::properties::WriterPropertiesPtr,
    b: &Buf,
) -> parquet::errors::Result<(bytes::Bytes, parquet::column::writer::ColumnCloseResult)> {
    use parquet::column::writer::{get_column_writer, ColumnWriter};
    use parquet::file::writer::{SerializedPageWriter, TrackedWrite};
    let mut out = TrackedWrite::new(Vec::new());
    let mut w = get_column_writer(descr, props, Box::new(SerializedPageWriter::new(&mut out)));
    match (b, &mut w) {
        (Buf::Num(s), ColumnWriter::DoubleColumnWriter(w)) => {
            w.write_batch(&s.vals[..s.nv], Some(&s.def[..s.nd]), None)?;
        }
        (Buf::Int(s), ColumnWriter::Int64ColumnWriter(w)) => {
            w.write_batch(&s.vals[..s.nv], Some(&s.def[..s.nd]), None)?;
        }
        (Buf::Text(v, d, _), ColumnWriter::ByteArrayColumnWriter(w)) => {
            w.write_batch(v, Some(d), None)?;
        }
        _ => {
            return Err(parquet::errors::ParquetError::General(
                "a column's cells are not of its schema's type".into(),
            ))
        }
    }
    let close = w.close()?;
    Ok((bytes::Bytes::from(out.into_inner()?), close))
}

/// A cell's number: NaN where it is empty or not one.
fn number_of(cell: &str) -> f64 {
    cell.trim().parse().unwrap_or(f64::NAN)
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
    Parquet(Box<ParquetRows>),
}

/// A Parquet file read row group by row group, each column decoded whole (far faster than
/// assembling rows field by field).
struct ParquetRows {
    file: parquet::file::serialized_reader::SerializedFileReader<std::fs::File>,
    /// The next row group to decode.
    group: usize,
    /// The decoded row group's columns and the next row in it.
    cols: Vec<ColData>,
    row: usize,
    rows: usize,
    /// Rows handed out before this row group (for messages).
    before: usize,
}

/// One decoded column of a row group: a cell per row, None for null.
enum ColData {
    Num(Vec<Option<f64>>),
    Int(Vec<Option<i64>>),
    Text(Vec<Option<String>>),
}

/// Reads a column chunk's `rows` records: their definition levels and non-null values.
fn read_all<T: parquet::data_type::DataType>(
    r: &mut parquet::column::reader::ColumnReaderImpl<T>,
    rows: usize,
    def: &mut Vec<i16>,
    values: &mut Vec<T::T>,
) -> parquet::errors::Result<()> {
    let mut got = 0;
    while got < rows {
        let (n, _, _) = r.read_records(rows - got, Some(def), None, values)?;
        if n == 0 {
            break;
        }
        got += n;
    }
    Ok(())
}

/// Spreads the non-null `values` over the rows by their definition levels.
fn spread<T>(values: Vec<T>, def: &[i16], rows: usize) -> Vec<Option<T>> {
    if def.len() < rows {
        return values.into_iter().map(Some).collect();
    }
    let mut it = values.into_iter();
    def[..rows]
        .iter()
        .map(|&d| if d > 0 { it.next() } else { None })
        .collect()
}

impl ParquetRows {
    /// Decodes the next row group; false at the end of the file.
    fn next_group(&mut self) -> parquet::errors::Result<bool> {
        use parquet::column::reader::ColumnReader;
        use parquet::file::reader::FileReader;
        if self.group >= self.file.num_row_groups() {
            return Ok(false);
        }
        let g = self.file.get_row_group(self.group)?;
        let rows = g.metadata().num_rows() as usize;
        let mut cols = Vec::with_capacity(g.num_columns());
        for c in 0..g.num_columns() {
            let mut def: Vec<i16> = Vec::with_capacity(rows);
            cols.push(match g.get_column_reader(c)? {
                ColumnReader::DoubleColumnReader(mut r) => {
                    let mut v: Vec<f64> = Vec::with_capacity(rows);
                    read_all(&mut r, rows, &mut def, &mut v)?;
                    ColData::Num(spread(v, &def, rows))
                }
                ColumnReader::FloatColumnReader(mut r) => {
                    let mut v: Vec<f32> = Vec::with_capacity(rows);
                    read_all(&mut r, rows, &mut def, &mut v)?;
                    ColData::Num(spread(v.into_iter().map(f64::from).collect(), &def, rows))
                }
                ColumnReader::Int64ColumnReader(mut r) => {
                    let mut v: Vec<i64> = Vec::with_capacity(rows);
                    read_all(&mut r, rows, &mut def, &mut v)?;
                    ColData::Int(spread(v, &def, rows))
                }
                ColumnReader::Int32ColumnReader(mut r) => {
                    let mut v: Vec<i32> = Vec::with_capacity(rows);
                    read_all(&mut r, rows, &mut def, &mut v)?;
                    ColData::Int(spread(v.into_iter().map(i64::from).collect(), &def, rows))
                }
                ColumnReader::ByteArrayColumnReader(mut r) => {
                    let mut v: Vec<ByteArray> = Vec::with_capacity(rows);
                    read_all(&mut r, rows, &mut def, &mut v)?;
                    let text = v
                        .iter()
                        .map(|b| String::from_utf8_lossy(b.data()).into_owned())
                        .collect();
                    ColData::Text(spread(text, &def, rows))
                }
                _ => {
                    return Err(parquet::errors::ParquetError::General(format!(
                        "column {} has a type duffsweep does not write",
                        c + 1
                    )))
                }
            });
        }
        self.before += self.rows;
        (self.cols, self.row, self.rows) = (cols, 0, rows);
        self.group += 1;
        Ok(true)
    }

    /// Steps to the next row, decoding the next row group where the last one ended: its index
    /// in the decoded group, None at the end, or the error.
    fn advance(&mut self) -> Option<std::result::Result<usize, String>> {
        while self.row >= self.rows {
            match self.next_group() {
                Ok(true) => {}
                Ok(false) => return None,
                Err(e) => {
                    self.group = usize::MAX;
                    return Some(Err(format!(
                        "is not valid Parquet after row {} ({e})",
                        self.before + self.rows
                    )));
                }
            }
        }
        self.row += 1;
        Some(Ok(self.row - 1))
    }

    /// The next row's cells `cols` as numbers (NaN where null or not a number), not printed.
    fn next_numbers<const N: usize>(
        &mut self,
        cols: &[usize; N],
    ) -> Option<std::result::Result<[f64; N], String>> {
        let k = match self.advance()? {
            Ok(k) => k,
            Err(e) => return Some(Err(e)),
        };
        Some(Ok(cols.map(|c| match self.cols.get(c) {
            Some(ColData::Num(v)) => v[k].unwrap_or(f64::NAN),
            Some(ColData::Int(v)) => v[k].map_or(f64::NAN, |x| x as f64),
            Some(ColData::Text(v)) => number_of(v[k].as_deref().unwrap_or("")),
            None => f64::NAN,
        })))
    }

    /// The next row as text cells.
    fn next_row(&mut self) -> Option<std::result::Result<csv::StringRecord, String>> {
        let k = match self.advance()? {
            Ok(k) => k,
            Err(e) => return Some(Err(e)),
        };
        let mut rec = csv::StringRecord::new();
        for c in &self.cols {
            match c {
                ColData::Num(v) => match v[k] {
                    Some(x) => rec.push_field(&format!("{x}")),
                    None => rec.push_field(""),
                },
                ColData::Int(v) => match v[k] {
                    Some(x) => rec.push_field(&x.to_string()),
                    None => rec.push_field(""),
                },
                ColData::Text(v) => rec.push_field(v[k].as_deref().unwrap_or("")),
            }
        }
        Some(Ok(rec))
    }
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
                inner: Reader::Parquet(Box::new(ParquetRows {
                    file: r,
                    group: 0,
                    cols: Vec::new(),
                    row: 0,
                    rows: 0,
                    before: 0,
                })),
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

    /// The cells `cols` of each row as numbers, in file order: NaN where a cell is empty (null)
    /// or not a number; whole numbers exact up to 2⁵³. For Parquet the decoded values
    /// themselves (no text in between), for CSV the cells parsed.
    pub fn numbers<const N: usize>(
        &mut self,
        cols: [usize; N],
    ) -> Box<dyn Iterator<Item = std::result::Result<[f64; N], String>> + '_> {
        match &mut self.inner {
            Reader::Csv(r) => Box::new(r.records().enumerate().map(move |(k, rec)| {
                let rec = rec.map_err(|e| format!("is not valid CSV at row {} ({e})", k + 1))?;
                Ok(cols.map(|c| number_of(rec.get(c).unwrap_or(""))))
            })),
            Reader::Parquet(p) => Box::new(std::iter::from_fn(move || p.next_numbers(&cols))),
        }
    }

    /// The rows, in file order; an error names what is wrong ("is not valid CSV at row N (…)").
    pub fn records(
        &mut self,
    ) -> Box<dyn Iterator<Item = std::result::Result<csv::StringRecord, String>> + '_> {
        match &mut self.inner {
            Reader::Csv(r) => Box::new(r.records().enumerate().map(|(k, rec)| {
                rec.map_err(|e| format!("is not valid CSV at row {} ({e})", k + 1))
            })),
            Reader::Parquet(p) => Box::new(std::iter::from_fn(move || p.next_row())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row `r`'s cells: every kind, nulls, non-finite numbers (null too), repeated text.
    fn cells(r: usize) -> (Option<i64>, Option<f64>, Option<f64>, Option<&'static str>) {
        let x = (r as f64 * 0.618_033_988_75).fract() - 0.5;
        let f = match r % 97 {
            0 => None,
            1 => Some(f64::NAN),
            2 => Some(f64::INFINITY),
            _ => Some(x * 1e3),
        };
        let t = match r % 89 {
            0 => None,
            k if k < 40 => Some("ok"),
            _ => Some("unsettled"),
        };
        (
            (!r.is_multiple_of(31)).then_some(r as i64),
            Some((r / 7) as f64),
            f,
            t,
        )
    }

    /// Rows 0 … n−1 of [`cells`], cell by cell.
    fn push_rows(s: &mut TableSink, n: usize) {
        for r in 0..n {
            let (i, e, f, t) = cells(r);
            s.int(i);
            s.num(e);
            s.num(f);
            s.text(t);
            s.end_row().unwrap();
        }
    }

    const COLUMNS: [Column; 4] = [
        Column {
            name: "row",
            kind: ColKind::Int,
        },
        Column {
            name: "x0",
            kind: ColKind::Exact,
        },
        Column {
            name: "peak",
            kind: ColKind::Float,
        },
        Column {
            name: "status",
            kind: ColKind::Text,
        },
    ];

    /// Batches of uneven sizes, cut where the row groups end, write the very file that the
    /// same cells pushed one by one write (three row groups, the last one short).
    #[test]
    fn batches_write_the_file_cells_write() {
        let n = 2 * ROW_GROUP + 12_345;
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.parquet"), dir.path().join("b.parquet"));
        let mut s = TableSink::new(TableFormat::Parquet, &COLUMNS, Some(&a)).unwrap();
        push_rows(&mut s, n);
        let pa = s.finish(&[("k", "v".into())]).unwrap();
        let mut s = TableSink::new(TableFormat::Parquet, &COLUMNS, Some(&b)).unwrap();
        let (mut done, mut size) = (0, 1);
        while done < n {
            let k = s.room().unwrap().min(size).min(n - done);
            let rows = done..done + k;
            let mut c = s.batch(k).unwrap();
            c.int(rows.clone().map(|r| cells(r).0));
            c.num(rows.clone().map(|r| cells(r).1));
            c.num(rows.clone().map(|r| cells(r).2));
            c.text(rows.map(|r| cells(r).3));
            c.end().unwrap();
            done += k;
            size = size * 7 + 3;
        }
        let pb = s.finish(&[("k", "v".into())]).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert_eq!(pa, pb);
        // CSV takes no batches.
        let c = dir.path().join("c.csv");
        let mut s = TableSink::new(TableFormat::Csv, &COLUMNS, Some(&c)).unwrap();
        assert!(s.room().is_none() && s.batch(1).is_none());
    }

    /// Column chunks encoded on all cores and spliced into the file are the bytes the file's
    /// own writer writes column by column: three row groups, nulls, text.
    #[test]
    fn parallel_column_chunks_are_the_bytes_of_serial_ones() {
        let n = 2 * ROW_GROUP + 12_345;
        let dir = tempfile::tempdir().unwrap();
        let mut files = vec![];
        for serial in [true, false] {
            let path = dir.path().join(format!("{serial}.parquet"));
            let mut s = TableSink::new(TableFormat::Parquet, &COLUMNS, Some(&path)).unwrap();
            if let Sink::Parquet(p) = &mut s.inner {
                p.serial = serial;
            }
            push_rows(&mut s, n);
            let print = s.finish(&[("k", "v".into())]).unwrap();
            files.push((std::fs::read(&path).unwrap(), print));
        }
        assert!(files[0] == files[1]);
    }

    #[test]
    fn a_batch_that_skips_a_column_or_rows_is_an_error_and_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.parquet");
        let mut s = TableSink::new(TableFormat::Parquet, &COLUMNS, Some(&a)).unwrap();
        let mut c = s.batch(3).unwrap();
        c.int((0..3).map(|r| cells(r).0));
        c.num((0..3).map(|r| cells(r).1));
        c.text((0..3).map(|r| cells(r).3));
        let e = c.end().unwrap_err().to_string();
        assert!(e.contains("filled 3 of the table's 4 columns"), "{e}");
        let mut s = TableSink::new(TableFormat::Parquet, &COLUMNS, Some(&a)).unwrap();
        let mut c = s.batch(3).unwrap();
        c.int((0..3).map(|r| cells(r).0));
        c.num((0..2).map(|r| cells(r).1));
        c.num((0..3).map(|r| cells(r).2));
        c.text((0..3).map(|r| cells(r).3));
        assert!(c.end().is_err());
        drop(s);
        assert!(!a.exists());
        // More rows than a row group takes: an error, not a write past its slots.
        let mut s = TableSink::new(TableFormat::Parquet, &COLUMNS, Some(&a)).unwrap();
        let n = ROW_GROUP + 5;
        let mut c = s.batch(n).unwrap();
        c.int((0..n).map(|r| cells(r).0));
        c.nulls();
        c.num((0..n).map(|r| cells(r).2));
        c.text((0..n).map(|r| cells(r).3));
        assert!(c.end().is_err());
        drop(s);
        assert!(!a.exists());
    }

    /// `numbers` gives a Parquet file's values themselves and a CSV's cells parsed: for every
    /// row and column what its text cell (`records`) reads as, NaN for an empty cell or text,
    /// across row groups.
    #[test]
    fn numbers_are_the_cells_read_as_numbers() {
        let n = ROW_GROUP + 4_321;
        let dir = tempfile::tempdir().unwrap();
        for (format, name) in [
            (TableFormat::Parquet, "t.parquet"),
            (TableFormat::Csv, "t.csv"),
        ] {
            let path = dir.path().join(name);
            let mut s = TableSink::new(format, &COLUMNS, Some(&path)).unwrap();
            push_rows(&mut s, n);
            s.finish(&[]).unwrap();
            let mut text = TableReader::open(&path).unwrap();
            let want: Vec<[f64; 4]> = text
                .records()
                .map(|r| {
                    let r = r.unwrap();
                    std::array::from_fn(|c| r[c].parse().unwrap_or(f64::NAN))
                })
                .collect();
            let mut num = TableReader::open(&path).unwrap();
            let got: Vec<[f64; 4]> = num.numbers([0, 1, 2, 3]).map(|r| r.unwrap()).collect();
            assert_eq!(got.len(), n, "{name}");
            for (r, (g, w)) in got.iter().zip(&want).enumerate() {
                for c in 0..4 {
                    assert!(
                        g[c] == w[c] || (g[c].is_nan() && w[c].is_nan()),
                        "{name} row {r} column {c}: {} against {}",
                        g[c],
                        w[c]
                    );
                }
            }
            // A column picked twice, and in another order.
            let mut again = TableReader::open(&path).unwrap();
            let first = again.numbers([2, 0, 2]).next().unwrap().unwrap();
            assert!(
                first[0].is_nan() && first[1].is_nan() && first[2].is_nan(),
                "{first:?}"
            );
            let second = again.numbers([2, 0, 2]).next().unwrap().unwrap();
            assert_eq!(second[1], 1.0);
            assert_eq!(second[0].to_bits(), second[2].to_bits());
        }
    }
}
