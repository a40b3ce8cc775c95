//! JSON files written atomically: the metadata sidecar of a run (which the app assembles: its
//! configuration, device, precision, method, version and wall time) and other JSON reports.

use super::AtomicFile;
use crate::error::{Error, Result};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// Writes `value` as pretty-printed JSON (and a final newline), atomically.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    let s = serde_json::to_string_pretty(value).map_err(|e| Error::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e),
    })?;
    f.writer()
        .write_all(s.as_bytes())
        .and_then(|_| f.writer().write_all(b"\n"))
        .map_err(|e| Error::Io {
            path: path.display().to_string(),
            source: e,
        })?;
    f.commit()
}
