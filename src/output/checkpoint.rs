//! Checkpoint integrity: every committed chunk has a commit record
//! (`chunks/chunk-N.commit`) naming its chunk index, row range, chunk size, the study hash
//! and the size and SHA-256 of each of its files as committed. A chunk is trusted on
//! resume, merge and assembly only if its record matches the plan and the study, its
//! files still hash to the recorded values and its sample ids are exactly its row range.
//! A chunk that fails is named and moved aside into `chunks/damaged/` (never deleted).
//!
//! Commit order (`ParquetChunkStore::commit` writes the files, its `commit` thread does
//! the rest): the chunk and trajectory files are written under temporary names and
//! fsynced, the trajectory file (if any) is renamed into place, the record is written,
//! fsynced and renamed into place, the chunk file is renamed last, and the folder is
//! fsynced once: a chunk file under its final name has its record (after a machine crash
//! before the folder's fsync either rename may be lost; the verification then recomputes
//! the chunk). The hash is of the file's bytes, so the chunk's
//! format can change without touching this module.

use super::files::{Written, io_at, io_kind_at, is_plain_file, sha256_hex};
use polars_core::prelude::*;
use polars_io::prelude::*;
use std::collections::BTreeSet;
use std::fs;
use std::io::{self, Cursor};
use std::ops::Range;
use std::path::{Path, PathBuf};

pub fn chunk_path(dir: &Path, c: u64) -> PathBuf {
    dir.join(format!("chunk-{c:08}.parquet"))
}

pub fn traj_path(dir: &Path, c: u64) -> PathBuf {
    dir.join(format!("traj-{c:08}.parquet"))
}

pub fn record_path(dir: &Path, c: u64) -> PathBuf {
    dir.join(format!("chunk-{c:08}.commit"))
}

/// What a chunk's commit record says.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkRecord {
    pub chunk: u64,
    pub rows: Range<u64>,
    pub chunk_size: u64,
    pub study_hash: String,
    /// (file name in the chunk folder, its size and hash as committed).
    pub files: Vec<(String, Written)>,
}

impl ChunkRecord {
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "# grouser chunk commit record\nchunk = {}\nrows = {}..{}\nchunk_size = {}\nstudy_hash = {}\n",
            self.chunk, self.rows.start, self.rows.end, self.chunk_size, self.study_hash
        );
        for (name, w) in &self.files {
            s.push_str(&format!("file = {name} {} {}\n", w.bytes, w.sha256));
        }
        s
    }

    pub fn parse(text: &str) -> Result<ChunkRecord, String> {
        let get = |k: &str| -> Result<&str, String> {
            text.lines()
                .find_map(|l| {
                    l.strip_prefix(k)
                        .and_then(|r| r.trim_start().strip_prefix('='))
                        .map(str::trim)
                })
                .ok_or_else(|| format!("its commit record has no `{k}`"))
        };
        let num = |k: &str| -> Result<u64, String> {
            get(k)?
                .parse()
                .map_err(|_| format!("its commit record has a bad `{k}`"))
        };
        let rows = get("rows")?
            .split_once("..")
            .and_then(|(a, b)| Some(a.parse().ok()?..b.parse().ok()?))
            .ok_or("its commit record has a bad `rows`")?;
        let mut files = Vec::new();
        for l in text.lines() {
            if let Some(v) = l.strip_prefix("file = ") {
                let parts: Vec<&str> = v.split_whitespace().collect();
                match parts.as_slice() {
                    [name, bytes, sha]
                        if sha.len() == 64 && !name.contains('/') && !name.starts_with('.') =>
                    {
                        files.push((
                            name.to_string(),
                            Written {
                                bytes: bytes
                                    .parse()
                                    .map_err(|_| "its commit record has a bad file size")?,
                                sha256: sha.to_string(),
                            },
                        ))
                    }
                    _ => return Err("its commit record has a bad `file` line".into()),
                }
            }
        }
        Ok(ChunkRecord {
            chunk: num("chunk")?,
            rows,
            chunk_size: num("chunk_size")?,
            study_hash: get("study_hash")?.to_string(),
            files,
        })
    }

    pub fn read(dir: &Path, c: u64) -> Result<ChunkRecord, String> {
        let p = record_path(dir, c);
        if !is_plain_file(&p) {
            return Err("it has no commit record (chunk-N.commit)".into());
        }
        let text = fs::read_to_string(&p).map_err(|e| format!("its commit record: {e}"))?;
        ChunkRecord::parse(&text)
    }
}

