//! The exclusive lock on an output folder (`DIR/grouser.lock`): one grouser process writes
//! into a folder at a time. The lock is an `flock(2)` on the lock file, which the kernel
//! releases when its holder dies however it dies, so a lock left by a killed run is stale
//! by construction; the file names the holder (pid, host, command) for the message a
//! second run prints. Where the file system cannot `flock` (some network mounts) the
//! file's content decides: a holder on this host that no longer runs is stale.

use super::files::{io_at, io_kind_at};
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The lock file's name inside the folder it guards.
pub const LOCK_FILE: &str = "grouser.lock";

/// Lock files this process holds (removed by `release_all_on_exit`).
static HELD: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// A held lock; dropping it removes the lock file and releases the lock.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    _file: File,
    /// The holder an earlier lock file named, if that holder had died without removing it.
    pub stale: Option<String>,
}

/// Why a folder could not be locked.
#[derive(Debug)]
pub enum LockError {
    /// Another live process holds it; its description (pid, host, command).
    Held {
        path: PathBuf,
        holder: String,
    },
    Io(io::Error),
}

impl std::fmt::Display for LockError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LockError::Held { path, holder } => write!(
                f,
                "{} is in use by another grouser process ({holder}): wait for it to finish, stop it, or choose another --out; if no such process runs, remove {}",
                path.parent().unwrap_or(Path::new(".")).display(),
                path.display()
            ),
            LockError::Io(e) => write!(f, "{e}"),
        }
    }
}

/// This machine's host name.
pub fn hostname() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

fn field<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.lines().find_map(|l| {
        l.strip_prefix(key)
            .and_then(|r| r.trim_start().strip_prefix('='))
            .map(str::trim)
    })
}

fn describe(text: &str) -> String {
    format!(
        "pid {} on host {}, `{}`",
        field(text, "pid").unwrap_or("?"),
        field(text, "host").unwrap_or("?"),
        field(text, "command").unwrap_or("?")
    )
}

fn pid_alive(pid: i32) -> bool {
    // SAFETY: kill with signal 0 only checks whether the process exists.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Lock `dir` (which must exist) for `command`.
pub fn acquire(dir: &Path, command: &str) -> Result<OutputLock, LockError> {
    let path = dir.join(LOCK_FILE);
    for _ in 0..8 {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o644)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&path)
            .map_err(|e| LockError::Io(io_kind_at("open the lock file", &path, e)))?;
        let mut text = String::new();
        // SAFETY: flock on a file descriptor this function owns.
        let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        let flock_ok = if r == 0 {
            true
        } else {
            let e = io::Error::last_os_error();
            match e.raw_os_error() {
                Some(libc::EWOULDBLOCK) => {
                    let _ = file.read_to_string(&mut text);
                    return Err(LockError::Held {
                        path,
                        holder: describe(&text),
                    });
                }
                Some(libc::ENOLCK) | Some(libc::EOPNOTSUPP) | Some(libc::ENOSYS) => false,
                _ => return Err(LockError::Io(io_kind_at("lock", &path, e))),
            }
        };
        // The file may have been removed (and another created) between open and flock.
        let same = match (file.metadata(), fs::symlink_metadata(&path)) {
            (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
            _ => false,
        };
        if !same {
            continue;
        }
        let _ = file.read_to_string(&mut text);
        let stale = if text.trim().is_empty() {
            None
        } else {
            if !flock_ok {
                let pid: Option<i32> = field(&text, "pid").and_then(|p| p.parse().ok());
                let here = field(&text, "host") == Some(hostname().as_str());
                if !(here && pid.is_some_and(|p| !pid_alive(p))) {
                    return Err(LockError::Held {
                        path,
                        holder: describe(&text),
                    });
                }
            }
            Some(describe(&text))
        };
        let content = format!(
            "# grouser lock: this folder is being written by\npid = {}\nhost = {}\ncommand = {command}\n",
            std::process::id(),
            hostname()
        );
        let write = |file: &mut File| -> io::Result<()> {
            file.set_len(0)?;
            file.rewind()?;
            file.write_all(content.as_bytes())?;
            file.sync_all()
        };
        write(&mut file).map_err(|e| LockError::Io(io_kind_at("write", &path, e)))?;
        HELD.lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(path.clone());
        return Ok(OutputLock {
            path,
            _file: file,
            stale,
        });
    }
    Err(LockError::Io(io_at(
        "lock",
        &path,
        "the lock file keeps being replaced by another process",
    )))
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked, so that no other process can take the old inode.
        let _ = fs::remove_file(&self.path);
        HELD.lock()
            .unwrap_or_else(|p| p.into_inner())
            .retain(|p| p != &self.path);
    }
}

/// Remove the lock files this process holds (its last act before exiting on a signal).
pub fn release_all_on_exit() {
    let held = HELD.lock().unwrap_or_else(|p| p.into_inner());
    for p in held.iter() {
        let _ = fs::remove_file(p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_and_a_dead_holder_is_stale() {
        let d = std::env::temp_dir().join(format!("grouser-lock-{}", std::process::id()));
        fs::create_dir_all(&d).unwrap();
        let a = acquire(&d, "first").unwrap();
        assert!(a.stale.is_none());
        // flock locks belong to the open file description: a second open conflicts even
        // within one process, as a second process would.
        match acquire(&d, "second") {
            Err(LockError::Held { holder, .. }) => {
                assert!(holder.contains(&format!("pid {}", std::process::id())));
                assert!(holder.contains("`first`"), "{holder}");
            }
            other => panic!("expected Held, got {other:?}"),
        }
        drop(a);
        assert!(!d.join(LOCK_FILE).exists(), "released locks are removed");
        // A lock file nobody holds (its process was killed) is stale: taken over.
        fs::write(
            d.join(LOCK_FILE),
            "pid = 999999999\nhost = gone\ncommand = old\n",
        )
        .unwrap();
        let b = acquire(&d, "third").unwrap();
        assert!(b.stale.as_deref().unwrap().contains("pid 999999999"));
        drop(b);
        fs::remove_dir_all(&d).unwrap();
    }
}
