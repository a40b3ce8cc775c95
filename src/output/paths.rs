//! Output paths checked before any work starts: the folder exists and takes files, the path is
//! not a folder, a device or another non-regular file, and it is not the same file as an input
//! or as another output of the run; inputs are regular files. A bad path is bad input (exit 2)
//! naming its flag.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The file a path names, for comparing: (device, inode) when it exists, else its folder's
/// canonical path joined with its name.
#[derive(PartialEq, Eq, Debug)]
enum Identity {
    Inode(u64, u64),
    Path(PathBuf),
}

fn identity(p: &Path) -> Option<Identity> {
    #[cfg(unix)]
    if let Ok(m) = std::fs::metadata(p) {
        use std::os::unix::fs::MetadataExt;
        return Some(Identity::Inode(m.dev(), m.ino()));
    }
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = p.file_name()?;
    Some(Identity::Path(std::fs::canonicalize(dir).ok()?.join(name)))
}

/// Checks every output `(flag, path)` of a run against the file system, the inputs
/// `(flag, path)` and each other.
pub fn check_outputs(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<()> {
    // An input that is a device or a pipe (/dev/zero, /dev/full) would be read forever.
    for &(flag, path) in inputs {
        if let Ok(m) = std::fs::metadata(path) {
            if !m.is_file() {
                return Err(Error::invalid(
                    flag,
                    path.display(),
                    if m.is_dir() {
                        "is a folder; give a file"
                    } else {
                        "is not a regular file (a device, pipe or socket); give a file"
                    },
                ));
            }
        }
    }
    for (k, &(flag, path)) in outputs.iter().enumerate() {
        let shown = path.display().to_string();
        let bad = |why: String| Err(Error::invalid(flag, &shown, why));
        if path.as_os_str().is_empty() {
            return bad("an output path must not be empty".into());
        }
        let real = std::fs::canonicalize(path).ok();
        if let Some(r) = &real {
            if r.starts_with("/dev")
                || r.starts_with("/proc")
                || path.starts_with("/dev")
                || path.starts_with("/proc")
            {
                return bad(
                    "is a device or process file; leave -o out to write the CSV to stdout".into(),
                );
            }
        } else if path.starts_with("/dev") || path.starts_with("/proc") {
            return bad("is in /dev or /proc, not a folder for files".into());
        }
        if let Ok(m) = std::fs::metadata(path) {
            if m.is_dir() {
                return bad("is a folder; give a file name".into());
            }
            if !m.is_file() {
                return bad(
                    "is not a regular file (a device, pipe or socket); give a file name".into(),
                );
            }
        }
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        match std::fs::metadata(&dir) {
            Ok(m) if m.is_dir() => {}
            Ok(_) => return bad(format!("{} is not a folder", dir.display())),
            Err(_) => return bad(format!("the folder {} does not exist", dir.display())),
        }
        if let Err(e) = tempfile::Builder::new()
            .prefix(".duffsweep-check-")
            .tempfile_in(&dir)
        {
            return bad(format!(
                "the folder {} does not take new files ({})",
                dir.display(),
                e.kind()
            ));
        }
        let id = identity(path);
        for &(iflag, ipath) in inputs {
            if id.is_some() && identity(ipath) == id {
                return bad(format!(
                    "is the input given to {iflag}; the output would overwrite it"
                ));
            }
        }
        for &(oflag, opath) in &outputs[..k] {
            if id.is_some() && identity(opath) == id {
                return bad(format!(
                    "is also the output of {oflag}; give each output its own file"
                ));
            }
        }
    }
    Ok(())
}

/// A folder that a run writes files into (`reproduce --out`): it may not exist yet (its parent
/// must), and it must not be a file.
pub fn check_out_folder(flag: &str, dir: &Path) -> Result<()> {
    let shown = dir.display().to_string();
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(Error::invalid(flag, shown, "is a file, not a folder")),
        Err(_) => {
            let parent = match dir.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            if parent.is_dir() {
                Ok(())
            } else {
                Err(Error::invalid(
                    flag,
                    shown,
                    format!("its parent folder {} does not exist", parent.display()),
                ))
            }
        }
    }
}