/// What a chunk is expected to be.
#[derive(Debug, Clone)]
pub struct Expected<'a> {
    pub rows: Range<u64>,
    pub chunk_size: u64,
    pub study_hash: &'a str,
    /// Whether the chunk must have a trajectory file.
    pub traj: bool,
}

fn short(h: &str) -> &str {
    h.get(..12).unwrap_or(h)
}

/// Check a chunk's record against what it must be (no file is read but the record).
pub fn check_record(dir: &Path, c: u64, want: &Expected<'_>) -> Result<ChunkRecord, String> {
    let r = ChunkRecord::read(dir, c)?;
    if r.study_hash != want.study_hash {
        return Err(format!(
            "it belongs to another study (study hash {}, this study's is {})",
            short(&r.study_hash),
            short(want.study_hash)
        ));
    }
    if r.chunk != c || r.rows != want.rows || r.chunk_size != want.chunk_size {
        return Err(format!(
            "its record says chunk {} with rows {}..{} (chunk size {}), but chunk {c} holds rows {}..{} (chunk size {})",
            r.chunk,
            r.rows.start,
            r.rows.end,
            r.chunk_size,
            want.rows.start,
            want.rows.end,
            want.chunk_size
        ));
    }
    let chunk_name = chunk_path(dir, c)
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let traj_name = traj_path(dir, c)
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    if !r.files.iter().any(|(n, _)| *n == chunk_name)
        || (want.traj && !r.files.iter().any(|(n, _)| *n == traj_name))
    {
        return Err("its commit record does not list the chunk's files".into());
    }
    Ok(r)
}

/// Read one of a chunk's files, checking its size and hash against the record.
fn read_checked(dir: &Path, name: &str, w: &Written) -> Result<Vec<u8>, String> {
    let p = dir.join(name);
    if !is_plain_file(&p) {
        return Err(format!("{name} is missing or not a regular file"));
    }
    let bytes = fs::read(&p).map_err(|e| format!("cannot read {name}: {e}"))?;
    if bytes.len() as u64 != w.bytes {
        return Err(format!(
            "{name} has {} bytes, {} were committed",
            bytes.len(),
            w.bytes
        ));
    }
    let h = sha256_hex(&bytes);
    if h != w.sha256 {
        return Err(format!(
            "the bytes of {name} differ from those committed (SHA-256 {} instead of {})",
            short(&h),
            short(&w.sha256)
        ));
    }
    Ok(bytes)
}

/// The frame of a chunk file, decoded on the calling thread: the assembly reads chunks
/// while it holds its lock, on a worker of the run's pool, and a parallel read (polars'
/// own pool) would let that worker pick up another worker's task, which then waits for
/// the lock this thread holds. Chunks are read in parallel with each other instead.
fn frame(bytes: Vec<u8>, name: &str) -> Result<DataFrame, String> {
    ParquetReader::new(Cursor::new(bytes))
        .read_parallel(ParallelStrategy::None)
        .finish()
        .map_err(|e| format!("{name} is not a readable Parquet file: {e}"))
}

fn sample_ids(df: &DataFrame, name: &str) -> Result<Vec<u64>, String> {
    let s = df
        .column("sample")
        .map_err(|_| format!("{name} has no `sample` column"))?;
    let s = s
        .u64()
        .map_err(|_| format!("{name}: `sample` is not an unsigned integer column"))?;
    s.iter()
        .map(|v| v.ok_or_else(|| format!("{name} has a row without a sample id")))
        .collect()
}

/// A verified chunk: its sample frame, and its trajectory frame if it has one.
pub struct Verified {
    pub samples: DataFrame,
    pub trajectories: Option<DataFrame>,
}

/// Verify chunk `c` completely (record, sizes, hashes, sample ids) and return its frames.
/// `Err` is the reason the chunk cannot be trusted.
pub fn verify(dir: &Path, c: u64, want: &Expected<'_>) -> Result<Verified, String> {
    let r = check_record(dir, c, want)?;
    let mut samples = None;
    let mut trajectories = None;
    let chunk_name = chunk_path(dir, c)
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    for (name, w) in &r.files {
        let bytes = read_checked(dir, name, w)?;
        let df = frame(bytes, name)?;
        let ids = sample_ids(&df, name)?;
        if *name == chunk_name {
            if !ids.iter().copied().eq(want.rows.clone()) {
                return Err(format!(
                    "its sample ids are not exactly rows {}..{}",
                    want.rows.start, want.rows.end
                ));
            }
            samples = Some(df);
        } else {
            if ids.iter().any(|i| !want.rows.contains(i)) || !ids.is_sorted() {
                return Err(format!(
                    "{name} holds sample ids outside rows {}..{}",
                    want.rows.start, want.rows.end
                ));
            }
            trajectories = Some(df);
        }
    }
    Ok(Verified {
        samples: samples.ok_or("its commit record does not list the chunk file")?,
        trajectories,
    })
}

