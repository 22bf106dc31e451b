//! Temporary files beside their destination, and removing those of writers that died:
//! the one naming scheme and liveness rule of every file that is written through a
//! temporary and a rename (the database's `database.bin`, `database.json` and
//! `shard.json`, the dataset's `manifest.json` and `shard.json`, the trainer's
//! `run.json` and ONNX exports).
//!
//! A temporary of `dir/NAME` is `dir/.NAME.<pid>.<n>.tmp`: the writer's process id and a
//! per-process counter, created exclusively (`O_EXCL`, another name is tried when it is
//! taken, e.g. by a writer with the same pid in another container on a shared volume).
//! The writer holds an exclusive advisory lock (`flock`) on it from its creation until
//! its rename ([`TempFile::persist`]); the kernel drops the lock when the process dies,
//! however it dies (`SIGKILL`, OOM kill, a lost container).
//!
//! **Stale** means: a file of exactly this scheme (for the names the caller gives) that
//! nobody holds locked. The lock, not the pid, is the test of life, because the pid
//! alone is wrong both ways in containers: a restarted container's server is pid 1
//! again (the dead writer's pid is "alive", and is us), and two pods building into one
//! volume each see the other's pids as absent. The pid stays in the name for people and
//! the log, and to keep concurrent writers' names apart. On a file system without locks
//! (the writer's lock fails and so does the check), a temporary counts as stale only when
//! untouched for [`STALE_AGE_WITHOUT_LOCKS`] (a live writer appends every few seconds
//! and renames within seconds of its last write). Locks on NFS need lock support (NFSv4,
//! or NFSv3 with `lockd`); an NFS mount with `nolock` or `local_lock=` keeps locks on
//! one client, so on such a mount only one machine may write into a folder at a time.
//!
//! [`remove_stale`] removes the stale temporaries of some names in a folder (every
//! [`TempFile::create`] does it for its own name first), logging each (`info!`, path and
//! size). Imports nothing of the crate.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// On a file system without locks, a temporary untouched this long is stale.
pub const STALE_AGE_WITHOUT_LOCKS: Duration = Duration::from_secs(3600);

/// Names tried before [`TempFile::create`] gives up (each taken by a live file).
const MAX_TRIES: usize = 64;

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary file that becomes `dir/name` on [`persist`](Self::persist); dropped
/// before that, it is removed.
#[derive(Debug)]
pub struct TempFile {
    file: Option<File>,
    path: PathBuf,
    dest: PathBuf,
}

impl TempFile {
    /// Creates a temporary for `dir/name` (see the module docs for its name and lock),
    /// after removing the stale temporaries of `name` in `dir`. `dir` must exist.
    pub fn create(dir: &Path, name: &str) -> io::Result<TempFile> {
        remove_stale(dir, &[name]);
        for _ in 0..MAX_TRIES {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let path = dir.join(format!(".{name}.{}.{n}.tmp", std::process::id()));
            let file = match OpenOptions::new()
                .read(true)
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
                r => r?,
            };
            // Without lock support the file stays unlocked (see the module docs). With
            // it, a cleaner that saw the file before the lock may have removed it: then
            // it is no longer at `path`, and another name is tried.
            if file.lock().is_ok() && !is_at(&file, &path) {
                continue;
            }
            return Ok(TempFile {
                file: Some(file),
                path,
                dest: dir.join(name),
            });
        }
        Err(io::Error::other(format!(
            "no free temporary name for {} after {MAX_TRIES} tries",
            dir.join(name).display()
        )))
    }

    /// The temporary's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The open temporary.
    pub fn as_file(&self) -> &File {
        self.file.as_ref().expect("open until persisted")
    }

    /// Syncs the file, renames it to its destination (still locked, so no cleaner can
    /// take it for stale), then syncs the folder where it can (some file systems cannot
    /// sync a folder, which only weakens durability after a crash).
    /// On an error the temporary is removed.
    pub fn persist(mut self) -> io::Result<()> {
        self.as_file().sync_all()?;
        std::fs::rename(&self.path, &self.dest)?;
        // Renamed: closing it releases the lock, and nothing is left to remove.
        self.file = None;
        if let Some(dir) = self.dest.parent()
            && let Ok(d) = File::open(dir)
        {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl Write for TempFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.as_mut().expect("open until persisted").write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.as_mut().expect("open until persisted").flush()
    }
}

