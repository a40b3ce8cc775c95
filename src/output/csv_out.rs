//! CSV tables streamed to a file (atomically: it appears only when finished) or to stdout. The
//! columns are the caller's (a sweep's rows are laid out by `app::rows`).

use super::AtomicFile;
use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// Streams rows to a file (atomically) or to stdout.
pub struct CsvSink {
    w: csv::Writer<Box<dyn Write>>,
    file: Option<AtomicFile>,
}

impl CsvSink {
    pub fn new<T: AsRef<[u8]>>(header: &[T], path: Option<&Path>) -> Result<CsvSink> {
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
