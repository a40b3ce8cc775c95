//! Output, the ground floor: atomic files (temporary file in the destination folder, renamed on
//! success, so a failed run leaves nothing), CSV tables, JSON files and PNG/SVG figures. It knows
//! no engine type: the app lays out the rows (`app::rows`) and the sidecar (`app::sweep`).

pub mod csv_out;
pub mod density;
pub mod meta;
pub mod paths;
pub mod plot;
pub mod sci;
pub mod table;
pub mod tabular;

use crate::error::{Error, Result};
use std::cell::RefCell;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file that appears at its path only when `commit` is called (and, inside
/// [`all_or_nothing`], only when the whole group succeeds); dropped uncommitted, it vanishes.
///
/// On Linux the data goes to an unnamed file in the destination folder (`O_TMPFILE`), which no
/// interruption can leave behind, not even SIGKILL; it is linked into place on success. Where
/// the file system has no `O_TMPFILE`, a named `.duffsweep-PID-*.part` file is used, and stale
/// ones of processes that no longer exist are removed when the next one is made in that folder.
/// Before the file takes its name its data is flushed to the disk (fsync), and after, the folder.
pub struct AtomicFile {
    inner: Inner,
    path: PathBuf,
}

enum Inner {
    #[cfg(target_os = "linux")]
    Unnamed(std::fs::File),
    Named(tempfile::NamedTempFile),
}

thread_local! {
    /// The files of the current [`all_or_nothing`] group, committed but not yet in place.
    static PENDING: RefCell<Option<Vec<AtomicFile>>> = const { RefCell::new(None) };
}

fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<AtomicFile> {
        // Through a symbolic link to the file it names: the link stays a link.
        let resolved;
        let path = match std::fs::symlink_metadata(path) {
            Ok(m) if m.file_type().is_symlink() => {
                resolved = match std::fs::canonicalize(path) {
                    Ok(r) => r,
                    // A link to a file not made yet: its target, relative to the link's folder.
                    Err(_) => match std::fs::read_link(path) {
                        Ok(t) if t.is_absolute() => t,
                        Ok(t) => folder_of(path).join(t),
                        Err(_) => path.to_path_buf(),
                    },
                };
                resolved.as_path()
            }
            _ => path,
        };
        let dir = folder_of(path);
        let io = |e| Error::Io {
            path: path.display().to_string(),
            source: e,
        };
        #[cfg(target_os = "linux")]
        {
            use std::os::unix::fs::OpenOptionsExt;
            // An ordinary file once linked (rw-r--r-- before the umask).
            match std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .mode(0o644)
                .custom_flags(libc::O_TMPFILE)
                .open(&dir)
            {
                Ok(f) => {
                    return Ok(AtomicFile {
                        inner: Inner::Unnamed(f),
                        path: path.to_path_buf(),
                    })
                }
                // No O_TMPFILE on this file system (or kernel): a named temporary file.
                Err(e)
                    if matches!(
                        e.raw_os_error(),
                        Some(libc::EOPNOTSUPP) | Some(libc::EISDIR) | Some(libc::EINVAL)
                    ) => {}
                Err(e) => return Err(io(e)),
            }
        }
        sweep_stale(&dir);
        let mut b = tempfile::Builder::new();
        let prefix = format!(".duffsweep-{}-", std::process::id());
        b.prefix(&prefix).suffix(".part");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            b.permissions(std::fs::Permissions::from_mode(0o644));
        }
        let tmp = b.tempfile_in(&dir).map_err(io)?;
        Ok(AtomicFile {
            inner: Inner::Named(tmp),
            path: path.to_path_buf(),
        })
    }

    pub fn writer(&mut self) -> &mut std::fs::File {
        match &mut self.inner {
            #[cfg(target_os = "linux")]
            Inner::Unnamed(f) => f,
            Inner::Named(t) => t.as_file_mut(),
        }
    }

    /// Where the file goes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes the data to the disk and moves the file into place, or, inside
    /// [`all_or_nothing`], hands it to the group, which moves every file in place at its end.
    pub fn commit(mut self) -> Result<()> {
        let io = |p: &Path, e| Error::Io {
            path: p.display().to_string(),
            source: e,
        };
        let path = self.path.clone();
        self.writer().flush().map_err(|e| io(&path, e))?;
        self.writer().sync_all().map_err(|e| io(&path, e))?;
        let deferred = PENDING.with(|p| match p.borrow_mut().as_mut() {
            Some(v) => {
                v.push(self);
                None
            }
            None => Some(self),
        });
        match deferred {
            None => Ok(()),
            Some(f) => f.persist(),
        }
    }

    /// Gives the file its name, then flushes the folder.
    fn persist(self) -> Result<()> {
        let path = self.path;
        match self.inner {
            #[cfg(target_os = "linux")]
            Inner::Unnamed(mut f) => {
                if let Err(e) = link_unnamed(&f, &path) {
                    // No /proc to link through: copy the data into a named file, then rename.
                    copy_into_place(&mut f, &path).map_err(|c| Error::Io {
                        path: path.display().to_string(),
                        source: std::io::Error::other(format!("{e}; copying instead: {c}")),
                    })?;
                }
            }
            Inner::Named(t) => {
                t.persist(&path).map_err(|e| Error::Io {
                    path: path.display().to_string(),
                    source: e.error,
                })?;
            }
        }
        // The rename itself reaches the disk with the folder's metadata.
        if let Ok(d) = std::fs::File::open(folder_of(&path)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

/// Links an `O_TMPFILE` file into place at `path`: directly when nothing is there, else under
/// a fresh name in the same folder and renamed over the old file (rename is atomic).
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn link_unnamed(f: &std::fs::File, path: &Path) -> std::io::Result<()> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    use std::os::unix::io::AsRawFd;
    let proc_path =
        CString::new(format!("/proc/self/fd/{}", f.as_raw_fd())).map_err(std::io::Error::other)?;
    let link = |to: &Path| -> std::io::Result<()> {
        let to = CString::new(to.as_os_str().as_bytes()).map_err(std::io::Error::other)?;
        // SAFETY: both arguments are valid NUL-terminated strings that live across the call;
        // linkat only reads them. AT_SYMLINK_FOLLOW resolves /proc/self/fd/N to the open file,
        // the documented way to give an O_TMPFILE file a name.
        let rc = unsafe {
            libc::linkat(
                libc::AT_FDCWD,
                proc_path.as_ptr(),
                libc::AT_FDCWD,
                to.as_ptr(),
                libc::AT_SYMLINK_FOLLOW,
            )
        };
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    };
    match link(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            let dir = folder_of(path);
            for k in 0..100u32 {
                let tmp = dir.join(format!(".duffsweep-{}-{k}.link", std::process::id()));
                match link(&tmp) {
                    Ok(()) => {
                        return std::fs::rename(&tmp, path).inspect_err(|_| {
                            let _ = std::fs::remove_file(&tmp);
                        })
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                    Err(e) => return Err(e),
                }
            }
            Err(std::io::Error::other(
                "no free temporary name in the folder",
            ))
        }
        Err(e) => Err(e),
    }
}

/// Copies an unnamed file's data into a named temporary file beside `path`, flushed to the
/// disk, and renames it into place (for when `link_unnamed` cannot be used).
#[cfg(target_os = "linux")]
fn copy_into_place(f: &mut std::fs::File, path: &Path) -> std::io::Result<()> {
    use std::io::Seek;
    f.seek(std::io::SeekFrom::Start(0))?;
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".duffsweep-{}-", std::process::id()))
        .suffix(".part")
        .tempfile_in(folder_of(path))?;
    std::io::copy(f, tmp.as_file_mut())?;
    tmp.as_file_mut().sync_all()?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp
            .as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644));
    }
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// Removes `.duffsweep-PID-*.part` (and `.link`) files in `dir` whose process is gone.
fn sweep_stale(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(n) = name.to_str() else { continue };
        let Some(rest) = n.strip_prefix(".duffsweep-") else {
            continue;
        };
        if !(n.ends_with(".part") || n.ends_with(".link")) {
            continue;
        }
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Runs `f` with every [`AtomicFile`] it commits held back until it returns: on success all of
/// them are moved into place (in commit order), on failure none is, so the outputs of one run
/// appear together or not at all. If moving one into place fails, those already in place are
/// removed again.
pub fn all_or_nothing<T, E: From<Error>>(
    f: impl FnOnce() -> std::result::Result<T, E>,
) -> std::result::Result<T, E> {
    let outer = PENDING.with(|p| p.borrow_mut().replace(Vec::new()));
    let res = f();
    let files = PENDING.with(|p| {
        let mut b = p.borrow_mut();
        let mine = b.take().unwrap_or_default();
        *b = outer;
        mine
    });
    let v = res?;
    let mut placed: Vec<PathBuf> = Vec::new();
    for file in files {
        let path = file.path.clone();
        if let Err(e) = file.persist() {
            for p in &placed {
                let _ = std::fs::remove_file(p);
            }
            return Err(e.into());
        }
        placed.push(path);
    }
    Ok(v)
}

/// Installs `handler` for SIGINT and SIGTERM (it must be async-signal-safe).
#[cfg(unix)]
#[allow(unsafe_code)]
fn on_interrupt(handler: extern "C" fn(libc::c_int)) {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: installs a 'static handler that only does async-signal-safe work (its
        // callers': _exit, or an atomic store).
        unsafe {
            libc::signal(sig, handler as libc::sighandler_t);
        }
    }
}

