//! Safe file creation in output folders: every file grouser writes is created under a
//! temporary name unique to the process (`.NAME.PID-N.tmp`, beside its final name), with
//! `O_CREAT | O_EXCL | O_NOFOLLOW` so that a planted file or symbolic link is never
//! written through, buffered (`BUF` bytes: polars' Parquet writer emits many tiny writes),
//! hashed (SHA-256) as it is written, fsynced and renamed into place.
//! Live temporary files are registered so that an interrupted process (SIGINT/SIGTERM)
//! removes them before it exits. Every I/O error names the operation and the path.

use sha2::{Digest, Sha256};
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

/// An I/O error that names the operation and the path: `cannot OP PATH: ERROR`.
pub fn io_at(op: &str, path: &Path, e: impl std::fmt::Display) -> io::Error {
    io::Error::other(format!("cannot {op} {}: {e}", path.display()))
}

/// Like `io_at`, keeping the error's kind.
pub fn io_kind_at(op: &str, path: &Path, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("cannot {op} {}: {e}", path.display()))
}

/// Temporary files that exist now (created, not yet renamed or removed).
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// Set once the process is exiting on a signal: no new temporary file may be created.
static EXITING: AtomicBool = AtomicBool::new(false);
static COUNTER: AtomicU64 = AtomicU64::new(0);

fn live() -> MutexGuard<'static, Vec<PathBuf>> {
    LIVE.lock().unwrap_or_else(|p| p.into_inner())
}

/// Remove every live temporary file and keep any new one from being created; the
/// returned guard must be held until the process exits (a signal handler's last act).
pub fn remove_live_temp_files() -> (usize, MutexGuard<'static, Vec<PathBuf>>) {
    EXITING.store(true, Ordering::SeqCst);
    let mut g = live();
    let mut n = 0;
    for p in g.drain(..) {
        if fs::remove_file(&p).is_ok() {
            n += 1;
        }
    }
    (n, g)
}

/// Whether `name` is a temporary name this module makes (`.NAME.PID-N.tmp`).
pub fn is_temp_name(name: &str) -> bool {
    let Some(rest) = name.strip_prefix('.').and_then(|r| r.strip_suffix(".tmp")) else {
        return false;
    };
    let Some((_, tag)) = rest.rsplit_once('.') else {
        return false;
    };
    let Some((pid, n)) = tag.split_once('-') else {
        return false;
    };
    !pid.is_empty()
        && !n.is_empty()
        && pid.bytes().all(|b| b.is_ascii_digit())
        && n.bytes().all(|b| b.is_ascii_digit())
}

/// Remove temporary files an earlier, killed process left in `dir` (call only while
/// holding the folder's lock: no other process writes there). Returns how many.
pub fn remove_stale_temp_files(dir: &Path) -> io::Result<usize> {
    let rd = match fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(io_kind_at("list", dir, e)),
    };
    let mine: Vec<PathBuf> = live().clone();
    let mut n = 0;
    for e in rd {
        let e = e.map_err(|e| io_kind_at("list", dir, e))?;
        let name = e.file_name().to_string_lossy().to_string();
        let p = e.path();
        if is_temp_name(&name) && !mine.contains(&p) {
            let ft = e.file_type().map_err(|e| io_kind_at("inspect", &p, e))?;
            if ft.is_file() || ft.is_symlink() {
                fs::remove_file(&p).map_err(|e| io_kind_at("remove", &p, e))?;
                n += 1;
            }
        }
    }
    Ok(n)
}

/// Create a new file: fails if anything (a file, a symbolic link) exists at `path`.
pub fn create_new(path: &Path) -> io::Result<File> {
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o644)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
}

/// Open `path` for appending, creating it if needed, never through a symbolic link.
pub fn append_nofollow(path: &Path) -> io::Result<File> {
    OpenOptions::new()
        .append(true)
        .create(true)
        .mode(0o644)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
        .map_err(|e| io_kind_at("open for appending", path, e))
}

/// The size and SHA-256 of a file's bytes as written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    pub bytes: u64,
    pub sha256: String,
}

