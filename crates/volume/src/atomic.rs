//! Atomic file writes: every output goes to a temporary sibling that is renamed into place when complete.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Write buffer: large enough that a volume streams out in few system calls.
const BUFFER_BYTES: usize = 1 << 20;

/// Distinguishes temporary files of concurrent writes from one process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Runs `body` on a fresh temporary file next to `path`, syncs it, and renames it over `path`; on any
/// failure the temporary file is removed and `path` is untouched.
pub fn write_atomically(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let temp = temp_path(path)?;
    let file = OpenOptions::new().write(true).create_new(true).open(&temp)?;
    let written = (|| {
        let mut out = BufWriter::with_capacity(BUFFER_BYTES, file);
        body(&mut out)?;
        let file = out.into_inner().map_err(io::IntoInnerError::into_error)?;
        // Durable before it is visible: a rename that survives a crash must not point at lost data.
        file.sync_all()?;
        fs::rename(&temp, path)
    })();
    if written.is_err() {
        // Best effort: the write error is the one worth reporting, not a failure to clean up after it.
        let _ = fs::remove_file(&temp);
    }
    written
}

/// Removes the temporary files that writes by other processes left in `dir` (a process killed between
/// creating its temporary file and renaming it leaves one behind, under a name no output has), and
/// returns them. A missing folder holds none.
pub fn remove_stale_temporaries(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let entries = match fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    let mut removed = Vec::new();
    for entry in entries {
        let path = entry?.path();
        let stale = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(temp_writer)
            .is_some_and(|pid| pid != std::process::id());
        if stale && path.is_file() {
            fs::remove_file(&path)?;
            removed.push(path);
        }
    }
    removed.sort();
    Ok(removed)
}

/// The process id in a temporary file's name (`.name.<pid>.<n>.tmp`), `None` for any other name.
fn temp_writer(file_name: &str) -> Option<u32> {
    let inner = file_name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let mut parts = inner.rsplitn(3, '.');
    let (n, pid, name) = (parts.next()?, parts.next()?, parts.next()?);
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (digits(n) && !name.is_empty()).then(|| pid.parse().ok()).flatten()
}

/// `dir/.name.<pid>.<n>.tmp`: same folder (so the rename is atomic), hidden, unique per write.
fn temp_path(path: &Path) -> io::Result<PathBuf> {
    let file_name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path names no file to write"))?;
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let temp_name = format!(".{}.{}.{n}.tmp", file_name.to_string_lossy(), std::process::id());
    Ok(path.with_file_name(temp_name))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = std::env::temp_dir().join(format!("flyover-atomic-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("out.txt");
        write_atomically(&path, |w| w.write_all(b"first")).unwrap();
        let failed = write_atomically(&path, |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("interrupted"))
        });
        assert!(failed.is_err());
        assert_eq!(fs::read(&path).unwrap(), b"first");
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1, "only out.txt remains");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn temporaries_of_other_processes_are_removed_and_nothing_else() {
        let dir = std::env::temp_dir().join(format!("flyover-atomic-stale-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let mine = temp_path(&dir.join("mine.bin")).unwrap();
        let names = [".report.json.4242.0.tmp", ".a.b.tmp", "keep.tmp", ".x.1.y.tmp", "colon.stl"];
        for name in names {
            fs::write(dir.join(name), b"x").unwrap();
        }
        fs::write(&mine, b"in flight").unwrap();
        let removed = remove_stale_temporaries(&dir).unwrap();
        assert_eq!(removed, vec![dir.join(".report.json.4242.0.tmp")]);
        assert!(mine.exists(), "this process's own write is left alone");
        assert_eq!(fs::read_dir(&dir).unwrap().count(), names.len());
        assert_eq!(remove_stale_temporaries(&dir.join("missing")).unwrap(), Vec::<PathBuf>::new());
        fs::remove_dir_all(&dir).unwrap();
    }
}