/// Move a damaged chunk's files (chunk, record, trajectories) into `dir/damaged/`, never
/// overwriting an earlier one there. Returns where the chunk file went.
pub fn move_aside(dir: &Path, c: u64) -> io::Result<PathBuf> {
    let aside = dir.join("damaged");
    match fs::symlink_metadata(&aside) {
        Ok(m) if m.file_type().is_dir() => {}
        Ok(_) => {
            return Err(io_at(
                "move a damaged chunk into",
                &aside,
                "it exists and is not a folder",
            ));
        }
        Err(_) => fs::create_dir(&aside).map_err(|e| io_kind_at("create", &aside, e))?,
    }
    let mut k = 0u32;
    let suffix = loop {
        let s = if k == 0 {
            String::new()
        } else {
            format!(".{k}")
        };
        if fs::symlink_metadata(aside.join(format!("chunk-{c:08}.parquet{s}"))).is_err()
            && fs::symlink_metadata(aside.join(format!("chunk-{c:08}.commit{s}"))).is_err()
        {
            break s;
        }
        k += 1;
    };
    let mut moved = aside.join(format!("chunk-{c:08}.parquet{suffix}"));
    for p in [record_path(dir, c), traj_path(dir, c), chunk_path(dir, c)] {
        if fs::symlink_metadata(&p).is_ok() {
            let name = p.file_name().expect("file name").to_string_lossy();
            let to = aside.join(format!("{name}{suffix}"));
            fs::rename(&p, &to)
                .map_err(|e| io_kind_at(&format!("move {} to", p.display()), &to, e))?;
            if p == chunk_path(dir, c) {
                moved = to;
            }
        }
    }
    Ok(moved)
}

/// Indices of the chunk files (`chunk-N.parquet`) in a chunk folder.
pub fn chunk_indices(dir: &Path) -> io::Result<BTreeSet<u64>> {
    let mut set = BTreeSet::new();
    let rd = match fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(set),
        Err(e) => return Err(io_kind_at("list", dir, e)),
    };
    for e in rd {
        let name = e
            .map_err(|e| io_kind_at("list", dir, e))?
            .file_name()
            .to_string_lossy()
            .to_string();
        if let Some(num) = name
            .strip_prefix("chunk-")
            .and_then(|r| r.strip_suffix(".parquet"))
            && let Ok(c) = num.parse()
        {
            set.insert(c);
        }
    }
    Ok(set)
}

/// The commit records found in a chunk folder (for a folder that lost its manifest).
pub fn records(dir: &Path) -> io::Result<Vec<ChunkRecord>> {
    let mut out = Vec::new();
    for c in chunk_indices(dir)? {
        if let Ok(r) = ChunkRecord::read(dir, c) {
            out.push(r);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;
    use std::time::Duration;

    /// A chunk file is read where a run's worker holds the assembly's lock: reading it
    /// must not wait on polars' thread pool, for a rayon worker that waits there runs
    /// another task of its own pool meanwhile, and a task that wants the same lock then
    /// deadlocks the run (a resumed run hung so). The scope below queues such a task
    /// before the read; with a parallel read it is picked up inside the read and never
    /// gets the lock.
    #[test]
    fn reading_a_chunk_file_never_waits_on_another_pool() {
        let mut df = df!(
            "sample" => (0u64..512).collect::<Vec<_>>(),
            "a" => (0..512).map(|i| i as f64).collect::<Vec<_>>(),
            "b" => (0..512).map(|i| -(i as f64)).collect::<Vec<_>>(),
        )
        .unwrap();
        let mut bytes = Vec::new();
        ParquetWriter::new(&mut bytes).finish(&mut df).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            let lock = Mutex::new(());
            let rows = pool.install(|| {
                rayon::scope(|s| {
                    let held = lock.lock().unwrap();
                    s.spawn(|_| drop(lock.lock().unwrap()));
                    let rows = frame(bytes, "chunk-00000000.parquet").unwrap().height();
                    drop(held);
                    rows
                })
            });
            let _ = tx.send(rows);
        });
        let rows = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("reading a chunk file inside a rayon worker deadlocked");
        assert_eq!(rows, 512);
    }
}
