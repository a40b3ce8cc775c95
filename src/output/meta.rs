//! JSON files written atomically: the metadata sidecar of a run (which the app assembles: its
//! configuration, device, precision, method, version, build and wall time) and other JSON
//! reports.

use super::AtomicFile;
use crate::error::{Error, Result};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// This build's id: a hash of the sources (`.rs`, `.wgsl`, `Cargo.toml`, `Cargo.lock`) and of
/// the compiler's version (`build.rs`). Sidecars and checkpoints record it; `merge` and `--resume` refuse to mix builds.
pub const BUILD_ID: &str = env!("DUFFSWEEP_BUILD");

/// The sidecar of a CSV: `FILE.csv.json` beside it.
pub fn sidecar_path(csv: &Path) -> PathBuf {
    let mut s = csv.as_os_str().to_owned();
    s.push(".json");
    PathBuf::from(s)
}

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

/// Checks a sweep CSV against its sidecar `CSV.json`, where there is one that records the CSV's
/// print: a mismatch is bad input (the two come from different runs).
pub fn check_sidecar(flag: &str, csv: &Path) -> Result<()> {
    let side = sidecar_path(csv);
    let Ok(text) = std::fs::read_to_string(&side) else {
        return Ok(());
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Ok(());
    };
    let matches = matches_print(csv, &v["csv"]).map_err(|e| Error::Io {
        path: csv.display().to_string(),
        source: e,
    })?;
    if matches == Some(false) {
        return Err(Error::invalid(
            flag,
            csv.display(),
            format!(
                "does not match its sidecar {} (run {}): the two were written by different runs; \
                 rerun the sweep, or remove the stale sidecar",
                side.display(),
                v["run_id"].as_str().unwrap_or("?")
            ),
        ));
    }
    Ok(())
}

/// Whether the file at `path` is the one a sidecar's print (`{"bytes", "xxh64"}`, or an older
/// sidecar's `"fnv1a64"`) describes; None where the print records neither hash.
pub fn matches_print(path: &Path, print: &serde_json::Value) -> std::io::Result<Option<bool>> {
    use super::csv_out::{file_print, Fnv1a, Xxh64};
    let Some(bytes) = print["bytes"].as_u64() else {
        return Ok(None);
    };
    // XXH64 since it replaced FNV-1a; an older sidecar's FNV-1a is still checked.
    let (n, got, want) = if let Some(w) = print["xxh64"].as_str() {
        let (n, h) = file_print(path, Xxh64::default(), Xxh64::update)?;
        (n, h.digest(), w)
    } else if let Some(w) = print["fnv1a64"].as_str() {
        let (n, h) = file_print(path, Fnv1a::default(), Fnv1a::update)?;
        (n, h.0, w)
    } else {
        return Ok(None);
    };
    Ok(Some(n == bytes && format!("{got:016x}") == want))
}

/// The file a sidecar names (`named`, with its print `print`): where it names it or, if the
/// files were moved together, beside `near` under the same name; None where neither is the file
/// the print describes. Also returns the path looked at beside `near`.
pub fn find_described(
    named: &Path,
    near: &Path,
    print: &serde_json::Value,
) -> (Option<PathBuf>, PathBuf) {
    let beside = match (near.parent(), named.file_name()) {
        (Some(d), Some(n)) => d.join(n),
        _ => named.to_path_buf(),
    };
    let found = [named, beside.as_path()]
        .into_iter()
        .find(|f| f.is_file() && matches_print(f, print).ok() != Some(Some(false)))
        .map(Path::to_path_buf);
    (found, beside)
}