/// SIGINT and SIGTERM end the process at once with exit code 128 + the signal (130, 143), even
/// where the parent left them ignored: files in progress are unnamed (`O_TMPFILE`) and vanish
/// with the process, so nothing half-written is left behind.
#[cfg(unix)]
#[allow(unsafe_code)]
pub fn exit_on_interrupt() {
    extern "C" fn on_signal(sig: libc::c_int) {
        // SAFETY: _exit is async-signal-safe; nothing else runs in the handler.
        unsafe { libc::_exit(128 + sig) }
    }
    on_interrupt(on_signal);
}

/// Elsewhere the default handling stays.
#[cfg(not(unix))]
pub fn exit_on_interrupt() {}

/// The signal (SIGINT or SIGTERM) that arrived since [`defer_interrupts`], 0 for none.
static INTERRUPT: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

/// From now on SIGINT and SIGTERM only note their arrival ([`interrupted`]): a checkpointed run
/// saves its progress at the next segment's end, then exits with 128 + the signal.
#[cfg(unix)]
pub fn defer_interrupts() {
    extern "C" fn on_signal(sig: libc::c_int) {
        // An atomic store is async-signal-safe.
        INTERRUPT.store(sig, std::sync::atomic::Ordering::SeqCst);
    }
    on_interrupt(on_signal);
}

/// Elsewhere the default handling stays.
#[cfg(not(unix))]
pub fn defer_interrupts() {}

/// The signal that arrived since [`defer_interrupts`], if any.
pub fn interrupted() -> Option<i32> {
    match INTERRUPT.load(std::sync::atomic::Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}
