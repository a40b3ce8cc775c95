//! CSV tables streamed to a file (atomically: it appears only when finished) or to stdout. The
//! columns are the caller's (a sweep's rows are laid out by `app::rows`).

use super::AtomicFile;
use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// FNV-1a, 64 bits, of a byte stream: the fingerprint by which a sidecar names its CSV.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fnv1a(pub u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// The hash of a whole file.
    pub fn of_file(path: &Path) -> std::io::Result<(u64, Fnv1a)> {
        use std::io::Read;
        let mut f = std::io::BufReader::new(std::fs::File::open(path)?);
        let (mut h, mut n, mut buf) = (Fnv1a::default(), 0u64, vec![0u8; 1 << 16]);
        loop {
            let k = f.read(&mut buf)?;
            if k == 0 {
                return Ok((n, h));
            }
            h.update(&buf[..k]);
            n += k as u64;
        }
    }
}

/// Counts and hashes what passes through to the inner writer.
pub(crate) struct Hashing<W> {
    pub(crate) inner: W,
    pub(crate) n: u64,
    pub(crate) h: Fnv1a,
}

impl<W: Write> Write for Hashing<W> {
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

/// Streams rows to a file (atomically) or to stdout; it may move to another thread (the
/// file is committed where `finish` is called).
///
/// The records are laid out here, not by the `csv` crate (which reads them back): a field is
/// quoted when it holds a comma, a quote, `\n` or `\r` (a quote doubled inside), a record of a
/// single empty field is written `""`, and records end in `\n`: the bytes `csv::Writer` writes
/// with its defaults (tested against it), without its per-field state machine, which was the
/// larger half of a sweep row's cost.
pub struct CsvSink {
    out: Hashing<Box<dyn Write + Send>>,
    /// Whole records waiting to be written, up to `FLUSH_AT` bytes.
    buf: Vec<u8>,
    file: Option<AtomicFile>,
}

/// Bytes of whole records gathered before they are hashed and written.
const FLUSH_AT: usize = 1 << 16;

/// `f` as one CSV field, quoted if it must be.
#[inline]
fn push_field(buf: &mut Vec<u8>, f: &[u8]) {
    if f.iter().any(|&b| matches!(b, b',' | b'"' | b'\n' | b'\r')) {
        buf.push(b'"');
        for &b in f {
            if b == b'"' {
                buf.push(b'"');
            }
            buf.push(b);
        }
        buf.push(b'"');
    } else {
        buf.extend_from_slice(f);
    }
}

fn io_err(e: std::io::Error) -> Error {
    Error::Io {
        path: "CSV output".into(),
        source: e,
    }
}

impl CsvSink {
    pub fn new<T: AsRef<[u8]>>(header: &[T], path: Option<&Path>) -> Result<CsvSink> {
        let (boxed, file): (Box<dyn Write + Send>, Option<AtomicFile>) = match path {
            None => (Box::new(std::io::stdout()), None),
            Some(p) => {
                let mut f = AtomicFile::create(p)?;
                let clone = f.writer().try_clone().map_err(|e| Error::Io {
                    path: p.display().to_string(),
                    source: e,
                })?;
                (Box::new(clone), Some(f))
            }
        };
        let out = Hashing {
            inner: boxed,
            n: 0,
            h: Fnv1a::default(),
        };
        let mut sink = CsvSink {
            out,
            buf: Vec::with_capacity(FLUSH_AT + 4096),
            file,
        };
        sink.write_record(header)?;
        Ok(sink)
    }

    /// Writes one record (as many cells as the header).
    pub fn write_record<I, T>(&mut self, rec: I) -> Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        let start = self.buf.len();
        let mut fields = 0;
        for (i, f) in rec.into_iter().enumerate() {
            if i > 0 {
                self.buf.push(b',');
            }
            push_field(&mut self.buf, f.as_ref());
            fields += 1;
        }
        if fields == 1 && self.buf.len() == start {
            self.buf.extend_from_slice(b"\"\"");
        }
        self.buf.push(b'\n');
        if self.buf.len() >= FLUSH_AT {
            self.out.write_all(&self.buf).map_err(io_err)?;
            self.buf.clear();
        }
        Ok(())
    }