/// Hex of a SHA-256 digest.
pub fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of a byte slice, in hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// The write buffer of a `TempFile`. polars' Parquet writer emits page headers a byte or
/// a few at a time (745k write syscalls for a 500k-row run without a buffer).
pub const BUF: usize = 256 * 1024;

/// Every `WRITEBACK_STEP` bytes that reach a file, the kernel is asked to start writing
/// them to disk (`sync_file_range` with `SYNC_FILE_RANGE_WRITE`, Linux: it queues the
/// pages and returns without waiting), so that a large file's fsync at commit waits for
/// the last few megabytes only instead of the whole file: the disk works while the run
/// computes. Advisory: the fsync still writes and waits for everything, and reports
/// any error. Smaller files (checkpoints) never reach it.
const WRITEBACK_STEP: u64 = 8 << 20;

/// A file being written under a temporary name beside `target`, through a `BUF`-byte
/// buffer. `finish` flushes and fsyncs it, `persist` renames it into place; dropped
/// before that, it is removed (its buffer discarded, never written).
pub struct TempFile {
    tmp: PathBuf,
    target: PathBuf,
    file: Option<BufWriter<File>>,
    /// `None` for a file nothing verifies by its hash (`create_unhashed`).
    hasher: Option<Sha256>,
    bytes: u64,
    /// The bytes already handed to the kernel's writeback (`WRITEBACK_STEP`).
    queued: u64,
    /// The first I/O error a write met (reported instead of a writer's own wording).
    io_error: Option<String>,
    persisted: bool,
}

impl TempFile {
    /// Create the temporary file for `target` (in `target`'s folder).
    pub fn create(target: &Path) -> io::Result<TempFile> {
        Self::create_with(target, true)
    }

    /// `create`, without hashing the bytes (`finish` then reports an empty hash): for
    /// the final result files, which no commit record names.
    pub fn create_unhashed(target: &Path) -> io::Result<TempFile> {
        Self::create_with(target, false)
    }

