//! Output, the ground floor: atomic files (temporary file in the destination folder, renamed on
//! success, so a failed run leaves nothing), CSV tables, JSON files and PNG/SVG figures. It knows
//! no engine type: the app lays out the rows (`app::rows`) and the sidecar (`app::sweep`).

pub mod csv_out;
pub mod meta;
pub mod plot;
pub mod table;

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file that appears at its path only when `commit` is called; dropped uncommitted, it vanishes.
pub struct AtomicFile {
    tmp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<AtomicFile> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let io = |e| Error::Io {
            path: path.display().to_string(),
            source: e,
        };
        let mut b = tempfile::Builder::new();
        b.prefix(".duffsweep-").suffix(".part");
        // An ordinary file once renamed (rw-r--r-- before the umask), not tempfile's 0600.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            b.permissions(std::fs::Permissions::from_mode(0o644));
        }
        let tmp = b.tempfile_in(&dir).map_err(io)?;
        Ok(AtomicFile {
            tmp,
            path: path.to_path_buf(),
        })
    }

    pub fn writer(&mut self) -> &mut std::fs::File {
        self.tmp.as_file_mut()
    }

    pub fn commit(mut self) -> Result<()> {
        let io = |e| Error::Io {
            path: self.path.display().to_string(),
            source: e,
        };
        self.tmp.as_file_mut().flush().map_err(io)?;
        let path = self.path.clone();
        self.tmp.persist(&path).map_err(|e| Error::Io {
            path: path.display().to_string(),
            source: e.error,
        })?;
        Ok(())
    }
}