impl Seek for TempFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.file.as_mut().expect("open until persisted").seek(pos)
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Writes `dir/name` through a synced [`TempFile`] and a rename.
pub fn write_atomically(dir: &Path, name: &str, bytes: &[u8]) -> io::Result<()> {
    let mut tmp = TempFile::create(dir, name)?;
    tmp.write_all(bytes)?;
    tmp.persist()
}

/// Whether `file_name` is a temporary of one of `names` (`.NAME.<pid>.<n>.tmp`).
fn is_temp_name(file_name: &str, names: &[&str]) -> bool {
    let Some(rest) = file_name
        .strip_prefix('.')
        .and_then(|r| r.strip_suffix(".tmp"))
    else {
        return false;
    };
    names.iter().any(|name| {
        rest.strip_prefix(name)
            .and_then(|r| r.strip_prefix('.'))
            .and_then(|r| r.split_once('.'))
            .is_some_and(|(pid, n)| pid.parse::<u32>().is_ok() && n.parse::<u64>().is_ok())
    })
}

/// Whether `path` still names the open `file` (not removed or replaced meanwhile).
fn is_at(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = file;
        path.exists()
    }
}

/// Removes the stale temporaries (module docs) of `names` in `dir`, logging each, and
/// returns how many it removed. Nothing else is touched; a folder that cannot be listed
/// removes nothing (a missing one is the common case), and a file that cannot be
/// removed is logged and left.
pub fn remove_stale(dir: &Path, names: &[&str]) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let path = entry.path();
        if !entry
            .file_name()
            .to_str()
            .is_some_and(|n| is_temp_name(n, names))
        {
            continue;
        }
        // Read and write: NFS grants an exclusive lock only on a file open for writing.
        let Ok(file) = OpenOptions::new().read(true).write(true).open(&path) else {
            continue;
        };
        let meta = file.metadata().ok();
        let bytes = meta.as_ref().map_or(0, |m| m.len());
        let stale = match file.try_lock() {
            // Nobody holds it: its writer is gone. It must still be the file at `path`
            // (another cleaner may have removed it and a writer made a new one there).
            Ok(()) => is_at(&file, &path),
            Err(TryLockError::WouldBlock) => false,
            Err(TryLockError::Error(_)) => meta
                .and_then(|m| m.modified().ok())
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age > STALE_AGE_WITHOUT_LOCKS),
        };
        if !stale {
            continue;
        }
        // Removed while still locked, so that no other cleaner judges it meanwhile.
        match std::fs::remove_file(&path) {
            Ok(()) => {
                tracing::info!(path = %path.display(), bytes, "removed a stale temporary file (its writer is gone)");
                removed += 1;
            }
            Err(e) => {
                tracing::warn!(path = %path.display(), error = %e, "cannot remove a stale temporary file");
            }
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAME: &str = "data.bin";

    fn write(p: &Path) {
        std::fs::write(p, b"partial").unwrap();
    }

    #[test]
    fn names_of_the_scheme_only() {
        let names = [NAME, "run.json"];
        assert!(is_temp_name(".data.bin.12.0.tmp", &names));
        assert!(is_temp_name(
            ".run.json.4294967295.18446744073709551615.tmp",
            &names
        ));
        for other in [
            "data.bin",
            ".data.bin.tmp",
            ".data.bin.12.tmp",
            ".data.bin.12.x.tmp",
            ".data.bin.-1.0.tmp",
            ".data.bin.12.0.tmp.old",
            "data.bin.12.0.tmp",
            ".other.bin.12.0.tmp",
            ".data.bin.12.0.1.tmp",
        ] {
            assert!(!is_temp_name(other, &names), "{other}");
        }
    }

    #[test]
    fn a_dead_writers_temporary_goes_a_live_ones_stays_other_files_too() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // Nobody holds these: a dead pid, and our own pid (a restarted container's
        // server has its predecessor's pid).
        let dead = d.join(format!(".{NAME}.4294967000.0.tmp"));
        let reused = d.join(format!(".{NAME}.{}.999999.tmp", std::process::id()));
        write(&dead);
        write(&reused);
        // A live writer, whatever pid its name says (another pid namespace).
        let live = TempFile::create(d, NAME).unwrap();
        let held = d.join(format!(".{NAME}.4294967001.0.tmp"));
        write(&held);
        let holder = File::open(&held).unwrap();
        holder.lock().unwrap();
        let other: Vec<PathBuf> = [
            NAME,
            ".data.bin.tmp",
            ".data.bin.4294967000.tmp",
            ".other.4294967000.0.tmp",
            "data.bin.4294967000.0.tmp",
        ]
        .iter()
        .map(|n| d.join(n))
        .collect();
        other.iter().for_each(|p| write(p));

        // `live` cleaned `dead` and `reused` when it was created.
        assert!(!dead.exists() && !reused.exists());
        write(&dead);
        assert_eq!(remove_stale(d, &[NAME]), 1);
        assert!(!dead.exists());
        assert!(live.path().exists() && held.exists());
        assert!(other.iter().all(|p| p.exists()));
        // Other names' temporaries are not this call's.
        write(&dead);
        assert_eq!(remove_stale(d, &["notes"]), 0);
        assert!(dead.exists());

        // Once its writer lets go, a temporary is stale.
        drop(holder);
        assert_eq!(remove_stale(d, &[NAME]), 2);
        assert!(!held.exists() && live.path().exists());
        assert_eq!(remove_stale(&d.join("missing"), &[NAME]), 0);
    }

    #[test]
    fn persist_renames_and_drop_removes() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        write_atomically(d, NAME, b"one").unwrap();
        let mut t = TempFile::create(d, NAME).unwrap();
        t.write_all(b"two").unwrap();
        let p = t.path().to_path_buf();
        assert_eq!(std::fs::read(d.join(NAME)).unwrap(), b"one");
        t.persist().unwrap();
        assert!(!p.exists());
        assert_eq!(std::fs::read(d.join(NAME)).unwrap(), b"two");
        let t = TempFile::create(d, NAME).unwrap();
        let p = t.path().to_path_buf();
        assert!(p.exists());
        drop(t);
        assert!(!p.exists());
        assert_eq!(std::fs::read_dir(d).unwrap().count(), 1, "only {NAME}");
        // A rename that fails (the destination is a folder) leaves no temporary.
        let busy = d.join("busy");
        std::fs::create_dir_all(busy.join("inside")).unwrap();
        let t = TempFile::create(d, "busy").unwrap();
        let p = t.path().to_path_buf();
        assert!(t.persist().is_err());
        assert!(!p.exists() && busy.is_dir());
        // A missing folder is an error.
        assert!(TempFile::create(&d.join("missing"), NAME).is_err());
    }

    #[test]
    fn a_taken_name_is_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let first = TempFile::create(d, NAME).unwrap();
        let n: u64 = first
            .path()
            .to_str()
            .unwrap()
            .rsplit('.')
            .nth(1)
            .unwrap()
            .parse()
            .unwrap();
        // The next name, taken by a live writer (same pid, another container).
        let next = d.join(format!(".{NAME}.{}.{}.tmp", std::process::id(), n + 1));
        write(&next);
        let holder = File::open(&next).unwrap();
        holder.lock().unwrap();
        let second = TempFile::create(d, NAME).unwrap();
        assert_ne!(second.path(), next);
        assert_ne!(second.path(), first.path());
        assert_eq!(std::fs::read(&next).unwrap(), b"partial");
    }
}