    fn create_with(target: &Path, hashing: bool) -> io::Result<TempFile> {
        let dir = target.parent().unwrap_or(Path::new("."));
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .ok_or_else(|| io_at("create", target, "not a file name"))?;
        let mut g = live();
        if EXITING.load(Ordering::SeqCst) {
            return Err(io_at("create", target, "the process is being interrupted"));
        }
        loop {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let tmp = dir.join(format!(".{name}.{}-{n}.tmp", std::process::id()));
            match create_new(&tmp) {
                Ok(f) => {
                    g.push(tmp.clone());
                    return Ok(TempFile {
                        tmp,
                        target: target.to_path_buf(),
                        file: Some(BufWriter::with_capacity(BUF, f)),
                        hasher: hashing.then(Sha256::new),
                        bytes: 0,
                        queued: 0,
                        io_error: None,
                        persisted: false,
                    });
                }
                // A leftover of an earlier process with the same pid: take the next name.
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(io_kind_at("create", &tmp, e)),
            }
        }
    }

    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Turn a writer's error (e.g. polars') into one naming the file, preferring the
    /// operating system's own error if a write met one (a full disk, a size limit).
    pub fn write_error(&self, e: impl std::fmt::Display) -> io::Error {
        match &self.io_error {
            Some(os) => io_at("write", &self.target, os),
            None => io_at("write", &self.target, e),
        }
    }

    /// Start the disk writes of the bytes in the file (not those still in the buffer)
    /// once `WRITEBACK_STEP` of them are not yet queued.
    fn queue_writeback(&mut self) {
        let f = self.file.as_ref().expect("temp file open until persisted");
        let in_file = self.bytes - f.buffer().len() as u64;
        if in_file - self.queued < WRITEBACK_STEP {
            return;
        }
        #[cfg(target_os = "linux")]
        {
            use std::os::fd::AsRawFd;
            let (start, len) = (
                self.queued as libc::off64_t,
                (in_file - self.queued) as libc::off64_t,
            );
            // SAFETY: a plain system call on the open descriptor of `f`; no memory is
            // passed. Its result is ignored: the commit's fsync reports any error.
            unsafe {
                libc::sync_file_range(
                    f.get_ref().as_raw_fd(),
                    start,
                    len,
                    libc::SYNC_FILE_RANGE_WRITE,
                );
            }
        }
        self.queued = in_file;
    }

    /// Flush the buffer and fsync; the size and SHA-256 of the bytes written.
    pub fn finish(&mut self) -> io::Result<Written> {
        let w = self.written()?;
        self.sync()?;
        Ok(w)
    }

    /// Flush the buffer (no fsync); the size and SHA-256 of the bytes written.
    pub fn written(&mut self) -> io::Result<Written> {
        let f = self.file.as_mut().expect("temp file open until persisted");
        f.flush()
            .map_err(|e| io_kind_at("write", &self.target, e))?;
        Ok(Written {
            bytes: self.bytes,
            sha256: self
                .hasher
                .as_ref()
                .map(|h| hex(&h.clone().finalize()))
                .unwrap_or_default(),
        })
    }

    /// Fsync the bytes written so far (after `written`, which flushes them).
    pub fn sync(&mut self) -> io::Result<()> {
        let f = self.file.as_mut().expect("temp file open until persisted");
        f.get_ref()
            .sync_all()
            .map_err(|e| io_kind_at("fsync", &self.target, e))
    }

    /// Rename into place (the commit point) and fsync the folder. Call `finish` first (a
    /// buffer left unflushed is flushed here, without an fsync).
    pub fn persist(self) -> io::Result<()> {
        let dir = self.target.parent().map(Path::to_path_buf);
        self.persist_unsynced()?;
        if let Some(dir) = dir {
            sync_dir(&dir);
        }
        Ok(())
    }

    /// Rename into place without fsyncing the folder: for a commit that renames several
    /// files into one folder and then fsyncs it once (`sync_dir`).
    pub fn persist_unsynced(mut self) -> io::Result<()> {
        if let Some(w) = self.file.take() {
            w.into_inner()
                .map_err(|e| io_kind_at("write", &self.target, e.into_error()))?;
        }
        fs::rename(&self.tmp, &self.target).map_err(|e| {
            io_kind_at(
                &format!("rename {} to", self.tmp.display()),
                &self.target,
                e,
            )
        })?;
        self.persisted = true;
        live().retain(|p| p != &self.tmp);
        Ok(())
    }

    /// `finish` then `persist`.
    pub fn commit(mut self) -> io::Result<Written> {
        let w = self.finish()?;
        self.persist()?;
        Ok(w)
    }
}

impl Write for TempFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let f = self.file.as_mut().expect("temp file open until persisted");
        match f.write(buf) {
            Ok(n) => {
                if let Some(h) = &mut self.hasher {
                    h.update(&buf[..n]);
                }
                self.bytes += n as u64;
                self.queue_writeback();
                Ok(n)
            }
            Err(e) => {
                if self.io_error.is_none() {
                    self.io_error = Some(e.to_string());
                }
                Err(e)
            }
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        let r = self
            .file
            .as_mut()
            .expect("temp file open until persisted")
            .flush();
        if let Err(e) = &r
            && self.io_error.is_none()
        {
            self.io_error = Some(e.to_string());
        }
        r
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if !self.persisted {
            // Discard the buffer: the file is removed, writing it out would be wasted.
            if let Some(w) = self.file.take() {
                drop(w.into_parts());
            }
            let _ = fs::remove_file(&self.tmp);
            live().retain(|p| p != &self.tmp);
        }
    }
}

/// Fsync a folder (its entries: the renames into it), best effort: a folder that cannot
/// be opened for it (some file systems) is left to the kernel.
pub fn sync_dir(dir: &Path) {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Write `bytes` to `target` atomically (temporary file, fsync, rename).
pub fn write_bytes_atomic(target: &Path, bytes: &[u8]) -> io::Result<Written> {
    let mut t = TempFile::create(target)?;
    t.write_all(bytes)
        .map_err(|e| io_kind_at("write", target, e))?;
    t.commit()
}

/// Whether `path` is a regular file reached without following a symbolic link.
pub fn is_plain_file(path: &Path) -> bool {
    fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_file())
}