    /// Writes one record of `cells`, where only those marked in `text` may need quotes (a
    /// number's text never does, and is copied without a look).
    pub fn write_cells(&mut self, cells: &[String], text: &[bool]) -> Result<()> {
        if cells.len() == 1 {
            return self.write_record(cells);
        }
        for (i, (c, &t)) in cells.iter().zip(text).enumerate() {
            if i > 0 {
                self.buf.push(b',');
            }
            if t {
                push_field(&mut self.buf, c.as_bytes());
            } else {
                debug_assert!(!c.bytes().any(|b| matches!(b, b',' | b'"' | b'\n' | b'\r')));
                self.buf.extend_from_slice(c.as_bytes());
            }
        }
        self.buf.push(b'\n');
        if self.buf.len() >= FLUSH_AT {
            self.out.write_all(&self.buf).map_err(io_err)?;
            self.buf.clear();
        }
        Ok(())
    }

    /// Flushes and, for a file, moves it into place; returns the bytes written and their hash.
    pub fn finish(self) -> Result<(u64, Fnv1a)> {
        let CsvSink {
            mut out, buf, file, ..
        } = self;
        out.write_all(&buf).map_err(io_err)?;
        out.flush().map_err(io_err)?;
        let print = (out.n, out.h);
        drop(out);
        if let Some(f) = file {
            f.commit()?;
        }
        Ok(print)
    }
}

#[cfg(test)]
mod tests {
    use super::CsvSink;

    /// The records' bytes as `csv::Writer` writes them with its defaults.
    fn by_csv_crate(records: &[Vec<&str>]) -> Vec<u8> {
        let mut w = csv::WriterBuilder::new()
            .flexible(true)
            .from_writer(Vec::new());
        for r in records {
            w.write_record(r).unwrap();
        }
        w.into_inner().unwrap()
    }

    #[test]
    fn records_are_the_bytes_the_csv_crate_writes() {
        let records: Vec<Vec<&str>> = vec![
            vec!["phi0", "f0", "status"],
            vec!["1.5", "-2.000000000e-3", "ok"],
            vec!["", "", ""],
            vec!["a,b", "say \"hi\"", "two\nlines"],
            vec!["cr\rhere", "\"", ","],
            vec![" lead", "trail ", "#hash"],
            vec![""],
            vec!["only"],
            vec!["ünï", "µs", "π"],
        ];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut s = CsvSink::new(&records[0], Some(&path)).unwrap();
        for r in &records[1..] {
            s.write_record(r).unwrap();
        }
        let (n, h) = s.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes, by_csv_crate(&records));
        assert_eq!(n, bytes.len() as u64);
        let mut want = super::Fnv1a::default();
        want.update(&bytes);
        assert_eq!(h, want);
    }

    #[test]
    fn typed_cells_are_the_same_bytes() {
        // Numbers unscanned, text quoted where it must be.
        let records: Vec<Vec<&str>> = vec![
            vec!["x0", "amplitude", "status"],
            vec!["1.5", "2.000000000e0", "ok"],
            vec!["-3", "", "a,\"b\""],
            vec!["", "1e-300", ""],
        ];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut s = CsvSink::new(&records[0], Some(&path)).unwrap();
        for r in &records[1..] {
            let cells: Vec<String> = r.iter().map(|c| c.to_string()).collect();
            s.write_cells(&cells, &[false, false, true]).unwrap();
        }
        s.finish().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), by_csv_crate(&records));
    }

    #[test]
    fn a_file_larger_than_the_buffer_is_whole() {
        let rows: Vec<Vec<String>> = (0..20_000)
            .map(|i| vec![format!("{i}"), format!("{}", i as f64 * 0.5), "x,y".into()])
            .collect();
        let refs: Vec<Vec<&str>> = rows
            .iter()
            .map(|r| r.iter().map(String::as_str).collect())
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut s = CsvSink::new(&["i", "half", "text"], Some(&path)).unwrap();
        for r in &refs {
            s.write_record(r).unwrap();
        }
        s.finish().unwrap();
        let mut all = vec![vec!["i", "half", "text"]];
        all.extend(refs);
        assert_eq!(std::fs::read(&path).unwrap(), by_csv_crate(&all));
    }
}
