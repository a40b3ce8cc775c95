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
pub struct CsvSink {
    w: csv::Writer<Hashing<Box<dyn Write + Send>>>,
    file: Option<AtomicFile>,
}

impl CsvSink {
    pub fn new<T: AsRef<[u8]>>(header: &[T], path: Option<&Path>) -> Result<CsvSink> {
        let (boxed, file): (Box<dyn Write + Send>, Option<AtomicFile>) = match path {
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
        let hashing = Hashing {
            inner: boxed,
            n: 0,
            h: Fnv1a::default(),
        };
        let mut w = csv::WriterBuilder::new()
            .buffer_capacity(1 << 16)
            .from_writer(hashing);
        w.write_record(header)?;
        Ok(CsvSink { w, file })
    }

    /// Writes one record (as many cells as the header).
    pub fn write_record<I, T>(&mut self, rec: I) -> Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.w.write_record(rec)?;
        Ok(())
    }

    /// Flushes and, for a file, moves it into place; returns the bytes written and their hash.
    pub fn finish(self) -> Result<(u64, Fnv1a)> {
        let CsvSink { w, file } = self;
        let mut inner = w.into_inner().map_err(|e| Error::Io {
            path: "CSV output".into(),
            source: e.into_error(),
        })?;
        inner.flush().map_err(|e| Error::Io {
            path: "CSV output".into(),
            source: e,
        })?;
        let print = (inner.n, inner.h);
        drop(inner);
        if let Some(f) = file {
            f.commit()?;
        }
        Ok(print)
    }
}