/// Remove `path` if it is a regular file (never through, or instead of, a link).
/// Returns whether it was removed.
pub fn remove_plain_file(path: &Path) -> io::Result<bool> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_file() => {
            fs::remove_file(path).map_err(|e| io_kind_at("remove", path, e))?;
            Ok(true)
        }
        Ok(_) => Ok(false),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(io_kind_at("inspect", path, e)),
    }
}

/// Create `dir` (and its parents) as a folder; an existing non-folder there (a file, a
/// link to a file) is an error that says so.
pub fn create_dir_all(dir: &Path) -> io::Result<()> {
    match fs::metadata(dir) {
        Ok(m) if m.is_dir() => return Ok(()),
        Ok(_) => {
            return Err(io::Error::new(
                io::ErrorKind::AlreadyExists,
                format!(
                    "cannot use {} as an output folder: it is a file, not a folder; choose another --out",
                    dir.display()
                ),
            ));
        }
        Err(_) => {}
    }
    fs::create_dir_all(dir).map_err(|e| io_kind_at("create the folder", dir, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "grouser-files-{tag}-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn temp_names_are_unique_per_process_and_recognised() {
        let d = scratch("names");
        let a = TempFile::create(&d.join("x.parquet")).unwrap();
        let b = TempFile::create(&d.join("x.parquet")).unwrap();
        assert_ne!(a.tmp, b.tmp);
        let pid = std::process::id().to_string();
        for t in [&a.tmp, &b.tmp] {
            let n = t.file_name().unwrap().to_string_lossy().to_string();
            assert!(n.contains(&pid) && is_temp_name(&n), "{n}");
        }
        assert!(!is_temp_name("x.parquet.tmp") && !is_temp_name("manifest.tmp"));
        drop((a, b));
        assert_eq!(
            fs::read_dir(&d).unwrap().count(),
            0,
            "dropped temps are removed"
        );
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_planted_link_is_never_written_through() {
        let d = scratch("link");
        let victim = d.join("victim.txt");
        fs::write(&victim, "keep").unwrap();
        let link = d.join("run.log");
        std::os::unix::fs::symlink(&victim, &link).unwrap();
        let e = append_nofollow(&link).unwrap_err();
        assert!(e.to_string().contains("run.log"), "{e}");
        assert!(create_new(&link).is_err());
        // An atomic write replaces the link itself, never its target.
        write_bytes_atomic(&link, b"new").unwrap();
        assert_eq!(fs::read_to_string(&victim).unwrap(), "keep");
        assert_eq!(fs::read_to_string(&link).unwrap(), "new");
        assert!(is_plain_file(&link));
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn buffered_small_writes_hash_and_land_in_full() {
        let d = scratch("buffered");
        let p = d.join("b.bin");
        // One-byte writes (as polars' page headers come) past several buffer lengths.
        let bytes: Vec<u8> = (0..3 * BUF + 17).map(|i| (i % 251) as u8).collect();
        let mut t = TempFile::create(&p).unwrap();
        for b in &bytes {
            t.write_all(std::slice::from_ref(b)).unwrap();
        }
        let w = t.commit().unwrap();
        assert_eq!(fs::read(&p).unwrap(), bytes);
        assert_eq!(
            (w.bytes, w.sha256),
            (bytes.len() as u64, sha256_hex(&bytes))
        );
        // Dropped unfinished, a buffered file leaves nothing behind.
        let mut t = TempFile::create(&d.join("c.bin")).unwrap();
        t.write_all(b"never written").unwrap();
        drop(t);
        assert_eq!(fs::read_dir(&d).unwrap().count(), 1);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn written_hash_is_the_hash_of_the_file() {
        let d = scratch("hash");
        let p = d.join("a.bin");
        let w = write_bytes_atomic(&p, b"hello").unwrap();
        assert_eq!(w.bytes, 5);
        assert_eq!(w.sha256, sha256_hex(&fs::read(&p).unwrap()));
        fs::remove_dir_all(&d).unwrap();
    }
}
